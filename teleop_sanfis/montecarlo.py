"""The Monte Carlo experiment behind Tables 1-4 and Figs. 4-7: one seed, many seeds.

The experiment (one Monte Carlo seed, :func:`run_seed`)
    1. Draw the seed's terrain (:func:`teleop_sanfis.dynamics.random_terrain`), a random
       training command and the sensor/operator noise, all from generators spawned from
       ``numpy.random.default_rng([cfg.seed, seed])``.
    2. *Training data*: one run of the uncompensated controller (``"baseline"``) on the
       random forward command (:func:`teleop_sanfis.training.training_data`), inputs
       ``cfg.compensator_inputs``.
    3. *Training*: one :class:`~teleop_sanfis.anfis.ANFIS` per method on these data, with the
       method's ``error_rule`` (uniform = ANFIS, ``"simpson13"`` = SANFIS, ...; quadrature
       weights restarted on each wheel's series, :func:`teleop_sanfis.training.training_series`),
       all from the same initial MF jitter (:func:`teleop_sanfis.training.train_compensator`).
    4. *Test*: every method on the same test command (``cfg.test_waypoints``), the same
       terrain and the same noise realization; the compensator output ``dhat`` is the
       fuzzy term of (17) (or, for the ceiling's references ``"observer"`` and ``"perfect"``,
       the disturbance-observer estimate or the true load, :mod:`teleop_sanfis.compensators`),
       and the accumulated error ``e_s`` of (9) is formed with the method's quadrature rule
       (:mod:`teleop_sanfis.controller`). Each test run is reduced to the measures of
       :mod:`teleop_sanfis.metrics`; each trained network's held-out R^2 against the true load
       ``r F`` along the uncompensated test run, and the share of each loose patch the training
       run crossed, are kept (``SeedResult.held_out_r2``, ``SeedResult.coverage``).
    5. *Manoeuvres* (``manoeuvres=True``): every method on the scripted manoeuvre command
       (:func:`teleop_sanfis.dynamics.manoeuvre_command`) with its own noise realization, shared
       by the methods; ``Theta_s`` is kept and reduced to the settling time of every manoeuvre
       (:func:`teleop_sanfis.metrics.manoeuvre_settling`).
    6. *Learning curves* (``learning=True``): the held-out error of each compensator -- RMSE of
       its output against the simulator's wheel load ``r F`` along the uncompensated test run
       (another command than the training run's) -- after every epoch, and after training on
       the first ``cfg.learning_fractions`` of each wheel's training series; and the same error
       of the final fit along the uncompensated manoeuvre run, whose 0.2 s steps command about
       2.5 times the accelerations of the training command (extrapolation).

:func:`monte_carlo` repeats this for seeds ``0 .. n - 1`` and keeps the runs of seed 0 for
the figures.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import dynamics, kernel
from .config import TeleopConfig
from .compensators import ObserverCompensator, PerfectCompensator, r_squared
from .controller import METHODS, FuzzyCompensator, TeleopController, TeleopRun, draw_noise, simulate
from .metrics import (convergence_time, convergence_window_samples, error_statistics, manoeuvre_settling,
                      passivity_report, settling_window_samples)
from .training import run_inputs, target_quality, train_compensator, training_data, training_series

__all__ = [
    "SeedResult",
    "terrain_coverage",
    "run_seed",
    "MonteCarloResult",
    "monte_carlo",
]


@dataclass
class SeedResult:
    """Everything one Monte Carlo seed produced (runs are kept only if asked)."""

    seed: int
    terrain: dynamics.Terrain
    statistics: dict            # method -> error_statistics
    convergence: dict           # method -> convergence time (s) or None
    training: dict              # method -> {"wall_seconds", "epochs_to_converge", "final_rmse", ...}
    passivity: dict             # method -> summaries of passivity_report
    simulation_seconds: dict    # method -> wall-clock of the test run
    runs: dict = field(default_factory=dict)
    training_run: TeleopRun | None = None
    training_results: dict = field(default_factory=dict)
    manoeuvre_t: np.ndarray | None = None       # sample times of the manoeuvre runs
    manoeuvre_error: dict = field(default_factory=dict)   # method -> Theta_s (n, 2) of the manoeuvre run
    settling: dict = field(default_factory=dict)          # method -> manoeuvre_settling at cfg.settling_band
    learning: dict = field(default_factory=dict)          # method -> held-out RMSE per epoch and per fraction
    target_quality: dict = field(default_factory=dict)    # training target -> signal-to-noise (training run)
    manoeuvre_runs: dict = field(default_factory=dict)    # method -> manoeuvre TeleopRun (if keep_runs)
    held_out_r2: dict = field(default_factory=dict)       # compensator -> R^2 against r F on the uncompensated test run
    coverage: list = field(default_factory=list)          # fraction of each loose patch the training run crossed


def run_seed(cfg: TeleopConfig, seed: int, methods=("baseline", "ANFIS", "SANFIS"), epochs=None,
             keep_runs=False, manoeuvres=True, learning=False,
             learning_methods=("ANFIS", "SANFIS")) -> SeedResult:
    """One Monte Carlo seed of the experiment (module docstring).

    Parameters
    ----------
    cfg : TeleopConfig
    seed : int
        Non-negative; the generator is ``numpy.random.default_rng([cfg.seed, seed])``.
    methods : sequence of str
        Names from :data:`METHODS`.
    epochs : int, optional
        Overrides ``cfg.epochs``.
    keep_runs : bool, optional
        Keep the test runs (for figures) and the training run.
    manoeuvres : bool, optional
        Also run every method on the scripted manoeuvre command (step 5).
    learning : bool, optional
        Also compute the learning curves (step 6; needs ``manoeuvres``).
    learning_methods : sequence of str, optional
        The methods whose learning curves are computed (each costs about one more training).
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise ValueError(f"methods must be a non-empty selection of {tuple(METHODS)}, got {methods!r}")
    root = np.random.default_rng([cfg.seed, int(seed)])
    # the sixth child stream is new; the first five are the same as with spawn(5)
    rng_terrain, rng_command, rng_train_noise, rng_test_noise, rng_init, rng_manoeuvre = root.spawn(6)
    terrain = dynamics.random_terrain(cfg, rng_terrain)
    n_train = int(round(cfg.training_horizon / cfg.control_period))
    n_test = int(round(cfg.test_horizon / cfg.control_period))
    train_command = dynamics.random_command(cfg, rng_command)
    test_command = dynamics.WaypointCommand(cfg.test_waypoints)
    train_noise = draw_noise(cfg, n_train, rng_train_noise)
    test_noise = draw_noise(cfg, n_test, rng_test_noise)

    needs_training = any(METHODS[m].compensated for m in methods)
    training_run = None
    data = None
    if needs_training:
        training_run = simulate(cfg, terrain, train_command, TeleopController(cfg), train_noise,
                                horizon=cfg.training_horizon, method="training")
        data = training_data(training_run, cfg)
    init_seed = int(rng_init.integers(2**63 - 1))
    if learning and not manoeuvres:
        raise ValueError("learning=True needs manoeuvres=True (the extrapolation error is scored on the manoeuvre run)")
    man_command = man_schedule = man_noise = None
    validation = extrapolation = None
    quality = {}
    if manoeuvres:
        man_command, man_schedule = dynamics.manoeuvre_command(cfg)
        man_noise = draw_noise(cfg, int(round(cfg.manoeuvre_horizon / cfg.control_period)), rng_manoeuvre)
    man_runs, test_runs = {}, {}
    learners = tuple(m for m in methods if m in learning_methods and METHODS[m].compensated) if learning else ()
    if learners:
        # held-out data: features and the true wheel load along the uncompensated test and manoeuvre runs
        test_runs["baseline"] = simulate(cfg, terrain, test_command, TeleopController(cfg), test_noise,
                                         method="baseline")
        man_runs["baseline"] = simulate(cfg, terrain, man_command, TeleopController(cfg), man_noise,
                                        horizon=cfg.manoeuvre_horizon, method="baseline")
        validation, extrapolation = (_held_out(test_runs["baseline"], cfg), _held_out(man_runs["baseline"], cfg))
    if needs_training:
        quality = target_quality(training_run, cfg)
    learn = {}

    statistics, convergence, training, passive, sim_seconds, runs, trained = {}, {}, {}, {}, {}, {}, {}
    for name in methods:
        spec = METHODS[name]
        compensator = None
        if spec.compensated:
            # the same initial jitter for every method of a seed: only the rule differs
            result = train_compensator(*data, cfg, spec.error_rule, init_seed, epochs=epochs,
                                       series=training_series(data[0].shape[0]),
                                       validation=validation if name in learners else None)
            trained[name] = result
            compensator = FuzzyCompensator(result.model, cfg.torque_limit, cfg.compensator_inputs)
            prediction = result.model.predict(data[0])
            training[name] = {"wall_seconds": result.wall_seconds,
                              "wall_seconds_to_converge": result.wall_seconds_to_converge,
                              "epochs_to_converge": result.epochs_to_converge,
                              "rmse_first_epoch": float(result.train_weighted_rmse[0]),
                              "rmse_selected": float(np.min(result.train_weighted_rmse)),
                              "epochs": int(result.train_rmse.size),
                              "final_rmse": float(np.sqrt(np.mean((data[1] - prediction) ** 2))),
                              "target_std": float(np.std(data[1]))}
            if name in learners:
                learn[name] = _learning_curve(data, cfg, spec.error_rule, init_seed, epochs, validation, result)
                pred = result.model.predict(extrapolation[0])
                learn[name]["manoeuvre_rmse"] = float(np.sqrt(np.mean((pred - extrapolation[1]) ** 2)))
                learn[name]["manoeuvre_target_std"] = float(np.std(extrapolation[1]))
                learn[name]["test_target_std"] = float(np.std(validation[1]))
        elif spec.kind == "observer":
            compensator = ObserverCompensator(cfg.torque_limit)
        elif spec.kind == "perfect":
            compensator = PerfectCompensator(cfg.torque_limit)
        controller = TeleopController(cfg, spec.accumulator_rule, compensator)
        if manoeuvres:
            if name not in man_runs:
                man_runs[name] = simulate(cfg, terrain, man_command, controller, man_noise,
                                          horizon=cfg.manoeuvre_horizon, method=name)
        run = test_runs.get(name) or simulate(cfg, terrain, test_command, controller, test_noise, method=name)
        if name == "baseline":
            test_runs["baseline"] = run
        statistics[name] = error_statistics(run, cfg)
        convergence[name] = convergence_time(run.t, run.big_theta_s, cfg.convergence_band,
                                             convergence_window_samples(cfg))
        passive[name] = passivity_report(run, cfg)["summary"]
        sim_seconds[name] = run.simulation_seconds
        if keep_runs:
            runs[name] = run
    man_t = None
    man_error, settling = {}, {}
    if manoeuvres:
        man_t = next(iter(man_runs.values())).t
        for name in methods:
            man_error[name] = man_runs[name].big_theta_s.copy()
            settling[name] = manoeuvre_settling(man_t, man_error[name], man_schedule, cfg.settling_band,
                                                settling_window_samples(cfg))
    r2 = {}
    if "baseline" in test_runs:
        X_val, y_val = _held_out(test_runs["baseline"], cfg)
        for name, result in trained.items():
            r2[name] = r_squared(y_val, result.model.predict(X_val))
        observer = run_inputs(test_runs["baseline"], ("observer",))[:, :, 0]
        r2["observer"] = r_squared(y_val, np.concatenate([observer[:, 0], observer[:, 1]]))
    coverage = ([] if training_run is None else
                terrain_coverage(terrain, float(training_run.states[-1, dynamics.STATE_NAMES.index("distance")])))
    return SeedResult(seed=int(seed), terrain=terrain, statistics=statistics, convergence=convergence,
                      training=training, passivity=passive, simulation_seconds=sim_seconds,
                      runs=runs, training_run=training_run if keep_runs else None,
                      training_results=trained if keep_runs else {}, manoeuvre_t=man_t,
                      manoeuvre_error=man_error, settling=settling, learning=learn, target_quality=quality,
                      manoeuvre_runs={m: man_runs[m] for m in methods if m in man_runs} if keep_runs else {},
                      held_out_r2=r2, coverage=coverage)


def _held_out(run, cfg):
    """Compensator inputs of both wheels and the true wheel load ``r F`` of a run (rows as in training_data)."""
    features = run_inputs(run, cfg.compensator_inputs)
    return (np.concatenate([features[:, 0, :], features[:, 1, :]]),
            cfg.wheel_radius * np.concatenate([run.traction[:, 0], run.traction[:, 1]]))


def terrain_coverage(terrain, distance):
    """Fraction of each loose-soil patch's length that a run reaching ``distance`` (m) crossed."""
    return [float(min(1.0, max(0.0, (distance - start) / (end - start)))) for _, start, end in terrain.patches]


def _learning_curve(data, cfg, error_rule, init_seed, epochs, validation, full):
    """Held-out RMSE per epoch (from the full fit) and after training on the first fractions of
    each wheel's series (each fit with the same initial jitter; the selected epoch's score)."""
    X, y = data
    half = X.shape[0] // 2
    by_fraction = []
    for fraction in cfg.learning_fractions:
        if fraction == 1.0:
            result = full
        else:
            m = max(2, int(round(fraction * half)))
            rows = np.r_[0:m, half:half + m]
            result = train_compensator(X[rows], y[rows], cfg, error_rule, init_seed, epochs=epochs,
                                       series=training_series(2 * m), validation=validation)
        selected = int(np.argmin(result.train_weighted_rmse))
        by_fraction.append(float(result.validation_rmse[selected]))
    return {"epoch_validation_rmse": [float(v) for v in full.validation_rmse],
            "fractions": [float(f) for f in cfg.learning_fractions],
            "fraction_validation_rmse": by_fraction}


@dataclass
class MonteCarloResult:
    """Seeds of :func:`monte_carlo`; ``seeds[0]`` keeps its runs for the figures."""

    cfg: TeleopConfig
    methods: tuple
    seeds: list
    epochs: int
    wall_seconds: float

    @property
    def n_seeds(self):
        return len(self.seeds)

    def values(self, method, getter):
        """``getter(seed_result, method)`` over the seeds as an array (None -> NaN)."""
        out = [getter(s, method) for s in self.seeds]
        return np.array([np.nan if v is None else v for v in out], dtype=float)


def monte_carlo(cfg: TeleopConfig, n_seeds: int, methods=("baseline", "ANFIS", "SANFIS"),
                epochs=None, progress=None, manoeuvres=True, learning=False, n_jobs=1) -> MonteCarloResult:
    """Run :func:`run_seed` for seeds ``0 .. n_seeds - 1`` (runs of seed 0 kept).

    Parameters
    ----------
    cfg : TeleopConfig
    n_seeds : int
        Number of seeds (``>= 2`` for intervals).
    methods : sequence of str
    epochs : int, optional
        Overrides ``cfg.epochs``.
    progress : callable, optional
        Called with each finished :class:`SeedResult`.
    manoeuvres, learning : bool, optional
        See :func:`run_seed`.
    n_jobs : int, optional
        Local processes (joblib) over the seeds; each seed draws from its own generator, so the
        result does not depend on ``n_jobs`` (``progress`` is then called after all seeds).
    """
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int | np.integer) or n_seeds < 1:
        raise ValueError(f"n_seeds must be a positive integer, got {n_seeds!r}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int | np.integer) or n_jobs < 1:
        raise ValueError(f"n_jobs must be a positive integer, got {n_jobs!r}")
    start = time.perf_counter()
    seeds = []
    kwargs = dict(epochs=epochs, manoeuvres=manoeuvres, learning=learning)
    if n_jobs == 1 or n_seeds < 2:
        for k in range(int(n_seeds)):
            result = run_seed(cfg, k, methods, keep_runs=(k == 0), **kwargs)
            seeds.append(result)
            if progress is not None:
                progress(result)
    else:
        import joblib

        kernel.warm_up()          # compiled (or loaded) once here: the workers then load numba's cache
        seeds = joblib.Parallel(n_jobs=int(n_jobs), backend="loky")(
            joblib.delayed(run_seed)(cfg, k, methods, keep_runs=(k == 0), **kwargs) for k in range(int(n_seeds)))
        for result in seeds:
            if progress is not None:
                progress(result)
    return MonteCarloResult(cfg=cfg, methods=tuple(methods), seeds=seeds,
                            epochs=cfg.epochs if epochs is None else int(epochs),
                            wall_seconds=time.perf_counter() - start)
