"""The fused friction belief (reasoning/fusion.py): calibrated on its own model's materials,
sharper than either part, honest out of the catalog."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reasoning.belief import MU_GRID
from reasoning.decision import mixture_belief
from reasoning.errors import ConfigError
from reasoning.fusion import SwipeFrictionModel, out_of_catalog_score, perceived_friction
from reasoning.properties import CLASSES, default_table

ALPHA = {"wood": 0.47, "biodegradable": 0.26, "polymers": 0.47, "ceramics": 0.69, "glasses": 0.92,
         "stones": 0.41, "metals": 0.79, "composites": 0.34}


def _model(**kw) -> SwipeFrictionModel:
    base = dict(categories=CLASSES, alpha=ALPHA, beta=1.0, sigma={c: 0.2 for c in CLASSES},
                pooled_alpha=float(np.mean(list(ALPHA.values()))), pooled_beta=1.0, pooled_sigma=0.3)
    base.update(kw)
    return SwipeFrictionModel(**base)


def _draw(rng, model, table, n):
    """Materials from the model's own prior: class uniform, mu ~ the table's N(m_c, s_c), r from
    the forward model."""
    out = []
    for _ in range(n):
        c = CLASSES[rng.integers(len(CLASSES))]
        p = table.get(c)
        mu = float(np.clip(rng.normal(p.mu_mean, p.mu_spread), 0.05, 1.4))
        lr = model.alpha[c] + model.beta * math.log(mu) + rng.normal(0.0, model.sigma[c])
        out.append((c, mu, lr))
    return out


def test_fused_interval_covers_ninety_percent_of_materials_from_its_own_prior():
    table, model = default_table(), _model()
    rng = np.random.default_rng(3)
    hits = []
    for c, mu, lr in _draw(rng, model, table, 600):
        pf = perceived_friction("fused", {c: 1.0}, lr, model, table)
        lo, hi = pf.interval(0.9)
        hits.append(lo <= mu <= hi)
    assert 0.86 <= np.mean(hits) <= 0.94


@pytest.mark.slow
def test_fused_is_sharper_than_the_class_table_and_than_the_measurement_alone():
    table, model = default_table(), _model()
    rng = np.random.default_rng(4)
    err = {s: [] for s in ("class", "measured", "fused")}
    for c, mu, lr in _draw(rng, model, table, 300):
        for s in err:
            pf = perceived_friction(s, {c: 1.0}, lr, model, table)
            err[s].append(abs(pf.belief.median / mu - 1))
    med = {s: float(np.median(v)) for s, v in err.items()}
    assert med["fused"] < med["class"] and med["fused"] < med["measured"]


def test_class_source_is_the_seed_table_mixture():
    table = default_table()
    probs = {"wood": 0.6, "stones": 0.4}
    pf = perceived_friction("class", probs, None, None, table)
    assert pf.belief.mean == pytest.approx(mixture_belief(probs, table).mean)
    assert pf.used == "class table" and not pf.out_of_catalog


def test_the_measurement_moves_the_class_weights():
    """A wood-or-glass mixture (half the mass below mu 0.28) and a swipe that glass's pad pairing
    explains at mu 0.17 but wood's only at its range's far edge: the glass side gains."""
    table, model = default_table(), _model()
    lr = ALPHA["glasses"] + math.log(0.17)
    prior = perceived_friction("class", {"wood": 0.5, "glasses": 0.5}, None, None, table).belief
    pf = perceived_friction("fused", {"wood": 0.5, "glasses": 0.5}, lr, model, table)
    assert prior.weights[prior.mu < 0.28].sum() == pytest.approx(0.49, abs=0.02)
    assert pf.belief.weights[pf.belief.mu < 0.28].sum() > 0.7


def test_a_friction_no_category_explains_is_flagged_and_planned_on_the_measurement_alone():
    table = default_table()
    model = _model()
    in_scores = [out_of_catalog_score(model, {c: 1.0}, lr, table)
                 for c, _, lr in _draw(np.random.default_rng(5), model, table, 200)]
    model = model.with_(ooc_threshold=float(np.quantile(in_scores, 0.95)))
    mu_ooc = 0.08                                    # PTFE-like: below every class's range
    lr = model.pooled_alpha + math.log(mu_ooc)
    pf = perceived_friction("fused", {"glasses": 1.0}, lr, model, table)
    assert pf.out_of_catalog and pf.used == "measured (out of catalog)"
    lo, hi = pf.interval(0.9)
    assert lo <= mu_ooc <= hi
    inside = perceived_friction("measured", {"glasses": 1.0}, ALPHA["glasses"] + math.log(0.2), model, table)
    assert not inside.out_of_catalog
    assert math.log(hi / lo) > math.log(np.divide(*inside.interval(0.9)[::-1]))   # wider than in-catalog


def test_a_probe_slide_narrows_the_belief_onto_its_reading():
    table, model = default_table(), _model()
    pf = perceived_friction("fused", {"wood": 1.0}, ALPHA["wood"] + math.log(0.45), model, table)
    v, mu = 0.8, 0.45
    d = v ** 2 / (2 * mu * 9.81)
    after = pf.with_probe(v, d, 0.0015)
    assert after.belief.std < 0.3 * pf.belief.std
    assert after.belief.median == pytest.approx(mu, rel=0.03)
    assert after.used == "fused + probe" and len(after.probes) == 1


def test_model_round_trip_and_refusals():
    model = _model(ooc_threshold=3.5, inflation=1.2)
    assert SwipeFrictionModel.from_dict(model.to_dict()) == model
    with pytest.raises(ConfigError, match="sigma"):
        _model(sigma={c: (0.0 if c == "wood" else 0.2) for c in CLASSES})
    with pytest.raises(ConfigError, match="friction source"):
        perceived_friction("oracle", {"wood": 1.0}, 0.0, model)
    with pytest.raises(ConfigError, match="needs the swipe"):
        perceived_friction("fused", {"wood": 1.0}, None, None)
    with pytest.raises(ConfigError, match="knows"):
        perceived_friction("fused", {"plasma": 1.0}, 0.0, model)
    assert MU_GRID[0] > 0
