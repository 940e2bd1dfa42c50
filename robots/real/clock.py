"""One time base for the real cell: arm, tactile and audio samples on the host's monotonic clock.

Issue 16, item 2 ("one clock"): each stream runs on its own clock (the sound card's crystal, the
XELA server's sample counter, the UR controller's `getTimestamp`), and those clocks are offset
from the host and run a little fast or slow (tens of ppm for crystals). Without correction a
44.1 kHz stream that is 50 ppm fast drifts 3 ms in a minute, which is already most of the
alignment budget.

How the streams are aligned (tolerance `ALIGNMENT_TOLERANCE_S` = 5 ms):

1. Each driver stamps every block it receives with `time.monotonic()` at arrival, together with
   the block's *device coordinate*: the index of its last sample (audio, XELA message counter) or
   the device's own time stamp (RTDE `getTimestamp`). A block cannot arrive before its last
   sample exists, so arrival = true time of that sample + a delivery delay >= 0.
2. `fit_clock` estimates host_time = offset_s + scale * coordinate by the lower envelope of
   (coordinate, arrival) (Moon, Skelly & Towsley, "Estimation and removal of clock skew from
   network delay measurements", INFOCOM 1999: the line below all points that minimises the sum
   of the delays above it). Unlike a least-squares fit, it is not biased by the mean delivery
   delay or by the delay's long tail (a scheduler hiccup delays a block, never advances it); the
   skew comes out as `scale` against its nominal value.
3. What no host-side measurement can see is the *smallest* delivery delay (ADC and transport
   latency that every block shares). It is a per-device constant, `transport_latency_s`, taken
   from the device's documentation or measured once (tap the tool on the surface: the click in
   the audio and the step in the normal force must coincide); default 0.

`Stamped` is what the drivers return: samples with host times [s]. `resample` puts several of
them on one grid for the recording.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from reasoning.errors import ConfigError

__all__ = [
    "ALIGNMENT_TOLERANCE_S",
    "ClockFit",
    "Stamped",
    "StreamClock",
    "common_window",
    "fit_clock",
    "resample",
]

ALIGNMENT_TOLERANCE_S = 0.005
"""The stated alignment between the arm, tactile and audio streams [s] (issue 16: 5 ms)."""


@dataclass(frozen=True)
class ClockFit:
    """host_time_s = offset_s + scale * coordinate, for one stream.

    offset_s: host monotonic time of device coordinate 0 [s]; scale: host seconds per device unit
    (1 / rate for sample indices, ~1 for a device clock in seconds); nominal_scale: what it would
    be with a perfect device clock; delay_median_s / delay_max_s: the blocks' delivery delays above
    the fitted envelope [s] (jitter: large values mean a loaded host or network); n_blocks: how
    many (coordinate, arrival) pairs went into the fit.
    """

    offset_s: float
    scale: float
    nominal_scale: float
    delay_median_s: float
    delay_max_s: float
    n_blocks: int
    transport_latency_s: float = 0.0

    @property
    def skew_ppm(self) -> float:
        """How much faster (+) or slower (-) the host sees the device run than nominal [ppm]."""
        return (self.nominal_scale / self.scale - 1.0) * 1e6

    def host_time(self, coordinate) -> np.ndarray:
        """Host monotonic time [s] of the given device coordinate(s)."""
        return self.offset_s + self.scale * np.asarray(coordinate, dtype=float)


def _lower_hull(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of the lower convex hull of points sorted by x (Andrew's monotone chain)."""
    hx: list[float] = []
    hy: list[float] = []
    for xi, yi in zip(x.tolist(), y.tolist()):
        while len(hx) >= 2 and ((hx[-1] - hx[-2]) * (yi - hy[-2]) - (hy[-1] - hy[-2]) * (xi - hx[-2])) <= 0:
            hx.pop()
            hy.pop()
        hx.append(xi)
        hy.append(yi)
    return np.array(hx), np.array(hy)


def fit_clock(coordinate, arrival_s, nominal_scale: float, transport_latency_s: float = 0.0,
              max_skew_ppm: float = 2000.0) -> ClockFit:
    """Fit a stream's clock against the host's from (device coordinate, host arrival time) pairs.

    coordinate: per block, the device coordinate of its LAST sample (sample index, message
    counter or device time stamp); arrival_s: host `time.monotonic()` when the block arrived [s];
    nominal_scale: host seconds per device unit if the device clock were exact (1 / rate_hz);
    transport_latency_s: the delay every block shares, subtracted from the envelope [s].
    max_skew_ppm: a fitted skew beyond this means the pairs are wrong (a reset counter, a
    mislabelled rate), and raises `ConfigError` naming it.
    """
    x = np.asarray(coordinate, dtype=float).reshape(-1)
    y = np.asarray(arrival_s, dtype=float).reshape(-1)
    if x.size != y.size or x.size == 0:
        raise ConfigError(f"fit_clock needs as many coordinates as arrival times, at least one; got "
                          f"{x.size} and {y.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ConfigError("fit_clock: coordinates and arrival times must be finite")
    if not nominal_scale > 0:
        raise ConfigError(f"fit_clock: nominal_scale {nominal_scale!r} must be positive (1 / rate_hz)")
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    if x.size == 1 or x[-1] - x[0] <= 0:
        scale = float(nominal_scale)
        offset = float(np.min(y - scale * x))
    else:
        ux, first = np.unique(x, return_index=True)   # one point per coordinate: its earliest arrival
        hx, hy = _lower_hull(ux, np.minimum.reduceat(y, first))
        # The optimum of "minimise the summed delay with every delay >= 0" is the hull edge that
        # spans the mean coordinate (the objective is the line's height there).
        xm = float(np.mean(x))
        k = int(np.clip(np.searchsorted(hx, xm) - 1, 0, len(hx) - 2)) if len(hx) > 1 else 0
        if len(hx) == 1:
            scale, offset = float(nominal_scale), float(hy[0] - nominal_scale * hx[0])
        else:
            scale = float((hy[k + 1] - hy[k]) / (hx[k + 1] - hx[k]))
            offset = float(hy[k] - scale * hx[k])
    skew = (nominal_scale / scale - 1.0) * 1e6 if scale > 0 else float("inf")
    if abs(skew) > max_skew_ppm:
        raise ConfigError(f"fit_clock: the stream's clock runs {skew:+.0f} ppm against the host's "
                          f"(limit {max_skew_ppm:g} ppm): check its nominal rate "
                          f"({1.0 / nominal_scale:g} units/s) and that its counter did not reset")
    delay = y - (offset + scale * x)
    return ClockFit(offset_s=offset - float(transport_latency_s), scale=scale,
                    nominal_scale=float(nominal_scale), delay_median_s=float(np.median(delay)),
                    delay_max_s=float(np.max(delay)), n_blocks=int(x.size),
                    transport_latency_s=float(transport_latency_s))


class StreamClock:
    """Collects (device coordinate, host arrival) pairs as blocks arrive; `fit()` when done.

    Thread-safe enough for one producer (a driver's receive thread or audio callback) appending
    and one consumer fitting after the producer stopped. `clock` is the host clock (default
    `time.monotonic`), injectable for tests.
    """

    def __init__(self, nominal_scale: float, transport_latency_s: float = 0.0, clock=time.monotonic):
        self.nominal_scale = float(nominal_scale)
        self.transport_latency_s = float(transport_latency_s)
        self.clock = clock
        self.coordinates: list[float] = []
        self.arrivals_s: list[float] = []

    def mark(self, coordinate: float, arrival_s: float | None = None) -> float:
        """Record that the block ending at `coordinate` arrived now (or at `arrival_s`)."""
        t = self.clock() if arrival_s is None else float(arrival_s)
        self.coordinates.append(float(coordinate))
        self.arrivals_s.append(t)
        return t

    def __len__(self) -> int:
        return len(self.coordinates)

    def fit(self) -> ClockFit:
        return fit_clock(self.coordinates, self.arrivals_s, self.nominal_scale, self.transport_latency_s)


@dataclass
class Stamped:
    """One stream's samples on the host's time base.

    name: "audio", "normal", "friction", "arm_wrench", ...; t_host_s (N,) host monotonic time of
    each sample [s]; data (N, ...) the samples; unit: of `data` ("Pa", "N", "counts", "-");
    rate_hz: nominal sample rate [Hz]; fit: the clock fit that produced `t_host_s` (None when the
    stamps are arrival times used as they are); extra: driver-specific diagnostics.
    """

    name: str
    t_host_s: np.ndarray
    data: np.ndarray
    unit: str
    rate_hz: float
    fit: ClockFit | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        self.t_host_s = np.asarray(self.t_host_s, dtype=float).reshape(-1)
        self.data = np.asarray(self.data)
        if self.data.shape[:1] != self.t_host_s.shape:
            raise ConfigError(f"stream {self.name!r}: {self.t_host_s.size} time stamps for "
                              f"{self.data.shape[0] if self.data.ndim else 0} samples")

    def __len__(self) -> int:
        return int(self.t_host_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.t_host_s[-1] - self.t_host_s[0]) if len(self) > 1 else 0.0


def common_window(*streams: Stamped) -> tuple[float, float]:
    """The host-time interval [s] that every stream covers; ConfigError when they do not overlap."""
    if not streams or any(len(s) == 0 for s in streams):
        raise ConfigError("common_window needs at least one stream, none of them empty")
    t0 = max(float(s.t_host_s[0]) for s in streams)
    t1 = min(float(s.t_host_s[-1]) for s in streams)
    if t1 <= t0:
        spans = ", ".join(f"{s.name} [{s.t_host_s[0]:.3f}, {s.t_host_s[-1]:.3f}] s" for s in streams)
        raise ConfigError(f"the streams do not overlap in time: {spans}")
    return t0, t1


def resample(stream: Stamped, t_grid_s) -> np.ndarray:
    """`stream.data` linearly interpolated at host times `t_grid_s` [s] (per column)."""
    t = np.asarray(t_grid_s, dtype=float)
    d = stream.data.reshape(len(stream), -1).astype(float)
    out = np.stack([np.interp(t, stream.t_host_s, d[:, j]) for j in range(d.shape[1])], axis=-1)
    return out.reshape(t.shape + stream.data.shape[1:])
