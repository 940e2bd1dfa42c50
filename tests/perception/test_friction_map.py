"""The swipe friction map (perception/friction.py): the fit recovers a known forward model, its
cross-validated spread, and the JSON carries what it was fitted on."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from perception.friction import (DEFAULT_FRICTION_MAP, CalibrationSample, FrictionMap, FrictionMapError,
                                 fit_friction_map, log_friction_ratio)
from perception.recording import Recording, Signal
from reasoning.properties import CLASSES, default_table

TRUE_ALPHA = {c: 0.3 + 0.08 * i for i, c in enumerate(CLASSES)}


def _samples(n_per_class=25, sigma=0.2, seed=0, with_probs=True):
    rng = np.random.default_rng(seed)
    table = default_table()
    out = []
    for c in CLASSES:
        lo, hi = table.get(c).mu_range
        for i in range(n_per_class):
            mu = float(rng.uniform(lo, hi))
            pad = rng.normal(0.0, sigma)                   # the material's pad pairing
            lrs = tuple(float(TRUE_ALPHA[c] + math.log(mu) + pad + rng.normal(0, 0.05)) for _ in range(2))
            p = None
            if with_probs:
                p = np.full(len(CLASSES), 0.3 / (len(CLASSES) - 1))
                p[CLASSES.index(c)] = 0.7
            out.append(CalibrationSample(f"{c}_{i}", c, mu, lrs, None if p is None else tuple(p), float(np.mean(lrs))))
    return out


@pytest.mark.slow
def test_fit_recovers_the_forward_model_and_its_spread():
    model, report = fit_friction_map(_samples(), CLASSES, seed=1)
    for c in CLASSES:
        assert model.alpha[c] == pytest.approx(TRUE_ALPHA[c], abs=0.12)
        assert model.sigma[c] == pytest.approx(math.hypot(0.2, 0.05), rel=0.35)
    assert model.beta == pytest.approx(1.0, abs=0.25)
    assert model.pooled_beta == model.beta
    # calibrated on its own materials: the cross-validated fused interval covers ~90 %
    assert 0.8 <= report["cv_fused"]["coverage_90"] <= 0.98
    assert report["cv_fused"]["median_abs_rel_error"] < report["cv_class"]["median_abs_rel_error"]


def test_fit_needs_every_category():
    few = [s for s in _samples(3) if s.category != "metals"]
    with pytest.raises(FrictionMapError, match="metals"):
        fit_friction_map(few, CLASSES)


@pytest.mark.slow
def test_map_json_round_trip_and_signal_model_refusal(tmp_path):
    model, report = fit_friction_map(_samples(8), CLASSES, seed=2)
    fmap = FrictionMap(model, {"bias_m": 0.001}, {"signal_model": "2", "calibration_draw_seed": 7}, report)
    path = fmap.save(tmp_path / "map.json")
    back = FrictionMap.load(path, signal_model="2")
    assert back.model == model and back.probe == {"bias_m": 0.001}
    with pytest.raises(FrictionMapError, match="signal model 2, the simulator is 3"):
        FrictionMap.load(path, signal_model="3")
    with pytest.raises(FrictionMapError, match="train-friction"):
        FrictionMap.load(tmp_path / "missing.json")


def test_log_friction_ratio_is_the_swipes_mean_log_ratio():
    def rec(k):
        fn = np.concatenate([np.zeros(5), np.full(50, 2.0), np.zeros(5)])
        return Recording(signals={"friction": Signal(k * fn, 100.0, "N"), "normal": Signal(fn, 100.0, "N")},
                         surface="s")
    assert log_friction_ratio([rec(0.5), rec(0.8)]) == pytest.approx(0.5 * (math.log(0.5) + math.log(0.8)))


def test_the_shipped_map_is_small_and_says_what_it_was_fitted_on():
    d = json.loads(DEFAULT_FRICTION_MAP.read_text())
    assert DEFAULT_FRICTION_MAP.stat().st_size < 100_000
    prov = d["provenance"]
    assert prov["signal_model"] and prov["calibration_draw_seed"] == 700_001
    assert "train-friction" in prov["command"]
    # none of the physics bench's evaluation draws (seed 610000) is a calibration material
    assert not any("_610000_" in n for n in prov["calibration_materials"])
