"""The localization study of Section V: Theorem 1 designs, filter runs, H-infinity checks.

The notebook ``02_localization_filter`` reads like the paper's steps; the work is here:

* :func:`design_filters` solves Theorem 1 (23) for the augmented system (11) and for the
  same T-S model without the smoothing model (the "conventional" filter);
* :func:`initial_estimate`, :func:`run_hinf` run the fuzzy filter (15) on a scenario;
* :func:`error_disturbances` stacks the disturbance [v_bar(t); n(t)] = [s~(t+1); v(t); n(t)]
  that drives the error equation (18);
* :func:`energy_ratio_fuzzy_plant` checks (19) where Theorem 1 applies exactly (the plant is
  the fuzzy model (11) itself and the premise variables are measurable, as the paper
  assumes), and :func:`energy_ratio_nonlinear_plant` on the nonlinear plant (6) with the
  premises evaluated at the estimate;
* :func:`sample_table` gives estimates at sample times (Table 1);
* :func:`run_baselines` runs the Bayesian baselines, the NLOS-robust localizers and the two
  genies told the NLOS episodes (:data:`TOLD_FILTERS`); :func:`bound_rows` gives every bound
  of the study (bias-free PCRLB, the valid told-episodes bound of
  :mod:`nlos_repro.estimators.told`, the bound with the NLOS receivers discarded) in one form,
  the root of the mean square error pooled over t = 1..T, which :func:`monte_carlo_table`
  divides the filters' pooled RMSE by; :func:`valid_bound_check` tests that no filter falls
  below the valid bound beyond Monte Carlo error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from repro_core.stats import rmse

from .augmented import FilterSystem, filter_system, pose_only_system
from .config import SectionV
from .estimators.hinf_fuzzy import FilterRun, FuzzyHinfFilter
from .estimators.kalman import (ExtendedKalmanFilter, LocalizationModel, NLOSAwareExtendedKalmanFilter,
                                UnscentedKalmanFilter)
from .estimators.particle import configured_particle_filter
from .estimators.glr import WindowGLRLocalizer
from .estimators.robust import (GatedExtendedKalmanFilter, InteractingMultipleModelFilter, NLOSSwitchingModel,
                                RaoBlackwellizedParticleFilter)
from .estimators.told import ToldEpisodesExtendedKalmanFilter, episode_design, excess_prior
from .fuzzy import TSModel
from .lmi.theorem1 import Theorem1Result, design_theorem1
from .estimators.bounds import posterior_crlb
from .estimators.told import pooled_bound_rmse, told_episodes_crlb
from .scenario import Scenario, nlos_directions
from .smoothing import extrapolation_error, lagged_stack

__all__ = [
    "FilterDesign",
    "design_filters",
    "initial_estimate",
    "run_hinf",
    "error_disturbances",
    "energy_ratio_fuzzy_plant",
    "energy_ratio_nonlinear_plant",
    "sample_table",
    "true_augmented_state",
    "baseline_model",
    "run_baselines",
    "pose_errors",
    "TOLD_FILTERS",
    "is_told",
    "told_episodes_filter",
    "monte_carlo_table",
    "filters_and_bounds",
    "bound_rows",
    "valid_bound_check",
    "BOUND_KEYS",
]

#: Filters told the NLOS episodes (genie references, not methods a localizer could run): the
#: EKF told the NLOS set at every step that discards those receivers' TDOAs (excess free), and
#: the EKF told each episode's receiver and timing with its excess an unknown constant.
TOLD_FILTERS = ("NLOS-discarding EKF", "told-episodes EKF")


def is_told(label: str) -> bool:
    """Whether a filter label (e.g. ``"told-episodes EKF pose (filtered)"``) names a filter told the episodes."""
    return any(str(label).startswith(name) for name in TOLD_FILTERS)


@dataclass(frozen=True)
class FilterDesign:
    """A Theorem 1 design together with the system it was designed for."""

    name: str
    system: FilterSystem
    Q: np.ndarray
    result: Theorem1Result

    @property
    def gains(self) -> np.ndarray:
        """L_i stacked: (J, n, 4)."""
        return np.stack(self.result.L)

    def to_payload(self) -> dict:
        """Everything needed to re-check (22) outside the package, for ``theorem1.json``
        (schema in ``report/README.md``; no wall-clock times)."""
        res, v = self.result, self.result.verification
        return {
            "rho": res.rho, "Q": self.Q, "P": res.P, "A_bar": self.system.A_bar, "H_bar": self.system.H_bar,
            "C_bar": list(self.system.C_bar), "L": list(res.L), "pairs": res.pairs, "solver": res.solver,
            "status": res.status, "share_gains": res.share_gains, "n_lmis": res.n_lmis,
            "verification": {"passed": v.passed, "worst_relative": v.worst_rel, "rtol": v.rtol,
                             "worst_pair": list(v.worst_pair), "block_max_eig": v.block_max_eig},
        }


def design_filters(cfg: SectionV, ts: TSModel, *, pairs="all", solver=None, include_pose_only=True):
    """Theorem 1 designs for the filter with and without the smoothing model.

    Parameters
    ----------
    cfg : SectionV
        Coefficients and the weight Q (``filter_Q``; the pose-only design weights the pose
        with ``filter_q_pose``).
    ts : TSModel
    pairs : {"all", "relaxed"}
    solver : str, optional
        Passed to :func:`~nlos_repro.lmi.theorem1.design_theorem1`.
    include_pose_only : bool
        Also design the filter without the smoothing model.

    Returns
    -------
    dict of FilterDesign
        ``"smoothing"`` and (optionally) ``"no_smoothing"``.
    """
    out = {}
    fs = filter_system(cfg, ts)
    Q = cfg.filter_Q()
    out["smoothing"] = FilterDesign("smoothing", fs, Q,
                                    design_theorem1(fs.A_bar, fs.H_bar, list(fs.C_bar), Q, pairs=pairs, solver=solver))
    if include_pose_only:
        ps = pose_only_system(cfg, ts)
        Qp = cfg.filter_q_pose * np.eye(3)
        out["no_smoothing"] = FilterDesign("no_smoothing", ps, Qp,
                                           design_theorem1(ps.A_bar, ps.H_bar, list(ps.C_bar), Qp, pairs=pairs, solver=solver))
    return out


def initial_estimate(cfg: SectionV, system: FilterSystem, pose=None):
    """X_hat(0): zero bias states and the pose ``cfg.x0_hat`` (or ``pose``)."""
    x = np.zeros(system.n_states)
    x[system.pose_slice] = cfg.x0_hat if pose is None else pose
    return x


def run_hinf(cfg: SectionV, design: FilterDesign, ts: TSModel, sc: Scenario, *, premise="estimate", x0_hat=None) -> FilterRun:
    """Run the fuzzy filter (15) of ``design`` on every run of a scenario."""
    filt = FuzzyHinfFilter(design.system, ts, design.gains, premise=premise)
    x0 = initial_estimate(cfg, design.system) if x0_hat is None else x0_hat
    return filt.run(sc.measurements, sc.inputs, x0)


def true_augmented_state(cfg: SectionV, system: FilterSystem, sc: Scenario):
    """The true X_bar(t) = [S(t); X(t)] of a scenario (bias lags before t = 0 are zero).

    Returns
    -------
    numpy.ndarray, shape (R, T+1, n)
    """
    R, T1, _ = sc.states.shape
    out = np.zeros((R, T1, system.n_states))
    out[:, :, system.pose_slice] = sc.states
    if system.d is not None:
        out[:, :, system.bias_slice] = lagged_stack(sc.sensor_bias, system.d)
    return out


def error_disturbances(cfg: SectionV, system: FilterSystem, sc: Scenario):
    """The disturbance [v_bar(t); n(t)] of (18): [s~(t+1); v(t); n(t)] (t = 0..T).

    s~(t+1) = s(t+1) - sum_i a_i s(t-i) is computed from the scenario's bias signal (zero
    history before t = 0). Without a bias model the stack is [v(t); n(t)]. At t = T the
    terms that belong to t+1 are zero.

    Returns
    -------
    numpy.ndarray, shape (R, T+1, n_v + 4)
    """
    R, T1, _ = sc.states.shape
    parts = []
    if system.d is not None:
        s_tilde = np.zeros((T1, 3))
        s_tilde[: T1 - 1] = extrapolation_error(sc.sensor_bias, cfg.a, zero_history=True)  # s~(t+1), t = 0..T-1
        parts.append(np.broadcast_to(s_tilde, (R, T1, 3)))
    v = np.zeros((R, T1, 3))
    v[:, : T1 - 1] = sc.disturbance
    parts += [v, sc.noise]
    return np.concatenate(parts, axis=-1)


def energy_ratio_fuzzy_plant(cfg: SectionV, design: FilterDesign, ts: TSModel, sc: Scenario):
    """Energy ratio (19) where Theorem 1 applies exactly.

    The plant is the fuzzy model (11) driven by the scenario's commands, bias and noises,
    with memberships of its own (true) pose; the filter (15) uses the same memberships
    (measurable premises) and starts from the true state (e(0) = 0). The error then obeys
    (18) exactly and the ratio must not exceed rho*.

    Returns
    -------
    numpy.ndarray, shape (R,)
    """
    from .metrics import energy_ratio

    sys = design.system
    w = error_disturbances(cfg, sys, sc)
    R, T1, _ = w.shape
    nv = sys.H_bar.shape[1]
    L = design.gains
    X = np.empty((R, T1, sys.n_states))
    Xh = np.empty_like(X)
    X[:, 0] = true_augmented_state(cfg, sys, sc)[:, 0]
    Xh[:, 0] = X[:, 0]
    for t in range(T1):
        alpha = ts.memberships(X[:, t, sys.pose_slice])
        Cx = np.einsum("rj,jkl,rl->rk", alpha, sys.C_bar, X[:, t]) + alpha @ sys.c_offset
        z = Cx + w[:, t, nv:]
        if t == T1 - 1:
            break
        Bu = np.einsum("rj,jkl,rl->rk", alpha, sys.B_bar, sc.inputs[:, t])
        X[:, t + 1] = X[:, t] @ sys.A_bar.T + Bu + w[:, t, :nv] @ sys.H_bar.T
        zh = np.einsum("rj,jkl,rl->rk", alpha, sys.C_bar, Xh[:, t]) + alpha @ sys.c_offset
        Xh[:, t + 1] = Xh[:, t] @ sys.A_bar.T + Bu + np.einsum("rj,jkl,rl->rk", alpha, L, z - zh)
    return energy_ratio(X - Xh, w, design.Q)


def energy_ratio_nonlinear_plant(cfg: SectionV, design: FilterDesign, ts: TSModel, sc: Scenario, *, premise="estimate"):
    """Energy ratio (19) on the nonlinear plant (6), filter started at the true state.

    Here the fuzzy approximation error of C(X) and the membership mismatch are extra,
    unmodelled disturbances, so the ratio may exceed rho*.

    Returns
    -------
    numpy.ndarray, shape (R,)
    """
    from .metrics import energy_ratio

    sys = design.system
    truth = true_augmented_state(cfg, sys, sc)
    run = FuzzyHinfFilter(sys, ts, design.gains, premise=premise).run(sc.measurements, sc.inputs, truth[:, 0])
    return energy_ratio(truth - run.predicted, error_disturbances(cfg, sys, sc), design.Q)


def sample_table(sc: Scenario, estimates: dict, times, run: int = 0) -> pd.DataFrame:
    """Estimated positions at sample times (the content of Table 1).

    Parameters
    ----------
    sc : Scenario
    estimates : dict
        ``{filter name: array (R, T+1, >=2) of (x, y, ...) estimates}``.
    times : sequence of int
        Sample indices t.
    run : int
        Which Monte Carlo run.
    """
    rows = []
    for t in times:
        row = {"t (s)": float(sc.timepts[t]), "x true": sc.states[run, t, 0], "y true": sc.states[run, t, 1]}
        for name, est in estimates.items():
            row[f"x {name}"] = est[run, t, 0]
            row[f"y {name}"] = est[run, t, 1]
            row[f"error {name}"] = float(np.hypot(est[run, t, 0] - sc.states[run, t, 0], est[run, t, 1] - sc.states[run, t, 1]))
        rows.append(row)
    return pd.DataFrame(rows)


def baseline_model(cfg: SectionV, kind: str) -> LocalizationModel:
    """State model of the Bayesian baselines: ``"pose"`` (biases ignored) or ``"augmented"``
    (the smoothing model (8) embedded), with the configuration's noise levels and tuning."""
    return LocalizationModel.from_config(cfg, kind, bias_process_std=cfg.bias_process_std,
                                         initial_pose_std=cfg.prior_pose_std)


def run_baselines(cfg: SectionV, sc: Scenario, rng: np.random.Generator, *, filters=("EKF", "UKF", "PF", "PF/FIR"),
                  kinds=("pose", "augmented"), n_particles=None):
    """Run the Bayesian baselines on a scenario.

    Parameters
    ----------
    cfg : SectionV
    sc : Scenario
    rng : numpy.random.Generator
        Drives the particle filters (one child generator per filter and model).
    filters : sequence of {"EKF", "UKF", "PF", "PF/FIR", "NLOS-discarding EKF", "told-episodes EKF", "IMM", "RBPF", "gated EKF", "GLR window"}
        The two genies (:data:`TOLD_FILTERS`, not methods a localizer could run):
        ``"NLOS-discarding EKF"`` is told the scenario's NLOS set at every step and discards
        those receivers (:class:`~nlos_repro.estimators.kalman.NLOSAwareExtendedKalmanFilter`);
        ``"told-episodes EKF"`` is told each episode's receiver and timing, its excess an
        unknown constant (:class:`~nlos_repro.estimators.told.ToldEpisodesExtendedKalmanFilter`),
        the filter that attains the valid bound. ``"IMM"``, ``"RBPF"`` and ``"gated EKF"`` are
        the NLOS-robust localizers of :mod:`nlos_repro.estimators.robust` and ``"GLR window"``
        the windowed GLR test of :mod:`nlos_repro.estimators.glr` (they detect NLOS
        themselves; pose model only).
    kinds : sequence of {"pose", "augmented"}
    n_particles : int, optional
        Overrides ``cfg.pf_particles`` (not ``cfg.rbpf_particles``).

    Returns
    -------
    dict
        ``{(filter, kind): FilterEstimates}``.
    """
    n_particles = cfg.pf_particles if n_particles is None else n_particles
    out = {}
    for kind in kinds:
        model = baseline_model(cfg, kind)
        for name in filters:
            if name == "EKF":
                est = ExtendedKalmanFilter(model).run(sc.measurements, sc.inputs)
            elif name == "UKF":
                est = UnscentedKalmanFilter(model).run(sc.measurements, sc.inputs)
            elif name == "PF":
                est = configured_particle_filter(cfg, model, n_particles=n_particles).run(sc.measurements, sc.inputs, rng)
            elif name == "NLOS-discarding EKF":
                est = NLOSAwareExtendedKalmanFilter(model, nlos_directions(cfg, sc.timepts)).run(sc.measurements, sc.inputs)
            elif name == "told-episodes EKF":
                if kind != "pose":
                    raise ValueError(f"kinds: {name!r} runs on the pose model only, got kind {kind!r}")
                est = told_episodes_filter(cfg, sc.timepts).run(sc.measurements, sc.inputs)
            elif name == "GLR window":
                if kind != "pose":
                    raise ValueError(f"kinds: {name!r} runs on the pose model only, got kind {kind!r}")
                est = WindowGLRLocalizer.from_config(cfg, model).run(sc.measurements, sc.inputs)
            elif name == "PF/FIR":
                est = configured_particle_filter(cfg, model, hybrid=True, n_particles=n_particles).run(
                    sc.measurements, sc.inputs, rng)
            elif name in ("IMM", "RBPF", "gated EKF"):
                if kind != "pose":
                    raise ValueError(f"kinds: {name!r} runs on the pose model only, got kind {kind!r}")
                if name == "gated EKF":
                    est = GatedExtendedKalmanFilter(model, cfg.gate_threshold, cfg.gate_window,
                                                    max_flagged=cfg.gate_max_flagged).run(sc.measurements, sc.inputs)
                elif name == "IMM":
                    est = InteractingMultipleModelFilter(NLOSSwitchingModel.from_config(cfg, model)).run(
                        sc.measurements, sc.inputs)
                else:
                    est = RaoBlackwellizedParticleFilter(NLOSSwitchingModel.from_config(cfg, model), cfg.rbpf_particles,
                                                         resample_threshold=cfg.pf_resample_threshold).run(
                        sc.measurements, sc.inputs, rng)
            else:
                raise ValueError(f"filters: unknown filter {name!r}")
            out[(name, kind)] = est
    return out


def pose_errors(sc: Scenario, hinf_runs: dict, baselines: dict):
    """E_r(t) of (62) for every filter, filtered and one-step predicted.

    Returns
    -------
    dict
        ``{label: array (R, T+1)}``; the H-infinity filters (15) are predictors only.
    """
    out = {}
    for name, (design, run) in hinf_runs.items():
        out[f"H-inf {name} (predicted)"] = np.hypot(*(sc.states[..., :2] - run.predicted[..., design.system.pose_slice][..., :2]).transpose(2, 0, 1))
    for (name, kind), est in baselines.items():
        out[f"{name} {kind} (filtered)"] = est.position_error(sc.states)
        out[f"{name} {kind} (predicted)"] = est.position_error(sc.states, predicted=True)
    return out


def told_episodes_filter(cfg: SectionV, timepts):
    """The told-episodes EKF of ``cfg.nlos_episodes`` on the pose model, prior from ``nlos_random_excess``."""
    mean, std = excess_prior(cfg)
    return ToldEpisodesExtendedKalmanFilter(baseline_model(cfg, "pose"),
                                            episode_design(cfg.nlos_episodes, timepts, cfg.c, cfg.nlos_ramp), mean, std)


#: Keys of the bound rows that :func:`monte_carlo_table` divides by (pooled form, see there).
BOUND_KEYS = {"bias-free": "PCRLB pose model", "valid (told episodes)": "told-episodes bound",
              "NLOS receivers discarded": "NLOS receivers discarded bound"}


def monte_carlo_table(errors, summaries, bounds, nlos_steps, *, run=0) -> pd.DataFrame:
    """The Monte Carlo table of (62): per filter, run ``run``, the MC mean and interval, LOS/NLOS
    split, RMSE and its ratio to each bound, and whether the filter is told the episodes.

    Every ratio has one form: the filter's RMSE pooled over runs and t = 1..T over the root of
    the bound's mean square error pooled over the same steps
    (:func:`nlos_repro.estimators.told.pooled_bound_rmse`), predicted estimates against the
    predicted bound.

    Parameters
    ----------
    errors : dict
        ``{label: (R, T+1) position errors}`` (:func:`pose_errors`).
    summaries : dict
        ``{label: MeanInterval}`` of the per-run (62).
    bounds : dict
        Pooled bounds with the keys ``"<name>, filtered|predicted"`` for every name of
        :data:`BOUND_KEYS` present.
    nlos_steps : array_like of bool, shape (T,)
        Steps t = 1..T with some receiver in NLOS.
    """
    rows = []
    for k, s in summaries.items():
        err = errors[k][:, 1:]
        value = rmse(err)
        form = "predicted" if "predicted" in k else "filtered"
        row = {"filter": k, "told": is_told(k), "run 0": float(np.mean(err[run])), "MC mean": s.mean, "95% low": s.low,
               "95% high": s.high, "mean, LOS steps": float(err[:, ~nlos_steps].mean()),
               "mean, NLOS steps": float(err[:, nlos_steps].mean()), "RMSE": value}
        for short, key in BOUND_KEYS.items():
            if f"{key}, {form}" in bounds:
                row[f"RMSE / {short} bound"] = value / bounds[f"{key}, {form}"]
        rows.append(row)
    return pd.DataFrame(rows)


def filters_and_bounds(mc_table: pd.DataFrame, bounds: dict) -> dict:
    """The ``filters`` and ``bounds`` entries of ``localization.json`` (schema in ``report/README.md``).

    Returns
    -------
    dict
        ``{"filters": {label: {"rmse", "mean_error", "told"}}, "bounds": {"told_episodes_rmse",
        "told_episodes_predicted_rmse", "bias_free_rmse", "bias_free_predicted_rmse",
        "nlos_discarded_rmse", "nlos_discarded_predicted_rmse", "form"}}``; every bound in the
        pooled form of the filters' ``rmse`` (over runs and t = 1..T).
    """
    filters = {row["filter"]: {"rmse": row["RMSE"], "mean_error": row["MC mean"], "told": bool(row["told"])}
               for _, row in mc_table.iterrows()}
    out = {"form": "root of the mean square error pooled over runs and t = 1..T (filters and bounds alike)"}
    for name, key in (("told_episodes", "told-episodes bound"), ("bias_free", "PCRLB pose model"),
                      ("nlos_discarded", "NLOS receivers discarded bound")):
        out[f"{name}_rmse"] = bounds[f"{key}, filtered"]
        out[f"{name}_predicted_rmse"] = bounds[f"{key}, predicted"]
    return {"filters": filters, "bounds": out}


def valid_bound_check(errors, bounds, *, confidence=0.99) -> pd.DataFrame:
    """Does any filter fall below the valid (told-episodes) bound beyond Monte Carlo error?

    Per filter: its mean square position error over runs and t = 1..T with the upper end of a
    one-sided Student-t interval over the runs' mean square errors, against the bound's
    pooled mean square error (same form); ``below`` is True when even the upper end lies
    below the bound (a bound violated beyond Monte Carlo error).

    Parameters
    ----------
    errors : dict
        ``{label: (R, T+1) position errors}``.
    bounds : dict
        :func:`bound_rows` (keys ``"told-episodes bound, filtered|predicted"``).
    confidence : float, optional
        Coverage of the one-sided interval.
    """
    from scipy import stats

    rows = []
    for k, err in errors.items():
        per_run = np.mean(np.asarray(err)[:, 1:] ** 2, axis=1)
        n = per_run.size
        spread = per_run.std(ddof=1) / np.sqrt(n) if n > 1 else np.inf
        upper = float(per_run.mean() + stats.t.ppf(confidence, max(n - 1, 1)) * spread)
        form = "predicted" if "predicted" in k else "filtered"
        bound = bounds[f"told-episodes bound, {form}"] ** 2
        rows.append({"filter": k, "told": is_told(k), "MSE (m^2)": float(per_run.mean()),
                     f"MSE, upper {confidence:.0%}": upper, "valid bound MSE (m^2)": bound, "below": upper < bound})
    return pd.DataFrame(rows)


def bound_rows(cfg: SectionV, sc: Scenario, *, pose_bound=None, augmented=True) -> dict:
    """Every bound of the study on a scenario, pooled form (:func:`nlos_repro.estimators.told.pooled_bound_rmse`).

    Parameters
    ----------
    cfg : SectionV
    sc : Scenario
    pose_bound : PosteriorCRLB, optional
        The bias-free PCRLB of the pose model on ``sc`` if already computed (not computed again).
    augmented : bool, optional
        Include the PCRLB of the augmented model (default True).

    Returns
    -------
    dict
        ``"<bound>, filtered|predicted"`` for the bias-free PCRLB of the pose model
        (``"PCRLB pose model"``) and of the augmented model, the valid told-episodes bound and
        the bound with the NLOS receivers discarded (excess paths free at every step).
    """
    pose = baseline_model(cfg, "pose")
    mean, std = excess_prior(cfg)
    bounds = {"PCRLB pose model": posterior_crlb(pose, sc.states, sc.inputs) if pose_bound is None else pose_bound}
    if augmented:
        bounds["PCRLB augmented model"] = posterior_crlb(baseline_model(cfg, "augmented"), sc.states, sc.inputs)
    bounds |= {"told-episodes bound": told_episodes_crlb(pose, sc.states, sc.inputs,
                                                        episode_design(cfg.nlos_episodes, sc.timepts, cfg.c, cfg.nlos_ramp),
                                                        mean, std),
              "NLOS receivers discarded bound": posterior_crlb(pose, sc.states, sc.inputs,
                                                               nuisance=nlos_directions(cfg, sc.timepts))}
    return {f"{k}, {form}": pooled_bound_rmse(b, predicted=(form == "predicted"))
            for k, b in bounds.items() for form in ("filtered", "predicted")}
