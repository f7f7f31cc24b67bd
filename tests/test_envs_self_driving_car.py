"""Self-driving car: the map, the sensors, the speed rules, collisions and the reset rule."""

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.self_driving_car import (ACTIONS, FIXED_START, MAP_OBSTACLES, SCHEMA, SENSOR_NAMES,
                                   SelfDrivingCarEnv)
from rdr_advice.errors import ConfigError

ID = "rdr_advice/SelfDrivingCar-v0"
ACCELERATE, DECELERATE, TURN_LEFT, TURN_RIGHT, DO_NOTHING = range(5)
EAST, NORTH, SOUTH = 0.0, math.pi / 2, -math.pi / 2


def drive(env, actions):
    """Step ``env`` through ``actions``; return the rewards and the last step's result."""
    rewards, result = [], None
    for action in actions:
        result = env.step(action)
        rewards.append(result[1])
        if result[2]:
            break
    return rewards, result


def test_the_registered_env_has_the_3000_step_limit_and_the_schema():
    env = gym.make(ID)
    assert env.spec.max_episode_steps == 3000
    assert env.unwrapped.schema is SCHEMA
    assert SCHEMA.names == SENSOR_NAMES + ("speed",)
    assert SCHEMA.actions == ACTIONS == ("accelerate", "decelerate", "turn_left", "turn_right",
                                         "do_nothing")
    assert SCHEMA.feature("speed").domain() == tuple(1.0 + 0.5 * k for k in range(9))
    assert env.observation_space.shape == (9,)


def test_speed_changes_by_half_a_metre_per_second_and_is_clipped_to_1_and_5():
    env = SelfDrivingCarEnv()
    env.reset(options={"pose": (10.0, 40.0, EAST, 1.0)})
    speeds = []
    for action in [DECELERATE] + [ACCELERATE] * 9 + [DECELERATE] * 2:
        _, reward, _, _, info = env.step(action)
        speeds.append(info["features"]["speed"])
        assert reward == info["features"]["speed"]
    assert speeds == [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.0, 4.5, 4.0]


def test_the_car_moves_speed_times_0_2_m_along_its_heading_and_turns_5_degrees():
    env = SelfDrivingCarEnv()
    env.reset(options={"pose": (10.0, 40.0, EAST, 2.0)})
    env.step(DO_NOTHING)
    assert env.pose.x == pytest.approx(10.4) and env.pose.y == pytest.approx(40.0)
    env.step(TURN_LEFT)
    assert env.pose.heading == pytest.approx(math.radians(5))
    assert env.pose.x == pytest.approx(10.4 + 0.4 * math.cos(math.radians(5)))
    env.step(TURN_RIGHT)
    env.step(TURN_RIGHT)
    assert env.pose.heading == pytest.approx(2 * math.pi - math.radians(5))


def test_a_collision_gives_minus_100_and_ends_the_episode():
    env = gym.make(ID)
    env.reset(seed=0, options={"pose": (25.0, 40.0, EAST, 5.0)})  # the block is at x = 28
    rewards, (_, reward, terminated, truncated, info) = drive(env, [DO_NOTHING] * 10)
    assert rewards[:-1] == [5.0] * (len(rewards) - 1) and reward == -100.0
    assert terminated and not truncated
    assert info["collided"] and info["collisions"] == 1
    assert env.unwrapped.collides(*env.unwrapped.pose[:3])


def test_with_reset_on_collision_the_car_backs_off_at_speed_1_toward_open_space():
    env = gym.make(ID, reset_on_collision=True)
    env.reset(seed=0, options={"pose": (25.0, 40.0, EAST, 5.0)})
    car = env.unwrapped
    for _ in range(10):
        before = car.pose
        _, reward, terminated, _, info = env.step(DO_NOTHING)
        if info["collided"]:
            break
    assert reward == -100.0 and not terminated and info["collisions"] == 1
    assert info["features"]["speed"] == 1.0
    after = car.pose
    assert (after.x, after.y) == (before.x, before.y)  # put back at its last safe pose
    assert not car.collides(*after[:3])
    candidates = [(before.heading + k * math.radians(5)) % (2 * math.pi) for k in range(72)]
    best = max(car.free_distance(before.x, before.y, h) for h in candidates
               if not car.collides(before.x, before.y, h))
    assert car.free_distance(after.x, after.y, after.heading) == pytest.approx(best)
    assert best > 20.0  # it now faces the open area, away from the block
    rewards, (_, _, _, _, info) = drive(env, [ACCELERATE] * 8 + [DO_NOTHING] * 200)
    assert info["collisions"] >= 2 and -100.0 in rewards[1:]  # it keeps counting


def test_random_starts_are_safe_varied_and_seeded():
    env = SelfDrivingCarEnv()
    starts = []
    for seed in range(300):
        env.reset(seed=seed)
        starts.append(env.pose)
    for pose in starts:
        assert not env.collides(pose.x, pose.y, pose.heading, margin=0.25)
        assert 0 <= pose.x <= 64 and 0 <= pose.y <= 56
    assert {p.speed for p in starts} == set(SCHEMA.feature("speed").domain())
    headings = np.array([p.heading for p in starts])
    assert np.histogram(headings, bins=4, range=(0, 2 * math.pi))[0].min() > 40
    in_corridors = sum(p.y > 53 or p.x > 61 or p.y < 3 for p in starts if p.x > 28)
    in_open_areas = sum(p.x < 28 for p in starts)
    assert in_corridors > 0 and in_open_areas > 100
    env.reset(seed=7)
    assert env.pose == starts[7]


def test_the_fixed_start_is_top_left_at_speed_1():
    env = SelfDrivingCarEnv(fixed_start=True)
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        assert tuple(env.pose) == FIXED_START == (4.0, 52.0, 0.0, 1.0)
        assert info["features"]["speed"] == 1.0


def test_a_car_centred_in_a_corridor_sees_only_its_far_diagonal_sensors():
    env = SelfDrivingCarEnv()
    _, info = env.reset(options={"pose": (40.0, 54.5, EAST, 1.0)})  # top corridor, centred
    on = {name for name in SENSOR_NAMES if info["features"][name]}
    assert on == {"left_front", "right_front"}
    _, info = env.reset(options={"pose": (40.0, 55.0, EAST, 1.0)})  # drifted towards the wall
    assert info["features"]["left"] and not info["features"]["right"]
    _, info = env.reset(options={"pose": (62.0, 54.5, EAST, 1.0)})  # at the corner, facing a wall
    assert info["features"]["front"] and info["features"]["front_close"]
    _, info = env.reset(options={"pose": (14.0, 42.0, EAST, 1.0)})  # open area
    assert not any(info["features"][name] for name in SENSOR_NAMES)


def test_the_observation_is_the_sensors_and_the_speed_only():
    env = SelfDrivingCarEnv()
    obs, info = env.reset(options={"pose": (40.0, 55.0, EAST, 2.5)})
    expected = [float(info["features"][name]) for name in SENSOR_NAMES] + [2.5]
    np.testing.assert_array_equal(obs, np.array(expected, dtype=np.float32))


@pytest.mark.parametrize("speed", [1.0, 5.0], ids=["slow", "fast"])
def test_a_full_circle_fits_in_the_open_areas(speed):
    env = SelfDrivingCarEnv()
    env.reset(options={"pose": (14.0, 30.5 if speed == 5.0 else 40.0, EAST, speed)})
    rewards, _ = drive(env, [TURN_LEFT] * 73)
    assert rewards == [speed] * 73


def test_a_slow_circle_does_not_fit_in_a_corridor():
    env = SelfDrivingCarEnv()
    env.reset(options={"pose": (40.0, 54.5, EAST, 1.0)})
    rewards, _ = drive(env, [TURN_RIGHT] * 73)
    assert rewards[-1] == -100.0


def corner_successes(speed: float) -> int:
    """Entries along the top corridor (heading east, every 0.2 m and 0.2 m across) from which
    turning right at a constant ``speed`` takes the top-right corner into the right corridor."""
    env = SelfDrivingCarEnv()
    successes = 0
    for x0 in np.arange(50.0, 61.0, 0.2):
        for y0 in np.arange(53.6, 55.5, 0.2):
            env.reset(options={"pose": (float(x0), float(y0), EAST, speed)})
            for turn in range(120):
                heading = env.pose.heading
                turned = abs(heading - 1.5 * math.pi) < 1e-6
                _, _, crashed, _, _ = env.step(DO_NOTHING if turned else TURN_RIGHT)
                if crashed or env.pose.y < 45.0:
                    break
            successes += not crashed and env.pose.y < 45.0
    return successes


def test_the_corners_of_the_corridors_cannot_be_taken_at_high_speed():
    assert corner_successes(3.5) == 0
    assert corner_successes(5.0) == 0
    assert corner_successes(1.0) > 20


def test_free_distance_measures_how_far_the_car_wide_disc_can_go():
    env = SelfDrivingCarEnv()
    assert env.free_distance(10.0, 40.0, EAST) == pytest.approx(28.0 - 10.0 - 0.5)
    assert env.free_distance(10.0, 40.0, NORTH) == pytest.approx(56.0 - 40.0 - 0.5)
    assert env.free_distance(10.0, 40.0, SOUTH) == pytest.approx(40.0 - 29.0 - 0.5)
    assert env.free_distance(10.0, 40.0, EAST, max_distance=5.0) == 5.0
    assert env.free_distance(30.0, 30.0, EAST) == 0.0  # inside the block
    with pytest.raises(ConfigError, match="max_distance"):
        env.free_distance(10.0, 40.0, EAST, max_distance=0.0)


def test_the_map_has_corridors_3_m_wide_at_the_top_right_and_bottom():
    block = MAP_OBSTACLES[4]
    assert (block.x0, block.y0, block.x1, block.y1) == (28.0, 3.0, 61.0, 53.0)
    env = SelfDrivingCarEnv()
    for x, y, heading in [(40.0, 54.5, NORTH), (62.5, 30.0, EAST), (40.0, 1.5, SOUTH)]:
        across = env.free_distance(x, y, heading) + env.free_distance(x, y, heading + math.pi)
        assert across + 1.0 == pytest.approx(3.0)


@pytest.mark.parametrize("pose", [(30.0, 30.0, 0.0, 1.0), (10.0, 40.0, 0.0, 1.2),
                                  (10.0, 40.0, 0.0, 6.0), ("a", 1, 2, 3), (1.0, 2.0)],
                         ids=["in-the-block", "off-grid-speed", "too-fast", "not-numbers",
                              "too-short"])
def test_bad_start_poses_are_rejected(pose):
    with pytest.raises(ConfigError, match="reset option 'pose'"):
        SelfDrivingCarEnv().reset(options={"pose": pose})


def test_options_must_be_booleans():
    with pytest.raises(ConfigError, match="reset_on_collision must be True or False"):
        SelfDrivingCarEnv(reset_on_collision="yes")


def test_the_reset_variant_id_is_the_papers_collision_rule_and_ends_only_at_the_limit():
    """rdr_advice/SelfDrivingCarReset-v0 ([NCA] 4.2): collisions cost -100 and reset the car;
    no collision ends an episode, the 3,000-step limit does."""
    import envs

    env = gym.make(envs.CAR_RESET_ID)
    assert env.unwrapped.reset_on_collision and env.spec.max_episode_steps == 3000
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    collisions = steps = 0
    while True:
        _, reward, terminated, truncated, info = env.step(int(rng.integers(5)))
        steps += 1
        assert not terminated
        collisions += info["collided"]
        if info["collided"]:
            assert reward == -100.0 and info["features"]["speed"] == 1.0
        if truncated:
            break
    assert steps == 3000 and collisions == info["collisions"] > 0
