"""Outputs are written atomically: a failed or killed run leaves no half-written results."""
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from jetocp.errors import InputError
from jetocp.output import atomic_dir, write_csv, write_json


def test_success_moves_into_place(tmp_path):
    out = tmp_path / "res"
    with atomic_dir(out) as d:
        write_json(d / "a.json", {"x": float("nan"), "y": 1})
        write_csv(d / "b.csv", {"t_s": [0.0, 1.0], "z_m": [0.0, 2.5]})
    assert (out / "a.json").read_text().strip().startswith("{")
    assert '"x": null' in (out / "a.json").read_text()      # JSON has no NaN
    assert (out / "b.csv").read_text().splitlines() == ["t_s,z_m", "0.0,0.0", "1.0,2.5"]
    assert [p.name for p in tmp_path.iterdir()] == ["res"]


def test_exception_leaves_old_results_untouched(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "old.txt").write_text("previous run")
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as d:
            (d / "half.csv").write_text("t_s\n0")
            raise RuntimeError("integrator failed")
    assert [p.name for p in out.iterdir()] == ["old.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["res"]


def test_out_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="not a directory"):
        with atomic_dir(f):
            pass


def test_killed_run_leaves_no_output(tmp_path):
    out = tmp_path / "res"
    code = textwrap.dedent(f"""
        import time, sys
        from jetocp.output import atomic_dir
        with atomic_dir({str(out)!r}) as d:
            (d / "timeseries.csv").write_text("t_s\\n0.0\\n")
            print("writing", flush=True)
            time.sleep(30)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert not out.exists()
