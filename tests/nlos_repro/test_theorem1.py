"""Tests of the Theorem 1 LMI design (22)-(23) and its independent verification."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from nlos_repro.augmented import jacobian_example
from nlos_repro.lmi import problems
from nlos_repro.lmi import theorem1 as t1mod
from nlos_repro.lmi.solvers import available_solvers, solve_sdp
from nlos_repro.lmi.theorem1 import design_theorem1, rho_lower_bound
from nlos_repro.lmi.verify import (
    LMIInfeasibleError,
    LMIVerificationError,
    rule_unobservable_modes,
    theorem1_block,
    verify_theorem1,
)
from repro_core.linsys import VerificationReport

HAVE_SDPA = "SDPA" in cp.installed_solvers()
HAVE_SCS = "SCS" in cp.installed_solvers()
PAPER_A = (0.4, 0.3, 0.2, 0.1)  # Section V extrapolation coefficients, sum 1


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def nlos15():
    """The 15-state, 27-rule example with coefficients x 0.95 (feasible)."""
    return _nlos_example(0.95 * np.array(PAPER_A))


@pytest.fixture(scope="module")
def nlos15_design(nlos15):
    A, H, Cs, Q = nlos15
    return design_theorem1(A, H, Cs, Q)


@pytest.fixture(scope="module")
def nlos6():
    """A 6-state (d = 0) version: 3 distinct outputs, each used by 2 rules."""
    pts = [(-45.0, -45.0), (10.0, 10.0), (45.0, -45.0)]
    return _nlos_example(np.array([0.9]), points=pts, copies=2)


# ----------------------------------------------------------------------------- known answers


@pytest.mark.parametrize(
    "a, h, c, q",
    [(1.2, 1.0, 1.0, 1.0), (0.5, 1.0, 2.0, 0.3), (-1.1, 0.5, 1.5, 2.0), (0.5, 0.1, 1.0, 1.0)],
)
def test_scalar_single_rule_matches_bounded_real_lemma(a, h, c, q):
    """One scalar rule: e(t+1) = (a - l c) e + h v - l n, weight q.

    For one rule the change of variables Y = P L is exact, so rho* equals
    min_l ||T_l||_inf^2 = min_l q (h^2 + l^2) / (1 - |a - l c|)^2.  With
    u = a - l c the one-sided derivatives at u = 0 show that the deadbeat gain
    l = a / c is optimal iff h^2 c^2 + a^2 >= |a|, giving rho* = q (h^2 + a^2/c^2);
    the last case violates that condition and is checked by brute force only.
    """
    res = design_theorem1([[a]], [[h]], [[[c]]], [[q]])
    brute = _brute_rho_scalar(a, h, [c], q)
    assert res.rho == pytest.approx(brute, rel=1e-5)
    if h * h * c * c + a * a >= abs(a):
        assert res.rho == pytest.approx(q * (h * h + a * a / (c * c)), rel=1e-5)
        assert res.L[0].item() == pytest.approx(a / c, rel=1e-3, abs=1e-3)
    else:
        assert res.rho < q * (h * h + a * a / (c * c)) * (1 - 1e-3)
    assert res.verification.passed


def test_scalar_two_rules_all_pairs_brute_force():
    """Two scalar rules, all pairs: nested brute force over (l, p) vs the SDP."""
    a, h, q, cs = 1.2, 1.0, 1.0, [1.0, 1.6]
    brute = _brute_rho_scalar(a, h, cs, q)
    for share in (True, "output", False):
        res = design_theorem1([[a]], [[h]], [[[c]] for c in cs], [[q]], share_gains=share)
        assert res.rho == pytest.approx(brute, rel=1e-5), share
    relaxed = design_theorem1([[a]], [[h]], [[[c]] for c in cs], [[q]], pairs="relaxed")
    assert relaxed.verification.passed
    assert relaxed.rho < brute * (1 - 1e-2)  # strictly less conservative here


def test_static_case_attains_lower_bound():
    """A_bar = 0: e(t+1) = H v - L n, so L = 0, P = Q and rho* = lambda_max(H^T Q H)."""
    rng = np.random.default_rng(0)
    H = np.linalg.qr(rng.standard_normal((4, 2)))[0]  # orthonormal columns
    Cs = [rng.standard_normal((2, 4)) for _ in range(3)]
    res = design_theorem1(np.zeros((4, 4)), H, Cs, np.eye(4))
    assert rho_lower_bound(H, np.eye(4)) == pytest.approx(1.0)
    assert res.rho == pytest.approx(1.0, rel=1e-6)
    Qw = np.diag([3.0, 1.0, 0.5, 0.0])
    res = design_theorem1(np.zeros((4, 4)), H, Cs, Qw)
    assert res.rho == pytest.approx(rho_lower_bound(H, Qw), rel=1e-6)


def test_q_identity_gives_rho_at_least_one(nlos15):
    """With Q = I, v(t) reaches e(t+1) unfiltered: rho* >= 1 (note 5)."""
    A, H, Cs, _ = nlos15
    res = design_theorem1(A, H, Cs, np.eye(A.shape[0]))
    assert res.rho_lower_bound == pytest.approx(1.0)
    assert res.rho >= 1.0
    assert res.verification.passed


# ----------------------------------------------------------------------------- the example


def test_nlos_example_feasible_and_verified(nlos15, nlos15_design):
    A, H, Cs, Q = nlos15
    res = nlos15_design
    assert res.verification.passed
    assert res.verification.n_blocks == 27 * 27
    assert res.n_gains == 1 and res.n_lmis == 9  # one gain, one LMI per distinct C_j
    assert len(res.L) == 27 and len(res.Y) == 27
    assert res.rho >= res.rho_lower_bound
    # the returned arrays are consistent and read-only
    assert np.allclose(res.P @ res.L[5], res.Y[5], atol=1e-8 * np.abs(res.Y[5]).max())
    with pytest.raises(ValueError):
        res.P[0, 0] = 1.0
    # the error dynamics A - L C_j are Schur for every rule
    for C in Cs[::3]:
        assert np.max(np.abs(np.linalg.eigvals(A - res.L[0] @ C))) < 1.0


def test_perturbed_solutions_fail_verification(nlos15, nlos15_design):
    A, H, Cs, Q = nlos15
    r = nlos15_design
    L = list(r.L)
    ok = verify_theorem1(A, H, Cs, Q, r.P, L, r.rho, "all")
    assert ok.passed and ok.worst_rel <= 1e-7
    bad_L = verify_theorem1(A, H, Cs, Q, r.P, [1.5 * x for x in L], r.rho, "all")
    bad_P = verify_theorem1(A, H, Cs, Q, 1.5 * r.P, L, r.rho, "all")
    bad_rho = verify_theorem1(A, H, Cs, Q, r.P, L, 0.99 * r.rho, "all")
    for rep in (bad_L, bad_P, bad_rho):
        assert not rep.passed
        assert rep.worst_eig > rep.threshold
        assert "FAILED" in rep.message
    neg_P = verify_theorem1(A, H, Cs, Q, -r.P, L, r.rho, "all")
    assert not neg_P.passed and neg_P.min_eig_P < 0


def test_theorem1_report_names_the_worst_rule_pair_and_lays_out_every_pair(nlos15, nlos15_design):
    A, H, Cs, Q = nlos15
    r = nlos15_design
    J = len(Cs)
    full = verify_theorem1(A, H, Cs, Q, r.P, list(r.L), r.rho, "all")
    relaxed = verify_theorem1(A, H, Cs, Q, r.P, list(r.L), r.rho, "relaxed")
    for rep, pairs, n in ((full, "all", J * J), (relaxed, "relaxed", J * (J + 1) // 2)):
        assert isinstance(rep, VerificationReport)
        assert rep.pairs == pairs and rep.rho == r.rho and rep.n_blocks == n
        assert rep.block_max_eig.shape == (J, J) and int(np.sum(~np.isnan(rep.block_max_eig))) == n
        i, j = rep.worst_pair
        assert rep.block_max_eig[i, j] == rep.worst_eig
        assert rep.min_eig_P == pytest.approx(np.linalg.eigvalsh(r.P)[0])
    assert np.isnan(relaxed.block_max_eig[1, 0]) and not np.isnan(relaxed.block_max_eig[0, 1])
    assert r.verification.worst_pair == full.worst_pair


def test_infeasible_when_bias_model_has_eigenvalue_one():
    """Paper's coefficients (sum 1): eigenvalue 1 unobservable, Q > 0 on it (note 3)."""
    A, H, Cs, Q = _nlos_example(np.array(PAPER_A))
    modes = rule_unobservable_modes(A, Cs, Q)
    assert len(modes) == 1
    m = modes[0]
    assert m.eigenvalue == pytest.approx(1.0)
    assert m.rules == tuple(range(27)) and m.dimension == 2
    assert m.q_weight > 0 and m.blocks_theorem1()
    x = m.basis[:, 0]
    assert np.allclose(A @ x, x) and np.allclose(Cs[0] @ x, 0, atol=1e-9)
    with pytest.raises(LMIInfeasibleError, match="eigenvalue 1 .*not observable") as exc:
        design_theorem1(A, H, Cs, Q)
    assert exc.value.eigenvalue == pytest.approx(1.0)
    assert exc.value.pair == (0, 0)
    assert exc.value.attempts == ()  # proved by the PBH precheck, no solver called
    assert "sum(a_i) = 1" in str(exc.value)


@pytest.mark.skipif(not HAVE_SDPA, reason="SDPA (sdpa-python) not installed")
def test_infeasible_reported_by_solver_names_the_mode():
    A, H, Cs, Q = _nlos_example(np.array(PAPER_A), points=[(-45.0, 10.0), (45.0, 45.0)], copies=1)
    with pytest.raises(LMIInfeasibleError, match="eigenvalue 1 .*not observable") as exc:
        design_theorem1(A, H, Cs, Q, precheck=False, solver="SDPA")
    assert exc.value.attempts[0].status == "infeasible"


def test_scaled_coefficients_are_observable(nlos15):
    A, _, Cs, Q = nlos15
    assert rule_unobservable_modes(A, Cs, Q) == ()


# ----------------------------------------------------------------------------- structure


def test_gain_sharing_gives_same_rho(nlos6):
    A, H, Cs, Q = nlos6
    res = {s: design_theorem1(A, H, Cs, Q, share_gains=s) for s in (True, "output", False)}
    assert (res[True].n_lmis, res["output"].n_lmis, res[False].n_lmis) == (3, 9, 36)
    assert (res[True].n_gains, res["output"].n_gains, res[False].n_gains) == (1, 3, 6)
    for s, r in res.items():
        assert r.verification.passed, s
        assert r.rho == pytest.approx(res[True].rho, rel=1e-6), s
    rel = {s: design_theorem1(A, H, Cs, Q, pairs="relaxed", share_gains=s) for s in (True, False)}
    assert (rel[True].n_lmis, rel[False].n_lmis) == (6, 21)
    assert rel[True].rho == pytest.approx(rel[False].rho, rel=1e-6)
    assert rel[True].rho <= res[True].rho * (1 + 1e-6)  # relaxed is never more conservative
    assert rel[True].gain_index == (0, 0, 1, 1, 2, 2)


def test_relaxed_verification_is_weaker_than_all_pairs():
    a, h, q, cs = 1.2, 1.0, 1.0, [1.0, 1.6]
    Cs = [[[c]] for c in cs]
    r = design_theorem1([[a]], [[h]], Cs, [[q]], pairs="relaxed")
    assert verify_theorem1([[a]], [[h]], Cs, [[q]], r.P, r.L, r.rho, "relaxed").passed
    assert not verify_theorem1([[a]], [[h]], Cs, [[q]], r.P, r.L, r.rho, "all").passed


def test_numpy_block_matches_cvxpy_block():
    rng = np.random.default_rng(1)
    n, nv, nz = 3, 2, 2
    A, H, C = rng.standard_normal((n, n)), rng.standard_normal((n, nv)), rng.standard_normal((nz, n))
    Q = np.eye(n)
    P0 = rng.standard_normal((n, n))
    P0 = P0 @ P0.T + np.eye(n)
    Y0 = rng.standard_normal((n, nz))
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, nz))
    rho = cp.Variable()
    P.value, Y.value, rho.value = P0, Y0, 2.5
    expr = problems.theorem1_block(A, H, C, Q, P, Y, rho, alg=problems.CVXPY).value
    ref = theorem1_block(A, H, C, Q, P0, Y0, 2.5)
    assert np.array_equal(expr, expr.T)  # symmetric on purpose, not by cvxpy's (X + X^T)/2
    assert np.allclose(expr, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    # the numpy algebra on a batch gives every member's block
    Pb, Yb = np.stack([P0, 2 * P0]), np.stack([Y0, -Y0])
    batch = problems.theorem1_block(A, H, C, Q, Pb, Yb, np.array([2.5, 1.0])[:, None, None], alg=problems.NUMPY)
    assert np.allclose(batch[1], theorem1_block(A, H, C, Q, 2 * P0, -Y0, 1.0))


@pytest.mark.parametrize("pairs", ["all", "relaxed"])
def test_solver_blocks_and_checked_blocks_are_the_same_function(nlos6, pairs):
    """The SDP's cvxpy block (22) at the solver's point equals the numpy block (1e-9 relative),
    and the verification's eigenvalues (blocks from P and Y_i = P L_i) are those of the cvxpy
    blocks at (P, P L_i, rho): one assembly of (22), two algebras."""
    A, H, Cs, Q = nlos6
    r = design_theorem1(A, H, Cs, Q, pairs=pairs, share_gains=False)
    n, nz = A.shape[0], Cs[0].shape[0]
    P, Y, rho = cp.Variable((n, n), symmetric=True), cp.Variable((n, nz)), cp.Variable()
    J = len(Cs)
    lam = np.full((J, J), np.nan)
    for i in range(J):
        for j in range(J):
            P.value, Y.value, rho.value = r.P, r.Y[i], r.rho
            cvx = problems.theorem1_block(A, H, Cs[j], Q, P, Y, rho, alg=problems.CVXPY).value
            num = problems.theorem1_block(A, H, Cs[j], Q, r.P, r.Y[i], r.rho, alg=problems.NUMPY)
            assert np.abs(cvx - num).max() <= 1e-9 * np.abs(num).max()
            Y.value = r.P @ r.L[i]  # what the check uses
            lam[i, j] = np.linalg.eigvalsh(problems.theorem1_block(A, H, Cs[j], Q, P, Y, rho,
                                                                   alg=problems.CVXPY).value)[-1]
    checked = r.verification.block_max_eig
    if pairs == "all":
        scale = max(1.0, float(np.nanmax(np.abs(checked))))
        assert np.nanmax(np.abs(lam - checked)) <= 1e-9 * scale
    else:  # the relaxed report holds Phi_ii and Phi_ij + Phi_ji (i < j); compare the diagonal
        assert np.allclose(np.diag(checked), np.diag(lam), rtol=0, atol=1e-9 * max(1.0, np.abs(lam).max()))
    assert r.verification.passed and r.verification.worst_eig <= r.verification.threshold


# ----------------------------------------------------------------------------- failures


@pytest.mark.skipif(not HAVE_SCS, reason="SCS not installed")
def test_inaccurate_optimal_point_is_rejected():
    """SCS at eps = 1e-2 says 'optimal' but its point violates (22)."""
    args = ([[1.2]], [[1.0]], [[[1.0]], [[1.6]]], [[1.0]])
    with pytest.raises(LMIVerificationError) as exc:
        design_theorem1(*args, solver="SCS", solver_options={"SCS": {"eps_abs": 1e-2, "eps_rel": 1e-2}})
    err = exc.value
    assert err.attempts[-1].status in ("optimal", "optimal_inaccurate")
    assert err.eigenvalue > err.report.threshold
    assert str(err.pair) in str(err)


def test_failed_verification_raises_even_if_status_optimal(monkeypatch):
    """Every solver's point is checked; if all fail, the worst pair is reported."""
    real = t1mod.verify_theorem1

    def strict(A, H, Cs, Q, P, L, rho, pairs, tol):  # as if every solver overshot rho by 1 %
        return real(A, H, Cs, Q, P, L, 0.99 * rho, pairs, tol)

    monkeypatch.setattr(t1mod, "verify_theorem1", strict)
    solvers = [s for s in available_solvers() if s != "SCS"]
    with pytest.raises(LMIVerificationError, match=r"worst block \(i, j\) = \(0, 0\)") as exc:
        design_theorem1([[1.2]], [[1.0]], [[[1.0]]], [[1.0]], solver=solvers)
    assert len(exc.value.attempts) == len(solvers)
    assert all(a.status.startswith("optimal") and not a.accepted for a in exc.value.attempts)
    assert exc.value.eigenvalue > 0


@pytest.mark.skipif(not HAVE_SDPA, reason="SDPA (sdpa-python) not installed")
def test_sdpa_result_does_not_depend_on_call_history(nlos15):
    """Guard for the subprocess isolation of SDPA (see nlos_repro.lmi.solvers).

    In a plain ``python`` process, sdpa-python 0.2.3 fails on this 16-block
    problem ("noINFO", "Step length is too small") after solving the 2-rule
    problem first; whether it does depends on the process's history (under
    pytest, with more modules loaded, the in-process call happened to succeed),
    so this test guards the isolated path rather than reproducing the bug."""
    A, H, Cs, Q = nlos15
    first = design_theorem1(A, H, Cs[:6], Q, solver="SDPA")  # 2 distinct C_j
    second = design_theorem1(A, H, Cs[:12], Q, share_gains="output", solver="SDPA")  # 4 distinct
    assert first.verification.passed and second.verification.passed
    assert second.n_lmis == 16
    third = design_theorem1(A, H, Cs[:12], Q, solver="SDPA")
    assert second.rho == pytest.approx(third.rho, rel=1e-5)


def test_solve_sdp_falls_back():
    x = cp.Variable((2, 2), symmetric=True)
    prob = cp.Problem(cp.Minimize(cp.trace(x)), [x >> np.eye(2)])
    calls = []

    def accept(p):
        calls.append(len(calls))
        return len(calls) > 1, "rejected for the test", len(calls)

    out = solve_sdp(prob, preferred=("NOSUCHSOLVER",) + available_solvers()[:2], accept=accept)
    if len(available_solvers()) < 2:
        pytest.skip("needs two SDP solvers")
    assert out.attempts[0].status == "not_installed"
    assert not out.attempts[1].accepted and out.attempts[1].reason == "rejected for the test"
    assert out.success and out.solver == out.attempts[2].solver and out.payload == 2
    assert out.value == pytest.approx(2.0, rel=1e-6)


# ----------------------------------------------------------------------------- bad input


def _good():
    return np.array([[0.5]]), np.array([[1.0]]), [np.array([[1.0]])], np.array([[1.0]])


@pytest.mark.parametrize(
    "which, value, match",
    [
        ("A", np.ones((2, 3)), "^A_bar: must be square"),
        ("A", np.ones(3), "^A_bar: must be a 2-D matrix"),
        ("A", np.array([[np.nan]]), "^A_bar: contains NaN"),
        ("H", np.ones((2, 1)), "^H_bar: expected 1 rows"),
        ("C", [], "^C_bars: must contain at least one"),
        ("C", np.array([[1.0]]), "^C_bars: must be a sequence"),
        ("C", [np.ones((1, 2))], r"^C_bars\[0\]: expected shape"),
        ("C", [np.ones((1, 1)), np.ones((2, 1))], r"^C_bars\[1\]: expected shape"),
        ("Q", np.ones((2, 2)), r"^Q: expected shape \(1, 1\)"),
        ("Q", np.array([[-1.0]]), "^Q: must be positive semidefinite"),
        ("Q", "x", "^Q: must be a numeric array"),
        ("Q", np.array([[1j]]), "^Q: must be real"),
    ],
)
def test_bad_input_raises_value_error(which, value, match):
    A, H, Cs, Q = _good()
    args = {"A": A, "H": H, "C": Cs, "Q": Q}
    args[which] = value
    with pytest.raises(ValueError, match=match):
        design_theorem1(args["A"], args["H"], args["C"], args["Q"])


def test_bad_q_shape_2x2():
    A, H, Cs = np.eye(2) * 0.5, np.eye(2), [np.eye(2)]
    with pytest.raises(ValueError, match="^Q: must be symmetric"):
        design_theorem1(A, H, Cs, np.array([[1.0, 0.5], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="^Q: must be positive semidefinite"):
        design_theorem1(A, H, Cs, np.array([[1.0, 2.0], [2.0, 1.0]]))


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"pairs": "some"}, "^pairs: must be one of"),
        ({"share_gains": "yes"}, "^share_gains: must be"),
        ({"tol": 0.0}, "^tol: must be in"),
        ({"p_margin": -1.0}, "^p_margin: must be non-negative"),
        ({"solver": ""}, "^solver: must be"),
        ({"solver": "NOSUCHSOLVER"}, "^solver: none of"),
    ],
)
def test_bad_options_raise_value_error(kw, match):
    with pytest.raises(ValueError, match=match):
        design_theorem1(*_good(), **kw)


def test_verify_bad_input():
    A, H, Cs, Q = _good()
    with pytest.raises(ValueError, match="^L: expected 1 gains"):
        verify_theorem1(A, H, Cs, Q, np.eye(1), [np.ones((1, 1))] * 2, 1.0)
    with pytest.raises(ValueError, match="^P: must be symmetric"):
        verify_theorem1(np.eye(2), np.eye(2), [np.eye(2)], np.eye(2),
                        np.array([[1.0, 1.0], [0.0, 1.0]]), [np.eye(2)], 1.0)
    with pytest.raises(ValueError, match="^rho: must be positive"):
        verify_theorem1(A, H, Cs, Q, np.eye(1), [np.ones((1, 1))], -1.0)


# ----------------------------------------------------------------------------- helpers


def _nlos_example(coeffs, points=None, copies=3):
    """Augmented system (11) of the TDOA example (see :func:`nlos_repro.augmented.jacobian_example`)."""
    return jacobian_example(np.asarray(coeffs, float), points, copies)


def _brute_rho_scalar(a, h, cs, q):
    """min_l min_p max_j rho_j(l, p) for scalar rules sharing one gain l.

    For n = nv = nz = 1 the block (70) is diag(q - p, -rho, -rho) + p b b^T with
    b = (a_j, h, -l), a_j = a - l c_j; eliminating the first row (Schur) gives
    rho >= (h^2 + l^2) (p + p^2 a_j^2 / (p (1 - a_j^2) - q)) for
    p > q / (1 - a_j^2), |a_j| < 1.  Each term is convex in p.
    """
    def inner(l):
        aj = [a - l * c for c in cs]
        if max(abs(x) for x in aj) >= 1:
            return np.inf
        pmin = max(q / (1 - x * x) for x in aj)

        def f(t):
            p = pmin + np.exp(t)
            return max((h * h + l * l) * (p + p * p * x * x / (p * (1 - x * x) - q)) for x in aj)

        return minimize_scalar(f, bounds=(-40, 20), method="bounded", options={"xatol": 1e-10}).fun

    lo = max(min((a - 1) / c, (a + 1) / c) for c in cs)
    hi = min(max((a - 1) / c, (a + 1) / c) for c in cs)
    grid = np.linspace(lo, hi, 2001)[1:-1]
    vals = [inner(x) for x in grid]
    k = int(np.argmin(vals))
    res = minimize_scalar(inner, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]),
                          method="bounded", options={"xatol": 1e-12})
    return min(res.fun, vals[k])


def test_python_control_frozen_rule_norms_meet_rho_star_from_below():
    from nlos_repro import fuzzy, localization
    from nlos_repro.config import SectionV
    from nlos_repro.lmi.verify import frozen_rule_hinf_norms

    cfg = SectionV()
    design = localization.design_filters(cfg, fuzzy.build_ts_model(cfg, n_grid=101), include_pose_only=False)["smoothing"]
    sys_, res = design.system, design.result
    norms = frozen_rule_hinf_norms(sys_.A_bar, sys_.H_bar, list(sys_.C_bar), res.L[0], design.Q)
    assert len(norms) == 9  # distinct output matrices
    worst = max(norms.values())
    assert worst <= res.rho * (1 + 1e-6)  # the LMI bounds every frozen rule
    assert worst >= 0.95 * res.rho  # and the common Lyapunov matrix costs less than 5 % here
    # a gain that is not the designed one breaks the bound
    assert max(frozen_rule_hinf_norms(sys_.A_bar, sys_.H_bar, list(sys_.C_bar), 1.3 * res.L[0], design.Q).values()) > res.rho
