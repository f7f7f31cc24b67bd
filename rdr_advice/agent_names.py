"""The agents of the papers by their short names, as (kind, user, advice type).

This is the one table of agent names: ``rdr-advice train --agent`` and the experiment runner
both read it. An agent is an :class:`AgentSpec`:

``kind``
    ``uql`` (unassisted Q-learning), ``non-persistent`` (advice acts on its own step only),
    ``persistent`` (a state table, PPR), ``no-ppr`` (a state table, stored advice always
    followed), ``rule`` (Ripple-Down Rules refined by a rule-based user), ``bpa`` (clusters of
    states, PPR), ``broad`` (rules first, clusters where no rule concludes);
``user``
    a preset level (``optimistic``, ``realistic``, ``pessimistic``: the paper's table for the
    advice type) or a knowledge level (``full``, ``half``, ``quarter``, ``middle`` for mountain
    car, ``avoid`` for the self-driving car), or ``None`` (uql; or the default for the kind:
    ``optimistic``, and for ``rule``/``broad`` the environment's full knowledge);
``advice``
    ``informative`` or ``evaluative`` (``None`` for uql).

Short names: ``uql`` (and ``dqn``, the same unassisted kind, which is a DQN on the robot);
``npi-o`` ... ``npe-p`` (non-persistent, informative/evaluative,
optimistic/realistic/pessimistic); ``pi-o`` ... ``pe-p`` (persistent); ``pi-r-noppr`` and the
other ``-noppr`` variants; ``state-LEVEL`` (persistent, informative, the state-based user of a
knowledge level); ``rule-LEVEL``; ``bpa-o``, ``bpa-r``, ``bpa-p``; ``broad-LEVEL``.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ConfigError, suggestion

__all__ = ["AgentSpec", "AGENT_KINDS", "AGENT_NAMES", "USER_LEVELS", "KNOWLEDGE_NAMES",
           "PRESET_NAMES", "resolve_agent", "short_name"]

AGENT_KINDS = ("uql", "non-persistent", "persistent", "no-ppr", "rule", "bpa", "broad")
PRESET_NAMES = ("optimistic", "realistic", "pessimistic")
KNOWLEDGE_NAMES = ("full", "half", "quarter", "middle", "avoid")
USER_LEVELS = PRESET_NAMES + KNOWLEDGE_NAMES
ADVICE_NAMES = ("informative", "evaluative")

#: kinds whose users advise single states (the others take rules)
STATE_KINDS = ("non-persistent", "persistent", "no-ppr", "bpa")
RULE_KINDS = ("rule", "broad")


@dataclass(frozen=True)
class AgentSpec:
    """One agent: ``kind``, ``user`` and ``advice`` (see the module docstring)."""

    kind: str
    user: str | None = None
    advice: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in AGENT_KINDS:
            hint, extra = suggestion(self.kind, AGENT_KINDS)
            raise ConfigError(f"unknown agent kind {self.kind!r} (kinds: "
                              f"{', '.join(AGENT_KINDS)}){extra}")
        if self.kind == "uql":
            if self.user is not None or self.advice is not None:
                raise ConfigError("the unassisted agent (uql) takes no user and no advice type")
            return
        if self.user is not None and self.user not in USER_LEVELS:
            hint, extra = suggestion(self.user, USER_LEVELS)
            raise ConfigError(f"unknown user {self.user!r} (users: {', '.join(USER_LEVELS)})"
                              f"{extra}")
        if self.advice not in ADVICE_NAMES:
            raise ConfigError(f"advice must be informative or evaluative, got {self.advice!r}")
        if self.kind in RULE_KINDS and self.advice == "evaluative":
            raise ConfigError(f"the {self.kind} agent takes informative advice only (rules "
                              "conclude actions)")

    @property
    def assisted(self) -> bool:
        return self.kind != "uql"

    @property
    def knowledge(self) -> str | None:
        """The knowledge level of the user, when it names one."""
        return self.user if self.user in KNOWLEDGE_NAMES else None


def _table() -> dict[str, AgentSpec]:
    # "dqn": the robot's unassisted agent; kind uql is a DQN on image observations
    table = {"uql": AgentSpec("uql"), "dqn": AgentSpec("uql")}
    letters = {"o": "optimistic", "r": "realistic", "p": "pessimistic"}
    for letter, level in letters.items():
        for code, advice in (("i", "informative"), ("e", "evaluative")):
            table[f"np{code}-{letter}"] = AgentSpec("non-persistent", level, advice)
            table[f"p{code}-{letter}"] = AgentSpec("persistent", level, advice)
            table[f"p{code}-{letter}-noppr"] = AgentSpec("no-ppr", level, advice)
        table[f"bpa-{letter}"] = AgentSpec("bpa", level, "informative")
    for level in KNOWLEDGE_NAMES:
        table[f"state-{level}"] = AgentSpec("persistent", level, "informative")
        table[f"rule-{level}"] = AgentSpec("rule", level, "informative")
        table[f"broad-{level}"] = AgentSpec("broad", level, "informative")
    return table


#: short name -> AgentSpec
AGENT_NAMES: dict[str, AgentSpec] = _table()


def resolve_agent(agent: str, user: str | None = None, advice: str | None = None) -> AgentSpec:
    """The :class:`AgentSpec` for ``--agent`` (a kind or a short name) with ``--user`` and
    ``--advice``. A short name fixes user and advice: giving a different one is an error."""
    name = agent.lower() if isinstance(agent, str) else agent
    if name in AGENT_NAMES and name not in AGENT_KINDS:
        spec = AGENT_NAMES[name]
        if user is not None and user != spec.user:
            raise ConfigError(f"agent {agent!r} has the {spec.user} user; --user {user} "
                              f"contradicts it (use --agent {spec.kind} --user {user})")
        if advice is not None and advice != spec.advice:
            raise ConfigError(f"agent {agent!r} takes {spec.advice} advice; --advice {advice} "
                              f"contradicts it")
        return spec
    if name in AGENT_KINDS:
        if name == "uql":
            if user is not None or advice is not None:
                raise ConfigError("the unassisted agent (uql) takes no --user and no --advice")
            return AgentSpec("uql")
        return AgentSpec(name, user, advice or "informative")
    choices = list(AGENT_KINDS) + sorted(set(AGENT_NAMES) - set(AGENT_KINDS))
    hint, extra = suggestion(str(agent), choices)
    raise ConfigError(f"unknown agent {agent!r}: expected a kind ({', '.join(AGENT_KINDS)}) or "
                      f"a short name such as pi-r, npe-o, state-half, rule-half, bpa-r{extra}")


def short_name(spec: AgentSpec) -> str | None:
    """The short name of a spec, if the table has one (kinds with a default user have none)."""
    for name, other in AGENT_NAMES.items():
        if other == spec:
            return name
    return None
