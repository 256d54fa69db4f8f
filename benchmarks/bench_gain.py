"""Worst-case gain of a loop along a run: the Lanczos method against the power iteration, in one run.

:func:`nlos_repro.tracking.worst_case_gain` finds the largest eigenvalue of T* T (T the
finite-horizon input-output operator of the closed loop (41) along a run). The practitioner's
baseline is the power iteration; the default is ARPACK's Lanczos method. For the loops that
notebook 03 measures (the main design's T-S and exact loops, and the loop that runs of the sector
design, pose-only observer), this prints for both methods the squared gain, whether it
converged, the products with T* T and the CPU seconds, and the ratios. The power iteration gets
the notebook's budget (2000 products, relative change 1e-10).

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_gain.py

Measured on 2026-12-20 (2 cores, load 1.4 to 1.6): the power iteration took 743 to 794 products
and 3.4 to 3.7 CPU s per loop, the Lanczos method 81 to 91 products and 0.38 to 0.43 CPU s (x8.5
to x9.5 in CPU); the gains agree to 5.5e-9 relative, the Lanczos one higher (both are lower bounds).
"""

from __future__ import annotations

import os
import time

import numpy as np

from nlos_repro import tracking as tr
from nlos_repro.config import SectionV


def main():
    print("load average (1, 5, 15 min) at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    cfg = SectionV()
    design = tr.TrackingDesign(common_gain=True)
    ctrl = tr.design_tracking(cfg, design, smoothing=False)
    plan = tr.reference_plan(cfg, design)
    x0 = tr.reference_start_pose(plan)
    nominal = tr.simulate_closed_loop(cfg, ctrl, 1, np.random.default_rng(0), noise=False, with_actuator_bias=False,
                                      with_sensor_bias=False, x0=x0, x0_hat=x0)
    sector = tr.design_tracking(cfg, tr.TrackingDesign(construction="sector"), smoothing=False)
    _, running = tr.nominal_running_loop(sector, cfg)
    loops = {"main design, T-S loop": tr.loop_along_run(ctrl, nominal.X[0], plan, model="fuzzy"),
             "main design, exact linearization": tr.loop_along_run(ctrl, nominal.X[0], plan, model="exact"),
             "sector design, loop that runs": running}
    print(f"{'loop':36s} {'method':8s} {'gain^2':>16s} {'conv':>5s} {'products':>9s} {'CPU s':>7s}")
    for name, loop in loops.items():
        out = {}
        for method, kwargs in (("power", {"max_iterations": 2000}), ("lanczos", {})):
            t0 = time.process_time()
            g = tr.worst_case_gain(loop, np.random.default_rng(5), method=method, **kwargs)
            out[method] = (g, time.process_time() - t0)
            print(f"{name:36s} {method:8s} {g.gain_sq:16.10g} {str(g.converged):>5s} {g.iterations:9d} "
                  f"{out[method][1]:7.2f}")
        (gp, tp), (gl, tl) = out["power"], out["lanczos"]
        print(f"{'':36s} ratio power / Lanczos: CPU x{tp / max(tl, 1e-9):.1f}, products x{gp.iterations / gl.iterations:.1f}; "
              f"gain (Lanczos - power) / power = {(gl.gain_sq - gp.gain_sq) / gp.gain_sq:.2e}")
    print("load average at end: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
