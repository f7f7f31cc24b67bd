"""The domestic robot's advisor: a planner on the known map, turned into forward/turn actions.

[SEN]'s trainer was a pretrained DQN; ours knows the room instead. :class:`RobotPlanner`
computes, once per map, the time-optimal action at every pose of a grid by value iteration, and
:class:`RobotOracle` answers a query with the action of the grid pose nearest to the robot's true
pose (read from the environment, which the agent never sees). Only numpy is used; the geometry
comes from the environment's read-only properties "for oracles and tests" (``obstacles``,
``room_size``, ``room_origin``, ``robot_radius``, ``target``, ``start_pose``, ``sensors``,
``transition``), so this module imports neither pymunk nor the environments.

The planner
    Poses ``(x, y, heading)`` lie on a grid of ``cell``-metre squares over the room and the
    ``K = 2 pi / turn`` headings the robot can face (12 for 30-degree turns). From the centre of
    each cell and each heading:

    * a turn costs ``1 + turn_cost`` (a step, and the environment's -0.1 for turning: among paths
      of equal length the one with fewer turns wins) and changes the heading by one place;
    * a forward move costs 1 and goes ``step_length`` along the heading to the cell nearest the
      end point. The environment checks only the end point: a disc of ``robot_radius`` there
      must overlap no obstacle and no wall. A move whose end point is clear by at least
      ``margin`` more is *safe*; one clear only by less is *risky* and costs ``risk_cost`` more;
      one that collides is not allowed (a collision sends the robot back to the start);
    * a forward move whose end point lies within ``target.radius - margin`` of the target's
      centre ends the plan.

    ``margin`` defaults to half the cell's diagonal plus a little, the farthest the true pose
    can lie from its cell's centre, so a safe move from the centre is collision-free from every
    pose of its cell (the error of the robot's position does not accumulate: each step is
    planned afresh from the true pose). That holds for headings on the grid, which every pose
    reached from the start by turns has; a pose started elsewhere (``reset(options={"pose":
    ...})``) with a heading between two is planned at the nearest one. Value iteration runs
    until no value changes; the action
    of a pose is the cheapest, ties going to forward, then turn left, then turn right. Poses
    from which no plan reaches the target (walled in under the margin) go forward where that
    is safe and turn left otherwise.

The reflex planner (:class:`ReflexPlanner`, for an environment that drives by reflex: the
arena)
    With reflex the robot drives straight wherever its eyes see no obstacle, and only decision
    states (an eye sees one closer than the obstacle distance) take an action. A grid that snaps
    every forward step would drift along the long reflex runs, so each heading ``k`` has its own
    grid, aligned with it: pose ``(k, i, j)`` lies at ``centre + (i - I0) step d_k + (j - J0)
    cell n_k`` (``d_k`` the heading, ``n_k`` its normal), and a forward move is exactly ``i ->
    i + 1``. Each pose is, in this order, *colliding* (the disc overlaps an obstacle or a wall),
    in the *target* (the zone shrunk by the margin), a *decision* (an eye's ray, cast with
    numpy against the map, sees an obstacle) or *free*. From a pose the reflex runs to the first
    non-free pose of its row; so at a decision the three actions lead to: forward, the reflex
    end of ``i + 1``; a turn, the pose of the same point on the next heading's grid (snapped, the
    only rounding) and its reflex end. An action costs its world steps (plus ``turn_cost`` for
    a turn, ``risk_cost`` when the run passes an obstacle closer than the margin); a run that
    ends in a collision is not allowed. Value iteration over the decisions runs until no value
    changes; every pose (decision or not) then gets the action of the cheapest of the three,
    ties going to forward, then turn left, then turn right, so a query at any pose is answered.
    The margin (default: half the diagonal of a grid cell, ``step`` x ``cell``, plus 1 mm) covers
    the snapping of the true pose at a decision; the error never accumulates along a reflex run.

Tables are cached per map (obstacles, room, radii, target, dynamics and planner parameters), so
runs in one process plan once; the room's default 5 cm grid (160 x 160 x 12 poses) takes about
0.3 s, the arena's reflex grids (a 1 cm step along, 0.625 cm across: 12 x 145 x 231 poses)
about 0.6 s. :func:`default_planner_config` scales the cell to the world (a 160th of its side).

:class:`RobotOracle` keeps, per environment, its last reflex query (pose and grid pose): when
the robot has only turned since, the new grid pose is the one the plan's own turns lead to
(:meth:`ReflexPlanner.node`). Snapping the same position afresh to the new heading's grid can
land a row away, where the plan may say to turn back: without this the trainer could turn to
and fro for ever at one spot (seen from 10 of 100 poses left by random decisions; with it the
trainer reached the target from all 100, without a collision).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..advice.states import States
from ..errors import ConfigError
from ..wording import counted
from .simulated import Oracle

__all__ = ["PlannerConfig", "RobotMap", "RobotPlanner", "ReflexPlanner", "RobotOracle",
           "robot_map_of", "default_planner_config"]

#: the action names the advisor needs in the environment's schema
ROBOT_ACTIONS = ("forward", "turn_left", "turn_right")


@dataclass(frozen=True)
class PlannerConfig:
    """Parameters of the robot's planner (see the module docstring)."""

    cell: float = 0.05
    """Side of a grid cell in metres."""
    margin: float | None = None
    """Extra clearance (m) a move must keep to count as safe; ``None``: half the cell's
    diagonal plus 5 mm."""
    turn_cost: float = 0.01
    """What a turn costs beyond its step (breaks ties between paths of equal length)."""
    risk_cost: float = 50.0
    """What a risky forward move (clear of obstacles by less than the margin) costs beyond its
    step."""
    max_sweeps: int = 5000
    """Value-iteration sweeps before giving up (:class:`ConfigError`)."""

    def __post_init__(self) -> None:
        for name in ("cell", "turn_cost", "risk_cost"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0 or (name == "cell" and value <= 0):
                raise ConfigError(f"planner {name} must be a finite number "
                                  f"{'> 0' if name == 'cell' else '>= 0'}, got {value!r}")
        if self.margin is not None and (isinstance(self.margin, bool)
                                        or not isinstance(self.margin, (int, float))
                                        or not math.isfinite(self.margin) or self.margin < 0):
            raise ConfigError(f"planner margin must be None or a number >= 0, got "
                              f"{self.margin!r}")
        if isinstance(self.max_sweeps, bool) or not isinstance(self.max_sweeps, int) \
                or self.max_sweeps < 1:
            raise ConfigError(f"max_sweeps must be a positive int, got {self.max_sweeps!r}")

    @property
    def clearance(self) -> float:
        """The margin in effect (m)."""
        return self.cell * math.sqrt(0.5) + 0.005 if self.margin is None else float(self.margin)


@dataclass(frozen=True)
class RobotMap:
    """What the planner knows of a room: all hashable, so tables can be cached per map.

    ``boxes``: ``(x0, y0, x1, y1)`` per box; ``circles``: ``(x, y, radius)``; ``room_size``: the
    side of the walled square ``[origin, origin + room_size]^2``; ``target``: ``(x, y,
    radius)``, or with ``target_square`` ``(x, y, half_width)`` of a square zone;
    ``step_length`` (m) and ``turn`` (radians) the robot's moves; ``sensors``: ``(eye_radius,
    eye_bearing, ray_bearing, sensor_range, obstacle_distance)`` of a robot that drives by reflex
    (``None``: every pose takes an action).
    """

    boxes: tuple[tuple[float, float, float, float], ...]
    circles: tuple[tuple[float, float, float], ...]
    room_size: float
    robot_radius: float
    target: tuple[float, float, float]
    step_length: float
    turn: float
    origin: float = 0.0
    target_square: bool = False
    sensors: tuple[float, float, float, float, float] | None = None

    @property
    def reflex(self) -> bool:
        """Whether the robot drives by reflex (only decision states take an action)."""
        return self.sensors is not None

    @property
    def n_headings(self) -> int:
        """The number of headings the robot can face: ``2 pi / turn`` (rounded)."""
        return max(1, int(round(2.0 * math.pi / self.turn)))

    def clearance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance from points to the nearest obstacle or wall (0 inside one or outside the
        room); a robot centred there collides where this is not above ``robot_radius``."""
        lo = self.origin
        hi = lo + self.room_size
        d = np.minimum(np.minimum(x - lo, hi - x), np.minimum(y - lo, hi - y))
        d = np.maximum(d, 0.0)
        for x0, y0, x1, y1 in self.boxes:
            dx = np.maximum(np.maximum(x0 - x, x - x1), 0.0)
            dy = np.maximum(np.maximum(y0 - y, y - y1), 0.0)
            d = np.minimum(d, np.hypot(dx, dy))
        for cx, cy, r in self.circles:
            d = np.minimum(d, np.maximum(np.hypot(x - cx, y - cy) - r, 0.0))
        return d

    def in_target(self, x: np.ndarray, y: np.ndarray, shrink: float = 0.0) -> np.ndarray:
        """Whether points lie in the target zone shrunk by ``shrink`` metres."""
        tx, ty, tr = self.target
        if self.target_square:
            return (np.abs(x - tx) <= tr - shrink) & (np.abs(y - ty) <= tr - shrink)
        return np.hypot(x - tx, y - ty) <= tr - shrink

    def ray_distance(self, ex: np.ndarray, ey: np.ndarray, angle: np.ndarray,
                     reach: float) -> np.ndarray:
        """The free distance (m, at most ``reach``) along rays from points ``(ex, ey)`` at
        ``angle``: the first wall, box or circle they meet (0 for a point inside one)."""
        dx, dy = np.cos(angle), np.sin(angle)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_x = np.where(dx != 0.0, 1.0 / dx, np.inf)
            inv_y = np.where(dy != 0.0, 1.0 / dy, np.inf)
            lo = self.origin
            hi = lo + self.room_size
            # the walls, from inside: the first border each ray crosses
            tx = np.where(dx > 0, (hi - ex) * inv_x, np.where(dx < 0, (lo - ex) * inv_x, np.inf))
            ty = np.where(dy > 0, (hi - ey) * inv_y, np.where(dy < 0, (lo - ey) * inv_y, np.inf))
            best = np.minimum(np.minimum(tx, ty), reach)
            outside = (ex <= lo) | (ex >= hi) | (ey <= lo) | (ey >= hi)
            best = np.where(outside, 0.0, np.maximum(best, 0.0))
            for x0, y0, x1, y1 in self.boxes:  # slabs
                t1, t2 = (x0 - ex) * inv_x, (x1 - ex) * inv_x
                t1 = np.where(dx == 0.0, np.where((ex >= x0) & (ex <= x1), -np.inf, np.inf), t1)
                t2 = np.where(dx == 0.0, np.where((ex >= x0) & (ex <= x1), np.inf, -np.inf), t2)
                t3, t4 = (y0 - ey) * inv_y, (y1 - ey) * inv_y
                t3 = np.where(dy == 0.0, np.where((ey >= y0) & (ey <= y1), -np.inf, np.inf), t3)
                t4 = np.where(dy == 0.0, np.where((ey >= y0) & (ey <= y1), np.inf, -np.inf), t4)
                near = np.maximum(np.minimum(t1, t2), np.minimum(t3, t4))
                far = np.minimum(np.maximum(t1, t2), np.maximum(t3, t4))
                hit = (far >= np.maximum(near, 0.0)) & (near < best)
                best = np.where(hit, np.maximum(near, 0.0), best)
            for cx, cy, r in self.circles:
                fx, fy = ex - cx, ey - cy
                b = fx * dx + fy * dy
                c = fx * fx + fy * fy - r * r
                disc = b * b - c
                root = np.sqrt(np.maximum(disc, 0.0))
                near = np.where(c <= 0.0, 0.0, -b - root)
                hit = (disc >= 0.0) & (near >= 0.0) & (near < best)
                best = np.where(hit, near, best)
        return best


def robot_map_of(env) -> RobotMap:
    """The :class:`RobotMap` of a domestic-robot environment (wrapped or not), from its
    read-only geometry; the move lengths are measured with its ``transition``."""
    base = getattr(env, "unwrapped", env)
    for name in ("obstacles", "room_size", "robot_radius", "target", "start_pose", "transition"):
        if not hasattr(base, name):
            raise ConfigError(f"the robot advisor needs the environment's {name!r} (a "
                              f"DomesticRobot environment); {type(base).__name__} has none")
    boxes, circles = [], []
    for item in base.obstacles:
        if all(hasattr(item, f) for f in ("x0", "y0", "x1", "y1")):
            boxes.append((float(item.x0), float(item.y0), float(item.x1), float(item.y1)))
        elif all(hasattr(item, f) for f in ("x", "y", "radius")):
            circles.append((float(item.x), float(item.y), float(item.radius)))
        else:
            raise ConfigError(f"unknown obstacle {item!r}: expected a box (x0, y0, x1, y1) or a "
                              "circle (x, y, radius)")
    names = tuple(base.schema.actions)
    missing = [a for a in ROBOT_ACTIONS if a not in names]
    if missing:
        raise ConfigError(f"the robot advisor needs the actions {missing}; the env has {names}")
    start = base.start_pose
    x, y, h = (float(v) for v in start)
    turned = base.transition((x, y, h), names.index("turn_left")).pose
    turn = (float(turned[2]) - h) % (2.0 * math.pi)
    step = None
    for k in range(max(1, int(round(2.0 * math.pi / turn))) if turn > 0 else 1):
        heading = h + k * turn
        moved = base.transition((x, y, heading), names.index("forward"))
        if not moved.collided:
            step = math.hypot(float(moved.pose[0]) - x, float(moved.pose[1]) - y)
            break
    if not turn > 0 or step is None or not step > 0:
        raise ConfigError("could not measure the robot's moves from the start pose")
    t = base.target
    square = hasattr(t, "half_width")
    size = float(t.half_width) if square else float(t.radius)
    origin = float(getattr(base, "room_origin", 0.0))
    sensors = None
    geometry = getattr(base, "sensors", None)
    if geometry is not None and getattr(geometry, "obstacle_distance", None) is not None:
        sensors = tuple(float(v) for v in geometry)
    return RobotMap(tuple(boxes), tuple(circles), float(base.room_size), float(base.robot_radius),
                    (float(t.x), float(t.y), size), step, turn, origin, square, sensors)


def default_planner_config(robot_map: RobotMap) -> PlannerConfig:
    """The planner parameters for a map: the defaults, with a cell of a 160th of the world's
    side (the room's 5 cm; the arena's 6.25 mm)."""
    if robot_map.room_size == 8.0:
        return PlannerConfig()
    return PlannerConfig(cell=robot_map.room_size / 160.0)


@lru_cache(maxsize=8)
def _plan(robot_map: RobotMap, config: PlannerConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(values, actions)`` of every grid pose, each ``(K, n, n)`` indexed ``[heading, row
    (y), column (x)]``; actions in the order forward 0, turn_left 1, turn_right 2."""
    m, cfg = robot_map, config
    n = max(1, int(math.ceil(m.room_size / cfg.cell - 1e-9)))
    K = m.n_headings
    margin = cfg.clearance
    centres = (np.arange(n) + 0.5) * cfg.cell + m.origin
    cx, cy = np.meshgrid(centres, centres)            # [row (y), column (x)]
    size = n * n
    succ = np.empty((K, size), dtype=np.int64)
    fwd_cost = np.empty((K, size))
    reach = np.empty((K, size), dtype=bool)
    for k in range(K):
        h = k * m.turn
        qx = cx + m.step_length * math.cos(h)
        qy = cy + m.step_length * math.sin(h)
        clear = m.clearance(qx, qy)
        cost = np.where(clear > m.robot_radius + margin, 1.0,
                        np.where(clear > m.robot_radius, 1.0 + cfg.risk_cost, np.inf))
        col = np.clip(np.floor((qx - m.origin) / cfg.cell).astype(np.int64), 0, n - 1)
        row = np.clip(np.floor((qy - m.origin) / cfg.cell).astype(np.int64), 0, n - 1)
        succ[k] = (k * size + row * n + col).ravel()
        fwd_cost[k] = cost.ravel()
        reach[k] = (m.in_target(qx, qy, margin) & np.isfinite(cost)).ravel()
    turn = 1.0 + cfg.turn_cost
    values = np.full((K, size), np.inf)
    flat_succ = succ.ravel()
    flat_cost = fwd_cost.ravel()
    flat_reach = reach.ravel()
    for _ in range(cfg.max_sweeps):
        flat = values.ravel()
        forward = np.where(flat_reach, flat_cost, flat_cost + flat.take(flat_succ)).reshape(K, size)
        left = turn + np.roll(values, -1, axis=0)    # turning left from k leads to k + 1
        right = turn + np.roll(values, 1, axis=0)
        new = np.minimum(np.minimum(forward, left), right)
        if np.array_equal(new, values):
            break
        values = new
    else:
        raise ConfigError(f"the robot planner did not converge in {cfg.max_sweeps} sweeps")
    forward = np.where(flat_reach, flat_cost, flat_cost + values.ravel().take(flat_succ))
    forward = forward.reshape(K, size)
    left = turn + np.roll(values, -1, axis=0)
    right = turn + np.roll(values, 1, axis=0)
    actions = np.argmin(np.stack([forward, left, right]), axis=0)
    stuck = ~np.isfinite(values)
    actions = np.where(stuck, np.where(fwd_cost == 1.0, 0, 1), actions)
    values = values.reshape(K, n, n)
    actions = actions.reshape(K, n, n).astype(np.int64)
    values.flags.writeable = False
    actions.flags.writeable = False
    return values, actions


@dataclass(frozen=True)
class _ReflexGrid:
    """The heading-aligned grids of the reflex planner: pose ``(k, i, j)`` lies at ``(cx, cy)
    + (i - i0) * step * d_k + (j - j0) * cell * n_k``."""

    n_headings: int
    shape: tuple[int, int]      # (I, J)
    i0: int
    j0: int
    step: float
    cell: float
    centre: tuple[float, float]
    turn: float

    def positions(self) -> tuple[np.ndarray, np.ndarray]:
        """``(K, I, J)`` arrays of the poses' ``x`` and ``y``."""
        K, (I, J) = self.n_headings, self.shape
        h = np.arange(K)[:, None, None] * self.turn
        u = (np.arange(I)[None, :, None] - self.i0) * self.step
        v = (np.arange(J)[None, None, :] - self.j0) * self.cell
        x = self.centre[0] + u * np.cos(h) - v * np.sin(h)
        y = self.centre[1] + u * np.sin(h) + v * np.cos(h)
        return x, y

    def index(self, k, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nearest pose ``(k, i, j)`` of points ``(x, y)`` on heading ``k``'s grid
        (clipped to the grid)."""
        k = np.asarray(k, dtype=np.int64) % self.n_headings
        h = k * self.turn
        dx = np.asarray(x, dtype=np.float64) - self.centre[0]
        dy = np.asarray(y, dtype=np.float64) - self.centre[1]
        u = dx * np.cos(h) + dy * np.sin(h)
        v = -dx * np.sin(h) + dy * np.cos(h)
        I, J = self.shape
        i = np.clip(np.rint(u / self.step).astype(np.int64) + self.i0, 0, I - 1)
        j = np.clip(np.rint(v / self.cell).astype(np.int64) + self.j0, 0, J - 1)
        return k, i, j


_FREE, _DECISION, _TARGET, _COLLIDE = 0, 1, 2, 3


def _reflex_grid(m: RobotMap, cfg: PlannerConfig) -> _ReflexGrid:
    half = m.room_size / 2.0
    reach = half * math.sqrt(2.0) + max(m.step_length, cfg.cell)
    i0 = int(math.ceil(reach / m.step_length))
    j0 = int(math.ceil(reach / cfg.cell))
    return _ReflexGrid(m.n_headings, (2 * i0 + 1, 2 * j0 + 1), i0, j0, m.step_length, cfg.cell,
                       (m.origin + half, m.origin + half), m.turn)


def _reflex_margin(m: RobotMap, cfg: PlannerConfig) -> float:
    if cfg.margin is not None:
        return float(cfg.margin)
    return 0.5 * math.hypot(m.step_length, cfg.cell) + 0.001


@lru_cache(maxsize=8)
def _plan_reflex(robot_map: RobotMap, config: PlannerConfig) -> tuple[np.ndarray, ...]:
    """``(values, actions, left_to, right_to)`` of every pose of the reflex grids, each ``(K,
    I, J)``: actions in the order forward 0, turn_left 1, turn_right 2 (see the module
    docstring), and the flat index of the pose a turn left (right) arrives at (-1 where the
    snapped pose would collide)."""
    m, cfg = robot_map, config
    grid = _reflex_grid(m, cfg)
    K, (I, J) = grid.n_headings, grid.shape
    margin = _reflex_margin(m, cfg)
    x, y = grid.positions()
    clear = m.clearance(x, y)
    eye_r, eye_b, ray_b, reach, obstacle = m.sensors
    h = (np.arange(K) * m.turn)[:, None, None]
    seen = np.full(x.shape, np.inf)
    for side in (1.0, -1.0):
        ex = x + eye_r * np.cos(h + side * eye_b)
        ey = y + eye_r * np.sin(h + side * eye_b)
        angle = np.broadcast_to(h + side * ray_b, x.shape)
        seen = np.minimum(seen, m.ray_distance(ex, ey, angle, reach))
    status = np.full(x.shape, _FREE, dtype=np.int8)
    status[seen < obstacle] = _DECISION
    status[m.in_target(x, y, margin)] = _TARGET
    status[clear <= m.robot_radius] = _COLLIDE
    risky = (clear <= m.robot_radius + margin) & (status != _COLLIDE)
    # the reflex end of every pose: the first pose at or after it in its row that is not free
    along = np.arange(I)[None, :, None]
    ends = np.where(status != _FREE, along, I)
    ends = np.minimum.accumulate(ends[:, ::-1, :], axis=1)[:, ::-1, :]
    beyond = ends >= I                                  # ran off the grid: outside the walls
    ends = np.minimum(ends, I - 1)
    runs_risky = np.cumsum(risky, axis=1)
    before = np.concatenate([np.zeros((K, 1, J), dtype=runs_risky.dtype), runs_risky[:, :-1]],
                            axis=1)
    kk = np.arange(K)[:, None, None]
    jj = np.arange(J)[None, None, :]
    end_status = np.where(beyond, _COLLIDE, status[kk, ends, jj])
    passes_risk = (runs_risky[kk, ends, jj] - before) > 0
    # arriving at a pose: its reflex run's cost, and where that run ends
    run_cost = ((ends - along) + np.where(passes_risk, cfg.risk_cost, 0.0)).ravel()
    end_flat = ((kk * I + ends) * J + jj).ravel()
    end_status = end_status.ravel()
    flat_status = status.ravel()
    # the three actions from every pose: the arrival pose (forward: the next pose of the row;
    # a turn: the same point on the next heading's grid), then that pose's reflex run
    forward_to = np.where(along + 1 < I, (kk * I + along + 1) * J + jj, -1).ravel()
    edges = [forward_to]
    for dk in (1, -1):
        k2, i2, j2 = grid.index(np.broadcast_to(kk + dk, x.shape), x, y)
        to = ((k2 * I + i2) * J + j2).ravel()
        edges.append(np.where(flat_status[to] == _COLLIDE, -1, to))  # a snapping artefact
    edge_end = np.empty((3, K * I * J), dtype=np.int64)
    edge_cost = np.empty((3, K * I * J))
    edge_open = np.empty((3, K * I * J), dtype=bool)   # ends in a decision: its value counts
    for a, (to, extra) in enumerate(zip(edges, (1.0, 1.0 + cfg.turn_cost, 1.0 + cfg.turn_cost))):
        safe = np.maximum(to, 0)
        kind = np.where(to >= 0, end_status[safe], _COLLIDE)
        edge_end[a] = end_flat[safe]
        edge_cost[a] = np.where(kind == _COLLIDE, np.inf, extra + run_cost[safe])
        edge_open[a] = kind == _DECISION
    # value iteration over the decision poses only
    decisions = np.flatnonzero(flat_status == _DECISION)
    d_end, d_cost, d_open = edge_end[:, decisions], edge_cost[:, decisions], edge_open[:, decisions]
    values = np.full(K * I * J, np.inf)
    current = values[decisions]
    for _ in range(cfg.max_sweeps):
        new = (d_cost + np.where(d_open, values[d_end], 0.0)).min(axis=0)
        if np.array_equal(new, current):
            break
        current = new
        values[decisions] = new
    else:
        raise ConfigError(f"the reflex planner did not converge in {cfg.max_sweeps} sweeps")
    q = edge_cost + np.where(edge_open, values[edge_end], 0.0)
    actions = np.argmin(q, axis=0)
    best = q.min(axis=0)
    stuck = ~np.isfinite(best)
    forward_ok = (forward_to >= 0) & (flat_status[np.maximum(forward_to, 0)] != _COLLIDE)
    actions = np.where(stuck, np.where(forward_ok, 0, 1), actions)
    out = (best.reshape(K, I, J), actions.reshape(K, I, J).astype(np.int64),
           edges[1].reshape(K, I, J), edges[2].reshape(K, I, J))
    for array in out:
        array.flags.writeable = False
    return out


class RobotPlanner:
    """The time-optimal forward/turn policy of one map (see the module docstring).

    Actions are indices in the planner's order (forward 0, turn_left 1, turn_right 2); pass
    ``actions`` (the environment's action names) to get the environment's indices instead.
    """

    def __init__(self, robot_map: RobotMap, config: PlannerConfig | None = None, *,
                 actions: Sequence[str] = ROBOT_ACTIONS) -> None:
        if not isinstance(robot_map, RobotMap):
            raise ConfigError(f"RobotPlanner needs a RobotMap, got {type(robot_map).__name__}")
        self.map = robot_map
        self.config = config if config is not None else default_planner_config(robot_map)
        if not isinstance(self.config, PlannerConfig):
            raise ConfigError(f"config must be a PlannerConfig, got "
                              f"{type(self.config).__name__}")
        actions = tuple(actions)
        missing = [a for a in ROBOT_ACTIONS if a not in actions]
        if missing:
            raise ConfigError(f"the robot planner needs the actions {missing}; got {actions}")
        self._to_env = np.array([actions.index(a) for a in ROBOT_ACTIONS], dtype=np.int64)
        self._setup()

    def _setup(self) -> None:
        if self.map.reflex:
            raise ConfigError("this map's robot drives by reflex: plan it with ReflexPlanner "
                              "(RobotPlanner.from_env picks the planner)")
        self.values, self._actions = _plan(self.map, self.config)
        self._n = self.values.shape[1]
        self._K = self.values.shape[0]

    @classmethod
    def from_env(cls, env, config: PlannerConfig | None = None) -> "RobotPlanner":
        """The planner of an environment's current map, in its action order: a
        :class:`ReflexPlanner` where the robot drives by reflex (the arena), else a
        :class:`RobotPlanner`; ``config`` ``None`` is :func:`default_planner_config`."""
        base = getattr(env, "unwrapped", env)
        robot_map = robot_map_of(env)
        kind = ReflexPlanner if robot_map.reflex else RobotPlanner
        return kind(robot_map, config, actions=tuple(base.schema.actions))

    def _index(self, x, y, heading) -> np.ndarray:
        cell = self.config.cell
        origin = self.map.origin
        col = np.clip(np.floor((np.asarray(x, dtype=np.float64) - origin) / cell)
                      .astype(np.int64), 0, self._n - 1)
        row = np.clip(np.floor((np.asarray(y, dtype=np.float64) - origin) / cell)
                      .astype(np.int64), 0, self._n - 1)
        k = np.rint(np.asarray(heading, dtype=np.float64) / self.map.turn).astype(np.int64)
        k %= self._K
        return (k * self._n + row) * self._n + col

    def actions_at(self, x, y, heading) -> np.ndarray:
        """The advised action (environment index) for arrays of poses."""
        return self._to_env[self._actions.ravel().take(self._index(x, y, heading))]

    def action_at(self, pose) -> int:
        """The advised action (environment index) for one pose ``(x, y, heading)``."""
        x, y, h = (float(v) for v in pose)
        return int(self.actions_at(x, y, h))

    def steps_to_go(self, pose) -> float:
        """The planned cost from a pose (about the steps to the target; ``inf`` when no plan
        reaches it)."""
        x, y, h = (float(v) for v in pose)
        return float(self.values.ravel()[int(self._index(x, y, h))])


class ReflexPlanner(RobotPlanner):
    """The planner of a robot that drives by reflex (see the module docstring): the action of
    the cheapest plan over decision states from any pose, in the environment's action order.
    ``steps_to_go`` is about the world steps to the target."""

    def _setup(self) -> None:
        if not self.map.reflex:
            raise ConfigError("a ReflexPlanner needs a map whose robot drives by reflex (its "
                              "sensors and obstacle distance)")
        self.values, self._actions, left, right = _plan_reflex(self.map, self.config)
        self._turned = (left.ravel(), right.ravel())
        self._grid = _reflex_grid(self.map, self.config)
        self._K = self._grid.n_headings

    def _index(self, x, y, heading) -> np.ndarray:
        k = np.rint(np.asarray(heading, dtype=np.float64) / self.map.turn).astype(np.int64)
        k, i, j = self._grid.index(k, x, y)
        I, J = self._grid.shape
        return (k * I + i) * J + j

    def node(self, pose, previous: tuple | None = None) -> int:
        """The grid pose (a flat index) that stands for ``pose``. ``previous``, ``(pose,
        node)`` of an earlier query, keeps the plan's own bookkeeping across turns: when the
        robot has only turned since (the same position), the node is the one the plan's turns
        lead to from the earlier node, not a fresh snap of the position to the new heading's
        grid (which can differ by a row and make two turns undo each other)."""
        x, y, h = (float(v) for v in pose)
        if previous is not None:
            (px, py, ph), node = previous
            if px == x and py == y and node >= 0:
                dk = int(round((h - ph) / self.map.turn)) % self._K
                left, right = self._turned
                steps, edge = (dk, left) if dk <= self._K // 2 else (self._K - dk, right)
                for _ in range(steps):
                    node = int(edge[node])
                    if node < 0:
                        break
                else:
                    return node
        return int(self._index(x, y, h))

    def action_of(self, node: int) -> int:
        """The advised action (environment index) at a grid pose of :meth:`node`."""
        return int(self._to_env[self._actions.ravel()[node]])


class RobotOracle(Oracle):
    """The planner as a simulated user's oracle, for a batch of robot environments.

    ``envs[i]`` is the environment of row ``i`` (run ``i``); each query reads the robots' true
    poses from them (``env.unwrapped.pose``), never from the states the agent sees. A map that
    changed (``random_layout=True`` draws one per episode) is re-planned on first use. The
    planner is :meth:`RobotPlanner.from_env`'s (the reflex planner in the arena); ``config``
    ``None`` gives each map :func:`default_planner_config`.
    """

    def __init__(self, envs: Sequence, config: PlannerConfig | None = None) -> None:
        self.envs = tuple(getattr(e, "unwrapped", e) for e in envs)
        if not self.envs:
            raise ConfigError("a RobotOracle needs at least one environment")
        self.config = config
        names = tuple(self.envs[0].schema.actions)
        self.n_actions = len(names)
        self._planners: list[tuple[tuple, RobotPlanner] | None] = [None] * len(self.envs)
        # per row, the last reflex query: (pose, node), for ReflexPlanner.node
        self._last: list[tuple | None] = [None] * len(self.envs)

    def planner(self, i: int) -> RobotPlanner:
        """The planner of row ``i``'s current map."""
        env = self.envs[i]
        layout = tuple(env.obstacles)
        held = self._planners[i]
        if held is None or held[0] != layout:
            held = (layout, RobotPlanner.from_env(env, self.config))
            self._planners[i] = held
            self._last[i] = None
        return held[1]

    def actions(self, states: States) -> np.ndarray:
        if states.n != len(self.envs):
            raise ConfigError(f"the robot oracle holds {counted(len(self.envs), 'environment')} "
                              f"but the batch has {counted(states.n, 'row')}")
        out = np.empty(states.n, dtype=np.int64)
        for i, env in enumerate(self.envs):
            planner = self.planner(i)
            if isinstance(planner, ReflexPlanner):
                pose = env.pose
                node = planner.node(pose, self._last[i])
                self._last[i] = (tuple(pose), node)
                out[i] = planner.action_of(node)
            else:
                out[i] = planner.action_at(env.pose)
        return out
