"""Relaxations of the covering (sector) design: P1 free in Step 2, finer heading polygons (issue 19, item 2)."""

import math

import numpy as np
import pytest

from nlos_repro import tracking as tr
from nlos_repro.config import SectionV
from nlos_repro.tracking import bound


@pytest.fixture(scope="module")
def designs():
    cfg = SectionV()
    return {name: tr.design_tracking(cfg, d, smoothing=False) for name, d in (
        ("fixed", tr.TrackingDesign(construction="sector")),
        ("free", tr.TrackingDesign(construction="sector", step2_p1="free")),
        ("four", tr.TrackingDesign(construction="sector", heading_vertices=4, step2_p1="free")))}


def test_new_settings_are_validated_with_the_field_name():
    with pytest.raises(ValueError, match="heading_vertices"):
        tr.TrackingDesign(construction="sector", heading_vertices=2)
    with pytest.raises(ValueError, match="heading_vertices"):
        tr.TrackingDesign(heading_vertices=6)                       # interpolation has no vertices
    with pytest.raises(ValueError, match="step2_p1"):
        tr.TrackingDesign(step2_p1="joint")
    with pytest.raises(ValueError, match="step2_p1"):
        tr.TrackingDesign(step2_p1="free", step2_method="paper")
    assert {d.field for d in tr.TrackingDesign().deviations()} >= {"heading_vertices", "step2_p1"}


def test_p1_free_lowers_rho_keeps_the_gains_and_is_verified(designs):
    fixed, free = designs["fixed"], designs["free"]
    assert free.verification.passed and fixed.verification.passed
    assert free.rho < fixed.rho * (1 - 1e-3)                          # a strict gain, not round-off
    assert np.array_equal(free.K, fixed.K)                            # Step 1's gains in both
    assert np.abs(free.P1 - fixed.P1).max() > 1e-3 * np.abs(fixed.P1).max()
    cert = free.certificate()
    assert tr.check_certificate_blocks(cert)["n_failed"] == 0
    assert tr.check_certificate_blocks({**cert, "rho": 0.9 * cert["rho"]})["n_failed"] > 0   # rho* is tight on the blocks


def test_finer_polygon_has_its_vertices_and_exact_memberships(designs):
    ctrl = designs["four"]
    V = ctrl.ts.heading_vertices
    assert V.shape == (4, 2) and np.allclose(np.linalg.norm(V, axis=1), 1 / math.cos(math.pi / 4))
    assert ctrl.ts.n_rules == 36 and ctrl.observer.n_groups == 4
    th = np.linspace(-math.pi, math.pi, 721)
    mu = ctrl.ts.heading_memberships(th)
    assert mu.min() >= 0 and np.allclose(mu @ V, np.stack([np.cos(th), np.sin(th)], -1), atol=1e-12)


@pytest.mark.parametrize("name", ["free", "four"])
def test_random_points_of_the_range_satisfy_the_certificate_inequality(designs, name):
    """(43) with P_bar and rho* at random (theta, turn, speed, position) of the covered range, at the exact
    linearization, and the dissipation inequality at random states and disturbances."""
    ctrl = designs[name]
    rng = np.random.default_rng(19)
    P, rho, rtol = ctrl.P_bar, ctrl.rho, ctrl.design.verify_rtol
    worst, worst_form = -np.inf, -np.inf
    for _ in range(60):
        th, w, dd = rng.uniform(-math.pi, math.pi), rng.uniform(-0.05, 0.05), rng.uniform(0.4, 1.4)
        pos = rng.uniform(-50, 50, 2)
        alpha = ctrl.ts.memberships(np.array([pos[0], pos[1], th]))
        C = np.einsum("j,jkl->kl", alpha, ctrl.observer.C)
        lp = tr.loop_matrices(ctrl, th, w, dd, C, model="exact")
        Wt = ctrl.Q_bar + lp.F.T @ ctrl.R @ lp.F
        M = np.block([[lp.A.T @ P @ lp.A - P + Wt, lp.A.T @ P @ lp.H],
                      [lp.H.T @ P @ lp.A, lp.H.T @ P @ lp.H - rho * np.eye(lp.H.shape[1])]])
        ev = np.linalg.eigvalsh(0.5 * (M + M.T))
        worst = max(worst, ev[-1] / max(1.0, np.abs(ev).max()))
        xi, v = rng.standard_normal(lp.A.shape[0]), rng.standard_normal(lp.H.shape[1])
        nxt = lp.A @ xi + lp.H @ v
        form = nxt @ P @ nxt - xi @ P @ xi + xi @ Wt @ xi - rho * v @ v
        worst_form = max(worst_form, form / (xi @ P @ xi + rho * v @ v))
    assert worst <= rtol
    assert worst_form <= rtol


def test_bound_table_rows_and_best_choice(designs):
    cfg = SectionV()
    rows = bound.bound_table(cfg, {"sector, P1 free": tr.TrackingDesign(construction="sector", step2_p1="free")},
                             np.random.default_rng(3), smoothing=False)
    (row,) = rows
    assert row.covers and np.isfinite(row.running_gain) and row.running_gain > 0
    assert row.rho == pytest.approx(designs["free"].rho, rel=1e-6)
    assert row.ratio == pytest.approx(row.rho / row.running_gain)
    assert bound.best_covering(rows) is row
    d = row.as_dict()
    assert d["P1"] == "free" and d["LMI blocks (Step 2)"] == designs["free"].step2.n_lmis
    with pytest.raises(ValueError, match="no variant"):
        bound.best_covering([bound.BoundRow(**{**row.__dict__, "covers": False})])
    with pytest.raises(ValueError, match="finer"):
        bound.bound_variants(finer=3)


def test_joint_step2_refuses_a_point_its_check_rejects():
    from nlos_repro.lmi.step2_joint import design_step2_joint
    from nlos_repro.lmi.verify import LMIInfeasibleError

    inp = tr.step2_inputs(SectionV(), tr.TrackingDesign(construction="sector"), smoothing=False)
    with pytest.raises(LMIInfeasibleError, match="rejected by the test"):
        design_step2_joint(inp["ctrl"], inp["obs"], inp["Q1"], inp["Q2"], inp["R"], inp["A_r"], inp["B_r"],
                           n_obs_gains=inp["n_obs_gains"], accept=lambda *a: (False, "rejected by the test", None))
    with pytest.raises(ValueError, match="ctrl, obs"):
        design_step2_joint([], inp["obs"], inp["Q1"], inp["Q2"], inp["R"], inp["A_r"], inp["B_r"])
