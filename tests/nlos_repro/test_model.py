"""Model (1)-(6), (24): hand-computed values, symbolic = numeric, bad input."""

import math

import numpy as np
import pytest

from nlos_repro import model
from nlos_repro.config import SectionV

CFG = SectionV()
REC = CFG.receivers_array
C = CFG.c


def test_output_at_room_centre_is_zero_tdoa():
    # equidistant from all receivers: every TDOA vanishes; heading passes through
    z = model.output_map([0.0, 0.0, 1.234], REC, C)
    np.testing.assert_allclose(z, [0.0, 0.0, 0.0, 1.234], atol=1e-12)


def test_output_at_hand_computed_point():
    # robot at (0, -50): d1 = d3 = 50, d2 = d4 = 50*sqrt(5)
    z = model.output_map([0.0, -50.0, 0.0], REC, C)
    expected = 50 * (1 - math.sqrt(5)) / C
    np.testing.assert_allclose(z[:3], [expected, 0.0, expected], rtol=1e-13)
    # robot on receiver 1: d1 = 0, d2 = d3 = 100, d4 = 100*sqrt(2)
    z = model.output_map([-50.0, -50.0, 0.0], REC, C)
    np.testing.assert_allclose(z[:3], [-100 / C, -100 / C, -100 * math.sqrt(2) / C], rtol=1e-13)


def test_symbolic_equals_numeric_at_random_points():
    m = model.derive()
    rng = np.random.default_rng(7)
    subs_rec = {m.receivers[i, j]: CFG.receivers[i][j] for i in range(4) for j in range(2)}
    for pose in rng.uniform([-49, -49, -np.pi], [49, 49, np.pi], size=(5, 3)):
        subs = {m.c: C, **subs_rec, **{m.states[i]: pose[i] for i in range(3)}}
        sym = np.array(m.output.subs(subs).evalf(30), dtype=float).ravel()
        jac = np.array(m.jacobian.subs(subs).evalf(30), dtype=float)
        np.testing.assert_allclose(model.output_map(pose, REC, C), sym, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(model.output_jacobian(pose, REC, C), jac, rtol=1e-12, atol=1e-12)


def test_jacobian_matches_finite_differences():
    pose = np.array([17.0, -8.0, 0.3])
    jac = model.output_jacobian(pose, REC, C)
    h = 1e-6
    fd = np.stack([(model.output_map(pose + h * e, REC, C) - model.output_map(pose - h * e, REC, C)) / (2 * h)
                   for e in np.eye(3)], axis=1)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-8)


def test_jacobian_undefined_on_receiver():
    jac = model.output_jacobian([50.0, 50.0, 0.0], REC, C)
    assert np.isnan(jac[2, 0]) and np.isnan(jac[2, 1])  # z_3 involves receiver 4
    assert np.all(np.isfinite(jac[:2]))  # z_1, z_2 do not involve receiver 4
    np.testing.assert_array_equal(jac[3], [0, 0, 1])


def test_vectorised_shapes():
    states = np.zeros((7, 5, 3))
    assert model.output_map(states, REC, C).shape == (7, 5, 4)
    assert model.output_jacobian(states, REC, C).shape == (7, 5, 4, 3)
    assert model.input_matrix(np.zeros((7, 5))).shape == (7, 5, 3, 2)


def test_motion_step_hand_computed():
    x1 = model.motion([1.0, 2.0, np.pi / 2], [3.0, 0.1])
    np.testing.assert_allclose(x1, [1.0, 5.0, np.pi / 2 + 0.1], atol=1e-12)
    # (24): the actuator bias adds to the command; v adds to the state
    x2 = model.motion([0.0, 0.0, 0.0], [1.0, 0.0], f=[0.5, 0.2], v=[0.0, 1.0, 0.0])
    np.testing.assert_allclose(x2, [1.5, 1.0, 0.2], atol=1e-12)


def test_motion_matches_symbolic_24():
    m = model.derive()
    vals = {m.states[0]: 3.0, m.states[1]: -4.0, m.states[2]: 0.8, m.inputs[0]: 0.7, m.inputs[1]: -0.05,
            m.actuator_bias[0]: 0.1, m.actuator_bias[1]: 0.02,
            m.disturbance[0]: 0.3, m.disturbance[1]: -0.2, m.disturbance[2]: 0.01}
    sym = np.array(m.motion_with_actuator_bias.subs(vals).evalf(), dtype=float).ravel()
    num = model.motion([3.0, -4.0, 0.8], [0.7, -0.05], f=[0.1, 0.02], v=[0.3, -0.2, 0.01])
    np.testing.assert_allclose(num, sym, rtol=1e-13)


def test_paper_D_matrix():
    np.testing.assert_array_equal(np.array(model.derive().D, dtype=float), np.vstack([np.eye(3), np.zeros((1, 3))]))


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: model.output_map([0.0, 0.0], REC), "states"),
        (lambda: model.output_map([0.0, 0.0, 0.0], REC[:3]), "receivers"),
        (lambda: model.output_map([0.0, 0.0, 0.0], REC, -1.0), "c: propagation speed"),
        (lambda: model.motion([0.0, 0.0, 0.0], [1.0]), "u"),
        (lambda: model.motion([0.0, 0.0, 0.0], [1.0, 0.0], f=[1.0]), "f"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
