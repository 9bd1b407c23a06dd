"""Documentation that cannot drift: generated reference, documented public API, README commands."""
import importlib
import inspect
import re
from pathlib import Path

import pytest

from jetocp import docgen

ROOT = Path(__file__).resolve().parent.parent


def test_scenario_reference_is_generated():
    committed = (ROOT / "docs" / "scenario_reference.md").read_text(encoding="utf-8")
    assert committed == docgen.render(), "run `python -m jetocp.docgen` and commit the result"


def test_cli_reference_is_generated():
    committed = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert committed == docgen.render_cli(), "run `python -m jetocp.docgen` and commit the result"


MODULES = ["jetocp", "jetocp.params", "jetocp.models", "jetocp.steady", "jetocp.scenario",
           "jetocp.output", "jetocp.errors", "jetocp.sizing", "jetocp.ocp",
           "jetocp.simulate", "jetocp.metrics", "jetocp.control"]


@pytest.mark.parametrize("modname", MODULES)
def test_public_api_documented(modname):
    mod = importlib.import_module(modname)
    assert mod.__doc__, modname
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert obj.__doc__ and obj.__doc__.strip(), f"{modname}.{name} has no docstring"
        if inspect.isfunction(obj):
            sig = inspect.signature(obj)
            for p in sig.parameters.values():
                assert p.annotation is not inspect.Parameter.empty, f"{modname}.{name}({p.name}) untyped"


def test_readme_opens_with_the_two_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```bash\n(.*?)```", text, re.S).group(1).strip().splitlines()
    assert len(block) == 2
    assert block[0].startswith("python -m pip install -e . && jetocp ")
    assert block[1] == 'python -m pip install -e ".[test]" && python -m pytest'
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python -m pip install -e" in ci and "README.md" in ci
