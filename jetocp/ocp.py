"""Trajectory optimisation (SPEC §9): minimum-energy take-off, transitions and co-design.

Built on the free-flight model Functions of :mod:`jetocp.models` (the same ones the simulator
uses), transcribed into one NLP and solved by IPOPT through CasADi with exact Hessians.

* Every model input (ṁ, α, ψ) becomes a state and its rate the control, so pump-rate and
  vectoring-rate limits are plain bounds and the optimal flow is continuous.
* Transcriptions (:class:`Transcription`): direct multiple shooting with RK4 (SX, inlined) or
  CVODES steps (MX), and direct collocation (Legendre or Radau points of a chosen degree).
* The model parameter vector ``p`` (``Parameters.vector()``) and the objective weights are NLP
  parameters, and every bound (altitude, flow, rate, T range, sizing limits) is a solver input,
  so :meth:`TrajectoryProblem.solve` re-solves with new numbers without rebuilding (warm start).
* Co-design: D1, D2 become decision variables substituted into ``p``, with the sizing conditions
  of Chapter 5 imposed at the final hover.

Time is normalised: τ = t/T ∈ [0, 1], so a free final time T is one more decision variable.
"""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from . import sizing, steady
from . import interrupts
from .errors import InputError, SolverError
from .models import INPUT_NAMES, STATE_NAMES, UNITS, models
from .params import Conventions, Parameters, from_degrees, numeric_names

__all__ = [
    "Transcription", "OCPSpec", "CodesignSpec", "TrajectoryProblem", "OCPResult",
    "optimise_trajectory", "resimulate", "check_feasible", "codesign_grid", "METHODS",
    "INTEGRATORS", "SCHEMES", "OBJECTIVES", "MODELS", "compare_with_simulation",
    "settling_time", "sizing_at_hover", "sizing_ok", "optimise", "load_ocp_scenario",
    "OCP_TABLES", "comparison_run", "flow_floor",
]

METHODS = ("multiple_shooting", "collocation")
INTEGRATORS = ("rk4", "cvodes")
SCHEMES = ("legendre", "radau")
OBJECTIVES = ("energy", "time", "mixed")
MODELS = ("jetpack_1d", "jetpack_2d", "jetpack_3d")
STARTS = ("surface_rest", "hover")
ENDS = ("hover", "cruise")


def _opt(default: Any, unit: str, doc: str, *, lo: float = -math.inf, hi: float = math.inf,
         choices: tuple[str, ...] | None = None, key: str | None = None, deg: bool = False,
         integer: bool = False) -> Any:
    """A field whose metadata drives the scenario keys, the checks and the docs."""
    return field(default=default, metadata=dict(unit=unit, doc=doc, lo=lo, hi=hi,
                                                choices=choices, key=key, deg=deg,
                                                integer=integer))


def _scenario_key(f: dataclasses.Field) -> str:
    md = f.metadata
    if md["key"]:
        return md["key"]
    if md["choices"] is not None or md["unit"] in ("-", ""):
        return f.name
    suffix = {"m": "_m", "m/s": "_m_s", "kg/s": "_kg_s", "kg/s^2": "_kg_s2", "s": "_s",
              "W": "_W", "Pa": "_Pa", "rad": "_deg", "rad/s": "_deg_s"}[md["unit"]]
    return f.name + suffix


class _Spec:
    """Validation and scenario (de)serialisation shared by the option dataclasses."""

    _table = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            md, v = f.metadata, getattr(self, f.name)
            where = f"[{self._table}] {_scenario_key(f)}"
            if md["choices"] is not None:
                if v not in md["choices"]:
                    raise InputError(f"{where} = {v!r}: expected one of "
                                     f"{', '.join(repr(c) for c in md['choices'])}")
                continue
            if isinstance(v, tuple):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                unit = "" if md["unit"] in ("-", "") else f" ({md['unit']})"
                kind = "an integer" if md["integer"] else "a number"
                raise InputError(f"{where} = {v!r}: expected {kind}{unit}")
            if math.isnan(v):
                raise InputError(f"{where} = {v!r}: not a number")
            if md["integer"] and v != int(v):
                raise InputError(f"{where} = {v!r}: expected an integer")
            if not md["lo"] <= v <= md["hi"]:
                scale = 180 / math.pi if md["deg"] else 1.0
                raise InputError(f"{where} = {v * scale:g}: out of range, expected "
                                 f"[{md['lo'] * scale:g}, {md['hi'] * scale:g}]")

    @classmethod
    def keys(cls) -> list[str]:
        return [_scenario_key(f) for f in dataclasses.fields(cls)]

    @classmethod
    def from_table(cls, table: Mapping[str, Any], where: str = "") -> "_Spec":
        """Build from a scenario table (keys with unit suffixes; angles in degrees)."""
        from .scenario import check_keys
        check_keys(table, cls.keys(), f"{where} [{cls._table}]".strip())
        kw: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            k = _scenario_key(f)
            if k in table:
                v = table[k]
                if f.metadata["deg"]:       # checked in degrees: a message quotes the user's value
                    md = f.metadata
                    v = from_degrees(f"{where} [{cls._table}] {k}".strip(), v, md["lo"], md["hi"],
                                     unit="deg/s" if md["unit"] == "rad/s" else "deg")
                if isinstance(f.default, tuple):
                    v = tuple(v) if isinstance(v, (list, tuple)) else (v,)
                kw[f.name] = v
        return cls(**kw)

    def replace(self, **kw: Any) -> "_Spec":
        return dataclasses.replace(self, **kw)


@dataclass(frozen=True)
class Transcription(_Spec):
    """How the continuous problem becomes an NLP."""

    _table = "transcription"
    method: str = _opt("collocation", "-", "direct 'collocation' or 'multiple_shooting'",
                       choices=METHODS)
    N: int = _opt(100, "-", "number of control intervals", lo=2, hi=5000, integer=True)
    scheme: str = _opt("legendre", "-", "collocation points: 'legendre' (Gauss, order 2d) or "
                       "'radau' (order 2d-1, stiffly accurate)", choices=SCHEMES)
    degree: int = _opt(3, "-", "collocation polynomial degree", lo=1, hi=9, integer=True)
    integrator: str = _opt("rk4", "-", "multiple-shooting step: 'rk4' (fixed steps, inlined) or "
                           "'cvodes' (adaptive BDF, MX)", choices=INTEGRATORS)
    substeps: int = _opt(1, "-", "RK4 steps per interval (multiple shooting)", lo=1, hi=100,
                         integer=True)
    expand: str = _opt("sx", "-", "'sx': expand the NLP into one SX graph (build once, fastest "
                       "iterations and re-solves); 'mx': keep calls of the mapped SX interval "
                       "Functions (several times faster to build, slower per iteration)",
                       choices=("sx", "mx"))
    tol: float = _opt(1e-8, "-", "IPOPT convergence tolerance", lo=1e-14, hi=1e-2)
    max_iter: int = _opt(3000, "-", "IPOPT iteration limit", lo=1, hi=100000, integer=True)


@dataclass(frozen=True)
class OCPSpec(_Spec):
    """The continuous optimal-control problem: model, boundary conditions, bounds, objective."""

    _table = "ocp"
    model: str = _opt("jetpack_1d", "-", "dynamics: jetpack_1d (z, v_z), jetpack_2d (+x, v_x, α) "
                      "or jetpack_3d (+y, v_y, ψ)", choices=MODELS)
    start: str = _opt("surface_rest", "-", "'surface_rest': at rest on the water, thrust = weight "
                      "(ṁ = take-off flow, Eq 3.50); 'hover': hovering at z0", choices=STARTS)
    end: str = _opt("hover", "-", "'hover' at rest at z_f (ṁ = hover flow, Eq 3.16) or 'cruise': "
                    "level flight at v_f, z_f (steady, all accelerations zero)", choices=ENDS)
    z0: float = _opt(0.0, "m", "start altitude of a 'hover' start", lo=0, hi=1000)
    z_f: float = _opt(10.0, "m", "final altitude", lo=0, hi=1000)
    v_f: float = _opt(15.0, "m/s", "final horizontal speed of a 'cruise' end", lo=0, hi=200)
    heading_f: float = _opt(math.radians(20.0), "rad",
                            "3D: final direction of travel and yaw ψ(T)", lo=-math.pi, hi=math.pi,
                            deg=True)
    psi0: float = _opt(0.0, "rad", "3D: initial yaw ψ(0)", lo=-math.pi, hi=math.pi, deg=True)
    mdot_min: float = _opt(0.0, "kg/s", "lower pump-flow bound (thrust grows with ṁ², so ṁ < 0 "
                           "must be excluded)", lo=0, hi=5000)
    mdot_max: float = _opt(116.0, "kg/s", "upper pump-flow bound (Sec 6.2.4)", lo=0, hi=5000)
    mdot_rate_max: float = _opt(50.0, "kg/s^2", "pump-rate limit |dṁ/dt|", lo=0, hi=1e5)
    alpha_max: float = _opt(math.radians(45.0), "rad", "thrust-vector angle limit |α|",
                            lo=0, hi=math.pi / 2, deg=True)
    alpha_rate_max: float = _opt(math.radians(30.0), "rad/s", "vectoring-rate limit |dα/dt|",
                                 lo=0, hi=100, deg=True)
    psi_rate_max: float = _opt(math.radians(30.0), "rad/s", "yaw-rate limit |dψ/dt|",
                               lo=0, hi=100, deg=True)
    z_min: float = _opt(0.0, "m", "lowest altitude (the water surface)", lo=-10, hi=1000)
    v_max: float = _opt(60.0, "m/s", "bound on every velocity component (keeps the NLP bounded)",
                        lo=0.1, hi=1000)
    T_min: float = _opt(1.0, "s", "shortest final time", lo=0, hi=1e5)
    T_max: float = _opt(60.0, "s", "longest final time (T_min = T_max: fixed time)", lo=0, hi=1e5)
    T_guess: float = _opt(8.0, "s", "initial guess of the final time", lo=1e-3, hi=1e5)
    jet_velocity_max: float = _opt(math.inf, "m/s", "path limit on the jet velocity of the "
                                   "hydraulics (ṁ/(ρ n A2)); inf = none", lo=0, hi=math.inf)
    power_max: float = _opt(math.inf, "W", "path limit on the hydraulic pump power ṁ g h_pump "
                            "(Eq 3.36); inf = none", lo=0, hi=math.inf)
    minimise: str = _opt("energy", "-", "'energy' ∫ṁ g h_pump dt (Eq 3.36), 'time' T, or "
                         "'mixed' energy + time_price·T", choices=OBJECTIVES)
    time_price: float = _opt(20e3, "W", "'mixed': price of one second in J (an equivalent power)",
                             lo=0, hi=1e9)
    guess: str = _opt("smooth", "-", "initial guess: 'smooth' (cubic climb between the boundary "
                      "states) or 'simulation' (the closed-loop run of [compare] scenario)",
                      choices=("smooth", "simulation"))


# Chapter-5 conditions as rows of the co-design NLP: (quantity of jetocp.sizing, row scale),
# in the order of the CodesignSpec limits below.
_SIZING_ROWS = [("jet_velocity_m_s", 10.0), ("hose_velocity_m_s", 10.0), ("weight_ratio", 1.0),
                ("pump_pressure_abs_Pa", 1e5), ("reynolds", 1e5)]
_SIZING_Q = list(sizing.QUANTITIES)
_CH5 = {c.quantity: c for c in sizing.CHAPTER5}


@dataclass(frozen=True)
class CodesignSpec(_Spec):
    """D1, D2 (and a list of nozzle counts) chosen with the trajectory, sized at the final hover
    by the conditions of Sec 5.3 (SPEC §8)."""

    _table = "codesign"
    D1_min: float = _opt(0.08, "m", "smallest hose diameter", lo=1e-3, hi=1)
    D1_max: float = _opt(0.15, "m", "largest hose diameter", lo=1e-3, hi=1)
    D2_min: float = _opt(0.03, "m", "smallest nozzle diameter", lo=1e-3, hi=1)
    D2_max: float = _opt(0.08, "m", "largest nozzle diameter", lo=1e-3, hi=1)
    nozzles: tuple = _opt((2,), "-", "nozzle counts to try (the best one is reported)")
    jet_velocity_max: float = _opt(_CH5["jet_velocity_m_s"].max, "m/s",
                                   "primary condition: jet velocity at hover", lo=0, hi=1e3)
    hose_velocity_max: float = _opt(_CH5["hose_velocity_m_s"].max, "m/s",
                                    "primary condition: hose velocity at hover", lo=0, hi=1e3)
    weight_ratio_min: float = _opt(_CH5["weight_ratio"].min, "-",
                                   "secondary: net weight / lifted-water weight", lo=0, hi=100)
    pressure_abs_max: float = _opt(_CH5["pump_pressure_abs_Pa"].max, "Pa",
                                   "secondary: absolute pump pressure", lo=0, hi=1e8)
    reynolds_min: float = _opt(_CH5["reynolds"].min, "-", "secondary: hose Reynolds number",
                               lo=0, hi=1e9)
    grid_D1: int = _opt(6, "-", "grid points in D1 for the grid comparison (0: none)", lo=0,
                        hi=200, integer=True)
    grid_D2: int = _opt(6, "-", "grid points in D2 for the grid comparison", lo=0, hi=200,
                        integer=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        for n in self.nozzles:
            if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 8:
                raise InputError(f"[codesign] nozzles: {n!r} is not an integer in [1, 8]")
        if self.D1_min > self.D1_max or self.D2_min > self.D2_max:
            raise InputError("[codesign]: empty diameter range (D1_min_m > D1_max_m or "
                             "D2_min_m > D2_max_m)")




# ---------------------------------------------------------------------------------------------
def _pidx(name: str) -> int:
    return numeric_names().index(name)


def _model_dim(model: str) -> int:
    """1, 2 or 3: the dimension of a jetpack model name."""
    return int(model[-2])


@dataclass(frozen=True)
class _Model:
    """The augmented dynamics of one model: states = model states + model inputs, controls = the
    input rates. Built from the free-flight RHS (the water surface is the bound z >= z_min)."""

    name: str
    f: ca.Function          # (x, u, p) -> xdot
    power: ca.Function      # (x, p) -> hydraulic pump power [W], Eq 3.36
    acc: ca.Function        # (x, p) -> accelerations
    hyd: ca.Function        # (x, p) -> hydraulics outputs at the state
    mass: ca.Function       # (x, p) -> m
    state_names: list[str]
    control_names: list[str]
    n_phys: int             # number of physical states
    iz: int                 # index of z
    iv: list[int]           # indices of the velocities


def _augmented(params: Parameters, name: str, surface: bool = False) -> _Model:
    """The model with its inputs as states and their rates as controls (built once per set of
    conventions: the numbers enter through p)."""
    return _augmented_built(params.model, name, surface)


@functools.lru_cache(maxsize=32)
def _augmented_built(conv: Conventions, name: str, surface: bool) -> _Model:
    M = models(conv)
    rhs = M.dynamics(name if surface else name + "_free")
    phys, inputs = STATE_NAMES[name], INPUT_NAMES[name]
    nphys, nin = len(phys), len(inputs)
    x = ca.SX.sym("x", nphys + nin)
    u = ca.SX.sym("u", nin)
    p = ca.SX.sym("p", len(numeric_names()))
    out = rhs(x=x[:nphys], u=x[nphys:], p=p)
    xdot = ca.vertcat(out["xdot"], u)
    iz = phys.index("z")
    iv = [i for i, s in enumerate(phys) if s.startswith("v_")]
    h = M.hydraulics(mdot=x[nphys], z=x[iz], v_i=0, p=p)
    hyd = ca.Function("hyd", [x, p], [h["vj"], h["vh"], h["Re"], h["p_abs"], h["P_hyd"]],
                      ["x", "p"], ["vj", "vh", "Re", "p_abs", "P_hyd"])
    return _Model(
        name=name + ("" if not surface else "_surface"),
        f=ca.Function("f", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"]),
        power=ca.Function("power", [x, p], [h["P_hyd"]], ["x", "p"], ["P_hyd"]),
        acc=ca.Function("acc", [x, p], [out["acc"]], ["x", "p"], ["acc"]),
        hyd=hyd, mass=ca.Function("m", [x, p], [out["m"]], ["x", "p"], ["m"]),
        state_names=list(phys) + list(inputs), control_names=[f"{s}_rate" for s in inputs],
        n_phys=nphys, iz=iz, iv=iv)


def _units(name: str) -> str:
    if name.endswith("_rate"):
        return UNITS[name[:-5]] + "/s"
    return UNITS[name]


@dataclass
class _Boundary:
    """Numeric boundary values and which equilibrium residuals are imposed."""

    x0: np.ndarray          # full start state (NaN = free)
    xf: np.ndarray          # full end state (NaN = free)
    eq0: list[int] = field(default_factory=list)    # acc components = 0 at start
    eqf_dir: np.ndarray | None = None               # end: rows of a matrix R, R·acc = 0
    guess0: np.ndarray | None = None                # full numeric start state for the guess
    guessf: np.ndarray | None = None


def _boundary(params: Parameters, spec: OCPSpec) -> _Boundary:
    """Start/end states, cached (a solve asks three times; callers must not modify the arrays)."""
    try:
        return _boundary_cached(params, spec)
    except TypeError:          # an unhashable parameter value: compute it directly
        return _boundary_cached.__wrapped__(params, spec)


@functools.lru_cache(maxsize=256)
def _boundary_cached(params: Parameters, spec: OCPSpec) -> _Boundary:
    """Start/end states. Flows (and α at a cruise end) are *not* fixed: the equilibrium residual
    fixes them, which stays exact when D1, D2 are decision variables (co-design)."""
    name = spec.model
    phys, inputs = STATE_NAMES[name], INPUT_NAMES[name]
    n = len(phys) + len(inputs)
    idx = {s: i for i, s in enumerate(phys + inputs)}
    dim = int(name[-2])
    nan = np.full(n, np.nan)
    x0, xf = nan.copy(), nan.copy()
    # start: at rest, zero vectoring
    for s in phys:
        x0[idx[s]] = 0.0
    x0[idx["z"]] = spec.z0 if spec.start == "hover" else 0.0
    if dim >= 2:
        x0[idx["alpha"]] = 0.0
    if dim == 3:
        x0[idx["psi"]] = spec.psi0
    eq0 = [dim - 1]           # the vertical acceleration (acc = [a_x, (a_y,) a_z])
    g0 = x0.copy()
    g0[idx["mdot"]] = steady.hover_mdot(params, float(x0[idx["z"]]))
    # end: at z_f, x and y free, velocities fixed; the flow (and α) from the equilibrium
    xf[idx["z"]] = spec.z_f
    for s in phys:
        if s.startswith("v_"):
            xf[idx[s]] = 0.0
    if dim >= 2:
        xf[idx["alpha"]] = 0.0
    if dim == 3:
        xf[idx["psi"]] = spec.heading_f
    if spec.end == "hover":
        R = np.zeros((1, dim))
        R[0, dim - 1] = 1.0
        mdot_f, alpha_f = steady.hover_mdot(params, spec.z_f), 0.0
    else:
        if dim == 1:
            raise InputError("[ocp] end = 'cruise' needs model = 'jetpack_2d' or 'jetpack_3d'")
        mdot_f, alpha_f = _cruise(params, spec.z_f, spec.v_f)
        xf[idx["alpha"]] = np.nan
        if dim == 2:
            xf[idx["v_x"]] = spec.v_f
            R = np.eye(2)
        else:
            c, s_ = math.cos(spec.heading_f), math.sin(spec.heading_f)
            xf[idx["v_x"]], xf[idx["v_y"]] = spec.v_f * c, spec.v_f * s_
            # along-track and vertical balance; the cross-track one holds identically once the
            # thrust points along the travel direction (ψ(T) = heading), so imposing it too would
            # make the constraint Jacobian rank-deficient.
            R = np.array([[c, s_, 0.0], [0.0, 0.0, 1.0]])
    gf = xf.copy()
    gf[idx["mdot"]] = mdot_f
    if dim >= 2:
        gf[idx["alpha"]] = alpha_f
    return _Boundary(x0=x0, xf=xf, eq0=eq0, eqf_dir=R, guess0=g0, guessf=gf)


def _cruise(params: Parameters, z: float, v: float) -> tuple[float, float]:
    if v == 0:
        return steady.hover_mdot(params, z), 0.0
    return steady.cruise_from_speed(params, z, v)


#: Collocation of degree <= 2: z_c − z_min >= −θ·((z_k − z_min) + (z_k+1 − z_min)) (_build).
Z_COLL_THETA = 0.5

# ---------------------------------------------------------------------------------------------
_FF_STEPS = 200
_FF_CACHE: dict[Any, ca.Function] = {}


def _full_throttle(params: Parameters) -> ca.Function:
    """(y0 = [z, v_z, t], a = [ṁ0, rate, cap, dt], p) -> the 1D free-flight climb at full throttle,
    ṁ(t) = min(ṁ0 + rate·t, cap), by RK4 (_FF_STEPS steps of dt): a bound on how fast any flow
    profile that respects the rate and flow limits can climb. Cached per convention set."""
    key = params.model
    if key not in _FF_CACHE:
        rhs = models(params).dynamics("jetpack_1d_free")
        y, a, p = ca.SX.sym("y", 3), ca.SX.sym("a", 4), ca.SX.sym("p", len(numeric_names()))

        def f(yy: Any) -> Any:
            md = ca.fmin(a[0] + a[1] * yy[2], a[2])
            return ca.vertcat(rhs(x=yy[:2], u=md, p=p)["xdot"], 1.0)
        dt = a[3]
        k1 = f(y)
        k2 = f(y + dt / 2 * k1)
        k3 = f(y + dt / 2 * k2)
        k4 = f(y + dt * k3)
        step = ca.Function("ff_step", [y, a, p], [y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        _FF_CACHE[key] = step.mapaccum("ff", _FF_STEPS)
    return _FF_CACHE[key]


def flow_floor(params: Parameters, spec: OCPSpec) -> float:
    """The lower flow bound [kg/s] the NLP uses: ``spec.mdot_min``, raised to a tiny positive flow
    where the preset's hydraulics are undefined at ṁ = mdot_min (found with a Colebrook friction
    that was NaN below Re ≈ 1, i.e. ṁ ≲ 1e-4 kg/s): 10× the smallest power of ten at which the
    pump power is finite at the start, final and lowest altitudes. The thrust of such a flow is
    negligible (ṁ·vj ≈ 1e-6 N at 1e-3 kg/s), so the optimum is unchanged in every digit reported."""
    M, p = models(params), params.vector()
    zs = sorted({0.0, float(spec.z0), float(spec.z_f), float(max(spec.z_min, 0.0))})

    def finite(m: float) -> bool:
        return all(math.isfinite(float(M.hydraulics(mdot=m, z=z, v_i=0, p=p)["P_hyd"]))
                   for z in zs)
    if finite(spec.mdot_min):
        return spec.mdot_min
    for k in range(-8, 1):
        if finite(10.0 ** k):
            return max(spec.mdot_min, 10.0 ** (k + 1))
    return spec.mdot_min


def check_feasible(params: Parameters, spec: OCPSpec, tr: Transcription | None = None,
                   codesign: CodesignSpec | None = None) -> None:
    """Reject problems that cannot have a solution, naming the constraint that makes them
    impossible (decided from the steady states and the bounds before any solve)."""
    if tr is not None and tr.N < 2:
        raise InputError(f"[transcription] N = {tr.N}: at least 2 intervals are needed")
    if spec.T_min > spec.T_max:
        raise InputError(f"[ocp] T range is empty: T_min_s = {spec.T_min:g} > "
                         f"T_max_s = {spec.T_max:g}")
    if spec.mdot_min > spec.mdot_max:
        raise InputError(f"[ocp] flow range is empty: mdot_min_kg_s = {spec.mdot_min:g} > "
                         f"mdot_max_kg_s = {spec.mdot_max:g}")
    if spec.z_f < spec.z_min or (spec.start == "hover" and spec.z0 < spec.z_min):
        raise InputError(f"[ocp] z_f_m = {spec.z_f:g} (or z0_m) is below z_min_m = "
                         f"{spec.z_min:g}")
    if spec.start == "surface_rest" and spec.z_min > 0:
        raise InputError(f"[ocp] start = 'surface_rest' is at z = 0, below z_min_m = "
                         f"{spec.z_min:g}")
    if spec.end == "cruise" and spec.model == "jetpack_1d":
        raise InputError("[ocp] end = 'cruise' needs model = 'jetpack_2d' or 'jetpack_3d'")
    _check_actuator_limits(params, spec)
    if spec.minimise == "time" and spec.T_min == spec.T_max:
        raise InputError(f"[ocp] minimise = 'time' with T_min_s = T_max_s = {spec.T_max:g}: the "
                         f"final time is fixed, there is nothing to minimise (IPOPT would return "
                         f"any feasible trajectory); use minimise = 'energy' or free T")
    z_start = spec.z0 if spec.start == "hover" else 0.0
    if abs(spec.z_f - z_start) > spec.v_max * spec.T_max:
        raise InputError(f"end state unreachable: climbing {abs(spec.z_f - z_start):g} m at "
                         f"|v| <= v_max_m_s = {spec.v_max:g} takes at least "
                         f"{abs(spec.z_f - z_start) / spec.v_max:.3g} s > T_max_s = "
                         f"{spec.T_max:g}")
    if codesign is not None:
        # the flows, jet velocities and pump powers below depend on D1, D2, which the co-design
        # chooses: judged at the start size they could reject a problem another size solves
        _check_hose_length(params, spec)
        return
    b = _boundary(params, spec)
    M = models(params)
    p = params.vector()
    mdot_i = STATE_NAMES[spec.model].__len__()
    m0, mf = float(b.guess0[mdot_i]), float(b.guessf[mdot_i])
    what0 = "take-off flow (thrust = weight on the surface, Eq 3.50)" \
        if spec.start == "surface_rest" else f"hover flow at z0 = {spec.z0:g} m (Eq 3.16)"
    whatf = f"hover flow at z_f = {spec.z_f:g} m (Eq 3.16)" if spec.end == "hover" else \
        f"cruise flow at {spec.v_f:g} m/s, z_f = {spec.z_f:g} m"
    for m, what in ((m0, what0), (mf, whatf)):
        if m > spec.mdot_max:
            raise InputError(f"end state unreachable: the {what} is {m:.2f} kg/s > "
                             f"mdot_max_kg_s = {spec.mdot_max:g}")
        if m < spec.mdot_min:
            raise InputError(f"end state unreachable: the {what} is {m:.2f} kg/s < "
                             f"mdot_min_kg_s = {spec.mdot_min:g}")
        vj = float(M.hydraulics(mdot=m, z=0, v_i=0, p=p)["vj"])
        if vj > spec.jet_velocity_max:
            raise InputError(f"end state unreachable: the {what} ({m:.2f} kg/s) needs a jet "
                             f"velocity of {vj:.2f} m/s > jet_velocity_max_m_s = "
                             f"{spec.jet_velocity_max:g}")
    _check_hose_length(params, spec)
    for m, z, what in ((m0, float(b.guess0[STATE_NAMES[spec.model].index("z")]), what0),
                       (mf, spec.z_f, whatf)):
        Pw = float(M.hydraulics(mdot=m, z=z, v_i=0, p=p)["P_hyd"])
        if Pw > spec.power_max:
            raise InputError(f"end state unreachable: the {what} ({m:.2f} kg/s) needs a pump "
                             f"power of {Pw:.0f} W > power_max_W = {spec.power_max:g}")
    if spec.end == "hover" and spec.z_f > (spec.z0 if spec.start == "hover" else 0.0):
        # climbing needs thrust above the final weight at some point
        cap = spec.mdot_max
        if np.isfinite(spec.jet_velocity_max):
            A_jet = float(M.areas(p)[2])
            cap = min(cap, spec.jet_velocity_max * params.env.rho * A_jet)
        if cap <= mf * (1 + 1e-9):
            raise InputError(f"end state unreachable: climbing to z_f = {spec.z_f:g} m needs a "
                             f"flow above the hover flow {mf:.2f} kg/s, but the flow is capped at "
                             f"{cap:.2f} kg/s (mdot_max_kg_s / jet_velocity_max_m_s)")
        if codesign is None and spec.mdot_rate_max > 0:
            _check_climb_time(params, spec, m0, cap, what0)
    if spec.mdot_rate_max <= 0 and abs(mf - m0) > 0:
        raise InputError(f"end state unreachable: mdot_rate_max_kg_s2 = 0 but the flow must "
                         f"change from {m0:.2f} to {mf:.2f} kg/s")
    if spec.mdot_rate_max > 0:
        t_ramp = abs(mf - m0) / spec.mdot_rate_max
        if t_ramp > spec.T_max:
            raise InputError(f"end state unreachable: changing the flow from {m0:.2f} to "
                             f"{mf:.2f} kg/s at mdot_rate_max_kg_s2 = {spec.mdot_rate_max:g} "
                             f"takes {t_ramp:.2f} s > T_max_s = {spec.T_max:g}")
    if spec.model != "jetpack_1d":
        a_idx = mdot_i + 1
        af = float(b.guessf[a_idx])
        if abs(af) > spec.alpha_max:
            raise InputError(f"end state unreachable: the cruise needs α = {math.degrees(af):.2f}"
                             f"° > alpha_max_deg = {math.degrees(spec.alpha_max):g}")
        if spec.end == "cruise" and spec.v_f > spec.v_max:
            raise InputError(f"[ocp] v_f_m_s = {spec.v_f:g} > v_max_m_s = {spec.v_max:g}")


def _check_actuator_limits(params: Parameters, spec: OCPSpec) -> None:
    """The OCP's actuator limits may narrow the hardware's, never widen them: a flow above the
    pump's hydraulics.mdot_max or a thrust angle beyond the nozzle's jetpack.alpha_max would be
    an optimum the pack cannot fly (the simulator saturates at them)."""
    pump = params.hydraulics.mdot_max
    if spec.mdot_max > pump:
        raise InputError(f"[ocp] mdot_max_kg_s = {spec.mdot_max:g} is above the pump's limit "
                         f"hydraulics.mdot_max = {pump:g} kg/s: the optimum could use a flow the "
                         f"pump cannot deliver; expected mdot_max_kg_s <= {pump:g} (or a "
                         f"bigger pump: --set hydraulics.mdot_max={spec.mdot_max:g})")
    nozzle = params.jetpack.alpha_max
    if spec.model != "jetpack_1d" and spec.alpha_max > nozzle * (1 + 1e-12):
        a, n = math.degrees(spec.alpha_max), math.degrees(nozzle)
        raise InputError(f"[ocp] alpha_max_deg = {a:g} is above the nozzle's limit "
                         f"jetpack.alpha_max = {n:g} deg: the optimum could tilt the thrust "
                         f"further than the nozzle turns; expected alpha_max_deg <= {n:g} (or "
                         f"--set jetpack.alpha_max_deg={a:g})")


def _check_hose_length(params: Parameters, spec: OCPSpec) -> None:
    """Altitudes above the hose length hydraulics.L cannot be reached (jetocp run and jetocp size
    refuse them too)."""
    L = params.hydraulics.L
    for key, z in (("z_f_m", spec.z_f), ("z0_m", spec.z0 if spec.start == "hover" else 0.0)):
        if z > L:
            # the simulator and the sizing refuse such an altitude too (one physical limit)
            raise InputError(f"end state unreachable: [ocp] {key} = {z:g} m is above the hose "
                             f"length hydraulics.L = {L:g} m — the hose cannot reach the pack "
                             f"(--set hydraulics.L=<m> models a longer hose)")
    if spec.z_min > L:
        raise InputError(f"[ocp] z_min_m = {spec.z_min:g} is above the hose length "
                         f"hydraulics.L = {L:g} m")


def _check_climb_time(params: Parameters, spec: OCPSpec, m0: float, cap: float,
                      what0: str) -> None:
    """T_max too short for the climb: even at full throttle (ṁ ramped from the start flow at
    mdot_rate_max up to the flow cap, no need to stop) the pack is below z_f at 1.1·T_max.
    The 10 % margin keeps this a safe rejection (drag, the hose-water weight and the need to
    arrive at rest only make a real climb slower); closer cases are left to IPOPT (exit 3)."""
    z_start = spec.z0 if spec.start == "hover" else 0.0
    horizon = 1.1 * spec.T_max
    F = _full_throttle(params)
    Y = np.array(F([z_start, 0.0, 0.0], [m0, spec.mdot_rate_max, cap, horizon / _FF_STEPS],
                   params.vector()))
    z = Y[0]
    if not np.all(np.isfinite(z)):
        return                                   # no verdict: leave it to the solver
    if z[-1] < spec.z_f:
        raise InputError(
            f"end state unreachable: T_max_s = {spec.T_max:g} is too short to climb to "
            f"z_f = {spec.z_f:g} m — even at full throttle from the {what0} (ṁ ramped at "
            f"mdot_rate_max_kg_s2 = {spec.mdot_rate_max:g} up to {cap:.2f} kg/s, without "
            f"stopping) the pack reaches only z = {max(z[-1], z_start):.2f} m after "
            f"{horizon:.3g} s")


# ---------------------------------------------------------------------------------------------
@dataclass
class OCPResult:
    """An optimal trajectory with its solver statistics and verification.

    ``states`` and ``signals`` are sampled at the N+1 grid nodes ``t``; ``controls`` are the
    piecewise-constant input rates on the N intervals (value k holds on [t_k, t_k+1)).
    A result with ``success`` False is kept for diagnosis only (the CLI exits 3)."""

    status: str
    success: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    t: np.ndarray
    states: dict[str, np.ndarray]
    controls: dict[str, np.ndarray]
    signals: dict[str, np.ndarray]
    final_time_s: float
    energy_J: float
    objective: float
    design: dict[str, float] = field(default_factory=dict)
    transcription: Transcription | None = None
    spec: OCPSpec | None = None
    params: Parameters | None = None
    verification: dict[str, Any] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)
    w: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None

    @property
    def peak_mass_flow_kg_s(self) -> float:
        return float(np.max(self.states["mdot"]))

    @property
    def peak_power_W(self) -> float:
        return float(np.max(self.signals["pump_power_W"]))

    @property
    def resim_final_error(self) -> float | None:
        return self.verification.get("resim_final_error")

    def summary(self) -> dict[str, Any]:
        """The result.json content (SI units, keys with unit suffixes)."""
        d: dict[str, Any] = dict(
            status=self.status, success=self.success, energy_J=self.energy_J,
            final_time_s=self.final_time_s, peak_mass_flow_kg_s=self.peak_mass_flow_kg_s,
            peak_power_W=self.peak_power_W, objective=self.objective,
            iterations=self.iterations, solve_time_s=self.solve_time_s,
            build_time_s=self.build_time_s, resim_final_error=self.resim_final_error)
        if self.design:
            d["design"] = dict(self.design)
        if self.transcription is not None:
            d["transcription"] = dataclasses.asdict(self.transcription)
        if self.spec is not None:
            d["ocp"] = {k: (v if not isinstance(v, float) or math.isfinite(v) else None)
                        for k, v in dataclasses.asdict(self.spec).items()}
        if self.params is not None:
            d["preset"] = self.params.name
        d["verification"] = {k: v for k, v in self.verification.items()
                             if not isinstance(v, (np.ndarray, dict)) or k == "mesh"}
        d.update({k: v for k, v in self.extras.items() if not k.startswith("_")})
        return d

    def write(self, out_dir: str, figures: bool = True, protect: Sequence[Any] = ()) -> None:
        """result.json, trajectory.csv and figures (trajectory.png, comparison.png with a
        closed-loop run) into ``out_dir``, atomically."""
        from pathlib import Path
        from .output import atomic_dir, write_csv, write_json
        with atomic_dir(out_dir, protect) as tmp:
            write_json(tmp / "result.json", self.summary())
            write_csv(tmp / "trajectory.csv", self.columns())
            if figures:
                self.plot(str(Path(tmp) / "trajectory.png"))
                sim = self.extras.get("_sim")
                if sim is not None:
                    self.plot(str(Path(tmp) / "comparison.png"),
                              others=[(f"PID ({sim.name})", sim)])

    def columns(self) -> dict[str, np.ndarray]:
        """Columns of trajectory.csv (node values; controls repeated at the last node)."""
        cols: dict[str, np.ndarray] = {"t_s": self.t}
        for k, v in self.states.items():
            cols[f"{k}_{_unit_suffix(_units(k))}"] = v
        for k, v in self.controls.items():
            cols[f"{k}_{_unit_suffix(_units(k))}"] = np.append(v, v[-1])
        for k, v in self.signals.items():
            cols[k] = v
        return cols

    def to_csv(self, path: str) -> None:
        """trajectory.csv: node values of every state, control and signal (unit in the name)."""
        from .output import write_csv
        write_csv(path, self.columns())

    def plot(self, path: str | None = None, others: Sequence[tuple[str, Any]] = ()) -> Any:
        """Altitude, flow and pump power vs time (plus optional (label, SimResult-like) overlays
        with ``.t`` and ``.signals['z_m','mdot_kg_s','pump_power_W']``)."""
        # No matplotlib.use() here: a notebook keeps its inline backend, and a headless run
        # falls back to Agg by itself.
        import matplotlib.pyplot as plt
        extra = []          # 2D/3D: horizontal speed and the vectoring angles (degrees)
        if "v_x" in self.states:
            vh = np.hypot(self.states["v_x"], self.states.get("v_y", 0 * self.states["v_x"]))
            extra.append(("horizontal speed [m/s]", vh))
            extra.append(("thrust angle α [deg]", np.degrees(self.states["alpha"])))
        if "psi" in self.states:
            extra.append(("yaw ψ [deg]", np.degrees(self.states["psi"])))
        fig, ax = plt.subplots(3 + len(extra), 1, figsize=(7, 8 + 2 * len(extra)), sharex=True)
        for a, (lab, y) in zip(ax[3:], extra):
            a.plot(self.t, y, label="optimal")
            a.set_ylabel(lab)
        ax[0].plot(self.t, self.states["z"], label="optimal")
        ax[1].plot(self.t, self.states["mdot"], label="optimal")
        ax[2].plot(self.t, self.signals["pump_power_W"] / 1e3, label="optimal")
        t_show = self.final_time_s
        for label, sim in others:
            ts = settling_time(np.asarray(sim.t), np.asarray(sim.signals["z_m"]),
                               float(self.states["z"][-1]))
            t_show = max(t_show, 1.5 * ts if math.isfinite(ts) else float(sim.t[-1]))
            k = np.asarray(sim.t) <= t_show
            ax[0].plot(sim.t[k], sim.signals["z_m"][k], "--", label=label)
            ax[1].plot(sim.t[k], sim.signals["mdot_kg_s"][k], "--", label=label)
            ax[2].plot(sim.t[k], np.asarray(sim.signals["pump_power_W"])[k] / 1e3, "--",
                       label=label)
        if others and t_show > self.final_time_s:
            # the optimal take-off continued as a hover, for the same time axis
            th = [self.final_time_s, t_show]
            ax[0].plot(th, [self.states["z"][-1]] * 2, ":", color="C0", label="then hover")
            ax[1].plot(th, [self.states["mdot"][-1]] * 2, ":", color="C0")
            ax[2].plot(th, [self.signals["pump_power_W"][-1] / 1e3] * 2, ":", color="C0")
        ax[0].set_ylabel("altitude z [m]")
        ax[1].set_ylabel("pump flow ṁ [kg/s]")
        ax[2].set_ylabel("pump power [kW]")
        ax[-1].set_xlabel("time [s]")
        for a in ax:
            a.grid(True, alpha=0.3)
            a.legend(loc="best")
        fig.suptitle(f"{self.spec.model if self.spec else ''}: E = {self.energy_J / 1e3:.1f} kJ, "
                     f"T = {self.final_time_s:.2f} s")
        fig.tight_layout()
        if path:
            fig.savefig(path, dpi=110)
            plt.close(fig)
        return fig


def _unit_suffix(u: str) -> str:
    return {"m": "m", "m/s": "m_s", "kg/s": "kg_s", "rad": "rad", "kg/s/s": "kg_s2",
            "rad/s": "rad_s", "m/s/s": "m_s2"}.get(u, u.replace("/", "_"))


# ---------------------------------------------------------------------------------------------
class _IterationProgress(ca.Callback):
    """IPOPT's iteration callback: advances ``bar`` (a :class:`jetocp.output.Progress`, set for
    the duration of one solve, or None) once per iteration, so a long solve shows it is
    working. It observes only — except for Ctrl-C / SIGTERM: a signal that arrives while IPOPT
    has control is raised in here (the only Python IPOPT runs), where CasADi would swallow it
    and report 'User_Requested_Stop'; so the callback keeps it, asks IPOPT to stop, and
    :meth:`reraise` raises it once the solve has returned (instead of a retry)."""

    def __init__(self, nlp: Mapping[str, Any]):
        ca.Callback.__init__(self)
        self._n = {"x": nlp["x"].shape[0], "lam_x": nlp["x"].shape[0], "g": nlp["g"].shape[0],
                   "lam_g": nlp["g"].shape[0], "lam_p": nlp["p"].shape[0], "f": 1}
        self.bar: Any = None
        self.interrupted: KeyboardInterrupt | None = None
        self.construct("ipopt_iterations", {})

    def reraise(self, stats: Mapping[str, Any]) -> None:
        """After a solve: raise the signal that stopped it (IPOPT stops early only on a request
        of this callback, so 'User_Requested_Stop' means a signal, kept here or swallowed by
        CasADi before it reached the callback's code)."""
        from . import interrupts
        exc, self.interrupted = self.interrupted, None
        interrupts.check()                 # a recorded signal (SIGINT or SIGTERM), wherever
        if exc is not None:                # CasADi caught it
            raise exc
        if stats.get("return_status") == "User_Requested_Stop":
            raise KeyboardInterrupt()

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
        from . import interrupts
        try:
            if self.bar is not None:
                self.bar.update(1)
        except KeyboardInterrupt as exc:      # includes interrupts.Terminated (SIGTERM)
            self.interrupted = exc
        stop = self.interrupted is not None or interrupts.pending() is not None
        return [1 if stop else 0]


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
    from .resources import check_memory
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
            self._iterations.reraise(st)     # stopped by Ctrl-C / SIGTERM: no retry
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
                self._iterations.reraise(st)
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
        from .output import Progress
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


def _target(res: OCPResult, params: Parameters, spec: OCPSpec, p_used: np.ndarray
            ) -> np.ndarray:
    """The end state the problem asked for: the fixed components of the end condition, and the
    equilibrium flow/angle of that end state (from :mod:`jetocp.steady`, independent of the NLP)."""
    design = {"jetpack.D1": float(p_used[_pidx("jetpack.D1")]),
              "jetpack.D2": float(p_used[_pidx("jetpack.D2")]),
              "jetpack.n_nozzles": int(round(p_used[_pidx("jetpack.n_nozzles")]))}
    if any(params.get(k) != v for k, v in design.items()):      # co-design: the chosen size
        params = params.override(design)
    b = _boundary(params, spec)
    tgt = b.guessf.copy()
    names = list(res.states)
    for k, n in enumerate(names):
        if np.isnan(tgt[k]):   # free component (x, y): the target is where it ended
            tgt[k] = res.states[n][-1]
    return tgt


def resimulate(res: OCPResult, rtol: float = 1e-11, atol: float = 1e-11,
               integrator: str = "auto") -> dict[str, Any]:
    """Re-simulate the optimal control with an independent integrator and compare the final
    state with the target. ``resim_final_error`` = max over the states of |x_sim(T) − x_target|
    (SI units).

    The integrator is scipy's DOP853 (``integrator='scipy'``; an explicit Runge-Kutta method
    sharing nothing with the transcription) or, where scipy is not installed, CasADi's CVODES
    (adaptive BDF, ``'cvodes'``); it runs on the full model *with* the water-surface logic, the
    control held piecewise constant, interval by interval."""
    spec, params = res.spec, res.params
    p_used = np.asarray(res.verification.get("p_used", params.vector()))
    mdl = _augmented(params, spec.model, surface=True)
    nx = len(mdl.state_names)
    xa, ua = ca.SX.sym("x", nx), ca.SX.sym("u", len(mdl.control_names))
    rhs = ca.vertcat(mdl.f(xa, ua, p_used), mdl.power(xa, p_used))
    if integrator == "auto":
        try:
            import scipy.integrate  # noqa: F401
            integrator = "scipy"
        except ImportError:
            integrator = "cvodes"
    x = np.array([res.states[n][0] for n in mdl.state_names] + [0.0])
    U = np.array([res.controls[n] for n in mdl.control_names])
    t = res.t
    traj = [x[:nx].copy()]
    nfev = 0
    if integrator == "scipy":
        from scipy.integrate import solve_ivp
        fx = ca.Function("fx", [xa, ua], [rhs])
        for k in range(len(t) - 1):
            uk = U[:, k]
            sol = solve_ivp(lambda _t, y: np.array(fx(y[:nx], uk)).ravel(), (t[k], t[k + 1]),
                            x, method="DOP853", rtol=rtol, atol=atol)
            if not sol.success:
                return {"resim_final_error": math.inf, "resim_message": sol.message}
            nfev += sol.nfev
            x = sol.y[:, -1]
            traj.append(x[:nx].copy())
        how = f"scipy DOP853 rtol={rtol:g} atol={atol:g}, {nfev} RHS calls"
    else:
        y, h = ca.SX.sym("y", nx + 1), ca.SX.sym("h")
        dae = {"x": y, "p": ca.vertcat(ua, h),
               "ode": h * ca.substitute(rhs, xa, y[:nx])}
        I = ca.integrator("resim", "cvodes", dae, 0.0, 1.0,
                          {"abstol": atol, "reltol": rtol, "max_num_steps": 100000})
        for k in range(len(t) - 1):
            try:
                x = np.array(I(x0=x, p=np.append(U[:, k], t[k + 1] - t[k]))["xf"]).ravel()
            except RuntimeError as exc:
                interrupts.check()
                return {"resim_final_error": math.inf, "resim_message": str(exc)}
            traj.append(x[:nx].copy())
        how = f"CasADi CVODES (BDF) rtol={rtol:g} atol={atol:g} (scipy not installed)"
    tgt = res.verification["target_final_state"]
    err = np.abs(x[:nx] - tgt)
    traj = np.array(traj).T
    dev = float(np.max(np.abs(traj - np.array([res.states[n] for n in mdl.state_names]))))
    return {"resim_final_error": float(np.max(err)),
            "resim_final_error_by_state": {n: float(e) for n, e in zip(mdl.state_names, err)},
            "resim_max_node_deviation": dev,
            "resim_energy_J": float(x[nx]),
            "resim_energy_rel_diff": float(abs(x[nx] - res.energy_J) / max(res.energy_J, 1e-12)),
            "resim_integrator": how}


# ---------------------------------------------------------------------------------------------
def optimise_trajectory(params: Parameters, spec: OCPSpec | None = None,
                        transcription: Transcription | None = None,
                        codesign: CodesignSpec | None = None, guess_sim: Any = None,
                        mesh_check: bool = True, progress: bool = False) -> OCPResult:
    """Build, solve, verify (re-simulation and a second mesh of N/2 intervals); raise
    :class:`SolverError` if IPOPT did not converge. For co-design with several nozzle counts
    the best count is returned and the others are listed in ``verification['nozzles']``.
    ``progress``: IPOPT's iterations of each solve on a progress line."""
    spec = spec or OCPSpec()
    tr = transcription or Transcription()
    if codesign is not None and len(codesign.nozzles) > 1:
        best, table = None, []
        for n in codesign.nozzles:
            pn = params.override({"jetpack.n_nozzles": n})
            try:
                r = optimise_trajectory(pn, spec, tr, codesign.replace(nozzles=(n,)), guess_sim,
                                        mesh_check, progress)
            except (SolverError, InputError) as exc:
                table.append({"n_nozzles": n, "status": str(exc)})
                continue
            table.append({"n_nozzles": n, "status": r.status, "energy_J": r.energy_J,
                          **r.design})
            if best is None or r.objective < best.objective:
                best = r
        if best is None:
            raise SolverError("co-design: no nozzle count gave a converged solution: "
                              + "; ".join(f"n={t['n_nozzles']}: {t['status']}" for t in table))
        best.verification["nozzles"] = table
        return best
    if codesign is not None:
        params = _codesign_start(params, codesign)
    _announce_build(spec, tr, progress)
    prob = TrajectoryProblem(params, spec, tr, codesign)
    res = prob.solve(guess_sim=guess_sim, progress=progress)
    res.extras["_problem"] = prob          # for re-solves of the same NLP (same-time comparison)
    if not res.success:
        raise SolverError(f"IPOPT did not converge: {res.status} after {res.iterations} "
                          f"iterations (no result reported)", res)
    if mesh_check:
        tr2 = tr.replace(N=max(2, tr.N // 2))
        r2 = TrajectoryProblem(params, spec, tr2, codesign).solve(guess_sim=guess_sim,
                                                                    verify=False,
                                                                    progress=progress)
        res.verification["mesh"] = {
            "N": [tr2.N, tr.N], "energy_J": [r2.energy_J, res.energy_J],
            "final_time_s": [r2.final_time_s, res.final_time_s],
            "status": [r2.status, res.status],
            "energy_rel_diff": abs(r2.energy_J - res.energy_J) / res.energy_J}
    return res


#: Building an NLP estimated to need more memory than this takes seconds or more (1D: N ≈ 200
#: at degree 3, 3D: N ≈ 50): say so before the silent build.
_ANNOUNCE_BUILD_BYTES = 100e6


def _announce_build(spec: OCPSpec, tr: Transcription, progress: bool) -> None:
    if progress and ocp_memory(spec, tr) >= _ANNOUNCE_BUILD_BYTES:
        import sys
        print(f"jetocp optimise: building the NLP ({spec.model}, N = {tr.N} intervals, "
              f"{tr.method}); a large transcription takes a while...", file=sys.stderr,
              flush=True)


def _codesign_start(params: Parameters, cd: CodesignSpec) -> Parameters:
    """A start point inside the diameter box (the problem is built around these values)."""
    D1 = min(max(params.jetpack.D1, cd.D1_min), cd.D1_max)
    D2 = min(max(params.jetpack.D2, cd.D2_min), cd.D2_max, 0.95 * D1)
    return params.override({"jetpack.D1": D1, "jetpack.D2": D2})


def sizing_at_hover(params: Parameters, z: float) -> dict[str, float]:
    """The Chapter-5 sizing quantities at hover altitude z [m]
    (:func:`jetocp.sizing.point_function`)."""
    q = np.array(sizing.point_function(params.model)(params.jetpack.D1, params.jetpack.D2, z,
                                                      params.vector())).ravel()
    return {n: float(q[_SIZING_Q.index(n)]) for n, _ in _SIZING_ROWS}


def sizing_ok(params: Parameters, z: float, cd: CodesignSpec) -> tuple[bool, list[str]]:
    """Whether a size meets the conditions of :class:`CodesignSpec` at hover, and which fail."""
    s = sizing_at_hover(params, z)
    fails = []
    if s["jet_velocity_m_s"] > cd.jet_velocity_max:
        fails.append("jet velocity")
    if s["hose_velocity_m_s"] > cd.hose_velocity_max:
        fails.append("hose velocity")
    if s["weight_ratio"] < cd.weight_ratio_min:
        fails.append("weight ratio")
    if s["pump_pressure_abs_Pa"] > cd.pressure_abs_max:
        fails.append("pump pressure")
    if s["reynolds"] < cd.reynolds_min:
        fails.append("Reynolds number")
    return not fails, fails


def codesign_grid(params: Parameters, spec: OCPSpec, tr: Transcription, cd: CodesignSpec,
                  progress: bool = False) -> dict[str, Any]:
    """Solve the trajectory on a grid of sizes (D1 × D2, each nozzle count) that meet the sizing
    conditions at the final hover; one built problem per nozzle count, re-solved per size with
    D1, D2 fixed by their bounds. Returns the table and the best point. ``progress``: the
    sizes done on a progress line."""
    from .output import Progress
    with Progress(len(cd.nozzles) * cd.grid_D1 * cd.grid_D2, "co-design grid") \
            if progress else contextlib.nullcontext() as bar:
        return _codesign_grid(params, spec, tr, cd, bar)


def _codesign_grid(params: Parameters, spec: OCPSpec, tr: Transcription, cd: CodesignSpec,
                   bar: Any) -> dict[str, Any]:
    rows: list[dict[str, Any]] = []
    best = None
    for n in cd.nozzles:
        pn = _codesign_start(params.override({"jetpack.n_nozzles": n}), cd)
        prob = None
        prev = None
        for D1 in np.linspace(cd.D1_min, cd.D1_max, cd.grid_D1):
            for D2 in np.linspace(cd.D2_min, cd.D2_max, cd.grid_D2):
                if bar is not None:
                    bar.update(1)
                row: dict[str, Any] = dict(n_nozzles=n, D1_m=float(D1), D2_m=float(D2))
                if D2 >= D1:
                    row["status"] = "D2 >= D1"
                    rows.append(row)
                    continue
                pg = pn.override({"jetpack.D1": float(D1), "jetpack.D2": float(D2)})
                ok, fails = sizing_ok(pg, spec.z_f, cd)
                if not ok:
                    row["status"] = "sizing: " + ", ".join(fails)
                    rows.append(row)
                    continue
                cdg = cd.replace(D1_min=float(D1), D1_max=float(D1), D2_min=float(D2),
                                 D2_max=float(D2))
                try:
                    if prob is None:
                        prob = TrajectoryProblem(pn, spec, tr, cdg)
                    r = prob.solve(params=pg, codesign=cdg, verify=False)
                except InputError as exc:
                    row["status"] = f"rejected: {exc}"
                    rows.append(row)
                    continue
                prev = r
                row.update(status=r.status, energy_J=r.energy_J, final_time_s=r.final_time_s,
                           objective=r.objective)
                rows.append(row)
                if r.success and (best is None or r.objective < best["objective"]):
                    best = row
        del prev
    return {"rows": rows, "best": best}


# ---------------------------------------------------------------------------------------------
def settling_time(t: np.ndarray, z: np.ndarray, z_f: float, band: float = 0.02) -> float:
    """First time [s] after which |z - z_f| <= band·z_f for good (inf if never)."""
    t, z = np.asarray(t, float), np.asarray(z, float)
    outside = np.flatnonzero(np.abs(z - z_f) > band * max(abs(z_f), 1e-9))
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == t.size - 1:
        return math.inf
    return float(t[outside[-1] + 1])


def compare_with_simulation(res: OCPResult, sim: Any, band: float = 0.02,
                            resim_tol: float = 1e-3, progress: bool = False) -> dict[str, Any]:
    """The optimal take-off beside a closed-loop run (``sim.t``, ``sim.signals`` with ``z_m``,
    ``mdot_kg_s``, ``pump_power_W``) that flies to the same hover.

    The closed-loop run is taken up to its settling time t_s (|z − z_f| ≤ band·z_f for good);
    its energy is ∫ pump power dt over [0, t_s]. Two optimal numbers are given: the free-time
    optimum, and the optimum with T fixed to t_s (same duration; a re-solve of the same NLP),
    whose re-simulated final state is judged against ``resim_tol`` like the optimum's."""
    from .checks import judge
    spec = res.spec
    t = np.asarray(sim.t, float)
    z = np.asarray(sim.signals["z_m"], float)
    P = np.asarray(sim.signals["pump_power_W"], float)
    md = np.asarray(sim.signals["mdot_kg_s"], float)
    ts = settling_time(t, z, spec.z_f, band)
    settled = math.isfinite(ts)
    t_end = ts if settled else float(t[-1])
    k = t <= t_end + 1e-12
    E_pid = float(np.sum(0.5 * (P[k][1:] + P[k][:-1]) * np.diff(t[k])))    # trapezoid
    pid = {"scenario": getattr(sim, "name", "simulation"), "energy_J": E_pid, "time_s": t_end,
           "settled": settled, "settling_band": band,
           "peak_power_W": float(P[k].max()), "peak_mass_flow_kg_s": float(md[k].max()),
           "final_z_m": float(z[k][-1]), "initial_mass_flow_kg_s": float(md[0])}
    opt = {"energy_J": res.energy_J, "time_s": res.final_time_s,
           "peak_power_W": res.peak_power_W, "peak_mass_flow_kg_s": res.peak_mass_flow_kg_s}
    # z_f = 0 (hover on the surface): the closed loop may use no energy at all
    out: dict[str, Any] = {"pid": pid, "optimal": opt,
                           "saving_pct": 100 * (E_pid - res.energy_J) / E_pid if E_pid > 0
                           else None}
    if settled and spec.T_min <= t_end:
        fixed = spec.replace(T_min=t_end, T_max=t_end, T_guess=t_end)
        prob = res.extras.get("_problem")
        try:
            if prob is not None and prob.codesign is None:
                r2 = prob.solve(params=res.params, spec=fixed, verify=True,    # no second build
                                progress=progress)
            else:
                r2 = TrajectoryProblem(res.params, fixed, res.transcription).solve(
                    verify=True, progress=progress)
        except InputError as exc:
            out["optimal_same_time"] = {"status": f"rejected: {exc}"}
        else:
            out["optimal_same_time"] = {
                "status": r2.status, "energy_J": r2.energy_J, "time_s": r2.final_time_s,
                "peak_power_W": r2.peak_power_W, "peak_mass_flow_kg_s": r2.peak_mass_flow_kg_s,
                "resim_final_error": r2.resim_final_error}
            if r2.success:
                chk = judge(r2.resim_final_error, resim_tol)
                out["optimal_same_time"].update(resim_tolerance=resim_tol,
                                                resim_within_tolerance=chk["within_tolerance"])
            if r2.success and E_pid > 0:
                out["saving_same_time_pct"] = 100 * (E_pid - r2.energy_J) / E_pid
    return out


def comparison_run(path: Any, params: Parameters, spec: OCPSpec) -> Any:
    """The closed-loop run of ``[compare] simulation`` flown with the same start and end as the
    optimisation: the OCP's parameters (preset, conventions, every numeric parameter and
    ``--set``) replace the simulation scenario's, and an altitude controller's reference
    (``jetpack.inputs.mdot.reference``) is set to ``z_f`` — otherwise ``--set ocp.z_f_m=5`` or
    ``--set preset=default`` would compare against a PID flying to another altitude or plant."""
    from .scenario import load_toml
    from .simulate import load_sim_scenario, simulate
    doc = load_toml(path)
    ctl = doc.get("jetpack", {}).get("inputs", {}).get("mdot", {})
    ov = []
    if (spec.end == "hover" and isinstance(ctl, dict) and ctl.get("measure") == "z"
            and isinstance(ctl.get("reference"), (int, float))
            and not isinstance(ctl.get("reference"), bool)):
        ov.append(f"jetpack.inputs.mdot.reference={float(spec.z_f)!r}")
    ssc = load_sim_scenario(path, ov)
    ssc.params = params
    return simulate(ssc)


# --- scenarios ----------------------------------------------------------------------------------
VERIFY_KEYS = ["resim_tol", "mesh_check", "mesh_tol"]
#: [verification] mesh_tol: the largest relative energy change between N/2 and N intervals
#: that counts as a converged mesh (the bundled scenarios: 1.7e-4 to 4e-4).
MESH_TOL = 1e-2
COMPARE_KEYS = ["simulation", "settling_band"]
OCP_TABLES: dict[str, list[str]] = {
    "ocp": OCPSpec.keys(), "transcription": Transcription.keys(),
    "codesign": CodesignSpec.keys(), "verification": VERIFY_KEYS, "compare": COMPARE_KEYS}


def split_overrides(overrides: Sequence[str] | None) -> tuple[list[str], list[tuple[str, Any]]]:
    """``--set`` items: ``ocp.z_f_m=15``, ``transcription.N=50`` ... edit the scenario tables,
    ``preset=default`` the preset; everything else is a parameter (``jetpack.m_dry=90``)."""
    from .scenario import split_overrides as split
    params, edits = split(overrides, OCP_TABLES)
    for k, _ in edits:
        if k != "preset" and k.count(".") != 1:
            raise InputError(f"--set {k}: expected {k.split('.')[0]}.<key>")
    return params, edits


def load_ocp_scenario(source: Any, overrides: Sequence[str] | None = None) -> dict[str, Any]:
    """An ``kind = "optimise"`` scenario (path or dict) with ``--set`` overrides applied ->
    dict(scenario, spec, transcription, codesign, resim_tol, mesh_check, compare)."""
    from pathlib import Path
    from .scenario import get_number, load_scenario, load_toml, resolve_reference, set_path
    if isinstance(source, Mapping):
        import copy
        doc, path = copy.deepcopy(dict(source)), None
    else:
        doc, path = load_toml(source), Path(source)
    where = str(path) if path else "scenario"
    pov, edits = split_overrides(overrides)
    for k, v in edits:
        set_path(doc, k, v)
    sc = load_scenario(doc, pov, expect="optimise", tables=OCP_TABLES, origin=path)
    sc.path = path
    spec = OCPSpec.from_table(sc.tables.get("ocp", {}), where)
    tr = Transcription.from_table(sc.tables.get("transcription", {}), where)
    cd = CodesignSpec.from_table(sc.tables["codesign"], where) if "codesign" in sc.tables \
        else None
    ver = dict(sc.tables.get("verification", {}))
    resim_tol = get_number(ver, "resim_tol", f"{where} [verification]", 1e-3, lo=0,
                           lo_open=True)
    mesh_tol = get_number(ver, "mesh_tol", f"{where} [verification]", MESH_TOL, lo=0,
                          lo_open=True)
    mesh_check = ver.get("mesh_check", True)
    if not isinstance(mesh_check, bool):
        raise InputError(f"{where} [verification] mesh_check = {mesh_check!r}: expected true or "
                         f"false")
    cmp_ = dict(sc.tables.get("compare", {}))
    if "simulation" in cmp_:
        if not isinstance(cmp_["simulation"], str):
            raise InputError(f"{where} [compare] simulation: expected a scenario file name")
        cmp_["path"] = resolve_reference(cmp_["simulation"], path,
                                         f"{where} [compare] simulation")
        # the file itself must be a valid simulation (exit 2); whether it can be flown with this
        # problem's parameters is decided later, and costs only the comparison
        from .simulate import load_sim_scenario
        load_sim_scenario(cmp_["path"])
    cmp_["settling_band"] = get_number(cmp_, "settling_band", f"{where} [compare]", 0.02,
                                       lo=0, hi=1, lo_open=True)
    if spec.guess == "simulation" and "path" not in cmp_:
        raise InputError(f"{where} [ocp] guess = 'simulation' needs [compare] simulation = "
                         f"'<scenario>.toml'")
    return dict(scenario=sc, spec=spec, transcription=tr, codesign=cd, resim_tol=resim_tol,
                mesh_check=mesh_check, mesh_tol=mesh_tol, compare=cmp_, param_overrides=pov)


def optimise(scenario: Any, overrides: Sequence[str] | None = None,
             progress: bool = False) -> OCPResult:
    """Run an optimise scenario end to end, as ``jetocp optimise`` does: solve, re-simulate,
    mesh check, co-design grid and closed-loop comparison (in ``result.extras``), each
    comparison judged against its tolerance (misses in ``result.extras['warnings']``).

    Raises :class:`SolverError` (result attached) if IPOPT fails or the re-simulated final
    state misses the target by more than ``[verification] resim_tol``; :class:`InputError`
    for an impossible problem — decided before the closed-loop run, so the message names the
    problem's own keys, not the comparison scenario's. ``progress``: IPOPT's iterations and
    the co-design grid on progress lines (stderr)."""
    cfg = load_ocp_scenario(scenario, overrides)
    sc, spec, tr, cd = cfg["scenario"], cfg["spec"], cfg["transcription"], cfg["codesign"]
    check_feasible(sc.params, spec, tr, cd)
    check_ocp_memory(spec, tr, cd, cfg["mesh_check"])
    sim, skipped = _comparison_sim(cfg, sc.params, spec)
    res = optimise_trajectory(sc.params, spec, tr, cd,
                              guess_sim=sim if spec.guess == "simulation" else None,
                              mesh_check=cfg["mesh_check"], progress=progress)
    err = res.resim_final_error
    if err is None or not math.isfinite(err) or err > cfg["resim_tol"]:
        why = res.verification.get("resim_message")
        if why:
            raise SolverError(f"verification failed: the re-simulation of the optimal control "
                              f"stopped ({why}) (IPOPT: {res.status}); no result reported", res)
        raise SolverError(f"verification failed: the re-simulated final state misses the target "
                          f"by {err:.3g} > resim_tol = {cfg['resim_tol']:g} (IPOPT: "
                          f"{res.status}); refine the mesh (transcription.N)", res)
    res.extras.update(scenario=sc.name, description=sc.description)
    if cd is not None and cd.grid_D1 > 0 and cd.grid_D2 > 0:
        res.extras["codesign_grid"] = _judged_codesign_grid(
            res, codesign_grid(sc.params, spec, tr, cd, progress))
    if skipped:
        res.extras["comparison_skipped"] = skipped
    elif sim is not None:
        res.extras["comparison"] = compare_with_simulation(
            res, sim, band=cfg["compare"]["settling_band"], resim_tol=cfg["resim_tol"],
            progress=progress)
        res.extras["_sim"] = sim
    res.extras["warnings"] = judge_verification(res, cfg["resim_tol"], cfg["mesh_tol"])
    return res


def _comparable(spec: OCPSpec) -> bool:
    """The closed loop takes off from rest on the surface to a hover (1D): the only problem it
    can be compared with."""
    return spec.model == "jetpack_1d" and spec.start == "surface_rest" and spec.end == "hover"


def _comparison_sim(cfg: Mapping[str, Any], params: Parameters, spec: OCPSpec
                    ) -> tuple[Any, str | None]:
    """The closed-loop run of ``[compare]`` (None when there is none, or it cannot be flown:
    then the reason). Only run when it is compared or is the initial guess. A run that fails
    (bad input to it, or its integrator) costs the comparison only, not the optimisation —
    except as the initial guess (``guess = 'simulation'``), which then cannot be made."""
    path = cfg["compare"].get("path")
    if path is None:
        return None, None
    if not _comparable(spec) and spec.guess != "simulation":
        return None, _not_comparable(spec)
    try:
        sim = comparison_run(path, params, spec)
    except (InputError, SolverError) as exc:
        why = (f"the closed-loop run [compare] simulation = '{cfg['compare']['simulation']}', "
               f"flown to z_f_m = {spec.z_f:g} with this problem's parameters, cannot be made: "
               f"{exc}")
        if spec.guess == "simulation":
            raise type(exc)(f"[ocp] guess = 'simulation': {why}; use guess = 'smooth'") from None
        return None, why
    return sim, None if _comparable(spec) else _not_comparable(spec)


def _not_comparable(spec: OCPSpec) -> str:
    return (f"[compare] needs model = 'jetpack_1d', start = 'surface_rest', end = 'hover' (same "
            f"start and end as the closed-loop take-off); this problem has {spec.model}, "
            f"{spec.start} -> {spec.end}")


def judge_verification(res: OCPResult, resim_tol: float, mesh_tol: float) -> list[str]:
    """Judge every comparison of a verified result against its tolerance, in place (a boolean
    and the tolerance beside each number), and return the warnings: the checks that missed
    and the comparisons that could not be made."""
    from .checks import judge, miss
    v = res.verification
    out: list[str] = []
    chk = judge(res.resim_final_error, resim_tol)
    v.update(resim_tolerance=resim_tol, resim_within_tolerance=chk["within_tolerance"])
    m = v.get("mesh")
    if m:
        chk = judge(m["energy_rel_diff"], mesh_tol)
        solved = all(st in _SOLVED for st in m["status"])
        m.update(tolerance=mesh_tol, within_tolerance=chk["within_tolerance"] and solved)
        if not solved:
            out.append(f"mesh check: the N = {m['N'][0]} solve ended in {m['status'][0]}: the "
                       f"energy is not verified on a second mesh")
        elif not m["within_tolerance"]:
            out.append(miss(f"mesh check: the energy changes between N = {m['N'][0]} and "
                            f"N = {m['N'][1]} by", chk, "refine the mesh (transcription.N)"))
    c = res.extras.get("comparison")
    if c:
        if not c["pid"]["settled"]:
            out.append(f"vs PID: the closed-loop run does not settle within "
                       f"{100 * c['pid']['settling_band']:g} % of z_f: its energy is that of "
                       f"the whole run")
        st = c.get("optimal_same_time")
        if st and st.get("resim_within_tolerance") is False:
            out.append(miss("same-duration comparison: its re-simulated final-state error",
                            judge(st["resim_final_error"], resim_tol),
                            "its energy is not verified; refine the mesh (transcription.N)"))
        elif st and st["status"] not in _SOLVED:
            out.append(f"same-duration comparison: {st['status']}: no same-duration saving")
    g = res.extras.get("codesign_grid")
    if g and g.get("within_tolerance") is False:
        out.append(f"co-design vs grid: {g['message']}")
    skipped = res.extras.get("comparison_skipped")
    if skipped and res.spec is not None and _comparable(res.spec):
        out.append(f"no closed-loop comparison: {skipped}")
    return out


#: IPOPT statuses counted as solved (TrajectoryProblem uses IPOPT's own success flag).
_SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _judged_codesign_grid(res: OCPResult, grid: Mapping[str, Any]) -> dict[str, Any]:
    """The co-design grid and, when a size of it solved, the continuous co-design optimum
    against its best point (:func:`jetocp.sizing.grid_comparison`: no grid size may beat the
    co-design by more than its tolerance)."""
    g: dict[str, Any] = {"rows": grid["rows"], "best": grid["best"]}
    best = grid["best"]
    if best is not None:
        n = sum(1 for r in grid["rows"] if r.get("status") in _SOLVED)
        cmp_ = sizing.grid_comparison(res.objective, best["objective"],
                                      f"best of {n} solved sizes of the grid", "co-design",
                                      "transcription.tol too loose?")
        g.update(codesign_objective=res.objective, grid_best_objective=best["objective"],
                 codesign_gain_vs_grid_pct=100 * (best["objective"] - res.objective)
                 / best["objective"],
                 tolerance=cmp_["tolerance"], within_tolerance=cmp_["within_tolerance"],
                 message=cmp_["message"])
    return g
