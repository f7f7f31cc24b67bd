"""Benchmark: the full mountain-car grid at the paper's scale.

Goal (issue 5): every agent key, 100 runs, 500 episodes, within 10 minutes on this 2-core
machine. Runs ``rdr-advice experiment mountain-car`` through the library with ``--jobs 2`` into
a fresh folder (or the one given) and prints the wall time, the agent steps simulated and the
steps per second, against the 600 s goal.

The goal was set for the first wave's configuration, ``--config ours --greedy-every 0``. The
``paper`` configuration (the default of the command) does more work: constant PPR keeps every
persistent agent consulting its advice model, and a greedy evaluation episode after every 10
training episodes adds up to 1,000 steps each (most informative agents' greedy policies never
solve the task); its agent steps count training steps only.

    python benchmarks/experiments.py [--out DIR] [--runs 100] [--episodes 500] [--jobs 2]
                                     [--config ours] [--greedy-every 0]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

# This folder holds scripts named like the project's packages (agents.py, envs.py): keep it off
# sys.path, which spawned worker processes inherit, so `import agents` finds the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from rdr_advice.experiments import ExperimentConfig, reproduce  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out")
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--agents")
    parser.add_argument("--config", default="ours", help="the experiment's configuration "
                        "(default: ours, the workload of the 600 s goal)")
    parser.add_argument("--greedy-every", type=int, default=0,
                        help="greedy evaluation every N episodes (default: 0, none)")
    args = parser.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="mc-grid-"))
    config = ExperimentConfig("mountain-car", out=out, runs=args.runs, episodes=args.episodes,
                              jobs=args.jobs, agents=args.agents, progress=True,
                              setup=args.config, greedy_every=args.greedy_every)
    started = time.perf_counter()
    reproduce(config)
    elapsed = time.perf_counter() - started
    summary = json.loads((out / "summary.json").read_text())
    steps = sum(a["steps"] * a["runs"] for a in summary["agents"].values())
    print(f"mountain-car grid: {len(summary['agents'])} agents x {args.runs} runs x "
          f"{args.episodes} episodes, --jobs {args.jobs}, --config {args.config}, "
          f"--greedy-every {args.greedy_every}")
    print(f"wall time: {elapsed:.1f} s   (goal <= 600 s: {elapsed / 600:.2f} of it)")
    print(f"agent steps: {steps:,.0f}   ({steps / elapsed:,.0f} steps/s overall)")
    print(f"results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
