"""The reading space of the localization claims: the readings of Section V that decide the verdicts.

The paper gives "sigma = 1" for every noise without a unit. The verdicts on (62) (0.2874 for
filter (15), 3.0207 for the PF of [7], "about 90 % lower") depend mostly on how that is
read for the process noise v(t) of (3): with sigma_v = 1 m per step the robot random-walks
0.84 m a step and no one-step predictor can come near 0.29 m; with 0.1 m per step it can.
:func:`noise_readings` lists the readings swept, :func:`reading_row` evaluates one of them:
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

from repro_core.stats import t_interval

from .config import SectionV
from .estimators.bounds import posterior_crlb
from .localization import FilterDesign, baseline_model, pose_errors, run_baselines, run_hinf
from .scenario import random_nlos_episodes, simulate_localization

__all__ = ["SIGMA_V_READINGS", "noise_readings", "reading_row", "reading_space", "nlos_realisations"]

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


def reading_row(cfg: SectionV, designs: dict, ts, changes: dict, n_runs: int, rng: np.random.Generator, *,
                n_particles=None) -> dict:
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

    Returns
    -------
    dict
        ``{"filters": {label: MeanInterval of (62)}, "bounds": {...}}`` with the bound rows
        ``PCRLB predicted/filtered, RMSE`` and ``PCRLB predicted/filtered, mean-error form``
        (time averages over t = 1..t_T).
    """
    for name, d in designs.items():
        if not isinstance(d, FilterDesign):
            raise TypeError(f"designs[{name!r}]: expected a FilterDesign, got {type(d).__name__}")
    c = dataclasses.replace(cfg, **changes)
    scenario_rng, filter_rng = rng.spawn(2)
    sc = simulate_localization(c, n_runs, scenario_rng)
    hinf = {name: (d, run_hinf(c, d, ts, sc)) for name, d in designs.items()}
    base = run_baselines(c, sc, filter_rng, filters=("EKF", "PF"), kinds=("pose",), n_particles=n_particles)
    errors = pose_errors(sc, hinf, base)
    bound = posterior_crlb(baseline_model(c, "pose"), sc.states, sc.inputs)
    return {
        "filters": {k: t_interval(np.mean(v[:, 1:], axis=1)) for k, v in errors.items()},
        "bounds": {"PCRLB predicted, RMSE": bound.average_position_rmse(predicted=True),
                   "PCRLB filtered, RMSE": bound.average_position_rmse(),
                   "PCRLB predicted, mean-error form": bound.average_gaussian_mean_error(predicted=True),
                   "PCRLB filtered, mean-error form": bound.average_gaussian_mean_error()},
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
                      n_particles=None) -> dict:
    """Monte Carlo over random NLOS realisations (:func:`nlos_repro.scenario.random_nlos_episodes`).

    Each realisation draws its episodes, then ``n_runs`` scenario runs under them
    (:func:`reading_row`). The summary interval of a filter is the t-interval of its
    per-realisation means, so it includes the realisation-to-realisation spread.

    Returns
    -------
    dict
        ``{"episodes": [...], "rows": [...], "summary": {filter label: MeanInterval}}``.
    """
    if int(n_realisations) != n_realisations or n_realisations < 2:
        raise ValueError(f"n_realisations: need an integer >= 2 for an interval, got {n_realisations!r}")
    episodes, rows = [], []
    for r in rng.spawn(int(n_realisations)):
        draw, run_rng = r.spawn(2)
        eps = random_nlos_episodes(cfg, draw)
        episodes.append(eps)
        rows.append(reading_row(cfg, designs, ts, {"nlos_episodes": eps}, n_runs, run_rng, n_particles=n_particles))
    labels = rows[0]["filters"]
    summary = {k: t_interval([row["filters"][k].mean for row in rows]) for k in labels}
    return {"episodes": episodes, "rows": rows, "summary": summary}

