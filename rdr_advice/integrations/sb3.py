"""stable-baselines3's DQN with a trainer's advice kept as rules (the ``rdr-advice[sb3]`` extra).

:class:`AdvisedDQN` is a ``stable_baselines3.DQN`` whose every collected action goes through the
advised step (:class:`rdr_advice.advised.AdvisedStep`): stored advice (rules) with PPR, the
learner's own epsilon-greedy action otherwise, the trainer's advice where it gives some (counted
as an interaction; a rule user hands over a rule that refines the kept rules). The action it
executes is the one the replay buffer stores: the hook is DQN's ``_sample_action`` (an action
wrapper around the environment would store the learner's action, not the executed one).

Supported: ``DQN`` (Discrete actions, Box observations whose components are the features of a
:class:`~rdr_advice.schema.FeatureSchema`, in order; values outside a feature's range are
clipped into it for the advice). Other SB3 algorithms are not integrated.

This module imports stable-baselines3 and torch; ``import rdr_advice`` never imports it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..advice import AdviceModel, NoAdvice, RuleAdvice, StateEncoder, States
from ..advised import AdvisedStep
from ..errors import ConfigError
from ..extras import require
from ..ppr import PPR, PPRConfig
from ..rdr import KnowledgeBase
from ..schema import FeatureSchema
from ..users import SOURCE_EXPLORE, SOURCE_POLICY, RuleUser, User, UserProfile

DQN = require("stable_baselines3", extra="sb3", purpose="rdr_advice.integrations.sb3").DQN

__all__ = ["AdvisedDQN", "observation_rows"]


def observation_rows(obs: np.ndarray, schema: FeatureSchema) -> np.ndarray:
    """``(n, d)`` raw feature rows of a batch of Box observations: component ``j`` is feature
    ``j`` of ``schema``, clipped into its range."""
    rows = np.asarray(obs, dtype=np.float64).reshape(len(obs), -1)
    if rows.shape[1] != len(schema.features):
        raise ConfigError(f"observations have {rows.shape[1]} components, the schema "
                          f"{len(schema.features)} features ({', '.join(schema.names)})")
    low = np.array([f.low if f.low is not None else -np.inf for f in schema.features])
    high = np.array([f.high if f.high is not None else np.inf for f in schema.features])
    return np.clip(rows, low, high)


class AdvisedDQN(DQN):
    """``stable_baselines3.DQN`` with a trainer's advice (module docstring).

    ``policy``, ``env`` and ``**kwargs`` are DQN's. ``rules``: the simulated trainer's knowledge
    (a :class:`~rdr_advice.rdr.KnowledgeBase` or a rule file's path); it advises as a
    :class:`~rdr_advice.users.RuleUser` with ``profile`` (default: always right, always there).
    ``user``: any informative :class:`~rdr_advice.users.User` instead (a person:
    ``ConsoleUser(schema)``, or the REPL's user). ``ppr``: the reuse schedule (a
    :class:`~rdr_advice.ppr.PPRConfig`; default psi 0.8, -0.05 per episode). ``schema``: the
    observation's features (default: the rules' schema, else the env's ``schema``, as a
    :class:`rdr_advice.wrappers.NamedFeatures` env publishes it).
    ``advice_model``: where the advice is kept (default: rules, :class:`RuleAdvice`, for a user
    that hands over rules, else :class:`NoAdvice`). ``log_interactions``: keep one record per
    interaction in :attr:`interaction_log`. ``advice_seed``: seeds the advised step's draws
    (default DQN's ``seed``).

    ``model.interactions`` is the number of interactions so far (all environments),
    ``model.reuses`` the steps that followed stored advice, ``model.advisor`` the step itself.
    """

    def __init__(self, policy, env, *, rules: KnowledgeBase | str | None = None,
                 user: User | None = None, ppr: PPRConfig | None = None,
                 profile: UserProfile | None = None, schema: FeatureSchema | None = None,
                 advice_model: AdviceModel | None = None, log_interactions: bool = False,
                 advice_seed: int | None = None, **kwargs: Any) -> None:
        super().__init__(policy, env, **kwargs)
        if not hasattr(self.action_space, "n"):
            raise ConfigError("AdvisedDQN needs a Discrete action space")
        if isinstance(rules, str) or hasattr(rules, "__fspath__"):
            from .. import load

            rules = load(rules)
        if rules is not None and not isinstance(rules, KnowledgeBase):
            raise ConfigError(f"rules must be a KnowledgeBase or a rule file's path, got "
                              f"{type(rules).__name__}")
        if user is None and rules is not None:
            user = RuleUser(rules, profile if profile is not None
                            else UserProfile(accuracy=1.0, availability=1.0))
        if schema is None and rules is not None:
            schema = rules.schema
        if schema is None:
            try:
                schema = self.env.get_attr("schema")[0]
            except AttributeError:
                schema = None
        if not isinstance(schema, FeatureSchema):
            raise ConfigError("AdvisedDQN needs the observation's features: pass rules= (a "
                              "rule file with a features block) or schema=")
        if len(schema.actions) != int(self.action_space.n):
            raise ConfigError(f"the schema names {len(schema.actions)} actions, the "
                              f"environment has {int(self.action_space.n)}")
        self.schema = schema
        n = self.n_envs
        if advice_model is None:
            advice_model = (RuleAdvice(n, schema) if user is not None and user.gives_rules
                            else NoAdvice(n, len(schema.actions)))
        seed = advice_seed if advice_seed is not None else self.seed
        self.advisor = AdvisedStep(advice_model, user, PPR(ppr, n), actions=schema.actions,
                                   log=log_interactions, rng=np.random.default_rng(seed))
        self._encoder = StateEncoder(schema)

    # -- what the integration adds -------------------------------------------------------
    @property
    def interactions(self) -> int:
        """Interactions so far (the user advised), over all environments."""
        return int(self.advisor.interactions.sum())

    @property
    def reuses(self) -> int:
        """Steps so far on which stored advice was followed, over all environments."""
        return int(self.advisor.reuses.sum())

    @property
    def interaction_log(self) -> list[dict] | None:
        """One record per interaction (``log_interactions=True``), else ``None``."""
        return self.advisor.log

    @property
    def advice_model(self) -> AdviceModel:
        return self.advisor.model

    def _own_action(self, learning_starts: int, n_envs: int):
        """DQN's own action and how it was chosen: random during the warm-up and with
        probability epsilon (DQN.predict's draws), else greedy."""
        if self.num_timesteps < learning_starts or np.random.rand() < self.exploration_rate:
            return (np.array([self.action_space.sample() for _ in range(n_envs)]),
                    SOURCE_EXPLORE)
        action, _ = self.policy.predict(self._last_obs, deterministic=True)
        return np.asarray(action).reshape(n_envs), SOURCE_POLICY

    def _sample_action(self, learning_starts: int, action_noise=None,
                       n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The advised step's action, returned as both the action and the buffer's action
        (collect_rollouts executes the first and stores the second)."""
        raw = observation_rows(self._last_obs, self.schema)
        states = States.from_raw(raw, self._encoder)
        advised = self.advisor.step(states, lambda: self._own_action(learning_starts, n_envs))
        action = advised.action.astype(self.action_space.dtype if hasattr(
            self.action_space, "dtype") and self.action_space.dtype is not None else np.int64)
        return action, action.copy()

    def _update_info_buffer(self, infos: list[dict[str, Any]],
                            dones: np.ndarray | None = None) -> None:
        super()._update_info_buffer(infos, dones)
        if dones is None:
            return
        ended = np.flatnonzero(dones)
        if ended.size:
            returns = [float(infos[i].get("episode", {}).get("r", 0.0)) for i in ended]
            self.advisor.end_episode(ended, returns=returns)

    def _excluded_save_params(self) -> list[str]:
        # the advisor holds the user (a person's terminal, a rule user) and the kept advice:
        # save the kept rules with rdr_advice's own store (model.advice_model.kbs)
        return [*super()._excluded_save_params(), "advisor", "_encoder"]
