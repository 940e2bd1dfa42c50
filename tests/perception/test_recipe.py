"""The recipe's parts: early stopping ends a run under a generous ceiling, the plateau schedule
lowers the rate, a refit replays it, crops cut the same time span from every modality."""

import dataclasses

import numpy as np
import pytest
import torch

from perception import augmentation
from perception.features import FeatureConfig
from perception.training import compute_features, load_config, train
from tests.perception.conftest import synth_recordings


@pytest.fixture(scope="module")
def small():
    recs = synth_recordings(n_per_material=4, seconds=0.5)
    cfg = dataclasses.replace(load_config("tiny"), val_fraction=0.5, val_split="material")
    return recs, cfg, compute_features(recs, cfg.modalities, cfg.features)


def test_early_stopping_ends_the_run_long_before_a_generous_ceiling(small):
    recs, cfg, feats = small
    clf = train(recs, dataclasses.replace(cfg, epochs=500, patience=3, lr=5e-2), features=feats, progress=False)
    assert clf.info["stopped_early"] and clf.info["epochs_run"] < 500
    assert clf.info["epochs_run"] == clf.info["best_epoch"] + 3  # three epochs without a better validation loss


def test_plateau_schedule_lowers_the_rate_and_a_refit_replays_it(small):
    recs, cfg, feats = small
    c = dataclasses.replace(cfg, epochs=40, patience=12, lr=5e-2, lr_schedule="plateau", lr_factor=0.5, lr_patience=1)
    clf = train(recs, c, features=feats, progress=False)
    lrs = [h["lr"] for h in clf.info["history"]]
    assert lrs[0] == pytest.approx(5e-2) and min(lrs) < 5e-2 and all(b <= a for a, b in zip(lrs, lrs[1:]))
    refit = train(recs, dataclasses.replace(c, epochs=len(lrs), patience=None), val_idx=[], features=feats,
                  progress=False, lr_by_epoch=lrs)
    assert [h["lr"] for h in refit.info["history"]] == lrs


def test_resume_continues_the_learning_rate_schedule(small, tmp_path):
    recs, cfg, feats = small
    c = dataclasses.replace(cfg, epochs=6, patience=None, lr=5e-2, lr_schedule="plateau", lr_patience=0)
    full = train(recs, c, features=feats, progress=False)
    train(recs, dataclasses.replace(c, epochs=3), features=feats, progress=False, checkpoint_path=tmp_path / "r.pt")
    resumed = train(recs, c, features=feats, progress=False, checkpoint_path=tmp_path / "r.pt", resume=True)
    assert [h["lr"] for h in resumed.info["history"]] == [h["lr"] for h in full.info["history"]]
    np.testing.assert_allclose(resumed.logits_from_features(feats), full.logits_from_features(feats), atol=1e-6)


def test_crops_in_seconds_cut_the_same_span_from_a_fast_and_a_slow_modality():
    fc = FeatureConfig(framing="auto")
    assert fc.framing_for(44100.0) == "paper" and fc.framing_for(100.0) == "rate"
    fps = {"sound": fc.frames_per_s(44100.0), "pressure": fc.frames_per_s(100.0)}
    assert fps["sound"] == pytest.approx(44100 / 160) and fps["pressure"] == pytest.approx(100.0)
    crop = augmentation.crop_lengths(None, 0.5, fps, ["sound", "pressure"])
    assert crop == {"sound": 138, "pressure": 50}
    # frame index = time: a ramp of seconds per modality
    x = {m: (torch.arange(int(3 * f)) / f)[:, None].float() for m, f in fps.items()}
    rng = np.random.default_rng(0)
    for _ in range(20):
        c = augmentation.random_crop(x, crop, rng, uniform_frames=False)
        assert c["sound"].shape[0] == 138 and c["pressure"].shape[0] == 50
        assert abs(float(c["sound"][0]) - float(c["pressure"][0])) < 0.02  # same start time [s]
    crops = augmentation.eval_crops(x, crop, 0, uniform_frames=False)
    assert len(crops) == 7  # 3 s covered once by 0.5 s crops: ceil(150 / 50) + 1, overlapping
    assert float(crops[0]["pressure"][0]) == 0.0 and float(crops[-1]["pressure"][-1]) == pytest.approx(2.99)
