"""Side studies of the teleoperation reproduction: integrator accuracy, the sampling effect
on passivity (5), and the quadrature rule of the accumulated error (9).

* :func:`integration_check` -- fixed-step RK4 against solve_ivp/Radau on a replayed run;
* :func:`passivity_vs_period` -- the slave's shortfall of (5) below ``-gamma`` as a function
  of the control period (the effect of holding the passivation (6) over a period);
* :func:`accumulator_rule_study` -- rectangle, trapezoid, Simpson 1/3 and 3/8 rules for
  ``e_s`` of (9) alone (the paper's Section 4.4 alternatives), with and without noise.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from . import dynamics
from .config import TeleopConfig
from .controller import TeleopController, TeleopRun, draw_noise, simulate
from .metrics import error_statistics, passivity_report

__all__ = [
    "integration_check",
    "passivity_vs_period",
    "accumulator_rule_study",
]


def integration_check(cfg: TeleopConfig, run: TeleopRun, terrain, horizon=2.0):
    """Replay a run's held inputs with RK4 and with solve_ivp/Radau; largest state differences.

    Parameters
    ----------
    cfg : TeleopConfig
    run : TeleopRun
        Source of the input sequence (open loop: the inputs are replayed, not recomputed).
    terrain : dynamics.Terrain
        The terrain of the run.
    horizon : float, optional
        Seconds replayed from t = 0.

    Returns
    -------
    dict
        ``max_abs_difference`` per state name (at the control instants), ``horizon``,
        ``rk4_seconds``, ``radau_seconds``.
    """
    n = min(int(round(horizon / cfg.control_period)), run.n_samples)
    plant = dynamics.TeleopPlant(cfg, terrain, dynamics.WaypointCommand(cfg.test_waypoints))
    inputs = np.column_stack([run.tau_m, run.tau_s, run.taubar_m, run.taubar_s, run.dhat,
                              np.zeros((run.n_samples, 2))])
    x_rk = plant.initial_state()
    x_ref = x_rk.copy()
    worst = np.zeros(dynamics.N_STATES)
    t_rk = t_ref = 0.0
    for k in range(n):
        t = k * cfg.control_period
        s = time.perf_counter()
        x_rk = plant.step(t, x_rk, inputs[k])
        t_rk += time.perf_counter() - s
        s = time.perf_counter()
        x_ref = plant.step_reference(t, x_ref, inputs[k])
        t_ref += time.perf_counter() - s
        worst = np.maximum(worst, np.abs(x_rk - x_ref))
    return {"horizon": n * cfg.control_period,
            "max_abs_difference": dict(zip(dynamics.STATE_NAMES, worst.tolist())),
            "rk4_seconds": t_rk, "radau_seconds": t_ref}


def passivity_vs_period(cfg: TeleopConfig, periods, horizon=20.0, seed=0):
    """Shortfall of the slave's (5) below ``-gamma`` as a function of the control period.

    Runs the uncompensated controller without noise on the nominal terrain for each
    period ``h`` (RK4 step kept at ``cfg.integration_step``), and reports the minimum of the
    exact integral (5) of the slave and of the master, the coupled supply, and
    ``max |P5_s - (V_s(t) - V_s(0))|`` (the part of (5) that is not storage: the effect of
    holding the passivation (6) over a period).

    Returns
    -------
    list of dict
    """
    rows = []
    for h in periods:
        substeps = max(1, int(round(h / cfg.integration_step)))
        c = replace(cfg, control_period=float(h), substeps=substeps, encoder_speed_noise=0.0,
                    device_velocity_noise=0.0, human_tremor_std=0.0)
        n = int(round(horizon / c.control_period))
        run = simulate(c, dynamics.nominal_terrain(c), dynamics.WaypointCommand(c.test_waypoints),
                       TeleopController(c), draw_noise(c, n, np.random.default_rng(seed)),
                       horizon=n * c.control_period)
        report = passivity_report(run, c)
        series, summary = report["series"], report["summary"]
        rows.append({"h_s": float(h), "min_P5_s_J": summary["P5_s"]["minimum"],
                     "min_P5_m_J": summary["P5_m"]["minimum"],
                     "min_P_coupled_J": summary["P_coupled"]["minimum"],
                     "max_abs_P5_s_minus_storage_J": float(np.max(np.abs(series["P5_s"] - series["storage_s"])))})
    return rows


def accumulator_rule_study(cfg: TeleopConfig, rules=("rectangle", "trapezoid", "simpson13", "simpson38"),
                           seed=0):
    """Effect of the quadrature rule of ``e_s`` (9) alone: uncompensated controller, nominal
    terrain, test command, with and without sensor/operator noise (same noise for every rule).

    Returns
    -------
    list of dict
        ``noise`` (bool), ``rule`` and the RMS errors of ``q_s``, ``qd_s``, ``qdd_s``.
    """
    rows = []
    n = int(round(cfg.test_horizon / cfg.control_period))
    for noisy in (True, False):
        c = cfg if noisy else replace(cfg, encoder_speed_noise=0.0, device_velocity_noise=0.0,
                                      human_tremor_std=0.0)
        noise = draw_noise(c, n, np.random.default_rng(seed))
        for rule in rules:
            run = simulate(c, dynamics.nominal_terrain(c), dynamics.WaypointCommand(c.test_waypoints),
                           TeleopController(c, rule), noise)
            stats = error_statistics(run, c)
            rows.append({"noise": noisy, "rule": rule, "rms_q_s": stats["q_s"]["rms"],
                         "rms_qd_s": stats["qd_s"]["rms"], "rms_qdd_s": stats["qdd_s"]["rms"]})
    return rows
