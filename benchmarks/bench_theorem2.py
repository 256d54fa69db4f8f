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
of the main design with and without smoothing models.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_theorem2.py [--full]
"""

from __future__ import annotations

import argparse
import dataclasses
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
    args = ap.parse_args()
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


if __name__ == "__main__":
    main()
