"""`curlbot generate`: a valid bulk dataset of the catalog, reproducible from its seed."""

from __future__ import annotations

import numpy as np
import pytest

from app.cli import main
from perception.dataset import read_dataset
from robots.sim.surfaces import surfaces_of


def test_generate_writes_a_valid_dataset_of_catalog_and_drawn_materials(tmp_path, capsys):
    out = tmp_path / "sim.h5"
    code = main(["generate", "--out", str(out), "--takes", "1", "--unseen-per-category", "1", "--seed", "3",
                 "--category", "metals", "--no-progress"])
    assert code == 0
    assert "wrote" in capsys.readouterr().out
    ds = read_dataset(out)  # validates every signal, rate and modality
    assert len(ds) == len(surfaces_of("metals")) + 1
    assert ds.modalities == ["friction", "normal", "sound"]  # the XELA-Sound's: no accelerometer
    assert ds.rates_hz == {"sound": 44100.0, "friction": 100.0, "normal": 100.0}
    assert ds.categories == ["metals"]
    drawn = [r for r in ds.recordings if r.material.startswith("unseen_")]
    assert [r.material for r in drawn] == ["unseen_metals_3_0"]
    for r in ds.recordings:
        assert r.source == "bulk"
        # pressed at the policy's 1.0 N = the XELA threshold: the flag says whether the taxel
        # read a touch (38,500 counts, half the threshold's rise), so a take pressed a little
        # lighter, or read low by this swipe's calibration error, still counts as touching
        assert r.contact == (r.extra["xela_normal_counts_max"] > 38500)
        assert r.contact
        # the paper's swipe: 0.3 m at 0.25 m/s with 1.2 m/s^2 ramps lasts 1.41 s (speed +-5 % per take)
        assert r.signals["sound"].duration_s == pytest.approx(1.41, abs=0.15)
        assert 0.3 <= r.force_n <= 2.0  # pressed to ~1 N (+-15 % per take, height and tilt errors)


@pytest.mark.slow
def test_same_seed_same_data_other_seed_other_materials(tmp_path):
    from app.commands.generate import generate_surfaces

    runs = []
    for name in ("a", "b"):
        p = tmp_path / f"{name}.h5"
        assert main(["generate", "--out", str(p), "--takes", "1", "--unseen-per-category", "0", "--category", "glasses",
                     "--seed", "5", "--no-progress"]) == 0
        runs.append(read_dataset(p).recordings)
    a, b = runs
    assert [r.surface for r in a] == [r.surface for r in b]
    for ra, rb in zip(a, b):
        for m in ("sound", "friction", "normal"):
            np.testing.assert_array_equal(ra.signals[m].data, rb.signals[m].data)
    s5, s6 = generate_surfaces(1, 5, ["glasses"])[-1], generate_surfaces(1, 6, ["glasses"])[-1]
    assert s5.name != s6.name and s5.modal_freqs_hz != s6.modal_freqs_hz


def test_bad_arguments_are_refused_clearly(tmp_path, capsys):
    assert main(["generate", "--out", str(tmp_path / "x.h5"), "--takes", "0"]) == 2
    assert "argument --takes: '0' is too small; expected an integer >= 1" in capsys.readouterr().err
    assert main(["generate", "--out", str(tmp_path / "x.h5"), "--category", "cheese"]) == 2
    err = capsys.readouterr().err
    assert "cheese" in err and "metals" in err
    assert not (tmp_path / "x.h5").exists()
