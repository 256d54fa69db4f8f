"""Theorem 1: H-infinity NLOS-tolerant fuzzy localization filter by LMIs.

Generic numpy-in / numpy-out implementation of the optimal design (23):
minimize rho subject to LMI (22) for the estimation error (18) of the fuzzy
Luenberger filter (15) on the augmented T-S system (11),

.. math::

    \\Phi_{ij} = \\begin{bmatrix}
        Q - P & 0 & 0 & \\bar A^T P - \\bar C_j^T \\bar Y_i^T \\\\
        0 & -\\rho I & 0 & \\bar H^T P \\\\
        0 & 0 & -\\rho I & -\\bar Y_i^T \\\\
        P \\bar A - \\bar Y_i \\bar C_j & P \\bar H & -\\bar Y_i & -P
    \\end{bmatrix} \\preceq 0, \\qquad \\bar L_i = P^{-1} \\bar Y_i .

rho enters linearly, so (23) is one SDP (no bisection on rho as in Remark 2).
The block is written once, :func:`nlos_repro.lmi.problems.theorem1_block`; the SDP uses it
with cvxpy unknowns, and every solution is re-checked by
:func:`nlos_repro.lmi.verify.verify_theorem1`, which evaluates the same block with numpy
from P and the gains L_i alone (``Y_i = P L_i``).

Nothing here depends on the robot model: the matrices come from the caller.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import cvxpy as cp
import numpy as np

from repro_core.linsys import VerificationReport, group_identical, symmetrize

from .checks import check_pairs, check_tol, validate_system
from .problems import CVXPY, theorem1_block
from .solvers import SolverAttempt, solve_sdp
from .verify import (
    DEFAULT_RTOL,
    LMIInfeasibleError,
    LMISolverError,
    LMIVerificationError,
    rule_unobservable_modes,
    verify_theorem1,
)

__all__ = [
    "Theorem1Result",
    "design_theorem1",
    "rho_lower_bound",
]

_SHARE = {True: "auto", False: "none", "auto": "auto", "output": "output", "none": "none"}


@dataclass(frozen=True)
class Theorem1Result:
    """Solution of the Theorem 1 design (23).

    Arrays are read-only.

    Attributes
    ----------
    rho : float
        Optimal attenuation level rho* of (19)/(23) (an energy ratio, i.e. the
        square of an H-infinity norm bound).
    P : numpy.ndarray
        Lyapunov matrix P = P^T > 0 (n x n).
    Y : tuple of numpy.ndarray
        Y_i (n x nz) for every original rule i (shared values repeated).
    L : tuple of numpy.ndarray
        Gains L_i = P^{-1} Y_i (n x nz) for every original rule i.
    solver : str
        cvxpy name of the solver whose point was accepted.
    status : str
        Its cvxpy status (``"optimal"`` or ``"optimal_inaccurate"``; the point
        passed verification either way).
    solve_time : float
        Wall seconds of the accepted ``Problem.solve`` call (cvxpy compilation
        plus solver).
    build_time : float
        Wall seconds spent building the cvxpy problem.
    pairs : str
        ``"all"`` or ``"relaxed"``.
    share_gains : str
        Gain-sharing level used: ``"common"``, ``"output"`` or ``"none"``.
    n_gains : int
        Number of distinct gain variables Y in the SDP.
    n_lmis : int
        Number of LMI blocks in the SDP (each of size 2n + nv + nz).
    gain_index : tuple of int
        For each original rule, the index of its gain variable.
    output_group : tuple of int
        For each original rule, the index of its distinct output matrix.
    rho_lower_bound : float
        ``lambda_max(H^T Q H)``, a bound every feasible rho satisfies
        (:func:`rho_lower_bound`).
    verification : repro_core.linsys.VerificationReport
        Independent check of (22) over all original pairs.
    attempts : tuple of SolverAttempt
        Every solver call made.
    """

    rho: float
    P: np.ndarray = field(repr=False)
    Y: tuple = field(repr=False)
    L: tuple = field(repr=False)
    solver: str
    status: str
    solve_time: float
    build_time: float
    pairs: str
    share_gains: str
    n_gains: int
    n_lmis: int
    gain_index: tuple = field(repr=False)
    output_group: tuple = field(repr=False)
    rho_lower_bound: float
    verification: VerificationReport = field(repr=False)
    attempts: tuple = field(repr=False, default=())


def rho_lower_bound(H_bar, Q) -> float:
    """Lower bound ``lambda_max(H^T Q H)`` on any rho satisfying (22).

    From (22): the principal submatrix of block rows 2 and 4 gives
    ``H^T P H <= rho I``; that of rows 1 and 4 gives
    ``Q - P + X^T P^{-1} X <= 0``, hence ``P >= Q``.  So
    ``rho >= lambda_max(H^T P H) >= lambda_max(H^T Q H)``.  Physically the
    disturbance v(t) reaches e(t+1) through H unfiltered.  With Q = I and H
    with orthonormal columns (as H_bar of (11)) the bound is 1, and it is
    attained when A_bar = 0 (then L = 0, P = Q is optimal).

    Parameters
    ----------
    H_bar : (n, nv) array_like
    Q : (n, n) array_like

    Returns
    -------
    float
    """
    H = np.asarray(H_bar, float)
    Qm = np.asarray(Q, float)
    if H.ndim != 2 or Qm.ndim != 2 or Qm.shape != (H.shape[0], H.shape[0]):
        raise ValueError(f"Q: expected shape ({H.shape[0]}, {H.shape[0]}) matching H_bar rows, "
                         f"got {Qm.shape}")
    M = H.T @ symmetrize(Qm) @ H
    return float(np.linalg.eigvalsh(symmetrize(M))[-1])


def design_theorem1(
    A_bar,
    H_bar,
    C_bars,
    Q,
    *,
    pairs: str = "all",
    solver: str | Sequence[str] | None = None,
    share_gains: bool | str = True,
    tol: float = DEFAULT_RTOL,
    p_margin: float = 1e-6,
    lmi_margin: float = 0.0,
    precheck: bool = True,
    solver_options: dict[str, dict[str, Any]] | None = None,
) -> Theorem1Result:
    """Optimal H-infinity fuzzy localization filter of Theorem 1, problem (23).

    Minimizes rho subject to LMI (22) and ``P >= p_margin I``, as one SDP,
    then maps the gains back to every original rule and verifies (22) for
    all original pairs with :func:`~nlos_repro.lmi.verify.verify_theorem1`.

    Parameters
    ----------
    A_bar : (n, n) array_like
        State matrix of (11), common to all rules.
    H_bar : (n, nv) array_like
        Disturbance matrix of (11).
    C_bars : sequence of (nz, n) array_like
        Output matrices C_1..C_J of the J rules of (11).
    Q : (n, n) array_like
        Symmetric positive semidefinite weight of (19).
    pairs : {"all", "relaxed"}, default "all"
        ``"all"``: Phi_ij <= 0 for every pair (i, j), as in (22) and Appendix B
        (70)-(75).  ``"relaxed"``: Phi_ii <= 0 and Phi_ij + Phi_ji <= 0 for
        i < j over the distinct rules (the standard double-sum relaxation of
        T-S fuzzy observer design; the brief attributes it to Tuan et al. 2001,
        it is more often credited to Tanaka, Ikeda & Wang 1998).  It is
        sufficient for (19) because the weighted error dynamics give
        ``sum_ij a_i a_j Phi_ij = sum_i a_i^2 Phi_ii + sum_{i<j} a_i a_j
        (Phi_ij + Phi_ji)``, and it is implied by ``"all"``, so its rho* is
        never larger.  This option is beyond the paper.
    solver : str or sequence of str, optional
        None (default): try the solvers of
        :data:`nlos_repro.lmi.solvers.DEFAULT_ORDER` (SDPA, CLARABEL, CVXOPT,
        SCS; installed ones only) until one returns a point that passes
        verification.  A string: only that solver.  A sequence: those, in order.
    share_gains : {True, "output", False}, default True
        How many gain variables the SDP uses; all choices give the same rho*
        (proof below), they differ only in size.

        * True: the most sharing that is without loss of generality -- a single
          gain common to all rules for ``pairs="all"`` (one LMI per *distinct*
          C_j), one gain per distinct C_j for ``pairs="relaxed"``.
        * ``"output"``: one gain per distinct C_j (for ``"all"``: Jd^2 LMIs for
          Jd distinct outputs, e.g. 81 instead of 729).
        * False: one gain per rule, every pair of original rules (the literal
          formulation of (22): J^2 LMIs, or J(J+1)/2 for ``"relaxed"``).
    tol : float, default 1e-7
        Relative tolerance of the verification (see :mod:`nlos_repro.lmi.verify`).
    p_margin : float, default 1e-6
        Strict-positivity margin, ``P >= p_margin I`` (absolute).  Inactive
        whenever Q > 0, since (22) implies P >= Q; it keeps P invertible for
        L = P^{-1} Y when Q is singular.
    lmi_margin : float, default 0.0
        Impose ``Phi <= -lmi_margin I`` instead of ``Phi <= 0``.
    precheck : bool, default True
        Before solving, look for an eigenvalue z of A_bar that some C_j cannot
        observe (:func:`~nlos_repro.lmi.verify.rule_unobservable_modes`) with
        ``|z| > 1``, or ``|z| = 1`` and Q weighting it.  Such a mode proves (22)
        infeasible (for the (j, j) block, (70) gives
        ``x^H Q x + (|z|^2 - 1) x^H P x <= 0``), and
        :class:`~nlos_repro.lmi.verify.LMIInfeasibleError` is raised without
        calling a solver.  With False the solver has to find out.
    solver_options : dict, optional
        Per-solver keyword arguments, e.g. ``{"SCS": {"eps_abs": 1e-9}}``.

    Returns
    -------
    Theorem1Result

    Raises
    ------
    ValueError
        Bad input: wrong dimensions, empty ``C_bars``, non-finite entries,
        non-symmetric or non-PSD ``Q``, unknown ``pairs``/``share_gains``.
    LMIInfeasibleError
        The precheck proves infeasibility, or a solver reports it (the message
        names the unobservable modes of A_bar, if any, and the failing pair).
    LMIVerificationError
        Solvers returned points (even with status ``optimal``) but none passes
        the independent check; carries the worst pair and its eigenvalue.
    LMISolverError
        No solver returned a point.

    Notes
    -----
    *Gain sharing is without loss of generality.*  Write Phi(Y, C) for the
    block (22) with Y_i = Y and C_j = C; for fixed (P, rho) it is affine in Y.

    1. ``pairs="all"``: because A_bar and H_bar are common to all rules, the
       constraints that involve Y_i are ``{Phi(Y_i, C_j) <= 0 : j = 1..J}`` --
       the same set for every i.  If (P, rho, Y_1, ..., Y_J) is feasible so is
       (P, rho, Y_1, ..., Y_1): a single gain is optimal, and identical C_j give
       identical constraints, so only the distinct C_j are imposed.  Hence the
       optimal Theorem 1 filter may be taken *linear* (one Luenberger gain);
       the fuzzy rules only enter through the set of C_j it must tolerate.
    2. Rules with identical C_i (any ``pairs``): replacing their Y_i by the
       group average keeps every condition -- Phi(Ybar, C_i) is the average of
       feasible blocks, and each cross condition
       Phi(Ybar, C_m) + Phi(Y_m, C_i) is the average of feasible ones -- so one
       gain per distinct C_i loses nothing, and the conditions among duplicates
       reduce to those of the distinct rules.

    The tests check numerically that the three ``share_gains`` levels give the
    same rho*.  They differ in cost: on the Section V system of notebook 02
    ``benchmarks/bench_theorem1.py`` measured the default (9 LMIs) about 16 times
    faster than ``"output"`` (81 LMIs) and 144 times faster than ``False``
    (729 LMIs) under steady load (its docstring gives the runs and the caveats).  If A_bar or H_bar varied with the rule, only item 2 would hold
    (with "identical" meaning identical (A_i, H_i, C_i)); this function
    requires them common, as in (11).
    """
    A, H, Cs, Qm = validate_system(A_bar, H_bar, C_bars, Q)
    pairs = check_pairs(pairs)
    tol = check_tol(tol, "tol")
    level = _check_share(share_gains)
    p_margin = _check_nonneg(p_margin, "p_margin")
    lmi_margin = _check_nonneg(lmi_margin, "lmi_margin")
    solver_list = _check_solver(solver)
    n, nv, nz, J = A.shape[0], H.shape[1], Cs[0].shape[0], len(Cs)

    modes = rule_unobservable_modes(A, Cs, Qm)
    q_scale = float(np.max(np.abs(Qm)))
    blocking = [m for m in modes if m.blocks_theorem1(q_scale)]
    if precheck and blocking:
        m = blocking[0]
        j = m.rules[0]
        raise LMIInfeasibleError(
            f"LMI (22) is infeasible: block (i, j) = ({j}, {j}) cannot hold for any P > 0, Y_{j}. "
            + m.describe()
            + " By the Schur complement (70) the block needs x^H Q x + (|z|^2 - 1) x^H P x <= 0 "
            "for that eigenvector x, which fails"
            + (" because Q weights x." if m.modulus <= 1 + 1e-9 else " because |z| > 1.")
            + _other_modes(blocking[1:]),
            modes=modes, pair=(j, j), eigenvalue=m.eigenvalue,
        )

    t0 = time.perf_counter()
    reps, group = group_identical(Cs)
    if level == "auto":
        level = "common" if pairs == "all" else "output"
    if level == "common":
        gain_index = np.zeros(J, dtype=int)
        units_c = list(reps)  # C representatives that each gain must satisfy
        unit_gain = [0] * len(reps)
        n_gains = 1
    elif level == "output":
        gain_index = group.copy()
        units_c = list(reps)
        unit_gain = list(range(len(reps)))
        n_gains = len(reps)
    else:
        gain_index = np.arange(J)
        units_c = list(range(J))
        unit_gain = list(range(J))
        n_gains = J

    P = cp.Variable((n, n), symmetric=True, name="P")
    rho = cp.Variable(name="rho")
    Yv = [cp.Variable((n, nz), name=f"Y{g}") for g in range(n_gains)]
    N = 2 * n + nv + nz
    neg = -lmi_margin * np.eye(N)
    cons = [P >> p_margin * np.eye(n)]

    def phi(Y, C):  # the block (22) of gain Y and output C, in the unknowns
        return theorem1_block(A, H, C, Qm, P, Y, rho, alg=CVXPY)

    U = len(units_c)
    if pairs == "all":
        seen = set()
        for u in range(U):
            for v in range(U):
                key = (unit_gain[u], units_c[v])
                if level != "none" and key in seen:
                    continue
                seen.add(key)
                cons.append(phi(Yv[unit_gain[u]], Cs[units_c[v]]) << neg)
    else:
        for u in range(U):
            cons.append(phi(Yv[unit_gain[u]], Cs[units_c[u]]) << neg)
            for v in range(u + 1, U):
                cons.append(
                    phi(Yv[unit_gain[u]], Cs[units_c[v]])
                    + phi(Yv[unit_gain[v]], Cs[units_c[u]])
                    << neg
                )
    problem = cp.Problem(cp.Minimize(rho), cons)
    n_lmis = len(cons) - 1
    build_time = time.perf_counter() - t0

    def accept(prob):
        if P.value is None or rho.value is None or any(Y.value is None for Y in Yv):
            return False, "solver returned no primal values", None
        Pv = symmetrize(P.value)
        Ygv = [np.array(Y.value, dtype=float) for Y in Yv]
        try:
            Lg = [np.linalg.solve(Pv, Yg) for Yg in Ygv]
        except np.linalg.LinAlgError:
            return False, "P is singular", None
        Lr = [Lg[gain_index[i]] for i in range(J)]
        try:
            rep = verify_theorem1(A, H, Cs, Qm, Pv, Lr, float(rho.value), pairs, tol)
        except ValueError as exc:
            return False, f"solution not checkable: {exc}", None
        return rep.passed, rep.message, (Pv, Ygv, Lg, float(rho.value), rep)

    outcome = solve_sdp(problem, preferred=solver_list, fallback=solver_list is None,
                        accept=accept, solver_options=solver_options)
    if not outcome.success:
        _raise_failure(outcome.attempts, modes, blocking, pairs)

    Pv, Ygv, Lg, rv, rep = outcome.payload
    acc = outcome.attempts[-1]
    Y_rules = tuple(_ro(Ygv[gain_index[i]]) for i in range(J))
    L_rules = tuple(_ro(Lg[gain_index[i]]) for i in range(J))
    return Theorem1Result(
        rho=rv, P=_ro(Pv), Y=Y_rules, L=L_rules, solver=outcome.solver, status=outcome.status,
        solve_time=acc.wall_time, build_time=build_time, pairs=pairs, share_gains=level,
        n_gains=n_gains, n_lmis=n_lmis, gain_index=tuple(int(g) for g in gain_index),
        output_group=tuple(int(g) for g in group), rho_lower_bound=rho_lower_bound(H, Qm),
        verification=rep, attempts=outcome.attempts,
    )


# ----------------------------------------------------------------------------- private


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _check_share(share_gains) -> str:
    try:
        level = _SHARE.get(share_gains) if isinstance(share_gains, (bool, str)) else None
    except TypeError:
        level = None
    if level is None:
        raise ValueError(f"share_gains: must be True, False or 'output', got {share_gains!r}")
    return level


def _check_nonneg(x, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a non-negative float, got {x!r}") from None
    if not (np.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name}: must be non-negative and finite, got {x!r}")
    return v


def _check_solver(solver):
    if solver is None:
        return None
    if isinstance(solver, str):
        if not solver:
            raise ValueError("solver: must be a non-empty solver name")
        return _check_installed((solver.upper(),))
    try:
        names = tuple(solver)
    except TypeError:
        raise ValueError(f"solver: must be None, a name or a sequence of names, got {solver!r}") from None
    if not names or not all(isinstance(s, str) and s for s in names):
        raise ValueError(f"solver: must be a non-empty sequence of solver names, got {solver!r}")
    return _check_installed(tuple(s.upper() for s in names))


def _check_installed(names: tuple[str, ...]) -> tuple[str, ...]:
    installed = set(cp.installed_solvers())
    if not any(s in installed for s in names):
        raise ValueError(f"solver: none of {list(names)} is installed (cvxpy has {sorted(installed)})")
    return names


def _other_modes(modes) -> str:
    if not modes:
        return ""
    return " Other blocking modes: " + " ".join(m.describe() for m in modes)


def _attempts_summary(attempts: Sequence[SolverAttempt]) -> str:
    parts = []
    for a in attempts:
        s = f"{a.solver}: {a.status} ({a.wall_time:.2f} s)"
        if a.error:
            s += f" {a.error[:120]}"
        elif a.reason and a.status in ("optimal", "optimal_inaccurate"):
            s += " -> verification " + a.reason
        parts.append(s)
    return "; ".join(parts)


def _raise_failure(attempts, modes, blocking, pairs):
    summary = _attempts_summary(attempts)
    mode_txt = ""
    if modes:
        shown = blocking or [m for m in modes if m.undetectable] or list(modes)
        mode_txt = " Diagnosis: " + " ".join(m.describe() for m in shown[:3])
    reports = [a.payload[4] for a in attempts if a.payload is not None]
    infeasible = any(a.status in ("infeasible", "infeasible_inaccurate") for a in attempts)
    if infeasible:
        pair = None
        eig = None
        if blocking:
            pair = (blocking[0].rules[0],) * 2
            eig = blocking[0].eigenvalue
        raise LMIInfeasibleError(
            f"LMI (22) ({pairs} pairs) reported infeasible. Solvers: {summary}.{mode_txt}",
            modes=modes, pair=pair, eigenvalue=eig, attempts=attempts,
        )
    if reports:
        best = min(reports, key=lambda r: (r.worst_rel, -r.min_eig_P))
        if best.worst_rel > best.rtol:
            what = (f"worst block (i, j) = {best.worst_pair} has lambda_max = "
                    f"{best.worst_eig:.3e} > {best.threshold:.3e} (tol {best.rtol:g} relative)")
        else:
            what = f"P is not positive definite (min eig {best.min_eig_P:.3e})"
        raise LMIVerificationError(
            f"no solver point satisfies LMI (22) ({pairs} pairs): {what}. "
            f"Solvers: {summary}.{mode_txt}",
            report=best, attempts=attempts,
        )
    raise LMISolverError(f"no solver returned a point for LMI (22). Solvers: {summary}.{mode_txt}",
                         modes=modes, attempts=attempts)
