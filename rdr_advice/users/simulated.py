"""State-based simulated users: an oracle, limited to what it knows, behind a user profile.

A :class:`StateUser` advises one state at a time. At each step, for each run independently:

1. it is *available* with probability ``profile.availability`` (uniform ``u[:, 0]``);
2. it stays silent where the agent's advice model already covers the state (informative) or the
   state-action pair (evaluative) -- ``query.covered``, always false for non-persistent agents
   -- and where its oracle knows nothing (the knowledge limits, action ``-1``);
   ``silence_covered=False`` advises covered states too (the [SEN] code's trainer, who advises
   at every decision it is available for);
3. otherwise it advises: with probability ``profile.accuracy`` (``u[:, 1]``) the oracle's
   advice, else, for informative advice, an action drawn uniformly among the *other* actions
   (``u[:, 2]``), and for evaluative advice the wrong sign. Evaluative advice judges the action
   the agent took: ``+1`` where it is the oracle's action, ``-1`` elsewhere.
   ``report_true_action=True`` adds the oracle's own action (before the accuracy noise) to
   informative responses as ``Response.true_action``.

Where it was asked (available, not covered) but its oracle knows nothing, the response marks
the row ``declined`` (a *knowledge silence*: the trainer was there and knows the state needs no
advice); an oracle that is ``complete`` never declines. Marking draws nothing and changes no
answer.

An :class:`Oracle` is anything that names the advised action for a batch of states;
:class:`KnowledgeOracle` is the knowledge of a rule base limited to where it concludes (the
state-based users MC-FULL, HALF, QUARTER, MIDDLE and SC-AVOID: the same knowledge as the
rule-based users, given state by state).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..advice.base import EVALUATIVE, INFORMATIVE, check_advice_type, count_true
from ..advice.states import States
from ..errors import ConfigError
from .base import Query, Response, User
from .presets import UserProfile

__all__ = ["Oracle", "KnowledgeOracle", "StateUser"]


class Oracle(ABC):
    """The advice a perfectly accurate trainer gives: an action per state, or ``-1``.

    ``complete`` declares that it advises every state (never ``-1``), which lets users skip a
    check.
    """

    n_actions: int
    complete: bool = False

    @abstractmethod
    def actions(self, states: States) -> np.ndarray:
        """``(n,)`` int: the advised action of each row, ``-1`` where it has no opinion."""


class KnowledgeOracle(Oracle):
    """A knowledge base as an oracle: its conclusion where a rule concludes, ``-1`` elsewhere
    (the root's ``none`` and stop rules give no advice)."""

    def __init__(self, kb) -> None:
        self.kb = kb
        self.n_actions = len(kb.schema.actions)

    def actions(self, states: States) -> np.ndarray:
        # the knowledge base's compiled view: its cell table where it has one, else a batch
        return self.kb.compiled.conclude_states(states)[0]


class StateUser(User):
    """A simulated user that advises single states (see the module docstring).

    ``silence_covered`` (default ``True``): stay silent where ``query.covered``;
    ``report_true_action`` (default ``False``, informative only): responses carry the oracle's
    action as ``true_action``. The defaults are the first wave's users, unchanged.
    """

    uniforms_per_step = 3

    def __init__(self, oracle: Oracle, profile: UserProfile, advice_type: str = INFORMATIVE, *,
                 silence_covered: bool = True, report_true_action: bool = False) -> None:
        if not isinstance(profile, UserProfile):
            raise ConfigError(f"a StateUser needs a UserProfile, got {type(profile).__name__}")
        for name, value in (("silence_covered", silence_covered),
                            ("report_true_action", report_true_action)):
            if not isinstance(value, (bool, np.bool_)):
                raise ConfigError(f"{name} must be True or False, got {value!r}")
        self.silence_covered = bool(silence_covered)
        self.oracle = oracle
        self.profile = profile
        self.advice_type = check_advice_type(advice_type)
        self.n_actions = int(oracle.n_actions)
        if self.advice_type == INFORMATIVE and self.n_actions < 2 and profile.accuracy < 1:
            raise ConfigError("an inaccurate informative user needs at least two actions")
        if report_true_action and self.advice_type != INFORMATIVE:
            raise ConfigError("report_true_action applies to informative advice (an action)")
        self.reports_true_action = bool(report_true_action)

    def advise(self, query: Query, u: np.ndarray | None = None) -> Response:
        if u is None or u.ndim != 2 or u.shape[1] < self.uniforms_per_step:
            raise ConfigError(f"StateUser needs {self.uniforms_per_step} uniforms per run and step")
        return self._answer(query, *self._draws(u))

    def for_block(self, u: np.ndarray):
        if u.ndim != 3 or u.shape[2] < self.uniforms_per_step:
            raise ConfigError(f"StateUser.for_block needs (T, n, {self.uniforms_per_step}) "
                              f"uniforms, got shape {u.shape}")
        available, first, second = self._draws(u)
        answer = self._answer
        if available is None and first is None:
            return lambda query, t: answer(query, None, None, None)
        if first is None:
            return lambda query, t: answer(query, available[t], None, None)
        if available is None:
            return lambda query, t: answer(query, None, first[t], second[t])
        return lambda query, t: answer(query, available[t], first[t], second[t])

    def _draws(self, u: np.ndarray):
        """The per-step draws from uniforms ``u`` (``(..., 3)``, one step or a block):
        availability (``None`` when always available) and, for an inaccurate user, informative:
        whether the advice is the oracle's and the index of the other action drawn (before it
        skips the oracle's); evaluative: the sign to give where the agent acted as the oracle
        would, and where it did not (``None, None`` for an accurate user)."""
        profile = self.profile
        available = u[..., 0] < profile.availability if profile.availability < 1.0 else None
        if profile.accuracy >= 1.0:
            return available, None, None
        correct = u[..., 1] < profile.accuracy
        if self.advice_type == EVALUATIVE:
            agree = np.where(correct, 1.0, -1.0)  # the oracle's sign is +1 where it agrees
            return available, agree, -agree
        return available, correct, (u[..., 2] * (self.n_actions - 1)).astype(np.int64)

    def _answer(self, query: Query, available, first, second) -> Response:
        if not self.silence_covered:  # asked wherever available
            n = query.states.n
            asked = np.ones(n, dtype=bool) if available is None else np.asarray(available)
        else:
            covered = query.covered
            # asked: available and not covered (for bools, a > b is a and not b)
            asked = ~covered if available is None else np.greater(available, covered)
        if not count_true(asked):
            return Response.silent(query.states.n)
        oracle = self.oracle.actions(query.states)
        if self.oracle.complete:
            given, declined = asked, None
        else:  # asked where the oracle knows nothing: a knowledge silence
            given = asked & (oracle >= 0)
            declined = np.greater(asked, given)
        silent = Response.silent(query.states.n)
        if self.advice_type == EVALUATIVE:
            agrees = np.asarray(query.intended) == oracle
            sign = np.where(agrees, 1.0, -1.0) if first is None else np.where(agrees, first, second)
            return Response(given, silent.action, np.where(given, sign, silent.evaluation),
                            declined=declined)
        if first is None:
            advised = oracle
        else:  # the other action skips the oracle's: uniform over the others
            advised = np.where(first, oracle, second + (second >= oracle))
        if self.reports_true_action:
            return Response(given, np.where(given, advised, silent.action), silent.evaluation,
                            true_action=np.where(given, oracle, silent.action),
                            declined=declined)
        return Response(given, np.where(given, advised, silent.action), silent.evaluation,
                        declined=declined)
