"""Sensitivity of the teleoperation verdicts to the open choices (issue 12).

The paper gives no parameter, so every verdict rests on choices of ours. :func:`sensitivity_rows`
re-judges the claims that can respond under alternatives of the choices that matter most:

* the slip model (loose-soil friction, loose-soil slip scale),
* the sensor noise (encoder speed noise),
* the controller gains (``K_s``, ``K_e`` of (11)),
* the compensator's training target (:data:`teleop_sanfis.config.TRAINING_TARGETS`),
* the settling band (relative to the step size), and
* the SANFIS reading (the method that plays "SANFIS": Simpson 1/3 per series, Layer 1 as printed,
  trapezoid, Simpson 3/8).

The band and the reading need no new simulation: they are re-evaluated on the main Monte Carlo
(``base``, which must hold every reading and the manoeuvre runs). Every other alternative is a small
Monte Carlo of its own (baseline, ANFIS, SANFIS; same seeds ``0 .. n - 1``), run as independent
tasks, serially or on ``n_jobs`` local processes (joblib, as :mod:`nlos_repro.sweeps`); the rows do
not depend on ``n_jobs``.

Each row (:func:`sensitivity_rows`) is tidy: the choice, its value, the seeds, the key metrics of
ANFIS and SANFIS with 95 % intervals (RMS of ``Theta_s`` and of ``e_s`` on the test run, the mean
settling time over the manoeuvres), the paired settling difference with its minimal detectable
difference, and the verdict of every affected claim (:data:`AFFECTED_CLAIMS`) under that choice,
by the rules of :mod:`teleop_sanfis.claims`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import kernel
from .compensators import MASTER_INPUTS
from .config import TeleopConfig
from .montecarlo import MonteCarloResult, monte_carlo

__all__ = ["AFFECTED_CLAIMS", "sensitivity_tasks", "sensitivity_task", "sensitivity_rows", "sensitivity_frame"]

#: Claims whose verdict the sensitivity study reports (keys of :data:`teleop_sanfis.paper.CLAIMS`).
AFFECTED_CLAIMS = ("table4:q_s", "table4:qd_s", "table4:qdd_s", "table2:theta_dot", "table1:order",
                   "table1:order:settling", "conv15:settling")

_METHODS = ("baseline", "ANFIS", "SANFIS")
_READINGS = ("layer1_printed", "layer1_slave", "trapezoid", "simpson38")


def sensitivity_tasks(cfg: TeleopConfig | None = None, quick=False):
    """The alternatives tried, as tasks.

    Parameters
    ----------
    cfg : TeleopConfig, optional
        The configuration the alternatives are taken from (default ``TeleopConfig()``).
    quick : bool, optional
        One alternative for each of two simulated choices (noise, target) instead of all.

    Returns
    -------
    list of dict
        ``{"choice", "value", "kind", "changes"}``; ``kind`` is ``"base"`` (the configuration as
        used), ``"band"`` or ``"reading"`` (re-evaluated on the main Monte Carlo; ``changes`` holds
        ``band`` or ``reading``) or ``"simulate"`` (``changes`` are :class:`TeleopConfig` fields).
    """
    cfg = TeleopConfig() if cfg is None else cfg
    out = [{"choice": "as configured", "value": "as configured", "kind": "base", "changes": {}}]

    def add(choice, value, kind, **changes):
        out.append({"choice": choice, "value": value, "kind": kind, "changes": changes})

    for reading in _READINGS:
        add("SANFIS reading", reading, "reading", reading=reading)
    for band in (0.02, 0.1):
        add("settling band (x step)", f"{band:g}", "band", band=band)
    other_target = "difference" if cfg.training_target != "difference" else "savgol"
    if quick:
        add("encoder speed noise (rad/s)", f"{2.5 * cfg.encoder_speed_noise:g}", "simulate",
            encoder_speed_noise=2.5 * cfg.encoder_speed_noise)
        add("training target", other_target, "simulate", training_target=other_target)
        return out
    add("slip model: loose-soil friction", f"{0.3:g}", "simulate", loose_friction=0.3)
    add("slip model: loose-soil slip scale", f"{1.6 * cfg.loose_slip_scale:g}", "simulate",
        loose_slip_scale=1.6 * cfg.loose_slip_scale)
    for scale in (0.25, 2.5):
        add("encoder speed noise (rad/s)", f"{scale * cfg.encoder_speed_noise:g}", "simulate",
            encoder_speed_noise=scale * cfg.encoder_speed_noise)
    add("controller gains", f"K_s = {2 * cfg.slave_damping_gain:g}", "simulate",
        slave_damping_gain=2 * cfg.slave_damping_gain)
    add("controller gains", f"K_e = {3 * cfg.slave_stiffness_gain:g}", "simulate",
        slave_stiffness_gain=3 * cfg.slave_stiffness_gain)
    add("training target", other_target, "simulate", training_target=other_target)
    if tuple(cfg.compensator_inputs) != MASTER_INPUTS:
        add("compensator inputs", "master-side only (" + ", ".join(MASTER_INPUTS) + ")", "simulate",
            compensator_inputs=MASTER_INPUTS, n_inputs_fuzzy=len(MASTER_INPUTS))
    return out


def sensitivity_task(cfg, choice, value, changes, n_seeds, epochs=None):
    """One simulated alternative: a Monte Carlo of baseline, ANFIS and SANFIS under ``changes``,
    reduced to its row (:func:`sensitivity_rows`). A pure function of its arguments."""
    variant = dataclasses.replace(cfg, **changes)
    mc = monte_carlo(variant, n_seeds, _METHODS, epochs=epochs, manoeuvres=True, learning=False)
    return _row(choice, value, mc)


def sensitivity_rows(cfg: TeleopConfig, n_seeds: int, *, base: MonteCarloResult | None = None, quick=False,
                     epochs=None, n_jobs=1, tasks=None):
    """Verdicts and key metrics under every alternative of :func:`sensitivity_tasks`.

    Parameters
    ----------
    cfg : TeleopConfig
    n_seeds : int
        Seeds of every simulated alternative (>= 2 for intervals).
    base : MonteCarloResult, optional
        The main Monte Carlo (``manoeuvres=True``) for the ``"base"``, ``"band"`` and ``"reading"``
        rows; without it the base row is simulated and band/reading rows use it.
    quick : bool, optional
        Fewer alternatives (:func:`sensitivity_tasks`).
    epochs : int, optional
        Overrides ``cfg.epochs`` in the simulated alternatives.
    n_jobs : int, optional
        Local processes for the simulated alternatives (1: serial).
    tasks : list of dict, optional
        Default :func:`sensitivity_tasks` ``(cfg, quick)``.

    Returns
    -------
    list of dict
        Per alternative: ``choice``, ``value``, ``n_seeds``, ``source`` (``"main Monte Carlo"`` or
        ``"own Monte Carlo"``), ``metrics`` (``{metric: {method: interval}}`` for ``rms_qd_s``,
        ``rms_q_s``, ``mean_settling_s``), ``settling_difference`` (SANFIS - ANFIS, with ``mdd``),
        ``verdicts`` (``{claim key: category}``).

    Raises
    ------
    ValueError
        If ``n_seeds`` is not a positive integer, ``n_jobs`` is not a positive integer, or
        ``base`` lacks the manoeuvre runs or a reading a task asks for.
    """
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int | np.integer) or n_seeds < 1:
        raise ValueError(f"n_seeds must be a positive integer, got {n_seeds!r}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int | np.integer) or n_jobs < 1:
        raise ValueError(f"n_jobs must be a positive integer, got {n_jobs!r}")
    tasks = sensitivity_tasks(cfg, quick) if tasks is None else list(tasks)
    if base is None:
        base = monte_carlo(cfg, n_seeds, _METHODS, epochs=epochs, manoeuvres=True)
    if any(s.manoeuvre_t is None for s in base.seeds):
        raise ValueError("base: the main Monte Carlo must be run with manoeuvres=True")
    simulated = [t for t in tasks if t["kind"] == "simulate"]
    args = [dict(cfg=cfg, choice=t["choice"], value=t["value"], changes=t["changes"], n_seeds=int(n_seeds),
                 epochs=epochs) for t in simulated]
    if n_jobs == 1 or len(args) < 2:
        results = [sensitivity_task(**a) for a in args]
    else:
        import joblib

        kernel.warm_up()          # compiled (or loaded) once here: the workers then load numba's cache
        results = joblib.Parallel(n_jobs=int(n_jobs), backend="loky")(
            joblib.delayed(sensitivity_task)(**a) for a in args)
    by_task = dict(zip((id(t) for t in simulated), results))
    rows = []
    for t in tasks:
        if t["kind"] == "simulate":
            row = by_task[id(t)]
        elif t["kind"] == "base":
            row = _row(t["choice"], t["value"], base, source="main Monte Carlo")
        elif t["kind"] == "band":
            row = _row(t["choice"], t["value"], base, band=t["changes"]["band"], source="main Monte Carlo")
        elif t["kind"] == "reading":
            reading = t["changes"]["reading"]
            if reading not in base.methods:
                raise ValueError(f"base: the main Monte Carlo has no method {reading!r} for the SANFIS reading")
            row = _row(t["choice"], t["value"], _relabel(base, reading), source="main Monte Carlo")
        else:
            raise ValueError(f"tasks: unknown kind {t['kind']!r}")
        rows.append(row)
    return rows


def sensitivity_frame(rows):
    """The rows as a :class:`pandas.DataFrame`: one line per alternative, metrics as
    ``mean [low, high]``, one column per affected claim's verdict."""
    import pandas as pd

    from .tables import format_interval as _fmt_ci

    out = []
    for r in rows:
        line = {"choice": r["choice"], "value": r["value"], "seeds": r["n_seeds"]}
        for metric, label in (("rms_qd_s", "RMS Θ_s"), ("rms_q_s", "RMS e_s"), ("mean_settling_s", "settling (s)")):
            for method in ("ANFIS", "SANFIS"):
                line[f"{label} {method}"] = _fmt_ci(r["metrics"][metric].get(method), 3)
        d = r["settling_difference"]
        line["settling SANFIS-ANFIS (s) [MDD]"] = (
            "n/a" if d is None else f"{_fmt_ci(d, 3)} [{'n/a' if d.get('mdd') is None else format(d['mdd'], '.3g')}]")
        line.update({f"verdict {k}": v for k, v in r["verdicts"].items()})
        out.append(line)
    return pd.DataFrame(out).set_index(["choice", "value"])


# ----------------------------------------------------------------------------- private


def _relabel(mc: MonteCarloResult, reading: str) -> MonteCarloResult:
    """The Monte Carlo with ``reading`` in the role of "SANFIS" (baseline and ANFIS kept)."""
    def swap(d):
        if not d:
            return d
        out = {m: d[m] for m in ("baseline", "ANFIS") if m in d}
        if reading in d:
            out["SANFIS"] = d[reading]
        return out

    fields = ("statistics", "convergence", "training", "passivity", "simulation_seconds", "manoeuvre_error",
              "settling", "learning")
    seeds = [dataclasses.replace(s, runs={}, training_results={}, manoeuvre_runs={},
                                 **{f: swap(getattr(s, f)) for f in fields}) for s in mc.seeds]
    methods = tuple(m for m in ("baseline", "ANFIS") if m in mc.methods) + ("SANFIS",)
    return MonteCarloResult(cfg=mc.cfg, methods=methods, seeds=seeds, epochs=mc.epochs, wall_seconds=0.0)


def _row(choice, value, mc: MonteCarloResult, band=None, source="own Monte Carlo"):
    from . import claims as claims_module
    from .results import results_payload
    from .tables import settling_summary

    keep = tuple(m for m in _METHODS if m in mc.methods)
    if keep != mc.methods:
        mc = dataclasses.replace(mc, methods=keep)
    payload = results_payload(mc, quick=True)
    payload["settling"] = settling_summary(mc, band=band)
    rows = claims_module.claims(payload, page="sensitivity", cell_tag=None)
    verdicts = {c.paper.key: c.verdict.category for c in rows if c.paper.key in AFFECTED_CLAIMS}
    metrics = {"rms_qd_s": {}, "rms_q_s": {}, "mean_settling_s": {}}
    for method in ("ANFIS", "SANFIS"):
        if method not in mc.methods:
            continue
        metrics["rms_qd_s"][method] = payload["table4"]["qd_s"]["methods"][method]["rms"]
        metrics["rms_q_s"][method] = payload["table4"]["q_s"]["methods"][method]["rms"]
        metrics["mean_settling_s"][method] = payload["settling"]["methods"][method]["mean_settling_s"]
    return {"choice": choice, "value": value, "n_seeds": mc.n_seeds, "source": source,
            "band": payload["settling"]["band"], "metrics": metrics,
            "settling_difference": payload["settling"]["differences"].get("SANFIS_minus_ANFIS"),
            "verdicts": {k: verdicts.get(k) for k in AFFECTED_CLAIMS}}
