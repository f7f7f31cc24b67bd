"""``rdr-advice coverage FILE [--env ID] [--samples N] [--json]``: where a rule file gives advice.

Prints the share of the state space where each rule concludes, the share advised each action,
the total share with advice and the uncovered share, then the verification findings
(unreachable, shadowed and redundant rules as ``PATH:LINE:COL: warning: MESSAGE``) and the
largest gaps. Shares are exact (computed from the conditions); ``--samples N`` estimates them
from ``N`` uniform states instead and shows their standard errors. ``--json`` prints one object
with the keys ``total``, ``uncovered``, ``per_action``, ``per_rule``, ``root``, ``method``,
``unreachable``, ``redundant``, ``shadowed`` (rule names), ``findings`` and ``gaps``. Exit 0.
"""

from __future__ import annotations

import argparse
import json

from ..wording import counted

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "coverage", help="where a rule file gives advice, and rules that never fire",
        description="Exact coverage of a rule file: the share of the state space (uniform over "
        "each feature's range) where each rule concludes, per action, in total and uncovered; "
        "then unreachable, shadowed and redundant rules, and the largest gaps.")
    parser.add_argument("file", help="the rule file")
    parser.add_argument("--env", help="environment id whose features the file uses")
    parser.add_argument("--samples", type=int, metavar="N",
                        help="estimate from N uniform states (with standard errors) instead of "
                        "computing exactly")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampling (default 0)")
    parser.add_argument("--gaps", type=int, default=5, metavar="K",
                        help="show at most K gap regions (default 5)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from .. import load
    from ..testing import coverage, verify

    kb = load(args.file, env=args.env)
    if args.samples is None:
        result = coverage(kb)
    else:
        result = coverage(kb, method="sample", samples=args.samples, seed=args.seed)
    report = verify(kb, max_gaps=args.gaps)
    if args.json:
        data = result.to_dict()
        data.update(
            unreachable=[f.rule for f in report.unreachable],
            shadowed=[f.rule for f in report.shadowed],
            redundant=[f.rule for f in report.redundant],
            findings=[f.to_dict() for f in (*report.unreachable, *report.shadowed,
                                            *report.redundant)],
            gaps=[g.to_dict() for g in report.gaps],
            gap_share=report.gap_share,
        )
        print(json.dumps(data, indent=2))
        return 0
    print(_table(kb, result, args.file))
    print()
    print(_findings(report))
    return 0


def _share(value: float, error: float | None) -> str:
    text = f"{100 * value:6.2f}%"
    return text if error is None else f"{text} ± {100 * error:.2f}%"


def _table(kb, result, file: str) -> str:
    errors = result.standard_errors
    how = ("exact" if result.exact
           else f"sampled, {counted(result.samples, 'state')}, seed {result.seed}")
    label = f"knowledge base {kb.name!r}" if kb.name else "knowledge base"
    lines = [f"{file}: coverage ({how}) of {label}: {counted(len(kb.rules), 'rule')}, "
             f"{counted(len(kb.schema.features), 'feature')}, "
             f"{counted(len(kb.schema.actions), 'action')}", ""]
    rows = []

    def walk(rules, depth):
        for rule in rules:
            rows.append(("  " * depth + rule.name, rule.action or "none",
                         _share(result.per_rule[rule.name],
                                errors.per_rule[rule.name] if errors else None)))
            walk(rule.children, depth + 1)

    walk(kb.top_rules, 0)
    rows.append(("(root: no rule fires)", kb.default or "none",
                 _share(result.root, errors.root if errors else None)))
    width = max(len("rule"), *(len(r[0]) for r in rows))
    awidth = max(len("action"), *(len(r[1]) for r in rows))
    lines.append(f"{'rule':<{width}}  {'action':<{awidth}}  share (where it concludes)")
    lines += [f"{n:<{width}}  {a:<{awidth}}  {s}" for n, a, s in rows]
    lines.append("")
    awidth = max(len("action"), *(len(a) for a in kb.schema.actions))
    lines.append(f"{'action':<{awidth}}  share")
    for action, share in result.per_action.items():
        lines.append(f"{action:<{awidth}}  "
                     f"{_share(share, errors.per_action[action] if errors else None)}")
    lines.append("")
    lines.append(f"total (some advice)    {_share(result.total, errors.total if errors else None)}")
    lines.append(f"uncovered (no advice)  "
                 f"{_share(result.uncovered, errors.uncovered if errors else None)}")
    return "\n".join(lines)


def _findings(report) -> str:
    lines = []
    warnings = report.warnings(redundant=True)
    if warnings:
        lines.append(f"findings ({len(report.unreachable)} unreachable, {len(report.shadowed)} "
                     f"shadowed, {len(report.redundant)} redundant):")
        lines += [str(w) for w in warnings]
    else:
        lines.append("findings: no unreachable, shadowed or redundant rules")
    if report.gaps:
        lines.append("")
        lines.append(f"gaps (no rule gives advice; {100 * report.gap_share:.2f}% in all), largest "
                     "first:")
        lines += [f"  {100 * g.share:6.2f}%  {g.condition}" for g in report.gaps]
    return "\n".join(lines)
