"""``rdr-advice repl`` and ``rdr-advice train --interactive``: the interactive trainer's commands.

``rdr-advice repl``: edit a rule file at the interactive trainer's prompt, without training.

``rdr-advice repl --rules FILE [--env ID] [--state NAME=VALUE ...] [--seed S]`` opens the REPL
(:mod:`rdr_advice.repl`) on the rule file (created, bound to ``--env``, when it does not exist).
The current case -- the state rules are written for -- is the ``--state`` given, else a reset
state of the environment (``--seed``), else none until ``state NAME=VALUE ...`` sets one; the
``reset [SEED]`` command takes another reset state. Every accepted change is saved at once (see
:mod:`rdr_advice.session`).

``rdr-advice train --env ID --agent rule|broad --interactive --rules FILE [pause flags]``:
the train command hands over to :func:`run_interactive_training`, which trains one run of the
agent with a person at the REPL as its user (:class:`~rdr_advice.users.human.HumanUser`); the
pause flags are added by :func:`add_interactive_arguments`.
"""

from __future__ import annotations

import argparse

from ..wording import counted

__all__ = ["add_parser", "run", "add_session_arguments", "add_interactive_arguments",
           "pause_config", "run_interactive_training"]


def add_session_arguments(parser: argparse.ArgumentParser) -> None:
    """The options ``repl`` and ``train --interactive`` share: ``--history``, ``--author``."""
    parser.add_argument("--history", metavar="FILE",
                        help="command history file (default: $RDR_ADVICE_HISTORY, else "
                        "~/.local/state/rdr-advice/history); 'none' keeps it in memory")
    parser.add_argument("--author", metavar="NAME",
                        help="who makes the changes (the new rules' provenance; default $USER)")
    from .webview import add_web_arguments  # --web [PORT]: the live web view

    add_web_arguments(parser)


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "repl", help="edit a rule file at the interactive prompt (no training)",
        description="Edit a rule file at the rdr> prompt: write rules for a state, checked "
        "against the cornerstone cases; every accepted change is saved at once, with a journal "
        "beside the file (FILE.journal).")
    parser.add_argument("--rules", required=True, metavar="FILE",
                        help="the rule file (created, bound to --env, when missing)")
    parser.add_argument("--env", metavar="ID", help="environment id (its features and actions, "
                        "and its reset states)")
    parser.add_argument("--state", action="append", default=[], metavar="NAME=VALUE",
                        help="a feature value of the current state (repeat for each feature)")
    parser.add_argument("--seed", type=int, default=None,
                        help="seed of the environment's reset state used as the current state")
    parser.add_argument("--frames", metavar="DIR",
                        help="folder for the PNGs the frame command writes (default FILE.frames)")
    add_session_arguments(parser)
    parser.set_defaults(handler=run)


def history_argument(value: str | None):
    """``--history``: a path, ``none`` (in memory), or the default path."""
    if value is not None and value.lower() == "none":
        return None
    if value is not None:
        return value
    from ..repl import default_history_path

    return default_history_path()


def run(args: argparse.Namespace) -> int:
    from ..repl import Repl
    from ..session import PauseInfo, Session, SessionConfig
    from .rules import parse_state

    session = Session.open(args.rules, env=args.env,
                           config=SessionConfig(author=args.author))
    env_id = args.env or session.kb.env
    reset_case = _reset_source(env_id, session.kb.schema) if env_id else None
    session.reset_case = reset_case
    if env_id:  # `frame`: the world's drawing of a state from its features, where it has one
        session.frame_writer = _frame_writer(env_id, args.frames or str(args.rules) + ".frames")
    if args.state:
        session.set_case(parse_state(args.state, session.kb.schema), PauseInfo(reason="given with --state"))
    elif reset_case is not None:
        session.set_case(reset_case(args.seed),
                         PauseInfo(reason="reset state" + (f", seed {args.seed}"
                                                           if args.seed is not None else "")))
    from .webview import WebOptions, case_frame_source, open_web, web_config

    web = web_config(args)
    repl = Repl(session, history=history_argument(args.history))
    kb = session.kb
    banner = [f"{args.rules}: {counted(len(kb.rules), 'rule')}, "
              f"{counted(len(kb.cornerstones()), 'cornerstone case')}; "
              f"features {', '.join(kb.schema.names)}; actions {', '.join(kb.schema.actions)}",
              "type help for the commands; every accepted change is saved at once"]
    if session.case is not None:
        banner.append(session.execute("show").text)
    else:
        banner.append("no current state yet: set one with `state NAME=VALUE ...`")
    server = None
    if web is not None:  # the page's lines reach the session through the prompt loop
        repl.inbox, server = open_web(web, session,
                                      WebOptions(frame_of_case=case_frame_source(env_id)))
    try:
        repl.run(banner="\n".join(banner))
    finally:
        if server is not None:
            server.stop()
    return 0


def _reset_source(env_id: str, schema=None):
    """A function ``seed -> case``: the features of a reset state of ``env_id`` (an env that
    carries no schema is named by ``schema``, the rule file's, or its profile's)."""
    import gymnasium

    from ..environments import own_schema
    from ..profiles import profile_for

    profile = profile_for(env_id)  # registers the project's gymnasium ids; unknown ids: an error
    holder: dict = {}

    def reset(seed: int | None):
        if "env" not in holder:
            env = gymnasium.make(env_id)
            if own_schema(env_id) is None:
                from ..wrappers import wrap_for

                env = wrap_for(schema if schema is not None else profile.feature_schema(), env)
            holder["env"] = env
        _, info = holder["env"].reset(seed=seed)
        features = info.get("features")
        if features is None:
            from ..errors import ConfigError

            raise ConfigError(f"environment {env_id!r} gives no info['features'] on reset")
        return {k: (v.item() if hasattr(v, "item") else v) for k, v in features.items()}

    return reset


# -- train --interactive ---------------------------------------------------------------------
def add_interactive_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--interactive`` and the pause flags to the ``train`` command's parser."""
    group = parser.add_argument_group(
        "interactive training", "with --interactive a person at the rdr> prompt is the agent's "
        "user (agents rule and broad); --rules FILE is the rule file the person edits")
    group.add_argument("--interactive", action="store_true",
                       help="train with a person at the rdr> prompt as the user")
    group.add_argument("--pause", choices=("first-uncovered", "uncovered", "never"),
                       default=None,
                       help="pause at the first state of each episode that no rule covers "
                       "(default), at every uncovered state, or never (Ctrl-C still pauses)")
    group.add_argument("--pause-every-steps", type=int, default=0, metavar="N",
                       help="also pause every N steps")
    group.add_argument("--pause-every-episodes", type=int, default=0, metavar="N",
                       help="also pause at the start of every N-th episode")
    group.add_argument("--pause-on-collision", action="store_true",
                       help="also pause after a collision")
    group.add_argument("--no-pause-at-start", action="store_true",
                       help="do not pause before the first step")
    group.add_argument("--frames", metavar="DIR",
                       help="draw a PNG frame of the state at every pause, and with "
                       "--pause-on-collision a strip of the last frames before a collision, into "
                       "DIR (default FILE.frames; the image environment draws them always)")
    add_session_arguments(group)


#: the flags that only ``--interactive`` reads, as (attribute, option)
INTERACTIVE_ONLY = (("pause", "--pause"), ("pause_every_steps", "--pause-every-steps"),
                    ("pause_every_episodes", "--pause-every-episodes"),
                    ("pause_on_collision", "--pause-on-collision"),
                    ("no_pause_at_start", "--no-pause-at-start"), ("frames", "--frames"),
                    ("web", "--web"), ("web_host", "--web-host"),
                    ("web_expose_trainer", "--web-expose-trainer"))


def pause_config(args: argparse.Namespace):
    """The :class:`~rdr_advice.users.human.PauseConfig` the flags ask for."""
    from ..errors import ConfigError
    from ..users.human import PauseConfig

    for name in ("pause_every_steps", "pause_every_episodes"):
        value = getattr(args, name, 0) or 0
        if value < 0:
            raise ConfigError(f"--{name.replace('_', '-')} must be >= 0, got {value}")
    pause = args.pause or "first-uncovered"
    never = pause == "never"
    return PauseConfig(start=not never and not args.no_pause_at_start,
                       first_uncovered=pause == "first-uncovered",
                       every_uncovered=pause == "uncovered",
                       every_steps=args.pause_every_steps or 0,
                       every_episodes=args.pause_every_episodes or 0,
                       on_collision=bool(args.pause_on_collision))


def run_interactive_training(args: argparse.Namespace, *, spec=None, ppr=None) -> int:
    """``train --interactive``: one run of an agent, a person at the REPL as its user.

    Reads ``args.env``, ``args.agent`` (or ``spec``, the resolved agent), ``args.rules``,
    ``args.episodes``, ``args.seed``, ``args.runs`` (must be 1), the pause flags and, when
    present, ``args.out`` (``episodes.csv``, ``interactions.jsonl`` and ``config.json``, as
    ``train`` writes them). ``ppr`` is the reuse schedule (default: the agents' own).

    Rules reach agents that keep them (``rule``, ``broad``); the other assisted agents (and the
    domestic robot's DQN, ``non-persistent`` or ``bpa``) take one-off advice (``advise
    ACTION``) only. On a generic DQN learner (``dqn-mlp``/``dqn-cnn``: the env's profile or
    ``args.learner``) it trains the ``rule`` agent (your rules) and ``non-persistent``. On the robot each pause saves the rendered frame as a PNG, and with
    ``--frames DIR`` every world's pauses do (the tabular envs are made with
    ``render_mode="rgb_array"``, which draws only when asked); ``frame`` draws one at any pause.
    Each pause sums up the episodes since the last one (the agents report their ends to the
    user). ``quit`` at the
    prompt stops training (exit 0; the rule file holds every accepted change, and with
    ``--out`` the episodes that finished are written as after a whole run).
    """
    import sys

    from ..agent_names import resolve_agent
    from ..errors import ConfigError
    from ..session import Session, SessionConfig
    from ..users.human import EarlyEpisodeEnd, FeatureCollision, HumanUser, TrainingStopped

    rules = getattr(args, "rules", None)
    if not rules:
        raise ConfigError("--interactive needs --rules FILE: the rule file you edit (created "
                          "when missing)")
    if getattr(args, "runs", 1) != 1:
        raise ConfigError(f"--interactive trains one run (a person advises one agent); got "
                          f"--runs {args.runs}")
    if spec is None:
        spec = resolve_agent(args.agent, getattr(args, "user", None), "informative")
    if not spec.assisted or spec.advice != "informative":
        raise ConfigError(f"--interactive needs an agent that takes informative advice (rule, "
                          f"broad, ...), not {args.agent!r}")
    env_id = args.env
    from .webview import WebOptions, case_frame_source, open_web, web_config

    web = web_config(args)
    session = Session.open(rules, env=env_id, config=SessionConfig(author=args.author,
                                                                   via="train"))
    pauses = pause_config(args)
    history = history_argument(args.history)
    from ..profiles import DQN_LEARNERS, EARLY_END, LEARNERS, profile_for

    profile = profile_for(env_id)
    learner = getattr(args, "learner", None) or profile.learner
    if learner in LEARNERS:
        from agents.factory import check_learner

        check_learner(env_id, learner, chosen=getattr(args, "learner", None) is not None)
    collision = FeatureCollision.for_schema(session.kb.schema)
    if profile.learner == "robot-dqn":
        from agents.dqn import DQNAgent, RobotConfig, build_robot_agent, make_robot_env

        config = RobotConfig(ppr=ppr) if ppr is not None else RobotConfig()
        if env_id != config.env_id:
            from dataclasses import replace

            config = replace(config, env_id=env_id)
        env = make_robot_env(config, render_mode="rgb_array")
        built = build_robot_agent(spec, seed=args.seed, config=config, env=env)
        human = HumanUser(session, model=built.advice_model, pauses=pauses, history=history,
                          frame=lambda query: env.render(), frames_dir=args.frames,
                          case_frame=_case_frame(env_id),
                          collision=collision)
        agent = DQNAgent(env, seed=args.seed, config=config.dqn,
                         advice_model=built.advice_model, user=human, ppr=config.ppr,
                         image_downsample=config.image_downsample, log_interactions=True)
    elif learner in DQN_LEARNERS:  # the generic DQN (agents.generic_dqn): rule, non-persistent
        agent, env, human = _interactive_dqn(args, spec, ppr, learner, session, pauses, history,
                                             collision)
    else:
        from agents.factory import build_tabular_agent
        from agents.tabular import TabularAgent

        from ..environments import own_schema

        named_by = rules if own_schema(env_id) is None else None  # the file names its features
        built = build_tabular_agent(env_id, spec, seed=args.seed, runs=1, ppr=ppr,
                                    rules_path=named_by,
                                    render_mode="rgb_array")  # frames: drawn only when asked
        env = built.env
        if collision is None and profile.collision == EARLY_END:
            limit = built.config.max_episode_steps or _episode_limit(env_id)
            collision = EarlyEpisodeEnd(limit)  # the car's episodes end on a collision
        human = HumanUser(session, model=built.advice_model, pauses=pauses, history=history,
                          frame=lambda query: env.frame(0), frames_dir=args.frames,
                          pause_frames=args.frames is not None, case_frame=_case_frame(env_id),
                          q_values=lambda query: _q_values(agent, query), collision=collision)
        agent = TabularAgent(env, seed=args.seed, config=built.config, runs=built.runs,
                             advice_model=built.advice_model, user=human, ppr=built.ppr.config,
                             advice_type="informative", log_interactions=True)
    server = None
    if web is not None:  # the live web view: lines from the page go through the prompt loop
        exchange, server = open_web(web, session, WebOptions(
            frame_of_case=case_frame_source(env_id), frame_of_query=human.frame,
            reward_per_step=getattr(env, "constant_reward", None),
            pause_request=human.request_pause))
        human.repl.inbox = exchange
        human.watchers.append(exchange.watch)
    try:
        human.start()  # Ctrl-C pauses from here on
        print(f"training {args.agent} on {env_id} for {counted(args.episodes, 'episode')} with "
              f"you as its user; rules in {rules}. Ctrl-C pauses; at the prompt, help lists the "
              "commands.")
        sys.stdout.flush()
        result = agent.train(args.episodes)
    except TrainingStopped as stop:
        where = (f" at episode {stop.episode}, step {stop.step}"
                 if stop.episode is not None else "")
        print(f"training stopped by the trainer{where}")
        result = getattr(stop, "result", None)  # the episodes that finished before the stop
        if result is not None:
            _report_training(args, spec, env_id, rules, result, human, stopped=True)
        _print_summary(session)
        return 0
    finally:
        human.close()
        env.close()
        if server is not None:
            server.stop()
    _report_training(args, spec, env_id, rules, result, human, stopped=False)
    _print_summary(session)
    return 0


def _interactive_dqn(args, spec, ppr, learner: str, session, pauses, history, collision):
    """``(agent, env, human)`` for ``train --interactive`` with a generic DQN learner
    (``dqn-mlp``/``dqn-cnn``, :mod:`agents.generic_dqn`): one run on the env named by the rule
    file (or its profile), the person as the user; the ``rule`` agent follows the rules the
    person writes, ``non-persistent`` takes one-off advice. Frames come from the env's
    ``rgb_array`` rendering where it has one."""
    from agents.dqn import DQNAgent
    from agents.factory import observation_kind
    from agents.generic_dqn import env_schema, generic_dqn_config, make_generic_env

    from ..advice import INFORMATIVE, NoAdvice, RuleAdvice
    from ..errors import ConfigError
    from ..profiles import EARLY_END, profile_for
    from ..users.human import EarlyEpisodeEnd, HumanUser
    from ..wrappers import schema_of

    env_id = args.env
    if spec.kind not in ("rule", "non-persistent"):
        raise ConfigError(f"train --interactive with the {learner} learner trains the rule and "
                          f"non-persistent agents, not {args.agent!r}")
    kind, shape = observation_kind(env_id)
    config = generic_dqn_config(env_id, learner, shape=shape)
    schema = env_schema(env_id, args.rules, named=True, images=kind == "image",
                        kind=spec.kind)

    def make(render_mode=None):
        return make_generic_env(env_id, schema, max_episode_steps=config.max_episode_steps,
                                render_mode=render_mode)

    renders = "rgb_array" in _render_modes(env_id)
    env = make("rgb_array" if renders else None)
    try:
        model = (RuleAdvice(1, schema_of(env)) if spec.kind == "rule"  # keeps the rules
                 else NoAdvice(1, int(env.action_space.n), INFORMATIVE))  # one-off advice only
        if collision is None and profile_for(env_id).collision == EARLY_END:
            collision = EarlyEpisodeEnd(config.max_episode_steps or _episode_limit(env_id))
        human = HumanUser(session, model=model, pauses=pauses, history=history,
                          frame=(lambda query: env.render()) if renders else None,
                          frames_dir=args.frames, pause_frames=args.frames is not None,
                          case_frame=_case_frame(env_id), collision=collision)
        agent = DQNAgent(env, seed=args.seed, config=config, advice_model=model, user=human,
                         ppr=ppr, log_interactions=True, greedy_env=make)
    except BaseException:
        env.close()
        raise
    return agent, env, human


def _render_modes(env_id: str) -> tuple[str, ...]:
    """The render modes gymnasium's registry gives ``env_id``'s class (its ``metadata``)."""
    import gymnasium

    env = gymnasium.make(env_id)
    try:
        return tuple(env.metadata.get("render_modes", ()))
    finally:
        env.close()


def _print_summary(session) -> None:
    """The session's closing line, unless the prompt showed it already (at ``quit``)."""
    summary = session.closing_summary()
    if summary:
        print(summary)


def _report_training(args, spec, env_id, rules, result, human, *, stopped: bool) -> None:
    """Print what was trained and, with ``--out``, write its per-episode results (the episodes
    that finished, when the trainer stopped early)."""
    from .train import write_training_outputs

    done = int(result.episodes_done[0]) if result.episodes_done is not None else result.steps.shape[1]
    steps = ", ".join(str(int(n)) for n in result.steps[0][:done])
    print(f"{'finished' if stopped else 'trained'} {args.agent} on {env_id}: "
          f"{counted(done, 'episode')}{' of ' + steps + ' steps' if done else ''}; "
          f"{counted(int(result.interactions[0][:done].sum()), 'interaction')} in "
          f"{counted(human.pauses_taken, 'pause')}")
    out = getattr(args, "out", None)
    if not out:
        return
    config = {"env": env_id, "agent": args.agent, "interactive": True, "rules": rules,
              "spec": {"kind": spec.kind, "user": "person", "advice": spec.advice},
              "episodes": args.episodes, "episodes_done": done, "stopped": stopped,
              "runs": 1, "seed": args.seed,
              "q_learning": result.info.get("config"), "ppr": result.info.get("ppr")}
    write_training_outputs(out, result, config)
    print(f"wrote {out}")


def _episode_limit(env_id: str) -> int:
    from ..profiles import profile_for

    return int(profile_for(env_id).max_episode_steps or 10**9)


def _case_frame(env_id: str):
    """A function ``case -> frame``: the world's drawing of a state from its features
    (its profile's :meth:`~rdr_advice.profiles.EnvProfile.draw`; a ``ConfigError`` says why a
    world has none)."""
    def draw(case):
        from ..profiles import profile_for

        return profile_for(env_id).draw(case)

    return draw


def _frame_writer(env_id: str, folder: str):
    """``frame`` when editing: a function ``case -> path`` that writes the state's frame (drawn
    from its features) into ``folder`` as ``state-HASH.png``."""
    from pathlib import Path

    from ..users.human import case_frame_name, write_png

    draw = _case_frame(env_id)

    def write(case) -> str:
        image = draw(case)
        Path(folder).mkdir(parents=True, exist_ok=True)
        path = Path(folder) / case_frame_name(case)
        write_png(path, image)
        return str(path)

    return write


def _q_values(agent, query):
    """The tabular agent's Q-values of the query's state (its Q-table row), or ``None``."""
    key = query.states.key
    return None if key is None else agent.q[0, int(key[0])]
