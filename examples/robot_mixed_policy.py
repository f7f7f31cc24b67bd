"""How often does the trainer's advice, mixed with random actions, reach the arena's target?

In the [SEN] arena the robot drives straight by reflex and decides only where a sensor sees an
obstacle; the trainer (the planner) reaches the target from the start in 174 world steps over
about 60 decisions. A non-persistent agent (``npi-r``) executes the trainer's action on the
decisions the trainer is available for (47.3%, 94.9% accurate) and its own epsilon-greedy
action elsewhere; early in training epsilon is near 1 (x0.99 per episode from 1.0), so its own
actions are random. If a success needs most of the path's decisions right, then advice on half
of them, interleaved with random ones, rarely reaches the target, and the advice gives the DQN
few of the +1,000 rewards it could learn from.

This script measures exactly that, with no learning at all: per availability, episodes of the
policy "the trainer's (noisy) action with probability availability, else a uniformly random
action", and the share of them that reach the target within the 300-step limit.

    .venv/bin/python examples/robot_mixed_policy.py [--episodes 100] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

from agents.dqn import ROBOT_SETUPS, make_robot_env
from rdr_advice.advice import States
from rdr_advice.users.robot_oracle import RobotOracle

AVAILABILITIES = (0.0, 0.25, 0.47316, 0.75, 0.9, 1.0)
ACCURACY = 0.94870  # the realistic informative user of [NCA] Table 1


def success_rate(availability: float, episodes: int, rng: np.random.Generator) -> tuple:
    """(share of episodes reaching the target, mean reward per episode, mean decisions)."""
    env = make_robot_env(ROBOT_SETUPS["paper"])
    try:
        oracle = RobotOracle([env])
        n_actions = int(env.action_space.n)
        one = States(1)
        reached, rewards, decisions = 0, [], []
        for episode in range(episodes):
            env.reset(seed=int(rng.integers(2**31)))
            total, done, steps = 0.0, False, 0
            while not done:
                u = rng.random(3)
                if u[0] < availability:
                    action = int(oracle.actions(one)[0])
                    if u[1] >= ACCURACY:  # a wrong action: uniform over the others
                        other = min(int(u[2] * (n_actions - 1)), n_actions - 2)
                        action = other + (other >= action)
                else:
                    action = min(int(u[2] * n_actions), n_actions - 1)
                _, reward, terminated, truncated, info = env.step(action)
                total += reward
                steps += 1
                done = terminated or truncated
                reached += bool(info.get("reached"))
            rewards.append(total)
            decisions.append(steps)
        return reached / episodes, float(np.mean(rewards)), float(np.mean(decisions))
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"arena, trainer accuracy {ACCURACY}, {args.episodes} episodes per availability, "
          f"seed {args.seed}")
    print("availability  reached target  reward/episode  decisions/episode")
    for availability in AVAILABILITIES:
        share, reward, decisions = success_rate(availability, args.episodes, rng)
        print(f"{availability:12.3f}  {100 * share:13.0f}%  {reward:14.0f}  {decisions:17.1f}")


if __name__ == "__main__":
    main()
