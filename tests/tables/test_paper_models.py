"""Every baseline and ablation of seed 001 Sec. IV-B/D: shapes, and the training loop learns a tiny set."""

import dataclasses

import numpy as np
import pytest
import torch

from perception import models
from perception.features import FeatureConfig, extract
from perception.models.ablations import NO_DILATED_LAYERS
from perception.paper_tables import count_flops, count_params
from perception.training import TrainConfig, compute_features, train
from reasoning.errors import ConfigError

RAW = FeatureConfig(kind="raw", framing="rate", winlen_s=0.01, winstep_s=0.01, preemph=0.0)
MFCC = FeatureConfig(kind="mfcc", numcep=13, nfft=512, framing="rate")
FBANK = FeatureConfig(kind="fbank", nfilt=26, nfft=512, framing="rate")
NARROW = dict(channels=16, pool_channels=24, head_dim=16, embed_dim=16, hidden=16, dropout=0.0)
HEAD = dict(embed_dim=16, hidden=16, dropout=0.0)

#: name -> (features, params) at test widths
CASES = {
    "dalnet": (RAW, dict(HEAD, fc=32)),
    "spec": (RAW, dict(HEAD, width=4, image=32)),
    "melspec": (FBANK, dict(HEAD, width=4, image=32)),
    "1dcnn": (RAW, dict(HEAD, width=8)),
    "lstm1dcnn": (RAW, dict(HEAD, width=8, lstm=16)),
    "mtcnn_raw": (RAW, dict(NARROW, stem_channels=8)),
    "mtcnn_no_dilated": (MFCC, NARROW),
    "mtcnn_no_multihead": (MFCC, NARROW),
    "mtcnn_no_seqpool": (MFCC, NARROW),
}


def test_every_paper_model_is_registered():
    assert set(CASES) | {"mtcnn"} <= set(models.available())


@pytest.mark.parametrize("name", sorted(CASES))
def test_shapes_two_modalities_of_different_rates(name):
    """A batch of 1 s of 8 kHz sound and 100 Hz friction (80- and 1-sample raw frames) -> (batch, classes)."""
    feats, params = CASES[name]
    rng = np.random.default_rng(0)
    x = {"sound": extract(rng.standard_normal((3, 8000)), 8000.0, feats),
         "friction": extract(rng.standard_normal((3, 100)), 100.0, feats)}
    if feats.kind == "raw":
        assert x["sound"].shape[1] == x["friction"].shape[1] == 100  # 10 ms frames whatever the rate
    model = models.build(name, ["sound", "friction"], {m: v.shape[2] for m, v in x.items()}, 5, **params)
    out = model(x)
    assert out.shape == (3, 5)
    assert torch.isfinite(out).all()
    with pytest.raises(ConfigError):
        model({"sound": x["sound"]})  # a missing modality is refused with a named error


def test_raw_features_are_the_signal_cut_into_10ms_frames():
    sig = np.arange(250.0)
    f = extract(sig, 100.0, RAW)
    assert f.shape == (250, 1) and torch.equal(f[:, 0], torch.arange(250.0))
    g = extract(np.arange(8000.0), 8000.0, RAW)
    assert g.shape == (100, 80) and torch.equal(g.reshape(-1), torch.arange(8000.0))


def test_no_multihead_has_one_head_and_no_dilated_has_no_dilation():
    m = models.build("mtcnn_no_multihead", ["sound"], {"sound": 13}, 4, **NARROW)
    assert len(m.pool["sound"].heads) == 1 and m.pool["sound"].out.in_features == 16
    d = models.build("mtcnn_no_dilated", ["sound"], {"sound": 13}, 4, **NARROW)
    convs = [l for l in d.tcnn["sound"].net if isinstance(l, torch.nn.Conv1d)]
    assert [c.dilation[0] for c in convs] == [1] * 5 and [c.kernel_size[0] for c in convs] == [k for k, _ in NO_DILATED_LAYERS]
    # receptive field 5+2+2 = 9 frames: 9 frames pass, 8 are refused
    assert d({"sound": torch.randn(2, 9, 13)}).shape == (2, 4)
    with pytest.raises(ConfigError):
        d({"sound": torch.randn(2, 8, 13)})


def test_paper_width_parameter_counts_and_flops_grow_with_width():
    """At the paper's widths the sound MTCNN has 5.5 M-scale parameters; narrow widths far fewer."""
    x = {"sound": torch.randn(1, 100, 24)}
    paper = models.build("mtcnn", ["sound"], {"sound": 24}, 8)
    narrow = models.build("mtcnn", ["sound"], {"sound": 24}, 8, **NARROW)
    assert count_params(paper) > 4_000_000 > 100_000 > count_params(narrow)
    # first conv alone: 2 * 96 frames * 512 ch * 24 in * 5 taps
    assert count_flops(paper, x) > 2 * 96 * 512 * 24 * 5
    lstm = models.build("lstm1dcnn", ["sound"], {"sound": 80}, 8, **CASES["lstm1dcnn"][1])
    assert count_flops(lstm, {"sound": torch.randn(1, 100, 80)}) > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_training_loop_learns_a_tiny_set(name, tiny_recordings):
    """Three categories with distinct tones: near 100 % on the training recordings after a short run."""
    feats, params = CASES[name]
    # the ResNet-18 image models learn slower: at 20 epochs they reach 0.67-1.0 by seed (seeds 0-2,
    # measured), at 40 every seed reaches >= 0.94; the 1-D models are there at 20
    epochs = 40 if name in ("spec", "melspec") else 20
    cfg = TrainConfig(model=name, model_params=params, modalities=["sound"], features=feats, epochs=epochs, lr=3e-3,
                      batch_size=6, patience=None, val_fraction=0.0, val_split="random", crop_frames=20, seed=0)
    clf = train(tiny_recordings, cfg, val_idx=[], progress=False, calibrate=False)
    f = compute_features(tiny_recordings, ["sound"], feats)
    p = clf.predict_proba_features(f)
    y = np.array([clf.classes.index(r.category) for r in tiny_recordings])
    assert np.mean(p.argmax(1) == y) >= 0.9
