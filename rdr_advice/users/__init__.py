"""Users: whoever advises an agent, simulated or a person at a terminal.

* :mod:`~rdr_advice.users.base` -- the :class:`User` interface, :class:`Query`, :class:`Response`;
* :mod:`~rdr_advice.users.presets` -- the six simulated users of the paper's table;
* :mod:`~rdr_advice.users.simulated` -- :class:`StateUser` (an oracle behind a profile) and
  :class:`KnowledgeOracle` (a knowledge base's advice, limited to where it concludes);
* :mod:`~rdr_advice.users.oracles` -- mountain car's value-iteration oracle and the self-driving
  car's collision-avoiding oracle;
* :mod:`~rdr_advice.users.rule_user` -- :class:`RuleUser`, who hands over its rules, and
  :class:`RulesThenStates`;
* :mod:`~rdr_advice.users.knowledge` -- the knowledge levels and their shipped rule files;
* :mod:`~rdr_advice.users.console` -- :class:`ConsoleUser`, a person typing advice.
"""

from .base import (SOURCE_ADVICE, SOURCE_EXPLORE, SOURCE_NAMES, SOURCE_POLICY, SOURCE_REUSE,
                   EpisodeEnd, Query, Response, User)
from .console import ConsoleUser
from .knowledge import KNOWLEDGE_LEVELS, knowledge_path, levels_for_env, load_knowledge
from .oracles import (MountainCarDynamics, MountainCarOracle, SelfDrivingCarOracle,
                      mountain_car_policy_table, oracle_for_env)
from .presets import PRESET_LEVELS, PRESETS, UserProfile, preset
from .rule_user import RulesThenStates, RuleUser
from .simulated import KnowledgeOracle, Oracle, StateUser

__all__ = [
    "User",
    "Query",
    "Response",
    "EpisodeEnd",
    "SOURCE_POLICY",
    "SOURCE_EXPLORE",
    "SOURCE_REUSE",
    "SOURCE_ADVICE",
    "SOURCE_NAMES",
    "UserProfile",
    "PRESETS",
    "PRESET_LEVELS",
    "preset",
    "Oracle",
    "StateUser",
    "KnowledgeOracle",
    "MountainCarOracle",
    "MountainCarDynamics",
    "SelfDrivingCarOracle",
    "mountain_car_policy_table",
    "oracle_for_env",
    "RuleUser",
    "RulesThenStates",
    "ConsoleUser",
    "KNOWLEDGE_LEVELS",
    "knowledge_path",
    "levels_for_env",
    "load_knowledge",
]
