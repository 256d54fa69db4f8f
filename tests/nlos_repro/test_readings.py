"""The reading space of the localization claims."""

import dataclasses

import numpy as np
import pytest

from nlos_repro import fuzzy, localization, readings
from nlos_repro.config import SectionV


@pytest.fixture(scope="module")
def setup():
    cfg = SectionV(horizon=60, nlos_episodes=((2, 10.0, 30.0, 2.0),), actuator_episodes=(), nlos_random_duration=(10.0, 30.0))
    ts = fuzzy.build_ts_model(cfg, n_grid=61)
    return cfg, ts, localization.design_filters(cfg, ts)


def test_readings_sweep_sigma_v_and_the_nlos_magnitude(setup):
    cfg = setup[0]
    space = readings.noise_readings(cfg, sigmas=(1.0, 0.1), nlos=(1.0, 0.0))
    assert [label for label, _ in space] == ["sigma_v = 1 m/step", "sigma_v = 0.1 m/step",
                                             "sigma_v = 1 m/step, NLOS x0", "sigma_v = 0.1 m/step, NLOS x0"]
    assert space[1][1]["sigma_v"] == (0.1, 0.1, cfg.sigma_v[2])
    assert all(ep[3] == 0.0 for ep in space[3][1]["nlos_episodes"])


def test_a_smaller_process_noise_lowers_the_predicted_bound_and_the_rows_are_reproducible(setup):
    cfg, ts, designs = setup
    picks = readings.noise_readings(cfg, sigmas=(1.0, 0.1), nlos=(0.0,))
    a = readings.reading_space(cfg, designs, ts, 3, np.random.default_rng(4), readings=picks, n_particles=50)
    b = readings.reading_space(cfg, designs, ts, 3, np.random.default_rng(4), readings=picks, n_particles=50)
    rows = list(a.values())
    key = "PCRLB predicted, mean-error form"
    assert rows[1]["bounds"][key] < 0.5 * rows[0]["bounds"][key]
    assert rows[0]["bounds"][key] < rows[0]["bounds"]["PCRLB predicted, RMSE"]  # mean norm below the RMS
    assert {"H-inf smoothing (predicted)", "EKF pose (filtered)", "PF pose (predicted)"} <= set(rows[0]["filters"])
    assert a[picks[0][0]]["filters"]["PF pose (filtered)"] == b[picks[0][0]]["filters"]["PF pose (filtered)"]


def test_reading_row_refuses_something_that_is_not_a_design(setup):
    cfg, ts, _ = setup
    with pytest.raises(TypeError, match="FilterDesign"):
        readings.reading_row(cfg, {"smoothing": object()}, ts, {}, 2, np.random.default_rng(0))


def test_random_nlos_realisations_are_seeded_inside_the_horizon_and_give_an_interval(setup):
    from nlos_repro.scenario import random_nlos_episodes

    cfg, ts, designs = setup
    a = random_nlos_episodes(cfg, np.random.default_rng(3))
    assert a == random_nlos_episodes(cfg, np.random.default_rng(3)) and len(a) == cfg.nlos_random_episodes
    assert all(1 <= r <= 4 and 0 <= t0 < t1 <= cfg.horizon * cfg.dt and cfg.nlos_random_excess[0] <= e
               for r, t0, t1, e in a)
    study = readings.nlos_realisations(cfg, designs, ts, 3, 2, np.random.default_rng(5), n_particles=30)
    s = study["summary"]["EKF pose (filtered)"]
    assert s.n == 3 and s.low < s.mean < s.high and len(study["episodes"]) == 3
    with pytest.raises(ValueError, match="n_realisations"):
        readings.nlos_realisations(cfg, designs, ts, 1, 2, np.random.default_rng(5))


def test_measurement_readings_change_the_tdoa_noise_and_the_nlos_episodes_only(setup):
    cfg = setup[0]
    picks = dict(readings.measurement_readings(cfg))
    noisy = picks["sigma_v = 1 m/step, TDOA noise x3"]
    assert noisy["sigma_n"][:3] == tuple(3 * x for x in cfg.sigma_n[:3]) and noisy["sigma_n"][3] == cfg.sigma_n[3]
    ((r, a, b, e),) = picks["NLOS excess x2"]["nlos_episodes"]
    assert (r, a, b, e) == (2, 10.0, 30.0, 4.0)
    ((r, a, b, e),) = picks["NLOS duty x1.5"]["nlos_episodes"]
    assert (a, b) == (5.0, 35.0) and e == 2.0                     # stretched about its centre
    with pytest.raises(ValueError, match="nlos_episodes"):       # stretched out of [0, horizon]: refused
        dataclasses.replace(cfg, **dict(readings.measurement_readings(cfg, nlos_duty_scale=4.0))["NLOS duty x4"])


def test_nlos_realisations_give_the_ratio_to_each_realisation_valid_bound(setup):
    cfg, ts, designs = setup
    study = readings.nlos_realisations(cfg, designs, ts, 2, 2, np.random.default_rng(5), n_particles=30,
                                       filters=("EKF", "NLOS-discarding EKF", "told-episodes EKF"))
    ratio = study["valid_ratio"]
    assert set(ratio) == {"EKF pose (filtered)", "NLOS-discarding EKF pose (filtered)", "told-episodes EKF pose (filtered)"}
    per_row = [r["rmse"]["EKF pose (filtered)"] / r["bounds"]["told-episodes bound filtered, RMSE"] for r in study["rows"]]
    assert ratio["EKF pose (filtered)"].mean == pytest.approx(np.mean(per_row)) and ratio["EKF pose (filtered)"].n == 2
    for r in study["rows"]:      # bias-free <= told episodes <= receivers discarded (information only lost)
        assert r["bounds"]["told-episodes bound filtered, RMSE"] <= r["bounds"]["NLOS receivers discarded bound filtered, RMSE"] + 1e-9
        assert r["bounds"]["told-episodes bound filtered, RMSE"] >= r["bounds"]["PCRLB filtered, RMSE"] * 0.98
    assert set(study["discarded_ratio"]) == set(ratio)


def test_the_bias_generator_reading_draws_the_bias_from_the_smoothing_model(setup):
    cfg, ts, designs = setup
    from nlos_repro.scenario import simulate_localization

    from nlos_repro.model import output_map

    aug = localization.baseline_model(cfg, "augmented")
    sc = readings.smoothing_model_scenario(cfg, aug, 3, np.random.default_rng(1), np.random.default_rng(2))
    drawn = readings.smoothing_model_bias(aug, 3, cfg.horizon + 1, np.random.default_rng(2))
    bias = sc.measurements - output_map(sc.states, cfg.receivers_array, cfg.c) - sc.noise
    np.testing.assert_allclose(bias[..., :3], drawn, atol=1e-9)            # the draw enters the loop's measurements
    assert np.all(np.abs(bias[..., 3]) < 1e-12) and np.abs(drawn).max() > 0  # only the TDOA rows
    clean = simulate_localization(cfg, 3, np.random.default_rng(1), with_sensor_bias=False)
    assert not np.allclose(clean.inputs, sc.inputs)                        # the on-board estimate saw the bias
    with pytest.raises(ValueError, match="augmented"):
        readings.smoothing_model_bias(localization.baseline_model(cfg, "pose"), 3, 5, np.random.default_rng(2))
    with pytest.raises(ValueError, match="sensor_bias"):
        simulate_localization(cfg, 3, np.random.default_rng(1), sensor_bias=np.zeros((4, 3)))
    row = readings.smoothing_bias_row(cfg, designs, ts, 2, np.random.default_rng(3), n_particles=30)
    assert row["bounds"]["augmented PCRLB filtered, RMSE"] > 0 and "H-inf smoothing (predicted)" in row["filters"]


def test_realisations_batched_over_realisations_give_the_rows_of_one_reading_each(setup):
    cfg, ts, designs = setup
    filters = ("EKF", "PF", "told-episodes EKF", "GLR window")
    rng_seed = 31
    res = readings.nlos_realisations(cfg, designs, ts, 2, 2, np.random.default_rng(rng_seed), n_particles=30,
                                     filters=filters)
    for k, r in enumerate(np.random.default_rng(rng_seed).spawn(2)):   # the same generators, one reading at a time
        draw, run_rng = r.spawn(2)
        eps = readings.random_nlos_episodes(cfg, draw)
        assert eps == res["episodes"][k]
        row = readings.reading_row(cfg, designs, ts, {"nlos_episodes": eps}, 2, run_rng, n_particles=30,
                                   filters=filters, oracle=True)
        got = res["rows"][k]
        assert list(got["filters"]) == list(row["filters"])
        assert {k2: v.as_dict() for k2, v in got["filters"].items()} == {k2: v.as_dict() for k2, v in row["filters"].items()}
        assert got["bounds"] == row["bounds"] and got["rmse"] == row["rmse"]
