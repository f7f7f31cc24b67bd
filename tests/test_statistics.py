"""Means and 95% t intervals over runs (rdr_advice.experiments.statistics)."""

import math

import numpy as np
import pytest

from rdr_advice.errors import ConfigError
from rdr_advice.experiments.statistics import (Interval, convergence_episodes, final_means,
                                               final_window, interval_band, intervals_overlap,
                                               mean_interval, run_means)

#: Student's t, 97.5% quantile with 3 degrees of freedom (printed tables: 3.182)
T_975_DF3 = 3.182446305284263


def test_the_interval_is_the_hand_computed_t_interval():
    values = [1.0, 2.0, 3.0, 4.0]
    mean = 2.5
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / 3)   # ddof 1: sqrt(5/3)
    half = T_975_DF3 * sd / math.sqrt(4)
    got = mean_interval(values)
    assert got.n == 4 and got.exists
    assert got.mean == pytest.approx(2.5)
    assert (got.lo, got.hi) == pytest.approx((mean - half, mean + half), rel=1e-9)
    assert (got.lo, got.hi) == pytest.approx((0.4457397, 4.5542603), abs=1e-6)
    assert got.to_json() == {"mean": 2.5, "ci95": [0.44574, 4.55426]}


def test_one_run_has_no_interval_and_none_is_invented():
    got = mean_interval([271.5])
    assert got == Interval(271.5, 271.5, 271.5, 1)
    assert not got.exists
    assert got.to_json() == {"mean": 271.5, "ci95": [271.5, 271.5]}


def test_runs_that_agree_have_an_interval_of_width_zero():
    got = mean_interval([1000.0, 1000.0, 1000.0])
    assert (got.lo, got.hi, got.exists) == (1000.0, 1000.0, True)


@pytest.mark.parametrize("values, message", [
    ([], "no runs"),
    ([1.0, float("nan")], "NaN or infinity"),
    ([1.0, float("inf")], "NaN or infinity"),
    ([[1.0, 2.0]], "one value per run"),
], ids=["empty", "nan", "inf", "matrix"])
def test_bad_values_are_clear_errors(values, message):
    with pytest.raises(ConfigError, match=message):
        mean_interval(values)


def test_a_band_is_the_interval_of_every_column():
    rng = np.random.default_rng(3)
    matrix = rng.normal(size=(5, 7))
    mean, lo, hi = interval_band(matrix)
    for j in range(7):
        one = mean_interval(matrix[:, j])
        assert (mean[j], lo[j], hi[j]) == pytest.approx((one.mean, one.lo, one.hi))
    mean, lo, hi = interval_band(matrix[:1])          # one run: no band
    assert np.array_equal(lo, mean) and np.array_equal(hi, mean)


def test_a_band_can_omit_runs_without_a_value():
    matrix = np.array([[1.0, np.nan, 5.0, np.nan],
                       [2.0, np.nan, np.nan, np.nan],
                       [3.0, 4.0, np.nan, np.nan]])
    mean, lo, hi = interval_band(matrix, nan_policy="omit")
    first = mean_interval([1.0, 2.0, 3.0])
    assert (mean[0], lo[0], hi[0]) == pytest.approx((first.mean, first.lo, first.hi))
    assert (mean[1], lo[1], hi[1]) == (4.0, 4.0, 4.0)   # one value: no interval
    assert (mean[2], lo[2], hi[2]) == (5.0, 5.0, 5.0)
    assert all(math.isnan(v) for v in (mean[3], lo[3], hi[3]))  # no value at all
    with pytest.raises(ConfigError, match="NaN"):
        interval_band(matrix)


@pytest.mark.parametrize("episodes, window", [(1, 1), (3, 1), (10, 1), (15, 1), (20, 2),
                                              (100, 10), (500, 50), (509, 50)])
def test_the_final_performance_is_the_last_tenth_of_the_episodes(episodes, window):
    assert final_window(episodes) == window


@pytest.mark.parametrize("bad", [0, -5, 2.5, True, "10"])
def test_a_bad_episode_count_is_refused(bad):
    with pytest.raises(ConfigError, match="episodes must be a positive integer"):
        final_window(bad)


def test_final_and_whole_run_means_are_per_run():
    matrix = np.array([np.arange(1, 21), np.full(20, 7)], dtype=float)
    assert final_means(matrix).tolist() == [19.5, 7.0]     # the last 2 of 20 episodes
    assert run_means(matrix).tolist() == [10.5, 7.0]


def test_convergence_is_the_first_episode_90_percent_of_the_way_to_the_final_level():
    # 20 episodes: a 2-episode moving average; start 0, final 10, target 9
    learns = [0.0] * 5 + [10.0] * 15
    flat = [5.0] * 20
    worse = [5.0] * 10 + [1.0] * 10
    assert convergence_episodes(np.array([learns, flat, worse])).tolist() == [7.0, 2.0, 2.0]
    with pytest.raises(ConfigError, match="fraction"):
        convergence_episodes(np.array([learns]), fraction=0.0)


def test_touching_intervals_overlap():
    a, b, c = Interval(1, 0, 2, 3), Interval(3, 2, 4, 3), Interval(5, 4.5, 6, 3)
    assert intervals_overlap(a, b) and intervals_overlap(b, a)
    assert not intervals_overlap(a, c) and not intervals_overlap(c, a)
