"""One transcribed OCP, built once and solvable many times (:class:`TrajectoryProblem`)."""
from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from .. import interrupts, sizing, steady
from ..errors import InputError, SolverError
from ..models import models
from ..params import Parameters, numeric_names
from .conditions import _boundary, check_feasible, flow_floor, sizing_at_hover
from .model import _augmented, _model_dim, _pidx
from .result import OCPResult
from .spec import CodesignSpec, OCPSpec, Transcription, _SIZING_Q, _SIZING_ROWS
from .verify import _target, resimulate, settling_time


class _IterationProgress(ca.Callback):
    """IPOPT's iteration callback: advances ``bar`` (a :class:`jetocp.output.Progress`, set for
    the duration of one solve, or None) once per iteration, so a long solve shows it is
    working. It only observes: the iterates are not changed and IPOPT is never stopped."""

    def __init__(self, nlp: Mapping[str, Any]):
        ca.Callback.__init__(self)
        self._n = {"x": nlp["x"].shape[0], "lam_x": nlp["x"].shape[0], "g": nlp["g"].shape[0],
                   "lam_g": nlp["g"].shape[0], "lam_p": nlp["p"].shape[0], "f": 1}
        self.bar: Any = None
        self.construct("ipopt_iterations", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = self._n.get(ca.nlpsol_out(i))
        return ca.Sparsity.dense(n) if n is not None else ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> list[int]:
        if self.bar is not None:
            self.bar.update(1)
        return [0]


#: Peak memory of a built and solved NLP — the expanded graph, its derivatives and IPOPT's KKT
#: factor — as a·p + b·p² bytes in p = N·(degree + 1) collocation points and nodes (multiple
#: shooting: N·(4·substeps + 1) RK4 stages and nodes), by model dimension: (a, b). The factor
#: grows faster than p in 2D and 3D. Measured (VmHWM of the process; degree 3 unless said):
#: 1D 75-112 KB per point (N 400-5000, degree 9, shooting; 1.5 GiB at N = 5000); 2D 71, 274,
#: 817 MB at N = 100, 300, 600; 3D 41 (degree 1), 124 (N = 30, degree 9), 120, 625, 3135 MB
#: at N = 100, 300, 600. Every measurement lies below the estimate, within a factor 2 of it.
_OCP_MEMORY = {1: (125e3, 0.0), 2: (200e3, 100.0), 3: (320e3, 480.0)}


def ocp_memory(spec: OCPSpec, tr: Transcription) -> float:
    """Estimated peak bytes of one :class:`TrajectoryProblem` (build and solve)."""
    per_interval = tr.degree + 1 if tr.method == "collocation" else 4 * tr.substeps + 1
    p = tr.N * per_interval
    a, b = _OCP_MEMORY[_model_dim(spec.model)]
    return a * p + b * p * p


def check_ocp_memory(spec: OCPSpec, tr: Transcription, codesign: CodesignSpec | None = None,
                     mesh_check: bool = False) -> float:
    """InputError (exit 2) naming the estimate and the limit when the problem — with the second
    mesh (N/2) or a co-design grid problem built beside it — would not fit in memory
    (:func:`jetocp.resources.check_memory`); returns the estimate [bytes]."""
    from ..resources import check_memory
    one = ocp_memory(spec, tr)
    beside = ocp_memory(spec, tr.replace(N=max(2, tr.N // 2))) if mesh_check else 0.0
    if codesign is not None and codesign.grid_D1 > 0 and codesign.grid_D2 > 0:
        beside = max(beside, one)
    how = (f"collocation degree {tr.degree}" if tr.method == "collocation" else
           f"multiple shooting, {tr.substeps} RK4 step(s) per interval")
    check_memory(one + beside, f"optimise: {spec.model}, N = {tr.N} intervals, {how}"
                 + (" (and the N/2 mesh check)" if mesh_check else ""),
                 "use fewer intervals (transcription.N) or a lower degree")
    return one + beside


#: Collocation of degree <= 2: z_c − z_min >= −θ·((z_k − z_min) + (z_k+1 − z_min)) (_build).
Z_COLL_THETA = 0.5


class TrajectoryProblem:
    """One transcribed OCP, built once and solvable many times.

    >>> prob = TrajectoryProblem(thesis(), OCPSpec(), Transcription(N=100))
    >>> r1 = prob.solve()                                  # build + cold solve
    >>> r2 = prob.solve(spec=prob.spec.replace(z_f=12.0), warm=r1)  # same NLP, new numbers

    What may change between solves without a rebuild: every numeric field of :class:`OCPSpec`
    and :class:`CodesignSpec` (bounds, altitudes, limits, weights) and every numeric parameter
    (``Parameters.vector()``). Structural fields (model, start, end, whether a jet-velocity path
    limit exists, co-design on/off, the conventions) need a new problem.
    """

    def __init__(self, params: Parameters, spec: OCPSpec | None = None,
                 transcription: Transcription | None = None,
                 codesign: CodesignSpec | None = None):
        self.params = params
        self.spec = spec or OCPSpec()
        self.tr = transcription or Transcription()
        self.codesign = codesign
        check_feasible(params, self.spec, self.tr, codesign)
        check_ocp_memory(self.spec, self.tr)
        self.model = _augmented(params, self.spec.model)
        self._solvers: dict[bool, Any] = {}
        self._iterations: _IterationProgress | None = None
        self._signal_maps: tuple[ca.Function, ca.Function] | None = None
        t0 = time.perf_counter()
        self._build()
        self.build_time_s = time.perf_counter() - t0

    # -- structure ------------------------------------------------------------------------
    def _structure(self, spec: OCPSpec, codesign: CodesignSpec | None) -> tuple:
        return (spec.model, spec.start, spec.end, math.isfinite(spec.jet_velocity_max),
                math.isfinite(spec.power_max), codesign is not None)

    def _scales(self) -> tuple[np.ndarray, np.ndarray, float]:
        s, names = self.spec, self.model.state_names
        xs = np.ones(len(names))
        for i, n in enumerate(names):
            if n in ("x", "y"):
                xs[i] = max(10.0, s.v_f * s.T_guess / 2 if s.end == "cruise" else 10.0)
            elif n == "z":
                xs[i] = max(s.z_f, s.z0, 1.0)
            elif n.startswith("v_"):
                xs[i] = max(s.v_f if s.end == "cruise" else 0.0, 5.0)
            elif n == "mdot":
                xs[i] = max(s.mdot_max / 2, 1.0) if math.isfinite(s.mdot_max) else 50.0
            else:
                xs[i] = 0.5
        us = np.array([max(s.mdot_rate_max, 1.0)] + [0.5] * (len(self.model.control_names) - 1))
        return xs, us, s.T_guess

    def _build(self) -> None:
        tr, spec, mdl = self.tr, self.spec, self.model
        cvodes = tr.method == "multiple_shooting" and tr.integrator == "cvodes"
        # SX: the whole NLP is one expanded graph (slower to build, fastest to iterate and
        # re-solve); MX: calls of the mapped SX interval Functions (fast build, slower iterations)
        S = ca.MX if (cvodes or tr.expand == "mx") else ca.SX
        nx, nu, N = len(mdl.state_names), len(mdl.control_names), tr.N
        xs, us, Ts = self._scales()
        self._xs, self._us, self._Ts = xs, us, Ts
        np_ = len(numeric_names())
        d = tr.degree if tr.method == "collocation" else 0
        Xs = S.sym("X", nx, N + 1)
        Us = S.sym("U", nu, N)
        Xcs = S.sym("Xc", nx, d * N) if d else S(nx, 0)
        Tv = S.sym("T")
        design_names = ["D1", "D2"] if self.codesign is not None else []
        self._dscale = np.array([0.1] * len(design_names))
        Dv = S.sym("D", len(design_names))
        Pm = S.sym("p", np_)
        # (energy weight, time weight [J/s], 3D cruise heading [rad]): numbers a re-solve changes
        W = S.sym("wts", 3)
        p_used = Pm
        if design_names:
            parts = [Pm[i] for i in range(np_)]
            parts[_pidx("jetpack.D1")] = Dv[0] * self._dscale[0]
            parts[_pidx("jetpack.D2")] = Dv[1] * self._dscale[1]
            p_used = ca.vertcat(*parts)
        xsD, usD = ca.DM(xs), ca.DM(us)
        X = Xs * ca.repmat(xsD, 1, N + 1)
        U = Us * ca.repmat(usD, 1, N)
        T = Tv * Ts
        h = T / N
        g_blocks: list[tuple[str, Any]] = []
        # power is scaled so the energy quadrature is O(1)
        P_ref = float(steady.hover_point(self.params, max(spec.z_f, spec.z0))["pump_power_W"])
        self._E_ref = P_ref * Ts
        self._P_ref = P_ref
        xa, ua, pa = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", np_)
        # one expression for the dynamics and the pump power, with the subexpressions they
        # share (the hydraulics) merged: a smaller graph at every collocation point / RK4 stage,
        # so nlpsol's derivative generation and every evaluation are cheaper
        f_aug = ca.Function("faug", [xa, ua, pa], [ca.cse(ca.vertcat(mdl.f(xa, ua, pa),
                                                                     mdl.power(xa, pa) / P_ref))])
        if tr.method == "multiple_shooting":
            F = self._interval_map(f_aug, nx, nu, np_, N, cvodes)
            xn, q = F(X[:, :N], U, ca.repmat(h, 1, N), ca.repmat(p_used, 1, N))
            gaps = (Xs[:, 1:] - xn / ca.repmat(xsD, 1, N))
            g_blocks.append(("dynamics", ca.vec(gaps)))
            E_scaled = ca.sum2(q)
        else:
            tau = np.append(0, ca.collocation_points(d, tr.scheme))
            C = np.zeros((d + 1, d + 1))
            Dc = np.zeros(d + 1)
            B = np.zeros(d + 1)
            for j in range(d + 1):
                pj = np.poly1d([1.0])
                for r in range(d + 1):
                    if r != j:
                        pj = np.convolve(pj, np.poly1d([1, -tau[r]])) / (tau[j] - tau[r])
                pj = np.poly1d(pj)
                Dc[j] = pj(1.0)
                dp = np.polyder(pj)
                for r in range(d + 1):
                    C[j, r] = dp(tau[r])
                B[j] = np.polyint(pj)(1.0)
            Xc = Xcs * ca.repmat(xsD, 1, d * N)
            fm = f_aug.map(d * N)
            Ucol = ca.repmat(U, d, 1)
            Ucol = ca.reshape(Ucol, nu, d * N)
            fc = fm(Xc, Ucol, ca.repmat(p_used, 1, d * N))
            # collocation equations, in scaled states: Σ_r C[r,j] X_r = h f(X_j)
            coll = []
            q_all = fc[nx, :]
            Xnext = Dc[0] * Xs[:, :N]
            for j in range(1, d + 1):
                cols = slice(j - 1, d * N, d)
                acc_ = C[0, j] * Xs[:, :N]
                for r in range(1, d + 1):
                    acc_ = acc_ + C[r, j] * Xcs[:, slice(r - 1, d * N, d)]
                coll.append(acc_ - ca.repmat(h, nx, N) * fc[:nx, cols] / ca.repmat(xsD, 1, N))
                Xnext = Xnext + Dc[j] * Xcs[:, cols]
            g_blocks.append(("collocation", ca.vec(ca.vertcat(*coll))))
            g_blocks.append(("continuity", ca.vec(Xs[:, 1:] - Xnext)))
            if d <= 2:
                # Degree <= 2: the altitude bound at the collocation points is relaxed in
                # proportion to the height of the interval's nodes above z_min (exact at the
                # nodes):  z_c − z_min >= −θ·((z_k − z_min) + (z_k+1 − z_min)).
                # A quadratic cannot follow a lift-off from rest (z ~ t³): it dips below z(0)
                # at the first collocation point (z(τ1) = k τ1² (1/2 − τ2) < 0), so the exact
                # bound delayed the take-off by a whole interval (+0.35 % energy with Legendre,
                # +0.63 % with Radau at N = 100). A wait on the surface (both nodes at z_min)
                # keeps the exact bound. Degree >= 3 represents the cubic and keeps the plain
                # bound (relaxing it there lets the optimum dip under the surface between the
                # nodes, where the free-flight mass m(z) is lighter, and made fixed-T waits
                # degenerate). The re-simulation, with the water surface, checks between nodes.
                iz = mdl.iz
                zk = ca.reshape(ca.repmat(Xs[iz, :N], d, 1), 1, d * N)
                zk1 = ca.reshape(ca.repmat(Xs[iz, 1:], d, 1), 1, d * N)
                g_blocks.append(("altitude_collocation",
                                 ca.vec(Xcs[iz, :] + Z_COLL_THETA * (zk + zk1))))
            # energy quadrature on the collocation points alone: their own interpolatory rule
            # (Gauss or Radau weights). Interpolating through τ = 0 too (weights B) would drop
            # B[0], which is zero for Legendre and for Radau with d >= 2 but 1/2 for Radau d = 1
            # (implicit Euler): it halved the energy there.
            Bq = np.zeros(d)
            for j in range(d):
                lj = np.poly1d([1.0])
                for r in range(d):
                    if r != j:
                        lj = np.poly1d(np.convolve(lj, np.poly1d([1, -tau[r + 1]]))
                                       / (tau[j + 1] - tau[r + 1]))
                Bq[j] = np.polyint(lj)(1.0)
            Bw = np.tile(Bq, N)
            E_scaled = h * ca.mtimes(q_all, ca.DM(Bw))
        # boundary equilibria
        b = _boundary(self.params, spec)
        acc0 = mdl.acc(X[:, 0], p_used)
        accf = mdl.acc(X[:, N], p_used)
        g0 = ca.vertcat(*[acc0[i] for i in b.eq0]) / self.params.env.g
        if spec.end == "cruise" and _model_dim(spec.model) == 3:
            # along-track and vertical balance at the heading (an NLP parameter, so a re-solve
            # with another heading_f stays consistent; see _boundary)
            c, s_ = ca.cos(W[2]), ca.sin(W[2])
            gf = ca.vertcat(c * accf[0] + s_ * accf[1], accf[2]) / self.params.env.g
        else:
            gf = ca.mtimes(ca.DM(b.eqf_dir), accf) / self.params.env.g
        g_blocks.append(("start_equilibrium", g0))
        g_blocks.append(("end_equilibrium", gf))
        hydm = mdl.hyd.map(N + 1)
        if math.isfinite(spec.jet_velocity_max) or math.isfinite(spec.power_max):
            hy = hydm(X, ca.repmat(p_used, 1, N + 1))
        if math.isfinite(spec.jet_velocity_max):
            g_blocks.append(("jet_velocity", ca.vec(hy[0]) / 10.0))
        if math.isfinite(spec.power_max):
            g_blocks.append(("pump_power", ca.vec(hy[4]) / P_ref))
        if design_names:
            # the sizing module's own hover quantities (one definition of the Chapter-5
            # conditions), at the final altitude of the chosen D1, D2
            q = sizing.point_function(self.params.model)(Dv[0] * self._dscale[0],
                                                          Dv[1] * self._dscale[1],
                                                          X[mdl.iz, N], p_used)
            g_blocks.append(("sizing", ca.vertcat(*[q[_SIZING_Q.index(n)] / sc
                                                    for n, sc in _SIZING_ROWS])))
        E = E_scaled * P_ref
        J = (W[0] * E + W[1] * T) / self._E_ref
        w = ca.vertcat(Tv, ca.vec(Xs), ca.vec(Us), ca.vec(Xcs), Dv)
        g = ca.vertcat(*[gb for _, gb in g_blocks])
        self._g_blocks = [(n, gb.shape[0]) for n, gb in g_blocks]
        self._nlp = {"x": w, "f": J, "g": g, "p": ca.vertcat(Pm, W)}
        self._aux = ca.Function("aux", [w, ca.vertcat(Pm, W)], [E, T, p_used])
        self._shapes = dict(nx=nx, nu=nu, N=N, d=d, nd=len(design_names))
        self._design_names = design_names
        self._boundary_cache = b
        self._make_solver("primary")

    def _active_design(self, params: Parameters, spec: OCPSpec, cd: CodesignSpec,
                       D: np.ndarray) -> tuple[list[str], dict[str, float]]:
        """The sizing quantities at the final hover of the chosen size, and which conditions and
        diameter bounds hold the optimum (value within 1e-6 relative of its limit)."""
        pd = params.override({"jetpack.D1": float(D[0]), "jetpack.D2": float(D[1])})
        s = sizing_at_hover(pd, spec.z_f)
        checks = [("jet velocity <= max", s["jet_velocity_m_s"], cd.jet_velocity_max),
                  ("hose velocity <= max", s["hose_velocity_m_s"], cd.hose_velocity_max),
                  ("weight ratio >= min", s["weight_ratio"], cd.weight_ratio_min),
                  ("absolute pump pressure <= max", s["pump_pressure_abs_Pa"],
                   cd.pressure_abs_max),
                  ("Reynolds number >= min", s["reynolds"], cd.reynolds_min),
                  ("D1 lower bound", D[0], cd.D1_min), ("D1 upper bound", D[0], cd.D1_max),
                  ("D2 lower bound", D[1], cd.D2_min), ("D2 upper bound", D[1], cd.D2_max)]
        active = [n for n, v, lim in checks if abs(v - lim) <= 1e-6 * max(abs(lim), 1e-12)]
        return active, s

    def _interval_map(self, f_aug: ca.Function, nx: int, nu: int, np_: int, N: int,
                      cvodes: bool) -> ca.Function:
        """One multiple-shooting interval (x, u, h, p) -> (x_next, ∫P/P_ref dt), mapped over N."""
        tr = self.tr
        x, u, hh, p = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h"), \
            ca.SX.sym("p", np_)
        if cvodes:
            xq = f_aug(x, u, p)
            dae = {"x": x, "p": ca.vertcat(u, hh, p), "ode": hh * xq[:nx], "quad": hh * xq[nx]}
            I = ca.integrator("I", "cvodes", dae, 0.0, 1.0,
                              {"abstol": 1e-10, "reltol": 1e-10})
            xm, um, hm, pm = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h"), \
                ca.MX.sym("p", np_)
            r = I(x0=xm, p=ca.vertcat(um, hm, pm))
            F1 = ca.Function("F", [xm, um, hm, pm], [r["xf"], r["qf"]])
            return F1.map(N)
        M = tr.substeps
        dt = hh / M
        xk, q = x, 0
        for _ in range(M):
            k1 = f_aug(xk, u, p)
            k2 = f_aug(xk + dt / 2 * k1[:nx], u, p)
            k3 = f_aug(xk + dt / 2 * k2[:nx], u, p)
            k4 = f_aug(xk + dt * k3[:nx], u, p)
            step = dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            xk = xk + step[:nx]
            q = q + step[nx]
        return ca.Function("F", [x, u, hh, p], [xk, q]).map(N)

    def _make_solver(self, kind: str) -> Any:
        """'primary': IPOPT set up for warm starts (primal-dual start, small barrier parameter),
        used for every solve — from a previous result, and also from the initial guess with
        zero multipliers, which on all bundled scenarios but one converges in fewer iterations than
        IPOPT's default start; 'fallback': IPOPT's default start, built only if a primary solve
        fails (the failure is then retried once from the initial guess)."""
        if kind in self._solvers:
            return self._solvers[kind]
        # show_eval_warnings off: IPOPT handles a NaN at a trial point by backtracking; CasADi's
        # per-evaluation warnings would flood the terminal without telling the user anything
        opts: dict[str, Any] = {"print_time": False, "show_eval_warnings": False,
                                "ipopt.print_level": 0, "ipopt.sb": "yes",
                                "ipopt.tol": self.tr.tol, "ipopt.max_iter": self.tr.max_iter}
        if kind == "primary":
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                         "ipopt.warm_start_bound_push": 1e-9,
                         "ipopt.warm_start_bound_frac": 1e-9,
                         "ipopt.warm_start_slack_bound_push": 1e-9,
                         "ipopt.warm_start_slack_bound_frac": 1e-9,
                         "ipopt.warm_start_mult_bound_push": 1e-9})
        if self._iterations is None:      # one counter for both solvers, kept alive here
            self._iterations = _IterationProgress(self._nlp)
        opts["iteration_callback"] = self._iterations
        S = ca.nlpsol("ocp", "ipopt", self._nlp, opts)
        self._solvers[kind] = S
        return S

    # -- numbers --------------------------------------------------------------------------
    def _bounds(self, params: Parameters, spec: OCPSpec, cd: CodesignSpec | None
                ) -> dict[str, np.ndarray]:
        sh = self._shapes
        nx, nu, N, d, nd = sh["nx"], sh["nu"], sh["N"], sh["d"], sh["nd"]
        names = self.model.state_names
        lo = np.full(nx, -np.inf)
        hi = np.full(nx, np.inf)
        for i, n in enumerate(names):
            if n == "z":
                # the pack cannot fly above the hose length (no overshoot past it either)
                lo[i], hi[i] = spec.z_min, params.hydraulics.L
            elif n.startswith("v_"):
                lo[i], hi[i] = -spec.v_max, spec.v_max
            elif n == "mdot":
                lo[i], hi[i] = flow_floor(params, spec), spec.mdot_max
            elif n == "alpha":
                lo[i], hi[i] = -spec.alpha_max, spec.alpha_max
        ulim = np.array([spec.mdot_rate_max, spec.alpha_rate_max, spec.psi_rate_max][:nu])
        b = _boundary(params, spec)
        Xlo = np.tile(lo[:, None], (1, N + 1))
        Xhi = np.tile(hi[:, None], (1, N + 1))
        for arr in (Xlo, Xhi):
            m0, mf = ~np.isnan(b.x0), ~np.isnan(b.xf)
            arr[m0, 0] = b.x0[m0]
            arr[mf, N] = b.xf[mf]
        xs, us = self._xs, self._us
        # degree <= 2: z >= z_min at the collocation points is the row block
        # 'altitude_collocation' (see _build) instead of a bound
        lo_c = lo.copy()
        if any(name == "altitude_collocation" for name, _ in self._g_blocks):
            lo_c[names.index("z")] = -np.inf
        lbx = [np.array([spec.T_min / self._Ts]), (Xlo / xs[:, None]).ravel(order="F"),
               np.tile(-ulim / us, N), np.tile(lo_c / xs, d * N)]
        ubx = [np.array([spec.T_max / self._Ts]), (Xhi / xs[:, None]).ravel(order="F"),
               np.tile(ulim / us, N), np.tile(hi / xs, d * N)]
        if nd:
            lbx.append(np.array([cd.D1_min, cd.D2_min]) / self._dscale)
            ubx.append(np.array([cd.D1_max, cd.D2_max]) / self._dscale)
        lbg, ubg = [], []
        for name, n in self._g_blocks:
            if name == "jet_velocity":
                lbg.append(np.full(n, -np.inf))
                ubg.append(np.full(n, spec.jet_velocity_max / 10.0))
            elif name == "altitude_collocation":
                iz = self.model.iz
                lbg.append(np.full(n, spec.z_min * (1 + 2 * Z_COLL_THETA) / self._xs[iz]))
                ubg.append(np.full(n, np.inf))
            elif name == "pump_power":
                lbg.append(np.full(n, -np.inf))
                ubg.append(np.full(n, spec.power_max / self._P_ref))
            elif name == "sizing":
                lims = [(-np.inf, cd.jet_velocity_max), (-np.inf, cd.hose_velocity_max),
                        (cd.weight_ratio_min, np.inf), (-np.inf, cd.pressure_abs_max),
                        (cd.reynolds_min, np.inf)]
                sc = np.array([r[1] for r in _SIZING_ROWS])
                lbg.append(np.array([lo for lo, _ in lims]) / sc)
                ubg.append(np.array([hi for _, hi in lims]) / sc)
            else:
                lbg.append(np.zeros(n))
                ubg.append(np.zeros(n))
        if spec.minimise == "energy":
            wts = [1.0, 0.0]
        elif spec.minimise == "time":
            wts = [0.0, self._E_ref / self._Ts]
        else:
            wts = [1.0, spec.time_price]
        wts.append(spec.heading_f)
        return dict(lbx=np.concatenate(lbx), ubx=np.concatenate(ubx), lbg=np.concatenate(lbg),
                    ubg=np.concatenate(ubg), p=np.concatenate([params.vector(), wts]))

    def _guess(self, params: Parameters, spec: OCPSpec, cd: CodesignSpec | None,
               sim: Any = None) -> np.ndarray:
        sh = self._shapes
        nx, nu, N, d, nd = sh["nx"], sh["nu"], sh["N"], sh["d"], sh["nd"]
        b = _boundary(params, spec)
        T = float(np.clip(spec.T_guess, spec.T_min, spec.T_max))
        if sim is not None:
            # the closed loop's own duration: up to where it has settled at the target
            zf = float(np.nan_to_num(b.xf[self.model.iz], nan=spec.z_f))
            ts = settling_time(np.asarray(sim.t), np.asarray(sim.signals["z_m"]), zf)
            if math.isfinite(ts):
                T = float(np.clip(ts, spec.T_min, spec.T_max))
        s = np.linspace(0, 1, N + 1)
        tau_c = np.append(0, ca.collocation_points(d, self.tr.scheme)) if d else np.array([0.])
        sc = np.concatenate([(k + tau_c[1:]) / N for k in range(N)]) if d else np.zeros(0)

        def profile(ss: np.ndarray) -> np.ndarray:
            x = np.zeros((nx, ss.size))
            smooth = 3 * ss ** 2 - 2 * ss ** 3
            dsmooth = (6 * ss - 6 * ss ** 2) / T
            g0, gf = b.guess0, np.where(np.isnan(b.guessf), b.guess0, b.guessf)
            names = self.model.state_names
            for i, n in enumerate(names):
                x[i] = g0[i] + (gf[i] - g0[i]) * smooth
            # velocities consistent with the positions
            for pos, vel in (("x", "v_x"), ("y", "v_y"), ("z", "v_z")):
                if pos in names and vel in names:
                    ip, iv = names.index(pos), names.index(vel)
                    if pos == "z" or spec.end != "cruise":
                        x[iv] = (gf[ip] - g0[ip]) * dsmooth if pos == "z" else x[iv]
                    if pos != "z" and spec.end == "cruise":
                        # accelerate to v_f: position is the integral of the smooth speed
                        x[iv] = gf[iv] * smooth
                        x[ip] = gf[iv] * T * (ss ** 3 - ss ** 4 / 2)
            im = names.index("mdot")
            # flow: keep the climb's thrust margin (a bump) so the guess actually lifts
            if spec.end == "hover" and gf[names.index("z")] > g0[names.index("z")]:
                x[im] = g0[im] + (gf[im] - g0[im]) * smooth + 0.15 * gf[im] * np.sin(np.pi * ss)
                x[im] = np.minimum(x[im], spec.mdot_max)
            return x

        if sim is not None:
            Xg = self._from_sim(sim, s * T)
            Xc = self._from_sim(sim, sc * T) if d else np.zeros((nx, 0))
            T_eff = T
        else:
            Xg, Xc, T_eff = profile(s), (profile(sc) if d else np.zeros((nx, 0))), T
        U = np.diff(Xg[self.model.n_phys:], axis=1) / (T_eff / N)
        ulim = np.array([spec.mdot_rate_max, spec.alpha_rate_max, spec.psi_rate_max][:nu])
        U = np.clip(U, -ulim[:, None], ulim[:, None])
        parts = [np.array([T_eff / self._Ts]), (Xg / self._xs[:, None]).ravel(order="F"),
                 (U / self._us[:, None]).ravel(order="F"),
                 (Xc / self._xs[:, None]).ravel(order="F")]
        if nd:
            parts.append(np.array([params.jetpack.D1, params.jetpack.D2]) / self._dscale)
        return np.concatenate(parts)

    def _from_sim(self, sim: Any, t: np.ndarray) -> np.ndarray:
        names = self.model.state_names
        out = np.zeros((len(names), t.size))
        key = {"z": "z_m", "v_z": "v_z_m_s", "mdot": "mdot_kg_s", "x": "x_m", "y": "y_m",
               "v_x": "v_x_m_s", "v_y": "v_y_m_s", "alpha": "alpha_rad", "psi": "psi_rad"}
        for i, n in enumerate(names):
            sig = sim.signals.get(key[n])
            if sig is not None:
                out[i] = np.interp(t, np.asarray(sim.t), np.asarray(sig))
        iz = names.index("z")
        out[iz] = np.maximum(out[iz], self.spec.z_min)
        return out

    # -- solve ----------------------------------------------------------------------------
    def solve(self, params: Parameters | None = None, spec: OCPSpec | None = None,
              codesign: CodesignSpec | None = None, warm: "OCPResult | None" = None,
              guess_sim: Any = None, raise_on_failure: bool = False,
              verify: bool = True, progress: bool = False) -> OCPResult:
        """Solve (or re-solve with new numbers). ``warm``: a previous result whose primal and
        dual values start a warm-started IPOPT. ``guess_sim``: a simulation result (``.t``,
        ``.signals``) used as the initial guess. ``progress``: IPOPT's iterations on a progress
        line (:class:`jetocp.output.Progress`, on stderr once the solve lasts over a second).
        Failure is reported in the result's ``status`` (or raised as :class:`SolverError` with
        ``raise_on_failure``)."""
        params = params or self.params
        spec = spec or self.spec
        cd = codesign if codesign is not None else self.codesign
        if params.model != self.params.model:
            raise InputError("changed model conventions need a new TrajectoryProblem")
        if self._structure(spec, cd) != self._structure(self.spec, self.codesign):
            raise InputError("the change is structural (model/start/end/path limit/co-design/"
                             "objective type): build a new TrajectoryProblem")
        check_feasible(params, spec, self.tr, cd)
        bnd = self._bounds(params, spec, cd)
        args: dict[str, Any] = dict(lbx=bnd["lbx"], ubx=bnd["ubx"], lbg=bnd["lbg"],
                                    ubg=bnd["ubg"], p=bnd["p"])
        guess = None
        if warm is not None and warm.w is not None:
            args.update(x0=warm.w, lam_x0=warm.lam_x, lam_g0=warm.lam_g)
            start = "warm (previous result)"
        else:
            guess = self._guess(params, spec, cd, guess_sim)
            args.update(x0=guess, lam_x0=0, lam_g0=0)
            start = "initial guess"
        t0 = time.perf_counter()
        S = self._make_solver("primary")
        with self._progress(progress):
            sol = S(**args)
            interrupts.check()             # IPOPT stops at a Ctrl-C as "User_Requested_Stop"
            st = S.stats()
            if not st.get("success", False):
                # one retry from the initial guess with IPOPT's default start
                if guess is None:
                    guess = self._guess(params, spec, cd, guess_sim)
                args = {k: v for k, v in args.items() if k not in ("lam_x0", "lam_g0")}
                args["x0"] = guess
                S = self._make_solver("fallback")
                sol = S(**args)
                interrupts.check()
                st = S.stats()
                start += "; retried with IPOPT's default start"
        wall = time.perf_counter() - t0
        res = self._result(sol, st, wall, params, spec, cd)
        res.verification["ipopt_start"] = start
        if verify and res.success:
            res.verification.update(resimulate(res))
        if raise_on_failure and not res.success:
            raise SolverError(f"IPOPT: {res.status} after {res.iterations} iterations", res)
        return res

    @contextlib.contextmanager
    def _progress(self, on: bool) -> Any:
        """IPOPT's iterations on a Progress line for the solve in the block (when ``on``)."""
        if not on:
            yield
            return
        from ..output import Progress
        with Progress(self.tr.max_iter, f"IPOPT iterations (N = {self.tr.N}, at most "
                                        f"{self.tr.max_iter})") as bar:
            self._iterations.bar = bar
            try:
                yield
            finally:
                self._iterations.bar = None

    def sweep(self, key: str, values: Sequence[float], warm: "OCPResult | None" = None,
              verify: bool = False) -> list[OCPResult]:
        """Re-solve over a list of values of one number — an :class:`OCPSpec` field
        (``'z_f'``, ``'mdot_rate_max'`` ...) or a parameter key (``'jetpack.m_dry'``) — each
        solve warm-started from its neighbour. Failed points are returned with their status."""
        spec_fields = {f.name for f in dataclasses.fields(OCPSpec)}
        if key not in spec_fields and "." not in key:
            raise InputError(f"sweep key '{key}': expected an OCPSpec field "
                             f"({', '.join(sorted(spec_fields))}) or a parameter 'section.field'")
        out: list[OCPResult] = []
        prev = warm
        for v in values:
            if key in spec_fields:
                r = self.solve(spec=self.spec.replace(**{key: v}), warm=prev, verify=verify)
            else:
                r = self.solve(params=self.params.override({key: v}), warm=prev, verify=verify)
            out.append(r)
            if r.success:
                prev = r
        return out

    def _result(self, sol: Mapping[str, Any], st: Mapping[str, Any], wall: float,
                params: Parameters, spec: OCPSpec, cd: CodesignSpec | None) -> OCPResult:
        sh = self._shapes
        nx, nu, N, d = sh["nx"], sh["nu"], sh["N"], sh["d"]
        w = np.array(sol["x"]).ravel()
        pv = np.concatenate([params.vector(), [0.0, 0.0, spec.heading_f]])
        E, T, p_used = (np.array(v).ravel() for v in self._aux(w, pv))
        E, T = float(E[0]), float(T[0])
        i = 1
        X = w[i:i + nx * (N + 1)].reshape((nx, N + 1), order="F") * self._xs[:, None]
        i += nx * (N + 1)
        U = w[i:i + nu * N].reshape((nu, N), order="F") * self._us[:, None]
        i += nu * N + nx * d * N
        design: dict[str, Any] = {}
        if sh["nd"]:
            D = w[i:i + 2] * self._dscale
            design = {"D1_m": float(D[0]), "D2_m": float(D[1]),
                      "n_nozzles": int(params.jetpack.n_nozzles)}
            active, sz = self._active_design(params, spec, cd, D)
            design["sizing_at_hover"] = sz
            design["active"] = active
        t = np.linspace(0, T, N + 1)
        states = {n: X[k] for k, n in enumerate(self.model.state_names)}
        controls = {n: U[k] for k, n in enumerate(self.model.control_names)}
        if self._signal_maps is None:        # built once per problem (same conventions)
            self._signal_maps = (self.model.hyd.map(N + 1),
                                 models(params).dynamics(spec.model + "_free").map(N + 1))
        hym, ftm = self._signal_maps
        pm = ca.repmat(ca.DM(p_used), 1, N + 1)
        hy = hym(X, pm)
        ft = ftm(X[:self.model.n_phys], X[self.model.n_phys:], pm)
        signals = {"pump_power_W": np.array(hy[4]).ravel(),
                   "jet_velocity_m_s": np.array(hy[0]).ravel(),
                   "hose_velocity_m_s": np.array(hy[1]).ravel(),
                   "pump_pressure_abs_Pa": np.array(hy[3]).ravel(),
                   "thrust_N": np.array(ft[1]).ravel(), "mass_kg": np.array(ft[2]).ravel()}
        dt = np.diff(t)
        signals["energy_J"] = np.concatenate([[0], np.cumsum(
            0.5 * (signals["pump_power_W"][1:] + signals["pump_power_W"][:-1]) * dt)])
        status = st.get("return_status", "unknown")
        success = bool(st.get("success", False))
        obj = float(np.array(sol["f"]).ravel()[0]) * self._E_ref
        res = OCPResult(status=status, success=success, iterations=int(st.get("iter_count", -1)),
                        solve_time_s=wall, build_time_s=self.build_time_s, t=t, states=states,
                        controls=controls, signals=signals, final_time_s=T, energy_J=E,
                        objective=obj, design=design, transcription=self.tr, spec=spec,
                        params=params, w=w, lam_x=np.array(sol["lam_x"]).ravel(),
                        lam_g=np.array(sol["lam_g"]).ravel())
        res.verification["target_final_state"] = _target(res, params, spec, p_used)
        res.verification["p_used"] = p_used
        return res
