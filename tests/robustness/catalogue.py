"""The robustness catalogue's one harness.

A case is what a user types (``{d}`` stands for a fresh temporary folder holding the case's files,
``scenarios/`` for the bundled scenarios), what they should see (exit code, words of the message)
and what must not happen: a traceback, a message of more than one line for a user mistake, a file
outside the results folder changed or removed, a hidden temporary folder left behind.

Each module ``tests/robustness/test_*.py`` holds the cases of one thing a user does and a
``CASES`` list; conftest.py counts them all.
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from jetocp.cli import main

REPO = Path(__file__).resolve().parents[2]
SC = "scenarios/"


@dataclass
class Case:
    id: str
    argv: list[str]
    words: list[str]
    code: int = 2
    files: dict[str, str | bytes] = field(default_factory=dict)
    #: paths below {d} that the command may create or change (its results); '--out X' is added
    outputs: list[str] = field(default_factory=list)
    #: an extra check on the folder after the run: f(d, out, err) -> None (asserts)
    after: Callable[[Path, str, str], None] | None = None


def snapshot(root: Path) -> dict[str, tuple[int, str]]:
    """Every file below ``root``: relative path -> (size, sha1)."""
    snap = {}
    for dirpath, dirs, files in os.walk(root):
        # Python's bytecode cache is not a user file (importing jetocp.scenarios, the bundled
        # scenarios' package, may write scenarios/__pycache__ during a case)
        dirs[:] = [x for x in dirs if x != "__pycache__"]
        for f in files:
            p = Path(dirpath) / f
            try:
                data = p.read_bytes()
            except OSError:
                continue
            snap[str(p.relative_to(root))] = (len(data), hashlib.sha1(data).hexdigest())
    return snap


def materialise(case: Case, d: Path) -> list[str]:
    """Write the case's files into ``d``; the argv with {d} and scenarios/ resolved."""
    for name, content in case.files.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8")
    argv = []
    for a in case.argv:
        a = a.replace("{d}", str(d))
        if a.startswith(SC):
            a = str(REPO / "scenarios") + "/" + a[len(SC):]
        argv.append(a)
    return argv


def _allowed(case: Case, argv: list[str], d: Path) -> list[Path]:
    allowed = [d / "results"] + [d / o for o in case.outputs]
    for i, a in enumerate(argv[:-1]):
        if a == "--out":
            allowed.append(Path(argv[i + 1]))
    return [p.resolve() for p in allowed]


def _inside(p: Path, dirs: list[Path]) -> bool:
    return any(p == a or a in p.parents for a in dirs)


def run_case(case: Case, d: Path, capsys, monkeypatch) -> tuple[int, str, str]:
    """Run one case in-process with the working directory in ``d``; assert everything a case
    promises. Returns (exit code, stdout, stderr)."""
    argv = materialise(case, d)
    monkeypatch.chdir(d)
    before_d, before_sc = snapshot(d), snapshot(REPO / "scenarios")
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    out, err = capsys.readouterr()
    assert rc == case.code, (rc, out, err)
    assert "Traceback" not in err + out, err
    if case.code == 2:
        assert err.strip().count("\n") <= 1, err  # argparse: usage + one line; ours: one line
        msg = err.strip().splitlines()[-1] if err.strip() else ""
    else:
        msg = (out + err).strip()
    for w in case.words:
        assert w in msg, (w, msg)
    allowed = _allowed(case, argv, d)
    after_d = snapshot(d)
    for rel, sig in before_d.items():
        p = (d / rel).resolve()
        if not _inside(p, allowed):
            assert after_d.get(rel) == sig, f"user file {rel} changed or removed"
    for rel in after_d:
        p = (d / rel).resolve()
        assert rel in before_d or _inside(p, allowed), f"file {rel} written outside the results"
    leftovers = [p.name for p in d.rglob(".*tmp*")]
    assert not leftovers, f"temporary leftovers: {leftovers}"
    assert snapshot(REPO / "scenarios") == before_sc, "a bundled scenario changed"
    if case.after:
        case.after(d, out, err)
    return rc, out, err
