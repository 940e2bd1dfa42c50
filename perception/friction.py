"""The swipe's measured friction ratio: tangential over normal force while the pad slides.

What the tactile channels say about friction without a classifier (seed 001, Appendix A: the
XELA's friction (y) and normal (z) forces during the force-held swipe). It is the pad's friction
on the surface as far as the sensor's calibration holds, not the curling block's: friction
belongs to a pair (robots/sim/surfaces.py, `PadFrictionPrior`; docs/sensors.md).
"""

from __future__ import annotations

import numpy as np

from perception.recording import Recording, RecordingError

__all__ = ["friction_ratio"]


def friction_ratio(recording: Recording, min_fraction: float = 0.5, min_normal_n: float = 0.1) -> float:
    """Sum of friction over sum of normal force [-] on the samples where the pad is pressed.

    Pressed: normal force above `min_fraction` x the median of the samples above
    `min_normal_n` [N] (drops the touch-down and lift-off). Raises `RecordingError` naming the
    recording when it has no friction/normal channels or never touched.
    """
    for mod in ("friction", "normal"):
        if mod not in recording.signals:
            raise RecordingError(f"recording {recording.name}: no {mod!r} channel; the friction ratio needs "
                                 f"'friction' and 'normal' (has {sorted(recording.signals)})")
    fn = np.asarray(recording.signals["normal"].data, dtype=float)
    fr = np.asarray(recording.signals["friction"].data, dtype=float)
    n = min(len(fn), len(fr))
    fn, fr = fn[:n], fr[:n]
    touching = fn > min_normal_n
    if not np.any(touching):
        raise RecordingError(f"recording {recording.name}: the normal force never exceeds {min_normal_n} N; "
                             "expected a swipe in contact")
    pressed = fn > min_fraction * float(np.median(fn[touching]))
    return float(fr[pressed].sum() / fn[pressed].sum())
