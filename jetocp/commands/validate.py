"""`jetocp validate [--only NAME ...] [--csv FILE]`: run every dissertation scenario and print
quantity, dissertation value, jetocp value, relative difference, tolerance, status and notes.

Exit 0 when every value is within its tolerance or its difference is explained (the note says
why); exit 1 when any value outside its tolerance is unexplained.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="reproduce every Chapter-6 run and compare with the dissertation and the closed forms",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--only",
        nargs="*",
        default=None,
        metavar="NAME",
        help="only scenarios whose name contains one of these strings",
    )
    p.add_argument("--csv", default=None, help="also write the table as CSV")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..errors import InputError
    from ..output import write_csv
    from ..scenario import closest
    from ..validate import CHECKS, format_table, run_validation

    names = sorted({c.scenario for c in CHECKS})
    if args.only is not None:
        if not args.only:
            raise InputError("--only: give at least one NAME (a part of a scenario name)")
        for o in args.only:
            if not any(o in n for n in names):
                raise InputError(
                    f"--only {o!r}: no validated scenario contains it"
                    f"{closest(o, names)} (scenarios: {', '.join(names)})"
                )
    if args.csv:  # before running: a bad path fails fast, not afterwards
        out = Path(args.csv)
        if out.is_dir():
            raise InputError(f"--csv '{args.csv}': is a directory")
        if not out.parent.is_dir():
            raise InputError(f"--csv '{args.csv}': directory '{out.parent}' does not exist")
    rows = run_validation(args.only, progress=lambda n: print(f"running {n} ...", file=sys.stderr))
    print(format_table(rows))
    if args.csv:
        try:
            _write(write_csv, args.csv, rows)
        except OSError as exc:
            raise InputError(f"--csv '{args.csv}': cannot write ({exc.strerror})") from None
    return 1 if any(r.status == "FAIL" for r in rows) else 0


def _write(write_csv: Any, path: str, rows: list[Any]) -> None:
    """The table as CSV (one row per check)."""
    write_csv(
        path,
        {
            "scenario": [r.check.scenario for r in rows],
            "quantity": [r.check.quantity for r in rows],
            "source": [r.check.source for r in rows],
            "expected": [r.expected for r in rows],
            "jetocp": [r.value for r in rows],
            "rel_diff": [r.rel for r in rows],
            "tol": [r.check.tol for r in rows],
            "abs_tol": [r.check.abs_tol for r in rows],
            "status": [r.status for r in rows],
            "note": [r.check.note for r in rows],
        },
    )
