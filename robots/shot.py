"""The shot's delivery: ONE sequence of arm commands for both cells (issue 26 item 4).

A curling shot on any cell is the same motion: (optionally) open the jaws and come down over
block a, close on it, plan the straight release line along the lane from where the arm really is
(`reasoning.shots.release_line`: ramp at the plan's acceleration, cruise, release, cruise, brake;
`robots.planning.plan_line` checks the joint limits along the whole line before anything moves)
and run it with the timed gripper release (`Robot.timed_release`), the open command led by
`lead_s` before the release time. Each cell keeps only what is its own around it: the simulated
cell places the blocks, steps the lane's physics until they rest and renders its lane camera
(robots/sim/lane.py); the real cell checks its controller and latency, plans the approach poses
and reads its lane camera (robots/real/cell.py). Either moves the arm out of the camera's view
afterwards with `robots.cell.clear_view`.

It lives in robots/ (like `Robot.swipe`, a skill of the arm) rather than in policies/ because
the simulated lane's `execute_shot` (robots/sim/lane.py), which the benches and the simulated
cell call, delivers arm shots itself and robots/ never imports policies/.

Safety: every motion is a checked `Robot` command (the approach moves, the planned line); an
error raised while the arm moves stops it (`Robot.stop`) before it propagates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from reasoning.shots import release_line

__all__ = ["ReleaseLine", "deliver_release", "plan_release_line"]

#: The lane's direction in the robot base frame: the release line runs along +x.
LANE_DIRECTION = (1.0, 0.0, 0.0)


@dataclass(frozen=True)
class ReleaseLine:
    """The release motion of one shot.

    speed_mps: the commanded release (cruise) speed [m/s]; accel_mps2: the ramp and braking
    acceleration [m/s^2]; cruise_m: the steady stretch before (and after) the release [m];
    t_release_s: when the block is to leave, from the line's start [s] (None: the line's own
    release point, the middle of its cruise); lead_s: how long before that the open command is
    sent [s] (the gripper's latency on a real cell; minus the simulated timing jitter);
    dt_s: the trajectory's sample period [s].
    """

    speed_mps: float
    accel_mps2: float
    cruise_m: float
    t_release_s: float | None = None
    lead_s: float = 0.0
    dt_s: float = 1.0 / 500.0


def plan_release_line(kin, q_start, line: ReleaseLine, limits):
    """The release line from joint configuration `q_start`: (trajectory, length [m], release time
    [s], open-command time [s] clipped to the trajectory). Raises the planner's `SafetyError` /
    `IKError` naming the joint or limit that binds; nothing moves."""
    from robots.planning import plan_line

    distance, t_line = release_line(line.speed_mps, line.accel_mps2, line.cruise_m)
    traj = plan_line(kin, q_start, direction=LANE_DIRECTION, distance_m=distance, speed_mps=line.speed_mps,
                     accel_mps2=line.accel_mps2, dt_s=line.dt_s, limits=limits)
    t_r = t_line if line.t_release_s is None else float(line.t_release_s)
    t_cmd = float(np.clip(t_r - line.lead_s, traj.t_s[0], traj.t_s[-1]))
    return traj, distance, t_r, t_cmd


def deliver_release(robot, line: ReleaseLine, *, check_held: Callable[[object], None],
                    approach: Sequence[tuple[np.ndarray, float, float]] = (), before_grasp: Callable | None = None):
    """Grasp block a and release it along the lane: the one delivery of both cells.

    approach: (T_base_tcp, speed [m/s], accel [m/s^2]) linear moves made after opening the jaws,
        down to the grasp pose (empty: the arm already stands at the grasp pose, jaws open).
    check_held(held): called with what `gripper_close` returned; raises when it is not block a
        (the cell says what to do: the real cell backs off first).
    before_grasp(): called at the grasp pose, before the jaws close (the simulated cell lets the
        world settle there).
    Returns (trajectory, release record of `timed_release`). The line is planned from the arm's
    measured joints after the grasp; a planner or safety error leaves the arm where it stands.
    """
    try:
        if approach:
            robot.gripper_open()
            for T, speed, accel in approach:
                robot.move_linear(T, speed, accel)
        if before_grasp is not None:
            before_grasp()
        check_held(robot.gripper_close())
        traj, _, _, t_cmd = plan_release_line(robot.kin, robot.joints(), line, robot.limits)
        return traj, robot.timed_release(traj, release_time_s=t_cmd)
    except BaseException:
        stop = getattr(robot, "stop", None)
        if callable(stop):
            try:
                stop()
            except Exception:   # the original error is the one to report
                pass
        raise
