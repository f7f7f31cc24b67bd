"""Recorded per-episode figures of every agent family: a refactoring must not change one.

Every agent key of the mountain-car experiment (``_MC_AGENTS``), the broad agents, the PPR
schedules other than the default, online clusters, the interaction log, step-budget training, the
self-driving car and three tiny DQN runs of the domestic robot are trained for a few episodes (or
steps) with a fixed seed, and what each run scored is compared, exactly, with the figures recorded
in ``tests/fixtures/agents_*.json`` (one file per world): per run and episode the steps, reward,
interactions and reuses; for a tabular agent the sum of its Q-table too; with the interaction log
on, its length and its first entries.

The fixtures are plain JSON, one line per run and figure, so a change of behaviour shows as a
readable diff (the test names the first differing run and episode). When a change of results is
intended (a new tie-break, another order of draws), regenerate them from the changed code::

    .venv/bin/python tests/test_agents_golden.py --regenerate

and commit them with that change, saying in its message why the figures moved; ``git diff
tests/fixtures`` shows which. A change that is meant to keep results (an optimisation, a
refactoring of the rule engine) must pass this test with the fixtures untouched. The figures
depend on the platform's floating point (``cos``, numpy's reductions, torch's CPU kernels for the
DQN); they were recorded with numpy 2.4, torch's CPU build, Python 3.11 on x86-64.

This file replaces the SHA-256 digests of issue 4, which could only say that something changed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.factory import ClusterConfig, build_tabular_agent
from rdr_advice.agent_names import AgentSpec, resolve_agent
from rdr_advice.experiments.spec import _MC_AGENTS
from rdr_advice.ppr import PPRConfig

FIXTURES = Path(__file__).parent / "fixtures"
MC = "rdr_advice/MountainCar-v0"
CAR = "rdr_advice/SelfDrivingCar-v0"
SEED = 11
RUNS = 3
EPISODES = 3
#: small k-means so that fitting does not dominate the test (the fit is not what is guarded)
CLUSTERS = ClusterConfig(n_clusters=24, n_init=1, trainer_steps=500)

#: case id -> (environment, agent key or spec, build keyword arguments, train keyword arguments)
CASES: dict[str, tuple[str, str | AgentSpec, dict, dict]] = {
    key: (MC, key, {}, {"episodes": EPISODES}) for key in _MC_AGENTS
}
CASES.update({
    "broad-full": (MC, "broad-full", {}, {"episodes": EPISODES}),
    "broad-half": (MC, "broad-half", {}, {"episodes": EPISODES}),
    "pi-r/entry-use": (MC, "pi-r", {"ppr": PPRConfig(schedule="entry-use")},
                       {"episodes": EPISODES}),
    "pi-r/entry-step": (MC, "pi-r", {"ppr": PPRConfig(schedule="entry-step", decay=0.001)},
                        {"episodes": EPISODES}),
    "pe-r/entry-use": (MC, "pe-r", {"ppr": PPRConfig(schedule="entry-use")},
                       {"episodes": EPISODES}),
    "pi-p/multiplicative": (MC, "pi-p", {"ppr": PPRConfig(schedule="episode-multiplicative")},
                            {"episodes": EPISODES}),
    "bpa-r/entry-use": (MC, "bpa-r", {"ppr": PPRConfig(schedule="entry-use")},
                        {"episodes": EPISODES}),
    "rule-half/entry-use": (MC, "rule-half", {"ppr": PPRConfig(schedule="entry-use")},
                            {"episodes": EPISODES}),
    "bpa-r/online": (MC, "bpa-r", {"clusters": ClusterConfig(online=True)},
                     {"episodes": EPISODES}),
    "bpa-evaluative": (MC, AgentSpec("bpa", "realistic", "evaluative"), {},
                       {"episodes": EPISODES}),
    "bpa-evaluative/online": (MC, AgentSpec("bpa", "optimistic", "evaluative"),
                              {"clusters": ClusterConfig(online=True)}, {"episodes": EPISODES}),
    "pe-r-noppr": (MC, "pe-r-noppr", {}, {"episodes": EPISODES}),
    "pi-r/log": (MC, "pi-r", {"log_interactions": True}, {"episodes": EPISODES}),
    "npe-r/log": (MC, "npe-r", {"log_interactions": True}, {"episodes": EPISODES}),
    "rule-quarter/log": (MC, "rule-quarter", {"log_interactions": True},
                         {"episodes": EPISODES}),
    "broad-half/log": (MC, "broad-half", {"log_interactions": True}, {"episodes": EPISODES}),
    "pi-r/steps": (MC, "pi-r", {}, {"steps": 1500}),
    "pe-r/steps": (MC, "pe-r", {}, {"steps": 1500}),
    "rule-half/steps": (MC, "rule-half", {}, {"steps": 1500}),
    "uql/steps": (MC, "uql", {}, {"steps": 1500}),
    "car/uql": (CAR, "uql", {}, {"steps": 300}),
    "car/state-avoid": (CAR, "state-avoid", {}, {"steps": 300}),
    "car/rule-avoid": (CAR, "rule-avoid", {}, {"steps": 300}),
    "car/npe-r": (CAR, "npe-r", {}, {"steps": 300}),
    "car/bpa-r": (CAR, "bpa-r", {"clusters": ClusterConfig(n_clusters=12, n_init=1,
                                                           trainer_steps=200)},
                  {"steps": 300}),
})


ROBOT = "rdr_advice/DomesticRobot-v0"
#: the robot's keys, each trained for one run of ROBOT_EPISODES tiny episodes (see _robot_config)
ROBOT_KEYS = ("dqn", "npi-r", "bpa-r")
ROBOT_EPISODES = 3
CASES.update({f"robot/{key}": (ROBOT, key, {}, {"episodes": ROBOT_EPISODES})
              for key in ROBOT_KEYS})

#: fixture file per world
WORLDS = {MC: "agents_mountain_car.json", CAR: "agents_self_driving_car.json",
          ROBOT: "agents_robot.json"}
#: interaction-log entries kept per run in a fixture
LOG_HEAD = 5


def _robot_config():
    """A few gradient steps per episode: 24-step episodes, small batches, learning from step
    16, two clusters (the configuration of ``tests/test_dqn.py``)."""
    from agents.dqn import DQNConfig, RobotConfig

    dqn = DQNConfig(max_episode_steps=24, learning_starts=16, batch_size=8, buffer_size=512,
                    target_update_every=20, epsilon_decay_steps=40, num_threads=1)
    return RobotConfig(dqn=dqn, clusters=ClusterConfig(n_clusters=2, n_init=2,
                                                       trainer_steps=120))


def _train(case: str):
    env_id, key, build, train = CASES[case]
    if env_id == ROBOT:
        from agents.dqn import run_robot

        return run_robot(key, seed=SEED, run=0, config=_robot_config(), **train)
    build = {"clusters": CLUSTERS, **build}
    spec = key if isinstance(key, AgentSpec) else resolve_agent(key)
    agent = build_tabular_agent(env_id, spec, seed=SEED, runs=RUNS, **build)
    try:
        return agent.train(**train)
    finally:
        agent.env.close()


def _log_entry(record: dict) -> str:
    """One interaction as a line: ``ep 0 step 12: push_left -> push_right (rule climbing)``."""
    source = record["source"]
    if record.get("rule"):
        source += f" {record['rule']['name']}"
    return (f"ep {record['episode']} step {record['step']}: {record['intended']} -> "
            f"{record['advice']} ({source})")


def figures(case: str) -> list[dict]:
    """Train ``case`` and return, per run, its per-episode figures (the fixture's form)."""
    result = _train(case)
    runs = []
    for i, run in enumerate(result.runs):
        done = int(result.episodes_done[i])
        entry = {"run": int(run)}
        for name, values in (("steps", result.steps), ("reward", result.rewards),
                             ("interactions", result.interactions), ("reuses", result.reuses)):
            entry[name] = values[i, :done].tolist()
        if CASES[case][0] != ROBOT:
            entry["q_sum"] = float(np.sum(result.q[i]))
        if result.interaction_log is not None:
            log = [record for record in result.interaction_log if record["run"] == run]
            entry["log_length"] = len(log)
            entry["log_head"] = [_log_entry(record) for record in log[:LOG_HEAD]]
        runs.append(entry)
    return runs


def first_difference(recorded: list[dict], now: list[dict]) -> str | None:
    """Where ``now`` first departs from ``recorded``, in words (``None``: nowhere)."""
    if len(recorded) != len(now):
        return f"{len(now)} runs, the fixture has {len(recorded)}"
    for old, new in zip(recorded, now):
        for name in list(old) + [name for name in new if name not in old]:
            a, b = old.get(name), new.get(name)
            if a == b:
                continue
            where = f"run {old['run']}, {name}"
            if isinstance(a, list) and isinstance(b, list):
                for e, (x, y) in enumerate(zip(a, b)):
                    if x != y:
                        return (f"{where}, episode {e}: recorded {x!r}, now {y!r}\n"
                                f"  recorded: {_episode(old, e)}\n  now:      {_episode(new, e)}")
                return f"{where}: recorded {len(a)} entries, now {len(b)}"
            return f"{where}: recorded {a!r}, now {b!r}"
    return None


def _episode(run: dict, e: int) -> str:
    """One episode's figures of a run, for a failure message."""
    return ", ".join(f"{name} {run[name][e]!r}" for name in ("steps", "reward", "interactions",
                                                             "reuses")
                     if isinstance(run.get(name), list) and e < len(run[name]))


def _load(world: str) -> dict:
    return json.loads((FIXTURES / WORLDS[world]).read_text(encoding="utf-8"))["cases"]


@pytest.mark.parametrize("case", list(CASES))
def test_each_case_scores_the_recorded_figures_episode_for_episode(case):
    recorded = _load(CASES[case][0]).get(case)
    if recorded is None:
        pytest.fail(f"{case}: no recorded figures; regenerate the fixtures (see the docstring)")
    difference = first_difference(recorded, figures(case))
    if difference is not None:
        pytest.fail(f"{case}: {difference}", pytrace=False)


def test_every_case_has_recorded_figures_and_every_recording_a_case():
    recorded = {case for world in WORLDS for case in _load(world)}
    assert recorded == set(CASES)


def test_a_difference_is_reported_at_its_first_episode():
    old = [{"run": 0, "steps": [5, 6, 7], "reward": [-5.0, -6.0, -7.0]}]
    new = [{"run": 0, "steps": [5, 9, 7], "reward": [-5.0, -9.0, -7.0]}]
    assert first_difference(old, old) is None
    assert first_difference(old, new) == (
        "run 0, steps, episode 1: recorded 6, now 9\n"
        "  recorded: steps 6, reward -6.0\n  now:      steps 9, reward -9.0")


def _dumps(value, indent: str = "") -> str:
    """JSON with one line per list of numbers (one figure of one run), for readable diffs."""
    inner = indent + "  "
    if isinstance(value, dict):
        items = [f"{inner}{json.dumps(k)}: {_dumps(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and any(isinstance(v, (dict, str)) for v in value):
        return "[\n" + ",\n".join(inner + _dumps(v, inner) for v in value) + "\n" + indent + "]"
    return json.dumps(value)


def regenerate() -> None:
    """Train every case and rewrite the fixture files (atomically)."""
    from rdr_advice.store import atomic_write_text

    for world, name in WORLDS.items():
        cases = {case: figures(case) for case, spec in CASES.items() if spec[0] == world}
        document = {"about": "per-episode figures of tests/test_agents_golden.py; regenerate "
                             "with .venv/bin/python tests/test_agents_golden.py --regenerate",
                    "seed": SEED, "cases": cases}
        FIXTURES.mkdir(exist_ok=True)
        atomic_write_text(FIXTURES / name, _dumps(document) + "\n")
        print(f"{FIXTURES / name}: {len(cases)} cases")


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        sys.exit("usage: .venv/bin/python tests/test_agents_golden.py --regenerate")
    regenerate()
