"""Arm, tactile and audio recorded at the same time by the real drivers against their fakes, each
fake on its own clock (controller 40 ppm slow and 12,345.6 s ahead, XELA at its own schedule,
sound card 70 ppm fast): every stream's host time stamps within 5 ms of when the fake sampled."""

import math
import time

import numpy as np
import pytest

from robots.kinematics import Kinematics
from robots.model import load_ur5
from robots.real.arm_stream import ArmRecorder
from robots.real.clock import ALIGNMENT_TOLERANCE_S, common_window, resample
from robots.real.microphone import Microphone, MicrophoneConfig
from robots.real.xela import XelaClient, XelaConfig
from robots.rtde_ur5 import RtdeUR5

from fake_portaudio import FakeSoundDevice
from fake_xela import FakeXelaServer, xela_messages

try:
    from fake_rtde import FakeControl, FakeReceive, FakeUR
except ImportError:  # tests/ made a package
    from tests.robots.fake_rtde import FakeControl, FakeReceive, FakeUR

CTRL_BOOT_S = 12345.6        # the controller's clock when the test starts
CTRL_RATE = 1 - 40e-6        # controller seconds per host second
RTDE_DELAY_S = 0.0005        # a packet becomes readable this long after its time stamp


@pytest.mark.slow
def test_arm_tactile_and_audio_recorded_together_share_the_host_time_base():
    t0 = time.monotonic()

    def controller_clock():  # the time stamp of the newest packet readable now (2 ms packets)
        ctrl_now = CTRL_BOOT_S + (time.monotonic() - RTDE_DELAY_S - t0) * CTRL_RATE
        return CTRL_BOOT_S + 0.002 * math.floor((ctrl_now - CTRL_BOOT_S) / 0.002)

    model = load_ur5()
    arm = FakeUR(Kinematics(model), model.q_home, controller_clock=controller_clock)
    robot = RtdeUR5(control=FakeControl(arm), receive=FakeReceive(arm))
    sd = FakeSoundDevice(clock_factor=1 + 70e-6)
    msgs = xela_messages(400)
    with FakeXelaServer(msgs, rate_hz=200.0) as server:
        with XelaClient(XelaConfig(port=server.port, rate_hz=200.0, connect_timeout_s=0.5)) as xela, \
                Microphone(MicrophoneConfig(device=0), backend=sd) as mic:
            recorder = ArmRecorder(robot)
            recorder.start()
            xela.start_recording()
            mic.start()
            time.sleep(1.5)
            audio = mic.stop()
            tactile = xela.stop_recording()
            arm_streams = recorder.stop()
        xela_truth = np.array([server.scheduled_s[int(c)] for c in tactile.counter])

    wrench = arm_streams["arm_wrench"]
    ctrl = wrench.extra["controller_time_s"]
    arm_truth = t0 + (ctrl - CTRL_BOOT_S) / CTRL_RATE
    stream = sd.streams[0]
    audio_truth = stream.t0_host_s + np.arange(len(audio)) / (44100.0 * sd.clock_factor)

    errors = {"arm": np.abs(wrench.t_host_s - arm_truth).max(),
              "tactile": np.abs(tactile.t_host_s - xela_truth).max(),
              "audio": np.abs(audio.t_host_s - audio_truth).max()}
    print({k: round(v * 1e3, 3) for k, v in errors.items()}, "ms")
    assert max(errors.values()) <= ALIGNMENT_TOLERANCE_S, errors
    assert len(wrench) > 300 and len(tactile) > 200 and len(audio) > 44100
    assert abs(wrench.fit.skew_ppm - (1 / CTRL_RATE - 1) * -1e6) < 500     # the controller runs slow
    # one grid over the window all three cover
    streams = [wrench, tactile.streams()["normal"], audio.stream()]
    lo, hi = common_window(*streams)
    grid = np.arange(lo, hi, 0.01)
    assert resample(wrench, grid).shape == (grid.size, 6)
    assert resample(streams[1], grid).shape == (grid.size,)
