"""`curlbot bench curling`: the headline surfaces are drawn across each class's friction range,
not at its mean; the class-mean reference rows stay, labelled as such.

The CI setting (1 drawn surface per class, one class-mean surface, 1 trial, block mode) takes
~25 s.
"""

import argparse
import json

import numpy as np
import pytest

from app.benches import curling as bench
from app.cli import main
from reasoning.properties import default_table
from robots.sim.surfaces import CATEGORIES, CATEGORY_PRIORS, catalog


def test_drawn_surfaces_cover_every_stratum_of_each_class_range_and_are_never_catalog():
    for c in CATEGORIES:
        picked = bench.spread_draws(c, 8, 30_000)
        r = CATEGORY_PRIORS[c].mu_kinetic
        width = (r.hi - r.lo) / 8
        strata = sorted(int((s.mu_kinetic - r.lo) // width) for s in picked)
        assert strata == list(range(8)), (c, [s.mu_kinetic for s in picked])
        assert len({s.name for s in picked}) == 8 and not {s.name for s in picked} & set(catalog())


def test_default_setting_draws_at_least_60_surfaces():
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    args = parser.parse_args([])
    assert args.drawn_per_category * len(CATEGORIES) >= 60 and args.drawn_shots >= 1


def test_bins_of_the_distance_from_the_class_mean():
    assert bench._bin_of(0.0) == 0 and bench._bin_of(0.03) == 1 and bench._bin_of(0.15) == len(bench.DMU_BINS) - 2
    assert bench._bin_of(1.2, bench.Z_BINS) == 2


@pytest.mark.slow
def test_tiny_setting_json_shape(capsys):
    assert main(["bench", "curling", "--surfaces", "pvc_board", "--trials", "1", "--mode", "block",
                 "--drawn-per-category", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    table = default_table()
    ref = out["surfaces"]["pvc_board"]
    assert ref["label"].startswith("class-mean reference") and abs(ref["mu_minus_class_mean"]) < 1e-9
    drawn = out["drawn"]
    assert drawn["surfaces"] == len(CATEGORIES) and drawn["mode"] == "block"
    assert sum(drawn["surfaces_per_abs_mu_minus_class_mean"].values()) == len(CATEGORIES)
    shots = drawn["shots"]
    assert len(shots) == len(CATEGORIES) * 3 * 2          # slide, raise, takeout x analytic, refined
    for s in shots:
        assert np.isclose(s["mu_minus_class_mean"], s["mu_true"] - table.get(s["category"]).mu_mean)
        if "error_m" in s:
            lo, hi = s["interval_m"]
            assert s["in_interval"] == (lo <= s["stop_m"] <= hi)
    for shot in ("slide", "raise", "takeout"):
        f = drawn["figures"][shot]["refined"]
        assert f["all"]["n"] == len(CATEGORIES)
        assert sum(b["n"] for b in f["by_abs_mu_minus_class_mean"].values()) == len(CATEGORIES)
        assert sum(b["n"] for b in f["by_abs_z"].values()) == len(CATEGORIES)
        key = "asde_m" if shot == "slide" else "success_rate"
        mine = [s for s in shots if s["shot"] == shot and s["plan"] == "refined" and "error_m" in s]
        assert key in f["all"]
        assert f["all"]["stop_in_predicted_interval"] == np.mean([s["in_interval"] for s in mine])
        if shot == "slide":
            assert np.isclose(f["all"]["asde_m"], np.mean([abs(s["error_m"]) for s in mine]))
        beside = out["summary"]["vs_distance_from_class_mean"][shot]["refined"]
        assert "class-mean surface pvc_board (dmu +0.000)" in beside and "drawn, all" in beside
