"""Augmented systems (11) and (26): dimensions, block structure, symbolic = numeric."""

import numpy as np
import pytest

from nlos_repro import augmented, fuzzy
from nlos_repro.config import SectionV

CFG = SectionV()


@pytest.fixture(scope="module")
def ts():
    return fuzzy.build_ts_model(CFG, n_grid=81)


def test_dimensions_d3(ts):
    fs = augmented.filter_system(CFG, ts)
    tr = augmented.tracking_system(CFG, ts)
    assert fs.A_bar.shape == (15, 15) and fs.H_bar.shape == (15, 6)
    assert fs.B_bar.shape == (27, 15, 2) and fs.C_bar.shape == (27, 4, 15)
    assert tr.A_bar.shape == (27, 23, 23) and tr.H_bar.shape == (23, 12)
    assert tr.C_bar.shape == (27, 4, 23) and tr.N_bar.shape == (4, 12)


@pytest.mark.parametrize("d, d_f", [(0, 0), (1, 2), (4, 1)])
def test_dimensions_general_order(d, d_f):
    cfg = SectionV(d=d, d_f=d_f, a_paper=tuple([1.0 / (d + 1)] * (d + 1)), b_paper=tuple([1.0 / (d_f + 1)] * (d_f + 1)))
    ts = fuzzy.build_ts_model(cfg, n_grid=41)
    assert augmented.filter_system(cfg, ts).n_states == 3 * (d + 1) + 3
    assert augmented.tracking_system(cfg, ts).n_states == 2 * (d_f + 1) + 3 * (d + 1) + 3


def test_filter_block_structure(ts):
    fs = augmented.filter_system(CFG, ts)
    np.testing.assert_allclose(fs.A_bar[12:, 12:], np.eye(3))
    np.testing.assert_allclose(fs.A_bar[:12, 12:], 0.0)
    for i in (0, 13, 26):
        np.testing.assert_allclose(fs.C_bar[i][:, 12:], ts.C_local[i])
        np.testing.assert_allclose(fs.C_bar[i][:3, :3], np.eye(3))  # D M_s^T picks s(t)
        np.testing.assert_allclose(fs.C_bar[i][:, 3:12], 0.0)
        np.testing.assert_allclose(fs.B_bar[i][12:], ts.B_local[i])
    np.testing.assert_allclose(fs.H_bar[:3, :3], np.eye(3))
    np.testing.assert_allclose(fs.H_bar[12:, 3:], np.eye(3))


def test_tracking_block_structure(ts):
    tr = augmented.tracking_system(CFG, ts)
    i = 5
    # actuator bias f(t) = M_f^T F(t) drives the pose through B_i
    np.testing.assert_allclose(tr.A_bar[i][20:, :2], ts.B_local[i])
    np.testing.assert_allclose(tr.A_bar[i][20:, 2:8], 0.0)
    np.testing.assert_allclose(tr.A_bar[i][:8, :8], tr.A_f)
    np.testing.assert_allclose(tr.A_f[0, :8:2], CFG.b)
    np.testing.assert_allclose(tr.N_bar[:, 8:], np.eye(4))
    np.testing.assert_allclose(tr.C_bar[i][:, :8], 0.0)


def test_symbolic_equals_numeric(ts):
    e = augmented.tracking_system_expr(CFG.d, CFG.d_f)
    tr = augmented.tracking_system(CFG, ts)
    i = 17
    subs = {**dict(zip(e["a"], CFG.a)), **dict(zip(e["b"], CFG.b)),
            **dict(zip(e["B_i"], ts.B_local[i].ravel())), **dict(zip(e["C_i"], ts.C_local[i].ravel()))}
    np.testing.assert_allclose(np.array(e["A_bar"].subs(subs), dtype=float), tr.A_bar[i])
    np.testing.assert_allclose(np.array(e["C_bar"].subs(subs), dtype=float), tr.C_bar[i])
    np.testing.assert_allclose(np.array(e["H_bar"], dtype=float), tr.H_bar)
