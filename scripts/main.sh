#!/usr/bin/env bash
# Set up .venv (if needed) and run the main job: a reduced reproduction of the paper's three
# experiments (minutes, not hours). Results, plots and reports go to results/reduced/NAME/ (the full-scale commands write to results/NAME/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-venv.sh
export SDL_VIDEODRIVER=dummy MPLBACKEND=Agg
.venv/bin/rdr-advice check examples/valley.rdr
.venv/bin/rdr-advice experiment mountain-car --runs 10 --episodes 100 --jobs 2 --out results/reduced/mountain-car
.venv/bin/rdr-advice experiment self-driving-car --runs 5 --episodes 60 --jobs 2 --out results/reduced/self-driving-car
.venv/bin/rdr-advice experiment robot --runs 2 --episodes 40 --jobs 2 --out results/reduced/robot
echo
echo "Reports: results/reduced/mountain-car/report.md, results/reduced/self-driving-car/report.md, results/reduced/robot/report.md"
echo "Plots:   results/reduced/*/steps_per_episode.png, reward_per_episode.png, interactions.png, greedy.png, reuse.png, success.png"
echo "Each report opens with the paper's claims, which of them hold at this reduced scale, and"
echo "says plainly which it cannot decide: those marked partly need more runs (its 'What this"
echo "scale decides' line)."
echo "The paper's scale: rdr-advice experiment mountain-car (100 runs x 500 episodes); see docs/results.md"
