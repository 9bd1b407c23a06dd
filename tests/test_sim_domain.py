"""Honest runs: the physical domain checked at the start and along the whole trajectory
(jetocp.domain), actuator limits wider than the hardware, the bounded steady-state
continuation, and memory estimated before a run or a batch."""
from __future__ import annotations

import json
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from jetocp import domain
from jetocp.errors import InputError
from jetocp.simulate import check_batch_memory, run_memory, simulate, simulate_batch

SC = Path(__file__).resolve().parent.parent / "scenarios"
WORKING = SC / "model2_pid_altitude_1d_working.toml"


def codes(r) -> list[str]:
    return [w["code"] for w in r.warnings]


# --- the start -----------------------------------------------------------------------------
@pytest.mark.parametrize("scenario,over,words", [
    (WORKING, ["jetpack.initial.z=1e6"], ["[jetpack].initial.z = 1e+06 m", "hydraulics.L = 15 m",
                                          "allowed 0 <= z <= 15 m", "(line 21)"]),
    (SC / "model5_pid_3d.toml", ["jetpack.initial.z=15.5"], ["initial.z = 15.5 m"]),
    (SC / "combined_tracking.toml", ["auv.initial.x=-20"],
     ["the pack starts 20.02 m from the AUV", "allowed: a 3D distance <= 15 m"]),
    (SC / "auv_pid_3d.toml", ["auv.float_at_surface=false", "auv.initial.z=0.5"],
     ["[auv].initial.z = 0.5", "above the water", "z <= 0"]),
])
def test_an_initial_state_outside_the_domain_is_an_input_error(scenario, over, words):
    with pytest.raises(InputError) as exc:
        simulate(scenario, over + ["simulation.t_end=1"])
    for w in words:
        assert w in str(exc.value), str(exc.value)


def test_the_start_is_checked_against_the_hose_length_of_the_run():
    # the check depends on hydraulics.L: re-run on a memoised system with another L
    with pytest.raises(InputError, match="initial.z = 12 m"):
        simulate(SC / "model1_open_loop_1d.toml", ["jetpack.initial.z=12", "hydraulics.L=11",
                                                   "simulation.t_end=1"])
    r = simulate(SC / "model1_open_loop_1d.toml", ["jetpack.initial.z=12", "hydraulics.L=40",
                                                   "simulation.t_end=1"])
    assert r["z_m"][0] == 12.0


# --- along the trajectory ------------------------------------------------------------------
def test_a_negative_gain_that_flies_to_68_m_is_a_warning_with_the_numbers_of_the_run():
    r = simulate(WORKING, ["jetpack.inputs.mdot.P=-3"])
    z, t = r["z_m"], r.t
    assert codes(r) == ["above_hose_length", "in_water", "reference_not_reached"]
    above, water, ref = r.warnings
    k = int(np.argmax(z))
    assert f"rose to {z[k]:.4g} m at t = {t[k]:.4g} s" in above["message"]
    assert z[k] == pytest.approx(68.37, abs=0.01)
    assert above["t_s"] == t[np.flatnonzero(z > 15.0)[0]]
    # the longest stretch on the water is measured on the resting samples (z = v_z = 0)
    on = (z == 0) & (r["v_z_m_s"] == 0)
    span = float(re.search(r"\(([\d.]+) s, more than 5 s\)", water["message"]).group(1))
    stretch = (t >= water["t_s"]) & (t <= water["t_s"] + span - 1e-9)
    assert span > 5 and on[stretch].all() and not on[np.flatnonzero(stretch)[-1] + 2]
    assert f"ends at {z[-1]:.4g} m" in ref["message"] and "reference 10 m" in ref["message"]
    s = r.summary()
    assert s["warnings"] == r.warnings and s["metrics"]["z_m"]["overshoot_pct"] == pytest.approx(
        100 * (z.max() - 10.0) / 10.0, rel=1e-12)


def test_the_bundled_runs_warn_only_where_the_dissertation_leaves_the_domain():
    # Run 1's open loop peaks at 16.18 m on the 15 m hose (Fig 6.3: 16 m); Run 5's speed
    # loop saturates at 39.7 of 50 m/s (its point). Every other closed loop stays inside.
    seen = {}
    for name in ("model1_open_loop_1d", "model2_pid_altitude_1d_working", "model4_pid_2d",
                 "model4_speed_saturation_2d", "model5_pid_3d", "auv_pid_3d",
                 "combined_tracking"):
        seen[name] = codes(simulate(SC / f"{name}.toml"))
    assert seen.pop("model1_open_loop_1d") == ["above_hose_length"]
    assert seen.pop("model4_speed_saturation_2d") == ["reference_not_reached"]
    assert all(c == [] for c in seen.values()), seen


def test_combined_distance_beyond_a_shorter_hose_is_a_warning():
    r = simulate(SC / "combined_tracking.toml", ["hydraulics.L=11"])
    assert codes(r) == ["beyond_hose_reach"]
    d = r["distance_m"]
    assert f"reached {d.max():.4g} m" in r.warnings[0]["message"]
    assert r.warnings[0]["t_s"] == r.t[np.flatnonzero(d > 11)[0]]
    assert r.tracking()["hose_never_stretched"] is False


def test_an_auv_without_float_that_climbs_out_of_the_water_is_a_warning():
    r = simulate(SC / "auv_pid_3d.toml", ["auv.float_at_surface=false",
                                          "auv.inputs.delta_d.reference=0.5"])
    assert "auv_above_surface" in codes(r)
    w = r.warnings[codes(r).index("auv_above_surface")]
    assert f"z = {r['auv_z_m'].max():.4g} m" in w["message"]


def test_in_water_is_the_longest_resting_stretch():
    t = np.linspace(0, 20, 2001)
    rest = (t < 3) | ((t >= 8) & (t <= 14.5))          # 3 s, then 6.5 s
    [w] = domain._in_water(t, rest)
    assert w["t_s"] == pytest.approx(8.0) and "(6.5 s, more than 5 s)" in w["message"]
    assert domain._in_water(t, t < 4.99) == []
    [w] = domain._in_water(t, t > 12)
    assert "to the end of the run" in w["message"]


def test_a_short_horizon_says_the_reference_is_not_reached():
    r = simulate(WORKING, ["simulation.t_end=1"])
    [w] = r.warnings
    assert w["code"] == "reference_not_reached" and w["t_s"] == 1.0
    assert f"z ends at {r.final('z_m'):.4g} m" in w["message"]


# --- actuator limits wider than the hardware ----------------------------------------------
def test_limits_wider_than_the_actuator_warn_and_the_actuator_applies():
    wide = simulate(WORKING, ["jetpack.inputs.mdot.limits=[-10, 200]", "simulation.t_end=5"])
    base = simulate(WORKING, ["simulation.t_end=5"])
    msgs = [w["message"] for w in wide.warnings if w["code"] == "actuator_limits"]
    assert msgs == [
        "jetpack.inputs.mdot.limits[0] = -10 kg/s is below the actuator's lower limit 0 kg/s "
        "(no negative flow): 0 kg/s applies",
        "jetpack.inputs.mdot.limits[1] = 200 kg/s is above the actuator's upper limit 116 kg/s "
        "(hydraulics.mdot_max): 116 kg/s applies"]
    assert wide.limits["mdot_kg_s"] == (0.0, 116.0)
    np.testing.assert_array_equal(wide["z_m"], base["z_m"])       # the same run as before
    a = simulate(SC / "model4_pid_2d.toml", ["jetpack.inputs.alpha.limits_deg=[-30, 60]",
                                             "simulation.t_end=2"])
    [w] = [w for w in a.warnings if w["code"] == "actuator_limits"]
    assert "limits_deg[1] = 60 deg" in w["message"] and "45 deg (jetpack.alpha_max)" in w[
        "message"]
    assert a["alpha_deg"].max() == pytest.approx(45.0, rel=1e-12)    # the kick saturates


# --- batch ---------------------------------------------------------------------------------
def test_batch_counts_each_samples_warnings_like_single_runs():
    P = [-3.0, 3.0, -1.0]
    ov = ["simulation.t_end=30"]
    b = simulate_batch(WORKING, {"jetpack.inputs.mdot.P": P}, ov, progress=False)
    single = [len(simulate(WORKING, ov + [f"jetpack.inputs.mdot.P={p}"]).warnings) for p in P]
    assert list(b.metrics["warnings"]) == single and single[1] == 0 and single[0] >= 2
    s = b.summary()["warnings"]
    assert s["total"] == sum(single) and s["samples_with_warnings"] == 2
    assert sum(s["by_code"].values()) == s["total"]


# --- the steady-state continuation ---------------------------------------------------------
def test_a_stiff_gain_runs_out_of_the_steady_state_budget_and_says_so():
    r = simulate(WORKING, ["jetpack.inputs.mdot.P=1e6", "simulation.t_end=1"])
    t0 = time.perf_counter()
    ss = r.summary()["steady_state"]
    wall = time.perf_counter() - t0
    assert ss["status"] == "out of time" and not ss["settled"]
    assert 1.0 < ss["t_s"] < ss["t_target_s"] == 601.0
    assert "steady_state_budget_s = 2 s" in ss["reason"]
    assert ss["wall_time_s"] <= 2.0 * ss["budget_s"] and wall <= 2.0 * ss["budget_s"] + 1


def test_the_steady_state_budget_and_switch_are_scenario_keys():
    r = simulate(WORKING, ["simulation.steady_state=false", "simulation.t_end=5"])
    assert r.summary()["steady_state"]["status"] == "off"
    tiny = simulate(WORKING, ["simulation.steady_state_budget_s=1e-9", "simulation.t_end=5"])
    ss = tiny.summary()["steady_state"]
    assert ss["status"] == "out of time" and ss["t_s"] == 5.0     # not one window fits
    for bad, words in (("steady_state=1", "expected true or false"),
                       ("steady_state_budget_s=0", "(0, 3600] s"),
                       ("steady_state_budget_s=-1", "steady_state_budget_s")):
        with pytest.raises(InputError, match=re.escape(words)):
            simulate(WORKING, [f"simulation.{bad}"])


def test_the_windowed_continuation_meets_the_closed_form_like_the_single_call_did():
    from jetocp import steady
    r = simulate(WORKING)
    ss = r.steady_state()
    assert ss["status"] == "settled" and ss["t_s"] == 660.0
    assert ss["signals"]["mdot_kg_s"] == pytest.approx(steady.hover_mdot(r.scenario.params, 10),
                                                       rel=1e-9)


def test_run_with_a_stiff_gain_and_a_1_s_horizon_finishes_within_5_s_of_cpu(tmp_path):
    # the bound for a user-visible behaviour (76 s before); CPU time of the command,
    # so that the other jobs on a shared machine do not decide it
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    # the user's command, not the test suite's coverage tracer in it (~60 % slower)
    env = {k: v for k, v in os.environ.items() if not k.startswith("COVERAGE_")}
    p = subprocess.run([sys.executable, "-m", "jetocp.cli", "run", str(WORKING), "--set",
                        "jetpack.inputs.mdot.P=1e6", "--set", "simulation.t_end=1", "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=120,
                       env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    assert p.returncode == 0, p.stderr
    assert "steady state: OUT OF TIME" in p.stdout and cpu < 5.0, (cpu, p.stdout)
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["steady_state"]["status"] == "out of time"


# --- memory ----------------------------------------------------------------------------------
def test_the_run_memory_estimate_bounds_what_a_long_run_really_holds():
    # the arrays a run holds at its peak (numpy reports its allocations to tracemalloc),
    # 100 001 samples of the combined run: 26 states, 102 signals
    import tracemalloc
    ov = ["simulation.t_end=100", "simulation.dt=0.001", "simulation.steady_state=false"]
    tracemalloc.start()
    try:
        r = simulate(SC / "combined_tracking.toml", ov)
        r.summary()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    est = run_memory(r._origin[0], r.t.size)
    assert 0.5 * est < peak <= est, (peak, est)       # 131 MB of 181 MB


def test_a_batch_too_large_for_memory_is_refused_before_anything_is_drawn():
    with pytest.raises(InputError) as exc:
        check_batch_memory(WORKING, None, 10 ** 9)
    msg = str(exc.value)
    assert "batch model2_pid_altitude_1d_working: 1000000000 sets of 6001 samples" in msg
    assert "iB of memory, more than the" in msg and "iB limit" in msg and "--samples" in msg
