"""``rdr-advice experiment NAME``: reproduce one of the paper's experiments, or run a grid given
in a TOML file (``rdr-advice experiment GRID.toml``, see docs/experiments.md)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..wording import counted

__all__ = ["add_parser"]


def add_parser(sub) -> None:
    from ..experiments.spec import EXPERIMENTS

    parser = sub.add_parser(
        "experiment", help="reproduce one of the paper's experiments, or run a grid file",
        description="Run (or resume) an experiment of the paper, or the grid of agents a TOML "
        "file defines for any registered environment (NAME ending in .toml; see "
        "docs/experiments.md), and write summary.json, one CSV "
        "per agent, PNG plots and report.md into --out. Finished runs are kept: re-running with "
        "the same --out skips them. One process at a time per folder (a second one is refused "
        "while the first holds OUT/.lock), and the outputs describe this run's agents only "
        "(other agents' CSVs and plots not drawn this time are removed; their run files stay).")
    parser.add_argument("name", metavar="NAME",
                        help=f"one of: {', '.join(EXPERIMENTS)}; or a grid file, FILE.toml")
    parser.add_argument("--config", dest="setup", metavar="NAME",
                        help="the experiment's named configuration: 'paper' (the default: the "
                        "authors' choices where their text or code pins one) or 'ours' (the "
                        "first wave's readings); the robot's also 'sen-dqn' (paper with the "
                        "[SEN] code's own DQN, docs/dqn.md); see docs/results.md. Not for a "
                        "grid file (the file is its configuration)")
    parser.add_argument("--runs", type=int,
                        help="runs per agent (default: the paper's, or the grid file's)")
    parser.add_argument("--greedy-every", type=int, metavar="N",
                        help="a greedy episode (no advice, no exploration) after every N "
                        "training episodes (default: the configuration's or the grid file's, "
                        "10; 0: none)")
    parser.add_argument("--episodes", type=int,
                        help="episodes per run (default: the paper's, or the grid file's)")
    parser.add_argument("--agents", help="comma-separated agent keys (default: all)")
    parser.add_argument("--seed", type=int,
                        help="the seed of every run (default: the grid file's, else 0)")
    parser.add_argument("--jobs", type=int, default=1, help="parallel processes or Ray tasks")
    parser.add_argument("--backend", default="local", help="local or ray")
    parser.add_argument("--out", help="output folder (default: results/NAME, a grid's NAME "
                        "being its name key or file stem)")
    parser.add_argument("--chunk", type=int, help="runs trained together in one batch")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    bar = parser.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show the progress bar (default: on a terminal)")
    bar.add_argument("--no-progress", dest="progress", action="store_false")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import ConfigError
    from ..experiments import ExperimentConfig, reproduce
    from ..experiments.grid import is_grid_path, load_grid

    name, definition, seed = args.name, None, args.seed
    if is_grid_path(args.name):
        if args.setup is not None:
            raise ConfigError(f"--config does not apply to a grid file ({args.name} is its own "
                              "configuration); leave --config out")
        grid = load_grid(args.name)
        name, definition = grid.experiment.name, grid.experiment
        seed = grid.seed if seed is None else seed
    out = Path(args.out or os.path.join("results", name))
    config = ExperimentConfig(name=name, out=out, runs=args.runs, episodes=args.episodes,
                              agents=args.agents, seed=0 if seed is None else seed,
                              jobs=args.jobs, backend=args.backend, chunk=args.chunk,
                              progress=args.progress, setup=args.setup,
                              greedy_every=args.greedy_every, definition=definition)
    summary = reproduce(config, plots=not args.no_plots)
    agents = summary["agents"]
    setup = ("grid " + args.name if definition is not None
             else summary.get("config", {}).get("name", "paper") + " configuration")
    print(f"{name} ({setup}): {counted(len(agents), 'agent')} x "
          f"{counted(summary['runs'], 'run')} x {counted(summary['episodes'], 'episode')} -> {out}")
    for key, a in agents.items():
        print(f"  {key:>14}: {a['interactions']:>12,.1f} interactions/run "
              f"({100 * a['interaction_rate']:.3f}% of steps), last episode "
              f"{a['steps_per_episode'][-1]:.1f} steps")
    print(f"wrote {out / 'summary.json'}, {out / 'report.md'}, CSVs"
          + ("" if args.no_plots else " and plots (*.png)"))
    return 0
