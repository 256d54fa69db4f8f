"""Where notebook 06 spends its time: CPU seconds of each sensitivity task (6.1) and each Remark 1 design (6.2).

Usage::

    python benchmarks/bench_notebook06.py            # full mode (the notebook's full-build sizes)
    python benchmarks/bench_notebook06.py --quick    # the quick-mode sizes of the tests

Every task runs serially here (the notebook runs 6.1 on joblib's ``loky`` workers), timed with
``time.process_time`` plus the CPU seconds of finished child processes (the SDPA solver of the
LMI designs runs in a subprocess), and with the wall clock (which also carries the machine's
load; ``os.getloadavg()`` is printed beside it). Nothing is stored.

Measured on 2026-12-20 (full mode, load 15 to 19, before the per-process memos of
:mod:`nlos_repro.sweeps`): 142.9 s CPU, 6.1 54.5 s (17 tasks, 2.4 to 5.4 s each), 6.2 88.5 s, of
which the literal (J^2 pairs) designs with J = 9 take 65.5 s (d = 4 alone 33.1 s).
"""

from __future__ import annotations

import argparse
import os
import time

from nlos_repro import sweeps
from nlos_repro.config import SectionV


def cpu_seconds():
    """CPU seconds of this process and of its finished children."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--part", choices=("all", "6.1", "6.2"), default="all")
    args = parser.parse_args(argv)
    q = args.quick
    n_runs, n_particles = (3, 50) if q else (20, 300)
    rules, orders, naive_rules = ([1, 3], [1, 2], [1, 3]) if q else ([1, 3, 9, 27], [1, 2, 3, 4], [1, 3, 9])
    cfg = SectionV()
    times = {}

    def timed(name, func, **kw):
        start, wall = cpu_seconds(), time.perf_counter()
        out = func(**kw)
        times[name] = cpu_seconds() - start
        print(f"{name:55s} {times[name]:7.1f} s CPU {time.perf_counter() - wall:7.1f} s wall "
              f"(load {os.getloadavg()[0]:.1f})", flush=True)
        return out

    if args.part in ("all", "6.1"):
        for t in sweeps.sensitivity_tasks(cfg):
            timed(f"6.1 {t['choice']}: {t['label']}", sweeps.sensitivity_task,
                  **t, n_runs=n_runs, n_particles=n_particles, seed=cfg.seed + 10)
    if args.part in ("all", "6.2"):
        for share, rs in ((True, rules), (False, naive_rules)):
            for J in rs:
                for d in orders:
                    timed(f"6.2 {'fast' if share else 'literal'} J={J} d={d}", sweeps.complexity_task,
                          n_rules=J, d=d, share_gains=share)
    total = sum(times.values())
    print(f"{'total':55s} {total:7.1f} s CPU")
    for part in ("6.1", "6.2"):
        print(f"  {part}: {sum(v for k, v in times.items() if k.startswith(part)):7.1f} s CPU")


if __name__ == "__main__":
    main()
