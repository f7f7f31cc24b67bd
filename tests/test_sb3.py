"""rdr_advice.integrations.sb3: stable-baselines3's DQN with advice kept as rules (CartPole-v1)."""

import re
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import rdr_advice
from rdr_advice.ppr import PPRConfig
from rdr_advice.users import RuleUser, UserProfile

pytest.importorskip("stable_baselines3")
from rdr_advice.integrations.sb3 import AdvisedDQN, observation_rows  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: a trainer's CartPole rules, features in observation order
RULES = ROOT / "examples" / "cartpole.rdr"


class ExecutedActions(gymnasium.Wrapper):
    """Records the action the environment was stepped with."""

    def __init__(self, env):
        super().__init__(env)
        self.executed = []

    def step(self, action):
        self.executed.append(int(action))
        return self.env.step(action)


def advised_dqn(steps=300, **kwargs):
    env = ExecutedActions(gymnasium.make("CartPole-v1"))
    model = AdvisedDQN("MlpPolicy", env, rules=rdr_advice.load(RULES), learning_starts=1000,
                       seed=0, log_interactions=True, **kwargs)
    model.learn(steps)
    return model, env


def test_the_replay_buffer_stores_the_executed_advised_actions():
    model, env = advised_dqn(ppr=PPRConfig(schedule="off"))  # stored advice always followed
    n = model.replay_buffer.pos
    assert n == 300 == len(env.executed)
    stored = model.replay_buffer.actions[:n, 0, 0].astype(int)
    assert stored.tolist() == env.executed
    # every action is the rules' (advised, then kept and reused): never warm-up's random one
    kb = rdr_advice.load(RULES)
    obs = observation_rows(model.replay_buffer.observations[:n, 0], kb.schema)
    rules = [kb.schema.actions.index(kb.classify(dict(zip(kb.schema.names, row))).action)
             for row in obs]
    assert stored.tolist() == rules


def test_interactions_are_counted_and_the_handed_rules_kept():
    model, _ = advised_dqn()
    log = model.interaction_log
    assert model.interactions == len(log) > 0
    # a rule user hands over its rule with each advice: the kept rules are the handed ones
    kept = model.advice_model.kbs[0].dumps()
    assert all(f"rule {r['rule']['name']}:" in kept for r in log)
    assert all(r["source"] == "rule" for r in log)
    assert 0 < model.reuses < 300
    assert model.interactions + model.reuses <= 300


def test_an_absent_trainer_gives_no_advice_and_the_dqn_acts_alone():
    user = RuleUser(rdr_advice.load(RULES), UserProfile(accuracy=1.0, availability=0.0))
    model, env = advised_dqn(user=user)
    assert model.interactions == 0 and model.reuses == 0
    assert model.replay_buffer.actions[:300, 0, 0].astype(int).tolist() == env.executed


def test_the_same_seed_gives_the_same_advised_run():
    first, _ = advised_dqn(steps=200)
    second, _ = advised_dqn(steps=200)
    assert np.array_equal(first.replay_buffer.actions[:200], second.replay_buffer.actions[:200])
    assert first.interaction_log == second.interaction_log


def test_observations_outside_a_features_range_are_clipped_into_it():
    schema = rdr_advice.load(RULES).schema
    velocity, spin = schema.features[1], schema.features[3]
    rows = observation_rows(np.array([[0.0, 99.0, 0.0, -99.0]]), schema)
    assert rows.tolist() == [[0.0, velocity.high, 0.0, spin.low]]


def test_a_schema_is_needed_to_name_the_observation():
    with pytest.raises(rdr_advice.ConfigError, match=re.escape("pass rules= (a rule file")):
        AdvisedDQN("MlpPolicy", gymnasium.make("CartPole-v1"))


def test_import_rdr_advice_does_not_import_stable_baselines3():
    code = "import sys, rdr_advice, rdr_advice.advised; print('stable_baselines3' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "False"


def test_a_named_features_env_gives_its_schema_to_the_advised_dqn():
    from rdr_advice.wrappers import wrap_for

    kb = rdr_advice.load(RULES)
    env = ExecutedActions(wrap_for(kb, gymnasium.make("CartPole-v1")))
    model = AdvisedDQN("MlpPolicy", env, user=RuleUser(kb, UserProfile(1.0, 1.0)),
                       learning_starts=1000, seed=1)
    model.learn(200)
    assert model.schema == kb.schema and model.interactions > 0
    assert model.replay_buffer.actions[:200, 0, 0].astype(int).tolist() == env.executed
