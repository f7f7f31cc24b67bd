"""The coverage table as text: shared by ``rdr-advice coverage`` and the REPL's ``coverage``.

:func:`coverage_table` lays a :class:`~rdr_advice.testing.Coverage` out as the rule tree (each
rule indented under its parent, with its action and the share where it concludes, the root
last), the share per action, and the total and uncovered shares; sampled shares carry their
standard errors (``± 0.12%``). :func:`unreached_rules` and :func:`unreached_line` name the
rules that no state reached (that never fired) in a coverage over given states
(``method="states"``).
"""

from __future__ import annotations

from .rdr import KnowledgeBase
from .wording import counted

__all__ = ["coverage_table", "unreached_rules", "unreached_line", "share_text"]


def share_text(value: float, error: float | None = None) -> str:
    """A share as a percentage (``" 19.44%"``), with its standard error when given."""
    text = f"{100 * value:6.2f}%"
    return text if error is None else f"{text} ± {100 * error:.2f}%"


def coverage_table(kb: KnowledgeBase, result) -> list[str]:
    """The lines of the table of ``result`` (a coverage of ``kb``); see the module docstring."""
    errors = result.standard_errors
    rows = []

    def walk(rules, depth):
        for rule in rules:
            rows.append(("  " * depth + rule.name, rule.action or "none",
                         share_text(result.per_rule[rule.name],
                                    errors.per_rule[rule.name] if errors else None)))
            walk(rule.children, depth + 1)

    walk(kb.top_rules, 0)
    rows.append(("(root: no rule fires)", kb.default or "none",
                 share_text(result.root, errors.root if errors else None)))
    width = max(len("rule"), *(len(r[0]) for r in rows))
    awidth = max(len("action"), *(len(r[1]) for r in rows))
    lines = [f"{'rule':<{width}}  {'action':<{awidth}}  share (where it concludes)"]
    lines += [f"{n:<{width}}  {a:<{awidth}}  {s}" for n, a, s in rows]
    lines.append("")
    awidth = max(len("action"), *(len(a) for a in kb.schema.actions))
    lines.append(f"{'action':<{awidth}}  share")
    for action, share in result.per_action.items():
        lines.append(f"{action:<{awidth}}  "
                     f"{share_text(share, errors.per_action[action] if errors else None)}")
    lines.append("")
    lines.append("total (some advice)    "
                 f"{share_text(result.total, errors.total if errors else None)}")
    lines.append("uncovered (no advice)  "
                 f"{share_text(result.uncovered, errors.uncovered if errors else None)}")
    return lines


def unreached_rules(kb: KnowledgeBase, result) -> list[str]:
    """The rules that no measured state reached: neither they nor any of their exceptions
    concluded for one (so they never fired there), in source order."""
    idle = []

    def reached(rule) -> float:
        share = result.per_rule[rule.name] + sum(reached(child) for child in rule.children)
        if share == 0.0:
            idle.append(rule.name)
        return share

    for rule in kb.top_rules:
        reached(rule)
    order = {r.name: i for i, r in enumerate(kb.rules)}
    return sorted(idle, key=order.__getitem__)


def unreached_line(kb: KnowledgeBase, result) -> str | None:
    """``2 rules never fired for these states: a, b`` (``None`` when every rule fired for some
    state); see :func:`unreached_rules`."""
    idle = unreached_rules(kb, result)
    if not idle:
        return None
    return f"{counted(len(idle), 'rule')} never fired for these states: {', '.join(idle)}"
