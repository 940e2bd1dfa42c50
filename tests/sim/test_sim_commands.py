"""`curlbot plot-surface` and the separability measure of `curlbot bench sensors`."""

import numpy as np
import pytest

from app.benches.sensors import lomo_nearest_centroid, train_test_nearest_centroid
from app.cli import main


@pytest.mark.slow
def test_plot_surface_writes_a_png_and_refuses_unknown_names(tmp_path, capsys):
    out = tmp_path / "pvc.png"
    assert main(["plot-surface", "pvc_board", "--out", str(out), "--seed", "1"]) == 0
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"
    assert main(["plot-surface", "pvc_bord"]) == 2
    err = capsys.readouterr().err
    assert "pvc_bord" in err and "pvc_board" in err


def test_leave_one_material_out_centroid_scores_what_the_features_allow():
    rng = np.random.default_rng(0)
    cats = np.repeat(["a", "b", "c"], 20)
    mats = np.array([f"{c}{i // 5}" for i, c in enumerate(cats)])  # 4 materials per category, 5 takes each
    centre = {"a": 0.0, "b": 5.0, "c": 10.0}
    X = np.array([[centre[c], 0.0] for c in cats]) + rng.normal(0, 0.5, (60, 2))
    res = lomo_nearest_centroid(X, list(cats), list(mats))
    assert res["accuracy"] > 0.9 and res["materials"] == 12 and res["categories"] == 3
    assert res["majority"] == 1 / 3
    noise = rng.normal(0, 1, (60, 2))  # labels carry no information: chance level
    assert lomo_nearest_centroid(noise, list(cats), list(mats))["accuracy"] < 0.6
    assert train_test_nearest_centroid(X, cats, X + 0.1, cats) > 0.9
