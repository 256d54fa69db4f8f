"""Infeasibility certificates of LMI systems, and their independent check with numpy.

An LMI system is a list of blocks, each affine in the unknowns ``x in R^n``::

    F_k(x) = F0_k + sum_i x_i F_ki  <=  -m_k I        (k = 1..K, margins m_k >= 0)

(:class:`AffineLMI`; ``x`` stacks the free entries of the matrix unknowns, the upper triangle
of each symmetric one).

Certificate (theorem of alternatives)
-------------------------------------
A set of matrices ``Z_k >= 0``, not all zero, gives for every x::

    sum_k tr((F_k(x) + m_k I) Z_k) = c + r . x,
    c = sum_k tr(F0_k Z_k) + m_k tr(Z_k),      r_i = sum_k tr(F_ki Z_k).

If x solves the system, the left side is ``<= 0``.  So with ``c > 0``:

* if ``r = 0`` (exactly) the system has no solution at all (a Farkas certificate);
* in floating point ``r`` is small but not zero; then no solution has
  ``||x||_2 < c / ||r||_2`` (the *radius* of the certificate), and every x violates some
  block by at least ``(c - ||r||_2 ||x||_2) / sum_k tr(Z_k)`` (the *certified violation*).

With ``c = 0`` and ``r = 0`` the certificate proves that no x satisfies the system with any
margin ``m > 0`` (the strict LMI is infeasible) while the non-strict one may still be
feasible on the boundary (e.g. W_1 = 0 in (49)).

:func:`check_certificate` evaluates c, r and the eigenvalues of every Z_k with numpy only
(the PSD part of each Z_k, formed in floating point, is used; the most negative eigenvalue
of the Z_k as given is reported relative to their largest), and c must exceed the bound
``sum_k (s_k^2 + 64) * eps * (||F0_k||_F ||Z_k||_F + m_k tr Z_k)`` on the floating-point error
of the sums that form it (s_k the block size, eps the machine epsilon).  A certificate may use
any subset of the blocks (Z_k = 0 for the others): infeasibility of a subset implies
infeasibility of the system.

Certificates come from two sources: a solver (:func:`farkas_certificate`: the multipliers of
the least-violation problem ``min t, F_k(x) + m_k I <= t I``, whose dual is the SDP ``max c``
over ``Z_k >= 0, r = 0, sum tr Z_k = 1``), or a structural argument evaluated
numerically (:func:`step1_pbh_certificate` for (49) with an uncontrollable unit mode,
:func:`step2_pbh_certificate` for (53)-(55) with an (almost) unobservable mode of modulus
``>= 1/sqrt(2)``).  Either way the check is the same.  The solver gets the primal (n + 1
unknowns) rather than the certificate SDP itself: on the paper's Step 2 (1621 unknowns, 45
blocks up to 46 x 46) the SDPA process solving the certificate SDP (all Z_k as unknowns) grew
past 7 GB in 4 minutes before it was stopped, whereas the primal took 20-40 s in 0.5 GB
(measured on the reproduction machine).

A point is checked by :func:`verify_point`: ``lambda_max(F_k(x)) + m_k <= rtol *
max(1, ||F_k(x)||_2)`` for every block (the tolerance rule of :mod:`nlos_repro.lmi.verify`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.sparse as sps

from repro_core.linsys import VerificationReport, block_report, symmetrize

from .problems import (CVXPY, NUMPY, as_controller_combinations, as_observer_combinations, step1_blocks,
                       step2_paper_blocks)
from .solvers import solve_sdp
from .verify import DEFAULT_RTOL

__all__ = [
    "AffineLMI",
    "CertificateCheck",
    "FarkasRun",
    "FeasibilityRun",
    "VariableLayout",
    "affine_lmi",
    "certified_violation_at",
    "check_certificate",
    "farkas_certificate",
    "solve_feasibility",
    "step1_pbh_certificate",
    "step1_system",
    "step2_paper_system",
    "step2_pbh_certificate",
    "verify_point",
]

_EPS = np.finfo(float).eps


# ----------------------------------------------------------------------------- layout


class VariableLayout:
    """Matrix unknowns packed in one vector x (symmetric ones by their upper triangle).

    Parameters
    ----------
    specs : sequence of (str, (int, int), bool)
        ``(name, shape, symmetric)`` per unknown, in packing order.
    """

    def __init__(self, specs):
        self.specs = []
        off = 0
        for name, shape, sym in specs:
            r, c = int(shape[0]), int(shape[1])
            if sym and r != c:
                raise ValueError(f"specs: symmetric unknown {name!r} must be square, got {shape}")
            size = r * (r + 1) // 2 if sym else r * c
            self.specs.append((name, (r, c), bool(sym), slice(off, off + size)))
            off += size
        self.n = off

    def unpack(self, X) -> dict:
        """Matrices of a batch of vectors ``X`` (shape (b, n)): name -> array (b, r, c)."""
        X = np.atleast_2d(np.asarray(X, float))
        if X.shape[1] != self.n:
            raise ValueError(f"X: expected {self.n} columns, got {X.shape[1]}")
        out = {}
        b = X.shape[0]
        for name, (r, c), sym, sl in self.specs:
            v = X[:, sl]
            if sym:
                M = np.zeros((b, r, r))
                iu = np.triu_indices(r)
                M[:, iu[0], iu[1]] = v
                M[:, iu[1], iu[0]] = v
            else:
                M = v.reshape(b, r, c)
            out[name] = M
        return out

    def slice_of(self, name) -> slice:
        """The entries of x that hold unknown ``name``."""
        for n_, _, _, sl in self.specs:
            if n_ == name:
                return sl
        raise ValueError(f"name: no unknown {name!r}")


@dataclass(frozen=True)
class AffineLMI:
    """Blocks ``F_k(x) = F0_k + sum_i x_i F_ki <= -m_k I`` (see the module docstring).

    Attributes
    ----------
    labels : tuple
        One label per block (e.g. ``"(53) obs 4"``).
    F0 : tuple of numpy.ndarray
        Constant parts, symmetric (s_k, s_k).
    F : tuple of scipy.sparse.csr_matrix
        Coefficients, shape (s_k * s_k, n): column i is ``F_ki`` flattened (symmetric).
    margins : tuple of float
    layout : VariableLayout
    """

    labels: tuple
    F0: tuple = field(repr=False)
    F: tuple = field(repr=False)
    margins: tuple
    layout: VariableLayout = field(repr=False)

    @property
    def n_vars(self) -> int:
        """Number of scalar unknowns n."""
        return self.layout.n

    @property
    def sizes(self) -> tuple:
        """Block sizes s_k."""
        return tuple(f.shape[0] for f in self.F0)

    def blocks(self, x) -> list:
        """``F_k(x)`` for one vector x (numpy)."""
        x = np.asarray(x, float).ravel()
        if x.size != self.n_vars:
            raise ValueError(f"x: expected {self.n_vars} entries, got {x.size}")
        out = []
        for F0, F in zip(self.F0, self.F):
            s = F0.shape[0]
            M = F0 + (F @ x).reshape(s, s)
            out.append(symmetrize(M))
        return out

    def subset(self, keep: Sequence[int]) -> AffineLMI:
        """The system made of the blocks ``keep`` only."""
        keep = [int(k) for k in keep]
        return AffineLMI(tuple(self.labels[k] for k in keep), tuple(self.F0[k] for k in keep),
                         tuple(self.F[k] for k in keep), tuple(self.margins[k] for k in keep), self.layout)


def affine_lmi(fun: Callable[[dict], list], layout: VariableLayout, labels, margins, *, chunk=256) -> AffineLMI:
    """Tabulate an affine block function into an :class:`AffineLMI`.

    Parameters
    ----------
    fun : callable
        ``fun(vars) -> list of arrays (b, s_k, s_k)`` where ``vars`` maps each unknown's name
        to a batch of matrices (b, r, c); must be affine in the unknowns (it is evaluated at 0
        and at the unit vectors).
    layout : VariableLayout
    labels : sequence
        One per block returned by ``fun``.
    margins : float or sequence of float
    chunk : int
        Unit vectors evaluated per call.

    Returns
    -------
    AffineLMI
    """
    n = layout.n
    base = [np.asarray(b, float)[0] for b in fun(layout.unpack(np.zeros((1, n))))]
    labels = tuple(labels)
    if len(labels) != len(base):
        raise ValueError(f"labels: {len(labels)} labels for {len(base)} blocks")
    margins = (tuple(float(margins) for _ in base) if np.isscalar(margins) else tuple(float(m) for m in margins))
    if len(margins) != len(base) or any(m < 0 for m in margins):
        raise ValueError("margins: need one margin >= 0 per block")
    cols = [[] for _ in base]
    for s in range(0, n, chunk):
        idx = np.arange(s, min(n, s + chunk))
        X = np.zeros((idx.size, n))
        X[np.arange(idx.size), idx] = 1.0
        out = fun(layout.unpack(X))
        for k, (b0, bk) in enumerate(zip(base, out)):
            D = np.asarray(bk, float) - b0
            D = symmetrize(D)
            cols[k].append(sps.csc_matrix(D.reshape(idx.size, -1).T))
    F = tuple(sps.hstack(c).tocsr() for c in cols)
    F0 = tuple(symmetrize(b) for b in base)
    return AffineLMI(labels, F0, F, margins, layout)


# ----------------------------------------------------------------------------- points


def verify_point(system: AffineLMI, x, *, rtol=DEFAULT_RTOL) -> VerificationReport:
    """Check ``F_k(x) <= -m_k I`` for every block: ``lambda_max + m_k <= rtol * max(1, ||F_k(x)||_2)``.

    Parameters
    ----------
    system : AffineLMI
    x : array_like, shape (n,)
    rtol : float

    Returns
    -------
    repro_core.linsys.VerificationReport
        One entry per block (labels of the system); ``min_eig_P`` is set to 1 (positivity of
        the unknowns is one of the blocks).
    """
    lam, nrm = [], []
    for M, m in zip(system.blocks(x), system.margins):
        ev = np.linalg.eigvalsh(M)
        lam.append(ev[-1] + m)
        nrm.append(np.abs(ev).max())
    return block_report(lam, nrm, list(system.labels), 1.0, rtol, "the LMI system")


@dataclass(frozen=True)
class FeasibilityRun:
    """One solver's answer on the primal system (its status exactly as cvxpy reports it).

    Attributes
    ----------
    solver, status : str
    x : numpy.ndarray or None
    report : VerificationReport or None
        :func:`verify_point` of x (if the solver returned one).
    wall_time : float
    error : str or None
    """

    solver: str
    status: str
    x: np.ndarray | None = field(repr=False)
    report: VerificationReport | None = field(repr=False)
    wall_time: float
    error: str | None = None


def solve_feasibility(system: AffineLMI, solver: str, *, rtol=DEFAULT_RTOL, solver_options=None) -> FeasibilityRun:
    """Solve the feasibility problem of ``system`` with one solver (no fallback).

    Parameters
    ----------
    system : AffineLMI
    solver : str
        cvxpy solver name.
    rtol : float
        Tolerance of :func:`verify_point` on the returned point.
    solver_options : dict, optional
        Passed to :func:`nlos_repro.lmi.solvers.solve_sdp`.

    Returns
    -------
    FeasibilityRun
    """
    x = cp.Variable(system.n_vars)
    cons = [-(M + m * np.eye(M.shape[0])) >> 0 for M, m in zip(_cvx_blocks(system, x), system.margins)]
    prob = cp.Problem(cp.Minimize(0), cons)
    t0 = time.perf_counter()
    out = solve_sdp(prob, preferred=solver, fallback=False, solver_options=solver_options)
    a = out.attempts[-1]
    xv = None if x.value is None or a.status not in ("optimal", "optimal_inaccurate") else np.asarray(x.value, float)
    rep = None if xv is None else verify_point(system, xv, rtol=rtol)
    return FeasibilityRun(a.solver, a.status, xv, rep, time.perf_counter() - t0, a.error)


# ----------------------------------------------------------------------------- certificates


@dataclass(frozen=True)
class CertificateCheck:
    """Outcome of :func:`check_certificate` (numpy only).

    Attributes
    ----------
    passed : bool
        ``c`` exceeds its rounding bound, and (if ``radius_min`` was given) the radius is at
        least ``radius_min``.
    value : float
        ``c = sum_k tr(F0_k Z_k) + m_k tr(Z_k)`` with the PSD parts of Z_k.
    value_bound : float
        Rounding bound that c must exceed.
    residual : float
        ``||r||_2``, ``r_i = sum_k tr(F_ki Z_k)``.
    residual_rel : float
        ``||r||_inf / (max_i ||F_.i||_F * ||Z||_F)`` (relative to the norms).
    radius : float
        ``c / ||r||_2`` (inf if r = 0): no solution with ``||x||_2`` below it.
    violation : float
        ``c / sum_k tr(Z_k)``: every x with ``||x|| << radius`` violates some block by about this.
    min_eig_rel : float
        Most negative eigenvalue of the Z_k as given, relative to ``max ||Z_k||_2`` (clipped
        before use).
    n_blocks : int
        Blocks with a non-zero Z_k.
    kind : str
        ``"infeasible"`` (c above its rounding bound), ``"no margin"`` (``|c|`` within the
        bound: no solution with a margin mu > 0 on every block and ``||x||_2 <
        mu * margin_radius``, i.e. the strict system is infeasible; the non-strict one may be
        feasible on the boundary) or ``"none"`` (c below minus the bound: not a certificate).
    margin_radius : float
        ``sum_k tr(Z_k) / ||r||_2`` (inf if r = 0).
    source : str
    message : str
    """

    passed: bool
    value: float
    value_bound: float
    residual: float
    residual_rel: float
    radius: float
    violation: float
    min_eig_rel: float
    n_blocks: int
    kind: str = "none"
    margin_radius: float = 0.0
    source: str = ""
    message: str = ""

    def as_dict(self) -> dict:
        """Plain dict for results files (inf radius as the string "inf")."""
        d = dict(self.__dict__)
        for key in ("radius", "margin_radius"):
            d[key] = "inf" if not np.isfinite(d[key]) else d[key]
        return d


def check_certificate(system: AffineLMI, Z: Sequence, *, radius_min=None, source="") -> CertificateCheck:
    """Check an infeasibility certificate of ``system`` with numpy only.

    Parameters
    ----------
    system : AffineLMI
    Z : sequence of (s_k, s_k) arrays or None
        One per block (None or zeros for blocks the certificate does not use).
    radius_min : float, optional
        Also require ``c / ||r||_2 >= radius_min``.
    source : str
        Where the certificate comes from (shown in the message).

    Returns
    -------
    CertificateCheck
    """
    if len(Z) != len(system.F0):
        raise ValueError(f"Z: need one matrix (or None) per block, got {len(Z)} for {len(system.F0)}")
    r = np.zeros(system.n_vars)
    c = 0.0
    bound = 0.0
    trZ = 0.0
    zmax = 0.0
    neg = 0.0
    fro2 = 0.0
    colmax = np.zeros(system.n_vars)
    used = 0
    for k, (F0, F, m) in enumerate(zip(system.F0, system.F, system.margins)):
        if Z[k] is None:
            continue
        Zk = np.asarray(Z[k], float)
        s = F0.shape[0]
        if Zk.shape != (s, s) or not np.all(np.isfinite(Zk)):
            raise ValueError(f"Z[{k}]: expected a finite ({s}, {s}) matrix, got shape {Zk.shape}")
        Zk = symmetrize(Zk)
        w, V = np.linalg.eigh(Zk)
        if not np.any(w > 0):
            continue
        used += 1
        zmax = max(zmax, float(np.abs(w).max()))
        neg = min(neg, float(w[0]))
        Zp = (V * np.clip(w, 0.0, None)) @ V.T
        fz = float(np.linalg.norm(Zp))
        fro2 += fz**2
        tz = float(np.trace(Zp))
        trZ += tz
        c += float(np.sum(F0 * Zp)) + m * tz
        bound += (s * s + 64) * _EPS * (float(np.linalg.norm(F0)) * fz + m * tz)
        r += F.T @ Zp.ravel()
        colmax = np.maximum(colmax, np.sqrt(np.asarray(F.multiply(F).sum(axis=0)).ravel()))
    if used == 0:
        raise ValueError("Z: every matrix is zero or negative semidefinite, not a certificate")
    res = float(np.linalg.norm(r))
    radius = float("inf") if res == 0 else (c / res if c > 0 else 0.0)
    scale = max(float(colmax.max()), 1e-300) * np.sqrt(fro2)
    res_rel = float(np.abs(r).max() / scale)
    ok = c > bound and (radius_min is None or radius >= radius_min)
    kind = "infeasible" if c > bound else ("no margin" if c >= -bound else "none")
    mrad = float("inf") if res == 0 else trZ / res
    viol = c / trZ if trZ > 0 else float("nan")
    msg = (f"{'passed' if ok else 'FAILED'} ({kind}): c = {c:.3e} (rounding bound {bound:.1e}), ||r|| = {res:.1e} "
           f"(relative {res_rel:.1e}), radius c/||r|| = {radius:.3g}, certified violation c/tr Z = {viol:.3e}, "
           f"min eig Z / max |eig Z| = {neg / zmax if zmax else 0.0:.1e}, {used} blocks"
           + (f"; radius required >= {radius_min:g}" if radius_min is not None else "")
           + (f" [{source}]" if source else ""))
    if kind == "no margin":
        msg += f"; strict form: no solution with margin mu and ||x|| < mu * {mrad:.3g}"
    return CertificateCheck(bool(ok), c, bound, res, res_rel, radius, viol, neg / zmax if zmax else 0.0, used,
                            kind, mrad, source, msg)


def certified_violation_at(system: AffineLMI, Z: Sequence, x) -> float:
    """Lower bound, from a certificate, on how much the point x violates the system (numpy only).

    ``sum_k tr((F_k(x) + m_k I) Z_k) / sum_k tr(Z_k)`` with the PSD parts of the Z_k: it is at
    most ``max_k (lambda_max(F_k(x)) + m_k)``, so a positive value proves that x is not a
    solution, whatever its norm; a value <= 0 means the certificate says nothing about x
    (x lies beyond its radius).

    Parameters
    ----------
    system : AffineLMI
    Z : sequence of arrays or None
        One per block, as for :func:`check_certificate`.
    x : array_like, shape (n,)

    Returns
    -------
    float
    """
    if len(Z) != len(system.F0):
        raise ValueError(f"Z: need one matrix (or None) per block, got {len(Z)} for {len(system.F0)}")
    num = 0.0
    den = 0.0
    for Zk, M, m in zip(Z, system.blocks(x), system.margins):
        if Zk is None:
            continue
        Zk = symmetrize(np.asarray(Zk, float))
        w, V = np.linalg.eigh(Zk)
        Zp = (V * np.clip(w, 0.0, None)) @ V.T
        tz = float(np.trace(Zp))
        num += float(np.sum(M * Zp)) + m * tz
        den += tz
    if den <= 0:
        raise ValueError("Z: every matrix is zero or negative semidefinite, not a certificate")
    return num / den


@dataclass(frozen=True)
class FarkasRun:
    """A certificate computed by a solver (status exactly as reported) and its numpy check.

    Attributes
    ----------
    solver, status : str
    Z : tuple of numpy.ndarray or None
    check : CertificateCheck or None
    wall_time : float
    t : float or None
        The solver's least violation ``t*``.
    """

    solver: str
    status: str
    Z: tuple | None = field(repr=False)
    check: CertificateCheck | None
    wall_time: float
    t: float | None = None


def farkas_certificate(system: AffineLMI, solver: str, *, radius_min=None, t_lower=-1.0,
                       solver_options=None) -> FarkasRun:
    """A certificate from a solver: the dual of the least-violation problem, checked with numpy.

    The solver is given ``min t`` s.t. ``F_k(x) + m_k I <= t I`` for every block and
    ``t >= t_lower``; its Lagrange multipliers ``Z_k >= 0`` of the block constraints satisfy
    ``sum tr Z_k = 1``, ``r = 0`` and ``c = t*`` at an exact optimum (the certificate SDP
    ``max c`` is this problem's dual), so ``t* > 0`` means infeasible.  Only the primal, with
    n + 1 unknowns, is handed to the solver (the dual directly would give SDPA a Schur matrix
    of the size of all Z_k).  Whatever the solver's status, the multipliers it returns are
    checked by :func:`check_certificate`.

    Parameters
    ----------
    system : AffineLMI
    solver : str
    radius_min : float, optional
        Passed to :func:`check_certificate`.
    t_lower : float
        Lower bound on t (keeps the problem bounded when the system is feasible with room).
    solver_options : dict, optional

    Returns
    -------
    FarkasRun
        ``t`` holds the solver's least violation t*.
    """
    x = cp.Variable(system.n_vars)
    t = cp.Variable()
    cons = [t * np.eye(M.shape[0]) - (M + m * np.eye(M.shape[0])) >> 0
            for M, m in zip(_cvx_blocks(system, x), system.margins)]
    prob = cp.Problem(cp.Minimize(t), cons + [t >= t_lower])
    t0 = time.perf_counter()
    out = solve_sdp(prob, preferred=solver, fallback=False, solver_options=solver_options)
    a = out.attempts[-1]
    Zv = None
    chk = None
    tv = None if t.value is None else float(t.value)
    if a.status in ("optimal", "optimal_inaccurate") and all(c_.dual_value is not None for c_ in cons):
        Zv = tuple(np.asarray(c_.dual_value, float) for c_ in cons)
        try:
            chk = check_certificate(system, Zv, radius_min=radius_min, source=f"{a.solver} multipliers, {a.status}")
        except ValueError:
            chk = None
    return FarkasRun(a.solver, a.status, Zv, chk, time.perf_counter() - t0, tv)


# ----------------------------------------------------------------------------- the paper's systems


def step1_system(A_list, B_list, Q1, R, *, w_floor=0.0, lam=1.0, margin=0.0) -> AffineLMI:
    """(49) for every distinct (A_i, B_i) with one gain Y, and ``W1 >= w_floor I``.

    Unknowns ``W1`` (symmetric) and ``Y``; blocks ``w_floor I - W1 <= 0`` (label ``"W1 floor"``)
    and, per i, the matrix of (49) ``<= -margin I`` (label ``"(49) i"``)::

        [[-lam W1, Y^T, W1 Q1^{1/2}, (A_i W1 + B_i Y)^T],
         [Y, -R^{-1}, 0, 0], [Q1^{1/2} W1, 0, -I, 0], [A_i W1 + B_i Y, 0, 0, -W1]]

    Parameters
    ----------
    A_list, B_list : sequence of (n, n), (n, m) arrays
    Q1 : (n, n) PSD array
    R : (m, m) positive definite array
    w_floor, lam, margin : float

    Returns
    -------
    AffineLMI
    """
    A_list = [np.asarray(a, float) for a in A_list]
    B_list = [np.asarray(b, float) for b in B_list]
    if not A_list or len(A_list) != len(B_list):
        raise ValueError("A_list, B_list: need the same non-zero number of matrices")
    n, m = B_list[0].shape
    Q1 = np.asarray(Q1, float)
    wq, Vq = np.linalg.eigh(symmetrize(Q1))
    if wq[0] < -1e-12 * max(1.0, abs(wq[-1])):
        raise ValueError(f"Q1: must be positive semidefinite (smallest eigenvalue {wq[0]:.3g})")
    Qh = (Vq * np.sqrt(np.clip(wq, 0, None))) @ Vq.T
    Rinv = np.linalg.inv(np.asarray(R, float))
    if w_floor < 0:
        raise ValueError(f"w_floor: must be >= 0, got {w_floor!r}")
    layout = VariableLayout([("W1", (n, n), True), ("Y", (m, n), False)])
    pairs = [(i, 0) for i in range(len(A_list))]

    def fun(v):
        W = v["W1"]
        return [w_floor * np.eye(n) - W] + step1_blocks(A_list, B_list, Qh, Rinv, pairs, W, [v["Y"]], lam=lam, alg=NUMPY)

    labels = ["W1 floor"] + [f"(49) {i}" for i in range(len(A_list))]
    return affine_lmi(fun, layout, labels, [0.0] + [margin] * len(A_list))


def step2_paper_system(ctrl, obs, P1, Q1, Q2, R, A_r, B_r, *, n_obs_gains=None, p3_floor=1e-9,
                       margin=1e-6) -> AffineLMI:
    """(53)-(55) as :func:`nlos_repro.lmi.theorem2.design_step2` (``method="paper"``) poses them.

    Same arguments as ``design_step2``.  Unknowns P2, P3 (symmetric), M_g, R_g, S_g (symmetric)
    and rho; blocks ``p3_floor I - P3``, ``p3_floor I - P2`` (margin 0), the reference-model
    block, (53) per observer combination, (54) per gain group and (55) per controller
    combination and group (margin ``margin``).

    Returns
    -------
    AffineLMI
    """
    P1 = np.asarray(P1, float)
    ctrl, obs = as_controller_combinations(ctrl), as_observer_combinations(obs)
    no, nz = obs[0].A.shape[0], obs[0].C.shape[0]
    nv = obs[0].H.shape[1]
    nrs, nr = np.shape(A_r)[0], np.shape(B_r)[1]
    A_r, B_r = np.asarray(A_r, float), np.asarray(B_r, float)
    R = np.asarray(R, float)
    G = 1 + max(o.g for o in obs) if n_obs_gains is None else int(n_obs_gains)
    specs = [("P2", (nrs, nrs), True), ("P3", (no, no), True)]
    specs += [(f"M{g}", (no, nz), False) for g in range(G)]
    specs += [(f"R{g}", (no, no), True) for g in range(G)]
    specs += [(f"S{g}", (nv, nv), True) for g in range(G)]
    specs += [("rho", (1, 1), False)]
    layout = VariableLayout(specs)

    def fun(v):
        P2, P3, rho = v["P2"], v["P3"], v["rho"]
        blocks = step2_paper_blocks(ctrl, obs, P1, Q1, Q2, R, A_r, B_r, G, P2, P3, [v[f"M{g}"] for g in range(G)],
                                    [v[f"R{g}"] for g in range(G)], [v[f"S{g}"] for g in range(G)], rho, alg=NUMPY)
        return [p3_floor * np.eye(no) - P3, p3_floor * np.eye(nrs) - P2] + [blk for _, blk in blocks]

    zero = layout.unpack(np.zeros((1, layout.n)))
    labels = ["P3 floor", "P2 floor"] + [lab for lab, _ in step2_paper_blocks(
        ctrl, obs, P1, Q1, Q2, R, A_r, B_r, G, zero["P2"], zero["P3"], [zero[f"M{g}"] for g in range(G)],
        [zero[f"R{g}"] for g in range(G)], [zero[f"S{g}"] for g in range(G)], zero["rho"], alg=NUMPY)]
    margins = [0.0, 0.0] + [margin] * (len(labels) - 2)
    return affine_lmi(fun, layout, labels, margins)


# ----------------------------------------------------------------------------- structural certificates


def step1_pbh_certificate(system: AffineLMI, A_list, B_list, Q1, *, w_floor=0.0, rule=0, tol=1e-9):
    """Certificate of (49) from a left eigenvector w of A_i at z = 1 with ``w^T B_i = 0``.

    With ``v = [w; 0; eps Q1^{1/2} w; w]`` on the block of rule i and ``Z_floor = 2 eps q w w^T``
    (``Q1 w = q w``, ``eps = w_floor``), every unknown cancels (``w^T (A_i W + B_i Y) w =
    w^T W w``) and ``c = q eps^2 ||w||^2``: positive for every floor eps > 0, and 0 for eps = 0,
    where it still proves that no W1, Y satisfy (49) with a margin (the printed W1 > 0 with
    (46) <= 0 is impossible because (46) would require ``u^T (Q1 + K^T R K) u <= 0`` on the
    right eigenvector u of A_i + B_i K at z = 1).

    Parameters
    ----------
    system : AffineLMI
        From :func:`step1_system` (block 0 the floor, block 1 + i rule i).
    A_list, B_list, Q1 : arrays
        As given to :func:`step1_system`.
    w_floor : float
    rule : int
    tol : float
        Relative tolerance of the PBH test ``||w^T [A_i - I, B_i]|| <= tol * ||[A_i, B_i]||``.

    Returns
    -------
    (list of arrays or None, dict)
        Z per block (None where unused) and the PBH numbers ``pbh_residual_rel``, ``q``,
        ``q_residual_rel``; ``(None, info)`` if A_i has no such mode or w is not an
        eigenvector of Q1.
    """
    A = np.asarray(A_list[rule], float)
    B = np.asarray(B_list[rule], float)
    n, m = B.shape
    M = np.hstack([A - np.eye(n), B])
    U, _s, _Vt = np.linalg.svd(M)
    w = U[:, -1]
    scale = max(1.0, float(np.linalg.norm(np.hstack([A, B]), 2)))
    pbh = float(np.linalg.norm(w @ M) / scale)
    Q1 = np.asarray(Q1, float)
    q = float(w @ Q1 @ w)
    q_res = float(np.linalg.norm(Q1 @ w - q * w) / max(1.0, np.linalg.norm(Q1, 2)))
    info = {"pbh_residual_rel": pbh, "q": q, "q_residual_rel": q_res}
    if pbh > tol or q_res > tol or q <= 0:
        return None, info
    wq, Vq = np.linalg.eigh(symmetrize(Q1))
    Qh = (Vq * np.sqrt(np.clip(wq, 0, None))) @ Vq.T
    eps = float(w_floor)
    v = np.concatenate([w, np.zeros(m), eps * (Qh @ w), w])
    Z = [None] * len(system.F0)
    Z[1 + rule] = np.outer(v, v)
    if eps > 0:
        Z[0] = 2 * eps * q * np.outer(w, w)
    return Z, info


def step2_pbh_certificate(system: AffineLMI, ctrl, obs):
    """Certificate of (53)+(55) from an (almost) unobservable mode z of (A, C), |z| >= 1/sqrt(2).

    For an observer combination o of group g with a real unit vector u, ``A u ~ z u``,
    ``C u ~ 0`` (the smallest right singular vector of ``[z I - A; C]``), take on (53) of o
    ``Z = 2 [u; t u][u; t u]^T`` and on (55) of a controller combination of group g
    ``Z = e e^T`` with e = u in the observer-error rows, where ``t = z + sqrt(z^2 - 1/2)``
    solves ``2 t^2 - 4 t z + 1 = 0``: P3 and R_g cancel, rho and S_g do not appear, and
    ``c = u^T (A13^T P1 A13 + Q2 + F3^T R F3) u + margins > 0``.  What remains is the M_g
    coefficient ``-4 t (C u) u^T`` and a P3 coefficient from ``A u - z u``: zero for an exactly
    unobservable mode, otherwise the radius of the certificate is finite.
    The combination (o, mode) with the smallest ``||[zI - A; C] u||`` is used.

    Parameters
    ----------
    system : AffineLMI
        From :func:`step2_paper_system` with the same ``ctrl``, ``obs``.
    ctrl, obs : sequences of ControllerCombination, ObserverCombination (or dicts with their keys)

    Returns
    -------
    (list of arrays or None, dict)
        Z per block and ``z``, ``pbh_residual_rel`` (``||[zI - A; C]u|| / ||[A; C]||``), the
        observer combination and controller combination used; ``(None, info)`` if no real
        mode with |z| >= 1/sqrt(2) exists.
    """
    ctrl, obs = as_controller_combinations(ctrl), as_observer_combinations(obs)
    best = None
    for k, o in enumerate(obs):
        A, C = o.A, o.C
        no = A.shape[0]
        scale = max(1.0, float(np.linalg.norm(np.vstack([A, C]), 2)))
        for z in np.linalg.eigvals(A):
            if abs(z.imag) > 1e-12 or abs(z.real) < np.sqrt(0.5):
                continue
            zr = float(z.real)
            M = np.vstack([zr * np.eye(no) - A, C])
            _, s, Vt = np.linalg.svd(M)
            res = float(s[-1] / scale)
            if best is None or res < best[0]:
                best = (res, k, zr, Vt[-1])
    if best is None:
        return None, {"z": None, "pbh_residual_rel": None}
    res, k, z, u = best
    g = obs[k].g
    lab = list(system.labels)
    i53 = lab.index(f"(53) obs {k}")
    j = next(i for i, c in enumerate(ctrl) if c.g in (None, g))
    i55 = lab.index(f"(55) ctrl {j} group {g}")
    t = abs(z) + np.sqrt(z * z - 0.5)
    t = t if z > 0 else -t
    n1 = ctrl[j].A11.shape[0]
    nv = obs[k].H.shape[1]
    a = np.concatenate([u, t * u])
    e = np.concatenate([np.zeros(n1), u, np.zeros(nv)])
    Z = [None] * len(system.F0)
    Z[i53] = 2 * np.outer(a, a)
    Z[i55] = np.outer(e, e)
    return Z, {"z": z, "pbh_residual_rel": res, "obs": k, "ctrl": j, "group": g}


# ----------------------------------------------------------------------------- private


def _cvx_blocks(system: AffineLMI, x):
    """``F_k(x)`` as cvxpy expressions of the vector unknown x (symmetrized exactly)."""
    out = []
    for F0, F in zip(system.F0, system.F):
        s = F0.shape[0]
        M = F0 + cp.reshape(F @ x, (s, s), order="C")
        out.append(CVXPY.sym(M))
    return out
