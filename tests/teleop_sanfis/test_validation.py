"""Tests of teleop_sanfis.validation: Jang's (1993) benchmark data and ANFIS on small budgets."""

import numpy as np
import pytest

from teleop_sanfis.anfis import ANFIS, average_percentage_error, rmse
from teleop_sanfis.validation import (
    mackey_glass_benchmark_data,
    mackey_glass_series,
    sinc_benchmark_data,
    three_input_benchmark_data,
)


def test_benchmark_generators_match_jang_setups():
    X, z = sinc_benchmark_data()
    assert X.shape == (121, 2) and z[60] == 1.0 and X[60].tolist() == [0.0, 0.0]
    Xt, yt, Xc, yc = three_input_benchmark_data()
    assert Xt.shape == (216, 3) and Xc.shape == (125, 3)
    assert yt[0] == pytest.approx(16.0)                         # (1 + 1 + 1 + 1)^2
    Xt, yt, Xc, yc = mackey_glass_benchmark_data()
    assert Xt.shape == (500, 4) and Xc.shape == (500, 4)
    np.testing.assert_array_equal(Xt[6:, 0], Xt[:-6, 1])        # x(t-18) vs x(t-12) lags
    t, x = mackey_glass_series(t_max=300)
    assert x[0] == 1.2 and t[-1] == 300
    assert 0.2 < x[100:].min() and x.max() < 1.4
    assert ANFIS(4, 2).n_parameters == 104 and ANFIS(4, 2).n_rules == 16
    assert ANFIS(2, 4).n_parameters == 72 and ANFIS(3, 2).n_parameters == 50


def test_mackey_glass_rk4_step_size_converges():
    # halving dt changes the early series (before chaos amplifies differences) at O(dt^2):
    # the delayed half-step values are interpolated linearly.
    _, coarse = mackey_glass_series(t_max=60, dt=0.1)
    _, fine = mackey_glass_series(t_max=60, dt=0.05)
    _, finer = mackey_glass_series(t_max=60, dt=0.025)
    ratio = np.max(np.abs(coarse - fine)) / np.max(np.abs(fine - finer))
    assert 3.0 < ratio < 5.0


def test_anfis_beats_jangs_mackey_glass_errors_within_100_epochs():
    # Measured: epoch 1 (LSE only) training RMSE 0.00285; after 100 epochs training
    # 0.00143, checking 0.00137 (500 epochs: 0.00132 / 0.00130). Jang (1993) reports
    # about 0.0016 / 0.0015 after 500 epochs on his own integration of the series.
    Xt, yt, Xc, yc = mackey_glass_benchmark_data()
    history = ANFIS(4, 2, epochs=100).fit(Xt, yt, validation=(Xc, yc)).history_
    assert history.train_rmse[0] > 0.0025          # the premise steps must do the work
    assert history.train_rmse[-1] < 0.0017
    assert history.validation_rmse[-1] < 0.0017
    assert history.train_rmse[-1] < 0.6 * history.train_rmse[0]


def test_anfis_fits_the_sinc_surface_to_rmse_below_0_03_within_100_epochs():
    # Measured with step_size 0.1: RMSE 0.105 (epoch 1) -> 0.0210 after 100 epochs.
    X, z = sinc_benchmark_data()
    model = ANFIS(2, 4, epochs=100, step_size=0.1)
    history = model.fit(X, z).history_
    assert history.train_rmse[-1] < 0.03
    assert rmse(z, model.predict(X)) == pytest.approx(history.train_rmse.min())


def test_anfis_three_input_ape_stays_below_0_1_and_1_5_percent():
    # Measured after 200 epochs: APE 0.068 % (training), 1.198 % (checking).
    Xt, yt, Xc, yc = three_input_benchmark_data()
    model = ANFIS(3, 2, epochs=200)
    model.fit(Xt, yt)
    assert average_percentage_error(yt, model.predict(Xt)) < 0.1
    assert average_percentage_error(yc, model.predict(Xc)) < 1.5


def test_mackey_glass_series_rejects_bad_arguments():
    with pytest.raises(ValueError, match="t_max must be an integer"):
        mackey_glass_series(t_max=10.5)
    with pytest.raises(ValueError, match="t_max must be >= 1"):
        mackey_glass_series(t_max=0)
    with pytest.raises(ValueError, match="tau/dt must be integers"):
        mackey_glass_series(t_max=10, dt=0.3)
