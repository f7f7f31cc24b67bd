"""The text of an experiment's ``report.md``: its claims, configuration, the paper's tables
beside ours, every agent's figures and a legend of the agent names.

:func:`render_report` writes the report of a summary (:func:`rdr_advice.experiments.outputs.
summarise`); :func:`describe_agent` and :func:`agent_legend` explain agent keys in words. The
report is computed from the summary alone, so the same summary gives the same text.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence

import numpy as np

from ..agent_names import AGENT_NAMES
from .claims import PARTLY, VERDICTS
from .paper import TABLE5, TABLE6, TABLE7
from .spec import AgentOptions, Experiment

__all__ = ["render_report", "describe_agent", "agent_legend"]


_LETTERS = ("Short names: `n` non-persistent (advice acts on its own step only), `p` persistent "
            "(advice is kept); `i` informative (an action), `e` evaluative (a judgement of the "
            "last action); the last letter the simulated user of [NCA] Table 1: `o` optimistic, "
            "`r` realistic, `p` pessimistic; `state-K`/`rule-K` a state-based/rule-based user "
            "with the knowledge K of [NCA] Tables 3-4; `-noppr` stored advice always followed; "
            "`KEY@NAME` a variant of the agent KEY (such as a PPR schedule).")

#: PPR schedules (rdr_advice.ppr) in a few words; an unknown name is shown as it is
_SCHEDULES = {
    "episode-absolute": "psi falls by a fixed step per episode",
    "episode-multiplicative": "psi falls by a fixed factor per episode",
    "entry-use": "each stored entry's rate falls each time it is followed",
    "entry-step": "each stored entry's rate falls on every step",
    "constant": "psi never falls",
    "off": "stored advice always followed",
}


def _user(spec) -> str:
    if spec.knowledge is not None:
        return f"the {spec.knowledge.upper()} knowledge ([NCA] Tables 3-4)"
    from ..users.presets import PRESETS

    user = "optimistic" if spec.user is None else spec.user  # the agents' default user
    profile = PRESETS.get((spec.advice or "informative", user))
    if profile is None:
        return f"the {user} user"
    return (f"the {user} user (accuracy {100 * profile.accuracy:.4g}%, availability "
            f"{100 * profile.availability:.4g}%)")


def describe_agent(key: str, variants: Mapping | None = None, *,
                   learner: str | None = None) -> str:
    """What an agent key means, derived from its parts (:mod:`rdr_advice.agent_names`): the
    kind, the advice type and the user.

    A key ``BASE@NAME`` is a variant of ``BASE``: where ``variants`` (an experiment's
    ``variants``) defines it, its ``label`` is added; otherwise ``NAME`` is read as a PPR
    schedule when it is one of :mod:`rdr_advice.ppr`'s, else named as a variant. ``variants``
    may be a grid's ``agent_options`` too (:class:`~.spec.AgentOptions`, any key): the agent is
    described from its ``spec``, then its ``label``. ``learner``: a grid's learner (a DQN's
    ``uql`` is the unassisted DQN).

    >>> describe_agent("pi-r@constant")                            # doctest: +ELLIPSIS
    'persistent informative advice, kept per state and reused through PPR, from the realistic ...'
    """
    key = str(key)
    variant = (variants or {}).get(key)
    if isinstance(variant, AgentOptions):
        label = variant.label
        return (_describe_spec(variant.spec, variant.agent, learner)
                + (f"; {label}" if label else ""))
    if variant is not None:
        base = getattr(variant, "base", key.partition("@")[0])
        label = getattr(variant, "label", "")
        return _describe_base(base) + (f"; {label}" if label else "")
    base, _, name = key.partition("@")
    text = _describe_base(base)
    if name and name in _SCHEDULES:
        text += f", with the PPR schedule \"{name}\" ({_SCHEDULES[name]})"
    elif name:
        text += f", in the variant \"{name}\""
    return text


def _describe_base(base: str) -> str:
    spec = AGENT_NAMES.get(base)
    if spec is None:
        return "not an agent name of rdr_advice.agent_names"
    return _describe_spec(spec, base)


def _describe_spec(spec, base: str, learner: str | None = None) -> str:
    if spec.kind == "uql":
        dqn = base == "dqn" or (learner is not None and learner != "tabular")
        return ("unassisted DQN (no advice), the baseline" if dqn
                else "unassisted Q-learning (no advice), the baseline")
    if spec.kind == "non-persistent":
        return f"non-persistent {spec.advice} advice, used on its own step only, from {_user(spec)}"
    if spec.kind == "persistent" and base.startswith("state-"):
        return (f"persistent {spec.advice} advice from a state-based user with {_user(spec)}, "
                "kept per state and reused through PPR")
    if spec.kind == "persistent":
        return (f"persistent {spec.advice} advice, kept per state and reused through PPR, from "
                f"{_user(spec)}")
    if spec.kind == "no-ppr":
        return (f"persistent {spec.advice} advice, kept per state and always followed (no PPR), "
                f"from {_user(spec)}")
    if spec.kind == "rule":
        return (f"advice kept as Ripple-Down Rules from {_rule_user(spec)}, reused through PPR")
    if spec.kind == "bpa":
        return (f"broad-persistent {spec.advice} advice, kept per cluster of states (k-means) "
                f"and reused through PPR, from {_user(spec)}")
    return (f"broad advice: Ripple-Down Rules from {_rule_user(spec)}, and clusters of states "
            "where no rule concludes, reused through PPR")


def _rule_user(spec) -> str:
    """The rule-based user of a ``rule``/``broad`` spec: its knowledge, or its preset."""
    if spec.knowledge is not None:
        return f"a rule-based user with {_user(spec)}"
    return "a rule-based " + _user(spec).removeprefix("the ")


def agent_legend(keys: Sequence[str], variants: Mapping | None = None, *,
                 learner: str | None = None) -> str:
    """The report's legend: how short names are built, then one line per key
    (:func:`describe_agent`, with an experiment's ``variants``)."""
    lines = [_LETTERS, ""]
    lines += [f"- `{key}`: {describe_agent(key, variants, learner=learner)}" for key in keys]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- the report


def _fmt_int(x: float) -> str:
    return f"{x:,.0f}"


def _num(x: float) -> str:
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    text = f"{x:.1f}"
    return "0.0" if text == "-0.0" else text  # -0.04 (a t interval's end) is no "-0.0"


def _ci(value: dict, runs: int) -> str:
    lo, hi = value["ci95"]
    mark = "†" if runs < 2 else ""
    return f"{_num(value['mean'])} [{_num(lo)}, {_num(hi)}]{mark}"


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _flatten(value, prefix: str = "") -> list[tuple[str, str]]:
    if isinstance(value, dict):
        rows = []
        for k, v in value.items():
            rows += _flatten(v, f"{prefix}.{k}" if prefix else str(k))
        return rows or [(prefix, "{}")]
    if isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            return [(prefix, ", ".join(str(v) for v in value) or "(none)")]
        return [(prefix, json.dumps(value))]
    return [(prefix, "null" if value is None else str(value))]


def _scale(summary: dict) -> str:
    counts = sorted({a["runs"] for a in summary["agents"].values()}) or [summary["runs"]]
    runs = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    return f"{runs} run{'' if counts == [1] else 's'} x {summary['episodes']} episodes per agent"


def _config_option(summary: dict) -> str:
    """`` --config NAME`` when the summary's configuration is not ``paper`` (the default)."""
    name = summary.get("config", {}).get("name")
    return f" --config {name}" if name and name != "paper" else ""


def _claims_section(summary: dict) -> list[str]:
    scale = _scale(summary)
    claims = summary.get("claims", [])
    if not claims:
        return ["## Claims", "", "No claim of the papers can be checked with the agents run "
                f"here ({scale}).", ""]
    one_run = any(a["runs"] < 2 for a in summary["agents"].values())
    lines = ["## Claims", "",
             f"These verdicts hold at this scale: {scale} (seed {summary['seed']}), the final "
             f"performance being each run's last {summary['final_episodes']} episodes. With "
             "fewer runs the 95% intervals are wide and fewer differences can be shown. "
             + ("Agents with 1 run have no interval at all ([mean, mean]), so no comparison "
                "with them is better than partly. " if one_run else "")
             + "Verdicts are computed from this run (rdr_advice/experiments/claims.py): a "
             "comparison is reproduced when our mean is better and the two 95% t intervals over "
             "runs do not overlap, partly when it is better but they overlap, not reproduced "
             "otherwise; a bound on a set of agents is reproduced when every one meets it, "
             "partly when some do; \"about V\" is reproduced within 25% of V, partly within "
             "50%.", ""]
    counts = {v: sum(c["verdict"] == v for c in claims) for v in VERDICTS}
    lines.append(", ".join(f"{n} {v}" for v, n in counts.items()) + f" (of {len(claims)}), "
                 f"under this configuration ({summary.get('config', {}).get('name', '?')}).")
    open_claims = [c["claim"] for c in claims if c["verdict"] == PARTLY]
    lines.append(f"**What this scale decides:** {len(claims) - len(open_claims)} of "
                 f"{len(claims)} claims (reproduced, or not reproduced). "
                 + (f"The {len(open_claims)} marked partly are not settled: "
                    + "; ".join(f"\"{_md(c)}\"" for c in open_claims)
                    + ". For a comparison, partly means the mean is on the paper's side but the "
                    "intervals overlap (or an agent has one run), which more runs can settle "
                    f"(`rdr-advice experiment {summary['experiment']}{_config_option(summary)} "
                    "--runs N`; the paper's scale is the default); for a bound, that only some "
                    "agents meet it."
                    if open_claims else "Every claim is decided at this scale."))
    readings = summary.get("sensitivity", {})
    for name, reading in readings.items():
        counts = {v: sum(c["verdict"] == v for c in reading["claims"]) for v in VERDICTS}
        lines.append(f"Under the sensitivity reading `{name}` ({reading['label']}; its agents "
                     f"are the keys `KEY@{name}`): "
                     + ", ".join(f"{n} {v}" for v, n in counts.items())
                     + f" (of {len(reading['claims'])}).")
    lines.append("")
    if not readings:
        lines += ["| claim | paper | ours | verdict |", "|---|---|---|---|"]
        for c in claims:
            lines.append(f"| {_md(c['claim'])} | {_md(c['paper'])} | {_md(c['ours'])} | "
                         f"**{c['verdict']}** |")
        return lines + [""]
    config = summary.get("config", {}).get("name", "this configuration")
    head = f"| claim | paper | ours: {_md(config)} | verdict: {_md(config)} |"
    rule = "|---|---|---|---|"
    for name in readings:
        head += f" ours: {name} | verdict: {name} |"
        rule += "---|---|"
    lines += [head, rule]
    by_reading = [{c["claim"]: c for c in r["claims"]} for r in readings.values()]
    for c in claims:
        row = (f"| {_md(c['claim'])} | {_md(c['paper'])} | {_md(c['ours'])} | "
               f"**{c['verdict']}** |")
        for found in by_reading:
            other = found.get(c["claim"])
            row += (f" {_md(other['ours'])} | **{other['verdict']}** |" if other is not None
                    else " not run | - |")
        lines.append(row)
    return lines + [""]


def render_report(exp: Experiment, summary: dict, plots: Sequence[str]) -> str:
    """The report of ``summary``; ``plots`` names the plot files drawn beside it."""
    agents = summary["agents"]
    if exp.grid is not None:
        lines = [f"# {exp.name}: results of the grid `{exp.grid['path']}`", "",
                 f"{_scale(summary)}, seed {summary['seed']}, env `{summary['env']}` (learner "
                 f"`{exp.grid.get('learner', '?')}`), reference agent `{exp.reference}`. "
                 "Interactions are means per run. Every \"mean [lo, hi]\" is a mean over runs "
                 "with its 95% t interval.", ""]
    else:
        lines = [f"# {exp.name}: our results beside the paper's", "",
                 f"{_scale(summary)}, seed {summary['seed']}, env `{summary['env']}`. "
                 "Interactions are means per run; the paper's are per experiment as printed "
                 "([NCA]). Every \"mean [lo, hi]\" is a mean over runs with its 95% t "
                 "interval.", ""]
        lines += _claims_section(summary)
    lines += ["## Configuration", "", "| parameter | value |", "|---|---|"]
    lines += [f"| {_md(k)} | {_md(v)} |" for k, v in _flatten(summary.get("config", {}))]
    lines.append("")
    if exp.name == "mountain-car":
        rows = [(user, pair) for user, pair in TABLE5.items()
                if pair[0][0] in agents or pair[1][0] in agents]
        if rows:
            lines += ["## Table 5: interactions (% of steps), non-persistent vs persistent", "",
                      "Ours are interactions per run and their share of that run's steps. The "
                      "paper's columns are not alike: its non-persistent counts are close to the "
                      "*total steps* of a run, not to availability x steps (evaluative "
                      "pessimistic: 500,499 is about 500 episodes x 1,001 steps, impossible as "
                      "interactions at 13.43% availability), so the last column gives our "
                      "non-persistent agent's steps per run beside them; its persistent "
                      "percentages do not match its counts (informative realistic: 255 at 0.01% "
                      "would need 2.5 million steps).", "",
                      "| user | paper non-persistent | ours | paper persistent | ours | "
                      "our non-persistent steps / run |",
                      "|---|---|---|---|---|---|"]
            for user, ((np_key, np_n, np_pct), (p_key, p_n, p_pct)) in rows:
                steps = (_fmt_int(agents[np_key]["steps"]) if np_key in agents else "not run")
                lines.append(f"| {user} | {np_n:,} ({np_pct}) | {_cell(agents, np_key)} | "
                             f"{p_n:,} ({p_pct}) | {_cell(agents, p_key)} | {steps} |")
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
    if exp.name == "robot":
        lines += _robot_interactions_section(agents)
    k = summary["final_episodes"]
    lines += ["## Every agent", "",
              f"Final: each run's mean per episode over its last {k} episode"
              f"{'' if k == 1 else 's'}; whole run: each run's mean per episode over all "
              f"{summary['episodes']}; then the mean over runs [95% t interval].", "",
              "| agent | runs | interactions / run | % of steps | final steps | final reward | "
              "whole-run steps | whole-run reward |", "|---|---|---|---|---|---|---|---|"]
    for key, a in agents.items():
        n = a["runs"]
        lines.append(f"| {key} | {n} | {_ci(a['total_interactions'], n)} | "
                     f"{100 * a['interaction_rate']:.3f}% | {_ci(a['final_steps'], n)} | "
                     f"{_ci(a['final_reward'], n)} | {_ci(a['run_steps'], n)} | "
                     f"{_ci(a['run_reward'], n)} |")
    if any(a["runs"] < 2 for a in agents.values()):
        lines += ["", "† 1 run: no interval; [mean, mean] stands in its place."]
    lines.append("")
    lines += (_success_section(exp, agents, k) + _limit_section(exp, agents)
              + _greedy_section(agents) + _reuse_section(agents))
    lines += ["## Agent names", "",
              agent_legend(list(agents), exp.agent_options or getattr(exp, "variants", None),
                           learner=(exp.grid or {}).get("learner")),
              ""]
    if plots:
        lines += ["Plots (mean over runs with a 95% band): " + ", ".join(f"`{p}`" for p in plots)
                  + ".", ""]
    else:
        lines += ["No plots were drawn (`--no-plots`).", ""]
    return "\n".join(lines)


def _robot_interactions_section(agents: dict) -> list[str]:
    """The robot's interactions as figures beside each other, not as a claim: no paper claims
    that the persistent robot agent asks less."""
    rows = [key for key in ("npi-r", "bpa-r") if key in agents]
    if not rows:
        return []
    lines = ["## Interactions (figures, not a claim)", "",
             "No paper claims fewer interactions for the persistent robot agent: [SEN]'s "
             "abstract says broad-persistent advice improves reward \"while maintaining the "
             "number of interactions\", its code asks the trainer at every decision it is "
             "available for (Code/controllers/Supervisor.py), and the seed leaves answering "
             "from memory without asking to future work (its Conclusions).", "",
             "| agent | interactions / run | % of steps |", "|---|---|---|"]
    for key in rows:
        a = agents[key]
        lines.append(f"| {key} | {_ci(a['total_interactions'], a['runs'])} | "
                     f"{100 * a['interaction_rate']:.3f}% |")
    return lines + [""]


def _success_section(exp: Experiment, agents: dict, final: int) -> list[str]:
    rows = [(key, a) for key, a in agents.items() if "success_rate" in a]
    if not rows:
        return []
    lines = ["## Interactions against success", "",
             f"An episode succeeds when it ends before the {exp.success_steps}-step limit (only "
             "reaching the goal ends it early). Success rate: each run's share of successful "
             f"episodes, over the whole run and over its last {final}; then the mean over runs "
             "[95% t interval] (`success.png`).", "",
             "| agent | interactions / run | success rate, whole run | success rate, final |",
             "|---|---|---|---|"]
    for key, a in rows:
        n = a["runs"]
        lines.append(f"| {key} | {_ci(a['total_interactions'], n)} | "
                     f"{_pct_ci(a['success_rate'], n)} | {_pct_ci(a['final_success_rate'], n)} |")
    return lines + [""]


def _limit_section(exp: Experiment, agents: dict) -> list[str]:
    rows = [(key, a) for key, a in agents.items() if "limit_episodes" in a]
    if not rows:
        return []
    limit = exp.episode_limit
    lines = [f"## Episodes that reach the {limit:,}-step limit", ""]
    if not any(a["ended_runs"] for _, a in rows):
        return lines + [f"Every episode of every agent ran to the {limit:,}-step limit: in this "
                        "world only the limit ends an episode (a collision resets the car), so "
                        "steps per episode cannot tell the agents apart and reward decides.",
                        ""]
    lines += [f"An episode that survives is cut at {limit:,} steps; the authors' agents never "
              "reached the limit, ours do (a circle without a crash), and one such episode's "
              f"reward (the speed at each of its {limit:,} steps) outweighs dozens of others, so "
              "these episodes decide much of each run's mean. Here they are counted, and the "
              "reward and steps per episode are given over the episodes that end before the "
              "limit (each run's mean over those episodes, then the mean over runs [95% t "
              "interval]; runs without one are left out). This split is ours, not a claim of "
              "the paper.", "",
              "| agent | limit episodes / run | runs with one | reward, episodes ending before "
              "the limit | steps, the same episodes |", "|---|---|---|---|---|"]
    for key, a in rows:
        n = a["runs"]
        ended = (f"{_ci(a['ended_reward'], a['ended_runs'])} | "
                 f"{_ci(a['ended_steps'], a['ended_runs'])}" if a["ended_runs"]
                 else "no episode ended before the limit | -")
        lines.append(f"| {key} | {_ci(a['limit_episodes'], n)} | {a['runs_reaching_limit']} "
                     f"of {n} | {ended} |")
    return lines + [""]


def _pct_ci(value: dict, runs: int) -> str:
    """A share as a percentage with its interval, cut to [0, 100] (a t interval may leave it)."""
    lo, hi = (min(max(100 * v, 0.0), 100.0) for v in value["ci95"])
    mark = "†" if runs < 2 else ""
    return f"{100 * value['mean']:.1f}% [{lo:.1f}, {hi:.1f}]{mark}"


def _greedy_section(agents: dict) -> list[str]:
    rows = [(k, a) for k, a in agents.items() if a.get("greedy_at")]
    if not rows:
        return []
    lines = ["## Greedy evaluations", "",
             "Episodes without exploration or advice, run after the training episodes named; "
             "means over runs.", "",
             "| agent | evaluations | last after episode | its steps | its reward |",
             "|---|---|---|---|---|"]
    for key, a in rows:
        lines.append(f"| {key} | {len(a['greedy_at'])} | {a['greedy_at'][-1]} | "
                     f"{_num(a['greedy_steps'][-1])} | {_num(a['greedy_reward'][-1])} |")
    return lines + [""]


def _reuse_section(agents: dict) -> list[str]:
    rows = []
    for key, a in agents.items():
        share = [v for v in a.get("reuse_share_per_episode", []) if v is not None]
        prob = [v for v in a.get("reuse_probability_per_episode", []) if v is not None]
        if share or prob:
            rows.append((key, share, prob))
    if not rows:
        return []
    lines = ["## Reuse of stored advice", "",
             "Share: steps that followed stored advice over all steps, per episode, averaged "
             "over the run's episodes and the runs; probability: the mean probability of "
             "following stored advice where the model held some.", "",
             "| agent | share of steps | mean reuse probability | last-episode probability |",
             "|---|---|---|---|"]
    for key, share, prob in rows:
        s = f"{100 * np.mean(share):.2f}%" if share else "--"
        p = f"{np.mean(prob):.3f}" if prob else "--"
        last = agents[key]["reuse_probability_per_episode"][-1]
        lines.append(f"| {key} | {s} | {p} | {'--' if last is None else f'{last:.3f}'} |")
    return lines + [""]


def _cell(agents: dict, key: str) -> str:
    if key not in agents:
        return "not run"
    a = agents[key]
    return f"{_fmt_int(a['interactions'])} ({100 * a['interaction_rate']:.2f}%)"
