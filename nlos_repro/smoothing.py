"""Smoothing signal models of the NLOS biases: paper eqs. (7)-(8) and (25).

A bias signal s(t) in R^m is extrapolated from its last d+1 samples,

    s(t+1) = sum_{i=0}^{d} a_i s(t-i) + s~(t+1),                              (7)

and the stacked vector S(t) = [s(t); s(t-1); ...; s(t-d)] obeys

    S(t+1) = A_s S(t) + M_s s~(t+1),                                          (8)

with the block companion matrix A_s (first block row a_0 I_m ... a_d I_m, identity blocks
on the sub-diagonal) and M_s = [I_m; 0; ...; 0]. The actuator model (25) is the same with
m = 2 and coefficients b_i.

Note (I) after (8) asks a_i >= a_{i-1} >= 0 and sum a_i = 1. Its stated reason ("s(t+1) is
more related to s(t)") and the Section V values (0.4, 0.3, 0.2, 0.1) both say the
coefficients *decrease* with the lag, i.e. a_0 >= a_1 >= ... >= a_d >= 0: the printed
inequality is reversed, and this module checks the decreasing order. The condition
sum a_i = 1 puts an eigenvalue of A_s exactly at 1 (the characteristic polynomial
z^{d+1} - a_0 z^d - ... - a_d vanishes at z = 1), which collides with the eigenvalue 1 of
the pose block and violates Lemma 1; for non-negative coefficients the spectral radius is
below 1 exactly when sum a_i < 1.

:func:`lagged_stack` builds the true S(t) of (8) (and F(t) of (25)) from samples of the
signal, :func:`extrapolation_error` the s~(t+1) of (7) that drives it.

The companion matrices are lambdified from the symbolic construction
:func:`smoothing_expr`, which is also what the model notebook displays.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp

__all__ = [
    "smoothing_expr",
    "companion_matrices",
    "validate_coefficients",
    "extrapolation_error",
    "lagged_stack",
    "spectral_radius",
]

_SUM_TOL = 1e-9


def smoothing_expr(d, m, symbol="a"):
    """Build the symbolic A and M of (8) (or (25)) for order d and signal dimension m.

    Parameters
    ----------
    d : int
        Order of the smoothing model (number of lags; d+1 coefficients).
    m : int
        Dimension of the bias signal (3 for s, 2 for f).
    symbol : str, optional
        Name of the coefficients ("a" for (8), "b" for (25)).

    Returns
    -------
    A : sympy.Matrix, shape (m(d+1), m(d+1))
        Block companion matrix.
    M : sympy.Matrix, shape (m(d+1), m)
        Input matrix [I_m; 0; ...; 0].
    coeffs : tuple of sympy.Symbol
        The coefficient symbols a_0, ..., a_d.
    """
    d, m = _check_order(d, m)
    coeffs = sp.symbols(f"{symbol}_0:{d + 1}", real=True)
    eye = sp.eye(m)
    top = sp.Matrix.hstack(*[c * eye for c in coeffs])
    if d == 0:
        A = top
    else:
        shift = sp.Matrix.hstack(sp.kronecker_product(sp.eye(d), eye), sp.zeros(m * d, m))
        A = sp.Matrix.vstack(top, shift)
    M = sp.Matrix.vstack(eye, sp.zeros(m * d, m))
    return A, M, coeffs


def companion_matrices(coeffs, m, *, name="coefficients"):
    """Numeric A and M of (8)/(25), generated from :func:`smoothing_expr`.

    Parameters
    ----------
    coeffs : sequence of float
        Extrapolation coefficients a_0, ..., a_d (validated by
        :func:`validate_coefficients`).
    m : int
        Dimension of the bias signal.
    name : str, optional
        Field name used in error messages.

    Returns
    -------
    A : numpy.ndarray, shape (m(d+1), m(d+1))
    M : numpy.ndarray, shape (m(d+1), m)
    """
    coeffs = validate_coefficients(coeffs, name=name)
    d = len(coeffs) - 1
    func_A, M = _companion_function(d, int(m))
    return np.array(func_A(*coeffs), dtype=float), M.copy()


def validate_coefficients(coeffs, *, name="coefficients"):
    """Check the assumptions of note (I) after (8) and return the coefficients.

    Parameters
    ----------
    coeffs : sequence of float
        a_0, ..., a_d.
    name : str, optional
        Field name used in error messages.

    Returns
    -------
    numpy.ndarray
        The coefficients as a float array.

    Raises
    ------
    ValueError
        If there are none, any is negative or not finite, they increase with the lag
        (a_i > a_{i-1}), or they sum above 1 (over-extrapolation: an unstable model).
    """
    arr = np.asarray(coeffs, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name}: expected a non-empty 1-D sequence a_0..a_d, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: coefficients must be finite, got {arr.tolist()}")
    if np.any(arr < 0):
        raise ValueError(f"{name}: coefficients must be non-negative (note (I) after (8)), got {arr.tolist()}")
    if np.any(np.diff(arr) > 0):
        raise ValueError(
            f"{name}: coefficients must not increase with the lag (a_0 >= a_1 >= ... >= a_d; "
            f"s(t+1) is most related to s(t)), got {arr.tolist()}"
        )
    total = float(arr.sum())
    if total > 1 + _SUM_TOL:
        raise ValueError(
            f"{name}: coefficients sum to {total:.6g} > 1, which over-extrapolates "
            "(note (I) after (8)) and makes the bias model unstable"
        )
    return arr


def extrapolation_error(signal, coeffs, *, zero_history=False):
    """Extrapolation error s~(t+1) = s(t+1) - sum_i a_i s(t-i) of (7).

    Parameters
    ----------
    signal : array_like, shape (T, m)
        Bias samples s(0), ..., s(T-1).
    coeffs : sequence of float
        a_0, ..., a_d.
    zero_history : bool, optional
        False (default): only the times where all lags exist. True: the samples before
        t = 0 are zero (the convention of the stacked states :func:`lagged_stack`, whose
        lags before t = 0 are zero), so every t = 0, ..., T-2 has an error.

    Returns
    -------
    numpy.ndarray
        Shape (T-d-1, m): s~(t+1) for t = d, ..., T-2; with ``zero_history`` shape
        (T-1, m): s~(t+1) for t = 0, ..., T-2.
    """
    signal = np.asarray(signal, dtype=float)
    if signal.ndim != 2:
        raise ValueError(f"signal: expected shape (T, m), got {signal.shape}")
    coeffs = validate_coefficients(coeffs)
    d = coeffs.size - 1
    if zero_history:
        signal = np.vstack([np.zeros((d, signal.shape[1])), signal])
    T = signal.shape[0]
    if T < d + 2:
        raise ValueError(f"signal: need at least d+2 = {d + 2} samples, got {T}")
    prediction = sum(coeffs[i] * signal[d - i : T - 1 - i] for i in range(d + 1))
    return signal[d + 1 :] - prediction


def lagged_stack(signal, order):
    """The stacked bias state S(t) = [s(t); s(t-1); ...; s(t-d)] of (8) (and F(t) of (25)).

    The true value of the smoothing-model states in the augmented systems (11) and (26),
    with the samples before t = 0 taken as zero.

    Parameters
    ----------
    signal : array_like, shape (..., T, m)
        s(0), ..., s(T-1); leading axes (e.g. Monte Carlo runs) are kept.
    order : int
        d, the number of lags.

    Returns
    -------
    numpy.ndarray, shape (..., T, m (d+1))
        Row t is [s(t), s(t-1), ..., s(t-d)].
    """
    signal = np.asarray(signal, dtype=float)
    if signal.ndim < 2:
        raise ValueError(f"signal: expected shape (..., T, m), got {signal.shape}")
    d, m = _check_order(order, signal.shape[-1])
    T = signal.shape[-2]
    out = np.zeros((*signal.shape[:-1], m * (d + 1)))
    for k in range(min(d + 1, T)):
        out[..., k:, k * m : (k + 1) * m] = signal[..., : T - k, :]
    return out


def spectral_radius(A):
    """Largest eigenvalue modulus of a square matrix."""
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(A, dtype=float)))))


# ----------------------------------------------------------------------------- helpers


def _check_order(d, m):
    if int(d) != d or d < 0:
        raise ValueError(f"d: smoothing order must be a non-negative integer, got {d}")
    if int(m) != m or m < 1:
        raise ValueError(f"m: signal dimension must be a positive integer, got {m}")
    return int(d), int(m)


@lru_cache(maxsize=None)
def _companion_function(d, m):
    A, M, coeffs = smoothing_expr(d, m)
    return sp.lambdify(coeffs, A.tolist(), modules="numpy"), np.array(M, dtype=float)
