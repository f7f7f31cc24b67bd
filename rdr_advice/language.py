"""The rule language: parse text into a :class:`~rdr_advice.rdr.KnowledgeBase`, and format one
back to canonical text.

The grammar is ``grammars/advice.lark`` (LALR), loaded once at run time from the installed
``grammars`` package. It has three start symbols, each with its own parser: ``start`` (a rule
file, :func:`parse`), ``condition`` (:func:`parse_condition`) and ``command`` (a line typed at
the interactive trainer's prompt, :func:`parse_command_tree`; the session turns its tree into a
typed command, reusing the rule and condition productions through :func:`build_condition`).
Parsing never executes code from the text: the parse tree is turned into condition nodes and
rules by an explicit walk, and every name, type and value is checked against the schema. Errors
carry their position (``PATH:LINE:COL``) and say what was expected there; all semantic errors of
a file are collected and raised together as :class:`RuleErrors`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from functools import lru_cache
from importlib import resources

import lark
from lark import Token, Tree

from .conditions import (
    And,
    BoolFeature,
    Comparison,
    Condition,
    Constant,
    FeatureRef,
    Membership,
    Not,
    Or,
    format_value,
)
from .errors import ConfigError, RuleError, RuleSyntaxError, draw_caret, suggestion
from .limits import (
    MAX_EXCEPT_DEPTH,
    MAX_NESTING,
    check_condition,
    check_string,
    check_text,
    check_token,
    finite_number,
    parse_number,
)
from .schema import Feature, FeatureSchema

__all__ = [
    "RuleErrors",
    "RuleWarning",
    "parse",
    "parse_condition",
    "parse_command_tree",
    "build_condition",
    "format_kb",
    "format_case",
    "check_writable",
    "RESERVED_WORDS",
    "is_identifier",
]

RESERVED_WORDS = frozenset({
    "knowledge_base", "env", "features", "actions", "default", "rule", "if", "then", "case",
    "except", "meta", "bool", "float", "int", "enum", "in", "step", "and", "or", "not", "true",
    "false", "none",
})
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def is_identifier(name: str) -> bool:
    """Whether ``name`` can name a rule, feature or action (an identifier, not reserved)."""
    return bool(_IDENTIFIER.match(name)) and name not in RESERVED_WORDS


class RuleErrors(RuleError):
    """Several errors found in one text; ``errors`` lists them in source order.

    Its own position and message are the first error's.
    """

    def __init__(self, errors: list[RuleError]) -> None:
        errors = sorted(errors, key=lambda e: (e.line, e.column))
        first = errors[0]
        super().__init__(first.message, path=first.path, line=first.line, column=first.column,
                         source_line=first.source_line, suggestion=first.suggestion)
        self.errors = errors

    def __str__(self) -> str:
        return "\n".join(str(e) for e in self.errors)

    def with_location(self, *, path=None, text=None):
        for err in self.errors:
            err.with_location(path=path, text=text)
        return super().with_location(path=path, text=text)


class RuleWarning:
    """A finding that does not stop a file from loading (``PATH:LINE:COL: warning: MESSAGE``).

    ``source_line`` is the line of the text it points into, when known, so that
    :meth:`caret` can draw it as errors are drawn (:meth:`RuleError.caret
    <rdr_advice.errors.RuleError.caret>`).
    """

    __slots__ = ("message", "path", "line", "column", "source_line")

    def __init__(self, message: str, path: str, line: int, column: int,
                 source_line: str | None = None) -> None:
        self.message, self.path, self.line, self.column = message, path, line, column
        self.source_line = source_line

    def __str__(self) -> str:
        return f"{self.path}:{self.line}:{self.column}: warning: {self.message}"

    def with_lines(self, lines: Sequence[str]) -> "RuleWarning":
        """Return this warning with ``source_line`` taken from ``lines`` (the text split at
        ``\\n``), when its line is among them."""
        if 0 < self.line <= len(lines):
            self.source_line = lines[self.line - 1]
        return self

    def caret(self) -> str:
        """The source line and a caret under the column (``""`` when the line is unknown)."""
        return draw_caret(self.source_line, self.column)

    def __repr__(self) -> str:
        return f"RuleWarning({str(self)!r})"


#: terminals whose tokens the lexer checks, and how messages name them. NAME stays last: lark
#: (1.3) chains a user callback after its keyword check with a condition that reads its loop
#: variable late, so only the last terminal of this dict that has keywords gets its callback.
_TOKEN_KINDS = {"STRING": "a quoted string", "SIGNED_NUMBER": "a number", "COMMENT": "a comment",
                "NAME": "a name"}


def _checked_token(token: Token) -> Token:
    """Lexer callback: the limits of :mod:`rdr_advice.limits` on one token, as it is read."""
    check_token(_TOKEN_KINDS[token.type], str(token), token.line, token.column)
    if token.type == "SIGNED_NUMBER":
        parse_number(str(token), line=token.line, column=token.column)
    return token


def _lark(start: str, lexer: str = "basic", postlex=None) -> lark.Lark:
    grammar = resources.files("grammars").joinpath("advice.lark").read_text(encoding="utf-8")
    return lark.Lark(grammar, parser="lalr", lexer=lexer, propagate_positions=True,
                     start=start, maybe_placeholders=False, postlex=postlex,
                     lexer_callbacks={name: _checked_token for name in _TOKEN_KINDS})


class _WholeWords:
    """The command parser's postlexer: it changes no token, but names the terminals that its
    contextual lexer tries in every state (``always_accept``): names and the rule language's
    reserved words. So a word is always read whole, and ``then`` stays a reserved word where
    a condition is expected (``unexpected 'then'``); only the command words (``CMD_``
    terminals) are words just where a command word may stand."""

    always_accept = ("NAME", "IF", "THEN", "IN", "_AND", "_OR", "_NOT", "TRUE", "FALSE", "NONE")

    def process(self, stream):
        return stream


@lru_cache(maxsize=1)
def _parser() -> lark.Lark:
    return _lark("start")


@lru_cache(maxsize=1)
def _condition_parser() -> lark.Lark:
    return _lark("condition")


@lru_cache(maxsize=1)
def _command_parser() -> lark.Lark:
    # contextual: a command word (CMD_ terminal) is one only where a command word may stand
    return _lark("command", lexer="contextual", postlex=_WholeWords())


_NESTING_NODES = frozenset({"or_expr", "and_expr", "negation"})
#: nodes with nothing nested below them: the walk of _check_nesting skips their children
_FLAT_NODES = frozenset({"comparison", "membership", "case", "meta", "conclusion", "features",
                         "actions", "kb_name", "env_decl", "default_decl"})


def _check_nesting(tree: Tree) -> None:
    """Refuse conditions nested deeper than ``MAX_NESTING`` and ``except`` blocks deeper than
    ``MAX_EXCEPT_DEPTH``, at the first node too deep (an explicit stack: no recursion)."""
    stack = [(tree, 0, 0)]
    while stack:
        node, nesting, rules = stack.pop()
        if node.data in _NESTING_NODES:
            nesting += 1
            if nesting > MAX_NESTING:
                line, column = _position(node)
                raise RuleSyntaxError(f"the condition is nested more than {MAX_NESTING} levels "
                                      "deep (not / and / or); flatten it", line=line, column=column)
        elif node.data == "rule":
            rules += 1
            if rules > MAX_EXCEPT_DEPTH:
                line, column = _position(node)
                raise RuleSyntaxError(f"rules are nested more than {MAX_EXCEPT_DEPTH} 'except' "
                                      "levels deep", line=line, column=column)
        if node.data not in _FLAT_NODES:
            stack.extend((child, nesting, rules) for child in node.children
                         if isinstance(child, Tree))


_TOKEN_NAMES = {
    "NAME": "a name", "SIGNED_NUMBER": "a number", "STRING": "a quoted string",
    "COMP_OP": "a comparison", "LBRACE": "'{'", "RBRACE": "'}'", "LSQB": "'['", "RSQB": "']'",
    "LPAR": "'('", "RPAR": "')'", "COMMA": "','", "COLON": "':'", "_OR": "'or'", "_AND": "'and'",
    "_NOT": "'not'", "TRUE": "'true'", "FALSE": "'false'", "NONE": "'none'", "EQUAL": "'='",
    "$END": "end of file",
}


def _describe_expected(expected, end: str = "end of file") -> str:
    names = []
    for name in sorted(expected):
        if name == "$END":
            names.append(end)
        elif name in _TOKEN_NAMES:
            names.append(_TOKEN_NAMES[name])
        elif name.startswith("CMD_"):  # a command word of the REPL grammar
            names.append(f"'{name[4:].lower()}'")
        else:
            names.append(f"'{name.lower()}'")
    names = sorted(set(names))
    if len(names) > 8:
        names = names[:8] + ["..."]
    return ", ".join(names)


def _syntax_error(exc: lark.exceptions.UnexpectedInput, text: str,
                  end: str = "end of file") -> RuleSyntaxError:
    line = getattr(exc, "line", None)
    column = getattr(exc, "column", None)
    at_end = isinstance(exc, lark.exceptions.UnexpectedToken) and exc.token.type == "$END"
    if at_end or not isinstance(line, int) or line < 1:
        # end of input: point just past the last character
        lines = text.splitlines() or [""]
        line, column = len(lines), len(lines[-1]) + 1
    if isinstance(exc, lark.exceptions.UnexpectedCharacters):
        char = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        message = f"unexpected character {char!r}"
    elif isinstance(exc, lark.exceptions.UnexpectedToken):
        token = exc.token
        got = end if token.type == "$END" else repr(str(token))
        if token.type == "NAME" and str(token) in RESERVED_WORDS:
            got += " (a reserved word)"
        expected = set(exc.expected)
        parser = getattr(exc, "interactive_parser", None)
        if parser is not None:  # the terminals the parser takes there, not all the lexer tried
            expected &= parser.accepts()
        message = f"unexpected {got}; expected {_describe_expected(expected or exc.expected, end)}"
    else:
        message = f"unexpected {end}"
    return RuleSyntaxError(message, line=line, column=column)


def _comments(text: str) -> dict[int, tuple[str, bool]]:
    """Line number -> (comment text without '#', whether it stands alone on its line)."""
    found = {}
    for number, line in enumerate(text.split("\n"), start=1):
        in_string = escaped = False
        for col, ch in enumerate(line):
            if in_string:
                if escaped:
                    escaped = False
                elif ch == "\\":
                    escaped = True
                elif ch == '"':
                    in_string = False
            elif ch == '"':
                in_string = True
            elif ch == "#":
                found[number] = (line[col + 1:].rstrip(), not line[:col].strip())
                break
    return found


def _attach_comments(text: str, top_rules, first_decl_line: int | None, kb) -> None:
    """Keep comments that belong to rules (own-line comments right above a rule, end-of-line
    comments on its header line) and the comments above the first declaration."""
    comments = _comments(text)
    if not comments:
        return
    lines = text.split("\n")

    def blank_or_comment(number: int) -> bool:
        return not lines[number - 1].strip() or (number in comments and comments[number][1])

    first_code = first_decl_line or min((r.line for r in top_rules), default=len(lines) + 1)
    kb.comments = [comments[n][0] for n in sorted(comments)
                   if n < first_code and comments[n][1]]
    for rule in (r for top in top_rules for r in top.walk()):
        start = rule.line
        leading = []
        number = start - 1
        while number >= 1 and number >= first_code and blank_or_comment(number):
            if number in comments:
                leading.append(comments[number][0])
            number -= 1
        kept = list(reversed(leading))
        if start in comments and not comments[start][1]:
            kept.append(comments[start][0])
        rule._set(comments=tuple(kept))  # the rule was made just now, by this parse


def _unescape(token: str) -> str:
    body = token[1:-1]
    return re.sub(r"\\(.)", lambda m: {"n": "\n", "t": "\t"}.get(m.group(1), m.group(1)), body)


def unquote(token: str) -> str:
    """The text a ``STRING`` token stands for (the quotes removed, ``\\n``, ``\\t`` and escaped
    characters resolved)."""
    return _unescape(token)


def _escape(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t") + '"'


def _number(token: Token) -> float | int:
    return parse_number(str(token), line=token.line or 0, column=token.column or 0)


class _Builder:
    """Walks a parse tree, checking names and types against a schema, collecting errors."""

    def __init__(self, path: str, schema: FeatureSchema | None) -> None:
        self.path = path
        self.schema = schema
        self.errors: list[RuleError] = []
        self.warnings: list[RuleWarning] = []

    # -- error helpers ---------------------------------------------------------------
    def error(self, message: str, where, suggestion: str | None = None) -> None:
        line, column = _position(where)
        self.errors.append(RuleError(message, path=self.path, line=line, column=column,
                                     suggestion=suggestion))

    def warn(self, message: str, where) -> None:
        line, column = _position(where)
        self.warnings.append(RuleWarning(message, self.path, line, column))

    # -- schema ----------------------------------------------------------------------
    def feature_decl(self, tree: Tree) -> Feature | None:
        name_tok, type_tree = tree.children
        name = str(name_tok)
        if not is_identifier(name):
            self.error(f"{name!r} is a reserved word and cannot name a feature", name_tok)
            return None
        kind = type_tree.data
        try:
            if kind == "bool_type":
                return Feature(name, "bool")
            if kind == "enum_type":
                values = tuple(str(t) for t in type_tree.children)
                seen = set()
                for tok in type_tree.children:
                    if str(tok) in seen:
                        self.error(f"enum value {str(tok)!r} of feature {name!r} is repeated", tok)
                        return None
                    if not is_identifier(str(tok)):
                        self.error(f"{str(tok)!r} is a reserved word and cannot be an enum value", tok)
                        return None
                    seen.add(str(tok))
                return Feature(name, "enum", values=values)
            numbers = [c for c in type_tree.children if isinstance(c, Tree) and c.data == "number"]
            low, high = (_number(n.children[0]) for n in numbers[:2])
            step = None
            for child in type_tree.children:
                if isinstance(child, Tree) and child.data == "step":
                    step = float(_number(child.children[0].children[0]))
            if low > high:
                self.error(f"feature {name!r}: empty range [{low}, {high}] (low > high)", type_tree)
                return None
            if step is not None and step <= 0:
                self.error(f"feature {name!r}: step must be positive, got {format_value(step)}",
                           type_tree)
                return None
            if kind == "int_type":
                if not (float(low).is_integer() and float(high).is_integer()):
                    self.error(f"feature {name!r}: an int range needs whole numbers", type_tree)
                    return None
                return Feature(name, "int", low=float(low), high=float(high))
            if not (math.isfinite(float(low)) and math.isfinite(float(high))):
                self.error(f"feature {name!r}: range must be finite", type_tree)
                return None
            return Feature(name, "float", low=float(low), high=float(high), step=step)
        except ConfigError as err:  # e.g. a step that gives too many grid values
            self.error(str(err), type_tree)
            return None

    # -- conditions ------------------------------------------------------------------
    def condition(self, tree) -> Condition | None:
        if isinstance(tree, Token):
            return self._bare(tree)
        data = tree.data
        if data == "or_expr":
            parts = [self.condition(c) for c in tree.children]
            return None if None in parts else Or(tuple(parts))
        if data == "and_expr":
            parts = [self.condition(c) for c in tree.children]
            return None if None in parts else And(tuple(parts))
        if data == "negation":
            inner = self.condition(tree.children[0])
            return None if inner is None else Not(inner)
        if data == "constant":
            return Constant(str(tree.children[0]) == "true")
        if data == "bare":
            return self._bare(tree.children[0])
        if data == "comparison":
            return self._comparison(tree)
        if data == "membership":
            return self._membership(tree)
        self.error(f"unsupported condition {data!r}", tree)  # pragma: no cover
        return None

    def _feature(self, tok: Token) -> Feature | None:
        name = str(tok)
        if name not in self.schema:
            hint, extra = suggestion(name, self.schema.names)
            self.error(f"unknown feature {name!r}{extra}", tok, suggestion=hint)
            return None
        return self.schema.feature(name)

    def _bare(self, tok: Token) -> Condition | None:
        feat = self._feature(tok)
        if feat is None:
            return None
        if feat.kind != "bool":
            self.error(f"feature {feat.name!r} is a {feat.kind}, not a bool; compare it with a "
                       f"value (e.g. {feat.name} {'== ' + feat.values[0] if feat.kind == 'enum' else '> 0'})",
                       tok)
            return None
        return BoolFeature(feat.name)

    def _term(self, tree):
        """Return ('feature', Feature, where) or ('value', python value, where)."""
        if tree.data == "name_operand":
            return ("name", str(tree.children[0]), tree.children[0])
        if tree.data == "constant":
            return ("value", str(tree.children[0]) == "true", tree.children[0])
        return ("value", _number(tree.children[0]), tree.children[0])

    def _comparison(self, tree: Tree) -> Condition | None:
        children = tree.children
        raw_terms = [self._term(c) for c in children[0::2]]
        ops = tuple(str(t) for t in children[1::2])
        # A name is a feature unless it stands beside an enum feature, where it is a value.
        names_are_features = [kind == "name" and payload in self.schema for kind, payload, _ in raw_terms]
        terms: list = []
        ok = True
        for i, (kind, payload, where) in enumerate(raw_terms):
            if kind == "name" and not names_are_features[i]:
                neighbours = [raw_terms[j] for j in (i - 1, i + 1) if 0 <= j < len(raw_terms)]
                enum_neighbour = next((self.schema.feature(p) for k, p, _ in neighbours
                                       if k == "name" and p in self.schema
                                       and self.schema.feature(p).kind == "enum"), None)
                if enum_neighbour is not None:
                    terms.append(("enum_value", payload, where))
                    continue
                self._feature(where)  # reports unknown feature with a suggestion
                ok = False
                continue
            terms.append((kind if kind == "value" else "feature", payload, where))
        if not ok:
            return None
        built_terms: list = []
        codes: dict = {}
        for i, op in enumerate(ops):
            left, right = terms[i], terms[i + 1]
            if (left[0] == "feature") == (right[0] == "feature"):
                where = left[2]
                if left[0] == "feature":
                    self.error(f"cannot compare two features ({left[1]} {op} {right[1]}); compare "
                               "a feature with a value", where)
                else:
                    self.error(f"comparison {format_value(left[1])} {op} {format_value(right[1])} "
                               "names no feature", where)
                return None
            feat_term, value_term = (left, right) if left[0] == "feature" else (right, left)
            feat = self.schema.feature(feat_term[1])
            if not self._check_value(feat, value_term, op):
                return None
            if feat.kind == "enum":
                codes.update({v: k for k, v in enumerate(feat.values)})
        for kind, payload, _ in terms:
            if kind == "feature":
                built_terms.append(FeatureRef(payload))
            else:
                built_terms.append(self._coerce(payload, terms, kind))
        return Comparison(tuple(built_terms), ops, codes)

    def _coerce(self, value, terms, kind):
        if kind == "enum_value" or isinstance(value, bool):
            return value
        feats = [self.schema.feature(p) for k, p, _ in terms if k == "feature"]
        if feats and feats[0].kind == "int" and float(value).is_integer():
            return int(value)
        return float(value)

    def _check_value(self, feat: Feature, value_term, op: str) -> bool:
        kind, value, where = value_term
        if feat.kind == "enum":
            if kind != "enum_value":
                self.error(f"feature {feat.name!r} is an enum; compare it with one of its values "
                           f"({', '.join(feat.values)}), got {format_value(value)}", where)
                return False
            if value not in feat.values:
                hint, extra = suggestion(value, feat.values)
                self.error(f"{value!r} is not a value of enum feature {feat.name!r} (values: "
                           f"{', '.join(feat.values)}){extra}", where, suggestion=hint)
                return False
            if op not in ("==", "!="):
                self.error(f"enum feature {feat.name!r} can only be compared with == or !=, got {op}",
                           where)
                return False
            return True
        if feat.kind == "bool":
            if not isinstance(value, bool):
                self.error(f"feature {feat.name!r} is a bool, compared with the number "
                           f"{format_value(value)}; use true or false", where)
                return False
            if op not in ("==", "!="):
                self.error(f"bool feature {feat.name!r} can only be compared with == or !=, got {op}",
                           where)
                return False
            return True
        if isinstance(value, bool) or kind == "enum_value":
            self.error(f"feature {feat.name!r} is a {feat.kind}, compared with {format_value(value)}",
                       where)
            return False
        if value < feat.low or value > feat.high:
            self.warn(f"{format_value(float(value))} is outside the range [{format_value(feat.low)}, "
                      f"{format_value(feat.high)}] of feature {feat.name!r}", where)
        elif op in ("==", "!=") and feat.is_discrete:
            off_grid = feat.off_grid(value)
            if off_grid:
                self.warn(f"{format_value(value)} is not a value of feature {feat.name!r} "
                          f"({off_grid}); {feat.name} never equals it", where)
        return True

    def _membership(self, tree: Tree) -> Condition | None:
        name_tok, *value_trees = tree.children
        feat = self._feature(name_tok)
        if feat is None:
            return None
        values = []
        for vt in value_trees:
            if vt.data == "name_value":
                term = ("enum_value", str(vt.children[0]), vt.children[0])
            elif vt.data == "constant":
                term = ("value", str(vt.children[0]) == "true", vt.children[0])
            else:
                term = ("value", _number(vt.children[0]), vt.children[0])
            if feat.kind in ("float", "int") and not feat.is_discrete:
                self.error(f"'in {{...}}' needs a discrete feature; {feat.name!r} is a continuous "
                           "float (give it a step, or use a range such as 0 < x < 1)", name_tok)
                return None
            if feat.kind == "int" and not isinstance(term[1], bool) \
                    and not float(term[1]).is_integer():
                self.error(f"feature {feat.name!r} is an int; {format_value(term[1])} is not a "
                           "whole number (write the integers it may take)", vt.children[0])
                return None
            if not self._check_value(feat, term, "=="):
                return None
            value = term[1]
            if feat.kind in ("float", "int"):
                value = int(value) if feat.kind == "int" else float(value)
            values.append(value)
        codes = {v: k for k, v in enumerate(feat.values)} if feat.kind == "enum" else {}
        return Membership(feat.name, tuple(values), codes)

    # -- cases -----------------------------------------------------------------------
    def case(self, tree: Tree) -> dict | None:
        case: dict = {}
        ok = True
        for pair in tree.children:
            name_tok, value_tree = pair.children
            name = str(name_tok)
            feat = self._feature(name_tok)
            if feat is None:
                ok = False
                continue
            if name in case:
                self.error(f"feature {name!r} is given twice in this case", name_tok)
                ok = False
                continue
            if value_tree.data == "name_value":
                raw = str(value_tree.children[0])
            elif value_tree.data == "constant":
                raw = str(value_tree.children[0]) == "true"
            else:
                raw = _number(value_tree.children[0])
            try:
                case[name] = feat.check_value(raw)
            except RuleError as err:
                self.error(err.message, value_tree.children[0])
                ok = False
        if not ok:
            return None
        missing = [f.name for f in self.schema.features if f.name not in case]
        if missing:
            self.error(f"case is missing feature(s) {', '.join(missing)}", tree)
            return None
        return {f.name: case[f.name] for f in self.schema.features}


def _position(where) -> tuple[int, int]:
    if isinstance(where, Token):
        return where.line or 0, where.column or 0
    if isinstance(where, Tree):
        meta = where.meta
        if not getattr(meta, "empty", True):
            return meta.line, meta.column
        for child in where.children:
            line, col = _position(child)
            if line:
                return line, col
    if isinstance(where, tuple) and len(where) == 2:
        return where
    return 0, 0


def parse(text: str, *, path: str | None = None, env: str | None = None,
          schema: FeatureSchema | None = None):
    """Parse and check ``text``; return a :class:`~rdr_advice.rdr.KnowledgeBase`.

    ``env`` (an environment id) or ``schema`` supply the features and actions when the file does
    not declare them; a file that names an env or declares a schema must agree with them.
    Raises :class:`RuleSyntaxError` on a grammar error, :class:`RuleErrors` (or a single
    :class:`RuleError`) on semantic errors, each with ``path``, ``line`` and ``column``.
    """
    from .rdr import KnowledgeBase, Rule  # the tree module depends on conditions only

    path = path or "<string>"
    tree = _parse_tree(_parser(), text, path, what="rule text")

    decls = [c for c in tree.children if c.data != "rule"]
    rule_trees = [c for c in tree.children if c.data == "rule"]
    builder = _Builder(path, None)
    kb_name = env_id = None
    default_action: str | None = None
    default_tok = None
    feature_block = action_block = None
    seen: dict[str, Tree] = {}
    for decl in decls:
        if decl.data in seen:
            builder.error(f"'{_DECL_WORD[decl.data]}' is declared twice (first at line "
                          f"{_position(seen[decl.data])[0]})", decl)
            continue
        seen[decl.data] = decl
        if decl.data == "kb_name":
            kb_name = _unescape(str(decl.children[0]))
        elif decl.data == "env_decl":
            env_id = _unescape(str(decl.children[0]))
        elif decl.data == "features":
            feature_block = decl
        elif decl.data == "actions":
            action_block = decl
        elif decl.data == "default_decl":
            default_tok = decl.children[0].children[0]

    file_schema = None
    if feature_block is not None or action_block is not None:
        if feature_block is None or action_block is None:
            missing = "features" if feature_block is None else "actions"
            where = action_block if feature_block is None else feature_block
            builder.error(f"a file that declares {'actions' if missing == 'features' else 'features'} "
                          f"must declare {missing} too", where)
        else:
            file_schema = _build_schema(builder, feature_block, action_block)
    env_for_schema = env_id or env
    if env_id and env and env_id != env:
        builder.error(f"file is bound to env {env_id!r} but {env!r} was asked for", seen["env_decl"])
    resolved = schema
    if env_for_schema is not None and not builder.errors:
        where = seen.get("env_decl") or (1, 1)
        try:
            env_schema = _env_schema(env_for_schema, declared=file_schema is not None
                                     or resolved is not None)
        except RuleError as err:
            builder.error(err.message, where)
            env_schema = None
        if env_schema is not None:
            if resolved is not None and resolved != env_schema:
                builder.error(f"the schema given differs from env {env_for_schema!r}'s", (1, 1))
            resolved = env_schema
    if file_schema is not None and resolved is None and env_for_schema is not None \
            and not builder.errors:
        _check_declared_sizes(builder, env_for_schema, file_schema, feature_block, action_block)
    if file_schema is not None:
        if resolved is not None and resolved != file_schema:
            builder.error("the features/actions declared here differ from "
                          + (f"env {env_for_schema!r}'s schema" if env_for_schema else "the schema given")
                          + f"; expected:\n{resolved.describe()}", feature_block)
        resolved = file_schema
    if resolved is None and not builder.errors:
        builder.error("no features: declare 'features { ... }' and 'actions { ... }', or name an "
                      "environment with env \"ID\"", (1, 1))
    if builder.errors:
        _raise(builder, text)
    builder.schema = resolved

    if default_tok is not None and str(default_tok) != "none":
        if str(default_tok) not in resolved.actions:
            _unknown_action(builder, default_tok, resolved)
        else:
            default_action = str(default_tok)

    names: dict[str, Token] = {}

    def build_rule(rt: Tree, parent) -> Rule | None:
        name_tok, cond_tree, concl_tree, *parts = rt.children
        name = str(name_tok)
        ok = True
        if not is_identifier(name):
            builder.error(f"{name!r} is a reserved word and cannot name a rule", name_tok)
            ok = False
        elif name in names:
            builder.error(f"duplicate rule name {name!r} (first at line {names[name].line})", name_tok)
            ok = False
        else:
            names[name] = name_tok
        condition = builder.condition(cond_tree)
        concl_tok = concl_tree.children[0]
        action = None
        if str(concl_tok) != "none":
            if str(concl_tok) in resolved.actions:
                action = str(concl_tok)
            else:
                _unknown_action(builder, concl_tok, resolved)
                ok = False
        cases, case_positions, meta = [], [], {}
        children_trees = []
        for part in parts:
            if part.data == "case":
                case = builder.case(part)
                if case is not None:
                    cases.append(case)
                    case_positions.append(_position(part))
                else:
                    ok = False
            elif part.data == "meta":
                for pair in part.children:
                    key_tok, value_tok = pair.children
                    if str(key_tok) in meta:
                        builder.error(f"meta key {str(key_tok)!r} is given twice", key_tok)
                        ok = False
                    value = (_unescape(str(value_tok)) if isinstance(value_tok, Token)
                             else _number(value_tok.children[0]))
                    meta[str(key_tok)] = value
            else:
                children_trees.extend(part.children)
        line, column = _position(name_tok)
        children = [child for child in (build_rule(t, name) for t in children_trees)
                    if child is not None]
        return Rule(name=name, condition=condition if condition is not None else Constant(False),
                    action=action, cases=cases, meta=meta, line=line, column=column,
                    case_positions=case_positions, children=children)

    top = [build_rule(rt, None) for rt in rule_trees]
    if builder.errors:
        _raise(builder, text)
    kb = KnowledgeBase(schema=resolved, rules=top, default=default_action, name=kb_name,
                       env=env_id, path=path, warnings=_with_lines(builder.warnings, text))
    first_decl = min((_position(d)[0] for d in decls), default=None)
    _attach_comments(text, top, first_decl, kb)
    cornerstone_errors = kb.cornerstone_errors()
    if cornerstone_errors:
        builder.errors.extend(cornerstone_errors)
        _raise(builder, text)
    return kb


_DECL_WORD = {"kb_name": "knowledge_base", "env_decl": "env", "features": "features",
              "actions": "actions", "default_decl": "default"}


def _unknown_action(builder: _Builder, tok: Token, schema: FeatureSchema) -> None:
    hint, extra = suggestion(str(tok), schema.actions)
    builder.error(f"unknown action {str(tok)!r} (actions: {', '.join(schema.actions)}, or none)"
                  f"{extra}", tok, suggestion=hint)


def _build_schema(builder: _Builder, feature_block: Tree, action_block: Tree) -> FeatureSchema | None:
    feats: list[Feature] = []
    seen: dict[str, Token] = {}
    for decl in feature_block.children:
        name_tok = decl.children[0]
        if str(name_tok) in seen:
            builder.error(f"duplicate feature {str(name_tok)!r} (first at line {seen[str(name_tok)].line})",
                          name_tok)
            continue
        seen[str(name_tok)] = name_tok
        feat = builder.feature_decl(decl)
        if feat is not None:
            feats.append(feat)
    actions: list[str] = []
    for tok in action_block.children:
        name = str(tok)
        if name in actions:
            builder.error(f"duplicate action {name!r}", tok)
        elif not is_identifier(name):
            builder.error(f"{name!r} is a reserved word and cannot name an action", tok)
        elif name in seen:
            builder.error(f"action {name!r} has the name of a feature", tok)
        else:
            actions.append(name)
    if not feats and not builder.errors:
        builder.error("'features { }' declares no feature", feature_block)
    if builder.errors:
        return None
    return FeatureSchema(features=tuple(feats), actions=tuple(actions))


def _raise(builder: _Builder, text: str):
    """Raise the builder's errors (one :class:`RuleError`, or :class:`RuleErrors`), carrying
    the warnings found so far as ``warnings``, each with its source line."""
    errors = [e.with_location(text=text) for e in builder.errors]
    err = errors[0] if len(errors) == 1 else RuleErrors(errors)
    err.warnings = tuple(_with_lines(builder.warnings, text))
    raise err


def _with_lines(warnings: list[RuleWarning], text: str) -> list[RuleWarning]:
    """``warnings`` in source order, each with its source line from ``text``."""
    if not warnings:
        return []
    lines = text.split("\n")
    return [w.with_lines(lines) for w in sorted(warnings, key=lambda w: (w.line, w.column))]


def _parse_tree(parser: lark.Lark, text, path: str, *, what: str,
                end: str = "end of file") -> Tree:
    """``text`` parsed by ``parser`` and checked against the limits of :mod:`rdr_advice.limits`;
    every refusal is a :class:`RuleError` with ``path`` and the position."""
    if not isinstance(text, str):
        raise RuleError(f"{what} must be a str, got {type(text).__name__}", path=path)
    try:
        check_text(text)
        tree = parser.parse(text)
        if isinstance(tree, Tree):
            _check_nesting(tree)
    except lark.exceptions.UnexpectedInput as exc:
        raise _syntax_error(exc, text, end).with_location(path=path, text=text) from None
    except RuleError as err:  # a limit, raised by the lexer's callbacks or the checks above
        raise err.with_location(path=path, text=text) from None
    except RecursionError:  # pragma: no cover - the nesting limits keep the parser shallow
        raise RuleSyntaxError("the text is nested too deeply", path=path, line=1,
                              column=1).with_location(text=text) from None
    return tree


def parse_condition(text: str, schema: FeatureSchema, *, path: str | None = None) -> Condition:
    """Parse one condition (``velocity > 0 and not blocked``) against ``schema``.

    Raises :class:`RuleSyntaxError` or :class:`RuleError` with the column inside ``text``.
    """
    path = path or "<condition>"
    tree = _parse_tree(_condition_parser(), text, path, what="a condition")
    builder = _Builder(path, schema)
    cond = builder.condition(tree)
    if builder.errors:
        _raise(builder, text)
    return cond


def parse_command_tree(line: str, *, path: str = "<command>") -> Tree:
    """The parse tree of one REPL command ``line`` (start symbol ``command``; an empty or
    comment-only line gives a ``command`` tree with no children).

    Only the syntax and the limits of :mod:`rdr_advice.limits` are checked here; names are
    checked by whoever walks the tree (:mod:`rdr_advice.session.commands`). Raises
    :class:`RuleSyntaxError` with line 1, the column and what was expected there (the end of
    the line is called ``end of line``).
    """
    return _parse_tree(_command_parser(), line, path, what="a command", end="end of line")


def build_condition(tree, schema: FeatureSchema, *, path: str, text: str) -> Condition:
    """The :class:`Condition` of a ``condition`` subtree of a parse (a rule command's), its
    names and values checked against ``schema``. Raises :class:`RuleError` (or
    :class:`RuleErrors`) positioned in ``text``, the text that was parsed."""
    builder = _Builder(path, schema)
    cond = builder.condition(tree)
    if builder.errors:
        _raise(builder, text)
    return cond


def format_case(case: Mapping) -> str:
    """A case as the rule language writes it: ``{ a: 1.0, b: true }``."""
    return "{ " + ", ".join(f"{k}: {format_value(v)}" for k, v in case.items()) + " }"


def check_writable(kb) -> None:
    """Raise :class:`RuleError` (naming the rule) when the text of ``kb`` would not load back to
    it: a condition or meta number that is NaN or infinite, a condition nested deeper than
    ``MAX_NESTING``, rules nested deeper than ``MAX_EXCEPT_DEPTH``, or a string or comment that a
    rule file cannot hold. Knowledge bases that were loaded always pass; this guards the ones
    changed or built in code. Walks the tree without recursion."""
    for what, value in (("the knowledge base's name", kb.name), ("the env id", kb.env)):
        if value is not None:
            check_string(value, what)
    for comment in kb.comments:
        _check_comment(comment, "a comment above the declarations")
    stack = [(rule, 1) for rule in kb.top_rules]
    while stack:
        rule, level = stack.pop()
        where = f"rule {rule.name!r}"
        if level > MAX_EXCEPT_DEPTH:
            raise RuleError(f"{where} is nested more than {MAX_EXCEPT_DEPTH} 'except' levels deep")
        check_condition(rule.condition, f"the condition of {where}")
        for key, value in rule.meta.items():
            if isinstance(value, str):
                check_string(value, f"meta {key!r} of {where}")
            else:
                finite_number(value, f"meta {key!r} of {where}")
        for comment in rule.comments:
            _check_comment(comment, f"a comment of {where}")
        stack.extend((child, level + 1) for child in rule.children)


def _check_comment(comment: str, what: str) -> None:
    if "\n" in comment:
        raise RuleError(f"{what} holds a line break; a comment is one line")
    check_string(comment, what)


def _env_schema(env_id: str, *, declared: bool) -> FeatureSchema | None:
    """The schema the environment ``env_id`` publishes, which a file bound to it must agree
    with (:func:`rdr_advice.environments.published_schema`). ``None`` for an env such as
    gymnasium's ``CartPole-v1`` that publishes none when features are ``declared`` (in the file
    or given): they are its observation's, in order (see :mod:`rdr_advice.wrappers`).
    :class:`RuleError` for an unknown env, or one that publishes none when none are declared.
    """
    from .environments import published_schema

    schema = published_schema(env_id)
    if schema is None and not declared:
        raise RuleError(f"environment {env_id!r} publishes no FeatureSchema; declare its "
                        "observation's features in order with 'features { ... }' and its "
                        "actions with 'actions { ... }' after the env line")
    return schema


def _check_declared_sizes(builder, env_id: str, schema: FeatureSchema, feature_block,
                          action_block) -> None:
    """A file's declared features and actions for an env that publishes no schema must be one
    per observation value and one per action (:func:`rdr_advice.environments.space_sizes`;
    nothing is checked for an env gymnasium does not know)."""
    from .environments import space_sizes
    from .wording import counted

    dims, n_actions = space_sizes(env_id)
    if dims is not None and dims != len(schema.features):
        builder.error(f"{counted(len(schema.features), 'feature')} declared for {env_id!r}, whose "
                      f"observation has {dims} values: declare one feature per value, in "
                      "observation order", feature_block)
    if n_actions is not None and n_actions != len(schema.actions):
        builder.error(f"{counted(len(schema.actions), 'action')} declared for {env_id!r}, which has "
                      f"{n_actions}: declare one name per action, in the order of its "
                      "Discrete action space", action_block)


def _declares_features(kb) -> bool:
    """Whether the text of ``kb`` (bound to an env) declares its features: when the env's
    profile declares no schema, or one that differs from the knowledge base's."""
    try:
        return _env_schema(kb.env, declared=True) != kb.schema
    except RuleError:  # an unknown env id: the file names it only, as before
        return False


def format_kb(kb) -> str:
    """The canonical text of a knowledge base (what ``rdr-advice fmt`` prints).

    The text loads back to an equal knowledge base; one that could not (see
    :func:`check_writable`) is refused with :class:`RuleError` instead of written.
    """
    check_writable(kb)
    out: list[str] = [f"#{c}" for c in kb.comments]
    if kb.name is not None:
        out.append(f"knowledge_base {_escape(kb.name)}")
    if kb.env is not None:
        out.append(f"env {_escape(kb.env)}")
    if kb.env is None or _declares_features(kb):
        out.append(kb.schema.describe())
    out.append(f"default {kb.default or 'none'}")
    if kb.top_rules:
        out.append("")

    def emit(rule, depth: int) -> None:
        pad = "  " * depth
        action = rule.action or "none"
        out.extend(f"{pad}#{c}" for c in rule.comments)
        out.append(f"{pad}rule {rule.name}: if {rule.condition.text()} then {action}")
        if rule.meta:
            items = ", ".join(f"{k}: {_escape(v) if isinstance(v, str) else format_value(v)}"
                              for k, v in rule.meta.items())
            out.append(f"{pad}  meta {{ {items} }}")
        for case in rule.cases:
            out.append(f"{pad}  case {format_case(case)}")
        if rule.children:
            out.append(f"{pad}  except {{")
            for child in rule.children:
                emit(child, depth + 2)
            out.append(f"{pad}  }}")

    for rule in kb.top_rules:
        emit(rule, 0)
    return "\n".join(out) + "\n"

