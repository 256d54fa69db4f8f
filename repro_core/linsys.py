"""Linear-systems helpers shared by the LMI designs: PBH modes, identical-matrix grouping,
and the one report type of every eigenvalue check of assembled LMI blocks.

Nothing here knows a paper: the tests of Lemma 1/3 (observability of (11), (26)), the
uncontrollable modes of Theorem 2's Step 1 and the verification of Theorems 1 and 2 are
built on these functions in ``nlos_repro``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .results import to_jsonable

__all__ = [
    "RANK_TOL",
    "PBHMode",
    "pbh_modes",
    "unobservable_modes",
    "uncontrollable_modes",
    "as_matrix",
    "as_square",
    "group_identical",
    "numerical_rank",
    "distinct_eigenvalues",
    "hinf_norm_squared",
    "transpose_last",
    "symmetrize",
    "VerificationReport",
    "block_report",
]

#: Default relative rank tolerance: singular values below ``RANK_TOL * max(1, s_max)`` count as zero.
RANK_TOL = 1e-9


@dataclass(frozen=True)
class PBHMode:
    """PBH (Hautus) rank test at one eigenvalue z of A.

    Attributes
    ----------
    eigenvalue : complex
        The eigenvalue z.
    rank : int
        ``rank [zI - A; C]`` (observability) or ``rank [zI - A, B]`` (controllability).
    n : int
        State dimension (full rank).
    sigma_min : float
        Smallest singular value of the PBH matrix (distance to losing the property at z).
    kind : str
        ``"observability"`` or ``"controllability"``.
    """

    eigenvalue: complex
    rank: int
    n: int
    sigma_min: float
    kind: str = "observability"

    @property
    def full_rank(self) -> bool:
        """True when the PBH matrix has full rank n at this eigenvalue."""
        return self.rank == self.n

    @property
    def observable(self) -> bool:
        """Alias of :attr:`full_rank` for observability tests."""
        return self.full_rank

    @property
    def modulus(self) -> float:
        """``|z|``."""
        return float(abs(self.eigenvalue))

    @property
    def deficiency(self) -> int:
        """``n - rank``: dimension of the unobservable (uncontrollable) eigenspace at z."""
        return self.n - self.rank


def pbh_modes(A, M, *, kind="observability", tol=RANK_TOL, cluster_atol=1e-7):
    """PBH test of (A, C) or (A, B) at every distinct eigenvalue of A.

    Parameters
    ----------
    A : array_like, shape (n, n)
    M : array_like
        C of shape (p, n) for ``kind="observability"``, B of shape (n, m) for
        ``kind="controllability"``.
    kind : {"observability", "controllability"}
    tol : float
        Relative rank tolerance (see :data:`RANK_TOL`).
    cluster_atol : float
        Eigenvalues closer than this are one (repeated) eigenvalue.

    Returns
    -------
    list of PBHMode
        One per distinct eigenvalue, in the order numpy returns them.
    """
    A = np.asarray(A, dtype=float)
    M = np.asarray(M, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A: expected a square matrix, got shape {A.shape}")
    n = A.shape[0]
    if kind == "observability":
        if M.ndim != 2 or M.shape[1] != n:
            raise ValueError(f"C: expected shape (p, {n}), got {M.shape}")
        stack = lambda z: np.vstack([z * np.eye(n) - A, M])  # noqa: E731
    elif kind == "controllability":
        if M.ndim != 2 or M.shape[0] != n:
            raise ValueError(f"B: expected shape ({n}, m), got {M.shape}")
        stack = lambda z: np.hstack([z * np.eye(n) - A, M])  # noqa: E731
    else:
        raise ValueError(f"kind: must be 'observability' or 'controllability', got {kind!r}")
    modes = []
    for z in distinct_eigenvalues(np.linalg.eigvals(A), cluster_atol):
        rank, smin = numerical_rank(stack(z), tol)
        modes.append(PBHMode(complex(z), rank, n, smin, kind))
    return modes


def unobservable_modes(A, C, *, tol=RANK_TOL, cluster_atol=1e-7):
    """Eigenvalues of A at which (A, C) fails the PBH test (empty when observable)."""
    return [m for m in pbh_modes(A, C, tol=tol, cluster_atol=cluster_atol) if not m.full_rank]


def uncontrollable_modes(A, B, *, tol=RANK_TOL, cluster_atol=1e-7):
    """Eigenvalues of A at which (A, B) fails the PBH test, largest modulus first."""
    modes = [m for m in pbh_modes(A, B, kind="controllability", tol=tol, cluster_atol=cluster_atol)
             if not m.full_rank]
    return sorted(modes, key=lambda m: -m.modulus)


def as_matrix(x, name: str, shape: tuple[int, int] | None = None) -> np.ndarray:
    """A real, finite, non-empty 2-D float matrix (optionally of a given shape).

    Raises
    ------
    ValueError
        Naming ``name`` and what is wrong (complex, non-numeric, not 2-D, empty, wrong
        shape, NaN or infinite entries).
    """
    try:
        arr = np.asarray(x)
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"{name}: cannot be converted to an array ({exc})") from None
    if np.iscomplexobj(arr):
        raise ValueError(f"{name}: must be real, got a complex array")
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise ValueError(f"{name}: must be a numeric array, got dtype {arr.dtype}")
    arr = arr.astype(float)
    if arr.ndim != 2:
        raise ValueError(f"{name}: must be a 2-D matrix, got {arr.ndim}-D array of shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name}: must not be empty, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite entries")
    return arr


def as_square(x, name: str) -> np.ndarray:
    """:func:`as_matrix`, and square."""
    arr = as_matrix(x, name)
    if arr.shape[0] != arr.shape[1]:
        raise ValueError(f"{name}: must be square, got shape {arr.shape}")
    return arr


def numerical_rank(M, tol=RANK_TOL) -> tuple[int, float]:
    """Rank of ``M`` (singular values above ``tol * max(1, s_max)``) and its smallest singular value."""
    s = np.linalg.svd(np.asarray(M), compute_uv=False)
    if s.size == 0:
        return 0, 0.0
    return int(np.sum(s > tol * max(1.0, s[0]))), float(s[-1])


def distinct_eigenvalues(values, atol=1e-7) -> list:
    """The distinct values (first of each cluster closer than ``atol``), real ones as float."""
    out = []
    for v in values:
        if not any(abs(v - w) < atol for w in out):
            out.append(complex(v) if abs(np.imag(v)) > atol else float(np.real(v)))
    return out


def group_identical(matrices: Sequence[np.ndarray]) -> tuple[list[int], np.ndarray]:
    """Group exactly equal matrices.

    Returns
    -------
    representatives : list of int
        Index of the first occurrence of each distinct matrix, in order of appearance.
    group : numpy.ndarray of int, shape (len(matrices),)
        ``matrices[k]`` equals ``matrices[representatives[group[k]]]``.
    """
    reps: list[int] = []
    group = np.empty(len(matrices), dtype=int)
    for k, C in enumerate(matrices):
        C = np.asarray(C)
        for g, r in enumerate(reps):
            R = np.asarray(matrices[r])
            if R.shape == C.shape and np.array_equal(R, C):
                group[k] = g
                break
        else:
            group[k] = len(reps)
            reps.append(k)
    return reps, group


def transpose_last(a) -> np.ndarray:
    """Transpose of the last two axes (a stack of matrices with leading batch axes)."""
    return np.swapaxes(a, -1, -2)


def symmetrize(P) -> np.ndarray:
    """(P + P^T) / 2 over the last two axes: removes round-off asymmetry of covariances."""
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def hinf_norm_squared(A, B, C, D=None) -> float:
    """Squared H-infinity norm of the discrete-time system (A, B, C, D), by python-control.

    ``control.norm(sys, p="inf", method="scipy")``: an energy gain, the quantity an H-infinity
    LMI bounds by its attenuation level. python-control 0.10.2's discrete-time norm needs as
    many inputs as outputs; the smaller side is padded with zero columns or rows, which do not
    change the norm.
    """
    import control

    A, B, C = (np.asarray(M, dtype=float) for M in (A, B, C))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.asarray(D, dtype=float)
    p, m = C.shape[0], B.shape[1]
    k = max(p, m)
    Bp = np.hstack([B, np.zeros((B.shape[0], k - m))])
    Cp = np.vstack([C, np.zeros((k - p, C.shape[1]))])
    Dp = np.zeros((k, k))
    Dp[:p, :m] = D
    return float(control.norm(control.ss(A, Bp, Cp, Dp, dt=True), p="inf", method="scipy")) ** 2


@dataclass(frozen=True)
class VerificationReport:
    """Outcome of an independent eigenvalue check of a family of LMI blocks (each must be <= 0).

    A block passes if ``lambda_max <= rtol * max(1, ||block||_2)``; the report passes if every
    block does and the Lyapunov matrix is positive definite.

    Attributes
    ----------
    passed : bool
    worst_label : Any
        Label of the block with the largest relative violation (e.g. the rule pair (i, j)).
    worst_eig : float
        Its largest eigenvalue.
    worst_rel : float
        ``worst_eig / max(1, ||block||_2)``.
    threshold : float
        ``rtol * max(1, ||block||_2)`` at the worst block.
    rtol : float
        Relative tolerance used.
    n_blocks : int
        Number of blocks checked.
    min_eig_P : float
        Smallest eigenvalue of the (symmetric part of the) Lyapunov matrix.
    block_max_eig : numpy.ndarray
        Largest eigenvalue of every block, laid out as the caller chose (a J x J array of rule
        pairs with NaN where no block exists, or a flat array).
    message : str
        Human-readable summary.
    worst_index : int
        Flat index of the worst block.
    rho : float or None
        The attenuation level checked, where there is one.
    pairs : str or None
        Which pair conditions were checked (``"all"`` or ``"relaxed"``), where that applies.
    """

    passed: bool
    worst_label: Any
    worst_eig: float
    worst_rel: float
    threshold: float
    rtol: float
    n_blocks: int
    min_eig_P: float
    block_max_eig: np.ndarray = field(repr=False, compare=False)
    message: str = ""
    worst_index: int = 0
    rho: float | None = None
    pairs: str | None = None

    @property
    def worst_pair(self):
        """Alias of :attr:`worst_label` (rule-pair checks)."""
        return self.worst_label

    def as_dict(self) -> dict:
        """Plain dict for results files."""
        return {
            "passed": self.passed, "worst_label": to_jsonable(self.worst_label, "worst_label"),
            "worst_eig": self.worst_eig, "worst_rel": self.worst_rel, "threshold": self.threshold,
            "rtol": self.rtol, "n_blocks": self.n_blocks, "min_eig_P": self.min_eig_P,
            "message": self.message,
        }


def block_report(max_eigs, norms, labels, min_eig_P, rtol, what, **extra) -> VerificationReport:
    """Build a :class:`VerificationReport` from the largest eigenvalue and norm of every block.

    Parameters
    ----------
    max_eigs, norms : array_like, shape (N,)
        ``lambda_max`` and ``||block||_2`` of each block.
    labels : sequence, length N
        A label per block (shown for the worst one).
    min_eig_P : float
        Smallest eigenvalue of the Lyapunov matrix.
    rtol : float
        Relative tolerance.
    what : str
        What the blocks are, for the message (e.g. ``"(43)"``).
    **extra
        ``rho``, ``pairs``, ``block_max_eig`` (a layout of ``max_eigs`` other than flat).
    """
    lam = np.asarray(max_eigs, dtype=float).ravel()
    scale = np.maximum(1.0, np.asarray(norms, dtype=float).ravel())
    if lam.size == 0 or lam.shape != scale.shape or len(labels) != lam.size:
        raise ValueError(f"max_eigs, norms, labels: need equal non-zero lengths, got {lam.size}, {scale.size}, {len(labels)}")
    rel = lam / scale
    k = int(np.argmax(rel))
    ok_blocks = bool(rel[k] <= rtol)
    ok_P = bool(min_eig_P > 0)
    passed = ok_blocks and ok_P
    msg = (f"{'passed' if passed else 'FAILED'}: {lam.size} blocks of {what}; worst at {labels[k]} with "
           f"lambda_max = {lam[k]:.3e} ({'<=' if ok_blocks else '>'} threshold {rtol * scale[k]:.3e} = "
           f"{rtol:g} * max(1, ||block||)); min eig(P) = {min_eig_P:.3e}{'' if ok_P else ' (not > 0)'}")
    layout = extra.pop("block_max_eig", lam)
    return VerificationReport(passed, labels[k], float(lam[k]), float(rel[k]), float(rtol * scale[k]), float(rtol),
                              int(lam.size), float(min_eig_P), layout, msg, k, **extra)


