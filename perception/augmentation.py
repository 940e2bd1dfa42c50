"""Training-time augmentation of normalised frame features: random crops, feature-channel
masking and mixup; and the evenly spaced crops of test-time averaging.

Every draw comes from the numpy generator handed in (the trainer's, or a per-rank stream under
torchrun), in a fixed order, so a seeded run, and a resumed one, draws the same augmentations.
Crops are cut in time: with `crop_s` each modality gets as many frames as it has in that many
seconds (`frames_per_s`), so a 44.1 kHz sound and a 100 Hz pressure channel are cropped to the
same span; with `crop_frames` every modality gets that many frames (the older setting, right
when all modalities share one frame rate).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import torch

__all__ = ["crop_lengths", "crop_starts", "random_crop", "eval_crops", "freq_mask_", "mixup"]


def crop_lengths(crop_frames: int | None, crop_s: float | None, frames_per_s: Mapping[str, float],
                 modalities: Sequence[str]) -> dict[str, int] | None:
    """Crop length per modality [frames]; None = whole recordings."""
    if crop_s is not None:
        return {m: max(1, int(round(crop_s * frames_per_s[m]))) for m in modalities}
    if crop_frames is not None:
        return {m: int(crop_frames) for m in modalities}
    return None


def _reference(x: Mapping[str, torch.Tensor], crop: Mapping[str, int]) -> tuple[str, float]:
    """The modality whose crop positions the others (the one with the fewest spare frames, in
    units of its crop), and its spare fraction."""
    best, spare = None, None
    for m, v in x.items():
        s = max(0, v.shape[0] - crop[m]) / crop[m]
        if spare is None or s < spare:
            best, spare = m, s
    return best, spare


def crop_starts(n: int, crop: int, k: int) -> list[int]:
    """`k` evenly spaced crop starts in a sequence of `n` frames (one centred crop for k = 1)."""
    if n <= crop:
        return [0]
    if k == 1:
        return [(n - crop) // 2]
    return [int(round(s)) for s in np.linspace(0, n - crop, k)]


def _same_span(x: Mapping[str, torch.Tensor], crop: Mapping[str, int], start_frac: float) -> dict[str, torch.Tensor]:
    # the same relative position in every modality: equal crops in time when the frame rates differ
    out = {}
    for m, v in x.items():
        spare = max(0, v.shape[0] - crop[m])
        s = int(round(start_frac * spare))
        out[m] = v[s:s + crop[m]]
    return out


def random_crop(x: Mapping[str, torch.Tensor], crop: Mapping[str, int], rng: np.random.Generator,
                uniform_frames: bool) -> dict[str, torch.Tensor]:
    """One random crop of a recording's features.

    `uniform_frames` (every modality the same crop length, the `crop_frames` setting): one start
    drawn in [0, n - crop] over the shortest modality, as the trainer always did. Otherwise the
    start is drawn as a fraction of the spare length and applied to every modality.
    """
    if uniform_frames:
        c = next(iter(crop.values()))
        n = min(v.shape[0] for v in x.values())
        s = int(rng.integers(0, max(1, n - c + 1)))
        return {m: v[s:s + c] for m, v in x.items()}
    return _same_span(x, crop, float(rng.random()))


def eval_crops(x: Mapping[str, torch.Tensor], crop: Mapping[str, int], k: int,
               uniform_frames: bool) -> list[dict[str, torch.Tensor]]:
    """The evenly spaced crops averaged at test time. k = 0: as many as cover the recording once,
    overlapping (ceil(n / crop) + 1 with n the frames of the most-constrained modality, at most 32)."""
    if uniform_frames:
        c = next(iter(crop.values()))
        n = min(v.shape[0] for v in x.values())
        k_ = k if k > 0 else min(32, int(np.ceil(n / c)) + 1)
        return [{m: v[s:s + c] for m, v in x.items()} for s in crop_starts(n, c, k_)]
    m, spare = _reference(x, crop)
    n = x[m].shape[0]
    k_ = k if k > 0 else min(32, int(np.ceil(n / crop[m])) + 1)
    if spare <= 0:
        return [_same_span(x, crop, 0.0)]
    fracs = [0.5] if k_ == 1 else list(np.linspace(0.0, 1.0, k_))
    return [_same_span(x, crop, f) for f in fracs]


def freq_mask_(xb: dict[str, torch.Tensor], modalities: Sequence[str], max_width: int,
               rng: np.random.Generator) -> None:
    """In place: zero up to `max_width` consecutive feature channels of each example, per modality."""
    for m in modalities:
        d = xb[m].shape[2]
        for j in range(xb[m].shape[0]):
            w = int(rng.integers(0, max_width + 1))
            if w:
                f0 = int(rng.integers(0, d - w + 1))
                xb[m][j, :, f0:f0 + w] = 0.0


def mixup(xb: dict[str, torch.Tensor], n: int, alpha: float, rng: np.random.Generator,
          device: torch.device) -> tuple[dict[str, torch.Tensor], float, torch.Tensor]:
    """Mixup of batch pairs: (mixed inputs, weight lam of the original order, partner order)."""
    lam = float(rng.beta(alpha, alpha))
    order = torch.as_tensor(rng.permutation(n), device=device)
    return {m: lam * v + (1 - lam) * v[order] for m, v in xb.items()}, lam, order
