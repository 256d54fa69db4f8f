"""Validation of :class:`teleop_sanfis.anfis.ANFIS` on Jang's (1993) benchmarks.

Jang, "ANFIS: adaptive-network-based fuzzy inference system", IEEE Trans. SMC 23(3), 1993:
Example 1 (two-input sinc, 16 rules), Example 2 (three-input function, 8 rules, APE) and the
Mackey-Glass prediction (16 rules, 104 parameters, 500 training / 500 checking pairs).
The data of the three benchmarks are generated here (:func:`sinc_benchmark_data`,
:func:`three_input_benchmark_data`, :func:`mackey_glass_series`,
:func:`mackey_glass_benchmark_data`); :func:`jang_benchmarks` trains ANFIS on them.

The reference values are the ones usually cited from the paper (Mackey-Glass: RMSE 0.0016
training / 0.0015 checking after 500 epochs, NDEI 0.007; Example 2: APE 0.043 % training /
1.066 % checking). The paper's text was not available to check them here; they are labelled
"recalled" wherever they are shown.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .anfis import ANFIS, average_percentage_error, ndei

__all__ = [
    "JANG_RECALLED",
    "BenchmarkRun",
    "jang_benchmarks",
    "sinc_benchmark_data",
    "three_input_benchmark_data",
    "mackey_glass_series",
    "mackey_glass_benchmark_data",
]

#: Error levels usually cited from Jang (1993); not verified against the paper's text.
JANG_RECALLED = {
    "mackey_glass": {"rmse_train": 0.0016, "rmse_check": 0.0015, "ndei_check": 0.007, "epochs": 500},
    "three_input": {"ape_train_percent": 0.043, "ape_check_percent": 1.066},
}


@dataclass(frozen=True)
class BenchmarkRun:
    """One benchmark: metrics of the trained model and its per-epoch training history."""

    name: str
    epochs: int
    metrics: dict
    train_rmse: np.ndarray
    validation_rmse: np.ndarray | None


def jang_benchmarks(*, mackey_glass_epochs=500, sinc_epochs=500, three_input_epochs=1000):
    """Train ANFIS on Jang's three benchmarks.

    Returns
    -------
    list of BenchmarkRun
        Mackey-Glass (RMSE training/checking, NDEI), sinc with initial step sizes 0.01 and
        0.1 (RMSE), three-input function (APE training/checking, percent).
    """
    runs = []
    X_train, y_train, X_check, y_check = mackey_glass_benchmark_data()
    model = ANFIS(4, 2, epochs=mackey_glass_epochs).fit(X_train, y_train, validation=(X_check, y_check))
    history = model.history_
    runs.append(BenchmarkRun("Mackey-Glass, 16 rules, 104 parameters", mackey_glass_epochs,
                             {"rmse_train": float(history.train_rmse[-1]), "rmse_check": float(history.validation_rmse[-1]),
                              "ndei_check": float(ndei(y_check, model.predict(X_check)))},
                             history.train_rmse, history.validation_rmse))
    X, z = sinc_benchmark_data()
    for step_size in (0.01, 0.1):
        history = ANFIS(2, 4, epochs=sinc_epochs, step_size=step_size).fit(X, z).history_
        runs.append(BenchmarkRun(f"sinc, 16 rules, initial step {step_size}", sinc_epochs,
                                 {"rmse_train": float(history.train_rmse[-1])}, history.train_rmse, None))
    X_train, y_train, X_check, y_check = three_input_benchmark_data()
    model = ANFIS(3, 2, epochs=three_input_epochs).fit(X_train, y_train)
    history = model.history_
    runs.append(BenchmarkRun("three-input function, 8 rules", three_input_epochs,
                             {"ape_train_percent": float(average_percentage_error(y_train, model.predict(X_train))),
                              "ape_check_percent": float(average_percentage_error(y_check, model.predict(X_check)))},
                             history.train_rmse, None))
    return runs


def sinc_benchmark_data():
    """Jang (1993) Example 1: ``z = sin(x)/x * sin(y)/y`` on an 11 x 11 grid of [-10, 10]^2.

    Returns
    -------
    X : ndarray, shape (121, 2)
    z : ndarray, shape (121,)
        With ``sin(0)/0 = 1``.
    """
    grid = np.linspace(-10.0, 10.0, 11)
    xx, yy = np.meshgrid(grid, grid, indexing="ij")
    X = np.column_stack([xx.ravel(), yy.ravel()])
    return X, np.sinc(X[:, 0] / np.pi) * np.sinc(X[:, 1] / np.pi)


def three_input_benchmark_data():
    """Jang (1993) Example 2: ``(1 + x**0.5 + y**-1 + z**-1.5)**2``.

    Training data: the 216 points of the grid ``{1, ..., 6}^3``; checking data: the 125
    points of ``{1.5, ..., 5.5}^3``.

    Returns
    -------
    X_train, y_train, X_check, y_check : ndarray
    """
    def make(levels):
        grid = np.array(np.meshgrid(levels, levels, levels, indexing="ij")).reshape(3, -1).T
        x, y, z = grid.T
        return grid, (1.0 + x**0.5 + 1.0 / y + z**-1.5) ** 2

    X_train, y_train = make(np.arange(1.0, 7.0))
    X_check, y_check = make(np.arange(1.5, 6.0))
    return X_train, y_train, X_check, y_check


def mackey_glass_series(t_max=1200, tau=17.0, x0=1.2, dt=0.1, beta=0.2, gamma=0.1,
                        exponent=10):
    """Mackey-Glass series ``dx/dt = beta x(t-tau)/(1 + x(t-tau)**exponent) - gamma x(t)``.

    Integrated as Jang (1993) and MATLAB's ``mgdata.dat`` describe it: fourth-order
    Runge-Kutta with step ``dt``, ``x(0) = x0``, ``x(t) = 0`` for ``t < 0``. The delay
    is an integer number of steps (``tau/dt``); the delayed value at the half step is
    the mean of its two grid neighbours, so every stage uses stored grid values only,
    and a step whose delayed interval lies in ``t < 0`` uses the history value 0 at all
    stages (the jump of the history at ``t = 0`` then falls on a step boundary). The
    linear interpolation makes the scheme second order in ``dt`` overall (measured
    error ratio ~4 per halving of ``dt`` on ``[0, 60]``).

    Parameters
    ----------
    t_max : int, optional
        Last integer time returned.
    tau, x0, dt, beta, gamma, exponent : float, optional
        Delay, initial value, step and equation constants; ``tau/dt`` and ``1/dt`` must
        be integers.

    Returns
    -------
    t : ndarray, shape (t_max + 1,)
        Integer times ``0, 1, ..., t_max``.
    x : ndarray, shape (t_max + 1,)
    """
    if isinstance(t_max, bool) or not isinstance(t_max, (int, np.integer)):
        raise ValueError(f"t_max must be an integer >= 1, got {t_max!r}")
    if t_max < 1:
        raise ValueError(f"t_max must be >= 1, got {t_max}")
    t_max = int(t_max)
    steps_per_unit = round(1.0 / dt)
    delay_steps = round(tau / dt)
    if abs(steps_per_unit * dt - 1.0) > 1e-9 or abs(delay_steps * dt - tau) > 1e-9:
        raise ValueError("1/dt and tau/dt must be integers")
    x = _mackey_glass_grid(t_max * steps_per_unit, delay_steps, float(x0), float(dt),
                           float(beta), float(gamma), float(exponent))
    return np.arange(t_max + 1, dtype=float), x[::steps_per_unit].copy()


def mackey_glass_benchmark_data():
    """Jang's Mackey-Glass prediction data (``tau = 17``): predict ``x(t+6)``.

    Inputs ``[x(t-18), x(t-12), x(t-6), x(t)]`` for ``t = 118, ..., 1117`` (1000 pairs);
    the first 500 are training data, the other 500 checking data.

    Returns
    -------
    X_train, y_train, X_check, y_check : ndarray
        Shapes (500, 4), (500,), (500, 4), (500,).
    """
    _, x = mackey_glass_series(t_max=1123)
    t = np.arange(118, 1118)
    X = np.column_stack([x[t - 18], x[t - 12], x[t - 6], x[t]])
    y = x[t + 6]
    return X[:500], y[:500], X[500:], y[500:]


# ------------------------------------------------------------------ helpers

@functools.lru_cache(maxsize=8)
def _mackey_glass_grid_cached(n_steps, delay_steps, x0, dt, beta, gamma, exponent):
    x = [0.0] * (n_steps + 1)
    x[0] = x0

    def delayed(index):
        return x[index] if index >= 0 else 0.0

    def rate(value, lagged):
        return beta * lagged / (1.0 + lagged**exponent) - gamma * value

    for k in range(n_steps):
        if k - delay_steps + 1 <= 0:      # delayed interval lies in the history t < 0
            lag_now = lag_half = lag_next = 0.0
        else:
            lag_now = delayed(k - delay_steps)
            lag_next = delayed(k - delay_steps + 1)
            lag_half = 0.5 * (lag_now + lag_next)
        xk = x[k]
        k1 = rate(xk, lag_now)
        k2 = rate(xk + 0.5 * dt * k1, lag_half)
        k3 = rate(xk + 0.5 * dt * k2, lag_half)
        k4 = rate(xk + dt * k3, lag_next)
        x[k + 1] = xk + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return tuple(x)


def _mackey_glass_grid(n_steps, delay_steps, x0, dt, beta, gamma, exponent):
    return np.array(_mackey_glass_grid_cached(n_steps, delay_steps, x0, dt, beta, gamma,
                                              exponent))
