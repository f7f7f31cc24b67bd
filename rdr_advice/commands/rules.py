"""``rdr-advice check``, ``fmt`` and ``explain``: work with one rule file."""

from __future__ import annotations

import argparse
import json
import sys

from ..cli import report_warning
from ..errors import RuleError
from ..wording import counted

__all__ = ["add_parser", "parse_state"]


def add_parser(sub) -> None:
    check = sub.add_parser("check", help="check a rule file and summarise it",
                           description="Check a rule file: syntax, names, types, cornerstones. "
                           "Exit 0 with a one-line summary, or 2 with every error; warnings are "
                           "shown either way.")
    check.add_argument("file", help="the rule file")
    check.add_argument("--env", help="environment id whose features the file uses")
    check.set_defaults(handler=run_check)

    fmt = sub.add_parser("fmt", help="print a rule file in canonical form",
                         description="Print the canonical text of a rule file (or rewrite it).")
    fmt.add_argument("file")
    fmt.add_argument("--env")
    fmt.add_argument("--write", action="store_true", help="rewrite the file in place (atomically)")
    fmt.set_defaults(handler=run_fmt)

    explain = sub.add_parser("explain", help="the advice for one state, and why",
                             description="Classify one state: the advice, the path of rules that "
                             "fired and the effective condition of the concluding rule.")
    explain.add_argument("file")
    explain.add_argument("--env")
    explain.add_argument("--state", action="append", default=[], metavar="NAME=VALUE",
                         help="a feature value (repeat for each feature)")
    explain.add_argument("--json", action="store_true", help="print JSON")
    explain.set_defaults(handler=run_explain)


def _load(args):
    from .. import load

    return load(args.file, env=args.env)


def run_check(args: argparse.Namespace) -> int:
    from .. import parse
    from ..store import read_text

    text = read_text(args.file)
    kb = parse(text, path=args.file, env=args.env)
    findings = _verification_warnings(kb, text)
    for warning in sorted([*kb.warnings, *findings], key=lambda w: (w.line, w.column)):
        report_warning(warning)
    depth = max((_depth(r, kb) for r in kb.top_rules), default=0)
    cases = len(kb.cornerstones())
    label = f"knowledge base {kb.name!r}" if kb.name else "knowledge base"
    print(f"{args.file}: ok: {label}, {counted(len(kb.rules), 'rule')} (depth {depth}), "
          f"{counted(cases, 'cornerstone case')}, {counted(len(kb.schema.features), 'feature')}, "
          f"{counted(len(kb.schema.actions), 'action')}, "
          f"{counted(len(kb.warnings) + len(findings), 'warning')}")
    return 0


def _verification_warnings(kb, text: str) -> list:
    """Unreachable and shadowed rules as warnings (with their source lines from ``text``), when
    the coverage module is present."""
    try:
        from ..testing import verify
    except ImportError:
        return []
    lines = text.split("\n")
    return [w.with_lines(lines) for w in verify(kb).warnings()]


def _depth(rule, kb) -> int:
    return 1 + max((_depth(c, kb) for c in rule.children), default=0)


def run_fmt(args: argparse.Namespace) -> int:
    kb = _load(args)
    text = kb.dumps()
    if args.write:
        from ..store import atomic_write_text

        atomic_write_text(args.file, text)
    else:
        sys.stdout.write(text)
    return 0


def parse_state(pairs: list[str], schema) -> dict:
    """Turn ``NAME=VALUE`` strings into a case checked against ``schema``."""
    case = {}
    for k, pair in enumerate(pairs):
        if "=" not in pair:
            raise RuleError(f"--state wants NAME=VALUE, got {pair!r}", path="<command line>",
                            line=1, column=k + 1)
        name, raw = pair.split("=", 1)
        name, raw = name.strip(), raw.strip()
        feat = schema.feature(name)
        if feat.kind == "bool":
            if raw.lower() not in ("true", "false"):
                raise RuleError(f"feature {name!r} is a bool: give true or false, got {raw!r}",
                                path="<command line>", line=1, column=k + 1)
            value = raw.lower() == "true"
        elif feat.kind == "enum":
            value = raw
        else:
            try:
                value = float(raw) if feat.kind == "float" else int(raw)
            except ValueError:
                raise RuleError(f"feature {name!r} is a {feat.kind}, got {raw!r}",
                                path="<command line>", line=1, column=k + 1) from None
        case[name] = value
    try:
        return schema.check(case)
    except RuleError as err:
        err.path, err.line, err.column = "<command line>", 1, 1
        raise


def run_explain(args: argparse.Namespace) -> int:
    kb = _load(args)
    case = parse_state(args.state, kb.schema)
    conclusion = kb.classify(case)
    effective = kb.effective_condition(conclusion.rule).text() if conclusion.rule else "true"
    if args.json:
        print(json.dumps({"action": conclusion.action, "rule": conclusion.rule,
                          "path": list(conclusion.path), "effective_condition": effective}))
        return 0
    print(f"advice: {conclusion.action or 'none (no advice)'}")
    print(f"rule:   {conclusion.rule or '(root default)'}")
    print(f"path:   {' > '.join(conclusion.path) if conclusion.path else '(no rule fired)'}")
    print(f"because: {effective}")
    return 0
