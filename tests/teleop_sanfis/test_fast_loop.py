"""The float closed loop of :func:`teleop_sanfis.controller.simulate` against the reference loop.

The reference is the loop one control period at a time through
:meth:`TeleopController.control` on numpy arrays (``controller._closed_loop_reference``), with
the classic RK4 on arrays (``_reference_step``) of the plant's right-hand side written out
below from the model equations, as it stood before the plant's derivative became a closure
(``_reference_rhs``). The fast path must give the same run, bit for bit, for every compensator
kind and accumulator rule, on a terrain whose patches the short run crosses. For every kind but
a plain callable that path is the compiled loop of ``teleop_sanfis.kernel`` (numba); the tests
at the end compare the compiled kernels with the Python code they transcribe, bit for bit.
"""

import math

import numpy as np
import pytest

from teleop_sanfis import controller, dynamics, training
from teleop_sanfis.compensators import ObserverCompensator, PerfectCompensator
from teleop_sanfis.config import TeleopConfig

HORIZON = 3.0       # s: 300 control periods (the manoeuvre command starts, speeds up and turns)


def _reference_rhs(plant, t, x, u):
    """The plant's right-hand side, written out directly (the model equations of dynamics.py)."""
    c = plant.cfg
    x, u = list(map(float, x)), list(map(float, u))
    (q_r, q_l, dq_r, dq_l, ph_r, ph_l, om_r, om_l, v, w, _x, _y, psi, dist) = x[:14]
    (tm_r, tm_l, ts_r, ts_l, bm_r, bm_l, bs_r, bs_l, dh_r, dh_l, nh_r, nh_l) = u
    r, b, normal = c.wheel_radius, c.half_track, c.wheel_normal_load
    qh_r, qh_l, dqh_r, dqh_l, _, _ = plant.command.evaluate(t)
    th_r = c.human_stiffness * (qh_r - q_r) + c.human_damping * (dqh_r - dq_r) + nh_r
    th_l = c.human_stiffness * (qh_l - q_l) + c.human_damping * (dqh_l - dq_l) + nh_l
    inv_mm = 1.0 / c.master_mass
    ddq_r = (th_r + tm_r - c.master_damping * dq_r - c.master_stiffness * q_r) * inv_mm
    ddq_l = (th_l + tm_l - c.master_damping * dq_l - c.master_stiffness * q_l) * inv_mm
    v_r, v_l = v + b * w, v - b * w
    (mu_r, s0_r, crr_r), (mu_l, s0_l, crr_l) = plant.terrain.soil(dist)
    rim_r, rim_l = r * om_r, r * om_l
    s_r = (rim_r - v_r) / max(abs(rim_r), abs(v_r), c.slip_speed_floor)
    s_l = (rim_l - v_l) / max(abs(rim_l), abs(v_l), c.slip_speed_floor)
    f_r = mu_r * normal * math.tanh(s_r / s0_r)
    f_l = mu_l * normal * math.tanh(s_l / s0_l)
    res_r = crr_r * normal * math.tanh(v_r / c.resistance_speed_scale)
    res_l = crr_l * normal * math.tanh(v_l / c.resistance_speed_scale)
    inv_iw = 1.0 / c.wheel_inertia
    dom_r = (ts_r - r * f_r - c.wheel_friction * om_r) * inv_iw
    dom_l = (ts_l - r * f_l - c.wheel_friction * om_l) * inv_iw
    dv = (f_r + f_l - res_r - res_l) * (1.0 / c.robot_mass)
    dw = (b * (f_r - f_l) - b * (res_r - res_l) - c.yaw_damping * w) * (1.0 / c.robot_yaw_inertia)
    gm, g = c.gamma_master_cross, c.gamma
    btm_r, btm_l = dq_r + gm * ph_r, dq_l + gm * ph_l
    bts_r, bts_l = om_r + g * q_r, om_l + g * q_l
    p_m = btm_r * (th_r + tm_r - bm_r) + btm_l * (th_l + tm_l - bm_l)
    p_s = bts_r * (ts_r - bs_r - r * f_r) + bts_l * (ts_l - bs_l - r * f_l)
    e_h = dq_r * th_r + dq_l * th_l
    p_c = e_h + bts_r * (dh_r - r * f_r) + bts_l * (dh_l - r * f_l)
    return np.array([dq_r, dq_l, ddq_r, ddq_l, om_r, om_l, dom_r, dom_l, dv, dw,
                     v * math.cos(psi), v * math.sin(psi), w, v, v_r / r, v_l / r, q_r, q_l,
                     p_m, p_s, p_c, e_h, res_r * v_r + res_l * v_l, ts_r * om_r + ts_l * om_l])


def _reference_step(plant):
    """Classic RK4 over ``substeps`` steps, with :func:`_reference_rhs` on arrays."""
    dt = plant.cfg.integration_step

    def step(t, x, u):
        y = np.asarray(x, dtype=float)
        for k in range(plant.cfg.substeps):
            tk = t + k * dt
            k1 = _reference_rhs(plant, tk, y, u)
            k2 = _reference_rhs(plant, tk + 0.5 * dt, y + 0.5 * dt * k1, u)
            k3 = _reference_rhs(plant, tk + 0.5 * dt, y + 0.5 * dt * k2, u)
            k4 = _reference_rhs(plant, tk + dt, y + dt * k3, u)
            y = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return y
    return step


@pytest.fixture(scope="module")
def setting():
    cfg = TeleopConfig(epochs=2)
    rng = np.random.default_rng(11)
    terrain = dynamics.random_terrain(cfg, rng)
    # a short training run on the random command, a small fit for the fuzzy compensators
    n_train = int(round(10.0 / cfg.control_period))
    run = controller.simulate(cfg, terrain, dynamics.random_command(cfg, rng, 10.0), controller.TeleopController(cfg),
                              controller.draw_noise(cfg, n_train, rng), horizon=10.0)
    X, y = training.training_data(run, cfg)
    fuzzy = training.train_compensator(X, y, cfg, None, 3, series=training.training_series(X.shape[0])).model
    Xm, ym = training.training_data(run, cfg, inputs=("speed_cmd", "accel_cmd", "accel_cmd_other"))
    master = training.train_compensator(Xm, ym, cfg, None, 3, series=training.training_series(Xm.shape[0])).model
    # the manoeuvre command: steps in speed and turns, so the slip and the observer are exercised;
    # loose patches (right, left, both) from the start, so that the short run crosses them
    command, _ = dynamics.manoeuvre_command(cfg)
    nominal = dynamics.nominal_terrain(cfg)
    terrain = dynamics.Terrain(patches=(("right", 0.0, 0.05), ("left", 0.04, 0.1), ("both", 0.1, 5.0)),
                               firm=nominal.firm, loose=nominal.loose, edge=0.02)
    noise = controller.draw_noise(cfg, int(round(HORIZON / cfg.control_period)), rng)
    return cfg, terrain, command, noise, fuzzy, master


def _compensators(cfg, fuzzy, master):
    return {"none": None,
            "fuzzy (slave inputs)": controller.FuzzyCompensator(fuzzy, cfg.torque_limit, cfg.compensator_inputs),
            "fuzzy (master inputs)": controller.FuzzyCompensator(master, cfg.torque_limit),
            "observer": ObserverCompensator(cfg.torque_limit),
            "perfect": PerfectCompensator(cfg.torque_limit),
            "callable": lambda features: 0.01 * np.asarray(features)[:, 0]}


KINDS = ("none", "fuzzy (slave inputs)", "fuzzy (master inputs)", "observer", "perfect", "callable")
RULES = ("rectangle", "trapezoid", "simpson13", "simpson38")
# every rule with the uncompensated and the slave-input fuzzy loop, every compensator with the rules of METHODS
CASES = sorted({(kind, rule) for kind in KINDS[:2] for rule in RULES}
               | {(kind, rule) for kind in KINDS for rule in ("rectangle", "simpson13")})


@pytest.mark.parametrize(("kind", "rule"), CASES)
def test_fast_loop_is_bit_identical_to_the_reference(setting, kind, rule):
    cfg, terrain, command, noise, fuzzy, master = setting
    compensator = _compensators(cfg, fuzzy, master)[kind]
    n = int(round(HORIZON / cfg.control_period))
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    fast_ctrl = controller.TeleopController(cfg, rule, compensator)
    fast = controller._closed_loop(cfg, plant, fast_ctrl, noise, n)
    ref_ctrl = controller.TeleopController(cfg, rule, compensator)
    ref = controller._closed_loop_reference(cfg, plant, _reference_step(plant), ref_ctrl, noise, n)
    states, inputs, rec, features, slave = fast
    r_states, r_inputs, r_rec, r_features, r_slave = ref
    assert np.any(inputs[:, 8:10] != 0.0) == (kind != "none")
    loose = np.array([terrain.loose_fraction(d) for d in states[:, dynamics.STATE_NAMES.index("distance")]])
    assert loose.min() < 0.1 and loose.max() > 0.9       # the run crosses firm ground and loose soil
    for name, a, b in (("states", states, r_states), ("inputs", inputs, r_inputs), ("features", features, r_features),
                       ("slave_features", slave, r_slave),
                       *((key, rec[key], r_rec[key]) for key in r_rec)):
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=f"{name} differs ({kind}, {rule})")


def test_simulate_uses_the_fast_loop_and_keeps_the_run(setting):
    cfg, terrain, command, noise, fuzzy, _ = setting
    comp = controller.FuzzyCompensator(fuzzy, cfg.torque_limit, cfg.compensator_inputs)
    run = controller.simulate(cfg, terrain, command, controller.TeleopController(cfg, "simpson13", comp), noise,
                              horizon=HORIZON)
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    n = run.n_samples
    ref = controller._closed_loop_reference(cfg, plant, _reference_step(plant),
                                            controller.TeleopController(cfg, "simpson13", comp), noise, n)
    np.testing.assert_array_equal(run.states, ref[0])
    np.testing.assert_array_equal(run.dhat, ref[1][:, 8:10])
    np.testing.assert_array_equal(run.e_s_controller, ref[2]["e_s_controller"])


def test_plant_step_matches_the_written_out_rhs(setting):
    cfg, terrain, command, *_ = setting
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    rng = np.random.default_rng(2)
    step = _reference_step(plant)
    for _ in range(50):
        x = rng.normal(size=dynamics.N_STATES)
        x[13] = rng.uniform(0.0, 30.0)     # distance travelled: across the patches
        u = rng.normal(size=dynamics.N_INPUTS)
        t = rng.uniform(0.0, 40.0)
        np.testing.assert_array_equal(plant.rhs(t, x, u), _reference_rhs(plant, t, x, u))
        np.testing.assert_array_equal(plant.step(t, x, u), step(t, x, u))


def test_lean_fuzzy_evaluation_matches_predict(setting):
    cfg, *_, fuzzy, _ = setting
    comp = controller.FuzzyCompensator(fuzzy, cfg.torque_limit, cfg.compensator_inputs)
    rows = np.random.default_rng(4).normal(size=(20, 2, 3)) * np.array([5.0, 0.2, 0.5])
    lean = comp._lean()
    for pair in rows:
        np.testing.assert_array_equal(np.array(lean(pair.tolist())),
                                      np.clip(fuzzy.predict(pair), -cfg.torque_limit, cfg.torque_limit))


def test_numpy_sum_follows_numpy_order():
    rng = np.random.default_rng(6)
    for n in (*range(1, 40), 127, 128, 129, 300):
        values = rng.uniform(size=n) * 10.0 ** rng.uniform(-3, 3, size=n)
        assert controller._numpy_sum(values.tolist()) == np.sum(values), n
        assert controller._numpy_sum(values.tolist()) == values[None].sum(axis=1)[0], n


@pytest.mark.parametrize("n_mfs", [2, 3])
def test_lean_fuzzy_evaluation_matches_predict_for_other_sizes(n_mfs):
    from teleop_sanfis.anfis import ANFIS

    rng = np.random.default_rng(8)
    X = rng.normal(size=(300, 3))
    model = ANFIS(3, n_mfs, epochs=3).fit(X, np.sin(X[:, 0]) + X[:, 1] * X[:, 2])
    comp = controller.FuzzyCompensator(model, 2.0, ("accel_cmd", "slip_rate", "observer"))
    lean = comp._lean()
    for pair in rng.normal(size=(200, 2, 3)) * rng.uniform(0.01, 10.0, size=(200, 1, 1)):
        np.testing.assert_array_equal(np.array(lean(pair.tolist())), np.clip(model.predict(pair), -2.0, 2.0))


def test_signals_along_matches_per_sample_evaluation(setting):
    cfg, terrain, command, *_ = setting
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    rng = np.random.default_rng(9)
    n = 60
    states = rng.normal(size=(n, dynamics.N_STATES))
    states[:, 13] = rng.uniform(0.0, 30.0, n)
    inputs = rng.normal(size=(n, dynamics.N_INPUTS))
    t = np.sort(rng.uniform(0.0, 45.0, n))
    out = plant.signals_along(t, states, inputs)
    for k in range(n):
        derivative = _reference_rhs(plant, t[k], states[k], inputs[k])
        np.testing.assert_array_equal(out["omega_dot"][k], derivative[6:8])
        np.testing.assert_array_equal(out["qdd_m"][k], derivative[2:4])
        np.testing.assert_array_equal(out["loose"][k], plant.terrain.loose_fraction(states[k, 13]))
        soil = np.array(plant.terrain.soil(states[k, 13]))
        traction = dynamics.traction_force(out["slip"][k], soil[:, 0], soil[:, 1], cfg.wheel_normal_load)
        np.testing.assert_array_equal(out["traction"][k], traction)


# ----------------------------------------------------------------------------- the compiled kernels

def test_compiled_advance_matches_the_python_advance(setting):
    from teleop_sanfis import kernel

    cfg, terrain, command, *_ = setting
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    rng = np.random.default_rng(12)
    for _ in range(200):
        x = rng.normal(size=dynamics.N_STATES)
        x[13] = rng.uniform(-0.5, 6.0)      # distance travelled: on, off and at the edges of the patches
        u = rng.normal(size=dynamics.N_INPUTS)
        t = rng.uniform(-1.0, 50.0)          # before, during and after the command's waypoints
        fast = kernel.advance_period(plant.arrays, t, x, u)
        assert fast.tolist() == plant.advance_python(t, x.tolist(), u.tolist())
        assert plant.advance(t, x.tolist(), u.tolist()) == fast.tolist()


def test_compiled_derivatives_match_the_closure(setting):
    from teleop_sanfis import kernel

    cfg, terrain, command, *_ = setting
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    rng = np.random.default_rng(13)
    intent = rng.normal(size=(300, 4))
    states = rng.normal(size=(300, dynamics.N_STATES))
    states[:, 13] = rng.uniform(-0.5, 6.0, 300)
    inputs = rng.normal(size=(300, dynamics.N_INPUTS))
    expected = [plant._derivative(*a, x, u) for a, x, u in zip(intent.tolist(), states.tolist(), inputs.tolist())]
    np.testing.assert_array_equal(kernel.derivatives_along(plant.arrays, intent, states, inputs), np.array(expected))
    for t, x, u in zip(rng.uniform(-1.0, 50.0, 300), states, inputs):     # the compiled rhs, intent included
        assert kernel.rhs(plant.arrays, t, x, u).tolist() == list(plant._rhs(t, x, u))


def test_compiled_pairwise_sum_follows_numpy_order():
    from teleop_sanfis import kernel

    rng = np.random.default_rng(14)
    for n in range(1, kernel.MAX_RULES + 1):
        values = rng.uniform(size=n) * 10.0 ** rng.uniform(-3, 3, size=n)
        assert kernel.pairwise_sum(values, n) == np.sum(values), n


@pytest.mark.parametrize(("kind", "rule"), [("none", "simpson38"), ("fuzzy (slave inputs)", "simpson13"),
                                            ("fuzzy (master inputs)", "trapezoid"), ("observer", "rectangle"),
                                            ("perfect", "simpson13")])
def test_compiled_loop_is_used_and_equals_the_python_loop(setting, monkeypatch, kind, rule):
    from teleop_sanfis import kernel

    cfg, terrain, command, noise, fuzzy, master = setting
    compensator = _compensators(cfg, fuzzy, master)[kind]
    n = int(round(HORIZON / cfg.control_period))
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    calls = []
    compiled_loop = kernel.closed_loop
    monkeypatch.setattr(kernel, "closed_loop", lambda *a, **k: calls.append(a[1]) or compiled_loop(*a, **k))
    compiled = controller._closed_loop(cfg, plant, controller.TeleopController(cfg, rule, compensator), noise, n)
    assert calls == [kind.split(" ")[0]]
    monkeypatch.setattr(kernel, "LOOP_KINDS", {})          # the Python loop
    python = controller._closed_loop(cfg, plant, controller.TeleopController(cfg, rule, compensator), noise, n)
    assert len(calls) == 1
    for a, b in zip(compiled[:2] + compiled[3:], python[:2] + python[3:]):
        np.testing.assert_array_equal(a, b)
    for key in python[2]:
        np.testing.assert_array_equal(compiled[2][key], python[2][key])


@pytest.mark.parametrize("python_loop", [False, True])
def test_compiled_loop_refuses_bad_samples_and_reports_divergence_like_the_python_loop(setting, monkeypatch,
                                                                                       python_loop):
    from teleop_sanfis import kernel

    cfg, terrain, command, noise, *_ = setting
    if python_loop:
        monkeypatch.setattr(kernel, "LOOP_KINDS", {})
    plant = dynamics.TeleopPlant(cfg, terrain, command)
    bad = np.array(noise.encoder_speed)
    bad[5, 1] = np.inf
    broken = controller.SensorNoise(bad, noise.device_velocity, noise.human_force, noise.ground_speed)
    with pytest.raises(ValueError, match="sample must be finite"):
        controller._closed_loop(cfg, plant, controller.TeleopController(cfg), broken, 20)
    huge = np.array(noise.human_force)
    huge[3] = 1e307
    blown = controller.SensorNoise(noise.encoder_speed, noise.device_velocity, huge, noise.ground_speed)
    with pytest.raises(FloatingPointError, match=r"diverged at t = 0\.0[0-9]+ s"):
        with np.errstate(over="ignore", invalid="ignore"):
            controller._closed_loop(cfg, plant, controller.TeleopController(cfg), blown, 20)
