"""Single-case inference: a rule tree compiled into a chain of closures.

Each rule becomes one closure ``node(case) -> Conclusion`` that tests the rule's condition
inline and then either descends (to its first exception) or moves on (to its next sibling).
Where there is nothing to descend to it returns its own conclusion; where there is nothing to
move on to, the conclusion that stands for its block (its parent's, known when compiling). One
Python call per rule tested, with the condition's comparisons in the same frame, is what makes
``classify`` a small multiple of a hand-written ``if``/``else`` of the same tree
(``benchmarks/rules.py``).

A condition that is a conjunction of comparisons and Boolean features on at most two features
is tested as one or two closed intervals ``low <= v <= high`` (:func:`intervals_of`; exact,
strict bounds become the next float or int); any other condition calls its compiled test.

The values a condition reads are type-checked where they are read (``type(v) is expected``; the
slow path coerces numpy scalars and ints, or raises ``RuleError`` naming the feature), as in
:meth:`~rdr_advice.conditions.Condition.compile`.

A chain nests one call per sibling passed and per level descended, so a tree whose deepest
chain exceeds :data:`MAX_CHAIN` calls is not compiled (:func:`compile_chain` returns ``None``)
and the caller walks it with a loop instead.
"""

from __future__ import annotations

import math
import operator
import types
from collections.abc import Callable, Mapping, Sequence

from .conditions import coerce_case_value, literal_specs

__all__ = ["MAX_CHAIN", "chain_depth", "compile_chain"]

MAX_CHAIN = 400
"""The deepest chain of nested calls compiled (well inside Python's default recursion limit)."""

Node = Callable[[Mapping], object]


def chain_depth(block: Sequence) -> int:
    """The most nested calls a walk of ``block`` (rules with ``.children``) can make."""
    return max((i + 1 + chain_depth(r.children) for i, r in enumerate(block)), default=0)


def compile_chain(block: Sequence, conclusion_of: Callable, fallback) -> Node | None:
    """The first node of ``block``'s chain (``None`` for an empty block or one too deep).

    ``conclusion_of(rule)`` gives the object a node returns when ``rule`` concludes;
    ``fallback`` is returned where no rule of ``block`` holds.
    """
    if not block or chain_depth(block) > MAX_CHAIN:
        return None
    return _chain(block, conclusion_of, fallback)


def _chain(block, conclusion_of, fallback):
    following = None
    for rule in reversed(block):
        following = _specialised(_node(rule, conclusion_of, fallback, following))
    return following


def _node(rule, conclusion_of, fallback, sibling: Node | None) -> Node:
    conclusion = conclusion_of(rule)
    child = _chain(rule.children, conclusion_of, conclusion) if rule.children else None
    test = _interval_test(rule.condition)
    if test is None:
        return _any_condition(rule.condition.compiled(), conclusion, fallback, child, sibling)
    return _intervals(test, conclusion, fallback, child, sibling)


def _specialised(node: Node) -> Node:
    # Each node gets its own copy of its (immutable) code object, so the interpreter's
    # per-code-object specialisation of its comparisons and calls stays monomorphic.
    return types.FunctionType(node.__code__.replace(), node.__globals__, node.__name__, None,
                              node.__closure__)


def _interval_test(condition) -> tuple | None:
    """``(n1, e1, low1, high1, n2, e2, low2, high2)`` for a condition of one or two intervals
    (``n2`` is ``None`` for one), else ``None``."""
    intervals = intervals_of(condition)
    if intervals is None or len(intervals) > 2:
        return None
    if len(intervals) == 1:
        return (*intervals[0], None, None, None, None)
    return (*intervals[0], *intervals[1])


_INF = math.inf


def intervals_of(condition) -> list[tuple] | None:
    """``condition`` as ``(feature, expected class, low, high)`` tests ``low <= v <= high``,
    one per feature read, when it is a conjunction of such links; ``None`` otherwise.

    Exact for the values a node compares (already of the expected class): a strict bound on a
    float is the next float inside it (``v < c`` is ``v <= nextafter(c, -inf)``), on an int the
    next int; an open side is infinite (NaN fails every bound, as it fails every comparison); an
    equality on a bool or an enum value is ``c <= v <= c``. Links on one feature intersect.
    """
    specs = literal_specs(condition)
    if specs is None:
        return None
    merged: dict[str, list] = {}
    for name, expected, compare, value in specs:
        bounds = _bounds(expected, compare, value)
        if bounds is None:
            return None
        low, high = bounds
        if name not in merged:
            merged[name] = [name, expected, low, high]
            continue
        entry = merged[name]
        if entry[1] is not expected:
            return None
        entry[2], entry[3] = max(entry[2], low), min(entry[3], high)
    return [tuple(entry) for entry in merged.values()]


def _bounds(expected, compare, value):
    if expected is float or expected is int:
        if expected is float:
            below, above = math.nextafter(value, -_INF), math.nextafter(value, _INF)
        else:
            below, above = value - 1, value + 1
        return {operator.lt: (-_INF, below), operator.le: (-_INF, value),
                operator.gt: (above, _INF), operator.ge: (value, _INF),
                operator.eq: (value, value)}.get(compare)
    if expected is bool and compare in (operator.is_, operator.eq):
        return value, value
    if expected is str and compare is operator.eq:
        return value, value
    return None


def _intervals(test, conclusion, fallback, child, sibling):
    n1, e1, low1, high1, n2, e2, low2, high2 = test

    def node(case):
        v = case[n1]
        if type(v) is not e1:
            v = coerce_case_value(n1, v, e1)
        if low1 <= v and v <= high1:
            if n2 is not None:
                v = case[n2]
                if type(v) is not e2:
                    v = coerce_case_value(n2, v, e2)
                if not (low2 <= v and v <= high2):
                    return fallback if sibling is None else sibling(case)
            return conclusion if child is None else child(case)
        return fallback if sibling is None else sibling(case)
    return node


def _any_condition(test, conclusion, fallback, child, sibling):
    def node(case):
        if test(case):
            return conclusion if child is None else child(case)
        return fallback if sibling is None else sibling(case)
    return node
