"""Single-classification Ripple-Down Rules over named features.

The root concludes the knowledge base's ``default`` (``None``: no advice). Its exceptions are
the top-level rules; each rule's exceptions are the rules of its ``except { }`` block.

Inference (:meth:`KnowledgeBase.classify`): in a block, the first rule whose condition holds
concludes and its own exceptions are tried next; when no rule of a block holds, the last rule
that concluded stands. A rule that concludes ``None`` is a stop rule (no advice where it
concludes).

Knowledge acquisition (:meth:`KnowledgeBase.refine`): a new rule for a case goes at the end of
the exception block of the rule that concludes the case (the root's block when none does), so it
is tried exactly where the case falls through today; a stored cornerstone case whose action
would change (it concludes at the parent and the condition holds for it) conflicts, and the
change is refused with :class:`~rdr_advice.errors.CornerstoneConflict` unless the condition
excludes the case or its rule is exempted (an exempted case moves to the new rule as its
cornerstone).

The tree is immutable (:class:`Rule`); every change is an object that reverts
(:mod:`rdr_advice.changes`), and every executor of inference lives in the compiled view
(:attr:`KnowledgeBase.compiled`, :mod:`rdr_advice.compiled`), dropped by each change.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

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
from .changes import AddCornerstone, AddRule, Change, MovedCases, RemoveCornerstone, RemoveRule
from .compiled import CHAIN_AFTER, CompiledView, Conclusion
from .errors import (Conflict, CornerstoneConflict, DuplicateRuleName, NothingToRefine,
                     ReadOnlyError, RuleError, suggestion)
from .limits import MAX_EXCEPT_DEPTH, check_condition, check_string, finite_number
from .schema import FeatureSchema

__all__ = [
    "Rule",
    "Conclusion",
    "KnowledgeBase",
    "Difference",
    "FeatureDifference",
    "Suggestion",
    "Proposal",
]


def _frozen_case(case: Mapping) -> Mapping:
    return MappingProxyType(dict(case))


class Rule:
    """One rule: ``rule NAME: if CONDITION then ACTION`` with cornerstone ``cases``, provenance
    ``meta`` and exception ``children``.

    ``line``/``column`` give the rule's place in its source file (0 for rules made in code),
    ``case_positions`` those of its cases, ``comments`` the comment lines the formatter keeps
    with it (text after ``#``; not compared). Equality is structural and ignores positions.

    A rule is immutable: its fields cannot be set, ``children``, ``cases``, ``case_positions``
    and ``comments`` are tuples and each case and ``meta`` a read-only mapping (setting raises
    :class:`~rdr_advice.errors.ReadOnlyError`). A knowledge base changes its rules only through
    its changes (:meth:`KnowledgeBase.add_rule` and the others), which revert.
    """

    __slots__ = ("name", "condition", "action", "cases", "children", "meta", "line", "column",
                 "case_positions", "comments")

    def __init__(self, name: str, condition: Condition, action: str | None, *,
                 cases: Iterable[Mapping] = (), children: Iterable["Rule"] = (),
                 meta: Mapping | None = None, line: int = 0, column: int = 0,
                 case_positions: Iterable[tuple[int, int]] = (),
                 comments: Iterable[str] = ()) -> None:
        children = tuple(children)
        for child in children:
            if not isinstance(child, Rule):
                raise RuleError(f"a rule's exceptions are rules, got {type(child).__name__}")
        self._set(name=name, condition=condition, action=action,
                      cases=tuple(_frozen_case(c) for c in cases), children=children,
                      meta=MappingProxyType(dict(meta or {})), line=line, column=column,
                      case_positions=tuple(tuple(p) for p in case_positions),
                      comments=tuple(comments))

    def _set(self, **fields) -> None:
        # fields are set here only: by the constructor, and by the parser for the comments of
        # a rule it has just made (comments are not compared and do not classify)
        for key, value in fields.items():
            object.__setattr__(self, key, value)

    def _with(self, **fields) -> "Rule":
        """A new rule with ``fields`` replaced (a knowledge base's changes copy the path from
        the top to what they change; everything else is shared, being immutable)."""
        twin = object.__new__(Rule)
        for key in Rule.__slots__:
            object.__setattr__(twin, key, fields[key] if key in fields else getattr(self, key))
        return twin

    def __setattr__(self, key, value) -> None:
        raise ReadOnlyError(f"rule {self.name!r} is immutable (cannot set {key!r}); change a "
                            "knowledge base through its changes (refine, add_rule, remove_rule, "
                            "add_cornerstone, remove_cornerstone)")

    def __delattr__(self, key) -> None:
        self.__setattr__(key, None)

    def __reduce__(self):
        return (_restore_rule, (self.name, self.condition, self.action,
                                [dict(c) for c in self.cases], self.children, dict(self.meta),
                                self.line, self.column, self.case_positions, self.comments))

    def __copy__(self) -> "Rule":
        return self

    def __deepcopy__(self, memo) -> "Rule":
        return self  # immutable and never changed in place: knowledge bases share rules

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

    __hash__ = None  # compared by structure

    def __repr__(self) -> str:
        return f"Rule({self.name!r}: if {self.condition.text()} then {self.action or 'none'})"

    def header(self) -> str:
        """``rule NAME: if CONDITION then ACTION``."""
        return f"rule {self.name}: if {self.condition.text()} then {self.action or 'none'}"


def _restore_rule(name, condition, action, cases, children, meta, line, column,
                  case_positions, comments) -> Rule:
    return Rule(name, condition, action, cases=cases, children=children, meta=meta, line=line,
                column=column, case_positions=case_positions, comments=comments)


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

    #: single-case classifications answered by the loop after a change, before the tree is
    #: compiled into a chain of closures (see :mod:`rdr_advice.compiled`)
    chain_after = CHAIN_AFTER

    def __init__(self, *, schema: FeatureSchema, rules: Iterable[Rule] = (),
                 default: str | None = None, name: str | None = None, env: str | None = None,
                 path: str | None = None, warnings: Iterable = ()) -> None:
        if not isinstance(schema, FeatureSchema):
            raise RuleError(f"schema must be a FeatureSchema, got {type(schema).__name__}")
        self.schema = schema
        top = tuple(rules)
        for rule in top:
            if not isinstance(rule, Rule):
                raise RuleError(f"a knowledge base's rules are Rule objects, got "
                                f"{type(rule).__name__}")
        if default is not None:
            schema.action_index(default)
        self.default = default
        self.name = name
        self.env = env
        self.path = path
        self.warnings = list(warnings)
        #: comment lines above the file's first declaration, kept by the formatter
        self.comments: list[str] = []
        self._set_top(top)

    @classmethod
    def empty(cls, schema: FeatureSchema, *, default: str | None = None, name: str | None = None,
              env: str | None = None) -> "KnowledgeBase":
        """A knowledge base with no rules (every case gets ``default``)."""
        return cls(schema=schema, default=default, name=name, env=env)

    # -- structure -------------------------------------------------------------------
    @property
    def top_rules(self) -> tuple[Rule, ...]:
        """The top-level rules (the root's exceptions), a tuple: the tree changes only through
        the knowledge base's changes."""
        return self._top

    @property
    def rules(self) -> tuple[Rule, ...]:
        """Every rule, depth first in source order."""
        return self.compiled.rules

    def __len__(self) -> int:
        return len(self.rules)

    def rule(self, name: str) -> Rule:
        """The rule called ``name`` (``RuleError`` with a suggestion when none is)."""
        view = self.compiled
        k = view.by_name.get(name) if isinstance(name, str) else None
        if k is not None:
            return view.rules[k]
        hint, extra = suggestion(str(name), view.names)
        raise RuleError(f"no rule named {name!r}{extra}", suggestion=hint)

    def _position(self, name: str) -> int:
        self.rule(name)  # raises for an unknown name
        return self.compiled.by_name[name]

    def _lineage(self, name: str) -> list[tuple[tuple[Rule, ...], int]]:
        """(block, index) pairs from the top level down to the rule called ``name``."""
        out, block = [], self._top
        for i in self.compiled.trail(self._position(name)):
            out.append((block, i))
            block = block[i].children
        return out

    def parent_of(self, name: str) -> Rule | None:
        """The rule whose exception ``name`` is (``None`` for a top-level rule)."""
        view = self.compiled
        parent = view.parents[self._position(name)]
        return view.rules[parent] if parent >= 0 else None

    def cornerstones(self) -> list[tuple[str, dict]]:
        """Every stored cornerstone case as ``(rule name, case)`` (the cases as new dicts)."""
        return [(r.name, dict(c)) for r in self.rules for c in r.cases]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, KnowledgeBase):
            return NotImplemented
        return (self.schema == other.schema and self.default == other.default
                and self.name == other.name and self.env == other.env
                and self.top_rules == other.top_rules)

    __hash__ = None

    def copy(self) -> "KnowledgeBase":
        """An independent copy (rules are immutable, so the copies share them)."""
        twin = KnowledgeBase(schema=self.schema, rules=self._top, default=self.default,
                             name=self.name, env=self.env, path=self.path,
                             warnings=self.warnings)
        twin.comments = list(self.comments)
        return twin

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_view"] = None  # closures: made again on first use
        return state

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"<KnowledgeBase{label}: {len(self.rules)} rules, actions {list(self.schema.actions)}>"

    # -- the compiled view -----------------------------------------------------------
    def _set_top(self, top: tuple[Rule, ...]) -> None:
        # every change of the tree ends here (construction, and each change's apply and
        # revert): what is derived from the tree is dropped, and made again on first use
        self._top = top
        self._view = None

    @property
    def compiled(self) -> CompiledView:
        """The compiled view of the tree (:mod:`rdr_advice.compiled`): every executor of
        inference and the cell tables, made on first use after a change."""
        view = self._view
        if view is None:
            view = self._view = CompiledView(self._top, self.schema, self.default,
                                             chain_after=self.chain_after)
        return view

    # -- inference -------------------------------------------------------------------
    def classify(self, case: Mapping) -> Conclusion:
        """Classify one case (a dict of feature values); see the module docstring.

        Raises :class:`RuleError` naming the feature when a rule evaluated for the case reads a
        feature the case lacks, or one whose value has the wrong type (numpy scalars and ints
        are accepted for floats). Types are checked as each condition reads them, which keeps
        this fast; ranges and enum values are not checked here: ``kb.schema.check(case)``
        validates a whole case.
        """
        view = self._view
        if view is None:
            view = self.compiled
        try:
            return view.classify(case)
        except KeyError as err:
            raise self.schema.missing_feature(case, err.args[0], "which rule conditions read"
                                              ) from None
        except TypeError:
            if not isinstance(case, Mapping):
                raise RuleError(f"a case is a mapping of feature names to values, got "
                                f"{type(case).__name__}") from None
            raise

    def classify_batch(self, columns: Mapping[str, Iterable]) -> np.ndarray:
        """Classify many cases at once.

        ``columns`` maps each feature the rules read to a 1-D array (numbers, bools, enum values
        as their names). Returns an ``int64`` array of action indices in ``schema.actions``
        order, ``-1`` for no advice. Each rule's condition is evaluated only on the rows that
        reach it.
        """
        return self.compiled.classify_batch(columns)

    @property
    def features_read(self) -> tuple[str, ...]:
        """The features some rule's condition reads, in schema order."""
        return self.compiled.features_read

    def conclude_batch(self, columns: Mapping[str, Iterable]) -> np.ndarray:
        """Per row, the position in :attr:`rules` (depth first) of the rule that concludes it,
        ``-1`` for the root. ``columns`` as for :meth:`classify_batch`, which maps these
        positions to actions."""
        return self.compiled.conclude_batch(columns)

    def _concluding(self, case: Mapping) -> tuple[Rule | None, list[Rule]]:
        """The rule that concludes ``case`` (``None``: the root) and the rules that fired."""
        view = self.compiled
        fired = view.fired(view.position(case))  # callers pass checked cases
        return (fired[-1] if fired else None), fired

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
        """One error per cornerstone case that does not get its rule's action.

        When the case fails the condition of its own rule, or of a rule the rule is an
        exception of, the error says so, with the case's values of the features that condition
        reads; otherwise (another rule takes the case first, or an exception of the rule
        concludes differently) it names the rule that concludes the case.
        """
        errors = []
        for r in self.rules:
            for k, case in enumerate(r.cases):
                got = self.classify(case)
                if got.action != r.action:
                    line, column = (r.case_positions[k] if k < len(r.case_positions)
                                    else (r.line, r.column))
                    errors.append(RuleError(self._cornerstone_problem(r, case, got),
                                            path=self.path, line=line, column=column))
        return errors

    def _cornerstone_problem(self, rule: Rule, case: Mapping, got: Conclusion) -> str:
        """Why the cornerstone ``case`` of ``rule`` gets ``got``, not the rule's action."""
        what = f"cornerstone case of rule {rule.name!r}"
        lineage = [block[i] for block, i in self._lineage(rule.name)]
        for depth, owner in enumerate(lineage):
            if not owner.condition.holds(case):
                values = ", ".join(f"{n} = {format_value(case[n])}"
                                   for n in self.schema.names if n in owner.condition.features())
                up = len(lineage) - 1 - depth
                text = f"'{owner.condition.text()}'"
                whose = (f"its condition {text}" if up == 0 else
                         f"the condition {text} of its {'parent' if up == 1 else 'ancestor'} "
                         f"rule {owner.name!r}")
                return f"{what} does not satisfy {whose}" + (f" ({values})" if values else "")
        by = f"rule {got.rule!r}" if got.rule else "the root (default)"
        return f"{what} gets {got.action or 'none'} from {by}, not {rule.action or 'none'}"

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
        """Apply a :class:`Proposal` with no blocking conflicts (see :meth:`refine`); returns
        the new rule (:meth:`apply` returns the change)."""
        return self.apply(proposal).rule

    def apply(self, proposal: Proposal) -> AddRule:
        """Apply a :class:`Proposal` with no blocking conflicts; returns the :class:`AddRule`
        change (``change.revert()`` takes it back)."""
        if not isinstance(proposal, Proposal):
            raise RuleError(f"apply takes a Proposal (from propose), got "
                            f"{type(proposal).__name__}")
        if proposal.blocking:
            raise CornerstoneConflict(list(proposal.blocking))
        if proposal.rule.name in self.compiled.by_name:
            raise DuplicateRuleName(proposal.rule.name)
        rule = proposal.rule
        top = self._top
        moved: dict[str, MovedCases] = {}
        taken = list(rule.cases)
        for conflict in proposal.conflicts:
            owner = self.rule(conflict.owner)
            if conflict.owner not in moved:
                moved[conflict.owner] = MovedCases(conflict.owner, owner.cases,
                                                   owner.case_positions, ())
            if conflict.case not in taken:  # the new rule's own case may be one of them
                taken.append(conflict.case)
        for name, m in moved.items():
            gone = [c for c in proposal.conflicts if c.owner == name]
            after = tuple(c for c in m.before if all(c != g.case for g in gone))
            moved[name] = MovedCases(name, m.before, m.positions, after)
            top = self._replace(top, name, lambda r, after=after: r._with(cases=after,
                                                                         case_positions=()))
        if len(taken) != len(rule.cases):
            rule = Rule(rule.name, rule.condition, rule.action, cases=taken, meta=rule.meta)
        parent = proposal.parent
        index = len(self.rule(parent).children) if parent is not None else len(self._top)
        self._edit(self._insert(top, parent, index, rule))
        return AddRule(self, rule, parent, index, tuple(moved.values()))

    def add_rule(self, case: Mapping, action, condition, *, name: str | None = None,
                 exempt: Iterable[str] = (), meta: Mapping | None = None) -> AddRule:
        """:meth:`refine`, returning the :class:`AddRule` change instead of the rule."""
        return self.apply(self.propose(case, action, condition, name=name, exempt=exempt,
                                       meta=meta))

    def refine(self, case: Mapping, action, condition, *, name: str | None = None,
               exempt: Iterable[str] = (), meta: Mapping | None = None) -> Rule:
        """Add a rule that gives ``case`` the ``action`` (``None``/``"none"``: a stop rule).

        ``condition`` is rule-language text or a :class:`Condition`; it must hold for ``case``
        (else :class:`RuleError`). The rule joins the end of the exception block of the rule that
        concludes ``case`` today and stores ``case`` as its cornerstone. Raises
        :class:`CornerstoneConflict` listing each cornerstone whose action would change, unless
        the condition excludes it or its rule is in ``exempt`` (then the case moves to the new
        rule). ``meta`` is the rule's provenance (e.g. ``{"by": "alice", "episode": 3}``). A
        refused change leaves the knowledge base as it was. Returns the new :class:`Rule`
        (:meth:`add_rule` returns the change).
        """
        return self.add_rule(case, action, condition, name=name, exempt=exempt, meta=meta).rule

    def remove(self, name: str) -> Rule:
        """Remove rule ``name`` and its exceptions; returns it (:meth:`remove_rule` returns the
        change)."""
        return self.remove_rule(name).rule

    def remove_rule(self, name: str) -> RemoveRule:
        """Remove rule ``name`` and its exceptions; returns the :class:`RemoveRule` change."""
        view = self.compiled
        k = self._position(name)
        parent = view.parents[k]
        change = RemoveRule(self, view.rules[k], view.names[parent] if parent >= 0 else None,
                            view.slots[k])
        self._edit(self._remove(self._top, name))
        return change

    def add_cornerstone(self, name: str, case: Mapping) -> AddCornerstone:
        """Add ``case`` (checked against the schema) as the last cornerstone case of rule
        ``name``; returns the :class:`AddCornerstone` change. ``cornerstone_errors`` reports a
        case that does not get the rule's action."""
        rule = self.rule(name)
        case = MappingProxyType(self.schema.check(case))
        change = AddCornerstone(self, name, case, rule.case_positions)
        self._edit(self._replace(self._top, name, lambda r: r._with(
            cases=r.cases + (case,), case_positions=())))
        return change

    def remove_cornerstone(self, name: str, case: Mapping) -> RemoveCornerstone:
        """Remove the (first) cornerstone case of rule ``name`` equal to ``case``; returns the
        :class:`RemoveCornerstone` change."""
        rule = self.rule(name)
        for i, stored in enumerate(rule.cases):
            if stored == case:
                break
        else:
            raise RuleError(f"rule {name!r} has no cornerstone case {dict(case)!r}")
        change = RemoveCornerstone(self, name, stored, i, rule.case_positions)
        self._edit(self._replace(self._top, name, lambda r: r._with(
            cases=r.cases[:i] + r.cases[i + 1:], case_positions=())))
        return change

    def revert(self, change: Change) -> None:
        """Take back ``change`` (one of this knowledge base's changes): the tree is exactly as
        it was before it. Refused with :class:`RuleError`, changing nothing, when a later
        change touched what it would put back."""
        if not isinstance(change, Change):
            raise RuleError(f"revert takes a change (from add_rule, remove_rule, ...), got "
                            f"{type(change).__name__}")
        if change.kb is not self:
            raise RuleError("the change was made to another knowledge base")
        change._revert(self)

    # -- the tree's paths (changes rebuild the path from the top to what they change) -------
    def _edit(self, top: tuple[Rule, ...]) -> None:
        self._set_top(top)

    def _rebuild(self, top, trail, edit):
        """``top`` with the block at the end of ``trail`` (block indices, as
        ``compiled.trail`` gives them; empty: the top level) replaced by ``edit(block)``."""
        if not trail:
            return edit(top)
        i = trail[0]
        rule = top[i]
        return top[:i] + (rule._with(children=self._rebuild(rule.children, trail[1:], edit)),) \
            + top[i + 1:]

    def _replace(self, top, name: str, make) -> tuple[Rule, ...]:
        trail = self.compiled.trail(self._position(name))
        i = trail[-1]
        return self._rebuild(top, trail[:-1],
                             lambda block: block[:i] + (make(block[i]),) + block[i + 1:])

    def _remove(self, top, name: str) -> tuple[Rule, ...]:
        trail = self.compiled.trail(self._position(name))
        i = trail[-1]
        return self._rebuild(top, trail[:-1], lambda block: block[:i] + block[i + 1:])

    def _insert(self, top, parent: str | None, index: int, rule: Rule) -> tuple[Rule, ...]:
        trail = [] if parent is None else self.compiled.trail(self._position(parent))
        if parent is None:
            return top[:index] + (rule,) + top[index:]
        return self._rebuild(top, trail, lambda block: block[:index] + (rule,) + block[index:])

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
