"""Checkpoints say what they were trained on: signal model and materials (issue 14)."""

import dataclasses
import json

import pytest
import torch

from app.cli import main
from perception.dataset import write_dataset
from perception.provenance import (MaterialOverlapError, SignalModelError, check_signal_model, overlap,
                                   provenance_of)
from perception.training import CheckpointError, Classifier, load_config, train
from tests.perception.conftest import synth_recordings


def _sim(recs, version):
    for r in recs:
        r.extra["signal_model"] = version
    return recs


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("prov")
    recs = _sim(synth_recordings(n_per_material=3, seconds=0.5), "2")
    cfg = dataclasses.replace(load_config("tiny"), epochs=2, val_fraction=0.5, val_split="material")
    clf = train(recs, cfg, progress=False, checkpoint_path=d / "m.pt")
    return d, recs, clf


def test_checkpoint_records_signal_model_and_fit_and_validation_materials(trained):
    d, recs, clf = trained
    prov = Classifier.load(d / "m.pt").provenance
    assert prov["signal_model"] == "2"
    fit = {e["material"] for e in prov["fit"]}
    val = {e["material"] for e in prov["validation"]}
    assert fit | val == {r.material for r in recs} and not fit & val and val
    e = prov["fit"][0]
    assert e["category"] in ("wood", "metal", "stone") and e["sources"] == ["synthetic"] and e["recordings"] == 3


def test_another_signal_model_is_refused_with_what_to_do(trained):
    d, _, clf = trained
    check_signal_model(clf.provenance, "2", "m.pt")  # the same version passes
    with pytest.raises(SignalModelError, match="trained on signal model 2; this simulator is signal model 3; retrain"):
        check_signal_model(clf.provenance, 3, "m.pt")
    assert issubclass(SignalModelError, CheckpointError)


def test_checkpoints_without_provenance_read_as_signal_model_1_and_real_data_as_none(trained):
    d, recs, clf = trained
    ck = torch.load(d / "m.pt", weights_only=False)
    del ck["info"]["provenance"]
    legacy = provenance_of(ck)
    assert legacy["signal_model"] == "1" and {e["material"] for e in legacy["fit"]} == set(ck["info"]["fit_materials"])
    with pytest.raises(SignalModelError, match="signal model 1; this simulator is signal model 2"):
        check_signal_model(legacy, "2")
    real = train(synth_recordings(n_per_material=3, seconds=0.5), dataclasses.replace(load_config("tiny"), epochs=1),
                 progress=False)
    with pytest.raises(SignalModelError, match="recordings without a signal model"):
        check_signal_model(real.provenance, "2")


def test_overlap_names_the_materials_met_and_where(trained):
    _, recs, clf = trained
    val_m = clf.provenance["validation"][0]["material"]
    hits = overlap(clf.provenance, [val_m, "never_seen_oak"])
    assert hits == [{"name": val_m, "in": ["validation"]}]
    drawn = synth_recordings(n_per_material=1, seconds=0.5, categories=("glass",))
    assert overlap(clf.provenance, drawn) == []


def test_drawn_materials_record_their_draw_seed():
    from perception.provenance import material_entries
    from perception.recording import Recording, Signal
    r = Recording({"sound": Signal(torch.zeros(4).numpy(), 100.0, "Pa")}, surface="unseen_wood_900001_3",
                  category="wood", source="bulk")
    (e,) = material_entries([r])
    assert e["draw_seed"] == 900001


def test_evaluate_checkpoint_refuses_training_materials_or_marks_them(trained, tmp_path, capsys):
    d, recs, clf = trained
    data = write_dataset(tmp_path / "same.h5", recs)
    code = main(["evaluate", "--data", str(data), "--checkpoint", str(d / "m.pt"), "--out-dir", str(tmp_path / "e")])
    assert code == 2 and "trained or validated on 6 of the evaluation materials" in capsys.readouterr().err
    assert main(["evaluate", "--data", str(data), "--checkpoint", str(d / "m.pt"), "--mark-overlap",
                 "--out-dir", str(tmp_path / "e")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["overlap"]["recordings_of_trained_materials"] == len(recs)
    assert out["overlap"]["accuracy_never_seen"] is None and out["signal_model"] == "2"
    assert main(["evaluate", "--data", str(data), "--checkpoint", str(d / "m.pt"), "--mark-overlap",
                 "--expect-signal-model", "3", "--out-dir", str(tmp_path / "e")]) == 2
    assert "signal model 2; this simulator is signal model 3" in capsys.readouterr().err


def test_shipped_loader_checks_the_signal_model():
    from perception.shipped import ShippedModelError, ShippedSignalModelError, load_default_classifier
    clf = load_default_classifier()
    load_default_classifier(signal_model=clf.provenance["signal_model"])
    with pytest.raises(ShippedSignalModelError, match="this simulator is signal model 999"):
        load_default_classifier(signal_model="999")
    assert issubclass(ShippedSignalModelError, ShippedModelError) and issubclass(ShippedSignalModelError, SignalModelError)
    assert MaterialOverlapError.__mro__[1] is CheckpointError
