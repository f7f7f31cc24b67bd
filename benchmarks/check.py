"""Benchmark: ``rdr-advice check`` of 1,000 and 10,000 rules, and of one rule of many terms.

Goal (issue 14): ``check`` near-linear in the number of rules: the time per rule of 10,000
rules at most 2x that of 1,000 rules measured in the same run (and a few seconds in all on an
idle 2-core machine); one rule of 8,000 ``and`` terms at most 2x the time per term of 1,000.
Files are generated into a temporary folder: flat rule lists (``x > c and y < d``, most of them
shadowed, which is what made verification quadratic) and blocks of a rule with nine exceptions
over ``make_tree.py``'s schema.
``check`` runs in this process (``rdr_advice.cli.main``), best of ``--repeats``.

Run: ``python benchmarks/check.py [--repeats 2]``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import make_tree  # noqa: E402

from rdr_advice.cli import main as cli  # noqa: E402

GOAL_RATIO = 2.0


def flat(n: int) -> str:
    lines = ["features { x: float in [0.0, 1.0]  y: float in [0.0, 1.0] }", "actions { a, b }"]
    lines += [f"rule r{i}: if x > {round(i / n, 6)} and y < {round((i * 7919 % n) / n, 6)} "
              f"then {'ab'[i % 2]}" for i in range(n)]
    return "\n".join(lines) + "\n"


def nested(n: int) -> str:
    """``n`` rules in blocks of ten: each top-level rule has nine exceptions over the benchmark
    schema of ``make_tree.py``, with literals drawn as it draws them."""
    import numpy as np

    rng = np.random.default_rng(7)
    head = make_tree.rdr_text([]).rstrip("\n").split("\n")
    lines = head + [""]
    for k in range(n // 10):
        state = make_tree._random_state(rng)
        for j in range(10):
            lit = make_tree._literal_for(state, rng)
            action = make_tree.ACTIONS[int(rng.integers(0, 4))]
            pad = "" if j == 0 else "    "
            if j == 1:
                lines.append("  except {")
            lines.append(f"{pad}rule r{k}_{j}: if {make_tree.lit_text(lit)} then {action}")
        lines.append("  }")
    return "\n".join(lines) + "\n"


def long_and(n: int) -> str:
    terms = " and ".join(f"x > {i / (2 * n):.6f}" if i % 2 else f"y < {1 - i / (2 * n):.6f}"
                         for i in range(n))
    return ("features { x: float in [0.0, 1.0]  y: float in [0.0, 1.0] }\nactions { a, b }\n"
            f"rule big: if {terms} then a\nrule other: if x < 0.5 then b\n")


def timed_check(path: Path, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            code = cli(["check", str(path)])
        best = min(best, time.perf_counter() - start)
        if code != 0:
            raise SystemExit(f"check {path} failed (exit {code})")
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = [("flat", flat, (1000, 10000), "rule"),
                 ("tree", nested, (1000, 10000), "rule"),
                 ("and", long_and, (1000, 8000), "term")]
        for label, make, sizes, unit in cases:
            per = []
            for n in sizes:
                path = folder / f"{label}{n}.rdr"
                path.write_text(make(n))
                seconds = timed_check(path, args.repeats)
                per.append(seconds / n)
                print(f"check {label:<4} {n:>6,} {unit}s: {seconds:7.2f} s   "
                      f"{seconds / n * 1e3:7.3f} ms per {unit}")
            ratio = per[1] / per[0]
            met = ratio <= GOAL_RATIO
            ok &= met
            print(f"  per-{unit} time, {sizes[1]:,} / {sizes[0]:,}: {ratio:.2f}x   "
                  f"(goal <= {GOAL_RATIO:g}x: {'met' if met else 'missed'})")
    print("all goals met" if ok else "SOME GOALS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
