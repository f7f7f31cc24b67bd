"""The experiment runner's unit of work: train one chunk of runs of one agent.

:func:`run_unit` is what :mod:`rdr_advice.experiments.runner` calls (in a worker process or a
Ray task) for a :class:`~rdr_advice.experiments.runner.Unit`. Tabular agents train the chunk's
runs as one batch (runs are independent of the batch they share, so chunking never changes a
result); the robot's DQN agents train run by run.
"""

from __future__ import annotations

from collections.abc import Callable

from rdr_advice.agent_names import resolve_agent
from rdr_advice.experiments.records import RunRecord
from rdr_advice.experiments.runner import Unit

__all__ = ["run_unit", "ROBOT_ENV"]

ROBOT_ENV = "rdr_advice/DomesticRobot-v0"


def run_unit(unit: Unit, progress: Callable[[int], None] | None = None) -> list[RunRecord]:
    """Train ``unit`` and return one record per run, in the unit's run order.

    ``progress``, when given, is called with each increment of the unit's finished
    run-episodes (episodes summed over its runs; a batch reports its slowest run's episodes
    times its number of runs)."""
    if unit.env == ROBOT_ENV:
        from .dqn import run_robot

        records = []
        for run in unit.runs:
            steps, reward, interactions = run_robot(unit.key, seed=unit.seed, run=run,
                                                    episodes=unit.episodes, progress=progress)
            records.append(RunRecord.from_arrays(unit.key, run, unit.seed, steps, reward,
                                                 interactions))
        return records
    from .factory import build_tabular_agent

    agent = build_tabular_agent(unit.env, resolve_agent(unit.key), seed=unit.seed, runs=unit.runs)
    width = len(unit.runs)
    try:
        result = agent.train(unit.episodes, progress=(
            (lambda n: progress(n * width)) if progress is not None else False))
    finally:
        close = getattr(agent, "close", None)
        if close is not None:
            close()
    return [RunRecord.from_arrays(unit.key, run, unit.seed, result.steps[i], result.rewards[i],
                                  result.interactions[i])
            for i, run in enumerate(result.runs)]
