"""``rdr-advice distil --agent DIR --out FILE.rdr``: a trained agent's greedy policy as rules.

    rdr-advice distil --agent DIR --out FILE.rdr [--episodes N] [--seed S] [--run R]
                      [--weight gap|visits] [--max-rules N] [--min-share F] [--json]

Loads an agent saved by ``rdr-advice train --save-agent DIR`` (a Q-table or a DQN), plays
``--episodes`` greedy episodes of run ``--run`` (default: the first saved run) in its
environment (starts from ``--seed``'s greedy streams), and learns a rule file
(:func:`rdr_advice.induce.induce`) from the visited states and the greedy action in each,
weighted by visitation: every visit counts, times the gap between the best and the worst
Q-value there (``--weight gap``, the VIPER idea, the default: states where the choice matters
weigh most, states where every action is equal weigh nothing) or once (``--weight visits``).
It writes the file atomically and prints the report: fidelity to the greedy policy on the
visited states (weighted as learnt, and per visit), what the file covers, and each rule's
support and accuracy. Bad input is ``PATH: error: ...`` (exit 2).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..errors import ConfigError
from ..wording import counted

__all__ = ["add_parser", "run"]

WEIGHTS = ("gap", "visits")


def add_parser(sub) -> None:
    from .induce import add_induce_arguments

    parser = sub.add_parser(
        "distil", help="distil a saved agent's greedy policy into a rule file",
        description="Roll out a saved agent's greedy policy and learn a small rule file from "
        "the visited states, weighted by visitation and Q-value gap (VIPER).")
    parser.add_argument("--agent", required=True, metavar="DIR",
                        help="a folder written by rdr-advice train --save-agent")
    add_induce_arguments(parser)
    parser.add_argument("--episodes", type=int, default=10, metavar="N",
                        help="greedy episodes to roll out (default 10)")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed of the episodes' starts and of the tree (default 0)")
    parser.add_argument("--run", type=int, metavar="R", help="which saved run (default: the first)")
    parser.add_argument("--weight", default="gap", metavar="HOW",
                        help="gap (visits times the Q-value gap, default) or visits")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ..induce import evaluate, induce
    from .induce import induce_config, print_report

    if args.weight not in WEIGHTS:
        raise ConfigError(f"--weight must be gap or visits, got {args.weight!r}")
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be a positive integer, got {args.episodes}")
    config = induce_config(args, args.seed)
    from agents.saving import load_agent, rollout  # heavy: environments (and torch for a DQN)

    saved = load_agent(args.agent)
    played = rollout(saved, episodes=args.episodes, seed=args.seed, run=args.run)
    weights = played.gaps if args.weight == "gap" else np.ones(len(played.rows))
    if not (weights > 0).any():
        raise ConfigError(f"the agent's greedy policy prefers no action in any of the "
                          f"{len(played.rows)} visited states (every Q-value gap is 0: an "
                          "untrained agent?); use --weight visits")
    induction = induce(played.rows, played.actions, played.schema, weights=weights,
                       config=config)
    induction.kb.save(args.out)
    visits = evaluate(induction.kb, played.rows, played.actions)
    extra = {"agent": args.agent, "env": saved.env, "episodes": args.episodes,
             "weight": args.weight, "mean_steps": float(played.steps.mean()),
             "mean_reward": float(played.rewards.mean()),
             "fidelity_per_visit": visits.fidelity}
    if args.json:
        print_report(induction, args.out, label="greedy policy", as_json=True, extra=extra)
        return 0
    print(f"{saved.env}: {counted(args.episodes, 'greedy episode')} of {saved.agent} (run "
          f"{saved.runs[saved.row(args.run)]}): {len(played.rows)} visited states, "
          f"{played.steps.mean():.1f} steps and reward {played.rewards.mean():.1f} per episode")
    print_report(induction, args.out, label=f"greedy policy (weighted by {args.weight})",
                 as_json=False)
    print(f"fidelity per visit (unweighted): {100 * visits.fidelity:.1f}% of "
          f"{visits.rows} visited states")
    return 0
