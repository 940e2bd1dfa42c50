"""The signal ceiling (classical features + gradient boosting), recalibration and reliability bins."""

import numpy as np
import pytest

from perception.evaluation import recalibrate
from perception.models.signal_ceiling import SignalCeiling, feature_matrix, signal_features
from perception.probability import expected_calibration_error, reliability_bins, softmax
from perception.recording import Recording, Signal
from synthetic import FORCE_RATE_HZ, tone_recordings

CATS = ("wood", "metals", "polymers", "glasses")


def test_features_name_every_entry_and_read_only_the_signals():
    rec = tone_recordings(CATS[:1], takes=1)[0]
    v, names = signal_features(rec, ["sound", "friction"])
    assert len(v) == len(names) == len(set(names)) and np.all(np.isfinite(v))
    assert any(n.startswith("sound.mfcc") for n in names) and "friction.slope_per_s" in names
    # metadata (speed, force, names) changes nothing: only the signals count
    other = Recording(rec.signals, surface="elsewhere", category="metals", speed_mps=9.0, force_n=7.0)
    assert np.array_equal(signal_features(other, ["sound", "friction"])[0], v)


def test_tactile_front_end_keeps_the_spectrum_and_the_slope_of_a_100_hz_stream():
    t = np.arange(200) / FORCE_RATE_HZ
    ripple = Recording({"friction": Signal(0.5 + 0.05 * np.sin(2 * np.pi * 20 * t), FORCE_RATE_HZ, "N")}, "a")
    ramp = Recording({"friction": Signal(0.5 + 0.3 * t, FORCE_RATE_HZ, "N")}, "b")
    (vr, names), (vs, _) = signal_features(ripple, ["friction"]), signal_features(ramp, ["friction"])
    f = dict(zip(names, vr))
    bands = [f[f"friction.band{i}_logp"] for i in range(8)]
    edges = np.geomspace(0.5, 50.0, 9)
    assert edges[int(np.argmax(bands))] <= 20.0 < edges[int(np.argmax(bands)) + 1]  # the 20 Hz ripple's band
    assert dict(zip(names, vs))["friction.slope_per_s"] == pytest.approx(0.3, rel=1e-6)
    assert f["friction.median"] == pytest.approx(0.5, abs=0.01)


@pytest.mark.slow
def test_the_ceiling_names_never_seen_materials_of_a_separable_toy_set():
    train = tone_recordings(CATS, materials_per_cat=5, takes=2, seed=0)
    test = [r for r in tone_recordings(CATS, materials_per_cat=7, takes=1, seed=1) if r.surface[-1] in "56"]
    model = SignalCeiling(["sound", "friction"]).fit(train)
    assert model.classes == sorted(CATS)
    assert model.info["rounds"] >= 1 and model.temperature > 0 and len(model.info["val_materials"]) == 4
    P = model.predict_proba(test)
    y = np.array([model.classes.index(r.category) for r in test])
    assert np.allclose(P.sum(1), 1.0) and np.mean(P.argmax(1) == y) >= 0.9
    # precomputed features give the same answer as recordings
    assert np.allclose(model.predict_proba(features=feature_matrix(test, ["sound", "friction"])), P)


def test_recalibration_cools_an_overconfident_model_and_keeps_its_accuracy():
    rng = np.random.default_rng(0)
    n, k = 4000, 8
    y = rng.integers(0, k, n)
    # informative but noisy logits, then blown up 6x: right 50-60 % of the time, sure of it always
    base = rng.normal(0, 1, (n, k))
    base[np.arange(n), y] += 1.2
    logits = 6.0 * base
    held, ev = slice(0, 2000), slice(2000, None)
    r = recalibrate(logits[held], y[held], logits[ev], y[ev], temperature=1.0)
    assert r["temperature_after"] > 3.0
    assert r["ece_after"] < 0.03 and r["ece_before"] > 0.2 and r["nll_after"] < r["nll_before"]
    assert r["ece_before"] == pytest.approx(expected_calibration_error(softmax(logits[ev]), y[ev]))
    assert np.array_equal(softmax(logits[ev], r["temperature_after"]).argmax(1), logits[ev].argmax(1))


def test_reliability_bins_partition_the_recordings_and_give_the_ece():
    rng = np.random.default_rng(1)
    P = softmax(rng.normal(0, 2, (200, 5)))
    y = rng.integers(0, 5, 200)
    bins = reliability_bins(P, y, 15)
    assert sum(b["n"] for b in bins) == 200 and sum(b["share"] for b in bins) == pytest.approx(1.0)
    assert all(b["lo"] < b["confidence"] <= b["hi"] for b in bins)
    ece = sum(b["share"] * abs(b["accuracy"] - b["confidence"]) for b in bins)
    assert expected_calibration_error(P, y, 15) == pytest.approx(ece)
