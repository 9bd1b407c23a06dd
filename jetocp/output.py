"""Output writing shared by every command: results folders that never destroy a user's files,
CSV/JSON, progress on stderr.

A results folder is written into a hidden temporary sibling and moved into place whole on
success; it carries a marker, ``manifest.json`` (``"jetocp_result": true`` and the files it
wrote), so that a later run may replace it — and only it: ``--out`` onto a folder jetocp did not
write is refused (:func:`check_out_dir`).
"""
from __future__ import annotations

import contextlib
import csv
import datetime
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from .errors import InputError

__all__ = ["atomic_dir", "check_out_dir", "MANIFEST", "write_json", "write_csv", "Progress",
           "to_jsonable", "remove_temporaries", "record_command"]

#: the marker file of a results folder
MANIFEST = "manifest.json"

#: temporary siblings being written (removed on every way out, also by the CLI's watchdog)
_TEMPORARIES: set[Path] = set()
#: held while a results folder is moved into place or a temporary sibling is removed: the
#: CLI's watchdog (a forced exit after an unanswered signal) waits for it
CRITICAL = threading.RLock()
_COMMAND: list[str] | None = None


def record_command(argv: Sequence[str]) -> None:
    """The command line recorded in every manifest (set by the CLI; else ``sys.argv``)."""
    global _COMMAND
    _COMMAND = list(argv)


# --------------------------------------------------------------------------------------------
# where results may go
# --------------------------------------------------------------------------------------------
def _manifest(folder: Path) -> dict[str, Any] | None:
    """The folder's manifest if it is a jetocp result, else None."""
    try:
        m = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    ok = isinstance(m, dict) and m.get("jetocp_result") is True and isinstance(m.get("files"), list)
    return m if ok else None


def _files(folder: Path) -> list[str]:
    """Every file below ``folder`` (relative, '/'-separated), sorted."""
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")
                  if not p.is_dir())


def _contains(folder: Path, p: Path) -> bool:
    return folder == p or folder in p.parents


def check_out_dir(out: str | Path, protect: Iterable[str | Path | None] = ()) -> bool:
    """Refuse (InputError, exit 2) an ``--out`` whose replacement could destroy what jetocp did
    not write: a file; a filesystem root, the home or the working directory or a folder holding
    them; a folder holding one of the ``protect`` files (the scenario, a table); a non-empty
    folder without jetocp's marker, or one holding files its manifest does not list; a place
    that cannot be written. Returns True when an earlier jetocp result will be replaced.
    Called by every command before its work (fail fast) and again when writing."""
    shown = str(out)
    o = Path(out).resolve()

    def no(why: str) -> InputError:
        return InputError(f"--out '{shown}': {why}")

    if o.exists() and not o.is_dir():
        raise no("exists and is not a directory")
    if o.parent == o or os.path.ismount(o):
        raise no("is a filesystem root; give a folder for the results (e.g. results/run1)")
    home, cwd = Path.home().resolve(), Path.cwd().resolve()
    for place, what in ((home, "your home directory"), (cwd, "the working directory")):
        if o == place:
            raise no(f"is {what}; give a new folder for the results (e.g. results/run1)")
        if _contains(o, place):
            raise no(f"contains {what}; give a new folder for the results")
    for p in protect:
        if p is not None and Path(p).exists() and _contains(o, Path(p).resolve()):
            raise no(f"contains the input file '{p}' (replacing the folder would delete it); "
                     f"give another folder")
    replaces = False
    if o.is_dir() and any(o.iterdir()):
        m = _manifest(o)
        if m is None:
            raise no(f"is a non-empty folder that jetocp did not write (no {MANIFEST}); give a "
                     f"new or empty folder")
        foreign = [f for f in _files(o) if f != MANIFEST and f not in m["files"]]
        if foreign:
            more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
            raise no(f"holds files jetocp did not write ({', '.join(foreign[:3])}{more}); move "
                     f"them or give another folder")
        replaces = True
    _check_writable(o, no)
    return replaces


def _check_writable(o: Path, no: Any) -> None:
    """Try it (a temporary folder made and removed where ``o`` will be made): permission bits
    do not tell (root, ACLs, read-only mounts, /proc)."""
    anc = o.parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise no(f"cannot write there ('{anc}' is not a directory)")
    try:
        with _signals_deferred():
            os.rmdir(tempfile.mkdtemp(prefix=f".{o.name}.tmp-", dir=anc))
    except OSError as exc:
        raise no(f"cannot write there ('{anc}': {exc.strerror})") from None
    if o.is_dir() and not os.access(o, os.W_OK | os.X_OK):
        raise no("cannot replace it (the folder is not writable)")


# --------------------------------------------------------------------------------------------
# atomic results folders
# --------------------------------------------------------------------------------------------
@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Moving a folder into place or removing a temporary one must not be cut short: SIGINT
    and SIGTERM are held back (recorded, then re-delivered to the usual handler afterwards)
    and the CLI's watchdog waits."""
    got: list[int] = []
    old = {}
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(s) is not None:       # None: a handler not set from Python
                old[s] = signal.signal(s, lambda signum, frame: got.append(signum))
    try:
        with CRITICAL:
            yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if got:
            signal.raise_signal(got[0])


def _remove(tmp: Path) -> None:
    with _signals_deferred():
        shutil.rmtree(tmp, ignore_errors=True)
        _TEMPORARIES.discard(tmp)


def remove_temporaries() -> None:
    """Remove every temporary sibling still being written (the CLI's forced exit)."""
    with CRITICAL:
        for tmp in list(_TEMPORARIES):
            shutil.rmtree(tmp, ignore_errors=True)
            _TEMPORARIES.discard(tmp)


@contextlib.contextmanager
def atomic_dir(out: str | Path, protect: Iterable[str | Path | None] = ()) -> Iterator[Path]:
    """Write into a temporary sibling of ``out`` and move it in place only on success, so a
    failed, interrupted or killed run leaves no half-written results. ``out`` must pass
    :func:`check_out_dir` (``protect``: input files the folder must not hold), checked before
    and again just before the move; an earlier jetocp result there is replaced whole, and
    that is said on stdout. The temporary sibling is removed on every way out."""
    protect = list(protect)
    check_out_dir(out, protect)
    o = Path(out).resolve()
    try:
        with _signals_deferred():
            o.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{o.name}.tmp-", dir=o.parent))
            _TEMPORARIES.add(tmp)
    except OSError as exc:
        raise InputError(f"--out '{out}': cannot write there ({exc.strerror})") from None
    try:
        # mkdtemp makes 0700; the results directory should get the user's usual permissions
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        yield tmp
        _write_manifest(tmp)
        replaces = check_out_dir(out, protect)    # the folder may have changed meanwhile
    except BaseException:
        _remove(tmp)
        raise
    with _signals_deferred():
        try:
            _move_into_place(tmp, o)
        except OSError as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            _TEMPORARIES.discard(tmp)
            raise InputError(f"--out '{out}': cannot move the results there ({exc.strerror})"
                             ) from None
    if replaces:
        print(f"replaced earlier jetocp result in {out}")


def _move_into_place(tmp: Path, o: Path) -> None:
    """``tmp`` becomes ``o``; an earlier ``o`` is moved aside first and removed after (put
    back if the move fails)."""
    old = None
    if o.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{o.name}.old-", dir=o.parent))
        os.replace(o, old)            # onto the empty folder just made: a unique name
    try:
        os.replace(tmp, o)
    except OSError:
        if old is not None:
            os.replace(old, o)
        raise
    _TEMPORARIES.discard(tmp)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _write_manifest(tmp: Path) -> None:
    from . import __version__
    write_json(tmp / MANIFEST, {
        "jetocp_result": True, "version": __version__,
        "command": " ".join(["jetocp", *_COMMAND] if _COMMAND is not None else sys.argv),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "files": _files(tmp)})


# --------------------------------------------------------------------------------------------
# JSON and CSV
# --------------------------------------------------------------------------------------------
def to_jsonable(obj: Any) -> Any:
    """numpy → Python, non-finite floats → None (JSON has no NaN)."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def write_json(path: str | Path, data: Any) -> None:
    """Indented JSON; numpy values converted and NaN/inf written as null."""
    Path(path).write_text(json.dumps(to_jsonable(data), indent=2) + "\n", encoding="utf-8")


def write_csv(path: str | Path, columns: Mapping[str, Sequence[Any]]) -> None:
    """One column per key; all columns the same length."""
    names = list(columns)
    n = len(columns[names[0]]) if names else 0
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        cols = [columns[k] for k in names]
        for i in range(n):
            w.writerow([_fmt(c[i]) for c in cols])


def _fmt(v: Any) -> Any:
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return v


class Progress:
    """A one-line progress bar on stderr, shown only when work lasts longer than ``delay`` s."""

    def __init__(self, total: int, label: str, delay: float = 1.0, stream: Any = None):
        self.total, self.label, self.delay = max(int(total), 1), label, delay
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.shown = False
        self.n = 0

    def update(self, n: int = 1) -> None:
        self.n = min(self.n + n, self.total)
        dt = time.perf_counter() - self.t0
        if dt >= self.delay or self.shown:
            self.shown = True
            frac = self.n / self.total
            bar = "#" * int(30 * frac)
            eta = dt / frac - dt if frac > 0 else float("nan")
            self.stream.write(f"\r{self.label} [{bar:<30}] {self.n}/{self.total} "
                              f"{dt:5.1f}s elapsed, ~{eta:4.0f}s left ")
            self.stream.flush()

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
