"""The README's promises: its first command runs the bundled default end to end, and its Python
snippet runs as written (as Dymos tests its README)."""
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_first_command_runs_the_default_scenario(tmp_path):
    first = re.search(r"```bash\n(.*?)\n", README).group(1)
    install, job = first.split(" && ", 1)
    assert install == "python -m pip install -e ."      # jetocp is installed in this environment
    argv = shlex.split(job)
    assert argv[0] == "jetocp"
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    r = subprocess.run([sys.executable, "-m", "jetocp.cli", *argv[1:]], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    out = tmp_path / argv[argv.index("--out") + 1]
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "Solve_Succeeded" and res["success"] is True
    assert res["resim_final_error"] < 1e-3
    assert (out / "trajectory.csv").is_file() and list(out.glob("*.png"))
    # the README's headline for this scenario: it saves energy against the PID take-off
    assert res["comparison"]["saving_pct"] > 0


def test_python_snippet_runs():
    block = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        exec(compile(block, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)


def test_console_script_installed():
    """`pip install -e .` puts the `jetocp` command beside the interpreter (pyproject scripts)."""
    exe = Path(sys.executable).parent / "jetocp"
    assert exe.is_file(), f"no console script at {exe}"
    r = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith("jetocp ")
