"""The trainer learns, is deterministic, resumes, fine-tunes, and refuses mismatched checkpoints."""

import dataclasses

import numpy as np
import pytest
import torch

from perception.training import CheckpointError, Classifier, compute_features, load_config, train
from perception.probability import expected_calibration_error, fit_temperature, nll, softmax
from perception.recording import Recording, Signal
from tests.perception.conftest import RATE_HZ, synth_recordings


@pytest.fixture(scope="module")
def tiny():
    recs = synth_recordings()
    cfg = load_config("tiny")
    return recs, cfg, compute_features(recs, cfg.modalities, cfg.features)


def _acc(clf, recs, feats):
    p = clf.predict_proba_features(feats)
    return float(np.mean([clf.classes[k] == r.category for k, r in zip(p.argmax(1), recs)]))


def test_tiny_dataset_is_learned(tiny):
    recs, cfg, feats = tiny
    clf = train(recs, cfg, features=feats, progress=False)
    assert clf.classes == ["metal", "stone", "wood"]
    assert _acc(clf, recs, feats) >= 0.95
    h = clf.info["history"]
    assert h[-1]["train_loss"] < 0.5 * h[0]["train_loss"]


def test_same_seed_same_model_other_seed_other_model(tiny):
    recs, cfg, feats = tiny
    cfg = dataclasses.replace(cfg, epochs=3)
    a = train(recs, cfg, features=feats, progress=False)
    b = train(recs, cfg, features=feats, progress=False)
    c = train(recs, dataclasses.replace(cfg, seed=1), features=feats, progress=False)
    la, lb, lc = (m.logits_from_features(feats[:5]) for m in (a, b, c))
    np.testing.assert_array_equal(la, lb)
    assert np.abs(la - lc).max() > 1e-3


def test_resume_after_interruption_equals_uninterrupted_run(tiny, tmp_path):
    recs, cfg, feats = tiny
    cfg = dataclasses.replace(cfg, epochs=4, val_fraction=0.25, val_split="material", patience=None,
                              crop_frames=20, eval_crops=2)
    full = train(recs, cfg, features=feats, progress=False, checkpoint_path=tmp_path / "full.pt")
    # the same run stopped after 2 epochs, then resumed to 4
    train(recs, dataclasses.replace(cfg, epochs=2), features=feats, progress=False, checkpoint_path=tmp_path / "r.pt")
    resumed = train(recs, cfg, features=feats, progress=False, checkpoint_path=tmp_path / "r.pt", resume=True)
    assert [h["epoch"] for h in resumed.info["history"]] == [1, 2, 3, 4]
    np.testing.assert_allclose(resumed.logits_from_features(feats), full.logits_from_features(feats), atol=1e-6)
    # another setting than the interrupted run's is refused
    with pytest.raises(CheckpointError, match=r"differs in \['lr'\]"):
        train(recs, dataclasses.replace(cfg, lr=0.5), features=feats, progress=False,
              checkpoint_path=tmp_path / "r.pt", resume=True)


def test_slim_checkpoint_is_the_same_model_without_resume_state(tiny, tmp_path):
    recs, cfg, feats = tiny
    cfg = dataclasses.replace(cfg, epochs=2, val_fraction=0.25, val_split="material", patience=None)
    full = train(recs, cfg, features=feats, progress=False, checkpoint_path=tmp_path / "full.pt")
    slim = train(recs, cfg, features=feats, progress=False, checkpoint_path=tmp_path / "slim.pt",
                 keep_training_state=False)
    assert (tmp_path / "slim.pt").stat().st_size < (tmp_path / "full.pt").stat().st_size
    np.testing.assert_allclose(Classifier.load(tmp_path / "slim.pt").logits_from_features(feats),
                               full.logits_from_features(feats), atol=1e-6)
    assert slim.classes == full.classes
    with pytest.raises(CheckpointError, match="holds no training state"):
        train(recs, dataclasses.replace(cfg, epochs=3), features=feats, progress=False,
              checkpoint_path=tmp_path / "slim.pt", resume=True)


def test_checkpoint_round_trip_and_refusals(tiny, tmp_path):
    recs, cfg, feats = tiny
    clf = train(recs, dataclasses.replace(cfg, epochs=2), features=feats, progress=False)
    p = clf.save(tmp_path / "m.pt")
    back = Classifier.load(p)
    np.testing.assert_allclose(back.predict_proba(recs[:4]), clf.predict_proba(recs[:4]), atol=1e-6)
    assert back.rank(recs[0])[0][1] >= back.rank(recs[0])[1][1]
    with pytest.raises(CheckpointError, match=r"classes \['metal', 'stone', 'wood'\] differ"):
        Classifier.load(p, expect={"classes": ["glass", "wood"]})
    with pytest.raises(CheckpointError, match="feature settings differ.*numcep"):
        Classifier.load(p, expect={"features": dataclasses.replace(cfg.features, numcep=24)})
    ck = torch.load(p, weights_only=False)
    ck["format_version"] = 99
    torch.save(ck, tmp_path / "old.pt")
    with pytest.raises(CheckpointError, match="format version 99"):
        Classifier.load(tmp_path / "old.pt")
    (tmp_path / "junk.pt").write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        Classifier.load(tmp_path / "junk.pt")
    other_rate = Recording({"sound": Signal(np.zeros(8000), 16000.0, "Pa")}, surface="x")
    with pytest.raises(CheckpointError, match="16000.0 Hz.*trained at 8000.0 Hz"):
        back.predict_proba([other_rate])


@pytest.mark.slow
def test_fine_tuning_copies_pretrained_weights_and_learns_new_classes(tiny, tmp_path):
    recs, cfg, feats = tiny
    pre = train(recs, cfg, features=feats, progress=False, checkpoint_path=tmp_path / "pre.pt")
    # a small new set with 2 classes (the paper: pretrain on LMTHM, fine-tune on 86 DSHM swipes)
    small = [r for r in synth_recordings(n_per_material=3, categories=("wood", "stone"), seed=5)]
    ft0 = train(small, dataclasses.replace(cfg, epochs=1, lr=1e-12), init_from=tmp_path / "pre.pt", progress=False)
    w_pre = pre.model.tcnn["sound"].net[0].weight
    w_ft = ft0.model.tcnn["sound"].net[0].weight
    assert torch.allclose(w_pre, w_ft, atol=1e-6)
    assert ft0.model.classifier[-1].out_features == 2
    assert ft0.normaliser == pre.normaliser
    ft = train(small, dataclasses.replace(cfg, epochs=20), init_from=tmp_path / "pre.pt", progress=False)
    sf = compute_features(small, cfg.modalities, cfg.features)
    assert _acc(ft, small, sf) >= 0.9


def test_temperature_scaling_calibrates_overconfident_logits():
    rng = np.random.default_rng(0)
    n, k = 2000, 4
    true_logits = rng.normal(size=(n, k)) * 1.5
    p = softmax(true_logits)
    y = np.array([rng.choice(k, p=row) for row in p])
    over = 4.0 * true_logits  # a network 4x too confident
    t = fit_temperature(over, y)
    assert t == pytest.approx(4.0, rel=0.15)
    assert nll(over, y, t) < nll(over, y)
    assert expected_calibration_error(softmax(over, t), y) < 0.5 * expected_calibration_error(softmax(over), y)


def test_category_balance_gives_each_class_and_each_material_within_it_equal_weight():
    from perception.training import _sample_weights

    def rec(surface, cat):
        return Recording({"sound": Signal(np.zeros(4), RATE_HZ, "Pa")}, surface=surface, category=cat)
    # class 0: material a (3 takes) and b (1 take); class 1: material c (2 takes)
    recs = [rec("a", "x")] * 3 + [rec("b", "x"), rec("c", "y"), rec("c", "y")]
    w = _sample_weights(recs, [0, 0, 0, 0, 1, 1], "category")
    assert w[:4].sum() == pytest.approx(0.5) and w[4:].sum() == pytest.approx(0.5)
    assert w[:3].sum() == pytest.approx(w[3])  # material a as a whole weighs as much as b
