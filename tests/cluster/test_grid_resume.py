"""The experiment grid: per-cell result files, resume after a failure, pooling identical to cross_validate."""

import json

import numpy as np
import pytest

import perception.grid as grid_mod
from perception.evaluation import cross_validate
from perception.grid import GridError, make_cells, run_grid

from cluster_grid import PAIRS, SEEDS, build_work, tables


def test_a_failed_cell_is_the_only_one_rerun_and_the_tables_match(grid_recordings, reference, tmp_path, monkeypatch):
    _, ref_cells, ref_tables = reference
    work = build_work(grid_recordings)
    cells = make_cells(work, PAIRS, SEEDS)
    assert [c.cell_id for c in cells] == [c.cell_id for c in ref_cells]  # stable ids
    assert len(cells) == 2 * 3 * 2  # methods x folds x seeds
    real_train = grid_mod.train
    broken = {c.cell_id for c in cells if c.fold == "fold2of3" and c.method == "fbanks"}
    calls = []

    def flaky(recordings, cfg, **kw):  # the fbanks cells of fold 2 crash, e.g. a node running out of memory
        calls.append((cfg.features.kind, cfg.seed))
        if cfg.features.kind == "fbank" and tuple(kw["train_idx"]) == work.splits["fold2of3"].train:
            raise MemoryError("simulated")
        return real_train(recordings, cfg, **kw)

    monkeypatch.setattr(grid_mod, "train", flaky)
    with pytest.raises(GridError, match="2 of 12 grid cells failed.*rerun only the missing"):
        run_grid(work, cells, tmp_path, executor="local", progress=False)
    written = {p.stem for p in (tmp_path / "cells").glob("*.json")}
    assert written == {c.cell_id for c in cells} - broken
    assert not list((tmp_path / "cells").glob(".*tmp"))  # no half-written file left behind

    calls.clear()
    monkeypatch.setattr(grid_mod, "train", lambda *a, **kw: (calls.append(1), real_train(*a, **kw))[1])
    res = run_grid(work, cells, tmp_path, executor="local", progress=False)
    assert len(calls) == len(broken) == 2  # only the missing cells ran again
    assert set(res) == {c.cell_id for c in cells}
    assert tables(work, cells, res) == ref_tables
    calls.clear()
    run_grid(work, cells, tmp_path, executor="local", progress=False)
    assert calls == []  # a finished grid runs nothing


def test_a_subset_run_then_the_pool_finishes_the_grid_with_the_same_tables(grid_recordings, reference, tmp_path):
    _, _, ref_tables = reference
    work = build_work(grid_recordings, checkpoints=True)
    cells = make_cells(work, PAIRS, SEEDS)
    run_grid(work, cells[:5], tmp_path, executor="local", progress=False)  # e.g. a grid stopped after 5 cells
    res = run_grid(work, cells, tmp_path, executor="pool", jobs=2, progress=False)
    assert tables(work, cells, res) == ref_tables
    # each cell wrote its model beside its result; it predicts what the result file says
    from perception.training import Classifier
    c = cells[7]
    r = json.loads((tmp_path / "cells" / f"{c.cell_id}.json").read_text())
    clf = Classifier.load(tmp_path / "cells" / r["checkpoint"])
    feats = work.merged(c.method, c.modalities)
    np.testing.assert_allclose(clf.predict_proba_features([feats[i] for i in r["test"]]), r["proba"], atol=1e-6)


def test_a_changed_setting_makes_new_cells_instead_of_reusing_old_results(grid_recordings):
    work = build_work(grid_recordings)
    a = make_cells(work, PAIRS, SEEDS)
    work.configs[PAIRS[0]].lr = 5e-3
    b = make_cells(work, PAIRS, SEEDS)
    changed = {x.cell_id for x in a} ^ {x.cell_id for x in b}
    assert len(changed) == 2 * 6  # the 6 mtcnn cells, old and new ids; fbanks cells unchanged


def test_pooled_cells_equal_cross_validate(grid_recordings, reference):
    work, _, ref_tables = reference
    feats = work.merged("mtcnn", ("sound",))
    cv = cross_validate(grid_recordings, work.configs[("mtcnn", ("sound",))], list(work.splits.values()),
                        seeds=SEEDS, features=feats, progress=False)
    acc, conf, ens, per_seed = ref_tables["mtcnn"]
    assert (acc, conf, ens, per_seed) == (cv["accuracy_mean"], cv["confusion"], cv["ensemble_accuracy"], cv["per_seed"])
    assert sum(map(sum, conf)) == 2 * len(grid_recordings)  # every recording tested once per seed


def test_ray_executor_without_ray_says_what_to_install(grid_recordings, tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *a, **kw):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    work = build_work(grid_recordings)
    with pytest.raises(grid_mod.ConfigError, match=r"pip install -e \.\[cluster\]"):
        run_grid(work, make_cells(work, PAIRS[:1], (0,)), tmp_path, executor="ray", progress=False)
