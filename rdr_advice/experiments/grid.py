"""A user's experiment grid, given in a TOML file: ``rdr-advice experiment GRID.toml``.

The paper's experiments are defined in :mod:`.spec`; a grid file defines one of its own, for
any environment id with a profile (:func:`rdr_advice.profiles.profile_for`)::

    name = "cartpole"            # optional: the file's stem; the default --out is results/NAME
    env = "CartPole-v1"          # required
    runs = 5                     # required: runs per agent (--runs overrides it)
    episodes = 100               # required: episodes per run (--episodes overrides it)
    seed = 0                     # optional (default 0; --seed overrides it)
    reference = "uql"            # optional: the baseline drawn in every plot (default: the
                                 #   first agent)
    rules = "cartpole.rdr"       # optional: the simulated users' knowledge and the features it
                                 #   declares, relative to the grid file (default: the env's)
    greedy_every = 10            # optional: a greedy episode after every N (0: none; default 10)

    [ppr]                        # optional: rdr_advice.ppr.PPRConfig's keyword arguments
    schedule = "constant"
    psi = 0.8

    [agents]                     # required: key -> an agent name (as train --agent takes it)
    uql = "uql"                  #   or a table: agent (required), user, advice, rules,
    rule = "rule"                #   accuracy, availability, ppr (a table overriding [ppr])
    persistent = {agent = "persistent", user = "realistic"}

    [plots]                      # optional: plot title -> agent keys (default: one plot)
    "rules vs states" = ["rule", "persistent"]

:func:`load_grid` reads a file and :func:`parse_grid` a text into a :class:`Grid`, whose
``experiment`` (an :class:`~.spec.Experiment` with ``agent_options`` and ``grid``) the runner
hands to its workers. Every error is a :class:`~rdr_advice.errors.ConfigFileError`,
``PATH:LINE:COL: error: MESSAGE`` at the offending key or value (a rule file that does not
parse is reported in the rule file, as a :class:`~rdr_advice.errors.RuleError`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from ..errors import ConfigError, ConfigFileError, RuleError, suggestion
from ..ppr import PPRConfig
from .spec import AgentOptions, Experiment, Setup

__all__ = ["Grid", "load_grid", "parse_grid", "is_grid_path", "GRID_KEYS", "AGENT_KEYS"]

#: the keys of a grid file's top level
GRID_KEYS = ("name", "env", "runs", "episodes", "seed", "reference", "rules", "greedy_every",
             "ppr", "agents", "plots")
#: the keys of an agent's table in ``[agents]``
AGENT_KEYS = ("agent", "user", "advice", "rules", "accuracy", "availability", "ppr")
_REQUIRED = ("env", "runs", "episodes", "agents")
_PPR_KEYS = tuple(f.name for f in fields(PPRConfig))
#: agent keys and grid names: they name files and folders
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._@+-]*\Z")
_STATE_KINDS = ("non-persistent", "persistent", "no-ppr")
_POSITION = re.compile(r"\(at line (\d+), column (\d+)\)")


@dataclass(frozen=True)
class Grid:
    """A parsed grid file: the ``experiment`` it defines, its ``seed`` and its ``path``."""

    experiment: Experiment
    seed: int
    path: str


def is_grid_path(name: str) -> bool:
    """Whether ``rdr-advice experiment NAME`` names a grid file (``NAME`` ends in ``.toml``)."""
    return str(name).lower().endswith(".toml")


def load_grid(path: str | os.PathLike) -> Grid:
    """Read and parse the grid file at ``path`` (:func:`parse_grid`); :class:`OSError` when
    it cannot be opened."""
    from ..store import read_text

    name = os.fspath(path)
    try:
        text = read_text(name)
    except RuleError as err:  # too long, or not UTF-8
        raise ConfigFileError(name, err.message, line=err.line, column=err.column) from None
    return parse_grid(text, path=name)


def parse_grid(text: str, *, path: str = "<string>") -> Grid:
    """The :class:`Grid` of a grid file's ``text`` (see the module docstring); rule files
    are found relative to ``path``'s folder."""
    return _Parser(text, path).grid()


class _Locator:
    """Where a key or value of a TOML text is, for the errors' ``LINE:COL``: the deepest part of
    a key's path that is found (a key in its table's lines, a key inside an inline table on that
    line, or a table's header), else the top of the file."""

    _HEADER = re.compile(r"\s*\[\[?\s*([^\]#]+?)\s*\]\]?\s*(?:#.*)?\Z")

    def __init__(self, text: str) -> None:
        self.lines = text.split("\n")
        self.sections: list[tuple[tuple[str, ...], int, int]] = []  # (table, header, end)
        start, table = -1, ()
        for i, line in enumerate(self.lines):
            match = self._HEADER.match(line)
            if match:
                self.sections.append((table, start, i))
                start, table = i, _dotted(match.group(1))
        self.sections.append((table, start, len(self.lines)))

    def find(self, path: tuple[str, ...], value: bool = False) -> tuple[int, int]:
        """1-based ``(line, column)`` of the key at ``path`` (of its value with ``value``)."""
        best = None
        for i in range(len(path)):
            last = i == len(path) - 1
            at = self._key(path[:i], path[i], value and last)
            if at is not None:
                for j in range(i + 1, len(path)):
                    inner = self._inner(at, path[j], value and j == len(path) - 1)
                    if inner is None:
                        break
                    at = inner
                return at
            best = self._header(path[:i + 1]) or best
        return best or (1, 1)

    def _header(self, table: tuple[str, ...]) -> tuple[int, int] | None:
        for name, header, _ in self.sections:
            if name == table and header >= 0:
                line = self.lines[header]
                return header + 1, len(line) - len(line.lstrip()) + 1
        return None

    def _key(self, table: tuple[str, ...], key: str, value: bool) -> tuple[int, int] | None:
        pattern = re.compile(r"\s*(?:" + _key_pattern(key) + r")\s*=\s*")
        for name, header, end in self.sections:
            if name != table:
                continue
            for i in range(header + 1, end):
                line = self.lines[i]
                match = pattern.match(line)
                if match:
                    column = match.end() if value else len(line) - len(line.lstrip())
                    return i + 1, column + 1
        return None

    def _inner(self, at: tuple[int, int], key: str, value: bool) -> tuple[int, int] | None:
        line, column = at
        pattern = re.compile(r"[{,]\s*(" + _key_pattern(key) + r")\s*=\s*")
        match = pattern.search(self.lines[line - 1], column - 1)
        if match is None:
            return None
        return line, (match.end() if value else match.start(1)) + 1


def _key_pattern(key: str) -> str:
    quoted = re.escape(key)
    bare = quoted if re.fullmatch(r"[A-Za-z0-9_-]+", key) else None
    alternatives = [f'"{quoted}"', f"'{quoted}'"] + ([bare] if bare else [])
    return "|".join(alternatives)


def _dotted(name: str) -> tuple[str, ...]:
    parts = re.findall(r'\s*("(?:[^"\\]|\\.)*"|\'[^\']*\'|[^.\s]+)\s*(?:\.|\Z)', name)
    return tuple(p[1:-1] if p[:1] in "\"'" else p for p in parts)


def _kind(value: Any) -> str:
    """A TOML value's type in words (``"an integer"``)."""
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), f"a {type(value).__name__}")


class _Parser:
    def __init__(self, text: str, path: str) -> None:
        self.text = text
        self.path = path
        self.folder = Path(path).parent if path != "<string>" else Path(".")
        self.where = _Locator(text)

    def error(self, message: str, *path: str, value: bool = False,
              suggestion: str | None = None) -> ConfigFileError:
        """The error ``message`` at the key ``path`` (at its value with ``value``)."""
        line, column = self.where.find(path, value)
        lines = self.where.lines
        source = lines[line - 1] if 0 < line <= len(lines) else None
        return ConfigFileError(self.path, message, line=line, column=column, source_line=source,
                               suggestion=suggestion)

    # ------------------------------------------------------------------ the checks of one value

    def known(self, mapping: dict, allowed: tuple[str, ...], where: str, *path: str) -> None:
        """Every key of ``mapping`` (the table at ``path``) is one of ``allowed``."""
        for name in mapping:
            if name not in allowed:
                hint, extra = suggestion(name, allowed)
                raise self.error(f"unknown key {name!r} in {where} (keys: {', '.join(allowed)})"
                                 f"{extra}", *path, name, suggestion=hint)

    def typed(self, value: Any, expected: tuple[type, ...], what: str, *path: str) -> Any:
        """``value`` (at ``path``) when it is of one of the ``expected`` types (a boolean is no
        integer)."""
        if (isinstance(value, bool) and bool not in expected) or not isinstance(value, expected):
            want = " or ".join(dict.fromkeys(_kind(t()) for t in expected))
            raise self.error(f"{what} must be {want}, got {value!r} ({_kind(value)})", *path,
                             value=True)
        return value

    def count(self, data: dict, key: str, *, low: int, default: int | None = None) -> int:
        if key not in data:
            return default
        value = self.typed(data[key], (int,), key, key)
        if value < low:
            bound = "positive" if low == 1 else "non-negative"
            raise self.error(f"{key} must be a {bound} integer, got {value}", key, value=True)
        return value

    def share(self, entry: dict, name: str, *path: str) -> float | None:
        if name not in entry:
            return None
        value = self.typed(entry[name], (int, float), name, *path, name)
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise self.error(f"{name} must be a number in [0, 1], got {value!r}", *path, name,
                             value=True)
        return float(value)

    def ppr(self, value: Any, base: dict, where: str, *path: str) -> dict:
        """A ``ppr`` table (at ``path``) checked key by key and as a whole, over ``base``."""
        options = self.typed(value, (dict,), "ppr", *path)
        self.known(options, _PPR_KEYS, where, *path)
        try:
            PPRConfig(**{**base, **options})
        except ConfigError as err:
            culprit = next((k for k in options if repr(k)[1:-1] in str(err).split()), None)
            raise self.error(f"bad PPR options in {where}: {err}", *path,
                             *((culprit,) if culprit else ()), value=culprit is not None
                             ) from None
        return dict(options)

    def rules(self, value: Any, env: str, *path: str) -> tuple[str, str]:
        """The absolute path of a rule file (at ``path``) and its SHA-256, once it loads for
        ``env``."""
        from .. import load
        from ..store import read_text

        written = self.typed(value, (str,), "rules", *path)
        file = Path(os.path.abspath(self.folder / written))
        if not file.is_file():
            raise self.error(f"no rule file {written!r} (looked for {file}; rules are relative "
                             "to the grid file's folder)", *path, value=True)
        try:
            load(file, env=env)
        except RuleError:
            raise  # positioned in the rule file
        except (ConfigError, OSError) as err:
            raise self.error(f"the rule file {written!r} does not load for {env!r}: {err}",
                             *path, value=True) from None
        return str(file), hashlib.sha256(read_text(file).encode("utf-8")).hexdigest()

    # ------------------------------------------------------------------ the whole file

    def grid(self) -> Grid:
        try:
            data = tomllib.loads(self.text)
        except tomllib.TOMLDecodeError as err:
            raise self.syntax(err) from None
        self.known(data, GRID_KEYS, "the grid")
        for key in _REQUIRED:
            if key not in data:
                raise self.error(f"the grid has no {key!r}; add {key} = ..." if key != "agents"
                                 else "the grid has no [agents] table; add one with a line per "
                                 "agent (uql = \"uql\")")
        name = self.name(data)
        env = self.env(data)
        from ..profiles import profile_for

        profile = profile_for(env)
        runs = self.count(data, "runs", low=1)
        episodes = self.count(data, "episodes", low=1)
        seed = self.count(data, "seed", low=0, default=0)
        greedy_every = self.count(data, "greedy_every", low=0, default=10)
        shared_rules = self.rules(data["rules"], env, "rules") if "rules" in data else None
        self.shared_written = data.get("rules")
        ppr = self.ppr(data["ppr"], {}, "[ppr]", "ppr") if "ppr" in data else {}
        agents, written = self.agents(data, env, profile, shared_rules, ppr)
        keys = tuple(agents)
        reference = self.reference(data, keys)
        plots = self.plots(data, keys)
        fingerprint = hashlib.sha256(json.dumps(
            {"env": env, "ppr": ppr, "rules": shared_rules[1] if shared_rules else None},
            sort_keys=True).encode("utf-8")).hexdigest()
        record = {"path": self.path, "name": name, "env": env, "learner": profile.learner,
                  "runs": runs,
                  "episodes": episodes, "seed": seed, "reference": reference,
                  "rules": data.get("rules"), "greedy_every": greedy_every, "ppr": ppr,
                  "agents": written, "plots": {t: list(ks) for t, ks in plots.items()},
                  "fingerprint": fingerprint}
        sources = {"grid": self.path, **({"rules": data["rules"]} if "rules" in data else {})}
        setup = Setup("grid", f"the grid file {self.path}", env, ppr=ppr,
                      greedy_every=greedy_every or None, sources=sources)
        experiment = Experiment(
            name=name, env=env, agents=keys, runs=runs, episodes=episodes, reference=reference,
            plot_groups=plots, note=f"the grid file {self.path}", setups={"grid": setup},
            default_setup="grid", batched_runs=profile.learner == "tabular",
            agent_options=agents, grid=record)
        return Grid(experiment, seed, self.path)

    def syntax(self, err: tomllib.TOMLDecodeError) -> ConfigFileError:
        message = str(err)
        match = _POSITION.search(message)
        lines = self.where.lines
        if match:
            line, column = int(match.group(1)), int(match.group(2))
        else:  # "(at end of document)": after the last character
            last = self.text.rstrip().split("\n")
            line, column = len(last), len(last[-1]) + 1
        brief = _POSITION.sub("", message).replace("(at end of document)", "at the end").strip()
        return ConfigFileError(self.path, f"not valid TOML: {brief[:1].lower()}{brief[1:]}",
                               line=line, column=column,
                               source_line=lines[line - 1] if 0 < line <= len(lines) else None)

    def name(self, data: dict) -> str:
        if "name" not in data:
            stem = Path(self.path).stem if self.path != "<string>" else "grid"
            return stem if _NAME.match(stem) else "grid"
        name = self.typed(data["name"], (str,), "name", "name")
        if not _NAME.match(name):
            raise self.error(f"name {name!r} must be letters, digits and . _ @ + - (it names the "
                             "output folder), starting with a letter or digit", "name",
                             value=True)
        return name

    def env(self, data: dict) -> str:
        from ..profiles import ProfileError, profile_for

        env = self.typed(data["env"], (str,), "env", "env")
        try:
            profile_for(env)
        except ProfileError as err:
            raise self.error(str(err), "env", value=True, suggestion=err.suggestion) from None
        return env

    def agents(self, data: dict, env: str, profile, shared_rules, ppr: dict
               ) -> tuple[dict[str, AgentOptions], dict[str, Any]]:
        entries = self.typed(data["agents"], (dict,), "agents", "agents")
        if not entries:
            raise self.error("[agents] is empty; add a line per agent (uql = \"uql\")",
                             "agents")
        agents, written = {}, {}
        for key, entry in entries.items():
            if not _NAME.match(key):
                raise self.error(f"agent key {key!r} must be letters, digits and . _ @ + - (it "
                                 "names files), starting with a letter or digit", "agents", key)
            self.typed(entry, (str, dict), f"agent {key!r}", "agents", key)
            if isinstance(entry, str):
                entry, at = {"agent": entry}, ()  # the value itself
            else:
                self.known(entry, AGENT_KEYS, f"agent {key!r}", "agents", key)
                if "agent" not in entry:
                    raise self.error(f"agent {key!r} has no 'agent' (a kind or a short name, "
                                     "as rdr-advice train --agent takes it)", "agents", key)
                at = ("agent",)
            agents[key] = self.agent(key, entry, at, env, profile, shared_rules, ppr)
            written[key] = dict(entry)
        return agents, written

    def agent(self, key: str, entry: dict, at: tuple[str, ...], env: str, profile,
              shared_rules, ppr: dict) -> AgentOptions:
        path = ("agents", key)
        for name in ("agent", "user", "advice"):
            if name in entry:
                self.typed(entry[name], (str,), name, *path, *(at and (name,)))
        rules = (self.rules(entry["rules"], env, *path, "rules") if "rules" in entry
                 else shared_rules)
        options = AgentOptions(
            agent=entry["agent"], user=entry.get("user"), advice=entry.get("advice"),
            rules=rules[0] if rules else None,
            accuracy=self.share(entry, "accuracy", *path),
            availability=self.share(entry, "availability", *path),
            ppr=(self.ppr(entry["ppr"], ppr, f"the ppr of agent {key!r}", *path, "ppr")
                 if "ppr" in entry else {}),
            label=_label(entry, entry.get("rules", shared_rules and self.shared_written)))
        try:
            spec = options.spec
        except ConfigError as err:
            raise self.error(str(err), *path, *at, value=True) from None
        missing = _missing(spec, options.rules is not None, profile)
        if missing:
            raise self.error(f"agent {key!r} ({entry['agent']}) {missing}", *path, *at,
                             value=True)
        return options

    def reference(self, data: dict, keys: tuple[str, ...]) -> str:
        if "reference" not in data:
            return keys[0]
        reference = self.typed(data["reference"], (str,), "reference", "reference")
        if reference not in keys:
            hint, extra = suggestion(reference, keys)
            raise self.error(f"reference {reference!r} is not an agent of [agents] (agents: "
                             f"{', '.join(keys)}){extra}", "reference", value=True,
                             suggestion=hint)
        return reference

    def plots(self, data: dict, keys: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
        if "plots" not in data:
            return {}
        plots = self.typed(data["plots"], (dict,), "plots", "plots")
        out = {}
        for title, members in plots.items():
            self.typed(members, (list,), f"plot {title!r}", "plots", title)
            if not members:
                raise self.error(f"plot {title!r} names no agent", "plots", title, value=True)
            for member in members:
                if not isinstance(member, str) or member not in keys:
                    hint, extra = suggestion(str(member), keys)
                    raise self.error(f"plot {title!r} names {member!r}, which is not an agent "
                                     f"of [agents] (agents: {', '.join(keys)}){extra}", "plots",
                                     title, value=True, suggestion=hint)
            out[title] = tuple(dict.fromkeys(members))
        return out


def _missing(spec, has_rules: bool, profile) -> str | None:
    """What an agent needs that neither the grid nor the env's profile gives (``None``: all)."""
    if spec.knowledge is not None and spec.knowledge not in profile.levels:
        levels = ", ".join(profile.levels) or "none"
        return (f"names the knowledge level {spec.knowledge!r}, which {profile.env_id!r} does "
                f"not define (levels: {levels})")
    no_oracle = profile.oracle is None
    if spec.kind == "broad" and no_oracle:
        return (f"needs the oracle of a simulated user for its state-based half, and the "
                f"profile of {profile.env_id!r} has none; use a rule or bpa agent with "
                "rules = FILE")
    if spec.kind == "rule" and not has_rules and spec.knowledge is None and not profile.levels:
        return (f"needs knowledge: {profile.env_id!r} has no knowledge levels; give rules = "
                "FILE")
    if (spec.kind in _STATE_KINDS or spec.kind == "bpa") and not has_rules \
            and spec.knowledge is None and no_oracle:
        return (f"needs a simulated user's knowledge: the profile of {profile.env_id!r} has no "
                "oracle; give rules = FILE")
    return None


def _label(entry: dict, rules: str | None) -> str:
    """What sets a grid agent apart from its agent (whose user and advice the report words
    from its spec), for reports."""
    parts = [f"{name} {entry[name]}" for name in ("accuracy", "availability") if name in entry]
    if rules is not None and entry["agent"] not in ("uql", "dqn"):
        parts.insert(0, f"the user's knowledge: {rules}")
    if entry.get("ppr"):
        parts.append("PPR " + ", ".join(f"{k} {v}" for k, v in entry["ppr"].items()))
    return "; ".join(parts)
