"""The argument checks shared by configurations and constructors: one meaning of "an int" and
"a number" (numpy scalars included, bools excluded) for every error message that asks for one.
"""

from __future__ import annotations

import numpy as np

from .errors import ConfigError

__all__ = ["is_int", "is_number", "positive_int"]


def is_int(value) -> bool:
    """``value`` is a Python or numpy integer, not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_number(value) -> bool:
    """``value`` is a Python or numpy int or float, not a bool."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def positive_int(name: str, value) -> int:
    """``value`` as an int when it is one and at least 1; else :class:`ConfigError` naming
    ``name``."""
    if not is_int(value) or value < 1:
        raise ConfigError(f"{name} must be a positive int, got {value!r}")
    return int(value)
