"""Regions of the state space as unions of disjoint boxes: the exact algebra behind coverage and
verification (:mod:`rdr_advice.testing` is the public surface).

Every literal of the rule language constrains one feature to an interval or a set of values,
so every condition (``and``/``or``/``not`` over literals) describes a finite union of *boxes*:
products of one value set per feature. This module computes with those unions exactly.

Atoms
    A :class:`Universe` cuts each feature's domain into *atoms*, the coarsest partition that
    every literal of a given set respects:

    * a continuous float ``[low, high]`` with thresholds ``t1 < ... < tk`` inside the range:
      the points ``low, t1, ..., tk, high`` and the open intervals between them;
    * an int or a stepped float: runs of consecutive grid values that no literal separates;
    * a bool or an enum: one atom per value.

    A feature's value set is then a bit mask over its atoms, a :data:`Box` is a tuple of masks
    (one per feature, in schema order) and a :data:`Region` is a list of pairwise disjoint
    boxes. Every atom is non-empty, so a box is empty exactly when one of its masks is zero:
    emptiness is decided exactly, points included (``x <= 0.5 and x >= 0.5`` is not empty).

Measure
    Uniform over each feature's range, features independent: a continuous float's atoms
    weigh their length over the range's length (a point weighs nothing; a range of one point
    weighs 1), discrete features' atoms weigh their value count over the domain's size. A
    region's measure is the sum over its disjoint boxes of the product of their masks' weights.

Knowledge bases
    :func:`analyse` walks an RDR tree once, top down, and gives every rule the region where it
    is reached (:attr:`RuleRegion.reach`) and where it concludes (:attr:`RuleRegion.concludes`),
    following inference exactly: in a block, a rule is reached where its parent was reached and
    no earlier sibling's condition holds; it concludes where it is reached and none of its
    exceptions' conditions holds.

A condition node this module does not know (a :class:`~rdr_advice.conditions.Condition`
subclass made in code) raises :class:`NotABox`; so does a literal whose value does not fit its
feature's kind (a comparison that Python could evaluate but no box describes).
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass

from .conditions import (
    OPS,
    And,
    BoolFeature,
    Comparison,
    Condition,
    Constant,
    Literal,
    Membership,
    Not,
    Or,
    format_value,
)
from .errors import ConfigError
from .schema import Feature, FeatureSchema

__all__ = [
    "Box",
    "Region",
    "Universe",
    "Piece",
    "NotABox",
    "RuleRegion",
    "TreeRegions",
    "analyse",
    "partition",
    "kb_literals",
]

#: one bit mask over a feature's atoms per feature, in schema order
Box = tuple
#: pairwise disjoint boxes
Region = list

#: regions longer than this are coalesced after each step of the tree walk
_COALESCE_AT = 8


class NotABox(ConfigError):
    """A condition (or one literal of it) has no box decomposition over the schema's features."""


# ---------------------------------------------------------------------------------------------
# one feature's atoms


@dataclass(frozen=True)
class Piece:
    """A maximal run of atoms of one feature, in value terms.

    For a continuous float: the interval from ``low`` to ``high`` with ``low_closed`` /
    ``high_closed`` telling whether the ends belong to it (a point has ``low == high``, both
    closed). For an int or a stepped float: the grid values ``values`` (consecutive). For a
    bool or an enum: the values ``values`` of one atom each.
    """

    low: float | None = None
    high: float | None = None
    low_closed: bool = True
    high_closed: bool = True
    values: tuple = ()

    @property
    def is_point(self) -> bool:
        return self.low is not None and self.low == self.high


class _Atoms:
    """The atoms of one feature for a set of literals on it (see the module docstring)."""

    def __init__(self, feature: Feature, literals: Iterable[Literal]) -> None:
        self.feature = feature
        lits = list(literals)
        kind = feature.kind
        if kind in ("bool", "enum"):
            self.mode = "values"
            self.values = feature.domain()
            self.count = len(self.values)
            self.weights = (1.0 / self.count,) * self.count
        elif kind == "float" and feature.step is None:
            self.mode = "continuous"
            low, high = float(feature.low), float(feature.high)
            inner = sorted({float(_number(feature, lit)) for lit in lits
                            if low < float(_number(feature, lit)) < high})
            self.points = [low] + inner + ([high] if high > low else [])
            self.count = 2 * len(self.points) - 1
            span = high - low
            weights = []
            for i, p in enumerate(self.points):
                weights.append(1.0 if span == 0 else 0.0)
                if i + 1 < len(self.points):
                    weights.append((self.points[i + 1] - p) / span)
            self.weights = tuple(weights)
        else:
            self.mode = "grid"
            self.size = _grid_size(feature)
            if self.size <= 0:
                raise ConfigError(f"feature {feature.name!r} ({feature.describe()}) has no values")
            cuts = {0, self.size}
            for lit in lits:
                value = _number(feature, lit)
                if lit.op in ("<", ">="):
                    cuts.add(self._count_below(value))
                elif lit.op in ("<=", ">"):
                    cuts.add(self._count_at_most(value))
                else:
                    k = self._count_below(value)
                    if k < self.size and self.value(k) == value:
                        cuts.update((k, k + 1))
            self.starts = sorted(c for c in cuts if 0 <= c <= self.size)
            self.count = len(self.starts) - 1
            self.weights = tuple((self.starts[i + 1] - self.starts[i]) / self.size
                                 for i in range(self.count))
        self.full = (1 << self.count) - 1
        self._weight_cache: dict[int, float] = {}
        self._literal_cache: dict[tuple, int] = {}

    # -- grid values -----------------------------------------------------------------
    def value(self, k: int):
        """The ``k``-th grid value of an int or stepped float (as ``Feature.domain`` gives it)."""
        feat = self.feature
        if feat.kind == "int":
            return int(math.ceil(feat.low)) + k
        return round(feat.low + k * feat.step, 12)

    def _count_below(self, value) -> int:
        return bisect_left(range(self.size), value, key=self.value)

    def _count_at_most(self, value) -> int:
        return bisect_right(range(self.size), value, key=self.value)

    # -- literals --------------------------------------------------------------------
    def literal_mask(self, lit: Literal) -> int:
        """The atoms where ``lit`` holds."""
        key = (lit.op, lit.value, type(lit.value))
        cached = self._literal_cache.get(key)
        if cached is not None:
            return cached
        compare = OPS[lit.op]
        mask = 0
        if self.mode == "values":
            if self.feature.kind == "enum" and lit.op not in ("==", "!="):
                raise NotABox(f"enum feature {self.feature.name!r} compared with {lit.op}")
            for i, v in enumerate(self.values):
                try:
                    if compare(v, lit.value):
                        mask |= 1 << i
                except TypeError:
                    raise NotABox(f"feature {self.feature.name!r} compared with "
                                  f"{lit.value!r}") from None
        elif self.mode == "continuous":
            # atoms in value order: point 0, interval (0, 1), point 1, ...; a registered value
            # is a point or outside the range, so the atoms below it, at it and above it are
            # three runs (found by bisection: a literal costs O(log atoms), not O(atoms))
            value = _number(self.feature, lit)
            k = bisect_left(self.points, value)
            if k < len(self.points) and self.points[k] == value:
                below, at = 2 * k, 1
            elif k in (0, len(self.points)):
                below, at = min(2 * k, self.count), 0
            else:
                raise NotABox(f"literal {lit.text()} was not registered in this universe")
            mask = _runs_mask(lit.op, below, at, self.count)
        else:
            mask = self._grid_mask(lit, compare)
        self._literal_cache[key] = mask
        return mask

    def _grid_mask(self, lit: Literal, compare) -> int:
        """:meth:`literal_mask` of a grid: the atoms (runs of grid values) where ``lit`` holds
        are a prefix (``<``, ``<=``), a suffix (``>``, ``>=``) or at most one atom (``==``; its
        complement for ``!=``), found by bisection over the atoms."""
        value = _number(self.feature, lit)
        count, starts, at = self.count, self.starts, self.value

        def first(i):
            return at(starts[i])

        def last(i):
            return at(starts[i + 1] - 1)

        atoms = range(count)
        if lit.op in ("<", "<="):
            n = bisect_left(atoms, True, key=lambda i: not compare(last(i), value))
            consistent = n == count or not compare(first(n), value)
            mask = (1 << n) - 1
        elif lit.op in (">", ">="):
            n = bisect_left(atoms, True, key=lambda i: compare(first(i), value))
            consistent = n == 0 or not compare(last(n - 1), value)
            mask = self.full ^ ((1 << n) - 1)
        else:
            k = self._count_below(value)
            on_grid = k < self.size and at(k) == value
            n = bisect_right(starts, k) - 1  # the atom holding grid value k
            consistent = not on_grid or starts[n + 1] - starts[n] == 1
            mask = 1 << n if on_grid else 0
            if lit.op == "!=":
                mask = self.full & ~mask
        if not consistent:
            raise NotABox(f"literal {lit.text()} was not registered in this universe")
        return mask

    # -- measure and description -----------------------------------------------------
    def weight(self, mask: int) -> float:
        """The share of the feature's domain that the atoms of ``mask`` cover."""
        cached = self._weight_cache.get(mask)
        if cached is None:
            cached = 0.0
            m = mask
            while m:
                low_bit = m & -m
                cached += self.weights[low_bit.bit_length() - 1]
                m ^= low_bit
            self._weight_cache[mask] = cached
        return cached

    def pieces(self, mask: int) -> list[Piece]:
        """The maximal runs of atoms in ``mask``, in value order."""
        indices = [i for i in range(self.count) if mask >> i & 1]
        if self.mode == "values":
            return [Piece(values=(self.values[i],)) for i in indices]
        runs: list[list[int]] = []
        for i in indices:
            if runs and runs[-1][1] == i - 1:
                runs[-1][1] = i
            else:
                runs.append([i, i])
        out = []
        for first, last in runs:
            if self.mode == "grid":
                out.append(Piece(values=(self.value(self.starts[first]),
                                         self.value(self.starts[last + 1] - 1)),
                                 low=self.value(self.starts[first]),
                                 high=self.value(self.starts[last + 1] - 1)))
            else:
                low, low_closed = self._lower_end(first)
                high, high_closed = self._upper_end(last)
                out.append(Piece(low=low, high=high, low_closed=low_closed,
                                 high_closed=high_closed))
        return out

    def _lower_end(self, atom: int) -> tuple[float, bool]:
        return (self.points[atom // 2], atom % 2 == 0)

    def _upper_end(self, atom: int) -> tuple[float, bool]:
        return (self.points[atom // 2], True) if atom % 2 == 0 else (self.points[atom // 2 + 1], False)

    def text(self, mask: int) -> str:
        """``mask`` as a rule-language condition on this feature (``true`` when full)."""
        name = self.feature.name
        if mask == self.full:
            return "true"
        if mask == 0:
            return "false"
        if self.mode == "values":
            chosen = [self.values[i] for i in range(self.count) if mask >> i & 1]
            if self.feature.kind == "bool":
                return name if chosen == [True] else f"not {name}"
            if len(chosen) == 1:
                return f"{name} == {chosen[0]}"
            return f"{name} in {{{', '.join(chosen)}}}"
        if self.mode == "continuous":
            missing = self.full & ~mask
            gaps = self.pieces(missing)
            if all(g.is_point for g in gaps) and len(gaps) <= 3:
                return " and ".join(f"{name} != {format_value(g.low)}" for g in gaps)
            parts = [self._interval_text(p) for p in self.pieces(mask)]
        else:
            pieces = self.pieces(mask)
            if len(pieces) > 1 and all(p.low == p.high for p in pieces):
                return f"{name} in {{{', '.join(format_value(p.low) for p in pieces)}}}"
            parts = [self._grid_text(p) for p in pieces]
        return parts[0] if len(parts) == 1 else "(" + " or ".join(parts) + ")"

    def _interval_text(self, piece: Piece) -> str:
        name, feat = self.feature.name, self.feature
        if piece.is_point:
            return f"{name} == {format_value(piece.low)}"
        text = name
        if not (piece.low == feat.low and piece.low_closed):
            text = f"{format_value(piece.low)} {'<=' if piece.low_closed else '<'} {text}"
        if not (piece.high == feat.high and piece.high_closed):
            text = f"{text} {'<=' if piece.high_closed else '<'} {format_value(piece.high)}"
        return text

    def _grid_text(self, piece: Piece) -> str:
        name = self.feature.name
        if piece.low == piece.high:
            return f"{name} == {format_value(piece.low)}"
        first, last = self.value(0), self.value(self.size - 1)
        if piece.low == first:
            return f"{name} <= {format_value(piece.high)}"
        if piece.high == last:
            return f"{name} >= {format_value(piece.low)}"
        return f"{format_value(piece.low)} <= {name} <= {format_value(piece.high)}"

    def example(self, mask: int):
        """One value in ``mask`` (the middle of its widest piece; a grid's or a set's first)."""
        pieces = self.pieces(mask)
        if self.mode == "values":
            return pieces[0].values[0]
        if self.mode == "grid":
            return pieces[0].low
        best = max(pieces, key=lambda p: p.high - p.low)
        if best.is_point:
            return best.low
        return best.low + (best.high - best.low) / 2


def _runs_mask(op: str, below: int, at: int, count: int) -> int:
    """The atoms where ``x OP value`` holds, for ``below`` atoms wholly below the value and
    ``at`` (0 or 1) atoms equal to it, of ``count``."""
    def span(first: int, end: int) -> int:  # atoms first .. end - 1
        return ((1 << end) - 1) ^ ((1 << first) - 1) if end > first else 0

    if op == "<":
        return span(0, below)
    if op == "<=":
        return span(0, below + at)
    if op == ">":
        return span(below + at, count)
    if op == ">=":
        return span(below, count)
    if op == "==":
        return span(below, below + at)
    return span(0, count) & ~span(below, below + at)  # !=


def _grid_size(feature: Feature) -> int:
    if feature.kind == "int":
        return int(math.floor(feature.high)) - int(math.ceil(feature.low)) + 1
    return int(math.floor((feature.high - feature.low) / feature.step + 1e-9)) + 1


def _number(feature: Feature, lit: Literal):
    value = lit.value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise NotABox(f"{feature.kind} feature {feature.name!r} compared with {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise NotABox(f"feature {feature.name!r} compared with {value!r}")
    return value


# ---------------------------------------------------------------------------------------------
# the universe: atoms of every feature, and the algebra of boxes


class Universe:
    """The atoms of every feature of ``schema`` for the literals ``literals`` (see the module
    docstring), and exact set operations and measures on regions over them.

    Regions are only meaningful within the universe that made them; a condition whose literals
    were not all given at construction raises :class:`NotABox`.
    """

    def __init__(self, schema: FeatureSchema, literals: Iterable[Literal] = ()) -> None:
        self.schema = schema
        by_feature: dict[str, list[Literal]] = {name: [] for name in schema.names}
        for lit in literals:
            schema.feature(lit.feature)  # RuleError with a suggestion for unknown names
            by_feature[lit.feature].append(lit)
        self.atoms = tuple(_Atoms(f, by_feature[f.name]) for f in schema.features)
        self.index = {f.name: i for i, f in enumerate(schema.features)}
        self.full_box: Box = tuple(a.full for a in self.atoms)

    # -- building --------------------------------------------------------------------
    def full(self) -> Region:
        """The whole state space."""
        return [self.full_box]

    def literal(self, lit: Literal) -> Region:
        """The region where ``lit`` holds."""
        i = self.index[lit.feature]
        mask = self.atoms[i].literal_mask(lit)
        if not mask:
            return []
        box = list(self.full_box)
        box[i] = mask
        return [tuple(box)]

    def region(self, condition: Condition) -> Region:
        """The region where ``condition`` holds (exact; :class:`NotABox` for unknown nodes)."""
        if isinstance(condition, Constant):
            return self.full() if condition.value else []
        if isinstance(condition, BoolFeature):
            return self.literal(Literal(condition.name, "==", True))
        if isinstance(condition, Comparison):
            box = list(self.full_box)
            for lit in condition.links():
                i = self.index[lit.feature]
                box[i] &= self.atoms[i].literal_mask(lit)
                if not box[i]:
                    return []
            return [tuple(box)]
        if isinstance(condition, Membership):
            i = self.index[condition.name]
            mask = 0
            for value in condition.values:
                mask |= self.atoms[i].literal_mask(Literal(condition.name, "==", value))
            if not mask:
                return []
            box = list(self.full_box)
            box[i] = mask
            return [tuple(box)]
        if isinstance(condition, Not):
            return self.difference(self.full(), self.region(condition.operand))
        if isinstance(condition, And):
            out = self.region(condition.operands[0])
            for operand in condition.operands[1:]:
                if not out:
                    break
                out = self.intersect(out, self.region(operand))
            return out
        if isinstance(condition, Or):
            out: Region = []
            for operand in condition.operands:
                out = self.union(out, self.region(operand))
            return out
        raise NotABox(f"condition {type(condition).__name__} ({_text(condition)}) is not made "
                      "of the rule language's literals")

    def box(self, masks: Mapping[str, int]) -> Box:
        """A box from per-feature masks (features not named are unconstrained)."""
        box = list(self.full_box)
        for name, mask in masks.items():
            box[self.index[name]] = mask
        return tuple(box)

    # -- algebra ---------------------------------------------------------------------
    def _constrained(self, box: Box) -> list[int]:
        full = self.full_box
        return [i for i, m in enumerate(box) if m != full[i]]

    def intersect(self, a: Region, b: Region) -> Region:
        """``a ∩ b`` (disjoint boxes stay disjoint)."""
        out = []
        for other in b:
            idx = self._constrained(other)
            for box in a:
                cut = list(box)
                for i in idx:
                    cut[i] &= other[i]
                    if not cut[i]:
                        break
                else:
                    out.append(tuple(cut))
        return out

    def difference(self, a: Region, b: Region) -> Region:
        """``a \\ b``."""
        for other in b:
            idx = self._constrained(other)
            if not idx:
                return []
            pieces = []
            for box in a:
                if any(not (box[i] & other[i]) for i in idx):
                    pieces.append(box)
                    continue
                cur = list(box)
                for i in idx:
                    outside = cur[i] & ~other[i]
                    if outside:
                        piece = cur.copy()
                        piece[i] = outside
                        pieces.append(tuple(piece))
                        cur[i] &= other[i]
            a = pieces
            if not a:
                break
        return a

    def union(self, a: Region, b: Region) -> Region:
        """``a ∪ b`` as disjoint boxes."""
        return a + self.difference(b, a)

    def overlaps(self, a: Region, b: Region) -> bool:
        """Whether ``a ∩ b`` is non-empty (stops at the first common box)."""
        for other in b:
            idx = self._constrained(other)
            for box in a:
                if all(box[i] & other[i] for i in idx):
                    return True
        return False

    def coalesce(self, region: Region) -> Region:
        """The same region in fewer boxes: boxes that differ in one feature only are merged."""
        if len(region) < 2:
            return list(region)
        boxes = list(region)
        changed = True
        while changed and len(boxes) > 1:
            changed = False
            for i in range(len(self.atoms)):
                groups: dict[tuple, int] = {}
                order: list[tuple] = []
                for box in boxes:
                    key = box[:i] + box[i + 1:]
                    if key in groups:
                        groups[key] |= box[i]
                        changed = True
                    else:
                        groups[key] = box[i]
                        order.append(key)
                if len(order) < len(boxes):
                    boxes = [key[:i] + (groups[key],) + key[i:] for key in order]
        return boxes

    # -- measure and text ------------------------------------------------------------
    def box_measure(self, box: Box) -> float:
        share = 1.0
        for atoms, mask in zip(self.atoms, box):
            if mask != atoms.full:
                share *= atoms.weight(mask)
        return share

    def measure(self, region: Region) -> float:
        """The region's share of the state space (uniform over each feature's range)."""
        return math.fsum(self.box_measure(box) for box in region)

    def box_text(self, box: Box) -> str:
        """A box as a rule-language condition (``true`` for the whole space)."""
        parts = [atoms.text(mask) for atoms, mask in zip(self.atoms, box) if mask != atoms.full]
        return " and ".join(parts) if parts else "true"

    def text(self, region: Region) -> str:
        """A region as a rule-language condition (``false`` when empty)."""
        if not region:
            return "false"
        texts = [self.box_text(box) for box in region]
        if len(texts) == 1:
            return texts[0]
        return " or ".join(f"({t})" if " and " in t else t for t in texts)

    def example(self, box: Box) -> dict:
        """One state inside ``box``, in feature order."""
        return {atoms.feature.name: atoms.example(mask) for atoms, mask in zip(self.atoms, box)}

    def pieces(self, name: str, mask: int) -> list[Piece]:
        """The maximal runs of atoms of feature ``name`` in ``mask``."""
        return self.atoms[self.index[name]].pieces(mask)


def _text(condition: Condition) -> str:
    try:
        return condition.text()
    except Exception:  # a foreign node may not implement text(); the name is enough then
        return "?"


# ---------------------------------------------------------------------------------------------
# knowledge bases


def kb_literals(kb) -> Iterator[Literal]:
    """Every literal of every rule condition of ``kb``."""
    for rule in kb.rules:
        yield from rule.condition.literals()


class _Earlier(Sequence):
    """The first ``n`` names of a block's shared list (a rule's earlier siblings), a tuple-like
    view: storing a tuple per rule would cost quadratic time and memory in a long block."""

    __slots__ = ("_names", "_n")

    def __init__(self, names: list[str], n: int) -> None:
        self._names = names
        self._n = n

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return tuple(self)[i]
        if not -self._n <= i < self._n:
            raise IndexError(i)
        return self._names[i % self._n]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names[:self._n]) if self._n < 64 else (
            self._names[k] for k in range(self._n))

    def __eq__(self, other) -> bool:
        if isinstance(other, (tuple, _Earlier)):
            return tuple(self) == tuple(other)
        return NotImplemented

    __hash__ = None

    def __repr__(self) -> str:
        return repr(tuple(self))


@dataclass(frozen=True)
class RuleRegion:
    """Where one rule stands in the state space.

    ``condition``: where its condition holds; ``within_parent``: that, within the region where
    its parent is reached (``parent_reach``); ``reach``: where it is reached (fires), i.e.
    ``within_parent`` less its earlier siblings' conditions; ``concludes``: where it has the last
    word, i.e. ``reach`` less its exceptions' conditions. ``earlier`` names its earlier
    siblings (a read-only sequence), ``depth`` is 1 for a top-level rule.
    """

    name: str
    action: str | None
    parent: str | None
    depth: int
    earlier: Sequence[str]
    condition: Region
    parent_reach: Region
    within_parent: Region
    reach: Region
    concludes: Region


@dataclass(frozen=True)
class TreeRegions:
    """The regions of every rule of a knowledge base (``rules``, in source order) and of the
    root (``root``: where no rule fires), over ``universe``, within ``space``."""

    universe: Universe
    space: Region
    rules: Mapping[str, RuleRegion]
    root: Region


def analyse(kb, universe: Universe, space: Region | None = None) -> TreeRegions:
    """Compute every rule's regions (see :class:`RuleRegion`) within ``space`` (default: all).

    Raises :class:`NotABox` when a rule's condition has no box decomposition.
    """
    space = universe.full() if space is None else space
    out: dict[str, RuleRegion] = {}

    def block(rules: Sequence, parent, parent_reach: Region, depth: int) -> Region:
        remaining = parent_reach
        earlier: list[str] = []
        for rule in rules:
            condition = universe.region(rule.condition)
            within = universe.intersect(parent_reach, condition) if parent_reach else []
            reach = universe.intersect(remaining, condition) if remaining else []
            if reach and len(reach) > _COALESCE_AT:
                reach = universe.coalesce(reach)
            concludes = block(rule.children, rule, reach, depth + 1) if rule.children else reach
            out[rule.name] = RuleRegion(rule.name, rule.action, parent.name if parent else None,
                                        depth, _Earlier(earlier, len(earlier)), condition,
                                        parent_reach, within,
                                        reach, concludes)
            earlier.append(rule.name)
            if remaining and reach:
                remaining = universe.difference(remaining, condition)
                if len(remaining) > _COALESCE_AT:
                    remaining = universe.coalesce(remaining)
        return remaining

    root = block(kb.top_rules, None, space, 1)
    ordered = {rule.name: out[rule.name] for rule in kb.rules}
    return TreeRegions(universe, space, ordered, root)


def partition(universe: Universe, rules: Sequence, start: Region, fallback: str | None
              ) -> list[tuple[Region, str | None]]:
    """Who concludes what on ``start`` when inference enters the block ``rules`` there with
    ``fallback`` as the last conclusion: ``(region, action)`` pairs, disjoint, covering
    ``start``."""
    out: list[tuple[Region, str | None]] = []
    remaining = start
    for rule in rules:
        if not remaining:
            break
        condition = universe.region(rule.condition)
        fired = universe.intersect(remaining, condition)
        if fired:
            out.extend(partition(universe, rule.children, fired, rule.action))
            remaining = universe.difference(remaining, condition)
            if len(remaining) > _COALESCE_AT:
                remaining = universe.coalesce(remaining)
    if remaining:
        out.append((remaining, fallback))
    return out
