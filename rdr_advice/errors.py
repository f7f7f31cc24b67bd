"""The error hierarchy of rdr-advice.

Every error the library raises derives from :class:`RdrAdviceError` and also from the matching
builtin, so ``except ValueError`` keeps working for callers that do not know this library.

Positioned errors (:class:`RuleError` and its subclasses) carry ``path``, ``line`` and ``column``
(1-based; ``0`` when unknown) and print as ``PATH:LINE:COL: error: MESSAGE``, the format of
compilers, so editors can jump to the place. What is unknown is left out rather than faked:
``PATH: error: MESSAGE`` without a position (a missing file), ``error: MESSAGE`` for an error
that no text caused (a bad argument to :meth:`KnowledgeBase.refine`).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from .wording import counted

__all__ = [
    "RdrAdviceError",
    "ConfigError",
    "PathError",
    "ConfigFileError",
    "RuleError",
    "RuleSyntaxError",
    "CornerstoneConflict",
    "DuplicateRuleName",
    "NothingToRefine",
    "Conflict",
    "ReadOnlyError",
    "did_you_mean", "suggestion",
    "draw_caret",
]


class RdrAdviceError(Exception):
    """Root of every error raised by rdr-advice."""


class ConfigError(RdrAdviceError, ValueError):
    """A parameter, option or configuration value is invalid."""


class PathError(ConfigError):
    """A file or folder cannot be used as it is: a damaged or foreign file that the library
    reads back (an experiment's manifest or run record, a DQN checkpoint) or a folder that
    another process holds.

    ``path`` names it and ``message`` says what is wrong and what to do; ``str(err)`` is
    ``PATH: error: MESSAGE``, the format of :class:`RuleError` without a position.
    """

    def __init__(self, path, message: str) -> None:
        super().__init__(message)
        self.path = str(path)
        self.message = message

    def __str__(self) -> str:
        return f"{self.path}: error: {self.message}"

    def caret(self) -> str:
        """The offending line with a caret under the column (``""``: no position is known)."""
        return ""


class _Located:
    """What an error located in a text says of where: ``path``, ``line`` and ``column``
    (1-based; ``line`` 0 when unknown) and ``source_line``; ``str(err)`` is
    ``PATH:LINE:COL: error: MESSAGE``, ``PATH: error: MESSAGE`` without a position and
    ``error: MESSAGE`` without a path either (text from no file is ``<string>``)."""

    path: str | None
    message: str
    line: int = 0
    column: int = 0
    source_line: str | None = None

    def __str__(self) -> str:
        return f"{self.location()}error: {self.message}"

    def location(self) -> str:
        """``PATH:LINE:COL: `` with what is known of it (``""`` when nothing is)."""
        where = self.path or ""
        if self.line > 0:
            where = f"{where or '<string>'}:{self.line}:{self.column}"
        return f"{where}: " if where else ""

    def caret(self) -> str:
        """The source line and a caret under the column (empty when the line is unknown); see
        :func:`draw_caret`."""
        return draw_caret(self.source_line, self.column)


class ConfigFileError(_Located, PathError):
    """A configuration file the user wrote (an experiment's grid) that is not valid TOML, or
    whose settings are wrong.

    ``line`` and ``column`` (1-based; ``0`` when unknown) locate the offending key or value,
    ``source_line`` holds that line of the file and ``suggestion`` a close match of a misspelt
    name; ``str(err)`` is ``PATH:LINE:COL: error: MESSAGE`` (``PATH: error: MESSAGE`` without a
    position), as for :class:`RuleError`.
    """

    def __init__(self, path, message: str, *, line: int = 0, column: int = 0,
                 source_line: str | None = None, suggestion: str | None = None) -> None:
        super().__init__(path, message)
        self.line = int(line)
        self.column = int(column)
        self.source_line = source_line
        self.suggestion = suggestion


class RuleError(_Located, RdrAdviceError, ValueError):
    """An error in a rule file, a rule, a condition or a case.

    ``str(err)`` is ``PATH:LINE:COL: error: MESSAGE``, ``PATH: error: MESSAGE`` when the position
    is unknown (``line`` 0) and ``error: MESSAGE`` when ``path`` is ``None`` too (the error came
    from no text; the parser names text from no file ``<string>``). ``source_line`` holds the
    offending line of the source text when it is known, so a front end can draw a caret under
    ``column``. ``warnings`` holds the warnings found in the same text before it was refused
    (:class:`~rdr_advice.language.RuleWarning`, in source order), so a front end can show
    everything in one pass; it is empty for errors that no parse raised.
    """

    warnings: tuple = ()

    def __init__(
        self,
        message: str,
        *,
        path: str | None = None,
        line: int = 0,
        column: int = 0,
        source_line: str | None = None,
        suggestion: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.path = path or None
        self.line = int(line)
        self.column = int(column)
        self.source_line = source_line
        self.suggestion = suggestion

    def with_location(self, *, path: str | None = None, text: str | None = None) -> "RuleError":
        """Return this error with ``path`` set and ``source_line`` filled in from ``text``."""
        if path is not None:
            self.path = path
        if text is not None and self.line > 0:
            lines = text.split("\n")
            if self.line <= len(lines):
                self.source_line = lines[self.line - 1]
        return self



def draw_caret(source_line: str | None, column: int) -> str:
    """``source_line`` and, below it, a caret under ``column`` (1-based); ``""`` when the line
    or the column is unknown. Errors and warnings are drawn with it.

    A line longer than ``CARET_WIDTH`` characters is cut to a window around the column, with
    ``...`` where it was cut.
    """
    if source_line is None or column <= 0:
        return ""
    line = source_line
    if len(line) > CARET_WIDTH:
        start = max(0, min(column - 1 - CARET_WIDTH // 2, len(line) - CARET_WIDTH))
        head = "..." if start > 0 else ""
        tail = "..." if start + CARET_WIDTH < len(line) else ""
        line = head + line[start:start + CARET_WIDTH] + tail
        column = column - start + len(head)
    prefix = "".join(ch if ch == "\t" else " " for ch in line[: column - 1])
    return f"{line}\n{prefix}^"


#: the most characters of a source line that :meth:`RuleError.caret` shows
CARET_WIDTH = 120


class RuleSyntaxError(RuleError):
    """The text does not follow the rule language's grammar."""


class Conflict:
    """One cornerstone case whose conclusion a proposed rule would change.

    ``owner`` is the rule the case is a cornerstone of, ``case`` the case itself, ``before`` and
    ``after`` the actions (``None`` for no advice) it gets now and would get with the change, and
    ``moved_to`` the rule that would conclude it with the change.
    """

    __slots__ = ("owner", "case", "before", "after", "moved_to")

    def __init__(self, owner: str, case: dict, before: str | None, after: str | None,
                 moved_to: str | None) -> None:
        self.owner = owner
        self.case = case
        self.before = before
        self.after = after
        self.moved_to = moved_to

    def __repr__(self) -> str:
        return (f"Conflict(owner={self.owner!r}, before={self.before!r}, after={self.after!r}, "
                f"moved_to={self.moved_to!r})")

    def describe(self) -> str:
        case = ", ".join(f"{k}: {v}" for k, v in self.case.items())
        return (f"cornerstone of {self.owner!r} {{{case}}} would move from "
                f"{self.before or 'none'} to {self.after or 'none'} (rule {self.moved_to!r})")


class CornerstoneConflict(RuleError):
    """A proposed rule would change the conclusion of stored cornerstone cases.

    ``conflicts`` lists each :class:`Conflict`. Add conditions that exclude those cases, or
    exempt their rules, to have the rule accepted.
    """

    def __init__(self, conflicts: list[Conflict], **kwargs) -> None:
        self.conflicts = list(conflicts)
        lines = "; ".join(c.describe() for c in self.conflicts)
        super().__init__(
            f"the new rule changes {counted(len(self.conflicts), 'cornerstone case')}: {lines}; add "
            "conditions that exclude them or exempt their rules",
            **kwargs,
        )


class DuplicateRuleName(RuleError):
    """A new rule was given the name of a rule the knowledge base holds already.

    ``name`` is the name asked for; pick another (or leave the name out for a fresh one).
    """

    def __init__(self, name: str, **kwargs) -> None:
        self.name = name
        super().__init__(f"a rule named {name!r} exists already", **kwargs)


class NothingToRefine(RuleError):
    """A new rule would give a case the action it gets already, so it would change nothing.

    ``action`` is that action (``None``: no advice) and ``rule`` the rule that concludes the case
    (``None``: the root's default).
    """

    def __init__(self, action: str | None, rule: str | None, **kwargs) -> None:
        self.action = action
        self.rule = rule
        by = f"rule {rule!r}" if rule is not None else "the root (default)"
        super().__init__(f"the case already gets {action or 'none'} from {by}; nothing to "
                         "refine", **kwargs)


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    """The closest candidate to a misspelt ``name``, or ``None`` when nothing is close."""
    matches = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return matches[0] if matches else None


def suggestion(name: str, candidates: Iterable[str]) -> tuple[str | None, str]:
    """``(hint, text)``: the closest candidate to a misspelt ``name`` (:func:`did_you_mean`)
    and the errors' phrase for it, ``"; did you mean 'HINT'?"``; ``(None, "")`` when nothing
    is close."""
    hint = did_you_mean(name, candidates)
    return hint, f"; did you mean {hint!r}?" if hint else ""


class ReadOnlyError(RdrAdviceError, AttributeError):
    """Something of a knowledge base's tree was changed from outside: rules and their
    cornerstone cases are immutable, and a tree changes only through the knowledge base's
    changes (``refine``, ``add_rule``, ``remove_rule``, ``add_cornerstone``,
    ``remove_cornerstone``; each returns a change that reverts)."""
