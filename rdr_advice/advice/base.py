"""The advice-model interface shared by every way of keeping a trainer's advice.

An advice model stores the advice that users give an agent and answers, for a batch of states,
"what did the trainer say here?". It is independent of any agent and environment: it sees
:class:`~rdr_advice.advice.states.States` and action indices only.

Batches and runs
    A model holds ``n_runs`` independent stores, one per run of a batched agent; row ``i`` of
    every batch belongs to run ``i`` (so a batch always has ``n_runs`` rows). ``n_runs = 1`` is
    ordinary use. What one run records never changes what another run looks up.

Advice types
    *Informative* advice is an action for a state; ``lookup(states)`` returns, per row, the
    stored action index or ``-1``. *Evaluative* advice is a sign (``+1`` good, ``-1`` bad) for a
    state-action pair; ``lookup(states, actions)`` returns, per row, the stored evaluation of
    that action or ``0.0``.

Entries
    Each answer names the stored item that gave it (``Lookup.entry``: a table cell, a cluster,
    a rule), an int that is unique within a run and below ``n_entries``, or ``-1`` where nothing
    answers. Probabilistic policy reuse keeps per-entry rates under these ids
    (:mod:`rdr_advice.ppr`), and a state is *covered* exactly where an entry answers: a user of a
    persistent agent does not advise a covered state again.

Recording
    ``record(runs, states, advice, actions=..., rules=...)`` stores advice for the listed runs,
    each at its own row of ``states``. Advice that comes with a rule (:class:`HandedRule`, from a
    rule-based user or a person) refines a rule model; advice for a single state goes into a
    table or cluster model. A model that cannot take a kind of advice raises
    :class:`~rdr_advice.errors.ConfigError`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..checks import positive_int
from ..errors import ConfigError
from ..wording import counted
from .states import States

__all__ = [
    "INFORMATIVE",
    "EVALUATIVE",
    "ADVICE_TYPES",
    "Lookup",
    "HandedRule",
    "AdviceModel",
    "NoAdvice",
    "check_advice_type",
]

INFORMATIVE = "informative"
EVALUATIVE = "evaluative"
ADVICE_TYPES = (INFORMATIVE, EVALUATIVE)


def check_advice_type(advice_type: str) -> str:
    """Return ``advice_type`` or raise :class:`ConfigError` naming the two valid ones."""
    if advice_type not in ADVICE_TYPES:
        raise ConfigError(f"advice type must be one of {', '.join(ADVICE_TYPES)}, "
                          f"got {advice_type!r}")
    return advice_type


class Lookup(NamedTuple):
    """The stored advice for a batch of states.

    ``value``: informative -- ``(n,)`` int action index, ``-1`` for none; evaluative -- ``(n,)``
    float evaluation of the asked action, ``0.0`` for none. ``entry``: ``(n,)`` int id of the
    stored item that answered, ``-1`` for none.
    """

    value: np.ndarray
    entry: np.ndarray

    @property
    def found(self) -> np.ndarray:
        """``(n,)`` bool: where a stored item answered."""
        return self.entry >= 0


@dataclass(frozen=True)
class HandedRule:
    """A rule a user hands over with its advice (the rule-based users, or a person at the REPL).

    ``condition`` is condition text in the rule language, true for the state it comes with;
    ``action`` the action it concludes (a name of the schema's actions); ``name`` a suggested
    rule name (made unique by the receiver); ``source`` free text on where it came from (the
    user's own rule, a person), kept as the new rule's provenance.
    """

    condition: str
    action: str
    name: str | None = None
    source: str | None = None


class AdviceModel(ABC):
    """R independent stores of advice behind one interface (see the module docstring).

    Subclasses set ``advice_type``, ``n_runs`` and ``n_actions`` and implement :meth:`lookup`,
    :meth:`record` and :attr:`n_entries`. ``persistent`` is ``False`` only for
    :class:`NoAdvice`, whose advice lives for one step.
    """

    advice_type: str = INFORMATIVE
    n_runs: int = 1
    n_actions: int = 1
    persistent: bool = True

    @abstractmethod
    def lookup(self, states: States, actions: np.ndarray | None = None) -> Lookup:
        """The stored advice for each row of ``states`` (``actions`` for evaluative models)."""

    @abstractmethod
    def record(self, runs: np.ndarray, states: States, advice: np.ndarray, *,
               actions: np.ndarray | None = None,
               rules: Sequence[HandedRule | None] | None = None) -> np.ndarray:
        """Store ``advice[j]`` for run ``runs[j]`` at row ``runs[j]`` of ``states``.

        ``advice`` holds action indices (informative) or evaluations (evaluative, with the
        evaluated ``actions``); ``rules[j]`` is the rule that came with the advice, if any.
        Returns the ``(m,)`` entry ids that now hold the advice (``-1`` where nothing is kept).
        """

    @property
    @abstractmethod
    def n_entries(self) -> int:
        """An upper bound (exclusive) of the entry ids any run uses now."""

    def covers(self, states: States, actions: np.ndarray | None = None) -> np.ndarray:
        """``(n,)`` bool: where stored advice answers (a persistent user stays silent there)."""
        return self.lookup(states, actions).entry >= 0

    def describe_entry(self, run: int, entry: int) -> str:
        """A short human description of one entry (for logs and the REPL)."""
        return f"entry {entry}"

    # -- helpers for subclasses -----------------------------------------------------------
    def _check_batch(self, states: States) -> None:
        if states.n != self.n_runs:
            raise ConfigError(f"{type(self).__name__} holds {counted(self.n_runs, 'run')} but "
                              f"the batch has {counted(states.n, 'row')}; row i of a batch "
                              "belongs to run i")

    def _need_actions(self, actions) -> np.ndarray:
        if self.advice_type == EVALUATIVE:
            if actions is None:
                raise ConfigError("an evaluative advice model looks up state-action pairs; "
                                  "pass actions=")
            return np.asarray(actions, dtype=np.int64)
        return None


class NoAdvice(AdviceModel):
    """Keeps nothing: the non-persistent agents' model (advice acts on its own step only)."""

    persistent = False

    def __init__(self, n_runs: int, n_actions: int, advice_type: str = INFORMATIVE) -> None:
        self.n_runs = positive_int("n_runs", n_runs)
        self.n_actions = positive_int("n_actions", n_actions)
        self.advice_type = check_advice_type(advice_type)
        self._none_value = (np.full(self.n_runs, -1, dtype=np.int64)
                            if self.advice_type == INFORMATIVE else np.zeros(self.n_runs))
        self._none_entry = np.full(self.n_runs, -1, dtype=np.int64)

    def lookup(self, states, actions=None):
        return Lookup(self._none_value, self._none_entry)

    def record(self, runs, states, advice, *, actions=None, rules=None):
        return np.full(len(runs), -1, dtype=np.int64)

    @property
    def n_entries(self) -> int:
        return 0

    def covers(self, states, actions=None):
        return np.zeros(states.n, dtype=bool)


#: ``np.count_nonzero(a)`` for a whole array, without numpy's Python dispatch wrapper (a
#: quarter of its cost; hot loops test "did anything happen" with it on every step), and
#: ``np.where(c, a, b)`` the same way
try:
    from numpy._core._multiarray_umath import count_nonzero as count_true
    from numpy._core._multiarray_umath import where as select
except ImportError:  # pragma: no cover - other numpy layouts
    count_true = np.count_nonzero
    select = np.where

#: 0 as a 0-d int64 array: comparing an array with it skips the conversion of a Python int
#: that every ``a >= 0`` pays (about 0.6 us of 1.4 on a batch of 100)
ZERO = np.array(0, dtype=np.int64)


def _check_actions(advice: np.ndarray, n_actions: int) -> None:
    """Raise :class:`ConfigError` unless every int64 action of ``advice`` lies in
    ``[0, n_actions)`` (one comparison: as unsigned, a negative action is huge)."""
    if count_true(advice.view(np.uint64) >= n_actions):
        raise ConfigError(f"advised actions must lie in [0, {n_actions}), got {advice}")
