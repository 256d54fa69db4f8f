"""teleop_sanfis.passivity: (4)-(7) and the passivity observer against known answers, bad input."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from teleop_sanfis import passivity, quadrature
from teleop_sanfis.config import TeleopConfig


def test_energy_integral_of_a_lossless_mass_is_its_kinetic_energy():
    """M xdd = F0 cos(W t) from rest: int xd F dt = F0^2 sin^2(W t) / (2 M W^2) = kinetic energy."""
    mass, f0, w, h = 0.5, 2.0, 3.0, 1e-3
    t = np.arange(0.0, 4.0 + h / 2, h)
    velocity = f0 * np.sin(w * t) / (mass * w)
    force = f0 * np.cos(w * t)
    exact = f0**2 * np.sin(w * t) ** 2 / (2 * mass * w**2)
    np.testing.assert_allclose(passivity.energy_integral(velocity, force, h, "simpson13"), exact, atol=1e-10)
    np.testing.assert_allclose(passivity.energy_integral(velocity, force, h, "trapezoid"), exact, atol=5e-6)
    observer = passivity.energy_integral(velocity, force, h)        # Hannaford-Ryu, O(h)
    assert np.max(np.abs(observer - exact)) < 2e-3
    summary = passivity.passivity_summary(exact, gamma=0.0, tolerance=1e-12)
    assert summary["passive"] and summary["minimum"] == pytest.approx(0.0, abs=1e-15)


def test_energy_integral_of_a_damped_mass_is_storage_plus_dissipation():
    """M xdd + D xd = F0 from rest: int xd F0 dt = F0^2/D [t - M/D (1 - exp(-D t / M))]."""
    mass, damping, f0, h = 2.0, 0.8, 1.5, 1e-3
    t = np.arange(0.0, 10.0 + h / 2, h)
    velocity = f0 / damping * (1 - np.exp(-damping * t / mass))
    exact = f0**2 / damping * (t - mass / damping * (1 - np.exp(-damping * t / mass)))
    numeric = passivity.energy_integral(velocity, np.full_like(t, f0), h, "simpson13")
    np.testing.assert_allclose(numeric, exact, atol=1e-9)
    # the supplied energy = kinetic energy + dissipated energy
    dissipated = quadrature.cumulative(damping * velocity**2, h, "simpson13")
    np.testing.assert_allclose(numeric, 0.5 * mass * velocity**2 + dissipated, atol=1e-9)


@pytest.mark.parametrize("slave_damping", [0.0, 2.0])
def test_passivated_linear_master_slave_pair_matches_the_closed_form(slave_damping):
    """Linear pair: prescribed master motion, slave wheel with the passivation (6).

    With taubar_s = b qd_s - I Gamma qd_m the slave obeys I dTheta_s/dt = tauhat_s exactly.
    Damped (tauhat_s = -K Theta_s): Theta_s = Theta_0 exp(-K t / I) and
    int Theta_s tauhat_s dt = -1/2 I Theta_0^2 (1 - exp(-2 K t / I)) >= -gamma, gamma = V(0).
    Lossless (tauhat_s = F0 cos(W t)): int Theta_s tauhat_s dt = 1/2 I (Theta_s^2 - Theta_0^2).
    """
    cfg = TeleopConfig()
    inertia, bearing, gamma = cfg.wheel_inertia, cfg.wheel_friction, cfg.gamma
    amp, w_m, theta0, f0, w_f = 0.03, 1.3, 0.8, 0.5, 2.0

    def master(t):
        return amp * np.sin(w_m * t), amp * w_m * np.cos(w_m * t)

    def tauhat(t, big_theta):
        return -slave_damping * big_theta if slave_damping > 0 else f0 * np.cos(w_f * t)

    def rhs(t, y):
        phi, omega = y
        q_m, qd_m = master(t)
        _, big_theta = passivity.coordination_outputs(q_m, qd_m, phi, omega, gamma, gamma_master=0.0)
        _, taubar_s = passivity.passivation_inputs(cfg, np.array([qd_m, qd_m]), np.array([omega, omega]))
        tau_s = taubar_s[0] + tauhat(t, big_theta)
        return [omega, (tau_s - bearing * omega) / inertia]

    h = 1e-3
    t = np.arange(0.0, 3.0 + h / 2, h)
    q0 = master(0.0)[0]
    sol = solve_ivp(rhs, (0, t[-1]), [0.0, theta0 - gamma * q0], t_eval=t, rtol=1e-11, atol=1e-12)
    q_m, qd_m = master(t)
    _, big_theta = passivity.coordination_outputs(q_m, qd_m, sol.y[0], sol.y[1], gamma, gamma_master=0.0)
    energy = passivity.energy_integral(big_theta, tauhat(t, big_theta), h, "simpson13")
    v0 = 0.5 * inertia * theta0**2
    if slave_damping > 0:
        np.testing.assert_allclose(big_theta, theta0 * np.exp(-slave_damping * t / inertia), atol=1e-8)
        exact = -v0 * (1 - np.exp(-2 * slave_damping * t / inertia))
    else:
        exact = 0.5 * inertia * big_theta**2 - v0
    np.testing.assert_allclose(energy, exact, atol=1e-7)
    assert passivity.passivity_summary(energy, gamma=v0, tolerance=1e-7)["passive"]
    # the passivated slave is lossless from tauhat_s to Theta_s: supplied energy = storage change
    np.testing.assert_allclose(passivity.slave_storage(cfg, big_theta[:, None]) - v0, energy, atol=1e-7)


def test_passivation_inputs_take_one_sample_or_a_series_alike():
    cfg = TeleopConfig(gamma_master_cross=0.5)
    qd_m = np.array([[0.01, -0.02], [0.03, 0.0], [-0.01, 0.02]])
    qd_s = np.array([[2.0, 1.0], [-1.0, 0.5], [0.0, 3.0]])
    taubar_m, taubar_s = passivation = passivity.passivation_inputs(cfg, qd_m, qd_s)
    np.testing.assert_array_equal(taubar_m, -cfg.master_mass * cfg.gamma_master_cross * qd_s)
    np.testing.assert_array_equal(taubar_s, cfg.wheel_friction * qd_s - cfg.wheel_inertia * cfg.gamma * qd_m)
    for k in range(3):      # the per-sample call of the controller gives the same numbers
        for whole, sample in zip(passivation, passivity.passivation_inputs(cfg, qd_m[k], qd_s[k])):
            np.testing.assert_array_equal(sample, whole[k])
    assert passivity.passivation_inputs(cfg, 0.01, 2.0)[1] == pytest.approx(taubar_s[0, 0])


def test_paper_coordination_has_saddle_zero_dynamics():
    np.testing.assert_allclose(passivity.zero_dynamics_eigenvalues(3.0), [-3.0, 3.0])
    np.testing.assert_allclose(passivity.zero_dynamics_eigenvalues(4.0, gamma_master=1.0), [-2.0, 2.0])
    np.testing.assert_allclose(passivity.zero_dynamics_eigenvalues(4.0, gamma_master=0.0), [0.0, 0.0])
    theta_m, theta_s = passivity.coordination_outputs([1.0], [2.0], [3.0], [4.0], 0.5)
    assert theta_m[0] == 2.0 + 0.5 * 3.0 and theta_s[0] == 4.0 + 0.5 * 1.0


def test_force_feedback_gain_check_returns_the_margin_and_refuses_unstable_gains():
    assert passivity.check_force_feedback_gains(4.0, 3.0, 1.0) == pytest.approx(1.0 / 48.0)
    with pytest.raises(ValueError, match="unstable gains"):
        passivity.check_force_feedback_gains(4.0, 3.0, 7.0)
    with pytest.raises(ValueError, match="master_damping"):
        passivity.check_force_feedback_gains(0.0, 3.0, 1.0)


# ============================================================================ bad input

def test_passivity_functions_reject_bad_input():
    with pytest.raises(ValueError, match="same shape"):
        passivity.energy_integral(np.ones(5), np.ones(4), 0.01)
    with pytest.raises(ValueError, match="finite"):
        passivity.energy_integral(np.array([1.0, np.nan]), np.ones(2), 0.01)
    with pytest.raises(ValueError, match="h must be a positive"):
        passivity.energy_integral(np.ones(3), np.ones(3), 0.0)
    with pytest.raises(ValueError, match="same shape"):
        passivity.coordination_outputs([1.0, 2.0], [1.0], [1.0, 2.0], [1.0, 2.0], 1.0)
    with pytest.raises(ValueError, match="gamma must be positive"):
        passivity.coordination_outputs(1.0, 1.0, 1.0, 1.0, -1.0)
    with pytest.raises(ValueError, match="gamma must be a non-negative"):
        passivity.passivity_summary(np.zeros(3), gamma=-1.0)
    cfg = TeleopConfig()
    with pytest.raises(ValueError, match="same shape"):
        passivity.passivation_inputs(cfg, np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        passivity.passivation_inputs(cfg, np.zeros(2), np.array([0.0, np.nan]))
