"""CSV at each modality's own rate: import, validation errors, and the default recipe trains on it."""

import dataclasses

import numpy as np
import pytest

from app.cli import main
from perception.dataset import read_dataset
from perception.importers import ImportError_, import_csv
from perception.training import load_config, train

ACCEL_HZ, PRESSURE_HZ = 2200.0, 100.0


def _write(path, cols: dict[str, np.ndarray]):
    names = list(cols)
    rows = [",".join(names)] + [",".join(f"{cols[n][i]:.9g}" for n in names) for i in range(len(cols[names[0]]))]
    path.write_text("\n".join(rows) + "\n")


def _two_rate_folder(folder, seconds=1.0, takes=4, time_column=True):
    rng = np.random.default_rng(0)
    folder.mkdir(exist_ok=True)
    for ci, cat in enumerate(("wood", "metals")):
        for k in range(takes):
            name = f"{cat}__{cat}_plate__{k + 1}"
            ta = np.arange(int(ACCEL_HZ * seconds)) / ACCEL_HZ
            tp = np.arange(int(PRESSURE_HZ * seconds)) / PRESSURE_HZ
            accel = np.sin(2 * np.pi * (200 + 400 * ci) * ta) + 0.3 * rng.standard_normal(len(ta))
            pressure = 2.0 + ci + 0.1 * np.sin(2 * np.pi * (3 + 5 * ci) * tp) + 0.02 * rng.standard_normal(len(tp))
            _write(folder / f"{name}.accel.csv", {"time": ta, "accel": accel} if time_column else {"accel": accel})
            _write(folder / f"{name}.pressure.csv", {"time": tp, "value": pressure} if time_column else {"value": pressure})
    return folder


def test_one_file_per_modality_keeps_each_rate(tmp_path):
    recs = import_csv(_two_rate_folder(tmp_path / "csv"))
    assert len(recs) == 8
    r = recs[0]
    assert (r.category, r.surface, r.seed) == ("metals", "metals_plate", 1)
    assert r.signals["accel"].rate_hz == pytest.approx(ACCEL_HZ) and r.signals["pressure"].rate_hz == pytest.approx(PRESSURE_HZ)
    assert len(r.signals["accel"].data) == 2200 and len(r.signals["pressure"].data) == 100


def test_without_time_column_the_rate_is_given_or_refused(tmp_path):
    folder = _two_rate_folder(tmp_path / "csv", takes=1, time_column=False)
    with pytest.raises(ImportError_, match="no rate given for 'accel'.*--rate accel=HZ"):
        import_csv(folder)
    recs = import_csv(folder, {"accel": ACCEL_HZ, "pressure": PRESSURE_HZ})
    assert recs[0].signals["pressure"].rate_hz == PRESSURE_HZ
    # a wrong rate makes the modalities disagree on the duration
    with pytest.raises(ImportError_, match="expected the same duration"):
        import_csv(folder, {"accel": ACCEL_HZ, "pressure": 50.0})


def test_irregular_time_and_missing_modality_are_refused_by_name(tmp_path):
    folder = _two_rate_folder(tmp_path / "csv", takes=1)
    p = folder / "wood__wood_plate__1.pressure.csv"
    lines = p.read_text().splitlines()
    lines[10] = "0.5," + lines[10].split(",")[1]
    p.write_text("\n".join(lines))
    with pytest.raises(ImportError_, match=r"wood__wood_plate__1.pressure.csv: time does not increase at row 11"):
        import_csv(folder)
    p.unlink()
    with pytest.raises(ImportError_, match=r"has modalities \['accel'\]; others have \['accel', 'pressure'\]"):
        import_csv(folder)


def test_long_format(tmp_path):
    rows = ["recording,modality,time,value"]
    for name, cat in (("wood__oak__1", 0), ("metals__steel__1", 1)):
        rows += [f"{name},accel,{i / ACCEL_HZ:.9g},{np.sin(i * (1 + cat)):.6g}" for i in range(440)]
        rows += [f"{name},pressure,{i / PRESSURE_HZ:.9g},{1 + cat}" for i in range(20)]
    (tmp_path / "all.csv").write_text("\n".join(rows))
    recs = import_csv(tmp_path / "all.csv")
    assert [r.surface for r in recs] == ["steel", "oak"]
    assert recs[1].signals["pressure"].data.tolist() == [1.0] * 20
    assert recs[1].signals["accel"].rate_hz == pytest.approx(ACCEL_HZ)


def test_default_recipe_trains_on_a_2200_hz_and_a_100_hz_channel(tmp_path, capsys):
    """The default config used to refuse a 100 Hz channel ('3 frames; the TCNN needs >= 15')."""
    folder = _two_rate_folder(tmp_path / "csv", seconds=1.0)
    out = tmp_path / "set.h5"
    assert main(["dataset", "import", "csv", str(folder), "--out", str(out)]) == 0
    ds = read_dataset(out)
    assert ds.rates_hz == pytest.approx({"accel": ACCEL_HZ, "pressure": PRESSURE_HZ})
    cfg = dataclasses.replace(load_config("default"), modalities=["accel", "pressure"], epochs=2, val_fraction=0.0)
    clf = train(ds, cfg, progress=False)
    # 0.36 s crops: 36 frames of each (both at 100 frames/s under framing "auto")
    assert clf.crop_lengths() == {"accel": 36, "pressure": 36}
    p = clf.predict_proba(ds.recordings)
    assert p.shape == (8, 2) and np.allclose(p.sum(1), 1)
