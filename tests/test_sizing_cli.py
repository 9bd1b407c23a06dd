"""`jetocp sweep` / `jetocp size`: files, columns, exit codes (0 ok, 2 bad input, 3 infeasible or
IPOPT failure), the bundled scenarios."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from tests.helpers import run_cli as run

ROOT = Path(__file__).resolve().parent.parent
SC = ROOT / "scenarios"




def test_sweep_thesis_writes_grid_summary_figures(capsys, tmp_path):
    out = tmp_path / "thesis"
    rc, text, _ = run(capsys, "sweep", SC / "sizing_thesis.toml", "--out", out)
    assert rc == 0
    assert "5 of 48 grid points" in text and "meets every constraint" in text
    rows = list(csv.DictReader(open(out / "grid.csv")))
    assert len(rows) == 48
    cols = list(rows[0])
    assert cols[:2] == ["D1_m", "D2_m"] and cols[-2:] == ["feasible", "violated"]
    for c in ("mass_flow_kg_s", "jet_velocity_m_s", "hose_velocity_m_s", "reynolds",
              "thrust_appB_N", "head_loss_m", "thrust_appB_to_dry_weight", "pump_head_m",
              "pump_pressure_gauge_Pa", "pump_pressure_abs_Pa", "pump_power_W",
              "flow_rate_m3_s", "weight_ratio", "motor_power_W"):
        assert c in cols
    row = [r for r in rows if float(r["D1_m"]) == pytest.approx(0.10)
           and float(r["D2_m"]) == pytest.approx(0.05)][0]
    assert row["feasible"] == "True" and row["violated"] == ""
    assert float(row["jet_velocity_m_s"]) == pytest.approx(14.2859, abs=1e-4)
    bad = [r for r in rows if r["feasible"] == "False"]
    assert all(r["violated"] for r in bad) and len(bad) == 43
    s = json.loads((out / "summary.json").read_text())
    assert s["n_feasible"] == 5 and s["any_feasible"] is True
    assert s["nlp"]["status"] == "optimal"
    figs = out / "figures"
    for q in ("jet_velocity_m_s", "hose_velocity_m_s", "weight_N", "pump_pressure_abs_Pa",
              "reynolds", "pump_power_W"):        # Fig 5.2-5.7
        assert (figs / f"{q}.png").stat().st_size > 10_000
        assert (figs / f"{q}.svg").read_text().startswith("<?xml")


def test_sweep_without_feasible_point_still_writes_maps(capsys, tmp_path):
    out = tmp_path / "default"
    rc, text, _ = run(capsys, "sweep", SC / "sizing.toml", "--out", out,
                      "--set", "output.figures=[\"pump_power_W\"]")
    assert rc == 0 and "NO grid point meets every constraint" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["any_feasible"] is False and s["n_feasible"] == 0
    assert (out / "figures" / "pump_power_W.png").exists()
    assert (out / "figures" / "pump_power_W.svg").exists()


def test_size_thesis_result(capsys, tmp_path):
    out = tmp_path / "size"
    rc, text, _ = run(capsys, "size", SC / "sizing_thesis.toml", "--out", out, "--no-figures")
    assert rc == 0 and "not beaten" in text
    r = json.loads((out / "result.json").read_text())
    assert r["status"] == "optimal" and r["ipopt_status"] == "Solve_Succeeded"
    assert r["D1_m"] == pytest.approx(0.10201, abs=1e-4)
    assert r["D2_m"] == pytest.approx(0.04813, abs=1e-4)
    assert r["pump_power_W"] == pytest.approx(16300, rel=1e-3)
    assert {a["name"] for a in r["active_constraints"]} == {"jet_velocity", "pump_pressure"}
    assert all(a["multiplier"] > 0 for a in r["active_constraints"])
    assert "hydraulics.f" in r["sensitivities"]


def test_size_infeasible_exit_3_with_least_violating(capsys, tmp_path):
    out = tmp_path / "inf"
    rc, text, _ = run(capsys, "size", SC / "sizing.toml", "--out", out,
                      "--set", "nlp.check_grid_n=50")
    assert rc == 3 and "NO design meets the constraints" in text
    r = json.loads((out / "result.json").read_text())
    assert r["status"] == "infeasible"
    assert "jet_velocity" in r["infeasibility"]["conflicting"]
    assert r["D1_m"] == pytest.approx(0.15, abs=1e-6)     # least-violating: largest hose


def test_size_not_converged_exit_3_no_result(capsys, tmp_path):
    out = tmp_path / "nc"
    rc, _, err = run(capsys, "size", SC / "sizing_thesis.toml", "--out", out,
                     "--set", "nlp.max_iter=1", "--set", "nlp.check_grid_n=30")
    assert rc == 3 and "Maximum_Iterations_Exceeded" in err
    assert not out.exists()


def test_set_edits_limits(capsys, tmp_path):
    out = tmp_path / "edit"
    rc, text, _ = run(capsys, "sweep", SC / "sizing.toml", "--out", out, "--no-figures",
                      "--set", "constraints.jet_velocity.max=25",
                      "--set", "constraints.hose_velocity.enabled=false",
                      "--set", "constraints.pump_pressure.max=7e5")
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["any_feasible"] and [c["name"] for c in s["constraints"]] == \
        ["jet_velocity", "weight_ratio", "pump_pressure", "reynolds"]


@pytest.mark.parametrize("cmd", ["sweep", "size"])
@pytest.mark.parametrize("sets, words", [
    (["constraints.foo.quantity=\"jet_speed\"", "constraints.foo.max=3"], ["jet_speed", "unknown"]),
    (["constraints.jet_velocity.max=-15"], ["jet_velocity", "wrong sign"]),
    (["grid.D1_max=0.05"], ["inverted"]),
    (["grid.D1_step=0"], ["D1_step", "> 0"]),
    (["grid.D2_min=0.09"], ["D2_max", "inverted"]),
    (["grid.altitude_m=-1"], ["altitude_m"]),
    (["nlp.variables=[\"D1\",\"D3\"]"], ["D3", "unknown"]),
    (["nlp.D1_bounds_m=[0.2, 0.1]"], ["inverted"]),
    (["nlp.objective=\"power\""], ["power", "unknown"]),
    (["output.figures=[\"nope\"]"], ["nope"]),
    (["jetpack.kappa=2"], ["jetpack.kappa"]),
])
def test_bad_input_exit_2(capsys, tmp_path, cmd, sets, words):
    argv = [cmd, SC / "sizing_thesis.toml", "--out", tmp_path / "x", "--no-figures"]
    for s in sets:
        argv += ["--set", s]
    rc, _, err = run(capsys, *argv)
    assert rc == 2, err
    assert err.strip().count("\n") == 0
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "x").exists()


def test_wrong_kind_is_bad_input(capsys, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('kind = "simulate"\npreset = "thesis"\n')
    rc, _, err = run(capsys, "sweep", f, "--out", tmp_path / "o")
    assert rc == 2 and "kind" in err


@pytest.mark.parametrize("grid, words", [
    ("D1 = []\n", ["D1 = []", "empty"]),
    ("D1 = [0.1, 0.12]\nD2_min = 0.03\nD2_max = 0.05\nD2_n = 0\n", ["D2_n", "[1, 100000]"]),
])
def test_empty_grid_is_bad_input(capsys, tmp_path, grid, words):
    f = tmp_path / "s.toml"
    f.write_text('kind = "sweep"\npreset = "thesis"\n[grid]\n' + grid)
    rc, _, err = run(capsys, "sweep", f, "--out", tmp_path / "o")
    assert rc == 2
    for w in words:
        assert w in err, (w, err)


def test_library_sweep_on_a_scenario_equals_the_command(capsys, tmp_path):
    """jetocp.sweep(path) reads the scenario as `jetocp sweep` does: the same grid.csv numbers,
    bit for bit, from the file path and from the bundled name (with --set items as overrides)."""
    import jetocp
    out = tmp_path / "s"
    ov = ["grid.D1_n=9", "jetpack.m_dry=90"]
    rc, _, _ = run(capsys, "sweep", SC / "sizing_thesis.toml", "--out", out, "--no-figures",
                   *[a for kv in ov for a in ("--set", kv)])
    assert rc == 0
    rows = list(csv.DictReader(open(out / "grid.csv")))
    for source in (SC / "sizing_thesis.toml", "sizing_thesis"):
        cols = jetocp.sweep(source, overrides=ov, progress=False).columns()
        assert len(rows) == cols["D1_m"].size == 9 * 6
        for name, col in cols.items():
            if name == "violated":
                assert [r[name] for r in rows] == list(col)
            elif name == "feasible":
                assert [r[name] for r in rows] == [str(bool(v)) for v in col]
            else:
                assert [float(r[name]) for r in rows] == col.tolist(), name


def test_library_size_on_a_scenario_equals_the_command(capsys, tmp_path):
    """jetocp.size(path) solves what `jetocp size` solves: the same result.json numbers."""
    import jetocp
    out = tmp_path / "z"
    rc, _, _ = run(capsys, "size", SC / "sizing_relaxed.toml", "--out", out, "--no-figures")
    assert rc == 0
    cli = json.loads((out / "result.json").read_text())
    lib = jetocp.size(SC / "sizing_relaxed.toml").summary()
    for k in ("status", "D1_m", "D2_m", "pump_power_W", "objective_value", "quantities",
              "margins", "active_constraints", "sensitivities", "iterations"):
        assert lib[k] == cli[k], k
    assert lib["grid_check"]["message"] == cli["grid_check"]["message"]
    # Parameters as before: the scenario's own specs passed explicitly give the same optimum
    cfg = jetocp.sizing.load_sizing_scenario(SC / "sizing_relaxed.toml")
    again = jetocp.size(cfg.params, cfg.grid, cfg.constraints, cfg.nlp)
    assert again.design == jetocp.size(cfg).design
