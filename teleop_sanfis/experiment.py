"""Closed-loop teleoperation runs, compensator training, Monte Carlo and the paper's tables.

The experiment (one Monte Carlo seed)
    1. Draw the seed's terrain (:func:`teleop_sanfis.dynamics.random_terrain`), a random
       training command and the sensor/operator noise, all from generators spawned from
       ``numpy.random.default_rng([cfg.seed, seed])``.
    2. *Training data*: one run of the uncompensated controller (``"baseline"``) on the
       random command. At every sample ``k`` and wheel ``j`` the features are the wheel's
       commanded speed ``-Gamma q_m,j``, its commanded acceleration ``-Gamma qd_m,j`` and the
       other wheel's commanded acceleration (the master's "future point"; measured device
       signals); the target is the wheel load torque
       over the following period from the sampled wheel equation,
       ``d_k = tau_s,k - b_w (w_k + w_{k+1}) / 2 - I_w (w_{k+1} - w_k) / h`` with the
       measured (noisy) wheel speeds ``w``. Right-wheel samples then left-wheel samples, each
       in time order.
    3. *Training*: one :class:`~teleop_sanfis.anfis.ANFIS` per method on these data, with the
       method's ``error_rule`` (uniform = ANFIS, ``"simpson13"`` = SANFIS, ...).
    4. *Test*: every method on the same test command (``cfg.test_waypoints``), the same
       terrain and the same noise realization; the compensator output ``dhat`` is the
       fuzzy term of (17), and the accumulated error ``e_s`` of (9) is formed with the
       method's quadrature rule.

Controller (one control period, zero-order hold)
    ``omega_cmd = -Gamma q_m``, ``Theta_s = omega + Gamma q_m`` (4),
    ``e_s = int Theta_s dt`` (9) by :class:`~teleop_sanfis.quadrature.RunningIntegral`,
    ``taubar_s = b_w omega - I_w Gamma qd_m`` (6), ``tauhat_s = -K_s Theta_s - K_e e_s + dhat``
    (11), ``tau_s = sat(taubar_s + tauhat_s)`` (17); master ``tau_m = taubar_m - K_f Theta_s``
    with ``taubar_m = -M_m Gamma_m omega`` (0 for ``Gamma_m = 0``).

Reported quantities (the paper's Tables 1-4)
    Table 1: convergence time (simulated seconds after which the trailing moving RMS of
    ``Theta_s`` stays ``<= band`` on both wheels to the end of the test), wall-clock training time, first epoch within
    ``training_convergence_tol`` of the final training RMSE. Tables 2-4: per quantity the
    signed time-mean of the error and its RMS over the test run, averaged over the two
    wheels (axes). Errors: ``theta`` (wheel slip angle), ``theta_dot``; ``q_m - q_h``,
    ``qd_m - qd_h``, ``qdd_m - qdd_h`` (master vs the operator's intent); ``e_s``,
    ``Theta_s``, ``dTheta_s/dt`` (slave vs the unlimited-workspace command).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from repro_core.stats import t_interval

from . import dynamics, passivity, quadrature
from .anfis import ANFIS
from .config import PAPER_TABLES, TeleopConfig

__all__ = [
    "METHODS",
    "MethodSpec",
    "QUANTITIES",
    "SensorNoise",
    "draw_noise",
    "FuzzyCompensator",
    "TeleopController",
    "TeleopRun",
    "simulate",
    "training_data",
    "TrainingResult",
    "train_compensator",
    "error_signals",
    "error_statistics",
    "convergence_time",
    "moving_rms",
    "convergence_window_samples",
    "passivity_report",
    "SeedResult",
    "run_seed",
    "MonteCarloResult",
    "monte_carlo",
    "confidence_interval",
    "table1",
    "error_tables",
    "verdicts",
    "integration_check",
    "passivity_vs_period",
    "accumulator_rule_study",
    "results_payload",
    "table1_frame",
    "error_table_frame",
    "verdict_frame",
    "passivity_frame",
    "headline",
    "claims",
]


@dataclass(frozen=True)
class MethodSpec:
    """A compared controller.

    Attributes
    ----------
    name : str
    error_rule : str or None
        ``ANFIS(error_rule=...)`` of the compensator training (None = uniform, Jang).
    accumulator_rule : str
        Quadrature rule of the accumulated error ``e_s`` of (9).
    compensated : bool
        Whether the fuzzy compensator is used (False = the passivity controller alone).
    """

    name: str
    error_rule: str | None
    accumulator_rule: str
    compensated: bool


#: Methods by name: the two of the paper, the two comparisons it names, and the
#: uncompensated passivity controller as the reference.
METHODS = {
    "baseline": MethodSpec("baseline", None, "rectangle", False),
    "ANFIS": MethodSpec("ANFIS", None, "rectangle", True),
    "SANFIS": MethodSpec("SANFIS", "simpson13", "simpson13", True),
    "trapezoid": MethodSpec("trapezoid", "trapezoid", "trapezoid", True),
    "simpson38": MethodSpec("simpson38", "simpson38", "simpson38", True),
}

#: The error quantities of Tables 2-4: key -> (table, paper symbol, unit, description).
QUANTITIES = {
    "theta": ("table2", "θ", "rad", "wheel slip angle: encoder angle - ground displacement / r"),
    "theta_dot": ("table2", "θ̇", "rad/s", "slip angle rate omega - v_j / r"),
    "q_m": ("table3", "q_m", "m", "device position - operator's intended position"),
    "qd_m": ("table3", "q̇_m", "m/s", "device velocity - intended velocity"),
    "qdd_m": ("table3", "q̈_m", "m/s²", "device acceleration - intended acceleration"),
    "q_s": ("table4", "q_s", "rad", "e_s = wheel angle - integrated command (9)"),
    "qd_s": ("table4", "q̇_s", "rad/s", "Theta_s = wheel speed - command (4)"),
    "qdd_s": ("table4", "q̈_s", "rad/s²", "dTheta_s/dt = wheel acceleration - command rate"),
}


# ============================================================================ noise

@dataclass(frozen=True)
class SensorNoise:
    """Pre-drawn noise of one run, shape (n, 2) each (right, left).

    Drawing the noise before the run lets every method of a seed see the same realization.
    """

    encoder_speed: np.ndarray
    device_velocity: np.ndarray
    human_force: np.ndarray

    @property
    def n_samples(self):
        return self.encoder_speed.shape[0]


def draw_noise(cfg: TeleopConfig, n_samples: int, rng: np.random.Generator) -> SensorNoise:
    """Gaussian sensor and operator noise for ``n_samples`` control periods."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
    shape = (int(n_samples), 2)
    return SensorNoise(encoder_speed=cfg.encoder_speed_noise * rng.standard_normal(shape),
                       device_velocity=cfg.device_velocity_noise * rng.standard_normal(shape),
                       human_force=cfg.human_tremor_std * rng.standard_normal(shape))


# ============================================================================ controller

class FuzzyCompensator:
    """The fuzzy term of (17): a trained ANFIS evaluated on each wheel's features.

    Parameters
    ----------
    model : ANFIS
        Fitted network with 3 inputs (:meth:`TeleopController.features`).
    torque_limit : float
        Output clipping (N m), so that extrapolation cannot command more than the motor.
    """

    def __init__(self, model: ANFIS, torque_limit: float):
        if not isinstance(model, ANFIS) or model.n_inputs != 3:
            raise ValueError("model must be an ANFIS with n_inputs=3")
        if model.consequent_coefficients is None:
            raise ValueError("model must be fitted")
        self.model = model
        self.torque_limit = float(torque_limit)

    def __call__(self, features):
        """Torques (N m) for the two wheels from ``features`` of shape (2, 3)."""
        out = self.model.predict(features)
        return np.clip(out, -self.torque_limit, self.torque_limit)


class TeleopController:
    """Discrete passivity controller (4), (6), (9), (11), (17) with an optional compensator.

    Parameters
    ----------
    cfg : TeleopConfig
    accumulator_rule : str
        Quadrature rule of ``e_s = int Theta_s dt`` (9).
    compensator : callable or None
        ``features (2, 3) -> torques (2,)``; None for the uncompensated controller.
    """

    def __init__(self, cfg: TeleopConfig, accumulator_rule="rectangle", compensator=None):
        if not isinstance(cfg, TeleopConfig):
            raise ValueError("cfg must be a TeleopConfig")
        quadrature.weights(2, 1.0, accumulator_rule)     # validates the rule name
        if compensator is not None and not callable(compensator):
            raise ValueError("compensator must be callable or None")
        self.cfg = cfg
        self.accumulator_rule = accumulator_rule
        self.compensator = compensator
        self.reset()

    def reset(self):
        """Start a new run (clears the accumulated error)."""
        self._accumulator = quadrature.RunningIntegral(self.cfg.control_period, self.accumulator_rule)

    def features(self, q_m, qd_m):
        """Compensator inputs per wheel, shape (2, 3): the wheel's commanded speed
        ``-Gamma q_m,j``, its commanded acceleration ``-Gamma qd_m,j`` and the other wheel's
        commanded acceleration (row 0 right wheel, row 1 left wheel)."""
        g = self.cfg.gamma
        speed = -g * np.asarray(q_m, dtype=float)
        accel = -g * np.asarray(qd_m, dtype=float)
        return np.array([[speed[0], accel[0], accel[1]], [speed[1], accel[1], accel[0]]])

    def control(self, q_m, qd_m, omega):
        """One control period from the measurements.

        Parameters
        ----------
        q_m, qd_m : ndarray, shape (2,)
            Measured device position (m) and velocity (m/s).
        omega : ndarray, shape (2,)
            Measured wheel speeds (rad/s).

        Returns
        -------
        dict
            ``inputs`` (for :meth:`TeleopPlant.step`), ``big_theta_s``, ``e_s``,
            ``dhat``, ``features``, ``tau_m``, ``tau_s``, ``taubar_m``, ``taubar_s``.
        """
        c = self.cfg
        big_theta_s = omega + c.gamma * q_m
        e_s = np.asarray(self._accumulator.update(big_theta_s), dtype=float)
        features = self.features(q_m, qd_m)
        dhat = np.zeros(2) if self.compensator is None else np.asarray(self.compensator(features))
        taubar_m, taubar_s = _passivation_pair(c, qd_m, omega)
        tauhat_s = -c.slave_damping_gain * big_theta_s - c.slave_stiffness_gain * e_s + dhat
        tau_s = np.clip(taubar_s + tauhat_s, -c.torque_limit, c.torque_limit)
        tau_m = taubar_m - c.force_feedback_gain * big_theta_s
        return {"tau_m": tau_m, "tau_s": tau_s, "taubar_m": taubar_m, "taubar_s": taubar_s,
                "dhat": dhat, "big_theta_s": big_theta_s, "e_s": e_s, "features": features}


# ============================================================================ simulation

@dataclass
class TeleopRun:
    """Samples of one closed-loop run at the control instants ``t_k = k h``.

    Arrays have shape (n,) or (n, 2) (right, left); ``states`` is (n + 1, N_STATES)
    including the final state.
    """

    method: str
    t: np.ndarray
    states: np.ndarray
    q_h: np.ndarray
    qd_h: np.ndarray
    qdd_h: np.ndarray
    qdd_m: np.ndarray
    omega_dot: np.ndarray
    ground_speed: np.ndarray
    slip: np.ndarray
    traction: np.ndarray
    resistance: np.ndarray
    loose: np.ndarray
    tau_h: np.ndarray
    tau_m: np.ndarray
    tau_s: np.ndarray
    taubar_m: np.ndarray
    taubar_s: np.ndarray
    dhat: np.ndarray
    big_theta_s: np.ndarray
    big_theta_s_dot: np.ndarray
    big_theta_s_measured: np.ndarray
    e_s_controller: np.ndarray
    features: np.ndarray
    omega_measured: np.ndarray
    simulation_seconds: float
    info: dict = field(default_factory=dict)

    def state(self, name):
        """State trajectory ``name`` (see :data:`dynamics.STATE_NAMES`) at the n samples."""
        return self.states[:-1, dynamics.STATE_NAMES.index(name)]

    def state_pair(self, prefix):
        """``(prefix_R, prefix_L)`` state trajectories as an (n, 2) array."""
        return np.column_stack([self.state(prefix + "_R"), self.state(prefix + "_L")])

    @property
    def n_samples(self):
        return self.t.size


def simulate(cfg: TeleopConfig, terrain, command, controller: TeleopController, noise: SensorNoise,
             horizon=None, method="run", integrator="rk4") -> TeleopRun:
    """Run the closed loop for ``horizon`` seconds.

    Parameters
    ----------
    cfg : TeleopConfig
    terrain : dynamics.Terrain
    command : dynamics.WaypointCommand
        The operator's intended device position.
    controller : TeleopController
        Reset at the start.
    noise : SensorNoise
        At least ``horizon / h`` samples.
    horizon : float, optional
        Seconds (default ``cfg.test_horizon``); a whole number of control periods.
    method : str, optional
        Label stored in the run.
    integrator : {"rk4", "radau"}, optional
        Fixed-step RK4 (default) or solve_ivp/Radau per period (slow; for checks).

    Returns
    -------
    TeleopRun
    """
    horizon = cfg.test_horizon if horizon is None else float(horizon)
    h = cfg.control_period
    n = int(round(horizon / h))
    if n < 1 or abs(n * h - horizon) > 1e-9:
        raise ValueError(f"horizon must be a positive whole number of control periods "
                         f"({h:g} s), got {horizon!r}")
    if noise.n_samples < n:
        raise ValueError(f"noise has {noise.n_samples} samples, the run needs {n}")
    if integrator not in ("rk4", "radau"):
        raise ValueError(f"integrator must be 'rk4' or 'radau', got {integrator!r}")
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    step = plant.step if integrator == "rk4" else plant.step_reference
    controller.reset()
    x = plant.initial_state()
    states = np.empty((n + 1, dynamics.N_STATES))
    inputs = np.empty((n, dynamics.N_INPUTS))
    rec = {key: np.empty((n, 2)) for key in ("big_theta_s_measured", "e_s_controller", "omega_measured")}
    features = np.empty((n, 2, 3))
    start = time.perf_counter()
    for k in range(n):
        t = k * h
        states[k] = x
        omega_meas = x[6:8] + noise.encoder_speed[k]
        qd_m_meas = x[2:4] + noise.device_velocity[k]
        out = controller.control(x[0:2], qd_m_meas, omega_meas)
        u = np.concatenate([out["tau_m"], out["tau_s"], out["taubar_m"], out["taubar_s"],
                            out["dhat"], noise.human_force[k]])
        inputs[k] = u
        rec["big_theta_s_measured"][k] = out["big_theta_s"]
        rec["e_s_controller"][k] = out["e_s"]
        rec["omega_measured"][k] = omega_meas
        features[k] = out["features"]
        x = step(t, x, u)
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"simulation diverged at t = {t + h:g} s")
    states[n] = x
    times = np.arange(n) * h
    signals = plant.signals_along(times, states[:-1], inputs)
    elapsed = time.perf_counter() - start
    return TeleopRun(method=method, t=times, states=states, features=features,
                     simulation_seconds=elapsed, tau_m=inputs[:, 0:2], tau_s=inputs[:, 2:4],
                     taubar_m=inputs[:, 4:6], taubar_s=inputs[:, 6:8], dhat=inputs[:, 8:10],
                     **rec, **signals)


# ============================================================================ training

def training_data(run: TeleopRun, cfg: TeleopConfig):
    """Compensator training pairs from a run (module docstring, step 2).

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


def train_compensator(X, y, cfg: TeleopConfig, error_rule, rng: np.random.Generator,
                      epochs=None) -> TrainingResult:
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
    rng : numpy.random.Generator
        Source of the initial MF jitter.
    epochs : int, optional
        Overrides ``cfg.epochs``.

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
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    epochs = cfg.epochs if epochs is None else epochs
    model = ANFIS(n_inputs=3, n_mfs=cfg.n_mfs, step_size=cfg.step_size, ridge=cfg.ridge,
                  error_rule=error_rule, init_jitter=cfg.init_jitter, rng=rng)
    start = time.perf_counter()
    history = model.fit(X, y, epochs=epochs)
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


# ============================================================================ evaluation

def error_signals(run: TeleopRun, cfg: TeleopConfig):
    """The error signals of Tables 2-4 (see :data:`QUANTITIES`), each (n, 2)."""
    q_m, qd_m = run.state_pair("q_m"), run.state_pair("qd_m")
    phi, phi_g = run.state_pair("phi"), run.state_pair("phi_g")
    omega = run.state_pair("omega")
    return {
        "theta": phi - phi_g,
        "theta_dot": omega - run.ground_speed / cfg.wheel_radius,
        "q_m": q_m - run.q_h,
        "qd_m": qd_m - run.qd_h,
        "qdd_m": run.qdd_m - run.qdd_h,
        "q_s": phi + cfg.gamma * run.state_pair("int_q_m"),
        "qd_s": run.big_theta_s,
        "qdd_s": run.big_theta_s_dot,
    }


def error_statistics(run: TeleopRun, cfg: TeleopConfig):
    """Signed mean, RMS and max |.| of every error signal over the run.

    Returns
    -------
    dict
        ``{quantity: {"mean": float, "rms": float, "max_abs": float, "mean_RL": [R, L],
        "rms_RL": [R, L]}}``; ``mean``/``rms`` average the two wheels (axes).
    """
    out = {}
    for key, sig in error_signals(run, cfg).items():
        mean_rl = sig.mean(axis=0)
        rms_rl = np.sqrt(np.mean(sig**2, axis=0))
        out[key] = {"mean": float(mean_rl.mean()), "rms": float(rms_rl.mean()),
                    "max_abs": float(np.max(np.abs(sig))), "mean_RL": mean_rl.tolist(),
                    "rms_RL": rms_rl.tolist()}
    return out


def convergence_time(t, error, band, window=1):
    """Time after which the moving RMS of ``error`` stays ``<= band`` in every channel.

    Parameters
    ----------
    t : array_like, shape (n,)
    error : array_like, shape (n,) or (n, channels)
    band : float
        Positive.
    window : int, optional
        Samples of the trailing window of the moving RMS (1 = the error itself; the first
        ``window - 1`` samples use the samples available so far).

    Returns
    -------
    float or None
        ``t`` of the first sample of the final in-band stretch (``t[0]`` if always inside);
        None if the last sample is outside the band (never converged).
    """
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    if error.ndim == 1:
        error = error[:, None]
    if error.ndim != 2 or error.shape[0] != t.size or t.size == 0:
        raise ValueError(f"error must have shape ({t.size},) or ({t.size}, channels), got {error.shape}")
    if not band > 0:
        raise ValueError(f"band must be positive, got {band!r}")
    if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 1:
        raise ValueError(f"window must be a positive integer number of samples, got {window!r}")
    if not np.all(np.isfinite(error)):
        raise ValueError("error must be finite")
    level = moving_rms(error, window)
    outside = np.nonzero(np.any(level > band, axis=1))[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last == t.size - 1 else float(t[last + 1])


def moving_rms(signal, window):
    """Trailing moving RMS over ``window`` samples along axis 0 (shorter at the start)."""
    signal = np.asarray(signal, dtype=float)
    squares = np.cumsum(np.concatenate([np.zeros((1,) + signal.shape[1:]), signal**2]), axis=0)
    index = np.arange(1, signal.shape[0] + 1)
    first = np.maximum(index - window, 0)
    counts = (index - first).reshape((-1,) + (1,) * (signal.ndim - 1))
    return np.sqrt(np.maximum(squares[index] - squares[first], 0.0) / counts)


def convergence_window_samples(cfg):
    """``cfg.convergence_window`` in control periods."""
    return max(1, int(round(cfg.convergence_window / cfg.control_period)))


def passivity_report(run: TeleopRun, cfg: TeleopConfig):
    """Energy integrals (5), (7), the coupled supply and the physical ports of a run.

    ``P5_m``, ``P5_s``, ``P_coupled`` are integrated exactly with the plant (states); the
    same integrals from the samples by the Hannaford-Ryu observer (rectangle rule) are
    reported as ``*_observer``. ``gamma`` is the storage at ``t = 0`` (0 from rest).

    Returns
    -------
    dict
        Time series (``series``: arrays of shape (n,)) and summaries
        (:func:`passivity.passivity_summary`) per integral.
    """
    h = cfg.control_period
    q_m, qd_m = run.state_pair("q_m"), run.state_pair("qd_m")
    omega = run.state_pair("omega")
    theta = error_signals(run, cfg)["theta"]
    tauhat_m = run.tau_h + run.tau_m - run.taubar_m
    tauhat_s = run.tau_s - run.taubar_s - cfg.wheel_radius * run.traction
    big_theta_m = qd_m + cfg.gamma_master_cross * run.state_pair("phi")
    storage_m0 = float(passivity.master_storage(cfg, q_m[0], qd_m[0]))
    storage_s0 = float(passivity.slave_storage(cfg, run.big_theta_s[0]))
    series = {
        "P5_m": run.state("P_m"),
        "P5_s": run.state("P_s"),
        "P_coupled": run.state("P_coupled"),
        "P5_m_observer": passivity.energy_integral(big_theta_m, tauhat_m, h),
        "P5_s_observer": passivity.energy_integral(run.big_theta_s, tauhat_s, h),
        "P7_m_observer": passivity.energy_integral(theta, run.tau_h + run.tau_m, h),
        "P7_s_observer": passivity.energy_integral(theta, run.tau_s - cfg.wheel_radius * run.traction, h),
        "E_human": run.state("E_human"),
        "E_terrain": run.state("E_terrain"),
        "E_motor": run.state("E_motor"),
        "storage_m": passivity.master_storage(cfg, q_m, qd_m) - storage_m0,
        "storage_s": passivity.slave_storage(cfg, run.big_theta_s) - storage_s0,
    }
    gammas = {"P5_m": storage_m0, "P5_s": storage_s0,
              "P_coupled": storage_m0 + storage_s0, "P5_m_observer": storage_m0,
              "P5_s_observer": storage_s0, "P7_m_observer": 0.0, "P7_s_observer": 0.0}
    summaries = {key: passivity.passivity_summary(series[key], gammas[key]) for key in gammas}
    for key in summaries:
        summaries[key]["time_of_minimum"] = float(run.t[summaries[key]["time_index_of_minimum"]])
    # physical two-port (human in, terrain out): not passive by design of the mapping
    physical = series["E_human"] - series["E_terrain"]
    summaries["physical_two_port"] = passivity.passivity_summary(physical, 0.0)
    series["physical_two_port"] = physical
    return {"series": series, "summary": summaries}


# ============================================================================ Monte Carlo

@dataclass
class SeedResult:
    """Everything one Monte Carlo seed produced (runs are kept only if asked)."""

    seed: int
    terrain: dynamics.Terrain
    statistics: dict            # method -> error_statistics
    convergence: dict           # method -> convergence time (s) or None
    training: dict              # method -> {"wall_seconds", "epochs_to_converge", "final_rmse", ...}
    passivity: dict             # method -> summaries of passivity_report
    simulation_seconds: dict    # method -> wall-clock of the test run
    runs: dict = field(default_factory=dict)
    training_run: TeleopRun | None = None
    training_results: dict = field(default_factory=dict)


def run_seed(cfg: TeleopConfig, seed: int, methods=("baseline", "ANFIS", "SANFIS"), epochs=None,
             keep_runs=False) -> SeedResult:
    """One Monte Carlo seed of the experiment (module docstring).

    Parameters
    ----------
    cfg : TeleopConfig
    seed : int
        Non-negative; the generator is ``numpy.random.default_rng([cfg.seed, seed])``.
    methods : sequence of str
        Names from :data:`METHODS`.
    epochs : int, optional
        Overrides ``cfg.epochs``.
    keep_runs : bool, optional
        Keep the test runs (for figures) and the training run.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise ValueError(f"methods must be a non-empty selection of {tuple(METHODS)}, got {methods!r}")
    root = np.random.default_rng([cfg.seed, int(seed)])
    rng_terrain, rng_command, rng_train_noise, rng_test_noise, rng_init = root.spawn(5)
    terrain = dynamics.random_terrain(cfg, rng_terrain)
    n_train = int(round(cfg.training_horizon / cfg.control_period))
    n_test = int(round(cfg.test_horizon / cfg.control_period))
    train_command = dynamics.random_command(cfg, rng_command)
    test_command = dynamics.WaypointCommand(cfg.test_waypoints)
    train_noise = draw_noise(cfg, n_train, rng_train_noise)
    test_noise = draw_noise(cfg, n_test, rng_test_noise)

    needs_training = any(METHODS[m].compensated for m in methods)
    training_run = None
    data = None
    if needs_training:
        training_run = simulate(cfg, terrain, train_command, TeleopController(cfg), train_noise,
                                horizon=cfg.training_horizon, method="training")
        data = training_data(training_run, cfg)
    init_seed = int(rng_init.integers(2**63 - 1))

    statistics, convergence, training, passive, sim_seconds, runs, trained = {}, {}, {}, {}, {}, {}, {}
    for name in methods:
        spec = METHODS[name]
        compensator = None
        if spec.compensated:
            # the same initial jitter for every method of a seed: only the rule differs
            result = train_compensator(*data, cfg, spec.error_rule, np.random.default_rng(init_seed),
                                       epochs=epochs)
            trained[name] = result
            compensator = FuzzyCompensator(result.model, cfg.torque_limit)
            prediction = result.model.predict(data[0])
            training[name] = {"wall_seconds": result.wall_seconds,
                              "wall_seconds_to_converge": result.wall_seconds_to_converge,
                              "epochs_to_converge": result.epochs_to_converge,
                              "rmse_first_epoch": float(result.train_weighted_rmse[0]),
                              "rmse_selected": float(np.min(result.train_weighted_rmse)),
                              "epochs": int(result.train_rmse.size),
                              "final_rmse": float(np.sqrt(np.mean((data[1] - prediction) ** 2))),
                              "target_std": float(np.std(data[1]))}
        controller = TeleopController(cfg, spec.accumulator_rule, compensator)
        run = simulate(cfg, terrain, test_command, controller, test_noise, method=name)
        statistics[name] = error_statistics(run, cfg)
        convergence[name] = convergence_time(run.t, run.big_theta_s, cfg.convergence_band,
                                             convergence_window_samples(cfg))
        passive[name] = passivity_report(run, cfg)["summary"]
        sim_seconds[name] = run.simulation_seconds
        if keep_runs:
            runs[name] = run
    return SeedResult(seed=int(seed), terrain=terrain, statistics=statistics, convergence=convergence,
                      training=training, passivity=passive, simulation_seconds=sim_seconds,
                      runs=runs, training_run=training_run if keep_runs else None,
                      training_results=trained if keep_runs else {})


@dataclass
class MonteCarloResult:
    """Seeds of :func:`monte_carlo`; ``seeds[0]`` keeps its runs for the figures."""

    cfg: TeleopConfig
    methods: tuple
    seeds: list
    epochs: int
    wall_seconds: float

    @property
    def n_seeds(self):
        return len(self.seeds)

    def values(self, method, getter):
        """``getter(seed_result, method)`` over the seeds as an array (None -> NaN)."""
        out = [getter(s, method) for s in self.seeds]
        return np.array([np.nan if v is None else v for v in out], dtype=float)


def monte_carlo(cfg: TeleopConfig, n_seeds: int, methods=("baseline", "ANFIS", "SANFIS"),
                epochs=None, progress=None) -> MonteCarloResult:
    """Run :func:`run_seed` for seeds ``0 .. n_seeds - 1`` (runs of seed 0 kept).

    Parameters
    ----------
    cfg : TeleopConfig
    n_seeds : int
        Number of seeds (``>= 2`` for intervals).
    methods : sequence of str
    epochs : int, optional
        Overrides ``cfg.epochs``.
    progress : callable, optional
        Called with each finished :class:`SeedResult`.
    """
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int | np.integer) or n_seeds < 1:
        raise ValueError(f"n_seeds must be a positive integer, got {n_seeds!r}")
    start = time.perf_counter()
    seeds = []
    for k in range(int(n_seeds)):
        result = run_seed(cfg, k, methods, epochs=epochs, keep_runs=(k == 0))
        seeds.append(result)
        if progress is not None:
            progress(result)
    return MonteCarloResult(cfg=cfg, methods=tuple(methods), seeds=seeds,
                            epochs=cfg.epochs if epochs is None else int(epochs),
                            wall_seconds=time.perf_counter() - start)


def confidence_interval(values, level=0.95):
    """Mean and Student-t interval of the finite entries of ``values``
    (:func:`repro_core.stats.t_interval` with missing values dropped).

    Returns
    -------
    dict
        ``mean``, ``low``, ``high``, ``std``, ``n`` (finite values used), ``n_missing``;
        ``low``/``high`` are None when fewer than two finite values exist.
    """
    return t_interval(values, confidence=level, missing="drop").as_bounds()


def table1(mc: MonteCarloResult):
    """Table 1 rows: convergence time (simulated), training wall time and epochs, per method."""
    rows = {}
    for method in mc.methods:
        conv = mc.values(method, lambda s, m: s.convergence[m])
        row = {"convergence_time_s": confidence_interval(conv),
               "converged_fraction": float(np.mean(np.isfinite(conv))),
               "paper_s": PAPER_TABLES["table1"].get(method)}
        if METHODS[method].compensated:
            row["training_wall_s"] = confidence_interval(
                mc.values(method, lambda s, m: s.training[m]["wall_seconds"]))
            row["training_wall_to_converge_s"] = confidence_interval(
                mc.values(method, lambda s, m: s.training[m]["wall_seconds_to_converge"]))
            row["training_improvement_fraction"] = confidence_interval(
                mc.values(method, lambda s, m: 1.0 - s.training[m]["rmse_selected"]
                          / s.training[m]["rmse_first_epoch"]))
            row["epochs_to_converge"] = confidence_interval(
                mc.values(method, lambda s, m: s.training[m]["epochs_to_converge"]))
            row["training_rmse"] = confidence_interval(
                mc.values(method, lambda s, m: s.training[m]["final_rmse"]))
        rows[method] = row
    return rows


def error_tables(mc: MonteCarloResult):
    """Tables 2-4: per quantity and method, intervals of the signed mean and of the RMS."""
    tables = {"table2": {}, "table3": {}, "table4": {}}
    for key, (table, symbol, unit, description) in QUANTITIES.items():
        entry = {"symbol": symbol, "unit": unit, "description": description, "methods": {}}
        for method in mc.methods:
            paper = PAPER_TABLES[table].get(method, {}).get(key)
            entry["methods"][method] = {
                "mean": confidence_interval(mc.values(method, lambda s, m: s.statistics[m][key]["mean"])),
                "rms": confidence_interval(mc.values(method, lambda s, m: s.statistics[m][key]["rms"])),
                "paper": paper,
            }
        if "ANFIS" in mc.methods and "SANFIS" in mc.methods:
            for stat in ("mean", "rms"):
                a = mc.values("ANFIS", lambda s, m: s.statistics[m][key][stat])
                b = mc.values("SANFIS", lambda s, m: s.statistics[m][key][stat])
                diff = np.abs(b) - np.abs(a) if stat == "mean" else b - a
                entry[f"SANFIS_minus_ANFIS_{'abs_mean' if stat == 'mean' else 'rms'}"] = \
                    confidence_interval(diff)
        tables[table][key] = entry
    return tables


def verdicts(mc: MonteCarloResult, t1=None, tables=None):
    """One verdict per claim of the paper (Tables 1-4, 'convergent within 15 s').

    Rules (paired over seeds, 95 % Student-t intervals):

    * error tables: the paper claims SANFIS < ANFIS for every quantity, by the factor
      |ANFIS| / |SANFIS| of its printed values (6 to 2e5). "contradicted" if the interval of
      RMS(SANFIS) - RMS(ANFIS) lies above 0; "not reproduced (no difference resolved)" if it
      contains 0; if it lies below 0, "reproduced" when our ratio RMS(ANFIS) / RMS(SANFIS) is at
      least half the paper's factor, else "direction only" (SANFIS smaller, but by far less
      than the paper's factor).
    * Table 1: the ranges (ANFIS 20-25 s, SANFIS 15-20 s) are "reproduced" if the interval of
      our mean convergence time lies inside the range; the ordering claim (SANFIS faster)
      uses the paired difference like the error tables.
    * conv15: "reproduced" if every seed's SANFIS run converged and the upper end of the
      interval of the convergence time is <= 15 s.
    """
    t1 = table1(mc) if t1 is None else t1
    tables = error_tables(mc) if tables is None else tables
    out = {}
    both = "ANFIS" in mc.methods and "SANFIS" in mc.methods
    if both:
        for table, entries in tables.items():
            for key, entry in entries.items():
                diff = entry["SANFIS_minus_ANFIS_rms"]
                pa, ps = entry["methods"]["ANFIS"]["paper"], entry["methods"]["SANFIS"]["paper"]
                ma, ms = entry["methods"]["ANFIS"]["mean"]["mean"], entry["methods"]["SANFIS"]["mean"]["mean"]
                ra, rs = entry["methods"]["ANFIS"]["rms"]["mean"], entry["methods"]["SANFIS"]["rms"]["mean"]
                paper_ratio = abs(pa) / abs(ps) if ps else None
                our_ratio = ra / rs if rs else None
                verdict = _difference_verdict(diff)
                if verdict == "reproduced" and paper_ratio is not None and our_ratio is not None \
                        and our_ratio < 0.5 * paper_ratio:
                    verdict = "direction only"
                out[f"{table}:{key}"] = {
                    "claim": f"SANFIS error in {entry['symbol']} smaller than ANFIS "
                             f"(paper {pa:.4g} vs {ps:.4g})",
                    "verdict": verdict,
                    "paper_ratio_abs": paper_ratio,
                    "our_ratio_abs_mean": abs(ma) / abs(ms) if ms else None,
                    "our_ratio_rms": our_ratio,
                    "difference_rms": diff,
                }
        conv_a = mc.values("ANFIS", lambda s, m: s.convergence[m])
        conv_s = mc.values("SANFIS", lambda s, m: s.convergence[m])
        out["table1:order"] = {"claim": "SANFIS needs less (pre-training) convergence time than ANFIS",
                               "verdict": _difference_verdict(confidence_interval(conv_s - conv_a)),
                               "difference": confidence_interval(conv_s - conv_a)}
        for name in ("ANFIS", "SANFIS"):
            lo, hi = PAPER_TABLES["table1"][name]
            ci = t1[name]["convergence_time_s"]
            inside = (ci["low"] is not None and ci["n_missing"] == 0
                      and lo <= ci["low"] and ci["high"] <= hi)
            out[f"table1:{name}"] = {
                "claim": f"{name} convergence time {lo:g}-{hi:g} s",
                "verdict": "reproduced" if inside else "not reproduced",
                "ours": ci,
            }
    if "SANFIS" in mc.methods:
        ci = t1["SANFIS"]["convergence_time_s"]
        ok = ci["n_missing"] == 0 and ci["high"] is not None and ci["high"] <= PAPER_TABLES["conv15"]
        out["conv15"] = {"claim": "with SANFIS all trajectories converge within 15 s",
                         "verdict": "reproduced" if ok else "not reproduced", "ours": ci}
    return out


# ============================================================================ checks

def integration_check(cfg: TeleopConfig, run: TeleopRun, terrain, horizon=2.0):
    """Replay a run's held inputs with RK4 and with solve_ivp/Radau; largest state differences.

    Parameters
    ----------
    cfg : TeleopConfig
    run : TeleopRun
        Source of the input sequence (open loop: the inputs are replayed, not recomputed).
    terrain : dynamics.Terrain
        The terrain of the run.
    horizon : float, optional
        Seconds replayed from t = 0.

    Returns
    -------
    dict
        ``max_abs_difference`` per state name (at the control instants), ``horizon``,
        ``rk4_seconds``, ``radau_seconds``.
    """
    n = min(int(round(horizon / cfg.control_period)), run.n_samples)
    plant = dynamics.TeleopPlant(cfg, terrain, dynamics.WaypointCommand(cfg.test_waypoints))
    inputs = np.column_stack([run.tau_m, run.tau_s, run.taubar_m, run.taubar_s, run.dhat,
                              np.zeros((run.n_samples, 2))])
    x_rk = plant.initial_state()
    x_ref = x_rk.copy()
    worst = np.zeros(dynamics.N_STATES)
    t_rk = t_ref = 0.0
    for k in range(n):
        t = k * cfg.control_period
        s = time.perf_counter()
        x_rk = plant.step(t, x_rk, inputs[k])
        t_rk += time.perf_counter() - s
        s = time.perf_counter()
        x_ref = plant.step_reference(t, x_ref, inputs[k])
        t_ref += time.perf_counter() - s
        worst = np.maximum(worst, np.abs(x_rk - x_ref))
    return {"horizon": n * cfg.control_period,
            "max_abs_difference": dict(zip(dynamics.STATE_NAMES, worst.tolist())),
            "rk4_seconds": t_rk, "radau_seconds": t_ref}


def passivity_vs_period(cfg: TeleopConfig, periods, horizon=20.0, seed=0):
    """Shortfall of the slave's (5) below ``-gamma`` as a function of the control period.

    Runs the uncompensated controller without noise on the nominal terrain for each
    period ``h`` (RK4 step kept at ``cfg.integration_step``), and reports the minimum of the
    exact integral (5) of the slave and of the master, the coupled supply, and
    ``max |P5_s - (V_s(t) - V_s(0))|`` (the part of (5) that is not storage: the effect of
    holding the passivation (6) over a period).

    Returns
    -------
    list of dict
    """
    rows = []
    for h in periods:
        substeps = max(1, int(round(h / cfg.integration_step)))
        c = replace(cfg, control_period=float(h), substeps=substeps, encoder_speed_noise=0.0,
                    device_velocity_noise=0.0, human_tremor_std=0.0)
        n = int(round(horizon / c.control_period))
        run = simulate(c, dynamics.nominal_terrain(c), dynamics.WaypointCommand(c.test_waypoints),
                       TeleopController(c), draw_noise(c, n, np.random.default_rng(seed)),
                       horizon=n * c.control_period)
        report = passivity_report(run, c)
        series, summary = report["series"], report["summary"]
        rows.append({"h_s": float(h), "min_P5_s_J": summary["P5_s"]["minimum"],
                     "min_P5_m_J": summary["P5_m"]["minimum"],
                     "min_P_coupled_J": summary["P_coupled"]["minimum"],
                     "max_abs_P5_s_minus_storage_J": float(np.max(np.abs(series["P5_s"] - series["storage_s"])))})
    return rows


def accumulator_rule_study(cfg: TeleopConfig, rules=("rectangle", "trapezoid", "simpson13", "simpson38"),
                           seed=0):
    """Effect of the quadrature rule of ``e_s`` (9) alone: uncompensated controller, nominal
    terrain, test command, with and without sensor/operator noise (same noise for every rule).

    Returns
    -------
    list of dict
        ``noise`` (bool), ``rule`` and the RMS errors of ``q_s``, ``qd_s``, ``qdd_s``.
    """
    rows = []
    n = int(round(cfg.test_horizon / cfg.control_period))
    for noisy in (True, False):
        c = cfg if noisy else replace(cfg, encoder_speed_noise=0.0, device_velocity_noise=0.0,
                                      human_tremor_std=0.0)
        noise = draw_noise(c, n, np.random.default_rng(seed))
        for rule in rules:
            run = simulate(c, dynamics.nominal_terrain(c), dynamics.WaypointCommand(c.test_waypoints),
                           TeleopController(c, rule), noise)
            stats = error_statistics(run, c)
            rows.append({"noise": noisy, "rule": rule, "rms_q_s": stats["q_s"]["rms"],
                         "rms_qd_s": stats["qd_s"]["rms"], "rms_qdd_s": stats["qdd_s"]["rms"]})
    return rows


# ============================================================================ results

def results_payload(mc: MonteCarloResult, *, quick: bool, extra=None):
    """Everything of teleop.json except the headline (schema in report/README.md).

    Machine-dependent wall-clock times (training time, simulation time) are left out, so
    that two builds write identical files; the notebook displays them.
    """
    from .config import deviations

    cfg = mc.cfg
    t1 = table1(mc)
    # wall-clock entries depend on the machine: shown in the notebook, never written to the
    # results file (two builds must write identical results)
    t1 = {m: {k: v for k, v in row.items() if not k.startswith("training_wall")} for m, row in t1.items()}
    tables = error_tables(mc)
    verdict = verdicts(mc, t1, tables)
    passivity_rows = {}
    for method in mc.methods:
        rows = {}
        for key in mc.seeds[0].passivity[method]:
            minima = mc.values(method, lambda s, m, key=key: s.passivity[m][key]["minimum"])
            rows[key] = {"minimum_over_seeds": float(np.min(minima)),
                         "minimum": confidence_interval(minima),
                         "gamma": mc.seeds[0].passivity[method][key]["gamma"],
                         "passive_all_seeds": bool(all(s.passivity[method][key]["passive"]
                                                       for s in mc.seeds))}
        passivity_rows[method] = rows
    payload = {
        "config": cfg.to_dict(),
        "deviations": [d.__dict__ for d in deviations(cfg)],
        "methods": {m: METHODS[m].__dict__ for m in mc.methods},
        "monte_carlo": {"n_seeds": mc.n_seeds, "epochs": mc.epochs, "interval": "95% Student t",
                        "seeds": [s.seed for s in mc.seeds]},
        "table1": t1,
        "table2": tables["table2"],
        "table3": tables["table3"],
        "table4": tables["table4"],
        "verdicts": verdict,
        "passivity": passivity_rows,
        "per_seed": [{"seed": s.seed, "terrain": s.terrain.to_dict(), "convergence": s.convergence,
                      "statistics": s.statistics,
                      "training": {m: {k: v for k, v in row.items() if not k.startswith("wall_")}
                                   for m, row in s.training.items()}}
                     for s in mc.seeds],
        "paper": PAPER_TABLES,
        "quick": bool(quick),
    }
    if extra:
        payload.update(extra)
    return payload


# ============================================================================ presentation

def table1_frame(payload):
    """Table 1 of the payload as a :class:`pandas.DataFrame` (mean [95% interval])."""
    import pandas as pd

    rows = []
    for method, row in payload["table1"].items():
        paper = row.get("paper_s")
        rows.append({
            "method": method,
            "paper (s)": "-" if paper is None else f"{paper[0]:g}-{paper[1]:g}",
            "convergence time, simulated (s)": _fmt_ci(row["convergence_time_s"]),
            "converged runs": f"{row['converged_fraction']:.0%}",
            "training, wall-clock (s)": _fmt_ci(row.get("training_wall_s"), 3) if "training_wall_s" in row else "-",
            "wall-clock to 90% of improvement (s)": (_fmt_ci(row.get("training_wall_to_converge_s"), 3)
                                                     if "training_wall_to_converge_s" in row else "-"),
            "epochs to 90% of improvement": (_fmt_ci(row.get("epochs_to_converge"), 3)
                                             if "epochs_to_converge" in row else "-"),
            "training RMSE (N m)": _fmt_ci(row.get("training_rmse"), 4) if "training_rmse" in row else "-",
        })
    return pd.DataFrame(rows).set_index("method")


def error_table_frame(payload, table, statistic="mean"):
    """Table 2, 3 or 4 of the payload: paper value and our interval per quantity and method."""
    import pandas as pd

    rows = []
    for key, entry in payload[table].items():
        row = {"quantity": f"{entry['symbol']} ({entry['unit']})"}
        for method, values in entry["methods"].items():
            if values["paper"] is not None:
                row[f"{method} paper"] = f"{values['paper']:.4g}"
            row[f"{method} ours ({statistic})"] = _fmt_ci(values[statistic], 3)
        rows.append(row)
    return pd.DataFrame(rows).set_index("quantity")


def verdict_frame(payload):
    """One row per claim: the claim, the verdict and the numbers it rests on."""
    import pandas as pd

    rows = []
    for key, v in payload["verdicts"].items():
        detail = ""
        if "difference_rms" in v:
            detail = (f"RMS(SANFIS) - RMS(ANFIS) = {_fmt_ci(v['difference_rms'], 3)}; |ANFIS|/|SANFIS|: "
                      f"paper {v['paper_ratio_abs']:.3g}, ours (mean) "
                      f"{'n/a' if v['our_ratio_abs_mean'] is None else format(v['our_ratio_abs_mean'], '.4g')}, "
                      f"ours (RMS) {'n/a' if v['our_ratio_rms'] is None else format(v['our_ratio_rms'], '.4g')}")
        elif "difference" in v:
            detail = f"T(SANFIS) - T(ANFIS) = {_fmt_ci(v['difference'], 3)} s"
        elif "ours" in v:
            detail = f"ours {_fmt_ci(v['ours'], 3)} s"
        rows.append({"claim id": key, "claim": v["claim"], "verdict": v["verdict"], "evidence": detail})
    return pd.DataFrame(rows).set_index("claim id")


def passivity_frame(payload):
    """Smallest value of every energy integral over all seeds, with gamma, per method."""
    import pandas as pd

    rows = []
    for method, entries in payload["passivity"].items():
        for key, row in entries.items():
            rows.append({"method": method, "integral": key, "gamma": row["gamma"],
                         "smallest value over seeds": row["minimum_over_seeds"],
                         "minimum, mean [95%]": _fmt_ci(row["minimum"], 3),
                         ">= -gamma in every seed": row["passive_all_seeds"]})
    return pd.DataFrame(rows).set_index(["method", "integral"])


_REPORT_VERDICT = {"reproduced": "reproduced", "direction only": "not reproduced", "contradicted": "not reproduced",
                   "not reproduced (no difference resolved)": "not reproduced", "not reproduced": "not reproduced",
                   "undecided (fewer than 2 seeds)": "not reproduced"}


def claims(payload, *, page, cell_tag):
    """Rows of the report's claims table (schema in report/README.md) from the verdicts.

    The detailed verdict of :func:`verdicts` is mapped to the report's four words and kept
    in the reason: "direction only" (SANFIS smaller, but by far less than the paper's factor)
    counts as "not reproduced", since the claims are the printed magnitudes; "contradicted" and
    "no difference resolved" are "not reproduced" too.
    """
    rows = []
    for key, v in payload["verdicts"].items():
        table = key.split(":")[0]
        target = "teleop:conv15" if key == "conv15" else f"teleop:{table}"
        if "difference_rms" in v:
            ci, ours = v["difference_rms"], f"RMS ratio ANFIS/SANFIS {v['our_ratio_rms']:.3f}"
            paper = f"|ANFIS|/|SANFIS| = {v['paper_ratio_abs']:.3g}" if v["paper_ratio_abs"] else "n/a"
            reason = (f"{v['verdict']}: ANFIS and SANFIS errors differ by a factor {v['our_ratio_rms']:.3f} (RMS), "
                      f"the paper's by {v['paper_ratio_abs']:.3g}; interval: RMS(SANFIS) - RMS(ANFIS)"
                      if v["paper_ratio_abs"] else f"{v['verdict']}; interval: RMS(SANFIS) - RMS(ANFIS)")
        elif "difference" in v:
            ci, ours, paper = v["difference"], f"{v['difference']['mean']:.3g} s", "SANFIS faster"
            reason = f"{v['verdict']}: no faster convergence resolved; interval: SANFIS - ANFIS convergence time (simulated s)"
        else:
            ci = v.get("ours")
            ours = f"{ci['mean']:.3g} s" if ci and ci.get("mean") is not None else "n/a"
            paper = v["claim"].split(" ", 1)[-1]
            reason = f"{v['verdict']}; simulated time until the tracking error stays in the band"
        interval = [ci["low"], ci["high"]] if ci and ci.get("low") is not None else None
        rows.append({"target": target, "claim": v["claim"], "paper_value": paper, "ours": ours, "ci95": interval,
                     "verdict": _REPORT_VERDICT.get(v["verdict"], "not reproduced"), "reason": reason,
                     "page": page, "cell_tag": cell_tag})
    return rows


def headline(payload):
    """The few numbers the report index shows for this notebook."""
    verdict = payload["verdicts"]
    error_keys = [k for k in verdict if k.startswith(("table2", "table3", "table4"))]
    counts = {}
    for k in error_keys:
        counts[verdict[k]["verdict"]] = counts.get(verdict[k]["verdict"], 0) + 1
    out = {f"Tables 2-4 'SANFIS < ANFIS' ({len(error_keys)} claims)":
           ", ".join(f"{n} {v}" for v, n in sorted(counts.items()))}
    if "table4:qd_s" in verdict:
        v = verdict["table4:qd_s"]
        out[f"RMS ratio ANFIS/SANFIS of q̇_s error (paper |ratio| {v['paper_ratio_abs']:.3g})"] = \
            round(v["our_ratio_rms"], 4)
    t1 = payload["table1"]
    for method in ("ANFIS", "SANFIS"):
        if method in t1:
            out[f"convergence time {method}, simulated s (paper {t1[method]['paper_s'][0]:g}-{t1[method]['paper_s'][1]:g})"] = \
                _fmt_ci(t1[method]["convergence_time_s"], 3)
    p = payload["passivity"].get("SANFIS") or next(iter(payload["passivity"].values()))
    out["smallest (5) slave / coupled supply, J (gamma = 0)"] = (
        f"{p['P5_s']['minimum_over_seeds']:.3g} / {p['P_coupled']['minimum_over_seeds']:.3g}")
    return out


# ============================================================================ helpers

def _passivation_pair(cfg, qd_m, omega):
    """(6) for one sample, without the array checks of :func:`passivity.passivation_inputs`."""
    return (-cfg.master_mass * cfg.gamma_master_cross * omega,
            cfg.wheel_friction * omega - cfg.wheel_inertia * cfg.gamma * qd_m)


def _difference_verdict(ci):
    if ci["low"] is None:
        return "undecided (fewer than 2 seeds)"
    if ci["high"] < 0:
        return "reproduced"
    if ci["low"] > 0:
        return "contradicted"
    return "not reproduced (no difference resolved)"


def _fmt_ci(ci, digits=4):
    if ci is None or ci.get("mean") is None:
        return "n/a"
    if ci.get("low") is None:
        return f"{ci['mean']:.{digits}g}"
    return f"{ci['mean']:.{digits}g} [{ci['low']:.{digits}g}, {ci['high']:.{digits}g}]"
