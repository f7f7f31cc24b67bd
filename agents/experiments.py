"""The experiment runner's unit of work: train one chunk of runs of one agent.

:func:`run_unit` is what :mod:`rdr_advice.experiments.runner` calls (in a worker process or a
Ray task) for a :class:`~rdr_advice.experiments.runner.Unit`. Tabular agents train the chunk's
runs as one batch (runs are independent of the batch they share, so chunking never changes a
result); the robot's DQN agents train run by run.
"""

from __future__ import annotations

from collections.abc import Callable

from rdr_advice.agent_names import AgentSpec, resolve_agent
from rdr_advice.experiments.records import RunRecord
from rdr_advice.experiments.runner import Unit
from rdr_advice.experiments.spec import AgentOptions, experiment
from rdr_advice.ppr import PPRConfig

from .protocol import Agent

__all__ = ["run_unit"]


def run_unit(unit: Unit, progress: Callable[[int], None] | None = None) -> list[RunRecord]:
    """Train ``unit`` and return one record per run, in the unit's run order.

    The unit's experiment is its ``definition`` (a user's grid file) or the paper's of its
    name. Its configuration (:meth:`~rdr_advice.experiments.spec.Experiment.setup`) gives the
    PPR parameters and, for the robot, the named robot
    set-up of :data:`agents.dqn.ROBOT_SETUPS`; a variant key (``pi-r@constant``) trains its
    base agent with the variant's changes; a grid's key its
    :class:`~rdr_advice.experiments.spec.AgentOptions` (agent, rules, accuracy, availability,
    PPR); ``unit.greedy_every`` is the greedy evaluation period
    (``None``: none). ``progress``, when given, is called with each
    increment of the unit's finished run-episodes (episodes summed over its runs; a batch
    reports its slowest run's episodes times its number of runs)."""
    exp = unit.definition if unit.definition is not None else experiment(unit.experiment)
    setup = exp.setup(unit.setup)
    ppr = dict(setup.ppr)
    options = exp.agent_options.get(unit.key)
    if options is not None:
        ppr.update(options.ppr)
        return _train(unit, _build(unit, options.spec, PPRConfig(**ppr), options), progress)
    base, variant = exp.agent(unit.key)
    learner = dict(setup.learner)
    if variant is not None:
        ppr.update(variant.ppr)
        learner.update(variant.learner)
    if "robot" in learner:
        return _robot_unit(unit, base, PPRConfig(**ppr), learner, unit.greedy_every, progress)
    return _train(unit, _build(unit, resolve_agent(base), PPRConfig(**ppr)), progress)


def _build(unit: Unit, spec: AgentSpec, ppr: PPRConfig,
           options: AgentOptions | None = None) -> Agent:
    """The learner of one unit: :func:`agents.factory.build_agent` (it picks the learner by
    the env's profile); ``options`` (a grid's key) gives the user's rule file, accuracy and
    availability."""
    from .factory import build_agent

    return build_agent(unit.env, spec, seed=unit.seed, runs=unit.runs, ppr=ppr,
                 rules_path=getattr(options, "rules", None),
                 accuracy=getattr(options, "accuracy", None),
                 availability=getattr(options, "availability", None))


def _train(unit: Unit, agent: Agent, progress) -> list[RunRecord]:
    """Train ``agent`` (built for all of the unit's runs at once) and record each run."""
    width = len(unit.runs)
    try:
        result = agent.train(unit.episodes, greedy_every=unit.greedy_every, progress=(
            (lambda n: progress(n * width)) if progress is not None else False))
    finally:
        agent.close()
    return [RunRecord.from_result(unit.key, unit.seed, result, i)
            for i in range(len(result.runs))]


def _robot_unit(unit: Unit, base: str, ppr: PPRConfig, learner: dict, greedy_every,
                progress) -> list[RunRecord]:
    """The robot's runs, one after the other: ``learner["robot"]`` names the set-up of
    :data:`agents.dqn.ROBOT_SETUPS`; ``"n_clusters"`` replaces k-means' k and any other key a
    :class:`~agents.dqn.RobotConfig` field of the same name (``"silence_covered"``)."""
    from dataclasses import fields, replace

    from rdr_advice.errors import ConfigError

    from .dqn import ROBOT_SETUPS, RobotConfig, run_robot

    config = replace(ROBOT_SETUPS[learner.pop("robot")], ppr=ppr)
    if "n_clusters" in learner:
        config = config.with_k(learner.pop("n_clusters"))
    known = {f.name for f in fields(RobotConfig)}
    unknown = sorted(set(learner) - known)
    if unknown:
        raise ConfigError(f"unknown robot learner options {', '.join(unknown)} (RobotConfig "
                          f"fields: {', '.join(sorted(known))})")
    config = replace(config, **learner)
    records = []
    for run in unit.runs:
        result = run_robot(base, seed=unit.seed, run=run, episodes=unit.episodes, config=config,
                           progress=progress, greedy_every=greedy_every)
        records.append(RunRecord.from_result(unit.key, unit.seed, result, 0))
    return records
