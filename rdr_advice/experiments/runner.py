"""Run an experiment's grid of (agent, run) work, resumably, locally or on Ray.

The grid is cut into *units*: one agent key and a chunk of run indices, trained together as one
batch (batched agents are bit-for-bit independent of the batch they run in, so chunking never
changes a result). Each unit's runs are saved as they finish (:mod:`.records`); a re-run with
the same output folder skips the runs already there, so an interrupted and resumed experiment
gives the same results as an uninterrupted one. One process at a time works in a folder
(:mod:`.folder`).

Backends: ``local`` runs units in this process (``jobs=1``) or in a pool of ``jobs`` processes;
``ray`` submits the same units to a Ray cluster (``ray.init()`` joins the cluster named by
``RAY_ADDRESS``, or starts a local one). A progress bar counts run-episodes (episodes summed
over runs): units report them as they train, in this process or, through a queue, from the
pool's workers (at most twice a second each); Ray units count when they finish.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from .folder import check_manifest, hold
from .records import RunRecord, load_run, run_path, save_run
from .spec import Experiment, experiment, select_agents

__all__ = ["Unit", "ExperimentConfig", "plan_units", "run_experiment", "BACKENDS", "UNIT_RUNNER",
           "UNIT_RUNNER_GROUP", "register_unit_runner", "unit_runner_names", "execute_unit"]

BACKENDS = ("local", "ray")
#: the entry point group of unit runners, by name (the project's learners register ``default``)
UNIT_RUNNER_GROUP = "rdr_advice.unit_runners"
#: the name of the unit runner an :class:`ExperimentConfig` uses unless told otherwise. A unit
#: runner trains one unit: ``run_unit(unit, progress=None) -> list[RunRecord]``; ``progress``,
#: when given, is called with each increment of the unit's finished run-episodes. A name is
#: resolved in the worker (:func:`register_unit_runner`, then the entry point group), so the
#: core never imports a learner or torch.
UNIT_RUNNER = "default"

_unit_runners: dict[str, Callable] = {}


def register_unit_runner(name: str, runner: Callable) -> None:
    """Register a unit runner under a name (in this process; a worker started by ``spawn``
    sees the entry point group only, so pass the callable itself to reach those)."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"a unit runner's name must be a non-empty string, got {name!r}")
    if not callable(runner):
        raise ConfigError(f"a unit runner must be callable, got {runner!r}")
    _unit_runners[name] = runner


def unit_runner_names() -> tuple[str, ...]:
    """The names a unit runner can be given by: registered, then by entry point."""
    from importlib import metadata

    names = list(_unit_runners)
    names += [ep.name for ep in metadata.entry_points(group=UNIT_RUNNER_GROUP)
              if ep.name not in names]
    return tuple(names)


@dataclass(frozen=True)
class Unit:
    """One batch of work: runs ``runs`` of agent ``key`` in ``env`` for ``episodes`` episodes,
    under the experiment's configuration ``setup``. ``definition`` is the experiment itself
    when the worker cannot look it up by name (a user's grid file); ``None`` for the paper's."""

    experiment: str
    env: str
    key: str
    runs: tuple[int, ...]
    episodes: int
    seed: int
    setup: str = "paper"
    greedy_every: int | None = None
    definition: Experiment | None = None


@dataclass(frozen=True)
class ExperimentConfig:
    """What to run and where to write it.

    ``runs``/``episodes`` default to the experiment's scale; ``agents`` to all its keys;
    ``setup`` names the experiment's configuration (default: its ``default_setup``,
    ``"paper"``); ``jobs`` processes (or Ray tasks in flight); ``chunk`` runs per unit
    (default: all runs of a key in one batch, split further when there are more jobs than
    keys; one run per unit for experiments whose learners train runs one at a time,
    ``Experiment.batched_runs`` false, so the jobs share the runs evenly). ``definition`` is
    the experiment to run instead of the paper's called ``name`` (a grid file's,
    :func:`rdr_advice.experiments.grid.load_grid`).
    """

    name: str
    out: Path
    runs: int | None = None
    episodes: int | None = None
    agents: tuple[str, ...] | str | None = None
    seed: int = 0
    jobs: int = 1
    backend: str = "local"
    chunk: int | None = None
    progress: bool | None = None
    unit_runner: str | Callable[..., list[RunRecord]] = UNIT_RUNNER
    setup: str | None = None
    greedy_every: int | None = None
    definition: Experiment | None = None

    def greedy_period(self, exp: Experiment) -> int | None:
        """Training episodes between greedy evaluations: ``greedy_every`` when given (0: no
        evaluation), else the configuration's."""
        if self.greedy_every is None:
            return exp.setup(self.setup).greedy_every
        return self.greedy_every or None

    def resolve(self) -> tuple[Experiment, tuple[str, ...], int, int]:
        exp = experiment(self.name) if self.definition is None else self.definition
        exp.setup(self.setup)  # a clear error for an unknown configuration
        keys = select_agents(exp, self.agents)
        runs = exp.runs if self.runs is None else self.runs
        episodes = exp.episodes if self.episodes is None else self.episodes
        for label, value in (("runs", runs), ("episodes", episodes), ("jobs", self.jobs)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"--{label} must be a positive integer, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"--seed must be a non-negative integer, got {self.seed!r}")
        if self.backend not in BACKENDS:
            raise ConfigError(f"unknown backend {self.backend!r} (backends: {', '.join(BACKENDS)})")
        if self.chunk is not None and (not isinstance(self.chunk, int) or self.chunk < 1):
            raise ConfigError(f"chunk must be a positive integer, got {self.chunk!r}")
        if self.greedy_every is not None and (isinstance(self.greedy_every, bool) or not
                                              isinstance(self.greedy_every, int)
                                              or self.greedy_every < 0):
            raise ConfigError(f"--greedy-every must be a non-negative integer, got "
                              f"{self.greedy_every!r}")
        return exp, keys, runs, episodes


def plan_units(exp: Experiment, keys: Sequence[str], runs: int, episodes: int, seed: int,
               jobs: int, chunk: int | None, todo: dict[str, list[int]],
               setup: str | None = None, greedy_every: int | None = None) -> list[Unit]:
    """Cut the runs still to do into units (see :class:`ExperimentConfig`)."""
    chosen = exp.setup(setup) if exp.setups else None
    env = chosen.env if chosen is not None else exp.env
    setup_name = chosen.name if chosen is not None else exp.default_setup
    if chunk is None and not exp.batched_runs:
        chunk = 1
    elif chunk is None:
        splits = max(1, math.ceil(jobs / max(1, len(keys))))
        chunk = max(1, math.ceil(runs / splits))
    definition = exp if exp.grid is not None else None
    units = []
    for key in keys:
        pending = todo.get(key, [])
        for start in range(0, len(pending), chunk):
            units.append(Unit(exp.name, env, key, tuple(pending[start:start + chunk]),
                              episodes, seed, setup_name, greedy_every, definition))
    return units


def _resolve_runner(runner) -> Callable[..., list[RunRecord]]:
    if callable(runner):
        return runner
    if not isinstance(runner, str):
        raise ConfigError(f"a unit runner is a callable or a registered name, got {runner!r}")
    if runner in _unit_runners:
        return _unit_runners[runner]
    from importlib import metadata

    found = [ep for ep in metadata.entry_points(group=UNIT_RUNNER_GROUP) if ep.name == runner]
    if not found:
        raise ConfigError(f"cannot load the unit runner {runner!r}: no unit runner has that name "
                          f"(registered: {', '.join(unit_runner_names()) or 'none'}); pass a "
                          "callable or register_unit_runner(name, runner)")
    try:
        return found[0].load()
    except (ImportError, AttributeError) as err:
        raise ConfigError(f"cannot load the unit runner {runner!r} ({found[0].value}): "
                          f"{err}") from None


def execute_unit(unit: Unit, runner: str | Callable[..., list[RunRecord]] = UNIT_RUNNER,
                 progress: Callable[[int], None] | None = None) -> list[RunRecord]:
    """Train one unit (in whatever process this is called) with ``runner`` (a callable or a
    registered name) and return its records."""
    runner = _resolve_runner(runner)
    records = runner(unit) if progress is None else runner(unit, progress=progress)
    got = sorted(r.run for r in records)
    if got != sorted(unit.runs) or any(r.episodes != unit.episodes for r in records):
        raise ConfigError(f"unit runner returned runs {got} for {list(unit.runs)}")
    return records


class _QueueReporter:
    """A unit's progress callback in a worker process: increments go to the parent's queue,
    gathered so that a unit sends at most one message per ``interval`` seconds."""

    def __init__(self, queue, unit_index: int, interval: float = 0.5) -> None:
        self.queue = queue
        self.unit_index = unit_index
        self.interval = interval
        self._pending = 0
        self._sent_at = 0.0

    def __call__(self, n: int) -> None:
        self._pending += n
        now = time.monotonic()
        if now - self._sent_at >= self.interval:
            self.queue.put((self.unit_index, self._pending))
            self._pending = 0
            self._sent_at = now


def _execute_reporting(unit: Unit, runner, queue, unit_index: int) -> list[RunRecord]:
    return execute_unit(unit, runner, _QueueReporter(queue, unit_index))


def _pending(out: Path, keys: Sequence[str], runs: int, episodes: int, seed: int
             ) -> dict[str, list[int]]:
    todo = {}
    for key in keys:
        missing = []
        for run in range(runs):
            path = run_path(out, key, run)
            if path.exists():
                record = load_run(path, key=key, run=run)
                if record.episodes == episodes and record.seed == seed:
                    continue
            missing.append(run)
        todo[key] = missing
    return todo


def run_experiment(config: ExperimentConfig) -> dict[str, list[RunRecord]]:
    """Run (or resume) an experiment; returns every run's record by agent key.

    Writes each finished run under ``config.out/runs``, holding the folder's lock
    (:func:`.folder.hold`) throughout. A run file of the same settings is kept; one of another
    seed or length is trained again; one that is damaged or does not hold the run its place
    names is refused (:func:`.records.load_run`). Summaries, CSVs, plots and the report are
    written by :func:`rdr_advice.experiments.outputs.write_outputs`.
    """
    exp, keys, runs, episodes = config.resolve()
    with hold(config.out) as out:
        return _run_locked(config, exp, keys, runs, episodes, out)


def _run_locked(config: ExperimentConfig, exp: Experiment, keys: Sequence[str], runs: int,
                episodes: int, out: Path) -> dict[str, list[RunRecord]]:
    setup = exp.setup(config.setup)
    greedy_every = config.greedy_period(exp)
    check_manifest(out, {"experiment": exp.name, "env": setup.env, "config": setup.name,
                          "episodes": episodes, "seed": config.seed,
                          "greedy_every": greedy_every,
                          "grid": exp.grid["fingerprint"] if exp.grid is not None else None})
    todo = _pending(out, keys, runs, episodes, config.seed)
    units = plan_units(exp, keys, runs, episodes, config.seed, config.jobs, config.chunk, todo,
                       setup.name, greedy_every)
    show = sys.stderr.isatty() if config.progress is None else config.progress
    from tqdm.auto import tqdm

    sizes = [len(u.runs) * u.episodes for u in units]
    shown = [0] * len(units)
    with tqdm(total=sum(sizes), desc=f"{exp.name}", unit="episode",
              disable=not show or not units) as bar:
        def advance(index: int, n: int) -> None:
            n = min(n, sizes[index] - shown[index])  # a unit never counts past its size
            if n > 0:
                shown[index] += n
                bar.update(n)

        def done(index: int, records: list[RunRecord]) -> None:
            for record in records:
                save_run(out, record)
            advance(index, sizes[index])
            if records:
                bar.set_postfix_str(f"{records[0].key} done")

        if config.backend == "ray":
            _run_ray(units, config, done)
        elif config.jobs == 1 or len(units) <= 1:
            for index, unit in enumerate(units):
                report = (lambda n, index=index: advance(index, n)) if show else None
                done(index, execute_unit(unit, config.unit_runner, report))
        else:
            _run_pool(units, config, done, advance if show else None)
    return {key: [load_run(run_path(out, key, run), key=key, run=run) for run in range(runs)]
            for key in keys}


def _run_pool(units: list[Unit], config: ExperimentConfig, done, advance) -> None:
    import multiprocessing

    context = multiprocessing.get_context("spawn")  # no fork: torch and threads do not mix with it
    manager = context.Manager() if advance is not None else None
    queue = manager.Queue() if manager is not None else None
    pool = ProcessPoolExecutor(max_workers=config.jobs, mp_context=context)

    def drain() -> None:
        while queue is not None and not queue.empty():
            advance(*queue.get_nowait())

    try:
        if queue is None:
            futures = {pool.submit(execute_unit, unit, config.unit_runner): index
                       for index, unit in enumerate(units)}
        else:
            futures = {pool.submit(_execute_reporting, unit, config.unit_runner, queue, index):
                       index for index, unit in enumerate(units)}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            drain()
            for future in finished:
                done(futures[future], future.result())
    except BaseException:
        # fail fast: drop the queued units and stop the running ones instead of finishing
        # them before reporting (shutdown forgets the pool's processes: take them first)
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        raise
    finally:
        if manager is not None:
            manager.shutdown()
    pool.shutdown(wait=True)


def _run_ray(units: list[Unit], config: ExperimentConfig, done) -> None:
    try:
        import ray
    except ImportError:
        raise ConfigError("the ray backend needs Ray: pip install 'rdr-advice[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(num_cpus=config.jobs, include_dashboard=False, log_to_driver=False,
                 ignore_reinit_error=True)
    try:
        remote = ray.remote(execute_unit)
        refs = {remote.remote(unit, config.unit_runner): index for index, unit in enumerate(units)}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                done(refs[ref], ray.get(ref))
    finally:
        if started_here:
            ray.shutdown()
