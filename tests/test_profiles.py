"""Environment profiles (rdr_advice.profiles): the registry, the worlds' own profiles, default
profiles for any gymnasium env, and the commands on an env that ships none (CartPole-v1)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

from rdr_advice.errors import ConfigError
from rdr_advice.profiles import (EARLY_END, ENTRY_POINT_GROUP, EnvProfile, ProfileError,
                                 default_profile, profile_for, register_profile, registered_ids,
                                 unregister_profile)

ROOT = Path(__file__).resolve().parents[1]
#: named features for envs that publish none (rdr_advice.wrappers, a rule file's features
#: block: issue 13's first point, built beside the profiles)
needs_named_features = pytest.mark.skipif(
    importlib.util.find_spec("rdr_advice.wrappers") is None
    or not (ROOT / "examples" / "cartpole.rdr").is_file(),
    reason="rdr_advice.wrappers and examples/cartpole.rdr are not in this tree")
MC = "rdr_advice/MountainCar-v0"
CAR = "rdr_advice/SelfDrivingCar-v0"
ROOM = "rdr_advice/DomesticRobot-v0"
ARENA = "rdr_advice/DomesticRobotArena-v0"


def test_the_project_worlds_publish_their_profiles_by_entry_point():
    from importlib import metadata

    names = {ep.name for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    assert {MC, CAR, ROOM, ARENA} <= names
    assert {MC, CAR, ROOM, ARENA} <= set(registered_ids())


def test_the_mountain_car_profile_holds_the_papers_parameters_and_its_knowledge():
    from agents.tabular import QLearningConfig, paper_config

    profile = profile_for(MC)
    assert profile.learner == "tabular" and profile.max_episode_steps == 1000
    assert paper_config(MC) == QLearningConfig(alpha=0.25, gamma=0.9, epsilon=0.1, bins=20)
    assert profile.levels == ("full", "half", "quarter", "middle")
    assert profile.knowledge_path("half") == ROOT / "envs" / "knowledge" / "mc-half.rdr"
    assert profile.draw({"position": -0.5, "velocity": 0.0}).shape == (400, 600, 3)
    assert profile_for(MC) is profile  # built once


def test_the_car_signals_collisions_by_early_ends_and_the_robot_by_touch():
    assert profile_for(CAR).collision == EARLY_END
    assert profile_for(ROOM).collision == "touch" and profile_for(ROOM).learner == "robot-dqn"
    with pytest.raises(ConfigError, match="cannot be set to a state from its features"):
        profile_for(CAR).draw({})


def test_an_unknown_id_names_the_registered_ones_and_a_close_match():
    with pytest.raises(ProfileError, match=re.escape("unknown environment 'CartPol-v1' "
                                                     "(registered: ")) as info:
        profile_for("CartPol-v1")
    assert MC in str(info.value) and "did you mean 'CartPole-v1'?" in str(info.value)


def test_a_profile_without_an_oracle_says_to_give_rules():
    with pytest.raises(ProfileError, match=r"no simulated-user oracle for 'CartPole-v1'.*--rules"):
        profile_for("CartPole-v1").make_oracle()


def test_default_profiles_pick_the_learner_from_the_spaces():
    assert default_profile("CartPole-v1").learner == "tabular"  # 4 dims
    assert default_profile("Acrobot-v1").learner == "dqn-mlp"   # 6 dims
    assert default_profile("CartPole-v1").max_episode_steps == 500
    with pytest.raises(ProfileError, match="Box action space"):
        default_profile("Pendulum-v1")


@needs_named_features
def test_a_default_profiles_features_come_from_named_features_with_given_ranges():
    profile = default_profile("CartPole-v1", ranges={"x1": (-3.0, 3.0), "x3": (-3.5, 3.5)})
    schema = profile.feature_schema()
    assert schema.names == ("x0", "x1", "x2", "x3")
    assert schema.feature("x1").high == 3.0


def test_a_registered_profile_replaces_only_when_asked():
    profile = EnvProfile("CartPole-v1", learner="dqn-mlp")
    register_profile("CartPole-v1", lambda: profile)
    try:
        assert profile_for("CartPole-v1") is profile
        with pytest.raises(ConfigError, match="registered already"):
            register_profile("CartPole-v1", lambda: profile)
    finally:
        unregister_profile("CartPole-v1")
    assert profile_for("CartPole-v1").learner == "tabular"


def test_a_factory_must_return_the_profile_of_its_own_id():
    register_profile("Acrobot-v1", lambda: EnvProfile("CartPole-v1"))
    try:
        with pytest.raises(ConfigError, match="returned the profile of 'CartPole-v1'"):
            profile_for("Acrobot-v1")
    finally:
        unregister_profile("Acrobot-v1")


@pytest.mark.parametrize("kwargs, message", [
    ({"env_id": ""}, "env_id must be a non-empty string"),
    ({"env_id": "X", "max_episode_steps": 0}, "max_episode_steps must be a positive int"),
    ({"env_id": "X", "oracle": 3}, "oracle must be callable"),
], ids=["empty id", "zero limit", "oracle not callable"])
def test_bad_profiles_are_refused(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        EnvProfile(**kwargs)


@needs_named_features
def test_the_docs_cartpole_profile_example_runs():
    text = (ROOT / "docs" / "environments.md").read_text(encoding="utf-8")
    section = text[text.index("## Your own environment: profiles"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    try:
        exec(compile(code, "docs/environments.md", "exec"), namespace)
        assert namespace["profile"].levels == ("balance",)
        assert namespace["profile"].feature_schema().names[1] == "cart_velocity"
    finally:
        unregister_profile("CartPole-v1")


def test_the_experiment_runner_takes_a_callable_or_a_registered_name(tmp_path):
    from rdr_advice.experiments.runner import (Unit, _resolve_runner, register_unit_runner,
                                               unit_runner_names)

    def runner(unit, progress=None):
        return []

    assert _resolve_runner(runner) is runner
    register_unit_runner("mine", runner)
    assert _resolve_runner("mine") is runner and "default" in unit_runner_names()
    with pytest.raises(ConfigError, match="cannot load the unit runner 'nope'"):
        _resolve_runner("nope")
    assert Unit  # the runner's unit type is importable without the agents


def test_train_on_an_unknown_env_is_an_error_exit_2(capsys):
    from rdr_advice.cli import main

    assert main(["train", "--env", "NoSuchEnv-v0", "--agent", "uql", "--episodes", "1"]) == 2
    assert "unknown environment 'NoSuchEnv-v0' (registered: " in capsys.readouterr().err


@needs_named_features
def test_train_on_cartpole_from_a_rule_file_that_declares_its_features(tmp_path, capsys):
    from rdr_advice.cli import main

    rules = str(ROOT / "examples" / "cartpole.rdr")
    assert main(["train", "--env", "CartPole-v1", "--agent", "rule", "--rules", rules,
                 "--episodes", "2", "--out", str(tmp_path / "rule")]) == 0
    assert main(["train", "--env", "CartPole-v1", "--agent", "uql", "--rules", rules,
                 "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "trained rule on CartPole-v1" in out and "trained uql on CartPole-v1" in out


@needs_named_features
def test_train_on_cartpole_without_features_says_to_declare_them(capsys):
    from rdr_advice.cli import main

    assert main(["train", "--env", "CartPole-v1", "--agent", "uql", "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert "feature 'x1'" in err and "--rules FILE" in err


@needs_named_features
def test_the_tabular_bpa_agent_on_cartpole_clusters_the_rule_files_trainer(tmp_path, capsys):
    import csv

    from rdr_advice.cli import main

    rules = str(ROOT / "examples" / "cartpole.rdr")
    out = tmp_path / "bpa"
    assert main(["train", "--env", "CartPole-v1", "--agent", "bpa-r", "--rules", rules,
                 "--episodes", "5", "--seed", "2", "--out", str(out)]) == 0
    with open(out / "episodes.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert sum(int(r["interactions"]) for r in rows) > 0
    assert sum(int(r["reuses"]) for r in rows) > 0
    # the broad agent's state-based half needs an oracle, which CartPole-v1 has not
    assert main(["train", "--env", "CartPole-v1", "--agent", "broad", "--rules", rules,
                 "--episodes", "1"]) == 2
    assert "the broad agent's state-based half needs the env's oracle" in capsys.readouterr().err
