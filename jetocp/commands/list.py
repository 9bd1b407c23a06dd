"""`jetocp list`: the bundled scenarios, one line each."""
from __future__ import annotations

import argparse

from ..errors import InputError
from ..scenario import bundled_scenarios, load_toml


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("list", help="list the bundled scenarios",
                       description="List the bundled scenarios (scenarios/*.toml): name, kind, "
                                   "preset and one line of description.")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    paths = bundled_scenarios()
    if not paths:
        raise InputError("no bundled scenarios found (expected a scenarios/ folder)")
    rows = []
    for path in paths:
        try:
            doc = load_toml(path)
            rows.append((path.stem, str(doc.get("kind", "simulate")),
                         str(doc.get("preset", "default")), str(doc.get("description", ""))))
        except InputError as exc:
            rows.append((path.stem, "?", "?", f"(unreadable: {exc})"))
    w = max(len(r[0]) for r in rows)
    print(f"{'scenario':<{w}}  {'kind':<8}  {'preset':<7}  description")
    for name, kind, pre, desc in rows:
        print(f"{name:<{w}}  {kind:<8}  {pre:<7}  {desc}")
    print(f"\n{len(rows)} scenarios in {', '.join(str(d) for d in {p.parent for p in paths})}; "
          f"run one with `jetocp run|batch|sweep|size|optimise scenarios/<name>.toml`; `jetocp show <name>` prints it resolved")
    return 0
