"""The exit codes of docs/cli.md (generated from jetocp.docgen.EXIT_CODES) are what the commands
do: each code the table names for a command is produced by a real run of that command, with what
the table says is (or is not) written."""
import json

import jetocp.validate as validation
from jetocp.docgen import EXIT_CODES, cli_path
from jetocp.scenario import find_scenario

from .helpers import run_cli


def test_the_table_lists_every_code_and_is_in_the_docs():
    assert [c for c, _, _ in EXIT_CODES] == [0, 1, 2, 3, 130, 143]
    doc = cli_path().read_text(encoding="utf-8")
    for code, meaning, _ in EXIT_CODES:
        assert f"| {code} | {meaning} |" in doc


def test_bare_jetocp_is_a_usage_error(capsys):
    rc, out, err = run_cli(capsys)
    assert rc == 2 and out == ""
    assert err.startswith("usage: jetocp") and err.strip().splitlines()[-1] == \
        "jetocp: error: give a COMMAND (`jetocp -h` lists them)"


def test_validate_exits_1_on_an_unexplained_failure_and_still_writes_the_csv(
        capsys, tmp_path, monkeypatch):
    rc, out, _ = run_cli(capsys, "validate", "--only", "model1_open")
    assert rc == 0 and "0 unexplained failures" in out
    wrong = validation.Check("model1_open_loop_1d", "final altitude, expected wrongly [m]",
                             "this test", 1e6, validation.final("z_m"), tol=1e-3)
    monkeypatch.setattr(validation, "CHECKS", [*validation.CHECKS, wrong])
    rc, out, _ = run_cli(capsys, "validate", "--only", "model1_open", "--csv",
                         tmp_path / "v.csv")
    assert rc == 1 and "1 unexplained failures" in out
    assert "final altitude, expected wrongly" in (tmp_path / "v.csv").read_text()


def test_size_exit_3_writes_the_least_violating_design(capsys, tmp_path):
    rc, out, _ = run_cli(capsys, "size", find_scenario("sizing"), "--no-figures",
                         "--out", tmp_path / "s", "--set", "nlp.check_grid_n=20")
    assert rc == 3 and "status 'infeasible'" in out
    r = json.loads((tmp_path / "s" / "result.json").read_text())
    assert r["status"] == "infeasible"
    # the box's largest hose, and the nozzle that balances the jet and hose excesses (the CLI
    # line: "D1 = 150.00 mm, D2 = 75.00 mm exceeds hose_velocity, jet_velocity by up to 15.72 %")
    assert abs(r["D1_m"] - 0.15) < 1e-9 and abs(r["D2_m"] - 0.075) < 1e-9
    assert r["pump_power_W"] > 0 and "15.72 %" in r["message"]
    assert set(r["infeasibility"]["conflicting"]) == {"hose_velocity", "jet_velocity"}


def test_solver_failure_exits_3_and_writes_nothing(capsys, tmp_path):
    rc, _, err = run_cli(capsys, "size", find_scenario("sizing_relaxed"), "--no-figures", "--out",
                         tmp_path / "s", "--set", "nlp.max_iter=1")
    assert rc == 3 and "IPOPT did not converge" in err and not (tmp_path / "s").exists()
