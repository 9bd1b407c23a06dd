"""The symbolic models: published formulas, numeric/symbolic use, units and symmetry."""
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import brentq

from jetocp import default, models, thesis
from jetocp.models import darcy_function


# --- friction: Appendix A formulas typed from the literature, at tabulated points --------------
RE = [4e3, 1e4, 6e4, 1e5, 7.07e5, 1e6, 1e7, 1e8]
RR = [0.0, 1e-6, 7e-4, 1e-3, 1e-2]


def colebrook_brent(Re, rr):
    g = lambda f: 1 / math.sqrt(f) + 2 * math.log10(rr / 3.7 + 2.51 / (Re * math.sqrt(f)))
    return brentq(g, 1e-4, 1.0, xtol=1e-16, rtol=1e-15)


@pytest.mark.parametrize("Re", RE)
@pytest.mark.parametrize("rr", RR)
def test_friction_formulas(Re, rr):
    assert float(darcy_function("laminar")(Re, rr)) == pytest.approx(64 / Re, rel=1e-14)
    assert float(darcy_function("blasius")(Re, rr)) == pytest.approx(0.316 * Re ** -0.25, rel=1e-14)
    sj = 0.25 / math.log10(rr / 3.7 + 5.74 / Re ** 0.9) ** 2
    assert float(darcy_function("swamee_jain")(Re, rr)) == pytest.approx(sj, rel=1e-13)
    ha = (-1.8 * math.log10((rr / 3.7) ** 1.11 + 6.9 / Re)) ** -2
    assert float(darcy_function("haaland")(Re, rr)) == pytest.approx(ha, rel=1e-13)
    f = float(darcy_function("colebrook")(Re, rr))
    residual = 1 / math.sqrt(f) + 2 * math.log10(rr / 3.7 + 2.51 / (Re * math.sqrt(f)))
    assert abs(residual) <= 1e-12
    assert f == pytest.approx(colebrook_brent(Re, rr), rel=1e-12)


def test_friction_known_values():
    # Moody-chart values quoted in textbooks (to their printed precision)
    assert float(darcy_function("blasius")(1e5, 0)) == pytest.approx(0.0178, abs=5e-5)
    assert float(darcy_function("colebrook")(1e5, 0)) == pytest.approx(0.0180, abs=1e-4)
    # Sec 5.3.4: Re 707 222 with 0.07 mm on a 100 mm hose gives "approximately 0.0185"
    assert float(darcy_function("colebrook")(707222.35, 0.0007)) == pytest.approx(0.0185, abs=6e-4)


# --- numbers from the dissertation --------------------------------------------------------------
def test_thesis_hover_numbers():
    P = thesis()
    M, p = models(P), P.vector()
    A1, A_T, A_j = (float(a) for a in M.areas(p))
    m = float(M.mass(10, p))
    mdot = math.sqrt(P.env.rho * A_T * P.env.g * m)
    h = M.hydraulics(mdot=mdot, z=10, v_i=0, p=p)
    assert mdot == pytest.approx(56.1, abs=0.05)                  # Sec 6.3.4
    assert float(h["vh"]) == pytest.approx(7.14, abs=0.005)        # Sec 5.3.2
    assert float(h["vj"]) == pytest.approx(14.3, abs=0.05)         # Sec 5.3.1
    assert float(h["Re"]) == pytest.approx(707222.35, abs=0.01)    # Sec 5.3.4, to its 2 decimals
    assert m * P.env.g == pytest.approx(1603, abs=0.5)             # Sec 5.3.3
    # Fig 6.4: 1600 N at 56.1 kg/s from rest
    assert float(M.thrust(56.1, 0, p)[0]) == pytest.approx(1600, rel=0.005)


def test_auv_buoyancy_and_weight():
    P = thesis()
    out = models(P).auv_3d(x=[0] * 6, u=[0, 0, 0], p=P.vector())
    assert float(out["F_B"]) == pytest.approx(1382.15, abs=0.005)   # Fig 6.28
    assert float(out["W"]) == pytest.approx(1177.2, abs=1e-9)       # Fig 6.28
    # the default takes the volume of its 2 m x 0.3 m hull
    D = default()
    out = models(D).auv_3d(x=[0] * 6, u=[0, 0, 0], p=D.vector())
    assert float(out["F_B"]) == pytest.approx(1000 * 9.81 * math.pi * 0.15 ** 2 * 2, rel=1e-12)


def test_propeller_forms_fig_6_27():
    # Fig 6.27: about 308 kg/s gives about 5500 N at 15 m/s; Eq 4.10 does, the factor-2 form doubles it
    for form, factor in (("eq4_10", 1), ("momentum", 2)):
        P = thesis().override({"model.propeller": form})
        F = float(models(P).auv_1d(x=[0, 15], u=[308], p=P.vector())["F_prop"])
        assert F == pytest.approx(factor * 308 * (308 / (1000 * 0.0094) - 15), rel=1e-12)
    P = thesis()
    assert float(models(P).auv_1d(x=[0, 15], u=[308], p=P.vector())["F_prop"]) == \
        pytest.approx(5500, rel=0.01)


# --- use as numbers, arrays and symbols ---------------------------------------------------------
def test_numeric_map_and_symbolic_agree():
    P = default()
    M, p = models(P), P.vector()
    mdot = np.linspace(20, 110, 7)
    z = np.linspace(0, 15, 7)
    F = M.hydraulics.map(7)
    out = F(mdot=mdot[None, :], z=z[None, :], v_i=0, p=np.tile(p[:, None], (1, 7)))
    for i in range(7):
        single = M.hydraulics(mdot=mdot[i], z=z[i], v_i=0, p=p)
        for key in ("P_hyd", "h_pump", "f"):
            assert float(out[key][i]) == pytest.approx(float(single[key]), rel=1e-14)
    # symbolic: gradient of pump power w.r.t. D1 exists and matches a finite difference
    s = ca.MX.sym("s", len(p))
    e = M.hydraulics(mdot=60, z=10, v_i=0, p=s)["P_hyd"]
    g = ca.Function("g", [s], [ca.gradient(e, s)])(p)
    i = P.vector().tolist().index(P.jetpack.D1)
    dp = np.zeros_like(p); dp[i] = 1e-7
    fd = (float(M.hydraulics(mdot=60, z=10, v_i=0, p=p + dp)["P_hyd"]) -
          float(M.hydraulics(mdot=60, z=10, v_i=0, p=p - dp)["P_hyd"])) / 2e-7
    assert float(g[i]) == pytest.approx(fd, rel=1e-5)


def test_doubling_air_density_doubles_drag():
    for P in (thesis(), default()):
        Q = P.override({"env.rho_air": 2 * P.env.rho_air})
        for v in (-12.0, 3.0, 15.0):
            d1 = float(models(P).drag(v, 10, P.vector())[0])
            d2 = float(models(Q).drag(v, 10, Q.vector())[0])
            assert d2 == pytest.approx(2 * d1, rel=1e-14)


def test_drag_sign_conventions():
    P = default()
    assert float(models(P).drag(-10, 5, P.vector())[0]) < 0      # opposes motion
    T = P.override({"model.drag_sign": "thesis"})
    assert float(models(T).drag(-10, 5, T.vector())[0]) > 0      # the printed v² does not


def test_average_drag_with_hose_eq_6_8():
    P = thesis().override({"model.drag": "hose_average_frozen"})
    CdA = float(models(P).drag(1, 3, P.vector())[1])
    # C_Dav 1.06 on A_total 1.55 m² (Sec 6.2.4)
    assert CdA / 1.55 == pytest.approx(1.06, abs=0.005)
    assert CdA == pytest.approx(1.16 * 0.55 + 1.0 * 10 * 0.1, rel=1e-14)


@settings(max_examples=40, deadline=None)
@given(v=st.floats(0.5, 30), psi=st.floats(-3.1, 3.1), alpha=st.floats(-0.7, 0.7),
       mdot=st.floats(30, 110), z=st.floats(0.5, 20))
def test_3d_reduces_to_2d_along_yaw(v, psi, alpha, mdot, z):
    """Symmetry: a 3D flight along yaw psi is the 2D flight rotated by psi."""
    P = default()
    M, p = models(P), P.vector()
    x2 = M.jetpack_2d_free(x=[0, z, v, 0.3], u=[mdot, alpha], p=p)["xdot"]
    x3 = M.jetpack_3d_free(x=[0, 0, z, v * math.cos(psi), v * math.sin(psi), 0.3],
                           u=[mdot, alpha, psi], p=p)["xdot"]
    x2, x3 = np.array(x2).ravel(), np.array(x3).ravel()
    assert x3[3] == pytest.approx(x2[2] * math.cos(psi), abs=1e-9)
    assert x3[4] == pytest.approx(x2[2] * math.sin(psi), abs=1e-9)
    assert x3[5] == pytest.approx(x2[3], abs=1e-9)


def test_surface_holds_the_pack():
    P = thesis()
    M, p = models(P), P.vector()
    # thrust below weight on the surface: stays put
    xd = np.array(M.jetpack_1d(x=[0, 0], u=[20], p=p)["xdot"]).ravel()
    assert xd.tolist() == [0, 0]
    # thrust above weight: lifts off
    xd = np.array(M.jetpack_1d(x=[0, 0], u=[45], p=p)["xdot"]).ravel()
    assert xd[1] > 0
    # in flight the surface logic is inactive
    a = np.array(M.jetpack_1d(x=[5, -1], u=[20], p=p)["xdot"]).ravel()
    b = np.array(M.jetpack_1d_free(x=[5, -1], u=[20], p=p)["xdot"]).ravel()
    assert a.tolist() == b.tolist()


@pytest.mark.parametrize("friction", ["fixed", "laminar", "blasius", "swamee_jain", "haaland", "colebrook"])
def test_hydraulics_finite_down_to_zero_flow(friction):
    """Turbulent correlations are used only where they hold; below Re 2300 the laminar law, so a
    stopped or trickling pump gives finite heads and exactly zero power, not NaN."""
    P = default().override({"model.friction": friction})
    M, p = models(P), P.vector()
    for mdot in (0.0, 1e-9, 1e-4, 0.05, 0.2, 1.0, 60.0):
        h = {k: float(v) for k, v in M.hydraulics(mdot=mdot, z=5, v_i=0, p=p).items()}
        assert all(math.isfinite(v) for v in h.values()), (mdot, h)
        if friction != "fixed" and h["Re"] < 2300:
            nu, L, D1 = P.env.nu, P.hydraulics.L, P.jetpack.D1
            assert h["h_loss"] == pytest.approx(32 * nu * L * h["vh"] / (P.env.g * D1 ** 2), rel=1e-12, abs=1e-300)
    assert float(M.hydraulics(mdot=0.0, z=5, v_i=0, p=p)["P_hyd"]) == 0.0
