"""The LMI blocks of Theorems 1 and 2, written once: typed combinations and one assembly per inequality.

Theorem 1's (22), Step 1 (49), Step 2 as printed (53)-(55), Step 2's "exact" method ((43) in
Schur form with P1 and the gains fixed) and (43) itself are each written here once, as functions
of the unknowns and of an *algebra* that says how to transpose, stack and symmetrize blocks.
The solvers (:mod:`nlos_repro.lmi.theorem1`, :mod:`nlos_repro.lmi.theorem2`) call them with
cvxpy variables (:data:`CVXPY`); the infeasibility certificates
(:mod:`nlos_repro.lmi.certificates`) tabulate the same functions on batches of numpy matrices
(:data:`NUMPY`, entries of shape (b, r, c)) into the affine form ``F0 + sum_i x_i F_i``.

The independent check of a solution takes eigenvalues of blocks assembled with numpy from the
*solution as it will be used* -- P and the gains, never the solver's own product variables --
so it can fail where the solver's point looked fine (a singular P, gains recovered with
round-off, a solver that ignored a constraint), while each inequality has one hand-written
assembly:

* Theorem 1: (22) itself, :func:`theorem1_block` with :data:`NUMPY` at ``Y_i = P L_i``
  (:func:`~nlos_repro.lmi.verify.verify_theorem1`);
* Theorem 2: the inequalities the solver's Schur forms stand for, (46) from P1 = W1^{-1} and
  K_j (:func:`~nlos_repro.lmi.theorem2.step1_block`, used by
  :func:`~nlos_repro.lmi.theorem2.verify_step1`) and (43) on the closed loop (41) of every rule
  combination from ``P_bar = diag(P1, P2, P3)`` and the gains (:func:`theorem2_block`, used by
  :func:`~nlos_repro.lmi.theorem2.verify_theorem2`).  The Step 2 blocks themselves can also be
  evaluated with :data:`NUMPY` at a solution (``M_g = P3 L_g``), which the tests compare with
  the solver's cvxpy expressions.

The combinations of Step 2 are typed, with the paper's symbols as field names:
:class:`ControllerCombination` (A11, A13, H1, F1, F3 of (41) and the gain group g) and
:class:`ObserverCombination` (A, C, H, N of the observer error and g). Both also read like the
dicts earlier versions used (``c["A11"]``, ``c.get("g")``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import cvxpy as cp
import numpy as np
import scipy.linalg

from repro_core.linsys import symmetrize

__all__ = [
    "ControllerCombination",
    "ObserverCombination",
    "Algebra",
    "CVXPY",
    "NUMPY",
    "as_controller_combinations",
    "as_observer_combinations",
    "theorem1_block",
    "step1_blocks",
    "reference_block",
    "step2_paper_blocks",
    "step2_exact_blocks",
    "step2_controller_terms",
    "theorem2_block",
]


class _MappingAccess:
    """``obj["name"]`` and ``obj.get("name", default)`` for the fields of a dataclass."""

    def __getitem__(self, key):
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None

    def get(self, key, default=None):
        return getattr(self, key, default)


@dataclass(frozen=True)
class ControllerCombination(_MappingAccess):
    """One controller-side combination of (41) (P1 and the gains fixed in Step 2).

    Attributes
    ----------
    A11 : (n1, n1)   tracked part, A_i + B_i K_j (the variant: A_k + B_k K_l)
    A13 : (n1, no)   coupling of the observer error into the tracked part
    H1 : (n1, nv)    disturbance input of the tracked part
    F1, F3 : (m, n1), (m, no)   feedback u = F1 x_1 + F3 e_o
    g : int or None  observer gain group it goes with (None: every group)
    """

    A11: np.ndarray
    A13: np.ndarray
    H1: np.ndarray
    F1: np.ndarray
    F3: np.ndarray
    g: int | None = None


@dataclass(frozen=True)
class ObserverCombination(_MappingAccess):
    """One observer combination of (41): e_o(t+1) = (A - L_g C) e_o + (H - L_g N) v_bar.

    Attributes
    ----------
    A : (no, no), C : (nz, no), H : (no, nv), N : (nz, nv)
    g : int          gain group (L_g)
    """

    A: np.ndarray
    C: np.ndarray
    H: np.ndarray
    N: np.ndarray
    g: int = 0


def as_controller_combinations(ctrl) -> tuple:
    """:class:`ControllerCombination` from combinations or dicts with the same keys (checked)."""
    return tuple(_convert(ControllerCombination, c, f"ctrl[{k}]") for k, c in enumerate(ctrl))


def as_observer_combinations(obs) -> tuple:
    """:class:`ObserverCombination` from combinations or dicts with the same keys (checked)."""
    return tuple(_convert(ObserverCombination, o, f"obs[{k}]") for k, o in enumerate(obs))


@dataclass(frozen=True)
class Algebra:
    """How the block functions transpose and stack: cvxpy expressions or batches of numpy matrices."""

    name: str

    def T(self, M):
        """Transpose (of the last two axes for numpy batches)."""
        return M.T if self.name == "cvxpy" else np.swapaxes(M, -1, -2)

    def bmat(self, rows):
        """Block matrix; numpy constants (2-D) are broadcast to the batch."""
        if self.name == "cvxpy":
            return cp.bmat(rows)
        b = max((np.shape(e)[0] for row in rows for e in row if np.ndim(e) == 3), default=None)
        if b is None:
            return np.block(rows)
        return np.concatenate([np.concatenate([np.broadcast_to(e, (b,) + np.shape(e)[-2:]) for e in row], axis=2)
                               for row in rows], axis=1)

    def vstack(self, items):
        """Blocks stacked vertically (one block column)."""
        if self.name == "cvxpy":
            return cp.vstack(items)
        return self.bmat([[e] for e in items])

    def sym(self, M):
        """``(M + M^T) / 2``: exact symmetrization of a block given symmetric by construction.

        cvxpy's ``X << 0`` needs an expression it can see is symmetric; numpy matrices go
        through :func:`repro_core.linsys.symmetrize`.
        """
        return 0.5 * (M + M.T) if self.name == "cvxpy" else symmetrize(M)


#: cvxpy expressions (the solver's side).
CVXPY = Algebra("cvxpy")
#: batches of numpy matrices (b, r, c) (the certificates' tabulation and the checks).
NUMPY = Algebra("numpy")


def theorem1_block(A_bar, H_bar, C_j, Q, P, Y_i, rho, *, alg=CVXPY):
    """One block Phi_ij of LMI (22) of Theorem 1, for the gain Y_i and the output matrix C_j::

        [[Q - P,         0,       0,       (P A - Y_i C_j)^T],
         [0,             -rho I,  0,       (P H)^T          ],
         [0,             0,       -rho I,  -Y_i^T           ],
         [P A - Y_i C_j, P H,     -Y_i,    -P               ]]

    Symmetric by construction (every upper block is the transpose of the lower one).  The third
    block row holds ``-Y_i^T``, the transpose of the bottom-row entry ``-Y_i`` (the paper's
    typesetting of (22) shows ``-Y_i`` there).

    Parameters
    ----------
    A_bar : (n, n) array
        Common state matrix of (11).
    H_bar : (n, nv) array
        Disturbance matrix of (11).
    C_j : (nz, n) array
        Output matrix of rule j.
    Q : (n, n) array
        Weight of (19).
    P, Y_i, rho : unknowns (cvxpy) or matrices (numpy)
        Lyapunov matrix (n, n), gain variable ``Y_i = P L_i`` (n, nz), attenuation level.
    alg : Algebra
        :data:`CVXPY` for the solver (:func:`~nlos_repro.lmi.theorem1.design_theorem1`),
        :data:`NUMPY` for the check (:func:`~nlos_repro.lmi.verify.verify_theorem1`).

    Returns
    -------
    block : cvxpy expression or numpy.ndarray
        Of size 2n + nv + nz, required ``<= 0``.
    """
    n, nv, nz = np.shape(A_bar)[0], np.shape(H_bar)[1], np.shape(C_j)[0]
    X = P @ A_bar - Y_i @ C_j
    PH = P @ H_bar
    z = np.zeros
    return alg.bmat([
        [Q - P, z((n, nv)), z((n, nz)), alg.T(X)],
        [z((nv, n)), -rho * np.eye(nv), z((nv, nz)), alg.T(PH)],
        [z((nz, n)), z((nz, nv)), -rho * np.eye(nz), -alg.T(Y_i)],
        [X, PH, -Y_i, -P],
    ])


def step1_blocks(A_list, B_list, Qh, Rinv, pairs, W1, Y, *, lam=1.0, alg=CVXPY) -> list:
    """The matrices of (49), one per pair (i, j), in ``W1`` and the gains ``Y[j]``::

        [[-lam W1, Y_j^T, W1 Q1^{1/2}, (A_i W1 + B_i Y_j)^T],
         [Y_j, -R^{-1}, 0, 0], [Q1^{1/2} W1, 0, -I, 0], [A_i W1 + B_i Y_j, 0, 0, -W1]]

    Parameters
    ----------
    A_list, B_list : sequences of (n, n), (n, m) arrays
    Qh : (n, n) array
        Q1^{1/2}.
    Rinv : (m, m) array
    pairs : sequence of (int, int)
    W1, Y : unknowns (cvxpy, or numpy batches); ``Y`` indexable by j
    lam : float
        Decay factor (1: (49) as printed).
    alg : Algebra

    Returns
    -------
    list
        One block per pair, each required ``<= -margin I`` by the caller.
    """
    n, m = np.shape(B_list[0])
    Z_mn, Z_nm, Z_nn = np.zeros((m, n)), np.zeros((n, m)), np.zeros((n, n))
    out = []
    for i, j in pairs:
        AW = A_list[i] @ W1 + B_list[i] @ Y[j]
        WQ = W1 @ Qh
        out.append(alg.bmat([[-lam * W1, alg.T(Y[j]), WQ, alg.T(AW)], [Y[j], -Rinv, Z_mn, Z_mn],
                             [alg.T(WQ), Z_nm, -np.eye(n), Z_nn], [AW, Z_nm, Z_nn, -W1]]))
    return out


def step2_controller_terms(c, P1, Q1, Q2, R):
    """The constant blocks of (55) for one controller-side combination (P1 and the gains fixed).

    Returns
    -------
    tuple of arrays
        ``(P11, P13, P14, C33, P34, C44)``: A11^T P1 A11 - P1 + Q1 + F1^T R F1, A11^T P1 A13 +
        F1^T R F3, A11^T P1 H1, A13^T P1 A13 + Q2 + F3^T R F3, A13^T P1 H1, H1^T P1 H1.
    """
    (c,) = as_controller_combinations([c])
    A11, A13, H1, F1, F3 = c.A11, c.A13, c.H1, c.F1, c.F3
    return (A11.T @ P1 @ A11 - P1 + Q1 + F1.T @ R @ F1, A11.T @ P1 @ A13 + F1.T @ R @ F3, A11.T @ P1 @ H1,
            A13.T @ P1 @ A13 + Q2 + F3.T @ R @ F3, A13.T @ P1 @ H1, H1.T @ P1 @ H1)


def step2_paper_blocks(ctrl, obs, P1, Q1, Q2, R, A_r, B_r, n_groups, P2, P3, M, Rs, Ss, rho, *, alg=CVXPY,
                       sym=None) -> list:
    """The blocks of Step 2 as printed, in order: the reference-model block, (53) per observer
    combination, (54) per gain group, (55) per controller combination and group.

    Parameters
    ----------
    ctrl, obs : sequences of ControllerCombination, ObserverCombination
    P1, Q1, Q2, R, A_r, B_r : arrays
    n_groups : int
    P2, P3, rho : unknowns; M, Rs, Ss : unknowns per gain group (indexable by g)
    alg : Algebra
    sym : callable, optional
        Applied to every block (the solver symmetrizes exactly; the tabulation does it itself).

    Returns
    -------
    list of (str, block)
        Labels ``"reference block"``, ``"(53) obs k"``, ``"(54) group g"``, ``"(55) ctrl k group g"``.
    """
    sym = (lambda B: B) if sym is None else sym
    ctrl, obs = as_controller_combinations(ctrl), as_observer_combinations(obs)
    nv = obs[0].H.shape[1]
    out = [("reference block", sym(reference_block(A_r, B_r, P2, rho, alg=alg)))]
    for k, o in enumerate(obs):
        X = P3 @ o.A - M[o.g] @ o.C
        out.append((f"(53) obs {k}", sym(alg.bmat([[-Rs[o.g], alg.T(X)], [X, -P3]]))))
    first = {}
    for k, o in enumerate(obs):
        first.setdefault(o.g, k)
    for g in range(n_groups):
        if g not in first:
            continue
        o = obs[first[g]]
        Yx = P3 @ o.H - M[g] @ o.N
        out.append((f"(54) group {g}", sym(alg.bmat([[-Ss[g], alg.T(Yx)], [Yx, -P3]]))))
    for k, c in enumerate(ctrl):
        P11, P13, P14, C33, P34, C44 = step2_controller_terms(c, P1, Q1, Q2, R)
        P11, C33, C44 = (symmetrize(X_) for X_ in (P11, C33, C44))
        for g in (range(n_groups) if c.g is None else [c.g]):
            out.append((f"(55) ctrl {k} group {g}", sym(alg.bmat([
                [P11, P13, P14],
                [P13.T, C33 - P3 + 2 * Rs[g], P34],
                [P14.T, P34.T, C44 + 2 * Ss[g] - rho * np.eye(nv)]]))))
    return out


def reference_block(A_r, B_r, P2, rho, *, alg=CVXPY):
    """The reference-model part of (43) in Schur form (Pi_22, Pi_25, Pi_55 of the paper)::

        [[-P2, 0, (P2 A_r)^T], [0, -rho I, (P2 B_r)^T], [P2 A_r, P2 B_r, -P2]]  <= 0

    The reference model (33)/(36) is decoupled from the rest of the closed loop (41), so this
    block stands alone in both Step 2 methods (:func:`step2_paper_blocks`,
    :func:`step2_exact_blocks`).

    Parameters
    ----------
    A_r, B_r : (nrs, nrs), (nrs, nr) arrays
    P2, rho : unknowns (cvxpy) or matrices (numpy)
    alg : Algebra

    Returns
    -------
    block : cvxpy expression or numpy.ndarray
        Of size 2 nrs + nr.
    """
    nrs, nr = np.shape(A_r)[0], np.shape(B_r)[1]
    return alg.bmat([[-P2, np.zeros((nrs, nr)), alg.T(P2 @ A_r)],
                     [np.zeros((nr, nrs)), -rho * np.eye(nr), alg.T(P2 @ B_r)],
                     [P2 @ A_r, P2 @ B_r, -P2]])


def step2_exact_blocks(ctrl, obs, P1, Q1, Q2, R, A_r, B_r, P2, P3, M, rho, *, alg=CVXPY, sym=None) -> list:
    """The blocks of Step 2's "exact" method: (43) itself in Schur form, with P1 and the gains fixed.

    For the state ``z = [x_1; e_o]`` of one pair (controller combination c, observer
    combination o of the same gain group g) the closed loop (41) without the decoupled reference
    model is ``z(t+1) = A_z z + H_z v_bar`` with ``A_z = [[A11, A13], [0, A_o - L_g C_o]]``,
    ``H_z = [H1; H_o - L_g N_o]`` and ``u = F z``, ``F = [F1, F3]``.  With
    ``P_z = diag(P1, P3)`` and ``M_g = P3 L_g`` the products ``P_z A_z``, ``P_z H_z`` are affine
    in the unknowns, and (43) reads, by a Schur complement on ``P_z``::

        [[-P_z + Q_z + F^T R F, 0,       (P_z A_z)^T],
         [0,                    -rho I,  (P_z H_z)^T],
         [P_z A_z,              P_z H_z, -P_z       ]]  <= 0,      Q_z = diag(Q1, Q2),

    linear in P3, M_g and rho -- without the factor 2 of the completion of squares (50) that
    the printed (53)-(55) pay for their slacks.

    Parameters
    ----------
    ctrl, obs : sequences of ControllerCombination, ObserverCombination
        (or dicts with the same keys); a controller combination with ``g = None`` pairs with
        every observer combination.
    P1, Q1, Q2, R, A_r, B_r : arrays
    P2, P3, rho : unknowns; M : unknowns per gain group (indexable by g)
    alg : Algebra
    sym : callable, optional
        Applied to every block (the solver passes ``CVXPY.sym``).

    Returns
    -------
    list of (str, block)
        ``"reference block"`` (:func:`reference_block`), then ``"(43) ctrl k obs o"`` for every
        pair in the order controller-major.
    """
    sym = (lambda B: B) if sym is None else sym
    ctrl, obs = as_controller_combinations(ctrl), as_observer_combinations(obs)
    P1, Q1, Q2, R = (np.asarray(X_, float) for X_ in (P1, Q1, Q2, R))
    n1, no, nv = P1.shape[0], obs[0].A.shape[0], obs[0].H.shape[1]
    Z = np.zeros
    out = [("reference block", sym(reference_block(A_r, B_r, P2, rho, alg=alg)))]
    Qz = scipy.linalg.block_diag(Q1, Q2)
    for k, c in enumerate(ctrl):
        F = np.hstack([c.F1, c.F3])
        top = symmetrize(-scipy.linalg.block_diag(P1, Z((no, no))) + Qz + F.T @ R @ F)
        for kk, o in enumerate(obs):
            if c.g is not None and o.g != c.g:
                continue
            PA = alg.bmat([[P1 @ c.A11, P1 @ c.A13], [Z((no, n1)), P3 @ o.A - M[o.g] @ o.C]])
            PH = alg.vstack([P1 @ c.H1, P3 @ o.H - M[o.g] @ o.N])
            Pz = alg.bmat([[P1, Z((n1, no))], [Z((no, n1)), P3]])
            top_e = top - alg.bmat([[Z((n1, n1)), Z((n1, no))], [Z((no, n1)), P3]])
            out.append((f"(43) ctrl {k} obs {kk}", sym(alg.bmat([
                [top_e, Z((n1 + no, nv)), alg.T(PA)],
                [Z((nv, n1 + no)), -rho * np.eye(nv), alg.T(PH)],
                [PA, PH, -Pz]]))))
    return out


def theorem2_block(A_cl, H_cl, P_bar, Q_bar, F, R, rho) -> np.ndarray:
    """Left-hand side of (43) for one rule combination of the closed loop (41) (numpy, symmetrized).

    ``[[A^T P A - P + Q + F^T R F, A^T P H], [H^T P A, H^T P H - rho I]]``.  For any xi, w:
    ``[xi; w]^T block [xi; w] = V(A xi + H w) - V(xi) + xi^T Q xi + u^T R u - rho w^T w`` with
    ``V(x) = x^T P x`` and ``u = F xi``.  This is the inequality of Theorem 2 itself, on the
    full closed loop and the full ``P_bar``; the solver's blocks (:func:`step2_paper_blocks`,
    :func:`step2_exact_blocks`) are Schur forms of it (or of a sufficient condition) in other
    unknowns, so this is the independent check of a design
    (:func:`~nlos_repro.lmi.theorem2.verify_theorem2`).  A weight stored as
    ``W = Q + F^T R F`` is checked with ``Q = W`` and F, R with zero rows.

    Parameters
    ----------
    A_cl, H_cl : (n, n), (n, nw) arrays
    P_bar, Q_bar : (n, n) arrays
    F : (m, n) array
    R : (m, m) array
    rho : float

    Returns
    -------
    numpy.ndarray
        Symmetric, of size n + nw.
    """
    PA = P_bar @ A_cl
    PH = P_bar @ H_cl
    top = A_cl.T @ PA - P_bar + Q_bar + F.T @ R @ F
    return symmetrize(np.block([[top, A_cl.T @ PH], [H_cl.T @ PA, H_cl.T @ PH - rho * np.eye(H_cl.shape[1])]]))


# ----------------------------------------------------------------------------- private


def _convert(cls, item, name):
    if isinstance(item, cls):
        return item
    if not hasattr(item, "keys"):
        raise ValueError(f"{name}: expected a {cls.__name__} or a dict with keys "
                         f"{[f.name for f in fields(cls)]}, got {type(item).__name__}")
    need = [f.name for f in fields(cls) if f.name != "g"]
    missing = [k for k in need if k not in item]
    if missing:
        raise ValueError(f"{name}: missing {missing}")
    vals = {k: np.asarray(item[k], float) for k in need}
    for k, v in vals.items():
        if v.ndim != 2 or not np.all(np.isfinite(v)):
            raise ValueError(f"{name}.{k}: must be a finite 2-D matrix, got shape {v.shape}")
    g = item.get("g") if hasattr(item, "get") else item["g"]
    if cls is ObserverCombination and g is None:
        raise ValueError(f"{name}.g: an observer combination needs its gain group")
    return cls(**vals, g=None if g is None else int(g))
