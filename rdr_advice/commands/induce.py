"""``rdr-advice induce LOG (--env ID | --schema FILE) --out FILE.rdr``: rules from logged advice.

    rdr-advice induce LOG (--env ID | --schema FILE) --out FILE.rdr [--max-rules N]
                      [--min-share F] [--seed S] [--run R ...] [--merge | --no-merge]
                      [--silences FILE | --ignore-silences] [--json]

Reads a training's ``interactions.jsonl`` (``rdr-advice train --out DIR``), learns a small rule
file from the states and the advised actions (:func:`rdr_advice.induce.induce`), writes it
atomically to ``--out`` and prints the report: the rules with their support and accuracy on the
log, the file's fidelity to the log and what it covers of the log and of the state space
(``--json``: the report as one JSON object). The features come from an environment
(``--env``) or from ``--schema FILE``: a rule file that declares ``features`` and ``actions``
(or names an ``env``), or a JSON file of :meth:`FeatureSchema.to_dict`. ``--run R`` (repeat
it) keeps the advice of those runs only. ``--merge`` (the default) writes one rule per action
whose condition is exactly the union of that action's boxes of the tree (``or``, common
conjuncts factored out); ``--no-merge`` writes one rule per box. Both files give the same
advice in every state.

The trainer's knowledge silences (the states where it was asked and gave no advice) are learnt
as the class ``none``, so the file stays silent where the trainer did: they are read from
``--silences FILE``, by default from the ``silences.jsonl`` beside ``LOG`` when there is one
(``train --out`` writes it), and from any record of ``LOG`` with ``"kind": "declined"``.
``--ignore-silences`` learns from the advice alone. Bad input is ``PATH:LINE:COL: error: ...``
(exit 2).
"""

from __future__ import annotations

import argparse
import json
import os

from ..errors import ConfigError, RuleError
from ..wording import counted

__all__ = ["add_parser", "run", "add_induce_arguments", "induce_config", "load_schema",
           "print_report", "silences_path"]


def add_induce_arguments(parser: argparse.ArgumentParser) -> None:
    """``--out``, ``--max-rules``, ``--min-share``, ``--merge`` / ``--no-merge``, ``--json``
    (shared with ``distil``)."""
    parser.add_argument("--out", required=True, metavar="FILE.rdr",
                        help="the rule file to write (atomically)")
    parser.add_argument("--max-rules", type=int, default=8, metavar="N",
                        help="at most N rules (default 8)")
    parser.add_argument("--min-share", type=float, default=0.01, metavar="F",
                        help="a rule must explain at least this share of the rows, in [0, 0.5] "
                             "(default 0.01)")
    parser.add_argument("--merge", action=argparse.BooleanOptionalAction, default=True,
                        help="one rule per action, its boxes joined with 'or' (default); "
                             "--no-merge: one rule per box (the same advice either way)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "induce", help="induce a rule file from a training's logged advice",
        description="Learn a small rule file (thresholds, Boolean and enum tests) from the "
        "states and advised actions of an interaction log, with a cornerstone case from the "
        "log and provenance (support, accuracy) for each rule.")
    parser.add_argument("log", metavar="LOG", help="interactions.jsonl of rdr-advice train --out")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--env", metavar="ID", help="environment id whose features the log holds")
    where.add_argument("--schema", metavar="FILE",
                       help="a rule file declaring the features and actions, or a JSON schema")
    add_induce_arguments(parser)
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed of the tree's tie-breaking (default 0)")
    parser.add_argument("--run", type=int, action="append", metavar="R",
                        help="keep the advice of run R only (repeat for several)")
    quiet = parser.add_mutually_exclusive_group()
    quiet.add_argument("--silences", metavar="FILE",
                       help="the trainer's knowledge silences, learnt as 'none' (default: the "
                            "silences.jsonl beside LOG, if any)")
    quiet.add_argument("--ignore-silences", action="store_true",
                       help="learn from the advice only, not from the trainer's silences")
    parser.set_defaults(handler=run)


def induce_config(args: argparse.Namespace, seed: int):
    """The :class:`~rdr_advice.induce.InduceConfig` of the shared options."""
    from ..induce import InduceConfig

    if args.max_rules < 1:
        raise ConfigError(f"--max-rules must be a positive integer, got {args.max_rules}")
    if not 0.0 <= args.min_share <= 0.5:
        raise ConfigError(f"--min-share must lie in [0, 0.5], got {args.min_share}")
    if seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer, got {seed}")
    return InduceConfig(max_rules=args.max_rules, min_share=args.min_share, seed=seed,
                        merge=args.merge)


def load_schema(args: argparse.Namespace):
    """The schema of ``--env`` or ``--schema FILE``."""
    if args.env is not None:
        from ..environments import schema_for_env

        return schema_for_env(args.env)
    path = args.schema
    if path.endswith(".json"):
        from ..schema import FeatureSchema
        from ..store import read_text

        text = read_text(path)
        try:
            data = json.loads(text)
            return FeatureSchema.from_dict(data)
        except json.JSONDecodeError as err:
            raise RuleError(f"not a JSON schema: {err.msg}", path=path, line=err.lineno,
                            column=err.colno) from None
        except (KeyError, TypeError, AttributeError, ValueError) as err:
            raise RuleError(f"not a schema ({{\"features\": [...], \"actions\": [...]}}): "
                            f"{err}", path=path) from None
    from .. import load

    return load(path).schema


def print_report(induction, out: str, *, label: str, as_json: bool, extra: dict | None = None
                 ) -> None:
    """The report of an induction written to ``out`` (text or JSON)."""
    silent = induction.silent_regions
    if as_json:
        data = {"out": out, "leaves": induction.leaves, "boxes": induction.boxes,
                "merge": induction.config.merge, **(extra or {}),
                **induction.report.to_dict(),
                "silent_regions": [r.to_dict() for r in silent]}
        print(json.dumps(data, indent=2))
        return
    rules = len(induction.kb.rules)
    joined = (f" merged from {counted(induction.boxes, 'box')} of" if induction.boxes != rules
              else " from")
    print(f"wrote {out}: {counted(rules, 'rule')}{joined} a tree of "
          f"{counted(induction.leaves, 'leaf', 'leaves')}")
    print(induction.report.format(label=label))
    if silent:
        print("silent where the trainer was (no rule: the default gives no advice):")
        for r in silent:
            print(f"  {counted(r.support, 'row'):>12} {100 * r.share:5.1f}%, {100 * r.accuracy:5.1f}% "
                  f"silences  {r.condition}")


def run(args: argparse.Namespace) -> int:
    from ..advice_log import read_interactions
    from ..induce import induce

    config = induce_config(args, args.seed)
    schema = load_schema(args)
    if os.path.isdir(args.log):
        raise RuleError("is a folder; give its interactions.jsonl", path=args.log)
    silences = silences_path(args)
    log = read_interactions(args.log, schema, runs=args.run, silences=silences)
    rows, actions = log.training_rows(silences=not args.ignore_silences)
    induction = induce(rows, actions, schema, config=config)
    induction.kb.save(args.out)
    print_report(induction, args.out, label="log", as_json=args.json,
                 extra={"interactions": len(log), "silences_file": silences})
    return 0


def silences_path(args: argparse.Namespace) -> str | None:
    """The silences file to read: ``--silences``, else the ``silences.jsonl`` beside the log
    when it exists; ``None`` with ``--ignore-silences``."""
    if args.ignore_silences:
        return None
    if args.silences is not None:
        if not os.path.isfile(args.silences):
            raise RuleError("no such silences file (train --out writes silences.jsonl beside "
                            "interactions.jsonl)", path=args.silences)
        return args.silences
    beside = os.path.join(os.path.dirname(args.log), "silences.jsonl")
    return beside if os.path.isfile(beside) and os.path.abspath(beside) != os.path.abspath(
        args.log) else None
