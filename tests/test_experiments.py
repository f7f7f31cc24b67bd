"""End-to-end: `rdr-advice experiment` at a tiny budget, resumable, local pool and Ray alike."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from rdr_advice.cli import main
from rdr_advice.experiments import ExperimentConfig, reproduce

CLI = os.path.join(os.path.dirname(sys.executable), "rdr-advice")
AGENTS = "uql,pi-r,rule-half,npe-o"


def tiny(out, **kw):
    base = dict(runs=3, episodes=3, agents=AGENTS, seed=5, progress=False)
    base.update(kw)
    return ExperimentConfig("mountain-car", out=out, **base)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    reproduce(tiny(out))
    return out


def test_outputs_have_the_documented_shape(reference):
    summary = json.loads((reference / "summary.json").read_text())
    assert {k: summary[k] for k in ("experiment", "env", "runs", "episodes", "seed")} == {
        "experiment": "mountain-car", "env": "rdr_advice/MountainCar-v0", "runs": 3,
        "episodes": 3, "seed": 5}
    assert list(summary["agents"]) == AGENTS.split(",")
    for key, agent in summary["agents"].items():
        for field in ("steps_per_episode", "reward_per_episode", "steps_per_episode_std"):
            assert len(agent[field]) == 3
        assert agent["runs"] == 3 and agent["episodes"] == 3
        assert agent["interaction_rate"] == pytest.approx(agent["interactions"] / agent["steps"], rel=1e-6)
        rows = list(csv.DictReader((reference / f"{key}.csv").open()))
        assert len(rows) == 9 and set(rows[0]) == {"run", "seed", "episode", "steps", "reward", "interactions"}
    assert summary["agents"]["uql"]["interactions"] == 0
    assert summary["agents"]["npe-o"]["interaction_rate"] == 1.0  # optimistic, non-persistent
    for png in ("steps_per_episode.png", "reward_per_episode.png", "interactions.png"):
        data = (reference / png).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000
    report = (reference / "report.md").read_text()
    assert "| informative realistic | 134,590 (47.31%) |" in report
    assert "| HALF | 227 | not run | 3 |" in report


def test_a_rerun_skips_finished_runs_and_gives_the_same_summary(reference, tmp_path):
    first = (reference / "summary.json").read_bytes()
    started = time.perf_counter()
    reproduce(tiny(reference))
    assert (reference / "summary.json").read_bytes() == first
    assert time.perf_counter() - started < 20


def test_killed_and_resumed_experiment_equals_an_uninterrupted_one(reference, tmp_path):
    out = tmp_path / "killed"
    args = [CLI, "experiment", "mountain-car", "--runs", "3", "--episodes", "3", "--agents",
            AGENTS, "--seed", "5", "--chunk", "1", "--no-plots", "--out", str(out)]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if len(list(out.glob("runs/*/*.json"))) >= 3:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.05)
    proc.wait()
    saved = len(list(out.glob("runs/*/*.json")))
    assert 1 <= saved <= 12
    assert subprocess.run(args, capture_output=True).returncode == 0
    assert (out / "summary.json").read_bytes() == (reference / "summary.json").read_bytes()


def test_two_local_processes_give_identical_results(reference, tmp_path):
    reproduce(tiny(tmp_path, jobs=2, chunk=2), plots=False)
    assert (tmp_path / "summary.json").read_bytes() == (reference / "summary.json").read_bytes()


@pytest.mark.slow
def test_ray_backend_gives_identical_results(reference, tmp_path):
    pytest.importorskip("ray")
    reproduce(tiny(tmp_path, jobs=2, backend="ray", agents="uql,pi-r"), plots=False)
    ours = json.loads((tmp_path / "summary.json").read_text())["agents"]
    local = json.loads((reference / "summary.json").read_text())["agents"]
    assert ours == {k: local[k] for k in ("uql", "pi-r")}


def test_changing_episodes_in_the_same_folder_is_refused(reference, capsys):
    code = main(["experiment", "mountain-car", "--runs", "3", "--episodes", "4", "--agents", "uql",
                 "--seed", "5", "--out", str(reference), "--no-progress"])
    assert code == 2
    assert "with episodes = 3, not 4" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["mountain-cat"], "unknown experiment 'mountain-cat'"),
    (["mountain-car", "--agents", "uql,pi-x"], "unknown agent 'pi-x'"),
    (["robot", "--agents", "pi-r"], "valid: dqn, npi-r, bpa-r"),
    (["mountain-car", "--runs", "0"], "--runs must be a positive integer"),
    (["mountain-car", "--backend", "mpi"], "unknown backend 'mpi'"),
])
def test_bad_arguments_exit_2_with_a_clear_message(tmp_path, capsys, args, message):
    assert main(["experiment", *args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_progress_bar_is_shown_when_asked(tmp_path):
    result = subprocess.run([CLI, "experiment", "mountain-car", "--runs", "1", "--episodes", "1",
                             "--agents", "uql", "--progress", "--no-plots", "--out", str(tmp_path)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "mountain-car" in result.stderr and "1/1" in result.stderr
    assert "uql:" in result.stdout and "summary.json" in result.stdout


def test_a_failing_unit_stops_the_whole_pool_with_its_error(tmp_path):
    from rdr_advice.errors import ConfigError
    from rdr_advice.experiments import run_experiment

    config = tiny(tmp_path, jobs=2, chunk=1, unit_runner="agents.no_such_module:run_unit")
    started = time.perf_counter()
    with pytest.raises(ConfigError, match="cannot load the unit runner"):
        run_experiment(config)
    assert time.perf_counter() - started < 60


def test_units_report_their_run_episodes_as_they_train():
    from agents.experiments import run_unit
    from rdr_advice.experiments.runner import Unit

    calls = []
    records = run_unit(Unit("mountain-car", "rdr_advice/MountainCar-v0", "pi-r", (0, 1, 2), 4, 5),
                       progress=calls.append)
    assert sum(calls) == 12 and len(calls) >= 2 and all(n % 3 == 0 for n in calls)
    alone = run_unit(Unit("mountain-car", "rdr_advice/MountainCar-v0", "pi-r", (0, 1, 2), 4, 5))
    assert [r.steps for r in records] == [r.steps for r in alone]  # reporting changes nothing


def test_the_progress_bar_of_a_pool_counts_every_episode(tmp_path):
    result = subprocess.run([CLI, "experiment", "mountain-car", "--runs", "2", "--episodes", "6",
                             "--agents", "uql,pi-r", "--jobs", "2", "--progress", "--no-plots",
                             "--out", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "24/24" in result.stderr and "episode" in result.stderr


def test_long_experiments_plot_moving_averages(tmp_path):
    import numpy as np

    from rdr_advice.experiments import experiment
    from rdr_advice.experiments.outputs import moving_average, smoothing_window, write_outputs
    from rdr_advice.experiments.records import RunRecord

    assert smoothing_window(30) == 1 and smoothing_window(500) == 10
    assert moving_average(np.array([1.0, 2.0, 3.0, 6.0]), 2).tolist() == [1.5, 2.5, 4.5]
    rng = np.random.default_rng(0)
    records = {key: [RunRecord.from_arrays(key, 0, 0, rng.integers(100, 300, 200),
                                           rng.normal(0, 100, 200), np.zeros(200, dtype=int))]
               for key in ("dqn", "npi-r")}
    write_outputs(experiment("robot"), records, tmp_path, runs=1, episodes=200, seed=0)
    for png in ("steps_per_episode.png", "reward_per_episode.png", "interactions.png"):
        assert (tmp_path / png).read_bytes().startswith(b"\x89PNG")
