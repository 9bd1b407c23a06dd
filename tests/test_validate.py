"""`jetocp validate`: every Chapter-6 row within tolerance or explained; closed forms at 1e-6."""
from __future__ import annotations

import math

from jetocp.cli import main
from jetocp.validate import CHECKS, format_table, run_validation


def test_every_check_has_a_source_and_explanations_have_notes():
    for c in CHECKS:
        assert c.source and c.quantity
        if c.explained:
            assert len(c.note) > 20, c
    assert sum(1 for c in CHECKS if c.steady) >= 60


def test_validation_passes_and_closed_forms_hold_to_1e6():
    rows = run_validation()
    assert not [r for r in rows if r.status == "FAIL"], format_table(
        [r for r in rows if r.status == "FAIL"])
    steady = [r for r in rows if r.check.steady and not r.check.explained]
    assert steady and all(abs(r.value - r.expected) <= max(1e-6 * abs(r.expected),
                                                           r.check.abs_tol) for r in steady)
    # Run 1 (open loop) within 5 % for every amplitude the dissertation reports
    run1 = [r for r in rows if r.check.scenario == "model1_open_loop_1d"
            and "[s]" not in r.check.quantity and not r.check.explained]
    assert len(run1) >= 12 and all(abs(r.rel) <= 0.05 for r in run1 if math.isfinite(r.rel))


def test_validate_cli_exit_code(capsys):
    assert main(["validate", "--only", "model1", "auv_pid_3d"]) == 0
    out = capsys.readouterr().out
    assert "dissertation / closed form" in out and "rel diff" in out and "note:" in out
    assert "FAIL" not in out.replace("unexplained failures", "")
