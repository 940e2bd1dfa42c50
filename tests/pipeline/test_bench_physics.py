"""`curlbot bench physics --tiny`: the CI setting runs every row (the oracles and the labelled
bench-only fused + probe row), counts per category, every shot row's success rate is the rate
of its stored trials, each trial's verdict follows the raise rule (b within 2 cm of the tee) on
its own error, the true-mu oracle lands both raises, the PRODUCT row is the main job itself (its
stored run went through the pipeline's stages and is judged on the lane camera's stop), and
--resume reuses every stored result (identical figures, nothing rerun)."""

from __future__ import annotations

import json
import math

import pytest

from app.cli import main
from app.benches.physics import PRODUCT_LABEL
from policies.pipeline import STAGES
from robots.sim.surfaces import CATEGORIES

#: a raise succeeds when b's centre stops within half a block (0.02 m) of the tee (docs/curling.md)
RAISE_TOLERANCE_M = 0.02


def _args(tmp_path, *extra):
    return ["bench", "physics", "--tiny", "--shots", "raise", "--out-dir", str(tmp_path), "--json", *extra]


def _stored(path):
    return json.loads(path.read_text())["result"]


@pytest.mark.slow
def test_tiny_bench_rows_verdicts_product_row_and_resume(tmp_path, capsys):
    assert main(_args(tmp_path)) == 0
    first = json.loads(capsys.readouterr().out)
    rows = [r["row"] for r in first["table"]]
    assert rows[:4] == ["class table (the seed's way)", "measured only", "fused",
                        "fused + probe, bulk swipes, block rollouts, judged on simulator stops"]
    assert all("ORACLE" in r and "truth" in r for r in rows[4:6]) and rows[6:] == [PRODUCT_LABEL]
    per = first["perception"]["counts_per_category"]
    assert per == {c: 1 for c in CATEGORIES}
    prow = first["perception"]["rows"]
    # the probe reads the block itself: it beats the swipe on these 8 materials
    assert prow["fused+probe"]["median_abs_rel_mu_error"] < prow["class"]["median_abs_rel_mu_error"]

    # every shot row: the rate is its 2 stored trials' verdicts, each the raise rule on its own error
    for row, shots in first["shots"].items():
        recs = [_stored(tmp_path / "shots" / row / f"raise_{i:03d}.json") for i in range(2)]
        assert shots["raise"]["n"] == 2
        assert shots["raise"]["success"] == sum(r["success"] for r in recs) / 2
        for r in recs:
            if r["infeasible"] is None:
                assert r["success"] == (abs(r["error_m"]) <= RAISE_TOLERANCE_M), (row, r)
            else:
                assert r["success"] is False and math.isnan(r["error_m"])
    # knowing the true mu, the planner lands both raises (block delivery, refined)
    assert first["shots"]["oracle_mu"]["raise"]["success"] == 1.0

    # the PRODUCT row: one run of the main job on the first raise surface, judged by the camera
    prod = first["product"]["shots"]["raise"]
    run = _stored(tmp_path / "product" / "raise_000.json")
    assert prod["n"] == 1 and run["status"] == "done"
    assert run["surface"] == _stored(tmp_path / "shots" / "class" / "raise_000.json")["surface"]
    assert set(STAGES) <= set(run["stage_s"]) and run["recordings"] >= 1    # arm swipes, probe, shot, measure
    assert run["success"] == (abs(run["error_m"]) <= RAISE_TOLERANCE_M)      # the camera's stop, not the simulator's
    assert prod["success"] == float(run["success"]) and first["table"][-1]["raise"] == prod["success"]
    assert abs(run["camera_error_mm"]) < 3.0
    assert first["out_of_catalog"]["materials"] == 4 and first["results"]["reused"] == 0

    # the same out-dir again without --resume is refused; with it nothing reruns
    assert main(_args(tmp_path)) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(_args(tmp_path, "--resume")) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["results"]["ran"] == 0 and second["results"]["reused"] == first["results"]["ran"]
    assert second["table"] == first["table"] and second["product"] == first["product"]
