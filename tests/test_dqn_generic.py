"""The generic DQN learners (``dqn-mlp``, ``dqn-cnn``) end to end at tiny budgets: through
``rdr-advice train`` and :func:`agents.factory.build_agent`, on gymnasium's own envs and on a
tiny image env registered here."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import gymnasium
import numpy as np
import pytest

pytest.importorskip("torch")

from agents.dqn import DQNAgent, DQNConfig  # noqa: E402
from agents.factory import build_agent  # noqa: E402
from agents.networks import build_q_network, frames_to_tensor, vectors_to_tensor  # noqa: E402
from agents.protocol import Agent  # noqa: E402
from agents.replay import ReplayBuffer  # noqa: E402
from rdr_advice.agent_names import resolve_agent  # noqa: E402
from rdr_advice.cli import main  # noqa: E402
from rdr_advice.errors import ConfigError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CARTPOLE_RULES = str(ROOT / "examples" / "cartpole.rdr")
IMAGE_ENV = "rdr_test/TinyImage-v0"
#: small enough that a few episodes learn something: a gradient step every 4 of the first steps
TINY = ["--no-progress", "--seed", "3"]


class TinyImage(gymnasium.Env):
    """A 32 x 32 x 3 image of a bar on the left or the right; action 1 is rewarded where the
    bar is on the right. Episodes last 12 steps."""

    observation_space = gymnasium.spaces.Box(0, 255, (32, 32, 3), dtype=np.uint8)
    action_space = gymnasium.spaces.Discrete(2)

    def _obs(self) -> np.ndarray:
        image = np.zeros((32, 32, 3), dtype=np.uint8)
        (image[:, 24:] if self._right else image[:, :8])[...] = 200
        return image

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t, self._right = 0, bool(self.np_random.integers(2))
        return self._obs(), {}

    def step(self, action):
        reward = 1.0 if int(action) == int(self._right) else 0.0
        self._t += 1
        self._right = bool(self.np_random.integers(2))
        return self._obs(), reward, False, self._t >= 12, {}


if IMAGE_ENV not in gymnasium.registry:
    gymnasium.register(IMAGE_ENV, entry_point=TinyImage)


def _train(tmp_path, name: str, *argv: str) -> tuple[int, Path]:
    out = tmp_path / name
    return main(["train", *argv, "--out", str(out), *TINY]), out


def _episodes(out: Path) -> list[dict]:
    with open(out / "episodes.csv", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


# -- end to end through rdr-advice train ----------------------------------------------------
def test_acrobot_trains_the_mlp_dqn_by_default_and_writes_its_episodes(tmp_path, capsys):
    code, out = _train(tmp_path, "acrobot", "--env", "Acrobot-v1", "--agent", "uql",
                       "--episodes", "2")
    assert code == 0
    assert capsys.readouterr().out.startswith("trained uql on Acrobot-v1: 1 run x 2 episodes")
    rows = _episodes(out)
    assert [(r["run"], r["episode"]) for r in rows] == [("0", "0"), ("0", "1")]
    assert all(0 < int(r["steps"]) <= 500 for r in rows)
    config = json.loads((out / "config.json").read_text())
    assert config["q_learning"]["network"] == "mlp"
    assert config["q_learning"]["learning_rate"] == 1e-3


def test_cartpole_with_learner_dqn_mlp_and_a_rule_file_hands_over_rules(tmp_path):
    argv = ["--env", "CartPole-v1", "--learner", "dqn-mlp", "--agent", "rule", "--rules",
            CARTPOLE_RULES, "--episodes", "3", "--runs", "2"]
    code, out = _train(tmp_path, "rule", *argv)
    assert code == 0
    rows = _episodes(out)
    assert [(r["run"], r["episode"]) for r in rows] == [(str(r), str(e)) for r in (0, 1)
                                                         for e in range(3)]
    assert sum(int(r["interactions"]) for r in rows) > 0
    log = [json.loads(line) for line in (out / "interactions.jsonl").read_text().splitlines()]
    assert log and {entry["source"] for entry in log} == {"rule"}
    assert set(log[0]["state"]) == {"cart_position", "cart_velocity", "pole_angle",
                                    "pole_velocity"}
    # the same seed again: the same episodes, step for step
    code, again = _train(tmp_path, "rule-again", *argv)
    assert code == 0
    assert (again / "episodes.csv").read_text() == (out / "episodes.csv").read_text()


def test_the_state_based_user_of_a_rule_file_advises_the_dqn(tmp_path):
    code, out = _train(tmp_path, "npi", "--env", "CartPole-v1", "--learner", "dqn-mlp",
                       "--agent", "non-persistent", "--rules", CARTPOLE_RULES,
                       "--episodes", "2")
    assert code == 0
    rows = _episodes(out)
    assert sum(int(r["interactions"]) for r in rows) > 0
    assert all(int(r["reuses"]) == 0 for r in rows)


def test_the_bpa_agent_keeps_advice_per_cluster_fitted_on_the_trainers_states(tmp_path):
    import dataclasses

    import rdr_advice
    from agents.generic_dqn import build_dqn_run, generic_dqn_config, trainer_vectors
    from rdr_advice.advice import KMeansAdvice

    argv = ["--env", "CartPole-v1", "--learner", "dqn-mlp", "--agent", "bpa-r", "--rules",
            CARTPOLE_RULES, "--episodes", "4"]
    code, out = _train(tmp_path, "bpa", *argv)
    assert code == 0
    rows = _episodes(out)
    assert sum(int(r["interactions"]) for r in rows) > 0
    assert sum(int(r["reuses"]) for r in rows) > 0  # stored advice followed in its clusters
    code, again = _train(tmp_path, "bpa-again", *argv)
    assert (again / "episodes.csv").read_text() == (out / "episodes.csv").read_text()
    # the clusters are k-means of the DQN's own view of states the rule file's trainer visits
    schema = rdr_advice.load(CARTPOLE_RULES).schema
    config = dataclasses.replace(generic_dqn_config("CartPole-v1", "dqn-mlp"),
                                 learning_starts=10_000)
    agent = build_dqn_run("CartPole-v1", resolve_agent("bpa-r"), seed=3, run=0, config=config,
                          rules_path=CARTPOLE_RULES, schema=schema)
    try:
        assert isinstance(agent.advice_model, KMeansAdvice)
        centers = agent.advice_model.centers
        assert centers is not None and centers.shape == (1, 24, 4)
        sample = trainer_vectors(agent, lambda: _cartpole(schema), agent.user.oracle, seed=3,
                                 run=0, steps=200, epsilon=0.1)
        assert sample.shape == (200, 4) and (sample >= 0).all() and (sample <= 1).all()
    finally:
        agent.close()


def _cartpole(schema):
    from agents.generic_dqn import make_generic_env

    return make_generic_env("CartPole-v1", schema)


def test_an_image_env_trains_the_cnn_dqn(tmp_path):
    code, out = _train(tmp_path, "image", "--env", IMAGE_ENV, "--agent", "uql",
                       "--episodes", "3", "--save-agent", str(tmp_path / "saved"))
    assert code == 0
    rows = _episodes(out)
    assert [int(r["steps"]) for r in rows] == [12, 12, 12]
    config = json.loads((out / "config.json").read_text())
    assert config["q_learning"]["network"] == "sen"  # 32 pixels: too small for the Nature CNN
    assert (tmp_path / "saved" / "run-0.pt").is_file()
    saved = json.loads((tmp_path / "saved" / "agent.json").read_text())
    assert saved["kind"] == "dqn" and saved["env"] == IMAGE_ENV


@pytest.mark.parametrize("argv, message", [
    (["--env", IMAGE_ENV, "--learner", "tabular"],
     f"tabular Q-learning over bins takes a vector of features; {IMAGE_ENV}'s observations "
     "are images of shape (32, 32, 3): use dqn-cnn"),
    (["--env", IMAGE_ENV, "--learner", "dqn-mlp"], "use dqn-cnn"),
    (["--env", "CartPole-v1", "--learner", "dqn-cnn"],
     "learner dqn-cnn takes images; CartPole-v1's observations are vectors of shape (4,)"),
    (["--env", "Acrobot-v1", "--learner", "tabular"], "takes at most 4 dims"),
    (["--env", "CartPole-v1", "--learner", "dqn"], "did you mean 'dqn-mlp'?"),
    (["--env", "CartPole-v1", "--learner", "dqn-mlp", "--agent", "pi-r", "--rules",
      CARTPOLE_RULES], "does not run on the generic DQN"),
    (["--env", "Acrobot-v1", "--agent", "uql", "--log-states", "5", "--out", "unused"],
     "the tabular learner (not dqn-mlp on Acrobot-v1)"),
    (["--env", IMAGE_ENV, "--agent", "npi-r"], "images without named features"),
], ids=["tabular on images", "mlp on images", "cnn on vectors", "tabular on 6 dims",
        "unknown learner", "persistent", "log-states", "advice on images"])
def test_a_learner_that_does_not_fit_is_an_error_exit_2(argv, message, capsys):
    base = ["train", "--agent", "uql", "--episodes", "1", "--no-progress"]
    assert main(base + argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_saved_generic_dqn_is_distilled_into_rules(tmp_path, capsys):
    saved = tmp_path / "saved"
    code, _ = _train(tmp_path, "acrobot", "--env", "Acrobot-v1", "--agent", "uql",
                     "--episodes", "1", "--save-agent", str(saved))
    assert code == 0 and (saved / "run-0.pt").is_file()
    rules = tmp_path / "acrobot.rdr"
    assert main(["distil", "--agent", str(saved), "--out", str(rules), "--episodes", "1"]) == 0
    assert "fidelity" in capsys.readouterr().out
    assert rules.read_text().count("rule ") >= 1


# -- the builder and the pieces -------------------------------------------------------------
def test_build_agent_returns_an_agent_whose_runs_follow_one_another():
    agent = build_agent("CartPole-v1", resolve_agent("uql"), seed=1, runs=[2, 5],
                        learner="dqn-mlp", config={"learning_starts": 32, "batch_size": 8})
    assert isinstance(agent, Agent)
    try:
        result = agent.train(2)
    finally:
        agent.close()
    assert result.runs == (2, 5) and result.steps.shape == (2, 2)
    assert result.info["config"]["batch_size"] == 8
    with pytest.raises(ConfigError, match="trained already"):
        agent.train(1)


def test_the_cnn_dqn_learns_on_images_of_another_size():
    agent = build_agent(IMAGE_ENV, resolve_agent("uql"), seed=0, runs=1,
                        config={"learning_starts": 8, "batch_size": 4, "train_every": 2})
    try:
        result = agent.train(2)
    finally:
        agent.close()
    assert result.info["updates"] == [(24 - 8) // 2 + 1]
    assert result.info["config"]["network"] == "sen"


def test_build_agent_keeps_the_tabular_learner_for_a_small_box():
    agent = build_agent("CartPole-v1", resolve_agent("uql"), seed=0, runs=1,
                        rules_path=CARTPOLE_RULES)
    try:
        assert agent.train(1).q.ndim == 3  # Q-tables: the tabular agent
    finally:
        agent.close()


def test_the_mlp_scales_finite_ranges_to_the_unit_interval_and_leaves_the_rest():
    net = build_q_network("mlp", 2, input_shape=(2,), low=[-2.0, -np.inf],
                          high=[2.0, np.inf])
    x = vectors_to_tensor(np.array([[2.0, 7.0], [-2.0, -7.0]]), net.offset.device)
    scaled = (x - net.offset) * net.scale
    assert scaled.tolist() == [[1.0, 7.0], [0.0, -7.0]]


@pytest.mark.parametrize("name, shape", [("nature", (84, 84, 3)), ("nature", (36, 40, 1)),
                                         ("sen", (32, 32, 3)), ("sen", (8, 12, 4))])
def test_the_image_networks_take_images_of_other_sizes(name, shape):
    import torch

    net = build_q_network(name, 3, input_shape=shape)
    frames = np.zeros((2, *shape), dtype=np.uint8)
    assert net(frames_to_tensor(frames, torch.device("cpu"))).shape == (2, 3)


def test_an_image_too_small_for_the_nature_cnn_is_refused():
    with pytest.raises(ConfigError, match=re.escape("images of 32 x 32 x 3 are too small")):
        build_q_network("nature", 2, input_shape=(32, 32, 3))


def test_the_replay_stores_float_vectors():
    buf = ReplayBuffer(8, (3,), np.random.default_rng(0), dtype=np.float32)
    buf.begin(np.array([0.25, -1.5, 3.0]))
    buf.push(1, 1.0, True, np.array([0.5, -2.5, 4.0]))
    batch = buf.sample(4)
    assert batch.obs.dtype == np.float32
    assert batch.obs[0].tolist() == [0.25, -1.5, 3.0]
    assert batch.next_obs[0].tolist() == [0.5, -2.5, 4.0]
    with pytest.raises(ConfigError, match="uint8 images or float32 vectors"):
        ReplayBuffer(8, (3,), np.random.default_rng(0), dtype=np.int64)


def test_a_network_that_does_not_take_the_observations_is_refused():
    env = gymnasium.make("Acrobot-v1")
    with pytest.raises(ConfigError, match=re.escape(
            "network 'sen' does not take the environment's observations (vectors of shape "
            "(6,)); vectors take mlp")):
        DQNAgent(env, seed=0, config=DQNConfig())
    env.close()
