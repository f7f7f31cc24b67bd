"""State-based persistent advice: a table from discrete state to advice.

Informative: ``state -> action``; evaluative: ``(state, action) -> evaluation``. The state's id
is ``states.key`` (a tabular agent's discretised state) or, when the batch carries none, the
model's own :class:`~rdr_advice.advice.states.GridDiscretizer` applied to ``states.raw``. New
advice for a cell replaces the old one. Entry ids are the cell ids (``key`` for informative,
``key * n_actions + action`` for evaluative), so ``n_entries`` is fixed.
"""

from __future__ import annotations

import numpy as np

from ..checks import positive_int
from ..errors import ConfigError
from .base import (EVALUATIVE, INFORMATIVE, AdviceModel, Lookup, _check_actions,
                   check_advice_type)
from .states import GridDiscretizer, States

__all__ = ["StateTable"]


class StateTable(AdviceModel):
    """``n_runs`` independent tables over ``n_states`` discrete states.

    ``discretizer`` (optional) turns raw rows into state ids for batches that carry no ``key``.
    """

    def __init__(self, n_runs: int, n_states: int, n_actions: int,
                 advice_type: str = INFORMATIVE, *, discretizer: GridDiscretizer | None = None
                 ) -> None:
        self.n_runs = positive_int("n_runs", n_runs)
        self.n_states = positive_int("n_states", n_states)
        self.n_actions = positive_int("n_actions", n_actions)
        self.advice_type = check_advice_type(advice_type)
        if discretizer is not None and discretizer.n_states != self.n_states:
            raise ConfigError(f"the discretizer has {discretizer.n_states} states, the table "
                              f"{self.n_states}")
        self.discretizer = discretizer
        width = self.n_states if self.advice_type == INFORMATIVE else self.n_states * self.n_actions
        self._width = width
        self._rowbase = np.arange(self.n_runs, dtype=np.int64) * width
        self._none = np.full(self.n_runs, -1, dtype=np.int64)
        if self.advice_type == INFORMATIVE:
            self._table = np.full(self.n_runs * width, -1, dtype=np.int64)
        else:
            self._table = np.full(self.n_runs * width, np.nan)

    # -- views ---------------------------------------------------------------------------
    @property
    def table(self) -> np.ndarray:
        """``(n_runs, n_states)`` actions (``-1`` none), or ``(n_runs, n_states, n_actions)``
        evaluations (``nan`` none); a read-only view."""
        shape = ((self.n_runs, self.n_states) if self.advice_type == INFORMATIVE
                 else (self.n_runs, self.n_states, self.n_actions))
        view = self._table.reshape(shape).view()
        view.flags.writeable = False
        return view

    @property
    def n_entries(self) -> int:
        return self._width

    def _keys(self, states: States) -> np.ndarray:
        if states.key is not None:
            return states.key
        if self.discretizer is None or states.raw is None:
            raise ConfigError("StateTable needs states.key, or a discretizer and raw states")
        return self.discretizer(states.raw)

    # -- interface -----------------------------------------------------------------------
    def lookup(self, states, actions=None):
        self._check_batch(states)
        keys = self._keys(states)
        if self.advice_type == INFORMATIVE:
            value = self._table[self._rowbase + keys]
            return Lookup(value, np.where(value >= 0, keys, self._none))
        cells = keys * self.n_actions + self._need_actions(actions)
        value = self._table[self._rowbase + cells]
        found = value == value  # not nan
        return Lookup(np.where(found, value, 0.0), np.where(found, cells, -1))

    def record(self, runs, states, advice, *, actions=None, rules=None):
        self._check_batch(states)
        runs = np.asarray(runs, dtype=np.int64)
        keys = self._keys(states)[runs]
        if self.advice_type == INFORMATIVE:
            advice = np.asarray(advice, dtype=np.int64)
            _check_actions(advice, self.n_actions)
            self._table[runs * self._width + keys] = advice
            return keys
        acts = self._need_actions(actions)
        cells = keys * self.n_actions + acts
        self._table[runs * self._width + cells] = np.asarray(advice, dtype=np.float64)
        return cells

    def describe_entry(self, run, entry):
        if self.advice_type == EVALUATIVE:
            return f"state {entry // self.n_actions}, action {entry % self.n_actions}"
        return f"state {entry}"
