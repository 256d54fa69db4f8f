"""Smoothing signal models (7)-(8), (25): eigenvalues, symbolic = numeric, validation."""

import numpy as np
import pytest
import sympy as sp

from nlos_repro import smoothing


def _eig(coeffs, m):
    A, _ = smoothing.companion_matrices(coeffs, m)
    return np.sort_complex(np.linalg.eigvals(A))


def test_order_zero_is_scalar_gain():
    A, M = smoothing.companion_matrices([0.7], 3)
    np.testing.assert_allclose(A, 0.7 * np.eye(3))
    np.testing.assert_allclose(M, np.eye(3))


def test_known_eigenvalues_order_one():
    # z^2 - 0.5 z - 0.5 = (z - 1)(z + 0.5), each with multiplicity m
    np.testing.assert_allclose(_eig([0.5, 0.5], 2), np.sort_complex(np.array([-0.5, -0.5, 1.0, 1.0], dtype=complex)),
                               atol=1e-12)


def test_paper_coefficients_have_unit_eigenvalue():
    ev = _eig([0.4, 0.3, 0.2, 0.1], 3)
    assert np.sum(np.abs(ev - 1.0) < 1e-9) == 3  # one per sensor channel
    assert smoothing.spectral_radius(smoothing.companion_matrices([0.4, 0.3, 0.2, 0.1], 3)[0]) == pytest.approx(1.0)


def test_scaled_coefficients_are_stable():
    a = 0.95 * np.array([0.4, 0.3, 0.2, 0.1])
    rho = smoothing.spectral_radius(smoothing.companion_matrices(a, 3)[0])
    assert 0.95 < rho < 1.0
    # the dominant root solves 1 = sum a_i z^-(i+1)
    assert np.sum(a * rho ** -np.arange(1, 5)) == pytest.approx(1.0, rel=1e-10)


def test_characteristic_polynomial_at_one_is_one_minus_sum():
    A, _, a = smoothing.smoothing_expr(3, 1)
    z = sp.Symbol("z")
    assert sp.simplify((z * sp.eye(4) - A).det().subs(z, 1) - (1 - sum(a))) == 0


def test_symbolic_equals_numeric():
    A_sym, M_sym, a = smoothing.smoothing_expr(3, 3)
    vals = [0.38, 0.285, 0.19, 0.095]
    A_num, M_num = smoothing.companion_matrices(vals, 3)
    np.testing.assert_allclose(np.array(A_sym.subs(dict(zip(a, vals))), dtype=float), A_num)
    np.testing.assert_allclose(np.array(M_sym, dtype=float), M_num)
    assert A_num.shape == (12, 12) and M_num.shape == (12, 3)
    # structure: first block row a_i I_3, identity blocks below the diagonal
    np.testing.assert_allclose(A_num[:3, 3:6], 0.285 * np.eye(3))
    np.testing.assert_allclose(A_num[3:6, 0:3], np.eye(3))
    np.testing.assert_allclose(A_num[9:12, 9:12], 0.0)


def test_extrapolation_error_zero_on_model_signal():
    a = [0.5, 0.3, 0.1]
    rng = np.random.default_rng(1)
    s = list(rng.normal(size=(3, 2)))
    for _ in range(20):
        s.append(a[0] * s[-1] + a[1] * s[-2] + a[2] * s[-3])
    err = smoothing.extrapolation_error(np.array(s), a)
    assert err.shape == (20, 2)
    np.testing.assert_allclose(err, 0.0, atol=1e-12)


def test_extrapolation_error_with_zero_history_starts_at_time_zero():
    a = [0.5, 0.3, 0.1]
    s = np.random.default_rng(2).normal(size=(10, 2))
    err = smoothing.extrapolation_error(s, a, zero_history=True)
    assert err.shape == (9, 2)
    np.testing.assert_allclose(err[0], s[1] - a[0] * s[0])
    np.testing.assert_allclose(err[1], s[2] - a[0] * s[1] - a[1] * s[0])
    np.testing.assert_array_equal(err[2:], smoothing.extrapolation_error(s, a))


def test_lagged_stack_is_the_state_of_8_with_zero_history():
    s = np.random.default_rng(3).normal(size=(6, 3))
    S = smoothing.lagged_stack(s, 2)
    assert S.shape == (6, 9)
    np.testing.assert_array_equal(S[:, :3], s)
    np.testing.assert_array_equal(S[2:, 6:], s[:-2])
    np.testing.assert_array_equal(S[:2, 6:], 0.0)
    # (8) without innovation: S(t+1) = A_s S(t) + M_s s~(t+1) with s~ the extrapolation error
    a = [0.5, 0.3, 0.1]
    A, M = smoothing.companion_matrices(a, 3)
    s_tilde = smoothing.extrapolation_error(s, a, zero_history=True)
    np.testing.assert_allclose(S[1:], S[:-1] @ A.T + s_tilde @ M.T, atol=1e-12)
    # leading (run) axes are kept; more lags than samples give zeros
    runs = np.stack([s, 2 * s])
    np.testing.assert_array_equal(smoothing.lagged_stack(runs, 2)[1], 2 * S)
    assert np.all(smoothing.lagged_stack(s[:2], 3)[:, 6:] == 0.0)


@pytest.mark.parametrize(
    "coeffs, match",
    [
        ([], "non-empty"),
        ([0.5, -0.1], "non-negative"),
        ([0.1, 0.2, 0.3], "must not increase"),
        ([0.6, 0.5], "sum to 1.1"),
        ([np.nan], "finite"),
    ],
)
def test_validation(coeffs, match):
    with pytest.raises(ValueError, match=match):
        smoothing.validate_coefficients(coeffs, name="a")


def test_bad_order():
    with pytest.raises(ValueError, match="d: smoothing order"):
        smoothing.smoothing_expr(-1, 3)
    with pytest.raises(ValueError, match="m: signal dimension"):
        smoothing.smoothing_expr(2, 0)
