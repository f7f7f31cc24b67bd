"""The one interface of the learners: :class:`Agent` (train, close, a typed result).

Every learner the experiment runner and the commands drive, the batched tabular Q-learners
(:class:`agents.tabular.TabularAgent`), the DQN (:class:`agents.dqn.DQNAgent`, one run) and a
DQN's runs trained one after another (:class:`agents.dqn.RunAfterRun`, what
:func:`agents.factory.build_agent` returns for the ``dqn-mlp`` and ``dqn-cnn`` learners),
has this shape; the runner and ``rdr-advice train`` call nothing else of it. A learner of your
own that trains episodes and reports a :class:`~agents.tabular.TrainingResult` fits it too (a
structural protocol: no base class to inherit). stable-baselines3's learners keep their own
interface (``learn``); :mod:`rdr_advice.integrations.sb3` advises them.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from .tabular import TrainingResult

__all__ = ["Agent", "TrainingResult"]


@runtime_checkable
class Agent(Protocol):
    """A learner: :meth:`train` runs episodes and returns what they produced (per run and
    episode: steps, rewards, interactions, reuses); :meth:`close` releases its environments.
    A ``KeyboardInterrupt`` raised while training carries the finished episodes' result as its
    ``result`` attribute."""

    def train(self, episodes: int, *, progress=False,
              greedy_every: int | None = None) -> TrainingResult:
        """Train ``episodes`` episodes (``progress``: a bar or a callable; ``greedy_every``:
        one greedy episode after every N)."""
        ...

    def close(self) -> None:
        """Close the environments the agent made or was given."""
        ...
