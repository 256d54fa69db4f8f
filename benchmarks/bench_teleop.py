"""Teleoperation study: ANFIS training throughput, closed-loop simulation time, one seed's profile.

Usage::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_teleop.py              # everything
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_teleop.py --no-seed    # skip the per-seed timing
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_teleop.py --seed-only --profile 15

Prints (with the 1-minute load average beside each timing: the 2-core machine is shared, so
CPU seconds of this process, ``time.process_time``, are the comparable measure)

* ANFIS training throughput (epochs/s) of :meth:`teleop_sanfis.anfis.ANFIS.fit` on the
  compensator training data of Monte Carlo seed 0 (one 40 s run: 2 x 3999 samples, 3 inputs),
  for 2 and 3 MFs per input and for uniform (ANFIS) and Simpson 1/3 (SANFIS) error weights
  (best wall time of ``--repeats``);
* the simulation time of one closed-loop test run (40 s simulated, 4000 control periods,
  4 RK4 steps each), uncompensated and with the trained compensator (the configured slave-side
  inputs): best wall seconds, mean CPU seconds and CPU microseconds per control period; and the
  cost of one plant right-hand side;
* CPU and wall time of Monte Carlo seed 1 with every method of
  :data:`teleop_sanfis.controller.METHODS` (9 methods: one training run, 6 trainings, 9 test
  runs): test runs only, with the 9 manoeuvre runs, and with the learning curves of ANFIS and
  SANFIS as well (6 more trainings; as notebook 04 runs it; ``--seed-only``: this one alone);
* ``--profile TOP``: cProfile of that seed as the notebook runs it, the TOP functions by own time;
* ``--notebook-parts``: CPU time of the serial studies of notebook 04 besides the Monte Carlo;
* ``--notebook``: CPU seconds (``time.process_time``) of every expensive call of notebook 04 in
  full mode, as the notebook makes it but on one process (``n_jobs=1``, so that the CPU time of
  this process is all of it), the compiled kernel's first call (compilation, or loading it from
  numba's cache), and a SHA-256 digest of every result (so that two versions of the package can
  be compared: ``PYTHONPATH=/copy/of/old python benchmarks/bench_teleop.py --notebook``).
  ``--seeds``/``--sensitivity-seeds`` scale it down.

Measured on the 2-core development machine (Intel Xeon with AVX-512, Linux 6.18), before and
after the float closed loop of :func:`teleop_sanfis.controller.simulate` (issue 21; "before" is
this script run with ``PYTHONPATH`` on a copy of the package taken just before the change, in
the same minutes, load average 1.5-1.9):

* test run, uncompensated: 0.69 s wall, 0.83 s CPU (208 us per control period) before;
  0.39 s wall, 0.45 s CPU (111 us) after. With the compensator: 0.99 s wall, 1.03 s CPU
  (257 us) before; 0.56 s wall, 0.55 s CPU (137 us) after. One plant right-hand side
  (``TeleopPlant.rhs``, array in and out): 6.6 us before, 4.9 us after;
* one seed as the notebook runs it: 17.5 s CPU before, 12.9 s CPU after (at load 3.8-4.8:
  19.6 s and 12.3 s). Of this, the 19 closed-loop runs took 14.95 s CPU before and 8.56 s after
  (a wrapper around ``simulate`` in a separate script); the 12 trainings 3.9 and 4.3 s (the same
  code: the difference is noise);
* training (unchanged): 2 MFs 63-68 epochs/s (about 0.45 s per 30-epoch training), 3 MFs 23 epochs/s;
* the profile before (load 8-9, 205 s under the profiler) was led by the plant's right-hand side
  (35.0 s own time in 1,016,600 calls), ``Terrain.soil`` (20.3 s with its generator), the ANFIS
  forward pass in the loop (12.0 s in 37,816 calls), ``WaypointCommand.evaluate`` (11.2 s in
  1,076,400 calls), ``Terrain.loose_fraction`` (8.8 s) and ``TeleopController.control`` (5.8 s);
  after (load 3.2, 23.7 s under the profiler): the right-hand side closure (6.6 s in 1,016,600
  calls), the RK4 stages (2.1 s, and 2.8 s in their list comprehensions), ``evaluate`` (1.5 s in
  777,400 calls), the lean fuzzy evaluation (0.9 s in 37,200 calls), then the training's
  least squares (0.9 s) and premise gradient (0.7 s).

* notebook 04 (nbclient, CPU of the kernel and its workers as ``getrusage`` counts them): full
  mode 703 s wall, 492 s CPU before (load 3-6, other helpers' notebooks running) and 322 s
  wall, 291 s CPU after (load 4-5); quick mode (``pytest notebooks/04_teleop_sanfis.ipynb``)
  54 s wall, 79 s user CPU before and 33-41 s wall, 45-57 s user CPU after (load 1-2);
* ``--notebook-parts`` after (load 1.1-1.3): the serial studies besides the two Monte Carlos
  take 1.4 s (passivity vs. period), 5.4 s (accumulator rules), 0.8 s (channel) and 8.7 s CPU
  (the Radau replay of 10 s, a reference integrator by design); the rest of the full notebook is
  the main Monte Carlo (10 seeds x about 13 s CPU) and the sensitivity study's small Monte
  Carlos, both on 2 processes.

Every run is bit-identical before and after (all statistics, runs, learning curves, settling
times and R^2 of seed 1 compared exactly; ``tests/teleop_sanfis/test_fast_loop.py`` compares
the loop against the reference loop).

The compiled closed loop (issue 21, :mod:`teleop_sanfis.kernel`, numba 0.68.1): ``--notebook``,
CPU seconds of this process per call, before (``PYTHONPATH`` on a copy of the package at the
commit before) and after, both run in the same minutes at load 17-23 (six other helpers' jobs on
the 2 cores; the wall times, 5-10x the CPU, mean nothing here):

===============================================  ==========  =========  =======
notebook 04 call (full mode, one process)          before (s)  after (s)  ratio
===============================================  ==========  =========  =======
``monte_carlo`` (10 seeds x 9 methods)                  164.7       55.1     3.0
``compensators.input_selection``                          1.2        1.1     1.1
``studies.passivity_vs_period``                           1.4        0.1      14
``channel.channel_study`` (no closed loop)                0.8        1.2     0.7
``sensitivity.sensitivity_rows`` (3 seeds)              129.7       36.5     3.6
``studies.accumulator_rule_study``                        5.8        0.3      19
``studies.integration_check`` (Radau, by design)         14.2       14.1     1.0
first call of the kernels (numba's cache loaded)            -        0.3
total                                                   317.8      108.7     2.9
===============================================  ==========  =========  =======

Every result digest printed by ``--notebook`` is the same before and after (Monte Carlo seeds,
the runs of seed 0, input selection, passivity vs period, channel study, sensitivity rows,
accumulator rules, integration check): the numbers are unchanged, bit for bit. Of a seed as the
notebook runs it (load 17.7), 6.3 s CPU after against 17.8 s before: 5.0 s are the 12 ANFIS
trainings (unchanged; now most of the cost), 0.66 s the 12 runs with a fuzzy compensator and
0.44 s the 7 others. A closed-loop period costs about 6 us compiled (the fuzzy network's power
and rule outputs are numpy calls from inside the loop, about 5 us of it), against 111-137 us in
Python. Compiling the kernels in a fresh clone (empty cache, ``NUMBA_CACHE_DIR`` on an empty
directory) took 10.6 s CPU at load 18, loading them from the cache 0.56 s, importing numba 0.3 s;
installing numba and llvmlite with pip 3.8 s CPU (12.8 s wall). After this table the Radau
replay's right-hand side became compiled as well (``kernel.rhs``): ``integration_check`` of 2 s,
4.7 s CPU before, 3.4 s after (load 20), the same differences bit for bit.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time

import numpy as np

from teleop_sanfis import controller, dynamics, montecarlo, training
from teleop_sanfis.anfis import ANFIS
from teleop_sanfis.config import TeleopConfig


def best_of(repeats, function):
    """Best wall time (s) of ``repeats`` calls, and the last value."""
    best, value = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        best = min(best, time.perf_counter() - start)
    return best, value


def cpu_and_wall(function):
    """``(cpu seconds of this process, wall seconds, value)`` of one call."""
    cpu, wall = time.process_time(), time.perf_counter()
    value = function()
    return time.process_time() - cpu, time.perf_counter() - wall, value


def load():
    """The 1-minute load average (the machine is shared)."""
    return f"load {os.getloadavg()[0]:.1f}"


def profile_seed(cfg, seed, top):
    """cProfile of one seed as notebook 04 runs it: the top functions by own time."""
    profiler = cProfile.Profile()
    cpu, wall, _ = cpu_and_wall(lambda: profiler.runcall(
        montecarlo.run_seed, cfg, seed, tuple(controller.METHODS), manoeuvres=True, learning=True))
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(top)
    lines = [line for line in text.getvalue().splitlines() if line.strip()]
    start = next(k for k, line in enumerate(lines) if line.lstrip().startswith("ncalls"))
    print(f"\ncProfile of seed {seed} as the notebook runs it ({cpu:.1f} s CPU, {wall:.1f} s wall under the "
          f"profiler, {load()}); top {top} by own time:")
    for line in lines[start:]:
        print("  " + line.replace(os.getcwd() + os.sep, ""))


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
    parser.add_argument("--seed-only", action="store_true",
                        help="only the seed as the notebook runs it (and --profile)")
    parser.add_argument("--notebook-parts", action="store_true",
                        help="only the CPU time of notebook 04's serial studies besides the Monte Carlo")
    parser.add_argument("--notebook", action="store_true",
                        help="CPU seconds of notebook 04's expensive calls in full mode, and digests of their results")
    parser.add_argument("--seeds", type=int, default=10, help="--notebook: Monte Carlo seeds (notebook: 10)")
    parser.add_argument("--sensitivity-seeds", type=int, default=3,
                        help="--notebook: seeds per simulated alternative (notebook: 3)")
    parser.add_argument("--profile", type=int, default=0, metavar="TOP",
                        help="also cProfile one seed as the notebook runs it and print the TOP functions")
    args = parser.parse_args()
    cfg = TeleopConfig()
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}, "
          f"cpu_count={os.cpu_count()}, {load()}")
    if args.seed_only:
        return seed_timings(cfg, args)
    if args.notebook_parts:
        return notebook_parts(cfg)
    if args.notebook:
        return notebook_calls(args)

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
                               ("with the ANFIS compensator",
                                controller.FuzzyCompensator(trained, cfg.torque_limit, cfg.compensator_inputs))):
        loop = controller.TeleopController(cfg, "simpson13", compensator)
        cpu = time.process_time()
        seconds, _ = best_of(args.repeats, lambda: controller.simulate(cfg, terrain, command, loop, noise))
        cpu = (time.process_time() - cpu) / args.repeats
        print(f"  {label}: {seconds:.2f} s wall (best of {args.repeats}), {cpu:.2f} s CPU (mean), "
              f"{1e6 * cpu / n_test:.0f} us CPU per control period ({load()})")
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    x = plant.initial_state()
    x[6:8] = 5.0
    x[8] = 0.5
    u = dynamics.pack_inputs([0.1, 0.1], [1.0, 1.0])
    calls = 20000
    seconds, _ = best_of(args.repeats, lambda: [plant.rhs(1.0, x, u) for _ in range(calls)])
    print(f"  plant right-hand side: {1e6 * seconds / calls:.1f} us per call")

    if not args.no_seed:
        seed_timings(cfg, args)


def seed_timings(cfg, args):
    """CPU and wall time of one Monte Carlo seed with every method, three ways; optional profile."""
    print()
    methods = tuple(controller.METHODS)
    variants = (("test runs only", dict(manoeuvres=False)),
                ("with manoeuvre runs", dict(manoeuvres=True)),
                ("with manoeuvre runs and learning curves (as the notebook)", dict(manoeuvres=True, learning=True)))
    for label, options in variants[-1:] if args.seed_only else variants:
        cpu, wall, _ = cpu_and_wall(lambda: montecarlo.run_seed(cfg, 1, methods, **options))
        print(f"one Monte Carlo seed ({len(methods)} methods, {cfg.epochs} epochs), {label}: "
              f"{cpu:.1f} s CPU, {wall:.1f} s wall ({load()})")
    if args.profile:
        profile_seed(cfg, 1, args.profile)


def notebook_parts(cfg):
    """CPU and wall time of the serial studies of notebook 04 (full mode) besides the Monte Carlo."""
    from teleop_sanfis import channel, studies

    seed = montecarlo.run_seed(cfg, 0, ("baseline",), keep_runs=True, manoeuvres=False)
    for label, function in (
            ("passivity_vs_period, 4 periods", lambda: studies.passivity_vs_period(cfg, (0.02, 0.01, 0.005, 0.0025))),
            ("accumulator_rule_study, 4 rules", lambda: studies.accumulator_rule_study(cfg)),
            ("channel_study", lambda: channel.channel_study(cfg, channel.study_rng(cfg))),
            ("integration_check, 10 s replayed with Radau",
             lambda: studies.integration_check(cfg, seed.runs["baseline"], seed.terrain, horizon=10.0))):
        cpu, wall, _ = cpu_and_wall(function)
        print(f"  {label}: {cpu:.1f} s CPU, {wall:.1f} s wall ({load()})")


def _digest(value):
    """SHA-256 (first 16 hex digits) of a result, through its JSON (floats as repr: bit for bit)."""
    import hashlib
    import json

    def plain(v):
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, np.ndarray):
            return [plain(x) for x in v.tolist()]
        if isinstance(v, (float, np.floating)):
            return repr(float(v))
        if isinstance(v, (int, np.integer, bool, str)) or v is None:
            return v
        if hasattr(v, "__dict__"):
            return plain(vars(v))
        return repr(v)

    return hashlib.sha256(json.dumps(plain(value), sort_keys=True).encode()).hexdigest()[:16]


def _seed_results(mc):
    """Everything of every seed except the wall-clock timings."""
    out = []
    for s in mc.seeds:
        training = {m: {k: v for k, v in d.items() if "wall" not in k} for m, d in s.training.items()}
        out.append([s.statistics, s.convergence, training, s.passivity, s.manoeuvre_error, s.settling, s.learning,
                    s.target_quality, s.held_out_r2, s.coverage])
    return out


def notebook_calls(args):
    """Notebook 04's expensive calls in full mode on one process: CPU seconds and result digests."""
    import teleop_sanfis
    from teleop_sanfis import channel, compensators, sensitivity, studies

    methods = ("baseline", "observer", "perfect", "ANFIS", "SANFIS", "layer1_printed", "layer1_slave", "trapezoid",
               "simpson38")
    epochs = 30
    cfg = TeleopConfig(epochs=epochs)
    where = "this checkout" if os.path.samefile(os.path.dirname(teleop_sanfis.__file__),
                                                os.path.join(os.path.dirname(__file__), "..", "teleop_sanfis")) \
        else "another copy (PYTHONPATH)"
    print(f"teleop_sanfis from {where}; notebook 04 in full mode, {args.seeds} seeds, "
          f"{args.sensitivity_seeds} sensitivity seeds, on one process")
    rows = []

    def timed(label, function):
        cpu, wall, value = cpu_and_wall(function)
        rows.append((label, cpu, wall, os.getloadavg()[0]))
        print(f"  {label}: {cpu:.1f} s CPU, {wall:.1f} s wall ({load()})", flush=True)
        return value

    if hasattr(dynamics.TeleopPlant, "advance_python"):       # a package with the compiled kernel
        def first_call():
            plant = dynamics.TeleopPlant(cfg, dynamics.nominal_terrain(cfg), dynamics.WaypointCommand(cfg.test_waypoints))
            plant.step(0.0, plant.initial_state(), np.zeros(dynamics.N_INPUTS))
            plant.signals_along(np.zeros(1), plant.initial_state()[None], np.zeros((1, dynamics.N_INPUTS)))
        timed("compiled kernel: first call (compile, or load numba's cache)", first_call)
    mc = timed("monte_carlo (main Monte Carlo, 9 methods, manoeuvres, learning curves)",
               lambda: montecarlo.monte_carlo(cfg, args.seeds, methods, epochs=epochs, manoeuvres=True,
                                              learning=True, n_jobs=1))
    seed0 = mc.seeds[0]
    selection = timed("compensators.input_selection (seed 0)",
                      lambda: compensators.input_selection(seed0, cfg, k=len(cfg.compensator_inputs)))
    periods = timed("studies.passivity_vs_period (4 periods)",
                    lambda: studies.passivity_vs_period(cfg, (0.02, 0.01, 0.005, 0.0025)))
    chan = timed("channel.channel_study", lambda: channel.study_rows(channel.channel_study(cfg, channel.study_rng(cfg)), cfg))
    sens = timed("sensitivity.sensitivity_rows (section 4.8b)",
                 lambda: sensitivity.sensitivity_rows(cfg, args.sensitivity_seeds, base=mc, quick=False, epochs=epochs,
                                                      n_jobs=1))
    rules = timed("studies.accumulator_rule_study (4 rules)", lambda: studies.accumulator_rule_study(cfg))
    check = timed("studies.integration_check (10 s replayed with Radau)",
                  lambda: studies.integration_check(cfg, seed0.runs["SANFIS"], seed0.terrain, horizon=10.0))
    total = sum(r[1] for r in rows)
    print(f"  total: {total:.1f} s CPU")
    print("digests of the results (equal digests: the same results, bit for bit):")
    for label, value in (("Monte Carlo seeds", _seed_results(mc)),
                         ("seed 0 runs", {m: (r.states, r.dhat, r.e_s_controller) for m, r in seed0.runs.items()}),
                         ("input selection", selection), ("passivity vs period", periods), ("channel study", chan),
                         ("sensitivity rows", sens), ("accumulator rules", rules),
                         ("integration check", {k: v for k, v in check.items() if not k.endswith("_seconds")})):
        print(f"  {label}: {_digest(value)}")


if __name__ == "__main__":
    main()
