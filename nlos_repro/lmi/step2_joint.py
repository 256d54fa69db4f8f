"""Step 2 of Theorem 2 with P1 an unknown: (43) in Schur form, jointly in P1, P2, P3, M_g and rho.

The two-step design fixes P1 at the Step 1 (49) solution and then solves Step 2 for P2, P3, the
observer gains and rho. Once the controller gains K are fixed, nothing forces P1 to stay at Step
1's value: in the Schur form of (43) (:func:`nlos_repro.lmi.problems.step2_exact_blocks`) every
product is ``P1 @ constant`` or ``P3 @ constant - M_g @ constant``, so the blocks stay linear when
P1 is an unknown too. This is a relaxation of the two-step design (Step 1's P1 is one feasible
P1, so rho can only go down) that keeps its structure (P_bar = diag(P1, P2, P3), the gains
K of Step 1, one common quadratic Lyapunov function): the certificate has the same format. For the
pair (controller combination c, observer combination o of gain group g)::

    [[-P_z + Q_z + F^T R F, 0,       (P_z A_z)^T],
     [0,                    -rho I,  (P_z H_z)^T],      <= -margin I,   P_z = diag(P1, P3),
     [P_z A_z,              P_z H_z, -P_z       ]]

with A_z = [[A11, A13], [0, A_o - L_g C_o]], H_z = [H1; H_o - L_g N_o], M_g = P3 L_g and the
reference-model block of :func:`nlos_repro.lmi.problems.reference_block`. The solution is checked
independently by the caller (eigenvalues of the assembled (43) blocks, the ``accept`` hook).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.linalg

from repro_core.linsys import VerificationReport, symmetrize

from .problems import CVXPY, as_controller_combinations, as_observer_combinations, reference_block
from .solvers import solve_sdp
from .verify import LMIInfeasibleError, LMIVerificationError

__all__ = ["JointStep2Result", "step2_joint_blocks", "design_step2_joint"]


@dataclass(frozen=True)
class JointStep2Result:
    """Step 2 with P1 an unknown.

    Attributes
    ----------
    rho : float
    P1, P2, P3 : numpy.ndarray
    M, L : tuple of numpy.ndarray        one per observer gain group, L_g = P3^{-1} M_g
    solver, status : str
    solve_time, build_time : float       wall seconds (cvxpy compilation is inside solve_time)
    n_lmis : int                         LMI blocks (the reference block included)
    attempts : tuple
    """

    rho: float
    P1: np.ndarray = field(repr=False)
    P2: np.ndarray = field(repr=False)
    P3: np.ndarray = field(repr=False)
    M: tuple = field(repr=False)
    L: tuple = field(repr=False)
    solver: str = ""
    status: str = ""
    solve_time: float = 0.0
    build_time: float = 0.0
    n_lmis: int = 0
    attempts: tuple = field(repr=False, default=())
    method: str = "exact, P1 free"


def step2_joint_blocks(ctrl, obs, Q1, Q2, R, A_r, B_r, P1, P2, P3, M, rho, *, alg=CVXPY) -> list:
    """The blocks of Step 2 in Schur form with P1 an unknown (see the module docstring).

    Parameters
    ----------
    ctrl, obs : sequences of ControllerCombination, ObserverCombination (or dicts with their keys)
    Q1, Q2, R, A_r, B_r : arrays
    P1, P2, P3, rho : unknowns (cvxpy) ; M : unknowns per gain group (indexable by g)
    alg : Algebra

    Returns
    -------
    list of (str, block)
        ``"reference block"``, then ``"(43) ctrl k obs o"`` for every pair of the same gain group.
    """
    ctrl, obs = as_controller_combinations(ctrl), as_observer_combinations(obs)
    Q1, Q2, R = (np.asarray(X_, float) for X_ in (Q1, Q2, R))
    n1, no, nv = Q1.shape[0], obs[0].A.shape[0], obs[0].H.shape[1]
    Z = np.zeros
    out = [("reference block", reference_block(A_r, B_r, P2, rho, alg=alg))]
    Qz = scipy.linalg.block_diag(Q1, Q2)
    Pz = alg.bmat([[P1, Z((n1, no))], [Z((no, n1)), P3]])
    for k, c in enumerate(ctrl):
        F = np.hstack([c.F1, c.F3])
        W = symmetrize(Qz + F.T @ R @ F)
        top = W - Pz
        P1A = alg.bmat([[P1 @ c.A11, P1 @ c.A13]])
        P1H = P1 @ c.H1
        for kk, o in enumerate(obs):
            if c.g is not None and o.g != c.g:
                continue
            PA = alg.bmat([[P1A], [alg.bmat([[Z((no, n1)), P3 @ o.A - M[o.g] @ o.C]])]])
            PH = alg.bmat([[P1H], [P3 @ o.H - M[o.g] @ o.N]])
            out.append((f"(43) ctrl {k} obs {kk}", alg.bmat([
                [top, Z((n1 + no, nv)), alg.T(PA)],
                [Z((nv, n1 + no)), -rho * np.eye(nv), alg.T(PH)],
                [PA, PH, -Pz]])))
    return out


def design_step2_joint(ctrl, obs, Q1, Q2, R, A_r, B_r, *, n_obs_gains=None, p_floor=1e-9, solver="SDPA",
                       margin=1e-6, p2_weight=1e-3, accept=None) -> JointStep2Result:
    """Solve Step 2 with P1 an unknown (the controller gains fixed in ``ctrl``).

    Parameters
    ----------
    ctrl, obs : sequences of combinations, as for :func:`nlos_repro.lmi.theorem2.design_step2`
    Q1, Q2, R, A_r, B_r : arrays
    n_obs_gains : int, optional
        Number of observer gain groups (default 1 + max g).
    p_floor : float
        P1, P2, P3 >= p_floor I.
    solver : str or sequence
        No fallback (the alternatives take minutes on these problems).
    margin : float
        Every block ``<= -margin I`` (as in the two-step Step 2).
    p2_weight : float
        Objective ``rho + p2_weight trace(P2)`` (as in the two-step Step 2).
    accept : callable, optional
        ``accept(P1, L_list, P2, P3, rho) -> (ok, reason, payload)``, the independent check.

    Returns
    -------
    JointStep2Result

    Raises
    ------
    LMIInfeasibleError, LMIVerificationError
    """
    ctrl, obs = as_controller_combinations(ctrl), as_observer_combinations(obs)
    if not ctrl or not obs:
        raise ValueError("ctrl, obs: need at least one combination each")
    n1, no, nz = ctrl[0].A11.shape[0], obs[0].A.shape[0], obs[0].C.shape[0]
    G = 1 + max(o.g for o in obs) if n_obs_gains is None else int(n_obs_gains)
    t_build = time.perf_counter()
    P1 = cp.Variable((n1, n1), symmetric=True, name="P1")
    P2 = cp.Variable(np.shape(A_r), symmetric=True, name="P2")
    P3 = cp.Variable((no, no), symmetric=True, name="P3")
    M = [cp.Variable((no, nz), name=f"M{g}") for g in range(G)]
    rho = cp.Variable(name="rho")
    cons = [P1 >> p_floor * np.eye(n1), P2 >> p_floor * np.eye(np.shape(A_r)[0]), P3 >> p_floor * np.eye(no)]
    blocks = step2_joint_blocks(ctrl, obs, Q1, Q2, R, A_r, B_r, P1, P2, P3, M, rho)
    for _, B in blocks:
        S = 0.5 * (B + B.T)
        cons.append(S << -margin * np.eye(S.shape[0]))
    prob = cp.Problem(cp.Minimize(rho + p2_weight * cp.trace(P2)), cons)
    build = time.perf_counter() - t_build

    def hook(_prob):
        if P3.value is None or P1.value is None:
            return False, "no point", None
        P1_, P3_ = symmetrize(P1.value), symmetrize(P3.value)
        if min(np.linalg.eigvalsh(P1_)[0], np.linalg.eigvalsh(P3_)[0]) <= 0:
            return False, "P1 or P3 not positive definite", None
        L_ = [np.linalg.solve(P3_, np.asarray(m.value, float)) for m in M]
        return accept(P1_, L_, symmetrize(P2.value), P3_, float(rho.value))

    t0 = time.perf_counter()
    outcome = solve_sdp(prob, preferred=solver, fallback=False, accept=None if accept is None else hook)
    wall = time.perf_counter() - t0
    if not outcome.success:
        bad = [a for a in outcome.attempts if a.status in ("optimal", "optimal_inaccurate")]
        if bad and accept is not None and isinstance(bad[-1].payload, VerificationReport):
            raise LMIVerificationError(f"Step 2 (P1 free): {bad[-1].solver} said {bad[-1].status!r} but the point "
                                       f"fails the check: {bad[-1].reason}", report=bad[-1].payload,
                                       attempts=outcome.attempts)
        raise LMIInfeasibleError(f"Step 2 (P1 free): no solver returned an accepted point; attempts "
                                 f"{[(a.solver, a.status, a.reason) for a in outcome.attempts]}", attempts=outcome.attempts)
    P3v = symmetrize(P3.value)
    Mv = tuple(np.asarray(m.value, float) for m in M)
    return JointStep2Result(float(rho.value), symmetrize(P1.value), symmetrize(P2.value), P3v, Mv,
                            tuple(np.linalg.solve(P3v, m) for m in Mv), outcome.solver, outcome.status, wall, build,
                            len(blocks), outcome.attempts)
