"""Write output files safely: a user's file is never replaced, a reader never sees a torn one.

The rule every curlbot output follows (the command line checks it when it parses a path, with
`app.argtypes.output_file`, and the writers check it again when they write):

* a path may name nothing yet, an empty file, or a file **recognisably of the output's own
  format** (`FileKind`: a PNG / MP4 / GIF by its magic bytes, a curlbot HDF5 dataset by its
  `format` attribute, a torch checkpoint by its zip layout, a curlbot JSON by its keys, a
  curlbot Markdown report by its title line). Anything else -- another format, a folder where
  a file is expected -- is refused with one line (`OutputFileError`) naming the path, what it
  is, and what was expected, and the file is left as it was;
* the new content goes to a temporary file next to `path` (same file system), is flushed to
  disk and renamed over `path` (`os.replace`); on any error the temporary file is removed and
  `path` is left as it was.

`write_atomically(path, write, kind)` does both. Used by datasets (HDF5), checkpoints (torch),
experiment grid results (JSON), camera calibrations, friction maps, plots and videos.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from reasoning.errors import OutputFileError

__all__ = [
    "FileKind", "check_replaceable", "check_output_dir", "json_kind", "write_atomically",
    "write_bytes_atomically", "write_text_atomically", "save_figure_png",
    "any_of", "PNG", "MP4", "GIF", "WAV", "HDF5_DATASET", "TORCH_CHECKPOINT", "CAMERA_CALIBRATION",
    "FRICTION_MAP", "CHECKPOINT_METADATA", "METRICS_JSON", "PAPER_TABLES_MARKDOWN",
]


@dataclass(frozen=True)
class FileKind:
    """An output format: `what` it is, in words for a message, and `recognise(path)`, true
    when an existing file is one (then curlbot may replace it)."""

    what: str
    recognise: Callable[[Path], bool]


def _head(path: Path, n: int) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(n)


def _magic(what: str, *prefixes: bytes, at: int = 0) -> FileKind:
    n = at + max(len(p) for p in prefixes)
    return FileKind(what, lambda p: any(_head(p, n)[at:].startswith(x) for x in prefixes))


def any_of(*kinds: FileKind) -> FileKind:
    """A file of any of `kinds` (an input that may be, e.g., a WAV file or an HDF5 dataset)."""
    return FileKind(" or ".join(k.what for k in kinds), lambda p: any(k.recognise(p) for k in kinds))


def json_kind(what: str, keys: tuple[str, ...]) -> FileKind:
    """A JSON object holding all of `keys` (how a curlbot JSON report is told from another)."""
    def recognise(path: Path) -> bool:
        try:
            doc = json.loads(path.read_bytes())
        except (ValueError, UnicodeDecodeError):
            return False
        return isinstance(doc, dict) and all(k in doc for k in keys)
    return FileKind(what, recognise)


def _is_hdf5_dataset(path: Path) -> bool:
    if _head(path, 8) != b"\x89HDF\r\n\x1a\n":
        return False
    import h5py

    from perception.dataset import FORMAT_NAME
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == FORMAT_NAME
    except OSError:
        return False


def _is_torch_checkpoint(path: Path) -> bool:
    # torch.save writes a zip whose entries sit under one folder, with the pickle at <folder>/data.pkl
    try:
        with zipfile.ZipFile(path) as z:
            return any(n.endswith("/data.pkl") for n in z.namelist())
    except (zipfile.BadZipFile, OSError):
        return False


def _first_line_is(what: str, line: str) -> FileKind:
    def recognise(path: Path) -> bool:
        return _head(path, len(line.encode()) + 1).decode(errors="replace").rstrip("\n") == line
    return FileKind(what, recognise)


PNG = _magic("a PNG image", b"\x89PNG\r\n\x1a\n")
GIF = _magic("a GIF image", b"GIF87a", b"GIF89a")
MP4 = _magic("an MP4 video", b"ftyp", at=4)
WAV = FileKind("a WAV file", lambda p: _head(p, 12)[:4] == b"RIFF" and _head(p, 12)[8:12] == b"WAVE")
HDF5_DATASET = FileKind("a curlbot HDF5 dataset (written by curlbot: dataset import, generate, record, explore)",
                        _is_hdf5_dataset)
TORCH_CHECKPOINT = FileKind("a torch checkpoint (written by curlbot train / train-force)", _is_torch_checkpoint)
CAMERA_CALIBRATION = json_kind("a camera calibration JSON written by curlbot (curlbot calibrate)",
                               ("format", "K", "dist", "fingerprint", "T_base_cam"))
FRICTION_MAP = json_kind("a friction map JSON written by curlbot train-friction",
                         ("format", "model", "probe", "provenance"))
CHECKPOINT_METADATA = json_kind("a checkpoint's metadata JSON written by curlbot", ("checkpoint",))
METRICS_JSON = json_kind("a metrics JSON written by curlbot evaluate", ("classes", "confusion"))
#: `perception.paper_tables.to_markdown`'s first line
PAPER_TABLES_MARKDOWN = _first_line_is("a Markdown report written by curlbot bench paper_tables",
                                       "# Seed 001 comparison (Tables II-V analogs)")


def check_replaceable(path: str | os.PathLike, kind: FileKind) -> Path:
    """`path` if curlbot may write `kind` there (nothing there, an empty file, or a file of
    `kind`); else `OutputFileError` naming the path, what it is and what was expected."""
    path = Path(path)
    if path.is_dir():
        raise OutputFileError(f"{path} is a folder; expected a file path for {kind.what}")
    if not path.exists():
        if path.parent.exists() and not path.parent.is_dir():
            raise OutputFileError(f"{path}: its parent {path.parent} is a file, not a folder")
        return path
    try:
        empty = path.stat().st_size == 0
        ours = empty or kind.recognise(path)
    except OSError as exc:
        raise OutputFileError(f"{path} exists and cannot be read ({exc.strerror}); expected {kind.what} "
                              "to replace") from None
    if not ours:
        raise OutputFileError(f"{path} exists and is not {kind.what}: refusing to replace it; expected a new "
                              f"path or {kind.what}")
    return path


def check_output_dir(path: str | os.PathLike, contents: dict[str, FileKind] | None = None) -> Path:
    """`path` as an output folder: refused when it is a file, or when one of the files curlbot
    will write into it (`contents`: name -> kind) is there and not of its kind."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputFileError(f"{path} is a file; expected a folder for the outputs")
    for name, kind in (contents or {}).items():
        check_replaceable(path / name, kind)
    return path


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: read once at import: os.umask can only be read by setting it, which is not thread-safe
_UMASK = _read_umask()


def write_atomically(path: str | os.PathLike, write: Callable[[str], None], kind: FileKind | None = None,
                     suffix: str | None = None) -> Path:
    """Let `write(tmp_path)` fill a temporary file, fsync it, then rename it to `path`. With
    `kind`, an existing `path` that is not of that kind is refused first (`check_replaceable`).
    The temporary file ends with `suffix` (default: `path`'s), for writers that pick their
    format from the name (OpenCV's video writer)."""
    path = Path(path)
    if kind is not None:
        check_replaceable(path, kind)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix if suffix is None else suffix}",
                               dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)            # mkstemp's 0600 would outlive the rename
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_bytes_atomically(path: str | os.PathLike, data: bytes, kind: FileKind | None = None) -> Path:
    """`data` as the whole content of `path`, atomically (refused over a file not of `kind`)."""
    return write_atomically(path, lambda tmp: Path(tmp).write_bytes(data), kind)


def write_text_atomically(path: str | os.PathLike, text: str, kind: FileKind | None = None) -> Path:
    """`text` (UTF-8) as the whole content of `path`, atomically (refused over a file not of `kind`)."""
    return write_bytes_atomically(path, text.encode(), kind)


def save_figure_png(fig, path: str | os.PathLike, dpi: int = 120) -> Path:
    """A matplotlib figure as a PNG at `path`, atomically (refused over a file that is not a PNG)."""
    return write_atomically(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi), PNG)
