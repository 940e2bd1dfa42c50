"""Unknown-material splits never leak a test material; metrics and plots are right."""

import dataclasses

import numpy as np
import pytest

import perception.training as training
from perception.evaluation import (LeakError, Split, assert_no_leak, classification_metrics, cross_validate,
                                   known_material_splits, leave_one_material_out, plot_confusion,
                                   unknown_material_folds)
from perception.training import load_config
from tests.perception.conftest import synth_recordings


def _recs():
    # 3 categories with 5, 5 and 4 materials (the paper's Glasses has 4 < 5 folds: training only)
    out = []
    for cat, n_mat in (("wood", 5), ("metal", 5), ("glass", 4)):
        for m in range(n_mat):
            out += [r for r in synth_recordings(n_per_material=2, categories=(cat,), materials_per_cat=1,
                                                seconds=0.1, seed=m)]
            for r in out[-2:]:
                r.extra["material"] = f"{cat}-m{m}"
    return out


def test_unknown_material_folds_partition_materials_without_leak():
    recs = _recs()
    folds = unknown_material_folds(recs, k=5, seed=3)
    assert len(folds) == 5
    tested = []
    for sp in folds:
        train_m = {recs[i].material for i in sp.train}
        test_m = {recs[i].material for i in sp.test}
        assert not train_m & test_m
        assert set(sp.train) | set(sp.test) == set(range(len(recs)))
        # each fold tests one material of every category that has >= 5 materials
        assert sorted(m.split("-")[0] for m in test_m) == ["metal", "wood"]
        tested += sorted(test_m)
    assert len(tested) == len(set(tested)) == 10
    assert not any(m.startswith("glass") for m in tested)  # 4 materials < 5 folds: training only


def test_lomo_and_known_splits():
    recs = _recs()
    lomo = leave_one_material_out(recs)
    assert len(lomo) == 14 and all(len(sp.test) == 2 for sp in lomo)
    (ks,) = known_material_splits(recs, 0.5, seed=0)
    assert {recs[i].material for i in ks.test} & {recs[i].material for i in ks.train}  # materials are shared


def test_cross_validation_keeps_test_materials_out_of_fit_val_and_normalisation(monkeypatch):
    recs = synth_recordings(n_per_material=3, materials_per_cat=3, seconds=0.4)
    for r in recs:
        r.extra["material"] = r.surface
    seen_in_norm: list[set] = []
    real = training.fit_normaliser

    def spy(feats, modalities):
        # identify recordings by their feature arrays' identity
        seen_in_norm.append({id(f) for f in feats})
        return real(feats, modalities)

    monkeypatch.setattr(training, "fit_normaliser", spy)
    cfg = dataclasses.replace(load_config("tiny"), epochs=2, val_fraction=0.34, val_split="material")
    feats = training.compute_features(recs, cfg.modalities, cfg.features)
    splits = unknown_material_folds(recs, k=3, seed=0)
    res = cross_validate(recs, cfg, splits, seeds=[0], features=feats, progress=False)
    assert len(seen_in_norm) == 3
    for sp, ids in zip(splits, seen_in_norm):
        test_ids = {id(feats[i]) for i in sp.test}
        assert not ids & test_ids
        assert len(ids) < len(sp.train)  # validation materials are excluded from the statistics too
    assert res["per_seed"][0]["n"] == len(recs)


def test_assert_no_leak_catches_a_leak():
    recs = synth_recordings(n_per_material=1, seconds=0.1)
    sp = Split("bad", (0, 1), (2,), (recs[2].material,))

    class Fake:
        info = {"fit_materials": [recs[2].material], "val_materials": []}

    with pytest.raises(LeakError, match="reached fit"):
        assert_no_leak(recs, sp, Fake())
    # a known-material split (no test materials named) has its test materials in training by design
    assert_no_leak(recs, Split("known", (0, 1), (2,), ()), Fake())


def test_metrics_and_confusion_png(tmp_path):
    m = classification_metrics([0, 0, 1, 1, 2], [0, 1, 1, 1, 0], ["a", "b", "c"])
    assert m["accuracy"] == pytest.approx(0.6)
    assert m["confusion"] == [[1, 1, 0], [0, 2, 0], [1, 0, 0]]
    assert m["recall"] == {"a": 0.5, "b": 1.0, "c": 0.0}
    assert m["balanced_accuracy"] == pytest.approx(0.5)
    p = plot_confusion(m["confusion"], m["classes"], tmp_path / "c.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
