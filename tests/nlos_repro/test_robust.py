"""NLOS-robust localizers: IMM, Rao-Blackwellized PF, gated EKF (nlos_repro.estimators.robust)."""

import dataclasses
import itertools

import numpy as np
import pytest

from nlos_repro.config import SectionV
from nlos_repro.estimators.kalman import (
    ExtendedKalmanFilter,
    LinearGaussianModel,
    LocalizationModel,
    NLOSAwareExtendedKalmanFilter,
)
from nlos_repro.estimators.robust import (
    GatedExtendedKalmanFilter,
    InteractingMultipleModelFilter,
    NLOSSwitchingModel,
    RaoBlackwellizedParticleFilter,
    joint_modes,
    nlos_gains,
)
from nlos_repro.scenario import nlos_directions, simulate_localization

CFG = SectionV()
SHORT = dataclasses.replace(CFG, horizon=60, nlos_episodes=((2, 10.0, 40.0, 3.0), (1, 42.0, 58.0, 2.0)),
                            actuator_episodes=())


@pytest.fixture(scope="module")
def short():
    sc = simulate_localization(SHORT, 4, np.random.default_rng(21))
    model = LocalizationModel.from_config(SHORT, "pose")
    return sc, model, nlos_directions(SHORT, sc.timepts)


def _switching(model, **kw):
    args = {"p_on": 0.01, "p_off": 0.05, "bias_mean": 2.0, "bias_std": 1.0, "bias_walk_std": 0.1}
    args.update(kw)
    return NLOSSwitchingModel(model, **args)


# ----------------------------------------------------------------------------- structure


def test_gains_are_the_scenario_directions(short):
    _, model, D = short
    G = nlos_gains(model)
    on = (D != 0).any(axis=1)
    assert on.any()
    np.testing.assert_array_equal(D, on[:, None, :] * G[None])
    assert np.allclose(G[:3, 0], 1 / model.c) and np.allclose(G[3], 0)  # NLOS reference moves every TDOA


def test_joint_modes_and_transition_matrix():
    modes = joint_modes(4)
    assert modes.shape == (16, 4) and not modes[0].any() and len({tuple(m) for m in modes}) == 16
    assert joint_modes(4, max_nlos=2).shape == (11, 4)
    model = LocalizationModel.from_config(CFG, "pose")
    sw = _switching(model, p_on=0.1, p_off=0.3)
    Pi = sw.transition_matrix
    np.testing.assert_allclose(Pi.sum(axis=1), 1.0, atol=1e-14)
    chain = np.array([[0.9, 0.1], [0.3, 0.7]])
    full = chain
    for _ in range(3):
        full = np.kron(full, chain)  # bit order of joint_modes differs: compare as a set via indices
    idx = [int("".join(str(int(b)) for b in m), 2) for m in sw.modes]
    np.testing.assert_allclose(Pi, full[np.ix_(idx, idx)], atol=1e-15)
    stationary = 0.1 / 0.4
    np.testing.assert_allclose(sw.initial_probabilities @ sw.modes, np.full(4, stationary), atol=1e-14)


def test_input_validation():
    model = LocalizationModel.from_config(CFG, "pose")
    with pytest.raises(ValueError, match="p_on"):
        _switching(model, p_on=1.5)
    with pytest.raises(ValueError, match="bias_model"):
        _switching(model, bias_model="cauchy")
    with pytest.raises(ValueError, match="bias_std"):
        _switching(model, bias_std=0.0)
    with pytest.raises(ValueError, match="gains"):
        _switching(model, gains=np.ones((3, 4)))
    with pytest.raises(ValueError, match="max_nlos"):
        _switching(model, max_nlos=5)
    with pytest.raises(ValueError, match="n_particles"):
        RaoBlackwellizedParticleFilter(_switching(model), 0)
    with pytest.raises(ValueError, match="window"):
        GatedExtendedKalmanFilter(model, 3.0, 0)
    with pytest.raises(ValueError, match="threshold"):
        GatedExtendedKalmanFilter(model, np.nan, 3)
    with pytest.raises(TypeError, match="switching"):
        InteractingMultipleModelFilter(model)
    imm = InteractingMultipleModelFilter(_switching(model, max_nlos=1))
    Z, U = np.zeros((1, 3, 4)), np.zeros((1, 2, 2))
    with pytest.raises(ValueError, match="forced_modes"):
        imm.run(Z, U, forced_modes=np.ones((3, 4), dtype=bool))
    with pytest.raises(ValueError, match="measurements"):
        imm.run(np.zeros((1, 3, 3)), U)


@pytest.mark.parametrize(("field", "value"), [("nlos_p_on", 1.5), ("nlos_p_off", -0.1), ("nlos_bias_model", "x"),
                                            ("nlos_bias_std", 0.0), ("nlos_max_simultaneous", 5),
                                            ("rbpf_particles", 0), ("gate_window", 0), ("gate_threshold", float("nan"))])
def test_config_fields_validated(field, value):
    from nlos_repro.config import ConfigError

    with pytest.raises(ConfigError, match=field):
        dataclasses.replace(CFG, **{field: value})


# ----------------------------------------------------------------------------- known answers


def test_imm_without_nlos_is_the_ekf(short):
    sc, model, _ = short
    ekf = ExtendedKalmanFilter(model).run(sc.measurements, sc.inputs)
    imm = InteractingMultipleModelFilter(_switching(model, p_on=0.0, initial_nlos_probability=0.0)).run(
        sc.measurements, sc.inputs)
    np.testing.assert_allclose(imm.states[..., :3], ekf.states, rtol=0, atol=1e-10)
    np.testing.assert_allclose(imm.predicted[..., :3], ekf.predicted, rtol=0, atol=1e-10)
    assert np.all(imm.nlos_probability == 0) and np.all(imm.states[..., 3:] == 0)


def test_imm_forced_on_the_true_modes_is_the_genie(short):
    sc, model, D = short
    genie = NLOSAwareExtendedKalmanFilter(model, D, nlos_variance=1e4).run(sc.measurements, sc.inputs)
    sw = _switching(model, bias_model="free", bias_mean=0.0, bias_std=100.0)
    imm = InteractingMultipleModelFilter(sw).run(sc.measurements, sc.inputs, forced_modes=(D != 0).any(axis=1))
    np.testing.assert_allclose(imm.states[..., :3], genie.states, rtol=0, atol=1e-7)
    np.testing.assert_allclose(imm.predicted[..., :3], genie.predicted, rtol=0, atol=1e-7)


def _linear(seed=3):
    rng = np.random.default_rng(seed)
    F = np.array([[1.0, 0.2], [0.0, 0.9]])
    B = np.array([[0.0], [1.0]])
    H = np.array([[1.0, 0.0], [0.5, 1.0]])
    Q = np.diag([0.05, 0.1])
    R = np.diag([0.2, 0.3])
    lm = LinearGaussianModel(F, B, H, Q, R, np.array([0.5, -0.5]), np.diag([1.0, 0.5]))
    g = np.array([[1.0], [0.4]])
    return lm, g, rng


@pytest.mark.parametrize("rate", [False, True])
def test_imm_forced_nlos_random_walk_is_the_bias_augmented_kalman_filter(rate):
    """Always-NLOS receiver with a random-walk bias (and rate) = KF with the bias (and rate) as states."""
    lm, g, rng = _linear()
    kw = {"bias_rate_std": 0.3, "bias_rate_walk_std": 0.05} if rate else {}
    sw = NLOSSwitchingModel(lm, g, p_on=0.1, p_off=0.1, bias_mean=1.5, bias_std=0.7, bias_walk_std=0.2, **kw)
    assert sw.n_states == (4 if rate else 3)
    T, R = 12, 3
    U = rng.standard_normal((R, T, 1))
    Z = rng.standard_normal((R, T + 1, 2)) + 2.0
    est = InteractingMultipleModelFilter(sw).run(Z, U, forced_modes=np.ones((T + 1, 1), dtype=bool))
    k = 2 if rate else 1
    A_b = np.array([[1.0, 1.0], [0.0, 1.0]])[:k, :k]
    F = np.block([[lm.F, np.zeros((2, k))], [np.zeros((k, 2)), A_b]])
    H = np.hstack([lm.H, g, np.zeros((2, k - 1))])
    Q = np.diag([0.05, 0.1, 0.2**2, 0.05**2][:2 + k])
    P0 = np.diag([1.0, 0.5, 0.7**2, 0.3**2][:2 + k])
    aug = LinearGaussianModel(F, np.vstack([lm.B, np.zeros((k, 1))]), H, Q, lm.noise_cov,
                              np.array([0.5, -0.5, 1.5, 0.0][:2 + k]), P0)
    kf = ExtendedKalmanFilter(aug).run(Z, U)
    np.testing.assert_allclose(est.states, kf.states[..., :3], rtol=0, atol=1e-11)
    np.testing.assert_allclose(est.predicted, kf.predicted[..., :3], rtol=0, atol=1e-11)


def _exact_mixture_mean(lm, g, sw, Z, U):
    """E[x_T | Z] by enumerating every mode sequence (free bias model), each by Gaussian conditioning."""
    T1 = Z.shape[0]
    n, m = lm.n_states, lm.n_outputs
    # xi = [x0, w_0..w_{T-1}];  x_t = A_t xi + c_t
    dim = n * T1
    S_xi = np.zeros((dim, dim))
    S_xi[:n, :n] = lm.initial_cov
    for k in range(1, T1):
        S_xi[n * k:n * (k + 1), n * k:n * (k + 1)] = lm.process_cov
    mean_xi = np.concatenate([lm.initial_mean, np.zeros(dim - n)])
    A, c = [], []
    At, ct = np.zeros((n, dim)), np.zeros(n)
    At[:, :n] = np.eye(n)
    for t in range(T1):
        A.append(At.copy())
        c.append(ct.copy())
        if t < T1 - 1:
            At = lm.F @ At
            At[:, n * (t + 1):n * (t + 2)] += np.eye(n)
            ct = lm.F @ ct + lm.B @ U[t]
    AZ = np.vstack([lm.H @ a for a in A])
    x_mean = [a @ mean_xi + cc for a, cc in zip(A, c)]
    log_post, means = [], []
    P0 = sw.initial_nlos_probability
    for seq in itertools.product((0, 1), repeat=T1):
        lp = np.log(P0 if seq[0] else 1 - P0)
        for a, b in itertools.pairwise(seq):
            lp += np.log(sw.transition_matrix[a, b])
        mz = np.concatenate([lm.H @ x_mean[t] + seq[t] * sw.bias_mean * g[:, 0] for t in range(T1)])
        SZ = AZ @ S_xi @ AZ.T
        for t in range(T1):
            SZ[m * t:m * (t + 1), m * t:m * (t + 1)] += lm.noise_cov + seq[t] * sw.bias_std**2 * g @ g.T
        r = Z.ravel() - mz
        sol = np.linalg.solve(SZ, r)
        lp += -0.5 * (r @ sol + np.linalg.slogdet(SZ)[1])
        cov_xz = A[-1] @ S_xi @ AZ.T
        means.append(x_mean[-1] + cov_xz @ sol)
        log_post.append(lp)
    w = np.exp(np.array(log_post) - max(log_post))
    return (w / w.sum()) @ np.array(means)


def test_rbpf_matches_the_exact_mixture_on_a_linear_model():
    """Free NLOS offsets on a linear model: the exact posterior mean is a sum over 2^(T+1) Kalman problems."""
    lm, g, rng = _linear(5)
    sw = NLOSSwitchingModel(lm, g, p_on=0.3, p_off=0.4, bias_model="free", bias_mean=2.0, bias_std=1.0)
    T = 4
    U = rng.standard_normal((T, 1))
    Z = rng.standard_normal((T + 1, 2)) + np.array([1.0, 1.5])
    exact = _exact_mixture_mean(lm, g, sw, Z, U)
    runs = 20
    est = RaoBlackwellizedParticleFilter(sw, 500).run(np.broadcast_to(Z, (runs,) + Z.shape),
                                                      np.broadcast_to(U, (runs,) + U.shape), np.random.default_rng(7))
    final = est.states[:, -1, :2]
    spread = final.std(axis=0, ddof=1) / np.sqrt(runs)
    assert np.all(np.abs(final.mean(axis=0) - exact) < 4 * spread + 1e-3), (final.mean(axis=0), exact, spread)
    # the IMM is exact at t = 0 (one mixture, no merging yet) and close afterwards
    imm = InteractingMultipleModelFilter(sw).run(Z[None], U[None])
    exact0 = _exact_mixture_mean(lm, g, sw, Z[:1], U[:0])
    np.testing.assert_allclose(imm.states[0, 0, :2], exact0, atol=1e-12)
    assert np.all(np.abs(imm.states[0, -1, :2] - exact) < 0.2)


def test_rbpf_without_nlos_is_the_ekf(short):
    sc, model, _ = short
    ekf = ExtendedKalmanFilter(model).run(sc.measurements, sc.inputs)
    est = RaoBlackwellizedParticleFilter(_switching(model, p_on=0.0, initial_nlos_probability=0.0), 5).run(
        sc.measurements, sc.inputs, np.random.default_rng(0))
    np.testing.assert_allclose(est.states[..., :3], ekf.states, rtol=0, atol=1e-10)
    np.testing.assert_allclose(est.predicted[..., :3], ekf.predicted, rtol=0, atol=1e-10)


def test_gate_extremes(short):
    sc, model, _ = short
    ekf = ExtendedKalmanFilter(model).run(sc.measurements, sc.inputs)
    never = GatedExtendedKalmanFilter(model, np.inf, 5).run(sc.measurements, sc.inputs)
    np.testing.assert_allclose(never.states, ekf.states, rtol=0, atol=1e-12)
    assert not never.nlos_probability.any()
    always = GatedExtendedKalmanFilter(model, -np.inf, 1, max_flagged=1).run(sc.measurements, sc.inputs)
    # one flag per step, the receiver with the largest statistic: the genie told that set
    flagged = always.nlos_probability.astype(bool)
    assert np.all(flagged.sum(axis=-1) == 1)
    for r in range(sc.n_runs):
        D = flagged[r][:, None, :] * nlos_gains(model)[None]
        genie = NLOSAwareExtendedKalmanFilter(model, D).run(sc.measurements[r:r + 1], sc.inputs[r:r + 1])
        np.testing.assert_allclose(always.states[r], genie.states[0], rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------- behaviour


def test_nlos_detected_and_error_reduced(short):
    """On the short scenario the IMM and RBPF beat the plain EKF; all find the episode of receiver 2."""
    sc, model, _ = short
    ekf = ExtendedKalmanFilter(model).run(sc.measurements, sc.inputs)
    sw = _switching(model)
    ests = {"imm": InteractingMultipleModelFilter(sw).run(sc.measurements, sc.inputs),
            "rbpf": RaoBlackwellizedParticleFilter(sw, 30).run(sc.measurements, sc.inputs, np.random.default_rng(1)),
            "gate": GatedExtendedKalmanFilter(model, 3.0, 5, max_flagged=1).run(sc.measurements, sc.inputs)}
    base = ekf.average_localization_error(sc.states)
    for name, est in ests.items():
        assert est.nlos_probability[:, 1:8].mean() < 0.2, name  # no NLOS before 10 s
        if name == "gate":  # detects the episode, cannot tell receiver 2 from 3 (module docstring)
            assert est.nlos_probability[:, 25:38].max(axis=-1).mean() > 0.5
            continue
        assert est.average_localization_error(sc.states) < 0.8 * base, name
        assert est.nlos_probability[:, 25:38, 1].mean() > 0.5, name  # receiver 2, mid-episode


def test_run_baselines_names(short):
    from nlos_repro.localization import run_baselines

    sc, _, _ = short
    out = run_baselines(SHORT, sc, np.random.default_rng(3), filters=("IMM", "RBPF", "gated EKF"), kinds=("pose",))
    for name in ("IMM", "RBPF", "gated EKF"):
        est = out[(name, "pose")]
        assert est.states.shape[:2] == sc.states.shape[:2] and est.nlos_probability.shape == sc.states.shape[:2] + (4,)
    with pytest.raises(ValueError, match="kinds"):
        run_baselines(SHORT, sc, None, filters=("IMM",), kinds=("augmented",))
