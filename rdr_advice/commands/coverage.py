"""``rdr-advice coverage FILE [--env ID] [--samples N] [--within LOG] [--json]``: where a rule
file gives advice.

Prints the share of the state space where each rule concludes, the share advised each action,
the total share with advice and the uncovered share, then the verification findings
(unreachable, shadowed and redundant rules as ``PATH:LINE:COL: warning: MESSAGE``) and the
largest gaps. Shares are exact (computed from the conditions); ``--samples N`` estimates them
from ``N`` uniform states instead and shows their standard errors. ``--within LOG`` gives the
shares of the states in a training's log instead (``states.jsonl`` of ``train --out DIR
--log-states N``: every ``N``-th state the agent visited; or ``interactions.jsonl``: only the
states the user was asked about), read by :func:`rdr_advice.advice_log.read_states` (a bad
line is ``LOG:LINE:COL: error: ...``, exit 2), and names the rules that fired for none of them
(``unreached``). ``--json`` prints one object with the keys ``total``, ``uncovered``, ``per_action``,
``per_rule``, ``root``, ``method``, ``unreachable``, ``redundant``, ``shadowed`` (rule names),
``findings`` and ``gaps`` (and with ``--within``, ``log``, ``states``, ``visited``, ``asked``,
``declined`` and ``unreached``). Exit 0.
"""

from __future__ import annotations

import argparse
import json

from ..coverage_report import coverage_table, unreached_line, unreached_rules
from ..errors import ConfigError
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
    parser.add_argument("--within", metavar="LOG",
                        help="the shares of the states in a training's log instead: states.jsonl "
                        "(train --out DIR --log-states N) or interactions.jsonl")
    parser.add_argument("--runs", type=int, nargs="+", metavar="R",
                        help="with --within: only the records of these runs")
    parser.add_argument("--gaps", type=int, default=5, metavar="K",
                        help="show at most K gap regions (default 5)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from .. import load
    from ..testing import coverage, verify

    kb = load(args.file, env=args.env)
    log = None
    if args.within is not None:
        from ..advice_log import read_states
        from ..testing import coverage_of

        if args.samples is not None:
            raise ConfigError("--within LOG measures the log's states; --samples draws uniform "
                              "states instead: give one of them")
        log = read_states(args.within, kb.schema, runs=args.runs)
        result = coverage_of(kb, log.rows)
    elif args.runs is not None:
        raise ConfigError("--runs selects the records of a log: it goes with --within LOG")
    elif args.samples is None:
        result = coverage(kb)
    else:
        result = coverage(kb, method="sample", samples=args.samples, seed=args.seed)
    report = verify(kb, max_gaps=args.gaps)
    if args.json:
        data = result.to_dict()
        if log is not None:
            data.update(log=log.path, states=len(log), visited=log.visited, asked=log.asked,
                        declined=log.declined,
                        unreached=unreached_rules(kb, result))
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
    print(_table(kb, result, args.file, log))
    print()
    print(_findings(report))
    return 0


def _table(kb, result, file: str, log=None) -> str:
    if log is not None:
        how = f"over {log.describe()} in {log.path}"
    elif result.exact:
        how = "(exact)"
    else:
        how = f"(sampled, {counted(result.samples, 'state')}, seed {result.seed})"
    label = f"knowledge base {kb.name!r}" if kb.name else "knowledge base"
    lines = [f"{file}: coverage {how} of {label}: {counted(len(kb.rules), 'rule')}, "
             f"{counted(len(kb.schema.features), 'feature')}, "
             f"{counted(len(kb.schema.actions), 'action')}", ""]
    lines += coverage_table(kb, result)
    idle = unreached_line(kb, result) if log is not None else None
    if idle:
        lines += ["", idle]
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
