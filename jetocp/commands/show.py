"""`jetocp show SCENARIO.toml`: the fully resolved scenario, exactly what will run."""
from __future__ import annotations

import argparse
import importlib
import json
import math
from pathlib import Path
from typing import Any

from ..cli import add_set_option
from ..errors import InputError
from ..output import to_jsonable
from ..params import SECTIONS, field_specs, preset
from ..scenario import find_scenario, load_toml

# scenario kind -> the command module that runs it (and may resolve its tables' defaults)
KIND_MODULE = {"batch": "batch", "sweep": "sweep", "size": "sweep"}


def _resolve_simulate(path: Path, overrides: list[str]) -> tuple[Any, dict[str, Any]]:
    """The simulator's own loader and checks, then [simulation] with every default filled in."""
    import copy

    from ..simulate import _options, build_system, load_sim_scenario
    sc = load_sim_scenario(path, overrides)
    build_system(sc)  # the same validation `jetocp run` does (inputs, references, reach)
    t_end, dt, o = _options(sc)
    tables = copy.deepcopy(sc.tables)
    sim = tables.setdefault("simulation", {})
    sim.update(t_end=t_end, dt=dt, integrator=o.method, rtol=o.rtol, atol=o.atol,
               rk4_steps=o.rk4_steps, max_num_steps=o.max_num_steps)
    sim.setdefault("allow_unreachable_reference", False)
    return sc.params, tables


def _resolve_optimise(path: Path, overrides: list[str]) -> tuple[Any, dict[str, Any]]:
    """The optimiser's own loader; its tables as the resolved specs (SI, internal names)."""
    import dataclasses

    from ..ocp import load_ocp_scenario
    cfg = load_ocp_scenario(path, overrides)
    tables: dict[str, Any] = {"ocp": dataclasses.asdict(cfg["spec"]),
                              "transcription": dataclasses.asdict(cfg["transcription"])}
    if cfg.get("codesign") is not None:
        tables["codesign"] = dataclasses.asdict(cfg["codesign"])
    tables["verification"] = {"resim_tol": cfg["resim_tol"], "mesh_check": cfg["mesh_check"],
                              "mesh_tol": cfg["mesh_tol"]}
    if cfg.get("compare"):
        tables["compare"] = {k: (str(v) if isinstance(v, Path) else v)
                             for k, v in cfg["compare"].items()}
    return cfg["scenario"].params, tables


def _resolve_batch(path: Path, overrides: list[str]) -> tuple[Any, dict[str, Any]]:
    """A batch file: its own keys, and the simulation it varies, resolved."""
    doc = load_toml(path)
    base = doc.get("scenario")
    if not isinstance(base, str):
        raise InputError(f"{path}: missing 'scenario' (the simulation to vary, relative to the "
                         f"batch file)")
    items = doc.get("set", [])
    if not isinstance(items, list) or not all(isinstance(i, str) for i in items):
        raise InputError(f"{path}.set: expected a list of 'key=value' strings")
    params, tables = _resolve_simulate(path.parent / base, [*items, *overrides])
    tables = {"batch": {k: v for k, v in doc.items() if k not in ("kind", "description")},
              **tables}
    return params, tables


RESOLVERS = {"simulate": _resolve_simulate, "optimise": _resolve_optimise,
             "batch": _resolve_batch}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("show", help="print the fully resolved scenario",
                       description="Print a scenario with every default filled in and every "
                                   "override applied; values marked * differ from the preset.")
    p.add_argument("scenario", help="scenario file, or the name of a bundled one")
    p.add_argument("--json", action="store_true", help="print JSON instead of TOML-like text")
    add_set_option(p)
    p.set_defaults(func=run)


def resolved(path: Path, overrides: list[str]) -> dict[str, Any]:
    doc = load_toml(path)
    kind = doc.get("kind", "simulate")
    modname = KIND_MODULE.get(kind)
    tables: dict[str, Any] = {k: v for k, v in doc.items() if isinstance(v, dict)
                              and k not in ("kind", "description", "preset", "params")}
    params = None
    if kind in RESOLVERS:
        params, tables = RESOLVERS[kind](path, overrides)
    elif modname is not None:
        try:
            mod = importlib.import_module(f"jetocp.commands.{modname}")
        except ModuleNotFoundError:
            mod = None
        if mod is not None and hasattr(mod, "resolved_tables"):
            # the running command's own loader: validates the file and fills in its defaults
            params, tables = mod.resolved_tables(path, overrides)
    if params is None:
        from ..scenario import load_scenario
        params = load_scenario(doc | {"kind": kind}, overrides,
                               tables={k: None for k in tables}).params
    return dict(kind=kind, description=doc.get("description", ""),
                preset=doc.get("preset", "default"), params=params, tables=tables)


def run(args: argparse.Namespace) -> int:
    path = find_scenario(args.scenario)
    r = resolved(path, args.overrides)
    base = preset(r["preset"])
    params = r["params"]
    if args.json:
        print(json.dumps(to_jsonable({"kind": r["kind"], "description": r["description"],
                                      "preset": r["preset"], "params": params.to_dict(),
                                      **r["tables"]}), indent=2))
        return 0
    units = {s["key"]: s["unit"] for s in field_specs()}
    print(f"# {path}  (resolved; * = differs from preset '{r['preset']}')")
    print(f'kind = "{r["kind"]}"')
    print(f'description = {json.dumps(r["description"])}')
    print(f'preset = "{r["preset"]}"')
    for s in SECTIONS:
        print(f"\n[params.{s}]")
        for f, v in params.to_dict()[s].items():
            key = f"{s}.{f}"
            mark = "*" if v != base.get(key) else " "
            unit = units[key]
            extra = f" ({math.degrees(v):.4g} deg)" if unit == "rad" else ""
            print(f"{f} = {_toml(v)}  # {mark} {unit}{extra}")
    for name, table in r["tables"].items():
        _print_table(name, table)
    return 0


def _toml(v: Any) -> str:
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if v != v else ("inf" if v > 0 else "-inf")
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return str(v)


def _print_table(name: str, table: Any) -> None:
    if isinstance(table, dict):
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        print(f"\n[{name}]")
        for k, v in scalars.items():
            print(f"{k} = {_toml(v)}")
        for k, v in table.items():
            if isinstance(v, dict):
                _print_table(f"{name}.{k}", v)
    else:
        print(f"\n{name} = {_toml(table)}")
