"""The knowledge levels of the simulated users: rule files that environment profiles publish.

A profile's ``knowledge`` maps a level name to a rule file in the rule language, bound to its
environment with ``env "..."`` (:class:`rdr_advice.profiles.EnvProfile`); the first level of a
profile is its full knowledge. Level names are unique across the registered profiles, so a level
alone names its file (``load_knowledge("half")``). The project's worlds ship theirs with their
modules (the mountain car: ``full``, ``half``, ``quarter``, ``middle``; the self-driving car:
``avoid``).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path

from ..errors import ConfigError, suggestion

__all__ = ["KNOWLEDGE_LEVELS", "knowledge_path", "load_knowledge", "levels_for_env"]


class _Levels(Mapping):
    """level -> (environment id, file name), read from the registered profiles on use."""

    def _table(self) -> dict[str, tuple[str, str]]:
        from ..profiles import iter_profiles

        table: dict[str, tuple[str, str]] = {}
        for profile in iter_profiles():
            for level, path in profile.knowledge.items():
                table.setdefault(level, (profile.env_id, Path(path).name))
        return table

    def __getitem__(self, level: str) -> tuple[str, str]:
        return self._table()[level]

    def __iter__(self) -> Iterator[str]:
        return iter(self._table())

    def __len__(self) -> int:
        return len(self._table())


#: level -> (environment id, file name) over the registered profiles
KNOWLEDGE_LEVELS: Mapping[str, tuple[str, str]] = _Levels()


def levels_for_env(env_id: str) -> tuple[str, ...]:
    """The knowledge levels of an environment id's profile, the full knowledge first."""
    from ..profiles import profile_for

    return profile_for(env_id).levels


def knowledge_path(level: str, env_id: str | None = None) -> Path:
    """The rule file of a knowledge level (``ConfigError`` for an unknown level, one of another
    environment, or a file that is missing)."""
    from ..profiles import iter_profiles, profile_for

    if env_id is not None:
        profile = profile_for(env_id)
        if level not in profile.knowledge:
            levels = KNOWLEDGE_LEVELS
            if level in levels:
                valid = profile.levels
                raise ConfigError(f"knowledge level {level!r} belongs to {levels[level][0]}, not "
                                  f"{env_id}; levels for {env_id}: "
                                  f"{', '.join(valid) if valid else 'none'}")
        path = profile.knowledge_path(level)
    else:
        found = next((p.knowledge[level] for p in iter_profiles() if level in p.knowledge), None)
        if found is None:
            hint, extra = suggestion(level, list(KNOWLEDGE_LEVELS))
            raise ConfigError(f"unknown knowledge level {level!r} (levels: "
                              f"{', '.join(KNOWLEDGE_LEVELS)}){extra}")
        path = found
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"knowledge file {path} of level {level!r} is missing")
    return path


def load_knowledge(level: str, env_id: str | None = None):
    """The :class:`~rdr_advice.KnowledgeBase` of a knowledge level."""
    from .. import load

    return load(knowledge_path(level, env_id))
