"""The trainer's session: its state, the changes it makes to the knowledge base, and how each
command acts on them.

:class:`Session` holds the knowledge base, the rule file and its journal, the current case and
what the agent showed about it, the refused rule kept for ``exempt``, and the stack of the
session's accepted changes (what ``undo`` takes back). :meth:`Session.execute` parses a line
(:mod:`.commands`), runs the command's handler (:data:`HANDLERS`) and returns a :class:`Reply`
whose text :mod:`.render` wrote; errors become replies, never exceptions.

A change is saved by :meth:`Session._store`: the text is parsed back, the journal entry is
appended, then the file is replaced atomically (see the package docstring, "Nothing lost").
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .. import store
from ..errors import ConfigError, DuplicateRuleName, RdrAdviceError, RuleError
from ..rdr import KnowledgeBase, Proposal
from ..store import Journal, JournalWarning
from ..wording import counted
from . import commands as cmd
from . import render
from .complete import completions as _completions
from .review import PROVENANCE_KEY, Review

__all__ = ["Session", "SessionConfig", "PauseInfo", "Reply", "Outcome", "CONTINUE", "QUIT",
           "ADVISE", "HANDLERS"]

#: outcome kinds: resume training, end the session, resume with one-off advice for this state
CONTINUE, QUIT, ADVISE = "continue", "quit", "advise"


@dataclass(frozen=True)
class SessionConfig:
    """How a session stamps and stores changes."""

    author: str | None = None
    """Who makes the changes (kept as the new rules' ``by`` provenance; default: ``$USER``)."""
    via: str = "repl"
    """Where the changes come from (the new rules' ``via`` provenance)."""
    journal: bool = True
    """Append an entry to ``FILE.journal`` for every accepted change."""
    suggestions: int = 10
    """How many suggested conditions ``suggest`` lists."""


@dataclass(frozen=True)
class PauseInfo:
    """What the agent shows at a pause (all optional; ``None`` when not training).

    ``reason`` says why training paused; ``intended`` is the action the agent is about to take
    and ``how`` how it chose it (``"exploration"``, ``"greedy policy"``, ``"stored advice: rule
    r1"``, ``"stored advice: cluster 4"``); ``frame`` the path of a PNG of the rendered state;
    ``feedback`` what happened since the last pause (:mod:`rdr_advice.session.feedback`; shown
    with the pause, not by ``show``); ``strip`` the path of a PNG of the last frames before a
    collision, side by side.
    """

    reason: str | None = None
    episode: int | None = None
    step: int | None = None
    intended: str | None = None
    how: str | None = None
    frame: str | None = None
    feedback: str | None = None
    strip: str | None = None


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
    """One accepted rule, with what undo needs to take it back: the rule's name and the
    cornerstone cases of the rules it took cases from, as they were before."""

    rule: str
    cases_before: dict[str, list[dict]] = field(default_factory=dict)
    #: the knowledge base's change (:class:`rdr_advice.changes.AddRule`), which undo reverts
    applied: object = None


@dataclass(frozen=True)
class _Refused:
    """A refused rule, kept for ``exempt`` and ``suggest`` until the next rule or case."""

    name: str | None
    condition: str
    action: str | None
    exempt: frozenset[str]
    proposal: Proposal
    meta: dict | None = None
    """The new rule's provenance (``None``: the session's own, :meth:`Session._meta`)."""

    def owners(self) -> frozenset[str]:
        """The rules to exempt for the rule to be accepted (given and still blocking)."""
        return self.exempt | {c.owner for c in self.proposal.blocking}


class Session:
    """The interactive trainer's state and commands (see the package docstring).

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
        """The accepted changes of this session, the last on top (what ``undo`` takes back)."""
        self.accepted = 0
        """How many changes (rules and undos) this session accepted."""
        self.no_one_off: str | None = None
        """Why ``advise`` is refused (the agent cannot keep single-state advice), or None."""
        self.no_rules: str | None = None
        """Why ``rule`` is refused (the agent keeps no rules), or None."""
        self._refused: _Refused | None = None
        self.review: Review | None = None
        """The review of proposed rules in progress (``propose FILE``), or None."""
        self.frame_writer: Callable[[dict], str] | None = None
        """Writes a PNG of a case's frame and returns its path, for ``frame`` (set by the front
        end that knows the world: the live environment while training, the world's drawing of a
        state from its features when editing); raises ``ConfigError`` saying why it cannot."""
        self.visited = None
        """While training, the states the agent visited so far (a
        :class:`~rdr_advice.visited.VisitedStates`, kept by the human user) that ``coverage``
        measures; None when editing."""
        self._line = ""
        self._command_column = 1
        self._warnings: list[str] = []
        self._summarised = False
        self._file_sha256: str | None = None

    # -- opening -------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | os.PathLike, *, env: str | None = None, schema=None,
             config: SessionConfig | None = None, **kwargs) -> "Session":
        """A session on the rule file at ``path``.

        An existing file is loaded (``env``/``schema`` supply its features when it declares
        none) and its journal reconciled with it (:meth:`_reconcile_journal`). A missing file
        is created, empty, bound to ``env`` (or declaring ``schema``'s features), and written
        at once so that it exists and loads from the start; without ``env`` or ``schema``, or
        in a folder that does not exist, a missing file is a :class:`ConfigError`.
        """
        from .. import load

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
            from ..environments import schema_for_env

            schema = schema_for_env(env)
        kb = KnowledgeBase.empty(schema, env=env)
        session = cls(kb, target, config=config, **kwargs)
        session._store({"op": "create", "env": env})
        return session

    # -- the current case ----------------------------------------------------------------
    def set_case(self, case: Mapping, pause: PauseInfo | None = None) -> dict:
        """Make ``case`` the current case (checked against the schema, out-of-range values
        allowed) and ``pause`` what the agent shows about it. A refused rule kept for
        ``exempt`` is dropped: it was for the previous case."""
        self.case = self.kb.schema.check(case, strict_range=False)
        self.pause = pause
        self._refused = None
        return self.case

    # -- running commands ----------------------------------------------------------------
    def execute(self, line: str) -> Reply:
        """Run one command line (see the package docstring); never raises for bad input."""
        self._line = line
        try:
            command = cmd.parse_command(line, self.kb)
            if command is None:
                return Reply()
            self._command_column = command.column
            reply = getattr(self, HANDLERS[type(command)])(command)
            if self._warnings:
                text = "\n".join(([reply.text] if reply.text else []) + self._warnings)
                self._warnings = []
                reply = Reply(text, reply.error, reply.outcome)
            return reply
        except RuleError as err:
            return Reply(render.format_error(err, line), error=True)
        except RdrAdviceError as err:
            return Reply(f"error: {err}", error=True)

    def completions(self, text: str) -> tuple[str, list[str]]:
        """Tab completion for the command line ``text`` (what is left of the cursor); see
        :func:`rdr_advice.session.complete.completions`."""
        return _completions(self, text)

    def conflicting_rules(self) -> list[str]:
        """The rules whose cornerstones the refused rule would change (empty when none is
        refused)."""
        if self._refused is None:
            return []
        return [c.owner for c in self._refused.proposal.blocking]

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

    # -- the handlers (HANDLERS maps each typed command to one) ----------------------------
    def _help(self, command: cmd.Help) -> Reply:
        return Reply(render.help_text(command.topic))

    def _show(self, command: cmd.Show) -> Reply:
        case = self._need_case()
        return Reply(render.show_text(self.kb, case, self.pause, training=self.training))

    def _why(self, command: cmd.Why) -> Reply:
        if command.rule is not None:
            return Reply(render.rule_text(self.kb, command.rule))
        return Reply(render.why_text(self.kb, self._need_case()))

    def _advise(self, command: cmd.Advise) -> Reply:
        word = command.action or "none"
        if not self.training:
            raise self._error("no agent is training (this is the rule editor): advice for one "
                              "state has nobody to take it; keep it as a rule with `rule if "
                              f"... then {word}`")
        if self.no_one_off:
            raise self._error(self.no_one_off)
        self._refuse_during_review("one-off advice")
        self._need_case()
        if command.action is None:
            raise self._error("one-off advice is an action; `none` is no advice (use continue)",
                              command.action_column)
        return Reply(f"advice for this state: {command.action}",
                     outcome=Outcome(ADVISE, action=command.action))

    def _rule(self, command: cmd.NewRule) -> Reply:
        if self.no_rules:
            raise self._error(self.no_rules)
        case = self._need_case()
        exempt = command.exempt
        try:
            proposal = self.kb.propose(case, command.action, command.condition,
                                       name=command.rule_name,
                                       exempt=() if exempt == cmd.ALL else exempt,
                                       meta=self._meta())
            if exempt == cmd.ALL:  # every rule whose cornerstones conflict
                exempt = tuple(c.owner for c in proposal.conflicts)
                proposal = self.kb.propose(case, command.action, command.condition,
                                           name=command.rule_name, exempt=exempt,
                                           meta=self._meta())
        except DuplicateRuleName as err:
            raise self._error(err.message, command.rule_name_column) from None
        except RuleError as err:  # about the condition: false for the case, changes nothing
            raise self._error(err.message, command.condition_column) from None
        if proposal.blocking:
            self._refused = _Refused(command.rule_name, command.condition.text(),
                                     command.action, frozenset(exempt), proposal)
            return Reply(render.refusal_text(proposal), error=True)
        return self._accept(proposal)

    def _exempt(self, command: cmd.Exempt) -> Reply:
        refused = self._refused
        if refused is None:
            raise self._error("no refused rule to exempt cornerstones for (exempt follows a "
                              "rule that was refused)")
        owners = (frozenset(c.owner for c in refused.proposal.conflicts)
                  if command.owners == cmd.ALL else frozenset(command.owners))
        case = self._need_case()
        exempt = refused.exempt | owners
        meta = self._meta() if refused.meta is None else {**refused.meta, **self._meta()}
        proposal = self.kb.propose(case, refused.action, refused.condition, name=refused.name,
                                   exempt=exempt, meta=meta)
        if proposal.blocking:
            self._refused = _Refused(refused.name, refused.condition, refused.action, exempt,
                                     proposal, refused.meta)
            return Reply(render.refusal_text(proposal), error=True)
        return self._accept(proposal)

    def _suggest(self, command: cmd.Suggest) -> Reply:
        case = self._need_case()
        if command.given:
            action = command.action
        elif self._refused is not None:
            action = self._refused.action
        else:
            raise self._error("suggest for which action? suggest ACTION "
                              f"(actions: {', '.join(self.kb.schema.actions)})",
                              len(self._line.rstrip()) + 1)
        current = self.kb.classify(case)
        if current.action == action:
            return Reply(f"this state already gets {render.describe_action(action)} "
                         f"({render.describe_conclusion(current)})")
        suggestions = self.kb.suggest_conditions(case, action, limit=self.config.suggestions)
        probe = self.kb.propose(case, action, "true", name="_suggest_probe")
        if probe.conflicts:  # a condition that excludes none of the conflicts does not help
            suggestions = [s for s in suggestions if s.excludes]
        return Reply(render.suggestions_text(action, suggestions, len(probe.conflicts),
                                             self._exempting_rule(action, probe)))

    def _exempting_rule(self, action: str | None, probe: Proposal) -> str:
        """The command that accepts a rule for ``action`` here with the exemptions it needs:
        the refused rule (its name and condition) when it was for ``action``, else a rule on
        ``true`` (``probe`` is the proposal of that rule)."""
        refused = self._refused
        if refused is not None and refused.action == action:
            owners = ",".join(sorted(refused.owners()))
            name = f"{refused.name}: " if refused.name is not None else ""
            return (f"`rule {name}if {refused.condition} then {action or 'none'} exempt "
                    f"{owners}` (or `exempt all`)")
        owners = ",".join(sorted({c.owner for c in probe.conflicts}))
        return f"`rule if true then {action or 'none'} exempt {owners}`"

    def _cases(self, command: cmd.Cases) -> Reply:
        stones = self.kb.cornerstones()
        if command.rule is not None:
            stones = [(o, c) for o, c in stones if o == command.rule]
        return Reply(render.cases_text(self.kb, stones, command.rule))

    def _rules(self, command: cmd.Rules) -> Reply:
        return Reply(self.kb.dumps().rstrip("\n"))

    def _state(self, command: cmd.SetState) -> Reply:
        self._refuse_during_review("a new state")
        if self.training:
            raise self._error("the current state is the agent's while training; add rules for "
                              "it, or edit with `rdr-advice repl`")
        end = len(self._line.rstrip()) + 1
        if not command.values:
            raise self._error("state wants NAME=VALUE pairs (features: "
                              f"{', '.join(self.kb.schema.names)})", end)
        case = dict(self.case or {})
        case.update(command.values)
        missing = [n for n in self.kb.schema.names if n not in case]
        if missing:
            raise self._error(f"no current state yet: give every feature (missing: "
                              f"{', '.join(missing)})", end)
        self.set_case(case, PauseInfo())
        return self._show(cmd.Show(command.column))

    def _reset(self, command: cmd.Reset) -> Reply:
        self._refuse_during_review("a reset state")
        if self.training:
            raise self._error("reset is for editing without training")
        if self.reset_case is None:
            raise self._error("no environment to reset (start with --env ID)")
        seed = command.seed
        self.set_case(self.reset_case(seed),
                      PauseInfo(reason=f"reset state, seed {seed}" if seed is not None
                                else "reset state"))
        return self._show(cmd.Show(command.column))

    def _undo(self, command: cmd.Undo) -> Reply:
        if not self.changes:
            raise self._error("nothing to undo in this session")
        change = self.changes.pop()
        removed = self._take_back(change)
        self._refused = None
        self.accepted += 1
        self._store({"op": "undo", "rule": change.rule, "text": removed.header(),
                     "restored": sorted(change.cases_before)})
        self._changed()
        lines = [f"undid {removed.header()}; saved {self.path}"]
        if change.cases_before:
            owners = ", ".join(sorted(change.cases_before))
            lines.append(f"  cornerstone cases given back to {owners}")
        return Reply("\n".join(lines))

    def _save(self, command: cmd.Save) -> Reply:
        self._store({"op": "save"})
        return Reply(f"saved {self.path} ({counted(len(self.kb.rules), 'rule')}, "
                     f"{counted(len(self.kb.cornerstones()), 'cornerstone case')})")

    def _continue(self, command: cmd.Continue) -> Reply:
        if not self.training:
            raise self._error("nothing is training (this is the rule editor); quit leaves")
        self._refuse_during_review("training")
        return Reply("", outcome=Outcome(CONTINUE, steps=command.steps))

    def _quit(self, command: cmd.Quit) -> Reply:
        return Reply(self.closing_summary(), outcome=Outcome(QUIT))

    def _frame(self, command: cmd.Frame) -> Reply:
        case = self._need_case()
        if self.frame_writer is None:
            raise self._error("no environment to draw the state in (start with --env ID, or "
                              "train --interactive)")
        try:
            path = self.frame_writer(case)
        except ConfigError as err:
            raise self._error(str(err)) from None
        return Reply(f"frame: {path}")

    def _coverage(self, command: cmd.Coverage) -> Reply:
        from ..testing import coverage, coverage_of

        if command.path is not None:
            from ..advice_log import read_states

            try:
                log = read_states(command.path, self.kb.schema)
            except OSError as err:
                return Reply(f"{command.path}: error: {err.strerror or err}", error=True)
            except RuleError as err:
                return Reply("\n".join([str(err)] + ([err.caret()] if err.caret() else [])),
                             error=True)
            return Reply(render.coverage_text(self.kb, coverage_of(self.kb, log.rows),
                                              f"over {log.describe()} in {command.path}"))
        if self.training:
            visited = self.visited
            if visited is None or not len(visited):
                raise self._error("no visited states yet: the agent has not taken a step; "
                                  "`coverage LOG` measures a log's states")
            return Reply(render.coverage_text(self.kb, coverage_of(self.kb, visited.states),
                                              f"over {visited.describe()}"))
        return Reply(render.coverage_text(self.kb, coverage(self.kb),
                                          "of the whole state space (exact)"))

    # -- reviewing proposed rules (see rdr_advice.session.review) --------------------------
    def _propose(self, command: cmd.Propose) -> Reply:
        if command.path is None:
            return Reply(render.proposal_text(self.kb, self._need_review()))
        if self.review is not None:
            raise self._error(f"the review of {self.review.source} is still open: accept or "
                              "reject its proposals, or `reject all`")
        if self.no_rules:
            raise self._error(self.no_rules)
        candidates = self._proposals(command.path)
        if isinstance(candidates, Reply):
            return candidates
        self.review = Review(command.path, candidates, saved_case=self.case,
                             saved_pause=self.pause)
        intro = f"{counted(len(candidates), 'proposed rule')} in {command.path}"
        return Reply(intro + "\n" + self._next_proposal())

    def _accept_proposal(self, command: cmd.Accept) -> Reply:
        review = self._need_review()
        if self.no_rules:
            raise self._error(self.no_rules)
        candidate = review.current
        taken = {r.name for r in self.kb.rules}
        name = candidate.name if candidate.name not in taken else None
        provenance = review.proposal_meta(candidate)
        try:
            proposal = self.kb.propose(self._need_case(), candidate.action,
                                       candidate.condition, name=name,
                                       meta={**provenance, **self._meta()})
        except RuleError as err:
            raise self._error(err.message) from None
        if proposal.blocking:
            self._refused = _Refused(name, candidate.condition.text(), candidate.action,
                                     frozenset(), proposal, provenance)
            return Reply(render.refusal_text(proposal), error=True)
        return self._accept(proposal)

    def _reject(self, command: cmd.Reject) -> Reply:
        review = self._need_review()
        if command.all:
            review.reject_rest()
        else:
            review.settle("rejected", review.current.name)
        return Reply(self._next_proposal())

    def _proposals(self, path: str):
        """The rules of the file at ``path`` in review order, or a :class:`Reply` with the
        error that kept it from loading (its own ``PATH:LINE:COL: error:`` and caret; a file
        that declares other features or actions than the session's is one)."""
        from .. import load
        from ..induce import review_order

        try:
            proposed = load(path, schema=self.kb.schema)
        except OSError as err:
            return Reply(f"{path}: error: {err.strerror or err}", error=True)
        except RuleError as err:
            shown = []
            for one in getattr(err, "errors", None) or [err]:
                shown.append(str(one))
                caret = one.caret()
                if caret:
                    shown.append(caret)
            return Reply("\n".join(shown), error=True)
        candidates = review_order(proposed)
        if not candidates:
            raise self._error(f"{path} has no rule with a cornerstone case to propose")
        return candidates

    def _next_proposal(self) -> str:
        """Put the next proposal that needs a decision before the trainer (its cornerstone
        becomes the current case) and describe it; at the end of the review, give back the
        case and pause of before and sum the review up."""
        review = self.review
        review.skip_advised(self.kb)
        candidate = review.current
        if candidate is not None:
            self.set_case(candidate.cornerstone, PauseInfo(
                reason=f"proposal {review.index + 1} of {len(review.candidates)} from "
                       f"{review.source}",
                episode=getattr(review.saved_pause, "episode", None),
                step=getattr(review.saved_pause, "step", None)))
            return render.proposal_text(self.kb, review)
        self.review = None
        self._refused = None
        self.case, self.pause = review.saved_case, review.saved_pause
        return render.review_done_text(review, restored=review.saved_case is not None)

    def _need_review(self) -> Review:
        if self.review is None:
            raise self._error("no proposals under review: `propose FILE` starts a review")
        return self.review

    def _refuse_during_review(self, what: str) -> None:
        if self.review is not None:
            raise self._error(f"{what} must wait until the review of {self.review.source} "
                              "ends: accept or reject its proposals, or `reject all`")

    # -- changes -------------------------------------------------------------------------
    def _accept(self, proposal: Proposal) -> Reply:
        """Commit ``proposal``, save it, and push the change for ``undo``; a failed save takes
        the change back before the error goes on."""
        before = {c.owner: [dict(x) for x in self.kb.rule(c.owner).cases]
                  for c in proposal.conflicts}
        applied = self.kb.apply(proposal)
        rule = applied.rule
        change = _Change(rule.name, before, applied)
        entry = {"op": "add", "rule": rule.name, "parent": proposal.parent,
                 "text": rule.header(), "case": dict(proposal.case),
                 "exempt": sorted({c.owner for c in proposal.conflicts}),
                 "moved": [{"owner": c.owner, "case": dict(c.case)} for c in proposal.conflicts]}
        try:
            self._store(entry)
        except BaseException:
            self._take_back(change)
            raise
        self._refused = None
        self.changes.append(change)
        self.accepted += 1
        self._changed()
        text = render.added_text(rule, proposal, self.path)
        if self.review is not None:  # the rule for the proposal's case settles the proposal
            from_file = rule.meta.get(PROVENANCE_KEY) == self.review.source
            self.review.settle("accepted" if from_file else "edited", rule.name)
            text += "\n" + self._next_proposal()
        return Reply(text)

    def _take_back(self, change: _Change):
        """Revert the change (its rule goes, moved cornerstone cases go back); returns the
        rule."""
        self.kb.revert(change.applied)
        return change.applied.rule

    def _store(self, entry: dict) -> None:
        """Journal ``entry`` (with the hashes of the text it saves and of the file it
        replaces), then save the rule file atomically.

        The text is parsed back first, so the file on disk always loads: a change whose text
        would not load raises :class:`RuleError` and leaves the file (and the journal) as they
        were (the caller takes the change back). The journal entry goes first, so a kill
        between the two leaves the journal one entry ahead of the file, never behind it: the
        next :meth:`open` finds the entry whose hash the file does not have and records that
        its change was not saved (:meth:`_reconcile_journal`). A failed write of the file is
        recorded at once the same way.
        """
        from .. import loads

        text = self.kb.dumps()
        try:
            loads(text, schema=self.kb.schema if self.kb.env is None else None,
                  env=self.kb.env, path=str(self.path))
        except RuleError as err:
            raise RuleError(f"the change was not saved: the rule file would not load again "
                            f"({err})") from None
        digest = _sha256(text.encode("utf-8"))
        if self.config.journal:
            entry = dict(entry)
            entry.setdefault("at", _now())
            entry["rules"] = len(self.kb.rules)
            entry["sha256"] = digest
            entry["replaces"] = self._file_sha256
            if self.pause is not None and self.pause.episode is not None:
                entry["episode"] = int(self.pause.episode)
                if self.pause.step is not None:
                    entry["step"] = int(self.pause.step)
            self._journal(entry)
        try:
            store.atomic_write_text(self.path, text)
        except OSError as err:
            if self.config.journal:
                self._journal({"op": "unsaved", "at": _now(), "rule": entry.get("rule"),
                               "reason": str(err), "sha256": self._file_sha256})
            raise
        self.kb.path = str(self.path)
        self._file_sha256 = digest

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

    # -- helpers -------------------------------------------------------------------------
    def _error(self, message: str, column: int | None = None) -> RuleError:
        """An error in the current line, at ``column`` (default: the command word)."""
        return cmd.command_error(message, self._command_column if column is None else column,
                                 self._line)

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


#: the handler (a :class:`Session` method) of each typed command
HANDLERS: dict[type, str] = {
    cmd.Help: "_help", cmd.Show: "_show", cmd.Why: "_why", cmd.Advise: "_advise",
    cmd.NewRule: "_rule", cmd.Exempt: "_exempt", cmd.Suggest: "_suggest", cmd.Cases: "_cases",
    cmd.Rules: "_rules", cmd.SetState: "_state", cmd.Reset: "_reset", cmd.Undo: "_undo",
    cmd.Save: "_save", cmd.Continue: "_continue", cmd.Quit: "_quit",
    cmd.Propose: "_propose", cmd.Accept: "_accept_proposal", cmd.Reject: "_reject",
    cmd.Frame: "_frame",
    cmd.Coverage: "_coverage",
}


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
