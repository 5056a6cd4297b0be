"""The `showme` command: one thin subcommand per module, each calling a plain function."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from agent import __version__

# One explicit table: subcommand name -> module exposing `add_arguments(parser)`,
# `run(args) -> int` and a one-line `HELP`. Only the module of the subcommand run is
# imported, so that `showme qsr` does not pay for zenoh, spaCy, Vosk or pybullet.
COMMANDS: dict[str, str] = {
    "qsr": "agent.commands.qsr",
    "learn": "agent.commands.learn",
    "recognize": "agent.commands.recognize",
    "lesson": "agent.commands.lesson",
    "perform": "agent.commands.perform",
    "render": "agent.commands.render",
    "sim": "agent.commands.sim",
    "tracker": "agent.commands.tracker",
    "run": "agent.commands.run",
    "router": "agent.commands.router",
    "secure": "agent.commands.secure",
    "chat": "agent.commands.chat",
    "status": "agent.commands.status",
    "web": "agent.commands.web",
    "transcribe": "agent.commands.transcribe",
    "talk": "agent.commands.talk",
    "listen": "agent.commands.listen",
    "models": "agent.commands.models",
}


class UsageError(Exception):
    """Bad input to a subcommand: printed as one stderr line, exit status 2."""


def seed(text: str) -> int:
    """argparse type of a --seed: a whole number >= 0 (numpy's generators take no other)."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, got {value}")
    return value


def positive(text: str) -> float:
    """argparse type of a number that must be > 0 (a speed, a size)."""
    value = float(text)
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text}")
    return value


def fraction(text: str) -> float:
    """argparse type of a number in [0, 1] (a confidence threshold)."""
    value = float(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must be between 0 and 1, got {text}")
    return value


def _available(only: str | None = None) -> dict[str, object]:
    found = {}
    for name, module_name in COMMANDS.items():
        if only is not None and name != only:
            continue
        try:
            found[name] = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name != module_name:
                raise
    return found


def _named_command(argv: Sequence[str] | None) -> str | None:
    """The subcommand `argv` names (its first word that is not an option), when it is one of COMMANDS."""
    words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
    return words[0] if words and words[0] in COMMANDS else None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with `argv` naming a subcommand, only that one's module is imported (a command
    starts in the time its own imports take: `showme qsr` does not load zenoh, spaCy or pybullet)."""
    parser = argparse.ArgumentParser(prog="showme", description=__doc__)
    parser.add_argument("--version", action="version", version=f"showme {__version__}")
    parser.add_argument("--debug", action="store_true", help="log debug messages to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in _available(_named_command(argv) if argv is not None else None).items():
        p = sub.add_parser(name, help=getattr(module, "HELP", None), description=getattr(module, "HELP", None))
        module.add_arguments(p)
        p.set_defaults(_run=module.run, _prog=f"showme {name}")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    if not getattr(args, "_run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args._run(args) or 0)
    except UsageError as err:
        print(f"{args._prog}: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        # a file the person named cannot be read or written (a folder that does not exist, no
        # permission): one line, as for any bad input; without a file name it is not theirs
        if args.debug or not err.filename:
            raise
        print(f"{args._prog}: {err.filename}: {err.strerror}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
