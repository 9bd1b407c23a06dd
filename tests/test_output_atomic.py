"""Outputs are written atomically, carry jetocp's marker, and never replace what jetocp did not
write; CSV floats read back exactly; progress is a bar on a terminal and plain lines in a log."""
import csv
import io
import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from jetocp import __version__, interrupts
from jetocp.errors import InputError
from jetocp.output import (MANIFEST, Progress, _signals_deferred, atomic_dir, check_out_dir,
                           write_csv, write_json)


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
    try:
        with pytest.raises(KeyboardInterrupt):
            with _signals_deferred():
                os.kill(os.getpid(), signal.SIGINT)
                done = True                     # reached: the signal waited
        assert done
    finally:
        interrupts.clear()      # jetocp's handler (if a CLI test installed it) recorded it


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


# --- CSV -----------------------------------------------------------------------------------
def _bits(a):
    return np.asarray(a, np.float64).view(np.uint64)


def test_csv_floats_read_back_exactly(tmp_path):
    rng = np.random.default_rng(9)
    x = rng.integers(0, 2 ** 63, 50_000, dtype=np.uint64).view(np.float64)   # any double
    special = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308,
               1e308, -1e308, 1.7976931348623157e308, 1e-7, 1e16, 0.1, 1 / 3, 100.0,
               float("inf"), float("-inf")]
    x = x[np.isfinite(x)]
    x = np.concatenate([special, x, -x[:1000], [float("nan")]])
    y = rng.standard_normal(x.size) * 10.0 ** rng.uniform(-300, 300, x.size)
    y[::3] *= 1e-300                                            # subnormals, and repr's
    y[1::7] = rng.uniform(-2e-4, 2e-4, y[1::7].size)            # switch to an exponent
    write_csv(tmp_path / "a.csv", {"x": x, "y": list(y), "n": np.arange(x.size)},
              progress=False)
    rows = list(csv.reader(open(tmp_path / "a.csv", newline="")))
    assert rows[0] == ["x", "y", "n"] and len(rows) == x.size + 1
    xr = np.array([float(r[0]) for r in rows[1:]])
    yr = np.array([float(r[1]) for r in rows[1:]])
    assert np.array_equal(_bits(xr[:-1]), _bits(x[:-1]))       # incl. -0.0, subnormals, ±inf
    assert np.isnan(xr[-1]) and rows[-1][0] == "nan"
    assert np.array_equal(_bits(yr), _bits(y))
    assert [int(r[2]) for r in rows[1:]] == list(range(x.size))
    # and the text is repr's, as the csv module with repr wrote it before
    assert [r[0] for r in rows[1:]] == [repr(float(v)) for v in x]
    assert [r[1] for r in rows[1:]] == [repr(float(v)) for v in y]


def test_csv_without_a_recent_orjson_writes_the_same_text(tmp_path, monkeypatch):
    """orjson before 3.11.7 wrote 1e16 as '1e16': then the floats go through repr."""
    from jetocp import output
    x = np.random.default_rng(4).integers(0, 2 ** 63, 4000, dtype=np.uint64).view(np.float64)
    cols = {"x": x, "y": x[::-1].copy()}
    write_csv(tmp_path / "fast.csv", cols, progress=False)
    monkeypatch.setattr(output, "_orjson_writes_repr", lambda: False)
    write_csv(tmp_path / "repr.csv", cols, progress=False)
    assert (tmp_path / "fast.csv").read_bytes() == (tmp_path / "repr.csv").read_bytes()


def test_csv_text_columns_as_the_csv_module_writes_them(tmp_path):
    cols = {"scenario": ["a", "b,c", 'say "x"', "", "line\nbreak"],
            "ok": [True, False, True, np.True_, False], "n": [1, 2, 3, 4, 5],
            "note": [None, "x", "", None, "y"]}
    write_csv(tmp_path / "a.csv", cols, progress=False)
    ref = io.StringIO(newline="")
    w = csv.writer(ref)
    w.writerow(list(cols))
    w.writerows(zip(*cols.values()))
    assert (tmp_path / "a.csv").read_bytes() == ref.getvalue().encode()


def test_csv_of_a_large_table_in_blocks(tmp_path):
    n = 70_000                                      # more than two blocks of rows
    t = np.arange(n) * 0.01
    write_csv(tmp_path / "a.csv", {"t_s": t, "flag": ["ok"] * n, "z_m": np.sin(t)},
              progress=False)
    lines = (tmp_path / "a.csv").read_bytes().split(b"\r\n")
    assert len(lines) == n + 2 and lines[-1] == b""
    assert lines[1] == b"0.0,ok,0.0"
    assert [float(v) for v in lines[n].split(b",")[::2]] == [t[-1], np.sin(t[-1])]


# --- progress ------------------------------------------------------------------------------
def test_progress_in_a_log_is_plain_periodic_lines():
    log = io.StringIO()
    with Progress(1000, "batch x1000", delay=0, stream=log) as bar:
        for _ in range(1000):
            bar.update()
    text = log.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert 10 <= len(lines) <= 12, lines            # every 10 %, not one per update
    assert lines[-1].startswith("batch x1000: 100% (1000/1000)")


def _read_all(fd: int) -> str:
    """Everything written to a pty so far: one read returns only what the first write left."""
    import select
    chunks = []
    while select.select([fd], [], [], 0.5)[0]:
        chunks.append(os.read(fd, 65536))
    return b"".join(chunks).decode()


def test_progress_on_a_terminal_is_a_redrawn_bar():
    master, slave = os.openpty()
    tty = os.fdopen(slave, "w")
    try:
        with Progress(50, "sweep", delay=0, stream=tty) as bar:
            for _ in range(50):
                bar.update()
        tty.flush()
        text = _read_all(master)
    finally:
        tty.close()
        os.close(master)
    assert "\r" in text and "sweep" in text and "50/50" in text


def test_progress_of_short_work_shows_nothing():
    log = io.StringIO()
    with Progress(10, "quick", delay=5.0, stream=log) as bar:
        bar.update(10)
    assert log.getvalue() == ""
