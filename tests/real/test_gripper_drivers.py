"""Gripper drivers: the Robotiq 2F over a fake URCap socket server on 127.0.0.1 and a UR
digital-output gripper over the fake RTDE IO interface; both serve RtdeUR5; the release latency
calibration measures the fake's 30 ms."""

import numpy as np
import pytest

from reasoning.errors import ConfigError, UnknownNameError
from robots.kinematics import Kinematics
from robots.model import load_ur5
from robots.real.errors import GripperError
from robots.real.gripper import (GripperConfig, Robotiq2F, RobotiqObject, UrDigitalOutGripper,
                                 calibrate_release_latency, make_gripper)
from robots.rtde_ur5 import RtdeUR5

from fake_robotiq import FakeRobotiqServer, FakeRobotiqState
from fake_xela import free_port

try:
    from fake_rtde import FakeControl, FakeIO, FakeReceive, FakeUR
except ImportError:  # tests/ made a package
    from tests.robots.fake_rtde import FakeControl, FakeIO, FakeReceive, FakeUR


def _robotiq_config(port, **kw):
    return GripperConfig(kind="robotiq_2f", host="127.0.0.1", port=port, reply_timeout_s=0.5,
                         motion_timeout_s=2.0, activate_timeout_s=2.0, **kw)


def test_robotiq_activates_closes_on_the_block_and_opens_with_the_urcap_commands():
    with FakeRobotiqServer() as server:
        with make_gripper(_robotiq_config(server.port)) as g:
            held = g.close()
            assert held == RobotiqObject.CONTACT_CLOSING and held       # truthy: the block is held
            assert g.position_counts() == 120 and g.holding()
            g.open(wait=True)
            assert g.position_counts() == 0 and not g.holding()
            server.state.object_present = False
            assert g.close() is None                                    # closed on nothing
        cmds = server.state.commands
    assert cmds[0] == "GET STA" and "SET ACT 0 ATR 0" in cmds and "SET ACT 1" in cmds
    assert "SET POS 255 SPE 255 FOR 100 GTO 1" in cmds and "SET POS 0 SPE 255 FOR 100 GTO 1" in cmds


def test_robotiq_serves_rtde_ur5_as_its_gripper():
    model = load_ur5()
    arm = FakeUR(Kinematics(model), model.q_home)
    with FakeRobotiqServer() as server:
        g = Robotiq2F(_robotiq_config(server.port)).connect()
        robot = RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm), gripper=g)
        assert robot.gripper_close() == RobotiqObject.CONTACT_CLOSING
        robot.gripper_open()
        g.close_connection()
    assert server.state.commands[-1].startswith("SET POS 0")


def test_an_absent_urcap_socket_is_a_clear_error_naming_host_and_port():
    port = free_port()
    with pytest.raises(GripperError) as info:
        Robotiq2F(_robotiq_config(port)).connect()
    msg = str(info.value)
    assert f"Robotiq gripper (URCap socket) at 127.0.0.1:{port}: no connection (ConnectionRefusedError" in msg
    assert "Robotiq Grippers URCap is installed" in msg and "63352" in msg


def test_release_latency_calibration_measures_the_grippers_delay():
    state = FakeRobotiqState(latency_s=0.030, speed_cps=2000.0)
    with FakeRobotiqServer(state) as server:
        g = Robotiq2F(_robotiq_config(server.port)).connect()
        res = calibrate_release_latency(g, trials=4)
        g.close_connection()
    # the fake takes a command up 30 ms after it arrives (never earlier: a hard lower bound); one
    # status read is a local round trip, but this machine's load can delay a poll by milliseconds
    assert res.object_release_s.shape == (4,)
    assert 0.030 <= res.release_latency_s <= 0.030 + 0.020, res
    # the flag drops as the motion starts (2 counts = 1 ms later), up to the order of the reads
    assert np.all(np.abs(res.motion_onset_s - res.object_release_s) < 0.006), res
    assert res.poll_interval_s < 0.01


def test_calibration_needs_a_block_between_the_jaws():
    state = FakeRobotiqState(object_present=False)
    with FakeRobotiqServer(state) as server:
        g = Robotiq2F(_robotiq_config(server.port)).connect()
        with pytest.raises(GripperError, match="trial 1: close\\(\\) reports no object held"):
            calibrate_release_latency(g, trials=2)
        g.close_connection()


def _do_gripper(**kw):
    model = load_ur5()
    arm = FakeUR(Kinematics(model), model.q_home)
    cfg = GripperConfig(kind="ur_digital_out", host="127.0.0.1", digital_out=2, settle_s=0.0, **kw)

    def sensor(pin, level):   # the jaws' object sensor on input 5 follows output 2
        if pin == 2:
            arm.digital_in[5] = level

    io = FakeIO(arm, on_write=sensor)
    return arm, make_gripper(cfg, io=io, receive=FakeReceive(arm))


@pytest.mark.slow
def test_a_digital_output_gripper_switches_the_configured_pin():
    arm, g = _do_gripper()
    assert isinstance(g, UrDigitalOutGripper)
    assert g.close() is None                  # no object input configured: it cannot tell
    g.open()
    assert [c for c in arm.calls if c[0] == "setStandardDigitalOut"] == [
        ("setStandardDigitalOut", (2, True)), ("setStandardDigitalOut", (2, False))]
    arm, g = _do_gripper(object_input=5, close_level=False)
    assert g.close() is None and arm.digital_out[2] is False   # closes LOW; sensor follows the pin
    arm, g = _do_gripper(object_input=5)
    assert g.close() is True
    res = calibrate_release_latency(g, trials=2)
    assert np.isnan(res.motion_onset_s).all() and res.release_latency_s < 0.01


def test_gripper_config_names_bad_values():
    with pytest.raises(UnknownNameError, match="'onrobot' is not a known gripper kind"):
        GripperConfig(kind="onrobot")
    with pytest.raises(ConfigError, match="speed = 300"):
        GripperConfig(speed=300)
    with pytest.raises(ConfigError, match=r"unknown keys \['pin'\]"):
        GripperConfig.from_mapping({"kind": "ur_digital_out", "pin": 3})
    cfg = GripperConfig.from_mapping({"kind": "ur_digital_out", "digital_out": 3}, host="10.0.0.2")
    assert cfg.host == "10.0.0.2" and cfg.digital_out == 3
