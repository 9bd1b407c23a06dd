"""Outputs are written atomically, carry jetocp's marker, and never replace what jetocp did not
write."""
import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from jetocp import __version__
from jetocp.errors import InputError
from jetocp.output import (MANIFEST, _signals_deferred, atomic_dir, check_out_dir, write_csv,
                           write_json)


def _result(out, name="a.json", value=1):
    """An earlier jetocp result in ``out``."""
    with atomic_dir(out) as d:
        write_json(d / name, {"value": value})


def test_success_moves_into_place(tmp_path):
    out = tmp_path / "res"
    with atomic_dir(out) as d:
        write_json(d / "a.json", {"x": float("nan"), "y": 1})
        write_csv(d / "b.csv", {"t_s": [0.0, 1.0], "z_m": [0.0, 2.5]})
    assert (out / "a.json").read_text().strip().startswith("{")
    assert '"x": null' in (out / "a.json").read_text()      # JSON has no NaN
    assert (out / "b.csv").read_text().splitlines() == ["t_s,z_m", "0.0,0.0", "1.0,2.5"]
    assert [p.name for p in tmp_path.iterdir()] == ["res"]


def test_results_carry_the_marker(tmp_path):
    out = tmp_path / "res"
    with atomic_dir(out) as d:
        write_json(d / "summary.json", {"a": 1})
        (d / "figures").mkdir()
        (d / "figures" / "z.png").write_bytes(b"png")
    m = json.loads((out / MANIFEST).read_text())
    assert m["jetocp_result"] is True and m["version"] == __version__
    assert m["files"] == ["figures/z.png", "summary.json"]
    assert m["created"].endswith("+00:00") and isinstance(m["command"], str)


def test_exception_leaves_old_results_untouched(tmp_path):
    out = tmp_path / "res"
    _result(out, "old.json")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as d:
            (d / "half.csv").write_text("t_s\n0")
            raise RuntimeError("integrator failed")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["res"]


def test_interrupt_leaves_nothing(tmp_path):
    out = tmp_path / "res"
    with pytest.raises(KeyboardInterrupt):
        with atomic_dir(out) as d:
            (d / "half.csv").write_text("t_s\n0")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_replacing_an_earlier_result_is_said(tmp_path, capsys):
    out = tmp_path / "res"
    _result(out, "a.json", 1)
    capsys.readouterr()
    _result(out, "b.json", 2)
    assert sorted(p.name for p in out.iterdir()) == ["b.json", MANIFEST]
    assert f"replaced earlier jetocp result in {out}" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["res"]


def test_empty_folder_is_fine(tmp_path, capsys):
    out = tmp_path / "res"
    out.mkdir()
    assert check_out_dir(out) is False
    _result(out)
    assert (out / MANIFEST).exists() and "replaced" not in capsys.readouterr().out


def test_user_folder_is_refused_and_kept(tmp_path):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "draft.tex").write_text("chapter 1")
    with pytest.raises(InputError, match="jetocp did not write"):
        with atomic_dir(out) as d:
            (d / "a.json").write_text("{}")
    assert [p.name for p in out.iterdir()] == ["draft.tex"]
    assert (out / "draft.tex").read_text() == "chapter 1"
    assert [p.name for p in tmp_path.iterdir()] == ["thesis"]


def test_someone_elses_manifest_is_not_the_marker(tmp_path):
    out = tmp_path / "pkg"
    out.mkdir()
    (out / MANIFEST).write_text('{"name": "my-package", "files": []}')
    with pytest.raises(InputError, match="jetocp did not write"):
        check_out_dir(out)


def test_file_added_to_a_result_protects_it(tmp_path):
    out = tmp_path / "res"
    _result(out)
    (out / "notes.txt").write_text("my notes")
    with pytest.raises(InputError, match=r"holds files jetocp did not write \(notes.txt\)"):
        _result(out)
    assert (out / "notes.txt").read_text() == "my notes"


def test_folder_changed_during_the_run_is_refused_at_the_end(tmp_path):
    out = tmp_path / "res"
    with pytest.raises(InputError, match="jetocp did not write"):
        with atomic_dir(out) as d:
            (d / "a.json").write_text("{}")
            out.mkdir()                             # the user made it meanwhile
            (out / "draft.tex").write_text("chapter 1")
    assert [p.name for p in out.iterdir()] == ["draft.tex"]
    assert [p.name for p in tmp_path.iterdir()] == ["res"]


def test_scenario_folder_and_its_ancestors_are_refused(tmp_path):
    sc = tmp_path / "a" / "b" / "s.toml"
    sc.parent.mkdir(parents=True)
    sc.write_text('kind = "simulate"\n')
    for out in (sc.parent, tmp_path / "a"):
        with pytest.raises(InputError, match="contains the input file"):
            check_out_dir(out, protect=[sc])
    assert check_out_dir(tmp_path / "a" / "results", protect=[sc]) is False


def test_out_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="not a directory"):
        with atomic_dir(f):
            pass
    assert f.read_text() == "x"


def test_signal_during_the_move_is_held_back_until_it_is_done():
    with pytest.raises(KeyboardInterrupt):
        with _signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            done = True                     # reached: the signal waited
    assert done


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
