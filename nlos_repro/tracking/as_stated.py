"""Theorem 2 exactly as printed, run as a diagnostic: Step 1 (46), (49) on (26), Step 2 (53)-(55).

For a fixed heading theta_i the lateral direction of the pose block of (26) and the bias
states F, S (eigenvalue 1 when sum b_i = 1) cannot be moved by u, so (46) with Q_1 > 0 has
no solution with finite P_1. :func:`as_stated_step1` solves (49) as printed and reports
the solver's outcome and the uncontrollable modes (PBH test, :func:`uncontrollable_modes`).

Settling the printed problems (:func:`as_stated_table`, :func:`as_stated_step2_table`)
--------------------------------------------------------------------------------------
Each problem is posed once with numpy (:mod:`nlos_repro.lmi.certificates`: (49) with
``W1 >= floor I``; (53)-(55) exactly as :func:`nlos_repro.lmi.theorem2.design_step2` poses
them for the variant's Step 1) and then:

* solved as a feasibility problem by each of two solvers, one call per solver, no fallback,
  every status exactly as cvxpy reports it, every returned point checked block by block
  (``lambda_max + margin <= rtol * max(1, ||block||)``);
* given an infeasibility certificate from a structural argument (the PBH left eigenvector of
  the uncontrollable unit mode for (49); the (almost) unobservable mode of modulus >= 1/sqrt(2)
  for (53)+(55), which the factor 2 of (50) cannot accommodate) and from a solver (the
  multipliers of the least-violation problem), each checked with numpy by
  :func:`nlos_repro.lmi.certificates.check_certificate`;
* judged by words generated from those numbers (column ``"outcome"``): a problem is called
  infeasible when a checked certificate has ``c > 0`` and radius ``c / ||r|| >= radius_min``
  (default :data:`RADIUS_MIN`) and every solver point that passes the point check is proved
  by the same certificate to violate a block (a passing point beyond the radius leaves the
  problem "not settled"); feasible when a solver point passes the check and no certificate
  does.

What runs where (notebook 3, full build): Step 1 -- SDPA on all eight cases, CLARABEL on the four
one-rule cases (``corroboration_rules``; on the all-rules cases, whose system contains the
one-rule blocks and is settled by the same checked certificate, CLARABEL ended in a solver error
in all four cases), the SDPA certificate of (floor, rule 0) once per configuration and floor
(``share_certificates``: the one- and all-rules cases pose the same subproblem). Step 2 -- SDPA on
both cases, SCS (2000 iterations) on the paper's coefficients only (``corroboration_cases``), the
SDPA certificate only where the PBH certificate does not settle the case (the scaled
coefficients: PBH radius 168; with the paper's the PBH certificate is exact, radius 4e11). The
quick build runs six Step 1 cases with SDPA alone and the structural certificate alone, and no
Step 2.

Run time, CPU seconds of the process and its SDPA subprocesses, on the 2-core reproduction
machine while other jobs ran (load average 1-13 for the first setting, 12-17 for the second; wall
times 3-5x the CPU): Step 1, eight cases, 119 s with every solver on every case and the
certificate per case, 31.6 s as above; Step 2, two cases, 104 s with both solvers and the SDPA
certificate on each case, 52.7 s as above. Every outcome, certificate and number is the same in both settings except the
entries "not run" (the solver's status and point of the runs left out). Alone, per Step 2 case:
SDPA 9-11 s, SCS 22 s at 2000 iterations (5-6 s at 500, where its status on the paper's
coefficients is optimal_inaccurate instead of infeasible_inaccurate), the SDPA certificate on one
gain group 11 s, assembling the 1621-unknown system with the variant's Step 1 4-5 s.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import re
import time

import numpy as np

from repro_core import linsys
from repro_core.linsys import symmetrize

from ..augmented import tracking_system
from ..config import SectionV
from ..fuzzy import build_ts_model
from ..lmi import certificates as cert
from ..lmi.theorem2 import design_step1, design_step2, matrix_conditioning, verify_step1
from ..lmi.verify import DEFAULT_RTOL

__all__ = [
    "RADIUS_MIN",
    "STEP2_SOLVER_OPTIONS",
    "as_stated_payload",
    "as_stated_step1",
    "as_stated_step2_table",
    "as_stated_table",
    "paper_step2_system",
    "as_stated_summary",
    "uncontrollable_modes",
]

#: A certificate settles infeasibility if no solution exists within this radius (2-norm of the
#: stacked unknowns): a point beyond it has entries ~1e6 times the data's scale, far outside
#: what the solvers return here.
RADIUS_MIN = 1e6


def uncontrollable_modes(A, B, *, rtol=1e-9):
    """PBH test: the eigenvalues z of A with rank [z I - A, B] < n, largest |z| first.

    :func:`repro_core.linsys.uncontrollable_modes` with eigenvalues closer than 1e-6 taken
    as one.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    rtol : float
        Relative rank tolerance (singular values below ``rtol * max(1, s_max)`` are zero).

    Returns
    -------
    list of repro_core.linsys.PBHMode
        ``eigenvalue``, ``modulus`` and ``deficiency`` (dimension of the uncontrollable
        eigenspace) of each mode.
    """
    return linsys.uncontrollable_modes(A, B, tol=rtol, cluster_atol=1e-6)


def as_stated_step1(cfg: SectionV, *, rules="all", q1=None, r=None, w_floor=0.0, objective="feasibility",
                    solver=None):
    """Step 1 (49) on the 23-state system (26) exactly as printed, as a diagnostic.

    Parameters
    ----------
    cfg : SectionV
        Coefficients (``cfg.b``, ``cfg.a``) and weights (``cfg.q1``, ``cfg.r``).
    rules : "all" or "one"
        "one": the LMI of rule 1 only (i = j = 0). "all": every pair (i, j); the block
        depends on (i, j) only through (A_i, B_i) -- three distinct headings -- and Y_j, and
        every Y_j faces the same constraints, so the problem is solved exactly with one Y and
        the three distinct (A_i, B_i).
    w_floor : float
        ``W1 >= w_floor I`` (0: the printed W1 > 0 read as W1 >= 0).
    objective : "feasibility" or "max_min_eig"

    Returns
    -------
    dict
        ``step1`` (Step1Result), ``uncontrollable`` (per distinct rule, the PBH modes
        (:class:`repro_core.linsys.PBHMode`) with |z| >= 1 - 1e-9), ``n_states``, ``Q1``,
        ``R``.
    """
    ts = build_ts_model(cfg)
    sysm = tracking_system(cfg, ts)
    n = sysm.n_states
    Q1 = (cfg.q1 if q1 is None else q1) * np.eye(n)
    R = (cfg.r if r is None else r) * np.eye(2)
    if rules == "one":
        A_list, B_list = [sysm.A_bar[0]], [sysm.B_bar[0]]
    elif rules == "all":
        idx = [int(np.flatnonzero(ts.rules[:, 2] == g)[0]) for g in range(ts.theta_points.size)]
        A_list, B_list = [sysm.A_bar[i] for i in idx], [sysm.B_bar[i] for i in idx]
    else:
        raise ValueError(f"rules: must be 'one' or 'all', got {rules!r}")
    pairs = [(i, 0) for i in range(len(A_list))]
    res = design_step1(A_list, B_list, Q1, R, pairs, n_gains=1, lam=1.0, w_floor=w_floor, objective=objective,
                       solver=solver, strict=False, margin=0.0)
    modes = [[m for m in uncontrollable_modes(A, B) if m.modulus >= 1 - 1e-9] for A, B in zip(A_list, B_list)]
    return {"step1": res, "uncontrollable": modes, "n_states": n, "Q1": Q1, "R": R}


def _step1_matrices(cfg, rules):
    ts = build_ts_model(cfg)
    sysm = tracking_system(cfg, ts)
    if rules == "one":
        return [sysm.A_bar[0]], [sysm.B_bar[0]], sysm.n_states
    if rules == "all":
        idx = [int(np.flatnonzero(ts.rules[:, 2] == g)[0]) for g in range(ts.theta_points.size)]
        return [sysm.A_bar[i] for i in idx], [sysm.B_bar[i] for i in idx], sysm.n_states
    raise ValueError(f"rules: must be 'one' or 'all', got {rules!r}")


_RULE_WORDS = {"one": "one-rule", "all": "all-rules"}


def _system_digest(system) -> str:
    """SHA-256 of a system's blocks (labels, F0, F, margins): equal digests, the same LMI problem."""
    h = hashlib.sha256()
    for lab, F0, F, m in zip(system.labels, system.F0, system.F, system.margins):
        F = F.tocsr(copy=True)   # a copy: sorting the indices must not touch the system
        F.sort_indices()
        for part in (str(lab).encode(), np.float64(m).tobytes(), np.ascontiguousarray(F0, float).tobytes(),
                     F.indptr.tobytes(), F.indices.tobytes(), F.data.tobytes(), str(F.shape).encode()):
            h.update(part)
    h.update(str(system.n_vars).encode())
    return h.hexdigest()


def _status(run) -> str:
    """A solver's status as cvxpy reported it; an exception as "error: " and a short reason."""
    if run.status == "error" and run.error:
        return f"error: {_short_reason(run.error)}"
    return run.status


def _short_reason(text, limit=60) -> str:
    """The first sentence of a solver's message, at most ``limit`` characters."""
    first = str(text).strip().splitlines()[0] if str(text).strip() else "no message"
    wrapped = re.match(r"^(\w+)\([\"'](.*)$", first)   # SolverError("Solver 'X' failed. ...") -> SolverError: ...
    if wrapped:
        first = f"{wrapped.group(1)}: {wrapped.group(2)}"
    first = first.split(". ")[0].rstrip("\"')")
    return first if len(first) <= limit else first[: limit - 3] + "..."


def _point_text(run) -> str:
    if run.report is None:
        return f"{run.solver}: no point"
    rep = run.report
    return (f"{run.solver}: worst lambda_max + margin = {rep.worst_eig:.3g} at {rep.worst_label} "
            f"({'<=' if rep.worst_rel <= rep.rtol else '>'} threshold {rep.threshold:.2g}: "
            f"{'passes' if rep.passed else 'fails'})")


def _cert_text(chk) -> str:
    if chk is None:
        return "none"
    rad = "inf" if not np.isfinite(chk.radius) else f"{chk.radius:.3g}"
    txt = (f"{chk.kind}: c = {chk.value:.3g} (> rounding bound {chk.value_bound:.1g}: "
           f"{'yes' if chk.value > chk.value_bound else 'no'}), ||r|| = {chk.residual:.2g}, radius {rad}, "
           f"certified violation {chk.violation:.3g}, {chk.n_blocks} blocks")
    if chk.kind == "no margin":
        txt += f"; no solution with margin mu and ||x|| < mu * {chk.margin_radius:.3g}"
    return txt


def _judge(system, runs, cands, radius_min, *, boundary=None):
    """The outcome words from the numbers (see the module docstring), and the certificate they cite.

    ``cands`` are (CertificateCheck or None, Z) pairs.  A solver point that passes the check is
    confronted with the certificate itself (:func:`~nlos_repro.lmi.certificates.certified_violation_at`):
    a positive bound proves it is not a solution; otherwise it lies beyond the certificate's
    radius and the problem is not settled.
    """
    good = [(c, Z) for c, Z in cands if c is not None and c.kind == "infeasible" and c.value > c.value_bound]
    settled = [(c, Z) for c, Z in good if c.radius >= radius_min]
    passing = [r for r in runs if r.report is not None and r.report.passed]
    failing = [r for r in runs if r.report is not None and not r.report.passed]
    fails = "".join(f"; {r.solver} said {r.status} but its point fails the check (worst {r.report.worst_eig:.2g} > "
                    f"threshold {r.report.threshold:.2g})" for r in failing)
    if settled:
        best, Zb = max(settled, key=lambda cz: cz[0].radius)
        notes, beyond = [], []
        for r in passing:
            v = cert.certified_violation_at(system, Zb, r.x)
            head = (f"{r.solver} said {r.status} and its point passes the check (worst {r.report.worst_eig:.2g} <= "
                    f"threshold {r.report.threshold:.2g})")
            if v > 0:
                notes.append(f"; {head}, yet the certificate proves that point violates a block by >= {v:.2g}: "
                             f"not a solution")
            else:
                beyond.append(f"; {head} with ||x|| = {np.linalg.norm(r.x):.2g}, beyond the radius, where the "
                              f"certificate proves nothing")
        if beyond:
            return (f"not settled: no solution within radius {best.radius:.2g} (checked certificate, "
                    f"{best.source})" + "".join(beyond) + "".join(notes) + fails), best, Zb
        return (f"infeasible: a checked certificate ({best.source}) shows that every point within radius "
                f"{best.radius:.2g} violates a block by >= {best.violation:.2g}" + "".join(notes) + fails), best, Zb
    if boundary is not None:
        return boundary, None, None
    if good:
        best, Zb = max(good, key=lambda cz: cz[0].radius)
        return (f"not settled: no solution within radius {best.radius:.2g} (certificate {best.source}), beyond it "
                f"not settled" + ("; a solver point passes the check" if passing else "") + fails), best, Zb
    if passing:
        return ("feasible: the point of " + ", ".join(r.solver for r in passing)
                + " passes the check of every block" + fails), None, None
    return "not settled: no solver point passes the check and no certificate passes" + fails, None, None


def as_stated_table(cases, *, solvers=("SDPA", "CLARABEL"), certificate_solver="SDPA", radius_min=RADIUS_MIN,
                    rtol=DEFAULT_RTOL, solver_options=None, corroboration_rules=("one",), share_certificates=True):
    """Step 1 (49) as printed for several cases, settled with two solvers and a checked certificate.

    Parameters
    ----------
    cases : sequence of (str, SectionV, str, float)
        ``(coefficients label, configuration, rules ("one" or "all"), lower bound on W1)``.
    solvers : sequence of str
        Each solves the feasibility problem (49), ``W1 >= floor I``, once (no fallback).
    certificate_solver : str or None
        Solver whose multipliers of the least-violation problem (rule 0 and the floor; a
        certificate for one rule settles all rules) are checked as a second certificate;
        None skips it (used for floors > 0 only: with floor 0, W1 = 0 solves (49)).
    radius_min : float
        Radius a certificate needs to settle infeasibility.
    rtol : float
        Tolerance of the point checks.
    solver_options : dict, optional
        Per-solver options (merged over
        :data:`nlos_repro.lmi.solvers.DEFAULT_SOLVER_OPTIONS`).
    corroboration_rules : sequence of str
        The rules ("one", "all") of the cases on which the solvers after the first run; on the
        other cases their status is ``"not run"``.  Default ("one",): the all-rules system
        contains the one-rule blocks, so the checked certificates of the one-rule block (PBH,
        the solver's multipliers) settle it without a second solver, which there costs most of
        the table's time (CLARABEL on the three 71 x 71 blocks; see the module docstring).
    share_certificates : bool
        True (default): the solver's certificate problem (the floor and rule 0), the same for the
        one- and all-rules cases of one configuration and floor (equal digests of the blocks), is
        solved once and its checked result reused.  False: solved per case (the benchmark's
        reference).

    Returns
    -------
    list of dict
        Per case: the status of each solver (``"status <SOLVER>"``, ``"not run"`` for a solver
        that ``corroboration_rules`` skips), the check of each
        solver's point on (49) as posed, min eig and condition number of W1 and the check of
        (46) with P1 = W1^-1, K = Y P1 (for the first solver that returned a point; ``"point
        from"``), the uncontrollable modes with |z| >= 1, the PBH certificate and the solver's
        certificate with their checks, the certified violation, the outcome in words
        generated from these numbers, and the wall-clock time (``"time s"``; shown, never
        stored).
    """
    if not solvers:
        raise ValueError("solvers: need at least one solver")
    bad = [r for r in corroboration_rules if r not in ("one", "all")]
    if bad:
        raise ValueError(f"corroboration_rules: must hold 'one' and/or 'all', got {bad!r}")
    rows = []
    farkas_runs = {}   # the least-violation problem of (floor, rule 0) is the same for "one" and "all": solved once
    for name, cfg, rules, floor in cases:
        t0 = time.perf_counter()
        A_list, B_list, n = _step1_matrices(cfg, rules)
        Q1 = cfg.q1 * np.eye(n)
        R = cfg.r * np.eye(2)
        system = cert.step1_system(A_list, B_list, Q1, R, w_floor=floor)
        active = solvers if rules in corroboration_rules else solvers[:1]
        runs = [cert.solve_feasibility(system, s, rtol=rtol, solver_options=solver_options) for s in active]
        skipped = [s for s in solvers if s not in active]
        first = next((r for r in runs if r.x is not None), None)
        min_eig = cond = float("nan")
        check46 = "no solver point"
        if first is not None:
            v = system.layout.unpack(first.x[None])
            W1, Y = v["W1"][0], v["Y"][0]
            min_eig, cond = float(np.linalg.eigvalsh(W1)[0]), matrix_conditioning(W1)
            if min_eig > 0 and np.isfinite(cond):
                P1 = np.linalg.inv(W1)
                P1 = symmetrize(P1)
                rep = verify_step1(A_list, B_list, [Y @ P1], P1, Q1, R, [(i, 0) for i in range(len(A_list))],
                                   rtol=rtol)
                check46 = ("passed" if rep.passed else "FAILED") + f", worst lambda_max = {rep.worst_eig:.3g}"
            else:
                check46 = "FAILED, W1 singular: no P1"
        Z, info = cert.step1_pbh_certificate(system, A_list, B_list, Q1, w_floor=floor)
        pbh = None if Z is None else cert.check_certificate(system, Z, source="PBH left eigenvector")
        farkas = None
        if certificate_solver is not None and floor > 0:
            sub = system.subset([0, 1])
            key = (certificate_solver, _system_digest(sub) if share_certificates else len(rows))
            if key not in farkas_runs:
                farkas_runs[key] = cert.farkas_certificate(sub, certificate_solver)
            fr = farkas_runs[key]   # its numpy check was made on a system with the same digest
            farkas = (fr, fr.check)
        boundary = None
        if floor == 0:
            zero = cert.verify_point(system, np.zeros(system.n_vars), rtol=rtol)
            if zero.passed and pbh is not None and pbh.kind == "no margin":
                pts = ("no solver returned a point" if first is None else
                       f"the point of {first.solver} has min eig W1 = {min_eig:.3g} and (46) {check46}")
                boundary = (f"feasible only on the boundary: W1 = 0, Y = 0 satisfies (49) with W1 >= 0 (checked: "
                            f"worst lambda_max {zero.worst_eig:.2g}), which gives no P1; no solution with a margin "
                            f"(PBH certificate: c = 0 up to rounding ({pbh.value:.1g}), ||r|| = {pbh.residual:.1g}), "
                            f"and with any floor eps > 0 the same construction has c = {info['q']:.3g} eps^2 > 0, so "
                            f"no W1 > 0 solves (49); " + pts)
        row = {"coefficients": name, "rules": rules, "W1 floor": floor}
        for r in runs:
            row[f"status {r.solver}"] = _status(r)
        for s_ in skipped:
            row[f"status {s_.upper()}"] = "not run"
        row.update({
            "points on (49) as posed": "; ".join([_point_text(r) for r in runs]
                                                 + [f"{s_.upper()}: not run on the {_RULE_WORDS[rules]} cases "
                                                    "(corroboration on the " + (" and ".join(
                                                        _RULE_WORDS[r_] for r_ in corroboration_rules) or "no")
                                                    + " cases only)" for s_ in skipped]),
            "point from": first.solver if first is not None else "none",
            "min eig W1": min_eig, "cond W1": cond, "(46) check": check46,
            "uncontrollable |z|>=1 (z, dim)": "; ".join(
                f"{m.eigenvalue.real:.4g} (dim {m.deficiency})" for m in uncontrollable_modes(A_list[0], B_list[0])
                if m.modulus >= 1 - 1e-9),
            "PBH certificate": (f"||w^T [A - I, B]|| / ||[A, B]|| = {info['pbh_residual_rel']:.1g}; "
                                + _cert_text(pbh)),
            "solver certificate": ("not run" if farkas is None else
                                   f"{farkas[0].solver} ({farkas[0].status}, least violation t* = "
                                   f"{farkas[0].t if farkas[0].t is not None else float('nan'):.3g}): "
                                   + _cert_text(farkas[1])),
        })
        cands = [(pbh, Z)] + ([] if farkas is None else [(farkas[1], None if farkas[0].Z is None else
                                                           list(farkas[0].Z) + [None] * (len(system.F0) - 2))])
        words, best, _ = _judge(system, runs, cands, radius_min, boundary=boundary)
        row.update({
            "certified violation": float("nan") if best is None else best.violation,
            "certificate radius": float("nan") if best is None else best.radius,
            "outcome": words,
            "time s": time.perf_counter() - t0,
        })
        rows.append(row)
    return rows


def as_stated_summary(rows) -> list[dict]:
    """The rows of :func:`as_stated_table` / :func:`as_stated_step2_table` for display: case, solver
    statuses (short), the check of (46) where present, and the outcome's first clause; the full rows go
    to the results file (:func:`as_stated_payload`)."""
    keep = ("coefficients", "rules", "W1 floor", "(46) check")
    out = []
    for r in rows:
        row = {k: r[k] for k in keep if k in r}
        row.update({k: v for k, v in r.items() if k.startswith("status ")})
        row["outcome"] = str(r.get("outcome", "")).split(":")[0]
        out.append(row)
    return out


def paper_step2_system(cfg: SectionV, design=None, *, smoothing=True):
    """The paper's Step 2 (53)-(55) exactly as the variant's two-step design poses it.

    The inputs come from :func:`nlos_repro.tracking.design.step2_inputs` (Step 1 solved, P1 and K
    fixed: the same function :func:`~nlos_repro.tracking.design.design_tracking` uses), with
    ``step2_method="paper"``, so the problem is the one the design solves.

    Parameters
    ----------
    cfg : SectionV
    design : TrackingDesign, optional
        Its ``step2_method`` is replaced by ``"paper"``.
    smoothing : bool

    Returns
    -------
    dict
        ``system`` (:class:`nlos_repro.lmi.certificates.AffineLMI`), ``ctrl``, ``obs`` (the
        combinations) and ``P1``.
    """
    from . import design as design_mod

    d = design_mod.TrackingDesign() if design is None else design
    d = dataclasses.replace(d, step2_method="paper")
    inp = design_mod.step2_inputs(cfg, d, smoothing=smoothing)
    defaults = inspect.signature(design_step2).parameters
    opts = {"n_obs_gains": inp["n_obs_gains"], **{k: defaults[k].default for k in ("p3_floor", "margin")}}
    system = cert.step2_paper_system(inp["ctrl"], inp["obs"], inp["P1"], inp["Q1"], inp["Q2"], inp["R"], inp["A_r"],
                                     inp["B_r"], **opts)
    return {"system": system, "ctrl": inp["ctrl"], "obs": inp["obs"], "P1": inp["P1"], **opts}


#: SCS options of :func:`as_stated_step2_table`: an iteration cap and no time limit, so that its
#: answer does not depend on the machine's load (with the default 60 s limit its status on the
#: scaled Step 2 varied between runs here: optimal_inaccurate twice, infeasible_inaccurate once).
STEP2_SOLVER_OPTIONS = {"SCS": {"time_limit_secs": 0, "max_iters": 2000}}


def as_stated_step2_table(cases, *, solvers=("SDPA", "SCS"), certificate_solver="SDPA", radius_min=RADIUS_MIN,
                          rtol=DEFAULT_RTOL, solver_options=STEP2_SOLVER_OPTIONS, solver_certificate_always=False,
                          corroboration_cases=None):
    """The paper's Step 2 (53)-(55) for several cases, settled with two solvers and checked certificates.

    Parameters
    ----------
    cases : sequence of (str, SectionV) or (str, SectionV, TrackingDesign)
    solvers : sequence of str
        Each solves the feasibility problem once (no fallback). CLARABEL is not among the
        defaults: on this problem (1621 unknowns, 45 blocks up to 46 x 46) it exceeded 5 GB of
        memory within 20 s and was stopped (measured on the reproduction machine).
    certificate_solver : str or None
        Its multipliers of the least-violation problem on the blocks of one observer gain
        group (the group of the PBH mode; all blocks if that fails) are checked as a certificate.
    solver_certificate_always : bool
        False (default): the solver's certificate is computed only where the structural (PBH)
        certificate does not settle the case by itself (checked with ``c`` above its rounding
        bound and radius >= ``radius_min``); where it does, the column says "not run" and why.
        True: always.
    corroboration_cases : sequence of str, optional
        Labels of the cases on which the solvers after the first run (their status is ``"not
        run"`` on the others); None (default): every case.  Notebook 3 runs SCS on the paper's
        coefficients only (see the module docstring for the times).
    radius_min, rtol : float
    solver_options : dict, optional
        Per-solver options merged over :data:`nlos_repro.lmi.solvers.DEFAULT_SOLVER_OPTIONS`
        (default :data:`STEP2_SOLVER_OPTIONS`: SCS stops after 2000 iterations, 22 CPU s
        here).

    Returns
    -------
    list of dict
        Per case: unknowns and blocks, each solver's status and point check, the PBH mode
        used, both certificates with their checks, the certified violation, the outcome in
        words generated from the numbers, and ``"time s"`` (shown, never stored).
    """
    if not solvers:
        raise ValueError("solvers: need at least one solver")
    rows = []
    for case in cases:
        name, cfg = case[0], case[1]
        design = case[2] if len(case) > 2 else None
        t0 = time.perf_counter()
        prob = paper_step2_system(cfg, design)
        system, ctrl, obs = prob["system"], prob["ctrl"], prob["obs"]
        active = solvers if corroboration_cases is None or name in corroboration_cases else solvers[:1]
        runs = [cert.solve_feasibility(system, s, rtol=rtol, solver_options=solver_options) for s in active]
        Z, info = cert.step2_pbh_certificate(system, ctrl, obs)
        pbh = None if Z is None else cert.check_certificate(system, Z, source="PBH unobservable mode")
        farkas = None
        pbh_settles = (pbh is not None and pbh.kind == "infeasible" and pbh.value > pbh.value_bound
                       and pbh.radius >= radius_min)
        if certificate_solver is not None and (solver_certificate_always or not pbh_settles):
            g = info.get("group", 0) if Z is not None else 0
            keep = [k for k, lab in enumerate(system.labels)
                    if lab == "P3 floor" or lab == f"(54) group {g}" or lab.endswith(f"group {g}")
                    or (lab.startswith("(53)") and obs[int(lab.split()[-1])]["g"] == g)]
            fr = cert.farkas_certificate(system.subset(keep), certificate_solver)
            Zf = None if fr.Z is None else [fr.Z[keep.index(k)] if k in keep else None for k in range(len(system.F0))]
            if fr.check is None or not fr.check.passed:
                fr = cert.farkas_certificate(system, certificate_solver)
                Zf = None if fr.Z is None else list(fr.Z)
            farkas = fr
        mode = ("none with |z| >= 1/sqrt(2)" if Z is None else
                f"z = {info['z']:.6g} of observer combination {info['obs']} (group {info['group']}), "
                f"||[zI - A; C] u|| / ||[A; C]|| = {info['pbh_residual_rel']:.2g}")
        row = {"coefficients": name, "unknowns": system.n_vars, "LMI blocks": len(system.F0)}
        for r in runs:
            row[f"status {r.solver}"] = _status(r)
        skipped = [s_.upper() for s_ in solvers if s_ not in active]
        for s_ in skipped:
            row[f"status {s_}"] = "not run"
        fchk = None if farkas is None else farkas.check
        row.update({
            "points": "; ".join([_point_text(r) for r in runs]
                                + [f"{s_}: not run on this case (corroboration on "
                                   f"{', '.join(corroboration_cases) or 'no case'} only)" for s_ in skipped]),
            "PBH mode": mode,
            "PBH certificate": _cert_text(pbh),
            "solver certificate": (("not run: the PBH certificate settles the case (radius >= "
                                    f"{radius_min:.0e})" if certificate_solver is not None and pbh_settles
                                    else "not run") if farkas is None else
                                   f"{farkas.solver} ({farkas.status}, least violation t* = "
                                   f"{farkas.t if farkas.t is not None else float('nan'):.3g}): " + _cert_text(fchk)),
        })
        words, best, Zb = _judge(system, runs, [(pbh, Z), (fchk, None if farkas is None else Zf)], radius_min)
        printed = "no certificate"
        if best is not None:
            # the same certificate on the blocks as printed: <= 0 without the strictness margins
            flat = dataclasses.replace(system, margins=tuple(0.0 for _ in system.margins))
            chk0 = cert.check_certificate(flat, Zb, radius_min=radius_min, source=best.source)
            printed = ("passed" if chk0.passed else "FAILED") + ": " + _cert_text(chk0)
            words += (f"; the same certificate without the margins (the printed <= 0) "
                      f"{'also passes' if chk0.passed else 'fails'} (c = {chk0.value:.2g}, radius {chk0.radius:.2g})")
        row.update({
            "certified violation": float("nan") if best is None else best.violation,
            "certificate radius": float("nan") if best is None else best.radius,
            "certificate without margins (printed <= 0)": printed,
            "outcome": words,
            "time s": time.perf_counter() - t0,
        })
        rows.append(row)
    return rows


def as_stated_payload(rows):
    """Rows of :func:`as_stated_table` / :func:`as_stated_step2_table` ready for a results file.

    Drops the wall-clock ``"time s"`` (results stay deterministic) and writes non-finite
    floats as the strings ``"nan"``, ``"inf"`` (JSON has no such numbers).

    Parameters
    ----------
    rows : sequence of dict

    Returns
    -------
    list of dict
    """
    def clean(v):
        if isinstance(v, float) and not np.isfinite(v):
            return "nan" if np.isnan(v) else ("inf" if v > 0 else "-inf")
        return v

    return [{k: clean(v) for k, v in row.items() if k != "time s"} for row in rows]
