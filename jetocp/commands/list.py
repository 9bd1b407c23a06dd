"""`jetocp list`: the bundled scenarios, one line each."""

from __future__ import annotations

import argparse

from ..errors import InputError
from ..scenario import bundled_dir, bundled_scenarios, load_toml


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "list",
        help="list the bundled scenarios",
        description="List the scenarios installed with jetocp (the package "
        "data jetocp.scenarios; in a clone, scenarios/*.toml): name, "
        "kind, preset and one line of description, and the folder "
        "they are in. Every command takes such a NAME in place of "
        "a path.",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    paths = bundled_scenarios()
    if not paths:
        raise InputError(f"no bundled scenarios in {bundled_dir()} (a broken install?)")
    rows = []
    for path in paths:
        try:
            doc = load_toml(path)
            rows.append(
                (
                    path.stem,
                    str(doc.get("kind", "simulate")),
                    str(doc.get("preset", "default")),
                    str(doc.get("description", "")),
                )
            )
        except InputError as exc:
            rows.append((path.stem, "?", "?", f"(unreadable: {exc})"))
    w = max(len(r[0]) for r in rows)
    print(f"{'scenario':<{w}}  {'kind':<8}  {'preset':<7}  description")
    for name, kind, pre, desc in rows:
        print(f"{name:<{w}}  {kind:<8}  {pre:<7}  {desc}")
    print(f"\n{len(rows)} bundled scenarios in {bundled_dir()}")
    print(
        "run one by its name, e.g. `jetocp run model1_open_loop_1d` (run|sweep|size|optimise|"
        "batch; a path to your own file works too); `jetocp show NAME` prints it resolved"
    )
    return 0
