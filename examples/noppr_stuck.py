"""What makes PI-R without PPR stick on mountain car, and the experiment that decides it.

[NCA] Fig. 6 shows PI-R without PPR (``pi-r-noppr``: stored advice always followed; the
realistic informative user, 94.87% accurate, 47.3% available, never advising a state twice)
stuck at the 1,000-step limit "once wrong advice accumulates". Ours reaches the limit in a few
percent of its episodes. This script finds where and why, and tests the cause:

1. **Train** ``pi-r-noppr`` (``runs`` x ``episodes``, one seed) with the interaction log. Every
   stored entry is one logged interaction (the user never advises a covered cell again), so the
   log says, per run, which cell holds advice, which action, and whether it is *wrong*: not the
   oracle's action at the state where it was given (the accuracy noise).
2. **Classify** each run by its final window (the last 10% of episodes): *stuck* when it
   averages 990 steps or more, *sticking* when at least one of those episodes reaches the
   1,000-step limit. The sticking runs are trained again with their states logged
   (:class:`EpisodeTails`, a state log of ``agents.state_log``): the last 300 states of every
   final-window episode that reached the limit are its *loop*.
3. **Replay** each run's final policy (stored action where a cell holds advice, greedy Q
   elsewhere; no exploration) from ``starts`` evenly spaced start positions in [-0.6, -0.4),
   v = 0. A start is *stuck* when it does not reach the goal in 1,000 steps; the cells its last
   300 steps visit are its loop.
4. **Causal tests.** On the replayed policies: (a) every wrong entry replaced by the oracle's
   action at its state; (b) the loop cells following the oracle at the car's actual state (as
   advice kept at full resolution would); (c) the four cells around (x = -0.48, v = 0) set to
   the trap found in (2) and (3) in the runs that do not stick; (d) the same where it takes one
   entry. In training, with the same seed: (e) a 100%-accurate user (the same draws
   otherwise); (f) no advice kept in the four cells; (g) the four cells holding the trap from
   the start.
5. **Readings** of the paper's user and storage, each trained at the same scale: the user's
   wrong action stored (as built), the user's true action stored while the wrong one is
   executed (the [SEN] code's trainer), accuracy drawn once per episode; and two references:
   a user that re-advises covered cells (the text forbids it for persistent agents) and PI-R
   with PPR (constant psi 0.8, which keeps following the advice 80% of the time).
6. **Plot** (``docs/images/experiments/noppr-stuck.png``): the stored advice of a sticking run
   with one of its training episodes at the limit, the four cells enlarged over the oracle's
   actions, and a run that does not stick (its four cells differ in the fewest entries) played
   from the same start.

    .venv/bin/python examples/noppr_stuck.py [--runs 100] [--episodes 500] [--seed 0]
        [--env rdr_advice/MountainCar-v0 | rdr_advice/MountainCarGoalZero-v0]
        [--starts 100] [--no-readings] [--plot PATH | --no-plot]

At the default scale it takes about four and a half minutes (276 s on a shared two-core
machine; ``--no-readings`` about two and a half), ``--runs 12 --episodes 40 --starts 10`` about
15 s. ``run(StuckConfig(...))`` returns what
``main`` prints as a :class:`StuckReport`.
"""

from __future__ import annotations

import argparse
import collections
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agents.batch_env import make_batch_env
from agents.factory import build_tabular_agent, build_user
from agents.state_log import StateLogEnv
from agents.tabular import TabularAgent, paper_config
from rdr_advice.advice import StateEncoder, States, StateTable
from rdr_advice.agent_names import resolve_agent
from rdr_advice.errors import ConfigError
from rdr_advice.experiments.statistics import Interval, final_window, mean_interval
from rdr_advice.ppr import PPRConfig
from rdr_advice.users import StateUser
from rdr_advice.users.oracles import MountainCarDynamics

__all__ = ["StuckConfig", "StuckReport", "Trained", "Replay", "Test", "Reading", "run", "main",
           "TRAP_CELLS", "TRAP_ACTIONS"]

MOUNTAIN_CAR = "rdr_advice/MountainCar-v0"
#: the mountain cars it runs on: gymnasium's reward (-1 on the goal step too) and [NCA]'s (0 there)
ENVS = (MOUNTAIN_CAR, "rdr_advice/MountainCarGoalZero-v0")
ROOT = Path(__file__).resolve().parent.parent
PLOT = ROOT / "docs" / "images" / "experiments" / "noppr-stuck.png"
#: the episode limit; a replay of this many steps that has not reached the goal is stuck
LIMIT = 1000
#: a run is stuck when its final window averages at least this many steps
STUCK_STEPS = 990
#: the last steps of an episode at the limit (or of a stuck replay) that make its loop
LOOP_STEPS = 300
#: the cells of the 20 x 20 grid that meet at (x = -0.48, v = 0): position bins 7 and 8,
#: velocity bins 9 (v < 0) and 10 (v >= 0); a cell's id is position bin * 20 + velocity bin
TRAP_CELLS = (7 * 20 + 9, 7 * 20 + 10, 8 * 20 + 9, 8 * 20 + 10)
#: the trap: push right left of x = -0.48 and push left right of it, whatever the velocity
TRAP_ACTIONS = (2, 2, 0, 0)
LETTERS = "L0R"  # push_left, do_nothing, push_right


@dataclass(frozen=True)
class StuckConfig:
    """What to run."""

    runs: int = 100
    """Runs of each trained agent (one batch)."""
    episodes: int = 500
    """Episodes per run."""
    seed: int = 0
    """The seed of every agent (the experiments' default)."""
    env: str = MOUNTAIN_CAR
    """The mountain car (one of :data:`ENVS`)."""
    starts: int = 100
    """Start positions per run in the replays, evenly spaced in [-0.6, -0.4)."""
    readings: bool = True
    """Train the readings of the paper's user and storage (step 5)."""
    plot: Path | None = PLOT
    """Where the figure goes (``None``: no figure)."""


@dataclass
class Trained:
    """One trained agent: per-episode ``steps`` and ``interactions`` ``(R, episodes)``, the
    final stored ``table`` ``(R, 400)`` (-1 where none) and Q-tables, and, where the interaction
    log was on, one row per stored entry: its run, cell, action, whether it is wrong, and the
    state ``(x, v)`` it was given in."""

    steps: np.ndarray
    interactions: np.ndarray
    table: np.ndarray
    q: np.ndarray
    seconds: float
    entry_run: np.ndarray | None = None
    entry_cell: np.ndarray | None = None
    entry_action: np.ndarray | None = None
    entry_wrong: np.ndarray | None = None
    entry_x: np.ndarray | None = None
    entry_v: np.ndarray | None = None

    def wrong_map(self) -> np.ndarray:
        """``(R, 400)`` bool: the cells whose stored action is a wrong one."""
        out = np.zeros(self.table.shape, dtype=bool)
        out[self.entry_run, self.entry_cell] = self.entry_wrong
        return out

    def window(self) -> np.ndarray:
        """The final window's steps, ``(R, final_window(episodes))``."""
        return self.steps[:, -final_window(self.steps.shape[1]):]

    def sticking(self) -> np.ndarray:
        """``(R,)`` bool: at least one final-window episode reached the limit."""
        return (self.window() >= LIMIT).any(axis=1)


@dataclass
class Replay:
    """Final policies played from ``S`` starts: ``length`` ``(R, S)`` steps (LIMIT: stuck);
    for the stuck starts (``stuck_index`` into the flattened ``R * S``) the last LOOP_STEPS
    cells, positions, velocities and actions, ``(n, LOOP_STEPS)`` each."""

    length: np.ndarray
    stuck_index: np.ndarray
    cells: np.ndarray
    x: np.ndarray
    v: np.ndarray
    actions: np.ndarray

    @property
    def stuck(self) -> np.ndarray:
        return self.length >= LIMIT

    @property
    def stuck_rows(self) -> np.ndarray:
        """The run row of each stuck start."""
        return self.stuck_index // self.length.shape[1]

    def stuck_share(self) -> float:
        return float(self.stuck.mean()) if self.stuck.size else 0.0

    def sticking_runs(self) -> int:
        return int(self.stuck.any(axis=1).sum())


@dataclass(frozen=True)
class Test:
    """One causal test: ``runs`` tested; sticking runs ``before`` and ``after``; the share of
    stuck replay starts (replay tests) or of episodes at the limit (training tests) ``share_
    before`` and ``share_after``."""

    name: str
    runs: int
    before: int
    after: int
    share_before: float
    share_after: float


@dataclass(frozen=True)
class Reading:
    """One trained reading: final steps (mean of the final windows, 95% interval over runs),
    the share of all episodes at the limit, stuck and sticking runs, interactions per run."""

    name: str
    final: Interval
    capped: float
    stuck: int
    sticking: int
    interactions: float
    seconds: float


@dataclass
class StuckReport:
    """What :func:`run` measured; :func:`main` prints it."""

    config: StuckConfig
    window: int
    final: np.ndarray
    capped_final: np.ndarray
    stuck: np.ndarray
    sticking: np.ndarray
    entries_per_run: np.ndarray
    wrong_per_run: np.ndarray
    wrong_in_trap: np.ndarray
    replay_stuck: np.ndarray
    replay_training_corr: float
    training_loops: dict
    replay_loops: dict
    configurations: list
    trap_oracle_share: list
    causal: list[Test]
    readings: list[Reading] = field(default_factory=list)
    plot: Path | None = None
    plotted: dict = field(default_factory=dict)
    seconds: float = 0.0


# -- the oracle and the grid -------------------------------------------------------------------
class _World:
    """What the analysis shares: the schema, the 20 x 20 discretizer, the realistic user and
    its oracle, the dynamics."""

    def __init__(self, env_id: str = MOUNTAIN_CAR) -> None:
        if env_id not in ENVS:
            raise ConfigError(f"the analysis runs on {' or '.join(ENVS)}, got {env_id!r}")
        self.env_id = env_id
        env = make_batch_env(env_id, [0], 0)
        self.schema = env.schema
        env.close()
        self.encoder = StateEncoder(self.schema)
        self.bins = paper_config(env_id).bins
        self.disc = self.encoder.discretizer(self.bins)
        self.user = build_user(env_id, resolve_agent("pi-r-noppr"),
                               actions=self.schema.actions)
        self.oracle = self.user.oracle
        self.dynamics = MountainCarDynamics()
        self.names = list(self.schema.actions)

    def oracle_at(self, x, v) -> np.ndarray:
        """The oracle's action at positions ``x`` and velocities ``v`` (any equal shapes)."""
        raw = np.stack([np.ravel(x), np.ravel(v)], axis=1).astype(np.float64)
        return self.oracle.actions(States.from_raw(raw, self.encoder)).reshape(np.shape(x))

    def cell(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.disc(np.stack([x, v], axis=1))

    def cell_box(self, cell: int) -> tuple[float, float, float, float]:
        """``(x0, x1, v0, v1)`` of a cell of the grid."""
        d = self.dynamics
        px, pv = divmod(int(cell), self.bins)
        wx = (d.max_position - d.min_position) / self.bins
        wv = 2 * d.max_speed / self.bins
        return (d.min_position + px * wx, d.min_position + (px + 1) * wx,
                -d.max_speed + pv * wv, -d.max_speed + (pv + 1) * wv)

    def oracle_share(self, cell: int, action: int, n: int = 41) -> float:
        """The share of a cell (``n`` x ``n`` points) where the oracle says ``action``."""
        x0, x1, v0, v1 = self.cell_box(cell)
        x, v = np.meshgrid(x0 + (x1 - x0) * (np.arange(n) + 0.5) / n,
                           v0 + (v1 - v0) * (np.arange(n) + 0.5) / n)
        return float((self.oracle_at(x, v) == action).mean())


# -- the advice models and the user of the variants ----------------------------------------------
class TrueActionTable(StateTable):
    """A state table that keeps the oracle's action where the user advised: the user's *true*
    action, before its accuracy noise made the executed one wrong (the [SEN] code's trainer)."""

    def __init__(self, *args, oracle, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.oracle = oracle

    def record(self, runs, states, advice, *, actions=None, rules=None):
        true = self.oracle.actions(states)[np.asarray(runs, dtype=np.int64)]
        return super().record(runs, states, true, actions=actions, rules=rules)


class TrapCellsTable(StateTable):
    """A state table whose four trap cells are kept empty (``fill=False``: advice given there
    is executed but not kept, so the user may advise them again) or hold the trap from the
    start (``fill=True``: the user never advises them)."""

    def __init__(self, *args, fill: bool, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.fill = fill
        if fill:
            everyone = np.arange(self.n_runs)
            for cell, action in zip(TRAP_CELLS, TRAP_ACTIONS):
                super().record(everyone, States(self.n_runs, key=np.full(self.n_runs, cell)),
                               np.full(self.n_runs, action))

    def record(self, runs, states, advice, *, actions=None, rules=None):
        runs = np.asarray(runs, dtype=np.int64)
        keep = ~np.isin(self._keys(states)[runs], TRAP_CELLS)
        return super().record(runs[keep], states, np.asarray(advice)[keep], actions=actions,
                              rules=rules)


class EpisodeAccuracyUser(StateUser):
    """A state-based user that is right or wrong for a whole episode: at each episode's start
    it is the oracle with probability ``accuracy``, else every advice of that episode is a
    wrong action (drawn as the plain user draws it). The per-episode draws come from one stream
    per run (``SeedSequence(seed, spawn_key=(run, 1000))``), apart from the agent's."""

    def __init__(self, oracle, profile, *, seed: int, runs) -> None:
        super().__init__(oracle, profile)
        self._rngs = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(r, 1000)))
                      for r in runs]
        self._right = np.array([g.random() < profile.accuracy for g in self._rngs])

    def episodes_ended(self, ended) -> None:
        for row in ended.runs:
            self._right[row] = self._rngs[row].random() < self.profile.accuracy

    def _answer(self, query, available, first, second):
        return super()._answer(query, available,
                               None if first is None else self._right.copy(), second)


# -- training ------------------------------------------------------------------------------------
#: the readings of step 5 (the first is the agent as the project builds it)
READINGS = ("as built", "true action stored", "accuracy per episode",
            "user re-advises covered cells", "with PPR (constant psi 0.8)")
#: the trained causal tests of step 4
TRAINING_TESTS = ("(e) a 100%-accurate user (the same draws)",
                  "(f) no advice kept in the four cells",
                  "(g) the four cells hold the trap RRLL from the start")


def _entries(world: _World, log: list[dict]):
    run = np.array([r["run"] for r in log], dtype=np.int64)
    x = np.array([r["state"]["position"] for r in log])
    v = np.array([r["state"]["velocity"] for r in log])
    action = np.array([world.names.index(r["advice"]) for r in log], dtype=np.int64)
    return run, world.cell(x, v), action, action != world.oracle_at(x, v), x, v


def build(world: _World, config: StuckConfig, variant: str = "as built", *,
          runs=None) -> TabularAgent:
    """The ``pi-r-noppr`` agent of ``variant`` (one of :data:`READINGS` or
    :data:`TRAINING_TESTS`) for ``runs`` (default all of ``config.runs``)."""
    runs = list(range(config.runs)) if runs is None else list(runs)
    env_id = world.env_id
    if variant == "as built":
        return build_tabular_agent(env_id, resolve_agent("pi-r-noppr"), seed=config.seed,
                                   runs=runs, log_interactions=True)
    if variant == TRAINING_TESTS[0]:
        return build_tabular_agent(env_id, resolve_agent("pi-r-noppr"), seed=config.seed,
                                   runs=runs, accuracy=1.0)
    if variant == READINGS[4]:
        return build_tabular_agent(env_id, resolve_agent("pi-r"), seed=config.seed,
                                   runs=runs, ppr=PPRConfig(schedule="constant", psi=0.8))
    user, disc, R, A = world.user, world.disc, len(runs), len(world.names)
    model = StateTable(R, disc.n_states, A, discretizer=disc)
    if variant == READINGS[1]:
        model = TrueActionTable(R, disc.n_states, A, discretizer=disc, oracle=world.oracle)
    elif variant == READINGS[2]:
        user = EpisodeAccuracyUser(user.oracle, user.profile, seed=config.seed, runs=runs)
    elif variant == READINGS[3]:
        user = StateUser(user.oracle, user.profile, silence_covered=False)
    elif variant in TRAINING_TESTS[1:]:
        model = TrapCellsTable(R, disc.n_states, A, discretizer=disc,
                               fill=variant == TRAINING_TESTS[2])
    else:
        raise ConfigError(f"unknown variant {variant!r} (variants: "
                          f"{', '.join(READINGS + TRAINING_TESTS)})")
    return TabularAgent(make_batch_env(env_id, runs, config.seed), seed=config.seed,
                        config=paper_config(env_id), runs=runs, advice_model=model,
                        user=user, ppr=PPRConfig(schedule="off"))


def train(world: _World, config: StuckConfig, variant: str = "as built") -> Trained:
    """Train :func:`build`'s agent for ``config.episodes``."""
    started = time.perf_counter()
    agent = build(world, config, variant)
    try:
        result = agent.train(config.episodes)
    finally:
        agent.close()
    trained = Trained(result.steps, result.interactions, np.array(agent.advice_model.table),
                      result.q, time.perf_counter() - started)
    if result.interaction_log is not None:
        (trained.entry_run, trained.entry_cell, trained.entry_action, trained.entry_wrong,
         trained.entry_x, trained.entry_v) = _entries(world, result.interaction_log)
    return trained


class EpisodeTails(StateLogEnv):
    """The state log, kept as the last LOOP_STEPS states of each episode ``first <= e < end``
    that reaches the limit (``tails[(row, e)]``, ``(LOOP_STEPS, 2)``; a run that finished its
    episodes goes on stepping while slower runs end theirs, and those episodes are not its), and
    every state of one episode ``whole = (row, episode)`` (``path``). Like its base it passes
    every call through and draws nothing, so training is unchanged."""

    def __init__(self, env, *, first: int, end: int,
                 whole: tuple[int, int] | None = None) -> None:
        super().__init__(env, 1)
        self.first, self.end = first, end
        self.whole = whole
        self.tails: dict[tuple[int, int], np.ndarray] = {}
        self.path: list[np.ndarray] = []
        self._ring = np.zeros((self.n_envs, LOOP_STEPS, 2))
        self._rows = np.arange(self.n_envs)

    def step(self, actions: np.ndarray):
        length = self._steps - self._start
        self._ring[self._rows, length % LOOP_STEPS] = self._current
        if self.whole is not None and self._episode[self.whole[0]] == self.whole[1]:
            self.path.append(self._current[self.whole[0]].copy())
        self._steps += 1
        out = self.env.step(actions)
        self._current = out[0]
        return out

    def restart(self, mask: np.ndarray) -> np.ndarray:
        length = self._steps - self._start
        episode = self._episode
        kept = mask & (length >= LIMIT) & (episode >= self.first) & (episode < self.end)
        for row in np.flatnonzero(kept):
            order = (np.arange(LOOP_STEPS) + length[row]) % LOOP_STEPS  # oldest first
            self.tails[(int(row), int(self._episode[row]))] = self._ring[row, order].copy()
        return super().restart(mask)


def training_loops(world: _World, config: StuckConfig, trained: Trained,
                   whole: tuple[int, int] | None) -> tuple[dict, np.ndarray | None]:
    """Train the sticking runs again with :class:`EpisodeTails` (run ``r`` of a batch equals
    run ``r`` trained alone, which is checked) and sum up the loops of their final-window
    episodes at the limit; ``whole = (run, episode)`` also returns that episode's states."""
    runs = [int(r) for r in np.flatnonzero(trained.sticking())]
    if not runs:
        return {"episodes": 0}, None
    agent = build(world, config, runs=runs)
    first = config.episodes - final_window(config.episodes)
    row_of = {r: j for j, r in enumerate(runs)}
    agent.env = recorder = EpisodeTails(
        agent.env, first=first, end=config.episodes,
        whole=None if whole is None else (row_of[whole[0]], whole[1]))
    try:
        result = agent.train(config.episodes)
    finally:
        agent.close()
    if not np.array_equal(result.steps, trained.steps[runs]):
        raise RuntimeError("the sticking runs trained again differ from the batch's")
    expected = int((trained.window()[runs] >= LIMIT).sum())
    if len(recorder.tails) != expected:
        raise RuntimeError(f"{len(recorder.tails)} logged episodes at the limit, the steps say "
                           f"{expected}")
    wrong = trained.wrong_map()
    shares = collections.defaultdict(list)
    for (row, _), tail in sorted(recorder.tails.items()):
        run = runs[row]
        cells = world.cell(tail[:, 0], tail[:, 1])
        stored = trained.table[run, cells]
        shares["in the four cells"].append(np.isin(cells, TRAP_CELLS).mean())
        shares["on cells holding advice"].append((stored >= 0).mean())
        shares["stored action not the oracle's at the car's state"].append(
            (stored != world.oracle_at(tail[:, 0], tail[:, 1])).mean())
        shares["loops with a wrong entry"].append(float(wrong[run, np.unique(cells)].any()))
    summary = {"episodes": len(recorder.tails), "runs": len(runs)}
    summary.update({k: float(np.mean(v)) for k, v in shares.items()})
    path = np.array(recorder.path) if whole is not None else None
    return summary, path


# -- replay --------------------------------------------------------------------------------------
def start_positions(n: int) -> np.ndarray:
    """``n`` start positions evenly spaced in [-0.6, -0.4) (the centres of ``n`` equal parts)."""
    return -0.6 + 0.2 * (np.arange(n) + 0.5) / n


def _act(world: _World, table, q, row, x, v, oracle_cells=None) -> np.ndarray:
    """The final policy's action: the stored one where the cell holds advice, else the first
    best of Q; in ``oracle_cells`` (``(R, 400)`` bool) the oracle's at the actual state."""
    cell = world.cell(x, v)
    stored = table[row, cell]
    action = np.where(stored >= 0, stored, q[row, cell].argmax(axis=1))
    if oracle_cells is not None:
        follow = oracle_cells[row, cell]
        if follow.any():
            action[follow] = world.oracle_at(x[follow], v[follow])
    return action


def replay(world: _World, table: np.ndarray, q: np.ndarray, starts: np.ndarray, *,
           oracle_cells: np.ndarray | None = None) -> Replay:
    """Play every run's final policy (:func:`_act`) from every start, no exploration, no
    learning, for at most LIMIT steps."""
    R, S = table.shape[0], len(starts)
    x = np.tile(starts, R)
    v = np.zeros_like(x)
    row = np.repeat(np.arange(R), S)
    alive = np.ones(R * S, dtype=bool)
    length = np.zeros(R * S, dtype=np.int64)
    kept = {"cells": [], "x": [], "v": [], "actions": []}
    dyn = world.dynamics
    for t in range(LIMIT):
        action = _act(world, table, q, row, x, v, oracle_cells)
        if t >= LIMIT - LOOP_STEPS:
            kept["cells"].append(world.cell(x, v).astype(np.int16))
            kept["x"].append(x.astype(np.float32))
            kept["v"].append(v.astype(np.float32))
            kept["actions"].append(action.astype(np.int8))
        x_next, v_next = dyn.step(x, v, action)
        x = np.where(alive, x_next, x)
        v = np.where(alive, v_next, v)
        length += alive
        alive &= ~dyn.at_goal(x, v)
    stuck_index = np.flatnonzero(length >= LIMIT)
    tail = {k: np.stack(a, axis=1)[stuck_index] for k, a in kept.items()}
    return Replay(length.reshape(R, S), stuck_index, **tail)


def play(world: _World, table: np.ndarray, q: np.ndarray, run: int, x0: float) -> np.ndarray:
    """The states of run ``run``'s final policy played from ``(x0, 0)`` until the goal or the
    limit, ``(T, 2)``."""
    x, v = np.array([x0]), np.array([0.0])
    row = np.array([run])
    path = []
    for _ in range(LIMIT):
        path.append((x[0], v[0]))
        x, v = world.dynamics.step(x, v, _act(world, table, q, row, x, v))
        if world.dynamics.at_goal(x, v)[0]:
            break
    return np.array(path)


def replay_loops(world: _World, trained: Trained, rep: Replay) -> dict:
    """What the stuck replay starts' loops are made of."""
    if rep.stuck_index.size == 0:
        return {"stuck starts": 0}
    row = rep.stuck_rows
    wrong = trained.wrong_map()
    stored = trained.table[row[:, None], rep.cells]
    oracle_here = world.oracle_at(rep.x.astype(np.float64), rep.v.astype(np.float64))
    loop_wrong = np.array([wrong[r, np.unique(c)].any() for r, c in zip(row, rep.cells)])
    cells = collections.Counter()
    for r in np.unique(row):
        cells.update(np.unique(rep.cells[row == r]).tolist())
    return {
        "stuck starts": int(rep.stuck_index.size),
        "runs": int(np.unique(row).size),
        "in the four cells": float(np.isin(rep.cells, TRAP_CELLS).mean()),
        "on cells holding advice": float((stored >= 0).mean()),
        "stored action not the oracle's at the car's state":
            float((rep.actions != oracle_here).mean()),
        "loops with a wrong entry": float(loop_wrong.mean()),
        "x range": float((rep.x.max(axis=1) - rep.x.min(axis=1)).mean()),
        "x centre": float(((rep.x.max(axis=1) + rep.x.min(axis=1)) / 2).mean()),
        "max |v|": float(np.abs(rep.v).max(axis=1).mean()),
        "cells": [(divmod(c, world.bins), n) for c, n in cells.most_common(8)],
    }


def configuration(table: np.ndarray) -> list[str]:
    """Each run's stored actions in the four trap cells as letters (``.``: none)."""
    return ["".join(LETTERS[a] if a >= 0 else "." for a in four)
            for four in table[:, list(TRAP_CELLS)]]


def configuration_table(trained: Trained, replay_stuck: np.ndarray) -> list[tuple]:
    """Per configuration of the four trap cells: ``(letters, runs, sticking runs, share of
    their final-window episodes at the limit, share of stuck replay starts, runs with a wrong
    entry in the four cells)``, the most sticking first."""
    wrong4 = trained.wrong_map()[:, list(TRAP_CELLS)].any(axis=1)
    capped = (trained.window() >= LIMIT).mean(axis=1)
    sticking = trained.sticking()
    groups = collections.defaultdict(list)
    for r, key in enumerate(configuration(trained.table)):
        groups[key].append(r)
    rows = [(key, len(m), int(sticking[m].sum()), float(capped[m].mean()),
             float(replay_stuck[m].mean()), int(wrong4[m].sum()))
            for key, m in ((k, np.array(v)) for k, v in groups.items())]
    return sorted(rows, key=lambda r: (-r[2], -r[3], -r[1], r[0]))


def replay_tests(world: _World, trained: Trained, rep: Replay, starts: np.ndarray) -> list[Test]:
    """The causal tests (a)-(d) on the final policies (module docstring)."""
    R, S = trained.table.shape[0], len(starts)
    out = []
    fixed = trained.table.copy()
    w = trained.entry_wrong
    fixed[trained.entry_run[w], trained.entry_cell[w]] = world.oracle_at(trained.entry_x[w],
                                                                         trained.entry_v[w])
    after = replay(world, fixed, trained.q, starts)
    out.append(Test("(a) wrong entries -> the oracle's action at their state", R,
                    rep.sticking_runs(), after.sticking_runs(), rep.stuck_share(),
                    after.stuck_share()))
    loop_cells = np.zeros(trained.table.shape, dtype=bool)
    for i, cells in zip(rep.stuck_index, rep.cells):
        loop_cells[i // S, np.unique(cells)] = True
    after = replay(world, trained.table, trained.q, starts, oracle_cells=loop_cells)
    out.append(Test("(b) loop cells follow the oracle at the car's state", R,
                    rep.sticking_runs(), after.sticking_runs(), rep.stuck_share(),
                    after.stuck_share()))
    free = np.flatnonzero(~rep.stuck.any(axis=1))
    trap = np.array(TRAP_ACTIONS)
    differing = (trained.table[:, list(TRAP_CELLS)] != trap).sum(axis=1)
    for name, chosen in (("(c) the trap RRLL set in the four cells of runs that do not stick",
                          free),
                         ("(d) the one entry set, in runs whose four cells lack one", free[
                             differing[free] == 1])):
        injected = trained.table[chosen].copy()
        injected[:, list(TRAP_CELLS)] = trap
        after = replay(world, injected, trained.q[chosen], starts)
        out.append(Test(name, int(chosen.size), 0, after.sticking_runs(), 0.0,
                        after.stuck_share()))
    return out


def training_test(name: str, trained: Trained, other: Trained) -> Test:
    return Test(name, trained.steps.shape[0], int(trained.sticking().sum()),
                int(other.sticking().sum()), float((trained.steps >= LIMIT).mean()),
                float((other.steps >= LIMIT).mean()))


def reading(name: str, trained: Trained) -> Reading:
    final = trained.window().mean(axis=1)
    return Reading(name, mean_interval(final, what=name), float((trained.steps >= LIMIT).mean()),
                   int((final >= STUCK_STEPS).sum()), int(trained.sticking().sum()),
                   float(trained.interactions.sum(axis=1).mean()), trained.seconds)


# -- the figure --------------------------------------------------------------------------------
def choose_runs(trained: Trained, rep: Replay) -> tuple[int | None, int | None]:
    """The sticking run to draw (the most final-window episodes at the limit, preferring one
    with no wrong entry in the four cells) and a run that sticks neither in training nor in the
    replay whose four cells differ from the first's in the fewest entries (then the lowest
    final steps)."""
    wrong4 = trained.wrong_map()[:, list(TRAP_CELLS)].any(axis=1)
    capped = (trained.window() >= LIMIT).sum(axis=1)
    final = trained.window().mean(axis=1)
    stuck_rows = np.flatnonzero(trained.sticking())
    a = None
    if stuck_rows.size:
        clean = stuck_rows[~wrong4[stuck_rows]]
        pool = clean if clean.size else stuck_rows
        a = int(pool[np.argmax(capped[pool])])
    free = np.flatnonzero(~trained.sticking() & ~rep.stuck.any(axis=1))
    if not free.size:
        return a, None
    if a is None:
        return None, int(free[np.argmin(final[free])])
    four = trained.table[:, list(TRAP_CELLS)]
    order = np.lexsort((final[free], (four[free] != four[a]).sum(axis=1)))
    return a, int(free[order[0]])


def draw(world: _World, trained: Trained, path: Path, runs: tuple, paths: dict,
         config: StuckConfig, episode: int) -> None:
    """The figure of the module docstring, saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch, Rectangle

    stuck_run, free_run = runs
    d = world.dynamics
    colours = ["#ffffff", "#3b78c3", "#b0b0b0", "#e8892b"]  # none, left, nothing, right
    cmap = ListedColormap(colours)
    xs = np.linspace(d.min_position, d.max_position, world.bins + 1)
    vs = np.linspace(-d.max_speed, d.max_speed, world.bins + 1)
    wrong = trained.wrong_map()
    first, last = world.cell_box(TRAP_CELLS[0]), world.cell_box(TRAP_CELLS[-1])
    x0, x1, v0, v1 = first[0], last[1], first[2], last[3]
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.8))

    def grid(ax, run, title):
        ax.set_xlabel("position")
        ax.set_ylabel("velocity")
        if run is None:
            ax.set_title(f"{title}: none at this scale", fontsize=10)
            return
        table = trained.table[run].reshape(world.bins, world.bins)  # [position bin, v bin]
        ax.pcolormesh(xs, vs, table.T + 1, cmap=cmap, vmin=0, vmax=3, edgecolors="#dddddd",
                      linewidth=0.3)
        cx, cv = np.meshgrid((xs[:-1] + xs[1:]) / 2, (vs[:-1] + vs[1:]) / 2, indexing="ij")
        w = wrong[run].reshape(world.bins, world.bins)
        ax.plot(cx[w], cv[w], "kx", markersize=7, mew=1.6)
        traj = paths.get(run)
        if traj is not None and len(traj):
            ax.plot(traj[:, 0], traj[:, 1], "-", color="black", lw=0.8)
            ax.plot(traj[0, 0], traj[0, 1], "o", color="#2ca02c", ms=6)
        ax.add_patch(Rectangle((x0, v0), x1 - x0, v1 - v0, fill=False, ec="red", lw=1.5))
        ax.axvline(d.goal_position, color="green", ls=":", lw=1)
        ax.set_title(title, fontsize=10)

    n_stuck = len(paths.get(stuck_run, ()))
    n_free = len(paths.get(free_run, ()))
    grid(axes[0], stuck_run, f"run {stuck_run} (sticks): stored advice, x = wrong entry;\n"
         f"training episode {episode + 1}: {n_stuck} steps, the limit")
    grid(axes[2], free_run, f"run {free_run} (does not stick): stored advice;\n"
         f"its final policy from the same start: {n_free} steps to the goal")
    ax = axes[1]
    gx, gv = np.meshgrid(np.linspace(x0, x1, 240), np.linspace(v0, v1, 240))
    ax.pcolormesh(gx, gv, world.oracle_at(gx, gv) + 1, cmap=cmap, vmin=0, vmax=3, alpha=0.35,
                  shading="auto")
    for cell in TRAP_CELLS:
        cx0, cx1, cv0, cv1 = world.cell_box(cell)
        ax.add_patch(Rectangle((cx0, cv0), cx1 - cx0, cv1 - cv0, fill=False, ec="black", lw=1))
        for run, where, weight, colour in ((stuck_run, 0.3, "bold", "black"),
                                           (free_run, 0.7, "normal", "#555555")):
            if run is None:
                continue
            a = trained.table[run, cell]
            text = "-" if a < 0 else LETTERS[a] + ("*" if wrong[run, cell] else "")
            ax.text(cx0 + where * (cx1 - cx0), (cv0 + cv1) / 2, text, ha="center",
                    va="center", fontsize=15, weight=weight, color=colour)
    for run, style, colour in ((stuck_run, "-", "black"), (free_run, "--", "#555555")):
        traj = paths.get(run)
        if traj is not None and len(traj):
            ax.plot(traj[:, 0], traj[:, 1], style, color=colour, lw=0.9)
    ax.set_xlim(x0, x1)
    ax.set_ylim(v0, v1)
    ax.set_xlabel("position")
    ax.set_ylabel("velocity")
    ax.set_title("the four cells at (x = -0.48, v = 0) over the oracle's actions; stored:\n"
                 f"bold run {stuck_run} (solid path), grey run {free_run} (dashed); "
                 "* = wrong entry", fontsize=10)
    handles = [Patch(color=colours[1], label="push left"),
               Patch(color=colours[2], label="no push"),
               Patch(color=colours[3], label="push right"),
               Patch(facecolor="white", edgecolor="#999999", label="no advice stored")]
    fig.legend(handles=handles, loc="lower center", ncol=4, frameon=False)
    fig.suptitle(f"PI-R without PPR on {config.env} ({config.runs} runs x {config.episodes} "
                 f"episodes, seed {config.seed}): kept advice that pushes towards x = -0.48 "
                 "whatever the velocity holds the car there", fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- the experiment ------------------------------------------------------------------------------
def run(config: StuckConfig = StuckConfig(), *, progress=None) -> StuckReport:
    """The deciding experiment (module docstring); ``progress(message)`` hears each stage."""
    say = progress or (lambda message: None)
    started = time.perf_counter()
    world = _World(config.env)
    say("training pi-r-noppr")
    trained = train(world, config)
    R = config.runs
    window = trained.window()
    final = window.mean(axis=1)
    say("replaying the final policies")
    starts = start_positions(config.starts)
    rep = replay(world, trained.table, trained.q, starts)
    replay_stuck = rep.stuck.mean(axis=1)
    share = (window >= LIMIT).mean(axis=1)
    corr = (float(np.corrcoef(replay_stuck, share)[0, 1])
            if replay_stuck.std() > 0 and share.std() > 0 else float("nan"))
    stuck_run, free_run = choose_runs(trained, rep)
    episode = (int(np.flatnonzero(window[stuck_run] >= LIMIT)[-1]) + config.episodes
               - window.shape[1]) if stuck_run is not None else None
    say("training the sticking runs again with their states logged")
    loops, stuck_path = training_loops(world, config, trained,
                                       None if stuck_run is None else (stuck_run, episode))
    say("causal tests")
    causal = replay_tests(world, trained, rep, starts)
    for name in TRAINING_TESTS:
        say(f"causal test {name}")
        causal.append(training_test(name, trained, train(world, config, name)))
    wrong = trained.wrong_map()
    report = StuckReport(
        config=config, window=window.shape[1], final=final,
        capped_final=(window >= LIMIT).sum(axis=1), stuck=final >= STUCK_STEPS,
        sticking=trained.sticking(), entries_per_run=np.bincount(trained.entry_run, minlength=R),
        wrong_per_run=wrong.sum(axis=1), wrong_in_trap=wrong[:, list(TRAP_CELLS)].sum(axis=1),
        replay_stuck=replay_stuck, replay_training_corr=corr, training_loops=loops,
        replay_loops=replay_loops(world, trained, rep),
        configurations=configuration_table(trained, replay_stuck),
        trap_oracle_share=[(divmod(c, world.bins), LETTERS[a], world.oracle_share(c, a))
                           for c, a in zip(TRAP_CELLS, TRAP_ACTIONS)],
        causal=causal)
    if config.readings:
        report.readings.append(reading(READINGS[0], trained))
        for name in READINGS[1:]:
            say(f"reading: {name}")
            report.readings.append(reading(name, train(world, config, name)))
    if config.plot is not None:
        say("drawing")
        paths = {}
        if stuck_path is not None:
            paths[stuck_run] = stuck_path
        if free_run is not None:
            x0 = stuck_path[0, 0] if stuck_path is not None else float(starts[len(starts) // 2])
            paths[free_run] = play(world, trained.table, trained.q, free_run, x0)
        draw(world, trained, Path(config.plot), (stuck_run, free_run), paths, config,
             episode if episode is not None else config.episodes - 1)
        report.plot = Path(config.plot)
        report.plotted = {"runs": (stuck_run, free_run), "episode": episode,
                          "steps": {r: len(p) for r, p in paths.items()},
                          "four cells": {r: configuration(trained.table)[r]
                                         for r in (stuck_run, free_run) if r is not None}}
    report.seconds = time.perf_counter() - started
    return report


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _print_loops(title: str, loops: dict) -> None:
    print(f"\n{title}:")
    for key, value in loops.items():
        if key in ("x range", "x centre", "max |v|"):
            value = f"{value:.4f}"
        elif isinstance(value, float):
            value = _pct(value)
        print(f"  {key}: {value}")


def main(argv=None) -> StuckReport:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", choices=ENVS, default=MOUNTAIN_CAR)
    parser.add_argument("--starts", type=int, default=100)
    parser.add_argument("--no-readings", action="store_true", help="skip step 5")
    parser.add_argument("--plot", type=Path, default=PLOT)
    parser.add_argument("--no-plot", action="store_true")
    args = parser.parse_args(argv)
    for name in ("runs", "episodes", "starts"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1, got {getattr(args, name)}")
    if args.seed < 0:
        parser.error(f"--seed must be non-negative, got {args.seed}")
    config = StuckConfig(runs=args.runs, episodes=args.episodes, seed=args.seed, env=args.env,
                         starts=args.starts, readings=not args.no_readings,
                         plot=None if args.no_plot else args.plot)
    report = run(config, progress=lambda m: print(f"... {m}", flush=True))
    R, w = config.runs, report.window
    print(f"\npi-r-noppr on {config.env}: {R} runs x {config.episodes} episodes, seed "
          f"{config.seed}; final window: the last {w} episodes of each run")
    print(f"\n| runs | stuck (final >= {STUCK_STEPS}) | sticking (a final episode at {LIMIT}) "
          f"| final episodes at {LIMIT} | final steps, mean |\n|---|---|---|---|---|")
    capped = int(report.capped_final.sum())
    print(f"| {R} | {int(report.stuck.sum())} | {int(report.sticking.sum())} | {capped} of "
          f"{R * w} ({_pct(capped / (R * w))}) | {report.final.mean():.1f} |")
    s = report.sticking
    print("\n| per run | sticking runs | other runs |\n|---|---|---|")
    for label, values, fmt in (
            ("stored entries", report.entries_per_run, "{:.1f}"),
            ("wrong entries", report.wrong_per_run, "{:.2f}"),
            ("wrong entries in the four cells", report.wrong_in_trap, "{:.2f}"),
            ("stuck replay starts", 100 * report.replay_stuck, "{:.1f}%")):
        a = fmt.format(values[s].mean()) if s.any() else "-"
        b = fmt.format(values[~s].mean()) if (~s).any() else "-"
        print(f"| {label} | {a} | {b} |")
    print(f"\nreplays from {config.starts} starts per run: correlation of a run's stuck starts "
          f"with its final episodes at the limit {report.replay_training_corr:.3f}")
    _print_loops("loops of the final-window training episodes at the limit (shares of their "
                 f"last {LOOP_STEPS} steps)", report.training_loops)
    _print_loops(f"loops of the stuck replay starts (their last {LOOP_STEPS} steps)",
                 report.replay_loops)
    print("\nthe four cells (7,9) (7,10) (8,9) (8,10) around (x = -0.48, v = 0), their stored "
          "actions (L left, 0 none, R right, . none):\n| four cells | runs | sticking | final "
          "episodes at the limit | stuck replay starts | runs with a wrong entry there |\n"
          "|---|---|---|---|---|---|")
    for key, n, k, capped_share, rstuck, wrong in report.configurations:
        print(f"| {key} | {n} | {k} | {_pct(capped_share)} | {_pct(rstuck)} | {wrong} |")
    print("\nthe trap RRLL: the share of each cell where the oracle says its action: "
          + ", ".join(f"{cell} {a} {_pct(x)}" for cell, a, x in report.trap_oracle_share))
    print("\ncausal tests (share: of stuck replay starts, or of all training episodes at the "
          "limit)\n| test | runs | sticking before | after | share before | after |\n"
          "|---|---|---|---|---|---|")
    for t in report.causal:
        print(f"| {t.name} | {t.runs} | {t.before} | {t.after} | {_pct(t.share_before)} | "
              f"{_pct(t.share_after)} |")
    if report.readings:
        print(f"\nreadings of the paper's user and storage ({R} runs x {config.episodes} "
              "episodes)\n| reading | final steps [95%] | episodes at the limit | stuck runs | "
              "sticking runs | interactions / run | s |\n|---|---|---|---|---|---|---|")
        for r in report.readings:
            print(f"| {r.name} | {r.final.mean:.0f} [{r.final.lo:.0f}, {r.final.hi:.0f}] | "
                  f"{_pct(r.capped)} | {r.stuck} | {r.sticking} | {r.interactions:,.0f} | "
                  f"{r.seconds:.0f} |")
    if report.plot is not None:
        p = report.plotted
        print(f"\nplot: {report.plot} (runs {p['runs']}, episode {p['episode']}, steps "
              f"{p['steps']}, four cells {p['four cells']})")
    print(f"wall time: {report.seconds:.0f} s")
    return report


if __name__ == "__main__":
    main()
