"""Teleoperation study: configuration, dynamics, passivity (known answers), experiment, bad input."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from teleop_sanfis import dynamics, experiment, passivity, quadrature
from teleop_sanfis.anfis import ANFIS
from teleop_sanfis.config import ConfigError, Deviation, TeleopConfig, deviations


def _short_config(**changes):
    """A 4 s test / 4 s training configuration for fast closed-loop tests."""
    base = dict(test_waypoints=((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (2.0, -0.03, -0.02)),
                test_horizon=4.0, training_horizon=4.0, epochs=3,
                loose_patches=(("both", 0.3, 0.8), ("right", 1.0, 1.5)))
    base.update(changes)
    return TeleopConfig(**base)


# ============================================================================ configuration

def test_default_config_is_valid_and_frozen():
    cfg = TeleopConfig()
    assert cfg.passivity_margin <= 1.0
    assert cfg.sampled_loop_spectral_radius() < 1.0
    assert cfg.traction_stiffness_rate() * cfg.integration_step <= 2.5
    assert cfg.wheel_normal_load == pytest.approx(0.5 * 0.8 * 20.0 * 9.81)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.gamma = 1.0
    assert TeleopConfig(training_hold=[1.0, 2.0]).training_hold == (1.0, 2.0)


def test_deviations_cover_every_open_value():
    devs = deviations(TeleopConfig())
    assert len(devs) >= 15 and all(isinstance(d, Deviation) for d in devs)
    for d in devs:
        assert d.field and d.equation and d.paper and d.used and d.reason
    names = " ".join(d.field for d in devs)
    for field in ("gamma_master_cross", "master_mass", "n_mfs", "SANFIS", "theta", "control_period"):
        assert field in names


@pytest.mark.parametrize("changes, field, reason", [
    ({"master_mass": 0.0}, "master_mass", "positive"),
    ({"wheel_radius": -0.1}, "wheel_radius", "positive"),
    ({"human_damping": float("nan")}, "human_damping", "finite"),
    ({"n_mfs": 1}, "n_mfs", "at least 2"),
    ({"epochs": 0}, "epochs", ">= 1"),
    ({"force_feedback_gain": 10.0}, "force_feedback_gain", "unstable gains"),
    ({"slave_damping_gain": 100.0}, "slave_damping_gain", "unstable gains"),
    ({"slave_stiffness_gain": 2000.0}, "slave_damping_gain", "spectral radius"),
    ({"control_period": 0.02, "substeps": 1}, "substeps", "too long"),
    ({"test_waypoints": ((0.0, 0.0, 0.0), (1.0, -0.2, 0.0))}, "test_waypoints", "workspace"),
    ({"test_waypoints": ((0.5, 0.0, 0.0), (1.0, 0.0, 0.0))}, "test_waypoints", "start at 0"),
    ({"loose_patches": (("middle", 1.0, 2.0),)}, "loose_patches", "side"),
    ({"loose_patches": (("both", 2.0, 1.0),)}, "loose_patches", "start < end"),
    ({"training_level_max": 0.1}, "training_level_max", "workspace"),
    ({"loose_friction": 0.9}, "loose_friction", "grip"),
    ({"test_horizon": 40.005}, "control_period", "multiples"),
    ({"substeps": 2.0}, "substeps", "integer"),
])
def test_config_errors_name_the_field(changes, field, reason):
    with pytest.raises(ConfigError, match=reason) as info:
        TeleopConfig(**changes)
    assert info.value.field == field


# ============================================================================ dynamics

def test_slip_ratio_zero_is_pure_rolling():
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


def test_rk4_agrees_with_radau_on_a_closed_loop_replay():
    cfg = _short_config()
    noise = experiment.draw_noise(cfg, 400, np.random.default_rng(0))
    terrain = dynamics.nominal_terrain(cfg)
    run = experiment.simulate(cfg, terrain, dynamics.WaypointCommand(cfg.test_waypoints),
                              experiment.TeleopController(cfg), noise)
    check = experiment.integration_check(cfg, run, terrain, horizon=1.0)
    diff = check["max_abs_difference"]
    assert diff["omega_R"] < 1e-4 and diff["v"] < 1e-5 and diff["q_m_R"] < 1e-8
    assert check["horizon"] == pytest.approx(1.0)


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


# ============================================================================ passivity: known answers

def test_energy_integral_lossless_mass_cosine_force():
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


def test_energy_integral_damped_mass_constant_force():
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
def test_passivated_linear_master_slave_pair_closed_form(slave_damping):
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


def test_paper_coordination_has_saddle_zero_dynamics():
    np.testing.assert_allclose(passivity.zero_dynamics_eigenvalues(3.0), [-3.0, 3.0])
    np.testing.assert_allclose(passivity.zero_dynamics_eigenvalues(4.0, gamma_master=1.0), [-2.0, 2.0])
    np.testing.assert_allclose(passivity.zero_dynamics_eigenvalues(4.0, gamma_master=0.0), [0.0, 0.0])
    theta_m, theta_s = passivity.coordination_outputs([1.0], [2.0], [3.0], [4.0], 0.5)
    assert theta_m[0] == 2.0 + 0.5 * 3.0 and theta_s[0] == 4.0 + 0.5 * 1.0


def test_plant_energy_states_and_coupled_passivity():
    """From rest gamma = 0: the master's (5) is a passive mechanical system (>= 0 exactly), the
    coupled supply stays above 0 up to sampling effects, and P5_m = storage + damping losses."""
    # without noise qd_m is smooth between samples, so the sampled dissipation is accurate
    cfg = _short_config(human_tremor_std=0.0, encoder_speed_noise=0.0, device_velocity_noise=0.0)
    noise = experiment.draw_noise(cfg, 400, np.random.default_rng(3))
    run = experiment.simulate(cfg, dynamics.nominal_terrain(cfg), dynamics.WaypointCommand(cfg.test_waypoints),
                              experiment.TeleopController(cfg), noise)
    report = experiment.passivity_report(run, cfg)
    s = report["summary"]
    assert s["P5_m"]["minimum"] >= -1e-12 and s["P5_m"]["gamma"] == 0.0
    assert s["P_coupled"]["minimum"] > -1e-4
    qd_m = run.state_pair("qd_m")
    dissipated = quadrature.cumulative(cfg.master_damping * np.sum(qd_m**2, axis=1), cfg.control_period, "simpson13")
    np.testing.assert_allclose(report["series"]["P5_m"], report["series"]["storage_m"] + dissipated, atol=2e-6)
    # the physical two-port is not passive: the motors, not the operator, drive the robot
    assert s["physical_two_port"]["minimum"] < 0


def test_force_feedback_gain_check():
    assert passivity.check_force_feedback_gains(4.0, 3.0, 1.0) == pytest.approx(1.0 / 48.0)
    with pytest.raises(ValueError, match="unstable gains"):
        passivity.check_force_feedback_gains(4.0, 3.0, 7.0)
    with pytest.raises(ValueError, match="master_damping"):
        passivity.check_force_feedback_gains(0.0, 3.0, 1.0)


# ============================================================================ experiment

def test_controller_accumulates_with_the_methods_rule():
    cfg = _short_config()
    noise = experiment.draw_noise(cfg, 400, np.random.default_rng(5))
    for rule in ("rectangle", "simpson13"):
        run = experiment.simulate(cfg, dynamics.nominal_terrain(cfg), dynamics.WaypointCommand(cfg.test_waypoints),
                                  experiment.TeleopController(cfg, rule), noise)
        expected = quadrature.cumulative(run.big_theta_s_measured, cfg.control_period, rule, axis=0)
        np.testing.assert_allclose(run.e_s_controller, expected, atol=1e-12)


def test_convergence_time_known_answer():
    t = np.arange(0.0, 10.0, 0.01)
    error = np.exp(-t)
    assert experiment.convergence_time(t, error, 0.1) == pytest.approx(math.log(10.0), abs=0.011)
    assert experiment.convergence_time(t, np.zeros_like(t), 0.1) == 0.0
    assert experiment.convergence_time(t, np.ones_like(t), 0.1) is None
    np.testing.assert_allclose(experiment.moving_rms(np.full((5, 1), 2.0), 3), 2.0)


def test_training_data_and_compensator():
    cfg = _short_config(training_horizon=20.0)
    noise = experiment.draw_noise(cfg, 2000, np.random.default_rng(2))
    terrain = dynamics.nominal_terrain(cfg)
    run = experiment.simulate(cfg, terrain, dynamics.random_command(cfg, np.random.default_rng(4)),
                              experiment.TeleopController(cfg), noise, horizon=cfg.training_horizon)
    X, y = experiment.training_data(run, cfg)
    assert X.shape == (2 * 1999, 3) and y.shape == (2 * 1999,)
    # the target is the wheel load r F, seen through the noise of the differentiated wheel speed
    true_load = cfg.wheel_radius * run.traction[:-1]
    assert np.corrcoef(y[:1999], true_load[:, 0])[0, 1] > 0.4
    np.testing.assert_allclose(X[:1999, 1], -cfg.gamma * (run.state_pair("qd_m")[:-1, 0]
                                                          + noise.device_velocity[:1999, 0]))
    result = experiment.train_compensator(X, y, cfg, "simpson13", np.random.default_rng(0))
    assert result.model.error_rule == "simpson13" and result.epochs_to_converge >= 1
    assert result.train_weighted_rmse.size == cfg.epochs


def test_run_seed_is_deterministic():
    cfg = _short_config()
    a = experiment.run_seed(cfg, 1, ("baseline", "ANFIS", "SANFIS"))
    b = experiment.run_seed(cfg, 1, ("baseline", "ANFIS", "SANFIS"))
    assert a.statistics == b.statistics and a.convergence == b.convergence
    assert a.terrain == b.terrain
    c = experiment.run_seed(cfg, 2, ("baseline",))
    assert c.terrain != a.terrain


def test_monte_carlo_tables_and_payload(tmp_path):
    from teleop_sanfis.results import read_results, write_results

    cfg = _short_config()
    mc = experiment.monte_carlo(cfg, 2, ("baseline", "ANFIS", "SANFIS"))
    payload = experiment.results_payload(mc, quick=True)
    for key in ("table1", "table2", "table3", "table4", "verdicts", "passivity", "deviations"):
        assert key in payload
    assert set(payload["table3"]) == {"q_m", "qd_m", "qdd_m"}
    assert payload["table2"]["theta"]["methods"]["SANFIS"]["paper"] == pytest.approx(4.8529e-06)
    write_results("teleop", payload, headline={"x": 1}, directory=tmp_path)
    doc = read_results("teleop", directory=tmp_path)
    assert doc["monte_carlo"]["n_seeds"] == 2
    verdict = doc["verdicts"]["table4:qd_s"]["verdict"]
    assert verdict in ("reproduced", "direction only", "contradicted", "not reproduced (no difference resolved)")


# ============================================================================ bad input

def test_training_rejects_bad_data():
    cfg = _short_config()
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 3))
    y = rng.normal(size=50)
    with pytest.raises(ValueError, match="y has 49 samples but X has 50"):
        experiment.train_compensator(X, y[:-1], cfg, None, rng)
    with pytest.raises(ValueError, match=r"X must have shape \(n_samples, 3\)"):
        experiment.train_compensator(X[:, :2], y, cfg, None, rng)
    X_nan = X.copy()
    X_nan[3, 1] = np.nan
    with pytest.raises(ValueError, match="X contains 1 NaN"):
        experiment.train_compensator(X_nan, y, cfg, None, rng)
    y_inf = y.copy()
    y_inf[0] = np.inf
    with pytest.raises(ValueError, match="y contains 1 NaN or inf"):
        experiment.train_compensator(X, y_inf, cfg, None, rng)
    with pytest.raises(ValueError, match="n_mfs must be >= 2"):
        ANFIS(3, n_mfs=1)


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


def test_simulation_and_experiment_reject_bad_input():
    cfg = _short_config()
    noise = experiment.draw_noise(cfg, 100, np.random.default_rng(0))
    terrain = dynamics.nominal_terrain(cfg)
    command = dynamics.WaypointCommand(cfg.test_waypoints)
    controller = experiment.TeleopController(cfg)
    with pytest.raises(ValueError, match="whole number of control periods"):
        experiment.simulate(cfg, terrain, command, controller, noise, horizon=0.505)
    with pytest.raises(ValueError, match="noise has 100 samples"):
        experiment.simulate(cfg, terrain, command, controller, noise, horizon=2.0)
    with pytest.raises(ValueError, match="tau_s must have shape"):
        dynamics.pack_inputs([0.0, 0.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="rng must be a numpy.random.Generator"):
        dynamics.random_terrain(cfg, 42)
    with pytest.raises(ValueError, match="methods must be"):
        experiment.run_seed(cfg, 0, ("ANFIS", "fuzzy-magic"))
    with pytest.raises(ValueError, match="rule must be one of"):
        experiment.TeleopController(cfg, "midpoint")
    with pytest.raises(ValueError, match="band must be positive"):
        experiment.convergence_time(np.arange(3.0), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="waypoints must have shape"):
        dynamics.WaypointCommand([[0.0, 1.0]])
