"""A fake of the Robotiq Grippers URCap's socket server (TCP 63352 on the controller), on 127.0.0.1
and a free port: the same ASCII lines (SET ... -> 'ack', GET VAR -> 'VAR n') and a gripper model
driven by the host clock, so that the state a GET reads depends only on when it is read.

Model: activation takes `activate_s`; after a SET with GTO 1 the fingers start moving
`latency_s` later at `speed_cps` [counts/s] towards POS; closing stops at `object_at` when
`object_present` (OBJ 2), otherwise at the target (OBJ 3); while moving OBJ is 0. The handler loop
ends when the client disconnects or after `max_commands`.
"""

from __future__ import annotations

import socketserver
import threading
import time


class FakeRobotiqState:
    """The gripper model. A command is taken up `latency_s` after it arrived: only then PRE
    echoes the new target, OBJ turns 0 (moving) and the fingers start; until then every register
    reads as before the command (as on the real gripper, PRE and OBJ change together)."""

    def __init__(self, latency_s=0.030, speed_cps=2000.0, object_at=120, object_present=True, activate_s=0.05):
        self.latency_s, self.speed_cps, self.object_at = latency_s, speed_cps, object_at
        self.object_present, self.activate_s = object_present, activate_s
        self.lock = threading.Lock()
        self.act, self.t_act = 0, None
        self.pre_before, self.pre, self.pos0, self.obj_before, self.t_cmd = 0, 0, 0.0, 3, None
        self.commands: list[str] = []

    def _status(self, now):
        """(position [counts], PRE, OBJ) at host time `now`."""
        if self.t_cmd is None or now - self.t_cmd < self.latency_s:
            return self.pos0, self.pre_before, self.obj_before
        moving_t = now - self.t_cmd - self.latency_s
        direction = (self.pre > self.pos0) - (self.pre < self.pos0)
        if direction == 0:
            return self.pos0, self.pre, self.obj_before if self.obj_before == 2 else 3
        stop, final = float(self.pre), 3
        if direction > 0 and self.object_present and self.pos0 < self.object_at <= self.pre:
            stop, final = float(self.object_at), 2
        p = self.pos0 + direction * self.speed_cps * moving_t
        if (p - stop) * direction >= 0:
            return stop, self.pre, final
        return p, self.pre, 0

    def sta(self, now):
        if self.act == 0:
            return 0
        return 3 if now - self.t_act >= self.activate_s else 1

    def handle(self, line: str) -> str:
        now = time.monotonic()
        with self.lock:
            self.commands.append(line)
            words = line.split()
            if len(words) >= 3 and words[0] == "SET" and len(words) % 2 == 1:
                vals = dict(zip(words[1::2], map(int, words[2::2])))
                if "ACT" in vals:
                    self.act, self.t_act = vals["ACT"], now
                if vals.get("GTO") == 1:
                    p, pre, obj = self._status(now)
                    self.pos0, self.pre_before, self.obj_before = p, pre, obj
                    self.pre, self.t_cmd = vals.get("POS", self.pre), now
                return "ack"
            if len(words) == 2 and words[0] == "GET":
                p, pre, obj = self._status(now)
                values = {"POS": int(round(p)), "PRE": pre, "OBJ": obj, "STA": self.sta(now),
                          "ACT": self.act, "FLT": 0}
                if words[1] in values:
                    return f"{words[1]} {values[words[1]]}"
            return "?"


class FakeRobotiqServer:
    """Context manager; `port` is where it listens, `state` the gripper model."""

    def __init__(self, state: FakeRobotiqState | None = None, max_commands: int = 100_000):
        self.state = state or FakeRobotiqState()
        state_ref, limit = self.state, max_commands

        class Handler(socketserver.BaseRequestHandler):
            def handle(self):
                buf = b""
                for _ in range(limit):
                    data = self.request.recv(1024)
                    if not data:
                        return
                    buf += data
                    while b"\n" in buf:
                        line, buf = buf.split(b"\n", 1)
                        self.request.sendall(state_ref.handle(line.decode().strip()).encode())

        socketserver.ThreadingTCPServer.allow_reuse_address = True
        self._server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self.port = self._server.server_address[1]
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05},
                                        daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=5)
        return False
