"""`curlbot bench lmt-sound --tiny` (the CI setting) and `evaluate --protocol known` on an
LMT108-named folder of synthetic WAVs (the real data is never in the repository)."""

import argparse
import json

import numpy as np
import pytest
from scipy.io import wavfile

from app.cli import main

RATE = 8000


def _write_lmt(folder, rate):
    """3 groups x 2 materials (one with a second patch, `Version2`) x 10 takes, a tone band per group."""
    rng = np.random.default_rng(0)
    t = np.arange(int(0.5 * rate)) / rate
    for gi, group in enumerate(("G1", "G4", "G9")):
        g = "ABC"[gi]
        for mi, tex in enumerate((f"Alpha{g}", f"Beta{g}", f"Beta{g}Version2")):
            for k in range(1, 11):
                f0 = 500 + 1100 * gi + 300 * mi
                x = sum(np.sin(2 * np.pi * (f0 + 30 * j) * t + rng.uniform(0, 6.3)) for j in range(3)) / 3
                x = x + 0.2 * rng.standard_normal(len(t))
                wavfile.write(folder / f"{group}{tex}_Sound_Movement_train{k}.wav", rate,
                              (x / np.abs(x).max() * 20000).astype(np.int16))
    return folder


@pytest.fixture(scope="module")
def lmt_folder(tmp_path_factory):
    return _write_lmt(tmp_path_factory.mktemp("lmt"), RATE)


def _bench_args(folder, results, **kw):
    from app.benches import lmt_sound
    parser = argparse.ArgumentParser()
    lmt_sound.add_arguments(parser)
    args = parser.parse_args(["--data", str(folder), "--results", str(results), "--tiny"])
    for k, v in kw.items():
        setattr(args, k, v)
    return args


@pytest.mark.slow
def test_tiny_bench_scores_network_and_every_baseline_on_each_protocol_and_resumes(lmt_folder, tmp_path):
    from app.benches import lmt_sound
    out = lmt_sound.run(_bench_args(lmt_folder, tmp_path / "runs"))
    assert out["textures"] == 9 and out["materials"] == 6 and out["categories"] == 3
    kt, kc, lomo = (out["protocols"][p] for p in ("known_texture", "known_category", "lomo"))
    assert (kt["classes"], kt["test_recordings"]) == (9, 18) and (kc["classes"], kc["folds"]) == (3, 1)
    assert lomo["folds"] == 6 and lomo["test_recordings"] == 90
    for row in (kt, kc, lomo):
        assert set(row["baselines"]) == {"mfcc-stats-centroid", "mfcc-stats-knn", "mfcc-stats-logreg"}
        assert row["network"]["seeds"] == [0, 1] and len(row["network"]["accuracy_per_seed"]) == 2
    # the textures are tone bands 300 Hz apart: known-material is easy for the baselines
    assert kt["baselines"]["mfcc-stats-knn"] >= 0.9 and kc["baselines"]["mfcc-stats-centroid"] >= 0.9
    cells = sorted((tmp_path / "runs").glob("*.json"))
    # one file per (protocol, model, seed, fold): 3 baselines + 2 seeds, 1 known split each, 6 LOMO folds
    assert len(cells) == 2 * (3 + 2) + 6 * (3 + 2) and out["reused_cells"] == 0
    # stopped and rerun: nothing is recomputed, the same figures come back
    cells[-1].unlink()
    again = lmt_sound.run(_bench_args(lmt_folder, tmp_path / "runs"))
    assert again["reused_cells"] == len(cells) - 1
    for k, row in out["protocols"].items():
        assert again["protocols"][k]["network"] == {**row["network"], "train_seconds": again["protocols"][k]["network"]["train_seconds"]}
        assert again["protocols"][k]["baselines"] == row["baselines"]


@pytest.mark.slow
def test_evaluate_known_protocol_runs_on_an_lmt_folder_and_prints_baselines(lmt_folder, tmp_path, capsys):
    """It used to refuse: the unknown-material leak check applied to a known-material split."""
    assert main(["evaluate", "--data", str(lmt_folder), "--config", "tiny", "--epochs", "2", "--protocol", "known",
                 "--label", "surface", "--test-takes", "9", "10", "--out-dir", str(tmp_path / "ev"), "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["baselines"]) == {"mfcc-stats-centroid", "mfcc-stats-knn", "mfcc-stats-logreg", "signal-ceiling"}
    # the signal ceiling (classical features + gradient boosting) separates the tone bands too
    assert out["baselines"]["signal-ceiling"] >= 0.9
    metrics = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert metrics["label"] == "surface" and len(metrics["classes"]) == 9
    assert sum(map(sum, metrics["confusion"])) == 18  # takes 9 and 10 of each texture


@pytest.mark.slow
def test_pretraining_on_the_simulated_catalog_then_fine_tuning_per_fold(tmp_path):
    """Issue 17's simulation -> real rows, tiny: one pretrained checkpoint (8 categories) reused by
    every fold; fine-tuning re-initialises the output layer for the folder's 3 groups."""
    from app.benches import lmt_sound
    (tmp_path / "lmt44").mkdir()
    folder = _write_lmt(tmp_path / "lmt44", 44100)
    args = _bench_args(folder, tmp_path / "runs", protocols=["lomo"], seeds=1, pretrain=True, finetune_takes=["2"])
    out = lmt_sound.run(args)
    pre = out["pretrain"]
    assert pre["pretraining"]["sim_recordings"] == 16 and pre["pretraining"]["sim_materials"] == 8
    rows = pre["lomo_accuracy_seed0"]
    assert set(rows) == {"takes_2_scratch", "takes_2_pretrained"} and all(0 <= v <= 1 for v in rows.values())
    import torch
    ck = torch.load(pre["pretraining"]["checkpoint"], weights_only=False)
    assert len(ck["classes"]) == 8 and ck["info"]["provenance"]["signal_model"] not in ("none", None)
    # the fine-tuned folds trained on 2 takes of each training material
    cell = json.loads(next((tmp_path / "runs").glob("pretrain__pretrained__takes2__*")).read_text())["result"]
    assert len(cell["classes"]) == 3 and len(cell["test"]) in (10, 20)
