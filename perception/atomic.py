"""Write a file so that readers see either the old file or the complete new one, never a part.

`write_atomically(path, write)` calls `write(tmp)` on a temporary file next to `path` (same
file system), flushes it to disk and renames it over `path`; on any error the temporary file is
removed and `path` is left as it was. Used by datasets (HDF5), checkpoints (torch), experiment
grid results (JSON) and camera calibrations, so an interrupted run never leaves a torn file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable

__all__ = ["write_atomically", "write_bytes_atomically"]


def write_atomically(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Let `write(tmp_path)` fill a temporary file, fsync it, then rename it to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_bytes_atomically(path: str | os.PathLike, data: bytes) -> Path:
    """`data` as the whole content of `path`, atomically."""
    return write_atomically(path, lambda tmp: Path(tmp).write_bytes(data))
