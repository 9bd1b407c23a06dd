"""Robustness catalogue: physically impossible or hostile runs (`jetocp run`, `jetocp batch`).

An initial state outside the physical domain is bad input (exit 2, one line naming the key and
the allowed range); a run that leaves the domain on its way (a negative gain flying the pack
to 68 m on the 15 m hose, an unreachable reference, the AUV out of the water) still exits 0
but prints one 'jetocp: warning:' line per finding and stores them in summary.json. Stiff
gains finish (the steady-state continuation is bounded), huge horizons and batches are
refused before they start, actuator limits wider than the hardware are reported.
The harness (tests/robustness/catalogue.py) asserts for every case the exit code, the words of
the message, no traceback, and that no file outside the results folder changed.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from .catalogue import SC, Case, run_case

W = SC + "model2_pid_altitude_1d_working.toml"
OUT = ["--out", "{d}/out", "--no-figures"]


def summary(d: Path) -> dict:
    return json.loads((d / "out" / "summary.json").read_text())


def warned(*codes: str, line: str | None = None):
    """after=: summary.json holds exactly these warning codes (in order), each printed."""
    def check(d: Path, out: str, err: str) -> None:
        ws = summary(d)["warnings"]
        assert [w["code"] for w in ws] == list(codes), ws
        printed = [ln for ln in err.splitlines() if ln.startswith("jetocp: warning: ")]
        assert printed == [f"jetocp: warning: {w['message']}" for w in ws], err
        assert all(isinstance(w["t_s"], float) for w in ws)
        if line is not None:
            assert any(line in w["message"] for w in ws), ws
    return check


def steady(status: str, **expect):
    """after=: the steady_state section of summary.json has this status (and values)."""
    def check(d: Path, out: str, err: str) -> None:
        ss = summary(d)["steady_state"]
        assert ss["status"] == status, ss
        for k, v in expect.items():
            assert ss[k] == v, (k, ss)
    return check


def steady_status_stored(d: Path, out: str, err: str) -> None:
    """after=: summary.json says how the continuation ended, and the printed line says the same."""
    ss = summary(d)["steady_state"]
    assert ss["status"] in ("settled", "out of time"), ss
    if ss["status"] == "settled":
        assert ss["t_s"] == 601.0 and "settled)" in out, ss
    else:
        assert "OUT OF TIME" in out and ss["t_s"] < 601.0, ss


def batch_warnings(n_with: int):
    def check(d: Path, out: str, err: str) -> None:
        rows = list(csv.DictReader(open(d / "out" / "batch.csv")))
        per = [float(r["warnings"]) for r in rows]
        s = json.loads((d / "out" / "summary.json").read_text())["warnings"]
        assert sum(p > 0 for p in per) == s["samples_with_warnings"] == n_with
        assert sum(per) == s["total"] == sum(s["by_code"].values())
    return check


CASES: list[Case] = [
    # --- an impossible start: exit 2, the key and the allowed range --------------------------
    Case("start 1000 km up on the 15 m hose", ["run", W, "--set", "jetpack.initial.z=1e6"] + OUT,
         ["[jetpack].initial.z = 1e+06 m", "hydraulics.L = 15 m", "allowed 0 <= z <= 15 m"]),
    Case("2D start above the hose", ["run", SC + "model4_pid_2d.toml", "--set",
                                     "jetpack.initial.z=16"] + OUT,
         ["initial.z = 16 m", "above the hose length", "0 <= z <= 15 m"]),
    Case("open loop start above a shortened hose", ["run", SC + "model1_open_loop_1d.toml",
                                                    "--set", "hydraulics.L=8", "--set",
                                                    "jetpack.initial.z=9"] + OUT,
         ["initial.z = 9 m", "hydraulics.L = 8 m", "0 <= z <= 8 m"]),
    Case("1D start below the water", ["run", W, "--set", "jetpack.initial.z=-2"] + OUT,
         ["initial.z = -2", "below the water", "z >= 0"]),
    Case("AUV starts in the air", ["run", SC + "auv_pid_3d.toml", "--set", "auv.initial.z=3"] + OUT,
         ["[auv].initial.z = 3", "above the water", "z <= 0"]),
    Case("AUV without float starts in the air", ["run", SC + "auv_pid_3d.toml", "--set",
                                                 "auv.float_at_surface=false", "--set",
                                                 "auv.initial.z=0.5"] + OUT,
         ["[auv].initial.z = 0.5", "z <= 0"]),
    Case("AUV starts out of the hose's reach", ["run", SC + "combined_tracking.toml", "--set",
                                                "auv.initial.x=-40"] + OUT,
         ["[jetpack].initial / [auv].initial", "40.01 m from the AUV", "a 3D distance <= 15 m"]),
    Case("AUV starts 30 m deep under the pack", ["run", SC + "combined_hover.toml", "--set",
                                                 "auv.initial.z=-30"] + OUT,
         ["30 m from the AUV", "beyond the hose length hydraulics.L = 15 m"]),
    # --- leaving the domain on the way: exit 0, warnings printed and in summary.json ---------
    Case("negative P flies to 68 m on the 15 m hose", ["run", W, "--set",
                                                       "jetpack.inputs.mdot.P=-3"] + OUT,
         ["jetocp: warning: the pack rose to 68.37 m", "hydraulics.L = 15 m"], code=0,
         after=warned("above_hose_length", "in_water", "reference_not_reached",
                      line="z ends at 0 m, 10 m from its reference 10 m")),
    Case("negative D climbs above the hose", ["run", W, "--set", "jetpack.inputs.mdot.D=-2"] + OUT,
         ["the pack rose to 20.97 m"], code=0,
         after=warned("above_hose_length", "reference_not_reached")),
    Case("negative I never leaves the water", ["run", W, "--set", "jetpack.inputs.mdot.I=-2"] + OUT,
         ["the pack sat on the water", "more than 5 s"], code=0,
         after=warned("in_water", "reference_not_reached")),
    Case("2D negative altitude gain", ["run", SC + "model4_pid_2d.toml", "--set",
                                       "jetpack.inputs.mdot.P=-10"] + OUT,
         ["the pack rose to 102.6 m", "v_x ends at 3.973 m/s"], code=0,
         after=warned("above_hose_length", "in_water", "reference_not_reached",
                      "reference_not_reached")),
    Case("AUV negative propeller gain", ["run", SC + "auv_pid_3d.toml", "--set",
                                         "auv.inputs.mdot_p.P=-50"] + OUT,
         ["auv.inputs.mdot_p: v_xy ends at 6.894 m/s", "reference 15 m/s"], code=0,
         after=warned("reference_not_reached", "reference_not_reached", "reference_not_reached")),
    Case("AUV without float climbs out of the water", ["run", SC + "auv_pid_3d.toml", "--set",
                                                       "auv.float_at_surface=false", "--set",
                                                       "auv.inputs.delta_d.reference=0.5"] + OUT,
         ["the AUV rose to z = 49.04 m", "above the water surface"], code=0,
         after=warned("auv_above_surface")),
    Case("combined run on a hose too short", ["run", SC + "combined_tracking.toml", "--set",
                                              "hydraulics.L=11"] + OUT,
         ["jetpack-AUV distance reached 12.2 m", "hydraulics.L = 11 m"], code=0,
         after=warned("beyond_hose_reach")),
    # --- references that cannot be reached ---------------------------------------------------
    Case("reference above the hose refused", ["run", W, "--set",
                                              "jetpack.inputs.mdot.reference=20"] + OUT,
         ["reference = 20 m", "above the hose length hydraulics.L = 15 m"]),
    Case("reference above the hose allowed warns", ["run", W, "--set",
                                                    "jetpack.inputs.mdot.reference=20", "--set",
                                                    "simulation.allow_unreachable_reference=true"]
         + OUT, ["the pack rose to 24.99 m"], code=0, after=warned("above_hose_length")),
    Case("saturated speed never reaches 50 m/s", ["run", SC + "model4_speed_saturation_2d.toml"]
         + OUT, ["v_x ends at 39.71 m/s", "reference 50 m/s", "not reached within the horizon"],
         code=0, after=warned("reference_not_reached")),
    Case("1 s horizon does not reach 10 m", ["run", W, "--set", "simulation.t_end=1"] + OUT,
         ["z ends at 2.22 m", "not reached within the horizon"], code=0,
         after=warned("reference_not_reached")),
    # --- stiff gains finish: the steady-state continuation is bounded ------------------------
    Case("stiff P 1e6 finishes", ["run", W, "--set", "jetpack.inputs.mdot.P=1e6", "--set",
                                  "simulation.t_end=1"] + OUT,
         ["steady state: OUT OF TIME", "steady_state_budget_s = 2 s"], code=0,
         after=steady("out of time", t_target_s=601.0)),
    Case("stiff P 1e8 finishes", ["run", W, "--set", "jetpack.inputs.mdot.P=1e8", "--set",
                                  "simulation.t_end=1"] + OUT,
         ["steady state: OUT OF TIME"], code=0, after=steady("out of time")),
    Case("stiff D 1e6 finishes", ["run", W, "--set", "jetpack.inputs.mdot.D=1e6", "--set",
                                  "simulation.t_end=1"] + OUT,
         ["steady state: OUT OF TIME"], code=0, after=steady("out of time")),
    # whether the continuation settles within its wall-clock budget depends on the machine's load:
    # what is certain is that the run finishes, says which, and stores it
    Case("stiff filter N 1e6 finishes", ["run", W, "--set", "jetpack.inputs.mdot.N=1e6", "--set",
                                         "simulation.t_end=1"] + OUT,
         ["steady state"], code=0, after=steady_status_stored),
    # --- the steady-state switch ---------------------------------------------------------------
    Case("no steady state flag", ["run", W, "--no-steady-state", "--set", "simulation.t_end=20"]
         + OUT, ["steady state: off", "steady_state = false"], code=0, after=steady("off")),
    Case("steady state off in the scenario", ["run", SC + "model4_pid_2d.toml", "--set",
                                              "simulation.steady_state=false"] + OUT,
         ["steady state: off"], code=0, after=steady("off")),
    Case("steady state budget exhausted", ["run", SC + "combined_tracking.toml", "--set",
                                           "simulation.steady_state_budget_s=1e-9"] + OUT,
         ["steady state: OUT OF TIME", "at t = 60 of 660 s"], code=0,
         after=steady("out of time", t_s=60.0)),
    Case("steady state not a flag", ["run", W, "--set", "simulation.steady_state=1"] + OUT,
         ["[simulation].steady_state = 1", "expected true or false"]),
    Case("steady state budget zero", ["run", W, "--set", "simulation.steady_state_budget_s=0"]
         + OUT, ["steady_state_budget_s = 0", "(0, 3600] s"]),
    Case("steady state budget a word", ["run", W, "--set",
                                        'simulation.steady_state_budget_s="long"'] + OUT,
         ["steady_state_budget_s", "wrong type"]),
    # --- huge horizons and batches: refused before they start --------------------------------
    Case("horizon of 1e7 s", ["run", W, "--set", "simulation.t_end=1e7", "--set",
                              "simulation.dt=1e-3"] + OUT,
         ["[simulation].t_end", "out of range", "(0, 100000] s"]),
    Case("6 million output samples", ["run", SC + "combined_tracking.toml", "--set",
                                      "simulation.dt=1e-5"] + OUT,
         ["6000000 output samples", "at most 2000000"]),
    Case("batch of 1e8 sets", ["batch", W, "--vary", "jetpack.m_dry=60:90", "--samples",
                               "100000000"] + OUT[:2],
         ["100000000 sets of 6001 samples", "of memory, more than the", "limit", "--samples"]),
    Case("batch file of 1e9 samples", ["batch", "{d}/b.toml"] + OUT[:2],
         ["1000000000 sets", "of memory", "limit"],
         files={"b.toml": 'kind = "batch"\nscenario = "s.toml"\nsamples = 1000000000\n'
                          '[vary."jetpack.m_dry"]\ndist = "uniform"\nlow = 60\nhigh = 90\n',
                "s.toml": Path(__file__).resolve().parents[2].joinpath(
                    "scenarios/model2_pid_altitude_1d_working.toml").read_text()}),
    Case("batch samples zero", ["batch", W, "--vary", "jetpack.m_dry=60:90", "--samples", "0"]
         + OUT[:2], ["samples = 0", "expected an integer >= 1"]),
    Case("batch counts warnings per sample", ["batch", W, "--vary", "jetpack.inputs.mdot.P=-3:-1",
                                              "--samples", "3", "--set", "simulation.t_end=20"]
         + OUT[:2], ["jetocp: warning: 3 of 3 samples have warnings", "in_water", "'warnings'"],
         code=0, after=batch_warnings(3)),
    Case("batch of good samples has no warnings", ["batch", W, "--vary", "jetpack.m_dry=70:80",
                                                   "--samples", "2"] + OUT[:2],
         ["2 samples"], code=0, after=batch_warnings(0)),
    # --- actuator limits wider than the hardware: the hardware applies, and it is said -------
    Case("mdot limit above the pump", ["run", W, "--set", "jetpack.inputs.mdot.limits=[0,200]",
                                       "--set", "simulation.t_end=20"] + OUT,
         ["limits[1] = 200 kg/s is above the actuator's upper limit 116 kg/s",
          "(hydraulics.mdot_max): 116 kg/s applies"], code=0, after=warned("actuator_limits")),
    Case("mdot limit below zero", ["run", W, "--set", "jetpack.inputs.mdot.limits=[-10,116]",
                                   "--set", "simulation.t_end=20"] + OUT,
         ["limits[0] = -10 kg/s is below", "0 kg/s (no negative flow)"], code=0,
         after=warned("actuator_limits")),
    Case("pump max lowered under the limits", ["run", W, "--set", "hydraulics.mdot_max=100"]
         + OUT, ["limits[1] = 116 kg/s is above", "100 kg/s (hydraulics.mdot_max)"], code=0,
         after=warned("actuator_limits")),
    Case("alpha limits beyond alpha_max", ["run", SC + "model4_pid_2d.toml", "--set",
                                           "jetpack.inputs.alpha.limits_deg=[-60,60]"] + OUT,
         ["limits_deg[0] = -60 deg is below", "limits_deg[1] = 60 deg is above",
          "45 deg (jetpack.alpha_max)"], code=0,
         after=warned("actuator_limits", "actuator_limits")),
    Case("3D combined alpha limit beyond alpha_max", ["run", SC + "combined_tracking.toml",
                                                      "--set",
                                                      "jetpack.inputs.alpha.limits_deg=[-45,50]"]
         + OUT, ["limits_deg[1] = 50 deg is above"], code=0, after=warned("actuator_limits")),
    Case("limits reversed", ["run", W, "--set", "jetpack.inputs.mdot.limits=[116,0]"] + OUT,
         ["jetpack.inputs.mdot.limits", "lower < upper"]),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_case(case, tmp_path, capsys, monkeypatch):
    run_case(case, tmp_path, capsys, monkeypatch)
