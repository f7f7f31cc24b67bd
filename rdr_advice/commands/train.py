"""``rdr-advice train``: train one agent (a batch of independent runs) and write its results.

    rdr-advice train --env ID --agent KIND [--user USER] [--advice informative|evaluative]
                     --episodes N --seed S [--rules FILE] [--out DIR] [--runs R]
                     [--accuracy A] [--availability P] [--ppr SCHEDULE] [--psi PSI]
                     [--progress | --no-progress] [--no-interaction-log]
                     [--save-agent DIR] [--log-states N] [--learner LEARNER]

``--agent`` is a kind (``uql``, ``non-persistent``, ``persistent``, ``no-ppr``, ``rule``,
``bpa``, ``broad``) or one of the paper's short names (``pi-r``, ``npe-o``, ``state-half``,
``rule-half``, ``bpa-r``, ``pi-r-noppr``, ...; see :mod:`rdr_advice.agent_names`). ``--user``
is a preset (``optimistic``, ``realistic``, ``pessimistic``) or a knowledge level (``full``,
``half``, ``quarter``, ``middle`` for mountain car, ``avoid`` for the car); knowledge levels use
optimistic accuracy and availability unless ``--accuracy`` / ``--availability`` say otherwise.
``--rules FILE`` gives the user (rule-based, or state-based limited to it) that knowledge base.

With ``--out DIR`` it writes ``episodes.csv`` (``run,episode,steps,reward,interactions,reuses``),
``interactions.jsonl`` (one JSON object per interaction: run, episode, step, state features,
intended action, advice, source and the handed-over rule), ``silences.jsonl`` (the simulated
trainer's knowledge silences: the states where it was asked and gave no advice, the first per
run and Q-table cell, ``"advice": null, "kind": "declined"``; not interactions, and empty for
the robot's DQN and for a person) and ``config.json`` (what was run). With ``--log-states N``
it also writes ``states.jsonl``, every ``N``-th state each run visited (``run``, ``episode``,
``step``, ``state``, ``"kind": "visited"``; see :mod:`agents.state_log`) for ``rdr-advice
coverage FILE --within DIR/states.jsonl``; keeping it draws no random numbers, so the results
are those of the same training without it (tabular agents; not the robot's DQN).
It prints a one-line summary. Bad option values are reported as errors (exit 2). Stopped by
Ctrl-C it exits 130; with ``--out`` it first writes the episodes that finished (``config.json``
then says ``"stopped": true`` and each run's ``"episodes_done"``).

The learner is the env's profile's (:mod:`rdr_advice.profiles`), or ``--learner``:
``tabular`` (Q-learning over bins, the runs trained together), ``dqn-mlp`` (the DQN with an MLP
on the named features) or ``dqn-cnn`` (the DQN with a CNN on images), built by
:func:`agents.factory.build_agent`; a learner that does not fit the observation (tabular or
dqn-mlp on images, dqn-cnn on vectors, tabular on more than 4 dims) is an error (exit 2). The
generic DQN trains ``uql``, ``non-persistent`` and ``rule`` agents (the users' knowledge is
``--rules FILE``), its runs one after the other; e.g. ``rdr-advice train --env CartPole-v1
--learner dqn-mlp --agent rule --rules examples/cartpole.rdr --episodes 50``. See docs/dqn.md.

On ``rdr_advice/DomesticRobot-v0`` the agent is the DQN of :mod:`agents.dqn` (``uql`` is the
unassisted DQN; ``non-persistent`` and ``bpa`` take the planner user), its runs trained one
after the other; it takes no ``--learner``. For every DQN ``config.json``'s ``q_learning``
holds the DQN's parameters.

``--save-agent DIR`` saves the trained agent for ``rdr-advice distil``: ``agent.json`` (env,
agent, spec, seed, runs, episodes, config) and the Q-tables (``q.npz``) or one DQN checkpoint
per run (``run-R.pt``, the robot's and the generic DQN's); see :mod:`agents.saving`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from ..errors import ConfigError, suggestion
from ..wording import counted

__all__ = ["add_parser", "run"]

#: the learner of the robot's worlds (their profiles' ``learner``): the DQN of :mod:`agents.dqn`
ROBOT_LEARNER = "robot-dqn"


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "train", help="train one agent and write per-episode results",
        description="Train one agent (R independent runs) with simulated advice.")
    parser.add_argument("--env", required=True, metavar="ID",
                        help="environment id, e.g. rdr_advice/MountainCar-v0")
    parser.add_argument("--agent", required=True, metavar="KIND",
                        help="uql, non-persistent, persistent, no-ppr, rule, bpa, broad, or a "
                             "short name such as pi-r, npe-o, state-half, rule-half, bpa-r")
    parser.add_argument("--user", metavar="USER",
                        help="optimistic, realistic, pessimistic, or a knowledge level (full, "
                             "half, quarter, middle, avoid)")
    parser.add_argument("--advice", metavar="TYPE", help="informative (default) or evaluative")
    parser.add_argument("--episodes", type=int, required=True, metavar="N",
                        help="episodes per run")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default 0)")
    parser.add_argument("--runs", type=int, default=1, metavar="R",
                        help="independent runs trained together (default 1)")
    parser.add_argument("--rules", metavar="FILE", help="the user's knowledge base (a rule file)")
    parser.add_argument("--out", metavar="DIR", help="directory for the result files")
    parser.add_argument("--accuracy", type=float, metavar="A",
                        help="the user's accuracy in [0, 1] (overrides the preset)")
    parser.add_argument("--availability", type=float, metavar="P",
                        help="the user's availability in [0, 1] (overrides the preset)")
    parser.add_argument("--ppr", metavar="SCHEDULE",
                        help="psi schedule: episode-absolute (default), episode-multiplicative, "
                             "entry-use, entry-step, constant, off")
    parser.add_argument("--psi", type=float, metavar="PSI",
                        help="initial reuse probability (default 0.8)")
    bar = parser.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="show a progress bar (default: when stdout is a terminal)")
    bar.add_argument("--no-progress", dest="progress", action="store_false")
    parser.add_argument("--no-interaction-log", dest="interaction_log", action="store_false",
                        help="do not keep the interaction log (saves memory on long runs)")
    parser.add_argument("--save-agent", metavar="DIR",
                        help="save the trained agent (Q-tables or DQN checkpoints) for distil")
    parser.add_argument("--log-states", type=int, metavar="N",
                        help="with --out: write states.jsonl, every N-th state each run visits "
                             "(for rdr-advice coverage --within; training is unchanged; "
                             "tabular learners)")
    parser.add_argument("--learner", metavar="LEARNER",
                        help="tabular, dqn-mlp or dqn-cnn instead of the env's default learner "
                             "(e.g. --env CartPole-v1 --learner dqn-mlp)")
    from .repl import add_interactive_arguments  # --interactive and its pause flags

    add_interactive_arguments(parser)
    parser.set_defaults(handler=run)
    return parser


def _learner(env_id: str, chosen: str | None) -> str:
    """The learner that trains on ``env_id``: ``chosen`` (``--learner``) or its profile's
    (:func:`rdr_advice.profiles.profile_for`); a ``ConfigError`` naming the registered
    environments for an unknown id, for an unknown learner, for ``--learner`` on a world with
    its own learner, and for a profile's learner this command does not train."""
    from ..profiles import LEARNERS, profile_for

    profile = profile_for(env_id)
    if chosen is not None:
        if chosen not in LEARNERS:
            hint, extra = suggestion(chosen, LEARNERS)
            raise ConfigError(f"--learner must be one of {', '.join(LEARNERS)}, got "
                              f"{chosen!r}{extra}")
        if profile.learner == ROBOT_LEARNER:
            raise ConfigError(f"{env_id} trains the robot's own DQN; drop --learner")
        return chosen
    if profile.learner not in (*LEARNERS, ROBOT_LEARNER):
        raise ConfigError(f"{env_id}: its profile's learner is {profile.learner!r}; "
                          f"rdr-advice train runs {', '.join(LEARNERS)} and the robot's DQN")
    return profile.learner


def _declares_features(env_id: str) -> bool:
    """Whether a rule file is needed to name ``env_id``'s features (it publishes no schema)."""
    from ..environments import published_schema

    return published_schema(env_id) is None


def _positive(name: str, value: int) -> int:
    if value < 1:
        raise ConfigError(f"--{name} must be a positive integer, got {value}")
    return value


def _probability(name: str, value: float | None) -> float | None:
    if value is not None and not 0.0 <= value <= 1.0:
        raise ConfigError(f"--{name} must lie in [0, 1], got {value}")
    return value


def run(args: argparse.Namespace) -> int:
    from ..agent_names import resolve_agent
    from ..ppr import PPR_SCHEDULES, PPRConfig

    learner = _learner(args.env, args.learner)
    robot = learner == ROBOT_LEARNER
    episodes = _positive("episodes", args.episodes)
    runs = _positive("runs", args.runs)
    if args.seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer, got {args.seed}")
    accuracy = _probability("accuracy", args.accuracy)
    availability = _probability("availability", args.availability)
    if args.advice is not None and args.advice not in ("informative", "evaluative"):
        hint, extra = suggestion(args.advice, ("informative", "evaluative"))
        raise ConfigError(f"--advice must be informative or evaluative, got {args.advice!r}{extra}")
    spec = resolve_agent(args.agent, args.user, args.advice)
    if not spec.assisted and (accuracy is not None or availability is not None
                              or (args.rules and not _declares_features(args.env))):
        raise ConfigError("the unassisted agent (uql) takes no --rules (except to name the "
                          "features of an env that publishes none), --accuracy or --availability")
    ppr_options = {}
    if args.ppr is not None:
        if args.ppr not in PPR_SCHEDULES:
            hint, extra = suggestion(args.ppr, PPR_SCHEDULES)
            raise ConfigError(f"--ppr must be one of {', '.join(PPR_SCHEDULES)}, got "
                              f"{args.ppr!r}{extra}")
        ppr_options["schedule"] = args.ppr
    if args.psi is not None:
        ppr_options["psi"] = _probability("psi", args.psi)
    ppr = PPRConfig(**ppr_options)
    from .repl import INTERACTIVE_ONLY

    given = [option for name, option in INTERACTIVE_ONLY if getattr(args, name, None)]
    if given and not args.interactive:
        raise ConfigError(f"{', '.join(given)} only apply with --interactive (a person at the "
                          "rdr> prompt); add --interactive or drop them")
    if args.interactive and args.save_agent:
        raise ConfigError("--save-agent applies to training with a simulated user; drop it "
                          "or --interactive")
    if args.interactive:  # a person at the rdr> prompt is the user (see commands/repl.py)
        from .repl import run_interactive_training

        return run_interactive_training(args, spec=spec, ppr=ppr)
    if args.rules is not None and not os.path.isfile(args.rules):
        raise ConfigError(f"--rules: no such file {args.rules!r}")
    if args.log_states is not None:
        _positive("log-states", args.log_states)
        if not args.out or learner != "tabular":
            raise ConfigError("--log-states N writes DIR/states.jsonl: it needs --out DIR, and "
                              f"the tabular learner (not {learner} on {args.env})")
    recorder = None

    progress = args.progress if args.progress is not None else sys.stdout.isatty()
    try:
        if robot:  # the DQN (uql means the unassisted DQN here)
            from agents.dqn import RobotConfig, train_robot  # heavy: torch

            world = None if args.env == RobotConfig().env_id else RobotConfig(env_id=args.env)
            result = train_robot(spec, seed=args.seed, runs=runs, episodes=episodes, config=world,
                                 ppr=ppr, accuracy=accuracy,
                                 availability=availability, rules_path=args.rules,
                                 log_interactions=args.interaction_log, progress=progress,
                                 save_dir=args.save_agent)
        else:  # tabular, or the generic DQN (heavy: environments, scikit-learn, torch)
            from agents.factory import build_agent

            agent = build_agent(args.env, spec, seed=args.seed, runs=runs, ppr=ppr,
                                accuracy=accuracy, availability=availability,
                                rules_path=args.rules, log_interactions=args.interaction_log,
                                learner=learner,
                                save_dir=args.save_agent if learner != "tabular" else None)
            if args.log_states is not None:  # every N-th visited state (draws nothing)
                from agents.state_log import StateLogEnv

                agent.env = recorder = StateLogEnv(agent.env, args.log_states)
            try:
                result = agent.train(episodes, progress=progress)
            finally:
                agent.close()
    except KeyboardInterrupt as stop:
        partial = getattr(stop, "result", None)  # the episodes that finished before the stop
        if partial is not None and args.out:
            _write(args, spec, partial, episodes, runs, accuracy, availability, stopped=True,
                   recorder=recorder)
            print(f"stopped: wrote the finished episodes to {args.out}", file=sys.stderr)
        raise

    tail = max(1, episodes // 10)
    mean_steps = float(result.steps[:, -tail:].mean())
    mean_reward = float(result.rewards[:, -tail:].mean())
    interactions = int(result.interactions.sum())
    name = args.agent
    print(f"trained {name} on {args.env}: {counted(runs, 'run')} x {counted(episodes, 'episode')}, "
          f"{counted(result.total_steps, 'step')}; last {counted(tail, 'episode')}: "
          f"{mean_steps:.1f} steps, reward {mean_reward:.1f}; "
          f"{counted(interactions, 'interaction')}"
          + (f"; wrote {args.out}" if args.out else ""))
    if args.out:
        _write(args, spec, result, episodes, runs, accuracy, availability, stopped=False,
               recorder=recorder)
    if args.save_agent:
        _save_agent(args, spec, result, episodes, learner)
    return 0


def _save_agent(args, spec, result, episodes: int, learner: str) -> None:
    """The trained agent into ``args.save_agent`` (:mod:`agents.saving`); a DQN's checkpoints
    were written as its runs finished."""
    from agents.saving import save_description, save_q_tables

    kind = "q-table" if learner == "tabular" else "dqn"
    if kind == "q-table":
        save_q_tables(args.save_agent, result.q, result.runs)
    schema = None
    if args.rules and _declares_features(args.env):  # the file names the env's features
        from .. import load

        schema = load(args.rules, env=args.env).schema
    save_description(args.save_agent, kind=kind, env=args.env, agent=args.agent,
                     spec={"kind": spec.kind, "user": spec.user, "advice": spec.advice},
                     seed=args.seed, runs=result.runs, episodes=episodes,
                     config=result.info["config"], schema=schema)
    print(f"saved the agent to {args.save_agent}")


def write_training_outputs(out, result, config: dict) -> None:
    """``episodes.csv``, ``interactions.jsonl``, ``silences.jsonl`` and ``config.json``
    (``config``) of a training ``result`` into the folder ``out``, each written atomically
    (``train`` and ``train --interactive`` alike)."""
    from ..store import atomic_write_text

    os.makedirs(out, exist_ok=True)
    result.write_csv(os.path.join(out, "episodes.csv"))
    result.write_jsonl(os.path.join(out, "interactions.jsonl"))
    result.write_silences_jsonl(os.path.join(out, "silences.jsonl"))
    atomic_write_text(os.path.join(out, "config.json"),
                      json.dumps(config, indent=2, sort_keys=True, default=str) + "\n")


def _write(args, spec, result, episodes: int, runs: int, accuracy, availability, *,
           stopped: bool, recorder=None) -> None:
    """The outputs of a training into ``args.out`` (after a stop, the episodes that
    finished); ``recorder``: the :class:`agents.state_log.StateLogEnv` of ``--log-states``."""
    config = {
        "env": args.env, "agent": args.agent,
        "spec": {"kind": spec.kind, "user": spec.user, "advice": spec.advice},
        "episodes": episodes, "runs": runs, "seed": args.seed, "rules": args.rules,
        "accuracy": accuracy, "availability": availability,
        "q_learning": result.info["config"], "ppr": result.info["ppr"],
    }
    if stopped:
        config["stopped"] = True
        config["episodes_done"] = [int(n) for n in result.episodes_done]
    if recorder is not None:
        config["log_states"] = recorder.every
    write_training_outputs(args.out, result, config)
    if recorder is not None:
        from agents.state_log import write_state_log

        write_state_log(os.path.join(args.out, "states.jsonl"), recorder, result.episodes_done)
