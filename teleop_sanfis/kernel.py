"""Compiled (numba) kernels: the plant's right-hand side of (1)-(2), its RK4 period and the closed loop.

:class:`teleop_sanfis.dynamics.TeleopPlant` advances one control period with
:func:`advance_period` and evaluates its derivative along a run with :func:`derivatives_along`;
:func:`teleop_sanfis.controller.simulate` runs the whole closed loop (the controller (4), (6),
(9), (11), (17) with its accumulator rule, the load observer, the compensator and the plant) with
:func:`closed_loop`. They are the Python code (``TeleopPlant._build_derivative``,
``TeleopPlant.advance_python``, ``controller._closed_loop``, ``FuzzyCompensator._lean``) written
once more with the same floating-point operations in the same order, compiled with numba
without ``fastmath`` (so no operation is reordered or fused); ``tanh``, ``sin`` and ``cos`` are
the C library's, as in :mod:`math`; the two operations of the fuzzy network whose rounding is
numpy's own (the vectorized power ``|u|^(2b)`` and the rule outputs through BLAS) are evaluated
by numpy, from inside the loop (numba's object mode), on arrays of the same shapes. The results
are the same, bit for bit, as the Python code's (``tests/teleop_sanfis/test_fast_loop.py``).

The kernels take the plant as plain arrays (:class:`PlantArrays`, :func:`plant_arrays`). They
are compiled on first use and cached by numba next to this module (``__pycache__``): a fresh
clone compiles them once, which :func:`warm_up` does before worker processes start
(``benchmarks/bench_teleop.py --notebook`` measures it).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, objmode

__all__ = ["PlantArrays", "plant_arrays", "advance_period", "rhs", "derivatives_along", "closed_loop", "warm_up",
           "LOOP_RULES", "LOOP_KINDS", "MAX_RULES", "pairwise_sum"]

#: Entries of the state the right-hand side reads (master, wheels, body; see dynamics.STATE_NAMES).
N_READ = 14
#: Entries of the state (dynamics.N_STATES).
N_STATES = 24


class PlantArrays(NamedTuple):
    """A :class:`~teleop_sanfis.dynamics.TeleopPlant` as the arrays the kernels read.

    Attributes
    ----------
    constants : ndarray, shape (17,)
        ``TeleopPlant._constants`` (gains, masses and their inverses, geometry).
    patches : ndarray, shape (n_patches, 6)
        Per loose patch: on the right (1.0/0.0), on the left, the distances outside which it
        is skipped (``start - 3 edge``, ``end + 3 edge``), ``start``, ``end``.
    soil : ndarray, shape (7,)
        Firm ``mu, s0, c_rr``, the differences ``loose - firm`` of the three, and the edge
        half-width ``w``.
    times : ndarray, shape (n_waypoints,)
        The command's waypoint times.
    values : ndarray, shape (n_waypoints, 2)
        The command's waypoint positions (R, L).
    dt : float
        The RK4 step (``cfg.integration_step``).
    substeps : int
        RK4 steps per control period.
    """

    constants: np.ndarray
    patches: np.ndarray
    soil: np.ndarray
    times: np.ndarray
    values: np.ndarray
    dt: float
    substeps: int


def plant_arrays(plant) -> PlantArrays:
    """The arrays of :class:`PlantArrays` for a :class:`~teleop_sanfis.dynamics.TeleopPlant`."""
    terrain = plant.terrain
    width = 0.5 * terrain.edge
    patches = np.array([(1.0 if side != "left" else 0.0, 1.0 if side != "right" else 0.0,
                         start - 6.0 * width, end + 6.0 * width, start, end)
                        for side, start, end in terrain.patches], dtype=float).reshape(-1, 6)
    (mu_f, s0_f, crr_f), (mu_lo, s0_lo, crr_lo) = terrain.firm, terrain.loose
    soil = np.array([mu_f, s0_f, crr_f, mu_lo - mu_f, s0_lo - s0_f, crr_lo - crr_f, width], dtype=float)
    command = plant.command
    return PlantArrays(constants=np.array(plant._constants, dtype=float), patches=patches, soil=soil,
                       times=np.array(command._times, dtype=float),
                       values=np.array(command._values, dtype=float).reshape(-1, 2),
                       dt=float(plant.cfg.integration_step), substeps=int(plant.cfg.substeps))


def advance_period(arrays: PlantArrays, t, y, u):
    """One control period from ``(t, y)`` with the inputs ``u`` held: ``substeps`` RK4 steps.

    Parameters
    ----------
    arrays : PlantArrays
    t : float
    y : ndarray, shape (24,)
        The state (not modified).
    u : ndarray, shape (12,)
        The held inputs (:func:`teleop_sanfis.dynamics.pack_inputs`).

    Returns
    -------
    ndarray, shape (24,)
        The state at ``t + h``; the same as ``TeleopPlant.advance`` bit for bit.
    """
    return _advance(arrays.constants, arrays.patches, arrays.soil, arrays.times, arrays.values,
                    arrays.dt, arrays.substeps, float(t), y, u)


def rhs(arrays: PlantArrays, t, x, u):
    """The right-hand side at one time: ``TeleopPlant.rhs`` compiled (the same bit for bit).

    Parameters
    ----------
    arrays : PlantArrays
    t : float
    x : array_like, shape (24,)
    u : array_like, shape (12,)

    Returns
    -------
    ndarray, shape (24,)
    """
    return _rhs(arrays.constants, arrays.patches, arrays.soil, arrays.times, arrays.values, float(t),
                np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(u, dtype=float))


def derivatives_along(arrays: PlantArrays, intent, states, inputs):
    """The right-hand side at many samples.

    Parameters
    ----------
    arrays : PlantArrays
    intent : ndarray, shape (n, 4)
        The operator's intent ``q_h R, q_h L, qd_h R, qd_h L`` at each sample.
    states : ndarray, shape (n, 24)
    inputs : ndarray, shape (n, 12)

    Returns
    -------
    ndarray, shape (n, 24)
    """
    return _derivatives(arrays.constants, arrays.patches, arrays.soil, np.ascontiguousarray(intent, dtype=float),
                        np.ascontiguousarray(states, dtype=float), np.ascontiguousarray(inputs, dtype=float))


#: Accumulator rules of :class:`~teleop_sanfis.quadrature.RunningIntegral` the compiled loop knows.
LOOP_RULES = {"rectangle": 0, "trapezoid": 1, "simpson13": 2, "simpson38": 3}
#: Compensator kinds of ``controller._closed_loop`` the compiled loop knows.
LOOP_KINDS = {"none": 0, "observer": 1, "perfect": 2, "fuzzy": 3}
#: Largest rule count of a fuzzy compensator the compiled loop evaluates (its pairwise sum).
MAX_RULES = 128


def closed_loop(arrays: PlantArrays, kind, rule, controller_constants, noise, n, fuzzy=None):
    """The closed loop of ``controller._closed_loop`` for ``n`` control periods, compiled.

    Parameters
    ----------
    arrays : PlantArrays
    kind : str
        A key of :data:`LOOP_KINDS`.
    rule : str
        A key of :data:`LOOP_RULES`.
    controller_constants : sequence of float
        ``h, Gamma, r, b, torque limit, K_s, K_e, K_f, taubar_m gain, b_w, I_w Gamma`` and the
        load observer's ``friction, inertia, h, alpha``.
    noise : tuple of ndarray
        Encoder speed, device velocity, operator force and ground-speed noise, each (>= n, 2).
    n : int
    fuzzy : tuple, optional
        For ``kind="fuzzy"``: ``(columns, centers, widths, slopes (1, n_inputs, n_mfs),
        coefficients transposed (n_inputs + 1, n_rules), rule_mf_indices)``.

    Returns
    -------
    states : ndarray, shape (n + 1, 24)
    inputs : ndarray, shape (n, 12)
    slave_rows : ndarray, shape (n, 2, 8)
    diverged : int
        The period after which the state stopped being finite (the rows after it are not
        filled), or -1.
    """
    if fuzzy is None:
        fuzzy = (np.zeros(1, dtype=np.int64), np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1, 1)),
                 np.zeros((2, 2), order="F"), np.zeros((1, 1), dtype=np.int64))
    columns, centers, widths, slopes, coefficients_t, rule_mf = fuzzy
    enc, dev, human, ground = (np.ascontiguousarray(a[:n], dtype=float) for a in noise)
    return _loop(LOOP_KINDS[kind], LOOP_RULES[rule], arrays.constants, arrays.patches, arrays.soil, arrays.times,
                 arrays.values, arrays.dt, arrays.substeps, np.array(controller_constants, dtype=float),
                 enc, dev, human, ground, int(n), np.asarray(columns, dtype=np.int64),
                 np.ascontiguousarray(centers, dtype=float), np.ascontiguousarray(widths, dtype=float),
                 np.ascontiguousarray(slopes, dtype=float), np.asfortranarray(coefficients_t, dtype=float),
                 np.ascontiguousarray(rule_mf, dtype=np.int64))


def warm_up():
    """Compile the kernels, or load them from numba's cache, with a one-period run.

    Called before worker processes start (:func:`teleop_sanfis.montecarlo.monte_carlo`,
    :func:`teleop_sanfis.sensitivity.sensitivity_rows`), so that a fresh clone compiles once
    and the workers load the cache instead of compiling in parallel.
    """
    arrays = PlantArrays(constants=np.ones(17), patches=np.zeros((0, 6)),
                         soil=np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.1]), times=np.array([0.0, 1.0]),
                         values=np.zeros((2, 2)), dt=0.001, substeps=1)
    closed_loop(arrays, "none", "rectangle", np.ones(15), (np.zeros((1, 2)),) * 4, 1)
    advance_period(arrays, 0.0, np.zeros(N_STATES), np.zeros(12))
    rhs(arrays, 0.0, np.zeros(N_STATES), np.zeros(12))
    derivatives_along(arrays, np.zeros((1, 4)), np.zeros((1, N_STATES)), np.zeros((1, 12)))


# ----------------------------------------------------------------------------- private


@njit(cache=True)
def _intent(times, values, t):
    """``WaypointCommand.evaluate(t)[:4]``: position and velocity of the intent (R, L)."""
    n = times.shape[0]
    if t <= times[0]:
        return values[0, 0], values[0, 1], 0.0, 0.0
    if t >= times[n - 1]:
        return values[n - 1, 0], values[n - 1, 1], 0.0, 0.0
    lo, hi = 0, n                      # bisect.bisect_right(times, t) - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if t < times[mid]:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    t0, t1 = times[k], times[k + 1]
    duration = t1 - t0
    phase = math.pi * (t - t0) / duration
    blend = 0.5 * (1.0 - math.cos(phase))
    rate = 0.5 * math.pi / duration * math.sin(phase)
    d_r, d_l = values[k + 1, 0] - values[k, 0], values[k + 1, 1] - values[k, 1]
    return values[k, 0] + blend * d_r, values[k, 1] + blend * d_l, rate * d_r, rate * d_l


@njit(cache=True)
def _derivative(c, patches, soil, qh_r, qh_l, dqh_r, dqh_l, x, u, out):
    """``TeleopPlant._build_derivative``'s ``derivative``, into ``out`` (24,)."""
    k_h, b_h, inv_mm, d_m, k_m, r, b, normal = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
    floor, vrr, inv_iw, b_w, inv_mass, inv_iz, c_psi, gam, gam_m = (c[8], c[9], c[10], c[11], c[12], c[13],
                                                                     c[14], c[15], c[16])
    q_r, q_l, dq_r, dq_l, ph_r, ph_l, om_r, om_l = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    v, w, psi, dist = x[8], x[9], x[12], x[13]
    tm_r, tm_l, ts_r, ts_l, bm_r, bm_l, bs_r, bs_l = u[0], u[1], u[2], u[3], u[4], u[5], u[6], u[7]
    dh_r, dh_l, nh_r, nh_l = u[8], u[9], u[10], u[11]
    th_r = k_h * (qh_r - q_r) + b_h * (dqh_r - dq_r) + nh_r
    th_l = k_h * (qh_l - q_l) + b_h * (dqh_l - dq_l) + nh_l
    ddq_r = (th_r + tm_r - d_m * dq_r - k_m * q_r) * inv_mm
    ddq_l = (th_l + tm_l - d_m * dq_l - k_m * q_l) * inv_mm

    v_r, v_l = v + b * w, v - b * w
    width = soil[6]
    right = 0.0
    left = 0.0
    for p in range(patches.shape[0]):           # Terrain.loose_fraction
        if dist < patches[p, 2] or dist > patches[p, 3]:
            continue
        value = 0.5 * (math.tanh((dist - patches[p, 4]) / width) - math.tanh((dist - patches[p, 5]) / width))
        if patches[p, 0] != 0.0:
            right += value
        if patches[p, 1] != 0.0:
            left += value
    lam_r, lam_l = min(right, 1.0), min(left, 1.0)
    mu_r, s0_r, crr_r = soil[0] + lam_r * soil[3], soil[1] + lam_r * soil[4], soil[2] + lam_r * soil[5]
    mu_l, s0_l, crr_l = soil[0] + lam_l * soil[3], soil[1] + lam_l * soil[4], soil[2] + lam_l * soil[5]
    rim_r, rim_l = r * om_r, r * om_l
    s_r = (rim_r - v_r) / max(abs(rim_r), abs(v_r), floor)
    s_l = (rim_l - v_l) / max(abs(rim_l), abs(v_l), floor)
    f_r = mu_r * normal * math.tanh(s_r / s0_r)
    f_l = mu_l * normal * math.tanh(s_l / s0_l)
    res_r = crr_r * normal * math.tanh(v_r / vrr)
    res_l = crr_l * normal * math.tanh(v_l / vrr)
    dom_r = (ts_r - r * f_r - b_w * om_r) * inv_iw
    dom_l = (ts_l - r * f_l - b_w * om_l) * inv_iw
    dv = (f_r + f_l - res_r - res_l) * inv_mass
    dw = (b * (f_r - f_l) - b * (res_r - res_l) - c_psi * w) * inv_iz

    big_theta_m_r, big_theta_m_l = dq_r + gam_m * ph_r, dq_l + gam_m * ph_l
    big_theta_s_r, big_theta_s_l = om_r + gam * q_r, om_l + gam * q_l
    p_m = (big_theta_m_r * (th_r + tm_r - bm_r) + big_theta_m_l * (th_l + tm_l - bm_l))
    p_s = (big_theta_s_r * (ts_r - bs_r - r * f_r) + big_theta_s_l * (ts_l - bs_l - r * f_l))
    e_human = dq_r * th_r + dq_l * th_l
    p_coupled = e_human + big_theta_s_r * (dh_r - r * f_r) + big_theta_s_l * (dh_l - r * f_l)
    out[0], out[1], out[2], out[3], out[4], out[5] = dq_r, dq_l, ddq_r, ddq_l, om_r, om_l
    out[6], out[7], out[8], out[9] = dom_r, dom_l, dv, dw
    out[10], out[11], out[12], out[13] = v * math.cos(psi), v * math.sin(psi), w, v
    out[14], out[15], out[16], out[17] = v_r / r, v_l / r, q_r, q_l
    out[18], out[19], out[20], out[21] = p_m, p_s, p_coupled, e_human
    out[22], out[23] = res_r * v_r + res_l * v_l, ts_r * om_r + ts_l * om_l


@njit(cache=True)
def _advance(c, patches, soil, times, values, dt, substeps, t, y0, u):
    """``TeleopPlant.advance`` on arrays: ``substeps`` classic RK4 steps of ``dt``."""
    half = 0.5 * dt
    sixth = dt / 6.0
    y = y0.copy()
    stage = np.empty(N_STATES)
    k1 = np.empty(N_STATES)
    k2 = np.empty(N_STATES)
    k3 = np.empty(N_STATES)
    k4 = np.empty(N_STATES)
    for k in range(substeps):
        tk = t + k * dt
        a0, a1, a2, a3 = _intent(times, values, tk)
        m0, m1, m2, m3 = _intent(times, values, tk + half)
        e0, e1, e2, e3 = _intent(times, values, tk + dt)
        _derivative(c, patches, soil, a0, a1, a2, a3, y, u, k1)
        for i in range(N_READ):
            stage[i] = y[i] + half * k1[i]
        _derivative(c, patches, soil, m0, m1, m2, m3, stage, u, k2)
        for i in range(N_READ):
            stage[i] = y[i] + half * k2[i]
        _derivative(c, patches, soil, m0, m1, m2, m3, stage, u, k3)
        for i in range(N_READ):
            stage[i] = y[i] + dt * k3[i]
        _derivative(c, patches, soil, e0, e1, e2, e3, stage, u, k4)
        for i in range(N_STATES):
            y[i] = y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return y


@njit(cache=True)
def _rhs(c, patches, soil, times, values, t, x, u):
    a0, a1, a2, a3 = _intent(times, values, t)
    out = np.empty(N_STATES)
    _derivative(c, patches, soil, a0, a1, a2, a3, x, u, out)
    return out


@njit(cache=True)
def _derivatives(c, patches, soil, intent, states, inputs):
    n = states.shape[0]
    out = np.empty((n, N_STATES))
    for j in range(n):
        _derivative(c, patches, soil, intent[j, 0], intent[j, 1], intent[j, 2], intent[j, 3], states[j],
                    inputs[j], out[j])
    return out


@njit(cache=True)
def _first_max(a, b):
    """Python's ``max(a, b)`` (the first of equal values)."""
    return b if b > a else a


@njit(cache=True)
def _first_min(a, b):
    """Python's ``min(a, b)`` (the first of equal values)."""
    return b if b < a else a


@njit(cache=True)
def _rule_step(code, h, y, count, value, last, before, k):
    """``controller._pair_integral``'s ``one`` for one signal: ``y`` holds the last ``count``
    samples (newest last, at most 5); returns ``(value, last, before)``."""
    third, three_eighths, half = h / 3.0, 3.0 * h / 8.0, 0.5 * h
    n = count

    def at(j):                         # y[-j]
        return y[n - j]

    if k == 0:
        return 0.0, last, before
    if code == 0:                      # rectangle
        return value + h * at(2), last, before
    if code == 1 or k == 1:            # trapezoid (and the first step of the Simpson rules)
        return (value if code == 1 else 0.0) + half * (at(2) + at(1)), last, before
    if code == 2:                      # simpson13
        if k % 2 == 0:
            new_last = last + third * (at(3) + 4.0 * at(2) + at(1))
            return new_last, new_last, last
        return before + three_eighths * (at(4) + 3.0 * at(3) + 3.0 * at(2) + at(1)), last, before
    if k % 3 == 0:                     # simpson38
        new_last = last + three_eighths * (at(4) + 3.0 * at(3) + 3.0 * at(2) + at(1))
        return new_last, new_last, last
    if k % 3 == 2:
        return last + third * (at(3) + 4.0 * at(2) + at(1)), last, before
    return (before + third * (at(5) + 4.0 * at(4) + at(3)) + third * (at(3) + 4.0 * at(2) + at(1)),
            last, before)


@njit(cache=True)
def pairwise_sum(values, n):
    """``numpy.sum(values[:n])`` in numpy's order (pairwise: eight partial sums combined as a tree).

    Parameters
    ----------
    values : ndarray of float
    n : int
        At most 128 (numpy's block; :func:`teleop_sanfis.controller._numpy_sum` splits longer sums).

    Returns
    -------
    float
        The same bit for bit as ``numpy.sum`` (tested for every n up to 128).
    """
    if n < 8:
        total = 0.0
        for i in range(n):
            total += values[i]
        return total
    r = values[:8].copy()
    i = 8
    while i < n - n % 8:
        for j in range(8):
            r[j] += values[i + j]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        total += values[i]
        i += 1
    return total


@njit(cache=True)
def _power_and_rule_outputs(squares, slopes, augmented, coefficients_t):
    """The two operations of the fuzzy evaluation whose rounding is numpy's (a vectorized
    ``pow``, and BLAS for the rule outputs): evaluated by numpy itself, on arrays of the
    shapes of ``FuzzyCompensator._lean``."""
    with objmode(z="float64[:,:,:]", outputs="float64[:,:]"):
        z = squares ** slopes
        outputs = augmented @ coefficients_t
    return z, outputs


@njit(cache=True)
def _loop(kind, rule, c, patches, soil, times, values, dt, substeps, ctrl, enc, dev, human, ground_noise, n,
          columns, centers, widths, slopes, coefficients_t, rule_mf):
    """``controller._closed_loop`` for the compensators ``kind`` 0 (none), 1 (observer),
    2 (true load), 3 (fuzzy network) and the accumulator ``rule`` 0-3 (rectangle, trapezoid,
    simpson13, simpson38). Returns ``(states, inputs, slave rows, diverged period or -1)``."""
    h, gamma, r, b, limit, k_s, k_e, k_f = ctrl[0], ctrl[1], ctrl[2], ctrl[3], ctrl[4], ctrl[5], ctrl[6], ctrl[7]
    bar_m, b_w, iw_gamma, o_friction, o_inertia, o_h, o_alpha = (ctrl[8], ctrl[9], ctrl[10], ctrl[11], ctrl[12],
                                                                  ctrl[13], ctrl[14])
    neg_gamma = -gamma
    normal, floor = c[7], c[8]
    width = soil[6]
    states = np.empty((n + 1, N_STATES))
    inputs = np.empty((n, 12))
    slave = np.empty((n, 2, 8))
    x = np.zeros(N_STATES)
    u = np.empty(12)
    recent_r = np.empty(5)
    recent_l = np.empty(5)
    count = 0
    acc = np.zeros(6)                  # value, last, before (R, L)
    n_inputs, n_mfs = centers.shape[0], centers.shape[1]
    n_rules = rule_mf.shape[0]
    squares = np.empty((2, n_inputs, n_mfs))
    augmented = np.empty((2, n_inputs + 1))
    strengths = np.empty(n_rules)
    weighted = np.empty(n_rules)
    est_r = est_l = 0.0
    prev_r = prev_l = 0.0
    torque_r = torque_l = 0.0
    for k in range(n):
        t = k * h
        states[k] = x
        q_r, q_l = x[0], x[1]
        om_r, om_l = x[6] + enc[k, 0], x[7] + enc[k, 1]
        qd_r, qd_l = x[2] + dev[k, 0], x[3] + dev[k, 1]
        g_r = x[8] + b * x[9] + ground_noise[k, 0]
        g_l = x[8] - b * x[9] + ground_noise[k, 1]
        bt_r, bt_l = om_r + gamma * q_r, om_l + gamma * q_l
        if not (math.isfinite(bt_r) and math.isfinite(bt_l)):
            raise ValueError("sample must be finite")
        # RunningIntegral of both wheels (controller._pair_integral)
        if count == 5:
            for j in range(4):
                recent_r[j] = recent_r[j + 1]
                recent_l[j] = recent_l[j + 1]
        else:
            count += 1
        recent_r[count - 1], recent_l[count - 1] = bt_r, bt_l
        acc[0], acc[1], acc[2] = _rule_step(rule, h, recent_r, count, acc[0], acc[1], acc[2], k)
        acc[3], acc[4], acc[5] = _rule_step(rule, h, recent_l, count, acc[3], acc[4], acc[5], k)
        e_r, e_l = acc[0], acc[3]
        sp_r, sp_l = neg_gamma * q_r, neg_gamma * q_l
        ac_r, ac_l = neg_gamma * qd_r, neg_gamma * qd_l
        if k > 0:                      # DisturbanceObserver.update
            raw_r = torque_r - o_friction * om_r - o_inertia * (om_r - prev_r) / o_h
            raw_l = torque_l - o_friction * om_l - o_inertia * (om_l - prev_l) / o_h
            est_r, est_l = est_r + o_alpha * (raw_r - est_r), est_l + o_alpha * (raw_l - est_l)
        prev_r, prev_l = om_r, om_l
        row = slave[k]
        row[0, 0], row[0, 1], row[0, 2], row[0, 3] = sp_r, ac_r, ac_l, om_r
        row[0, 4], row[0, 5], row[0, 6], row[0, 7] = bt_r, e_r, r * om_r - g_r, est_r
        row[1, 0], row[1, 1], row[1, 2], row[1, 3] = sp_l, ac_l, ac_r, om_l
        row[1, 4], row[1, 5], row[1, 6], row[1, 7] = bt_l, e_l, r * om_l - g_l, est_l
        if kind == 0:
            dh_r = dh_l = 0.0
        elif kind == 1:
            dh_r = _first_min(_first_max(est_r, -limit), limit)
            dh_l = _first_min(_first_max(est_l, -limit), limit)
        elif kind == 2:                # TeleopPlant.wheel_load
            v, w, dist = x[8], x[9], x[13]
            v_r, v_l = v + b * w, v - b * w
            right = 0.0
            left = 0.0
            for p in range(patches.shape[0]):
                if dist < patches[p, 2] or dist > patches[p, 3]:
                    continue
                value = 0.5 * (math.tanh((dist - patches[p, 4]) / width) - math.tanh((dist - patches[p, 5]) / width))
                if patches[p, 0] != 0.0:
                    right += value
                if patches[p, 1] != 0.0:
                    left += value
            lam_r, lam_l = min(right, 1.0), min(left, 1.0)
            mu_r, s0_r = soil[0] + lam_r * soil[3], soil[1] + lam_r * soil[4]
            mu_l, s0_l = soil[0] + lam_l * soil[3], soil[1] + lam_l * soil[4]
            rim_r, rim_l = r * x[6], r * x[7]
            s_r = (rim_r - v_r) / max(abs(rim_r), abs(v_r), floor)
            s_l = (rim_l - v_l) / max(abs(rim_l), abs(v_l), floor)
            load_r = r * mu_r * normal * math.tanh(s_r / s0_r)
            load_l = r * mu_l * normal * math.tanh(s_l / s0_l)
            dh_r = _first_min(_first_max(load_r, -limit), limit)
            dh_l = _first_min(_first_max(load_l, -limit), limit)
        else:                          # FuzzyCompensator._lean
            for j in range(2):
                for i in range(n_inputs):
                    xi = row[j, columns[i]]
                    augmented[j, i] = xi
                    for m in range(n_mfs):
                        squares[j, i, m] = ((xi - centers[i, m]) / widths[i, m]) * ((xi - centers[i, m]) / widths[i, m])
                augmented[j, n_inputs] = 1.0
            z, outputs = _power_and_rule_outputs(squares, slopes, augmented, coefficients_t)
            dh_r = dh_l = 0.0
            for j in range(2):
                for q in range(n_rules):
                    w = 1.0 / (1.0 + z[j, 0, rule_mf[q, 0]])
                    for i in range(1, n_inputs):
                        w = w * (1.0 / (1.0 + z[j, i, rule_mf[q, i]]))
                    strengths[q] = w
                total = strengths[0]
                for q in range(1, n_rules):
                    total += strengths[q]
                if not total > 0.0:
                    total = 1.0
                for q in range(n_rules):
                    weighted[q] = (strengths[q] / total) * outputs[j, q]
                y = _first_min(_first_max(pairwise_sum(weighted, n_rules), -limit), limit)
                if j == 0:
                    dh_r = y
                else:
                    dh_l = y
        tbm_r, tbm_l = bar_m * om_r, bar_m * om_l
        tbs_r, tbs_l = b_w * om_r - iw_gamma * qd_r, b_w * om_l - iw_gamma * qd_l
        hat_r = -k_s * bt_r - k_e * e_r + dh_r
        hat_l = -k_s * bt_l - k_e * e_l + dh_l
        torque_r = _first_min(_first_max(tbs_r + hat_r, -limit), limit)
        torque_l = _first_min(_first_max(tbs_l + hat_l, -limit), limit)
        u[0], u[1], u[2], u[3] = tbm_r - k_f * bt_r, tbm_l - k_f * bt_l, torque_r, torque_l
        u[4], u[5], u[6], u[7] = tbm_r, tbm_l, tbs_r, tbs_l
        u[8], u[9], u[10], u[11] = dh_r, dh_l, human[k, 0], human[k, 1]
        inputs[k] = u
        x = _advance(c, patches, soil, times, values, dt, substeps, t, x, u)
        for i in range(N_STATES):
            if not math.isfinite(x[i]):
                states[k + 1] = x
                return states, inputs, slave, k
    states[n] = x
    return states, inputs, slave, -1

