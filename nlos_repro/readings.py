"""The reading space of the localization claims: the readings of Section V that decide the verdicts.

The paper gives "sigma = 1" for every noise without a unit. The verdicts on (62) (0.2874 for
filter (15), 3.0207 for the PF of [7], "about 90 % lower") depend mostly on how that is
read for the process noise v(t) of (3): with sigma_v = 1 m per step the robot random-walks
0.84 m a step and no one-step predictor can come near 0.29 m; with 0.1 m per step it can.
:func:`noise_readings` lists the readings swept (with :func:`measurement_readings` for the
TDOA noise, the NLOS magnitude and its duty cycle), :func:`reading_row` evaluates one of them:
the PCRLB (filtered and one-step predicted, in RMSE and in mean-error form), filter (15)
with and without the smoothing model, and the Bayesian baselines (EKF, PF on the pose model,
filtered and predicted), every filter matched to the reading's noise (the baselines' process
noise is the reading's sigma_v; filter (15) does not use it).

Every entry of the returned rows is a number of the reading's Monte Carlo; the claim rows of
:func:`nlos_repro.claims.average_error_claims` take them as ``alternatives``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from repro_core.stats import rmse, t_interval

from .config import SectionV
from .estimators.bounds import posterior_crlb
from .localization import FilterDesign, baseline_model, bound_rows, pose_errors, run_baselines, run_hinf
from .scenario import random_nlos_episodes, simulate_localization

__all__ = ["SIGMA_V_READINGS", "noise_readings", "measurement_readings", "reading_row", "reading_space",
           "nlos_realisations", "smoothing_model_bias", "smoothing_model_scenario", "smoothing_model_measurements",
           "smoothing_bias_row"]

#: Standard deviations of the position disturbance v_1, v_2 (m per step) swept: as printed first.
SIGMA_V_READINGS = (1.0, 0.3, 0.1, 0.03)


def noise_readings(cfg: SectionV, sigmas=SIGMA_V_READINGS, *, nlos=(1.0, 0.0)):
    """The readings swept: sigma_v per position axis x NLOS magnitude (excess paths scaled).

    Returns
    -------
    list of (str, dict)
        ``(label, changes)`` with ``changes`` for :func:`dataclasses.replace` on ``cfg``; the
        heading noise and the measurement noise keep ``cfg``'s values.
    """
    out = []
    for scale in nlos:
        episodes = tuple((r, a, b, scale * e) for r, a, b, e in cfg.nlos_episodes)
        for s in sigmas:
            label = f"sigma_v = {s:g} m/step" + ("" if scale == 1.0 else f", NLOS x{scale:g}")
            out.append((label, {"sigma_v": (s, s, cfg.sigma_v[2]), "nlos_episodes": episodes}))
    return out


def measurement_readings(cfg: SectionV, *, sigma_n_scales=(0.3, 3.0), sigma_v_for_noise=(1.0, 0.03),
                         nlos_excess_scale=2.0, nlos_duty_scale=1.5):
    """Readings of the measurement side: TDOA noise, NLOS magnitude and NLOS duty cycle.

    * the TDOA noise sigma_n (the paper's "1", read as 1 ns) times each of ``sigma_n_scales``, at
      each sigma_v of ``sigma_v_for_noise`` (as printed, and the most favourable of
      :data:`SIGMA_V_READINGS`); the heading noise is kept;
    * the NLOS excess paths times ``nlos_excess_scale`` (sigma_v as configured);
    * every NLOS episode stretched about its centre by ``nlos_duty_scale`` (sigma_v as
      configured); an episode that would leave [0, horizon] makes the configuration raise.

    Returns
    -------
    list of (str, dict)
        ``(label, changes)`` as :func:`noise_readings`.
    """
    out = []
    for sv in sigma_v_for_noise:
        for k in sigma_n_scales:
            sn = tuple(k * x for x in cfg.sigma_n[:3]) + (cfg.sigma_n[3],)
            out.append((f"sigma_v = {sv:g} m/step, TDOA noise x{k:g}", {"sigma_v": (sv, sv, cfg.sigma_v[2]), "sigma_n": sn}))
    out.append((f"NLOS excess x{nlos_excess_scale:g}",
                {"nlos_episodes": tuple((r, a, b, nlos_excess_scale * e) for r, a, b, e in cfg.nlos_episodes)}))
    stretched = tuple((r, 0.5 * (a + b) - 0.5 * nlos_duty_scale * (b - a), 0.5 * (a + b) + 0.5 * nlos_duty_scale * (b - a), e)
                      for r, a, b, e in cfg.nlos_episodes)
    out.append((f"NLOS duty x{nlos_duty_scale:g}", {"nlos_episodes": stretched}))
    return out


def reading_row(cfg: SectionV, designs: dict, ts, changes: dict, n_runs: int, rng: np.random.Generator, *,
                n_particles=None, filters=("EKF", "PF"), oracle=False) -> dict:
    """Evaluate one reading.

    Parameters
    ----------
    cfg : SectionV
        The configuration the reading changes.
    designs : dict
        ``{"smoothing": FilterDesign, "no_smoothing": FilterDesign}`` of Theorem 1 (the gains do
        not depend on the noise reading).
    ts : TSModel
    changes : dict
        Fields of ``cfg`` this reading changes.
    n_runs : int
    rng : numpy.random.Generator
        Scenario draws and particle filters (child generators are spawned from it).
    n_particles : int, optional
        Overrides ``cfg.pf_particles``.
    filters : sequence of str
        Baselines run on the pose model (names of :func:`nlos_repro.localization.run_baselines`).
    oracle : bool
        Also the two NLOS bounds, pooled form (:func:`nlos_repro.estimators.told.pooled_bound_rmse`):
        the valid one of a localizer told the episodes (receiver and timing, each excess an
        unknown constant with the generator's prior; :func:`~nlos_repro.estimators.told.told_episodes_crlb`)
        and the one with the NLOS receivers discarded (excess paths free at every step); and
        every filter's position RMSE pooled over the runs and t = 1..t_T.

    Returns
    -------
    dict
        ``{"filters": {label: MeanInterval of (62)}, "bounds": {...}}`` with the bound rows
        ``PCRLB predicted/filtered, RMSE`` and ``PCRLB predicted/filtered, mean-error form``
        (time averages over t = 1..t_T); with ``oracle`` also the bound rows ``told-episodes
        bound filtered/predicted, RMSE`` and ``NLOS receivers discarded bound filtered/predicted,
        RMSE`` (pooled) and ``"rmse": {label: float}``.
    """
    for name, d in designs.items():
        if not isinstance(d, FilterDesign):
            raise TypeError(f"designs[{name!r}]: expected a FilterDesign, got {type(d).__name__}")
    c = dataclasses.replace(cfg, **changes)
    scenario_rng, filter_rng = rng.spawn(2)
    sc = simulate_localization(c, n_runs, scenario_rng)
    hinf = {name: (d, run_hinf(c, d, ts, sc)) for name, d in designs.items()}
    base = run_baselines(c, sc, filter_rng, filters=tuple(filters), kinds=("pose",), n_particles=n_particles)
    return _reading_summary(c, sc, pose_errors(sc, hinf, base), oracle=oracle)


def smoothing_model_bias(model, n_runs, n_steps, rng):
    """TDOA biases s(t) drawn from the smoothing model (8), one draw per run.

    Parameters
    ----------
    model : nlos_repro.estimators.kalman.LocalizationModel
        The bias-augmented model (``kind="augmented"``): its smoothing matrices, drive q_s and
        prior of S(0) generate the bias.
    n_runs, n_steps : int
        R and T+1.
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, shape (R, T+1, 3)
    """
    if getattr(model, "n_bias", 0) == 0:
        raise ValueError("model: needs the bias-augmented state model (kind='augmented')")
    S = model.initial_bias_std * rng.standard_normal((n_runs, model.n_bias))
    bias = np.empty((n_runs, n_steps, 3))
    for t in range(n_steps):
        bias[:, t] = S[:, :3]
        S = S @ model.bias_matrix.T + (model.bias_process_std * rng.standard_normal((n_runs, 3))) @ model.bias_input_matrix.T
    return bias


def smoothing_model_scenario(cfg, model, n_runs, scenario_rng, bias_rng):
    """The scenario with its TDOA bias drawn from the smoothing model (8) per run (:func:`smoothing_model_bias`).

    The bias enters the measurements inside the simulation, so the on-board estimate that
    drives the robot (``truth_feedback``) sees the same data as the filters.
    """
    bias = smoothing_model_bias(model, int(n_runs), cfg.horizon + 1, bias_rng)
    return simulate_localization(cfg, n_runs, scenario_rng, sensor_bias=bias)


def smoothing_model_measurements(model, sc, rng):
    """A scenario's measurements plus a TDOA bias drawn from the smoothing model (8).

    Only for scenarios whose commands do not depend on the measurements
    (``truth_feedback="true_pose"`` or ``"open_loop"``); with the default on-board estimate
    use :func:`smoothing_model_scenario`, which feeds the bias through the loop.

    Returns
    -------
    numpy.ndarray, shape (R, T+1, 4)
    """
    R, T1, _ = sc.measurements.shape
    Z = sc.measurements.copy()
    Z[..., :3] += smoothing_model_bias(model, R, T1, rng)
    return Z


def smoothing_bias_row(cfg: SectionV, designs: dict, ts, n_runs: int, rng: np.random.Generator, *, n_particles=None,
                       filters=("EKF", "PF")) -> dict:
    """The reading of the bias generator: TDOA biases drawn from the paper's smoothing model (8).

    The same experiment as :func:`reading_row` on the configuration as it is, except that the
    sensor bias is not the configured NLOS episodes but a draw of (8) per run
    (:func:`smoothing_model_scenario`), i.e. the bias model filter (15) with the smoothing
    model assumes. Bounds: the bias-free PCRLB (as in every reading) and the PCRLB of the
    augmented model, which is exact for these data.

    Returns
    -------
    dict
        As :func:`reading_row`, with the extra bound rows ``augmented PCRLB predicted/filtered,
        RMSE``.
    """
    for name, d in designs.items():
        if not isinstance(d, FilterDesign):
            raise TypeError(f"designs[{name!r}]: expected a FilterDesign, got {type(d).__name__}")
    scenario_rng, bias_rng, filter_rng = rng.spawn(3)
    aug = baseline_model(cfg, "augmented")
    sc = smoothing_model_scenario(cfg, aug, n_runs, scenario_rng, bias_rng)
    hinf = {name: (d, run_hinf(cfg, d, ts, sc)) for name, d in designs.items()}
    base = run_baselines(cfg, sc, filter_rng, filters=tuple(filters), kinds=("pose",), n_particles=n_particles)
    errors = pose_errors(sc, hinf, base)
    bound = posterior_crlb(baseline_model(cfg, "pose"), sc.states, sc.inputs)
    bound_aug = posterior_crlb(aug, sc.states, sc.inputs)
    return {
        "filters": {k: t_interval(np.mean(v[:, 1:], axis=1)) for k, v in errors.items()},
        "bounds": {"PCRLB predicted, RMSE": bound.average_position_rmse(predicted=True),
                   "PCRLB filtered, RMSE": bound.average_position_rmse(),
                   "PCRLB predicted, mean-error form": bound.average_gaussian_mean_error(predicted=True),
                   "PCRLB filtered, mean-error form": bound.average_gaussian_mean_error(),
                   "augmented PCRLB predicted, RMSE": bound_aug.average_position_rmse(predicted=True),
                   "augmented PCRLB filtered, RMSE": bound_aug.average_position_rmse()},
    }


def reading_space(cfg: SectionV, designs: dict, ts, n_runs: int, rng: np.random.Generator, *, readings=None,
                  n_particles=None) -> dict:
    """:func:`reading_row` for every reading of :func:`noise_readings` (or ``readings``).

    Returns
    -------
    dict
        ``{label: row}`` in the order of the readings; one child generator per reading.
    """
    readings = noise_readings(cfg) if readings is None else list(readings)
    rngs = rng.spawn(len(readings))
    return {label: reading_row(cfg, designs, ts, changes, n_runs, r, n_particles=n_particles)
            for (label, changes), r in zip(readings, rngs)}


def nlos_realisations(cfg: SectionV, designs: dict, ts, n_realisations: int, n_runs: int, rng: np.random.Generator, *,
                      n_particles=None, filters=("EKF", "PF")) -> dict:
    """Monte Carlo over random NLOS realisations (:func:`nlos_repro.scenario.random_nlos_episodes`).

    Each realisation draws its episodes, then ``n_runs`` scenario runs under them
    (:func:`reading_row`). The summary interval of a filter is the t-interval of its
    per-realisation means, so it includes the realisation-to-realisation spread. The filters (15)
    and the baselines that neither draw random numbers nor are told the episodes run once on the
    runs of all realisations stacked (each run is filtered on its own: the numbers of one call per
    realisation, which a test checks); the particle filters (the realisation's generator) and the
    genies run per realisation.

    ``filters`` are the baselines run (:func:`reading_row`); every realisation also gets its
    two NLOS bounds, and per filtered estimate ``valid_ratio`` is the t-interval over the
    realisations of its pooled RMSE over that realisation's valid (told-episodes) bound,
    ``discarded_ratio`` the same over the bound with the NLOS receivers discarded (one form:
    pooled RMSE over the root of the pooled bound).

    Returns
    -------
    dict
        ``{"episodes": [...], "rows": [...], "summary": {filter label: MeanInterval},
        "valid_ratio": {filter label: MeanInterval}, "discarded_ratio": {...}}``.
    """
    if int(n_realisations) != n_realisations or n_realisations < 2:
        raise ValueError(f"n_realisations: need an integer >= 2 for an interval, got {n_realisations!r}")
    for name, d in designs.items():
        if not isinstance(d, FilterDesign):
            raise TypeError(f"designs[{name!r}]: expected a FilterDesign, got {type(d).__name__}")
    filters = tuple(filters)
    episodes, configs, scenarios, filter_rngs = [], [], [], []
    for r in rng.spawn(int(n_realisations)):
        draw, run_rng = r.spawn(2)
        eps = random_nlos_episodes(cfg, draw)
        episodes.append(eps)
        c = dataclasses.replace(cfg, nlos_episodes=eps)
        scenario_rng, filter_rng = run_rng.spawn(2)
        configs.append(c)
        scenarios.append(simulate_localization(c, n_runs, scenario_rng))
        filter_rngs.append(filter_rng)
    # the filters (15) and the baselines that neither draw random numbers nor are told the episodes do not
    # depend on the realisation: one run over all realisations' runs (the same numbers as one run per
    # realisation, each run is filtered on its own), split back per realisation below
    batched = tuple(f for f in filters if f not in _PER_REALISATION)
    joint = _stacked_scenario(scenarios)
    hinf_all = {name: (d, run_hinf(cfg, d, ts, joint)) for name, d in designs.items()}
    base_all = run_baselines(cfg, joint, None, filters=batched, kinds=("pose",)) if batched else {}
    errors_all = pose_errors(joint, hinf_all, base_all)
    rows = []
    for k, (c, sc, filter_rng) in enumerate(zip(configs, scenarios, filter_rngs)):
        part = slice(k * int(n_runs), (k + 1) * int(n_runs))
        own = run_baselines(c, sc, filter_rng, filters=tuple(f for f in filters if f in _PER_REALISATION),
                            kinds=("pose",), n_particles=n_particles)
        own_errors = pose_errors(sc, {}, own)
        errors = {label: errors_all[label][part] for label in errors_all if label.startswith("H-inf ")}
        for name in filters:     # the order of reading_row's table
            for form in ("filtered", "predicted"):
                label = f"{name} pose ({form})"
                errors[label] = own_errors[label] if name in _PER_REALISATION else errors_all[label][part]
        rows.append(_reading_summary(c, sc, errors, oracle=True))
    labels = rows[0]["filters"]
    summary = {k: t_interval([row["filters"][k].mean for row in rows]) for k in labels}
    def ratio(bound):
        return {k: t_interval([row["rmse"][k] / row["bounds"][bound] for row in rows])
                for k in labels if k.endswith("(filtered)")}

    return {"episodes": episodes, "rows": rows, "summary": summary,
            "valid_ratio": ratio("told-episodes bound filtered, RMSE"),
            "discarded_ratio": ratio("NLOS receivers discarded bound filtered, RMSE")}


# ============================================================================ helpers

#: Baselines that draw random numbers (their generator is the realisation's) or are told the episodes:
#: :func:`nlos_realisations` runs them per realisation.
_PER_REALISATION = ("PF", "PF/FIR", "RBPF", "NLOS-discarding EKF", "told-episodes EKF")


def _reading_summary(c, sc, errors, *, oracle):
    """The ``filters`` / ``bounds`` (/ ``rmse``) entries of :func:`reading_row` from the errors (62)."""
    bound = posterior_crlb(baseline_model(c, "pose"), sc.states, sc.inputs)
    out = {
        "filters": {k: t_interval(np.mean(v[:, 1:], axis=1)) for k, v in errors.items()},
        "bounds": {"PCRLB predicted, RMSE": bound.average_position_rmse(predicted=True),
                   "PCRLB filtered, RMSE": bound.average_position_rmse(),
                   "PCRLB predicted, mean-error form": bound.average_gaussian_mean_error(predicted=True),
                   "PCRLB filtered, mean-error form": bound.average_gaussian_mean_error()},
    }
    if oracle:
        pooled = bound_rows(c, sc, pose_bound=bound, augmented=False)
        for name in ("told-episodes bound", "NLOS receivers discarded bound"):
            for form in ("filtered", "predicted"):
                out["bounds"][f"{name} {form}, RMSE"] = pooled[f"{name}, {form}"]
        out["rmse"] = {k: rmse(v[:, 1:]) for k, v in errors.items()}
    return out


def _stacked_scenario(scenarios):
    """The runs of several scenarios (same horizon) as one :class:`~nlos_repro.scenario.Scenario`.

    The per-run arrays are stacked; the fields of one realisation (``sensor_bias``, ``actuator_bias``)
    are the first scenario's and are not read by the filters run on the stack.
    """
    first = scenarios[0]
    return dataclasses.replace(first, **{name: np.concatenate([getattr(sc, name) for sc in scenarios])
                                         for name in ("states", "inputs", "measurements", "disturbance", "noise")})
