"""Robot-frame tracking error of the variant: exact dynamics (sympy) and their linearization.

The error ``e = [R(theta)^T (p_r - p); theta_r - theta]`` (Kanayama et al. 1990) of the
robot (24) against a reference moving along the chord of the reference model (33), its
exact one-step map, the Jacobians A(dd_r, dth_r), B(dd_r, dth_r) and H_v(theta, dth_r) at
e = 0 (the local models of the controller rules, in the role of A_i, B_i of (26)), and
G(theta), the coupling of the observer error of (39) into e used in the closed loop (41).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp

__all__ = [
    "error_model_expr",
    "linear_error_model",
    "disturbance_matrix",
    "coupling_matrix",
    "error_step_exact",
    "robot_frame_error",
    "vertex_error_model",
    "vertex_disturbance_matrix",
    "vertex_coupling_matrix",
    "vertex_input_matrix",
]


@lru_cache(maxsize=1)
def error_model_expr():
    """Exact discrete-time robot-frame error dynamics and their linearization at e = 0.

    Returns
    -------
    dict
        ``symbols`` (e, dd_r, dth_r, du, f, v, theta), ``next`` (exact e(t+1), 3x1),
        ``A``, ``B``, ``H_v`` (Jacobians at e = du = f = v = 0) and ``G``, the Jacobian
        -de/dX of the error map at e = 0 (so e_hat - e ~= G (X - X_hat)).
    """
    e1, e2, e3 = sp.symbols("e_1 e_2 e_3", real=True)
    ddr, dthr = sp.symbols(r"\Delta{d}_r \Delta\theta_r", real=True)
    du1, du2 = sp.symbols(r"\delta{u}_1 \delta{u}_2", real=True)
    f1, f2 = sp.symbols("f_1 f_2", real=True)
    v1, v2, v3 = sp.symbols("v_1 v_2 v_3", real=True)
    th = sp.Symbol("theta", real=True)
    rot_t = lambda a: sp.Matrix([[sp.cos(a), sp.sin(a)], [-sp.sin(a), sp.cos(a)]])  # R(a)^T
    e = sp.Matrix([e1, e2, e3])
    # robot: Delta d = dd_r + du1 + f1, Delta theta = dth_r + du2 + f2 (+ v)
    inner = sp.Matrix([e1 + ddr * sp.cos(e3) - (ddr + du1 + f1), e2 + ddr * sp.sin(e3)]) - rot_t(th) * sp.Matrix([v1, v2])
    w = dthr + du2 + f2 + v3
    nxt = sp.Matrix.vstack(rot_t(w) * inner, sp.Matrix([e3 - du2 - f2 - v3]))
    zero = {s: 0 for s in (e1, e2, e3, du1, du2, f1, f2, v1, v2, v3)}
    A = sp.simplify(nxt.jacobian(e).subs(zero))
    B = sp.simplify(nxt.jacobian(sp.Matrix([du1, du2])).subs(zero))
    Hv = sp.simplify(nxt.jacobian(sp.Matrix([v1, v2, v3])).subs(zero))
    # error map and its Jacobian w.r.t. the pose
    x, y, xr, yr, thr = sp.symbols("x y x_r y_r theta_r", real=True)
    emap = sp.Matrix.vstack(rot_t(th) * sp.Matrix([xr - x, yr - y]), sp.Matrix([thr - th]))
    J = emap.jacobian(sp.Matrix([x, y, th]))
    # at e = 0: p = p_r, theta = theta_r
    G = sp.simplify(-J.subs({xr: x, yr: y, thr: th}))
    return {
        "symbols": {"e": e, "dd_r": ddr, "dth_r": dthr, "du": sp.Matrix([du1, du2]), "f": sp.Matrix([f1, f2]),
                    "v": sp.Matrix([v1, v2, v3]), "theta": th},
        "next": nxt, "A": A, "B": B, "H_v": Hv, "G": G, "error_map": emap,
    }


def linear_error_model(dd_r, dth_r):
    """A(dd_r, dth_r) (3x3) and B(dd_r, dth_r) (3x2) of the linearized error dynamics."""
    f = _error_functions()
    return np.array(f["A"](float(dd_r), float(dth_r)), float), np.array(f["B"](float(dd_r), float(dth_r)), float)


def disturbance_matrix(theta, dth_r):
    """H_v(theta, dth_r) = de(t+1)/dv at e = 0 (3x3, orthogonal up to sign)."""
    return np.array(_error_functions()["H_v"](float(theta), float(dth_r)), float)


def coupling_matrix(theta):
    """G(theta) = -de/dX at e = 0 (3x3): e_hat - e ~= G (X - X_hat)."""
    return np.array(_error_functions()["G"](float(theta)), float)


def vertex_error_model(dd_r, c_w, s_w):
    """A, B of the linearized error model with (cos dth_r, sin dth_r) replaced by (c_w, s_w).

    A and B are affine in (c_w, s_w) for a fixed dd_r (and in dd_r for fixed (c_w, s_w)), so a
    convex combination of vertices (c_w, s_w) that reproduces (cos dth_r, sin dth_r) reproduces
    A(dd_r, dth_r), B(dd_r, dth_r) exactly -- the sector-nonlinearity construction of the T-S
    model. ``vertex_error_model(d, cos w, sin w) == linear_error_model(d, w)``.
    """
    f = _vertex_functions()
    return np.array(f["A"](float(dd_r), float(c_w), float(s_w)), float), np.array(f["B"](float(dd_r), float(c_w), float(s_w)), float)


def vertex_disturbance_matrix(c_h, s_h, c_w, s_w):
    """H_v with (cos theta, sin theta) -> (c_h, s_h) and (cos dth_r, sin dth_r) -> (c_w, s_w)
    (bilinear in the two pairs)."""
    return np.array(_vertex_functions()["H_v"](float(c_h), float(s_h), float(c_w), float(s_w)), float)


def vertex_coupling_matrix(c_h, s_h):
    """G with (cos theta, sin theta) -> (c_h, s_h) (affine)."""
    return np.array(_vertex_functions()["G"](float(c_h), float(s_h)), float)


def vertex_input_matrix(c_h, s_h):
    """B(X) of (6) with (cos theta, sin theta) -> (c_h, s_h): [[c_h, 0], [s_h, 0], [0, 1]]."""
    return np.array([[float(c_h), 0.0], [float(s_h), 0.0], [0.0, 1.0]])


def error_step_exact(e, dd_r, dth_r, du, f, v, theta):
    """Exact e(t+1) of :func:`error_model_expr` (vectorized over leading axes)."""
    fn = _error_functions()["next"]
    e, du, f, v = (np.asarray(a, float) for a in (e, du, f, v))
    out = fn(e[..., 0], e[..., 1], e[..., 2], dd_r, dth_r, du[..., 0], du[..., 1], f[..., 0], f[..., 1],
             v[..., 0], v[..., 1], v[..., 2], theta)
    return np.stack(np.broadcast_arrays(*out), axis=-1)


def robot_frame_error(poses, p_r, theta_r):
    """e = [R(theta)^T (p_r - p); wrap(theta_r - theta)] for poses (..., 3)."""
    poses = np.asarray(poses, float)
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    dx = p_r[..., 0] - poses[..., 0]
    dy = p_r[..., 1] - poses[..., 1]
    et = np.angle(np.exp(1j * (theta_r - poses[..., 2])))
    return np.stack([c * dx + s * dy, -s * dx + c * dy, et], axis=-1)


# ----------------------------------------------------------------------------- private


@lru_cache(maxsize=1)
def _vertex_functions():
    """A, B, H_v, G with the cosines and sines of theta and dth_r as free symbols."""
    ex = error_model_expr()
    s = ex["symbols"]
    th, w = s["theta"], s["dth_r"]
    ch, sh, cw, sw = sp.symbols("c_h s_h c_w s_w", real=True)
    sub = {sp.cos(th): ch, sp.sin(th): sh, sp.cos(w): cw, sp.sin(w): sw}

    def vertex(M):
        out = sp.expand(sp.expand_trig(M)).subs(sub)
        left = out.free_symbols & {th, w}
        if left:  # pragma: no cover - a guard on the derivation, not reachable with the model above
            raise RuntimeError(f"vertex form still depends on {left}")
        return out

    return {
        "A": sp.lambdify([s["dd_r"], cw, sw], vertex(ex["A"]).tolist(), modules="numpy"),
        "B": sp.lambdify([s["dd_r"], cw, sw], vertex(ex["B"]).tolist(), modules="numpy"),
        "H_v": sp.lambdify([ch, sh, cw, sw], vertex(ex["H_v"]).tolist(), modules="numpy"),
        "G": sp.lambdify([ch, sh], vertex(ex["G"]).tolist(), modules="numpy"),
    }


@lru_cache(maxsize=1)
def _error_functions():
    ex = error_model_expr()
    s = ex["symbols"]
    args = [*s["e"], s["dd_r"], s["dth_r"], *s["du"], *s["f"], *s["v"], s["theta"]]
    return {
        "next": sp.lambdify(args, [ex["next"][k] for k in range(3)], modules="numpy"),
        "A": sp.lambdify([s["dd_r"], s["dth_r"]], ex["A"].tolist(), modules="numpy"),
        "B": sp.lambdify([s["dd_r"], s["dth_r"]], ex["B"].tolist(), modules="numpy"),
        "H_v": sp.lambdify([s["theta"], s["dth_r"]], ex["H_v"].tolist(), modules="numpy"),
        "G": sp.lambdify([s["theta"]], ex["G"].tolist(), modules="numpy"),
    }
