"""Assembly: the plant model(s) of a scenario and their control blocks as ONE CasADi SX ODE
(:class:`System`), with the signals, energies, actuator limits and water surfaces of each body."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from .. import steady
from ..control import Blocks, pid, signal_block
from ..domain import check_initial_state
from ..errors import InputError
from ..models import INPUT_NAMES, SPEED_EPS, STATE_NAMES, hydraulic_signals, models
from ..params import Parameters, numeric_names
from ..scenario import Scenario, check_keys
from .plot import check_plots
from .spec import _num

SIGNAL_BLOCK = 5000     # output samples per mapped signal evaluation


FREEZE_DEPTH = 1e-3     # m past the surface at which the ODE of a flying body freezes


FREEZE_WIDTH = 1e-5     # m, width of that (smooth) gate



def _fast_call(F: ca.Function, inputs: Mapping[int, np.ndarray], out: int = 0,
               stats: dict[str, Any] | None = None) -> np.ndarray:
    """Evaluate F on numpy inputs through CasADi's buffer interface (no DM conversion, which
    dominates for long trajectories). ``inputs``: input index -> array of the input's
    (rows, cols) shape (1-D for a column); returns output ``out`` as (rows, cols)."""
    buf, ev = F.buffer()
    keep = []
    for i, a in inputs.items():
        a = np.asarray(a, dtype=float)
        a = np.ascontiguousarray(a.T) if a.ndim == 2 else np.ascontiguousarray(a)
        if a.size != F.numel_in(i):
            raise ValueError(f"{F.name()} input {i}: {a.size} values, expected {F.numel_in(i)}")
        keep.append(a)
        buf.set_arg(i, memoryview(a))
    res = np.empty((F.size2_out(out), F.size1_out(out)))
    buf.set_res(out, memoryview(res))
    ev()
    if stats is not None:            # F.stats() is not set by a buffer call; the buffer's is
        stats.update(buf.stats())
    return res.T


ANGLE_INPUTS = {"alpha", "psi", "delta_r", "delta_d"}



def _pidx(name: str) -> int:
    return numeric_names().index(name)



@dataclass
class Surface:
    """A one-sided bound on a height state: side +1 keeps z >= 0 (jetpack), -1 keeps z <= 0."""

    z_index: int
    v_index: int
    side: int
    name: str



@dataclass
class System:
    """One closed-loop ODE dX/dt = f(X, p, q) with time as the last state, plus its signals."""

    x: ca.SX
    rhs: ca.SX
    p: ca.SX
    q: ca.SX
    x0: np.ndarray
    x_names: list[str]
    q_names: list[str]
    q_values: np.ndarray
    p_values: np.ndarray
    signal_names: list[str]
    signals: ca.Function      # (x, p, q) -> vertcat of signals
    surfaces: list[Surface]
    modes: ca.SX              # resting flags (parameters of the integrator)
    acc_free: ca.Function     # (x, p, q) -> free heave acceleration per surface body
    signal_expr: ca.SX        # the signals as one SX column (for subsets)
    energy_names: list[str]
    energy_index: list[int]
    references: dict[str, float]          # signal column -> constant reference (for metrics)
    limits: dict[str, tuple[float, float]]  # input column -> actuator limits (plant units)
    x0_fun: ca.Function       # (p, q) -> x0 (initial conditions may depend on q)
    _maps: dict = field(default_factory=dict, repr=False)   # mapped signal Functions by width
    divergence_hint: str = ""     # added to a divergence error where a velocity is negative
    lim_fun: Any = None           # (Function (p, q) -> limits, column names)
    param_checks: list = field(default_factory=list, repr=False)  # f(params): checks of values
    # PID loops with a measured signal: (block key, measure, ref column, error column, unit,
    # error sign), for the reference-not-reached check of jetocp.domain
    tracked: list = field(default_factory=list, repr=False)
    # PID limits given in the scenario: (key, input, q index lower, q index upper, angle) and
    # the actuators' own limits as a Function p -> [lo, hi, ...] in the same order
    user_limits: list = field(default_factory=list, repr=False)
    actuator_limits: Any = None

    def eval_signals(self, X: np.ndarray, pv: np.ndarray, qv: np.ndarray,
                     R: np.ndarray) -> np.ndarray:
        """All signals on every column of X (nx, n) -> (n_signals, n), in mapped calls through
        the buffer interface (8x faster than the plain wide call with DM output) of at most
        SIGNAL_BLOCK columns: one map over a long run (2e5 samples) took 8.8 s and 950 MB
        where blocks of 5000 take 1.3 s and the output's own size (bit-identical values)."""
        n = X.shape[1]
        if n <= SIGNAL_BLOCK:
            return _fast_call(self._signal_map(n), {0: X, 1: pv, 2: qv, 3: R})
        out = np.empty((len(self.signal_names), n))
        for a in range(0, n, SIGNAL_BLOCK):
            b = min(n, a + SIGNAL_BLOCK)
            out[:, a:b] = _fast_call(self._signal_map(b - a), {0: X[:, a:b], 1: pv, 2: qv,
                                                               3: R[:, a:b]})
        return out

    def _signal_map(self, n: int) -> ca.Function:
        F = self._maps.get(n)
        if F is None:
            F = self._maps[n] = self.signals.map("signals_map", "serial", n, [1, 2], [])
            if len(self._maps) > 8:
                self._maps.pop(next(iter(self._maps)))
        return F

    @property
    def nx(self) -> int:
        return self.x.numel()

    def signal_subset(self, names: Sequence[str]) -> ca.Function:
        """(x, p, q, rest) -> the named signals only (cheaper than all of them)."""
        idx = [self.signal_names.index(n) for n in names]
        return ca.Function("signals_sub", [self.x, self.p, self.q, self.modes],
                           [self.signal_expr[idx]])



def _col(name: str, unit: str) -> str:
    suffix = {"m": "m", "m/s": "m_s", "kg/s": "kg_s", "deg": "deg", "N": "N", "kg": "kg",
              "m/s^2": "m_s2", "W": "W", "Pa": "Pa", "-": "", "m^3/s": "m3_s", "s": "s"}[unit]
    return f"{name}_{suffix}" if suffix else name



def _rest_gate(xdot: Any, zi: int, vi: int, modes: ca.SX, k: int) -> Any:
    """Resting mode k: the body's height and heave velocity are held (the water's normal force
    balances the net force); everything else integrates on. The simulator switches the mode
    exactly at impacts and at lift-off (the free heave acceleration changing sign)."""
    r = modes[k]
    return ca.vertcat(*[(1 - r) * xdot[i] if i in (zi, vi) else xdot[i]
                        for i in range(xdot.numel())])



def build_system(sc: Scenario) -> System:
    """Assemble plant(s) and blocks of a scenario into one SX ODE."""
    where = sc.raw.get("_where", "scenario")
    params = sc.params
    M = models(params)
    p = ca.SX.sym("p", len(numeric_names()))
    t = ca.SX.sym("t")
    blocks = Blocks()
    bodies = [b for b in ("jetpack", "auv") if b in sc.tables]
    if not bodies:
        raise InputError(f"{where}: no [jetpack] or [auv] table: nothing to simulate")
    sim = sc.tables.get("simulation", {})
    allow_unreach = sim.get("allow_unreachable_reference", False)
    if not isinstance(allow_unreach, bool):
        raise InputError(f"{where} [simulation].allow_unreachable_reference: expected true/false")

    # 1) states and kinematic signals of each body (usable by every block)
    xs: dict[str, ca.SX] = {}
    x0s: dict[str, list[Any]] = {}
    names: dict[str, Any] = {"t": t}
    kin: dict[str, dict[str, Any]] = {}
    mtype: dict[str, str] = {}
    for b in bodies:
        tb = sc.tables[b]
        bw = f"{where} [{b}]"
        model = tb.get("model", "3d")
        if model not in ("1d", "2d", "3d"):
            raise InputError(f"{bw}.model = {model!r}: expected '1d', '2d' or '3d'")
        mname = f"{b}_{model}"
        mtype[b] = mname
        snames = STATE_NAMES[mname]
        x = ca.SX.sym(b, len(snames))
        xs[b] = x
        init = tb.get("initial", {})
        if not isinstance(init, Mapping):
            raise InputError(f"{bw}.initial: expected a table of state values")
        check_keys(init, snames, f"{bw}.initial")
        x0s[b] = [blocks.param(f"{b}.initial.{s}", _num(init.get(s, 0.0), f"{bw}.initial.{s}"))
                  for s in snames]
        k = {s: x[i] for i, s in enumerate(snames)}
        if b == "jetpack" and model != "1d" and "z" in init and init["z"] < 0:
            raise InputError(f"{bw}.initial.z = {init['z']}: below the water: the pack must "
                             f"start on or above the surface (z >= 0)")
        if b == "jetpack" and model == "1d" and init.get("z", 0) < 0:
            raise InputError(f"{bw}.initial.z = {init['z']}: below the water: the pack must "
                             f"start on or above the surface (z >= 0)")
        vh = [k[c] for c in ("v_x", "v_y") if c in k]
        if vh:
            k["v_xy"] = ca.sqrt(sum(c * c for c in vh) + SPEED_EPS ** 2)
        if b == "jetpack" and model == "3d":
            # signed speed along the yaw direction ψ (the v_xy of Eq 6.13): a PID on the
            # unsigned |v_xy| cannot hold 0 m/s (its error never changes sign)
            psi = p[_pidx("jetpack.psi")]
            k["v_fwd"] = k["v_x"] * ca.cos(psi) + k["v_y"] * ca.sin(psi)
        vall = [k[c] for c in ("v_x", "v_y", "v_z") if c in k]
        k["speed"] = ca.sqrt(sum(c * c for c in vall) + SPEED_EPS ** 2)
        kin[b] = k
        for s, e in k.items():
            names[f"{b}.{s}"] = e
    # 2) inputs
    param_checks: list[Any] = []      # checks of parameter values (re-run on a memo hit)
    tracked: list[tuple[str, str, str, str, str, int]] = []
    user_limits: list[tuple[str, str, int, int, bool]] = []
    actuator_exprs: list[Any] = []
    sig: dict[str, Any] = {}
    refs: dict[str, float] = {}
    limits: dict[str, tuple[Any, Any]] = {}
    xdots: dict[str, Any] = {}
    energies: list[tuple[str, Any]] = []
    surfaces_spec: list[tuple[str, int, int, int]] = []
    modes = ca.SX.sym("rest", 2)      # 1 = body resting on the surface (jetpack, AUV)
    for b in bodies:
        tb = sc.tables[b]
        bw = f"{where} [{b}]"
        mname = mtype[b]
        own = dict(names)
        own.update(kin[b])
        inputs = tb.get("inputs", {})
        if not isinstance(inputs, Mapping):
            raise InputError(f"{bw}.inputs: expected a table with one entry per plant input")
        inames = INPUT_NAMES[mname]
        check_keys(inputs, inames, f"{bw}.inputs")
        pre = "" if b == "jetpack" else "auv_"
        us = []
        for iname in inames:
            iw = f"{b}.inputs.{iname}"
            angle = iname in ANGLE_INPUTS
            lim = _actuator_limits(iname, p)
            if iname not in inputs:
                if iname == "psi":
                    u = p[_pidx("jetpack.psi")]   # 3D yaw defaults to the parameter ψ
                    us.append(u)
                    sig[_col(pre + iname, "deg")] = u * 180 / math.pi
                    continue
                raise InputError(f"{bw}.inputs: missing required input '{iname}' (a table with "
                                 f"type = 'pid' or constant/step/ramp/table)")
            spec = inputs[iname]
            col = _col(pre + iname, "deg" if angle else "kg/s")
            if isinstance(spec, Mapping) and spec.get("type") == "pid":
                terms = pid(spec, iw, t, blocks, own, lim, angle=angle)
                u = terms.output
                meas = spec.get("measure")
                mu = _measure_unit(meas)
                if mu is not None:
                    mcol = pre + meas
                    sig[_col(mcol + "_ref", mu)] = terms.reference
                    sig[_col(mcol + "_error", mu)] = terms.error
                    tracked.append((iw, meas, _col(mcol + "_ref", mu), _col(mcol + "_error", mu),
                                    mu, int(spec.get("error_sign", 1))))
                    r = spec.get("reference")
                    rv = r if isinstance(r, (int, float)) and not isinstance(r, bool) else (
                        r.get("value") if isinstance(r, Mapping) and r.get("type", "constant")
                        == "constant" else None)
                    if rv is not None:
                        refs[_col(mcol, mu)] = float(rv)
                    if not allow_unreach:
                        # every level a step/ramp/table reference holds is checked too
                        for lv in ([rv] if rv is not None else _held_levels(r)):
                            chk = functools.partial(_check_reach, body=b, mname=mname,
                                                    meas=meas, ref=float(lv), inputs=inputs,
                                                    where=iw)
                            chk(params)
                            param_checks.append(chk)
                lkey = "limits_deg" if angle else "limits"
                if lkey in spec:
                    user_limits.append((f"{iw}.{lkey}", iname,
                                        blocks.q_names.index(f"{iw}.{lkey}[0]"),
                                        blocks.q_names.index(f"{iw}.{lkey}[1]"), angle))
                    actuator_exprs += [lim[0], lim[1]]
                s = 180 / math.pi if angle else 1.0
                sig[_col(pre + iname + "_cmd", "deg" if angle else "kg/s")] = s * terms.unsaturated
            else:
                u0 = signal_block(spec, iw, t, blocks, own, angle=angle)
                u = ca.fmin(ca.fmax(u0, lim[0]), lim[1])
            us.append(u)
            limits[col] = lim
            sig[col] = u * (180 / math.pi if angle else 1.0)
        u = ca.vertcat(*us)
        x = xs[b]
        # free-flight RHS; the surface is a mode of the simulator (resting: z, v_z held)
        f = M.dynamics(mname + "_free" if b == "jetpack" else mname)
        out = f(x=x, u=u, p=p)
        xdot = out["xdot"]
        snames = STATE_NAMES[mname]
        k = kin[b]
        for i, s in enumerate(snames):
            sig[_col(pre + s, "m" if not s.startswith("v_") else "m/s")] = x[i]
        if "v_xy" in k and mname.endswith("3d"):
            sig[_col(pre + "v_xy", "m/s")] = k["v_xy"]
        if "v_fwd" in k:
            sig[_col(pre + "v_fwd", "m/s")] = k["v_fwd"]
        if len(snames) > 2:
            sig[_col(pre + "v_abs", "m/s")] = k["speed"]
        acc = out["acc"]
        vnames = [s for s in snames if s.startswith("v_")]
        g = p[_pidx("env.g")]
        if b == "jetpack":
            m = out["m"]
            for i, s in enumerate(vnames):
                sig[_col("a_" + s[2:], "m/s^2")] = acc[i]
                sig[_col("net_force_" + s[2:], "N")] = m * acc[i]
            if len(vnames) > 1:
                sig[_col("a_abs", "m/s^2")] = ca.norm_2(acc)
                sig[_col("net_force", "N")] = m * ca.norm_2(acc)
            sig["thrust_N"] = out["F_T"]
            Fj = out["F_jet"]
            for i, s in enumerate(vnames if len(vnames) > 1 else []):
                sig[_col("thrust_" + s[2:], "N")] = Fj[i]
            FD = out["F_D"]
            if len(vnames) == 2:
                sig["drag_N"] = FD[0]
            elif len(vnames) == 3:
                sig["drag_x_N"], sig["drag_y_N"] = FD[0], FD[1]
                sig["drag_N"] = sig["drag_xy_N"] = ca.sqrt(FD[0] ** 2 + FD[1] ** 2)
                # x-y components of Table 6.6 (Eq 6.13)
                sig["thrust_xy_N"] = ca.sqrt(Fj[0] ** 2 + Fj[1] ** 2)
                sig["a_xy_m_s2"] = ca.sqrt(acc[0] ** 2 + acc[1] ** 2 + SPEED_EPS ** 2)
                sig["net_force_xy_N"] = m * sig["a_xy_m_s2"]
            sig["mass_kg"] = m
            sig["weight_N"] = m * g
            sig["thrust_to_weight"] = out["F_T"] / (m * g)
            mdot = us[0]
            z = k["z"]
            v_i = kin["auv"]["speed"] if "auv" in kin else 0
            h = M.hydraulics(mdot=mdot, z=z, v_i=v_i, p=p)
            sig["thrust_jet_velocity_m_s"] = out["vj"]
            hs = hydraulic_signals(h)
            # beside the AUV's motor, the pump's motor power keeps its owner in the name
            hs["pump_motor_power_W"] = hs.pop("motor_power_W")
            sig.update(hs)
            energies += [("pump_hydraulic_J", h["P_hyd"]), ("pump_motor_J", h["P_motor"])]
            zi, vi = snames.index("z"), snames.index("v_z")
            surfaces_spec.append((b, zi, vi, +1))
            r = modes[len(surfaces_spec) - 1]
            xdot = _rest_gate(xdot, zi, vi, modes, len(surfaces_spec) - 1)
            sig["a_z_m_s2"] = (1 - r) * sig["a_z_m_s2"]
            sig["net_force_z_N"] = (1 - r) * sig["net_force_z_N"]
            if "a_abs_m_s2" in sig:
                az = [sig[c] for c in ("a_x_m_s2", "a_y_m_s2", "a_z_m_s2") if c in sig]
                sig["a_abs_m_s2"] = ca.sqrt(sum(c * c for c in az))
                sig["net_force_N"] = m * sig["a_abs_m_s2"]
        else:
            W, FB = out["W"], out["F_B"]
            Fp = out["F_prop_xyz"]
            am = p[_pidx("auv.m")]
            axes = [s[2:] for s in vnames]
            for i, ax in enumerate(axes):
                sig[_col(f"auv_a_{ax}", "m/s^2")] = acc[i]
                sig[_col(f"auv_net_force_{ax}", "N")] = am * acc[i]
                sig[_col(f"auv_thrust_{ax}", "N")] = Fp[i]
                other = (FB - W) if ax == "z" else 0
                sig[_col(f"auv_drag_{ax}", "N")] = Fp[i] + other - am * acc[i]
            if "y" in axes:
                sig["auv_drag_xy_N"] = ca.sqrt(sig["auv_drag_x_N"] ** 2 + sig["auv_drag_y_N"] ** 2)
                sig["auv_a_xy_m_s2"] = ca.sqrt(acc[0] ** 2 + acc[1] ** 2 + SPEED_EPS ** 2)
                sig["auv_net_force_xy_N"] = am * sig["auv_a_xy_m_s2"]
            if len(axes) > 1:
                sig["auv_a_abs_m_s2"] = ca.norm_2(acc)
                sig["auv_net_force_N"] = am * sig["auv_a_abs_m_s2"]
            sig["auv_thrust_N"] = out["F_prop"]
            sig["auv_buoyancy_N"] = FB
            sig["auv_weight_N"] = W
            sig["auv_propeller_power_W"] = out["P_prop"]
            sig["auv_motor_power_W"] = out["P_motor"]
            energies += [("auv_propeller_J", out["P_prop"]), ("auv_motor_J", out["P_motor"])]
            fl = tb.get("float_at_surface", True)
            if not isinstance(fl, bool):
                raise InputError(f"{bw}.float_at_surface: expected true/false")
            z_init = tb.get("initial", {}).get("z", 0.0)
            if "z" in snames and isinstance(z_init, (int, float)) and z_init > 0:
                # also without the float: the model has no flight in the air for the AUV
                raise InputError(f"{bw}.initial.z = {z_init}: above the water: the AUV must "
                                 f"start on or below the surface (z <= 0)")
            if fl and "z" in snames:
                zi, vi = snames.index("z"), snames.index("v_z")
                surfaces_spec.append((b, zi, vi, -1))
                r = modes[len(surfaces_spec) - 1]
                xdot = _rest_gate(xdot, zi, vi, modes, len(surfaces_spec) - 1)
                sig["auv_a_z_m_s2"] = (1 - r) * sig["auv_a_z_m_s2"]
                sig["auv_net_force_z_N"] = (1 - r) * sig["auv_net_force_z_N"]
        xdots[b] = xdot
    chk = functools.partial(check_initial_state, tables=sc.tables, where=where)
    chk(params)
    param_checks.append(chk)
    if "jetpack" in kin and "auv" in kin and not allow_unreach:
        chk = functools.partial(_check_auv_follows, tables=sc.tables, where=where)
        chk(params)
        param_checks.append(chk)
    if "jetpack" in kin and "auv" in kin:
        jk, ak = kin["jetpack"], kin["auv"]
        d = [jk.get(c, 0) - ak.get(c, 0) for c in ("x", "y", "z")]
        dist = ca.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        sig["lag_x_m"], sig["lag_y_m"] = d[0], d[1]
        sig["lag_xy_m"] = ca.sqrt(d[0] ** 2 + d[1] ** 2)
        sig["lag_v_x_m_s"] = jk.get("v_x", 0) - ak.get("v_x", 0)
        sig["lag_v_y_m_s"] = jk.get("v_y", 0) - ak.get("v_y", 0)
        sig["distance_m"] = dist
        sig["hose_slack_m"] = p[_pidx("hydraulics.L")] - dist
    # 3) one ODE: plant states, controller states, energies, time
    x_names, x_parts, rhs_parts, x0_parts = [], [], [], []
    offset: dict[str, int] = {}
    for b in bodies:
        offset[b] = len(x_names)
        x_names += [f"{b}.{s}" for s in STATE_NAMES[mtype[b]]]
        x_parts.append(xs[b])
        rhs_parts.append(xdots[b])
        x0_parts += x0s[b]
    for nm, s, x0, r in zip(blocks.x_names, blocks.x_syms, blocks.x0, blocks.rates):
        x_names.append(nm)
        x_parts.append(s)
        rhs_parts.append(r)
        x0_parts.append(x0)
    e_index = []
    for nm, pw in energies:
        e_index.append(len(x_names))
        x_names.append(f"energy.{nm}")
        x_parts.append(ca.SX.sym(nm))
        rhs_parts.append(pw)
        x0_parts.append(0)
    x_names.append("t")
    x_parts.append(t)
    rhs_parts.append(1)
    x0_parts.append(0)
    X = ca.vertcat(*x_parts)
    rhs = ca.vertcat(*rhs_parts)
    q = blocks.q
    surfaces = [Surface(offset[b] + zi, offset[b] + vi, side, b)
                for b, zi, vi, side in surfaces_spec]
    # free heave acceleration of each surface body (with its mode forced to 'flying')
    acc_free = ca.substitute(ca.vertcat(*[rhs[s_.v_index] for s_ in surfaces]) if surfaces
                             else ca.SX(0, 1), modes, ca.DM.zeros(2))
    acc_free_f = ca.Function("acc_free", [X, p, q], [acc_free], ["x", "p", "q"], ["a"])
    # Freeze the whole ODE once a flying body is more than FREEZE_DEPTH past its surface:
    # that continuation is never used (the event is located from the sample before it and
    # the interval redone), and integrating the free flight on below the water was the
    # largest cost of runs and batch samples with an impact. The gate is exactly 1.0 in
    # double precision wherever side*z >= -FREEZE_DEPTH + 40*FREEZE_WIDTH (tanh(>= 20) == 1),
    # so no physical state (side*z >= -1e-9 after projection) is affected.
    gate = 1
    for k_, s_ in enumerate(surfaces):
        zz = s_.side * X[s_.z_index]
        below = 0.5 * (1 - ca.tanh((zz + FREEZE_DEPTH) / FREEZE_WIDTH))
        gate = gate * (1 - (1 - modes[k_]) * below)
    rhs = gate * rhs
    snames = ["t_s"] + list(sig)
    if sc.tables.get("plots") is not None:
        check_plots(sc.tables["plots"], snames, f"{where} [plots]")
    sig_expr = ca.vertcat(t, *sig.values())
    sig_f = ca.Function("signals", [X, p, q, modes], [sig_expr], ["x", "p", "q", "rest"], ["y"])
    x0_f = ca.Function("x0", [p, q], [ca.vertcat(*x0_parts)], ["p", "q"], ["x0"])
    qv = np.array(blocks.q_values, dtype=float)
    pv = params.vector()
    x0 = np.array(x0_f(pv, qv)).reshape(-1)
    lim_f = ca.Function("lim", [p, q], [ca.vertcat(*[ca.vertcat(lo, hi) for lo, hi in
                                                     limits.values()])]) if limits else None
    lim_names = list(limits)
    lim_num = _limits_at(lim_f, lim_names, pv, qv)
    return System(x=X, rhs=rhs, p=p, q=q, x0=x0, x_names=x_names, q_names=list(blocks.q_names),
                  q_values=qv, p_values=pv, signal_names=snames, signals=sig_f,
                  surfaces=surfaces, modes=modes, acc_free=acc_free_f, signal_expr=sig_expr,
                  energy_names=[n for n, _ in energies], energy_index=e_index,
                  references=refs, limits=lim_num, x0_fun=x0_f,
                  lim_fun=(lim_f, lim_names), param_checks=param_checks, tracked=tracked,
                  user_limits=user_limits, actuator_limits=ca.Function(
                      "actuator_limits", [p], [ca.vertcat(*actuator_exprs)]
                  ) if actuator_exprs else None,
                  divergence_hint=(
                      "the preset's drag convention model.drag_sign = 'thesis' (Eq 6.5 as "
                      "printed: k v^2 without the sign) pushes a body moving in a negative "
                      "direction faster instead of braking it; run it with --set "
                      "params.model.drag_sign=signed (or the default preset)"
                      if params.model.drag_sign == "thesis" else ""))



def _limits_at(lim_f: ca.Function | None, names: list[str], pv: np.ndarray,
               qv: np.ndarray) -> dict[str, tuple[float, float]]:
    """Actuator limits per input column (degrees for angle columns) at p, q."""
    out: dict[str, tuple[float, float]] = {}
    if lim_f is None:
        return out
    lv = np.array(lim_f(pv, qv)).reshape(-1)
    for i, c in enumerate(names):
        s = 180 / math.pi if c.endswith("_deg") else 1.0
        out[c] = (s * lv[2 * i], s * lv[2 * i + 1])
    return out



def _check_auv_follows(params: Parameters, tables: Mapping[str, Any], where: str) -> None:
    """Combined runs: the AUV must be able to hold the jetpack's constant cruise velocity
    (speed reference along the yaw ψ): its trim (steady.auv_cruise, Eq 4.13/4.56-4.58) within
    the propeller's flow and the thrust direction's ±90 deg. A fixed-heading AUV cannot thrust
    backwards, and sideways its cross-flow drag is ~10x the axial one: held-out yaws of 60 deg
    or more lost the jetpack by hundreds of metres (hose 'stretched') without a word."""
    jp = tables.get("jetpack", {})
    inputs = jp.get("inputs", {}) if isinstance(jp, Mapping) else {}
    spec = inputs.get("alpha") if isinstance(inputs, Mapping) else None
    if not isinstance(spec, Mapping) or spec.get("type") != "pid":
        return
    ref = spec.get("reference")
    if isinstance(ref, Mapping) and ref.get("type", "constant") == "constant":
        ref = ref.get("value")
    if isinstance(ref, bool) or not isinstance(ref, (int, float)) or spec.get("measure") not in (
            "v_fwd", "v_xy", "v_x"):
        return
    psi = params.jetpack.psi if jp.get("model", "3d") == "3d" else 0.0
    ps = inputs.get("psi")
    if isinstance(ps, Mapping) and ps.get("type", "constant") == "constant" and isinstance(
            ps.get("value_deg"), (int, float)):
        psi = math.radians(ps["value_deg"])
    elif ps is not None:
        return                      # a yaw that changes: not a constant cruise
    vx, vy = float(ref) * math.cos(psi), float(ref) * math.sin(psi)
    if params.model.drag_sign == "thesis" and min(vx, vy) < -1e-9:
        raise InputError(
            f"{where} [auv]: following the jetpack's cruise of {ref:g} m/s at yaw "
            f"{math.degrees(psi):g} deg moves the AUV in a negative direction (v_x = {vx:.3g}, "
            f"v_y = {vy:.3g} m/s), where the preset's drag convention model.drag_sign = "
            f"'thesis' (Eq 6.5 as printed: k v^2 without the sign) pushes it faster instead "
            f"of braking it (the run diverges); use --set params.model.drag_sign=signed or the "
            f"default preset")
    trim = steady.auv_cruise(params, vx, vy)
    need, dr = trim["mdot_p_kg_s"], trim["delta_r_rad"]
    if need > params.auv.mdot_p_max or abs(dr) > math.pi / 2 + 1e-12:
        raise InputError(
            f"{where} [auv]: the AUV cannot follow the jetpack's cruise of {ref:g} m/s at yaw "
            f"{math.degrees(psi):g} deg — its trim needs {need:.1f} kg/s (auv.mdot_p_max = "
            f"{params.auv.mdot_p_max:g}) at a thrust direction of {math.degrees(dr):.1f} deg "
            f"(range -90..90 deg: the AUV keeps its heading and cannot thrust backwards) (set "
            f"[simulation] allow_unreachable_reference = true to run it anyway)")



def _held_levels(r: Any) -> list[float]:
    """Levels a non-constant reference holds for a while (step initial/final, ramp
    initial/final, table values); expressions are not checked. Types were validated already."""
    if not isinstance(r, Mapping):
        return []
    kind = r.get("type")
    keys = {"step": ("initial", "final"), "ramp": ("initial", "final")}.get(kind, ())
    out = [r[k] for k in keys if isinstance(r.get(k), (int, float))]
    if kind == "table" and isinstance(r.get("value"), list):
        out += [v for v in r["value"] if isinstance(v, (int, float))]
    return [float(v) for v in out if not isinstance(v, bool)]



def _measure_unit(meas: Any) -> str | None:
    if not isinstance(meas, str):
        return None
    if meas in ("x", "y", "z"):
        return "m"
    if meas in ("v_x", "v_y", "v_z", "v_xy", "v_fwd", "speed"):
        return "m/s"
    return None



def _actuator_limits(iname: str, p: ca.SX) -> tuple[Any, Any]:
    """Physical actuator ranges (plant units). ṁ >= 0: thrust grows with ṁ², so a negative flow
    would also lift (SPEC §7)."""
    if iname == "mdot":
        return 0, p[_pidx("hydraulics.mdot_max")]
    if iname == "alpha":
        a = p[_pidx("jetpack.alpha_max")]
        return -a, a
    if iname == "mdot_p":
        return 0, p[_pidx("auv.mdot_p_max")]
    if iname == "psi":
        return -math.pi, math.pi
    return -math.pi / 2, math.pi / 2          # delta_r, delta_d



def _check_reach(params: Parameters, body: str, mname: str, meas: str, ref: float,
                 inputs: Mapping[str, Any], where: str) -> None:
    """A constant reference the actuators cannot hold in steady state is an input error."""
    if body != "jetpack":
        return
    j, h = params.jetpack, params.hydraulics
    if meas == "z":
        if ref < 0:
            raise InputError(f"{where}.reference = {ref:g} m: below the water surface")
        need = steady.hover_mdot(params, ref)
        if need > h.mdot_max:
            raise InputError(f"{where}.reference = {ref:g} m: outside the actuator's reach — "
                             f"hovering there needs {need:.1f} kg/s > hydraulics.mdot_max = "
                             f"{h.mdot_max:g} kg/s (set [simulation] "
                             f"allow_unreachable_reference = true to run it saturated)")
        if ref > h.L:
            raise InputError(f"{where}.reference = {ref:g} m: above the hose length "
                             f"hydraulics.L = {h.L:g} m — the hose could not reach the pack (set "
                             f"[simulation] allow_unreachable_reference = true to run it anyway)")
    elif meas in ("v_x", "v_xy", "v_fwd") and mname != "jetpack_1d" and ref > 0:
        zr = 10.0
        mspec = inputs.get("mdot", {})
        if isinstance(mspec, Mapping) and mspec.get("measure") == "z" and isinstance(
                mspec.get("reference"), (int, float)):
            zr = float(mspec["reference"])
        mdot, alpha = steady.cruise_from_speed(params, zr, ref)
        if mdot > h.mdot_max or abs(alpha) > j.alpha_max:
            raise InputError(
                f"{where}.reference = {ref:g} m/s: outside the actuator's reach — level flight "
                f"at {zr:g} m needs {mdot:.1f} kg/s (max {h.mdot_max:g}) at alpha "
                f"{math.degrees(alpha):.1f} deg (max {math.degrees(j.alpha_max):.1f}) (set "
                f"[simulation] allow_unreachable_reference = true to run it saturated)")
