"""The energy gain that (42) bounds, measured on the linearized closed loop (41) along a run.

Theorem 2 guarantees, for the T-S closed loop (41) with zero initial state,

    sum_t [e^T Q1 e + e_bar^T Q2 e_bar + u_fb^T R u_fb] <= rho* sum_t [v_bar^T v_bar + r^T r]   (42)

for *every* disturbance sequence. The ratio (61) of one simulated run measures this quotient
for one random disturbance, which says little about the worst case (and with a non-zero initial
state it can be negative). This module measures the worst case itself: the largest energy gain
of the linear time-varying closed loop along a run over all disturbance sequences of the
horizon, by the Lanczos method (or the power iteration) on the finite-horizon input-output operator and its adjoint (a
backward recursion). It is what rho* bounds, so comparing the two is like with like:

* :func:`loop_along_run` assembles xi(t+1) = A(t) xi(t) + H(t) w(t), z(t) = C_z(t) xi(t) along
  the poses and reference of a run, either as the T-S interpolation ("fuzzy": covered by the
  certificate, so the gain must not exceed rho*) or with the exact linearization at the true
  heading and turn ("exact": what the robot actually does near the run);
* :func:`worst_case_gain` returns the largest squared gain over a set of disturbance channels
  (all of [v_bar; r], v_bar only, r only) and the worst disturbance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from repro_core.config import require_generator

from .design import TrackingController, loop_matrices
from .observer import ReferencePlan

__all__ = ["LoopTrajectory", "GainEstimate", "loop_along_run", "performance_output", "worst_case_gain",
           "disturbance_channels", "reference_start_pose"]


@dataclass(frozen=True)
class LoopTrajectory:
    """Linear time-varying closed loop xi(t+1) = A(t) xi + H(t) w, z(t) = C_z(t) xi, t = 0..T-1.

    Attributes
    ----------
    A : (T, n, n)
    H : (T, n, m)
    Cz : (T, p, n)      performance output [Q_bar^(1/2); R^(1/2) F(t)]
    model : str         "fuzzy" or "exact" (:func:`loop_along_run`), or "frozen"
    """

    A: np.ndarray = field(repr=False)
    H: np.ndarray = field(repr=False)
    Cz: np.ndarray = field(repr=False)
    model: str = ""

    def __post_init__(self):
        A, H, Cz = (np.asarray(a, float) for a in (self.A, self.H, self.Cz))
        if A.ndim != 3 or A.shape[1] != A.shape[2]:
            raise ValueError(f"A: expected shape (T, n, n), got {A.shape}")
        T, n = A.shape[:2]
        if H.ndim != 3 or H.shape[:2] != (T, n):
            raise ValueError(f"H: expected shape ({T}, {n}, m), got {H.shape}")
        if Cz.ndim != 3 or Cz.shape[0] != T or Cz.shape[2] != n:
            raise ValueError(f"Cz: expected shape ({T}, p, {n}), got {Cz.shape}")
        for name, a in (("A", A), ("H", H), ("Cz", Cz)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: contains non-finite entries")
            object.__setattr__(self, name, a)

    @property
    def horizon(self) -> int:
        """Number of steps T."""
        return self.A.shape[0]

    def response(self, w):
        """z(0..T-1) for the disturbances w (T, m) from xi(0) = 0."""
        xi = np.zeros(self.A.shape[1])
        z = np.empty((self.horizon, self.Cz.shape[1]))
        for t in range(self.horizon):
            z[t] = self.Cz[t] @ xi
            xi = self.A[t] @ xi + self.H[t] @ w[t]
        return z

    def adjoint(self, y):
        """The adjoint operator applied to outputs y (T, p): disturbances (T, m)."""
        mu = np.zeros(self.A.shape[1])         # mu(T) = 0
        out = np.empty((self.horizon, self.H.shape[2]))
        for t in range(self.horizon - 1, -1, -1):
            out[t] = self.H[t].T @ mu          # H(t)^T mu(t+1)
            mu = self.Cz[t].T @ y[t] + self.A[t].T @ mu
        return out


@dataclass(frozen=True)
class GainEstimate:
    """Largest squared energy gain found by :func:`worst_case_gain`.

    Attributes
    ----------
    gain_sq : float           sum z^T z / sum w^T w at the worst disturbance found
    disturbance : (T, m)      that disturbance (unit energy; zero outside the channels)
    iterations : int
    converged : bool          relative change of gain_sq below the tolerance
    channels : str            which disturbance entries were free
    """

    gain_sq: float
    disturbance: np.ndarray = field(repr=False)
    iterations: int = 0
    converged: bool = False
    channels: str = "all"

    def as_dict(self) -> dict:
        """Plain dict for results files (without the disturbance sequence)."""
        return {"gain_sq": self.gain_sq, "iterations": self.iterations, "converged": self.converged,
                "channels": self.channels}


def performance_output(ctrl: TrackingController, F):
    """C_z = [Q_bar^(1/2); R^(1/2) F] of the performance output of (42) (u_fb = F xi)."""
    w, V = np.linalg.eigh(ctrl.Q_bar)
    Qh = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
    r, U = np.linalg.eigh(ctrl.R)
    return np.vstack([Qh, ((U * np.sqrt(r)) @ U.T) @ F])


def loop_along_run(ctrl: TrackingController, poses, plan: ReferencePlan, *, model="fuzzy") -> LoopTrajectory:
    """The closed loop (41) linearized along a run: one :func:`~nlos_repro.tracking.design.loop_matrices`
    per step.

    Parameters
    ----------
    ctrl : TrackingController
    poses : array_like, shape (T+1, 3) or more steps
        Poses along the run (the premises: heading for the rotations and the observer gain,
        position for the output matrix sum_j alpha_j C_j).
    plan : ReferencePlan
        Step lengths ``dd_r`` and turns ``dth_r`` of the reference (the controller's premises).
    model : {"fuzzy", "exact"}
        See :func:`~nlos_repro.tracking.design.loop_matrices`.

    Returns
    -------
    LoopTrajectory
        T = ``plan.dd_r.size`` steps.
    """
    poses = np.asarray(poses, float)
    T = plan.dd_r.size
    if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] < T:
        raise ValueError(f"poses: expected shape (>= {T}, 3), got {poses.shape}")
    alpha = ctrl.ts.memberships(poses[:T])
    C_t = np.einsum("tj,jkl->tkl", alpha, ctrl.observer.C)
    A, H, Cz = [], [], []
    for t in range(T):
        lp = loop_matrices(ctrl, poses[t, 2], plan.dth_r[t], plan.dd_r[t], C_t[t], model=model)
        A.append(lp.A)
        H.append(lp.H)
        Cz.append(performance_output(ctrl, lp.F))
    return LoopTrajectory(np.stack(A), np.stack(H), np.stack(Cz), model)


def reference_start_pose(plan: ReferencePlan) -> np.ndarray:
    """The pose on the reference at t = 0 (position X_r(0), heading of its first chord): e(0) = 0.

    Started there with X_hat(0) = X(0) (and biases zero at t = 0) the closed loop has zero
    initial state, the premise of (42) without the initial-state term.
    """
    return np.array([plan.X_r[0, 0], plan.X_r[0, 1], plan.theta_c[0]])


def disturbance_channels(ctrl: TrackingController) -> dict:
    """Masks over w = [v_bar; r] of (41): ``{"all", "v_bar", "r"}`` -> boolean (m,)."""
    nv = ctrl.observer.H.shape[1]
    m = nv + 3
    v = np.zeros(m, bool)
    v[:nv] = True
    return {"all": np.ones(m, bool), "v_bar": v, "r": ~v}


def worst_case_gain(loop: LoopTrajectory, rng: np.random.Generator, *, channels=None, label="all",
                    max_iterations=500, rtol=1e-10, method="lanczos") -> GainEstimate:
    """Largest squared energy gain of ``loop`` from xi(0) = 0 over the horizon.

    The squared gain is the largest eigenvalue of T* T (T the input-output operator, T* its
    adjoint, a backward recursion), restricted to the entries of w selected by ``channels``.

    * ``method="lanczos"`` (default): the implicitly restarted Lanczos method (ARPACK through
      :func:`scipy.sparse.linalg.eigsh`) on T* T, started from a random disturbance. It needs
      far fewer products with T* T than the power iteration when the two largest singular
      values are close (measured on the loops of notebook 03 by ``benchmarks/bench_gain.py``).
    * ``method="power"``: the power iteration w <- T* T w / ||T* T w||; its Rayleigh quotient
      increases monotonically to the largest eigenvalue.

    Either way the gain returned is ||T w||^2 of the unit disturbance w found, so it is a lower
    bound on the worst case even when the method stops early (``converged=False``), and exact at
    convergence unless the start is orthogonal to the top singular vector (a random start is
    not, with probability one).

    Parameters
    ----------
    loop : LoopTrajectory
    rng : numpy.random.Generator
        Draws the starting disturbance.
    channels : array_like of bool, shape (m,), optional
        Free disturbance entries (default: all).
    label : str
        Name of the channel set, kept in the result.
    max_iterations : int
        Power iteration: products with T* T; Lanczos: ARPACK restarts.
    rtol : float
        Power iteration: stop when the gain changes by less than ``rtol`` relative in one
        iteration; Lanczos: ARPACK's relative accuracy of the eigenvalue.
    method : {"lanczos", "power"}

    Returns
    -------
    GainEstimate
        ``iterations`` counts the products with T* T. A gain of exactly 0 means no selected
        channel reaches the performance output.
    """
    require_generator(rng)
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise ValueError(f"max_iterations: must be a positive integer, got {max_iterations!r}")
    if not (np.isfinite(rtol) and rtol > 0):
        raise ValueError(f"rtol: must be positive, got {rtol!r}")
    if method not in ("lanczos", "power"):
        raise ValueError(f"method: expected 'lanczos' or 'power', got {method!r}")
    m = loop.H.shape[2]
    mask = np.ones(m, bool) if channels is None else np.asarray(channels, bool)
    if mask.shape != (m,):
        raise ValueError(f"channels: expected a boolean mask of shape ({m},), got {mask.shape}")
    if not mask.any():
        raise ValueError("channels: selects no disturbance entry")
    w = rng.standard_normal((loop.horizon, m)) * mask
    w /= np.linalg.norm(w)
    if method == "lanczos":
        return _lanczos_gain(loop, w, mask, label, int(max_iterations), float(rtol))
    gain, converged, it = 0.0, False, 0
    for it in range(1, int(max_iterations) + 1):
        z = loop.response(w)
        new = float(np.sum(z * z))
        if new == 0.0:
            return GainEstimate(0.0, w, it, True, label)
        g = loop.adjoint(z) * mask
        w = g / np.linalg.norm(g)
        if abs(new - gain) <= rtol * new:
            gain, converged = new, True
            break
        gain = new
    z = loop.response(w)
    return GainEstimate(max(gain, float(np.sum(z * z))), w, it, converged, label)


# ----------------------------------------------------------------------------- private


def _lanczos_gain(loop: LoopTrajectory, w0, mask, label, max_restarts, rtol) -> GainEstimate:
    """:func:`worst_case_gain` by ARPACK's Lanczos method on T* T (masked), from the unit start ``w0``."""
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigsh

    shape = w0.shape
    count = [0]

    def normal(x):
        count[0] += 1
        return (loop.adjoint(loop.response(x.reshape(shape) * mask)) * mask).ravel()

    if not np.any(loop.response(w0)):   # a random start unseen: (with probability one) no channel reaches z
        return GainEstimate(0.0, w0, 1, True, label)
    n = w0.size
    op = LinearOperator((n, n), matvec=normal, dtype=float)
    try:
        _, vecs = eigsh(op, k=1, which="LA", v0=w0.ravel(), tol=rtol, maxiter=max_restarts)
        converged = True
    except ArpackNoConvergence as exc:
        vecs, converged = exc.eigenvectors, False
        if vecs is None or vecs.shape[1] == 0:
            vecs = w0.reshape(-1, 1)
    w = vecs[:, 0].reshape(shape) * mask
    w /= np.linalg.norm(w)
    z = loop.response(w)
    return GainEstimate(float(np.sum(z * z)), w, count[0], converged, label)
