"""The shipped material classifier (perception/weights/mtcnn_sim_sfn.pt): loads with its checks,
refuses a mismatched request clearly, recognises materials it never saw, and gives calibrated
probabilities that sum to 1."""

from __future__ import annotations

import numpy as np
import pytest

from perception.features import FeatureConfig
from perception.shipped import (CATEGORIES, DEFAULT_CHECKPOINT, SHIPPED_MODALITIES, ShippedModelError,
                                load_default_classifier, shipped_features, shipped_metadata)
from perception.training import CheckpointError
from reasoning.errors import CurlbotError

#: Fresh materials for the tests: draw_unseen seed 2000 (training draws use seed 0, the bench's
#: evaluation 1000 and 9001), 2 materials per category, 2 bulk swipes each = 32 recordings.
TEST_DRAW_SEED = 2000
#: Measured 0.44 (14/32) with the shipped checkpoint; chance is 1/8 = 0.125. The bound, 9/32,
#: is more than twice chance (P <= 1 % for a chance classifier) and leaves room for a retrain.
MIN_UNSEEN_ACCURACY = 0.28


@pytest.fixture(scope="module")
def clf():
    return load_default_classifier()


@pytest.fixture(scope="module")
def unseen_recordings():
    from app.commands.generate import bulk_config
    from app.simdata.swipes import generate
    from robots.sim.surfaces import CATEGORIES as ROBOT_CATEGORIES, draw_unseen

    surfaces = [s for c in ROBOT_CATEGORIES for s in draw_unseen(c, 2, TEST_DRAW_SEED)]
    return generate(surfaces, 2, TEST_DRAW_SEED, config=bulk_config(), modalities=SHIPPED_MODALITIES,
                    progress=False)


@pytest.fixture(scope="module")
def unseen_probabilities(clf, unseen_recordings):
    return clf.predict_proba(unseen_recordings)


def test_shipped_checkpoint_is_small_and_documented(clf):
    assert DEFAULT_CHECKPOINT.exists()
    assert DEFAULT_CHECKPOINT.stat().st_size <= 20e6  # issue 9: at most 20 MB in git
    meta = shipped_metadata()
    assert meta["checkpoint"] == DEFAULT_CHECKPOINT.name
    assert any("curlbot train" in line and "--config shipped" in line for line in meta["made_by"])
    # The documented figures were measured on THIS checkpoint: a retrain shipped without rerunning
    # `curlbot bench shipped-model --write-json` fails here.
    measured = meta["measured"]["shipped"]
    assert measured["temperature"] == pytest.approx(clf.temperature, rel=1e-9)
    kept = ("epochs_run", "best_epoch", "n_fit", "n_val")
    assert {k: measured["checkpoint_info"][k] for k in kept} == {k: clf.info[k] for k in kept}
    # ...and hold together: a count of correct recordings out of n, the mean of the equal-sized
    # categories' scores (3 materials x the same takes each), chance 1/8.
    bulk = measured["unseen_bulk"]
    assert bulk["n"] % len(clf.classes) == 0 and set(bulk["per_category"]) == set(clf.classes)
    correct = bulk["accuracy"] * bulk["n"]
    assert correct == pytest.approx(round(correct), abs=1e-6)
    assert bulk["accuracy"] == pytest.approx(np.mean(list(bulk["per_category"].values())), abs=1e-12)
    assert bulk["chance"] == pytest.approx(1 / len(clf.classes))


def test_loads_with_the_eight_categories_and_the_xela_modalities(clf):
    from robots.sim.surfaces import CATEGORIES as ROBOT_CATEGORIES

    assert list(CATEGORIES) == sorted(ROBOT_CATEGORIES)
    assert clf.classes == sorted(ROBOT_CATEGORIES)
    assert clf.modalities == ["sound", "friction", "normal"]
    assert clf.config.features == shipped_features()
    assert clf.rates_hz == {"sound": 44100.0, "friction": 100.0, "normal": 100.0}
    assert clf.temperature > 0 and clf.temperature != 1.0  # fitted on validation materials


@pytest.mark.parametrize("request_, field", [
    ({"modalities": ["sound"]}, "modalities"),
    ({"modalities": ["sound", "accel", "friction", "normal"]}, "modalities"),
    ({"classes": ["wood", "metals"]}, "classes"),
    ({"features": FeatureConfig(framing="paper")}, "feature settings"),
    ({"rates_hz": {"sound": 48000.0, "friction": 100.0, "normal": 100.0}}, "48000"),
])
def test_refuses_a_mismatched_request_naming_the_field(request_, field):
    with pytest.raises(ShippedModelError) as exc:
        load_default_classifier(**request_)
    assert field in str(exc.value)
    assert isinstance(exc.value, CheckpointError) and isinstance(exc.value, CurlbotError)


def test_missing_or_foreign_checkpoint_says_how_to_rebuild(tmp_path):
    with pytest.raises(ShippedModelError, match="curlbot generate .* curlbot train"):
        load_default_classifier(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ShippedModelError, match="cannot read checkpoint"):
        load_default_classifier(bad)


@pytest.mark.slow
def test_recognises_unseen_materials_well_above_chance(clf, unseen_recordings, unseen_probabilities):
    P = unseen_probabilities
    y = np.array([clf.classes.index(r.category) for r in unseen_recordings])
    acc = float(np.mean(P.argmax(1) == y))
    assert len({r.material for r in unseen_recordings}) == 16
    assert not set(r.material for r in unseen_recordings) & set(clf.info["fit_materials"] + clf.info["val_materials"])
    assert acc >= MIN_UNSEEN_ACCURACY, f"accuracy {acc:.3f} on 16 unseen materials (chance 0.125)"


def test_probabilities_are_calibrated_distributions(clf, unseen_recordings, unseen_probabilities):
    from perception.probability import softmax
    from perception.training import compute_features

    P = unseen_probabilities
    assert P.shape == (32, 8)
    np.testing.assert_allclose(P.sum(1), 1.0, atol=1e-9)
    assert np.all(P >= 0)
    # the temperature softens (or sharpens) the raw softmax: calibrated != raw
    raw = softmax(clf.logits_from_features(compute_features(unseen_recordings[:4], clf.modalities,
                                                           clf.config.features)))
    assert not np.allclose(raw, P[:4])
    # a calibrated model is about as confident as it is right (measured: 0.56 vs 0.44 here)
    acc = float(np.mean(P.argmax(1) == [clf.classes.index(r.category) for r in unseen_recordings]))
    assert abs(float(P.max(1).mean()) - acc) < 0.25
    # ranking one recording gives all eight categories, best first
    ranked = clf.rank(unseen_recordings[0])
    assert [c for c, _ in ranked] and sorted(c for c, _ in ranked) == clf.classes
    assert ranked[0][1] >= ranked[-1][1]
