"""`jetocp run SCENARIO.toml [--out DIR] [--set KEY=VALUE ...]`: simulate one scenario.

Writes DIR/timeseries.csv (t_s, then one column per signal, unit in the name), DIR/summary.json
(stepinfo metrics per signal, energies, solver statistics) and the scenario's figures (PNG).
Nothing is left behind when the scenario is invalid (exit 2) or the integrator fails (exit 3).
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..cli import add_scenario_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate a scenario (closed-loop PID, open loop, combined)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_args(p, "'simulate'", example=", e.g. scenarios/model1_open_loop_1d.toml")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..simulate import simulate
    res = simulate(args.scenario, args.overrides)
    out = Path(args.out) if args.out else Path("results") / res.name
    if not args.no_figures:
        import matplotlib
        matplotlib.use("Agg")     # the CLI only writes PNGs (the library leaves the backend)
    res.write(out, figures=not args.no_figures)
    st = res.stats
    print(f"{res.name}: {res.t.size} samples over {res.t[-1]:g} s, {st['integrator']} "
          f"{st['n_steps']} steps, {len(st['impacts'])} surface impact(s), "
          f"{st['wall_time_s'] * 1e3:.1f} ms")
    m = res.metrics()
    for key in ("z_m", "v_x_m_s", "v_xy_m_s", "mdot_kg_s", "auv_v_xy_m_s", "distance_m"):
        if key in m:
            k = m[key]
            vs = f" (vs reference {k['reference']:g})" if k["step_to"] == "reference" else ""
            print(f"  {key:16s} final {k['final']:10.4g}  max {k['max']:10.4g} at {k['t_max']:6.2f} s"
                  f"  overshoot {_value(k['overshoot_pct'], '%')}  settling "
                  f"{_value(k['settling_time'], 's')}{vs}")
    if "distance_m" in res.signals:
        tr = res.tracking()
        print(f"  hose: max 3D distance {tr['max_distance_m']:.2f} m at {tr['t_max_distance_s']:.2f} s"
              f" of L = {tr['hose_length_m']:g} m ({'never stretched' if tr['hose_never_stretched'] else 'STRETCHED'}),"
              f" max horizontal lag {tr['max_horizontal_lag_m']:.2f} m at {tr['t_max_lag_s']:.2f} s")
    for name, e in res.energies.items():
        print(f"  {name:16s} {e / 1e3:10.1f} kJ")
    ss = res.summary().get("steady_state") if res.references else None
    if ss and "signals" in ss:
        vals = ", ".join(f"{k} {v:.6g}" for k, v in list(ss["signals"].items())[:5])
        print(f"  steady state (integrated on to t = {ss['t_s']:g} s, "
              f"{'settled' if ss['settled'] else 'NOT settled'}): {vals}")
    print(f"wrote {out}/timeseries.csv, summary.json and figures")
    return 0


def _value(v: float | None, unit: str) -> str:
    """'  2.20 %', or '   n/a' where a metric has no value (no step, never settles)."""
    return f"{v:6.2f} {unit}" if v is not None and math.isfinite(v) else f"{'n/a':>6s}"
