"""Monte Carlo intervals: coverage, missing values, paired differences, bootstrap."""

import numpy as np
import pytest

from repro_core.stats import bootstrap_interval, minimal_detectable_difference, paired_difference, t_interval


def test_t_interval_covers_the_mean_at_its_nominal_rate():
    rng = np.random.default_rng(0)
    hits = sum(s.low <= 1.0 <= s.high for s in (t_interval(rng.normal(1.0, 2.0, size=30)) for _ in range(400)))
    assert 0.92 <= hits / 400 <= 0.98


def test_t_interval_refuses_diverged_runs_unless_told_to_drop_them():
    with pytest.raises(ValueError, match="NaN"):
        t_interval([1.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="at least 2"):
        t_interval([1.0])
    s = t_interval([1.0, np.inf, 3.0, np.nan], missing="drop")
    assert (s.n, s.n_missing, s.mean) == (2, 2, 2.0) and s.low < 2.0 < s.high
    one = t_interval([5.0, np.nan], missing="drop")
    assert one.mean == 5.0 and one.low is None and one.as_bounds()["high"] is None
    assert t_interval([np.nan], missing="drop").mean is None


def test_layouts_of_the_two_papers_results_files():
    s = t_interval([1.0, 2.0, 3.0])
    assert s.as_dict() == {"mean": 2.0, "ci95": [s.low, s.high], "std": 1.0, "n": 3}
    assert s.as_bounds() == {"mean": 2.0, "low": s.low, "high": s.high, "std": 1.0, "n": 3, "n_missing": 0}


def test_paired_difference_removes_the_common_part():
    rng = np.random.default_rng(1)
    common = rng.normal(0, 10, size=50)
    d = paired_difference(common + 0.5, common)
    assert d.low == pytest.approx(0.5) and d.high == pytest.approx(0.5)
    with pytest.raises(ValueError, match="equal lengths"):
        paired_difference([1, 2], [1])


def test_bootstrap_is_reproducible_and_close_to_t_for_normal_data():
    x = np.random.default_rng(2).normal(3.0, 1.0, size=200)
    a = bootstrap_interval(x, np.random.default_rng(5))
    b = bootstrap_interval(x, np.random.default_rng(5))
    t = t_interval(x)
    assert (a.low, a.high) == (b.low, b.high)
    assert a.low == pytest.approx(t.low, abs=0.05) and a.high == pytest.approx(t.high, abs=0.05)
    with pytest.raises(TypeError, match="Generator"):
        bootstrap_interval(x, 5)


def test_paired_bootstrap_of_a_ratio_of_means():
    rng = np.random.default_rng(3)
    b = rng.uniform(2.0, 4.0, size=60)
    a = 0.1 * b + rng.normal(0, 0.01, size=60)
    reduction = bootstrap_interval((a, b), np.random.default_rng(0), paired=True,
                                   statistic=lambda x, y, axis=-1: 1 - x.mean(axis) / y.mean(axis))
    assert reduction.low < 0.9 < reduction.high and reduction.high - reduction.low < 0.01


def test_minimal_detectable_difference_matches_the_paired_t_test_power():
    # n = 10, sd 1: a paired t-test has 80 % power at a true difference of about 0.994
    assert minimal_detectable_difference(1.0, 10) == pytest.approx(0.994, abs=0.005)
    assert minimal_detectable_difference(2.0, 10) == pytest.approx(2 * 0.994, abs=0.01)
    assert minimal_detectable_difference(0.0, 5) == 0.0
    with pytest.raises(ValueError, match="n must be an integer >= 2"):
        minimal_detectable_difference(1.0, 1)
    with pytest.raises(ValueError, match="power"):
        minimal_detectable_difference(1.0, 5, power=1.0)
