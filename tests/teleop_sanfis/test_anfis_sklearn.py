"""scikit-learn's estimator checks on teleop_sanfis.anfis.ANFIS, and its estimator API."""

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.utils.estimator_checks import parametrize_with_checks

from teleop_sanfis.anfis import ANFIS
from teleop_sanfis.validation import sinc_benchmark_data

#: Checks expected to fail, each with its reason (run as xfail, so a fix is noticed). Not listed here:
#: check_array_api_input, which scikit-learn itself skips unless SCIPY_ARRAY_API=1 (ANFIS is numpy-only).
EXPECTED_FAILED_CHECKS = {
    "check_sample_weight_equivalence_on_dense_data": (
        "the check's data have 30 features; a grid-partition ANFIS with 2 MFs per input would "
        "need 2**30 rules, so fit raises ValueError (max_rules) instead"),
}


@parametrize_with_checks([ANFIS(epochs=3)], expected_failed_checks=lambda est: EXPECTED_FAILED_CHECKS)
def test_anfis_passes_the_scikit_learn_estimator_check(estimator, check):
    check(estimator)


def test_two_fits_with_the_same_random_state_give_identical_parameters():
    X, z = sinc_benchmark_data()
    for seed in (1, np.random.default_rng(1)):
        model = ANFIS(2, 4, epochs=5, init_jitter=0.2, random_state=seed)
        first = model.fit(X, z).get_parameters()
        second = model.fit(X, z).get_parameters()
        third = clone(model).fit(X, z).get_parameters()
        for name in first:
            np.testing.assert_array_equal(first[name], second[name])
            np.testing.assert_array_equal(first[name], third[name])
    other = ANFIS(2, 4, epochs=5, init_jitter=0.2, random_state=2).fit(X, z)
    assert not np.allclose(other.mf_centers, ANFIS(2, 4, epochs=5, init_jitter=0.2, random_state=1)
                           .fit(X, z).mf_centers)


def test_a_given_generator_is_not_consumed_by_fit():
    X, z = sinc_benchmark_data()
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    ANFIS(2, 4, epochs=2, init_jitter=0.2, random_state=rng).fit(X, z)
    assert rng.bit_generator.state == state


def test_fit_returns_self_with_the_history_and_params_round_trip():
    X, z = sinc_benchmark_data()
    model = ANFIS(2, 4, epochs=3)
    assert model.fit(X, z) is model
    assert model.history_.n_epochs == 3 and model.n_features_in_ == 2
    params = model.get_params()
    assert params["epochs"] == 3 and params["n_mfs"] == 4
    model.set_params(epochs=4, ridge=0.1)
    assert model.fit(X, z).history_.n_epochs == 4 and model.ridge == 0.1


def test_jitter_without_a_random_state_raises_naming_random_state():
    X, z = sinc_benchmark_data()
    with pytest.raises(ValueError, match="random_state"):
        ANFIS(2, 4, init_jitter=0.1).fit(X, z)


def test_a_rule_base_larger_than_max_rules_raises_naming_max_rules():
    X = np.random.default_rng(0).uniform(size=(20, 13))
    with pytest.raises(ValueError, match="max_rules"):
        ANFIS().fit(X, X[:, 0])


def test_the_unchecked_prediction_of_the_control_loop_equals_predict():
    X, z = sinc_benchmark_data()
    model = ANFIS(2, 4, epochs=2).fit(X, z)
    np.testing.assert_array_equal(model.predict_unchecked(X[:2]), model.predict(X[:2]))
    with pytest.raises(ValueError, match="shape"):
        model.predict_unchecked(X[:2, :1])
