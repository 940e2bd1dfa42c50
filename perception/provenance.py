"""What a checkpoint was trained on: the signal model of its data and its materials (issue 14).

Every checkpoint the trainer writes carries `info["provenance"]`:

- `signal_model`: the version of the simulator's signal model that made its training data,
  read from `Recording.extra["signal_model"]` (set on every simulated recording; the
  simulator's current version is `robots.sim.sensors.SIGNAL_MODEL_VERSION`). Recordings without
  the key (real or imported ones) count as `"none"`; data mixing versions records them all,
  comma-separated (`"1,2"`). A checkpoint written before provenance existed reads as `"1"`.
- `fit` and `validation`: one entry per (material, surface) the weights were fitted or
  selected on: material, surface, category, the recordings' sources and, for materials drawn
  by `draw_unseen` (`unseen_<category>_<seed>_<i>`), the draw seed.

`check_signal_model` refuses a checkpoint made on another signal model than the one the caller
expects (perception/ does not import robots/: the caller passes the version in), and
`overlap` lists the evaluation materials that the checkpoint has already met, so no figure can
quietly test on training material. Names are the key: a simulated material keeps its name when
the signal model changes, which is why the version is recorded apart.
"""

from __future__ import annotations

import re
from typing import Any, Iterable, Mapping, Sequence

from perception.errors import CheckpointError
from perception.recording import Recording

__all__ = [
    "SIGNAL_MODEL_KEY",
    "LEGACY_SIGNAL_MODEL",
    "NO_SIGNAL_MODEL",
    "SignalModelError",
    "MaterialOverlapError",
    "signal_model_of",
    "material_entries",
    "training_provenance",
    "provenance_of",
    "overlap",
    "met_in",
    "check_signal_model",
    "refuse_overlap",
]

#: The `Recording.extra` key the simulator sets to its signal model version (a string, e.g. "2").
SIGNAL_MODEL_KEY = "signal_model"
#: What a checkpoint without provenance is taken to be: it predates the version, i.e. model 1.
LEGACY_SIGNAL_MODEL = "1"
#: The signal model of recordings that carry none (real or imported data).
NO_SIGNAL_MODEL = "none"

_DRAWN = re.compile(r"^unseen_(?P<category>.+)_(?P<seed>\d+)_(?P<i>\d+)$")


class SignalModelError(CheckpointError):
    """A checkpoint was trained on recordings of another signal model than the one in use."""


class MaterialOverlapError(CheckpointError):
    """Evaluation recordings are of materials the checkpoint was trained or validated on."""


def signal_model_of(recordings: Iterable[Recording]) -> str:
    """The signal model of a set of recordings: one version, `"none"`, or the versions joined by commas."""
    found = sorted({str(r.extra.get(SIGNAL_MODEL_KEY, NO_SIGNAL_MODEL)) for r in recordings})
    return ",".join(found) if found else NO_SIGNAL_MODEL


def _draw_seed(rec: Recording) -> int | None:
    if rec.extra.get("draw_seed") is not None:
        return int(rec.extra["draw_seed"])
    m = _DRAWN.match(rec.surface)
    return int(m.group("seed")) if m else None


def material_entries(recordings: Iterable[Recording]) -> list[dict[str, Any]]:
    """One entry per (material, surface): material, surface, category, sources, draw seed, recordings."""
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for r in recordings:
        e = out.setdefault((r.material, r.surface), {
            "material": r.material, "surface": r.surface, "category": r.category, "sources": [],
            "draw_seed": _draw_seed(r), "recordings": 0})
        if r.source not in e["sources"]:
            e["sources"].append(r.source)
        e["recordings"] += 1
    return [out[k] for k in sorted(out)]


def training_provenance(fit: Sequence[Recording], validation: Sequence[Recording]) -> dict[str, Any]:
    """The provenance the trainer stores in a checkpoint's `info`."""
    return {"signal_model": signal_model_of(list(fit) + list(validation)),
            "fit": material_entries(fit), "validation": material_entries(validation)}


def provenance_of(source: Any) -> dict[str, Any]:
    """The provenance of a `Classifier`, a checkpoint dict or an `info` dict.

    Old checkpoints (no provenance) read as signal model "1", with the material names their
    `info` had (`fit_materials`, `val_materials`) and nothing else.
    """
    info = getattr(source, "info", None)
    if info is None and isinstance(source, Mapping):
        info = source.get("info", source) if "format" in source else source
    info = dict(info or {})
    if "provenance" in info:
        return info["provenance"]
    legacy = {"signal_model": LEGACY_SIGNAL_MODEL, "legacy": True, "fit": [], "validation": []}
    for key, part in (("fit_materials", "fit"), ("val_materials", "validation")):
        legacy[part] = [{"material": m, "surface": None, "category": None, "sources": [], "draw_seed": None,
                         "recordings": None} for m in info.get(key, [])]
    return legacy


def overlap(provenance: Mapping[str, Any], items: Iterable[Recording | str]) -> list[dict[str, Any]]:
    """The evaluation materials the checkpoint met: one entry per overlapping name.

    `items`: recordings or surface/material names. A recording overlaps when its material or
    its surface is among the checkpoint's fitting or validation materials or surfaces. Each
    entry: name, and where the checkpoint met it (`"fit"` and/or `"validation"`).
    """
    seen: dict[str, set[str]] = {}
    for part in ("fit", "validation"):
        for e in provenance.get(part, []):
            for k in ("material", "surface"):
                if e.get(k):
                    seen.setdefault(str(e[k]), set()).add(part)
    hits: dict[str, set[str]] = {}
    for it in items:
        names = [it] if isinstance(it, str) else [it.material, it.surface]
        for n in names:
            if n in seen:
                hits.setdefault(n, set()).update(seen[n])
    return [{"name": n, "in": sorted(hits[n])} for n in sorted(hits)]


def met_in(name: str, materials: Iterable[str] | None, draws: Mapping[int, int] | None = None) -> bool | None:
    """Whether an artefact met the material `name` in its fitting or calibration: decided by
    `materials` (its complete list) when it has one, else derived from the draws it records
    ({draw seed: materials per category}, `draw_unseen`'s `unseen_<category>_<seed>_<i>` for
    i < count); None when neither tells (a catalog name and no list, or no record at all)."""
    if materials is not None:
        return name in set(materials)
    m = _DRAWN.match(str(name))
    if draws and m:
        n = draws.get(int(m.group("seed")))
        return n is not None and int(m.group("i")) < int(n)
    return None


def check_signal_model(provenance: Mapping[str, Any], expected: str | int | None, where: str = "<checkpoint>",
                       retrain_hint: str = "retrain it on recordings of this signal model") -> None:
    """Raise `SignalModelError` when the checkpoint's signal model is not `expected` (None: no check)."""
    if expected is None:
        return
    got = str(provenance.get("signal_model", LEGACY_SIGNAL_MODEL))
    if got != str(expected):
        made = ("recordings without a signal model (real or imported data)" if got == NO_SIGNAL_MODEL
                else f"signal model {got}")
        raise SignalModelError(f"checkpoint {where} was trained on {made}; this simulator is signal model "
                               f"{expected}; {retrain_hint}")


def refuse_overlap(provenance: Mapping[str, Any], recordings: Sequence[Recording], where: str = "<checkpoint>") -> None:
    """Raise `MaterialOverlapError` naming the materials the checkpoint already met."""
    hits = overlap(provenance, recordings)
    if hits:
        listed = ", ".join(f"{h['name']} ({'+'.join(h['in'])})" for h in hits[:10])
        more = f" and {len(hits) - 10} more" if len(hits) > 10 else ""
        raise MaterialOverlapError(f"checkpoint {where} was trained or validated on {len(hits)} of the evaluation "
                                   f"materials: {listed}{more}; evaluate on materials it never met, or mark them "
                                   "(curlbot evaluate --mark-overlap)")
