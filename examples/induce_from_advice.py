"""From advice to rules, automated: is a state-based trainer's log worth a handful of rules?

The paper's argument is that rules carry far more advice per interaction than states: on
mountain car a state-based trainer answers hundreds of single states where a rule-based one
hands over two or three rules. This experiment turns the first into the second:

1. train ``state-full`` (mountain car) / ``state-avoid`` (the self-driving car): a persistent
   agent advised state by state by a simulated trainer whose knowledge is the world's full rule
   file (``mc-full.rdr`` / ``sc-avoid.rdr``), ``RUNS`` runs x ``EPISODES`` episodes, with the
   interaction log and the trainer's knowledge silences (the states where it was asked and gave
   no advice: ``TrainingResult.silence_log``);
2. induce a rule file from run 0's log and silences (:func:`rdr_advice.induce.induce`, at
   most ``MAX_RULES`` boxes; the silences are the class ``none``), merged into one rule per
   action (the default) and, where merging changed the file, unmerged (one rule per box), and
   measure them: their fidelity to the log, their coverage of the log and of the state space,
   and their agreement with the trainer's own file on 100,000 uniform states; where the
   trainer had silences, the same from the advice alone (``--ignore-silences``, merged);
3. train a rule-based agent (``rule``) whose simulated trainer holds the *induced* file, and
   compare its learning and its interactions with ``rule-full`` / ``rule-avoid`` (the trainer
   holding the original file), with ``state-full`` / ``state-avoid`` and with ``uql``.

Every agent runs with the same seed, so run ``i`` of each sees the same environment starts.
The figures are means over runs of each run's last 10% of episodes, with 95% t intervals
(:func:`rdr_advice.experiments.statistics.mean_interval`). Run it from the repository root::

    .venv/bin/python examples/induce_from_advice.py                  # both worlds (a few minutes)
    .venv/bin/python examples/induce_from_advice.py --world mountain-car --runs 4 --episodes 20

It writes the induced files to ``--out`` (default ``results/induce``). docs/induce.md holds the
figures of a run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import rdr_advice  # noqa: E402
from rdr_advice.wording import counted  # noqa: E402
from agents.factory import build_tabular_agent  # noqa: E402
from rdr_advice.agent_names import AgentSpec, resolve_agent  # noqa: E402
from rdr_advice.experiments.statistics import final_means, mean_interval  # noqa: E402
from rdr_advice.induce import InduceConfig, induce  # noqa: E402
from rdr_advice.testing import uniform_columns  # noqa: E402
from rdr_advice.users import load_knowledge  # noqa: E402

#: per world: the environment, the knowledge level, the default runs and episodes
WORLDS = {
    "mountain-car": ("rdr_advice/MountainCar-v0", "full", 10, 100),
    "self-driving-car": ("rdr_advice/SelfDrivingCar-v0", "avoid", 5, 150),
}
MAX_RULES = 4
#: the deciding control on the car: the trainer's own advice (SC-AVOID's, on every state) cut
#: into the induced file's boxes (the box where both files advise but disagree, an obstacle close
#: on the left with one on the right, split off with SC-AVOID's action), so it differs from
#: ``rule-avoid`` in the shape of its rules only, and from ``rule-induced-boxes`` in advice only
SAME_ADVICE = {"self-driving-car": """knowledge_base "sc-avoid-in-boxes"
env "rdr_advice/SelfDrivingCar-v0"
rule box_1: if right_front_close then turn_left
  case { front: false, front_close: false, left_front: false, left_front_close: false,
         right_front: false, right_front_close: true, left: false, right: false, speed: 2.0 }
rule box_2: if left_front_close and not right_front_close and not right then turn_right
  case { front: false, front_close: false, left_front: false, left_front_close: true,
         right_front: false, right_front_close: false, left: false, right: false, speed: 2.0 }
rule box_2b: if left_front_close and not right_front_close and right then turn_left
  case { front: false, front_close: false, left_front: false, left_front_close: true,
         right_front: false, right_front_close: false, left: false, right: true, speed: 2.0 }
rule box_3: if not left_front_close and not right_front_close and left and not right
  then turn_right
  case { front: false, front_close: false, left_front: false, left_front_close: false,
         right_front: false, right_front_close: false, left: true, right: false, speed: 2.0 }
rule box_4: if not left_front_close and not right_front_close and right then turn_left
  case { front: false, front_close: false, left_front: false, left_front_close: false,
         right_front: false, right_front_close: false, left: false, right: true, speed: 2.0 }
"""}


def train(env_id: str, spec: AgentSpec, *, runs: int, episodes: int, seed: int,
          rules: str | None = None, log: bool = False):
    """One agent's training: ``runs`` runs x ``episodes`` episodes (a TrainingResult)."""
    agent = build_tabular_agent(env_id, spec, seed=seed, runs=runs, rules_path=rules,
                                log_interactions=log)
    try:
        return agent.train(episodes)
    finally:
        agent.env.close()


def agreement(kb, reference, samples: int = 100_000, seed: int = 0) -> float:
    """The share of uniform states where two files give the same advice (no advice included)."""
    columns = uniform_columns(kb.schema, samples, np.random.default_rng(seed))
    return float((kb.classify_batch(columns) == reference.classify_batch(columns)).mean())


def summary(name: str, result) -> str:
    steps = mean_interval(final_means(result.steps))
    reward = mean_interval(final_means(result.rewards))
    inter = mean_interval(result.interactions.sum(axis=1).astype(float))
    return (f"  {name:<18} steps {steps.mean:8.1f} [{steps.lo:7.1f}, {steps.hi:7.1f}]   "
            f"reward {reward.mean:8.1f} [{reward.lo:7.1f}, {reward.hi:7.1f}]   "
            f"interactions/run {inter.mean:7.1f} [{inter.lo:6.1f}, {inter.hi:6.1f}]")


def _runs(result) -> str:
    """Each run's mean steps over its last 10% of episodes (to compare runs one by one)."""
    return " ".join(f"{m:.1f}" for m in final_means(result.steps))


def run_world(world: str, *, runs: int, episodes: int, seed: int, out: str) -> None:
    env_id, level, _, _ = WORLDS[world]
    started = time.perf_counter()
    state_name, rule_name = f"state-{level}", f"rule-{level}"
    print(f"== {world} ({env_id}): {runs} runs x {episodes} episodes, seed {seed}")
    state = train(env_id, resolve_agent(state_name), runs=runs, episodes=episodes, seed=seed,
                  log=True)
    log = [r for r in state.interaction_log if r["run"] == state.runs[0]]
    quiet = [r for r in state.silence_log if r["run"] == state.runs[0]]
    schema = rdr_advice.loads("", env=env_id).schema
    reference = load_knowledge(level, env_id)
    os.makedirs(out, exist_ok=True)
    print(f"run 0's log: {len(log)} state-based interactions, {len(quiet)} knowledge silences")
    # name -> (silences learnt from, merge the boxes of one action into one rule)
    variants = {"rule-induced": (quiet, True), "rule-induced-boxes": (quiet, False)}
    if quiet:
        variants["rule-no-silences"] = ([], True)
    paths, merged_text = {}, None
    for name, (silences, merge) in variants.items():
        rows = [r["state"] for r in log] + [r["state"] for r in silences]
        actions = [r["advice"] for r in log] + [None] * len(silences)
        induction = induce(rows, actions, schema,
                           config=InduceConfig(max_rules=MAX_RULES, seed=seed, merge=merge))
        if not merge and induction.text == merged_text:
            print(f"{name}: the same {counted(induction.boxes, 'rule')} (one box each): not trained again")
            continue
        merged_text = induction.text if name == "rule-induced" else None
        suffix = name.removeprefix("rule-")
        paths[name] = path = os.path.join(out, f"{world}-{suffix}.rdr")
        induction.kb.save(path)
        report = induction.report
        print(f"{name}: {len(rows)} rows ({len(silences)} silences) -> "
              f"{len(induction.kb.rules)} rules from {induction.boxes} boxes ({path})")
        print("\n".join("  " + line for line in induction.kb.dumps().splitlines()
                        if line.startswith("rule ")))
        for region in induction.silent_regions:
            print(f"  silent ({region.support} rows): {region.condition}")
        silent = ("" if not report.silences else
                  f", silent on {100 * report.silent:.1f}% of its {report.silences} silences")
        print(f"  fidelity to the log {100 * report.fidelity:.1f}% (covers "
              f"{100 * report.covered:.1f}% of it{silent}); state space covered "
              f"{100 * report.space.total:.1f}% ({rule_name}'s file: "
              f"{100 * rdr_advice.testing.coverage(reference).total:.1f}%); same advice as "
              f"{rule_name}'s file on {100 * agreement(induction.kb, reference):.1f}% of "
              "100,000 uniform states")
    if "rule-induced-boxes" in paths:
        merged, boxes = (rdr_advice.load(paths[k], env=env_id)
                         for k in ("rule-induced", "rule-induced-boxes"))
        print(f"rule-induced (merged) and rule-induced-boxes give the same advice on "
              f"{100 * agreement(merged, boxes):.1f}% of 100,000 uniform states")
    if world in SAME_ADVICE:
        control = rdr_advice.loads(SAME_ADVICE[world])
        paths["rule-same-advice"] = path = os.path.join(out, f"{world}-same-advice.rdr")
        control.save(path)
        print(f"rule-same-advice: {len(control.rules)} rules, the same advice as {rule_name}'s "
              f"file on {100 * agreement(control, reference):.1f}% of 100,000 uniform states")
    # where run 0's file and the trainer's differ on the states the trainer met (all runs)
    met = ([r["state"] for r in state.interaction_log]
           + [r["state"] for r in state.silence_log or ()])
    induced_kb = rdr_advice.load(paths["rule-induced"], env=env_id)
    differ = sum(induced_kb.classify(c).action != reference.classify(c).action for c in met)
    print(f"rule-induced differs from {rule_name}'s file on {differ} of the {len(met)} states "
          f"the trainer met in {runs} runs")
    results = {
        name: train(env_id, AgentSpec("rule", level, "informative"), runs=runs,
                    episodes=episodes, seed=seed, rules=path)
        for name, path in paths.items()
    }
    results.update({
        rule_name: train(env_id, resolve_agent(rule_name), runs=runs, episodes=episodes,
                         seed=seed),
        state_name: state,
        "uql": train(env_id, resolve_agent("uql"), runs=runs, episodes=episodes, seed=seed),
    })
    tail = max(1, episodes // 10)
    print(f"last {tail} episodes per run, mean over {runs} runs [95% interval]:")
    for name, result in results.items():
        print(summary(name, result))
    for name, result in results.items():
        print(f"  {name:<18} per run: {_runs(result)}")
    print(f"({time.perf_counter() - started:.0f} s)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--world", choices=sorted(WORLDS), action="append",
                        help="which world (repeat; default both)")
    parser.add_argument("--runs", type=int, help="runs per agent (default 10 / 5)")
    parser.add_argument("--episodes", type=int, help="episodes per run (default 100 / 150)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default=os.path.join("results", "induce"))
    args = parser.parse_args(argv)
    for world in args.world or list(WORLDS):
        _, _, runs, episodes = WORLDS[world]
        run_world(world, runs=args.runs or runs, episodes=args.episodes or episodes,
                  seed=args.seed, out=args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
