"""The oracles of the simulated users: what a perfectly accurate trainer advises.

:class:`MountainCarOracle`
    the time-optimal action of mountain car, computed by value iteration on a fine grid of
    ``(position, velocity)``: ``V(s) = max_a [-1 + V(f(s, a))]`` with ``V = 0`` at the goal,
    ``f`` the deterministic dynamics of gymnasium's MountainCar (the ones of
    ``envs.mountain_car``), and ``V`` between grid nodes interpolated bilinearly
    (semi-Lagrangian value iteration). The greedy action at every node is kept as a table, and a
    state is answered with the action of its nearest node. The table of a grid is computed once
    per process and cached (about half a second for the default 181 x 181 grid).
:class:`SelfDrivingCarOracle`
    the self-driving car's collision-avoiding advice ([NCA]: helpful, not optimal): turn away from
    an obstacle close on one side, slow down or turn away when one is close ahead, otherwise
    keep going (accelerate below ``cruise_speed``, else do nothing).

Both are :class:`~rdr_advice.users.simulated.Oracle` objects over the environments' feature
schemas and read ``states.features``, so the environments are never imported here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..advice.states import States
from ..errors import ConfigError
from .simulated import Oracle

__all__ = ["MountainCarDynamics", "MountainCarOracle", "SelfDrivingCarOracle",
           "mountain_car_policy_table", "oracle_for_env"]


@dataclass(frozen=True)
class MountainCarDynamics:
    """gymnasium's MountainCar-v0 transition, vectorised (``action`` 0 left, 1 none, 2 right).

    ``v' = clip(v + (a - 1) * force - cos(3 x) * gravity, -max_speed, max_speed)``,
    ``x' = clip(x + v', min_position, max_position)``, and ``v' = 0`` when ``x'`` hits
    ``min_position`` moving left. The goal is ``x >= goal_position`` with ``v >= goal_velocity``.
    """

    min_position: float = -1.2
    max_position: float = 0.6
    max_speed: float = 0.07
    goal_position: float = 0.5
    goal_velocity: float = 0.0
    force: float = 0.001
    gravity: float = 0.0025

    def step(self, x: np.ndarray, v: np.ndarray, action: np.ndarray | int):
        """Next ``(x, v)`` for arrays of positions, velocities and actions."""
        # the environment's order of operations: v + ((a - 1) * force + cos(3 x) * -gravity)
        v = v + ((np.asarray(action) - 1) * self.force + np.cos(3 * x) * (-self.gravity))
        v = np.clip(v, -self.max_speed, self.max_speed)
        x = np.clip(x + v, self.min_position, self.max_position)
        v = np.where((x == self.min_position) & (v < 0), 0.0, v)
        return x, v

    def at_goal(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return (x >= self.goal_position) & (v >= self.goal_velocity)


@lru_cache(maxsize=4)
def mountain_car_policy_table(n_position: int = 181, n_velocity: int = 181,
                              dynamics: MountainCarDynamics | None = None,
                              tolerance: float = 1e-6, max_sweeps: int = 2000
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Value iteration for mountain car on an ``n_position x n_velocity`` grid.

    Returns ``(positions, velocities, values, actions)``: the grid axes, ``V`` (minus the number
    of steps to the goal) and the greedy action (0, 1, 2) at every node, each ``(n_position,
    n_velocity)``. Raises :class:`ConfigError` for grids smaller than 3 x 3 or when the sweeps do
    not converge. Cached per arguments (the arrays are read-only).
    """
    if n_position < 3 or n_velocity < 3:
        raise ConfigError(f"the value-iteration grid needs at least 3 x 3 nodes, got "
                          f"{n_position} x {n_velocity}")
    dyn = dynamics if dynamics is not None else MountainCarDynamics()
    xs = np.linspace(dyn.min_position, dyn.max_position, n_position)
    vs = np.linspace(-dyn.max_speed, dyn.max_speed, n_velocity)
    X, V = np.meshgrid(xs, vs, indexing="ij")
    dx = xs[1] - xs[0]
    dv = vs[1] - vs[0]
    n_actions = 3
    gather, weights, terminal = [], [], []
    for a in range(n_actions):
        nx, nv = dyn.step(X.ravel(), V.ravel(), a)
        goal = dyn.at_goal(nx, nv)
        fx = np.clip((nx - xs[0]) / dx, 0, n_position - 1 - 1e-9)
        fv = np.clip((nv - vs[0]) / dv, 0, n_velocity - 1 - 1e-9)
        ix, iv = fx.astype(np.int64), fv.astype(np.int64)
        tx, tv = fx - ix, fv - iv
        base = ix * n_velocity + iv
        gather.append(np.stack([base, base + 1, base + n_velocity, base + n_velocity + 1]))
        weights.append(np.stack([(1 - tx) * (1 - tv), (1 - tx) * tv, tx * (1 - tv), tx * tv]))
        terminal.append(goal)
    values = np.zeros(n_position * n_velocity)
    start_goal = dyn.at_goal(X.ravel(), V.ravel())
    q = np.empty((n_actions, values.size))
    for _ in range(max_sweeps):
        for a in range(n_actions):
            nxt = (values[gather[a]] * weights[a]).sum(axis=0)
            q[a] = -1.0 + np.where(terminal[a], 0.0, nxt)
        new = np.where(start_goal, 0.0, q.max(axis=0))
        change = np.abs(new - values).max()
        values = new
        if change < tolerance:
            break
    else:
        raise ConfigError(f"mountain car value iteration did not converge in {max_sweeps} sweeps")
    actions = q.argmax(axis=0)
    out = (xs, vs, values.reshape(n_position, n_velocity),
           actions.reshape(n_position, n_velocity).astype(np.int64))
    for arr in out:
        arr.flags.writeable = False
    return out


class MountainCarOracle(Oracle):
    """The time-optimal mountain car action by value iteration (see the module docstring).

    ``grid`` is ``(n_position, n_velocity)``. ``states.features`` must hold ``position`` and
    ``velocity``; actions are in the env's order ``push_left, do_nothing, push_right``.
    """

    n_actions = 3
    complete = True

    def __init__(self, grid: tuple[int, int] = (181, 181),
                 dynamics: MountainCarDynamics | None = None) -> None:
        xs, vs, values, actions = mountain_car_policy_table(int(grid[0]), int(grid[1]),
                                                            dynamics)
        self._x0, self._inv_dx, self._nx = xs[0], 1.0 / (xs[1] - xs[0]), xs.size
        self._v0, self._inv_dv, self._nv = vs[0], 1.0 / (vs[1] - vs[0]), vs.size
        self._flat = actions.ravel()
        self.values = values
        self._origin = np.array([self._x0, self._v0])
        self._inv_step = np.array([self._inv_dx, self._inv_dv])
        self._top = np.array([self._nx - 1.0, self._nv - 1.0])
        self._nv_f = np.array(float(self._nv))
        self._scratch: dict[int, tuple] = {}
        self._rows_encoder = None  # the last encoder whose raw rows are (position, velocity)

    def action_at(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """The advised action for arrays of positions and velocities (nearest grid node)."""
        ix = np.rint((np.asarray(position, dtype=np.float64) - self._x0) * self._inv_dx)
        iv = np.rint((np.asarray(velocity, dtype=np.float64) - self._v0) * self._inv_dv)
        np.maximum(ix, 0.0, out=ix)  # maximum then minimum: np.clip without its overhead
        np.minimum(ix, self._nx - 1, out=ix)
        np.maximum(iv, 0.0, out=iv)
        np.minimum(iv, self._nv - 1, out=iv)
        ix *= self._nv
        ix += iv
        return self._flat[ix.astype(np.int64)]

    def actions(self, states: States) -> np.ndarray:
        raw = states.raw
        encoder = states.encoder
        if raw is not None and encoder is not None:
            if encoder is self._rows_encoder:
                return self._action_at_rows(raw)
            if encoder.schema.names == ("position", "velocity"):
                self._rows_encoder = encoder  # its rows are (position, velocity)
                return self._action_at_rows(raw)
        cols = states.features
        return self.action_at(cols["position"], cols["velocity"])

    def _action_at_rows(self, raw: np.ndarray) -> np.ndarray:
        """The same as :meth:`action_at` for ``(n, 2)`` rows of (position, velocity), with the
        constants tiled to the rows' shape (one call per operation, no broadcasting)."""
        n = raw.shape[0]
        scratch = self._scratch.get(n)
        if scratch is None:
            if len(self._scratch) > 8:
                self._scratch.clear()
            idx = np.empty((n, 2))
            scratch = self._scratch[n] = (idx, np.tile(self._origin, (n, 1)),
                                          np.tile(self._inv_step, (n, 1)), np.zeros((n, 2)),
                                          np.tile(self._top, (n, 1)), idx[:, 0], idx[:, 1])
        idx, origin, inv_step, zero, top, ix, iv = scratch
        np.subtract(raw, origin, out=idx)
        np.multiply(idx, inv_step, out=idx)
        np.rint(idx, out=idx)
        np.maximum(idx, zero, out=idx)
        np.minimum(idx, top, out=idx)
        node = np.multiply(ix, self._nv_f)  # the nearest node, as in action_at
        node += iv
        return self._flat[node.astype(np.int64)]


class SelfDrivingCarOracle(Oracle):
    """Collision-avoiding advice for the self-driving car (see the module docstring).

    In order: an obstacle close on the right (``right`` or ``right_front_close``) -> turn left;
    close on the left (``left`` or ``left_front_close``) -> turn right; close ahead
    (``front_close``) -> turn toward the freer front side (``left_front`` / ``right_front``), or
    decelerate when both are blocked and the car is faster than the minimum speed; an obstacle
    ahead farther away (``front``) above ``cruise_speed`` -> decelerate; otherwise accelerate below
    ``cruise_speed`` and do nothing at it.
    """

    ACTIONS = ("accelerate", "decelerate", "turn_left", "turn_right", "do_nothing")
    complete = True

    def __init__(self, actions: tuple[str, ...] = ACTIONS, *, cruise_speed: float = 3.0,
                 min_speed: float = 1.0) -> None:
        missing = [a for a in self.ACTIONS if a not in actions]
        if missing:
            raise ConfigError(f"the self-driving car oracle needs the actions {missing}")
        self.n_actions = len(actions)
        self._idx = {name: actions.index(name) for name in self.ACTIONS}
        self.cruise_speed = float(cruise_speed)
        self.min_speed = float(min_speed)

    def actions(self, states: States) -> np.ndarray:
        f = states.features
        i = self._idx
        speed = np.asarray(f["speed"], dtype=np.float64)
        right = np.asarray(f["right"]) | np.asarray(f["right_front_close"])
        left = np.asarray(f["left"]) | np.asarray(f["left_front_close"])
        ahead = np.asarray(f["front_close"])
        far = np.asarray(f["front"])
        lf, rf = np.asarray(f["left_front"]), np.asarray(f["right_front"])
        out = np.where(speed < self.cruise_speed, i["accelerate"], i["do_nothing"])
        out = np.where(far & (speed > self.cruise_speed), i["decelerate"], out)
        blocked_ahead = np.where(
            ~lf, i["turn_left"],
            np.where(~rf, i["turn_right"],
                     np.where(speed > self.min_speed, i["decelerate"], i["turn_left"])))
        out = np.where(ahead, blocked_ahead, out)
        out = np.where(left, i["turn_right"], out)
        out = np.where(right, i["turn_left"], out)
        return out.astype(np.int64)


def oracle_for_env(env_id: str, actions: tuple[str, ...] | None = None) -> Oracle:
    """The oracle of an environment id, from its profile
    (:meth:`rdr_advice.profiles.EnvProfile.make_oracle`; ``ConfigError`` for an id whose
    profile has none)."""
    from ..profiles import profile_for

    return profile_for(env_id).make_oracle(actions)
