"""Tests of teleop_sanfis.anfis: gradients, least squares, step-size rule, metrics, bad input."""

import numpy as np
import pytest

from teleop_sanfis import quadrature
from teleop_sanfis.anfis import (
    ANFIS,
    NotFittedError,
    _next_step_size,
    average_percentage_error,
    generalized_bell,
    ndei,
    rmse,
)
from teleop_sanfis.validation import sinc_benchmark_data, three_input_benchmark_data


def _perturbed_model(n_inputs, n_mfs, X, seed):
    """Model with premises moved off the symmetric genfis1 start, consequents by LSE."""
    rng = np.random.default_rng(seed)
    model = ANFIS(n_inputs, n_mfs).initialize_premises(X)
    model.set_parameters(
        mf_widths=model.mf_widths * rng.uniform(0.7, 1.3, model.mf_widths.shape),
        mf_slopes=model.mf_slopes * rng.uniform(0.7, 1.3, model.mf_slopes.shape),
        mf_centers=model.mf_centers + 0.1 * rng.uniform(-1, 1, model.mf_centers.shape))
    return model


def _central_difference(model, name, X, y, sample_weight, step=1e-6):
    base = getattr(model, name)
    numeric = np.zeros_like(base)
    for index in np.ndindex(base.shape):
        plus, minus = base.copy(), base.copy()
        plus[index] += step
        minus[index] -= step
        model.set_parameters(**{name: plus})
        e_plus = model.error_measure(X, y, sample_weight)
        model.set_parameters(**{name: minus})
        e_minus = model.error_measure(X, y, sample_weight)
        numeric[index] = (e_plus - e_minus) / (2.0 * step)
    model.set_parameters(**{name: base})
    return numeric


@pytest.mark.parametrize("n_inputs, n_mfs, weighted", [(2, 2, False), (3, 2, True),
                                                       (2, 3, True), (1, 4, False)])
def test_premise_gradient_matches_finite_differences(n_inputs, n_mfs, weighted):
    rng = np.random.default_rng(11)
    X = rng.uniform(-1.0, 1.0, (300, n_inputs))
    y = np.sin(2.0 * X.sum(axis=1)) + X[:, 0] ** 2
    model = _perturbed_model(n_inputs, n_mfs, X, seed=3)
    X[:3] = model.mf_centers[:, :3].T if n_mfs >= 3 else X[:3]   # samples exactly at centers
    model.fit_consequents(X, y)
    sample_weight = rng.uniform(0.2, 2.0, X.shape[0]) if weighted else None
    analytic = model.premise_gradient(X, y, sample_weight)
    for k, name in enumerate(("mf_widths", "mf_slopes", "mf_centers")):
        numeric = _central_difference(model, name, X, y, sample_weight)
        scale = np.max(np.abs(numeric))
        assert scale > 1e-6, "gradient vanished: the check would be vacuous"
        np.testing.assert_allclose(analytic[k], numeric, rtol=0, atol=1e-6 * scale, err_msg=name)


def test_membership_derivative_limits_at_center():
    # at x = c the MF is 1 and all three derivatives vanish (b > 1/2)
    X = np.array([[0.0], [0.0]])
    model = ANFIS(1, 2).set_parameters(mf_widths=[[1.0, 1.0]], mf_slopes=[[2.0, 2.0]],
                                       mf_centers=[[0.0, 1.0]],
                                       consequent_coefficients=np.zeros((2, 2)))
    grads = model.premise_gradient(X, np.array([1.0, 2.0]))
    assert np.all(np.isfinite(np.stack(grads)))
    np.testing.assert_allclose(model.membership(X)[0, 0], [1.0, 0.5])
    np.testing.assert_allclose(generalized_bell(0.0, 1.0, 2.0, 1.0), 0.5)


def test_least_squares_recovers_known_consequents_exactly():
    rng = np.random.default_rng(5)
    X = rng.uniform(-2.0, 2.0, (200, 3))
    truth = ANFIS(3, 2).initialize_premises(X)
    truth.set_parameters(mf_slopes=truth.mf_slopes * 1.3,
                         consequent_coefficients=rng.normal(size=(8, 4)))
    y = truth.predict(X)
    student = ANFIS(3, 2).set_parameters(mf_widths=truth.mf_widths, mf_slopes=truth.mf_slopes,
                                         mf_centers=truth.mf_centers)
    student.fit_consequents(X, y)
    np.testing.assert_allclose(student.consequent_coefficients, truth.consequent_coefficients,
                               rtol=1e-8, atol=1e-9)
    # weights do not matter for noiseless data from the model class
    student.fit_consequents(X, y, sample_weight=rng.uniform(0.1, 3.0, 200))
    np.testing.assert_allclose(student.consequent_coefficients, truth.consequent_coefficients,
                               rtol=1e-8, atol=1e-9)
    assert rmse(y, student.predict(X)) < 1e-10


@pytest.mark.parametrize("driver", ["gelsy", "gelsd"])
@pytest.mark.parametrize("ridge", [0.0, 0.3])
def test_weighted_least_squares_matches_normal_equations(driver, ridge):
    rng = np.random.default_rng(8)
    X = rng.uniform(0.0, 1.0, (120, 2))
    y = np.cos(3.0 * X[:, 0]) * X[:, 1] + 0.01 * rng.normal(size=120)
    w = rng.uniform(0.1, 2.0, 120)
    model = ANFIS(2, 3, ridge=ridge, least_squares_driver=driver).initialize_premises(X)
    model.fit_consequents(X, y, sample_weight=w)
    A = model._regressors(model._forward(X))
    theta = np.linalg.solve(A.T @ (w[:, None] * A) + ridge * np.eye(A.shape[1]), A.T @ (w * y))
    np.testing.assert_allclose(model.consequent_coefficients.ravel(), theta, rtol=1e-7,
                               atol=1e-9)


def test_single_epoch_fit_is_pure_least_squares_on_model_data():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1.0, 1.0, (150, 2))
    truth = ANFIS(2, 2).initialize_premises(X)
    truth.set_parameters(consequent_coefficients=rng.normal(size=(4, 3)))
    history = ANFIS(2, 2, epochs=1).fit(X, truth.predict(X)).history_
    assert history.train_rmse[0] < 1e-10
    assert history.n_epochs == 1


def test_one_epoch_moves_premises_by_normalized_gradient_step():
    X, z = sinc_benchmark_data()
    reference = ANFIS(2, 4).initialize_premises(X).fit_consequents(X, z)
    gradient = np.stack(reference.premise_gradient(X, z))
    expected = np.stack([reference.mf_widths, reference.mf_slopes, reference.mf_centers]) \
        - 0.01 * gradient / np.linalg.norm(gradient)
    model = ANFIS(2, 4, epochs=2, select="last")
    model.fit(X, z)      # epoch 2 starts from the stepped premises
    stepped = np.stack([model.mf_widths, model.mf_slopes, model.mf_centers])
    np.testing.assert_allclose(stepped, expected, rtol=1e-12, atol=1e-14)
    assert np.linalg.norm(stepped - np.stack([reference.mf_widths, reference.mf_slopes,
                                              reference.mf_centers])) == pytest.approx(0.01)


def test_step_size_rule_reproduces_matlab_log():
    # Training RMSE printed by MATLAB's anfis (third-party log, pastebin.com/ktpVJYDK)
    # with its messages: increases after epochs 5, 9, 13, 17, 21; decreases after 27, 31, 35.
    errors = np.array([
        0.526408, 0.521497, 0.51674, 0.512241, 0.508087, 0.504324, 0.500598, 0.497137,
        0.493688, 0.490005, 0.485432, 0.480021, 0.473408, 0.465153, 0.453594, 0.43889,
        0.421046, 0.40159, 0.382221, 0.365148, 0.350241, 0.338119, 0.33224, 0.33563,
        0.328952, 0.331637, 0.326748, 0.329037, 0.322979, 0.326925, 0.321856, 0.325369,
        0.319302, 0.323909, 0.318592])
    kappa, last_inc, last_dec = 0.01, 0, 0
    changes = {}
    for epoch in range(errors.size):
        new, last_inc, last_dec = _next_step_size(errors, epoch, kappa, last_inc, last_dec,
                                                  1.1, 0.9)
        if new != kappa:
            changes[epoch + 1] = round(new, 6)
        kappa = new
    assert changes == {5: 0.011, 9: 0.0121, 13: 0.01331, 17: 0.014641, 21: 0.016105,
                       27: 0.014495, 31: 0.013045, 35: 0.011741}


def test_fit_history_step_sizes_change_only_by_the_rule_factors():
    X, z = sinc_benchmark_data()
    history = ANFIS(2, 4, epochs=60).fit(X, z).history_
    assert history.step_size.shape == (60,)
    ratios = history.step_size[1:] / history.step_size[:-1]
    assert set(np.round(ratios, 12)) <= {1.0, 1.1, 0.9}
    assert history.step_size[3] == 0.01            # no change possible before epoch 5
    assert history.step_size[4] == pytest.approx(0.011)
    assert np.all(np.diff(history.train_rmse[:5]) < 0)


def test_selection_of_kept_parameters():
    Xt, yt, Xc, yc = three_input_benchmark_data()
    for select in ("train", "validation", "last"):
        model = ANFIS(3, 2, epochs=30, select=select)
        history = model.fit(Xt, yt, validation=(Xc, yc)).history_
        expected = {"train": np.argmin(history.train_rmse),
                    "validation": np.argmin(history.validation_rmse),
                    "last": 29}[select]
        assert history.selected_epoch == expected
        assert rmse(yc, model.predict(Xc)) == pytest.approx(history.validation_rmse[expected],
                                                            rel=1e-9)


def test_quadrature_error_rule_is_weighted_least_squares_with_rule_weights():
    t = np.linspace(0.0, 4.0, 41)
    X = np.column_stack([np.sin(t), np.cos(t)])
    y = np.sin(2.0 * t) + 0.3 * t
    simpson = ANFIS(2, 2, error_rule="simpson13").initialize_premises(X)
    simpson.fit_consequents(X, y)
    manual = ANFIS(2, 2).initialize_premises(X)
    manual.fit_consequents(X, y, sample_weight=quadrature.weights(41, 1.0, "simpson13"))
    uniform = ANFIS(2, 2).initialize_premises(X).fit_consequents(X, y)
    np.testing.assert_allclose(simpson.consequent_coefficients, manual.consequent_coefficients,
                               rtol=1e-9, atol=1e-12)
    assert not np.allclose(simpson.consequent_coefficients, uniform.consequent_coefficients)
    history = ANFIS(2, 2, epochs=5, error_rule="simpson13").fit(X, y).history_
    assert not np.allclose(history.train_rmse, history.train_weighted_rmse)
    for rule in ("rectangle", "trapezoid", "simpson38", "uniform"):
        assert ANFIS(2, 2, epochs=3, error_rule=rule).fit(X, y).history_.n_epochs == 3


def test_fit_is_deterministic_and_random_state_only_drives_jitter():
    X, z = sinc_benchmark_data()
    first = ANFIS(2, 4, epochs=15).fit(X, z).history_.train_rmse
    second = ANFIS(2, 4, epochs=15).fit(X, z).history_.train_rmse
    np.testing.assert_array_equal(first, second)
    jitter_a = ANFIS(2, 4, init_jitter=0.2, random_state=np.random.default_rng(1))
    jitter_b = ANFIS(2, 4, init_jitter=0.2, random_state=1)
    jitter_c = ANFIS(2, 4, init_jitter=0.2, random_state=2)
    for m in (jitter_a, jitter_b, jitter_c):
        m.initialize_premises(X)
    np.testing.assert_array_equal(jitter_a.mf_centers, jitter_b.mf_centers)
    assert not np.allclose(jitter_a.mf_centers, jitter_c.mf_centers)


def test_genfis1_initialization():
    X = np.array([[0.0, -1.0], [4.0, 1.0], [2.0, 0.0]])
    model = ANFIS(2, 3).initialize_premises(X)
    np.testing.assert_allclose(model.mf_centers, [[0, 2, 4], [-1, 0, 1]])
    np.testing.assert_allclose(model.mf_widths, [[1, 1, 1], [0.5, 0.5, 0.5]])
    np.testing.assert_allclose(model.mf_slopes, 2.0)
    # neighbouring MFs cross at 0.5 midway between centers
    np.testing.assert_allclose(model.membership(np.array([[1.0, -0.5]]))[0, :, :2], 0.5)
    assert model.rule_mf_indices.tolist()[:4] == [[0, 0], [0, 1], [0, 2], [1, 0]]


def test_normalized_firing_strengths_sum_to_one():
    X, _ = sinc_benchmark_data()
    model = ANFIS(2, 4).initialize_premises(X)
    np.testing.assert_allclose(model.firing_strengths(X).sum(axis=1), 1.0)
    raw = model.firing_strengths(X, normalized=False)
    assert raw.shape == (121, 16) and np.all(raw > 0)


def test_rmse_ape_and_ndei_match_known_answers():
    y = np.array([1.0, 2.0, 4.0])
    assert rmse(y, y + 0.5) == pytest.approx(0.5)
    assert average_percentage_error(y, 1.1 * y) == pytest.approx(10.0)
    assert ndei(y, y + np.std(y)) == pytest.approx(1.0)


# ----------------------------------------------------------------- bad input

@pytest.mark.parametrize("kwargs, match", [
    ({"n_inputs": 0}, "n_inputs"),
    ({"n_inputs": 3}, "n_inputs=3"),
    ({"n_inputs": 2, "epochs": 0}, "epochs"),
    ({"n_inputs": 2, "epochs": 2.5}, "epochs"),
    ({"n_inputs": 2, "select": "best"}, "select"),
    ({"n_inputs": 2, "warm_start": "yes"}, "warm_start"),
    ({"n_inputs": 2, "init_jitter": -0.1}, "init_jitter"),
    ({"n_inputs": 2, "max_rules": 0}, "max_rules"),
    ({"n_inputs": 2.0}, "n_inputs"),
    ({"n_inputs": 2, "n_mfs": 1}, "n_mfs"),
    ({"n_inputs": 2, "step_size": 0.0}, "step_size"),
    ({"n_inputs": 2, "step_increase": 0.9}, "step_increase"),
    ({"n_inputs": 2, "step_decrease": 1.5}, "step_decrease"),
    ({"n_inputs": 2, "ridge": -1.0}, "ridge"),
    ({"n_inputs": 2, "error_rule": "gauss"}, "error_rule"),
    ({"n_inputs": 2, "least_squares_driver": "gelss"}, "least_squares_driver"),
    ({"n_inputs": 2, "random_state": "seed"}, "random_state"),
    ({"n_inputs": 2, "random_state": -1}, "random_state"),
])
def test_bad_hyperparameters_are_stored_by_the_constructor_and_named_by_fit(kwargs, match):
    model = ANFIS(**kwargs)                      # scikit-learn convention: __init__ only stores
    assert model.get_params()[next(iter(kwargs))] == kwargs[next(iter(kwargs))]
    with pytest.raises(ValueError, match=match):
        model.fit(*_xy())


def _xy():
    rng = np.random.default_rng(0)
    return rng.uniform(size=(20, 2)), rng.uniform(size=20)


@pytest.mark.parametrize("mutate, match", [
    (lambda X, y: (X, y[:-1]), r"inconsistent numbers of samples: \[20, 19\]"),
    (lambda X, y: (X[:, :1], y), "X has 1 features, but ANFIS is expecting 2"),
    (lambda X, y: (X[None], y), "dim 3"),
    (lambda X, y: (np.where(np.arange(20)[:, None] == 3, np.nan, X), y), "X contains NaN"),
    (lambda X, y: (X, np.where(np.arange(20) == 3, np.inf, y)), "y contains infinity"),
    (lambda X, y: (X, np.c_[y, y]), "y should be a 1d array"),
])
def test_bad_training_data(mutate, match):
    X, y = mutate(*_xy())
    with pytest.raises(ValueError, match=match):
        ANFIS(2, epochs=2).fit(X, y)


@pytest.mark.parametrize("kwargs, match", [
    ({"validation": (np.zeros((3, 3)), np.zeros(3))}, "validation X"),
    ({"validation": (np.zeros((3, 2)), np.zeros(4))}, "validation y"),
    ({"validation": np.zeros(3)}, "validation"),
    ({"sample_weight": np.ones(19)}, "sample_weight"),
    ({"series": np.zeros(19)}, "series"),
    ({"series": np.r_[np.zeros(5), np.ones(10), np.zeros(5)]}, "contiguous"),
    ({"sample_weight": -np.ones(20)}, "sample_weight"),
    ({"sample_weight": np.zeros(20)}, "weights"),
])
def test_bad_fit_arguments(kwargs, match):
    X, y = _xy()
    with pytest.raises(ValueError, match=match):
        ANFIS(2, epochs=2).fit(X, y, **kwargs)


def test_select_validation_without_validation_data_raises_naming_validation():
    with pytest.raises(ValueError, match="validation"):
        ANFIS(2, epochs=2, select="validation").fit(*_xy())


def test_sample_weight_conflicts_with_quadrature_rule():
    X, y = _xy()
    with pytest.raises(ValueError, match="sample_weight"):
        ANFIS(2, epochs=2, error_rule="simpson13").fit(X, y, sample_weight=np.ones(20))


def test_predict_before_fit_and_wrong_columns():
    X, y = _xy()
    model = ANFIS(2)
    with pytest.raises(NotFittedError, match="fit"):
        model.predict(X)
    assert issubclass(NotFittedError, ValueError)
    model.set_params(epochs=2).fit(X, y)
    with pytest.raises(ValueError, match="X has 3 features, but ANFIS is expecting 2 features"):
        model.predict(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="NaN"):
        model.predict(np.full((1, 2), np.nan))
    with pytest.raises(ValueError, match="mf_widths"):
        model.set_parameters(mf_widths=np.ones((3, 2)))


# ----------------------------------------------------------------- SANFIS readings

def test_quadrature_error_weights_restart_on_every_series():
    from teleop_sanfis.anfis import error_weights
    series = np.repeat([0, 1], 7)
    w = error_weights(14, "simpson13", series)
    np.testing.assert_allclose(w[:7], quadrature.weights(7, 1.0, "simpson13"))
    np.testing.assert_allclose(w[7:], quadrature.weights(7, 1.0, "simpson13"))
    # run across the join, composite Simpson would give the join samples 2-4 weights
    assert not np.allclose(w, quadrature.weights(14, 1.0, "simpson13"))
    np.testing.assert_allclose(error_weights(14, "simpson13"), quadrature.weights(14, 1.0, "simpson13"))


def test_layer1_as_printed_weighs_the_first_signal_once_and_the_others_three_times():
    from teleop_sanfis.anfis import error_weights
    w = error_weights(9, "layer1_printed", np.repeat([0, 1, 2], 3))
    np.testing.assert_allclose(w, np.r_[np.full(3, 1 / 3), np.ones(6)])   # h/3 [e1^2 + 3 (e2^2 + e3^2)]
    np.testing.assert_allclose(error_weights(4, "layer1_printed"), 1 / 3)  # one signal: uniform


def test_fit_with_series_equals_explicit_per_series_weights():
    from teleop_sanfis.anfis import error_weights
    t = np.linspace(0.0, 4.0, 41)
    X = np.column_stack([np.sin(t), np.cos(t)])
    y = np.sin(2.0 * t) + 0.3 * t
    series = (np.arange(41) >= 20).astype(int)
    a = ANFIS(2, 2, epochs=3, error_rule="simpson13").fit(X, y, series=series)
    b = ANFIS(2, 2, epochs=3).fit(X, y, sample_weight=error_weights(41, "simpson13", series))
    np.testing.assert_allclose(a.consequent_coefficients, b.consequent_coefficients, rtol=1e-9, atol=1e-12)
