"""jetocp.metrics.stepinfo on closed-form step responses, negligible steps and references."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from jetocp.metrics import NEGLIGIBLE_STEP, stepinfo
from jetocp.output import to_jsonable


def second_order(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = wn * math.sqrt(1 - zeta ** 2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2)
                                         * np.sin(wd * t))


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.5, 0.7])
def test_second_order_overshoot_and_peak_time_are_the_closed_forms(zeta):
    wn = 2.0
    t = np.linspace(0, 100, 1000001)
    y = second_order(t, zeta, wn)
    info = stepinfo(t, y, reference=1.0)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    assert info["overshoot_pct"] == pytest.approx(expected, rel=1e-6)
    assert info["t_max"] == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta ** 2)), abs=1e-4)
    assert info["step_to"] == "reference" and info["steady_state_error"] == pytest.approx(
        0.0, abs=1e-6)
    # after the settling time the response stays in the 2 % band, just before it it is out
    ts = info["settling_time"]
    fine = np.linspace(ts, 100, 400001)
    assert np.max(np.abs(second_order(fine, zeta, wn) - 1)) <= 0.02 + 1e-9
    assert abs(second_order(np.array([ts - 1e-4]), zeta, wn)[0] - 1) > 0.02 - 1e-6


def test_first_order_rise_and_settling_times_are_tau_ln9_and_tau_ln50():
    tau = 1.5
    t = np.linspace(0, 30, 300001)
    y = 3.0 * (1 - np.exp(-t / tau))
    info = stepinfo(t, y, reference=3.0)
    assert info["overshoot_pct"] == 0.0
    assert info["rise_time"] == pytest.approx(tau * math.log(9), rel=1e-6)
    assert info["settling_time"] == pytest.approx(tau * math.log(50), abs=1e-4)


def test_a_downward_step_is_mirrored():
    t = np.linspace(0, 40, 400001)
    zeta = 0.3
    up = stepinfo(t, 5 + 2 * second_order(t, zeta, 1.0), reference=7.0)
    down = stepinfo(t, 5 - 2 * second_order(t, zeta, 1.0), reference=3.0)
    assert down["overshoot_pct"] == pytest.approx(up["overshoot_pct"], rel=1e-12)
    assert down["settling_time"] == pytest.approx(up["settling_time"], rel=1e-12)


def test_overshoot_and_settling_are_measured_against_the_reference():
    t = np.linspace(0, 20, 20001)
    # settles 20 % above its reference: against its own final value it has no overshoot
    y = 1.2 * (1 - np.exp(-t))
    own, ref = stepinfo(t, y), stepinfo(t, y, reference=1.0)
    assert own["overshoot_pct"] == 0.0 and own["step_to"] == "final value"
    assert ref["overshoot_pct"] == pytest.approx(100 * (y.max() - 1.0), rel=1e-12)
    assert math.isnan(ref["settling_time"])          # never inside the band around 1
    # half way to its reference: no overshoot, never settles, the error is 0.5
    half = stepinfo(t, 0.5 * (1 - np.exp(-t)), reference=1.0)
    assert half["overshoot_pct"] == 0.0 and math.isnan(half["settling_time"])
    assert half["steady_state_error"] == pytest.approx(0.5, rel=1e-6)


@pytest.mark.parametrize("y", [
    np.sin(np.linspace(0, math.pi, 1001)) ** 2,                 # a pulse back to its start
    np.full(1001, 7.5),                                         # a constant
    1e-9 * np.linspace(0, 1, 1001) + np.sin(np.linspace(0, 3 * math.pi, 1001)),   # swings
])
def test_a_negligible_step_has_no_step_metrics(y):
    t = np.linspace(0, 10, 1001)
    info = stepinfo(t, y)
    for k in ("overshoot_pct", "undershoot_pct", "rise_time", "settling_time"):
        assert info[k] is None
    assert json.loads(json.dumps(to_jsonable(info)))["overshoot_pct"] is None
    assert info["max"] == pytest.approx(y.max()) and info["final"] == y[-1]


def test_the_negligible_threshold_is_a_share_of_the_signal_scale():
    t = np.linspace(0, 10, 1001)
    pulse = np.sin(np.linspace(0, math.pi, 1001))          # range 1, starts and ends at 0
    just_below = pulse + np.linspace(0, 0.9 * NEGLIGIBLE_STEP, 1001)
    just_above = pulse + np.linspace(0, 1.1 * NEGLIGIBLE_STEP, 1001)
    assert stepinfo(t, just_below)["overshoot_pct"] is None
    # a real (small) step: 100 (max - final)/step, large but a number
    assert stepinfo(t, just_above)["overshoot_pct"] == pytest.approx(
        100 * (just_above.max() - just_above[-1]) / just_above[-1], rel=1e-12)


def test_the_open_loop_thrust_no_longer_reads_346000_percent():
    # Run 1's thrust starts and ends at ~1603 N (a step of 0.05 N): it read 346 000 %
    from jetocp.simulate import simulate
    r = simulate(Path(__file__).resolve().parent.parent / "scenarios" / "model1_open_loop_1d.toml")
    m = r.metrics()
    assert m["thrust_N"]["overshoot_pct"] is None and m["v_z_m_s"]["settling_time"] is None
    z = m["z_m"]                               # the altitude's step is real: 0 -> 10.1 m
    assert z["step_to"] == "final value" and z["overshoot_pct"] == pytest.approx(
        100 * (r["z_m"].max() - r.final("z_m")) / r.final("z_m"), rel=1e-12)
