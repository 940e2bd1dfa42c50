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

__all__ = ["build_parser", "given_flags", "main", "walk_actions"]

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


def walk_actions(parser: argparse.ArgumentParser, path: tuple = ()):
    """(command path, action) of every argument of `parser` and of its subcommands, depth first."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from walk_actions(sub, path + (name,))
        else:
            yield path, action


def given_flags(argv: list[str]) -> set[str]:
    """The destinations of the arguments typed in `argv` (not those left at their defaults, even
    when a typed value equals the default): `argv` parsed again with every default suppressed."""
    parser = build_parser()
    dests = set()
    for _path, action in walk_actions(parser):
        action.default = argparse.SUPPRESS
        dests.add(action.dest)
    return set(vars(parser.parse_args(argv))) & dests


def main(argv: list[str] | None = None) -> int:
    """Run `curlbot ARGV`; the exit code: 0 done, 2 a bad input (one line on stderr naming it,
    no traceback), 130 interrupted."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:        # argparse refused a value (its message names the flag) or --help
        return exc.code if isinstance(exc.code, int) else 2
    args.argv = list(sys.argv[1:] if argv is None else argv)    # as typed: --print-config tells flag from default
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
