"""Mountain car: gymnasium's dynamics, the episode limit, features and the vectorised batch."""

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import envs  # noqa: F401  (registers the ids)
from envs import InvalidActionError, ResetNeededError
from envs.mountain_car import SCHEMA, MountainCarEnv, MountainCarVectorEnv
from rdr_advice.errors import ConfigError

ID = "rdr_advice/MountainCar-v0"


def pumping_actions(rng, velocities, explore=0.1):
    """Push along the velocity (reaches the goal in ~90-190 steps), with random actions mixed
    in so that episodes also run long."""
    greedy = np.where(np.asarray(velocities) >= 0, 2, 0)
    random = rng.integers(0, 3, size=np.shape(greedy))
    return np.where(rng.random(np.shape(greedy)) < explore, random, greedy)


def test_the_registered_env_is_truncated_at_1000_steps():
    env = gym.make(ID)
    assert env.spec.max_episode_steps == 1000
    env.reset(seed=0)
    for step in range(1, 1001):
        _, reward, terminated, truncated, _ = env.step(1)
        assert reward == -1.0 and not terminated
        assert truncated == (step == 1000)


def test_starts_are_uniform_in_minus_0_6_to_minus_0_4_with_zero_velocity():
    env = MountainCarEnv()
    env.reset(seed=3)
    starts = np.array([env.reset()[1]["features"]["position"] for _ in range(2000)])
    velocities = {env.reset()[1]["features"]["velocity"] for _ in range(20)}
    assert starts.min() >= -0.6 and starts.max() < -0.4
    assert abs(starts.mean() + 0.5) < 0.01
    assert np.histogram(starts, bins=4, range=(-0.6, -0.4))[0].min() > 400
    assert velocities == {0.0}


def test_same_seed_gives_the_same_starts_as_gymnasium():
    ours, theirs = MountainCarEnv(), gym.make("MountainCar-v0").unwrapped
    for seed in range(5):
        obs, info = ours.reset(seed=seed)
        ref, _ = theirs.reset(seed=seed)
        assert info["features"]["position"] == theirs.state[0]
        np.testing.assert_array_equal(obs, ref)


def test_steps_match_gymnasium_exactly_over_many_episodes():
    ours = gym.make(ID, max_episode_steps=200)
    theirs = gym.make("MountainCar-v0")  # gymnasium's own, 200 steps
    rng = np.random.default_rng(0)
    episodes = terminations = 0
    while episodes < 12:
        obs, info = ours.reset(seed=episodes)
        ref, _ = theirs.reset(seed=episodes)
        done = False
        while not done:
            action = int(pumping_actions(rng, info["features"]["velocity"]))
            obs, reward, terminated, truncated, info = ours.step(action)
            ref, ref_reward, ref_terminated, ref_truncated, _ = theirs.step(action)
            np.testing.assert_array_equal(obs, ref)
            state = theirs.unwrapped.state
            assert (info["features"]["position"], info["features"]["velocity"]) == (
                float(state[0]), float(state[1]))
            assert (reward, terminated, truncated) == (ref_reward, ref_terminated, ref_truncated)
            done = terminated or truncated
            terminations += terminated
        episodes += 1
    assert terminations > 3  # the goal was reached in several episodes, not only timeouts


def test_features_are_python_floats_within_the_schema_on_every_step():
    env = gym.make(ID)
    obs, info = env.reset(seed=1)
    rng = np.random.default_rng(1)
    seen_max_speed = False
    for _ in range(1000):
        assert SCHEMA.check(info["features"]) == info["features"]
        assert all(type(v) is float for v in info["features"].values())
        seen_max_speed |= abs(info["features"]["velocity"]) == 0.07
        obs, _, terminated, truncated, info = env.step(int(pumping_actions(rng, obs[1], 0.0)))
        if terminated or truncated:
            obs, info = env.reset()
    assert env.unwrapped.schema is SCHEMA
    assert SCHEMA.actions == ("push_left", "do_nothing", "push_right")


def test_the_left_wall_stops_the_car_inelastically():
    env = MountainCarEnv()
    _, info = env.reset(seed=0, options={"low": 0.0, "high": 0.0})
    positions = []
    for _ in range(60):  # rolling and pushing left from x = 0 ends against the wall
        _, _, _, _, info = env.step(0)
        positions.append(info["features"]["position"])
        if positions[-1] == -1.2:
            break
    assert info["features"] == {"position": -1.2, "velocity": 0.0}
    assert min(positions[:-1]) > -1.2


@pytest.mark.parametrize("options", [{"low": -1.5}, {"high": 0.7}, {"low": -0.3, "high": -0.5},
                                     {"low": "a"}], ids=["low<-1.2", "high>0.6", "low>high",
                                                         "not-a-number"])
def test_bad_reset_bounds_are_rejected(options):
    with pytest.raises(ConfigError, match="reset option|reset options"):
        MountainCarEnv().reset(seed=0, options=options)


# -- vectorised ---------------------------------------------------------------------------------
def test_make_vec_returns_the_numpy_vector_env_with_the_registry_limit():
    vec = gym.make_vec(ID, num_envs=7, vectorization_mode="vector_entry_point")
    assert isinstance(vec, MountainCarVectorEnv)
    assert vec.num_envs == 7 and vec.max_episode_steps == 1000
    assert vec.single_action_space == gym.spaces.Discrete(3)
    assert vec.observation_space.shape == (7, 2)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    obs, info = vec.reset(seed=0)
    assert obs.shape == (7, 2) and obs.dtype == np.float32
    assert set(info["features"]) == {"position", "velocity"}
    assert info["_features"].all()


def test_one_car_batch_replays_gymnasium_episodes_with_the_same_seed():
    vec = gym.make_vec(ID, num_envs=1, vectorization_mode="vector_entry_point",
                       max_episode_steps=150)
    ref = gym.make("MountainCar-v0", max_episode_steps=150)
    rng = np.random.default_rng(2)
    vec.reset(seed=11)
    ref.reset(seed=11)
    ended, episodes, terminations = False, 0, 0
    for _ in range(3000):
        action = pumping_actions(rng, vec.velocity)
        obs, reward, terminated, truncated, _ = vec.step(action)
        if ended:  # NEXT_STEP autoreset: gymnasium's env is reset by hand, with its own RNG
            ref_obs, _ = ref.reset()
            assert reward[0] == 0.0 and not terminated[0] and not truncated[0]
            episodes += 1
        else:
            ref_obs, ref_reward, ref_term, ref_trunc, _ = ref.step(int(action[0]))
            assert (reward[0], terminated[0], truncated[0]) == (ref_reward, ref_term, ref_trunc)
            terminations += ref_term
        state = ref.unwrapped.state
        assert abs(vec.position[0] - state[0]) <= 1e-9
        assert abs(vec.velocity[0] - state[1]) <= 1e-9
        np.testing.assert_array_equal(obs[0], ref_obs)
        ended = bool(terminated[0] or truncated[0])
    assert episodes >= 15 and terminations >= 5


def test_a_batch_matches_gymnasium_car_by_car_for_the_same_starts_and_actions():
    n = 16
    vec = MountainCarVectorEnv(num_envs=n, max_episode_steps=140)
    refs = [gym.make("MountainCar-v0", max_episode_steps=140) for _ in range(n)]
    vec.reset(seed=5)
    for i, ref in enumerate(refs):
        ref.reset(seed=i)
        ref.unwrapped.state = np.array([vec.position[i], 0.0])  # the same start
    rng = np.random.default_rng(5)
    ended = np.zeros(n, dtype=bool)
    resets = terminations = 0
    for _ in range(700):
        actions = pumping_actions(rng, vec.velocity)
        obs, reward, terminated, truncated, info = vec.step(actions)
        for i, ref in enumerate(refs):
            if ended[i]:
                ref.reset()
                ref.unwrapped.state = np.array([vec.position[i], 0.0])  # the batch's new start
                assert vec.velocity[i] == 0.0 and reward[i] == 0.0
                resets += 1
                ref_obs = np.array(ref.unwrapped.state, dtype=np.float32)
            else:
                ref_obs, ref_reward, ref_term, ref_trunc, _ = ref.step(int(actions[i]))
                assert (reward[i], terminated[i], truncated[i]) == (ref_reward, ref_term,
                                                                    ref_trunc)
                terminations += ref_term
            state = ref.unwrapped.state
            assert abs(vec.position[i] - state[0]) <= 1e-9
            assert abs(vec.velocity[i] - state[1]) <= 1e-9
            np.testing.assert_array_equal(obs[i], ref_obs)
        np.testing.assert_array_equal(info["features"]["position"], vec.position)
        ended = terminated | truncated
    assert resets > 40 and terminations > 20


def test_the_vector_env_truncates_each_car_at_1000_steps_then_autoresets():
    vec = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    idle = np.ones(3, dtype=np.int64)
    for step in range(1, 1001):
        _, reward, terminated, truncated, _ = vec.step(idle)
        assert not terminated.any()
        assert truncated.all() == (step == 1000) and truncated.any() == (step == 1000)
    obs, reward, terminated, truncated, info = vec.step(idle)
    assert (reward == 0.0).all() and not terminated.any() and not truncated.any()
    assert (obs[:, 1] == 0.0).all() and (obs[:, 0] >= -0.6).all() and (obs[:, 0] < -0.4).all()
    assert (vec.elapsed_steps == 0).all()


def test_same_step_autoreset_reports_the_final_observation():
    vec = MountainCarVectorEnv(num_envs=4, max_episode_steps=5,
                               autoreset_mode=AutoresetMode.SAME_STEP)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    vec.reset(seed=0)
    idle = np.ones(4, dtype=np.int64)
    for _ in range(4):
        _, _, _, truncated, info = vec.step(idle)
        assert "final_obs" not in info and not truncated.any()
    before = vec.position.copy(), vec.velocity.copy()
    obs, reward, terminated, truncated, info = vec.step(idle)
    assert truncated.all() and (reward == -1.0).all()
    assert info["_final_obs"].all() and (vec.elapsed_steps == 0).all()
    assert (obs[:, 1] == 0.0).all()  # already the new starts
    final = np.stack(info["final_obs"])
    assert final.shape == (4, 2) and not np.array_equal(final, obs)
    moved = info["final_info"]["features"]["position"]
    assert np.all(np.abs(moved - before[0]) < 0.01) and (moved != vec.position).all()


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.uint8], ids=str)
def test_any_integer_action_dtype_gives_the_same_step(dtype):
    results = []
    for actions in (np.array([0, 1, 2], dtype=np.int64), np.array([0, 1, 2], dtype=dtype)):
        vec = MountainCarVectorEnv(num_envs=3)
        vec.reset(seed=0, options={"positions": [-0.5, -0.5, -0.5]})
        vec.step(actions)
        results.append(vec.velocity.copy())
    np.testing.assert_array_equal(results[0], results[1])
    assert results[1][0] < results[1][1] < results[1][2]


def test_reset_accepts_given_start_positions():
    vec = MountainCarVectorEnv(num_envs=3)
    obs, _ = vec.reset(seed=0, options={"positions": [-0.5, -1.0, 0.2]})
    np.testing.assert_array_equal(vec.position, [-0.5, -1.0, 0.2])
    with pytest.raises(ConfigError, match=re.escape("must have shape (3,)")):
        vec.reset(options={"positions": [-0.5]})


@pytest.mark.parametrize("actions", [np.array([0, 1]), np.array([0, 1, 3]),
                                     np.array([0.0, 1.0, 2.0]), np.array([-1, 0, 0]),
                                     [[0, 1, 2]]],
                         ids=["too-short", "value-3", "float-dtype", "negative", "2d"])
def test_the_vector_env_rejects_bad_actions(actions):
    vec = MountainCarVectorEnv(num_envs=3)
    vec.reset(seed=0)
    with pytest.raises(InvalidActionError, match="Discrete\\(3\\)|shape \\(3,\\)"):
        vec.step(actions)


def test_the_vector_env_refuses_to_step_before_reset_and_bad_arguments():
    with pytest.raises(ResetNeededError, match=re.escape("call reset() before step()")):
        MountainCarVectorEnv(num_envs=2).step(np.zeros(2, dtype=np.int64))
    with pytest.raises(ConfigError, match="num_envs"):
        MountainCarVectorEnv(num_envs=0)
    with pytest.raises(ConfigError, match="autoreset_mode"):
        MountainCarVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.DISABLED)


def test_the_vector_env_renders_one_frame_per_car():
    vec = MountainCarVectorEnv(num_envs=2, render_mode="rgb_array")
    vec.reset(seed=0, options={"positions": [-0.9, 0.3]})
    frames = vec.render()
    assert len(frames) == 2 and frames[0].shape == (400, 600, 3)
    assert not np.array_equal(frames[0], frames[1])


# -- per-car seeds and the manual-reset fast path (advance / restart) ---------------------------
def test_per_car_seeds_give_each_car_the_starts_of_gymnasium_seeded_alike():
    seeds = [3, 14, 15, 92]
    vec = MountainCarVectorEnv(num_envs=4, max_episode_steps=5)
    vec.reset(options={"seeds": seeds})
    refs = [gym.make("MountainCar-v0").unwrapped for _ in seeds]
    for ref, seed in zip(refs, seeds):
        ref.reset(seed=seed)
    for episode in range(3):
        np.testing.assert_array_equal(vec.position, [ref.state[0] for ref in refs])
        for _ in range(5):
            vec.advance(np.ones(4, dtype=np.int64))
        vec.restart(np.ones(4, dtype=bool))
        for ref in refs:
            ref.reset()


def test_a_seeded_car_runs_the_same_whatever_the_batch_around_it():
    seed = np.random.SeedSequence(1234, spawn_key=(7,))
    alone = MountainCarVectorEnv(num_envs=1, max_episode_steps=130)
    batch = MountainCarVectorEnv(num_envs=5, max_episode_steps=130)
    alone.reset(options={"seeds": [seed]})
    batch.reset(options={"seeds": [11, 12, seed, 13, 14]})
    rng = np.random.default_rng(0)
    restarts = 0
    for _ in range(600):
        action = pumping_actions(rng, alone.velocity)
        actions = pumping_actions(rng, batch.velocity)
        actions[2] = action[0]
        _, term_a, trunc_a = alone.advance(action)
        _, term_b, trunc_b = batch.advance(actions)
        assert (term_a[0], trunc_a[0]) == (term_b[2], trunc_b[2])
        assert (alone.position[0], alone.velocity[0]) == (batch.position[2], batch.velocity[2])
        alone.restart(term_a | trunc_a)
        batch.restart(term_b | trunc_b)
        restarts += bool(term_a[0] or trunc_a[0])
    assert restarts >= 4


def test_advance_then_restart_is_a_same_step_autoreset_step():
    stepped = MountainCarVectorEnv(num_envs=6, max_episode_steps=140,
                                   autoreset_mode=AutoresetMode.SAME_STEP)
    advanced = MountainCarVectorEnv(num_envs=6, max_episode_steps=140)
    stepped.reset(seed=9)
    advanced.reset(seed=9)
    rng = np.random.default_rng(9)
    ends = 0
    for _ in range(500):
        actions = pumping_actions(rng, advanced.velocity)
        _, reward, terminated, truncated, info = stepped.step(actions)
        adv_reward, adv_terminated, adv_truncated = advanced.advance(actions)
        np.testing.assert_array_equal(adv_reward, reward)
        np.testing.assert_array_equal(adv_terminated, terminated)
        np.testing.assert_array_equal(adv_truncated, truncated)
        done = terminated | truncated
        if done.any():  # advance() leaves the final states in place
            final = info["final_info"]["features"]
            np.testing.assert_array_equal(advanced.position[done], final["position"][done])
            np.testing.assert_array_equal(advanced.velocity[done], final["velocity"][done])
            ends += int(done.sum())
        advanced.restart(done)
        np.testing.assert_array_equal(advanced.position, stepped.position)
        np.testing.assert_array_equal(advanced.velocity, stepped.velocity)
        np.testing.assert_array_equal(advanced.elapsed_steps, stepped.elapsed_steps)
    assert ends >= 15


def test_advance_does_not_autoreset_and_restart_checks_its_mask():
    vec = MountainCarVectorEnv(num_envs=2, max_episode_steps=3)
    vec.reset(seed=0)
    for _ in range(3):
        _, terminated, truncated = vec.advance(np.ones(2, dtype=np.int64))
    assert truncated.all() and (vec.elapsed_steps == 3).all()
    final = vec.position.copy()
    vec.restart(np.array([True, False]))
    assert vec.elapsed_steps.tolist() == [0, 3] and vec.position[1] == final[1]
    assert vec.position[0] != final[0] and vec.velocity[0] == 0.0
    with pytest.raises(ConfigError, match=re.escape("restart mask must have shape (2,)")):
        vec.restart(np.array([True]))
    with pytest.raises(InvalidActionError):
        vec.advance(np.array([0, 5]))
    with pytest.raises(ConfigError, match="one seed per car"):
        vec.reset(options={"seeds": [1]})
    with pytest.raises(ConfigError, match="non-negative ints or numpy SeedSequences"):
        vec.reset(options={"seeds": [1, -2]})


def test_the_goal_zero_variant_pays_0_on_the_goal_step_and_minus_1_elsewhere():
    """[NCA] section 4.1: -1 per step, 0 on reaching the goal (rdr_advice/MountainCarGoalZero-v0);
    the trajectory is the plain world's, step for step."""
    plain, zero = gym.make(ID), gym.make(envs.MOUNTAIN_CAR_GOAL_ZERO_ID)
    assert gym.spec(envs.MOUNTAIN_CAR_GOAL_ZERO_ID).max_episode_steps == 1000
    for env in (plain, zero):
        env.reset(seed=3)
    rewards = {"plain": [], "zero": []}
    # push with the velocity: reaches the goal well inside the limit
    obs, _ = zero.reset(seed=3)
    plain.reset(seed=3)
    for _ in range(1000):
        action = 2 if obs[1] >= 0 else 0
        p_obs, p_reward, p_done, _, _ = plain.step(action)
        obs, z_reward, z_done, _, _ = zero.step(action)
        assert np.array_equal(p_obs, obs) and p_done == z_done
        rewards["plain"].append(p_reward)
        rewards["zero"].append(z_reward)
        if z_done:
            break
    assert z_done and rewards["plain"][-1] == -1.0 and rewards["zero"][-1] == 0.0
    assert rewards["zero"][:-1] == rewards["plain"][:-1] == [-1.0] * (len(rewards["zero"]) - 1)


def test_the_goal_zero_vector_env_pays_0_where_a_car_reaches_the_goal():
    vec = MountainCarVectorEnv(num_envs=3, goal_reward=0.0)
    assert vec.constant_reward is None and MountainCarVectorEnv(num_envs=1).constant_reward == -1
    vec.reset(seed=0, options={"positions": [0.49, -0.5, 0.49]})
    vec.velocity[:] = [0.05, 0.0, -0.01]
    reward, terminated, _ = vec.advance(np.array([2, 1, 0]))
    assert terminated.tolist() == [True, False, False]
    assert reward.tolist() == [0.0, -1.0, -1.0]


@pytest.mark.parametrize("bad", [True, "0", float("nan"), float("inf"), None])
def test_a_bad_goal_reward_is_refused(bad):
    with pytest.raises(ConfigError, match="goal_reward must be a finite number"):
        MountainCarEnv(goal_reward=bad)
    with pytest.raises(ConfigError, match="goal_reward must be a finite number"):
        MountainCarVectorEnv(goal_reward=bad)
