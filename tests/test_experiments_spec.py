"""Experiment definitions, agent selection and run records (no training here)."""

import json
import re

import pytest

from rdr_advice.errors import ConfigError, PathError
from rdr_advice.experiments import EXPERIMENTS, ExperimentConfig, RunRecord, experiment, select_agents
from rdr_advice.experiments.records import load_run, save_run


def test_the_three_experiments_and_their_agent_keys():
    assert set(EXPERIMENTS) == {"mountain-car", "self-driving-car", "robot", "robot-k", "ppr-study"}
    mc = experiment("mountain-car")
    assert (mc.runs, mc.episodes, mc.env) == (100, 500, "rdr_advice/MountainCarGoalZero-v0")
    # the paper's 25 agents, then the 17 that use PPR again under constant psi (sensitivity)
    assert len(mc.agents) == 42 and mc.agents[0] == "uql" and mc.agents[25] == "pi-o@constant"
    assert not any(k.startswith(("uql@", "npi", "npe", "pi-r-noppr@")) for k in mc.agents[25:])
    assert mc.setup("paper").ppr == {"schedule": "episode-multiplicative", "psi": 0.8,
                                     "decay": 0.05}
    assert mc.setup("ours").env == "rdr_advice/MountainCar-v0"
    car = experiment("self-driving-car")
    assert car.setup("paper").env == "rdr_advice/SelfDrivingCarReset-v0"
    assert car.setup("ours").env == "rdr_advice/SelfDrivingCar-v0"
    assert experiment("self-driving-car").agents == ("uql", "state-avoid", "rule-avoid", "bpa-r")
    assert experiment("robot").agents == ("dqn", "npi-r", "bpa-r")


def test_unknown_experiment_and_agent_names_list_the_valid_ones():
    with pytest.raises(ConfigError, match="unknown experiment 'mountain-cat'.*did you mean 'mountain-car'"):
        experiment("mountain-cat")
    with pytest.raises(ConfigError, match=r"unknown agent 'pi-x'.*valid: uql, npi-o"):
        select_agents(experiment("mountain-car"), "uql,pi-x")
    assert select_agents(experiment("robot"), "bpa-r, dqn") == ("bpa-r", "dqn")


@pytest.mark.parametrize("field, value, message", [
    ("runs", 0, "--runs must be a positive integer"),
    ("episodes", -1, "--episodes must be a positive integer"),
    ("jobs", 0, "--jobs must be a positive integer"),
    ("seed", -3, "--seed must be a non-negative integer"),
    ("backend", "slurm", "unknown backend 'slurm'"),
])
def test_bad_configurations_are_clear_errors(tmp_path, field, value, message):
    with pytest.raises(ConfigError, match=message):
        ExperimentConfig("mountain-car", out=tmp_path, **{field: value}).resolve()


def test_run_records_round_trip_and_damaged_files_are_named(tmp_path):
    record = RunRecord.from_arrays("pi-r", 3, 11, [200, 150], [-200.0, -150.0], [4, 1])
    path = save_run(tmp_path, record)
    assert load_run(path) == record
    path.write_text("{not json")
    with pytest.raises(PathError, match=re.escape(f"{path}: error: not a run record")):
        load_run(path)
    path.write_text(json.dumps({"key": "x"}))
    with pytest.raises(ConfigError, match="not a run record"):
        load_run(path)


@pytest.mark.parametrize("field, value, message", [
    ("run", 2, "holds run 2 where its place promises 3"),
    ("key", "uql", "holds key 'uql' where its place promises 'pi-r'"),
])
def test_a_run_file_that_does_not_hold_the_run_its_place_names_is_refused(tmp_path, field,
                                                                            value, message):
    path = save_run(tmp_path, RunRecord.from_arrays("pi-r", 3, 11, [200], [-200.0], [4]))
    assert load_run(path, key="pi-r", run=3).run == 3
    data = json.loads(path.read_text())
    data[field] = value
    path.write_text(json.dumps(data))
    assert getattr(load_run(path), field) == value      # no place given: read as it is
    with pytest.raises(PathError, match=re.escape(f"{path}: error: {message}")):
        load_run(path, key="pi-r", run=3)
