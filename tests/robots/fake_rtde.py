"""A fake of ur_rtde's RTDEControlInterface / RTDEReceiveInterface for testing `RtdeUR5`.

It records every control call (name and arguments) and keeps a kinematic state in the UR
controller's Base frame: moveJ/servoJ set the joints, moveL the pose (IK for the joints),
speedL integrates the TCP position over the period given. A flat surface at `surface_z_m` with
stiffness `stiffness_npm` and friction `mu` produces the TCP force; in force mode the tool sits
at the depth where the surface returns the commanded press (an ideal force controller).
`fail_on={"speedL": 10}` makes the 10th speedL call raise, to test the stop-on-exception path.

Extensions for the real-cell drivers (robots/real/, robots/rtde_ur5.py's connection part):
`FakeUR` also carries the controller's speed slider, speed scaling, safety and robot modes and
standard digital I/O (defaults: a normal, running arm at 100 %); `FakeReceive` reads them with
ur_rtde's getters and `FakeIO` is `RTDEIOInterface`'s `setStandardDigitalOut`/`setSpeedSlider`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robots.kinematics import Kinematics
from robots.model import T_BASELINK_URBASE
from robots.rtde_ur5 import matrix_to_pose_vector, pose_vector_to_matrix

_T_UB_BL = np.linalg.inv(np.asarray(T_BASELINK_URBASE))


class FakeRtdeFailure(RuntimeError):
    """Raised by the fake when a scripted failure triggers."""


@dataclass
class FakeUR:
    """The fake arm's state, shared by the fake control and receive interfaces."""

    kin: Kinematics
    q: np.ndarray
    surface_z_m: float | None = None
    stiffness_npm: float = 2.0e4
    mu: float = 0.4
    fail_on: dict = field(default_factory=dict)
    calls: list = field(default_factory=list)
    force_mode_press_n: float | None = None
    velocity_ub: np.ndarray = field(default_factory=lambda: np.zeros(6))
    period: int = 0
    speed_slider: float = 1.0          # getTargetSpeedFraction: the pendant's speed slider
    speed_scaling: float = 1.0         # getSpeedScaling: slider x safety/trajectory limiting
    safety_mode: int = 1               # UR SafetyMode: 1 normal, 2 reduced, 3 protective stop, ...
    robot_mode: int = 7                # UR RobotMode: 7 running
    runtime_state: int = 1             # 1 stopped (no program), 2 playing
    payload_kg: float = 0.0
    digital_out: dict = field(default_factory=dict)   # standard digital outputs written (pin -> level)
    digital_in: dict = field(default_factory=dict)    # standard digital inputs read (pin -> level)
    controller_clock: object = None    # callable -> getTimestamp [s since boot]; None: period * 2 ms

    def __post_init__(self):
        self.q = np.asarray(self.q, dtype=float)
        self.T_ub = _T_UB_BL @ self.kin.fk(self.q)

    # -- physics of the fake
    def wrench_ub(self) -> list[float]:
        F = np.zeros(3)
        if self.surface_z_m is not None:
            depth = self.surface_z_m - self.T_ub[2, 3]  # the UR Base shares the base_link z
            if depth > 0:
                F[2] = self.stiffness_npm * depth
                v = self.velocity_ub[:2]
                if np.linalg.norm(v) > 1e-9:
                    F[:2] = -self.mu * F[2] * v / np.linalg.norm(v)
        return [*F, 0.0, 0.0, 0.0]

    def set_pose(self, T_ub: np.ndarray) -> None:
        self.T_ub = T_ub
        res = self.kin.ik(np.asarray(T_BASELINK_URBASE) @ T_ub, self.q)
        if res.success:
            self.q = res.q

    def record(self, name: str, *args) -> None:
        self.calls.append((name, args))
        count = sum(1 for c in self.calls if c[0] == name)
        if self.fail_on.get(name) == count:
            raise FakeRtdeFailure(f"scripted failure on {name} call #{count}")

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]


class FakeControl:
    """Records calls; moves the fake arm the way the real controller would (ideally)."""

    def __init__(self, arm: FakeUR):
        self.arm = arm

    def setTcp(self, pose):
        self.arm.record("setTcp", list(pose))
        return True

    def moveJ(self, q, speed=1.05, accel=1.4, asynchronous=False):
        self.arm.record("moveJ", list(q), speed, accel)
        self.arm.q = np.asarray(q, dtype=float)
        self.arm.T_ub = _T_UB_BL @ self.arm.kin.fk(self.arm.q)
        return True

    def moveL(self, pose, speed=0.25, accel=1.2, asynchronous=False):
        self.arm.record("moveL", list(pose), speed, accel)
        self.arm.set_pose(pose_vector_to_matrix(pose))
        self.arm.velocity_ub = np.zeros(6)
        return True

    def speedL(self, xd, accel=0.25, time=0.0):
        self.arm.record("speedL", list(xd), accel, time)
        arm = self.arm
        arm.velocity_ub = np.asarray(xd, dtype=float)
        T = arm.T_ub.copy()
        T[:3, 3] += arm.velocity_ub[:3] * time
        if arm.force_mode_press_n is not None and arm.surface_z_m is not None:
            T[2, 3] = arm.surface_z_m - arm.force_mode_press_n / arm.stiffness_npm
        arm.set_pose(T)
        return True

    def speedStop(self, a=10.0):
        self.arm.record("speedStop", a)
        self.arm.velocity_ub = np.zeros(6)
        return True

    def servoJ(self, q, speed, accel, time, lookahead, gain):
        self.arm.record("servoJ", list(q), speed, accel, time, lookahead, gain)
        q = np.asarray(q, dtype=float)
        T_new = _T_UB_BL @ self.arm.kin.fk(q)
        self.arm.velocity_ub = np.concatenate([(T_new[:3, 3] - self.arm.T_ub[:3, 3]) / time, np.zeros(3)])
        self.arm.q, self.arm.T_ub = q, T_new
        return True

    def servoStop(self, a=10.0):
        self.arm.record("servoStop", a)
        return True

    def forceMode(self, task_frame, selection, wrench, force_type, limits):
        self.arm.record("forceMode", list(task_frame), list(selection), list(wrench), force_type,
                        list(limits))
        self.arm.force_mode_press_n = float(np.linalg.norm(wrench[:3]))
        return True

    def forceModeStop(self):
        self.arm.record("forceModeStop")
        self.arm.force_mode_press_n = None
        return True

    def zeroFtSensor(self):
        self.arm.record("zeroFtSensor")
        return True

    def initPeriod(self):
        self.arm.record("initPeriod")
        self.arm.period += 1
        return self.arm.period

    def waitPeriod(self, t_cycle):
        self.arm.record("waitPeriod", t_cycle)

    def stopScript(self):
        self.arm.record("stopScript")


class FakeReceive:
    """Scripted states from the fake arm (UR Base frame, UR pose vectors)."""

    def __init__(self, arm: FakeUR):
        self.arm = arm

    def getActualQ(self):
        return list(self.arm.q)

    def getActualTCPPose(self):
        return matrix_to_pose_vector(self.arm.T_ub)

    def getActualTCPForce(self):
        return self.arm.wrench_ub()

    def getActualTCPSpeed(self):
        return list(self.arm.velocity_ub)

    def getTimestamp(self):
        if self.arm.controller_clock is not None:
            return float(self.arm.controller_clock())
        return self.arm.period * 0.002

    def getTargetSpeedFraction(self):
        return self.arm.speed_slider

    def getSpeedScaling(self):
        return self.arm.speed_scaling

    def getSafetyMode(self):
        return self.arm.safety_mode

    def getRobotMode(self):
        return self.arm.robot_mode

    def getRuntimeState(self):
        return self.arm.runtime_state

    def isProtectiveStopped(self):
        return self.arm.safety_mode == 3

    def isEmergencyStopped(self):
        return self.arm.safety_mode in (6, 7)

    def getPayload(self):
        return self.arm.payload_kg

    def getDigitalInState(self, pin):
        return bool(self.arm.digital_in.get(int(pin), False))


class FakeIO:
    """ur_rtde's RTDEIOInterface: standard digital outputs and the speed slider, recorded on the arm.
    `on_write(pin, level)` (optional) lets a test wire an output to an input (a gripper sensor)."""

    def __init__(self, arm: FakeUR, on_write=None):
        self.arm, self.on_write = arm, on_write

    def setStandardDigitalOut(self, pin, level):
        self.arm.record("setStandardDigitalOut", int(pin), bool(level))
        self.arm.digital_out[int(pin)] = bool(level)
        if self.on_write is not None:
            self.on_write(int(pin), bool(level))
        return True

    def setSpeedSlider(self, fraction):
        self.arm.record("setSpeedSlider", float(fraction))
        self.arm.speed_slider = float(fraction)
        return True


class FakeGripper:
    """Records when it opened/closed, counted in servoJ calls sent so far."""

    def __init__(self, arm: FakeUR, holds: object = None):
        self.arm, self.events, self.holds = arm, [], holds  # holds: what close() reports

    def _servo_count(self) -> int:
        return sum(1 for c in self.arm.calls if c[0] == "servoJ")

    def open(self):
        self.events.append(("open", self._servo_count()))

    def close(self):
        self.events.append(("close", self._servo_count()))
        return self.holds
