import os

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_terminal_summary(terminalreporter):
    try:
        from tests.test_robustness import CASES
    except Exception:  # the catalogue module failed to import: its own tests report why
        return
    terminalreporter.write_line(f"robustness catalogue: {len(CASES)} bad-input cases, each "
                                f"checked for exit code, message and no traceback")
