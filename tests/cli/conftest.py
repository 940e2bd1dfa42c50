"""Shared pieces of the command-line suites: run `curlbot` in-process, and make sure a refused
input never starts a simulation or a long job."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from app.cli import main


class Started(AssertionError):
    """Raised by a patched builder: a refused input got as far as building or running something."""


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """`curlbot ARGV` in this process: (exit code, stdout, stderr). argparse's refusals exit
    through SystemExit; the command's own refusals return 2."""
    capsys.readouterr()
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def last_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def digest(path: Path) -> dict:
    """The content hash of a file, or of every file under a folder (name -> sha1)."""
    path = Path(path)
    if path.is_dir():
        return {str(p.relative_to(path)): hashlib.sha1(p.read_bytes()).hexdigest()
                for p in sorted(path.rglob("*")) if p.is_file()}
    return {path.name: hashlib.sha1(path.read_bytes()).hexdigest()} if path.exists() else {}


@pytest.fixture
def one_parser(monkeypatch):
    """`main` reuses one parser (argparse keeps no state between parses): building it for each of
    hundreds of cases would dominate the suite's time."""
    import app.cli

    parser = app.cli.build_parser()
    monkeypatch.setattr(app.cli, "build_parser", lambda: parser)
    return parser


@pytest.fixture
def nothing_runs(monkeypatch):
    """Every way a command starts real work raises `Started`: a PyBullet connection (any
    simulation), the simulated cell, a connection to a real arm, the bulk swipe generator,
    training and cross-validation."""
    import pybullet

    import app.simdata.swipes
    import perception.evaluation
    import perception.training
    import robots.sim.cell

    def started(what):
        def refuse(*args, **kwargs):
            raise Started(f"{what} was called for an input that should have been refused first")
        return refuse

    import app.commands.real_job

    monkeypatch.setattr(pybullet, "connect", started("pybullet.connect"))
    monkeypatch.setattr(app.commands.real_job, "_connect_ur5", started("a connection to a real UR5"))
    monkeypatch.setattr(robots.sim.cell.SimCell, "build", classmethod(lambda cls, *a, **k: started("SimCell.build")()))
    monkeypatch.setattr(app.simdata.swipes, "generate", started("app.simdata.swipes.generate"))
    monkeypatch.setattr(perception.training, "train", started("perception.training.train"))
    monkeypatch.setattr(perception.evaluation, "cross_validate", started("perception.evaluation.cross_validate"))
    yield
