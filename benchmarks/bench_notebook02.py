"""Where notebook 02 spends its time: the CPU seconds of its main calls, in full (or quick) mode.

Usage::

    python benchmarks/bench_notebook02.py            # full mode (the notebook's full-build sizes)
    python benchmarks/bench_notebook02.py --quick    # the quick-mode sizes of the tests
    python benchmarks/bench_notebook02.py --baseline HEAD   # also the code of a git revision: old vs new table

With ``--baseline REV`` the same calls run first on the packages of revision REV (``git archive``
into a temporary directory, executed in a subprocess), then on the working tree, and a table
gives both CPU times and their ratio per call (one run of this script, the same load for both).

Each call of the notebook's computation (the designs of Theorem 1, the scenario, the filters,
the bounds, the particle-filter sweep, the reading space, the NLOS realisations) is timed with
``time.process_time`` (CPU seconds of this process, so the numbers do not carry the load of
other processes on a shared machine; BLAS is single-threaded) and with the wall clock (which
also counts an SDP solver working outside this process, and the machine's load), in the
notebook's order and with its sizes; the share of each in the CPU total is printed. Nothing
is stored.

Measured on 2026-12-20 (2 cores shared with other jobs, load 4 to 23, so CPU seconds also carry
cache contention; the LMI rows count the SDPA subprocess only since this date):

* full mode, the code before issue 21 (one run, process CPU only): total 379 s; PF sweep 87.5,
  NLOS realisations 86.6, PF/FIR 53.4, reading space 45.8, RBPF 41.1, PF 40.8 s;
* ``--baseline HEAD --quick`` (one run, old then new): total 63.6 -> 51.7 s (1.23x); PF sweep
  6.1 -> 2.8, identification margin 1.9 -> 0.7, NLOS realisations 7.8 -> 5.5, RBPF 3.9 -> 2.8,
  PF/FIR 2.6 -> 2.1, PF 1.2 -> 1.0 s; reading space 14.7 -> 13.6 s;
* full sizes, old and new in one process: the PF on 100 runs x 1000 particles 39.8 -> 34.8 s
  (augmented) and 18.8 -> 18.1 s (pose), bit-identical; new code, full mode: RBPF 26.4 s,
  identification margin 4.9 s, NLOS realisations (20 x 5 runs) 36.9 s.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from nlos_repro import fuzzy, localization, readings, scenario, sweeps
from nlos_repro.config import SectionV
from nlos_repro.lmi import design_theorem1


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--baseline", metavar="REV", help="git revision to compare with (old vs new table)")
    parser.add_argument("--json", metavar="FILE", help=argparse.SUPPRESS)  # used by --baseline's subprocess
    args = parser.parse_args(argv)
    if args.baseline:
        return _compare(args.baseline, args.quick)
    q = args.quick
    n_mc, n_particles = (8, 200) if q else (100, None)
    n_sweep, sweep_particles, sweep_sigmas = (2, (100,), (1.0, 0.1)) if q else (5, (100, 300, 1000), None)
    n_reading, reading_particles = (6, 200) if q else (30, 300)
    n_real, n_per = (3, 4) if q else (20, 5)
    cfg = SectionV()
    times = {}

    def timed(label, func, *a, **kw):
        start, wall = _cpu_seconds(), time.perf_counter()
        out = func(*a, **kw)
        times[label] = _cpu_seconds() - start
        print(f"{label:45s} {times[label]:8.1f} s CPU {time.perf_counter() - wall:8.1f} s wall "
              f"(load {os.getloadavg()[0]:.1f})", flush=True)
        return out

    ts = timed("T-S model", fuzzy.build_ts_model, cfg)
    designs = timed("Theorem 1 designs (with / without smoothing)", localization.design_filters, cfg, ts)
    fs = designs["smoothing"].system
    timed("Theorem 1, relaxed pairs", design_theorem1, fs.A_bar, fs.H_bar, list(fs.C_bar), cfg.filter_Q(), pairs="relaxed")
    timed("Theorem 1, four weights Q", lambda: [localization.design_filters(dataclasses.replace(cfg, filter_q_bias=v), ts,
                                                                           include_pose_only=False)
                                               for v in (0.001, 0.01, 0.1, 1.0)])
    sc = timed("scenario (on-board EKF in the loop)", scenario.simulate_localization, cfg, n_mc, np.random.default_rng(cfg.seed))
    timed("filter (15), both designs", lambda: [localization.run_hinf(cfg, d, ts, sc) for d in designs.values()])
    for name in ("EKF", "UKF", "PF", "PF/FIR"):
        timed(f"{name}, pose and augmented models", localization.run_baselines, cfg, sc, np.random.default_rng(1),
              filters=(name,), n_particles=n_particles)
    for name in ("NLOS-discarding EKF", "told-episodes EKF", "IMM", "RBPF", "gated EKF", "GLR window"):
        timed(name, localization.run_baselines, cfg, sc, np.random.default_rng(1), filters=(name,), kinds=("pose",))
    timed("bounds (four)", localization.bound_rows, cfg, sc)
    from nlos_repro.estimators import glr
    timed("identification margin (GLR, every episode)", glr.identification_margin, localization.baseline_model(cfg, "pose"),
          sc.measurements, sc.inputs, cfg.nlos_episodes)
    timed("energy ratios (19)", lambda: [(localization.energy_ratio_fuzzy_plant(cfg, d, ts, sc),
                                          localization.energy_ratio_nonlinear_plant(cfg, d, ts, sc)) for d in designs.values()])
    timed("PF sweep", sweeps.pf_sweep, cfg, sigmas=sweep_sigmas, particles=sweep_particles, n_runs=n_sweep, seed=cfg.seed + 2)
    timed("reading space", readings.reading_space, cfg, designs, ts, n_reading, np.random.default_rng(cfg.seed + 6),
          n_particles=reading_particles, readings=readings.noise_readings(cfg) + readings.measurement_readings(cfg))
    timed("bias-generator reading", readings.smoothing_bias_row, cfg, designs, ts, n_reading,
          np.random.default_rng(cfg.seed + 9), n_particles=reading_particles)
    timed(f"NLOS realisations ({n_real} x {n_per} runs)", readings.nlos_realisations, cfg, designs, ts, n_real, n_per,
          np.random.default_rng(cfg.seed + 7), n_particles=reading_particles,
          filters=("EKF", "PF", "NLOS-discarding EKF", "told-episodes EKF", "IMM", "gated EKF", "GLR window"))
    total = sum(times.values())
    print(f"{'total':45s} {total:8.1f} s")
    for label, value in sorted(times.items(), key=lambda kv: -kv[1])[:6]:
        print(f"  {label:43s} {100 * value / total:5.1f} %")
    if args.json:
        Path(args.json).write_text(json.dumps(times))
    return times


def _cpu_seconds():
    """CPU seconds of this process and of its finished children (the SDPA solver runs in a subprocess)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _compare(rev, quick):
    """Run the calls on revision ``rev`` (subprocess) and on the working tree; print old, new and the ratio."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(root), "archive", rev, "nlos_repro", "repro_core"],
                                 check=True, capture_output=True).stdout
        tar_path = Path(tmp) / "old.tar"
        tar_path.write_bytes(archive)
        with tarfile.open(tar_path) as tar:
            tar.extractall(Path(tmp) / "old", filter="data")
        out = Path(tmp) / "old.json"
        env = {**os.environ, "PYTHONPATH": str(Path(tmp) / "old")}
        print(f"--- revision {rev}", flush=True)
        subprocess.run([sys.executable, __file__, "--json", str(out), *(["--quick"] if quick else [])],
                       check=True, env=env, cwd=tmp)
        old = json.loads(out.read_text())
    print("--- working tree", flush=True)
    new = main(["--quick"] if quick else [])
    print(f"\n{'call':45s} {'old CPU s':>10s} {'new CPU s':>10s} {'old / new':>10s}")
    for label in new:
        o, n = old.get(label, float("nan")), new[label]
        print(f"{label:45s} {o:10.1f} {n:10.1f} {o / n if n > 0 else float('nan'):10.2f}")
    to, tn = sum(old.values()), sum(new.values())
    print(f"{'total':45s} {to:10.1f} {tn:10.1f} {to / tn:10.2f}")


if __name__ == "__main__":
    main()
