"""Independent verification of Theorem 1 (LMI (22)) and observability diagnostics.

No cvxpy expression is evaluated here: the blocks of (22) are assembled with numpy, by the
same function the SDP uses (:func:`nlos_repro.lmi.problems.theorem1_block` with
:data:`~nlos_repro.lmi.problems.NUMPY`), from the Lyapunov matrix P and the *gains* L_i
(Y_i = P L_i, Appendix B (73)-(74)), so a solution is checked independently of the solver's
own variables and of the symmetrization cvxpy applies to ``X >> 0`` constraints.

Tolerance
---------
A block passes if ``lambda_max(Phi) <= rtol * max(1, ||Phi||_2)`` with
``rtol = 1e-7`` by default.  Reasons for this choice:

* the check is *relative to the block's own scale* ``||Phi||_2`` (the largest
  absolute eigenvalue, computed anyway), because P, rho and the gains can be
  of order 1e3 or more; the ``max(1, .)`` keeps the test absolute (1e-7) for
  blocks of norm below one;
* double-precision eigenvalues of a symmetric 40x40 matrix are accurate to about
  ``n * eps * ||Phi|| ~ 1e-14 ||Phi||``, seven orders below the threshold;
* interior-point solvers stop at relative residuals of 1e-7 to 1e-8 (SDPA's
  ``epsilonStar = 1e-7``, CLARABEL's ``tol_feas = 1e-8``).  On the Section V
  example (27 rules, Q = diag(0.01 I_12, I_3), coefficients x 0.95) SDPA's
  worst block eigenvalue was -9.7e-9 and CLARABEL's +1.1e-8 with
  ``||Phi|| ~ 80`` (1.4e-10 relative): both pass with a wide margin.
* the threshold is still tight enough to reject real errors, although that
  problem is remarkably flat in the gains: on its optimum the relative
  violation is 3.8e-6 for L scaled by 1.5, 5.4e-2 for P scaled by 1.5,
  1.2e-7 for P scaled by 1.01 and 1.5e-6 for rho lowered by 1 % (1.4e-7 for
  0.1 %), whereas L scaled by 1.01 (2e-9) and rho lowered by 1e-5 (1.3e-9)
  are indistinguishable from solver noise and pass.  A SCS point reported
  ``optimal`` at ``eps = 1e-3`` violated a scalar instance by 5e-4 and is
  rejected.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from repro_core.linsys import as_matrix, as_square, block_report, group_identical, hinf_norm_squared, symmetrize

from .checks import as_matrix_list, check_pairs, check_rho, check_tol, check_weight, validate_system
from .problems import NUMPY
from .problems import theorem1_block as _theorem1_block

__all__ = [
    "DEFAULT_RTOL",
    "LMIError",
    "LMIInfeasibleError",
    "LMIVerificationError",
    "LMISolverError",
    "UnobservableMode",
    "theorem1_block",
    "verify_theorem1",
    "rule_unobservable_modes",
    "frozen_rule_hinf_norms",
]

#: Default relative tolerance of :func:`verify_theorem1` (see the module docstring).
DEFAULT_RTOL = 1e-7


class LMIError(RuntimeError):
    """Base class of the errors raised by the LMI designs."""


class LMIInfeasibleError(LMIError):
    """The LMIs have no solution (proved, or reported by the solver(s)).

    Attributes
    ----------
    modes : tuple of UnobservableMode
        Unobservable modes of (A_bar, C_j) found by :func:`rule_unobservable_modes`.
    pair : tuple of int or None
        A rule pair (i, j) whose LMI provably cannot hold, if known.
    eigenvalue : complex or None
        The eigenvalue of A_bar responsible, if known.
    attempts : tuple
        Solver attempts (:class:`nlos_repro.lmi.solvers.SolverAttempt`), if any.
    """

    def __init__(self, message, *, modes=(), pair=None, eigenvalue=None, attempts=()):
        super().__init__(message)
        self.modes = tuple(modes)
        self.pair = pair
        self.eigenvalue = eigenvalue
        self.attempts = tuple(attempts)


class LMIVerificationError(LMIError):
    """A solver returned a point that fails the independent check.

    Attributes
    ----------
    report : repro_core.linsys.VerificationReport
        Report of the best point returned (smallest relative violation).
    pair : Any
        Label of its worst block (the rule pair (i, j) for Theorem 1).
    eigenvalue : float
        The largest eigenvalue of that pair's block.
    attempts : tuple
        Solver attempts.
    """

    def __init__(self, message, *, report, attempts=()):
        super().__init__(message)
        self.report = report
        self.pair = report.worst_pair
        self.eigenvalue = report.worst_eig
        self.attempts = tuple(attempts)


class LMISolverError(LMIError):
    """No solver produced a point (all raised or returned no solution)."""

    def __init__(self, message, *, modes=(), attempts=()):
        super().__init__(message)
        self.modes = tuple(modes)
        self.attempts = tuple(attempts)


@dataclass(frozen=True)
class UnobservableMode:
    """An eigenvalue z of A_bar that some rule's output matrix C_j cannot see.

    PBH test: ``rank [z I - A_bar; C_j] < n``.  For such a pair every gain
    leaves z in the spectrum: ``(A_bar - L C_j) x = z x`` for the null vector x.

    Attributes
    ----------
    eigenvalue : complex
        The eigenvalue (real values are returned with zero imaginary part).
    modulus : float
        ``abs(eigenvalue)``.
    rules : tuple of int
        Rules j (0-based) for which z is unobservable.
    dimension : int
        Largest dimension of the unobservable eigenspace over those rules.
    basis : numpy.ndarray
        Orthonormal basis (n x dimension) of it for the first rule listed.
    q_weight : float or None
        ``max_j lambda_max(N_j^H Q N_j)`` over those rules (N_j the basis for
        rule j): how much the performance weight Q sees the mode (None if Q
        was not given).
    """

    eigenvalue: complex
    modulus: float
    rules: tuple[int, ...]
    dimension: int
    basis: np.ndarray = field(repr=False, compare=False)
    q_weight: float | None = None

    @property
    def undetectable(self) -> bool:
        """True if ``|z| >= 1`` (up to 1e-9): no gain can make the error decay."""
        return self.modulus >= 1.0 - 1e-9

    def blocks_theorem1(self, q_scale: float = 1.0) -> bool:
        """True if this mode makes LMI (22) infeasible.

        If ``x`` is an eigenvector with ``A_bar x = z x``, ``C_j x = 0``, the
        Schur complement (70) of the (j, j) block gives
        ``x^H Q x + (|z|^2 - 1) x^H P x <= 0``, impossible for P > 0 when
        ``|z| > 1``, or when ``|z| = 1`` and ``x^H Q x > 0``.  Numerically
        ``|z| = 1`` is tested to 1e-9 and ``x^H Q x > 0`` as
        ``q_weight > 1e-9 * max(1, q_scale)``.
        """
        if self.modulus > 1.0 + 1e-9:
            return True
        if not self.undetectable:
            return False
        if self.q_weight is None:
            return True
        return self.q_weight > 1e-9 * max(1.0, q_scale)

    def describe(self) -> str:
        """One-sentence explanation used in error messages."""
        z = self.eigenvalue
        zs = _fmt_complex(z)
        rules = _fmt_rules(self.rules)
        s = (
            f"A_bar has eigenvalue {zs} (|z| = {self.modulus:.6g}) not observable through "
            f"C_j for rules j = {rules} (0-based; unobservable eigenspace of dimension "
            f"{self.dimension}"
        )
        if self.q_weight is not None:
            s += f", weighted by Q with x^H Q x / x^H x up to {self.q_weight:.3g}"
        s += "): no gain can move it, since (A_bar - L_i C_j) x = z x for every L_i"
        if abs(z - 1.0) < 1e-6:
            s += (
                "; with sum(a_i) = 1 the bias model (8) has an eigenvalue at 1, the same as "
                "the pose block I_3, so a constant bias and a constant position offset give "
                "the same output (Lemma 1 needs eig(A_s) and eig(I_3) disjoint)"
            )
        return s + "."


def theorem1_block(A_bar, H_bar, C_bar, Q, P, Y, rho) -> np.ndarray:
    """Assemble one block of LMI (22) with numpy (:func:`nlos_repro.lmi.problems.theorem1_block`).

    Parameters
    ----------
    A_bar : (n, n) array_like
    H_bar : (n, nv) array_like
    C_bar : (nz, n) array_like
        Output matrix C_j of the pair.
    Q : (n, n) array_like
    P : (n, n) array_like
    Y : (n, nz) array_like
        Y_i of the pair (``P @ L_i``).
    rho : float

    Returns
    -------
    numpy.ndarray
        The symmetric matrix (size 2n + nv + nz)::

            [[Q - P, 0,       0,       A^T P - C_j^T Y_i^T],
             [0,     -rho I,  0,       H^T P              ],
             [0,     0,       -rho I,  -Y_i^T             ],
             [P A - Y_i C_j, P H, -Y_i, -P                ]]

        The third block row holds ``-Y_i^T`` (the transpose of the bottom-row
        entry ``-Y_i``; the paper's typesetting of (22) shows ``-Y_i`` there).
    """
    A, H, C, Q, P, Y = (np.asarray(X_, float) for X_ in (A_bar, H_bar, C_bar, Q, P, Y))
    return _theorem1_block(A, H, C, Q, P, Y, float(rho), alg=NUMPY)


def verify_theorem1(A_bar, H_bar, C_bars, Q, P, L, rho, pairs="all", tol=DEFAULT_RTOL):
    """Check LMI (22) of Theorem 1 for given P, gains L_i and rho.

    The blocks are assembled from P and ``Y_i = P L_i`` (Appendix B, (73)-(74)),
    i.e. from the gains the filter (15) would use, not from a solver's Y.  All
    pairs are checked over the *original* rules, without exploiting any
    duplicate C_j or shared gains.

    Parameters
    ----------
    A_bar : (n, n) array_like
        Common state matrix of (11).
    H_bar : (n, nv) array_like
        Disturbance matrix of (11).
    C_bars : sequence of (nz, n) array_like
        Output matrices C_1..C_J of (11).
    Q : (n, n) array_like
        Symmetric PSD weight of (19).
    P : (n, n) array_like
        Lyapunov matrix (symmetrized before use).
    L : sequence of (n, nz) array_like
        Filter gains L_1..L_J, one per rule.
    rho : float
        Attenuation level of (19).
    pairs : {"all", "relaxed"}
        ``"all"``: Phi_ij <= 0 for all i, j, as in (22).  ``"relaxed"``:
        Phi_ii <= 0 and Phi_ij + Phi_ji <= 0 for i < j (sufficient for (18)-(19)
        because sum_ij a_i a_j Phi_ij = sum_i a_i^2 Phi_ii + sum_{i<j} a_i a_j
        (Phi_ij + Phi_ji); an option beyond the paper).
    tol : float, default 1e-7
        Relative tolerance: a block passes if
        ``lambda_max <= tol * max(1, ||block||_2)`` (module docstring).

    Returns
    -------
    repro_core.linsys.VerificationReport
        Labels are the rule pairs (i, j) (0-based, original rule numbering):
        ``worst_pair`` is the one with the largest relative violation
        ``lambda_max / max(1, ||block||)``; ``block_max_eig`` is the J x J array of
        ``lambda_max`` per pair (``nan`` where no block exists, i.e. below the diagonal
        for ``"relaxed"``); ``rho`` and ``pairs`` are the ones checked.

    Raises
    ------
    ValueError
        On inconsistent dimensions, non-finite input, non-symmetric or non-PSD
        Q, non-symmetric P, or a bad ``pairs``/``tol``/``rho``.
    """
    A, H, Cs, Qm = validate_system(A_bar, H_bar, C_bars, Q)
    n, nz, J = A.shape[0], Cs[0].shape[0], len(Cs)
    pairs = check_pairs(pairs)
    rtol = check_tol(tol, "tol")
    Pm = as_matrix(P, "P", shape=(n, n))
    asym = np.max(np.abs(Pm - Pm.T))
    if asym > 1e-9 * max(1.0, np.max(np.abs(Pm))):
        raise ValueError(f"P: must be symmetric (max |P - P^T| = {asym:.3g})")
    Pm = symmetrize(Pm)
    rho = check_rho(rho)
    if isinstance(L, np.ndarray) and L.ndim == 2:
        raise ValueError("L: must be a sequence of J gain matrices (one per rule), got one 2-D array")
    Ls = list(L) if not isinstance(L, np.ndarray) else [L[k] for k in range(L.shape[0])]
    if len(Ls) != J:
        raise ValueError(f"L: expected {J} gains (one per rule of C_bars), got {len(Ls)}")
    Ls = [as_matrix(Lk, f"L[{k}]", shape=(n, nz)) for k, Lk in enumerate(Ls)]
    Ys = [Pm @ Lk for Lk in Ls]

    min_eig_P = float(np.linalg.eigvalsh(Pm)[0])
    lam = np.full((J, J), np.nan)
    scale = np.full((J, J), np.nan)
    cache: dict[tuple[int, int], np.ndarray] = {}

    def blk(i, j):
        key = (i, j)
        if key not in cache:
            cache[key] = theorem1_block(A, H, Cs[j], Qm, Pm, Ys[i], rho)
        return cache[key]

    for i in range(J):
        if pairs == "all":
            js = list(range(J))
            mats = np.stack([theorem1_block(A, H, Cs[j], Qm, Pm, Ys[i], rho) for j in js])
        else:
            js = list(range(i, J))
            mats = np.stack([blk(i, i) if j == i else blk(i, j) + blk(j, i) for j in js])
            for j in js:  # the (i, *) and (*, i) blocks are not needed again
                cache.pop((i, j), None)
                cache.pop((j, i), None)
        ev = np.linalg.eigvalsh(mats)
        s = np.maximum(1.0, np.max(np.abs(ev), axis=1))
        lam[i, js] = ev[:, -1]
        scale[i, js] = s
    done = ~np.isnan(lam)
    labels = [(int(i), int(j)) for i, j in zip(*np.nonzero(done))]
    what = "(22), all pairs Phi_ij" if pairs == "all" else "(22), relaxed pairs Phi_ii and Phi_ij + Phi_ji (i < j)"
    return block_report(lam[done], scale[done], labels, min_eig_P, rtol, f"{what}, rho = {rho:.6g}",
                        block_max_eig=lam, rho=rho, pairs=pairs)


def rule_unobservable_modes(A_bar, C_bars, Q=None, *, rtol=1e-8):
    """Eigenvalues of A_bar that are unobservable through some rule's C_j.

    PBH test: z in eig(A_bar) is unobservable for rule j if
    ``rank [z I - A_bar; C_j] < n``.  Rank is decided by singular values below
    ``rtol * max(1, ||[z I - A_bar; C_j]||_2)``; eigenvalues closer than
    ``1e-6 * max(1, |z|)`` are treated as one (repeated) eigenvalue.

    Parameters
    ----------
    A_bar : (n, n) array_like
    C_bars : sequence of (nz, n) array_like
    Q : (n, n) array_like, optional
        If given, each mode reports how much Q weights it (``q_weight``).
    rtol : float, default 1e-8
        Relative rank tolerance.

    Returns
    -------
    tuple of UnobservableMode
        Sorted by decreasing modulus; empty if every (A_bar, C_j) is observable.

    See Also
    --------
    repro_core.linsys.unobservable_modes : the PBH test of a single pair (A, C). It is not
        used here because this test needs the null space of each PBH matrix (for the Q
        weight and the basis), clusters the eigenvalues relative to their size and tests
        every distinct C_j at the same clustered eigenvalues.

    Examples
    --------
    With the paper's extrapolation coefficients (sum 1) the augmented system
    (11) has the eigenvalue 1 unobservable for every rule (see note 3 of the
    reproduction README): ``rule_unobservable_modes(A_bar, C_bars)[0].eigenvalue``
    is 1.
    """
    A = as_square(A_bar, "A_bar")
    n = A.shape[0]
    Cs = as_matrix_list(C_bars, "C_bars", n)
    Qm = None if Q is None else check_weight(Q, n)
    rtol = check_tol(rtol, "rtol")
    reps, group = group_identical(Cs)
    eig = _cluster_eigenvalues(np.linalg.eigvals(A))
    modes = []
    for z in eig:
        hit_rules: list[int] = []
        dim = 0
        basis0 = None
        qw = None if Qm is None else 0.0
        for g, r in enumerate(reps):
            M = np.vstack([z * np.eye(n) - A, Cs[r]])
            _, s, vh = np.linalg.svd(M)
            thr = rtol * max(1.0, s[0])
            rank = int(np.sum(s > thr))
            if rank == n:
                continue
            N = vh[rank:].conj().T
            members = [k for k in range(len(Cs)) if group[k] == g]
            hit_rules.extend(members)
            dim = max(dim, N.shape[1])
            if basis0 is None:  # groups come in order of first occurrence
                basis0 = N
            if Qm is not None:
                qw = max(qw, float(np.linalg.eigvalsh(N.conj().T @ Qm @ N).max()))
        if hit_rules:
            modes.append(UnobservableMode(
                eigenvalue=complex(z), modulus=float(abs(z)), rules=tuple(sorted(hit_rules)),
                dimension=dim, basis=basis0, q_weight=qw,
            ))
    modes.sort(key=lambda m: (-m.modulus, -m.eigenvalue.imag))
    return tuple(modes)


def frozen_rule_hinf_norms(A_bar, H_bar, C_bars, L, Q):
    """Squared H-infinity norm of the error system (18) frozen at each distinct rule, by python-control.

    For a common gain L the frozen system e(t+1) = (A_bar - L C_j) e + H_bar w with output
    Q^(1/2) e is one member of the family that LMI (22) bounds, so its squared H-infinity norm
    (an energy ratio, like rho of (23)) cannot exceed rho*; how close the largest one comes
    shows how conservative the common Lyapunov matrix is. Computed with
    ``control.norm(..., p="inf", method="scipy")``, independently of the LMI.

    Parameters
    ----------
    A_bar, H_bar : array_like
    C_bars : sequence of array_like
    L : array_like
        The (common) gain.
    Q : array_like
        Weight of (16).

    Returns
    -------
    dict
        ``{rule index: squared norm}`` for the first rule of each group of identical C_j.
    """
    A, H, Cs, Qm = validate_system(A_bar, H_bar, C_bars, Q)
    Lm = as_matrix(L, "L", shape=(A.shape[0], Cs[0].shape[0]))
    w, V = np.linalg.eigh(Qm)
    Qh = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
    reps, _ = group_identical(Cs)
    return {j: hinf_norm_squared(A - Lm @ Cs[j], H, Qh) for j in reps}


# ----------------------------------------------------------------------------- private


def _fmt_complex(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def _fmt_rules(rules: Sequence[int]) -> str:
    rules = list(rules)
    if len(rules) > 2 and rules == list(range(rules[0], rules[-1] + 1)):
        return f"{rules[0]}..{rules[-1]} (all {len(rules)})" if rules[0] == 0 else \
            f"{rules[0]}..{rules[-1]}"
    return ", ".join(str(r) for r in rules)


def _cluster_eigenvalues(ev: np.ndarray) -> list[complex]:
    out: list[list[complex]] = []
    for z in sorted(ev, key=lambda c: (round(c.real, 6), round(c.imag, 6))):
        for grp in out:
            c = np.mean(grp)
            if abs(z - c) <= 1e-6 * max(1.0, abs(c)):
                grp.append(z)
                break
        else:
            out.append([z])
    res = []
    for grp in out:
        c = complex(np.mean(grp))
        if abs(c.imag) <= 1e-9 * max(1.0, abs(c)):
            c = complex(c.real, 0.0)
        res.append(c)
    return res
