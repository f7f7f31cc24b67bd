"""Mountain car: gymnasium's ``MountainCar-v0`` dynamics, with named features and a fast
vectorised batch of cars.

Registered ids: ``rdr_advice/MountainCar-v0`` (:class:`MountainCarEnv`, 1,000 steps per
episode), whose ``vector_entry_point`` is :class:`MountainCarVectorEnv`, and
``rdr_advice/MountainCarGoalZero-v0``, the same world with ``goal_reward=0.0`` ([NCA] section
4.1: "-1 for each step ... and 0 on reaching the goal"), which the experiments' ``paper``
configuration trains on.

## Description

A car is placed at the bottom of a sinusoidal valley (height ``0.45 sin(3x) + 0.55``) and must
reach the flag on the right hill at ``x >= 0.5``. Its engine is too weak to climb directly, so
it has to swing back and forth to build momentum. The dynamics, constants, start distribution,
reward and termination are those of gymnasium's ``MountainCar-v0`` operation for operation, so
that the same start and the same actions give the same trajectory bit for bit; only the
episode limit differs (1,000 steps, as in Bignold et al. 2021, instead of gymnasium's 200).

## Observation Space

A ``Box`` of shape ``(2,)``, ``float32`` (as gymnasium):

| Num | Observation | Min   | Max  | Unit |
|-----|-------------|-------|------|------|
| 0   | position x  | -1.2  | 0.6  | m    |
| 1   | velocity v  | -0.07 | 0.07 | m/step |

## Action Space

``Discrete(3)``: ``0`` push_left, ``1`` do_nothing, ``2`` push_right.

## Transition Dynamics

    v' = clip(v + (a - 1) * 0.001 - 0.0025 * cos(3 x), -0.07, 0.07)
    x' = clip(x + v', -1.2, 0.6);  v' = 0 if x' == -1.2 and v' < 0  (inelastic left wall)

## Reward

-1 on every step, including the step that reaches the goal (gymnasium's reward), unless
``goal_reward`` says otherwise: that step then earns ``goal_reward`` instead.

## Starting State

``x`` uniform in ``[-0.6, -0.4)`` drawn from ``self.np_random``, ``v = 0``. ``reset(options=
{"low": a, "high": b})`` changes the interval (within ``[-1.2, 0.6]``), as in gymnasium.

## Episode End

Terminated when ``x >= 0.5`` and ``v >= goal_velocity`` (default 0). Truncated after 1,000
steps by the registry's ``TimeLimit`` (``max_episode_steps``, which callers can change).

## Features

``info["features"]`` on every ``reset`` and ``step`` (Python floats, the float64 state before
the observation's cast to ``float32``), described by ``env.unwrapped.schema``:

| feature  | kind  | range          |
|----------|-------|----------------|
| position | float | [-1.2, 0.6]    |
| velocity | float | [-0.07, 0.07]  |

Actions in the schema: ``push_left``, ``do_nothing``, ``push_right``.

## Vectorised version

``gymnasium.make_vec("rdr_advice/MountainCar-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` returns a :class:`MountainCarVectorEnv`: ``N``
cars stepped together by numpy, each truncated at ``max_episode_steps`` (1,000 by default,
from the registry). It follows gymnasium's ``NEXT_STEP`` autoreset (``metadata
["autoreset_mode"]``): the step after a car's episode ended resets that car, ignores its
action and returns its new start with reward 0 and ``terminated = truncated = False``.
``autoreset_mode=AutoresetMode.SAME_STEP`` instead resets a car in the step that ends its
episode and puts the last observation in ``info["final_obs"]`` (and its features in
``info["final_info"]["features"]``). Starts come from the vector env's ``np_random``; with
``num_envs=1`` and the same seed its episodes are those of gymnasium's ``MountainCar-v0``
(with ``max_episode_steps=1000``). ``info["features"]`` holds float64 arrays ``position`` and
``velocity`` (one entry per car) and ``info["_features"]`` the all-true mask.

Per-car random streams: ``reset(options={"seeds": [s_0, ..., s_{N-1}]})`` gives car ``i`` its
own ``numpy.random.Generator`` (``numpy.random.default_rng(s_i)``; an int or a
``SeedSequence``) for its start and for all its later restarts, so car ``i``'s episodes depend
on ``s_i`` alone and not on the other cars or on ``N`` (batched agents need this: run 7 of a
batch of 100 equals the same run alone). A later ``reset`` without ``seeds`` keeps the per-car
streams; ``reset(seed=...)`` without ``seeds`` returns to the shared ``np_random``.

Fast path for batched agents: :meth:`MountainCarVectorEnv.advance` steps every car with the
same dynamics but builds no observation or info and never autoresets; the caller reads the
live ``position`` / ``velocity`` arrays and calls :meth:`MountainCarVectorEnv.restart` for the
cars whose episode ended.

## Arguments

``gymnasium.make("rdr_advice/MountainCar-v0", render_mode=None, goal_velocity=0.0)``;
``render_mode`` is ``None``, ``"rgb_array"`` (a 400 x 600 frame drawn with numpy) or
``"human"`` (a pygame window).

## Version History

* v0: gymnasium's MountainCar-v0 dynamics, 1,000-step episodes, named features, a numpy
  vector version.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from rdr_advice.checks import is_int
from rdr_advice.errors import ConfigError
from rdr_advice.schema import Feature, FeatureSchema

from . import _render
from ._common import InvalidActionError, check_action, check_render_mode, reset_needed

__all__ = ["MountainCarEnv", "MountainCarVectorEnv", "SCHEMA", "render_frame",
           "frame_of_features"]

#: ``np.count_nonzero(a)`` for a whole array without numpy's Python dispatch wrapper (the vector
#: env tests "did any car hit the wall / reach the goal" on every step)
try:
    from numpy._core._multiarray_umath import count_nonzero as _count_true
except ImportError:  # pragma: no cover - other numpy layouts
    _count_true = np.count_nonzero

MIN_POSITION = -1.2
MAX_POSITION = 0.6
MAX_SPEED = 0.07
GOAL_POSITION = 0.5
#: the reward of every step (gymnasium's), the step that reaches the goal included by default
STEP_REWARD = -1.0
FORCE = 0.001
GRAVITY = 0.0025
START_LOW = -0.6
START_HIGH = -0.4

ACTIONS = ("push_left", "do_nothing", "push_right")

SCHEMA = FeatureSchema(
    features=(
        Feature("position", "float", MIN_POSITION, MAX_POSITION),
        Feature("velocity", "float", -MAX_SPEED, MAX_SPEED),
    ),
    actions=ACTIONS,
)

_OBS_LOW = np.array([MIN_POSITION, -MAX_SPEED], dtype=np.float32)
_OBS_HIGH = np.array([MAX_POSITION, MAX_SPEED], dtype=np.float32)


def _start_bounds(options: dict | None) -> tuple[float, float]:
    """The start interval from ``reset``'s ``options`` (``low``/``high``), checked."""
    low, high = START_LOW, START_HIGH
    if options:
        low = options.get("low", low)
        high = options.get("high", high)
        for name, value in (("low", low), ("high", high)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ConfigError(f"reset option {name!r} must be a number, got {value!r}")
        low, high = float(low), float(high)
        if not MIN_POSITION <= low <= high <= MAX_POSITION:
            raise ConfigError(f"reset options need {MIN_POSITION} <= low <= high <= "
                              f"{MAX_POSITION}, got low={low}, high={high}")
    return low, high


def _check_goal_reward(goal_reward) -> float:
    if (isinstance(goal_reward, bool) or not isinstance(goal_reward, (int, float, np.number))
            or not math.isfinite(goal_reward)):
        raise ConfigError(f"goal_reward must be a finite number, got {goal_reward!r}")
    return float(goal_reward)


def _check_goal_velocity(goal_velocity) -> float:
    if isinstance(goal_velocity, bool) or not isinstance(goal_velocity, (int, float, np.number)):
        raise ConfigError(f"goal_velocity must be a number, got {goal_velocity!r}")
    return float(goal_velocity)


# -- rendering --------------------------------------------------------------------------------
_VIEW = _render.View(MIN_POSITION, 0.0, MAX_POSITION, 1.2, 600 / (MAX_POSITION - MIN_POSITION))
_BACKGROUND: np.ndarray | None = None


def _height(x: float) -> float:
    return math.sin(3 * x) * 0.45 + 0.55


def _background() -> np.ndarray:
    global _BACKGROUND
    if _BACKGROUND is None:
        frame = _VIEW.blank((255, 255, 255))
        xs = np.linspace(MIN_POSITION, MAX_POSITION, 100)
        track = _VIEW.pts([(x, _height(x)) for x in xs])
        _render.draw_polyline(frame, track, 2.0, (0, 0, 0))
        fc, fr = _VIEW.px(GOAL_POSITION, _height(GOAL_POSITION))
        _render.draw_segment(frame, (fc, fr), (fc, fr - 50), 2.0, (0, 0, 0))
        _render.fill_polygon(frame, [(fc, fr - 50), (fc, fr - 40), (fc + 25, fr - 45)],
                             (204, 204, 0))
        _BACKGROUND = frame
    return _BACKGROUND


def render_frame(position: float) -> np.ndarray:
    """A 400 x 600 RGB frame of the valley with the car at ``position``."""
    frame = _background().copy()
    angle = math.atan(1.35 * math.cos(3 * position))  # slope of the track
    cos_a, sin_a = math.cos(angle), math.sin(angle)
    base_c, base_r = _VIEW.px(position, _height(position))
    clearance, half_w, height = 10.0, 20.0, 20.0

    def place(u: float, w: float) -> tuple[float, float]:
        # u along the track, w away from it (pixels; rows grow downwards)
        return base_c + u * cos_a - w * sin_a, base_r - (u * sin_a + w * cos_a)

    body = [place(-half_w, clearance), place(half_w, clearance),
            place(half_w, clearance + height), place(-half_w, clearance + height)]
    _render.fill_polygon(frame, body, (0, 0, 0))
    for u in (-half_w / 2, half_w / 2):
        c, r = place(u, clearance)
        _render.fill_circle(frame, c, r, 8.0, (128, 128, 128))
    return frame


def frame_of_features(features) -> np.ndarray:
    """The frame of the state with these features (the car's state is its features; the
    frame shows the position): :func:`render_frame` of ``features["position"]``."""
    if "position" not in features:
        raise ConfigError(f"a mountain car state needs a position, got {sorted(features)}")
    return render_frame(float(features["position"]))


# -- one car ----------------------------------------------------------------------------------
class MountainCarEnv(gymnasium.Env):
    """Gymnasium's mountain car with named features; see the module docstring."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}
    schema = SCHEMA

    def __init__(self, render_mode: str | None = None, goal_velocity: float = 0.0,
                 goal_reward: float = STEP_REWARD) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.goal_velocity = _check_goal_velocity(goal_velocity)
        self.goal_reward = _check_goal_reward(goal_reward)
        self.action_space = spaces.Discrete(3)
        self.observation_space = spaces.Box(_OBS_LOW, _OBS_HIGH, dtype=np.float32)
        self._position: float | None = None
        self._velocity = 0.0
        self._window: _render.HumanWindow | None = None

    @property
    def state(self) -> np.ndarray:
        """The float64 state ``[position, velocity]`` (a copy; for oracles and tests)."""
        if self._position is None:
            raise reset_needed("MountainCar")
        return np.array([self._position, self._velocity], dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        low, high = _start_bounds(options)
        self._position = float(self.np_random.uniform(low=low, high=high))
        self._velocity = 0.0
        if self.render_mode == "human":
            self.render()
        return self._obs(), {"features": self._features()}

    def step(self, action):
        if self._position is None:
            raise reset_needed("MountainCar")
        a = check_action(action, ACTIONS)
        # gymnasium's MountainCarEnv.step, operation for operation, in Python floats
        position, velocity = self._position, self._velocity
        velocity += (a - 1) * FORCE + math.cos(3 * position) * (-GRAVITY)
        velocity = min(max(velocity, -MAX_SPEED), MAX_SPEED)
        position += velocity
        position = min(max(position, MIN_POSITION), MAX_POSITION)
        if position == MIN_POSITION and velocity < 0:
            velocity = 0.0
        self._position, self._velocity = position, velocity
        terminated = bool(position >= GOAL_POSITION and velocity >= self.goal_velocity)
        if self.render_mode == "human":
            self.render()
        reward = self.goal_reward if terminated else STEP_REWARD
        return self._obs(), reward, terminated, False, {"features": self._features()}

    def _obs(self) -> np.ndarray:
        return np.array((self._position, self._velocity), dtype=np.float32)

    def _features(self) -> dict[str, float]:
        return {"position": self._position, "velocity": self._velocity}

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; make the env with "
                                  "render_mode='rgb_array' or 'human'")
            return None
        if self._position is None:
            raise reset_needed("MountainCar")
        frame = render_frame(self._position)
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = _render.HumanWindow("rdr_advice/MountainCar-v0",
                                               self.metadata["render_fps"])
        self._window.show(frame)
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None


# -- a batch of cars --------------------------------------------------------------------------
class MountainCarVectorEnv(VectorEnv):
    """``num_envs`` mountain cars stepped together with numpy (no per-car Python loop).

    Same dynamics as :class:`MountainCarEnv`; each car is truncated after
    ``max_episode_steps`` of its own episode. ``autoreset_mode`` is ``NEXT_STEP`` (gymnasium's
    default) or ``SAME_STEP``; see the module docstring. ``states`` is the live ``(num_envs, 2)``
    float64 array of ``[position, velocity]`` rows, ``position`` and ``velocity`` its live
    columns (read them, do not write them); ``elapsed_steps`` the steps of each car's episode
    (an int array computed on reading). For oracles, batched agents and tests.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30,
                "autoreset_mode": AutoresetMode.NEXT_STEP}
    schema = SCHEMA
    def __init__(self, num_envs: int = 1, max_episode_steps: int = 1000,
                 render_mode: str | None = None, goal_velocity: float = 0.0,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 goal_reward: float = STEP_REWARD) -> None:
        if not is_int(num_envs) or num_envs < 1:
            raise ConfigError(f"num_envs must be a positive integer, got {num_envs!r}")
        if max_episode_steps is not None and (
                isinstance(max_episode_steps, bool)
                or not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1):
            raise ConfigError("max_episode_steps must be a positive integer or None, got "
                              f"{max_episode_steps!r}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ConfigError(f"autoreset_mode must be AutoresetMode.NEXT_STEP or SAME_STEP, "
                              f"got {autoreset_mode!r}")
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.goal_velocity = _check_goal_velocity(goal_velocity)
        self.goal_reward = _check_goal_reward(goal_reward)
        #: the reward of every step, the last one included, when it is the same for every
        #: step (a batched learner may then count it instead of summing); ``None`` otherwise
        self.constant_reward = STEP_REWARD if self.goal_reward == STEP_REWARD else None
        self.single_action_space = spaces.Discrete(3)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = spaces.Box(_OBS_LOW, _OBS_HIGH, dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        self.states = np.zeros((n, 2))
        self.position = self.states[:, 0]
        self.velocity = self.states[:, 1]
        # a car's elapsed steps are the batch's tick minus the tick its episode began at, so a
        # step adds 1 to one int instead of to every car; truncation is looked for only once
        # the tick reaches the earliest car's deadline
        self._tick = 0
        self._began = np.zeros(n, dtype=np.int64)
        self._deadline = self._first_deadline()
        self._low, self._high = START_LOW, START_HIGH
        self._done = np.zeros(n, dtype=bool)
        self._started = False
        self._car_rngs: list[np.random.Generator] | None = None
        # scratch array reused by every step, and the constants of the dynamics as 0-d arrays
        # (a ufunc given an array operand skips converting a Python scalar on every call)
        self._tmp = np.empty(n)
        self._force_of_action = np.array([-1.0, 0.0, 1.0]) * FORCE  # (a - 1) * FORCE, exactly
        self._three = np.array(3.0)
        self._neg_gravity = np.array(-GRAVITY)
        self._speed_bounds = (np.array(-MAX_SPEED), np.array(MAX_SPEED))
        self._position_bounds = (np.array(MIN_POSITION), np.array(MAX_POSITION))
        self._goal = (np.array(GOAL_POSITION), np.array(self.goal_velocity))
        # what advance() returns when nothing varies: read-only arrays shared between calls
        self._reward = np.full(n, STEP_REWARD)
        self._never = np.zeros(n, dtype=bool)
        for arr in (self._reward, self._never):
            arr.flags.writeable = False

    @property
    def elapsed_steps(self) -> np.ndarray:
        """``(num_envs,)`` int: the steps each car has taken in its current episode."""
        return self._tick - self._began

    def _first_deadline(self) -> int | None:
        if self.max_episode_steps is None:
            return None
        return int(self._began.min()) + self.max_episode_steps

    # -- reset / step -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every car. ``options``: ``low``/``high`` (the start interval, as gymnasium's)
        or ``positions`` (an array of ``num_envs`` start positions, velocity 0), and ``seeds``
        (one seed per car: per-car random streams, see the module docstring)."""
        super().reset(seed=seed)
        options = dict(options or {})
        positions = options.pop("positions", None)
        seeds = options.pop("seeds", None)
        if seeds is not None:
            self._car_rngs = self._car_generators(seeds)
        elif seed is not None:
            self._car_rngs = None
        self._low, self._high = _start_bounds(options)
        if positions is not None:
            start = np.array(positions, dtype=np.float64)
            if start.shape != (self.num_envs,):
                raise ConfigError(f"reset option 'positions' must have shape ({self.num_envs},), "
                                  f"got {start.shape}")
            if not (np.all(start >= MIN_POSITION) and np.all(start <= MAX_POSITION)):
                raise ConfigError(f"reset option 'positions' must lie in [{MIN_POSITION}, "
                                  f"{MAX_POSITION}]")
        elif self._car_rngs is not None:
            start = np.array([rng.uniform(low=self._low, high=self._high)
                              for rng in self._car_rngs])
        else:
            start = self.np_random.uniform(low=self._low, high=self._high, size=self.num_envs)
        self.position[:] = start
        self.velocity[:] = 0.0
        self._tick = 0
        self._began[:] = 0
        self._deadline = self._first_deadline()
        self._done[:] = False
        self._started = True
        return self._obs(), self._info()

    def step(self, actions):
        if not self._started:
            raise reset_needed("MountainCarVectorEnv")
        a = self._check_actions(actions)
        reward, terminated, truncated = self._move(a)
        reward, truncated = reward.copy(), truncated.copy()  # advance() may share them

        if self.autoreset_mode is AutoresetMode.NEXT_STEP:
            previous = self._done
            if previous.any():
                self._restart(previous)
                reward[previous] = 0.0
                terminated[previous] = False
                truncated[previous] = False
            self._done = terminated | truncated
            return self._obs(), reward, terminated, truncated, self._info()

        done = terminated | truncated
        if not done.any():
            return self._obs(), reward, terminated, truncated, self._info()
        final_obs = self._obs()
        final_features = {"position": self.position.copy(), "velocity": self.velocity.copy()}
        self._restart(done)
        info = self._info()
        final = np.full(self.num_envs, None, dtype=object)
        for index in np.flatnonzero(done):  # only the cars whose episode ended
            final[index] = final_obs[index]
        info["final_obs"], info["_final_obs"] = final, done.copy()
        info["final_info"] = {"features": final_features, "_features": done.copy()}
        info["_final_info"] = done.copy()
        return self._obs(), reward, terminated, truncated, info

    def _move(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every car one step in place; return ``(reward, terminated, truncated)``
        (``reward`` and an all-false ``truncated`` are the shared read-only arrays)."""
        p, v, tmp = self.position, self.velocity, self._tmp
        # v += (a - 1) * FORCE + cos(3 p) * (-GRAVITY), in gymnasium's order of operations
        force = self._force_of_action[a]
        np.multiply(p, self._three, out=tmp)
        np.cos(tmp, out=tmp)
        np.multiply(tmp, self._neg_gravity, out=tmp)
        np.add(force, tmp, out=tmp)
        np.add(v, tmp, out=v)
        # clip as maximum then minimum: the same values, without np.clip's overhead
        low, high = self._speed_bounds
        np.maximum(v, low, out=v)
        np.minimum(v, high, out=v)
        low, high = self._position_bounds
        goal_position, goal_velocity = self._goal
        np.add(p, v, out=p)
        # clip the position, each bound only where it is reached (else clipping changes
        # nothing): a car at or past the left wall stops there, inelastically
        wall = p <= low
        if _count_true(wall):
            np.maximum(p, low, out=p)
            v[wall & (v < 0)] = 0.0  # wall is p == low now
        terminated = p >= goal_position  # the same before and after clipping at high > goal
        reward = self._reward
        if _count_true(terminated):
            np.minimum(p, high, out=p)
            terminated &= v >= goal_velocity
            if self.constant_reward is None:
                reward = np.where(terminated, self.goal_reward, STEP_REWARD)
        self._tick += 1
        # the deadline is the earliest possible truncation: restarts only move it later, so
        # it is brought up to date only when reached
        if self._deadline is not None and self._tick >= self._deadline:
            self._deadline = self._first_deadline()
        if self._deadline is not None and self._tick >= self._deadline:
            truncated = (self._tick - self._began) >= self.max_episode_steps
        else:
            truncated = self._never
        return reward, terminated, truncated

    def advance(self, actions, *, check: bool = True
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step every car once, in place, without autoreset, observation or info.

        The fast path of batched agents: the dynamics, reward and episode ends of :meth:`step`,
        returned as ``(reward, terminated, truncated)``; ``states`` (``position``, ``velocity``)
        and ``elapsed_steps`` hold the new states. ``reward``, and ``truncated`` on steps where
        no car is truncated, are read-only arrays shared between calls (copy them to keep or
        change them). Cars whose episode ended keep their final state
        until :meth:`restart`; advancing them further is the caller's mistake (not detected).
        ``check=False`` skips the action check (for callers that produce valid actions).
        """
        if not self._started:
            raise reset_needed("MountainCarVectorEnv")
        a = self._check_actions(actions) if check else actions
        return self._move(a)

    def restart(self, mask: np.ndarray) -> None:
        """Start a new episode for the cars where ``mask`` is true (from their own streams when
        ``reset`` was given ``seeds``); their ``elapsed_steps`` restart at 0."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ConfigError(f"restart mask must have shape ({self.num_envs},), got {mask.shape}")
        if _count_true(mask):
            self._restart(mask)
            self._done[mask] = False

    def _car_generators(self, seeds) -> list[np.random.Generator]:
        try:
            entries = list(seeds)
        except TypeError:
            raise ConfigError(f"reset option 'seeds' must be a sequence of {self.num_envs} "
                              f"seeds, got {seeds!r}") from None
        if len(entries) != self.num_envs:
            raise ConfigError(f"reset option 'seeds' needs one seed per car ({self.num_envs}), "
                              f"got {len(entries)}")
        rngs = []
        for entry in entries:
            if isinstance(entry, np.random.SeedSequence) or (
                    isinstance(entry, (int, np.integer)) and not isinstance(entry, bool)
                    and entry >= 0):
                rngs.append(np.random.default_rng(entry))
            else:
                raise ConfigError("reset option 'seeds' holds non-negative ints or "
                                  f"numpy SeedSequences, got {entry!r}")
        return rngs

    def _restart(self, mask: np.ndarray) -> None:
        if self._car_rngs is not None:
            position, rngs, low, high = self.position, self._car_rngs, self._low, self._high
            for index in mask.nonzero()[0].tolist():
                position[index] = rngs[index].uniform(low=low, high=high)
        else:
            count = int(np.count_nonzero(mask))
            self.position[mask] = self.np_random.uniform(low=self._low, high=self._high,
                                                         size=count)
        self.velocity[mask] = 0.0
        self._began[mask] = self._tick  # the deadline can only move later: see _move

    def _check_actions(self, actions) -> np.ndarray:
        a = actions if isinstance(actions, np.ndarray) else np.asarray(actions)
        if a.shape != (self.num_envs,) or a.dtype.kind not in "iu":
            raise InvalidActionError(
                f"actions must be an integer array of shape ({self.num_envs},) with values in "
                f"0..2 (0 = push_left, 1 = do_nothing, 2 = push_right), got "
                f"{a.dtype} array of shape {a.shape}")
        if a.size and (a.min() < 0 or a.max() > 2):
            bad = a[(a < 0) | (a > 2)][0]
            raise InvalidActionError(
                f"action {int(bad)} is not in Discrete(3): expected values 0..2 (0 = push_left, "
                "1 = do_nothing, 2 = push_right)")
        return a

    def _obs(self) -> np.ndarray:
        obs = np.empty((self.num_envs, 2), dtype=np.float32)
        obs[:, 0] = self.position
        obs[:, 1] = self.velocity
        return obs

    def _info(self) -> dict[str, Any]:
        return {"features": {"position": self.position.copy(), "velocity": self.velocity.copy()},
                "_features": np.ones(self.num_envs, dtype=bool)}

    def render(self):
        """One frame per car (``rgb_array``), as gymnasium's vector envs return them."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; make the env with "
                                  "render_mode='rgb_array'")
            return None
        if not self._started:
            raise reset_needed("MountainCarVectorEnv")
        return tuple(render_frame(float(x)) for x in self.position)


# -- the profile ------------------------------------------------------------------------------

ENV_ID = "rdr_advice/MountainCar-v0"
#: the same world with the goal's reward of [NCA] section 4.1 (0 instead of -1)
GOAL_ZERO_ID = "rdr_advice/MountainCarGoalZero-v0"
_KNOWLEDGE = Path(__file__).resolve().parent / "knowledge"


def _oracle(actions: tuple[str, ...]):
    from rdr_advice.users.oracles import MountainCarDynamics, MountainCarOracle

    if tuple(actions) != ACTIONS:
        raise ConfigError(f"the mountain car oracle expects the actions {', '.join(ACTIONS)} in "
                          f"that order, got {list(actions)}")
    return MountainCarOracle(dynamics=MountainCarDynamics(
        min_position=MIN_POSITION, max_position=MAX_POSITION, max_speed=MAX_SPEED,
        goal_position=GOAL_POSITION, force=FORCE, gravity=GRAVITY))


def profile():
    """The :class:`~rdr_advice.profiles.EnvProfile` of :data:`ENV_ID` (entry point of the
    ``rdr_advice.profiles`` group): tabular Q-learning with the paper's parameters (alpha 0.25,
    gamma 0.9, epsilon 0.1, 20 bins per feature), k-means on 2,000 trainer states, the
    value-iteration oracle, the knowledge levels ``full``, ``half``, ``quarter``, ``middle``,
    frames drawn from the position, 1,000 steps per episode, no collisions."""
    from rdr_advice.profiles import EnvProfile

    return EnvProfile(
        ENV_ID, schema=SCHEMA, learner="tabular",
        learner_config={"alpha": 0.25, "gamma": 0.9, "epsilon": 0.1, "bins": 20},
        cluster_config={"n_clusters": 24, "trainer_steps": 2000},
        oracle=_oracle,
        knowledge={level: _KNOWLEDGE / f"mc-{level}.rdr"
                   for level in ("full", "half", "quarter", "middle")},
        frame=frame_of_features, max_episode_steps=1000)


def goal_zero_profile():
    """The profile of :data:`GOAL_ZERO_ID`: :func:`profile`'s, for the world whose goal step
    earns 0 (the oracle, knowledge and learner are the same: they depend on the dynamics,
    not on the reward)."""
    from dataclasses import replace

    return replace(profile(), env_id=GOAL_ZERO_ID)
