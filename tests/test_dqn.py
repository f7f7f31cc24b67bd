"""The DQN of the domestic robot: networks, replay, config, advice, determinism, checkpoints,
the planner advisor and the ``train`` command on the robot. Tiny budgets throughout."""

from __future__ import annotations

import json
import math
import pickle
import re
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
import torch

import envs  # noqa: F401  (registers the environments)
from agents.dqn import (DQNAgent, DQNConfig, RobotConfig, build_robot_agent, image_features,
                        resolve_device, robot_spec, run_robot, train_robot)
from agents.factory import ClusterConfig
from agents.networks import NETWORKS, build_q_network, frames_to_tensor
from agents.replay import ReplayBuffer
from rdr_advice.errors import ConfigError, PathError
from rdr_advice.users.robot_oracle import PlannerConfig, RobotOracle, RobotPlanner

ROBOT = "rdr_advice/DomesticRobot-v0"

#: a few gradient steps per episode: short episodes, small batches, learning from step 16
TINY = DQNConfig(max_episode_steps=24, learning_starts=16, batch_size=8, buffer_size=512,
                 target_update_every=20, epsilon_decay_steps=40, num_threads=1)
TINY_ROBOT = RobotConfig(dqn=TINY, clusters=ClusterConfig(n_clusters=2, n_init=2,
                                                          trainer_steps=120))


def _arrays(result):
    """A one-run result's per-episode (steps, rewards, interactions)."""
    return result.steps[0], result.rewards[0], result.interactions[0]


def _frames(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, 64, 64, 3), dtype=np.uint8)


# -- networks ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_each_network_maps_a_batch_of_images_to_one_value_per_action(name):
    net = build_q_network(name, 3)
    out = net(frames_to_tensor(_frames(2), torch.device("cpu")))
    assert out.shape == (2, 3)
    assert torch.isfinite(out).all()


def test_the_sen_network_has_the_papers_layers():
    convs = [m for m in build_q_network("sen", 3).modules() if isinstance(m, torch.nn.Conv2d)]
    assert [(c.out_channels, c.kernel_size) for c in convs] == [(4, (8, 8)), (8, (4, 4)),
                                                                  (16, (2, 2))]
    dense = [m for m in build_q_network("sen", 3).modules() if isinstance(m, torch.nn.Linear)]
    assert [(d.in_features, d.out_features) for d in dense] == [(1024, 256), (256, 3)]


def test_an_unknown_network_is_refused_with_a_suggestion():
    with pytest.raises(ConfigError, match=re.escape("did you mean 'nature'?")):
        DQNConfig(network="natur")


# -- replay --------------------------------------------------------------------------------
def test_replay_pairs_each_frame_with_the_next_and_keeps_the_final_frame_of_an_episode():
    buf = ReplayBuffer(8, (1,), np.random.default_rng(0))
    frame = lambda v: np.array([v], dtype=np.uint8)  # noqa: E731
    buf.begin(frame(10))
    buf.push(0, 1.0, False, frame(11))
    buf.push(1, 2.0, True, frame(12))          # terminal: 12 is the final frame
    buf.begin(frame(20))                       # a new episode takes its own slot
    buf.push(2, 3.0, False, frame(21))
    assert len(buf) == 3
    batch = buf.sample(200)
    pairs = {(int(o[0]), int(n[0]), int(a), float(r), float(t))
             for o, n, a, r, t in zip(batch.obs, batch.next_obs, batch.action, batch.reward,
                                      batch.terminated)}
    assert pairs == {(10, 11, 0, 1.0, 0.0), (11, 12, 1, 2.0, 1.0), (20, 21, 2, 3.0, 0.0)}


def test_replay_overwrites_the_oldest_slots_once_full():
    buf = ReplayBuffer(4, (1,), np.random.default_rng(0))
    buf.begin(np.array([0], dtype=np.uint8))
    for v in range(1, 7):
        buf.push(0, float(v), False, np.array([v], dtype=np.uint8))
    assert len(buf) == 3                       # 4 slots, the newest starts no transition yet
    batch = buf.sample(100)
    assert set(batch.obs[:, 0].tolist()) == {3, 4, 5}
    assert np.array_equal(batch.next_obs[:, 0], batch.obs[:, 0] + 1)


def test_replay_sampling_is_reproducible_from_its_generator():
    def filled(seed):
        buf = ReplayBuffer(64, (64, 64, 3), np.random.default_rng(seed))
        frames = _frames(40)
        buf.begin(frames[0])
        for i in range(1, 40):
            buf.push(i % 3, 0.0, False, frames[i])
        return buf.sample(16).obs.copy()
    assert np.array_equal(filled(5), filled(5))
    assert not np.array_equal(filled(5), filled(6))


def test_replay_refuses_a_push_before_begin_and_sampling_when_empty():
    buf = ReplayBuffer(4, (1,), np.random.default_rng(0))
    with pytest.raises(ConfigError, match="before begin"):
        buf.push(0, 0.0, False, np.zeros(1, dtype=np.uint8))
    with pytest.raises(ConfigError, match="no transition"):
        buf.sample(2)


# -- configuration -------------------------------------------------------------------------
@pytest.mark.parametrize("field, value, message", [
    ("gamma", 1.5, "gamma must be a number in [0, 1]"),
    ("batch_size", 0, "batch_size must be a positive int"),
    ("train_every", 2.0, "train_every must be a positive int"),
    ("buffer_size", 1, "buffer_size must be an int of at least 2"),
    ("learning_rate", -1e-3, "learning_rate must be a positive number"),
    ("loss", "l1", "loss must be one of huber, mse"),
    ("device", "tpu", "device must be one of auto, cpu, cuda"),
    ("activation", "tanh", "activation must be one of relu, linear"),
    ("max_grad_norm", 0, "max_grad_norm must be a positive number or None"),
    ("num_threads", 0, "num_threads must be a positive int or None"),
], ids=lambda v: str(v))
def test_bad_dqn_parameters_are_refused_with_their_name(field, value, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        DQNConfig(**{field: value})


def test_epsilon_falls_linearly_then_stays():
    cfg = DQNConfig(epsilon_start=1.0, epsilon_end=0.1, epsilon_decay_steps=100)
    assert cfg.epsilon(0) == 1.0
    assert math.isclose(cfg.epsilon(50), 0.55)
    assert math.isclose(cfg.epsilon(100), 0.1) and math.isclose(cfg.epsilon(10_000), 0.1)


def test_cuda_is_refused_without_a_gpu_and_auto_falls_back_to_the_cpu():
    if torch.cuda.is_available():
        assert resolve_device("auto").type == "cuda"
        return
    assert resolve_device("auto") == torch.device("cpu")
    with pytest.raises(ConfigError, match="sees no CUDA device"):
        resolve_device("cuda")


def test_image_features_are_the_pooled_grayscale_image_in_unit_range():
    frames = np.zeros((2, 64, 64, 3), dtype=np.uint8)
    frames[1] = 255
    feats = image_features(frames, 4)
    assert feats.shape == (2, 256)
    assert np.allclose(feats[0], 0.0) and np.allclose(feats[1], 1.0)
    with pytest.raises(ConfigError, match="downsample must be a positive int dividing"):
        image_features(frames, 5)


@pytest.mark.parametrize("key, message", [
    ("pi-r", "does not run on the domestic robot"),
    ("rule-half", "does not run on the domestic robot"),
    ("npe-r", "informative advice only"),
])
def test_robot_keys_outside_the_dqns_agents_are_refused(key, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        robot_spec(key)


# -- the advisor ---------------------------------------------------------------------------
def test_the_planner_drives_from_the_start_to_the_target_without_a_collision():
    env = gymnasium.make(ROBOT)
    env.reset(seed=0)
    planner = RobotPlanner.from_env(env)
    for step in range(300):
        _, reward, terminated, truncated, info = env.step(planner.action_at(env.unwrapped.pose))
        assert info["collisions"] == 0
        if terminated:
            break
    assert terminated and reward == 1000.0
    assert step + 1 <= math.ceil(planner.steps_to_go(env.unwrapped.start_pose)) + 2


def test_the_planner_reaches_the_target_from_random_free_poses():
    env = gymnasium.make(ROBOT)
    env.reset(seed=0)
    planner = RobotPlanner.from_env(env)
    rng = np.random.default_rng(3)
    starts = 0
    while starts < 10:
        x, y = rng.uniform(0.4, 7.6, size=2)
        if env.unwrapped.collides(x, y):
            continue
        starts += 1
        env.reset(options={"pose": (x, y, int(rng.integers(12)) * math.pi / 6)})
        for _ in range(300):
            _, _, terminated, truncated, info = env.step(planner.action_at(env.unwrapped.pose))
            if terminated or truncated:
                break
        assert terminated and info["collisions"] == 0, (x, y)


def test_a_fully_accurate_always_available_user_takes_the_dqn_to_the_target():
    cfg = RobotConfig(dqn=DQNConfig(learning_starts=10_000, num_threads=1), accuracy=1.0,
                      availability=1.0)
    steps, reward, interactions = _arrays(run_robot("non-persistent", seed=0, run=0,
                                                    episodes=1, config=cfg))
    assert steps[0] < 60 and reward[0] > 990
    assert interactions[0] == steps[0]          # it advised every step, each counted once


def test_the_planner_config_is_validated():
    with pytest.raises(ConfigError, match="planner cell must be a finite number > 0"):
        PlannerConfig(cell=0)


def test_the_advisor_module_imports_neither_torch_nor_pymunk():
    code = ("import sys, rdr_advice.users.robot_oracle; "
            "print(sorted(m for m in ('torch', 'pymunk', 'envs') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


# -- training, advice, PPR -----------------------------------------------------------------
@pytest.mark.parametrize("key", ["dqn", "npi-r", "bpa-r"])
def test_each_robot_key_trains_and_reports_per_episode_arrays(key):
    calls = []
    steps, reward, interactions = _arrays(run_robot(key, seed=1, run=0, episodes=2,
                                                    config=TINY_ROBOT, progress=calls.append))
    assert calls == [1, 1]  # one increment per finished episode
    assert steps.shape == reward.shape == interactions.shape == (2,)
    assert steps.dtype == np.int64 and interactions.dtype == np.int64
    assert (steps <= 24).all()
    if key == "dqn":
        assert (interactions == 0).all()
    else:
        assert interactions.sum() > 0


def test_training_takes_gradient_steps_and_lowers_the_loss_on_a_fixed_batch():
    agent = build_robot_agent("npi-o", seed=0, config=RobotConfig(dqn=TINY))
    result = agent.train(2)
    assert result.info["updates"] == (48 - 16) // 4 + 1
    torch.manual_seed(0)
    batch = agent.batch_tensors(agent.replay.sample(8))
    batch = tuple(t.clone() for t in batch)
    first = float(agent.learn(*batch))
    for _ in range(30):
        last = float(agent.learn(*batch))
    assert last < 0.5 * first


def test_a_non_persistent_user_is_counted_only_when_it_advises():
    silent = RobotConfig(dqn=TINY, availability=0.0)
    _, _, interactions = _arrays(run_robot("npi-r", seed=2, run=0, episodes=2, config=silent))
    assert (interactions == 0).all()
    agent = build_robot_agent("npi-r", seed=2, config=TINY_ROBOT, log_interactions=True)
    result = agent.train(2)
    assert len(result.interaction_log) == int(result.interactions.sum()) > 0
    # about the realistic availability (0.473) of the 48 steps, never more than the steps
    assert 0 < result.interactions.sum() < 48
    record = result.interaction_log[0]
    assert set(record["state"]) == {"left_distance", "right_distance", "touch"}
    assert record["advice"] in ("forward", "turn_left", "turn_right")


def test_the_bpa_user_advises_each_cluster_at_most_once_and_the_agent_reuses_it():
    agent = build_robot_agent("bpa-o", seed=4, config=TINY_ROBOT)
    result = agent.train(2)
    assert 1 <= result.interactions.sum() <= 2      # k = 2 clusters cover every image
    assert result.reuses.sum() > 0                  # PPR followed the stored advice
    assert (agent.advice_model.advice >= 0).sum() == result.interactions.sum()


def test_the_same_seed_gives_the_same_run_and_another_seed_another():
    first = _arrays(run_robot("bpa-r", seed=7, run=1, episodes=2, config=TINY_ROBOT))
    again = _arrays(run_robot("bpa-r", seed=7, run=1, episodes=2, config=TINY_ROBOT))
    for a, b in zip(first, again):
        assert np.array_equal(a, b)
    a = build_robot_agent("dqn", seed=7, config=TINY_ROBOT)
    b = build_robot_agent("dqn", seed=7, config=TINY_ROBOT)
    c = build_robot_agent("dqn", seed=8, config=TINY_ROBOT)
    a.train(2)
    b.train(2)
    frames = _frames(4)
    assert np.array_equal(a.q_values(frames), b.q_values(frames))
    wa = a.online.state_dict()["head.2.weight"]
    assert not torch.equal(wa, c.online.state_dict()["head.2.weight"])


def test_a_checkpoint_round_trips_through_weights_only_loading(tmp_path):
    agent = build_robot_agent("dqn", seed=3, config=RobotConfig(dqn=TINY))
    agent.train(2)
    path = agent.save(tmp_path / "robot.pt")
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == "rdr-advice-dqn" and raw["steps"] == agent.steps
    other = build_robot_agent("dqn", seed=99, config=RobotConfig(dqn=TINY))
    other.load(path)
    frames = _frames(3)
    assert np.array_equal(agent.q_values(frames), other.q_values(frames))
    assert (other.steps, other.updates, other.episodes) == (agent.steps, agent.updates,
                                                            agent.episodes)
    for key, value in agent.target.state_dict().items():
        assert torch.equal(value, other.target.state_dict()[key])
    other.train(1)                                   # the optimiser state loaded too
    nature = build_robot_agent("dqn", seed=3, config=RobotConfig(dqn=DQNConfig(network="nature")))
    with pytest.raises(ConfigError, match="the checkpoint's network is 'sen'"):
        nature.load(path)


def test_a_bad_checkpoint_is_a_path_error_not_an_unpickling_error(tmp_path):
    agent = build_robot_agent("dqn", seed=3, config=RobotConfig(dqn=TINY))
    good = agent.save(tmp_path / "good.pt").read_bytes()
    cases = {"garbage.pt": b"not a checkpoint", "truncated.pt": good[: len(good) // 2],
             "object.pt": pickle.dumps({"format": ConfigError}, protocol=2)}   # needs a class unpickled
    for name, data in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(PathError, match=re.escape(f"{path}: error: not a rdr-advice DQN "
                                                      "checkpoint (")):
            agent.load(path)
    torch.save({"format": "something else"}, tmp_path / "other.pt")
    with pytest.raises(PathError, match=re.escape(f"{tmp_path / 'other.pt'}: error: not a "
                                                  "rdr-advice DQN checkpoint (no 'format'")):
        agent.load(tmp_path / "other.pt")
    with pytest.raises(FileNotFoundError):
        agent.load(tmp_path / "missing.pt")


def test_the_dqn_refuses_evaluative_users_and_batched_models():
    from rdr_advice.advice import NoAdvice
    from rdr_advice.users import StateUser, UserProfile

    env = gymnasium.make(ROBOT)
    oracle = RobotOracle([env])
    user = StateUser(oracle, UserProfile(1.0, 1.0), "evaluative")
    with pytest.raises(ConfigError, match="informative advice only"):
        DQNAgent(env, seed=0, config=TINY, user=user)
    with pytest.raises(ConfigError, match="a DQNAgent is one run"):
        DQNAgent(env, seed=0, config=TINY, advice_model=NoAdvice(2, 3))


def test_train_robot_gathers_runs_in_order():
    result = train_robot("npi-r", seed=5, runs=[1, 0], episodes=1, config=TINY_ROBOT)
    assert result.runs == (1, 0) and result.steps.shape == (2, 1)
    alone = _arrays(run_robot("npi-r", seed=5, run=0, episodes=1, config=TINY_ROBOT))
    assert np.array_equal(result.steps[1], alone[0])
    assert np.array_equal(result.rewards[1], alone[1])


def test_the_train_command_runs_the_dqn_on_the_robot(tmp_path, capsys):
    from rdr_advice.cli import main

    out = tmp_path / "run"
    code = main(["train", "--env", ROBOT, "--agent", "npi-r", "--episodes", "1", "--seed", "2",
                 "--out", str(out), "--no-progress"])
    assert code == 0
    assert "trained npi-r on rdr_advice/DomesticRobot-v0" in capsys.readouterr().out
    rows = (out / "episodes.csv").read_text().splitlines()
    assert rows[0] == "run,episode,steps,reward,interactions,reuses" and len(rows) == 2
    interactions = int(rows[1].split(",")[4])
    log = (out / "interactions.jsonl").read_text().splitlines()
    assert len(log) == interactions > 0
    assert json.loads(log[0])["source"] == "state"
    assert json.loads((out / "config.json").read_text())["q_learning"]["network"] == "sen"
    assert main(["train", "--env", ROBOT, "--agent", "pi-r", "--episodes", "1"]) == 2
    assert "does not run on the domestic robot" in capsys.readouterr().err


def test_building_an_agent_leaves_torchs_global_generator_alone():
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    build_robot_agent("dqn", seed=0, config=RobotConfig(dqn=TINY))
    assert torch.equal(torch.rand(3), expected)


def test_an_interrupted_robot_run_keeps_the_episodes_that_finished():
    def stop_after_one(n):
        raise KeyboardInterrupt

    agent = build_robot_agent("npi-r", seed=4, run=0, config=TINY_ROBOT)
    with pytest.raises(KeyboardInterrupt) as stopped:
        agent.train(5, progress=stop_after_one)
    agent.env.close()
    result = stopped.value.result
    steps, reward, interactions = _arrays(run_robot("npi-r", seed=4, run=0, episodes=1,
                                                    config=TINY_ROBOT))
    assert result.steps.tolist() == [steps.tolist()]
    assert result.interactions.tolist() == [interactions.tolist()]
