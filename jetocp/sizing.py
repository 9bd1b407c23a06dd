"""Sizing of the feed hose D1 and the nozzles D2 (Chapter 5, Appendix B), done properly.

* :func:`sweep` evaluates every Appendix-B quantity (and a few more) over a D1 × D2 grid at hover,
  with ONE CasADi Function of ``(D1, D2, z, p)`` built from the model Functions of
  :mod:`jetocp.models` and ``.map``-ed over the grid (compiled to C for large grids), applies the
  Chapter-5 conditions as editable :class:`Constraint` objects, and returns a :class:`SweepResult`
  (``.plot()``, ``.to_csv()``, ``.summary()``).
* :func:`size` solves the continuous sizing NLP (minimum pump power over D1, D2, optionally the
  nozzle count and the hose length, feasible at every checked hover altitude) with IPOPT, reports
  the active constraints with their multipliers and the sensitivity of the optimum to every
  parameter, re-checks the optimum with the sweep's Function and against a fine grid, and, when
  no design meets the conditions, returns the least-violating design, the conflicting limits and
  the limits or box that would admit a design.

Hover mass flow comes from the model's own thrust Function: at rest the thrust is homogeneous of
degree two in ṁ (F_T = ṁ²/(ρ A_T), Eq 3.10 with v = 0), so ṁ = sqrt(m(z) g / F_T(ṁ=1)) solves
F_T = m g exactly (Eq 3.16) whatever the exit-area convention.
"""
from __future__ import annotations

import functools
import math
import os
import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import casadi as ca
import numpy as np

from .codegen import compiled as compile_to_c
from . import interrupts
from .errors import InputError, SolverError
from .models import hydraulic_signals, models
from .params import Conventions, Parameters, numeric_names
from .scenario import check_keys, closest

__all__ = [
    "QUANTITIES", "CHAPTER5", "Constraint", "Grid", "SweepResult", "SizingResult", "NLPOptions",
    "sweep", "size", "evaluate", "point_function", "constraints_from_spec", "grid_from_spec",
    "nlp_from_spec", "THESIS_CHOICE",
]

#: The dissertation's choice (D1, D2) [m], Sec 5.3.
THESIS_CHOICE = (0.10, 0.05)

#: Every quantity the sweep computes: name -> (unit, description, source). Names carry the unit
#: (steady.hover_point's keys); names without a unit suffix are dimensionless.
QUANTITIES: dict[str, tuple[str, str, str]] = {
    "mass_flow_kg_s": ("kg/s", "hover mass flow", "Eq 3.16, App. B m_dot"),
    "jet_velocity_m_s": ("m/s", "jet velocity through all nozzles (hydraulics)", "App. B vf"),
    "thrust_jet_velocity_m_s": ("m/s", "jet velocity used for thrust, mdot/(rho A_T)", "Eq 3.18"),
    "hose_velocity_m_s": ("m/s", "feed-hose velocity", "Eq 3.19, App. B vh"),
    "reynolds": ("-", "hose Reynolds number vh D1/nu", "App. B Re"),
    "darcy_f": ("-", "Darcy friction factor", "App. A"),
    "thrust_N": ("N", "model thrust at hover (= net weight)", "Eq 3.10"),
    "thrust_appB_N": ("N", "Appendix B's 'thrust' m_dot*vf (half the weight under 'thesis')",
                      "App. B Ft, SPEC §3"),
    "total_mass_kg": ("kg", "net mass m(z) = m_dry + kappa rho A1 z", "Eq 3.7"),
    "weight_N": ("N", "net weight m(z) g", "Sec 5.3.3"),
    "hose_water_mass_kg": ("kg", "water lifted in the hose kappa rho A1 z", "Eq 3.7"),
    "weight_ratio": ("-", "net weight / weight of lifted water", "Sec 5.3.3"),
    "thrust_to_dry_weight": ("-", "model thrust / dry weight", "-"),
    "thrust_appB_to_dry_weight": ("-", "Appendix B's T2W = Ft/(m_dry g)", "App. B T2W"),
    "head_loss_m": ("m", "friction head loss f (L/D1) vh^2/2g", "App. B h_loss"),
    "pump_head_m": ("m", "pump head 1.2 vj^2/2g + z + h_loss", "Eq 3.26, App. B h_pump"),
    "pump_pressure_gauge_Pa": ("Pa", "pump pressure rise rho g h_pump (gauge)", "App. B p_pump"),
    "pump_pressure_abs_Pa": ("Pa", "absolute pump pressure (gauge + 1 atm)", "Sec 5.3.4"),
    "flow_rate_m3_s": ("m^3/s", "volume flow Q", "App. B Q"),
    "pump_power_W": ("W", "ideal (hydraulic) pump power p Q = mdot g h_pump", "Eq 3.36, App. B"),
    "motor_power_W": ("W", "pump motor power P/eta", "Sec 6.3.1"),
}
_QNAMES = list(QUANTITIES)
_QINDEX = {q: i for i, q in enumerate(_QNAMES)}

#: Variables the NLP may choose: name -> parameter key.
NLP_VARIABLES = {"D1": "jetpack.D1", "D2": "jetpack.D2", "n_nozzles": "jetpack.n_nozzles",
                 "L": "hydraulics.L"}
_VAR_UNITS = {"D1": "m", "D2": "m", "n_nozzles": "-", "L": "m"}


# --------------------------------------------------------------------------------------------
# constraints
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Constraint:
    """A limit on a computed quantity: ``quantity <= max`` and/or ``quantity >= min``.

    Its margin is normalised so every constraint reads ``g <= 0``: ``q/max - 1`` and
    ``1 - q/min`` (a relative violation, 0.1 = 10 % past the limit).
    """

    name: str
    quantity: str
    max: float | None = None
    min: float | None = None
    ref: str = ""

    def __post_init__(self) -> None:
        where = f"constraint '{self.name}'"
        if self.quantity not in QUANTITIES:
            raise InputError(f"{where}: quantity = {self.quantity!r}: unknown"
                             f"{closest(self.quantity, _QNAMES)} (one of {', '.join(_QNAMES)})")
        if self.max is None and self.min is None:
            raise InputError(f"{where}: give 'max' and/or 'min'")
        for k in ("max", "min"):
            v = getattr(self, k)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"{where}.{k} = {v!r}: expected a finite number")
            if v <= 0:
                raise InputError(f"{where}.{k} = {v!r}: wrong sign, {self.quantity} is positive "
                                 f"by definition: expected a limit > 0 "
                                 f"{QUANTITIES[self.quantity][0]}")
            object.__setattr__(self, k, float(v))
        if self.max is not None and self.min is not None and self.min > self.max:
            raise InputError(f"{where}: min = {self.min:g} > max = {self.max:g}: no value meets it")

    @property
    def unit(self) -> str:
        return QUANTITIES[self.quantity][0]

    def label(self) -> str:
        """Human-readable form, e.g. 'jet_velocity_m_s ≤ 15 m/s' (map labels)."""
        parts = []
        if self.min is not None:
            parts.append(f"≥ {self.min:g}")
        if self.max is not None:
            parts.append(f"≤ {self.max:g}")
        u = "" if self.unit == "-" else f" {self.unit}"
        return f"{self.quantity} {' and '.join(parts)}{u}"

    def margins(self, q: Any) -> list[Any]:
        """Normalised margins ``g <= 0`` (one per side), for numbers, arrays or CasADi symbols."""
        out = []
        if self.max is not None:
            out.append(q / self.max - 1)
        if self.min is not None:
            out.append(1 - q / self.min)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON form: name, quantity, unit, max/min, ref."""
        d: dict[str, Any] = {"name": self.name, "quantity": self.quantity, "unit": self.unit}
        if self.max is not None:
            d["max"] = self.max
        if self.min is not None:
            d["min"] = self.min
        if self.ref:
            d["ref"] = self.ref
        return d


#: The five conditions of Chapter 5 (Sec 5.3.1-5.3.5). 4 bar is absolute (Sec 5.3.4).
CHAPTER5: tuple[Constraint, ...] = (
    Constraint("jet_velocity", "jet_velocity_m_s", max=15.0, ref="Sec 5.3.1"),
    Constraint("hose_velocity", "hose_velocity_m_s", max=7.5, ref="Sec 5.3.2"),
    Constraint("weight_ratio", "weight_ratio", min=1.5, ref="Sec 5.3.3"),
    Constraint("pump_pressure", "pump_pressure_abs_Pa", max=4.0e5, ref="Sec 5.3.4"),
    Constraint("reynolds", "reynolds", min=60000.0, ref="Sec 5.3.5"),
)

_CONSTRAINT_KEYS = ("quantity", "max", "min", "enabled", "ref")

#: A point meets a constraint when its normalised margin is at most this (rounding).
FEASIBLE_TOL = 1e-9


def constraints_from_spec(spec: Mapping[str, Any] | Sequence[Constraint] | None,
                          where: str = "[constraints]") -> list[Constraint]:
    """Constraints from a scenario table (or a list of :class:`Constraint`, returned as is).

    The table starts from the Chapter-5 set (``defaults = "chapter5"``, the default) or from none
    (``defaults = "none"``). A sub-table named like a default edits it (any of quantity/max/min;
    ``max``/``min`` given replace the default's limits on that side), ``enabled = false`` removes
    it, a new name adds a constraint on any quantity of :data:`QUANTITIES`.
    """
    if spec is None:
        return list(CHAPTER5)
    if not isinstance(spec, Mapping):
        out = list(spec)
        for c in out:
            if not isinstance(c, Constraint):
                raise InputError(f"{where}: expected Constraint objects, got {c!r}")
        _unique(out, where)
        return out
    defaults = spec.get("defaults", "chapter5")
    if defaults not in ("chapter5", "none"):
        raise InputError(f"{where}.defaults = {defaults!r}: expected 'chapter5' or 'none'")
    base = {c.name: c for c in CHAPTER5} if defaults == "chapter5" else {}
    out = dict(base)
    for name, tab in spec.items():
        if name == "defaults":
            continue
        w = f"{where}.{name}"
        if not isinstance(tab, Mapping):
            raise InputError(f"{w}: expected a table like {{ quantity = \"jet_velocity_m_s\", "
                             f"max = 15 }} (or enabled = false)")
        check_keys(tab, _CONSTRAINT_KEYS, w)
        enabled = tab.get("enabled", True)
        if not isinstance(enabled, bool):
            raise InputError(f"{w}.enabled = {enabled!r}: expected true or false")
        if not enabled:
            if name not in base:
                raise InputError(f"{w}: enabled = false on a constraint that does not exist"
                                 f"{closest(name, base)} (defaults: {', '.join(base) or 'none'})")
            out.pop(name, None)
            continue
        old = base.get(name)
        quantity = tab.get("quantity", old.quantity if old else None)
        if quantity is None:
            raise InputError(f"{w}: missing 'quantity' (one of {', '.join(_QNAMES)})")
        if not isinstance(quantity, str):
            raise InputError(f"{w}.quantity = {quantity!r}: expected a quantity name")
        if "max" in tab or "min" in tab or old is None or quantity != old.quantity:
            mx, mn = tab.get("max"), tab.get("min")
        else:
            mx, mn = old.max, old.min
        ref = tab.get("ref", old.ref if old else "scenario")
        if not isinstance(ref, str):
            raise InputError(f"{w}.ref = {ref!r}: expected a string")
        try:
            out[name] = Constraint(name, quantity, max=mx, min=mn, ref=ref)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    return list(out.values())


def _unique(cs: Sequence[Constraint], where: str) -> None:
    seen = set()
    for c in cs:
        if c.name in seen:
            raise InputError(f"{where}: constraint name '{c.name}' used twice")
        seen.add(c.name)


# --------------------------------------------------------------------------------------------
# grid
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Grid:
    """A D1 × D2 grid [m] and the hover altitudes [m] it is checked at.

    ``altitude_m`` is the design altitude at which every quantity is reported (Appendix B: 10 m);
    ``check_altitudes_m`` are the altitudes at which the constraints must all hold (default: just
    the design altitude; an altitude range adds its samples).
    """

    D1: np.ndarray
    D2: np.ndarray
    altitude_m: float = 10.0
    check_altitudes_m: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("D1", "D2"):
            a = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if a.size == 0:
                raise InputError(f"grid {name}: empty (no diameters to sweep)")
            if not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise InputError(f"grid {name}: diameters must be finite and > 0 m")
            if a.size > 1 and np.any(np.diff(a) <= 0):
                raise InputError(f"grid {name}: diameters must be strictly increasing")
            object.__setattr__(self, name, a)
        z = self.altitude_m
        if isinstance(z, bool) or not isinstance(z, (int, float)) or not math.isfinite(z) or z < 0:
            raise InputError(f"grid altitude_m = {z!r}: expected a finite hover altitude >= 0 m")
        # z = 0 is the take-off point on the surface: no water is lifted, so the weight ratio
        # is +inf there (any 'min' on it is met, any 'max' violated)
        object.__setattr__(self, "altitude_m", float(z) + 0.0)   # -0.0 -> 0.0
        cz = tuple(float(v) + 0.0 for v in (self.check_altitudes_m or (z,)))
        for v in cz:
            if not math.isfinite(v) or v < 0:
                raise InputError(f"grid check altitude {v!r}: expected a finite altitude >= 0 m")
        object.__setattr__(self, "check_altitudes_m", tuple(sorted(set(cz))))
        if self.D1.size * self.D2.size > 50_000_000:
            raise InputError(f"grid {self.D1.size} × {self.D2.size}: more than 5e7 points "
                             f"({self.D1.size * self.D2.size:.3g}); use a coarser grid")

    @property
    def shape(self) -> tuple[int, int]:
        return (self.D1.size, self.D2.size)

    @property
    def altitudes(self) -> tuple[float, ...]:
        """Design altitude first, then the other check altitudes."""
        return (self.altitude_m,) + tuple(z for z in self.check_altitudes_m
                                          if z != self.altitude_m)

    def to_dict(self) -> dict[str, Any]:
        """JSON form: the diameters [m], shape and altitudes [m]."""
        return {"D1_m": self.D1, "D2_m": self.D2, "shape": list(self.shape),
                "altitude_m": self.altitude_m, "check_altitudes_m": list(self.check_altitudes_m)}


def _axis(spec: Mapping[str, Any], name: str, where: str, default: np.ndarray) -> np.ndarray:
    keys = [k for k in (name, f"{name}_min", f"{name}_max", f"{name}_step", f"{name}_n")
            if k in spec]
    if not keys:
        return default
    if name in spec:
        if len(keys) > 1:
            raise InputError(f"{where}: give either {name} (a list) or {name}_min/_max/_step|_n, "
                             f"not both")
        v = spec[name]
        if not isinstance(v, (list, tuple)) or any(isinstance(x, bool) or not isinstance(
                x, (int, float)) for x in v):
            raise InputError(f"{where}.{name} = {v!r}: expected a list of diameters in m")
        if len(v) == 0:
            raise InputError(f"{where}.{name} = []: empty grid")
        a = np.asarray(v, dtype=float)
        if not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise InputError(f"{where}.{name} = {v!r}: diameters must be finite and > 0 m")
        if a.size > 1 and np.any(np.diff(a) <= 0):
            raise InputError(f"{where}.{name} = {v!r}: diameters must be strictly increasing "
                             f"(a descending or repeated list is an inverted grid: sort it)")
        return a
    for k in (f"{name}_min", f"{name}_max"):
        if k not in spec:
            raise InputError(f"{where}: missing '{k}' (or give the list {name} = [...])")
    lo, hi = _num(spec, f"{name}_min", where), _num(spec, f"{name}_max", where)
    if lo <= 0:
        raise InputError(f"{where}.{name}_min = {lo!r}: expected a diameter > 0 m")
    if hi < lo:
        raise InputError(f"{where}: {name}_max = {hi:g} < {name}_min = {lo:g}: inverted grid")
    if (f"{name}_step" in spec) == (f"{name}_n" in spec):
        raise InputError(f"{where}: give exactly one of {name}_step and {name}_n")
    if f"{name}_step" in spec:
        step = _num(spec, f"{name}_step", where)
        if step <= 0:
            raise InputError(f"{where}.{name}_step = {step!r}: expected a step > 0 m")
        if hi > lo and step > (hi - lo) * (1 + 1e-12):
            # lo:step:hi would be the single point lo: the box the user gave would silently
            # collapse (and with it the NLP's bounds)
            raise InputError(f"{where}.{name}_step = {step:g} m is wider than the range "
                             f"{name}_min..{name}_max = {lo:g}..{hi:g} m ({hi - lo:g} m): the "
                             f"axis would be the single point {lo:g} m; expected a step <= "
                             f"{hi - lo:g} m (or {name}_min = {name}_max for one diameter)")
        # MATLAB's lo:step:hi, endpoint included when it falls on the grid (to rounding)
        n = int(math.floor((hi - lo) / step * (1 + 1e-12) + 1e-9)) + 1
        if n > 100_000:
            raise InputError(f"{where}.{name}_step = {step!r}: {n} points on one axis (max 1e5)")
        return lo + step * np.arange(n)
    n = spec[f"{name}_n"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1 or n > 100_000:
        raise InputError(f"{where}.{name}_n = {n!r}: expected an integer in [1, 100000]")
    if n == 1 and hi != lo:
        raise InputError(f"{where}.{name}_n = 1 needs {name}_min = {name}_max")
    return np.linspace(lo, hi, n)


def _num(tab: Mapping[str, Any], key: str, where: str) -> float:
    v = tab[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{where}.{key} = {v!r}: expected a finite number")
    return float(v)


_GRID_KEYS = tuple(f"{a}{s}" for a in ("D1", "D2") for s in ("", "_min", "_max", "_step", "_n")) \
    + ("altitude_m", "altitude_range_m", "n_altitudes")

#: Appendix B's grid: D1 0.08:0.01:0.15, D2 0.03:0.01:0.08 (MATLAB colon ranges).
APPENDIX_B_D1 = 0.08 + 0.01 * np.arange(8)
APPENDIX_B_D2 = 0.03 + 0.01 * np.arange(6)


def grid_from_spec(spec: Mapping[str, Any] | Grid | None, where: str = "[grid]") -> Grid:
    """A :class:`Grid` from a scenario table (keys: docs/sizing.md); None = Appendix B's grid."""
    if isinstance(spec, Grid):
        return spec
    spec = dict(spec or {})
    check_keys(spec, _GRID_KEYS, where)
    D1 = _axis(spec, "D1", where, APPENDIX_B_D1)
    D2 = _axis(spec, "D2", where, APPENDIX_B_D2)
    zs, z = _altitudes(spec, where)
    return Grid(D1, D2, altitude_m=z, check_altitudes_m=zs)


def _altitudes(spec: Mapping[str, Any], where: str) -> tuple[tuple[float, ...], float]:
    rng = spec.get("altitude_range_m")
    if rng is None:
        if "n_altitudes" in spec:
            raise InputError(f"{where}.n_altitudes needs altitude_range_m = [z_min, z_max]")
        z = _num(spec, "altitude_m", where) if "altitude_m" in spec else 10.0
        if z < 0:
            raise InputError(f"{where}.altitude_m = {z!r}: expected a hover altitude >= 0 m")
        return (z,), z
    if (not isinstance(rng, (list, tuple)) or len(rng) != 2 or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
            for x in rng)):
        raise InputError(f"{where}.altitude_range_m = {rng!r}: expected [z_min, z_max] in m")
    lo, hi = float(rng[0]), float(rng[1])
    if lo < 0 or hi < lo:
        raise InputError(f"{where}.altitude_range_m = {rng!r}: expected 0 <= z_min <= z_max")
    n = spec.get("n_altitudes", 5)
    if isinstance(n, bool) or not isinstance(n, int) or n < 2 or n > 200:
        raise InputError(f"{where}.n_altitudes = {n!r}: expected an integer in [2, 200]")
    zs = tuple(np.linspace(lo, hi, n)) if hi > lo else (lo,)
    z = _num(spec, "altitude_m", where) if "altitude_m" in spec else hi
    if z < 0:
        raise InputError(f"{where}.altitude_m = {z!r}: expected a hover altitude >= 0 m")
    return tuple(zs) + (z,), z


# --------------------------------------------------------------------------------------------
# the one point Function and its mapped (optionally compiled) form
# --------------------------------------------------------------------------------------------
def _substitute(p: ca.SX, values: Mapping[str, Any]) -> ca.SX:
    """``p`` with the entries named in ``values`` (parameter keys) replaced by expressions."""
    names = numeric_names()
    entries = [p[i] for i in range(p.shape[0])]
    for key, expr in values.items():
        entries[names.index(key)] = expr
    return ca.vertcat(*entries)


@functools.lru_cache(maxsize=16)
def point_function(conv: Conventions) -> ca.Function:
    """``sizing(D1, D2, z, p) -> q``: every quantity of :data:`QUANTITIES` (in that order) at
    hover altitude z [m] for hose D1 and nozzle D2 [m]; the D1/D2 entries of p are ignored."""
    M = models(conv)
    names = numeric_names()
    D1, D2, z = ca.SX.sym("D1"), ca.SX.sym("D2"), ca.SX.sym("z")
    p0 = ca.SX.sym("p", len(names))
    p = _substitute(p0, {"jetpack.D1": D1, "jetpack.D2": D2})
    g = p[names.index("env.g")]
    m_dry = p[names.index("jetpack.m_dry")]
    m = M.mass(z, p)
    water = m - M.mass(0, p)
    # F_T(ṁ, v=0) = ṁ² F_T(1, 0): exact hover flow from the model's thrust (Eq 3.16)
    F1 = M.thrust(1, 0, p)[0]
    mdot = ca.sqrt(m * g / F1)
    F_T, vjT = M.thrust(mdot, 0, p)
    h = M.hydraulics(mdot=mdot, z=z, v_i=0, p=p)
    thrust_appB = mdot * h["vj"]                      # App. B: Ft = m_dot * vf
    q = dict(
        mass_flow_kg_s=mdot, thrust_jet_velocity_m_s=vjT, thrust_N=F_T,
        thrust_appB_N=thrust_appB, total_mass_kg=m, weight_N=m * g, hose_water_mass_kg=water,
        weight_ratio=m / water, thrust_to_dry_weight=F_T / (m_dry * g),
        thrust_appB_to_dry_weight=thrust_appB / (m_dry * g), **hydraulic_signals(h))
    q = {k: q[k] for k in _QNAMES}            # the column order of QUANTITIES
    return ca.Function("sizing", [D1, D2, z, p0], [ca.vertcat(*q.values())],
                       ["D1", "D2", "z", "p"], ["q"])


#: Name of the built-in geometric condition D2 < D1 in margins / ``violated``.
GEOMETRY = "geometry_D2_below_D1"

_CHUNK = 65536
_COMPILE_MIN_POINTS = 200_000

#: Bytes of a contour map: matplotlib's copies of the drawn grid (measured: ~430 B per point,
#: tracemalloc), drawn on at most _PLOT_MAX_AXIS points per axis (see SweepResult.plot).
_PLOT_BYTES_PER_POINT = 450
_PLOT_MAX_AXIS = 800
_PLOT_RESAMPLE = 161


@functools.lru_cache(maxsize=16)
def _mapped(conv: Conventions, chunk: int, compiled: bool) -> tuple[ca.Function, str]:
    """The point Function mapped over ``chunk`` points (z and p broadcast), in CasADi's virtual
    machine or compiled to C (same expression graph, same IEEE operations: results agree to
    the last bit on x86-64 with FMA contraction off)."""
    F = point_function(conv)
    Fm = F.map("sizing_map", "serial", chunk, [2, 3], [])
    if not compiled:
        return Fm, "casadi-vm"
    return compile_to_c(Fm, "sizing_map")


def _eval_points(params: Parameters, D1: np.ndarray, D2: np.ndarray, z: float,
                 compile: bool | str = "auto", progress: Any = None) -> tuple[np.ndarray, str]:
    """Quantities (N × nq) at the points (D1[i], D2[i]) [m] and altitude z [m]."""
    D1 = np.ascontiguousarray(D1, dtype=float).reshape(-1)
    D2 = np.ascontiguousarray(D2, dtype=float).reshape(-1)
    N = D1.size
    if compile == "auto":
        compile = N >= _COMPILE_MIN_POINTS and not os.environ.get("JETOCP_NO_COMPILE")
    chunk = _CHUNK if N > 4096 else 4096
    Fm, how = _mapped(params.model, chunk, bool(compile))
    nq = len(_QNAMES)
    n_pad = -N % chunk
    if n_pad:
        D1 = np.concatenate([D1, np.full(n_pad, D1[-1])])
        D2 = np.concatenate([D2, np.full(n_pad, D2[-1])])
    out = np.empty((D1.size, nq))
    pv = np.ascontiguousarray(params.vector())
    zz = np.array([float(z)])
    buf, run = Fm.buffer()
    buf.set_arg(2, memoryview(zz))
    buf.set_arg(3, memoryview(pv))
    for s in range(0, D1.size, chunk):
        # zero-copy: the mapped Function reads and writes the numpy memory directly (the output
        # is nq × chunk column-major, i.e. chunk × nq row-major)
        buf.set_arg(0, memoryview(D1[s:s + chunk]))
        buf.set_arg(1, memoryview(D2[s:s + chunk]))
        buf.set_res(0, memoryview(out[s:s + chunk].reshape(-1)))
        run()
        interrupts.check()
        if progress is not None:
            progress.update(min(chunk, N - s))
    return out[:N], how


def evaluate(params: Parameters, D1: Any, D2: Any, altitude_m: float = 10.0) -> dict[str, Any]:
    """Every quantity at hover altitude z [m] for hose D1 and nozzle D2 [m] (scalars or arrays,
    broadcast), from the sweep's Function."""
    d1, d2 = np.broadcast_arrays(np.asarray(D1, dtype=float), np.asarray(D2, dtype=float))
    q, _ = _eval_points(params, d1.reshape(-1), d2.reshape(-1), altitude_m, compile=False)
    shape = d1.shape
    return {k: (float(q[0, i]) if shape == () else q[:, i].reshape(shape))
            for k, i in _QINDEX.items()}


# --------------------------------------------------------------------------------------------
# sweep
# --------------------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """Quantities over a D1 × D2 grid (arrays indexed [i, j] = (D1[i], D2[j]), as Appendix B's
    ``Ar1(i,j)``), the constraint margins and the feasible set."""

    params: Parameters
    grid: Grid
    constraints: list[Constraint]
    data: dict[str, np.ndarray]
    margins: dict[str, np.ndarray]            # constraint -> worst normalised margin over altitudes
    evaluator: str = "casadi-vm"
    seconds: float = 0.0
    tol: float = FEASIBLE_TOL

    @property
    def D1(self) -> np.ndarray:
        return self.grid.D1

    @property
    def D2(self) -> np.ndarray:
        return self.grid.D2

    @property
    def feasible(self) -> np.ndarray:
        """Boolean (n1, n2): every constraint met at every check altitude."""
        ok = np.ones(self.grid.shape, dtype=bool)
        for m in self.margins.values():
            ok &= m <= self.tol
        return ok

    def violated_mask(self) -> np.ndarray:
        """Integer (n1, n2): bit k set if constraint k (order of ``constraints``) excludes it."""
        mask = np.zeros(self.grid.shape, dtype=np.int64)
        for k, m in enumerate(self.margins.values()):
            mask |= (m > self.tol).astype(np.int64) << k
        return mask

    def violated(self) -> np.ndarray:
        """Object array (n1, n2) of tuples: the names of the constraints excluding each point."""
        names = list(self.margins)
        mask = self.violated_mask()
        codes, inv = np.unique(mask, return_inverse=True)
        table = np.empty(codes.size, dtype=object)
        for i, c in enumerate(codes):
            table[i] = tuple(n for k, n in enumerate(names) if c >> k & 1)
        return table[inv.reshape(-1)].reshape(self.grid.shape)

    def best(self, quantity: str = "pump_power_W") -> dict[str, Any] | None:
        """The feasible grid point with the smallest ``quantity`` (None if none is feasible)."""
        feas = self.feasible
        if not feas.any():
            return None
        v = np.where(feas, self.data[quantity], np.inf)
        i, j = np.unravel_index(np.argmin(v), v.shape)
        return self.point(i, j)

    def point(self, i: int, j: int) -> dict[str, Any]:
        """Grid point (D1[i], D2[j]): diameters, every quantity, the violated constraints."""
        d = {"D1_m": float(self.D1[i]), "D2_m": float(self.D2[j])}
        d.update({k: float(v[i, j]) for k, v in self.data.items()})
        d["violated"] = [n for n, m in self.margins.items() if m[i, j] > self.tol]
        return d

    def columns(self) -> dict[str, np.ndarray]:
        """Flat columns (one row per grid point, D1 outer, D2 inner like App. B's loops)."""
        D1, D2 = np.meshgrid(self.D1, self.D2, indexing="ij")
        cols: dict[str, Any] = {"D1_m": D1.reshape(-1), "D2_m": D2.reshape(-1)}
        for k in _QNAMES:
            cols[k] = self.data[k].reshape(-1)
        cols["feasible"] = self.feasible.reshape(-1)
        names = list(self.margins)
        codes, inv = np.unique(self.violated_mask().reshape(-1), return_inverse=True)
        table = np.array([";".join(n for k, n in enumerate(names) if c >> k & 1) for c in codes],
                         dtype=object)
        cols["violated"] = table[inv]
        return cols

    def to_csv(self, path: str | Path, progress: bool = False) -> Path:
        """grid.csv: D1_m, D2_m, one column per quantity (unit in the name), feasible, violated
        (the names of the excluding constraints, ';'-separated). Floats are written exactly
        (shortest round-trip repr)."""
        from .output import Progress
        path = Path(path)
        cols = self.columns()
        names = list(cols)
        n = cols["D1_m"].size
        numeric = [cols[k] for k in names[:-2]]
        bar = Progress(n, "writing grid.csv") if progress else None
        try:
            with open(path, "w", encoding="utf-8", newline="") as fh:
                fh.write(",".join(names) + "\n")
                step = 50_000
                for s in range(0, n, step):
                    if bar is not None:
                        bar.update(min(step, n - s))
                    # block by block: no full N × 23 copy of a large grid in memory
                    block = np.column_stack([c[s:s + step] for c in numeric]).tolist()
                    feas = cols["feasible"][s:s + step]
                    viol = cols["violated"][s:s + step]
                    lines = [",".join(map(repr, row)) + f",{bool(f)},{v}"
                             for row, f, v in zip(block, feas, viol)]
                    fh.write("\n".join(lines) + "\n")
        finally:
            # an interrupt mid-file still ends the progress line
            if bar is not None:
                bar.close()
        return path

    def _thinned(self, max_axis: int) -> "SweepResult":
        """Every k-th grid point (ends kept), at most ``max_axis`` per axis: what a map can
        show of a finer grid, without matplotlib copying every point (sweep_memory)."""
        i, j = (np.unique(np.linspace(0, n - 1, min(n, max_axis)).round().astype(int))
                for n in self.grid.shape)
        g = self.grid
        return SweepResult(params=self.params,
                           grid=Grid(g.D1[i], g.D2[j], g.altitude_m, g.check_altitudes_m),
                           constraints=self.constraints,
                           data={k: v[np.ix_(i, j)] for k, v in self.data.items()},
                           margins={k: v[np.ix_(i, j)] for k, v in self.margins.items()},
                           evaluator=self.evaluator, seconds=self.seconds, tol=self.tol)

    def summary(self) -> dict[str, Any]:
        """Counts, the best feasible design, the dissertation's choice and a plain message."""
        feas = self.feasible
        n = feas.size
        n_feas = int(feas.sum())
        excluded = {name: int((m > self.tol).sum()) for name, m in self.margins.items()}
        mask = self.violated_mask()
        only = {name: int((mask == (1 << k)).sum()) for k, name in enumerate(self.margins)}
        best = self.best()
        choice = evaluate(self.params, *THESIS_CHOICE, self.grid.altitude_m)
        choice_margins = _margins_at(self.params, self.constraints, *THESIS_CHOICE,
                                     self.grid.altitudes)
        choice.update(D1_m=THESIS_CHOICE[0], D2_m=THESIS_CHOICE[1],
                      violated=[k for k, v in choice_margins.items() if v > self.tol],
                      margins=choice_margins)
        notes = []
        z_top = max(self.grid.altitudes)
        if self.params.hydraulics.L < z_top:
            notes.append(f"hydraulics.L = {self.params.hydraulics.L:g} m is shorter than the "
                         f"hover altitude {z_top:g} m: the hose could not reach the pack")
        if GEOMETRY in self.margins:
            k = excluded[GEOMETRY]
            notes.append(f"{k} grid point{'s have' if k > 1 else ' has'} D2 >= D1 (not a "
                         f"design: the nozzle is fed by the hose)")
        if n_feas:
            msg = (f"{n_feas} of {n} grid points meet every constraint; lowest pump power "
                   f"{best['pump_power_W'] / 1e3:.3f} kW at D1 = {best['D1_m'] * 1e3:.1f} mm, "
                   f"D2 = {best['D2_m'] * 1e3:.1f} mm")
        else:
            msg = (f"NO grid point meets every constraint ({n} points); points excluded per "
                   f"constraint: " + ", ".join(f"{k} {v}" for k, v in excluded.items()))
        return {
            "preset": self.params.name, "conventions": _conv_dict(self.params.model),
            "grid": self.grid.to_dict(), "n_points": n, "n_feasible": n_feas,
            "any_feasible": bool(n_feas), "message": msg, "notes": notes,
            "constraints": [c.to_dict() for c in self.constraints],
            "excluded_by": excluded, "excluded_only_by": only,
            "best_feasible": best, "thesis_choice": choice,
            "dissertation_prose": _prose_vs_formulas(choice),
            "evaluator": self.evaluator, "seconds": self.seconds,
            "ranges": {k: [float(np.nanmin(v)), float(np.nanmax(v))] for k, v in self.data.items()},
        }

    def plot(self, out_dir: str | Path | None = None, quantities: Iterable[str] | None = None,
             formats: Sequence[str] = ("png", "svg"), optimum: tuple[float, float] | None = None,
             optimum_label: str = "optimum", resample: int = _PLOT_RESAMPLE) -> list[Any]:
        """One contour map per quantity over (D1, D2) [mm] (Fig 5.2-5.7): infeasible region
        hatched, constraint boundaries drawn and labelled, the dissertation's (100, 50) mm and
        the optimum (``optimum`` or the best feasible grid point) marked, the grid points dotted.

        A grid coarser than ``resample`` points per axis is drawn from the same Function
        evaluated on a ``resample``² grid over its box, so contours and constraint boundaries
        are the model's, not straight lines between Appendix B's 1-cm points; a grid finer than
        _PLOT_MAX_AXIS (800) points per axis is drawn on every k-th point (what 800 pixels show).
        Saves ``<out_dir>/<quantity>.<fmt>``; returns the paths (or the figures if no out_dir).
        """
        import matplotlib
        if out_dir is not None:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
        qs = list(quantities) if quantities is not None else list(_PLOT_DEFAULT)
        for q in qs:
            if q not in QUANTITIES:
                raise InputError(f"plot quantity {q!r}: unknown{closest(q, _QNAMES)}")
        if optimum is None:
            b = self.best()
            optimum = (b["D1_m"], b["D2_m"]) if b else None
            optimum_label = "best grid point"
        view = self
        if min(self.grid.shape) >= 2 and min(self.grid.shape) < resample:
            g = self.grid
            view = sweep(self.params, Grid(np.linspace(g.D1[0], g.D1[-1], resample),
                                           np.linspace(g.D2[0], g.D2[-1], resample),
                                           g.altitude_m, g.check_altitudes_m),
                         self.constraints, progress=False, tol=self.tol)
        elif max(self.grid.shape) > _PLOT_MAX_AXIS:
            view = self._thinned(_PLOT_MAX_AXIS)
        out: list[Any] = []
        X, Y = np.meshgrid(view.D1 * 1e3, view.D2 * 1e3, indexing="ij")
        # infinite margins (the weight ratio at z = 0) are clipped so contours stay drawable
        margins = {k: np.nan_to_num(m, nan=1e6, posinf=1e6, neginf=-1e6)
                   for k, m in view.margins.items()}
        worst = np.max(np.stack(list(margins.values())), axis=0) if margins else \
            np.full(view.grid.shape, -1.0)
        can_contour = min(view.grid.shape) >= 2
        none_ok = not self.feasible.any()
        for q in qs:
            unit, desc, ref = QUANTITIES[q]
            fig, ax = plt.subplots(figsize=(7.2, 5.4))
            Z = np.ma.masked_invalid(view.data[q])
            if Z.mask.all():
                # e.g. the weight ratio at z = 0: no water is lifted, the ratio is +inf
                ax.text(0.5, 0.5, f"{q} is not finite anywhere on this grid\n"
                        f"({'+inf: no water lifted at z = 0 m' if q == 'weight_ratio' else 'NaN'})",
                        transform=ax.transAxes, ha="center", va="center", fontsize=10)
            if can_contour:
                if not Z.mask.all():
                    cf = ax.contourf(X, Y, Z, levels=20, cmap="viridis")
                    fig.colorbar(cf, ax=ax, label=f"{q} [{unit}]")
                if (worst > view.tol).any():
                    top = max(float(np.nanmax(worst)), view.tol) * 2 + 1
                    with plt.rc_context({"hatch.color": "0.15", "hatch.linewidth": 0.6}):
                        ax.contourf(X, Y, worst, levels=[view.tol, top], colors="none",
                                    hatches=["///"])
                    if (worst <= view.tol).any():
                        ax.contour(X, Y, worst, levels=[view.tol], colors="lime",
                                   linewidths=2.0)
                        ax.plot([], [], "-", color="lime", lw=2, label="feasible set boundary")
                for c in view.constraints:
                    m = margins[c.name]
                    if np.nanmin(m) < 0 < np.nanmax(m):
                        cs = ax.contour(X, Y, m, levels=[0.0], colors="w", linewidths=1.4,
                                        linestyles="--")
                        ax.clabel(cs, fmt={0.0: c.label()}, fontsize=7, inline=True)
                gx, gy = np.meshgrid(self.D1 * 1e3, self.D2 * 1e3, indexing="ij")
                ax.plot(gx.reshape(-1), gy.reshape(-1), ".", color="0.85", ms=2,
                        label="grid points") if self.grid.D1.size * self.grid.D2.size <= 5000 \
                    else None
            else:
                # a single point or a 1 × N line: no area to contour; infeasible points crossed
                sc = ax.scatter(X.reshape(-1), Y.reshape(-1), c=Z.reshape(-1), cmap="viridis",
                                s=36)
                if not Z.mask.all():
                    fig.colorbar(sc, ax=ax, label=f"{q} [{unit}]")
                bad = (worst > view.tol).reshape(-1)
                if bad.any():
                    ax.plot(X.reshape(-1)[bad], Y.reshape(-1)[bad], "x", color="k", ms=8,
                            label="infeasible point")
            ax.plot(THESIS_CHOICE[0] * 1e3, THESIS_CHOICE[1] * 1e3, "o", mfc="none", mec="r",
                    ms=10, mew=2, label="dissertation (100, 50) mm")
            if optimum is not None:
                ax.plot(optimum[0] * 1e3, optimum[1] * 1e3, "*", color="orange", mec="k", ms=14,
                        label=f"{optimum_label} ({optimum[0] * 1e3:.1f}, "
                              f"{optimum[1] * 1e3:.1f}) mm")
            feas_txt = "  — NO FEASIBLE POINT" if none_ok else ""
            ax.set_title(f"{desc} ({ref})\n{self.params.name} preset, hover at "
                         f"{self.grid.altitude_m:g} m; hatched: infeasible{feas_txt}", fontsize=9)
            ax.set_xlabel("feed-hose diameter D1 [mm]")
            ax.set_ylabel("nozzle diameter D2 [mm]")
            ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
            fig.tight_layout()
            if out_dir is None:
                out.append(fig)
                continue
            for fmt in formats:
                path = Path(out_dir) / f"{q}.{fmt}"
                fig.savefig(path, dpi=110)
                out.append(path)
            plt.close(fig)
        return out


#: Fig 5.2-5.7 and the other Appendix-B maps.
_PLOT_DEFAULT = ("jet_velocity_m_s", "hose_velocity_m_s", "weight_N", "weight_ratio",
                 "pump_pressure_abs_Pa", "reynolds", "pump_power_W", "mass_flow_kg_s",
                 "thrust_appB_N", "head_loss_m", "thrust_appB_to_dry_weight", "flow_rate_m3_s",
                 "pump_head_m", "motor_power_W")


#: Sec 5.3's prose at (100, 50) mm, 10 m: what the text claims (the code gives other values).
PROSE_CHOICE = {"jet_velocity_m_s": 14.3, "hose_velocity_m_s": 7.14, "reynolds": 707222.35,
                "weight_N": 1603.0, "weight_ratio": 1.9, "pump_pressure_abs_Pa": 3.82e5,
                "pump_power_W": 18.1e3}


def _prose_vs_formulas(choice: Mapping[str, Any]) -> dict[str, Any]:
    """The dissertation's Sec 5.3 numbers against the formulas at (100, 50) mm: value, formula
    value, relative difference of the prose. Comparable for the thesis preset at 10 m only."""
    out: dict[str, Any] = {}
    for k, prose in PROSE_CHOICE.items():
        v = float(choice[k])
        out[k] = {"prose": prose, "formulas": v,
                  "prose_minus_formulas_percent": 100 * (prose / v - 1) if v else None}
    return out


def _check_areas(params: Parameters, D1: np.ndarray, D2: np.ndarray) -> None:
    """Table 6.1's rounded areas are constants: with them a D1 × D2 sweep would vary nothing but
    the friction term, so anything but the single point (0.10, 0.05) m is bad input."""
    if params.model.areas != "table_6_1":
        return
    if np.any(np.abs(np.asarray(D1) - 0.10) > 1e-12) or np.any(np.abs(np.asarray(D2) - 0.05)
                                                              > 1e-12):
        raise InputError("model.areas = 'table_6_1': Table 6.1's rounded areas A1 = 0.0079, "
                         "A2 = 0.002 m^2 exist only for D1 = 0.10 m, D2 = 0.05 m; a D1 × D2 "
                         "sweep or sizing needs model.areas = 'exact'")


def _conv_dict(conv: Conventions) -> dict[str, Any]:
    import dataclasses
    return dataclasses.asdict(conv)


def _margins_at(params: Parameters, cs: Sequence[Constraint], D1: float, D2: float,
                altitudes: Iterable[float]) -> dict[str, float]:
    out: dict[str, float] = {c.name: -math.inf for c in cs}
    for z in altitudes:
        q = evaluate(params, D1, D2, z)
        for c in cs:
            out[c.name] = max(out[c.name], max(c.margins(q[c.quantity])))
    return out


def sweep_memory(grid: Grid, n_constraints: int, *, csv: bool = False,
                 figures: bool = False) -> float:
    """Peak bytes of :func:`sweep` over ``grid`` (plus writing grid.csv and the maps).

    In float64 words per grid point (measured with tracemalloc, docs/sizing.md): the design
    altitude's quantities (one word each), a second altitude's beside them while it is being
    evaluated, one margin per constraint and the D2 < D1 geometry, the D1/D2 mesh and ~5 words
    of padding and temporaries; writing grid.csv adds the flat columns (mesh, feasibility, the
    violation mask, its sort and labels, ~8 words) to the kept quantities and margins.
    The quantities are evaluated in chunks of 65536 points, so they take the grid rounded up
    to whole chunks. Measured with the five Chapter-5 constraints, in B per point: 1000 × 1000
    at one altitude 256 (estimate 277), writing grid.csv 290 (301), at five altitudes 434
    (453); 300 × 300: 329 (349), 363 (373), 581 (593)."""
    n = grid.D1.size * grid.D2.size
    chunk = _CHUNK if n > 4096 else 4096
    padded = -(-n // chunk) * chunk             # the quantities are evaluated chunk by chunk
    q = len(_QNAMES) * padded / n
    words = q * (2 if len(grid.altitudes) > 1 else 1) + n_constraints + 1 + 2 + 5
    if csv:
        words = max(words, q + n_constraints + 1 + 2 + 8)
    total = 8.0 * words * n
    if figures:
        drawn = min(grid.D1.size, _PLOT_MAX_AXIS) * min(grid.D2.size, _PLOT_MAX_AXIS)
        total += _PLOT_BYTES_PER_POINT * max(drawn, _PLOT_RESAMPLE ** 2)
    return total


def grid_label(grid: Grid) -> str:
    """'sweep grid 7000 × 7000 at 5 altitudes' (the job named in memory messages)."""
    k = len(grid.altitudes)
    return (f"grid {grid.D1.size} × {grid.D2.size}" + (f" at {k} altitudes" if k > 1 else ""))


_COARSER = ("use a coarser grid (fewer points: grid.D1_n / grid.D2_n, a larger D1_step / "
            "D2_step, fewer n_altitudes)")


def check_sweep_memory(grid: Grid, n_constraints: int, *, csv: bool = False,
                       figures: bool = False, what: str = "sweep") -> float:
    """InputError (exit 2) naming the estimate and the limit when the sweep would not fit in
    memory (:func:`jetocp.resources.check_memory`); returns the estimate [bytes]."""
    from .resources import check_memory
    est = sweep_memory(grid, n_constraints, csv=csv, figures=figures)
    check_memory(est, f"{what} {grid_label(grid)}", _COARSER)
    return est


def sweep(params: Parameters, grid: Grid | Mapping[str, Any] | None = None,
          constraints: Sequence[Constraint] | Mapping[str, Any] | None = None, *,
          compile: bool | str = "auto", progress: bool = True, tol: float = FEASIBLE_TOL
          ) -> SweepResult:
    """Evaluate every quantity of :data:`QUANTITIES` over a D1 × D2 grid at hover.

    ``grid``: a :class:`Grid` or a ``[grid]`` table (default: Appendix B's D1 0.08:0.01:0.15 ×
    D2 0.03:0.01:0.08 m at 10 m). ``constraints``: :class:`Constraint` list or a
    ``[constraints]`` table (default: :data:`CHAPTER5`). ``compile``: compile the mapped Function
    to C ('auto': for grids of 2e5 points or more, if a C compiler is found).
    A point is feasible if every constraint margin is <= ``tol`` at every check altitude.
    Refused (InputError) when the grid would not fit in memory (:func:`sweep_memory`).
    """
    from .resources import memory_guard
    g = grid_from_spec(grid)
    cs = constraints_from_spec(constraints)
    _check_areas(params, g.D1, g.D2)
    est = check_sweep_memory(g, len(cs))
    with memory_guard(est, f"sweep {grid_label(g)}", _COARSER):
        return _sweep(params, g, cs, compile, progress, tol)


def _sweep(params: Parameters, g: Grid, cs: list[Constraint], compile: bool | str,
           progress: bool, tol: float) -> SweepResult:
    """:func:`sweep` once its inputs are checked."""
    from .output import Progress
    t0 = time.perf_counter()
    D1, D2 = np.meshgrid(g.D1, g.D2, indexing="ij")
    n = D1.size
    margins: dict[str, np.ndarray] = {c.name: np.full(n, -np.inf) for c in cs}
    data: dict[str, np.ndarray] = {}
    how = ""
    bar = Progress(n * len(g.altitudes), "jetocp sweep") if progress else None
    try:
        for k, z in enumerate(g.altitudes):
            q, how = _eval_points(params, D1.reshape(-1), D2.reshape(-1), z, compile, bar)
            if k == 0:
                # views into q (no second copy of a large grid); q is fresh per altitude
                data = {name: q[:, i].reshape(g.shape) for name, i in _QINDEX.items()}
            if z in g.check_altitudes_m:
                for c in cs:
                    for m in c.margins(q[:, _QINDEX[c.quantity]]):
                        # a quantity the model cannot evaluate (NaN) excludes the point
                        np.maximum(margins[c.name], np.where(np.isnan(m), np.inf, m),
                                   out=margins[c.name])
            # the next altitude's quantities must not be allocated beside this one's as well
            # as the design altitude's (kept in ``data``): sweep_memory counts two sets
            del q
    finally:
        if bar is not None:
            bar.close()
    geo = D2.reshape(-1) / D1.reshape(-1) - 1 + 1e-6
    if (geo > tol).any():
        # the nozzle is fed by the hose (Parameters' rule, a hard constraint of the NLP): grid
        # points with D2 >= D1 are not designs, whatever the quantities say
        margins[GEOMETRY] = geo
    return SweepResult(params=params, grid=g, constraints=cs, data=data,
                       margins={k: v.reshape(g.shape) for k, v in margins.items()},
                       evaluator=how, seconds=time.perf_counter() - t0, tol=tol)


# --------------------------------------------------------------------------------------------
# the sizing NLP
# --------------------------------------------------------------------------------------------
_NLP_KEYS = ("variables", "objective", "aggregate", "D1_bounds_m", "D2_bounds_m",
             "n_nozzles_bounds", "L_bounds_m", "check_grid_n", "max_iter", "tol",
             "sensitivities", "wide_box_D1_m", "wide_box_D2_m")
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_INFEASIBLE = ("Infeasible_Problem_Detected", "Restoration_Failed",
               "Search_Direction_Becomes_Too_Small", "Error_In_Step_Computation",
               "Not_Enough_Degrees_Of_Freedom")


@dataclass(frozen=True)
class NLPOptions:
    """The sizing NLP: which variables, their bounds, the objective (any quantity, minimised at
    the design altitude, or its max/mean over the check altitudes), solver settings."""

    variables: tuple[str, ...] = ("D1", "D2")
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    objective: str = "pump_power_W"
    aggregate: str = "design"
    check_grid_n: int = 400
    max_iter: int = 300
    tol: float = 1e-10
    sensitivities: bool = True
    wide_box: Mapping[str, tuple[float, float]] = field(
        default_factory=lambda: {"D1": (0.02, 0.6), "D2": (0.01, 0.3)})

    def __post_init__(self) -> None:
        for v in self.variables:
            if v not in NLP_VARIABLES:
                raise InputError(f"[nlp].variables: {v!r} unknown{closest(v, NLP_VARIABLES)} "
                                 f"(allowed: {', '.join(NLP_VARIABLES)})")
        if len(set(self.variables)) != len(self.variables):
            raise InputError("[nlp].variables: a variable is listed twice")
        if "D1" not in self.variables or "D2" not in self.variables:
            raise InputError("[nlp].variables must contain 'D1' and 'D2'")
        if self.objective not in QUANTITIES:
            raise InputError(f"[nlp].objective = {self.objective!r}: unknown"
                             f"{closest(self.objective, _QNAMES)}")
        if self.aggregate not in ("design", "max", "mean"):
            raise InputError(f"[nlp].aggregate = {self.aggregate!r}: expected 'design', 'max' "
                             f"or 'mean'")
        for k, (lo, hi) in dict(self.bounds).items():
            if k not in NLP_VARIABLES:
                raise InputError(f"[nlp] bounds of unknown variable {k!r}")
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= 0 or hi < lo:
                raise InputError(f"[nlp].{k} bounds = [{lo!r}, {hi!r}]: expected 0 < lower <= "
                                 f"upper")


def nlp_from_spec(spec: Mapping[str, Any] | NLPOptions | None, grid: Grid,
                  where: str = "[nlp]") -> NLPOptions:
    """:class:`NLPOptions` from a scenario table; D1/D2 bounds default to the grid's box."""
    if isinstance(spec, NLPOptions):
        opts = spec
        spec_b = dict(opts.bounds)
    else:
        spec = dict(spec or {})
        check_keys(spec, _NLP_KEYS, where)
        kw: dict[str, Any] = {}
        if "variables" in spec:
            v = spec["variables"]
            if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                raise InputError(f"{where}.variables = {v!r}: expected a list like "
                                 f"[\"D1\", \"D2\", \"n_nozzles\", \"L\"]")
            kw["variables"] = tuple(v)
        for k in ("objective", "aggregate"):
            if k in spec:
                if not isinstance(spec[k], str):
                    raise InputError(f"{where}.{k} = {spec[k]!r}: expected a string")
                kw[k] = spec[k]
        for k, lo, hi in (("check_grid_n", 2, 3000), ("max_iter", 1, 100000)):
            if k in spec:
                v = spec[k]
                if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                    raise InputError(f"{where}.{k} = {v!r}: expected an integer in [{lo}, {hi}]")
                kw[k] = v
        if "tol" in spec:
            t = spec["tol"]
            if isinstance(t, bool) or not isinstance(t, (int, float)) or not 0 < t < 1:
                raise InputError(f"{where}.tol = {t!r}: expected a number in (0, 1)")
            kw["tol"] = float(t)
        if "sensitivities" in spec:
            if not isinstance(spec["sensitivities"], bool):
                raise InputError(f"{where}.sensitivities: expected true or false")
            kw["sensitivities"] = spec["sensitivities"]
        spec_b = {}
        for var, key in (("D1", "D1_bounds_m"), ("D2", "D2_bounds_m"),
                         ("n_nozzles", "n_nozzles_bounds"), ("L", "L_bounds_m")):
            if key in spec:
                spec_b[var] = _pair(spec[key], f"{where}.{key}")
        wide = {}
        for var, key in (("D1", "wide_box_D1_m"), ("D2", "wide_box_D2_m")):
            if key in spec:
                wide[var] = _pair(spec[key], f"{where}.{key}")
        if wide:
            kw["wide_box"] = {**NLPOptions().wide_box, **wide}
        opts = NLPOptions(**kw)
    b = {"D1": (float(grid.D1[0]), float(grid.D1[-1])),
         "D2": (float(grid.D2[0]), float(grid.D2[-1])),
         "n_nozzles": (1.0, 4.0), "L": (grid.altitude_m + 1.0, 50.0)}
    b.update(spec_b)
    for var in opts.variables:
        lo, hi = b[var]
        if var == "n_nozzles" and (lo < 1 or hi > 8):
            raise InputError(f"{where}.n_nozzles_bounds = [{lo:g}, {hi:g}]: expected within "
                             f"[1, 8]")
        if var == "n_nozzles" and math.floor(hi) < lo:
            raise InputError(f"{where}.n_nozzles_bounds = [{lo:g}, {hi:g}]: contains no whole "
                             f"number of nozzles")
        if var == "L" and lo < max(grid.altitudes):
            raise InputError(f"{where}.L_bounds_m = [{lo:g}, {hi:g}]: a hose shorter than the "
                             f"hover altitude {max(grid.altitudes):g} m cannot reach the pack: "
                             f"expected a lower bound >= {max(grid.altitudes):g} m")
    z0 = 0.0 in (grid.altitudes if opts.aggregate != "design" else grid.altitudes[:1])
    if opts.objective == "weight_ratio" and z0:
        raise InputError(f"{where}.objective = 'weight_ratio': it is +inf at z = 0 m (no water "
                         f"lifted), nothing to minimise there")
    return replace(opts, bounds={v: b[v] for v in opts.variables})


def _pair(v: Any, where: str) -> tuple[float, float]:
    if (not isinstance(v, (list, tuple)) or len(v) != 2 or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
            for x in v)):
        raise InputError(f"{where} = {v!r}: expected [lower, upper]")
    lo, hi = float(v[0]), float(v[1])
    if lo <= 0:
        raise InputError(f"{where} = {v!r}: wrong sign, expected a lower bound > 0")
    if hi < lo:
        raise InputError(f"{where} = {v!r}: inverted bounds (upper < lower)")
    return lo, hi


@dataclass
class SizingResult:
    """The solution of the sizing NLP (or, ``status == 'infeasible'``, the least-violating
    design and what would admit one)."""

    status: str                       # 'optimal' | 'infeasible'
    ipopt_status: str
    design: dict[str, float]          # variable -> value (D1, D2 [m], n_nozzles, L [m])
    objective: str
    objective_value: float
    quantities: dict[str, float]      # every quantity at the design altitude (sweep Function)
    margins: dict[str, float]         # constraint -> worst normalised margin over altitudes
    active_constraints: list[dict[str, Any]]
    sensitivities: dict[str, dict[str, float]]
    grid_check: dict[str, Any]
    params: Parameters
    grid: Grid
    constraints: list[Constraint]
    options: NLPOptions
    infeasibility: dict[str, Any] | None = None
    relaxation: dict[str, Any] | None = None   # n_nozzles: the continuous relaxation
    iterations: int = 0
    seconds: float = 0.0
    sweep: SweepResult | None = None

    @property
    def feasible(self) -> bool:
        return self.status == "optimal"

    @property
    def warnings(self) -> list[str]:
        """The checks that missed their tolerance (result.json ``warnings``): the grid check."""
        if self.grid_check.get("within_tolerance") is False:
            return [f"size: grid check: {self.grid_check['message']}"]
        return []

    def summary(self) -> dict[str, Any]:
        """Everything result.json holds (design, objective, active constraints, sensitivities,
        grid check, infeasibility analysis, ``warnings``)."""
        d = self.design
        q = self.quantities
        out: dict[str, Any] = {
            "status": self.status, "ipopt_status": self.ipopt_status,
            "preset": self.params.name, "conventions": _conv_dict(self.params.model),
            "D1_m": d["D1"], "D2_m": d["D2"],
            "n_nozzles": int(round(d.get("n_nozzles", self.params.jetpack.n_nozzles))),
            "L_m": d.get("L", self.params.hydraulics.L),
            "pump_power_W": q["pump_power_W"],
            "objective": self.objective, "objective_value": self.objective_value,
            "altitude_m": self.grid.altitude_m,
            "check_altitudes_m": list(self.grid.check_altitudes_m),
            "active_constraints": self.active_constraints,
            "margins": self.margins,
            "constraints": [c.to_dict() for c in self.constraints],
            "variables": {v: {"value": d[v], "bounds": list(self.options.bounds[v]),
                              "unit": _VAR_UNITS[v]} for v in self.options.variables},
            "quantities": q, "sensitivities": self.sensitivities,
            "grid_check": self.grid_check, "iterations": self.iterations,
            "seconds": self.seconds, "warnings": self.warnings,
        }
        if self.infeasibility is not None:
            out["infeasibility"] = self.infeasibility
        if self.relaxation is not None:
            out["continuous_relaxation"] = self.relaxation
        return out

    def message(self) -> str:
        """One line: the optimum and its active constraints, or the least-violating design."""
        d, q = self.design, self.quantities
        if self.status == "optimal":
            act = ", ".join(a["name"] for a in self.active_constraints) or "none"
            extra = "".join(f", n_nozzles = {int(round(d['n_nozzles']))}" if v == "n_nozzles"
                            else f", L = {d[v]:.3f} m" for v in self.options.variables[2:])
            obj = "" if self.objective == "pump_power_W" else \
                f", objective {self.objective} = {self.objective_value:.6g}"
            return (f"optimum: D1 = {d['D1'] * 1e3:.2f} mm, D2 = {d['D2'] * 1e3:.2f} mm"
                    f"{extra}, pump power {q['pump_power_W'] / 1e3:.3f} kW at "
                    f"{self.grid.altitude_m:g} m{obj}; "
                    f"active: {act}")
        inf = self.infeasibility or {}
        return (f"NO design meets the constraints: least-violating design D1 = "
                f"{d['D1'] * 1e3:.2f} mm, D2 = {d['D2'] * 1e3:.2f} mm exceeds "
                f"{', '.join(inf.get('conflicting', []))} by up to "
                f"{100 * inf.get('max_violation', float('nan')):.2f} %")


class _NLP:
    """One sizing NLP built once; re-solved with new parameters, bounds and limits."""

    def __init__(self, params: Parameters, cs: Sequence[Constraint], grid: Grid,
                 opts: NLPOptions, mode: str = "optimal", soft: Iterable[str] | None = None):
        """mode 'optimal': minimise the objective s.t. every g <= 0. mode 'minmax': minimise t
        s.t. g <= t for the ``soft`` constraints (default all) and g <= 0 for the others."""
        self.params, self.cs, self.grid, self.opts, self.mode = params, list(cs), grid, opts, mode
        self.soft = None if soft is None else set(soft)
        F = point_function(params.model)
        nv = len(opts.variables)
        x = ca.SX.sym("x", nv + (1 if mode == "minmax" else 0))
        P = ca.SX.sym("p", len(numeric_names()))
        # limits are NLP parameters too, so "what limit would admit a design" re-solves
        lim = ca.SX.sym("lim", sum(len(c.margins(1.0)) for c in cs))
        xs = {v: x[i] for i, v in enumerate(opts.variables)}
        pe = _substitute(P, {NLP_VARIABLES[v]: xs[v] for v in opts.variables})
        D1, D2 = xs["D1"], xs["D2"]
        alts = grid.altitudes
        qz = {z: F(D1, D2, z, pe) for z in alts}
        obj_vals = [qz[z][_QINDEX[opts.objective]] for z in
                    (alts if opts.aggregate != "design" else alts[:1])]
        self.obj_scale = 1.0
        g_list, self.g_info = [], []
        for z in grid.check_altitudes_m:
            k = 0
            for c in cs:
                q = qz[z][_QINDEX[c.quantity]]
                # at z = 0 no water is lifted: the weight ratio m/water is +inf and has no
                # derivative; use its reciprocal water/m there (the same sign of the margin)
                inv = (qz[z][_QINDEX["hose_water_mass_kg"]] / qz[z][_QINDEX["total_mass_kg"]]
                       if c.quantity == "weight_ratio" and z == 0 else None)
                for side in (("max",) if c.max is not None else ()) + \
                        (("min",) if c.min is not None else ()):
                    # normalised with the (parametric) limit: q/lim - 1 or 1 - q/lim
                    if inv is not None:
                        g_list.append(1 - lim[k] * inv if side == "max" else lim[k] * inv - 1)
                    else:
                        g_list.append(q / lim[k] - 1 if side == "max" else 1 - q / lim[k])
                    self.g_info.append((c.name, side, z, k))
                    k += 1
        # the nozzle is fed by the hose: D2 < D1 (Parameters' own rule), always hard
        g_list.append(D2 / D1 - 1 + 1e-6)
        self.g_info.append(("geometry_D2_below_D1", "max", None, -1))
        self.n_lim = lim.shape[0]
        if mode == "minmax":
            t = x[nv]
            f = t
            g = ca.vertcat(*[gi - t if info[3] >= 0 and (self.soft is None or info[0] in
                                                         self.soft) else gi
                             for gi, info in zip(g_list, self.g_info)])
        else:
            if opts.aggregate == "max":
                raw = ca.mmax(ca.vertcat(*obj_vals))
            elif opts.aggregate == "mean":
                raw = sum(obj_vals) / len(obj_vals)
            else:
                raw = obj_vals[0]
            self.raw_obj = ca.Function("obj", [x, P], [raw])
            s = ca.SX.sym("s")   # objective scale (parameter)
            f = raw / s
            g = ca.vertcat(*g_list)
        pp = ca.vertcat(P, lim) if mode == "minmax" else ca.vertcat(P, lim, s)
        ipopt = {"max_iter": opts.max_iter, "tol": opts.tol, "print_level": 0,
                 "sb": "yes", "acceptable_tol": 1e-7, "mu_strategy": "adaptive",
                 "bound_relax_factor": 0.0}
        self.solver = ca.nlpsol("sizing", "ipopt", {"x": x, "p": pp, "f": f, "g": g},
                                {"ipopt": ipopt, "print_time": False, "error_on_fail": False})
        self.nv = nv

    def limits(self, cs: Sequence[Constraint] | None = None) -> np.ndarray:
        cs = self.cs if cs is None else cs
        vals = []
        for c in cs:
            if c.max is not None:
                vals.append(c.max)
            if c.min is not None:
                vals.append(c.min)
        return np.array(vals)

    def solve(self, x0: Sequence[float], bounds: Mapping[str, tuple[float, float]] | None = None,
              p: np.ndarray | None = None, lim: np.ndarray | None = None,
              scale: float = 1.0, t_min: float = 0.0) -> dict[str, Any]:
        b = dict(self.opts.bounds)
        b.update(bounds or {})
        lbx = [b[v][0] for v in self.opts.variables]
        ubx = [b[v][1] for v in self.opts.variables]
        x0 = list(x0)
        if self.mode == "minmax":
            lbx.append(t_min)
            ubx.append(ca.inf)
        p = self.params.vector() if p is None else p
        lim = self.limits() if lim is None else lim
        pp = np.concatenate([p, lim] + ([] if self.mode == "minmax" else [[scale]]))
        ng = self.solver.size1_out("g")
        sol = self.solver(x0=x0, p=pp, lbx=lbx, ubx=ubx, lbg=-np.inf * np.ones(ng),
                          ubg=np.zeros(ng))
        interrupts.check()             # IPOPT stops at a Ctrl-C as "User_Requested_Stop"
        st = self.solver.stats()
        return {"x": np.array(sol["x"]).reshape(-1), "f": float(sol["f"]),
                "g": np.array(sol["g"]).reshape(-1), "lam_g": np.array(sol["lam_g"]).reshape(-1),
                "lam_x": np.array(sol["lam_x"]).reshape(-1),
                "lam_p": np.array(sol["lam_p"]).reshape(-1), "status": st["return_status"],
                "success": bool(st["success"]) or st["return_status"] in _SUCCESS,
                "iter": int(st.get("iter_count", 0)), "pp": pp, "lbx": lbx, "ubx": ubx}


def _start(sw: SweepResult, opts: NLPOptions, params: Parameters, quantity: str) -> list[float]:
    """Initial guess: the best feasible coarse-grid point, else the least-violating one."""
    feas = sw.feasible
    if feas.any():
        v = np.where(feas, sw.data[quantity], np.inf)
    else:
        v = np.max(np.stack([np.maximum(m, 0) for m in sw.margins.values()]), axis=0)
    i, j = np.unravel_index(np.argmin(v), v.shape)
    x0 = [float(sw.D1[i]), float(sw.D2[j])]
    for var in opts.variables[2:]:
        lo, hi = opts.bounds[var]
        cur = float(params.get(NLP_VARIABLES[var]))
        x0.append(min(max(cur, lo), hi))
    return x0


def _params_at(params: Parameters, opts: NLPOptions, x: Sequence[float]) -> Parameters:
    """The parameter set with the NLP variables set to x (D1/D2 bypass the D2 < D1 rule)."""
    vals = {NLP_VARIABLES[v]: float(x[i]) for i, v in enumerate(opts.variables)
            if v not in ("D1", "D2")}
    if "n_nozzles" in vals:
        vals["jetpack.n_nozzles"] = int(round(vals["jetpack.n_nozzles"]))
    return params.override(vals) if vals else params


def _p_vector(params: Parameters, opts: NLPOptions, x: Sequence[float]) -> np.ndarray:
    p = params.vector().copy()
    names = numeric_names()
    for i, v in enumerate(opts.variables):
        p[names.index(NLP_VARIABLES[v])] = x[i]
    return p


def _box_grid(opts: NLPOptions, g: Grid, n: int) -> Grid:
    """An n × n grid over the NLP's D1 × D2 box (one point on a fixed axis), g's altitudes."""
    (lo1, hi1), (lo2, hi2) = opts.bounds["D1"], opts.bounds["D2"]
    return Grid(np.linspace(lo1, hi1, n) if hi1 > lo1 else np.array([lo1]),
                np.linspace(lo2, hi2, n) if hi2 > lo2 else np.array([lo2]),
                g.altitude_m, g.check_altitudes_m)


def size_memory(grid: Grid, opts: NLPOptions, n_constraints: int, *,
                figures: bool = False) -> float:
    """Peak bytes of :func:`size`: the sweep of its check grid (``check_grid_n`` squared, at
    every check altitude; the NLP itself is small) and, when the objective is aggregated over
    the altitudes, one more word per point and altitude."""
    fine = _box_grid(opts, grid, opts.check_grid_n)
    est = sweep_memory(fine, n_constraints, figures=figures)
    if opts.aggregate != "design":
        est += 8.0 * fine.D1.size * fine.D2.size * len(fine.altitudes)
    return est


def check_size_memory(grid: Grid, opts: NLPOptions, n_constraints: int, *,
                      figures: bool = False) -> float:
    """InputError (exit 2) naming the estimate and the limit when :func:`size` would not fit in
    memory; returns the estimate [bytes]."""
    from .resources import check_memory
    est = size_memory(grid, opts, n_constraints, figures=figures)
    check_memory(est, f"size: check {grid_label(_box_grid(opts, grid, opts.check_grid_n))}",
                 "lower nlp.check_grid_n (or n_altitudes)")
    return est


def size(params: Parameters, grid: Grid | Mapping[str, Any] | None = None,
         constraints: Sequence[Constraint] | Mapping[str, Any] | None = None,
         nlp: NLPOptions | Mapping[str, Any] | None = None, *,
         progress: bool = False) -> SizingResult:
    """Solve the continuous sizing NLP with IPOPT (CasADi).

    minimise  objective(D1, D2[, n_nozzles, L])  (default pump power at the design altitude)
    s.t.      every constraint at every check altitude (normalised, g <= 0), variable bounds.

    Returns a :class:`SizingResult`: status 'optimal' (re-checked feasible with the sweep's
    Function, compared with a fine grid), or 'infeasible' when no design in the bounds meets the
    constraints (the least-violating design, the conflicting constraints, the limit each one
    would need alone and whether a wider box admits a design). Raises :class:`SolverError` when
    IPOPT fails to converge on a problem that has feasible designs, InputError when the check
    grid would not fit in memory (:func:`size_memory`).
    """
    from .resources import memory_guard
    t0 = time.perf_counter()
    g = grid_from_spec(grid)
    cs = constraints_from_spec(constraints)
    opts = nlp_from_spec(nlp, g)
    (lo1, hi1), (lo2, hi2) = opts.bounds["D1"], opts.bounds["D2"]
    _check_areas(params, np.array([lo1, hi1]), np.array([lo2, hi2]))
    if lo2 >= hi1:
        raise InputError(f"[nlp]: D2 bounds [{lo2:g}, {hi2:g}] m lie above D1 bounds "
                         f"[{lo1:g}, {hi1:g}] m: the nozzle is fed by the hose, D2 < D1 is "
                         f"never possible in this box")
    est = check_size_memory(g, opts, len(cs))
    with memory_guard(est, "size", "lower nlp.check_grid_n (or n_altitudes)"):
        return _size(params, g, cs, opts, progress, t0)


def _size(params: Parameters, g: Grid, cs: list[Constraint], opts: NLPOptions,
          progress: bool, t0: float) -> SizingResult:
    """:func:`size` once its inputs are checked."""
    # no constraint at all is a legitimate problem: the box bounds and D2 < D1 keep it bounded
    # (the minimum then sits on the bounds and is reported as such)
    # a coarse sweep over the box for the initial guess (every variable beyond D1/D2 at its
    # current value, clipped to its bounds)
    base = params
    extra = {NLP_VARIABLES[v]: (int(round(x)) if v == "n_nozzles" else x)
             for v, x in zip(opts.variables[2:], _start_extra(opts, params))}
    base_start = params.override(extra) if extra else params
    sw0 = sweep(base_start, _box_grid(opts, g, 41), cs, progress=False)
    x0 = _start(sw0, opts, base_start, opts.objective)
    prob = _NLP(base, cs, g, opts)
    scale = max(abs(float(prob.raw_obj(x0, _p_vector(base, opts, x0)))), 1e-12)
    sol = prob.solve(x0, scale=scale)
    relaxation = None
    if sol["success"] and "n_nozzles" in opts.variables:
        sol, relaxation = _integer_nozzles(prob, sol, opts, scale)
    if not sol["success"]:
        # IPOPT's infeasibility verdict is local: if a fine grid has feasible points, restart
        # from the best one before believing it
        swf = sweep(base_start, _box_grid(opts, g, opts.check_grid_n), cs, progress=progress)
        n_feasible = int(swf.feasible.sum())
        if not n_feasible:
            return _infeasible_or_fail(base, cs, g, opts, sol, x0, t0, progress)
        x_restart = _start(swf, opts, base_start, opts.objective)
        del swf          # the grid check sweeps this grid again: not two of them in memory
        first = sol
        sol = prob.solve(x_restart, scale=scale)
        if sol["success"] and "n_nozzles" in opts.variables:
            sol, relaxation = _integer_nozzles(prob, sol, opts, scale)
        if not sol["success"]:
            raise SolverError(f"IPOPT did not converge (status {first['status']}, then "
                              f"{sol['status']} from the best of {n_feasible} "
                              f"feasible grid points): no result", sol)
    x = sol["x"]
    pr = _params_at(base, opts, x)
    margins = _margins_at(pr, cs, x[0], x[1], g.check_altitudes_m)
    worst = max(margins.values(), default=-math.inf)
    if worst > 1e-6:
        raise SolverError(f"IPOPT reported {sol['status']} but the design violates "
                          f"{max(margins, key=margins.get)} by {100 * worst:.3g} % when "
                          f"re-evaluated with the sweep Function: not reporting it", sol)
    q = evaluate(pr, x[0], x[1], g.altitude_m)
    design = {v: float(x[i]) for i, v in enumerate(opts.variables)}
    active = _active(prob, sol, opts, scale)
    sens = _sensitivities(prob, sol, opts, scale, base) if opts.sensitivities else {}
    obj_value = float(sol["f"]) * scale
    check, fine = _grid_check(pr, g, cs, opts, design, obj_value, progress)
    return SizingResult(
        status="optimal", ipopt_status=sol["status"], design=design, objective=opts.objective,
        objective_value=obj_value, quantities=q, margins=margins, active_constraints=active,
        sensitivities=sens, grid_check=check, params=pr, grid=g, constraints=cs, options=opts,
        relaxation=relaxation, iterations=sol["iter"], seconds=time.perf_counter() - t0,
        sweep=fine)


def _start_extra(opts: NLPOptions, params: Parameters) -> list[float]:
    out = []
    for var in opts.variables[2:]:
        lo, hi = opts.bounds[var]
        cur = float(params.get(NLP_VARIABLES[var]))
        out.append(min(max(cur, lo), hi))
    return out


def _integer_nozzles(prob: _NLP, sol: dict[str, Any], opts: NLPOptions, scale: float
                     ) -> tuple[dict[str, Any], dict[str, Any]]:
    """Round the relaxed nozzle count: re-solve with n fixed at each neighbouring integer."""
    k = opts.variables.index("n_nozzles")
    n_rel = float(sol["x"][k])
    relax = {"n_nozzles": n_rel, "objective_value": sol["f"] * scale, "status": sol["status"]}
    lo, hi = opts.bounds["n_nozzles"]
    best = None
    for n in sorted({math.floor(n_rel), math.ceil(n_rel)}):
        if n < lo - 1e-9 or n > hi + 1e-9 or n < 1:
            continue
        x0 = sol["x"].copy()
        x0[k] = n
        s = prob.solve(x0, bounds={"n_nozzles": (float(n), float(n))}, scale=scale)
        # ties (only n·D2² matters under the consistent convention) go to fewer nozzles
        if s["success"] and (best is None or s["f"] < best["f"] - 1e-9 * abs(best["f"])):
            best = s
    if best is None:
        fail = dict(sol)
        fail["success"] = False
        fail["status"] = "no integer nozzle count feasible near the relaxation"
        return fail, relax
    return best, relax


def _active(prob: _NLP, sol: dict[str, Any], opts: NLPOptions, scale: float
            ) -> list[dict[str, Any]]:
    """Constraints and bounds at their limit, with multipliers in objective units: the change of
    the optimum per unit relative tightening (constraints) or per unit of the variable (bounds)."""
    out = []
    for (name, side, z, k), gi, lam in zip(prob.g_info, sol["g"], sol["lam_g"]):
        if gi > -1e-6 and abs(lam) > 1e-9:
            out.append({"name": name, "side": side, "altitude_m": z, "margin": float(gi),
                        "multiplier": float(lam * scale),
                        "meaning": f"d({opts.objective})/d(relative margin); tightening the "
                                   f"limit by 1 % raises it by ~{0.01 * lam * scale:.4g}"})
    for i, v in enumerate(opts.variables):
        # CasADi: grad f + lam_x = 0 on an active bound, so d(obj*)/d(bound) = -lam_x
        lam = -float(sol["lam_x"][i]) * scale
        lo, hi = opts.bounds[v]
        x = float(sol["x"][i])
        if abs(lam) > 1e-9 and (abs(x - lo) < 1e-7 * max(1, lo) or abs(x - hi) < 1e-7 * max(1, hi)):
            # lower == upper: the variable is fixed, neither side is "the" active one
            side = "fixed" if hi - lo <= 1e-12 * max(1, abs(hi)) else \
                ("lower_bound" if abs(x - lo) <= abs(x - hi) else "upper_bound")
            out.append({"name": f"{v}_{side}",
                        "side": "bound", "value": x, "multiplier": lam,
                        "meaning": f"d({opts.objective})/d({v} bound) [{_VAR_UNITS[v]}^-1]"})
    return out


def _sensitivities(prob: _NLP, sol: dict[str, Any], opts: NLPOptions, scale: float,
                   params: Parameters) -> dict[str, dict[str, float]]:
    """d(objective*)/d(param) from IPOPT's multipliers (lam_p = ∇_p of the Lagrangian, the
    envelope theorem), and d(D1*, D2*)/d(param) by central re-solves (warm-started), for every
    numeric parameter with a non-zero effect."""
    names = numeric_names()
    p0 = sol["pp"][:len(names)]
    # CasADi's lam_p is minus the parameter gradient of the Lagrangian (checked against
    # finite-difference re-solves in tests/test_sizing.py): d(obj*)/dp = -lam_p
    lam_p = -sol["lam_p"][:len(names)] * scale
    obj = sol["f"] * scale
    skip = {NLP_VARIABLES[v] for v in opts.variables}
    out: dict[str, dict[str, float]] = {}
    for i, name in enumerate(names):
        if name in skip or abs(lam_p[i]) * max(abs(p0[i]), 1e-12) < 1e-9 * max(abs(obj), 1):
            continue
        d = {"value": float(p0[i]), "dobj_dp": float(lam_p[i]),
             "elasticity": float(lam_p[i] * p0[i] / obj) if obj else float("nan")}
        h = 1e-4 * max(abs(p0[i]), 1e-8)
        xs = []
        for sgn in (1, -1):
            pv = p0.copy()
            pv[i] += sgn * h
            s = prob.solve(sol["x"], p=pv, bounds={v: (sol["lbx"][k], sol["ubx"][k]) for k, v in
                                                   enumerate(opts.variables)}, scale=scale)
            xs.append(s["x"] if s["success"] else None)
        if xs[0] is not None and xs[1] is not None:
            for k, v in enumerate(opts.variables):
                d[f"d{v}_dp"] = float((xs[0][k] - xs[1][k]) / (2 * h))
        out[name] = d
    # limits of the constraints (the multipliers, per unit of the limit)
    nl = prob.n_lim
    lam_lim = -sol["lam_p"][len(names):len(names) + nl] * scale
    # only binding limits: an inactive one has a zero multiplier (IPOPT's is mu/slack, ~1e-6)
    binding = {info[3] for info, gi in zip(prob.g_info, sol["g"]) if info[3] >= 0 and gi > -1e-6}
    k = 0
    for c in prob.cs:
        for side in (("max",) if c.max is not None else ()) + (("min",) if c.min is not None
                                                               else ()):
            if k in binding and abs(lam_lim[k]) * (c.max if side == "max" else c.min) > \
                    1e-9 * max(abs(obj), 1):
                lim = c.max if side == "max" else c.min
                out[f"limit.{c.name}.{side}"] = {"value": float(lim),
                                                 "dobj_dp": float(lam_lim[k]),
                                                 "elasticity": float(lam_lim[k] * lim / obj)}
            k += 1
    return out


#: A grid point may beat the NLP optimum by this much (relative) before the check misses:
#: IPOPT's tolerance on a scaled objective, not a discretisation error.
GRID_CHECK_TOL = 1e-7


def grid_comparison(obj: float, best: float, what: str, name: str = "NLP",
                    hint: str = "nlp.tol too loose?") -> dict[str, Any]:
    """The optimum ``obj`` of a continuous problem (``name``) against the best point ``best`` of
    a grid of the same problem: no grid point may beat it by more than :data:`GRID_CHECK_TOL`,
    relative. The record of :func:`jetocp.checks.judge` (the value is how much the grid beats
    it) with the gap, ``agrees`` (= within tolerance) and the printed message."""
    from .checks import judge, verdict
    gap = (best - obj) / abs(obj)
    check = judge(-gap, GRID_CHECK_TOL)
    check["within_tolerance"] = agrees = bool(best >= obj * (1 - GRID_CHECK_TOL))
    msg = (f"{what}: {best:.6g} vs {name} {obj:.6g} ({100 * gap:+.4f} %): "
           + (f"the {name} optimum is not beaten" if agrees else
              f"A GRID POINT BEATS THE {name}: it stopped at a local optimum or short of one "
              f"({hint})")
           + f" ({verdict(check)}, relative)")
    return {"best_objective": best, "relative_gap": gap, "agrees": agrees,
            "tolerance": GRID_CHECK_TOL, "within_tolerance": agrees, "message": msg}


def _grid_check(params: Parameters, g: Grid, cs: Sequence[Constraint], opts: NLPOptions,
                design: Mapping[str, float], obj: float, progress: bool
                ) -> tuple[dict[str, Any], SweepResult]:
    """Sweep the D1 × D2 box on a fine grid (other variables at the optimum) and compare."""
    fine = _box_grid(opts, g, opts.check_grid_n)
    sw = sweep(params, fine, cs, progress=progress)
    feas = sw.feasible
    if opts.aggregate == "design":
        val = sw.data[opts.objective]
    else:
        # a copy of the one column: evaluate's columns are views that would keep every
        # altitude's whole set of quantities alive (size_memory counts one word per altitude)
        vals = [np.array(evaluate(params, *np.meshgrid(fine.D1, fine.D2, indexing="ij"),
                                  z)[opts.objective]) for z in fine.altitudes]
        val = np.max(vals, axis=0) if opts.aggregate == "max" else np.mean(vals, axis=0)
    n_feas = int(feas.sum())
    if n_feas:
        v = np.where(feas, val, np.inf)
        i, j = np.unravel_index(np.argmin(v), v.shape)
        d = {"grid_shape": list(fine.shape), "n_feasible": n_feas,
             "best_D1_m": float(fine.D1[i]), "best_D2_m": float(fine.D2[j]),
             **grid_comparison(obj, float(v[i, j]),
                               f"best of {n_feas} feasible points on a {fine.shape[0]}×"
                               f"{fine.shape[1]} grid")}
    else:
        d = {"grid_shape": list(fine.shape), "n_feasible": 0, "agrees": True,
             "tolerance": GRID_CHECK_TOL, "within_tolerance": None,
             "message": f"no feasible point on the {fine.shape[0]}×{fine.shape[1]} grid (the "
                        f"feasible set is thinner than the grid spacing): no comparison"}
    if not d["agrees"]:
        warnings.warn("jetocp size: " + d["message"], RuntimeWarning, stacklevel=4)
    return d, sw


def _infeasible_or_fail(params: Parameters, cs: Sequence[Constraint], g: Grid,
                        opts: NLPOptions, sol: dict[str, Any], x0: Sequence[float], t0: float,
                        progress: bool) -> SizingResult:
    """IPOPT did not converge: decide between 'no feasible design' (min-max violation > 0) and a
    solver failure (raise)."""
    mm = _NLP(params, cs, g, opts, mode="minmax")
    x0m = list(x0) + [1.0]
    s = mm.solve(x0m)
    if not s["success"]:
        raise SolverError(f"IPOPT did not converge (status {sol['status']}); the feasibility "
                          f"check also failed ({s['status']}): no result", sol)
    t = float(s["x"][-1])
    if t <= 1e-7:
        raise SolverError(f"IPOPT did not converge (status {sol['status']}, {sol['iter']} "
                          f"iterations) although feasible designs exist: no result", sol)
    x = s["x"][:-1]
    pr = _params_at(params, opts, x)
    margins = _margins_at(pr, cs, x[0], x[1], g.check_altitudes_m)
    conflicting = sorted({name for (name, side, z, k), gi, lam in
                          zip(mm.g_info, s["g"], s["lam_g"])
                          if gi > -1e-6 * max(t, 1) and lam > 1e-9})
    info: dict[str, Any] = {
        "max_violation": t,
        "least_violating": {v: float(x[i]) for i, v in enumerate(opts.variables)},
        "conflicting": conflicting,
        "violated": {k: v for k, v in margins.items() if v > 1e-9},
        "bounds_at_limit": [f"{v}_{'lower' if abs(x[i] - lo) < 1e-7 else 'upper'}"
                            for i, v in enumerate(opts.variables)
                            for lo, hi in [opts.bounds[v]]
                            if abs(x[i] - lo) < 1e-7 or abs(x[i] - hi) < 1e-7],
    }
    info["relax_limits"] = _limit_alone(params, cs, g, opts, x0)
    info["wide_box"] = _wide_box(params, cs, g, opts, x0)
    wide = replace(opts, bounds={**opts.bounds, **opts.wide_box})
    info["wide_box"]["relax_limits"] = _limit_alone(params, cs, g, wide, x0)
    q = evaluate(pr, x[0], x[1], g.altitude_m)
    return SizingResult(
        status="infeasible", ipopt_status=sol["status"],
        design={v: float(x[i]) for i, v in enumerate(opts.variables)},
        objective=opts.objective, objective_value=float(q[opts.objective]), quantities=q,
        margins=margins, active_constraints=[], sensitivities={},
        grid_check={"agrees": True, "message": "not run: no feasible design"}, params=pr,
        grid=g, constraints=list(cs), options=opts, infeasibility=info,
        iterations=sol["iter"], seconds=time.perf_counter() - t0)


def _relax(params: Parameters, cs: Sequence[Constraint], g: Grid, opts: NLPOptions,
           x0: Sequence[float], soft: Sequence[str]) -> dict[str, Any]:
    """Relax only the ``soft`` constraints, all by the same relative amount t, the others kept:
    the smallest t (min-max, exact) and the limits it means: a 'max' limit L becomes L (1 + t),
    a 'min' limit L (1 - t)."""
    mm = _NLP(params, cs, g, opts, mode="minmax", soft=soft)
    s = mm.solve(list(x0) + [1.0], t_min=-0.999)
    if not s["success"]:
        return {"admits": False, "status": s["status"],
                "message": "the other constraints cannot all be met: relaxing "
                           f"{' + '.join(soft)} does not admit a design"}
    t = float(s["x"][-1])
    d: dict[str, Any] = {"admits": True, "relative_relaxation": t,
                         "design": {v: float(s["x"][i]) for i, v in enumerate(opts.variables)},
                         "needed": {}}
    msgs = []
    for c in cs:
        if c.name not in soft:
            continue
        if c.max is not None:
            d["needed"][f"{c.name}.max"] = c.max * (1 + t)
            msgs.append(f"{c.quantity} <= {c.max * (1 + t):.6g} (now {c.max:g})")
        if c.min is not None:
            d["needed"][f"{c.name}.min"] = c.min * (1 - t)
            msgs.append(f"{c.quantity} >= {c.min * (1 - t):.6g} (now {c.min:g})")
    x = s["x"]
    d["message"] = (" and ".join(msgs) + f" would admit D1 = {x[0] * 1e3:.1f} mm, "
                    f"D2 = {x[1] * 1e3:.1f} mm, the other limits kept")
    return d


def _limit_alone(params: Parameters, cs: Sequence[Constraint], g: Grid, opts: NLPOptions,
                 x0: Sequence[float]) -> dict[str, Any]:
    """Per constraint, the limit it would need alone; per pair, the common relaxation."""
    import itertools
    out: dict[str, Any] = {"single": {}, "pairs": {}}
    for c in cs:
        out["single"][c.name] = _relax(params, cs, g, opts, x0, [c.name])
    for a, b in itertools.combinations([c.name for c in cs], 2):
        out["pairs"][f"{a}+{b}"] = _relax(params, cs, g, opts, x0, [a, b])
    return out


def _wide_box(params: Parameters, cs: Sequence[Constraint], g: Grid, opts: NLPOptions,
              x0: Sequence[float]) -> dict[str, Any]:
    """Is there a design outside the box? Re-solve with the D1/D2 bounds widened."""
    wide = {k: v for k, v in opts.wide_box.items()}
    o2 = replace(opts, bounds={**opts.bounds, **wide})
    mm = _NLP(params, cs, g, o2, mode="minmax")
    s = mm.solve(list(x0) + [1.0])
    x = s["x"][:-1]
    d = {"D1_bounds_m": list(wide["D1"]), "D2_bounds_m": list(wide["D2"]),
         "status": s["status"]}
    if not s["success"]:
        d["admits"] = None
        return d
    if s["x"][-1] > 1e-7:
        d.update(admits=False, max_violation=float(s["x"][-1]),
                 least_violating={v: float(x[i]) for i, v in enumerate(opts.variables)},
                 message="no design in the wide box either: limits must change")
        return d
    prob = _NLP(params, cs, g, o2)
    scale = max(abs(float(prob.raw_obj(x, _p_vector(params, opts, x)))), 1e-12)
    s2 = prob.solve(x, scale=scale)
    if s2["success"]:
        xs = s2["x"]
        d.update(admits=True, optimum={v: float(xs[i]) for i, v in enumerate(opts.variables)},
                 objective_value=float(s2["f"] * scale),
                 message="a wider box admits a design: D1 = "
                         f"{xs[0] * 1e3:.1f} mm, D2 = {xs[1] * 1e3:.1f} mm")
    else:
        d.update(admits=True, feasible_point={v: float(x[i]) for i, v in
                                              enumerate(opts.variables)})
    return d
