"""`jetocp validate [--only NAME ...] [--csv FILE]`: run every dissertation scenario and print
quantity, dissertation value, jetocp value, relative difference, tolerance, status and notes.

Exit 0 when every value is within its tolerance or its difference is explained (the note says
why); exit 1 when any value outside its tolerance is unexplained.
"""
from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="reproduce every Chapter-6 run and compare with the "
                       "dissertation and the closed forms", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="*", default=None, metavar="NAME",
                   help="only scenarios whose name contains one of these strings")
    p.add_argument("--csv", default=None, help="also write the table as CSV")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..output import write_csv
    from ..validate import format_table, run_validation
    rows = run_validation(args.only, progress=lambda n: print(f"running {n} ...",
                                                               file=sys.stderr))
    print(format_table(rows))
    if args.csv:
        write_csv(args.csv, {
            "scenario": [r.check.scenario for r in rows],
            "quantity": [r.check.quantity for r in rows],
            "source": [r.check.source for r in rows],
            "expected": [r.expected for r in rows], "jetocp": [r.value for r in rows],
            "rel_diff": [r.rel for r in rows], "tol": [r.check.tol for r in rows],
            "abs_tol": [r.check.abs_tol for r in rows], "status": [r.status for r in rows],
            "note": [r.check.note for r in rows]})
    return 1 if any(r.status == "FAIL" for r in rows) else 0
