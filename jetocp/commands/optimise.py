"""`jetocp optimise SCENARIO.toml`: optimal trajectory (and co-design), verified, with outputs.

Writes into ``--out`` (atomically): ``result.json`` (status, energy_J, final_time_s,
peak_mass_flow_kg_s, peak_power_W, iterations, solve_time_s, resim_final_error, the decision
sizes when co-designing, the mesh check and the feedback comparison, each judged against its
tolerance, and ``warnings``), ``trajectory.csv`` and figures. A non-converged or infeasible
solve, or a re-simulation that misses the target, exits 3 and writes no result.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..checks import print_warnings, verdict
from ..cli import add_scenario_args
from ..ocp import load_ocp_scenario, optimise
from ..scenario import scenario_name


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "optimise",
        help="optimal trajectory / co-design with IPOPT",
        description="Solve an optimal-control scenario (kind = 'optimise') by "
        "direct collocation or multiple shooting with IPOPT (exact Hessians), "
        "re-simulate the optimal control with an independent integrator, compare "
        "two meshes and (with [compare]) the closed-loop run, each comparison "
        "judged against its tolerance (a miss is a warning and listed in "
        "result.json 'warnings'). --set reaches every "
        "scenario field (ocp.z_f_m=15, transcription.N=200) and parameter "
        "(jetpack.m_dry=90). Exit 2 for an impossible problem (named by its own "
        "keys, decided before any solve, including limits wider than the pump's "
        "or the nozzle's and an NLP that would not fit in memory); exit 3 if "
        "IPOPT does not converge or the re-simulation misses resim_tol.",
    )
    add_scenario_args(p, "'optimise'")
    p.set_defaults(func=run)


def load(path: str, overrides: list[str] | None = None) -> dict[str, Any]:
    """The scenario's resolved specs (see :func:`jetocp.ocp.load_ocp_scenario`)."""
    return load_ocp_scenario(path, overrides)


def run(args: argparse.Namespace) -> int:
    from ..output import check_out_dir

    out = Path(args.out) if args.out else Path("results") / scenario_name(args.scenario)
    check_out_dir(out, [args.scenario])  # before solving: a bad --out should not cost the solve
    res = optimise(args.scenario, args.overrides, progress=True)
    res.write(str(out), figures=not args.no_figures, protect=[args.scenario])
    _print(res, out)
    return 0


def _print(res: Any, out: Path) -> None:
    print(
        f"jetocp optimise: {res.status} in {res.iterations} iterations "
        f"({res.build_time_s:.2f} s build, {res.solve_time_s:.2f} s solve)"
    )
    print(f"  energy        {res.energy_J:12.1f} J")
    print(f"  final time    {res.final_time_s:12.4f} s")
    print(f"  peak flow     {res.peak_mass_flow_kg_s:12.3f} kg/s")
    print(f"  peak power    {res.peak_power_W:12.1f} W")
    v = res.verification
    print(
        f"  re-simulated final-state error {res.resim_final_error:.2e} (SI units), "
        f"{_verdict(v['resim_within_tolerance'], v['resim_tolerance'])}"
    )
    mesh = v.get("mesh")
    if mesh:
        print(
            f"  mesh check: N = {mesh['N'][0]} -> {mesh['energy_J'][0]:.1f} J, N = "
            f"{mesh['N'][1]} -> {mesh['energy_J'][1]:.1f} J "
            f"({100 * mesh['energy_rel_diff']:.3f} %, "
            f"{_verdict(mesh['within_tolerance'], mesh['tolerance'])} relative)"
        )
    if res.design:
        d = res.design
        print(
            f"  design: D1 = {d['D1_m']:.5f} m, D2 = {d['D2_m']:.5f} m, n = {d['n_nozzles']}; "
            f"active: {', '.join(d['active']) or 'none (interior optimum)'}"
        )
    g = res.extras.get("codesign_grid")
    if g and g.get("best"):
        b = g["best"]
        print(
            f"  grid best: D1 = {b['D1_m']:.4f} m, D2 = {b['D2_m']:.4f} m, n = {b['n_nozzles']}"
            f" -> {b['objective']:.1f} (co-design {g['codesign_gain_vs_grid_pct']:.2f} % "
            f"better, {_verdict(g['within_tolerance'], g['tolerance'])} relative)"
        )
    c = res.extras.get("comparison")
    if c and c["saving_pct"] is not None:
        line = (
            f"  vs PID ({c['pid']['scenario']}): energy {c['pid']['energy_J']:.0f} J over "
            f"{c['pid']['time_s']:.2f} s"
            + ("" if c["pid"]["settled"] else " (NOT settled at the target: whole run)")
            + f" -> optimal {c['optimal']['energy_J']:.0f} J ({c['saving_pct']:.1f} % saved)"
        )
        st = c.get("optimal_same_time", {})
        if "saving_same_time_pct" in c:
            line += (
                f"; same duration: {st['energy_J']:.0f} J "
                f"({c['saving_same_time_pct']:.1f} % saved; re-simulated final-state "
                f"error {st['resim_final_error']:.2e}, "
                f"{_verdict(st['resim_within_tolerance'], st['resim_tolerance'])})"
            )
        elif st:
            line += f"; same duration: not solved ({st['status']})"
        print(line)
    if res.extras.get("comparison_skipped"):
        print(f"  no closed-loop comparison: {res.extras['comparison_skipped']}")
    print(f"  wrote {out}/")
    print_warnings(res.extras.get("warnings", []))


def _verdict(ok: bool, tol: float) -> str:
    return verdict({"within_tolerance": ok, "tolerance": tol})
