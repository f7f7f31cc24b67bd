"""The DQN's experience replay: a preallocated numpy ring of observations.

Layout
    ``capacity`` slots, each holding one observation (a *frame*: ``frame_shape`` of ``dtype``,
    uint8 for images, float32 for feature vectors) and, when the slot
    starts a transition, its action, reward and ``terminated`` flag. The next frame of the
    transition in slot ``i`` is the frame in slot ``i + 1`` (mod ``capacity``), so a frame is
    stored once, not twice. An episode opens with :meth:`ReplayBuffer.begin` (its first frame
    takes a slot) and each step adds one slot with :meth:`ReplayBuffer.push`; the last frame of
    an episode (terminated or truncated) starts no transition, so an episode of ``T`` steps
    takes ``T + 1`` slots and a truncated episode still bootstraps from its true final frame.
Overwriting
    Once full, the oldest slot is overwritten; the transition that started there is gone, and the
    newest slot (whose next frame is not written yet) is never sampled.
Sampling
    :meth:`ReplayBuffer.sample` draws ``batch`` transitions uniformly (with replacement) among
    the valid ones, by rejection from uniform slot indices of the buffer's own
    ``numpy.random.Generator``: the same generator state gives the same batch. The returned
    arrays are views of preallocated batch buffers, valid until the next call.
    ``sample(batch, replace=False)`` draws ``batch`` distinct transitions instead (Python's
    ``random.sample`` over a deque, as the [SEN] code samples its replay), into new arrays.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rdr_advice.checks import is_int
from rdr_advice.errors import ConfigError

__all__ = ["ReplayBuffer", "ReplayBatch", "FRAME_DTYPES"]

#: the dtypes a replay stores: uint8 images, float32 feature vectors
FRAME_DTYPES = (np.dtype(np.uint8), np.dtype(np.float32))


class ReplayBatch(NamedTuple):
    """A sampled batch: ``obs`` and ``next_obs`` ``(b, *frame_shape)`` of the buffer's dtype
    (uint8 images or float32 vectors), ``action``
    ``(b,)`` int64, ``reward`` ``(b,)`` float32, ``terminated`` ``(b,)`` float32 (1.0 where the
    episode ended in a terminal state, so nothing is bootstrapped)."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    next_obs: np.ndarray


class ReplayBuffer:
    """A ring of ``capacity`` frames with their transitions (see the module docstring).

    ``rng`` is the generator that sampling draws from; ``dtype`` the frames' (``uint8``, the
    default, for images; ``float32`` for vectors: a frame is cast to it when stored). Raises
    :class:`ConfigError` for a capacity below 2, another dtype or a frame of the wrong shape.
    """

    def __init__(self, capacity: int, frame_shape: tuple[int, ...], rng: np.random.Generator,
                 dtype=np.uint8) -> None:
        if not is_int(capacity) or capacity < 2:
            raise ConfigError(f"replay capacity must be an int of at least 2, got {capacity!r}")
        if not isinstance(rng, np.random.Generator):
            raise ConfigError(f"ReplayBuffer needs a numpy Generator, got {type(rng).__name__}")
        self.capacity = int(capacity)
        self.frame_shape = tuple(int(d) for d in frame_shape)
        self.rng = rng
        self.dtype = np.dtype(dtype)
        if self.dtype not in FRAME_DTYPES:
            raise ConfigError(f"replay frames are uint8 images or float32 vectors, got dtype "
                              f"{self.dtype}")
        # np.empty/np.zeros reserve the memory; pages are touched only as slots fill
        self.frames = np.zeros((self.capacity, *self.frame_shape), dtype=self.dtype)
        self.actions = np.zeros(self.capacity, dtype=np.int64)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.terminated = np.zeros(self.capacity, dtype=np.float32)
        self.valid = np.zeros(self.capacity, dtype=bool)
        self._head = 0          # the slot the next frame goes to
        self._filled = 0        # slots written so far (at most capacity)
        self._current = -1      # the slot of the current frame (-1 before begin)
        self._n_valid = 0
        self._batch: dict[int, ReplayBatch] = {}

    def __len__(self) -> int:
        """The number of transitions that can be sampled now."""
        return self._n_valid

    @property
    def slots_used(self) -> int:
        """Slots written so far (frames stored), at most ``capacity``."""
        return self._filled

    def _write(self, frame: np.ndarray) -> int:
        if frame.shape != self.frame_shape:
            raise ConfigError(f"replay frames must have shape {self.frame_shape}, got "
                              f"{frame.shape}")
        slot = self._head
        if self.valid[slot]:
            self.valid[slot] = False
            self._n_valid -= 1
        self.frames[slot] = frame
        self._head = (slot + 1) % self.capacity
        self._filled = min(self._filled + 1, self.capacity)
        return slot

    def begin(self, frame: np.ndarray) -> None:
        """Store the first frame of an episode."""
        self._current = self._write(frame)

    def push(self, action: int, reward: float, terminated: bool, next_frame: np.ndarray
             ) -> None:
        """Store one step from the current frame: ``action``, ``reward``, whether the episode
        terminated, and the frame it led to (the final frame when the episode ended)."""
        if self._current < 0:
            raise ConfigError("ReplayBuffer.push before begin(): store an episode's first "
                              "frame first")
        slot = self._current
        self.actions[slot] = action
        self.rewards[slot] = reward
        self.terminated[slot] = 1.0 if terminated else 0.0
        nxt = self._write(next_frame)
        self.valid[slot] = True
        self._n_valid += 1
        self._current = nxt

    def sample(self, batch: int, *, replace: bool = True) -> ReplayBatch:
        """``batch`` transitions drawn uniformly among the valid ones (see the module
        docstring); with ``replace=False`` distinct ones, in the order drawn, in new arrays.
        Raises :class:`ConfigError` when the buffer holds no transition, or, without
        replacement, fewer than ``batch``."""
        if self._n_valid == 0:
            raise ConfigError("the replay buffer holds no transition to sample yet")
        if not replace:
            if not is_int(batch) or not 0 < batch <= self._n_valid:
                raise ConfigError(f"a sample without replacement takes 1 to {self._n_valid} "
                                  f"transitions (those stored), got {batch!r}")
            idx = self.rng.choice(np.flatnonzero(self.valid), size=batch, replace=False)
            return ReplayBatch(self.frames[idx], self.actions[idx], self.rewards[idx],
                               self.terminated[idx], self.frames[(idx + 1) % self.capacity])
        out = self._batch.get(batch)
        if out is None:
            out = ReplayBatch(np.empty((batch, *self.frame_shape), dtype=self.dtype),
                              np.empty(batch, dtype=np.int64), np.empty(batch, dtype=np.float32),
                              np.empty(batch, dtype=np.float32),
                              np.empty((batch, *self.frame_shape), dtype=self.dtype))
            self._batch[batch] = out
        idx = self._indices(batch)
        np.take(self.frames, idx, axis=0, out=out.obs)
        np.take(self.frames, (idx + 1) % self.capacity, axis=0, out=out.next_obs)
        np.take(self.actions, idx, out=out.action)
        np.take(self.rewards, idx, out=out.reward)
        np.take(self.terminated, idx, out=out.terminated)
        return out

    def _indices(self, batch: int) -> np.ndarray:
        chosen = np.empty(0, dtype=np.int64)
        while chosen.size < batch:
            need = batch - chosen.size
            # over-draw by the expected rejection rate so one round nearly always suffices
            draw = self.rng.integers(0, self._filled,
                                     size=need + need * self._filled // self._n_valid + 4)
            draw = draw[self.valid[draw]]
            chosen = np.concatenate([chosen, draw[:need]])
        return chosen
