"""What the rule language accepts: limits on size, nesting and numbers, and refused characters.

Every limit gives a positioned :class:`~rdr_advice.errors.RuleError`
(``PATH:LINE:COL: error: ...``) at the first place that breaks it, so bad or hostile input never
ends in a traceback, a ``MemoryError`` or a ``RecursionError``, and whatever loads can be written
back (:func:`rdr_advice.language.format_kb`) as text that loads to the same knowledge base.

=====================  ==========================  =============================================
limit                  value                       why
=====================  ==========================  =============================================
``MAX_TEXT_CHARS``     4 MiB (characters, bytes)   about 40,000 rules; a file is read with a bound
``MAX_TOKEN_CHARS``    4,096                       one name, number, quoted string or comment
``MAX_NESTING``        100                         ``not`` / ``and`` / ``or`` levels in a condition
``MAX_EXCEPT_DEPTH``   100                         ``except { }`` levels of a rule
numbers                finite 64-bit floats        ``1e400`` would be ``inf``, which never reloads
``MAX_GRID_VALUES``    2**53                       values of an int or a stepped float feature
=====================  ==========================  =============================================

Bidi control characters (U+202A-U+202E, U+2066-U+2069) are refused anywhere in rule text, comments
and quoted strings included: they make text display in another order than it reads.
"""

from __future__ import annotations

import math
import re

from .errors import RuleError, RuleSyntaxError

__all__ = [
    "MAX_TEXT_CHARS",
    "MAX_TOKEN_CHARS",
    "MAX_NESTING",
    "MAX_EXCEPT_DEPTH",
    "MAX_GRID_VALUES",
    "check_text",
    "check_token",
    "parse_number",
    "finite_number",
    "check_string",
    "check_condition",
    "position_of",
]

#: the most characters of rule text (and bytes of a rule file) that are read: about 40,000 rules
#: with a case each (parsing costs about 200 bytes of memory and 4 µs per byte of text)
MAX_TEXT_CHARS = 4 * 1024 * 1024
#: the most characters of one token (a name, a number, a quoted string, a comment)
MAX_TOKEN_CHARS = 4096
#: the deepest nesting of ``not`` / ``and`` / ``or`` in one condition
MAX_NESTING = 100
#: the deepest nesting of ``except { }`` blocks (a top-level rule is at depth 1)
MAX_EXCEPT_DEPTH = 100
#: the most values an int or a stepped float feature may take
MAX_GRID_VALUES = 2 ** 53

_BIDI = re.compile("[\u202a-\u202e\u2066-\u2069]")
_INTEGER = re.compile(r"[+-]?\d+\Z")


def position_of(text: str, index: int) -> tuple[int, int]:
    """The 1-based ``(line, column)`` of character ``index`` of ``text``."""
    line = text.count("\n", 0, index) + 1
    start = text.rfind("\n", 0, index) + 1
    return line, index - start + 1


def check_text(text: str, *, path: str | None = None) -> None:
    """Refuse rule text longer than :data:`MAX_TEXT_CHARS` or holding a Bidi control character.

    The error points at the first character past the limit, or at the control character.
    """
    if len(text) > MAX_TEXT_CHARS:
        line, column = position_of(text, MAX_TEXT_CHARS)
        raise RuleSyntaxError(f"the text is {len(text):,} characters long, more than the limit "
                              f"of {MAX_TEXT_CHARS:,}; split it into smaller rule files",
                              path=path, line=line, column=column)
    found = _BIDI.search(text)
    if found is not None:
        line, column = position_of(text, found.start())
        raise RuleSyntaxError(f"Bidi control character U+{ord(found.group()):04X} is not allowed "
                              "(it makes text display in another order than it reads); delete it",
                              path=path, line=line, column=column)


def check_token(kind: str, text: str, line: int, column: int) -> None:
    """Refuse a token longer than :data:`MAX_TOKEN_CHARS` (``kind`` names it in the message)."""
    if len(text) > MAX_TOKEN_CHARS:
        raise RuleSyntaxError(f"{kind} of {len(text):,} characters is longer than the limit of "
                              f"{MAX_TOKEN_CHARS:,}", line=line, column=column)


def parse_number(text: str, *, line: int = 0, column: int = 0) -> int | float:
    """The value of a number literal: an ``int`` for digits only, else a ``float``.

    Raises :class:`RuleSyntaxError` at ``line``/``column`` when the number is beyond the range of
    a 64-bit float (about ``±1.8e308``): it would become ``inf``, which no rule file can hold.
    Numbers too small for a float become ``0.0`` (or the nearest subnormal).
    """
    value = float(text)  # inf for a literal beyond the range, never an exception
    if not math.isfinite(value):
        raise RuleSyntaxError(f"number {_shorten(text)} is beyond the range of a 64-bit float "
                              "(about ±1.8e308)", line=line, column=column)
    if _INTEGER.match(text):
        sign = "-" if text[0] == "-" else ""
        digits = text.lstrip("+-").lstrip("0") or "0"  # at most 309 digits once finite
        return int(sign + digits)
    return value


def finite_number(value, what: str) -> None:
    """Refuse a number (from code, not text) that has no rule-language form: NaN or infinite,
    or an int beyond a float's range. ``what`` names the value in the message."""
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise RuleError(f"{what} is {_shorten(repr(value))}; only finite numbers (within about "
                        "±1.8e308) can be written in a rule file")


def check_string(text: str, what: str) -> None:
    """Refuse a string (from code) that a rule file cannot hold: too long, or with a Bidi control
    character."""
    written = len(text) + 2 + sum(text.count(ch) for ch in '\\"\n\t')  # quotes, escapes
    if written > MAX_TOKEN_CHARS:
        raise RuleError(f"{what} is {written:,} characters long as a quoted string, more than "
                        f"the limit of {MAX_TOKEN_CHARS:,}")
    found = _BIDI.search(text)
    if found is not None:
        raise RuleError(f"{what} holds the Bidi control character U+{ord(found.group()):04X}, "
                        "which rule files refuse")


def check_condition(condition, what: str = "the condition") -> None:
    """Refuse a :class:`~rdr_advice.conditions.Condition` (built in code) that a rule file
    cannot hold: nested deeper than :data:`MAX_NESTING`, or comparing with a number that is not
    finite. Walks the tree without recursion."""
    from .conditions import And, Comparison, FeatureRef, Membership, Not, Or

    stack = [(condition, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (Not, And, Or)):
            if depth > MAX_NESTING:
                raise RuleError(f"{what} is nested more than {MAX_NESTING} levels deep")
            children = (node.operand,) if isinstance(node, Not) else node.operands
            stack.extend((child, depth + 1) for child in children)
        elif isinstance(node, Comparison):
            for term in node.terms:
                if not isinstance(term, (FeatureRef, bool, str)):
                    finite_number(term, f"a constant of {what}")
        elif isinstance(node, Membership):
            for value in node.values:
                if not isinstance(value, (bool, str)):
                    finite_number(value, f"a value of {what}")


def _shorten(text: str) -> str:
    return text if len(text) <= 24 else f"{text[:12]}...{text[-8:]} ({len(text):,} characters)"
