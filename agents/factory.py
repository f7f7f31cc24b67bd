"""Build an agent from an :class:`~rdr_advice.agent_names.AgentSpec`.

:func:`build_agent` is the one entry point for any environment: it picks the learner of the
env's profile (:attr:`~rdr_advice.profiles.EnvProfile.learner`, or ``learner=``), checks that it
fits the observation (:func:`check_learner`) and returns an :class:`~agents.protocol.Agent`:

===========  ==============================================================================
learner      what is built
===========  ==============================================================================
tabular      :func:`build_tabular_agent`: batched Q-learning over bins (below)
dqn-mlp      :func:`agents.generic_dqn.build_generic_dqn`: a DQN per run on the named features
             (an MLP), the runs trained one after the other
dqn-cnn      the same with a CNN on the images (uql only, unless the env names its features)
===========  ==============================================================================

A world's own learner (the robot's ``"robot-dqn"``) is built by the world's builder
(:func:`agents.dqn.train_robot`), not here.

:func:`build_tabular_agent` wires the pieces the way the papers ran them:

=================  =====================  ==========================================  =======
kind               advice model           user                                        PPR
=================  =====================  ==========================================  =======
uql                none                   none                                        --
non-persistent     :class:`NoAdvice`      state-based                                 --
persistent         :class:`StateTable`    state-based (never advises a covered state) psi 0.8
no-ppr             :class:`StateTable`    state-based                                 off
rule               :class:`RuleAdvice`    rule-based (hands over its rules)           psi 0.8
bpa                k-means clusters       state-based                                 psi 0.8
broad              rules, then clusters   rules where it has them, else states        psi 0.8
=================  =====================  ==========================================  =======

The state-based user is the environment's oracle behind the preset's profile, or the knowledge
of a level (or of ``rules_path``) limited to where it concludes, with optimistic accuracy and
availability unless ``accuracy`` / ``availability`` override them. The rule-based user holds the
level's knowledge base (default: the environment's full knowledge, ``full`` or ``avoid``).

k-means (``ClusterConfig``) is fitted per run on the trainer's states: ``trainer_steps`` states
visited when the oracle drives the run's own environment (with ``trainer_epsilon`` random
actions for variety), drawn from the run's ``"trainer"`` streams and fitted with the run's
``"clusters"`` seed, so clustering keeps runs independent of the batch size.
``ClusterConfig(online=True)`` uses the online clusters instead (no fitting).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from rdr_advice.advice import (EVALUATIVE, BroadAdvice, KMeansAdvice, OnlineClusterAdvice,
                               RuleAdvice, StateEncoder, States, StateTable)
from rdr_advice.agent_names import PRESET_NAMES, AgentSpec
from rdr_advice.errors import ConfigError, suggestion
from rdr_advice.ppr import PPRConfig
from rdr_advice.users import (KnowledgeOracle, RulesThenStates, RuleUser, StateUser, UserProfile,
                              levels_for_env, load_knowledge, oracle_for_env, preset)

from .batch_env import make_batch_env
from .streams import RunStreams, run_ids, run_int_seed
from .tabular import QLearningConfig, TabularAgent, paper_config

__all__ = ["ClusterConfig", "cluster_config", "build_tabular_agent", "build_user",
           "trainer_states", "default_knowledge", "build_agent", "observation_kind",
           "check_learner"]


@dataclass(frozen=True)
class ClusterConfig:
    """Parameters of the cluster models of the bpa and broad agents."""

    n_clusters: int = 24
    """k of k-means."""
    n_init: int = 10
    """k-means restarts ([SEN] used scikit-learn's 10)."""
    trainer_steps: int = 2000
    """States per run in the trainer's sample that k-means is fitted on."""
    trainer_epsilon: float = 0.1
    """Share of random actions while the trainer drives (so the sample is not one trajectory)."""
    online: bool = False
    """Use the online clusters (no fitting) instead of k-means."""
    radius: float = 0.1
    """Online clusters: coverage radius in [0, 1]-scaled feature units."""
    max_clusters: int = 64
    """Online clusters: at most this many per run."""

    def __post_init__(self) -> None:
        for name in ("n_clusters", "n_init", "trainer_steps", "max_clusters"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"cluster {name} must be a positive int, got {value!r}")
        if not 0.0 <= self.trainer_epsilon <= 1.0:
            raise ConfigError(f"trainer_epsilon must lie in [0, 1], got {self.trainer_epsilon}")
        if not self.radius > 0:
            raise ConfigError(f"radius must be positive, got {self.radius}")


def cluster_config(env_id: str) -> ClusterConfig:
    """The :class:`ClusterConfig` of an environment id's profile (its ``cluster_config``;
    the defaults where it gives none)."""
    from rdr_advice.profiles import profile_for

    try:
        return ClusterConfig(**profile_for(env_id).cluster_config)
    except TypeError as err:
        raise ConfigError(f"the profile of {env_id!r} gives a cluster_config that ClusterConfig "
                          f"does not take: {err}") from None


def default_knowledge(env_id: str) -> str:
    """The full knowledge level of an environment (``full`` or ``avoid``)."""
    levels = levels_for_env(env_id)
    if not levels:
        raise ConfigError(f"no knowledge levels for {env_id!r}: give the users' knowledge "
                          "as a rule file (--rules FILE, rules_path=)")
    return levels[0]


def _profile(spec: AgentSpec, accuracy: float | None, availability: float | None) -> UserProfile:
    level = spec.user if spec.user in PRESET_NAMES else "optimistic"
    base = preset(level, spec.advice)
    return UserProfile(accuracy=base.accuracy if accuracy is None else accuracy,
                       availability=base.availability if availability is None else availability)


def _knowledge(env_id: str, spec: AgentSpec, rules_path):
    from rdr_advice import load

    if rules_path is not None:
        kb = load(rules_path, env=env_id)
        return kb
    level = spec.knowledge or default_knowledge(env_id)
    return load_knowledge(level, env_id)


def build_user(env_id: str, spec: AgentSpec, *, actions: Sequence[str],
               accuracy: float | None = None, availability: float | None = None,
               rules_path=None):
    """The simulated user of an agent spec (``None`` for uql); see the module docstring."""
    if not spec.assisted:
        return None
    profile = _profile(spec, accuracy, availability)
    if spec.kind in ("rule", "broad"):
        kb = _knowledge(env_id, spec, rules_path)
        rule_user = RuleUser(kb, profile)
        if spec.kind == "rule":
            return rule_user
        from rdr_advice.profiles import profile_for

        if profile_for(env_id).oracle is None:
            raise ConfigError(f"the broad agent's state-based half needs the env's oracle (a "
                              f"profile with one); {env_id} has none, so its rules are all the "
                              "trainer knows: use the rule agent (or bpa, whose clusters take "
                              "the rule file's knowledge)")
        return RulesThenStates(rule_user, StateUser(oracle_for_env(env_id, tuple(actions)),
                                                    profile, spec.advice))
    if spec.knowledge is not None or rules_path is not None:
        oracle = KnowledgeOracle(_knowledge(env_id, spec, rules_path))
    else:
        oracle = oracle_for_env(env_id, tuple(actions))
    return StateUser(oracle, profile, spec.advice)


def trainer_states(env_id: str, runs: Sequence[int], seed: int, *, steps: int,
                   epsilon: float = 0.1, max_episode_steps: int | None = None,
                   schema=None, oracle=None) -> list[np.ndarray]:
    """Per run, ``steps`` normalised state vectors visited while the oracle drives (with
    ``epsilon`` random actions) the run's own trainer environment. ``oracle``: the env's
    (default) or another, such as a rule file's :class:`KnowledgeOracle`; ``schema``: the
    features of an env that publishes none (a rule file's)."""
    env = make_batch_env(env_id, runs, seed, max_episode_steps=max_episode_steps,
                         purpose="trainer", schema=schema)
    try:
        encoder = StateEncoder(env.schema)
        if oracle is None:
            oracle = oracle_for_env(env_id, env.schema.actions)
        n_actions = len(env.schema.actions)
        streams = RunStreams(seed, 2, runs=runs, purpose="trainer")
        raw = env.reset()
        out = np.empty((len(runs), steps, len(env.schema.features)))
        for t in range(steps):
            out[:, t] = raw
            u = streams.next()
            advised = oracle.actions(States.from_raw(raw, encoder))
            action = np.where((u[:, 0] < epsilon) | (advised < 0),
                              (u[:, 1] * n_actions).astype(np.int64), advised)
            raw, _, terminated, truncated = env.step(action)
            done = terminated | truncated
            if done.any():
                raw = env.restart(done)
            raw = raw.copy()
        return [encoder.normalize(out[i]) for i in range(len(runs))]
    finally:
        env.close()


def _declared_schema(env_id: str, rules_path):
    """The features a rule file declares for an env that publishes none (``env "CartPole-v1"``
    plus a ``features`` block), or ``None``: the batch env then names its features with them."""
    if rules_path is None:
        return None
    from rdr_advice import load
    from rdr_advice.environments import published_schema

    if published_schema(env_id) is not None:
        return None
    return load(rules_path, env=env_id).schema


def build_tabular_agent(env_id: str, spec: AgentSpec, *, seed: int,
                        runs: Sequence[int] | int = 1, config: QLearningConfig | None = None,
                        ppr: PPRConfig | None = None, clusters: ClusterConfig | None = None,
                        accuracy: float | None = None, availability: float | None = None,
                        rules_path=None, log_interactions: bool = False,
                        render_mode: str | None = None) -> TabularAgent:
    """A :class:`TabularAgent` for ``spec`` on ``env_id`` with the paper's parameters (unless
    ``config``/``ppr``/``clusters`` say otherwise); ``runs`` is R or the list of run ids.
    ``render_mode="rgb_array"``: the agent's ``env.frame(run)`` draws the current state."""
    if not isinstance(spec, AgentSpec):
        raise ConfigError(f"spec must be an AgentSpec, got {type(spec).__name__}")
    runs = run_ids(runs)
    config = config if config is not None else paper_config(env_id)
    if spec.knowledge is not None and spec.knowledge not in levels_for_env(env_id):
        valid = ", ".join(levels_for_env(env_id)) or "none"
        raise ConfigError(f"knowledge level {spec.knowledge!r} is not defined for {env_id} "
                          f"(levels: {valid})")
    schema = declared = _declared_schema(env_id, rules_path)
    env = make_batch_env(env_id, runs, seed, max_episode_steps=config.max_episode_steps,
                         render_mode=render_mode, schema=schema)
    try:
        schema = env.schema
        advice = spec.advice or "informative"
        n_actions = len(schema.actions)
        user = build_user(env_id, spec, actions=schema.actions, accuracy=accuracy,
                          availability=availability, rules_path=rules_path)
        if ppr is None:
            ppr = PPRConfig()
        if spec.kind == "no-ppr":
            ppr = replace(ppr, schedule="off")
        model = None
        R = len(runs)
        if spec.kind in ("persistent", "no-ppr"):
            disc = StateEncoder(schema).discretizer(config.bins)
            model = StateTable(R, disc.n_states, n_actions, advice, discretizer=disc)
        elif spec.kind == "rule":
            model = RuleAdvice(R, schema)
        elif spec.kind in ("bpa", "broad"):
            cfg = clusters if clusters is not None else cluster_config(env_id)
            if cfg.online:
                cluster_model = OnlineClusterAdvice(R, n_actions, advice, radius=cfg.radius,
                                                    max_clusters=cfg.max_clusters)
            else:
                cluster_model = KMeansAdvice(R, cfg.n_clusters, n_actions, advice,
                                             n_init=cfg.n_init)
                sample = trainer_states(env_id, runs, seed, steps=cfg.trainer_steps,
                                        epsilon=cfg.trainer_epsilon,
                                        max_episode_steps=config.max_episode_steps,
                                        schema=declared, oracle=getattr(user, "oracle", None))
                cluster_model.fit(sample, [run_int_seed(seed, r, "clusters") for r in runs])
            model = cluster_model if spec.kind == "bpa" else BroadAdvice(RuleAdvice(R, schema),
                                                                          cluster_model)
        if advice == EVALUATIVE and spec.kind in ("rule", "broad"):
            raise ConfigError(f"the {spec.kind} agent takes informative advice only")
        def greedy_env(ids):
            return make_batch_env(env_id, ids, seed, max_episode_steps=config.max_episode_steps,
                                  purpose="greedy", schema=schema)

        return TabularAgent(env, seed=seed, config=config, runs=runs, advice_model=model,
                            user=user, ppr=ppr, advice_type=advice,
                            log_interactions=log_interactions, greedy_env=greedy_env)
    except BaseException:
        env.close()
        raise


def observation_kind(env_id: str) -> tuple[str, tuple[int, ...]]:
    """``("image", shape)`` for an ``(h, w, c)`` observation of ``env_id``, ``("vector",
    shape)`` for a 1-D ``Box`` or a ``Discrete`` one (shape ``(1,)``), ``("other", shape)``
    otherwise; reads the spaces of one ``gymnasium.make(env_id)``
    (:func:`rdr_advice.environments.spaces`, made once per id)."""
    import gymnasium

    from rdr_advice.environments import spaces
    from rdr_advice.profiles import profile_for

    found = spaces(env_id)
    if found is None:  # not a gymnasium id: the same errors as before, raised here
        profile_for(env_id)  # ProfileError naming the registered ids
        gymnasium.make(env_id)  # gymnasium's own (a registered profile of no gymnasium id)
    space = found[0]
    if isinstance(space, gymnasium.spaces.Discrete):
        return "vector", (1,)
    shape = tuple(int(d) for d in (getattr(space, "shape", None) or ()))
    if isinstance(space, gymnasium.spaces.Box) and len(shape) in (1, 3):
        return ("vector" if len(shape) == 1 else "image"), shape
    return "other", shape


def check_learner(env_id: str, learner: str, *, chosen: bool = False) -> None:
    """Refuse (:class:`ConfigError`) a generic ``learner`` that does not fit ``env_id``'s
    observation: tabular Q-learning and ``dqn-mlp`` take vectors, ``dqn-cnn`` images; a learner
    ``chosen`` over the profile's (``learner=``, ``--learner``) tabular takes at most
    :data:`~rdr_advice.profiles.TABULAR_MAX_DIMS` dims (bins over more would not fit in
    memory)."""
    from rdr_advice.profiles import LEARNERS, TABULAR_MAX_DIMS

    if learner not in LEARNERS:
        hint, extra = suggestion(str(learner), LEARNERS)
        raise ConfigError(f"unknown learner {learner!r} (learners: {', '.join(LEARNERS)})"
                          f"{extra}")
    kind, shape = observation_kind(env_id)
    fits = {"image": "dqn-cnn", "vector": "dqn-mlp"}.get(kind)
    if kind == "other":
        raise ConfigError(f"{env_id}: its observations of shape {shape} are neither a vector "
                          "nor an image; flatten them (gymnasium.wrappers.FlattenObservation)")
    if learner == "dqn-cnn" and kind != "image":
        raise ConfigError(f"learner dqn-cnn takes images; {env_id}'s observations are vectors "
                          f"of shape {shape}: use dqn-mlp or tabular")
    if learner in ("tabular", "dqn-mlp") and kind == "image":
        what = "tabular Q-learning over bins" if learner == "tabular" else "learner dqn-mlp"
        raise ConfigError(f"{what} takes a vector of features; {env_id}'s observations are "
                          f"images of shape {shape}: use {fits}")
    if learner == "tabular" and chosen and shape[0] > TABULAR_MAX_DIMS:
        raise ConfigError(f"tabular Q-learning over bins takes at most {TABULAR_MAX_DIMS} "
                          f"dims (a table of bins ** dims cells); {env_id}'s observations have "
                          f"{shape[0]}: use {fits}")


def build_agent(env_id: str, spec: AgentSpec, *, seed: int, runs: Sequence[int] | int = 1,
                ppr: PPRConfig | None = None, rules_path=None, accuracy: float | None = None,
                availability: float | None = None, log_interactions: bool = False,
                learner: str | None = None, config=None, save_dir=None):
    """An :class:`~agents.protocol.Agent` of ``spec`` on ``env_id`` (see the module
    docstring): ``train(episodes, *, progress=False, greedy_every=None) -> TrainingResult``
    and ``close()``.

    ``learner``: ``"tabular"``, ``"dqn-mlp"`` or ``"dqn-cnn"`` instead of the profile's
    (:class:`ConfigError` when it does not fit the observation, see :func:`check_learner`).
    ``runs``: R or the run ids (tabular: trained together; DQN: one after the other).
    ``config``: the learner's configuration (a ``QLearningConfig``; for the DQN a
    ``DQNConfig`` or a mapping of its fields over :data:`agents.generic_dqn.GENERIC_DQN` and
    the profile's ``learner_config``). ``rules_path``: the users' knowledge (a rule file; it
    also names the features of an env that publishes none). ``save_dir``: DQN learners save
    each run's checkpoint there (``run-R.pt``); a tabular result holds its Q-tables
    (:func:`agents.saving.save_q_tables`), so it takes none. The other arguments are those of
    :func:`build_tabular_agent`."""
    from rdr_advice.profiles import LEARNERS, profile_for

    profile = profile_for(env_id)
    chosen = learner is not None and learner != profile.learner
    learner = profile.learner if learner is None else learner
    if not chosen and learner not in LEARNERS:
        raise ConfigError(f"{env_id}: its profile's learner is {learner!r}, which build_agent "
                          f"does not build (it builds {', '.join(LEARNERS)}); the world's own "
                          "builder does")
    check_learner(env_id, learner, chosen=chosen)
    if learner == "tabular":
        if save_dir is not None:
            raise ConfigError("save_dir is for the DQN's checkpoints; a tabular result holds "
                              "its Q-tables (agents.saving.save_q_tables)")
        return build_tabular_agent(env_id, spec, seed=seed, runs=runs, config=config, ppr=ppr,
                                   accuracy=accuracy, availability=availability,
                                   rules_path=rules_path, log_interactions=log_interactions)
    from .generic_dqn import build_generic_dqn  # heavy: torch

    return build_generic_dqn(env_id, spec, seed=seed, runs=runs, learner=learner,
                             config=config, ppr=ppr, accuracy=accuracy,
                             availability=availability, rules_path=rules_path,
                             log_interactions=log_interactions, save_dir=save_dir)
