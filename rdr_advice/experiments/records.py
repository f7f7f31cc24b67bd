"""The result of one run of one agent, and its file.

A :class:`RunRecord` holds the per-episode steps, reward and interactions of one run. Each
finished run is written as JSON to ``DIR/runs/KEY/run-NNNN.json`` atomically, so an interrupted
experiment keeps every run that finished, and a resumed one skips them. Files are read back
with ``json`` only (never unpickled) and validated, against the place too: ``run-0003.json``
under ``runs/pi-r`` must hold run 3 of ``pi-r``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, PathError
from ..store import atomic_write_text

__all__ = ["RunRecord", "run_path", "load_run", "save_run"]


@dataclass(frozen=True)
class RunRecord:
    """One run: ``steps[e]``, ``reward[e]`` and ``interactions[e]`` for each episode ``e``.

    Optional (empty for agents or files without them): ``reuses[e]``, the steps of episode
    ``e`` that followed stored advice; ``reuse_probability[e]``, the mean probability that PPR
    followed the stored advice over the episode's steps where the model held some (``nan``,
    written ``null``, where it held none); ``greedy_at[k]``, the number of training episodes
    after which the ``k``-th greedy evaluation episode ran, with its ``greedy_steps[k]`` and
    ``greedy_reward[k]``.
    """

    key: str
    run: int
    seed: int
    steps: tuple[int, ...]
    reward: tuple[float, ...]
    interactions: tuple[int, ...]
    reuses: tuple[int, ...] = ()
    reuse_probability: tuple[float, ...] = ()
    greedy_at: tuple[int, ...] = ()
    greedy_steps: tuple[int, ...] = ()
    greedy_reward: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.steps)
        if len(self.reward) != n or len(self.interactions) != n:
            raise ConfigError(f"run {self.run} of {self.key!r}: per-episode lists differ in length")
        for name in ("reuses", "reuse_probability"):
            if len(getattr(self, name)) not in (0, n):
                raise ConfigError(f"run {self.run} of {self.key!r}: {name} has "
                                  f"{len(getattr(self, name))} values for {n} episodes")
        g = len(self.greedy_at)
        if len(self.greedy_steps) != g or len(self.greedy_reward) != g:
            raise ConfigError(f"run {self.run} of {self.key!r}: greedy lists differ in length")

    @classmethod
    def from_arrays(cls, key: str, run: int, seed: int, steps, reward, interactions, *,
                    reuses=(), reuse_probability=(), greedy_at=(), greedy_steps=(),
                    greedy_reward=()) -> "RunRecord":
        return cls(key, int(run), int(seed), tuple(int(s) for s in np.asarray(steps)),
                   tuple(float(r) for r in np.asarray(reward)),
                   tuple(int(i) for i in np.asarray(interactions)),
                   tuple(int(i) for i in np.asarray(reuses)),
                   tuple(float(p) for p in np.asarray(reuse_probability)),
                   tuple(int(e) for e in greedy_at),
                   tuple(int(s) for s in np.asarray(greedy_steps)),
                   tuple(float(r) for r in np.asarray(greedy_reward)))

    @classmethod
    def from_result(cls, key: str, seed: int, result, row: int) -> "RunRecord":
        """Row ``row`` of an agent's training result (``agents``' ``TrainingResult``: its
        per-episode arrays and the optional reuse and greedy fields)."""
        probability = getattr(result, "reuse_probability", None)
        greedy_steps = getattr(result, "greedy_steps", None)
        greedy_rewards = getattr(result, "greedy_rewards", None)
        return cls.from_arrays(
            key, result.runs[row], seed, result.steps[row], result.rewards[row],
            result.interactions[row],
            reuses=result.reuses[row] if getattr(result, "reuses", None) is not None else (),
            reuse_probability=probability[row] if probability is not None else (),
            greedy_at=tuple(getattr(result, "greedy_at", ())),
            greedy_steps=greedy_steps[row] if greedy_steps is not None else (),
            greedy_reward=greedy_rewards[row] if greedy_rewards is not None else ())

    @property
    def episodes(self) -> int:
        return len(self.steps)

    def to_json(self) -> str:
        data = {"key": self.key, "run": self.run, "seed": self.seed,
                "steps": list(self.steps), "reward": list(self.reward),
                "interactions": list(self.interactions)}
        if self.reuses:
            data["reuses"] = list(self.reuses)
        if self.reuse_probability:
            data["reuse_probability"] = [None if math.isnan(p) else p
                                         for p in self.reuse_probability]
        if self.greedy_at:
            data.update(greedy_at=list(self.greedy_at), greedy_steps=list(self.greedy_steps),
                        greedy_reward=list(self.greedy_reward))
        return json.dumps(data, separators=(",", ":"), allow_nan=False)


def run_path(out_dir: Path, key: str, run: int) -> Path:
    return Path(out_dir) / "runs" / key / f"run-{run:04d}.json"


def save_run(out_dir: Path, record: RunRecord) -> Path:
    path = run_path(out_dir, record.key, record.run)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, record.to_json())
    return path


def load_run(path: Path, *, key: str | None = None, run: int | None = None) -> RunRecord:
    """Read a run file; a damaged or foreign file raises :class:`PathError` naming it.

    With ``key`` and ``run`` (what the file's place, ``runs/KEY/run-NNNN.json``, promises), a
    record of another agent or run is refused too: the runner never writes one (a copied or
    renamed file), and taking it would count one run twice and another not at all. Remove the
    file to have that run trained again."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        record = RunRecord(str(data["key"]), int(data["run"]), int(data["seed"]),
                           tuple(int(s) for s in data["steps"]),
                           tuple(float(r) for r in data["reward"]),
                           tuple(int(i) for i in data["interactions"]),
                           tuple(int(i) for i in data.get("reuses", ())),
                           tuple(math.nan if p is None else float(p)
                                 for p in data.get("reuse_probability", ())),
                           tuple(int(e) for e in data.get("greedy_at", ())),
                           tuple(int(s) for s in data.get("greedy_steps", ())),
                           tuple(float(r) for r in data.get("greedy_reward", ())))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
        raise PathError(path, f"not a run record ({err})") from None
    if any(not math.isfinite(r) for r in record.reward + record.greedy_reward):
        raise PathError(path, "a reward holds a non-finite value")
    for name, expected in (("key", key), ("run", run)):
        if expected is not None and getattr(record, name) != expected:
            raise PathError(path, f"holds {name} {getattr(record, name)!r} where its place "
                            f"promises {expected!r} (a copied or renamed run file?); remove it "
                            "to train that run again")
    return record
