"""The DQN on any gymnasium environment: the generic learners ``"dqn-mlp"`` and ``"dqn-cnn"``.

An environment profile (:mod:`rdr_advice.profiles`) names these learners for a gymnasium id
with a ``Discrete`` action space: ``"dqn-mlp"`` for a vector observation of more than
:data:`~rdr_advice.profiles.TABULAR_MAX_DIMS` dims, ``"dqn-cnn"`` for an image.
:func:`build_generic_dqn` builds one for an :class:`~rdr_advice.agent_names.AgentSpec`: the
:class:`~agents.dqn.DQNAgent` of :mod:`agents.dqn` (the robot's, generalised), one per run,
trained one run after another (:class:`~agents.dqn.RunAfterRun`).

=================  ============================  ======================================  =====
kind               advice model                  user                                    PPR
=================  ============================  ======================================  =====
uql                none                          none                                    --
non-persistent     :class:`NoAdvice`             state-based: the rule file's knowledge  --
                                                 limited to where it concludes
rule               :class:`RuleAdvice`           rule-based (hands over its rules)       psi 0.8
bpa                k-means clusters              state-based (silent on covered          psi 0.8
                                                 clusters), as non-persistent
=================  ============================  ======================================  =====

The bpa agent (broad-persistent advice, [SEN]) keeps each piece of advice for the k-means
cluster of its state: k-means (the profile's ``cluster_config``, see
:class:`agents.factory.ClusterConfig`) is fitted per run on the DQN's own view of
``trainer_steps`` states (:meth:`~agents.dqn.DQNAgent.vector_of`: the vector scaled by its
finite ranges) visited while the user's oracle drives a copy of the env, with
``trainer_epsilon`` random actions (the run's ``"trainer"`` stream; k-means seeded by the run's
``"clusters"`` seed).

The users' knowledge is the rule file (``rules_path``, ``--rules FILE``), because a default
profile has no oracle; a profile with an oracle serves the non-persistent agent without one.
Observations: a vector env is made with named features (:func:`make_generic_env`: the rule
file's ``features`` block for an env that publishes no schema, else the published or the
default profile's schema, :class:`~rdr_advice.wrappers.NamedFeatures`); the advice models and
the users read ``info["features"]``, the MLP the vector (scaled to ``[0, 1]`` by the features'
ranges). An image env has no named features: only ``uql`` trains on it, unless the env
publishes a schema and gives ``info["features"]``. The unassisted DQN on a vector env whose
features cannot be named (an unbounded dimension, no rule file) reads the raw observation.

Configuration: :data:`GENERIC_DQN` (for small vector tasks such as CartPole), then the network
of the learner (:data:`LEARNER_NETWORKS`; ``"dqn-cnn"`` on an image smaller than
:data:`NATURE_MIN_SIZE` pixels a side, which the Nature CNN's strides do not fit, takes the
[SEN] CNN ``"sen"``, whose "same"-padded convolutions fit any image of 8 pixels or more), then the profile's ``learner_config`` (keyword
arguments of :class:`~agents.dqn.DQNConfig`, when the profile's learner is the one built), then
``config`` (a ``DQNConfig`` replaces all of them; a dict overrides single fields).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from rdr_advice.advice import INFORMATIVE, KMeansAdvice, RuleAdvice, States
from rdr_advice.agent_names import AgentSpec
from rdr_advice.errors import ConfigError, suggestion
from rdr_advice.ppr import PPRConfig
from rdr_advice.profiles import DQN_LEARNERS as PROFILE_DQN_LEARNERS

from .dqn import DQNAgent, DQNConfig, RunAfterRun, trainer_rollout
from .factory import _declared_schema, build_user, cluster_config, observation_kind
from .streams import run_int_seed

__all__ = ["DQN_LEARNERS", "LEARNER_NETWORKS", "NATURE_MIN_SIZE", "GENERIC_DQN",
           "GENERIC_KINDS", "generic_dqn_config", "make_generic_env", "env_schema",
           "build_dqn_run", "build_generic_dqn", "trainer_vectors"]

#: the profiles' generic DQN learners
DQN_LEARNERS = PROFILE_DQN_LEARNERS
#: the Q-network of each generic learner (:mod:`agents.networks`)
LEARNER_NETWORKS = MappingProxyType({"dqn-mlp": "mlp", "dqn-cnn": "nature"})
#: the smallest image side the Nature CNN takes (8 / 4, 4 / 2, 3 / 1: 36 -> 8 -> 3 -> 1)
NATURE_MIN_SIZE = 36
#: the generic DQN's defaults (fields of :class:`~agents.dqn.DQNConfig`), for small tasks:
#: CartPole-like episodes of up to a few hundred steps with rewards of about 1 a step
GENERIC_DQN = MappingProxyType({
    "learning_rate": 1e-3, "buffer_size": 50_000, "batch_size": 64, "learning_starts": 500,
    "target_update_every": 500, "train_every": 4, "epsilon_start": 1.0, "epsilon_end": 0.05,
    "epsilon_decay_steps": 10_000, "gamma": 0.99, "reward_scale": 1.0})
#: the agent kinds the generic DQN trains (the others need an oracle or a cell table)
GENERIC_KINDS = ("uql", "non-persistent", "rule", "bpa")


def generic_dqn_config(env_id: str, learner: str, config: DQNConfig | Mapping | None = None,
                       *, shape: tuple[int, ...] | None = None) -> DQNConfig:
    """The :class:`DQNConfig` of a generic ``learner`` on ``env_id`` (see the module
    docstring): ``config`` itself when it is a ``DQNConfig``, else the defaults updated by the
    profile's ``learner_config`` and by ``config`` (a mapping of fields). ``shape``: the
    observation's (an image's picks the CNN)."""
    from rdr_advice.profiles import profile_for

    if learner not in DQN_LEARNERS:
        hint, extra = suggestion(str(learner), DQN_LEARNERS)
        raise ConfigError(f"{learner!r} is not a generic DQN learner ({', '.join(DQN_LEARNERS)})"
                          f"{extra}")
    if isinstance(config, DQNConfig):
        return config
    if config is not None and not isinstance(config, Mapping):
        raise ConfigError(f"config must be a DQNConfig or a mapping of its fields, got "
                          f"{type(config).__name__}")
    profile = profile_for(env_id)
    network = LEARNER_NETWORKS[learner]
    if network == "nature" and shape is not None and min(shape[:2]) < NATURE_MIN_SIZE:
        network = "sen"
    fields = {**GENERIC_DQN, "network": network}
    if profile.learner == learner:
        fields.update(profile.learner_config)
    fields.update(config or {})
    try:
        return DQNConfig(**fields)
    except TypeError as err:
        raise ConfigError(f"the DQN configuration of {env_id!r} has a field DQNConfig does not "
                          f"take ({err}); its fields: "
                          f"{', '.join(DQNConfig.__dataclass_fields__)}") from None


def make_generic_env(env_id: str, schema=None, *, max_episode_steps: int | None = None,
                     render_mode: str | None = None):
    """``gymnasium.make(env_id)`` (with ``max_episode_steps`` and ``render_mode`` when given)
    wrapped in :class:`~rdr_advice.wrappers.NamedFeatures` with ``schema`` when the env carries
    no schema of its own; ``schema=None`` leaves it as it is."""
    import gymnasium

    from rdr_advice.environments import own_schema
    from rdr_advice.profiles import profile_for

    profile_for(env_id)  # registers the env's gymnasium id
    kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    env = gymnasium.make(env_id, **kwargs)
    if schema is None or own_schema(env_id) is not None:
        return env
    from rdr_advice.wrappers import wrap_for

    try:
        return wrap_for(schema, env)
    except ConfigError:
        env.close()
        raise


def env_schema(env_id: str, rules_path=None, *, named: bool, images: bool | None = None,
               kind: str = "the agent"):
    """The schema the DQN's env is named by (see the module docstring; ``None``: the env as it
    is): the rule file's for an env that publishes none, else the profile's; a
    :class:`ConfigError` where features must be ``named`` (an assisted agent: ``kind``) and
    cannot be. ``images``: whether the observations are images (``None``: read from the
    env)."""
    from rdr_advice.environments import own_schema
    from rdr_advice.profiles import profile_for

    if images is None:
        images = observation_kind(env_id)[0] == "image"
    if own_schema(env_id) is not None:
        return None
    declared = _declared_schema(env_id, rules_path)
    if declared is not None:
        return declared
    profile = profile_for(env_id)
    if images:
        if named and not profile.publishes_schema:
            raise ConfigError(f"{env_id}: its observations are images without named features, "
                              f"which the advice and the users read; the DQN trains uql on it, "
                              f"not {kind}")
        return profile.feature_schema() if profile.publishes_schema else None
    try:
        return profile.feature_schema()
    except ConfigError as err:
        if not named:
            return None  # the unassisted DQN reads the raw vector
        raise ConfigError(f"{env_id} publishes no FeatureSchema and its features cannot be "
                          f"named from its observation space: {err}; declare them in a rule "
                          "file (env line, then a features block) and give it (--rules FILE)"
                          ) from None


def build_dqn_run(env_id: str, spec: AgentSpec, *, seed: int, run: int, config: DQNConfig,
                  ppr: PPRConfig | None = None, accuracy: float | None = None,
                  availability: float | None = None, rules_path=None,
                  log_interactions: bool = False, schema=None) -> DQNAgent:
    """One run's :class:`DQNAgent` of ``spec`` (a kind of :data:`GENERIC_KINDS`) on
    ``env_id``, named by ``schema`` (see :func:`make_generic_env`), with the user of the
    module docstring's table."""
    if spec.kind not in GENERIC_KINDS:
        raise ConfigError(f"the agent {spec.kind!r} does not run on the generic DQN; its "
                          f"agents: {', '.join(GENERIC_KINDS)} (the others need an oracle or a "
                          "table of cells: use the tabular learner where it fits)")

    def make():
        return make_generic_env(env_id, schema, max_episode_steps=config.max_episode_steps)

    env = make()
    try:
        from rdr_advice.wrappers import schema_of

        named = schema_of(env)
        actions = (named.actions if named is not None
                   else tuple(f"a{k}" for k in range(int(env.action_space.n))))
        user = build_user(env_id, spec, actions=actions, accuracy=accuracy,
                          availability=availability, rules_path=rules_path)
        clusters = cluster_config(env_id) if spec.kind == "bpa" else None
        if spec.kind == "rule":
            model = RuleAdvice(1, named)
        elif clusters is not None:
            model = KMeansAdvice(1, clusters.n_clusters, len(actions), INFORMATIVE,
                                 n_init=clusters.n_init)
        else:
            model = None
        agent = DQNAgent(env, seed=seed, run=run, config=config, advice_model=model, user=user,
                         ppr=ppr, log_interactions=log_interactions, greedy_env=make)
        if clusters is not None:
            vectors = trainer_vectors(agent, make, user.oracle, seed=seed, run=run,
                                      steps=clusters.trainer_steps,
                                      epsilon=clusters.trainer_epsilon)
            model.fit_run(0, vectors, run_int_seed(seed, run, "clusters"))
        return agent
    except BaseException:
        env.close()
        raise


def trainer_vectors(agent: DQNAgent, make, oracle, *, seed: int, run: int, steps: int,
                    epsilon: float) -> np.ndarray:
    """``(steps, d)`` cluster vectors (``agent.vector_of``) of the states visited while
    ``oracle`` drives a fresh env from ``make()`` (:func:`agents.dqn.trainer_rollout`: a
    uniformly random action with probability ``epsilon`` and where the oracle has no
    advice)."""
    def advise(obs, info) -> int:
        features = info.get("features") or {}
        return int(oracle.actions(States(1, features={
            name: np.array([value]) for name, value in features.items()}))[0])

    env = make()
    try:
        observations = trainer_rollout(env, advise, seed=seed, run=run, steps=steps,
                                       epsilon=epsilon)
        return np.asarray([agent.vector_of(obs)[0] for obs in observations], dtype=np.float64)
    finally:
        env.close()


def build_generic_dqn(env_id: str, spec: AgentSpec, *, seed: int, runs=1, learner: str,
                      config: DQNConfig | Mapping | None = None, ppr: PPRConfig | None = None,
                      accuracy: float | None = None, availability: float | None = None,
                      rules_path=None, log_interactions: bool = False,
                      save_dir=None) -> RunAfterRun:
    """The generic DQN ``learner`` (``"dqn-mlp"`` or ``"dqn-cnn"``) of ``spec`` on ``env_id``:
    runs ``runs`` (R or the run ids) trained one after the other, as an
    :class:`~agents.protocol.Agent` (:class:`RunAfterRun`; with ``save_dir`` each run's
    checkpoint is saved there). The first run's agent is built at once, so a bad option is a
    :class:`ConfigError` here, not when training starts."""
    if not isinstance(spec, AgentSpec):
        raise ConfigError(f"spec must be an AgentSpec, got {type(spec).__name__}")
    kind, shape = observation_kind(env_id)
    config = generic_dqn_config(env_id, learner, config, shape=shape)
    schema = env_schema(env_id, rules_path, named=spec.assisted, images=kind == "image",
                        kind=spec.kind)

    def make(run: int) -> DQNAgent:
        return build_dqn_run(env_id, spec, seed=seed, run=run, config=config, ppr=ppr,
                             accuracy=accuracy, availability=availability,
                             rules_path=rules_path, log_interactions=log_interactions,
                             schema=schema)

    return RunAfterRun(make, runs, log_interactions=log_interactions, save_dir=save_dir,
                       eager=True)
