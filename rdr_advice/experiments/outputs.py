"""What an experiment writes: ``summary.json``, one CSV per agent, PNG plots and ``report.md``.

``summary.json``::

    {"experiment", "env", "runs", "episodes", "seed",
     "final_episodes": how many last episodes make the final performance (10%, at least 1),
     "config": the experiment's configuration (the ``setup`` given to write_outputs),
     "grid": the grid file's parsed form (only for a user's grid: grid.py),
     "claims": [{"claim", "paper", "ours", "verdict"}, ...]   (see claims.py; [] for a grid),
     "sensitivity": {READING: {"label", "claims": [...]}}   (only for an experiment with
        sensitivity readings whose KEY@READING agents were run: the same claims judged with
        them in place of KEY; claims.sensitivity_claims),
     "agents": {KEY: {
        "runs", "episodes",
        "steps_per_episode": [mean over runs, per episode], "reward_per_episode": [...],
        "steps_per_episode_std": [...], "reward_per_episode_std": [...],
        "interactions_per_episode": [...],
        "interactions": mean per run, "steps": mean total steps per run,
        "interaction_rate": interactions / steps (ratio of the means),
        -- each of the following is {"mean": x, "ci95": [lo, hi]} over runs --
        "final_steps", "final_reward": each run's mean per episode over its last
            final_episodes episodes,
        "run_steps", "run_reward": each run's mean PER EPISODE over the whole run (not its
            total),
        "total_steps", "total_interactions": each run's totals,
        "run_interaction_rate": each run's interactions / its steps,
        "converged_episode": statistics.convergence_episodes of each run's reward,
        -- and --
        "longest_episode": the most steps of any episode of any run,
        "peak_mean_steps": the highest value of steps_per_episode (the mean curve's peak),
        -- only for experiments with a success_steps limit (an episode that ends before it
           reached the goal) --
        "success_per_episode": [share of runs whose episode succeeded],
        "success_rate", "final_success_rate": {"mean", "ci95"} of each run's share of
            successful episodes, over the whole run and over its final episodes,
        -- only for experiments with an episode_limit (the car's 3,000 steps) --
        "limit_episodes": {"mean", "ci95"} of each run's episodes that reach the limit,
        "runs_reaching_limit": runs with one, "ended_runs": runs with an episode ending
            before the limit,
        "ended_reward", "ended_steps": {"mean", "ci95"} of each run's mean per episode over
            its episodes that end before the limit (runs without one left out; absent when
            no run has one),
        -- only when some agent has greedy evaluations --
        "greedy_at": [episodes trained before each evaluation],
        "greedy_steps", "greedy_reward": [mean over runs per evaluation point],
        -- only when some agent records reuse --
        "reuse_share_per_episode": [mean over runs of reuses / steps; null: no run recorded it],
        "reuse_probability_per_episode": [mean over the runs with a value; null: none has one]
     }}}

``KEY.csv``: one row per run and episode, ``run,seed,episode,steps,reward,interactions,reuses,
reuse_probability,greedy_steps,greedy_reward`` (the reuse columns empty for agents that keep no
advice; the greedy columns filled on the row of the episode after which a greedy episode ran).

Intervals are Student's t intervals over runs (:mod:`rdr_advice.experiments.statistics`);
with one run an interval is ``[mean, mean]``, and the report labels it "1 run: no interval".
Everything is computed from the saved run records in run order, with no random draw, so the
same records give the same bytes, however the runs were scheduled.

The plots draw each agent's mean over runs with its 95% interval as a band and name the number
of runs in every caption: ``steps_per_episode.png``, ``reward_per_episode.png``,
``interactions.png``, ``success.png`` (interactions against success rate, for experiments
with a ``success_steps`` limit) and, when recorded, ``greedy.png`` (greedy evaluations) and
``reuse.png`` (reuse of stored advice).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..extras import require
from ..store import atomic_write_bytes, atomic_write_text
from .claims import evaluate_claims, sensitivity_claims
from .records import RunRecord
from .report import agent_legend, describe_agent, render_report
from .spec import Experiment
from .statistics import (convergence_episodes, final_means, final_window, interval_band,
                         mean_interval, run_means)

__all__ = ["summarise", "write_outputs", "moving_average", "smoothing_window", "describe_agent",
           "agent_legend", "PLOTS"]

#: every plot file :func:`write_outputs` may draw
PLOTS = ("steps_per_episode.png", "reward_per_episode.png", "interactions.png", "success.png",
         "greedy.png", "reuse.png")

_REUSE = ("reuses", "reuse_probability")


def _round(values: np.ndarray) -> list[float]:
    return [round(float(v), 6) for v in values]


def _round_or_null(values: np.ndarray) -> list[float | None]:
    return [None if math.isnan(v) else round(float(v), 6) for v in values]


def _field(record, name: str) -> tuple:
    """An optional per-run field (empty for records written before it existed)."""
    value = getattr(record, name, ())
    return () if value is None else tuple(value)


def _has_any(records: Mapping[str, Sequence[RunRecord]], names: Sequence[str]) -> bool:
    return any(_field(r, n) for recs in records.values() for r in recs for n in names)


def _matrix(key: str, recs: Sequence[RunRecord], name: str) -> np.ndarray:
    rows = [getattr(r, name) for r in recs]
    if len({len(row) for row in rows}) != 1:
        raise ConfigError(f"agent {key!r}: its runs have different numbers of episodes "
                          f"({sorted({len(row) for row in rows})}); summarise runs of one length")
    return np.array(rows, dtype=float)


def _greedy(key: str, recs: Sequence[RunRecord]) -> tuple[tuple[int, ...], np.ndarray, np.ndarray]:
    """The evaluation points of the runs that have greedy evaluations and their (runs, points)
    steps and reward (empty when no run has any)."""
    with_data = [r for r in recs if _field(r, "greedy_at")]
    if not with_data:
        return (), np.zeros((0, 0)), np.zeros((0, 0))
    points = _field(with_data[0], "greedy_at")
    for r in with_data:
        if _field(r, "greedy_at") != points:
            raise ConfigError(f"agent {key!r}: run {r.run} evaluated greedily after episodes "
                              f"{list(_field(r, 'greedy_at'))}, run {with_data[0].run} after "
                              f"{list(points)}; the runs of one agent must share their points")
        if len(_field(r, "greedy_steps")) != len(points) or \
                len(_field(r, "greedy_reward")) != len(points):
            raise ConfigError(f"agent {key!r}: run {r.run} has greedy lists of different lengths")
    steps = np.array([_field(r, "greedy_steps") for r in with_data], dtype=float)
    reward = np.array([_field(r, "greedy_reward") for r in with_data], dtype=float)
    return points, steps, reward


def _reuse(key: str, recs: Sequence[RunRecord], episodes: int) -> tuple[np.ndarray, np.ndarray]:
    """(runs, episodes) reuse shares and reuse probabilities, NaN where a run has no value."""
    share = np.full((len(recs), episodes), np.nan)
    probability = np.full((len(recs), episodes), np.nan)
    for i, r in enumerate(recs):
        for name, target in (("reuses", share), ("reuse_probability", probability)):
            values = _field(r, name)
            if not values:
                continue
            if len(values) != episodes:
                raise ConfigError(f"agent {key!r}: run {r.run} has {len(values)} {name} values "
                                  f"for {episodes} episodes")
            row = np.array([np.nan if v is None else v for v in values], dtype=float)
            if name == "reuses":
                steps = np.asarray(r.steps, dtype=float)
                row = np.divide(row, steps, out=np.zeros(episodes), where=steps > 0)
            target[i] = row
    return share, probability


def _nan_mean(matrix: np.ndarray) -> np.ndarray:
    present = ~np.isnan(matrix)
    n = present.sum(axis=0)
    total = np.where(present, matrix, 0.0).sum(axis=0)
    return np.divide(total, n, out=np.full(matrix.shape[1], np.nan), where=n > 0)


def _agent_summary(key: str, recs: Sequence[RunRecord], episodes: int, greedy: bool,
                   reuse: bool, success_steps: int | None = None,
                   episode_limit: int | None = None) -> dict:
    if not recs:
        raise ConfigError(f"agent {key!r}: no run records to summarise")
    steps = _matrix(key, recs, "steps")
    reward = _matrix(key, recs, "reward")
    inter = _matrix(key, recs, "interactions")
    run_total_steps = steps.sum(axis=1)
    run_total_inter = inter.sum(axis=1)
    total_steps = run_total_steps.mean()
    total_inter = run_total_inter.mean()
    rates = np.divide(run_total_inter, run_total_steps, out=np.zeros(len(recs)),
                      where=run_total_steps > 0)
    agent = {
        "runs": len(recs),
        "episodes": episodes,
        "steps_per_episode": _round(steps.mean(axis=0)),
        "reward_per_episode": _round(reward.mean(axis=0)),
        "steps_per_episode_std": _round(steps.std(axis=0)),
        "reward_per_episode_std": _round(reward.std(axis=0)),
        "interactions_per_episode": _round(inter.mean(axis=0)),
        "interactions": round(float(total_inter), 6),
        "steps": round(float(total_steps), 6),
        "interaction_rate": round(float(total_inter / total_steps), 9) if total_steps else 0.0,
        "final_steps": mean_interval(final_means(steps), what=key).to_json(),
        "final_reward": mean_interval(final_means(reward), what=key).to_json(),
        "run_steps": mean_interval(run_means(steps), what=key).to_json(),
        "run_reward": mean_interval(run_means(reward), what=key).to_json(),
        "total_steps": mean_interval(run_total_steps, what=key).to_json(),
        "total_interactions": mean_interval(run_total_inter, what=key).to_json(),
        "run_interaction_rate": mean_interval(rates, what=key).to_json(digits=9),
        "converged_episode": mean_interval(convergence_episodes(reward), what=key).to_json(),
        "longest_episode": int(steps.max()),
        "peak_mean_steps": round(float(steps.mean(axis=0).max()), 6),
    }
    if success_steps is not None:
        succeeded = (steps < success_steps).astype(np.float64)
        agent["success_per_episode"] = _round(succeeded.mean(axis=0))
        agent["success_rate"] = mean_interval(run_means(succeeded), what=key).to_json()
        agent["final_success_rate"] = mean_interval(final_means(succeeded), what=key).to_json()
    if episode_limit is not None:
        agent.update(_limit_split(key, steps, reward, episode_limit))
    if greedy:
        points, g_steps, g_reward = _greedy(key, recs)
        agent["greedy_at"] = list(points)
        agent["greedy_steps"] = _round(g_steps.mean(axis=0)) if points else []
        agent["greedy_reward"] = _round(g_reward.mean(axis=0)) if points else []
    if reuse:
        share, probability = _reuse(key, recs, steps.shape[1])
        agent["reuse_share_per_episode"] = _round_or_null(_nan_mean(share))
        agent["reuse_probability_per_episode"] = _round_or_null(_nan_mean(probability))
    return agent


def _limit_split(key: str, steps: np.ndarray, reward: np.ndarray, limit: int) -> dict:
    """The episodes that reach the step ``limit`` apart from those that end before it: how
    many reach it (per run, and the runs with any), and each run's mean reward and steps per
    episode over the episodes that end before it (runs without one left out; where no run has
    one, as in a world where only the limit ends an episode, ``ended_runs`` is 0 and the two
    means are absent)."""
    cut = steps >= limit
    ended = ~cut
    kept = ended.any(axis=1)
    split = {"limit_episodes": mean_interval(cut.sum(axis=1), what=key).to_json(),
             "runs_reaching_limit": int(cut.any(axis=1).sum()),
             "ended_runs": int(kept.sum())}
    if kept.any():
        counts = ended.sum(axis=1)[kept]
        split["ended_reward"] = mean_interval(
            np.where(ended, reward, 0.0).sum(axis=1)[kept] / counts, what=key).to_json()
        split["ended_steps"] = mean_interval(
            np.where(ended, steps, 0).sum(axis=1)[kept] / counts, what=key).to_json()
    return split


def _config(exp: Experiment, setup: dict | None) -> dict:
    if setup is None:
        return {"name": exp.name, "env": exp.env, "note": exp.note}
    if not isinstance(setup, Mapping):
        raise ConfigError(f"setup must be a dict describing the configuration, got "
                          f"{type(setup).__name__}")
    try:
        return json.loads(json.dumps(setup, allow_nan=False))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"setup must be JSON-able (strings, numbers, lists, dicts; no NaN): "
                          f"{err}") from None


def summarise(exp: Experiment, records: Mapping[str, Sequence[RunRecord]], *, runs: int,
              episodes: int, seed: int, setup: dict | None = None) -> dict:
    """The ``summary.json`` object (see the module docstring), claims included.

    ``records`` maps each agent key to its runs in run order; ``setup`` is the JSON-able
    description of the configuration written under ``"config"`` (without it: the experiment's
    name, environment and note). :class:`ConfigError` for runs of different lengths, an agent
    without runs, greedy points that differ between the runs of an agent, or a setup that is
    not JSON-able.
    """
    greedy = _has_any(records, ("greedy_at",))
    reuse = _has_any(records, _REUSE)
    success_steps = exp.success_steps
    agents = {key: _agent_summary(key, recs, episodes, greedy, reuse, success_steps,
                                  exp.episode_limit)
              for key, recs in records.items()}
    env = setup.get("env", exp.env) if isinstance(setup, Mapping) else exp.env
    summary = {"experiment": exp.name, "env": env, "runs": runs, "episodes": episodes,
               "seed": seed, "final_episodes": final_window(episodes),
               "config": _config(exp, setup)}
    if exp.grid is not None:  # a user's grid: the paper's claims are not about it
        summary["grid"] = json.loads(json.dumps(exp.grid))
        claims = []
    else:
        # the configuration's own verdicts judge its own agents, not the readings' stand-ins
        own = {k: v for k, v in agents.items()
               if not any(k.endswith(f"@{name}") for name in exp.sensitivity)}
        claims = evaluate_claims({"experiment": exp.name, "agents": own})
        readings = {name: sensitivity_claims({"experiment": exp.name, "agents": agents}, name)
                    for name in exp.sensitivity}
        readings = {name: found for name, found in readings.items() if found}
        if readings:
            summary["sensitivity"] = {
                name: {"label": exp.sensitivity[name], "claims": [c.to_json() for c in found]}
                for name, found in readings.items()}
    summary["claims"] = [c.to_json() for c in claims]
    summary["agents"] = agents
    return summary


def _csv(recs: Sequence[RunRecord]) -> str:
    """One row per run and episode: ``run,seed,episode,steps,reward,interactions,reuses,
    reuse_probability,greedy_steps,greedy_reward``. The last four are empty where the run has
    no such record; the greedy columns hold the greedy episode played after that episode (the
    ``greedy_at``-th training episode ends on row ``greedy_at - 1``)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["run", "seed", "episode", "steps", "reward", "interactions", "reuses",
                     "reuse_probability", "greedy_steps", "greedy_reward"])
    for r in recs:
        all_reuses = _field(r, "reuses")
        probabilities = _field(r, "reuse_probability")
        greedy = {at - 1: k for k, at in enumerate(_field(r, "greedy_at"))}
        for e in range(len(r.steps)):
            reuses = all_reuses[e] if e < len(all_reuses) else ""
            prob = probabilities[e] if e < len(probabilities) else math.nan
            k = greedy.get(e)
            writer.writerow([r.run, r.seed, e, r.steps[e], f"{r.reward[e]:.6g}", r.interactions[e],
                             reuses, "" if math.isnan(prob) else f"{prob:.6g}",
                             "" if k is None else r.greedy_steps[k],
                             "" if k is None else f"{r.greedy_reward[k]:.6g}"])
    return buffer.getvalue()


# ---------------------------------------------------------------------------------- plots


def _runs_phrase(summary: dict) -> str:
    """"N runs" (or "N-M runs" where agents differ), saying when there is no interval."""
    counts = sorted({a["runs"] for a in summary["agents"].values()}) or [summary["runs"]]
    text = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    text += " run" if counts == [1] else " runs"
    if counts[0] == 1:
        text += " (no interval, no band)" if counts == [1] else \
            " (agents with 1 run: no band)"
    return text


def _moving_rows(matrix: np.ndarray, window: int) -> np.ndarray:
    sums = np.cumsum(np.pad(matrix, ((0, 0), (1, 0))), axis=1)
    return (sums[:, window:] - sums[:, :-window]) / window


def _grid(plt, n: int):
    cols = min(2, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 3.6 * rows), squeeze=False)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat)[:n]


def _band(ax, x, mean, lo, hi, label, style, faint=None, clip=None) -> None:
    if clip is not None:  # a t interval may leave the metric's range; the plot does not
        lo, hi = np.clip(lo, *clip), np.clip(hi, *clip)
    if faint is not None:  # the unsmoothed means, faintly, behind
        fx, fy = faint
        line, = ax.plot(fx, fy, linewidth=0.5, alpha=0.35, **style)
        style = {**style, "color": line.get_color()}
    line, = ax.plot(x, mean, label=label, linewidth=1.4, **style)
    ax.fill_between(x, lo, hi, alpha=0.18, color=line.get_color(), linewidth=0)


def _caption(fig, text: str, fontsize: int = 10) -> None:
    """A figure caption whose lines are wrapped to the figure's width (a one-panel figure
    cannot hold a long caption on one line)."""
    import textwrap

    width = max(40, int(fig.get_figwidth() * 14))
    fig.suptitle("\n".join(textwrap.fill(line, width) for line in text.split("\n")),
                 fontsize=fontsize)


def _finish(ax, title: str, xlabel: str, ylabel: str) -> None:
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def _plot_groups(exp: Experiment, keys: Sequence[str]) -> dict[str, list[str]]:
    groups = {title: [k for k in ks if k in keys] for title, ks in exp.plot_groups.items()}
    groups = {t: ks for t, ks in groups.items() if ks}
    if not groups:
        groups = {"all agents": [k for k in keys if k != exp.reference]}
    return groups


def _with_reference(exp: Experiment, keys: Sequence[str], present) -> list[str]:
    ref = [exp.reference] if exp.reference in present and exp.reference not in keys else []
    return ref + list(keys)


def _style(exp: Experiment, key: str) -> dict:
    return dict(color="0.3", linestyle="--") if key == exp.reference else {}


def _save(plt, fig, path: Path, tight: bool = True) -> Path:
    if tight:
        fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def _plots(exp: Experiment, summary: dict, records: Mapping[str, Sequence[RunRecord]],
           out: Path) -> list[Path]:
    matplotlib = require("matplotlib", extra="plots", purpose="the experiment's plots")
    matplotlib.use("Agg")
    plt = require("matplotlib.pyplot", extra="plots", purpose="the experiment's plots")

    agents = summary["agents"]
    runs = _runs_phrase(summary)
    written = []
    groups = _plot_groups(exp, list(agents))
    window = smoothing_window(summary["episodes"])
    smoothed = (f"; each run smoothed by a moving average over {window} episodes, faint: the "
                "unsmoothed mean") if window > 1 else ""
    for metric, label in (("steps", "steps per episode"), ("reward", "reward per episode")):
        fig, axes = _grid(plt, len(groups))
        for ax, (title, keys) in zip(axes, groups.items()):
            for key in _with_reference(exp, keys, agents):
                matrix = _matrix(key, records[key], metric)
                x = np.arange(1, matrix.shape[1] + 1)
                faint = None
                if window > 1 and matrix.shape[1] >= window:
                    faint = (x, matrix.mean(axis=0))
                    matrix, x = _moving_rows(matrix, window), x[window - 1:]
                mean, lo, hi = interval_band(matrix, what=key)
                _band(ax, x, mean, lo, hi, key.upper(), _style(exp, key), faint)
            _finish(ax, title, "episode", label)
        _caption(fig, f"{exp.name}: {label}\n(line: mean over {runs}; band: 95% t interval over "
                     f"runs{smoothed})", fontsize=10)
        written.append(_save(plt, fig, out / f"{metric}_per_episode.png"))
    written.append(_interactions_plot(plt, exp, summary, out, runs))
    if any("success_rate" in a for a in agents.values()):
        written.append(_success_plot(plt, exp, summary, out, runs))
    if any(a.get("greedy_at") for a in agents.values()):
        written.append(_greedy_plot(plt, exp, summary, records, out, runs, groups))
    if any("reuse_share_per_episode" in a for a in agents.values()):
        written.append(_reuse_plot(plt, exp, summary, records, out, runs))
    return written


def _interactions_plot(plt, exp: Experiment, summary: dict, out: Path, runs: str) -> Path:
    agents = summary["agents"]
    fig, ax = plt.subplots(figsize=(max(6.4, 0.45 * len(agents)), 3.6))
    keys = list(agents)
    means = np.array([agents[k]["total_interactions"]["mean"] for k in keys])
    lo = np.array([agents[k]["total_interactions"]["ci95"][0] for k in keys])
    hi = np.array([agents[k]["total_interactions"]["ci95"][1] for k in keys])
    lo = np.maximum(lo, 0.0)  # counts: the interval is drawn from 0 at the lowest
    ax.bar(range(len(keys)), means, color="tab:blue",
           yerr=np.vstack([np.maximum(means - lo, 0), np.maximum(hi - means, 0)]), capsize=2,
           ecolor="0.2")
    ax.set_ylim(bottom=0)
    ax.set_xticks(range(len(keys)), [k.upper() for k in keys], rotation=60, ha="right", fontsize=8)
    ax.set_yscale("symlog")
    ax.set_ylabel("interactions per run (mean)")
    ax.set_title(f"{exp.name}: trainer interactions\n(mean over {runs}; bars: 95% t "
                 "interval, cut at 0)", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    return _save(plt, fig, out / "interactions.png")


def _success_plot(plt, exp: Experiment, summary: dict, out: Path, runs: str) -> Path:
    agents = {k: a for k, a in summary["agents"].items() if "success_rate" in a}
    fig, ax = plt.subplots(figsize=(6.4, 4.2))

    def bars(value: dict, low: float, high: float, scale: float = 1.0) -> list[list[float]]:
        # the interval's two arms, cut to the metric's range [low, high]
        lo, hi = (min(max(v, low), high) for v in value["ci95"])
        return [[scale * max(value["mean"] - lo, 0.0)], [scale * max(hi - value["mean"], 0.0)]]

    for i, (key, a) in enumerate(agents.items()):
        x, y = a["total_interactions"], a["success_rate"]
        ax.errorbar([x["mean"]], [100 * y["mean"]], xerr=bars(x, 0.0, math.inf),
                    yerr=bars(y, 0.0, 1.0, 100.0), fmt="o", capsize=3, color=f"C{i % 10}",
                    label=key.upper())
    ax.set_xscale("symlog")
    ax.set_xlim(left=0)
    ax.set_ylim(-2, 102)
    ax.set_xlabel("trainer interactions per run (mean)")
    ax.set_ylabel(f"episodes ending before {exp.success_steps} steps (%)")
    ax.set_title(f"{exp.name}: interactions against success\n(mean over {runs}; bars: 95% t "
                 "intervals, cut to the metric's range)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(plt, fig, out / "success.png")


def _greedy_plot(plt, exp: Experiment, summary: dict, records, out: Path, runs: str,
                 groups: dict) -> Path:
    agents = summary["agents"]
    fig, axes = _grid(plt, len(groups))
    for ax, (title, keys) in zip(axes, groups.items()):
        for key in _with_reference(exp, keys, agents):
            points, _, reward = _greedy(key, records[key])
            if not points:
                continue
            mean, lo, hi = interval_band(reward, what=key)
            _band(ax, np.array(points), mean, lo, hi, key.upper(),
                  {**_style(exp, key), "marker": "o", "markersize": 3})
        _finish(ax, title, "training episodes before the evaluation", "greedy-episode reward")
    _caption(fig, f"{exp.name}: greedy evaluation episodes (no exploration, no advice)\n"
                 f"(line: mean over {runs}; band: 95% t interval over runs)", fontsize=10)
    return _save(plt, fig, out / "greedy.png")


def _reuse_plot(plt, exp: Experiment, summary: dict, records, out: Path, runs: str) -> Path:
    episodes = summary["episodes"]
    drawn = []
    for key, recs in records.items():
        share, probability = _reuse(key, recs, len(recs[0].steps))
        if not (np.all(np.isnan(probability)) and not np.any(share)):
            drawn.append((key, share, probability))
    # many agents (the PPR study): a wider figure, and one legend for both panels below them
    fig, (left, right) = plt.subplots(1, 2, figsize=(13.0, 4.2 + 0.22 * (len(drawn) // 4)),
                                      squeeze=True)
    # variants KEY@NAME: one colour per NAME, one line style per KEY (so no colour repeats
    # for the PPR study's 8 schedules x 3 agents)
    names = list(dict.fromkeys(key.partition("@")[2] or key for key, _, _ in drawn))
    bases = list(dict.fromkeys(key.partition("@")[0] for key, _, _ in drawn if "@" in key))
    colours = plt.get_cmap("tab10" if len(names) <= 10 else "tab20")
    dashes = ("-", "--", ":", "-.")
    for key, share, probability in drawn:
        x = np.arange(1, share.shape[1] + 1)
        base, _, name = key.partition("@")
        style = {"color": colours(names.index(name or key) % colours.N),
                 "linestyle": dashes[bases.index(base) % len(dashes)] if name else "-",
                 **_style(exp, key)}
        for ax, matrix in ((left, probability), (right, share)):
            if np.all(np.isnan(matrix)):
                continue
            mean, lo, hi = interval_band(matrix, nan_policy="omit", what=key)
            _band(ax, x, mean, lo, hi, key.upper(), style, clip=(0.0, 1.0))
    for ax, title, ylabel in ((left, "probability of following stored advice",
                               "mean reuse probability"),
                              (right, "share of steps that followed stored advice",
                               "reuses / steps")):
        ax.set_title(title)
        ax.set_xlabel("episode")
        ax.set_ylabel(ylabel)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    handles, labels = right.get_legend_handles_labels()
    if not handles:
        handles, labels = left.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, max(1, len(labels))),
               fontsize=8, frameon=False)
    fig.subplots_adjust(bottom=0.12 + 0.034 * ((len(labels) + 3) // 4), top=0.84)
    _caption(fig, f"{exp.name}: reuse of stored advice over {episodes} episodes\n(line: mean "
                 f"over {runs} (the runs with a value at the episode); band: 95% t interval, "
                 "cut to [0, 1])", fontsize=10)
    return _save(plt, fig, out / "reuse.png", tight=False)


def smoothing_window(episodes: int) -> int:
    """Episodes per moving average in the plots: a fiftieth of the episodes (1: none)."""
    return max(1, int(episodes) // 50)


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """The means of every ``window`` consecutive values (``len - window + 1`` of them)."""
    sums = np.cumsum(np.concatenate([[0.0], values]))
    return (sums[window:] - sums[:-window]) / window


# ----------------------------------------------------------------------------- the legend


def write_outputs(exp: Experiment, records: Mapping[str, Sequence[RunRecord]], out: Path, *,
                  runs: int, episodes: int, seed: int, plots: bool = True,
                  setup: dict | None = None) -> dict:
    """Write ``summary.json``, ``KEY.csv`` per agent, the plots and ``report.md`` into ``out``;
    returns the summary (:func:`summarise`, with ``setup`` as its ``"config"``).

    The outputs describe ``records`` and nothing else: the CSV of an agent of ``exp`` that is
    not in ``records`` (left by an earlier run with other ``--agents``) and every plot of
    :data:`PLOTS` not drawn this time (all of them with ``plots=False``) are removed. Other
    files, and the run records under ``runs/``, are left alone."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarise(exp, records, runs=runs, episodes=episodes, seed=seed, setup=setup)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, allow_nan=False) + "\n")
    for key, recs in records.items():
        atomic_write_text(out / f"{key}.csv", _csv(recs))
    for key in exp.agents:
        if key not in records:
            (out / f"{key}.csv").unlink(missing_ok=True)
    drawn = [path.name for path in _plots(exp, summary, records, out)] if plots else []
    for name in PLOTS:
        if name not in drawn:
            (out / name).unlink(missing_ok=True)
    atomic_write_text(out / "report.md", render_report(exp, summary, drawn))
    return summary
