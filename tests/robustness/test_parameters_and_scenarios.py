"""Robustness catalogue: parameters and scenario files, the inputs a user types or edits.

The harness (tests/robustness/catalogue.py) asserts for every case the exit code, the words of the
one-line message, no traceback, and that no file outside the results folder changed.
"""
from __future__ import annotations

import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from jetocp.errors import InputError
from jetocp.scenario import load_scenario

from .catalogue import SC, Case, run_case


GOOD_SIM = 'kind = "simulate"\npreset = "thesis"\n'

CASES: list[Case] = [
    # --- parameters through --set (steady) --------------------------------------------------
    Case("negative D1", ["steady", "--set", "jetpack.D1=-0.1"], ["jetpack.D1", "-0.1", "(0, 1] m"]),
    Case("zero D2", ["steady", "--set", "jetpack.D2=0"], ["jetpack.D2", "(0, 1] m"]),
    Case("D2 >= D1", ["steady", "--set", "jetpack.D2=0.1"], ["jetpack.D2", "jetpack.D1"]),
    Case("D2 > D1 thesis", ["steady", "--preset", "thesis", "--set", "jetpack.D1=0.04"], ["jetpack.D2", "jetpack.D1"]),
    Case("kappa low", ["steady", "--set", "jetpack.kappa=0.5"], ["jetpack.kappa", "0.5", "[1, 1.3]"]),
    Case("kappa high", ["steady", "--set", "jetpack.kappa=1.35"], ["jetpack.kappa", "1.35", "[1, 1.3]"]),
    Case("NaN mass", ["steady", "--set", "jetpack.m_dry=nan"], ["jetpack.m_dry", "nan", "finite"]),
    Case("inf gravity", ["steady", "--set", "env.g=inf"], ["env.g", "inf", "finite"]),
    Case("-inf length", ["steady", "--set", "hydraulics.L=-inf"], ["hydraulics.L", "finite"]),
    Case("unknown key", ["steady", "--set", "jetpack.mass=80"], ["jetpack.mass", "unknown parameter"]),
    Case("typo key suggests", ["steady", "--set", "jetpack.kapa=1.1"], ["jetpack.kapa", "jetpack.kappa"]),
    Case("unknown section", ["steady", "--set", "pilot.m_dry=80"], ["pilot.m_dry"]),
    Case("no section", ["steady", "--set", "m_dry=80"], ["m_dry", "section.field"]),
    Case("no equals", ["steady", "--set", "jetpack.m_dry"], ["jetpack.m_dry", "section.field=value"]),
    Case("wrong type string", ["steady", "--set", "jetpack.m_dry=heavy"], ["jetpack.m_dry", "heavy", "wrong type"]),
    Case("wrong type bool", ["steady", "--set", "jetpack.m_dry=true"], ["jetpack.m_dry", "wrong type"]),
    Case("wrong type list", ["steady", "--set", "jetpack.m_dry=[1,2]"], ["jetpack.m_dry", "wrong type"]),
    Case("non-integer nozzles", ["steady", "--set", "jetpack.n_nozzles=1.5"], ["jetpack.n_nozzles", "integer"]),
    Case("too many nozzles", ["steady", "--set", "jetpack.n_nozzles=20"], ["jetpack.n_nozzles", "[1, 8]"]),
    Case("bad choice", ["steady", "--set", "model.friction=moody"], ["model.friction", "moody", "colebrook"]),
    Case("bad flag", ["steady", "--set", "model.intake_velocity_head=yes"], ["model.intake_velocity_head", "true or false"]),
    Case("efficiency > 1", ["steady", "--set", "hydraulics.eta=1.2"], ["hydraulics.eta", "1.2", "(0, 1]"]),
    Case("efficiency 0", ["steady", "--set", "hydraulics.eta=0"], ["hydraulics.eta", "(0, 1]"]),
    Case("alpha_max 90 deg", ["steady", "--set", "jetpack.alpha_max_deg=90"], ["jetpack.alpha_max_deg = 90", "(0, 90) deg"]),
    Case("degrees of a non-angle", ["steady", "--set", "jetpack.m_dry_deg=3"], ["jetpack.m_dry_deg", "unknown"]),
    Case("table areas other size", ["steady", "--set", "model.areas=table_6_1", "--set", "jetpack.D1=0.12"], ["table_6_1", "D1"]),
    Case("negative altitude", ["steady", "--altitude", "-1"], ["--altitude", "-1"]),
    Case("NaN altitude", ["steady", "--altitude", "nan"], ["--altitude", "nan"]),
    Case("negative speed", ["steady", "--speed", "-5"], ["--speed", "-5"]),
    Case("non-number altitude", ["steady", "--altitude", "ten"], ["--altitude", "ten"]),
    Case("unknown preset", ["steady", "--preset", "matlab"], ["matlab", "thesis", "default"]),
    Case("unknown command", ["fly"], ["fly"]),
    # --- scenario files (show resolves through the same loader every command uses) -------------
    Case("missing file", ["show", "{d}/nope.toml"], ["nope.toml", "not found"]),
    Case("malformed TOML", ["show", "{d}/s.toml"], ["s.toml", "malformed TOML", "line 2"],
         files={"s.toml": 'kind = "simulate"\npreset = = "thesis"\n'}),
    Case("binary file", ["show", "{d}/s.toml"], ["s.toml", "UTF-8"], files={"s.toml": b"\xff\xfe\x00binary"}),
    Case("unknown top key", ["show", "{d}/s.toml"], ["presett", "did you mean 'preset'"],
         files={"s.toml": 'kind = "simulate"\npresett = "thesis"\n'}),
    Case("unknown kind", ["show", "{d}/s.toml"], ["kind", "simulat", "simulate"],
         files={"s.toml": 'kind = "simulat"\n'}),
    Case("bad preset in file", ["show", "{d}/s.toml"], ["preset", "matlab"],
         files={"s.toml": 'kind = "simulate"\npreset = "matlab"\n'}),
    Case("preset wrong type", ["show", "{d}/s.toml"], ["preset", "3"],
         files={"s.toml": 'kind = "simulate"\npreset = 3\n'}),
    Case("param typo in file", ["show", "{d}/s.toml"], ["jetpack.m_dri", "jetpack.m_dry"],
         files={"s.toml": GOOD_SIM + "[params.jetpack]\nm_dri = 80\n"}),
    Case("param out of range in file", ["show", "{d}/s.toml"], ["jetpack.kappa", "2", "[1, 1.3]"],
         files={"s.toml": GOOD_SIM + "[params.jetpack]\nkappa = 2.0\n"}),
    Case("param wrong type in file", ["show", "{d}/s.toml"], ["jetpack.D1", "wrong type"],
         files={"s.toml": GOOD_SIM + '[params.jetpack]\nD1 = "100 mm"\n'}),
    Case("param nan in file", ["show", "{d}/s.toml"], ["env.g", "finite"],
         files={"s.toml": GOOD_SIM + "[params.env]\ng = nan\n"}),
    Case("params not a table", ["show", "{d}/s.toml"], ["params", "table"],
         files={"s.toml": GOOD_SIM + "params = 3\n"}),
    Case("unknown param section in file", ["show", "{d}/s.toml"], ["pilot", "section"],
         files={"s.toml": GOOD_SIM + "[params.pilot]\nm = 80\n"}),
    Case("description not a string", ["show", "{d}/s.toml"], ["description", "string"],
         files={"s.toml": 'kind = "simulate"\ndescription = 5\n'}),
    Case("--set on top of file", ["show", "{d}/s.toml", "--set", "jetpack.D2=0.2"], ["jetpack.D2", "jetpack.D1"],
         files={"s.toml": GOOD_SIM}),
    Case("unknown bundled name", ["show", "no_such_scenario"], ["no_such_scenario", "jetocp list"]),
]

NO_T_END = 'kind = "simulate"\npreset = "thesis"\n[simulation]\ndt = 0.1\n[jetpack]\nmodel = "1d"\n' \
           '[jetpack.inputs.mdot]\ntype = "constant"\nvalue = 56.1\n'

CASES += [
    # --- sweep / size ---------------------------------------------------------------------------
    Case("sweep inverted grid", ["sweep", SC + "sizing_thesis.toml", "--set", "grid.D1_min=0.2"], ["D1_min", "inverted"]),
    Case("sweep empty grid", ["sweep", SC + "sizing_thesis.toml", "--set", "grid.D1_n=0"], ["D1_n", "[1, 100000]"]),
    Case("sweep negative altitude", ["sweep", SC + "sizing_thesis.toml", "--set", "grid.altitude_m=-3"], ["altitude_m", "-3"]),
    Case("constraint unknown quantity", ["sweep", SC + "sizing_thesis.toml", "--set", "constraints.foo.max=3"], ["foo", "quantity"]),
    Case("constraint wrong sign", ["sweep", SC + "sizing_thesis.toml", "--set", "constraints.jet_velocity.max=-15"], ["jet_velocity", "-15", "wrong sign"]),
    Case("sweep unwritable out", ["sweep", SC + "sizing_thesis.toml", "--out", "/proc/jetocp/none"], ["--out", "cannot write"]),
    Case("sweep out is a file", ["sweep", SC + "sizing_thesis.toml", "--out", "{d}/f.txt"], ["--out", "not a directory"],
         files={"f.txt": "x"}),
    Case("size IPOPT iteration limit", ["size", SC + "sizing_thesis.toml", "--set", "nlp.max_iter=2"], ["IPOPT", "Maximum_Iterations_Exceeded"], code=3),
    Case("size infeasible (reports the least-violating design)", ["size", SC + "sizing.toml", "--out", "{d}/report"],
         ["NO design", "least-violating"], code=3),
    # --- run ---------------------------------------------------------------------------------------
    Case("run missing t_end", ["run", "{d}/s.toml"], ["t_end", "missing"], files={"s.toml": NO_T_END}),
    Case("run t_end wrong type", ["run", "{d}/s.toml"], ["t_end", "long", "wrong type", "line 4"],
         files={"s.toml": 'kind = "simulate"\npreset = "thesis"\n[simulation]\nt_end = "long"\n[jetpack]\nmodel = "1d"\n'}),
    Case("run unknown model", ["run", "{d}/s.toml"], ["model", "4d", "1d"],
         files={"s.toml": 'kind = "simulate"\n[simulation]\nt_end = 5.0\n[jetpack]\nmodel = "4d"\n'}),
    Case("run negative t_end", ["run", SC + "model1_open_loop_1d.toml", "--set", "simulation.t_end=-5"], ["t_end", "-5", "out of range"]),
    Case("run typo key", ["run", SC + "model1_open_loop_1d.toml", "--set", "simulation.t_ned=5"], ["t_ned", "did you mean 't_end'"]),
    Case("run dt not dividing t_end", ["run", SC + "model1_open_loop_1d.toml", "--set", "simulation.dt=0.3333"], ["t_end", "dt", "multiple"]),
    Case("run NaN input", ["run", SC + "model1_open_loop_1d.toml", "--set", "jetpack.inputs.mdot.value=nan"], ["mdot.value", "nan"]),
    Case("run unreachable reference", ["run", SC + "model2_pid_altitude_1d_working.toml", "--set", "jetpack.inputs.mdot.reference=100"],
         ["reference", "100", "reach", "mdot_max"]),
    Case("run unknown measured signal", ["run", SC + "model2_pid_altitude_1d_working.toml", "--set", "jetpack.inputs.mdot.measure=zz"],
         ["measure", "zz", "did you mean 'z'"]),
    Case("run wrong kind", ["run", SC + "sizing.toml"], ["kind", "size"]),
    Case("run out is a file", ["run", SC + "model1_open_loop_1d.toml", "--out", "{d}/f.txt"], ["--out", "not a directory"],
         files={"f.txt": "x"}),
    Case("run bad parameter", ["run", SC + "model1_open_loop_1d.toml", "--set", "jetpack.kappa=3"], ["jetpack.kappa", "[1, 1.3]"]),
    # --- batch ------------------------------------------------------------------------------------
    Case("batch malformed vary", ["batch", SC + "batch_montecarlo_mass_kappa.toml", "--vary", "jetpack.m_dry=1:"], ["--vary", "numbers"]),
    # --- optimise ---------------------------------------------------------------------------------
    Case("optimise N < 2", ["optimise", SC + "takeoff_min_energy.toml", "--set", "transcription.N=1"], ["N = 1", "[2, 5000]"]),
    Case("optimise T range empty", ["optimise", SC + "takeoff_min_energy.toml", "--set", "ocp.T_min_s=30", "--set", "ocp.T_max_s=10"],
         ["T range is empty", "T_min_s = 30", "T_max_s = 10"]),
    Case("optimise end unreachable", ["optimise", SC + "takeoff_min_energy.toml", "--set", "ocp.z_f_m=200"], ["unreachable", "200", "mdot_max"]),
    Case("optimise start unreachable", ["optimise", SC + "takeoff_min_energy.toml", "--set", "ocp.mdot_max_kg_s=30"], ["unreachable", "take-off flow"]),
    Case("optimise method typo", ["optimise", SC + "takeoff_min_energy.toml", "--set", "transcription.method=shooting"], ["method", "shooting", "multiple_shooting"]),
    Case("optimise degree 0", ["optimise", SC + "takeoff_min_energy.toml", "--set", "transcription.degree=0"], ["degree", "[1, 9]"]),
    Case("optimise iteration limit", ["optimise", SC + "takeoff_min_energy.toml", "--set", "transcription.max_iter=3", "--out", "{d}/o"],
         ["IPOPT", "Maximum_Iterations_Exceeded"], code=3),
    Case("optimise wrong kind", ["optimise", SC + "sizing.toml"], ["kind", "size", "optimise"]),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_case(case, tmp_path, capsys, monkeypatch):
    run_case(case, tmp_path, capsys, monkeypatch)


def test_console_script_exit_codes(tmp_path):
    """The installed entry point itself: exit 2 and one message, no traceback."""
    (tmp_path / "s.toml").write_text('kind = "simulate"\n[params.jetpack]\nkappa = 9\n')
    r = subprocess.run([sys.executable, "-m", "jetocp.cli", "show", str(tmp_path / "s.toml")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "jetpack.kappa" in r.stderr


# --- fuzz: the loader either loads or says InputError, nothing else -----------------------------
_scalar = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                    st.booleans(), st.text(max_size=8), st.lists(st.integers(), max_size=3))
_keys = st.sampled_from(["kind", "preset", "description", "params", "m_dry", "kappa", "D1", "D2",
                         "jetpack", "env", "model", "friction", "g", "foo", "psi_deg", "simulation"])
_table = st.recursive(_scalar, lambda inner: st.dictionaries(_keys, inner, max_size=5), max_leaves=12)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=st.dictionaries(_keys, _table, max_size=6))
def test_fuzz_scenario_loader(doc):
    try:
        s = load_scenario(doc)
    except InputError as exc:
        assert str(exc) and "\n" not in str(exc)
    else:
        assert s.params.jetpack.D2 < s.params.jetpack.D1


def test_split_overrides_rule():
    """One rule for every command: table keys edit the scenario, the rest are parameters."""
    from jetocp.scenario import split_overrides
    params, edits = split_overrides(
        ["jetpack.m_dry=90", "jetpack.model=2d", "jetpack.inputs.mdot.P=2", "simulation.t_end=5",
         "preset=default", "params.auv.m=100", "jetpack.mdry=1"],
        ["simulation", "jetpack", "auv"], {"jetpack": ["model", "initial", "inputs"]})
    assert params == ["jetpack.m_dry=90", "auv.m=100", "jetpack.mdry=1"]
    assert edits == [("jetpack.model", "2d"), ("jetpack.inputs.mdot.P", 2), ("simulation.t_end", 5),
                     ("preset", "default")]
