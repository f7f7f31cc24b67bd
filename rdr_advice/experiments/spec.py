"""The paper's experiments: which environment, which agents, at what scale.

Each :class:`Experiment` names its environment, the agent keys it knows (the paper's short
names), its default scale (the paper's, where the authors printed it), and the groups of agents
drawn together in its plots. The numbers the paper reports for the same agents are in
:mod:`rdr_advice.experiments.paper`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..agent_names import AgentSpec, resolve_agent
from ..errors import ConfigError, suggestion

__all__ = ["Experiment", "Setup", "Variant", "AgentOptions", "EXPERIMENTS", "PPR_STUDY_SCHEDULES",
           "PAPER_PPR", "SENSITIVITY_READINGS", "ROBOT_K_SWEEP",
           "experiment", "select_agents"]


@dataclass(frozen=True)
class Setup:
    """A named configuration of an experiment: every parameter that is not the agent's.

    ``env`` is the environment the agents train on; ``ppr`` the keyword arguments of
    :class:`~rdr_advice.ppr.PPRConfig` for the persistent agents; ``greedy_every`` the training
    episodes between two greedy evaluation episodes (``None``: none); ``learner`` options the
    learner reads (the robot's: ``{"robot": NAME}``, one of the DQN's named robot set-ups);
    ``sources`` says, per parameter, where its value comes from: the authors' text, their
    code, or our reading where neither pins it.
    """

    name: str
    summary: str
    env: str
    ppr: Mapping[str, Any] = field(default_factory=dict)
    greedy_every: int | None = 10
    learner: Mapping[str, Any] = field(default_factory=dict)
    sources: Mapping[str, str] = field(default_factory=dict)

    def describe(self) -> dict:
        """The set-up as a JSON-able dict (what ``summary.json`` and ``report.md`` record)."""
        return {"name": self.name, "summary": self.summary, "env": self.env,
                "ppr": dict(self.ppr), "greedy_every": self.greedy_every,
                "learner": dict(self.learner), "sources": dict(self.sources)}


@dataclass(frozen=True)
class Variant:
    """An agent key that is another agent with changed parameters: ``base`` (an agent key)
    with ``ppr`` overriding the set-up's PPR parameters and ``learner`` its learner options
    (e.g. the robot's ``{"n_clusters": 8}``); ``label`` explains it in reports."""

    base: str
    label: str
    ppr: Mapping[str, Any] = field(default_factory=dict)
    learner: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class AgentOptions:
    """An agent key of a user's grid (:mod:`rdr_advice.experiments.grid`): the agent
    ``agent`` (a kind or a short name, as ``rdr-advice train --agent`` takes it) with ``user``
    and ``advice``; ``rules`` the simulated user's knowledge and the features it declares (a
    rule file's path; ``None``: the environment's own); ``accuracy`` / ``availability``
    replacing the user's profile where given; ``ppr`` overriding the set-up's PPR parameters.
    ``label`` says in reports what sets it apart from its agent."""

    agent: str
    user: str | None = None
    advice: str | None = None
    rules: str | None = None
    accuracy: float | None = None
    availability: float | None = None
    ppr: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def spec(self) -> AgentSpec:
        """The :class:`~rdr_advice.agent_names.AgentSpec` of ``agent``, ``user`` and
        ``advice``."""
        return resolve_agent(self.agent, self.user, self.advice)


@dataclass(frozen=True)
class Experiment:
    """One experiment of the paper.

    ``agents`` lists the valid agent keys in report order; ``runs``/``episodes`` are the
    defaults; ``plot_groups`` maps a plot title to the keys drawn in it (``uql``/``dqn`` are
    added as the reference where present). ``setups`` are its named configurations
    (``default_setup`` is run unless ``--config`` names another); ``variants`` define the keys
    that are other agents with changed parameters (``pi-r@constant``). ``success_steps``:
    where only reaching the goal ends an episode early, the world's episode limit; an episode
    of fewer steps succeeded (``None``: the report gives no success rate). ``episode_limit``:
    where an episode that survives is cut at a step limit the authors' agents never reached (the
    car's 3,000), the limit: the report then splits the episodes that reach it from those that
    end before it (``None``: no split). ``batched_runs``:
    whether its learners train many runs as one batch (the tabular agents) or one run at a
    time (the DQN), which decides how the runner cuts the runs into units.

    ``sensitivity`` names the readings (variant suffixes, ``pi-r@constant`` has ``constant``)
    under which its claims are judged a second time, beside the configuration's own verdicts,
    each with a label for reports (:func:`rdr_advice.experiments.claims.sensitivity_claims`).

    An experiment of a user's grid file (:func:`rdr_advice.experiments.grid.load_grid`) has
    ``grid``, the file's parsed form as JSON (``None`` for the paper's experiments: only those
    are set beside the paper's tables and claims), and ``agent_options``, each key's
    :class:`AgentOptions`; the runner hands the whole definition to its workers.
    """

    name: str
    env: str
    agents: tuple[str, ...]
    runs: int
    episodes: int
    reference: str
    plot_groups: dict = field(default_factory=dict)
    note: str = ""
    setups: Mapping[str, Setup] = field(default_factory=dict)
    default_setup: str = "paper"
    variants: Mapping[str, Variant] = field(default_factory=dict)
    success_steps: int | None = None
    batched_runs: bool = True
    episode_limit: int | None = None
    agent_options: Mapping[str, AgentOptions] = field(default_factory=dict)
    grid: Mapping[str, Any] | None = None
    sensitivity: Mapping[str, str] = field(default_factory=dict)

    def setup(self, name: str | None = None) -> Setup:
        """The set-up called ``name`` (default: ``default_setup``); ``ConfigError`` listing the
        valid names otherwise."""
        name = self.default_setup if name is None else name
        if name not in self.setups:
            hint, extra = suggestion(str(name), self.setups)
            raise ConfigError(f"unknown configuration {name!r} for experiment {self.name!r} "
                              f"(configurations: {', '.join(self.setups)}){extra}")
        return self.setups[name]

    def agent(self, key: str) -> tuple[str, Variant | None]:
        """The base agent key of ``key`` and its variant (``None`` for a plain key)."""
        variant = self.variants.get(key)
        return (key, None) if variant is None else (variant.base, variant)


#: the PPR schedules of the PPR study, by the name used in its agent keys (``pi-r@NAME``)
PPR_STUDY_SCHEDULES: dict[str, dict] = {
    "linear": {"schedule": "episode-absolute", "decay": 0.05},
    "constant": {"schedule": "constant"},
    "floor-0.2": {"schedule": "episode-absolute", "decay": 0.05, "floor": 0.2},
    "floor-0.5": {"schedule": "episode-absolute", "decay": 0.05, "floor": 0.5},
    "mult-0.005": {"schedule": "episode-multiplicative", "decay": 0.005},
    "mult-0.01": {"schedule": "episode-multiplicative", "decay": 0.01},
    "mult-0.05": {"schedule": "episode-multiplicative", "decay": 0.05},
    "entry-use": {"schedule": "entry-use", "decay": 0.05},
    "entry-step": {"schedule": "entry-step", "decay": 0.05},
}
_SCHEDULE_LABELS = {
    "linear": "psi 0.8, -0.05 per episode (0 after 16)",
    "constant": "psi 0.8 for ever",
    "floor-0.2": "psi 0.8, -0.05 per episode, never below 0.2",
    "floor-0.5": "psi 0.8, -0.05 per episode, never below 0.5",
    "mult-0.005": "psi 0.8 x 0.995 per episode",
    "mult-0.01": "psi 0.8 x 0.99 per episode",
    "mult-0.05": "psi 0.8 x 0.95 per episode (the 'paper' configuration's reading of [NCA])",
    "entry-use": "a rate per stored state: 0.8, -0.05 each time it is followed",
    "entry-step": "a rate per stored state: 0.8, -0.05 every step ([SEN] code's PPR.step)",
}
_STUDY_BASES = ("pi-o", "pi-r", "pe-o")
_STUDY_VARIANTS = {f"{base}@{name}": Variant(base, f"{base} with PPR '{name}': "
                                             f"{_SCHEDULE_LABELS[name]}", ppr=ppr)
                   for name, ppr in PPR_STUDY_SCHEDULES.items() for base in _STUDY_BASES}

#: the robot's k-means sweep ([SEN]: k = 2)
ROBOT_K_SWEEP = (2, 8, 32)
_ROBOT_K_VARIANTS = {
    **{f"bpa-r@k{k}": Variant("bpa-r", f"bpa-r with k-means k = {k} (the [SEN] trainer: "
                                       "advises covered clusters too)",
                              learner={"n_clusters": k}) for k in ROBOT_K_SWEEP},
    **{f"bpa-r@k{k}-silent": Variant("bpa-r", f"bpa-r with k-means k = {k} and a trainer "
                                              "silent on clusters that hold advice",
                                     learner={"n_clusters": k, "silence_covered": True})
       for k in ROBOT_K_SWEEP},
}

_MC = "rdr_advice/MountainCar-v0"
_MC_GOAL_ZERO = "rdr_advice/MountainCarGoalZero-v0"
_CAR = "rdr_advice/SelfDrivingCar-v0"
_CAR_RESET = "rdr_advice/SelfDrivingCarReset-v0"
_ROOM = "rdr_advice/DomesticRobot-v0"
_ARENA = "rdr_advice/DomesticRobotArena-v0"

#: the tabular experiments' "paper" PPR: [NCA]'s text, read as a relative decay
PAPER_PPR = {"schedule": "episode-multiplicative", "psi": 0.8, "decay": 0.05}
_PAPER_PPR_SOURCE = ("[NCA] text: psi starts at 0.8 and 'decreases by 5% each episode', read as "
                     "x0.95 per episode: a decrease 'by 5%' of a quantity is relative, and the "
                     "seed's Fig. 2 says psi 'decays over time'; -0.05 per episode, the other "
                     "reading, is the 'ours' configuration. Chosen from the text, not from "
                     "results")
#: the sensitivity readings of the mountain-car experiment: the agents that use PPR trained
#: again with another schedule (``pi-r@constant``), judged against the same claims
SENSITIVITY_READINGS: dict[str, dict] = {"constant": {**PPR_STUDY_SCHEDULES["constant"], "psi": 0.8}}
_SENSITIVITY_LABELS = {"constant": "constant psi 0.8 (never decays): a sensitivity reading, "
                                   "not the paper's text"}
_OURS_PPR = {"schedule": "episode-absolute", "psi": 0.8, "decay": 0.05}
_OURS_PPR_SOURCE = "[NCA] text 'decreases by 5% each episode' read as -0.05 per episode"
_TABULAR_SOURCES = {"q_learning": "[NCA] (mountain car: alpha 0.25, gamma 0.9, epsilon 0.1, "
                                  "20 x 20 bins, Q = 0; car: alpha 0.1, gamma 0.999, "
                                  "epsilon 0.01)",
                    "users": "[NCA] Table 1",
                    "greedy_every": "ours (the paper reports no greedy evaluation)"}
_WORLD_SOURCES = {
    _MC_GOAL_ZERO: "[NCA] section 4.1: -1 per step, 0 on reaching the goal",
    _MC: "gymnasium's reward: -1 on every step, the goal's included",
    _CAR_RESET: "[NCA] section 4.2: a collision costs -100 'along with' a reset to a safe "
                "position, the lowest speed and the heading with the longest free distance; "
                "only the 3,000-step limit ends an episode",
    _CAR: "ours (the first wave's reading): a collision ends the episode",
}


def _tabular_setups(paper_env: str, ours_env: str) -> dict[str, Setup]:
    return {
        "paper": Setup("paper", "the authors' parameters, world and PPR as their text states "
                       "them", paper_env, ppr=PAPER_PPR,
                       sources={**_TABULAR_SOURCES, "ppr": _PAPER_PPR_SOURCE,
                                "world": _WORLD_SOURCES[paper_env]}),
        "ours": Setup("ours", "the first wave's reading: PPR decays 0.05 per episode", ours_env,
                      ppr=_OURS_PPR, sources={**_TABULAR_SOURCES, "ppr": _OURS_PPR_SOURCE,
                                              "world": _WORLD_SOURCES[ours_env]}),
    }


_ROBOT_SETUPS = {
    "paper": Setup("paper", "the [SEN] code's arena, reflex, trainer and PPR", _ARENA,
                   ppr={"schedule": "entry-step", "psi": 0.8, "decay": 0.05},
                   greedy_every=10, learner={"robot": "paper"},
                   sources={"world": "[SEN] code (Supervisor.py): 1 m arena, centre start, "
                                     "target within 0.08 m, four boxes, reflex driving",
                            "ppr": "[SEN] code: per-cluster rate 0.8, -0.05 per decision "
                                   "step, reset when advised, used in the random branch",
                            "epsilon": "[SEN] code: x0.99 per episode, floor 0.01",
                            "trainer": "[SEN] code: not silenced, stores its true action",
                            "dqn": "our reading: a working DQN (the [SEN] code's barely "
                                   "learns), see docs/dqn.md",
                            "clusters": "[SEN]: k-means k = 2; features that keep the "
                                        "heading are our reading"}),
    "ours": Setup("ours", "the first wave's room: 8 m, target 8.8 m away, no reflex", _ROOM,
                  ppr=_OURS_PPR, greedy_every=10, learner={"robot": "ours"},
                  sources={"world": "ours (a furnished 8 m room)", "ppr": _OURS_PPR_SOURCE}),
}
#: a sensitivity run: "paper" with the [SEN] code's own DQN instead of ours (docs/dqn.md)
_ROBOT_SETUPS["sen-dqn"] = Setup(
    "sen-dqn", "the paper set-up with the [SEN] code's own DQN (a sensitivity run)", _ARENA,
    ppr=_ROBOT_SETUPS["paper"].ppr, greedy_every=10, learner={"robot": "sen-dqn"},
    sources={**_ROBOT_SETUPS["paper"].sources,
             "dqn": "[SEN] code (Supervisor.py: build_network, trainNetwork, execute): linear "
                    "layers, softmax output, squared error over the 3 outputs on raw rewards, "
                    "Nadam 0.01; after each episode one fit (one epoch, batches of 32) on as "
                    "many replay transitions as the episode had steps, then the target copy"})


_MC_AGENTS = (
    "uql", "npi-o", "npi-r", "npi-p", "pi-o", "pi-r", "pi-p", "npe-o", "npe-r", "npe-p",
    "pe-o", "pe-r", "pe-p", "pi-r-noppr", "state-full", "state-half", "state-quarter",
    "state-middle", "rule-full", "rule-half", "rule-quarter", "rule-middle", "bpa-o", "bpa-r",
    "bpa-p",
)
#: the mountain-car agents that follow stored advice through PPR (the others ignore its
#: schedule: no advice kept, or kept advice always followed)
_MC_PPR_AGENTS = tuple(k for k in _MC_AGENTS
                       if k.split("-")[0] in ("pi", "pe", "state", "rule", "bpa")
                       and not k.endswith("-noppr"))
_MC_SENSITIVITY_VARIANTS = {
    f"{base}@{name}": Variant(base, f"{base} with {_SENSITIVITY_LABELS[name]}", ppr=ppr)
    for name, ppr in SENSITIVITY_READINGS.items() for base in _MC_PPR_AGENTS}

EXPERIMENTS: dict[str, Experiment] = {
    "mountain-car": Experiment(
        name="mountain-car", env=_MC_GOAL_ZERO,
        agents=(*_MC_AGENTS, *_MC_SENSITIVITY_VARIANTS), runs=100,
        episodes=500, reference="uql",
        plot_groups={
            "informative, non-persistent": ("npi-o", "npi-r", "npi-p"),
            "informative, persistent": ("pi-o", "pi-r", "pi-p"),
            "evaluative, non-persistent": ("npe-o", "npe-r", "npe-p"),
            "evaluative, persistent": ("pe-o", "pe-r", "pe-p"),
            "PPR or not": ("pi-r", "pi-r-noppr"),
            "state-based users": ("state-full", "state-half", "state-quarter", "state-middle"),
            "rule-based users": ("rule-full", "rule-half", "rule-quarter", "rule-middle"),
            "broad-persistent (clusters)": ("bpa-o", "bpa-r", "bpa-p"),
            "PPR: the text's decay or constant psi (sensitivity)":
                ("pi-r", "pi-r@constant", "pi-o", "pi-o@constant", "pi-r-noppr"),
        },
        note="[NCA] 100 experiments per agent, 500 episodes; the agents that use PPR run "
             "again with constant psi (KEY@constant), a sensitivity reading.",
        setups=_tabular_setups(_MC_GOAL_ZERO, _MC), variants=_MC_SENSITIVITY_VARIANTS,
        sensitivity={name: _SENSITIVITY_LABELS[name] for name in SENSITIVITY_READINGS},
        success_steps=1000),
    "self-driving-car": Experiment(
        name="self-driving-car", env=_CAR_RESET,
        agents=("uql", "state-avoid", "rule-avoid", "bpa-r"), runs=30, episodes=300,
        reference="uql",
        plot_groups={"state-based vs rule-based": ("state-avoid", "rule-avoid", "bpa-r")},
        note="the authors do not print the car's runs and episodes; 30 x 300 is our default.",
        setups=_tabular_setups(_CAR_RESET, _CAR), episode_limit=3000),
    "robot": Experiment(
        name="robot", env=_ARENA, agents=("dqn", "npi-r", "bpa-r"),
        runs=5, episodes=500, reference="dqn",
        plot_groups={"DQN with advice": ("npi-r", "bpa-r")},
        note="[SEN] code: 500 episodes of at most 300 steps; runs are not printed (5 is ours).",
        setups=_ROBOT_SETUPS, success_steps=300, batched_runs=False),
    "robot-k": Experiment(
        name="robot-k", env=_ARENA, agents=tuple(_ROBOT_K_VARIANTS), runs=3, episodes=500,
        reference="bpa-r@k2",
        plot_groups={"the [SEN] trainer (advises covered clusters)":
                     tuple(k for k in _ROBOT_K_VARIANTS if not k.endswith("-silent")),
                     "a trainer silent on covered clusters":
                     tuple(k for k in _ROBOT_K_VARIANTS if k.endswith("-silent"))},
        note="the bpa-r agent with k-means k = 2 ([SEN]), 8 and 32, with the [SEN] trainer and "
             "with one silent on covered clusters: interactions against success.", setups=_ROBOT_SETUPS, variants=_ROBOT_K_VARIANTS, success_steps=300,
        batched_runs=False),
    "ppr-study": Experiment(
        name="ppr-study", env=_MC, agents=("uql", "pi-r-noppr", *_STUDY_VARIANTS), runs=20,
        episodes=500, reference="uql",
        plot_groups={f"PPR '{name}'": (*(f"{base}@{name}" for base in _STUDY_BASES),
                                        "pi-r-noppr") for name in PPR_STUDY_SCHEDULES},
        note="mountain car, the PPR schedules of [NCA]'s text and the [SEN] code side by side "
             "(20 runs x 500 episodes by default).",
        setups={"paper": _tabular_setups(_MC_GOAL_ZERO, _MC)["paper"]}, variants=_STUDY_VARIANTS,
        success_steps=1000),
}


def experiment(name: str) -> Experiment:
    """The experiment called ``name`` (``ConfigError`` listing the valid names otherwise)."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        hint, extra = suggestion(name, EXPERIMENTS)
        raise ConfigError(f"unknown experiment {name!r} (experiments: {', '.join(EXPERIMENTS)})"
                          f"{extra}") from None


def select_agents(exp: Experiment, keys: str | list[str] | None) -> tuple[str, ...]:
    """The agent keys to run: all by default, else the given ones (validated, in given order)."""
    if keys is None:
        return exp.agents
    if isinstance(keys, str):
        keys = [k.strip() for k in keys.split(",") if k.strip()]
    if not keys:
        raise ConfigError("no agents selected")
    unknown = [k for k in keys if k not in exp.agents]
    if unknown:
        hint, extra = suggestion(unknown[0], exp.agents)
        raise ConfigError(f"unknown agent {unknown[0]!r} for experiment {exp.name!r}{extra} "
                          f"(valid: {', '.join(exp.agents)})")
    return tuple(dict.fromkeys(keys))
