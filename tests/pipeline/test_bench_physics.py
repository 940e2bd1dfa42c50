"""`curlbot bench physics --tiny`: the CI setting runs, labels the oracles, counts per category,
and --resume reuses every stored result (identical figures, nothing rerun)."""

from __future__ import annotations

import json
import pytest

from app.cli import main
from robots.sim.surfaces import CATEGORIES


def _args(tmp_path, *extra):
    return ["bench", "physics", "--tiny", "--shots", "raise", "--out-dir", str(tmp_path), "--json", *extra]


@pytest.mark.slow
def test_tiny_bench_rows_counts_and_resume(tmp_path, capsys):
    assert main(_args(tmp_path)) == 0
    first = json.loads(capsys.readouterr().out)
    rows = [r["row"] for r in first["table"]]
    assert rows[:4] == ["class table (the seed's way)", "measured only", "fused", "fused + probe"]
    assert all("ORACLE" in r and "truth" in r for r in rows[4:]) and len(rows) == 6
    per = first["perception"]["counts_per_category"]
    assert per == {c: 1 for c in CATEGORIES}
    for r in first["table"]:
        assert 0.0 <= r["median_abs_rel_mu_error"] < 1.0 and r["raise"] in (0.0, 0.5, 1.0)
    # the probe reads the block itself: it beats the swipe on these 8 materials
    prow = first["perception"]["rows"]
    assert prow["fused+probe"]["median_abs_rel_mu_error"] < prow["class"]["median_abs_rel_mu_error"]
    assert first["shots"]["oracle_mu"]["raise"]["n"] == 2
    assert first["out_of_catalog"]["materials"] == 4 and first["results"]["reused"] == 0

    # the same out-dir again without --resume is refused; with it nothing reruns
    assert main(_args(tmp_path)) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(_args(tmp_path, "--resume")) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["results"]["ran"] == 0 and second["results"]["reused"] == first["results"]["ran"]
    assert second["table"] == first["table"]
