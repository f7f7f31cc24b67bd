"""Rule-based simulated users, and a user made of a rule-based and a state-based one.

A :class:`RuleUser` holds a whole knowledge base (one of the shipped knowledge levels, or any
rule file). It is shown the state, the agent's intended action and how it was chosen, and for
each run independently:

1. it is available with probability ``profile.availability`` (uniform ``u[:, 0]``);
2. it stays silent where the agent's rules already answer (``query.rule_covered``, or
   ``query.covered``), where none of its own rules concludes an action, and where its conclusion
   agrees with the intended action;
3. otherwise it advises its conclusion -- with probability ``profile.accuracy`` (``u[:, 1]``),
   else an action drawn uniformly among the others (``u[:, 2]``) -- and hands over the rule that
   concluded, as a :class:`~rdr_advice.advice.HandedRule` whose condition is the rule's region
   in the user's tree (:func:`~rdr_advice.advice.rules.rule_region`: its effective condition
   without its exceptions), so that the agent's rule, wherever RDR puts it, concludes where the
   user's rule does.

Rule-based advice is informative only.

A :class:`RulesThenStates` user answers with its rule-based user where that one has a rule for
the state, and with its state-based user only where it has none (the broad agents' users: rules
where the trainer has them, single states elsewhere, which feed the clusters). Both parts see the same uniforms' positions
they would see alone: the rule part reads ``u[:, :3]``, the state part ``u[:, 3:6]``.
"""

from __future__ import annotations

import numpy as np

from ..advice.base import INFORMATIVE, ZERO, HandedRule, check_advice_type, count_true
from ..advice.rules import rule_region
from ..errors import ConfigError
from .base import Query, Response, User
from .presets import UserProfile

__all__ = ["RuleUser", "RulesThenStates"]


class RuleUser(User):
    """A simulated user who advises with the rules of a knowledge base (module docstring)."""

    uniforms_per_step = 3
    gives_rules = True

    def __init__(self, kb, profile: UserProfile, advice_type: str = INFORMATIVE) -> None:
        from ..rdr import KnowledgeBase

        if not isinstance(kb, KnowledgeBase):
            raise ConfigError(f"a RuleUser needs a KnowledgeBase, got {type(kb).__name__}")
        if not isinstance(profile, UserProfile):
            raise ConfigError(f"a RuleUser needs a UserProfile, got {type(profile).__name__}")
        if check_advice_type(advice_type) != INFORMATIVE:
            raise ConfigError("rule-based users give informative advice only (their rules "
                              "conclude actions)")
        self.kb = kb
        self.profile = profile
        self.advice_type = INFORMATIVE
        self.n_actions = len(kb.schema.actions)
        self._regions: dict[str, str] = {}

    def conclusions(self, states) -> tuple[np.ndarray, np.ndarray]:
        """Per row: the action the knowledge base concludes (``-1`` none) and the depth-first
        position of the concluding rule (``-1`` the root)."""
        action, position = self._conclusions(states)
        return action, position()

    def _conclusions(self, states) -> tuple[np.ndarray, object]:
        """:meth:`conclusions` with the positions as a function that works them out (most
        steps need only the actions): the knowledge base's compiled view, through its cell
        table where it has one (:meth:`rdr_advice.compiled.CompiledView.conclude_states`)."""
        return self.kb.compiled.conclude_states(states)

    def region(self, rule_name: str) -> str:
        """The condition text handed over with ``rule_name`` (cached)."""
        if rule_name not in self._regions:
            self._regions[rule_name] = rule_region(self.kb, rule_name).text()
        return self._regions[rule_name]

    def advise(self, query: Query, u: np.ndarray | None = None) -> Response:
        if u is None or u.ndim != 2 or u.shape[1] < self.uniforms_per_step:
            raise ConfigError(f"RuleUser needs {self.uniforms_per_step} uniforms per run and step")
        return self._answer(query, *self._draws(u))

    def for_block(self, u: np.ndarray):
        if u.ndim != 3 or u.shape[2] < self.uniforms_per_step:
            raise ConfigError(f"RuleUser.for_block needs (T, n, {self.uniforms_per_step}) "
                              f"uniforms, got shape {u.shape}")
        available, correct, other = self._draws(u)
        answer = self._answer
        return lambda query, t: answer(
            query, None if available is None else available[t],
            None if correct is None else correct[t], None if other is None else other[t])

    def _draws(self, u: np.ndarray):
        """Availability (``None``: always available) and, for an inaccurate user, whether the
        advice is right and the other action drawn before it skips the right one (``None``
        for an accurate user), from uniforms ``u`` (``(..., 3)``, one step or a block)."""
        profile = self.profile
        available = u[..., 0] < profile.availability if profile.availability < 1.0 else None
        if profile.accuracy >= 1.0:  # u < 1 always: the advice is the rule's
            return available, None, None
        return (available, u[..., 1] < profile.accuracy,
                (u[..., 2] * (self.n_actions - 1)).astype(np.int64))

    def _answer(self, query: Query, available, correct, other) -> Response:
        n = query.states.n
        covered = query.rule_covered if query.rule_covered is not None else query.covered
        # asked: available and not covered (for bools, a > b is a and not b)
        asked = ~covered if available is None else np.greater(available, covered)
        if not count_true(asked):
            return Response.silent(n)
        concluded, position = self._conclusions(query.states)
        given = asked & (concluded >= ZERO)
        given &= concluded != query.intended
        if not count_true(given):
            return Response.silent(n)
        position = position()
        if correct is None:
            action = np.where(given, concluded, -1)
        else:  # the other action skips the rule's: uniform over the others
            action = np.where(given, np.where(correct, concluded, other + (other >= concluded)),
                              -1)
        rules = {}
        names = self.kb.schema.actions
        for run in given.nonzero()[0]:
            pos = int(position[run])
            if pos < 0:  # the root's default concluded: no rule to hand over
                continue
            rule_name = self.kb.compiled.names[pos]
            rules[int(run)] = HandedRule(
                condition=self.region(rule_name), action=names[int(action[run])],
                name=rule_name, source=f"{self.kb.name or 'rules'}:{rule_name}")
        if len(rules) != count_true(given):  # root advice cannot be handed as a rule
            given = given.copy()
            for run in given.nonzero()[0]:
                if int(run) not in rules:
                    given[run] = False
                    action[run] = -1
        return Response(given, action, np.zeros(n), rules)


class RulesThenStates(User):
    """Rule-based advice where ``rules`` advises, else ``states``' single-state advice."""

    gives_rules = True

    def __init__(self, rules: RuleUser, states: User) -> None:
        if not isinstance(rules, RuleUser):
            raise ConfigError(f"RulesThenStates needs a RuleUser first, got {type(rules).__name__}")
        if states.advice_type != INFORMATIVE:
            raise ConfigError("RulesThenStates combines informative users")
        self.rules = rules
        self.states = states
        self.advice_type = INFORMATIVE
        self._split = rules.uniforms_per_step
        self.uniforms_per_step = rules.uniforms_per_step + states.uniforms_per_step

    def advise(self, query: Query, u: np.ndarray | None = None) -> Response:
        if u is None or u.shape[1] < self.uniforms_per_step:
            raise ConfigError(f"RulesThenStates needs {self.uniforms_per_step} uniforms per run "
                              "and step")
        first = self.rules.advise(query, u[:, : self._split])
        second = self.states.advise(query, u[:, self._split:])
        return self._combine(query, first, second)

    def for_block(self, u: np.ndarray):
        if u.ndim != 3 or u.shape[2] < self.uniforms_per_step:
            raise ConfigError(f"RulesThenStates.for_block needs (T, n, {self.uniforms_per_step})"
                              f" uniforms, got shape {u.shape}")
        first = self.rules.for_block(u[:, :, : self._split])
        second = self.states.for_block(u[:, :, self._split:])
        combine = self._combine
        return lambda query, t: combine(query, first(query, t), second(query, t))

    def _combine(self, query: Query, first: Response, second: Response) -> Response:
        if not second.any:
            return first
        knows_rule = self.rules._conclusions(query.states)[0] >= ZERO
        take = second.given & ~first.given & ~knows_rule
        return Response(first.given | take, np.where(take, second.action, first.action),
                        np.zeros(query.states.n), first.rules)
