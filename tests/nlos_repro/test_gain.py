"""The worst-case energy gain of the linearized closed loop (nlos_repro.tracking.gain)."""

import numpy as np
import pytest

from nlos_repro import tracking as tr
from nlos_repro.config import SectionV
from repro_core.linsys import hinf_norm_squared


@pytest.fixture(scope="module")
def small_design():
    return tr.design_tracking(SectionV(), smoothing=False)


@pytest.fixture(scope="module")
def run_along(small_design):
    cfg = SectionV()
    plan = tr.reference_plan(cfg, small_design.design)
    x0 = np.array([*plan.X_r[0, :2], plan.theta_c[0]])
    run = tr.simulate_closed_loop(cfg, small_design, 1, np.random.default_rng(0), noise=False,
                                  with_actuator_bias=False, with_sensor_bias=False, x0=x0, x0_hat=x0)
    return plan, run


def _dense_operator(loop):
    """The input-output matrix of the loop, column by column (independent of the adjoint)."""
    T, m = loop.horizon, loop.H.shape[2]
    cols = []
    for k in range(T * m):
        w = np.zeros(T * m)
        w[k] = 1.0
        cols.append(loop.response(w.reshape(T, m)).ravel())
    return np.array(cols).T


@pytest.mark.parametrize("method", ["lanczos", "power"])
def test_both_methods_find_the_largest_singular_value_of_a_random_time_varying_loop(method):
    rng = np.random.default_rng(3)
    T, n, m, p = 12, 4, 3, 2
    A = 0.6 * rng.standard_normal((T, n, n)) / np.sqrt(n)
    H = rng.standard_normal((T, n, m))
    Cz = rng.standard_normal((T, p, n))
    loop = tr.LoopTrajectory(A, H, Cz, "random")
    M = _dense_operator(loop)
    # the adjoint is the transpose of the operator
    y = rng.standard_normal((T, p))
    assert np.allclose(loop.adjoint(y).ravel(), M.T @ y.ravel(), atol=1e-12)
    est = tr.worst_case_gain(loop, np.random.default_rng(0), max_iterations=5000, rtol=1e-13, method=method)
    assert est.converged
    assert est.gain_sq == pytest.approx(np.linalg.svd(M, compute_uv=False)[0] ** 2, rel=1e-8)
    # restricted to one channel: the columns of that channel only
    mask = np.array([True, False, False])
    est1 = tr.worst_case_gain(loop, np.random.default_rng(0), channels=mask, max_iterations=5000, rtol=1e-13,
                              method=method)
    assert not est1.disturbance[:, 1:].any()                      # zero outside the channel
    cols = np.arange(T * m).reshape(T, m)[:, 0]
    assert est1.gain_sq == pytest.approx(np.linalg.svd(M[:, cols], compute_uv=False)[0] ** 2, rel=1e-8)


def test_lanczos_agrees_with_the_power_iteration_on_a_loop_along_the_run_in_fewer_products(small_design, run_along):
    plan, run = run_along
    loop = tr.loop_along_run(small_design, run.X[0], plan, model="exact")
    power = tr.worst_case_gain(loop, np.random.default_rng(4), method="power", max_iterations=5000, rtol=1e-12)
    lanczos = tr.worst_case_gain(loop, np.random.default_rng(4))
    assert power.converged and lanczos.converged
    assert lanczos.gain_sq == pytest.approx(power.gain_sq, rel=1e-7)
    assert lanczos.gain_sq >= power.gain_sq * (1 - 1e-12)       # both are lower bounds; Lanczos gets closer
    assert lanczos.iterations < power.iterations / 3
    z = loop.response(lanczos.disturbance)                     # the gain is that of the disturbance returned
    assert np.linalg.norm(lanczos.disturbance) == pytest.approx(1.0) and float(np.sum(z * z)) == lanczos.gain_sq


def test_finite_horizon_gain_of_a_frozen_loop_approaches_its_hinf_norm_from_below(small_design):
    lp = tr.closed_loop_combinations(small_design, all_pairs=False)[0]
    Cz = tr.performance_output(small_design, lp.F)
    T = 400
    loop = tr.LoopTrajectory(np.broadcast_to(lp.A, (T, *lp.A.shape)), np.broadcast_to(lp.H, (T, *lp.H.shape)),
                             np.broadcast_to(Cz, (T, *Cz.shape)), "frozen")
    est = tr.worst_case_gain(loop, np.random.default_rng(1), max_iterations=2000)
    norm = hinf_norm_squared(lp.A, lp.H, Cz)
    assert est.gain_sq <= norm * (1 + 1e-6)
    assert est.gain_sq >= 0.95 * norm


def test_gain_along_the_run_is_bounded_by_rho_and_the_reference_channel_reaches_nothing(small_design, run_along):
    plan, run = run_along
    ch = tr.disturbance_channels(small_design)
    fuzzy = tr.loop_along_run(small_design, run.X[0], plan, model="fuzzy")
    g = tr.worst_case_gain(fuzzy, np.random.default_rng(2), channels=ch["all"])
    assert 0 < g.gain_sq <= small_design.rho * (1 + 1e-6)      # what (42) guarantees for the T-S loop
    g_r = tr.worst_case_gain(fuzzy, np.random.default_rng(2), channels=ch["r"], label="r")
    assert g_r.gain_sq == 0.0                                     # X_r is decoupled and unweighted in (41)
    # the loop at the rule point is a stored block: fuzzy and exact agree there
    C = small_design.observer.C[0]
    th = small_design.ts.theta_points[0]
    d = small_design.rule_points[0]
    a = tr.loop_matrices(small_design, th, d[1], d[0], C, model="fuzzy")
    b = tr.loop_matrices(small_design, th, d[1], d[0], C, model="exact")
    assert np.allclose(a.A, b.A, atol=1e-12) and np.allclose(a.H, b.H, atol=1e-12)


def test_gain_inputs_are_validated(small_design, run_along):
    plan, run = run_along
    with pytest.raises(ValueError, match="poses"):
        tr.loop_along_run(small_design, run.X[0, :5], plan)
    with pytest.raises(ValueError, match="model"):
        tr.loop_along_run(small_design, run.X[0], plan, model="linear")
    loop = tr.loop_along_run(small_design, run.X[0], plan)
    with pytest.raises(ValueError, match="channels"):
        tr.worst_case_gain(loop, np.random.default_rng(0), channels=np.zeros(loop.H.shape[2], bool))
    with pytest.raises(TypeError, match="rng"):
        tr.worst_case_gain(loop, 0)
    with pytest.raises(ValueError, match="method"):
        tr.worst_case_gain(loop, np.random.default_rng(0), method="svd")
    with pytest.raises(ValueError, match="H"):
        tr.LoopTrajectory(loop.A, loop.H[:-1], loop.Cz)
    with pytest.raises(ValueError, match="C"):
        tr.loop_matrices(small_design, 0.0, 0.0, 0.8, np.zeros((4, 2)))
