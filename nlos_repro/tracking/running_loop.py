"""The loop that actually runs: the TDOA output, the observer's premises at the estimate, and a
certificate of (43) for it over a stated domain of positions.

The certificate of :meth:`~nlos_repro.tracking.design.TrackingController.certificate` is for the
T-S closed loop (41): the plant's output is the fuzzy output sum_j alpha_j (C_j X + c_j) and plant
and observer share the memberships (as (39) does). The simulation
(:func:`~nlos_repro.tracking.simulate.simulate_closed_loop`) differs in two ways:

* the plant's output is the TDOA map C(X) of (6), so the observer's innovation
  ``z - z_hat = C(X) - sum_j alpha_j(X_hat) (C_j X_hat + c_j)`` has the linear part
  ``J(X_hat) (X - X_hat)`` with J the Jacobian of C(X) (rows ``(u_1 - u_k)^T / c``, u_k the unit
  vector from receiver k to the robot), not ``sum_j alpha_j C_j``;
* the observer evaluates its premises at the estimate: ``X_hat(t+1) = ... + B_TS(theta_hat) (u +
  f_hat)`` while the robot moves by ``B(theta) (u + f)``. Linearized at e = 0 the difference adds
  ``D = (u_1 + f_1) dB_TS/dtheta`` to the observer error's (pose, heading) column (entries up to the
  step length, 1.4 m) and uses B_TS(theta), not B(theta), in the F -> X coupling.

:func:`running_loop_matrices` assembles (41) with both (the controller side is the exact
linearization of the robot-frame error, as in :func:`~nlos_repro.tracking.design.loop_matrices`).
What the linearization leaves out, and no certificate here covers, are the zeroth-order residuals
``C(X_hat) - sum_j alpha_j (C_j X_hat + c_j)`` (the T-S output's fitting error) and, for the
interpolated heading rules only, ``(B(theta) - B_TS(theta)) (u + f)``: inputs of the observer error
that do not vanish at e = 0 (:func:`output_residual` measures the first).

Certificate over a domain (sector construction)
-----------------------------------------------
With the sector construction every heading- and turn-dependent matrix of the loop is a convex
combination of vertex values (memberships beta over the controller vertices, mu over the heading
vertices), and D = dd_r dB/dtheta is bilinear in (dd_r, cos theta, sin theta). For the output: over a
box of positions that does not contain receiver k, the direction u_k lies on an arc of the unit
circle, inside the triangle of the arc's chord and end tangents; J is linear in (u_1, .., u_4), so J
lies in the convex hull of the 3^4 = 81 matrices at the triangles' vertex combinations
(:func:`output_vertices`). Every matrix of the loop is then multi-affine in (beta, mu, lambda) and
(43) in Schur form is affine in (A, H, F) for a fixed P_bar, so (43) at the 6 x 3 x 81 vertex blocks of
a cell implies (43) everywhere in the cell. The domain is covered by square cells (a cell that fails
is split in four, down to ``min_cell``); a common P_bar needs the condition only at the matrices of
the current step, so passing cells certify their union. :func:`running_loop_certificate` does this
with the design's P_bar and returns, per cell, the smallest rho for which its blocks pass (a block
whose state part A^T P A - P + W is not negative definite fails for every rho) and the domain
``min_k ||p - r_k|| >= d_min`` that the passing cells cover. With ``premises="independent"`` the blocks take
every pair (plant heading vertex, observer heading vertex), which covers the observer's premises at any
estimate (the matrices are multi-affine in the two heading memberships); ``"shared"`` is (39)'s assumption.
A Step 2 designed for this loop is :mod:`nlos_repro.tracking.robust_loop`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from repro_core.linsys import symmetrize

from ..model import output_jacobian, output_map
from .design import TrackingController
from .error_model import coupling_matrix, disturbance_matrix, linear_error_model, vertex_coupling_matrix, \
    vertex_disturbance_matrix
from .observer import controller_memberships, controller_vertices

__all__ = [
    "RunningLoopCertificate",
    "running_loop_matrices",
    "premise_matrix",
    "true_output_matrix",
    "output_residual",
    "output_vertices",
    "running_loop_certificate",
    "running_loop_point_check",
    "running_loop_along_run",
    "nominal_running_loop",
]


def premise_matrix(ctrl: TrackingController, theta_hat, dd):
    """D = dd * dB_TS/dtheta at theta_hat in the observer's pose block (3 x 3, column theta).

    B_TS(theta) = sum_g mu_g(theta) B_g is the observer's input matrix; its derivative is taken by
    central differences of the memberships (exact for the sector construction, where B_TS = B, and
    the slope of the active segment for the interpolated rules).
    """
    ts = ctrl.ts
    groups = _groups(ctrl)
    h = 1e-6
    mu_p, mu_m = ts.heading_memberships(np.array([theta_hat + h, theta_hat - h]))
    dB = np.einsum("g,gij->ij", (mu_p - mu_m) / (2 * h), ts.B_local[groups])
    D = np.zeros((3, 3))
    D[:, 2] = float(dd) * dB[:, 0]
    return D


def true_output_matrix(ctrl: TrackingController, cfg, position):
    """The observer error's output matrix with the TDOA Jacobian of (6) at ``position`` (x, y) in the
    pose columns of the TDOA rows (the sensor-bias columns and the heading row as in C_j)."""
    obs = ctrl.observer
    J = output_jacobian(np.array([position[0], position[1], 0.0]), cfg.receivers_array, cfg.c)[:3, :2]
    if not np.all(np.isfinite(J)):
        raise ValueError(f"position: {tuple(position)} lies on a receiver (the Jacobian is 0/0)")
    C = obs.C[0].copy()
    ps = obs.pose_slice
    C[:3, ps.start : ps.start + 2] = J
    return C


def output_residual(ctrl: TrackingController, cfg, poses):
    """C(X) - sum_j alpha_j(X) (C_j X + c_j) of the TDOA rows (ns), (..., 3): the zeroth-order
    input of the observer error that the linearization leaves out."""
    poses = np.asarray(poses, float)
    return output_map(poses, cfg.receivers_array, cfg.c)[..., :3] - ctrl.ts.output(poses)[..., :3]


def running_loop_matrices(ctrl: TrackingController, cfg, theta, dth_r, dd_r, position, *, theta_hat=None):
    """Closed loop (41) of the loop that runs, linearized at e = 0 (or at an estimated heading).

    Parameters
    ----------
    ctrl : TrackingController
    cfg : SectionV
        Receivers and c of the TDOA output.
    theta : float
        True heading (rad): G(theta), H_v(theta, dth_r).
    dth_r, dd_r : float
        Reference turn and step length (controller premises; dd_r is the robot's step at e = 0).
    position : (2,)
        Position (m) of the output Jacobian.
    theta_hat : float, optional
        The observer's heading (default theta): memberships of A_TS, B_TS, L and D.

    Returns
    -------
    ClosedLoop
        State [e; X_r; e_bar], disturbance [v_bar; r], feedback row F.
    """
    from ..lmi.theorem2 import ClosedLoop

    th_h = float(theta if theta_hat is None else theta_hat)
    obs, design = ctrl.observer, ctrl.design
    n = obs.n_states
    nv = obs.H.shape[1]
    v0 = 5 if obs.smoothing else 0
    beta = controller_memberships(design, dd_r, dth_r)
    Kb = np.einsum("k,kmn->mn", beta, ctrl.K)
    groups = _groups(ctrl)
    mu = ctrl.ts.heading_memberships(np.array([th_h]))[0]
    A_e, B_e = linear_error_model(dd_r, dth_r)
    Gam = np.zeros((3, n))
    Gam[:, obs.pose_slice] = coupling_matrix(theta)
    Sig = np.zeros((2, n))
    if obs.smoothing and design.cancel_actuator_bias:
        Sig[:, :2] = np.eye(2)
    A_o = np.einsum("g,gij->ij", mu, obs.A[groups])
    A_o[obs.pose_slice, obs.pose_slice] += premise_matrix(ctrl, th_h, dd_r)
    L = np.einsum("g,gij->ij", mu, ctrl.L[groups])
    C = true_output_matrix(ctrl, cfg, position)
    return _assemble(ctrl, A_e, B_e, Kb, Gam, Sig, A_o - L @ C, obs.H - L @ obs.N,
                     disturbance_matrix(theta, dth_r), n, nv, v0, ClosedLoop,
                     (float(theta), float(dth_r), float(dd_r), tuple(map(float, position))))


def nominal_running_loop(ctrl: TrackingController, cfg):
    """The design's noise-free run and the loop that runs along it.

    The run starts on the reference (e(0) = 0, X_hat(0) = X(0)) at the reference's start pose,
    without noise or biases, so the loop has the zero initial state (42) assumes; the loop is
    :func:`running_loop_along_run` of that run (true headings and positions, the observer's premises
    at its estimate).

    Returns
    -------
    nominal : the :func:`~nlos_repro.tracking.simulate.simulate_closed_loop` result (one run)
    loop : :class:`~nlos_repro.tracking.gain.LoopTrajectory`
    """
    from .gain import reference_start_pose
    from .observer import reference_plan
    from .simulate import simulate_closed_loop

    plan = reference_plan(cfg, ctrl.design)
    x0 = reference_start_pose(plan)
    nominal = simulate_closed_loop(cfg, ctrl, 1, np.random.default_rng(0), noise=False, with_actuator_bias=False,
                                   with_sensor_bias=False, x0=x0, x0_hat=x0)
    ps = ctrl.observer.pose_slice
    return nominal, running_loop_along_run(ctrl, cfg, nominal.X[0], nominal.X_hat[0][:, ps], plan)


def running_loop_along_run(ctrl: TrackingController, cfg, poses, poses_hat, plan):
    """:class:`~nlos_repro.tracking.gain.LoopTrajectory` of the loop that runs along a run: true headings
    and positions (output Jacobian) of ``poses``, the observer's premises at ``poses_hat``."""
    from .gain import LoopTrajectory, performance_output

    T = plan.dd_r.size
    poses, poses_hat = np.asarray(poses, float), np.asarray(poses_hat, float)
    for name, p in (("poses", poses), ("poses_hat", poses_hat)):
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < T:
            raise ValueError(f"{name}: expected shape (>= {T}, 3), got {p.shape}")
    A, H, Cz = [], [], []
    for t in range(T):
        lp = running_loop_matrices(ctrl, cfg, poses[t, 2], plan.dth_r[t], plan.dd_r[t], poses[t, :2],
                                   theta_hat=poses_hat[t, 2])
        A.append(lp.A)
        H.append(lp.H)
        Cz.append(performance_output(ctrl, lp.F))
    return LoopTrajectory(np.stack(A), np.stack(H), np.stack(Cz), "running")


def output_vertices(cfg, box):
    """Vertices (81, 3, 2) of a polytope containing the TDOA Jacobian J(p) for every p in ``box``.

    Parameters
    ----------
    cfg : SectionV
    box : (x_lo, x_hi, y_lo, y_hi)
        Must not contain a receiver, and every receiver must see it within less than 120 deg.

    Returns
    -------
    numpy.ndarray
        J = [(u_1 - u_2)^T; (u_1 - u_3)^T; (u_1 - u_4)^T] / c at every combination of the vertices of
        the four triangles (chord and end tangents of the arc of directions u_k over the box).
    """
    x0, x1, y0, y1 = (float(b) for b in box)
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    tri = []
    for k, r in enumerate(cfg.receivers_array):
        if x0 <= r[0] <= x1 and y0 <= r[1] <= y1:
            raise ValueError(f"box: contains receiver {k + 1} at {tuple(r)}")
        centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2]) - r
        ref = np.arctan2(centre[1], centre[0])
        d = corners - r
        ang = np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - ref)))
        lo, hi = ang.min(), ang.max()
        # the box lies on one side of the receiver: its directions form the arc [lo, hi] (edges included)
        w = 0.5 * (hi - lo)
        if w >= np.pi / 3:
            raise ValueError(f"box: receiver {k + 1} sees it within {np.degrees(2 * w):.0f} deg (limit 120)")
        mid = ref + 0.5 * (hi + lo)
        tri.append(np.array([[np.cos(ref + lo), np.sin(ref + lo)], [np.cos(ref + hi), np.sin(ref + hi)],
                             [np.cos(mid) / np.cos(w), np.sin(mid) / np.cos(w)]]))
    out = []
    for a in itertools.product(range(3), repeat=4):
        u = [tri[k][a[k]] for k in range(4)]
        out.append(np.stack([u[0] - u[1], u[0] - u[2], u[0] - u[3]]) / cfg.c)
    return np.stack(out)


@dataclass(frozen=True)
class RunningLoopCertificate:
    """Outcome of :func:`running_loop_certificate`.

    Attributes
    ----------
    cells : (m, 4)             boxes (x_lo, x_hi, y_lo, y_hi) that were decided (m)
    rho_required : (m,)        per cell the smallest rho for which its vertex blocks pass (inf: none)
    passed : (m,) bool         rho_required <= rho_cert
    rho_cert : float           the rho of the certificate (design rho times ``rho_factor``)
    d_min : float              every point with min_k ||p - r_k|| >= d_min lies in a passing cell
                               (inf: failing cells reach the point of the room farthest from the receivers)
    n_blocks : int             vertex blocks checked
    worst_failing : dict       the failing cell farthest from the receivers, with its worst block
    excluded_radius : float    cells within this distance of a receiver were not checked
    """

    cells: np.ndarray = field(repr=False)
    rho_required: np.ndarray = field(repr=False)
    passed: np.ndarray = field(repr=False)
    rho_cert: float
    d_min: float
    n_blocks: int
    worst_failing: dict | None
    excluded_radius: float

    @property
    def area_share(self) -> float:
        """Share of the decided cells' area that passes."""
        area = (self.cells[:, 1] - self.cells[:, 0]) * (self.cells[:, 3] - self.cells[:, 2])
        return float(area[self.passed].sum() / area.sum()) if area.size else 0.0

    @property
    def rho_domain(self) -> float:
        """The smallest rho that certifies the passing cells (max of their rho_required)."""
        return float(self.rho_required[self.passed].max()) if self.passed.any() else float("nan")

    def as_dict(self) -> dict:
        """Plain dict for results files."""
        return {"rho_cert": self.rho_cert, "rho_domain": None if not np.isfinite(self.rho_domain) else self.rho_domain,
                "d_min": None if not np.isfinite(self.d_min) else self.d_min, "area_share": self.area_share,
                "n_cells": int(self.cells.shape[0]), "n_passing": int(self.passed.sum()), "n_blocks": self.n_blocks,
                "excluded_radius": self.excluded_radius, "worst_failing": self.worst_failing,
                "cells": self.cells, "rho_required": np.where(np.isfinite(self.rho_required), self.rho_required, -1.0)}


def running_loop_certificate(ctrl: TrackingController, cfg, *, cell=25.0, min_cell=3.125, rho_factor=1.0,
                             excluded_radius=2.0, premises="shared") -> RunningLoopCertificate:
    """(43) with the design's P_bar for the loop that runs, by vertex blocks over cells of the room.

    Parameters
    ----------
    ctrl : TrackingController
        Sector construction (``design.construction == "sector"``).
    cfg : SectionV
    cell : float
        Side (m) of the initial cells; the room must be a whole number of them.
    min_cell : float
        Cells that fail are split in four down to this side.
    rho_factor : float
        rho of the certificate = ``rho_factor * ctrl.rho``.
    excluded_radius : float
        Cells whose centre is within this distance of a receiver are not checked (J is 0/0 there).
    premises : {"shared", "independent"}
        "shared": the observer's heading vertex is the plant's (the estimate's premises equal the true
        ones, as (39) assumes); "independent": every pair (plant heading vertex, observer heading vertex),
        which covers the observer's premises at any estimate exactly (3 times the blocks).

    Returns
    -------
    RunningLoopCertificate
    """
    if premises not in ("shared", "independent"):
        raise ValueError(f"premises: must be 'shared' or 'independent', got {premises!r}")
    if ctrl.design.construction != "sector":
        raise ValueError("ctrl: the vertex certificate needs the sector construction (design.construction='sector')")
    if not (np.isfinite(rho_factor) and rho_factor >= 1):
        raise ValueError(f"rho_factor: must be >= 1, got {rho_factor!r}")
    if not (0 < min_cell <= cell):
        raise ValueError(f"min_cell: must lie in (0, cell], got {min_cell!r}")
    room = np.asarray(cfg.room, float)
    nx, ny = (room[1] - room[0]) / cell, (room[3] - room[2]) / cell
    if abs(nx - round(nx)) > 1e-9 or abs(ny - round(ny)) > 1e-9:
        raise ValueError(f"cell: the room {tuple(room)} is not a whole number of {cell:g} m cells")
    base = _vertex_base(ctrl, premises)
    rho_cert = float(rho_factor * ctrl.rho)
    rec = cfg.receivers_array
    todo = [(room[0] + i * cell, room[0] + (i + 1) * cell, room[2] + j * cell, room[2] + (j + 1) * cell)
            for i in range(int(round(nx))) for j in range(int(round(ny)))]
    done, req, info = [], [], []
    n_blocks = 0
    while todo:
        box = todo.pop()
        side = box[1] - box[0]
        centre = np.array([(box[0] + box[1]) / 2, (box[2] + box[3]) / 2])
        if np.min(np.linalg.norm(rec - centre, axis=1)) < excluded_radius:
            continue
        try:
            Jv = output_vertices(cfg, box)
        except ValueError:
            Jv = None
        if Jv is None:
            r, worst = np.inf, {"reason": "a receiver sees the cell too wide or lies in it"}
        else:
            r, worst, nb = _cell_rho(ctrl, base, Jv)
            n_blocks += nb
        if r > rho_cert and side / 2 >= min_cell - 1e-9:
            h = side / 2
            todo += [(box[0], box[0] + h, box[2], box[2] + h), (box[0] + h, box[1], box[2], box[2] + h),
                     (box[0], box[0] + h, box[2] + h, box[3]), (box[0] + h, box[1], box[2] + h, box[3])]
            continue
        done.append(box)
        req.append(r)
        info.append(worst)
    cells = np.array(done)
    req = np.array(req)
    passed = req <= rho_cert
    d_min, worst_failing = excluded_radius + min_cell * np.sqrt(0.5), None
    for b, ok, w in zip(cells, passed, info):
        if ok:
            continue
        reach = _reach(b, rec)
        if reach >= d_min:
            d_min = reach
            worst_failing = {"cell": [float(v) for v in b], "max_distance_to_nearest_receiver": reach, **w}
    # the largest distance to the nearest receiver in the room: beyond it the domain is empty
    d_room = max(_reach(b, rec) for b in cells) if cells.size else 0.0
    return RunningLoopCertificate(cells, req, passed, rho_cert, d_min if d_min < d_room else float("inf"), n_blocks,
                                  worst_failing, float(excluded_radius))


def running_loop_point_check(ctrl: TrackingController, cfg, rho, rng, n_points, *, d_min, speed_range=None,
                             turn_range=None):
    """(43) with P_bar and ``rho`` at random points of the domain for :func:`running_loop_matrices`.

    Draws headings uniform on the circle, estimated headings within 0.1 rad of them, reference speeds and
    turns uniform in the design's range, positions uniform in the room with min_k ||p - r_k|| >= d_min.

    Returns
    -------
    dict
        ``n_points``, ``n_failed``, ``worst_rel`` (lambda_max / max(1, ||block||)), ``rtol``, and the
        failing points (position, distance to the nearest receiver, heading, speed, turn).
    """
    from ..lmi.theorem2 import theorem2_block

    design = ctrl.design
    lo_s, hi_s = (min(design.speed_points), max(design.speed_points)) if speed_range is None else speed_range
    w = design.turn_range if turn_range is None else turn_range
    room = np.asarray(cfg.room, float)
    rec = cfg.receivers_array
    rel, bad = [], []
    while len(rel) < n_points:
        p = np.array([rng.uniform(room[0], room[1]), rng.uniform(room[2], room[3])])
        dist = float(np.min(np.linalg.norm(rec - p, axis=1)))
        if dist < d_min:
            continue
        th = rng.uniform(-np.pi, np.pi)
        th_h = th + rng.uniform(-0.1, 0.1)
        dd, dth = rng.uniform(lo_s, hi_s), rng.uniform(-w, w)
        lp = running_loop_matrices(ctrl, cfg, th, dth, dd, p, theta_hat=th_h)
        ev = np.linalg.eigvalsh(theorem2_block(lp.A, lp.H, ctrl.P_bar, ctrl.Q_bar, lp.F, ctrl.R, rho))
        r = float(ev[-1] / max(1.0, np.abs(ev).max()))
        rel.append(r)
        if r > design.verify_rtol:
            bad.append({"x": float(p[0]), "y": float(p[1]), "distance": dist, "theta": th, "speed": dd, "turn": dth,
                        "rel": r})
    rel = np.asarray(rel)
    return {"n_points": int(rel.size), "n_failed": len(bad), "worst_rel": float(rel.max()), "rtol": design.verify_rtol,
            "d_min": float(d_min), "rho": float(rho), "failing": bad}


# ----------------------------------------------------------------------------- private


def _reach(box, rec):
    """An upper bound on max over the box of min_k ||p - r_k||: min_k of the farthest corner."""
    corners = np.array([[box[0], box[2]], [box[0], box[3]], [box[1], box[2]], [box[1], box[3]]])
    return float(np.min(np.max(np.linalg.norm(corners[:, None, :] - rec[None], axis=2), axis=0)))


def _groups(ctrl):
    obs = ctrl.observer
    return [int(np.flatnonzero(obs.gain_group == g)[0]) for g in range(obs.n_groups)]


def _assemble(ctrl, A_e, B_e, Kb, Gam, Sig, A_oL, H_oL, Hv, n, nv, v0, ClosedLoop, label):
    A = np.zeros((6 + n, 6 + n))
    A[:3, :3] = A_e + B_e @ Kb
    A[:3, 6:] = B_e @ (Kb @ Gam + Sig)
    A[3:6, 3:6] = ctrl.A_r
    A[6:, 6:] = A_oL
    H = np.zeros((6 + n, nv + 3))
    H[:3, v0 : v0 + 3] = Hv
    H[3:6, nv:] = ctrl.B_r
    H[6:, :nv] = H_oL
    F = np.zeros((2, 6 + n))
    F[:, :3] = Kb
    F[:, 6:] = Kb @ Gam
    return ClosedLoop(A, H, F, label)


def _vertex_base(ctrl, premises="shared"):
    """Per (controller vertex k, heading vertex g[, observer heading vertex h]): A, H, F of the loop with the TDOA-position
    part of the output left out, and L_h E (the gain on the TDOA rows), for :func:`_cell_rho`. With ``premises="shared"``
    h = g (labels (k, g)); with ``"independent"`` every h (labels (k, g, h))."""
    from ..lmi.theorem2 import ClosedLoop

    obs, design = ctrl.observer, ctrl.design
    n = obs.n_states
    nv = obs.H.shape[1]
    v0 = 5 if obs.smoothing else 0
    groups = _groups(ctrl)
    hv = ctrl.ts.heading_cos_sin
    cv = controller_vertices(design)
    Sig = np.zeros((2, n))
    if obs.smoothing and design.cancel_actuator_bias:
        Sig[:, :2] = np.eye(2)
    C0 = obs.C[0].copy()
    ps = obs.pose_slice
    C0[:3, ps.start : ps.start + 2] = 0.0
    A, H, F, LE, labels = [], [], [], [], []
    for k in range(cv.shape[0]):
        for g in range(len(groups)):
            Gam = np.zeros((3, n))
            Gam[:, ps] = vertex_coupling_matrix(*hv[g])
            for h in ([g] if premises == "shared" else range(len(groups))):
                gi = groups[h]
                Lg = ctrl.L[gi]
                A_o = obs.A[gi].copy()
                # D = dd_r dB/dtheta at the observer's vertex: bilinear in (dd_r, cos, sin), so the vertex values combine
                A_o[ps.start : ps.start + 2, ps.start + 2] += cv[k, 0] * np.array([-hv[h][1], hv[h][0]])
                lp = _assemble(ctrl, ctrl.A_e[k], ctrl.B_e[k], ctrl.K[k], Gam, Sig, A_o - Lg @ C0,
                               obs.H - Lg @ obs.N, vertex_disturbance_matrix(*hv[g], *cv[k, 1:]), n, nv, v0,
                               ClosedLoop, (k, g) if premises == "shared" else (k, g, h))
                A.append(lp.A)
                H.append(lp.H)
                F.append(lp.F)
                LE.append(Lg[:, :3])
                labels.append(lp.label)
    return {"A": np.stack(A), "H": np.stack(H), "F": np.stack(F), "LE": np.stack(LE), "ps": ps, "labels": labels}


def _cell_rho(ctrl, base, Jv):
    """Smallest rho for which (43) holds at every vertex block of a cell (inf if the state part fails)."""
    P, Q, R = ctrl.P_bar, ctrl.Q_bar, ctrl.R
    ps = base["ps"]
    A0, H, F, LE = base["A"], base["H"], base["F"], base["LE"]
    nb, N = A0.shape[0], A0.shape[1]
    V = Jv.shape[0]
    corr = np.matmul(LE[:, None], Jv[None])                        # (nb, V, n_obs, 2): L_g E J_v
    A = np.broadcast_to(A0[:, None], (nb, V, N, N)).copy()
    c0 = 6 + ps.start
    A[:, :, 6:, c0 : c0 + 2] -= corr
    A = A.reshape(-1, N, N)
    W = Q + np.matmul(np.swapaxes(F, 1, 2), np.matmul(R, F))       # (nb, N, N)
    PH = np.matmul(P, H)
    M11 = np.matmul(np.swapaxes(A, 1, 2), np.matmul(P, A)) - P + np.repeat(W, V, axis=0)
    M11 = symmetrize(M11)
    M12 = np.matmul(np.swapaxes(A, 1, 2), np.repeat(PH, V, axis=0))
    M22 = np.repeat(np.matmul(np.swapaxes(H, 1, 2), PH), V, axis=0)
    ev11 = np.linalg.eigvalsh(M11)
    scale = np.maximum(1.0, np.abs(ev11).max(axis=1))
    n_blocks = A.shape[0]
    if np.any(ev11[:, -1] >= -ctrl.design.verify_rtol * scale):
        i = int(np.argmax(ev11[:, -1] / scale))
        return np.inf, {"reason": "state part A^T P A - P + W of (43) not negative definite (no rho helps)",
                        "lambda_max_state": float(ev11[i, -1]), "vertex": list(base["labels"][i // V]),
                        "output_vertex": int(i % V)}, n_blocks
    S = M22 - np.matmul(np.swapaxes(M12, 1, 2), np.linalg.solve(M11, M12))
    rho = np.linalg.eigvalsh(symmetrize(S))[:, -1]
    i = int(np.argmax(rho))
    return float(rho[i]), {"rho_required": float(rho[i]), "vertex": list(base["labels"][i // V]),
                           "output_vertex": int(i % V)}, n_blocks
