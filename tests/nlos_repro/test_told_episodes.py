"""The valid NLOS information limit (told episodes), its genie EKF, and the windowed GLR localizer."""

import dataclasses

import numpy as np
import pytest
from scipy import stats

from nlos_repro import localization
from nlos_repro.config import SectionV
from nlos_repro.estimators import glr, told
from nlos_repro.estimators.bounds import posterior_crlb
from nlos_repro.estimators.kalman import ExtendedKalmanFilter, LinearGaussianModel
from nlos_repro.scenario import nlos_directions, simulate_localization
from repro_core.stats import rmse, t_interval

CFG = dataclasses.replace(SectionV(), horizon=150, actuator_episodes=(),
                          nlos_episodes=((2, 20.0, 90.0, 3.0), (1, 100.0, 145.0, 2.0)))


@pytest.fixture(scope="module")
def study():
    sc = simulate_localization(CFG, 40, np.random.default_rng(31))
    filters = ("EKF", "NLOS-discarding EKF", "told-episodes EKF", "IMM", "gated EKF", "GLR window")
    est = localization.run_baselines(CFG, sc, None, filters=filters, kinds=("pose",))
    return sc, est, localization.bound_rows(CFG, sc)


def test_design_maps_each_episode_to_its_receiver_direction():
    t = np.arange(151.0)
    G = told.episode_design(CFG.nlos_episodes, t, CFG.c, CFG.nlos_ramp)
    assert G.shape == (151, 4, 2)
    np.testing.assert_allclose(G[50, :, 0], [-1 / CFG.c, 0, 0, 0])        # receiver 2 enters z_1 with -1/c
    np.testing.assert_allclose(G[120, :, 1], [1 / CFG.c] * 3 + [0])       # the reference receiver: every TDOA
    assert np.all(G[:20, :, 0] == 0) and np.all(G[91:, :, 0] == 0)
    # the design times the true excess reproduces the scenario's bias s(t)
    from nlos_repro.scenario import sensor_bias
    s = sensor_bias(CFG, t)
    np.testing.assert_allclose(G[:, :3] @ np.array([3.0, 2.0]), s, atol=1e-12)


def test_told_bound_refuses_a_model_that_is_not_the_pose_model():
    lin = LinearGaussianModel(np.eye(3), np.zeros((3, 2)), np.eye(4, 3), np.eye(3) * 0.1, np.eye(4), np.zeros(3), np.eye(3))
    with pytest.raises(TypeError, match="model"):
        told.told_episodes_crlb(lin, np.zeros((1, 3, 3)), np.zeros((1, 2, 2)), np.zeros((3, 4, 1)), 2.0, 0.5)
    with pytest.raises(TypeError, match="model"):
        told.told_episodes_crlb(localization.baseline_model(CFG, "augmented"), np.zeros((1, 3, 3)), np.zeros((1, 2, 2)),
                                np.zeros((3, 4, 1)), 2.0, 0.5)


def test_told_bound_lies_between_the_bias_free_and_the_discarded_bound(study):
    sc, _, bounds = study
    free, valid, discarded = (bounds[f"{k}, filtered"] for k in ("PCRLB pose model", "told-episodes bound",
                                                                 "NLOS receivers discarded bound"))
    assert free < valid < discarded
    # with an exactly known excess (prior std -> 0) the told bound falls back to the bias-free one
    model = localization.baseline_model(CFG, "pose")
    G = told.episode_design(CFG.nlos_episodes, sc.timepts, CFG.c, CFG.nlos_ramp)
    known = told.told_episodes_crlb(model, sc.states, sc.inputs, G, 2.25, 1e-6)
    assert told.pooled_bound_rmse(known) == pytest.approx(free, rel=1e-6)


def test_no_filter_falls_below_the_valid_bound_beyond_monte_carlo_error(study):
    sc, est, bounds = study
    bound_mse = bounds["told-episodes bound, filtered"] ** 2
    for (name, _), e in est.items():
        per_run = np.mean(e.position_error(sc.states)[:, 1:] ** 2, axis=1)
        n = per_run.size
        upper = per_run.mean() + stats.t.ppf(0.995, n - 1) * per_run.std(ddof=1) / np.sqrt(n)
        assert upper >= bound_mse, f"{name}: MSE {per_run.mean():.4f} [.. {upper:.4f}] below the bound {bound_mse:.4f}"


def test_the_told_episodes_ekf_attains_the_valid_bound(study):
    sc, est, bounds = study
    value = rmse(est[("told-episodes EKF", "pose")].position_error(sc.states)[:, 1:])
    assert value / bounds["told-episodes bound, filtered"] < 1.1
    # and it beats the EKF that discards the NLOS receivers (it uses the episodes' constancy)
    assert value < rmse(est[("NLOS-discarding EKF", "pose")].position_error(sc.states)[:, 1:])


def test_told_flags_and_table_ratios(study):
    sc, est, bounds = study
    errors = localization.pose_errors(sc, {}, est)
    summ = {k: t_interval(np.mean(v[:, 1:], axis=1)) for k, v in errors.items()}
    nlos = np.abs(sc.sensor_bias[1:]).sum(axis=1) > 1e-9
    table = localization.monte_carlo_table(errors, summ, bounds, nlos)
    told_rows = table[table["told"]]["filter"].tolist()
    assert told_rows and all(r.startswith(localization.TOLD_FILTERS) for r in told_rows)
    row = table[table["filter"] == "EKF pose (filtered)"].iloc[0]
    assert row["RMSE / valid (told episodes) bound"] == pytest.approx(row["RMSE"] / bounds["told-episodes bound, filtered"])
    payload = localization.filters_and_bounds(table, bounds)
    assert payload["bounds"]["told_episodes_rmse"] == bounds["told-episodes bound, filtered"]
    assert payload["filters"]["told-episodes EKF pose (filtered)"]["told"] is True
    assert payload["filters"]["IMM pose (filtered)"]["told"] is False


def test_told_inputs_are_checked():
    model = localization.baseline_model(CFG, "pose")
    with pytest.raises(ValueError, match="prior_std"):
        told.ToldEpisodesExtendedKalmanFilter(model, np.zeros((3, 4, 1)), 2.0, 0.0)
    with pytest.raises(ValueError, match="design"):
        told.ToldEpisodesExtendedKalmanFilter(model, np.zeros((3, 3, 1)), 2.0, 0.5)
    flt = told.ToldEpisodesExtendedKalmanFilter(model, np.zeros((3, 4, 1)), 2.0, 0.5)
    with pytest.raises(ValueError, match="design"):               # design covers 3 steps, data 5
        flt.run(np.ones((1, 5, 4)), np.zeros((1, 4, 2)))
    with pytest.raises(ValueError, match="measurements"):
        flt.run(np.full((1, 3, 4), np.nan), np.zeros((1, 2, 2)))
    with pytest.raises(ValueError, match="episodes"):
        told.episode_design([(5, 1.0, 2.0, 1.0)], np.arange(3.0), CFG.c, 1.0)


def test_glr_localizer_runs_and_flags_the_nlos_receiver(study):
    sc, est, _ = study
    g = est[("GLR window", "pose")]
    assert g.states.shape == (40, 151, 3) and np.all(np.isfinite(g.states))
    # late in the first episode (receiver 2) most runs have declared receiver 2
    assert g.nlos_probability[:, 80, 1].mean() > 0.5
    # it beats the EKF that ignores NLOS
    assert rmse(g.position_error(sc.states)[:, 1:]) < rmse(est[("EKF", "pose")].position_error(sc.states)[:, 1:])


def test_identification_margin_grows_with_the_window(study):
    sc, _, _ = study
    model = localization.baseline_model(CFG, "pose")
    rows = glr.identification_margin(model, sc.measurements, sc.inputs, CFG.nlos_episodes[:1], lags=(5, 40))
    assert [r["lag"] for r in rows] == [5, 40]
    assert rows[1]["margin_median"] > rows[0]["margin_median"]
    assert rows[1]["share_true_best"] >= rows[0]["share_true_best"]


def test_glr_records_several_onsets_in_one_run_as_in_one_run_each(study):
    sc, _, _ = study
    loc = glr.WindowGLRLocalizer(localization.baseline_model(CFG, "pose"), window=20, commit=1.0)
    Z, U = sc.measurements[:5], sc.inputs[:5]
    plain = loc.run(Z, U)
    est, both = loc.run(Z, U, record_onset=[30, 60])
    assert both.shape == (2, 5, 20, 4)
    np.testing.assert_array_equal(est.states, plain.states)             # recording leaves the filter as it is
    for j, onset in enumerate((30, 60)):
        _, one = loc.run(Z, U, record_onset=onset)
        np.testing.assert_array_equal(both[j], one)


def test_glr_inputs_are_checked():
    model = localization.baseline_model(CFG, "pose")
    with pytest.raises(ValueError, match="window"):
        glr.WindowGLRLocalizer(model, window=0)
    with pytest.raises(ValueError, match="commit"):
        glr.WindowGLRLocalizer(model, commit=1.5)
    with pytest.raises(TypeError, match="model"):
        glr.WindowGLRLocalizer(localization.baseline_model(CFG, "augmented"))
    with pytest.raises(ValueError, match="inputs"):
        glr.WindowGLRLocalizer(model).run(np.ones((1, 5, 4)), np.zeros((1, 4, 3)))


def test_the_discarded_bound_is_what_the_nlos_discarding_ekf_attains(study):
    sc, est, bounds = study
    value = rmse(est[("NLOS-discarding EKF", "pose")].position_error(sc.states)[:, 1:])
    assert value == pytest.approx(bounds["NLOS receivers discarded bound, filtered"], rel=0.15)
    D = nlos_directions(CFG, sc.timepts)
    plain = posterior_crlb(localization.baseline_model(CFG, "pose"), sc.states, sc.inputs, nuisance=D)
    assert told.pooled_bound_rmse(plain) == pytest.approx(bounds["NLOS receivers discarded bound, filtered"])
    assert ExtendedKalmanFilter  # the plain EKF class stays importable next to the genies
