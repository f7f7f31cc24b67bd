"""Saved agents: a trained agent's policy in a folder, and greedy rollouts of it to distil.

``rdr-advice train --save-agent DIR`` writes, besides the training's other outputs:

``agent.json``
    ``{"format": "rdr-advice-agent", "version": 1, "kind": "q-table" | "dqn", "env": ID,
    "agent": NAME, "spec": {...}, "seed": S, "runs": [...], "episodes": N, "config": {...}}``
    (``config``: the Q-learning or DQN parameters the agent was trained with);
``q.npz`` (``kind`` ``q-table``)
    the tabular agents' Q-tables: ``q`` ``(R, S, A)`` float64 and ``runs`` ``(R,)``, written
    with :func:`numpy.savez` and read with ``allow_pickle=False``; the states are the cells of
    the schema's :class:`~rdr_advice.advice.GridDiscretizer` of ``config["bins"]`` bins;
``run-R.pt`` (``kind`` ``dqn``, one per run)
    :meth:`agents.dqn.DQNAgent.save` checkpoints (``torch.save`` of state dicts), read with
    ``torch.load(..., weights_only=True)``: nothing but tensors and plain values is unpickled.
    The robot's DQN and the generic one (:mod:`agents.generic_dqn`).

For an env that publishes no schema (gymnasium's CartPole-v1, whose features a rule file
declares), ``agent.json`` also holds ``"features"``: the declaration of the features and
actions the agent was trained with, in the rule language (``features { ... } actions
{ ... }``), so the saved agent is played back on the same named features without the rule
file.

:func:`load_agent` reads a folder back (:class:`SavedAgent`); :func:`rollout` plays the saved
policy greedily (the first best action; no exploration, no advice, no learning) and returns the
visited states, the greedy action in each and, per state, the gap between the best and the
worst Q-value (VIPER's weight: where the choice matters most) as a :class:`Rollout` that
:func:`rdr_advice.induce.induce` learns rules from. Bad folders and files are
:class:`~rdr_advice.RuleError` at the file (``PATH: error: ...``, with line and column for bad
JSON).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rdr_advice.advice import StateEncoder, States
from rdr_advice.checks import is_int, positive_int
from rdr_advice.errors import ConfigError, RuleError
from rdr_advice.schema import FeatureSchema
from rdr_advice.store import atomic_write_bytes, atomic_write_text, read_text
from rdr_advice.wording import counted

__all__ = ["SAVE_FORMAT", "SAVE_VERSION", "SavedAgent", "Rollout", "save_q_tables",
           "save_description", "load_agent", "rollout", "dqn_checkpoint"]

SAVE_FORMAT = "rdr-advice-agent"
SAVE_VERSION = 1
KINDS = ("q-table", "dqn")


@dataclass(frozen=True)
class SavedAgent:
    """A saved agent (see the module docstring): its ``folder``, ``kind``, environment id
    ``env``, agent name ``agent``, training ``seed``, ``runs``, ``episodes`` and ``config``;
    for a Q-table agent ``q`` holds the ``(R, S, A)`` tables."""

    folder: str
    kind: str
    env: str
    agent: str
    seed: int
    runs: tuple[int, ...]
    episodes: int
    config: dict
    q: np.ndarray | None = None
    schema: FeatureSchema | None = None
    """The features it was trained on, where the env publishes none (``None``: the env's)."""

    def row(self, run: int | None) -> int:
        """The index of run ``run`` among the saved runs (``None``: the first)."""
        if run is None:
            return 0
        if run not in self.runs:
            raise ConfigError(f"run {run} was not saved in {self.folder} (runs: "
                              f"{', '.join(map(str, self.runs))})")
        return self.runs.index(run)


@dataclass(frozen=True)
class Rollout:
    """Greedy episodes of a saved policy: per visited state (every agent step, in order),
    ``rows`` (cases of ``schema``), ``actions`` (the greedy action's name) and ``gaps`` (best
    minus worst Q-value there); per episode ``steps`` and ``rewards``."""

    schema: FeatureSchema
    rows: tuple[dict, ...]
    actions: tuple[str, ...]
    gaps: np.ndarray
    steps: np.ndarray
    rewards: np.ndarray


def save_description(folder, *, kind: str, env: str, agent: str, spec: dict, seed: int,
                     runs, episodes: int, config: dict,
                     schema: FeatureSchema | None = None) -> Path:
    """Write ``agent.json`` into ``folder`` (atomically); returns its path. ``schema``: the
    features the agent was trained on where the env publishes none (see the module
    docstring)."""
    if kind not in KINDS:
        raise ConfigError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if schema is not None and not isinstance(schema, FeatureSchema):
        raise ConfigError(f"schema must be a FeatureSchema or None, got {type(schema).__name__}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    data = {"format": SAVE_FORMAT, "version": SAVE_VERSION, "kind": kind, "env": env,
            "agent": agent, "spec": spec, "seed": int(seed), "runs": [int(r) for r in runs],
            "episodes": int(episodes), "config": config}
    if schema is not None:
        data["features"] = schema.describe()
    path = folder / "agent.json"
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")
    return path


def save_q_tables(folder, q: np.ndarray, runs) -> Path:
    """Write the ``(R, S, A)`` Q-tables of runs ``runs`` to ``folder/q.npz`` (atomically)."""
    import io

    q = np.asarray(q, dtype=np.float64)
    runs = np.asarray(list(runs), dtype=np.int64)
    if q.ndim != 3 or q.shape[0] != runs.shape[0]:
        raise ConfigError(f"expected (R, S, A) Q-tables for {counted(runs.shape[0], 'run')}, got shape "
                          f"{q.shape}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    np.savez(buffer, q=q, runs=runs)
    path = folder / "q.npz"
    atomic_write_bytes(path, buffer.getvalue())
    return path


def dqn_checkpoint(folder, run: int) -> Path:
    """The path of run ``run``'s DQN checkpoint in ``folder``."""
    return Path(folder) / f"run-{int(run)}.pt"


def load_agent(folder) -> SavedAgent:
    """The agent saved in ``folder`` (see the module docstring)."""
    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        raise RuleError("no such folder (a folder written by train --save-agent)" if not
                        os.path.exists(folder) else "not a folder (a folder written by train "
                        "--save-agent)", path=folder)
    path = os.path.join(folder, "agent.json")
    if not os.path.isfile(path):
        raise RuleError("no agent.json here: not a folder written by train --save-agent",
                        path=folder)
    text = read_text(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise RuleError(f"not JSON: {err.msg}", path=path, line=err.lineno,
                        column=err.colno) from None
    if not isinstance(data, dict) or data.get("format") != SAVE_FORMAT:
        raise RuleError(f"not a saved agent (no \"format\": \"{SAVE_FORMAT}\")", path=path)
    if data.get("version") != SAVE_VERSION:
        raise RuleError(f"saved-agent version {data.get('version')!r}; this version reads "
                        f"{SAVE_VERSION}", path=path)
    for key, kind, what in (("kind", str, "a string"), ("env", str, "a string"),
                            ("agent", str, "a string"), ("seed", int, "an int"),
                            ("runs", list, "a list"), ("episodes", int, "an int"),
                            ("config", dict, "an object")):
        if not isinstance(data.get(key), kind) or isinstance(data.get(key), bool):
            raise RuleError(f"{key!r} must be {what}, got {data.get(key)!r}", path=path)
    if data["kind"] not in KINDS:
        raise RuleError(f"unknown kind {data['kind']!r} (kinds: {', '.join(KINDS)})", path=path)
    runs = data["runs"]
    if not runs or not all(is_int(r) and r >= 0 for r in runs):
        raise RuleError(f"'runs' must list run ids, got {runs!r}", path=path)
    q = None
    if data["kind"] == "q-table":
        q = _load_q(os.path.join(folder, "q.npz"), len(runs))
    else:
        for run in runs:
            if not dqn_checkpoint(folder, run).is_file():
                raise RuleError(f"run {run}'s checkpoint is missing", path=str(
                    dqn_checkpoint(folder, run)))
    return SavedAgent(folder, data["kind"], data["env"], data["agent"], int(data["seed"]),
                      tuple(int(r) for r in runs), int(data["episodes"]), data["config"], q,
                      _saved_schema(data.get("features"), path))


def _saved_schema(text, path: str) -> FeatureSchema | None:
    """The ``"features"`` declaration of ``agent.json`` as a schema (``None`` when absent)."""
    if text is None:
        return None
    if not isinstance(text, str):
        raise RuleError(f"'features' must be a string (a features and actions declaration), "
                        f"got {text!r}", path=path)
    import rdr_advice

    try:
        return rdr_advice.loads(text).schema
    except RuleError as err:
        raise RuleError(f"'features' is not a features and actions declaration: "
                        f"{err.message}", path=path) from None


def _load_q(path: str, n_runs: int) -> np.ndarray:
    if not os.path.isfile(path):
        raise RuleError("no such file (the Q-tables of a q-table agent)", path=path)
    try:
        with np.load(path, allow_pickle=False) as data:
            q = np.asarray(data["q"], dtype=np.float64)
    except (ValueError, KeyError, OSError, zipfile.BadZipFile, EOFError):
        # numpy's own texts name pickles and `allow_pickle`: advice we never want to give
        raise RuleError("not the Q-tables of a saved agent (not an .npz archive holding a "
                        "numeric array 'q')", path=path) from None
    if q.ndim != 3 or q.shape[0] != n_runs or not np.isfinite(q).all():
        raise RuleError(f"expected finite (R, S, A) Q-tables for {counted(n_runs, 'run')}, got shape "
                        f"{q.shape}", path=path)
    return q


def rollout(saved: SavedAgent, *, episodes: int, seed: int, run: int | None = None) -> Rollout:
    """Play ``episodes`` greedy episodes of the saved policy of ``run`` (default: the first
    saved run); the environments' starts come from ``seed``'s ``"greedy"`` streams (episode
    ``k`` of run ``r`` is environment id ``r * 100_000 + k``, as in greedy evaluation)."""
    positive_int("episodes", episodes)
    if not is_int(seed) or seed < 0:
        raise ConfigError(f"seed must be a non-negative int, got {seed!r}")
    row = saved.row(run)
    if saved.kind == "q-table":
        return _rollout_q(saved, row, episodes, int(seed))
    return _rollout_dqn(saved, row, episodes, int(seed))


def _rollout_q(saved: SavedAgent, row: int, episodes: int, seed: int) -> Rollout:
    from .batch_env import make_batch_env

    bins = saved.config.get("bins")
    if not is_int(bins) or bins < 1:
        raise RuleError(f"the saved config's bins must be a positive int, got {bins!r}",
                        path=os.path.join(saved.folder, "agent.json"))
    limit = saved.config.get("max_episode_steps")
    ids = [saved.runs[row] * 100_000 + k for k in range(episodes)]
    env = make_batch_env(saved.env, ids, seed, max_episode_steps=limit, purpose="greedy",
                         schema=saved.schema)
    try:
        schema = env.schema
        encoder = StateEncoder(schema)
        discretizer = encoder.discretizer(int(bins))
        q = saved.q[row]
        if q.shape != (discretizer.n_states, len(schema.actions)):
            raise RuleError(f"the Q-table has shape {q.shape}; {saved.env} with {bins} bins "
                            f"needs {(discretizer.n_states, len(schema.actions))}",
                            path=os.path.join(saved.folder, "q.npz"))
        raws, picks, gaps = [], [], []
        length = np.zeros(episodes, dtype=np.int64)
        total = np.zeros(episodes)
        running = np.ones(episodes, dtype=bool)
        raw = env.reset().copy()
        while running.any():
            values = q[discretizer(raw)]
            action = values.argmax(axis=1)
            live = np.flatnonzero(running)
            raws.append(raw[live].copy())
            picks.append(action[live])
            gaps.append((values.max(axis=1) - values.min(axis=1))[live])
            raw, reward, terminated, truncated = env.step(action)
            length += running
            total += np.where(running, reward, 0.0)
            done = terminated | truncated
            running &= ~done
            raw = (env.restart(done) if done.any() else raw).copy()
        states = States.from_raw(np.concatenate(raws), encoder)
        actions = np.concatenate(picks)
        rows = tuple(states.case(i) for i in range(states.n))
        return Rollout(schema, rows, tuple(schema.actions[a] for a in actions),
                       np.concatenate(gaps), length, total)
    finally:
        env.close()


def _dqn_agent(saved: SavedAgent, dqn, run: int):
    """The unassisted DQN that plays a saved run: the robot's on a robot world, else the
    generic DQN (:mod:`agents.generic_dqn`) on the env named by its profile's features."""
    from rdr_advice.agent_names import AgentSpec
    from rdr_advice.profiles import profile_for

    if profile_for(saved.env).learner == "robot-dqn":
        from .dqn import RobotConfig, build_robot_agent, make_robot_env

        config = RobotConfig(dqn=dqn)
        return build_robot_agent("dqn", seed=saved.seed, run=run, config=config,
                                 env=make_robot_env(config))
    from .generic_dqn import build_dqn_run, env_schema

    try:
        schema = saved.schema if saved.schema is not None else env_schema(
            saved.env, named=True, kind="distil")
    except ConfigError as err:
        raise RuleError(f"cannot play the saved DQN: {err}",
                        path=os.path.join(saved.folder, "agent.json")) from None
    return build_dqn_run(saved.env, AgentSpec("uql"), seed=saved.seed, run=run, config=dqn,
                         schema=schema)


def _rollout_dqn(saved: SavedAgent, row: int, episodes: int, seed: int) -> Rollout:
    from rdr_advice.wrappers import schema_of

    from .dqn import DQNConfig
    from .streams import run_int_seed

    try:
        dqn = DQNConfig(**saved.config)
    except (TypeError, ConfigError) as err:
        raise RuleError(f"the saved DQN config is not one of this version ({err})",
                        path=os.path.join(saved.folder, "agent.json")) from None
    run = saved.runs[row]
    agent = _dqn_agent(saved, dqn, run)
    env = agent.env
    try:
        agent.load(dqn_checkpoint(saved.folder, run))
        schema = schema_of(env)
        if schema is None:
            raise RuleError(f"{saved.env}'s observations have no named features to learn rules "
                            "of", path=os.path.join(saved.folder, "agent.json"))
        rows, picks, gaps = [], [], []
        steps, rewards = [], []
        for k in range(episodes):
            obs, info = env.reset(seed=run_int_seed(seed, run * 100_000 + k, "greedy"))
            length, total = int(info.get("world_steps", 0)), 0.0
            while True:
                values = agent.q_values(obs[None])[0]
                action = int(values.argmax())
                rows.append(schema.check({k2: _plain(v) for k2, v in info["features"].items()},
                                         strict_range=False))
                picks.append(action)
                gaps.append(float(values.max() - values.min()))
                obs, reward, terminated, truncated, info = env.step(action)
                length += int(info.get("world_steps", 1))
                total += float(reward)
                if terminated or truncated:
                    break
            steps.append(length)
            rewards.append(total)
        return Rollout(schema, tuple(rows), tuple(schema.actions[a] for a in picks),
                       np.asarray(gaps), np.asarray(steps, dtype=np.int64), np.asarray(rewards))
    finally:
        agent.close()


def _plain(value):
    """A feature value of ``info["features"]`` as a Python scalar."""
    value = np.asarray(value).reshape(-1)[0] if np.ndim(value) else value
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.generic):
        return value.item()
    return value
