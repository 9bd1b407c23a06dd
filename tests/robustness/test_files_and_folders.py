"""Robustness catalogue: files and folders — where a user points ``--out``.

A results folder may replace only an earlier jetocp result (its manifest.json lists what jetocp
wrote); every other target that replacing could destroy is refused with exit 2, a one-line
reason and nothing touched. The harness (catalogue.py) also checks that no file outside the
results folder changed and that no hidden temporary folder is left; the cases below add that a
refused folder's own files are intact.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from jetocp.output import MANIFEST

from .catalogue import REPO, SC, Case, run_case

RUN = ["run", SC + "model1_open_loop_1d.toml", "--no-figures"]
SWEEP = ["sweep", SC + "sizing.toml", "--no-figures"]
SIZE = ["size", SC + "sizing.toml", "--no-figures"]
OPTIMISE = ["optimise", SC + "takeoff_min_energy.toml", "--no-figures"]
BATCH_FILE = ('kind = "batch"\nscenario = "base/m1.toml"\nsamples = 3\nseed = 1\n'
              '[vary."jetpack.m_dry"]\ndist = "uniform"\nlow = 60.0\nhigh = 70.0\n')
M1 = (REPO / "scenarios" / "model1_open_loop_1d.toml").read_text(encoding="utf-8")
SIZING = (REPO / "scenarios" / "sizing.toml").read_text(encoding="utf-8")
DRAFT = {"thesis/draft.tex": "\\chapter{Results}\nmy only copy\n"}
REFUSED = ["--out", "jetocp did not write", "new or empty folder"]


def _earlier(folder: str, files: dict[str, str]) -> dict[str, str]:
    """An earlier jetocp result: its files and the manifest that lists them."""
    out = {f"{folder}/{k}": v for k, v in files.items()}
    out[f"{folder}/{MANIFEST}"] = json.dumps({"jetocp_result": True, "version": "0.1.0",
                                              "command": "jetocp run", "created": "",
                                              "files": sorted(files)})
    return out


def intact(files: dict[str, str]):
    """After the run: each of ``files`` (below the case folder) still holds its text."""
    def check(d: Path, out: str, err: str) -> None:
        for rel, text in files.items():
            assert (d / rel).read_text(encoding="utf-8") == text, f"{rel} changed"
    return check


def replaced(folder: str, expect: str):
    """After the run: ``folder`` is a fresh jetocp result holding ``expect``, the earlier
    result's own files are gone, and the replacement was said."""
    def check(d: Path, out: str, err: str) -> None:
        m = json.loads((d / folder / MANIFEST).read_text())
        assert m["jetocp_result"] is True and expect in m["files"]
        assert m["command"].startswith("jetocp ") and m["created"]
        assert not (d / folder / "old.json").exists()
        said = [ln for ln in out.splitlines() if ln.startswith("replaced earlier jetocp result in")]
        assert len(said) == 1 and said[0].endswith(folder), out
    return check


def written(folder: str, expect: str):
    def check(d: Path, out: str, err: str) -> None:
        assert (d / folder / expect).is_file() and (d / folder / MANIFEST).is_file()
        assert "replaced" not in out
    return check


CASES: list[Case] = [
    # --- a folder jetocp did not write: refused whatever the command, its files intact ------
    Case("out onto a thesis folder (run)", RUN + ["--out", "{d}/thesis"], REFUSED, files=DRAFT,
         after=intact(DRAFT)),
    Case("out onto a thesis folder (sweep)", SWEEP + ["--out", "{d}/thesis"], REFUSED,
         files=DRAFT, after=intact(DRAFT)),
    Case("out onto a thesis folder (size)", SIZE + ["--out", "{d}/thesis"], REFUSED, files=DRAFT,
         after=intact(DRAFT)),
    Case("out onto a thesis folder (optimise)", OPTIMISE + ["--out", "{d}/thesis"], REFUSED,
         files=DRAFT, after=intact(DRAFT)),
    Case("out onto a thesis folder (batch)", ["batch", "{d}/mc.toml", "--out", "{d}/thesis"],
         REFUSED, files={**DRAFT, "mc.toml": BATCH_FILE, "base/m1.toml": M1},
         after=intact(DRAFT)),
    Case("default results folder is a user folder", RUN,
         ["results/model1_open_loop_1d", "jetocp did not write"],
         files={"results/model1_open_loop_1d/notes.md": "mine\n"},
         after=intact({"results/model1_open_loop_1d/notes.md": "mine\n"})),
    Case("someone else's manifest.json", RUN + ["--out", "{d}/pkg"], REFUSED,
         files={"pkg/manifest.json": '{"name": "my-package", "files": ["a.py"]}', "pkg/a.py": "x"},
         after=intact({"pkg/a.py": "x"})),
    Case("a marker that is not JSON", RUN + ["--out", "{d}/pkg"], REFUSED,
         files={f"pkg/{MANIFEST}": "jetocp_result = true"},
         after=intact({f"pkg/{MANIFEST}": "jetocp_result = true"})),
    Case("notes added to an earlier result", RUN + ["--out", "{d}/res"],
         ["--out", "holds files jetocp did not write (notes.txt)"],
         files={**_earlier("res", {"old.json": "{}"}), "res/notes.txt": "my notes"},
         after=intact({"res/notes.txt": "my notes", "res/old.json": "{}"})),
    Case("a subfolder added to an earlier result", SWEEP + ["--out", "{d}/res"],
         ["--out", "holds files jetocp did not write (mine/data.csv)"],
         files={**_earlier("res", {"old.json": "{}"}), "res/mine/data.csv": "1,2"},
         after=intact({"res/mine/data.csv": "1,2"})),
    # --- places whose replacement would take everything with it -----------------------------
    Case("out is the working directory '.'", RUN + ["--out", "."],
         ["--out '.'", "is the working directory"], files=DRAFT, after=intact(DRAFT)),
    Case("out is the working directory as an absolute path", RUN + ["--out", "{d}"],
         ["is the working directory"], files=DRAFT, after=intact(DRAFT)),
    Case("out is the working directory with a trailing slash", SWEEP + ["--out", "{d}/"],
         ["is the working directory"]),
    Case("out is the working directory by a detour", SIZE + ["--out", "{d}/thesis/.."],
         ["thesis/..", "is the working directory"], files=DRAFT, after=intact(DRAFT)),
    Case("out contains the working directory", OPTIMISE + ["--out", ".."],
         ["--out '..'", "contains the working directory"]),
    Case("out is the home directory", RUN + ["--out", "{d}/home"],
         ["is your home directory"], files={"home/.bashrc": "export A=1\n"},
         after=intact({"home/.bashrc": "export A=1\n"})),
    Case("out contains the home directory", SWEEP + ["--out", "{d}/users"],
         ["contains your home directory"], files={"users/me/.profile": "x\n"}),
    Case("out is the filesystem root", RUN + ["--out", "/"], ["--out '/'", "filesystem root"]),
    Case("out is the filesystem root (batch)", ["batch", "{d}/mc.toml", "--out", "/"],
         ["filesystem root"], files={"mc.toml": BATCH_FILE, "base/m1.toml": M1}),
    # --- folders holding an input of the run ---------------------------------------------
    Case("out is the scenario's folder", ["run", "{d}/proj/m1.toml", "--out", "{d}/proj"],
         ["--out", "contains the input file", "m1.toml"], files={"proj/m1.toml": M1},
         after=intact({"proj/m1.toml": M1})),
    Case("out is the scenario's folder, relative", ["run", "proj/m1.toml", "--out", "proj"],
         ["--out 'proj'", "contains the input file 'proj/m1.toml'"], files={"proj/m1.toml": M1},
         after=intact({"proj/m1.toml": M1})),
    Case("out is an ancestor of the scenario", ["run", "{d}/a/b/m1.toml", "--out", "{d}/a"],
         ["contains the input file"], files={"a/b/m1.toml": M1},
         after=intact({"a/b/m1.toml": M1})),
    Case("out is the sweep scenario's folder", ["sweep", "{d}/s/sizing.toml", "--out", "{d}/s"],
         ["contains the input file"], files={"s/sizing.toml": SIZING},
         after=intact({"s/sizing.toml": SIZING})),
    Case("out is the bundled scenarios folder", RUN + ["--out", SC],
         ["contains the input file", "model1_open_loop_1d.toml"]),
    Case("out is the batch file's base scenario folder", ["batch", "{d}/mc.toml", "--out",
                                                          "{d}/base"],
         ["contains the input file", "m1.toml"], files={"mc.toml": BATCH_FILE, "base/m1.toml": M1},
         after=intact({"base/m1.toml": M1})),
    Case("out is the batch table's folder", ["batch", SC + "model1_open_loop_1d.toml", "--table",
                                             "{d}/tab/sets.csv", "--out", "{d}/tab"],
         ["contains the input file", "sets.csv"],
         files={"tab/sets.csv": "jetpack.m_dry\n70\n80\n"},
         after=intact({"tab/sets.csv": "jetpack.m_dry\n70\n80\n"})),
    # --- not a folder, or not writable -------------------------------------------------------
    Case("out is a file", RUN + ["--out", "{d}/out.txt"], ["--out", "exists and is not a directory"],
         files={"out.txt": "keep me"}, after=intact({"out.txt": "keep me"})),
    Case("out is the scenario file itself", ["run", "{d}/m1.toml", "--out", "{d}/m1.toml"],
         ["exists and is not a directory"], files={"m1.toml": M1}, after=intact({"m1.toml": M1})),
    Case("out below a file", SIZE + ["--out", "{d}/out.txt/res"],
         ["--out", "cannot write there", "is not a directory"], files={"out.txt": "keep me"},
         after=intact({"out.txt": "keep me"})),
    Case("out where nothing can be written", RUN + ["--out", "/proc/jetocp-results"],
         ["--out '/proc/jetocp-results'", "cannot write there"]),
    # --- allowed: an earlier jetocp result is replaced (and that is said), new or empty folders
    Case("replace an earlier run result", RUN + ["--out", "{d}/res"],
         ["replaced earlier jetocp result"], code=0,
         files=_earlier("res", {"old.json": "{}"}), after=replaced("res", "timeseries.csv")),
    Case("replace an earlier sweep result", SWEEP + ["--out", "{d}/res"],
         ["replaced earlier jetocp result"], code=0,
         files=_earlier("res", {"old.json": "{}", "figures/a.png": "png"}),
         after=replaced("res", "grid.csv")),
    Case("replace an earlier result in the default folder", RUN,
         ["replaced earlier jetocp result"], code=0,
         files=_earlier("results/model1_open_loop_1d", {"old.json": "{}"}),
         after=replaced("results/model1_open_loop_1d", "summary.json")),
    Case("out is an empty folder", RUN + ["--out", "{d}/empty"], ["wrote"], code=0,
         after=written("empty", "timeseries.csv")),
    Case("out is a new nested folder", SIZE + ["--out", "{d}/a/b/c"], ["wrote"], code=3,
         after=written("a/b/c", "result.json")),
    Case("out next to the scenario", ["run", "{d}/proj/m1.toml", "--out", "{d}/proj/results"],
         ["wrote"], code=0, files={"proj/m1.toml": M1},
         after=written("proj/results", "timeseries.csv")),
]

#: environment of a case ({d}: its folder)
ENV = {"out is the home directory": {"HOME": "{d}/home"},
       "out contains the home directory": {"HOME": "{d}/users/me"}}
#: empty folders made before a case
EMPTY = {"out is an empty folder": ["empty"]}


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_case(case, tmp_path, capsys, monkeypatch):
    for k, v in ENV.get(case.id, {}).items():
        monkeypatch.setenv(k, v.replace("{d}", str(tmp_path)))
    for name in EMPTY.get(case.id, []):
        (tmp_path / name).mkdir()
    run_case(case, tmp_path, capsys, monkeypatch)
