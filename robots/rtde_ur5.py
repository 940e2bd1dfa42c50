"""`RtdeUR5`: the real UR5 behind the `Robot` interface, through ur_rtde (issue 2).

ur_rtde's two interfaces do the work: `RTDEControlInterface` (moveJ, moveL, speedL, servoJ,
forceMode, speedStop, ...) and `RTDEReceiveInterface` (getActualQ, getActualTCPPose,
getActualTCPForce, getActualTCPSpeed). Both are injectable (`control=`, `receive=`): the tests
drive this class against a fake that records calls and returns scripted states
(`tests/robots/fake_rtde.py`). No robot or URSim is reachable from this project's machines, so
this backend has only ever run against that fake: see docs/robot.md before using it on an arm.

Frames: ur_rtde speaks in the controller's "Base" frame, which is the URDF `base_link` rotated by
pi about z (`robots.model.T_BASELINK_URBASE`); poses are UR pose vectors (x, y, z, rx, ry, rz),
the rotation an axis-angle vector. Everything crossing this class's boundary is converted to the
project's convention (`T_base_tcp`, 4x4, base_link frame). The controller's TCP is set to the
model's `tcp_offset` at connection (`setTcp`), so UR's TCP and `tool_tcp` coincide.

Force-held swipe (seed 001 Appendix A): `forceMode` compliant along the tool z with the target
press, and `speedL` along the swipe direction following the trapezoidal profile of
`robots.planning.trapezoid_profile`, inside an `initPeriod`/`waitPeriod` loop at the RTDE rate.
Move-until-contact is a `speedL` loop that stops (`speedStop`) when the measured force along the
approach passes the threshold: ur_rtde's own `moveUntilContact`/`startContactDetection` detect a
contact from current deviations with no settable force threshold, so they are not used.
Any exception inside a motion sends `forceModeStop` (when in force mode) and `speedStop`;
leaving `with robot:` on an exception also sends `stopScript`.

The gripper is whatever object with `open()`/`close()` is injected (`gripper=`), e.g.
`robots.real.gripper.Robotiq2F` or `UrDigitalOutGripper`; without one, gripper commands raise
`RobotError`.

Connecting (`connect_rtde`): a TCP probe of the RTDE port (30004) with a timeout first, so that an
unreachable controller is a `RobotUnreachableError` naming the host, the port and what to check
within `RtdeConfig.connect_timeout_s`, never ur_rtde's `RuntimeError` traceback; then the receive
interface (read-only), then the control interface (which uploads ur_rtde's control script and
needs Remote Control mode on e-Series). `controller_limits()` reads the speed slider, the speed
scaling and the safety and robot modes (what RTDE exposes; the safety configuration's own joint
and TCP limits are not readable over RTDE and stay in `robots.limits` / the cell file).
"""

from __future__ import annotations

import contextlib
import re
import socket
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robots.errors import RobotError, SafetyError
from robots.interface import ContactResult, Gripper, ReleaseResult, Robot, SwipeLog, SwipePlan
from robots.kinematics import Kinematics
from robots.limits import Limits, ur5_limits
from robots.model import T_BASELINK_URBASE, UR5Config, load_ur5
from robots.planning import JointTrajectory, trapezoid_profile
from robots.real.errors import RobotUnreachableError

__all__ = ["ControllerLimits", "RTDE_PORT", "RtdeConfig", "RtdeUR5", "connect_rtde", "matrix_to_pose_vector",
           "pose_vector_to_matrix"]

RTDE_PORT = 30004
"""The UR controller's RTDE port (ur_rtde's receive, control and IO interfaces all use it)."""

_R_BL_UB = np.asarray(T_BASELINK_URBASE)[:3, :3]


def pose_vector_to_matrix(pose: object) -> np.ndarray:
    """A UR pose vector (x, y, z, rx, ry, rz) [m, rad axis-angle] -> 4x4."""
    v = np.asarray(pose, dtype=float).reshape(-1)
    if v.shape != (6,) or not np.all(np.isfinite(v)):
        raise RobotError(f"a UR pose vector has 6 finite numbers, got {np.asarray(pose).tolist()}")
    T = np.eye(4)
    T[:3, :3] = pin.exp3(v[3:])
    T[:3, 3] = v[:3]
    return T


def matrix_to_pose_vector(T: np.ndarray) -> list[float]:
    """4x4 -> UR pose vector (x, y, z, rx, ry, rz) [m, rad axis-angle]."""
    T = np.asarray(T, dtype=float)
    return [*map(float, T[:3, 3]), *map(float, pin.log3(T[:3, :3]))]


@dataclass(frozen=True)
class RtdeConfig:
    """Settings of the ur_rtde backend.

    frequency_hz: RTDE control rate (500 Hz on e-Series, 125 Hz on CB3). force_sign: +1 when
        getActualTCPForce is the force of the environment on the tool (our convention); UR
        documents it as "the generalised forces in the TCP" - confirm the sign on the arm.
    contact_speed_max_mps: fastest allowed approach [m/s]; contact_accel_mps2: approach accel.
    press_approach_mps, press_search_m: the swipe's press approach speed [m/s] and how far below
        T_start it looks for the surface [m]. force_mode_limits: forceMode limits (compliant
        axis: max speed [m/s]; others: max deviation [m], [rad]). lift_m: lift after a swipe [m].
    servo_lookahead_s, servo_gain: servoJ parameters for trajectory following.
    connect_timeout_s: how long the TCP probe of the RTDE port waits before the robot counts as
        unreachable [s].
    """

    frequency_hz: float = 500.0
    force_sign: float = 1.0
    contact_speed_max_mps: float = 0.1
    contact_accel_mps2: float = 0.5
    contact_onset_n: float = 0.5
    press_approach_mps: float = 0.01
    press_search_m: float = 0.05
    force_mode_limits: tuple[float, ...] = (0.01, 0.01, 0.05, 0.05, 0.05, 0.05)
    lift_m: float = 0.03
    approach_speed_mps: float = 0.1
    approach_accel_mps2: float = 0.5
    servo_lookahead_s: float = 0.1
    servo_gain: float = 300.0
    connect_timeout_s: float = 3.0


# ---------------------------------------------------------------------------- connection
_SAFETY_MODES = {1: "NORMAL", 2: "REDUCED", 3: "PROTECTIVE_STOP", 4: "RECOVERY", 5: "SAFEGUARD_STOP",
                 6: "SYSTEM_EMERGENCY_STOP", 7: "ROBOT_EMERGENCY_STOP", 8: "VIOLATION", 9: "FAULT",
                 10: "VALIDATE_JOINT_ID", 11: "UNDEFINED_SAFETY_MODE", 12: "AUTOMATIC_MODE_SAFEGUARD_STOP",
                 13: "SYSTEM_THREE_POSITION_ENABLING_STOP"}
_ROBOT_MODES = {-1: "NO_CONTROLLER", 0: "DISCONNECTED", 1: "CONFIRM_SAFETY", 2: "BOOTING", 3: "POWER_OFF",
                4: "POWER_ON", 5: "IDLE", 6: "BACKDRIVE", 7: "RUNNING", 8: "UPDATING_FIRMWARE"}
_CHECK_ROBOT = ("that the robot is powered on and booted, that this machine reaches it (`ping {host}`, same "
                "subnet), that no firewall blocks TCP 30001-30004 and 29999, and the address (--host or the "
                "cell file's [robot] host); nothing was sent to the robot")
_CHECK_CONTROL = ("that the robot is in Remote Control mode (e-Series: the pendant's top-right icon), that no "
                  "program is running on the pendant and no other ur_rtde client holds the control "
                  "interface, and that the robot is not in a protective or emergency stop; nothing was moved")


def _ur_rtde_port(message: str, default: int) -> int:
    m = re.search(r" at (\d+)", message)
    return int(m.group(1)) if m else default


def connect_rtde(host: str, frequency_hz: float, control=None, receive=None, timeout_s: float = 3.0,
                 port: int = RTDE_PORT, make_control=None, make_receive=None):
    """Connect ur_rtde's receive and control interfaces to the controller at `host`.

    A TCP probe of `port` (RTDE, 30004) with `timeout_s` [s] comes first; any failure is a
    `RobotUnreachableError` naming host, port and what to check. `control`/`receive` already given
    are kept; `make_control`/`make_receive` replace ur_rtde's constructors (tests).
    Returns (control, receive).
    """
    address = f"{host}:{port}"
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        why = (f"no answer within {timeout_s:g} s" if isinstance(exc, TimeoutError)
               else f"{type(exc).__name__}: {exc.strerror or exc}")
        raise RobotUnreachableError("UR controller (RTDE)", address, f"cannot connect ({why})",
                                    _CHECK_ROBOT.format(host=host)) from None
    if make_receive is None or make_control is None:
        try:
            import rtde_control
            import rtde_receive
        except ImportError as exc:
            raise RobotError(f"ur_rtde is not installed ({exc}); `pip install ur_rtde` (a curlbot "
                             "dependency: reinstall with `pip install -e .`)") from None
        make_receive = make_receive or rtde_receive.RTDEReceiveInterface
        make_control = make_control or rtde_control.RTDEControlInterface
    if receive is None:
        try:
            receive = make_receive(host, frequency_hz)
        except RuntimeError as exc:
            raise RobotUnreachableError("UR controller (RTDE)", f"{host}:{_ur_rtde_port(str(exc), port)}",
                                        f"ur_rtde's receive interface could not connect ({exc})",
                                        _CHECK_ROBOT.format(host=host)) from None
    if control is None:
        try:
            control = make_control(host, frequency_hz)
        except RuntimeError as exc:
            with contextlib.suppress(Exception):
                receive.disconnect()
            raise RobotUnreachableError("UR controller (RTDE control)", f"{host}:{_ur_rtde_port(str(exc), port)}",
                                        f"the robot answers but ur_rtde's control interface could not start "
                                        f"({exc})", _CHECK_CONTROL) from None
    return control, receive


@dataclass(frozen=True)
class ControllerLimits:
    """What the UR controller says about its own limits (RTDE), read before a fast motion.

    speed_slider: the pendant's speed slider, getTargetSpeedFraction [0..1]; speed_scaling: the
    scaling actually applied (slider x the controller's own limiting), getSpeedScaling [0..1];
    safety_mode / robot_mode: UR's codes and names (NORMAL / RUNNING when all is well);
    protective_stop, emergency_stop: the two stop flags. None where the controller did not say.
    """

    speed_slider: float | None
    speed_scaling: float | None
    safety_mode: int | None
    safety_mode_name: str
    robot_mode: int | None
    robot_mode_name: str
    protective_stop: bool | None
    emergency_stop: bool | None

    def problems(self, min_speed_fraction: float = 1.0) -> list[str]:
        """Why a motion planned at full speed would not run as planned (empty when it would)."""
        out = []
        if self.safety_mode is not None and self.safety_mode != 1:
            out.append(f"safety mode {self.safety_mode_name} ({self.safety_mode}), not NORMAL")
        if self.robot_mode is not None and self.robot_mode != 7:
            out.append(f"robot mode {self.robot_mode_name} ({self.robot_mode}), not RUNNING")
        if self.protective_stop:
            out.append("a protective stop is active")
        if self.emergency_stop:
            out.append("an emergency stop is active")
        if self.speed_slider is not None and self.speed_slider < min_speed_fraction - 1e-9:
            out.append(f"the speed slider is at {100 * self.speed_slider:.0f} % (needs {100 * min_speed_fraction:.0f} %)")
        if self.speed_scaling is not None and self.speed_scaling < min_speed_fraction - 1e-9:
            out.append(f"the controller scales speeds to {100 * self.speed_scaling:.0f} %")
        return out

    def check(self, what: str = "a fast shot", min_speed_fraction: float = 1.0) -> None:
        """SafetyError naming each reading that would make `what` run slower than planned."""
        bad = self.problems(min_speed_fraction)
        if bad:
            raise SafetyError(f"{what} refused before moving: " + "; ".join(bad) +
                              " (a curling release at a scaled speed misses its target: set the slider to "
                              "100 % and clear the stop on the pendant)")


class RtdeUR5(Robot):
    """A UR5 driven through ur_rtde.

    host: the robot's IP (used only when `control`/`receive` are not given). limits: safety
    limits (default `ur5_limits()`); ur5: the model configuration (its `tcp_offset` is sent with
    `setTcp`); control, receive: injected ur_rtde interfaces (or fakes); gripper: an object
    with `open()`/`close()`; clock: the host clock each swipe row is stamped with
    (`log.extra["t_host_s"]`, the one clock of robots/real/clock.py).
    """

    def __init__(self, host: str = "192.168.1.10", limits: Limits | None = None,
                 ur5: UR5Config | None = None, config: RtdeConfig | None = None,
                 control=None, receive=None, gripper: Gripper | None = None, clock=time.monotonic):
        self.config = config or RtdeConfig()
        self._clock = clock
        self.model = load_ur5(ur5)
        self.kin = Kinematics(self.model)
        self.limits = limits if limits is not None else ur5_limits(self.model)
        if control is None or receive is None:  # a real connection: only then import ur_rtde
            control, receive = connect_rtde(host, self.config.frequency_hz, control=control, receive=receive,
                                            timeout_s=self.config.connect_timeout_s)
        self.host = host
        self.control, self.receive, self.gripper = control, receive, gripper
        self._force_mode = False
        self._dt = 1.0 / self.config.frequency_hz
        self.control.setTcp(matrix_to_pose_vector(self.model.config.tcp_offset))

    def controller_limits(self) -> ControllerLimits:
        """The speed slider, speed scaling, safety and robot modes as the controller reports them
        (getters this ur_rtde version lacks read as None). `.check()` refuses a fast motion."""
        def read(name):
            fn = getattr(self.receive, name, None)
            if fn is None:
                return None
            try:
                return fn()
            except RuntimeError as exc:
                raise RobotUnreachableError("UR controller (RTDE)", f"{self.host}:{RTDE_PORT}",
                                            f"{name} failed ({exc})", _CHECK_ROBOT.format(host=self.host)) from None

        sm, rm = read("getSafetyMode"), read("getRobotMode")
        slider, scaling = read("getTargetSpeedFraction"), read("getSpeedScaling")
        ps, es = read("isProtectiveStopped"), read("isEmergencyStopped")
        return ControllerLimits(
            speed_slider=None if slider is None else float(slider),
            speed_scaling=None if scaling is None else float(scaling),
            safety_mode=None if sm is None else int(sm),
            safety_mode_name=_SAFETY_MODES.get(int(sm), "UNKNOWN") if sm is not None else "unknown",
            robot_mode=None if rm is None else int(rm),
            robot_mode_name=_ROBOT_MODES.get(int(rm), "UNKNOWN") if rm is not None else "unknown",
            protective_stop=None if ps is None else bool(ps), emergency_stop=None if es is None else bool(es))

    def _set_tcp(self, T_flange_tcp: np.ndarray) -> None:
        self.control.setTcp(matrix_to_pose_vector(T_flange_tcp))

    # ============================================================== frames
    @staticmethod
    def _to_ur(T_base: np.ndarray) -> list[float]:
        return matrix_to_pose_vector(np.linalg.inv(T_BASELINK_URBASE) @ T_base)

    @staticmethod
    def _vec_to_ur(v_base: np.ndarray) -> np.ndarray:
        return _R_BL_UB.T @ np.asarray(v_base, dtype=float)

    # ============================================================== state
    def joints(self) -> np.ndarray:
        return np.asarray(self.receive.getActualQ(), dtype=float)

    def tcp_pose(self) -> np.ndarray:
        return np.asarray(T_BASELINK_URBASE) @ pose_vector_to_matrix(self.receive.getActualTCPPose())

    def tcp_wrench(self) -> np.ndarray:
        w = self.config.force_sign * np.asarray(self.receive.getActualTCPForce(), dtype=float)
        return np.concatenate([_R_BL_UB @ w[:3], _R_BL_UB @ w[3:]])

    def tcp_velocity(self) -> np.ndarray:
        """Measured TCP linear velocity (3,) [m/s], base frame."""
        return _R_BL_UB @ np.asarray(self.receive.getActualTCPSpeed(), dtype=float)[:3]

    # ============================================================== guards
    @contextlib.contextmanager
    def _guarded(self):
        """Whatever goes wrong inside a motion, the arm is told to stop before it propagates."""
        try:
            yield
        except BaseException:
            self._halt()
            raise

    def _halt(self) -> None:
        with contextlib.suppress(Exception):
            if self._force_mode:
                self.control.forceModeStop()
        self._force_mode = False
        with contextlib.suppress(Exception):
            self.control.speedStop()

    def stop(self) -> None:
        self._halt()

    def __exit__(self, exc_type, exc, tb) -> bool:
        self._halt()
        if exc_type is not None:
            with contextlib.suppress(Exception):
                self.control.stopScript()
        return False

    def _ok(self, name: str, result) -> None:
        if result is False:
            raise RobotError(f"ur_rtde {name} returned False (the controller refused the command)")

    # ============================================================== execution (checked by Robot)
    def _exec_joints(self, q_target, traj: JointTrajectory, speed_rps: float, accel_rps2: float) -> None:
        with self._guarded():
            self._ok("moveJ", self.control.moveJ(list(map(float, q_target)), speed_rps, accel_rps2))

    def _exec_linear(self, T_target, traj: JointTrajectory, speed_mps: float, accel_mps2: float) -> None:
        with self._guarded():
            self._ok("moveL", self.control.moveL(self._to_ur(T_target), speed_mps, accel_mps2))

    def _exec_follow(self, trajectory: JointTrajectory) -> None:
        with self._guarded():
            self._servo(trajectory)

    def _servo(self, traj: JointTrajectory, on_sample=None) -> None:
        """servoJ through `traj` resampled at the RTDE rate; on_sample(k_plan, t) per period."""
        t = np.arange(traj.t_s[0], traj.t_s[-1] + 0.5 * self._dt, self._dt)
        q = np.stack([np.interp(t, traj.t_s, traj.q[:, j]) for j in range(6)], axis=1)
        cfg = self.config
        for i in range(len(t)):
            t_cycle = self.control.initPeriod()
            self.control.servoJ(list(map(float, q[i])), 0.0, 0.0, self._dt,
                                cfg.servo_lookahead_s, cfg.servo_gain)
            if on_sample is not None:
                on_sample(int(np.searchsorted(traj.t_s, t[i] - 1e-12)), float(t[i] - traj.t_s[0]))
            self.control.waitPeriod(t_cycle)
        self.control.servoStop()

    def _exec_contact(self, traj: JointTrajectory, u: np.ndarray, speed_mps: float, threshold_n: float,
                      max_distance_m: float) -> ContactResult:
        with self._guarded():
            return self._until_contact(u, speed_mps, threshold_n, max_distance_m)

    def _until_contact(self, u: np.ndarray, v: float, thr: float, dmax: float) -> ContactResult:
        cfg = self.config
        accel = min(cfg.contact_accel_mps2, self.limits.tcp_accel_max_mps2)
        self._ok("zeroFtSensor", self.control.zeroFtSensor())  # in free space, before touching
        p0 = self.tcp_pose()[:3, 3]
        xd = [*map(float, self._vec_to_ur(u * v)), 0.0, 0.0, 0.0]
        # enough periods to cover dmax at v plus the ramp, then give up
        max_periods = int((dmax / v + v / accel) / self._dt * 1.5) + 10
        force, travelled, contacted = 0.0, 0.0, False
        for _ in range(max_periods):
            t_cycle = self.control.initPeriod()
            self.control.speedL(xd, accel, self._dt)
            force = -float(self.tcp_wrench()[:3] @ u)
            travelled = float((self.tcp_pose()[:3, 3] - p0) @ u)
            self.control.waitPeriod(t_cycle)
            if force > self.limits.force_max_n:
                raise SafetyError(f"contact force {force:.2f} N exceeded the limit "
                                  f"{self.limits.force_max_n:g} N during the approach; arm stopped")
            if force >= thr:
                contacted = True
                break
            if travelled >= dmax:
                break
        self._ok("speedStop", self.control.speedStop(10.0))
        T = self.tcp_pose()
        return ContactResult(contacted, force, T, float((T[:3, 3] - p0) @ u))

    def _exec_swipe(self, plan: SwipePlan) -> SwipeLog:
        cfg = self.config
        T_start, u_dir, dist, press, normal = plan.T_start, plan.direction, plan.distance_m, plan.press, plan.normal
        speed_mps, accel_mps2, force_n = plan.speed_mps, plan.accel_mps2, plan.force_n
        # the controller's own lines to the approach pose and down to the start, checked too
        self.plan_linear(self.joints(), plan.T_above, cfg.approach_speed_mps, cfg.approach_accel_mps2)
        self.plan_linear(plan.q_above, T_start, cfg.approach_speed_mps / 2, cfg.approach_accel_mps2)
        profile = trapezoid_profile(dist, speed_mps, accel_mps2, self._dt)
        with self._guarded():
            self._ok("moveL", self.control.moveL(self._to_ur(plan.T_above), cfg.approach_speed_mps,
                                                 cfg.approach_accel_mps2))
            self._ok("moveL", self.control.moveL(self._to_ur(T_start), cfg.approach_speed_mps / 2,
                                                 cfg.approach_accel_mps2))
            contact = None
            if force_n is not None:
                contact = self._until_contact(press, cfg.press_approach_mps, force_n,
                                              cfg.press_search_m)
                if contact.contacted:
                    T_task = self.tcp_pose()
                    # compliant along the task frame's z = the tool axis, pressing along +z_tool
                    self._ok("forceMode", self.control.forceMode(
                        self._to_ur(T_task), [0, 0, 1, 0, 0, 0], [0.0, 0.0, float(force_n), 0.0, 0.0, 0.0],
                        2, list(cfg.force_mode_limits)))
                    self._force_mode = True
            rows, t_host = [], []
            for k, v in enumerate(profile.v_mps):
                t_cycle = self.control.initPeriod()
                xd = [*map(float, self._vec_to_ur(u_dir * v)), 0.0, 0.0, 0.0]
                t_host.append(self._clock())           # the host time of the row (robots/real/clock.py)
                self.control.speedL(xd, float(accel_mps2), self._dt)
                rows.append((profile.t_s[k], self.tcp_pose(), self.tcp_velocity(), self.tcp_wrench()))
                self.control.waitPeriod(t_cycle)
            self._ok("speedStop", self.control.speedStop(10.0))
            if self._force_mode:
                self._ok("forceModeStop", self.control.forceModeStop())
                self._force_mode = False
            T_lift = self.tcp_pose()
            T_lift[:3, 3] += normal * cfg.lift_m
            T_lift[:3, :3] = T_start[:3, :3]
            self._ok("moveL", self.control.moveL(self._to_ur(T_lift), cfg.approach_speed_mps,
                                                 cfg.approach_accel_mps2))
        n = len(rows)
        wrench = np.array([r[3] for r in rows]).reshape(n, 6)
        return SwipeLog(
            t_s=np.array([r[0] for r in rows]), T_tcp=np.array([r[1] for r in rows]).reshape(n, 4, 4),
            v_tcp_mps=np.array([r[2] for r in rows]).reshape(n, 3), wrench=wrench,
            press_n=np.full(n, np.nan if force_n is None or not (contact and contact.contacted)
                            else float(force_n)),
            contact=(wrench[:, :3] @ normal) > cfg.contact_onset_n, normal=normal,
            direction=u_dir, speed_mps=float(speed_mps), accel_mps2=float(accel_mps2),
            distance_m=dist, force_n=force_n, source="ur_rtde",
            extra={"contact_force_n": None if contact is None else contact.force_n,
                   "t_host_s": np.asarray(t_host, float)})

    # ============================================================== gripper
    def _need_gripper(self) -> Gripper:
        if self.gripper is None:
            raise RobotError("RtdeUR5 has no gripper: pass gripper=<object with open() and close()> "
                             "(e.g. a wrapper around the Robotiq/OnRobot driver)")
        return self.gripper

    def gripper_open(self) -> None:
        self._need_gripper().open()

    def gripper_close(self) -> object:
        """Close the injected gripper; returns its own report of what it holds (None if it
        cannot tell), which the grasp policy uses to detect a missed grasp."""
        return self._need_gripper().close()

    def _exec_release(self, trajectory: JointTrajectory, k_rel: int, t_rel: float) -> ReleaseResult:
        gripper = self._need_gripper()
        state: dict = {}

        def on_sample(k, t):
            if "index" not in state and t >= t_rel - 0.5 * self._dt:
                gripper.open()
                state.update(index=k_rel, time_s=t, T=self.tcp_pose(), v=self.tcp_velocity())

        with self._guarded():
            self._servo(trajectory, on_sample)
            if "index" not in state:
                gripper.open()
                state.update(index=k_rel, time_s=t_rel, T=self.tcp_pose(), v=self.tcp_velocity())
        nan3 = np.full(3, np.nan)
        return ReleaseResult(state["index"], state["time_s"], state["T"], state["v"], nan3, None, nan3)
