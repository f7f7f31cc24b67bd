"""Batched tabular Q-learning with interactive advice, persistence and probabilistic policy reuse.

A :class:`TabularAgent` is a batch of ``R`` independent learners stepping ``R`` environments
(a :class:`~agents.batch_env.BatchEnv`). Run ``i`` owns row ``i`` of everything: its Q-table (one
``(R, S, A)`` array), its store in the advice model, its user's decisions, its PPR state, its
environment and its random stream. Runs are reproducible bit for bit from ``seed`` and
independent of ``R``: run 7 of a batch of 100 equals the same seed run alone (``runs=[7]``).

One step of run ``i`` (informative advice)::

    s            = the discretised state (GridDiscretizer over the env's schema)
    a_default    = epsilon-greedy on Q[s]  (ties broken at random)
    stored       = advice_model.lookup(s)                      # persistent agents
    a_intended   = stored action with PPR probability psi, else a_default
    user         sees (s, a_intended, how it was chosen, whether s is covered)
    a            = the user's action where it advises (always executed), else a_intended
    advice_model.record(...) for each advised run               # persistent agents
    s', r        = env.step(a)
    Q[s, a]     += alpha * (r + gamma * max Q[s'] * (not terminated) - Q[s, a])

With evaluative advice the action is epsilon-greedy, the user judges ``(s, a)`` after the step,
and the judgement ``e`` (+1 / -1) is added to the reward as ``evaluation_reward * e``; a
persistent agent stores it and, when it takes ``a`` in ``s`` again without a new judgement,
adds the stored one with PPR probability psi.

Randomness per run and step: exactly ``2 + A + 1 + user.uniforms_per_step`` uniforms from the
run's stream (:class:`~agents.streams.RunStreams`), ``2 + A`` for unassisted agents:
explore-or-not, the random action, ``A`` tie-breaking noises (among actions within
``tie_noise`` of the best one -- exact ties in practice -- one is picked uniformly), the PPR draw
and the user's draws.

The step above is :class:`rdr_advice.advised.AdvisedStep`'s (lookup, PPR, user, record, log),
written here in its vectorised form: the agent draws its uniforms in blocks of 256 steps and
hands a block to the user at once (:meth:`~rdr_advice.users.User.for_block`), folds
epsilon-greedy and tie-breaking into one argmax, takes evaluative advice (judged after the
step), masks the runs that finished their episodes, logs knowledge silences, and binds its
per-step numpy calls (the step costs a few microseconds; the component's per-call checks, case
handling and result tuple would cost more than the step's work, and the speed goals of
``benchmarks/agents.py`` would not hold). ``tests/test_advised.py`` checks that both give the
same Q-tables, interaction logs and episode lengths from the same uniforms.

A run stops learning after its ``episodes`` episodes (its Q-table, advice and PPR state freeze)
while slower runs of the batch finish theirs.

The paper's parameters (:data:`PAPER_CONFIGS`, from the worlds' profiles): mountain car
alpha 0.25, gamma 0.9, epsilon 0.1, 20 x 20 bins, Q = 0; self-driving car alpha 0.1, gamma
0.999, epsilon 0.01 (its state space is 2^8 x 9 = 2,304 states).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from rdr_advice.advice import (EVALUATIVE, INFORMATIVE, AdviceModel, NoAdvice,
                               States, StateEncoder, check_advice_type)
from rdr_advice.advice.base import ZERO, count_true, select
from rdr_advice.advised import check_rules_user
from rdr_advice.checks import positive_int
from rdr_advice.errors import ConfigError
from rdr_advice.ppr import PPR, PPRConfig
from rdr_advice.store import atomic_write_text
from rdr_advice.users import (SOURCE_EXPLORE, SOURCE_POLICY, SOURCE_REUSE,
                              EpisodeEnd, Query, User)
from rdr_advice.wording import counted

from .batch_env import BatchEnv
from .progress import progress_bar
from .streams import RunStreams

__all__ = ["QLearningConfig", "PAPER_CONFIGS", "paper_config", "TabularAgent", "TrainingResult"]

#: added to the random action's Q-value on an exploring step, so that one argmax picks the
#: epsilon-greedy action (Q-values stay far below it: |Q| <= max |r| / (1 - gamma))
EXPLORE_BONUS = 1e30


@dataclass(frozen=True)
class QLearningConfig:
    """Parameters of tabular Q-learning (one set per environment, see ``PAPER_CONFIGS``)."""

    alpha: float = 0.25
    """Learning rate."""
    gamma: float = 0.9
    """Discount factor."""
    epsilon: float = 0.1
    """Probability of a uniformly random action (epsilon-greedy)."""
    bins: int = 20
    """Uniform bins per continuous feature (discrete features keep their own values)."""
    q_init: float = 0.0
    """Initial value of every Q-table entry."""
    evaluation_reward: float = 1.0
    """Size of the supplementary reward of one evaluative judgement (+1 or -1 times this)."""
    tie_noise: float = 1e-9
    """Actions within this of the best Q-value count as tied; ties are broken at random."""
    max_episode_steps: int | None = None
    """Episode limit; ``None`` keeps the environment's (mountain car 1,000, the car 3,000)."""

    def __post_init__(self) -> None:
        for name in ("alpha", "gamma", "epsilon"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not 0.0 <= value <= 1.0:
                raise ConfigError(f"Q-learning {name} must be a number in [0, 1], got {value!r}")
        if isinstance(self.bins, bool) or not isinstance(self.bins, int) or self.bins < 1:
            raise ConfigError(f"bins must be a positive int, got {self.bins!r}")
        for name in ("q_init", "evaluation_reward", "tie_noise"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ConfigError(f"{name} must be a finite number, got {value!r}")
        if self.tie_noise < 0:
            raise ConfigError(f"tie_noise must be >= 0, got {self.tie_noise}")
        if abs(self.q_init) > 1e15:
            raise ConfigError(f"q_init must lie within +-1e15, got {self.q_init}")
        if self.max_episode_steps is not None and (
                isinstance(self.max_episode_steps, bool)
                or not isinstance(self.max_episode_steps, int) or self.max_episode_steps < 1):
            raise ConfigError(f"max_episode_steps must be a positive int or None, got "
                              f"{self.max_episode_steps!r}")


class _PaperConfigs(Mapping):
    """env id -> :class:`QLearningConfig`, over the registered profiles whose learner is
    tabular (each profile's ``learner_config``)."""

    def __getitem__(self, env_id: str) -> QLearningConfig:
        if env_id not in self._ids():
            raise KeyError(env_id)
        return paper_config(env_id)

    def _ids(self) -> tuple[str, ...]:
        from rdr_advice.profiles import iter_profiles

        return tuple(p.env_id for p in iter_profiles() if p.learner == "tabular")

    def __iter__(self):
        return iter(self._ids())

    def __len__(self) -> int:
        return len(self._ids())


#: the authors' Q-learning parameters per environment id, from the worlds' profiles
PAPER_CONFIGS: Mapping[str, QLearningConfig] = _PaperConfigs()


def paper_config(env_id: str) -> QLearningConfig:
    """The :class:`QLearningConfig` of an environment id's profile (its ``learner_config``:
    the paper's parameters for the project's worlds); ``ConfigError`` for an id whose profile
    learns by another learner or whose options are not Q-learning's."""
    from rdr_advice.profiles import profile_for

    profile = profile_for(env_id)
    if profile.learner != "tabular":
        raise ConfigError(f"no tabular Q-learning parameters for {env_id!r}: its profile's "
                          f"learner is {profile.learner!r}; tabular agents run on "
                          f"{', '.join(PAPER_CONFIGS)} and on gymnasium envs with small boxes")
    try:
        return QLearningConfig(**profile.learner_config)
    except TypeError as err:
        raise ConfigError(f"the profile of {env_id!r} gives learner_config "
                          f"{dict(profile.learner_config)} that QLearningConfig does not take: "
                          f"{err}") from None


@dataclass
class TrainingResult:
    """What a training run produced, per run (row) and episode (column).

    ``steps``, ``rewards`` and ``interactions`` are ``(R, episodes)``; ``reuses`` counts the
    steps on which stored advice was followed; ``runs`` the run ids; ``interaction_log`` one
    dict per interaction (when logging was on): run, episode, step, state, intended action,
    advice, source (``"state"`` or ``"rule"``) and the handed-over rule. ``episodes_done[i]``
    is the number of recorded episodes of run ``i``; after a step-budget training the columns
    past it hold ``-1`` (``nan`` for rewards).

    ``reuse_probability`` (``(R, episodes)`` float, persistent agents) is, per episode, the mean
    over the steps on which the advice model held advice of the probability that PPR followed
    it (``nan`` for an episode without such a step). With greedy evaluation
    (``train(greedy_every=N)``), ``greedy_at`` lists the numbers of finished training episodes
    after which each run played one greedy episode (no advice, no exploration, no learning),
    and ``greedy_steps`` / ``greedy_rewards`` (``(R, len(greedy_at))``) hold what they scored.

    ``silence_log`` (informative advice, when logging was on): the trainer's *knowledge
    silences*, the states where it was asked and gave no advice because it knows none is needed
    (``Response.declined``), the first one per run and Q-table cell (as a persistent agent is
    advised once per cell): one dict each, like an interaction's with ``"advice": None`` and
    ``"kind": "declined"``. They are not interactions (``interactions`` does not count them) and
    recording them changes nothing in training. ``None`` when not recorded.
    """

    runs: tuple[int, ...]
    steps: np.ndarray
    rewards: np.ndarray
    interactions: np.ndarray
    reuses: np.ndarray
    q: np.ndarray
    interaction_log: list[dict] | None = None
    episodes_done: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    reuse_probability: np.ndarray | None = None
    greedy_at: tuple[int, ...] = ()
    greedy_steps: np.ndarray | None = None
    greedy_rewards: np.ndarray | None = None
    silence_log: list[dict] | None = None

    def __post_init__(self) -> None:
        if self.episodes_done is None:
            self.episodes_done = np.full(len(self.runs), self.steps.shape[1], dtype=np.int64)

    @property
    def total_steps(self) -> int:
        """Agent steps over all runs and recorded episodes."""
        return int(np.where(self.steps > 0, self.steps, 0).sum())

    def run(self, i: int) -> dict:
        """Row ``i`` as a dict of arrays (steps, rewards, interactions, reuses)."""
        return {"steps": self.steps[i], "rewards": self.rewards[i],
                "interactions": self.interactions[i], "reuses": self.reuses[i]}

    def write_csv(self, path) -> None:
        """Per-episode rows: ``run,episode,steps,reward,interactions,reuses`` (written
        atomically)."""
        lines = ["run,episode,steps,reward,interactions,reuses\n"]
        for i, run in enumerate(self.runs):
            for e in range(int(self.episodes_done[i])):
                lines.append(f"{run},{e},{int(self.steps[i, e])},{_num(self.rewards[i, e])},"
                             f"{int(self.interactions[i, e])},{int(self.reuses[i, e])}\n")
        atomic_write_text(path, "".join(lines))

    def write_jsonl(self, path) -> None:
        """The interaction log, one JSON object per line (empty when logging was off; written
        atomically)."""
        atomic_write_text(path, "".join(json.dumps(record, sort_keys=True) + "\n"
                                        for record in self.interaction_log or ()))

    def write_silences_jsonl(self, path) -> None:
        """The knowledge silences (``silence_log``), one JSON object per line (empty when none
        were recorded; written atomically)."""
        atomic_write_text(path, "".join(json.dumps(record, sort_keys=True) + "\n"
                                        for record in self.silence_log or ()))


def _num(x: float) -> str:
    x = float(x)
    return str(int(x)) if x.is_integer() else repr(x)


class TabularAgent:
    """A batch of tabular Q-learners with an advice model, a user and PPR (module docstring).

    ``env``: the batch of environments (its ``n_envs`` is ``R``). ``runs``: the run ids of the
    rows (default ``0 .. R-1``), which select the random streams. ``advice_model``: ``None`` for
    unassisted or non-persistent agents (a :class:`NoAdvice`), else a persistent model of ``R``
    runs. ``user``: ``None`` for unassisted agents. ``ppr``: the reuse schedule (default: PPR
    with psi 0.8 decaying 0.05 per episode). ``log_interactions``: keep every interaction in the
    result's ``interaction_log``, and the user's knowledge silences in its ``silence_log``
    (informative advice). ``greedy_env``: a factory of the environments greedy
    evaluation plays in (``greedy_env(ids)`` -> a :class:`BatchEnv` with one environment per
    id, seeded from the ``"greedy"`` streams).
    """

    def __init__(self, env: BatchEnv, *, seed: int, config: QLearningConfig | None = None,
                 runs: Sequence[int] | None = None, advice_model: AdviceModel | None = None,
                 user: User | None = None, ppr: PPRConfig | None = None,
                 advice_type: str = INFORMATIVE, log_interactions: bool = False,
                 greedy_env: Callable[[Sequence[int]], BatchEnv] | None = None) -> None:
        self.env = env
        self.greedy_env = greedy_env
        self.config = config if config is not None else QLearningConfig()
        if not isinstance(self.config, QLearningConfig):
            raise ConfigError(f"config must be a QLearningConfig, got {type(self.config).__name__}")
        self.n_runs = int(env.n_envs)
        self.runs = tuple(range(self.n_runs)) if runs is None else tuple(int(r) for r in runs)
        if len(self.runs) != self.n_runs:
            raise ConfigError(f"{len(self.runs)} run ids for {self.n_runs} environments")
        self.seed = seed
        self.schema = env.schema
        self.encoder = StateEncoder(self.schema)
        self.discretizer = self.encoder.discretizer(self.config.bins)
        self.n_states = self.discretizer.n_states
        self.n_actions = len(self.schema.actions)
        self.advice_type = check_advice_type(advice_type)
        if advice_model is None:
            advice_model = NoAdvice(self.n_runs, self.n_actions, self.advice_type)
        if advice_model.n_runs != self.n_runs:
            raise ConfigError(f"the advice model holds {counted(advice_model.n_runs, 'run')}, "
                              f"the agent {self.n_runs}")
        if advice_model.advice_type != self.advice_type:
            raise ConfigError(f"the advice model keeps {advice_model.advice_type} advice, the "
                              f"agent takes {self.advice_type}")
        self.advice_model = advice_model
        if user is not None:
            if user.advice_type != self.advice_type:
                raise ConfigError(f"the user gives {user.advice_type} advice, the agent takes "
                                  f"{self.advice_type}")
            check_rules_user(advice_model, user)
        self.user = user
        self.ppr = PPR(ppr if ppr is not None else PPRConfig(), self.n_runs)
        self.log_interactions = bool(log_interactions)
        self._user_width = user.uniforms_per_step if user is not None else 0
        advised = user is not None or advice_model.persistent
        self._width = 2 + self.n_actions + (1 + self._user_width if advised else 0)
        self.streams = RunStreams(seed, self._width, runs=self.runs, block=256, purpose="agent")
        self.q_flat = np.full(self.n_runs * self.n_states * self.n_actions,
                              float(self.config.q_init))
        self._block_buffers: dict | None = None

    def close(self) -> None:
        """Close the batch of environments (:class:`agents.protocol.Agent`)."""
        self.env.close()

    @property
    def q(self) -> np.ndarray:
        """The ``(R, S, A)`` Q-tables (a view)."""
        return self.q_flat.reshape(self.n_runs, self.n_states, self.n_actions)

    def greedy_actions(self, raw: np.ndarray) -> np.ndarray:
        """The greedy action of each run for ``(R, d)`` raw states (first best; for evaluation)."""
        keys = self.discretizer(raw)
        return self.q[np.arange(self.n_runs), keys].argmax(axis=1)

    def greedy_evaluation(self, tables: Sequence[tuple[int, int, np.ndarray]]) -> dict:
        """Play one greedy episode per kept Q-table; returns the ``greedy_at``,
        ``greedy_steps`` and ``greedy_rewards`` fields of a :class:`TrainingResult`.

        ``tables`` holds ``(row, episodes, q)``: run row ``row``'s ``(S, A)`` Q-table after
        ``episodes`` training episodes. All the episodes are played at once, one environment
        each, from ``greedy_env(ids)`` with id ``run * 100_000 + k`` for the ``k``-th table of
        that run (so each evaluation of a run starts from its own seeded state, the same for
        the same seed). The action is the first best of ``q`` (no noise, no advice); an episode
        ends as the environment ends it (its episode limit included). Rows that kept fewer
        tables than others (step-budget training) hold -1 steps and nan rewards.
        """
        at = tuple(sorted({episodes for _, episodes, _ in tables}))
        steps = np.full((self.n_runs, len(at)), -1, dtype=np.int64)
        rewards = np.full((self.n_runs, len(at)), np.nan)
        if not tables:
            return {"greedy_at": at, "greedy_steps": steps, "greedy_rewards": rewards}
        column = {episodes: k for k, episodes in enumerate(at)}
        rows = np.array([row for row, _, _ in tables], dtype=np.int64)
        cols = np.array([column[episodes] for _, episodes, _ in tables], dtype=np.int64)
        q = np.stack([table for _, _, table in tables])  # (M, S, A)
        ids = [self.runs[row] * 100_000 + col for row, col in zip(rows, cols)]
        env = self.greedy_env(ids)
        try:
            M = len(tables)
            length = np.zeros(M, dtype=np.int64)
            total = np.zeros(M)
            running = np.ones(M, dtype=bool)
            everyone = np.arange(M)
            raw = env.reset()
            while running.any():
                action = q[everyone, self.discretizer(raw)].argmax(axis=1)
                raw, reward, terminated, truncated = env.step(action)
                length += running
                total += np.where(running, reward, 0.0)
                done = terminated | truncated
                running &= ~done
                if done.any():
                    raw = env.restart(done).copy()
                else:
                    raw = raw.copy()
        finally:
            env.close()
        steps[rows, cols] = length
        rewards[rows, cols] = total
        return {"greedy_at": at, "greedy_steps": steps, "greedy_rewards": rewards}

    def _blocks(self, advised: bool):
        """The next block of uniforms, turned into per-step arrays (step-major, contiguous):
        explore flags (for ``advised`` agents: the SOURCE_* code of the epsilon-greedy choice),
        what to add to Q before the argmax and, for ``advised`` agents, the PPR and user
        uniforms. The arrays are reused from block to block."""
        blk = self.streams.take_block()  # (R, T, width)
        R, T, _ = blk.shape
        A = self.n_actions
        out = self._block_buffers
        if out is None:
            out = self._block_buffers = {
                "explore": np.empty((T, R), dtype=bool),
                "random": np.empty((T, R), dtype=np.int64),
                "choice": np.empty((T, R, A)),
                "ppr": np.empty((T, R)),
                "user": np.empty((T, R, self._user_width)),
            }
        step_major = blk.transpose(1, 0, 2)  # (T, R, width), a view
        explore = out["explore"]
        np.less(step_major[:, :, 0], self.config.epsilon, out=explore)
        random_action = out["random"]
        np.multiply(step_major[:, :, 1], A, out=out["ppr"])  # scratch
        random_action[...] = out["ppr"]
        # per step and action, what is added to Q before the argmax: the tie-breaking noise,
        # plus EXPLORE_BONUS on the random action of an exploring step (so the argmax *is* the
        # epsilon-greedy choice)
        choice = out["choice"]
        np.multiply(step_major[:, :, 2:2 + A], self.config.tie_noise, out=choice)
        steps, rows = explore.nonzero()
        choice[steps, rows, random_action[steps, rows]] += EXPLORE_BONUS
        if not advised:
            return explore, choice, None, None
        source = out.setdefault("source", np.empty((T, R), dtype=np.int64))
        source.fill(SOURCE_POLICY)
        source[explore] = SOURCE_EXPLORE
        np.copyto(out["ppr"], step_major[:, :, 2 + A])
        np.copyto(out["user"], step_major[:, :, 3 + A:])
        return source, choice, out["ppr"], out["user"]

    # -- training ------------------------------------------------------------------------
    def train(self, episodes: int | None = None, *, steps: int | None = None,
              progress=False, greedy_every: int | None = None) -> TrainingResult:
        """Train every run for ``episodes`` episodes, or for a budget of ``steps`` agent steps
        per run (exactly one of the two); returns the per-episode results.

        With ``steps`` every run takes exactly that many steps (no run waits for another) and
        the episodes each run completed are recorded (``TrainingResult.episodes_done``).
        ``progress``: ``True`` shows a tqdm bar (episodes of the slowest run, or steps); a
        callable is called with each increment instead (:mod:`agents.progress`). A
        ``KeyboardInterrupt`` (or a subclass, e.g. a person quitting the trainer) raised while
        training leaves with the finished episodes' result as its ``result`` attribute (the
        columns past a run's last finished episode hold -1, nan for rewards).

        ``greedy_every=N``: after every ``N`` finished episodes of a run, its Q-table is kept,
        and once training ends each kept table plays one greedy episode (first best action, no
        advice, no exploration, no learning) in a separate environment whose starts come from
        the run's ``"greedy"`` streams (:meth:`greedy_evaluation`); the result's ``greedy_at``,
        ``greedy_steps`` and ``greedy_rewards`` hold them. Training itself is unchanged.
        """
        if (episodes is None) == (steps is None):
            raise ConfigError("train() needs exactly one of episodes= and steps=")
        if greedy_every is not None:
            positive_int("greedy_every", greedy_every)
            if self.greedy_env is None:
                raise ConfigError("greedy evaluation needs the agent's greedy_env (an "
                                  "environment factory; build_tabular_agent gives one)")
        budget = episodes if steps is None else steps
        label = "episodes" if steps is None else "steps"
        positive_int(label, budget)
        by_steps = steps is not None
        episodes = int(budget) if not by_steps else None
        step_budget = int(budget) if by_steps else None
        R, A, S = self.n_runs, self.n_actions, self.n_states
        cfg = self.config
        qf = self.q_flat
        disc = self.discretizer
        env = self.env
        model = self.advice_model
        user = self.user
        ppr = self.ppr
        persistent = model.persistent
        evaluative = self.advice_type == EVALUATIVE
        assisted = user is not None
        advised_agent = assisted or persistent
        informative_advice = advised_agent and not evaluative
        evaluative_user = evaluative and assisted
        uses_ppr_rates = ppr.config.per_entry
        encoder = self.encoder
        names = self.schema.actions
        rule_cover = getattr(model, "rule_covers", None)
        block = self.streams.block
        constant_reward = getattr(env, "constant_reward", None)

        # Q is one (R * S, A) array: the row of run r in state s is r * S + s (its "cell").
        # Per-step numpy calls cost more than their work at these sizes, so the loop binds what
        # it calls, keeps the constants as 0-d arrays (no scalar conversion per call) and
        # skips the work of events that did not happen on a step.
        q_rows = qf.reshape(R * S, A)
        take_rows = q_rows.take
        count = count_true
        where = select
        multiply = np.multiply
        rowbase = np.arange(R, dtype=np.int64) * S
        row_max = _row_max(A)
        gamma = np.array(cfg.gamma)
        alpha = np.array(cfg.alpha)
        alpha_rows = alpha  # alpha, or alpha * active once some runs have finished
        n_actions = np.array(A, dtype=np.int64)
        env_step = env.step
        # Episode ends are recorded as events (the rows that ended, the step count g, and the
        # running totals of interactions and reuses of those rows); the per-episode figures
        # are the differences of consecutive events of a run, assembled after training.
        ended_rows: list[np.ndarray] = []
        ended_at: list[int] = []
        ended_inter: list[np.ndarray] = []
        ended_reuse: list[np.ndarray] = []
        ended_cover: list[np.ndarray] = []
        ended_prob: list[np.ndarray] = []
        kept_tables: list[tuple[int, int, np.ndarray]] = []  # (row, episodes, Q) for greedy runs
        ended_return: list[np.ndarray] = []
        ep_start = np.zeros(R, dtype=np.int64)  # the step count g at which each episode began
        g = 0
        ep_return = np.zeros(R)
        ep_inter = np.zeros(R, dtype=np.int64)  # running totals over all episodes
        ep_reuse = np.zeros(R, dtype=np.int64)
        # steps on which the model held advice, and the summed probability of following it
        # (running totals; per-episode schedules add psi x covered steps at each episode end)
        ep_cover = np.zeros(R, dtype=np.int64)
        ep_prob = np.zeros(R)
        cover_mark = np.zeros(R, dtype=np.int64)
        tracking = (ep_cover, ep_prob) if persistent else None
        done_eps = np.zeros(R, dtype=np.int64)
        active = np.ones(R, dtype=bool)
        all_active = True
        log: list[dict] | None = [] if self.log_interactions else None
        # knowledge silences, the first per run and cell (``silenced`` marks the cells logged)
        silences: list[dict] | None = [] if log is not None and informative_advice else None
        silenced = np.zeros(R * S, dtype=bool) if silences is not None else None
        no_cover = np.zeros(R, dtype=bool)
        reuse_code = np.full(R, SOURCE_REUSE, dtype=np.int64)
        answer = None
        source = states = ep_steps = None

        def finish(partial: bool) -> TrainingResult:
            # the per-episode table from the recorded episode ends; ``partial``: the columns
            # past a run's last finished episode hold -1 (nan for rewards)
            width = int(done_eps.max(initial=0)) if partial else episodes
            recorded = np.minimum(done_eps, width)
            totals = {"interactions": ended_inter, "reuses": ended_reuse}
            if persistent:
                totals.update(covered=ended_cover, probability=ended_prob)
            out = _episode_table(R, width, ended_rows, ended_at, totals,
                                 ended_return if constant_reward is None else None,
                                 constant_reward)
            reuse_probability = None
            if persistent:
                with np.errstate(invalid="ignore", divide="ignore"):
                    reuse_probability = np.where(out["covered"] > 0,
                                                 out["probability"] / out["covered"], np.nan)
            if partial:
                missing = np.arange(width)[None, :] >= recorded[:, None]
                out["steps"][missing] = -1
                out["interactions"][missing] = -1
                out["reuses"][missing] = -1
                out["rewards"][missing] = np.nan
                if reuse_probability is not None:
                    reuse_probability[missing] = np.nan
            greedy = {}
            if greedy_every is not None and not partial:
                greedy = self.greedy_evaluation(kept_tables)
            return TrainingResult(self.runs, out["steps"], out["rewards"], out["interactions"],
                                  out["reuses"], self.q.copy(), log, episodes_done=recorded,
                                  info={"config": asdict(cfg), "ppr": asdict(ppr.config),
                                        "advice_type": self.advice_type, "seed": self.seed,
                                        "batch_steps": batch_steps + t},
                                  reuse_probability=reuse_probability,
                                  silence_log=silences, **greedy)

        raw = env.reset()
        key = disc(raw)
        cell = rowbase + key
        bar = progress_bar(progress, budget, label)
        shown = 0
        t = block
        batch_steps = -block  # the first refill below adds a whole block before any step
        try:
            while True:
                if t == block:
                    source_b, choice_b, ppr_b, user_b = self._blocks(advised_agent)
                    if assisted:
                        answer = user.for_block(user_b)
                    batch_steps += t
                    t = 0
                q = take_rows(cell, axis=0)
                q += choice_b[t]
                action = q.argmax(axis=1)
                if informative_advice:
                    states = States.from_raw(raw, encoder, key=key)
                    source = source_b[t]
                    if persistent:
                        stored = model.lookup(states)
                        covered = stored.entry >= ZERO
                        follow = ppr.reuse(stored.entry, ppr_b[t], found=covered)
                        ep_cover += covered
                        if uses_ppr_rates:
                            ep_prob += ppr.last_probability
                        if count(follow):
                            if not all_active:
                                follow &= active
                            action = where(follow, stored.value, action)
                            source = where(follow, reuse_code, source)
                            ep_reuse += follow
                    else:
                        covered = no_cover
                    if assisted:
                        ep_steps = g - ep_start
                        query = Query(states, action, source, covered, names, episode=done_eps,
                                      step=ep_steps,
                                      rule_covered=rule_cover(states) if rule_cover else None)
                        response = answer(query, t)
                        given = response.given if all_active else response.given & active
                        if count(given):
                            advised = response.action
                            if log is not None:
                                self._log(log, given, states, done_eps, ep_steps, action,
                                          advised, response.rules, names)
                            action = where(given, advised, action)
                            ep_inter += given
                            if persistent:
                                picked = given.nonzero()[0]
                                rules = ([response.rules.get(int(r)) for r in picked]
                                         if response.rules else None)
                                entries = model.record(picked, states, advised[picked],
                                                       rules=rules)
                                if uses_ppr_rates:
                                    ppr.advised(picked, entries)
                        if silences is not None and response.declined is not None:
                            self._log_silences(silences, silenced, response.declined, active,
                                               all_active, cell, states, done_eps, ep_steps,
                                               action, names)
                elif evaluative_user:
                    ep_steps = g - ep_start
                    states = States.from_raw(raw, encoder, key=key)
                    source = source_b[t]

                raw_next, reward, terminated, truncated = env_step(action)
                key_next = disc(raw_next)
                cell_next = rowbase + key_next

                if evaluative_user:
                    reward_now = self._evaluate(states, action, source, reward, ppr_b[t], answer,
                                                t, done_eps, ep_steps, names, log, active,
                                                all_active, ep_inter, ep_reuse, constant_reward,
                                                tracking)
                else:
                    reward_now = reward

                target = row_max(take_rows(cell_next, axis=0))
                multiply(target, gamma, out=target)
                ended = count(terminated)
                if ended:
                    target[terminated] = 0.0
                target += reward_now
                sa = multiply(cell, n_actions)
                sa += action
                q_sa = qf[sa]  # 1-D fancy indexing: faster than take in numpy 2
                target -= q_sa  # becomes the update in place: q_sa + alpha * (target - q_sa)
                multiply(target, alpha_rows, out=target)
                target += q_sa
                qf[sa] = target  # sa has one cell per run: no repeats
                g += 1
                if constant_reward is None:
                    ep_return += reward  # the environment's reward, not the shaped one
                if uses_ppr_rates:
                    ppr.end_step()
                t += 1

                if ended or count(truncated):
                    done = terminated | truncated
                    rows = done.nonzero()[0]
                    # finished runs (past their episodes) record nothing more
                    rr = rows if all_active else rows[done_eps[rows] < episodes]
                    ended_rows.append(rr)
                    ended_at.append(g)
                    if assisted:  # told before env.restart
                        lengths = g - ep_start[rr]
                        user.episodes_ended(EpisodeEnd(
                            rr, done_eps[rr], lengths, ep_return[rr] if constant_reward is None
                            else lengths * constant_reward))
                    ended_inter.append(ep_inter[rr])
                    ended_reuse.append(ep_reuse[rr])
                    if persistent:
                        if not uses_ppr_rates:  # psi was the same on every step of the episode
                            ep_prob[rows] += ppr.psi[rows] * (ep_cover[rows] - cover_mark[rows])
                            cover_mark[rows] = ep_cover[rows]
                        ended_cover.append(ep_cover[rr])
                        ended_prob.append(ep_prob[rr])
                    if constant_reward is None:
                        ended_return.append(ep_return[rr])
                        ep_return[rows] = 0.0
                    done_eps[rows] += 1
                    ep_start[rows] = g
                    if greedy_every is not None:
                        for row in rr[done_eps[rr] % greedy_every == 0]:
                            kept_tables.append((int(row), int(done_eps[row]),
                                                self.q[row].copy()))
                    ppr.end_episode(rr)
                    raw_next = env.restart(done)
                    key_next = disc(raw_next)  # every row: the same keys where nothing restarted
                    cell_next = rowbase + key_next
                    if not by_steps:
                        if count(done_eps >= episodes):
                            active = done_eps < episodes
                            all_active = False
                            alpha_rows = cfg.alpha * active
                            if int(done_eps.min()) >= episodes:
                                break
                        if bar is not None and int(done_eps.min()) > shown:
                            bar.update(int(done_eps.min()) - shown)
                            shown = int(done_eps.min())
                raw, key, cell = raw_next, key_next, cell_next
                if by_steps:
                    taken = batch_steps + t
                    if bar is not None and taken - shown >= 1000:
                        bar.update(taken - shown)
                        shown = taken
                    if taken >= step_budget:
                        break
            if bar is not None:
                reached = int(done_eps.min()) if not by_steps else batch_steps + t
                bar.update(max(0, min(reached, budget) - shown))
        except KeyboardInterrupt as stop:
            # a stop from outside (Ctrl-C, a person quitting the trainer) keeps what finished;
            # a signal that landed between two records of an episode end may leave them
            # unequal, and then there is no result rather than a second error
            try:
                stop.result = finish(partial=True)
            except Exception:
                stop.result = None
            raise
        finally:
            if bar is not None:
                bar.close()
        return finish(partial=by_steps)

    def _evaluate(self, states, action, source, reward, ppr_u, answer, t, done_eps, ep_steps,
                  names, log, active, all_active, ep_inter, ep_reuse, constant_reward,
                  tracking):
        """Evaluative advice on the action just taken: the user's judgement where given, else a
        stored judgement with PPR probability; returns the shaped reward."""
        model, ppr = self.advice_model, self.ppr
        if model.persistent:
            stored = model.lookup(states, action)
            covered = stored.entry >= 0
        else:
            stored, covered = None, np.zeros(self.n_runs, dtype=bool)
        query = Query(states, action, source, covered, names, episode=done_eps, step=ep_steps)
        response = answer(query, t)
        given = response.given if all_active else response.given & active
        bonus = None
        any_given = count_true(given)
        if any_given:
            bonus = np.where(given, response.evaluation, 0.0)
            ep_inter += given
            if log is not None:
                self._log(log, given, states, done_eps, ep_steps, action, response.evaluation,
                          {}, names, evaluative=True)
            if model.persistent:
                picked = given.nonzero()[0]
                entries = model.record(picked, states, response.evaluation[picked],
                                       actions=action[picked])
                if ppr.config.per_entry:
                    ppr.advised(picked, entries)
        if stored is not None:
            follow = ppr.reuse(stored.entry, ppr_u, found=covered)
            if tracking is not None:
                cover, prob = tracking
                cover += covered
                if ppr.config.per_entry:
                    prob += ppr.last_probability
            if any_given:
                follow = np.greater(follow, given)  # followed and not judged anew (bools)
            if not all_active:
                follow &= active
            if count_true(follow):
                bonus = np.where(follow, stored.value, 0.0 if bonus is None else bonus)
                ep_reuse += follow
        if bonus is None and constant_reward is not None and constant_reward != 0.0:
            return reward  # reward + 0.0 would be the same array of nonzero rewards
        return reward + self.config.evaluation_reward * (0.0 if bonus is None else bonus)

    def _log_silences(self, silences, silenced, declined, active, all_active, cell, states,
                      episode, step, intended, names) -> None:
        """Log the runs that ``declined`` in a cell not logged before for them (draws nothing)."""
        new = declined if all_active else declined & active
        if not count_true(new):
            return
        new = new & ~silenced[cell]
        for i in new.nonzero()[0]:
            i = int(i)
            silenced[cell[i]] = True
            silences.append({"run": self.runs[i], "episode": int(episode[i]),
                             "step": int(step[i]), "state": states.case(i),
                             "intended": names[int(intended[i])], "advice": None,
                             "kind": "declined"})

    def _log(self, log, given, states, episode, step, intended, advice, rules, names,
             evaluative: bool = False) -> None:
        for i in given.nonzero()[0]:
            i = int(i)
            record = {"run": self.runs[i], "episode": int(episode[i]), "step": int(step[i]),
                      "state": states.case(i), "intended": names[int(intended[i])]}
            if evaluative:
                record["advice"] = float(advice[i])
                record["source"] = "state"
            else:
                record["advice"] = names[int(advice[i])]
                rule = rules.get(i) if rules else None
                record["source"] = "rule" if rule is not None else "state"
                if rule is not None:
                    record["rule"] = {"name": rule.name, "condition": rule.condition,
                                      "action": rule.action, "from": rule.source}
            log.append(record)


def _episode_table(R: int, width: int, rows: list, at: list, totals: dict[str, list],
                   returns: list | None, constant_reward: float | None) -> dict:
    """The ``(R, width)`` per-episode tables from the episode-end events of :meth:`train`.

    Event ``k`` says that the runs ``rows[k]`` ended an episode when the step count was
    ``at[k]``, with the running totals ``totals[name][k]`` of those rows (interactions, reuses,
    ...) and, for varying rewards, the episodes' returns ``returns[k]``. A run's episodes are
    its events in order; an episode's length and counts are the differences of its event from
    the run's previous one. Returns ``steps``, ``rewards`` and one table per name of ``totals``
    (integer totals give int64 tables, others float).
    """
    steps = np.zeros((R, width), dtype=np.int64)
    rewards = np.zeros((R, width))
    tables = {name: np.zeros((R, width), dtype=np.int64 if events and events[0].dtype.kind in
                             "iu" else np.float64) for name, events in totals.items()}
    if rows:
        run = np.concatenate(rows)
        when = np.repeat(np.asarray(at, dtype=np.int64), [r.shape[0] for r in rows])
        order = np.argsort(run, kind="stable")  # by run, in time order within a run
        run = run[order]
        first = np.ones(run.shape[0], dtype=bool)
        first[1:] = run[1:] != run[:-1]
        starts = np.flatnonzero(first)
        episode = np.arange(run.shape[0]) - np.repeat(starts, np.diff(np.append(starts,
                                                                             run.shape[0])))
        keep = episode < width
        run_k, episode_k = run[keep], episode[keep]

        def per_episode(values):
            values = values[order]
            previous = np.empty_like(values)
            previous[0] = 0
            previous[1:] = values[:-1]
            previous[first] = 0
            return (values - previous)[keep]

        lengths = per_episode(when)
        steps[run_k, episode_k] = lengths
        for name, events in totals.items():
            tables[name][run_k, episode_k] = per_episode(np.concatenate(events))
        if returns is None:
            rewards[run_k, episode_k] = constant_reward * lengths
        else:
            rewards[run_k, episode_k] = np.concatenate(returns)[order][keep]
    return {"steps": steps, "rewards": rewards, **tables}


def _row_max(n_actions: int):
    """A function returning the maximum of each row of an ``(n, n_actions)`` array: a chain of
    ``np.maximum`` over the columns for few actions (much faster than ``max(axis=1)`` there)."""
    if n_actions > 8:
        return lambda q: q.max(axis=1)

    if n_actions == 1:
        return lambda q: q[:, 0].copy()
    maximum = np.maximum

    def row_max(q):
        best = maximum(q[:, 0], q[:, 1])
        for j in range(2, n_actions):
            maximum(best, q[:, j], out=best)
        return best

    return row_max


