"""Environment profiles: what the library needs to know of an environment, by its id.

An :class:`EnvProfile` says, for one gymnasium id, what the rules, the users, the learners and
the commands need and cannot read from the environment itself:

======================  ==========================================================================
field                   meaning
======================  ==========================================================================
``env_id``              the gymnasium id (the env is made with ``gymnasium.make(env_id)``)
``schema``              its :class:`~rdr_advice.schema.FeatureSchema`, or a callable making it
``learner``             the default learner: ``"tabular"`` (Q-learning over bins), ``"dqn-mlp"``,
                        ``"dqn-cnn"``, or a learner a world names for itself (``"robot-dqn"``)
``learner_config``      keyword arguments of that learner's configuration dataclass (tabular:
                        ``agents.tabular.QLearningConfig``: ``alpha``, ``gamma``, ``bins``, ...)
``cluster_config``      keyword arguments of ``agents.factory.ClusterConfig`` (bpa, broad agents)
``oracle``              ``actions -> Oracle``: the simulated users' ideal trainer, or ``None``
``knowledge``           knowledge level -> rule file of the rule-based users (the first is the
                        full knowledge: the default of the ``rule`` and ``broad`` agents)
``frame``               ``features -> (h, w, 3) uint8``: a state drawn from its features, or
                        ``None`` (then ``no_frame`` says why)
``max_episode_steps``   the episode limit of the registered env (``None``: none or its own)
``collision``           the collision signal: :data:`EARLY_END` (an episode that ended before its
                        limit), the name of a bool feature, or ``None`` (a bool feature named
                        ``touch``/``collided``/``collision``/``crash`` where there is one)
======================  ==========================================================================

The registry maps ids to profile factories (functions returning an :class:`EnvProfile`, called
once, on first use). An id is looked up in this order:

1. :func:`register_profile` (``register_profile("CartPole-v1", cartpole_profile)``);
2. the Python entry point group :data:`ENTRY_POINT_GROUP` (``rdr_advice.profiles``), whose entry
   point *names* are env ids and whose objects are factories; loading one imports only its module
   (which registers its gymnasium ids as a side effect when it must);
3. any other id in gymnasium's registry with a ``Discrete`` action space: :func:`default_profile`
   (tabular over bins for a ``Box`` of at most :data:`TABULAR_MAX_DIMS` dims, the DQN with an
   MLP for other vectors, with a CNN for images).

An unknown id raises :class:`ProfileError` (``unknown environment 'X' (registered: ...)``, with a
close match when there is one). This module names no environment and imports no world and no
learner: the worlds publish their profiles from their own modules.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .errors import ConfigError, suggestion
from .schema import FeatureSchema

__all__ = ["EnvProfile", "ProfileError", "register_profile", "unregister_profile", "profile_for",
           "registered_ids", "default_profile", "ENTRY_POINT_GROUP", "EARLY_END", "LEARNERS",
           "DQN_LEARNERS",
           "TABULAR_MAX_DIMS"]

#: the entry point group of profile factories (entry point name: the env id)
ENTRY_POINT_GROUP = "rdr_advice.profiles"
#: the collision signal "the episode ended before its step limit"
EARLY_END = "early-end"
#: the generic learners of :func:`default_profile` (a world may name its own)
LEARNERS = ("tabular", "dqn-mlp", "dqn-cnn")
#: the generic learners that are a DQN (``agents.generic_dqn``)
DQN_LEARNERS = LEARNERS[1:]
#: the most observation dims a default profile learns by tabular Q-learning over bins
TABULAR_MAX_DIMS = 4


class ProfileError(ConfigError):
    """An environment id with no profile, or a profile that cannot give what was asked."""

    def __init__(self, message: str, *, env_id: str | None = None,
                 suggestion: str | None = None) -> None:
        super().__init__(message)
        self.env_id = env_id
        self.suggestion = suggestion


def _frozen(mapping: Mapping | None) -> Mapping:
    return MappingProxyType(dict(mapping or {}))


@dataclass(frozen=True)
class EnvProfile:
    """What the library knows of one environment (see the module docstring's table)."""

    env_id: str
    """The gymnasium id."""
    schema: FeatureSchema | Callable[[], FeatureSchema] | None = None
    """The feature schema, or a callable making it on first use (``None``: the env's
    ``unwrapped.schema``)."""
    learner: str = "tabular"
    """The default learner: one of :data:`LEARNERS` or a name a world's learner answers to."""
    learner_config: Mapping[str, Any] = field(default_factory=dict)
    """Keyword arguments of the learner's configuration dataclass."""
    cluster_config: Mapping[str, Any] = field(default_factory=dict)
    """Keyword arguments of the cluster models' configuration (bpa and broad agents)."""
    oracle: Callable[[tuple[str, ...]], Any] | None = None
    """``actions -> Oracle`` for the simulated state-based users, or ``None``."""
    knowledge: Mapping[str, str | Path] = field(default_factory=dict)
    """Knowledge level -> rule file; the first level is the full knowledge."""
    frame: Callable[[Mapping[str, float]], np.ndarray] | None = None
    """``features -> (h, w, 3) uint8`` frame of a state, or ``None``."""
    no_frame: str = "its features do not say all of its state"
    """Why there is no :attr:`frame` (said in the error of :meth:`draw`)."""
    max_episode_steps: int | None = None
    """The episode limit of the registered env (``None``: none, or counted by the env)."""
    collision: str | None = None
    """:data:`EARLY_END`, a bool feature's name, or ``None`` (found in the schema)."""
    observation_ranges: Mapping[str, tuple[float, float]] | None = None
    """Feature ranges for a default profile's named features where the space's are infinite."""
    default: bool = False
    """Made by :func:`default_profile` from the spaces: its schema names the observation's
    dims (``x0``, ``x1``, ...) and is not one the env publishes, so a rule file may declare
    other names."""

    @property
    def publishes_schema(self) -> bool:
        """Whether :attr:`schema` is the env's published schema (given, not a default's)."""
        return self.schema is not None and not self.default

    def __post_init__(self) -> None:
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ConfigError(f"EnvProfile.env_id must be a non-empty string, got {self.env_id!r}")
        if not isinstance(self.learner, str) or not self.learner:
            raise ConfigError(f"EnvProfile.learner must be a non-empty string, got "
                              f"{self.learner!r}")
        if self.max_episode_steps is not None and (
                isinstance(self.max_episode_steps, bool)
                or not isinstance(self.max_episode_steps, int) or self.max_episode_steps < 1):
            raise ConfigError(f"EnvProfile.max_episode_steps must be a positive int or None, got "
                              f"{self.max_episode_steps!r}")
        for name in ("oracle", "frame"):
            value = getattr(self, name)
            if value is not None and not callable(value):
                raise ConfigError(f"EnvProfile.{name} must be callable or None, got {value!r}")
        object.__setattr__(self, "learner_config", _frozen(self.learner_config))
        object.__setattr__(self, "cluster_config", _frozen(self.cluster_config))
        object.__setattr__(self, "knowledge",
                           MappingProxyType({str(k): Path(v) for k, v in self.knowledge.items()}))
        object.__setattr__(self, "_lock", threading.Lock())
        object.__setattr__(self, "_schema", self.schema if isinstance(self.schema, FeatureSchema)
                           else None)

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_lock", None)
        state["learner_config"] = dict(self.learner_config)
        state["cluster_config"] = dict(self.cluster_config)
        state["knowledge"] = dict(self.knowledge)
        return state

    def __setstate__(self, state):
        for key, value in state.items():
            object.__setattr__(self, key, value)
        object.__setattr__(self, "learner_config", _frozen(self.learner_config))
        object.__setattr__(self, "cluster_config", _frozen(self.cluster_config))
        object.__setattr__(self, "knowledge", MappingProxyType(dict(self.knowledge)))
        object.__setattr__(self, "_lock", threading.Lock())

    def feature_schema(self) -> FeatureSchema:
        """The schema: :attr:`schema` (called once if a callable), else the env's
        ``unwrapped.schema``; :class:`ProfileError` when there is none."""
        if self._schema is not None:
            return self._schema
        with self._lock:
            if self._schema is None:
                if callable(self.schema):
                    schema = self.schema()
                else:
                    import gymnasium

                    env = gymnasium.make(self.env_id)
                    try:
                        schema = getattr(env.unwrapped, "schema", None)
                    finally:
                        env.close()
                if not isinstance(schema, FeatureSchema):
                    raise ProfileError(f"environment {self.env_id!r} publishes no FeatureSchema "
                                       "(env.unwrapped.schema); declare its features in the rule "
                                       "file (a features block) or give the profile a schema",
                                       env_id=self.env_id)
                object.__setattr__(self, "_schema", schema)
        return self._schema

    def make_oracle(self, actions: tuple[str, ...] | None = None):
        """The simulated users' oracle for this action order (:class:`ProfileError` if the
        profile has none: give the user a rule file instead)."""
        if self.oracle is None:
            raise ProfileError(f"no simulated-user oracle for {self.env_id!r}: give the user "
                               "its knowledge as a rule file (--rules FILE), or register a "
                               "profile with an oracle", env_id=self.env_id)
        return self.oracle(tuple(actions) if actions is not None else self.feature_schema().actions)

    @property
    def levels(self) -> tuple[str, ...]:
        """The knowledge levels, the full knowledge first."""
        return tuple(self.knowledge)

    def knowledge_path(self, level: str) -> Path:
        """The rule file of a knowledge level (:class:`ProfileError` for one it does not have)."""
        if level not in self.knowledge:
            hint, extra = suggestion(level, list(self.knowledge))
            raise ProfileError(f"knowledge level {level!r} is not defined for {self.env_id} "
                               f"(levels: {', '.join(self.knowledge) or 'none'}){extra}",
                               env_id=self.env_id, suggestion=hint)
        return self.knowledge[level]

    def draw(self, features: Mapping[str, float]) -> np.ndarray:
        """The frame of the state with these features (:class:`ProfileError` saying why not for
        a world whose features do not say all of its state)."""
        if self.frame is None:
            raise ProfileError(f"{self.env_id} cannot be set to a state from its features: "
                               f"{self.no_frame}; its frames come from the environment while "
                               "training (train --interactive, then `frame` at a pause)",
                               env_id=self.env_id)
        return self.frame(features)


# -- the registry ------------------------------------------------------------------------------

_lock = threading.RLock()
_factories: dict[str, Callable[[], EnvProfile]] = {}
_profiles: dict[str, EnvProfile] = {}


def register_profile(env_id: str, factory: Callable[[], EnvProfile] | EnvProfile, *,
                     replace: bool = False) -> None:
    """Register the profile of ``env_id``: a function returning an :class:`EnvProfile` (called
    on first use) or the profile itself. A second registration of the same id raises
    :class:`ConfigError` unless ``replace=True``."""
    if not isinstance(env_id, str) or not env_id:
        raise ConfigError(f"env_id must be a non-empty string, got {env_id!r}")
    if not (callable(factory) or isinstance(factory, EnvProfile)):
        raise ConfigError(f"a profile factory must be callable or an EnvProfile, got {factory!r}")
    with _lock:
        if env_id in _factories and not replace:
            raise ConfigError(f"a profile for {env_id!r} is registered already "
                              "(register_profile(..., replace=True) replaces it)")
        _factories[env_id] = factory if callable(factory) else (lambda: factory)
        _profiles.pop(env_id, None)
    _forget_schemas()


def unregister_profile(env_id: str) -> None:
    """Forget a profile registered with :func:`register_profile` (entry points stay)."""
    with _lock:
        _factories.pop(env_id, None)
        _profiles.pop(env_id, None)
    _forget_schemas()


def _forget_schemas() -> None:
    from .environments import published_schema

    published_schema.cache_clear()  # a new profile may publish another schema


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def registered_ids() -> tuple[str, ...]:
    """The ids with a profile of their own: registered by a function, then by entry point."""
    with _lock:
        ids = list(_factories)
    ids += [name for name in _entry_points() if name not in ids]
    return tuple(ids)


def _build(env_id: str, factory: Callable[[], EnvProfile]) -> EnvProfile:
    profile = factory()
    if not isinstance(profile, EnvProfile):
        raise ConfigError(f"the profile factory of {env_id!r} returned {type(profile).__name__}, "
                          "not an EnvProfile")
    if profile.env_id != env_id:
        raise ConfigError(f"the profile factory of {env_id!r} returned the profile of "
                          f"{profile.env_id!r}")
    return profile


def profile_for(env_id: str) -> EnvProfile:
    """The profile of ``env_id`` (see the module docstring for the order of the look-up);
    :class:`ProfileError` for an id with none (``unknown environment ... (registered: ...)``)."""
    if not isinstance(env_id, str):
        raise ProfileError(f"an environment id must be a string, got {env_id!r}")
    with _lock:
        if env_id in _profiles:
            return _profiles[env_id]
        factory = _factories.get(env_id)
    if factory is None:
        ep = _entry_points().get(env_id)
        if ep is not None:
            try:
                factory = ep.load()
            except (ImportError, AttributeError) as err:
                raise ProfileError(f"cannot load the profile of {env_id!r} ({ep.value}): {err}",
                                   env_id=env_id) from None
    profile = _build(env_id, factory) if factory is not None else default_profile(env_id)
    with _lock:
        return _profiles.setdefault(env_id, profile)


def iter_profiles() -> Iterator[EnvProfile]:
    """The profiles of :func:`registered_ids`, in that order (each built on first use)."""
    for env_id in registered_ids():
        yield profile_for(env_id)


def _unknown(env_id: str) -> ProfileError:
    import gymnasium

    known = registered_ids()
    hint, extra = suggestion(env_id, list(known) + list(gymnasium.registry))
    return ProfileError(f"unknown environment {env_id!r} (registered: {', '.join(known)}; or any "
                        f"gymnasium id with a Discrete action space){extra}", env_id=env_id,
                        suggestion=hint)


def _is_image(space) -> bool:
    return len(space.shape) == 3 and np.issubdtype(space.dtype, np.integer) \
        and (space.shape[-1] in (1, 3, 4) or space.shape[0] in (1, 3, 4))


def default_profile(env_id: str, *,
                    ranges: Mapping[str, tuple[float, float]] | None = None) -> EnvProfile:
    """The profile of a gymnasium id that publishes none of its own, read from its spaces.

    The action space must be ``Discrete``. A ``Box`` (or ``Discrete``) observation of at most
    :data:`TABULAR_MAX_DIMS` dims learns by ``"tabular"`` Q-learning over bins; another vector by
    ``"dqn-mlp"``; an image (``(h, w, c)`` integers) by ``"dqn-cnn"``. The schema is the env's
    own when it publishes one, else that of :class:`rdr_advice.wrappers.NamedFeatures` over the
    env, made on first use: ranges from the space where finite, else from ``ranges`` (by feature
    name), else a ``ConfigError`` naming the feature -- a rule file's ``features`` block gives
    them instead (the commands name the env's features from the file). Images have no schema.
    The episode limit is the registry's. There is no oracle and there are no knowledge files:
    the users' knowledge is a rule file (``--rules FILE``).
    """
    import gymnasium
    from gymnasium import spaces

    if env_id not in gymnasium.registry:
        raise _unknown(env_id)
    env = gymnasium.make(env_id)
    try:
        action_space, obs_space = env.action_space, env.observation_space
        own = getattr(env.unwrapped, "schema", None)
    finally:
        env.close()
    if not isinstance(action_space, spaces.Discrete):
        raise ProfileError(f"environment {env_id!r} has a {type(action_space).__name__} action "
                           "space; rdr-advice's learners take a Discrete one", env_id=env_id)
    spec = gymnasium.spec(env_id)
    limit = spec.max_episode_steps
    if isinstance(own, FeatureSchema):
        schema: FeatureSchema | Callable[[], FeatureSchema] | None = own
        dims = len(own.features)
    elif isinstance(obs_space, spaces.Box) and _is_image(obs_space):
        return EnvProfile(env_id, schema=None, learner="dqn-cnn", max_episode_steps=limit,
                          default=True)
    elif isinstance(obs_space, (spaces.Box, spaces.Discrete)):
        dims = 1 if isinstance(obs_space, spaces.Discrete) else int(np.prod(obs_space.shape))
        given = dict(ranges or {})

        def schema() -> FeatureSchema:
            from .wrappers import NamedFeatures

            wrapped = NamedFeatures(gymnasium.make(env_id), ranges=given or None)
            try:
                return wrapped.schema
            finally:
                wrapped.close()
    else:
        raise ProfileError(f"environment {env_id!r} has a {type(obs_space).__name__} observation "
                           "space; default profiles read a Box or a Discrete one", env_id=env_id)
    learner = "tabular" if dims <= TABULAR_MAX_DIMS else "dqn-mlp"
    return EnvProfile(env_id, schema=schema, learner=learner, max_episode_steps=limit,
                      observation_ranges=dict(ranges) if ranges else None,
                      default=not isinstance(own, FeatureSchema))
