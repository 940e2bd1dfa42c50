"""A fake of the `sounddevice` module: the calls `robots.real.microphone` makes, a device list, and
an InputStream that calls its callback from its own thread in real time on a skewed clock.

The stream's "sound card" runs `clock_factor` fast (1 + 70e-6: 70 ppm) and starts `start_delay_s`
after `start()`; the samples are a 440 Hz tone at 0.1 FS with one click (a 1.0 FS sample) at
frame `click_frame`; `click_host_s` is the host time at which the card sampled it, the truth the
test compares the recording's time stamps with. Every loop is bounded by `max_blocks`.
"""

from __future__ import annotations

import threading
import time

import numpy as np


class FakePortAudioError(Exception):
    pass


class _Status:
    def __init__(self, overflow: bool):
        self.input_overflow = overflow

    def __bool__(self) -> bool:
        return self.input_overflow


DEVICES = [
    {"name": "HDA Intel PCH: ALC892 Analog (hw:0,0)", "max_input_channels": 2, "max_output_channels": 2,
     "default_samplerate": 44100.0},
    {"name": "HDA Intel PCH: HDMI 0 (hw:0,3)", "max_input_channels": 0, "max_output_channels": 8,
     "default_samplerate": 44100.0},
    {"name": "AT9902 USB Audio: USB Audio (hw:1,0)", "max_input_channels": 1, "max_output_channels": 0,
     "default_samplerate": 48000.0},
    {"name": "pulse", "max_input_channels": 32, "max_output_channels": 32, "default_samplerate": 44100.0},
]


class FakeSoundDevice:
    PortAudioError = FakePortAudioError

    def __init__(self, devices=None, clock_factor: float = 1 + 70e-6, start_delay_s: float = 0.02,
                 click_frame: int = 30_000, overflow_blocks=(), max_blocks: int = 2000,
                 rates=(44100.0, 48000.0)):
        self.devices = devices if devices is not None else DEVICES
        self.clock_factor, self.start_delay_s, self.click_frame = clock_factor, start_delay_s, click_frame
        self.overflow_blocks, self.max_blocks, self.rates = set(overflow_blocks), max_blocks, rates
        self.streams: list[FakeInputStream] = []

    def query_devices(self):
        return [dict(d) for d in self.devices]

    def check_input_settings(self, device=None, channels=None, dtype=None, samplerate=None):
        d = self.devices[device if device is not None else 0]
        if channels > d["max_input_channels"]:
            raise FakePortAudioError(f"Invalid number of channels [PaErrorCode -9998]")
        if samplerate not in self.rates:
            raise FakePortAudioError(f"Invalid sample rate [PaErrorCode -9997]")

    def InputStream(self, samplerate, blocksize, device, channels, dtype, latency, callback):
        s = FakeInputStream(self, samplerate, blocksize, channels, callback)
        self.streams.append(s)
        return s


class FakeInputStream:
    def __init__(self, sd: FakeSoundDevice, rate, blocksize, channels, callback):
        self.sd, self.rate, self.blocksize, self.channels, self.callback = sd, rate, blocksize, channels, callback
        self.click_host_s: float | None = None
        self.closed = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self):
        self._stop.clear()
        self.t0_host_s = time.monotonic() + self.sd.start_delay_s   # when the card takes frame 0
        true_rate = self.rate * self.sd.clock_factor
        self.click_host_s = self.t0_host_s + self.sd.click_frame / true_rate
        self._thread = threading.Thread(target=self._run, args=(true_rate,), daemon=True)
        self._thread.start()

    def _run(self, true_rate):
        n = 0
        for b in range(self.sd.max_blocks):
            # a block exists once its last frame is sampled
            due = self.t0_host_s + (n + self.blocksize) / true_rate
            while not self._stop.is_set() and time.monotonic() < due:
                time.sleep(min(0.002, max(0.0, due - time.monotonic())))
            if self._stop.is_set():
                return
            idx = np.arange(n, n + self.blocksize)
            x = 0.1 * np.sin(2 * np.pi * 440.0 * idx / true_rate)
            x[idx == self.sd.click_frame] = 1.0
            block = np.repeat(x[:, None], self.channels, axis=1).astype(np.float32)
            self.callback(block, self.blocksize, None, _Status(b in self.sd.overflow_blocks))
            n += self.blocksize

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def close(self):
        self.stop()
        self.closed = True
