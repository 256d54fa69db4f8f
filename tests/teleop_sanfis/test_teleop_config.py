"""teleop_sanfis.config (validated parameters, deviation log) and teleop_sanfis.paper."""

import dataclasses

import pytest

import teleop_sanfis.config
from teleop_sanfis.config import ConfigError, Deviation, TeleopConfig, deviations
from teleop_sanfis.paper import PAPER_TABLES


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


# ============================================================================ the paper's printed values

def test_paper_tables_hold_the_printed_values_and_only_paper_holds_them():
    assert PAPER_TABLES["table1"] == {"ANFIS": (20.0, 25.0), "SANFIS": (15.0, 20.0)}
    assert PAPER_TABLES["conv15"] == 15.0
    assert set(PAPER_TABLES["table3"]["SANFIS"]) == {"q_m", "qd_m", "qdd_m"}
    assert PAPER_TABLES["table4"]["ANFIS"]["qd_s"] == -0.0661
    assert not hasattr(teleop_sanfis.config, "PAPER_TABLES")
