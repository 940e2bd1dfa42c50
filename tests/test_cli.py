"""The command line: discovery of commands and clear errors."""

import pytest

from app.cli import build_parser, main


def test_every_command_has_help(capsys):
    parser = build_parser()
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "curl" in out and "bench" in out


def test_unknown_command_is_refused(capsys):
    assert main(["no-such-command"]) == 2
    assert "invalid choice" in capsys.readouterr().err
