"""Memory: estimate before starting, refuse what would not fit."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

from .errors import InputError

__all__ = ["available_memory", "check_memory", "memory_guard", "SAFE_SHARE"]

#: the share of available memory one job may plan to use
SAFE_SHARE = 0.5


def available_memory() -> int:
    """Bytes available now (MemAvailable on Linux; physical memory elsewhere)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def _fmt(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} TiB"


def check_memory(estimate: float, what: str, hint: str = "") -> None:
    """InputError (exit 2) when ``estimate`` bytes exceed SAFE_SHARE of the available memory.

    ``what`` names the job ("sweep grid 7000 x 7000"); ``hint`` says how to make it smaller."""
    limit = SAFE_SHARE * available_memory()
    if estimate > limit:
        tail = f"; {hint}" if hint else ""
        raise InputError(
            f"{what}: needs about {_fmt(estimate)} of memory, more than the "
            f"{_fmt(limit)} limit ({SAFE_SHARE:.0%} of the {_fmt(limit / SAFE_SHARE)} "
            f"available){tail}"
        )


@contextlib.contextmanager
def memory_guard(estimate: float, what: str, hint: str = "") -> Iterator[None]:
    """Turn a MemoryError inside the block into InputError (exit 2) naming the estimate: the
    estimate passed :func:`check_memory` but the memory was not there when it was needed."""
    try:
        yield
    except MemoryError:
        tail = f"; {hint}" if hint else ""
        raise InputError(
            f"{what}: ran out of memory (estimated {_fmt(estimate)}, "
            f"{_fmt(available_memory())} available now){tail}"
        ) from None
