"""Settings of the tracking design of Section IV, with the paper's values and the reasons.

:class:`TrackingDesign` holds every choice that the paper does not state or that this
variant changes -- operating points of the controller rules (the fuzzy rules of (32) and
(9), (60)), the weights Q_1, Q_2, R of (38), (59), the reference model (33), (57), the
decay factor of Step 1 (46), (49), the method of Step 2 (50)-(55) and the actuator limits
of (24) -- and :meth:`TrackingDesign.deviations` lists each against the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..config import Deviation
from ..lmi.verify import DEFAULT_RTOL

__all__ = ["TrackingDesign", "TrackingDesignError"]


class TrackingDesignError(ValueError):
    """Invalid :class:`TrackingDesign` value; ``field`` names the offending field."""

    def __init__(self, field_name, reason):
        self.field = field_name
        super().__init__(f"{field_name}: {reason}")


@dataclass(frozen=True)
class TrackingDesign:
    """Every setting of the tracking design that the paper does not give or that differs.

    Attributes
    ----------
    speed_points : tuple of float
        Operating points of the reference step length dd_r (m per step), premise 1 of the
        controller rules.
    turn_points : tuple of float
        Operating points of the reference turn dth_r (rad per step), premise 2.
    q1 : float
        Q_1 = q1 I_3 on the robot-frame tracking error e.
    q2 : float
        Q_2 = q2 I on the observer error e_bar (23 entries with the smoothing models).
    r : float
        R = r I_2 on the feedback part of u.
    a_r : float
        A_r = a_r I_3 of the reference model (33), B_r = I - A_r.
    step1_decay : float
        lam in Step 1: (A+BK)^T P1 (A+BK) - lam P1 + Q1 + K^T R K <= 0.
    step2_method : str
        "paper": (53)-(55) with slack matrices; "exact": (43) in Schur form.
    step2_solver : str
        Solver of Step 2 (no fallback: the alternatives take minutes on this problem).
    cancel_actuator_bias : bool
        Subtract f_hat = M_f^T F_hat from the command.
    verify_rtol : float
        Relative tolerance of the eigenvalue checks.
    max_heading_step : float
        Largest |Delta theta| command (rad per step) sent to the plant (saturation).
    max_speed_step : float
        Largest |Delta d| command (m per step).
    construction : {"interpolation", "sector"}
        How the T-S rules stand for the heading and the turn. "interpolation": rule points on the
        circle (headings) and at ``turn_points`` with triangular memberships, which interpolate
        the rotations and so miss the matrices between the points. "sector": the exact
        sector-nonlinearity construction -- heading vertices of the polygon circumscribed about
        the unit circle (:func:`nlos_repro.fuzzy.sector_heading_model`) and turn vertices of the
        triangle around the arc |dth_r| <= ``turn_range``, times the two extreme
        ``speed_points``; every matrix of (41) is then exactly a convex combination of vertex
        values at every heading, turn in range and speed in range, so (43) on the vertex blocks
        covers the operating range. Implies ``common_gain``.
    turn_range : float
        Half-width of the reference turns (rad/step) the sector construction covers.
    common_gain : bool
        One feedback gain for every controller rule. Exact for Step 1: with every pair (k, l)
        of (49) imposed, any one K_l satisfies the blocks of every model k, so a common gain
        reaches the same W_1; it halves the blocks of Step 2 (pairs (k, l) -> k).
    bias_ekf_drive_scale : float
        Beyond the paper: factor on the smoothing models' drive (the RMS of the extrapolation
        errors f~, s~) in the extended Kalman filter on (26) that serves as the reference
        estimator of the biases (:func:`nlos_repro.tracking.kalman_bias_estimates`).
    heading_vertices : int
        Number of vertices of the polygon circumscribed about the unit circle that the sector
        construction uses for the heading (>= 3; the vertices lie at radius 1 / cos(pi / k), so
        more vertices give a smaller hull and more LMI blocks). Sector construction only; for
        k != the number of heading points of the configuration the T-S model gets k equally
        spaced heading rules (90 deg + 360 deg i / k).
    step2_p1 : {"step1", "free"}
        "step1": Step 2 keeps P1 of Step 1 (the two-step design as printed); "free": Step 2 treats
        P1 as an unknown too (the gains K stay those of Step 1; the Schur form of (43) stays linear,
        :mod:`nlos_repro.lmi.step2_joint`), a relaxation that can only lower rho. Requires
        ``step2_method = "exact"``.
    """

    speed_points: tuple = (0.4, 1.4)
    turn_points: tuple = (0.0,)
    q1: float = 1e-3
    q2: float = 3e-3
    r: float = 0.5
    a_r: float = 0.3
    step1_decay: float = 0.9
    step2_method: str = "exact"
    step2_solver: str = "SDPA"
    cancel_actuator_bias: bool = True
    verify_rtol: float = DEFAULT_RTOL
    max_heading_step: float = math.pi / 4
    max_speed_step: float = 5.0
    construction: str = "interpolation"
    turn_range: float = 0.05
    common_gain: bool = False
    bias_ekf_drive_scale: float = 3.0
    heading_vertices: int = 3
    step2_p1: str = "step1"

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, list | np.ndarray):
                object.__setattr__(self, f.name, tuple(float(x) for x in v))
        for name in ("speed_points", "turn_points"):
            pts = np.asarray(getattr(self, name), dtype=float)
            if pts.ndim != 1 or pts.size < 1 or not np.all(np.isfinite(pts)):
                raise TrackingDesignError(name, f"expected a non-empty 1-D sequence of finite numbers, got {getattr(self, name)!r}")
            if np.any(np.diff(pts) <= 0):
                raise TrackingDesignError(name, f"operating points must be strictly increasing, got {pts.tolist()}")
        if min(self.speed_points) <= 0:
            raise TrackingDesignError("speed_points", "step lengths must be > 0: the error model is not "
                                      f"controllable at dd_r = 0 (got {list(self.speed_points)})")
        if max(abs(x) for x in self.turn_points) >= math.pi / 2:
            raise TrackingDesignError("turn_points", f"turns must be below pi/2 per step, got {list(self.turn_points)}")
        for name in ("q1", "q2"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v >= 0):
                raise TrackingDesignError(name, f"weight must be non-negative and finite, got {v!r}")
        if not (isinstance(self.r, int | float) and np.isfinite(self.r) and self.r > 0):
            raise TrackingDesignError("r", f"must be positive, got {self.r!r}")
        if not (0 <= self.a_r < 1):
            raise TrackingDesignError("a_r", f"reference model must be stable, need 0 <= a_r < 1, got {self.a_r!r}")
        if not (0 < self.step1_decay <= 1):
            raise TrackingDesignError("step1_decay", f"must lie in (0, 1], got {self.step1_decay!r}")
        if not isinstance(self.step2_solver, str) or not self.step2_solver:
            raise TrackingDesignError("step2_solver", f"must be a cvxpy solver name, got {self.step2_solver!r}")
        if self.step2_method not in ("paper", "exact"):
            raise TrackingDesignError("step2_method", f"must be 'paper' or 'exact', got {self.step2_method!r}")
        if self.construction not in ("interpolation", "sector"):
            raise TrackingDesignError("construction", f"must be 'interpolation' or 'sector', got {self.construction!r}")
        if not (isinstance(self.turn_range, int | float) and 0 < self.turn_range < math.pi / 3):
            raise TrackingDesignError("turn_range", f"must lie in (0, pi/3) rad per step, got {self.turn_range!r}")
        if self.construction == "sector" and len(self.speed_points) != 2:
            raise TrackingDesignError("speed_points", "the sector construction takes the speed range as exactly two "
                                      f"points (min, max), got {list(self.speed_points)}")
        if isinstance(self.heading_vertices, bool) or not isinstance(self.heading_vertices, int) \
                or not 3 <= self.heading_vertices <= 24:
            raise TrackingDesignError("heading_vertices", f"must be an integer in 3..24, got {self.heading_vertices!r}")
        if self.heading_vertices != 3 and self.construction != "sector":
            raise TrackingDesignError("heading_vertices", "only the sector construction has heading vertices "
                                      f"(construction = {self.construction!r})")
        if self.step2_p1 not in ("step1", "free"):
            raise TrackingDesignError("step2_p1", f"must be 'step1' or 'free', got {self.step2_p1!r}")
        if self.step2_p1 == "free" and self.step2_method != "exact":
            raise TrackingDesignError("step2_p1", "P1 can be a Step 2 unknown only with step2_method = 'exact'")
        if not isinstance(self.common_gain, bool):
            raise TrackingDesignError("common_gain", f"must be a bool, got {self.common_gain!r}")
        if not isinstance(self.cancel_actuator_bias, bool):
            raise TrackingDesignError("cancel_actuator_bias", f"must be a bool, got {self.cancel_actuator_bias!r}")
        if not (0 < self.verify_rtol < 1e-3):
            raise TrackingDesignError("verify_rtol", f"must lie in (0, 1e-3), got {self.verify_rtol!r}")
        for name in ("max_heading_step", "max_speed_step", "bias_ekf_drive_scale"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise TrackingDesignError(name, f"must be positive, got {v!r}")

    @property
    def n_rules(self) -> int:
        """Number of controller rules (vertices for the sector construction)."""
        if self.construction == "sector":
            return 2 * 3
        return len(self.speed_points) * len(self.turn_points)

    @property
    def uses_common_gain(self) -> bool:
        """True when every controller rule has the same gain (``common_gain`` or the sector construction)."""
        return self.common_gain or self.construction == "sector"

    def deviations(self) -> list[Deviation]:
        """Paper's value, value used and reason for every field."""
        return [
            Deviation("tracked state", "(26), (32), (41)", "X_bar - X_bar_r (23 entries: F, S, pose)",
                      "e = [R(theta)^T (p_r - p); theta_r - theta] (3 entries) along X_r",
                      "For fixed theta_i the lateral direction of (26) and the bias states are not "
                      "controllable (eigenvalue 1 for every K): Step 1 with Q_1 > 0 has no finite P_1 "
                      "(as-stated diagnostic). The robot-frame error of a moving reference is controllable."),
            Deviation("speed_points, turn_points", "(9), (60)",
                      "controller rules = the 27 pose rules (60)",
                      f"dd_r in {list(self.speed_points)} m/step x dth_r in {list(self.turn_points)} rad/step "
                      f"({self.n_rules} rules, triangular memberships)",
                      "The linearized error model depends on the reference's step length and turn, not on "
                      "the pose; the reference circle has dd_r = 0.84 m, dth_r = -0.021 rad per step. One turn "
                      "point (0) keeps Step 2 under a minute (its cost grows with the square of the number of "
                      "controller rules); the neglected turn is a 1.2 deg rotation of the local model."),
            Deviation("q1, q2, r", "(59)", "Q_1 = 1e-3 I_11, Q_2 = 3e-3 I_11, R = 0.5 I_3",
                      f"Q_1 = {self.q1:g} I_3 (on e), Q_2 = {self.q2:g} I_n (n = observer state), "
                      f"R = {self.r:g} I_2 (on the feedback part of u)",
                      "Dimensions follow the states and the 2-input u; the values are the paper's. Q_1 does "
                      "not weight exogenous, uncontrollable bias states."),
            Deviation("a_r", "(57)", "A_r = 0.3 I_3, A_r_bar = diag(0, 0, A_r), B_r_bar = I_11 - A_r_bar",
                      f"A_r = {self.a_r:g} I_3, B_r = I_3 - A_r on the 3-entry reference state",
                      "The zero blocks of A_r_bar for F and S carry no information in the variant."),
            Deviation("step1_decay", "(46), (49)", "-W_1 in the top-left block (lam = 1)",
                      f"lam = {self.step1_decay:g}, objective max lambda_min(W_1)",
                      "Step 2 must absorb the coupling from the observer error through Pi_11; with the "
                      "printed (46) the step-1 solution can be tight (Pi_11 singular) and Step 2 infeasible. "
                      "Maximizing lambda_min(W_1) makes P_1 (and hence rho) small."),
            Deviation("step2_method", "(50)-(55)", "(53)-(55), slack R_ij, S_ij per rule pair",
                      f"'{self.step2_method}' with {self.step2_solver}" + ("; slacks shared over the output rules of one heading rule" if self.step2_method == "paper" else
                      ": (43) itself in Schur form, linear in P2, P3, M_g, rho once P1, K are fixed"),
                      "The completing-squares bound (50) doubles (A - L C)^T P3 (A - L C): it asks the observer "
                      "error to contract by 1/sqrt(2) per step for every rule pair, and (53)-(55) are reported "
                      "infeasible by SDPA on this system (notebook). The Schur form is exact for fixed P1, K."),
            Deviation("observer gains", "(32)", "one L_i per rule (27)",
                      "one L per heading operating point (3), shared by the 9 position rules of that heading",
                      "A_i of (26) depends only on theta_i; sharing makes the 729 observer pairs 27 "
                      "distinct LMI blocks. The verification still checks all 729 x controller pairs."),
            Deviation("cancel_actuator_bias", "(32), Fig. 6", "u = K_j (X_hat_bar - X_bar_r)",
                      "u = u_ff + K_l e_hat - M_f^T F_hat" if self.cancel_actuator_bias else "u = u_ff + K_l e_hat",
                      "F is exogenous and not controllable; the paper's remark that Delta d* cancels f(t)."),
            Deviation("X_r(0), reference heading", "(33), (58)", "not given",
                      "X_r(0) = r(0); reference heading = heading of the chord X_r(t) -> X_r(t+1)",
                      "Makes the reference an exact unicycle path, so the chord feed-forward is exact."),
            Deviation("max_heading_step, max_speed_step", "(24)", "no actuator limits",
                      f"|Delta theta| <= {self.max_heading_step:.3g} rad, |Delta d| <= {self.max_speed_step:g} m per step",
                      "The initial heading estimate is off by 90 deg; the limits only act in the first steps "
                      "(counted in the simulation output)."),
            Deviation("verify_rtol", "(43)", "LMI toolbox feasibility", f"lambda_max <= {self.verify_rtol:g} max(1, ||block||)",
                      "Same relative tolerance as the Theorem 1 check (nlos_repro.lmi.verify)."),
            Deviation("construction", "(9), (26), (32)", "rules at operating points, interpolated",
                      self.construction + (f" (headings: circumscribed polygon; turns |dth_r| <= {self.turn_range:g} rad/step; "
                                           "one common gain)" if self.construction == "sector" else ""),
                      "Three heading points interpolate the rotations B(theta), G(theta), H_v(theta) with errors up "
                      "to 0.5, so (43) on the rule blocks does not cover the headings between them (notebook). The "
                      "sector construction makes every matrix of (41) a convex combination of its vertex values."),
            Deviation("common_gain", "(32), (49)", "one K_j per rule",
                      "one gain for every controller rule" if self.uses_common_gain else "one gain per controller rule",
                      "Exact for Step 1 (any K_l of a solution satisfies every model's block); Step 1 returns "
                      "identical rule gains anyway (notebook)."),
            Deviation("bias_ekf_drive_scale", "Fig. 3", "no reference estimator",
                      f"EKF on (26) with the f~, s~ drive x{self.bias_ekf_drive_scale:g} the RMS of the extrapolation errors",
                      "Beyond the paper, to separate the observer's failure from the information's. The "
                      "extrapolation errors of episode biases are concentrated at the episode edges, so the "
                      "drive at their RMS is too small for the filter to follow an onset; the notebook "
                      "shows the factors 1, 3 and 10."),
            Deviation("heading_vertices", "(9), (60)", "3 heading rules",
                      f"{self.heading_vertices} heading vertices" + (" (circumscribed polygon)" if self.construction == "sector" else ""),
                      "Sector construction only: the hull of a circumscribed polygon with k vertices reaches radius "
                      "1/cos(pi/k) (2 for the triangle), which inflates rho*; more vertices cost more LMI blocks "
                      "(notebook: the bound table)."),
            Deviation("step2_p1", "(50)-(55)", "P1 of Step 1 kept in Step 2",
                      "P1 of Step 1" if self.step2_p1 == "step1" else "P1 a Step 2 unknown (gains K of Step 1)",
                      "With K fixed, (43) in Schur form is linear in P1 as well; Step 1's P1 is one feasible point, "
                      "so freeing it can only lower rho* (notebook: the bound table)."),
        ]

    def to_dict(self) -> dict:
        """All fields as plain values."""
        return {f.name: (list(getattr(self, f.name)) if isinstance(getattr(self, f.name), tuple) else getattr(self, f.name))
                for f in fields(self)}
