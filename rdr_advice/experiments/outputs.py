"""What an experiment writes: ``summary.json``, one CSV per agent, PNG plots and ``report.md``.

``summary.json``::

    {"experiment", "env", "runs", "episodes", "seed",
     "agents": {KEY: {"runs", "episodes", "steps_per_episode": [mean per episode],
                      "reward_per_episode": [...], "steps_per_episode_std": [...],
                      "interactions": mean per run, "steps": mean total steps per run,
                      "interaction_rate": interactions / steps}}}

Everything is computed from the saved run records in run order, so the same records give the
same bytes, however the runs were scheduled.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..store import atomic_write_bytes, atomic_write_text
from .paper import TABLE5, TABLE6, TABLE7
from .records import RunRecord
from .spec import Experiment

__all__ = ["summarise", "write_outputs", "moving_average", "smoothing_window"]


def _round(values: np.ndarray) -> list[float]:
    return [round(float(v), 6) for v in values]


def summarise(exp: Experiment, records: Mapping[str, Sequence[RunRecord]], *, runs: int,
              episodes: int, seed: int) -> dict:
    """The ``summary.json`` object (see the module docstring)."""
    agents = {}
    for key, recs in records.items():
        steps = np.array([r.steps for r in recs], dtype=float)
        reward = np.array([r.reward for r in recs], dtype=float)
        inter = np.array([r.interactions for r in recs], dtype=float)
        total_steps = steps.sum(axis=1).mean()
        total_inter = inter.sum(axis=1).mean()
        agents[key] = {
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
        }
    return {"experiment": exp.name, "env": exp.env, "runs": runs, "episodes": episodes,
            "seed": seed, "agents": agents}




def _csv(recs: Sequence[RunRecord]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["run", "seed", "episode", "steps", "reward", "interactions"])
    for r in recs:
        for e in range(r.episodes):
            writer.writerow([r.run, r.seed, e, r.steps[e], f"{r.reward[e]:.6g}", r.interactions[e]])
    return buffer.getvalue()


def _plots(exp: Experiment, summary: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents = summary["agents"]
    written = []
    groups = {title: [k for k in keys if k in agents] for title, keys in exp.plot_groups.items()}
    groups = {t: ks for t, ks in groups.items() if ks}
    if not groups:
        groups = {"all agents": [k for k in agents if k != exp.reference]}
    ref = agents.get(exp.reference)
    window = smoothing_window(summary["episodes"])
    smoothed = f"; lines: moving average over {window} episodes" if window > 1 else ""
    for metric, label, std_key in (("steps_per_episode", "steps per episode", "steps_per_episode_std"),
                                   ("reward_per_episode", "reward per episode", "reward_per_episode_std")):
        n = len(groups)
        cols = min(2, n)
        rows = (n + cols - 1) // cols
        fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 3.6 * rows), squeeze=False)
        for ax, (title, keys) in zip(axes.flat, groups.items()):
            lines = ([exp.reference] if ref is not None and exp.reference not in keys else []) + keys
            for key in lines:
                mean = np.array(agents[key][metric])
                std = np.array(agents[key][std_key])
                x = np.arange(1, len(mean) + 1)
                style = dict(color="0.3", linestyle="--") if key == exp.reference else {}
                if window > 1:  # the per-episode means faintly, their moving average on top
                    line, = ax.plot(x, mean, linewidth=0.5, alpha=0.35, **style)
                    style = {**style, "color": line.get_color()}
                    ax.plot(x[window - 1:], moving_average(mean, window), label=key.upper(),
                            linewidth=1.4, **style)
                else:
                    ax.plot(x, mean, label=key.upper(), linewidth=1.2, **style)
                ax.fill_between(x, mean - std, mean + std, alpha=0.15, color=style.get("color"))
            ax.set_title(title)
            ax.set_xlabel("episode")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        fig.suptitle(f"{exp.name}: {label}\n(mean and one std over {summary['runs']} "
                     f"runs{smoothed})", fontsize=10)
        fig.tight_layout()
        path = out / f"{metric.split('_per_')[0]}_per_episode.png"
        written.append(_save_figure(fig, path))
        plt.close(fig)
    fig, ax = plt.subplots(figsize=(max(6.4, 0.45 * len(agents)), 3.6))
    keys = list(agents)
    values = [agents[k]["interactions"] for k in keys]
    ax.bar(range(len(keys)), values, color="tab:blue")
    ax.set_xticks(range(len(keys)), [k.upper() for k in keys], rotation=60, ha="right", fontsize=8)
    ax.set_yscale("symlog")
    ax.set_ylabel("interactions per run (mean)")
    ax.set_title(f"{exp.name}: trainer interactions")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    written.append(_save_figure(fig, out / "interactions.png"))
    plt.close(fig)
    return written


def smoothing_window(episodes: int) -> int:
    """Episodes per moving average in the plots: a fiftieth of the episodes (1: none)."""
    return max(1, int(episodes) // 50)


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """The means of every ``window`` consecutive values (``len - window + 1`` of them)."""
    sums = np.cumsum(np.concatenate([[0.0], values]))
    return (sums[window:] - sums[:-window]) / window


def _save_figure(fig, path: Path) -> Path:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def _fmt_int(x: float) -> str:
    return f"{x:,.0f}"


def _report(exp: Experiment, summary: dict) -> str:
    agents = summary["agents"]
    lines = [f"# {exp.name}: our results beside the paper's", "",
             f"{summary['runs']} runs x {summary['episodes']} episodes, seed {summary['seed']}, "
             f"env `{exp.env}`. Interactions are means per run; the paper's are per experiment "
             "as printed ([NCA]).", ""]
    if exp.name == "mountain-car":
        rows = [(user, pair) for user, pair in TABLE5.items()
                if pair[0][0] in agents or pair[1][0] in agents]
        if rows:
            lines += ["## Table 5: interactions (% of steps), non-persistent vs persistent", "",
                      "| user | paper non-persistent | ours | paper persistent | ours |",
                      "|---|---|---|---|---|"]
            for user, ((np_key, np_n, np_pct), (p_key, p_n, p_pct)) in rows:
                lines.append(f"| {user} | {np_n:,} ({np_pct}) | {_cell(agents, np_key)} | "
                             f"{p_n:,} ({p_pct}) | {_cell(agents, p_key)} |")
            lines.append("")
        rows = [(lvl, pair) for lvl, pair in TABLE6.items() if pair[0][0] in agents or pair[1][0] in agents]
        if rows:
            lines += ["## Table 6: interactions, state-based vs rule-based users", "",
                      "| knowledge | paper state-based | ours | paper rule-based | ours |",
                      "|---|---|---|---|---|"]
            for lvl, ((s_key, s_n), (r_key, r_n)) in rows:
                lines.append(f"| {lvl} | {s_n} | {_cell(agents, s_key)} | {r_n} | {_cell(agents, r_key)} |")
            lines.append("")
    if exp.name == "self-driving-car":
        lines += ["## Table 7: interactions, self-driving car", "",
                  "| agent | paper | ours |", "|---|---|---|"]
        for label, (key, n) in TABLE7.items():
            lines.append(f"| {label} ({key}) | {n} | {_cell(agents, key)} |")
        lines.append("")
    lines += ["## Every agent", "",
              "| agent | interactions / run | % of steps | steps / run | last-10-episode steps | "
              "last-10-episode reward |", "|---|---|---|---|---|---|"]
    for key, a in agents.items():
        tail_steps = np.mean(a["steps_per_episode"][-10:])
        tail_reward = np.mean(a["reward_per_episode"][-10:])
        lines.append(f"| {key} | {_fmt_int(a['interactions'])} | {100 * a['interaction_rate']:.3f}% | "
                     f"{_fmt_int(a['steps'])} | {tail_steps:.1f} | {tail_reward:.1f} |")
    lines += ["", "Plots: `steps_per_episode.png`, `reward_per_episode.png`, `interactions.png`.", ""]
    return "\n".join(lines)


def _cell(agents: dict, key: str) -> str:
    if key not in agents:
        return "not run"
    a = agents[key]
    return f"{_fmt_int(a['interactions'])} ({100 * a['interaction_rate']:.2f}%)"


def write_outputs(exp: Experiment, records: Mapping[str, Sequence[RunRecord]], out: Path, *,
                  runs: int, episodes: int, seed: int, plots: bool = True) -> dict:
    """Write ``summary.json``, ``KEY.csv`` per agent, the plots and ``report.md`` into ``out``."""
    out = Path(out)
    summary = summarise(exp, records, runs=runs, episodes=episodes, seed=seed)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    for key, recs in records.items():
        atomic_write_text(out / f"{key}.csv", _csv(recs))
    if plots:
        _plots(exp, summary, out)
    atomic_write_text(out / "report.md", _report(exp, summary))
    return summary
