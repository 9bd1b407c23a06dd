"""Closed-loop simulation benchmark: jetocp (CasADi SX + CVODES) against a plain scipy
``solve_ivp`` + numpy right-hand side, same scenario, same tolerances, in one run.

Scenario: Run 4 (scenarios/model4_pid_2d.toml) — 2D jetpack, two Simulink PIDs (mdot on z,
alpha on v_x), saturations, pump energy as a state; 60 s, output every 0.01 s, rtol = atol = 1e-8.
The numpy RHS is written from the dissertation's equations (Eq 6.5-6.6, 3.26, 3.36), not from
jetocp, and the two trajectories are compared before any timing is reported.

    python benchmarks/bench_sim.py [--batch 1000] [--scipy-batch 40]

Prints: one-run wall times (jetocp from scratch incl. building the model; a repeat simulate()
call, which reuses the system memoised in the process; and integration only;
scipy for RK45 / LSODA / BDF), the ratio to the fastest scipy method, and the batch
throughput (jetocp: one mapped call over N parameter sets on 2 threads; scipy: a loop, measured
on --scipy-batch sets and reported per run).
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from jetocp.simulate import (Integrator, _options, build_system, integrate, load_sim_scenario,
                             simulate, simulate_batch)

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "model4_pid_2d.toml"
TOL = 1e-8
T_END, DT = 60.0, 0.01


def numpy_rhs(m_dry: float = 77.0, kappa: float = 1.1):
    rho, g, rho_air = 1000.0, 9.81, 1.23
    A1, A2 = math.pi * 0.1 ** 2 / 4, math.pi * 0.05 ** 2 / 4
    k_drag = 0.5 * rho_air * 1.16 * 0.55
    P1, I1, D1, N1 = 1.0, 2.0, 5.0, 1.0
    P2, I2, D2, N2 = 0.451, 0.033, 1.0, 8.32
    a_max = math.radians(45.0)
    f_darcy, L, Dh = 0.02, 15.0, 0.1

    def rhs(t, s):
        x, z, vx, vz, xi1, xf1, xi2, xf2, E = s
        e1, e2 = 10.0 - z, 15.0 - vx
        d1, d2 = N1 * (D1 * e1 - xf1), N2 * (D2 * e2 - xf2)
        mdot = min(max(P1 * e1 + xi1 + d1, 0.0), 116.0)
        alpha = min(max(P2 * e2 + xi2 + d2, -a_max), a_max)
        m = m_dry + kappa * rho * A1 * max(z, 0.0)
        F = mdot * (mdot / (rho * A2) - math.sqrt(vx * vx + vz * vz + 1e-16))
        ax = (F * math.sin(alpha) - k_drag * vx * vx) / m
        az = (F * math.cos(alpha) - m * g) / m
        vjh, vh = mdot / (rho * 2 * A2), mdot / (rho * A1)
        h = 1.2 * vjh ** 2 / (2 * g) + max(z, 0.0) + f_darcy * L / Dh * vh ** 2 / (2 * g)
        return [vx, vz, ax, az, I1 * e1, d1, I2 * e2, d2, mdot * g * h]

    return rhs


def numpy_rhs_1d(m_dry: float, kappa: float):
    """Run 2 working gains (P 3, I 2, D 2, N 1, clamping inactive: no saturation after t = 0)."""
    rho, g = 1000.0, 9.81
    A1, A2 = math.pi * 0.1 ** 2 / 4, math.pi * 0.05 ** 2 / 4
    P, I, D, N = 3.0, 2.0, 2.0, 1.0
    f_darcy, L, Dh = 0.02, 15.0, 0.1

    def rhs(t, s):
        z, v, xi, xf, E = s
        e = 10.0 - z
        d = N * (D * e - xf)
        mdot = min(max(P * e + xi + d, 0.0), 116.0)
        m = m_dry + kappa * rho * A1 * max(z, 0.0)
        a = (mdot * (mdot / (rho * A2) - v) - m * g) / m
        vjh, vh = mdot / (rho * 2 * A2), mdot / (rho * A1)
        h = 1.2 * vjh ** 2 / (2 * g) + max(z, 0.0) + f_darcy * L / Dh * vh ** 2 / (2 * g)
        return [v, a, I * e, d, mdot * g * h]

    return rhs


def run_scipy(method: str, m_dry: float = 77.0, kappa: float = 1.1):
    t_eval = np.linspace(0, T_END, int(round(T_END / DT)) + 1)
    return solve_ivp(numpy_rhs(m_dry, kappa), (0, T_END), np.zeros(9), method=method,
                     t_eval=t_eval, rtol=TOL, atol=TOL)


def best_of(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--scipy-batch", type=int, default=40)
    args = ap.parse_args()
    ov = [f"simulation.rtol={TOL}", f"simulation.atol={TOL}", f"simulation.t_end={T_END}",
          f"simulation.dt={DT}"]

    # --- agreement first ---------------------------------------------------------------------
    r = simulate(SCENARIO, ov)
    assert not r.stats["impacts"], "benchmark scenario must not touch the water after t = 0"
    ref = run_scipy("LSODA")
    dz = float(np.max(np.abs(r["z_m"] - ref.y[1])))
    dv = float(np.max(np.abs(r["v_x_m_s"] - ref.y[2])))
    dE = abs(r.energies["pump_hydraulic_J"] / ref.y[8, -1] - 1)
    print(f"agreement jetocp vs scipy: max|dz| = {dz:.2e} m, max|dv_x| = {dv:.2e} m/s, "
          f"pump energy rel. diff {dE:.1e}")
    assert dz < 1e-4 and dv < 1e-4 and dE < 1e-5

    # --- one run -----------------------------------------------------------------------------
    t_jet_full = best_of(lambda: simulate(SCENARIO, ov)["pump_power_W"], 5)
    t_jet_lazy = best_of(lambda: simulate(SCENARIO, ov), 5)

    def states_only():          # what solve_ivp returns: build the ODE and integrate the states
        sc_ = load_sim_scenario(SCENARIO, ov)
        sys_ = build_system(sc_)
        te, d, op = _options(sc_)
        integrate(sys_, te, d, op)
    t_jet_states = best_of(states_only, 5)
    sc = load_sim_scenario(SCENARIO, ov)
    system = build_system(sc)
    t_end, dt, opts = _options(sc)
    integ = Integrator(system, opts)
    integrate(system, t_end, dt, opts, integ=integ)                  # build the CVODES object
    t_jet_int = best_of(lambda: integrate(system, t_end, dt, opts, integ=integ), 10)
    t_sp = {}
    for m in ("RK45", "LSODA", "BDF"):
        t_sp[m] = best_of(lambda: run_scipy(m), 2)
    best_m = min(t_sp, key=t_sp.get)
    print(f"\none run of {T_END:g} s ({int(T_END / DT)} output samples), rtol = atol = {TOL:g}:")
    print(f"  jetocp simulate() + evaluating all {len(r.signals)} signals (repeat call):  {t_jet_full * 1e3:8.2f} ms")
    print(f"  jetocp simulate() repeat call (system memoised in the process): {t_jet_lazy * 1e3:8.2f} ms")
    print(f"  jetocp build + integrate from scratch (states, energies):  {t_jet_states * 1e3:8.2f} ms")
    print(f"  jetocp integration only (model built once):                {t_jet_int * 1e3:8.2f} ms")
    for m, v in t_sp.items():
        print(f"  scipy solve_ivp {m:5s} + numpy RHS:                        {v * 1e3:8.2f} ms")
    print(f"  ratio (fastest scipy = {best_m}) / jetocp simulate() + all signals (repeat): "
          f"{t_sp[best_m] / t_jet_full:6.1f}x")
    print(f"  ratio (fastest scipy = {best_m}) / jetocp simulate() repeat call:  {t_sp[best_m] / t_jet_lazy:6.1f}x")
    print(f"  ratio (fastest scipy = {best_m}) / jetocp build + integrate from scratch: "
          f"{t_sp[best_m] / t_jet_states:6.1f}x")
    print(f"  ratio (fastest scipy = {best_m}) / jetocp integration: {t_sp[best_m] / t_jet_int:6.1f}x")

    # --- batch -------------------------------------------------------------------------------
    rng = np.random.default_rng(0)
    N = args.batch
    md, ka = rng.uniform(60, 110, N), rng.uniform(1.05, 1.2, N)
    t0 = time.perf_counter()
    b = simulate_batch(SCENARIO, {"jetpack.m_dry": md, "jetpack.kappa": ka}, ov, progress=True)
    t_batch = time.perf_counter() - t0
    t_batch_int = b.stats["wall_time_s"]
    n_sp = min(args.scipy_batch, N)
    t0 = time.perf_counter()
    checked = 0
    for i in range(n_sp):
        sol = run_scipy(best_m, md[i], ka[i])
        # the numpy baseline has no water surface: compare only sets that never touch it
        if b.metrics["impacts"][i] == 0:
            assert abs(np.max(sol.y[1]) - b.metrics["z_m.max"][i]) < 1e-4
            checked += 1
    t_sp_each = (time.perf_counter() - t0) / n_sp
    print(f"\nbatch of {N} parameter sets (m_dry 60-110 kg, kappa 1.05-1.2):")
    print(f"  jetocp simulate_batch ({b.stats.get('parallel', 'mapped CVODES, 2 threads')}; "
          f"metric signals: {b.stats.get('signals_eval', 'casadi-vm')})")
    print(f"  jetocp total incl. building and metrics:                        "
          f"{t_batch:7.2f} s = {N / t_batch:8.1f} runs/s")
    print(f"  jetocp integration part:                                        "
          f"{t_batch_int:7.2f} s = {N / t_batch_int:8.1f} runs/s "
          f"({b.stats['serial_segments']} serial segments)")
    print(f"  (jetocp = scipy peak altitude within 1e-4 m on the {checked} measured sets that "
          f"never touch the water; {int(np.sum(b.metrics['impacts'] > 0))} of {N} sets fall "
          f"back onto it once, which only jetocp models)")
    print(f"  scipy {best_m} loop, measured on {n_sp} sets: {t_sp_each * 1e3:.1f} ms/run = "
          f"{1 / t_sp_each:8.1f} runs/s (extrapolated {N} runs: {N * t_sp_each:.1f} s)")
    print(f"  throughput ratio jetocp/scipy: total {t_sp_each * N / t_batch:6.1f}x, "
          f"integration {t_sp_each * N / t_batch_int:6.1f}x")
    batch_1d(N, n_sp, best_m)


def batch_1d(N: int, n_sp: int, method: str) -> None:
    """The bundled Monte Carlo (1D working take-off, m_dry 60-110, kappa 1.05-1.2): no set
    touches the water again, so the mapped call does all the work."""
    scen = SCENARIO.parent / "model2_pid_altitude_1d_working.toml"
    ov = [f"simulation.rtol={TOL}", f"simulation.atol={TOL}", "simulation.dt=0.01"]
    rng = np.random.default_rng(1)
    md, ka = rng.uniform(60, 110, N), rng.uniform(1.05, 1.2, N)
    t0 = time.perf_counter()
    b = simulate_batch(scen, {"jetpack.m_dry": md, "jetpack.kappa": ka}, ov)
    t_total = time.perf_counter() - t0
    t_int = b.stats["wall_time_s"]
    t_eval = np.linspace(0, 60.0, 6001)
    t0 = time.perf_counter()
    for i in range(n_sp):
        sol = solve_ivp(numpy_rhs_1d(md[i], ka[i]), (0, 60.0), np.zeros(5), method=method,
                        t_eval=t_eval, rtol=TOL, atol=TOL)
        assert abs(np.max(sol.y[0]) - b.metrics["z_m.max"][i]) < 1e-4
        assert abs(sol.y[4, -1] / b.metrics["energy.pump_hydraulic_J"][i] - 1) < 1e-5
    t_sp = (time.perf_counter() - t0) / n_sp
    print(f"\nbatch of {N} 1D take-offs (scenarios/batch_montecarlo_mass_kappa.toml set-up, "
          f"dt 0.01 s, 60 s; {b.stats['serial_segments']} serial segments; "
          f"{b.stats.get('parallel', 'thread map')}):")
    print(f"  jetocp integration {t_int:6.2f} s = {N / t_int:7.1f} runs/s; incl. metrics "
          f"{t_total:6.2f} s = {N / t_total:7.1f} runs/s")
    print(f"  scipy {method} loop ({n_sp} sets measured, agreement 1e-4 m checked): "
          f"{t_sp * 1e3:.1f} ms/run = {1 / t_sp:7.1f} runs/s")
    print(f"  throughput ratio jetocp/scipy: integration {t_sp * N / t_int:6.1f}x, "
          f"incl. metrics {t_sp * N / t_total:6.1f}x")


if __name__ == "__main__":
    main()
