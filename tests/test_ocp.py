"""Trajectory optimisation: boundary conditions against the closed forms, transcriptions against
each other, mesh convergence, independent re-simulation, optimality cross-checks (each optimum is
best at its own objective), re-solve = fresh solve, infeasible problems rejected."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from jetocp import steady
from jetocp.errors import InputError, SolverError
from jetocp.ocp import (CodesignSpec, OCPSpec, TrajectoryProblem, Transcription,
                        optimise_trajectory, sizing_at_hover)
from jetocp.params import default, thesis

TH = thesis()


@pytest.fixture(scope="module")
def canonical():
    """The canonical problem (thesis, z_f 10 m, 50 kg/s², T free in [1, 60] s), N = 100."""
    prob = TrajectoryProblem(TH, OCPSpec(), Transcription(N=100))
    return prob, prob.solve()


def test_canonical_boundary_conditions_match_closed_forms(canonical):
    _, r = canonical
    assert r.success, r.status
    # ṁ(0) = take-off flow sqrt(ρ A2 g m_dry) (Eq 3.50), ṁ(T) = hover flow (Eq 3.16)
    A2 = math.pi * 0.05 ** 2 / 4
    assert r.states["mdot"][0] == pytest.approx(math.sqrt(1000 * A2 * 9.81 * 77), rel=1e-7)
    m10 = 77 + 1.1 * 1000 * math.pi * 0.1 ** 2 / 4 * 10
    assert r.states["mdot"][-1] == pytest.approx(math.sqrt(1000 * A2 * 9.81 * m10), rel=1e-7)
    assert r.states["mdot"][-1] == pytest.approx(56.1, abs=0.01)          # Run 2 (Model 2, Fig 6.7-6.8): ṁ -> 56.1 kg/s
    assert r.states["z"][-1] == pytest.approx(10.0, abs=1e-9)
    assert r.states["v_z"][[0, -1]] == pytest.approx([0, 0], abs=1e-9)
    # bounds hold at every node
    assert r.states["z"].min() >= -1e-9
    assert np.abs(r.controls["mdot_rate"]).max() <= 50 + 1e-6
    assert 0 <= r.states["mdot"].min() and r.states["mdot"].max() <= 116 + 1e-9
    assert 1.0 <= r.final_time_s <= 60.0


def test_canonical_resimulated_with_independent_integrator(canonical):
    _, r = canonical
    v = r.verification
    assert v["resim_final_error"] < 1e-3            # the criterion
    assert v["resim_final_error"] < 1e-8            # what collocation actually achieves here
    assert v["resim_energy_rel_diff"] < 1e-6        # energy quadrature vs DOP853 quadrature


def test_energy_is_the_integral_of_the_hydraulic_power(canonical):
    _, r = canonical
    # trapezoid on the node values of ṁ g h_pump (independent of the collocation quadrature)
    P, t = r.signals["pump_power_W"], r.t
    E = np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(t))
    assert E == pytest.approx(r.energy_J, rel=2e-3)


def test_energy_converges_with_the_mesh():
    E = {}
    for N in (50, 100, 200):
        r = TrajectoryProblem(TH, OCPSpec(), Transcription(N=N)).solve(verify=False)
        assert r.success
        E[N] = r.energy_J
    d1, d2 = abs(E[50] - E[100]), abs(E[100] - E[200])
    assert d2 < d1                                        # differences shrink
    assert d2 / E[200] < 1e-4


@pytest.mark.parametrize("tr", [
    Transcription(method="collocation", scheme="radau", degree=3, N=100),
    Transcription(method="collocation", scheme="legendre", degree=2, N=100),
    Transcription(method="multiple_shooting", integrator="rk4", substeps=2, N=100),
    Transcription(method="multiple_shooting", integrator="cvodes", N=20),
], ids=["radau3", "legendre2", "ms-rk4", "ms-cvodes"])
def test_transcriptions_agree(canonical, tr):
    _, ref = canonical
    r = TrajectoryProblem(TH, OCPSpec(), tr).solve()
    assert r.success, r.status
    assert r.energy_J == pytest.approx(ref.energy_J, rel=5e-3)     # the 0.5 %
    # degree 2 lands on a neighbouring local optimum (E +0.35 %, T +1 % at N = 100; see
    # docs/optimal_control.md), the others on the same one
    assert r.final_time_s == pytest.approx(ref.final_time_s, rel=1.5e-2 if tr.degree == 2
                                           and tr.method == "collocation" else 2e-3)
    assert r.resim_final_error < 1e-3


def test_each_optimum_is_best_at_its_own_objective():
    """With a loose rate limit energy and time trade off: the energy optimum uses less energy,
    the time optimum less time. (At 50 kg/s² the climb is rate-limited and both coincide.)"""
    spec = OCPSpec(mdot_rate_max=1000.0)
    prob = TrajectoryProblem(TH, spec, Transcription(N=80))
    rE = prob.solve(verify=False)
    rT = TrajectoryProblem(TH, spec.replace(minimise="time"), Transcription(N=80)).solve(
        verify=False)
    assert rE.success and rT.success
    assert rE.energy_J < rT.energy_J * (1 - 1e-3)
    assert rT.final_time_s < rE.final_time_s * (1 - 1e-3)
    # mixed objective lies between them in both measures
    rM = TrajectoryProblem(TH, spec.replace(minimise="mixed", time_price=20e3),
                           Transcription(N=80)).solve(verify=False)
    assert rE.energy_J <= rM.energy_J <= rT.energy_J
    assert rT.final_time_s <= rM.final_time_s <= rE.final_time_s


def test_rate_limited_climb_min_energy_equals_min_time(canonical):
    _, r = canonical
    rT = TrajectoryProblem(TH, OCPSpec(minimise="time"), Transcription(N=100)).solve(
        verify=False)
    assert rT.final_time_s == pytest.approx(r.final_time_s, rel=1e-5)
    # the optimal control rides the rate limit almost everywhere (bang-bang in dṁ/dt)
    assert np.mean(np.abs(np.abs(r.controls["mdot_rate"]) - 50) < 1e-2) > 0.8


def test_fixed_time_costs_more_and_keeps_T(canonical):
    prob, r = canonical
    rf = prob.solve(spec=prob.spec.replace(T_min=10.0, T_max=10.0), verify=False)
    assert rf.success
    assert rf.final_time_s == pytest.approx(10.0, abs=1e-9)
    assert rf.energy_J > r.energy_J


def test_jet_velocity_path_limit(canonical):
    _, r = canonical
    spec = OCPSpec(jet_velocity_max=15.0)
    rj = TrajectoryProblem(TH, spec, Transcription(N=100)).solve()
    assert rj.success
    assert rj.signals["jet_velocity_m_s"].max() <= 15.0 + 1e-6
    assert r.signals["jet_velocity_m_s"].max() > 15.0      # the limit actually bites
    assert rj.energy_J > r.energy_J
    # vj = ṁ/(ρ·2·A2) (App. B): the flow is capped at 15 ρ 2 A2
    cap = 15.0 * 1000 * 2 * math.pi * 0.05 ** 2 / 4
    assert rj.peak_mass_flow_kg_s <= cap + 1e-4


def test_warm_resolve_equals_fresh_solve(canonical):
    prob, r = canonical
    for spec, params in ((prob.spec.replace(z_f=15.0), TH),
                         (prob.spec.replace(mdot_rate_max=40.0), TH),
                         (prob.spec, TH.override({"jetpack.m_dry": 90.0}))):
        rw = prob.solve(params=params, spec=spec, warm=r, verify=False)
        rc = TrajectoryProblem(params, spec, Transcription(N=100)).solve(verify=False)
        assert rw.success and rc.success
        assert rw.energy_J == pytest.approx(rc.energy_J, rel=1e-6)
        assert rw.final_time_s == pytest.approx(rc.final_time_s, rel=1e-5)
        assert rw.iterations < r.iterations


@settings(max_examples=8, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(m_dry=st.floats(60, 110), z_f=st.floats(3, 15), rate=st.floats(30, 120))
def test_random_problems_reach_their_hover(canonical, m_dry, z_f, rate):
    prob, r = canonical
    params = TH.override({"jetpack.m_dry": m_dry})
    res = prob.solve(params=params, spec=prob.spec.replace(z_f=z_f, mdot_rate_max=rate),
                     warm=r)
    assert res.success, res.status
    assert res.states["mdot"][0] == pytest.approx(steady.takeoff_mdot(params), rel=1e-6)
    assert res.states["mdot"][-1] == pytest.approx(steady.hover_mdot(params, z_f), rel=1e-6)
    assert res.resim_final_error < 1e-3
    # the climb needs more than the hover flow at some point, never more than the cap
    assert steady.hover_mdot(params, z_f) < res.peak_mass_flow_kg_s <= 116 + 1e-9


def test_transition_2d_ends_in_steady_cruise():
    spec = OCPSpec(model="jetpack_2d", start="hover", z0=10, end="cruise", v_f=15, z_min=9)
    r = TrajectoryProblem(TH, spec, Transcription(N=60)).solve()
    assert r.success, r.status
    mdot_c, alpha_c = steady.cruise_from_speed(TH, 10.0, 15.0)       # Eq 3.76 closed form
    assert r.states["mdot"][-1] == pytest.approx(mdot_c, rel=1e-6)
    assert r.states["alpha"][-1] == pytest.approx(alpha_c, rel=1e-6)
    assert r.states["v_x"][-1] == pytest.approx(15.0, abs=1e-9)
    assert r.states["z"].min() >= 9 - 1e-9
    assert np.abs(r.states["alpha"]).max() <= math.radians(45) + 1e-9
    assert r.resim_final_error < 1e-3


def test_transition_3d_heads_along_the_yaw():
    spec = OCPSpec(model="jetpack_3d", start="hover", z0=10, end="cruise", v_f=15, z_min=9,
                   heading_f=math.radians(20))
    r = TrajectoryProblem(TH, spec, Transcription(N=40)).solve()
    assert r.success, r.status
    assert r.states["psi"][-1] == pytest.approx(math.radians(20), abs=1e-9)
    assert math.atan2(r.states["v_y"][-1], r.states["v_x"][-1]) == pytest.approx(
        math.radians(20), abs=1e-9)
    mdot_c, alpha_c = steady.cruise_from_speed(TH, 10.0, 15.0)
    assert r.states["mdot"][-1] == pytest.approx(mdot_c, rel=1e-6)
    assert r.resim_final_error < 1e-3


def test_codesign_beats_fixed_sizes_and_meets_the_sizing_conditions():
    cd = CodesignSpec(grid_D1=0, grid_D2=0)
    tr = Transcription(N=40)
    r = optimise_trajectory(TH, OCPSpec(), tr, cd, mesh_check=False)
    D1, D2 = r.design["D1_m"], r.design["D2_m"]
    assert 0.08 - 1e-9 <= D1 <= 0.15 + 1e-9 and 0.03 - 1e-9 <= D2 <= 0.08 + 1e-9
    s = sizing_at_hover(TH.override({"jetpack.D1": D1, "jetpack.D2": D2}), 10.0)
    assert s["jet_velocity_m_s"] <= 15 + 1e-6 and s["hose_velocity_m_s"] <= 7.5 + 1e-6
    assert s["weight_ratio"] >= 1.5 - 1e-6 and s["pump_pressure_abs_Pa"] <= 4e5 * (1 + 1e-6)
    assert s["reynolds"] >= 6e4
    # no fixed size around the optimum (each solved as a plain trajectory problem) does better
    for dD1 in (-0.004, 0, 0.004):
        for dD2 in (-0.003, 0, 0.003):
            p = TH.override({"jetpack.D1": D1 + dD1, "jetpack.D2": D2 + dD2})
            if sizing_at_hover(p, 10.0)["jet_velocity_m_s"] > 15:
                continue
            rf = TrajectoryProblem(p, OCPSpec(), tr).solve(verify=False)
            assert rf.success
            assert rf.energy_J >= r.energy_J * (1 - 1e-7)


def test_default_preset_takeoff_costs_more_than_thesis(canonical):
    """Consistent exit area (2 nozzles for thrust too) halves the thrust per flow²: the hover
    flow rises by √2 and the take-off energy roughly triples."""
    _, r = canonical
    rd = TrajectoryProblem(default(), OCPSpec(), Transcription(N=60)).solve()
    assert rd.success
    assert rd.states["mdot"][-1] == pytest.approx(steady.hover_mdot(default(), 10.0), rel=1e-6)
    assert rd.energy_J > 2 * r.energy_J


# --- problems that cannot be solved -------------------------------------------------------
@pytest.mark.parametrize("spec, words", [
    (OCPSpec(T_min=20, T_max=10), ["T range is empty", "T_min_s"]),
    (OCPSpec(mdot_max=50.0), ["hover flow", "mdot_max_kg_s"]),
    (OCPSpec(mdot_max=30.0), ["take-off flow", "mdot_max_kg_s"]),
    (OCPSpec(mdot_max=steady.hover_mdot(TH, 10.0)), ["climbing", "56.10"]),
    (OCPSpec(jet_velocity_max=12.0), ["jet velocity", "jet_velocity_max_m_s"]),
    (OCPSpec(mdot_rate_max=0.1, T_max=60), ["mdot_rate_max_kg_s2", "T_max_s"]),
    (OCPSpec(z_f=10, z_min=12), ["z_min_m"]),
    (OCPSpec(end="cruise"), ["jetpack_2d"]),
    (OCPSpec(v_max=0.1), ["v_max_m_s = 0.1", "100 s > T_max_s = 60"]),
    (OCPSpec(minimise="time", T_min=10, T_max=10, T_guess=10), ["nothing to minimise"]),
    (OCPSpec(z_f=80.0), ["hover flow", "121.64 kg/s > mdot_max_kg_s = 116"]),
], ids=["T-empty", "hover>max", "takeoff>max", "no-climb-margin", "vj", "rate", "zmin",
        "cruise-1d", "vmax", "time-fixed-T", "beyond-116"])
def test_impossible_problems_are_rejected_before_solving(spec, words):
    with pytest.raises(InputError) as ei:
        TrajectoryProblem(TH, spec, Transcription(N=10))
    for w in words:
        assert w in str(ei.value)


def test_transcription_fields_are_checked():
    with pytest.raises(InputError, match=r"N = 1: out of range, expected \[2"):
        Transcription(N=1)
    with pytest.raises(InputError, match="method"):
        Transcription(method="pseudospectral")
    with pytest.raises(InputError, match="scheme"):
        Transcription(scheme="chebyshev")


def test_non_converged_solve_is_a_failure_not_a_result():
    prob = TrajectoryProblem(TH, OCPSpec(), Transcription(N=40, max_iter=3))
    r = prob.solve()
    assert not r.success and "Maximum" in r.status
    assert r.resim_final_error is None                  # not verified, not reported as a result
    with pytest.raises(SolverError):
        optimise_trajectory(TH, OCPSpec(), Transcription(N=40, max_iter=3), mesh_check=False)


def test_infeasible_after_the_checks_is_reported_by_ipopt():
    """T = 2 s fixed: a full-throttle climb reaches 10 m in time, but not one that also stops
    there (the minimum time is 2.517 s) — decidable only by solving: IPOPT says infeasible."""
    with pytest.raises(SolverError, match="Infeasible|Restoration|Maximum|Converged_To"):
        optimise_trajectory(TH, OCPSpec(T_min=2.0, T_max=2.0, T_guess=2.0),
                            Transcription(N=30, max_iter=300), mesh_check=False)


def test_too_short_final_time_is_rejected_before_solving():
    """T_max = 1 s: even the full-throttle climb (flow ramped at 50 kg/s² from the take-off
    flow, never stopping) is below 10 m at 1.1 s. Independent check of that claim: with the
    thrust of the highest flow reachable by then and the lightest mass, z(1.1 s) < 10 m."""
    with pytest.raises(InputError) as ei:
        TrajectoryProblem(TH, OCPSpec(T_min=1.0, T_max=1.0, T_guess=1.0), Transcription(N=30))
    msg = str(ei.value)
    for w in ("T_max_s = 1", "too short", "z_f = 10", "mdot_rate_max_kg_s2 = 50"):
        assert w in msg
    # the same full-throttle climb integrated independently (scipy DOP853 on the model RHS)
    import re
    from scipy.integrate import solve_ivp
    from jetocp.models import models
    rhs, p, m0 = models(TH).jetpack_1d_free, TH.vector(), steady.takeoff_mdot(TH)
    sol = solve_ivp(lambda t, y: np.array(rhs(y, min(m0 + 50 * t, 116.0), p)[0]).ravel(),
                    (0, 1.1), [0.0, 0.0], method="DOP853", rtol=1e-10, atol=1e-10)
    z_reached = float(re.search(r"reaches only z = ([\d.]+) m", msg).group(1))
    assert z_reached == pytest.approx(sol.y[0, -1], abs=0.01)
    assert sol.y[0, -1] < 10
    # the problem 10 % longer than the bound's horizon is not rejected by it
    TrajectoryProblem(TH, OCPSpec(T_min=2.0, T_max=2.0, T_guess=2.0), Transcription(N=10))


def test_pump_power_path_limit(canonical):
    _, r = canonical
    rp = TrajectoryProblem(TH, OCPSpec(power_max=19.7e3), Transcription(N=100)).solve()
    assert rp.success
    assert r.peak_power_W > 19.7e3                          # the limit bites ...
    assert rp.signals["pump_power_W"].max() <= 19.7e3 * (1 + 1e-6)   # ... and holds
    assert rp.energy_J > r.energy_J
    assert rp.resim_final_error < 1e-3
    with pytest.raises(InputError, match="power_max_W"):    # below the hover power at 10 m
        TrajectoryProblem(TH, OCPSpec(power_max=16e3), Transcription(N=10))


def test_resimulation_integrators_agree(canonical):
    """scipy DOP853 and the CVODES fallback (used where scipy is missing) see the same error."""
    from jetocp.ocp import resimulate
    _, r = canonical
    a, b = resimulate(r, integrator="scipy"), resimulate(r, rtol=1e-10, atol=1e-10,
                                                          integrator="cvodes")
    assert "DOP853" in a["resim_integrator"] and "CVODES" in b["resim_integrator"]
    assert a["resim_final_error"] < 1e-8 and b["resim_final_error"] < 1e-6
    assert a["resim_energy_J"] == pytest.approx(b["resim_energy_J"], rel=1e-7)


def test_docs_quote_the_numbers_the_code_produces(canonical):
    """docs/optimal_control.md cannot drift from the canonical result it reports."""
    import re
    from pathlib import Path
    text = (Path(__file__).resolve().parent.parent / "docs" / "optimal_control.md").read_text(
        encoding="utf-8")
    _, r = canonical
    row = re.search(r"\| collocation Legendre d=3 \| 100 \| ([\d.]+) \| ([\d.]+) \|", text)
    assert float(row.group(1)) == pytest.approx(r.energy_J, rel=1e-5)
    assert float(row.group(2)) == pytest.approx(r.final_time_s, rel=1e-5)
    assert f"{r.peak_power_W / 1e3:.2f} kW" in text


def test_sweep_chains_warm_starts_and_matches_fresh_solves(canonical):
    prob, r = canonical
    rs = prob.sweep("z_f", [6.0, 8.0, 12.0], warm=r)
    assert [x.success for x in rs] == [True] * 3
    E = [x.energy_J for x in rs]
    assert E[0] < E[1] < r.energy_J < E[2]                  # higher costs more
    fresh = TrajectoryProblem(TH, OCPSpec(z_f=12.0), Transcription(N=100)).solve(verify=False)
    assert E[2] == pytest.approx(fresh.energy_J, rel=1e-6)
    rm = prob.sweep("jetpack.m_dry", [70.0, 90.0], warm=r)
    assert rm[0].energy_J < r.energy_J < rm[1].energy_J     # heavier costs more
    with pytest.raises(InputError, match="sweep key"):
        prob.sweep("altitude", [1.0])


def test_low_degree_collocation_agrees_with_degree_3(canonical):
    """Degree 2 (Legendre and Radau) used to land 0.35 % / 0.63 % high at N = 100: a quadratic
    cannot follow the lift-off z ~ t³ and dipped below the surface bound at the first
    collocation point, delaying the take-off by one interval. Radau degree 1 (implicit Euler)
    dropped half of the energy quadrature (the τ = 0 weight)."""
    _, ref = canonical
    for scheme in ("legendre", "radau"):
        r = TrajectoryProblem(TH, OCPSpec(), Transcription(N=100, degree=2, scheme=scheme)
                              ).solve()
        assert r.success, r.status
        assert r.energy_J == pytest.approx(ref.energy_J, rel=1e-5), scheme
        assert r.final_time_s == pytest.approx(ref.final_time_s, rel=1e-5)
        assert r.resim_final_error < 1e-3
        assert r.states["z"].min() >= -1e-7
    r1 = TrajectoryProblem(TH, OCPSpec(), Transcription(N=100, degree=1, scheme="radau")
                           ).solve()
    # first order: the implicit-Euler states are off (the re-simulation says so, and the CLI
    # would exit 3), but the energy is now the quadrature of the trajectory it found
    P, t = r1.signals["pump_power_W"], r1.t
    assert r1.energy_J == pytest.approx(np.sum(P[1:] * np.diff(t)), rel=1e-9)   # right rectangle
    assert r1.energy_J == pytest.approx(ref.energy_J, rel=0.05)


def test_fixed_time_wait_on_the_surface_still_converges_at_degree_2():
    r = TrajectoryProblem(TH, OCPSpec(T_min=10.91, T_max=10.91, T_guess=10.91),
                          Transcription(N=100, degree=2)).solve(verify=False)
    assert r.success, r.status
    assert r.states["z"].min() >= -1e-7


def test_default_preset_near_zero_flow_is_well_defined(monkeypatch):
    """The mixed objective with a 200 kg/s² pump coasts at almost zero flow. Its pump power
    must stay defined there: the default preset's Colebrook friction was NaN below Re ≈ 1 (now
    laminar below Re 2300 in jetocp.models); the NLP's flow floor guards any correlation that
    is undefined at mdot_min."""
    import jetocp.ocp.conditions as ocp_mod      # flow_floor and the models it calls
    from jetocp.models import models
    D = default()
    spec = OCPSpec(minimise="mixed", time_price=20e3, mdot_rate_max=200.0)
    r = TrajectoryProblem(D, spec, Transcription(N=60)).solve()
    assert r.success, r.status
    assert r.states["mdot"].min() < 0.1                  # it does coast at (almost) no flow
    assert r.resim_final_error < 1e-3
    assert ocp_mod.flow_floor(TH, OCPSpec()) == 0.0      # finite at zero flow: no floor
    assert ocp_mod.flow_floor(D, OCPSpec()) == 0.0

    class NaNBelow:       # a model whose pump power is undefined below 2e-4 kg/s
        def __init__(self, real):
            self.real = real

        def hydraulics(self, mdot, z, v_i, p):
            out = dict(self.real.hydraulics(mdot=mdot, z=z, v_i=v_i, p=p))
            if mdot < 2e-4:
                out["P_hyd"] = float("nan")
            return out
    monkeypatch.setattr(ocp_mod, "models", lambda params: NaNBelow(models(params)))
    assert ocp_mod.flow_floor(D, OCPSpec()) == pytest.approx(1e-2)   # 10 x first finite 1e-3
    assert ocp_mod.flow_floor(D, OCPSpec(mdot_min=0.5)) == 0.5


def test_3d_heading_re_solve_equals_fresh_solve():
    """heading_f enters the end balance as an NLP parameter: a warm re-solve with another
    heading is the fresh problem (end velocity along it, same energy)."""
    spec = OCPSpec(model="jetpack_3d", start="hover", z0=10, end="cruise", v_f=15, z_min=9,
                   heading_f=math.radians(20))
    prob = TrajectoryProblem(TH, spec, Transcription(N=20))
    r = prob.solve(verify=False)
    s2 = spec.replace(heading_f=math.radians(110))
    rw = prob.solve(spec=s2, warm=r)
    rc = TrajectoryProblem(TH, s2, Transcription(N=20)).solve(verify=False)
    assert rw.success and rc.success
    assert rw.energy_J == pytest.approx(rc.energy_J, rel=1e-6)
    assert math.degrees(math.atan2(rw.states["v_y"][-1], rw.states["v_x"][-1])) == \
        pytest.approx(110, abs=1e-6)
    assert rw.resim_final_error < 1e-3


def test_altitude_above_the_hose_length_is_rejected_and_bounds_the_path():
    """The hose (hydraulics.L = 15 m) limits the altitude: a z_f above it is rejected before
    solving, naming the limit (as jetocp run and jetocp size do); with a longer hose the same
    target solves and the path stays below L."""
    with pytest.raises(InputError, match=r"z_f_m = 25 m is above the hose length hydraulics.L"):
        TrajectoryProblem(TH, OCPSpec(z_f=25.0), Transcription(N=10))
    with pytest.raises(InputError, match="z0_m = 16"):
        TrajectoryProblem(TH, OCPSpec(start="hover", z0=16.0, z_f=10.0), Transcription(N=10))
    long_hose = TH.override({"hydraulics.L": 30.0})
    r = TrajectoryProblem(long_hose, OCPSpec(z_f=25.0), Transcription(N=40)).solve()
    assert r.success and r.resim_final_error < 1e-3
    assert r.states["z"].max() <= 30.0 + 1e-9
    # at 15 m (= L) it still solves on the thesis preset
    r15 = TrajectoryProblem(TH, OCPSpec(z_f=15.0), Transcription(N=40)).solve()
    assert r15.success and r15.states["z"].max() <= 15.0 + 1e-7


def test_codesign_is_not_rejected_for_the_start_size():
    """mdot_max = 55 kg/s is below the hover flow of the start size (100/50 mm: 56.10 kg/s) but
    not of a smaller nozzle: the co-design must solve it, not reject it at the start size."""
    with pytest.raises(InputError, match="hover flow"):
        TrajectoryProblem(TH, OCPSpec(mdot_max=55.0), Transcription(N=10))
    r = optimise_trajectory(TH, OCPSpec(mdot_max=55.0), Transcription(N=40),
                            CodesignSpec(grid_D1=0, grid_D2=0), mesh_check=False)
    pd = TH.override({"jetpack.D1": r.design["D1_m"], "jetpack.D2": r.design["D2_m"]})
    assert r.design["D2_m"] < 0.05
    assert steady.hover_mdot(pd, 10.0) <= 55.0 * (1 + 1e-9)
    assert r.peak_mass_flow_kg_s <= 55.0 + 1e-6 and r.resim_final_error < 1e-3
