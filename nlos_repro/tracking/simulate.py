"""Closed-loop simulation of the nonlinear plant (24) under the observer-based law, and (61).

:func:`simulate_closed_loop` runs the robot (24) with the actuator bias (25), the sensor
bias (8), the observer (32) on (26) and the tracking law of the variant, all Monte Carlo
runs at once; :func:`performance_ratio` evaluates the empirical ratio (61) as printed and
in the form of (42); :func:`tracking_rmse` the position error against X_r of (33).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from repro_core.config import require_generator
from repro_core.stats import t_interval

from ..config import SectionV
from ..model import motion, output_map
from ..scenario import episode_signal, sensor_bias
from ..smoothing import extrapolation_error, lagged_stack
from .design import TrackingController
from .error_model import robot_frame_error
from .observer import ReferencePlan, reference_plan

__all__ = ["ClosedLoopRun", "simulate_closed_loop", "performance_ratio", "RATIO_READINGS", "ratio_summaries",
           "tracking_rmse"]

#: The readings of (61): key of :func:`performance_ratio` and its label, the form of (42) first.
RATIO_READINGS = (("corrected", "(61) corrected / (42): (N - V0) / D"), ("printed", "(61) as printed: (N - 2 V0) / D"),
                  ("no_initial", "N / D"), ("printed_vbar", "as printed, over v_bar only"),
                  ("corrected_vbar", "corrected, over v_bar only"), ("no_initial_vbar", "N / D_v"))


@dataclass(frozen=True)
class ClosedLoopRun:
    """Monte Carlo runs of the closed loop (arrays with a leading run axis R).

    Attributes
    ----------
    timepts : (T+1,)
    X : (R, T+1, 3)            true poses
    X_hat : (R, T+1, n)         observer state X_hat_bar(t) (prediction from Z(0..t-1))
    X_bar : (R, T+1, n)         true augmented state [F; S; X] (or X)
    e : (R, T+1, 3)             true robot-frame error
    u : (R, T, 2)               applied command
    u_fb : (R, T, 2)            feedback part K e_hat
    f : (T+1, 2), s : (T+1, 3)  biases
    f_tilde : (T, 2), s_tilde : (T, 3)  extrapolation errors of (25), (8)
    v : (R, T, 3), n : (R, T, 4)
    plan : ReferencePlan
    saturated : (R,) number of steps with a saturated command
    sim_time : float            wall seconds of the simulation
    n_f, n_s : int              sizes of F and S in the observer state (0 without smoothing)
    """

    timepts: np.ndarray
    X: np.ndarray
    X_hat: np.ndarray
    X_bar: np.ndarray
    e: np.ndarray
    u: np.ndarray
    u_fb: np.ndarray
    f: np.ndarray
    s: np.ndarray
    f_tilde: np.ndarray
    s_tilde: np.ndarray
    v: np.ndarray
    n: np.ndarray
    plan: ReferencePlan
    saturated: np.ndarray
    sim_time: float = 0.0
    n_f: int = 0
    n_s: int = 0

    @property
    def e_bar(self) -> np.ndarray:
        """Observer error X_bar - X_hat_bar, (R, T+1, n)."""
        return self.X_bar - self.X_hat

    @property
    def f_hat(self) -> np.ndarray:
        """Actuator-bias estimate M_f^T F_hat(t) (the first sample of F_hat), (R, T+1, 2)."""
        self._need_bias_states()
        return self.X_hat[:, :, :2]

    @property
    def s_hat(self) -> np.ndarray:
        """Sensor-bias estimate M_s^T S_hat(t) (the first sample of S_hat), (R, T+1, 3)."""
        self._need_bias_states()
        return self.X_hat[:, :, self.n_f : self.n_f + 3]

    def _need_bias_states(self):
        if self.n_f == 0 or self.n_s == 0:
            raise ValueError("run: the observer has no smoothing models, so no bias estimates (n_f = n_s = 0)")


def simulate_closed_loop(cfg: SectionV, ctrl: TrackingController, n_runs: int, rng: np.random.Generator, *,
                         with_actuator_bias=True, with_sensor_bias=True, noise=True, x0=None, x0_hat=None,
                         feedback="estimate"):
    """Simulate the nonlinear plant (24) under the observer-based controller, all runs at once.

    Parameters
    ----------
    cfg : SectionV
        Horizon, noise levels, bias episodes, receivers, X(0), X_hat(0) (58).
    ctrl : TrackingController
    n_runs : int
    rng : numpy.random.Generator
        Source of v(t) (first) and n(t).
    with_actuator_bias, with_sensor_bias, noise : bool
    x0, x0_hat : array_like (3,), optional
        Override cfg.x0 / cfg.x0_hat.
    feedback : {"estimate", "true"}
        "estimate": the controller uses the observer's pose (the design); "true": the true
        pose (a diagnostic separating the controller from the observer; the observer still
        runs).

    Returns
    -------
    ClosedLoopRun
    """
    require_generator(rng)
    if int(n_runs) != n_runs or n_runs < 1:
        raise ValueError(f"n_runs: must be a positive integer, got {n_runs!r}")
    if not isinstance(ctrl, TrackingController):
        raise TypeError(f"ctrl: expected a TrackingController, got {type(ctrl).__name__}")
    if feedback not in ("estimate", "true"):
        raise ValueError(f"feedback: must be 'estimate' or 'true', got {feedback!r}")
    t_start = time.perf_counter()
    Rn = int(n_runs)
    T = cfg.horizon
    timepts = cfg.dt * np.arange(T + 1)
    design = ctrl.design
    obs = ctrl.observer
    ts = ctrl.ts
    plan = reference_plan(cfg, design)
    f = episode_signal(timepts, cfg.actuator_episodes, 2, cfg.nlos_ramp) if with_actuator_bias else np.zeros((T + 1, 2))
    s = sensor_bias(cfg, timepts) if with_sensor_bias else np.zeros((T + 1, 3))
    v = rng.standard_normal((Rn, T, 3)) * np.asarray(cfg.sigma_v)
    nn = rng.standard_normal((Rn, T + 1, 4)) * np.asarray(cfg.sigma_n)
    if not noise:
        v[:] = 0.0
        nn[:] = 0.0
    x0 = np.asarray(cfg.x0 if x0 is None else x0, float)
    x0h = np.asarray(cfg.x0_hat if x0_hat is None else x0_hat, float)
    n = obs.n_states
    J = obs.A.shape[0]
    X = np.empty((Rn, T + 1, 3))
    Xh = np.empty((Rn, T + 1, n))
    U = np.empty((Rn, T, 2))
    Ufb = np.empty((Rn, T, 2))
    X[:, 0] = x0
    Xh[:, 0] = 0.0
    Xh[:, 0, obs.pose_slice] = x0h
    A_flat = obs.A.reshape(J, -1)
    B_flat = obs.B.reshape(J, -1)
    C_flat = obs.C.reshape(J, -1)
    L_flat = ctrl.L.reshape(J, -1)
    Kg = ctrl.K
    rec = cfg.receivers_array
    sat = np.zeros(Rn, dtype=int)
    lim = np.array([design.max_speed_step, design.max_heading_step])
    cancel = obs.smoothing and design.cancel_actuator_bias
    for t in range(T):
        xh = Xh[:, t]
        pose_h = xh[:, obs.pose_slice]
        z = output_map(X[:, t], rec, cfg.c) + nn[:, t]
        z[:, :3] += s[t]
        e_hat = robot_frame_error(pose_h if feedback == "estimate" else X[:, t], plan.X_r[t, :2], plan.theta_c[t])
        Kb = np.einsum("k,kmn->mn", plan.beta[t], Kg)
        ufb = e_hat @ Kb.T
        u = np.array([plan.dd_r[t], plan.dth_r[t]]) + ufb
        if cancel:
            u = u - xh[:, :2]
        clipped = np.clip(u, -lim, lim)
        sat += np.any(clipped != u, axis=1)
        u = clipped
        alpha = ts.memberships(pose_h)
        Ab = (alpha @ A_flat).reshape(Rn, n, n)
        Bb = (alpha @ B_flat).reshape(Rn, n, 2)
        Cb = (alpha @ C_flat).reshape(Rn, 4, n)
        Lb = (alpha @ L_flat).reshape(Rn, n, 4)
        zhat = np.einsum("rkl,rl->rk", Cb, xh) + alpha @ obs.c_offset
        Xh[:, t + 1] = (np.einsum("rkl,rl->rk", Ab, xh) + np.einsum("rkl,rl->rk", Bb, u)
                        + np.einsum("rkl,rl->rk", Lb, z - zhat))
        X[:, t + 1] = motion(X[:, t], u, f=f[t], v=v[:, t])
        U[:, t] = u
        Ufb[:, t] = ufb
    # true augmented state
    if obs.smoothing:
        Fh = lagged_stack(f, obs.d_f)
        Sh = lagged_stack(s, obs.d)
        Xbar = np.concatenate([np.broadcast_to(Fh, (Rn, T + 1, Fh.shape[1])),
                               np.broadcast_to(Sh, (Rn, T + 1, Sh.shape[1])), X], axis=2)
    else:
        Xbar = X.copy()
    e = robot_frame_error(X, plan.X_r[: T + 1, :2], plan.theta_c[: T + 1])
    f_tilde = extrapolation_error(f, cfg.b, zero_history=True)
    s_tilde = extrapolation_error(s, cfg.a, zero_history=True)
    return ClosedLoopRun(timepts, X, Xh, Xbar, e, U, Ufb, f, s, f_tilde, s_tilde, v, nn, plan, sat,
                         time.perf_counter() - t_start, obs.n_f, obs.n_s)


def performance_ratio(run: ClosedLoopRun, ctrl: TrackingController):
    """Empirical performance ratio (61), as printed and as it should read, per run.

    Numerator N = sum_{t=0}^{T-1} e^T Q1 e + e_bar^T Q2 e_bar + u_fb^T R u_fb; initial term
    V0 = xi(0)^T P_bar xi(0) with xi = [e; X_r; e_bar]; denominator
    D = sum_t v_bar^T v_bar + r^T r, v_bar = [f~; s~; v; n] (or [v; n] without smoothing).

    Returns
    -------
    dict of numpy.ndarray (R,)
        ``printed`` = (N - 2 V0) / D (the printed (61) subtracts the initial-state term
        twice), ``corrected`` = (N - V0) / D (the form of (42)), ``no_initial`` = N / D,
        and ``*_vbar`` variants with D_v = sum v_bar^T v_bar (without r^T r), plus the
        pieces ``N``, ``V0``, ``D``, ``D_v``.
    """
    T = run.u.shape[1]
    e = run.e[:, :T]
    eb = run.e_bar[:, :T]
    N = (np.einsum("rti,ij,rtj->r", e, ctrl.Q1, e) + np.einsum("rti,ij,rtj->r", eb, ctrl.Q2, eb)
         + np.einsum("rti,ij,rtj->r", run.u_fb, ctrl.R, run.u_fb))
    xi0 = np.concatenate([run.e[:, 0], np.broadcast_to(run.plan.X_r[0], (e.shape[0], 3)), run.e_bar[:, 0]], axis=1)
    V0 = np.einsum("ri,ij,rj->r", xi0, ctrl.P_bar, xi0)
    Rn = e.shape[0]
    if ctrl.observer.smoothing:
        vb = np.concatenate([np.broadcast_to(run.f_tilde[:T], (Rn, T, 2)), np.broadcast_to(run.s_tilde[:T], (Rn, T, 3)),
                             run.v, run.n[:, :T]], axis=2)
    else:
        vb = np.concatenate([run.v, run.n[:, :T]], axis=2)
    D_v = np.einsum("rti,rti->r", vb, vb)
    D = D_v + float(np.sum(run.plan.r[:T] ** 2))
    return {
        "printed": (N - 2 * V0) / D, "corrected": (N - V0) / D, "no_initial": N / D,
        "printed_vbar": (N - 2 * V0) / D_v, "corrected_vbar": (N - V0) / D_v, "no_initial_vbar": N / D_v,
        "N": N, "V0": V0, "D": D, "D_v": D_v,
    }


def ratio_summaries(ratios):
    """Monte Carlo mean and t-interval of every reading of (61).

    Parameters
    ----------
    ratios : dict
        Output of :func:`performance_ratio`.

    Returns
    -------
    dict
        ``{label: repro_core.stats.MeanInterval}`` in the order of :data:`RATIO_READINGS`.
    """
    return {label: t_interval(ratios[key]) for key, label in RATIO_READINGS}


def tracking_rmse(run: ClosedLoopRun, *, start=0):
    """Per-run RMSE (m) of the position X(t) - X_r(t) over t >= start."""
    d = run.X[:, start:, :2] - run.plan.X_r[start : run.X.shape[1], :2]
    return np.sqrt(np.mean(np.sum(d**2, axis=-1), axis=1))
