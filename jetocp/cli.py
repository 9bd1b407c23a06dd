"""The `jetocp` command line. Exit codes (docs/cli.md, from jetocp/docgen.py): 0 ok, 1 validate
found an unexplained difference, 2 bad input, 3 solver/integrator failure, 130/143 SIGINT/SIGTERM.

Each sub-command lives in ``jetocp/commands/<name>.py`` and defines ``add_parser(subparsers)``
(which sets ``func`` via ``set_defaults``), so commands are added without touching this file's
logic: list them in ``COMMANDS``.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from .errors import InputError, JetocpError, SolverError

COMMANDS = ["steady", "sweep", "size", "run", "validate", "batch", "optimise", "list", "show"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own exit code is 2 already
        self.exit(2, f"jetocp: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="jetocp", description="Model, simulate, control and optimise an "
                     "AUV-fed water jetpack. Exit codes: 0 ok, 1 validate found an unexplained "
                     "difference, 2 bad input, 3 solver failure, 130/143 interrupted by "
                     "SIGINT/SIGTERM (docs/cli.md).")
    from . import __version__
    parser.add_argument("--version", action="version", version=f"jetocp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name == f"{__package__}.commands.{name}":
                continue  # command not part of this build yet
            raise
        mod.add_parser(sub)
    return parser


def add_set_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a parameter, e.g. --set jetpack.m_dry=90 (angles: "
                        "jetpack.psi_deg=20); repeatable")


def add_scenario_args(p: argparse.ArgumentParser, kinds: str,
                      figures: str = "skip the PNG figures", example: str = "") -> None:
    """The arguments every scenario command shares: SCENARIO, --out, --no-figures, --set."""
    p.add_argument("scenario", help=f"scenario TOML file (kind = {kinds}) or the name of a "
                                    f"bundled one (see `jetocp list`){example}")
    p.add_argument("--out", default=None, help="output directory (default results/<scenario>)")
    p.add_argument("--no-figures", action="store_true", help=figures)
    add_set_option(p)


def _resolve_scenario_argument(args: argparse.Namespace) -> None:
    """Every command's SCENARIO (run, sweep, size, optimise, batch, show) is a path or a bundled
    name: resolved once here, so each command reads a file. A path the user typed is kept as
    typed (messages quote it)."""
    from pathlib import Path

    from .scenario import find_scenario
    found = find_scenario(args.scenario)
    if found != Path(args.scenario):
        args.scenario = str(found)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):   # bare `jetocp`: a usage error, like a missing argument
        parser.print_usage(sys.stderr)
        print("jetocp: error: give a COMMAND (`jetocp -h` lists them)", file=sys.stderr)
        return 2
    if getattr(args, "scenario", None) == "-":  # standard input: messages name it <stdin>
        from .scenario import STDIN
        args.scenario = STDIN
    try:
        if getattr(args, "scenario", None) is not None:
            _resolve_scenario_argument(args)
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"jetocp: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"jetocp: solver failure: {exc}", file=sys.stderr)
        return 3
    except JetocpError as exc:
        print(f"jetocp: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # output piped into `head` etc.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("jetocp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
