"""`curlbot dataset/train/classify/evaluate` end to end on a tiny synthetic dataset."""

import json

import pytest

from app.cli import main
from perception.dataset import write_dataset
from tests.perception.conftest import synth_recordings


@pytest.mark.slow
def test_train_classify_evaluate_from_the_command_line(tmp_path, capsys):
    data = write_dataset(tmp_path / "d.h5", synth_recordings(n_per_material=4, seconds=0.5))
    assert main(["dataset", "inspect", str(data)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["recordings"] == 24 and info["categories"] == {"metal": 8, "stone": 8, "wood": 8}
    ck = tmp_path / "m.pt"
    assert main(["train", "--data", str(data), "--config", "tiny", "--epochs", "3", "--out", str(ck), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["classify", str(data), "--checkpoint", str(ck), "--index", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    probs = [c["probability"] for c in out["classes"]]
    assert len(probs) == 3 and abs(sum(probs) - 1) < 1e-6 and probs == sorted(probs, reverse=True)
    assert main(["evaluate", "--data", str(data), "--config", "tiny", "--epochs", "2", "--protocol", "unknown",
                 "--folds", "2", "--out-dir", str(tmp_path / "ev"), "--quiet"]) == 0
    assert (tmp_path / "ev" / "confusion.png").exists()
    metrics = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    # two unknown-material folds score every recording exactly once; the accuracy is the
    # confusion matrix's diagonal share
    cm = metrics["confusion"]
    assert len(metrics["folds"]) == 2 and len(cm) == 3 and sum(map(sum, cm)) == 24
    assert abs(metrics["accuracy_mean"] - sum(cm[i][i] for i in range(3)) / 24) < 1e-12
    # a missing file is a clear error, exit code 2
    assert main(["classify", str(tmp_path / "none.wav"), "--checkpoint", str(ck)]) == 2
    assert "none.wav" in capsys.readouterr().err


def _two_modality_data(path, materials_per_cat):
    """Sound and a 100 Hz pressure channel per recording (the pressure a per-category level)."""
    import dataclasses

    import numpy as np

    from perception.recording import Signal
    recs = synth_recordings(n_per_material=3, seconds=1.0, materials_per_cat=materials_per_cat)
    rng = np.random.default_rng(1)
    level = {"wood": 1.0, "metal": 2.0, "stone": 3.0}
    recs = [dataclasses.replace(r, signals={**r.signals, "pressure": Signal(
        level[r.category] + 0.1 * rng.standard_normal(100), 100.0, "kPa")}) for r in recs]
    return write_dataset(path, recs)


def _config(tmp_path, val_fraction):
    from perception.training import CONFIG_DIR
    body = (CONFIG_DIR / "tiny.toml").read_text().replace('framing = "paper"', 'framing = "auto"')
    body = body.replace("val_fraction = 0.0", f"val_fraction = {val_fraction}").replace(
        'val_split = "random"', 'val_split = "material"\nrefit = true').replace("patience = 25", "patience = 2")
    (tmp_path / "c.toml").write_text(body)
    return str(tmp_path / "c.toml")


def test_train_uses_every_modality_and_warns_once_each_without_validation_materials(tmp_path, capsys):
    data = _two_modality_data(tmp_path / "one.h5", materials_per_cat=1)
    assert main(["train", "--data", str(data), "--config", _config(tmp_path, 0.5), "--epochs", "3",
                 "--out", str(tmp_path / "m.pt"), "--quiet"]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert out["modalities"] == ["pressure", "sound"] and "mtcnn on pressure+sound" in out["recipe"]
    warnings = [line for line in cap.err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 3 and warnings == out["warnings"]
    assert "no early stopping" in warnings[0] and "all 3 epochs" in warnings[0]
    assert "no calibration" in warnings[1] and "no refit" in warnings[2]
    assert out["epochs_run"] == 3 and out["temperature"] == 1.0 and out["refit"] is False
    assert "train:" not in cap.err  # --quiet: no progress bar
    # --modalities still chooses
    assert main(["train", "--data", str(data), "--config", _config(tmp_path, 0.5), "--epochs", "2",
                 "--modalities", "sound", "--out", str(tmp_path / "s.pt"), "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["modalities"] == ["sound"]


def test_train_shows_epochs_and_early_stopping_then_refits_by_the_recipe(tmp_path, capsys):
    data = _two_modality_data(tmp_path / "two.h5", materials_per_cat=2)
    assert main(["train", "--data", str(data), "--config", _config(tmp_path, 0.5), "--epochs", "4",
                 "--out", str(tmp_path / "m.pt")]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert out["warnings"] == [] and out["refit"] is True and out["n_val"] == 0  # validation joined the refit
    assert out["n_val_selected_on"] > 0 and out["materials"]["fit"] == 6 and out["temperature"] != 1.0
    for shown in ("train:", "train_loss=", "val_acc=", "best=", "stop=", "refit:"):
        assert shown in cap.err
