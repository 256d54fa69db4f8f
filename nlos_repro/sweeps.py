"""Sweeps as independent tasks: sensitivity to the open choices, and Remark 1's complexity.

Every task is a pure function of its arguments (configuration changes and a seed), so the
tasks can run in any order and on any worker, and give the same numbers serially, on every
local core (joblib's ``loky`` backend) or on a Dask cluster (joblib's ``dask`` backend)::

    from dask.distributed import Client, LocalCluster      # or Client("tcp://scheduler:8786")
    client = Client(LocalCluster(n_workers=2, threads_per_worker=1))
    rows = run_tasks(sensitivity_task, tasks, backend="dask")

The particle-filter sweep (:func:`pf_sweep`, issue 10 item 6) crosses the sigma_v readings of
:mod:`nlos_repro.readings` with the state model, the particle count and the kernel bandwidth,
and :func:`closest_pf_setting` answers "which setting gives the paper's 3.0207";
:func:`pf_bandwidth_study` and :func:`hybrid_divergence_study` hold the evidence for the
configured kernel bandwidth (see :mod:`nlos_repro.estimators.particle`).

:func:`run_tasks` is the only place that knows about parallelism. Timings (Remark 1) must run
serially (``backend="sequential"``): parallel tasks compete for the cores.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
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
    "pf_sweep_tasks",
    "pf_sweep_task",
    "pf_sweep",
    "closest_pf_setting",
    "pf_bandwidth_study",
    "hybrid_divergence_study",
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
    design = _smoothing_design(cfg, ts, design_filters)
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
        ``repeats``), ``n_lmis``, ``rho``, ``share_gains``, and the machine-independent size
        of the SDP: ``lmi_rows`` (sum of the LMI block sizes: ``n_lmis`` blocks of
        2n + nv + nz and P > 0 of n), ``n_vars`` (scalar decision variables: P, rho and the
        gains Y) and ``ipm_cost`` (the dense interior-point estimate of one iteration for m
        variables and blocks s_k: forming the Schur complement, m^2 sum s_k^2 + m sum s_k^3,
        and factoring it, m^3).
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
    ts = _ts_model(cfg.local_model, xp, yp, tp, build_ts_model)   # one per rule grid (it does not depend on d)
    fs = filter_system(cfg, ts)
    best, res = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        res = design_theorem1(fs.A_bar, fs.H_bar, list(fs.C_bar), cfg.filter_Q(), share_gains=share_gains)
        best = min(best, time.perf_counter() - start)
    n, nv = fs.H_bar.shape
    nz = fs.C_bar[0].shape[0]
    blocks = [2 * n + nv + nz] * res.n_lmis + [n]
    m = n * (n + 1) // 2 + 1 + res.n_gains * n * nz
    cost = m ** 2 * sum(b ** 2 for b in blocks) + m * sum(b ** 3 for b in blocks) + m ** 3
    return {"n_rules": n_rules, "d": d, "xi": 2 * (3 + 3 * (d + 1)), "seconds": best, "n_lmis": res.n_lmis,
            "rho": res.rho, "share_gains": str(share_gains), "verified": res.verification.passed,
            "lmi_rows": int(sum(blocks)), "n_vars": int(m), "ipm_cost": float(cost)}


def fit_complexity(rows, quantity="seconds"):
    """Least-squares fit of log(q) = log(k) + p log(xi^6 J) over the rows.

    Parameters
    ----------
    rows : list of dict
        Results of :func:`complexity_task`.
    quantity : str, optional
        The cost fitted: ``"seconds"`` (wall time, machine-dependent) or a size of the SDP
        (``"ipm_cost"``, ``"lmi_rows"``, ``"n_vars"``; machine-independent).

    Returns
    -------
    dict
        ``k``, ``exponent`` p (1 if q grows like xi^6 J) and ``r2``.
    """
    x = np.log([r["xi"] ** 6 * r["n_rules"] for r in rows])
    y = np.log([r[quantity] for r in rows])
    A = np.vstack([np.ones_like(x), x]).T
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    r2 = 1 - resid @ resid / np.sum((y - y.mean()) ** 2)
    return {"k": float(np.exp(coef[0])), "exponent": float(coef[1]), "r2": float(r2)}


# ============================================================================ particle-filter sweep


def pf_sweep_tasks(cfg: SectionV | None = None, *, sigmas=None, kinds=("pose", "augmented"), filters=("PF",),
                   particles=(30, 100, 300, 1000), bandwidth_scales=(1.0, 0.3), roughening=(True, False),
                   n_runs=5, seed=None):
    """The settings of the particle-filter sweep: noise reading x state model x filter x settings.

    The readings are those of :func:`nlos_repro.readings.noise_readings` (sigma_v per position
    axis, default :data:`nlos_repro.readings.SIGMA_V_READINGS`, with the configured NLOS);
    every setting of one reading runs on the same scenario (seed ``seed + k`` for the k-th
    reading). Without roughening the bandwidth does not matter: one task, ``bandwidth_scale``
    0.

    Parameters
    ----------
    cfg : SectionV, optional
    sigmas : sequence of float, optional
        sigma_v readings (m per step).
    kinds : sequence of {"pose", "augmented"}
    filters : sequence of {"PF", "PF/FIR"}
        Regularized PF and/or the hybrid PF/FIR.
    particles : sequence of int
    bandwidth_scales : sequence of float
        Factors on Musso's bandwidth (with roughening).
    roughening : sequence of bool
    n_runs : int
        Monte Carlo runs per task.
    seed : int, optional
        Default ``cfg.seed``.

    Returns
    -------
    list of dict
        Keyword arguments of :func:`pf_sweep_task`.
    """
    from .readings import SIGMA_V_READINGS, noise_readings

    cfg = SectionV() if cfg is None else cfg
    sigmas = SIGMA_V_READINGS if sigmas is None else tuple(sigmas)
    seed = cfg.seed if seed is None else int(seed)
    for name in filters:
        if name not in ("PF", "PF/FIR"):
            raise ValueError(f"filters: unknown filter {name!r} (expected 'PF' or 'PF/FIR')")
    for kind in kinds:
        if kind not in ("pose", "augmented"):
            raise ValueError(f"kinds: unknown state model {kind!r}")
    if int(n_runs) != n_runs or n_runs < 2:
        raise ValueError(f"n_runs: need an integer >= 2 for an interval, got {n_runs!r}")
    default = SectionV()
    base = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)
            if getattr(cfg, f.name) != getattr(default, f.name)}  # the task rebuilds cfg from SectionV()
    settings = [(True, float(h)) for h in bandwidth_scales if True in roughening]
    if False in roughening:
        settings.append((False, 0.0))
    tasks = []
    for k, (label, changes) in enumerate(noise_readings(cfg, sigmas, nlos=(1.0,))):
        for kind in kinds:
            for name in filters:
                for n_p in particles:
                    for regularize, h in settings:
                        tasks.append({"reading": label, "changes": {**base, **changes}, "kind": kind, "filter": name,
                                      "n_particles": int(n_p), "regularize": regularize, "bandwidth_scale": h,
                                      "n_runs": int(n_runs), "scenario_seed": seed + k, "filter_seed": seed + 1000 + k})
    return tasks


def pf_sweep_task(reading, changes, kind, filter, n_particles, regularize, bandwidth_scale, n_runs, scenario_seed,
                  filter_seed):
    """Average localization error (62) of one particle-filter setting under one noise reading.

    Returns
    -------
    list of dict
        Two tidy rows, ``estimate`` = ``"filtered"`` and ``"predicted"``, each with the setting
        (``reading``, ``sigma_v``, ``model``, ``filter``, ``particles``, ``roughening``,
        ``bandwidth_scale``), the mean over runs of (62) (t = 1..T) with its 95 % t-interval
        (``mean_error``, ``low``, ``high``), the RMSE over runs and steps (``rmse``), the mean
        effective sample size (``mean_ess``), the FIR resets per run (``resets_per_run``, PF/FIR
        only), the paper's PF value (``paper_value``) and ``distance`` = |mean_error - paper_value|.
    """
    from repro_core.stats import t_interval

    from .estimators.particle import configured_particle_filter
    from .localization import baseline_model
    from .paper import CLAIMS
    from .scenario import simulate_localization

    paper = CLAIMS["avgerr_pf"].value
    cfg = dataclasses.replace(SectionV(), **changes)
    sc = _sweep_scenario(_hashable(changes), int(n_runs), int(scenario_seed), simulate_localization)
    flt = configured_particle_filter(cfg, baseline_model(cfg, kind), hybrid=(filter == "PF/FIR"),
                                     n_particles=n_particles, regularize=regularize,
                                     bandwidth_scale=bandwidth_scale if regularize else 1.0)
    est = flt.run(sc.measurements, sc.inputs, np.random.default_rng(filter_seed))
    rows = []
    for form in ("filtered", "predicted"):
        err = est.position_error(sc.states, predicted=(form == "predicted"))[:, 1:]
        ci = t_interval(err.mean(axis=1))
        rows.append({"reading": reading, "sigma_v": float(cfg.sigma_v[0]), "model": kind, "filter": filter,
                     "particles": int(n_particles), "roughening": bool(regularize),
                     "bandwidth_scale": float(bandwidth_scale), "estimate": form, "n_runs": int(n_runs),
                     "mean_error": ci.mean, "low": ci.low, "high": ci.high,
                     "rmse": float(np.sqrt(np.mean(err**2))), "mean_ess": float(est.ess.mean()),
                     "resets_per_run": None if est.recovered is None else float(est.recovered.sum(axis=1).mean()),
                     "paper_value": paper, "distance": abs(ci.mean - paper)})
    return rows


def pf_sweep(cfg: SectionV | None = None, *, backend="sequential", n_jobs=1, **grid):
    """Run the particle-filter sweep: :func:`pf_sweep_task` over :func:`pf_sweep_tasks`.

    Parameters
    ----------
    cfg : SectionV, optional
    backend, n_jobs
        Passed to :func:`run_tasks` (the rows do not depend on them).
    **grid
        Keyword arguments of :func:`pf_sweep_tasks` (``sigmas``, ``kinds``, ``filters``,
        ``particles``, ``bandwidth_scales``, ``roughening``, ``n_runs``, ``seed``).

    Returns
    -------
    list of dict
        The tidy rows of every task, in task order (ready for ``pandas.DataFrame``).
    """
    tasks = pf_sweep_tasks(cfg, **grid)
    return [row for rows in run_tasks(pf_sweep_task, tasks, backend=backend, n_jobs=n_jobs) for row in rows]


def closest_pf_setting(rows, value=None):
    """The sweep row whose mean error (62) is closest to the paper's PF value 3.0207.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`pf_sweep`.
    value : float, optional
        Target (default: the paper's value, ``rows[i]["paper_value"]``).

    Returns
    -------
    dict
        The closest row, with ``inside_interval``: whether the target lies in its 95 % interval.

    Notes
    -----
    On the default grid (:func:`pf_sweep` with ``n_runs=5``, seed ``cfg.seed``, 2026-12-15)
    the closest setting was the bias-augmented PF with Musso's bandwidth (factor 1), 300
    particles, sigma_v = 0.3 m/step, one-step prediction: 2.973 m [2.098, 3.848] (filtered
    2.938 m). Only the augmented PF with Musso's h at sigma_v <= 0.3 came near or above 3 m
    (2.69 to 5.65 m, with wide intervals: it loses track in some runs); every pose-model PF lay
    between 0.67 and 1.62 m and every augmented PF with factor 0.3 or without jitter between
    0.52 and 1.65 m. The hybrid PF/FIR (``filters=("PF/FIR",)``, 100 and 1000
    particles) came closest at sigma_v = 0.1 with Musso's h and 1000 particles: 2.683 m
    filtered. A 20-run check of the augmented PF with Musso's h (sigma_v 1, 0.3, 0.1; 300 and
    1000 particles; filtered / predicted) gave 0.94 / 1.58 and 1.25 / 1.80 m at sigma_v = 1,
    2.52 / 2.57 m [2.33, 2.80] and 4.27 / 4.28 m at 0.3, 3.58 / 3.58 m [1.82, 5.33] and
    5.40 / 5.40 m at 0.1: values near 3 m come only from this mistuned filter losing track in
    some runs, and move by metres with the setting.
    """
    rows = list(rows)
    if not rows:
        raise ValueError("rows: empty sweep")
    target = rows[0]["paper_value"] if value is None else float(value)
    best = min(rows, key=lambda r: abs(r["mean_error"] - target))
    return {**best, "target": target, "distance": abs(best["mean_error"] - target),
            "inside_interval": bool(best["low"] <= target <= best["high"])}


def pf_bandwidth_study(cfg: SectionV | None = None, *, n_runs=10, seed=None, scales=(1.0, 0.3, 0.0),
                       n_particles=None):
    """Augmented-model PF against the augmented PCRLB for several kernel bandwidths.

    Two data sets of the same true trajectories: the scenario's NLOS episodes (the bias is not
    the smoothing model (8), so the augmented PCRLB is not a bound for it, only a reference),
    and a bias drawn from (8) itself with the baseline's q_s (the model is exact and the PCRLB
    is the bound). The EKF on the same model is the reference filter.

    Parameters
    ----------
    cfg : SectionV, optional
    n_runs : int
    seed : int, optional
        Default ``cfg.seed``; scenario, bias and particle-filter generators derive from it.
    scales : sequence of float
        Factors on Musso's bandwidth (0: no jitter).
    n_particles : int, optional
        Default ``cfg.pf_particles``.

    Returns
    -------
    list of dict
        ``data``, ``filter``, ``bandwidth_scale`` (None for the EKF), ``rmse`` (over runs and
        t = 1..T, filtered), ``worst_run_rmse``, ``pcrlb_rmse`` (time average of the filtered
        bound), ``ratio`` = rmse / pcrlb_rmse, ``mean_ess``.
    """
    from .estimators.bounds import posterior_crlb
    from .estimators.kalman import ExtendedKalmanFilter
    from .estimators.particle import configured_particle_filter
    from .localization import baseline_model
    from .readings import smoothing_model_scenario
    from .scenario import simulate_localization

    cfg = SectionV() if cfg is None else cfg
    seed = cfg.seed if seed is None else int(seed)
    model = baseline_model(cfg, "augmented")
    data = {"scenario NLOS episodes": simulate_localization(cfg, n_runs, np.random.default_rng(seed)),
            "bias drawn from (8)": smoothing_model_scenario(cfg, model, n_runs, np.random.default_rng(seed),
                                                            np.random.default_rng(seed + 1))}
    rows = []
    for label, sc in data.items():   # each data set has its own true paths (the robot is steered by its estimate)
        bound = posterior_crlb(model, sc.states, sc.inputs).average_position_rmse()
        runs = [("EKF", None, ExtendedKalmanFilter(model).run(sc.measurements, sc.inputs))]
        for h in scales:
            flt = configured_particle_filter(cfg, model, n_particles=n_particles, bandwidth_scale=float(h),
                                             regularize=h > 0)
            runs.append(("PF", float(h), flt.run(sc.measurements, sc.inputs, np.random.default_rng(seed + 2))))
        for name, h, est in runs:
            err = est.position_error(sc.states)[:, 1:]
            rmse = float(np.sqrt(np.mean(err**2)))
            rows.append({"data": label, "filter": name, "bandwidth_scale": h, "rmse": rmse,
                         "worst_run_rmse": float(np.sqrt(np.mean(err**2, axis=1)).max()), "pcrlb_rmse": bound,
                         "ratio": rmse / bound, "mean_ess": None if est.ess is None else float(est.ess.mean())})
    return rows


def hybrid_divergence_study(cfg: SectionV | None = None, *, n_runs=20, seed=None, scales=(1.0, 0.3),
                            n_particles=None, large_error=3.0):
    """Where and why the hybrid PF/FIR on the augmented model loses track, per kernel bandwidth.

    Runs :class:`~nlos_repro.estimators.particle.HybridParticleFIRFilter` on the augmented model
    over the configured scenario and locates the large errors: which runs, at which steps,
    whether inside NLOS episodes, how wrong the estimated bias s(t) is there, and how often the
    FIR recovery fired.

    Returns
    -------
    list of dict
        One row per factor: ``bandwidth_scale``, ``rmse``, ``run_rmse`` (list, per run),
        ``worst_run``, ``first_large_error_step`` (per run, None if E_r stays below
        ``large_error`` m), ``share_large_in_nlos`` (fraction of the steps with
        E_r > ``large_error`` at which some receiver is in NLOS), ``bias_error_nlos`` and
        ``bias_error_los`` (mean norm of s_hat(t) - s(t), ns, over NLOS / LOS steps),
        ``resets_per_run`` and ``reset_steps`` (per run).
    """
    from .estimators.particle import configured_particle_filter
    from .localization import baseline_model
    from .scenario import simulate_localization

    cfg = SectionV() if cfg is None else cfg
    seed = cfg.seed if seed is None else int(seed)
    model = baseline_model(cfg, "augmented")
    sc = simulate_localization(cfg, n_runs, np.random.default_rng(seed))
    in_nlos = np.linalg.norm(sc.sensor_bias, axis=-1) > 1e-9  # (T+1,)
    rows = []
    for h in scales:
        flt = configured_particle_filter(cfg, model, hybrid=True, n_particles=n_particles,
                                         bandwidth_scale=float(h), regularize=h > 0)
        est = flt.run(sc.measurements, sc.inputs, np.random.default_rng(seed + 2))
        err = est.position_error(sc.states)
        per_run = np.sqrt(np.mean(err[:, 1:] ** 2, axis=1))
        large = err[:, 1:] > large_error
        first = [int(np.argmax(r)) + 1 if r.any() else None for r in large]
        bias_err = np.linalg.norm(est.states[..., model.bias_slice][..., :3] - sc.sensor_bias, axis=-1)[:, 1:]
        nl = in_nlos[1:]
        rows.append({"bandwidth_scale": float(h), "rmse": float(np.sqrt(np.mean(err[:, 1:] ** 2))),
                     "run_rmse": per_run.tolist(), "worst_run": int(np.argmax(per_run)),
                     "first_large_error_step": first,
                     "share_large_in_nlos": float(large[:, nl].sum() / max(large.sum(), 1)),
                     "bias_error_nlos": float(bias_err[:, nl].mean()), "bias_error_los": float(bias_err[:, ~nl].mean()),
                     "resets_per_run": float(est.recovered.sum(axis=1).mean()),
                     "reset_steps": [np.flatnonzero(r).tolist() for r in est.recovered]})
    return rows


# ============================================================================ helpers

#: Theorem 1 designs of this process, by the matrices they are solved for (see :func:`_smoothing_design`).
_DESIGNS: dict = {}


def _smoothing_design(cfg, ts, design_filters):
    """The Theorem 1 design with the smoothing model, solved once per process for the same problem.

    Most alternatives of :func:`sensitivity_tasks` (reference, NLOS shapes, particle count, noise
    readings) leave the design problem as it is; the design is keyed by the bytes and shapes of
    A_bar, H_bar, C_bar and Q, so the same problem is not solved again by the same worker (the
    solution is the same: the solver is deterministic).
    """
    from .augmented import filter_system

    fs = filter_system(cfg, ts)
    arrays = (fs.A_bar, fs.H_bar, *fs.C_bar, cfg.filter_Q())
    digest = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a, dtype=float)
        digest.update(repr(a.shape).encode())
        digest.update(a.tobytes())
    key = digest.hexdigest()
    if key not in _DESIGNS:
        if len(_DESIGNS) >= 32:
            _DESIGNS.clear()
        _DESIGNS[key] = design_filters(cfg, ts, include_pose_only=False)["smoothing"]
    return _DESIGNS[key]


def _hashable(value):
    """A dict of configuration changes (values: numbers, strings, nested tuples) as a hashable key."""
    if isinstance(value, dict):
        return tuple(sorted((k, _hashable(v)) for k, v in value.items()))
    if isinstance(value, list | tuple):
        return tuple(_hashable(v) for v in value)
    return value


@functools.lru_cache(maxsize=8)
def _sweep_scenario(changes, n_runs, seed, simulate):
    """The scenario of one reading of the particle-filter sweep, simulated once for all its settings.

    Every setting of a reading runs on the same scenario (:func:`pf_sweep_tasks`); the filters
    do not modify it.
    """
    cfg = dataclasses.replace(SectionV(), **{k: v for k, v in changes})
    return simulate(cfg, n_runs, np.random.default_rng(seed))


@functools.lru_cache(maxsize=8)
def _ts_model(local_model, x_points, y_points, theta_points_deg, build):
    """The T-S model of one rule grid of :func:`complexity_task` (it reads only the grid and the local model)."""
    cfg = dataclasses.replace(SectionV(), local_model=local_model, x_points=x_points, y_points=y_points,
                              theta_points_deg=theta_points_deg)
    return build(cfg, n_grid=61)
