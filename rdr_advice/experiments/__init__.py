"""The paper's experiments: grids of (agent, run), resumable, local or on Ray, with summaries,
CSVs, plots and a report beside the paper's numbers; and a user's own grid, given in a TOML file
(:func:`load_grid`, for any environment with a profile).

>>> from rdr_advice.experiments import ExperimentConfig, reproduce
>>> summary = reproduce(ExperimentConfig("mountain-car", out="results/mc", runs=4, episodes=20,
...                                      agents="uql,pi-r"))            # doctest: +SKIP
>>> grid = load_grid("examples/cartpole-grid.toml")                      # doctest: +SKIP
>>> reproduce(ExperimentConfig(grid.experiment.name, out="results/cartpole", seed=grid.seed,
...                            definition=grid.experiment))                # doctest: +SKIP
"""

from __future__ import annotations

from .folder import hold
from .grid import Grid, load_grid, parse_grid
from .outputs import summarise, write_outputs
from .records import RunRecord, load_run
from .runner import BACKENDS, ExperimentConfig, Unit, run_experiment
from .spec import (EXPERIMENTS, AgentOptions, Experiment, Setup, Variant, experiment,
                   select_agents)

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "Setup",
    "Variant",
    "AgentOptions",
    "Grid",
    "load_grid",
    "parse_grid",
    "ExperimentConfig",
    "RunRecord",
    "Unit",
    "BACKENDS",
    "experiment",
    "select_agents",
    "run_experiment",
    "write_outputs",
    "summarise",
    "load_run",
    "reproduce",
]


def reproduce(config: ExperimentConfig, *, plots: bool = True) -> dict:
    """Run (or resume) ``config`` and write every output; returns the summary object.

    The folder's lock (:mod:`.folder`) is held from the first run to the last output, so no
    other process trains into the folder or rewrites its outputs meanwhile."""
    exp, _, runs, episodes = config.resolve()
    with hold(config.out) as out:
        records = run_experiment(config)
        return write_outputs(exp, records, out, runs=runs, episodes=episodes,
                             seed=config.seed, plots=plots,
                             setup=exp.setup(config.setup).describe())
