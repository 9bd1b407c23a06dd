"""Closed-loop simulation: plant(s) + control blocks as ONE CasADi ODE, integrated by CVODES
(default) or fixed-step RK4, with the water surface handled exactly.

A scenario (``kind = "simulate"``) describes one or two bodies and what drives each plant input::

    [simulation]
    t_end = 50.0           # s (required)
    dt = 0.05              # output sample step [s]
    integrator = "cvodes"  # or "rk4" (fixed step: rk4_steps sub-steps per output step)
    rtol = 1e-8
    atol = 1e-8

    [jetpack]
    model = "1d"           # "1d" | "2d" | "3d"
    initial = { z = 0.0, v_z = 0.0 }
    [jetpack.inputs.mdot]  # one table per plant input (models.INPUT_NAMES)
    type = "pid"           # or constant / step / ramp / table (open loop)
    measure = "z"
    reference = 10.0
    P = 1.0 ...

    [auv] ...              # the AUV (runs 7-9); both bodies = the combined system

    [plots.fig6_3]         # figures mirroring the dissertation
    title = "Figure 6.3"
    signals = ["z_m", "v_z_m_s"]

The water surface is a mode of the ODE, per body: flying (free-flight RHS) or resting (z and
v_z held while the net force points into the water; the AUV hull floats, the jetpack sits on the
water). Impacts (reset v_z = 0) and lift-offs (free heave acceleration turning away from the
surface: thrust > weight) are located exactly by regula falsi on the integrator, see
:func:`integrate` and docs/simulation.md.
"""
from __future__ import annotations

import copy
import functools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import casadi as ca
import numpy as np

from .codegen import compiled
from .domain import check_initial_state, limit_warnings, trajectory_warnings
from .control import Blocks, pid, signal_block
from . import interrupts
from .errors import InputError, SolverError
from .metrics import stepinfo
from .models import INPUT_NAMES, SPEED_EPS, STATE_NAMES, hydraulic_signals, models
from .params import SECTIONS, Parameters, numeric_names
from .scenario import Scenario, check_keys, closest, load_scenario, load_toml, set_path, split_overrides

__all__ = ["simulate", "simulate_batch", "SimResult", "BatchResult", "System", "build_system",
           "load_sim_scenario", "SIM_TABLES", "integrate", "Integrator", "run_memory",
           "batch_memory", "check_batch_memory"]

SIM_KEYS = ["t_end", "dt", "integrator", "rtol", "atol", "rk4_steps", "max_num_steps",
            "allow_unreachable_reference", "steady_state", "steady_state_budget_s"]
BODY_KEYS = {"jetpack": ["model", "initial", "inputs"],
             "auv": ["model", "initial", "inputs", "float_at_surface"]}
SIM_TABLES: dict[str, Any] = {"simulation": SIM_KEYS, "jetpack": BODY_KEYS["jetpack"],
                              "auv": BODY_KEYS["auv"], "plots": None}
INTEGRATORS = ("cvodes", "rk4")
SEGMENT = 2000          # output samples per integrator call while no body rests
FIRST_SEGMENT = 20000   # a run's first flying segment: the whole horizon up to this length
COMPILE_MIN_SAMPLES = 50  # batches from this size evaluate their metrics' signals in C
MAX_SAMPLES = 2_000_000 # output samples of one run (memory: nx x 8 bytes each)
SIGNAL_BLOCK = 5000     # output samples per mapped signal evaluation
RUN_FIXED_BYTES = 32e6  # a run's memory besides its samples (SX graph, CVODES objects, maps)
STEADY_T_MORE = 600.0   # s the steady-state continuation integrates on after the run
STEADY_BUDGET_S = 2.0   # s of wall clock it may take by default
S_MIN = 200             # steps per output interval the continuation allows at first
REST_SEGMENT = 100      # output samples per integrator call while a body rests
FREEZE_DEPTH = 1e-3     # m past the surface at which the ODE of a flying body freezes
FREEZE_WIDTH = 1e-5     # m, width of that (smooth) gate
_CHUNKS = (2000, 1000, 500, 200, 100, 50, 20, 10, 5, 2, 1)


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


def _chunk(m: int) -> int:
    """Largest cached segment length <= m: integrators are built for these grid sizes only
    (building a CVODES object per odd remainder would dominate batches with surface events)."""
    return next(c for c in _CHUNKS if c <= m)
ANGLE_INPUTS = {"alpha", "psi", "delta_r", "delta_d"}


def _pidx(name: str) -> int:
    return numeric_names().index(name)


# --- loading ----------------------------------------------------------------------------------
_TOML_CACHE: dict[tuple[str, int, int], dict[str, Any]] = {}


def _load_toml_cached(path: str | Path) -> dict[str, Any]:
    """load_toml memoised on (resolved path, mtime, size); returns a private deep copy."""
    try:
        st = Path(path).stat()
        key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size)
    except OSError:
        return load_toml(path)            # names the missing file
    doc = _TOML_CACHE.get(key)
    if doc is None:
        doc = load_toml(path)
        if len(_TOML_CACHE) > 64:
            _TOML_CACHE.clear()
        _TOML_CACHE[key] = doc
    return copy.deepcopy(doc)


def load_sim_scenario(source: Scenario | str | Path | Mapping[str, Any],
                      overrides: Iterable[str] | None = None) -> Scenario:
    """A simulate scenario from a path, a dict or a loaded :class:`Scenario`, with ``--set``."""
    if isinstance(source, Scenario):
        if not overrides:
            return source
        doc, path = copy.deepcopy(source.raw), source.path
        doc.pop("_where", None)
    elif isinstance(source, Mapping):
        doc, path = copy.deepcopy(dict(source)), None
    else:
        doc, path = _load_toml_cached(source), Path(source)
    kind = doc.get("kind", "simulate")
    if kind != "simulate":
        cmd = {"batch": "batch", "sweep": "sweep", "size": "size", "optimise": "optimise"}.get(
            str(kind))
        raise InputError(f"{path or 'scenario'}: kind = {kind!r} is not a simulation"
                         + (f"; run it with `jetocp {cmd}`" if cmd else
                            " (expected kind = 'simulate')"))
    # parameter keys (jetpack.m_dry=90) go to the parameter set; others edit the document
    # (simulation.t_end=10, jetpack.inputs.mdot.P=2)
    pov, dov = split_overrides(overrides, SIM_TABLES, BODY_KEYS)
    for k, v in dov:
        if k == "preset":              # --set preset=default: the same run on the other preset
            doc["preset"] = v
            continue
        set_path(doc, k, v)
    try:
        sc = load_scenario(doc, pov, expect="simulate", tables=SIM_TABLES)
    except InputError as exc:
        raise _located(exc, path) from None
    sc.path = path
    if path is not None:
        _rename_where(sc, str(path))
    return sc


def _located(exc: InputError, path: Path | None) -> InputError:
    """The same error with the scenario file and, where the key is found, its line number."""
    import re
    msg = str(exc)
    if path is None:
        return exc
    if msg.startswith(str(path)):
        pass                       # already located (a path may itself start with 'scenario')
    elif msg.startswith(("scenario ", "scenario:", "scenario [")):
        msg = str(path) + msg[len("scenario"):]
    elif not msg.startswith("--set"):
        msg = f"{path}: {msg}"
    sec = re.search(r"unknown parameter section '([^']+)'", msg)
    if sec and "did you mean" not in msg:
        msg += closest(sec.group(1), list(SECTIONS))
    m = re.search(r"unknown (?:key|signal|parameter(?: section)?|table) '([^']+)'", msg) or \
        re.search(r"([A-Za-z_][\w\[\]]*) = ", msg)
    if m and path.is_file() and not msg.startswith("--set"):   # typed, not in the file
        key = m.group(1).split(".")[-1].split("[")[0]
        lines = path.read_text(encoding="utf-8").splitlines()
        # a dotted table path before the key ('jetpack.inputs.alpha.reference = 70'): search
        # from that table's header, so a key that several tables have gets the right line
        start = 0
        pm = re.search(r"((?:[A-Za-z_]\w*\.)+)" + re.escape(key) + r"\b", msg)
        if pm:
            head = pm.group(1)[:-1]
            start = next((i for i, ln in enumerate(lines)
                          if re.match(rf'\s*\[+\s*{re.escape(head)}\s*\]', ln)), 0)
        order = list(enumerate(lines, start=1))
        order = order[start:] + order[:start]
        last = pm.group(1)[:-1].split(".")[-1] if pm else None
        k_ = re.escape(key)
        passes = [
            lambda ln: re.match(rf'\s*"?{k_}"?\s*=', ln) or
            re.match(rf'\s*\[+[^\]]*\b{k_}\s*\]', ln),
            # an inline table: initial = { x = 0.0, z = 0.0 }
            lambda ln: last is not None and re.match(
                rf'\s*"?{re.escape(last)}"?\s*=\s*\{{.*[{{,]\s*"?{k_}"?\s*=', ln),
            lambda ln: re.search(rf'[{{,]\s*"?{k_}"?\s*=', ln),
            lambda ln: re.search(rf'=\s*"{re.escape(m.group(1))}"', ln),
            lambda ln: re.search(rf'"{re.escape(m.group(1))}"', ln),     # in a list
        ]
        for test in passes:
            hit = next((i for i, ln in order if test(ln)), None)
            if hit is not None:
                msg += f" (line {hit})"
                break
    return InputError(msg)


def _rename_where(sc: Scenario, where: str) -> None:
    sc.raw["_where"] = where


# --- system assembly ----------------------------------------------------------------------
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


def _num(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{where} = {v!r}: wrong type, expected a finite number")
    return float(v)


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
    from . import steady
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
    from . import steady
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


# --- integration ----------------------------------------------------------------------------
@dataclass
class IntegratorOptions:
    method: str = "cvodes"
    rtol: float = 1e-8
    atol: float = 1e-8
    rk4_steps: int = 10
    max_num_steps: int = 100000


def _options(sc: Scenario) -> tuple[float, float, IntegratorOptions]:
    where = f"{sc.raw.get('_where', 'scenario')} [simulation]"
    sim = sc.tables.get("simulation")
    if sim is None:
        raise InputError(f"{sc.raw.get('_where', 'scenario')}: missing required table "
                         f"[simulation] (with t_end)")
    from .scenario import get_number
    t_end = get_number(sim, "t_end", where, lo=0, lo_open=True, hi=1e5, unit="s")
    dt = get_number(sim, "dt", where, min(0.05, t_end / 100), lo=0, lo_open=True, hi=t_end,
                    unit="s")
    n = int(round(t_end / dt))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * t_end:
        raise InputError(f"{where}.dt = {dt:g} s: t_end = {t_end:g} s is not a multiple of it"
                         f"{_dt_hint(t_end, dt)}")
    if n > MAX_SAMPLES:
        raise InputError(f"{where}.dt = {dt:g} s: t_end / dt = {n} output samples (at most "
                         f"{MAX_SAMPLES}; dt is the output step, the integrator chooses its own "
                         f"steps — e.g. dt = {t_end / 10000:g} s)")
    method = sim.get("integrator", "cvodes")
    if method not in INTEGRATORS:
        raise InputError(f"{where}.integrator = {method!r}: unknown"
                         f"{closest(str(method), INTEGRATORS)} (allowed: cvodes, rk4)")
    o = IntegratorOptions(
        method=method,
        rtol=get_number(sim, "rtol", where, 1e-8, lo=1e-14, hi=0.1),
        atol=get_number(sim, "atol", where, 1e-8, lo=1e-14, hi=1.0),
        rk4_steps=int(get_number(sim, "rk4_steps", where, 10, lo=1, hi=100000, integer=True)),
        max_num_steps=int(get_number(sim, "max_num_steps", where, 100000, lo=10, hi=1e8,
                                     integer=True)))
    return t_end, dt, o


def _steady_options(sc: Scenario) -> tuple[bool, float]:
    """[simulation] steady_state (true/false) and steady_state_budget_s (wall clock, s)."""
    from .scenario import get_number
    where = f"{sc.raw.get('_where', 'scenario')} [simulation]"
    sim = sc.tables.get("simulation", {})
    on = sim.get("steady_state", True)
    if not isinstance(on, bool):
        raise InputError(f"{where}.steady_state = {on!r}: expected true or false")
    budget = get_number(sim, "steady_state_budget_s", where, STEADY_BUDGET_S, lo=0,
                        lo_open=True, hi=3600, unit="s")
    return on, budget


def run_memory(system: System, n_samples: int) -> float:
    """Bytes a run of ``n_samples`` output samples holds at its peak: the states (the
    integrator's result, X and SimResult.states: 3 copies), the modes and every signal, plus a
    few samples' worth of metric temporaries, plus RUN_FIXED_BYTES for the system itself
    (measured for combined Run 9: ~10 MB, and 1255 bytes per sample against these 1488)."""
    return RUN_FIXED_BYTES + 8.0 * n_samples * (3 * system.nx + 2 + len(system.signal_names) + 4)


def _dt_hint(t_end: float, dt: float) -> str:
    """' (e.g. dt = 0.05 s)': the round step (1, 2, 2.5, 5 x 10^k) nearest dt dividing t_end."""
    cands = [m * 10.0 ** e for e in range(-6, 5) for m in (1, 2, 2.5, 5)]
    ok = [c for c in cands if c <= t_end and abs(round(t_end / c) * c - t_end) <= 1e-9 * t_end]
    if not ok:
        return ""
    best = min(ok, key=lambda c: abs(math.log(c / dt)))
    return f" (e.g. dt = {best:g} s)"


class Integrator:
    """CasADi integrators of a :class:`System` over τ ∈ [0, 1] with dX/dτ = h f(X): one object
    serves any interval length h (a parameter) and so the full run, the segments between
    surface events, the event bisection and the mapped batch. Parameters: [p, q, rest, h]."""

    def __init__(self, system: System, opts: IntegratorOptions):
        self.sys, self.opts = system, opts
        self.h = ca.SX.sym("h")
        self.dae = {"x": system.x, "p": ca.vertcat(system.p, system.q, system.modes, self.h),
                    "ode": self.h * system.rhs}
        self._cache: dict[Any, ca.Function] = {}

    def function(self, n_out: int, method: str | None = None) -> ca.Function:
        """Integrator with n_out equidistant outputs on (0, 1]."""
        method = method or self.opts.method
        key = (n_out, method)
        if key not in self._cache:
            grid = list(np.linspace(0, 1, n_out + 1)[1:])
            o = self.opts
            if method == "cvodes":
                opts = {"abstol": o.atol, "reltol": o.rtol, "max_num_steps": o.max_num_steps,
                        "print_stats": False, "show_eval_warnings": False,
                        "disable_internal_warnings": True}
                F = ca.integrator("sim", "cvodes", self.dae, 0.0, grid, opts)
            elif method == "rk4":
                # CasADi's option is the total number of steps over the horizon
                F = ca.integrator("sim", "rk", self.dae, 0.0, grid,
                                  {"number_of_finite_elements": o.rk4_steps * n_out,
                                   "show_eval_warnings": False})
            else:                          # fallback: fine fixed-step RK4 on one interval
                F = ca.integrator("sim_rk", "rk", self.dae, 0.0, grid,
                                  {"number_of_finite_elements": 200, "show_eval_warnings": False})
            self._cache[key] = F
        return self._cache[key]

    def run(self, x0: np.ndarray, pq: np.ndarray, rest: np.ndarray, h: float, n_out: int,
            stats: dict[str, Any] | None = None) -> np.ndarray:
        """States at n_out equidistant points of (0, h]; raises _IntegratorFailure."""
        F = self.function(n_out)
        try:
            # buffer interface: no DM conversion of the (nx, n_out) result (it cost as much
            # as the integration itself for 6000 samples)
            st: dict[str, Any] = {}
            res = _fast_call(F, {0: x0, 2: np.concatenate([pq, rest, [h]])}, 0, st)
        except RuntimeError as exc:
            interrupts.check()        # CVODES reports a Ctrl-C as "rhs failed: KeyboardInterrupt"
            raise _IntegratorFailure(str(exc)) from None
        if stats is not None and self.opts.method == "cvodes":
            _add_stats(stats, st)
        return res

    def run_safe(self, x0: np.ndarray, pq: np.ndarray, rest: np.ndarray, h: float,
                 stats: dict[str, Any]) -> np.ndarray:
        """One interval: CVODES, or fine RK4 if CVODES fails there (counted in the stats)."""
        try:
            return self.run(x0, pq, rest, h, 1, stats)[:, 0]
        except _IntegratorFailure as exc:
            if self.opts.method != "cvodes":
                raise
            stats["rk4_fallback_intervals"] = stats.get("rk4_fallback_intervals", 0) + 1
            msgs = stats.setdefault("cvodes_messages", [])
            if len(msgs) < 5:
                msgs.append(str(exc).strip().splitlines()[-1][:200])
            res = self.function(1, "fallback")(x0=x0, p=np.concatenate([pq, rest, [h]]))
            interrupts.check()
            return np.array(res["xf"]).reshape(-1)


class _IntegratorFailure(Exception):
    pass


def initial_modes(system: System, x0: np.ndarray, pv: np.ndarray, qv: np.ndarray) -> np.ndarray:
    """Resting flags at t = 0: on the surface, not moving away from it, net force into it."""
    rest = np.zeros(2)
    a = system.acc_free(x0, pv, qv).full().reshape(-1)
    for i, s in enumerate(system.surfaces):
        if s.side * x0[s.z_index] <= 0 and s.side * x0[s.v_index] <= 0 and s.side * a[i] <= 0:
            rest[i] = 1.0
    return rest


def integrate(system: System, t_end: float, dt: float, opts: IntegratorOptions,
              p_values: np.ndarray | None = None, q_values: np.ndarray | None = None,
              x0: np.ndarray | None = None, integ: Integrator | None = None,
              progress: str | None = None) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Integrate a system on the output grid 0, dt, ..., t_end with the water surface handled
    as modes: an impact (a flying body reaching z = 0) is located by bisection and resets the
    heave velocity to 0; a resting body lifts off exactly when its free heave acceleration
    turns positive (thrust > weight for the jetpack).

    Returns (t, X with one column per sample, statistics incl. ``rest`` per sample and the
    impact / lift-off instants). ``progress``: the label of a progress bar over the samples
    (updated after each integrator call: a run up to FIRST_SEGMENT samples is one call)."""
    integ = integ or Integrator(system, opts)
    pv = system.p_values if p_values is None else np.asarray(p_values, float)
    qv = system.q_values if q_values is None else np.asarray(q_values, float)
    if x0 is None:
        x0 = np.array(system.x0_fun(pv, qv)).reshape(-1)
    n = int(round(t_end / dt))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * t_end:
        raise InputError(f"[simulation] t_end = {t_end:g} s is not a multiple of dt = {dt:g} s")
    t = np.linspace(0.0, t_end, n + 1)
    X = np.empty((len(x0), n + 1))
    X[:, 0] = x0
    _check_finite_start(system, x0, pv, qv)
    rest = initial_modes(system, x0, pv, qv)
    R = np.zeros((2, n + 1))
    R[:, 0] = rest
    stats: dict[str, Any] = {"integrator": opts.method, "rtol": opts.rtol, "atol": opts.atol,
                             "n_steps": 0, "n_rhs_evals": 0, "impacts": [], "liftoffs": [],
                             "segments": 0}
    t0 = time.perf_counter()
    if progress is None:
        rest = _advance(system, integ, X, R, t, 0, n, rest, pv, qv, stats)
    else:
        from .output import Progress
        with Progress(n, progress) as bar:
            rest = _advance(system, integ, X, R, t, 0, n, rest, pv, qv, stats, bar=bar)
    stats["wall_time_s"] = time.perf_counter() - t0
    stats["rest"] = R
    return t, X, stats


def _check_finite_start(system: System, x0: np.ndarray, pv: np.ndarray, qv: np.ndarray) -> None:
    """A right-hand side that is not finite at t = 0 (e.g. a reference 'sqrt(-1)', a 0/0 in an
    expression) is bad input, not an integrator failure: name the signals that are not finite."""
    f = system._maps.get("rhs")
    if f is None:
        f = system._maps["rhs"] = ca.Function("rhs0", [system.x, system.p, system.q,
                                                       system.modes], [system.rhs])
    r0 = f(x0, pv, qv, np.zeros(2)).full().ravel()
    if np.all(np.isfinite(r0)):
        return
    y0 = system.eval_signals(x0[:, None], pv, qv, np.zeros((2, 1)))[:, 0]
    bad_s = [nm for nm, v in zip(system.signal_names, y0) if not np.isfinite(v)]
    bad_x = [nm for nm, v in zip(system.x_names, r0) if not np.isfinite(v)]
    raise InputError(f"at t = 0 the model is not finite: d/dt of {', '.join(bad_x[:4])}"
                     + (f"; signals {', '.join(bad_s[:6])}" if bad_s else "")
                     + " — check the references, expressions and initial values")


def _advance(system: System, integ: "Integrator", X: np.ndarray, R: np.ndarray, t: np.ndarray,
             k: int, k_end: int, rest: np.ndarray, pv: np.ndarray, qv: np.ndarray,
             stats: dict[str, Any], filled: int | None = None, bar: Any = None) -> np.ndarray:
    """Fill X[:, k+1 .. k_end] (and the modes R) from X[:, k]; returns the modes at k_end.
    ``filled``: X[:, k+1 .. filled] already holds an integration from X[:, k] in the current
    modes (a mapped batch call); it is checked for events and continued from there.
    ``bar``: a Progress updated with the samples done."""
    pq = np.concatenate([pv, qv])
    n = k_end
    rest = rest.copy()
    step = (t[-1] - t[0]) / (len(t) - 1)
    while k < n:
        interrupts.check()
        if filled is not None:
            last, filled = filled, None
        else:
            c = _segment(k, n, len(t) - 1, rest)
            last = min(k + c, n)
            h = t[k + c] - t[k] if k + c < len(t) else c * step
            try:
                X[:, k + 1:last + 1] = integ.run(X[:, k], pq, rest, h, c, stats)[:, :last - k]
            except _IntegratorFailure as exc:
                last = _after_failure(system, integ, X, t, k, last, n, pq, pv, qv, rest, stats,
                                      exc)
        stats["segments"] += 1
        _project(system, X[:, k + 1:last + 1], rest)
        seg = X[:, k + 1:last + 1]
        good = np.all(np.isfinite(seg) & (np.abs(seg) < 1e15), axis=0)
        if not np.all(good):
            bad = k + 1 + int(np.flatnonzero(~good)[0])
            bad_state = system.x_names[int(np.flatnonzero(~(np.isfinite(X[:, bad]) & (
                np.abs(X[:, bad]) < 1e15)))[0])]
            hint = (" — a fixed RK4 step too large for the fastest dynamics (e.g. the derivative "
                    "filter N) diverges: reduce dt or raise rk4_steps"
                    if integ.opts.method == "rk4" else "")
            neg = [nm for i_, nm in enumerate(system.x_names)
                   if nm.split(".")[-1] in ("v_x", "v_y") and X[i_, bad - 1] < 0]
            if system.divergence_hint and neg:
                hint += f" — {neg[0]} < 0 before it: {system.divergence_hint}"
            raise SolverError(f"integrator ({integ.opts.method}) diverged between t = "
                              f"{t[bad - 1]:.6g} s and {t[bad]:.6g} s: state '{bad_state}' is "
                              f"not finite (or beyond 1e15){hint}", _partial(t, X, bad))
        ev = _first_event(system, X, t, k, last, rest, pv, qv)
        if bar is not None:
            bar.update((last if ev is None else ev[0]) - k)
        if ev is None:
            R[:, k + 1:last + 1] = rest[:, None]
            k = last
            continue
        j, i, kind = ev
        R[:, k + 1:j] = rest[:, None]
        X[:, j], rest = _handle_event(integ, system, X[:, j - 1], t[j - 1], t[j], pq, rest,
                                      i, kind, pv, qv, stats)
        R[:, j] = rest
        k = j
        if len(stats["impacts"]) + len(stats["liftoffs"]) > 20000:
            raise SolverError("more than 20000 surface events: the run chatters on the surface")
    return rest


def _segment(k: int, n: int, n_run: int, rest: np.ndarray) -> int:
    """Output samples of the next integrator call from sample k (window end n, run length
    n_run): a cached size, so that no CVODES object is built per odd remainder.

    - the first flying segment of a run is the whole horizon (up to FIRST_SEGMENT samples) in
      one call: a run without events costs one integrator call;
    - after an event, the rest of the run in one call of that same whole-horizon integrator
      if it overshoots the end by at most a quarter (the overshoot is discarded; it replaces
      a cascade of 2000/1000/500/... calls, each restarting CVODES);
    - otherwise at most SEGMENT samples (REST_SEGMENT while a body rests): what follows an
      event in a segment is discarded, this bounds that work."""
    r = n - k
    if rest.any():
        return _chunk(min(r, REST_SEGMENT))
    if n_run <= FIRST_SEGMENT and (k == 0 and r == n_run or r <= n_run <= r + max(50, r // 4)):
        return n_run
    return _chunk(min(r, SEGMENT))


def _after_failure(system: System, integ: "Integrator", X: np.ndarray, t: np.ndarray, k: int,
                   last: int, n: int, pq: np.ndarray, pv: np.ndarray, qv: np.ndarray,
                   rest: np.ndarray, stats: dict[str, Any], exc: Exception) -> int:
    """A failed segment call: CVODES is redone interval by interval (RK4 only where CVODES
    cannot pass) up to the first trouble spot or event; returns the last filled sample."""
    if integ.opts.method != "cvodes":
        raise _locate_failure(integ, X, t, k, n, pq, rest, str(exc)) from None
    j, fb0 = k, stats.get("rk4_fallback_intervals", 0)
    while j < last:
        X[:, j + 1] = integ.run_safe(X[:, j], pq, rest, t[j + 1] - t[j], stats)
        j += 1
        if (not np.all(np.isfinite(X[:, j]))
                or _first_event(system, X, t, k, j, rest, pv, qv) is not None
                or stats.get("rk4_fallback_intervals", 0) > fb0):
            break
    return j


def _project(system: System, Xs: np.ndarray, rest: np.ndarray) -> None:
    """A resting body is exactly on the surface (CVODES's dense output adds ~1e-24 m noise to
    its held states); integrator roundoff below the surface (< 1 nm) is projected onto it."""
    for i, s in enumerate(system.surfaces):
        if rest[i]:
            Xs[s.z_index] = 0.0
            Xs[s.v_index] = 0.0
        else:
            zz = Xs[s.z_index]
            zz[(s.side * zz < 0) & (s.side * zz > -1e-9)] = 0.0


def _first_event(system: System, X: np.ndarray, t: np.ndarray, k: int, last: int,
                 rest: np.ndarray, pv: np.ndarray, qv: np.ndarray
                 ) -> tuple[int, int, str] | None:
    """First sample j in (k, last] ending an interval with a surface event: a flying body that
    crossed its surface ('impact') or a resting body whose free heave acceleration turned
    away from the surface ('liftoff')."""
    best = None
    af = None
    for i, s in enumerate(system.surfaces):
        if rest[i] == 0:
            z = s.side * X[s.z_index, k:last + 1]
            # any sample below the surface (not only a crossing from above: a segment must
            # never carry a flying body below it), or touching it from above
            idx = np.flatnonzero(z[1:] < 0)
            if idx.size == 0:
                idx = np.flatnonzero((z[:-1] > 0) & (z[1:] <= 0))
            if idx.size:
                j, kind = k + int(idx[0]) + 1, "impact"
            else:
                continue
        else:
            if af is None:
                af = system.acc_free(X[:, k:last + 1], pv, qv).full()   # wide call
            a = system.surfaces[i].side * af[i]
            idx = np.flatnonzero(a[1:] > 0)
            if not idx.size:
                continue
            j, kind = k + int(idx[0]) + 1, "liftoff"
        if best is None or j < best[0]:
            best = (j, i, kind)
    return best


def _handle_event(integ: Integrator, system: System, xa: np.ndarray, ta: float, tb: float,
                  pq: np.ndarray, rest: np.ndarray, i: int, kind: str, pv: np.ndarray,
                  qv: np.ndarray, stats: dict[str, Any], _depth: int = 0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Locate the event in (ta, tb] by bisection, switch the mode there and integrate on to tb.
    Returns (state at tb, new modes)."""
    s = system.surfaces[i]
    h = tb - ta

    def g(y: np.ndarray) -> float:
        """Event function, > 0 before the event and <= 0 after it."""
        if kind == "impact":
            return float(s.side * y[s.z_index])
        return -float(s.side * system.acc_free(y, pv, qv).full().reshape(-1)[i])

    # Illinois (modified regula falsi) on τ ∈ (0, 1]: superlinear on the smooth event function,
    # bracketing kept, so it never leaves the interval; stops at 1e-10 s.
    lo, hi = 0.0, 1.0
    g_lo = g(xa)
    x_hi = integ.run_safe(xa, pq, rest, h, stats)
    g_hi = g(x_hi)
    if g_lo <= 0 and kind == "impact":
        # a body flying off the surface (z = 0, heave acceleration > 0) that falls back within
        # the interval: the impact is where z returns to 0, not at its start. Bracket it with
        # a point of the interval above the surface (found for a held-out Run 4 with
        # m_dry = 120 kg, which otherwise flew on below the water).
        for tau in (0.9, 0.75, 0.5, 0.25, 0.1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8):
            y = integ.run_safe(xa, pq, rest, tau * h, stats)
            if g(y) > 0:
                lo, g_lo = tau, g(y)
                break
    no_rise = g_lo <= 0     # already at the event at the start of the interval
    if no_rise:
        hi, x_hi = 0.0, xa.copy()
    side = 0
    for _ in range(60):
        if (hi - lo) * h < 1e-10 or g_lo <= 0:
            break
        tau = hi - g_hi * (hi - lo) / (g_hi - g_lo) if g_hi != g_lo else 0.5 * (lo + hi)
        if not lo < tau < hi:
            tau = 0.5 * (lo + hi)
        y = integ.run_safe(xa, pq, rest, tau * h, stats)
        gy = g(y)
        if gy <= 0:
            hi, g_hi, x_hi = tau, gy, y
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            lo, g_lo = tau, gy
            if side == 1:
                g_hi *= 0.5
            side = 1
    te = ta + hi * h
    xe = x_hi.copy()
    new = rest.copy()
    if kind == "impact":
        v_imp = float(xe[s.v_index])
        xe[s.z_index] = 0.0
        xe[s.v_index] = 0.0
        a = s.side * float(system.acc_free(xe, pv, qv).full().reshape(-1)[i])
        # on the surface and not measurably off it within the interval: it rests (the
        # lift-off test releases it once its free heave acceleration points away)
        new[i] = 1.0 if a <= 0 or no_rise else 0.0
        stats["impacts"].append({"body": s.name, "t_s": te, "v_z_m_s": v_imp,
                                 "rests": bool(new[i])})
    else:
        new[i] = 0.0
        stats["liftoffs"].append({"body": s.name, "t_s": te})
    xb = integ.run_safe(xe, pq, new, tb - te, stats) if tb - te > 1e-12 else xe
    _project(system, xb[:, None], new)
    if _depth < 8 and tb - te > 1e-12:
        # a flying body below its surface at tb: a second impact in (te, tb] (e.g. a lift-off
        # followed by a fall back within one output interval): locate it from te
        for k_, s2 in enumerate(system.surfaces):
            if new[k_] == 0 and s2.side * xb[s2.z_index] < 0:
                return _handle_event(integ, system, xe, te, tb, pq, new, k_, "impact", pv, qv,
                                     stats, _depth + 1)
    return xb, new


def _add_stats(stats: dict[str, Any], st: dict[str, Any]) -> None:
    stats["n_steps"] += int(st.get("nsteps", 0) or 0)
    stats["n_rhs_evals"] += int(st.get("nfevals", 0) or 0)


def _partial(t: np.ndarray, X: np.ndarray, k: int) -> dict[str, Any]:
    return {"t": t[:k], "x": X[:, :k]}


def _locate_failure(integ: Integrator, X: np.ndarray, t: np.ndarray, k: int, n: int,
                    pq: np.ndarray, rest: np.ndarray, msg: str) -> SolverError:
    """Step sample by sample to report when the integrator fails, and why."""
    j = k
    reason = msg.strip().splitlines()[-1] if msg.strip() else "unknown"
    while j < n:
        try:
            X[:, j + 1] = integ.run(X[:, j], pq, rest, t[j + 1] - t[j], 1)[:, 0]
        except _IntegratorFailure as exc:
            reason = str(exc).strip().splitlines()[-1]
            break
        if not np.all(np.isfinite(X[:, j + 1])):
            reason = "non-finite states"
            break
        j += 1
    return SolverError(f"integrator ({integ.opts.method}) failed between t = {t[j]:.6g} s and "
                       f"{t[min(j + 1, n)]:.6g} s: {reason} (try [simulation] rtol/atol, "
                       f"max_num_steps, or integrator = 'rk4')", _partial(t, X, j + 1))


# --- results ----------------------------------------------------------------------------------
class LazySignals(Mapping):
    """The signals of a run as a read-only dict, evaluated (all at once, one CasADi call) on
    first access: integrating is cheaper than evaluating ~40 output signals on every sample."""

    def __init__(self, names: Sequence[str], compute: Any):
        self._names, self._compute, self._data = list(names), compute, None

    def _d(self) -> dict[str, np.ndarray]:
        if self._data is None:
            self._data = self._compute()
        return self._data

    def __getitem__(self, key: str) -> np.ndarray:
        return self._d()[key]

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, key: object) -> bool:
        return key in self._names

    def copy(self) -> dict[str, np.ndarray]:
        return dict(self._d())


@dataclass
class SimResult:
    """A simulation: time, named signals (CSV column names with units), energies, statistics."""

    t: np.ndarray
    signals: Mapping[str, np.ndarray]     # dict-like, column name -> values (lazy)
    energies: dict[str, float]
    stats: dict[str, Any]
    scenario: Scenario
    references: dict[str, float] = field(default_factory=dict)
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    states: dict[str, np.ndarray] = field(default_factory=dict)
    #: where the run left the physical domain: {code, message, t_s} (jetocp.domain)
    warnings: list[dict[str, Any]] = field(default_factory=list)
    _origin: Any = field(default=None, repr=False)      # (system, p values, q values)

    @property
    def name(self) -> str:
        return self.scenario.name

    def steady_state(self, t_more: float = STEADY_T_MORE, tol: float = 1e-11,
                     budget_s: float | None = None) -> dict[str, Any]:
        """The run's steady state: integration continued from its last sample for ``t_more``
        seconds more at rtol = atol = ``tol`` (what jetocp validate compares with the closed
        forms of jetocp.steady to 1e-6; the dissertation's horizons of 50-120 s end up to
        0.5 % short of it). ``settled``: the largest rate of the velocity, altitude and
        controller states at the end is below 1e-7 (positions, energies and time grow).

        Bounded by ``budget_s`` seconds of wall clock (default [simulation]
        steady_state_budget_s): a very stiff loop (a gain of 1e6 chattering on a limit) took
        76 s for the 600 s, with P = 1e8 over 450 s. See :func:`_continue`; ``status`` is
        "settled", "not settled" or "out of time" (then ``t_s`` says how far it got and
        ``reason`` why it stopped)."""
        if self._origin is None:
            raise ValueError("steady_state needs a result of simulate()")
        system, pv, qv = self._origin
        budget = _steady_options(self.scenario)[1] if budget_s is None else float(budget_s)
        _, _, opts = _options(self.scenario)
        x0 = np.array([self.states[n][-1] for n in system.x_names])
        start = time.perf_counter()
        x, rest, done, impacts, reason = _continue(system, pv, qv, x0, t_more, tol,
                                                   max(opts.max_num_steps, 100000), budget)
        y = system.eval_signals(x[:, None], pv, qv, rest[:, None])[:, 0]
        f = system._maps.get("rhs")
        if f is None:
            f = system._maps["rhs"] = ca.Function("rhs0", [system.x, system.p, system.q,
                                                           system.modes], [system.rhs])
        rate = f(x, pv, qv, rest).full().ravel()
        free = {"x", "y", "t"}
        idx = [i for i, n in enumerate(system.x_names)
               if not n.startswith("energy.") and n.split(".")[-1] not in free]
        mr = float(np.max(np.abs(rate[idx]))) if idx else 0.0
        settled = bool(mr < 1e-7)
        return {"t_s": float(self.t[-1] + done), "t_target_s": float(self.t[-1] + t_more),
                "status": "out of time" if reason else
                          "settled" if settled else "not settled",
                **({"reason": reason} if reason else {}),
                "settled": settled, "max_rate": mr, "impacts_after_end": impacts,
                "wall_time_s": time.perf_counter() - start, "budget_s": budget,
                "signals": {n: float(v) for n, v in zip(system.signal_names, y)
                            if n != "t_s"}}

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self.signals:
            raise KeyError(f"unknown signal '{key}'{closest(key, self.signals)}")
        return self.signals[key]

    def final(self, key: str) -> float:
        return float(self[key][-1])

    def metrics(self) -> dict[str, dict[str, float]]:
        """stepinfo of every signal (reference-aware where the scenario has a constant one)."""
        out = {}
        for k, y in self.signals.items():
            if k == "t_s":
                continue
            out[k] = stepinfo(self.t, y, reference=self.references.get(k))
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: scenario, metrics per signal (overshoot and settling against the
        reference where a signal has one: ``step_to``), energies, solver statistics, the
        steady state and the ``warnings`` (jetocp.domain: where the run left the domain)."""
        sc = self.scenario
        return {
            "scenario": sc.name, "description": sc.description, "preset": sc.params.name,
            "t_end_s": float(self.t[-1]), "n_samples": int(self.t.size),
            "metrics": self.metrics(), "energies_J": dict(self.energies),
            "actuator_limits": {k: list(v) for k, v in self.limits.items()},
            "solver": {k: v for k, v in self.stats.items()},
            **({"tracking": self.tracking()} if "distance_m" in self.signals else {}),
            **({"steady_state": self._steady_summary()} if self.references else {}),
            "warnings": list(self.warnings),
        }

    def _steady_summary(self) -> dict[str, Any]:
        cached = self.__dict__.get("_steady_cache")
        if cached is not None:
            return cached
        if not _steady_options(self.scenario)[0]:
            return {"status": "off", "reason": "[simulation] steady_state = false "
                                               "(jetocp run --no-steady-state)"}
        try:
            ss = self.steady_state()
        except (SolverError, InputError, ValueError) as exc:
            return {"status": "failed", "error": str(exc)}
        keep = [k for k in ("z_m", "v_x_m_s", "v_y_m_s", "v_xy_m_s", "mdot_kg_s", "alpha_deg",
                            "thrust_N", "pump_power_W", "hose_velocity_m_s", "reynolds",
                            "auv_z_m", "auv_mdot_p_kg_s", "auv_delta_r_deg", "auv_thrust_N",
                            "lag_xy_m") if k in ss["signals"]]
        out = {**{k: v for k, v in ss.items() if k != "signals"},
               "signals": {k: ss["signals"][k] for k in keep}}
        self.__dict__["_steady_cache"] = out
        return out

    def tracking(self) -> dict[str, float]:
        """Combined runs: 3D jetpack-AUV distance against the hose length, and the lag."""
        d, L = self["distance_m"], self.scenario.params.hydraulics.L
        lag = self["lag_xy_m"]
        k, j = int(np.argmax(d)), int(np.argmax(lag))
        return {"hose_length_m": L, "max_distance_m": float(d[k]), "t_max_distance_s":
                float(self.t[k]), "min_slack_m": float(L - d[k]),
                "hose_never_stretched": bool(np.all(d <= L)),
                "max_horizontal_lag_m": float(lag[j]), "t_max_lag_s": float(self.t[j]),
                "max_lag_x_m": float(np.max(np.abs(self["lag_x_m"]))),
                "max_lag_y_m": float(np.max(np.abs(self["lag_y_m"]))),
                "final_lag_m": float(lag[-1])}

    def to_csv(self, path: str | Path) -> None:
        """timeseries.csv: ``t_s`` then one column per signal (unit in the name)."""
        from .output import write_csv
        write_csv(path, self.signals)

    def plot(self, out_dir: str | Path | None = None) -> list[Path]:
        """Figures of the scenario's [plots] tables (or a default set); PNGs in ``out_dir``."""
        return plot_result(self, out_dir)

    def write(self, out_dir: str | Path, figures: bool = True) -> Path:
        """timeseries.csv, summary.json and figures into ``out_dir`` (atomically)."""
        from .output import atomic_dir, write_json
        with atomic_dir(out_dir, protect=[self.scenario.path]) as tmp:
            self.to_csv(tmp / "timeseries.csv")
            write_json(tmp / "summary.json", self.summary())
            if figures:
                self.plot(tmp)
        return Path(out_dir)


def result_from_states(system: System, sc: Scenario, t: np.ndarray, X: np.ndarray,
                       stats: dict[str, Any], p_values: np.ndarray | None = None,
                       q_values: np.ndarray | None = None) -> SimResult:
    pv = system.p_values if p_values is None else p_values
    qv = system.q_values if q_values is None else q_values
    R = stats.get("rest")
    if R is None:
        R = np.zeros((2, X.shape[1]))

    def compute() -> dict[str, np.ndarray]:
        Y = system.eval_signals(X, pv, qv, R)
        return {nm: Y[i] for i, nm in enumerate(system.signal_names)}   # rows: no 2nd copy

    signals = LazySignals(system.signal_names, compute)
    energies = {nm: float(X[i, -1]) for nm, i in zip(system.energy_names, system.energy_index)}
    states = {nm: X[i].copy() for i, nm in enumerate(system.x_names)}
    stats = {k: v for k, v in stats.items() if k != "rest"}
    warnings = limit_warnings(system, pv, qv) + trajectory_warnings(system, t, X, R, pv, qv)
    return SimResult(t=t, signals=signals, energies=energies, stats=stats, scenario=sc,
                     references=dict(system.references), limits=dict(system.limits),
                     states=states, warnings=warnings, _origin=(system, pv, qv))


def _continue(system: System, pv: np.ndarray, qv: np.ndarray, x: np.ndarray, t_more: float,
              tol: float, max_steps: int, budget: float
              ) -> tuple[np.ndarray, np.ndarray, float, int, str]:
    """Integrate on from x for t_more s (output step t_more / 600) within ``budget`` s of wall
    clock. What bounds a CVODES call is its number of steps: at most S per output interval
    (max_num_steps), so a window of m intervals costs at most m S c (c: the wall time per
    step, the least measured: call overheads only add to it). Windows are sized to a quarter
    of the budget left (a failing window can cost twice its steps: it is redone interval by
    interval up to the failure) and grow at most 8x;
    S is 10x the steps an interval of the last window needed (at least S_MIN). An interval
    that needs more (a gain chattering on a limit) fails, the window is discarded (the
    simulator would redo it with fixed-step RK4) and S grows 16x (up to ``max_steps``), until
    one interval of S steps no longer fits the budget left.
    Returns (state, modes, seconds done, impacts, '' or why it stopped early)."""
    from . import interrupts
    grid = t_more / 600
    n_left, done, impacts, rest = 600, 0.0, 0, np.zeros(2)
    S, c, m = S_MIN, 0.0, 1
    integs: dict[int, Integrator] = {}
    start = time.perf_counter()
    while n_left > 0:
        left = budget - (time.perf_counter() - start)
        if left <= 0 or S * c > left:
            return x, rest, done, impacts, f"[simulation] steady_state_budget_s = {budget:g} s"
        if c > 0:
            m = max(1, min(n_left, 8 * m, int(0.25 * left / (S * c))))
            if m < n_left:       # powers of 2: few CVODES objects to build
                m = 1 << (m.bit_length() - 1)
        w = t_more - done if m == n_left else m * grid
        integ = integs.get(S) or integs.setdefault(S, Integrator(system, IntegratorOptions(
            method="cvodes", rtol=tol, atol=tol, max_num_steps=S)))
        integ.function(m)        # built outside the timing (~1 ms, not a cost per step)
        t0 = time.perf_counter()
        _, X, st = integrate(system, w, w / m, integ.opts, pv, qv, x0=x, integ=integ)
        interrupts.check()
        wall = time.perf_counter() - t0
        if st.get("rk4_fallback_intervals"):
            if S >= max_steps:
                return x, rest, done, impacts, (f"the integrator fails within {max_steps} "
                                                f"steps per {grid:g} s")
            c = min(c or math.inf, wall / S)    # the failed interval alone took S steps
            S = min(max_steps, 16 * S)
            continue
        c = min(c or math.inf, wall / max(1, st["n_steps"]))
        # S follows the need (a failure raises it), in powers of 4: each S is an Integrator
        # whose CVODES objects (one per segment length, ~12 ms each) are built once
        S = min(max_steps, S_MIN * 4 ** max(0, math.ceil(
            math.log(max(1, 10 * st["n_steps"] / m) / S_MIN, 4))))
        x, rest, done = X[:, -1], st["rest"][:, -1], done + w
        impacts += len(st["impacts"])
        n_left -= m
    return x, rest, done, impacts, ""


def simulate(scenario: Scenario | str | Path | Mapping[str, Any],
             overrides: Sequence[str] | None = None, *, progress: bool = False) -> SimResult:
    """Simulate a scenario (path, dict or :class:`Scenario`) with optional ``--set`` overrides.

    Raises InputError for a bad scenario or a run that would not fit in memory (estimated
    before integrating, :func:`run_memory`), SolverError (with the partial run in ``.result``)
    when the integrator fails or the loop diverges to non-finite values. ``progress``: a
    progress bar (jetocp.output.Progress) over the integrator's segments."""
    from .resources import check_memory
    sc = load_sim_scenario(scenario, overrides)
    try:
        t_end, dt, opts = _options(sc)
        _steady_options(sc)
        system, integ = _system_and_integrator(sc, opts)
        if sc.tables.get("plots") is not None:       # (the memo key leaves the plots out)
            check_plots(sc.tables["plots"], system.signal_names,
                        f"{sc.raw.get('_where', 'scenario')} [plots]")
        n = int(round(t_end / dt)) + 1
        check_memory(run_memory(system, n), f"run {sc.name}: {n} samples x {system.nx} states "
                     f"and {len(system.signal_names)} signals", "a larger [simulation] dt (the "
                     "output step; the integrator chooses its own steps) or a shorter t_end")
    except InputError as exc:
        raise _located(exc, sc.path) from None
    try:
        t, X, stats = integrate(system, t_end, dt, opts, integ=integ,
                                progress=f"run {sc.name}" if progress else None)
    except InputError as exc:
        raise _located(exc, sc.path) from None
    return result_from_states(system, sc, t, X, stats)


_SYSTEM_CACHE: dict[str, tuple[System, Integrator]] = {}


def _system_and_integrator(sc: Scenario, opts: IntegratorOptions) -> tuple[System, Integrator]:
    """build_system + Integrator, memoised on the scenario's tables, the model conventions and
    the integrator options: re-running a scenario, also with other parameter values (validate,
    notebooks, parameter studies) reuses the SX graph and the CVODES objects instead of
    rebuilding them (~4 ms); the checks of parameter values (reach, AUV follow) are re-run."""
    import dataclasses
    import json
    try:
        # the structure only: the SX graph and the CVODES objects depend on the tables and the
        # model conventions, not on parameter values (they are the symbol p)
        key = json.dumps([{k: v for k, v in sc.tables.items() if k != "plots"},
                          repr(sc.params.model), repr(opts)], sort_keys=True, default=repr)
    except (TypeError, ValueError):
        system = build_system(sc)
        return system, Integrator(system, opts)
    hit = _SYSTEM_CACHE.get(key)
    if hit is None:
        system = build_system(sc)
        hit = (system, Integrator(system, opts))
        if len(_SYSTEM_CACHE) >= 16:
            _SYSTEM_CACHE.pop(next(iter(_SYSTEM_CACHE)))
        _SYSTEM_CACHE[key] = hit
        return hit
    system, integ = hit
    pv = sc.params.vector()
    if np.array_equal(pv, system.p_values):
        return hit
    # other parameter values: the value checks of build_system, then the numeric parts
    for chk in system.param_checks:
        chk(sc.params)
    lim_f, lim_names = system.lim_fun
    new = dataclasses.replace(
        system, p_values=pv, x0=np.array(system.x0_fun(pv, system.q_values)).reshape(-1),
        limits=_limits_at(lim_f, lim_names, pv, system.q_values))
    new._maps = system._maps          # share the mapped signal Functions
    return new, integ


# --- figures ------------------------------------------------------------------------------------
_LABELS = {"m": "m", "m_s": "m/s", "kg_s": "kg/s", "deg": "deg", "N": "N", "kg": "kg",
           "m_s2": "m/s²", "W": "W", "Pa": "Pa", "m3_s": "m³/s", "J": "J"}


def axis_label(col: str) -> str:
    """'v_z_m_s' -> 'v_z [m/s]' (unit from the column-name suffix)."""
    for suf in sorted(_LABELS, key=len, reverse=True):
        if col.endswith("_" + suf):
            return f"{col[:-len(suf) - 1]} [{_LABELS[suf]}]"
    return f"{col} [-]"


def _default_plots(res: SimResult) -> dict[str, dict[str, Any]]:
    keys = [k for k in ("z_m", "x_m", "y_m", "v_x_m_s", "v_y_m_s", "v_z_m_s", "mdot_kg_s",
                        "alpha_deg", "thrust_N", "auv_z_m", "auv_v_xy_m_s", "auv_mdot_p_kg_s",
                        "distance_m") if k in res.signals]
    return {"overview": {"title": res.scenario.description or res.name, "signals": keys}}


def check_plots(specs: Any, signal_names: Sequence[str], where: str) -> None:
    """[plots.<name>] tables: keys title/signals/overlay/hline, known signals, hline entries
    {panel, value, label}. Run when the scenario is built, so a typo fails before integrating
    (and in the library, not only when figures are drawn)."""
    if not isinstance(specs, Mapping):
        raise InputError(f"{where}: expected tables [plots.<name>]")
    for name, spec in specs.items():
        w = f"{where}.{name}"
        if not isinstance(spec, Mapping):
            raise InputError(f"{w}: expected a table with 'signals'")
        check_keys(spec, ["title", "signals", "overlay", "hline"], w)
        sigs = spec.get("signals", [])
        ovl = spec.get("overlay", [])
        if not isinstance(sigs, list) or not all(isinstance(x, str) for x in sigs):
            raise InputError(f"{w}.signals: expected a list of signal names")
        if not isinstance(ovl, list) or not all(
                isinstance(o, list) and all(isinstance(x, str) for x in o) for o in ovl):
            raise InputError(f"{w}.overlay: expected a list of lists of signal names")
        for sname in sigs + [x for o in ovl for x in o]:
            if sname not in signal_names:
                raise InputError(f"{w}: unknown signal '{sname}'{closest(sname, signal_names)}")
        hl = spec.get("hline", [])
        if not isinstance(hl, list):
            raise InputError(f"{w}.hline: expected a list of {{panel, value, label}} tables")
        for h_ in hl:
            if not isinstance(h_, Mapping):
                raise InputError(f"{w}.hline: expected {{panel, value, label}} tables")
            check_keys(h_, ["panel", "value", "label"], f"{w}.hline")
            _num(h_.get("value"), f"{w}.hline.value")
            if h_.get("panel") not in signal_names:
                raise InputError(f"{w}.hline: unknown signal '{h_.get('panel')}'"
                                 f"{closest(str(h_.get('panel')), signal_names)}")


def plot_result(res: SimResult, out_dir: str | Path | None = None) -> list[Path]:
    """One PNG per [plots.<name>] table (``title``, ``signals`` = list of columns, one panel
    each; ``overlay`` = list of lists drawn on one panel, e.g. jetpack and AUV x)."""
    # no matplotlib.use("Agg") here: it would hide figures in notebooks; headless,
    # matplotlib falls back to Agg by itself, and the CLI selects it (commands/run.py)
    import matplotlib.pyplot as plt
    specs = res.scenario.tables.get("plots") or _default_plots(res)
    where = f"{res.scenario.raw.get('_where', 'scenario')} [plots]"
    out = Path(out_dir) if out_dir is not None else Path(".")
    paths = []
    check_plots(specs, list(res.signals), where)
    for name, spec in specs.items():
        panels = [[s] for s in spec.get("signals", [])] + [list(o) for o in spec.get("overlay", [])]
        if not panels:
            continue
        ncol = 1 if len(panels) == 1 else 2
        nrow = math.ceil(len(panels) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(6 * ncol, 3.2 * nrow), squeeze=False)
        for ax, panel in zip(axes.flat, panels):
            for s in panel:
                ax.plot(res.t, res.signals[s], label=s)
            if s in res.references:
                ax.axhline(res.references[s], color="k", ls=":", lw=0.8, label="reference")
            for hl in spec.get("hline", []):
                if isinstance(hl, Mapping) and hl.get("panel") in panel:
                    ax.axhline(float(hl["value"]), color="r", ls="--", lw=0.8,
                               label=str(hl.get("label", "")))
            ax.set_xlabel("time [s]")
            ax.set_ylabel(axis_label(panel[0]) if len(panel) == 1 else
                          "[" + axis_label(panel[0]).split("[")[-1])
            ax.grid(True, alpha=0.3)
            if len(panel) > 1 or s in res.references or spec.get("hline"):
                ax.legend(fontsize=7)
        for ax in list(axes.flat)[len(panels):]:
            ax.set_visible(False)
        fig.suptitle(str(spec.get("title", name)), fontsize=10)
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


# --- batch ---------------------------------------------------------------------------------------
BATCH_SIGNALS = ("z_m", "v_x_m_s", "v_xy_m_s", "mdot_kg_s", "alpha_deg", "thrust_to_weight",
                 "pump_power_W", "auv_z_m", "auv_mdot_p_kg_s", "distance_m", "lag_xy_m")


@dataclass
class BatchResult:
    """One scenario over many parameter sets: the sets, per-sample metrics, statistics."""

    scenario: Scenario
    keys: list[str]
    values: np.ndarray                      # (N, len(keys))
    metrics: dict[str, np.ndarray]          # column -> (N,) e.g. 'z_m.max', 'energy.pump_hydraulic_J'
    stats: dict[str, Any]
    #: domain warnings over all samples by code (jetocp.domain); per sample: metrics['warnings']
    warnings: dict[str, int] = field(default_factory=dict)

    def table(self) -> dict[str, Any]:
        cols: dict[str, Any] = {"sample": np.arange(self.values.shape[0])}
        for i, k in enumerate(self.keys):
            cols[k] = self.values[:, i]
        cols.update(self.metrics)
        return cols

    def summary(self) -> dict[str, Any]:
        w = self.metrics.get("warnings", np.zeros(0))
        out: dict[str, Any] = {"scenario": self.scenario.name, "samples": int(self.values.shape[0]),
                               "varied": self.keys, "solver": self.stats, "metrics": {},
                               "warnings": {"total": int(sum(self.warnings.values())),
                                            "samples_with_warnings": int(np.sum(w > 0)),
                                            "by_code": dict(self.warnings)}}
        for k, v in self.metrics.items():
            v = np.asarray(v, float)
            f = v[np.isfinite(v)]
            out["metrics"][k] = ({} if f.size == 0 else {
                "mean": float(f.mean()), "std": float(f.std()), "min": float(f.min()),
                "p05": float(np.percentile(f, 5)), "p50": float(np.percentile(f, 50)),
                "p95": float(np.percentile(f, 95)), "max": float(f.max()),
                "n_finite": int(f.size)})
        return out


def _q_doc_set(doc: dict[str, Any], qname: str, value: float) -> None:
    """Write block parameter ``qname`` (System.q_names, e.g. 'jetpack.inputs.mdot.limits[0]',
    'jetpack.inputs.mdot.reference.value') into a scenario document."""
    import re
    parts = qname.split(".")
    node: Any = doc
    for i, part in enumerate(parts):
        m = re.fullmatch(r"(\w+)\[(\d+)\]", part)
        last = i == len(parts) - 1
        if m:
            lst = node.get(m.group(1))
            if isinstance(lst, list) and int(m.group(2)) < len(lst):
                lst[int(m.group(2))] = value
            return
        nxt = node.get(part) if isinstance(node, dict) else None
        if last or (not isinstance(nxt, dict) and parts[i + 1:] == ["value"]):
            node[part] = value       # a plain number stands for {type = "constant", value}
            return
        if not isinstance(nxt, dict):
            node[part] = nxt = {}
        node = nxt


def _validate_batch_sets(sc: Scenario, system: System, keys: Sequence[str], PV: np.ndarray,
                         QV: np.ndarray) -> None:
    """Validate the varied sets like --set would, naming the sample: parameters through
    Parameters.override (every set up to 5000, beyond that the extremes of each key and 1000
    spread sets: a single field's range is violated only at its extremes), block parameters
    (gains, limits, references, initial states) by loading and building the scenario at the
    extremes of each varied key (reach of the reference, z >= 0 at the start, N > 0, ...)."""
    pnames = numeric_names()
    N = PV.shape[0]
    pk = [k for k in keys if k in pnames]
    qk = [k for k in keys if k not in pnames]
    ext: set[int] = set()
    for k in keys:
        col = PV[:, pnames.index(k)] if k in pnames else QV[:, system.q_names.index(k)]
        ext |= {int(np.argmin(col)), int(np.argmax(col))}
    if pk:
        rows = set(range(N)) if N <= 5000 else ext | set(range(0, N, N // 1000))
        for i in sorted(rows):
            try:
                sc.params.override({k: float(PV[i, pnames.index(k)]) for k in pk})
            except InputError as exc:
                raise InputError(f"batch sample {i}: {exc}") from None
    if qk:
        base = copy.deepcopy(sc.raw)
        base.pop("_where", None)
        for i in sorted(ext):
            doc = copy.deepcopy(base)
            for k in qk:
                _q_doc_set(doc, k, float(QV[i, system.q_names.index(k)]))
            for k in pk:
                s_, f_ = k.split(".", 1)
                doc.setdefault("params", {}).setdefault(s_, {})[f_] = float(
                    PV[i, pnames.index(k)])
            try:
                build_system(load_sim_scenario(doc))
            except InputError as exc:
                vals = ", ".join(f"{k} = {QV[i, system.q_names.index(k)]:g}" for k in qk)
                raise InputError(f"batch sample {i} ({vals}): {exc}") from None


def batch_memory(system: System, n_sets: int, n_samples: int, n_signals: int,
                 chunk: int = 32) -> float:
    """Bytes a batch holds at its peak: per set the parameter and block-parameter rows, the
    initial state, the drawn values and ~6 Python floats per metric column (48 bytes each,
    lists until the end) plus its statistics dict; one chunk of trajectories and modes
    (bounded to ~256 MB) and one set's metric signals."""
    per_set = (8 * (len(system.p_values) + len(system.q_values) + system.nx + 8)
               + 48 * (6 * n_signals + len(system.energy_names) + 2) + 1000)
    traj = (min(chunk, n_sets, max(1, int(256e6 // (8 * system.nx * n_samples))))
            * 8 * n_samples * (2 * system.nx + 4) + 8 * n_samples * n_signals)
    return float(n_sets) * per_set + traj


def check_batch_memory(scenario: Scenario | str | Path | Mapping[str, Any],
                       overrides: Sequence[str] | None, n_sets: int,
                       signals: Sequence[str] = BATCH_SIGNALS) -> None:
    """InputError (exit 2) when a batch of ``n_sets`` would not fit in memory: called before
    the sets are drawn (1e8 sets of 2 keys are 1.6 GB already) and again by simulate_batch."""
    from .resources import check_memory
    sc = load_sim_scenario(scenario, overrides)
    t_end, dt, opts = _options(sc)
    system, _ = _system_and_integrator(sc, opts)
    n = int(round(t_end / dt)) + 1
    want = [s_ for s_ in signals if s_ in system.signal_names]
    check_memory(batch_memory(system, n_sets, n, len(want)),
                 f"batch {sc.name}: {n_sets} sets of {n} samples",
                 "fewer sets (--samples) or a larger [simulation] dt")


def simulate_batch(scenario: Scenario | str | Path | Mapping[str, Any],
                   samples: Mapping[str, Sequence[float]], overrides: Sequence[str] | None = None,
                   *, threads: int = 2, chunk: int = 32, progress: bool = True,
                   signals: Sequence[str] = BATCH_SIGNALS) -> BatchResult:
    """Simulate one scenario for many parameter sets in mapped CasADi calls.

    ``samples`` maps a key to N values: a numeric parameter (``jetpack.m_dry``, ``jetpack.kappa``)
    or any block parameter of the scenario (``jetpack.inputs.mdot.P``, ``jetpack.initial.z``;
    see ``System.q_names``). The integrator Function is mapped over the samples with
    ``Function.map(n, "thread", threads)``; a sample with a surface event in a segment is
    finished serially with the exact event handling of :func:`integrate`. Each set's
    domain warnings (jetocp.domain) are counted in ``metrics['warnings']``."""
    import contextlib

    from .output import Progress
    sc = load_sim_scenario(scenario, overrides)
    system = build_system(sc)
    t_end, dt, opts = _options(sc)
    integ = Integrator(system, opts)
    pnames = numeric_names()
    keys = list(samples)
    if not keys:
        raise InputError("batch: no parameter to vary")
    N = len(samples[keys[0]])
    if N < 1 or any(len(samples[k]) != N for k in keys):
        raise InputError("batch: every varied key needs the same number of values (>= 1)")
    check_batch_memory(sc, None, N, signals)
    PV = np.tile(system.p_values, (N, 1))
    QV = np.tile(system.q_values, (N, 1))
    for k in keys:
        vals = np.asarray(samples[k], float)
        if not np.all(np.isfinite(vals)):
            raise InputError(f"batch: non-finite values for '{k}'")
        if k in pnames:
            PV[:, pnames.index(k)] = vals
        elif k in system.q_names:
            QV[:, system.q_names.index(k)] = vals
        else:
            raise InputError(f"batch: unknown key '{k}'"
                             f"{closest(k, pnames + system.q_names)} (a parameter "
                             f"'section.field' or a block parameter of this scenario)")
    _validate_batch_sets(sc, system, keys, PV, QV)
    n = int(round(t_end / dt))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * t_end:
        raise InputError(f"[simulation] t_end = {t_end:g} s is not a multiple of dt = {dt:g} s")
    t = np.linspace(0.0, t_end, n + 1)
    nx = system.nx
    X0 = np.array(system.x0_fun.map(N)(PV.T, QV.T)).T
    stats: dict[str, Any] = {"integrator": opts.method, "rtol": opts.rtol, "atol": opts.atol,
                             "n_steps": None, "n_rhs_evals": None, "threads": threads,
                             "serial_segments": 0}
    per_sample: list[dict[str, Any]] = [{"n_steps": 0, "n_rhs_evals": 0, "impacts": [],
                                         "liftoffs": [], "segments": 0} for _ in range(N)]
    # one window over the whole horizon (up to FIRST_SEGMENT samples): the ODE freezes once
    # a body is past its surface (FREEZE_DEPTH), so a sample that falls back onto the water
    # costs the mapped call little after its impact, and _advance goes on from the event
    win = n if n <= FIRST_SEGMENT else SEGMENT
    windows = [(k, min(n, k + win)) for k in range(0, n, win)]
    # a chunk's trajectories stay below ~256 MB (1000 sets x 2e6 samples would not fit)
    chunk = max(1, min(int(chunk), int(256e6 // (8 * nx * (n + 1)))))
    chunks = [(a, min(N, a + chunk)) for a in range(0, N, chunk)]
    names = system.signal_names
    want = [s for s in signals if s in names]
    sub = system.signal_subset(want).map("signals_sub_map", "serial", n + 1, [1, 2], [])
    # the metrics' signals cost as much as the integration in CasADi's VM (3.5 ms per Run-4
    # sample); compiled to C 0.6 ms, bit-identical (gcc ~0.1 s once, cached on disk)
    stats["signals_eval"] = "casadi-vm"
    if N >= COMPILE_MIN_SAMPLES:
        sub, stats["signals_eval"] = compiled(sub, "batch_signals")
    cols: dict[str, list[float]] = {}
    maps: dict[tuple[int, int], ca.Function] = {}
    # Thread map or a serial loop of buffer calls: CasADi's thread map is slower than the loop
    # when the second core is busy (measured 3.2 against 2.2 ms per Run-4 sample on the shared
    # machine), so the first two chunks measure both and the faster is used for the rest
    # (same integrator, same inputs: identical results).
    mode = "serial" if threads <= 1 or len(chunks) < 3 else "calibrate"
    timing: dict[str, float] = {}
    t_int = t_metrics = 0.0

    def run_chunk(a: int, b: int, how: str) -> tuple[np.ndarray, np.ndarray]:
        m = b - a
        Xc = np.empty((m, nx, n + 1))
        Rc = np.zeros((m, 2, n + 1))
        Xc[:, :, 0] = X0[a:b]
        rc = np.array([initial_modes(system, X0[i], PV[i], QV[i]) for i in range(a, b)])
        Rc[:, :, 0] = rc
        for k, last in windows:
            w = last - k
            F = integ.function(w)
            P = np.hstack([PV[a:b], QV[a:b], rc, np.full((m, 1), t[last] - t[k])])
            ok = np.ones(m, bool)
            if how == "thread":
                key = (w, m)
                if key not in maps:
                    maps[key] = F.map(m, "thread", threads)
                try:
                    # outputs of the mapped samples are concatenated: (nx, m * w)
                    Y = _fast_call(maps[key], {0: Xc[:, :, k].T, 2: P.T}, 0)
                    Xc[:, :, k + 1:last + 1] = Y.reshape(nx, m, w).transpose(1, 0, 2)
                except RuntimeError:
                    interrupts.check()
                    ok[:] = False
            else:
                for j in range(m):
                    try:
                        Xc[j, :, k + 1:last + 1] = _fast_call(F, {0: Xc[j, :, k], 2: P[j]}, 0)
                    except RuntimeError:
                        interrupts.check()
                        ok[j] = False
            for j in range(m):
                i = a + j
                failed = (not ok[j]) or (not np.all(np.isfinite(Xc[j, :, k + 1:last + 1])))
                if failed or _first_event(system, Xc[j], t, k, last, rc[j], PV[i],
                                          QV[i]) is not None:
                    stats["serial_segments"] += 1
                    try:
                        # an event: the mapped samples up to it are kept and checked by
                        # _advance, which goes on from the event (a failure: from k)
                        rc[j] = _advance(system, integ, Xc[j], Rc[j], t, k, last, rc[j], PV[i],
                                         QV[i], per_sample[i], filled=None if failed else last)
                    except SolverError:
                        Xc[j, :, k + 1:] = np.nan
                else:
                    Rc[j, :, k + 1:last + 1] = rc[j][:, None]
        return Xc, Rc

    warn_codes: dict[str, int] = {}
    with (Progress(len(chunks), f"batch {sc.name} x{N}") if progress
          else contextlib.nullcontext()) as bar:
        for ci, (a, b) in enumerate(chunks):
            interrupts.check()
            how = mode
            if mode == "calibrate":
                how = "thread" if ci == 0 else "serial"
            if how == "thread":
                # build the mapped Functions first: their construction (~0.1 s for 6000
                # samples x 32 sets) is a one-off that must not bias the calibration
                for k, last in windows:
                    if (last - k, b - a) not in maps:
                        maps[(last - k, b - a)] = integ.function(last - k).map(
                            b - a, "thread", threads)
            tc = time.perf_counter()
            Xc, Rc = run_chunk(a, b, how)
            dt_c = time.perf_counter() - tc
            t_int += dt_c
            if mode == "calibrate":
                timing[how] = dt_c / (b - a)
                if ci == 1:
                    mode = min(timing, key=timing.get)
            tm = time.perf_counter()
            for j in range(b - a):
                i = a + j
                warns = limit_warnings(system, PV[i], QV[i])
                if np.all(np.isfinite(Xc[j])):
                    warns += trajectory_warnings(system, t, Xc[j], Rc[j], PV[i], QV[i])
                for w_ in warns:
                    warn_codes[w_["code"]] = warn_codes.get(w_["code"], 0) + 1
                cols.setdefault("warnings", []).append(len(warns))
                if not np.all(np.isfinite(Xc[j])):
                    for s_ in want:
                        for mk in ("final", "max", "t_max", "min", "overshoot_pct",
                                   "settling_time"):
                            cols.setdefault(f"{s_}.{mk}", []).append(math.nan)
                    for e in system.energy_names:
                        cols.setdefault(f"energy.{e}", []).append(math.nan)
                    continue
                Yi = _fast_call(sub, {0: Xc[j], 1: PV[i], 2: QV[i], 3: Rc[j]})
                for jj, s_ in enumerate(want):
                    info = stepinfo(t, Yi[jj], reference=system.references.get(s_))
                    for mk in ("final", "max", "t_max", "min", "overshoot_pct", "settling_time"):
                        cols.setdefault(f"{s_}.{mk}", []).append(info[mk])
                for e, jj in zip(system.energy_names, system.energy_index):
                    cols.setdefault(f"energy.{e}", []).append(float(Xc[j, jj, -1]))
            t_metrics += time.perf_counter() - tm
            if bar is not None:
                bar.update(1)
    stats["wall_time_s"] = t_int
    stats["metrics_time_s"] = t_metrics
    stats["parallel"] = (f"thread map x{threads}" if mode == "thread" else "serial loop") + (
        "" if not timing else " (measured per sample: " + ", ".join(
            f"{k_} {v * 1e3:.2f} ms" for k_, v in timing.items()) + ")")
    stats["impacts"] = int(sum(len(s_["impacts"]) for s_ in per_sample))
    stats["liftoffs"] = int(sum(len(s_["liftoffs"]) for s_ in per_sample))
    cols["impacts"] = [len(s["impacts"]) for s in per_sample]
    vals = np.column_stack([PV[:, pnames.index(k)] if k in pnames
                            else QV[:, system.q_names.index(k)] for k in keys])
    return BatchResult(scenario=sc, keys=keys, values=vals,
                       metrics={k: np.asarray(v, float) for k, v in cols.items()}, stats=stats,
                       warnings=warn_codes)
