"""`curlbot bench pipeline`: the headline is never-seen materials, every category equally often,
one seed and one surface per trial, none of them training material; results are written per
trial and `--resume` runs only the missing ones.

The trial plan and the training-material check are tested without running the job; the CI
setting runs the real main job twice (one trial, then one more on resume: ~25 s).
"""

import json
from collections import Counter

import pytest

from app.benches import pipeline as bench
from app.cli import main
from robots.sim.surfaces import CATEGORIES, catalog, draw_unseen


def test_default_plan_every_category_equally_often_and_no_trial_shares_a_seed_or_surface():
    trials = bench.plan_trials(["slide", "raise", "takeout"], 40, 8, bench.DEFAULT_SEED)
    unseen = [t for t in trials if t.kind == "never_seen"]
    for shot in ("slide", "raise", "takeout"):
        counts = Counter(t.category for t in unseen if t.shot == shot)
        assert counts == {c: 5 for c in CATEGORIES}
        trained = [t for t in trials if t.kind == "trained" and t.shot == shot]
        assert Counter(t.category for t in trained) == {c: 1 for c in CATEGORIES}
        assert all(t.surface in catalog() for t in trained)
    assert len({t.seed for t in trials}) == len(trials) == 3 * 48
    assert len({t.surface for t in unseen}) == len(unseen)
    # the name stands for the material: drawing it again from its seed gives the same surface
    t = unseen[13]
    assert bench.trial_surface(t) == draw_unseen(t.category, 1, t.seed)[0]


class _Fake:
    """A classifier that only says what it was trained on."""

    def __init__(self, provenance=None, info=None):
        self.provenance, self.info = provenance, info or {}


def test_the_shipped_model_never_met_the_default_trials_and_seed_0_would_be_refused():
    from perception.shipped import load_default_classifier

    trained = bench.training_materials(load_default_classifier())
    assert set(catalog()) <= trained.names and 0 in trained.draw_seeds
    for t in bench.plan_trials(["slide", "raise", "takeout"], 40, 0, bench.DEFAULT_SEED):
        assert trained.overlaps(bench.trial_surface(t)) is None, t
    # seed 0 is the training draws' seed: its first wood IS a training material
    first = bench.plan_trials(["slide"], 1, 0, 0)[0]
    assert first.surface == "unseen_wood_0_0"
    assert "training" in trained.overlaps(bench.trial_surface(first))


def test_overlap_is_read_from_the_provenance_else_from_the_documented_recipe():
    prov = {"fit": [{"material": "oak_plank", "surface": "oak_plank", "draw_seed": None}],
            "validation": [{"material": "unseen_stones_777_3", "surface": "unseen_stones_777_3",
                            "draw_seed": 777}]}
    t = bench.training_materials(_Fake(provenance=prov))
    assert t.overlaps(catalog()["oak_plank"])
    assert t.overlaps(draw_unseen("stones", 1, 777)[0])       # same draw seed, other index
    assert t.overlaps(draw_unseen("stones", 1, 778)[0]) is None
    assert t.overlaps(catalog()["slate"]) is None             # this checkpoint never met it
    recipe = bench.training_materials(_Fake())
    assert "recipe" in recipe.source
    assert recipe.overlaps(catalog()["slate"]) and recipe.overlaps(draw_unseen("glasses", 1, 0)[0])
    assert recipe.overlaps(draw_unseen("glasses", 1, 5)[0]) is None


def _args(tmp_path, *extra):
    return ["bench", "pipeline", "--shots", "raise", "--trained-trials", "0", "--out-dir", str(tmp_path),
            "--json", *extra]


def test_a_trial_on_training_material_is_refused_before_it_runs(tmp_path, monkeypatch, capsys):
    first = bench.plan_trials(["raise"], 1, 0, bench.DEFAULT_SEED)[0]
    fake = _Fake(provenance={"fit": [{"material": first.surface, "surface": first.surface}], "validation": []})
    monkeypatch.setattr(bench, "_classifier", lambda sensor: fake)
    monkeypatch.setattr(bench, "run_trial", lambda *a: pytest.fail("a trial on training material ran"))
    assert main(_args(tmp_path, "--trials", "1")) == 0
    row = json.loads(capsys.readouterr().out)["raise"]["never_seen"]
    assert row["n"] == 0 and row["count_per_category"]["wood"] == 0
    assert row["excluded"][0]["surface"] == first.surface and "training" in row["excluded"][0]["why"]


@pytest.mark.slow
def test_tiny_setting_json_shape_per_category_counts_and_resume_runs_only_the_missing(tmp_path, monkeypatch, capsys):
    import policies.pipeline as pl

    assert main(_args(tmp_path, "--trials", "1")) == 0
    first = json.loads(capsys.readouterr().out)
    row = first["raise"]["never_seen"]
    assert set(first["raise"]) == {"never_seen", "trained"} and first["raise"]["trained"]["n"] == 0
    assert row["n"] == row["completed"] == 1
    assert row["count_per_category"] == {c: int(c == "wood") for c in CATEGORIES}
    for key in ("success_rate", "mean_abs_error_m", "classification_accuracy", "stop_in_predicted_interval",
                "wall_s_median"):
        assert isinstance(row[key], float), key
    assert set(row["per_category"]) == set(CATEGORIES) and row["per_category"]["metals"]["n"] == 0
    stored = tmp_path / "xela" / "raise" / "never_seen_0000.json"
    before = stored.read_bytes()
    rec = json.loads(before)["result"]
    assert rec["category"] == "wood" and rec["surface"].startswith("unseen_wood_")

    # the same out-dir again without --resume is refused (nothing silently overwritten)
    assert main(_args(tmp_path, "--trials", "1")) == 2
    assert "--resume" in capsys.readouterr().err

    calls = []
    real = pl.run_pipeline
    monkeypatch.setattr(pl, "run_pipeline", lambda cell, cfg, *a, **k: calls.append(cfg.seed) or real(cell, cfg, *a, **k))
    assert main(_args(tmp_path, "--trials", "2", "--resume")) == 0
    second = json.loads(capsys.readouterr().out)
    assert calls == [bench.trial_seed(bench.DEFAULT_SEED, "raise", "never_seen", 1)]   # only the missing one
    assert stored.read_bytes() == before
    row2 = second["raise"]["never_seen"]
    assert row2["count_per_category"] == {c: int(c in ("wood", "biodegradable")) for c in CATEGORIES}
    assert row2["per_category"]["wood"] == row["per_category"]["wood"]      # identical figures when reused
    assert second["config"]["run"]["xela"]["reused"] == 1 and second["config"]["run"]["xela"]["ran"] == 1
