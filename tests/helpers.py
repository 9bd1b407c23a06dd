"""Shared test helpers."""
from jetocp.cli import main


def run_cli(capsys, *argv):
    """Run `jetocp ARGV` in-process: (exit code, stdout, stderr); never a traceback."""
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return rc, out, err
