"""Benchmark of the Theorem 1 design (23): naive vs structured formulations, solvers.

Run::

    python benchmarks/bench_theorem1.py              # ~2.2 min on 2 cores
    python benchmarks/bench_theorem1.py --skip-naive # without the 729-LMI run (~40 s)
    python benchmarks/bench_theorem1.py --all-solvers  # adds CLARABEL on 81 and
                                                       # relaxed blocks (+~110 s)

System: the Section V example -- d = 3 (15 states), 27 rules whose output
matrices take 9 distinct values (Jacobians of the TDOA map at (x, y) in
{-45, 10, 45}^2; the 3 heading rules share C), extrapolation coefficients
(0.4, 0.3, 0.2, 0.1) x 0.95 (the unscaled ones make (22) infeasible, which is
also shown), Q = diag(0.01 on the 12 bias states, 1 on the 3 pose states).

Formulations (all give the same rho*, see ``design_theorem1`` Notes):

* ``naive``   -- one gain per rule, all 27 x 27 = 729 pairs (literal (22)).
* ``output``  -- one gain per distinct C_j, 9 x 9 = 81 pairs.
* ``fast``    -- one common gain, 9 LMIs (one per distinct C_j).
* ``relaxed`` -- Phi_ii <= 0, Phi_ij + Phi_ji <= 0 over the 9 distinct rules
  (45 LMIs, 9 gains), beyond the paper.

CLARABEL on the 729-LMI problem is not run: it needed ~7 min and ~9.5 GB here
(README note 8).  Times are wall seconds: build (cvxpy problem construction),
solve (cvxpy compilation + solver) and verify (numpy check of all 729 original
pairs).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from nlos_repro.augmented import jacobian_example
from nlos_repro.lmi.solvers import available_solvers
from nlos_repro.lmi.theorem1 import design_theorem1
from nlos_repro.lmi.verify import LMIError, verify_theorem1

PAPER_A = (0.4, 0.3, 0.2, 0.1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skip-naive", action="store_true", help="skip the 729-LMI run (~105 s)")
    ap.add_argument("--all-solvers", action="store_true",
                    help="also run CLARABEL on the 81-pair and relaxed problems (slow)")
    args = ap.parse_args(argv)

    print(f"installed SDP solvers (fallback order): {available_solvers()}")
    A, H, Cs, Q = _nlos_example(0.95 * np.array(PAPER_A))
    print(f"system: n = {A.shape[0]}, nv = {H.shape[1]}, nz = {Cs[0].shape[0]}, J = {len(Cs)} "
          f"rules, {len({C.tobytes() for C in Cs})} distinct C_j, block size "
          f"{2 * A.shape[0] + H.shape[1] + Cs[0].shape[0]}")

    runs = [("fast", "all", True, "SDPA"), ("fast", "all", True, "CLARABEL"),
            ("output", "all", "output", "SDPA"), ("relaxed", "relaxed", True, "SDPA")]
    if args.all_solvers:
        runs += [("output", "all", "output", "CLARABEL"), ("relaxed", "relaxed", True, "CLARABEL")]
    if not args.skip_naive:
        runs.append(("naive", "all", False, "SDPA"))
    rows = []
    t_all = time.perf_counter()
    for label, pairs, share, solver in runs:
        row = {"label": label, "pairs": pairs, "solver": solver, "gains": "-", "lmis": "-"}
        rows.append(row)
        if solver not in available_solvers():
            row["status"] = "not installed"
            continue
        t0 = time.perf_counter()
        try:
            r = design_theorem1(A, H, Cs, Q, pairs=pairs, share_gains=share, solver=solver)
        except LMIError as exc:
            row["status"] = type(exc).__name__
            row["total"] = time.perf_counter() - t0
            continue
        row["total"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        verify_theorem1(A, H, Cs, Q, r.P, r.L, r.rho, pairs)
        row.update(verify=time.perf_counter() - t1, gains=r.n_gains, lmis=r.n_lmis,
                   status=r.status, build=r.build_time, solve=r.solve_time, rho=r.rho,
                   worst=r.verification.worst_rel)
        print(f"  done: {label:8s} {solver:9s} {row['total']:7.2f} s  rho* = {r.rho:.7g}", flush=True)

    print()
    hdr = (f"{'formulation':11s} {'pairs':8s} {'gains':>5s} {'LMIs':>5s} {'solver':9s} "
           f"{'status':19s} {'build':>6s} {'solve':>7s} {'verify':>6s} {'total':>7s} "
           f"{'rho*':>12s} {'worst rel eig':>13s}")
    print(hdr)
    print("-" * len(hdr))
    for row in rows:
        line = (f"{row['label']:11s} {row['pairs']:8s} {row['gains']!s:>5s} {row['lmis']!s:>5s} "
                f"{row['solver']:9s} {row['status']:19s}")
        if "rho" in row:
            line += (f" {row['build']:6.2f} {row['solve']:7.2f} {row['verify']:6.2f} "
                     f"{row['total']:7.2f} {row['rho']:12.7f} {row['worst']:13.2e}")
        print(line)
    done = {(r["label"], r["solver"]): r for r in rows if "rho" in r}
    if ("naive", "SDPA") in done and ("fast", "SDPA") in done:
        n, f = done["naive", "SDPA"], done["fast", "SDPA"]
        print(f"\nnaive / fast (SDPA): time x{n['total'] / f['total']:.0f}, rho* {n['rho']:.7g} vs "
              f"{f['rho']:.7g} (rel. diff {abs(n['rho'] - f['rho']) / f['rho']:.1e})")
    else:
        print("\n(naive 729-pair run skipped)")

    print("\nother cases (fast formulation):")
    A1, H1, Cs1, Q1 = _nlos_example(np.array(PAPER_A))
    for kw, what in [({}, "PBH precheck"), ({"precheck": False, "solver": "SDPA"}, "SDPA alone")]:
        if kw.get("solver", "SDPA") not in available_solvers():
            continue
        t0 = time.perf_counter()
        try:
            design_theorem1(A1, H1, Cs1, Q1, **kw)
            print(f"  sum(a) = 1, {what}: unexpectedly feasible")
        except LMIError as exc:
            print(f"  sum(a) = 1, {what}: {type(exc).__name__} after "
                  f"{time.perf_counter() - t0:.2f} s: {str(exc)[:230]}...")
    t0 = time.perf_counter()
    rI = design_theorem1(A, H, Cs, np.eye(A.shape[0]))
    print(f"  Q = I (x 0.95): rho* = {rI.rho:.7g} (lower bound {rI.rho_lower_bound:g}), "
          f"{rI.solver}, {time.perf_counter() - t0:.2f} s")
    print(f"\ntotal benchmark time {time.perf_counter() - t_all:.1f} s")
    return 0


def _nlos_example(coeffs, points=None, copies=3):
    """Augmented system (11) of the TDOA example (see :func:`nlos_repro.augmented.jacobian_example`)."""
    return jacobian_example(np.asarray(coeffs, float), points, copies)


if __name__ == "__main__":
    sys.exit(main())
