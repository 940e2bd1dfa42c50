"""`curlbot dataset/train/classify/evaluate` end to end on a tiny synthetic dataset."""

import json

from app.cli import main
from perception.dataset import write_dataset
from tests.perception.conftest import synth_recordings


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
