"""Theorem 2 as printed: the outcomes of Step 1 (49) and Step 2 (53)-(55), settled by checked certificates."""

import numpy as np
import pytest

from nlos_repro import tracking as tr
from nlos_repro.config import PAPER, SectionV
from nlos_repro.lmi import certificates as cert


@pytest.fixture(scope="module")
def step1_rows():
    cfg = SectionV()
    cases = [("scaled", cfg, "one", 0.0), ("scaled", cfg, "one", 1e-2), ("paper", PAPER, "one", 1e-2)]
    return tr.as_stated_table(cases, solvers=("SDPA",), certificate_solver=None)


def test_step1_with_a_floor_is_infeasible_by_a_checked_certificate(step1_rows):
    for row in step1_rows[1:]:
        assert row["outcome"].startswith("infeasible"), row["outcome"]
        # certified violation q1 eps^2 / tr Z = q1 eps^2 / (2 + q1 eps^2 + 2 eps q1) with ||w|| = 1
        q, eps = 1e-3, 1e-2
        assert row["certified violation"] == pytest.approx(q * eps**2 / (2 + q * eps**2 + 2 * eps * q), rel=1e-6)
        assert f"{row['certified violation']:.2g}" in row["outcome"]  # the words carry the row's number
        assert not row["(46) check"].startswith("passed")


def test_step1_scaled_solver_point_passes_only_within_tolerance(step1_rows):
    row = step1_rows[1]
    # SDPA says optimal; its point passes the relative check of (49) but violates it by at least the
    # certified amount, and (46) fails by q1 on the lateral mode
    assert row["status SDPA"] in ("optimal", "optimal_inaccurate")
    assert "SDPA said" in row["outcome"] and "not a solution" in row["outcome"]
    assert f"{row['certificate radius']:.2g}" in row["outcome"]
    assert row["min eig W1"] >= 1e-2 * (1 - 1e-6)


def test_step1_without_floor_is_feasible_only_on_the_boundary(step1_rows):
    row = step1_rows[0]
    assert row["outcome"].startswith("feasible only on the boundary"), row["outcome"]
    assert "no margin" in row["PBH certificate"]
    assert np.isnan(row["certified violation"])


def test_payload_is_json_safe(step1_rows):
    import json

    payload = tr.as_stated_payload(step1_rows)
    assert all("time s" not in r for r in payload)
    assert payload[0]["certified violation"] == "nan"
    json.dumps(payload, allow_nan=False)


def test_step1_table_reports_every_solver_status():
    rows = tr.as_stated_table([("scaled", SectionV(), "one", 1e-2)], solvers=("SDPA", "CLARABEL"),
                              certificate_solver="SDPA")
    row = rows[0]
    assert {"status SDPA", "status CLARABEL"} <= set(row)
    assert row["solver certificate"].startswith("SDPA (")
    assert "infeasible" in row["solver certificate"]
    with pytest.raises(ValueError, match="solvers"):
        tr.as_stated_table([], solvers=())


@pytest.fixture(scope="module")
def step2_paper():
    return tr.paper_step2_system(PAPER)


def test_paper_step2_with_the_papers_coefficients_is_exactly_infeasible(step2_paper):
    # sum b = 1: the bias error modes at z = 1 are unobservable, and (53)+(55) with the factor 2 of
    # (50) needs |z| < 1/sqrt(2) on every unobservable mode
    p = step2_paper
    Z, info = cert.step2_pbh_certificate(p["system"], p["ctrl"], p["obs"])
    chk = cert.check_certificate(p["system"], Z, radius_min=tr.RADIUS_MIN)
    assert info["z"] == pytest.approx(1.0, abs=1e-9) and info["pbh_residual_rel"] < 1e-12
    assert chk.passed and chk.radius > 1e9


def test_paper_step2_scaled_is_settled_by_the_solver_certificate():
    p = tr.paper_step2_system(SectionV())
    system, obs = p["system"], p["obs"]
    Z, info = cert.step2_pbh_certificate(system, p["ctrl"], obs)
    pbh = cert.check_certificate(system, Z, radius_min=tr.RADIUS_MIN)
    # the sensor-bias mode z = 0.9748 is only almost unobservable: the PBH certificate has a finite radius
    assert abs(info["z"]) > np.sqrt(0.5) and info["pbh_residual_rel"] > 1e-9
    assert pbh.kind == "infeasible" and not pbh.passed
    g = info["group"]
    keep = [k for k, lab in enumerate(system.labels)
            if lab == "P3 floor" or lab.endswith(f"group {g}")
            or (lab.startswith("(53)") and obs[int(lab.split()[-1])]["g"] == g)]
    fr = cert.farkas_certificate(system.subset(keep), "SDPA")
    assert fr.check is not None and fr.check.passed
    full = [fr.Z[keep.index(k)] if k in keep else None for k in range(len(system.F0))]
    assert cert.check_certificate(system, full, radius_min=tr.RADIUS_MIN).passed


def test_step2_table_outcome_words_match_the_numbers():
    rows = tr.as_stated_step2_table([("paper", PAPER)], solvers=("SDPA",), certificate_solver=None)
    row = rows[0]
    assert row["outcome"].startswith("infeasible: a checked certificate (PBH unobservable mode)")
    assert f"{row['certified violation']:.2g}" in row["outcome"]
    assert row["status SDPA"] != "optimal" or "not a solution" in row["outcome"]
    # the margin-free blocks (the printed <= 0) are infeasible too: c = u^T (Q2 + ...) u > 0 needs no margin
    assert row["certificate without margins (printed <= 0)"].startswith("passed")
    assert "also passes" in row["outcome"]


def test_a_passing_point_beyond_the_certificate_radius_leaves_the_problem_unsettled():
    # weakly infeasible: [[-x, 1], [1, 0]] <= 0 has no solution, yet lambda_max ~ 1/x -> 0, so a point
    # with large x passes the relative check; Z = [[eps, 1], [1, 1/eps]] has c = 2, r = -eps (radius 2/eps)
    from nlos_repro.tracking import as_stated

    layout = cert.VariableLayout([("x", (1, 1), False)])

    def fun(v):
        x = v["x"][:, 0, 0]
        M = np.zeros((x.shape[0], 2, 2))
        M[:, 0, 0] = -x
        M[:, 0, 1] = M[:, 1, 0] = 1.0
        return [M]

    system = cert.affine_lmi(fun, layout, ["F"], 0.0)
    eps = 1e-7
    Z = [np.array([[eps, 1.0], [1.0, 1 / eps]])]
    chk = cert.check_certificate(system, Z, radius_min=tr.RADIUS_MIN)
    assert chk.passed and chk.radius == pytest.approx(2 / eps)
    far = np.array([1e9])
    run = cert.FeasibilityRun("TEST", "optimal", far, cert.verify_point(system, far), 0.0)
    assert run.report.passed
    words, _best, _ = as_stated._judge(system, [run], [(chk, Z)], tr.RADIUS_MIN)
    assert words.startswith("not settled") and "beyond the radius" in words
    near = np.array([1e3])  # inside the radius: the certificate proves this point violates
    run2 = cert.FeasibilityRun("TEST", "optimal", near, cert.verify_point(system, near), 0.0)
    assert cert.certified_violation_at(system, Z, near) > 0
    words2, _, _ = as_stated._judge(system, [run2], [(chk, Z)], tr.RADIUS_MIN)
    assert words2.startswith("infeasible")


def test_solver_errors_are_a_status_and_a_short_reason():
    from types import SimpleNamespace

    from nlos_repro.tracking import as_stated

    long = "Solver 'SDPA' failed. Try another solver, or solve with verbose=True for more information. " + "x" * 500
    s = as_stated._status(SimpleNamespace(status="error", error=long))
    assert s.startswith("error: ") and len(s) <= 7 + 60 and "Try another" not in s
    assert as_stated._status(SimpleNamespace(status="optimal", error=None)) == "optimal"
    rows = [{"coefficients": "a", "rules": "one", "W1 floor": 0.0, "status SDPA": s, "min eig W1": float("nan"),
             "(46) check": "no solver point", "outcome": "infeasible: long explanation ..."}]
    out = as_stated.as_stated_summary(rows)
    assert out == [{"coefficients": "a", "rules": "one", "W1 floor": 0.0, "(46) check": "no solver point",
                    "status SDPA": s, "outcome": "infeasible"}]


def test_second_solver_runs_on_the_one_rule_cases_only_and_says_so(monkeypatch):
    # the all-rules system contains the one-rule blocks: its checked PBH certificate settles it without the
    # second solver, which is marked "not run"; the least-violation problem of (floor, rule 0) is the same
    # for both cases and is solved once
    from nlos_repro.tracking import as_stated

    calls = {"feasibility": [], "farkas": 0}
    real_solve, real_farkas = cert.solve_feasibility, cert.farkas_certificate

    def solve(system, solver, **kw):
        calls["feasibility"].append((len(system.F0), solver))
        return real_solve(system, solver, **kw)

    def farkas(system, solver, **kw):
        calls["farkas"] += 1
        return real_farkas(system, solver, **kw)

    monkeypatch.setattr(as_stated.cert, "solve_feasibility", solve)
    monkeypatch.setattr(as_stated.cert, "farkas_certificate", farkas)
    cfg = SectionV()
    rows = tr.as_stated_table([("scaled", cfg, "one", 1e-2), ("scaled", cfg, "all", 1e-2)],
                              solvers=("SDPA", "TESTSOLVER"), certificate_solver="SDPA", corroboration_rules=())
    assert calls["feasibility"] == [(2, "SDPA"), (4, "SDPA")]   # floor + 1 rule, floor + 3 rules
    assert calls["farkas"] == 1
    for row in rows:
        assert row["status TESTSOLVER"] == "not run"
        assert "TESTSOLVER: not run" in row["points on (49) as posed"]
        assert row["outcome"].startswith("infeasible: a checked certificate (PBH left eigenvector)")
    assert rows[0]["solver certificate"] == rows[1]["solver certificate"]
    assert rows[0]["solver certificate"].startswith("SDPA (")
    with pytest.raises(ValueError, match="corroboration_rules"):
        tr.as_stated_table([("scaled", cfg, "one", 1e-2)], corroboration_rules=("some",))


def test_system_digest_tells_equal_and_different_systems():
    from nlos_repro.tracking import as_stated

    cfg = SectionV()
    A_list, B_list, n = as_stated._step1_matrices(cfg, "all")
    A1, B1, _ = as_stated._step1_matrices(cfg, "one")
    Q1, R = cfg.q1 * np.eye(n), cfg.r * np.eye(2)
    s_all = cert.step1_system(A_list, B_list, Q1, R, w_floor=1e-2).subset([0, 1])
    s_one = cert.step1_system(A1, B1, Q1, R, w_floor=1e-2).subset([0, 1])
    s_other = cert.step1_system(A1, B1, Q1, R, w_floor=2e-2).subset([0, 1])
    assert as_stated._system_digest(s_all) == as_stated._system_digest(s_one)
    assert as_stated._system_digest(s_other) != as_stated._system_digest(s_one)


def test_step2_solver_certificate_is_skipped_only_where_the_pbh_certificate_settles(monkeypatch):
    from nlos_repro.tracking import as_stated

    def no_farkas(*a, **k):
        raise AssertionError("the solver certificate must not run when the PBH certificate settles the case")

    monkeypatch.setattr(as_stated.cert, "farkas_certificate", no_farkas)
    monkeypatch.setattr(as_stated.cert, "solve_feasibility", lambda system, s, **kw: cert.FeasibilityRun(
        s, "infeasible", None, None, 0.0))
    row = tr.as_stated_step2_table([("paper", PAPER)], solvers=("SDPA",), certificate_solver="SDPA")[0]
    assert row["solver certificate"].startswith("not run: the PBH certificate settles the case")
    assert row["outcome"].startswith("infeasible: a checked certificate (PBH unobservable mode)")
