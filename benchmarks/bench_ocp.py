"""Benchmark: the canonical minimum-energy take-off (thesis preset, z_f 10 m, |dṁ/dt| <= 50,
T free in [1, 60] s) solved in one run by

1. jetocp (``TrajectoryProblem``: SX, IPOPT exact Hessian),
2. rockit (dev-only extra) with the same N, method, scaling, initial guess and model Function
   (``expand=True``, rockit's fastest documented setting),
3. a scipy baseline: SLSQP on a piecewise-constant control with ``solve_ivp`` shooting and exact
   forward sensitivities (variational equations; no finite differences),

then the re-solve of the built jetocp problem with changed altitude, mass and rate limit.
Prints objectives, build and solve times and the ratios.

    python benchmarks/bench_ocp.py [--N 100] [--method collocation|multiple_shooting]
                                   [--repeat 3] [--skip-scipy]
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import casadi as ca
import numpy as np

from jetocp import steady
from jetocp.models import models
from jetocp.ocp import OCPSpec, TrajectoryProblem, Transcription, _augmented
from jetocp.params import thesis

P = thesis()
SPEC = OCPSpec()


def smooth_guess(N: int, T: float) -> dict[str, np.ndarray]:
    """The same initial guess for every tool (jetocp's 'smooth' guess)."""
    s = np.linspace(0, 1, N + 1)
    m0, mf = steady.takeoff_mdot(P), steady.hover_mdot(P, SPEC.z_f)
    sm = 3 * s ** 2 - 2 * s ** 3
    z = SPEC.z_f * sm
    v = SPEC.z_f * (6 * s - 6 * s ** 2) / T
    md = np.minimum(m0 + (mf - m0) * sm + 0.15 * mf * np.sin(np.pi * s), SPEC.mdot_max)
    r = np.clip(np.diff(md) / (T / N), -SPEC.mdot_rate_max, SPEC.mdot_rate_max)
    return dict(s=s, z=z, v=v, mdot=md, rate=r)


# --- 1. jetocp ------------------------------------------------------------------------------
def run_jetocp(tr: Transcription) -> dict[str, float]:
    t0 = time.perf_counter()
    prob = TrajectoryProblem(P, SPEC, tr)
    r = prob.solve(verify=False)
    total = time.perf_counter() - t0
    assert r.success, r.status
    return dict(E=r.energy_J, T=r.final_time_s, build=prob.build_time_s, solve=r.solve_time_s,
                total=total, iters=r.iterations, prob=prob, res=r)


# --- 2. rockit ------------------------------------------------------------------------------
def run_rockit(tr: Transcription) -> dict[str, float]:
    import rockit
    t0 = time.perf_counter()
    mdl = _augmented(P, "jetpack_1d")
    p = P.vector()
    ocp = rockit.Ocp(T=rockit.FreeTime(SPEC.T_guess))
    z = ocp.state(scale=SPEC.z_f)
    vz = ocp.state(scale=5.0)
    md = ocp.state(scale=SPEC.mdot_max / 2)
    E = ocp.state(scale=1e4)
    r = ocp.control(scale=SPEC.mdot_rate_max)
    x = ca.vertcat(z, vz, md)
    xdot = mdl.f(x, r, p)
    ocp.set_der(z, xdot[0])
    ocp.set_der(vz, xdot[1])
    ocp.set_der(md, xdot[2])
    ocp.set_der(E, mdl.power(x, p))
    acc = mdl.acc(x, p)
    g = P.env.g
    ocp.subject_to(ocp.at_t0(z) == 0)
    ocp.subject_to(ocp.at_t0(vz) == 0)
    ocp.subject_to(ocp.at_t0(E) == 0)
    ocp.subject_to(ocp.at_t0(acc) / g == 0)               # thrust = weight: take-off flow
    ocp.subject_to(ocp.at_tf(z) == SPEC.z_f)
    ocp.subject_to(ocp.at_tf(vz) == 0)
    ocp.subject_to(ocp.at_tf(acc) / g == 0)               # hover flow
    ocp.subject_to(SPEC.mdot_min <= (md <= SPEC.mdot_max))
    ocp.subject_to(-SPEC.mdot_rate_max <= (r <= SPEC.mdot_rate_max))
    ocp.subject_to(z >= SPEC.z_min)
    ocp.subject_to(SPEC.T_min <= (ocp.T <= SPEC.T_max))
    ocp.add_objective(ocp.at_tf(E))
    ocp.solver("ipopt", {"expand": True, "print_time": False, "ipopt.print_level": 0,
                         "ipopt.sb": "yes", "ipopt.tol": tr.tol})
    if tr.method == "collocation":
        method = rockit.DirectCollocation(N=tr.N, degree=tr.degree, scheme=tr.scheme)
    else:
        method = rockit.MultipleShooting(N=tr.N, M=tr.substeps, intg="rk")
    ocp.method(method)
    gs = smooth_guess(tr.N, SPEC.T_guess)
    ocp.set_initial(z, _on_grid(ocp, gs["z"]))
    ocp.set_initial(vz, _on_grid(ocp, gs["v"]))
    ocp.set_initial(md, _on_grid(ocp, gs["mdot"]))
    ocp.set_initial(r, _on_grid(ocp, np.append(gs["rate"], gs["rate"][-1])))
    sol = ocp.solve()
    total = time.perf_counter() - t0
    st = sol.stats
    # a second solve of the same transcribed problem isolates rockit's solve time
    t1 = time.perf_counter()
    ocp.solve()
    solve = time.perf_counter() - t1
    return dict(E=float(sol.value(ocp.at_tf(E))), T=float(sol.value(ocp.T)),
                build=total - solve, solve=solve, total=total,
                iters=int(st.get("iter_count", -1)))


def _on_grid(ocp, values: np.ndarray):
    # rockit interpolates a (time, value) table given as a pair of arrays
    t = np.linspace(0, SPEC.T_guess, values.size)
    return ca.interpolant("g", "linear", [t], values)(ocp.t)


# --- 3. scipy SLSQP with exact forward sensitivities -----------------------------------------
def run_scipy(N: int, maxiter: int = 500) -> dict[str, float]:
    from scipy.integrate import solve_ivp
    from scipy.optimize import minimize
    t0 = time.perf_counter()
    mdl = _augmented(P, "jetpack_1d")
    p = P.vector()
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u")
    f = ca.vertcat(mdl.f(x, u, p), mdl.power(x, p))          # [z, v, ṁ, E]'
    xe = ca.SX.sym("xe", 4)
    fe = ca.substitute(f, x, xe[:3])
    F = ca.Function("F", [xe, u], [fe, ca.jacobian(fe, xe), ca.jacobian(fe, u)])
    m0 = steady.takeoff_mdot(P)
    mf = steady.hover_mdot(P, SPEC.z_f)
    nw = N + 1                       # w = [r_0..r_{N-1}, T]
    cache: dict[str, object] = {}

    def simulate(w: np.ndarray):
        key = w.tobytes()
        if cache.get("key") == key:
            return cache["val"]
        r, T = w[:N], w[N]
        h = T / N
        X = np.array([0.0, 0.0, m0, 0.0])
        S = np.zeros((4, nw))        # dX/dw
        nodes, sens = [X.copy()], [S.copy()]
        for k in range(N):
            def rhs(tau, y, k=k):
                xk, Sk = y[:4], y[4:].reshape(4, nw)
                fv, fx, fu = (np.array(a) for a in F(xk, r[k]))
                fv = fv.ravel()
                dS = h * (fx @ Sk)
                dS[:, k] += h * fu.ravel()
                dS[:, N] += fv / N                   # d(h f)/dT = f/N
                return np.concatenate([h * fv, dS.ravel()])
            sol = solve_ivp(rhs, (0.0, 1.0), np.concatenate([X, S.ravel()]), method="RK45",
                            rtol=1e-8, atol=1e-10)
            X, S = sol.y[:4, -1], sol.y[4:, -1].reshape(4, nw)
            nodes.append(X.copy())
            sens.append(S.copy())
        val = (np.array(nodes), np.array(sens))
        cache.update(key=key, val=val)
        return val

    # the same scaling jetocp and rockit get: rates by the rate limit, T by its guess,
    # energy by 1e4 J, altitudes by z_f, flows by half the pump limit
    ws = np.append(np.full(N, SPEC.mdot_rate_max), SPEC.T_guess)
    zs, ms, Es = SPEC.z_f, SPEC.mdot_max / 2, 1e4
    sim = lambda v: simulate(v * ws)
    obj = lambda v: sim(v)[0][-1, 3] / Es
    jac = lambda v: sim(v)[1][-1, 3] * ws / Es
    cons = [
        {"type": "eq", "fun": lambda v: np.array([(sim(v)[0][-1, 0] - SPEC.z_f) / zs,
                                                  sim(v)[0][-1, 1] / 5.0,
                                                  (sim(v)[0][-1, 2] - mf) / ms]),
         "jac": lambda v: sim(v)[1][-1, :3] * ws / np.array([[zs], [5.0], [ms]])},
        {"type": "ineq", "fun": lambda v: (sim(v)[0][1:, 0] - SPEC.z_min) / zs,
         "jac": lambda v: sim(v)[1][1:, 0] * ws / zs},
        {"type": "ineq", "fun": lambda v: np.concatenate([sim(v)[0][1:, 2] - SPEC.mdot_min,
                                                          SPEC.mdot_max - sim(v)[0][1:, 2]]) / ms,
         "jac": lambda v: np.vstack([sim(v)[1][1:, 2], -sim(v)[1][1:, 2]]) * ws / ms},
    ]
    gs = smooth_guess(N, SPEC.T_guess)
    v0 = np.append(gs["rate"], SPEC.T_guess) / ws
    bounds = [(-1.0, 1.0)] * N + [(SPEC.T_min / SPEC.T_guess, SPEC.T_max / SPEC.T_guess)]
    t1 = time.perf_counter()
    res = minimize(obj, v0, jac=jac, bounds=bounds, constraints=cons, method="SLSQP",
                   options={"maxiter": maxiter, "ftol": 1e-10})
    t2 = time.perf_counter()
    res.x = res.x * ws
    X, _ = simulate(res.x)
    viol = max(abs(X[-1, 0] - SPEC.z_f), abs(X[-1, 1]), abs(X[-1, 2] - mf))
    return dict(E=float(X[-1, 3]), T=float(res.x[N]), build=t1 - t0, solve=t2 - t1,
                total=t2 - t0, iters=int(res.nit), success=bool(res.success),
                message=res.message, viol=viol)


# --- 4. re-solves ---------------------------------------------------------------------------
def resolves(prob: TrajectoryProblem, first, first_total: float, repeat: int = 3
             ) -> list[tuple[str, float, int, float]]:
    rows = []
    changes = [
        ("z_f 10 -> 12 m", dict(spec=prob.spec.replace(z_f=12.0))),
        ("z_f 10 -> 15 m", dict(spec=prob.spec.replace(z_f=15.0))),
        ("m_dry 77 -> 90 kg", dict(params=P.override({"jetpack.m_dry": 90.0}))),
        ("rate 50 -> 40 kg/s2", dict(spec=prob.spec.replace(mdot_rate_max=40.0))),
        ("z_f 10 -> 8 m", dict(spec=prob.spec.replace(z_f=8.0))),
    ]
    for label, kw in changes:
        dts = []
        for _ in range(repeat):         # best of `repeat`, like the first build + solve
            t0 = time.perf_counter()
            r = prob.solve(warm=first, verify=False, **kw)
            dts.append(time.perf_counter() - t0)
        dt = min(dts)
        assert r.success, (label, r.status)
        rows.append((label, dt, r.iterations, r.energy_J))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=100)
    ap.add_argument("--method", default="collocation", choices=("collocation",
                                                                "multiple_shooting"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-scipy", action="store_true")
    a = ap.parse_args()
    tr = Transcription(method=a.method, N=a.N)
    print(f"canonical take-off, thesis preset, N = {a.N}, {a.method}"
          + (f" ({tr.scheme} degree {tr.degree})" if a.method == "collocation" else
             f" (RK4, {tr.substeps} steps/interval)") + f", best of {a.repeat}")
    J = [run_jetocp(tr) for _ in range(a.repeat)]
    R = [run_rockit(tr) for _ in range(a.repeat)]
    j = min(J, key=lambda d: d["total"])
    r = min(R, key=lambda d: d["total"])
    print("build = everything before IPOPT starts (rockit: first solve minus a repeated solve)")
    print(f"{'tool':<10}{'energy [J]':>14}{'T [s]':>10}{'build [s]':>11}{'solve [s]':>11}"
          f"{'total [s]':>11}{'iters':>7}")
    for name, d in (("jetocp", j), ("rockit", r)):
        print(f"{name:<10}{d['E']:>14.2f}{d['T']:>10.5f}{d['build']:>11.3f}{d['solve']:>11.3f}"
              f"{d['total']:>11.3f}{d['iters']:>7d}")
    s = None
    if not a.skip_scipy:
        s = run_scipy(a.N)
        conv = "converged" if s["success"] else f"NOT converged: {s['message']}"
        print(f"{'scipy':<10}{s['E']:>14.2f}{s['T']:>10.5f}{s['build']:>11.3f}{s['solve']:>11.3f}"
              f"{s['total']:>11.3f}{s['iters']:>7d}  ({conv}, end-state violation "
              f"{s['viol']:.1e})")
    print()
    print(f"same optimum: rockit/jetocp energy - 1 = {r['E'] / j['E'] - 1:+.2e}"
          + (f", scipy/jetocp - 1 = {s['E'] / j['E'] - 1:+.2e}" if s else "")
          + "  (scipy: piecewise-constant control, i.e. the multiple-shooting optimum)")
    print(f"build + solve: rockit / jetocp = {r['total'] / j['total']:.1f}x"
          + (f", scipy / jetocp = {s['total'] / j['total']:.0f}x" if s else "")
          + f"   (aim >= 5x vs rockit)")
    print(f"median jetocp build+solve {statistics.median(d['total'] for d in J):.3f} s, "
          f"rockit {statistics.median(d['total'] for d in R):.3f} s")
    print()
    prob, first = j["prob"], j["res"]
    rows = resolves(prob, first, j["total"], a.repeat)
    j0 = J[0]
    print(f"re-solve of the built jetocp problem (warm start from the first result, best of "
          f"{a.repeat}), vs the best "
          f"build + first solve ({j['total']:.3f} s) and its cold solve alone "
          f"({j['solve']:.3f} s):")
    for label, dt, it, E in rows:
        print(f"  {label:<22}{dt:8.4f} s {it:4d} iters  E = {E:10.1f} J   "
              f"{j['total'] / dt:6.1f}x vs first, {j['solve'] / dt:5.1f}x vs cold solve")
    med = statistics.median(dt for _, dt, _, _ in rows)
    print(f"median re-solve {med:.4f} s: {j['total'] / med:.1f}x faster than the first "
          f"build + solve (aim >= 10x), {j['solve'] / med:.1f}x than a cold solve")
    print(f"  ('first' = TrajectoryProblem(...) + solve() on a new problem: the feasibility "
          f"checks, the transcription, nlpsol's derivative generation ({j['build']:.3f} s) and "
          f"the solve from the initial guess. The very first problem of this process took "
          f"{j0['total']:.3f} s, {j0['total'] / med:.1f}x the re-solve: it also loads the IPOPT "
          f"plugin and builds the model Functions once.)")


if __name__ == "__main__":
    main()
