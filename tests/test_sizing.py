"""Sizing (Chapter 5, Appendix B): the sweep against a literal transcription of Appendix B's MATLAB,
the dissertation's numbers, the consistent default, the NLP against independent checks
(fine grid, the analytic intersection of the active constraints, finite-difference re-solves)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from jetocp import sizing
from jetocp.errors import InputError, SolverError
from jetocp.params import default, thesis
from jetocp.steady import hover_point


def appendix_b(D1s, D2s, Z2=10.0):
    """Appendix B's MATLAB double loop, transcribed line by line (independent of jetocp)."""
    g, m_jetpack, m_pilot, kappa, rho, L = 9.81, 15, 62, 1.1, 1000, 15
    shape = (len(D1s), len(D2s))
    out = {k: np.zeros(shape) for k in ("MDOT", "V2", "V1", "RE", "Q", "T", "HL", "HP", "P",
                                        "POW", "T2W", "Ar1", "Ar2", "m_net")}
    for i, d1 in enumerate(D1s):
        A1 = 0.25 * math.pi * d1 ** 2
        for j, d2 in enumerate(D2s):
            A2 = 0.25 * math.pi * d2 ** 2
            m_dry = m_jetpack + m_pilot
            m_net = m_dry + kappa * rho * A1 * Z2
            m_dot = math.sqrt(m_net * g * rho * A2)
            vf = m_dot / (rho * 2 * A2)
            vh = m_dot / (rho * A1)
            Re = (vh * d1) / (1.01 * (10 ** -6))
            Q = vh * A1
            Ft = m_dot * vf
            h_loss = (0.02 * L * vh * vh) / (2 * d1 * 9.81)
            h_pump = 1.2 * (vf * vf) / (2 * g) + Z2 + h_loss
            p_pump = rho * g * h_pump
            for k, v in (("MDOT", m_dot), ("V2", vf), ("V1", vh), ("RE", Re), ("Q", Q),
                         ("T", Ft), ("HL", h_loss), ("HP", h_pump), ("P", p_pump),
                         ("POW", p_pump * Q / 1000), ("T2W", Ft / (m_dry * g)),
                         ("Ar1", math.sqrt(A1 * 4 / 3.14)), ("Ar2", math.sqrt(4 * A2 / 3.14)),
                         ("m_net", m_net)):
                out[k][i, j] = v
    return out


@pytest.fixture(scope="module")
def thesis_sweep():
    return sizing.sweep(thesis(), progress=False)


@pytest.fixture(scope="module")
def thesis_size():
    return sizing.size(thesis())


def test_thesis_sweep_equals_appendix_b(thesis_sweep):
    r = thesis_sweep
    assert r.grid.shape == (8, 6)
    np.testing.assert_allclose(r.D1, [0.08, 0.09, 0.10, 0.11, 0.12, 0.13, 0.14, 0.15], rtol=1e-15)
    np.testing.assert_allclose(r.D2, [0.03, 0.04, 0.05, 0.06, 0.07, 0.08], rtol=1e-15)
    ref = appendix_b(r.D1, r.D2)
    pairs = {"mass_flow_kg_s": "MDOT", "jet_velocity_m_s": "V2", "hose_velocity_m_s": "V1",
             "reynolds": "RE", "flow_rate_m3_s": "Q", "thrust_appB_N": "T", "head_loss_m": "HL",
             "pump_head_m": "HP", "pump_pressure_gauge_Pa": "P",
             "thrust_appB_to_dry_weight": "T2W", "total_mass_kg": "m_net"}
    for q, k in pairs.items():
        np.testing.assert_allclose(r.data[q], ref[k], rtol=1e-12, atol=0, err_msg=q)
    np.testing.assert_allclose(r.data["pump_power_W"] / 1000, ref["POW"], rtol=1e-12)
    np.testing.assert_allclose(r.data["pump_pressure_abs_Pa"], ref["P"] + 101325, rtol=1e-12)
    # Appendix B stores diameters as sqrt(4A/3.14), 3.14 for pi: its plot axes are 0.025 % off
    np.testing.assert_allclose(ref["Ar1"] / r.D1[:, None], math.sqrt(math.pi / 3.14), rtol=1e-12)
    # under the thesis convention App. B's "thrust" is half the weight it hovers (docs/differences.md #1)
    np.testing.assert_allclose(r.data["thrust_appB_N"] * 2, r.data["weight_N"], rtol=1e-12)
    np.testing.assert_allclose(r.data["thrust_N"], r.data["weight_N"], rtol=1e-12)


def test_thesis_choice_numbers(thesis_sweep):
    c = thesis_sweep.summary()["thesis_choice"]
    assert c["jet_velocity_m_s"] == pytest.approx(14.3, abs=0.05)         # Sec 5.3.1
    assert c["hose_velocity_m_s"] == pytest.approx(7.14, abs=0.005)       # Sec 5.3.2
    assert c["reynolds"] == pytest.approx(707222.35, abs=1.0)             # Sec 5.3.5
    assert c["weight_N"] == pytest.approx(1603, abs=0.5)                  # Sec 5.3.3
    assert c["weight_ratio"] == pytest.approx(1.9, abs=0.01)              # Sec 5.3.3
    assert c["mass_flow_kg_s"] == pytest.approx(56.1, abs=0.05)           # Table 6.1
    assert c["violated"] == []                                            # meets all five
    # The prose says 3.82 bar and 18.1 kW; Appendix B's own formulas give 3.984 bar (abs) and
    # 16.67 kW (Sec 6.3.4's Simulink: 16.5 kW). Kept as a documented deviation (docs/sizing.md).
    assert c["pump_pressure_abs_Pa"] == pytest.approx(3.984e5, rel=1e-3)
    assert c["pump_power_W"] == pytest.approx(16.667e3, rel=1e-3)
    assert abs(c["pump_pressure_abs_Pa"] / 1e5 - 3.82) > 0.15
    assert abs(c["pump_power_W"] / 1e3 - 18.1) > 1.4


def test_default_choice_fails_its_own_conditions():
    c = sizing.evaluate(default(), 0.10, 0.05, 10.0)
    assert c["mass_flow_kg_s"] == pytest.approx(79.3, abs=0.05)
    assert c["jet_velocity_m_s"] == pytest.approx(20.2, abs=0.05)
    assert c["hose_velocity_m_s"] == pytest.approx(10.1, abs=0.05)
    assert c["jet_velocity_m_s"] == pytest.approx(c["thrust_jet_velocity_m_s"], rel=1e-14)
    m = sizing._margins_at(default(), sizing.CHAPTER5, 0.10, 0.05, [10.0])
    assert {k for k, v in m.items() if v > 0} == {"jet_velocity", "hose_velocity", "pump_pressure"}


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(D1=st.floats(0.06, 0.2), ratio=st.floats(0.2, 0.9), z=st.floats(0.5, 30),
       m_dry=st.floats(40, 150), kappa=st.floats(1.0, 1.3), n=st.integers(1, 4),
       preset=st.sampled_from([thesis, default]),
       friction=st.sampled_from(["fixed", "colebrook", "haaland", "blasius"]))
def test_sweep_function_matches_steady_closed_forms(D1, ratio, z, m_dry, kappa, n, preset,
                                                     friction):
    """The mapped Function against steady.hover_point (Eq 3.16 closed form, numeric path)."""
    p = preset().override({"jetpack.D1": D1, "jetpack.D2": D1 * ratio, "jetpack.m_dry": m_dry,
                           "jetpack.kappa": kappa, "jetpack.n_nozzles": n,
                           "model.friction": friction})
    q = sizing.evaluate(p, D1, D1 * ratio, z)
    hp = hover_point(p, z)
    for k in sizing.QUANTITIES:
        if k in hp:
            assert q[k] == pytest.approx(hp[k], rel=1e-11), k
    assert q["thrust_N"] == pytest.approx(q["weight_N"], rel=1e-12)   # hover: thrust = weight


def test_compiled_equals_virtual_machine():
    p = default()
    d1 = np.linspace(0.08, 0.15, 300)
    d2 = np.linspace(0.03, 0.08, 300)
    vm, how_vm = sizing._eval_points(p, d1, d2, 10.0, compile=False)
    cc, how_cc = sizing._eval_points(p, d1, d2, 10.0, compile=True)
    assert how_vm == "casadi-vm"
    assert how_cc == "compiled-c", how_cc    # gcc is part of the build environment
    np.testing.assert_allclose(cc, vm, rtol=1e-14, atol=0)


def test_violated_column_independent(thesis_sweep):
    r = thesis_sweep
    ref = appendix_b(r.D1, r.D2)
    viol = r.violated()
    for i in range(8):
        for j in range(6):
            expect = set()
            if ref["V2"][i, j] > 15:
                expect.add("jet_velocity")
            if ref["V1"][i, j] > 7.5:
                expect.add("hose_velocity")
            if ref["m_net"][i, j] / (ref["m_net"][i, j] - 77) < 1.5:
                expect.add("weight_ratio")
            if ref["P"][i, j] + 101325 > 4e5:
                expect.add("pump_pressure")
            if ref["RE"][i, j] < 6e4:
                expect.add("reynolds")
            if r.D2[j] >= r.D1[i]:          # (80, 80) mm: no nozzle can be as wide as its hose
                expect.add("geometry_D2_below_D1")
            assert set(viol[i, j]) == expect, (r.D1[i], r.D2[j])
            assert r.feasible[i, j] == (not expect)
    assert r.feasible.sum() == 5


def test_thesis_nlp_optimum(thesis_size):
    r = thesis_size
    assert r.status == "optimal"
    D1, D2 = r.design["D1"], r.design["D2"]
    # active: jet velocity and 4 bar; the optimum is their intersection, solved here
    # independently with Appendix B's formulas
    assert {a["name"] for a in r.active_constraints} == {"jet_velocity", "pump_pressure"}
    from scipy.optimize import fsolve

    def F(x):
        ref = appendix_b([x[0]], [x[1]])
        return [ref["V2"][0, 0] / 15 - 1, (ref["P"][0, 0] + 101325) / 4e5 - 1]
    sol = fsolve(F, [0.1, 0.05], xtol=1e-14)
    assert D1 == pytest.approx(sol[0], rel=1e-7) and D2 == pytest.approx(sol[1], rel=1e-7)
    ref = appendix_b([D1], [D2])
    assert r.quantities["pump_power_W"] == pytest.approx(ref["POW"][0, 0] * 1000, rel=1e-9)
    assert r.quantities["pump_power_W"] < 16.667e3    # beats the dissertation's choice
    # re-evaluated with the sweep Function: feasible
    assert max(r.margins.values()) <= 1e-8
    # no point of a 400 x 400 grid beats it
    sw = r.sweep
    assert sw.grid.shape == (400, 400)
    feas = sw.feasible
    assert feas.sum() > 1000
    assert sw.data["pump_power_W"][feas].min() >= r.objective_value * (1 - 1e-9)
    assert r.grid_check["agrees"]


def test_sensitivities_match_finite_differences(thesis_size):
    r = thesis_size
    p0 = thesis()
    for key in ("env.rho", "hydraulics.f", "jetpack.m_dry"):
        v = p0.get(key)
        h = 1e-3 * v
        up = sizing.size(p0.override({key: v + h}), nlp={"sensitivities": False})
        dn = sizing.size(p0.override({key: v - h}), nlp={"sensitivities": False})
        fd = (up.objective_value - dn.objective_value) / (2 * h)
        assert r.sensitivities[key]["dobj_dp"] == pytest.approx(fd, rel=1e-4), key
        fd_d1 = (up.design["D1"] - dn.design["D1"]) / (2 * h)
        assert r.sensitivities[key]["dD1_dp"] == pytest.approx(fd_d1, rel=1e-3, abs=1e-9), key
    # a limit: central difference of the jet velocity limit (+-0.001 m/s)
    v = [sizing.size(p0, constraints={"jet_velocity": {"max": 15.0 + s}},
                     nlp={"sensitivities": False}).objective_value for s in (1e-3, -1e-3)]
    d = (v[0] - v[1]) / 2e-3
    assert d < 0     # a looser limit lowers the power
    assert r.sensitivities["limit.jet_velocity.max"]["dobj_dp"] == pytest.approx(d, rel=1e-5)


def test_default_box_is_infeasible():
    r = sizing.size(default(), nlp={"check_grid_n": 200})
    assert r.status == "infeasible"
    inf = r.infeasibility
    assert {"jet_velocity", "hose_velocity"} <= set(inf["conflicting"])
    t = inf["max_violation"]
    assert 0.1 < t < 0.2
    # the least-violating claim, checked on a grid: no point violates less
    sw = sizing.sweep(default(), sizing.Grid(np.linspace(0.08, 0.15, 300),
                                             np.linspace(0.03, 0.08, 300)), progress=False)
    assert not sw.feasible.any()
    worst = np.max(np.stack(list(sw.margins.values())), axis=0)
    assert worst.min() >= t * (1 - 1e-6)
    # widening the box does not help: limits must change
    assert inf["wide_box"]["admits"] is False
    # relaxing jet velocity + pressure together admits a design; check it independently
    pair = inf["relax_limits"]["pairs"]["jet_velocity+pump_pressure"]
    assert pair["admits"]
    d = pair["design"]
    hp = hover_point(default().override({"jetpack.D1": d["D1"], "jetpack.D2": d["D2"]}), 10.0)
    assert hp["jet_velocity_m_s"] <= pair["needed"]["jet_velocity.max"] * (1 + 1e-7)
    assert hp["pump_pressure_abs_Pa"] <= pair["needed"]["pump_pressure.max"] * (1 + 1e-7)
    assert hp["hose_velocity_m_s"] <= 7.5 * (1 + 1e-7) and hp["weight_ratio"] >= 1.5 * (1 - 1e-7)


def test_relaxed_default_optimum_and_altitude_range():
    lims = {"jet_velocity": {"max": 20.0}, "hose_velocity": {"max": 10.0},
            "pump_pressure": {"max": 5e5}}
    r = sizing.size(default(), grid={"altitude_range_m": [2.0, 10.0], "n_altitudes": 3},
                    constraints=lims, nlp={"check_grid_n": 150, "sensitivities": False})
    assert r.status == "optimal" and r.grid_check["agrees"]
    # feasible at every hover altitude of the range, checked by the closed forms
    p = default().override({"jetpack.D1": r.design["D1"], "jetpack.D2": r.design["D2"]})
    for z in np.linspace(2, 10, 17):
        hp = hover_point(p, float(z))
        assert hp["jet_velocity_m_s"] <= 20 * (1 + 1e-7)
        assert hp["hose_velocity_m_s"] <= 10 * (1 + 1e-7)
        assert hp["pump_pressure_abs_Pa"] <= 5e5 * (1 + 1e-7)
        assert hp["weight_ratio"] >= 1.5 * (1 - 1e-7)


def test_nozzle_count_is_integer():
    lims = {"jet_velocity": {"max": 20.0}, "hose_velocity": {"max": 10.0},
            "pump_pressure": {"max": 5e5}}
    r = sizing.size(default(), constraints=lims,
                    nlp={"variables": ["D1", "D2", "n_nozzles"], "check_grid_n": 60,
                         "sensitivities": False})
    assert r.status == "optimal"
    assert r.design["n_nozzles"] == round(r.design["n_nozzles"])
    assert r.relaxation is not None


def test_non_convergence_is_an_error():
    with pytest.raises(SolverError, match="Maximum_Iterations_Exceeded"):
        sizing.size(thesis(), nlp={"max_iter": 1, "check_grid_n": 30})


@pytest.mark.parametrize("kw, words", [
    (dict(constraints={"x": {"quantity": "jet_speed", "max": 15}}), ["jet_speed", "unknown"]),
    (dict(constraints={"jet_velocity": {"max": -15}}), ["wrong sign", "> 0"]),
    (dict(constraints={"reynolds": {"min": 0}}), ["wrong sign"]),
    (dict(constraints={"jet_velocity": {"min": 20, "max": 15}}), ["min", "max"]),
    (dict(constraints={"foo": {"enabled": False}}), ["does not exist"]),
    (dict(constraints={"jet_velocity": {"maximum": 15}}), ["maximum", "max"]),
    (dict(constraints={"defaults": "thesis"}), ["defaults", "chapter5"]),
    (dict(grid={"D1_min": 0.15, "D1_max": 0.08, "D1_step": 0.01}), ["inverted"]),
    (dict(grid={"D1": []}), ["empty"]),
    (dict(grid={"D1": [0.1, 0.09]}), ["increasing"]),
    (dict(grid={"D2_min": 0.03, "D2_max": 0.08, "D2_step": -0.01}), ["step", "> 0"]),
    (dict(grid={"D2_min": -0.03, "D2_max": 0.08, "D2_step": 0.01}), ["> 0"]),
    (dict(grid={"altitude_m": -1}), ["altitude", ">= 0"]),
    (dict(grid={"altitude_range_m": [-1, 2]}), ["altitude_range_m"]),
    (dict(grid={"altitude_range_m": [10, 2]}), ["altitude_range_m"]),
    (dict(grid={"D3_min": 1}), ["D3_min", "unknown"]),
])
def test_bad_input(kw, words):
    with pytest.raises(InputError) as e:
        sizing.sweep(thesis(), progress=False, **kw)
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_constraint_editing():
    cs = sizing.constraints_from_spec({
        "jet_velocity": {"max": 20.0}, "reynolds": {"enabled": False},
        "power": {"quantity": "pump_power_W", "max": 2e4}})
    names = [c.name for c in cs]
    assert "reynolds" not in names and "power" in names
    assert [c for c in cs if c.name == "jet_velocity"][0].max == 20.0
    r = sizing.sweep(thesis(), constraints=cs, progress=False)
    assert np.array_equal(r.margins["power"] <= 1e-9, r.data["pump_power_W"] <= 2e4 * (1 + 1e-9))
    none = sizing.constraints_from_spec({"defaults": "none", "a": {"quantity": "reynolds",
                                                                   "min": 1e5}})
    assert [c.name for c in none] == ["a"]


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grid=st.dictionaries(st.sampled_from(["D1", "D1_min", "D1_max", "D1_step", "D1_n",
                                             "altitude_m", "altitude_range_m", "n_altitudes",
                                             "foo"]),
                            st.one_of(st.floats(allow_nan=True), st.integers(-5, 5),
                                      st.lists(st.floats(-1, 1), max_size=3), st.text(max_size=3),
                                      st.booleans()), max_size=4),
       cons=st.dictionaries(st.sampled_from(["jet_velocity", "new", "defaults"]),
                            st.one_of(st.dictionaries(st.sampled_from(["quantity", "max", "min",
                                                                       "enabled", "x"]),
                                                      st.one_of(st.floats(allow_nan=True),
                                                                st.text(max_size=4),
                                                                st.booleans()), max_size=3),
                                      st.text(max_size=3)), max_size=2))
def test_fuzz_tables(grid, cons):
    """Scenario tables either parse or raise a one-line InputError."""
    try:
        g = sizing.grid_from_spec(grid)
        sizing.constraints_from_spec(cons)
        sizing.nlp_from_spec({}, g)
    except InputError as exc:
        assert str(exc) and "\n" not in str(exc)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m_dry=st.floats(50, 120), kappa=st.floats(1.05, 1.2), vj_max=st.floats(12, 25),
       vh_max=st.floats(5, 12), p_max=st.floats(3e5, 7e5), z=st.floats(3, 15),
       preset=st.sampled_from([thesis, default]))
def test_nlp_never_beaten_by_grid(m_dry, kappa, vj_max, vh_max, p_max, z, preset):
    """Random problems: an 'optimal' answer is feasible and no grid point beats it; an
    'infeasible' answer has no feasible grid point and no grid point violates less."""
    p = preset().override({"jetpack.m_dry": m_dry, "jetpack.kappa": kappa})
    lims = {"jet_velocity": {"max": vj_max}, "hose_velocity": {"max": vh_max},
            "pump_pressure": {"max": p_max}}
    r = sizing.size(p, grid={"altitude_m": z}, constraints=lims,
                    nlp={"check_grid_n": 120, "sensitivities": False})
    sw = sizing.sweep(p, sizing.Grid(np.linspace(0.08, 0.15, 150), np.linspace(0.03, 0.08, 150),
                                     z), constraints=lims, progress=False)
    if r.status == "optimal":
        assert max(r.margins.values()) <= 1e-6
        feas = sw.feasible
        if feas.any():
            assert sw.data["pump_power_W"][feas].min() >= r.objective_value * (1 - 1e-7)
    else:
        assert not sw.feasible.any()
        worst = np.max(np.stack(list(sw.margins.values())), axis=0)
        assert worst.min() >= r.infeasibility["max_violation"] * (1 - 1e-6)
