"""`curlbot bench recognition`: the ORACLE, the signal ceiling and the shipped network on never-seen
materials (issue 22); the tiny CI setting, its resume, and the ORACLE on its own."""

import argparse
import json

import numpy as np
import pytest

from app.benches import recognition
from robots.sim.surfaces import CATEGORIES, draw_unseen

#: the tiny bench generates, swipes and fits: minutes on the 2 cores
pytestmark = pytest.mark.slow


def test_the_oracle_reads_the_true_parameters_and_names_fresh_materials_far_above_chance():
    model = recognition.fit_oracle(60, seed=0)
    fresh = [s for c in CATEGORIES for s in draw_unseen(c, 10, recognition.EVAL_BULK_SEED)]
    P = np.exp(recognition.oracle_logits(model, fresh, full=False))
    y = np.array([recognition.CLASSES.index(s.category) for s in fresh])   # the columns' order
    assert np.allclose(P.sum(1), 1.0)
    assert np.mean(P.argmax(1) == y) >= 0.5       # chance is 1/8
    assert len(recognition.oracle_vector(fresh[0])) == len(recognition.PARAMS10) == 10


def _args(out_dir, *flags):
    parser = argparse.ArgumentParser()
    recognition.add_arguments(parser)
    return parser.parse_args(["--tiny", "--out-dir", str(out_dir), "--no-progress", *flags])


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("recognition")
    return out, recognition.run(_args(out))


def test_tiny_bench_reports_every_model_on_every_category_with_the_oracle_labelled(tiny):
    out_dir, res = tiny
    bulk = res["sets"]["bulk"]
    assert bulk["materials"] == 8 and bulk["n"] == 8 and "arm" not in res["sets"]   # tiny: no arm
    assert set(bulk["models"]) == set(recognition.MODELS)
    for name, r in bulk["models"].items():
        assert set(r["per_category"]) == set(CATEGORIES)
        assert np.asarray(r["confusion"]).sum() == 8 and 0.0 <= r["ece"] <= 1.0
        assert ("ORACLE" in r["label"]) == name.startswith("ORACLE")
        rc = r["recalibrated"]   # refitted on the recalibration draws, never the evaluation seeds
        assert rc["heldout_n"] == 16 and rc["temperature_after"] > 0
    # even on 8 materials the true parameters name most categories (chance: 1 of 8)
    assert bulk["models"]["ORACLE_params10"]["accuracy"] >= 0.5
    assert "3200000" in bulk["recalibration_set"] and "3000000" in bulk["source"]
    assert "ORACLE" in json.dumps(res["models"]) and "mean nothing" in res["note"]
    # the plots exist, one confusion matrix per model, a reliability diagram
    names = {p.split("/")[-1] for p in res["plots"]}
    assert {"accuracy_per_category.png", "reliability_bulk.png"} <= names
    assert all((out_dir / "plots" / f"confusion_bulk_{m}.png").exists() for m in recognition.MODELS)
    assert json.loads((out_dir / "recognition.json").read_text())["summary"] == res["summary"]


def test_a_resumed_run_reuses_every_stored_result_and_gives_the_same_figures(tiny):
    out_dir, res = tiny
    with pytest.raises(Exception, match="--resume"):
        recognition.run(_args(out_dir))                      # refuses to overwrite silently
    again = recognition.run(_args(out_dir, "--resume"))
    assert again["store"]["ran"] == 0 and again["store"]["reused"] == res["store"]["ran"]
    assert again["summary"] == res["summary"]
    assert again["sets"]["bulk"]["models"]["network"]["ece"] == res["sets"]["bulk"]["models"]["network"]["ece"]

