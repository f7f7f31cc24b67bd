"""One advised step: advice lookup -> PPR -> the user -> record -> log.

The loop every learner with a trainer runs, once per step, for a batch of ``n`` runs (row ``i``
= run ``i``; ``n = 1`` is ordinary single-agent use)::

    stored     = model.lookup(states)                  # the kept advice, if any
    follow     = PPR follows stored advice (u[:, 0])   # probability psi, where stored
    intended   = stored action where followed, else the learner's own action
    response   = user.advise(query, u[:, 1:])          # where it advises: an interaction
    executed   = the user's action where it advised (always executed), else intended
    model.record(...)                                  # a rule user's rule refines the rules
    log                                                # one record per interaction

:class:`AdvisedStep` does exactly that and counts: ``interactions`` and ``reuses`` per run,
the episode and the step within it that each :class:`~rdr_advice.users.Query` shows. Call
:meth:`AdvisedStep.step` once per step (it ends the step for PPR's per-step schedules) and
:meth:`AdvisedStep.end_episode` when an episode of a run ends. The learner's own action is
given as an array, or as a function called only when some run does not follow stored advice
(a DQN's forward pass is skipped then).

For learners that place PPR elsewhere (the robot DQN's ``reuse="random-branch"``, the [SEN]
code's) the two halves are public: :meth:`AdvisedStep.lookup` and :meth:`AdvisedStep.follow` (lookup, then PPR) and
:meth:`AdvisedStep.consult` (user, record, log), followed by :meth:`AdvisedStep.end_step`.

Randomness is the caller's: a step takes ``uniforms_per_step`` uniforms per run (one for PPR,
then the user's), given as ``u``, or drawn from the ``rng`` the step was made with.

Informative advice only (advice asked before the action). The batched tabular agent
(:mod:`agents.tabular`) runs the same step in its own vectorised form over blocks of uniforms,
with evaluative advice, finished runs and knowledge silences; ``tests/test_advised.py`` checks
that the two agree step for step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from .advice.base import INFORMATIVE, AdviceModel, Lookup, count_true
from .advice.rules import RuleAdvice
from .advice.states import States
from .errors import ConfigError
from .ppr import PPR, PPRConfig
from .users.base import SOURCE_ADVICE, SOURCE_POLICY, SOURCE_REUSE, EpisodeEnd, Query, \
    Response, User
from .wording import counted

__all__ = ["AdvisedStep", "Advised", "Stored", "check_rules_user"]

OwnAction = int | Sequence[int] | np.ndarray | Callable[[], object]


def check_rules_user(model: AdviceModel, user: User) -> None:
    """Refuse (``ConfigError``) a rule model with a user whose advice comes without rules."""
    if isinstance(model, RuleAdvice) and not user.gives_rules:
        raise ConfigError("a rule-based advice model keeps advice that comes with rules; this "
                          "user advises single states (use the broad model, which keeps both)")


class Stored(NamedTuple):
    """The kept advice of one step, and whether PPR follows it (``(n,)`` arrays each).

    ``lookup``: the model's :class:`~rdr_advice.advice.Lookup`; ``covered``: where it holds
    advice; ``follow``: where PPR follows it; ``probability``: the probability it was followed
    with (0 where not covered)."""

    lookup: Lookup
    covered: np.ndarray
    follow: np.ndarray
    probability: np.ndarray


class Advised(NamedTuple):
    """How one step's action was chosen, per run (``(n,)`` arrays).

    ``action``: the action to execute; ``source``: how it was chosen (``SOURCE_POLICY``,
    ``SOURCE_EXPLORE``, ``SOURCE_REUSE`` or ``SOURCE_ADVICE``); ``intended``: the action before
    the user (the learner's own, or the stored advice PPR followed); ``covered``: where the
    model held advice; ``reused``: where PPR followed it; ``given``: where the user advised
    (one interaction each); ``probability``: the probability of following the stored advice
    (0 where none); ``response``: the user's :class:`~rdr_advice.users.Response`."""

    action: np.ndarray
    source: np.ndarray
    intended: np.ndarray
    covered: np.ndarray
    reused: np.ndarray
    given: np.ndarray
    probability: np.ndarray
    response: Response


class AdvisedStep:
    """The advised step of ``n`` runs: an advice model, a user and PPR (module docstring).

    ``model``: an informative :class:`~rdr_advice.advice.AdviceModel` of ``n`` runs (a
    ``NoAdvice`` for advice on its own step only). ``user``: a :class:`~rdr_advice.users.User`
    (simulated, rule-based or a person), or ``None`` (no one advises: stored advice only).
    ``ppr``: a :class:`~rdr_advice.ppr.PPRConfig` or a :class:`~rdr_advice.ppr.PPR` of ``n``
    runs (default: psi 0.8, -0.05 per episode). ``actions``: the action names (queries and the
    log). ``runs``: the run ids the log names (default ``0 .. n-1``). ``log``: keep one record
    per interaction in :attr:`log`. ``store_true_action``: record the user's
    ``Response.true_action`` instead of the executed one. ``rng``: a
    ``numpy.random.Generator`` that draws the uniforms a step is not given.
    """

    def __init__(self, model: AdviceModel, user: User | None = None,
                 ppr: PPRConfig | PPR | None = None, *, actions: Sequence[str],
                 runs: Sequence[int] | None = None, log: bool = False,
                 store_true_action: bool = False,
                 rng: np.random.Generator | None = None) -> None:
        if not isinstance(model, AdviceModel):
            raise ConfigError(f"model must be an AdviceModel, got {type(model).__name__}")
        if model.advice_type != INFORMATIVE:
            raise ConfigError("the advised step takes informative advice; this model keeps "
                              f"{model.advice_type} advice")
        if user is not None:
            if not isinstance(user, User):
                raise ConfigError(f"user must be a User or None, got {type(user).__name__}")
            if user.advice_type != INFORMATIVE:
                raise ConfigError(f"the advised step takes informative advice; the user gives "
                                  f"{user.advice_type} advice")
            check_rules_user(model, user)
        if store_true_action and model.persistent and (
                user is None or not user.reports_true_action):
            raise ConfigError("store_true_action needs a user that reports its true action "
                              "(StateUser(..., report_true_action=True))")
        self.n_runs = model.n_runs
        self.actions = tuple(str(a) for a in actions)
        if len(self.actions) != model.n_actions:
            raise ConfigError(f"{counted(len(self.actions), 'action name')} for a model of "
                              f"{counted(model.n_actions, 'action')}")
        if ppr is None or isinstance(ppr, PPRConfig):
            ppr = PPR(ppr, self.n_runs)
        if not isinstance(ppr, PPR) or ppr.n_runs != self.n_runs:
            raise ConfigError(f"ppr must be a PPRConfig or a PPR of {self.n_runs} runs, got "
                              f"{ppr!r}")
        self.model, self.user, self.ppr = model, user, ppr
        self.runs = tuple(range(self.n_runs)) if runs is None else tuple(int(r) for r in runs)
        if len(self.runs) != self.n_runs:
            raise ConfigError(f"{len(self.runs)} run ids for {counted(self.n_runs, 'run')}")
        self.store_true_action = bool(store_true_action) and model.persistent
        self.rng = rng
        #: one dict per interaction when logging (run, episode, step, state, intended, advice,
        #: source ``"state"`` or ``"rule"``, the handed-over ``rule``, the ``stored`` action)
        self.log: list[dict] | None = [] if log else None
        #: ``(n,)`` interactions and reuses so far, per run
        self.interactions = np.zeros(self.n_runs, dtype=np.int64)
        self.reuses = np.zeros(self.n_runs, dtype=np.int64)
        #: ``(n,)`` the current episode of each run and its step within it (what queries show)
        self.episode = np.zeros(self.n_runs, dtype=np.int64)
        self.step_in_episode = np.zeros(self.n_runs, dtype=np.int64)
        self._rows = np.arange(self.n_runs, dtype=np.int64)
        self._no_cover = np.zeros(self.n_runs, dtype=bool)
        self._rule_covers = getattr(model, "rule_covers", None)

    @property
    def uniforms_per_step(self) -> int:
        """Uniforms a step takes per run: one for PPR, then the user's."""
        return 1 + (self.user.uniforms_per_step if self.user is not None else 0)

    # -- one step ------------------------------------------------------------------------
    def step(self, states: States | Mapping[str, object], own: OwnAction,
             u: np.ndarray | None = None, *, source: int | np.ndarray = SOURCE_POLICY
             ) -> Advised:
        """Choose the action of one step: lookup, PPR, the learner's own action where stored
        advice is not followed, the user, record, log; then end the step for PPR.

        ``states``: the batch's :class:`~rdr_advice.advice.States`, or one run's case (a
        mapping of feature names to values). ``own``: the learner's actions (an int, or ``(n,)``
        ints) with their ``source`` codes, or a function of no arguments returning them (or
        ``(actions, sources)``), called only when some run does not follow stored advice.
        ``u``: ``(n, uniforms_per_step)`` uniforms in ``[0, 1)`` (column 0 for PPR, the rest
        the user's); ``None`` draws them from the step's ``rng``."""
        states = self._as_states(states)
        u = self._uniforms(u)
        stored = self.reuse(states, u[:, 0])
        follow = stored.follow
        if count_true(follow) == self.n_runs:
            action = stored.lookup.value.astype(np.int64)
            how = np.full(self.n_runs, SOURCE_REUSE, dtype=np.int64)
        else:
            if callable(own):
                own = own()
                if isinstance(own, tuple):
                    own, source = own
            action = self._actions(own)
            how = np.broadcast_to(np.asarray(source, dtype=np.int64), (self.n_runs,))
            if count_true(follow):
                action = np.where(follow, stored.lookup.value, action)
                how = np.where(follow, SOURCE_REUSE, how)
        advised = self.consult(states, action, how, stored, u[:, 1:])
        self.end_step()
        return advised

    def reuse(self, states: States, u_ppr: np.ndarray) -> Stored:
        """Look the stored advice up and draw PPR's choice (``u_ppr``: ``(n,)`` uniforms):
        :meth:`lookup`, then :meth:`follow`."""
        return self.follow(self.lookup(states), u_ppr)

    def lookup(self, states: States) -> Stored:
        """The stored advice of ``states`` and the probability of following it (nothing
        followed yet). For a model that keeps nothing, nothing is covered."""
        lookup = self.model.lookup(states)
        if not self.model.persistent:
            none = self._no_cover
            return Stored(lookup, none, none, np.zeros(self.n_runs))
        covered = lookup.entry >= 0
        return Stored(lookup, covered, self._no_cover, self.ppr.probability(lookup.entry))

    def follow(self, stored: Stored, u_ppr: np.ndarray) -> Stored:
        """Draw whether PPR follows ``stored`` (``u_ppr``: ``(n,)`` uniforms); counts the
        reuses (under ``entry-use`` a followed entry's rate decays)."""
        if not self.model.persistent:
            return stored
        follow = self.ppr.reuse(stored.lookup.entry, u_ppr, found=stored.covered)
        self.reuses += follow
        return stored._replace(follow=follow)

    def consult(self, states: States, intended: np.ndarray, source: np.ndarray,
                stored: Stored, u_user: np.ndarray | None = None) -> Advised:
        """Show the user the intended actions and their sources; where it advises, execute
        and (persistent models) record its advice, with its rule, and log it. Counts the
        interactions and the step; PPR's step is ended by :meth:`end_step`."""
        intended = np.asarray(intended, dtype=np.int64)
        source = np.asarray(source, dtype=np.int64)
        user = self.user
        response = Response.silent(self.n_runs)
        action = intended
        if user is not None:
            query = Query(states, intended, source, stored.covered, self.actions,
                          episode=self.episode.copy(), step=self.step_in_episode.copy(),
                          rule_covered=(self._rule_covers(states) if self._rule_covers
                                        else None))
            response = user.advise(query, u_user)
        given = response.given
        if count_true(given):
            action = np.where(given, response.action, intended)
            source = np.where(given, SOURCE_ADVICE, source)
            self.interactions += given
            picked = given.nonzero()[0]
            kept = response.true_action if self.store_true_action else response.action
            if self.log is not None:
                self._log(states, picked, intended, response, kept)
            if self.model.persistent:
                rules = ([response.rules.get(int(r)) for r in picked] if response.rules
                         else None)
                entries = self.model.record(picked, states, kept[picked], rules=rules)
                if self.ppr.config.per_entry:
                    self.ppr.advised(picked, entries)
        self.step_in_episode += 1
        return Advised(action, source, intended, stored.covered, stored.follow, given,
                       stored.probability, response)

    def end_step(self) -> None:
        """End the step for PPR (its per-step schedule lowers every entry's rate)."""
        if self.ppr.config.per_entry:
            self.ppr.end_step()

    def end_episode(self, runs: Sequence[int] | np.ndarray | None = None, *,
                    steps: Sequence[int] | np.ndarray | None = None,
                    returns: Sequence[float] | np.ndarray | None = None) -> None:
        """Runs ``runs`` (rows; default all) ended an episode: tell the user (with the
        episodes' ``steps``, default the steps advised, and ``returns``, default 0), then
        PPR, and start the next episode's count."""
        rows = self._rows if runs is None else np.asarray(runs, dtype=np.int64).reshape(-1)
        if self.user is not None:
            lengths = (self.step_in_episode[rows] if steps is None
                       else np.asarray(steps, dtype=np.int64).reshape(-1))
            totals = (np.zeros(rows.shape[0]) if returns is None
                      else np.asarray(returns, dtype=np.float64).reshape(-1))
            self.user.episodes_ended(EpisodeEnd(rows, self.episode[rows].copy(), lengths,
                                                totals))
        self.ppr.end_episode(rows)
        self.episode[rows] += 1
        self.step_in_episode[rows] = 0

    # -- helpers -------------------------------------------------------------------------
    def _as_states(self, states) -> States:
        if isinstance(states, States):
            if states.n != self.n_runs:
                raise ConfigError(f"the batch has {counted(states.n, 'row')}, the advised "
                                  f"step {counted(self.n_runs, 'run')}")
            return states
        if isinstance(states, Mapping):
            if self.n_runs != 1:
                raise ConfigError(f"a case is one run's state; this advised step has "
                                  f"{self.n_runs} runs (pass States)")
            return States(1, features={name: np.array([value]) for name, value in
                                       states.items()})
        raise ConfigError(f"states must be States or a case (a mapping of feature names to "
                          f"values), got {type(states).__name__}")

    def _uniforms(self, u) -> np.ndarray:
        width = self.uniforms_per_step
        if u is None:
            if self.rng is None:
                raise ConfigError("step() needs its uniforms u=, or an AdvisedStep made with "
                                  "rng= (a numpy Generator)")
            return self.rng.random((self.n_runs, width))
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (self.n_runs, width):
            u = u.reshape(self.n_runs, -1) if u.size == self.n_runs * width else u
            if u.shape != (self.n_runs, width):
                raise ConfigError(f"u must hold {width} uniforms per run, shape "
                                  f"({self.n_runs}, {width}); got {np.shape(u)}")
        return u

    def _actions(self, own) -> np.ndarray:
        action = np.asarray(own, dtype=np.int64).reshape(-1)
        if action.shape[0] == 1 and self.n_runs > 1:
            action = np.repeat(action, self.n_runs)
        if action.shape[0] != self.n_runs or count_true(
                action.view(np.uint64) >= len(self.actions)):
            raise ConfigError(f"the learner's actions must be {self.n_runs} ints in "
                              f"[0, {len(self.actions)}), got {own!r}")
        return action

    def _log(self, states, picked, intended, response, kept) -> None:
        names = self.actions
        for i in picked:
            i = int(i)
            record = {"run": self.runs[i], "episode": int(self.episode[i]),
                      "step": int(self.step_in_episode[i]), "state": states.case(i),
                      "intended": names[int(intended[i])],
                      "advice": names[int(response.action[i])]}
            rule = response.rules.get(i) if response.rules else None
            record["source"] = "rule" if rule is not None else "state"
            if rule is not None:
                record["rule"] = {"name": rule.name, "condition": rule.condition,
                                  "action": rule.action, "from": rule.source}
            if self.store_true_action:
                record["stored"] = names[int(kept[i])]
            self.log.append(record)
