"""Importers that turn foreign recordings into `Recording`s (seed 001, Sec. IV-A).

- `import_wav_folder`: a folder of WAV files, labels from a mapping (file stem -> category, or a
  callable) or from the file names. `lmt108_labels` parses LMT108 names:
  `<G#><Texture>_Sound_Movement_train<k>.wav`; group G1..G9 -> category; the texture name
  minus a `VersionN` suffix is the material (another patch of the same material).
- `import_lmt108`: the LMT108 database layout: `SoundScans/**.wav`, `AccelScansComponents/**`
  with the X/Y/Z axes combined into one signal by DFT321 (Landin et al. 2010, used by the
  paper for LMTHM acceleration), `FricScans/**` (friction force). Text files hold one sample
  per line. Rates are arguments (LMT defaults below) because the text files do not carry them.
- `import_csv`: CSV in three layouts: one file per recording with a column per modality
  ("wide", one rate), one file per modality per recording (`<name>.<modality>.csv`, each
  modality at its own rate, from a time column or given) or one long table
  (`recording, modality, time, value`); lengths and rates validated, labels from a mapping or
  the name `<category>__<surface>[__<take>]`.

Nothing here resamples: signals keep their native rate, and the dataset refuses mixed rates.
"""

from __future__ import annotations

import csv
import re
import warnings
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
from scipy.io import wavfile

from perception.recording import MODALITIES, Recording, RecordingError, Signal

__all__ = [
    "LMT108_GROUPS",
    "label_entry",
    "lmt108_labels",
    "read_wav",
    "dft321",
    "import_wav_folder",
    "import_lmt108",
    "import_csv",
    "CSV_LAYOUTS",
    "IMPORT_KINDS",
]

#: Source layouts `curlbot dataset import` reads: a WAV folder, the LMT108 subset, CSV files.
IMPORT_KINDS = ("wav", "lmt108", "csv")

#: LMT108 group prefix -> category (Strese et al., LMT108 texture database; the subset README).
LMT108_GROUPS: dict[str, str] = {
    "G1": "meshes", "G2": "stones", "G3": "glossy", "G4": "wood", "G5": "rubbers",
    "G6": "fibres", "G7": "foams", "G8": "foils_papers", "G9": "textiles",
}

#: Sample rates of the LMT108 recordings [Hz]: sound 44.1 kHz (the WAV header says so); the
#: accelerometer and friction rates are the Texplorer's 10 kHz (Strese et al., IEEE ToH 2017);
#: override when a release differs.
LMT108_ACCEL_RATE_HZ = 10000.0
LMT108_FRIC_RATE_HZ = 10000.0

_VERSION = re.compile(r"Version\d+$")


class ImportError_(RecordingError):
    """A file could not be imported; the message names the file and what was wrong."""


def lmt108_labels(stem: str) -> dict:
    """{'surface', 'material', 'category', 'group', 'take'} from an LMT108 file stem."""
    m = re.match(r"^(G\d)([A-Za-z0-9]+?)(?:_.*?)?(?:_(?:train|test)(\d+))?$", stem)
    if not m:
        raise ImportError_(f"file {stem!r}: not an LMT108 name; expected <G#><Texture>_..._train<k>")
    group, texture, take = m.group(1), m.group(2), m.group(3)
    # texture runs to the first underscore
    texture = stem[len(group):].split("_", 1)[0]
    if group not in LMT108_GROUPS:
        raise ImportError_(f"file {stem!r}: group {group!r} unknown; expected one of {sorted(LMT108_GROUPS)}")
    return {"surface": texture, "material": _VERSION.sub("", texture), "category": LMT108_GROUPS[group],
            "group": group, "take": None if take is None else int(take)}


def read_wav(path: str | Path) -> tuple[np.ndarray, float]:
    """Samples scaled to [-1, 1] (integer PCM) and the rate [Hz]; stereo is refused, not mixed down."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", wavfile.WavFileWarning)     # a truncated file: refused, not cut short
            rate, data = wavfile.read(str(path))
    except Exception as exc:          # scipy's parser fails on foreign bytes in many ways (even UnboundLocalError)
        raise ImportError_(f"file {path}: not a readable WAV ({type(exc).__name__}: {exc}); expected a PCM "
                           "WAV file") from None
    if data.ndim != 1:
        raise ImportError_(f"file {path}: {data.shape[1]} channels; expected a mono WAV")
    if np.issubdtype(data.dtype, np.integer):
        data = data.astype(np.float64) / float(np.iinfo(data.dtype).max)
    return data.astype(np.float64), float(rate)


def dft321(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Combine three acceleration axes into one signal preserving the spectral energy (DFT321).

    |A(f)| = sqrt(|X|^2 + |Y|^2 + |Z|^2), phase of X + Y + Z, inverse real FFT (Landin,
    Romano, McMahan, Kuchenbecker, EuroHaptics 2010).
    """
    x, y, z = (np.asarray(a, dtype=np.float64) for a in (x, y, z))
    if not (len(x) == len(y) == len(z)):
        raise ImportError_(f"DFT321: axis lengths {len(x)}, {len(y)}, {len(z)}; expected equal lengths")
    fx, fy, fz = np.fft.rfft(x), np.fft.rfft(y), np.fft.rfft(z)
    mag = np.sqrt(np.abs(fx) ** 2 + np.abs(fy) ** 2 + np.abs(fz) ** 2)
    phase = np.angle(fx + fy + fz)
    return np.fft.irfft(mag * np.exp(1j * phase), n=len(x))


def label_entry(stem: str, value) -> dict:
    """One entry of a labels mapping: a category name, or {surface, category, material} strings
    (the surface defaults to the file stem)."""
    if isinstance(value, str):
        return {"surface": stem, "category": value}
    fields = ("surface", "category", "material")
    if not (isinstance(value, Mapping) and all(isinstance(value.get(k, ""), str) for k in fields)):
        raise ImportError_(f"label of {stem!r} is {value!r}; expected a category name or an object "
                           '{"surface": ..., "category": ..., "material": ...} of strings')
    return {"surface": stem, **value}


def _labels(stem: str, labels) -> dict:
    if labels is None or labels == "lmt108":
        return lmt108_labels(stem)
    if callable(labels):
        return dict(labels(stem))
    if stem in labels:
        return label_entry(stem, labels[stem])
    raise ImportError_(f"file {stem!r}: no label in the mapping; mapping has {len(labels)} entries "
                       f"(e.g. {sorted(labels)[:3]})")


def import_wav_folder(folder: str | Path, labels: Mapping | Callable | str | None = "lmt108",
                      modality: str = "sound", pattern: str = "*.wav", source: str | None = None) -> list[Recording]:
    """One `Recording` per WAV file in `folder` (sorted by name)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ImportError_(f"folder {folder}: does not exist; expected a folder of WAV files")
    files = sorted(folder.glob(pattern))
    if not files:
        raise ImportError_(f"folder {folder}: no files match {pattern!r}; expected a folder of WAV files")
    out = []
    for p in files:
        data, rate = read_wav(p)
        lab = _labels(p.stem, labels)
        extra = {k: v for k, v in lab.items() if k not in ("surface", "category")}
        extra["file"] = p.name
        rec = Recording(signals={modality: Signal(data, rate, MODALITIES.get(modality, ""))},
                        surface=lab["surface"], category=lab.get("category"), tool="lmt108-texplorer"
                        if labels in (None, "lmt108") else "unknown", seed=lab.get("take"),
                        source=source or f"wav:{folder.name}", extra=extra)
        rec.validate()
        out.append(rec)
    return out


def _read_txt(path: Path) -> np.ndarray:
    try:
        data = np.loadtxt(path, dtype=np.float64, ndmin=1)
    except ValueError as exc:
        raise ImportError_(f"file {path}: not one number per line ({exc})") from None
    return data.reshape(-1)


def _key(stem: str) -> tuple[str, str]:
    lab = lmt108_labels(stem)
    m = re.search(r"(train|test)(\d+)$", stem)
    return lab["group"] + lab["surface"], (m.group(0) if m else "")


def import_lmt108(root: str | Path, accel_rate_hz: float = LMT108_ACCEL_RATE_HZ,
                  fric_rate_hz: float = LMT108_FRIC_RATE_HZ, movement_only: bool = True) -> list[Recording]:
    """Recordings from the LMT108 database layout under `root`.

    Matched by (texture, take) across `SoundScans` (WAV), `AccelScansComponents` (three text
    files per take whose names carry `_X_`, `_Y_`, `_Z_` (or end in X/Y/Z), combined by DFT321)
    and `FricScans` (text). A take must have every modality found anywhere, else it is refused.
    """
    root = Path(root)
    if not root.is_dir():
        raise ImportError_(f"folder {root}: does not exist; expected the LMT108 database root")
    takes: dict[tuple[str, str], dict] = {}
    for p in sorted((root / "SoundScans").rglob("*.wav")) if (root / "SoundScans").is_dir() else []:
        if movement_only and "Tapping" in p.stem:
            continue
        data, rate = read_wav(p)
        takes.setdefault(_key(p.stem), {})["sound"] = Signal(data, rate, "Pa")
    axes: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    for p in sorted((root / "AccelScansComponents").rglob("*.txt")) if (root / "AccelScansComponents").is_dir() else []:
        if movement_only and "Tapping" in p.stem:
            continue
        m = re.search(r"_([XYZ])(?:_|$)", p.stem) or re.search(r"([XYZ])$", p.stem.split("_")[-2] if "_" in p.stem else "")
        if not m:
            raise ImportError_(f"file {p}: cannot tell the axis; expected _X_, _Y_ or _Z_ in the name")
        stem = re.sub(r"_[XYZ](?=_|$)", "", p.stem)
        axes.setdefault(_key(stem), {})[m.group(1)] = _read_txt(p)
    for k, ax in axes.items():
        if set(ax) != {"X", "Y", "Z"}:
            raise ImportError_(f"LMT108 {k[0]} {k[1]}: acceleration axes {sorted(ax)}; expected X, Y and Z")
        n = min(len(v) for v in ax.values())
        takes.setdefault(k, {})["accel"] = Signal(dft321(ax["X"][:n], ax["Y"][:n], ax["Z"][:n]), accel_rate_hz, "m/s^2")
    for p in sorted((root / "FricScans").rglob("*.txt")) if (root / "FricScans").is_dir() else []:
        if movement_only and "Tapping" in p.stem:
            continue
        takes.setdefault(_key(p.stem), {})["friction"] = Signal(_read_txt(p), fric_rate_hz, "N")
    if not takes:
        raise ImportError_(f"folder {root}: no SoundScans/AccelScansComponents/FricScans files found; expected "
                           "the LMT108 folder layout")
    mods = sorted({m for t in takes.values() for m in t})
    out = []
    for (tex, take), sigs in sorted(takes.items()):
        if sorted(sigs) != mods:
            raise ImportError_(f"LMT108 {tex} {take}: has modalities {sorted(sigs)}; other takes have {mods}")
        lab = lmt108_labels(tex + ("_" + take if take else ""))
        rec = Recording(signals=sigs, surface=lab["surface"], category=lab["category"], tool="lmt108-texplorer",
                        seed=lab["take"], source=f"lmt108:{root.name}",
                        extra={"material": lab["material"], "group": lab["group"], "take": take})
        rec.validate()
        out.append(rec)
    return out


CSV_LAYOUTS = ("auto", "wide", "per-modality", "long")
_TIME_COLUMNS = ("time", "time_s", "t", "timestamp", "timestamp_s")
#: relative spread of sample intervals [-] above which a time column is not one sample rate
RATE_TOLERANCE = 0.01
#: modalities of one recording may differ in duration by this much [s] (one slow sample at 100 Hz)
#: plus 1 % of the duration, before the import refuses them as not recorded together
DURATION_TOLERANCE_S = 0.02


def _csv_rows(p: Path) -> list[list[str]]:
    """The non-blank rows of a CSV file; a file that is not UTF-8 text or not CSV is refused."""
    try:
        with open(p, newline="", encoding="utf-8") as fh:
            return [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except UnicodeDecodeError:
        raise ImportError_(f"file {p}: not text (not UTF-8); expected a CSV table") from None
    except csv.Error as exc:
        raise ImportError_(f"file {p}: not a CSV table ({exc})") from None


def _read_table(p: Path) -> tuple[list[str], np.ndarray]:
    rows = _csv_rows(p)
    if len(rows) < 2:
        raise ImportError_(f"file {p}: {len(rows)} rows; expected a header and samples")
    header = [h.strip() for h in rows[0]]
    try:
        arr = np.array([[float(v) for v in r] for r in rows[1:]], dtype=np.float64)
    except ValueError as exc:
        raise ImportError_(f"file {p}: non-numeric sample ({exc}); expected a header row, then numbers") from None
    if arr.ndim != 2 or arr.shape[1] != len(header):
        raise ImportError_(f"file {p}: rows of unequal length or not {len(header)} columns as the header {header}")
    return header, arr


def _rate_from_time(t: np.ndarray, where: str) -> float:
    """The sample rate [Hz] of a time column [s]; refuses non-increasing or irregular times."""
    if len(t) < 2:
        raise ImportError_(f"{where}: {len(t)} time stamps; expected at least 2 to tell the rate")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise ImportError_(f"{where}: time does not increase at row {k + 2} ({t[k]} -> {t[k + 1]} s); "
                           "expected strictly increasing seconds")
    med = float(np.median(dt))
    spread = float(np.max(np.abs(dt - med)) / med)
    if spread > RATE_TOLERANCE:
        raise ImportError_(f"{where}: sample intervals vary by {100 * spread:.1f} % (median {med:.6g} s); expected one "
                           f"rate (within {100 * RATE_TOLERANCE:.0f} %); resample it before importing")
    return 1.0 / med


def _label_of_name(name: str, labels, where: str) -> dict:
    if labels is None:
        parts = name.split("__")
        if len(parts) < 2:
            raise ImportError_(f"{where}: name {name!r} has no labels; expected <category>__<surface>[__<take>] "
                               "or a --labels mapping")
        try:
            take = int(parts[2]) if len(parts) > 2 else None
        except ValueError:
            raise ImportError_(f"{where}: take {parts[2]!r} is not an integer") from None
        return {"category": parts[0], "surface": parts[1], "take": take}
    return _labels(name, labels)


def _signal(values: np.ndarray, time: np.ndarray | None, modality: str, rates_hz: Mapping[str, float],
            where: str) -> Signal:
    if time is not None:
        rate = _rate_from_time(time, where)
        if modality in rates_hz and abs(rate / float(rates_hz[modality]) - 1) > RATE_TOLERANCE:
            raise ImportError_(f"{where}: the time column says {rate:.6g} Hz; --rate says {rates_hz[modality]} Hz")
    elif modality in rates_hz:
        rate = float(rates_hz[modality])
    else:
        raise ImportError_(f"{where}: no time column ({'/'.join(_TIME_COLUMNS)}) and no rate given for {modality!r}; "
                           f"add a time column [s] or --rate {modality}=HZ")
    return Signal(values, float(rate), MODALITIES.get(modality, ""))


def _recording(name: str, sigs: dict[str, Signal], labels, source: str, where: str) -> Recording:
    durations = {m: s.duration_s for m, s in sigs.items()}
    lo, hi = min(durations.values()), max(durations.values())
    if hi - lo > DURATION_TOLERANCE_S + 0.01 * hi:
        raise ImportError_(f"{where}: modalities last {', '.join(f'{m} {d:.3f} s' for m, d in sorted(durations.items()))}"
                           f"; expected the same duration (within {DURATION_TOLERANCE_S} s + 1 %): wrong rate or a "
                           "truncated file?")
    lab = _label_of_name(name, labels, where)
    rec = Recording(signals=sigs, surface=lab["surface"], category=lab.get("category"), seed=lab.get("take"),
                    source=source, extra={k: v for k, v in lab.items() if k not in ("surface", "category", "take")})
    rec.validate()
    return rec


def _same_rates(recs: list[Recording], where: str) -> None:
    first: dict[str, tuple[float, str]] = {}
    for r in recs:
        for m, sgl in r.signals.items():
            if m not in first:
                first[m] = (sgl.rate_hz, r.name)
            elif abs(sgl.rate_hz / first[m][0] - 1) > RATE_TOLERANCE:
                raise ImportError_(f"{where}: modality {m!r} at {sgl.rate_hz:.6g} Hz in {r.name} but {first[m][0]:.6g} Hz "
                                   f"in {first[m][1]}; a dataset holds one rate per modality")
            else:  # round-off of a time column: one rate per modality in the dataset
                r.signals[m] = Signal(sgl.data, first[m][0], sgl.unit)
    mods = {m for r in recs for m in r.signals}
    for r in recs:
        if set(r.signals) != mods:
            raise ImportError_(f"{where}: recording {r.name} has modalities {sorted(r.signals)}; others have "
                               f"{sorted(mods)}")


def import_csv(folder: str | Path, rates_hz: Mapping[str, float] | None = None,
               labels: Mapping | Callable | str | None = None, pattern: str = "*.csv",
               layout: str = "auto") -> list[Recording]:
    """Recordings from CSV files, in one of three layouts (`layout`, "auto" tells them apart):

    - "wide": one file per recording, a header naming modalities, one row per sample; every
      modality at the same rate, given in `rates_hz` [Hz] (a `time` column may give it instead);
    - "per-modality": one file per modality per recording, `<name>.<modality>.csv`, each with a
      value column (named after the modality, `value`, or the only column) and either a time
      column [s] (`time`, `time_s`, `t`, ...) or a rate in `rates_hz`: each modality at its own
      rate (a 2.2 kHz vibration and a 100 Hz pressure of one swipe);
    - "long": one file, columns `recording`, `modality`, `value` and `time` [s] (or a rate in
      `rates_hz`), rows of all recordings and modalities in any order of recordings.

    Names `<category>__<surface>[__<take>]` give the labels unless `labels` maps name -> label
    (as `import_wav_folder`). Validated: regular time stamps (within 1 %), the same duration for
    every modality of a recording (within 0.02 s + 1 %), one rate per modality across
    recordings, the same modalities in every recording; each refusal names the file and values.
    """
    folder = Path(folder)
    rates_hz = dict(rates_hz or {})
    if layout not in CSV_LAYOUTS:
        raise ImportError_(f"CSV layout {layout!r}; expected one of {CSV_LAYOUTS}")
    files = sorted(folder.glob(pattern)) if folder.is_dir() else ([folder] if folder.is_file() else [])
    if not files:
        raise ImportError_(f"{folder}: no CSV files match {pattern!r}; expected a CSV file or a folder of them")
    if layout == "auto":
        header = [h.strip() for h in next(iter(_csv_rows(files[0])), [])]
        if {"recording", "modality", "value"} <= set(header):
            layout = "long"
        elif all(len(p.name.split(".")) >= 3 for p in files):
            layout = "per-modality"
        else:
            layout = "wide"
    if layout == "long":
        out = []
        for p in files:
            out += _import_long(p, rates_hz, labels)
    elif layout == "per-modality":
        out = _import_per_modality(files, rates_hz, labels)
    else:
        out = [_import_wide(p, rates_hz, labels) for p in files]
    if not out:
        raise ImportError_(f"{folder}: the CSV files hold no samples; expected a header and rows of numbers")
    _same_rates(out, str(folder))
    return out


def _import_wide(p: Path, rates_hz: Mapping[str, float], labels) -> Recording:
    header, arr = _read_table(p)
    tcol = next((c for c in header if c in _TIME_COLUMNS), None)
    wanted = [m for m in rates_hz] if rates_hz else [c for c in header if c != tcol]
    missing = [m for m in wanted if m not in header]
    if missing:
        raise ImportError_(f"file {p}: missing columns {missing}; header is {header}")
    if not wanted:
        raise ImportError_(f"file {p}: no modality columns; header is {header}")
    t = arr[:, header.index(tcol)] if tcol else None
    sigs = {m: _signal(arr[:, header.index(m)], t, m, rates_hz, f"file {p}") for m in wanted}
    return _recording(p.stem, sigs, labels, f"csv:{p.name}", f"file {p}")


def _value_column(header: list[str], modality: str, where: str) -> str:
    others = [c for c in header if c not in _TIME_COLUMNS]
    for c in (modality, "value"):
        if c in others:
            return c
    if len(others) == 1:
        return others[0]
    raise ImportError_(f"{where}: cannot tell the value column among {others}; name it {modality!r} or 'value'")


def _import_per_modality(files: list[Path], rates_hz: Mapping[str, float], labels) -> list[Recording]:
    groups: dict[str, dict[str, Signal]] = {}
    for p in files:
        parts = p.name.split(".")
        if len(parts) < 3:
            raise ImportError_(f"file {p}: expected <name>.<modality>.csv")
        name, modality = ".".join(parts[:-2]), parts[-2]
        header, arr = _read_table(p)
        tcol = next((c for c in header if c in _TIME_COLUMNS), None)
        col = _value_column(header, modality, f"file {p}")
        t = arr[:, header.index(tcol)] if tcol else None
        if modality in groups.get(name, {}):
            raise ImportError_(f"file {p}: a second {modality!r} file for recording {name!r}")
        groups.setdefault(name, {})[modality] = _signal(arr[:, header.index(col)], t, modality, rates_hz, f"file {p}")
    return [_recording(name, sigs, labels, f"csv:{name}", f"recording {name!r} ({', '.join(sorted(sigs))} files)")
            for name, sigs in sorted(groups.items())]


LONG_COLUMNS = ("recording", "modality", "value")


def _import_long(p: Path, rates_hz: Mapping[str, float], labels) -> list[Recording]:
    table = _csv_rows(p)
    header = [h.strip() for h in (table[0] if table else [])]
    missing = [c for c in LONG_COLUMNS if c not in header]
    if missing:
        raise ImportError_(f"file {p}: missing columns {missing} (header {header}); expected a long table "
                           "(--layout long) with the columns recording, modality, value (and time)")
    tcol = next((c for c in header if c in _TIME_COLUMNS), None)
    rows: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for k, cells in enumerate(table[1:], start=2):
        if len(cells) != len(header):
            raise ImportError_(f"file {p}, row {k}: {len(cells)} cells; expected {len(header)} as the header {header}")
        row = dict(zip(header, cells))
        key = (row["recording"].strip(), row["modality"].strip())
        try:
            t = float(row[tcol]) if tcol else float(len(rows.get(key, [])))
            v = float(row["value"])
        except ValueError as exc:
            raise ImportError_(f"file {p}, row {k}: non-numeric time/value ({exc})") from None
        rows.setdefault(key, []).append((t, v))
    groups: dict[str, dict[str, Signal]] = {}
    for (name, modality), tv in sorted(rows.items()):
        arr = np.array(tv, dtype=np.float64)
        where = f"file {p}, recording {name!r}, modality {modality!r}"
        groups.setdefault(name, {})[modality] = _signal(arr[:, 1], arr[:, 0] if tcol else None, modality, rates_hz, where)
    return [_recording(name, sigs, labels, f"csv:{p.name}:{name}", f"file {p}, recording {name!r}")
            for name, sigs in sorted(groups.items())]
