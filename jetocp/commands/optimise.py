"""`jetocp optimise SCENARIO.toml`: optimal trajectory (and co-design), verified, with outputs.

Writes into ``--out`` (atomically): ``result.json`` (status, energy_J, final_time_s,
peak_mass_flow_kg_s, peak_power_W, iterations, solve_time_s, resim_final_error, the decision
sizes when co-designing, the mesh check and the feedback comparison), ``trajectory.csv`` and
figures. A non-converged or infeasible solve, or a re-simulation that misses the target, exits 3
and writes no result.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, Mapping

from ..cli import add_set_option
from ..errors import InputError, SolverError
from ..ocp import CodesignSpec, OCPSpec, Transcription, optimise_trajectory

# [verification] keys
VERIFY_KEYS = ["resim_tol", "mesh_check"]
COMPARE_KEYS = ["simulation", "settling_band"]
TABLES = {"ocp": OCPSpec.keys(), "transcription": Transcription.keys(),
          "codesign": CodesignSpec.keys(), "verification": VERIFY_KEYS, "compare": COMPARE_KEYS}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("optimise", help="optimal trajectory / co-design with IPOPT",
                       description="Solve an optimal-control scenario (kind = 'optimise') by "
                       "direct collocation or multiple shooting with IPOPT (exact Hessians), "
                       "re-simulate the optimal control with an independent integrator, compare "
                       "two meshes and (with [compare]) the closed-loop run. Exit 3 if IPOPT does "
                       "not converge or the verification fails.")
    p.add_argument("scenario", help="scenario TOML (kind = 'optimise')")
    p.add_argument("--out", default=None, help="output directory (default results/<scenario>)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    add_set_option(p)
    p.set_defaults(func=run)


def split_overrides(overrides: list[str]) -> tuple[list[str], dict[str, dict[str, Any]]]:
    """``--set`` items: ``ocp.z_f_m=15``, ``transcription.N=50`` ... edit the scenario tables;
    everything else is a parameter (``jetpack.m_dry=90``)."""
    from ..params import parse_value
    params: list[str] = []
    tables: dict[str, dict[str, Any]] = {}
    for item in overrides or []:
        if "=" not in item:
            raise InputError(f"--set '{item}': expected KEY=VALUE, e.g. ocp.z_f_m=15 or "
                             f"jetpack.m_dry=90")
        k, v = (s.strip() for s in item.split("=", 1))
        top = k.split(".")[0]
        if top in TABLES:
            if k.count(".") != 1:
                raise InputError(f"--set {k}: expected {top}.<key>")
            tables.setdefault(top, {})[k.split(".")[1]] = parse_value(v)
        else:
            params.append(f"{k.removeprefix('params.')}={v}")
    return params, tables


def load(path: str, overrides: list[str] | None = None) -> dict[str, Any]:
    """Scenario -> dict(scenario, spec, transcription, codesign, verification, compare)."""
    from ..scenario import load_scenario, load_toml
    doc = load_toml(path)
    pov, tov = split_overrides(overrides or [])
    for t, kv in tov.items():
        tab = doc.setdefault(t, {})
        if not isinstance(tab, dict):
            raise InputError(f"{path}.{t}: expected a table")
        tab.update(kv)
    sc = load_scenario(doc, pov, expect="optimise", tables=TABLES)
    sc.path = Path(path)
    where = str(path)
    spec = OCPSpec.from_table(sc.tables.get("ocp", {}), where)
    tr = Transcription.from_table(sc.tables.get("transcription", {}), where)
    cd = CodesignSpec.from_table(sc.tables["codesign"], where) if "codesign" in sc.tables \
        else None
    ver = dict(sc.tables.get("verification", {}))
    from ..scenario import get_number
    resim_tol = get_number(ver, "resim_tol", f"{where} [verification]", 1e-3, lo=0,
                           lo_open=True)
    mesh_check = ver.get("mesh_check", True)
    if not isinstance(mesh_check, bool):
        raise InputError(f"{where} [verification] mesh_check = {mesh_check!r}: expected true or "
                         f"false")
    cmp_ = dict(sc.tables.get("compare", {}))
    if "simulation" in cmp_:
        if not isinstance(cmp_["simulation"], str):
            raise InputError(f"{where} [compare] simulation: expected a scenario file name")
        cmp_["path"] = _resolve(cmp_["simulation"], Path(path))
    cmp_["settling_band"] = get_number(cmp_, "settling_band", f"{where} [compare]", 0.02,
                                       lo=0, hi=1, lo_open=True)
    if spec.guess == "simulation" and "path" not in cmp_:
        raise InputError(f"{where} [ocp] guess = 'simulation' needs [compare] simulation = "
                         f"'<scenario>.toml'")
    return dict(scenario=sc, spec=spec, transcription=tr, codesign=cd, resim_tol=resim_tol,
                mesh_check=mesh_check, compare=cmp_)


def _resolve(name: str, base: Path) -> Path:
    for cand in (base.parent / name, Path(name)):
        if cand.is_file():
            return cand
    from ..scenario import scenario_dirs
    for d in scenario_dirs():
        if (d / name).is_file():
            return d / name
    raise InputError(f"[compare] simulation = '{name}': scenario not found (looked next to "
                     f"{base} and in scenarios/)")


def run(args: argparse.Namespace) -> int:
    from ..output import atomic_dir, write_csv, write_json
    cfg = load(args.scenario, args.overrides)
    sc, spec, tr, cd = cfg["scenario"], cfg["spec"], cfg["transcription"], cfg["codesign"]
    sim = None
    if "path" in cfg["compare"]:
        from ..simulate import simulate
        sim = simulate(str(cfg["compare"]["path"]), _param_sets(args.overrides))
    res = optimise_trajectory(sc.params, spec, tr, cd,
                              guess_sim=sim if spec.guess == "simulation" else None,
                              mesh_check=cfg["mesh_check"])
    err = res.resim_final_error
    if err is None or not math.isfinite(err) or err > cfg["resim_tol"]:
        raise SolverError(f"verification failed: the re-simulated final state misses the target "
                          f"by {err} > resim_tol = {cfg['resim_tol']:g} (IPOPT: {res.status}); "
                          f"refine the mesh (transcription.N)", res)
    summary = res.summary()
    summary["scenario"] = sc.name
    summary["description"] = sc.description
    if cd is not None and (cd.grid_D1 > 0 and cd.grid_D2 > 0):
        from ..ocp import codesign_grid
        grid = codesign_grid(sc.params, spec, tr, cd)
        summary["codesign_grid"] = _grid_summary(grid, res)
    comparison = None
    if sim is not None:
        from ..ocp import compare_with_simulation
        comparison = compare_with_simulation(res, sim, band=cfg["compare"]["settling_band"])
        summary["comparison"] = comparison
    out = Path(args.out) if args.out else Path("results") / sc.name
    with atomic_dir(out) as tmp:
        write_json(tmp / "result.json", summary)
        write_csv(tmp / "trajectory.csv", res.columns())
        if not args.no_figures:
            res.plot(str(tmp / "trajectory.png"))
            if sim is not None:
                res.plot(str(tmp / "comparison.png"), others=[(f"PID ({sim.name})", sim)])
    _print(res, summary, comparison, out)
    return 0


def _param_sets(overrides: list[str] | None) -> list[str]:
    """Only the parameter overrides apply to the comparison simulation (same plant)."""
    return split_overrides(overrides or [])[0]


def _grid_summary(grid: Mapping[str, Any], res: Any) -> dict[str, Any]:
    best = grid["best"]
    out: dict[str, Any] = {"rows": grid["rows"], "best": best}
    if best is not None:
        out["codesign_energy_J"] = res.energy_J
        out["codesign_objective"] = res.objective
        out["grid_best_objective"] = best["objective"]
        out["codesign_gain_vs_grid_pct"] = 100 * (best["objective"] - res.objective) / \
            best["objective"]
    return out


def _print(res: Any, summary: Mapping[str, Any], comparison: Mapping[str, Any] | None,
           out: Path) -> None:
    print(f"jetocp optimise: {res.status} in {res.iterations} iterations "
          f"({res.build_time_s:.2f} s build, {res.solve_time_s:.2f} s solve)")
    print(f"  energy        {res.energy_J:12.1f} J")
    print(f"  final time    {res.final_time_s:12.4f} s")
    print(f"  peak flow     {res.peak_mass_flow_kg_s:12.3f} kg/s")
    print(f"  peak power    {res.peak_power_W:12.1f} W")
    print(f"  re-simulated final-state error {res.resim_final_error:.2e} (SI units)")
    mesh = res.verification.get("mesh")
    if mesh:
        print(f"  mesh check: N = {mesh['N'][0]} -> {mesh['energy_J'][0]:.1f} J, N = "
              f"{mesh['N'][1]} -> {mesh['energy_J'][1]:.1f} J "
              f"({100 * mesh['energy_rel_diff']:.3f} %)")
    if res.design:
        d = res.design
        print(f"  design: D1 = {d['D1_m']:.5f} m, D2 = {d['D2_m']:.5f} m, n = {d['n_nozzles']}; "
              f"active: {', '.join(d['active']) or 'none (interior optimum)'}")
    if "codesign_grid" in summary and summary["codesign_grid"].get("best"):
        g = summary["codesign_grid"]
        b = g["best"]
        print(f"  grid best: D1 = {b['D1_m']:.4f} m, D2 = {b['D2_m']:.4f} m, n = {b['n_nozzles']}"
              f" -> {b['objective']:.1f} (co-design {g['codesign_gain_vs_grid_pct']:.2f} % "
              f"better)")
    if comparison:
        c = comparison
        print(f"  vs PID ({c['pid']['scenario']}): energy {c['pid']['energy_J']:.0f} J over "
              f"{c['pid']['time_s']:.2f} s -> optimal {c['optimal']['energy_J']:.0f} J "
              f"({c['saving_pct']:.1f} % saved); same duration: "
              f"{c['optimal_same_time']['energy_J']:.0f} J "
              f"({c['saving_same_time_pct']:.1f} % saved)")
    print(f"  wrote {out}/")
