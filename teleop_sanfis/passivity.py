"""Passivity-based coordination (4)-(6) and the passivity observer of (5) and (7).

Coordination outputs (4)
    ``Theta_m = qd_m + Gamma_m q_s``, ``Theta_s = qd_s + Gamma_s q_m`` and their rates
    ``dTheta_m = qdd_m + Gamma_m qd_s``, ``dTheta_s = qdd_s + Gamma_s qd_m`` (the same function
    one derivative higher). The paper uses one ``Gamma``; :func:`coordination_outputs` takes the
    two gains separately, because the reproduction keeps ``Gamma_s`` (the unlimited-workspace
    mapping) and sets ``Gamma_m = 0`` (see :func:`zero_dynamics_eigenvalues` for why (4) with
    ``Gamma_m = Gamma_s`` cannot be driven to zero).
Feedback passivation (6)
    With ``taubar_s = b_w qd_s - I_w Gamma_s qd_m`` the wheel dynamics
    ``I_w qdd_s + b_w qd_s = tau_s - r F`` become ``I_w dTheta_s/dt = tauhat_s`` with
    ``tauhat_s = tau_s - taubar_s - r F``, which is lossless from ``tauhat_s`` to ``Theta_s``
    with storage ``V_s = 1/2 Theta_s^T I_w Theta_s``; the master's ``taubar_m =
    -M_m Gamma_m qd_s`` vanishes for ``Gamma_m = 0``, leaving the device, which is passive
    from ``tauhat_m = tau_h + tau_m`` to ``qd_m`` with storage ``1/2 M_m qd^2 + 1/2 K_m q^2``
    and dissipation ``D_m qd^2``. So (5) holds with ``gamma_i = V_i(0)`` in continuous time;
    what a run measures is the effect of sampling, hold, noise and slip on it.
Passivity observer (Hannaford & Ryu 2002)
    ``E(n) = Delta T sum_{k<n} f(k)^T v(k)`` over sampled port variables: :func:`energy_integral`
    (any rule of :mod:`teleop_sanfis.quadrature`, rectangle by default, as Hannaford & Ryu) and
    the on-line :class:`PassivityObserver`. :func:`passivity_summary` reports the smallest
    value reached and compares it with ``-gamma``. :func:`port_energies` splits the same sum
    into the energy that entered and the energy that left a port, the two running sums the
    time-domain passivity controller of a delayed two-port needs (Ryu, Artigas & Preusche 2010;
    used by the ``"tdpa"`` layer of :mod:`teleop_sanfis.channel`).
Coupled teleoperator
    With the force feedback ``tau_m = -K_f Theta_s`` and ``tauhat_s = -K_s Theta_s - K_e e_s
    + dhat`` (``de_s/dt = Theta_s``), the storage ``S = 1/2 M_m |qd_m|^2 + 1/2 K_m |q_m|^2 +
    1/2 Theta_s^T I_w Theta_s + 1/2 K_e |e_s|^2`` satisfies ``dS/dt <= qd_m^T tau_h +
    Theta_s^T (dhat - r F)`` whenever ``K_f^2 <= 4 D_m K_s`` (Young's inequality on the cross
    term ``-K_f qd_m^T Theta_s``): :func:`check_force_feedback_gains`.
"""

from __future__ import annotations

import math

import numpy as np

from . import quadrature

__all__ = [
    "coordination_outputs",
    "zero_dynamics_eigenvalues",
    "passivation_inputs",
    "master_storage",
    "slave_storage",
    "check_force_feedback_gains",
    "energy_integral",
    "port_energies",
    "PassivityObserver",
    "passivity_summary",
]


def coordination_outputs(q_m, qd_m, q_s, qd_s, gamma, gamma_master=None):
    """Coordination outputs (4): ``Theta_m = qd_m + Gamma_m q_s``, ``Theta_s = qd_s + Gamma_s q_m``.

    Parameters
    ----------
    q_m, qd_m, q_s, qd_s : array_like, same shape
        Master position and velocity, slave position and velocity (any common shape;
        the last axis holds the channels).
    gamma : float or array_like
        ``Gamma_s`` (and ``Gamma_m`` when ``gamma_master`` is None, as printed in (4));
        a scalar or one positive value per channel (the diagonal of ``Gamma``).
    gamma_master : float or array_like, optional
        ``Gamma_m`` if it differs from ``gamma`` (non-negative).

    Returns
    -------
    (Theta_m, Theta_s) : tuple of ndarray
    """
    q_m, qd_m, q_s, qd_s = _same_shape(q_m=q_m, qd_m=qd_m, q_s=q_s, qd_s=qd_s)
    gamma_s = _gain(gamma, "gamma", strict=True)
    gamma_m = gamma_s if gamma_master is None else _gain(gamma_master, "gamma_master", strict=False)
    return qd_m + gamma_m * q_s, qd_s + gamma_s * q_m


def zero_dynamics_eigenvalues(gamma, gamma_master=None):
    """Eigenvalues of the motion that keeps ``Theta_m = Theta_s = 0`` in (4), per channel.

    ``Theta = 0`` means ``qd_m = -Gamma_m q_s`` and ``qd_s = -Gamma_s q_m``, a linear system
    with matrix ``[[0, -Gamma_m], [-Gamma_s, 0]]`` and eigenvalues ``+-sqrt(Gamma_m Gamma_s)``:
    for the paper's ``Gamma_m = Gamma_s = Gamma > 0`` a saddle (``qdd_m = Gamma^2 q_m``): on
    that motion ``q_m + q_s`` decays like ``exp(-Gamma t)`` but ``q_m - q_s`` grows like
    ``exp(Gamma t)``, so (4) as printed is not a coordination objective.

    Parameters
    ----------
    gamma, gamma_master : float
        ``Gamma_s`` and ``Gamma_m`` (default ``Gamma_m = Gamma_s``).

    Returns
    -------
    ndarray, shape (2,)
        Eigenvalues (real, sorted).
    """
    gamma_s = float(_gain(gamma, "gamma", strict=True))
    gamma_m = gamma_s if gamma_master is None else float(_gain(gamma_master, "gamma_master", strict=False))
    matrix = np.array([[0.0, -gamma_m], [-gamma_s, 0.0]])
    return np.sort(np.linalg.eigvals(matrix).real)


def passivation_inputs(cfg, qd_m, qd_s):
    """Feedback-passivation inputs (6) as used: ``(taubar_m, taubar_s)``.

    ``taubar_m = -M_m Gamma_m qd_s`` and ``taubar_s = b_w qd_s - I_w Gamma_s qd_m`` (the
    paper's ``-M Gamma qdd`` read as ``M Gamma`` times the derivative of the cross term of (4)).
    The controller calls this once per control period
    (:meth:`teleop_sanfis.controller.TeleopController.control`), so the checks are kept cheap.

    Parameters
    ----------
    cfg : TeleopConfig
    qd_m, qd_s : array_like, same shape, e.g. (2,) for one sample or (n, 2)
        Device velocity (m/s) and wheel speed (rad/s), as measured; finite.

    Returns
    -------
    (taubar_m, taubar_s) : tuple of ndarray
        Shape of the arguments.
    """
    qd_m = np.asarray(qd_m, dtype=float)
    qd_s = np.asarray(qd_s, dtype=float)
    if qd_m.shape != qd_s.shape:
        raise ValueError(f"arguments must have the same shape, got {{'qd_m': {qd_m.shape}, 'qd_s': {qd_s.shape}}}")
    if not (np.isfinite(qd_m).all() and np.isfinite(qd_s).all()):
        raise ValueError("qd_m and qd_s must be finite (no NaN or inf)")
    return (-cfg.master_mass * cfg.gamma_master_cross * qd_s,
            cfg.wheel_friction * qd_s - cfg.wheel_inertia * cfg.gamma * qd_m)


def master_storage(cfg, q_m, qd_m):
    """Energy of the device, ``1/2 M_m |qd_m|^2 + 1/2 K_m |q_m|^2`` (J), summed over axes."""
    q_m, qd_m = _same_shape(q_m=q_m, qd_m=qd_m)
    return 0.5 * np.sum(cfg.master_mass * qd_m**2 + cfg.master_stiffness * q_m**2, axis=-1)


def slave_storage(cfg, big_theta_s):
    """Storage of the passivated wheels, ``1/2 Theta_s^T I_w Theta_s`` (J)."""
    big_theta_s = np.asarray(big_theta_s, dtype=float)
    return 0.5 * cfg.wheel_inertia * np.sum(big_theta_s**2, axis=-1)


def check_force_feedback_gains(master_damping, slave_damping_gain, force_feedback_gain):
    """Check the passivity condition ``K_f^2 <= 4 D_m K_s`` of the coupled teleoperator.

    Parameters
    ----------
    master_damping : float
        ``D_m`` (N s/m), positive.
    slave_damping_gain : float
        ``K_s`` (N m s/rad), positive.
    force_feedback_gain : float
        ``K_f`` (N s/rad), non-negative.

    Returns
    -------
    float
        The margin ``K_f^2 / (4 D_m K_s)`` (<= 1).

    Raises
    ------
    ValueError
        If a gain is not positive/finite, or the condition is violated (unstable gains).
    """
    for name, value, strict in (("master_damping", master_damping, True),
                                ("slave_damping_gain", slave_damping_gain, True),
                                ("force_feedback_gain", force_feedback_gain, False)):
        if not isinstance(value, int | float | np.floating | np.integer) or not math.isfinite(value) \
                or value < 0 or (strict and value == 0):
            raise ValueError(f"{name} must be a {'positive' if strict else 'non-negative'} finite "
                             f"number, got {value!r}")
    margin = force_feedback_gain**2 / (4.0 * master_damping * slave_damping_gain)
    if margin > 1.0:
        raise ValueError(f"force_feedback_gain: unstable gains, K_f^2 = {force_feedback_gain**2:g} "
                         f"exceeds 4 D_m K_s = {4.0 * master_damping * slave_damping_gain:g}; "
                         "the coupled teleoperator is not passive")
    return float(margin)


def energy_integral(flow, effort, h, rule="rectangle"):
    """Running energy ``E(t_k) = int_0^{t_k} flow^T effort dt`` from sampled port variables.

    With ``rule="rectangle"`` this is Hannaford & Ryu's passivity observer
    ``E(n) = Delta T sum_{k<n} f(k) v(k)`` (the sample at ``t_n`` does not yet contribute);
    other rules of :mod:`teleop_sanfis.quadrature` give higher-order estimates of the same
    integral.

    Parameters
    ----------
    flow, effort : array_like, shape (n,) or (n, channels)
        Sampled velocities (e.g. ``Theta_i``) and forces (e.g. ``tauhat_i``); equal shapes,
        finite. Channels are summed (the inner product).
    h : float
        Sampling period (s), positive.
    rule : str, optional
        One of :data:`teleop_sanfis.quadrature.QUADRATURE_RULES`.

    Returns
    -------
    ndarray, shape (n,)
        ``E`` at every sample, ``E[0] = 0``.
    """
    power = _port_power(flow, effort)
    return quadrature.cumulative(power, h, rule)


def port_energies(flow, effort, h):
    """Energy that entered and energy that left a port, by the rectangle rule.

    ``E_in(n) = h sum_{k<n} max(P(k), 0)`` and ``E_out(n) = h sum_{k<n} max(-P(k), 0)`` with
    the port power ``P(k) = flow(k)^T effort(k)`` (positive into the port), so that
    ``E_in - E_out`` is Hannaford & Ryu's observer :func:`energy_integral` (rectangle rule)
    and both sums are non-decreasing: the form the two-port time-domain passivity approach
    transmits across a delayed channel (Ryu, Artigas & Preusche 2010).

    Parameters
    ----------
    flow, effort : array_like, shape (n,) or (n, channels)
        Equal shapes, finite; channels are summed into one port power.
    h : float
        Sampling period (s), positive.

    Returns
    -------
    (e_in, e_out) : tuple of ndarray, shape (n + 1,)
        Both 0 at the first entry; entry ``n`` includes the samples ``0 .. n - 1``.
    """
    power = _port_power(flow, effort)
    if isinstance(h, bool) or not isinstance(h, int | float | np.floating) or not math.isfinite(h) or h <= 0:
        raise ValueError(f"h must be a positive sampling period (s), got {h!r}")
    zero = np.zeros(1)
    return (np.concatenate([zero, h * np.cumsum(np.maximum(power, 0.0))]),
            np.concatenate([zero, h * np.cumsum(np.maximum(-power, 0.0))]))


class PassivityObserver:
    """On-line passivity observer: the running energy of one or more ports.

    Parameters
    ----------
    h : float
        Sampling period (s).
    rule : str, optional
        Quadrature rule (``"rectangle"`` = Hannaford & Ryu).

    Attributes
    ----------
    energy : float
        Energy after the last :meth:`update`.
    minimum : float
        Smallest energy seen so far.
    """

    def __init__(self, h, rule="rectangle"):
        self._integral = quadrature.RunningIntegral(h, rule)
        self.energy = 0.0
        self.minimum = 0.0

    def update(self, flow, effort):
        """Add the port variables of the next sample; returns the energy up to it."""
        flow = np.asarray(flow, dtype=float)
        effort = np.asarray(effort, dtype=float)
        if flow.shape != effort.shape:
            raise ValueError(f"flow and effort must have the same shape, got {flow.shape} and {effort.shape}")
        self.energy = float(self._integral.update(float(np.sum(flow * effort))))
        self.minimum = min(self.minimum, self.energy)
        return self.energy


def passivity_summary(energy, gamma=0.0, tolerance=0.0):
    """Smallest value of an energy integral and whether it stays above ``-gamma``.

    Parameters
    ----------
    energy : array_like, shape (n,)
        Running energy integral ((5), (7) or a port energy).
    gamma : float, optional
        The bound of (5)/(7) predicted by the storage, ``gamma = V(0) >= 0``.
    tolerance : float, optional
        Allowed numerical slack (J).

    Returns
    -------
    dict
        ``minimum`` (J), ``time_index_of_minimum``, ``final`` (J), ``gamma``, ``passive``
        (``minimum >= -gamma - tolerance``), ``shortfall`` (``max(0, -gamma - minimum)``).
    """
    energy = np.asarray(energy, dtype=float)
    if energy.ndim != 1 or energy.size == 0 or not np.all(np.isfinite(energy)):
        raise ValueError("energy must be a finite 1-D array with at least one sample")
    if not (math.isfinite(gamma) and gamma >= 0):
        raise ValueError(f"gamma must be a non-negative number, got {gamma!r}")
    k = int(np.argmin(energy))
    minimum = float(energy[k])
    return {"minimum": minimum, "time_index_of_minimum": k, "final": float(energy[-1]),
            "gamma": float(gamma), "passive": bool(minimum >= -gamma - tolerance),
            "shortfall": float(max(0.0, -gamma - minimum))}


# ----------------------------------------------------------------------------- helpers

def _same_shape(**arrays):
    values = {name: np.asarray(value, dtype=float) for name, value in arrays.items()}
    shapes = {name: value.shape for name, value in values.items()}
    if len(set(shapes.values())) != 1:
        raise ValueError(f"arguments must have the same shape, got {shapes}")
    for name, value in values.items():
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be finite (no NaN or inf)")
    return tuple(values.values())


def _gain(value, name, strict):
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0) or (strict and np.any(arr == 0)):
        raise ValueError(f"{name} must be {'positive' if strict else 'non-negative'} and finite "
                         f"(a scalar or the diagonal of Gamma), got {value!r}")
    return arr


def _port_power(flow, effort):
    """Port power flow^T effort per sample (channels summed), after checking the two arrays."""
    flow = np.asarray(flow, dtype=float)
    effort = np.asarray(effort, dtype=float)
    if flow.shape != effort.shape:
        raise ValueError(f"flow and effort must have the same shape, got {flow.shape} and {effort.shape}")
    if flow.ndim not in (1, 2) or flow.shape[0] < 1:
        raise ValueError(f"flow must have shape (n,) or (n, channels), got {flow.shape}")
    if not (np.all(np.isfinite(flow)) and np.all(np.isfinite(effort))):
        raise ValueError("flow and effort must be finite (no NaN or inf)")
    return flow * effort if flow.ndim == 1 else np.sum(flow * effort, axis=1)
