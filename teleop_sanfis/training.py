"""Training of the fuzzy compensator of (17): data from a run, ANFIS/SANFIS hybrid learning.

Training data (:func:`training_data`)
    One run of the uncompensated controller on a random command. At every sample ``k`` and
    wheel ``j`` the features are the wheel's commanded speed ``-Gamma q_m,j``, its commanded
    acceleration ``-Gamma qd_m,j`` and the other wheel's commanded acceleration (the master's
    "future point"; measured device signals,
    :meth:`~teleop_sanfis.controller.TeleopController.features`); the target is the wheel
    load torque over the following period from the sampled wheel equation,
    ``d_k = tau_s,k - b_w (w_k + w_{k+1}) / 2 - I_w (w_{k+1} - w_k) / h`` with the measured
    (noisy) wheel speeds ``w``. Right-wheel samples then left-wheel samples, each in time
    order: two time series, labelled by :func:`training_series` (0 right, 1 left), so
    that a quadrature weighting restarts at the first left-wheel sample instead of
    running a Simpson panel across the join of the two series.
Training (:func:`train_compensator`)
    One :class:`~teleop_sanfis.anfis.ANFIS` per method with the method's ``error_rule``
    (uniform = ANFIS, ``"simpson13"`` = SANFIS, Section 4.4, layers (18)-(23)), with the
    series labels. The wall-clock training time and the epochs to convergence are the
    training columns of the paper's Table 1.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .anfis import ANFIS
from .config import TeleopConfig
from .controller import TeleopRun

__all__ = [
    "training_data",
    "training_series",
    "TrainingResult",
    "train_compensator",
]


def training_data(run: TeleopRun, cfg: TeleopConfig):
    """Compensator training pairs from a run (module docstring).

    Returns
    -------
    X : ndarray, shape (2 (n - 1), 3)
        Features, right-wheel samples first, each wheel in time order.
    y : ndarray, shape (2 (n - 1),)
        Wheel load torque over the following period (N m).
    """
    w = run.omega_measured
    h = cfg.control_period
    load = (run.tau_s[:-1] - cfg.wheel_friction * 0.5 * (w[:-1] + w[1:])
            - cfg.wheel_inertia * (w[1:] - w[:-1]) / h)
    X = np.concatenate([run.features[:-1, 0, :], run.features[:-1, 1, :]])
    y = np.concatenate([load[:, 0], load[:, 1]])
    return X, y


def training_series(n_samples):
    """Series label of every row of :func:`training_data`: 0 (right wheel), then 1 (left wheel).

    Parameters
    ----------
    n_samples : int
        Rows of the training data (even: two wheels of equal length).
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) \
            or n_samples < 2 or n_samples % 2:
        raise ValueError(f"n_samples must be an even integer >= 2 (two wheels), got {n_samples!r}")
    return np.repeat([0, 1], int(n_samples) // 2)


@dataclass(frozen=True)
class TrainingResult:
    """A trained compensator and how long it took.

    Attributes
    ----------
    model : ANFIS
    wall_seconds : float
        Wall-clock time of :meth:`ANFIS.fit` (machine dependent).
    epochs_to_converge : int
        First epoch (1-based) after which the weighted training RMSE is within
        ``training_convergence_tol`` times the whole run's improvement (epoch 1 to the
        selected epoch) of its final value.
    wall_seconds_to_converge : float
        ``wall_seconds * epochs_to_converge / epochs`` (epochs take equal time).
    train_rmse, train_weighted_rmse : ndarray
        Per-epoch training errors.
    """

    model: ANFIS
    wall_seconds: float
    epochs_to_converge: int
    wall_seconds_to_converge: float
    train_rmse: np.ndarray
    train_weighted_rmse: np.ndarray


def train_compensator(X, y, cfg: TeleopConfig, error_rule, random_state,
                      epochs=None, series=None) -> TrainingResult:
    """Train the compensator ANFIS with Jang's hybrid rule.

    Parameters
    ----------
    X : array_like, shape (n_samples, 3)
        Features (:func:`training_data`); finite.
    y : array_like, shape (n_samples,)
        Targets; finite.
    cfg : TeleopConfig
        ``n_mfs``, ``epochs``, ``step_size``, ``init_jitter``, ``ridge``.
    error_rule : str or None
        ``ANFIS(error_rule=...)``: None for ANFIS, ``"simpson13"`` for SANFIS.
    random_state : int or numpy.random.Generator
        Seed of the initial MF jitter (``ANFIS(random_state=...)``; a generator is copied,
        not consumed).
    epochs : int, optional
        Overrides ``cfg.epochs``.
    series : array_like, optional
        Series labels of the rows (:func:`training_series`); None: one series.

    Returns
    -------
    TrainingResult

    Raises
    ------
    ValueError
        If ``X``/``y`` have the wrong shapes, mismatched lengths or non-finite values.
    """
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3:
        raise ValueError(f"X must have shape (n_samples, 3), got {X.shape}")
    if y.ndim != 1:
        raise ValueError(f"y must be 1-D (n_samples,), got shape {y.shape}")
    if y.shape[0] != X.shape[0]:
        raise ValueError(f"y has {y.shape[0]} samples but X has {X.shape[0]}")
    if X.shape[0] < 2:
        raise ValueError(f"X needs at least 2 samples, got {X.shape[0]}")
    for name, arr in (("X", X), ("y", y)):
        if not np.all(np.isfinite(arr)):
            bad = int(np.sum(~np.isfinite(arr)))
            raise ValueError(f"{name} contains {bad} NaN or inf value(s); training data must be finite")
    if isinstance(random_state, bool) or not isinstance(random_state, int | np.integer | np.random.Generator):
        raise ValueError(f"random_state must be an int or a numpy.random.Generator, got {random_state!r}")
    epochs = cfg.epochs if epochs is None else epochs
    model = ANFIS(n_inputs=3, n_mfs=cfg.n_mfs, epochs=epochs, step_size=cfg.step_size, ridge=cfg.ridge,
                  error_rule=error_rule, init_jitter=cfg.init_jitter, random_state=random_state)
    start = time.perf_counter()
    history = model.fit(X, y, series=series).history_
    elapsed = time.perf_counter() - start
    curve = history.train_weighted_rmse
    final = curve[history.selected_epoch]
    improvement = curve[0] - final
    remaining = curve - final
    within = np.nonzero(remaining <= cfg.training_convergence_tol * improvement)[0]
    converged = int(within[0]) + 1 if improvement > 0 else 1
    return TrainingResult(model=model, wall_seconds=elapsed, epochs_to_converge=converged,
                          wall_seconds_to_converge=elapsed * converged / curve.size,
                          train_rmse=history.train_rmse, train_weighted_rmse=curve)
