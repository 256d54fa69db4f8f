"""A redesign whose certificate covers the loop that runs: robust Step 2 over a domain of positions.

The loop that runs (:mod:`nlos_repro.tracking.running_loop`) differs from the T-S loop (41) in two ways:
its output matrix is the TDOA Jacobian J(p) of (6), and the observer evaluates its premises (A_TS, B_TS,
L, the premise term D = dd_r dB/dtheta) at the estimated heading theta_hat, the plant at theta. This
module redesigns Step 2 (P2, P3, the observer gains L_h = P3^{-1} M_h and rho, with Step 1's P1 and K
fixed) so that (43) holds for that loop on the domain

    D(d_min) = {p in the room : min_k ||p - r_k|| >= d_min}.

Premise mismatch (covered exactly)
    With the sector construction every matrix of the loop is multi-affine in the controller
    memberships beta (speed, turn), the plant's heading memberships mu(theta), the observer's heading
    memberships mu(theta_hat) and the output's memberships: A13 = B_e (K G(theta) + Sigma), H_v(theta,
    dth_r), F3 = K G(theta) use theta; A_o + D(theta_hat, dd_r), L(theta_hat), H_o - L N use theta_hat.
    Taking every pair (plant heading vertex g, observer heading vertex h) makes the product weights
    reproduce the loop exactly for *any* theta_hat, theta; (43) is matrix-convex in (A, H, F) for fixed
    P_bar, so the vertex blocks cover every convex combination. ``premises="shared"`` (g = h) is (39)'s
    assumption, for comparison.

Output (norm-bounded)
    C_true(p) = sum_j alpha_j(p) C_j + E Delta F_s with E the TDOA rows, F_s the position columns and
    Delta = J(p) - sum_j alpha_j(p) J_j (alpha the T-S output memberships), ||Delta||_2 <= delta(d_min)
    on D(d_min) (:func:`output_deviation_bound`: the largest ||Delta|| on a grid plus a Lipschitz margin).
    For fixed Delta the blocks at the C_j cover sum_j alpha_j C_j by convexity; the S-procedure with one
    scalar eps per block (Petersen's lemma) covers every ||Delta|| <= delta::

        [[Pi + eps delta^2 V^T V, U], [U^T, -eps I]] <= -margin I,   U = [0; 0; 0; -M_h E],  V = [0, F_s, 0, 0]

    where Pi is (43) in Schur form on [e; e_bar] (the reference block with P2 is decoupled, as in
    :func:`~nlos_repro.lmi.theorem2.design_step2` ``method="exact"``). Linear in P3, M_h, rho, eps.

:func:`robust_loop_blocks` writes these blocks once with an :class:`~nlos_repro.lmi.problems.Algebra`:
the solver calls it with cvxpy unknowns, the check with the numpy values of the solution and takes
eigenvalues (:func:`verify_robust_loop`); an unverified point raises
:class:`~nlos_repro.lmi.verify.LMIVerificationError`. :func:`design_robust_loop` solves one domain and
:func:`robust_loop_sweep` a list of d_min. What the linearization leaves out (the T-S output's fitting
residual and the second-order terms of e_bar) is not covered, as in :mod:`~nlos_repro.tracking.running_loop`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from repro_core.linsys import VerificationReport, block_report, symmetrize

from ..lmi.problems import CVXPY, NUMPY, Algebra
from ..lmi.solvers import solve_sdp
from ..lmi.verify import LMIVerificationError
from .design import TrackingController
from .error_model import vertex_coupling_matrix, vertex_disturbance_matrix
from .observer import controller_vertices

__all__ = [
    "RobustCombination",
    "RobustLoopDesign",
    "output_deviation_bound",
    "robust_combinations",
    "robust_loop_blocks",
    "design_robust_loop",
    "verify_robust_loop",
    "robust_loop_sweep",
    "evaluate_redesign",
    "unobservable_radius",
]


@dataclass(frozen=True)
class RobustCombination:
    """One vertex combination (controller vertex k, plant heading g, observer heading h, output rule j).

    Attributes
    ----------
    A11 : (n1, n1)    A_k + B_k K
    A13 : (n1, no)    B_k (K G_g + Sigma): the observer error's coupling into e
    H1 : (n1, nv)     H_v(g, k) in the e rows
    F1, F3 : (m, n1), (m, no)   u_fb = F1 e + F3 e_bar (F3 = K G_g)
    A_o : (no, no)    observer matrix at heading vertex h with D = dd_k dB/dtheta
    C : (nz, no)      output rule C_j
    H_o, N : (no, nv), (nz, nv)
    h : int           observer gain group (heading vertex h)
    label : tuple     (k, g, h, j)
    """

    A11: np.ndarray
    A13: np.ndarray
    H1: np.ndarray
    F1: np.ndarray
    F3: np.ndarray
    A_o: np.ndarray
    C: np.ndarray
    H_o: np.ndarray
    N: np.ndarray
    h: int
    label: tuple


@dataclass(frozen=True)
class RobustLoopDesign:
    """Outcome of :func:`design_robust_loop` for one domain D(d_min).

    Attributes
    ----------
    d_min : float               distance to every receiver (m) of the domain
    delta : float               bound on ||J(p) - sum_j alpha_j J_j||_2 on the domain (ns/m)
    premises : str              "independent" (theta_hat free) or "shared" (theta_hat = theta)
    feasible : bool             the solver returned a point and it passed the eigenvalue check
    status : str                solver status (or the reason of the failure)
    rho : float                 rho of the redesign (nan if infeasible)
    controller : TrackingController or None   the sector design with the redesigned L, P2, P3, rho
    verification : VerificationReport or None  eigenvalues of the assembled blocks at the solution
    n_blocks : int
    cpu_time : float            CPU seconds of this process and of its finished children (SDPA's subprocess)
    wall_time : float
    eps : numpy.ndarray         the S-procedure scalars (empty if infeasible)
    deviation : dict            :func:`output_deviation_bound`
    """

    d_min: float
    delta: float
    premises: str
    feasible: bool
    status: str
    rho: float
    controller: TrackingController | None = field(repr=False)
    verification: VerificationReport | None = field(repr=False)
    n_blocks: int
    cpu_time: float
    wall_time: float
    eps: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    deviation: dict = field(repr=False, default_factory=dict)

    def as_dict(self) -> dict:
        """Plain dict for results files."""
        return {"d_min": self.d_min, "delta": self.delta, "premises": self.premises, "feasible": self.feasible,
                "status": self.status, "rho": self.rho if np.isfinite(self.rho) else None, "n_blocks": self.n_blocks,
                "cpu_time_s": self.cpu_time,
                "verification": None if self.verification is None else self.verification.as_dict(),
                "delta_grid": self.deviation.get("delta_grid"), "lipschitz_margin": self.deviation.get("margin")}


def output_deviation_bound(ctrl: TrackingController, cfg, d_min, *, spacing=0.5) -> dict:
    """Bound delta on ||J(p) - sum_j alpha_j(p) J_j||_2 over D(d_min) (ns/m).

    J(p) is the TDOA Jacobian of (6) (position columns), J_j the position columns of the T-S output
    rules and alpha_j the output memberships. The largest norm on a grid of ``spacing`` (every grid point
    within ``spacing / sqrt(2)`` of the domain) plus a Lipschitz margin ``(L_J + L_ts) spacing / sqrt(2)``,
    with L_J = 2 sqrt(3) / (c (d_min - spacing / sqrt(2))) (||du_k/dp|| = 1 / ||p - r_k||) and L_ts the
    largest difference quotient of sum_j alpha_j J_j along the grid's axes (summed over x and y).

    Returns
    -------
    dict
        ``delta`` (the bound), ``delta_grid``, ``margin``, ``worst_point`` (x, y), ``n_grid``.
    """
    d_min = float(d_min)
    if not (np.isfinite(d_min) and d_min > spacing):
        raise ValueError(f"d_min: must be finite and larger than spacing = {spacing:g} m, got {d_min!r}")
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing: must be positive, got {spacing!r}")
    room = np.asarray(cfg.room, float)
    rec = cfg.receivers_array
    xs = np.arange(room[0], room[1] + 0.5 * spacing, spacing)
    ys = np.arange(room[2], room[3] + 0.5 * spacing, spacing)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.stack([X, Y], axis=-1)
    dist = np.min(np.linalg.norm(P[..., None, :] - rec, axis=-1), axis=-1)
    keep = dist >= d_min - spacing / np.sqrt(2)
    if not keep.any():
        raise ValueError(f"d_min: no point of the room is {d_min:g} m from every receiver")
    Jts = _ts_jacobian_grid(ctrl, P)
    dev = np.full(keep.shape, -np.inf)
    dev[keep] = np.linalg.norm(_jacobian_grid(cfg, P[keep]) - Jts[keep], 2, axis=(-2, -1))
    i = np.unravel_index(int(np.argmax(dev)), dev.shape)
    L_J = 2 * np.sqrt(3) / (cfg.c * (d_min - spacing / np.sqrt(2)))
    dx = np.linalg.norm(np.diff(Jts, axis=0), 2, axis=(-2, -1)).max() / spacing
    dy = np.linalg.norm(np.diff(Jts, axis=1), 2, axis=(-2, -1)).max() / spacing
    margin = (L_J + dx + dy) * spacing / np.sqrt(2)
    return {"delta": float(dev[i] + margin), "delta_grid": float(dev[i]), "margin": float(margin),
            "worst_point": (float(P[i][0]), float(P[i][1])), "n_grid": int(keep.sum()), "spacing": float(spacing)}


def robust_combinations(ctrl: TrackingController, *, premises="independent") -> list[RobustCombination]:
    """The vertex combinations (k, g, h, j) of the loop that runs (sector construction).

    ``premises="independent"``: every plant heading vertex g with every observer heading vertex h (the
    observer's premises at any estimate); ``"shared"``: h = g only. j runs over the distinct output rules.
    """
    if premises not in ("independent", "shared"):
        raise ValueError(f"premises: must be 'independent' or 'shared', got {premises!r}")
    if ctrl.design.construction != "sector":
        raise ValueError("ctrl: the robust redesign needs the sector construction (design.construction='sector')")
    obs, design = ctrl.observer, ctrl.design
    n, nv = obs.n_states, obs.H.shape[1]
    v0 = 5 if obs.smoothing else 0
    ps = obs.pose_slice
    groups = [int(np.flatnonzero(obs.gain_group == g)[0]) for g in range(obs.n_groups)]
    hv = ctrl.ts.heading_cos_sin
    cv = controller_vertices(design)
    Sig = np.zeros((2, n))
    if obs.smoothing and design.cancel_actuator_bias:
        Sig[:, :2] = np.eye(2)
    C_rules = _distinct_outputs(obs.C)
    out = []
    for k in range(cv.shape[0]):
        Kk = ctrl.K[k]
        for g in range(len(groups)):
            Gam = np.zeros((3, n))
            Gam[:, ps] = vertex_coupling_matrix(*hv[g])
            H1 = np.zeros((3, nv))
            H1[:, v0 : v0 + 3] = vertex_disturbance_matrix(*hv[g], *cv[k, 1:])
            A11 = ctrl.A_e[k] + ctrl.B_e[k] @ Kk
            A13 = ctrl.B_e[k] @ (Kk @ Gam + Sig)
            for h in (range(len(groups)) if premises == "independent" else [g]):
                A_o = obs.A[groups[h]].copy()
                # D = dd_r dB/dtheta at the observer's heading vertex (bilinear in (dd_r, cos, sin): exact)
                A_o[ps.start : ps.start + 2, ps.start + 2] += cv[k, 0] * np.array([-hv[h][1], hv[h][0]])
                for j, C in C_rules:
                    out.append(RobustCombination(A11, A13, H1, Kk, Kk @ Gam, A_o, C, obs.H, obs.N, h, (k, g, h, j)))
    return out


def robust_loop_blocks(combos, P1, Q1, Q2, R, P3, M, rho, eps, delta, E, Fs, *, alg: Algebra = CVXPY) -> list:
    """The blocks of the robust Step 2, one per combination (module docstring), each required <= -margin I.

    Parameters
    ----------
    combos : sequence of RobustCombination
    P1, Q1, Q2, R : arrays (P1 and the gains fixed by Step 1)
    P3 : unknown (no, no); M : unknowns (no, nz) indexable by the gain group h; rho : unknown scalar
    eps : unknowns indexable by the combination's position (one S-procedure scalar per block)
    delta : float      bound on ||Delta||_2
    E : (nz, q)        rows of the output that Delta enters (the TDOA rows)
    Fs : (p, no)       columns of the observer error that Delta multiplies (the position)
    alg : Algebra      cvxpy unknowns (the solver) or numpy values (the check)

    Returns
    -------
    list of (label, block)
    """
    n1 = np.shape(P1)[0]
    no = np.shape(Fs)[1]
    nv = np.shape(combos[0].H_o)[1]
    q = np.shape(E)[1]
    Z = np.zeros
    FsF = Fs.T @ Fs
    out = []
    for b, c in enumerate(combos):
        F = np.hstack([c.F1, c.F3])
        top = np.block([[-P1 + Q1, Z((n1, no))], [Z((no, n1)), Q2]]) + F.T @ R @ F
        top = 0.5 * (top + top.T)
        X = P3 @ c.A_o - M[c.h] @ c.C
        Yh = P3 @ c.H_o - M[c.h] @ c.N
        U3 = -(M[c.h] @ E)
        blk = alg.bmat([
            [top[:n1, :n1], top[:n1, n1:], Z((n1, nv)), alg.T(P1 @ c.A11), Z((n1, no)), Z((n1, q))],
            [top[n1:, :n1], top[n1:, n1:] - P3 + (eps[b] * delta ** 2) * FsF, Z((no, nv)), alg.T(P1 @ c.A13), alg.T(X),
             Z((no, q))],
            [Z((nv, n1)), Z((nv, no)), -rho * np.eye(nv), alg.T(P1 @ c.H1), alg.T(Yh), Z((nv, q))],
            [P1 @ c.A11, P1 @ c.A13, P1 @ c.H1, -P1, Z((n1, no)), Z((n1, q))],
            [Z((no, n1)), X, Yh, Z((no, n1)), -P3, U3],
            [Z((q, n1)), Z((q, no)), Z((q, nv)), Z((q, n1)), alg.T(U3), -eps[b] * np.eye(q)],
        ])
        out.append((c.label, 0.5 * (blk + alg.T(blk))))
    return out


def design_robust_loop(ctrl: TrackingController, cfg, d_min, *, premises="independent", solver="SDPA",
                       margin=1e-6, p3_floor=1e-9, p2_floor=1.0, spacing=0.5, p2_weight=1e-3,
                       precheck=True) -> RobustLoopDesign:
    """Robust Step 2 for the loop that runs on D(d_min) (P1, K of ``ctrl`` fixed).

    Parameters
    ----------
    ctrl : TrackingController
        A sector-construction design (its Step 1 is kept; its Step 2 is replaced).
    cfg : SectionV
    d_min : float
        The domain's distance to every receiver (m).
    premises : {"independent", "shared"}
    solver : str
    margin : float
        Every block <= -margin I.
    p2_floor : float
        P2 >= p2_floor I. The reference block is decoupled, so any feasible P2 serves (with P2 = I it asks
        only rho >= 0.54 for a_r = 0.3); a P2 near zero would leave the state part of (43) on X_r at
        -(1 - a_r^2) lambda(P2), inside the strictness tolerance of the checks.
    spacing : float
        Grid of :func:`output_deviation_bound` (m).
    precheck : bool
        Report a domain with delta >= :func:`unobservable_radius` infeasible without calling the solver.

    Returns
    -------
    RobustLoopDesign
        ``feasible=False`` with the solver's status when no verified point exists.

    Raises
    ------
    LMIVerificationError
        If the solver returns a point that fails the eigenvalue check of the assembled blocks.
    """
    t_cpu, t_wall, t_child = time.process_time(), time.perf_counter(), _child_cpu()
    dev = output_deviation_bound(ctrl, cfg, d_min, spacing=spacing)
    delta = dev["delta"]
    combos = robust_combinations(ctrl, premises=premises)
    radius = unobservable_radius(ctrl)
    if precheck and delta >= radius:
        cpu = time.process_time() - t_cpu + _child_cpu() - t_child
        return RobustLoopDesign(float(d_min), delta, premises, False,
                                f"infeasible without a solver: delta = {delta:.3g} >= min_j sigma_min(J_j) = {radius:.3g}, so "
                                "the ball holds an output with an unobservable position direction (eigenvalue 1 of the "
                                "observer error for every L; the state part fails for every P, rho)",
                                float("nan"), None, None, len(combos), cpu, time.perf_counter() - t_wall, deviation=dev)
    obs = ctrl.observer
    no, nz = obs.n_states, obs.C.shape[1]
    E, Fs = _selectors(obs)
    G = obs.n_groups
    P2 = cp.Variable((3, 3), symmetric=True, name="P2")
    P3 = cp.Variable((no, no), symmetric=True, name="P3")
    M = [cp.Variable((no, nz), name=f"M{h}") for h in range(G)]
    rho = cp.Variable(name="rho")
    eps = cp.Variable(len(combos), name="eps")
    cons = [P3 >> p3_floor * np.eye(no), P2 >> p2_floor * np.eye(3), eps >= 0]
    ref = _reference_block(ctrl, P2, rho, CVXPY)
    cons.append(ref << -margin * np.eye(ref.shape[0]))
    for _, blk in robust_loop_blocks(combos, ctrl.P1, ctrl.Q1, ctrl.Q2, ctrl.R, P3, M, rho, eps, delta, E, Fs):
        cons.append(blk << -margin * np.eye(blk.shape[0]))
    prob = cp.Problem(cp.Minimize(rho + p2_weight * cp.trace(P2)), cons)

    def hook(_prob):
        if P3.value is None or rho.value is None:
            return False, "no point", None
        rep = verify_robust_loop(ctrl, combos, symmetrize(P2.value), symmetrize(P3.value),
                                 [np.asarray(m.value, float) for m in M], float(rho.value),
                                 np.asarray(eps.value, float), delta)
        return rep.passed, rep.message, rep

    outcome = solve_sdp(prob, preferred=[solver], fallback=False, accept=hook)
    cpu, wall = time.process_time() - t_cpu + _child_cpu() - t_child, time.perf_counter() - t_wall
    if not outcome.success:
        bad = [a for a in outcome.attempts if a.status in ("optimal", "optimal_inaccurate")]
        if bad:
            raise LMIVerificationError(f"robust Step 2 (d_min = {d_min:g} m): {bad[-1].solver} said {bad[-1].status!r} "
                                       f"but the point fails the check: {bad[-1].reason}", report=bad[-1].payload,
                                       attempts=outcome.attempts)
        status = "; ".join(f"{a.solver}: {a.status}" for a in outcome.attempts) or "no attempt"
        return RobustLoopDesign(float(d_min), delta, premises, False, status, float("nan"), None, None, len(combos),
                                cpu, wall, deviation=dev)
    P3v = symmetrize(P3.value)
    Lh = [np.linalg.solve(P3v, np.asarray(m.value, float)) for m in M]
    redesign = dataclasses.replace(ctrl, L=np.stack([Lh[g] for g in obs.gain_group]), P2=symmetrize(P2.value), P3=P3v,
                                   rho=float(rho.value), verification=outcome.payload)
    return RobustLoopDesign(float(d_min), delta, premises, True, outcome.status, float(rho.value), redesign,
                            outcome.payload, len(combos), cpu, wall, np.asarray(eps.value, float), dev)


def verify_robust_loop(ctrl: TrackingController, combos, P2, P3, M, rho, eps, delta) -> VerificationReport:
    """Eigenvalues of the robust blocks assembled with numpy at a point (the solver is not asked).

    Passes when every block (and the reference block) has ``lambda_max <= rtol max(1, ||block||)``,
    P2, P3 > 0 and every eps >= 0.
    """
    E, Fs = _selectors(ctrl.observer)
    eps = np.asarray(eps, float)
    if eps.shape != (len(combos),):
        raise ValueError(f"eps: expected shape ({len(combos)},), got {eps.shape}")
    blocks = [("reference block", symmetrize(_reference_block(ctrl, P2, rho, NUMPY)))]
    blocks += robust_loop_blocks(combos, ctrl.P1, ctrl.Q1, ctrl.Q2, ctrl.R, P3, M, rho, eps, delta, E, Fs, alg=NUMPY)
    lam, scale, labels = [], [], []
    for label, B in blocks:
        ev = np.linalg.eigvalsh(B)
        lam.append(ev[-1])
        scale.append(np.abs(ev).max())
        labels.append(label)
    min_eig = min(float(np.linalg.eigvalsh(P2)[0]), float(np.linalg.eigvalsh(P3)[0]))
    if eps.size and eps.min() < 0:
        min_eig = min(min_eig, float(eps.min()))
    return block_report(lam, scale, labels, min_eig, ctrl.design.verify_rtol,
                        "robust Step 2 ((43) for the loop that runs, S-procedure)", rho=float(rho))


def unobservable_radius(ctrl: TrackingController) -> float:
    """min_j sigma_min(J_j): the smallest ||Delta||_2 that makes an output rule's position columns rank deficient.

    For delta >= this radius the ball ||Delta|| <= delta holds an output C_j + E Delta F_s with a position
    direction v it does not see: (A_o - L C) [v; 0] = [v; 0] for every L (A_o acts as the identity on the
    position columns), so the closed loop has an eigenvalue 1 with an eigenvector whose observer part is
    [v; 0], and xi^T (A^T P A - P + W) xi = xi^T W xi >= q2 |v|^2 > 0: the robust blocks fail for every
    P, rho -- a solver-free certificate that the relaxation is infeasible (not the loop itself: the true
    J(p) keeps full rank).
    """
    obs = ctrl.observer
    ps = obs.pose_slice
    cols = np.zeros((obs.n_states, 2))
    cols[ps.start : ps.start + 2] = np.eye(2)
    if not np.allclose(obs.A[:, :, ps.start : ps.start + 2], cols):
        return float("inf")     # the argument needs A_o = identity on the position columns
    return float(min(np.linalg.svd(C[:3, ps.start : ps.start + 2], compute_uv=False)[-1]
                     for _, C in _distinct_outputs(ctrl.observer.C)))


def robust_loop_sweep(ctrl: TrackingController, cfg, d_mins, **kwargs) -> list[RobustLoopDesign]:
    """:func:`design_robust_loop` for each d_min (ascending), e.g. to find the smallest feasible domain."""
    d_mins = np.sort(np.atleast_1d(np.asarray(d_mins, float)))
    if d_mins.size == 0:
        raise ValueError("d_mins: need at least one distance")
    return [design_robust_loop(ctrl, cfg, float(d), **kwargs) for d in d_mins]


def evaluate_redesign(res: RobustLoopDesign, cfg, rng: np.random.Generator, *, n_points=200, cell=12.5,
                      min_cell=12.5, gain_iterations=500) -> dict:
    """The checks of a feasible redesign that do not use its LMI: (43) at random points of its domain, the
    cell-vertex certificate (premises independent) and the worst-case gain of the loop that runs along the
    redesign's own nominal run.

    Parameters
    ----------
    res : RobustLoopDesign
        Feasible (``res.controller`` set).
    cfg : SectionV
    rng : numpy.random.Generator
        Draws the random points and the gain iteration's start.
    n_points : int
        Random points of D(d_min) (:func:`~nlos_repro.tracking.running_loop.running_loop_point_check`).
    cell, min_cell : float
        Cells of :func:`~nlos_repro.tracking.running_loop.running_loop_certificate`.

    Returns
    -------
    dict
        ``point_check``, ``cells`` (the certificate's dict without the cell arrays) with ``n_cells_in_domain`` and
        ``n_passing_in_domain`` (cells that meet D(d_min)), ``gain`` (GainEstimate.as_dict of the loop that runs,
        estimated premises and the TDOA output), ``nominal_min_distance_m``, ``cpu_time_s``.
    """
    from repro_core.config import require_generator

    from .gain import worst_case_gain
    from .running_loop import nominal_running_loop, running_loop_certificate, running_loop_point_check

    require_generator(rng)
    if not res.feasible or res.controller is None:
        raise ValueError(f"res: the redesign for d_min = {res.d_min:g} m is infeasible ({res.status}); nothing to check")
    t0 = time.process_time()
    c = res.controller
    pts = running_loop_point_check(c, cfg, c.rho, rng, n_points, d_min=res.d_min)
    cert = running_loop_certificate(c, cfg, cell=cell, min_cell=min_cell, premises="independent")
    rec = cfg.receivers_array
    reach = np.array([_far_corner_distance(b, rec) for b in cert.cells])
    meets = reach >= res.d_min
    nom, loop = nominal_running_loop(c, cfg)
    gain = worst_case_gain(loop, rng, max_iterations=gain_iterations)
    cd = {k: v for k, v in cert.as_dict().items() if k not in ("cells", "rho_required")}
    cd.update({"n_cells_in_domain": int(meets.sum()), "n_passing_in_domain": int((cert.passed & meets).sum())})
    dist = float(np.min(np.linalg.norm(nom.X[0][:, None, :2] - rec[None], axis=2)))
    return {"point_check": {k: v for k, v in pts.items() if k != "failing"} | {"failing": pts["failing"][:5]},
            "cells": cd, "gain": gain.as_dict(), "nominal_min_distance_m": dist, "cpu_time_s": time.process_time() - t0}


# ----------------------------------------------------------------------------- private


def _child_cpu():
    """CPU seconds of this process's finished children (the SDPA subprocess)."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _far_corner_distance(box, rec):
    """An upper bound on the largest distance to the nearest receiver over a box (min_k of the farthest corner)."""
    corners = np.array([[box[0], box[2]], [box[0], box[3]], [box[1], box[2]], [box[1], box[3]]])
    return float(np.min(np.max(np.linalg.norm(corners[:, None, :] - rec[None], axis=2), axis=0)))


def _selectors(obs):
    """E (nz, 3): the TDOA rows; F_s (2, no): the position columns of the observer error."""
    nz, no = obs.C.shape[1], obs.n_states
    E = np.zeros((nz, 3))
    E[:3, :3] = np.eye(3)
    Fs = np.zeros((2, no))
    Fs[:, obs.pose_slice.start : obs.pose_slice.start + 2] = np.eye(2)
    return E, Fs


def _reference_block(ctrl, P2, rho, alg):
    """The reference model's block of (43) in Schur form (decoupled from the rest)."""
    A_r, B_r = ctrl.A_r, ctrl.B_r
    nrs, nr = A_r.shape[0], B_r.shape[1]
    blk = alg.bmat([[-P2, np.zeros((nrs, nr)), alg.T(P2 @ A_r)],
                    [np.zeros((nr, nrs)), -rho * np.eye(nr), alg.T(P2 @ B_r)],
                    [P2 @ A_r, P2 @ B_r, -P2]])
    return 0.5 * (blk + alg.T(blk))


def _distinct_outputs(C):
    """(index, C_j) of the distinct output rules."""
    seen, out = set(), []
    for j, Cj in enumerate(C):
        key = Cj.tobytes()
        if key not in seen:
            seen.add(key)
            out.append((j, Cj))
    return out


def _jacobian_grid(cfg, P):
    """TDOA Jacobian position columns (..., 3, 2) at positions P (..., 2)."""
    rec = cfg.receivers_array
    d = P[..., None, :] - rec                        # (..., 4, 2)
    u = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return (u[..., :1, :] - u[..., 1:, :]) / cfg.c


def _ts_jacobian_grid(ctrl, P):
    """sum_j alpha_j(p) J_j (..., 3, 2): the T-S output's position columns (heading 0: alpha's position part)."""
    shp = P.shape[:-1]
    poses = np.concatenate([P.reshape(-1, 2), np.zeros((int(np.prod(shp)), 1))], axis=1)
    alpha = ctrl.ts.memberships(poses)
    ps = ctrl.observer.pose_slice
    Cj = ctrl.observer.C[:, :3, ps.start : ps.start + 2]
    return np.einsum("tj,jkl->tkl", alpha, Cj).reshape(*shp, 3, 2)
