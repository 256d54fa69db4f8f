"""T-S fuzzy model (9)-(10), (60): memberships, local models, approximation error."""

import numpy as np
import pytest

from nlos_repro import fuzzy, model
from nlos_repro.config import PAPER, SectionV

CFG = SectionV()


@pytest.fixture(scope="module")
def ts():
    return fuzzy.build_ts_model(CFG, n_grid=101)


def test_triangular_partition_of_unity_and_peaks():
    pts = np.array([-50.0, 10.0, 50.0])
    v = np.linspace(-70, 70, 141)
    mu = fuzzy.triangular_memberships(v, pts)
    np.testing.assert_allclose(mu.sum(-1), 1.0)
    assert np.all(mu >= 0)
    np.testing.assert_allclose(fuzzy.triangular_memberships(pts, pts), np.eye(3))
    np.testing.assert_allclose(fuzzy.triangular_memberships([-20.0], pts), [[0.5, 0.5, 0.0]])
    np.testing.assert_allclose(fuzzy.triangular_memberships([-80.0, 90.0], pts), [[1, 0, 0], [0, 0, 1]])


def test_circular_memberships_wrap():
    pts = np.deg2rad([90.0, 210.0, 330.0])
    np.testing.assert_allclose(fuzzy.circular_memberships(pts + 2 * np.pi, pts), np.eye(3), atol=1e-12)
    # halfway between 330 and 90 (through 0/360): 30 deg
    np.testing.assert_allclose(fuzzy.circular_memberships(np.deg2rad(30.0), pts), [0.5, 0.0, 0.5], atol=1e-12)
    th = np.linspace(-10, 10, 101)
    np.testing.assert_allclose(fuzzy.circular_memberships(th, pts).sum(-1), 1.0)


def test_rule_structure(ts):
    assert ts.n_rules == 27
    unique, index = ts.distinct_output_matrices()
    assert unique.shape == (9, 4, 3)
    np.testing.assert_array_equal(index, np.repeat(np.arange(9), 3))
    np.testing.assert_allclose(ts.C_local[:, 3], np.tile([0.0, 0.0, 1.0], (27, 1)))
    np.testing.assert_allclose(ts.memberships(ts.operating_points), np.eye(27), atol=1e-12)


def test_local_B_exact_at_operating_points(ts):
    np.testing.assert_allclose(ts.input_matrix(ts.operating_points), model.input_matrix(ts.operating_points[:, 2]))


def test_jacobian_construction_fails_on_receivers():
    with pytest.raises(fuzzy.SingularOperatingPointError, match="0/0"):
        fuzzy.build_ts_model(CFG, "jacobian")
    # away from the receivers the plain Jacobian is defined and exact at the operating point
    inner = SectionV(x_points=(-45.0, 10.0, 45.0), y_points=(-45.0, 10.0, 45.0))
    ts = fuzzy.build_ts_model(inner, "jacobian")
    ops = ts.operating_points
    np.testing.assert_allclose(ts.output(ops), model.output_map(ops, inner.receivers_array, inner.c), atol=1e-9)


def test_approximation_error_ordering():
    errs = {c: fuzzy.approximation_error(fuzzy.build_ts_model(CFG, c, n_grid=101), CFG, n_grid=61)["rms_ns"]
            for c in ("global_lsq", "cell_lsq", "linear_lsq")}
    # the joint fit minimizes the blended error, so it beats the per-cell fits
    assert errs["global_lsq"] < errs["cell_lsq"] < errs["linear_lsq"]
    assert errs["global_lsq"] < 3.0  # measured 1.8 ns on the 121^2 grid


def test_input_matrix_error_paper_points_leave_gap():
    paper = fuzzy.input_matrix_error(PAPER.theta_points)
    used = fuzzy.input_matrix_error(CFG.theta_points)
    assert used["max_error"] == pytest.approx(0.5, abs=1e-3)  # chord midpoint of a 120 deg arc: 1 - cos 60
    assert paper["gain"].min() < 0.1 < used["gain"].min()


def test_bad_construction():
    with pytest.raises(ValueError, match="construction"):
        fuzzy.build_ts_model(CFG, "bogus")
    with pytest.raises(ValueError, match="states"):
        fuzzy.build_ts_model(CFG).memberships([0.0, 0.0])
