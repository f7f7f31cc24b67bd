"""The state log of ``rdr-advice train --log-states N``: every ``N``-th state each run visits.

:class:`StateLogEnv` stands between a batched agent and its :class:`~agents.batch_env.BatchEnv`
and passes every call through unchanged. Before a step it keeps, on every ``N``-th step, the
states the runs act in (one copy of the ``(R, d)`` raw rows) with each run's episode and step
within the episode. It draws no random numbers and changes no state, so training with it gives
bit for bit the results of training without it; a step that is not kept costs one counter and
one comparison. A visited state is a state a run acts in: an episode's first state and every
state after a step that did not end the episode (an episode's final state is not acted in).

:meth:`StateLogEnv.records` turns what was kept into the state log's records, one JSON object
per line of ``states.jsonl``::

    {"episode": 0, "kind": "visited", "run": 0, "state": {"position": -0.486, ...}, "step": 0}

-- the states converted as the interaction log's are (:meth:`StateEncoder.case
<rdr_advice.advice.StateEncoder.case>`), so :func:`rdr_advice.advice_log.read_states` reads
either log. Only the episodes a run finished are logged (``episodes_done``): not the one a
stop interrupted, nor a finished run's steps while slower runs of its batch end theirs.
"""

from __future__ import annotations

import json

import numpy as np

from rdr_advice.advice import StateEncoder
from rdr_advice.advice_log import VISITED_KIND
from rdr_advice.checks import positive_int
from rdr_advice.store import atomic_write_text

from .batch_env import BatchEnv

__all__ = ["StateLogEnv", "write_state_log"]


class StateLogEnv(BatchEnv):
    """``env`` with every ``every``-th visited state of each run kept (module docstring)."""

    def __init__(self, env: BatchEnv, every: int) -> None:
        self.env = env
        self.every = positive_int("log-states", every)
        self.schema = env.schema
        self.n_envs = env.n_envs
        self.constant_reward = env.constant_reward
        self.runs = tuple(getattr(env, "runs", range(env.n_envs)))
        self._current: np.ndarray | None = None
        self._steps = 0  # steps of the batch so far
        self._episode = np.zeros(self.n_envs, dtype=np.int64)
        self._start = np.zeros(self.n_envs, dtype=np.int64)  # the step each episode began at
        # per kept step: each run's episode, its step within the episode, its raw state
        self._kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    @property
    def raw(self) -> np.ndarray:
        return self.env.raw

    def reset(self) -> np.ndarray:
        self._current = self.env.reset()
        self._episode[:] = 0
        self._start[:] = self._steps
        return self._current

    def step(self, actions: np.ndarray):
        if self._steps % self.every == 0 and self._current is not None:
            self._kept.append((self._episode.copy(), self._steps - self._start,
                               self._current.copy()))
        self._steps += 1
        out = self.env.step(actions)
        self._current = out[0]
        return out

    def restart(self, mask: np.ndarray) -> np.ndarray:
        self._current = self.env.restart(mask)
        self._episode[mask] += 1
        self._start[mask] = self._steps
        return self._current

    def frame(self, run: int = 0):
        """The wrapped batch's frame of run ``run`` (``None`` where it draws none)."""
        draw = getattr(self.env, "frame", None)
        return draw(run) if draw is not None else None

    def __getattr__(self, name: str):  # anything else the wrapped batch offers
        if name == "env":
            raise AttributeError(name)
        return getattr(self.env, name)

    def close(self) -> None:
        self.env.close()

    def records(self, episodes_done=None) -> list[dict]:
        """The kept states as state-log records, in time order (the runs of a step in row
        order); ``episodes_done[i]``: log only run row ``i``'s first that many episodes."""
        encoder = StateEncoder(self.schema)
        out = []
        for episodes, steps, raw in self._kept:
            rows = (range(self.n_envs) if episodes_done is None
                    else np.flatnonzero(episodes < np.asarray(episodes_done)))
            for i in rows:
                i = int(i)
                out.append({"run": self.runs[i], "episode": int(episodes[i]),
                            "step": int(steps[i]), "state": encoder.case(raw[i]),
                            "kind": VISITED_KIND})
        return out


def write_state_log(path, env: StateLogEnv, episodes_done=None) -> None:
    """``states.jsonl``: the records of ``env`` (:meth:`StateLogEnv.records`), one JSON
    object per line, written atomically."""
    atomic_write_text(path, "".join(json.dumps(record, sort_keys=True) + "\n"
                                    for record in env.records(episodes_done)))
