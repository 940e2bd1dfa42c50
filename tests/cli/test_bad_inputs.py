"""The bad-input suite (issue 23 item 2): every command that reads a file or a value, run on
bad inputs -- missing, empty, truncated, wrong format, wrong type, non-numeric, negative, out
of a stated range. Each must exit 2 with no traceback, the last line of stderr naming the input
(the flag or the path) and what was expected, leave every input file byte-identical, and refuse
before anything is built (`nothing_runs` makes the simulation, the cell, a real arm's
connection, data generation and training raise if called).

Values: every numeric flag of every command is found by walking the parser (so a new flag is
covered the day it is added) and fed the values its type refuses; a test also checks that no
flag is left with a bare `int` / `float` type. Files: each file-reading flag is fed a corpus.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app import argtypes
from app.cli import walk_actions
from tests.cli.conftest import digest, last_line, run_cli


# ------------------------------------------------------------------ values
_walk = walk_actions


def _bad_values(typ) -> list[str]:
    """Values `typ` must refuse."""
    ints = ["abc", "1.5", "", "0x10"]
    floats = ["abc", "", "nan", "inf", "1,5"]
    name = getattr(typ, "__name__", "")
    if typ is argtypes.nonneg_int:
        return ints + ["-1"]
    if typ is argtypes.positive_int:
        return ints + ["-1", "0"]
    if name == "int_at_least":
        return ints + ["-1", str(typ.lo - 1)]
    if typ is argtypes.positive_float:
        return floats + ["0", "-0.5"]
    if typ is argtypes.nonneg_float:
        return floats + ["-0.5"]
    if typ is argtypes.fraction:
        return floats + ["1.5", "-0.1"]
    if typ is argtypes.finite_float:
        return floats + ["-inf"]
    return []


def _numeric_flags():
    from app.cli import build_parser
    out = []
    for path, action in _walk(build_parser()):
        if action.option_strings and _bad_values(action.type):
            out.append((path, action.option_strings[-1], action.type))
    return out


NUMERIC_FLAGS = _numeric_flags()


def test_no_flag_is_left_with_a_bare_int_or_float_type():
    from app.cli import build_parser
    bare = [(" ".join(path), a.option_strings or a.dest) for path, a in _walk(build_parser())
            if a.type in (int, float)]
    assert bare == [], f"use a type from app/argtypes.py so a bad value names the flag: {bare}"
    assert len(NUMERIC_FLAGS) > 100         # the walk found the commands' and benches' flags


@pytest.mark.parametrize("path,flag,typ", NUMERIC_FLAGS, ids=[f"{' '.join(p)} {f}" for p, f, _ in NUMERIC_FLAGS])
def test_every_numeric_flag_refuses_bad_values_naming_the_flag(path, flag, typ, capsys, one_parser, nothing_runs):
    for value in _bad_values(typ):
        code, out, err = run_cli([*path, f"{flag}={value}"], capsys)      # "=": "-inf" is no option
        line = last_line(err)
        assert code == 2, (value, err)
        assert f"argument {flag}: {value!r}" in line and "expected" in line, line
        assert "Traceback" not in err and out == ""


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(max_value=-1))
def test_a_negative_seed_is_refused_by_every_command_naming_the_flag(seed, capsys, one_parser, nothing_runs):
    for path in (("curl",), ("slide",), ("generate",), ("calibrate",), ("locate",), ("train",)):
        code, _, err = run_cli([*path, "--seed", str(seed)], capsys)
        assert code == 2 and f"argument --seed: '{seed}' is negative; expected an integer >= 0" in last_line(err)


@given(st.integers())
def test_int_types_accept_exactly_their_range(n):
    for typ, lo in ((argtypes.nonneg_int, 0), (argtypes.positive_int, 1), (argtypes.int_at_least(3), 3)):
        if n >= lo:
            assert typ(str(n)) == n
        else:
            with pytest.raises(argparse.ArgumentTypeError, match=f"expected an integer >= {lo}"):
                typ(str(n))


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_float_types_accept_exactly_their_range(x):
    for typ, ok in ((argtypes.positive_float, lambda v: v > 0), (argtypes.nonneg_float, lambda v: v >= 0),
                    (argtypes.fraction, lambda v: 0 <= v <= 1), (argtypes.finite_float, lambda v: True)):
        if math.isfinite(x) and ok(x):
            assert typ(repr(x)) == x
        else:
            with pytest.raises(argparse.ArgumentTypeError, match="expected"):
                typ(repr(x))


@given(st.text(max_size=12))
def test_number_types_refuse_text_that_is_no_number(text):
    try:
        float(text)
        return                                    # a number after all ("1e3", " 7 ", "infinity")
    except ValueError:
        pass
    for typ in (argtypes.nonneg_int, argtypes.positive_float, argtypes.fraction, argtypes.finite_float):
        with pytest.raises(argparse.ArgumentTypeError, match="is not an integer|is not a number"):
            typ(text)


@given(name=st.sampled_from(["friction", "pressure", "sound"]),
       rate=st.one_of(st.text(max_size=6), st.floats(max_value=0.0).map(repr)))
def test_a_rate_that_is_no_positive_number_is_refused(name, rate):
    try:
        ok = float(rate) > 0 and math.isfinite(float(rate))
    except ValueError:
        ok = False
    if ok:
        assert argtypes.modality_rate(f"{name}={rate}") == (name, float(rate))
    else:
        with pytest.raises(argparse.ArgumentTypeError, match="expected MODALITY=HZ"):
            argtypes.modality_rate(f"{name}={rate}")


# ------------------------------------------------------------------ files
NOTES = b"my notes, not data\n"


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """Valid inputs, for the flags that are not under test in a case."""
    from scipy.io import wavfile

    from perception.dataset import write_dataset
    from tests.perception.conftest import synth_recordings

    d = tmp_path_factory.mktemp("good")
    wavfile.write(d / "G1EpoxyRasterPlate_Movement_X_train1.wav", 8000, (np.sin(np.arange(4000)) * 1e4).astype(np.int16))
    write_dataset(d / "data.h5", synth_recordings(n_per_material=1, seconds=0.3, categories=("wood",), materials_per_cat=1))
    (d / "csv").mkdir()
    (d / "csv" / "wood__oak__1.csv").write_text("time,pressure\n0,1\n0.01,2\n0.02,3\n")
    return d


def _truncated(src: Path, dst: Path) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: max(1, len(data) // 2)])
    return dst


#: kind -> bad file -> (name, content): the text-file part of each corpus
TEXT_CORPUS = {
    "calibration": {"truncated": ("half.json", '{"format": 1, "K": [[500, 0, 320], [0, 5'),
                    "other_json": ("other.json", '{"format": 1, "accuracy": 0.9}')},
    "friction_map": {"truncated": ("half.json", '{"format": 1, "model": {"alpha"'),
                     "calibration_not_map": ("cal.json", json.dumps({"format": 1, "K": [], "dist": [],
                                                                    "fingerprint": "", "T_base_cam": []}))},
    "toml": {"invalid": ("bad.toml", "this is = = not toml [[\n"),
             "truncated": ("half.toml", "[classes.wood]\nmu_kinetic = [0.3, "),
             "unknown_keys": ("unknown.toml", "colour = 'blue'\n")},
    "labels": {"truncated": ("half.json", '{"wood__oak__1": "wo'), "a_list": ("list.json", '["wood"]'),
               "wrong_type": ("number.json", '{"wood__oak__1": 5}')},
    "csv": {"truncated": ("half.csv", "time,pressure\n0,1\n0.01,"), "header_only": ("header.csv", "time,pressure\n"),
            "not_numbers": ("words.csv", "time,pressure\nzero,one\nhalf,two\n")},
}


def _corpus(tmp_path: Path, good: Path, kind: str) -> dict[str, Path]:
    """Bad files for an input of `kind`, each named by what is wrong with it."""
    import torch

    c = tmp_path / "corpus"
    c.mkdir()
    bad = {"missing": c / "missing.file", "empty": c / "empty.file", "text": c / "notes.txt",
           "binary": c / "noise.bin", "folder": c / "a_folder"}
    bad["empty"].touch()
    bad["text"].write_bytes(NOTES)
    bad["binary"].write_bytes(bytes(range(256)) * 8)
    bad["folder"].mkdir()
    if kind == "dataset":
        bad["truncated"] = _truncated(good / "data.h5", c / "half.h5")
        bad["wav_not_dataset"] = c / "x.h5"
        bad["wav_not_dataset"].write_bytes((good / "G1EpoxyRasterPlate_Movement_X_train1.wav").read_bytes())
    elif kind == "checkpoint":
        torch.save({"w": torch.zeros(64)}, c / "ok.pt")
        bad["truncated"] = _truncated(c / "ok.pt", c / "half.pt")
        (c / "ok.pt").unlink()
        bad["dataset_not_checkpoint"] = c / "data.pt"
        bad["dataset_not_checkpoint"].write_bytes((good / "data.h5").read_bytes())
    elif kind == "csv":
        bad["folder_of_binary"] = c / "bin_csvs"
        bad["folder_of_binary"].mkdir()
        (bad["folder_of_binary"] / "wood__oak__1.csv").write_bytes(bytes(range(256)) * 4)
    for what, (name, text) in TEXT_CORPUS.get(kind, {}).items():
        bad[what] = c / name
        bad[what].write_text(text)
    if kind == "wav_folder":
        for name in ("truncated", "text_as_wav"):
            bad[name] = c / name
            bad[name].mkdir()
        _truncated(good / "G1EpoxyRasterPlate_Movement_X_train1.wav", bad["truncated"] / "G1Epoxy_train1.wav")
        (bad["text_as_wav"] / "G1Epoxy_train1.wav").write_bytes(NOTES)
        del bad["binary"], bad["empty"]      # a folder is expected: one file given instead (the notes) is enough
    return bad


# (label, input kind, argv template with X the bad input, G the folder of good inputs, T a scratch folder)
FILE_INPUTS = [
    ("classify INPUT", "dataset", lambda X, G, T: ["classify", X, "--checkpoint", X]),
    ("classify --checkpoint", "checkpoint",
     lambda X, G, T: ["classify", G / "G1EpoxyRasterPlate_Movement_X_train1.wav", "--checkpoint", X]),
    ("dataset inspect PATH", "dataset", lambda X, G, T: ["dataset", "inspect", X]),
    ("dataset import csv SOURCE", "csv", lambda X, G, T: ["dataset", "import", "csv", X, "--out", T / "o.h5"]),
    ("dataset import csv --layout long", "csv",
     lambda X, G, T: ["dataset", "import", "csv", X, "--layout", "long", "--out", T / "o.h5"]),
    ("dataset import csv --labels", "labels",
     lambda X, G, T: ["dataset", "import", "csv", G / "csv", "--labels", X, "--out", T / "o.h5"]),
    ("dataset import wav SOURCE", "wav_folder", lambda X, G, T: ["dataset", "import", "wav", X, "--out", T / "o.h5"]),
    ("train --data", "dataset", lambda X, G, T: ["train", "--data", X]),
    ("train --config", "toml", lambda X, G, T: ["train", "--data", G / "data.h5", "--config", X]),
    ("train --init-from", "checkpoint", lambda X, G, T: ["train", "--data", G / "data.h5", "--init-from", X]),
    ("evaluate --data", "dataset", lambda X, G, T: ["evaluate", "--data", X, "--out-dir", T / "ev"]),
    ("evaluate --checkpoint", "checkpoint",
     lambda X, G, T: ["evaluate", "--data", G / "data.h5", "--checkpoint", X, "--out-dir", T / "ev"]),
    ("curl --classifier", "checkpoint", lambda X, G, T: ["curl", "--classifier", X]),
    ("curl --materials", "toml", lambda X, G, T: ["curl", "--material", "wood", "--materials", X]),
    ("curl --calibration", "calibration", lambda X, G, T: ["curl", "--calibration", X]),
    ("curl --robot ur5 --cell", "toml", lambda X, G, T: ["curl", "--robot", "ur5", "--cell", X]),
    ("slide --materials", "toml", lambda X, G, T: ["slide", "--materials", X]),
    ("locate --calibration", "calibration", lambda X, G, T: ["locate", "--calibration", X]),
    ("record --calibration", "calibration",
     lambda X, G, T: ["record", "--surface", "pvc_board", "--out", T / "r.h5", "--calibration", X]),
    ("record --robot ur5 --cell", "toml",
     lambda X, G, T: ["record", "--robot", "ur5", "--cell", X, "--label", "cork", "--out", T / "r.h5"]),
    ("calibrate --robot ur5 --cell", "toml", lambda X, G, T: ["calibrate", "--robot", "ur5", "--cell", X]),
    ("train-friction --classifier", "checkpoint", lambda X, G, T: ["train-friction", "--classifier", X]),
    ("bench physics --friction-map", "friction_map", lambda X, G, T: ["bench", "physics", "--friction-map", X]),
    ("bench shipped-model --checkpoint", "checkpoint", lambda X, G, T: ["bench", "shipped-model", "--checkpoint", X]),
    ("bench paper-tables --data", "dataset", lambda X, G, T: ["bench", "paper-tables", "--data", X]),
    ("bench paper-tables --grid", "toml", lambda X, G, T: ["bench", "paper-tables", "--grid", X]),
    ("bench grid --grid", "toml", lambda X, G, T: ["bench", "grid", "--grid", X]),
    ("bench kerzel --config", "toml", lambda X, G, T: ["bench", "kerzel", "--config", X]),
]

# inputs a case leaves out, and why (said here so that the report can list them)
SKIPPED = {
    # an empty TOML file is a valid, empty document: the cell file then is the template (it would
    # connect to the template's host), a material table refuses it, a train config is all defaults
    ("curl --robot ur5 --cell", "empty"), ("record --robot ur5 --cell", "empty"),
    ("calibrate --robot ur5 --cell", "empty"), ("train --config", "empty"), ("bench kerzel --config", "empty"),
    # a calibration path that is missing or empty is where the simulated cell saves a new one
    ("curl --calibration", "missing"), ("curl --calibration", "empty"),
    ("record --calibration", "missing"), ("record --calibration", "empty"),
    # a folder given to a CSV import is a folder of CSVs: the folder cases are the per-file ones
    ("dataset import csv SOURCE", "folder"), ("dataset import csv --layout long", "folder"),
}


@pytest.mark.parametrize("label,kind,argv", FILE_INPUTS, ids=[f[0] for f in FILE_INPUTS])
def test_every_file_input_refuses_a_corpus_of_bad_files(label, kind, argv, good, tmp_path, capsys, one_parser,
                                                        nothing_runs, monkeypatch):
    monkeypatch.chdir(tmp_path)                      # nothing a case writes lands in the repository
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    corpus = _corpus(tmp_path, good, kind)
    seen = 0
    for what, path in corpus.items():
        if (label, what) in SKIPPED:
            continue
        before, before_good = digest(tmp_path / "corpus"), digest(good)
        code, out, err = run_cli(argv(path, good, scratch), capsys)
        line = last_line(err)
        assert code == 2, (what, err)
        assert "Traceback" not in err, (what, err)
        assert str(path) in line, (what, line)
        assert any(w in line for w in ("expected", "known:", "valid sections", "no such file", "does not exist")), \
            (what, line)
        assert digest(tmp_path / "corpus") == before and digest(good) == before_good, what
        assert not any(scratch.iterdir()), (what, sorted(scratch.iterdir()))      # no output written
        seen += 1
    assert seen >= 5


def test_the_known_tracebacks_of_issue_23_are_one_line(good, tmp_path, capsys, one_parser, nothing_runs):
    long = tmp_path / "long.csv"
    long.write_text("modality,time,value\npressure,0,1\npressure,0.01,2\n")
    code, _, err = run_cli(["dataset", "import", "csv", long, "--layout", "long", "--out", tmp_path / "o.h5"], capsys)
    assert code == 2 and "with the columns recording, modality, value" in last_line(err) and str(long) in last_line(err)
    code, _, err = run_cli(["dataset", "import", "csv", good / "csv", "--rate", "friction=abc",
                            "--out", tmp_path / "o.h5"], capsys)
    assert code == 2 and "argument --rate: 'friction=abc'" in last_line(err)
    for content, why in ((b"{not json", "is not JSON"), (bytes(range(128, 256)), "is not text"), (None, "no such file")):
        labels = tmp_path / "labels.json"
        if content is not None:
            labels.write_bytes(content)
        elif labels.exists():
            labels.unlink()
        code, _, err = run_cli(["dataset", "import", "csv", good / "csv", "--labels", labels,
                                "--out", tmp_path / "o.h5"], capsys)
        assert code == 2 and "argument --labels" in last_line(err) and why in last_line(err)
    code, _, err = run_cli(["curl", "--seed", "-1"], capsys)
    assert code == 2 and last_line(err).endswith("argument --seed: '-1' is negative; expected an integer >= 0")
    assert not (tmp_path / "o.h5").exists()


def test_a_good_csv_import_still_works_after_the_checks(good, tmp_path, capsys):
    from perception.dataset import read_dataset

    code, out, err = run_cli(["dataset", "import", "csv", good / "csv", "--out", tmp_path / "o.h5",
                              "--labels", _labels(tmp_path)], capsys)
    assert code == 0, err
    (rec,) = read_dataset(tmp_path / "o.h5").recordings
    assert rec.category == "stone" and rec.signals["pressure"].rate_hz == pytest.approx(100.0)


def _labels(tmp_path: Path) -> Path:
    p = tmp_path / "labels.json"
    p.write_text('{"wood__oak__1": {"category": "stone", "material": "granite"}}')
    return p
