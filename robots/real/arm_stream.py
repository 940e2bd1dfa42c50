"""The arm's measured state as a time-stamped stream, for the one clock (robots/real/clock.py).

`RtdeUR5.swipe` logs its rows against the planned profile's time, which is not the host's. The
arm stream that is aligned with the tactile and audio streams comes from `ArmRecorder`: a thread
that reads ur_rtde's receive interface every `period_s` (its getters return the latest RTDE packet,
which ur_rtde's own thread keeps receiving at the controller rate), keeps each new packet once
(by the controller's `getTimestamp`, seconds since the controller booted) and stamps it with
`time.monotonic()`. The (controller time, host time) pairs give the controller clock's offset and
skew (`fit_clock`, nominal 1 s per s), so every packet lands on the host time base even when the
thread was late to read it. Tested against the fake RTDE receive interface; never on a robot.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from robots.real.clock import Stamped, fit_clock
from robots.real.errors import RobotUnreachableError

__all__ = ["ArmRecorder", "ArmStreamConfig"]


@dataclass(frozen=True)
class ArmStreamConfig:
    """period_s: how often the thread reads the receive interface [s] (faster than the controller's
    2 ms wastes nothing but CPU); max_samples: a recording's bound; transport_latency_s: the RTDE
    delivery delay every packet shares [s] (see robots.real.clock)."""

    period_s: float = 0.001
    max_samples: int = 600_000
    transport_latency_s: float = 0.0


class ArmRecorder:
    """Records (controller time, TCP pose, TCP wrench) from an `RtdeUR5` in a background thread.

    ``rec = ArmRecorder(robot); rec.start(); ...; streams = rec.stop()`` -> {"arm_wrench": (N, 6)
    [N, N m] base frame, "arm_position": (N, 3) [m]} as `Stamped` on the host clock.
    """

    def __init__(self, robot, config: ArmStreamConfig | None = None, clock=time.monotonic):
        self.robot, self.config, self.clock = robot, config or ArmStreamConfig(), clock
        self._rows: list = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: str | None = None

    def _run(self) -> None:
        last_ts = None
        receive = self.robot.receive
        for _ in range(self.config.max_samples * 20):      # bounded: at most 20 reads per packet kept
            if self._stop.is_set() or len(self._rows) >= self.config.max_samples:
                return
            try:
                ts = float(receive.getTimestamp())
                if ts != last_ts:
                    t = self.clock()
                    self._rows.append((ts, t, self.robot.tcp_wrench(), self.robot.tcp_pose()[:3, 3]))
                    last_ts = ts
            except Exception as exc:  # the connection dropped: stop and report it in stop()
                self._error = f"{type(exc).__name__}: {exc}"
                return
            self._stop.wait(self.config.period_s)

    def start(self) -> None:
        self._rows, self._error = [], None
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="arm stream", daemon=True)
        self._thread.start()

    def stop(self) -> dict[str, Stamped]:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        rows = self._rows
        host = getattr(self.robot, "host", "the robot")
        if self._error is not None and len(rows) < 2:
            raise RobotUnreachableError("UR controller (RTDE)", f"{host}:30004",
                                        f"the arm stream stopped ({self._error})",
                                        "the network and the controller's state on the pendant")
        if len(rows) < 2:
            raise RobotUnreachableError("UR controller (RTDE)", f"{host}:30004",
                                        f"the arm stream got {len(rows)} packet(s)",
                                        "that the controller is streaming (getTimestamp advances)")
        ts = np.array([r[0] for r in rows])
        fit = fit_clock(ts, [r[1] for r in rows], 1.0, self.config.transport_latency_s)
        rate_hz = float(1.0 / np.median(np.diff(ts)))      # the packets kept (500 Hz if none missed)
        t_host = fit.host_time(ts)
        extra = {"controller_time_s": ts, "error": self._error}
        return {
            "arm_wrench": Stamped("arm_wrench", t_host, np.array([r[2] for r in rows]), "N, N m", rate_hz, fit, extra),
            "arm_position": Stamped("arm_position", t_host, np.array([r[3] for r in rows]), "m", rate_hz, fit, extra),
        }
