"""`CheckingRobot`: a `robots.interface.Robot` that checks and records every command and moves
nothing (issue 26 item 2: the dry run is the job).

Its public motion methods are `Robot`'s own, so every command is checked exactly as on the
simulated or the real arm (reach, joint and TCP limits, speeds, force) and refused with the
same message; what passes is appended to `commands` (a `Command`: what, where the TCP ends
up, speed, acceleration) and the arm's state moves to where the command would leave it.
Its sensing answers with the cell's nominal values: a contact search stops at the surveyed
surface height (`surface_z_m`) with the threshold force, a swipe presses the surface with the
commanded force along its planned line, the gripper holds whatever it closes on. A shot's
release happens at the planned sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.interface import ContactResult, ReleaseResult, Robot, SwipeLog, SwipePlan, reachable_or_raise
from robots.kinematics import Kinematics
from robots.limits import Limits, ur5_limits
from robots.model import UR5Config, load_ur5
from robots.planning import JointTrajectory, trapezoid_profile

__all__ = ["CheckingRobot", "Command"]


@dataclass(frozen=True)
class Command:
    """One checked command: `kind` (the `Robot` method), the TCP position it ends at [m] (base
    frame), its speed [m/s or rad/s] and acceleration (nan when none), and a short `detail`."""

    kind: str
    tcp_m: tuple[float, float, float]
    speed: float = float("nan")
    accel: float = float("nan")
    detail: str = ""

    def line(self) -> str:
        speed = "" if not np.isfinite(self.speed) else f" at {self.speed:.3f} ({self.accel:.2f})"
        detail = f" {self.detail}" if self.detail else ""
        return f"{self.kind} -> {[round(x, 4) for x in self.tcp_m]} m{speed}{detail}"


class CheckingRobot(Robot):
    """Checks and records, moves nothing (module docstring).

    q_start: where the arm is (e.g. the real arm's measured joints) [rad]; ur5: the model (its
    TCP); limits: default `ur5_limits()`; config: the backend settings whose approach and
    contact speeds it checks (default the ur_rtde arm's `RtdeConfig`); surface_z_m: the surveyed
    surface height [m] a contact search finds (None: never); controller: what
    `controller_limits()` reports (the real arm's reading, or None: not read).
    """

    def __init__(self, q_start: object, ur5: UR5Config | None = None, limits: Limits | None = None,
                 config=None, surface_z_m: float | None = None, controller=None):
        from robots.rtde_ur5 import RtdeConfig

        self.model = load_ur5(ur5)
        self.kin = Kinematics(self.model)
        self.limits = limits if limits is not None else ur5_limits(self.model)
        self.config = config or RtdeConfig()
        self.surface_z_m = surface_z_m
        self.controller = controller
        self._q = np.array(q_start, dtype=float)
        self._wrench = np.zeros(6)
        self.holding = False
        self.commands: list[Command] = []

    # -- state: where the commands so far left the arm
    def joints(self) -> np.ndarray:
        return self._q.copy()

    def tcp_pose(self) -> np.ndarray:
        return self.kin.fk(self._q)

    def tcp_wrench(self) -> np.ndarray:
        return self._wrench.copy()

    def tcp_velocity(self) -> np.ndarray:
        return np.zeros(3)

    def controller_limits(self):
        from robots.rtde_ur5 import ControllerLimits

        if self.controller is not None:
            return self.controller
        return ControllerLimits(None, None, None, "not read (dry run)", None, "not read (dry run)", None, None)

    def _record(self, kind: str, speed: float = float("nan"), accel: float = float("nan"), detail: str = "") -> None:
        self.commands.append(Command(kind, tuple(float(x) for x in self.tcp_pose()[:3, 3]), float(speed),
                                     float(accel), detail))

    # -- execution: nothing moves; the state goes where the checked plan ends
    def _exec_joints(self, q_target, traj: JointTrajectory, speed_rps: float, accel_rps2: float) -> None:
        self._q = np.array(q_target, float)
        self._record("move_joints", speed_rps, accel_rps2)

    def _exec_linear(self, T_target, traj: JointTrajectory, speed_mps: float, accel_mps2: float) -> None:
        self._q = np.array(traj.q[-1], float)
        self._record("move_linear", speed_mps, accel_mps2)

    def _exec_follow(self, trajectory: JointTrajectory) -> None:
        self._q = np.array(trajectory.q[-1], float)
        self._record("follow", detail=f"{trajectory.t_s[-1] - trajectory.t_s[0]:.3f} s")

    def _exec_contact(self, traj: JointTrajectory, u: np.ndarray, speed_mps: float, threshold_n: float,
                      max_distance_m: float) -> ContactResult:
        """Along the checked line until the TCP reaches the surveyed surface (nominal contact)."""
        p0 = traj.T_tcp[0, :3, 3]
        z = traj.T_tcp[:, 2, 3]
        hit = np.flatnonzero(z <= self.surface_z_m) if self.surface_z_m is not None else np.array([], int)
        k = int(hit[0]) if hit.size else len(traj) - 1
        self._q = np.array(traj.q[k], float)
        force = float(threshold_n) if hit.size else 0.0
        self._wrench = np.concatenate([-u * force, np.zeros(3)])
        T = self.tcp_pose()
        self._record("move_until_contact", speed_mps, float("nan"),
                     f"contact at z = {T[2, 3]:.4f} m" if hit.size else "no contact (nominal surface not reached)")
        return ContactResult(bool(hit.size), force, T, float((T[:3, 3] - p0) @ u))

    def _exec_swipe(self, plan: SwipePlan) -> SwipeLog:
        """The planned line, pressed into the surveyed surface with the commanded force (or at
        the start height when position-only), then the lift."""
        prof = trapezoid_profile(plan.distance_m, plan.speed_mps, plan.accel_mps2, self.plan_dt_s)
        z0 = plan.T_start[2, 3]
        on = self.surface_z_m is not None and (plan.force_n is not None or z0 <= self.surface_z_m + 1e-9)
        z = self.surface_z_m if on and plan.force_n is not None else z0
        n = prof.t_s.size
        T = np.repeat(plan.T_start[None], n, axis=0)
        T[:, :3, 3] = plan.T_start[:3, 3] + np.outer(prof.s_m, plan.direction)
        T[:, 2, 3] = z
        force = float(plan.force_n) if on and plan.force_n is not None else 0.0
        wrench = np.zeros((n, 6))
        wrench[:, :3] = plan.normal * force
        T_lift = T[-1].copy()
        T_lift[:3, 3] += plan.normal * self.config.lift_m
        self._q = reachable_or_raise(self.kin, T_lift, plan.q_start, "swipe lift")
        self._wrench = np.zeros(6)
        self._record("swipe", plan.speed_mps, plan.accel_mps2,
                     f"{plan.distance_m:.3f} m " + ("position only" if plan.force_n is None else
                                                    f"pressed at {plan.force_n:.2f} N") + f" from z = {z:.4f} m")
        return SwipeLog(t_s=prof.t_s.copy(), T_tcp=T, v_tcp_mps=np.outer(prof.v_mps, plan.direction), wrench=wrench,
                        press_n=np.full(n, np.nan if plan.force_n is None else force),
                        contact=np.full(n, on), normal=plan.normal, direction=plan.direction,
                        speed_mps=plan.speed_mps, accel_mps2=plan.accel_mps2, distance_m=plan.distance_m,
                        force_n=plan.force_n, source="dry run", extra={"t_host_s": prof.t_s.copy()})

    def _exec_release(self, trajectory: JointTrajectory, k_rel: int, t_rel: float) -> ReleaseResult:
        T_rel = trajectory.T_tcp[k_rel]
        v = np.gradient(trajectory.T_tcp[:, :3, 3], trajectory.t_s, axis=0)[k_rel] if len(trajectory) > 1 \
            else np.zeros(3)
        self._q = np.array(trajectory.q[-1], float)
        self.holding = False
        self._record("timed_release", float(np.linalg.norm(v)), float("nan"),
                     f"release at {t_rel:.3f} s, x = {T_rel[0, 3]:.4f} m")
        nan3 = np.full(3, np.nan)
        return ReleaseResult(k_rel, t_rel, T_rel, v, nan3, None, nan3)

    # -- gripper and stop
    def gripper_open(self) -> None:
        self.holding = False
        self._record("gripper_open")

    def gripper_close(self) -> bool:
        """Nominal: the jaws close on what the plan put between them."""
        self.holding = True
        self._record("gripper_close")
        return True

    def stop(self) -> None:
        """Nothing moves, nothing to stop."""
