"""Single-classification Ripple-Down Rules over named features.

The root concludes the knowledge base's ``default`` (``None``: no advice). Its exceptions are
the top-level rules; each rule's exceptions are the rules of its ``except { }`` block.

Inference (:meth:`KnowledgeBase.classify`): in a block, the first rule whose condition holds
concludes and its own exceptions are tried next; when no rule of a block holds, the last rule
that concluded stands. A rule that concludes ``None`` is a stop rule (no advice where it
concludes).

Knowledge acquisition (:meth:`KnowledgeBase.refine`): a new rule for a case goes at the end of
the exception block of the rule that concludes the case (the root's block when none does), so it
is tried exactly where the case falls through today. The change is applied to a copy first;
every stored cornerstone case whose action would change conflicts, and the change is refused with
:class:`~rdr_advice.errors.CornerstoneConflict` unless the condition excludes the case or its
rule is exempted (an exempted case moves to the new rule as its cornerstone).
"""

from __future__ import annotations

import copy as _copy
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .conditions import (
    TRUE,
    BoolFeature,
    Comparison,
    Condition,
    Literal,
    Membership,
    Not,
    conjunction,
    format_value,
)
from .errors import Conflict, CornerstoneConflict, DuplicateRuleName, NothingToRefine, RuleError
from .inference import compile_chain
from .limits import MAX_EXCEPT_DEPTH, check_condition, check_string, finite_number
from .schema import FeatureSchema

#: single-case classifications by the loop after a change, before the tree is compiled into a
#: chain of closures (compiling costs about as much as this many walks of a small tree)
CHAIN_AFTER = 32

__all__ = [
    "Rule",
    "Conclusion",
    "KnowledgeBase",
    "Difference",
    "FeatureDifference",
    "Suggestion",
    "Proposal",
]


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


class Rule:
    """One rule: ``rule NAME: if CONDITION then ACTION`` with cornerstone ``cases``, provenance
    ``meta`` and exception ``children``.

    ``line``/``column`` give the rule's place in its source file (0 for rules made in code).
    Equality is structural and ignores positions.
    """

    __slots__ = ("name", "condition", "action", "cases", "children", "meta", "line", "column",
                 "case_positions", "comments")

    def __init__(self, name: str, condition: Condition, action: str | None, *,
                 cases: Iterable[Mapping] = (), children: Iterable["Rule"] = (),
                 meta: Mapping | None = None, line: int = 0, column: int = 0) -> None:
        self.name = name
        self.condition = condition
        self.action = action
        self.cases = [dict(c) for c in cases]
        self.children = list(children)
        self.meta = dict(meta or {})
        self.line = line
        self.column = column
        self.case_positions: list[tuple[int, int]] = []
        #: comment lines kept with the rule by the formatter (text after '#'; not compared)
        self.comments: list[str] = []

    def walk(self) -> Iterator["Rule"]:
        """This rule and all its exceptions, depth first, in source order."""
        yield self
        for child in self.children:
            yield from child.walk()

    def _key(self):
        return (self.name, self.condition, self.action,
                tuple(tuple(sorted(c.items())) for c in self.cases),
                tuple(sorted(self.meta.items())), tuple(c._key() for c in self.children))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Rule) and self._key() == other._key()

    __hash__ = None  # mutable

    def __repr__(self) -> str:
        return f"Rule({self.name!r}: if {self.condition.text()} then {self.action or 'none'})"

    def header(self) -> str:
        """``rule NAME: if CONDITION then ACTION``."""
        return f"rule {self.name}: if {self.condition.text()} then {self.action or 'none'}"


@dataclass(frozen=True)
class FeatureDifference:
    feature: str
    case_value: object
    cornerstone_value: object

    @property
    def differs(self) -> bool:
        return self.case_value != self.cornerstone_value


@dataclass(frozen=True)
class Difference:
    """The difference list between a case and one cornerstone of ``rule`` (``None``: none had
    one)."""

    rule: str
    cornerstone: Mapping
    rows: tuple[FeatureDifference, ...]

    @property
    def differing(self) -> tuple[FeatureDifference, ...]:
        return tuple(r for r in self.rows if r.differs)


@dataclass(frozen=True)
class Suggestion:
    """A candidate condition for a new rule: it holds for the case and is false for the
    cornerstones named in ``excludes``; ``remaining`` conflicting cornerstones still satisfy it."""

    condition: Condition
    excludes: tuple[str, ...]
    remaining: int

    @property
    def text(self) -> str:
        return self.condition.text()


@dataclass(frozen=True)
class Proposal:
    """A rule that :meth:`KnowledgeBase.propose` would add, not yet committed.

    ``parent`` is the rule whose exception block it joins (``None``: the top level);
    ``conflicts`` the cornerstones whose action it would change, exempt or not.
    """

    rule: Rule
    parent: str | None
    case: Mapping
    conflicts: tuple[Conflict, ...]
    exempt: frozenset[str] = field(default_factory=frozenset)

    @property
    def blocking(self) -> tuple[Conflict, ...]:
        """The conflicts not exempted: the change is refused while there are any."""
        return tuple(c for c in self.conflicts if c.owner not in self.exempt)


class KnowledgeBase:
    """A Ripple-Down Rules knowledge base over a :class:`FeatureSchema`.

    Build one with :func:`rdr_advice.load` / :func:`rdr_advice.loads` or
    :meth:`KnowledgeBase.empty`.
    """

    def __init__(self, *, schema: FeatureSchema, rules: Iterable[Rule] = (),
                 default: str | None = None, name: str | None = None, env: str | None = None,
                 path: str | None = None, warnings: Iterable = ()) -> None:
        if not isinstance(schema, FeatureSchema):
            raise RuleError(f"schema must be a FeatureSchema, got {type(schema).__name__}")
        self.schema = schema
        self.top_rules: list[Rule] = list(rules)
        if default is not None:
            schema.action_index(default)
        self.default = default
        self.name = name
        self.env = env
        self.path = path
        self.warnings = list(warnings)
        #: comment lines above the file's first declaration, kept by the formatter
        self.comments: list[str] = []
        self._recompile()

    @classmethod
    def empty(cls, schema: FeatureSchema, *, default: str | None = None, name: str | None = None,
              env: str | None = None) -> "KnowledgeBase":
        """A knowledge base with no rules (every case gets ``default``)."""
        return cls(schema=schema, default=default, name=name, env=env)

    # -- structure -------------------------------------------------------------------
    @property
    def rules(self) -> tuple[Rule, ...]:
        """Every rule, depth first in source order."""
        return self._rules

    def __len__(self) -> int:
        return len(self.rules)

    def rule(self, name: str) -> Rule:
        """The rule called ``name`` (``RuleError`` with a suggestion when none is)."""
        for r in self.rules:
            if r.name == name:
                return r
        from .errors import did_you_mean

        hint = did_you_mean(name, [r.name for r in self.rules])
        extra = f"; did you mean {hint!r}?" if hint else ""
        raise RuleError(f"no rule named {name!r}{extra}", suggestion=hint)

    def _block_of(self, parent: Rule | None) -> list[Rule]:
        return self.top_rules if parent is None else parent.children

    def _lineage(self, name: str) -> list[tuple[list[Rule], int]]:
        """(block, index) pairs from the top level down to the rule called ``name``."""

        def search(block, trail):
            for i, r in enumerate(block):
                here = trail + [(block, i)]
                if r.name == name:
                    return here
                found = search(r.children, here)
                if found:
                    return found
            return None

        found = search(self.top_rules, [])
        if not found:
            self.rule(name)  # raises
        return found

    def parent_of(self, name: str) -> Rule | None:
        """The rule whose exception ``name`` is (``None`` for a top-level rule)."""
        lineage = self._lineage(name)
        if len(lineage) == 1:
            return None
        block, i = lineage[-2]
        return block[i]

    def cornerstones(self) -> list[tuple[str, dict]]:
        """Every stored cornerstone case as ``(rule name, case)``."""
        return [(r.name, c) for r in self.rules for c in r.cases]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, KnowledgeBase):
            return NotImplemented
        return (self.schema == other.schema and self.default == other.default
                and self.name == other.name and self.env == other.env
                and self.top_rules == other.top_rules)

    __hash__ = None

    def copy(self) -> "KnowledgeBase":
        """An independent deep copy."""
        twin = KnowledgeBase(schema=self.schema, rules=_copy.deepcopy(self.top_rules),
                             default=self.default, name=self.name, env=self.env, path=self.path,
                             warnings=self.warnings)
        twin.comments = list(self.comments)
        return twin

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"<KnowledgeBase{label}: {len(self.rules)} rules, actions {list(self.schema.actions)}>"

    # -- compiled views --------------------------------------------------------------
    def _recompile(self) -> None:
        # every change of the tree ends here (refine, commit, remove, load): what is derived
        # from the tree is worked out again
        self._rules = tuple(r for top in self.top_rules for r in top.walk())
        conclusions = {}

        def conclude(block, path):
            for r in block:
                here = path + (r.name,)
                conclusions[id(r)] = Conclusion(r.action, r.name, here)
                conclude(r.children, here)

        def compile_block(block):
            return tuple((r.condition.compiled(), conclusions[id(r)], compile_block(r.children))
                         for r in block)

        conclude(self.top_rules, ())
        # A loop over blocks classifies until the tree has been used CHAIN_AFTER times; then
        # the chain of closures is compiled (see rdr_advice.inference), unless the tree is too
        # deep to chain. Refinement changes the tree and classifies a few cases in between,
        # which the loop does for less than a compilation costs.
        self._root_conclusion = Conclusion(self.default, None, ())
        self._conclusions = conclusions
        self._chain = None
        self._walks = 0
        self._compiled = compile_block(self.top_rules)
        self._read = tuple(sorted({f for r in self.rules for f in r.condition.features()},
                                  key=self.schema.names.index))
        self._batch_views: tuple | None = None  # made by the first batch classification

    def _batch_plan(self) -> tuple:
        """The tree as batch classification walks it (blocks of condition, features read,
        depth-first position, children) and the action index of each position (the root's
        last); worked out on first use after a change."""
        if self._batch_views is None:
            index = {a: i for i, a in enumerate(self.schema.actions)}
            positions = {id(r): k for k, r in enumerate(self.rules)}

            def batch_block(block):
                return tuple((r.condition, tuple(sorted(r.condition.features())),
                              positions[id(r)], batch_block(r.children)) for r in block)

            self._batch_views = (batch_block(self.top_rules), np.array(
                [index[r.action] if r.action is not None else -1 for r in self.rules]
                + [index[self.default] if self.default is not None else -1], dtype=np.int64))
        return self._batch_views

    # -- inference -------------------------------------------------------------------
    def classify(self, case: Mapping) -> Conclusion:
        """Classify one case (a dict of feature values); see the module docstring.

        Raises :class:`RuleError` naming the feature when a rule evaluated for the case reads a
        feature the case lacks, or one whose value has the wrong type (numpy scalars and ints
        are accepted for floats). Types are checked as each condition reads them, which keeps
        this fast; ranges and enum values are not checked here: ``kb.schema.check(case)``
        validates a whole case.
        """
        chain = self._chain
        try:
            return chain(case) if chain is not None else self._walk(case)
        except KeyError as err:
            raise RuleError(f"case is missing feature {err.args[0]!r}, which rule conditions "
                            "read") from None
        except TypeError:
            if not isinstance(case, Mapping):
                raise RuleError(f"a case is a mapping of feature names to values, got "
                                f"{type(case).__name__}") from None
            raise

    def _walk(self, case: Mapping) -> Conclusion:
        # inference by a loop over the compiled blocks: for a tree just changed, or one too
        # deep to chain
        self._walks += 1
        if self._walks == CHAIN_AFTER:
            conclusions = self._conclusions
            self._chain = compile_chain(self.top_rules, lambda r: conclusions[id(r)],
                                        self._root_conclusion)
        result = self._root_conclusion
        block = self._compiled
        while block:
            for test, conclusion, children in block:
                if test(case):
                    result, block = conclusion, children
                    break
            else:
                break
        return result

    def classify_batch(self, columns: Mapping[str, Iterable]) -> np.ndarray:
        """Classify many cases at once.

        ``columns`` maps each feature the rules read to a 1-D array (numbers, bools, enum values
        as their names). Returns an ``int64`` array of action indices in ``schema.actions``
        order, ``-1`` for no advice. Each rule's condition is evaluated only on the rows that
        reach it.
        """
        return self._batch_plan()[1][self.conclude_batch(columns)]

    @property
    def features_read(self) -> tuple[str, ...]:
        """The features some rule's condition reads, in schema order."""
        return self._read

    def conclude_batch(self, columns: Mapping[str, Iterable]) -> np.ndarray:
        """Per row, the position in :attr:`rules` (depth first) of the rule that concludes it,
        ``-1`` for the root. ``columns`` as for :meth:`classify_batch`, which maps these
        positions to actions."""
        encoded, rows = self.schema.encode_columns(columns, self._read)
        out = np.full(rows, -1, dtype=np.int64)
        self._classify_rows(self._batch_plan()[0], encoded, None, rows, out)
        return out

    def _classify_rows(self, block, columns, idx, rows, out) -> None:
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
                    self._classify_rows(children, columns, fired, fired.size, out)
            if not rest.size:
                return
            idx = rest

    def _concluding(self, case: Mapping) -> tuple[Rule | None, list[Rule]]:
        """The rule that concludes ``case`` (``None``: the root) and the rules that fired."""
        fired: list[Rule] = []
        block = self.top_rules
        last = None
        while block:
            for r in block:
                if r.condition.compiled()(case):  # callers pass checked cases
                    fired.append(r)
                    last, block = r, r.children
                    break
            else:
                break
        return last, fired

    def effective_condition(self, name: str) -> Condition:
        """The condition under which rule ``name`` is reached: the conditions on its path and the
        negations of the earlier siblings it is reached past."""
        parts: list[Condition] = []
        for block, i in self._lineage(name):
            parts.extend(Not(r.condition) for r in block[:i])
            parts.append(block[i].condition)
        return conjunction(parts)

    # -- validation ------------------------------------------------------------------
    def cornerstone_errors(self) -> list[RuleError]:
        """One error per cornerstone case that does not get its rule's action."""
        errors = []
        for r in self.rules:
            for k, case in enumerate(r.cases):
                got = self.classify(case)
                if got.action != r.action:
                    line, column = (r.case_positions[k] if k < len(r.case_positions)
                                    else (r.line, r.column))
                    by = f"rule {got.rule!r}" if got.rule else "the root (default)"
                    errors.append(RuleError(
                        f"cornerstone case of rule {r.name!r} gets {got.action or 'none'} from "
                        f"{by}, not {r.action or 'none'}", path=self.path, line=line,
                        column=column))
        return errors

    # -- knowledge acquisition -------------------------------------------------------
    def _as_condition(self, condition) -> Condition:
        if isinstance(condition, Condition):
            check_condition(condition)  # before features(), which recurses
            unknown = [f for f in condition.features() if f not in self.schema]
            if unknown:
                self.schema.feature(unknown[0])
            return condition
        from .language import parse_condition

        return parse_condition(condition, self.schema)

    def _as_action(self, action) -> str | None:
        if action is None or action == "none":
            return None
        if not isinstance(action, str):
            raise RuleError(f"an action is a name, got {action!r}")
        self.schema.action_index(action)
        return action

    def _fresh_name(self) -> str:
        taken = {r.name for r in self.rules}
        k = len(taken) + 1
        while f"rule_{k}" in taken:
            k += 1
        return f"rule_{k}"

    def propose(self, case: Mapping, action, condition, *, name: str | None = None,
                exempt: Iterable[str] = (), meta: Mapping | None = None) -> Proposal:
        """Work out what :meth:`refine` would do, without changing the knowledge base."""
        from .language import is_identifier

        case = self.schema.check(case)
        action = self._as_action(action)
        cond = self._as_condition(condition)
        holds = cond.compiled()  # the case is checked: its values have the schema's types
        if not holds(case):
            raise RuleError(f"condition '{cond.text()}' is false for the case; a new rule's "
                            "condition must hold for the case it is made for")
        name = name if name is not None else self._fresh_name()
        if not isinstance(name, str) or not is_identifier(name):
            raise RuleError(f"{name!r} is not a valid rule name (an identifier, not a reserved word)")
        if any(r.name == name for r in self.rules):
            raise DuplicateRuleName(name)
        exempt = frozenset(exempt)
        for owner in exempt:
            self.rule(owner)
        for key, value in (meta or {}).items():
            if not isinstance(key, str) or not is_identifier(key):
                raise RuleError(f"meta key {key!r} must be an identifier that is not a reserved "
                                "word (e.g. by, at, episode, interaction)")
            if isinstance(value, bool) or not isinstance(value, (str, int, float)):
                raise RuleError(f"meta value of {key!r} must be a string or a number, got {value!r}")
            if isinstance(value, str):
                check_string(value, f"meta value of {key!r}")
            else:
                finite_number(value, f"meta value of {key!r}")
        parent, fired = self._concluding(case)
        if len(fired) >= MAX_EXCEPT_DEPTH:
            raise RuleError(f"the new rule would be an exception {len(fired) + 1} levels deep, "
                            f"more than the limit of {MAX_EXCEPT_DEPTH}")
        current = parent.action if parent is not None else self.default
        if current == action:
            raise NothingToRefine(action, parent.name if parent is not None else None)
        new_rule = Rule(name, cond, action, cases=[case], meta=meta)
        # The new rule goes last in the parent's block, so it is tried exactly for the cases
        # that conclude at the parent today: a stored case changes action if and only if it
        # concludes there and the condition holds for it (the parent's action is not `action`,
        # checked above). No trial copy is needed; test_properties checks this against one.
        parent_name = parent.name if parent is not None else None
        conflicts = []
        for owner, stored in self.cornerstones():
            before = self.classify(stored)
            if before.rule == parent_name and holds(stored):
                conflicts.append(Conflict(owner, stored, before.action, action, name))
        return Proposal(new_rule, parent_name, case, tuple(conflicts), exempt)

    def commit(self, proposal: Proposal) -> Rule:
        """Apply a :class:`Proposal` with no blocking conflicts (see :meth:`refine`)."""
        if proposal.blocking:
            raise CornerstoneConflict(list(proposal.blocking))
        rule = proposal.rule
        for conflict in proposal.conflicts:
            owner = self.rule(conflict.owner)
            owner.cases = [c for c in owner.cases if c != conflict.case]
            owner.case_positions = []
            if conflict.case not in rule.cases:  # the new rule's own case may be one of them
                rule.cases.append(dict(conflict.case))
        parent = self.rule(proposal.parent) if proposal.parent is not None else None
        self._block_of(parent).append(rule)
        self._recompile()
        return rule

    def refine(self, case: Mapping, action, condition, *, name: str | None = None,
               exempt: Iterable[str] = (), meta: Mapping | None = None) -> Rule:
        """Add a rule that gives ``case`` the ``action`` (``None``/``"none"``: a stop rule).

        ``condition`` is rule-language text or a :class:`Condition`; it must hold for ``case``
        (else :class:`RuleError`). The rule joins the end of the exception block of the rule that
        concludes ``case`` today and stores ``case`` as its cornerstone. Raises
        :class:`CornerstoneConflict` listing each cornerstone whose action would change, unless
        the condition excludes it or its rule is in ``exempt`` (then the case moves to the new
        rule). ``meta`` is the rule's provenance (e.g. ``{"by": "alice", "episode": 3}``). A
        refused change leaves the knowledge base as it was. Returns the new :class:`Rule`.
        """
        return self.commit(self.propose(case, action, condition, name=name, exempt=exempt,
                                        meta=meta))

    def remove(self, name: str) -> Rule:
        """Remove rule ``name`` and its exceptions (used by undo); returns it."""
        block, i = self._lineage(name)[-1]
        removed = block.pop(i)
        self._recompile()
        return removed

    # -- helping the expert ------------------------------------------------------------
    def difference(self, case: Mapping) -> list[Difference]:
        """Difference lists between ``case`` and the cornerstone(s) of the rule that concludes
        it, or of its nearest ancestor that has any (empty when none on the path has one)."""
        case = self.schema.check(case, strict_range=False)
        _, fired = self._concluding(case)
        for r in reversed(fired):
            if r.cases:
                return [Difference(r.name, stored, tuple(
                    FeatureDifference(f, case[f], stored[f]) for f in self.schema.names))
                    for stored in r.cases]
        return []

    def suggest_conditions(self, case: Mapping, action, *, limit: int = 20) -> list[Suggestion]:
        """Ranked candidate conditions for a rule giving ``case`` the ``action``.

        Each holds for ``case``; the ones that exclude the most conflicting cornerstones come
        first, then the simplest. At most ``limit`` (default 20, as OpenRDR).
        """
        case = self.schema.check(case)
        action = self._as_action(action)
        try:
            conflicts = self.propose(case, action, TRUE, name="_suggest_probe").conflicts
        except NothingToRefine:
            return []
        others = [c.case for c in conflicts]
        candidates: dict[str, Condition] = {}
        for feat in self.schema.features:
            value = case[feat.name]
            if feat.kind == "bool":
                cond = BoolFeature(feat.name) if value else Not(BoolFeature(feat.name))
                candidates[cond.text()] = cond
            elif feat.kind == "enum":
                codes = {v: i for i, v in enumerate(feat.values)}
                cond = Comparison((_ref(feat.name), value), ("==",), codes)
                candidates[cond.text()] = cond
            else:
                thresholds = set()
                for other in others:
                    o = other[feat.name]
                    if o != value:
                        mid = _nice_between(value, o)
                        thresholds.add(("<" if value < o else ">", mid))
                if not others:
                    thresholds.update({("<=", _nice_towards(value, feat.high)),
                                       (">=", _nice_towards(value, feat.low))})
                for op, t in thresholds:
                    t = int(t) if feat.kind == "int" and float(t).is_integer() else float(t)
                    cond = Comparison((_ref(feat.name), t), (op,))
                    if cond.holds(case):
                        candidates[cond.text()] = cond
        ranked = []
        for cond in candidates.values():
            excluded = tuple(c.owner for c in conflicts if not cond.holds(c.case))
            ranked.append(Suggestion(cond, excluded, len(conflicts) - len(excluded)))
        ranked.sort(key=lambda s: (-len(s.excludes), len(s.text), s.text))
        return ranked[:limit]

    # -- text ------------------------------------------------------------------------
    def dumps(self) -> str:
        """The canonical text (``loads(kb.dumps()) == kb``; formatting is idempotent)."""
        from .language import format_kb

        return format_kb(self)

    def save(self, path: str | Path) -> None:
        """Write the canonical text to ``path`` atomically."""
        from .store import atomic_write_text

        atomic_write_text(path, self.dumps())
        self.path = str(path)


def _ref(name: str):
    from .conditions import FeatureRef

    return FeatureRef(name)


def _nice_towards(value: float, bound: float) -> float:
    """The shortest number from ``value`` towards ``bound`` (inclusive of ``value``)."""
    lo, hi = min(value, bound), max(value, bound)
    for digits in range(0, 12):
        rounded = round(value, digits)
        candidates = (rounded, rounded + 10.0 ** -digits, rounded - 10.0 ** -digits)
        for c in candidates:
            c = round(c, digits) + 0.0  # no -0.0
            if lo <= c <= hi and (c >= value if bound >= value else c <= value):
                return c
    return value


def _nice_between(a: float, b: float) -> float:
    """A short number strictly between ``a`` and ``b`` (the midpoint, rounded if possible)."""
    lo, hi = min(a, b), max(a, b)
    mid = (lo + hi) / 2
    for digits in range(0, 12):
        rounded = round(mid, digits)
        if lo < rounded < hi:
            return rounded
    return mid


# re-exported for formatting in messages
_ = (Literal, Membership, format_value)
