"""`jetocp list` and `jetocp show`: every bundled scenario loads and resolves."""
import json

import pytest

from jetocp.cli import main
from jetocp.scenario import bundled_scenarios

NAMES = [p.stem for p in bundled_scenarios()]


def test_list_shows_every_scenario(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert len(NAMES) >= 30
    for n in NAMES:
        assert n in out


@pytest.mark.parametrize("name", NAMES)
def test_show_resolves_every_bundled_scenario(name, capsys):
    assert main(["show", name, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["params"]) == {"env", "jetpack", "hydraulics", "auv", "model"}
    assert len(d["params"]["jetpack"]) == 11                     # every field, defaults filled


def test_show_fills_defaults_and_applies_overrides(capsys):
    assert main(["show", "model1_open_loop_1d", "--set", "jetpack.m_dry=90",
                 "--set", "simulation.t_end=20"]) == 0
    out = capsys.readouterr().out
    assert "m_dry = 90.0  # * kg" in out                          # marked as differing from the preset
    assert "t_end = 20.0" in out
    assert 'integrator = "cvodes"' in out and "rk4_steps = 10" in out   # defaults the file omits
    assert main(["show", "takeoff_min_energy", "--set", "transcription.N=40"]) == 0
    out = capsys.readouterr().out
    # the optimiser's keys as its loader reads them (unit suffix), so the output runs again
    assert "N = 40" in out and "jet_velocity_max_m_s = inf" in out
