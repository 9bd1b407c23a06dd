"""Audit regressions for sizing (held-out cases beyond tests/test_sizing*.py): the take-off
altitude z = 0, `--set` on the bundled grids, single-point and 1 × N grids, no constraints at
all, min and max on one quantity, the NLP against a 600 × 600 grid and many starting points,
`jetocp show` of a sizing scenario, messages that name the file."""
from __future__ import annotations

import csv
import json
import math
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from jetocp import sizing
from tests.helpers import run_cli as run
from jetocp.errors import InputError
from jetocp.params import default, thesis
from jetocp.steady import hover_point

ROOT = Path(__file__).resolve().parent.parent
SC = ROOT / "scenarios"




# --- z = 0: hover on the surface (take-off), no lifted water -----------------------------------
@pytest.mark.parametrize("preset", [thesis, default])
@pytest.mark.parametrize("z", [0.0, 2.0, 25.0])
def test_sweep_function_equals_hover_point_at_held_out_altitudes(preset, z):
    rng = np.random.default_rng(int(z) + 7)
    for _ in range(6):
        D1 = float(rng.uniform(0.05, 0.3))
        D2 = float(rng.uniform(0.2, 0.9)) * D1
        over = {"jetpack.m_dry": float(rng.uniform(60, 130)),
                "jetpack.kappa": float(rng.uniform(1.0, 1.3)),
                "jetpack.n_nozzles": int(rng.integers(1, 5)),
                "model.friction": str(rng.choice(["fixed", "colebrook", "haaland", "blasius"]))}
        p = preset().override(over)
        q = sizing.evaluate(p, D1, D2, z)
        hp = hover_point(p.override({"jetpack.D1": D1, "jetpack.D2": D2}), z)
        for k in sizing.QUANTITIES:
            if k in hp:
                if math.isinf(hp[k]):
                    assert math.isinf(q[k]) and z == 0, k
                else:
                    assert q[k] == pytest.approx(hp[k], rel=1e-11), (k, z, over)


def test_take_off_altitude_zero_sweep_and_size():
    p = thesis()
    sw = sizing.sweep(p, {"altitude_m": 0}, progress=False)
    # at z = 0 the hover flow is the take-off flow sqrt(rho A_T g m_dry) (Eq 3.50)
    A2 = math.pi * sw.D2 ** 2 / 4
    np.testing.assert_allclose(sw.data["mass_flow_kg_s"],
                               np.broadcast_to(np.sqrt(1000 * A2 * 9.81 * 77.0), sw.grid.shape),
                               rtol=1e-13)
    assert np.isinf(sw.data["weight_ratio"]).all()
    assert sw.margins["weight_ratio"].max() == -np.inf    # a 'min' on it is always met
    r = sizing.size(p, {"altitude_m": 0}, nlp={"check_grid_n": 300})
    assert r.status == "optimal" and r.grid_check["agrees"]
    assert math.isfinite(r.objective_value)
    fine = sizing.sweep(p, sizing.Grid(np.linspace(0.08, 0.15, 300), np.linspace(0.03, 0.08, 300),
                                       0.0), progress=False)
    assert fine.data["pump_power_W"][fine.feasible].min() >= r.objective_value * (1 - 1e-9)
    # a 'max' on the weight ratio cannot hold at z = 0: no design
    r2 = sizing.size(p, {"altitude_m": 0}, {"weight_ratio": {"max": 3.0}},
                     {"check_grid_n": 60})
    assert r2.status == "infeasible" and "weight_ratio" in r2.infeasibility["conflicting"]


def test_altitude_range_from_the_surface():
    lims = {"jet_velocity": {"max": 20.0}, "hose_velocity": {"max": 10.0},
            "pump_pressure": {"max": 5e5}}
    r = sizing.size(default(), {"altitude_range_m": [0.0, 10.0]}, lims, {"check_grid_n": 150})
    ref = sizing.size(default(), {"altitude_range_m": [2.0, 10.0]}, lims, {"check_grid_n": 150})
    # every Chapter-5 quantity is monotone in z: the top of the range binds, z = 0 does not
    assert r.status == "optimal"
    assert r.objective_value == pytest.approx(ref.objective_value, rel=1e-8)
    assert 0.0 in r.grid.check_altitudes_m


def test_cli_altitude_zero_writes_maps(capsys, tmp_path):
    out = tmp_path / "z0"
    rc, text, _ = run(capsys, "sweep", SC / "sizing_thesis.toml", "--out", out,
                      "--set", "grid.altitude_m=0",
                      "--set", 'output.figures=["weight_ratio", "pump_power_W"]',
                      "--set", 'output.formats=["png"]')
    assert rc == 0 and "grid at 0 m" in text
    assert (out / "figures" / "weight_ratio.png").stat().st_size > 5000
    s = json.loads((out / "summary.json").read_text())
    assert s["thesis_choice"]["weight_ratio"] is None      # +inf: JSON null
    assert s["n_feasible"] == 33


# --- --set on the bundled grids ----------------------------------------------------------------
def test_set_grid_n_and_lists_replace_the_files_axis(capsys, tmp_path):
    # sizing_thesis.toml gives D1_min/_max/_step: D1_n (documented) and a list must replace it
    rc, text, err = run(capsys, "sweep", SC / "sizing_thesis.toml", "--out", tmp_path / "a",
                        "--no-figures", "--set", "grid.D1_n=15")
    assert rc == 0, err
    assert "15 × 6 grid" in text
    assert "figures/" not in text                    # --no-figures: not claimed written
    rows = list(csv.DictReader(open(tmp_path / "a" / "grid.csv")))
    assert sorted({float(r["D1_m"]) for r in rows}) == pytest.approx(np.linspace(0.08, 0.15, 15))
    rc, text, err = run(capsys, "sweep", SC / "sizing_thesis.toml", "--out", tmp_path / "b",
                        "--set", "grid.D1=[0.1]", "--set", 'output.figures=["pump_power_W"]')
    assert rc == 0, err
    assert "1 × 6 grid" in text and (tmp_path / "b" / "figures" / "pump_power_W.svg").exists()
    rc, text, err = run(capsys, "size", SC / "sizing_thesis.toml", "--out", tmp_path / "c",
                        "--no-figures", "--set", "grid.D1=[0.1]", "--set", "grid.D2=[0.05]")
    assert rc == 0, err
    res = json.loads((tmp_path / "c" / "result.json").read_text())
    assert res["D1_m"] == pytest.approx(0.1) and res["D2_m"] == pytest.approx(0.05)
    assert res["pump_power_W"] == pytest.approx(16666.6, abs=0.1)
    names = {a["name"] for a in res["active_constraints"]}
    assert names <= {"D1_fixed", "D2_fixed", "pump_pressure", "jet_velocity"}
    assert "D1_fixed" in names


@pytest.mark.parametrize("sets, words", [
    (["grid.D1=[0.15, 0.1, 0.08]"], ["sizing_thesis.toml", "increasing", "D1"]),
    (["grid.D1=[]"], ["sizing_thesis.toml", "empty"]),
    (["grid.D2_n=0"], ["D2_n", "[1, 100000]"]),
    (["grid.altitude_m=-0.5"], ["altitude_m", ">= 0"]),
    (["grid.foo=1"], ["sizing_thesis.toml", "foo"]),
])
def test_bad_grid_set_names_the_file_and_key(capsys, tmp_path, sets, words):
    argv = ["sweep", SC / "sizing_thesis.toml", "--out", tmp_path / "x", "--no-figures"]
    for s in sets:
        argv += ["--set", s]
    rc, _, err = run(capsys, *argv)
    assert rc == 2 and err.count("\n") == 1
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "x").exists()


def test_wrong_kind_is_named_before_its_tables(capsys, tmp_path):
    rc, _, err = run(capsys, "sweep", SC / "model1_open_loop_1d.toml", "--out", tmp_path / "x")
    assert rc == 2
    assert "model1_open_loop_1d.toml" in err and "kind = 'simulate'" in err


# --- constraints: none at all; min and max on one quantity ---------------------------------------
def test_no_constraints_is_the_box_minimum(capsys, tmp_path):
    r = sizing.size(thesis(), None, {"defaults": "none"}, {"check_grid_n": 200})
    sw = sizing.sweep(thesis(), sizing.Grid(np.linspace(0.08, 0.15, 200),
                                            np.linspace(0.03, 0.08, 200)), [], progress=False)
    D1, D2 = np.meshgrid(sw.D1, sw.D2, indexing="ij")
    # without constraints only the geometry D2 < D1 excludes points (here the (80, 80) corner)
    assert np.array_equal(sw.feasible, D2 < D1 * (1 - 1e-6))
    assert set(sw.violated()[0, -1]) == {"geometry_D2_below_D1"}
    assert r.status == "optimal"
    assert r.objective_value == pytest.approx(sw.data["pump_power_W"][sw.feasible].min(),
                                              rel=1e-9)
    assert {a["name"] for a in r.active_constraints} == {"D1_lower_bound", "D2_lower_bound"}
    f = tmp_path / "none.toml"
    f.write_text('kind = "sweep"\npreset = "thesis"\n[constraints]\ndefaults = "none"\n')
    rc, text, err = run(capsys, "sweep", f, "--out", tmp_path / "o", "--no-figures")
    assert rc == 0, err
    assert "47 of 48 grid points" in text and "1 grid point has D2 >= D1" in text
    rc, text, err = run(capsys, "size", f, "--out", tmp_path / "s", "--no-figures")
    assert rc == 0, err


def test_min_and_max_on_one_quantity_band():
    band = {"jet_velocity": {"min": 14.0, "max": 14.5}}
    r = sizing.size(thesis(), None, band, {"check_grid_n": 300})
    assert r.status == "optimal"
    vj = r.quantities["jet_velocity_m_s"]
    assert 14.0 * (1 - 1e-7) <= vj <= 14.5 * (1 + 1e-7)
    sw = sizing.sweep(thesis(), sizing.Grid(np.linspace(0.08, 0.15, 300),
                                            np.linspace(0.03, 0.08, 300)), band, progress=False)
    assert sw.data["pump_power_W"][sw.feasible].min() >= r.objective_value * (1 - 1e-9)
    # an equality written as min = max is accepted and met
    r2 = sizing.size(thesis(), None, {"jet_velocity": {"min": 14.0, "max": 14.0}},
                     {"check_grid_n": 40, "sensitivities": False})
    assert r2.status == "optimal"
    assert r2.quantities["jet_velocity_m_s"] == pytest.approx(14.0, rel=1e-6)


# --- the NLP optimum against a 600 × 600 grid and 12 starting points -----------------------------
CASES = [
    (thesis(), {}, None),
    (thesis().override({"jetpack.m_dry": 120}), {}, None),
    (thesis().override({"jetpack.kappa": 1.25, "model.friction": "colebrook"}), {}, None),
    (thesis(), {"altitude_m": 25.0},
     {"jet_velocity": {"max": 25}, "hose_velocity": {"max": 12}, "pump_pressure": {"max": 8e5}}),
    (default().override({"jetpack.n_nozzles": 4, "model.friction": "haaland"}), {},
     {"jet_velocity": {"max": 22}, "hose_velocity": {"max": 11}, "pump_pressure": {"max": 6e5}}),
    (thesis(), {}, {"reynolds": {"min": 8e5}, "pump_pressure": {"enabled": False}}),
]


@pytest.mark.parametrize("p, grid, cons", CASES)
def test_nlp_is_global_over_the_box(p, grid, cons):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)      # a "grid beats NLP" warning fails
        r = sizing.size(p, grid, cons, {"check_grid_n": 600, "sensitivities": False})
    assert r.status == "optimal" and r.grid_check["agrees"]
    assert r.grid_check["grid_shape"] == [600, 600]
    assert r.grid_check["best_objective"] >= r.objective_value * (1 - 1e-9)
    # independently: IPOPT from 12 starts over the box never finds a better feasible design
    g = sizing.grid_from_spec(grid)
    cs = sizing.constraints_from_spec(cons)
    prob = sizing._NLP(p, cs, g, sizing.nlp_from_spec({}, g))
    for d1 in (0.08, 0.10, 0.12, 0.15):
        for d2 in (0.03, 0.05, 0.07):
            s = prob.solve([d1, d2], scale=r.objective_value)
            if not s["success"]:
                continue
            q = sizing.evaluate(p, s["x"][0], s["x"][1], g.altitude_m)
            if all(m <= 1e-7 for c in cs for m in c.margins(q[c.quantity])):
                assert s["f"] * r.objective_value >= r.objective_value * (1 - 1e-7)


# --- jetocp show of a sizing scenario: defaults filled, table --set applied, still loadable ------
def test_show_sizing_scenario_resolves_tables(capsys, tmp_path):
    rc, text, err = run(capsys, "show", "sizing_altitude_range", "--set", "grid.D1_n=3",
                        "--set", "constraints.reynolds.enabled=false",
                        "--set", "jetpack.m_dry=90")
    assert rc == 0, err
    doc = tomllib.loads("\n".join(line.split("  #")[0] for line in text.splitlines()
                                  if not line.startswith("#")))
    assert doc["grid"]["D1_n"] == 3 and "D1_step" not in doc["grid"]
    assert "reynolds" not in doc["constraints"] and doc["constraints"]["defaults"] == "none"
    assert doc["constraints"]["jet_velocity"]["max"] == 20.0
    assert doc["nlp"]["n_nozzles_bounds"] == [1, 4] and doc["nlp"]["check_grid_n"] == 300
    assert doc["params"]["jetpack"]["m_dry"] == 90
    # what show prints is a scenario that loads to the same configuration
    f = tmp_path / "shown.toml"
    f.write_text("\n".join(line.split("  #")[0] for line in text.splitlines()
                           if not line.startswith("#")))
    from jetocp.commands.sweep import load
    a, b = load(str(f)), load(str(SC / "sizing_altitude_range.toml"),
                              ["grid.D1_n=3", "constraints.reynolds.enabled=false",
                               "jetpack.m_dry=90"])
    np.testing.assert_array_equal(a["grid"].D1, b["grid"].D1)
    assert a["grid"].check_altitudes_m == b["grid"].check_altitudes_m
    assert a["constraints"] == b["constraints"] and a["nlp"] == b["nlp"]
    assert np.array_equal(a["scenario"].params.vector(), b["scenario"].params.vector())


# --- [nlp] bounds that admit no design are bad input, not a solver failure -----------------------
@pytest.mark.parametrize("nlp, words", [
    ({"variables": ["D1", "D2", "L"], "L_bounds_m": [1.0, 5.0]}, ["L_bounds_m", "hover altitude"]),
    ({"variables": ["D1", "D2", "n_nozzles"], "n_nozzles_bounds": [2.5, 2.7]},
     ["n_nozzles_bounds", "whole number"]),
    ({"D1_bounds_m": [0.05, 0.08], "D2_bounds_m": [0.09, 0.12]}, ["D2 bounds", "D1"]),
])
def test_nlp_bounds_without_any_design_are_bad_input(nlp, words):
    with pytest.raises(InputError) as e:
        sizing.size(thesis(), None, None, nlp)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_weight_ratio_objective_at_the_surface_is_bad_input():
    with pytest.raises(InputError, match=r"\+inf at z = 0"):
        sizing.size(thesis(), {"altitude_m": 0}, None, {"objective": "weight_ratio"})


def test_limit_sensitivities_only_for_binding_limits():
    lims = {"jet_velocity": {"max": 20.0}, "hose_velocity": {"max": 10.0},
            "pump_pressure": {"max": 5e5}}
    r = sizing.size(default(), {"altitude_range_m": [2.0, 10.0]}, lims,
                    {"variables": ["D1", "D2", "n_nozzles", "L"], "L_bounds_m": [12.0, 30.0],
                     "check_grid_n": 50})
    active = {a["name"] for a in r.active_constraints if a["side"] in ("max", "min")}
    limits = {k.split(".")[1] for k in r.sensitivities if k.startswith("limit.")}
    assert limits == active == {"pump_pressure"}
    # the binding one is d(P*)/d(limit): a finite-difference re-solve agrees
    d = r.sensitivities["limit.pump_pressure.max"]
    h = 50.0
    vals = [sizing.size(default(), {"altitude_range_m": [2.0, 10.0]},
                        {**lims, "pump_pressure": {"max": 5e5 + s * h}},
                        {"variables": ["D1", "D2", "n_nozzles", "L"], "L_bounds_m": [12.0, 30.0],
                         "check_grid_n": 20, "sensitivities": False}).objective_value
            for s in (1, -1)]
    assert d["dobj_dp"] == pytest.approx((vals[0] - vals[1]) / (2 * h), rel=1e-4)


def test_message_names_a_non_default_objective_and_short_hose_note(capsys, tmp_path):
    r = sizing.size(thesis(), None, None, {"objective": "mass_flow_kg_s", "check_grid_n": 40,
                                           "sensitivities": False})
    assert "objective mass_flow_kg_s = " in r.message()
    rc, text, _ = run(capsys, "sweep", SC / "sizing_thesis.toml", "--out", tmp_path / "z25",
                      "--no-figures", "--set", "grid.altitude_m=25")
    assert rc == 0 and "hydraulics.L = 15 m is shorter than the hover altitude 25 m" in text


def test_grid_of_only_d2_above_d1_sweeps_but_does_not_size(capsys, tmp_path):
    f = tmp_path / "geo.toml"
    f.write_text('kind = "sweep"\npreset = "thesis"\n[grid]\nD1 = [0.05, 0.06]\nD2 = [0.07, 0.08]\n')
    rc, text, err = run(capsys, "sweep", f, "--out", tmp_path / "o",
                        "--set", 'output.figures=["pump_power_W"]', "--set", 'output.formats=["png"]')
    assert rc == 0, err
    assert "NO grid point" in text and "geometry_D2_below_D1 4" in text and "not run" in text
    assert (tmp_path / "o" / "figures" / "pump_power_W.png").exists()
    rc, _, err = run(capsys, "size", f, "--out", tmp_path / "s")
    assert rc == 2 and "D2 bounds" in err and not (tmp_path / "s").exists()


def test_sweep_states_where_the_prose_differs_from_appendix_b(capsys, tmp_path):
    from tests.test_sizing import appendix_b
    ref = appendix_b([0.10], [0.05])
    p_abs, power = ref["P"][0, 0] + 101325, ref["POW"][0, 0] * 1e3      # the code's numbers
    rc, text, _ = run(capsys, "sweep", SC / "sizing_thesis.toml", "--out", tmp_path / "t",
                      "--no-figures")
    assert rc == 0
    assert (f"p_abs 3.82 bar vs {p_abs / 1e5:.3f} bar ({100 * (3.82e5 / p_abs - 1):+.1f} %)"
            in text)
    assert f"18.1 kW vs {power / 1e3:.3f} kW ({100 * (18.1e3 / power - 1):+.1f} %)" in text
    d = json.loads((tmp_path / "t" / "summary.json").read_text())["dissertation_prose"]
    assert d["pump_pressure_abs_Pa"]["formulas"] == pytest.approx(p_abs, rel=1e-12)
    assert d["pump_power_W"]["prose_minus_formulas_percent"] == pytest.approx(
        100 * (18.1e3 / power - 1), rel=1e-9)
    assert d["reynolds"]["formulas"] == pytest.approx(ref["RE"][0, 0], rel=1e-12)


def test_table_6_1_areas_cannot_be_swept(capsys, tmp_path):
    # Table 6.1's rounded areas are constants: a sweep over D1 × D2 would be meaningless
    p = thesis().override({"model.areas": "table_6_1"})
    with pytest.raises(InputError, match="table_6_1"):
        sizing.sweep(p, progress=False)
    with pytest.raises(InputError, match="table_6_1"):
        sizing.size(p)
    one = {"D1": [0.1], "D2": [0.05]}
    sw = sizing.sweep(p, one, progress=False)
    # A2 = 0.002 m^2 (one nozzle, thesis thrust area): mdot = sqrt(rho A2 g m), m with A1 0.0079
    m = 77 + 1.1 * 1000 * 0.0079 * 10
    assert sw.data["mass_flow_kg_s"][0, 0] == pytest.approx(math.sqrt(1000 * 0.002 * 9.81 * m),
                                                            rel=1e-13)
    rc, _, err = run(capsys, "sweep", SC / "sizing_thesis.toml", "--out", tmp_path / "x",
                     "--no-figures", "--set", "model.areas=table_6_1")
    assert rc == 2 and "model.areas = 'table_6_1'" in err
