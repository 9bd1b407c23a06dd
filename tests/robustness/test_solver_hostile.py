"""Robustness catalogue: solver-hostile options and verdicts that must say what they cover.

optimise / size with options that starve or break the solver (iteration limits, tolerances,
mesh sizes beyond the memory, degrees, method names), targets the hose or the comparison cannot
reach, comparisons that miss their tolerance (each judged, printed, and listed in the result's
`warnings`), and `jetocp steady`'s two verdicts (actuator limits vs sizing conditions).
"""
from __future__ import annotations

import json
import math

import pytest

from .catalogue import REPO, SC, Case, run_case

TAKEOFF = SC + "takeoff_min_energy.toml"
DEFAULT = SC + "takeoff_min_energy_default.toml"
CRUISE = SC + "transition_cruise_2d.toml"
SIZING = SC + "sizing_thesis.toml"
FAST = ["--set", "transcription.N=40", "--set", "verification.mesh_check=false", "--no-figures"]
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _result(d, name="o"):
    return json.loads((d / name / "result.json").read_text())


def _judged(d, out, err):
    """Every comparison of an optimise result: its boolean agrees with its number and its
    tolerance, it is printed with its verdict, and a miss is a warning (result.json and a
    'jetocp: warning:' line)."""
    r = _result(d)
    v, warns = r["verification"], r["warnings"]
    assert v["resim_within_tolerance"] is (v["resim_final_error"] <= v["resim_tolerance"])
    assert f"within tolerance {v['resim_tolerance']:g}" in out
    m = v.get("mesh")
    if m:
        ok = m["energy_rel_diff"] <= m["tolerance"] and all(s in SOLVED for s in m["status"])
        assert m["within_tolerance"] is ok
        assert (f"{'within' if ok else 'MISSES its'} tolerance {m['tolerance']:g} relative" in out)
        assert ok or any(w.startswith("mesh check") for w in warns)
    st = r.get("comparison", {}).get("optimal_same_time", {})
    if "resim_within_tolerance" in st:
        ok = st["resim_final_error"] <= st["resim_tolerance"]
        assert st["resim_within_tolerance"] is ok
        assert ok is not any(w.startswith("same-duration comparison") for w in warns)
    for w in warns:
        assert f"jetocp: warning: {w}" in err
    assert err.count("jetocp: warning:") == len(warns)


def _same_duration_miss(d, out, err):
    """The README's example: the same-duration re-solve re-simulates to 9.4e-3 > 1e-3."""
    _judged(d, out, err)
    st = _result(d)["comparison"]["optimal_same_time"]
    assert st["resim_final_error"] == pytest.approx(9.38e-3, rel=1e-2)
    assert st["resim_tolerance"] == 1e-3 and st["resim_within_tolerance"] is False
    assert "MISSES its tolerance 0.001" in out
    assert "same-duration comparison: its re-simulated final-state error 0.00938 MISSES" in err


def _reaches(z_f):
    def check(d, out, err):
        _judged(d, out, err)
        r = _result(d)
        assert r["ocp"]["z_f"] == z_f and r["comparison"]["pid"]["settled"]
        assert r["comparison"]["pid"]["final_z_m"] == pytest.approx(z_f, rel=0.02)
    return check


def _no_comparison(words):
    def check(d, out, err):
        r = _result(d)
        assert "comparison" not in r and r["status"] == "Solve_Succeeded"
        for w in words:
            assert w in r["comparison_skipped"], r["comparison_skipped"]
        assert any(w.startswith("no closed-loop comparison") for w in r["warnings"])
        _judged(d, out, err)
    return check


def _pid_not_settled(d, out, err):
    r = _result(d)
    assert r["comparison"]["pid"]["settled"] is False
    assert "optimal_same_time" not in r["comparison"]
    assert any("does not settle within 2 %" in w for w in r["warnings"])
    _judged(d, out, err)


def _mesh_miss(d, out, err):
    m = _result(d)["verification"]["mesh"]
    assert m["tolerance"] == 1e-9 and m["within_tolerance"] is False
    assert m["N"] == [20, 40] and m["energy_rel_diff"] == pytest.approx(1.285e-3, rel=1e-2)
    _judged(d, out, err)


def _size_miss(d, out, err):
    r = _result(d)
    gc = r["grid_check"]
    assert gc["within_tolerance"] is False and gc["agrees"] is False
    assert gc["tolerance"] == 1e-7 and gc["relative_gap"] < -1e-7
    assert r["warnings"] == [f"size: grid check: {gc['message']}"]
    assert f"jetocp: warning: {r['warnings'][0]}" in err and "RuntimeWarning" not in err


def _sweep_miss(d, out, err):
    s = json.loads((d / "o" / "summary.json").read_text())
    gc = s["nlp"]["grid_check"]
    assert gc["within_tolerance"] is False and gc["grid"] == "this sweep's grid"
    assert s["warnings"] == [f"sweep: NLP vs grid: {gc['message']}"]
    assert f"jetocp: warning: {s['warnings'][0]}" in err and "RuntimeWarning" not in err


def _steady(within, meets, failed_actuator=(), failed_sizing=()):
    def check(d, out, err):
        op = json.loads(out)
        assert op["within_actuator_limits"] is within and op["within_limits"] is within
        assert op["meets_sizing_conditions"] is meets
        assert len(op["actuator_limits"]["checked"]) == 3
        assert len(op["sizing_conditions"]["checked"]) == 5
        for table, words in (("actuator_limits", failed_actuator),
                             ("sizing_conditions", failed_sizing)):
            failed = op[table]["failed"]
            assert set(failed) <= set(op[table]["checked"])
            assert len(failed) == len(words) and all(any(w in f for f in failed) for w in words)
    return check


def _steady_table(d, out, err):
    assert "actuator and hose limits (within_actuator_limits): NOT met" in out
    assert "FAILS  altitude <= hose length hydraulics.L = 15 m" in out
    assert "met    mass flow <= hydraulics.mdot_max = 116 kg/s" in out
    assert "Chapter-5 sizing conditions (meets_sizing_conditions): NOT met" in out
    assert "met    reynolds ≥ 60000 (Sec 5.3.5)" in out


def _steady_surface(d, out, err):
    op = json.loads(out)
    assert op["weight_ratio"] is None            # +inf at z = 0: no water lifted (JSON null)
    assert "weight_ratio ≥ 1.5 (Sec 5.3.3)" not in op["sizing_conditions"]["failed"]


PID = (REPO / "scenarios" / "model2_pid_altitude_1d_working.toml").read_text()
LOOSE = ('kind = "size"\npreset = "thesis"\n[constraints]\ndefaults = "none"\n[nlp]\n'
         'tol = 0.9\nsensitivities = false\n')


def _optimise_with(pid_scenario: str) -> dict[str, str]:
    """A copy of the take-off scenario next to its own (edited) PID comparison."""
    opt = (REPO / "scenarios" / "takeoff_min_energy.toml").read_text()
    return {"o.toml": opt.replace("model2_pid_altitude_1d_working.toml", "pid.toml"),
            "pid.toml": pid_scenario}


CASES: list[Case] = [
    # --- starved or broken solvers ----------------------------------------------------------
    Case("optimise one iteration", ["optimise", TAKEOFF, "--set", "transcription.max_iter=1",
                                    "--set", "transcription.N=10", "--out", "{d}/o"],
         ["IPOPT", "Maximum_Iterations_Exceeded", "1 iterations"], code=3),
    Case("optimise tolerance 0", ["optimise", TAKEOFF, "--set", "transcription.tol=0"],
         ["[transcription] tol = 0", "[1e-14, 0.01]"]),
    Case("optimise negative tolerance", ["optimise", TAKEOFF, "--set", "transcription.tol=-1e-8"],
         ["tol = -1e-08", "out of range"]),
    Case("optimise tolerance 1", ["optimise", TAKEOFF, "--set", "transcription.tol=1"],
         ["tol = 1", "[1e-14, 0.01]"]),
    Case("optimise zero iterations", ["optimise", TAKEOFF, "--set", "transcription.max_iter=0"],
         ["max_iter = 0", "[1, 100000]"]),
    Case("optimise huge N refused by memory",
         ["optimise", SC + "transition_cruise_3d.toml", "--set", "transcription.N=5000",
          "--set", "transcription.degree=9"],
         ["jetpack_3d, N = 5000 intervals, collocation degree 9", "needs about 1.4 TiB",
          "limit", "transcription.N"]),
    Case("optimise 2D N = 3000 refused by memory",
         ["optimise", CRUISE, "--set", "transcription.N=3000"],
         ["jetpack_2d, N = 3000 intervals", "and the N/2 mesh check", "needs about 20.1 GiB"]),
    Case("optimise 3D N = 1500 refused by memory",
         ["optimise", SC + "transition_cruise_3d.toml", "--set", "transcription.N=1500",
          "--set", "verification.mesh_check=false"],
         ["jetpack_3d, N = 1500 intervals, collocation degree 3:", "needs about 17.9 GiB"]),
    Case("optimise N beyond its range", ["optimise", TAKEOFF, "--set", "transcription.N=5001"],
         ["N = 5001", "[2, 5000]"]),
    Case("optimise fractional N", ["optimise", TAKEOFF, "--set", "transcription.N=10.5"],
         ["N = 10.5", "integer"]),
    Case("optimise degree 10", ["optimise", TAKEOFF, "--set", "transcription.degree=10"],
         ["degree = 10", "[1, 9]"]),
    Case("optimise method misspelt", ["optimise", TAKEOFF, "--set", "transcription.method=colocation"],
         ["method = 'colocation'", "'collocation'"]),
    Case("optimise scheme unknown", ["optimise", TAKEOFF, "--set", "transcription.scheme=gauss"],
         ["scheme = 'gauss'", "'legendre'", "'radau'"]),
    Case("optimise integrator unknown", ["optimise", TAKEOFF, "--set", "transcription.integrator=rk45"],
         ["integrator = 'rk45'", "'rk4'", "'cvodes'"]),
    Case("optimise zero substeps", ["optimise", TAKEOFF, "--set", "transcription.substeps=0"],
         ["substeps = 0", "[1, 100]"]),
    Case("optimise expand unknown", ["optimise", TAKEOFF, "--set", "transcription.expand=jit"],
         ["expand = 'jit'", "'sx'", "'mx'"]),
    Case("size tolerance 0", ["size", SIZING, "--set", "nlp.tol=0"], ["nlp].tol = 0", "(0, 1)"]),
    Case("size zero iterations", ["size", SIZING, "--set", "nlp.max_iter=0"],
         ["max_iter = 0", "[1, 100000]"]),
    Case("size check grid beyond its range", ["size", SIZING, "--set", "nlp.check_grid_n=3001"],
         ["check_grid_n = 3001", "[2, 3000]"]),
    Case("resim tolerance unreachable", ["optimise", TAKEOFF, "--set", "verification.resim_tol=1e-15",
                                         "--out", "{d}/o"] + FAST,
         ["re-simulated final state misses the target", "resim_tol = 1e-15", "transcription.N"],
         code=3),
    Case("mesh tolerance 0", ["optimise", TAKEOFF, "--set", "verification.mesh_tol=0"],
         ["mesh_tol", "0"]),
    # --- actuator limits wider than the hardware ----------------------------------------------
    Case("OCP flow limit above the pump", ["optimise", TAKEOFF, "--set", "ocp.mdot_max_kg_s=200"],
         ["mdot_max_kg_s = 200", "hydraulics.mdot_max = 116 kg/s", "--set hydraulics.mdot_max=200"]),
    Case("OCP angle limit above the nozzle", ["optimise", CRUISE, "--set", "ocp.alpha_max_deg=60"],
         ["alpha_max_deg = 60", "jetpack.alpha_max = 45 deg", "--set jetpack.alpha_max_deg=60"]),
    Case("OCP flow limit with a pump to match", ["optimise", TAKEOFF, "--set", "ocp.mdot_max_kg_s=150",
                                                "--set", "hydraulics.mdot_max=150",
                                                "--out", "{d}/o"] + FAST,
         ["Solve_Succeeded"], code=0, after=_judged),
    # --- targets: the hose, the comparison ----------------------------------------------------
    Case("take-off to 12 m", ["optimise", TAKEOFF, "--set", "ocp.z_f_m=12", "--out", "{d}/o"] + FAST,
         ["vs PID"], code=0, after=_reaches(12.0)),
    Case("take-off to 14 m", ["optimise", TAKEOFF, "--set", "ocp.z_f_m=14", "--out", "{d}/o"] + FAST,
         ["vs PID"], code=0, after=_reaches(14.0)),
    Case("take-off to 16 m is above the hose", ["optimise", TAKEOFF, "--set", "ocp.z_f_m=16"],
         ["[ocp] z_f_m = 16 m", "hose length hydraulics.L = 15 m", "--set hydraulics.L"]),
    Case("take-off to 18 m is above the hose", ["optimise", TAKEOFF, "--set", "ocp.z_f_m=18"],
         ["[ocp] z_f_m = 18 m", "hydraulics.L = 15 m"]),
    Case("default take-off to 12 m", ["optimise", DEFAULT, "--set", "ocp.z_f_m=12",
                                      "--out", "{d}/o"] + FAST,
         ["vs PID"], code=0, after=_reaches(12.0)),
    Case("default take-off to 14 m", ["optimise", DEFAULT, "--set", "ocp.z_f_m=14",
                                      "--out", "{d}/o"] + FAST,
         ["vs PID"], code=0, after=_reaches(14.0)),
    Case("default take-off to 16 m is above the hose", ["optimise", DEFAULT, "--set", "ocp.z_f_m=16"],
         ["z_f_m = 16 m", "hydraulics.L = 15 m"]),
    Case("default take-off to 18 m is above the hose", ["optimise", DEFAULT, "--set", "ocp.z_f_m=18"],
         ["z_f_m = 18 m", "hydraulics.L = 15 m"]),
    Case("16 m with the hose it suggests", ["optimise", TAKEOFF, "--set", "ocp.z_f_m=16",
                                            "--set", "hydraulics.L=20", "--out", "{d}/o"] + FAST,
         ["vs PID"], code=0, after=_reaches(16.0)),
    Case("16 m with the PID as initial guess", ["optimise", TAKEOFF, "--set", "ocp.z_f_m=16",
                                                "--set", "ocp.guess=simulation"],
         ["[ocp] z_f_m = 16 m", "hydraulics.L = 15 m"]),
    Case("comparison that cannot be flown", ["optimise", "{d}/o.toml", "--out", "{d}/o"] + FAST,
         ["no closed-loop comparison", "pid.toml", "cannot be made"], code=0,
         files=_optimise_with(PID.replace("dt = 0.01", "dt = 0.3333")),
         after=_no_comparison(["pid.toml", "z_f_m = 10", "dt"])),
    Case("comparison that cannot be flown as the guess",
         ["optimise", "{d}/o.toml", "--set", "ocp.guess=simulation"] + FAST,
         ["guess = 'simulation'", "pid.toml", "cannot be made", "use guess = 'smooth'"],
         files=_optimise_with(PID.replace("dt = 0.01", "dt = 0.3333"))),
    Case("comparison PID that cannot reach", ["optimise", "{d}/o.toml", "--out", "{d}/o"] + FAST,
         ["NOT settled"], code=0, files=_optimise_with(PID.replace("[0.0, 116.0]", "[0.0, 50.0]")),
         after=_pid_not_settled),
    # --- comparisons that miss their tolerance -------------------------------------------------
    Case("README example misses its same-duration tolerance",
         ["optimise", TAKEOFF, "--set", "ocp.z_f_m=15", "--no-figures", "--out", "{d}/o"],
         ["same duration", "MISSES its tolerance 0.001"], code=0, after=_same_duration_miss),
    Case("mesh check misses a tiny tolerance",
         ["optimise", TAKEOFF, "--set", "verification.mesh_tol=1e-9", "--set", "transcription.N=40",
          "--no-figures", "--out", "{d}/o"],
         ["mesh check", "MISSES its tolerance 1e-09"], code=0, after=_mesh_miss),
    Case("size grid check misses (loose IPOPT tolerance)",
         ["size", "{d}/loose.toml", "--no-figures", "--out", "{d}/o"],
         ["A GRID POINT BEATS THE NLP", "MISSES its tolerance 1e-07"], code=0,
         files={"loose.toml": LOOSE}, after=_size_miss),
    Case("sweep NLP vs grid misses (loose IPOPT tolerance)",
         ["sweep", "{d}/loose.toml", "--no-figures", "--out", "{d}/o"],
         ["NLP vs grid", "MISSES its tolerance 1e-07"], code=0,
         files={"loose.toml": LOOSE}, after=_sweep_miss),
    # --- steady: which limits a verdict covers --------------------------------------------------
    Case("steady default hover misses the sizing conditions", ["steady", "--json"],
         ["meets_sizing_conditions"], code=0,
         after=_steady(True, False, failed_sizing=("jet_velocity", "hose_velocity",
                                                   "pump_pressure"))),
    Case("steady thesis hover meets everything", ["steady", "--preset", "thesis", "--json"],
         ["within_actuator_limits"], code=0, after=_steady(True, True)),
    Case("steady cruise beyond the pump", ["steady", "--preset", "thesis", "--speed", "45", "--json"],
         ["within_actuator_limits"], code=0,
         after=_steady(False, False, failed_actuator=("hydraulics.mdot_max",),
                       failed_sizing=("jet_velocity", "hose_velocity", "pump_pressure"))),
    Case("steady above the hose, as a table", ["steady", "--altitude", "30"],
         ["hose cannot reach"], code=0, after=_steady_table),
    Case("steady on the surface", ["steady", "--preset", "thesis", "--altitude", "0", "--json"],
         ["sizing_conditions"], code=0, after=_steady_surface),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_case(case, tmp_path, capsys, monkeypatch):
    run_case(case, tmp_path, capsys, monkeypatch)


def test_ipopt_progress_only_observes():
    """The iteration callback counts IPOPT's iterations and changes nothing: the same optimum
    with and without a progress line."""
    from jetocp.ocp import OCPSpec, TrajectoryProblem, Transcription
    from jetocp.params import preset
    prob = TrajectoryProblem(preset("thesis"), OCPSpec(), Transcription(N=20))
    quiet = prob.solve(verify=False)
    shown = prob.solve(verify=False, progress=True)
    assert shown.energy_J == quiet.energy_J and shown.iterations == quiet.iterations
    assert math.isfinite(shown.energy_J)


def test_ctrl_c_stops_ipopt_instead_of_a_retry(tmp_path):
    """A real SIGINT to a real process in the middle of an IPOPT solve (MX: a few seconds of
    iterations for a quick build): CasADi swallows the
    KeyboardInterrupt raised in the iteration callback ('User_Requested_Stop') and the solve
    used to be retried from scratch to the end; now it stops and the interrupt is re-raised."""
    import signal
    import subprocess
    import sys
    script = (
        "import sys\n"
        "from jetocp import interrupts\n"
        "from jetocp.ocp import OCPSpec, TrajectoryProblem, Transcription\n"
        "from jetocp.params import preset\n"
        "interrupts.install()\n"
        "prob = TrajectoryProblem(preset('thesis'), OCPSpec(), Transcription(N=600, expand='mx'))\n"
        "print('solving', flush=True)\n"
        "try:\n"
        "    r = prob.solve(verify=False, progress=True)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
        "    sys.exit(130)\n"
        "print('finished', r.status, flush=True)\n")
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    assert p.stdout.readline().strip() == "solving"
    # IPOPT is iterating: its first progress line (a read of 200 characters waited for the second
    # line, which may come only as the solve ends)
    while "IPOPT iterations" not in p.stderr.readline():
        pass
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 130 and out.strip() == "interrupted", (p.returncode, out)
