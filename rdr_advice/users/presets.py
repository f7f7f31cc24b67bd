"""The six simulated users of [NCA] Table 1 (the seed's table is the informative half).

Availability is the probability that the user interacts at a step; accuracy the probability that
the advice is the oracle's (otherwise a uniformly drawn other action, or for evaluative advice the
wrong sign). Realistic values come from a human trial; pessimistic ones are half the realistic.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..advice.base import EVALUATIVE, INFORMATIVE, check_advice_type
from ..errors import ConfigError, suggestion

__all__ = ["UserProfile", "PRESETS", "PRESET_LEVELS", "preset"]

PRESET_LEVELS = ("optimistic", "realistic", "pessimistic")


@dataclass(frozen=True)
class UserProfile:
    """How available and how accurate a simulated user is."""

    accuracy: float
    """Probability that given advice is the oracle's (else a wrong action or the wrong sign)."""
    availability: float
    """Probability that the user interacts at a step (where it may advise at all)."""

    def __post_init__(self) -> None:
        for name in ("accuracy", "availability"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not 0.0 <= value <= 1.0:
                raise ConfigError(f"user {name} must be a number in [0, 1], got {value!r}")


#: (advice type, level) -> profile, [NCA] Table 1
PRESETS: dict[tuple[str, str], UserProfile] = {
    (EVALUATIVE, "optimistic"): UserProfile(accuracy=1.0, availability=1.0),
    (EVALUATIVE, "realistic"): UserProfile(accuracy=0.48470, availability=0.26860),
    (EVALUATIVE, "pessimistic"): UserProfile(accuracy=0.24235, availability=0.1343),
    (INFORMATIVE, "optimistic"): UserProfile(accuracy=1.0, availability=1.0),
    (INFORMATIVE, "realistic"): UserProfile(accuracy=0.94870, availability=0.47316),
    (INFORMATIVE, "pessimistic"): UserProfile(accuracy=0.47435, availability=0.23658),
}


def preset(level: str, advice_type: str = INFORMATIVE) -> UserProfile:
    """The profile of a preset user; :class:`ConfigError` (with a suggestion) for a bad level."""
    check_advice_type(advice_type)
    if level not in PRESET_LEVELS:
        hint, extra = suggestion(level, PRESET_LEVELS)
        raise ConfigError(f"unknown user level {level!r} (levels: {', '.join(PRESET_LEVELS)})"
                          f"{extra}")
    return PRESETS[(advice_type, level)]
