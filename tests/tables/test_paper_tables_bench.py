"""The paper-tables bench at its CI setting: every table, every cell, the confusion PNGs, the notes."""

import argparse
from pathlib import Path

import pytest

from app.benches import paper_tables as bench
from perception.paper_tables import PAPER, TABLES, TOLERANCE_PCT, load_grid, pattern_notes

#: every test here shares a fixture that trains or spawns workers for tens of seconds
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def tiny_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("pt")
    args = argparse.Namespace(data=None, grid=None, tiny=True, tables=None, methods=None, folds=None, max_folds=None,
                              markdown=str(out / "tables.md"), out_dir=str(out), threads=1, progress=False, json=True)
    return bench.run(args), out


def test_tiny_setting_prints_every_table_with_every_cell(tiny_result):
    res, out = tiny_result
    grid = load_grid("paper_tables_ci")
    assert set(res["tables"]) == set(TABLES)
    for t in TABLES:
        tab = res["tables"][t]
        assert tab["methods"] == grid.tables[t]["methods"]
        assert len(tab["modsets"]) == len(grid.tables[t]["modalities"])
        for meth in tab["methods"]:
            for ms in tab["modsets"]:
                # a cell's figure [%] is a count: correct test recordings out of 18 per seed
                correct = tab["acc"][meth][ms] / 100.0 * 18 * grid.repeats
                assert abs(correct - round(correct)) < 0.01 and 0 <= round(correct) <= 18 * grid.repeats, \
                    (t, meth, ms, tab["acc"][meth][ms])
                # and MTCNN's is the diagonal of the confusion matrix the bench prints for it
                cm = res["confusion"].get("mtcnn_" + ms.replace("+", ""), {}).get("confusion")
                if meth == "mtcnn" and cm is not None:
                    diagonal = sum(cm[i][i] for i in range(len(cm)))
                    assert tab["acc"][meth][ms] == pytest.approx(round(100.0 * diagonal / sum(map(sum, cm)), 2))
    assert res["tables"]["table4"]["modsets"][-1] == "S+A+F+N" and "A+F+N" in res["tables"]["table5"]["modsets"]
    # every test recording is scored once per cell: 3 categories x 3 materials x 2 takes
    assert res["settings"]["test_recordings"] == 18 and res["settings"]["categories"] == 3
    assert all(c["params"] > 0 and c["flops"] > 0 for c in res["cost"].values())
    assert set(res["cost"]) == set(grid.tables["table2"]["methods"])


def test_confusions_markdown_and_paper_figures_beside_ours(tiny_result):
    res, out = tiny_result
    assert set(res["confusion"]) == {"mtcnn_S", "mtcnn_A", "mtcnn_F", "mtcnn_N", "mtcnn_SA", "mtcnn_SF", "mtcnn_SN"}
    for v in res["confusion"].values():
        assert Path(v["png"]).stat().st_size > 1000
        assert sum(map(sum, v["confusion"])) == 18
    md = (out / "tables.md").read_text()
    for title in ("Table II analog", "Table III analog", "Table IV analog", "Table V analog", "87.55", "46.67"):
        assert title in md
    assert res["notes"] and res["paper"]["best_pct"] == PAPER["best_pct"]


def test_notes_check_each_finding_at_the_stated_tolerance():
    res = {"majority_pct": 46.67, "tables": {
        "table2": {"modsets": ["S", "N"], "acc": {"dalnet": {"S": 46.67, "N": 46.67}, "mtcnn": {"S": 70.0, "N": 60.0}}},
        "table4": {"modsets": ["S+A", "S+N", "S+F+N", "S+A+F+N"],
                   "acc": {"mtcnn": {"S+A": 71.0, "S+N": 80.0, "S+F+N": 84.0, "S+A+F+N": 88.0}}},
    }}
    notes = pattern_notes(res)
    assert any("collapses to the majority" in n and n.endswith("holds") for n in notes)
    assert any("S+N strongest" in n and n.endswith(" holds") for n in notes)
    assert any("all four best" in n and n.endswith(" holds") for n in notes)
    assert any("force channels help" in n and n.endswith(" holds") for n in notes)
    assert any("gain of S+N" in n and n.endswith(" holds") for n in notes)   # +10 vs the paper's +12.35: within 3
    assert TOLERANCE_PCT == 3.0
    # within the tolerance of the best is "within noise": S+A+F+N 2 points under S+F+N still holds
    res["tables"]["table4"]["acc"]["mtcnn"]["S+F+N"] = 90.0
    assert any("all four best" in n and n.endswith(" holds") for n in pattern_notes(res))
    res["tables"]["table4"]["acc"]["mtcnn"].update({"S+A": 85.0, "S+F+N": 71.0})
    res["tables"]["table2"]["acc"]["dalnet"] = {"S": 75.0, "N": 30.0}
    notes = pattern_notes(res)
    assert any("strongest sound pair for MTCNN: S+A" in n and "does not hold" in n for n in notes)
    assert any("Table II S: best is dalnet" in n and "does not hold" in n for n in notes)
    assert any("force channels help" in n and "does not hold" in n for n in notes)
    assert any("does not collapse" in n for n in notes)


def test_real_data_path_that_does_not_exist_is_skipped_with_a_message(tmp_path):
    args = argparse.Namespace(data=str(tmp_path / "nowhere"), grid=None, tiny=True, tables=None, methods=None,
                              folds=None, max_folds=None, markdown=None, out_dir=str(tmp_path), threads=1,
                              progress=False, json=True)
    assert "skipped" in bench.run(args)
