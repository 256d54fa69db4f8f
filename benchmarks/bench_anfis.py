"""ANFIS training throughput and Jang (1993) benchmark errors.

Usage::

    python benchmarks/bench_anfis.py              # throughput + Jang benchmark table
    python benchmarks/bench_anfis.py --skip-jang  # throughput only

Throughput: epochs per second of :meth:`teleop_sanfis.anfis.ANFIS.fit` with 4 inputs,
2 MFs each (16 rules, 104 parameters) on the 500 Mackey-Glass training pairs; one epoch
is one least-squares pass plus one premise gradient step. The best of ``--repeats``
runs is reported.

Measured (``python benchmarks/bench_anfis.py --skip-jang``, 300 epochs, best of 3) on the
2-core development machine (Intel Xeon, Linux 6.18, ``OPENBLAS_NUM_THREADS=1``) while other
agents kept the load average at about 7.5: 240 epochs/s (4.2 ms/epoch) training only,
229 epochs/s (4.4 ms/epoch) with the validation pass (user CPU 4.5 s of 11.8 s wall: the
process got well under a core, so the rate depends on the load; an idle machine and other BLAS
thread counts were not measured).

The Jang column quotes the values usually cited from Jang (1993) (Mackey-Glass: RMSE
0.0016 training / 0.0015 checking after 500 epochs, NDEI 0.007; Example 2: APE 0.043 %
training / 1.066 % checking). They could not be checked against the paper's text here,
so they are marked as recalled values.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from teleop_sanfis.anfis import ANFIS
from teleop_sanfis.validation import jang_benchmarks as jang_benchmarks_runs
from teleop_sanfis.validation import mackey_glass_benchmark_data


def measure_throughput(epochs, repeats, with_validation):
    X_train, y_train, X_check, y_check = mackey_glass_benchmark_data()
    validation = (X_check, y_check) if with_validation else None
    best = np.inf
    for _ in range(repeats):
        model = ANFIS(n_inputs=4, n_mfs=2, epochs=epochs)
        start = time.perf_counter()
        model.fit(X_train, y_train, validation=validation)
        best = min(best, time.perf_counter() - start)
    return epochs / best, model


def jang_benchmarks():
    """Rows (benchmark, metric, ours, Jang) from :func:`teleop_sanfis.validation.jang_benchmarks`."""
    runs = jang_benchmarks_runs()
    mg = runs[0]
    rows = [(mg.name + ", 500 epochs", "RMSE trn / chk",
             f"{mg.metrics['rmse_train']:.5f} / {mg.metrics['rmse_check']:.5f}", "0.0016 / 0.0015"),
            ("", "NDEI chk", f"{mg.metrics['ndei_check']:.4f}", "0.007"),
            ("", "RMSE trn / chk at 10, 100 epochs",
             f"{mg.train_rmse[9]:.5f} / {mg.validation_rmse[9]:.5f}, {mg.train_rmse[99]:.5f} / {mg.validation_rmse[99]:.5f}", "")]
    for r in runs[1:3]:
        rows.append((r.name, "RMSE at 100 / 250 / 500 epochs",
                     " / ".join(f"{r.train_rmse[e - 1]:.4f}" for e in (100, 250, 500)), "curve only"))
    three = runs[3]
    rows.append((three.name + f", {three.epochs} epochs", "APE trn / chk [%]",
                 f"{three.metrics['ape_train_percent']:.3f} / {three.metrics['ape_check_percent']:.3f}", "0.043 / 1.066"))
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=300, help="epochs per timing run")
    parser.add_argument("--repeats", type=int, default=3, help="timing runs (best is kept)")
    parser.add_argument("--skip-jang", action="store_true", help="only measure throughput")
    args = parser.parse_args()

    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}, "
          f"cpu_count={os.cpu_count()}")
    for with_validation in (False, True):
        rate, model = measure_throughput(args.epochs, args.repeats, with_validation)
        label = "with validation pass" if with_validation else "training only"
        print(f"ANFIS throughput, 4 inputs x 2 MFs ({model.n_rules} rules, "
              f"{model.n_parameters} parameters), 500 samples, {label}: "
              f"{rate:.0f} epochs/s ({1e3 / rate:.2f} ms/epoch)")
    if args.skip_jang:
        return
    print()
    rows = jang_benchmarks()
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    header = ("benchmark", "metric", "this package", "Jang 1993 (recalled)")
    widths = [max(w, len(h)) for w, h in zip(widths, header)]
    for row in (header,) + tuple(rows):
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths)))


if __name__ == "__main__":
    main()
