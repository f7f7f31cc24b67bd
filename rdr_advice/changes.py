"""Changes of a knowledge base's rule tree: each is an object that was applied and reverts.

The tree is immutable (:class:`~rdr_advice.rdr.Rule`); a knowledge base changes only through
the methods that make these objects (each applies its change and returns it):

==================================================  =========================================
method                                              change
==================================================  =========================================
:meth:`~rdr_advice.rdr.KnowledgeBase.add_rule`,     :class:`AddRule`: a new rule at the end of
:meth:`~rdr_advice.rdr.KnowledgeBase.apply`         a block, with the exempted cornerstone
                                                    cases moved to it
:meth:`~rdr_advice.rdr.KnowledgeBase.remove_rule`   :class:`RemoveRule`: a rule and its
                                                    exceptions
:meth:`~rdr_advice.rdr.KnowledgeBase.add_cornerstone`     :class:`AddCornerstone`
:meth:`~rdr_advice.rdr.KnowledgeBase.remove_cornerstone`  :class:`RemoveCornerstone`
==================================================  =========================================

(``refine``, ``commit`` and ``remove`` are the same changes, returning the rule.)

``change.revert()`` (or ``kb.revert(change)``) puts the tree back exactly as it was before the
change: the same rules in the same places, with the same cases and case positions. It is
refused with :class:`~rdr_advice.errors.RuleError`, changing nothing, when a later change
touched what it would put back (revert that one first); the trainer's session stacks the
changes and undoes the last.

A change is applied by rebuilding the path from the top level to what it changes (new
:class:`~rdr_advice.rdr.Rule` objects there, everything else shared), and the knowledge base
drops its compiled view (:mod:`rdr_advice.compiled`) in one place whenever its tree changes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from .errors import RuleError

__all__ = ["Change", "AddRule", "RemoveRule", "AddCornerstone", "RemoveCornerstone",
           "MovedCases"]


@dataclass(frozen=True, eq=False)
class Change:
    """A change applied to ``kb`` (see the module docstring)."""

    kb: object = field(repr=False)

    def revert(self) -> None:
        """Put the knowledge base back as it was before this change."""
        self.kb.revert(self)

    def _revert(self, kb) -> None:  # pragma: no cover - every change defines it
        raise NotImplementedError


@dataclass(frozen=True)
class MovedCases:
    """The cornerstone cases of rule ``owner`` before and after a change that took some away
    (``positions``: their source positions before)."""

    owner: str
    before: tuple
    positions: tuple
    after: tuple


@dataclass(frozen=True, eq=False)
class AddRule(Change):
    """Rule ``rule`` was added at ``index`` of the exception block of ``parent`` (``None``: the
    top level); ``moved`` the cornerstone cases it took from other rules (exempted
    conflicts)."""

    rule: object = None
    parent: str | None = None
    index: int = 0
    moved: tuple[MovedCases, ...] = ()

    def _revert(self, kb) -> None:
        current = kb.rule(self.rule.name)
        if current is not self.rule and (current.children or current != self.rule):
            raise RuleError(f"rule {self.rule.name!r} changed since it was added (it has "
                            "exceptions or other cases, or another rule took its name); revert "
                            "those changes first")
        for moved in self.moved:
            if tuple(kb.rule(moved.owner).cases) != moved.after:
                raise RuleError(f"the cornerstone cases of rule {moved.owner!r} changed since "
                                f"rule {self.rule.name!r} was added; revert those changes first")
        top = kb._top
        for m in self.moved:  # first: replacing rules keeps the places the view knows
            top = kb._replace(top, m.owner, lambda r, m=m: r._with(cases=m.before,
                                                                     case_positions=m.positions))
        kb._edit(kb._remove(top, self.rule.name))


@dataclass(frozen=True, eq=False)
class RemoveRule(Change):
    """Rule ``rule`` (with its exceptions) was removed from ``index`` of the exception block of
    ``parent`` (``None``: the top level)."""

    rule: object = None
    parent: str | None = None
    index: int = 0

    def _revert(self, kb) -> None:
        taken = {r.name for r in self.rule.walk()} & set(kb.compiled.by_name)
        if taken:
            raise RuleError(f"cannot put rule {self.rule.name!r} back: the knowledge base has "
                            f"rules named {sorted(taken)} now; revert those changes first")
        kb._edit(kb._insert(kb._top, self.parent, self.index, self.rule))


@dataclass(frozen=True, eq=False)
class AddCornerstone(Change):
    """``case`` was added as the last cornerstone case of rule ``rule``."""

    rule: str = ""
    case: Mapping = field(default_factory=dict)
    positions: tuple = ()

    def _revert(self, kb) -> None:
        current = kb.rule(self.rule)
        if not current.cases or current.cases[-1] != self.case:
            raise RuleError(f"the cornerstone cases of rule {self.rule!r} changed since the case "
                            "was added; revert those changes first")
        kb._edit(kb._replace(kb._top, self.rule, lambda r: r._with(
            cases=r.cases[:-1], case_positions=self.positions)))


@dataclass(frozen=True, eq=False)
class RemoveCornerstone(Change):
    """The cornerstone case ``case`` was removed from ``index`` of rule ``rule``'s cases."""

    rule: str = ""
    case: Mapping = field(default_factory=dict)
    index: int = 0
    positions: tuple = ()

    def _revert(self, kb) -> None:
        current = kb.rule(self.rule)
        if self.index > len(current.cases):
            raise RuleError(f"the cornerstone cases of rule {self.rule!r} changed since the case "
                            "was removed; revert those changes first")
        kb._edit(kb._replace(kb._top, self.rule, lambda r: r._with(
            cases=r.cases[:self.index] + (self.case,) + r.cases[self.index:],
            case_positions=self.positions)))
