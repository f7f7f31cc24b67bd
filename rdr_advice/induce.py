"""From advice to rules: induce a small rule file from logged advice or a policy's actions.

:func:`induce` learns a rule file in the rule language from feature rows (cases), the action
advised in each (a trainer's advice, or a policy's greedy action) and optional weights, over a
:class:`~rdr_advice.schema.FeatureSchema`. A row whose action is ``None`` is a *silence*: a
state where the trainer was there and asked and gave no advice (a knowledge silence of the
training's ``silences.jsonl``); silences are a class of their own, ``none``, so the file stays
silent where the trainer did instead of stretching a neighbouring rule over it:

1. **Learn.** scikit-learn's :class:`~sklearn.tree.DecisionTreeClassifier` (best-first growth,
   ``max_leaf_nodes`` leaves, every leaf holding at least ``min_share`` of the weight) on the
   rows encoded as numbers: numeric features as they are, Booleans as 0/1, enums one-hot. Its
   leaves are disjoint boxes: axis-aligned thresholds, Boolean and enum tests.
2. **Snap.** Each split is re-derived in float64 from the rows it separates (sklearn compares in
   float32): the largest value ``lo`` going left and the smallest ``hi`` going right, and the
   threshold becomes the shortest number ``c`` with ``lo <= c < hi`` nearest the midpoint (a
   value of the feature's grid for int and stepped float features), so ``x <= c`` / ``x > c``
   split the log exactly as the tree did.
3. **Simplify.** Sibling leaves with one action are merged into their parent; boxes with one
   action that differ in one feature only, where the union is again a box (touching intervals,
   both values of a Boolean, enum value sets), are merged; bounds at or past a feature's range
   are dropped; a chain ``a < x <= b`` replaces two bounds. Rules that explain (cover and agree
   with) less than ``min_share`` of the log's weight are dropped: no advice there.
   At most ``max_rules`` rules are kept (most explained weight first). The boxes whose
   majority is the silences become no rule: the file's default, ``none``, is the trainer's
   silence there (a top-level ``then none`` rule would change no conclusion, and
   :meth:`KnowledgeBase.refine` refuses one as "nothing to refine"); they are reported as the
   file's *silent regions* (:attr:`Induction.silent_regions`).
4. **Choose the size.** Trees of 2, 3, ... leaves are learned, and the one whose simplified
   file agrees best with the log overall (weighted; a row with advice agrees where the file
   gives its action, a silence where the file gives none) with at most ``max_rules`` advising
   boxes is kept (ties: fewer boxes, then fewer leaves).
5. **Merge** (``InduceConfig.merge``, the default). The boxes of one action become one rule
   whose condition is exactly their union: its prime cubes (the largest conjunctions inside it,
   by iterated consensus), the fewest of them that cover it (fewest literals on ties) and the
   conjuncts common to all of them factored out, e.g. ``not right_front_close and
   (left_front_close or left)``. The merged condition is checked against the union of its boxes
   with the exact region algebra of :mod:`rdr_advice.regions`, so the file classifies every
   state as the unmerged one does; it covers no silence and no other action's row that its
   boxes do not, and its support and explained weight are the sums of its boxes'.
6. **Write.** Each box (each action, merged) becomes a top-level rule ``rule NAME: if
   CONDITION then ACTION``; the rules are disjoint, so their order does not change any
   classification, and they are written in review order (most explained weight first). Each
   rule's cornerstone is a real row of the log that satisfies the rule and has the rule's
   action (the one nearest the median of those rows, in range-scaled units; earliest on ties).
   Its ``meta`` holds the provenance: ``source: "induce"``, ``rank``, ``support`` (log rows
   where it concludes), ``share`` (their weight share), ``accuracy`` (the weighted share of
   them with its action) and, for a merged rule, ``boxes`` (how many boxes it joins). The
   knowledge base is built with :meth:`KnowledgeBase.refine` (so every cornerstone check
   applies) and its canonical text reloads to an equal knowledge base.

:func:`evaluate` measures any knowledge base against a log: fidelity (weighted agreement of
``classify`` with the log's actions over the rows it gives advice for, and over all rows; a
silence agrees where the file gives no advice), the share of the silences it keeps, coverage
of the log and of the schema's state space (:func:`rdr_advice.testing.coverage`), and
per-rule support and accuracy. :func:`review_order` lists a file's rules with their cornerstone
and meta in the order a person should review them (the REPL's ``propose`` walks it).

All randomness comes from one ``numpy.random.Generator`` seeded with ``InduceConfig.seed``;
scikit-learn receives ``random_state`` integers drawn from it (it breaks ties between equally
good splits), so the same inputs and seed give the same file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .checks import is_int, is_number
from .conditions import Condition, format_value
from .errors import ConfigError, RuleError
from .extras import require
from .rdr import KnowledgeBase
from .schema import Feature, FeatureSchema
from .wording import counted

__all__ = ["InduceConfig", "RuleStats", "FidelityReport", "InducedRule", "Induction", "induce",
           "evaluate", "review_order"]

#: the most leaves tried per allowed rule (merging often turns several leaves into one rule)
LEAVES_PER_RULE = 4
#: the most leaves tried at all
MAX_LEAVES = 64


@dataclass(frozen=True)
class InduceConfig:
    """How :func:`induce` learns (see the module docstring)."""

    max_rules: int = 8
    """At most this many advising boxes of the tree: the rules without :attr:`merge`; merged,
    the file has at most as many rules."""
    min_share: float = 0.01
    """A rule must explain (cover and agree with) at least this share of the log's weight; a
    leaf of the tree must hold at least this share. In ``[0, 0.5]``."""
    seed: int = 0
    """Seed of the generator that scikit-learn's ``random_state`` integers are drawn from."""
    name: str | None = "induced"
    """The knowledge base's name (``knowledge_base "NAME"``); ``None`` for none."""
    merge: bool = True
    """Write one rule per action whose condition is exactly the union of that action's boxes
    (an ``or`` of conjunctions, common conjuncts factored out; module docstring, step 5);
    ``False``: one rule per box. Either way the file classifies every state alike."""

    def __post_init__(self) -> None:
        if not is_int(self.max_rules) or self.max_rules < 1:
            raise ConfigError(f"max_rules must be a positive int, got {self.max_rules!r}")
        if not is_number(self.min_share) or not 0.0 <= self.min_share <= 0.5:
            raise ConfigError(f"min_share must be a number in [0, 0.5], got {self.min_share!r}")
        if not is_int(self.seed) or self.seed < 0:
            raise ConfigError(f"seed must be a non-negative int, got {self.seed!r}")
        if self.name is not None and not isinstance(self.name, str):
            raise ConfigError(f"name must be a string or None, got {self.name!r}")
        if not isinstance(self.merge, bool):
            raise ConfigError(f"merge must be True or False, got {self.merge!r}")


@dataclass(frozen=True)
class RuleStats:
    """One rule measured on a log: ``support`` rows where it concludes, their weight ``share``
    of the log, the weighted ``accuracy`` (share of them whose action is the rule's; ``nan``
    when it concludes on no row) and ``explained`` (``share * accuracy``)."""

    name: str
    action: str | None
    condition: str
    support: int
    share: float
    accuracy: float

    @property
    def explained(self) -> float:
        return 0.0 if self.support == 0 else self.share * self.accuracy

    def to_dict(self) -> dict:
        return {"name": self.name, "action": self.action, "condition": self.condition,
                "support": self.support, "share": self.share,
                "accuracy": None if math.isnan(self.accuracy) else self.accuracy,
                "explained": self.explained}


@dataclass(frozen=True)
class FidelityReport:
    """How a knowledge base agrees with a log (:func:`evaluate`).

    ``rows``: the log's rows; ``weight``: their total weight. ``covered``: the weight share of
    the rows the file gives advice for (an action, not ``none``). ``fidelity_covered``: the
    weighted share of those rows whose logged action the file gives (``nan`` when it covers
    none). ``fidelity``: the weighted share of all rows whose logged action the file gives (a
    row without advice counts as disagreement), so ``fidelity = covered * fidelity_covered``.
    ``space``: the file's :class:`~rdr_advice.testing.Coverage` of the schema's state space
    (exact). ``rules``: per rule, in the file's order. ``silences``: the log's rows without
    advice (action ``None``); ``silent``: the weighted share of them where the file gives no
    advice either (``nan`` when the log has none).
    """

    rows: int
    weight: float
    covered: float
    fidelity_covered: float
    fidelity: float
    space: object
    rules: tuple[RuleStats, ...]
    silences: int = 0
    silent: float = math.nan

    def to_dict(self) -> dict:
        nan = math.isnan(self.fidelity_covered)
        return {"rows": self.rows, "weight": self.weight, "covered": self.covered,
                "fidelity_covered": None if nan else self.fidelity_covered,
                "fidelity": self.fidelity, "silences": self.silences,
                "silent": None if math.isnan(self.silent) else self.silent,
                "space_covered": self.space.total,
                "space_per_action": dict(self.space.per_action),
                "rules": [r.to_dict() for r in self.rules]}

    def format(self, *, label: str = "log") -> str:
        """The report as text: one line of totals, then one line per rule."""
        fc = "n/a" if math.isnan(self.fidelity_covered) else f"{100 * self.fidelity_covered:.1f}%"
        lines = [f"{counted(len(self.rules), 'rule')}; fidelity to the {label}: "
                 f"{100 * self.fidelity:.1f}% of {counted(self.rows, 'row')} ({fc} of the "
                 f"{100 * self.covered:.1f}% it covers); "
                 f"state space covered: {100 * self.space.total:.1f}%"]
        if self.silences:
            lines[0] += (f"; silent on {100 * self.silent:.1f}% of the "
                         f"{counted(self.silences, 'silence')}")
        width = max([len("rule")] + [len(r.name) for r in self.rules])
        lines.append(f"  {'rule':<{width}}  {'support':>7}  {'share':>6}  {'accuracy':>8}  "
                     "condition -> action")
        for r in self.rules:
            acc = "n/a" if math.isnan(r.accuracy) else f"{100 * r.accuracy:.1f}%"
            lines.append(f"  {r.name:<{width}}  {r.support:>7}  {100 * r.share:5.1f}%  "
                         f"{acc:>8}  {r.condition} -> {r.action or 'none'}")
        return "\n".join(lines)


@dataclass(frozen=True)
class InducedRule:
    """One rule to review: its ``name``, ``action``, effective ``condition`` (a
    :class:`Condition`; ``text`` is its rule-language text), its ``cornerstone`` case and its
    provenance ``meta``. ``kb.propose(r.cornerstone, r.action, r.condition, name=r.name,
    meta=r.meta)`` puts it through the ordinary cornerstone checks of another knowledge base."""

    name: str
    action: str | None
    condition: Condition
    cornerstone: dict
    meta: dict

    @property
    def text(self) -> str:
        return self.condition.text()

    def header(self) -> str:
        """``rule NAME: if CONDITION then ACTION``."""
        return f"rule {self.name}: if {self.text} then {self.action or 'none'}"


@dataclass(frozen=True)
class Induction:
    """What :func:`induce` made: the knowledge base ``kb`` (its canonical text is ``text``),
    its ``report`` on the log it was learned from, and its rules in review order
    (``candidates``: what a person reviews, see :func:`review_order`)."""

    kb: KnowledgeBase
    report: FidelityReport
    candidates: tuple[InducedRule, ...]
    config: InduceConfig = field(default_factory=InduceConfig)
    leaves: int = 1
    """The number of leaves of the tree the file was made from."""
    silent_regions: tuple[RuleStats, ...] = ()
    """The tree's boxes of silences, where the file gives no advice (its default): per box,
    ``name`` ``"(silent)"``, ``action`` ``None``, the ``condition``, the log rows in it
    (``support``), their weight ``share`` and the weighted share of silences among them
    (``accuracy``); most explained weight first. Empty for a log without silences."""
    boxes: int = 0
    """The number of the tree's advising boxes the rules were made of (more than the rules
    where :attr:`InduceConfig.merge` joined boxes of one action)."""

    @property
    def text(self) -> str:
        return self.kb.dumps()


# -- the public functions ---------------------------------------------------------------

def induce(rows: Sequence[Mapping], actions: Sequence[str], schema: FeatureSchema, *,
           weights: Sequence[float] | np.ndarray | None = None,
           config: InduceConfig | None = None) -> Induction:
    """Learn a rule file from ``rows`` (cases: feature name -> value), the ``actions`` (names
    of ``schema.actions``) taken or advised in them and optional non-negative ``weights`` (one
    per row; default 1). An action ``None`` (or ``"none"``) marks a silence: the trainer was
    asked there and gave no advice; silences are learnt as the class ``none``. See the module
    docstring for the method.

    The file declares its ``features`` and ``actions`` (it names no environment), so it
    loads on its own and with ``env=`` or ``schema=`` of the same schema. Rows with weight 0 are ignored. Raises :class:`RuleError` for a row that is not a case of
    the schema (a missing or unknown feature, a value of the wrong type; ranges are not
    checked) or an unknown action, naming the row, and :class:`ConfigError` for bad weights, a
    bad config or no row of positive weight.
    """
    config = config if config is not None else InduceConfig()
    if not isinstance(config, InduceConfig):
        raise ConfigError(f"config must be an InduceConfig, got {type(config).__name__}")
    data = _Data.make(rows, actions, schema, weights)
    rng = np.random.default_rng(config.seed)
    seeds = rng.integers(0, 2**31 - 1, size=MAX_LEAVES + 1)
    most = min(MAX_LEAVES, LEAVES_PER_RULE * config.max_rules)
    best = None
    for leaves in range(2, max(2, most) + 1):
        tree = _fit(data, leaves, config.min_share, int(seeds[leaves]))
        simplified = _simplify(_leaf_boxes(tree, data), data)
        boxes = _select(simplified, data, config)
        score = _agreement(boxes, data)
        key = (-round(score, 12), len(boxes), leaves)
        if best is None or key < best[0]:
            best = (key, boxes, leaves, simplified)
        if tree.get_n_leaves() < leaves:  # the tree cannot grow further
            break
    _, boxes, leaves, simplified = best
    kb = _build(_groups(boxes, data, config), data, schema, config)
    report = evaluate(kb, data.rows, data.actions, data.weights)
    return Induction(kb, report, tuple(review_order(kb)), config, leaves,
                     _silent_regions(simplified, data), len(boxes))


def evaluate(kb: KnowledgeBase, rows: Sequence[Mapping], actions: Sequence[str], weights=None
             ) -> FidelityReport:
    """Measure ``kb`` against a log: ``rows`` (cases), the logged ``actions`` and optional
    ``weights`` (see :class:`FidelityReport`). Each row is classified with ``kb.classify``.
    Raises as :func:`induce` does for bad rows, actions or weights."""
    from .testing import coverage

    if not isinstance(kb, KnowledgeBase):
        raise ConfigError(f"kb must be a KnowledgeBase, got {type(kb).__name__}")
    data = _Data.make(rows, actions, kb.schema, weights, keep_zero=True)
    names = [r.name for r in kb.rules]
    index = {name: i for i, name in enumerate(names)}
    concluded = np.full(data.n, -1, dtype=np.int64)
    given = np.full(data.n, data.none, dtype=np.int64)  # the label of no advice
    for i, case in enumerate(data.rows):
        conclusion = kb.classify(case)
        if conclusion.rule is not None:
            concluded[i] = index[conclusion.rule]
        if conclusion.action is not None:
            given[i] = kb.schema.action_index(conclusion.action)
    w = data.weights
    total = float(w.sum())
    agree = given == data.labels
    covering = given != data.none
    covered_w = float(w[covering].sum())
    agree_w = float(w[agree].sum())
    quiet = data.labels == data.none
    quiet_w = float(w[quiet].sum())
    stats = []
    for i, rule in enumerate(kb.rules):
        mine = concluded == i
        share_w = float(w[mine].sum())
        right = mine & (data.labels == (kb.schema.action_index(rule.action)
                                        if rule.action is not None else data.none))
        accuracy = float(w[right].sum()) / share_w if share_w > 0 else math.nan
        stats.append(RuleStats(rule.name, rule.action, rule.condition.text(),
                               int(mine.sum()), share_w / total if total > 0 else 0.0, accuracy))
    return FidelityReport(
        rows=data.n, weight=total,
        covered=covered_w / total if total > 0 else 0.0,
        fidelity_covered=(float(w[agree & covering].sum()) / covered_w if covered_w > 0
                          else math.nan),
        fidelity=agree_w / total if total > 0 else 0.0,
        space=coverage(kb), rules=tuple(stats), silences=int(quiet.sum()),
        silent=float(w[quiet & agree].sum()) / quiet_w if quiet_w > 0 else math.nan)


def review_order(kb: KnowledgeBase) -> list[InducedRule]:
    """The rules of ``kb`` to review one at a time, each with its first cornerstone, its meta
    and its condition: the rule's own for a top-level rule of :func:`induce` (``meta.source``
    is ``"induce"``; those rules are disjoint), else its effective condition (its own, its
    ancestors' and the negations of the earlier siblings it is reached past). By ``meta.rank``
    where rules have one (an induced file), then in the file's order. Rules without a cornerstone case are left out (the ordinary
    cornerstone checks need a case to accept a rule)."""
    if not isinstance(kb, KnowledgeBase):
        raise ConfigError(f"kb must be a KnowledgeBase, got {type(kb).__name__}")
    ranked = []
    for position, rule in enumerate(kb.rules):
        if not rule.cases:
            continue
        rank = rule.meta.get("rank")
        key = (0, rank, position) if is_number(rank) else (1, 0, position)
        induced = rule.meta.get("source") == "induce" and kb.parent_of(rule.name) is None
        condition = rule.condition if induced else kb.effective_condition(rule.name)
        ranked.append((key, InducedRule(rule.name, rule.action, condition,
                                        dict(rule.cases[0]), dict(rule.meta))))
    return [item for _, item in sorted(ranked, key=lambda pair: pair[0])]


# -- the data -----------------------------------------------------------------------------

@dataclass
class _Column:
    """One column of the design matrix: a numeric or Boolean feature, or one enum value."""

    feature: Feature
    value: str | None = None  # the enum value this indicator column tests


@dataclass
class _Data:
    schema: FeatureSchema
    rows: list[dict]
    labels: np.ndarray      # action indices; ``none`` (= the number of actions) for silences
    weights: np.ndarray
    x: np.ndarray           # (n, columns) float64
    columns: list[_Column]
    scaled: np.ndarray      # (n, features) in [0, 1]-ish units, for picking cornerstones

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def none(self) -> int:
        """The label of a silence (no advice): one past the schema's actions."""
        return len(self.schema.actions)

    def action_name(self, label: int) -> str | None:
        """The action of a label (``None`` for a silence)."""
        return None if label == self.none else self.schema.actions[label]

    @property
    def actions(self) -> list[str | None]:
        return [self.action_name(i) for i in self.labels]

    @classmethod
    def make(cls, rows, actions, schema, weights, *, keep_zero: bool = False) -> "_Data":
        if not isinstance(schema, FeatureSchema):
            raise ConfigError(f"schema must be a FeatureSchema, got {type(schema).__name__}")
        rows = list(rows)
        actions = list(actions)
        if len(rows) != len(actions):
            raise ConfigError(f"{len(rows)} rows but {len(actions)} actions")
        checked = []
        for i, row in enumerate(rows):
            try:
                checked.append(schema.check(row, strict_range=False))
            except RuleError as err:
                raise RuleError(f"row {i}: {err.message}", suggestion=err.suggestion) from None
        labels = np.empty(len(actions), dtype=np.int64)
        for i, action in enumerate(actions):
            if action is None or action == "none":  # a silence: no advice
                labels[i] = len(schema.actions)
                continue
            if not isinstance(action, str):
                raise RuleError(f"row {i}: the action must be an action name, got {action!r}")
            try:
                labels[i] = schema.action_index(action)
            except RuleError as err:
                raise RuleError(f"row {i}: {err.message}", suggestion=err.suggestion) from None
        if weights is None:
            w = np.ones(len(rows))
        else:
            w = np.asarray(weights, dtype=np.float64)
            if w.shape != (len(rows),):
                raise ConfigError(f"weights must be one number per row ({len(rows)}), got shape "
                                  f"{w.shape}")
            if not np.isfinite(w).all() or (w < 0).any():
                raise ConfigError("weights must be finite and non-negative")
        if not keep_zero:
            keep = np.flatnonzero(w > 0)
            if keep.size == 0:
                raise ConfigError("no rows to learn from (none, or all of weight 0)")
            checked = [checked[i] for i in keep]
            labels, w = labels[keep], w[keep]
        columns = []
        for feat in schema.features:
            if feat.kind == "enum":
                columns.extend(_Column(feat, v) for v in feat.values)
            else:
                columns.append(_Column(feat))
        x = np.empty((len(checked), len(columns)))
        for j, col in enumerate(columns):
            name = col.feature.name
            if col.value is not None:
                x[:, j] = [row[name] == col.value for row in checked]
            else:
                x[:, j] = [float(row[name]) for row in checked]
        scaled = np.empty((len(checked), len(schema.features)))
        for j, feat in enumerate(schema.features):
            values = [row[feat.name] for row in checked]
            if feat.kind == "enum":
                scaled[:, j] = [feat.values.index(v) for v in values]
            elif feat.kind == "bool":
                scaled[:, j] = values
            else:
                span = (feat.high - feat.low) or 1.0
                scaled[:, j] = (np.asarray(values, dtype=np.float64) - feat.low) / span
        return cls(schema, checked, labels, w, x, columns, scaled)


# -- boxes ----------------------------------------------------------------------------------

@dataclass
class _Box:
    """A conjunction of tests: numeric ``name -> (gt, le)`` (``x > gt and x <= le``, either
    ``None``), Boolean ``name -> value``, enum ``name -> frozenset of allowed values``; the
    rows (indices into the data) inside it and the action it gives."""

    numeric: dict = field(default_factory=dict)
    bools: dict = field(default_factory=dict)
    enums: dict = field(default_factory=dict)
    rows: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    action: int = 0

    def copy(self) -> "_Box":
        return _Box(dict(self.numeric), dict(self.bools), dict(self.enums), self.rows,
                    self.action)

    def tests(self) -> dict:
        out = {name: ("num", *bounds) for name, bounds in self.numeric.items()}
        out.update({name: ("bool", value) for name, value in self.bools.items()})
        out.update({name: ("enum", values) for name, values in self.enums.items()})
        return out


def _fit(data: _Data, leaves: int, min_share: float, random_state: int):
    tree_module = require("sklearn.tree", extra="clusters", purpose="inducing rules")
    tree = tree_module.DecisionTreeClassifier(max_leaf_nodes=leaves, min_weight_fraction_leaf=min_share,
                                  random_state=random_state)
    tree.fit(data.x, data.labels, sample_weight=data.weights)
    return tree


def _majority(data: _Data, rows: np.ndarray) -> int:
    counts = np.bincount(data.labels[rows], weights=data.weights[rows],
                         minlength=data.none + 1)
    return int(np.argmax(counts))  # the first action on ties, no advice last


def _leaf_boxes(tree, data: _Data) -> list[_Box]:
    """The tree's leaves as boxes, thresholds snapped in float64 (module docstring, step 2);
    sibling leaves with one action merged into their parent."""
    t = tree.tree_
    x32 = data.x.astype(np.float32)

    def walk(node: int, rows: np.ndarray, box: _Box) -> list[_Box]:
        left_child, right_child = t.children_left[node], t.children_right[node]
        if left_child == -1:
            box.rows = rows
            box.action = _majority(data, rows)
            return [box]
        j = int(t.feature[node])
        goes_left = x32[rows, j] <= t.threshold[node]
        left_rows, right_rows = rows[goes_left], rows[~goes_left]
        col = data.columns[j]
        feat = col.feature
        left, right = box.copy(), box.copy()
        if col.value is not None:
            allowed = box.enums.get(feat.name, frozenset(feat.values))
            left.enums[feat.name] = allowed - {col.value}
            right.enums[feat.name] = allowed & {col.value}
        elif feat.kind == "bool":
            left.bools[feat.name] = False
            right.bools[feat.name] = True
        else:
            lo = float(data.x[left_rows, j].max())
            hi = float(data.x[right_rows, j].min())
            cut = _threshold(feat, lo, hi)
            gt, le = box.numeric.get(feat.name, (None, None))
            left.numeric[feat.name] = (gt, cut if le is None else min(le, cut))
            right.numeric[feat.name] = (cut if gt is None else max(gt, cut), le)
        parts = walk(left_child, left_rows, left) + walk(right_child, right_rows, right)
        if len(parts) == 2 and parts[0].action == parts[1].action:
            box.rows, box.action = rows, parts[0].action
            return [box]
        return parts

    return walk(0, np.arange(data.n), _Box())


def _threshold(feat: Feature, lo: float, hi: float) -> float:
    """The shortest number ``c`` with ``lo <= c < hi``, nearest their midpoint; for an int or a
    stepped float, a value of the feature's grid."""
    mid = (lo + hi) / 2
    if feat.kind == "int" or feat.step is not None:
        step = 1.0 if feat.kind == "int" else feat.step
        base = math.ceil(feat.low) if feat.kind == "int" else feat.low
        k_lo = math.ceil((lo - base) / step - 1e-9)
        k_hi = math.floor((hi - base) / step - 1e-9)
        best = None
        for k in {k_lo, min(max(k_lo, round((mid - base) / step)), k_hi), k_hi}:
            c = round(base + k * step, 12) + 0.0
            if lo <= c < hi and (best is None or abs(c - mid) < abs(best - mid)
                                 or (abs(c - mid) == abs(best - mid) and c < best)):
                best = c
        if best is not None:
            return float(int(best)) if feat.kind == "int" else best
        return lo
    for digits in range(0, 17):
        scale = 10.0 ** digits
        k_lo, k_hi = math.ceil(lo * scale), math.floor(hi * scale)
        found = None
        for k in sorted({k_lo, min(max(k_lo, round(mid * scale)), k_hi), k_hi}):
            c = round(k / scale, digits) + 0.0
            if lo <= c < hi and (found is None or abs(c - mid) < abs(found - mid)):
                found = c
        if found is not None:
            return found
    return lo


def _mergeable(a: _Box, b: _Box, schema: FeatureSchema):
    """The union of two disjoint boxes with one action when it is a box, else ``None``."""
    if a.action != b.action:
        return None
    ta, tb = a.tests(), b.tests()
    if ta.keys() != tb.keys():
        return None
    differing = [name for name in ta if ta[name] != tb[name]]
    if len(differing) != 1:
        return None
    name = differing[0]
    kind = ta[name][0]
    merged = a.copy()
    merged.rows = np.concatenate([a.rows, b.rows])
    if kind == "bool":
        del merged.bools[name]
    elif kind == "enum":
        union = a.enums[name] | b.enums[name]
        if union == frozenset(schema.feature(name).values):
            del merged.enums[name]
        else:
            merged.enums[name] = union
    else:
        (ga, la), (gb, lb) = a.numeric[name], b.numeric[name]
        if la is not None and la == gb:
            merged.numeric[name] = (ga, lb)
        elif lb is not None and lb == ga:
            merged.numeric[name] = (gb, la)
        else:
            return None
        if merged.numeric[name] == (None, None):
            del merged.numeric[name]
    return merged


def _simplify(boxes: list[_Box], data: _Data) -> list[_Box]:
    """Merge boxes with one action whose union is a box, until none can be; drop bounds at or
    past a feature's range."""
    boxes = list(boxes)
    changed = True
    while changed:
        changed = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                merged = _mergeable(boxes[i], boxes[j], data.schema)
                if merged is not None:
                    boxes[i] = merged
                    del boxes[j]
                    changed = True
                    break
            if changed:
                break
    for box in boxes:
        for name, (gt, le) in list(box.numeric.items()):
            feat = data.schema.feature(name)
            gt = None if gt is not None and gt < feat.low else gt
            le = None if le is not None and le >= feat.high else le
            if gt is None and le is None:
                del box.numeric[name]
            else:
                box.numeric[name] = (gt, le)
        box.action = _majority(data, box.rows)
    return boxes


def _explained(box: _Box, data: _Data) -> float:
    rows = box.rows
    return float(data.weights[rows][data.labels[rows] == box.action].sum())


def _select(boxes: list[_Box], data: _Data, config: InduceConfig) -> list[_Box]:
    """The advising boxes (not the silences') that explain at least ``min_share`` of the
    weight, most explained first, at most ``max_rules`` of them."""
    total = float(data.weights.sum())
    scored = [(-_explained(b, data), b.action, _condition_text(b, data.schema), b)
              for b in boxes if b.action != data.none]
    kept = [item for item in scored if -item[0] >= config.min_share * total and -item[0] > 0]
    kept.sort(key=lambda item: item[:3])
    return [item[3] for item in kept[:config.max_rules]]


def _silent_regions(boxes: list[_Box], data: _Data) -> tuple[RuleStats, ...]:
    """The boxes of silences as :class:`RuleStats` (see :attr:`Induction.silent_regions`)."""
    total = float(data.weights.sum())
    out = []
    for b in boxes:
        if b.action != data.none:
            continue
        weight = float(data.weights[b.rows].sum())
        out.append((-_explained(b, data), _condition_text(b, data.schema),
                    RuleStats("(silent)", None, _condition_text(b, data.schema),
                              int(b.rows.size), weight / total,
                              _explained(b, data) / weight if weight > 0 else math.nan)))
    return tuple(item[2] for item in sorted(out, key=lambda item: item[:2]))


def _agreement(boxes: list[_Box], data: _Data) -> float:
    """The weighted share of the rows the file of ``boxes`` agrees with: the rows with advice
    that an advising box explains, and the silences outside every advising box (stop rules
    change nothing: the default is no advice)."""
    total = float(data.weights.sum())
    silent = data.labels == data.none
    agree = float(data.weights[silent].sum())
    for b in boxes:
        if b.action != data.none:
            inside = b.rows[silent[b.rows]]
            agree += _explained(b, data) - float(data.weights[inside].sum())
    return agree / total


# -- merging: one rule per action -------------------------------------------------------------
#
# The boxes of one action are merged into one rule whose condition is exactly their union,
# written small: the union's prime cubes (maximal conjunctions inside it, by iterated
# consensus), the fewest of them that cover it (fewest literals on ties), and the conjuncts
# common to all of them factored out. Cubes are :class:`_Box` objects; a numeric test
# ``(gt, le)`` is the real interval ``gt < x <= le`` (``None``: unbounded), so the algebra is
# exact on the whole domain, within the features' ranges and outside them.

#: the most cubes iterated consensus may hold for one action before the merge gives up on
#: simplifying and writes the plain disjunction of the boxes
MAX_CUBES = 64
#: the most primes whose subsets are searched for the smallest cover (else a greedy one)
EXACT_COVER_AT = 12


@dataclass
class _Group:
    """One rule of the file: an action, the boxes it is made of and its condition text."""

    action: int
    boxes: list[_Box]
    condition: str

    @property
    def rows(self) -> np.ndarray:
        return np.concatenate([b.rows for b in self.boxes])

    def as_box(self) -> _Box:
        """The group's rows and action as one box (for the cornerstone and the statistics)."""
        return _Box(rows=self.rows, action=self.action)


def _enum_full(schema: FeatureSchema, name: str) -> frozenset:
    return frozenset(schema.feature(name).values)


def _normal(box: _Box, schema: FeatureSchema) -> _Box:
    """``box`` without the tests that allow everything."""
    out = box.copy()
    for name, bounds in list(out.numeric.items()):
        if bounds == (None, None):
            del out.numeric[name]
    for name, values in list(out.enums.items()):
        if values == _enum_full(schema, name):
            del out.enums[name]
    return out


def _below(a, b) -> bool:
    """``a < b`` for lower bounds (``None`` is minus infinity)."""
    return b is not None and (a is None or a < b)


def _reaches(gt, le) -> bool:
    """``gt <= le`` for a lower and an upper bound (``None``: unbounded): the intervals ending
    at ``le`` and starting past ``gt`` overlap or touch."""
    return gt is None or le is None or gt <= le


def _interval_meet(a: tuple, b: tuple) -> tuple | None:
    gt = a[0] if not _below(a[0], b[0]) else b[0]  # the larger lower bound
    le = a[1] if b[1] is None or (a[1] is not None and a[1] <= b[1]) else b[1]
    if gt is not None and le is not None and gt >= le:
        return None
    return gt, le


def _meet(a: _Box, b: _Box, schema: FeatureSchema) -> _Box | None:
    """``a ∩ b`` (``None`` when empty)."""
    out = a.copy()
    for name, value in b.bools.items():
        if out.bools.get(name, value) != value:
            return None
        out.bools[name] = value
    for name, values in b.enums.items():
        both = out.enums.get(name, _enum_full(schema, name)) & values
        if not both:
            return None
        out.enums[name] = both
    for name, bounds in b.numeric.items():
        both = _interval_meet(out.numeric.get(name, (None, None)), bounds)
        if both is None:
            return None
        out.numeric[name] = both
    return _normal(out, schema)


def _within(a: _Box, b: _Box, schema: FeatureSchema) -> bool:
    """``a ⊆ b``."""
    for name, value in b.bools.items():
        if a.bools.get(name) != value:
            return False
    for name, values in b.enums.items():
        if not a.enums.get(name, _enum_full(schema, name)) <= values:
            return False
    for name, (gt, le) in b.numeric.items():
        agt, ale = a.numeric.get(name, (None, None))
        if _below(agt, gt) or (le is not None and (ale is None or ale > le)):
            return False
    return True


def _consensus(a: _Box, b: _Box, name: str, schema: FeatureSchema) -> _Box | None:
    """The cube with the union of ``a``'s and ``b``'s tests on ``name`` and the intersection of
    their other tests: inside ``a ∪ b``. ``None`` when it is empty or the union of the tests
    on ``name`` is no test (two intervals apart)."""
    rest_a, rest_b = a.copy(), b.copy()
    for cube in (rest_a, rest_b):
        cube.bools.pop(name, None)
        cube.enums.pop(name, None)
        cube.numeric.pop(name, None)
    out = _meet(rest_a, rest_b, schema)
    if out is None:
        return None
    if name in a.bools:
        return out  # a and b test opposite values (else one would contain the other)
    if name in a.enums:
        out.enums[name] = a.enums[name] | b.enums[name]
        return _normal(out, schema)
    (ga, la), (gb, lb) = a.numeric[name], b.numeric[name]
    if not (_reaches(gb, la) and _reaches(ga, lb)):
        return None  # apart: their union is two intervals
    gt = None if ga is None or gb is None else min(ga, gb)
    le = None if la is None or lb is None else max(la, lb)
    out.numeric[name] = (gt, le)
    return _normal(out, schema)


def _minus(a: _Box, b: _Box, schema: FeatureSchema) -> list[_Box]:
    """``a \\ b`` as disjoint cubes."""
    if _meet(a, b, schema) is None:
        return [a]
    pieces, cur = [], a.copy()
    for name, value in b.bools.items():
        if name not in cur.bools:
            piece = cur.copy()
            piece.bools[name] = not value
            pieces.append(piece)
            cur.bools[name] = value
    for name, values in b.enums.items():
        mine = cur.enums.get(name, _enum_full(schema, name))
        if mine - values:
            piece = cur.copy()
            piece.enums[name] = mine - values
            pieces.append(_normal(piece, schema))
        cur.enums[name] = mine & values
    for name, (gt, le) in b.numeric.items():
        cgt, cle = cur.numeric.get(name, (None, None))
        if _below(cgt, gt):
            piece = cur.copy()
            piece.numeric[name] = (cgt, gt)
            pieces.append(piece)
        if le is not None and (cle is None or cle > le):
            piece = cur.copy()
            piece.numeric[name] = (le, cle)
            pieces.append(piece)
        cur.numeric[name] = _interval_meet((cgt, cle), (gt, le))
    return pieces


def _covers(cubes: Sequence[_Box], boxes: Sequence[_Box], schema: FeatureSchema) -> bool:
    """Whether the union of ``cubes`` contains every box of ``boxes``."""
    for box in boxes:
        left = [box]
        for cube in cubes:
            left = [piece for part in left for piece in _minus(part, cube, schema)]
            if not left:
                break
        if left:
            return False
    return True


def _primes(boxes: Sequence[_Box], schema: FeatureSchema) -> list[_Box] | None:
    """The maximal cubes inside the union of ``boxes`` (iterated consensus with absorption);
    ``None`` past :data:`MAX_CUBES`."""
    cubes = [_normal(b, schema) for b in boxes]
    changed = True
    while changed:
        changed = False
        for i in range(len(cubes)):
            for j in range(i + 1, len(cubes)):
                a, b = cubes[i], cubes[j]
                ta, tb = a.tests(), b.tests()
                for name in ta.keys() & tb.keys():
                    if ta[name] == tb[name]:
                        continue
                    new = _consensus(a, b, name, schema)
                    if new is None or any(_within(new, c, schema) for c in cubes):
                        continue
                    cubes = [c for c in cubes if not _within(c, new, schema)] + [new]
                    if len(cubes) > MAX_CUBES:
                        return None
                    changed = True
                    break
                if changed:
                    break
            if changed:
                break
    return cubes


def _literals(cube: _Box) -> int:
    return (sum((gt is not None) + (le is not None) for gt, le in cube.numeric.values())
            + len(cube.bools) + len(cube.enums))


def _cover(boxes: Sequence[_Box], schema: FeatureSchema) -> list[_Box]:
    """The fewest prime cubes whose union is the union of ``boxes`` (fewest literals on ties;
    a greedy irredundant cover past :data:`EXACT_COVER_AT` primes); the boxes themselves
    when consensus grows too large."""
    from itertools import combinations

    primes = _primes(boxes, schema)
    if primes is None:
        return list(boxes)
    primes.sort(key=lambda c: (_literals(c), _condition_text(c, schema)))
    if len(primes) <= EXACT_COVER_AT:
        for size in range(1, len(primes) + 1):
            found = [subset for subset in combinations(primes, size)
                     if _covers(subset, boxes, schema)]
            if found:
                return list(min(found, key=lambda s: sum(_literals(c) for c in s)))
    chosen = list(primes)
    for cube in reversed(primes):  # drop the longest redundant cubes first
        rest = [c for c in chosen if c is not cube]
        if _covers(rest, boxes, schema):
            chosen = rest
    return chosen


def _units(cube: _Box) -> set:
    """A cube's tests as separately factorable conjuncts (an interval's two bounds apart)."""
    out = {("bool", name, value) for name, value in cube.bools.items()}
    out |= {("enum", name, values) for name, values in cube.enums.items()}
    for name, (gt, le) in cube.numeric.items():
        if gt is not None:
            out.add(("gt", name, gt))
        if le is not None:
            out.add(("le", name, le))
    return out


def _cube_of(units) -> _Box:
    cube = _Box()
    for kind, name, value in units:
        if kind == "bool":
            cube.bools[name] = value
        elif kind == "enum":
            cube.enums[name] = value
        else:
            gt, le = cube.numeric.get(name, (None, None))
            cube.numeric[name] = (value, le) if kind == "gt" else (gt, value)
    return cube


def _disjunction_text(cubes: Sequence[_Box], data: _Data) -> str:
    """``cubes`` as one condition: the conjuncts common to all of them, and the disjunction of
    what is left of each (cubes with the most log weight first)."""
    schema = data.schema
    if len(cubes) == 1:
        return _condition_text(cubes[0], schema)
    weight = [float(data.weights[_rows_in(c, data)].sum()) for c in cubes]
    order = sorted(range(len(cubes)), key=lambda k: (-weight[k],
                                                     _condition_text(cubes[k], schema)))
    common = set.intersection(*(_units(c) for c in cubes))
    rest = [_condition_text(_cube_of(_units(cubes[k]) - common), schema) for k in order]
    either = " or ".join(f"({t})" if " and " in t else t for t in rest)
    if not common:
        return either
    return f"{_condition_text(_cube_of(common), schema)} and ({either})"


def _rows_in(cube: _Box, data: _Data) -> np.ndarray:
    """The indices of the log rows inside ``cube``."""
    inside = np.ones(data.n, dtype=bool)
    for name, value in cube.bools.items():
        inside &= np.array([bool(r[name]) == value for r in data.rows], dtype=bool)
    for name, values in cube.enums.items():
        inside &= np.array([r[name] in values for r in data.rows], dtype=bool)
    for name, (gt, le) in cube.numeric.items():
        x = np.array([float(r[name]) for r in data.rows])
        if gt is not None:
            inside &= x > gt
        if le is not None:
            inside &= x <= le
    return np.flatnonzero(inside)


def _same_region(text: str, boxes: Sequence[_Box], schema: FeatureSchema) -> bool:
    """Whether the condition ``text`` holds exactly on the union of ``boxes``, decided over the
    state space by :mod:`rdr_advice.regions` (the algebra above decides it on all reals)."""
    from .language import parse_condition
    from .regions import Universe

    merged = parse_condition(text, schema)
    parts = [parse_condition(_condition_text(b, schema), schema) for b in boxes]
    literals = [lit for cond in [merged, *parts] for lit in cond.literals()]
    universe = Universe(schema, literals)
    union: list = []
    for part in parts:
        union = universe.union(union, universe.region(part))
    mine = universe.region(merged)
    return not universe.difference(mine, union) and not universe.difference(union, mine)


def _groups(boxes: list[_Box], data: _Data, config: InduceConfig) -> list[_Group]:
    """The file's rules: with ``config.merge``, one per action whose condition is exactly the
    union of its boxes (the boxes of an action stay apart where the merged condition fails the
    exact check, which does not happen unless there is a bug); without, one per box. Most
    explained weight first."""
    schema = data.schema
    if not config.merge:
        return [_Group(b.action, [b], _condition_text(b, schema)) for b in boxes]
    by_action: dict[int, list[_Box]] = {}
    for box in boxes:
        by_action.setdefault(box.action, []).append(box)
    groups = []
    for action, mine in by_action.items():
        if len(mine) == 1:
            groups.append(_Group(action, mine, _condition_text(mine[0], schema)))
            continue
        text = _disjunction_text(_cover(mine, schema), data)
        if _same_region(text, mine, schema):
            groups.append(_Group(action, mine, text))
        else:  # pragma: no cover - the cover is the boxes' union by construction
            groups.extend(_Group(action, [b], _condition_text(b, schema)) for b in mine)
    scored = [(-sum(_explained(b, data) for b in g.boxes), g.action, g.condition, g)
              for g in groups]
    return [item[3] for item in sorted(scored, key=lambda item: item[:3])]


# -- text and knowledge base ----------------------------------------------------------------

def _number(feat: Feature, value: float) -> str:
    return format_value(int(value) if feat.kind == "int" else float(value))


def _condition_text(box: _Box, schema: FeatureSchema) -> str:
    parts = []
    for feat in schema.features:
        name = feat.name
        if name in box.numeric:
            gt, le = box.numeric[name]
            if gt is not None and le is not None:
                parts.append(f"{_number(feat, gt)} < {name} <= {_number(feat, le)}")
            elif gt is not None:
                parts.append(f"{name} > {_number(feat, gt)}")
            else:
                parts.append(f"{name} <= {_number(feat, le)}")
        elif name in box.bools:
            parts.append(name if box.bools[name] else f"not {name}")
        elif name in box.enums:
            allowed = [v for v in feat.values if v in box.enums[name]]
            rest = [v for v in feat.values if v not in box.enums[name]]
            if len(allowed) == 1:
                parts.append(f"{name} == {allowed[0]}")
            elif len(rest) == 1:
                parts.append(f"{name} != {rest[0]}")
            else:
                parts.append(f"{name} in {{{', '.join(allowed)}}}")
    return " and ".join(parts) if parts else "true"


def _in_range(schema: FeatureSchema, case: dict) -> bool:
    try:
        schema.check(case)
    except RuleError:
        return False
    return True


def _cornerstone(box: _Box, data: _Data) -> dict:
    """The row of the box with its action nearest the median of those rows (range-scaled
    units; the earliest on ties), preferring rows within the features' ranges."""
    rows = box.rows[data.labels[box.rows] == box.action]
    rows = np.sort(rows)
    inside = [r for r in rows if _in_range(data.schema, data.rows[r])]
    pool = np.asarray(inside if inside else rows, dtype=np.int64)
    points = data.scaled[pool]
    distance = np.abs(points - np.median(points, axis=0)).sum(axis=1)
    return dict(data.rows[int(pool[int(np.argmin(distance))])])


def _rule_names(boxes: list[_Group], schema: FeatureSchema) -> list[str]:
    counts: dict[int, int] = {}
    for box in boxes:
        counts[box.action] = counts.get(box.action, 0) + 1
    seen: dict[int, int] = {}
    names = []
    for box in boxes:
        seen[box.action] = seen.get(box.action, 0) + 1
        base = f"induced_{schema.actions[box.action]}"
        names.append(base if counts[box.action] == 1 else f"{base}_{seen[box.action]}")
    return names


def _build(groups: list[_Group], data: _Data, schema: FeatureSchema,
           config: InduceConfig) -> KnowledgeBase:
    from . import loads

    kb = KnowledgeBase.empty(schema, name=config.name)
    total = float(data.weights.sum())
    for rank, (group, name) in enumerate(zip(groups, _rule_names(groups, schema)), start=1):
        box = group.as_box()
        share = float(data.weights[box.rows].sum()) / total
        accuracy = _explained(box, data) / float(data.weights[box.rows].sum())
        meta = {"source": "induce", "rank": rank, "support": int(box.rows.size),
                "share": round(share, 4), "accuracy": round(accuracy, 4)}
        if len(group.boxes) > 1:
            meta["boxes"] = len(group.boxes)
        kb.refine(_cornerstone(box, data), schema.actions[box.action], group.condition,
                  name=name, meta=meta)
    text = kb.dumps()
    reloaded = loads(text, schema=schema, path="<induced>")
    if reloaded != kb or reloaded.cornerstone_errors():
        raise RuleError("the induced knowledge base does not reload to itself; please report "
                        "this as a bug")
    return kb
