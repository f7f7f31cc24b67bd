"""Test your rule files: hypothesis strategies of states, coverage and verification reports.

This is the only module of :mod:`rdr_advice` that imports hypothesis; ``import rdr_advice``
does not import it.

Strategies (for ``@given``)
    :func:`states` draws valid states (feature dicts that ``schema.check`` accepts) of a
    schema, optionally with some features fixed, narrowed to a sub-range or to a few values;
    :func:`states_where` draws states that reach a given rule (the rule fires for them);
    :func:`states_satisfying` draws states where a condition holds. The last two draw inside
    the exact region (see :mod:`rdr_advice.regions`), boundaries and single points included,
    so no draw is filtered away.

Coverage
    :func:`coverage` gives the share of the state space where each rule concludes, where the
    knowledge base gives some advice, and per action. The state space is uniform over each
    feature's range (a continuous float by length, an int, a stepped float, a bool and an enum
    by counting their values), features independent. ``method="exact"`` computes the shares
    from the conditions as unions of disjoint boxes (every condition of the rule language is
    one); ``method="sample"`` estimates them from uniformly drawn states and reports the
    standard errors.

Verification
    :func:`verify` finds unreachable rules (no state reaches them), rules shadowed by earlier
    siblings, redundant rules (removing them changes no state's advice) and gaps (regions where
    no rule gives advice), each decided exactly over the boxes. ``rdr-advice check`` prints the
    unreachable and shadowed rules as warnings, ``rdr-advice coverage`` prints everything.

>>> import rdr_advice
>>> from rdr_advice.testing import coverage, verify
>>> kb = rdr_advice.loads('''
... features { x: float in [0.0, 1.0]  b: bool }
... actions { left, right }
... rule low: if x < 0.25 then left
...   except { rule never: if x > 0.5 then right }
... rule high: if x >= 0.75 and b then right
... ''')
>>> cov = coverage(kb)
>>> cov.total, cov.per_action["left"], cov.per_action["right"]
(0.375, 0.25, 0.125)
>>> [f.rule for f in verify(kb).unreachable]
['never']
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from hypothesis import strategies as st

from .conditions import Condition, Literal
from .errors import ConfigError, RuleError, suggestion
from .language import RuleWarning, parse_condition
from .rdr import KnowledgeBase
from .regions import NotABox, Region, TreeRegions, Universe, analyse, kb_literals, partition
from .schema import FeatureSchema

__all__ = [
    "states",
    "states_where",
    "states_satisfying",
    "coverage",
    "coverage_of",
    "verify",
    "uniform_columns",
    "Coverage",
    "StandardErrors",
    "Verification",
    "Finding",
    "Gap",
]

METHODS = ("exact", "sample")


# ---------------------------------------------------------------------------------------------
# strategies


def states(schema: FeatureSchema | KnowledgeBase, /, **features) -> st.SearchStrategy[dict]:
    """A strategy of valid states of ``schema`` (a :class:`FeatureSchema`, or a knowledge base
    for its schema): dicts from every feature name, in schema order, to a value within the
    feature's range, on its step grid, or among its enum values.

    Keyword arguments restrict features by name:

    * a value fixes the feature (``front_close=True``, ``mode="park"``, ``speed=2.5``);
    * a ``(low, high)`` tuple narrows a numeric feature to that closed sub-range;
    * a ``list``, ``set`` or ``frozenset`` of values draws only those.

    Raises :class:`ConfigError` for an unknown feature (with a suggestion), a value outside the
    feature's range or enum, or a restriction that leaves no value.
    """
    schema = _schema_of(schema)
    literals, groups = _restrictions(schema, features)
    universe = Universe(schema, literals)
    return _region_strategy(universe, [_restriction_box(universe, groups)])


def states_where(kb: KnowledgeBase, rule: str, /, **features) -> st.SearchStrategy[dict]:
    """A strategy of valid states that reach rule ``rule`` of ``kb``: the rule fires for each
    (``rule in kb.classify(state).path``), whether it or one of its exceptions concludes.

    States are drawn inside the rule's exact region (its effective condition within the
    schema), so every draw counts. Keyword arguments restrict features as in :func:`states`.
    Raises :class:`RuleError` at the rule's position when no state reaches it, and
    :class:`ConfigError` when the restrictions exclude every state that does.
    """
    kb = _kb_of(kb)
    target = kb.rule(rule)
    literals, groups = _restrictions(kb.schema, features)
    universe = Universe(kb.schema, [*kb_literals(kb), *literals])
    reach = analyse(kb, universe).rules[target.name].reach
    if not reach:
        raise RuleError(f"rule {target.name!r} is unreachable: no state reaches it, so "
                        "states_where has nothing to draw", path=kb.path, line=target.line,
                        column=target.column)
    region = universe.intersect(reach, [_restriction_box(universe, groups)])
    if not region:
        raise ConfigError(f"no state that reaches rule {target.name!r} satisfies the "
                          f"restrictions {features!r}")
    return _region_strategy(universe, universe.coalesce(region))


def states_satisfying(schema: FeatureSchema | KnowledgeBase, condition: str | Condition, /,
                      **features) -> st.SearchStrategy[dict]:
    """A strategy of valid states of ``schema`` where ``condition`` (rule-language text such as
    ``"front_close and speed > 2"``, or a :class:`Condition`) holds, drawn inside its exact
    region. Keyword arguments restrict features as in :func:`states`. Raises
    :class:`RuleError` for a condition that does not parse, and :class:`ConfigError` when no
    state satisfies it (and the restrictions).
    """
    schema = _schema_of(schema)
    cond = _condition(schema, condition)
    literals, groups = _restrictions(schema, features)
    universe = Universe(schema, [*cond.literals(), *literals])
    region = universe.intersect(universe.region(cond), [_restriction_box(universe, groups)])
    if not region:
        raise ConfigError(f"no state satisfies '{cond.text()}'"
                          + (f" with the restrictions {features!r}" if features else ""))
    return _region_strategy(universe, universe.coalesce(region))


def _schema_of(schema) -> FeatureSchema:
    if isinstance(schema, KnowledgeBase):
        return schema.schema
    if isinstance(schema, FeatureSchema):
        return schema
    raise ConfigError(f"expected a FeatureSchema or a KnowledgeBase, got {type(schema).__name__}")


def _kb_of(kb) -> KnowledgeBase:
    if not isinstance(kb, KnowledgeBase):
        raise ConfigError(f"expected a KnowledgeBase, got {type(kb).__name__}")
    return kb


def _condition(schema: FeatureSchema, condition) -> Condition:
    if isinstance(condition, Condition):
        return condition
    if isinstance(condition, str):
        return parse_condition(condition, schema)
    raise ConfigError(f"a condition is rule-language text or a Condition, got "
                      f"{type(condition).__name__}")


def _restrictions(schema: FeatureSchema, features: Mapping
                  ) -> tuple[list[Literal], dict[str, tuple[str, list[Literal]]]]:
    """The literals of the keyword restrictions, and per feature how they combine
    (``"all"``: a range, ``"any"``: a set of values)."""
    literals: list[Literal] = []
    groups: dict[str, tuple[str, list[Literal]]] = {}
    for name, spec in features.items():
        if name not in schema:
            hint, extra = suggestion(name, schema.names)
            raise ConfigError(f"cannot restrict unknown feature {name!r}{extra}")
        feat = schema.feature(name)
        if isinstance(spec, tuple):
            if feat.kind not in ("float", "int") or len(spec) != 2:
                raise ConfigError(f"feature {name!r}: a (low, high) range needs a numeric "
                                  f"feature and two numbers, got {spec!r} for a {feat.kind}")
            low, high = (_checked(feat, v) for v in spec)
            if low > high:
                raise ConfigError(f"feature {name!r}: range ({low}, {high}) is empty")
            group = ("all", [Literal(name, ">=", low), Literal(name, "<=", high)])
        elif isinstance(spec, (list, set, frozenset)):
            if not spec:
                raise ConfigError(f"feature {name!r}: an empty set of values leaves no state")
            values = sorted({_checked(feat, v) for v in spec}, key=repr)
            group = ("any", [Literal(name, "==", v) for v in values])
        else:
            group = ("any", [Literal(name, "==", _checked(feat, spec))])
        groups[name] = group
        literals.extend(group[1])
    return literals, groups


def _checked(feat, value):
    try:
        return feat.check_value(value)
    except RuleError as err:
        raise ConfigError(f"restriction of feature {feat.name!r}: {err.message}") from None


def _restriction_box(universe: Universe, groups: Mapping) -> tuple:
    masks = {}
    for name, (how, lits) in groups.items():
        atoms = universe.atoms[universe.index[name]]
        mask = atoms.full if how == "all" else 0
        for lit in lits:
            if how == "all":
                mask &= atoms.literal_mask(lit)
            else:
                mask |= atoms.literal_mask(lit)
        if not mask:
            raise ConfigError(f"the restriction of feature {name!r} leaves no value")
        masks[name] = mask
    return universe.box(masks)


def _region_strategy(universe: Universe, region: Region) -> st.SearchStrategy[dict]:
    boxes = [_box_strategy(universe, box) for box in region]
    boxes = [b for b in boxes if b is not None]
    if not boxes:
        raise ConfigError("the region holds no drawable state")
    return boxes[0] if len(boxes) == 1 else st.one_of(boxes)


def _box_strategy(universe: Universe, box) -> st.SearchStrategy[dict] | None:
    parts = []
    for atoms, mask in zip(universe.atoms, box):
        strategy = _feature_strategy(atoms, mask)
        if strategy is None:
            return None
        parts.append(strategy)
    names = universe.schema.names
    return st.tuples(*parts).map(lambda values: dict(zip(names, values)))


def _feature_strategy(atoms, mask: int) -> st.SearchStrategy | None:
    options = []
    for piece in atoms.pieces(mask):
        if atoms.mode == "values":
            options.extend(piece.values)
            continue
        if atoms.mode == "grid":
            first = _grid_index(atoms, piece.low)
            last = _grid_index(atoms, piece.high)
            options.append(st.integers(first, last).map(atoms.value))
            continue
        if piece.is_point:
            options.append(st.just(float(piece.low)))
            continue
        low, high = float(piece.low), float(piece.high)
        if not piece.low_closed and not piece.high_closed and math.nextafter(low, high) >= high:
            continue  # no float lies strictly between two adjacent floats
        options.append(st.floats(low, high, exclude_min=not piece.low_closed,
                                 exclude_max=not piece.high_closed, allow_nan=False,
                                 allow_infinity=False))
    if atoms.mode == "values":
        return st.sampled_from(options) if options else None
    if not options:
        return None
    return options[0] if len(options) == 1 else st.one_of(options)


def _grid_index(atoms, value) -> int:
    feat = atoms.feature
    if feat.kind == "int":
        return int(value) - int(math.ceil(feat.low))
    return int(round((value - feat.low) / feat.step))


# ---------------------------------------------------------------------------------------------
# coverage


@dataclass(frozen=True)
class StandardErrors:
    """Standard errors of sampled shares (``sqrt(p * (1 - p) / n)`` for ``n`` states)."""

    total: float
    uncovered: float
    root: float
    per_action: Mapping[str, float]
    per_rule: Mapping[str, float]

    def to_dict(self) -> dict:
        return {"total": self.total, "uncovered": self.uncovered, "root": self.root,
                "per_action": dict(self.per_action), "per_rule": dict(self.per_rule)}


@dataclass(frozen=True)
class Coverage:
    """Where a knowledge base gives advice: shares of the state space, in ``[0, 1]``.

    ``total``: the share with some advice; ``uncovered``: the share with none (``1 - total``:
    where a stop rule concludes, or the root with no default); ``per_action``: the share
    advised each action (every action of the schema, in order; they sum to ``total``);
    ``per_rule``: the share where each rule concludes (every rule, in source order; with
    ``root`` they sum to 1); ``root``: the share where no rule fires. ``method`` is
    ``"exact"`` or ``"sample"``; for sampling, ``samples`` states were drawn with ``seed`` and
    ``standard_errors`` holds the errors. ``within`` is the condition the shares are relative
    to (``None``: the whole state space). ``method="states"`` (:func:`coverage_of`): the
    shares are those of ``samples`` given states (the states an agent visited), weighted
    when weights were given; no standard errors.
    """

    method: str
    total: float
    uncovered: float
    per_action: Mapping[str, float]
    per_rule: Mapping[str, float]
    root: float
    samples: int | None = None
    seed: int | None = None
    standard_errors: StandardErrors | None = None
    within: str | None = None

    @property
    def exact(self) -> bool:
        return self.method == "exact"

    def to_dict(self) -> dict:
        """A JSON-ready dict of every field."""
        return {
            "method": self.method,
            "total": self.total,
            "uncovered": self.uncovered,
            "per_action": dict(self.per_action),
            "per_rule": dict(self.per_rule),
            "root": self.root,
            "samples": self.samples,
            "seed": self.seed,
            "standard_errors": self.standard_errors.to_dict() if self.standard_errors else None,
            "within": self.within,
        }


def coverage(kb: KnowledgeBase, *, method: str = "exact", samples: int = 100_000, seed: int = 0,
             within: str | Condition | None = None) -> Coverage:
    """The coverage of ``kb`` (see :class:`Coverage` and the module docstring).

    ``method="exact"`` computes the shares from the conditions (no sampling); it falls back to
    sampling only when a condition has no box decomposition (a condition node made in code
    that is not one of the rule language's), and the result's ``method`` then says
    ``"sample"``. ``method="sample"`` draws ``samples`` uniform states from one generator
    seeded with ``seed`` and classifies them with ``kb.classify_batch``. ``within`` (a
    condition, text or :class:`Condition`) makes every share relative to the states where it
    holds. Raises :class:`ConfigError` for a bad method or sample count, or a ``within``
    region of zero measure (or, sampling, one that no drawn state falls in).
    """
    kb = _kb_of(kb)
    if method not in METHODS:
        raise ConfigError(f"unknown coverage method {method!r}; expected one of "
                          f"{', '.join(METHODS)}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"samples must be a positive integer, got {samples!r}")
    cond = _condition(kb.schema, within) if within is not None else None
    if method == "exact":
        try:
            return _exact_coverage(kb, cond)
        except NotABox:
            pass
    return _sampled_coverage(kb, cond, samples, seed)


def coverage_of(kb: KnowledgeBase, states, *, weights=None) -> Coverage:
    """The coverage of ``kb`` over given states, such as those an agent visited: the share of
    them where each rule concludes, that each action is advised, with some advice and with
    none (a :class:`Coverage` with ``method="states"`` and ``samples`` the number of states).

    ``states``: cases (mappings of feature values: a log's rows,
    :attr:`~rdr_advice.visited.VisitedStates.states`), or columns (feature name -> 1-D array,
    as for ``kb.classify_batch``). ``weights``: one non-negative weight per state (``None``:
    each counts once). They are classified in one batch by the knowledge base's executor
    (``kb.conclude_batch``, which ``kb.classify_batch`` maps to actions). Raises
    :class:`ConfigError` for no states or bad weights, :class:`RuleError` for a state that
    lacks a feature the rules read or holds a value of the wrong type.
    """
    kb = _kb_of(kb)
    schema = kb.schema
    columns, n = _state_columns(kb, states)
    w = _state_weights(weights, n)
    if kb.features_read:
        concluding = np.asarray(kb.conclude_batch(columns), dtype=np.int64)
    else:  # the rules read no feature: every state concludes alike
        rule = kb.classify({}).rule
        at = -1 if rule is None else [r.name for r in kb.rules].index(rule)
        concluding = np.full(n, at, dtype=np.int64)
    rules = kb.rules
    # the action of each position (the last entry is the root's, for position -1)
    action_of = np.array([schema.action_index(r.action) if r.action is not None else -1
                          for r in rules]
                         + [schema.action_index(kb.default) if kb.default is not None else -1],
                         dtype=np.int64)
    actions = action_of[concluding]
    scale = float(n) if w is None else float(w.sum())
    rule_counts = np.bincount(concluding + 1, weights=w, minlength=len(rules) + 1) / scale
    action_counts = np.bincount(actions + 1, weights=w, minlength=len(schema.actions) + 1) / scale
    uncovered = _clip(float(action_counts[0]))
    return Coverage("states", _clip(1.0 - uncovered), uncovered,
                    MappingProxyType({a: float(action_counts[i + 1])
                                      for i, a in enumerate(schema.actions)}),
                    MappingProxyType({r.name: float(rule_counts[i + 1])
                                      for i, r in enumerate(rules)}),
                    float(rule_counts[0]), samples=n)


def _state_columns(kb: KnowledgeBase, states) -> tuple[dict, int]:
    """``(columns of the features the rules read, row count)`` of ``coverage_of``'s states."""
    names = kb.features_read
    if isinstance(states, Mapping):
        columns = {k: np.asarray(v) for k, v in states.items()}
        sizes = {k: v.shape[0] if v.ndim == 1 else -1 for k, v in columns.items()}
        if not sizes:
            raise ConfigError("no states to measure coverage over (the columns are empty)")
        if len(set(sizes.values())) != 1 or -1 in sizes.values():
            raise ConfigError(f"state columns must be 1-D arrays of one length, got lengths "
                              f"{sizes}")
        n = next(iter(sizes.values()))
    else:
        if isinstance(states, (str, bytes)):
            raise ConfigError(f"states are cases (mappings of feature values) or columns, got "
                              f"{type(states).__name__}")
        cases = list(states)
        n = len(cases)
        columns = {}
        for i, case in enumerate(cases):
            if not isinstance(case, Mapping):
                raise ConfigError(f"state {i} is not a mapping of feature values, got "
                                  f"{type(case).__name__}")
        for name in names:
            try:
                columns[name] = np.array([case[name] for case in cases])
            except KeyError:
                i = next(i for i, case in enumerate(cases) if name not in case)
                raise RuleError(f"state {i} lacks feature {name!r}, which rule conditions "
                                "read") from None
    if n == 0:
        raise ConfigError("no states to measure coverage over")
    return columns, n


def _state_weights(weights, n: int):
    if weights is None:
        return None
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n,):
        raise ConfigError(f"weights must hold one number per state ({n}), got shape {w.shape}")
    if not np.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
        raise ConfigError("weights must be finite, non-negative and not all zero")
    return w


def _exact_coverage(kb: KnowledgeBase, within: Condition | None) -> Coverage:
    literals = [*kb_literals(kb), *(within.literals() if within is not None else ())]
    universe = Universe(kb.schema, literals)
    space = universe.region(within) if within is not None else universe.full()
    scale = universe.measure(space)
    if scale <= 0:
        raise ConfigError(f"within '{within.text()}' has zero measure: no share is defined "
                          "relative to it")
    tree = analyse(kb, universe, space)
    per_rule = {name: _clip(universe.measure(r.concludes) / scale) for name, r in tree.rules.items()}
    root = _clip(universe.measure(tree.root) / scale)
    per_action = {a: 0.0 for a in kb.schema.actions}
    for name, share in per_rule.items():
        action = tree.rules[name].action
        if action is not None:
            per_action[action] += share
    if kb.default is not None:
        per_action[kb.default] += root
    per_action = {a: _clip(v) for a, v in per_action.items()}
    none_share = math.fsum([root if kb.default is None else 0.0]
                           + [s for n, s in per_rule.items() if tree.rules[n].action is None])
    uncovered = _clip(none_share)
    return Coverage("exact", _clip(1.0 - uncovered), uncovered, MappingProxyType(per_action),
                    MappingProxyType(per_rule), root,
                    within=within.text() if within is not None else None)


def _clip(x: float) -> float:
    """``x`` clipped to ``[0, 1]``, float dust at either end snapped to the end (shares are
    sums of products of ratios, and differences of those)."""
    return 0.0 if x <= 1e-15 else 1.0 if x >= 1.0 - 1e-15 else x


def _sampled_coverage(kb: KnowledgeBase, within: Condition | None, samples: int,
                      seed: int) -> Coverage:
    rng = np.random.default_rng(seed)
    columns = uniform_columns(kb.schema, samples, rng)
    encoded, rows = kb.schema.encode_columns(columns)
    if within is not None:
        keep = np.flatnonzero(within.mask(encoded, rows))
        if keep.size == 0:
            raise ConfigError(f"no sampled state satisfies within '{within.text()}'")
        encoded = {k: v[keep] for k, v in encoded.items()}
        rows = keep.size
    rules = kb.rules
    concluding = kb.compiled.conclude_encoded(encoded, rows)
    actions = kb.compiled.actions[concluding]
    n = float(rows)
    rule_counts = np.bincount(concluding + 1, minlength=len(rules) + 1)
    action_counts = np.bincount(actions + 1, minlength=len(kb.schema.actions) + 1)
    per_rule = {r.name: rule_counts[i + 1] / n for i, r in enumerate(rules)}
    root = rule_counts[0] / n
    per_action = {a: action_counts[i + 1] / n for i, a in enumerate(kb.schema.actions)}
    uncovered = action_counts[0] / n
    total = 1.0 - uncovered

    def se(p: float) -> float:
        return math.sqrt(p * (1.0 - p) / n)

    errors = StandardErrors(se(total), se(uncovered), se(root),
                            MappingProxyType({a: se(p) for a, p in per_action.items()}),
                            MappingProxyType({k: se(p) for k, p in per_rule.items()}))
    return Coverage("sample", float(total), float(uncovered),
                    MappingProxyType({a: float(p) for a, p in per_action.items()}),
                    MappingProxyType({k: float(p) for k, p in per_rule.items()}), float(root),
                    samples=rows, seed=seed, standard_errors=errors,
                    within=within.text() if within is not None else None)


def uniform_columns(schema: FeatureSchema, n: int, rng: np.random.Generator) -> dict:
    """``n`` states drawn uniformly (the measure of :func:`coverage`) as ``classify_batch``
    columns: floats uniform in their range, discrete features uniform over their values."""
    columns = {}
    for feat in schema.features:
        if feat.kind == "bool":
            columns[feat.name] = rng.integers(0, 2, n).astype(bool)
        elif feat.kind == "enum":
            columns[feat.name] = np.asarray(feat.values)[rng.integers(0, len(feat.values), n)]
        elif feat.kind == "float" and feat.step is None:
            columns[feat.name] = rng.uniform(feat.low, feat.high, n)
        else:
            low = math.ceil(feat.low) if feat.kind == "int" else feat.low
            size = (int(math.floor(feat.high)) - int(low) + 1 if feat.kind == "int"
                    else int(math.floor((feat.high - feat.low) / feat.step + 1e-9)) + 1)
            if size <= 0:
                raise ConfigError(f"feature {feat.name!r} ({feat.describe()}) has no values")
            k = rng.integers(0, size, n)
            columns[feat.name] = (int(low) + k if feat.kind == "int"
                                  else np.round(feat.low + k * feat.step, 12))
    return columns


# ---------------------------------------------------------------------------------------------
# verification


@dataclass(frozen=True)
class Finding:
    """One verification finding about rule ``rule``, at ``path:line:column`` of its file.

    ``kind`` is ``"unreachable"``, ``"shadowed"`` or ``"redundant"``; ``related`` names the
    rules the finding is about besides ``rule`` (the shadowing siblings: the earlier siblings
    that fire on part of its condition's region; the unreachable parent; the parent whose
    region the condition misses); ``message`` says it in words.
    """

    kind: str
    rule: str
    message: str
    path: str
    line: int
    column: int
    related: tuple[str, ...] = ()

    def warning(self) -> RuleWarning:
        """The finding as a :class:`RuleWarning` (``PATH:LINE:COL: warning: MESSAGE``)."""
        return RuleWarning(self.message, self.path, self.line, self.column)

    def __str__(self) -> str:
        return str(self.warning())

    def to_dict(self) -> dict:
        return {"kind": self.kind, "rule": self.rule, "message": self.message,
                "path": self.path, "line": self.line, "column": self.column,
                "related": list(self.related)}


@dataclass(frozen=True)
class Gap:
    """A region where no rule fires and the root gives no advice: ``condition`` in the rule
    language (``parse_condition`` reads it back), its ``share`` of the state space, and one
    ``example`` state inside it."""

    condition: str
    share: float
    example: Mapping = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"condition": self.condition, "share": self.share, "example": dict(self.example)}


@dataclass(frozen=True)
class Verification:
    """The verification report of a knowledge base (see :func:`verify`).

    ``unreachable``: every rule that no state reaches, whatever the reason (shadowed rules
    included, and the exceptions of an unreachable rule); ``shadowed``: the unreachable rules
    whose condition does hold somewhere under their parent, but only where earlier siblings
    hold first; ``redundant``: the reachable rules whose removal (with their exceptions)
    changes no state's advice; ``gaps``: the largest regions with no advice from any rule
    (at most ``max_gaps`` of :func:`verify`), and ``gap_share`` the share of all of them.
    """

    unreachable: tuple[Finding, ...]
    shadowed: tuple[Finding, ...]
    redundant: tuple[Finding, ...]
    gaps: tuple[Gap, ...]
    gap_share: float

    @property
    def ok(self) -> bool:
        """No unreachable, shadowed or redundant rule (gaps are allowed)."""
        return not (self.unreachable or self.redundant)

    def warnings(self, *, redundant: bool = False) -> list[RuleWarning]:
        """One warning per unreachable rule (the shadowing message for shadowed ones), in
        source order; with ``redundant``, one per redundant rule too."""
        shadowed = {f.rule: f for f in self.shadowed}
        chosen = [shadowed.get(f.rule, f) for f in self.unreachable]
        if redundant:
            chosen += list(self.redundant)
        chosen.sort(key=lambda f: (f.line, f.column))
        return [f.warning() for f in chosen]

    def to_dict(self) -> dict:
        return {
            "unreachable": [f.to_dict() for f in self.unreachable],
            "shadowed": [f.to_dict() for f in self.shadowed],
            "redundant": [f.to_dict() for f in self.redundant],
            "gaps": [g.to_dict() for g in self.gaps],
            "gap_share": self.gap_share,
        }


def verify(kb: KnowledgeBase, *, max_gaps: int = 5) -> Verification:
    """Verify ``kb`` exactly over the boxes of its conditions (see :class:`Verification`).

    A rule is *unreachable* when its effective condition holds for no state: its condition is
    empty, misses its parent's region, or is covered there by earlier siblings (then it is also
    *shadowed*), or its parent is unreachable. A reachable rule is *redundant* when removing it
    and its exceptions gives every state the same advice as before. Gaps are the ``max_gaps``
    largest boxes (after merging) of the region where the root concludes with no default
    advice; regions of stop rules (``then none``) are deliberate and are not gaps. Raises
    :class:`ConfigError` for a condition with no box decomposition.
    """
    kb = _kb_of(kb)
    if isinstance(max_gaps, bool) or not isinstance(max_gaps, int) or max_gaps < 0:
        raise ConfigError(f"max_gaps must be a non-negative integer, got {max_gaps!r}")
    universe = Universe(kb.schema, kb_literals(kb))
    try:
        tree = analyse(kb, universe)
    except NotABox as err:
        raise ConfigError(f"cannot verify exactly: {err}") from None
    path = kb.path or "<string>"
    unreachable, shadowed, redundant = [], [], []
    for rule in kb.rules:
        regions = tree.rules[rule.name]
        where = dict(path=path, line=rule.line, column=rule.column)
        if not regions.reach:
            finding, shadow = _why_unreachable(kb, tree, rule, where)
            unreachable.append(finding)
            if shadow is not None:
                shadowed.append(shadow)
        elif _is_redundant(kb, tree, rule):
            redundant.append(Finding(
                "redundant", rule.name, f"rule {rule.name!r} is redundant: removing it (and its "
                "exceptions) changes no state's advice", **where))
    gaps: list[Gap] = []
    gap_share = 0.0
    if kb.default is None and tree.root:
        gap_share = _clip(universe.measure(tree.root))
        boxes = sorted(universe.coalesce(tree.root), key=lambda b: -universe.box_measure(b))
        gaps = [Gap(universe.box_text(b), _clip(universe.box_measure(b)),
                    MappingProxyType(universe.example(b))) for b in boxes[:max_gaps]]
    return Verification(tuple(unreachable), tuple(shadowed), tuple(redundant), tuple(gaps),
                        gap_share)


def _why_unreachable(kb, tree: TreeRegions, rule, where) -> tuple[Finding, Finding | None]:
    regions = tree.rules[rule.name]
    name, text, parent = rule.name, rule.condition.text(), regions.parent
    under = f"its parent {parent!r}" if parent else "the top level"
    if not regions.condition:
        return Finding("unreachable", name, f"rule {name!r} is unreachable: its condition "
                       f"'{text}' holds for no state", **where), None
    if not regions.parent_reach:
        return Finding("unreachable", name, f"rule {name!r} is unreachable: its parent "
                       f"{parent!r} is never reached", related=(parent,), **where), None
    if not regions.within_parent:
        return Finding("unreachable", name, f"rule {name!r} is unreachable: its condition "
                       f"'{text}' holds for no state that reaches its parent {parent!r}",
                       related=(parent,), **where), None
    universe = tree.universe
    # the earlier siblings whose reach meets the rule's region within its parent: sibling s
    # reaches the part of that region that no sibling before s takes, so walk them in order
    # with what is left, and stop when nothing is (near-linear; testing each sibling's reach
    # made verification quadratic in the length of a block)
    by, left = [], regions.within_parent
    for sibling in regions.earlier:
        condition = tree.rules[sibling].condition
        if universe.overlaps(left, condition):
            by.append(sibling)
            left = universe.difference(left, condition)
            if len(left) > 8:
                left = universe.coalesce(left)
            if not left:
                break
    by = tuple(by)
    names = ", ".join(repr(s) for s in by)
    plural = "siblings" if len(by) > 1 else "sibling"
    unreachable = Finding("unreachable", name, f"rule {name!r} is unreachable: it is shadowed "
                          f"by earlier {plural} {names}", related=by, **where)
    shadow = Finding("shadowed", name, f"rule {name!r} is shadowed by earlier {plural} {names} "
                     f"under {under}: wherever its condition holds there, an earlier sibling's "
                     "holds first, so it never fires", related=by, **where)
    return unreachable, shadow


def _is_redundant(kb, tree: TreeRegions, rule) -> bool:
    universe = tree.universe
    regions = tree.rules[rule.name]
    parent = kb.parent_of(rule.name)
    block = kb.top_rules if parent is None else parent.children
    later = block[block.index(rule) + 1:]
    fallback = kb.default if parent is None else parent.action
    now: dict[str | None, Region] = {}
    for member in rule.walk():
        concludes = tree.rules[member.name].concludes
        if concludes:
            now.setdefault(member.action, []).extend(concludes)
    without = partition(universe, later, regions.reach, fallback)
    for region, action in without:
        for other_action, other in now.items():
            if other_action != action and universe.overlaps(region, other):
                return False
    return True
