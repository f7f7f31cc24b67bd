"""Knowledge bases as cell tables: batch classification by sorted thresholds and one lookup.

A rule condition of the language compares single features with constants (``<``, ``<=``, ``>``,
``>=``, ``==``, ``!=``, ``in``, bool features, and ``and`` / ``or`` / ``not`` of those). Every
such comparison of a value ``x`` with a constant ``c`` depends only on whether ``x < c``,
``x == c``, ``x > c`` or ``x`` is NaN. So cut each feature's line at its constants: with the
sorted breakpoints ``B`` (every constant ``c`` and the next float above it, ``nextafter(c,
inf)``, then NaN), a value's *cell* is ``B.searchsorted(x, "right")`` (the number of
breakpoints ``<= x`` in numpy's NaN-last order), and two values in the same cell compare alike
with every constant. Hence a knowledge base concludes the same rule for all states whose
features lie in the same cells, and classifying a batch is one ``searchsorted`` per feature and
one table lookup, the table being the knowledge base's own ``conclude_batch`` on one
representative state per cell (so the rules' semantics are never re-implemented here).

:func:`cell_index` builds the :class:`CellIndex` of a set of constants per feature (shared
between knowledge bases with the same constants, and caching the cells of the last batch it was
given); :func:`conclude_table` tabulates a knowledge base over an index; :func:`kb_constants`
says which constants a knowledge base compares with (``None`` when a condition is not of the
forms above, which then keeps the knowledge base's own batch classification).

A knowledge base's tables are made and kept by its compiled view
(:meth:`rdr_advice.compiled.CompiledView.table` and :meth:`~rdr_advice.compiled.CompiledView.cell_table`),
which remembers a table that is too large as well as one it made, so a knowledge base beyond
:data:`MAX_CELLS` is never tabulated twice.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .conditions import And, BoolFeature, Comparison, Constant, FeatureRef, Membership, Not, Or

__all__ = ["CellIndex", "cell_index", "kb_constants", "conclude_table", "MAX_CELLS"]

#: largest table a knowledge base is compiled to (beyond it, its own classification is used)
MAX_CELLS = 1 << 16


def _condition_constants(cond, out: dict[str, set[float]]) -> bool:
    """Add the constants ``cond`` compares each feature with to ``out``; ``False`` when the
    condition is not made of single-feature comparisons with constants."""
    if isinstance(cond, Constant):
        return True
    if isinstance(cond, BoolFeature):
        out.setdefault(cond.name, set()).add(0.0)  # its mask is ``column != 0.0``
        return True
    if isinstance(cond, Comparison):
        return all(not isinstance(lit.value, FeatureRef)
                   and _add_constant(out, lit.feature, lit.value, cond.codes)
                   for lit in cond.links())
    if isinstance(cond, Membership):
        return all(_add_constant(out, cond.name, value, cond.codes) for value in cond.values)
    if isinstance(cond, Not):
        return _condition_constants(cond.operand, out)
    if isinstance(cond, (And, Or)):
        return all(_condition_constants(op, out) for op in cond.operands)
    return False


def _add_constant(out: dict[str, set[float]], feature: str, value, codes) -> bool:
    """Add ``value`` (as the number a batch column holds) to ``feature``'s constants in
    ``out``; ``False`` when it has no such number."""
    number = _as_number(value, codes)
    if number is None:
        return False
    out.setdefault(feature, set()).add(number)
    return True


_NOT_TABULAR = "not tabular"  # the cached answer of a condition that has no constants


def condition_constants(condition) -> dict[str, frozenset[float]] | None:
    """Feature name -> the constants ``condition`` compares it with (``None`` when it is not
    made of single-feature comparisons with constants); worked out once per condition
    (conditions are immutable, and the same handed rule reaches many runs)."""
    found = condition.__dict__.get("_cell_constants")
    if found is None:
        collected: dict[str, set[float]] = {}
        if _condition_constants(condition, collected):
            found = {name: frozenset(values) for name, values in collected.items()}
        else:
            found = _NOT_TABULAR
        object.__setattr__(condition, "_cell_constants", found)
    return None if found is _NOT_TABULAR else found


def kb_constants(kb) -> dict[str, frozenset[float]] | None:
    """Feature name -> the constants the rules of ``kb`` compare it with (``None`` when some
    condition is not a comparison of single features with constants)."""
    merged: Mapping[str, frozenset[float]] = {}
    for rule in kb.rules:
        merged = with_constants(merged, rule.condition)
        if merged is None:
            return None
    return merged


def with_constants(constants: Mapping[str, frozenset[float]], condition
                   ) -> Mapping[str, frozenset[float]] | None:
    """``constants`` (of :func:`kb_constants`) with those of one more rule's ``condition``
    (``None`` when that condition is not a comparison of single features with constants)."""
    found = condition_constants(condition)
    return None if found is None else join_constants(constants, found)


def join_constants(constants: Mapping[str, frozenset[float]],
                   more: Mapping[str, frozenset[float]]) -> Mapping[str, frozenset[float]]:
    """The constants of both, per feature (``constants`` itself when ``more`` adds none)."""
    if all(values <= constants.get(name, frozenset()) for name, values in more.items()):
        return constants
    merged = dict(constants)
    for name, values in more.items():
        old = merged.get(name)
        merged[name] = values if old is None else old | values
    return merged


class CellIndex:
    """The cells of a batch of states for given constants per feature (module docstring).

    ``names`` are the features cut (schema order), ``breaks[j]`` their sorted breakpoints;
    ``n_cells`` is the number of flat cells (the product of ``len(breaks[j]) + 1``).
    """

    def __init__(self, schema, constants: Mapping[str, frozenset[float]]) -> None:
        self.schema = schema
        self.names = tuple(n for n in schema.names if n in constants)
        self._columns = tuple(schema.names.index(n) for n in self.names)
        self._numeric = all(schema.feature(n).kind in ("float", "int") for n in self.names)
        breaks, sizes = [], []
        for name in self.names:
            values = np.asarray(sorted(constants[name]), dtype=np.float64)
            values = values[~np.isnan(values)]  # a NaN constant compares false with everything
            above = np.nextafter(values, np.inf)
            cut = np.unique(np.concatenate([values, above]))
            cut = np.append(cut, np.nan)  # NaN sorts last: NaN values get a cell of their own
            breaks.append(cut)
            sizes.append(cut.shape[0] + 1)
        self.breaks = tuple(breaks)
        self.sizes = tuple(sizes)
        radix = [1] * len(sizes)
        for j in range(len(sizes) - 2, -1, -1):
            radix[j] = radix[j + 1] * sizes[j + 1]
        self._radix = tuple(np.array(r, dtype=np.int64) if r != 1 else None for r in radix)
        self._searches = tuple(cut.searchsorted for cut in self.breaks)
        self.n_cells = int(np.prod(sizes, dtype=np.int64)) if sizes else 1
        self._last: tuple | None = None
        self._views: dict[int, tuple] = {}  # id of a raw row array -> it and its columns
        self._representatives: dict | None | bool = False  # False: not made yet

    def cells(self, states) -> np.ndarray:
        """``(n,)`` int: the flat cell of every row of ``states`` (cached for the last batch:
        a :class:`States` is not changed after it is made)."""
        last = self._last
        if last is not None and last[0] is states:
            return last[1]
        raw = states.raw
        # raw rows hold numeric features as they are (the feature columns are their float64
        # views); other kinds, or given feature columns, are encoded as the knowledge base
        # encodes them
        if states._features is None and raw is not None and self._numeric:
            out = self._raw_cells(raw)
        elif not self.names:
            out = np.zeros(states.n, dtype=np.int64)
        else:
            encoded, _ = self.schema.encode_columns(states.features, self.names)
            out = self._combine([encoded[n] for n in self.names])
        self._last = (states, out)
        return out

    def _raw_cells(self, raw: np.ndarray) -> np.ndarray:
        """``(n,)`` int: the flat cell of every raw row ``(n, d)`` of an index whose features
        are all numeric; not cached."""
        if not self.names:
            return np.zeros(raw.shape[0], dtype=np.int64)
        columns = self._views.get(id(raw))
        if columns is None or columns[0] is not raw:
            # agents alternate between a few row buffers: keep their column views
            if len(self._views) > 8:
                self._views.clear()
            columns = self._views[id(raw)] = (raw, [raw[:, j] for j in self._columns])
        return self._combine(columns[1])

    def _combine(self, columns) -> np.ndarray:
        out = None
        for search, radix, col in zip(self._searches, self._radix, columns):
            cell = search(col, "right")  # a fresh int array
            if radix is not None:
                cell *= radix
            if out is None:
                out = cell
            else:
                out += cell
        return out

    def representatives(self) -> dict[str, np.ndarray] | None:
        """Feature columns (as ``conclude_batch`` takes them) of one state per flat cell, in
        cell order; cells that no valid value reaches get the first valid value (they are
        never looked up). ``None`` when the table would exceed :data:`MAX_CELLS`. Computed
        once per index (treat the arrays as read-only)."""
        if self._representatives is False:
            self._representatives = self._make_representatives()
        return self._representatives

    def _make_representatives(self) -> dict[str, np.ndarray] | None:
        if self.n_cells > MAX_CELLS:
            return None
        axes = []
        for j, name in enumerate(self.names):
            feat = self.schema.feature(name)
            cut = self.breaks[j]
            if feat.kind == "bool":
                values = np.array([False, True])
                codes = values.astype(np.float64)
            elif feat.kind == "enum":
                values = np.asarray(feat.values, dtype=object)
                codes = np.arange(len(feat.values), dtype=np.float64)
            else:
                codes = np.concatenate([[-np.inf], cut[:-1], [np.inf, np.nan]])
                values = codes
            cell = cut.searchsorted(codes, "right")
            pick = np.zeros(len(cut) + 1, dtype=np.intp)
            pick[cell[::-1]] = np.arange(len(codes))[::-1]  # a value reaching each cell
            axes.append(np.asarray(values)[pick])
        if not axes:
            return {}
        mesh = np.meshgrid(*axes, indexing="ij")
        return {name: m.ravel() for name, m in zip(self.names, mesh)}


_INDEXES: dict[tuple, CellIndex] = {}


def cell_index(schema, constants: Mapping[str, frozenset[float]]) -> CellIndex:
    """The :class:`CellIndex` of ``constants`` over ``schema`` (one per equal schema and
    distinct constants, shared, so that knowledge bases with the same constants cut a batch of
    states once)."""
    key = (schema, tuple(sorted((n, tuple(sorted(v))) for n, v in constants.items())))
    found = _INDEXES.get(key)
    if found is None:
        if len(_INDEXES) > 256:
            _INDEXES.clear()
        found = _INDEXES[key] = CellIndex(schema, constants)
    return found


def conclude_table(kb, index: CellIndex) -> np.ndarray | None:
    """``(n_cells,)`` int: ``kb.conclude_batch`` of each cell of ``index`` (the depth-first
    position of the concluding rule, ``-1`` the root); ``None`` when the table is too large.
    ``index`` must cut every feature at every constant of ``kb``. Made once per knowledge base
    and index by its compiled view (:meth:`rdr_advice.compiled.CompiledView.table`)."""
    return kb.compiled.table(index)


def _as_number(value, codes):
    """A condition constant as a float (enum values by their code), ``None`` if it is none."""
    if isinstance(value, str):
        value = codes.get(value, value)
    try:
        return float(value)
    except (TypeError, ValueError):
        return None
