"""Named experiment configurations, variant agents, greedy evaluation and reuse tracking."""

import json
import math

import numpy as np
import pytest

from agents.experiments import run_unit
from agents.factory import build_tabular_agent
from rdr_advice.agent_names import resolve_agent
from rdr_advice.errors import ConfigError
from rdr_advice.experiments import ExperimentConfig, RunRecord, Unit, experiment, run_experiment
from rdr_advice.experiments.records import load_run, save_run
from rdr_advice.ppr import PPRConfig

MC = "rdr_advice/MountainCar-v0"


def test_every_experiment_has_a_paper_and_an_ours_configuration_and_paper_is_the_default():
    for name in ("mountain-car", "self-driving-car", "robot"):
        exp = experiment(name)
        assert set(exp.setups) >= {"paper", "ours"}
        assert exp.setup().name == "paper"
        described = exp.setup("ours").describe()
        assert json.loads(json.dumps(described)) == described
        assert described["sources"], "every configuration says where its values come from"
    assert experiment("mountain-car").setup("ours").ppr == {
        "schedule": "episode-absolute", "psi": 0.8, "decay": 0.05}
    assert experiment("robot").setup().env == "rdr_advice/DomesticRobotArena-v0"
    assert experiment("robot").setup("ours").env == "rdr_advice/DomesticRobot-v0"


def test_an_unknown_configuration_is_a_clear_error_with_a_suggestion(tmp_path):
    with pytest.raises(ConfigError, match="unknown configuration 'papr'.*did you mean 'paper'"):
        ExperimentConfig("mountain-car", out=tmp_path, setup="papr").resolve()


def test_the_ppr_study_defines_every_schedule_for_each_anchor_agent():
    study = experiment("ppr-study")
    for schedule in ("linear", "constant", "floor-0.2", "floor-0.5", "mult-0.005", "mult-0.01",
                     "entry-use", "entry-step"):
        for base in ("pi-o", "pi-r", "pe-o"):
            key = f"{base}@{schedule}"
            assert key in study.agents
            assert study.agent(key)[0] == base
            PPRConfig(**{**study.setup().ppr, **study.variants[key].ppr})  # valid parameters
    assert study.agent("uql") == ("uql", None)


def test_a_variant_key_trains_its_base_agent_with_the_variants_schedule():
    unit = Unit("ppr-study", MC, "pi-r@floor-0.5", (0, 1), 14, 3)
    records = run_unit(unit)
    assert [r.run for r in records] == [0, 1]
    probability = np.array([r.reuse_probability for r in records])
    expected = np.maximum(0.8 - 0.05 * np.arange(14), 0.5)
    seen = ~np.isnan(probability)
    assert seen.any()
    np.testing.assert_allclose(probability[seen], np.broadcast_to(expected, probability.shape)[seen])
    constant = run_unit(Unit("ppr-study", MC, "pi-r@constant", (0,), 5, 3))[0]
    assert all(p == pytest.approx(0.8) for p in constant.reuse_probability if not math.isnan(p))


def test_per_entry_schedules_report_the_mean_rate_of_the_entries_met():
    agent = build_tabular_agent(MC, resolve_agent("pi-o"), seed=2, runs=2,
                                ppr=PPRConfig(schedule="entry-use", decay=0.05))
    result = agent.train(6)
    probability = result.reuse_probability
    assert probability.shape == (2, 6)
    met = probability[~np.isnan(probability)]
    assert met.size and np.all((met >= 0.0) & (met <= 0.8))
    assert met.min() < 0.8  # entries that were followed decayed


def test_greedy_evaluation_runs_after_every_n_episodes_without_changing_training():
    def build():
        return build_tabular_agent(MC, resolve_agent("pi-r"), seed=5, runs=3)

    plain = build().train(6)
    evaluated = build().train(6, greedy_every=2)
    np.testing.assert_array_equal(plain.steps, evaluated.steps)
    np.testing.assert_array_equal(plain.q, evaluated.q)
    assert evaluated.greedy_at == (2, 4, 6)
    assert evaluated.greedy_steps.shape == (3, 3)
    assert np.all((evaluated.greedy_steps >= 1) & (evaluated.greedy_steps <= 1000))
    np.testing.assert_array_equal(evaluated.greedy_rewards, -evaluated.greedy_steps)
    again = build().train(6, greedy_every=2)
    np.testing.assert_array_equal(again.greedy_steps, evaluated.greedy_steps)


def test_a_greedy_episode_plays_the_tables_first_best_action():
    agent = build_tabular_agent(MC, resolve_agent("uql"), seed=0, runs=1)
    disc = agent.discretizer
    # a table that pushes in the direction of the velocity (cells are position-major): it
    # solves mountain car
    q = np.zeros((disc.n_states, 3))
    velocity_bin = np.arange(disc.n_states) % agent.config.bins
    q[velocity_bin >= agent.config.bins // 2, 2] = 1.0
    q[velocity_bin < agent.config.bins // 2, 0] = 1.0
    solved = agent.greedy_evaluation([(0, 1, q)])
    stuck = agent.greedy_evaluation([(0, 1, np.zeros((disc.n_states, 3)))])
    assert solved["greedy_at"] == (1,)
    assert solved["greedy_steps"][0, 0] < 400 < stuck["greedy_steps"][0, 0] == 1000


def test_greedy_evaluation_needs_an_environment_factory():
    agent = build_tabular_agent(MC, resolve_agent("uql"), seed=0, runs=1)
    agent.greedy_env = None
    with pytest.raises(ConfigError, match="greedy evaluation needs"):
        agent.train(2, greedy_every=1)


def test_run_records_keep_reuse_and_greedy_fields_through_their_file(tmp_path):
    record = RunRecord.from_arrays("pi-r", 4, 7, [10, 12], [-10.0, -12.0], [1, 0],
                                   reuses=[3, 5], reuse_probability=[0.8, math.nan],
                                   greedy_at=[2], greedy_steps=[99], greedy_reward=[-99.0])
    path = save_run(tmp_path, record)
    assert "null" in path.read_text()
    back = load_run(path)
    assert back.reuses == (3, 5) and back.greedy_at == (2,) and back.greedy_reward == (-99.0,)
    assert back.reuse_probability[0] == 0.8 and math.isnan(back.reuse_probability[1])
    with pytest.raises(ConfigError, match="reuses has 1 values for 2 episodes"):
        RunRecord.from_arrays("pi-r", 4, 7, [10, 12], [-10.0, -12.0], [1, 0], reuses=[3])


def test_a_folder_holds_one_configuration(tmp_path):
    run_experiment(ExperimentConfig("mountain-car", out=tmp_path, runs=1, episodes=2,
                                    agents="uql", setup="ours", progress=False))
    manifest = json.loads((tmp_path / "experiment.json").read_text())
    assert manifest["config"] == "ours"
    with pytest.raises(ConfigError, match="config = 'ours', not 'paper'"):
        run_experiment(ExperimentConfig("mountain-car", out=tmp_path, runs=1, episodes=2,
                                        agents="uql", progress=False))


def test_greedy_every_overrides_the_configuration_and_zero_turns_it_off(tmp_path):
    records = run_experiment(ExperimentConfig("mountain-car", out=tmp_path / "a", runs=1,
                                              episodes=4, agents="pi-r", greedy_every=2,
                                              progress=False))
    assert records["pi-r"][0].greedy_at == (2, 4)
    records = run_experiment(ExperimentConfig("mountain-car", out=tmp_path / "b", runs=1,
                                              episodes=4, agents="pi-r", greedy_every=0,
                                              progress=False))
    assert records["pi-r"][0].greedy_at == ()
    with pytest.raises(ConfigError, match="--greedy-every must be a non-negative integer"):
        ExperimentConfig("mountain-car", out=tmp_path, greedy_every=-1).resolve()


def test_the_robot_experiment_runs_the_authors_arena_by_default_end_to_end(tmp_path):
    import csv

    from rdr_advice.experiments import reproduce

    summary = reproduce(ExperimentConfig("robot", out=tmp_path, runs=2, episodes=3,
                                         agents="dqn,bpa-r", greedy_every=1, progress=False))
    assert summary["env"] == "rdr_advice/DomesticRobotArena-v0"
    assert summary["config"]["name"] == "paper" and summary["config"]["learner"] == {
        "robot": "paper"}
    assert summary["config"]["ppr"]["schedule"] == "entry-step"
    for key in ("dqn", "bpa-r"):
        agent = summary["agents"][key]
        assert agent["greedy_at"] == [1, 2, 3]
        steps = np.array(agent["steps_per_episode"])
        assert np.all(steps <= 300)  # world steps, reflex included, within the arena's limit
        share = np.array(agent["success_per_episode"])
        assert np.all((share >= 0) & (share <= 1))
        lo, hi = agent["success_rate"]["ci95"]
        assert lo <= agent["success_rate"]["mean"] <= hi
        rows = list(csv.DictReader((tmp_path / f"{key}.csv").open()))
        assert len(rows) == 6 and all(row["greedy_steps"] != "" for row in rows)
    assert summary["agents"]["dqn"]["interactions"] == 0 < summary["agents"]["bpa-r"]["interactions"]
    report = (tmp_path / "report.md").read_text()
    assert "## Interactions against success" in report and "DomesticRobotArena-v0" in report
    assert (tmp_path / "success.png").read_bytes().startswith(b"\x89PNG")


def test_the_robot_experiments_cut_their_runs_into_one_run_units():
    from rdr_advice.experiments.runner import plan_units

    units = plan_units(experiment("robot"), ("dqn", "bpa-r"), 3, 5, 0, 2, None,
                       {"dqn": [0, 1, 2], "bpa-r": [0, 1, 2]})
    assert [u.runs for u in units] == [(0,), (1,), (2,)] * 2
    assert {u.env for u in units} == {"rdr_advice/DomesticRobotArena-v0"}
    tabular = plan_units(experiment("mountain-car"), ("uql",), 4, 5, 0, 2, None, {"uql": [0, 1, 2, 3]})
    assert [u.runs for u in tabular] == [(0, 1), (2, 3)]


def test_a_k_sweep_key_trains_bpa_r_with_its_k_as_run_robot_does():
    from agents.dqn import ROBOT_SETUPS, run_robot

    record = run_unit(Unit("robot-k", "rdr_advice/DomesticRobotArena-v0", "bpa-r@k8", (1,), 2,
                           4, "paper"))[0]
    direct = run_robot("bpa-r", seed=4, run=1, episodes=2, config=ROBOT_SETUPS["paper"], k=8)
    assert record.run == 1 and record.key == "bpa-r@k8"
    assert record.steps == tuple(direct.steps[0]) and record.interactions == tuple(
        direct.interactions[0])
    assert record.reward == pytest.approx(tuple(direct.rewards[0]))


def test_the_silent_k_sweep_keys_silence_the_trainer_on_covered_clusters():
    arena = "rdr_advice/DomesticRobotArena-v0"
    silent = run_unit(Unit("robot-k", arena, "bpa-r@k2-silent", (0,), 2, 3, "paper"))[0]
    talking = run_unit(Unit("robot-k", arena, "bpa-r@k2", (0,), 2, 3, "paper"))[0]
    # silent: each of the 2 clusters is advised at most once; the [SEN] trainer goes on
    assert 1 <= sum(silent.interactions) <= 2 < sum(talking.interactions)
    assert experiment("robot-k").agent("bpa-r@k32-silent") == (
        "bpa-r", experiment("robot-k").variants["bpa-r@k32-silent"])
