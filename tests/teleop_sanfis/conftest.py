"""Fixtures shared by the teleoperation tests."""

import pytest

from teleop_sanfis import channel
from teleop_sanfis.config import TeleopConfig


@pytest.fixture(scope="session")
def study():
    """The delayed-channel study on the default configuration: ``(cfg, ChannelStudy, rows)``, computed once."""
    cfg = TeleopConfig()
    result = channel.channel_study(cfg, channel.study_rng(cfg))
    return cfg, result, channel.study_rows(result, cfg)
