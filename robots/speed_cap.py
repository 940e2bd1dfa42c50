"""Reduced-speed mode as a wrapper around any `robots.interface.Robot` (issue 26 item 1).

Setting up a new cell, every motion runs at a fraction of its commanded speed (the cell file's
`[robot] reduced_speed_fraction`, 10 %): `SpeedCapped(robot, fraction)` scales every speed and
acceleration a policy commands, the backend's own approach and contact speeds (the fields of
`CAPPED_CONFIG_FIELDS` its config has), stretches given trajectories in time, and refuses
`timed_release` (a shot: its release speed is the point of it). Everything else (state, limits,
gripper, `stop`, a real arm's `controller_limits`) is the wrapped robot's; its checks run on
the capped command, so a capped motion is checked as it will run.
"""

from __future__ import annotations

import dataclasses

from reasoning.errors import ConfigError
from robots.errors import SafetyError

__all__ = ["CAPPED_CONFIG_FIELDS", "SpeedCapped", "speed_capped"]

#: A backend config's speeds [m/s] and accelerations [m/s^2] of motions it makes on its own
#: (approach, press, contact search); capped with the commanded ones.
CAPPED_CONFIG_FIELDS = ("contact_speed_max_mps", "press_approach_mps", "approach_speed_mps",
                        "approach_accel_mps2", "contact_accel_mps2")


class SpeedCapped:
    """`robot` with every speed and acceleration times `fraction` (0 < f <= 1; module docstring)."""

    _OWN = ("robot", "_base_config", "_speed_fraction")

    def __init__(self, robot, fraction: float):
        self.robot = robot
        self._base_config = robot.config
        self.speed_fraction = fraction

    # -- the wrapped robot for everything else (reads and writes: e.g. the swipe's `limits`)
    def __getattr__(self, name):
        return getattr(self.robot, name)

    def __setattr__(self, name, value):
        if name in self._OWN or name == "speed_fraction":
            object.__setattr__(self, name, value)
        else:
            setattr(self.robot, name, value)

    @property
    def speed_fraction(self) -> float:
        return self._speed_fraction

    @speed_fraction.setter
    def speed_fraction(self, value: float) -> None:
        """Set the cap (1.0: none); the backend's own approach and contact speeds follow."""
        f = float(value)
        if not 0 < f <= 1:
            raise ConfigError(f"speed fraction {value!r}; expected 0 < f <= 1")
        object.__setattr__(self, "_speed_fraction", f)
        c = self._base_config
        names = {fld.name for fld in dataclasses.fields(c)}
        self.robot.config = c if f == 1.0 else dataclasses.replace(
            c, **{n: getattr(c, n) * f for n in CAPPED_CONFIG_FIELDS if n in names})

    @property
    def reduced(self) -> bool:
        return self.speed_fraction < 1.0

    # -- the capped commands
    def move_joints(self, q, speed_rps: float = 1.0, accel_rps2: float = 2.0) -> None:
        f = self.speed_fraction
        self.robot.move_joints(q, speed_rps * f, accel_rps2 * f)

    def move_linear(self, T_target, speed_mps: float = 0.1, accel_mps2: float = 0.5) -> None:
        f = self.speed_fraction
        self.robot.move_linear(T_target, speed_mps * f, accel_mps2 * f)

    def move_until_contact(self, direction, speed_mps, force_threshold_n, max_distance_m):
        return self.robot.move_until_contact(direction, speed_mps * self.speed_fraction, force_threshold_n,
                                             max_distance_m)

    def swipe(self, T_start, direction, distance_m, speed_mps, accel_mps2, force_n=None):
        f = self.speed_fraction
        log = self.robot.swipe(T_start, direction, distance_m, speed_mps * f, accel_mps2 * f, force_n)
        log.extra["speed_fraction"] = f
        return log

    def follow(self, trajectory) -> None:
        if self.reduced:
            f, t0 = self.speed_fraction, trajectory.t_s[0]
            trajectory = dataclasses.replace(trajectory, t_s=t0 + (trajectory.t_s - t0) / f, qd=trajectory.qd * f)
        self.robot.follow(trajectory)

    def timed_release(self, trajectory, release_time_s=None, release_index=None):
        if self.reduced:
            raise SafetyError(f"reduced-speed mode ({100 * self.speed_fraction:.0f} %): a shot (timed "
                              "release) is refused; nothing moved. Leave reduced-speed mode to shoot")
        return self.robot.timed_release(trajectory, release_time_s, release_index)

    def __enter__(self) -> "SpeedCapped":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        return self.robot.__exit__(exc_type, exc, tb)


def speed_capped(robot, fraction: float):
    """`robot` in reduced-speed mode at `fraction` (an already capped one re-capped; 1.0: as it is)."""
    if isinstance(robot, SpeedCapped):
        robot.speed_fraction = fraction
        return robot
    return robot if float(fraction) == 1.0 else SpeedCapped(robot, fraction)
