"""Progress of a training call: a tqdm bar, a caller's callback, or nothing.

``progress`` arguments of the agents' ``train`` methods take ``False`` (nothing), ``True`` (a
tqdm bar on stderr) or a callable, which is called with each increment (a positive int: newly
completed episodes of the slowest run, or steps when training for a step budget). The
experiment runner passes a callable to draw one bar for many units and processes.
"""

from __future__ import annotations

from collections.abc import Callable

from rdr_advice.errors import ConfigError

__all__ = ["progress_bar"]


class _Callback:
    """The part of tqdm's interface the training loops use, forwarding increments."""

    def __init__(self, report: Callable[[int], None]) -> None:
        self._report = report

    def update(self, n: int) -> None:
        if n > 0:
            self._report(int(n))

    def close(self) -> None:
        pass


def progress_bar(progress, total: int, unit: str):
    """A bar-like object with ``update(n)`` and ``close()`` for ``progress`` (module
    docstring), or ``None`` for no progress; ``unit`` names what ``total`` counts."""
    if progress is False or progress is None:
        return None
    if progress is True:
        from tqdm import tqdm

        return tqdm(total=total, unit=unit.rstrip("s"), desc="training", leave=False)
    if callable(progress):
        return _Callback(progress)
    raise ConfigError(f"progress must be True, False or a callable, got {progress!r}")
