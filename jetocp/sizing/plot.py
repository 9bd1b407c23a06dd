"""The contour maps of a sweep (Fig 5.2-5.7)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import InputError
from ..scenario import closest
from .quantities import QUANTITIES, THESIS_CHOICE, _QNAMES
from .spec import Grid

#: Bytes of a contour map: matplotlib's copies of the drawn grid (measured: ~430 B per point,
#: tracemalloc), drawn on at most _PLOT_MAX_AXIS points per axis (see SweepResult.plot).
_PLOT_BYTES_PER_POINT = 450
_PLOT_MAX_AXIS = 800
_PLOT_RESAMPLE = 161

#: Fig 5.2-5.7 and the other Appendix-B maps.
_PLOT_DEFAULT = ("jet_velocity_m_s", "hose_velocity_m_s", "weight_N", "weight_ratio",
                 "pump_pressure_abs_Pa", "reynolds", "pump_power_W", "mass_flow_kg_s",
                 "thrust_appB_N", "head_loss_m", "thrust_appB_to_dry_weight", "flow_rate_m3_s",
                 "pump_head_m", "motor_power_W")


def plot_sweep(res: Any, out_dir: str | Path | None = None, quantities: Iterable[str] | None = None,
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
        b = res.best()
        optimum = (b["D1_m"], b["D2_m"]) if b else None
        optimum_label = "best grid point"
    view = res
    if min(res.grid.shape) >= 2 and min(res.grid.shape) < resample:
        g = res.grid
        from .sweep import sweep   # the resampled map (sweep imports this module)
        view = sweep(res.params, Grid(np.linspace(g.D1[0], g.D1[-1], resample),
                                       np.linspace(g.D2[0], g.D2[-1], resample),
                                       g.altitude_m, g.check_altitudes_m),
                     res.constraints, progress=False, tol=res.tol)
    elif max(res.grid.shape) > _PLOT_MAX_AXIS:
        view = res._thinned(_PLOT_MAX_AXIS)
    out: list[Any] = []
    X, Y = np.meshgrid(view.D1 * 1e3, view.D2 * 1e3, indexing="ij")
    # infinite margins (the weight ratio at z = 0) are clipped so contours stay drawable
    margins = {k: np.nan_to_num(m, nan=1e6, posinf=1e6, neginf=-1e6)
               for k, m in view.margins.items()}
    worst = np.max(np.stack(list(margins.values())), axis=0) if margins else \
        np.full(view.grid.shape, -1.0)
    can_contour = min(view.grid.shape) >= 2
    none_ok = not res.feasible.any()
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
            gx, gy = np.meshgrid(res.D1 * 1e3, res.D2 * 1e3, indexing="ij")
            ax.plot(gx.reshape(-1), gy.reshape(-1), ".", color="0.85", ms=2,
                    label="grid points") if res.grid.D1.size * res.grid.D2.size <= 5000 \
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
        ax.set_title(f"{desc} ({ref})\n{res.params.name} preset, hover at "
                     f"{res.grid.altitude_m:g} m; hatched: infeasible{feas_txt}", fontsize=9)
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
