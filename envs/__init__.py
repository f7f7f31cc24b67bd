"""The gymnasium environments of rdr-advice, registered on ``import envs``.

========================================  ===========================================  =======
id                                        entry point                                  steps
========================================  ===========================================  =======
``rdr_advice/MountainCar-v0``             :class:`envs.mountain_car.MountainCarEnv`     1,000
``rdr_advice/SelfDrivingCar-v0``          :class:`envs.self_driving_car.SelfDrivingCarEnv`  3,000
``rdr_advice/DomesticRobot-v0``           :class:`envs.domestic_robot.DomesticRobotEnv`   300
``rdr_advice/DomesticRobotArena-v0``      :class:`envs.domestic_robot.DomesticRobotEnv`   300 [*]_
``rdr_advice/MountainCarGoalZero-v0``     :class:`envs.mountain_car.MountainCarEnv`     1,000 [+]_
``rdr_advice/SelfDrivingCarReset-v0``     :class:`envs.self_driving_car.SelfDrivingCarEnv`  3,000 [#]_
========================================  ===========================================  =======

.. [*] the arena (``world="arena"``, the [SEN] code's world) drives by reflex and counts its
   300 *world* steps itself (``max_world_steps``); it is registered without a ``TimeLimit``.
.. [+] ``goal_reward=0.0``: the step that reaches the goal earns 0, as [NCA] section 4.1 says
   (gymnasium's, and ``rdr_advice/MountainCar-v0``'s, earns -1).
.. [#] ``reset_on_collision=True``: a collision costs -100 and puts the car back at a safe pose
   at the lowest speed, facing the longest free distance, as [NCA] section 4.2 says; only the
   3,000-step limit ends an episode.

:data:`ENV_IDS` are the three worlds; :data:`ALL_ENV_IDS` adds their variants registered beside
them (the same entry point with other arguments).

The mountain car's ``vector_entry_point`` is :class:`envs.mountain_car.MountainCarVectorEnv`
(``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``). Registration is
idempotent: importing this package again, or calling :func:`register_envs`, changes nothing.
Importing it loads no environment module (nor pymunk); :func:`schema_of` loads one.

Errors: an action outside the action space raises :class:`InvalidActionError` (a
``ConfigError``/``ValueError`` and gymnasium's ``InvalidAction``); ``step`` before ``reset``
raises :class:`ResetNeededError` (a ``RuntimeError`` and gymnasium's ``ResetNeeded``).
"""

from __future__ import annotations

import importlib

import gymnasium

from rdr_advice.errors import ConfigError, suggestion

from ._common import InvalidActionError, ResetNeededError

__all__ = ["ENV_IDS", "ALL_ENV_IDS", "ROOM_ID", "ARENA_ID", "MOUNTAIN_CAR_GOAL_ZERO_ID",
           "CAR_RESET_ID", "register_envs", "schema_of", "InvalidActionError", "ResetNeededError",
           "frame_of_features"]

_SPECS = {
    "rdr_advice/MountainCar-v0": dict(
        entry_point="envs.mountain_car:MountainCarEnv",
        vector_entry_point="envs.mountain_car:MountainCarVectorEnv",
        max_episode_steps=1000,
    ),
    "rdr_advice/SelfDrivingCar-v0": dict(
        entry_point="envs.self_driving_car:SelfDrivingCarEnv",
        max_episode_steps=3000,
    ),
    "rdr_advice/DomesticRobot-v0": dict(
        entry_point="envs.domestic_robot:DomesticRobotEnv",
        max_episode_steps=300,
    ),
}

#: the three worlds (one module each)
ENV_IDS: tuple[str, ...] = tuple(_SPECS)

#: the domestic robot's room
ROOM_ID = "rdr_advice/DomesticRobot-v0"

#: the [SEN] code's arena: the domestic robot's machinery with ``world="arena"``
ARENA_ID = "rdr_advice/DomesticRobotArena-v0"
_SPECS[ARENA_ID] = dict(
    entry_point="envs.domestic_robot:DomesticRobotEnv",
    kwargs={"world": "arena", "max_world_steps": 300},
    max_episode_steps=None,
)

#: the mountain car whose goal step earns 0 ([NCA] section 4.1) instead of gymnasium's -1
MOUNTAIN_CAR_GOAL_ZERO_ID = "rdr_advice/MountainCarGoalZero-v0"
_SPECS[MOUNTAIN_CAR_GOAL_ZERO_ID] = dict(
    entry_point="envs.mountain_car:MountainCarEnv",
    vector_entry_point="envs.mountain_car:MountainCarVectorEnv",
    kwargs={"goal_reward": 0.0},
    max_episode_steps=1000,
)

#: the self-driving car whose collisions reset it ([NCA] section 4.2) instead of ending the
#: episode: every episode runs to the 3,000-step limit
CAR_RESET_ID = "rdr_advice/SelfDrivingCarReset-v0"
_SPECS[CAR_RESET_ID] = dict(
    entry_point="envs.self_driving_car:SelfDrivingCarEnv",
    kwargs={"reset_on_collision": True},
    max_episode_steps=3000,
)

#: every id this package registers: the three worlds and their variants (the arena, the
#: goal-zero mountain car, the resetting car)
ALL_ENV_IDS: tuple[str, ...] = tuple(_SPECS)


def register_envs() -> None:
    """Register the environments (:data:`ALL_ENV_IDS`) with gymnasium (ids already registered
    are kept)."""
    for env_id, spec in _SPECS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, **spec)


def frame_of_features(env_id: str, features):
    """The ``(h, w, 3)`` frame of the state of ``env_id`` with these features, drawn by the
    world's module where the features say all that a frame shows (mountain car:
    ``frame_of_features``); a :class:`ConfigError` saying why not for a world whose features do
    not (the module's ``NO_FRAME_OF_FEATURES``) and for an id this package does not register.
    """
    if env_id not in _SPECS:
        raise ConfigError(f"{env_id}: no drawing of a state from its features is known for this "
                          "environment; its frames come from the environment while training")
    module = importlib.import_module(_SPECS[env_id]["entry_point"].partition(":")[0])
    draw = getattr(module, "frame_of_features", None)
    if draw is None:
        why = getattr(module, "NO_FRAME_OF_FEATURES", "its features do not say all of its state")
        raise ConfigError(f"{env_id} cannot be set to a state from its features: {why}; its "
                          "frames come from the environment while training (train "
                          "--interactive, then `frame` at a pause)")
    return draw(features)


def schema_of(env_id: str):
    """The :class:`~rdr_advice.schema.FeatureSchema` of a registered environment id, read from
    its entry point's class without building the environment."""
    if env_id not in _SPECS:
        hint, extra = suggestion(env_id, _SPECS)
        raise ConfigError(f"unknown environment id {env_id!r} (ids: {', '.join(_SPECS)}){extra}")
    module_name, _, class_name = _SPECS[env_id]["entry_point"].partition(":")
    return getattr(importlib.import_module(module_name), class_name).schema


register_envs()
