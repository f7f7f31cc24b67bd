"""Why an advised agent's own greedy policy fails on mountain car, and the experiment that decides it.

With Q initialised to 0 and a reward of -1 per step, an action looks better the less it has
been tried: its value has been lowered fewer times. An agent that follows stored advice on most
steps (PPR with a constant psi of 0.8) tries the advised action most, so its greedy policy picks
the *other* actions wherever advice was followed, and fails. If that is the cause, starting Q
at -10 (the value every action has in the long run, -1 / (1 - gamma) with gamma 0.9) should
let the advised agent's greedy policy solve the task, while unassisted Q-learning, which needs
the optimism to explore, should stop solving it.

    .venv/bin/python examples/greedy_optimism.py [--runs 10] [--episodes 300]

Prints, per agent and initial Q, the mean steps of the last 10% of training episodes, the
greedy evaluation episodes' steps (every 50 episodes; 1,000 is the limit: not solved) and the
steps per run.
"""

from __future__ import annotations

import argparse
import dataclasses

from agents.factory import build_tabular_agent
from agents.tabular import paper_config
from rdr_advice.agent_names import resolve_agent
from rdr_advice.ppr import PPRConfig

MOUNTAIN_CAR = "rdr_advice/MountainCar-v0"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args()
    tail = max(1, args.episodes // 10)
    print(f"{args.runs} runs x {args.episodes} episodes, PPR constant psi 0.8, seed {args.seed}")
    for key in ("pi-o", "uql"):
        for q_init in (0.0, -10.0):
            config = dataclasses.replace(paper_config(MOUNTAIN_CAR), q_init=q_init)
            agent = build_tabular_agent(MOUNTAIN_CAR, resolve_agent(key), seed=args.seed,
                                        runs=args.runs, config=config,
                                        ppr=PPRConfig(schedule="constant"))
            result = agent.train(args.episodes, greedy_every=50)
            greedy = ", ".join(f"{s:.0f}" for s in result.greedy_steps.mean(axis=0))
            print(f"{key:>5} Q0 = {q_init:>5}: last {tail} episodes "
                  f"{result.steps[:, -tail:].mean():6.1f} steps; greedy after "
                  f"{', '.join(map(str, result.greedy_at))}: {greedy}; "
                  f"{result.steps.sum(axis=1).mean():,.0f} steps per run")


if __name__ == "__main__":
    main()
