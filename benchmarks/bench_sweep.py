"""Benchmark: a 1000 × 1000 D1 × D2 hover sweep, jetocp's mapped CasADi Function against a
hand-vectorised numpy evaluation of the same formulas and plain Python loops, in one run.

    python benchmarks/bench_sweep.py [--n 1000] [--loop-points 20000] [--repeat 3]

Prints wall times and ratios. jetocp's path: the point Function ``sizing(D1, D2, z, p)`` mapped
over 65536-point chunks, compiled to C once (cached) and called on the numpy buffers without
copies; also shown: the same map in CasADi's virtual machine, and the full ``sweep()`` (all
quantities + constraint margins + feasibility). numpy computes the same 21 quantities (Colebrook
by the same 6 Newton steps from Haaland for the default preset) and is checked to agree.
The Python loops (a CasADi call per point; pure-Python math per point) run on
``--loop-points`` points and are scaled linearly to the full grid (say so in the output).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from jetocp import sizing  # noqa: E402
from jetocp.params import default, thesis  # noqa: E402


def numpy_sweep(params, D1, D2, z):
    """Hand-vectorised numpy: every quantity of sizing.QUANTITIES, same formulas."""
    e, j, h, conv = params.env, params.jetpack, params.hydraulics, params.model
    rho, g = e.rho, e.g
    A1 = math.pi * D1 ** 2 / 4
    A2 = math.pi * D2 ** 2 / 4
    A_jet = j.n_nozzles * A2
    A_T = A2 if conv.exit_area == "thesis" else A_jet
    water = j.kappa * rho * A1 * z
    m = j.m_dry + water
    mdot = np.sqrt(rho * A_T * g * m)
    vjT = mdot / (rho * A_T)
    vj = mdot / (rho * A_jet)
    vh = mdot / (rho * A1)
    Re = vh * D1 / e.nu
    if conv.friction == "fixed":
        f = np.full_like(Re, h.f)
    elif conv.friction == "colebrook":
        rr = h.roughness / D1
        a, b = rr / 3.7, 2.51 / Re
        x = -1.8 * np.log10((rr / 3.7) ** 1.11 + 6.9 / Re)
        for _ in range(6):
            r = x + 2 * np.log10(a + b * x)
            dr = 1 + 2 * b / ((a + b * x) * math.log(10))
            x = x - r / dr
        f = 1 / x ** 2
    else:
        raise NotImplementedError(conv.friction)
    F_T = mdot * vjT
    h_loss = f * h.L / D1 * vh ** 2 / (2 * g)
    h_pump = (1 + h.K_minor) * vj ** 2 / (2 * g) + z + h_loss
    p_g = rho * g * h_pump
    Q = mdot / rho
    P = mdot * g * h_pump
    T_B = mdot * vj
    return np.stack([mdot, vj, vjT, vh, Re, f, F_T, T_B, m, m * g, water, m / water,
                     F_T / (j.m_dry * g), T_B / (j.m_dry * g), h_loss, h_pump, p_g,
                     p_g + e.p_atm, Q, P, P / h.eta], axis=1)


def python_math_point(params, d1, d2, z):
    """Pure-Python per-point version of the thesis formulas (Appendix B's loop body)."""
    e, j, h = params.env, params.jetpack, params.hydraulics
    A1 = math.pi * d1 * d1 / 4
    A2 = math.pi * d2 * d2 / 4
    m = j.m_dry + j.kappa * e.rho * A1 * z
    mdot = math.sqrt(m * e.g * e.rho * A2)
    vf = mdot / (e.rho * 2 * A2)
    vh = mdot / (e.rho * A1)
    Re = vh * d1 / e.nu
    hl = h.f * h.L * vh * vh / (2 * d1 * e.g)
    hp = 1.2 * vf * vf / (2 * e.g) + z + hl
    p = e.rho * e.g * hp
    return mdot, vf, vh, Re, hl, hp, p, p * mdot / e.rho


def best(fn, repeat):
    ts = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return min(ts), out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="points per axis (default 1000)")
    ap.add_argument("--loop-points", type=int, default=20000,
                    help="points run by the Python loops, scaled to the grid (default 20000)")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    n = a.n
    D1g, D2g = np.meshgrid(np.linspace(0.08, 0.15, n), np.linspace(0.03, 0.08, n),
                           indexing="ij")
    D1, D2 = D1g.reshape(-1), D2g.reshape(-1)
    N = D1.size
    print(f"{n} x {n} = {N} points, hover at 10 m, {os.cpu_count()} cores")
    os.environ["JETOCP_CACHE"] = tempfile.mkdtemp(prefix="jetocp-bench-cache-")
    for params in (thesis(), default()):
        print(f"\n== preset '{params.name}' (friction {params.model.friction}, exit area "
              f"{params.model.exit_area})")
        sizing._mapped.cache_clear()
        t = time.perf_counter()
        sizing._eval_points(params, D1[:10], D2[:10], 10.0, compile=True)
        t_compile = time.perf_counter() - t
        t_cc, q_cc = best(lambda: sizing._eval_points(params, D1, D2, 10.0, compile=True)[0],
                          a.repeat)
        t_vm, q_vm = best(lambda: sizing._eval_points(params, D1, D2, 10.0, compile=False)[0],
                          a.repeat)
        grid = sizing.Grid(D1g[:, 0], D2g[0], 10.0)
        t_sw, sw = best(lambda: sizing.sweep(params, grid, progress=False), a.repeat)
        t_np, q_np = best(lambda: numpy_sweep(params, D1, D2, 10.0), a.repeat)
        rel = np.max(np.abs(q_np - q_cc) / np.abs(q_cc))
        if not rel < 1e-12:
            print(f"!! numpy and CasADi disagree: max relative difference {rel:.3g}")
            return 1
        if not np.array_equal(q_vm, q_cc):
            print(f"   (compiled vs VM: max relative difference "
                  f"{np.max(np.abs(q_vm - q_cc) / np.abs(q_cc)):.2g})")
        k = min(a.loop_points, N)
        F = sizing.point_function(params.model)
        pv = params.vector()
        t = time.perf_counter()
        for i in range(k):
            F(D1[i], D2[i], 10.0, pv)
        t_loop_ca = (time.perf_counter() - t) * N / k
        t_loop_py = None
        if params.model.exit_area == "thesis" and params.model.friction == "fixed":
            t = time.perf_counter()
            for i in range(k):
                python_math_point(params, D1[i], D2[i], 10.0)
            t_loop_py = (time.perf_counter() - t) * N / k
        print(f"   numpy hand-vectorised                {t_np:8.3f} s   1.00 x")
        print(f"   jetocp mapped Function, compiled C   {t_cc:8.3f} s   {t_cc / t_np:5.2f} x "
              f"numpy   (one-off C compile {t_compile:.2f} s, cached on disk)")
        print(f"   jetocp mapped Function, CasADi VM    {t_vm:8.3f} s   {t_vm / t_np:5.2f} x numpy")
        print(f"   jetocp sweep() (+margins, feasible)  {t_sw:8.3f} s   {t_sw / t_np:5.2f} x numpy")
        print(f"   Python loop, CasADi call per point   {t_loop_ca:8.1f} s   "
              f"{t_loop_ca / t_np:5.0f} x numpy   (timed on {k} points, scaled)")
        if t_loop_py is not None:
            print(f"   Python loop, math per point (App. B) {t_loop_py:8.1f} s   "
                  f"{t_loop_py / t_np:5.0f} x numpy   (timed on {k} points, scaled; 8 "
                  f"quantities only)")
        print(f"   agreement numpy vs jetocp: max relative difference {rel:.2g} over "
              f"{q_np.shape[1]} quantities")
    return 0


if __name__ == "__main__":
    sys.exit(main())
