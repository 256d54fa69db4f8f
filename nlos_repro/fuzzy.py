"""Takagi-Sugeno fuzzy model of the localization system: paper eqs. (9)-(10) and (60).

The premise variables are x, y and theta (Section V). Each has a one-dimensional
partition of unity (triangular memberships peaked at the operating points of (60), with
shoulders outside the outer points; circular on the heading), and the J = 3 x 3 x 3 = 27
rule memberships are their products (10). Rule ``i`` has indices ``(ix, iy, itheta)`` with
``i = (ix * ny + iy) * ntheta + itheta``.

Local models. The output map C(X) is nonlinear in (x, y) only; the heading row is exactly
linear. B(X) depends on theta only. So the local C_i depend on the (x, y) cell alone (9
distinct matrices over 27 rules) and the B_i on the heading rule alone (3 distinct).
B_i = B(theta_i) exactly. For the TDOA rows the paper gives no construction, and four of
its nine (x, y) operating points sit on receivers, where the Jacobian is 0/0. The
constructions offered:

``"cell_lsq"`` (used)
    Membership-weighted least-squares *affine* fit over the room:
    min sum_g alpha_i(p_g) |h(p_g) - G_i p_g - c_i|^2 on a dense grid p_g. Defined for
    every cell (the fit integrates h, it never differentiates it at a point).
``"shifted_jacobian"``
    Affine linearization at the operating point, with points on a receiver moved
    ``receiver_shift`` metres towards the room centre.
``"jacobian"``
    Affine linearization at the operating point as printed; raises
    :class:`SingularOperatingPointError` where it is 0/0.
``"linear_lsq"``
    Membership-weighted least-squares fit *without* offset, the paper's literal form
    Z = C_i X: shows why an offset is needed.

The affine offsets c_i do not change Theorem 1: the plant and filter outputs carry the
same sum_i alpha_i c_i, which cancels in the estimation error (18).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from repro_core.linsys import group_identical

from .config import LOCAL_MODELS, SectionV
from .model import input_matrix, output_jacobian, output_map

__all__ = [
    "TSModel",
    "SingularOperatingPointError",
    "triangular_memberships",
    "circular_memberships",
    "polygon_weights",
    "sector_heading_model",
    "build_ts_model",
    "approximation_error",
    "input_matrix_error",
    "CONSTRUCTIONS",
]

#: The constructions :func:`build_ts_model` knows (the names are configuration vocabulary).
CONSTRUCTIONS = LOCAL_MODELS


class SingularOperatingPointError(ValueError):
    """An operating point where the Jacobian of C(X) is undefined (on a receiver)."""


@dataclass(frozen=True)
class TSModel:
    """A T-S fuzzy model (9)-(10) of the pose dynamics and the TDOA + heading output.

    Attributes
    ----------
    x_points, y_points : numpy.ndarray
        Operating points of x and y (m).
    theta_points : numpy.ndarray
        Operating points of the heading (rad).
    rules : numpy.ndarray, shape (J, 3)
        Indices (ix, iy, itheta) of each rule.
    operating_points : numpy.ndarray, shape (J, 3)
        (x_i, y_i, theta_i) of each rule.
    C_local : numpy.ndarray, shape (J, 4, 3)
        Local output matrices C_i of (9).
    c_offset : numpy.ndarray, shape (J, 4)
        Local output offsets (zero for ``"linear_lsq"``; see the module notes).
    B_local : numpy.ndarray, shape (J, 3, 2)
        Local input matrices B_i = B(theta_i).
    construction : str
        How ``C_local`` was obtained.
    heading_vertices : numpy.ndarray, shape (k, 2), optional
        None (default): the heading rules are points on the circle with triangular memberships
        (:func:`circular_memberships`), B_i = B(theta_i), which interpolates B(theta). Set
        (:func:`sector_heading_model`): vertex g stands for (cos theta, sin theta) =
        ``heading_vertices[g]``, the vertices of a polygon around the unit circle, with
        memberships :func:`polygon_weights` that reproduce (cos theta, sin theta) exactly, so every
        matrix affine in (cos theta, sin theta) -- B(theta) among them -- is exactly the
        membership-weighted sum of its vertex values (sector-nonlinearity construction).
    """

    x_points: np.ndarray
    y_points: np.ndarray
    theta_points: np.ndarray
    rules: np.ndarray
    operating_points: np.ndarray
    C_local: np.ndarray
    c_offset: np.ndarray
    B_local: np.ndarray
    construction: str
    heading_vertices: np.ndarray | None = None

    @property
    def n_rules(self) -> int:
        """Number of rules J."""
        return self.rules.shape[0]

    def memberships(self, states):
        """Normalized rule memberships alpha_i(epsilon) of (10).

        Parameters
        ----------
        states : array_like, shape (..., 3)
            Premise variables (x, y, theta).

        Returns
        -------
        numpy.ndarray, shape (..., J)
            Non-negative, summing to one over the last axis.
        """
        states = np.asarray(states, dtype=float)
        if states.shape[-1:] != (3,):
            raise ValueError(f"states: last axis must have length 3, got shape {states.shape}")
        mx = triangular_memberships(states[..., 0], self.x_points)
        my = triangular_memberships(states[..., 1], self.y_points)
        mt = self.heading_memberships(states[..., 2])
        prod = mx[..., :, None, None] * my[..., None, :, None] * mt[..., None, None, :]
        return prod.reshape(*states.shape[:-1], -1)

    def heading_memberships(self, theta):
        """Memberships of the heading rules at headings ``theta`` (any shape) -> shape + (k,)."""
        theta = np.asarray(theta, dtype=float)
        if self.heading_vertices is None:
            return circular_memberships(theta, self.theta_points)
        return polygon_weights(np.stack([np.cos(theta), np.sin(theta)], axis=-1), self.heading_vertices)

    @property
    def heading_cos_sin(self) -> np.ndarray:
        """(k, 2): the (cos theta, sin theta) each heading rule stands for (vertex values)."""
        if self.heading_vertices is None:
            return np.stack([np.cos(self.theta_points), np.sin(self.theta_points)], axis=-1)
        return np.asarray(self.heading_vertices, float)

    def output(self, states):
        """Fuzzy output sum_i alpha_i (C_i X + c_i), the model of C(X) in (10)."""
        states = np.asarray(states, dtype=float)
        alpha = self.memberships(states)
        local = np.einsum("jkl,...l->...jk", self.C_local, states) + self.c_offset
        return np.einsum("...j,...jk->...k", alpha, local)

    def input_matrix(self, states):
        """Fuzzy input matrix sum_i alpha_i B_i, the model of B(X) in (10)."""
        alpha = self.memberships(states)
        return np.einsum("...j,jkl->...kl", alpha, self.B_local)

    def distinct_output_matrices(self):
        """Group the rules by identical C_i.

        Returns
        -------
        unique : numpy.ndarray, shape (K, 4, 3)
            The distinct local output matrices, in order of first occurrence
            (:func:`repro_core.linsys.group_identical`).
        index : numpy.ndarray, shape (J,)
            ``unique[index[i]]`` is C_i.
        """
        reps, index = group_identical(self.C_local)
        return self.C_local[reps], index


def triangular_memberships(values, points):
    """Triangular partition of unity on a line, with shoulders at both ends.

    Parameters
    ----------
    values : array_like
        Points at which to evaluate, any shape.
    points : array_like, shape (k,)
        Strictly increasing peaks.

    Returns
    -------
    numpy.ndarray, shape values.shape + (k,)
        Membership of each value in each set; rows sum to one.
    """
    values = np.asarray(values, dtype=float)
    points = np.asarray(points, dtype=float)
    if points.ndim != 1 or points.size < 1 or np.any(np.diff(points) <= 0):
        raise ValueError(f"points: expected a strictly increasing 1-D sequence, got {points!r}")
    k = points.size
    if k == 1:
        return np.ones(values.shape + (1,))
    clipped = np.clip(values, points[0], points[-1])
    idx = np.clip(np.searchsorted(points, clipped, side="right") - 1, 0, k - 2)
    frac = (clipped - points[idx]) / (points[idx + 1] - points[idx])
    out = np.zeros(values.shape + (k,))
    np.put_along_axis(out, idx[..., None], (1.0 - frac)[..., None], axis=-1)
    upper = np.take_along_axis(out, (idx + 1)[..., None], axis=-1) + frac[..., None]
    np.put_along_axis(out, (idx + 1)[..., None], upper, axis=-1)
    return out


def circular_memberships(angles, points):
    """Triangular partition of unity on the circle (angles in radians).

    Neighbouring sets (in the order of the points around the circle) overlap linearly,
    including the gap from the last point back to the first.

    Parameters
    ----------
    angles : array_like
        Angles in radians, any shape (wrapped internally).
    points : array_like, shape (k,)
        Distinct peaks in radians (any order; wrapped to [0, 2 pi)).

    Returns
    -------
    numpy.ndarray, shape angles.shape + (k,)
        Memberships in the order of ``points``; rows sum to one.
    """
    angles = np.asarray(angles, dtype=float)
    points = np.asarray(points, dtype=float)
    k = points.size
    if points.ndim != 1 or k < 1:
        raise ValueError(f"points: expected a non-empty 1-D sequence, got {points!r}")
    if k == 1:
        return np.ones(angles.shape + (1,))
    two_pi = 2.0 * np.pi
    wrapped = np.mod(points, two_pi)
    order = np.argsort(wrapped)
    sorted_pts = wrapped[order]
    if np.any(np.diff(sorted_pts) <= 0):
        raise ValueError(f"points: headings must be distinct modulo 2 pi, got {points!r}")
    ext = np.append(sorted_pts, sorted_pts[0] + two_pi)
    a = np.mod(angles, two_pi)
    a = np.where(a < sorted_pts[0], a + two_pi, a)
    idx = np.clip(np.searchsorted(ext, a, side="right") - 1, 0, k - 1)
    frac = (a - ext[idx]) / (ext[idx + 1] - ext[idx])
    sorted_out = np.zeros(angles.shape + (k,))
    np.put_along_axis(sorted_out, idx[..., None], (1.0 - frac)[..., None], axis=-1)
    nxt = (idx + 1) % k
    upper = np.take_along_axis(sorted_out, nxt[..., None], axis=-1) + frac[..., None]
    np.put_along_axis(sorted_out, nxt[..., None], upper, axis=-1)
    out = np.empty_like(sorted_out)
    out[..., order] = sorted_out
    return out


def polygon_weights(points, vertices, *, atol=1e-12, outside="raise"):
    """Non-negative weights of the vertices of a convex polygon that reproduce each point.

    For a point p inside the polygon, weights w >= 0 with sum w = 1 and sum w_g v_g = p:
    barycentric coordinates in the triangle of the fan triangulation from vertex 0 that
    contains p (unique for a triangle; continuous in p for any polygon).

    Parameters
    ----------
    points : array_like, shape (..., 2)
    vertices : array_like, shape (k, 2)
        Vertices of a convex polygon (any order: they are sorted around their centroid), k >= 3.
    atol : float
        Tolerance on "inside".
    outside : {"raise", "shoulder"}
        A point outside the polygon raises, or ("shoulder") gets the weights of the best fan
        triangle with the negative ones set to zero and the rest renormalised -- a shoulder, as
        triangular memberships have beyond their last point; it no longer reproduces the point.

    Returns
    -------
    numpy.ndarray, shape (..., k)

    Raises
    ------
    ValueError
        If a point lies outside the polygon and ``outside="raise"``.
    """
    P = np.asarray(points, dtype=float)
    V = np.asarray(vertices, dtype=float)
    if V.ndim != 2 or V.shape[1] != 2 or V.shape[0] < 3:
        raise ValueError(f"vertices: expected shape (k >= 3, 2), got {V.shape}")
    if P.shape[-1:] != (2,):
        raise ValueError(f"points: last axis must have length 2, got shape {P.shape}")
    k = V.shape[0]
    cen = V.mean(axis=0)
    order = np.argsort(np.arctan2(V[:, 1] - cen[1], V[:, 0] - cen[0]))
    V = V[order]
    flat = P.reshape(-1, 2)
    best = np.full(flat.shape[0], -np.inf)
    out = np.zeros((flat.shape[0], k))
    for t in range(1, k - 1):
        a, b, c = V[0], V[t], V[t + 1]
        T = np.column_stack([b - a, c - a])
        lam_bc = np.linalg.solve(T, (flat - a).T).T            # (N, 2)
        lam = np.column_stack([1.0 - lam_bc.sum(axis=1), lam_bc])
        score = lam.min(axis=1)
        take = score > best
        best = np.where(take, score, best)
        rows = np.flatnonzero(take)
        out[rows] = 0.0
        out[rows, 0], out[rows, t], out[rows, t + 1] = lam[rows, 0], lam[rows, 1], lam[rows, 2]
    if outside not in ("raise", "shoulder"):
        raise ValueError(f"outside: must be 'raise' or 'shoulder', got {outside!r}")
    if outside == "raise" and np.any(best < -atol):
        raise ValueError(f"points: {int(np.sum(best < -atol))} point(s) lie outside the polygon")
    out = np.clip(out, 0.0, None)                              # round-off below atol only
    out /= out.sum(axis=1, keepdims=True)
    unsorted = np.empty_like(out)
    unsorted[:, order] = out
    return unsorted.reshape(*P.shape[:-1], k)


def sector_heading_model(ts: TSModel) -> TSModel:
    """The same T-S model with the heading rules replaced by an exact sector construction.

    The heading rules become the vertices of the regular polygon circumscribed about the unit
    circle with vertex directions ``ts.theta_points`` (which must be equally spaced, at least
    3): v_g = (cos theta_g, sin theta_g) / cos(pi / k). The memberships :func:`polygon_weights`
    of (cos theta, sin theta) reproduce it exactly, so B(theta) = sum_g mu_g(theta) B(v_g) at
    every heading (B_i = B(v_g) of the rule's heading vertex), and so does every other matrix
    affine in (cos theta, sin theta). The vertices lie outside the circle (|v_g| = 1/cos(pi/k)):
    the price of exactness is a larger hull, hence conservatism.

    Raises
    ------
    ValueError
        If the heading points are fewer than 3 or not equally spaced.
    """
    th = np.mod(np.asarray(ts.theta_points, float), 2 * np.pi)
    k = th.size
    if k < 3:
        raise ValueError(f"ts.theta_points: the sector construction needs at least 3 headings, got {k}")
    order = np.argsort(th)
    gaps = np.diff(np.append(th[order], th[order][0] + 2 * np.pi))
    if not np.allclose(gaps, 2 * np.pi / k, atol=1e-9):
        raise ValueError(f"ts.theta_points: must be equally spaced for the circumscribed polygon, got gaps "
                         f"{np.rad2deg(gaps).round(6).tolist()} deg")
    V = np.stack([np.cos(th), np.sin(th)], axis=-1) / np.cos(np.pi / k)
    B = np.stack([[[c, 0.0], [s_, 0.0], [0.0, 1.0]] for c, s_ in V])   # B(X) of (6) at the vertex
    return replace(ts, B_local=B[ts.rules[:, 2].astype(int)], heading_vertices=V)


def build_ts_model(cfg: SectionV, construction: str | None = None, *, n_grid: int = 201) -> TSModel:
    """Build the 27-rule T-S model of (9) for the operating points (60).

    Parameters
    ----------
    cfg : SectionV
        Receivers, c, operating points, ``local_model`` and ``receiver_shift``.
    construction : str, optional
        Overrides ``cfg.local_model``; one of :data:`CONSTRUCTIONS`.
    n_grid : int, optional
        Grid points per axis for the least-squares constructions.

    Returns
    -------
    TSModel

    Raises
    ------
    SingularOperatingPointError
        For ``"jacobian"`` when an operating point lies on a receiver.
    """
    construction = cfg.local_model if construction is None else construction
    if construction not in CONSTRUCTIONS:
        raise ValueError(f"construction: must be one of {CONSTRUCTIONS}, got {construction!r}")
    if int(n_grid) != n_grid or n_grid < 3:
        raise ValueError(f"n_grid: must be an integer >= 3, got {n_grid!r}")
    xp = np.asarray(cfg.x_points, dtype=float)
    yp = np.asarray(cfg.y_points, dtype=float)
    tp = cfg.theta_points
    cells = [(ix, iy) for ix in range(xp.size) for iy in range(yp.size)]
    if construction == "global_lsq":
        gains, offsets = _fit_blended(cfg, xp, yp, cells, n_grid=int(n_grid))
    elif construction in ("cell_lsq", "linear_lsq"):
        gains, offsets = _fit_cells(cfg, xp, yp, cells, affine=construction == "cell_lsq", n_grid=int(n_grid))
    else:
        gains, offsets = _linearize_cells(cfg, xp, yp, cells, shift=construction == "shifted_jacobian")
    rules, ops, C_local, c_off, B_local = [], [], [], [], []
    B_theta = input_matrix(tp)
    for cell, (ix, iy) in enumerate(cells):
        C = np.zeros((4, 3))
        C[:3, :2] = gains[cell]
        C[3, 2] = 1.0
        offset = np.append(offsets[cell], 0.0)
        for it in range(tp.size):
            rules.append((ix, iy, it))
            ops.append((xp[ix], yp[iy], tp[it]))
            C_local.append(C)
            c_off.append(offset)
            B_local.append(B_theta[it])
    return TSModel(
        x_points=xp,
        y_points=yp,
        theta_points=tp,
        rules=np.array(rules, dtype=int),
        operating_points=np.array(ops),
        C_local=np.array(C_local),
        c_offset=np.array(c_off),
        B_local=np.array(B_local),
        construction=construction,
    )


def approximation_error(ts: TSModel, cfg: SectionV, *, n_grid: int = 121):
    """Error of the fuzzy output model against C(X) over the room.

    Parameters
    ----------
    ts : TSModel
        The fuzzy model.
    cfg : SectionV
        Receivers, c and the room.
    n_grid : int, optional
        Evaluation grid points per axis (deliberately not the fitting grid).

    Returns
    -------
    dict
        ``x``, ``y`` (grid axes), ``error`` (n_grid, n_grid, 3) TDOA error in ns
        (fuzzy - exact, indexed [iy, ix]), ``max_ns``, ``rms_ns`` (over the grid and the
        three TDOAs) and ``max_m``, ``rms_m`` (the same times c: metres of range
        difference).
    """
    room = np.asarray(cfg.room, dtype=float)
    xs = np.linspace(room[0], room[1], n_grid)
    ys = np.linspace(room[2], room[3], n_grid)
    gx, gy = np.meshgrid(xs, ys)
    states = np.stack([gx, gy, np.zeros_like(gx)], axis=-1)
    exact = output_map(states, cfg.receivers_array, cfg.c)[..., :3]
    approx = ts.output(states)[..., :3]
    err = approx - exact
    return {
        "x": xs,
        "y": ys,
        "error": err,
        "max_ns": float(np.max(np.abs(err))),
        "rms_ns": float(np.sqrt(np.mean(err**2))),
        "max_m": float(np.max(np.abs(err)) * cfg.c),
        "rms_m": float(np.sqrt(np.mean(err**2)) * cfg.c),
    }


def input_matrix_error(theta_points, *, n_grid: int = 721):
    """Error of the interpolated input matrix sum_i alpha_i B(theta_i) over the circle.

    Parameters
    ----------
    theta_points : array_like
        Heading operating points (rad).
    n_grid : int, optional
        Number of headings evaluated on [0, 2 pi).

    Returns
    -------
    dict
        ``theta`` (rad), ``gain`` (length of the interpolated (cos, sin) column: 1 is
        exact), ``direction_error`` (rad), ``max_error`` (largest norm of the error of
        the first column of B).
    """
    theta = np.linspace(0.0, 2 * np.pi, n_grid, endpoint=False)
    alpha = circular_memberships(theta, theta_points)
    B_pts = input_matrix(np.asarray(theta_points, dtype=float))
    approx = np.einsum("tj,jkl->tkl", alpha, B_pts)[:, :2, 0]
    exact = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    gain = np.linalg.norm(approx, axis=-1)
    direction = np.angle(np.exp(1j * (np.arctan2(approx[:, 1], approx[:, 0]) - theta)))
    return {
        "theta": theta,
        "gain": gain,
        "direction_error": direction,
        "max_error": float(np.max(np.linalg.norm(approx - exact, axis=-1))),
    }


# ----------------------------------------------------------------------------- helpers


def _tdoa(points, cfg):
    states = np.concatenate([points, np.zeros(points.shape[:-1] + (1,))], axis=-1)
    return output_map(states, cfg.receivers_array, cfg.c)[..., :3]


def _fitting_grid(cfg, xp, yp, n_grid):
    room = np.asarray(cfg.room, dtype=float)
    xs = np.linspace(room[0], room[1], n_grid)
    ys = np.linspace(room[2], room[3], n_grid)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    pts = np.stack([gx.ravel(), gy.ravel()], axis=-1)
    mx = triangular_memberships(pts[:, 0], xp)
    my = triangular_memberships(pts[:, 1], yp)
    return pts, _tdoa(pts, cfg), mx, my


def _fit_blended(cfg, xp, yp, cells, *, n_grid):
    pts, h, mx, my = _fitting_grid(cfg, xp, yp, n_grid)
    alpha = np.stack([mx[:, ix] * my[:, iy] for ix, iy in cells], axis=1)
    regressors = np.hstack([pts, np.ones((pts.shape[0], 1))])
    design = (alpha[:, :, None] * regressors[:, None, :]).reshape(pts.shape[0], -1)
    coef, *_ = np.linalg.lstsq(design, h, rcond=None)
    coef = coef.reshape(len(cells), 3, 3)
    return [c[:2].T for c in coef], [c[2] for c in coef]


def _fit_cells(cfg, xp, yp, cells, *, affine, n_grid):
    pts, h, mx, my = _fitting_grid(cfg, xp, yp, n_grid)
    design = np.hstack([pts, np.ones((pts.shape[0], 1))]) if affine else pts
    gains, offsets = [], []
    for ix, iy in cells:
        w = np.sqrt(mx[:, ix] * my[:, iy])
        coef, *_ = np.linalg.lstsq(design * w[:, None], h * w[:, None], rcond=None)
        gains.append(coef[:2].T)
        offsets.append(coef[2] if affine else np.zeros(3))
    return gains, offsets


def _linearize_cells(cfg, xp, yp, cells, *, shift):
    rec = cfg.receivers_array
    room = np.asarray(cfg.room, dtype=float)
    centre = np.array([(room[0] + room[1]) / 2, (room[2] + room[3]) / 2])
    gains, offsets = [], []
    for ix, iy in cells:
        p = np.array([xp[ix], yp[iy]])
        on_receiver = np.min(np.linalg.norm(rec - p, axis=1)) < cfg.receiver_shift
        if on_receiver and shift:
            direction = (centre - p) / np.linalg.norm(centre - p)
            p = p + cfg.receiver_shift * direction
        jac = output_jacobian(np.append(p, 0.0), rec, cfg.c)[:3, :2]
        if not np.all(np.isfinite(jac)):
            raise SingularOperatingPointError(
                f"operating point (x, y) = ({p[0]:g}, {p[1]:g}) lies on a receiver: the Jacobian of "
                "C(X) is 0/0 there (paper (60)); use construction 'cell_lsq' or 'shifted_jacobian'"
            )
        gains.append(jac)
        offsets.append(_tdoa(p, cfg) - jac @ p)
    return gains, offsets
