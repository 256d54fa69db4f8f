"""Tests of teleop_sanfis.quadrature: exactness, convergence order, agreement with scipy."""

import numpy as np
import pytest
import scipy.integrate

from teleop_sanfis.quadrature import QUADRATURE_RULES, RunningIntegral, check_rule, cumulative, integrate, weights

H = 0.37            # deliberately not a "nice" spacing
T0 = 0.3            # and an off-origin start


def _grid(n, h=H):
    return T0 + h * np.arange(n)


def _poly_integral(degree, t_end):
    """Integral of t**degree over [T0, t_end]."""
    return (t_end ** (degree + 1) - T0 ** (degree + 1)) / (degree + 1)


# degree the rule integrates exactly, and the smallest point count where that holds
EXACT_DEGREE = {"rectangle": 0, "trapezoid": 1, "simpson13": 3, "simpson38": 3}


@pytest.mark.parametrize("rule", QUADRATURE_RULES)
@pytest.mark.parametrize("n", range(3, 16))
def test_exact_up_to_rule_degree_and_not_beyond(rule, n):
    t = _grid(n)
    degree = EXACT_DEGREE[rule]
    for p in range(degree + 1):
        assert integrate(t**p, H, rule) == pytest.approx(_poly_integral(p, t[-1]),
                                                         rel=1e-12, abs=1e-12)
    # the next degree is not exact: the test would notice a rule silently upgraded/downgraded
    p = degree + 1
    assert abs(integrate(t**p, H, rule) - _poly_integral(p, t[-1])) > 1e-8


@pytest.mark.parametrize("rule", ["simpson13", "simpson38"])
def test_two_points_fall_back_to_trapezoid(rule):
    y = np.array([1.0, 3.0])
    assert integrate(y, H, rule) == pytest.approx(2.0 * H)
    np.testing.assert_allclose(weights(2, H, rule), [H / 2, H / 2])


@pytest.mark.parametrize("rule", QUADRATURE_RULES)
@pytest.mark.parametrize("n", range(1, 25))
def test_weights_sum_to_interval_length_and_are_nonnegative(rule, n):
    w = weights(n, H, rule)
    assert w.shape == (n,)
    assert w.sum() == pytest.approx((n - 1) * H, rel=1e-13, abs=1e-15)
    assert np.all(w >= 0.0)


def test_known_weight_patterns():
    np.testing.assert_allclose(weights(5, 3.0, "simpson13"), [1, 4, 2, 4, 1])
    np.testing.assert_allclose(weights(4, 8.0, "simpson38"), [3, 9, 9, 3])
    np.testing.assert_allclose(weights(7, 8.0, "simpson38"), [3, 9, 9, 6, 9, 9, 3])
    # even point count: Simpson 1/3 on the first intervals, one 3/8 panel at the end
    np.testing.assert_allclose(weights(6, 24.0, "simpson13"),
                               [8, 32, 8 + 9, 27, 27, 9])
    np.testing.assert_allclose(weights(4, 1.0, "rectangle"), [1, 1, 1, 0])
    np.testing.assert_allclose(weights(4, 2.0, "trapezoid"), [1, 2, 2, 1])


@pytest.mark.parametrize("rule", QUADRATURE_RULES)
def test_integrate_is_weights_dot_samples_along_any_axis(rule):
    rng = np.random.default_rng(4)
    y = rng.normal(size=(3, 11))
    expected = y @ weights(11, H, rule)
    np.testing.assert_allclose(integrate(y, H, rule), expected)
    np.testing.assert_allclose(integrate(y.T, H, rule, axis=0), expected)
    assert isinstance(integrate(y[0], H, rule), float)


@pytest.mark.parametrize("n", [3, 5, 9, 21, 51])
def test_simpson13_matches_scipy_for_odd_point_counts(n):
    y = np.exp(np.sin(3.0 * _grid(n)))
    assert integrate(y, H, "simpson13") == pytest.approx(scipy.integrate.simpson(y, dx=H),
                                                         rel=1e-13)


@pytest.mark.parametrize("n", [4, 6, 10, 22, 52])
def test_simpson13_even_count_differs_from_scipy_only_at_order_h4(n):
    # scipy closes an even count with Cartwright's parabola on the last interval; we use
    # one Simpson 3/8 panel. Both are O(h^4); ours is exact for cubics, scipy's is not.
    h = 1.0 / (n - 1)
    t = np.linspace(0.0, 1.0, n)
    y = np.exp(t)
    exact = np.e - 1.0
    ours, theirs = integrate(y, h, "simpson13"), scipy.integrate.simpson(y, dx=h)
    assert abs(ours - exact) < 0.05 * h**4
    assert abs(theirs - exact) < 0.5 * h**4
    cubic = t**3
    assert integrate(cubic, h, "simpson13") == pytest.approx(0.25, rel=1e-13)
    assert abs(scipy.integrate.simpson(cubic, dx=h) - 0.25) > 1e-10


def test_trapezoid_cumulative_matches_scipy():
    y = np.cos(_grid(17))
    np.testing.assert_allclose(cumulative(y, H, "trapezoid"),
                               scipy.integrate.cumulative_trapezoid(y, dx=H, initial=0.0),
                               rtol=1e-13, atol=1e-15)


def test_simpson13_cumulative_matches_scipy_at_even_steps():
    y = np.exp(np.sin(_grid(23)))
    ours = cumulative(y, H, "simpson13")
    theirs = scipy.integrate.cumulative_simpson(y, dx=H, initial=0.0)
    np.testing.assert_allclose(ours[0::2], theirs[0::2], rtol=1e-13)
    # at odd steps scipy uses a parabola per interval, we close with a 3/8 panel
    assert not np.allclose(ours[3::2], theirs[3::2], rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("rule", QUADRATURE_RULES)
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, 7, 8, 13, 14])
def test_cumulative_equals_integral_of_each_prefix_and_running_updates(rule, n):
    rng = np.random.default_rng(n)
    y = rng.normal(size=n)
    running = cumulative(y, H, rule)
    prefix = [integrate(y[:k + 1], H, rule) for k in range(n)]
    np.testing.assert_allclose(running, prefix, rtol=1e-12, atol=1e-14)
    accumulator = RunningIntegral(H, rule)
    stepwise = [accumulator.update(v) for v in y]
    np.testing.assert_allclose(stepwise, prefix, rtol=1e-12, atol=1e-14)
    assert accumulator.n_samples == n


@pytest.mark.parametrize("rule", QUADRATURE_RULES)
def test_running_integral_of_vector_signal_and_reset(rule):
    rng = np.random.default_rng(7)
    y = rng.normal(size=(9, 2))
    accumulator = RunningIntegral(H, rule)
    stepwise = np.array([accumulator.update(v) for v in y])
    np.testing.assert_allclose(stepwise, cumulative(y, H, rule, axis=0), rtol=1e-12,
                               atol=1e-14)
    accumulator.reset()
    assert accumulator.update(1.0) == 0.0
    assert accumulator.n_samples == 1


def _observed_order(rule, f, exact, a, b, counts):
    errors, spacings = [], []
    for n in counts:
        t = np.linspace(a, b, n)
        h = (b - a) / (n - 1)
        errors.append(abs(integrate(f(t), h, rule) - exact))
        spacings.append(h)
    return np.polyfit(np.log(spacings), np.log(errors), 1)[0]


@pytest.mark.parametrize("rule, counts, order", [
    ("trapezoid", [11, 21, 41, 81], 2.0),
    ("simpson13", [11, 21, 41, 81], 4.0),      # odd counts: pure Simpson 1/3
    ("simpson13", [12, 22, 42, 82], 4.0),      # even counts: 3/8 end panel keeps O(h^4)
    ("simpson38", [13, 25, 49, 97], 4.0),
    ("simpson38", [12, 24, 48, 96], 4.0),      # N mod 3 == 2: one 1/3 panel at the end
])
def test_convergence_order_on_sin_over_zero_pi(rule, counts, order):
    observed = _observed_order(rule, np.sin, 2.0, 0.0, np.pi, counts)
    assert observed == pytest.approx(order, abs=0.15)


def test_rectangle_is_first_order_but_equals_trapezoid_for_sin_on_zero_pi():
    observed = _observed_order("rectangle", np.exp, np.e - 1.0, 0.0, 1.0, [11, 21, 41, 81])
    assert observed == pytest.approx(1.0, abs=0.1)
    # sin vanishes at both ends, so the left Riemann sum is the trapezoid sum there
    t = np.linspace(0.0, np.pi, 21)
    h = np.pi / 20
    assert integrate(np.sin(t), h, "rectangle") == pytest.approx(
        integrate(np.sin(t), h, "trapezoid"), rel=1e-13)


def test_simpson_alias():
    y = np.arange(7.0) ** 2
    assert integrate(y, 0.5, "simpson") == integrate(y, 0.5, "simpson13")
    assert integrate(y, 0.5, "Simpson_1/3") == integrate(y, 0.5, "simpson13")


def test_check_rule_gives_the_canonical_name_of_every_alias():
    assert [check_rule(r) for r in QUADRATURE_RULES] == list(QUADRATURE_RULES)
    assert check_rule("Simpson") == check_rule("simpson 1/3") == "simpson13"
    assert check_rule("Simpson_3/8") == "simpson38"
    assert check_rule("trapz") == "trapezoid" and check_rule("left") == "rectangle"
    for bad in ("midpoint", None, 3):
        with pytest.raises(ValueError, match="rule must be one of"):
            check_rule(bad)


@pytest.mark.parametrize("call, match", [
    (lambda: weights(5, 1.0, "midpoint"), "rule"),
    (lambda: weights(5, 1.0, None), "rule"),
    (lambda: weights(0, 1.0), "n"),
    (lambda: weights(2.5, 1.0), "n"),
    (lambda: weights(True, 1.0), "n"),
    (lambda: weights(5, 0.0), "h"),
    (lambda: weights(5, -1.0), "h"),
    (lambda: weights(5, np.nan), "h"),
    (lambda: weights(5, "a"), "h"),
    (lambda: integrate([1.0, np.nan, 2.0], 1.0), "y"),
    (lambda: integrate([], 1.0), "y"),
    (lambda: integrate(3.0, 1.0), "y"),
    (lambda: cumulative([1.0, np.inf], 1.0), "y"),
    (lambda: RunningIntegral(0.0), "h"),
    (lambda: RunningIntegral(1.0, "gauss"), "rule"),
])
def test_bad_input_raises_value_error_naming_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_running_integral_rejects_bad_samples():
    accumulator = RunningIntegral(0.1)
    accumulator.update([1.0, 2.0])
    with pytest.raises(ValueError, match="shape"):
        accumulator.update(1.0)
    with pytest.raises(ValueError, match="finite"):
        accumulator.update([np.nan, 1.0])
