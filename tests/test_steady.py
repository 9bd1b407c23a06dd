"""Closed-form steady states (Ch 3-4) against the Newton equilibrium of the model RHS."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings, strategies as st

from jetocp import default, models, thesis
from jetocp import steady as S


@st.composite
def param_sets(draw):
    base = draw(st.sampled_from([thesis(), default()]))
    D1 = draw(st.floats(0.06, 0.20))
    over = {
        "jetpack.m_dry": draw(st.floats(40, 160)),
        "jetpack.kappa": draw(st.floats(1.0, 1.3)),
        "jetpack.D1": D1,
        "jetpack.D2": draw(st.floats(0.2, 0.9)) * D1,
        "jetpack.n_nozzles": draw(st.integers(1, 4)),
        "jetpack.C_Dh": draw(st.floats(0.5, 2.0)),
        "env.rho_air": draw(st.floats(0.8, 1.5)),
        "model.exit_area": draw(st.sampled_from(["thesis", "consistent"])),
        "model.drag": draw(st.sampled_from(["human", "hose_average", "hose_average_frozen"])),
        "model.ram_drag": draw(st.sampled_from(["speed", "vector"])),
    }
    return base.override(over)


REL = 1e-9


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(P=param_sets(), z=st.floats(0.0, 30.0), dim=st.sampled_from([1, 2, 3]))
def test_hover_closed_form_equals_equilibrium(P, z, dim):
    assert S.equilibrium_hover(P, z, dim=dim) == pytest.approx(S.hover_mdot(P, z), rel=REL)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(P=param_sets(), z=st.floats(0.5, 20.0), v=st.floats(2.0, 25.0), dim=st.sampled_from([2, 3]))
def test_cruise_closed_form_equals_equilibrium(P, z, v, dim):
    mdot, alpha = S.cruise_from_speed(P, z, v)
    # Newton starts 15 % / 30 % away from the closed form and must come back to it
    m2, a2 = S.equilibrium_cruise(P, z, v, dim=dim, guess=(1.15 * mdot, 0.7 * alpha))
    assert m2 == pytest.approx(mdot, rel=REL)
    assert a2 == pytest.approx(alpha, rel=REL, abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(P=param_sets(), z=st.floats(0.5, 20.0), alpha=st.floats(0.01, 0.6))
def test_fixed_alpha_cruise_is_an_equilibrium(P, z, alpha):
    mdot, v = S.cruise_from_alpha(P, z, alpha)
    xdot = np.array(models(P).jetpack_2d_free(x=[0, z, v, 0], u=[mdot, alpha], p=P.vector())["xdot"]).ravel()
    assert np.abs(xdot[2:]).max() < 1e-9
    # and the speed-based closed form returns the same alpha
    assert S.cruise_from_speed(P, z, v)[1] == pytest.approx(alpha, rel=1e-9)


@settings(max_examples=30, deadline=None)
@example(P=thesis(), vx=1.0, vy=5.9e-79, vz=0.0, form="eq4_10")   # found by hypothesis
@given(P=param_sets(), vx=st.floats(1, 20), vy=st.floats(-4, 4), vz=st.floats(-1, 1),
       form=st.sampled_from(["eq4_10", "momentum"]))
def test_auv_closed_form_equals_equilibrium(P, vx, vy, vz, form):
    P = P.override({"model.propeller": form})
    c = S.auv_cruise(P, vx, vy, vz)
    # Newton starts 20 % away in flow, at zero angles (at low speed the trim points the thrust
    # almost straight down, 83 deg from that start)
    mdot_p, dr, dd = S.equilibrium_auv(P, vx, vy, vz, guess=(0.8 * c["mdot_p_kg_s"], 0.0, 0.0))
    assert mdot_p == pytest.approx(c["mdot_p_kg_s"], rel=REL)
    # (dr, dd) and (dr + pi, pi - dd) or 2-pi shifts point the thrust the same way: compare the
    # thrust directions (Eq 4.45-4.47), not the angles
    e = lambda r_, d_: np.array([math.cos(d_) * math.cos(r_), math.cos(d_) * math.sin(r_), math.sin(d_)])
    assert np.allclose(e(dr, dd), e(c["delta_r_rad"], c["delta_d_rad"]), atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(P=param_sets(), z=st.floats(0.0, 30.0))
def test_altitude_from_flow_inverts_hover(P, z):
    assert S.altitude_from_flow(P, S.hover_mdot(P, z)) == pytest.approx(z, abs=1e-9)


def test_rhs_is_zero_at_trim():
    for P in (thesis(), default()):
        for dim in (1, 2, 3):
            ss = S.trim_hover(P, 7.0, dim=dim)
            f = models(P).dynamics(f"jetpack_{dim}d")
            assert np.abs(np.array(f(ss.x0, ss.u0, P.vector())[0])).max() < 1e-10
        for dim in (2, 3):
            ss = S.trim_cruise(P, 10.0, 15.0, dim=dim)
            xdot = np.array(models(P).dynamics(f"jetpack_{dim}d")(ss.x0, ss.u0, P.vector())[0]).ravel()
            n = len(xdot) // 2
            assert np.abs(xdot[n:]).max() < 1e-10  # accelerations vanish; positions advance


def test_linearisation_matches_finite_differences():
    P = thesis()
    ss = S.trim_cruise(P, 10.0, 15.0, dim=2)
    f = models(P).jetpack_2d_free
    h = 1e-6
    for j in range(4):
        dx = np.zeros(4); dx[j] = h
        col = (np.array(f(ss.x0 + dx, ss.u0, P.vector())[0]) - np.array(f(ss.x0 - dx, ss.u0, P.vector())[0])).ravel() / (2 * h)
        assert np.allclose(ss.A[:, j], col, rtol=1e-6, atol=1e-8)
    assert ss.states == ["x", "z", "v_x", "v_z"] and ss.inputs == ["mdot", "alpha"]
    # hover in 1D: a lightly damped oscillator; both poles in the left half plane
    hover = S.trim_hover(P, 10.0)
    assert np.all(hover.poles().real < 0)


def test_dissertation_steady_numbers():
    P = thesis()
    # Sec 6.2: cruise at 15 m/s and 10 m needs about 73 kg/s (Fig 6.17, 6.23)
    mdot, alpha = S.cruise_from_speed(P, 10, 15)
    assert mdot == pytest.approx(73, abs=0.5)
    # Run 3 (Fig 6.10-6.12): alpha = 3 deg fixed -> v_x 14.6 m/s, drag 84 N, mdot about 72 kg/s
    mdot3, v3 = S.cruise_from_alpha(P, 10, math.radians(3))
    assert v3 == pytest.approx(14.6, abs=0.05)
    assert float(models(P).drag(v3, 10, P.vector())[0]) == pytest.approx(84, abs=0.5)
    assert mdot3 == pytest.approx(72, abs=0.5)
    # Run 7 (Fig 6.26-6.28): v_xy 15, v_y 2 -> about 308 kg/s, 5500 N, F_z -205 N (Eq 4.10)
    a = S.auv_cruise(P, math.sqrt(15 ** 2 - 2 ** 2), 2.0)
    assert a["mdot_p_kg_s"] == pytest.approx(308, rel=0.01)
    assert a["thrust_N"] == pytest.approx(5500, rel=0.02)
    assert a["thrust_z_N"] == pytest.approx(-205, abs=0.5)
    # Eq 3.50 take-off flow, Eq 3.47: zero climb rate at the take-off flow
    assert S.first_order_climb(P, S.takeoff_mdot(P), 3.0)[0] == pytest.approx(0, abs=1e-12)


def test_no_drag_acceleration_eq_3_89():
    P = thesis().override({"env.rho_air": 0.0})
    alpha = 0.2
    z = 10.0
    m = float(models(P).mass(z, P.vector()))
    # thrust balancing weight vertically at rest: mdot from F_T cos(alpha) = m g
    _, A_T, _ = (float(a) for a in models(P).areas(P.vector()))
    mdot = math.sqrt(P.env.rho * A_T * m * P.env.g / math.cos(alpha))
    xdot = np.array(models(P).jetpack_2d_free(x=[0, z, 0, 0], u=[mdot, alpha], p=P.vector())["xdot"]).ravel()
    assert xdot[3] == pytest.approx(0, abs=1e-6)
    assert xdot[2] == pytest.approx(S.no_drag_acceleration(P, alpha), rel=1e-6)


def test_consistent_default_differs_as_documented():
    t, d = S.hover_point(thesis(), 10), S.hover_point(default(), 10)
    # twice the thrust area: sqrt(2) more flow for the same weight, and the jet slower
    assert d["mass_flow_kg_s"] / t["mass_flow_kg_s"] == pytest.approx(math.sqrt(2), rel=1e-12)
    assert d["thrust_N"] == pytest.approx(t["thrust_N"], rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(mdot=st.floats(60, 116), alpha=st.floats(0.05, 0.78),
       drag=st.sampled_from(["human", "hose_average_frozen"]))
def test_cruise_from_inputs_is_an_equilibrium(mdot, alpha, drag):
    """Run 5's saturated steady state: the closed form zeroes the RHS accelerations."""
    P = thesis().override({"model.drag": drag})
    v, z = S.cruise_from_inputs(P, mdot, alpha)
    if z <= 0:
        return  # the flow cannot hold level flight above the water at this angle
    xdot = np.array(models(P).jetpack_2d_free(x=[0, z, v, 0], u=[mdot, alpha], p=P.vector())["xdot"]).ravel()
    assert np.abs(xdot[2:]).max() < 1e-9
