"""teleop_sanfis.dynamics: slip, traction, pure rolling, commands and terrain."""

import numpy as np
import pytest

from teleop_sanfis import dynamics
from teleop_sanfis.config import TeleopConfig


def test_zero_slip_ratio_is_pure_rolling_and_its_sign_is_the_tractions():
    r, floor = 0.1, 0.2
    omega = np.array([-8.0, -1.0, 0.5, 3.0, 10.0])
    assert np.all(dynamics.slip_ratio(omega, r * omega, r, floor) == 0.0)
    # driving forward (r omega >= v >= 0, above the floor): v = r omega (1 - s)
    omega = np.array([3.0, 10.0, 25.0])
    v = np.array([2.5, 9.0, 12.0]) * r
    s = dynamics.slip_ratio(omega, v, r, floor)
    np.testing.assert_allclose(v, r * omega * (1 - s), rtol=1e-12)
    assert np.all(s > 0)
    # the sign of the slip is the sign of the traction: braking and reversing give s < 0
    assert dynamics.slip_ratio(5.0, 0.6, r, floor) < 0 and dynamics.slip_ratio(-5.0, -0.4, r, floor) < 0
    assert dynamics.slip_ratio(1.0, 0.0, r, floor) == pytest.approx(0.1 / 0.2)   # floor at standstill
    assert dynamics.traction_force(0.0, 0.8, 0.1, 80.0) == 0.0
    assert dynamics.traction_force(-0.05, 0.8, 0.1, 80.0) < 0 < dynamics.traction_force(0.05, 0.8, 0.1, 80.0)


def test_coasting_robot_keeps_pure_rolling():
    """No torque, no resistance, no friction: slip stays 0, theta = 0, straight line at v0."""
    cfg = TeleopConfig(firm_rolling_resistance=0.0, wheel_friction=0.0, loose_patches=())
    plant = dynamics.TeleopPlant(cfg, dynamics.nominal_terrain(cfg),
                                 dynamics.WaypointCommand(((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))))
    x = plant.initial_state()
    v0 = 0.7
    x[6:8] = v0 / cfg.wheel_radius
    x[8] = v0
    u = dynamics.pack_inputs([0.0, 0.0], [0.0, 0.0])
    for k in range(200):
        x = plant.step(k * cfg.control_period, x, u)
    names = dynamics.STATE_NAMES
    t_end = 200 * cfg.control_period
    assert x[names.index("X")] == pytest.approx(v0 * t_end, rel=1e-12)
    assert x[names.index("Y")] == pytest.approx(0.0, abs=1e-12)
    assert x[names.index("v")] == pytest.approx(v0, rel=1e-12)
    theta = x[4:6] - x[14:16]
    assert np.max(np.abs(theta)) < 1e-10
    sig = plant.signals(t_end, x, u)
    assert np.max(np.abs(sig["slip"])) < 1e-12


def test_waypoint_command_interpolates_with_consistent_derivatives():
    cmd = dynamics.WaypointCommand(((0.0, 0.0, 0.0), (2.0, -0.04, 0.02), (3.0, -0.04, 0.02)))
    q, qd, qdd = cmd(np.array([0.0, 2.0, 5.0]))
    np.testing.assert_allclose(q, [[0.0, 0.0], [-0.04, 0.02], [-0.04, 0.02]])
    np.testing.assert_allclose(qd[[0, 2]], 0.0)
    t, eps = 0.7, 1e-6
    q_plus, qd_plus, _ = cmd(t + eps)
    q_minus, qd_minus, _ = cmd(t - eps)
    _, qd_t, qdd_t = cmd(t)
    np.testing.assert_allclose(qd_t, (q_plus - q_minus) / (2 * eps), rtol=1e-6)
    np.testing.assert_allclose(qdd_t, (qd_plus - qd_minus) / (2 * eps), rtol=1e-5)


def test_terrain_patches_are_smooth_and_one_sided():
    cfg = TeleopConfig(loose_patches=(("right", 2.0, 4.0),), patch_edge=0.2)
    terrain = dynamics.nominal_terrain(cfg)
    assert terrain.loose_fraction(0.0) == pytest.approx((0.0, 0.0), abs=1e-12)
    right, left = terrain.loose_fraction(3.0)
    assert right == pytest.approx(1.0, abs=1e-6) and left == 0.0
    assert terrain.loose_fraction(2.0)[0] == pytest.approx(0.5, abs=1e-6)
    (mu_r, _, crr_r), (mu_l, _, _) = terrain.soil(3.0)
    assert mu_r == pytest.approx(cfg.loose_friction, rel=1e-6) and mu_l == cfg.firm_friction
    assert crr_r == pytest.approx(cfg.loose_rolling_resistance, rel=1e-6)
