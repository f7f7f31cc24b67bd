"""R environments stepped together, one per run, each from its own seed.

A :class:`BatchEnv` gives batched agents what they need and nothing more: the raw states (feature
values in schema order, float64, ``(n_runs, d)``), and a step that returns the *final* state of
every episode that ended (so the learner can bootstrap a truncated episode from it), with an
explicit :meth:`BatchEnv.restart` for those runs afterwards. Environment ``i`` is seeded with
``run_int_seed(seed, runs[i], "env")`` (or its ``SeedSequence``), so run ``i`` sees the same
starts whatever the batch size.

Two implementations:

:class:`FastVectorBatch` (also named ``FastMountainCar``)
    a registered ``vector_entry_point`` with a fast path (``advance`` / ``restart`` /
    ``states``, per-sub-env seeds: the numpy mountain car): no observation or info dictionaries
    per step; frames are drawn from the features by the env's profile;
:class:`GymBatchEnv`
    any gymnasium environment id, as a ``SyncVectorEnv`` with ``SAME_STEP`` autoreset and one
    seed per sub-environment (the self-driving car, any gymnasium env, or a fast one without its
    fast path). An env that publishes no schema is wrapped in
    :class:`rdr_advice.wrappers.NamedFeatures` with the given ``schema`` (a rule file's) or its
    profile's.

:func:`make_batch_env` picks the fast one where it can. No environment is named here: an id is
resolved through its profile (:func:`rdr_advice.profiles.profile_for`), which registers the
project's gymnasium ids.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rdr_advice.advice.states import StateEncoder
from rdr_advice.errors import ConfigError

from .streams import run_int_seed, run_seed_sequence

__all__ = ["BatchEnv", "FastVectorBatch", "FastMountainCar", "GymBatchEnv", "make_batch_env"]


class BatchEnv:
    """The interface (see the module docstring). ``raw`` holds the current states."""

    schema = None
    n_envs: int = 1
    raw: np.ndarray
    #: the reward of every step when it never varies (mountain car's -1), else ``None``; lets a
    #: learner count an episode's return from its length
    constant_reward: float | None = None

    def reset(self) -> np.ndarray:
        """Start every run's first episode; returns the raw states ``(n_envs, d)``."""
        raise NotImplementedError

    def step(self, actions: np.ndarray):
        """Apply one action per run. Returns ``(raw_next, reward, terminated, truncated)``;
        for the runs whose episode ended, ``raw_next`` holds the final state."""
        raise NotImplementedError

    def restart(self, mask: np.ndarray) -> np.ndarray:
        """Start a new episode for the runs in ``mask`` (exactly those whose episode ended on
        the last step); returns the raw states with those rows replaced."""
        raise NotImplementedError

    def frame(self, run: int = 0):
        """An ``(h, w, 3)`` ``uint8`` frame of run ``run``'s current state, or ``None`` when
        this batch draws none (an environment made without ``render_mode="rgb_array"``, or
        between the step that ended an episode and :meth:`restart` when the environment has
        already moved on to the next episode). Draws nothing random."""
        return None

    def close(self) -> None:
        """Release the environments."""


class FastVectorBatch(BatchEnv):
    """A vector env's fast path through ``advance``/``restart`` (see the module docstring)."""

    def __init__(self, env_id: str, runs: Sequence[int], seed: int, *,
                 max_episode_steps: int | None = None, purpose: str = "env") -> None:
        import gymnasium

        from rdr_advice.profiles import profile_for

        self.profile = profile_for(env_id)  # registers the env's gymnasium id
        kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
        self.runs = tuple(runs)
        self.n_envs = len(self.runs)
        self.env = gymnasium.make_vec(env_id, num_envs=self.n_envs,
                                      vectorization_mode="vector_entry_point", **kwargs)
        self.schema = self.env.schema
        self.constant_reward = getattr(self.env, "constant_reward", None)
        self._seeds = [run_seed_sequence(seed, r, purpose) for r in self.runs]
        d = len(self.schema.features)
        self._buffers = (np.zeros((self.n_envs, d)), np.zeros((self.n_envs, d)))
        self._which = 0
        self.raw = self._buffers[0]

    def _read(self, buffer: np.ndarray) -> np.ndarray:
        np.copyto(buffer, self.env.states)  # the live [position, velocity] rows
        return buffer

    def reset(self):
        self.env.reset(options={"seeds": self._seeds})
        self._which = 0
        self.raw = self._read(self._buffers[0])
        return self.raw

    def step(self, actions):
        reward, terminated, truncated = self.env.advance(actions, check=False)
        self._which ^= 1
        self.raw = self._read(self._buffers[self._which])
        return self.raw, reward, terminated, truncated

    def restart(self, mask):
        self.env.restart(mask)
        self.raw[mask] = self.env.states[mask]
        return self.raw

    def frame(self, run: int = 0):
        """Run ``run``'s state drawn from its features by the env's profile (also the final
        state of an episode that just ended, until :meth:`restart`); ``None`` for a profile
        that draws none."""
        if self.profile.frame is None:
            return None
        names = self.schema.names
        return self.profile.draw({name: float(v) for name, v in zip(names, self.raw[run])})

    def close(self):
        self.env.close()


#: the name this class had when only the mountain car had a fast path
FastMountainCar = FastVectorBatch


class GymBatchEnv(BatchEnv):
    """Any registered environment as a ``SyncVectorEnv`` (see the module docstring)."""

    def __init__(self, env_id: str, runs: Sequence[int], seed: int, *,
                 max_episode_steps: int | None = None, purpose: str = "env",
                 render_mode: str | None = None, schema=None) -> None:
        import gymnasium
        from gymnasium.vector import AutoresetMode, SyncVectorEnv

        from rdr_advice.environments import own_schema
        from rdr_advice.profiles import profile_for

        profile = profile_for(env_id)  # registers the env's gymnasium id
        if own_schema(env_id) is None and schema is None:
            try:
                schema = profile.feature_schema()  # named features (NamedFeatures) over its space
            except ConfigError as err:
                raise ConfigError(f"{env_id} publishes no FeatureSchema and its features cannot be "
                                  f"named from its observation space: {err}; declare them in a "
                                  "rule file (env line, then a features block) and give it "
                                  "(--rules FILE)") from None

        kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
        if render_mode is not None:
            kwargs["render_mode"] = render_mode
        self.render_mode = render_mode
        self.runs = tuple(runs)
        self.n_envs = len(self.runs)

        def make():
            env = gymnasium.make(env_id, **kwargs)
            if schema is None:
                return env
            from rdr_advice.wrappers import wrap_for

            return wrap_for(schema, env)

        self.env = SyncVectorEnv([make for _ in self.runs], autoreset_mode=AutoresetMode.SAME_STEP)
        if schema is None:
            schema = getattr(self.env.envs[0].unwrapped, "schema", None)
        if schema is None:
            raise ConfigError(f"environment {env_id!r} publishes no FeatureSchema "
                              "(env.unwrapped.schema); tabular agents need one")
        self.schema = schema
        self.encoder = StateEncoder(schema)
        self._seeds = [run_int_seed(seed, r, purpose) for r in self.runs]
        self._pending: np.ndarray | None = None
        self.raw = np.zeros((self.n_envs, len(schema.features)))

    def _raw(self, obs, info) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim == 2 and obs.shape[1] == len(self.schema.features) and obs.dtype.kind in "fiub":
            return obs.astype(np.float64)
        return self.encoder.raw_from_columns(info["features"])

    def reset(self):
        obs, info = self.env.reset(seed=list(self._seeds))
        self.raw = self._raw(obs, info)
        return self.raw

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(actions))
        raw = self._raw(obs, info)
        done = terminated | truncated
        if done.any():
            self._pending = raw.copy()
            final = info["final_obs"]
            for i in np.flatnonzero(done):
                row = np.asarray(final[i], dtype=np.float64)
                raw[i] = row if row.shape == raw[i].shape else self.encoder.raw_from_columns(
                    {k: np.asarray([v]) for k, v in info["final_info"]["features"].items()})[0]
        self.raw = raw
        return raw, np.asarray(reward, dtype=np.float64), np.asarray(terminated, dtype=bool), \
            np.asarray(truncated, dtype=bool)

    def restart(self, mask):
        if self._pending is None:
            raise ConfigError("restart() is only valid for runs whose episode ended on the last step")
        self.raw[mask] = self._pending[mask]
        self._pending = None
        return self.raw

    def frame(self, run: int = 0):
        """Run ``run``'s environment rendered (``render_mode="rgb_array"`` only); ``None``
        between an episode's end and :meth:`restart` (the vector env has reset it already)."""
        if self.render_mode != "rgb_array" or self._pending is not None:
            return None
        return self.env.envs[run].render()

    def close(self):
        self.env.close()


def make_batch_env(env_id: str, runs: Sequence[int] | int, seed: int, *,
                   max_episode_steps: int | None = None, fast: bool = True,
                   purpose: str = "env", render_mode: str | None = None,
                   schema=None) -> BatchEnv:
    """A :class:`BatchEnv` for ``env_id`` with one environment per run id in ``runs`` (an int
    ``R`` means runs ``0 .. R-1``); the fast mountain car where available unless ``fast=False``.
    ``purpose`` picks the runs' seed streams (``"env"`` for agents, ``"trainer"`` for the
    trainer's demonstrations). ``render_mode="rgb_array"`` makes :meth:`BatchEnv.frame` draw
    (the fast mountain car always does); it changes nothing else. ``schema`` (a rule file's
    :class:`~rdr_advice.schema.FeatureSchema`) names the features of an env that publishes none
    (default: its profile's)."""
    if isinstance(runs, (int, np.integer)) and not isinstance(runs, bool):
        if runs < 1:
            raise ConfigError(f"runs must be positive, got {runs}")
        runs = range(int(runs))
    runs = tuple(int(r) for r in runs)
    if fast and schema is None and _has_fast_path(env_id):
        return FastVectorBatch(env_id, runs, seed, max_episode_steps=max_episode_steps,
                               purpose=purpose)
    return GymBatchEnv(env_id, runs, seed, max_episode_steps=max_episode_steps, purpose=purpose,
                       render_mode=render_mode, schema=schema)


def _has_fast_path(env_id: str) -> bool:
    """Whether ``env_id``'s registered ``vector_entry_point`` has ``advance`` (the fast path)."""
    import gymnasium
    from gymnasium.envs.registration import load_env_creator

    from rdr_advice.profiles import profile_for

    profile_for(env_id)  # registers the env's gymnasium id
    entry = gymnasium.spec(env_id).vector_entry_point
    if entry is None:
        return False
    creator = load_env_creator(entry) if isinstance(entry, str) else entry
    return hasattr(creator, "advance")
