"""The robust redesign whose certificate covers the loop that runs on D(d_min) (issue 19, item 1)."""

import cvxpy as cp
import numpy as np
import pytest

from nlos_repro import tracking as tr
from nlos_repro.config import SectionV
from nlos_repro.lmi.problems import CVXPY, NUMPY
from nlos_repro.lmi.theorem2 import theorem2_block
from nlos_repro.model import output_jacobian
from nlos_repro.tracking import robust_loop as rb
from nlos_repro.tracking import running_loop as rl
from nlos_repro.tracking.observer import controller_memberships

CFG = SectionV()
D_OK = 40.0      # a domain the 3-state redesign covers
D_BAD = 10.0     # too large a domain (reported infeasible)


@pytest.fixture(scope="module")
def sector():
    return tr.design_tracking(CFG, tr.TrackingDesign(construction="sector"), smoothing=False)


@pytest.fixture(scope="module")
def redesign(sector):
    res = rb.design_robust_loop(sector, CFG, D_OK)
    assert res.feasible, res.status
    return res


def test_deviation_bound_covers_random_points_and_shrinks_with_the_domain(sector):
    rng = np.random.default_rng(11)
    b10, b40 = (rb.output_deviation_bound(sector, CFG, d) for d in (10.0, 40.0))
    assert b40["delta"] < b10["delta"] and b10["delta"] >= b10["delta_grid"] > 0
    rec = CFG.receivers_array
    n = 0
    while n < 200:
        p = rng.uniform(-50, 50, 2)
        if np.min(np.linalg.norm(rec - p, axis=1)) < 10.0:
            continue
        n += 1
        J = output_jacobian(np.append(p, 0.0), rec, CFG.c)[:3, :2]
        Jts = rb._ts_jacobian_grid(sector, p[None])[0]
        assert np.linalg.norm(J - Jts, 2) <= b10["delta"]
    with pytest.raises(ValueError, match="d_min"):
        rb.output_deviation_bound(sector, CFG, 0.1)
    with pytest.raises(ValueError, match="d_min"):
        rb.output_deviation_bound(sector, CFG, 200.0)


def test_vertex_combinations_reproduce_the_loop_that_runs_at_any_estimate(sector):
    """Independent premises: the product weights of (k, g, h) reproduce the loop for a heading estimate far off."""
    rng = np.random.default_rng(12)
    combos = rb.robust_combinations(sector, premises="independent")
    assert len(combos) == 6 * 3 * 3 * 9
    L = sector.L[[int(np.flatnonzero(sector.observer.gain_group == g)[0]) for g in range(3)]]
    for _ in range(3):
        th, th_h = rng.uniform(-np.pi, np.pi, 2)
        dd, dth = rng.uniform(0.4, 1.4), rng.uniform(-0.05, 0.05)
        p = rng.uniform(-40, 40, 2)
        lp = rl.running_loop_matrices(sector, CFG, th, dth, dd, p, theta_hat=th_h)
        C = rl.true_output_matrix(sector, CFG, p)
        beta = controller_memberships(sector.design, dd, dth)
        mu, mu_h = sector.ts.heading_memberships(np.array([th, th_h]))
        A = np.zeros((9, 9))
        for c in combos:
            k, g, h, j = c.label
            if j != 0:
                continue
            w = beta[k] * mu[g] * mu_h[h]
            A[:3, :3] += w * c.A11
            A[:3, 6:] += w * c.A13
            A[6:, 6:] += w * (c.A_o - L[h] @ C)
        assert np.abs(A[:3, :3] - lp.A[:3, :3]).max() < 1e-9
        assert np.abs(A[:3, 6:] - lp.A[:3, 6:]).max() < 1e-9
        assert np.abs(A[6:, 6:] - lp.A[6:, 6:]).max() < 1e-9
    with pytest.raises(ValueError, match="premises"):
        rb.robust_combinations(sector, premises="estimate")


def test_numpy_assembly_matches_the_solved_point(sector, redesign):
    """The blocks written once: cvxpy expressions at the solution equal the numpy assembly the check uses."""
    c = redesign.controller
    combos = rb.robust_combinations(sector)[:20]
    obs = sector.observer
    E, Fs = rb._selectors(obs)
    groups = [int(np.flatnonzero(obs.gain_group == g)[0]) for g in range(obs.n_groups)]
    Mv = [c.P3 @ c.L[g] for g in groups]
    eps_v = redesign.eps[:20]
    P3 = cp.Variable((3, 3), symmetric=True)
    M = [cp.Variable((3, 4)) for _ in groups]
    rho = cp.Variable()
    eps = cp.Variable(20)
    P3.value, rho.value, eps.value = c.P3, c.rho, eps_v
    for m, v in zip(M, Mv):
        m.value = v
    args = (sector.P1, sector.Q1, sector.Q2, sector.R)
    sym = rb.robust_loop_blocks(combos, *args, P3, M, rho, eps, redesign.delta, E, Fs, alg=CVXPY)
    num = rb.robust_loop_blocks(combos, *args, c.P3, Mv, c.rho, eps_v, redesign.delta, E, Fs, alg=NUMPY)
    for (la, a), (lb, b) in zip(sym, num):
        assert la == lb and np.abs(a.value - b).max() < 1e-9 * max(1.0, np.abs(b).max())
        assert np.linalg.eigvalsh(b)[-1] <= c.design.verify_rtol * max(1.0, np.abs(np.linalg.eigvalsh(b)).max())
    # the check is not vacuous: a smaller rho fails it
    full = rb.robust_combinations(sector)
    bad = rb.verify_robust_loop(sector, full, c.P2, c.P3, [c.P3 @ c.L[g] for g in groups], 0.5 * c.rho,
                                redesign.eps, redesign.delta)
    assert redesign.verification.passed and not bad.passed


def test_random_points_of_the_domain_satisfy_43_with_the_redesign(redesign):
    c = redesign.controller
    out = rl.running_loop_point_check(c, CFG, c.rho, np.random.default_rng(13), 60, d_min=D_OK)
    assert out["n_points"] == 60 and out["n_failed"] == 0, out["failing"][:2]
    # premises at an estimate far from the truth are covered too (independent heading vertices)
    rng = np.random.default_rng(14)
    rec = CFG.receivers_array
    n = 0
    while n < 30:
        p = rng.uniform(-50, 50, 2)
        if np.min(np.linalg.norm(rec - p, axis=1)) < D_OK:
            continue
        n += 1
        th, th_h = rng.uniform(-np.pi, np.pi, 2)
        lp = rl.running_loop_matrices(c, CFG, th, rng.uniform(-0.05, 0.05), rng.uniform(0.4, 1.4), p, theta_hat=th_h)
        ev = np.linalg.eigvalsh(theorem2_block(lp.A, lp.H, c.P_bar, c.Q_bar, lp.F, c.R, c.rho))
        assert ev[-1] <= c.design.verify_rtol * max(1.0, np.abs(ev).max())


def test_a_domain_that_is_too_large_is_reported_infeasible(sector):
    # near the receivers the deviation ball holds an unobservable output: infeasible without a solver ...
    near = rb.design_robust_loop(sector, CFG, D_BAD)
    assert not near.feasible and near.controller is None and np.isnan(near.rho)
    assert "without a solver" in near.status and near.delta >= rb.unobservable_radius(sector)
    assert near.as_dict()["rho"] is None
    # ... and the solver agrees (shared premises: fewer blocks, and still infeasible)
    res = rb.design_robust_loop(sector, CFG, D_BAD, premises="shared", precheck=False)
    assert not res.feasible and "infeasible" in res.status.lower() and res.n_blocks == 6 * 3 * 9
    with pytest.raises(ValueError, match="infeasible"):
        rb.evaluate_redesign(res, CFG, np.random.default_rng(0))


def test_vertex_certificate_with_independent_premises(redesign):
    c = redesign.controller
    shared = rl.running_loop_certificate(c, CFG, cell=25.0, min_cell=25.0)
    indep = rl.running_loop_certificate(c, CFG, cell=25.0, min_cell=25.0, premises="independent")
    assert indep.n_blocks == 3 * shared.n_blocks
    assert np.all((indep.rho_required >= shared.rho_required * (1 - 1e-9)) | np.isinf(indep.rho_required))
    with pytest.raises(ValueError, match="premises"):
        rl.running_loop_certificate(c, CFG, premises="estimate")


def test_theorem2_claim_quotes_the_redesign():
    from nlos_repro import claims

    rows = [{"d_min": 10.0, "feasible": False}, {"d_min": 30.0, "feasible": True}]
    robust = {"rows": rows, "d_star": 30.0, "rho": 66.1, "gain_sq": 1.35, "points_failed": 0, "n_points": 200,
              "cells_passing": 52, "cells_in_domain": 52, "radius": 3.87, "nominal_min_distance_m": 30.8}
    c = claims.theorem2_claim(5.4, as_stated_note="x", robust=robust)
    text = str(c.verdict)
    assert "min_k ||p - r_k|| >= 30 m" in text and "10 m infeasible" in text and "inside the certified domain" in text
    assert any("robust redesign" in r.label for r in c.readings)
    none = claims.theorem2_claim(5.4, as_stated_note="x", robust={**robust, "d_star": None})
    assert "no verified solution" in str(none.verdict)
    outside = claims.theorem2_claim(5.4, as_stated_note="x", robust={**robust, "nominal_min_distance_m": 20.0})
    assert "outside the certified domain" in str(outside.verdict)
