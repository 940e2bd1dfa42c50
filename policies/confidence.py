"""The "swipe again while unsure" rule, one copy for the job and its simulated calibration.

The main job (policies.pipeline: the XELA swipes, the force explorations) and the friction
map's calibration (app.simdata.friction_map, bulk swipes) sense a surface, classify the
recording, and sense once more while the mean class probability's top stays below the
confidence threshold, up to a number of recordings. Both call `sense_until_confident`, so the
map is fitted on the swipes the job would take.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["sense_until_confident"]


def sense_until_confident(classify: Callable[[int], np.ndarray], min_confidence: float, max_recordings: int,
                          on_unsure: Callable[[int, float], None] | None = None) -> list[np.ndarray]:
    """`classify(k)` senses recording k (k = 0, 1, ...) and returns its class probabilities; it is
    called once, then again while the top of the mean probability so far is below
    `min_confidence` [probability], at most `max_recordings` times. `on_unsure(n, top)` is told
    each time another recording follows n of them with mean top `top`. Returns every recording's
    probabilities, in order (their mean is the belief)."""
    probs_all: list[np.ndarray] = []
    for k in range(max_recordings):
        probs_all.append(np.asarray(classify(k), float))
        top = float(np.mean(probs_all, axis=0).max())
        if top >= min_confidence or k + 1 == max_recordings:
            break
        if on_unsure is not None:
            on_unsure(k + 1, top)
    return probs_all
