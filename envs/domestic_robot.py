"""Domestic robot: a round robot drives to a target, seeing its world as a 64 x 64 image taken
from above. Two worlds share the machinery: our furnished room and the [SEN] code's arena.

Registered ids: ``rdr_advice/DomesticRobot-v0`` (:class:`DomesticRobotEnv`, the room, 300
steps per episode by the registry's ``TimeLimit``) and ``rdr_advice/DomesticRobotArena-v0``
(:class:`DomesticRobotEnv` with ``world="arena"``: the arena, reflex driving, 300 *world*
steps per episode counted by the environment itself).

## Description

After Nguyen et al. (2023, [SEN]), whose Webots worlds are rebuilt here in 2D with pymunk
(``x`` to the right, ``y`` up, metres).

**The room** (``world="room"``, the default; "ours", the first wave's reading of the paper's
text). An 8 m x 8 m walled room with furniture as static pymunk shapes. The robot (a disc of
radius 0.3 m) starts at the top left, ``(1, 7)``, facing east, and must reach the target, a
disc of radius 0.5 m at ``(7.2, 0.8)`` in the lower right, without touching anything. The
fixed furniture (:data:`FIXED_LAYOUT`): a wardrobe against the top wall ``[3.0, 4.4] x [6.4,
8.0]``, a bed against the left wall ``[0, 2.2] x [2.8, 4.8]``, a round table (radius 0.8 m) at
``(4.3, 4.2)``, a sofa against the right wall ``[5.8, 8] x [5.0, 5.8]``, a round chair (radius
0.45 m) at ``(6.2, 2.8)`` and a shelf against the bottom wall ``[3.4, 5.4] x [0, 0.5]``.
``random_layout=True`` draws a new layout on every reset instead (see Starting State).

**The arena** (``world="arena"``; the [SEN] code's ``mybot.wbt`` world and its
``Supervisor.py`` / ``RobotController.py`` controllers). A 1 m x 1 m arena, ``x`` and ``y``
in ``[-0.5, 0.5]``, walled (touching or leaving it is a collision). The robot, a disc of
radius 0.045 m (the Webots body cylinder), starts at the centre ``(0, 0)`` facing south
(:data:`ARENA_START_POSE`) and must bring its centre within 0.08 m in ``x`` and in ``y`` of
the target ``(-0.3, -0.3)`` (:data:`ARENA_TARGET`; 0.42 m from the start, a square zone that
is not drawn: nothing marks it in the Webots world). Four boxes (:data:`ARENA_LAYOUT`, the
world file's boxes, each in its colour): green ``[-0.40, -0.10] x [0.20, 0.30]``, blue
``[0.154, 0.454] x [-0.268, -0.168]``, yellow ``[-0.166, -0.116] x [-0.434, -0.134]`` (it
walls the target's pocket off from the east) and pink ``[0.315, 0.465] x [0.06, 0.14]``.

Taken from the [SEN] code: the arena's size and its walls, the start at the centre, the
target ``(-0.3, 0.3)`` in Webots' ``(x, z)`` and its 0.08 m tolerance, the boxes' centres and
sizes, the robot's radius, where its two distance sensors sit (``(+-0.02, 0.042)`` m in the
robot's frame: on the rim, 25.5 degrees either side of the heading) and where they look
(+-0.5 rad from the heading), their 0.15 m range and their "obstacle" reading (above 500 of
1024, which their lookup table gives below 0.1012 m), the reflex, the rewards and the
300-step episodes. Our reading: Webots' ``z`` becomes ``-y`` (the top camera's image has
``-z`` up, so the picture is the camera's); the start heading is exactly south (the code's
rotation of 3.2 rad is 3.3 degrees off it, which would take every heading off the 30-degree
grid); the two boxes turned by 0.05 and 0.14 rad are axis-aligned; each sensor is one ray
along its axis (Webots casts two over a 1 rad aperture and averages them); a forward step is
1 cm (the code's 3 rad/s on 2.5 cm wheels for a few 32 ms steps drives about 5 to 10 mm) and
a turn 30 degrees on the spot (the code's sensor-dependent wheel speeds turn about 15 to 30
degrees a step).

## Observation Space

``Box(0, 255, (64, 64, 3), uint8)``: the world from above, row 0 at the top (the room: 8
pixels per metre; the arena: 64 pixels per metre). Floor beige, walls (the 1-pixel frame) dark
grey, furniture brown (the arena's boxes in their colours), the room's target green, the robot
a blue disc with one white pixel 2 pixels from its centre in its heading. The robot is given no
coordinates.

## Action Space

``Discrete(3)``: ``0`` forward (the room: 0.3 m, i.e. 3 m/s for 0.1 s; the arena: 0.01 m),
``1`` turn_left (+30 degrees on the spot), ``2`` turn_right (-30 degrees on the spot).

## Transition Dynamics

A turn changes the heading only. Forward moves the robot one step along its heading unless its
disc would then overlap a wall or an obstacle: that is a collision, and the robot is put back
at the start pose. Two distance sensors at its "eyes" measure the free distance along their
rays up to the sensor range: the room's eyes sit on the rim at +-30 degrees from the heading
and look along +-20 degrees over 2 m; the arena's (above).

**Reflex and decisions** (``reflex=True``, the arena's default; [SEN] code). A *decision
state* is one where either sensor sees an obstacle: a free distance below
:attr:`DomesticRobotEnv.obstacle_distance` (the arena: 0.1012 m of its 0.15 m range, the code's
reading above 500). Elsewhere the robot drives straight by reflex. One ``step(action)`` applies
the action (one *world step*) and then drives forward, one world step at a time, until the
robot stands in a decision state, the target is reached, or the episode's world-step limit is
spent; the agent sees only decision states. ``reset()`` likewise drives from the start to the
first decision state. ``info["world_steps"]`` is the number of world steps the call consumed
(on ``reset``, the reflex steps before the first decision).

## Reward

-0.1 for a turn, 0 for a forward move, -100 for a collision (the robot goes back to the start;
the episode goes on), +1000 for reaching the target. A reflex ``step`` returns the sum over its
world steps (forward moves are free, so: the action's reward, -100 per collision on the way and
+1000 on arrival). The room's target is reached by a forward move whose end point lies within
its 0.5 m; the arena's when, after any world step, the robot's centre lies within 0.08 m of it
in ``x`` and in ``y``.

## Starting State

The start pose (the room: ``(1, 7)`` facing east; the arena: the centre facing south), always
(``reset(options={"pose": (x, y, heading_rad)})`` starts elsewhere, for tests and oracles;
collisions still return the robot to the start pose). With ``random_layout=True`` (the room
only) each reset draws a layout from ``self.np_random``: 4 to 7 pieces (boxes 0.5-2 m a side or
discs of radius 0.3-0.8 m) placed uniformly, kept clear of the start and the target, redrawn
until a robot-sized disc can travel from the start to the target (checked on a 10 cm grid).

## Episode End

Terminated when the target is reached. The room is truncated after 300 steps by the
registry's ``TimeLimit`` (``max_episode_steps``, which callers can change). The arena counts
world steps itself: ``max_world_steps=300`` (reflex steps included; ``None`` for no limit) and
truncates the call in which the limit is spent, so a reflex run never overshoots it; the
arena is registered without a ``TimeLimit``.

## Features

``info["features"]``, on every ``reset`` and ``step``, described by ``env.unwrapped.schema``:
``left_distance`` and ``right_distance`` (float in ``[0, 1]``: the free distance seen by that
eye divided by the sensor range; 1 when nothing is within range) and ``touch`` (bool: a
collision on this step; with reflex, on any world step of this call). Actions: ``forward``,
``turn_left``, ``turn_right``. ``info`` also holds ``collisions`` (the count in this episode)
and ``reached`` (the target was reached on this step), and with reflex ``world_steps``.

For oracles and tests, not observed by the agent: :attr:`DomesticRobotEnv.pose`,
:attr:`~DomesticRobotEnv.obstacles`, :attr:`~DomesticRobotEnv.start_pose`,
:attr:`~DomesticRobotEnv.target`, :attr:`~DomesticRobotEnv.room_size`,
:attr:`~DomesticRobotEnv.room_origin`, :attr:`~DomesticRobotEnv.sensors`,
:attr:`~DomesticRobotEnv.world_steps`, :meth:`~DomesticRobotEnv.collides`,
:meth:`~DomesticRobotEnv.distances` (the two eyes' readings from any pose),
:meth:`~DomesticRobotEnv.sees_obstacle`, :meth:`~DomesticRobotEnv.transition` (one world step
from any pose, without changing the env) and :meth:`~DomesticRobotEnv.advance` (one reflex
``step`` from any pose).

## Arguments

``gymnasium.make("rdr_advice/DomesticRobot-v0", render_mode=None, random_layout=False)``;
``gymnasium.make("rdr_advice/DomesticRobotArena-v0", render_mode=None, reflex=True,
max_world_steps=300)``. ``DomesticRobotEnv(render_mode=None, *, world="room",
random_layout=False, reflex=None, max_world_steps=None)``: ``reflex=None`` is the world's
default (the room: off, the arena: on) and ``max_world_steps=None`` no limit of the env's own.
``render_mode`` is ``None``, ``"rgb_array"`` (a 400 x 400 frame drawn with numpy, with the
sensor rays and the target) or ``"human"`` (a pygame window).

## Version History

* v0: initial version (pymunk room, 64 x 64 RGB observation, distance and touch features).
  The arena (``DomesticRobotArena-v0``) and the ``world``, ``reflex`` and ``max_world_steps``
  arguments came later without changing the room's dynamics or images.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import gymnasium
import numpy as np
import pymunk
from gymnasium import spaces

from rdr_advice.checks import is_int
from rdr_advice.errors import ConfigError

from rdr_advice.schema import Feature, FeatureSchema

from . import ARENA_ID, ROOM_ID, _render
from ._common import Box, check_action, check_render_mode, render_frame_or_window, reset_needed

__all__ = ["DomesticRobotEnv", "RobotPose", "Box", "Circle", "Target", "SquareTarget",
           "Transition", "Advance", "SensorGeometry", "SCHEMA", "FIXED_LAYOUT", "WORLDS",
           "ARENA_LAYOUT", "ARENA_START_POSE", "ARENA_TARGET", "ROBOT_COLOUR", "NOSE_COLOUR"]

ROOM_SIZE = 8.0
ROBOT_RADIUS = 0.3
STEP_LENGTH = 0.3
TURN = math.radians(30.0)
EYE_BEARING = math.radians(30.0)
RAY_BEARING = math.radians(20.0)
SENSOR_RANGE = 2.0
IMAGE_SIZE = 64
TURN_REWARD, FORWARD_REWARD, COLLISION_REWARD, TARGET_REWARD = -0.1, 0.0, -100.0, 1000.0
_TAU = 2.0 * math.pi
#: why no frame can be drawn from a state's features alone (see envs.frame_of_features)
NO_FRAME_OF_FEATURES = ("its features (two distances and touch) do not say where the robot is "
                        "or which way it heads")

ACTIONS = ("forward", "turn_left", "turn_right")
FORWARD, TURN_LEFT, TURN_RIGHT = range(3)

SCHEMA = FeatureSchema(
    features=(
        Feature("left_distance", "float", 0.0, 1.0),
        Feature("right_distance", "float", 0.0, 1.0),
        Feature("touch", "bool"),
    ),
    actions=ACTIONS,
)


class Circle(NamedTuple):
    """A round obstacle of ``radius`` centred at ``(x, y)`` (metres)."""

    x: float
    y: float
    radius: float


class Target(NamedTuple):
    """The target zone: reached when the robot's centre is within ``radius`` of ``(x, y)``."""

    x: float
    y: float
    radius: float


class SquareTarget(NamedTuple):
    """A square target zone: reached when the robot's centre is within ``half_width`` of
    ``(x, y)`` in ``x`` and in ``y`` (the [SEN] code's test)."""

    x: float
    y: float
    half_width: float


class RobotPose(NamedTuple):
    """The robot's centre (m) and heading (radians, counter-clockwise from east)."""

    x: float
    y: float
    heading: float


class Transition(NamedTuple):
    """The result of one action from a pose: the new pose (the start pose after a collision),
    whether the move collided, and whether it reached the target."""

    pose: RobotPose
    collided: bool
    reached: bool


class Advance(NamedTuple):
    """The result of one reflex ``step`` from a pose (:meth:`DomesticRobotEnv.advance`): the
    pose where it stopped, the world steps it took, its summed reward, the collisions on the
    way and whether it reached the target."""

    pose: RobotPose
    world_steps: int
    reward: float
    collisions: int
    reached: bool


class SensorGeometry(NamedTuple):
    """Where the two eyes sit and look: on a circle of ``eye_radius`` around the centre at
    ``+-eye_bearing`` from the heading, each casting one ray at ``+-ray_bearing`` over
    ``sensor_range`` metres; ``obstacle_distance`` (metres, ``None`` in a world without
    reflex) is the free distance below which an eye sees an obstacle."""

    eye_radius: float
    eye_bearing: float
    ray_bearing: float
    sensor_range: float
    obstacle_distance: float | None


START_POSE = RobotPose(1.0, 7.0, 0.0)
TARGET = Target(7.2, 0.8, 0.5)
FIXED_LAYOUT: tuple[Box | Circle, ...] = (
    Box(3.0, 6.4, 4.4, 8.0),    # wardrobe
    Box(0.0, 2.8, 2.2, 4.8),    # bed
    Circle(4.3, 4.2, 0.8),      # table
    Box(5.8, 5.0, 8.0, 5.8),    # sofa
    Circle(6.2, 2.8, 0.45),     # chair
    Box(3.4, 0.0, 5.4, 0.5),    # shelf
)


def _webots_box(x: float, z: float, size_x: float, size_z: float) -> Box:
    """A box of the world file (centre ``(x, z)``, sizes along ``x`` and ``z``) in our frame."""
    return Box(round(x - size_x / 2, 4), round(-z - size_z / 2, 4), round(x + size_x / 2, 4),
               round(-z + size_z / 2, 4))


ARENA_HALF = 0.5
ARENA_START_POSE = RobotPose(0.0, 0.0, 1.5 * math.pi)   # facing south
ARENA_TARGET = SquareTarget(-0.3, -0.3, 0.08)
ARENA_LAYOUT: tuple[Box, ...] = (
    _webots_box(-0.25, -0.25, 0.3, 0.1),          # green box
    _webots_box(0.304313, 0.217979, 0.3, 0.1),    # blue box (turned 0.048 rad in Webots)
    _webots_box(-0.14067, 0.283697, 0.05, 0.3),   # yellow box (turned 0.138 rad in Webots)
    _webots_box(0.39, -0.1, 0.15, 0.08),          # pink ("red") box
)
#: the sensors' "obstacle" reading (above 500 of the lookup table's 1024 at 0.05 m, 0 at 0.15 m)
ARENA_OBSTACLE_DISTANCE = 0.05 + 0.10 * (1024 - 500) / 1024

_FLOOR, _WALL, _FURNITURE, _TARGET = (214, 204, 180), (60, 60, 60), (130, 85, 45), (40, 170, 70)
_ROBOT, _NOSE, _RAY = (30, 70, 210), (255, 255, 255), (220, 30, 30)
#: the colours of the robot's disc and of its heading pixel in the observation
ROBOT_COLOUR, NOSE_COLOUR = _ROBOT, _NOSE
_ARENA_BOXES = ((0, 200, 0), (40, 60, 230), (235, 210, 0), (240, 40, 90))
_NOSE_PX = 2.0
_NOSE_PIXEL = np.array(_NOSE, dtype=np.uint8)
_ROBOT_PIXEL = np.array(_ROBOT, dtype=np.uint8)


@dataclass(frozen=True)
class _World:
    """The constants of one world (see the module docstring)."""

    name: str
    origin: float                 # the world is [origin, origin + size]^2
    size: float
    robot_radius: float
    step_length: float
    turn: float
    sensors: SensorGeometry
    start: RobotPose
    target: Target | SquareTarget
    layout: tuple
    colours: tuple | None         # per layout item; None: furniture brown
    target_in_image: bool
    reflex: bool                  # the default of the ``reflex`` argument
    max_world_steps: int | None   # the default of ``max_world_steps``

    @property
    def top(self) -> float:
        return self.origin + self.size


_ROOM = _World("room", 0.0, ROOM_SIZE, ROBOT_RADIUS, STEP_LENGTH, TURN,
               SensorGeometry(ROBOT_RADIUS, EYE_BEARING, RAY_BEARING, SENSOR_RANGE, None),
               START_POSE, TARGET, FIXED_LAYOUT, None, True, False, None)
_ARENA = _World("arena", -ARENA_HALF, 2 * ARENA_HALF, 0.045, 0.01, TURN,
                SensorGeometry(0.045, math.atan2(0.02, 0.042), 0.5, 0.15,
                               ARENA_OBSTACLE_DISTANCE),
                ARENA_START_POSE, ARENA_TARGET, ARENA_LAYOUT, _ARENA_BOXES, False, True, 300)
_WORLDS = {"room": _ROOM, "arena": _ARENA}
#: the worlds of ``DomesticRobotEnv(world=...)``
WORLDS = tuple(_WORLDS)


def _walls(world: _World) -> tuple[Box, ...]:
    lo, hi = world.origin, world.top
    return (Box(lo - 1.0, lo - 1.0, hi + 1.0, lo), Box(lo - 1.0, hi, hi + 1.0, hi + 1.0),
            Box(lo - 1.0, lo, lo, hi), Box(hi, lo, hi + 1.0, hi))


_WALLS = _walls(_ROOM)


def _draw_room(world: _World, view: _render.View, obstacles, wall_px: int, colours=None,
               target: bool = True) -> np.ndarray:
    frame = view.blank(_FLOOR)
    if target:
        t = world.target
        c, r = view.px(t.x, t.y)
        if isinstance(t, SquareTarget):
            c1, r1 = view.px(t.x + t.half_width, t.y - t.half_width)
            _render.fill_rect(frame, 2 * c - c1, 2 * r - r1, c1, r1, _TARGET)
        else:
            _render.fill_circle(frame, c, r, t.radius * view.scale, _TARGET)
    for i, item in enumerate(obstacles):
        colour = _FURNITURE if colours is None else colours[i]
        if isinstance(item, Box):
            c0, r0 = view.px(item.x0, item.y0)
            c1, r1 = view.px(item.x1, item.y1)
            _render.fill_rect(frame, c0, r0, c1, r1, colour)
        else:
            c, r = view.px(item.x, item.y)
            _render.fill_circle(frame, c, r, item.radius * view.scale, colour)
    frame[:wall_px], frame[-wall_px:] = _WALL, _WALL
    frame[:, :wall_px], frame[:, -wall_px:] = _WALL, _WALL
    return frame


def _distance_to(item: Box | Circle, x, y):
    """Distance from points ``(x, y)`` (arrays or floats) to an obstacle (0 inside it)."""
    if isinstance(item, Box):
        dx = np.maximum(np.maximum(item.x0 - x, x - item.x1), 0.0)
        dy = np.maximum(np.maximum(item.y0 - y, y - item.y1), 0.0)
        return np.hypot(dx, dy)
    return np.maximum(np.hypot(x - item.x, y - item.y) - item.radius, 0.0)


class DomesticRobotEnv(gymnasium.Env):
    """The domestic robot; see the module docstring for the specification."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 15}
    schema = SCHEMA

    def __init__(self, render_mode: str | None = None, *, world: str = "room",
                 random_layout: bool = False, reflex: bool | None = None,
                 max_world_steps: int | None = None) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        if world not in _WORLDS:
            raise ConfigError(f"world must be one of {', '.join(repr(w) for w in WORLDS)}, got "
                              f"{world!r}")
        self._w = w = _WORLDS[world]
        self.world = world
        if not isinstance(random_layout, (bool, np.bool_)):
            raise ConfigError(f"random_layout must be True or False, got {random_layout!r}")
        if random_layout and world != "room":
            raise ConfigError(f"random_layout draws rooms; the {world} has its fixed boxes")
        self.random_layout = bool(random_layout)
        if reflex is None:
            reflex = w.reflex
        if not isinstance(reflex, (bool, np.bool_)):
            raise ConfigError(f"reflex must be True, False or None, got {reflex!r}")
        if reflex and w.sensors.obstacle_distance is None:
            raise ConfigError(f"the {world} has no obstacle reading to drive by reflex; "
                              "reflex=True needs world='arena'")
        self.reflex = bool(reflex)
        if max_world_steps is not None and (not is_int(max_world_steps) or max_world_steps < 1):
            raise ConfigError(f"max_world_steps must be a positive int or None, got "
                              f"{max_world_steps!r}")
        self.max_world_steps = None if max_world_steps is None else int(max_world_steps)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.observation_space = spaces.Box(0, 255, (IMAGE_SIZE, IMAGE_SIZE, 3), dtype=np.uint8)
        self._filter = pymunk.ShapeFilter()
        self._obs_view = _render.View(w.origin, w.origin, w.top, w.top, IMAGE_SIZE / w.size)
        self._frame_view = _render.View(w.origin, w.origin, w.top, w.top, 400.0 / w.size)
        rows, cols = _render.disc_offsets(w.robot_radius * self._obs_view.scale)
        self._disc_flat = rows * IMAGE_SIZE + cols
        self._disc_reach = int(max(np.abs(rows).max(), np.abs(cols).max()))
        self._walls = _walls(w)
        if w.sensors.obstacle_distance is None:
            self._level = -1.0
        else:
            self._level = w.sensors.obstacle_distance / w.sensors.sensor_range
        self._build(w.layout)
        self._x, self._y, self._heading = w.start
        self._left = self._right = 1.0
        self._touch = False
        self._collisions = 0
        self._world_steps = 0
        self._started = False
        self._window: _render.HumanWindow | None = None

    # -- the world -----------------------------------------------------------------------
    def _build(self, layout) -> None:
        space = pymunk.Space()
        body = space.static_body
        for item in self._walls + tuple(layout):
            if isinstance(item, Box):
                shape = pymunk.Poly(body, [(item.x0, item.y0), (item.x1, item.y0),
                                           (item.x1, item.y1), (item.x0, item.y1)])
            else:
                shape = pymunk.Circle(body, item.radius, (item.x, item.y))
            space.add(shape)
        self._space = space
        self._layout = tuple(layout)
        w = self._w
        colours = w.colours if self._layout == w.layout else None
        self._obs_background = _draw_room(w, self._obs_view, self._layout, 1, colours,
                                          w.target_in_image)
        self._frame_background: np.ndarray | None = None

    def _random_layout(self) -> tuple[Box | Circle, ...]:
        rng = self.np_random
        for _ in range(200):
            layout: list[Box | Circle] = []
            count = int(rng.integers(4, 8))
            tries = 0
            while len(layout) < count and tries < 200:
                tries += 1
                if rng.random() < 0.6:
                    w, h = rng.uniform(0.5, 2.0, size=2)
                    x0, y0 = rng.uniform(0.0, ROOM_SIZE - w), rng.uniform(0.0, ROOM_SIZE - h)
                    item: Box | Circle = Box(float(x0), float(y0), float(x0 + w), float(y0 + h))
                else:
                    radius = float(rng.uniform(0.3, 0.8))
                    cx, cy = rng.uniform(radius, ROOM_SIZE - radius, size=2)
                    item = Circle(float(cx), float(cy), radius)
                clear_start = _distance_to(item, START_POSE.x, START_POSE.y) > ROBOT_RADIUS + 0.5
                clear_target = _distance_to(item, TARGET.x, TARGET.y) > TARGET.radius + 0.3
                if clear_start and clear_target:
                    layout.append(item)
            if _target_reachable(layout):
                return tuple(layout)
        raise ConfigError("no random layout with a free path to the target in 200 draws")

    # -- for oracles and tests, not observed by the agent --------------------------------
    @property
    def pose(self) -> RobotPose:
        """The robot's pose (for oracles and tests; not observed by the agent)."""
        if not self._started:
            raise reset_needed("DomesticRobot")
        return RobotPose(self._x, self._y, self._heading)

    @property
    def obstacles(self) -> tuple[Box | Circle, ...]:
        """The furniture (boxes) of the current layout, without the walls (for oracles and
        tests; not observed by the agent). The walls bound the square ``[room_origin,
        room_origin + room_size]`` on both axes."""
        return self._layout

    @property
    def room_size(self) -> float:
        """The side of the square room (or arena) in metres."""
        return self._w.size

    @property
    def room_origin(self) -> float:
        """The lowest ``x`` (and ``y``) inside the walls: 0 in the room, -0.5 in the arena."""
        return self._w.origin

    @property
    def start_pose(self) -> RobotPose:
        """Where every episode starts and every collision returns the robot."""
        return self._w.start

    @property
    def target(self) -> Target | SquareTarget:
        """The target zone (for oracles and tests; not observed by the agent)."""
        return self._w.target

    @property
    def robot_radius(self) -> float:
        return self._w.robot_radius

    @property
    def step_length(self) -> float:
        """The length of a forward move in metres."""
        return self._w.step_length

    @property
    def sensors(self) -> SensorGeometry:
        """The eyes' geometry and, with reflex, the obstacle distance (see
        :class:`SensorGeometry`)."""
        s = self._w.sensors
        return s if self.reflex else s._replace(obstacle_distance=None)

    @property
    def obstacle_distance(self) -> float | None:
        """The free distance (m) below which an eye sees an obstacle: decision states of the
        reflex (``None`` without reflex)."""
        return self.sensors.obstacle_distance

    @property
    def world_steps(self) -> int:
        """World steps taken in this episode so far (reflex steps included)."""
        return self._world_steps

    def collides(self, x: float, y: float) -> bool:
        """Whether the robot's disc centred at ``(x, y)`` overlaps a wall or the furniture."""
        return self._space.point_query_nearest((x, y), self._w.robot_radius,
                                               self._filter) is not None

    def transition(self, pose: RobotPose | tuple, action: int) -> Transition:
        """The outcome of ``action`` from ``pose``: one world step of the env's dynamics (the
        env is unchanged)."""
        a = check_action(action, ACTIONS)
        x, y, heading = (float(v) for v in pose)
        w = self._w
        if w is _ROOM:
            if a == TURN_LEFT:
                return Transition(RobotPose(x, y, (heading + TURN) % _TAU), False, False)
            if a == TURN_RIGHT:
                return Transition(RobotPose(x, y, (heading - TURN) % _TAU), False, False)
            nx, ny = x + STEP_LENGTH * math.cos(heading), y + STEP_LENGTH * math.sin(heading)
            if self._space.point_query_nearest((nx, ny), ROBOT_RADIUS, self._filter) is not None:
                return Transition(START_POSE, True, False)
            dx, dy = nx - TARGET.x, ny - TARGET.y
            return Transition(RobotPose(nx, ny, heading), False,
                              dx * dx + dy * dy <= TARGET.radius * TARGET.radius)
        if a == FORWARD:
            nx = x + w.step_length * math.cos(heading)
            ny = y + w.step_length * math.sin(heading)
            if self._space.point_query_nearest((nx, ny), w.robot_radius,
                                               self._filter) is not None:
                return Transition(w.start, True, False)
            pose = RobotPose(nx, ny, heading)
        else:
            turn = w.turn if a == TURN_LEFT else -w.turn
            pose = RobotPose(x, y, (heading + turn) % _TAU)
        return Transition(pose, False, self._in_target(pose.x, pose.y))

    def _in_target(self, x: float, y: float) -> bool:
        t = self._w.target
        if isinstance(t, SquareTarget):
            return abs(x - t.x) <= t.half_width and abs(y - t.y) <= t.half_width
        dx, dy = x - t.x, y - t.y
        return dx * dx + dy * dy <= t.radius * t.radius

    def distances(self, pose: RobotPose | tuple) -> tuple[float, float]:
        """The normalised ``(left_distance, right_distance)`` seen from ``pose``."""
        x, y, heading = (float(v) for v in pose)
        query, flt = self._space.segment_query_first, self._filter
        s = self._w.sensors
        eye_r, eye_b, ray_b, reach = s.eye_radius, s.eye_bearing, s.ray_bearing, s.sensor_range
        out = []
        for side in (1.0, -1.0):
            eye_angle, ray_angle = heading + side * eye_b, heading + side * ray_b
            ex, ey = x + eye_r * math.cos(eye_angle), y + eye_r * math.sin(eye_angle)
            end = (ex + reach * math.cos(ray_angle), ey + reach * math.sin(ray_angle))
            hit = query((ex, ey), end, 0.0, flt)
            out.append(1.0 if hit is None else float(hit.alpha))
        return out[0], out[1]

    def sees_obstacle(self, pose: RobotPose | tuple) -> bool:
        """Whether ``pose`` is a decision state: an eye sees an obstacle closer than
        :attr:`obstacle_distance` (always ``False`` without reflex)."""
        if not self.reflex:
            return False
        left, right = self.distances(pose)
        return left < self._level or right < self._level

    def advance(self, pose: RobotPose | tuple, action: int,
                max_world_steps: int | None = None) -> Advance:
        """One reflex ``step`` from ``pose`` (the env is unchanged): ``action``, then forward
        until a decision state, the target, or ``max_world_steps`` world steps (``None``: no
        limit; a reflex run always ends at an obstacle). Without reflex: just the action."""
        a = check_action(action, ACTIONS)
        pose = RobotPose(*(float(v) for v in pose))
        result = self._advance(pose, a, max_world_steps)
        return Advance(result[0], result[1], result[2], result[3], result[4])

    def _advance(self, pose: RobotPose, action: int, limit: int | None):
        """``(pose, world steps, reward, collisions, reached, left, right)`` of one reflex run."""
        steps = collisions = 0
        reward = 0.0
        left = right = 1.0
        reached = False
        a = action
        while True:
            pose, collided, reached = self.transition(pose, a)
            steps += 1
            if collided:
                collisions += 1
                reward += COLLISION_REWARD
            elif reached:
                reward += TARGET_REWARD
            else:
                reward += FORWARD_REWARD if a == FORWARD else TURN_REWARD
            left, right = self.distances(pose)
            if reached or not self.reflex or (limit is not None and steps >= limit) \
                    or left < self._level or right < self._level:
                return pose, steps, reward, collisions, reached, left, right
            a = FORWARD

    # -- gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self.random_layout:
            self._build(self._random_layout())
        pose = (options or {}).get("pose")
        self._x, self._y, self._heading = self._w.start if pose is None else \
            self._check_pose(pose)
        self._touch = False
        self._collisions = 0
        self._world_steps = 0
        self._started = True
        self._left, self._right = self.distances((self._x, self._y, self._heading))
        if self.reflex:
            self._reflex_to_decision()
        if self.render_mode == "human":
            self.render()
        info = self._info(False)
        if self.reflex:
            info["world_steps"] = self._world_steps
        return self._obs(), info

    def _reflex_to_decision(self) -> None:
        """Drive forward from the reset pose until a decision state, the target zone or the
        limit (reset's reflex: its collisions count, its rewards are not reported)."""
        limit = self.max_world_steps
        pose = RobotPose(self._x, self._y, self._heading)
        while not (self._left < self._level or self._right < self._level
                   or self._in_target(pose.x, pose.y)
                   or (limit is not None and self._world_steps >= limit)):
            pose, collided, _ = self.transition(pose, FORWARD)
            self._world_steps += 1
            self._collisions += collided
            self._left, self._right = self.distances(pose)
        self._x, self._y, self._heading = pose

    def step(self, action):
        if not self._started:
            raise reset_needed("DomesticRobot")
        a = check_action(action, ACTIONS)
        limit = self.max_world_steps
        left_here = None if limit is None else max(limit - self._world_steps, 1)
        pose, steps, reward, collisions, reached, left, right = self._advance(
            RobotPose(self._x, self._y, self._heading), a, left_here)
        self._world_steps += steps
        self._collisions += collisions
        self._x, self._y, self._heading = pose
        self._touch = collisions > 0
        self._left, self._right = left, right
        truncated = not reached and limit is not None and self._world_steps >= limit
        if self.render_mode == "human":
            self.render()
        info = self._info(reached)
        if self.reflex:
            info["world_steps"] = steps
        return self._obs(), reward, reached, truncated, info

    def _check_pose(self, pose) -> RobotPose:
        try:
            x, y, heading = (float(v) for v in pose)
        except (TypeError, ValueError):
            raise ConfigError(f"reset option 'pose' must be (x, y, heading) numbers, got "
                              f"{pose!r}") from None
        if not all(math.isfinite(v) for v in (x, y, heading)):
            raise ConfigError(f"reset option 'pose' must be finite, got {pose!r}")
        if self.collides(x, y):
            raise ConfigError(f"reset option 'pose' {pose!r} puts the robot in an obstacle or "
                              "outside the room")
        return RobotPose(x, y, heading % _TAU)

    def _obs(self) -> np.ndarray:
        image = self._obs_background.copy()
        w = self._w
        scale = self._obs_view.scale
        reach = self._disc_reach
        # a collision-free centre is a robot radius from the walls, so the disc and the nose
        # stay inside the image; the clamp only guards the indices
        col = min(max(int((self._x - w.origin) * scale), reach), IMAGE_SIZE - 1 - reach)
        row = min(max(int((w.top - self._y) * scale), reach), IMAGE_SIZE - 1 - reach)
        image.reshape(-1, 3)[self._disc_flat + (row * IMAGE_SIZE + col)] = _ROBOT_PIXEL
        image[row - int(round(_NOSE_PX * math.sin(self._heading))),
              col + int(round(_NOSE_PX * math.cos(self._heading)))] = _NOSE_PIXEL
        return image

    def _info(self, reached: bool) -> dict:
        return {"features": {"left_distance": self._left, "right_distance": self._right,
                             "touch": self._touch},
                "collisions": self._collisions, "reached": reached}

    # -- rendering -----------------------------------------------------------------------
    def render(self):
        env_id = ("rdr_advice/DomesticRobot-v0" if self._w is _ROOM
                  else "rdr_advice/DomesticRobotArena-v0")
        return render_frame_or_window(self, env_id, "DomesticRobot")

    def _draw(self) -> np.ndarray:
        view = self._frame_view
        w = self._w
        if self._frame_background is None:
            colours = w.colours if self._layout == w.layout else None
            self._frame_background = _draw_room(w, view, self._layout, 6, colours, True)
        frame = self._frame_background.copy()
        x, y, h = self._x, self._y, self._heading
        s = w.sensors
        for side, seen in ((1.0, self._left), (-1.0, self._right)):
            eye_angle, ray_angle = h + side * s.eye_bearing, h + side * s.ray_bearing
            ex = x + s.eye_radius * math.cos(eye_angle)
            ey = y + s.eye_radius * math.sin(eye_angle)
            reach = seen * s.sensor_range
            end = (ex + reach * math.cos(ray_angle), ey + reach * math.sin(ray_angle))
            _render.draw_segment(frame, view.px(ex, ey), view.px(*end), 2.0, _RAY)
        c, r = view.px(x, y)
        radius = w.robot_radius
        _render.fill_circle(frame, c, r, radius * view.scale, _ROBOT)
        nose = view.px(x + 0.8 * radius * math.cos(h), y + 0.8 * radius * math.sin(h))
        _render.draw_segment(frame, (c, r), nose, 4.0, _NOSE)
        return frame

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None


def _target_reachable(layout, cell: float = 0.1) -> bool:
    """Whether a robot-sized disc can travel from the start to the target through ``layout``
    (the room).

    A 4-connected flood fill over the cells of a ``cell``-metre grid whose centres are more
    than the robot's radius plus half a cell from every obstacle and wall, so that the straight
    moves between neighbouring free centres are collision-free (a sufficient test).
    """
    n = int(round(ROOM_SIZE / cell))
    clearance = ROBOT_RADIUS + cell / 2
    centres = (np.arange(n) + 0.5) * cell
    xs, ys = centres[None, :], centres[:, None]
    free = ((xs > clearance) & (xs < ROOM_SIZE - clearance)
            & (ys > clearance) & (ys < ROOM_SIZE - clearance))
    for item in layout:
        free &= _distance_to(item, xs, ys) > clearance
    start = (int(START_POSE.y / cell), int(START_POSE.x / cell))
    goal = (int(TARGET.y / cell), int(TARGET.x / cell))
    if not (free[start] and free[goal]):
        return False
    reached = np.zeros_like(free)
    reached[start] = True
    while True:
        grown = reached.copy()
        grown[1:] |= reached[:-1]
        grown[:-1] |= reached[1:]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown &= free
        if grown[goal]:
            return True
        if np.array_equal(grown, reached):
            return False
        reached = grown


# -- the profiles -----------------------------------------------------------------------------

#: the learner of both worlds: ``agents.dqn``'s robot DQN over the 64 x 64 image
LEARNER = "robot-dqn"


def room_profile():
    """The :class:`~rdr_advice.profiles.EnvProfile` of the room (:data:`ROOM_ID`): the robot's
    DQN, no oracle over features (the robot's trainer plans in the world:
    :mod:`rdr_advice.users.robot_oracle`), no knowledge files, no frame from features, 300
    steps per episode, and the ``touch`` feature as the collision signal."""
    from rdr_advice.profiles import EnvProfile

    return EnvProfile(ROOM_ID, schema=SCHEMA, learner=LEARNER, no_frame=NO_FRAME_OF_FEATURES,
                      max_episode_steps=300, collision="touch")


def arena_profile():
    """The profile of the [SEN] code's arena (:data:`ARENA_ID`): as the room's, but the arena
    counts its 300 world steps itself (no registry limit)."""
    from rdr_advice.profiles import EnvProfile

    return EnvProfile(ARENA_ID, schema=SCHEMA, learner=LEARNER, no_frame=NO_FRAME_OF_FEATURES,
                      max_episode_steps=None, collision="touch")
