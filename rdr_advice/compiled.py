"""The compiled view of a knowledge base: every executor of SCRDR inference, in one place.

A :class:`CompiledView` is made from a rule tree (which is immutable: see
:class:`rdr_advice.rdr.Rule`) by :attr:`KnowledgeBase.compiled <rdr_advice.rdr.KnowledgeBase>`
on first use after a change, and dropped by the knowledge base on every change (the one place
that invalidates what is derived from the tree). It owns:

=====================  =========================================================================
executor               what it does
=====================  =========================================================================
:meth:`walk`           one case, by a loop over the blocks of rules' compiled tests; the plain
                       executor that the others are tested against, and the one for a tree just
                       changed (refinement classifies a few cases between changes)
chain                  one case, by the tree compiled into a chain of closures
                       (:mod:`rdr_advice.inference`), after :attr:`chain_after` walks, unless
                       the tree is deeper than :data:`~rdr_advice.inference.MAX_CHAIN` calls
:meth:`conclude_batch` many cases (feature columns); each rule's condition is evaluated only on
                       the rows that reach it
:meth:`table`          a cell table over a given :class:`~rdr_advice.cells.CellIndex`: the
                       batch executor on one representative state per cell, or ``None`` when it
                       would exceed :data:`~rdr_advice.cells.MAX_CELLS` (remembered per index)
:meth:`cell_table`     the table over the view's own constants (``None`` when its conditions
                       are not comparisons with constants, or too large: remembered, so a
                       knowledge base beyond the limit is never tabulated again)
:meth:`conclude_states` a batch of :class:`~rdr_advice.advice.States` through the cell table,
                       falling back to the chain one case at a time for at most
                       :data:`ONE_BY_ONE` states, else to the batch executor
=====================  =========================================================================

Every executor answers with the depth-first position of the concluding rule in :attr:`rules`
(``-1``: the root) or with the :class:`Conclusion` of that rule; :attr:`actions` maps positions
to action indices (``actions[-1]`` is the root's: the default's index, or ``-1`` for none).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from .cells import CellIndex, cell_index, kb_constants
from .inference import compile_chain

__all__ = ["CHAIN_AFTER", "ONE_BY_ONE", "CellTable", "CompiledView", "Conclusion"]

#: single-case classifications by the loop after a change, before the tree is compiled into a
#: chain of closures (compiling costs about as much as this many walks of a small tree)
CHAIN_AFTER = 32
#: batches of at most this many states that have no cell table are classified one case at a
#: time by the single-case executor (the chain: a few microseconds a case), not as a batch (a
#: mask per rule and row set: tens of microseconds a rule, however few the rows)
ONE_BY_ONE = 32


class Conclusion(NamedTuple):
    """The result of classifying one case.

    ``action`` is the advised action's name (``None``: no advice); ``rule`` the name of the rule
    that concluded (``None`` for the root); ``path`` the names of the rules that fired,
    outermost first (in SCRDR these are exactly the concluding rule and its ancestors, so one
    immutable ``Conclusion`` per rule is built once and shared).
    """

    action: str | None
    rule: str | None
    path: tuple[str, ...]


class CellTable(NamedTuple):
    """A knowledge base tabulated over ``index``: per flat cell the depth-first position of the
    concluding rule (``-1``: the root) and the action index (``-1``: no advice)."""

    index: CellIndex
    positions: np.ndarray
    actions: np.ndarray


_UNSET = object()


class CompiledView:
    """Every executor of one rule tree (module docstring). Treat it as read-only; it is made by
    the knowledge base, never changed, and replaced when the tree changes.

    ``top_rules`` are the tree's top-level rules, ``default`` the root's action;
    ``chain_after`` the number of :meth:`classify` calls answered by :meth:`walk` before the
    chain is compiled (``0``: at the first).
    """

    def __init__(self, top_rules: Sequence, schema, default: str | None, *,
                 chain_after: int = CHAIN_AFTER) -> None:
        self.schema = schema
        self.default = default
        self.top_rules = tuple(top_rules)
        self.rules: tuple = tuple(r for top in self.top_rules for r in top.walk())
        """Every rule, depth first in source order (a rule's position is its index here)."""
        self.names: tuple[str, ...] = tuple(r.name for r in self.rules)
        self.root = Conclusion(default, None, ())
        """The root's conclusion (no rule concludes)."""
        position = {id(r): k for k, r in enumerate(self.rules)}
        conclusions: list = [None] * len(self.rules)
        parents = [-1] * len(self.rules)
        slots = [0] * len(self.rules)

        def compile_block(block, path, parent):
            compiled = []
            for i, rule in enumerate(block):
                k = position[id(rule)]
                parents[k] = parent
                slots[k] = i
                conclusions[k] = conclusion = Conclusion(rule.action, rule.name,
                                                         path + (rule.name,))
                compiled.append((rule.condition.compiled(), k,
                                 compile_block(rule.children, conclusion.path, k)))
            return tuple(compiled)

        self._blocks = compile_block(self.top_rules, (), -1)
        self._by_id = position
        self.conclusions: tuple[Conclusion, ...] = tuple(conclusions)
        self.parents: tuple[int, ...] = tuple(parents)
        """Per position, the position of the rule's parent (``-1``: a top-level rule)."""
        self.slots: tuple[int, ...] = tuple(slots)
        """Per position, the rule's index in its block (its parent's exceptions, or the top
        level)."""
        self.by_name: dict[str, int] = {name: k for k, name in enumerate(self.names)}
        """Rule name -> position."""
        self.features_read: tuple[str, ...] = tuple(sorted(
            {f for r in self.rules for f in r.condition.features()}, key=schema.names.index))
        """The features some rule's condition reads, in schema order."""
        index = {a: i for i, a in enumerate(schema.actions)}
        self.actions = np.array(
            [index[r.action] if r.action is not None else -1 for r in self.rules]
            + [index[default] if default is not None else -1], dtype=np.int64)
        """Per position the action index (``-1``: none); the last entry is the root's."""
        self.chain_after = int(chain_after)
        self._walks = 0
        self.chained = False
        """Whether :meth:`classify` answers with the compiled chain."""
        #: the single-case executor in use: the counting walk, then the chain
        self.classify = self._counting_walk if self.chain_after > 0 else self._first
        self._batch_blocks: tuple | None = None
        self._constants = _UNSET
        self._tables: dict[CellIndex, np.ndarray | None] = {}
        self._own = _UNSET

    def __reduce__(self):
        # the executors are closures: a pickled view is the tree, made again when unpickled
        return (_remake_view, (self.top_rules, self.schema, self.default, self.chain_after))

    # -- one case --------------------------------------------------------------------------
    def walk(self, case: Mapping) -> Conclusion:
        """The conclusion for ``case`` by the loop of :meth:`position`."""
        k = self.position(case)
        return self.conclusions[k] if k >= 0 else self.root

    def position(self, case: Mapping) -> int:
        """The depth-first position of the rule that concludes ``case`` (``-1``: the root), by
        the loop of :meth:`walk`."""
        found = -1
        block = self._blocks
        while block:
            for test, k, children in block:
                if test(case):
                    found, block = k, children
                    break
            else:
                break
        return found

    def fired(self, position: int) -> list:
        """The rules that fire for a case concluding at ``position``: the rule and its
        ancestors, outermost first (empty for the root)."""
        out = []
        while position >= 0:
            out.append(self.rules[position])
            position = self.parents[position]
        out.reverse()
        return out

    def trail(self, position: int) -> list[int]:
        """The block indices from the top level down to the rule at ``position``."""
        out = []
        while position >= 0:
            out.append(self.slots[position])
            position = self.parents[position]
        out.reverse()
        return out

    def compile_chain(self) -> bool:
        """Answer :meth:`classify` with the chain of closures from now on; ``False`` (and keep
        walking) when the tree is too deep to chain."""
        by_id, conclusions = self._by_id, self.conclusions
        chain = compile_chain(self.top_rules, lambda r: conclusions[by_id[id(r)]], self.root)
        if chain is None and self.top_rules:
            self.classify = self.walk
            return False
        self.classify = chain if chain is not None else self._root_only
        self.chained = True
        return True

    def _root_only(self, case: Mapping) -> Conclusion:
        return self.root

    def _counting_walk(self, case: Mapping) -> Conclusion:
        self._walks += 1
        if self._walks >= self.chain_after:
            self.compile_chain()
        return self.walk(case)

    def _first(self, case: Mapping) -> Conclusion:
        self.compile_chain()
        return self.classify(case)

    # -- batches ---------------------------------------------------------------------------
    def conclude_batch(self, columns: Mapping) -> np.ndarray:
        """Per row of ``columns`` (feature name -> 1-D array, enums as names), the position of
        the concluding rule (``-1``: the root)."""
        encoded, rows = self.schema.encode_columns(columns, self.features_read)
        return self.conclude_encoded(encoded, rows)

    def conclude_encoded(self, encoded: Mapping[str, np.ndarray], rows: int) -> np.ndarray:
        """:meth:`conclude_batch` of columns already encoded by
        :meth:`FeatureSchema.encode_columns <rdr_advice.schema.FeatureSchema.encode_columns>`."""
        if self._batch_blocks is None:
            def batch_block(block):
                return tuple((self.rules[k].condition,
                              tuple(sorted(self.rules[k].condition.features())), k,
                              batch_block(children)) for _, k, children in block)

            self._batch_blocks = batch_block(self._blocks)
        out = np.full(rows, -1, dtype=np.int64)
        _classify_rows(self._batch_blocks, encoded, None, rows, out)
        return out

    def classify_batch(self, columns: Mapping) -> np.ndarray:
        """Per row, the action index (``-1``: no advice)."""
        return self.actions[self.conclude_batch(columns)]

    # -- cell tables -----------------------------------------------------------------------
    @property
    def constants(self):
        """Feature name -> the constants the rules compare it with (``None`` when a condition
        is not made of comparisons of single features with constants); see
        :func:`rdr_advice.cells.kb_constants`."""
        if self._constants is _UNSET:
            self._constants = kb_constants(self)
        return self._constants

    def table(self, index: CellIndex) -> np.ndarray | None:
        """``(index.n_cells,)`` int: the position concluding each cell of ``index`` (which must
        cut every feature at every constant of :attr:`constants`); ``None`` when the table is
        too large or the rules read no feature. Made once per index, refusals included."""
        found = self._tables.get(index, _UNSET)
        if found is _UNSET:
            found = self._tables[index] = self._make_table(index)
        return found

    def _make_table(self, index: CellIndex) -> np.ndarray | None:
        if not self.rules:
            return np.full(index.n_cells, -1, dtype=np.int64)
        if not self.features_read:  # rules that read nothing (constant conditions)
            return None
        columns = index.representatives()
        if columns is None:
            return None
        return np.asarray(self.conclude_batch({n: columns[n] for n in self.features_read}),
                          dtype=np.int64)

    def cell_table(self) -> CellTable | None:
        """The view tabulated over its own constants, or ``None`` (not tabular, or beyond
        :data:`~rdr_advice.cells.MAX_CELLS`); worked out once."""
        if self._own is _UNSET:
            self._own = None
            constants = self.constants
            if constants is not None and self.features_read:
                index = cell_index(self.schema, constants)
                positions = self.table(index)
                if positions is not None:
                    self._own = CellTable(index, positions, self.actions[positions])
        return self._own

    def conclude_states(self, states) -> tuple[np.ndarray, object]:
        """Per row of ``states`` (a :class:`~rdr_advice.advice.States`) the action index and,
        as a function that works it out, the position of the concluding rule: through the cell
        table, else the batch executor."""
        n = states.n
        if not self.rules:
            return np.full(n, self.actions[-1], dtype=np.int64), lambda: np.full(
                n, -1, dtype=np.int64)
        table = self.cell_table()
        if table is not None:
            cells = table.index.cells(states)
            return table.actions[cells], lambda: table.positions[cells]
        if n <= ONE_BY_ONE:
            classify, by_name = self.classify, self.by_name
            positions = np.fromiter((by_name.get(classify(states.case(i)).rule, -1)
                                     for i in range(n)), dtype=np.int64, count=n)
        else:
            features = states.features
            positions = self.conclude_batch({k: features[k] for k in self.features_read})
        return self.actions[positions], lambda: positions


def _classify_rows(block, columns, idx, rows, out) -> None:
    for condition, names, position, children in block:
        if idx is None:
            mask = condition.mask(columns, rows)
            fired = np.flatnonzero(mask)
            rest = np.flatnonzero(~mask)
        else:
            sub = {n: columns[n][idx] for n in names}
            mask = condition.mask(sub, idx.size)
            fired = idx[mask]
            rest = idx[~mask]
        if fired.size:
            out[fired] = position
            if children:
                _classify_rows(children, columns, fired, fired.size, out)
        if not rest.size:
            return
        idx = rest


def _remake_view(top_rules, schema, default, chain_after) -> CompiledView:
    """An unpickled :class:`CompiledView`: the same tree, its executors made afresh."""
    return CompiledView(top_rules, schema, default, chain_after=chain_after)
