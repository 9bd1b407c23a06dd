"""Closed-loop simulation: independent re-integration, the water surface, limits, energies,
closed-form steady states, batch = serial."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jetocp import steady, thesis
from jetocp.simulate import simulate, simulate_batch

SC = Path(__file__).resolve().parent.parent / "scenarios"


def _one_d(mdot_spec: dict, t_end: float = 20.0, dt: float = 0.01, preset: str = "thesis",
           **sim) -> dict:
    return {"kind": "simulate", "preset": preset,
            "simulation": {"t_end": t_end, "dt": dt, "rtol": 1e-10, "atol": 1e-10, **sim},
            "jetpack": {"model": "1d", "initial": {"z": 0.0, "v_z": 0.0},
                        "inputs": {"mdot": mdot_spec}}}


# --- independent re-integration: numpy RK4 of Eq 6.1 + Simulink PID, written from the thesis ---
def _numpy_pid_1d(P, I, D, N, z_ref, t_end, h, lo=0.0, hi=116.0):
    rho, g, m_dry, kappa = 1000.0, 9.81, 77.0, 1.1
    A1, A2 = math.pi * 0.1 ** 2 / 4, math.pi * 0.05 ** 2 / 4      # thesis: one-nozzle thrust area

    def mdot_of(s):
        z, v, xi, xf = s
        e = z_ref - z
        return min(max(P * e + xi + N * (D * e - xf), lo), hi)

    def f(s):
        z, v, xi, xf = s
        e = z_ref - z
        md = mdot_of(s)
        m = m_dry + kappa * rho * A1 * max(z, 0.0)
        a = (md * (md / (rho * A2) - v) - m * g) / m
        return np.array([v, a, I * e, N * (D * e - xf)])

    s = np.zeros(4)
    n = int(round(t_end / h))
    out = [s.copy()]
    for _ in range(n):
        k1 = f(s); k2 = f(s + h / 2 * k1); k3 = f(s + h / 2 * k2); k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(s.copy())
    return np.array(out)


def test_working_pid_agrees_with_independent_rk4():
    r = simulate(SC / "model2_pid_altitude_1d_working.toml", ["simulation.t_end=30"])
    ref = _numpy_pid_1d(3.0, 2.0, 2.0, 1.0, 10.0, 30.0, 1e-3)[::10]     # same 0.01 s grid
    assert np.max(np.abs(r["z_m"] - ref[:, 0])) < 1e-5
    assert np.max(np.abs(r["v_z_m_s"] - ref[:, 1])) < 1e-5


def test_literal_model2_agrees_with_independent_rk4():
    # the stiff one: derivative filter N = 80 and a saturated kick at t = 0
    r = simulate(SC / "model2_pid_altitude_1d.toml", ["simulation.t_end=10"])
    ref = _numpy_pid_1d(49.7701, 8.0088, 42.3359, 80.236, 10.0, 10.0, 2e-4)[::50]
    assert np.max(np.abs(r["z_m"] - ref[:, 0])) < 1e-3


def test_cvodes_and_fixed_step_rk4_agree_on_model4():
    a = simulate(SC / "model4_pid_2d.toml", ["simulation.t_end=30"])
    b = simulate(SC / "model4_pid_2d.toml", ["simulation.t_end=30", 'simulation.integrator="rk4"',
                                             "simulation.rk4_steps=20"])
    for k, tol in (("z_m", 1e-6), ("v_x_m_s", 1e-6), ("mdot_kg_s", 1e-5), ("alpha_deg", 1e-3)):
        assert np.max(np.abs(a[k] - b[k])) < tol


# --- the water surface ----------------------------------------------------------------------
def test_liftoff_at_the_instant_thrust_exceeds_weight():
    p = thesis()
    m_to = steady.takeoff_mdot(p)                  # closed form, Eq 3.50
    r = simulate(_one_d({"type": "ramp", "initial": 30.0, "slope": 2.0}, t_end=8.0))
    t_star = (m_to - 30.0) / 2.0
    lift = [e["t_s"] for e in r.stats["liftoffs"]]
    assert len(lift) == 1 and lift[0] == pytest.approx(t_star, abs=1e-7)
    before, after = r.t < t_star - 1e-9, r.t > t_star + 0.05
    assert np.all(r["z_m"][before] == 0.0) and np.all(r["v_z_m_s"][before] == 0.0)
    assert np.all(r["z_m"][after] > 0.0)
    assert np.all(r["thrust_N"][before] <= r["weight_N"][before])
    assert np.all(r["a_z_m_s2"][before] == 0.0)     # resting: the water carries the weight


def test_impact_resets_heave_velocity_and_altitude_never_negative():
    # 60 kg/s for 1.5 s, then no flow: free fall (thrust 0, a = -g) onto the water, then rest
    spec = {"type": "table", "time": [0.0, 1.5, 1.5001], "value": [60.0, 60.0, 0.0]}
    r = simulate(_one_d(spec, t_end=6.0, dt=0.001))
    assert np.all(r["z_m"] >= 0.0)
    (imp,) = r.stats["impacts"]
    k = int(np.searchsorted(r.t, 1.6))                  # a sample in free fall
    z1, v1, t1 = r["z_m"][k], r["v_z_m_s"][k], r.t[k]
    g = 9.81
    tau = (v1 + math.sqrt(v1 ** 2 + 2 * g * z1)) / g     # z1 + v1 tau - g tau²/2 = 0
    assert imp["t_s"] == pytest.approx(t1 + tau, abs=1e-6)
    assert imp["v_z_m_s"] == pytest.approx(v1 - g * tau, rel=1e-6)
    after = r.t > imp["t_s"]
    assert np.all(r["z_m"][after] == 0.0) and np.all(r["v_z_m_s"][after] == 0.0)


@pytest.mark.parametrize("name", ["model4_speed_saturation_2d", "model5_pid_3d",
                                  "combined_tracking", "model4_pid_2d_default"])
def test_surface_and_actuator_limits_are_respected(name):
    r = simulate(SC / f"{name}.toml")
    assert r["z_m"].min() >= 0.0
    p = r.scenario.params
    assert r["mdot_kg_s"].min() >= 0.0 and r["mdot_kg_s"].max() <= p.hydraulics.mdot_max + 1e-12
    if "alpha_deg" in r.signals:
        assert np.max(np.abs(r["alpha_deg"])) <= math.degrees(p.jetpack.alpha_max) + 1e-9
    if "auv_z_m" in r.signals:
        assert r["auv_z_m"].max() <= 0.0
        assert r["distance_m"].max() < p.hydraulics.L        # the hose is never stretched


def test_auv_floats_at_surface_when_idle():
    r = simulate(SC / "combined_hover.toml", ["simulation.t_end=10"])
    assert np.all(r["auv_z_m"] == 0.0) and np.all(r["auv_v_z_m_s"] == 0.0)


# --- energies and steady states -----------------------------------------------------------------
def test_energies_are_integrals_of_the_powers():
    r = simulate(SC / "combined_tracking.toml", ["simulation.t_end=20"])
    for e, pw in (("pump_hydraulic_J", "pump_power_W"), ("auv_propeller_J",
                                                          "auv_propeller_power_W")):
        trap = float(np.sum(np.diff(r.t) * (r[pw][1:] + r[pw][:-1]) / 2))
        assert r.energies[e] == pytest.approx(trap, rel=1e-4)


@settings(max_examples=12, deadline=None)
@given(m_dry=st.floats(60.0, 110.0), kappa=st.floats(1.05, 1.2), z_ref=st.floats(3.0, 12.0))
def test_closed_loop_steady_state_is_the_hover_closed_form(m_dry, kappa, z_ref):
    r = simulate(SC / "model2_pid_altitude_1d_working.toml",
                 [f"jetpack.m_dry={m_dry}", f"jetpack.kappa={kappa}",
                  f"jetpack.inputs.mdot.reference={z_ref}", "simulation.t_end=400",
                  "simulation.dt=1.0", "simulation.rtol=1e-11", "simulation.atol=1e-11"])
    p = r.scenario.params
    assert r.final("mdot_kg_s") == pytest.approx(steady.hover_mdot(p, z_ref), rel=1e-6)
    assert r.final("z_m") == pytest.approx(z_ref, rel=1e-6)
    assert r["z_m"].min() >= 0.0


# --- batch ------------------------------------------------------------------------------------
def test_batch_equals_serial_including_surface_events():
    # m_dry 140 kg: take-off flow 51.9 > the 50 kg/s kick, so the pack waits on the water
    s = {"jetpack.m_dry": [65.0, 90.0, 140.0], "jetpack.inputs.mdot.P": [3.0, 2.5, 3.0]}
    ov = ["simulation.t_end=20", "simulation.dt=0.05"]
    b = simulate_batch(SC / "model2_pid_altitude_1d_working.toml", s, ov, progress=False)
    assert b.stats["serial_segments"] >= 1
    for i in range(3):
        r = simulate(SC / "model2_pid_altitude_1d_working.toml",
                     ov + [f"jetpack.m_dry={s['jetpack.m_dry'][i]}",
                           f"jetpack.inputs.mdot.P={s['jetpack.inputs.mdot.P'][i]}"])
        m = r.metrics()["z_m"]
        assert b.metrics["z_m.max"][i] == pytest.approx(m["max"], rel=1e-7)   # segmentation differs
        assert b.metrics["energy.pump_hydraulic_J"][i] == pytest.approx(
            r.energies["pump_hydraulic_J"], rel=1e-7)


@settings(max_examples=6, deadline=None)
@given(m_dry=st.floats(60.0, 95.0), v_ref=st.floats(8.0, 16.0))
def test_2d_closed_loop_steady_state_is_the_cruise_closed_form(m_dry, v_ref):
    r = simulate(SC / "model4_pid_2d.toml",
                 [f"jetpack.m_dry={m_dry}", f"jetpack.inputs.alpha.reference={v_ref}",
                  "simulation.t_end=600", "simulation.dt=1.0", "simulation.rtol=1e-11",
                  "simulation.atol=1e-11"])
    mdot, alpha = steady.cruise_from_speed(r.scenario.params, 10.0, v_ref)   # Eq 3.76, 3.101
    assert r.final("mdot_kg_s") == pytest.approx(mdot, rel=1e-6)
    assert r.final("alpha_deg") == pytest.approx(math.degrees(alpha), rel=1e-6)
    assert r.final("v_x_m_s") == pytest.approx(v_ref, rel=1e-6)
    assert r["z_m"].min() >= 0.0
