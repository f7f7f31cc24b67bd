"""Resolve an environment id to its :class:`~rdr_advice.schema.FeatureSchema`.

The core never imports the environments statically: an id is looked up in gymnasium's registry,
and the project's own ids (``rdr_advice/...``) are registered by importing the ``envs`` package
on first use. The environment is made once per id, its ``unwrapped.schema`` read and cached.
"""

from __future__ import annotations

import importlib
from functools import lru_cache

from .errors import RuleError, did_you_mean
from .schema import FeatureSchema

__all__ = ["schema_for_env", "published_schema", "PROJECT_ENV_IDS"]

PROJECT_ENV_IDS = (
    "rdr_advice/MountainCar-v0",
    "rdr_advice/SelfDrivingCar-v0",
    "rdr_advice/DomesticRobot-v0",
)


def schema_for_env(env_id: str) -> FeatureSchema:
    """The schema published by ``gymnasium.make(env_id).unwrapped.schema``.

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
    """The schema ``gymnasium.make(env_id).unwrapped.schema``, or ``None`` when the environment
    publishes none (any gymnasium env: see :mod:`rdr_advice.wrappers`).

    Raises :class:`RuleError` when the id is unknown (with a suggestion).
    """
    import gymnasium

    if env_id.startswith("rdr_advice/"):
        importlib.import_module("envs")  # registers the project's environments
    if env_id not in gymnasium.registry:
        known = [k for k in gymnasium.registry if k.startswith("rdr_advice/")] or list(PROJECT_ENV_IDS)
        hint = did_you_mean(env_id, list(gymnasium.registry))
        extra = f"; did you mean {hint!r}?" if hint else f" (this project's: {', '.join(known)})"
        raise RuleError(f"unknown environment {env_id!r}{extra}", suggestion=hint)
    env = gymnasium.make(env_id)
    try:
        schema = getattr(env.unwrapped, "schema", None)
    finally:
        env.close()
    return schema if isinstance(schema, FeatureSchema) else None
