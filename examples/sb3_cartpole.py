"""stable-baselines3's DQN on gymnasium's CartPole-v1, with and without a trainer's rules.

The trainer knows the rules of ``examples/cartpole.rdr`` (push the way the pole leans, unless
it is already swinging back) and is there on half of the steps it is asked; the advised DQN keeps
each rule it is handed (``RuleAdvice``) and follows the kept rules with PPR's probability (0.8,
-0.05 per episode). The plain DQN has the same hyperparameters and seeds. Printed per agent:
the mean length of the first 50 training episodes, the interactions, and the mean return of
10 greedy episodes after training (the agent alone, no advice), each as a mean over seeds.

    .venv/bin/python examples/sb3_cartpole.py --steps 20000 --seeds 3

Needs the ``sb3`` extra (``pip install 'rdr-advice[sb3]'``); docs/agents.md shows a run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium
import numpy as np
from stable_baselines3 import DQN
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

import rdr_advice
from rdr_advice.integrations.sb3 import AdvisedDQN
from rdr_advice.users import RuleUser, UserProfile

RULES = Path(__file__).with_name("cartpole.rdr")

#: the DQN's hyperparameters (rl-zoo's CartPole-v1 set, shortened)
DQN_ARGS = dict(learning_rate=2.3e-3, batch_size=64, buffer_size=100_000, learning_starts=1000,
                gamma=0.99, target_update_interval=10, train_freq=256, gradient_steps=128,
                exploration_fraction=0.16, exploration_final_eps=0.04,
                policy_kwargs=dict(net_arch=[256, 256]), verbose=0)


def train(advised: bool, steps: int, seed: int) -> dict:
    env = Monitor(gymnasium.make("CartPole-v1"))
    if advised:
        trainer = RuleUser(rdr_advice.load(RULES), UserProfile(accuracy=1.0, availability=0.5))
        model = AdvisedDQN("MlpPolicy", env, user=trainer, schema=trainer.kb.schema, seed=seed,
                           **DQN_ARGS)
    else:
        model = DQN("MlpPolicy", env, seed=seed, **DQN_ARGS)
    start = time.perf_counter()
    model.learn(steps)
    seconds = time.perf_counter() - start
    lengths = env.get_episode_lengths()
    greedy, _ = evaluate_policy(model, Monitor(gymnasium.make("CartPole-v1")),
                                n_eval_episodes=10, deterministic=True)
    return {"first50": float(np.mean(lengths[:50])), "episodes": len(lengths),
            "interactions": getattr(model, "interactions", 0),
            "reuses": getattr(model, "reuses", 0), "greedy": float(greedy), "seconds": seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    print(f"CartPole-v1, {args.steps} steps, seeds 0..{args.seeds - 1} (means over seeds)")
    print("| agent | first 50 episodes: mean length | interactions | reuses | "
          "greedy return after training | seconds |")
    print("|---|---|---|---|---|---|")
    for advised in (False, True):
        runs = [train(advised, args.steps, seed) for seed in range(args.seeds)]
        mean = {key: float(np.mean([r[key] for r in runs])) for key in runs[0]}
        print(f"| {'AdvisedDQN (rules)' if advised else 'DQN'} | {mean['first50']:.1f} | "
              f"{mean['interactions']:.1f} | {mean['reuses']:.0f} | {mean['greedy']:.1f} | "
              f"{mean['seconds']:.0f} |")


if __name__ == "__main__":
    main()
