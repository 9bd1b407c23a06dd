"""`jetocp optimise`: outputs, --set on every scenario field, exit codes 2 (bad input) and 3
(solver failure, no result written), the comparison with the PID take-off."""
import csv
import json
from pathlib import Path

import pytest

from jetocp.cli import main
from jetocp.commands.optimise import load

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
OPT_SCENARIOS = sorted(p.name for pat in ("takeoff*.toml", "transition*.toml", "codesign*.toml")
                       for p in SCEN.glob(pat))


def test_canonical_via_cli_with_pid_comparison(tmp_path, capsys):
    out = tmp_path / "res"
    rc = main(["optimise", str(SCEN / "takeoff_min_energy.toml"), "--out", str(out),
               "--set", "transcription.N=40"])
    assert rc == 0
    r = json.loads((out / "result.json").read_text())
    for k in ("status", "energy_J", "final_time_s", "peak_mass_flow_kg_s", "peak_power_W",
              "iterations", "solve_time_s", "resim_final_error"):
        assert k in r, k
    assert r["status"] == "Solve_Succeeded" and r["preset"] == "thesis"
    assert r["transcription"]["N"] == 40
    assert r["resim_final_error"] < 1e-3
    assert r["verification"]["mesh"]["N"] == [20, 40]
    c = r["comparison"]
    assert c["pid"]["settled"]
    # the optimum beats the feedback take-off in energy, both free-time and at equal duration
    assert c["optimal"]["energy_J"] < c["optimal_same_time"]["energy_J"] < c["pid"]["energy_J"]
    assert c["saving_pct"] > 0 and c["saving_same_time_pct"] > 0
    assert c["optimal_same_time"]["time_s"] == pytest.approx(c["pid"]["time_s"], rel=1e-9)
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 41
    assert float(rows[-1]["z_m"]) == pytest.approx(10.0, abs=1e-8)
    assert float(rows[0]["mdot_kg_s"]) == pytest.approx(38.5119, abs=1e-3)
    assert (out / "comparison.png").stat().st_size > 1000
    assert "saved" in capsys.readouterr().out


def test_set_reaches_scenario_fields_and_parameters(tmp_path):
    out = tmp_path / "r"
    rc = main(["optimise", str(SCEN / "takeoff_min_energy_default.toml"), "--out", str(out),
               "--no-figures", "--set", "ocp.z_f_m=5", "--set", "transcription.N=30",
               "--set", "jetpack.m_dry=90", "--set", "verification.mesh_check=false"])
    assert rc == 0
    r = json.loads((out / "result.json").read_text())
    assert r["ocp"]["z_f"] == 5.0 and r["transcription"]["N"] == 30
    assert "mesh" not in r["verification"]


def test_non_converged_exits_3_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["optimise", str(SCEN / "takeoff_min_energy_default.toml"), "--out", str(out),
               "--set", "transcription.max_iter=3", "--set", "transcription.N=20"])
    assert rc == 3
    assert not out.exists()
    assert "Maximum_Iterations_Exceeded" in capsys.readouterr().err


@pytest.mark.parametrize("sets, words", [
    (["ocp.z_final_m=3"], ["unknown key 'z_final_m'", "z_f_m"]),
    (["ocp.mdot_max_kg_s=50"], ["unreachable", "mdot_max_kg_s"]),
    (["ocp.T_min_s=30", "ocp.T_max_s=20"], ["T range is empty"]),
    (["transcription.N=1"], ["N = 1"]),
    (["transcription.method=spectral"], ["method", "collocation"]),
    (["ocp.minimise=fuel"], ["minimise", "energy"]),
    (["jetpack.m_dryy=3"], ["m_dry"]),
], ids=["typo", "unreachable", "T-empty", "N", "method", "objective", "param-typo"])
def test_bad_problems_exit_2_with_the_reason(tmp_path, capsys, sets, words):
    args = ["optimise", str(SCEN / "takeoff_min_energy_default.toml"), "--out",
            str(tmp_path / "r")]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert "Traceback" not in err


@pytest.mark.parametrize("name", OPT_SCENARIOS)
def test_bundled_optimise_scenarios_load(name):
    cfg = load(str(SCEN / name))
    assert cfg["scenario"].kind == "optimise" and cfg["scenario"].description
    if "compare" in name or name == "takeoff_min_energy.toml":
        assert cfg["compare"]["path"].is_file()


def test_codesign_cli_reports_sizes_and_grid(tmp_path):
    out = tmp_path / "cd"
    rc = main(["optimise", str(SCEN / "codesign_takeoff.toml"), "--out", str(out), "--no-figures",
               "--set", "transcription.N=30", "--set", "codesign.grid_D1=4",
               "--set", "codesign.grid_D2=4", "--set", "verification.mesh_check=false"])
    assert rc == 0
    r = json.loads((out / "result.json").read_text())
    d, g = r["design"], r["codesign_grid"]
    assert 0.08 <= d["D1_m"] <= 0.15 and 0.03 <= d["D2_m"] <= 0.08
    assert g["best"] is not None
    # the continuous co-design is at least as good as every feasible grid point
    solved = [row for row in g["rows"] if row.get("status") == "Solve_Succeeded"]
    assert solved
    assert all(r["objective"] <= row["objective"] * (1 + 1e-7) for row in solved)


def test_initial_guess_from_the_pid_simulation_reaches_the_same_optimum(tmp_path):
    res = {}
    for guess in ("smooth", "simulation"):
        out = tmp_path / guess
        assert main(["optimise", str(SCEN / "takeoff_min_energy.toml"), "--out", str(out),
                     "--no-figures", "--set", "transcription.N=40", "--set", f"ocp.guess={guess}",
                     "--set", "verification.mesh_check=false"]) == 0
        res[guess] = json.loads((out / "result.json").read_text())
    assert res["simulation"]["energy_J"] == pytest.approx(res["smooth"]["energy_J"], rel=1e-6)
    assert res["simulation"]["ocp"]["guess"] == "simulation"


def test_preset_can_be_switched_with_set(tmp_path):
    out = tmp_path / "d"
    assert main(["optimise", str(SCEN / "takeoff_min_time.toml"), "--out", str(out),
                 "--no-figures", "--set", "preset=default", "--set", "transcription.N=30",
                 "--set", "verification.mesh_check=false"]) == 0
    r = json.loads((out / "result.json").read_text())
    assert r["preset"] == "default"


@pytest.mark.parametrize("sets, z_f, preset", [
    (["ocp.z_f_m=5"], 5.0, "thesis"),
    (["preset=default"], 10.0, "default"),
], ids=["altitude", "preset"])
def test_pid_comparison_flies_the_same_start_end_and_plant(tmp_path, sets, z_f, preset):
    """--set ocp.z_f_m / preset used to leave the PID run flying to its file's 10 m on its
    file's preset, so the 'saving' compared different problems (default preset: 47.6 % instead
    of 68.3 %)."""
    from jetocp.ocp import optimise
    from jetocp.steady import hover_mdot
    r = optimise(str(SCEN / "takeoff_min_energy.toml"),
                 sets + ["transcription.N=30", "verification.mesh_check=false"])
    c, sim = r.extras["comparison"], r.extras["_sim"]
    assert sim.scenario.params.name == preset == r.params.name
    assert c["pid"]["settled"]
    assert c["pid"]["final_z_m"] == pytest.approx(z_f, rel=0.02)
    # the PID holds the same hover at the end: its flow is the hover flow of this plant at z_f
    assert sim.signals["mdot_kg_s"][-1] == pytest.approx(hover_mdot(r.params, z_f), rel=1e-3)
    assert 0 < c["saving_pct"] < 100


def test_hover_on_the_surface_has_no_saving_to_divide_by(tmp_path):
    out = tmp_path / "z0"
    assert main(["optimise", str(SCEN / "takeoff_min_energy.toml"), "--out", str(out),
                 "--no-figures", "--set", "ocp.z_f_m=0", "--set", "transcription.N=20",
                 "--set", "verification.mesh_check=false"]) == 0
    r = json.loads((out / "result.json").read_text())
    assert r["final_time_s"] == pytest.approx(1.0)        # nothing to do: the shortest T


def test_no_pid_comparison_for_another_start(tmp_path, capsys):
    """The PID run takes off from the surface: a hover start is another problem (it used to
    report an '88 % saving' for hover -> hover)."""
    out = tmp_path / "h"
    assert main(["optimise", str(SCEN / "takeoff_min_energy.toml"), "--out", str(out),
                 "--no-figures", "--set", "ocp.start=hover", "--set", "ocp.z0_m=5",
                 "--set", "transcription.N=30", "--set", "verification.mesh_check=false"]) == 0
    r = json.loads((out / "result.json").read_text())
    assert "comparison" not in r and "surface_rest" in r["comparison_skipped"]
    assert "no closed-loop comparison" in capsys.readouterr().out
    assert not (out / "comparison.png").exists()


def test_bad_out_is_rejected_before_solving(tmp_path, capsys, monkeypatch):
    import jetocp.commands.optimise as cmd
    monkeypatch.setattr(cmd, "optimise", lambda *a, **k: pytest.fail("solved before --out check"))
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out in (afile, afile / "sub"):
        assert main(["optimise", str(SCEN / "takeoff_min_energy.toml"), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "--out" in err and "Traceback" not in err
    assert afile.read_text() == "x"
