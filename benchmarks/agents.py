"""Agent steps per second of the batched tabular agents on the vectorised mountain car.

    .venv/bin/python benchmarks/agents.py [--runs 100] [--steps 20000] [--rounds 3]
                                          [--workers 2] [--agents uql,pi-r,...]

For each agent, in the same run:

- *one process*: a batch of ``--runs`` independent runs trained for a budget of ``--steps``
  steps per run (``TabularAgent.train(steps=...)``, so no run waits for another);
- *the machine*: ``--workers`` such batches at once, one per process (one per core, as
  ``rdr-advice experiment --jobs 2`` runs the paper's grid: one batch of R = 100 runs per
  agent), started together behind a barrier; the figure is all their steps over the time from
  the barrier to the last batch's end;
- *one by one*: the same agent with R = 1 (``--single-runs`` runs of ``--steps`` steps each,
  one after the other);
- *start-up*: the one-process rate over the first ``--start-steps`` steps of its training (a
  fresh agent is slower while its users hand over most of their advice and rules are refined:
  this column shows that phase alone).

Figures are agent steps per second in total (runs x steps / seconds; building the agent, e.g.
fitting k-means, is not timed). Rounds are interleaved and each measurement's best round
counts, so a moment of load from other processes does not decide a ratio.

The budget: a paper-scale mountain-car run (500 episodes) takes about 200,000 steps per run
(201,947 on average for bpa-r in a run of the full grid, ``rdr-advice experiment
mountain-car``), so the default 20,000 steps are a tenth of one, start-up included.
``--steps 2000`` measures the start-up alone.

``--beyond-cells`` measures instead the rule agent on the self-driving car with a user's rule
file (``car_beyond_cells.rdr``) whose cell table is beyond ``MAX_CELLS``, against UQL in the
same run, per agent step (goal, issue 14: at most 2x UQL's time per step; R = 5 and 2,000 steps
per run by default).

Goals (issue 4): with R = 100, at least 1,000,000 agent steps per second in total on this
2-core machine (the machine figure), and at least 10x the same agents run one by one (the
one-process figure over the one-by-one figure). Every agent is reported against both; the exit
status is 1 when an agent of ``--goal-agents`` (default: every agent measured) misses one.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import platform
import sys
import time

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

from agents.factory import ClusterConfig, build_tabular_agent  # noqa: E402
from rdr_advice.agent_names import resolve_agent  # noqa: E402

ENV = "rdr_advice/MountainCar-v0"
DEFAULT_AGENTS = ("uql", "pi-r", "pi-r-noppr", "npi-r", "npe-r", "pe-r", "state-half",
                  "rule-half", "bpa-r", "broad-half")
GOAL_RATE = 1_000_000
GOAL_RATIO = 10.0
CLUSTERS = ClusterConfig(n_clusters=24, n_init=1, trainer_steps=500)


def batch_rate(name: str, runs: int, steps: int, seed: int, start_steps: int
               ) -> tuple[float, float]:
    """Agent steps per second of one batch of ``runs`` runs for ``steps`` steps each, and over
    its first ``start_steps`` steps (timed through the training's progress reports, which come
    every 1,000 steps)."""
    agent = build_tabular_agent(ENV, resolve_agent(name), seed=seed, runs=runs,
                                clusters=CLUSTERS)
    reached = {"steps": 0, "at": None}

    def report(increment: int) -> None:
        reached["steps"] += increment
        if reached["at"] is None and reached["steps"] >= start_steps:
            reached["at"] = time.perf_counter()

    try:
        start = time.perf_counter()
        agent.train(steps=steps, progress=report)
        elapsed = time.perf_counter() - start
    finally:
        agent.env.close()
    at = reached["at"] if reached["at"] is not None else start + elapsed
    return runs * steps / elapsed, runs * min(start_steps, steps) / (at - start)


def _batch_worker(name: str, runs: list[int], steps: int, seed: int, barrier, results) -> None:
    # a short untimed run first, as the one-process figure has the one-by-one runs before it:
    # the process-wide caches (the rule-condition parser, imports) are then warm in both
    single_rate(name, 1, min(steps, 500), seed)
    agent = build_tabular_agent(ENV, resolve_agent(name), seed=seed, runs=runs,
                                clusters=CLUSTERS)
    try:
        barrier.wait()
        start = time.perf_counter()  # CLOCK_MONOTONIC: comparable across processes
        agent.train(steps=steps)
        results.put((start, time.perf_counter()))
    finally:
        agent.env.close()


def machine_rate(name: str, runs: int, steps: int, seed: int, workers: int) -> float:
    """Agent steps per second of ``workers`` batches of ``runs`` runs trained at once, one per
    process (distinct run indices, so every batch does its own work)."""
    # spawn, not fork: a forked child can hang on locks its parent held (BLAS, OpenMP)
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(workers)
    results = context.Queue()
    procs = [context.Process(target=_batch_worker,
                             args=(name, list(range(k * runs, (k + 1) * runs)), steps, seed,
                                   barrier, results))
             for k in range(workers)]
    for proc in procs:
        proc.start()
    spans = [results.get(timeout=600) for _ in procs]
    for proc in procs:
        proc.join()
        if proc.exitcode != 0:
            raise SystemExit(f"a worker for {name} failed (exit {proc.exitcode})")
    start = min(s for s, _ in spans)
    end = max(e for _, e in spans)
    return workers * runs * steps / (end - start)


def single_rate(name: str, count: int, steps: int, seed: int) -> float:
    """Agent steps per second of ``count`` runs trained one after the other with R = 1."""
    total = 0.0
    for run in range(count):
        agent = build_tabular_agent(ENV, resolve_agent(name), seed=seed, runs=[run],
                                    clusters=CLUSTERS)
        try:
            start = time.perf_counter()
            agent.train(steps=steps)
            total += time.perf_counter() - start
        finally:
            agent.env.close()
    return count * steps / total


CAR = "rdr_advice/SelfDrivingCar-v0"
CAR_RULES = os.path.join(_HERE, "car_beyond_cells.rdr")
GOAL_BEYOND_CELLS = 2.0


def beyond_cells(runs: int, steps: int, rounds: int, seed: int) -> int:
    """The rule agent on the car with a user's rule file whose cell table is beyond
    ``MAX_CELLS`` (so neither the user nor the agent's knowledge bases are tabulated) against
    UQL, per agent step, in the same run (goal: at most 2x UQL's time per step)."""
    import rdr_advice
    from rdr_advice.cells import MAX_CELLS, cell_index

    user = rdr_advice.load(CAR_RULES)
    cells = cell_index(user.schema, user.compiled.constants).n_cells
    print(f"# {CAR}: R = {runs} x {steps} steps, best of {rounds} rounds; the user's "
          f"{len(user.rules)} rules ({os.path.basename(CAR_RULES)}) cut the states into "
          f"{cells:,} cells (MAX_CELLS {MAX_CELLS:,})")
    best = {"uql": 0.0, "rule": 0.0}
    for _ in range(rounds):
        for name in best:
            agent = build_tabular_agent(CAR, resolve_agent(name), seed=seed, runs=runs,
                                        rules_path=CAR_RULES if name == "rule" else None)
            try:
                start = time.perf_counter()
                agent.train(steps=steps)
                best[name] = max(best[name], runs * steps / (time.perf_counter() - start))
            finally:
                agent.env.close()
    ratio = best["uql"] / best["rule"]
    for name, rate in best.items():
        print(f"{name:<6} {rate:>10,.0f} agent steps/s   {1e6 / rate:>8.1f} us/step")
    ok = ratio <= GOAL_BEYOND_CELLS
    print(f"rule / uql time per step: {ratio:.2f}x   (goal <= {GOAL_BEYOND_CELLS:g}x): "
          f"{'met' if ok else 'missed'}")
    return 0 if ok else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100, help="R of the batch (default 100)")
    parser.add_argument("--steps", type=int, default=20000,
                        help="steps per run (default 20000)")
    parser.add_argument("--start-steps", type=int, default=2000,
                        help="the start-up column's steps (default 2000)")
    parser.add_argument("--single-runs", type=int, default=2,
                        help="runs of R = 1 timed one by one (default 2)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (default 3)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="batches trained at once for the machine figure (default: the "
                             "number of CPUs)")
    parser.add_argument("--agents", default=",".join(DEFAULT_AGENTS),
                        help="comma-separated agent names")
    parser.add_argument("--goal-agents", default=None,
                        help="agents whose goals decide the exit status (default: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--beyond-cells", action="store_true",
                        help="only the rule agent on the car with a rule file beyond the cell "
                             "table limit against UQL (R = 5 unless --runs is given, "
                             "--steps 2000 unless given)")
    args = parser.parse_args(argv)
    if args.beyond_cells:
        explicit = argv if argv is not None else sys.argv[1:]
        runs = args.runs if "--runs" in explicit else 5
        steps = args.steps if "--steps" in explicit else 2000
        return beyond_cells(runs, steps, args.rounds, args.seed)
    names = [n.strip() for n in args.agents.split(",") if n.strip()]
    goal_agents = (set(names) if args.goal_agents is None
                   else {n.strip() for n in args.goal_agents.split(",") if n.strip()})

    print(f"# tabular agents on {ENV}: R = {args.runs} x {args.steps} steps in one process, "
          f"{args.workers} such batches at once (the machine), and R = 1 one by one "
          f"({args.single_runs} x {args.steps} steps); best of {args.rounds} rounds")
    print(f"# {platform.python_implementation()} {platform.python_version()}, "
          f"{os.cpu_count()} CPUs")
    best_batch = {n: 0.0 for n in names}
    best_start = {n: 0.0 for n in names}
    best_machine = {n: 0.0 for n in names}
    best_single = {n: 0.0 for n in names}
    for _ in range(args.rounds):
        for name in names:
            best_single[name] = max(best_single[name],
                                    single_rate(name, args.single_runs, args.steps, args.seed))
            rate, start_rate = batch_rate(name, args.runs, args.steps, args.seed,
                                          args.start_steps)
            best_batch[name] = max(best_batch[name], rate)
            best_start[name] = max(best_start[name], start_rate)
            best_machine[name] = max(best_machine[name],
                                     machine_rate(name, args.runs, args.steps, args.seed,
                                                  args.workers))
    start_label = f"first {args.start_steps:,}"
    print(f"{'agent':<12} {'machine steps/s':>16} {'1 process':>12} {start_label:>12} "
          f"{'R=1':>9} {'ratio':>7} {'scaling':>8}  goals (machine >= {GOAL_RATE:,}/s, "
          f"1 process / R=1 >= {GOAL_RATIO:g}x)")
    failed = []
    for name in names:
        machine, rate, single = best_machine[name], best_batch[name], best_single[name]
        ratio = rate / single if single else float("inf")
        ok_rate, ok_ratio = machine >= GOAL_RATE, ratio >= GOAL_RATIO
        verdict = "met" if ok_rate and ok_ratio else (
            "missed: " + ", ".join(w for w, ok in (("rate", ok_rate), ("ratio", ok_ratio))
                                   if not ok))
        print(f"{name:<12} {machine:>16,.0f} {rate:>12,.0f} {best_start[name]:>12,.0f} "
              f"{single:>9,.0f} {ratio:>6.1f}x {machine / rate:>7.2f}x  {verdict}")
        if name in goal_agents and not (ok_rate and ok_ratio):
            failed.append(name)
    if failed:
        print(f"agents that miss a goal: {', '.join(failed)}")
        return 1
    print("all goals met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
