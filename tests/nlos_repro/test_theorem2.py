"""Theorem 2: assembly of (41)/(43), the Step 1 LMI and the independent verification."""

import json

import numpy as np
import pytest
import scipy.linalg

from nlos_repro import tracking as tr
from nlos_repro.config import SectionV
from nlos_repro.lmi.theorem2 import (
    design_step1,
    paper_closed_loop,
    paper_Q_bar,
    theorem2_block,
    verify_step1,
    verify_theorem2,
)
from nlos_repro.lmi.verify import LMIInfeasibleError, LMIVerificationError
from repro_core.linsys import VerificationReport


def _rand(rng, *shape):
    return rng.standard_normal(shape)


def test_block_43_is_the_dissipation_inequality():
    rng = np.random.default_rng(0)
    n, nv, m = 5, 3, 2
    A, H, F = _rand(rng, n, n) * 0.3, _rand(rng, n, nv), _rand(rng, m, n)
    P = np.eye(n) + 0.1 * np.ones((n, n))
    Q = np.diag(rng.uniform(0, 1, n))
    R = 0.5 * np.eye(m)
    rho = 2.0
    M = theorem2_block(A, H, P, Q, F, R, rho)
    for _ in range(5):
        xi, w = _rand(rng, n), _rand(rng, nv)
        nxt = A @ xi + H @ w
        u = F @ xi
        rhs = nxt @ P @ nxt - xi @ P @ xi + xi @ Q @ xi + u @ R @ u - rho * w @ w
        z = np.concatenate([xi, w])
        assert z @ M @ z == pytest.approx(rhs, rel=1e-12, abs=1e-12)


def test_paper_closed_loop_41_matches_the_equations_26_32_36():
    rng = np.random.default_rng(1)
    n, m, nz, nv, nr = 4, 2, 3, 5, 4
    A, B, C = _rand(rng, n, n), _rand(rng, n, m), _rand(rng, nz, n)
    H, N = _rand(rng, n, nv), _rand(rng, nz, nv)
    K, L = _rand(rng, m, n), _rand(rng, n, nz)
    Ar, Br = 0.3 * np.eye(n), 0.7 * np.eye(n)[:, :nr]
    cl = paper_closed_loop(A, B, K, L, C, H, N, Ar, Br)
    X, Xh, Xr = _rand(rng, n), _rand(rng, n), _rand(rng, n)
    v, r = _rand(rng, nv), _rand(rng, nr)
    u = K @ (Xh - Xr)
    X1 = A @ X + B @ u + H @ v                                   # (26)
    Xh1 = A @ Xh + B @ u + L @ (C @ X + N @ v - C @ Xh)           # (32)
    Xr1 = Ar @ Xr + Br @ r                                        # (36)
    xi = np.concatenate([X, Xr, X - Xh])
    expect = np.concatenate([X1, Xr1, X1 - Xh1])
    np.testing.assert_allclose(cl.A @ xi + cl.H @ np.concatenate([v, r]), expect, atol=1e-12)
    np.testing.assert_allclose(cl.F @ xi, u, atol=1e-12)
    Qb = paper_Q_bar(np.eye(n), 2 * np.eye(n))
    assert xi @ Qb @ xi == pytest.approx((X - Xr) @ (X - Xr) + 2 * (X - Xh) @ (X - Xh))


def test_step1_solves_a_controllable_system_and_verifies():
    A = [np.array([[1.0, 0.1], [0.0, 1.0]])]
    B = [np.array([[0.0], [0.1]])]
    res = design_step1(A, B, 1e-2 * np.eye(2), np.eye(1), [(0, 0)], lam=0.95)
    assert res.ok and res.verification.passed
    assert np.max(np.abs(np.linalg.eigvals(A[0] + B[0] @ res.K[0]))) < 1


def test_verify_step1_rejects_a_destabilizing_gain():
    A = [np.array([[1.0, 0.1], [0.0, 1.0]])]
    B = [np.array([[0.0], [0.1]])]
    res = design_step1(A, B, 1e-2 * np.eye(2), np.eye(1), [(0, 0)], lam=0.95)
    bad = verify_step1(A, B, [-res.K[0]], res.P1, 1e-2 * np.eye(2), np.eye(1), [(0, 0)], lam=0.95)
    assert not bad.passed and "FAILED" in bad.message


def test_step1_on_an_uncontrollable_unit_mode_fails_loudly():
    # the second state has eigenvalue 1 and is not moved by u: (46) with Q1 > 0 has no finite P1
    A = [np.eye(2)]
    B = [np.array([[1.0], [0.0]])]
    with pytest.raises((LMIInfeasibleError, LMIVerificationError)):
        design_step1(A, B, 1e-3 * np.eye(2), np.eye(1), [(0, 0)], margin=0.0)
    res = design_step1(A, B, 1e-3 * np.eye(2), np.eye(1), [(0, 0)], margin=0.0, strict=False,
                       objective="feasibility")
    assert not res.ok


def test_as_stated_step1_is_detected_as_degenerate():
    cfg = SectionV()
    out = tr.as_stated_step1(cfg, rules="one", solver="SDPA")
    s1 = out["step1"]
    assert not s1.ok  # whatever the status, (46) does not hold for P1 = W1^-1
    assert out["uncontrollable"][0] and out["uncontrollable"][0][0].modulus == pytest.approx(1.0)


@pytest.fixture(scope="module")
def small_design():
    # the design without smoothing models (3-state observer): a full two-step design in ~2 s
    return tr.design_tracking(SectionV(), smoothing=False)


def test_design_verifies_on_every_rule_combination(small_design):
    rep = small_design.verification
    J = small_design.ts.n_rules
    Kc = small_design.design.n_rules
    assert rep.passed and rep.n_blocks == Kc * Kc * J * J
    assert rep.worst_eig <= rep.threshold


@pytest.mark.parametrize("what", ["L", "K", "rho", "P3"])
def test_verification_rejects_a_perturbed_design(small_design, what):
    c = small_design
    if what == "L":
        rep = tr.verify_design(c, L=2.0 * c.L)
    elif what == "K":
        rep = tr.verify_design(c, K=3.0 * c.K)
    elif what == "rho":
        rep = tr.verify_design(c, rho=0.5 * c.rho)
    else:
        rep = tr.verify_design(c, P=(c.P1, c.P2, 0.5 * c.P3))
    assert not rep.passed


def test_a_perturbed_solution_fails_the_unified_check_with_its_worst_block_named(small_design):
    c = small_design
    ok = tr.verify_design(c)
    bad = tr.verify_design(c, L=2.0 * c.L)
    for rep in (ok, bad, c.verification, c.step1.verification):
        assert isinstance(rep, VerificationReport)
    assert ok.passed and not bad.passed
    assert bad.worst_rel > bad.rtol and bad.worst_eig > bad.threshold and "FAILED" in bad.message
    assert bad.n_blocks == ok.n_blocks and len(bad.worst_label) == 4  # (k, l, i, j)
    assert bad.worst_pair == bad.worst_label
    d = bad.as_dict()
    assert d["passed"] is False and d["worst_label"] == list(bad.worst_label)
    assert list(d) == ["passed", "worst_label", "worst_eig", "worst_rel", "threshold", "rtol", "n_blocks",
                       "min_eig_P", "message"]
    json.dumps(d)


def test_verify_theorem2_checks_dimensions(small_design):
    loops = tr.closed_loop_combinations(small_design, all_pairs=False)
    with pytest.raises(ValueError, match="loops"):
        verify_theorem2(loops, (np.eye(2),), np.eye(2), np.eye(2), 1.0)
    with pytest.raises(ValueError, match="rho"):
        verify_theorem2(loops, (small_design.P1, small_design.P2, small_design.P3), small_design.Q_bar,
                        small_design.R, -1.0)


def _numpy_only_worst(cert, rho):
    """Largest lambda_max / max(1, ||block||) of (43) rebuilt from the results-file certificate."""
    P = np.array(cert["P"], dtype=float)
    worst = -np.inf
    for b in cert["blocks"]:
        A, H, W = (np.array(b[k], dtype=float) for k in ("A", "H", "W"))
        top = A.T @ P @ A - P + W
        M = np.block([[top, A.T @ P @ H], [H.T @ P @ A, H.T @ P @ H - rho * np.eye(H.shape[1])]])
        ev = np.linalg.eigvalsh(0.5 * (M + M.T))
        worst = max(worst, ev[-1] / max(1.0, np.abs(ev).max()))
    return worst


def test_certificate_in_the_results_file_is_checked_with_numpy_alone(small_design):
    from repro_core.results import to_jsonable

    cert = json.loads(json.dumps(to_jsonable(small_design.certificate())))  # what theorem2.json holds
    assert set(cert) >= {"P", "rho", "blocks", "rtol"}
    assert set(cert["blocks"][0]) >= {"pair", "A", "H", "W"}
    n = len(cert["P"])
    assert all(np.shape(b["A"]) == (n, n) and np.shape(b["W"]) == (n, n) and len(b["H"]) == n for b in cert["blocks"])
    assert _numpy_only_worst(cert, cert["rho"]) <= cert["rtol"]
    assert _numpy_only_worst(cert, 0.9 * cert["rho"]) > cert["rtol"]  # rho* is the optimum: 0.9 rho* fails
    # the distinct blocks stand for every (k, l, i, j) combination checked by verify_design
    labels = sorted(tuple(p) for b in cert["blocks"] for p in b["represents"])
    assert len(labels) == len(set(labels)) == cert["n_combinations"] == small_design.verification.n_blocks


def test_certificate_weight_includes_the_control_penalty(small_design):
    cert = small_design.certificate()
    b = cert["blocks"][0]
    lp = tr.closed_loop_combinations(small_design, all_pairs=False)[0]
    np.testing.assert_allclose(b["W"], small_design.Q_bar + lp.F.T @ small_design.R @ lp.F)
    assert np.abs(b["W"] - small_design.Q_bar).max() > 0  # K^T R K is in W, not left out


# ----------------------------------------------------------------------------- one assembly, two algebras


def _cvx_value(fun, values):
    """Evaluate a block function with cvxpy unknowns set to ``values`` (name -> array or list of arrays)."""
    import cvxpy as cp

    var = {}
    for k, v in values.items():
        if isinstance(v, list):
            var[k] = [cp.Variable(np.shape(x), symmetric=k in ("Rs", "Ss")) for x in v]
            for x_, x in zip(var[k], v):
                x_.value = x
        else:
            var[k] = cp.Variable(np.shape(v), symmetric=k in ("P2", "P3"))
            var[k].value = v
    return [(lab, blk.value) for lab, blk in fun(var)]


def _rel_gap(a, b):
    return np.abs(a - b).max() / max(1.0, np.abs(b).max())


def test_exact_step2_block_is_43_in_schur_form():
    """The Schur complement of step2_exact_blocks on -P_z is theorem2_block of the reduced loop."""
    from nlos_repro.lmi.problems import ControllerCombination, ObserverCombination, NUMPY, step2_exact_blocks

    rng = np.random.default_rng(5)
    n1, no, nz, nv, m = 3, 4, 2, 3, 2
    c = ControllerCombination(0.3 * _rand(rng, n1, n1), _rand(rng, n1, no), _rand(rng, n1, nv), _rand(rng, m, n1),
                              _rand(rng, m, no), g=0)
    o = ObserverCombination(0.3 * _rand(rng, no, no), _rand(rng, nz, no), _rand(rng, no, nv), _rand(rng, nz, nv), g=0)
    S = _rand(rng, n1, n1)
    P1 = S @ S.T + np.eye(n1)
    S = _rand(rng, no, no)
    P3 = S @ S.T + np.eye(no)
    L = 0.2 * _rand(rng, no, nz)
    Q1, Q2, R = np.eye(n1), 0.5 * np.eye(no), 0.3 * np.eye(m)
    A_r, B_r = 0.5 * np.eye(2), 0.5 * np.eye(2)
    rho = 7.0
    blocks = step2_exact_blocks([c], [o], P1, Q1, Q2, R, A_r, B_r, np.eye(2), P3, [P3 @ L], rho, alg=NUMPY)
    assert [lab for lab, _ in blocks] == ["reference block", "(43) ctrl 0 obs 0"]
    B = blocks[1][1]
    k = n1 + no + nv
    Pz = scipy.linalg.block_diag(P1, P3)
    schur = B[:k, :k] + B[:k, k:] @ np.linalg.solve(Pz, B[k:, :k])
    Az = np.block([[c.A11, c.A13], [np.zeros((no, n1)), o.A - L @ o.C]])
    Hz = np.vstack([c.H1, o.H - L @ o.N])
    ref = theorem2_block(Az, Hz, Pz, scipy.linalg.block_diag(Q1, Q2), np.hstack([c.F1, c.F3]), R, rho)
    assert _rel_gap(schur, ref) < 1e-10


def test_step2_paper_blocks_cvxpy_and_numpy_agree():
    from nlos_repro.lmi.problems import CVXPY, NUMPY, step2_paper_blocks

    rng = np.random.default_rng(6)
    n1, no, nz, nv, m = 2, 3, 2, 2, 1
    ctrl = [{"A11": _rand(rng, n1, n1), "A13": _rand(rng, n1, no), "H1": _rand(rng, n1, nv), "F1": _rand(rng, m, n1),
             "F3": _rand(rng, m, no), "g": g} for g in (0, 1, None)]
    obs = [{"A": _rand(rng, no, no), "C": _rand(rng, nz, no), "H": _rand(rng, no, nv), "N": _rand(rng, nz, nv), "g": g}
           for g in (0, 1, 1)]
    sym = lambda k: (lambda S: S + S.T)(_rand(rng, k, k))  # noqa: E731
    vals = {"P2": sym(2), "P3": sym(no), "M": [_rand(rng, no, nz) for _ in range(2)], "Rs": [sym(no), sym(no)],
            "Ss": [sym(nv), sym(nv)], "rho": np.array(3.0)}
    args = (ctrl, obs, np.eye(n1), np.eye(n1), np.eye(no), np.eye(m), 0.5 * np.eye(2), 0.5 * np.eye(2), 2)

    def cvx(v):
        return step2_paper_blocks(*args, v["P2"], v["P3"], v["M"], v["Rs"], v["Ss"], v["rho"], alg=CVXPY,
                                  sym=CVXPY.sym)

    num = step2_paper_blocks(*args, vals["P2"], vals["P3"], vals["M"], vals["Rs"], vals["Ss"], 3.0, alg=NUMPY)
    got = _cvx_value(cvx, vals)
    assert [lab for lab, _ in got] == [lab for lab, _ in num]
    assert len(num) == 1 + 3 + 2 + 4  # reference, (53) per obs, (54) per group, (55) per ctrl and group
    assert max(_rel_gap(g, n) for (_, g), (_, n) in zip(got, num)) < 1e-9


def test_exact_step2_blocks_at_the_solution_cvxpy_equals_numpy(small_design):
    """Step 2 "exact" as the solver posed it (cvxpy, at its point) equals the numpy block at the
    same point to 1e-9 relative; every block holds with its margin, and the check of (43) on the
    full loop passes with the same P2, P3, L."""
    from nlos_repro.lmi.problems import CVXPY, NUMPY, step2_exact_blocks

    assert small_design.design.step2_method == "exact"
    inp = tr.step2_inputs(SectionV(), smoothing=False)
    assert np.abs(inp["P1"] - small_design.P1).max() <= 1e-12 * np.abs(small_design.P1).max()  # same Step 1
    s2 = small_design.step2
    args = (inp["ctrl"], inp["obs"], inp["P1"], inp["Q1"], inp["Q2"], inp["R"], inp["A_r"], inp["B_r"])
    vals = {"P2": s2.P2, "P3": s2.P3, "M": list(s2.M), "rho": np.array(s2.rho)}
    got = _cvx_value(lambda v: step2_exact_blocks(*args, v["P2"], v["P3"], v["M"], v["rho"], alg=CVXPY,
                                                  sym=CVXPY.sym), vals)
    num = step2_exact_blocks(*args, s2.P2, s2.P3, list(s2.M), s2.rho, alg=NUMPY)
    assert len(num) == s2.n_lmis
    assert max(_rel_gap(g, n) for (_, g), (_, n) in zip(got, num)) < 1e-9
    lam = [np.linalg.eigvalsh(n)[-1] / max(1.0, np.abs(n).max()) for _, n in num]
    assert max(lam) <= small_design.design.verify_rtol  # the solver's blocks hold at its point
    assert small_design.verification.passed
