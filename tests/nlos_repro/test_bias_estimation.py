"""How observable the biases are, and the extended Kalman filter on (26) (nlos_repro.tracking.bias_estimation)."""

import dataclasses

import numpy as np
import pytest

from nlos_repro import tracking as tr
from nlos_repro.config import SectionV


@pytest.fixture(scope="module")
def smoothing_ctrl():
    """A controller with the smoothing observer system (26); the observer gain is not used here."""
    cfg = SectionV()
    base = tr.design_tracking(cfg, smoothing=False)
    obs = tr.observer_system(cfg, base.ts, smoothing=True)
    return dataclasses.replace(base, observer=obs, L=np.zeros((obs.A.shape[0], obs.n_states, 4)),
                               Q2=np.eye(obs.n_states), P3=np.eye(obs.n_states))


def _run(cfg, ctrl, **kw):
    plan = tr.reference_plan(cfg, ctrl.design)
    x0 = tr.reference_start_pose(plan)
    return tr.simulate_closed_loop(cfg, ctrl, 3, np.random.default_rng(4), x0=x0, x0_hat=x0, feedback="true", **kw)


def test_ekf_stays_on_the_truth_without_noise_and_biases(smoothing_ctrl):
    cfg = SectionV()
    run = _run(cfg, smoothing_ctrl, noise=False, with_actuator_bias=False, with_sensor_bias=False)
    est = tr.kalman_bias_estimates(cfg, smoothing_ctrl, run, model="exact")
    assert np.abs(est - run.X_bar).max() < 1e-8
    errs = tr.bias_errors(run, est)
    assert errs["f"][0] < 1e-8 and errs["f"][1] == 0.0


def test_ekf_estimates_the_actuator_bias_when_the_pose_noise_is_small(smoothing_ctrl):
    cfg = SectionV(sigma_v=(0.05, 0.05, SectionV().sigma_v[2]))
    run = _run(cfg, smoothing_ctrl, with_sensor_bias=False)
    est = tr.kalman_bias_estimates(cfg, smoothing_ctrl, run, drive_scale=10.0)
    e, b = tr.bias_errors(run, est)["f"]
    assert e / b < 0.6                                  # the trivial estimate 0 gives 1
    # the predicted information starts at the prior (ratio 1 at t = 0) and drops for f
    info = tr.bias_information(cfg, smoothing_ctrl, run)
    assert np.allclose(info.predicted_std[0, :2], info.bias_rms[:2])
    assert info.ratios(50.0)["f_1 (speed)"] < 0.5


def test_bias_estimation_inputs_are_validated(smoothing_ctrl):
    cfg = SectionV()
    run = _run(cfg, smoothing_ctrl, noise=False)
    with pytest.raises(ValueError, match="drive_scale"):
        tr.kalman_bias_estimates(cfg, smoothing_ctrl, run, drive_scale=-1.0)
    with pytest.raises(ValueError, match="model"):
        tr.kalman_bias_estimates(cfg, smoothing_ctrl, run, model="linear")
    with pytest.raises(ValueError, match="estimates"):
        tr.bias_errors(run, np.zeros((1, 2, 3)))
    with pytest.raises(ValueError, match="start_s"):
        tr.bias_errors(run, start_s=1e6)
    no_smoothing = dataclasses.replace(smoothing_ctrl, observer=tr.observer_system(cfg, smoothing_ctrl.ts, smoothing=False))
    with pytest.raises(ValueError, match="smoothing"):
        tr.bias_information(cfg, no_smoothing, run)
