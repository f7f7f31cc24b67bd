"""Resolve an environment id to its :class:`~rdr_advice.schema.FeatureSchema`.

The core never imports the environments: an id is looked up in the profile registry
(:func:`rdr_advice.profiles.profile_for`: registered profiles, the ``rdr_advice.profiles`` entry
points, then gymnasium's registry), and the schema is the one the env publishes: its profile's
for the project's worlds and for registered profiles, else the env's ``unwrapped.schema``. Any
gymnasium env without one gets named features from a rule file's ``features`` block or from
:mod:`rdr_advice.wrappers`. Cached per id.
"""

from __future__ import annotations

from functools import lru_cache

from .errors import RuleError
from .profiles import ProfileError, profile_for
from .schema import FeatureSchema

__all__ = ["schema_for_env", "published_schema", "own_schema", "spaces", "space_sizes"]


def schema_for_env(env_id: str) -> FeatureSchema:
    """The schema ``env_id`` publishes (:func:`published_schema`).

    Raises :class:`RuleError` when the id is unknown (with a suggestion) or the environment
    publishes no schema.
    """
    schema = published_schema(env_id)
    if schema is None:
        raise RuleError(f"environment {env_id!r} publishes no FeatureSchema (env.unwrapped.schema); "
                        "a rule file declares its features in observation order with "
                        "'features { ... }' and 'actions { ... }' after its env line")
    return schema


@lru_cache(maxsize=None)
def published_schema(env_id: str) -> FeatureSchema | None:
    """The schema ``env_id`` publishes: its profile's (given by a registered profile or a
    world's, not a default profile's), else the env's ``unwrapped.schema``, or ``None`` when it publishes none (any gymnasium env: see
    :mod:`rdr_advice.wrappers`). Looking the id up loads its profile, which registers the
    project's gymnasium ids.

    Raises :class:`RuleError` when the id is unknown (with a suggestion).
    """
    import gymnasium

    try:
        profile = profile_for(env_id)
    except ProfileError as err:
        if env_id in gymnasium.registry:  # a gymnasium env no default profile fits
            return _unwrapped_schema(env_id)
        raise RuleError(str(err), suggestion=err.suggestion) from None
    if profile.publishes_schema:
        return profile.feature_schema()
    return _unwrapped_schema(env_id)


@lru_cache(maxsize=None)
def own_schema(env_id: str) -> FeatureSchema | None:
    """The schema the env itself carries (``gymnasium.make(env_id).unwrapped.schema``), or
    ``None``: a profile may publish one for an env that carries none, which is then wrapped in
    :class:`rdr_advice.wrappers.NamedFeatures` with it."""
    profile_for(env_id)  # registers the project's gymnasium ids
    return _unwrapped_schema(env_id)


def _unwrapped_schema(env_id: str) -> FeatureSchema | None:
    import gymnasium

    env = gymnasium.make(env_id)
    try:
        schema = getattr(env.unwrapped, "schema", None)
    finally:
        env.close()
    return schema if isinstance(schema, FeatureSchema) else None


_spaces: dict = {}


def spaces(env_id: str):
    """``(observation_space, action_space)`` of one ``gymnasium.make(env_id)``, made once per
    id (after its profile is looked up, which registers the project's gymnasium ids); ``None``
    for an id gymnasium does not know (not cached: it may be registered later)."""
    import gymnasium

    if env_id not in _spaces:
        try:
            profile_for(env_id)
        except ProfileError:
            pass
        if env_id not in gymnasium.registry:
            return None
        env = gymnasium.make(env_id)
        try:
            _spaces[env_id] = (env.observation_space, env.action_space)
        finally:
            env.close()
    return _spaces[env_id]


def space_sizes(env_id: str) -> tuple[int | None, int | None]:
    """``(dims, actions)`` of a gymnasium env (:func:`spaces`): the number of values of its
    1-D ``Box`` (or ``Discrete``: 1) observation and of its ``Discrete`` actions, each ``None``
    for another kind of space and both ``None`` for an id gymnasium does not know. What a rule
    file that declares an env's features must match: one feature per value, one action per
    action."""
    from gymnasium import spaces as kinds

    found = spaces(env_id)
    if found is None:
        return None, None
    obs, act = found
    if isinstance(obs, kinds.Discrete):
        dims = 1
    elif isinstance(obs, kinds.Box) and len(obs.shape) == 1:
        dims = int(obs.shape[0])
    else:
        dims = None
    return dims, (int(act.n) if isinstance(act, kinds.Discrete) else None)
