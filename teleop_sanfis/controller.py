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
    Simpson 1/3), the slave's Layer 1 in full (``"layer1_slave"``: ``h/3 [(e_R - e_L)^2 + 3 e_L^2 + ...]``,
    :mod:`teleop_sanfis.layer1`), and the uncompensated controller as the reference. A method fixes the
    error weighting of the compensator training (:func:`teleop_sanfis.anfis.error_weights`,
    restarted on each wheel's series) and the quadrature rule of ``e_s`` (9).
One run (:func:`simulate`)
    The plant of :mod:`teleop_sanfis.dynamics` under the controller, sampled at ``t_k = k h``,
    with pre-drawn sensor and operator noise (:func:`draw_noise`), so that every method of a
    Monte Carlo seed sees the same realization. With the RK4 plant the loop runs on plain
    floats (the controller written out per wheel, the fuzzy network's forward pass with only
    the numpy calls whose rounding numpy owns), bit-identical to the loop through
    :meth:`TeleopController.control` on arrays and about half its cost
    (``benchmarks/bench_teleop.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import dynamics, kernel, passivity, quadrature
from .anfis import ANFIS
from .compensators import (SLAVE_INPUTS, DisturbanceObserver, ObserverCompensator, PerfectCompensator,
                          input_index)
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
        Whether the fuzzy compensator is trained and used (False = no fuzzy network).
    kind : {"fuzzy", "none", "observer", "perfect"}
        The compensator in the loop: the fuzzy network, none (the passivity controller alone),
        the disturbance observer or the true load (:mod:`teleop_sanfis.compensators`).
    """

    name: str
    error_rule: str | None
    accumulator_rule: str
    compensated: bool
    kind: str = "fuzzy"


#: Methods by name: the two of the paper, the two comparisons it names, the uncompensated
#: passivity controller as the reference, and the two references of the ceiling (a disturbance
#: observer, the true load).
METHODS = {
    "baseline": MethodSpec("baseline", None, "rectangle", False, "none"),
    "observer": MethodSpec("observer", None, "rectangle", False, "observer"),
    "perfect": MethodSpec("perfect", None, "rectangle", False, "perfect"),
    "ANFIS": MethodSpec("ANFIS", None, "rectangle", True),
    "SANFIS": MethodSpec("SANFIS", "simpson13", "simpson13", True),
    "trapezoid": MethodSpec("trapezoid", "trapezoid", "trapezoid", True),
    "simpson38": MethodSpec("simpson38", "simpson38", "simpson38", True),
    "layer1_printed": MethodSpec("layer1_printed", "layer1_printed", "simpson13", True),
    "layer1_slave": MethodSpec("layer1_slave", "layer1_slave", "simpson13", True),
}


@dataclass(frozen=True)
class SensorNoise:
    """Pre-drawn noise of one run, shape (n, 2) each (right, left).

    Drawing the noise before the run lets every method of a seed see the same realization.
    """

    encoder_speed: np.ndarray
    device_velocity: np.ndarray
    human_force: np.ndarray
    ground_speed: np.ndarray | None = None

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
    encoder = cfg.encoder_speed_noise * rng.standard_normal(shape)
    device = cfg.device_velocity_noise * rng.standard_normal(shape)
    human = cfg.human_tremor_std * rng.standard_normal(shape)
    # drawn last, so the first three streams are those drawn before the ground-speed sensor existed
    ground = cfg.ground_speed_noise * rng.standard_normal(shape)
    return SensorNoise(encoder_speed=encoder, device_velocity=device, human_force=human, ground_speed=ground)


class FuzzyCompensator:
    """The fuzzy term of (17): a trained ANFIS evaluated on each wheel's inputs.

    Parameters
    ----------
    model : ANFIS
        Fitted network, one input per name of ``inputs``.
    torque_limit : float
        Output clipping (N m), so that extrapolation cannot command more than the motor.
    inputs : sequence of str, optional
        Names of :data:`teleop_sanfis.compensators.SLAVE_INPUTS` the network sees (the columns
        of the controller's slave inputs); None: the three master-side features of
        :meth:`TeleopController.features`.
    """

    def __init__(self, model: ANFIS, torque_limit: float, inputs=None):
        if not isinstance(model, ANFIS):
            raise ValueError("model must be an ANFIS")
        if model.consequent_coefficients is None or not hasattr(model, "n_features_in_"):
            raise ValueError("model must be fitted")
        expected = 3 if inputs is None else len(inputs)
        if model.n_features_in_ != expected:
            raise ValueError(f"model must be an ANFIS with n_inputs={expected} (one per input), got {model.n_features_in_}")
        self.model = model
        self.torque_limit = float(torque_limit)
        self.signal = "master" if inputs is None else "slave"
        self._columns = None if inputs is None else input_index(inputs)

    def __call__(self, features):
        """Torques (N m) for the two wheels from ``features`` of shape (2, 3) (master-side) or
        the slave inputs of shape (2, len(SLAVE_INPUTS))."""
        features = np.asarray(features, dtype=float)
        if self._columns is not None:
            features = features[:, self._columns]
        out = self.model.predict_unchecked(features)
        return np.clip(out, -self.torque_limit, self.torque_limit)

    def _lean(self):
        """A function ``rows -> (torque_R, torque_L)`` equal to :meth:`__call__` on the two wheels'
        input rows (lists of floats, the network's columns already selected), for a
        controller's inner loop.

        Layers 1-5 of :class:`~teleop_sanfis.anfis.ANFIS` on plain floats, except the two
        operations whose rounding depends on numpy's kernels, which stay numpy calls of the same
        shapes as in :meth:`ANFIS.predict_unchecked`: the power ``|u|^(2b)`` (a vectorized
        ``pow``) and the rule outputs ``[x, 1] @ theta^T`` (BLAS, fused multiply-adds); the sums
        over the rules follow numpy's order (the firing strengths, a column-major array, in
        sequence; the weighted outputs pairwise, :func:`_numpy_sum`). The result is
        the same, bit for bit (``tests/teleop_sanfis/test_fast_loop.py``), with a fraction of
        the numpy calls. Call it under ``np.errstate(over="ignore")``, as :class:`ANFIS` evaluates
        the power (a far input overflows it to inf, a grade of 0).
        """
        m = self.model
        centers, widths = m.mf_centers_.tolist(), m.mf_widths_.tolist()
        slopes = m.mf_slopes_[None]
        coefficients_t = m.consequent_coefficients_.T
        rules = [list(enumerate(row)) for row in m.rule_mf_indices.tolist()]
        terms = [list(zip(c, w)) for c, w in zip(centers, widths)]
        limit = self.torque_limit

        def evaluate(rows):
            squares = [[[((x - c) / a) * ((x - c) / a) for c, a in term] for x, term in zip(row, terms)]
                       for row in rows]
            mu = [[[1.0 / (1.0 + z) for z in per_input] for per_input in per_row]
                  for per_row in (np.array(squares) ** slopes).tolist()]
            outputs = (np.array([row + [1.0] for row in rows]) @ coefficients_t).tolist()
            torques = []
            for grades, rule_out in zip(mu, outputs):
                strengths = []
                for rule in rules:
                    w = grades[rule[0][0]][rule[0][1]]
                    for i, j in rule[1:]:
                        w = w * grades[i][j]
                    strengths.append(w)
                total = strengths[0]         # ANFIS's strengths are a column-major array: summed in order
                for w in strengths[1:]:
                    total += w
                if not total > 0.0:
                    total = 1.0              # no rule fires -> output 0
                y = _numpy_sum([(w / total) * f for w, f in zip(strengths, rule_out)])
                torques.append(min(max(y, -limit), limit))
            return torques[0], torques[1]

        return evaluate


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
        """Start a new run (clears the accumulated error and the load observer)."""
        self._accumulator = quadrature.RunningIntegral(self.cfg.control_period, self.accumulator_rule)
        if not hasattr(self, "observer"):
            self.observer = DisturbanceObserver(self.cfg)
        self.observer.reset()

    @property
    def signal(self):
        """What the compensator reads: ``"master"``, ``"slave"`` or ``"true_load"`` (None without one)."""
        return None if self.compensator is None else getattr(self.compensator, "signal", "master")

    def features(self, q_m, qd_m):
        """Compensator inputs per wheel, shape (2, 3): the wheel's commanded speed
        ``-Gamma q_m,j``, its commanded acceleration ``-Gamma qd_m,j`` and the other wheel's
        commanded acceleration (row 0 right wheel, row 1 left wheel)."""
        g = self.cfg.gamma
        speed = -g * np.asarray(q_m, dtype=float)
        accel = -g * np.asarray(qd_m, dtype=float)
        return np.array([[speed[0], accel[0], accel[1]], [speed[1], accel[1], accel[0]]])

    def control(self, q_m, qd_m, omega, ground_speed=None, true_load=None):
        """One control period from the measurements.

        Parameters
        ----------
        q_m, qd_m : ndarray, shape (2,)
            Measured device position (m) and velocity (m/s).
        omega : ndarray, shape (2,)
            Measured wheel speeds (rad/s).
        ground_speed : ndarray, shape (2,), optional
            Measured ground speed of each wheel (m/s), for the ``"slip_rate"`` input (0 without).
        true_load : ndarray, shape (2,), optional
            The simulator's ``r F`` (only for a compensator reading ``"true_load"``).

        Returns
        -------
        dict
            ``inputs`` (for :meth:`TeleopPlant.step`), ``big_theta_s``, ``e_s``,
            ``dhat``, ``features``, ``slave_features``, ``tau_m``, ``tau_s``, ``taubar_m``, ``taubar_s``.
        """
        c = self.cfg
        big_theta_s = omega + c.gamma * q_m
        e_s = np.asarray(self._accumulator.update(big_theta_s), dtype=float)
        features = self.features(q_m, qd_m)
        estimate = self.observer.update(omega)
        ground = np.zeros(2) if ground_speed is None else np.asarray(ground_speed, dtype=float)
        # columns in the order of compensators.SLAVE_INPUTS
        slave = np.column_stack([features, omega, big_theta_s, e_s, c.wheel_radius * omega - ground, estimate])
        signal = self.signal
        if signal is None:
            dhat = np.zeros(2)
        elif signal == "master":
            dhat = np.asarray(self.compensator(features))
        elif signal == "slave":
            dhat = np.asarray(self.compensator(slave))
        else:
            if true_load is None:
                raise ValueError("this compensator needs the true load: pass true_load")
            dhat = np.asarray(self.compensator(true_load))
        taubar_m, taubar_s = passivity.passivation_inputs(c, qd_m, omega)
        tauhat_s = -c.slave_damping_gain * big_theta_s - c.slave_stiffness_gain * e_s + dhat
        tau_s = np.clip(taubar_s + tauhat_s, -c.torque_limit, c.torque_limit)
        self.observer.applied(tau_s)
        tau_m = taubar_m - c.force_feedback_gain * big_theta_s
        return {"tau_m": tau_m, "tau_s": tau_s, "taubar_m": taubar_m, "taubar_s": taubar_s,
                "dhat": dhat, "big_theta_s": big_theta_s, "e_s": e_s, "features": features,
                "slave_features": slave}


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
    slave_features: np.ndarray | None = None    # (n, 2, len(SLAVE_INPUTS)), see compensators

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
    controller.reset()
    start = time.perf_counter()
    if integrator == "rk4":
        with np.errstate(over="ignore"):      # the fuzzy network's power, as in ANFIS
            states, inputs, rec, features, slave_features = _closed_loop(cfg, plant, controller, noise, n)
    else:
        states, inputs, rec, features, slave_features = _closed_loop_reference(
            cfg, plant, plant.step_reference, controller, noise, n)
    times = np.arange(n) * h
    signals = plant.signals_along(times, states[:-1], inputs)
    elapsed = time.perf_counter() - start
    return TeleopRun(method=method, t=times, states=states, features=features, slave_features=slave_features,
                     simulation_seconds=elapsed, tau_m=inputs[:, 0:2], tau_s=inputs[:, 2:4],
                     taubar_m=inputs[:, 4:6], taubar_s=inputs[:, 6:8], dhat=inputs[:, 8:10],
                     **rec, **signals)


# --------------------------------------------------------------------------- private helpers

def _closed_loop_reference(cfg, plant, step, controller, noise, n):
    """The closed loop one period at a time through :meth:`TeleopController.control` and
    ``step(t, x, u)`` (numpy arrays throughout): the Radau path of :func:`simulate`, and the
    reference :func:`_closed_loop` is tested against."""
    h = cfg.control_period
    x = plant.initial_state()
    states = np.empty((n + 1, dynamics.N_STATES))
    inputs = np.empty((n, dynamics.N_INPUTS))
    rec = {key: np.empty((n, 2)) for key in ("big_theta_s_measured", "e_s_controller", "omega_measured")}
    features = np.empty((n, 2, 3))
    slave_features = np.empty((n, 2, len(SLAVE_INPUTS)))
    needs_load = controller.signal == "true_load"
    ground_noise = np.zeros((n, 2)) if noise.ground_speed is None else noise.ground_speed
    b = cfg.half_track
    for k in range(n):
        t = k * h
        states[k] = x
        omega_meas = x[6:8] + noise.encoder_speed[k]
        qd_m_meas = x[2:4] + noise.device_velocity[k]
        ground = np.array([x[8] + b * x[9], x[8] - b * x[9]]) + ground_noise[k]
        load = plant.wheel_load(x) if needs_load else None
        out = controller.control(x[0:2], qd_m_meas, omega_meas, ground, load)
        u = np.concatenate([out["tau_m"], out["tau_s"], out["taubar_m"], out["taubar_s"],
                            out["dhat"], noise.human_force[k]])
        inputs[k] = u
        rec["big_theta_s_measured"][k] = out["big_theta_s"]
        rec["e_s_controller"][k] = out["e_s"]
        rec["omega_measured"][k] = omega_meas
        features[k] = out["features"]
        slave_features[k] = out["slave_features"]
        x = step(t, x, u)
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"simulation diverged at t = {t + h:g} s")
    states[n] = x
    return states, inputs, rec, features, slave_features


def _closed_loop(cfg, plant, controller, noise, n):
    """:func:`_closed_loop_reference` with the RK4 plant, on plain floats.

    The controller of :meth:`TeleopController.control` (the accumulator (9) of
    :class:`~teleop_sanfis.quadrature.RunningIntegral`, the load observer of
    :class:`~teleop_sanfis.compensators.DisturbanceObserver`, (6), (11), (17)) is written out
    per wheel with the same floating-point operations in the same order on floats, and the
    plant is advanced by the compiled :func:`teleop_sanfis.kernel.advance_period`; the results
    are bit-identical to the reference loop (``tests/teleop_sanfis/test_fast_loop.py``).
    A fuzzy compensator is evaluated by :meth:`FuzzyCompensator._lean`.

    For no compensator, the load observer, the true load and a fuzzy network (up to
    :data:`teleop_sanfis.kernel.MAX_RULES` rules) with a rule of
    :data:`teleop_sanfis.kernel.LOOP_RULES`, the whole loop runs compiled
    (:func:`teleop_sanfis.kernel.closed_loop`, the same arithmetic again, bit-identical); the
    Python loop below is kept for any other compensator (a callable).
    """
    c = cfg
    h = c.control_period
    gamma, r, b = c.gamma, c.wheel_radius, c.half_track
    neg_gamma = -gamma
    limit = c.torque_limit
    k_s, k_e, k_f = c.slave_damping_gain, c.slave_stiffness_gain, c.force_feedback_gain
    bar_m = -c.master_mass * c.gamma_master_cross          # taubar_m = bar_m qd_s (6)
    b_w, iw_gamma = c.wheel_friction, c.wheel_inertia * c.gamma
    observer = controller.observer
    o_friction, o_inertia, o_h, o_alpha = observer.friction, observer.inertia, observer.h, observer.alpha
    accumulate = _pair_integral(h, controller.accumulator_rule)
    compensator = controller.compensator
    signal = controller.signal
    kind = ("none" if signal is None else "fuzzy" if type(compensator) is FuzzyCompensator
            else "observer" if type(compensator) is ObserverCompensator
            else "perfect" if type(compensator) is PerfectCompensator else "callable")
    ground_noise = np.zeros((n, 2)) if noise.ground_speed is None else noise.ground_speed
    if (kind in kernel.LOOP_KINDS and controller.accumulator_rule in kernel.LOOP_RULES
            and (kind != "fuzzy" or compensator.model.n_rules <= kernel.MAX_RULES)):
        fuzzy = None
        if kind == "fuzzy":
            m = compensator.model
            fuzzy = (list(range(3)) if compensator._columns is None else compensator._columns, m.mf_centers_,
                     m.mf_widths_, m.mf_slopes_[None], m.consequent_coefficients_.T, m.rule_mf_indices)
        constants = (h, gamma, r, b, limit, k_s, k_e, k_f, bar_m, b_w, iw_gamma, o_friction, o_inertia, o_h, o_alpha)
        states, inputs, slave_features, diverged = kernel.closed_loop(
            plant.arrays, kind, controller.accumulator_rule, constants,
            (noise.encoder_speed, noise.device_velocity, noise.human_force, ground_noise), n, fuzzy)
        if diverged >= 0:
            raise FloatingPointError(f"simulation diverged at t = {diverged * h + h:g} s")
        rec = {"big_theta_s_measured": slave_features[:, :, 4].copy(),
               "e_s_controller": slave_features[:, :, 5].copy(),
               "omega_measured": slave_features[:, :, 3].copy()}
        return states, inputs, rec, slave_features[:, :, :3].copy(), slave_features
    if kind == "fuzzy":
        lean = compensator._lean()
        columns = compensator._columns
    enc = noise.encoder_speed[:n].tolist()
    dev = noise.device_velocity[:n].tolist()
    human = noise.human_force[:n].tolist()
    ground_noise = ground_noise[:n].tolist()
    arrays = plant.arrays
    advance = kernel.advance_period
    isfinite = math.isfinite
    x_array = plant.initial_state()
    x = x_array.tolist()
    states, inputs, slave_rows = [], [], []
    est_r = est_l = 0.0
    prev = None
    torque_r = torque_l = 0.0
    for k in range(n):
        t = k * h
        states.append(x)
        q_r, q_l = x[0], x[1]
        om_r, om_l = x[6] + enc[k][0], x[7] + enc[k][1]
        qd_r, qd_l = x[2] + dev[k][0], x[3] + dev[k][1]
        g_r = x[8] + b * x[9] + ground_noise[k][0]
        g_l = x[8] - b * x[9] + ground_noise[k][1]
        # TeleopController.control
        bt_r, bt_l = om_r + gamma * q_r, om_l + gamma * q_l
        if not (isfinite(bt_r) and isfinite(bt_l)):
            raise ValueError("sample must be finite")
        e_r, e_l = accumulate(bt_r, bt_l)
        sp_r, sp_l = neg_gamma * q_r, neg_gamma * q_l
        ac_r, ac_l = neg_gamma * qd_r, neg_gamma * qd_l
        if prev is not None:                               # DisturbanceObserver.update
            raw_r = torque_r - o_friction * om_r - o_inertia * (om_r - prev[0]) / o_h
            raw_l = torque_l - o_friction * om_l - o_inertia * (om_l - prev[1]) / o_h
            est_r, est_l = est_r + o_alpha * (raw_r - est_r), est_l + o_alpha * (raw_l - est_l)
        prev = (om_r, om_l)
        row_r = [sp_r, ac_r, ac_l, om_r, bt_r, e_r, r * om_r - g_r, est_r]   # order of SLAVE_INPUTS
        row_l = [sp_l, ac_l, ac_r, om_l, bt_l, e_l, r * om_l - g_l, est_l]
        slave_rows.append((row_r, row_l))
        if kind == "none":
            dh_r = dh_l = 0.0
        elif kind == "observer":
            dh_r, dh_l = min(max(est_r, -limit), limit), min(max(est_l, -limit), limit)
        elif kind == "fuzzy":
            if columns is None:
                dh_r, dh_l = lean([row_r[:3], row_l[:3]])
            else:
                dh_r, dh_l = lean([[row_r[j] for j in columns], [row_l[j] for j in columns]])
        else:
            if kind == "perfect" or signal == "true_load":
                arg = plant.wheel_load(np.array(x))
            elif signal == "master":
                arg = np.array([row_r[:3], row_l[:3]])
            else:
                arg = np.array([row_r, row_l])
            if kind == "perfect":
                dh_r, dh_l = min(max(float(arg[0]), -limit), limit), min(max(float(arg[1]), -limit), limit)
            else:
                dh_r, dh_l = (float(v) for v in np.asarray(compensator(arg), dtype=float))
        tbm_r, tbm_l = bar_m * om_r, bar_m * om_l
        tbs_r, tbs_l = b_w * om_r - iw_gamma * qd_r, b_w * om_l - iw_gamma * qd_l
        hat_r = -k_s * bt_r - k_e * e_r + dh_r
        hat_l = -k_s * bt_l - k_e * e_l + dh_l
        torque_r = min(max(tbs_r + hat_r, -limit), limit)   # tau_s (17), DisturbanceObserver.applied
        torque_l = min(max(tbs_l + hat_l, -limit), limit)
        u = [tbm_r - k_f * bt_r, tbm_l - k_f * bt_l, torque_r, torque_l, tbm_r, tbm_l, tbs_r, tbs_l,
             dh_r, dh_l, human[k][0], human[k][1]]
        inputs.append(u)
        x_array = advance(arrays, t, x_array, np.array(u))
        x = x_array.tolist()
        if not isfinite(sum(x)) and not all(isfinite(v) for v in x):     # the sum: one test per period
            raise FloatingPointError(f"simulation diverged at t = {t + h:g} s")
    states.append(x)
    states = np.array(states)
    inputs = np.array(inputs)
    slave_features = np.array(slave_rows)
    rec = {"big_theta_s_measured": slave_features[:, :, 4].copy(),
           "e_s_controller": slave_features[:, :, 5].copy(),
           "omega_measured": slave_features[:, :, 3].copy()}
    return states, inputs, rec, slave_features[:, :, :3].copy(), slave_features


def _pair_integral(h, rule):
    """:class:`~teleop_sanfis.quadrature.RunningIntegral` of two signals on floats: a function
    ``update(y_R, y_L) -> (value_R, value_L)`` with the same arithmetic per element."""
    h = float(h)
    recent = []
    sums = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]      # value, pure_last, pure_before (R, L)
    count = [0]
    third, three_eighths, half = h / 3.0, 3.0 * h / 8.0, 0.5 * h

    def one(y, value, last, before, k):
        if k == 0:
            return 0.0, last, before
        if rule == "rectangle":
            return value + h * y[-2], last, before
        if rule == "trapezoid" or k == 1:
            return (value if rule == "trapezoid" else 0.0) + half * (y[-2] + y[-1]), last, before
        if rule == "simpson13":
            if k % 2 == 0:
                last, before = last + third * (y[-3] + 4.0 * y[-2] + y[-1]), last
                return last, last, before
            return before + three_eighths * (y[-4] + 3.0 * y[-3] + 3.0 * y[-2] + y[-1]), last, before
        if k % 3 == 0:
            last, before = last + three_eighths * (y[-4] + 3.0 * y[-3] + 3.0 * y[-2] + y[-1]), last
            return last, last, before
        if k % 3 == 2:
            return last + third * (y[-3] + 4.0 * y[-2] + y[-1]), last, before
        return (before + third * (y[-5] + 4.0 * y[-4] + y[-3]) + third * (y[-3] + 4.0 * y[-2] + y[-1]),
                last, before)

    def update(y_r, y_l):
        recent.append((y_r, y_l))
        if len(recent) > 5:
            del recent[0]
        k = count[0]
        count[0] = k + 1
        s = sums
        s[0], s[1], s[2] = one([p[0] for p in recent], s[0], s[1], s[2], k)
        s[3], s[4], s[5] = one([p[1] for p in recent], s[3], s[4], s[5], k)
        return s[0], s[3]

    return update


def _numpy_sum(values):
    """``numpy.sum`` of a short list of floats, in numpy's order (pairwise summation: eight
    partial sums combined as a tree, for up to 128 values; halves beyond). Up to 128 values the
    compiled :func:`teleop_sanfis.kernel.pairwise_sum` adds them (one home for the order; tested
    against ``numpy.sum`` for every length)."""
    n = len(values)
    if n > 128:
        half = n // 2
        half -= half % 8
        return _numpy_sum(values[:half]) + _numpy_sum(values[half:])
    return float(kernel.pairwise_sum(np.asarray(values, dtype=float), n))
