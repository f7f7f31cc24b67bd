"""The user interface: whoever advises the agent, simulated or a person at a terminal.

On each step an agent shows its users a :class:`Query` for a batch of runs (row ``i`` = run
``i``) and gets a :class:`Response` back:

* informative advice is asked *before* the agent acts: ``query.intended`` is the action it is
  about to take and ``query.source`` how it chose it; the user may answer with an action to take
  instead (and, optionally, a :class:`~rdr_advice.advice.HandedRule` that generalises it);
* evaluative advice is asked *after* the agent acted: ``query.intended`` is the action it took
  in ``query.states``; the user may answer with an evaluation (``+1`` good, ``-1`` bad).

``query.covered`` says where the agent's advice model already answers for the state (informative)
or the state-action pair (evaluative): users of a persistent agent stay silent there. A response
counts as an *interaction* exactly where ``response.given`` is true; reusing stored advice never
counts. ``response.declined`` marks a *knowledge silence*: the user was there and was asked (not
covered) but knows that the state needs no advice; it is not an interaction, and it differs from
not being there (unavailable) or not being asked (covered), which say nothing about the state.

Randomness: a simulated user declares ``uniforms_per_step``; the agent hands it that many
uniforms per run and step (``u`` of shape ``(n, uniforms_per_step)``) drawn from each run's own
stream, so every run's user is independent of the others and of the batch size. A person
declares 0 and ignores ``u``.

Blocks of steps: an agent that draws its uniforms for ``T`` steps at once may call
:meth:`User.for_block` with all of them (``(T, n, uniforms_per_step)``) and answer step ``t``'s
query with the function it returns. The answers are exactly those of :meth:`User.advise` with
``u[t]``; a simulated user uses the block to make its per-step draws (available or not,
accurate or not) for the whole block in a few array operations instead of on every step.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from ..advice.base import EVALUATIVE, INFORMATIVE, HandedRule, count_true
from ..advice.states import States

__all__ = [
    "SOURCE_POLICY",
    "SOURCE_EXPLORE",
    "SOURCE_REUSE",
    "SOURCE_ADVICE",
    "SOURCE_NAMES",
    "Query",
    "Response",
    "EpisodeEnd",
    "User",
]

#: how an action was chosen: the greedy policy, exploration, reused stored advice, live advice
SOURCE_POLICY, SOURCE_EXPLORE, SOURCE_REUSE, SOURCE_ADVICE = 0, 1, 2, 3
SOURCE_NAMES = ("policy", "explore", "reuse", "advice")

_NO_RULES: Mapping = MappingProxyType({})
_SILENT: dict = {}


class Query(NamedTuple):
    """What the agent shows its user on one step, for ``states.n`` runs.

    ``intended``: ``(n,)`` int, the action about to be taken (informative) or just taken
    (evaluative). ``source``: ``(n,)`` int, one of the ``SOURCE_*`` codes. ``covered``: ``(n,)``
    bool, the agent's advice model already answers here. ``action_names`` name the action
    indices. ``episode`` and ``step``: ``(n,)`` int, where each run is (for people and logs).
    ``rule_covered``: ``(n,)`` bool, where the agent's *rules* answer, for models that keep
    rules beside single-state advice (the broad model); ``None`` means the same as ``covered``.
    A rule-based user is silent only where rules answer.
    """

    states: States
    intended: np.ndarray
    source: np.ndarray
    covered: np.ndarray
    action_names: tuple[str, ...]
    episode: np.ndarray | None = None
    step: np.ndarray | None = None
    rule_covered: np.ndarray | None = None


class Response(NamedTuple):
    """A user's answer for a batch of runs.

    ``given``: ``(n,)`` bool, where the user advised (each true row is one interaction).
    ``action``: ``(n,)`` int, the advised action (informative; ``-1`` where not given).
    ``evaluation``: ``(n,)`` float, the evaluation (evaluative; ``0.0`` where not given).
    ``rules``: run index -> the rule handed over with that run's advice (rule-based advice).
    ``true_action``: ``(n,)`` int or ``None``: for a user that reports it
    (:attr:`User.reports_true_action`), the action its oracle meant where it advised, before
    the accuracy noise made ``action`` a wrong one (``-1`` where not given); an agent that keeps
    the trainer's true action ([SEN] code) stores this one.
    ``declined``: ``(n,)`` bool or ``None``: where the user was available and asked (the agent's
    model did not cover the state) and gave no advice because its knowledge has none for the
    state (a *knowledge silence*, evidence that the state needs no advice); never true where
    ``given`` is. ``None`` (the default, and every user that does not tell) means no row is
    known to be a knowledge silence. Agents log it (``TrainingResult.silence_log``); it changes
    nothing in training.
    """

    given: np.ndarray
    action: np.ndarray
    evaluation: np.ndarray
    rules: Mapping[int, HandedRule] = _NO_RULES
    true_action: np.ndarray | None = None
    declined: np.ndarray | None = None

    @classmethod
    def silent(cls, n: int) -> "Response":
        """No advice for any of ``n`` runs (read-only arrays, shared between calls)."""
        found = _SILENT.get(n)
        if found is None:
            arrays = (np.zeros(n, dtype=bool), np.full(n, -1, dtype=np.int64), np.zeros(n))
            for arr in arrays:
                arr.flags.writeable = False
            found = _SILENT[n] = cls(*arrays)
        return found

    @property
    def any(self) -> bool:
        """Whether any run got advice."""
        return bool(count_true(self.given))


class EpisodeEnd(NamedTuple):
    """Episodes that just ended, one row per run that ended one: ``runs`` (the rows of the
    batch), the ``episodes`` that ended (0-based, per run), their ``steps`` (the environment's
    steps) and ``rewards`` (the environment's return of the episode)."""

    runs: np.ndarray
    episodes: np.ndarray
    steps: np.ndarray
    rewards: np.ndarray


class User(ABC):
    """Anyone who advises an agent (see the module docstring).

    ``advice_type`` is ``"informative"`` or ``"evaluative"``; ``uniforms_per_step`` the number
    of uniforms :meth:`advise` needs per run and step; ``gives_rules`` whether its advice can come
    with rules (an agent whose advice model cannot keep rules refuses such a user);
    ``reports_true_action`` whether its responses carry ``true_action``.
    """

    advice_type: str = INFORMATIVE
    uniforms_per_step: int = 0
    gives_rules: bool = False
    reports_true_action: bool = False

    @abstractmethod
    def advise(self, query: Query, u: np.ndarray | None = None) -> Response:
        """Answer ``query``; ``u`` is ``(n, uniforms_per_step)`` uniforms in ``[0, 1)``."""

    def for_block(self, u: np.ndarray) -> Callable[[Query, int], Response]:
        """A function ``answer(query, t)`` equal to ``advise(query, u[t])`` for the ``T``
        steps of a block of uniforms ``u`` (``(T, n, uniforms_per_step)``, read when called
        and not kept past the block). Users with per-step draws override it to make them for
        the whole block at once; the default simply calls :meth:`advise`."""
        advise = self.advise
        return lambda query, t: advise(query, u[t])

    def episodes_ended(self, ended: EpisodeEnd) -> None:
        """The agent's note that episodes ended, before the next ones begin (an environment
        that keeps its final state until then still shows it). The default does nothing; a
        person's user sums the episodes up at its next pause. The agent draws nothing for
        it and its training does not depend on it."""

    @property
    def evaluative(self) -> bool:
        return self.advice_type == EVALUATIVE
