"""The observer's fuzzy system (26)/(32), the reference model (33) and the controller rules.

:func:`observer_system` gives the system the fuzzy observer (32) runs on -- the augmented
system (26) with both smoothing models (8), (25), or the pose-only model of the Fig. 7
comparison -- with the observer gains shared per heading rule. :func:`reference_plan`
runs the reference model (33) (A_r = a_r I, B_r = I - A_r, (57)) on r(t) of (35), (58) and
derives the chord step length and turn that are the premises of the controller rules
(:func:`controller_memberships`, :func:`controller_rules`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..augmented import TrackingSystem, tracking_system
from ..config import SectionV
from ..fuzzy import TSModel, build_ts_model, polygon_weights, triangular_memberships
from ..scenario import reference_trajectory
from .error_model import vertex_error_model
from .settings import TrackingDesign

__all__ = [
    "ObserverSystem",
    "ReferencePlan",
    "observer_system",
    "reference_plan",
    "controller_memberships",
    "controller_rules",
    "controller_vertices",
]


@dataclass(frozen=True)
class ObserverSystem:
    """The fuzzy system the observer (32) runs on: (26), or the pose-only model for Fig. 7.

    Attributes
    ----------
    A, B, C : numpy.ndarray, shapes (J, n, n), (J, n, 2), (J, 4, n)
    c_offset : numpy.ndarray, shape (J, 4)
    H, N : numpy.ndarray, shapes (n, nv), (4, nv)
    smoothing : bool
        True for (26) (X_bar = [F; S; X]), False for X only.
    n_f, n_s : int
        Sizes of F and S in the state (0 without smoothing).
    gain_group : numpy.ndarray, shape (J,)
        Heading index of each rule (observer gains are shared within a group).
    d, d_f : int
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    c_offset: np.ndarray
    H: np.ndarray
    N: np.ndarray
    smoothing: bool
    n_f: int
    n_s: int
    gain_group: np.ndarray
    d: int
    d_f: int

    @property
    def n_states(self) -> int:
        """Dimension n of the observer state."""
        return self.A.shape[1]

    @property
    def pose_slice(self) -> slice:
        """Entries of the pose X in the observer state (the last three)."""
        return slice(self.n_states - 3, self.n_states)

    @property
    def n_groups(self) -> int:
        """Number of observer gain groups (heading rules)."""
        return int(self.gain_group.max()) + 1


def observer_system(cfg: SectionV, ts: TSModel | None = None, *, smoothing=True) -> ObserverSystem:
    """Build the observer's fuzzy model: (26) with ``smoothing``, else X(t+1) = X + B_i u, Z = C_i X + c_i."""
    ts = build_ts_model(cfg) if ts is None else ts
    group = ts.rules[:, 2].astype(int)
    if smoothing:
        sysm: TrackingSystem = tracking_system(cfg, ts)
        return ObserverSystem(sysm.A_bar, sysm.B_bar, sysm.C_bar, sysm.c_offset, sysm.H_bar, sysm.N_bar, True,
                              2 * (cfg.d_f + 1), 3 * (cfg.d + 1), group, cfg.d, cfg.d_f)
    J = ts.n_rules
    A = np.broadcast_to(np.eye(3), (J, 3, 3)).copy()
    H = np.hstack([np.eye(3), np.zeros((3, 4))])
    N = np.hstack([np.zeros((4, 3)), np.eye(4)])
    return ObserverSystem(A, ts.B_local.copy(), ts.C_local.copy(), ts.c_offset.copy(), H, N, False, 0, 0, group,
                          cfg.d, cfg.d_f)


@dataclass(frozen=True)
class ReferencePlan:
    """The reference model (33) run on r(t), and the chord quantities of the tracking law.

    Attributes
    ----------
    r : (T+1, 3)       r(0..T) of (35)
    X_r : (T+2, 3)     X_r(0..T+1) of (33), X_r(0) = r(0)
    theta_c : (T+1,)   heading of the chord X_r(t) -> X_r(t+1), unwrapped
    dd_r, dth_r : (T,) step length and turn of the reference at t = 0..T-1
    beta : (T, K)      controller-rule memberships
    """

    r: np.ndarray
    X_r: np.ndarray
    theta_c: np.ndarray
    dd_r: np.ndarray
    dth_r: np.ndarray
    beta: np.ndarray


def reference_plan(cfg: SectionV, design: TrackingDesign) -> ReferencePlan:
    """Run the reference model (33) with A_r = a_r I, B_r = I - A_r on the configured r(t)."""
    T = cfg.horizon
    r = reference_trajectory(cfg, cfg.dt * np.arange(T + 2))
    Xr = np.empty((T + 2, 3))
    Xr[0] = r[0]
    a = design.a_r
    for t in range(T + 1):
        Xr[t + 1] = a * Xr[t] + (1 - a) * r[t]
    chord = np.diff(Xr[:, :2], axis=0)  # (T+1, 2)
    theta_c = np.unwrap(np.arctan2(chord[:, 1], chord[:, 0]))
    dd = np.hypot(chord[:, 0], chord[:, 1])[:T]
    dth = np.diff(theta_c)[:T]
    beta = controller_memberships(design, dd, dth)
    return ReferencePlan(r[: T + 1], Xr, theta_c, dd, dth, beta)


def controller_vertices(design: TrackingDesign) -> np.ndarray:
    """(K, 3): the (dd_r, cos dth_r, sin dth_r) each controller rule stands for.

    "interpolation": the grid ``speed_points`` x ``turn_points`` (points on the unit circle);
    "sector": the two extreme speeds x the triangle (cos w, -sin w), (cos w, sin w),
    (1 / cos w, 0) with w = ``turn_range``, which contains the arc |dth_r| <= w (its sides are
    the chord and the tangents at the ends).
    """
    if design.construction == "sector":
        w = design.turn_range
        tri = [(math.cos(w), -math.sin(w)), (math.cos(w), math.sin(w)), (1.0 / math.cos(w), 0.0)]
        return np.array([(s, c, sn) for s in (min(design.speed_points), max(design.speed_points)) for c, sn in tri])
    return np.array([(s, math.cos(w), math.sin(w)) for s in design.speed_points for w in design.turn_points])


def controller_memberships(design: TrackingDesign, dd_r, dth_r):
    """Memberships of the controller rules at (dd_r, dth_r), shape (..., K).

    "interpolation": product of triangular memberships over (dd_r, dth_r) (shoulders beyond
    the points). "sector": linear in dd_r between the two speeds times the barycentric
    coordinates of (cos dth_r, sin dth_r) in the turn triangle (:func:`controller_vertices`),
    exact inside the range, shoulders outside it (e.g. the zero-length first chord of the
    reference model).
    """
    dd_r = np.asarray(dd_r, float)
    dth_r = np.asarray(dth_r, float)
    if design.construction == "sector":
        ms = triangular_memberships(dd_r, np.array([min(design.speed_points), max(design.speed_points)]))
        tri = controller_vertices(design)[:3, 1:]
        mt = polygon_weights(np.stack([np.cos(dth_r), np.sin(dth_r)], axis=-1), tri, outside="shoulder")
    else:
        ms = triangular_memberships(dd_r, np.asarray(design.speed_points))
        mt = triangular_memberships(dth_r, np.asarray(design.turn_points))
    return (ms[..., :, None] * mt[..., None, :]).reshape(*np.shape(dd_r), -1)


def controller_rules(design: TrackingDesign):
    """Operating points (K, 2) = (dd_r, turn angle of the vertex) and local error models
    A_k (K, 3, 3), B_k (K, 3, 2) at the vertices of :func:`controller_vertices`."""
    V = controller_vertices(design)
    pts = np.column_stack([V[:, 0], np.arctan2(V[:, 2], V[:, 1])])
    AB = [vertex_error_model(*v) for v in V]
    return pts, np.stack([a for a, _ in AB]), np.stack([b for _, b in AB])
