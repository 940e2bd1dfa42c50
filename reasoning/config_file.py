"""Reading the TOML files curlbot is configured with (material tables, training configs, grids,
cell files), with one clear `ConfigError` for a file that is missing, a folder, not UTF-8 text or
not valid TOML. It lives in `reasoning/`, the leaf room, so that every room reads its TOML the
same way.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from reasoning.errors import ConfigError

__all__ = ["read_toml"]


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """The TOML document at `path`; `what` names the file in messages ("material table")."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{what} {path} is a folder; expected a TOML file")
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{what} {path} does not exist") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {path} is not text (not UTF-8); expected a TOML file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path} is not valid TOML ({exc}); expected a TOML file") from None
