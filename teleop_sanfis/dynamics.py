"""Master device (1), operator, and slave wheeled mobile robot (2) with wheel slip.

Master (1)
    A 2-DOF planar haptic device, one axis per wheel (index ``j = R, L``):
    ``M_m qdd_m + D_m qd_m + K_m q_m = tau_m + tau_h`` per axis. The paper's
    ``C_m(q_m, qd_m) q_m`` multiplies the position and is read as the centering spring
    ``K_m``; ``g_m = 0`` (gravity-balanced device); the device friction ``tau_dm`` is 0.
Operator
    ``tau_h = K_h (q_h(t) - q_m) + B_h (qd_h(t) - qd_m) + n_h``: an arm impedance that tracks
    the intended position ``q_h(t)`` (:class:`WaypointCommand`), with force noise ``n_h``
    held over each control period.
Slave (2)
    Differential-drive robot; the two driving wheels and the body are separate bodies
    coupled by longitudinal traction (lateral slip of the body is excluded, which is the
    role of ``A^T(q_s) lambda`` in (2)). State of each wheel: angle ``phi_j`` (= ``q_s``),
    speed ``omega_j``; body: forward speed ``v``, yaw rate ``w``, pose ``(X, Y, psi)``.

    * wheel ``I_w omegȧ_j = tau_s,j - r F_j - b_w omega_j``
    * body ``m vdot = F_R + F_L - R_R - R_L``,
      ``I_z wdot = b (F_R - F_L) - b (R_R - R_L) - c_psi w``
    * ground speed of wheel j: ``v_R = v + b w``, ``v_L = v - b w`` (``b`` half track)
    * slip ratio ``s_j = (r omega_j - v_j) / max(|r omega_j|, |v_j|, v_floor)`` (so that
      ``v_j = r omega_j (1 - s_j)`` when driving and ``s = 0`` is pure rolling)
    * traction ``F_j = mu_j N tanh(s_j / s0_j)``; terrain resistance (the environment
      force ``tau_e``) ``R_j = c_rr,j N tanh(v_j / v_rr)``
    * terrain parameters ``mu, s0, c_rr`` blend smoothly from firm ground to loose soil on
      the patches of :class:`Terrain`, which lie along the distance travelled by the robot
      centre; a patch under one wheel only makes the wheels slip differently (skid).

Auxiliary states integrated with the plant (exact to the integrator's accuracy):
the ground angle ``phi_g,j = int v_j / r dt`` (so ``theta_j = phi_j - phi_g,j`` is the wheel's
slip angle), ``int q_m dt`` (so the slave's exact coordination error is
``e_s = phi + Gamma int q_m dt``), and the energy integrals of :mod:`teleop_sanfis.passivity`.

Integration: the controller is discrete (zero-order hold over the control period ``h``);
:meth:`TeleopPlant.step` advances one period by ``substeps`` fixed RK4 steps.
:meth:`TeleopPlant.step_reference` does the same with :func:`scipy.integrate.solve_ivp`
(Radau, tight tolerances) for checking the fixed-step scheme.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from . import kernel
from .config import PATCH_SIDES, TeleopConfig

__all__ = [
    "STATE_NAMES",
    "N_STATES",
    "INPUT_NAMES",
    "N_INPUTS",
    "Terrain",
    "nominal_terrain",
    "random_terrain",
    "WaypointCommand",
    "random_command",
    "Manoeuvre",
    "manoeuvre_command",
    "slip_ratio",
    "traction_force",
    "TeleopPlant",
    "pack_inputs",
]

#: Names of the plant state entries, in order.
STATE_NAMES = (
    "q_m_R", "q_m_L", "qd_m_R", "qd_m_L",          # master device (1)
    "phi_R", "phi_L", "omega_R", "omega_L",        # wheels: q_s, qd_s
    "v", "w", "X", "Y", "psi", "distance",          # body
    "phi_g_R", "phi_g_L",                          # ground angle int v_j / r
    "int_q_m_R", "int_q_m_L",                      # int q_m dt
    "P_m", "P_s", "P_coupled",                     # energy integrals (5) and the coupled supply
    "E_human", "E_terrain", "E_motor",             # physical port energies
)
N_STATES = len(STATE_NAMES)
_I = {name: k for k, name in enumerate(STATE_NAMES)}
#: The right-hand side reads only the first 14 states (master, wheels, body); the rest are integrals.
_N_READ = _I["distance"] + 1

#: Names of the inputs held over a control period (see :func:`pack_inputs`).
INPUT_NAMES = (
    "tau_m_R", "tau_m_L", "tau_s_R", "tau_s_L",
    "taubar_m_R", "taubar_m_L", "taubar_s_R", "taubar_s_L",
    "dhat_R", "dhat_L", "noise_h_R", "noise_h_L",
)
N_INPUTS = len(INPUT_NAMES)


def pack_inputs(tau_m, tau_s, taubar_m=(0.0, 0.0), taubar_s=(0.0, 0.0), dhat=(0.0, 0.0),
                human_noise=(0.0, 0.0)):
    """Input vector of :meth:`TeleopPlant.step`, held over one control period.

    Parameters
    ----------
    tau_m, tau_s : array_like, shape (2,)
        Master force (N) and wheel torques (N m) actually applied, (R, L).
    taubar_m, taubar_s : array_like, shape (2,), optional
        The feedback-passivation parts (6) of ``tau_m``, ``tau_s``; only used by the energy
        integral (5) (``tauhat = tau - taubar``).
    dhat : array_like, shape (2,), optional
        Compensator torque (the fuzzy term of (17)); only used by the coupled supply.
    human_noise : array_like, shape (2,), optional
        Operator force noise (N).

    Returns
    -------
    ndarray, shape (N_INPUTS,)
    """
    parts = [tau_m, tau_s, taubar_m, taubar_s, dhat, human_noise]
    names = ("tau_m", "tau_s", "taubar_m", "taubar_s", "dhat", "human_noise")
    out = []
    for name, part in zip(names, parts):
        arr = np.asarray(part, dtype=float)
        if arr.shape != (2,):
            raise ValueError(f"{name} must have shape (2,) (right, left), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {arr.tolist()}")
        out.append(arr)
    return np.concatenate(out)


@dataclass(frozen=True)
class Terrain:
    """Loose-soil patches along the distance travelled, and the two soil parameter sets.

    Attributes
    ----------
    patches : tuple of (str, float, float)
        ``(side, start, end)`` in metres of distance travelled by the robot centre.
    firm : tuple of float
        ``(mu, s0, c_rr)`` of firm ground.
    loose : tuple of float
        ``(mu, s0, c_rr)`` of loose soil.
    edge : float
        Width (m) of the smooth transition at a patch edge.
    """

    patches: tuple
    firm: tuple
    loose: tuple
    edge: float

    def __post_init__(self):
        for k, (side, start, end) in enumerate(self.patches):
            if side not in PATCH_SIDES or not start < end:
                raise ValueError(f"patches: patch {k} must be (side in {PATCH_SIDES}, start < end), "
                                 f"got {(side, start, end)!r}")
        for name in ("firm", "loose"):
            values = getattr(self, name)
            if len(values) != 3 or not all(math.isfinite(v) and v >= 0 for v in values) \
                    or values[0] <= 0 or values[1] <= 0:
                raise ValueError(f"{name} must be (mu > 0, s0 > 0, c_rr >= 0), got {values!r}")
        if not self.edge > 0:
            raise ValueError(f"edge must be positive, got {self.edge!r}")

    def loose_fraction(self, distance):
        """Loose-soil fraction ``lambda_j`` in [0, 1] under the right and left wheel.

        Each patch contributes ``0.5 (tanh((d - start)/w) - tanh((d - end)/w))`` with
        ``w = edge / 2``; overlapping contributions are capped at 1.
        """
        width = 0.5 * self.edge
        right = left = 0.0
        for side, start, end in self.patches:
            if distance < start - 6.0 * width or distance > end + 6.0 * width:
                continue
            value = 0.5 * (math.tanh((distance - start) / width) - math.tanh((distance - end) / width))
            if side != "left":
                right += value
            if side != "right":
                left += value
        return min(right, 1.0), min(left, 1.0)

    def soil(self, distance):
        """``((mu, s0, c_rr) right, (mu, s0, c_rr) left)`` at a distance travelled."""
        fractions = self.loose_fraction(distance)
        return tuple(tuple(f + lam * (l - f) for f, l in zip(self.firm, self.loose))
                     for lam in fractions)

    def to_dict(self):
        """Plain-JSON description."""
        return {"patches": [list(p) for p in self.patches], "firm": list(self.firm),
                "loose": list(self.loose), "edge": self.edge}


def nominal_terrain(cfg: TeleopConfig) -> Terrain:
    """The terrain of the configuration, without randomization."""
    return Terrain(patches=tuple(cfg.loose_patches),
                   firm=(cfg.firm_friction, cfg.firm_slip_scale, cfg.firm_rolling_resistance),
                   loose=(cfg.loose_friction, cfg.loose_slip_scale, cfg.loose_rolling_resistance),
                   edge=cfg.patch_edge)


def random_terrain(cfg: TeleopConfig, rng: np.random.Generator) -> Terrain:
    """A Monte Carlo terrain: patches shifted by ``U(-patch_jitter, patch_jitter)`` m and the
    loose-soil friction and resistance scaled by ``1 + U(-j, j)``, ``j = soil_strength_jitter``.

    Parameters
    ----------
    cfg : TeleopConfig
    rng : numpy.random.Generator
        The only source of randomness.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    patches = []
    for side, start, end in cfg.loose_patches:
        shift = rng.uniform(-cfg.patch_jitter, cfg.patch_jitter)
        start, end = max(start + shift, 0.0), end + shift
        patches.append((side, float(start), float(end)))
    j = cfg.soil_strength_jitter
    mu_scale, crr_scale = 1.0 + rng.uniform(-j, j, 2)
    loose_mu = min(cfg.loose_friction * mu_scale, cfg.firm_friction)
    return Terrain(patches=tuple(patches),
                   firm=(cfg.firm_friction, cfg.firm_slip_scale, cfg.firm_rolling_resistance),
                   loose=(float(loose_mu), cfg.loose_slip_scale,
                          float(cfg.loose_rolling_resistance * crr_scale)),
                   edge=cfg.patch_edge)


class WaypointCommand:
    """The operator's intended device position ``q_h(t)`` for the two axes (R, L).

    Consecutive waypoints are joined by half-cosine ramps (continuous velocity, zero at every
    waypoint); before the first and after the last waypoint the position is held.

    Parameters
    ----------
    waypoints : array_like, shape (n, 3)
        Rows ``(t, q_R, q_L)`` with strictly increasing ``t`` (s, m, m), ``n >= 2``.
    """

    def __init__(self, waypoints):
        wp = np.asarray(waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 3 or wp.shape[0] < 2:
            raise ValueError(f"waypoints must have shape (n >= 2, 3), got {wp.shape}")
        if not np.all(np.isfinite(wp)) or np.any(np.diff(wp[:, 0]) <= 0):
            raise ValueError("waypoints must be finite with strictly increasing times")
        self.waypoints = wp
        self._times = wp[:, 0].tolist()
        self._values = wp[:, 1:].tolist()

    def evaluate(self, t):
        """``(q_R, q_L, qd_R, qd_L, qdd_R, qdd_L)`` at time ``t`` (floats)."""
        times = self._times
        if t <= times[0]:
            q = self._values[0]
            return q[0], q[1], 0.0, 0.0, 0.0, 0.0
        if t >= times[-1]:
            q = self._values[-1]
            return q[0], q[1], 0.0, 0.0, 0.0, 0.0
        k = bisect.bisect_right(times, t) - 1
        t0, t1 = times[k], times[k + 1]
        q0, q1 = self._values[k], self._values[k + 1]
        duration = t1 - t0
        phase = math.pi * (t - t0) / duration
        blend = 0.5 * (1.0 - math.cos(phase))
        rate = 0.5 * math.pi / duration * math.sin(phase)
        curvature = 0.5 * (math.pi / duration) ** 2 * math.cos(phase)
        dR, dL = q1[0] - q0[0], q1[1] - q0[1]
        return (q0[0] + blend * dR, q0[1] + blend * dL, rate * dR, rate * dL,
                curvature * dR, curvature * dL)

    def __call__(self, t):
        """Arrays ``q_h``, ``qd_h``, ``qdd_h`` of shape (..., 2) at the time(s) ``t``."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        values = np.array([self.evaluate(float(s)) for s in ts.ravel()]).reshape(ts.shape + (6,))
        if np.ndim(t) == 0:
            values = values[0]
        return values[..., 0:2], values[..., 2:4], values[..., 4:6]


def random_command(cfg: TeleopConfig, rng: np.random.Generator, horizon=None) -> WaypointCommand:
    """Random piecewise command for training data: hold, ramp, hold, ...

    Each segment ramps in 1 s to a new device position per axis, drawn so that the
    commanded motion is forward (``q = -U(training_forward) level_max``, so that the run crosses
    the whole terrain) with a random turn component, then holds for ``U(training_hold)`` seconds.

    Parameters
    ----------
    cfg : TeleopConfig
    rng : numpy.random.Generator
        The only source of randomness.
    horizon : float, optional
        Duration covered (default ``cfg.training_horizon``).
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    horizon = cfg.training_horizon if horizon is None else float(horizon)
    level = cfg.training_level_max
    rows = [(0.0, 0.0, 0.0), (0.5, 0.0, 0.0)]
    t = 0.5
    lo, hi = cfg.training_forward
    while t < horizon:
        forward = -rng.uniform(lo, hi) * level
        turn = rng.uniform(-0.3, 0.3) * level
        q_r = float(np.clip(forward + turn, -level, level))
        q_l = float(np.clip(forward - turn, -level, level))
        t += 1.0
        rows.append((t, q_r, q_l))
        t += rng.uniform(*cfg.training_hold)
        rows.append((t, q_r, q_l))
    return WaypointCommand(rows)


@dataclass(frozen=True)
class Manoeuvre:
    """One manoeuvre of the scripted command (:func:`manoeuvre_command`).

    Attributes
    ----------
    index : int
    kind : str
        ``"start"`` (from rest), ``"speed"`` (both wheels change equally), ``"turn"`` (the
        wheels change differently) or ``"stop"`` (to rest).
    start, end : float
        Start of the step (s) and start of the next manoeuvre (s): the settling window.
    step : tuple of float
        Change of the commanded wheel speed ``-Gamma Delta q_h`` per wheel (rad/s), (R, L).
    """

    index: int
    kind: str
    start: float
    end: float
    step: tuple

    @property
    def step_size(self) -> float:
        """Largest |change of the commanded wheel speed| over the two wheels (rad/s)."""
        return max(abs(self.step[0]), abs(self.step[1]))


def manoeuvre_command(cfg: TeleopConfig):
    """The scripted manoeuvre command: rest, then steps in speed and turns with holds.

    The device position rests at 0 for ``cfg.manoeuvre_lead`` s, then visits
    ``cfg.manoeuvre_levels`` in order: each change ramps (half cosine) in
    ``cfg.manoeuvre_ramp`` s and holds until ``cfg.manoeuvre_hold`` s after its start.

    Returns
    -------
    command : WaypointCommand
    manoeuvres : tuple of Manoeuvre
    """
    rows = [(0.0, 0.0, 0.0)]
    if cfg.manoeuvre_lead > 0:
        rows.append((float(cfg.manoeuvre_lead), 0.0, 0.0))
    t = float(cfg.manoeuvre_lead)
    previous = (0.0, 0.0)
    out = []
    for k, (q_r, q_l) in enumerate(cfg.manoeuvre_levels):
        q_r, q_l = float(q_r), float(q_l)
        d_r, d_l = q_r - previous[0], q_l - previous[1]
        if previous == (0.0, 0.0):
            kind = "start"
        elif q_r == 0.0 and q_l == 0.0:
            kind = "stop"
        elif math.isclose(d_r, d_l, abs_tol=1e-12):
            kind = "speed"
        else:
            kind = "turn"
        out.append(Manoeuvre(k, kind, t, t + float(cfg.manoeuvre_hold),
                             (-cfg.gamma * d_r, -cfg.gamma * d_l)))
        rows.append((t + cfg.manoeuvre_ramp, q_r, q_l))
        t += float(cfg.manoeuvre_hold)
        rows.append((t, q_r, q_l))
        previous = (q_r, q_l)
    return WaypointCommand(rows), tuple(out)


def slip_ratio(wheel_speed, ground_speed, wheel_radius, speed_floor):
    """Longitudinal slip ratio ``(r omega - v) / max(|r omega|, |v|, v_floor)``.

    Parameters
    ----------
    wheel_speed : array_like
        Wheel angular speed ``omega`` (rad/s).
    ground_speed : array_like
        Speed of the wheel centre over the ground ``v`` (m/s).
    wheel_radius, speed_floor : float
        ``r`` (m) and the denominator's floor (m/s), both positive.

    Returns
    -------
    ndarray or float
        In [-1, 1] when driving or braking on the same direction; 0 is pure rolling
        (``v = r omega``); when driving, ``v = r omega (1 - s)``.
    """
    if not wheel_radius > 0 or not speed_floor > 0:
        raise ValueError("wheel_radius and speed_floor must be positive")
    rim = wheel_radius * np.asarray(wheel_speed, dtype=float)
    v = np.asarray(ground_speed, dtype=float)
    denominator = np.maximum(np.maximum(np.abs(rim), np.abs(v)), speed_floor)
    out = (rim - v) / denominator
    return float(out) if out.ndim == 0 else out


def traction_force(slip, friction, slip_scale, normal_load):
    """Traction ``mu N tanh(s / s0)`` (N): odd, slope ``mu N / s0`` at zero slip, saturating
    at ``mu N``."""
    return friction * normal_load * np.tanh(np.asarray(slip, dtype=float) / slip_scale)


class TeleopPlant:
    """Master device, operator and slave robot as one continuous-time plant.

    Parameters
    ----------
    cfg : TeleopConfig
    terrain : Terrain
    command : WaypointCommand
        The operator's intended device position ``q_h(t)``.

    Notes
    -----
    ``rhs(t, x, u)`` is written with scalar arithmetic (no numpy in the inner loop), which
    is several times faster than vectorized code for 24 states; its constants, the terrain's
    patches and the soil differences are bound once in a closure (``_build_derivative``), and
    :meth:`advance_python` shares the operator's intent between RK4 stages of one time. The
    simulations advance the plant with the compiled copy of both (:mod:`teleop_sanfis.kernel`,
    ``arrays``), the same bit for bit.
    """

    def __init__(self, cfg: TeleopConfig, terrain: Terrain, command: WaypointCommand):
        if not isinstance(cfg, TeleopConfig):
            raise ValueError("cfg must be a TeleopConfig")
        if not isinstance(terrain, Terrain):
            raise ValueError("terrain must be a Terrain")
        if not isinstance(command, WaypointCommand):
            raise ValueError("command must be a WaypointCommand")
        self.cfg, self.terrain, self.command = cfg, terrain, command
        # constants of the right-hand side as plain floats (attribute lookups and numpy
        # scalars dominate the cost of a 24-state scalar right-hand side)
        self._constants = tuple(float(v) for v in (
            cfg.human_stiffness, cfg.human_damping, 1.0 / cfg.master_mass, cfg.master_damping,
            cfg.master_stiffness, cfg.wheel_radius, cfg.half_track, cfg.wheel_normal_load,
            cfg.slip_speed_floor, cfg.resistance_speed_scale, 1.0 / cfg.wheel_inertia,
            cfg.wheel_friction, 1.0 / cfg.robot_mass, 1.0 / cfg.robot_yaw_inertia, cfg.yaw_damping,
            cfg.gamma, cfg.gamma_master_cross))
        self._derivative = self._build_derivative()
        self.arrays = kernel.plant_arrays(self)     # the compiled kernels' view of the plant

    def initial_state(self):
        """All zeros: device centred, robot at rest at the origin heading along X."""
        return np.zeros(N_STATES)

    # ------------------------------------------------------------------ right-hand side
    def rhs(self, t, x, u):
        """Time derivative of the state ``x`` under the held inputs ``u`` (:func:`pack_inputs`)."""
        return kernel.rhs(self.arrays, t, x, u)     # compiled, the same bit for bit as _rhs

    def _rhs(self, t, x, u):
        qh_r, qh_l, dqh_r, dqh_l, _, _ = self.command.evaluate(t)
        x = x.tolist() if isinstance(x, np.ndarray) else x
        u = u.tolist() if isinstance(u, np.ndarray) else u
        return self._derivative(qh_r, qh_l, dqh_r, dqh_l, x, u)

    def _build_derivative(self):
        """The right-hand side given the operator's intent, as a closure over plain floats.

        ``derivative(qh_r, qh_l, dqh_r, dqh_l, x, u)`` with ``x``, ``u`` lists of floats returns
        the 24 derivatives as a tuple. Constants, the terrain's patches and the soil
        differences ``loose - firm`` are bound once, so a call does no attribute look-up;
        the arithmetic is that of :meth:`Terrain.soil` and the model equations, operation
        for operation (the results are bit-identical to a direct evaluation).
        """
        (k_h, b_h, inv_mm, d_m, k_m, r, b, normal, floor, vrr, inv_iw, b_w, inv_mass, inv_iz,
         c_psi, gam, gam_m) = self._constants
        terrain = self.terrain
        width = 0.5 * terrain.edge
        patches = tuple((side != "left", side != "right", start - 6.0 * width, end + 6.0 * width,
                         start, end) for side, start, end in terrain.patches)
        (mu_f, s0_f, crr_f), (mu_lo, s0_lo, crr_lo) = terrain.firm, terrain.loose
        d_mu, d_s0, d_crr = mu_lo - mu_f, s0_lo - s0_f, crr_lo - crr_f
        tanh, cos, sin = math.tanh, math.cos, math.sin

        def derivative(qh_r, qh_l, dqh_r, dqh_l, x, u):
            (q_r, q_l, dq_r, dq_l, ph_r, ph_l, om_r, om_l, v, w, _x, _y, psi, dist) = x[:14]
            (tm_r, tm_l, ts_r, ts_l, bm_r, bm_l, bs_r, bs_l, dh_r, dh_l, nh_r, nh_l) = u
            th_r = k_h * (qh_r - q_r) + b_h * (dqh_r - dq_r) + nh_r
            th_l = k_h * (qh_l - q_l) + b_h * (dqh_l - dq_l) + nh_l
            ddq_r = (th_r + tm_r - d_m * dq_r - k_m * q_r) * inv_mm
            ddq_l = (th_l + tm_l - d_m * dq_l - k_m * q_l) * inv_mm

            v_r, v_l = v + b * w, v - b * w
            right = left = 0.0                      # Terrain.loose_fraction
            for on_right, on_left, lo, hi, start, end in patches:
                if dist < lo or dist > hi:
                    continue
                value = 0.5 * (tanh((dist - start) / width) - tanh((dist - end) / width))
                if on_right:
                    right += value
                if on_left:
                    left += value
            lam_r, lam_l = min(right, 1.0), min(left, 1.0)
            mu_r, s0_r, crr_r = mu_f + lam_r * d_mu, s0_f + lam_r * d_s0, crr_f + lam_r * d_crr
            mu_l, s0_l, crr_l = mu_f + lam_l * d_mu, s0_f + lam_l * d_s0, crr_f + lam_l * d_crr
            rim_r, rim_l = r * om_r, r * om_l
            s_r = (rim_r - v_r) / max(abs(rim_r), abs(v_r), floor)
            s_l = (rim_l - v_l) / max(abs(rim_l), abs(v_l), floor)
            f_r = mu_r * normal * tanh(s_r / s0_r)
            f_l = mu_l * normal * tanh(s_l / s0_l)
            res_r = crr_r * normal * tanh(v_r / vrr)
            res_l = crr_l * normal * tanh(v_l / vrr)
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
            return (dq_r, dq_l, ddq_r, ddq_l, om_r, om_l, dom_r, dom_l, dv, dw,
                    v * cos(psi), v * sin(psi), w, v, v_r / r, v_l / r, q_r, q_l,
                    p_m, p_s, p_coupled, e_human, res_r * v_r + res_l * v_l, ts_r * om_r + ts_l * om_l)

        return derivative

    def wheel_load(self, x):
        """The wheel load ``r F_j`` (N m, shape (2,)) at the state ``x`` (traction of (2))."""
        (_, _, _, _, _, r, b, normal, floor, *_rest) = self._constants
        om_r, om_l, v, w, dist = float(x[6]), float(x[7]), float(x[8]), float(x[9]), float(x[13])
        v_r, v_l = v + b * w, v - b * w
        (mu_r, s0_r, _), (mu_l, s0_l, _) = self.terrain.soil(dist)
        rim_r, rim_l = r * om_r, r * om_l
        s_r = (rim_r - v_r) / max(abs(rim_r), abs(v_r), floor)
        s_l = (rim_l - v_l) / max(abs(rim_l), abs(v_l), floor)
        return np.array([r * mu_r * normal * math.tanh(s_r / s0_r), r * mu_l * normal * math.tanh(s_l / s0_l)])

    # ------------------------------------------------------------------ integration
    def step(self, t, x, u):
        """Advance one control period ``h`` from ``(t, x)`` with the inputs ``u`` held (RK4).

        Returns
        -------
        ndarray
            State at ``t + h``.
        """
        u = u.tolist() if isinstance(u, np.ndarray) else list(u)
        y = np.asarray(x, dtype=float).tolist()
        return np.array(self.advance(t, y, u))

    def advance(self, t, y, u):
        """:meth:`step` on plain floats, for a simulation loop that keeps its state as a list.

        Parameters
        ----------
        t : float
        y : list of float, length N_STATES
        u : list of float, length N_INPUTS (:func:`pack_inputs`); not checked

        Returns
        -------
        list of float
            The state at ``t + h`` after ``substeps`` RK4 steps (the compiled
            :func:`teleop_sanfis.kernel.advance_period`, bit-identical to :meth:`advance_python`).
        """
        return kernel.advance_period(self.arrays, t, np.array(y, dtype=float), np.array(u, dtype=float)).tolist()

    def advance_python(self, t, y, u):
        """:meth:`advance` in pure Python: the reference the compiled kernel is tested against.

        Notes
        -----
        The same arithmetic as the classic scheme, with two savings that do not change a bit:
        the operator's intent is evaluated once per distinct time (the two midpoint stages
        share it, and a stage time equal to the previous step's end reuses it), and the stage
        states are formed only for the entries the right-hand side reads (the first 14: master,
        wheels, body; the auxiliary integrals enter only the final combination).
        """
        dt = self.cfg.integration_step
        half = 0.5 * dt
        sixth = dt / 6.0
        f = self._derivative
        evaluate = self.command.evaluate
        end_time, end = None, None
        for k in range(self.cfg.substeps):
            tk = t + k * dt
            a = end if tk == end_time else evaluate(tk)
            m = evaluate(tk + half)
            end_time = tk + dt
            end = evaluate(end_time)
            k1 = f(a[0], a[1], a[2], a[3], y, u)
            y_read = y[:_N_READ]
            k2 = f(m[0], m[1], m[2], m[3], [p + half * q for p, q in zip(y_read, k1)], u)
            k3 = f(m[0], m[1], m[2], m[3], [p + half * q for p, q in zip(y_read, k2)], u)
            k4 = f(end[0], end[1], end[2], end[3], [p + dt * q for p, q in zip(y_read, k3)], u)
            y = [p + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                 for p, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]
        return y

    def step_reference(self, t, x, u, rtol=1e-9, atol=1e-11):
        """Advance one control period with :func:`scipy.integrate.solve_ivp` (Radau)."""
        h = self.cfg.control_period
        u = np.asarray(u, dtype=float)
        sol = solve_ivp(lambda s, y: kernel.rhs(self.arrays, s, y, u), (t, t + h), np.asarray(x, dtype=float),
                        method="Radau", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {t:g}: {sol.message}")
        return sol.y[:, -1]

    # ------------------------------------------------------------------ outputs
    def signals(self, t, x, u):
        """Derived signals at ``(t, x)`` under the held inputs ``u``.

        Returns
        -------
        dict of ndarray, each shape (2,) (right, left)
            ``tau_h`` (operator force), ``qdd_m`` (device acceleration), ``omega_dot``
            (wheel acceleration), ``ground_speed`` (v_j), ``slip`` (slip ratio),
            ``traction`` (F_j), ``resistance`` (R_j, the environment force), ``loose``
            (loose-soil fraction), ``big_theta_s`` and ``big_theta_s_dot`` ((4)), and the
            operator's intent ``q_h``, ``qd_h``, ``qdd_h``.
        """
        out = self.signals_along(np.array([t]), np.asarray(x, dtype=float)[None],
                                 np.asarray(u, dtype=float)[None])
        return {key: value[0] for key, value in out.items()}

    def signals_along(self, t, states, inputs):
        """:meth:`signals` for many samples: ``t`` (n,), ``states`` (n, N_STATES), ``inputs``
        (n, N_INPUTS); every returned array has shape (n, 2)."""
        c = self.cfg
        t = np.asarray(t, dtype=float)
        states = np.asarray(states, dtype=float)
        inputs = np.asarray(inputs, dtype=float)
        n = t.size
        if states.shape[0] != n or inputs.shape != (n, N_INPUTS) or states.shape[1] < N_STATES:
            raise ValueError(f"need t (n,), states (n, {N_STATES}) and inputs (n, {N_INPUTS}); got "
                             f"{t.shape}, {states.shape}, {inputs.shape}")
        intent = np.array([self.command.evaluate(s) for s in t.tolist()]).reshape(n, 6)
        derivatives = kernel.derivatives_along(self.arrays, intent[:, :4], states[:, :N_STATES], inputs)
        distance = states[:, _I["distance"]]
        loose = np.array([self.terrain.loose_fraction(d) for d in distance.tolist()]).reshape(n, 2)
        # Terrain.soil, elementwise: firm + lambda (loose - firm) per parameter, (n, 2, 3)
        firm = np.array(self.terrain.firm)
        soil = firm + loose[:, :, None] * (np.array(self.terrain.loose) - firm)
        q_m, dq_m = states[:, 0:2], states[:, 2:4]
        q_h, qd_h, qdd_h = intent[:, 0:2], intent[:, 2:4], intent[:, 4:6]
        tau_h = (c.human_stiffness * (q_h - q_m) + c.human_damping * (qd_h - dq_m) + inputs[:, 10:12])
        v, w = states[:, _I["v"]], states[:, _I["w"]]
        ground = np.column_stack([v + c.half_track * w, v - c.half_track * w])
        omega = states[:, 6:8]
        slip = slip_ratio(omega, ground, c.wheel_radius, c.slip_speed_floor)
        normal = c.wheel_normal_load
        omega_dot = derivatives[:, 6:8]
        return {
            "tau_h": tau_h,
            "qdd_m": derivatives[:, 2:4],
            "omega_dot": omega_dot,
            "ground_speed": ground,
            "slip": slip,
            "traction": traction_force(slip, soil[:, :, 0], soil[:, :, 1], normal),
            "resistance": soil[:, :, 2] * normal * np.tanh(ground / c.resistance_speed_scale),
            "loose": loose,
            "big_theta_s": omega + c.gamma * q_m,
            "big_theta_s_dot": omega_dot + c.gamma * dq_m,
            "q_h": q_h,
            "qd_h": qd_h,
            "qdd_h": qdd_h,
        }
