"""Regression tests of the held-out audit: bad batch/table/--vary input, batch sets validated
by sample, references beyond reach (hose length, step/table levels), dt hints, line numbers of
keys that several tables share, and the library leaving the matplotlib backend alone."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from jetocp.cli import main
from jetocp.errors import InputError
from jetocp.simulate import simulate, simulate_batch

SC = Path(__file__).resolve().parent.parent / "scenarios"
RUN4 = SC / "model4_pid_2d.toml"
MC = SC / "batch_montecarlo_mass_kappa.toml"


def _err(capsys, argv, tmp_path) -> str:
    out = tmp_path / "o"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and not out.exists()
    return err


def test_batch_samples_zero_is_an_error_not_the_file_default(capsys, tmp_path):
    assert "samples = 0" in _err(capsys, ["batch", str(MC), "--samples", "0"], tmp_path)
    assert "samples = -1" in _err(capsys, ["batch", str(MC), "--samples", "-1"], tmp_path)


@pytest.mark.parametrize("vary,words", [
    (["jetpack.m_dry=60:110:5"], ["exactly two numbers", "3 fields"]),
    (["jetpack.m_dry=110:60"], ["LOW < HIGH"]),
    (["jetpack.m_dry=60:inf"], ["finite"]),
    (["jetpack.m_dry=60:70", "jetpack.m_dry=80:90"], ["varied twice"]),
])
def test_batch_vary_malformed(capsys, tmp_path, vary, words):
    argv = ["batch", str(RUN4), "--samples", "3"]
    for v in vary:
        argv += ["--vary", v]
    err = _err(capsys, argv, tmp_path)
    for w in words:
        assert w in err


@pytest.mark.parametrize("content,words", [
    (b"jetpack.m_dry,jetpack.m_dry\n70,71\n80,81\n", ["appears twice"]),
    (b"\xff\xfe\x00garbage\n", ["not UTF-8"]),
    (b"jetpack.m_dry,jetpack.kappa\n70,1.1\n80\n", ["line 3", "1 values, expected 2"]),
    (b"jetpack.m_dry\nabc\n", ["line 2", "'abc' is not a number"]),
    (b"jetpack.m_dry\nnan\n", ["non-finite"]),
    (b"", ["needs a header row"]),
])
def test_batch_bad_table(capsys, tmp_path, content, words):
    t = tmp_path / "sets.csv"
    t.write_bytes(content)
    err = _err(capsys, ["batch", str(RUN4), "--table", str(t)], tmp_path)
    for w in words:
        assert w in err
    assert "not a file" in _err(capsys, ["batch", str(RUN4), "--table", str(tmp_path)], tmp_path)


def test_batch_validates_every_set_and_names_the_sample():
    v = np.full(1000, 80.0)
    v[537] = -5.0                       # not on any stride of the sets checked before
    with pytest.raises(InputError, match=r"batch sample 537: jetpack.m_dry = -5"):
        simulate_batch(RUN4, {"jetpack.m_dry": v}, ["simulation.t_end=1"], progress=False)


@pytest.mark.parametrize("key,lo,hi,words", [
    ("jetpack.initial.z", -5.0, 0.0, ["below the water", "z >= 0"]),
    ("jetpack.inputs.mdot.reference.value", 5.0, 80.0, ["outside the actuator's reach"]),
    ("jetpack.inputs.mdot.N", -1.0, 1.0, ["jetpack.inputs.mdot.N", "out of range"]),
])
def test_batch_validates_block_parameters(key, lo, hi, words):
    with pytest.raises(InputError) as exc:
        simulate_batch(RUN4, {key: np.linspace(lo, hi, 4)}, ["simulation.t_end=1"],
                       progress=False)
    assert "batch sample" in str(exc.value)
    for w in words:
        assert w in str(exc.value)


@pytest.mark.parametrize("setting,words", [
    ("jetpack.inputs.mdot.reference=14.0", None),                                  # reachable
    ("jetpack.inputs.mdot.reference=16.0", ["above the hose length", "15 m"]),
    ('jetpack.inputs.mdot.reference={type="step",time=5.0,initial=10.0,final=200.0}',
     ["200 m", "outside the actuator's reach"]),
    ('jetpack.inputs.mdot.reference={type="table",time=[0.0,5.0],value=[5.0,-1.0]}',
     ["below the water surface"]),
    ("jetpack.inputs.alpha.reference=70", ["70 m/s", "outside the actuator's reach",
                                           "(line 32)"]),
])
def test_references_beyond_reach(setting, words):
    ov = [setting, "simulation.t_end=1"]
    if words is None:
        assert simulate(RUN4, ov).final("z_m") >= 0.0
        return
    with pytest.raises(InputError) as exc:
        simulate(RUN4, ov)
    for w in words:
        assert w in str(exc.value)
    # allowed on request (Run 5 style): it runs
    simulate(RUN4, ov + ["simulation.allow_unreachable_reference=true"])


def test_dt_not_dividing_t_end_names_file_line_and_a_step(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(RUN4.read_text().replace("dt = 0.01", "dt = 0.07"))
    with pytest.raises(InputError) as exc:
        simulate(p)
    msg = str(exc.value)
    assert str(p) in msg and "dt = 0.07" in msg and "(line 11)" in msg and "0.05 s" in msg


def test_out_is_a_file(capsys, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["run", str(RUN4), "--set", "simulation.t_end=1", "--out", str(f)]) == 2
    assert "not a directory" in capsys.readouterr().err and f.read_text() == "x"


def test_plot_leaves_the_matplotlib_backend_alone(tmp_path):
    import matplotlib
    before = matplotlib.get_backend()
    matplotlib.use("svg")
    try:
        r = simulate(RUN4, ["simulation.t_end=1"])
        paths = r.plot(tmp_path)
        assert matplotlib.get_backend() == "svg" and all(p.stat().st_size > 0 for p in paths)
    finally:
        matplotlib.use(before)


def test_heavy_pack_falling_back_right_after_the_kick_never_goes_below():
    # held-out Run 4 with m_dry = 120 kg: thrust > weight at t = 0 (it flies off z = 0) but the
    # saturated 45 deg angle brings it back within the first output interval; it used to be
    # treated as an impact at t = 0 and then flew on below the water (z down to -2.5 m)
    import math
    from jetocp import steady
    r = simulate(RUN4, ["jetpack.m_dry=120", "simulation.t_end=600", "simulation.dt=0.5",
                        "simulation.rtol=1e-11", "simulation.atol=1e-11"])
    assert r["z_m"].min() >= 0.0
    (imp,) = r.stats["impacts"]
    assert 0.0 < imp["t_s"] < 0.5 and imp["v_z_m_s"] < 0 and imp["rests"]
    mdot, alpha = steady.cruise_from_speed(r.scenario.params, 10.0, 15.0)
    assert r.final("mdot_kg_s") == pytest.approx(mdot, rel=1e-6)
    assert r.final("alpha_deg") == pytest.approx(math.degrees(alpha), rel=1e-6)
    assert r.final("z_m") == pytest.approx(10.0, rel=1e-6)


@pytest.mark.parametrize("model", ["1d", "2d", "3d"])
def test_drop_with_pump_off_on_both_presets(model):
    import math
    inputs = {"mdot": 0.0}
    if model != "1d":
        inputs["alpha"] = {"type": "constant", "value_deg": 0.0}
    for preset in ("thesis", "default"):
        sc = {"kind": "simulate", "preset": preset,
              "simulation": {"t_end": 3.0, "dt": 0.01, "rtol": 1e-10, "atol": 1e-10},
              "jetpack": {"model": model, "initial": {"z": 5.0}, "inputs": inputs}}
        r = simulate(sc)     # the default preset's Colebrook friction is NaN at zero flow
        (imp,) = r.stats["impacts"]
        assert imp["t_s"] == pytest.approx(math.sqrt(2 * 5.0 / 9.81), abs=1e-8)
        assert imp["v_z_m_s"] == pytest.approx(-math.sqrt(2 * 9.81 * 5.0), rel=1e-8)
        assert r["z_m"].min() >= 0.0 and np.all(r["z_m"][r.t > imp["t_s"]] == 0.0)
        assert r.energies["pump_hydraulic_J"] == 0.0 and np.all(r["pump_power_W"] == 0.0)


def test_set_preset_runs_a_thesis_scenario_on_the_default_preset():
    from jetocp import steady
    r = simulate(SC / "model2_pid_altitude_1d_working.toml",
                 ["preset=default", "simulation.t_end=400", "simulation.dt=1",
                  "simulation.rtol=1e-11", "simulation.atol=1e-11"])
    assert r.scenario.params.model.friction == "colebrook"
    assert r.final("mdot_kg_s") == pytest.approx(steady.hover_mdot(r.scenario.params, 10.0),
                                                 rel=1e-6)
    with pytest.raises(InputError, match="preset"):
        simulate(RUN4, ["preset=defualt"])


def test_messages_for_relative_paths_starting_with_scenario(monkeypatch):
    # 'scenarios/x.toml [jetpack]...' used to become 'scenarios/x.tomls/x.toml [jetpack]...'
    monkeypatch.chdir(SC.parent)
    with pytest.raises(InputError) as exc:
        simulate("scenarios/model4_pid_2d.toml", ["jetpack.initial.z=-1"])
    msg = str(exc.value)
    assert msg.startswith("scenarios/model4_pid_2d.toml [jetpack].initial.z = -1")
    assert ".tomls" not in msg and "(line 17)" in msg         # the inline table's line


def test_floating_auv_cannot_start_above_the_water():
    with pytest.raises(InputError, match=r"above the water.*z <= 0"):
        simulate(SC / "auv_pid_3d.toml", ["auv.initial.z=2.0"])
    r = simulate(SC / "auv_pid_3d.toml", ["auv.initial.z=-0.5", "simulation.t_end=5"])
    assert r["auv_z_m"].max() <= 0.0


@pytest.mark.parametrize("psi,words", [
    (60.0, ["cannot follow", "664.9 kg/s", "mdot_p_max = 600"]),
    (135.0, ["cannot follow", "thrust direction of 95.7 deg"]),
])
def test_combined_run_with_a_yaw_the_auv_cannot_follow(psi, words):
    ov = [f"jetpack.psi_deg={psi}", "params.model.drag_sign=signed", "simulation.t_end=1"]
    with pytest.raises(InputError) as exc:
        simulate(SC / "combined_tracking.toml", ov)
    for w in words:
        assert w in str(exc.value)


def test_combined_run_backwards_on_the_thesis_drag_sign_is_refused_and_works_signed():
    with pytest.raises(InputError, match="drag_sign"):
        simulate(SC / "combined_tracking.toml", ["jetpack.psi_deg=-45"])
    r = simulate(SC / "combined_tracking.toml", ["jetpack.psi_deg=-45",
                                                   "params.model.drag_sign=signed"])
    tr = r.tracking()
    assert tr["hose_never_stretched"] and tr["final_lag_m"] < 1e-2
    assert r["z_m"].min() >= 0.0 and r["auv_z_m"].max() <= 0.0


def _simulate_scenarios() -> list[str]:
    import tomllib
    return sorted(p.stem for p in SC.glob("*.toml")
                  if tomllib.loads(p.read_text()).get("kind", "simulate") == "simulate")


@pytest.mark.parametrize("name", _simulate_scenarios())
def test_every_bundled_run_rk4_agrees_and_limits_and_surface_hold(name):
    ov = ["simulation.t_end=10", "simulation.dt=0.01"]
    a = simulate(SC / f"{name}.toml", ov)
    b = simulate(SC / f"{name}.toml", ov + ['simulation.integrator="rk4"',
                                            "simulation.rk4_steps=20"])
    for k in ("z_m", "x_m", "v_x_m_s", "v_z_m_s", "mdot_kg_s", "auv_z_m", "auv_v_xy_m_s"):
        if k in a.signals:
            assert np.max(np.abs(a[k] - b[k])) < 1e-4 * max(1.0, np.max(np.abs(a[k]))), k
    assert [round(e["t_s"], 6) for e in a.stats["impacts"]] == \
        [round(e["t_s"], 6) for e in b.stats["impacts"]]
    r = simulate(SC / f"{name}.toml")                   # the full run
    for col, (lo, hi) in r.limits.items():
        assert r[col].min() >= lo - 1e-9 * max(1, abs(lo)), col
        assert r[col].max() <= hi + 1e-9 * max(1, abs(hi)), col
    if "z_m" in r.signals:
        assert r["z_m"].min() >= 0.0
    if "auv_z_m" in r.signals:
        assert r["auv_z_m"].max() <= 0.0


@pytest.mark.parametrize("variant", [["jetpack.m_dry=95", "jetpack.kappa=1.2"],
                                     ["jetpack.m_dry=60", "jetpack.kappa=1.05"]])
def test_held_out_parameters_steady_states_equal_closed_forms(variant):
    # every closed-loop steady state of jetocp validate's table, on other parameter values
    import math
    from jetocp.validate import CHECKS, STEADY_OVERRIDES, _row, _scenario_path
    names = sorted({c.scenario for c in CHECKS if c.steady and not c.explained})
    n = 0
    for name in names:
        if name == "model4_speed_saturation_2d":
            continue              # its closed form assumes both actuators saturated
        try:
            r = simulate(_scenario_path(name), STEADY_OVERRIDES + variant)
        except InputError as exc:          # refused as unreachable: must say so
            assert "reach" in str(exc)
            continue
        for c in (c for c in CHECKS if c.scenario == name and c.steady and not c.explained):
            exp = c.expected(r.scenario.params) if callable(c.expected) else float(c.expected)
            row = _row(c, exp, float(c.extract(r)))
            assert row.status == "pass", (name, c.quantity, exp, row.value)
            n += 1
    assert n >= 40 and math.isfinite(n)


@pytest.mark.parametrize("old,new,words", [
    ("title = \"Figure 6.16", "titel = \"Figure 6.16", ["unknown key 'titel'", "did you mean 'title'",
                                                       "(line 41)"]),
    ('signals = ["mdot_kg_s", "alpha_deg"]', 'signals = ["mdot_kg_s", "alpha_dgr"]',
     ["unknown signal 'alpha_dgr'", "did you mean 'alpha_deg'", "(line 42)"]),
    ("[params.model]", "[params.modle]", ["parameter section 'modle'", "did you mean 'model'",
                                          "(line"]),
])
def test_typos_in_plot_tables_and_sections_fail_at_simulate(tmp_path, old, new, words):
    # every key of every bundled simulate scenario was mutated in the audit (775 typos): these
    # were accepted (plots: checked only when figures were drawn) or had no line/suggestion
    src = RUN4.read_text() if "6.16" in old or "mdot_kg_s" in old else \
        (SC / "model5_pid_3d.toml").read_text()
    assert old in src
    p = tmp_path / "t.toml"
    p.write_text(src.replace(old, new, 1))
    with pytest.raises(InputError) as exc:
        simulate(p, ["simulation.t_end=0.1"])
    for w in words:
        assert w in str(exc.value)


def test_non_finite_model_at_start_and_too_many_samples_are_input_errors():
    with pytest.raises(InputError, match=r"model4_pid_2d.toml: at t = 0 the model is not finite.*"
                                         r"z_ref_m"):
        simulate(RUN4, ['jetpack.inputs.mdot.reference="sqrt(-1)"', "simulation.t_end=1",
                        "simulation.allow_unreachable_reference=true"])
    with pytest.raises(InputError, match=r"600000000 output samples \(at most 2000000"):
        simulate(RUN4, ["simulation.dt=1e-7"])        # was a 49 GiB MemoryError traceback


def test_summary_steady_state_equals_the_closed_forms():
    # the bundled 60-s Run 4 ends 1.3e-3 short of its steady state; summary.json's
    # steady_state (integrated on) meets the closed forms of jetocp.steady to 1e-6
    import math
    from jetocp import steady
    r = simulate(RUN4)
    assert abs(r.final("v_x_m_s") / 15.0 - 1) > 1e-4
    ss = r.summary()["steady_state"]
    mdot, alpha = steady.cruise_from_speed(r.scenario.params, 10.0, 15.0)
    assert ss["settled"] and ss["signals"]["mdot_kg_s"] == pytest.approx(mdot, rel=1e-6)
    assert ss["signals"]["alpha_deg"] == pytest.approx(math.degrees(alpha), rel=1e-6)
    assert ss["signals"]["v_x_m_s"] == pytest.approx(15.0, rel=1e-6)
    rh = simulate(SC / "model2_pid_altitude_1d_working.toml")
    h = rh.summary()["steady_state"]
    assert h["signals"]["mdot_kg_s"] == pytest.approx(
        steady.hover_mdot(rh.scenario.params, 10.0), rel=1e-6)
    ra = simulate(SC / "auv_pid_3d.toml")
    a = ra.summary()["steady_state"]
    trim = steady.auv_cruise(ra.scenario.params, math.sqrt(15.0 ** 2 - 2.0 ** 2), 2.0)  # |v_xy| 15
    assert a["signals"]["auv_mdot_p_kg_s"] == pytest.approx(trim["mdot_p_kg_s"], rel=1e-6)
    # Run 5's saturated heave does not settle (undamped, see docs): reported as such
    assert not simulate(SC / "model4_speed_saturation_2d.toml").summary()[
        "steady_state"]["settled"]


def test_validate_cli_bad_only_and_csv(capsys, tmp_path):
    assert main(["validate", "--only", "bogus"]) == 2
    assert "no validated scenario contains it" in capsys.readouterr().err
    assert main(["validate", "--only", "model1", "--csv", str(tmp_path / "no" / "x.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["validate", "--only", "model1", "--csv", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


@pytest.mark.parametrize("body,words", [
    ('[vary."jetpack.m_dry"]\ndist = "normal"\nmean = 60.0\nstd = -1.0\n', ["std = -1"]),
    ('seed = "x"\n[vary."jetpack.m_dry"]\nlow = 60.0\nhigh = 70.0\n', ["seed = 'x'"]),
])
def test_batch_file_bad_distribution_and_seed(capsys, tmp_path, body, words):
    f = tmp_path / "b.toml"
    f.write_text(f'kind = "batch"\nscenario = "{RUN4}"\nsamples = 3\n' + body)
    err = _err(capsys, ["batch", str(f)], tmp_path)
    for w in words:
        assert w in err
    assert "seed = -1" in _err(capsys, ["batch", str(RUN4), "--vary", "jetpack.m_dry=60:70",
                                        "--samples", "3", "--seed", "-1"], tmp_path)
