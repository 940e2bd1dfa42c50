"""Material class -> friction and restitution: the editable property table (seed 001, Sec. V-A).

The paper's physics engine "reasons on the physical properties via a look-up table that
describes the relationship between material categories and friction coefficients". Here that
table is `reasoning/materials.toml` (or any TOML file with the same layout, e.g. from
`--materials PATH` or the `CURLBOT_MATERIALS` environment variable), loaded once and validated:
a wrong value raises `ConfigError` naming the class, the key, the value and the valid range.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from reasoning.config_file import read_toml
from reasoning.errors import ConfigError, UnknownNameError

__all__ = [
    "CLASSES",
    "CLASSIFIER_ORDER",
    "DEFAULT_TABLE_PATH",
    "BlockSpec",
    "MaterialProperties",
    "PropertyTable",
    "default_table",
    "load_table",
]

#: The 8 material categories (seed 001, Fig. 4(a); the LMT Haptic Material database's), in the
#: paper's order: the one home of the class list (the surfaces catalog and the shipped classifier
#: take it from here). A trained classifier's outputs come in `CLASSIFIER_ORDER` (the trainer
#: sorts its labels); always map probabilities by `classifier.classes`, never by position.
CLASSES: tuple[str, ...] = (
    "wood", "biodegradable", "polymers", "ceramics", "glasses", "stones", "metals", "composites",
)
#: The order of a trained classifier's outputs: the labels sorted.
CLASSIFIER_ORDER: tuple[str, ...] = tuple(sorted(CLASSES))

DEFAULT_TABLE_PATH = Path(__file__).with_name("materials.toml")

_CLASS_KEYS = {"mu_range", "mu_mean", "mu_spread", "restitution", "source"}
_BLOCK_KEYS = {"material", "mass_kg", "size_m"}


@dataclass(frozen=True)
class MaterialProperties:
    """Physical properties of one material class.

    Attributes:
        name: the class name (one of `CLASSES` or a user-added class).
        mu_mean: mean kinetic friction of the curling block on this surface [-].
        mu_spread: standard deviation of that friction across surfaces of the class [-].
        mu_range: (low, high) typical range [-].
        restitution: block-pair coefficient of restitution for blocks made of this class [-].
        source: where the numbers come from.
    """

    name: str
    mu_mean: float
    mu_spread: float
    mu_range: tuple[float, float]
    restitution: float
    source: str


@dataclass(frozen=True)
class BlockSpec:
    """The curling blocks: material class, mass [kg] and cube edge [m]."""

    material: str
    mass_kg: float
    size_m: float


@dataclass(frozen=True)
class PropertyTable:
    """The loaded table: classes by name, the block spec and the file it came from."""

    classes: dict[str, MaterialProperties]
    block: BlockSpec
    path: Path

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.classes)

    def get(self, name: str) -> MaterialProperties:
        """The properties of class `name`; `UnknownNameError` listing known classes otherwise."""
        try:
            return self.classes[name]
        except KeyError:
            raise UnknownNameError("material class", name, self.names) from None

    @property
    def block_alpha(self) -> float:
        """Block-pair restitution alpha [-] of the table's curling blocks."""
        return self.classes[self.block.material].restitution


def _number(where: str, key: str, value: object, lo: float, hi: float,
            lo_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where}: {key} = {value!r} is not a finite number")
    ok_lo = value > lo if lo_open else value >= lo
    if not (ok_lo and value <= hi):
        bracket = "(" if lo_open else "["
        raise ConfigError(f"{where}: {key} = {value!r} is outside {bracket}{lo}, {hi}]")
    return float(value)


def _parse_class(path: Path, name: str, raw: object) -> MaterialProperties:
    where = f"{path} [classes.{name}]"
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: expected a table, got {raw!r}")
    unknown = set(raw) - _CLASS_KEYS
    if unknown:
        raise ConfigError(f"{where}: unknown keys {sorted(unknown)}; valid: {sorted(_CLASS_KEYS)}")
    missing = _CLASS_KEYS - {"source"} - set(raw)
    if missing:
        raise ConfigError(f"{where}: missing keys {sorted(missing)}")
    rng = raw["mu_range"]
    if not (isinstance(rng, list) and len(rng) == 2):
        raise ConfigError(f"{where}: mu_range = {rng!r} must be [low, high]")
    lo = _number(where, "mu_range[0]", rng[0], 0.0, 2.0, lo_open=True)
    hi = _number(where, "mu_range[1]", rng[1], lo, 2.0)
    mean = _number(where, "mu_mean", raw["mu_mean"], 0.0, 2.0, lo_open=True)
    if not lo <= mean <= hi:
        raise ConfigError(f"{where}: mu_mean = {mean} is outside its own mu_range [{lo}, {hi}]")
    spread = _number(where, "mu_spread", raw["mu_spread"], 0.0, 1.0, lo_open=True)
    alpha = _number(where, "restitution", raw["restitution"], 0.0, 1.0)
    return MaterialProperties(name=name, mu_mean=mean, mu_spread=spread, mu_range=(lo, hi),
                              restitution=alpha, source=str(raw.get("source", "")))


def load_table(path: str | Path | None = None) -> PropertyTable:
    """Load and validate a property table.

    Args:
        path: a TOML file; default `$CURLBOT_MATERIALS` if set, else `reasoning/materials.toml`.

    Raises:
        ConfigError: unreadable file, unknown or missing keys, values out of range, or one of
            the 8 MTCNN classes missing.
    """
    if path is None:
        path = os.environ.get("CURLBOT_MATERIALS") or DEFAULT_TABLE_PATH
    path = Path(path)
    data = read_toml(path, "material table")
    raw_classes = data.get("classes")
    if not isinstance(raw_classes, dict) or not raw_classes:
        raise ConfigError(f"{path}: no [classes.NAME] tables; expected a material table (reasoning/materials.toml)")
    classes = {name: _parse_class(path, name, raw) for name, raw in raw_classes.items()}
    missing = [c for c in CLASSES if c not in classes]
    if missing:
        raise ConfigError(f"{path}: the MTCNN classes {missing} are missing; "
                          f"every one of {list(CLASSES)} needs an entry")
    raw_block = data.get("block", {})
    unknown = set(raw_block) - _BLOCK_KEYS
    if unknown:
        raise ConfigError(f"{path} [block]: unknown keys {sorted(unknown)}; valid: {sorted(_BLOCK_KEYS)}")
    material = raw_block.get("material", "polymers")
    if material not in classes:
        raise ConfigError(f"{path} [block]: material = {material!r} is not a class in the table; "
                          f"known: {', '.join(classes)}")
    block = BlockSpec(
        material=material,
        mass_kg=_number(f"{path} [block]", "mass_kg", raw_block.get("mass_kg", 0.1), 0.0, 100.0,
                        lo_open=True),
        size_m=_number(f"{path} [block]", "size_m", raw_block.get("size_m", 0.04), 0.0, 1.0,
                       lo_open=True),
    )
    return PropertyTable(classes=classes, block=block, path=path)


@lru_cache(maxsize=1)
def default_table() -> PropertyTable:
    """The table at the default location, loaded once."""
    return load_table()
