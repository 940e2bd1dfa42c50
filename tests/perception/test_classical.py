"""The classical baselines: registry models on the one trainer, equal to the textbook classifiers."""

import dataclasses

import numpy as np
import pytest

from perception.evaluation import cross_validate, leave_one_material_out
from perception.models.classical import fit_classical, recording_statistics
from perception.training import Classifier, compute_features, load_config, train
from tests.perception.conftest import synth_recordings


@pytest.fixture(scope="module")
def data():
    recs = synth_recordings(n_per_material=4)
    cfg = load_config("tiny")
    return recs, cfg, compute_features(recs, cfg.modalities, cfg.features)


@pytest.mark.slow
def test_centroid_and_1nn_equal_numpy_references_on_random_vectors():
    rng = np.random.default_rng(3)
    X, y = rng.normal(size=(60, 5)) * [1, 10, 0.1, 3, 1], rng.integers(0, 4, 60)
    Xt = rng.normal(size=(40, 5)) * [1, 10, 0.1, 3, 1]
    mu, sd = X.mean(0), X.std(0) + 1e-12
    Z, Zt = (X - mu) / sd, (Xt - mu) / sd
    cents = np.stack([Z[y == c].mean(0) for c in range(4)])
    ref_c = np.argmin(((Zt[:, None] - cents[None]) ** 2).sum(-1), 1)
    ref_n = y[np.argmin(((Zt[:, None] - Z[None]) ** 2).sum(-1), 1)]
    np.testing.assert_array_equal(fit_classical("centroid", X, list(y)).predict(Xt).astype(int), ref_c)
    np.testing.assert_array_equal(fit_classical("knn", X, list(y)).predict(Xt).astype(int), ref_n)
    # logistic regression separates linearly separable classes
    Xs = np.concatenate([rng.normal(-3, 1, (30, 2)), rng.normal(3, 1, (30, 2))])
    ys = [0] * 30 + [1] * 30
    assert fit_classical("logreg", Xs, ys).accuracy(Xs, ys) == 1.0


def test_statistics_are_mean_then_std_and_ignore_padding():
    import torch
    x = torch.tensor([[[1.0], [3.0], [0.0]], [[2.0], [2.0], [2.0]]])
    s = recording_statistics({"m": x}, ["m"], {"m": torch.tensor([2, 3])})
    np.testing.assert_allclose(s.numpy(), [[2.0, 1.0], [2.0, 0.0]])


@pytest.mark.parametrize("name", ["mfcc-stats-centroid", "mfcc-stats-knn", "mfcc-stats-logreg"])
def test_baselines_train_save_load_and_cross_validate_on_the_trainer(data, tmp_path, name):
    recs, cfg, feats = data
    cfg = dataclasses.replace(cfg, model=name, crop_frames=10, eval_crops=3)  # crops do not apply to them
    clf = train(recs, cfg, features=feats, progress=False, checkpoint_path=tmp_path / "b.pt")
    assert clf.info["closed_form"] and clf.info["epochs_run"] == 0 and clf.config.crop_frames is None
    p = clf.predict_proba_features(feats)
    assert np.mean([clf.classes[k] == r.category for k, r in zip(p.argmax(1), recs)]) >= 0.95
    again = Classifier.load(tmp_path / "b.pt")
    np.testing.assert_allclose(again.predict_proba_features(feats), p, atol=1e-6)
    res = cross_validate(recs, cfg, leave_one_material_out(recs), features=feats, progress=False, refit=True)
    assert res["accuracy_mean"] >= 0.9  # each category's other material is a few Hz away


def test_centroid_on_the_trainer_equals_the_plain_array_centroid(data):
    """What the benches called 'MFCC statistics + nearest centroid' is the registry model."""
    recs, cfg, feats = data
    splits = leave_one_material_out(recs)
    res = cross_validate(recs, dataclasses.replace(cfg, model="mfcc-stats-centroid"), splits, features=feats,
                         progress=False)
    X = np.stack([np.concatenate([f["sound"].mean(0), f["sound"].std(0)]) for f in feats]).astype(np.float64)
    cats = np.array([r.category for r in recs])
    correct = sum(int(np.sum(fit_classical("centroid", X[list(sp.train)], list(cats[list(sp.train)]))
                             .predict(X[list(sp.test)]) == cats[list(sp.test)])) for sp in splits)
    assert res["accuracy_mean"] == pytest.approx(correct / len(recs))
