"""The exact sector construction of the heading and turn rules (issue 11: a certificate for the range)."""

import math

import numpy as np
import pytest

from nlos_repro import fuzzy
from nlos_repro import tracking as tr
from nlos_repro.config import SectionV
from nlos_repro.model import input_matrix
from nlos_repro.tracking import error_model as em


def test_polygon_weights_reproduce_points_and_are_a_partition_of_unity():
    rng = np.random.default_rng(0)
    V = np.array([[2.0, 0.0], [0.0, 1.5], [-1.0, 0.2], [-0.5, -1.0], [1.0, -1.2]])
    V = V[rng.permutation(5)]                                      # any vertex order
    lam = rng.dirichlet(np.ones(5), size=200)
    P = lam @ V                                                    # points inside the hull
    W = fuzzy.polygon_weights(P, V)
    assert W.min() >= 0 and np.allclose(W.sum(-1), 1.0)
    assert np.allclose(W @ V, P, atol=1e-12)
    with pytest.raises(ValueError, match="outside"):
        fuzzy.polygon_weights(np.array([5.0, 5.0]), V)
    w = fuzzy.polygon_weights(np.array([5.0, 5.0]), V, outside="shoulder")
    assert w.min() >= 0 and np.isclose(w.sum(), 1.0)
    with pytest.raises(ValueError, match="vertices"):
        fuzzy.polygon_weights(P, V[:2])


def test_sector_heading_model_is_exact_for_b_of_theta_and_interpolation_is_not():
    ts = fuzzy.build_ts_model(SectionV())
    st = fuzzy.sector_heading_model(ts)
    th = np.linspace(-4 * math.pi, 4 * math.pi, 2001)
    poses = np.stack([np.full_like(th, 3.0), np.full_like(th, -2.0), th], axis=-1)
    assert np.abs(st.input_matrix(poses) - input_matrix(th)).max() < 1e-12
    assert np.abs(ts.input_matrix(poses) - input_matrix(th)).max() > 0.4     # three points interpolate
    assert np.allclose(st.memberships(poses).sum(-1), 1.0)
    with pytest.raises(ValueError, match="equally spaced"):
        fuzzy.sector_heading_model(fuzzy.build_ts_model(SectionV(theta_points_deg=(0.0, 100.0, 200.0))))


def test_vertex_forms_equal_the_angle_forms_on_the_circle():
    for d, w, th in ((0.84, -0.021, 1.0), (0.4, 0.3, -2.0)):
        A, B = em.linear_error_model(d, w)
        A2, B2 = em.vertex_error_model(d, math.cos(w), math.sin(w))
        assert np.allclose(A, A2, atol=1e-14) and np.allclose(B, B2, atol=1e-14)
        assert np.allclose(em.disturbance_matrix(th, w), em.vertex_disturbance_matrix(math.cos(th), math.sin(th),
                                                                                    math.cos(w), math.sin(w)), atol=1e-14)
        assert np.allclose(em.coupling_matrix(th), em.vertex_coupling_matrix(math.cos(th), math.sin(th)), atol=1e-14)


def test_sector_controller_rules_reproduce_the_error_model_inside_the_range():
    design = tr.TrackingDesign(construction="sector", turn_range=0.05)
    _, A_k, B_k = tr.controller_rules(design)
    for dd, w in ((0.4, 0.0), (0.84, -0.021), (1.4, 0.05), (0.6, -0.049)):
        beta = tr.controller_memberships(design, dd, w)
        assert beta.min() >= 0 and np.isclose(beta.sum(), 1.0)
        A, B = em.linear_error_model(dd, w)
        assert np.allclose(np.einsum("k,kij->ij", beta, A_k), A, atol=1e-12)
        assert np.allclose(np.einsum("k,kij->ij", beta, B_k), B, atol=1e-12)


def test_sector_settings_are_validated_with_the_field_name():
    with pytest.raises(ValueError, match="construction"):
        tr.TrackingDesign(construction="polygon")
    with pytest.raises(ValueError, match="turn_range"):
        tr.TrackingDesign(construction="sector", turn_range=2.0)
    with pytest.raises(ValueError, match="speed_points"):
        tr.TrackingDesign(construction="sector", speed_points=(0.4, 0.8, 1.4))
    with pytest.raises(ValueError, match="common_gain"):
        tr.TrackingDesign(common_gain=1)


@pytest.fixture(scope="module")
def sector_design():
    return tr.design_tracking(SectionV(), tr.TrackingDesign(construction="sector"), smoothing=False)


def test_sector_design_covers_the_operating_range_with_the_exact_linearization(sector_design):
    ctrl = sector_design
    assert np.ptp(ctrl.K, axis=0).max() == 0.0                           # one common gain
    rng = np.random.default_rng(1)
    C = ctrl.observer.C[rng.integers(ctrl.observer.C.shape[0])]
    for th, w, dd in zip(rng.uniform(-math.pi, math.pi, 20), rng.uniform(-0.05, 0.05, 20), rng.uniform(0.4, 1.4, 20)):
        a = tr.loop_matrices(ctrl, th, w, dd, C, model="fuzzy")
        b = tr.loop_matrices(ctrl, th, w, dd, C, model="exact")
        assert np.allclose(a.A, b.A, atol=1e-12) and np.allclose(a.H, b.H, atol=1e-12) and np.allclose(a.F, b.F, atol=1e-12)
    rc = tr.operating_range_check(ctrl, headings=np.deg2rad(np.arange(0.0, 360.0, 15.0)), turns=[-0.04, 0.0, 0.04],
                                  speeds=[0.4, 0.84, 1.4])
    assert rc.covered, rc.report.message
    # the certificate is checkable from its matrices and fails a smaller rho
    cert = ctrl.certificate()
    assert cert["common_gain"] and cert["construction"] == "sector"
    P = cert["P"]
    worst = -np.inf
    for blk in cert["blocks"][:40]:
        A, H, W = blk["A"], blk["H"], blk["W"]
        M = np.block([[A.T @ P @ A - P + W, A.T @ P @ H], [H.T @ P @ A, H.T @ P @ H - 0.5 * cert["rho"] * np.eye(H.shape[1])]])
        worst = max(worst, np.linalg.eigvalsh(0.5 * (M + M.T))[-1])
    assert worst > 0


def test_common_gain_is_an_exact_reduction_of_step1():
    cfg = SectionV()
    a = tr.design_tracking(cfg, tr.TrackingDesign(), smoothing=False)
    b = tr.design_tracking(cfg, tr.TrackingDesign(common_gain=True), smoothing=False)
    assert b.step1.min_eig_W1 == pytest.approx(a.step1.min_eig_W1, rel=1e-4)
    assert b.rho == pytest.approx(a.rho, rel=1e-3)
    assert b.verification.n_blocks == a.verification.n_blocks // 2


def _numpy_worst(P, rho, blocks):
    worst = -np.inf
    for b in blocks:
        A, H, W = (np.asarray(b[k], float) for k in ("A", "H", "W"))
        M = np.block([[A.T @ P @ A - P + W, A.T @ P @ H], [H.T @ P @ A, H.T @ P @ H - rho * np.eye(H.shape[1])]])
        ev = np.linalg.eigvalsh(0.5 * (M + M.T))
        worst = max(worst, ev[-1] / max(1.0, np.abs(ev).max()))
    return worst


def test_grid_blocks_of_the_certificate_show_who_covers_the_range(sector_design):
    grid = dict(headings=np.deg2rad(np.arange(0.0, 360.0, 5.0)), turns=[-0.042, 0.042], speeds=[0.4, 1.4])
    cert = sector_design.certificate(grid=grid)
    assert len(cert["grid_blocks"]) == 288 and {"theta_deg", "turn", "speed", "A", "H", "W"} <= set(cert["grid_blocks"][0])
    P = np.asarray(cert["P"], float)
    assert _numpy_worst(P, cert["rho"], cert["grid_blocks"]) <= cert["rtol"]          # the sector design covers it
    interp = tr.design_tracking(SectionV(), tr.TrackingDesign(), smoothing=False)
    c2 = interp.certificate(grid=grid)
    assert _numpy_worst(np.asarray(c2["P"], float), c2["rho"], c2["grid_blocks"]) > c2["rtol"]   # interpolation does not


def test_check_certificate_blocks_counts_failures_and_refuses_a_missing_key(sector_design):
    cert = sector_design.certificate()
    ok = tr.check_certificate_blocks(cert)
    assert ok["n_failed"] == 0 and ok["n_blocks"] == len(cert["blocks"]) and ok["worst_rel"] <= cert["rtol"]
    bad = tr.check_certificate_blocks({**cert, "rho": 0.5 * cert["rho"]})
    assert bad["n_failed"] > 0
    with pytest.raises(ValueError, match="grid_blocks"):
        tr.check_certificate_blocks(cert, "grid_blocks")
