"""A local stand-in for XELA's `xela_server`: a websocket server on 127.0.0.1 (a free port) that
replays data messages in the server's format (see robots/real/xela.py's docstring) at a set rate.

`xela_messages` writes such a stream: one XR1944-like 4x4 sensor, hex "data", an increasing
"message" counter, a press that ramps the z counts up and shifts y. `FakeXelaServer(messages,
drop_after=k)` closes the first connection after k messages (the client must reconnect and the
stream goes on where it was). Every loop is bounded by the number of messages.
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
from websockets.sync.server import serve

N_TAXELS = 16


def taxel_counts(k: int, n_taxels: int = N_TAXELS) -> np.ndarray:
    """(T, 3) raw counts of message k: x ~32,768, y = 16,300 + 200 per N, z = 38,000 + 1,000 per
    N, with the press (N) = 0 for k < 20, then 0.05 N per message up to 3 N."""
    press_n = float(np.clip((k - 20) * 0.05, 0.0, 3.0))
    out = np.empty((n_taxels, 3), dtype=np.int64)
    for t in range(n_taxels):
        out[t] = (32768 + t, 16300 + int(round(200 * press_n)) + t, 38000 + int(round(1000 * press_n)) + 2 * t)
    return out


def xela_messages(n: int, start: int = 1, model: str = "XR1944", sensor: str = "1") -> list[dict]:
    """n data messages with counters start..start+n-1, in the XELA server's JSON layout."""
    msgs = []
    for i in range(n):
        k = start + i
        counts = taxel_counts(k)
        data = ",".join(f"{v:04x}" for v in counts.reshape(-1))
        msgs.append({"message": k, "time": 1_700_000_000.0 + 0.01 * k,
                     sensor: {"data": data, "sensor": sensor, "taxels": N_TAXELS, "model": model}})
    return msgs


class FakeXelaServer:
    """Replays `messages` to each client at `rate_hz`, a Welcome first; `drop_after` closes the
    first connection after that many messages. Use as a context manager; `url` is its address."""

    def __init__(self, messages: list[dict], rate_hz: float = 200.0, drop_after: int | None = None,
                 welcome: bool = True, raw_frames: list[str] | None = None):
        self.messages, self.rate_hz, self.drop_after, self.welcome = messages, rate_hz, drop_after, welcome
        self.raw_frames = raw_frames or []
        self.sent = 0
        self.connections = 0
        self.scheduled_s: dict[int, float] = {}   # counter -> host time the "sensor" sampled it
        self._server = serve(self._handler, "127.0.0.1", 0, compression=None)
        self.port = self._server.socket.getsockname()[1]
        self.url = f"ws://127.0.0.1:{self.port}"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)

    def _handler(self, ws) -> None:
        self.connections += 1
        first = self.connections == 1
        if self.welcome:
            ws.send(json.dumps({"ip": "127.0.0.1", "port": self.port, "connections": self.connections,
                                "sensors": ["XR1944"], "message": "Welcome"}))
        for frame in self.raw_frames:
            ws.send(frame)
        sent_here = 0
        period = 1.0 / self.rate_hz
        t0 = time.monotonic() - self.sent * period   # one schedule across connections, as a sensor's
        while self.sent < len(self.messages):
            if first and self.drop_after is not None and sent_here >= self.drop_after:
                return  # returning from the handler closes this connection mid-stream
            due = t0 + (self.sent + 1) * period       # sample k exists at its slot; then it is sent
            time.sleep(max(0.0, due - time.monotonic()))
            msg = self.messages[self.sent]
            self.scheduled_s[int(msg["message"])] = due
            ws.send(json.dumps(msg))
            self.sent += 1
            sent_here += 1
        time.sleep(0.5)  # the stream is over: stay a moment, then close

    def __enter__(self) -> "FakeXelaServer":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> bool:
        self._server.shutdown()
        self._thread.join(timeout=5)
        return False


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (bound, then released)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
