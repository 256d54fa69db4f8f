"""The Monte Carlo experiment behind Tables 1-4 and Figs. 4-7: one seed, many seeds.

The experiment (one Monte Carlo seed, :func:`run_seed`)
    1. Draw the seed's terrain (:func:`teleop_sanfis.dynamics.random_terrain`), a random
       training command and the sensor/operator noise, all from generators spawned from
       ``numpy.random.default_rng([cfg.seed, seed])``.
    2. *Training data*: one run of the uncompensated controller (``"baseline"``) on the
       random command (:func:`teleop_sanfis.training.training_data`).
    3. *Training*: one :class:`~teleop_sanfis.anfis.ANFIS` per method on these data, with the
       method's ``error_rule`` (uniform = ANFIS, ``"simpson13"`` = SANFIS, ...; quadrature
       weights restarted on each wheel's series, :func:`teleop_sanfis.training.training_series`),
       all from the same initial MF jitter (:func:`teleop_sanfis.training.train_compensator`).
    4. *Test*: every method on the same test command (``cfg.test_waypoints``), the same
       terrain and the same noise realization; the compensator output ``dhat`` is the
       fuzzy term of (17), and the accumulated error ``e_s`` of (9) is formed with the
       method's quadrature rule (:mod:`teleop_sanfis.controller`). Each test run is reduced
       to the measures of :mod:`teleop_sanfis.metrics`.

:func:`monte_carlo` repeats this for seeds ``0 .. n - 1`` and keeps the runs of seed 0 for
the figures.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import dynamics
from .config import TeleopConfig
from .controller import METHODS, FuzzyCompensator, TeleopController, TeleopRun, draw_noise, simulate
from .metrics import convergence_time, convergence_window_samples, error_statistics, passivity_report
from .training import train_compensator, training_data, training_series

__all__ = [
    "SeedResult",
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


def run_seed(cfg: TeleopConfig, seed: int, methods=("baseline", "ANFIS", "SANFIS"), epochs=None,
             keep_runs=False) -> SeedResult:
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
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise ValueError(f"methods must be a non-empty selection of {tuple(METHODS)}, got {methods!r}")
    root = np.random.default_rng([cfg.seed, int(seed)])
    rng_terrain, rng_command, rng_train_noise, rng_test_noise, rng_init = root.spawn(5)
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

    statistics, convergence, training, passive, sim_seconds, runs, trained = {}, {}, {}, {}, {}, {}, {}
    for name in methods:
        spec = METHODS[name]
        compensator = None
        if spec.compensated:
            # the same initial jitter for every method of a seed: only the rule differs
            result = train_compensator(*data, cfg, spec.error_rule, init_seed, epochs=epochs,
                                       series=training_series(data[0].shape[0]))
            trained[name] = result
            compensator = FuzzyCompensator(result.model, cfg.torque_limit)
            prediction = result.model.predict(data[0])
            training[name] = {"wall_seconds": result.wall_seconds,
                              "wall_seconds_to_converge": result.wall_seconds_to_converge,
                              "epochs_to_converge": result.epochs_to_converge,
                              "rmse_first_epoch": float(result.train_weighted_rmse[0]),
                              "rmse_selected": float(np.min(result.train_weighted_rmse)),
                              "epochs": int(result.train_rmse.size),
                              "final_rmse": float(np.sqrt(np.mean((data[1] - prediction) ** 2))),
                              "target_std": float(np.std(data[1]))}
        controller = TeleopController(cfg, spec.accumulator_rule, compensator)
        run = simulate(cfg, terrain, test_command, controller, test_noise, method=name)
        statistics[name] = error_statistics(run, cfg)
        convergence[name] = convergence_time(run.t, run.big_theta_s, cfg.convergence_band,
                                             convergence_window_samples(cfg))
        passive[name] = passivity_report(run, cfg)["summary"]
        sim_seconds[name] = run.simulation_seconds
        if keep_runs:
            runs[name] = run
    return SeedResult(seed=int(seed), terrain=terrain, statistics=statistics, convergence=convergence,
                      training=training, passivity=passive, simulation_seconds=sim_seconds,
                      runs=runs, training_run=training_run if keep_runs else None,
                      training_results=trained if keep_runs else {})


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
                epochs=None, progress=None) -> MonteCarloResult:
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
    """
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int | np.integer) or n_seeds < 1:
        raise ValueError(f"n_seeds must be a positive integer, got {n_seeds!r}")
    start = time.perf_counter()
    seeds = []
    for k in range(int(n_seeds)):
        result = run_seed(cfg, k, methods, epochs=epochs, keep_runs=(k == 0))
        seeds.append(result)
        if progress is not None:
            progress(result)
    return MonteCarloResult(cfg=cfg, methods=tuple(methods), seeds=seeds,
                            epochs=cfg.epochs if epochs is None else int(epochs),
                            wall_seconds=time.perf_counter() - start)
