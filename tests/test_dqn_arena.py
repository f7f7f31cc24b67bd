"""The [SEN] setting of the robot's DQN: the arena's decisions, the multiplicative epsilon, reuse
in the random branch, the unsilenced trainer and its true action, heading-keeping cluster
features, greedy evaluation and the named set-ups. Tiny budgets throughout."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import gymnasium
import numpy as np
import pytest

import envs
from agents.dqn import (ARENA_ENV, PAPER_ROBOT, ROBOT_SETUPS, DQNAgent, DQNConfig, RobotConfig,
                        build_robot_agent, cluster_vectors, pose_features, robot_setup, run_robot,
                        train_robot, trainer_images)
from agents.factory import ClusterConfig
from agents.streams import run_int_seed
from agents.tabular import TrainingResult
from rdr_advice.advice import KMeansAdvice, NoAdvice, States
from rdr_advice.errors import ConfigError
from rdr_advice.ppr import PPRConfig
from rdr_advice.users import StateUser, UserProfile
from rdr_advice.users.robot_oracle import RobotOracle

LIMIT = 80  # world steps per episode in these tests

#: the paper set-up with a few gradient steps per episode and a small trainer sample
TINY = replace(PAPER_ROBOT,
               dqn=replace(PAPER_ROBOT.dqn, max_episode_steps=LIMIT, learning_starts=16,
                           batch_size=8, buffer_size=512, target_update_every=20),
               clusters=ClusterConfig(n_clusters=2, n_init=2, trainer_steps=60))
ONE_CLUSTER = ClusterConfig(n_clusters=1, n_init=1, trainer_steps=20)


def _level(features) -> float:
    return min(features["left_distance"], features["right_distance"]) * 0.15


# -- the named set-ups ---------------------------------------------------------------------
def test_the_named_set_ups_are_ours_unchanged_and_the_sen_codes():
    assert set(ROBOT_SETUPS) == {"ours", "paper", "sen-dqn"}  # sen-dqn: tests/test_sen_dqn.py
    assert ROBOT_SETUPS["ours"] == RobotConfig()
    assert RobotConfig().env_id == "rdr_advice/DomesticRobot-v0"
    paper = ROBOT_SETUPS["paper"]
    assert paper is PAPER_ROBOT and paper.env_id == ARENA_ENV == envs.ARENA_ID
    assert (paper.reuse, paper.silence_covered, paper.store_true_action) == (
        "random-branch", False, True)
    assert paper.ppr == PPRConfig(psi=0.8, schedule="entry-step", decay=0.05)
    assert paper.dqn.epsilon_schedule == "episode-multiplicative"
    assert (paper.dqn.epsilon_start, paper.dqn.epsilon_decay, paper.dqn.epsilon_end) == (
        1.0, 0.99, 0.01)
    assert paper.clusters.n_clusters == 2 and paper.cluster_features == "pose"
    assert paper.episodes == 500
    assert robot_setup("paper", k=8).clusters.n_clusters == 8
    assert robot_setup("paper", k=32) == paper.with_k(32)
    with pytest.raises(ConfigError, match=re.escape("did you mean 'paper'?")):
        robot_setup("papers")


@pytest.mark.parametrize("kwargs, message", [
    ({"env_id": "rdr_advice/DomesticRobotArena-v1"}, "did you mean 'rdr_advice/DomesticRobotArena-v0'"),
    ({"env_id": ARENA_ENV, "random_layout": True}, "random_layout draws rooms"),
    ({"reuse": "always"}, "reuse must be one of before-policy, random-branch"),
    ({"cluster_features": "rgb"}, "cluster_features must be one of gray, pose"),
    ({"silence_covered": 0}, "silence_covered must be True or False"),
    ({"episodes": 0}, "episodes must be a positive int"),
], ids=["env-typo", "random-arena", "reuse", "features", "silence", "episodes"])
def test_bad_robot_options_are_refused(kwargs, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        RobotConfig(**kwargs)


# -- epsilon -------------------------------------------------------------------------------
def test_the_multiplicative_epsilon_falls_by_099_per_episode_to_its_floor():
    cfg = DQNConfig(epsilon_schedule="episode-multiplicative", epsilon_end=0.01)
    assert cfg.epsilon(5000, 0) == 1.0                       # steps do not count
    assert cfg.epsilon(0, 1) == 0.99
    assert cfg.epsilon(0, 10) == pytest.approx(0.99 ** 10)
    assert cfg.epsilon(0, 458) > 0.01 and cfg.epsilon(0, 459) == 0.01 == cfg.epsilon(0, 10**4)
    assert DQNConfig().epsilon(15_000, 99) == pytest.approx(0.525)   # linear: steps only
    agent = build_robot_agent("dqn", seed=0, config=TINY)
    agent.train(3)
    assert agent.epsilon() == pytest.approx(0.99 ** 3)
    with pytest.raises(ConfigError, match="epsilon_schedule must be one of linear"):
        DQNConfig(epsilon_schedule="exponential")


# -- decisions and world steps -------------------------------------------------------------
def test_the_agent_acts_and_learns_only_at_decisions_and_reports_world_steps():
    config = replace(TINY, accuracy=1.0, availability=1.0)
    agent = build_robot_agent("npi-o", seed=1, config=config, log_interactions=True)
    result = agent.train(2)
    decisions = result.info["agent_steps"]
    assert result.steps.tolist() == [[LIMIT, LIMIT]] or result.rewards.max() > 900
    assert int(result.steps.sum()) == result.info["world_steps"] > decisions
    assert len(agent.replay) == decisions                   # one transition per decision
    assert result.info["updates"] == (decisions - 16) // 4 + 1
    # an always-available user is asked at every decision, and every one sees an obstacle
    assert int(result.interactions.sum()) == decisions == len(result.interaction_log)
    assert all(_level(r["state"]) < 0.1012 for r in result.interaction_log)
    agent.close()


# -- reuse ---------------------------------------------------------------------------------
def _prefilled(reuse: str, epsilon: float, action: int = 1) -> DQNAgent:
    """A bpa agent whose one cluster holds ``action``, reused with probability 1, and whose
    user never advises."""
    config = replace(TINY, reuse=reuse, availability=0.0, clusters=ONE_CLUSTER,
                     ppr=PPRConfig(psi=1.0, schedule="constant"),
                     dqn=replace(TINY.dqn, epsilon_schedule="linear", epsilon_start=epsilon,
                                 epsilon_end=epsilon))
    agent = build_robot_agent("bpa-o", seed=2, config=config)
    frame = np.zeros((1, 64, 64, 3), dtype=np.uint8)
    agent.advice_model.record(np.zeros(1, dtype=np.int64),
                              States(1, vector=cluster_vectors(frame, "pose")),
                              np.array([action]))
    return agent


@pytest.mark.parametrize("reuse, epsilon, all_reused", [
    ("random-branch", 0.0, False), ("random-branch", 1.0, True),
    ("before-policy", 0.0, True), ("before-policy", 1.0, True),
], ids=["random-branch-greedy", "random-branch-exploring", "before-policy-greedy",
        "before-policy-exploring"])
def test_random_branch_reuse_follows_stored_advice_only_when_exploring(reuse, epsilon,
                                                                        all_reused):
    agent = _prefilled(reuse, epsilon)
    result = agent.train(1)
    decisions = result.info["agent_steps"]
    assert result.reuses[0, 0] == (decisions if all_reused else 0)
    # the probability of following the stored advice: psi, times epsilon in the random branch
    expected = 1.0 if reuse == "before-policy" else epsilon
    assert result.reuse_probability[0, 0] == pytest.approx(expected)
    agent.close()


def test_the_entry_step_rates_fall_per_decision_and_restart_when_advised():
    config = replace(TINY, clusters=ONE_CLUSTER, accuracy=1.0, availability=1.0)
    agent = build_robot_agent("bpa-o", seed=3, config=config)
    agent.train(1)
    # advised at every decision: 0.8 again, then the decision's own -0.05
    assert agent.ppr.rates(0)[0] == pytest.approx(0.75)
    agent.user.profile = UserProfile(1.0, 0.0)             # the trainer leaves
    for _ in range(3):
        before, rate = agent.steps, agent.ppr.rates(0)[0]
        agent.train(1)
        decisions = agent.steps - before
        assert agent.ppr.rates(0)[0] == pytest.approx(max(rate - 0.05 * decisions, 0.0))
    agent.close()


# -- the trainer ---------------------------------------------------------------------------
def test_the_sen_trainer_is_not_silenced_on_covered_clusters():
    unsilenced = replace(TINY, accuracy=1.0, availability=1.0)
    result = run_robot("bpa-o", seed=4, run=0, episodes=1, config=unsilenced)
    assert int(result.interactions.sum()) == result.info["agent_steps"]
    silenced = replace(unsilenced, silence_covered=True)
    result = run_robot("bpa-o", seed=4, run=0, episodes=1, config=silenced)
    assert 1 <= int(result.interactions.sum()) <= 2        # once per cluster of k = 2


@pytest.mark.parametrize("store", [True, False], ids=["true-action", "executed-action"])
def test_the_stored_action_is_the_trainers_true_one_before_the_noise(store):
    config = replace(TINY, accuracy=0.0, availability=1.0, clusters=ONE_CLUSTER,
                     store_true_action=store)
    agent = build_robot_agent("bpa-o", seed=5, config=config, log_interactions=True)
    result = agent.train(1)
    log = result.interaction_log
    assert len(log) == result.info["agent_steps"]
    names = agent.action_names
    kept = int(agent.advice_model.advice[0, 0])
    if store:
        assert all(r["stored"] != r["advice"] for r in log)   # accuracy 0: always wrong
        assert names[kept] == log[-1]["stored"]
    else:
        assert "stored" not in log[-1] and names[kept] == log[-1]["advice"]
    agent.close()


def test_storing_the_true_action_needs_a_user_that_reports_it():
    env = gymnasium.make(ARENA_ENV)
    user = StateUser(RobotOracle([env]), UserProfile(1.0, 1.0))
    model = KMeansAdvice(1, 1, 3)
    with pytest.raises(ConfigError, match="report_true_action=True"):
        DQNAgent(env, seed=0, config=TINY.dqn, advice_model=model, user=user,
                 store_true_action=True)
    DQNAgent(env, seed=0, config=TINY.dqn, advice_model=NoAdvice(1, 3), user=user,
             store_true_action=True)  # nothing is stored: fine


# -- cluster features ----------------------------------------------------------------------
def test_pose_features_read_the_robots_position_and_heading_from_the_image():
    env = envs.domestic_robot.DomesticRobotEnv(world="arena", reflex=False)
    for k in range(12):
        heading = k * math.pi / 6
        obs, _ = env.reset(options={"pose": (0.2, -0.1, heading)})
        col, row, cos, sin = pose_features(obs[None])[0]
        assert col == pytest.approx((0.2 + 0.5) * 64 / 63, abs=0.03)
        assert row == pytest.approx((0.5 + 0.1) * 64 / 63, abs=0.03)
        assert 2 * cos - 1 == pytest.approx(math.cos(heading), abs=0.07)
        assert 2 * sin - 1 == pytest.approx(math.sin(heading), abs=0.07)
    assert envs.domestic_robot.ROBOT_COLOUR == (30, 70, 210)
    assert envs.domestic_robot.NOSE_COLOUR == (255, 255, 255)
    with pytest.raises(ConfigError, match="cluster features must be one of gray, pose"):
        cluster_vectors(obs[None], "rgb")


def test_k_means_clusters_of_pose_features_depend_on_the_heading_and_gray_ones_hardly():
    images = trainer_images(PAPER_ROBOT, seed=0, run=0, steps=300, epsilon=0.1)
    env = envs.domestic_robot.DomesticRobotEnv(world="arena", reflex=False)
    rng = np.random.default_rng(0)
    poses = []
    while len(poses) < 40:
        x, y = rng.uniform(-0.45, 0.45, size=2)
        if not env.collides(x, y):
            poses.append((x, y))
    split = {}
    for kind in ("gray", "pose"):
        model = KMeansAdvice(1, 2, 3, n_init=4)
        model.fit_run(0, cluster_vectors(images, kind), run_int_seed(0, 0, "clusters"))
        split[kind] = 0
        for x, y in poses:
            frames = np.stack([env.reset(options={"pose": (x, y, k * math.pi / 6)})[0]
                               for k in range(12)])
            vectors = cluster_vectors(frames, kind)
            centres = model.centers[0]
            nearest = ((vectors[:, None, :] - centres[None]) ** 2).sum(axis=2).argmin(axis=1)
            split[kind] += len(set(nearest.tolist())) > 1
    assert split["pose"] == len(poses)       # every position: its headings in both clusters
    assert split["gray"] <= 4                # pooled grayscale: nearly never


# -- greedy evaluation, results, determinism -----------------------------------------------
def test_greedy_evaluation_adds_its_fields_and_leaves_the_training_alone():
    plain = run_robot("bpa-r", seed=6, run=0, episodes=4, config=TINY)
    graded = run_robot("bpa-r", seed=6, run=0, episodes=4, config=TINY, greedy_every=2)
    assert isinstance(graded, TrainingResult)
    assert plain.greedy_at == () and plain.greedy_steps.shape == (1, 0)
    assert graded.greedy_at == (2, 4)
    assert graded.greedy_steps.shape == graded.greedy_rewards.shape == (1, 2)
    assert graded.greedy_steps.dtype == np.int64 and (graded.greedy_steps <= LIMIT).all()
    assert (graded.greedy_steps > 0).all()
    for name in ("steps", "rewards", "interactions", "reuses", "reuse_probability"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(graded, name))
    assert graded.reuse_probability.shape == (1, 4)
    dqn = run_robot("dqn", seed=6, run=0, episodes=2, config=TINY)
    assert np.isnan(dqn.reuse_probability).all()        # no advice model: nothing held


def test_the_same_seed_gives_the_same_paper_run_and_another_seed_another():
    def run(seed):
        r = run_robot("bpa-r", seed=seed, run=1, episodes=3, config=TINY, greedy_every=3)
        return [r.steps, r.rewards, r.interactions, r.reuses, r.reuse_probability,
                r.greedy_steps, r.greedy_rewards]
    first, again, other = run(8), run(8), run(9)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, b) for a, b in zip(first, other))


def test_train_robot_gathers_paper_runs_with_their_greedy_fields():
    result = train_robot("npi-r", seed=5, runs=[1, 0], episodes=2, config=TINY, greedy_every=1)
    assert result.runs == (1, 0) and result.greedy_at == (1, 2)
    assert result.greedy_steps.shape == (2, 2) and result.reuse_probability.shape == (2, 2)
    alone = run_robot("npi-r", seed=5, run=0, episodes=2, config=TINY, greedy_every=1)
    np.testing.assert_array_equal(result.steps[1], alone.steps[0])
    np.testing.assert_array_equal(result.greedy_rewards[1], alone.greedy_rewards[0])
    assert run_robot("npi-r", seed=5, run=0, episodes=1, config=TINY, k=8).steps.shape == (1, 1)
