"""Benchmark of the Theorem 1 design (23) on the Section V system: fast vs 81-pair vs 729-pair.

Run::

    python benchmarks/bench_theorem1.py               # fast, 81-pair, 729-pair, relaxed (SDPA)
    python benchmarks/bench_theorem1.py --skip-naive  # without the 729-pair problem
    python benchmarks/bench_theorem1.py --all-solvers # adds CLARABEL on the fast and 81-pair problems

System: exactly the one notebook ``02_localization_filter`` designs, built the same way:
``cfg = SectionV()``, ``ts = nlos_repro.fuzzy.build_ts_model(cfg)`` and
``nlos_repro.augmented.filter_system(cfg, ts)`` (what
:func:`nlos_repro.localization.design_filters` passes to
:func:`nlos_repro.lmi.theorem1.design_theorem1`): d = 3, so n = 15 states (12 bias states S,
3 pose states), nv = 6, nz = 4, LMI blocks of size 2n + nv + nz = 40; 27 rules on the
(60) partition x, y in {-50, 10, 50}, theta in {90, 210, 330} deg, local output matrices of
the ``global_lsq`` construction, of which 9 are distinct (the 3 heading rules of an (x, y)
cell share C_i); coefficients 0.95 x (0.4, 0.3, 0.2, 0.1); Q = ``cfg.filter_Q()`` =
diag(0.01 on S, 1 on X).

Formulations (all give the same rho*, proof in the Notes of ``design_theorem1``):

* ``fast``    -- one common gain, one LMI per distinct C_j: 9 LMIs (the default);
* ``81-pair`` -- one gain per distinct C_j, every pair: 9 x 9 = 81 LMIs, the problem a
  practitioner who merges identical rules but keeps one gain per rule would pose;
* ``729-pair``-- one gain per rule, every pair of the 27 rules: the literal (22), which
  repeats every distinct block 9 times;
* ``relaxed`` -- Phi_ii <= 0, Phi_ij + Phi_ji <= 0 over the 9 distinct rules (45 LMIs,
  beyond the paper).

Times are wall seconds of one ``design_theorem1`` call each (cvxpy problem build, cvxpy
compilation + solver in its subprocess, independent verification), and the ratios are taken
within one run of this script. Measured on the reproduction machine, 2 cores shared with other
agents running tests and notebooks at the same time, so the absolute times carry that load
(the load average is printed before and after); two runs on 2026-12-15, SDPA:

    run 1 (load average rising from 0.4 to 5.9 during the run):
        fast 0.82 s, 81-pair 13.1 s, relaxed 4.6 s, 729-pair 310 s;
        81-pair / fast x16.0, 729-pair / fast x380, 729-pair / 81-pair x23.7;
    run 2 (``--all-solvers``, load average 6.2-7.0 throughout):
        fast 2.76 s, 81-pair 43.5 s, relaxed 31.6 s, 729-pair 397 s;
        81-pair / fast x15.7, 729-pair / fast x144, 729-pair / 81-pair x9.1;
        CLARABEL: fast 55.2 s, 81-pair 69.3 s;
    rho* = 42.78155 (fast), 42.78153 (81- and 729-pair): relative differences below 1e-6.

The 81-pair ratio (x16) was the same in both runs; the 729-pair one depends on how the load
changed during the run (run 2, under steady load, is the representative one). The earlier
"x114" headline was the 729-pair problem of a different system (Jacobian output matrices at
(x, y) in {-45, 10, 45}^2) against the fast one; against the 81-pair problem a practitioner
would pose, the fast formulation gains the x16 above.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

from nlos_repro.augmented import filter_system
from nlos_repro.config import SectionV
from nlos_repro.fuzzy import build_ts_model
from nlos_repro.lmi.solvers import available_solvers
from nlos_repro.lmi.theorem1 import design_theorem1
from nlos_repro.lmi.verify import LMIError

#: (label, pairs, share_gains) of the formulations compared.
FORMULATIONS = (("fast", "all", True), ("81-pair", "all", "output"), ("relaxed", "relaxed", True),
                ("729-pair", "all", False))


def section_v_system(cfg=None):
    """(A_bar, H_bar, C_bars, Q) of the Section V design of notebook 02."""
    cfg = SectionV() if cfg is None else cfg
    ts = build_ts_model(cfg)
    fs = filter_system(cfg, ts)
    return fs.A_bar, fs.H_bar, list(fs.C_bar), cfg.filter_Q()


def run_formulation(system, pairs, share, solver):
    """One timed design; returns a dict of the row (or the error)."""
    A, H, Cs, Q = system
    t0 = time.perf_counter()
    try:
        r = design_theorem1(A, H, Cs, Q, pairs=pairs, share_gains=share, solver=solver)
    except LMIError as exc:
        return {"status": type(exc).__name__, "total": time.perf_counter() - t0}
    return {"total": time.perf_counter() - t0, "build": r.build_time, "solve": r.solve_time,
            "gains": r.n_gains, "lmis": r.n_lmis, "status": r.status, "rho": r.rho,
            "worst": r.verification.worst_rel}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skip-naive", action="store_true", help="skip the 729-pair problem (the slow one: 310-397 s measured under load)")
    ap.add_argument("--all-solvers", action="store_true", help="also CLARABEL on the fast and 81-pair problems")
    args = ap.parse_args(argv)

    print(f"load average at start: {os.getloadavg()[0]:.2f} (other processes slow every timing)")
    print(f"installed SDP solvers (fallback order): {available_solvers()}")
    system = section_v_system()
    A, H, Cs, _ = system
    print(f"Section V system (notebook 02): n = {A.shape[0]}, nv = {H.shape[1]}, nz = {Cs[0].shape[0]}, "
          f"J = {len(Cs)} rules, {len({C.tobytes() for C in Cs})} distinct C_j, block size "
          f"{2 * A.shape[0] + H.shape[1] + Cs[0].shape[0]}")
    runs = [(label, pairs, share, "SDPA") for label, pairs, share in FORMULATIONS
            if not (args.skip_naive and label == "729-pair")]
    if args.all_solvers:
        runs += [("fast", "all", True, "CLARABEL"), ("81-pair", "all", "output", "CLARABEL")]
    rows = []
    t_all = time.perf_counter()
    for label, pairs, share, solver in runs:
        row = {"label": label, "pairs": pairs, "solver": solver}
        if solver not in available_solvers():
            row["status"] = "not installed"
        else:
            row.update(run_formulation(system, pairs, share, solver))
            print(f"  done: {label:8s} {solver:9s} {row['total']:7.2f} s  "
                  f"rho* = {row.get('rho', float('nan')):.7g}", flush=True)
        rows.append(row)

    hdr = (f"{'formulation':11s} {'pairs':8s} {'gains':>5s} {'LMIs':>5s} {'solver':9s} {'status':19s} "
           f"{'build':>6s} {'solve':>7s} {'total':>7s} {'rho*':>12s} {'worst rel eig':>13s}")
    print("\n" + hdr + "\n" + "-" * len(hdr))
    for row in rows:
        line = (f"{row['label']:11s} {row['pairs']:8s} {row.get('gains', '-')!s:>5s} {row.get('lmis', '-')!s:>5s} "
                f"{row['solver']:9s} {row['status']:19s}")
        if "rho" in row:
            line += (f" {row['build']:6.2f} {row['solve']:7.2f} {row['total']:7.2f} {row['rho']:12.7f} "
                     f"{row['worst']:13.2e}")
        print(line)
    done = {(r["label"], r["solver"]): r for r in rows if "rho" in r}
    fast = done.get(("fast", "SDPA"))
    if fast is not None:
        print("\nratios (same run, SDPA):")
        for other in ("81-pair", "729-pair", "relaxed"):
            if (other, "SDPA") in done:
                o = done[other, "SDPA"]
                print(f"  {other:8s} / fast: time x{o['total'] / fast['total']:.1f}, rho* {o['rho']:.7g} vs "
                      f"{fast['rho']:.7g} (rel. diff {abs(o['rho'] - fast['rho']) / fast['rho']:.1e})")
        if ("81-pair", "SDPA") in done and ("729-pair", "SDPA") in done:
            print(f"  729-pair / 81-pair: time x{done['729-pair', 'SDPA']['total'] / done['81-pair', 'SDPA']['total']:.1f}")

    print("\nthe paper's coefficients (sum a_i = 1, coefficient_scale = 1), fast formulation:")
    sys1 = section_v_system(dataclasses.replace(SectionV(), coefficient_scale=1.0))
    for kw, what in [({}, "PBH precheck"), ({"precheck": False, "solver": "SDPA"}, "SDPA alone")]:
        if kw.get("solver", "SDPA") not in available_solvers():
            continue
        t0 = time.perf_counter()
        try:
            design_theorem1(*sys1, **kw)
            print(f"  {what}: unexpectedly feasible")
        except LMIError as exc:
            print(f"  {what}: {type(exc).__name__} after {time.perf_counter() - t0:.2f} s: {str(exc)[:200]}...")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    print(f"\ntotal benchmark time {time.perf_counter() - t_all:.1f} s "
          "(wall clock on a shared machine: other processes inflate it)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
