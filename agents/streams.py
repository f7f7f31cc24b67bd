"""Per-run random streams for batched agents.

Every run of a batch owns one ``numpy.random.Generator``, seeded from its own
``SeedSequence(seed, spawn_key=(run, purpose))`` (:func:`run_seed_sequence`), so what run ``i``
draws depends on ``seed`` and ``i`` only, never on how many runs share the batch.

A :class:`RunStreams` hands out a fixed number ``width`` of uniforms per run and step, whether
the step uses them or not. To avoid a Python loop over runs on every step, each run fills a
block of ``block`` steps at once (``generator.random((block, width))``) and the batch reads one
``(n_runs, width)`` slice per step; the loop over runs runs once every ``block`` steps. Because a
generator fills a block row by row from one stream, the sequence a run sees does not depend on
``block`` either.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rdr_advice.checks import is_int, positive_int
from rdr_advice.errors import ConfigError

__all__ = ["run_ids", "RunStreams", "run_seed_sequence", "run_int_seed", "PURPOSES"]

#: the independent streams of one run, by purpose (the second element of the spawn key)
PURPOSES = {"agent": 0, "env": 1, "clusters": 2, "trainer": 3, "greedy": 4}


def _check_seed(seed) -> int:
    if not is_int(seed) or seed < 0:
        raise ConfigError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


def run_seed_sequence(seed: int, run: int, purpose: str = "agent") -> np.random.SeedSequence:
    """The ``SeedSequence`` of one run's stream for one purpose (see ``PURPOSES``)."""
    if purpose not in PURPOSES:
        raise ConfigError(f"unknown stream purpose {purpose!r} (purposes: {', '.join(PURPOSES)})")
    return np.random.SeedSequence(_check_seed(seed), spawn_key=(int(run), PURPOSES[purpose]))


def run_int_seed(seed: int, run: int, purpose: str) -> int:
    """A 32-bit int seed for one run and purpose (for APIs that take ints: gymnasium, sklearn)."""
    return int(run_seed_sequence(seed, run, purpose).generate_state(1)[0])


class RunStreams:
    """``n_runs`` independent uniform streams read ``width`` values per run and step.

    ``runs`` lists the run indices (default ``0 .. n_runs - 1``); a batch that holds only run 7
    draws exactly what run 7 draws in a batch of 100.
    """

    def __init__(self, seed: int, width: int, *, runs: Sequence[int] | int = 1,
                 block: int = 4096, purpose: str = "agent") -> None:
        if isinstance(runs, (int, np.integer)) and not isinstance(runs, bool):
            if runs < 1:
                raise ConfigError(f"runs must be positive, got {runs}")
            runs = range(int(runs))
        self.runs = tuple(int(r) for r in runs)
        if not self.runs:
            raise ConfigError("RunStreams needs at least one run")
        self.width = positive_int("width", width)
        self.block = positive_int("block", block)
        self.generators = [np.random.default_rng(run_seed_sequence(seed, r, purpose))
                           for r in self.runs]
        self._buffer = np.empty((len(self.runs), self.block, self.width))
        self._pos = self.block

    @property
    def n_runs(self) -> int:
        return len(self.runs)

    def next(self) -> np.ndarray:
        """This step's ``(n_runs, width)`` uniforms in ``[0, 1)`` (a view valid for one step)."""
        if self._pos == self.block:
            self._refill()
        row = self._buffer[:, self._pos]
        self._pos += 1
        return row

    def take_block(self) -> np.ndarray:
        """The next ``block`` steps at once, ``(n_runs, block, width)`` (a view valid until the
        next call): step ``t`` of the block is what :meth:`next` would have returned on its
        ``t``-th call. For callers that derive per-step quantities for a whole block."""
        if self._pos != self.block and self._pos != 0:
            raise ConfigError("take_block() cannot follow a partly read block")
        if self._pos == self.block:
            self._refill()
        self._pos = self.block
        return self._buffer

    def _refill(self) -> None:
        for i, gen in enumerate(self.generators):
            gen.random(out=self._buffer[i])
        self._pos = 0


def run_ids(runs) -> tuple[int, ...]:
    """``runs`` (R, or the run ids) as a tuple of run ids: ``0 .. R-1`` for an int R >= 1;
    :class:`ConfigError` for R < 1 or no run ids."""
    if is_int(runs):
        if runs < 1:
            raise ConfigError(f"runs must be a positive int, got {runs}")
        return tuple(range(int(runs)))
    out = tuple(int(r) for r in runs)
    if not out:
        raise ConfigError("training needs at least one run")
    return out
