"""Teleoperation study: ANFIS training throughput and closed-loop simulation time.

Usage::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_teleop.py            # everything
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_teleop.py --no-seed  # skip the per-seed timing

Prints

* ANFIS training throughput (epochs/s) of :meth:`teleop_sanfis.anfis.ANFIS.fit` on the
  compensator training data of Monte Carlo seed 0 (one 40 s run: 2 x 3999 samples, 3 inputs),
  for 2 and 3 MFs per input and for uniform (ANFIS) and Simpson 1/3 (SANFIS) error weights;
* the simulation time of one closed-loop test run (40 s simulated, 4000 control periods,
  4 RK4 steps each), uncompensated and with the trained compensator, as wall seconds,
  real-time factor and microseconds per control period; and the cost of one plant
  right-hand side;
* the wall time of one Monte Carlo seed with every method of
  :data:`teleop_sanfis.controller.METHODS` (training run, 5 trainings, 6 test runs): test runs
  only, with the 6 manoeuvre runs, and with the learning curves of ANFIS and SANFIS as well (as
  the notebook runs it).

The best of ``--repeats`` timings is reported (the 2-core machine is shared).

Measured (``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_teleop.py``, defaults, twice) on the
2-core development machine (Intel Xeon, Linux 6.18) while other agents kept the load average at
7 to 8: the process got only part of a core, so the wall times vary by tens of percent between
runs (ranges over the two runs; an idle machine was not available):

* training, 2 MFs (8 rules): 31-32 epochs/s uniform, 29-31 epochs/s Simpson 1/3 (about 1 s per
  30-epoch training); 3 MFs (27 rules): 7-9 and 7 epochs/s;
* test run: 1.26-1.78 s uncompensated (315-446 us per control period), 1.86-2.39 s with the
  compensator; one plant right-hand side 11.5-15.0 us;
* one seed: 18.6-19.9 s with test runs only, 20.8-23.3 s with the manoeuvre runs, 17.5 s with the
  learning curves of ANFIS and SANFIS as well (the load, not the work, sets these differences).
  In CPU seconds (``time.process_time`` in a separate script, seed 1, same load) a seed took
  8.6 s with test runs only and 13.2 s as the notebook runs it.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from teleop_sanfis import controller, dynamics, montecarlo, training
from teleop_sanfis.anfis import ANFIS
from teleop_sanfis.config import TeleopConfig


def best_of(repeats, function):
    best, value = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        best = min(best, time.perf_counter() - start)
    return best, value


def seed_zero_data(cfg):
    root = np.random.default_rng([cfg.seed, 0])
    rng_terrain, rng_command, rng_train_noise, _, _ = root.spawn(5)
    terrain = dynamics.random_terrain(cfg, rng_terrain)
    n_train = int(round(cfg.training_horizon / cfg.control_period))
    run = controller.simulate(cfg, terrain, dynamics.random_command(cfg, rng_command),
                              controller.TeleopController(cfg),
                              controller.draw_noise(cfg, n_train, rng_train_noise),
                              horizon=cfg.training_horizon)
    return terrain, training.training_data(run, cfg)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=30, help="epochs per training timing")
    parser.add_argument("--repeats", type=int, default=3, help="timing runs (best is kept)")
    parser.add_argument("--no-seed", action="store_true", help="skip the per-seed timing")
    args = parser.parse_args()
    cfg = TeleopConfig()
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}, "
          f"cpu_count={os.cpu_count()}")

    terrain, (X, y) = seed_zero_data(cfg)
    print(f"\nANFIS training throughput on the seed-0 compensator data ({X.shape[0]} samples, "
          f"{X.shape[1]} inputs), {args.epochs} epochs:")
    trained = None
    for n_mfs in (2, 3):
        for rule, label in ((None, "ANFIS, uniform weights"), ("simpson13", "SANFIS, Simpson 1/3")):
            def fit():
                return ANFIS(3, n_mfs, epochs=args.epochs, ridge=cfg.ridge, error_rule=rule).fit(
                    X, y, series=training.training_series(X.shape[0]))
            seconds, model = best_of(args.repeats, fit)
            if n_mfs == cfg.n_mfs and rule is None:
                trained = model
            print(f"  {n_mfs} MFs ({model.n_rules} rules, {model.n_parameters} parameters), {label}: "
                  f"{args.epochs / seconds:.0f} epochs/s ({1e3 * seconds / args.epochs:.1f} ms/epoch, "
                  f"{seconds:.2f} s per training)")

    n_test = int(round(cfg.test_horizon / cfg.control_period))
    noise = controller.draw_noise(cfg, n_test, np.random.default_rng(0))
    command = dynamics.WaypointCommand(cfg.test_waypoints)
    print(f"\nclosed-loop test run: {cfg.test_horizon:g} s simulated, {n_test} control periods of "
          f"{1e3 * cfg.control_period:g} ms, {cfg.substeps} RK4 steps each:")
    for label, compensator in (("uncompensated", None),
                               ("with the ANFIS compensator", controller.FuzzyCompensator(trained, cfg.torque_limit))):
        loop = controller.TeleopController(cfg, "simpson13", compensator)
        seconds, _ = best_of(args.repeats, lambda: controller.simulate(cfg, terrain, command, loop, noise))
        print(f"  {label}: {seconds:.2f} s wall, real-time factor {cfg.test_horizon / seconds:.0f}x, "
              f"{1e6 * seconds / n_test:.0f} us per control period")
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    x = plant.initial_state()
    x[6:8] = 5.0
    x[8] = 0.5
    u = dynamics.pack_inputs([0.1, 0.1], [1.0, 1.0])
    calls = 20000
    seconds, _ = best_of(args.repeats, lambda: [plant.rhs(1.0, x, u) for _ in range(calls)])
    print(f"  plant right-hand side: {1e6 * seconds / calls:.1f} us per call")

    if not args.no_seed:
        print()
        methods = tuple(controller.METHODS)
        for label, options in (("test runs only", dict(manoeuvres=False)),
                               ("with manoeuvre runs", dict(manoeuvres=True)),
                               ("with manoeuvre runs and learning curves (as the notebook)",
                                dict(manoeuvres=True, learning=True))):
            seconds, _ = best_of(1, lambda: montecarlo.run_seed(cfg, 0, methods, **options))
            print(f"one Monte Carlo seed ({len(methods)} methods, {cfg.epochs} epochs), {label}: {seconds:.1f} s")


if __name__ == "__main__":
    main()
