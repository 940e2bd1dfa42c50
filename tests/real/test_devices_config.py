"""The device sections of a cell file become the drivers' configs; wrong keys are named."""

import tomllib

import pytest

from reasoning.errors import ConfigError
from robots.real.config import DevicesConfig

CELL = """
[robot]
host = "192.168.1.10"

[xela]
host = "192.168.1.20"
port = 5000
rate_hz = 100.0

[xela.channels]
taxels = [5, 6, 9, 10]          # the four centre taxels of a 4x4 patch
reduce = "mean"
normal_counts_per_n = 950.0

[microphone]
device = "AT9902"
full_scale_pa = 20.0

[gripper]
kind = "robotiq_2f"
release_latency_s = 0.034

[lane_camera]
source = "rtsp://192.168.1.30/stream1"
intrinsics_id = "lane"
"""


def test_a_cell_files_device_sections_build_every_driver_config():
    raw = tomllib.loads(CELL)
    dev = DevicesConfig.from_mapping(raw, robot_host=raw["robot"]["host"])
    assert dev.xela.url == "ws://192.168.1.20:5000" and dev.xela.channels.taxels == (5, 6, 9, 10)
    assert dev.xela.channels.normal_counts_per_n == 950.0
    assert dev.microphone.device == "AT9902" and dev.microphone.rate_hz == 44100.0
    assert dev.gripper.host == "192.168.1.10" and dev.gripper.release_latency_s == 0.034
    assert dev.fixed_camera.source == 0 and dev.lane_camera.source.startswith("rtsp://")
    assert dev.lane_camera.name == "lane"


def test_unknown_device_keys_are_refused_by_name():
    with pytest.raises(ConfigError, match=r"\[microphone\]: unknown keys \['rate'\]"):
        DevicesConfig.from_mapping({"microphone": {"rate": 44100}})
    with pytest.raises(ConfigError, match=r"\[xela.channels\]: unknown keys \['axis'\]"):
        DevicesConfig.from_mapping({"xela": {"channels": {"axis": "z"}}})
