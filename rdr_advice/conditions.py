"""Condition nodes of the rule language.

A condition is a tree of frozen dataclasses:

* :class:`Constant` -- ``true`` / ``false``;
* :class:`BoolFeature` -- a bare Boolean feature (``blocked``);
* :class:`Comparison` -- a chain ``t0 op1 t1 op2 t2 ...`` where every link compares one
  feature with one constant (``-0.2 < position < 0.1``, ``mode == park``, ``velocity >= 0``);
* :class:`Membership` -- ``feature in {v1, v2, ...}``;
* :class:`Not`, :class:`And`, :class:`Or`.

Nodes are checked against a :class:`~rdr_advice.schema.FeatureSchema` when they are built by
the parser (:mod:`rdr_advice.language`), so evaluation can trust the names and types.

Each node offers three views:

``holds(case)``
    evaluate on one case (a dict of feature values);
``compile()``
    a closure ``case -> bool`` that does the same faster (used by the RDR tree);
``mask(columns)``
    evaluate on encoded columns (name -> float64 array, enums as value codes, bools as 0/1, see
    :meth:`FeatureSchema.encode_columns`) and return a Boolean array;
``literals()`` / ``features()``
    the (feature, op, value) links and the names read, for coverage and suggestions.

``text()`` gives the canonical source form; :func:`rdr_advice.language.parse_condition` reads it
back to an equal node.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from .schema import FeatureSchema

__all__ = [
    "Condition",
    "Constant",
    "BoolFeature",
    "Comparison",
    "Membership",
    "Not",
    "And",
    "Or",
    "FeatureRef",
    "Literal",
    "TRUE",
    "conjunction",
    "format_value",
]

OPS: dict[str, Callable] = {
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "==": operator.eq,
    "!=": operator.ne,
}
#: the operator that states the same link with its sides swapped (``3 < x`` is ``x > 3``)
FLIPPED = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}
#: the operator of the negated link (``not x < 3`` is ``x >= 3``)
NEGATED = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "==": "!=", "!=": "=="}

# precedence for parenthesising: or < and < not < atoms
_PREC_OR, _PREC_AND, _PREC_NOT, _PREC_ATOM = 1, 2, 3, 4


def format_value(value) -> str:
    """A constant as the rule language writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value
    if isinstance(value, int):
        return str(value)
    number = float(value)
    if number.is_integer() and abs(number) < 1e16:
        return f"{number:.1f}"
    return repr(number)


@dataclass(frozen=True)
class Literal:
    """One link of a condition in normal form: ``feature op value`` (feature on the left)."""

    feature: str
    op: str
    value: object

    def text(self) -> str:
        return f"{self.feature} {self.op} {format_value(self.value)}"


@dataclass(frozen=True)
class FeatureRef:
    """A feature name standing in a comparison chain."""

    name: str


class Condition:
    """Base class of condition nodes (see the module docstring)."""

    precedence = _PREC_ATOM

    def holds(self, case: Mapping) -> bool:
        raise NotImplementedError

    def compile(self) -> Callable[[Mapping], bool]:
        raise NotImplementedError

    def compiled(self) -> Callable[[Mapping], bool]:
        """:meth:`compile`, made once per condition (conditions are immutable; a knowledge
        base recompiles its tree on every change and most of its rules are old)."""
        test = self.__dict__.get("_compiled")
        if test is None:
            test = self.compile()
            object.__setattr__(self, "_compiled", test)
        return test

    def mask(self, columns: Mapping[str, np.ndarray], rows: int) -> np.ndarray:
        raise NotImplementedError

    def __getstate__(self) -> dict:
        # the caches (the compiled test is a closure; text, features, cell constants) are
        # made again on first use, so a knowledge base pickles after it has classified
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_")}

    def text(self) -> str:
        """The condition in the rule language (canonical spacing); made once per condition
        (conditions are immutable, and knowledge bases compare trees by their text)."""
        found = self.__dict__.get("_text")
        if found is None:
            found = self._render()
            object.__setattr__(self, "_text", found)
        return found

    def _render(self) -> str:
        raise NotImplementedError

    def features(self) -> frozenset[str]:
        """Names of the features the condition reads."""
        # conditions are immutable: work the set out once (knowledge bases ask on every change)
        found = self.__dict__.get("_features")
        if found is None:
            found = frozenset(lit.feature for lit in self.literals())
            object.__setattr__(self, "_features", found)
        return found

    def literals(self) -> Iterator[Literal]:
        """Every feature link, in source order (``Not`` does not negate them here)."""
        return iter(())

    def _wrapped(self, outer: int) -> str:
        text = self.text()
        return f"({text})" if self.precedence < outer else text

    def __str__(self) -> str:
        return self.text()


@dataclass(frozen=True)
class Constant(Condition):
    value: bool

    def holds(self, case):
        return self.value

    def compile(self):
        value = self.value
        return lambda case: value

    def mask(self, columns, rows):
        return np.full(rows, self.value, dtype=bool)

    def _render(self) -> str:
        return "true" if self.value else "false"


TRUE = Constant(True)


@dataclass(frozen=True)
class BoolFeature(Condition):
    name: str

    def holds(self, case):
        return _case_value(case, self.name, True)

    def compile(self):
        name = self.name

        def bare(case):
            v = case[name]
            if v is True or v is False:
                return v
            return coerce_case_value(name, v, bool)

        return bare

    def mask(self, columns, rows):
        return columns[self.name] != 0.0

    def _render(self) -> str:
        return self.name

    def literals(self):
        yield Literal(self.name, "==", True)


@dataclass(frozen=True)
class Comparison(Condition):
    """A comparison chain. ``terms`` alternate with ``ops``: ``terms[i] ops[i] terms[i+1]``.

    A term is a :class:`FeatureRef` or a constant (number, bool, or enum value name).
    ``codes`` maps enum value names to their codes for batch evaluation (filled by the parser).
    """

    terms: tuple
    ops: tuple[str, ...]
    codes: Mapping = field(default_factory=dict, compare=False, hash=False, repr=False)

    def links(self) -> list[Literal]:
        out = []
        for i, op in enumerate(self.ops):
            left, right = self.terms[i], self.terms[i + 1]
            if isinstance(left, FeatureRef):
                out.append(Literal(left.name, op, right))
            else:
                out.append(Literal(right.name, FLIPPED[op], left))
        return out

    def literals(self):
        return iter(self.links())

    def holds(self, case):
        return all(OPS[lit.op](_case_value(case, lit.feature, lit.value), lit.value)
                   for lit in self.links())

    def compile(self):
        links = self.links()
        if len(links) == 1:
            return _compile_literal(links[0])
        return _compile_conjunction(literal_specs(self))

    def mask(self, columns, rows):
        result = None
        for lit in self.links():
            value = self.codes.get(lit.value, lit.value) if isinstance(lit.value, str) else lit.value
            part = OPS[lit.op](columns[lit.feature], float(value))
            result = part if result is None else (result & part)
        return result

    def _render(self) -> str:
        pieces = []
        for i, term in enumerate(self.terms):
            pieces.append(term.name if isinstance(term, FeatureRef) else format_value(term))
            if i < len(self.ops):
                pieces.append(self.ops[i])
        return " ".join(pieces)


def _expected_class(value) -> type:
    """The Python class a case value must have for the fast path of a compiled literal."""
    return bool if isinstance(value, bool) else type(value)


def _case_value(case: Mapping, name: str, constant):
    """``case[name]`` as the compiled views compare it with ``constant``: numpy scalars become
    Python numbers (``np.float32(0.1)`` is compared as the float64 it is, not rounded to 0.1
    in float32), and a value of the wrong type raises as in :func:`coerce_case_value`."""
    value = case[name]
    expected = _expected_class(constant)
    return value if type(value) is expected else coerce_case_value(name, value, expected)


def coerce_case_value(name: str, value, expected: type):
    """The slow path of compiled conditions: accept numpy scalars and ints for floats, else
    raise :class:`~rdr_advice.errors.RuleError` naming the feature."""
    from .errors import RuleError

    if expected is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
    elif expected is str:
        if isinstance(value, str):
            return str(value)
    elif expected is int:
        if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
            return int(value)
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            return int(value)
    elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
        return float(value)
    kind = {bool: "bool", str: "enum", int: "int"}.get(expected, "float")
    raise RuleError(f"feature {name!r} is {_article(kind)} {kind}, got {value!r} ({type(value).__name__})")


def _compile_literal(lit: Literal) -> Callable[[Mapping], bool]:
    # One closure per operator, each checking the value's class inline: the fast path is a
    # lookup, a class test and a comparison; anything else goes to coerce_case_value.
    name, value = lit.feature, lit.value
    expected = _expected_class(value)
    compare = OPS[lit.op]
    if lit.op == "<":
        def test(case):
            v = case[name]
            if type(v) is expected:
                return v < value
            return coerce_case_value(name, v, expected) < value
    elif lit.op == "<=":
        def test(case):
            v = case[name]
            if type(v) is expected:
                return v <= value
            return coerce_case_value(name, v, expected) <= value
    elif lit.op == ">":
        def test(case):
            v = case[name]
            if type(v) is expected:
                return v > value
            return coerce_case_value(name, v, expected) > value
    elif lit.op == ">=":
        def test(case):
            v = case[name]
            if type(v) is expected:
                return v >= value
            return coerce_case_value(name, v, expected) >= value
    else:
        def test(case):
            v = case[name]
            if type(v) is expected:
                return compare(v, value)
            return compare(coerce_case_value(name, v, expected), value)
    return test


def _compile_bool(name: str, expected, op, value: bool) -> Callable[[Mapping], bool]:
    """A (negated) bare Boolean feature."""
    if value:
        def bare(case):
            v = case[name]
            if v is True or v is False:
                return v
            return coerce_case_value(name, v, bool)
        return bare

    def negated(case):
        v = case[name]
        if v is True or v is False:
            return not v
        return not coerce_case_value(name, v, bool)

    return negated


def literal_specs(cond: "Condition"):
    """``(feature, expected class, operator, value)`` for each link of a conjunction of simple
    links (comparisons, bare and negated Boolean features), or ``None`` for anything else."""
    if isinstance(cond, Comparison):
        return [(l.feature, _expected_class(l.value), OPS[l.op], l.value) for l in cond.links()]
    if isinstance(cond, BoolFeature):
        return [(cond.name, bool, operator.is_, True)]
    if isinstance(cond, Not) and isinstance(cond.operand, BoolFeature):
        return [(cond.operand.name, bool, operator.is_, False)]
    if isinstance(cond, And):
        specs = []
        for part in cond.operands:
            sub = literal_specs(part)
            if sub is None:
                return None
            specs.extend(sub)
        return specs
    return None


def _compile_conjunction(specs) -> Callable[[Mapping], bool]:
    # One Python call per rule instead of one per link: the links' comparisons are C calls.
    if len(specs) == 2:
        (n1, e1, op1, t1), (n2, e2, op2, t2) = specs

        def both(case):
            v = case[n1]
            if type(v) is not e1:
                v = coerce_case_value(n1, v, e1)
            if not op1(v, t1):
                return False
            v = case[n2]
            if type(v) is not e2:
                v = coerce_case_value(n2, v, e2)
            return op2(v, t2)

        return both

    def every(case):
        for name, expected, op, value in specs:
            v = case[name]
            if type(v) is not expected:
                v = coerce_case_value(name, v, expected)
            if not op(v, value):
                return False
        return True

    return every


@dataclass(frozen=True)
class Membership(Condition):
    """``feature in {values}``; ``codes`` as for :class:`Comparison`."""

    name: str
    values: tuple
    codes: Mapping = field(default_factory=dict, compare=False, hash=False, repr=False)

    def holds(self, case):
        return _case_value(case, self.name, self.values[0]) in self.values

    def compile(self):
        name, values = self.name, frozenset(self.values)
        expected = _expected_class(self.values[0])

        def member(case):
            v = case[name]
            if type(v) is expected:
                return v in values
            return coerce_case_value(name, v, expected) in values

        return member

    def mask(self, columns, rows):
        column = columns[self.name]
        codes = [float(self.codes.get(v, v)) if isinstance(v, str) else float(v) for v in self.values]
        return np.isin(column, codes)

    def _render(self) -> str:
        return f"{self.name} in {{{', '.join(format_value(v) for v in self.values)}}}"

    def literals(self):
        for value in self.values:
            yield Literal(self.name, "==", value)


@dataclass(frozen=True)
class Not(Condition):
    operand: Condition
    precedence = _PREC_NOT

    def holds(self, case):
        return not self.operand.holds(case)

    def compile(self):
        specs = literal_specs(self)
        if specs is not None:
            return _compile_conjunction(specs) if len(specs) > 1 else _compile_bool(*specs[0])
        inner = self.operand.compile()
        return lambda case: not inner(case)

    def mask(self, columns, rows):
        return ~self.operand.mask(columns, rows)

    def _render(self) -> str:
        # comparisons bind tighter than `not`; parentheses make that visible
        inner = self.operand
        if isinstance(inner, (Comparison, Membership)):
            return f"not ({inner.text()})"
        return f"not {inner._wrapped(_PREC_NOT)}"

    def literals(self):
        return self.operand.literals()


@dataclass(frozen=True)
class And(Condition):
    operands: tuple[Condition, ...]
    precedence = _PREC_AND

    def holds(self, case):
        return all(op.holds(case) for op in self.operands)

    def compile(self):
        specs = literal_specs(self)
        if specs is not None:
            return _compile_conjunction(specs)
        parts = [op.compile() for op in self.operands]
        if len(parts) == 2:
            first, second = parts
            return lambda case: first(case) and second(case)
        return lambda case: all(part(case) for part in parts)

    def mask(self, columns, rows):
        result = self.operands[0].mask(columns, rows)
        for op in self.operands[1:]:
            result = result & op.mask(columns, rows)
        return result

    def _render(self) -> str:
        return " and ".join(op._wrapped(_PREC_AND + 1) for op in self.operands)

    def literals(self):
        for op in self.operands:
            yield from op.literals()


@dataclass(frozen=True)
class Or(Condition):
    operands: tuple[Condition, ...]
    precedence = _PREC_OR

    def holds(self, case):
        return any(op.holds(case) for op in self.operands)

    def compile(self):
        parts = [op.compile() for op in self.operands]
        if len(parts) == 2:
            first, second = parts
            return lambda case: first(case) or second(case)
        return lambda case: any(part(case) for part in parts)

    def mask(self, columns, rows):
        result = self.operands[0].mask(columns, rows)
        for op in self.operands[1:]:
            result = result | op.mask(columns, rows)
        return result

    def _render(self) -> str:
        # `and` inside `or` is parenthesised for readability, though precedence makes it optional
        return " or ".join(op._wrapped(_PREC_AND + 1) for op in self.operands)

    def literals(self):
        for op in self.operands:
            yield from op.literals()


def conjunction(parts: list[Condition]) -> Condition:
    """The ``And`` of ``parts`` with ``true`` dropped and nested ``And`` flattened."""
    flat: list[Condition] = []
    for part in parts:
        if isinstance(part, Constant) and part.value:
            continue
        if isinstance(part, And):
            flat.extend(part.operands)
        else:
            flat.append(part)
    if not flat:
        return TRUE
    if len(flat) == 1:
        return flat[0]
    return And(tuple(flat))


def _schema_codes(schema: FeatureSchema, name: str) -> dict:
    feat = schema.feature(name)
    return {v: i for i, v in enumerate(feat.values)} if feat.kind == "enum" else {}


def _article(kind: str) -> str:
    return "an" if kind[0] in "aeiou" else "a"
