"""The `curlbot` command line.

Each command lives in its own module under `app/commands/` and exposes
`register(subparsers)`; this file only discovers them, so that adding a command never means
editing a shared file. Benchmarks (`curlbot bench NAME`) are discovered the same way from
`app/benches/`.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from reasoning.errors import CurlbotError

import app.commands as _commands

__all__ = ["build_parser", "main"]

DESCRIPTION = """\
curlbot: a UR5 finds a sensing tool by camera, swipes it over an unknown surface, recognises
the material from sound and touch, turns it into friction and restitution, and plays robotic
curling with that physics. PyBullet stands in for the robot unless told otherwise.

main job:  curlbot curl --shot raise
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="curlbot", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(_commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"app.commands.{info.name}")
        if hasattr(module, "register"):      # a command's helper module (real_job) registers nothing
            module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run `curlbot ARGV`; the exit code: 0 done, 2 a bad input (one line on stderr naming it,
    no traceback), 130 interrupted."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:        # argparse refused a value (its message names the flag) or --help
        return exc.code if isinstance(exc.code, int) else 2
    name = " ".join(str(n) for n in (args.command, getattr(args, "action", None), getattr(args, "bench", None)) if n)
    try:
        result = args.func(args)
    except CurlbotError as exc:
        print(f"curlbot {name}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:           # a file the system refused (permissions, disk full, ...): not a bug
        where = f": {exc.filename}" if exc.filename else ""
        print(f"curlbot {name}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"curlbot {name}: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
