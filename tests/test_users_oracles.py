"""The simulated users' oracles: mountain car by value iteration, the car's avoidance advice,
the robot's reflex planner in the [SEN] arena."""


import numpy as np
import pytest

from envs.mountain_car import MountainCarVectorEnv
from envs.self_driving_car import SCHEMA as CAR_SCHEMA
from rdr_advice.advice import StateEncoder, States
from rdr_advice.errors import ConfigError
from rdr_advice.users import (MountainCarDynamics, MountainCarOracle, SelfDrivingCarOracle,
                              mountain_car_policy_table, oracle_for_env)


def test_value_iteration_gives_a_read_only_policy_table():
    mountain_car_policy_table.cache_clear()
    xs, vs, values, actions = mountain_car_policy_table()
    assert actions.shape == values.shape == (xs.size, vs.size)
    assert set(np.unique(actions)) <= {0, 1, 2}
    assert not actions.flags.writeable


def test_the_oracles_model_is_the_environments_dynamics_bit_for_bit():
    env = MountainCarVectorEnv(64, max_episode_steps=None)
    env.reset(seed=4)
    dyn = MountainCarDynamics()
    rng = np.random.default_rng(0)
    for _ in range(300):
        a = rng.integers(0, 3, 64)
        x, v = dyn.step(env.position.copy(), env.velocity.copy(), a)
        env.advance(a)
        assert np.array_equal(x, env.position) and np.array_equal(v, env.velocity)


def test_the_oracle_drives_the_car_to_the_goal_in_near_optimal_time():
    oracle = MountainCarOracle()
    env = MountainCarVectorEnv(200, max_episode_steps=1000)
    env.reset(seed=11)
    steps = np.zeros(200, dtype=int)
    arrived = np.zeros(200, dtype=bool)
    for _ in range(200):
        a = oracle.action_at(env.position, env.velocity)
        _, terminated, _ = env.advance(a)
        steps += ~arrived
        arrived |= terminated
        if arrived.all():
            break
    assert arrived.all()
    assert steps.max() <= 125 and steps.mean() < 110  # the optimum from the valley is ~100


def test_the_oracle_pushes_with_the_motion_in_the_middle_of_the_valley():
    oracle = MountainCarOracle()
    assert oracle.action_at(np.array([-0.5]), np.array([0.03]))[0] == 2
    assert oracle.action_at(np.array([-0.5]), np.array([-0.03]))[0] == 0


def car_states(**on):
    raw = np.zeros((1, 9))
    names = CAR_SCHEMA.names
    for name, value in on.items():
        raw[0, names.index(name)] = value
    if "speed" not in on:
        raw[0, names.index("speed")] = 2.0
    return States.from_raw(raw, StateEncoder(CAR_SCHEMA))


@pytest.mark.parametrize("sensors, expected", [
    ({"right": 1}, "turn_left"),
    ({"right_front_close": 1, "left": 1}, "turn_left"),
    ({"left_front_close": 1}, "turn_right"),
    ({"front_close": 1}, "turn_left"),
    ({"front_close": 1, "left_front": 1}, "turn_right"),
    ({"front_close": 1, "left_front": 1, "right_front": 1, "speed": 3.0}, "decelerate"),
    ({"front": 1, "speed": 4.5}, "decelerate"),
    ({"speed": 1.5}, "accelerate"),
    ({"speed": 3.0}, "do_nothing"),
], ids=["right", "right front close", "left front close", "ahead", "ahead, left blocked",
        "boxed in", "far ahead, fast", "free, slow", "free, cruising"])
def test_the_car_oracle_avoids_collisions(sensors, expected):
    oracle = SelfDrivingCarOracle(CAR_SCHEMA.actions)
    assert CAR_SCHEMA.actions[oracle.actions(car_states(**sensors))[0]] == expected


def test_there_is_an_oracle_for_each_tabular_environment_only():
    assert isinstance(oracle_for_env("rdr_advice/MountainCar-v0"), MountainCarOracle)
    assert isinstance(oracle_for_env("rdr_advice/SelfDrivingCar-v0", CAR_SCHEMA.actions),
                      SelfDrivingCarOracle)
    with pytest.raises(ConfigError, match="no simulated-user oracle"):
        oracle_for_env("CartPole-v1")


# -- the robot's planner in the [SEN] arena --------------------------------------------------
def test_the_arena_gets_the_reflex_planner_from_its_own_map():
    import gymnasium as gym

    import envs
    from rdr_advice.users.robot_oracle import (ReflexPlanner, RobotPlanner, default_planner_config,
                                               robot_map_of)

    env = gym.make(envs.ARENA_ID)
    env.reset(seed=0)
    robot_map = robot_map_of(env)
    assert robot_map.reflex and robot_map.origin == -0.5 and robot_map.target_square
    assert robot_map.target == (-0.3, -0.3, 0.08) and len(robot_map.boxes) == 4
    assert robot_map.step_length == pytest.approx(0.01)
    assert default_planner_config(robot_map).cell == pytest.approx(1 / 160)
    planner = RobotPlanner.from_env(env)
    assert isinstance(planner, ReflexPlanner)
    assert 100 < planner.steps_to_go(env.unwrapped.pose) < 200
    room = gym.make("rdr_advice/DomesticRobot-v0")
    room.reset(seed=0)
    assert type(RobotPlanner.from_env(room)) is RobotPlanner   # the room keeps its planner


def test_the_trainer_drives_the_arena_by_reflex_from_the_start_to_the_target():
    import gymnasium as gym

    import envs
    from rdr_advice.users.robot_oracle import RobotOracle

    env = gym.make(envs.ARENA_ID)
    _, info = env.reset(seed=0)
    oracle = RobotOracle([env])
    world = info["world_steps"]
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(int(oracle.actions(States(1))[0]))
        world += info["world_steps"]
        assert info["collisions"] == 0
        if terminated or truncated:
            break
    assert terminated and reward >= 999.9 and world < 250


def test_the_trainer_reaches_the_arena_target_from_where_random_decisions_left_it():
    import gymnasium as gym

    import envs
    from rdr_advice.users.robot_oracle import RobotOracle

    env = gym.make(envs.ARENA_ID, max_world_steps=5000)
    oracle = RobotOracle([env])
    rng = np.random.default_rng(1)
    env.reset(seed=0)
    for trial in range(12):
        _, info = env.reset()
        terminated = False
        for _ in range(int(rng.integers(1, 30))):
            _, _, terminated, _, info = env.step(int(rng.integers(3)))
            if terminated:
                break
        if terminated:
            continue
        collisions = info["collisions"]
        for _ in range(400):
            _, _, terminated, _, info = env.step(int(oracle.actions(States(1))[0]))
            if terminated:
                break
        assert terminated and info["collisions"] == collisions, trial
