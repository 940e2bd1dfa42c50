"""Every device of a real cell faked at once, for `RealCell` and the real job's tests.

- the UR controller: `tests/robots/fake_rtde.py`'s FakeUR/FakeControl/FakeReceive, with a control
  interface whose `initPeriod`/`waitPeriod` keep the real 2 ms period (`RealtimeControl`), so a
  swipe takes as long as on the arm and the XELA and audio streams have something to crop;
- the XELA server: `fake_xela.FakeXelaServer` (a websocket on 127.0.0.1) replaying a press;
- PortAudio: `fake_portaudio.FakeSoundDevice` (a 70 ppm fast sound card);
- the Robotiq URCap socket: `fake_robotiq.FakeRobotiqServer` (30 ms command latency);
- the cameras: image sequences (`img_%03d.png`) OpenCV reads as it would a device.

`fake_cell(tmp_path, ...)` writes a cell file pointing at all of them and yields a `FakeCell`
with `connect(**kw)` (a `RealCell` on the fakes) and the fakes themselves.
"""

from __future__ import annotations

import contextlib
import functools
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from robots.kinematics import Kinematics
from robots.model import load_ur5
from robots.real.cell import RealCell, load_real_cell
from robots.rtde_ur5 import RtdeUR5
from robots.speed_cap import speed_capped

from fake_portaudio import FakeSoundDevice
from fake_robotiq import FakeRobotiqServer, FakeRobotiqState
from fake_xela import FakeXelaServer, xela_messages

try:
    from fake_rtde import FakeControl, FakeReceive, FakeUR
except ImportError:  # tests/ made a package
    from tests.robots.fake_rtde import FakeControl, FakeReceive, FakeUR

MOTION_CALLS = {"moveL", "moveJ", "speedL", "speedJ", "servoJ", "servoL", "forceMode", "moveUntilContact"}


class RealtimeControl(FakeControl):
    """FakeControl whose control periods last their real 2 ms (as ur_rtde's waitPeriod);
    `interrupt_on={"servoJ": k}` raises KeyboardInterrupt at that call (an operator's Ctrl-C)."""

    dt_s = 0.002

    def __init__(self, arm, interrupt_on=None):
        super().__init__(arm)
        self.interrupt_on = dict(interrupt_on or {})

    def servoJ(self, *args):
        out = super().servoJ(*args)
        k = self.interrupt_on.get("servoJ")
        if k is not None and sum(1 for n in self.arm.names() if n == "servoJ") == k:
            raise KeyboardInterrupt
        return out

    def initPeriod(self):
        super().initPeriod()
        return time.monotonic()

    def waitPeriod(self, t_cycle):
        self.arm.record("waitPeriod", t_cycle)
        left = t_cycle + self.dt_s - time.monotonic()
        if left > 0:
            time.sleep(left)


def write_frames(folder: Path, image: np.ndarray, n: int = 60) -> str:
    """`n` copies of an RGB image as an OpenCV image sequence; returns its pattern."""
    folder.mkdir(parents=True, exist_ok=True)
    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    for k in range(n):
        cv2.imwrite(str(folder / f"img_{k:03d}.png"), bgr)
    return str(folder / "img_%03d.png")


A_XY, B_XY = (0.62, 0.35), (0.71, 0.36)      # where the rendered lane image shows blocks a and b at rest


@functools.lru_cache(maxsize=1)
def render_images():
    """(fixed camera image, its calibration, lane camera image) rendered by the simulated cell: the
    arm out of view so the tool's marker shows on its stand; the calibration is the simulated
    camera's truth; blocks a and b at rest at A_XY and B_XY beside the lane's fiducials."""
    from perception.camera import CameraCalibration, CameraIntrinsics
    from policies.locate import VIEW_CLEAR_Q
    from robots.sim.world import World
    from robots.sim_ur5 import SimUR5

    with World(seed=0) as w:
        SimUR5(w, q_start=np.array(VIEW_CLEAR_Q))
        fixed = w.render()
        cam = w.config.camera
        cal = CameraCalibration(CameraIntrinsics(K=w.camera_K, dist=np.zeros(5), width=cam.width_px,
                                                 height=cam.height_px), w.T_world_cam)
        w.add_block(A_XY, rgba=(0.1, 0.3, 0.9, 1))
        w.add_block(B_XY, rgba=(0.8, 0.1, 0.1, 1))
        w.step(10)
        lane = w.render_camera("lane")
    return fixed, cal, lane


def rendered_cell(tmp_path: Path, **kw):
    """`fake_cell` with the simulator's images as the cameras and the calibration file written."""
    fixed, cal, lane = render_images()
    cal.save(tmp_path / "camera.json")
    return fake_cell(tmp_path, fixed_image=fixed, lane_image=lane, **kw)


def blank_image(w: int = 64, h: int = 48) -> np.ndarray:
    return np.full((h, w, 3), 200, np.uint8)


CELL_TEMPLATE = """
[robot]
host = "127.0.0.1"
camera_calibration = "{calibration}"
reduced_speed = {reduced}

[swipe]
swipe_distance_m = {distance}
{swipe}

[lane_view]
K = [[724.264, 0.0, 399.5], [0.0, 724.264, 299.5], [0.0, 0.0, 1.0]]
width_px = 800
height_px = 600
fiducial_marker_m = 0.06

[lane_view.fiducials]
20 = [[1.0, 0.0, 0.0, 0.35], [0.0, 1.0, 0.0, 0.60], [0.0, 0.0, 1.0, 0.001], [0.0, 0.0, 0.0, 1.0]]
21 = [[1.0, 0.0, 0.0, 0.85], [0.0, 1.0, 0.0, 0.60], [0.0, 0.0, 1.0, 0.001], [0.0, 0.0, 0.0, 1.0]]
22 = [[1.0, 0.0, 0.0, 1.35], [0.0, 1.0, 0.0, 0.60], [0.0, 0.0, 1.0, 0.001], [0.0, 0.0, 0.0, 1.0]]
23 = [[1.0, 0.0, 0.0, 1.35], [0.0, 1.0, 0.0, 0.10], [0.0, 0.0, 1.0, 0.001], [0.0, 0.0, 0.0, 1.0]]

[xela]
host = "127.0.0.1"
port = {xela_port}
rate_hz = 200.0
connect_timeout_s = 0.5

[microphone]
device = "AT9902"
rate_hz = 44100.0

[gripper]
kind = "robotiq_2f"
host = "127.0.0.1"
port = {gripper_port}
{latency}

[fixed_camera]
source = "{fixed}"
buffer_frames = 0
flush_frames = 0

[lane_camera]
source = "{lane}"
buffer_frames = 0
flush_frames = 0
"""


@dataclass
class FakeCell:
    path: Path
    xela: FakeXelaServer
    gripper: FakeRobotiqServer
    sound: FakeSoundDevice
    arms: list = field(default_factory=list)

    @property
    def arm(self) -> FakeUR:
        return self.arms[-1]

    fail_on: dict = field(default_factory=dict)
    interrupt_on: dict = field(default_factory=dict)
    speed_slider: float = 1.0

    def make_robot(self, host, ur5, speed_fraction=1.0, fail_on=None):
        model = load_ur5(ur5)
        cfg = load_real_cell(self.path)
        arm = FakeUR(Kinematics(model), model.q_home, surface_z_m=cfg.surface_z_m,
                     fail_on=dict(fail_on or self.fail_on), speed_slider=self.speed_slider)
        self.arms.append(arm)
        return speed_capped(RtdeUR5(host=host, ur5=ur5, control=RealtimeControl(arm, self.interrupt_on),
                                    receive=FakeReceive(arm)), speed_fraction)

    def connect(self, **kw) -> RealCell:
        kw.setdefault("make_robot", self.make_robot)
        kw.setdefault("sound_backend", self.sound)
        return RealCell.connect(kw.pop("config", self.path), **kw)


@contextlib.contextmanager
def fake_cell(tmp_path: Path, *, fixed_image: np.ndarray | None = None, lane_image: np.ndarray | None = None,
              latency_s: float | None = 0.030, reduced: bool = False, distance_m: float = 0.10,
              n_messages: int = 12000, calibration: str = "camera.json", swipe: str = ""):
    """All fakes running and a cell file naming them (see the module docstring); `swipe`: more
    lines of its `[swipe]` section."""
    fixed = write_frames(tmp_path / "fixed", fixed_image if fixed_image is not None else blank_image())
    lane = write_frames(tmp_path / "lane", lane_image if lane_image is not None else blank_image())
    with FakeXelaServer(xela_messages(n_messages), rate_hz=200.0) as xela, \
            FakeRobotiqServer(FakeRobotiqState(latency_s=0.030)) as grip:
        path = tmp_path / "cell.toml"
        path.write_text(CELL_TEMPLATE.format(
            calibration=calibration, reduced=str(reduced).lower(), distance=distance_m, xela_port=xela.port,
            gripper_port=grip.port, fixed=fixed, lane=lane, swipe=swipe,
            latency="" if latency_s is None else f"release_latency_s = {latency_s}"))
        yield FakeCell(path, xela, grip, FakeSoundDevice(max_blocks=100_000))
