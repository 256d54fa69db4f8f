"""Sweeps as independent tasks: sensitivity to the open choices, and Remark 1's complexity.

Every task is a pure function of its arguments (configuration changes and a seed), so the
tasks can run in any order and on any worker, and give the same numbers serially, on every
local core (joblib's ``loky`` backend) or on a Dask cluster (joblib's ``dask`` backend)::

    from dask.distributed import Client, LocalCluster      # or Client("tcp://scheduler:8786")
    client = Client(LocalCluster(n_workers=2, threads_per_worker=1))
    rows = run_tasks(sensitivity_task, tasks, backend="dask")

:func:`run_tasks` is the only place that knows about parallelism. Timings (Remark 1) must run
serially (``backend="sequential"``): parallel tasks compete for the cores.
"""

from __future__ import annotations

import dataclasses
import time

import joblib
import numpy as np

from .config import SectionV

__all__ = [
    "BACKENDS",
    "run_tasks",
    "sensitivity_tasks",
    "sensitivity_task",
    "complexity_task",
    "fit_complexity",
]

BACKENDS = ("sequential", "loky", "dask")


def run_tasks(func, tasks, *, backend="loky", n_jobs=-1):
    """Evaluate ``func(**task)`` for every task; results in the order of ``tasks``.

    Parameters
    ----------
    func : callable
        A module-level function (picklable) of keyword arguments.
    tasks : sequence of dict
    backend : {"sequential", "loky", "dask"}
        ``"dask"`` needs a running :class:`dask.distributed.Client` in this process.
    n_jobs : int
        Workers for ``"loky"`` (-1: every core).

    Returns
    -------
    list
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: must be one of {BACKENDS}, got {backend!r}")
    tasks = list(tasks)
    if backend == "sequential":
        return [func(**t) for t in tasks]
    if backend == "dask":
        with joblib.parallel_backend("dask"):
            return joblib.Parallel()(joblib.delayed(func)(**t) for t in tasks)
    return joblib.Parallel(n_jobs=n_jobs, backend="loky")(joblib.delayed(func)(**t) for t in tasks)


def sensitivity_tasks(cfg: SectionV | None = None):
    """The open choices that move the localization results, each with alternatives.

    Returns
    -------
    list of dict
        ``{"choice": name, "label": value label, "changes": {field: value}}``; the first
        entry of every choice is the value used.
    """
    cfg = SectionV() if cfg is None else cfg
    out = []

    def add(choice, label, **changes):
        out.append({"choice": choice, "label": label, "changes": changes})

    add("used configuration", "as configured")
    for s in (0.9, 0.99):
        add("bias-model coefficient scale", f"{s:g}", coefficient_scale=s)
    for q in (0.001, 0.1):
        add("Q of Theorem 1 (weight on S)", f"{q:g}", filter_q_bias=q)
    for c in ("cell_lsq", "shifted_jacobian"):
        add("local model construction", c, local_model=c)
    add("reference trajectory", "radius 30 m", reference_radius=30.0)
    add("reference trajectory", "period 200 s", reference_period=200.0)
    add("NLOS bias shapes", "no NLOS", nlos_episodes=())
    add("NLOS bias shapes", "excess paths x2", nlos_episodes=tuple((r, a, b, 2 * e) for r, a, b, e in cfg.nlos_episodes))
    add("particle count", "100", pf_particles=100)
    add("heading unit", "sigma = 1 rad", sigma_v=(1.0, 1.0, 1.0), sigma_n=(1.0, 1.0, 1.0, 1.0))
    add("heading operating points", "paper (275, 375, 450) deg", theta_points_deg=(275.0, 375.0, 450.0))
    grid = (-50.0, -25.0, 0.0, 25.0, 50.0)
    add("T-S partition (x, y operating points)", "5 x 5 (75 rules)", x_points=grid, y_points=grid)
    add("Q of Theorem 1 (weight on X)", "0.1", filter_q_pose=0.1)
    add("process noise reading", "sigma_v = 0.1 m/step", sigma_v=(0.1, 0.1, cfg.sigma_v[2]))
    return out


def sensitivity_task(choice, label, changes, n_runs, n_particles, seed):
    """Headline localization numbers under one alternative configuration.

    Returns
    -------
    dict
        ``rho`` (Theorem 1, smoothing model), the average localization error (62) over the
        runs (mean and 95 % interval) of the proposed filter (predicted), the EKF (pose
        model, filtered) and the particle filter (pose model, filtered), and the verdict on
        the paper's 0.2874.
    """
    from repro_core.stats import t_interval

    from .fuzzy import build_ts_model
    from .estimators.bounds import posterior_crlb
    from .localization import baseline_model, design_filters, run_baselines, run_hinf
    from .metrics import average_localization_error
    from .paper import CLAIMS
    from .scenario import simulate_localization

    paper_value = CLAIMS["avgerr_proposed"].value

    cfg = dataclasses.replace(SectionV(), **changes)
    ts = build_ts_model(cfg)
    design = design_filters(cfg, ts, include_pose_only=False)["smoothing"]
    sc = simulate_localization(cfg, n_runs, np.random.default_rng(seed))
    hinf = run_hinf(cfg, design, ts, sc).predicted[..., design.system.pose_slice]
    particles = n_particles if "pf_particles" not in changes else cfg.pf_particles
    base = run_baselines(cfg, sc, np.random.default_rng(seed + 1), filters=("EKF", "PF"), kinds=("pose",),
                         n_particles=particles)
    bound = posterior_crlb(baseline_model(cfg, "pose"), sc.states, sc.inputs)
    prop = t_interval(average_localization_error(sc.states, hinf))
    ekf = t_interval(average_localization_error(sc.states, base[("EKF", "pose")].states))
    pf = t_interval(average_localization_error(sc.states, base[("PF", "pose")].states))
    return {"choice": choice, "label": label, "rho": design.result.rho, "verified": design.result.verification.passed,
            "proposed": prop.as_dict(), "ekf": ekf.as_dict(), "pf": pf.as_dict(), "pf_particles": particles,
            "pcrlb_predicted_mean_error": bound.average_gaussian_mean_error(predicted=True),
            "verdict_0.2874": "reproduced" if prop.low <= paper_value <= prop.high else "not reproduced",
            "verdict_90pct": "reproduced" if prop.mean <= 0.2 * pf.mean else "not reproduced"}


def complexity_task(n_rules, d, share_gains, repeats=1):
    """Wall time of one Theorem 1 design with J rules and smoothing order d (Remark 1).

    J is 1, 3, 9 or 27 (operating points per premise: 1x1x1, 1x1x3, 3x3x1, 3x3x3). The
    coefficients are the paper's pattern for order d (decreasing, summing to 0.95).

    Returns
    -------
    dict
        ``n_rules``, ``d``, ``xi`` = 2(3 + 3(d+1)) (Remark 1), ``seconds`` (best of
        ``repeats``), ``n_lmis``, ``rho``, ``share_gains``.
    """
    from .augmented import filter_system
    from .fuzzy import build_ts_model
    from .lmi.theorem1 import design_theorem1

    grids = {1: ((10.0,), (10.0,), (90.0,)), 3: ((10.0,), (10.0,), (90.0, 210.0, 330.0)),
             9: ((-50.0, 10.0, 50.0), (-50.0, 10.0, 50.0), (90.0,)),
             27: ((-50.0, 10.0, 50.0), (-50.0, 10.0, 50.0), (90.0, 210.0, 330.0))}
    if n_rules not in grids:
        raise ValueError(f"n_rules: must be one of {sorted(grids)}, got {n_rules!r}")
    weights = np.arange(d + 1, 0, -1, dtype=float)
    coeffs = tuple(weights / weights.sum())
    xp, yp, tp = grids[n_rules]
    cfg = dataclasses.replace(SectionV(), d=d, a_paper=coeffs, x_points=xp, y_points=yp, theta_points_deg=tp)
    ts = build_ts_model(cfg, n_grid=61)
    fs = filter_system(cfg, ts)
    best, res = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        res = design_theorem1(fs.A_bar, fs.H_bar, list(fs.C_bar), cfg.filter_Q(), share_gains=share_gains)
        best = min(best, time.perf_counter() - start)
    return {"n_rules": n_rules, "d": d, "xi": 2 * (3 + 3 * (d + 1)), "seconds": best, "n_lmis": res.n_lmis,
            "rho": res.rho, "share_gains": str(share_gains), "verified": res.verification.passed}


def fit_complexity(rows):
    """Least-squares fit of log(time) = log(k) + p log(xi^6 J) over the rows.

    Returns
    -------
    dict
        ``k``, ``exponent`` p (1 if the time grows like xi^6 J) and ``r2``.
    """
    x = np.log([r["xi"] ** 6 * r["n_rules"] for r in rows])
    y = np.log([r["seconds"] for r in rows])
    A = np.vstack([np.ones_like(x), x]).T
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    r2 = 1 - resid @ resid / np.sum((y - y.mean()) ** 2)
    return {"k": float(np.exp(coef[0])), "exponent": float(coef[1]), "r2": float(r2)}
