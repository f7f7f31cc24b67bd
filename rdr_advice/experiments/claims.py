"""The paper's claims, checked against a run: each gets a verdict computed from the summary.

A claim is a small, declarative spec (:class:`Beats`, :class:`AtLeast`, :class:`Threshold`,
:class:`About`) listed per experiment in :data:`CLAIMS`; :func:`evaluate_claims` reads the
summary's per-agent means and 95% intervals (:mod:`rdr_advice.experiments.statistics`) and
returns one :class:`Claim` per spec whose agents were run. Verdicts are never written by hand.

Metrics (:data:`METRICS`) are summary keys of each agent: ``final_steps``, ``final_reward``
(mean over the last 10% of episodes), ``run_steps``, ``run_reward`` (mean per episode over the
whole run), ``total_steps``, ``total_interactions`` (per run), ``run_interaction_rate`` (a
run's interactions over its steps), ``converged_episode`` (see
:func:`~rdr_advice.experiments.statistics.convergence_episodes`), each a mean over runs with
its interval, ``longest_episode`` (the most steps of any episode of any run; no interval) and
``peak_mean_steps`` (the highest point of the mean steps-per-episode curve over runs, what a
paper's figure of mean steps shows; no interval).

Verdict rules (``reproduced``, ``partly``, ``not reproduced``):

:class:`Beats` -- "A beats B in metric M" (optionally "A is better than ``factor`` times B")
    for one pair: **reproduced** when A's mean is better and the two 95% intervals do not
    overlap; **partly** when A's mean is better but they overlap, or when either agent has a
    single run (there is no interval, so a separation cannot be shown); **not reproduced**
    otherwise (A's mean equal or worse). With ``factor`` B's mean and interval are scaled by it
    first ("at most a tenth": ``factor=0.1``).
:class:`AtLeast` -- "A is at least as good as B": **reproduced** when A's mean is at least B's;
    **partly** when it is worse but the intervals overlap (or an agent has a single run);
    **not reproduced** when it is worse and the intervals are apart.
:class:`Threshold` -- "every named agent meets a bound" (agents are glob patterns such as
    ``pi-*``, matched against the agents that were run): a named agent meets it when its mean
    does; **reproduced** when every matched agent meets it, **partly** when some do, **not
    reproduced** when none does.
:class:`About` -- "agent A's metric is about V": **reproduced** within ``close`` (25%) of V,
    **partly** within ``near`` (50%), **not reproduced** otherwise.

A spec naming several pairs (:class:`Beats`) is judged pair by pair and the verdicts combined:
**reproduced** if every pair is, **not reproduced** if none is even partly, **partly** otherwise.

Which claims are left out: a pair (or a named agent) that was not run is dropped; a claim
with no pair (agent) left is left out of the list. A single-pair claim is thus left out
unless both of its agents were run; a claim over several pairs is judged on the pairs run, and
its "ours" names them.

Templates: the text ``{schedule}`` in a spec's agents and wording is replaced by every PPR
schedule found in the agent keys (``pi-r@constant`` has the schedule ``constant``); a spec
with it yields one claim per schedule, none where no key holds one. New experiments and keys
need only new rows in :data:`CLAIMS`.
"""

from __future__ import annotations

import fnmatch
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace

from ..errors import ConfigError
from .paper import INFERRED_STEPS_PER_RUN
from .statistics import Interval, intervals_overlap

__all__ = ["REPRODUCED", "PARTLY", "NOT_REPRODUCED", "VERDICTS", "METRICS", "Claim", "Beats",
           "AtLeast", "Threshold", "About", "CLAIMS", "evaluate_claims", "sensitivity_claims",
           "schedules_of"]

REPRODUCED = "reproduced"
PARTLY = "partly"
NOT_REPRODUCED = "not reproduced"
VERDICTS = (REPRODUCED, PARTLY, NOT_REPRODUCED)

#: metric -> (what it measures, unit): the summary keys claims may name
METRICS = {
    "final_steps": ("final steps per episode", "steps"),
    "final_reward": ("final reward per episode", "reward"),
    "run_steps": ("steps per episode over the run", "steps"),
    "run_reward": ("reward per episode over the run", "reward"),
    "total_steps": ("steps per run", "steps"),
    "total_interactions": ("interactions per run", "interactions"),
    "run_interaction_rate": ("share of steps with an interaction", "%"),
    "converged_episode": ("episode of convergence", "episode"),
    "longest_episode": ("longest episode", "steps"),
    "peak_mean_steps": ("highest mean steps per episode (the mean curve's peak)", "steps"),
}
_SCALAR_METRICS = ("longest_episode", "peak_mean_steps")
_BETTER = ("lower", "higher")
_OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}


@dataclass(frozen=True)
class Claim:
    """One checked claim: its wording, the paper's statement, our numbers and the verdict."""

    claim: str
    paper: str
    ours: str
    verdict: str

    def to_json(self) -> dict:
        return {"claim": self.claim, "paper": self.paper, "ours": self.ours,
                "verdict": self.verdict}


def _check_metric(metric: str) -> None:
    if metric not in METRICS:
        raise ConfigError(f"unknown claim metric {metric!r} (metrics: {', '.join(METRICS)})")


def _check_better(better: str) -> None:
    if better not in _BETTER:
        raise ConfigError(f"better must be 'lower' or 'higher', got {better!r}")


@dataclass(frozen=True)
class Beats:
    """A beats B in ``metric`` (``better`` is ``"lower"`` or ``"higher"``), for every pair
    ``(A, B)`` of ``pairs``; B scaled by ``factor`` first (see the module docstring)."""

    claim: str
    paper: str
    metric: str
    better: str
    pairs: tuple[tuple[str, str], ...]
    factor: float = 1.0

    def __post_init__(self) -> None:
        _check_metric(self.metric)
        _check_better(self.better)
        if not self.pairs or any(len(p) != 2 for p in self.pairs):
            raise ConfigError(f"claim {self.claim!r}: pairs must be (A, B) pairs, got "
                              f"{self.pairs!r}")
        if not (isinstance(self.factor, (int, float)) and self.factor > 0):
            raise ConfigError(f"claim {self.claim!r}: factor must be a positive number, "
                              f"got {self.factor!r}")

    def evaluate(self, agents: Mapping[str, dict]) -> Claim | None:
        pairs = [(a, b) for a, b in self.pairs if a in agents and b in agents]
        if not pairs:
            return None
        verdicts, parts = [], []
        for a, b in pairs:
            ia, ib = _interval(agents, a, self.metric), _interval(agents, b, self.metric)
            scaled = Interval(ib.mean * self.factor, ib.lo * self.factor, ib.hi * self.factor, ib.n)
            better = _better(ia.mean, scaled.mean, self.better)
            if not better:
                verdicts.append(NOT_REPRODUCED)
            elif ia.exists and ib.exists and not intervals_overlap(ia, scaled):
                verdicts.append(REPRODUCED)
            else:
                verdicts.append(PARTLY)
            text = f"{a} {_fmt(ia, self.metric)} vs {b} {_fmt(ib, self.metric)}"
            if self.factor != 1:
                text += f" (x{self.factor:g}: {_num(scaled.mean, self.metric)})"
            parts.append(text)
        return Claim(self.claim, self.paper, f"{METRICS[self.metric][0]}: " + "; ".join(parts),
                     _combine(verdicts))


@dataclass(frozen=True)
class AtLeast:
    """A is at least as good as B in ``metric`` (see the module docstring)."""

    claim: str
    paper: str
    metric: str
    better: str
    a: str
    b: str

    def __post_init__(self) -> None:
        _check_metric(self.metric)
        _check_better(self.better)

    def evaluate(self, agents: Mapping[str, dict]) -> Claim | None:
        if self.a not in agents or self.b not in agents:
            return None
        ia, ib = _interval(agents, self.a, self.metric), _interval(agents, self.b, self.metric)
        if ia.mean == ib.mean or _better(ia.mean, ib.mean, self.better):
            verdict = REPRODUCED
        elif ia.exists and ib.exists and not intervals_overlap(ia, ib):
            verdict = NOT_REPRODUCED
        else:
            verdict = PARTLY
        ours = (f"{METRICS[self.metric][0]}: {self.a} {_fmt(ia, self.metric)} vs {self.b} "
                f"{_fmt(ib, self.metric)}")
        return Claim(self.claim, self.paper, ours, verdict)


@dataclass(frozen=True)
class Threshold:
    """Every agent matching one of the glob patterns ``agents`` has a mean ``metric`` that
    satisfies ``op`` (``<``, ``<=``, ``>``, ``>=``) ``value``."""

    claim: str
    paper: str
    metric: str
    agents: tuple[str, ...]
    op: str
    value: float

    def __post_init__(self) -> None:
        _check_metric(self.metric)
        if self.op not in _OPS:
            raise ConfigError(f"claim {self.claim!r}: op must be one of {', '.join(_OPS)}, "
                              f"got {self.op!r}")
        if not self.agents:
            raise ConfigError(f"claim {self.claim!r}: name at least one agent pattern")

    def evaluate(self, agents: Mapping[str, dict]) -> Claim | None:
        named = [k for k in agents if any(fnmatch.fnmatchcase(k, p) for p in self.agents)]
        if not named:
            return None
        meets, misses = [], []
        for key in named:
            value = _interval(agents, key, self.metric)
            (meets if _OPS[self.op](value.mean, self.value) else misses).append(
                f"{key} {_num(value.mean, self.metric)}")
        verdict = REPRODUCED if not misses else PARTLY if meets else NOT_REPRODUCED
        bound = f"{self.op} {_num(self.value, self.metric)} (means)"
        parts = []
        if meets:
            parts.append(f"{len(meets)} of {len(named)} meet {bound}: " + ", ".join(meets))
        if misses:
            parts.append(f"{len(misses)} of {len(named)} do not: " + ", ".join(misses))
        return Claim(self.claim, self.paper, f"{METRICS[self.metric][0]}: " + "; ".join(parts),
                     verdict)


@dataclass(frozen=True)
class About:
    """Agent ``agent``'s mean ``metric`` is about ``value``: within ``close`` (a fraction of
    ``value``) for reproduced, within ``near`` for partly."""

    claim: str
    paper: str
    metric: str
    agent: str
    value: float
    close: float = 0.25
    near: float = 0.5

    def __post_init__(self) -> None:
        _check_metric(self.metric)
        if not 0 < self.close <= self.near:
            raise ConfigError(f"claim {self.claim!r}: need 0 < close <= near, got "
                              f"{self.close!r}, {self.near!r}")
        if not self.value:
            raise ConfigError(f"claim {self.claim!r}: the value must be non-zero")

    def evaluate(self, agents: Mapping[str, dict]) -> Claim | None:
        if self.agent not in agents:
            return None
        ours = _interval(agents, self.agent, self.metric)
        off = (ours.mean - self.value) / abs(self.value)
        verdict = (REPRODUCED if abs(off) <= self.close else PARTLY if abs(off) <= self.near
                   else NOT_REPRODUCED)
        text = (f"{METRICS[self.metric][0]}: {self.agent} {_fmt(ours, self.metric)}, "
                f"{100 * off:+.0f}% from {_num(self.value, self.metric)}")
        return Claim(self.claim, self.paper, text, verdict)


ClaimSpec = Beats | AtLeast | Threshold | About


def _better(a: float, b: float, better: str) -> bool:
    return a < b if better == "lower" else a > b


def _combine(verdicts: Sequence[str]) -> str:
    if all(v == REPRODUCED for v in verdicts):
        return REPRODUCED
    if all(v == NOT_REPRODUCED for v in verdicts):
        return NOT_REPRODUCED
    return PARTLY


def _interval(agents: Mapping[str, dict], key: str, metric: str) -> Interval:
    agent = agents[key]
    if metric not in agent:
        raise ConfigError(f"agent {key!r} has no {metric!r} in its summary; summarise the "
                          "records with rdr_advice.experiments.summarise")
    n = int(agent.get("runs", 1))
    if metric in _SCALAR_METRICS:
        value = float(agent[metric])
        return Interval(value, value, value, 1)
    return Interval.from_json(agent[metric], n)


def _num(x: float, metric: str) -> str:
    if METRICS[metric][1] == "%":
        pct = 100 * x
        return f"{pct:.2f}%" if pct == 0 or abs(pct) >= 0.01 else f"{pct:.2g}%"
    if abs(x) >= 100:
        return f"{x:,.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


def _fmt(value: Interval, metric: str) -> str:
    if metric in _SCALAR_METRICS:
        return _num(value.mean, metric)
    if not value.exists:
        return f"{_num(value.mean, metric)} (1 run: no interval)"
    return f"{_num(value.mean, metric)} [{_num(value.lo, metric)}, {_num(value.hi, metric)}]"


def schedules_of(keys) -> tuple[str, ...]:
    """The PPR schedules named in agent keys (``pi-r@constant`` -> ``constant``), in order."""
    return tuple(dict.fromkeys(k.split("@", 1)[1] for k in keys if "@" in k))


def _substitute(value, schedule: str):
    if isinstance(value, str):
        return value.replace("{schedule}", schedule)
    if isinstance(value, tuple):
        return tuple(_substitute(v, schedule) for v in value)
    return value


def _templated(value) -> bool:
    if isinstance(value, str):
        return "{schedule}" in value
    if isinstance(value, tuple):
        return any(_templated(v) for v in value)
    return False


def _expand(spec: ClaimSpec, schedules: Sequence[str]) -> list[ClaimSpec]:
    names = [f.name for f in fields(spec)]
    if not any(_templated(getattr(spec, n)) for n in names):
        return [spec]
    return [replace(spec, **{n: _substitute(getattr(spec, n), s) for n in names})
            for s in schedules]


def evaluate_claims(summary: Mapping, *, table: Mapping[str, Sequence[ClaimSpec]] | None = None
                    ) -> list[Claim]:
    """The claims of ``summary["experiment"]`` (from ``table``, default :data:`CLAIMS`) judged on
    ``summary["agents"]``, in table order; an experiment without claims gives ``[]``.

    ``summary`` is the object of :func:`rdr_advice.experiments.outputs.summarise` (only
    ``experiment`` and ``agents`` are read). See the module docstring for the verdict rules.
    """
    try:
        name, agents = summary["experiment"], summary["agents"]
    except (KeyError, TypeError):
        raise ConfigError("evaluate_claims needs a summary with 'experiment' and "
                          "'agents'") from None
    specs = (CLAIMS if table is None else table).get(name, ())
    schedules = schedules_of(agents)
    claims = []
    for spec in specs:
        for one in _expand(spec, schedules):
            claim = one.evaluate(agents)
            if claim is not None:
                claims.append(claim)
    return claims


def sensitivity_claims(summary: Mapping, reading: str, *,
                       table: Mapping[str, Sequence[ClaimSpec]] | None = None) -> list[Claim]:
    """The claims of :func:`evaluate_claims` judged under a sensitivity ``reading``: every agent
    key ``KEY@reading`` of ``summary["agents"]`` stands in for ``KEY`` (the agent trained again
    under the reading), the other variant keys are left out and the plain keys without such a
    stand-in are kept (agents the reading does not change). ``[]`` when no key holds the
    reading. The claims keep the plain keys' names, so the two lists pair up claim by claim.
    """
    try:
        name, agents = summary["experiment"], summary["agents"]
    except (KeyError, TypeError):
        raise ConfigError("sensitivity_claims needs a summary with 'experiment' and "
                          "'agents'") from None
    suffix = f"@{reading}"
    stand_ins = {k[:-len(suffix)]: v for k, v in agents.items() if k.endswith(suffix)}
    if not stand_ins:
        return []
    read = {k: v for k, v in agents.items() if "@" not in k}
    read.update(stand_ins)
    return evaluate_claims({"experiment": name, "agents": read}, table=table)


_LEVELS = ("full", "half", "quarter", "middle")
_USERS = ("o", "r", "p")
_PERSISTENT = ("pi-*", "pe-*", "state-*", "rule-*", "bpa-*", "broad-*")
_PI_O = INFERRED_STEPS_PER_RUN["pi-o"]
_PE_O = INFERRED_STEPS_PER_RUN["pe-o"]
_CAR_BEAT = ("seed: \"Both agents outperformed the unassisted Q-Learning agent, both achieving a "
             "higher step count and reward\" (seed Fig. 6; [NCA] Fig. 9, Table 7)")
_ROBOT_BEAT = ("seed: \"Both agents supported by the trainer obtain better results than "
               "baseline RL\" (seed Fig. 7)")

#: experiment name -> the claims checked on it (see the module docstring)
CLAIMS: dict[str, tuple[ClaimSpec, ...]] = {
    "mountain-car": (
        Beats("PI-R (with PPR) ends with fewer steps than UQL",
              "[NCA] Fig. 6: PI-R with PPR beats unassisted Q-learning",
              "final_steps", "lower", (("pi-r", "uql"),)),
        Beats("PI-R with PPR ends with fewer steps than PI-R without PPR",
              "[NCA] Fig. 6: without PPR (stored advice always followed) the agent gets stuck",
              "final_steps", "lower", (("pi-r", "pi-r-noppr"),)),
        Beats("PI-R uses fewer steps per episode than UQL over the whole run",
              "[NCA] Fig. 6: PI-R with PPR beats unassisted Q-learning",
              "run_steps", "lower", (("pi-r", "uql"),)),
        Threshold("every persistent agent interacts on fewer than 1% of its steps",
                  "seed: \"All persistent agents measured less than 1% of steps with direct "
                  "user interaction\"",
                  "run_interaction_rate", _PERSISTENT, "<", 0.01),
        Beats("rule-based users need at most a tenth of the interactions of state-based users "
              "with the same knowledge",
              "[NCA] Table 6: 2-3 (rule-based) against 45-254 (state-based) interactions",
              "total_interactions", "lower",
              tuple((f"rule-{lvl}", f"state-{lvl}") for lvl in _LEVELS), factor=0.1),
        Beats("persistent informative agents need fewer interactions than non-persistent ones",
              "[NCA] Table 5: 63-255 against 54,083-193,170 interactions",
              "total_interactions", "lower", tuple((f"pi-{u}", f"npi-{u}") for u in _USERS)),
        Beats("persistent evaluative agents need fewer interactions than non-persistent ones",
              "[NCA] Table 5: 47-668 against 58,355-500,499 interactions",
              "total_interactions", "lower", tuple((f"pe-{u}", f"npe-{u}") for u in _USERS)),
        Threshold("NPE-P and PE-P never solve the task (final steps at the 1,000-step limit, "
                  "within 1%)",
                  "[NCA] Figs. 6-7: NPE-P and PE-P never solve the task",
                  "final_steps", ("npe-p", "pe-p"), ">=", 990),
    ),
    "self-driving-car": (
        Beats("state-avoid collects more reward per episode than UQL over the run",
              _CAR_BEAT, "run_reward", "higher", (("state-avoid", "uql"),)),
        Beats("rule-avoid collects more reward per episode than UQL over the run",
              _CAR_BEAT, "run_reward", "higher", (("rule-avoid", "uql"),)),
        Beats("state-avoid and rule-avoid each drive more steps per episode than UQL over the "
              "run", _CAR_BEAT + ". Under [NCA] 4.2's reset rule every episode lasts 3,000 "
              "steps, so this half of the sentence cannot hold there (the paper's own "
              "contradiction)", "run_steps", "higher",
              (("state-avoid", "uql"), ("rule-avoid", "uql"))),
        Beats("rule-avoid needs fewer interactions than state-avoid",
              "[NCA] Table 7 and the seed: \"the number of interactions when using the "
              "state-based advice approach is 232 and when using broad advice is only 2\"",
              "total_interactions", "lower", (("rule-avoid", "state-avoid"),)),
        Threshold("neither state-avoid's nor rule-avoid's mean steps per episode reach the "
                  "3,000-step limit",
                  "seed: \"Figure [6a] shows that the agents never reached the 3000 step "
                  "limit\" (a figure of mean steps). The paper contradicts itself here: under [NCA] "
                  "4.2's reset rule only the limit ends an episode",
                  "peak_mean_steps", ("state-avoid", "rule-avoid"), "<", 3000),
    ),
    "robot": (
        Beats("BPA-R collects more reward per episode than the DQN over the run",
              _ROBOT_BEAT, "run_reward", "higher", (("bpa-r", "dqn"),)),
        Beats("NPI-R collects more reward per episode than the DQN over the run",
              _ROBOT_BEAT, "run_reward", "higher", (("npi-r", "dqn"),)),
        Beats("BPA-R converges earlier than NPI-R (converged: the first episode at which a "
              "run's moving average of reward, over its last-10% window, covers 90% of the way "
              "from its first window's level to its last's)",
              "seed: \"the persistent agent achieves convergence results slightly earlier than "
              "its non-persistent counterpart\" (seed Fig. 7)", "converged_episode", "lower",
              (("bpa-r", "npi-r"),)),
    ),
    "ppr-study": (
        Beats("pi-r@{schedule} ends with fewer steps than uql",
              "[NCA] Fig. 6: PI-R with PPR beats unassisted Q-learning",
              "final_steps", "lower", (("pi-r@{schedule}", "uql"),)),
        Beats("pi-r@{schedule} ends with fewer steps than pi-r-noppr",
              "[NCA] Fig. 6: without PPR (stored advice always followed) the agent gets stuck",
              "final_steps", "lower", (("pi-r@{schedule}", "pi-r-noppr"),)),
        About(f"pi-o@{{schedule}} takes about {_PI_O:,} steps per run (within 25%; 50%: partly)",
              "[NCA] Table 5: PI-O's 253 interactions at 0.46% of steps imply about "
              f"{_PI_O:,} steps per run (an inference)", "total_steps", "pi-o@{schedule}", _PI_O),
        About(f"pe-o@{{schedule}} takes about {_PE_O:,} steps per run (within 25%; 50%: partly)",
              "[NCA] Table 5: PE-O's 668 interactions at 0.91% of steps imply about "
              f"{_PE_O:,} steps per run (an inference)", "total_steps", "pe-o@{schedule}", _PE_O),
    ),
}

