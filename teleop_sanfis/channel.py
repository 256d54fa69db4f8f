"""A delayed master-slave communication channel, with and without a wave-variable passivity layer.

The paper's coordination (4)-(6) couples master and slave directly: the slave receives the
command ``-Gamma q_m`` and the master displays ``-K_f Theta_s`` in the same control period. A
teleoperator is built on passivity because the two sides talk through a network with delay,
and that is what this module adds. Everything is sampled at the control period ``h``.

Channel two-port (power variables in the channel's own units, per axis)
    master side: flow ``x_m = -Gamma q_m`` (the commanded wheel speed, rad/s) sent, effort
    ``F_m`` (N m) received; slave side: flow ``x_s`` (the command the slave servo uses)
    received, effort ``F_s = -K_s Theta_s = K_s (x_s - omega)`` (N m) sent. The master displays
    ``(K_f / K_s) F_m``, so at zero delay it displays ``-K_f Theta_s``, exactly the force of
    :meth:`teleop_sanfis.controller.TeleopController.control`. The energy the channel has
    absorbed is ``E(t_n) = h sum_{k<n} (F_m x_m - F_s x_s)`` (the rectangle rule of the
    Hannaford & Ryu observer); the channel is passive if ``E >= 0`` at all times.
Delays (:func:`delay_profile`)
    constant ``T`` or time-varying between ``(1 - nu) T`` and ``T`` (a seeded random
    piecewise-linear profile), both rounded to whole control periods. Samples are delivered in
    order: at step ``k`` the newest sample that has arrived has index
    ``a(k) = max_{j <= k} (j - d(j))`` (:func:`arrival_index`); when no new sample arrives the
    receiver holds the last one, and samples overtaken by a newer one are dropped.
Layers (:data:`LAYERS`)
    ``"plain"``: ``x_s(k) = x_m(a_f(k))``, ``F_m(k) = F_s(a_b(k))`` -- the delayed coupling with
    no passivity layer (the paper's scheme once there is a delay).
    ``"wave"``: Niemeyer & Slotine's scattering transformation with impedance ``b``,
    ``u = (b x + F) / sqrt(2b)`` forward, ``v = (b x - F) / sqrt(2b)`` backward, so that the
    power is ``F x = (u^2 - v^2) / 2``; the waves, not the power variables, are delayed. Master:
    ``F_m = b x_m - sqrt(2b) v_m``, ``u_m = sqrt(2b) x_m - v_m``; slave (with ``F_s = K_s
    (x_s - omega)``): ``x_s = (sqrt(2b) u_s + K_s omega) / (b + K_s)``, ``v_s = u_s - sqrt(2/b)
    F_s``. For a constant delay every wave sample is received exactly once, so
    ``E = (energy of the waves in flight) >= 0``. For a time-varying delay a held sample would
    deliver energy twice; the receiver therefore limits each received wave so that the wave
    energy it has received never exceeds the wave energy sent up to the newest arrived sample
    (which travels with the packet): :func:`limit_wave`. With that, ``E >= 0`` for any delay
    profile. A zero delay (no sample in flight) is the identity two-port and runs as the direct
    coupling.
Reduced plant of the study (:func:`channel_study`)
    Per axis (independent, vectorised over runs and axes), exact zero-order-hold discretization
    of the device (1) with the operator impedance ``M_m qdd = -(K_m + K_h) q - (D_m + B_h) qd +
    K_h q_h + B_h qd_h + n_h + F_dev`` and of one passivated wheel carrying half the body on firm
    ground (pure rolling, no slip, rolling resistance and bearing friction cancelled by (6)):
    ``(I_w + m r^2 / 2) omegȧ = tau_s``, ``tau_s = sat(-K_s Theta_s - K_e e_s)`` with
    ``Theta_s = omega - x_s`` and ``e_s`` by the rectangle rule. The acceleration feed-forward
    ``-I_w Gamma qd_m`` of (6) is left out: it needs the master's acceleration at the slave,
    which a wave channel does not carry. Two operator grips (:data:`GRIPS`): ``"held"``, the
    arm impedance of the configuration throughout; ``"released"``, the operator lets go at
    ``cfg.channel_release_time`` (``K_h = B_h = 0`` and no force noise from then on), the usual
    worst case of delayed teleoperation, when only the device's own damping ``D_m`` is left. A run whose device leaves ``DIVERGENCE_FACTOR`` times
    its workspace is marked diverged and frozen there.
"""

from __future__ import annotations

import dataclasses

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from . import dynamics
from .config import TeleopConfig, check_channel_timing

__all__ = [
    "LAYERS",
    "DELAY_KINDS",
    "GRIPS",
    "DIVERGENCE_FACTOR",
    "STUDY_STREAM",
    "study_rng",
    "delay_samples",
    "delay_profile",
    "arrival_index",
    "wave_master",
    "wave_slave",
    "limit_wave",
    "reduced_plant_matrices",
    "ChannelStudy",
    "channel_study",
    "study_rows",
]

#: Channel layers: the plain delayed coupling and the wave-variable passivity layer.
LAYERS = ("plain", "wave")
#: Delay kinds: constant, and time-varying between (1 - nu) T and T.
DELAY_KINDS = ("constant", "varying")
#: Operator grips: holds the device for the whole run, or lets go at ``cfg.channel_release_time``.
GRIPS = ("held", "released")
#: A run has diverged once |q_m| exceeds this many device workspaces.
DIVERGENCE_FACTOR = 10.0
#: Second entry of the study's seed ``[cfg.seed, STUDY_STREAM]``, apart from the Monte Carlo seeds ``[cfg.seed, k]``.
STUDY_STREAM = 1_000_000


def study_rng(cfg: TeleopConfig) -> np.random.Generator:
    """The generator of the delay study, ``numpy.random.default_rng([cfg.seed, STUDY_STREAM])``."""
    return np.random.default_rng([cfg.seed, STUDY_STREAM])


def delay_samples(cfg: TeleopConfig, delay: float) -> int:
    """A delay in seconds as a whole number of control periods (``round(delay / h)``)."""
    if not (isinstance(delay, int | float | np.floating) and math.isfinite(delay) and delay >= 0):
        raise ValueError(f"delay must be a non-negative number of seconds, got {delay!r}")
    return int(round(delay / cfg.control_period))


def delay_profile(cfg: TeleopConfig, delay: float, n: int, kind: str, rng: np.random.Generator) -> np.ndarray:
    """Delay in control periods at each of ``n`` steps, shape (n,), integers.

    ``kind="constant"``: ``round(T / h)`` everywhere. ``kind="varying"``: ``T (1 - nu r(t))``
    rounded, with ``r`` piecewise linear between independent ``U(0, 1)`` knots every
    ``cfg.channel_variation_period`` seconds (``nu = cfg.channel_delay_variation``), drawn from
    ``rng`` (a draw is made for both kinds, so that the streams do not depend on the kind).
    """
    if kind not in DELAY_KINDS:
        raise ValueError(f"kind must be one of {DELAY_KINDS}, got {kind!r}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    h = cfg.control_period
    n_knots = int(math.ceil(n * h / cfg.channel_variation_period)) + 2
    knots = rng.uniform(0.0, 1.0, n_knots)
    if kind == "constant" or delay == 0.0:
        return np.full(n, delay_samples(cfg, delay), dtype=int)
    t = np.arange(n) * h
    r = np.interp(t, np.arange(n_knots) * cfg.channel_variation_period, knots)
    return np.rint(delay * (1.0 - cfg.channel_delay_variation * r) / h).astype(int)


def arrival_index(delays) -> np.ndarray:
    """Index of the newest sample received at each step, ``a(k) = max_{j <= k} (j - d(j))``.

    -1 where nothing has arrived yet (the receiver then uses the initial value 0).
    """
    d = np.asarray(delays)
    if d.ndim != 1 or np.any(d < 0):
        raise ValueError("delays must be a 1-D array of non-negative integers")
    return np.maximum.accumulate(np.arange(d.size) - d).clip(min=-1)


def wave_master(b, x_m, v_m):
    """Master side of the wave transformation: ``(F_m, u_m)`` from the flow and the received wave."""
    s = math.sqrt(2.0 * b)
    return b * x_m - s * v_m, s * x_m - v_m


def wave_slave(b, damping, u_s, omega):
    """Slave side for the effort ``F_s = K_s (x_s - omega)``: ``(x_s, F_s, v_s)`` from the received wave."""
    x_s = (math.sqrt(2.0 * b) * u_s + damping * omega) / (b + damping)
    f_s = damping * (x_s - omega)
    return x_s, f_s, u_s - math.sqrt(2.0 / b) * f_s


def limit_wave(candidate, received_energy, available_energy, h):
    """Scale a received wave so that the received wave energy stays within the energy sent.

    Parameters
    ----------
    candidate : ndarray
        The wave sample to deliver (the newest arrived, possibly held).
    received_energy : ndarray
        ``h/2 sum u_received^2`` delivered so far (same shape).
    available_energy : ndarray
        ``h/2 sum u_sent^2`` up to and including the newest arrived sample.
    h : float

    Returns
    -------
    ndarray
        ``candidate`` where ``received + h u^2 / 2 <= available``, otherwise the same sign with
        the magnitude that uses up the remaining energy exactly.
    """
    room = np.maximum(available_energy - received_energy, 0.0)
    cap = np.sqrt(2.0 * room / h)
    return np.where(0.5 * h * candidate**2 <= room, candidate, np.sign(candidate) * cap)


@dataclass
class ChannelStudy:
    """Runs of the delay study, batched: run ``r`` is ``specs[r] = (layer, kind, delay_s, grip)``.

    Arrays: ``t`` (n,), ``energy`` (n + 1, R) channel energy ``E`` (J), ``q_m`` and ``omega``
    (n + 1, R, 2), ``theta_s`` (n, R, 2); ``diverged`` (R,) bool, ``divergence_time`` (R,) s or nan.
    """

    specs: tuple
    t: np.ndarray
    energy: np.ndarray
    q_m: np.ndarray
    omega: np.ndarray
    theta_s: np.ndarray
    diverged: np.ndarray
    divergence_time: np.ndarray

    def index(self, layer, kind, delay, grip="held"):
        """Run index of ``(layer, kind, delay, grip)``."""
        for r, spec in enumerate(self.specs):
            if spec[0] == layer and spec[1] == kind and abs(spec[2] - delay) < 1e-12 and spec[3] == grip:
                return r
        raise KeyError(f"no run {(layer, kind, delay, grip)!r}; runs: {self.specs}")


def reduced_plant_matrices(cfg: TeleopConfig, kh, bh):
    """Exact zero-order-hold matrices ``(A_d, B_d)`` of the reduced per-axis plant of the study.

    State ``z = [q_m, qd_m, omega]``, held input ``w = [force on the device besides the arm
    impedance, wheel torque]``; ``kh``, ``bh`` are the operator's arm stiffness and damping
    (0 once released). ``z_{k+1} = A_d z_k + B_d w_k``.
    """
    m = cfg.master_mass
    inertia = cfg.wheel_inertia + 0.5 * cfg.robot_mass * cfg.wheel_radius**2
    a = np.array([[0.0, 1.0, 0.0],
                  [-(cfg.master_stiffness + kh) / m, -(cfg.master_damping + bh) / m, 0.0],
                  [0.0, 0.0, 0.0]])
    b = np.array([[0.0, 0.0], [1.0 / m, 0.0], [0.0, 1.0 / inertia]])
    big = np.zeros((5, 5))
    big[:3, :3], big[:3, 3:] = a, b
    e = expm(big * cfg.control_period)
    return e[:3, :3], e[:3, 3:]


def channel_study(cfg: TeleopConfig, rng: np.random.Generator, delays=None, layers=LAYERS, kinds=DELAY_KINDS,
                  grips=GRIPS, horizon=None) -> ChannelStudy:
    """Every (layer, kind, delay) combination on the test command, in one vectorised loop.

    Parameters
    ----------
    cfg : TeleopConfig
    rng : numpy.random.Generator
        Draws the operator's force noise (shared by all runs) and one delay profile per
        (kind, delay) (shared by both layers, so that the layers see the same network).
    delays : sequence of float, optional
        Delays (s), default ``cfg.channel_delays``.
    layers, kinds, grips : sequence of str
    horizon : float, optional
        Seconds (default ``cfg.channel_study_horizon``).

    Returns
    -------
    ChannelStudy
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    check_channel_timing(cfg if delays is None else dataclasses.replace(cfg, channel_delays=tuple(delays)))
    delays = tuple(cfg.channel_delays if delays is None else delays)
    for name, values, known in (("layer", layers, LAYERS), ("kind", kinds, DELAY_KINDS), ("grip", grips, GRIPS)):
        for value in values:
            if value not in known:
                raise ValueError(f"{name} must be one of {known}, got {value!r}")
    h = cfg.control_period
    horizon = cfg.channel_study_horizon if horizon is None else float(horizon)
    n = int(round(horizon / h))
    if n < 1 or abs(n * h - horizon) > 1e-9:
        raise ValueError(f"horizon must be a positive whole number of control periods, got {horizon!r}")
    noise = cfg.human_tremor_std * rng.standard_normal((n, 2))
    profiles = {(kind, d): delay_profile(cfg, d, n, kind, rng) for kind in kinds for d in delays}
    specs = tuple((layer, kind, float(d), grip) for grip in grips for layer in layers for kind in kinds for d in delays)
    n_runs = len(specs)
    arrive = np.stack([arrival_index(profiles[(kind, d)]) for _, kind, d, _ in specs], axis=1)  # (n, R)
    wave = np.array([layer == "wave" and np.any(profiles[(kind, d)] > 0) for layer, kind, d, _ in specs])
    released = np.array([grip == "released" for *_, grip in specs])
    t = np.arange(n) * h
    q_h, qd_h, _ = dynamics.WaypointCommand(cfg.test_waypoints)(t)
    held_ab = reduced_plant_matrices(cfg, cfg.human_stiffness, cfg.human_damping)
    free_ab = reduced_plant_matrices(cfg, 0.0, 0.0)
    k_release = int(round(cfg.channel_release_time / h))
    kh, bh = cfg.human_stiffness, cfg.human_damping
    ks, ke, kf, g, bw = cfg.slave_damping_gain, cfg.slave_stiffness_gain, cfg.force_feedback_gain, cfg.gamma, cfg.wave_impedance
    bound = DIVERGENCE_FACTOR * cfg.master_workspace

    z = np.zeros((n_runs, 2, 3))
    e_s = np.zeros((n_runs, 2))
    energy = np.zeros((n + 1, n_runs))
    q_rec, w_rec, th_rec = np.zeros((n + 1, n_runs, 2)), np.zeros((n + 1, n_runs, 2)), np.zeros((n, n_runs, 2))
    sent_f = np.zeros((n, n_runs, 2))     # forward: x_m (plain) or u_m (wave)
    sent_b = np.zeros((n, n_runs, 2))     # backward: F_s (plain) or v_s (wave)
    cum_f = np.zeros((n, n_runs, 2))      # wave energy sent up to and including each sample
    cum_b = np.zeros((n, n_runs, 2))
    recv_f = np.zeros((n_runs, 2))        # wave energy received so far
    recv_b = np.zeros((n_runs, 2))
    alive = np.ones(n_runs, dtype=bool)
    div_time = np.full(n_runs, np.nan)
    cols = np.arange(n_runs)
    w_mask = wave[:, None]

    def received(hist, k):
        idx = arrive[k]
        got = hist[np.maximum(idx, 0), cols]
        return np.where((idx >= 0)[:, None], got, 0.0), idx

    for k in range(n):
        q, omega = z[..., 0], z[..., 2]
        x_m = -g * q
        # forward channel -> slave
        sent_f[k] = x_m  # read by plain runs with zero delay; wave runs overwrite it with u_m below
        got_f, idx_f = received(sent_f, k)
        avail_f = np.where((idx_f >= 0)[:, None], cum_f[np.maximum(idx_f, 0), cols], 0.0)
        u_s = limit_wave(got_f, recv_f, avail_f, h)
        xs_w, _, vs_w = wave_slave(bw, ks, u_s, omega)
        x_s = np.where(w_mask, xs_w, got_f)
        theta = omega - x_s
        f_s = -ks * theta
        sent_b[k] = np.where(w_mask, vs_w, f_s)
        cum_b[k] = (cum_b[k - 1] if k else 0.0) + 0.5 * h * sent_b[k] ** 2
        # backward channel -> master
        got_b, idx_b = received(sent_b, k)
        avail_b = np.where((idx_b >= 0)[:, None], cum_b[np.maximum(idx_b, 0), cols], 0.0)
        v_m = limit_wave(got_b, recv_b, avail_b, h)
        fm_w, um_w = wave_master(bw, x_m, v_m)
        f_m = np.where(w_mask, fm_w, got_b)
        sent_f[k] = np.where(w_mask, um_w, x_m)
        cum_f[k] = (cum_f[k - 1] if k else 0.0) + 0.5 * h * sent_f[k] ** 2
        recv_f += np.where(w_mask, 0.5 * h * u_s**2, 0.0)
        recv_b += np.where(w_mask, 0.5 * h * v_m**2, 0.0)
        # slave torque (11) and master display
        tau_s = np.clip(f_s - ke * e_s, -cfg.torque_limit, cfg.torque_limit)
        let_go = released & (k >= k_release)
        force = (kf / ks) * f_m + np.where(let_go[:, None], 0.0, kh * q_h[k] + bh * qd_h[k] + noise[k])
        power = np.sum(f_m * x_m - f_s * x_s, axis=1)
        energy[k + 1] = energy[k] + np.where(alive, h * power, 0.0)
        th_rec[k] = theta
        w = np.stack([force, tau_s], axis=-1)
        z_new = np.where(let_go[:, None, None], z @ free_ab[0].T + w @ free_ab[1].T, z @ held_ab[0].T + w @ held_ab[1].T)
        e_new = e_s + h * theta
        z = np.where(alive[:, None, None], z_new, z)
        e_s = np.where(alive[:, None], e_new, e_s)
        out = alive & ~(np.all(np.isfinite(z), axis=(1, 2)) & (np.max(np.abs(z[..., 0]), axis=1) <= bound))
        div_time[out] = (k + 1) * h
        alive &= ~out
        q_rec[k + 1], w_rec[k + 1] = z[..., 0], z[..., 2]
    return ChannelStudy(specs=specs, t=np.arange(n + 1) * h, energy=energy, q_m=q_rec, omega=w_rec,
                        theta_s=th_rec, diverged=~alive, divergence_time=div_time)


def study_rows(study: ChannelStudy, cfg: TeleopConfig) -> list[dict]:
    """One row per run: ``layer``, ``kind``, ``delay_s``, ``grip``, ``min_energy_J``, ``final_energy_J``,
    ``max_abs_q_m_m``, ``max_abs_omega_rad_s``, ``rms_theta_s_last_5s`` (rad/s), ``diverged``,
    ``divergence_time_s`` (null if not), ``passive`` (``min_energy_J >= -cfg.channel_energy_tolerance``)."""
    h = cfg.control_period
    tail = max(1, int(round(5.0 / h)))
    rows = []
    for r, (layer, kind, delay, grip) in enumerate(study.specs):
        e = study.energy[:, r]
        th = study.theta_s[-tail:, r]
        div = bool(study.diverged[r])
        rows.append({"layer": layer, "kind": kind, "delay_s": delay, "grip": grip,
                     "min_energy_J": float(np.min(e)), "final_energy_J": float(e[-1]),
                     "max_abs_q_m_m": float(np.max(np.abs(study.q_m[:, r]))),
                     "max_abs_omega_rad_s": float(np.max(np.abs(study.omega[:, r]))),
                     "rms_theta_s_last_5s": None if div else float(np.sqrt(np.mean(th**2))),
                     "diverged": div,
                     "divergence_time_s": None if not div else float(study.divergence_time[r]),
                     "passive": bool(np.min(e) >= -cfg.channel_energy_tolerance)})
    return rows
