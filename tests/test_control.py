"""Control blocks: PID against its analytic response, saturation and anti-windup, references."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from jetocp.control import Blocks, parse_expr, pid, signal_block
from jetocp.errors import InputError


def _run_blocks(blocks: Blocks, t: ca.SX, outputs: list, t_grid: np.ndarray) -> np.ndarray:
    """Integrate the block states alone (no plant) and evaluate outputs on t_grid."""
    x = ca.vertcat(*blocks.x_syms, t)
    rhs = ca.vertcat(*blocks.rates, 1)
    q = blocks.q
    F = ca.integrator("F", "cvodes", {"x": x, "p": q, "ode": rhs}, 0.0, list(t_grid[1:]),
                      {"abstol": 1e-12, "reltol": 1e-12})
    x0 = ca.Function("x0", [q], [ca.vertcat(*blocks.x0, 0)])(blocks.q_values)
    X = np.hstack([np.array(x0), np.array(F(x0=x0, p=blocks.q_values)["xf"])])
    g = ca.Function("g", [x, q], [ca.vertcat(*outputs)])
    return np.array(g.map(X.shape[1])(X, blocks.q_values))


def test_pid_matches_analytic_ramp_response():
    # e(t) = r - t: P e + I (r t - t²/2) + D N r e^{-Nt} - D (1 - e^{-Nt})  (zero initial states)
    P, I, D, N, r = 1.3, 0.7, 0.4, 5.0, 2.0
    t = ca.SX.sym("t")
    b = Blocks()
    spec = {"type": "pid", "measure": "t", "reference": r, "P": P, "I": I, "D": D, "N": N}
    terms = pid(spec, "c", t, b, {"t": t}, (-1e9, 1e9))
    tg = np.linspace(0, 3, 61)
    u = _run_blocks(b, t, [terms.output], tg)[0]
    exact = P * (r - tg) + I * (r * tg - tg ** 2 / 2) + D * N * r * np.exp(-N * tg) \
        - D * (1 - np.exp(-N * tg))
    assert np.max(np.abs(u - exact)) < 1e-8
    assert u[0] == pytest.approx(P * r + D * N * r)      # the derivative kick at t = 0


def test_pid_initial_conditions_are_used():
    t = ca.SX.sym("t")
    b = Blocks()
    spec = {"type": "pid", "measure": "0*t", "reference": 0.0, "P": 0.0, "I": 1.0,
            "integrator_initial": 7.5}
    terms = pid(spec, "c", t, b, {"t": t}, (-1e9, 1e9))
    u = _run_blocks(b, t, [terms.output], np.linspace(0, 1, 5))[0]
    assert np.allclose(u, 7.5, atol=1e-12)


@pytest.mark.parametrize("aw", ["none", "clamping", "back_calculation"])
def test_saturation_and_anti_windup(aw):
    # constant error e = 1, P = 0, I = 2: the unsaturated output would be 2 t; limit 1
    t = ca.SX.sym("t")
    b = Blocks()
    spec = {"type": "pid", "measure": "0*t", "reference": 1.0, "P": 0.0, "I": 2.0,
            "anti_windup": aw, "limits": [-1.0, 1.0]}
    if aw == "back_calculation":
        spec["Kb"] = 4.0
    terms = pid(spec, "c", t, b, {"t": t}, (-5.0, 5.0))
    tg = np.linspace(0, 5, 51)
    out, raw, xi = _run_blocks(b, t, [terms.output, terms.unsaturated, terms.i_term], tg)
    assert out.max() <= 1.0 + 1e-12 and out.min() >= -1.0 - 1e-12
    if aw == "none":
        assert xi[-1] == pytest.approx(10.0, rel=1e-9)               # winds up: 2 t
    elif aw == "clamping":
        assert 1.0 <= xi[-1] <= 1.0 + 2e-3 + 1e-9                    # stops at the limit (band)
    else:
        # I e + Kb (u_sat - u) = 0  ->  u = 1 + I e / Kb = 1.5
        assert raw[-1] == pytest.approx(1.5, rel=1e-6)


def test_reference_blocks():
    t = ca.SX.sym("t")
    b = Blocks()
    step = signal_block({"type": "step", "time": 1.0, "initial": 2.0, "final": 5.0}, "s", t, b, {})
    ramp = signal_block({"type": "ramp", "start_time": 1.0, "slope": 2.0, "initial": 1.0,
                         "final": 4.0}, "r", t, b, {})
    table = signal_block({"type": "table", "time": [0.0, 2.0, 4.0], "value": [0.0, 10.0, 6.0]},
                         "tb", t, b, {})
    ang = signal_block({"type": "constant", "value_deg": 30.0}, "a", t, b, {}, angle=True)
    f = ca.Function("f", [t, b.q], [ca.vertcat(step, ramp, table, ang)])
    ev = lambda tt: np.array(f(tt, b.q_values)).ravel()
    assert np.allclose(ev(0.5), [2, 1, 2.5, math.pi / 6])
    assert np.allclose(ev(1.5), [5, 2, 7.5, math.pi / 6])
    assert np.allclose(ev(3.0), [5, 4, 8.0, math.pi / 6])      # ramp held at 'final'
    assert np.allclose(ev(9.0), [5, 4, 6.0, math.pi / 6])      # table held after the last point


def test_expression_errors_name_the_signal():
    names = {"jetpack.v_y": ca.SX.sym("a"), "auv.y": ca.SX.sym("b")}
    with pytest.raises(InputError, match="did you mean 'jetpack.v_y'"):
        parse_expr("jetpack.v_z + 1", names, "ref")
    with pytest.raises(InputError, match="not allowed"):
        parse_expr("__import__('os')", names, "ref")
    with pytest.raises(InputError, match="type"):
        signal_block({"type": "stepp", "final": 1}, "ref", ca.SX.sym("t"), Blocks(), {})
    with pytest.raises(InputError, match="'N'"):
        pid({"measure": "t", "reference": 1, "D": 1.0}, "c", ca.SX.sym("t"), Blocks(),
            {"t": ca.SX.sym("t")}, (0, 1))
