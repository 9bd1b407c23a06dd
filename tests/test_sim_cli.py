"""`jetocp run` / `jetocp batch`: outputs, and clear errors (exit 2/3) with nothing left behind."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from jetocp.cli import main

SC = Path(__file__).resolve().parent.parent / "scenarios"
WORKING = SC / "model2_pid_altitude_1d_working.toml"


def test_run_writes_timeseries_summary_and_figures(tmp_path):
    out = tmp_path / "r"
    assert main(["run", str(SC / "model1_open_loop_1d.toml"), "--out", str(out),
                 "--set", "simulation.t_end=10"]) == 0
    with open(out / "timeseries.csv") as fh:
        head = next(csv.reader(fh))
    assert head[0] == "t_s" and {"z_m", "v_z_m_s", "thrust_N", "mass_kg", "pump_power_W",
                                 "reynolds", "hose_velocity_m_s"} <= set(head)
    s = json.loads((out / "summary.json").read_text())
    z = s["metrics"]["z_m"]
    assert {"max", "t_max", "overshoot_pct", "rise_time", "settling_time", "final"} <= set(z)
    assert s["energies_J"]["pump_hydraulic_J"] > 0 and s["solver"]["integrator"] == "cvodes"
    assert (out / "fig6_3.png").stat().st_size > 1000 and (out / "fig6_4.png").is_file()


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = WORKING.read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("old,new,words", [
    ("anti_windup = \"clamping\"", "anti_windup = \"clamping\"\nPP = 3",
     ["unknown key 'PP'", "did you mean 'P'", "line"]),
    ("t_end = 60.0", "", ["missing required key 't_end'"]),
    ("P = 3.0", "P = \"three\"", ["jetpack.inputs.mdot.P", "wrong type", "line"]),
    ("reference = 10.0", "reference = 100.0", ["outside the actuator's reach", "134.6 kg/s"]),
    ("measure = \"z\"", "measure = \"zz\"", ["unknown signal 'zz'", "did you mean 'z'"]),
    ("integrator = \"cvodes\"", "integrator = \"cvode\"", ["did you mean 'cvodes'"]),
])
def test_bad_scenarios_exit_2_with_a_clear_message(tmp_path, capsys, old, new, words):
    out = tmp_path / "o"
    assert main(["run", str(_variant(tmp_path, old, new)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert "Traceback" not in err and not out.exists()


def test_bad_set_keys_name_the_closest(capsys, tmp_path):
    assert main(["run", str(WORKING), "--set", "simulation.t_ned=3", "--out",
                 str(tmp_path / "o")]) == 2
    assert "did you mean 't_end'" in capsys.readouterr().err
    assert main(["run", str(WORKING), "--set", "jetpack.m_dyr=3", "--out",
                 str(tmp_path / "o")]) == 2
    assert "did you mean 'jetpack.m_dry'" in capsys.readouterr().err


def test_integrator_failure_exit_3_says_when_and_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["run", str(SC / "model2_pid_altitude_1d.toml"), "--out", str(out),
               "--set", 'simulation.integrator="rk4"', "--set", "simulation.rk4_steps=1",
               "--set", "simulation.dt=0.5"])
    err = capsys.readouterr().err
    assert rc == 3 and "diverged between t = " in err and "filter" in err
    assert not out.exists() and not list(tmp_path.glob(".o.tmp-*"))


def test_batch_cli(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["batch", str(WORKING), "--samples", "12", "--vary", "jetpack.m_dry=60:110",
                 "--vary", "jetpack.kappa=1.05:1.2", "--set", "simulation.t_end=20",
                 "--set", "simulation.dt=0.05", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "batch.csv")))
    assert len(rows) == 12 and 60 <= float(rows[0]["jetpack.m_dry"]) <= 110
    s = json.loads((out / "summary.json").read_text())
    assert s["samples"] == 12 and s["metrics"]["z_m.max"]["min"] > 10.0
    assert main(["batch", str(WORKING), "--samples", "3", "--vary", "jetpack.m_dri=60:110",
                 "--out", str(tmp_path / "c")]) == 2
    assert "did you mean 'jetpack.m_dry'" in capsys.readouterr().err
