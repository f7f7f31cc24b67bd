"""Parsing the interactive trainer's command lines into typed commands.

A line is parsed by the rule language's grammar (``grammars/advice.lark``, start symbol
``command``; :func:`rdr_advice.language.parse_command_tree`), so a rule typed at the prompt is
read by the very productions that read a rule file, and a syntax error says what was expected
where (``rule x: if velocity > 0 and then push_right`` -> ``unexpected 'then' (a reserved
word); expected '(', 'false', 'not', 'true', a name, a number`` under ``then``). The tree is then
walked into one of the frozen dataclasses below, every name checked against the knowledge base:
features and values (through :func:`rdr_advice.language.build_condition`), actions, rule names.

Every error is a :class:`~rdr_advice.errors.RuleError` with ``path`` ``"<command>"``, line 1,
the 1-based column of the offending word and the line as its ``source_line``, so a front end
draws the caret with :meth:`~rdr_advice.errors.RuleError.caret`. A syntax error at the first
word is an unknown command, with a did-you-mean.

Adding a command: a production in the grammar (see the comment above ``command`` there), a
typed command here with its entry in :data:`COMMAND_HELP` and a case in :func:`parse_command`,
and a handler in :data:`rdr_advice.session.state.HANDLERS`.
"""

from __future__ import annotations

from dataclasses import dataclass

from lark import Token, Tree

from ..conditions import Condition
from ..errors import RuleError, did_you_mean, suggestion
from ..limits import parse_number
from ..language import unquote
from ..rdr import KnowledgeBase

__all__ = [
    "COMMAND_HELP",
    "COMMAND_NAMES",
    "ALIASES",
    "COMMAND_PATH",
    "Command",
    "Show", "Why", "Advise", "NewRule", "Exempt", "Suggest", "Cases", "Rules", "SetState",
    "Reset", "Undo", "Save", "Continue", "Quit", "Help", "Propose", "Accept", "Reject",
    "Frame",
    "Coverage",
    "ALL",
    "parse_command",
    "command_error",
]

#: command -> (usage, one-line help), in the order ``help`` lists them
COMMAND_HELP: dict[str, tuple[str, str]] = {
    "show": ("show", "the state, the agent's intended action and how, the rules' advice, "
                     "the difference list"),
    "why": ("why [RULE]", "the path of rules that fired and the effective condition"),
    "advise": ("advise ACTION", "one-off advice for this state only, then resume training"),
    "rule": ("rule [NAME:] if CONDITION then ACTION [exempt all|R1,R2]",
             "add a rule for this state, checked against the cornerstone cases"),
    "exempt": ("exempt all|R1,R2", "accept the refused rule's change for those rules' cases"),
    "suggest": ("suggest [ACTION]", "ranked conditions that hold here and exclude conflicts"),
    "cases": ("cases [RULE]", "the cornerstone cases"),
    "rules": ("rules", "the knowledge base as rule-file text"),
    "state": ("state NAME=VALUE ...", "set features of the current state (when not training)"),
    "reset": ("reset [SEED]", "take a reset state of the environment (when not training)"),
    "undo": ("undo", "take back the last accepted change of this session"),
    "save": ("save", "write the rule file now (it is saved after every change anyway)"),
    "continue": ("continue [N]", "resume training (pause again after N steps)"),
    "quit": ("quit", "end the session; every accepted change is already saved"),
    "propose": ("propose [FILE]", "review the rules of FILE (e.g. from `rdr-advice induce`) "
                                  "one at a time; without FILE, show the current one"),
    "accept": ("accept", "add the proposed rule, checked against the cornerstone cases"),
    "reject": ("reject [all]", "skip the proposed rule (all: end the review)"),
    "frame": ("frame", "write the current state's frame to a PNG and print its path"),
    "coverage": ("coverage [LOG]", "where the rules advise: over the states visited so far "
                                   "(training), the whole state space (editing), or LOG's states"),
    "help": ("help [COMMAND]", "this list, or one command's usage"),
}
COMMAND_NAMES: tuple[str, ...] = tuple(COMMAND_HELP)
#: other words for commands (the grammar's CMD_QUIT, CMD_CONTINUE and CMD_HELP take them too)
ALIASES = {"exit": "quit", "q": "quit", "c": "continue", "?": "help"}
#: the ``path`` of every error in a command line
COMMAND_PATH = "<command>"

#: ``exempt all``: every rule whose cornerstones the refused rule would change
ALL = "all"


@dataclass(frozen=True)
class Command:
    """A parsed command line; ``name`` is the command (as in :data:`COMMAND_HELP`), ``column``
    the 1-based column of its first word."""

    name = ""
    column: int


@dataclass(frozen=True)
class Show(Command):
    name = "show"


@dataclass(frozen=True)
class Why(Command):
    """``why [RULE]``: ``rule`` is a rule of the knowledge base, or ``None`` for the current
    state's concluding rule."""

    name = "why"
    rule: str | None = None


@dataclass(frozen=True)
class Advise(Command):
    """``advise ACTION``: ``action`` is an action of the schema or ``None`` (``none``), at
    ``action_column``."""

    name = "advise"
    action: str | None = None
    action_column: int = 0


@dataclass(frozen=True)
class NewRule(Command):
    """``rule [NAME:] if CONDITION then ACTION [exempt all|R1,R2]``.

    ``condition`` is checked against the schema (not yet against the current case); ``exempt``
    is ``()`` without ``exempt``, :data:`ALL` for ``exempt all``, or the rule names given. The
    columns place errors found later (a duplicate name, a condition false for the case).
    """

    name = "rule"
    rule_name: str | None = None
    rule_name_column: int = 0
    condition: Condition | None = None
    condition_column: int = 0
    action: str | None = None
    exempt: tuple[str, ...] | str = ()


@dataclass(frozen=True)
class Exempt(Command):
    """``exempt all|R1,R2``: ``owners`` is :data:`ALL` or the rule names given."""

    name = "exempt"
    owners: tuple[str, ...] | str = ()


@dataclass(frozen=True)
class Suggest(Command):
    """``suggest [ACTION]``: ``given`` says whether an action was named (``action`` may be
    ``None`` for ``none``); without one the refused rule's action is meant."""

    name = "suggest"
    action: str | None = None
    given: bool = False


@dataclass(frozen=True)
class Cases(Command):
    """``cases [RULE]``: the cornerstone cases, of ``rule`` only when one is named."""

    name = "cases"
    rule: str | None = None


@dataclass(frozen=True)
class Rules(Command):
    name = "rules"


@dataclass(frozen=True)
class SetState(Command):
    """``state NAME=VALUE ...``: ``values`` maps feature names to values of their types."""

    name = "state"
    values: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class Reset(Command):
    """``reset [SEED]``: ``seed`` is a non-negative int or ``None``."""

    name = "reset"
    seed: int | None = None


@dataclass(frozen=True)
class Undo(Command):
    name = "undo"


@dataclass(frozen=True)
class Save(Command):
    name = "save"


@dataclass(frozen=True)
class Continue(Command):
    """``continue [N]``: ``steps`` is a positive int, or ``None`` (to the next pause)."""

    name = "continue"
    steps: int | None = None


@dataclass(frozen=True)
class Quit(Command):
    name = "quit"


@dataclass(frozen=True)
class Help(Command):
    """``help [COMMAND]``: ``topic`` is a command name (aliases resolved) or ``None``."""

    name = "help"
    topic: str | None = None


@dataclass(frozen=True)
class Propose(Command):
    """``propose [FILE]``: ``path`` is the rule file whose rules to review (``None``: show the
    proposal under review), at ``path_column``."""

    name = "propose"
    path: str | None = None
    path_column: int = 0


@dataclass(frozen=True)
class Accept(Command):
    name = "accept"


@dataclass(frozen=True)
class Reject(Command):
    """``reject [all]``: ``all`` ends the review."""

    name = "reject"
    all: bool = False


@dataclass(frozen=True)
class Coverage(Command):
    """``coverage [LOG]``: ``path`` is a training's log (``states.jsonl`` or
    ``interactions.jsonl``) whose states to measure over (``None``: the states visited so far
    when training, the whole state space when editing), at ``path_column``."""

    name = "coverage"
    path: str | None = None
    path_column: int = 0


@dataclass(frozen=True)
class Frame(Command):
    """``frame``: the current state's frame as a PNG."""

    name = "frame"


def command_error(message: str, column: int, line: str) -> RuleError:
    """An error in the command ``line`` at the 1-based ``column`` (``0``: no place in it)."""
    return RuleError(message, path=COMMAND_PATH, line=1, column=max(column, 0),
                     source_line=line)


def parse_command(line: str, kb: KnowledgeBase) -> Command | None:
    """The typed command of ``line``, its names checked against ``kb``; ``None`` for a blank or
    comment-only line. Raises :class:`RuleError` (see the module docstring)."""
    from ..language import parse_command_tree

    try:
        tree = parse_command_tree(line, path=COMMAND_PATH)
    except RuleError as err:
        raise _explain_syntax_error(err, line) from None
    if not tree.children:
        return None
    try:
        return _Walker(line, kb).command(tree.children[0])
    except RuleError as err:  # one error, placed in the line (several: the first)
        first = (getattr(err, "errors", None) or [err])[0]
        raise RuleError(first.message, path=COMMAND_PATH, line=1, column=first.column,
                        source_line=line, suggestion=first.suggestion) from None


def _explain_syntax_error(err: RuleError, line: str) -> RuleError:
    """An unknown command for an error at the first word; else the error with the usage of the
    command it is in."""
    first = len(line) - len(line.lstrip())
    words = line.split()
    if not words or err.column != first + 1:
        usage = _usage_of(words[0]) if words else None
        message = err.message + (f" (usage: {usage})" if usage else "")
        return command_error(message, err.column, line)
    word = words[0]
    hint = did_you_mean(word, list(COMMAND_HELP) + list(ALIASES))
    extra = f"; did you mean {hint!r}?" if hint else "; type help for the commands"
    return RuleError(f"unknown command {word!r}{extra}", path=COMMAND_PATH, line=1,
                     column=first + 1, source_line=line, suggestion=hint)


def _usage_of(word: str) -> str | None:
    name = ALIASES.get(word, word)
    return COMMAND_HELP[name][0] if name in COMMAND_HELP else None


class _Walker:
    """Turns a ``command`` parse tree into a typed command, checking names against ``kb``."""

    def __init__(self, line: str, kb: KnowledgeBase) -> None:
        self.line = line
        self.kb = kb

    def error(self, message: str, where) -> RuleError:
        return command_error(message, _column(where), self.line)

    def command(self, tree: Tree) -> Command:
        word, *parts = tree.children
        column = word.column
        kind = tree.data
        if kind == "show_cmd":
            return Show(column)
        if kind == "why_cmd":
            return Why(column, self.rule_name(parts[0]) if parts else None)
        if kind == "advise_cmd":
            token = parts[0].children[0]
            return Advise(column, self.action(token), token.column)
        if kind == "rule_cmd":
            return self.new_rule(column, parts)
        if kind == "exempt_cmd":
            return Exempt(column, self.owners(parts[0]))
        if kind == "suggest_cmd":
            if not parts:
                return Suggest(column)
            return Suggest(column, self.action(parts[0].children[0]), True)
        if kind == "cases_cmd":
            return Cases(column, self.rule_name(parts[0]) if parts else None)
        if kind == "rules_cmd":
            return Rules(column)
        if kind == "state_cmd":
            return SetState(column, tuple(self.assignment(p) for p in parts))
        if kind == "reset_cmd":
            seed = self.whole_number(parts[0], "reset takes a seed (a non-negative int)",
                                     least=0) if parts else None
            return Reset(column, seed)
        if kind == "undo_cmd":
            return Undo(column)
        if kind == "save_cmd":
            return Save(column)
        if kind == "continue_cmd":
            steps = self.whole_number(parts[0], "continue takes a number of steps (a positive "
                                      "int)", least=1) if parts else None
            return Continue(column, steps)
        if kind == "quit_cmd":
            return Quit(column)
        if kind == "help_cmd":
            topic = None
            if parts:
                topic = ALIASES.get(str(parts[0]), str(parts[0]))
                if topic not in COMMAND_HELP:
                    raise self.error(f"no command {str(parts[0])!r}", parts[0])
            return Help(column, topic)
        if kind == "propose_cmd":
            return Propose(column, *self.path(parts))
        if kind == "accept_cmd":
            return Accept(column)
        if kind == "reject_cmd":
            return Reject(column, bool(parts))
        if kind == "frame_cmd":
            return Frame(column)
        if kind == "coverage_cmd":
            return Coverage(column, *self.path(parts))
        raise self.error(f"no command {kind!r}", word)  # pragma: no cover - the grammar's

    # -- the parts of commands -----------------------------------------------------------
    def new_rule(self, column: int, parts: list) -> NewRule:
        from ..language import build_condition, is_identifier

        rule_name = name_column = None
        if isinstance(parts[0], Tree) and parts[0].data == "rule_name":
            token = parts.pop(0).children[0]
            if not is_identifier(str(token)):
                raise self.error(f"{str(token)!r} is not a valid rule name (an identifier, not "
                                 "a reserved word)", token)
            rule_name, name_column = str(token), token.column
        condition_tree, conclusion, *rest = parts
        condition = build_condition(condition_tree, self.kb.schema, path=COMMAND_PATH,
                                    text=self.line)
        action = self.action(conclusion.children[0])
        exempt: tuple[str, ...] | str = ()
        if rest:
            exempt = self.owners(rest[0].children[1])
        return NewRule(column, rule_name, name_column or 0, condition,
                       _column(condition_tree), action, exempt)

    def action(self, token: Token) -> str | None:
        """An action of the schema, or ``None`` for ``none``."""
        if token.type == "NONE":
            return None
        try:
            self.kb.schema.action_index(str(token))
        except RuleError as err:
            raise self.error(err.message, token) from None
        return str(token)

    def rule_name(self, token: Token) -> str:
        try:
            self.kb.rule(str(token))
        except RuleError as err:
            raise self.error(err.message, token) from None
        return str(token)

    def owners(self, tree: Tree) -> tuple[str, ...] | str:
        if tree.children[0].type == "CMD_ALL":
            return ALL
        return tuple(dict.fromkeys(self.rule_name(t) for t in tree.children))

    def path(self, parts: list) -> tuple[str | None, int]:
        """A command's optional file path (a STRING or a PATH) and its column (``None, 0``
        without one)."""
        if not parts:
            return None, 0
        token = parts[0]
        return (unquote(str(token)) if token.type == "STRING" else str(token)), token.column

    def whole_number(self, tree: Tree, what: str, *, least: int) -> int:
        token = tree.children[0]
        value = parse_number(str(token), line=1, column=token.column)
        if not isinstance(value, int) or value < least:
            raise self.error(f"{what}, got {str(token)!r}", token)
        return value

    def assignment(self, tree: Tree) -> tuple[str, object]:
        name_token, value_tree = tree.children
        try:
            feature = self.kb.schema.feature(str(name_token))
        except RuleError as err:
            raise self.error(err.message, name_token) from None
        return feature.name, self.value(feature, value_tree)

    def value(self, feature, tree: Tree):
        """The value of a ``NAME=VALUE`` pair, of ``feature``'s type."""
        token = tree.children[0]
        raw = str(token)
        if feature.kind == "bool":
            if raw.lower() not in ("true", "false"):
                raise self.error(f"feature {feature.name!r} is a bool: give true or false, got "
                                 f"{raw!r}", token)
            return raw.lower() == "true"
        if feature.kind == "enum":
            if raw not in feature.values:
                hint, extra = suggestion(raw, feature.values)
                raise self.error(f"{raw!r} is not a value of {feature.name!r} (values: "
                                 f"{', '.join(feature.values)}){extra}", token)
            return raw
        article = "an" if feature.kind == "int" else "a"
        if token.type != "SIGNED_NUMBER":
            raise self.error(f"feature {feature.name!r} is {article} {feature.kind}, got "
                             f"{raw!r}", token)
        value = parse_number(raw, line=1, column=token.column)
        if feature.kind == "int":
            if not float(value).is_integer():
                raise self.error(f"feature {feature.name!r} is an int, got {raw!r}", token)
            return int(value)
        return float(value)


def _column(where) -> int:
    """The 1-based column of a token or of the first token of a tree."""
    if isinstance(where, Token):
        return where.column or 0
    meta = where.meta
    if not getattr(meta, "empty", True):
        return meta.column
    for child in where.children:
        column = _column(child)
        if column:
            return column
    return 0
