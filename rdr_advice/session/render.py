"""The text of the interactive trainer's replies: pure functions from what the session knows
(the knowledge base, the current case, what the agent showed at the pause, a proposal) to the
lines a front end prints. Nothing here changes a knowledge base or a session.

Counts are worded by :func:`rdr_advice.wording.counted`; floats are shown with six significant
digits (:func:`short`); errors in a command line are drawn with the line and a caret under the
column (:func:`format_error`).
"""

from __future__ import annotations

from ..conditions import format_value
from ..errors import Conflict, RuleError
from ..rdr import KnowledgeBase, Proposal
from ..wording import counted
from .commands import COMMAND_HELP, COMMAND_PATH

__all__ = [
    "short",
    "describe_action",
    "describe_conclusion",
    "describe_conflict",
    "show_text",
    "why_text",
    "rule_text",
    "added_text",
    "refusal_text",
    "cases_text",
    "suggestions_text",
    "help_text",
    "proposal_text",
    "review_done_text",
    "coverage_text",
    "format_error",
]


def short(value) -> str:
    """A feature value as the REPL shows it (floats to six significant digits, always with a
    point: ``-0.497636``, ``0.0``)."""
    if isinstance(value, float):
        text = f"{value:.6g}"
        return text if ("." in text or "e" in text or "inf" in text or "nan" in text) \
            else text + ".0"
    return format_value(value)


def describe_action(action: str | None) -> str:
    return action if action is not None else "no advice"


def describe_conclusion(conclusion) -> str:
    """``push_left by rule swing (path swing)``, or the root's default."""
    if conclusion.rule is None:
        return f"{describe_action(conclusion.action)} (no rule fires; the root's default)"
    kind = "rule" if conclusion.action is not None else "stop rule"
    return (f"{describe_action(conclusion.action)} by {kind} {conclusion.rule} "
            f"(path {' > '.join(conclusion.path)})")


def describe_conflict(conflict: Conflict) -> str:
    values = ", ".join(f"{k}: {short(v)}" for k, v in conflict.case.items())
    return (f"cornerstone of {conflict.owner} {{ {values} }}: {conflict.before or 'none'} -> "
            f"{conflict.after or 'none'}")


def show_text(kb: KnowledgeBase, case: dict, pause, *, training: bool) -> str:
    """``show``: where the pause is, the features, what the agent intends and how, what the
    rules advise, the difference list and the frame's path."""
    lines = []
    where = []
    if pause is not None:
        if pause.episode is not None:
            where.append(f"episode {pause.episode}")
        if pause.step is not None:
            where.append(f"step {pause.step}")
        if pause.reason and not training:
            where.append(pause.reason)
    head = "state" + (f" ({', '.join(where)})" if where else "")
    if pause is not None and pause.reason and training:
        head += f"; paused: {pause.reason}"
    lines.append(head)
    width = max(len(n) for n in kb.schema.names)
    for name in kb.schema.names:
        lines.append(f"  {name:<{width}}  {short(case[name])}")
    if pause is not None and pause.intended is not None:
        how = f" ({pause.how})" if pause.how else ""
        lines.append(f"agent intends: {pause.intended}{how}")
    lines.append("rules advise:  " + describe_conclusion(kb.classify(case)))
    lines.extend(difference_lines(kb, case))
    if pause is not None and pause.frame:
        lines.append(f"frame: {pause.frame}")
    if pause is not None and pause.strip:
        lines.append(f"collision: the last frames before it, left to right: {pause.strip}")
    return "\n".join(lines)


def difference_lines(kb: KnowledgeBase, case: dict, limit: int = 3) -> list[str]:
    """The difference lists against the cornerstones of the concluding rule (``*`` marks a
    feature that differs), at most ``limit`` of them."""
    diffs = kb.difference(case)
    if not diffs:
        return ["difference: no rule on the path has a cornerstone case"]
    lines = []
    for diff in diffs[:limit]:
        lines.append(f"difference against the cornerstone of rule {diff.rule}:")
        w = max(len(r.feature) for r in diff.rows)
        lines.append(f"  {'feature':<{w}}  {'this state':>12}  {'cornerstone':>12}")
        for row in diff.rows:
            mark = "  *" if row.differs else ""
            lines.append(f"  {row.feature:<{w}}  {short(row.case_value):>12}  "
                         f"{short(row.cornerstone_value):>12}{mark}")
    if len(diffs) > limit:
        lines.append(f"  ({counted(len(diffs) - limit, 'more cornerstone')} of rule "
                     f"{diffs[0].rule}; see cases)")
    return lines


def why_text(kb: KnowledgeBase, case: dict) -> str:
    """``why``: the advice for ``case``, the path of rules that fired and the effective
    condition of the concluding rule."""
    conclusion = kb.classify(case)
    lines = [f"advice:  {describe_action(conclusion.action)}"]
    if conclusion.rule is None:
        lines.append("path:    (no rule fires; the root's default concludes)")
        lines.append("because: true")
    else:
        lines.append(f"path:    {' > '.join(conclusion.path)}")
        lines.append(f"because: {kb.effective_condition(conclusion.rule).text()}")
    return "\n".join(lines)


def rule_text(kb: KnowledgeBase, name: str) -> str:
    """``why RULE``: the rule, its path from the top and the condition that reaches it."""
    rule = kb.rule(name)
    path = [name]
    parent = kb.parent_of(name)
    while parent is not None:
        path.insert(0, parent.name)
        parent = kb.parent_of(parent.name)
    return (f"rule {rule.name}: if {rule.condition.text()} then {rule.action or 'none'}\n"
            f"path:    {' > '.join(path)}\n"
            f"reached: {kb.effective_condition(name).text()}")


def added_text(rule, proposal: Proposal, path) -> str:
    """The reply to an accepted rule: where it went and which cornerstones moved to it."""
    where = (f"an exception of rule {proposal.parent}" if proposal.parent
             else "a top-level rule")
    lines = [f"added {rule.header()}", f"  as {where}; saved {path}"]
    if proposal.conflicts:
        moved = ", ".join(sorted({c.owner for c in proposal.conflicts}))
        verb = "now belongs" if len(proposal.conflicts) == 1 else "now belong"
        lines.append(f"  {counted(len(proposal.conflicts), 'exempted cornerstone case')} of "
                     f"{moved} {verb} to {rule.name}")
    return "\n".join(lines)


def refusal_text(proposal: Proposal) -> str:
    """The reply to a refused rule: the cornerstones it would change, and the ways on."""
    blocking = proposal.blocking
    lines = [f"refused: the rule would change {counted(len(blocking), 'cornerstone case')}:"]
    for k, conflict in enumerate(blocking, 1):
        lines.append(f"  {k}. {describe_conflict(conflict)}")
    owners = ",".join(sorted({c.owner for c in blocking}))
    lines.append("add conditions that exclude them (try `suggest`), or accept the change for "
                 f"them: `exempt {owners}` (or `exempt all`)")
    return "\n".join(lines)


def cases_text(kb: KnowledgeBase, stones: list[tuple[str, dict]], rule: str | None) -> str:
    """``cases``: each cornerstone with its rule and that rule's action."""
    if not stones:
        return "no cornerstone cases" + (f" of rule {rule}" if rule else "")
    lines = [f"{counted(len(stones), 'cornerstone case')}:"]
    for k, (owner, case) in enumerate(stones, 1):
        action = kb.rule(owner).action
        values = ", ".join(f"{n}: {short(v)}" for n, v in case.items())
        lines.append(f"  {k:>2}. {owner} -> {action or 'none'}  {{ {values} }}")
    return "\n".join(lines)


def suggestions_text(action: str | None, suggestions, conflicts: int, exempting: str) -> str:
    """``suggest``: the ranked conditions for a rule giving ``action`` here, each with what it
    excludes of the ``conflicts`` cornerstones that conflict with ``true``; when there is none,
    the command ``exempting`` that accepts the change instead."""
    if not suggestions:
        one = conflicts == 1
        return ("no condition tells this state apart from the conflicting "
                f"{'cornerstone case' if one else 'cornerstone cases'}, which "
                f"{'has' if one else 'have'} the same values; accept the change with "
                f"{exempting}")
    if conflicts:
        verb = "conflicts" if conflicts == 1 else "conflict"
        head = f" ({counted(conflicts, 'cornerstone case')} {verb} with `true`):"
    else:
        head = " (no cornerstone conflicts):"
    lines = [f"conditions for a rule giving {describe_action(action)} here{head}"]
    width = max(len(s.text) for s in suggestions)
    for k, s in enumerate(suggestions, 1):
        note = ""
        if conflicts:
            excluded = ", ".join(s.excludes) if s.excludes else "nothing"
            note = f"excludes {excluded}; {s.remaining} left"
        lines.append(f"  {k:>2}. {s.text:<{width}}  {note}".rstrip())
    return "\n".join(lines)


def proposal_text(kb: KnowledgeBase, review) -> str:
    """The proposal under ``review``: its rule, its provenance, its cornerstone case (the
    current case while it is reviewed), what that case gets now, and the ways on."""
    candidate = review.current
    lines = [f"proposal {review.index + 1} of {len(review.candidates)} from {review.source}: "
             f"{candidate.header()}"]
    shown = {k: v for k, v in candidate.meta.items() if k != "rank"}
    if shown:
        lines.append("  " + ", ".join(f"{k} {short(v) if isinstance(v, float) else v}"
                                      for k, v in shown.items()))
    values = ", ".join(f"{n}: {short(v)}" for n, v in candidate.cornerstone.items())
    lines.append(f"  cornerstone case: {{ {values} }}")
    lines.append(f"  this case gets now: {describe_conclusion(kb.classify(candidate.cornerstone))}")
    lines.append("accept it, reject it, or type your own `rule if ... then ...` for this case "
                 "(`reject all` ends the review)")
    return "\n".join(lines)


def review_done_text(review, *, restored: bool) -> str:
    """The end of a review: what became of each proposal, and whose state is current again."""
    parts = [f"{len(review.accepted)} accepted", f"{len(review.edited)} edited",
             f"{len(review.rejected)} rejected"]
    lines = [f"review of {review.source} done: {', '.join(parts)}, "
             f"{len(review.skipped)} skipped"]
    for what, names in (("accepted", review.accepted), ("edited", review.edited),
                        ("rejected", review.rejected), ("skipped", review.skipped)):
        if names:
            lines.append(f"  {what}: {', '.join(names)}")
    lines.append("the state before the review is current again" if restored
                 else "no current state (as before the review)")
    return "\n".join(lines)


def coverage_text(kb: KnowledgeBase, result, over: str) -> str:
    """``coverage``: where the rules advise ``over`` the states measured (the table of
    :func:`rdr_advice.coverage_report.coverage_table`) and, for given states, the rules that
    never fired for them."""
    from ..coverage_report import coverage_table, unreached_line

    lines = [f"coverage {over}: {counted(len(kb.rules), 'rule')}"]
    lines += coverage_table(kb, result)
    idle = unreached_line(kb, result) if result.method == "states" else None
    if idle:
        lines.append(idle)
    return "\n".join(lines)


def help_text(topic: str | None) -> str:
    """``help``: every command's usage and purpose, or one command's."""
    if topic is not None:
        usage, text = COMMAND_HELP[topic]
        return f"{usage}\n  {text}"
    lines = ["commands:"]
    for usage, text in COMMAND_HELP.values():
        if len(usage) > 22:
            lines.append(f"  {usage}\n  {'':22}  {text}")
        else:
            lines.append(f"  {usage:22}  {text}")
    lines.append("conditions use the rule language: < <= > >= == !=, a < x < b, not, and, "
                 "or, in {...}, (...)")
    return "\n".join(lines)


def format_error(err: RuleError, line: str) -> str:
    """An error in the command ``line``: the line, a caret under the column (when the error
    has one in this line) and ``error: MESSAGE``, indented by two spaces."""
    if err.path == COMMAND_PATH and err.column > 0:
        shown = RuleError(err.message, line=1, column=err.column, source_line=line.rstrip())
        echoed, caret = shown.caret().split("\n")
        return f"  {echoed}\n  {caret}\nerror: {err.message}"
    return f"error: {err.message}"
