"""Output writing shared by every command: atomic directories, CSV/JSON, progress on stderr."""
from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from .errors import InputError

__all__ = ["atomic_dir", "write_json", "write_csv", "Progress", "to_jsonable"]


@contextlib.contextmanager
def atomic_dir(out: str | Path) -> Iterator[Path]:
    """Write into a temporary sibling of ``out`` and move it in place only on success, so a
    failed or killed run leaves no half-written results (an old ``out`` is replaced whole)."""
    out = Path(out)
    parent = out.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=parent))
        # mkdtemp makes 0700; the results directory should get the user's usual permissions
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
    except OSError as exc:
        raise InputError(f"--out '{out}': cannot write there ({exc.strerror})") from None
    if out.exists() and not out.is_dir():
        shutil.rmtree(tmp, ignore_errors=True)
        raise InputError(f"--out '{out}': exists and is not a directory")
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = parent / f".{out.name}.old-{os.getpid()}"
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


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
