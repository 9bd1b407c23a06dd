"""Robustness catalogue: scenario files as a user really passes them — a folder, an empty or
comments-only file, a BOM, Windows or old-Mac line ends, another encoding, a huge file, a table
given as a value, an angle in degrees — and, as real processes, standard input (``-``), a pipe
(``<(cat s.toml)``), a terminal, and a file that cannot be read.

The in-process cases use the harness (exit code, message, no traceback, no user file changed);
standard input, pipes, terminals and permissions need a real process, so those are plain
subprocess tests asserting the same things.
"""
from __future__ import annotations

import os
import pty
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from jetocp.scenario import MAX_SCENARIO_BYTES, find_scenario

from .catalogue import Case, run_case

#: a one-second open-loop take-off (Run 1, shortened): a scenario that runs in well under a second
SIM = ('kind = "simulate"\npreset = "thesis"\n[simulation]\nt_end = 1.0\ndt = 0.1\n'
       '[jetpack]\nmodel = "1d"\n[jetpack.inputs.mdot]\ntype = "constant"\nvalue = 90.0\n')
SWEEP = ('kind = "sweep"\npreset = "thesis"\n[grid]\nD1_min = 0.08\nD1_max = 0.1\nD1_n = 3\n'
         'D2_min = 0.03\nD2_max = 0.05\nD2_n = 3\n')
OPT = 'kind = "optimise"\npreset = "thesis"\n'
BOM = b"\xef\xbb\xbf"
RUN = ["--no-figures", "--out", "{d}/out"]


def crlf(text: str) -> bytes:
    return text.replace("\n", "\r\n").encode("utf-8")


def _no_radians(d: Path, out: str, err: str) -> None:
    """A message about an angle typed in degrees quotes degrees, never the converted radians;
    one about a --set item points at no line of the file (the file has the key too)."""
    assert "rad" not in err and "1.57" not in err and "0.785" not in err, err
    assert not err.startswith("jetocp: error: --set") or "(line" not in err, err


def _ran(d: Path, out: str, err: str) -> None:
    assert (d / "out" / "timeseries.csv").is_file()


def _dir_case(cmd: str) -> Case:
    return Case(f"scenario is a directory ({cmd})", [cmd, "{d}/scen"],
                ["scenario file", "scen", "is a directory"], files={"scen/s.toml": SIM})


CASES: list[Case] = [
    # --- a folder, nothing, comments --------------------------------------------------------
    *[_dir_case(c) for c in ("run", "show", "optimise", "sweep", "size", "batch")],
    Case("empty scenario file", ["run", "{d}/e.toml"], ["e.toml", "empty"], files={"e.toml": ""}),
    Case("blank lines only", ["optimise", "{d}/e.toml"], ["e.toml", "empty"],
         files={"e.toml": "\n   \n\t\r\n"}),
    Case("comments only", ["sweep", "{d}/c.toml"], ["c.toml", "only comments"],
         files={"c.toml": "# my sweep\n# kind = \"sweep\"\n\n"}),
    Case("comments only batch file", ["batch", "{d}/c.toml"], ["c.toml", "only comments"],
         files={"c.toml": "# to do\n"}),
    Case("path through a file", ["run", "{d}/s.toml/x.toml"], ["x.toml", "cannot be read"],
         files={"s.toml": SIM}),
    # --- encodings and line ends ------------------------------------------------------------
    Case("UTF-8 BOM runs", ["run", "{d}/s.toml", *RUN], ["11 samples over 1 s"], code=0,
         files={"s.toml": BOM + SIM.encode()}, after=_ran),
    Case("Windows line ends run", ["run", "{d}/s.toml", *RUN], ["11 samples over 1 s"], code=0,
         files={"s.toml": crlf(SIM)}, after=_ran),
    Case("BOM and CRLF sweep", ["sweep", "{d}/s.toml", *RUN], ["3 × 3 grid"], code=0,
         files={"s.toml": BOM + crlf(SWEEP)}),
    Case("BOM shown", ["show", "{d}/s.toml"], ['kind = "optimise"', "z_f_m = 10.0"], code=0,
         files={"s.toml": BOM + crlf(OPT)}),
    Case("old Mac line ends", ["show", "{d}/s.toml"], ["malformed TOML", "bare CR"],
         files={"s.toml": SIM.replace("\n", "\r").encode()}),
    Case("UTF-16 file", ["run", "{d}/s.toml"], ["s.toml", "UTF-16", "save it as UTF-8"],
         files={"s.toml": SIM.encode("utf-16")}),
    Case("Latin-1 file", ["show", "{d}/s.toml"], ["s.toml", "not UTF-8", "byte 16 is 0xe9"],
         files={"s.toml": 'description = "\xe9t\xe9"\n'.encode("latin-1")}),
    Case("NUL bytes", ["show", "{d}/s.toml"], ["s.toml", "malformed TOML"],
         files={"s.toml": b"kind = \"simulate\"\n\x00\x00\x00\n"}),
    # --- size -------------------------------------------------------------------------------
    Case("huge file", ["run", "{d}/big.toml"], ["big.toml", "larger than 16 MB"],
         files={"big.toml": SIM + "#" * MAX_SCENARIO_BYTES + "\n"}),
    Case("endless device", ["show", "/dev/zero"], ["/dev/zero", "larger than 16 MB"]),
    Case("arrays nested 100000 deep", ["run", "{d}/deep.toml"],
         ["deep.toml", "nested more than 64 levels"],
         files={"deep.toml": "a = " + "[" * 100000 + "]" * 100000 + "\n"}),
    Case("long comments still a scenario", ["show", "{d}/s.toml"], ['kind = "sweep"'], code=0,
         files={"s.toml": ("# " + "x" * 78 + "\n") * 20000 + SWEEP}),
    # --- a value where a table belongs (and the reverse) -------------------------------------
    Case("simulation not a table", ["run", "{d}/s.toml"], ["[simulation]", "simulation = 5"],
         files={"s.toml": "simulation = 5\n"}),
    Case("params a list", ["show", "{d}/s.toml"], ["[params]", "[1, 2]"],
         files={"s.toml": "params = [1, 2]\n" + SIM}),
    Case("parameter section a number", ["show", "{d}/s.toml"], ["params.jetpack = 3", "table"],
         files={"s.toml": "kind = \"sweep\"\n[params]\njetpack = 3\n"}),
    Case("ocp a string", ["optimise", "{d}/s.toml"], ["[ocp]", "ocp = 'fast'"],
         files={"s.toml": OPT + 'ocp = "fast"\n'}),
    Case("grid a number", ["sweep", "{d}/s.toml"], ["[grid]", "grid = 1"],
         files={"s.toml": 'kind = "sweep"\ngrid = 1\n'}),
    Case("batch vary a number", ["batch", "{d}/b.toml"], ["[vary]", "vary = 3"],
         files={"b.toml": 'kind = "batch"\nscenario = "s.toml"\nvary = 3\n', "s.toml": SIM}),
    Case("batch scenario a number", ["batch", "{d}/b.toml"], ["scenario = 3", "file name"],
         files={"b.toml": 'kind = "batch"\nscenario = 3\n'}),
    Case("kind a list", ["run", "{d}/s.toml"], ["kind = ['simulate']"],
         files={"s.toml": 'kind = ["simulate"]\n'}),
    Case("inputs a number", ["run", "{d}/s.toml"], ["[jetpack].inputs", "table"],
         files={"s.toml": SIM.split("[jetpack.inputs")[0] + "inputs = 4\n"}),
    # --- angles in degrees: the message quotes the degrees typed ------------------------------
    Case("alpha_max_deg 90 on run", ["run", "{d}/s.toml", "--set", "jetpack.alpha_max_deg=90"],
         ["--set jetpack.alpha_max_deg = 90", "out of range", "(0, 90) deg"],
         files={"s.toml": SIM}, after=_no_radians),
    Case("psi_deg 500", ["show", "model5_pid_3d", "--set", "jetpack.psi_deg=500"],
         ["jetpack.psi_deg = 500", "[-180, 180] deg"], after=_no_radians),
    Case("psi_deg a word", ["sweep", "{d}/s.toml", "--set", "jetpack.psi_deg=north"],
         ["jetpack.psi_deg = 'north'", "wrong type", "deg"], files={"s.toml": SWEEP},
         after=_no_radians),
    Case("alpha_max_deg 120 in the file", ["run", "{d}/s.toml"],
         ["s.toml", "jetpack.alpha_max_deg = 120", "(0, 90) deg", "line 4"],
         files={"s.toml": SIM.replace("[simulation]", "[params.jetpack]\nalpha_max_deg = 120\n"
                                      "[simulation]")}, after=_no_radians),
    Case("alpha_max_deg in an optimise file", ["optimise", "{d}/s.toml"],
         ["jetpack.alpha_max_deg = 95.5", "(0, 90) deg"],
         files={"s.toml": OPT + "[params.jetpack]\nalpha_max_deg = 95.5\n"}, after=_no_radians),
    Case("ocp alpha_max_deg just above 90",
         ["optimise", "{d}/s.toml", "--set", "ocp.alpha_max_deg=90.0000001"],
         ["alpha_max_deg = 90.0000001", "[0, 90] deg"], files={"s.toml": OPT},
         after=_no_radians),
    Case("ocp heading_f_deg 400 in the file", ["optimise", "{d}/s.toml"],
         ["s.toml", "[ocp] heading_f_deg = 400", "[-180, 180] deg"],
         files={"s.toml": OPT + "[ocp]\nheading_f_deg = 400\n"}, after=_no_radians),
    Case("ocp negative rate in degrees",
         ["optimise", "{d}/s.toml", "--set", "ocp.alpha_rate_max_deg_s=-3"],
         ["alpha_rate_max_deg_s = -3", "deg/s"], files={"s.toml": OPT}, after=_no_radians),
    Case("degrees under the radian key", ["run", "{d}/s.toml", "--set", "jetpack.alpha_max=45"],
         ["jetpack.alpha_max = 45", "rad", "in degrees: jetpack.alpha_max_deg"],
         files={"s.toml": SIM}),
    Case("the same angle twice", ["show", "{d}/s.toml"], ["alpha_max_deg", "alpha_max", "twice"],
         files={"s.toml": SWEEP + "[params.jetpack]\nalpha_max_deg = 30\nalpha_max = 0.5\n"}),
    # --- the command line itself ----------------------------------------------------------------
    Case("bare jetocp", [], ["give a COMMAND", "jetocp -h"]),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_case(case, tmp_path, capsys, monkeypatch):
    run_case(case, tmp_path, capsys, monkeypatch)


# --- real processes: standard input, pipes, a terminal, permissions ------------------------------
def jetocp(*argv: str, cwd: Path, stdin=None, input: str | bytes | None = None,
           prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """`python -m jetocp.cli ARGV` as a user runs it; no traceback whatever happens."""
    if isinstance(input, str):
        input = input.encode()
    r = subprocess.run([*prefix, sys.executable, "-m", "jetocp.cli", *argv], cwd=cwd,
                       stdin=stdin, input=input, capture_output=True, timeout=300)
    r.stdout, r.stderr = r.stdout.decode(), r.stderr.decode()
    assert "Traceback" not in r.stderr, r.stderr
    return r


def _one_line(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stderr.strip().count("\n") == 0, r.stderr
    for w in words:
        assert w in r.stderr, (w, r.stderr)


def test_show_reads_standard_input(tmp_path):
    r = jetocp("show", "-", cwd=tmp_path, input=BOM + crlf(OPT))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("# <stdin>  (resolved") and "z_f_m = 10.0" in r.stdout


def test_run_from_standard_input_is_the_run_of_the_file(tmp_path):
    (tmp_path / "s.toml").write_text(SIM)
    with open(tmp_path / "s.toml", "rb") as fh:
        r = jetocp("run", "-", "--no-figures", cwd=tmp_path, stdin=fh)
    assert r.returncode == 0, r.stderr
    assert jetocp("run", "s.toml", "--no-figures", cwd=tmp_path).returncode == 0
    stdin_csv = (tmp_path / "results" / "stdin" / "timeseries.csv").read_bytes()
    assert stdin_csv == (tmp_path / "results" / "s" / "timeseries.csv").read_bytes()
    assert stdin_csv.count(b"\n") == 12          # a header, then t = 0, 0.1, ..., 1 s


@pytest.mark.parametrize("text, words", [
    ("", ["'<stdin>'", "empty"]),
    ("kind = \n", ["'<stdin>'", "malformed TOML", "line 1"]),
    (SIM.replace("[simulation]", "[params.jetpack]\nkappa = 9\n[simulation]"),
     ["<stdin>: jetpack.kappa = 9", "[1, 1.3]"]),
    (SIM.replace("t_end = 1.0", "t_end = -1.0"), ["<stdin> [simulation].t_end = -1"]),
], ids=["empty", "malformed", "bad parameter", "bad table value"])
def test_standard_input_is_named_stdin_in_messages(tmp_path, text, words):
    _one_line(jetocp("run", "-", cwd=tmp_path, input=text), *words)
    assert not (tmp_path / "results").exists()


def test_standard_input_that_is_a_terminal(tmp_path):
    master, slave = pty.openpty()
    try:
        r = jetocp("show", "-", cwd=tmp_path, stdin=slave)
    finally:
        os.close(slave)
        os.close(master)
    _one_line(r, "'<stdin>'", "terminal", "jetocp run - < s.toml")


def test_names_in_a_scenario_from_stdin_are_found_from_the_working_directory(tmp_path):
    pid = find_scenario("model2_pid_altitude_1d_working").read_text(encoding="utf-8")
    (tmp_path / "pid.toml").write_text(pid)
    opt = OPT + '[compare]\nsimulation = "pid.toml"\n'
    r = jetocp("show", "-", cwd=tmp_path, input=opt)
    assert r.returncode == 0, r.stderr
    assert f'simulation = "{(tmp_path / "pid.toml").resolve()}"' in r.stdout
    batch = 'kind = "batch"\nscenario = "pid.toml"\n[vary."jetpack.m_dry"]\nlow = 70\nhigh = 90\n'
    r = jetocp("show", "-", cwd=tmp_path, input=batch)
    assert r.returncode == 0, r.stderr
    assert f'scenario = "{(tmp_path / "pid.toml").resolve()}"' in r.stdout
    # from a folder without it, the name is not found (and not looked for next to "<stdin>")
    (tmp_path / "other").mkdir()
    _one_line(jetocp("show", "-", cwd=tmp_path / "other", input=opt), "pid.toml", "not found")


def test_a_pipe_is_read_like_a_file(tmp_path):
    """`jetocp run <(cat s.toml)`: the shell passes /dev/fd/N, a pipe, not a regular file."""
    (tmp_path / "s.toml").write_text(SIM)
    bash = ("bash", "-c", f'exec "$0" -m jetocp.cli "$@" <(cat s.toml)')
    r = subprocess.run([*bash, sys.executable, "run", "--no-figures", "--out", "out"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert (tmp_path / "out" / "timeseries.csv").read_text().count("\n") == 12
    r = subprocess.run([*bash, sys.executable, "show"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.startswith("# /dev/fd/"), r.stderr
    # a pipe named /dev/stdin, as in `cat s.toml | jetocp show /dev/stdin`
    r = jetocp("show", "/dev/stdin", cwd=tmp_path, input=SWEEP)
    assert r.returncode == 0 and 'kind = "sweep"' in r.stdout, r.stderr


def test_a_file_that_cannot_be_read(tmp_path):
    """Tests run as root, whom chmod 000 does not stop: the process runs without the
    capabilities that bypass file permissions (setpriv), so the kernel refuses for real."""
    setpriv = shutil.which("setpriv")
    assert setpriv, "setpriv (util-linux) is needed to drop CAP_DAC_OVERRIDE"
    caps = "-dac_override,-dac_read_search"
    prefix = (setpriv, f"--inh-caps={caps}", f"--bounding-set={caps}")
    (tmp_path / "s.toml").write_text(SIM)
    (tmp_path / "locked").mkdir()
    (tmp_path / "locked" / "s.toml").write_text(SIM)
    os.chmod(tmp_path / "s.toml", 0)
    os.chmod(tmp_path / "locked", 0)
    try:
        for path in ("s.toml", "locked/s.toml"):
            for cmd in ("run", "show"):
                _one_line(jetocp(cmd, path, cwd=tmp_path, prefix=prefix), path,
                          "cannot be read (Permission denied)")
    finally:
        os.chmod(tmp_path / "locked", 0o755)
        os.chmod(tmp_path / "s.toml", 0o644)
    assert not (tmp_path / "results").exists()
