"""examples/noppr_stuck.py end to end at a tiny scale (12 runs x 40 episodes, seed 0), through
its command line: the classification, the counts, the loops, the causal tests, the readings and
the plot must agree with one another (docs/results.md, "PI-R without PPR: what sticks")."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "examples" / "noppr_stuck.py"
RUNS, EPISODES, STARTS = 12, 40, 10

pytestmark = pytest.mark.slow


def _load():
    spec = importlib.util.spec_from_file_location("noppr_stuck", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def example():
    return _load()


@pytest.fixture(scope="module")
def ran(example, tmp_path_factory):
    plot = tmp_path_factory.mktemp("plot") / "noppr-stuck.png"
    report = example.main(["--runs", str(RUNS), "--episodes", str(EPISODES), "--starts",
                           str(STARTS), "--plot", str(plot)])
    return report, plot


def test_the_runs_are_classified_by_their_final_window(ran):
    report, _ = ran
    assert report.window == 4
    assert report.final.shape == (RUNS,)
    np.testing.assert_array_equal(report.stuck, report.final >= 990)
    np.testing.assert_array_equal(report.sticking, report.capped_final > 0)
    assert np.all(report.capped_final <= report.window)
    assert not np.any(report.stuck & ~report.sticking)  # a stuck run is a sticking one
    assert report.sticking.sum() == 2 and report.stuck.sum() == 0


def test_entry_counts_are_consistent(ran):
    report, _ = ran
    assert np.all(report.entries_per_run > 0)
    assert np.all(report.wrong_per_run <= report.entries_per_run)
    assert np.all(report.wrong_in_trap <= np.minimum(report.wrong_per_run, 4))
    table = report.configurations
    assert sum(row[1] for row in table) == RUNS
    assert sum(row[2] for row in table) == int(report.sticking.sum())
    assert all(len(row[0]) == 4 for row in table)


def test_the_loops_of_stuck_episodes_lie_in_the_four_cells(ran):
    report, _ = ran
    loops = report.training_loops
    assert loops["episodes"] == int(report.capped_final.sum())
    assert loops["runs"] == int(report.sticking.sum())
    assert loops["in the four cells"] == 1.0 and loops["on cells holding advice"] == 1.0
    replayed = report.replay_loops
    assert replayed["stuck starts"] == round(report.replay_stuck.sum() * STARTS)
    assert replayed["in the four cells"] == 1.0
    assert abs(replayed["x centre"] - (-0.48)) < 0.01 and replayed["max |v|"] < 0.007
    # every run that sticks in training sticks in the replay of its final policy
    assert np.all(report.replay_stuck[report.sticking] > 0)


def test_the_causal_tests_point_at_the_four_cells(ran):
    report, _ = ran
    tests = {t.name[:3]: t for t in report.causal}
    assert set(tests) == {"(a)", "(b)", "(c)", "(d)", "(e)", "(f)", "(g)"}
    assert tests["(b)"].before == 2 and tests["(b)"].after == 0
    assert tests["(c)"].runs == RUNS - 2 and tests["(c)"].after == tests["(c)"].runs
    assert tests["(d)"].after == tests["(d)"].runs
    assert tests["(f)"].after == 0 and tests["(f)"].share_after == 0.0
    assert tests["(g)"].after > tests["(g)"].before
    for name in ("(e)", "(f)", "(g)"):  # trained from the same as-built figures
        assert tests[name].before == int(report.sticking.sum())


def test_every_reading_is_trained_and_reported(ran, example):
    report, _ = ran
    assert [r.name for r in report.readings] == list(example.READINGS)
    by_name = {r.name: r for r in report.readings}
    assert by_name["as built"].sticking == int(report.sticking.sum())
    assert by_name["as built"].final.mean == pytest.approx(report.final.mean())
    readvise = by_name["user re-advises covered cells"]
    assert readvise.capped == 0.0 and readvise.interactions > 10 * by_name["as built"].interactions
    for r in report.readings:
        assert r.final.lo <= r.final.mean <= r.final.hi and 0 <= r.stuck <= r.sticking <= RUNS


def test_the_plot_is_written(ran):
    report, plot = ran
    assert report.plot == plot
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 20_000
    stuck_run, free_run = report.plotted["runs"]
    assert report.sticking[stuck_run] and not report.sticking[free_run]
    assert report.plotted["steps"][stuck_run] == 1000
    assert report.plotted["steps"][free_run] < 1000


def test_the_trap_cells_table_keeps_them_empty_or_full(example):
    from rdr_advice.advice import States

    full = example.TrapCellsTable(3, 400, 3, fill=True)
    for cell, action in zip(example.TRAP_CELLS, example.TRAP_ACTIONS):
        assert np.all(full.table[:, cell] == action)
    empty = example.TrapCellsTable(3, 400, 3, fill=False)
    keys = np.array([example.TRAP_CELLS[0], 5, example.TRAP_CELLS[3]])
    empty.record([0, 1, 2], States(3, key=keys), np.array([0, 1, 2]))
    assert empty.table[1, 5] == 1
    assert np.all(empty.table[:, list(example.TRAP_CELLS)] == -1)


@pytest.mark.parametrize("argv, message", [
    (["--runs", "0"], "--runs must be at least 1, got 0"),
    (["--episodes", "0"], "--episodes must be at least 1, got 0"),
    (["--seed", "-1"], "--seed must be non-negative, got -1"),
    (["--env", "CartPole-v1"], "invalid choice: 'CartPole-v1'"),
], ids=["no runs", "no episodes", "negative seed", "another env"])
def test_bad_arguments_are_refused(example, argv, message, capsys):
    with pytest.raises(SystemExit):
        example.main(argv)
    assert message in capsys.readouterr().err


def test_the_analysis_refuses_an_env_that_is_not_a_mountain_car(example):
    from rdr_advice.errors import ConfigError

    with pytest.raises(ConfigError, match="the analysis runs on rdr_advice/MountainCar-v0 or "):
        example.run(example.StuckConfig(env="rdr_advice/SelfDrivingCar-v0", plot=None))
