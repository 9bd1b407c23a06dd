import importlib
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


def robustness_cases() -> dict[str, list]:
    """Every catalogue module's CASES, by module name (tests/robustness/test_*.py)."""
    found = {}
    for p in sorted((Path(__file__).parent / "robustness").glob("test_*.py")):
        mod = importlib.import_module(f"tests.robustness.{p.stem}")
        if hasattr(mod, "CASES"):
            found[p.stem[len("test_"):]] = mod.CASES
    return found


def pytest_terminal_summary(terminalreporter):
    try:
        found = robustness_cases()
    except Exception:  # a catalogue module failed to import: its own tests report why
        return
    n = sum(len(c) for c in found.values())
    parts = ", ".join(f"{k.replace('_', ' ')} {len(c)}" for k, c in found.items())
    terminalreporter.write_line(f"robustness catalogue: {n} cases ({parts}), each checked for "
                                f"exit code, message, no traceback and no user file changed")
