"""A bounded, strided sample of the states an agent visits, for coverage where the agent goes.

:class:`VisitedStates` keeps every ``stride``-th state it is shown, and no more than ``limit``
of them: when it is full it drops every other state kept and doubles the stride. What it holds
is therefore always the states at visits ``0, stride, 2 * stride, ...`` -- evenly spread over
everything seen so far, with between ``limit / 2`` and ``limit`` states once it has been full --
and it draws no random numbers, so keeping it changes nothing in training. Each visit costs a
counter and a comparison; a case is built only for the visits that are kept::

    visited = VisitedStates(limit=4)
    for t in range(10):
        if visited.due():
            visited.keep({"t": t})
    [s["t"] for s in visited.states]  # [0, 4, 8]: stride 4 after two thinnings

The interactive trainer's user (:class:`~rdr_advice.users.human.HumanUser`) keeps one per run
for the REPL's ``coverage`` command; :func:`rdr_advice.testing.coverage_of` measures a knowledge
base over its :attr:`~VisitedStates.states`.
"""

from __future__ import annotations

from collections.abc import Mapping

from .errors import ConfigError
from .wording import counted

__all__ = ["VisitedStates", "DEFAULT_LIMIT"]

#: how many states a :class:`VisitedStates` keeps at most unless told otherwise
DEFAULT_LIMIT = 4096


class VisitedStates:
    """Every :attr:`stride`-th visited state, at most ``limit`` of them (module docstring).

    :attr:`seen` counts the visits (:meth:`due` calls), :attr:`states` holds the kept cases in
    visit order, :attr:`stride` is the current spacing (1, 2, 4, ...).
    """

    def __init__(self, limit: int = DEFAULT_LIMIT) -> None:
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 2:
            raise ConfigError(f"a visited-state sample keeps at least 2 states; got limit "
                              f"{limit!r}")
        self.limit = limit
        self.stride = 1
        self.seen = 0
        self._states: list[dict] = []
        self._due = False

    def due(self) -> bool:
        """Count one visit; whether its state is to be kept (then pass it to :meth:`keep`)."""
        self._due = self.seen % self.stride == 0
        self.seen += 1
        return self._due

    def keep(self, case: Mapping) -> None:
        """Keep the state of the visit that :meth:`due` just said is due."""
        if not self._due:
            raise ConfigError("keep() follows a due() that returned True (one state per due "
                              "visit)")
        self._due = False
        self._states.append(dict(case))
        if len(self._states) > self.limit:
            del self._states[1::2]
            self.stride *= 2

    @property
    def states(self) -> tuple[dict, ...]:
        """The kept cases, in visit order."""
        return tuple(self._states)

    def __len__(self) -> int:
        return len(self._states)

    def describe(self) -> str:
        """``412 of the 4117 states visited so far (every 16th)`` and the like."""
        every = "every state" if self.stride == 1 else f"every {_ordinal(self.stride)}"
        return (f"{len(self._states)} of the {counted(self.seen, 'state')} visited so far "
                f"({every})")


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"
