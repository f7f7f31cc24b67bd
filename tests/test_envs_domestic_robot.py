"""Domestic robot: the image, the rewards, collisions, the target, the sensors and layouts; the
[SEN] arena: its geometry, reflex and decision steps, the world-step limit."""

import math
import re
from collections import deque

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.domestic_robot import (ARENA_LAYOUT, ARENA_START_POSE, ARENA_TARGET, FIXED_LAYOUT,
                                 NOSE_COLOUR, ROBOT_COLOUR, SCHEMA, START_POSE, TARGET, Box,
                                 Circle, DomesticRobotEnv, RobotPose, SquareTarget,
                                 _target_reachable)
from rdr_advice.errors import ConfigError

ID = "rdr_advice/DomesticRobot-v0"
FORWARD, TURN_LEFT, TURN_RIGHT = range(3)


def plan_to_target(env, cell=0.1, limit=300):
    """Breadth-first search over the robot's own transitions (states merged on a ``cell`` grid
    and by heading) for a collision-free action sequence that reaches the target."""
    start = env.start_pose

    def key(pose):
        return (round(pose.x / cell), round(pose.y / cell),
                round(pose.heading / math.radians(30)) % 12)

    frontier = deque([(start, ())])
    seen = {key(start)}
    while frontier:
        pose, plan = frontier.popleft()
        if len(plan) >= limit:
            continue
        for action in (FORWARD, TURN_LEFT, TURN_RIGHT):
            nxt, collided, reached = env.transition(pose, action)
            if collided:
                continue
            if reached:
                return plan + (action,)
            k = key(nxt)
            if k not in seen:
                seen.add(k)
                frontier.append((nxt, plan + (action,)))
    return None


def test_the_registered_env_has_the_300_step_limit_and_an_image_observation():
    env = gym.make(ID)
    assert env.spec.max_episode_steps == 300
    assert env.observation_space == gym.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    assert env.unwrapped.schema is SCHEMA
    assert SCHEMA.names == ("left_distance", "right_distance", "touch")
    assert SCHEMA.actions == ("forward", "turn_left", "turn_right")
    obs, info = env.reset(seed=0)
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    assert info["features"]["touch"] is False


def test_turning_costs_0_1_and_moving_forward_costs_nothing():
    env = DomesticRobotEnv()
    env.reset(seed=0)
    _, reward_left, *_ = env.step(TURN_LEFT)
    assert env.pose.heading == pytest.approx(math.radians(30))
    _, reward_right, *_ = env.step(TURN_RIGHT)
    assert env.pose.heading == pytest.approx(0.0, abs=1e-12)
    _, reward_forward, terminated, _, info = env.step(FORWARD)
    assert (reward_left, reward_right, reward_forward) == (-0.1, -0.1, 0.0)
    assert env.pose.x == pytest.approx(1.3) and env.pose.y == pytest.approx(7.0)
    assert not terminated and info["features"]["touch"] is False


def test_a_collision_gives_minus_100_touch_and_the_start_pose_without_ending_the_episode():
    env = gym.make(ID)
    env.reset(seed=0)  # facing east toward the wardrobe at x = 3.0
    robot = env.unwrapped
    for step in range(1, 20):
        _, reward, terminated, truncated, info = env.step(FORWARD)
        if info["features"]["touch"]:
            break
        assert reward == 0.0
    assert step == 6  # the sixth step forward would overlap the wardrobe
    assert reward == -100.0 and not terminated and not truncated
    assert info["collisions"] == 1 and robot.pose == START_POSE
    _, _, _, _, info = env.step(TURN_RIGHT)
    assert info["features"]["touch"] is False and info["collisions"] == 1


def test_the_target_in_the_lower_right_can_be_reached_within_300_steps_for_plus_1000():
    env = gym.make(ID)
    plan = plan_to_target(env.unwrapped)
    assert plan is not None and len(plan) <= 300
    env.reset(seed=0)
    total = 0.0
    for i, action in enumerate(plan):
        _, reward, terminated, truncated, info = env.step(action)
        total += reward
        assert terminated == (i == len(plan) - 1) and not truncated
    assert reward == 1000.0 and info["reached"]
    turns = sum(a != FORWARD for a in plan)
    assert total == pytest.approx(1000.0 - 0.1 * turns)
    pose = env.unwrapped.pose
    assert math.hypot(pose.x - TARGET.x, pose.y - TARGET.y) <= TARGET.radius
    assert TARGET.x > 6 and TARGET.y < 2  # lower right


def test_distance_features_are_the_free_range_of_each_eye_normalised():
    env = DomesticRobotEnv()
    # above the shelf (its top edge at y = 0.5), facing south
    _, info = env.reset(options={"pose": (4.4, 2.0, -math.pi / 2)})
    eye_y = 2.0 - 0.3 * math.cos(math.radians(30))
    expected = (eye_y - 0.5) / math.cos(math.radians(20)) / 2.0
    assert info["features"]["left_distance"] == pytest.approx(expected)
    assert info["features"]["right_distance"] == pytest.approx(expected)
    _, info = env.reset(options={"pose": (4.4, 2.0, 0.0)})  # facing east: the chair ahead left
    assert 0.0 < info["features"]["left_distance"] < 1.0
    assert info["features"]["right_distance"] == 1.0  # nothing within 2 m


def test_the_image_shows_the_room_and_the_robot_and_its_heading():
    env = DomesticRobotEnv()
    obs, _ = env.reset(seed=0)
    colours = {tuple(c) for c in obs.reshape(-1, 3)}
    assert len(colours) >= 6  # floor, walls, furniture, target, robot, nose
    robot_pixels = np.argwhere((obs == (30, 70, 210)).all(axis=2))
    assert np.allclose(robot_pixels.mean(axis=0), (8.0, 8.0), atol=1.0)  # (1, 7) m -> (8, 8)
    turned, *_ = env.step(TURN_LEFT)
    assert not np.array_equal(obs, turned)  # the heading is visible
    moved, *_ = env.step(TURN_RIGHT)
    moved, *_ = env.step(FORWARD)
    shift = np.argwhere((moved == (30, 70, 210)).all(axis=2)).mean(axis=0) - robot_pixels.mean(0)
    assert shift[1] > 1.5 and abs(shift[0]) < 0.5  # 0.3 m east is 2.4 pixels to the right


def test_transition_is_the_dynamics_and_leaves_the_env_unchanged():
    env = DomesticRobotEnv()
    env.reset(seed=0)
    result = env.transition(RobotPose(2.5, 7.0, 0.0), FORWARD)
    assert result.collided and result.pose == START_POSE
    result = env.transition((2.0, 7.0, 0.0), FORWARD)
    assert not result.collided and result.pose.x == pytest.approx(2.3)
    assert env.pose == START_POSE
    with pytest.raises(AttributeError):
        env.pose = RobotPose(0, 0, 0)
    with pytest.raises(AttributeError):
        env.obstacles = ()


def test_the_fixed_layout_is_furniture_that_leaves_start_and_target_free():
    env = DomesticRobotEnv()
    assert env.obstacles == FIXED_LAYOUT and len(FIXED_LAYOUT) >= 5
    assert not env.collides(START_POSE.x, START_POSE.y)
    assert not env.collides(TARGET.x, TARGET.y)
    assert env.collides(4.3, 4.2) and env.collides(0.1, 4.0)  # the table, and a wall


def test_random_layouts_come_from_the_seed_and_keep_a_path_to_the_target():
    env = DomesticRobotEnv(random_layout=True)
    layouts = []
    for seed in range(6):
        env.reset(seed=seed)
        layouts.append(env.obstacles)
        assert 4 <= len(env.obstacles) <= 7
        assert all(isinstance(item, (Box, Circle)) for item in env.obstacles)
        assert not env.collides(START_POSE.x, START_POSE.y)
        assert _target_reachable(env.obstacles)
    assert len(set(layouts)) == 6 and FIXED_LAYOUT not in layouts
    env.reset(seed=3)
    assert env.obstacles == layouts[3]
    obs, _ = env.reset(seed=4)
    fixed_obs, _ = DomesticRobotEnv().reset(seed=4)
    assert not np.array_equal(obs, fixed_obs)  # the image shows the new furniture
    assert plan_to_target(env) is not None


def test_the_reachability_check_sees_a_blocked_room():
    wall = (Box(0.0, 3.9, 8.0, 4.1),)  # right across the room
    assert not _target_reachable(wall)
    assert _target_reachable((Box(0.0, 3.9, 7.0, 4.1),))  # a gap of 1 m on the right
    assert _target_reachable(FIXED_LAYOUT)


@pytest.mark.parametrize("pose", [(4.3, 4.2, 0.0), (0.1, 4.0, 0.0), ("x", 1.0, 0.0),
                                  (1.0, 7.0)],
                         ids=["in-the-table", "in-a-wall", "not-numbers", "too-short"])
def test_bad_start_poses_are_rejected(pose):
    with pytest.raises(ConfigError, match="reset option 'pose'"):
        DomesticRobotEnv().reset(options={"pose": pose})


def test_random_layout_must_be_a_boolean():
    with pytest.raises(ConfigError, match="random_layout must be True or False"):
        DomesticRobotEnv(random_layout=1)


# -- the [SEN] arena -----------------------------------------------------------------------
ARENA = "rdr_advice/DomesticRobotArena-v0"


def arena(**kwargs) -> DomesticRobotEnv:
    return DomesticRobotEnv(world="arena", **kwargs)


def test_the_arena_is_registered_with_its_own_world_step_limit_and_passes_the_checker():
    import warnings

    from gymnasium.utils.env_checker import check_env

    assert envs.ARENA_ID == ARENA and ARENA in envs.ALL_ENV_IDS and ARENA not in envs.ENV_IDS
    env = gym.make(ARENA)
    assert env.spec.max_episode_steps is None            # no TimeLimit over decisions
    assert env.unwrapped.max_world_steps == 300 and env.unwrapped.reflex
    assert env.observation_space == gym.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    assert envs.schema_of(ARENA) is SCHEMA
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(gym.make(ARENA).unwrapped)
        check_env(gym.make(ARENA))


def test_the_arena_is_the_sen_world_a_metre_square_with_four_boxes():
    env = arena()
    assert (env.room_origin, env.room_size) == (-0.5, 1.0)
    assert env.start_pose == ARENA_START_POSE == RobotPose(0.0, 0.0, 1.5 * math.pi)
    assert env.target == ARENA_TARGET == SquareTarget(-0.3, -0.3, 0.08)
    assert math.hypot(env.target.x, env.target.y) == pytest.approx(0.42, abs=0.005)
    assert len(env.obstacles) == 4 and env.obstacles == ARENA_LAYOUT
    assert env.robot_radius == 0.045 and env.step_length == 0.01
    assert env.sensors.sensor_range == 0.15
    assert env.obstacle_distance == pytest.approx(0.05 + 0.1 * 524 / 1024)  # reading > 500
    # the yellow box walls the target's pocket off from the east
    assert env.collides(-0.14, -0.3) and not env.collides(-0.3, -0.3)
    # touching or leaving the arena is a collision
    assert env.collides(0.46, 0.0) and env.collides(0.0, -0.6) and not env.collides(0.4, 0.0)


def test_the_arena_target_is_reached_within_008_in_x_and_in_y_after_any_world_step():
    env = arena(reflex=False)
    env.reset(options={"pose": (-0.3 + 0.079, -0.3 - 0.079, 0.0)})
    assert env.transition(env.pose, TURN_LEFT).reached          # a turn in the zone counts
    assert not env.transition((-0.3 + 0.081, -0.3, 0.0), TURN_LEFT).reached
    _, reward, terminated, truncated, info = env.step(TURN_LEFT)
    assert (reward, terminated, truncated, info["reached"]) == (1000.0, True, False, True)


def test_reset_drives_by_reflex_to_the_first_decision_state():
    env = arena()
    obs, info = env.reset(seed=0)
    steps = info["world_steps"]
    assert steps > 10 and env.world_steps == steps
    assert env.pose.x == pytest.approx(0.0, abs=1e-9)
    assert env.pose.y == pytest.approx(-0.01 * steps)
    assert env.sees_obstacle(env.pose)                         # the south wall ahead
    before = RobotPose(0.0, -0.01 * (steps - 1), ARENA_START_POSE.heading)
    assert not env.sees_obstacle(before)                       # the step before was free
    features = info["features"]
    assert min(features["left_distance"], features["right_distance"]) * 0.15 \
        < env.obstacle_distance


def test_every_step_ends_at_a_decision_and_its_world_steps_add_up_to_the_episode():
    env = gym.make(ARENA)
    robot = env.unwrapped
    rng = np.random.default_rng(0)
    _, info = env.reset(seed=0)
    total = info["world_steps"]
    while True:
        _, reward, terminated, truncated, info = env.step(int(rng.integers(3)))
        total += info["world_steps"]
        assert total == robot.world_steps
        assert SCHEMA.check(info["features"]) == info["features"]
        if terminated or truncated:
            break
        assert robot.sees_obstacle(robot.pose)                 # the agent is only asked here
    assert truncated and total == 300                          # never past the limit


def test_a_reflex_step_is_the_action_then_world_steps_forward_until_an_obstacle():
    env, plain = arena(), arena(reflex=False)
    env.reset(seed=0)
    rng = np.random.default_rng(3)
    for _ in range(40):
        action = int(rng.integers(3))
        start = env.pose
        expected = env.advance(start, action)
        _, reward, terminated, _, info = env.step(action)
        assert (env.pose, info["world_steps"]) == (expected.pose, expected.world_steps)
        # the same by hand on the env without reflex, one world step at a time
        plain.reset(options={"pose": start})
        _, total, *_ = plain.step(action)
        for _ in range(info["world_steps"] - 1):
            assert not env.sees_obstacle(plain.pose)
            _, r, *_ = plain.step(FORWARD)
            total += r
        assert plain.pose == pytest.approx(env.pose) and total == pytest.approx(reward)
        if terminated:
            break


def test_a_collision_on_the_way_costs_100_and_the_reflex_goes_on_from_the_start():
    env = arena()
    env.reset(seed=0)                        # facing the south wall
    total, collided = 0.0, None
    for _ in range(30):
        _, reward, _, _, info = env.step(FORWARD)
        total += reward
        if info["features"]["touch"]:
            collided = info
            break
    assert collided is not None and reward == -100.0 and collided["collisions"] == 1
    # back at the start, then driven by reflex to the same first decision as after reset
    first = arena()
    first.reset()
    assert env.pose == pytest.approx(first.pose)
    assert collided["world_steps"] == first.world_steps + 1


def test_the_arena_world_step_limit_truncates_inside_a_reflex_run():
    env = arena(max_world_steps=50)
    _, info = env.reset(seed=0)
    total = info["world_steps"]
    while True:
        _, _, terminated, truncated, info = env.step(TURN_RIGHT)
        total += info["world_steps"]
        if terminated or truncated:
            break
    assert truncated and total == 50 == env.world_steps
    assert arena(max_world_steps=None).max_world_steps is None


def test_the_arena_image_shows_the_boxes_and_the_robot_but_not_the_target():
    env = arena()
    obs, _ = env.reset(seed=0)
    body = np.argwhere((obs == ROBOT_COLOUR).all(axis=2))
    nose = np.argwhere((obs == NOSE_COLOUR).all(axis=2))
    assert len(nose) == 1 and len(body) > 15
    centre = np.vstack([body, nose]).mean(axis=0)              # rows, columns
    x, y = env.pose.x, env.pose.y
    assert centre == pytest.approx(((0.5 - y) * 64, (x + 0.5) * 64), abs=1.0)
    assert nose[0][0] > centre[0]                              # facing south: below the centre
    colours = {tuple(c) for c in obs.reshape(-1, 3)}
    assert (40, 170, 70) not in colours                        # no target marker
    assert len(colours) >= 7  # floor, walls, four boxes, robot, nose


@pytest.mark.parametrize("kwargs, message", [
    ({"world": "kitchen"}, "world must be one of 'room', 'arena'"),
    ({"world": "arena", "random_layout": True}, "random_layout draws rooms"),
    ({"reflex": True}, "reflex=True needs world='arena'"),
    ({"world": "arena", "max_world_steps": 0}, "max_world_steps must be a positive int"),
], ids=["unknown-world", "random-arena", "room-reflex", "zero-limit"])
def test_bad_world_arguments_are_refused(kwargs, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        DomesticRobotEnv(**kwargs)


def test_the_same_actions_give_the_same_arena_episode():
    def trace(seed):
        env = gym.make(ARENA)
        rng = np.random.default_rng(seed)
        obs, info = env.reset(seed=seed)
        out = [obs.tobytes(), info["world_steps"]]
        for _ in range(60):
            obs, reward, terminated, truncated, info = env.step(int(rng.integers(3)))
            out += [obs.tobytes(), reward, info["world_steps"], info["features"]]
            if terminated or truncated:
                break
        return out
    assert trace(4) == trace(4) and trace(4) != trace(5)


def test_a_frame_of_the_arena_is_saved_in_docs_images():
    from pathlib import Path

    from envs._render import write_png

    images = Path(__file__).resolve().parent.parent / "docs" / "images"
    images.mkdir(parents=True, exist_ok=True)
    env = gym.make(ARENA, render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    for action in (TURN_RIGHT, TURN_RIGHT, TURN_RIGHT, FORWARD):
        obs, *_ = env.step(action)
    frames = {"domestic_robot_arena.png": env.render(),
              "domestic_robot_arena_observation.png": np.repeat(np.repeat(obs, 4, axis=0), 4,
                                                                axis=1)}
    for name, frame in frames.items():
        write_png(images / name, frame)
        assert (images / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert frames["domestic_robot_arena.png"].shape == (400, 400, 3)
