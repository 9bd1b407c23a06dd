"""Step-response metrics per signal, like MATLAB's ``stepinfo``.

Definitions (y0 = initial value, yf = steady-state value, Δ = yf − y0):
- peak: max |y| sample (the signed value is reported), time to peak;
- overshoot % = 100 (max(y) − yf)/Δ for Δ > 0 (mirrored for Δ < 0), undershoot likewise;
- rise time: first crossing of y0 + 0.9 Δ minus first crossing of y0 + 0.1 Δ;
- settling time: last time |y − yf| exceeds 2 % of |Δ| (of |yf| when Δ = 0), i.e. the time after
  which the signal stays in the band;
- steady-state value yf: the last sample unless given; steady-state error = reference − yf.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["stepinfo", "crossing_time"]


def crossing_time(t: np.ndarray, y: np.ndarray, level: float, rising: bool = True) -> float:
    """First time y crosses ``level`` (linear interpolation between samples); NaN if never."""
    s = (y >= level) if rising else (y <= level)
    idx = np.flatnonzero(s)
    if idx.size == 0:
        return math.nan
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    frac = 0.0 if y1 == y0 else (level - y0) / (y1 - y0)
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def stepinfo(t: Any, y: Any, y_final: float | None = None, y_init: float | None = None,
             reference: float | None = None, settling: float = 0.02,
             rise: tuple[float, float] = (0.1, 0.9)) -> dict[str, float]:
    """Metrics of one signal (see module docstring). Times in the unit of ``t`` (s)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    yf = float(y[-1]) if y_final is None else float(y_final)
    y0 = float(y[0]) if y_init is None else float(y_init)
    d = yf - y0
    k_max, k_min = int(np.argmax(y)), int(np.argmin(y))
    k_abs = int(np.argmax(np.abs(y)))
    out: dict[str, float] = {
        "initial": y0, "final": yf, "max": float(y[k_max]), "t_max": float(t[k_max]),
        "min": float(y[k_min]), "t_min": float(t[k_min]),
        "peak": float(y[k_abs]), "t_peak": float(t[k_abs]),
    }
    if d != 0:
        hi = (y.max() - yf) / d if d > 0 else (yf - y.min()) / -d
        lo = (y0 - y.min()) / d if d > 0 else (y.max() - y0) / -d
        out["overshoot_pct"] = max(0.0, 100 * float(hi))
        out["undershoot_pct"] = max(0.0, 100 * float(lo))
        t_lo = crossing_time(t, y, y0 + rise[0] * d, rising=d > 0)
        t_hi = crossing_time(t, y, y0 + rise[1] * d, rising=d > 0)
        out["rise_time"] = t_hi - t_lo
        band = settling * abs(d)
    else:
        out["overshoot_pct"] = out["undershoot_pct"] = 0.0
        out["rise_time"] = math.nan
        band = settling * abs(yf)
    outside = np.flatnonzero(np.abs(y - yf) > band)
    if outside.size == 0:
        out["settling_time"] = float(t[0])
    elif outside[-1] == len(y) - 1:
        out["settling_time"] = math.nan  # never settles within the horizon
    else:
        out["settling_time"] = float(t[outside[-1] + 1])
    if reference is not None:
        out["reference"] = float(reference)
        out["steady_state_error"] = float(reference) - yf
    return out
