"""The `jetocp` command line. Exit codes: 0 ok, 2 bad input, 3 solver/integrator failure.

Each sub-command lives in ``jetocp/commands/<name>.py`` and defines ``add_parser(subparsers)``
(which sets ``func`` via ``set_defaults``), so commands are added without touching this file's
logic: list them in ``COMMANDS``.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from . import output
from .errors import InputError, JetocpError, SolverError

COMMANDS = ["steady", "sweep", "size", "run", "validate", "batch", "optimise", "list", "show"]


#: what --out accepts (the checks: jetocp.output.check_out_dir)
OUT_RULES = ("--out DIR: results are written into a hidden temporary folder next to DIR and "
             "moved into place when complete; DIR gets a manifest.json that marks it as a "
             "jetocp result. DIR may be new, an empty folder, or an earlier jetocp result "
             "(replaced whole, and said so). Refused with exit 2: a file; a non-empty folder "
             "without jetocp's manifest, or with files the manifest does not list; the working "
             "directory ('.'), the home directory, a filesystem root, or a folder containing "
             "one of them; a folder containing the scenario (or another input file).")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own exit code is 2 already
        self.exit(2, f"jetocp: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="jetocp", description="Model, simulate, control and optimise an "
                     "AUV-fed water jetpack. Exit codes: 0 ok, 2 bad input, 3 solver failure.",
                     epilog=OUT_RULES)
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
    p.add_argument("scenario", help=f"scenario TOML file (kind = {kinds}){example}")
    p.add_argument("--out", default=None, help="output directory (default results/<scenario>): "
                   "new, empty, or an earlier jetocp result (see jetocp --help)")
    p.add_argument("--no-figures", action="store_true", help=figures)
    add_set_option(p)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    output.record_command(sys.argv[1:] if argv is None else argv)
    try:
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
