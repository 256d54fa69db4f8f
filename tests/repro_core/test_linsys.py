"""PBH modes (both directions), grouping of identical matrices, block verification reports."""

import numpy as np
import pytest

from repro_core import linsys


def test_pbh_finds_the_unobservable_and_the_uncontrollable_mode():
    A = np.diag([0.5, 1.0])
    assert linsys.unobservable_modes(A, np.array([[1.0, 1.0]])) == []
    (bad,) = linsys.unobservable_modes(A, np.array([[1.0, 0.0]]))
    assert bad.eigenvalue == 1.0 and bad.deficiency == 1 and bad.sigma_min < 1e-12
    (unc,) = linsys.uncontrollable_modes(A, np.array([[1.0], [0.0]]))
    assert unc.eigenvalue == 1.0 and unc.kind == "controllability"
    assert linsys.uncontrollable_modes(A, np.array([[1.0], [1.0]])) == []


def test_pbh_is_dual():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(4, 4))
    C = rng.normal(size=(1, 4))
    C[0, 2:] = 0.0
    A[:2, 2:] = 0.0  # states 3, 4 do not reach the output
    obs = linsys.pbh_modes(A, C)
    ctr = linsys.pbh_modes(A.T, C.T, kind="controllability")
    assert sorted(m.rank for m in obs) == sorted(m.rank for m in ctr)
    assert sum(not m.full_rank for m in obs) == 2


@pytest.mark.parametrize("A, M, kind, match", [
    (np.ones((2, 3)), np.ones((1, 3)), "observability", "A"),
    (np.eye(2), np.ones((1, 3)), "observability", "C"),
    (np.eye(2), np.ones((3, 1)), "controllability", "B"),
    (np.eye(2), np.ones((2, 1)), "reachability", "kind"),
])
def test_pbh_names_the_bad_argument(A, M, kind, match):
    with pytest.raises(ValueError, match=match):
        linsys.pbh_modes(A, M, kind=kind)


def test_group_identical_keeps_first_occurrence_order():
    a, b = np.eye(2), 2 * np.eye(2)
    reps, group = linsys.group_identical([b, a, b, a, np.eye(3)])
    assert reps == [0, 1, 4] and group.tolist() == [0, 1, 0, 1, 2]


def test_block_report_passes_within_tolerance_and_names_the_worst_block():
    ok = linsys.block_report([-1.0, 1e-9], [10.0, 1.0], [(0, 0), (0, 1)], 1.0, 1e-7, "(22)")
    assert ok.passed and ok.worst_label == (0, 1) and ok.worst_pair == (0, 1)
    bad = linsys.block_report([-1.0, 1e-3], [10.0, 1.0], [(0, 0), (0, 1)], 1.0, 1e-7, "(22)", rho=2.0)
    assert not bad.passed and "FAILED" in bad.message and bad.rho == 2.0
    assert not linsys.block_report([-1.0], [1.0], ["a"], -1e-3, 1e-7, "(43)").passed  # P not positive definite
    assert bad.as_dict()["worst_label"] == [0, 1]


def test_pbh_agrees_with_the_kalman_rank_test_of_python_control():
    import control

    from nlos_repro import augmented
    from nlos_repro.config import PAPER, SectionV

    for cfg, expected in ((PAPER, False), (SectionV(), True)):  # sum a_i = 1: eigenvalue 1 unobservable
        fs = augmented.filter_system(cfg)
        C = fs.C_bar[0]
        kalman = np.linalg.matrix_rank(control.obsv(fs.A_bar, C), tol=1e-9 * np.linalg.norm(control.obsv(fs.A_bar, C)))
        assert (kalman == fs.A_bar.shape[0]) == expected
        assert (not linsys.unobservable_modes(fs.A_bar, C)) == expected
    A = np.diag([0.5, 1.0])
    B = np.array([[1.0], [0.0]])
    assert np.linalg.matrix_rank(control.ctrb(A, B)) == 1 and len(linsys.uncontrollable_modes(A, B)) == 1


def test_batched_transpose_and_symmetrize():
    a = np.arange(24.0).reshape(2, 3, 4)
    assert linsys.transpose_last(a).shape == (2, 4, 3) and np.array_equal(linsys.transpose_last(a)[1], a[1].T)
    P = np.random.default_rng(0).standard_normal((5, 3, 3))
    S = linsys.symmetrize(P)
    assert np.array_equal(S, linsys.transpose_last(S)) and np.allclose(S[2], 0.5 * (P[2] + P[2].T))
