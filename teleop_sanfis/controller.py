"""The discrete teleoperation controller and one closed-loop run: (4), (6), (9), (11), (17).

Controller (one control period, zero-order hold)
    ``omega_cmd = -Gamma q_m``, ``Theta_s = omega + Gamma q_m`` (4),
    ``e_s = int Theta_s dt`` (9) by :class:`~teleop_sanfis.quadrature.RunningIntegral`,
    ``taubar_s = b_w omega - I_w Gamma qd_m`` (6, :func:`teleop_sanfis.passivity.passivation_inputs`),
    ``tauhat_s = -K_s Theta_s - K_e e_s + dhat`` (11), ``tau_s = sat(taubar_s + tauhat_s)`` (17);
    master ``tau_m = taubar_m - K_f Theta_s`` with ``taubar_m = -M_m Gamma_m omega`` (0 for
    ``Gamma_m = 0``). The fuzzy term ``dhat`` of (17) is a trained ANFIS
    (:class:`FuzzyCompensator`) or absent (the uncompensated passivity controller).
Compared methods (:data:`METHODS`)
    The paper's ANFIS and SANFIS (Simpson 1/3 rule along time, Section 4.4), the trapezoid and
    Simpson 3/8 rules it names as alternatives, SANFIS with Layer 1 read as printed
    (``"layer1_printed"``: ``h/3 [e_R^2 + 3 e_L^2]`` over the two wheel signals, e_s by
    Simpson 1/3), and the uncompensated controller as the reference. A method fixes the
    error weighting of the compensator training (:func:`teleop_sanfis.anfis.error_weights`,
    restarted on each wheel's series) and the quadrature rule of ``e_s`` (9).
One run (:func:`simulate`)
    The plant of :mod:`teleop_sanfis.dynamics` under the controller, sampled at ``t_k = k h``,
    with pre-drawn sensor and operator noise (:func:`draw_noise`), so that every method of a
    Monte Carlo seed sees the same realization.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import dynamics, passivity, quadrature
from .anfis import ANFIS
from .config import TeleopConfig

__all__ = [
    "MethodSpec",
    "METHODS",
    "SensorNoise",
    "draw_noise",
    "FuzzyCompensator",
    "TeleopController",
    "TeleopRun",
    "simulate",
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
    "layer1_printed": MethodSpec("layer1_printed", "layer1_printed", "simpson13", True),
}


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
        if not isinstance(model, ANFIS):
            raise ValueError("model must be an ANFIS with n_inputs=3")
        if model.consequent_coefficients is None or not hasattr(model, "n_features_in_"):
            raise ValueError("model must be fitted")
        if model.n_features_in_ != 3:
            raise ValueError(f"model must be an ANFIS with n_inputs=3, got {model.n_features_in_}")
        self.model = model
        self.torque_limit = float(torque_limit)

    def __call__(self, features):
        """Torques (N m) for the two wheels from ``features`` of shape (2, 3)."""
        out = self.model.predict_unchecked(np.asarray(features, dtype=float))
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
        quadrature.check_rule(accumulator_rule)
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
        taubar_m, taubar_s = passivity.passivation_inputs(c, qd_m, omega)
        tauhat_s = -c.slave_damping_gain * big_theta_s - c.slave_stiffness_gain * e_s + dhat
        tau_s = np.clip(taubar_s + tauhat_s, -c.torque_limit, c.torque_limit)
        tau_m = taubar_m - c.force_feedback_gain * big_theta_s
        return {"tau_m": tau_m, "tau_s": tau_s, "taubar_m": taubar_m, "taubar_s": taubar_s,
                "dhat": dhat, "big_theta_s": big_theta_s, "e_s": e_s, "features": features}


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
