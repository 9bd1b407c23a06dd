"""Robustness catalogue: signals — Ctrl-C (SIGINT) and SIGTERM (timeouts, batch schedulers)
sent to real ``jetocp`` processes while they work.

Every command stops within 2 s (the issue's bound) with exit 130 / 143 and one line on stderr,
no traceback, and nothing partial left: no hidden temporary folder (``.NAME.tmp-*``,
``.NAME.old-*``) and ``--out`` either absent or holding the earlier result untouched. The work
is chosen long enough (a stiff 300 s run, grids of millions of points, a 1000-interval NLP, a
5000-sample batch) that the signal always arrives while it runs.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from jetocp.output import atomic_dir, write_json

from .catalogue import REPO, SC, materialise, snapshot

#: the issue's bound: from the signal to the process's exit
BOUND_S = 2.0
SAID = {signal.SIGINT: (130, "jetocp: interrupted"), signal.SIGTERM: (143, "jetocp: terminated")}
PROGRESS = re.compile(r"^.+: +\d+% \(\d+/\d+\)")

STIFF_RUN = ["run", SC + "model2_pid_altitude_1d.toml", "--set", "simulation.t_end=300",
             "--set", "simulation.rtol=1e-12", "--set", "simulation.atol=1e-12", "--set",
             "jetpack.inputs.mdot.P=1e7", "--no-figures"]
BIG_SWEEP = ["sweep", SC + "sizing.toml", "--set", "grid.D1_n=600", "--set", "grid.D2_n=600",
             "--set", "grid.altitude_range_m=[2.0, 10.0]", "--set", "grid.n_altitudes=40",
             "--no-figures"]
WIDE_SWEEP = ["sweep", SC + "sizing.toml", "--set", "grid.D1_n=700", "--set", "grid.D2_n=700",
              "--no-figures"]
BIG_SIZE = ["size", SC + "sizing_altitude_range.toml", "--set", "nlp.check_grid_n=800",
            "--no-figures"]
LONG_OPTIMISE = ["optimise", SC + "takeoff_min_energy.toml", "--set", "transcription.N=1000",
                 "--set", "transcription.expand=mx", "--no-figures"]
BIG_NLP = ["optimise", SC + "takeoff_min_energy.toml", "--set", "transcription.N=1000",
           "--no-figures"]
BIG_BATCH = ["batch", SC + "batch_montecarlo_mass_kappa.toml", "--samples", "5000"]


@dataclass
class SignalCase:
    id: str
    argv: list[str]
    sig: int
    #: when the command is working: "stderr:TEXT" (TEXT printed), "tmp" (its temporary results
    #: folder exists) or "after:S" (S seconds after start, past start-up)
    ready: str
    #: an earlier jetocp result in --out that must survive
    earlier: bool = False
    files: dict[str, str] = field(default_factory=dict)


CASES: list[SignalCase] = [
    SignalCase("Ctrl-C during a stiff long run", STIFF_RUN + ["--out", "{d}/res"],
               signal.SIGINT, "after:6"),
    SignalCase("SIGTERM during a stiff long run, earlier result kept",
               STIFF_RUN + ["--out", "{d}/res"], signal.SIGTERM, "after:6", earlier=True),
    SignalCase("SIGTERM during a sweep of 14 million points", BIG_SWEEP + ["--out", "{d}/res"],
               signal.SIGTERM, "stderr:jetocp sweep:"),
    SignalCase("Ctrl-C while a sweep writes grid.csv, earlier result kept",
               WIDE_SWEEP + ["--out", "{d}/res"], signal.SIGINT, "tmp", earlier=True),
    SignalCase("Ctrl-C during the sizing NLP's check grid", BIG_SIZE + ["--out", "{d}/res"],
               signal.SIGINT, "stderr:jetocp sweep:"),
    SignalCase("Ctrl-C during IPOPT iterations", LONG_OPTIMISE + ["--out", "{d}/res"],
               signal.SIGINT, "stderr:IPOPT iterations"),
    # ready when it says it is building: a fixed wait raced Python's start-up on a loaded machine
    SignalCase("SIGTERM while CasADi builds a large NLP", BIG_NLP + ["--out", "{d}/res"],
               signal.SIGTERM, "stderr:building the NLP", earlier=True),
    SignalCase("Ctrl-C during a 5000-sample batch", BIG_BATCH + ["--out", "{d}/res"],
               signal.SIGINT, "stderr:batch "),
    SignalCase("SIGTERM during a batch, earlier result kept", BIG_BATCH + ["--out", "{d}/res"],
               signal.SIGTERM, "stderr:batch ", earlier=True),
    SignalCase("SIGTERM during validate", ["validate"], signal.SIGTERM, "stderr:running"),
    SignalCase("Ctrl-C during validate", ["validate", "--csv", "{d}/table.csv"], signal.SIGINT,
               "stderr:running"),
]


def _leftovers(d: Path) -> list[str]:
    return [str(p.relative_to(d)) for p in d.rglob(".*") if ".tmp-" in p.name or ".old-" in p.name]


def _is_ready(how: str, proc: subprocess.Popen, t0: float, d: Path, err: Path) -> bool:
    kind, _, arg = how.partition(":")
    if kind == "after":
        return time.monotonic() - t0 >= float(arg)
    if kind == "tmp":
        return bool(_leftovers(d))
    return arg in err.read_text(errors="replace")


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_case(case, tmp_path):
    d = tmp_path
    argv = materialise(case, d)
    out = d / "res"
    if case.earlier:
        with atomic_dir(out) as tmp:
            write_json(tmp / "summary.json", {"earlier": True})
    before = snapshot(d)
    err = d / "stderr.txt"
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    with open(d / "stdout.txt", "w") as fo, open(err, "w") as fe:
        proc = subprocess.Popen([sys.executable, "-m", "jetocp.cli", *argv], cwd=d, stdout=fo,
                                stderr=fe, env=env)
    try:
        t0 = time.monotonic()
        while not _is_ready(case.ready, proc, t0, d, err):
            assert proc.poll() is None, ("finished before the signal", proc.returncode,
                                         err.read_text())
            assert time.monotonic() - t0 < 300, "never started working"
            time.sleep(0.05)
        assert proc.poll() is None, ("finished before the signal", err.read_text())
        mark = len(err.read_text(errors="replace"))
        ts = time.monotonic()
        proc.send_signal(case.sig)
        rc = proc.wait(timeout=60)
        took = time.monotonic() - ts
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    print(f"{case.id}: exit {rc}, {took:.2f} s after the signal")   # shown by pytest -s
    code, line = SAID[case.sig]
    text = err.read_text(errors="replace")
    assert rc == code, (rc, text)
    assert took <= BOUND_S, f"stopped {took:.2f} s after the signal"
    assert "Traceback" not in text, text
    said = [ln for ln in text[mark:].strip().splitlines() if not PROGRESS.match(ln)]
    assert said == [line], text[mark:]
    assert not _leftovers(d), _leftovers(d)
    after = snapshot(d)
    for rel, sig in before.items():
        assert after.get(rel) == sig, f"{rel} changed"      # incl. the earlier result
    new = {rel for rel in after if rel not in before} - {"stdout.txt", "stderr.txt"}
    assert not new, f"partial output: {sorted(new)}"


def test_bare_jetocp_prints_usage_and_exits_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "jetocp.cli"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and p.stdout == ""
    usage, msg = p.stderr.strip().splitlines()
    assert usage.startswith("usage: jetocp") and msg.startswith("jetocp: error: give a COMMAND")
