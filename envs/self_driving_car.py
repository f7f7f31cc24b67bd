"""Self-driving car: a car with eight Boolean collision sensors drives around a fixed 2D map.

Registered id: ``rdr_advice/SelfDrivingCar-v0`` (:class:`SelfDrivingCarEnv`, 3,000 steps per
episode).

## Description

After Bignold et al. (2021), section 4.2. The map is a 64 m x 56 m walled rectangle (``x`` to
the right, ``y`` up) held in a static pymunk space of axis-aligned boxes:

* a central block ``x in [28, 61], y in [3, 53]`` leaves three corridors 3 m wide, at the top
  (``y in [53, 56]``), on the right (``x in [61, 64]``) and at the bottom (``y in [0, 3]``);
* on the left, a wall ``x in [0, 18], y in [27, 29]`` splits the rest into two large open
  areas, ``y in [29, 56]`` (top left) and ``y in [0, 27]`` (bottom left), 28 m x 27 m each,
  joined by a 10 m gap at ``x in [18, 28]``; the corridors open into them.

The car turns 5 degrees per turning step and moves ``speed * 0.2 s`` per step, so its turning
circle has a radius of about ``2.3 m * speed``: a full circle at 1 m/s (4.6 m across) fits the
open areas but not the corridors, a full circle at 5 m/s (23 m across) fits only the open
areas, and a corridor's 90-degree corner can be taken at 3 m/s or less only (from the right
line; at 3 m/s barely), never at 3.5 m/s or more. The car never observes its position.

## Observation Space

A ``Box`` of shape ``(9,)``, ``float32``: eight sensors (0.0 or 1.0) and the speed.

| Num | Observation        | Min | Max | Unit |
|-----|--------------------|-----|-----|------|
| 0   | front              | 0   | 1   | -    |
| 1   | front_close        | 0   | 1   | -    |
| 2   | left_front         | 0   | 1   | -    |
| 3   | left_front_close   | 0   | 1   | -    |
| 4   | right_front        | 0   | 1   | -    |
| 5   | right_front_close  | 0   | 1   | -    |
| 6   | left               | 0   | 1   | -    |
| 7   | right              | 0   | 1   | -    |
| 8   | speed              | 1   | 5   | m/s (1, 1.5, ..., 5) |

Each sensor is a spot of radius 0.25 m fixed in the car's frame; it is 1 when an obstacle
overlaps the spot (presence, not distance). Spots, as (bearing from the heading, distance from
the car's centre): front 0 deg 3.5 m, front_close 0 deg 2 m, left_front +30 deg 3.5 m,
left_front_close +30 deg 2 m, right_front -30 deg 3.5 m, right_front_close -30 deg 2 m,
left +90 deg 1 m, right -90 deg 1 m (the car is 2 m long and 1 m wide). In a corridor a
centred car sees ``left_front`` and ``right_front`` only.

## Action Space

``Discrete(5)``: ``0`` accelerate (+0.5 m/s), ``1`` decelerate (-0.5 m/s), ``2`` turn_left
(+5 degrees), ``3`` turn_right (-5 degrees), ``4`` do_nothing. The speed is clipped to
``[1, 5]``: an action past a limit leaves it at the limit.

## Transition Dynamics

The action changes the speed or the heading, then the car moves ``speed * 0.2`` m along its
heading. The car's body is a capsule (a segment 1 m long swept by a disc of radius 0.5 m, so
2 m x 1 m); it collides when the capsule overlaps an obstacle after the move.

## Reward

The speed (in m/s) on each step without a collision; -100 on a collision.

## Starting State

Position uniform over the map, heading uniform in ``[0, 360)`` degrees and speed uniform
over the nine values, all from ``self.np_random``, redrawn until the car's capsule is at least
0.25 m from every obstacle ("safe"; a safe start may still be unable to avoid a crash).
``fixed_start=True`` starts every episode at the paper's top-left start instead:
``(4, 52)``, heading 0 (east), speed 1. ``reset(options={"pose": (x, y, heading_rad,
speed)})`` starts at a given collision-free pose (for tests and oracles).

## Episode End

Terminated on a collision. With ``reset_on_collision=True`` a collision does not end the
episode: the car is put back at its collision-free pose before that step, its speed is set
to 1 and it is turned toward the longest free distance (of the 72 headings 5 degrees apart,
starting from its own, the one with the longest :meth:`SelfDrivingCarEnv.free_distance`
whose capsule is clear there), as the paper describes its reset. Truncated after 3,000 steps
by the registry's ``TimeLimit``.

## Features

``info["features"]``, on every ``reset`` and ``step``, described by ``env.unwrapped.schema``:
``front``, ``front_close``, ``left_front``, ``left_front_close``, ``right_front``,
``right_front_close``, ``left``, ``right`` (bool) and ``speed`` (float in ``[1, 5]``, step
0.5). Actions: ``accelerate``, ``decelerate``, ``turn_left``, ``turn_right``, ``do_nothing``.
``info`` also holds ``collided`` (a collision on this step) and ``collisions`` (the count in
this episode).

Registered as ``rdr_advice/SelfDrivingCar-v0`` (collisions end the episode) and
``rdr_advice/SelfDrivingCarReset-v0`` (``reset_on_collision=True``: [NCA] section 4.2's rule,
which the experiments' ``paper`` configuration trains on).

## Arguments

``gymnasium.make("rdr_advice/SelfDrivingCar-v0", render_mode=None, fixed_start=False,
reset_on_collision=False)``; ``render_mode`` is ``None``, ``"rgb_array"`` (580 x 660, drawn
with numpy) or ``"human"`` (a pygame window).

## Version History

* v0: initial version (pymunk map, 8 Boolean sensors, speed in 9 steps).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import gymnasium
import numpy as np
import pymunk
from gymnasium import spaces

from rdr_advice.errors import ConfigError
from rdr_advice.schema import Feature, FeatureSchema

from . import _render
from ._common import Box, check_action, check_render_mode, render_frame_or_window, reset_needed

__all__ = ["SelfDrivingCarEnv", "CarPose", "Box", "SCHEMA", "MAP_OBSTACLES"]

WORLD_WIDTH = 64.0
WORLD_HEIGHT = 56.0
DT = 0.2
TURN = math.radians(5.0)
SPEED_LOW, SPEED_HIGH, SPEED_STEP = 1.0, 5.0, 0.5
N_SPEEDS = 9
CAR_HALF_SEGMENT = 0.5  # the capsule's segment runs from -0.5 to +0.5 m along the heading
CAR_RADIUS = 0.5        # ... swept by a disc of this radius: 2 m long, 1 m wide
START_MARGIN = 0.25
SENSOR_RADIUS = 0.25
COLLISION_REWARD = -100.0
FIXED_START = (4.0, 52.0, 0.0, 1.0)
_TAU = 2.0 * math.pi
#: why no frame can be drawn from a state's features alone (see envs.frame_of_features)
NO_FRAME_OF_FEATURES = ("its features (eight sensors and the speed) do not say where the car "
                        "is or which way it heads")

ACTIONS = ("accelerate", "decelerate", "turn_left", "turn_right", "do_nothing")
ACCELERATE, DECELERATE, TURN_LEFT, TURN_RIGHT, DO_NOTHING = range(5)

SENSORS = (  # name, bearing from the heading (degrees), distance from the car's centre (m)
    ("front", 0.0, 3.5),
    ("front_close", 0.0, 2.0),
    ("left_front", 30.0, 3.5),
    ("left_front_close", 30.0, 2.0),
    ("right_front", -30.0, 3.5),
    ("right_front_close", -30.0, 2.0),
    ("left", 90.0, 1.0),
    ("right", -90.0, 1.0),
)
SENSOR_NAMES = tuple(name for name, _, _ in SENSORS)

SCHEMA = FeatureSchema(
    features=tuple(Feature(name, "bool") for name in SENSOR_NAMES)
    + (Feature("speed", "float", SPEED_LOW, SPEED_HIGH, step=SPEED_STEP),),
    actions=ACTIONS,
)


class CarPose(NamedTuple):
    """The car's position (m), heading (radians, counter-clockwise from east) and speed."""

    x: float
    y: float
    heading: float
    speed: float


MAP_OBSTACLES: tuple[Box, ...] = (
    Box(-2.0, -2.0, WORLD_WIDTH + 2.0, 0.0),                    # bottom wall
    Box(-2.0, WORLD_HEIGHT, WORLD_WIDTH + 2.0, WORLD_HEIGHT + 2.0),  # top wall
    Box(-2.0, 0.0, 0.0, WORLD_HEIGHT),                          # left wall
    Box(WORLD_WIDTH, 0.0, WORLD_WIDTH + 2.0, WORLD_HEIGHT),     # right wall
    Box(28.0, 3.0, 61.0, 53.0),                                 # central block
    Box(0.0, 27.0, 18.0, 29.0),                                 # wall between the open areas
)

_OBS_LOW = np.array([0.0] * 8 + [SPEED_LOW], dtype=np.float32)
_OBS_HIGH = np.array([1.0] * 8 + [SPEED_HIGH], dtype=np.float32)
_SENSOR_OFFSETS = tuple((d * math.cos(math.radians(b)), d * math.sin(math.radians(b)))
                        for _, b, d in SENSORS)
_SENSOR_REACH = max(d for _, _, d in SENSORS) + SENSOR_RADIUS
_ALL_CLEAR = (False,) * len(SENSORS)

# rendering
_SCALE = 10.0
_VIEW = _render.View(-1.0, -1.0, WORLD_WIDTH + 1.0, WORLD_HEIGHT + 1.0, _SCALE)  # 1 m of wall
_ROAD, _OBSTACLE, _CAR = (96, 96, 96), (46, 120, 60), (220, 40, 40)
_SENSOR_ON, _SENSOR_OFF = (255, 210, 0), (235, 235, 235)
_BACKGROUND: np.ndarray | None = None


def _speed(index: int) -> float:
    return SPEED_LOW + SPEED_STEP * index


def _background() -> np.ndarray:
    global _BACKGROUND
    if _BACKGROUND is None:
        frame = _VIEW.blank(_ROAD)
        for box in MAP_OBSTACLES:
            c0, r0 = _VIEW.px(box.x0, box.y0)
            c1, r1 = _VIEW.px(box.x1, box.y1)
            _render.fill_rect(frame, c0, r0, c1, r1, _OBSTACLE)
        _BACKGROUND = frame
    return _BACKGROUND


class SelfDrivingCarEnv(gymnasium.Env):
    """The self-driving car; see the module docstring for the specification."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}
    schema = SCHEMA

    def __init__(self, render_mode: str | None = None, *, fixed_start: bool = False,
                 reset_on_collision: bool = False) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        for name, value in (("fixed_start", fixed_start),
                            ("reset_on_collision", reset_on_collision)):
            if not isinstance(value, (bool, np.bool_)):
                raise ConfigError(f"{name} must be True or False, got {value!r}")
        self.fixed_start = bool(fixed_start)
        self.reset_on_collision = bool(reset_on_collision)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.observation_space = spaces.Box(_OBS_LOW, _OBS_HIGH, dtype=np.float32)

        self._space = pymunk.Space()
        for box in MAP_OBSTACLES:
            shape = pymunk.Poly(self._space.static_body, [(box.x0, box.y0), (box.x1, box.y0),
                                                          (box.x1, box.y1), (box.x0, box.y1)])
            self._space.add(shape)
        self._filter = pymunk.ShapeFilter()
        self._x = self._y = self._heading = 0.0
        self._speed_index = 0
        self._sensors: tuple[bool, ...] = (False,) * 8
        self._collisions = 0
        self._started = False
        self._window: _render.HumanWindow | None = None

    # -- geometry (for the dynamics, the reset rule, oracles and tests) ------------------
    @property
    def obstacles(self) -> tuple[Box, ...]:
        """The map's obstacles (for oracles and tests; not observed by the agent)."""
        return MAP_OBSTACLES

    @property
    def pose(self) -> CarPose:
        """The car's pose and speed (for oracles and tests; not observed by the agent)."""
        if not self._started:
            raise reset_needed("SelfDrivingCar")
        return CarPose(self._x, self._y, self._heading, _speed(self._speed_index))

    def collides(self, x: float, y: float, heading: float, margin: float = 0.0) -> bool:
        """Whether the car's capsule at ``(x, y, heading)``, grown by ``margin`` metres,
        overlaps an obstacle."""
        dx, dy = CAR_HALF_SEGMENT * math.cos(heading), CAR_HALF_SEGMENT * math.sin(heading)
        hit = self._space.segment_query_first((x - dx, y - dy), (x + dx, y + dy),
                                              CAR_RADIUS + margin, self._filter)
        return hit is not None

    def free_distance(self, x: float, y: float, heading: float,
                      max_distance: float = 100.0) -> float:
        """How far a disc as wide as the car (radius 0.5 m) can travel from ``(x, y)`` along
        ``heading`` before it touches an obstacle, capped at ``max_distance`` (0 when it
        touches one already)."""
        if not max_distance > 0:
            raise ConfigError(f"max_distance must be positive, got {max_distance!r}")
        end = (x + max_distance * math.cos(heading), y + max_distance * math.sin(heading))
        hit = self._space.segment_query_first((x, y), end, CAR_RADIUS, self._filter)
        return max_distance if hit is None else hit.alpha * max_distance

    def sense(self, x: float, y: float, heading: float) -> tuple[bool, ...]:
        """The eight sensor readings of a car at ``(x, y, heading)``, in ``SENSOR_NAMES``
        order."""
        query, flt, radius = self._space.point_query_nearest, self._filter, SENSOR_RADIUS
        if query((x, y), _SENSOR_REACH, flt) is None:
            return _ALL_CLEAR  # no obstacle within reach of any sensor: one query, not eight
        ch, sh = math.cos(heading), math.sin(heading)
        return tuple(query((x + ch * u - sh * w, y + sh * u + ch * w), radius, flt) is not None
                     for u, w in _SENSOR_OFFSETS)

    # -- gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        pose = (options or {}).get("pose")
        if pose is not None:
            x, y, heading, speed = self._check_pose(pose)
        elif self.fixed_start:
            x, y, heading, speed = FIXED_START
        else:
            x, y, heading, speed = self._random_safe_pose()
        self._x, self._y, self._heading = x, y, heading
        self._speed_index = int(round((speed - SPEED_LOW) / SPEED_STEP))
        self._collisions = 0
        self._started = True
        self._sensors = self.sense(x, y, heading)
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info(False)

    def step(self, action):
        if not self._started:
            raise reset_needed("SelfDrivingCar")
        a = check_action(action, ACTIONS)
        index, heading = self._speed_index, self._heading
        if a == ACCELERATE:
            index = min(index + 1, N_SPEEDS - 1)
        elif a == DECELERATE:
            index = max(index - 1, 0)
        elif a == TURN_LEFT:
            heading = (heading + TURN) % _TAU
        elif a == TURN_RIGHT:
            heading = (heading - TURN) % _TAU
        speed = SPEED_LOW + SPEED_STEP * index
        ch, sh = math.cos(heading), math.sin(heading)
        x, y = self._x + speed * DT * ch, self._y + speed * DT * sh
        hit = self._space.segment_query_first(
            (x - CAR_HALF_SEGMENT * ch, y - CAR_HALF_SEGMENT * sh),
            (x + CAR_HALF_SEGMENT * ch, y + CAR_HALF_SEGMENT * sh), CAR_RADIUS, self._filter)
        collided = hit is not None
        terminated = False
        if collided:
            self._collisions += 1
            reward = COLLISION_REWARD
            if self.reset_on_collision:
                x, y = self._x, self._y  # the pose before this step was collision-free
                heading = self._heading_to_open_space(x, y, self._heading)
                index = 0
            else:
                terminated = True
        else:
            reward = speed
        self._x, self._y, self._heading, self._speed_index = x, y, heading, index
        self._sensors = self.sense(x, y, heading)
        if self.render_mode == "human":
            self.render()
        return self._obs(), reward, terminated, False, self._info(collided)

    def _obs(self) -> np.ndarray:
        return np.array((*self._sensors, SPEED_LOW + SPEED_STEP * self._speed_index),
                        dtype=np.float32)

    def _info(self, collided: bool) -> dict:
        features = dict(zip(SENSOR_NAMES, self._sensors))
        features["speed"] = SPEED_LOW + SPEED_STEP * self._speed_index
        return {"features": features, "collided": collided, "collisions": self._collisions}

    # -- starts and the reset rule -------------------------------------------------------
    def _random_safe_pose(self) -> tuple[float, float, float, float]:
        rng = self.np_random
        for _ in range(10_000):
            x = float(rng.uniform(0.0, WORLD_WIDTH))
            y = float(rng.uniform(0.0, WORLD_HEIGHT))
            heading = float(rng.uniform(0.0, _TAU))
            speed = _speed(int(rng.integers(N_SPEEDS)))
            if not self.collides(x, y, heading, margin=START_MARGIN):
                return x, y, heading, speed
        raise ConfigError("no safe start found in 10,000 draws; the map leaves no room")

    def _heading_to_open_space(self, x: float, y: float, heading: float) -> float:
        """Of the 72 headings 5 degrees apart starting at ``heading``, the one with the longest
        free distance among those where the car's capsule is clear (``heading`` itself when
        none is: the pose was clear with it)."""
        candidates = [(heading + k * TURN) % _TAU for k in range(72)]
        distances = [self.free_distance(x, y, h) for h in candidates]
        for k in sorted(range(72), key=lambda k: (-distances[k], k)):
            if not self.collides(x, y, candidates[k]):
                return candidates[k]
        return heading

    def _check_pose(self, pose) -> tuple[float, float, float, float]:
        try:
            x, y, heading, speed = (float(v) for v in pose)
        except (TypeError, ValueError):
            raise ConfigError(f"reset option 'pose' must be (x, y, heading, speed) numbers, got "
                              f"{pose!r}") from None
        k = (speed - SPEED_LOW) / SPEED_STEP
        if not (SPEED_LOW <= speed <= SPEED_HIGH and abs(k - round(k)) < 1e-9):
            raise ConfigError(f"reset option 'pose': speed must be one of 1, 1.5, ..., 5, got "
                              f"{speed}")
        if not all(math.isfinite(v) for v in (x, y, heading)):
            raise ConfigError(f"reset option 'pose' must be finite, got {pose!r}")
        if self.collides(x, y, heading):
            raise ConfigError(f"reset option 'pose' {pose!r} puts the car in an obstacle")
        return x, y, heading % _TAU, speed

    # -- rendering -----------------------------------------------------------------------
    def render(self):
        return render_frame_or_window(self, "rdr_advice/SelfDrivingCar-v0", "SelfDrivingCar")

    def _draw(self) -> np.ndarray:
        frame = _background().copy()
        x, y, h = self._x, self._y, self._heading
        ch, sh = math.cos(h), math.sin(h)
        half_l, half_w = CAR_HALF_SEGMENT + CAR_RADIUS, CAR_RADIUS
        corners = [(x + ch * u - sh * w, y + sh * u + ch * w)
                   for u, w in ((-half_l, -half_w), (half_l, -half_w), (half_l, half_w),
                                (-half_l, half_w))]
        _render.fill_polygon(frame, _VIEW.pts(corners), _CAR)
        nose = _VIEW.px(x + ch * 0.8, y + sh * 0.8)
        _render.fill_circle(frame, nose[0], nose[1], 2.5, (255, 255, 255))
        for (u, w), on in zip(_SENSOR_OFFSETS, self._sensors):
            c, r = _VIEW.px(x + ch * u - sh * w, y + sh * u + ch * w)
            _render.fill_circle(frame, c, r, SENSOR_RADIUS * _SCALE,
                                _SENSOR_ON if on else _SENSOR_OFF)
        return frame

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None


# -- the profile ------------------------------------------------------------------------------

ENV_ID = "rdr_advice/SelfDrivingCar-v0"
#: the same world with ``reset_on_collision=True``: [NCA] section 4.2's collision rule
RESET_ID = "rdr_advice/SelfDrivingCarReset-v0"


def profile():
    """The :class:`~rdr_advice.profiles.EnvProfile` of :data:`ENV_ID` (entry point of the
    ``rdr_advice.profiles`` group): tabular Q-learning with the paper's parameters (alpha 0.1,
    gamma 0.999, epsilon 0.01), k-means on 600 trainer states, the rule oracle of
    :class:`~rdr_advice.users.oracles.SelfDrivingCarOracle`, the knowledge level ``avoid``, no
    frame from features, 3,000 steps per episode, and a collision is an episode that ended
    before its limit."""
    from rdr_advice.profiles import EARLY_END, EnvProfile
    from rdr_advice.users.oracles import SelfDrivingCarOracle

    return EnvProfile(
        ENV_ID, schema=SCHEMA, learner="tabular",
        learner_config={"alpha": 0.1, "gamma": 0.999, "epsilon": 0.01},
        cluster_config={"n_clusters": 24, "trainer_steps": 600},
        oracle=lambda actions: SelfDrivingCarOracle(tuple(actions)),
        knowledge={"avoid": Path(__file__).resolve().parent / "knowledge" / "sc-avoid.rdr"},
        no_frame=NO_FRAME_OF_FEATURES, max_episode_steps=3000, collision=EARLY_END)


def reset_profile():
    """The profile of :data:`RESET_ID`: :func:`profile`'s, except that a collision no longer
    ends an episode (every episode runs to the 3,000-step limit), so the profile names no
    collision signal (the REPL's pause on a collision needs one)."""
    from dataclasses import replace

    return replace(profile(), env_id=RESET_ID, collision=None)
