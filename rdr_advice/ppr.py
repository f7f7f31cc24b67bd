"""Probabilistic policy reuse (PPR): when to follow stored advice.

The rule of [NCA] and the seed paper, for each step of each run:

1. advice a user gives on this step is always executed on this step;
2. otherwise, where the advice model holds advice for the state, it is followed with
   probability ``psi`` (informative: its action is taken; evaluative: its evaluation is added to
   the reward of the action it judged, see :mod:`agents.tabular`);
3. otherwise, and in the remaining ``1 - psi``, the default policy (epsilon-greedy) acts.

``psi`` starts at ``PPRConfig.psi`` (0.8) and decays by a schedule (``PPRConfig.schedule``):

``episode-absolute``
    per run, ``psi = max(floor, psi0 - decay * episodes)`` after ``episodes`` finished episodes
    ([NCA]'s "decreases by 5% each episode" read as 0.05 a step);
``episode-multiplicative``
    per run, ``psi = max(floor, psi0 * (1 - decay) ** episodes`` (the same text read as x0.95);
``entry-use``
    every stored entry has its own rate, ``psi0`` when it is advised (again), lowered by
    ``decay`` (floored at ``floor``) each time the agent follows it (paper-facts' reading of the
    [SEN] code);
``entry-step``
    every entry's rate is lowered by ``decay`` on every step of its run whether used or not,
    and reset to ``psi0`` when advised again: what the [SEN] code (``PPR.step`` called each
    step) literally does;
``constant``
    ``psi0`` for ever;
``off``
    "no PPR": stored advice is always followed (``psi = 1``), [NCA]'s comparison that gets
    stuck once wrong advice accumulates.

A :class:`PPR` object holds the state of ``n_runs`` independent runs; every method takes
per-run arrays (row ``i`` = run ``i``) and never lets one run's history change another's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .advice.base import count_true
from .checks import positive_int
from .errors import ConfigError

__all__ = ["PPRConfig", "PPR", "PPR_SCHEDULES"]

PPR_SCHEDULES = ("episode-absolute", "episode-multiplicative", "entry-use", "entry-step",
                 "constant", "off")


@dataclass(frozen=True)
class PPRConfig:
    """Parameters of probabilistic policy reuse (see the module docstring)."""

    psi: float = 0.8
    """The initial probability of following stored advice."""
    schedule: str = "episode-absolute"
    """How psi decays: one of ``PPR_SCHEDULES``."""
    decay: float = 0.05
    """The decay per episode (absolute or as the fraction ``1 - decay`` kept), use or step."""
    floor: float = 0.0
    """psi never falls below this value."""

    def __post_init__(self) -> None:
        if self.schedule not in PPR_SCHEDULES:
            raise ConfigError(f"PPR schedule must be one of {', '.join(PPR_SCHEDULES)}, "
                              f"got {self.schedule!r}")
        for name in ("psi", "decay", "floor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not 0.0 <= value <= 1.0:
                raise ConfigError(f"PPR {name} must be a number in [0, 1], got {value!r}")
        if self.floor > self.psi:
            raise ConfigError(f"PPR floor {self.floor} is above psi {self.psi}")

    @property
    def per_entry(self) -> bool:
        """Whether the schedule keeps a rate per stored entry."""
        return self.schedule in ("entry-use", "entry-step")


class PPR:
    """The reuse state of ``n_runs`` runs under one :class:`PPRConfig`.

    Per step an agent calls :meth:`reuse` (which rows follow their stored advice), then
    :meth:`advised` for the entries a user (re)advised and, once per step, :meth:`end_step`; at
    the end of a run's episode :meth:`end_episode`.
    """

    def __init__(self, config: PPRConfig | None = None, n_runs: int = 1) -> None:
        self.config = config if config is not None else PPRConfig()
        if not isinstance(self.config, PPRConfig):
            raise ConfigError(f"PPR needs a PPRConfig, got {type(self.config).__name__}")
        self.n_runs = positive_int("n_runs", n_runs)
        cfg = self.config
        self._psi = np.full(self.n_runs, 1.0 if cfg.schedule == "off" else cfg.psi)
        self._episodes = np.zeros(self.n_runs, dtype=np.int64)
        self._rates = np.full((self.n_runs, 0), cfg.psi)
        self._rows = np.arange(self.n_runs)
        self._per_entry = cfg.per_entry
        self._per_use = cfg.schedule == "entry-use"
        self._all_zero = not count_true(self._psi)  # every run's psi is 0 (no per-entry rates)
        self._never = np.zeros(self.n_runs, dtype=bool)
        #: per-entry schedules: the ``(n_runs,)`` probabilities of the last :meth:`reuse`
        self.last_probability = np.zeros(self.n_runs)

    # -- probabilities -------------------------------------------------------------------
    @property
    def psi(self) -> np.ndarray:
        """``(n_runs,)`` the current per-run psi of the per-episode schedules (a copy)."""
        return self._psi.copy()

    def probability(self, entries: np.ndarray) -> np.ndarray:
        """``(n_runs,)`` probability of following the stored entry ``entries[i]`` of run ``i``
        (0 where ``entries[i] < 0``)."""
        entries = np.asarray(entries)
        if self.config.per_entry:
            self._ensure(max(int(entries.max(initial=-1)) + 1, 1))
            safe = np.where(entries >= 0, entries, 0)
            prob = self._rates[self._rows, safe]
        else:
            prob = self._psi
        return np.where(entries >= 0, prob, 0.0)

    def reuse(self, entries: np.ndarray, u: np.ndarray, *,
              found: np.ndarray | None = None) -> np.ndarray:
        """``(n_runs,)`` bool: rows whose stored advice is followed, given one uniform
        ``u[i]`` in ``[0, 1)`` per run. Under ``entry-use`` the followed entries decay.
        ``found``, when the caller has it, is ``entries >= 0`` (saves computing it again)."""
        if self._per_entry:
            self.last_probability = self.probability(entries)
            follow = np.asarray(u) < self.last_probability
        elif self._all_zero:  # every psi has decayed to 0: u < 0 nowhere
            return self._never.copy()
        else:  # one psi per run: no per-entry lookup
            follow = np.asarray(u) < self._psi
            follow &= np.asarray(entries) >= 0 if found is None else found
        if self._per_use and count_true(follow):
            rows = np.nonzero(follow)[0]
            cols = np.asarray(entries)[rows]
            self._rates[rows, cols] = np.maximum(self._rates[rows, cols] - self.config.decay,
                                                 self.config.floor)
        return follow

    # -- events --------------------------------------------------------------------------
    def advised(self, runs: np.ndarray, entries: np.ndarray) -> None:
        """Entries ``entries[j]`` of runs ``runs[j]`` were (re)advised: their rates restart."""
        if not self.config.per_entry:
            return
        entries = np.asarray(entries, dtype=np.int64)
        keep = entries >= 0
        if not np.count_nonzero(keep):
            return
        self._ensure(int(entries.max()) + 1)
        self._rates[np.asarray(runs)[keep], entries[keep]] = self.config.psi

    def end_step(self) -> None:
        """One step passed in every run (only ``entry-step`` acts on it)."""
        if self.config.schedule == "entry-step" and self._rates.size:
            np.maximum(self._rates - self.config.decay, self.config.floor, out=self._rates)

    def end_episode(self, runs: np.ndarray) -> None:
        """Runs ``runs`` finished an episode (the per-episode schedules decay)."""
        cfg = self.config
        runs = np.asarray(runs, dtype=np.int64)
        if runs.size == 0:
            return
        self._episodes[runs] += 1
        done = self._episodes[runs]
        if cfg.schedule == "episode-absolute":
            self._psi[runs] = np.maximum(cfg.psi - cfg.decay * done, cfg.floor)
        elif cfg.schedule == "episode-multiplicative":
            self._psi[runs] = np.maximum(cfg.psi * (1.0 - cfg.decay) ** done, cfg.floor)
        else:
            return
        self._all_zero = not count_true(self._psi)

    def rates(self, run: int) -> np.ndarray:
        """The per-entry rates of one run (a copy; empty for per-episode schedules)."""
        return self._rates[run].copy()

    def _ensure(self, width: int) -> None:
        if width > self._rates.shape[1]:
            grown = max(width, 2 * self._rates.shape[1], 16)
            fresh = np.full((self.n_runs, grown), self.config.psi)
            fresh[:, : self._rates.shape[1]] = self._rates
            self._rates = fresh
