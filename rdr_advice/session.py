"""The trainer's session: the commands of the interactive trainer, with no user interface.

A :class:`Session` holds a knowledge base, the rule file it lives in and the journal beside that
file (``FILE.journal``), and a *current case*: the state the agent is paused at (or, when editing
without training, a state the trainer set). :meth:`Session.execute` runs one command line and
returns a :class:`Reply` (the text to show and, for the commands that end a pause, an
:class:`Outcome`). The prompt_toolkit front end (:mod:`rdr_advice.repl`) and the tests drive it
the same way.

Commands
========

====================================  =========================================================
``show``                              the current state, what the agent intends and why, the
                                      rules' advice, the difference list against the concluding
                                      rule's cornerstone
``why [RULE]``                        the path of rules that fired and the effective condition
                                      (of the concluding rule, or of ``RULE``)
``advise ACTION``                     one-off advice for this state only; training resumes
``rule [NAME:] if COND then ACTION``  add a rule for the current case where RDR puts it;
``  [exempt all | exempt R1,R2]``     refused while it changes cornerstone cases that neither
                                      the condition excludes nor ``exempt`` accepts
``exempt all | exempt R1,R2``         accept the refused rule's change for those rules' cases
``suggest [ACTION]``                  ranked candidate conditions (that hold here and exclude the
                                      conflicting cornerstones)
``cases [RULE]``                      the cornerstone cases
``rules``                             the knowledge base as rule-file text
``state NAME=VALUE ...``              set (or change features of) the current case (editing)
``reset [SEED]``                      take a reset state of the environment (editing)
``undo``                              take back the last accepted change of this session
``save``                              write the rule file now (it is written after every change)
``continue [N]``                      resume training (for ``N`` steps, then pause again)
``quit``                              end the session (training stops; nothing is lost)
``help [COMMAND]``                    the commands, or one command's usage
====================================  =========================================================

Nothing lost
============
Every accepted change (a rule, an undo) is written to the rule file at once with
:func:`~rdr_advice.store.atomic_write_text` (a temporary file, flushed and fsynced, renamed over
the target) and then an entry is appended to the journal (one JSON object per line, fsynced).
A crash or a kill at any moment therefore leaves a rule file that loads and holds every change
that was reported accepted; quitting has nothing left to write. A rule that was refused is not a
change: it stays pending (for ``exempt``) only until the next rule or the end of the pause.

Errors in a command (syntax, unknown names or actions, a condition false for the current case)
are returned as a reply whose text shows the command line with a caret under the column and a
message; the session goes on.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import re
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .errors import (ConfigError, Conflict, DuplicateRuleName, RdrAdviceError, RuleError,
                     did_you_mean)
from .rdr import KnowledgeBase, Proposal
from .store import Journal, JournalWarning, atomic_write_text
from .wording import counted

__all__ = [
    "Session",
    "SessionConfig",
    "PauseInfo",
    "Reply",
    "Outcome",
    "COMMAND_HELP",
    "COMMAND_NAMES",
    "CONTINUE",
    "QUIT",
    "ADVISE",
]

#: outcome kinds: resume training, end the session, resume with one-off advice for this state
CONTINUE, QUIT, ADVISE = "continue", "quit", "advise"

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
    "help": ("help [COMMAND]", "this list, or one command's usage"),
}
COMMAND_NAMES: tuple[str, ...] = tuple(COMMAND_HELP)
_ALIASES = {"exit": "quit", "q": "quit", "c": "continue", "?": "help"}

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class SessionConfig:
    """How a session stamps and stores changes."""

    author: str | None = None
    """Who makes the changes (kept as the new rules' ``by`` provenance; default: ``$USER``)."""
    via: str = "repl"
    """Where the changes come from (the new rules' ``via`` provenance)."""
    journal: bool = True
    """Append an entry to ``FILE.journal`` after every accepted change."""
    suggestions: int = 10
    """How many suggested conditions ``suggest`` lists."""


@dataclass(frozen=True)
class PauseInfo:
    """What the agent shows at a pause (all optional; ``None`` when not training).

    ``reason`` says why training paused; ``intended`` is the action the agent is about to take
    and ``how`` how it chose it (``"exploration"``, ``"greedy policy"``, ``"stored advice: rule
    r1"``, ``"stored advice: cluster 4"``); ``frame`` the path of a PNG of the rendered state.
    """

    reason: str | None = None
    episode: int | None = None
    step: int | None = None
    intended: str | None = None
    how: str | None = None
    frame: str | None = None


@dataclass(frozen=True)
class Outcome:
    """A command that ends the pause: ``kind`` is :data:`CONTINUE` (``steps``: pause again
    after that many steps, ``None``: at the next pause the policy chooses), :data:`QUIT`, or
    :data:`ADVISE` (``action``: take it on this step, then resume)."""

    kind: str
    steps: int | None = None
    action: str | None = None


@dataclass(frozen=True)
class Reply:
    """The answer to one command line: ``text`` to show (may be empty), ``error`` when the
    command was refused or wrong (the text then holds the caret and message), ``outcome`` when
    the command ends the pause."""

    text: str = ""
    error: bool = False
    outcome: Outcome | None = None


@dataclass
class _Change:
    """One accepted rule, with what undo needs to take it back."""

    rule: str
    cases_before: dict[str, list[dict]] = field(default_factory=dict)


@dataclass
class _Pending:
    """A refused rule, kept for ``exempt``."""

    name: str | None
    condition: str
    action: str | None
    exempt: frozenset[str]
    proposal: Proposal


class Session:
    """The interactive trainer's state and commands (see the module docstring).

    ``kb`` is the knowledge base (changed in place), ``path`` the rule file it is saved to after
    every accepted change. ``training`` says whether an agent is attached (``advise`` and
    ``continue`` are for training; ``state`` and ``reset`` for editing without it).
    ``reset_case`` (optional) returns a reset state of the environment for ``reset [SEED]``.
    ``on_change`` (optional) is called with the session after every accepted change (the human
    user keeps the agent's rule model in step with it).
    """

    def __init__(self, kb: KnowledgeBase, path: str | os.PathLike, *,
                 config: SessionConfig | None = None, training: bool = False,
                 reset_case: Callable[[int | None], Mapping] | None = None,
                 on_change: Callable[["Session"], None] | None = None) -> None:
        if not isinstance(kb, KnowledgeBase):
            raise ConfigError(f"a Session needs a KnowledgeBase, got {type(kb).__name__}")
        self.kb = kb
        self.path = Path(path)
        self.config = config or SessionConfig()
        self.journal = Journal.beside(self.path)
        self.training = bool(training)
        self.reset_case = reset_case
        self.on_change = on_change
        self.case: dict | None = None
        self.pause: PauseInfo | None = None
        self.changes: list[_Change] = []
        self.accepted = 0
        self._pending: _Pending | None = None
        self._start = 0
        self._warnings: list[str] = []
        self._summarised = False
        self._file_sha256: str | None = None
        self.no_one_off: str | None = None
        """Why ``advise`` is refused (the agent cannot keep single-state advice), or None."""
        self.no_rules: str | None = None
        """Why ``rule`` is refused (the agent keeps no rules), or None."""

    # -- opening -------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | os.PathLike, *, env: str | None = None, schema=None,
             config: SessionConfig | None = None, **kwargs) -> "Session":
        """A session on the rule file at ``path``.

        An existing file is loaded (``env``/``schema`` supply its features when it declares
        none). A missing file is created, empty, bound to ``env`` (or declaring ``schema``'s
        features), and written at once so that it exists and loads from the start; without
        ``env`` or ``schema`` a missing file is a :class:`ConfigError`.
        """
        from . import load

        target = Path(path)
        if target.exists():
            kb = load(target, env=env, schema=schema)
            session = cls(kb, target, config=config, **kwargs)
            session._reconcile_journal()
            return session
        if schema is None and env is None:
            raise ConfigError(f"rule file {str(target)!r} does not exist; give --env ID to "
                              "create it for an environment")
        if not target.parent.is_dir():
            raise ConfigError(f"cannot create rule file {str(target)!r}: there is no folder "
                              f"{str(target.parent)!r}; create it first or choose another path")
        if schema is None:
            from .environments import schema_for_env

            schema = schema_for_env(env)
        kb = KnowledgeBase.empty(schema, env=env)
        session = cls(kb, target, config=config, **kwargs)
        session._store({"op": "create", "env": env})
        return session

    # -- the current case ----------------------------------------------------------------
    def set_case(self, case: Mapping, pause: PauseInfo | None = None) -> dict:
        """Make ``case`` the current case (checked against the schema, out-of-range values
        allowed) and ``pause`` what the agent shows about it. A pending refused rule is
        dropped: it was for the previous case."""
        self.case = self.kb.schema.check(case, strict_range=False)
        self.pause = pause
        self._pending = None
        return self.case

    # -- running commands ----------------------------------------------------------------
    def execute(self, line: str) -> Reply:
        """Run one command line (see the module docstring); never raises for bad input."""
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            return Reply()
        start = len(line) - len(line.lstrip())
        match = re.match(r"\S+", line[start:])
        word = match.group(0)
        rest_col = start + len(word)
        name = _ALIASES.get(word, word)
        self._start = start
        try:
            if name not in COMMAND_HELP:
                hint = did_you_mean(word, list(COMMAND_HELP) + list(_ALIASES))
                extra = f"; did you mean {hint!r}?" if hint else "; type help for the commands"
                raise _error(f"unknown command {word!r}{extra}", start)
            handler = getattr(self, "_cmd_" + name)
            reply = handler(line[rest_col:], rest_col)
            if self._warnings:
                text = "\n".join(([reply.text] if reply.text else []) + self._warnings)
                self._warnings = []
                reply = Reply(text, reply.error, reply.outcome)
            return reply
        except RuleError as err:
            return Reply(_format_error(err, line), error=True)
        except RdrAdviceError as err:
            return Reply(f"error: {err}", error=True)

    # -- commands ------------------------------------------------------------------------
    def _cmd_help(self, rest: str, col: int) -> Reply:
        word = rest.strip()
        if word:
            name = _ALIASES.get(word, word)
            if name not in COMMAND_HELP:
                raise _error(f"no command {word!r}", col + rest.index(word))
            usage, text = COMMAND_HELP[name]
            return Reply(f"{usage}\n  {text}")
        lines = ["commands:"]
        for usage, text in COMMAND_HELP.values():
            if len(usage) > 22:
                lines.append(f"  {usage}\n  {'':22}  {text}")
            else:
                lines.append(f"  {usage:22}  {text}")
        lines.append("conditions use the rule language: < <= > >= == !=, a < x < b, not, and, "
                     "or, in {...}, (...)")
        return Reply("\n".join(lines))

    def _cmd_show(self, rest: str, col: int) -> Reply:
        _no_args(rest, col, "show")
        case = self._need_case()
        lines = []
        pause = self.pause
        where = []
        if pause is not None:
            if pause.episode is not None:
                where.append(f"episode {pause.episode}")
            if pause.step is not None:
                where.append(f"step {pause.step}")
            if pause.reason and not self.training:
                where.append(pause.reason)
        head = "state" + (f" ({', '.join(where)})" if where else "")
        if pause is not None and pause.reason and self.training:
            head += f"; paused: {pause.reason}"
        lines.append(head)
        width = max(len(n) for n in self.kb.schema.names)
        for name in self.kb.schema.names:
            lines.append(f"  {name:<{width}}  {_short(case[name])}")
        if pause is not None and pause.intended is not None:
            how = f" ({pause.how})" if pause.how else ""
            lines.append(f"agent intends: {pause.intended}{how}")
        conclusion = self.kb.classify(case)
        lines.append("rules advise:  " + _describe_conclusion(conclusion))
        lines.extend(self._difference_lines(case))
        if pause is not None and pause.frame:
            lines.append(f"frame: {pause.frame}")
        return Reply("\n".join(lines))

    def _difference_lines(self, case: dict, limit: int = 3) -> list[str]:
        diffs = self.kb.difference(case)
        if not diffs:
            return ["difference: no rule on the path has a cornerstone case"]
        lines = []
        for diff in diffs[:limit]:
            lines.append(f"difference against the cornerstone of rule {diff.rule}:")
            w = max(len(r.feature) for r in diff.rows)
            lines.append(f"  {'feature':<{w}}  {'this state':>12}  {'cornerstone':>12}")
            for row in diff.rows:
                mark = "  *" if row.differs else ""
                lines.append(f"  {row.feature:<{w}}  {_short(row.case_value):>12}  "
                             f"{_short(row.cornerstone_value):>12}{mark}")
        if len(diffs) > limit:
            lines.append(f"  ({counted(len(diffs) - limit, 'more cornerstone')} of rule "
                         f"{diffs[0].rule}; see cases)")
        return lines

    def _cmd_why(self, rest: str, col: int) -> Reply:
        word = rest.strip()
        if word:
            column = col + rest.index(word)
            if " " in word:
                raise _error("why takes at most one rule name", column)
            try:
                self.kb.rule(word)
            except RuleError as err:
                raise _error(err.message, column) from None
            rule = self.kb.rule(word)
            return Reply(f"rule {rule.name}: if {rule.condition.text()} then "
                         f"{rule.action or 'none'}\n"
                         f"path:    {' > '.join(self._path_to(word))}\n"
                         f"reached: {self.kb.effective_condition(word).text()}")
        case = self._need_case()
        conclusion = self.kb.classify(case)
        lines = [f"advice:  {_describe_action(conclusion.action)}"]
        if conclusion.rule is None:
            lines.append("path:    (no rule fires; the root's default concludes)")
            lines.append("because: true")
        else:
            lines.append(f"path:    {' > '.join(conclusion.path)}")
            lines.append(f"because: {self.kb.effective_condition(conclusion.rule).text()}")
        return Reply("\n".join(lines))

    def _path_to(self, name: str) -> list[str]:
        path = [name]
        parent = self.kb.parent_of(name)
        while parent is not None:
            path.insert(0, parent.name)
            parent = self.kb.parent_of(parent.name)
        return path

    def _cmd_advise(self, rest: str, col: int) -> Reply:
        word = rest.strip()
        if not word:
            raise _error("advise wants an action: advise ACTION "
                         f"(actions: {', '.join(self.kb.schema.actions)})", col)
        column = col + rest.index(word)
        if not self.training:
            raise _error("no agent is training (this is the rule editor): advice for one state "
                         "has nobody to take it; keep it as a rule with `rule if ... then "
                         f"{word}`", self._start)
        if self.no_one_off:
            raise _error(self.no_one_off, self._start)
        self._need_case()
        action = self._action(word, column)
        if action is None:
            raise _error("one-off advice is an action; `none` is no advice (use continue)", column)
        return Reply(f"advice for this state: {action}", outcome=Outcome(ADVISE, action=action))

    def _cmd_rule(self, rest: str, col: int) -> Reply:
        if self.no_rules:
            raise _error(self.no_rules, self._start)
        case = self._need_case()
        name, cond_text, cond_col, end_col, action, exempt = self._parse_rule(rest, col)
        name_col = col + len(rest) - len(rest.lstrip())
        try:
            cond = self._condition(cond_text, cond_col, end_col)
            proposal = self.kb.propose(case, action, cond, name=name,
                                       exempt=() if exempt is None else exempt,
                                       meta=self._meta())
            if exempt is None:  # exempt all: every rule whose cornerstones conflict
                exempt = frozenset(c.owner for c in proposal.conflicts)
                proposal = self.kb.propose(case, action, cond, name=name, exempt=exempt,
                                           meta=self._meta())
        except DuplicateRuleName as err:
            raise _error(err.message, name_col) from None
        except RuleError as err:
            if err.column and err.path == "<command>":
                raise
            raise _error(err.message, cond_col) from None
        if proposal.blocking:
            self._pending = _Pending(name, cond.text(), action, frozenset(exempt), proposal)
            return Reply(self._refusal_text(proposal), error=True)
        return self._accept(proposal)

    def _cmd_exempt(self, rest: str, col: int) -> Reply:
        pending = self._pending
        if pending is None:
            raise _error("no refused rule to exempt cornerstones for (exempt follows a rule "
                         "that was refused)", self._start)
        owners = self._parse_exempt(rest, col, pending.proposal)
        case = self._need_case()
        proposal = self.kb.propose(case, pending.action, pending.condition, name=pending.name,
                                   exempt=pending.exempt | owners, meta=self._meta())
        if proposal.blocking:
            self._pending = _Pending(pending.name, pending.condition, pending.action,
                                     pending.exempt | owners, proposal)
            return Reply(self._refusal_text(proposal), error=True)
        return self._accept(proposal)

    def _accept(self, proposal: Proposal) -> Reply:
        before = {c.owner: [dict(x) for x in self.kb.rule(c.owner).cases]
                  for c in proposal.conflicts}
        rule = self.kb.commit(proposal)
        change = _Change(rule.name, before)
        entry = {"op": "add", "rule": rule.name, "parent": proposal.parent,
                 "text": rule.header(), "case": dict(proposal.case),
                 "exempt": sorted({c.owner for c in proposal.conflicts}),
                 "moved": [{"owner": c.owner, "case": c.case} for c in proposal.conflicts]}
        try:
            self._store(entry)
        except BaseException:
            self._take_back(change)
            raise
        self._pending = None
        self.changes.append(change)
        self.accepted += 1
        where = f"an exception of rule {proposal.parent}" if proposal.parent else "a top-level rule"
        lines = [f"added {rule.header()}", f"  as {where}; saved {self.path}"]
        if proposal.conflicts:
            moved = ", ".join(sorted({c.owner for c in proposal.conflicts}))
            moved_cases = counted(len(proposal.conflicts), "exempted cornerstone case")
            verb = "now belongs" if len(proposal.conflicts) == 1 else "now belong"
            lines.append(f"  {moved_cases} of {moved} {verb} to {rule.name}")
        self._changed()
        return Reply("\n".join(lines))

    def _refusal_text(self, proposal: Proposal) -> str:
        blocking = proposal.blocking
        lines = [f"refused: the rule would change {counted(len(blocking), 'cornerstone case')}:"]
        for k, conflict in enumerate(blocking, 1):
            lines.append(f"  {k}. {_describe_conflict(conflict)}")
        owners = ",".join(sorted({c.owner for c in blocking}))
        lines.append("add conditions that exclude them (try `suggest`), or accept the change for "
                     f"them: `exempt {owners}` (or `exempt all`)")
        return "\n".join(lines)

    def _cmd_suggest(self, rest: str, col: int) -> Reply:
        case = self._need_case()
        word = rest.strip()
        if word:
            action = self._action(word, col + rest.index(word))
        elif self._pending is not None:
            action = self._pending.action
        else:
            raise _error("suggest for which action? suggest ACTION "
                         f"(actions: {', '.join(self.kb.schema.actions)})", col)
        current = self.kb.classify(case)
        if current.action == action:
            return Reply(f"this state already gets {_describe_action(action)} "
                         f"({_describe_conclusion(current)})")
        suggestions = self.kb.suggest_conditions(case, action, limit=self.config.suggestions)
        probe = self.kb.propose(case, action, "true", name="_suggest_probe")
        total = len(probe.conflicts)
        if total:  # a condition that excludes none of the conflicts does not help
            suggestions = [s for s in suggestions if s.excludes]
        if not suggestions:
            return Reply("no condition tells this state apart from the conflicting "
                         f"{'cornerstone case' if total == 1 else 'cornerstone cases'}, which "
                         f"{'has' if total == 1 else 'have'} the same values; accept the change "
                         f"with {self._exempting_rule(action, probe)}")
        head = (f"conditions for a rule giving {_describe_action(action)} here"
                + (f" ({counted(total, 'cornerstone case')} "
                   f"{'conflicts' if total == 1 else 'conflict'} with `true`):" if total else
                   " (no cornerstone conflicts):"))
        lines = [head]
        width = max(len(s.text) for s in suggestions)
        for k, s in enumerate(suggestions, 1):
            if total:
                excl = ", ".join(s.excludes) if s.excludes else "nothing"
                note = f"excludes {excl}; {s.remaining} left"
            else:
                note = ""
            lines.append(f"  {k:>2}. {s.text:<{width}}  {note}".rstrip())
        return Reply("\n".join(lines))

    def _exempting_rule(self, action: str | None, probe: Proposal) -> str:
        """The command that accepts a rule for ``action`` here with the exemptions it needs:
        the refused rule (its name and condition) when it was for ``action``, else a rule on
        ``true`` (``probe`` is the proposal of that rule)."""
        pending = self._pending
        if pending is not None and pending.action == action:
            owners = ",".join(sorted(pending.exempt | {c.owner for c in pending.proposal.blocking}))
            name = f"{pending.name}: " if pending.name is not None else ""
            return (f"`rule {name}if {pending.condition} then {action or 'none'} exempt "
                    f"{owners}` (or `exempt all`)")
        owners = ",".join(sorted({c.owner for c in probe.conflicts}))
        return f"`rule if true then {action or 'none'} exempt {owners}`"

    def _cmd_cases(self, rest: str, col: int) -> Reply:
        word = rest.strip()
        stones = self.kb.cornerstones()
        if word:
            try:
                self.kb.rule(word)
            except RuleError as err:
                raise _error(err.message, col + rest.index(word)) from None
            stones = [(o, c) for o, c in stones if o == word]
        if not stones:
            return Reply("no cornerstone cases" + (f" of rule {word}" if word else ""))
        lines = []
        for k, (owner, case) in enumerate(stones, 1):
            action = self.kb.rule(owner).action
            values = ", ".join(f"{n}: {_short(v)}" for n, v in case.items())
            lines.append(f"  {k:>2}. {owner} -> {action or 'none'}  {{ {values} }}")
        return Reply(f"{counted(len(stones), 'cornerstone case')}:\n" + "\n".join(lines))

    def _cmd_rules(self, rest: str, col: int) -> Reply:
        _no_args(rest, col, "rules")
        return Reply(self.kb.dumps().rstrip("\n"))

    def _cmd_state(self, rest: str, col: int) -> Reply:
        if self.training:
            raise _error("the current state is the agent's while training; add rules for it, "
                         "or edit with `rdr-advice repl`", self._start)
        if not rest.strip():
            raise _error("state wants NAME=VALUE pairs (features: "
                         f"{', '.join(self.kb.schema.names)})", col)
        case = dict(self.case or {})
        for match in re.finditer(r"\S+", rest):
            token, column = match.group(0), col + match.start()
            if "=" not in token:
                raise _error(f"state wants NAME=VALUE, got {token!r}", column)
            fname, raw = token.split("=", 1)
            try:
                feat = self.kb.schema.feature(fname)
            except RuleError as err:
                raise _error(err.message, column) from None
            case[fname] = _parse_value(feat, raw, column + len(fname) + 1)
        missing = [n for n in self.kb.schema.names if n not in case]
        if missing:
            raise _error(f"no current state yet: give every feature (missing: "
                         f"{', '.join(missing)})", col)
        try:
            self.set_case(case, PauseInfo())
        except RuleError as err:
            raise _error(err.message, col) from None
        return self._cmd_show("", 0)

    def _cmd_reset(self, rest: str, col: int) -> Reply:
        if self.training:
            raise _error("reset is for editing without training", self._start)
        if self.reset_case is None:
            raise _error("no environment to reset (start with --env ID)", self._start)
        word = rest.strip()
        seed = None
        if word:
            if not word.isdigit():
                raise _error(f"reset takes a seed (a non-negative int), got {word!r}",
                             col + rest.index(word))
            seed = int(word)
        self.set_case(self.reset_case(seed), PauseInfo(reason=f"reset state, seed {seed}"
                                                        if seed is not None else "reset state"))
        return self._cmd_show("", 0)

    def _cmd_undo(self, rest: str, col: int) -> Reply:
        _no_args(rest, col, "undo")
        if not self.changes:
            raise _error("nothing to undo in this session", self._start)
        change = self.changes.pop()
        removed = self._take_back(change)
        self._pending = None
        self.accepted += 1
        self._store({"op": "undo", "rule": change.rule, "text": removed.header(),
                     "restored": sorted(change.cases_before)})
        self._changed()
        lines = [f"undid {removed.header()}; saved {self.path}"]
        if change.cases_before:
            owners = ", ".join(sorted(change.cases_before))
            lines.append(f"  cornerstone cases given back to {owners}")
        return Reply("\n".join(lines))

    def _cmd_save(self, rest: str, col: int) -> Reply:
        _no_args(rest, col, "save")
        self._store({"op": "save"})
        return Reply(f"saved {self.path} ({counted(len(self.kb.rules), 'rule')}, "
                     f"{counted(len(self.kb.cornerstones()), 'cornerstone case')})")

    def _cmd_continue(self, rest: str, col: int) -> Reply:
        if not self.training:
            raise _error("nothing is training (this is the rule editor); quit leaves",
                         self._start)
        word = rest.strip()
        steps = None
        if word:
            if not word.isdigit() or int(word) < 1:
                raise _error(f"continue takes a number of steps (a positive int), got {word!r}",
                             col + rest.index(word))
            steps = int(word)
        return Reply("", outcome=Outcome(CONTINUE, steps=steps))

    def _cmd_quit(self, rest: str, col: int) -> Reply:
        _no_args(rest, col, "quit")
        return Reply(self.closing_summary(), outcome=Outcome(QUIT))

    def farewell(self) -> str:
        """The line that sums the session up (every change is saved already):
        ``FILE: 3 rules, 1 change this session, all saved``."""
        return (f"{self.path}: {counted(len(self.kb.rules), 'rule')}, "
                f"{counted(self.accepted, 'change')} this session, all saved")

    def closing_summary(self) -> str:
        """:meth:`farewell` the first time it is asked for, ``""`` after that, so that the
        front end (at ``quit``, Ctrl-D, Ctrl-C twice) and the command that ran the session
        (after its own report) do not both print it."""
        if self._summarised:
            return ""
        self._summarised = True
        return self.farewell()

    # -- completion ----------------------------------------------------------------------
    def completions(self, text: str) -> tuple[str, list[str]]:
        """Tab completion for the command line ``text`` (what is left of the cursor).

        Returns the word being completed and the candidates that extend it: command names for
        the first word; then, by command, feature names, condition keywords, actions (after
        ``then``, and for ``advise``/``suggest``), rule names (``why``, ``cases``, ``exempt``)
        and ``NAME=`` for ``state``.
        """
        match = re.search(r"[A-Za-z0-9_.\-]*$", text)
        word = match.group(0)
        before = text[:match.start()]
        words = before.split()
        schema = self.kb.schema
        if not words:
            pool = list(COMMAND_HELP)
        else:
            command = _ALIASES.get(words[0], words[0])
            actions = list(schema.actions) + ["none"]
            rule_names = [r.name for r in self.kb.rules]
            if command in ("advise", "suggest"):
                pool = list(schema.actions) if len(words) == 1 else []
            elif command in ("why", "cases"):
                pool = rule_names if len(words) == 1 else []
            elif command == "help":
                pool = list(COMMAND_HELP) if len(words) == 1 else []
            elif command == "exempt":
                owners = ([c.owner for c in self._pending.proposal.blocking]
                          if self._pending is not None else [])
                pool = ["all"] + list(dict.fromkeys(owners + rule_names))
            elif command == "state":
                pool = [f"{n}=" for n in schema.names]
            elif command == "rule":
                if "exempt" in words[1:]:
                    pool = ["all"] + rule_names
                elif "then" in words[1:]:
                    pool = actions if words[-1] == "then" else ["exempt"]
                elif len(words) == 1 or (len(words) == 2 and words[1].endswith(":")):
                    pool = ["if"]
                else:
                    pool = list(schema.names) + ["then", "and", "or", "not", "in", "true",
                                                 "false"]
                    for feat in schema.features:
                        if feat.kind == "enum":
                            pool.extend(feat.values)
            else:
                pool = []
        seen = dict.fromkeys(c for c in pool if c.startswith(word) and c != word)
        return word, list(seen)

    # -- helpers -------------------------------------------------------------------------
    def _need_case(self) -> dict:
        if self.case is None:
            hint = ("`state NAME=VALUE ...`" + (" or `reset`" if self.reset_case else ""))
            raise RuleError(f"no current state: set one with {hint}")
        return self.case

    def _meta(self) -> dict:
        meta: dict = {"by": self.config.author or os.environ.get("USER") or "trainer",
                      "via": self.config.via,
                      "at": _now()}
        if self.pause is not None:
            if self.pause.episode is not None:
                meta["episode"] = int(self.pause.episode)
            if self.pause.step is not None:
                meta["episode_step"] = int(self.pause.step)  # `step` is a reserved word
        return meta

    def _action(self, word: str, column: int) -> str | None:
        if word == "none":
            return None
        if not _IDENT.fullmatch(word):
            raise _error(f"{word!r} is not an action name (actions: "
                         f"{', '.join(self.kb.schema.actions)})", column)
        try:
            self.kb.schema.action_index(word)
        except RuleError as err:
            raise _error(err.message, column) from None
        return word

    def _condition(self, text: str, column: int, end_column: int):
        """Parse condition ``text`` found at ``column`` of the line; an error at the end of
        the text is placed at ``end_column`` (the word after the condition)."""
        from .language import parse_condition

        try:
            return parse_condition(text, self.kb.schema)
        except RuleError as err:
            errors = getattr(err, "errors", None) or [err]
            first = errors[0]
            at = (end_column if first.column > len(text)
                  else column + max(first.column, 1) - 1)
            raise _error(first.message, at) from None

    def _parse_rule(self, rest: str, col: int):
        """``[NAME:] if COND then ACTION [exempt ...]`` -> parts with the condition's column."""
        head = re.match(r"\s*(?:(?P<name>[^\s:]+)\s*:)?\s*(?P<if>if\b)?", rest)
        name = head.group("name")
        if name is not None:
            from .language import is_identifier

            if not is_identifier(name):
                raise _error(f"{name!r} is not a valid rule name (an identifier, not a reserved "
                             "word)", col + head.start("name"))
        if head.group("if") is None:
            raise _error("a rule reads: rule [NAME:] if CONDITION then ACTION", col + head.end())
        cond_start = head.end("if")
        thens = list(re.finditer(r"\bthen\b", rest[cond_start:]))
        if not thens:
            raise _error("missing `then ACTION` after the condition", col + len(rest.rstrip()))
        then = thens[-1]
        cond_text = rest[cond_start:cond_start + then.start()]
        if not cond_text.strip():
            raise _error("missing condition between `if` and `then`", col + cond_start)
        lead = len(cond_text) - len(cond_text.lstrip())
        cond_col = col + cond_start + lead
        tail_start = cond_start + then.end()
        tail = rest[tail_start:]
        parts = re.match(r"\s*(?P<action>\S+)?\s*(?:(?P<exempt>exempt\b)(?P<owners>.*))?$",
                         tail, re.S)
        if parts is None or parts.group("action") is None:
            raise _error("missing the action after `then`", col + len(rest.rstrip()))
        action_word = parts.group("action")
        action = self._action(action_word, col + tail_start + parts.start("action"))
        rest_after = tail[parts.end("action"):]
        exempt: frozenset[str] | None = frozenset()
        if parts.group("exempt"):
            exempt = self._parse_exempt(parts.group("owners"),
                                        col + tail_start + parts.end("exempt"), None)
        elif rest_after.strip():
            extra = rest_after.strip()
            raise _error(f"unexpected {extra!r} after the action (did you mean `exempt ...`?)",
                         col + tail_start + parts.end("action") + rest_after.index(extra))
        return name, cond_text.strip(), cond_col, col + cond_start + then.start(), action, exempt

    def _parse_exempt(self, text: str, col: int,
                      proposal: Proposal | None) -> frozenset[str] | None:
        """``all`` (every conflicting rule of ``proposal``; ``None`` when there is no proposal
        yet) or ``R1,R2`` / ``R1 R2``."""
        words = [(m.group(0), col + m.start()) for m in re.finditer(r"[^\s,]+", text)]
        if not words:
            raise _error("exempt wants rule names (R1,R2) or all", col)
        if len(words) == 1 and words[0][0] == "all":
            if proposal is None:
                return None
            return frozenset(c.owner for c in proposal.conflicts)
        owners = set()
        for word, column in words:
            try:
                self.kb.rule(word)
            except RuleError as err:
                raise _error(err.message, column) from None
            owners.add(word)
        return frozenset(owners)

    def _take_back(self, change: _Change):
        """Remove the change's rule and give moved cornerstone cases back; returns the rule."""
        removed = self.kb.remove(change.rule)
        for owner, cases in change.cases_before.items():
            self.kb.rule(owner).cases = [dict(c) for c in cases]
        return removed

    def _store(self, entry: dict) -> None:
        """Journal ``entry`` (with the hash of the text it saves), then save the rule file
        atomically.

        The text is parsed back first, so the file on disk always loads: a change whose text
        would not load raises :class:`RuleError` and leaves the file (and the journal) as they
        were (the caller takes the change back). The journal entry goes first, so a kill
        between the two leaves the journal one entry ahead of the file, never behind it: the
        next :meth:`open` finds the entry whose hash the file does not have and records that
        its change was not saved (see :meth:`_reconcile_journal`). A failed write of the file
        is recorded at once the same way.
        """
        from . import loads

        text = self.kb.dumps()
        try:
            loads(text, schema=self.kb.schema if self.kb.env is None else None,
                  env=self.kb.env, path=str(self.path))
        except RuleError as err:
            raise RuleError(f"the change was not saved: the rule file would not load again "
                            f"({err})") from None
        if self.config.journal:
            entry = dict(entry)
            entry.setdefault("at", _now())
            entry["rules"] = len(self.kb.rules)
            entry["sha256"] = _sha256(text.encode("utf-8"))
            entry["replaces"] = self._file_sha256
            if self.pause is not None and self.pause.episode is not None:
                entry["episode"] = int(self.pause.episode)
                if self.pause.step is not None:
                    entry["step"] = int(self.pause.step)
            self._journal(entry)
        try:
            atomic_write_text(self.path, text)
        except OSError as err:
            if self.config.journal:
                self._journal({"op": "unsaved", "at": _now(), "rule": entry.get("rule"),
                               "reason": str(err)})
            raise
        self.kb.path = str(self.path)
        self._file_sha256 = _sha256(text.encode("utf-8"))

    def _journal(self, entry: dict) -> None:
        """Append ``entry`` to the journal; a failure is a warning shown with the reply (the
        rule file, not the journal, holds the changes)."""
        try:
            self.journal.append(entry)
        except OSError as err:
            self._warnings.append(f"warning: the journal {self.journal.path} was not "
                                  f"written: {err}")

    def _reconcile_journal(self) -> None:
        """Make the journal agree with the rule file as it was opened.

        Every entry holds the hash of the file it saves (``sha256``) and of the file it
        replaces (``replaces``). Torn lines are skipped (with a warning, shown with the first
        reply). When the file's hash is not the one of the journal's last entry, an entry
        ``{"op": "recover"}`` records what was found: ``"found": "unsaved"`` when the file is
        the one that entry replaces (a kill between the entry and the file's rename: that change
        was never reported accepted and is not in the file; ``"unsaved"`` names its rule),
        ``"found": "edited"`` otherwise (the file was changed outside the trainer). Either way
        the new entry holds the file's hash, so journal and file agree from here on.
        """
        try:
            self._file_sha256 = digest = _sha256(self.path.read_bytes())
        except OSError:
            return
        if not self.config.journal:
            return
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", JournalWarning)
            hashed = [e for e in self.journal.entries() if isinstance(e.get("sha256"), str)]
        self._warnings.extend(f"warning: {w.message}" for w in caught
                              if issubclass(w.category, JournalWarning))
        if not hashed:
            return
        last = hashed[-1]
        if last["sha256"] == digest:
            return
        unsaved = last.get("replaces") == digest
        self._journal({"op": "recover", "at": _now(),
                       "found": "unsaved" if unsaved else "edited",
                       "unsaved": last.get("rule") if unsaved else None,
                       "rules": len(self.kb.rules), "sha256": digest, "replaces": digest})

    def _changed(self) -> None:
        if self.on_change is not None:
            self.on_change(self)


# -- formatting -----------------------------------------------------------------------
def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _error(message: str, column: int) -> RuleError:
    """A command-line error with a 0-based ``column`` into the line (stored 1-based)."""
    return RuleError(message, path="<command>", line=1, column=max(column, 0) + 1)


def _no_args(rest: str, col: int, name: str) -> None:
    word = rest.strip()
    if word:
        raise _error(f"{name} takes no arguments, got {word!r}", col + rest.index(word))


def _format_error(err: RuleError, line: str) -> str:
    if err.path == "<command>" and err.column > 0:
        caret = " " * (err.column - 1) + "^"
        return f"  {line.rstrip()}\n  {caret}\nerror: {err.message}"
    return f"error: {err.message}"


def _short(value) -> str:
    from .conditions import format_value

    if isinstance(value, float):
        text = f"{value:.6g}"
        return text if ("." in text or "e" in text or "inf" in text or "nan" in text) \
            else text + ".0"
    return format_value(value)


def _describe_action(action: str | None) -> str:
    return action if action is not None else "no advice"


def _describe_conclusion(conclusion) -> str:
    if conclusion.rule is None:
        return f"{_describe_action(conclusion.action)} (no rule fires; the root's default)"
    kind = "rule" if conclusion.action is not None else "stop rule"
    return (f"{_describe_action(conclusion.action)} by {kind} {conclusion.rule} "
            f"(path {' > '.join(conclusion.path)})")


def _describe_conflict(conflict: Conflict) -> str:
    values = ", ".join(f"{k}: {_short(v)}" for k, v in conflict.case.items())
    return (f"cornerstone of {conflict.owner} {{ {values} }}: {conflict.before or 'none'} -> "
            f"{conflict.after or 'none'}")


def _parse_value(feat, raw: str, column: int):
    if feat.kind == "bool":
        if raw.lower() not in ("true", "false"):
            raise _error(f"feature {feat.name!r} is a bool: give true or false, got {raw!r}",
                         column)
        return raw.lower() == "true"
    if feat.kind == "enum":
        if raw not in feat.values:
            hint = did_you_mean(raw, feat.values)
            extra = f"; did you mean {hint!r}?" if hint else ""
            raise _error(f"{raw!r} is not a value of {feat.name!r} (values: "
                         f"{', '.join(feat.values)}){extra}", column)
        return raw
    try:
        return float(raw) if feat.kind == "float" else int(raw)
    except ValueError:
        raise _error(f"feature {feat.name!r} is {'an' if feat.kind == 'int' else 'a'} "
                     f"{feat.kind}, got {raw!r}", column) from None

