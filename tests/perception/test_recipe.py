"""The recipe's parts: early stopping ends a run under a generous ceiling, the plateau schedule
lowers the rate, a refit replays it, crops cut the same time span from every modality; and the
one recipe every command takes: the default config refits (the written protocol), and
`curlbot evaluate` and `bench lmt-sound` give the same per-fold figures by default."""

import dataclasses

import numpy as np
import pytest
import torch

from perception import augmentation
from perception.features import FeatureConfig
from perception.training import compute_features, describe_recipe, load_config, recipe_seeds, train, train_by_recipe
from tests.perception.conftest import synth_recordings


@pytest.fixture(scope="module")
def small():
    recs = synth_recordings(n_per_material=4, seconds=0.5)
    cfg = dataclasses.replace(load_config("tiny"), val_fraction=0.5, val_split="material")
    return recs, cfg, compute_features(recs, cfg.modalities, cfg.features)


def test_early_stopping_ends_the_run_long_before_a_generous_ceiling(small):
    recs, cfg, feats = small
    clf = train(recs, dataclasses.replace(cfg, epochs=500, patience=3, lr=5e-2), features=feats, progress=False)
    assert clf.info["stopped_early"] and clf.info["epochs_run"] < 500
    assert clf.info["epochs_run"] == clf.info["best_epoch"] + 3  # three epochs without a better validation loss


def test_plateau_schedule_lowers_the_rate_and_a_refit_replays_it(small):
    recs, cfg, feats = small
    c = dataclasses.replace(cfg, epochs=40, patience=12, lr=5e-2, lr_schedule="plateau", lr_factor=0.5, lr_patience=1)
    clf = train(recs, c, features=feats, progress=False)
    lrs = [h["lr"] for h in clf.info["history"]]
    assert lrs[0] == pytest.approx(5e-2) and min(lrs) < 5e-2 and all(b <= a for a, b in zip(lrs, lrs[1:]))
    refit = train(recs, dataclasses.replace(c, epochs=len(lrs), patience=None), val_idx=[], features=feats,
                  progress=False, lr_by_epoch=lrs)
    assert [h["lr"] for h in refit.info["history"]] == lrs


def test_resume_continues_the_learning_rate_schedule(small, tmp_path):
    recs, cfg, feats = small
    c = dataclasses.replace(cfg, epochs=6, patience=None, lr=5e-2, lr_schedule="plateau", lr_patience=0)
    full = train(recs, c, features=feats, progress=False)
    train(recs, dataclasses.replace(c, epochs=3), features=feats, progress=False, checkpoint_path=tmp_path / "r.pt")
    resumed = train(recs, c, features=feats, progress=False, checkpoint_path=tmp_path / "r.pt", resume=True)
    assert [h["lr"] for h in resumed.info["history"]] == [h["lr"] for h in full.info["history"]]
    np.testing.assert_allclose(resumed.logits_from_features(feats), full.logits_from_features(feats), atol=1e-6)


def test_crops_in_seconds_cut_the_same_span_from_a_fast_and_a_slow_modality():
    fc = FeatureConfig(framing="auto")
    assert fc.framing_for(44100.0) == "paper" and fc.framing_for(100.0) == "rate"
    fps = {"sound": fc.frames_per_s(44100.0), "pressure": fc.frames_per_s(100.0)}
    assert fps["sound"] == pytest.approx(44100 / 160) and fps["pressure"] == pytest.approx(100.0)
    crop = augmentation.crop_lengths(None, 0.5, fps, ["sound", "pressure"])
    assert crop == {"sound": 138, "pressure": 50}
    # frame index = time: a ramp of seconds per modality
    x = {m: (torch.arange(int(3 * f)) / f)[:, None].float() for m, f in fps.items()}
    rng = np.random.default_rng(0)
    for _ in range(20):
        c = augmentation.random_crop(x, crop, rng, uniform_frames=False)
        assert c["sound"].shape[0] == 138 and c["pressure"].shape[0] == 50
        assert abs(float(c["sound"][0]) - float(c["pressure"][0])) < 0.02  # same start time [s]
    crops = augmentation.eval_crops(x, crop, 0, uniform_frames=False)
    assert len(crops) == 7  # 3 s covered once by 0.5 s crops: ceil(150 / 50) + 1, overlapping
    assert float(crops[0]["pressure"][0]) == 0.0 and float(crops[-1]["pressure"][-1]) == pytest.approx(2.99)


# -- one recipe, one figure (issue 22 item 5) ----------------------------------------------------

def _recipe_toml(path, **extra):
    """The tiny network with the default recipe's selection: validation materials, early stopping, refit."""
    body = (perception_configs() / "tiny.toml").read_text()
    settings = {"epochs": 4, "patience": 2, "val_fraction": 0.3, "val_split": '"material"', "refit": "true",
                "seeds": 2, **extra}
    lines = [l for l in body.splitlines() if l.split("=")[0].strip() not in settings]
    head = [f"{k} = {v}" for k, v in settings.items()]
    path.write_text("\n".join(head + lines) + "\n")
    return path


def perception_configs():
    from perception.training import CONFIG_DIR
    return CONFIG_DIR


def test_the_default_config_is_the_written_protocol_refit_and_three_seeds():
    cfg = load_config("default")
    assert cfg.refit is True and cfg.seeds == 3 and cfg.patience == 15 and cfg.val_split == "material"
    assert recipe_seeds(cfg) == [0, 1, 2]
    line = describe_recipe(cfg, "default")
    assert "refit on all training recordings" in line and "seeds 0..2" in line and "patience 15" in line
    assert "no refit" in describe_recipe(dataclasses.replace(cfg, refit=False))


def test_the_recipe_refits_on_every_training_recording_for_the_validated_epochs(small):
    recs, cfg, feats = small
    c = dataclasses.replace(cfg, epochs=30, patience=3, lr=5e-2, lr_schedule="plateau", lr_patience=1)
    train_idx = list(range(len(recs) - 4))  # the last material's takes stay out
    validated = train(recs, c, train_idx=train_idx, features=feats, progress=False)
    refitted = train_by_recipe(recs, dataclasses.replace(c, refit=True), train_idx, features=feats, progress=False)
    assert validated.info["n_val"] > 0 and refitted.info["refit"] is True
    assert refitted.info["n_fit"] == len(train_idx) and refitted.info["n_val"] == 0  # validation joins the fit
    assert refitted.info["validation_run"]["n_val"] == validated.info["n_val"]
    best = validated.info["best_epoch"]
    assert refitted.info["best_epoch"] == best and len(refitted.info["history"]) == best
    assert [h["lr"] for h in refitted.info["history"]] == [h["lr"] for h in validated.info["history"][:best]]
    assert refitted.temperature == validated.temperature != 1.0
    assert not set(refitted.info["fit_materials"]) & {recs[i].material for i in range(len(recs) - 4, len(recs))}
    plain = train_by_recipe(recs, dataclasses.replace(c, refit=False), train_idx, features=feats, progress=False)
    assert plain.info["refit"] is False
    np.testing.assert_allclose(plain.logits_from_features(feats), validated.logits_from_features(feats))


@pytest.mark.slow
def test_evaluate_and_the_lmt_bench_give_the_same_per_fold_figures_by_default(tmp_path, capsys):
    """The same data, splits and seeds through `curlbot evaluate` and `bench lmt-sound`'s fold
    runner, each taking the config's recipe by default: the same predictions fold by fold."""
    import argparse
    import json

    from app.benches import lmt_sound
    from app.cli import main
    from perception.importers import import_wav_folder
    from tests.perception.test_lmt_bench import RATE, _write_lmt

    folder = tmp_path / "lmt"
    folder.mkdir()
    _write_lmt(folder, RATE)
    toml = _recipe_toml(tmp_path / "recipe.toml")
    assert main(["evaluate", "--data", str(folder), "--config", str(toml), "--protocol", "lomo", "--no-baselines",
                 "--out-dir", str(tmp_path / "ev"), "--quiet"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert "refit on all training recordings" in printed["recipe"] and "seeds 0..1" in printed["recipe"]
    ev = json.loads((tmp_path / "ev" / "metrics.json").read_text())

    parser = argparse.ArgumentParser()
    lmt_sound.add_arguments(parser)
    args = parser.parse_args(["--data", str(folder), "--config", str(toml), "--protocols", "lomo",
                              "--results", str(tmp_path / "runs")])
    bench = lmt_sound.run(args)
    net = bench["protocols"]["lomo"]["network"]
    assert net["refit"] is True and net["seeds"] == [0, 1] and bench["recipe"] == printed["recipe"]
    assert net["accuracy_per_seed"] == [s["accuracy"] for s in ev["per_seed"]]
    cells = [json.loads(p.read_text())["result"] for p in (tmp_path / "runs").glob("lomo__network__*.json")]
    assert len(cells) == len(ev["folds"]) == 2 * 6
    classes = ev["classes"]
    conf = np.zeros((len(classes), len(classes)), dtype=int)
    labels = {i: classes.index(str(r.category)) for i, r in enumerate(import_wav_folder(folder))}
    by_fold = {(c["seed"], c["split"]): c for c in cells}
    for f in ev["folds"]:
        c = by_fold[(f["seed"], f["split"])]
        assert c["classes"] == classes and c["epochs"] == f["epochs"] and c["best_epoch"] == f["best_epoch"]
        assert np.mean([labels[i] == p for i, p in zip(c["test"], c["pred"])]) == pytest.approx(f["accuracy"])
        for i, p in zip(c["test"], c["pred"]):
            conf[labels[i], p] += 1
    assert conf.tolist() == ev["confusion"]  # every test recording predicted alike by both
