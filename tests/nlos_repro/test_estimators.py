"""Estimators: state models, EKF/UKF, regularized and hybrid particle filters, PCRLB."""

import dataclasses

import numpy as np
import pytest

from nlos_repro import model as robot
from nlos_repro.config import SectionV
from nlos_repro.estimators.bounds import posterior_crlb
from nlos_repro.estimators.kalman import (
    ExtendedKalmanFilter,
    LinearGaussianModel,
    LocalizationModel,
    UnscentedKalmanFilter,
    wrap_angle,
)
from nlos_repro.estimators.particle import (
    HybridParticleFIRFilter,
    RegularizedParticleFilter,
    effective_sample_size,
    finite_memory_pose_estimate,
    rpf_bandwidth,
    systematic_resample,
)
from nlos_repro.scenario import simulate_localization

CFG = SectionV()
SHORT = dataclasses.replace(CFG, horizon=50, nlos_episodes=((2, 10.0, 45.0, 3.0),),
                            actuator_episodes=((1, 10.0, 45.0, 0.1),))


@pytest.fixture(scope="module")
def short_scenario():
    return simulate_localization(SHORT, 4, np.random.default_rng(11))


@pytest.fixture(scope="module")
def unbiased_scenario():
    return simulate_localization(SHORT, 4, np.random.default_rng(12), with_sensor_bias=False)


def _linear_model(singular_q=False, seed=0):
    rng = np.random.default_rng(seed)
    n, m = 3, 2
    F = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, 1))
    H = rng.standard_normal((m, n))
    G = rng.standard_normal((n, 1 if singular_q else n))
    Q = G @ G.T + (0 if singular_q else 0.1 * np.eye(n))
    A = rng.standard_normal((m, m))
    R = A @ A.T + 0.5 * np.eye(m)
    P0 = np.diag([2.0, 1.0, 0.5])
    return LinearGaussianModel(F, B, H, Q, R, np.array([1.0, -1.0, 0.5]), P0)


def _simulate_linear(lm, n_runs, T, rng):
    X = np.empty((n_runs, T + 1, lm.n_states))
    U = rng.standard_normal((n_runs, T, lm.n_inputs))
    X[:, 0] = lm.initial_mean + rng.standard_normal((n_runs, lm.n_states)) @ np.linalg.cholesky(lm.initial_cov).T
    for t in range(T):
        w = rng.standard_normal((n_runs, lm.n_states)) @ lm.process_noise_sqrt.T
        X[:, t + 1] = lm.transition(X[:, t], U[:, t]) + w
    Z = lm.output(X) + rng.standard_normal((n_runs, T + 1, lm.n_outputs)) @ np.linalg.cholesky(lm.noise_cov).T
    return X, U, Z


def _kalman_filter(lm, Z, U):
    """Textbook Kalman filter, one run at a time (independent of the package's code)."""
    R, T1, _ = Z.shape
    n = lm.n_states
    xs, Ps, xp, Pp = (np.empty((R, T1, n)), np.empty((R, T1, n, n)), np.empty((R, T1, n)), np.empty((R, T1, n, n)))
    for r in range(R):
        x, P = lm.initial_mean.copy(), lm.initial_cov.copy()
        for t in range(T1):
            xp[r, t], Pp[r, t] = x, P
            S = lm.H @ P @ lm.H.T + lm.noise_cov
            K = P @ lm.H.T @ np.linalg.inv(S)
            x = x + K @ (Z[r, t] - lm.H @ x)
            P = (np.eye(n) - K @ lm.H) @ P
            xs[r, t], Ps[r, t] = x, P
            if t < T1 - 1:
                x = lm.F @ x + lm.B @ U[r, t]
                P = lm.F @ P @ lm.F.T + lm.process_cov
    return xs, Ps, xp, Pp


# ----------------------------------------------------------------------------- models


@pytest.mark.parametrize("kind", ["pose", "augmented"])
def test_localization_model_functions_and_jacobians(kind):
    lm = LocalizationModel.from_config(CFG, kind)
    rng = np.random.default_rng(1)
    x = rng.normal(size=(6, lm.n_states)) * 3
    x[:, lm.pose_slice] += [-20.0, 10.0, 0.0]
    u = rng.normal(size=(6, 2))
    pose = x[:, lm.pose_slice]
    np.testing.assert_allclose(lm.transition(x, u)[:, lm.pose_slice], robot.motion(pose, u))
    z = robot.output_map(pose, CFG.receivers_array, CFG.c)
    if kind == "augmented":
        A_s = lm.bias_matrix
        np.testing.assert_allclose(lm.transition(x, u)[:, lm.bias_slice], x[:, lm.bias_slice] @ A_s.T)
        np.testing.assert_allclose(A_s[0, :3], CFG.a[0] * np.eye(3)[0])
        z[:, :3] += x[:, :3]  # Z = C(X) + D s(t), s(t) = first three entries of S
        assert lm.n_states == 3 * (CFG.d + 1) + 3
        assert np.linalg.matrix_rank(lm.process_cov) == 6  # no noise on the delayed copies
    np.testing.assert_allclose(lm.output(x), z)
    eps = 1e-6
    for j in range(lm.n_states):
        dx = np.zeros(lm.n_states)
        dx[j] = eps
        fd_f = (lm.transition(x + dx, u) - lm.transition(x - dx, u)) / (2 * eps)
        fd_h = (lm.output(x + dx) - lm.output(x - dx)) / (2 * eps)
        np.testing.assert_allclose(lm.transition_jacobian(x, u)[..., j], fd_f, atol=1e-7)
        np.testing.assert_allclose(lm.output_jacobian(x)[..., j], fd_h, atol=1e-7)


def test_heading_innovation_is_wrapped():
    lm = LocalizationModel.from_config(CFG, "pose")
    z = np.array([0.0, 0.0, 0.0, np.pi - 0.1])
    zhat = np.array([0.0, 0.0, 0.0, -np.pi + 0.1])
    assert lm.innovation(z, zhat)[3] == pytest.approx(-0.2)
    assert wrap_angle(np.pi) == pytest.approx(np.pi)
    unwrapped = LocalizationModel.from_config(CFG, "pose", wrap_heading=False)
    assert unwrapped.innovation(z, zhat)[3] == pytest.approx(2 * np.pi - 0.2)


# ----------------------------------------------------------------------------- Kalman filters


@pytest.mark.parametrize("filter_cls", [ExtendedKalmanFilter, UnscentedKalmanFilter])
def test_kalman_filters_equal_the_kalman_filter_on_a_linear_model(filter_cls):
    lm = _linear_model()
    _, U, Z = _simulate_linear(lm, 3, 25, np.random.default_rng(2))
    est = filter_cls(lm, store_covariances=True).run(Z, U)
    xs, Ps, xp, Pp = _kalman_filter(lm, Z, U)
    np.testing.assert_allclose(est.states, xs, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(est.covariances, Ps, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(est.predicted, xp, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(est.predicted_covariances, Pp, rtol=1e-9, atol=1e-10)


def test_ukf_matches_filterpy(short_scenario):
    filterpy = pytest.importorskip("filterpy.kalman")
    lm = LocalizationModel.from_config(SHORT, "pose")
    Z, U = short_scenario.measurements[:1, :25], short_scenario.inputs[:1, :24]
    ours = UnscentedKalmanFilter(lm, alpha=0.8, beta=2.0, kappa=0.5).run(Z, U)
    points = filterpy.MerweScaledSigmaPoints(3, alpha=0.8, beta=2.0, kappa=0.5)
    ukf = filterpy.UnscentedKalmanFilter(dim_x=3, dim_z=4, dt=1.0, points=points,
                                         fx=lambda x, dt, u: lm.transition(x, u), hx=lm.output,
                                         residual_z=np.subtract)  # innovations here stay below pi
    ukf.x, ukf.P, ukf.Q, ukf.R = lm.initial_mean.copy(), lm.initial_cov.copy(), lm.process_cov, lm.noise_cov
    theirs = []
    ukf.sigmas_f = points.sigma_points(ukf.x, ukf.P)  # the first update comes before any predict
    for t in range(Z.shape[1]):
        if t:
            ukf.predict(u=U[0, t - 1])  # filterpy redraws the sigma points from (x, P) here
        ukf.update(Z[0, t])
        theirs.append(ukf.x.copy())
    np.testing.assert_allclose(ours.states[0], np.array(theirs), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("filter_cls", [ExtendedKalmanFilter, UnscentedKalmanFilter])
@pytest.mark.parametrize("kind", ["pose", "augmented"])
def test_kalman_filters_converge_to_truth_with_tiny_noise(filter_cls, kind):
    cfg = dataclasses.replace(SHORT, sigma_v=(1e-4, 1e-4, 1e-6), sigma_n=(1e-4, 1e-4, 1e-4, 1e-6))
    sc = simulate_localization(cfg, 2, np.random.default_rng(3), with_sensor_bias=False)
    lm = LocalizationModel.from_config(cfg, kind, bias_process_std=1e-4)
    est = filter_cls(lm).run(sc.measurements, sc.inputs)
    err = est.position_error(sc.states)
    # the first update starts 5 m (prior std) from the truth; with the wide sigma-point spread
    # of the 15-state UKF its nonlinearity leaves ~0.1 m, which the following steps remove
    assert err[:, 0].max() < 0.2
    assert err[:, -10:].max() < 1e-3
    heading = est.states[:, 5:, lm.pose_slice][..., 2]
    np.testing.assert_allclose(heading, sc.states[:, 5:, 2], atol=1e-4)


def test_ekf_error_is_near_the_pcrlb_without_bias(unbiased_scenario):
    lm = LocalizationModel.from_config(SHORT, "pose")
    sc = unbiased_scenario
    est = ExtendedKalmanFilter(lm).run(sc.measurements, sc.inputs)
    bound = posterior_crlb(lm, sc.states, sc.inputs)
    rmse = np.sqrt(np.mean(est.position_error(sc.states)[:, 1:] ** 2))
    assert 0.8 * bound.average_position_rmse() < rmse < 1.5 * bound.average_position_rmse()


# ----------------------------------------------------------------------------- PCRLB


@pytest.mark.parametrize("singular_q", [False, True])
def test_pcrlb_equals_kalman_covariance_on_a_linear_model(singular_q):
    lm = _linear_model(singular_q=singular_q, seed=4)
    X, U, Z = _simulate_linear(lm, 2, 30, np.random.default_rng(5))
    _, Ps, _, Pp = _kalman_filter(lm, Z, U)
    forms = ["information"] if singular_q else ["information", "tichavsky"]
    for form in forms:
        bound = posterior_crlb(lm, X, U, form=form)
        np.testing.assert_allclose(bound.covariance, Ps[0], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(bound.predicted_covariance, Pp[0], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(bound.position_rmse, np.sqrt(np.trace(Ps[0], axis1=1, axis2=2)), rtol=1e-9)


def test_pcrlb_forms_agree_on_the_nonlinear_pose_model(short_scenario):
    lm = LocalizationModel.from_config(SHORT, "pose")
    sc = short_scenario
    a = posterior_crlb(lm, sc.states, sc.inputs, form="information")
    b = posterior_crlb(lm, sc.states, sc.inputs, form="tichavsky")
    np.testing.assert_allclose(a.information, b.information, rtol=1e-9, atol=1e-9)


def test_pcrlb_of_augmented_model_exceeds_bias_free_bound(short_scenario):
    sc = short_scenario
    pose = posterior_crlb(LocalizationModel.from_config(SHORT, "pose"), sc.states, sc.inputs)
    aug_model = LocalizationModel.from_config(SHORT, "augmented")
    aug = posterior_crlb(aug_model, sc.states, sc.inputs)  # poses embedded with zero bias
    assert np.all(aug.position_rmse >= pose.position_rmse - 1e-12)
    assert aug.average_position_rmse() > pose.average_position_rmse()
    with pytest.raises(ValueError, match="form"):
        posterior_crlb(aug_model, sc.states, sc.inputs, form="tichavsky")


# ----------------------------------------------------------------------------- particle filters


def test_rpf_bandwidth_formula():
    for n, N in [(1, 1), (3, 1000), (15, 1000), (2, 50)]:
        h = rpf_bandwidth(n, N)
        assert h == pytest.approx((4 / (n + 2)) ** (1 / (n + 4)) * N ** (-1 / (n + 4)), rel=1e-14)
        assert h ** (n + 4) == pytest.approx(4 / ((n + 2) * N), rel=1e-12)  # AMISE-optimal h for a Gaussian
    assert rpf_bandwidth(3, 1000) == pytest.approx(0.36107, abs=1e-5)


def test_systematic_resampling_counts_and_normalised_weights():
    rng = np.random.default_rng(6)
    w = rng.dirichlet(np.full(50, 0.3), size=7)
    idx = systematic_resample(w, rng)
    assert idx.shape == (7, 50) and idx.min() >= 0 and idx.max() < 50
    counts = np.stack([np.bincount(row, minlength=50) for row in idx])
    assert np.all(counts >= np.floor(50 * w) - 1e-9) and np.all(counts <= np.ceil(50 * w) + 1e-9)
    assert np.all(counts.sum(axis=1) == 50)
    # after resampling every particle carries 1/N: weights still sum to one, ESS = N
    new_w = np.full((7, 50), 1 / 50)
    np.testing.assert_allclose(new_w.sum(axis=1), 1.0)
    np.testing.assert_allclose(effective_sample_size(new_w), 50)
    np.testing.assert_allclose(effective_sample_size(np.eye(5)), 1.0)


def test_regularization_spreads_resampled_cloud_by_the_bandwidth():
    lm = _linear_model()
    pf = RegularizedParticleFilter(lm, 20000)
    rng = np.random.default_rng(7)
    particles = rng.multivariate_normal([0, 0, 0], np.diag([1.0, 4.0, 0.25]), size=(2, 20000))
    w = np.full((2, 20000), 1 / 20000)
    new = pf._resample(particles, w, rng)
    cov = np.stack([np.cov(p.T) for p in new])
    before = np.stack([np.cov(p.T) for p in particles])
    np.testing.assert_allclose(np.diagonal(cov, axis1=1, axis2=2),
                               (1 + pf.bandwidth**2) * np.diagonal(before, axis1=1, axis2=2), rtol=0.05)


def test_particle_filter_mean_approaches_kalman_filter_on_linear_model():
    lm = _linear_model(seed=8)
    _, U, Z = _simulate_linear(lm, 4, 15, np.random.default_rng(9))
    xs, Ps, xp, _ = _kalman_filter(lm, Z, U)
    est = RegularizedParticleFilter(lm, 4000).run(Z, U, np.random.default_rng(10))
    sd = np.sqrt(np.diagonal(Ps, axis1=2, axis2=3))
    assert np.mean(np.abs(est.states - xs) / sd) < 0.1
    assert np.mean(np.abs(est.predicted[:, 1:] - xp[:, 1:]) / sd[:, :-1]) < 0.15
    assert np.all((est.ess >= 1 - 1e-9) & (est.ess <= 4000 + 1e-9))


def test_particle_filter_tracks_the_robot_like_the_ekf(unbiased_scenario):
    sc = unbiased_scenario
    lm = LocalizationModel.from_config(SHORT, "pose")
    pf = RegularizedParticleFilter(lm, 1000).run(sc.measurements, sc.inputs, np.random.default_rng(13))
    ekf = ExtendedKalmanFilter(lm).run(sc.measurements, sc.inputs)
    e_pf = pf.average_localization_error(sc.states)
    e_ekf = ekf.average_localization_error(sc.states)
    assert e_pf < 0.5 and e_pf < 1.3 * e_ekf


def test_particle_filter_is_deterministic_given_a_seed(short_scenario):
    sc = short_scenario
    lm = LocalizationModel.from_config(SHORT, "augmented")
    pf = HybridParticleFIRFilter(lm, 200)
    a = pf.run(sc.measurements, sc.inputs, np.random.default_rng(14))
    b = pf.run(sc.measurements, sc.inputs, np.random.default_rng(14))
    c = pf.run(sc.measurements, sc.inputs, np.random.default_rng(15))
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.recovered, b.recovered)
    assert not np.array_equal(a.states, c.states)


def test_fir_estimate_is_exact_on_noise_free_data():
    rng = np.random.default_rng(16)
    lm = LocalizationModel.from_config(CFG, "pose")
    K = 8
    X = np.empty((3, K, 3))
    X[:, 0] = [[-30.0, 10.0, 0.3], [20.0, -35.0, 2.0], [0.5, 0.7, -1.0]]  # the last near the centre
    U = np.stack([rng.uniform(0.5, 1.5, (3, K - 1)), rng.uniform(-0.1, 0.1, (3, K - 1))], axis=-1)
    for j in range(K - 1):
        X[:, j + 1] = robot.motion(X[:, j], U[:, j])
    Z = robot.output_map(X, CFG.receivers_array, CFG.c)
    pose, cov = finite_memory_pose_estimate(lm, Z, U)
    np.testing.assert_allclose(pose, X[:, -1], atol=1e-8)
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_hybrid_filter_recovers_from_a_wrong_prior(unbiased_scenario):
    sc = unbiased_scenario
    lm = LocalizationModel.from_config(SHORT, "pose", initial_pose=(30.0, -30.0, 0.0),
                                       initial_pose_std=(0.5, 0.5, 0.1))
    plain = RegularizedParticleFilter(lm, 500).run(sc.measurements, sc.inputs, np.random.default_rng(17))
    hybrid = HybridParticleFIRFilter(lm, 500).run(sc.measurements, sc.inputs, np.random.default_rng(17))
    assert hybrid.recovered[:, 0].all()
    assert hybrid.position_error(sc.states)[:, 3:].mean() < 1.0
    assert plain.position_error(sc.states)[:, 3].min() > 10.0


# ----------------------------------------------------------------------------- bad input


def test_bad_input_raises_naming_the_argument(short_scenario):
    sc = short_scenario
    lm = LocalizationModel.from_config(SHORT, "pose")
    ekf = ExtendedKalmanFilter(lm)
    with pytest.raises(ValueError, match="measurements"):
        ekf.run(sc.measurements[0], sc.inputs[0])
    with pytest.raises(ValueError, match="inputs"):
        ekf.run(sc.measurements, sc.inputs[:, :-1])
    with pytest.raises(ValueError, match="measurements"):
        ekf.run(sc.measurements[..., :3], sc.inputs)
    with pytest.raises(TypeError, match="rng"):
        ekf.run(sc.measurements, sc.inputs, rng=3)
    with pytest.raises(ValueError, match="n_particles"):
        RegularizedParticleFilter(lm, -5)
    with pytest.raises(TypeError, match="n_particles"):
        RegularizedParticleFilter(lm, 10.5)
    with pytest.raises(ValueError, match="resample_threshold"):
        RegularizedParticleFilter(lm, 10, resample_threshold=1.5)
    pf = RegularizedParticleFilter(lm, 10)
    with pytest.raises(TypeError, match="rng"):
        pf.run(sc.measurements, sc.inputs, rng=np.random.RandomState(0))
    with pytest.raises(TypeError, match="rng"):
        pf.run(sc.measurements, sc.inputs, rng=None)
    with pytest.raises(TypeError, match="model"):
        ExtendedKalmanFilter("pose")
    with pytest.raises(TypeError, match="model"):
        HybridParticleFIRFilter(_linear_model(), 10)
    with pytest.raises(ValueError, match="kind"):
        LocalizationModel.from_config(SHORT, "bias")
    with pytest.raises(ValueError, match="sigma_n"):
        LocalizationModel.from_config(SHORT, "pose", sigma_n=(1.0, 1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="bias_coefficients"):
        LocalizationModel("augmented", CFG.receivers_array, CFG.c, CFG.sigma_v, CFG.sigma_n, CFG.x0_hat)
    with pytest.raises(ValueError, match="true_states"):
        posterior_crlb(lm, sc.states[0], sc.inputs)
    with pytest.raises(ValueError, match="weights"):
        systematic_resample(np.array([[0.5, 0.6]]), np.random.default_rng(0))
    with pytest.raises(ValueError, match="R"):
        LinearGaussianModel(np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(2), -np.eye(2), np.zeros(2), np.eye(2))


def test_mean_error_form_of_the_bound_matches_the_mean_norm_of_gaussian_samples():
    from nlos_repro.estimators.bounds import PosteriorCRLB

    cov = np.array([[[4.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]])
    bound = PosteriorCRLB(np.linalg.inv(cov), np.linalg.inv(cov), (0, 1))
    samples = np.random.default_rng(0).multivariate_normal(np.zeros(2), cov[0, :2, :2], size=400_000)
    mean_norm = np.linalg.norm(samples, axis=1).mean()
    got = bound.gaussian_mean_error()
    assert got[0] == pytest.approx(mean_norm, rel=5e-3)
    assert got[1] == pytest.approx(np.sqrt(np.pi / 2), rel=1e-12)  # Rayleigh mean for unit variances
    assert bound.average_gaussian_mean_error(start=0) == pytest.approx(got.mean())


def test_oracle_bound_loses_information_only_where_receivers_are_in_nlos(short_scenario):
    from nlos_repro.scenario import nlos_directions

    lm = LocalizationModel.from_config(SHORT, "pose")
    sc = short_scenario
    D = nlos_directions(SHORT, sc.timepts)
    plain = posterior_crlb(lm, sc.states, sc.inputs)
    none = posterior_crlb(lm, sc.states, sc.inputs, nuisance=np.zeros_like(D))
    oracle = posterior_crlb(lm, sc.states, sc.inputs, nuisance=D)
    np.testing.assert_allclose(none.information, plain.information, rtol=1e-12)
    assert np.all(oracle.position_rmse >= plain.position_rmse - 1e-12)
    nlos = np.abs(D).sum(axis=(1, 2)) > 0
    assert nlos.any() and np.all(oracle.position_rmse[nlos] > plain.position_rmse[nlos])
    with pytest.raises(ValueError, match="nuisance"):
        posterior_crlb(lm, sc.states, sc.inputs, nuisance=D[:, :3])


def test_nlos_directions_follow_the_tdoa_definition():
    from nlos_repro.scenario import nlos_directions

    cfg = dataclasses.replace(SHORT, nlos_episodes=((1, 5.0, 15.0, 2.0), (3, 5.0, 15.0, 2.0)))
    D = nlos_directions(cfg)[10]
    np.testing.assert_allclose(D[:3, 0], 1.0 / cfg.c)  # receiver 1 is in every TDOA, with sign +
    np.testing.assert_allclose(D[:, 2], [0.0, -1.0 / cfg.c, 0.0, 0.0])  # receiver 3 only in z_2
    assert not D[:, [1, 3]].any() and not D[3].any()  # LOS receivers and the heading: nothing
    assert not nlos_directions(cfg)[0].any()


def test_nlos_aware_ekf_is_the_ekf_without_nlos_and_beats_it_with(short_scenario):
    from nlos_repro.estimators.kalman import NLOSAwareExtendedKalmanFilter
    from nlos_repro.scenario import nlos_directions

    lm = LocalizationModel.from_config(SHORT, "pose")
    sc = short_scenario
    D = nlos_directions(SHORT, sc.timepts)
    plain = ExtendedKalmanFilter(lm).run(sc.measurements, sc.inputs)
    blind = NLOSAwareExtendedKalmanFilter(lm, np.zeros_like(D)).run(sc.measurements, sc.inputs)
    np.testing.assert_allclose(blind.states, plain.states, rtol=1e-12, atol=1e-12)
    aware = NLOSAwareExtendedKalmanFilter(lm, D).run(sc.measurements, sc.inputs)
    assert aware.position_error(sc.states).mean() < plain.position_error(sc.states).mean()
    with pytest.raises(ValueError, match="directions"):
        NLOSAwareExtendedKalmanFilter(lm, D[:, :3])


def test_the_motion_model_and_its_jacobian_are_written_once():
    from nlos_repro.model import input_matrix, motion, motion_jacobian

    rng = np.random.default_rng(4)
    X, u = rng.normal(size=(5, 3)), rng.normal(size=(5, 2))
    np.testing.assert_allclose(motion(X, u), X + np.einsum("rij,rj->ri", input_matrix(X[:, 2]), u), atol=1e-14)
    eps = 1e-6
    numeric = np.stack([(motion(X + eps * e, u) - motion(X - eps * e, u)) / (2 * eps) for e in np.eye(3)], axis=-1)
    np.testing.assert_allclose(motion_jacobian(X, u), numeric, atol=1e-8)
    lm = LocalizationModel.from_config(CFG, "augmented")
    full = lm.embed_poses(X)
    np.testing.assert_array_equal(lm.transition(full, u)[:, lm.pose_slice], motion(X, u))
    np.testing.assert_array_equal(lm.transition_jacobian(full, u)[:, lm.pose_slice, lm.pose_slice], motion_jacobian(X, u))


def test_the_noise_of_the_particle_filter_is_the_matrix_product_entry_by_entry():
    from nlos_repro.estimators.particle import _noise_adder

    for kind in ("pose", "augmented"):
        G = LocalizationModel.from_config(CFG, kind).process_noise_sqrt
        start = np.random.default_rng(0).standard_normal((3, 5, G.shape[0]))
        fast = start.copy()
        _noise_adder(G)(fast, np.random.default_rng(1))
        dense = start + np.random.default_rng(1).standard_normal((3, 5, G.shape[1])) @ G.T
        assert np.array_equal(fast, dense), kind
    G = np.array([[1.0, 2.0], [0.0, 1.0]])  # two nonzeros in a row: the dense product
    x = np.zeros((1, 2, 2))
    _noise_adder(G)(x, np.random.default_rng(2))
    assert np.allclose(x, np.random.default_rng(2).standard_normal((1, 2, 2)) @ G.T)


def test_the_rbpf_mode_likelihoods_match_the_per_mode_ekf_likelihoods():
    from nlos_repro.estimators.robust import NLOSSwitchingModel, _gaussian_loglik_cov

    rng = np.random.default_rng(3)
    sw = NLOSSwitchingModel.from_config(CFG)
    n = sw.n_states
    x = sw.initial_mean + rng.standard_normal((2, 3, n))
    A = rng.standard_normal((2, 3, n, n))
    P = A @ np.swapaxes(A, -1, -2) + np.eye(n)
    z = sw.model.output(x[..., :3]) + rng.standard_normal((2, 3, 4))
    masks = sw.modes.astype(float)
    per_mode = sw.loglik(x[:, :, None], P[:, :, None], z[:, :, None, :], masks[None, None])
    assert np.allclose(sw.mode_loglik(x, P, z, masks), per_mode, rtol=1e-12, atol=1e-9)
    S = A[0, 0, :4, :4] @ A[0, 0, :4, :4].T + np.eye(4)
    e = rng.standard_normal(4)
    ref = -0.5 * (e @ np.linalg.solve(S, e) + np.linalg.slogdet(S)[1] + 4 * np.log(2 * np.pi))
    assert np.isclose(_gaussian_loglik_cov(e, S), ref, rtol=1e-12)
    with pytest.raises(np.linalg.LinAlgError):
        _gaussian_loglik_cov(e, -S)


def test_the_pose_block_predict_moves_the_pose_only():
    from nlos_repro.estimators.kalman import pose_block_predict

    model = LocalizationModel.from_config(CFG, "pose")
    rng = np.random.default_rng(4)
    x = rng.standard_normal((2, 5))
    P = np.broadcast_to(np.eye(5), (2, 5, 5)).copy()
    u = rng.standard_normal((2, 2))
    Q = np.diag([0.1, 0.1, 0.01, 0.0, 0.0])
    xn, Pn, F = pose_block_predict(model, x, P, u, Q)
    assert np.array_equal(xn[:, 3:], x[:, 3:])
    assert np.allclose(xn[:, :3], model.transition(x[:, :3], u))
    assert np.allclose(F[:, :3, :3], model.transition_jacobian(x[:, :3], u)) and np.array_equal(F[:, 3:, 3:], np.broadcast_to(np.eye(2), (2, 2, 2)))
    assert np.allclose(Pn, F @ P @ np.swapaxes(F, -1, -2) + Q)
