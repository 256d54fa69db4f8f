"""Benchmark of the Theorem 2 two-step design: naive vs fast formulations, side by side, in one run.

naive        : Step 2 with one observer gain per rule (27) and one LMI per (controller pair, observer
               rule pair (i, j)) -- the literal enumeration of (43);
fast         : gains shared per heading rule and the observer pairs reduced to the distinct
               (heading of i, output matrix of j) blocks (what ``design_tracking`` does);
common gain  : fast, with one controller gain for every rule (exact for Step 1; half the blocks);
sector       : the exact sector construction (3 heading x 6 controller vertices, common gain), whose
               certificate covers the operating range.

Every design is checked on (43) for every combination. By default the naive variant runs only on
the design without smoothing models (3-state observer); ``--full`` also runs it on the 23-state
observer (expect many minutes). The last lines time the vectorized closed-loop simulation, 100 runs
of the main design with and without smoothing models, and the checks of the loop that runs
(:mod:`nlos_repro.tracking.running_loop`: random points and the vertex certificate over cells) for the
sector design. The machine's load average (``os.getloadavg``) is printed before and after: design
times measured under load are not the idle times the targets refer to (main design <= 15 s, sector
<= 30 s on an idle machine).

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_theorem2.py [--full]
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_theorem2.py --notebook   # top costs of notebook 03, full mode
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_theorem2.py --bound      # covering variants: rho* vs running gain
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_theorem2.py --profile    # where the design times go (CPU s)

``--bound`` designs the covering (sector) variants of :func:`nlos_repro.tracking.bound_variants` (P1 free in
Step 2, six heading vertices, both) and prints rho*, the worst-case gain of the loop that runs along each
design's own nominal run, their ratio, the design's CPU seconds (SDPA subprocesses included) and the LMI
blocks; ``--profile`` splits the main and sector design times into this process (Step 1, cvxpy), the SDPA
subprocess and the check of (43). ``--no-smoothing`` runs both on the pose model (seconds).

``--notebook`` times the expensive steps of notebook 03 with its full-mode settings, in its order
(one line per step, with the share of the total; wall and CPU seconds, the CPU including the SDPA
subprocesses), instead of the comparison above.  The as-stated demonstrations of Theorem 2 (Step 1
(49), Step 2 (53)-(55)) are timed twice, as the notebook runs them and as it ran them before (every
solver on every case, the solver's certificate on every case), with the outcomes compared; the
"before" rows are not in the total.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from nlos_repro import tracking as tr
from nlos_repro.config import SectionV
from nlos_repro.fuzzy import build_ts_model
from nlos_repro.lmi.theorem2 import design_step2

def naive_step2(cfg, design, smoothing):
    """Step 2 with per-rule gains and every observer pair (no sharing, no deduplication)."""
    ts = build_ts_model(cfg)
    base = tr.design_tracking(cfg, design, ts=ts, smoothing=smoothing, verify=False)
    obs = base.observer
    J, n = obs.A.shape[0], obs.n_states
    nv = obs.H.shape[1]
    v0 = 5 if obs.smoothing else 0
    Kc = base.K.shape[0]
    ctrl_list = []
    for i in range(J):
        Gam = np.zeros((3, n))
        Gam[:, obs.pose_slice] = tr.coupling_matrix(ts.operating_points[i, 2])
        Sig = np.zeros((2, n))
        if obs.smoothing:
            Sig[:, :2] = np.eye(2)
        for k in range(Kc):
            H1 = np.zeros((3, nv))
            H1[:, v0 : v0 + 3] = tr.disturbance_matrix(ts.operating_points[i, 2], base.rule_points[k, 1])
            for l in range(Kc):
                ctrl_list.append({"A11": base.A_e[k] + base.B_e[k] @ base.K[l],
                                  "A13": base.B_e[k] @ (base.K[l] @ Gam + Sig), "H1": H1, "F1": base.K[l],
                                  "F3": base.K[l] @ Gam, "g": i})
    obs_list = [{"A": obs.A[i], "C": obs.C[j], "H": obs.H, "N": obs.N, "g": i} for i in range(J) for j in range(J)]
    t0 = time.perf_counter()
    s2 = design_step2(ctrl_list, obs_list, base.P1, base.Q1, base.Q2, base.R, base.A_r, base.B_r, method="exact",
                      n_obs_gains=J, solver="SDPA")
    t = time.perf_counter() - t0
    L = np.stack(s2.L)
    ctrl = dataclasses.replace(base, L=L, P2=s2.P2, P3=s2.P3, rho=s2.rho)
    rep = tr.verify_design(ctrl)
    return t + base.step1.solve_time, s2.rho, s2.n_lmis, rep


def fast(cfg, design, smoothing):
    t0 = time.perf_counter()
    c = tr.design_tracking(cfg, design, smoothing=smoothing)
    return time.perf_counter() - t0, c.rho, c.step2.n_lmis, c.verification


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="also run the naive design with the 23-state observer")
    ap.add_argument("--notebook", action="store_true", help="time the expensive steps of notebook 03 (full mode)")
    ap.add_argument("--bound", action="store_true", help="only the table of covering design variants (rho* vs gain)")
    ap.add_argument("--profile", action="store_true", help="only where the main and sector design times go")
    ap.add_argument("--no-smoothing", action="store_true", help="--bound / --profile on the pose model (seconds)")
    args = ap.parse_args()
    if args.notebook:
        profile_notebook03()
        return
    if args.bound or args.profile:
        print("load average (1, 5, 15 min) at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
        if args.profile:
            profile_designs(not args.no_smoothing)
        if args.bound:
            bound_comparison(not args.no_smoothing)
        print("load average at end: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
        return
    print("load average (1, 5, 15 min) at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())
          + f" on {os.cpu_count()} cores")
    cfg = SectionV()
    variants = (("fast", tr.TrackingDesign()), ("fast, common gain", tr.TrackingDesign(common_gain=True)),
                ("sector (common gain)", tr.TrackingDesign(construction="sector")))
    head = ("system", "formulation", "wall s", "x naive", "rho*", "LMI blocks", "(43) ok")
    rows = []
    for smoothing in (False, True):
        label = "with smoothing (23-state observer)" if smoothing else "without smoothing (3-state observer)"
        t_naive = None
        if smoothing and not args.full:
            rows.append((label, "naive", "skipped (--full)", "", "", "", ""))
        else:
            t_naive, rn, nn, vn = naive_step2(cfg, tr.TrackingDesign(), smoothing)
            rows.append((label, "naive", f"{t_naive:.1f}", "1", f"{rn:.6g}", str(nn), vn.passed))
        for name, design in variants:
            tf, rf, nf, vf = fast(cfg, design, smoothing)
            ratio = f"{t_naive / tf:.1f}" if t_naive else ""
            rows.append((label, name, f"{tf:.1f}", ratio, f"{rf:.6g}", str(nf), vf.passed))
    w = [max(len(str(r[k])) for r in [head, *rows]) for k in range(len(head))]
    for r in [head, *rows]:
        print("  ".join(str(x).ljust(w[k]) for k, x in enumerate(r)))
    for smoothing in (False, True):
        c = tr.design_tracking(cfg, tr.TrackingDesign(common_gain=True), smoothing=smoothing)
        t0 = time.perf_counter()
        tr.simulate_closed_loop(cfg, c, 100, np.random.default_rng(0))
        t_sim = time.perf_counter() - t0
        print(f"closed-loop simulation, 100 runs x {cfg.horizon} steps ({'with' if smoothing else 'without'} smoothing "
              f"models): {t_sim:.2f} s")
    sector = tr.design_tracking(cfg, tr.TrackingDesign(construction="sector"))
    t0 = time.perf_counter()
    pts = tr.running_loop_point_check(sector, cfg, sector.rho, np.random.default_rng(0), 1500, d_min=2.0)
    t_pts = time.perf_counter() - t0
    print(f"loop that runs, sector design: (43) at {pts['n_points']} random points in {t_pts:.1f} s "
          f"({pts['n_failed']} fail, worst relative {pts['worst_rel']:.2g})")
    for cell, min_cell in ((12.5, 12.5), (12.5, 6.25)):
        t0 = time.perf_counter()
        cert = tr.running_loop_certificate(sector, cfg, cell=cell, min_cell=min_cell)
        print(f"loop that runs, vertex certificate, cells {cell:g} m split to {min_cell:g} m: {time.perf_counter() - t0:.1f} s, "
              f"{cert.n_blocks} blocks, {cert.passed.sum()} of {cert.cells.shape[0]} cells pass "
              f"({100 * cert.area_share:.0f} % of the room) at rho*")
    print("load average at end: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))


def _cpu():
    """CPU seconds of this process and of its finished children (the SDPA subprocesses)."""
    t = os.times()
    return t.user + t.system, t.children_user + t.children_system


def bound_comparison(smoothing=True):
    """rho* of the covering (sector) design variants against the worst-case gain of the loop that runs."""
    from nlos_repro.tracking import bound

    rows = bound.bound_table(SectionV(), bound.bound_variants(), np.random.default_rng(20215), smoothing=smoothing)
    head = ("variant", "rho*", "gain (running)", "ratio", "design CPU s", "LMI blocks", "covers")
    body = [(r.name, f"{r.rho:.6g}", f"{r.running_gain:.6g}", f"{r.ratio:.3f}", f"{r.design_cpu:.1f}", str(r.n_lmis),
             str(r.covers)) for r in rows]
    w = [max(len(x[k]) for x in [head, *body]) for k in range(len(head))]
    print(f"covering design variants ({'with' if smoothing else 'without'} smoothing models); load "
          f"{os.getloadavg()[0]:.1f}")
    for r in [head, *body]:
        print("  ".join(x.ljust(w[k]) for k, x in enumerate(r)))
    print(f"best covering: {bound.best_covering(rows).name}")


def profile_designs(smoothing=True):
    """Where the design time goes: this process (Step 1, cvxpy compilation, checks) vs the SDPA subprocess,
    and the final check of (43), in CPU seconds (load average stated)."""
    cfg = SectionV()
    for name, design in (("main (fast, common gain)", tr.TrackingDesign(common_gain=True)),
                         ("sector", tr.TrackingDesign(construction="sector")),
                         ("sector, P1 free", tr.TrackingDesign(construction="sector", step2_p1="free"))):
        (s0, c0), w0 = _cpu(), time.perf_counter()
        ctrl = tr.design_tracking(cfg, design, smoothing=smoothing, verify=False)
        (s1, c1), w1 = _cpu(), time.perf_counter()
        tr.verify_design(ctrl)
        (s2, _), w2 = _cpu(), time.perf_counter()
        st = ctrl.step2
        print(f"{name}: rho* {ctrl.rho:.8g}; design {w1 - w0:.1f} s wall (load {os.getloadavg()[0]:.1f}): "
              f"{s1 - s0:.1f} s CPU here (Step 1 {ctrl.step1.solve_time:.1f} s wall, Step 2 blocks {st.build_time:.1f} s "
              f"wall, cvxpy compilation and unpacking inside the solve), {c1 - c0:.1f} s CPU in SDPA "
              f"({st.n_lmis} blocks); check of (43) on every combination {s2 - s1:.1f} s CPU ({w2 - w1:.1f} s wall)",
              flush=True)


def profile_notebook03():
    """Wall-clock time of the expensive steps of notebook 03 in full mode, in its order."""
    from nlos_repro.config import PAPER

    print("load average (1, 5, 15 min) at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    cfg = SectionV()
    design = tr.TrackingDesign(common_gain=True)
    n_mc, seed = 200, 20210
    times, cpus, before = {}, {}, {}

    def cpu_now():   # this process and its finished children (SDPA runs in a subprocess)
        t = os.times()
        return t.user + t.system + t.children_user + t.children_system

    def timed(label, fn, store=times):
        t0, c0 = time.perf_counter(), cpu_now()
        out = fn()
        store[label] = time.perf_counter() - t0
        cpus[label] = cpu_now() - c0
        print(f"{label}: {store[label]:.1f} s wall, {cpus[label]:.1f} s CPU (load {os.getloadavg()[0]:.1f})", flush=True)
        return out

    cases = [(c, k, r, f) for c, k in (("scaled x0.95", cfg), ("paper (sum b = 1)", PAPER)) for r in ("one", "all")
             for f in (0.0, 1e-2)]
    step2_cases = [("scaled x0.95", cfg, design), ("paper (sum b = 1)", PAPER, design)]
    # the as-stated demonstrations as notebook 03 runs them, and as it ran them before (every solver on every
    # case, the solver's certificate always, per case): outcomes must agree; the "before" rows are not in the total
    s1_new = timed("3.2 Step 1 as stated (8 cases; CLARABEL on the one-rule cases; shared certificate)",
                   lambda: tr.as_stated_table(cases))
    s1_old = timed("3.2 Step 1 as stated, before (8 cases, 2 solvers each, certificate per case)",
                   lambda: tr.as_stated_table(cases, corroboration_rules=("one", "all"), share_certificates=False),
                   store=before)
    s2_new = timed("3.3 Step 2 as printed (2 cases; SCS on the paper's coefficients; solver certificate if needed)",
                   lambda: tr.as_stated_step2_table(step2_cases, corroboration_cases=("paper (sum b = 1)",)))
    s2_old = timed("3.3 Step 2 as printed, before (2 cases, 2 solvers, solver certificate always)",
                   lambda: tr.as_stated_step2_table(step2_cases, solver_certificate_always=True), store=before)
    for what, new, old in (("Step 1", s1_new, s1_old), ("Step 2", s2_new, s2_old)):
        same = [a["outcome"].split(":")[0] == b["outcome"].split(":")[0] for a, b in zip(new, old)]
        print(f"{what} as stated: outcome (first clause) unchanged in {sum(same)} of {len(same)} cases")
        for a, b in zip(new, old):   # what the runs left out said before
            gone = {k: b[k] for k in b if (k.startswith("status ") or k == "solver certificate")
                    and str(a.get(k, "")).startswith("not run") and not str(b[k]).startswith("not run")}
            if gone:
                case = ", ".join(str(a[k]) for k in ("coefficients", "rules", "W1 floor") if k in a)
                print(f"  {case}: now not run; before: " + "; ".join(f"{k} = {str(v)[:90]}" for k, v in gone.items()))
    ctrl = timed("3.3 main design", lambda: tr.design_tracking(cfg, design))
    ctrl_ns = timed("3.3 design without smoothing", lambda: tr.design_tracking(cfg, design, smoothing=False))
    timed("3.3 frozen-loop H-inf norms", lambda: tr.frozen_loop_hinf_norms(ctrl))
    plan = tr.reference_plan(cfg, design)
    timed("3.3 operating-range grids", lambda: (tr.operating_range_check(ctrl, turns=[0.0, -0.021], speeds=[0.4, 0.84, 1.4]),
                                                 tr.operating_range_check(ctrl, turns=[0.0, -0.021], speeds=[0.4, 0.84, 1.4],
                                                                          model="fuzzy")))
    sector = timed("3.3 sector design", lambda: tr.design_tracking(cfg, tr.TrackingDesign(construction="sector")))
    timed("3.3 loop that runs (1500 points, 2 x 64 cells)", lambda: (
        tr.running_loop_point_check(sector, cfg, sector.rho, np.random.default_rng(0), 1500, d_min=2.0),
        [tr.running_loop_certificate(sector, cfg, cell=12.5, min_cell=12.5, rho_factor=f) for f in (1.0, 2.0)]))
    timed("3.3 Step 1 freedom (4 directions)", lambda: tr.step1_gain_freedom(design, np.random.default_rng(0)))
    mc = timed("3.4 Monte Carlo (2 x 200 runs + 4 clean)", lambda: (
        tr.simulate_closed_loop(cfg, ctrl, n_mc, np.random.default_rng(seed + 2)),
        tr.simulate_closed_loop(cfg, ctrl_ns, n_mc, np.random.default_rng(seed + 2)),
        tr.simulate_closed_loop(cfg, ctrl, 2, np.random.default_rng(0), noise=False),
        tr.simulate_closed_loop(cfg, ctrl_ns, 2, np.random.default_rng(0), noise=False)))[0]
    cfg_low = SectionV(sigma_v=(0.1, 0.1, cfg.sigma_v[2]))
    mc_low = timed("3.4 Monte Carlo, low sigma_v (200 runs)",
                   lambda: tr.simulate_closed_loop(cfg_low, ctrl, n_mc, np.random.default_rng(seed + 2)))
    timed("3.4 bias information + 6 EKF runs", lambda: (
        tr.bias_information(cfg, ctrl, mc, drive_scale=design.bias_ekf_drive_scale),
        [tr.kalman_bias_estimates(c_, ctrl, m_, drive_scale=s_) for c_, m_ in ((cfg, mc), (cfg_low, mc_low))
         for s_ in (1.0, 3.0, 10.0)]))
    x0 = tr.reference_start_pose(plan)
    nominal = tr.simulate_closed_loop(cfg, ctrl, 1, np.random.default_rng(0), noise=False, with_actuator_bias=False,
                                      with_sensor_bias=False, x0=x0, x0_hat=x0)
    timed("3.5 worst-case gains (main: 2 models x 3 channels + running)", lambda: [
        tr.worst_case_gain(tr.loop_along_run(ctrl, nominal.X[0], plan, model=m), np.random.default_rng(0))
        for m in ("fuzzy", "exact") for _ in range(3)])
    timed("3.5 Monte Carlo from zero initial state (200 runs)",
          lambda: tr.simulate_closed_loop(cfg, ctrl, n_mc, np.random.default_rng(seed + 2), x0=x0, x0_hat=x0))
    timed("3.6 certificates with grid blocks (2 designs)", lambda: (
        ctrl.certificate(grid=dict(headings=np.deg2rad(np.arange(0.0, 360.0, 5.0)), turns=[-0.021], speeds=[0.84])),
        sector.certificate(grid=dict(headings=np.deg2rad(np.arange(0.0, 360.0, 5.0)), turns=[-0.021], speeds=[0.84]))))
    total = sum(times.values())
    print(f"total {total:.1f} s wall, {sum(cpus[k] for k in times):.1f} s CPU")
    for k, v in sorted(times.items(), key=lambda kv: -kv[1]):
        print(f"  {100 * v / total:5.1f} %  {k}: {v:.1f} s wall, {cpus[k]:.1f} s CPU")
    for (k_new, k_old) in zip([k for k in times if "as stated" in k or "as printed" in k], before):
        print(f"  before/after: {k_old}: {before[k_old]:.1f} s wall, {cpus[k_old]:.1f} s CPU -> now "
              f"{times[k_new]:.1f} s wall, {cpus[k_new]:.1f} s CPU (x{cpus[k_old] / max(cpus[k_new], 1e-9):.1f} in CPU)")
    print("load average at end: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
