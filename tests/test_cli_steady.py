"""`jetocp steady`: dissertation numbers from the command line, JSON keys, bad input -> exit 2."""
import json
import subprocess
import sys

import pytest

from tests.helpers import run_cli as run




def test_thesis_hover_json(capsys):
    rc, out, _ = run(capsys, "steady", "--preset", "thesis", "--altitude", "10", "--json")
    assert rc == 0
    d = json.loads(out)
    assert d["mass_flow_kg_s"] == pytest.approx(56.1, abs=0.05)
    assert d["hose_velocity_m_s"] == pytest.approx(7.14, abs=0.005)
    assert d["jet_velocity_m_s"] == pytest.approx(14.3, abs=0.05)
    assert d["reynolds"] == pytest.approx(7.07e5, rel=1e-3)
    assert d["weight_N"] == pytest.approx(1603, abs=0.5)
    for key in ("thrust_N", "total_mass_kg", "weight_ratio", "darcy_f", "pump_head_m",
                "pump_pressure_gauge_Pa", "pump_pressure_abs_Pa", "pump_power_W", "motor_power_W"):
        assert key in d
    assert d["pump_pressure_abs_Pa"] - d["pump_pressure_gauge_Pa"] == pytest.approx(101325)
    assert d["motor_power_W"] == pytest.approx(d["pump_power_W"] / 0.8)


def test_thesis_cruise_15(capsys):
    rc, out, _ = run(capsys, "steady", "--preset", "thesis", "--speed", "15", "--json")
    assert rc == 0 and json.loads(out)["mass_flow_kg_s"] == pytest.approx(73, abs=0.5)


def test_table_output_and_set(capsys):
    rc, out, _ = run(capsys, "steady", "--preset", "thesis", "--set", "jetpack.m_dry=90")
    assert rc == 0 and "mass flow" in out and "kg/s" in out
    rc, out90, _ = run(capsys, "steady", "--preset", "thesis", "--set", "jetpack.m_dry=90", "--json")
    rc, out77, _ = run(capsys, "steady", "--preset", "thesis", "--json")
    assert json.loads(out90)["total_mass_kg"] - json.loads(out77)["total_mass_kg"] == pytest.approx(13)


@pytest.mark.parametrize("argv, words", [
    (["--set", "jetpack.D1=-0.1"], ["jetpack.D1", "-0.1", "(0, 1] m"]),
    (["--set", "jetpack.D1=0"], ["jetpack.D1", "(0, 1] m"]),
    (["--set", "jetpack.D2=0.1"], ["jetpack.D2", "smaller than jetpack.D1"]),
    (["--set", "jetpack.kappa=1.4"], ["jetpack.kappa", "1.4", "[1, 1.3]"]),
    (["--set", "jetpack.kappa=0.99"], ["jetpack.kappa", "[1, 1.3]"]),
    (["--set", "jetpack.m_dry=nan"], ["jetpack.m_dry", "nan", "finite"]),
    (["--set", "jetpack.mdry=80"], ["jetpack.mdry", "jetpack.m_dry"]),
    (["--set", "jetpack.m_dry=eighty"], ["jetpack.m_dry", "eighty", "wrong type"]),
    (["--set", "model.friction=7"], ["model.friction", "colebrook"]),
    (["--set", "m_dry"], ["m_dry", "section.field=value"]),
    (["--altitude", "-3"], ["--altitude", "-3"]),
    (["--altitude", "nan"], ["--altitude", "nan"]),
    (["--preset", "simulink"], ["preset", "simulink", "thesis"]),
])
def test_bad_input_exit_2(capsys, argv, words):
    rc, out, err = run(capsys, "steady", *argv)
    assert rc == 2
    assert "Traceback" not in err
    line = err.strip()
    assert "\n" not in line
    for w in words:
        assert w in line, (w, line)


def test_console_script_no_traceback():
    r = subprocess.run([sys.executable, "-m", "jetocp.cli", "steady", "--set", "jetpack.kappa=2"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "jetpack.kappa" in r.stderr
    r = subprocess.run([sys.executable, "-m", "jetocp.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "steady" in r.stdout
