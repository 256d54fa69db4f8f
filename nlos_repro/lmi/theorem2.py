"""Theorem 2: H-infinity observer-based fuzzy tracking control by the two-step LMI design.

Generic numpy-in / numpy-out implementation of the paper's Section IV design; nothing
here knows about the robot (the matrices come from :mod:`nlos_repro.tracking`).

Closed loop (41)
----------------
The closed-loop state is ``xi = [x_1; x_r; e_o]`` (tracked part, reference model,
observer error) with disturbance ``w = [v_bar; r]`` and the upper block-triangular
matrices of (41)::

    A_cl = [[A11, A12, A13],        H_cl = [[H1, 0 ],
            [0,   A_r, 0  ],                [0,  B_r],
            [0,   0,   A_o]]                [H3, 0 ]]

and the feedback part of the control ``u = F1 x_1 + F2 x_r + F3 e_o``.  In the paper's
form x_1 = X_bar, A11 = A_i + B_i K_j, A12 = A13 = -B_i K_j, A_o = A_i - L_i C_j,
H3 = H_bar - L_i N_bar and (F1, F2, F3) = K_j [I, -I, -I] (see :func:`paper_closed_loop`).
The weight is ``Q_bar`` of (38).

Inequality (43), the guarantee itself, is assembled by :func:`theorem2_block` (written in
:mod:`nlos_repro.lmi.problems`) with ``P_bar = diag(P1, P2, P3)`` (44) and checked by
:func:`verify_theorem2`.

Two-step design (46)-(56)
-------------------------
* Step 1, LMI (49) in ``W1 = P1^{-1}``, ``Y_j = K_j W1`` (:func:`design_step1`), with an
  optional decay factor ``lam`` (``-lam W1`` in the top-left block, i.e.
  ``(A+BK)^T P1 (A+BK) - lam P1 + Q1 + K^T R K <= 0``; ``lam = 1`` is (49) as printed).
* Step 2 with P1 and K_j fixed (:func:`design_step2`):

  - ``method="paper"``: (53), (54), (55) with the slack matrices R_bar, S_bar
    (completing the squares (50)); linear in P2, P3, M_g = P3 L_g, R_bar, S_bar, rho;
  - ``method="exact"``: (43) itself in Schur-complement form (linear in the same
    unknowns once P1 and K_j are fixed), without the factor 2 of (50).

  rho enters linearly, so each step is one SDP (no bisection as in the paper's text).

The blocks of (49), (53)-(55) and of the exact method are written once, in
:mod:`nlos_repro.lmi.problems` (:func:`~nlos_repro.lmi.problems.step1_blocks`,
:func:`~nlos_repro.lmi.problems.step2_paper_blocks`,
:func:`~nlos_repro.lmi.problems.step2_exact_blocks`), and used here with cvxpy unknowns and by
:mod:`nlos_repro.lmi.certificates` with numpy ones.

Solutions are never trusted because of a solver status: every accepted point is
re-assembled with numpy and its blocks' eigenvalues are checked with the relative
tolerance of :mod:`nlos_repro.lmi.verify` (``lambda_max <= rtol * max(1, ||block||_2)``,
``rtol = 1e-7`` by default).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import cvxpy as cp
import numpy as np
import scipy.linalg

from repro_core.linsys import VerificationReport, block_report, symmetrize

from .problems import (CVXPY, as_controller_combinations, as_observer_combinations, step1_blocks,
                       step2_controller_terms, step2_exact_blocks, step2_paper_blocks, theorem2_block)
from .solvers import solve_sdp
from .verify import DEFAULT_RTOL, LMIInfeasibleError, LMIVerificationError

__all__ = [
    "Step1Result",
    "Step2Result",
    "ClosedLoop",
    "design_step1",
    "verify_step1",
    "step1_block",
    "design_step2",
    "step2_controller_terms",
    "theorem2_block",
    "verify_theorem2",
    "paper_closed_loop",
    "paper_Q_bar",
    "matrix_conditioning",
]


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Step1Result:
    """Step 1 (49): W1, Y_j, K_j = Y_j W1^{-1}, P1 = W1^{-1}, with diagnostics.

    Attributes
    ----------
    status : str
        cvxpy status of the accepted (or last) attempt.
    solver : str or None
    W1, P1 : numpy.ndarray or None
    Y, K : tuple of numpy.ndarray
        One per gain (controller rule).
    min_eig_W1, cond_W1 : float
        Smallest eigenvalue and condition number of W1 (the collapse diagnostic).
    verification : repro_core.linsys.VerificationReport or None
        Check of (46) (with ``lam``) from P1 and K_j; labels are the pairs (i, j).
    lam : float
    solve_time : float
    attempts : tuple
    """

    status: str
    solver: str | None
    W1: np.ndarray | None = field(repr=False)
    P1: np.ndarray | None = field(repr=False)
    Y: tuple = field(repr=False)
    K: tuple = field(repr=False)
    min_eig_W1: float
    cond_W1: float
    verification: VerificationReport | None = field(repr=False)
    lam: float = 1.0
    solve_time: float = 0.0
    attempts: tuple = field(repr=False, default=())

    @property
    def ok(self) -> bool:
        """Solver gave a point and it passed the check of (46)."""
        return self.verification is not None and self.verification.passed


@dataclass(frozen=True)
class Step2Result:
    """Step 2: P2, P3, observer gains L_g = P3^{-1} M_g and rho.

    Attributes
    ----------
    rho : float
    P2, P3 : numpy.ndarray
    M, L : tuple of numpy.ndarray
        One per observer gain group.
    R_slack, S_slack : tuple of numpy.ndarray
        Slack matrices of (53)/(54) (empty for ``method="exact"``).
    method : str
    solver, status : str
    solve_time, build_time : float
    n_lmis : int
    attempts : tuple
    """

    rho: float
    P2: np.ndarray = field(repr=False)
    P3: np.ndarray = field(repr=False)
    M: tuple = field(repr=False)
    L: tuple = field(repr=False)
    R_slack: tuple = field(repr=False)
    S_slack: tuple = field(repr=False)
    method: str
    solver: str
    status: str
    solve_time: float
    build_time: float
    n_lmis: int
    attempts: tuple = field(repr=False, default=())


@dataclass(frozen=True)
class ClosedLoop:
    """Matrices of one rule combination of the closed loop (41).

    ``A``/``H`` are the full (41) matrices, ``F`` the feedback row u = F xi, ``label``
    names the combination.
    """

    A: np.ndarray
    H: np.ndarray
    F: np.ndarray
    label: Any = None


# ----------------------------------------------------------------------------- step 1


def step1_block(A, B, K, P1, Q1, R, lam=1.0) -> np.ndarray:
    """Left-hand side of (46): ``(A+BK)^T P1 (A+BK) - lam P1 + Q1 + K^T R K`` (symmetrized)."""
    Acl = A + B @ K
    return symmetrize(Acl.T @ P1 @ Acl - lam * P1 + Q1 + K.T @ R @ K)


def verify_step1(A_list, B_list, K_list, P1, Q1, R, pairs, *, lam=1.0, rtol=DEFAULT_RTOL) -> VerificationReport:
    """Check (46) for every pair (i, j) from P1 and K_j (not from the solver's W1, Y_j).

    Parameters
    ----------
    A_list, B_list : sequence of arrays
        A_i, B_i.
    K_list : sequence of arrays
        K_j.
    P1, Q1, R : arrays
    pairs : sequence of (int, int)
        (i, j) index pairs into A_list/B_list and K_list.
    lam : float
        Decay factor (1: (46) as printed).
    rtol : float

    Returns
    -------
    repro_core.linsys.VerificationReport
        One block per pair, labelled (i, j).
    """
    A_list, B_list, n, m = _models(A_list, B_list)
    P1 = _sym(_mat(P1, "P1"), "P1")
    if P1.shape != (n, n):
        raise ValueError(f"P1: expected shape {(n, n)} to match A_list, got {P1.shape}")
    K_list = [_mat(k, f"K_list[{j}]") for j, k in enumerate(K_list)]
    for j, k in enumerate(K_list):
        if k.shape != (m, n):
            raise ValueError(f"K_list[{j}]: expected shape {(m, n)} (inputs x states of B_list, A_list), got {k.shape}")
    Q1 = _psd(Q1, "Q1", n)
    R = _pd(R, "R", m)
    pairs = _pairs(pairs, len(A_list), "pairs")
    bad = [p for p in pairs if p[1] >= len(K_list)]
    if bad:
        raise ValueError(f"pairs: gain index j = {bad[0][1]} of pair {bad[0]} out of range 0..{len(K_list) - 1}")
    blocks = np.stack([step1_block(A_list[i], B_list[i], K_list[j], P1, Q1, R, lam) for i, j in pairs])
    ev = np.linalg.eigvalsh(blocks)
    return block_report(ev[:, -1], np.maximum(1.0, np.abs(ev).max(axis=1)), list(pairs),
                        float(np.linalg.eigvalsh(P1)[0]), rtol, "(46)")


def design_step1(A_list, B_list, Q1, R, pairs, *, n_gains=None, lam=1.0, w_floor=0.0,
                 objective="max_min_eig", solver=None, rtol=DEFAULT_RTOL, strict=True,
                 margin=1e-6, direction=None, t_min=0.0) -> Step1Result:
    """Step 1 of the two-step design: LMI (49) for W1 > 0 and Y_j, K_j = Y_j W1^{-1}.

    Parameters
    ----------
    A_list, B_list : sequence of (n, n), (n, m) arrays
    Q1 : (n, n) array
        PSD weight.
    R : (m, m) array
        Positive definite weight.
    pairs : sequence of (int, int) or "all"
        (i, j): A_i, B_i with gain Y_j; ``"all"``: every i with every j < n_gains (n_gains
        defaults to the number of models), as :func:`nlos_repro.lmi.theorem1.design_theorem1`.
    n_gains : int, optional
        Number of gains (default: 1 + largest j in pairs).
    lam : float in (0, 1]
        Decay factor (1 = (49) as printed).
    w_floor : float >= 0
        Add ``W1 >= w_floor I`` (0: the printed ``W1 > 0`` as a PSD constraint).
    objective : {"feasibility", "max_min_eig", "direction"}
        "max_min_eig" maximizes t with W1 >= t I (smallest P1 in norm); "direction" maximizes
        ``sum_j <direction[j], Y_j>`` over the points with ``W1 >= t_min I`` (to explore how far
        the solutions of (49) near the optimum let the gains differ).
    direction : array_like (n_gains, m, n), optional
        Weights of the "direction" objective.
    t_min : float
        Lower bound on lambda_min(W1) for the "direction" objective.
    solver : str or sequence, optional
    rtol : float
        Tolerance of the check of (46).
    strict : bool
        If True, raise LMIInfeasibleError / LMIVerificationError instead of returning a
        failed result (use False to diagnose the as-stated problem).  With ``strict`` the
        check of (46) is the ``accept`` hook of :func:`solve_sdp`, so a point that fails it
        makes the next solver run.
    margin : float
        Each block of (49) is required ``<= -margin I`` (a strictness margin, so that a
        solver's last-digit infeasibility does not fail the check of (46)).

    Returns
    -------
    Step1Result
    """
    A_list, B_list, n, m = _models(A_list, B_list)
    Q1 = _psd(Q1, "Q1", n)
    R = _pd(R, "R", m)
    if n_gains is not None and (int(n_gains) != n_gains or n_gains < 1):
        raise ValueError(f"n_gains: must be a positive integer, got {n_gains!r}")
    if isinstance(pairs, str):
        if pairs != "all":
            raise ValueError(f"pairs: must be 'all' or a sequence of (i, j) index pairs, got {pairs!r}")
        pairs = [(i, j) for i in range(len(A_list)) for j in range(len(A_list) if n_gains is None else int(n_gains))]
    pairs = _pairs(pairs, len(A_list), "pairs")
    n_gains = 1 + max(j for _, j in pairs) if n_gains is None else int(n_gains)
    bad = [p for p in pairs if p[1] >= n_gains]
    if bad:
        raise ValueError(f"pairs: gain index j = {bad[0][1]} of pair {bad[0]} out of range 0..{n_gains - 1} (n_gains = {n_gains})")
    if not (0 < lam <= 1):
        raise ValueError(f"lam: decay factor must lie in (0, 1], got {lam!r}")
    if w_floor < 0:
        raise ValueError(f"w_floor: must be >= 0, got {w_floor!r}")
    if objective not in ("feasibility", "max_min_eig", "direction"):
        raise ValueError(f"objective: must be 'feasibility', 'max_min_eig' or 'direction', got {objective!r}")
    if objective == "direction":
        direction = np.asarray(direction, float) if direction is not None else None
        if direction is None or direction.shape != (n_gains, m, n):
            raise ValueError(f"direction: expected shape {(n_gains, m, n)} for objective 'direction', got "
                             f"{None if direction is None else direction.shape}")
        if not (np.isfinite(t_min) and t_min >= 0):
            raise ValueError(f"t_min: must be >= 0, got {t_min!r}")
    Qh = _sqrtm_psd(Q1)
    Rinv = np.linalg.inv(R)
    W = cp.Variable((n, n), symmetric=True, name="W1")
    Y = [cp.Variable((m, n), name=f"Y{j}") for j in range(n_gains)]
    t = cp.Variable(name="t")
    cons = [W >> w_floor * np.eye(n), W - t * np.eye(n) >> 0]
    for blk in step1_blocks(A_list, B_list, Qh, Rinv, pairs, W, Y, lam=lam, alg=CVXPY):   # (49)
        cons.append(blk << -margin * np.eye(2 * n + m + n))
    if objective == "feasibility":
        cons.append(t == 0)
        prob = cp.Problem(cp.Minimize(0), cons)
    elif objective == "direction":
        cons.append(t >= float(t_min))
        prob = cp.Problem(cp.Maximize(sum(cp.sum(cp.multiply(direction[j], Y[j])) for j in range(n_gains))), cons)
    else:
        cons.append(t <= 1e6)
        prob = cp.Problem(cp.Maximize(t), cons)
    t0 = time.perf_counter()
    solver_list = _solver_list(solver)

    def accept(_prob):
        if W.value is None:
            return False, "no point", None
        W1_ = symmetrize(W.value)
        if np.linalg.eigvalsh(W1_)[0] <= 0:
            return False, "W1 not positive definite", None
        P1_ = np.linalg.inv(W1_)
        P1_ = symmetrize(P1_)
        K_ = [np.asarray(y.value, float) @ P1_ for y in Y]
        rep_ = verify_step1(A_list, B_list, K_, P1_, Q1, R, pairs, lam=lam, rtol=rtol)
        return rep_.passed, rep_.message, rep_

    outcome = solve_sdp(prob, preferred=solver_list, fallback=solver_list is None,
                        accept=accept if strict else None)
    wall = time.perf_counter() - t0
    last = outcome.attempts[-1] if outcome.attempts else None
    status = outcome.status if outcome.success else (last.status if last else "error")
    if not outcome.success or W.value is None:
        if strict:
            raise LMIInfeasibleError(
                f"Step 1 (49): no solver returned a point (statuses "
                f"{[(a.solver, a.status) for a in outcome.attempts]})", attempts=outcome.attempts)
        return Step1Result(status, None, None, None, (), (), float("nan"), float("nan"), None, lam, wall,
                           outcome.attempts)
    W1 = symmetrize(W.value)
    Yv = tuple(np.asarray(y.value, float) for y in Y)
    ev = np.linalg.eigvalsh(W1)
    min_eig, cond = float(ev[0]), matrix_conditioning(W1)
    report = None
    P1 = None
    K = ()
    if ev[0] > 0 and np.isfinite(cond):
        P1 = np.linalg.inv(W1)
        P1 = symmetrize(P1)
        K = tuple(y @ P1 for y in Yv)
        report = verify_step1(A_list, B_list, K, P1, Q1, R, pairs, lam=lam, rtol=rtol)
    res = Step1Result(status, outcome.solver, W1, P1, Yv, K, min_eig, cond, report, lam, wall, outcome.attempts)
    if strict and not res.ok:
        msg = (f"Step 1 (49): solver {outcome.solver} said {status!r} but the point does not satisfy (46): "
               f"min eig(W1) = {min_eig:.3e}, cond(W1) = {cond:.3e}; "
               + (report.message if report is not None else "W1 is singular, P1 = W1^-1 does not exist"))
        if report is None:
            raise LMIInfeasibleError(msg, attempts=outcome.attempts)
        raise LMIVerificationError(msg, report=report, attempts=outcome.attempts)
    return res


# ----------------------------------------------------------------------------- (41)/(43)


def paper_closed_loop(A_i, B_i, K_j, L_i, C_j, H_bar, N_bar, A_r_bar, B_r_bar, label=None) -> ClosedLoop:
    """(41) exactly as printed: state [X_bar; X_bar_r; e_bar], disturbance [v_bar; r_bar].

    ``u = K_j [I, -I, -I] xi``.  Returns the full matrices.
    """
    n = A_i.shape[0]
    BK = B_i @ K_j
    Z = np.zeros((n, n))
    A = np.block([[A_i + BK, -BK, -BK], [Z, A_r_bar, Z], [Z, Z, A_i - L_i @ C_j]])
    nv, nr = H_bar.shape[1], B_r_bar.shape[1]
    H = np.block([[H_bar, np.zeros((n, nr))], [np.zeros((n, nv)), B_r_bar],
                  [H_bar - L_i @ N_bar, np.zeros((n, nr))]])
    F = np.hstack([K_j, -K_j, -K_j])
    return ClosedLoop(A, H, F, label)


def paper_Q_bar(Q1, Q2) -> np.ndarray:
    """Q_bar of (38): [[Q1, -Q1, 0], [-Q1, Q1, 0], [0, 0, Q2]]."""
    n1, n2 = Q1.shape[0], Q2.shape[0]
    return np.block([[Q1, -Q1, np.zeros((n1, n2))], [-Q1, Q1, np.zeros((n1, n2))],
                     [np.zeros((n2, n1)), np.zeros((n2, n1)), Q2]])


def verify_theorem2(loops: Sequence[ClosedLoop], P_blocks, Q_bar, R, rho, *, rtol=DEFAULT_RTOL,
                    chunk=256) -> VerificationReport:
    """Check (43) with ``P_bar = diag(P_blocks)`` for every closed-loop combination.

    Parameters
    ----------
    loops : sequence of ClosedLoop
        One per rule combination (e.g. every (controller pair, observer pair)).
    P_blocks : sequence of arrays
        (P1, P2, P3) of (44); each must be symmetric positive definite.
    Q_bar, R : arrays
    rho : float
    rtol : float
        A block passes if ``lambda_max <= rtol * max(1, ||block||_2)``.
    chunk : int
        Blocks whose eigenvalues are computed in one call.

    Returns
    -------
    repro_core.linsys.VerificationReport
        One block per loop, labelled with the loop's ``label``; ``min_eig_P`` is the
        smallest eigenvalue over the P_blocks.
    """
    if not loops:
        raise ValueError("loops: need at least one closed-loop combination")
    Ps = [_sym(_mat(P, f"P_blocks[{k}]"), f"P_blocks[{k}]") for k, P in enumerate(P_blocks)]
    P_bar = scipy.linalg.block_diag(*Ps)
    n = P_bar.shape[0]
    for k, lp in enumerate(loops):
        if lp.A.shape != (n, n):
            raise ValueError(f"loops[{k}].A: expected shape {(n, n)} to match diag(P_blocks), got {lp.A.shape}")
    Q_bar = _psd(Q_bar, "Q_bar", n)
    rho = float(rho)
    if not (np.isfinite(rho) and rho > 0):
        raise ValueError(f"rho: must be positive and finite, got {rho!r}")
    min_eig_P = min(float(np.linalg.eigvalsh(P)[0]) for P in Ps)
    lam = np.empty(len(loops))
    scale = np.empty(len(loops))
    for s in range(0, len(loops), chunk):
        part = loops[s : s + chunk]
        mats = np.stack([theorem2_block(lp.A, lp.H, P_bar, Q_bar, lp.F, R, rho) for lp in part])
        ev = np.linalg.eigvalsh(mats)
        lam[s : s + len(part)] = ev[:, -1]
        scale[s : s + len(part)] = np.maximum(1.0, np.abs(ev).max(axis=1))
    return block_report(lam, scale, [lp.label for lp in loops], min_eig_P, rtol, "(43)")


# ----------------------------------------------------------------------------- step 2


def design_step2(ctrl, obs, P1, Q1, Q2, R, A_r, B_r, *, method="paper", n_obs_gains=None,
                 p3_floor=1e-9, solver=None, margin=1e-6, accept=None, p2_weight=1e-3) -> Step2Result:
    """Step 2 of the two-step design with P1 and the controller gains fixed.

    Parameters
    ----------
    ctrl : sequence of ControllerCombination (or dicts with its keys)
        One per distinct controller-side combination: ``A11`` (n1, n1), ``A13`` (n1, no),
        ``H1`` (n1, nv), ``F1`` (m, n1), ``F3`` (m, no) and ``g`` (observer gain group whose
        disturbance/coupling it goes with, or None for "every group").
    obs : sequence of ObserverCombination (or dicts with its keys)
        One per distinct observer combination: ``A`` (no, no), ``C`` (nz, no), ``H``
        (no, nv), ``N`` (nz, nv) and ``g`` (gain group index).
    P1 : (n1, n1) array
        From step 1.
    Q1, Q2 : arrays
        Weights on x_1 and e_o.
    R : (m, m) array
    A_r, B_r : arrays
        Reference model (33)/(36) (its block gets its own P2).
    method : {"paper", "exact"}
        "paper": (53)-(55) with slacks R_g >= (A - L_g C)^T P3 (A - L_g C) for every
        observer combination of group g and S_g >= (H - L_g N)^T P3 (H - L_g N);
        "exact": (43) in Schur form for every pair (ctrl combination, observer combination
        with the same group), :func:`~nlos_repro.lmi.problems.step2_exact_blocks`.
    n_obs_gains : int, optional
        Number of observer gain groups (default 1 + max g).
    p3_floor : float
        ``P3 >= p3_floor I``, ``P2 >= p3_floor I``.
    solver : str or sequence, optional
    margin : float
        Every LMI block is required ``<= -margin I`` (strictness margin).
    p2_weight : float
        The objective is ``rho + p2_weight * trace(P2)``: the reference-model block is
        decoupled, so any feasible P2 serves, and the smallest keeps the initial-state term
        x_r(0)^T P2 x_r(0) of (42) from being arbitrary.
    accept : callable, optional
        ``accept(L_list, P2, P3, rho) -> (ok, reason, payload)``: an independent check of the
        point (e.g. (43) on the distinct combinations); a rejected point makes the next
        solver run.

    Returns
    -------
    Step2Result

    Raises
    ------
    LMIInfeasibleError
        If the solvers report infeasibility / return no point.
    """
    if method not in ("paper", "exact"):
        raise ValueError(f"method: must be 'paper' or 'exact', got {method!r}")
    if not ctrl or not obs:
        raise ValueError("ctrl, obs: need at least one combination each")
    ctrl, obs = as_controller_combinations(ctrl), as_observer_combinations(obs)
    P1 = _sym(_mat(P1, "P1"), "P1")
    n1 = P1.shape[0]
    no, nz = obs[0].A.shape[0], obs[0].C.shape[0]
    nv = obs[0].H.shape[1]
    Q1 = _psd(Q1, "Q1", n1)
    Q2 = _psd(Q2, "Q2", no)
    m = R.shape[0]
    R = _pd(R, "R", m)
    G = 1 + max(o.g for o in obs) if n_obs_gains is None else int(n_obs_gains)
    t_build = time.perf_counter()
    P2 = cp.Variable(A_r.shape, symmetric=True, name="P2")
    P3 = cp.Variable((no, no), symmetric=True, name="P3")
    M = [cp.Variable((no, nz), name=f"M{g}") for g in range(G)]
    rho = cp.Variable(name="rho")
    cons = [P3 >> p3_floor * np.eye(no), P2 >> p3_floor * np.eye(A_r.shape[0])]
    Rs, Ss = [], []
    if method == "paper":   # reference block, (53), (54), (55)
        Rs = [cp.Variable((no, no), symmetric=True, name=f"Rbar{g}") for g in range(G)]
        Ss = [cp.Variable((nv, nv), symmetric=True, name=f"Sbar{g}") for g in range(G)]
        blocks = step2_paper_blocks(ctrl, obs, P1, Q1, Q2, R, A_r, B_r, G, P2, P3, M, Rs, Ss, rho, alg=CVXPY,
                                    sym=CVXPY.sym)
    else:                   # reference block, (43) in Schur form per (controller, observer) pair
        blocks = step2_exact_blocks(ctrl, obs, P1, Q1, Q2, R, A_r, B_r, P2, P3, M, rho, alg=CVXPY, sym=CVXPY.sym)
    cons += [_with_margin(blk << 0, margin) for _, blk in blocks]
    n_lmis = len(blocks)
    prob = cp.Problem(cp.Minimize(rho + p2_weight * cp.trace(P2)), cons)
    build = time.perf_counter() - t_build
    t0 = time.perf_counter()
    solver_list = _solver_list(solver)

    def hook(_prob):
        if P3.value is None:
            return False, "no point", None
        P3_ = symmetrize(P3.value)
        if np.linalg.eigvalsh(P3_)[0] <= 0:
            return False, "P3 not positive definite", _p3_report(P3_)
        L_ = [np.linalg.solve(P3_, np.asarray(mm.value, float)) for mm in M]
        return accept(L_, symmetrize(P2.value), P3_, float(rho.value))

    outcome = solve_sdp(prob, preferred=solver_list, fallback=solver_list is None,
                        accept=None if accept is None else hook)
    wall = time.perf_counter() - t0
    if not outcome.success and accept is not None and any(a.status in ("optimal", "optimal_inaccurate")
                                                           for a in outcome.attempts):
        bad = [a for a in outcome.attempts if a.status in ("optimal", "optimal_inaccurate")][-1]
        report = bad.payload if isinstance(bad.payload, VerificationReport) else _no_point_report(bad.reason)
        raise LMIVerificationError(f"Step 2: {bad.solver} said {bad.status!r} but the point fails the check: "
                                   f"{bad.reason}", report=report, attempts=outcome.attempts)
    if not outcome.success or P3.value is None:
        raise LMIInfeasibleError(
            f"Step 2 ({'(53)-(55)' if method == 'paper' else '(43) in Schur form'}): no solver returned a "
            f"point; attempts {[(a.solver, a.status) for a in outcome.attempts]}", attempts=outcome.attempts)
    P3v = symmetrize(P3.value)
    if np.linalg.eigvalsh(P3v)[0] <= 0:
        raise LMIVerificationError(
            f"Step 2: solver returned P3 with smallest eigenvalue {np.linalg.eigvalsh(P3v)[0]:.3e} <= 0",
            report=_p3_report(P3v), attempts=outcome.attempts)
    Mv = tuple(np.asarray(mm.value, float) for mm in M)
    Lv = tuple(np.linalg.solve(P3v, mm) for mm in Mv)
    return Step2Result(
        rho=float(rho.value), P2=symmetrize(P2.value), P3=P3v, M=Mv, L=Lv,
        R_slack=tuple(np.asarray(r.value, float) for r in Rs), S_slack=tuple(np.asarray(s.value, float) for s in Ss),
        method=method, solver=outcome.solver, status=outcome.status, solve_time=wall, build_time=build,
        n_lmis=n_lmis, attempts=outcome.attempts,
    )


# ----------------------------------------------------------------------------- helpers


def matrix_conditioning(W) -> float:
    """2-norm condition number of a symmetric matrix (inf if singular or not PD)."""
    ev = np.linalg.eigvalsh(symmetrize(W))
    if ev[0] <= 0:
        return float("inf")
    return float(ev[-1] / ev[0])


def _p3_report(P3, rtol=DEFAULT_RTOL) -> VerificationReport:
    """The check P3 > 0 of (44) as a one-block report (block -P3 must be <= 0)."""
    ev = np.linalg.eigvalsh(P3)
    return block_report([-ev[0]], [np.abs(ev).max()], ["P3"], float(ev[0]), rtol, "P3 > 0 (44)")


def _no_point_report(reason, rtol=DEFAULT_RTOL) -> VerificationReport:
    """A failed report for a solver status without a checkable point."""
    return block_report([np.nan], [1.0], [reason or "no point"], float("nan"), rtol, "Step 2 (no checkable point)")


def _solver_list(solver):
    if solver is None:
        return None
    return [solver] if isinstance(solver, str) else list(solver)


def _mat(x, name):
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"{name}: must be a 2-D matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite entries")
    return arr


def _sym(P, name):
    asym = float(np.max(np.abs(P - P.T))) if P.size else 0.0
    if P.shape[0] != P.shape[1] or asym > 1e-8 * max(1.0, float(np.max(np.abs(P)))):
        raise ValueError(f"{name}: must be square and symmetric (shape {P.shape}, max |P - P^T| = {asym:.3g})")
    return symmetrize(P)


def _psd(Q, name, n):
    Q = _sym(_mat(Q, name), name)
    if Q.shape != (n, n):
        raise ValueError(f"{name}: expected shape {(n, n)}, got {Q.shape}")
    lmin = float(np.linalg.eigvalsh(Q)[0])
    if lmin < -1e-12 * max(1.0, float(np.max(np.abs(Q)))):
        raise ValueError(f"{name}: must be positive semidefinite (smallest eigenvalue {lmin:.3g})")
    return Q


def _pd(R, name, m):
    R = _psd(R, name, m)
    if np.linalg.eigvalsh(R)[0] <= 0:
        raise ValueError(f"{name}: must be positive definite")
    return R


def _models(A_list, B_list):
    """Check the local models: A_i square (n, n), B_i (n, m), the same n and m for every i."""
    if isinstance(A_list, np.ndarray) and A_list.ndim == 2:
        A_list = [A_list]
    if isinstance(B_list, np.ndarray) and B_list.ndim == 2:
        B_list = [B_list]
    A_list = [_mat(a, f"A_list[{k}]") for k, a in enumerate(A_list)]
    B_list = [_mat(b, f"B_list[{k}]") for k, b in enumerate(B_list)]
    if len(A_list) != len(B_list) or not A_list:
        raise ValueError(f"A_list, B_list: need the same non-zero number of matrices, got {len(A_list)}, {len(B_list)}")
    n = A_list[0].shape[0]
    m = B_list[0].shape[1]
    for k, (a, b) in enumerate(zip(A_list, B_list)):
        if a.shape != (n, n):
            raise ValueError(f"A_list[{k}]: must be square ({n}, {n}) like A_list[0], got shape {a.shape}")
        if b.shape != (n, m):
            raise ValueError(f"B_list[{k}]: expected shape ({n}, {m}) (rows = the {n} states of A_list[{k}]), "
                             f"got {b.shape}")
    return A_list, B_list, n, m


def _pairs(pairs, n, name):
    out = []
    if isinstance(pairs, str):
        raise ValueError(f"{name}: expected a sequence of (i, j) index pairs, got the string {pairs!r}")
    for p in pairs:
        try:
            i, j = int(p[0]), int(p[1])
        except (TypeError, ValueError, IndexError):
            raise ValueError(f"{name}: each pair must be two integers (i, j), got {p!r}") from None
        if not 0 <= i < n:
            raise ValueError(f"{name}: index i = {i} out of range 0..{n - 1}")
        if j < 0:
            raise ValueError(f"{name}: gain index j = {j} must be >= 0")
        out.append((i, j))
    if not out:
        raise ValueError(f"{name}: need at least one pair")
    return out


def _sqrtm_psd(Q):
    w, V = np.linalg.eigh(Q)
    return (V * np.sqrt(np.clip(w, 0, None))) @ V.T


def _with_margin(con, margin):
    """Rebuild ``expr << 0`` (stored as ``-expr >> 0``) as ``expr << -margin I``."""
    expr = con.args[0]
    if margin <= 0:
        return con
    return expr >> margin * np.eye(expr.shape[0])
