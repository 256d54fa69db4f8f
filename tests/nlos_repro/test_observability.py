"""Lemma 1 / Lemma 3 and the exact PBH test: the eigenvalue-1 problem of sum a_i = 1."""

import numpy as np
import pytest

from nlos_repro import augmented, fuzzy, observability
from nlos_repro.config import PAPER, SectionV


@pytest.fixture(scope="module")
def ts():
    return fuzzy.build_ts_model(SectionV(), n_grid=81)


def test_pbh_on_known_pairs():
    A = np.diag([0.5, 1.0])
    assert observability.unobservable_modes(A, np.array([[1.0, 1.0]])) == []
    bad = observability.unobservable_modes(A, np.array([[1.0, 0.0]]))
    assert len(bad) == 1 and bad[0].eigenvalue == pytest.approx(1.0) and bad[0].rank == 1


def test_paper_coefficients_unobservable_at_one(ts):
    fs = augmented.filter_system(PAPER, ts)
    for k in (0, 13, 26):
        bad = observability.unobservable_modes(fs.A_bar, fs.C_bar[k])
        assert len(bad) == 1 and abs(bad[0].eigenvalue - 1) < 1e-9
        assert bad[0].n - bad[0].rank == 2  # constant bias vs constant (x, y) offset
    v, smin = observability.unobservable_direction(fs.A_bar, fs.C_bar[0], 1.0)
    assert smin < 1e-12
    np.testing.assert_allclose(fs.C_bar[0] @ v, 0.0, atol=1e-10)
    np.testing.assert_allclose(v[0:3], v[3:6], atol=1e-10)  # a constant bias: s(t) = s(t-1)


def test_scaled_coefficients_observable(ts):
    fs = augmented.filter_system(SectionV(), ts)
    tr = augmented.tracking_system(SectionV(), ts)
    assert all(not observability.unobservable_modes(fs.A_bar, C) for C in fs.C_bar)
    assert all(not observability.unobservable_modes(A, C) for A, C in zip(tr.A_bar, tr.C_bar))


def test_lemma_tables(ts):
    paper = observability.lemma1_table(augmented.filter_system(PAPER, ts)).set_index("equation")
    used = observability.lemma1_table(augmented.filter_system(SectionV(), ts)).set_index("equation")
    assert not paper.loc["(11) PBH", "holds"] and used.loc["(11) PBH", "holds"]
    assert not paper.loc["(13)", "holds"].all()  # eig(A_s) meets eig(I_3)
    t3 = observability.lemma3_table(augmented.tracking_system(PAPER, ts))
    assert not t3.loc[t3["equation"] == "(28)", "holds"].any()
    assert not t3.loc[t3["equation"] == "(26) PBH", "holds"].iloc[0]


def test_margin_grows_below_one(ts):
    margins = observability.margin_vs_scale(SectionV(), [0.9, 0.99, 1.0], ts=ts)
    m = margins["(11) filter"]
    assert m[0] > m[1] > m[2] and m[2] < 1e-12


def test_bad_shapes():
    with pytest.raises(ValueError, match="A: expected a square"):
        observability.pbh_modes(np.ones((2, 3)), np.ones((1, 3)))
    with pytest.raises(ValueError, match="C: expected shape"):
        observability.pbh_modes(np.eye(2), np.ones((1, 3)))
