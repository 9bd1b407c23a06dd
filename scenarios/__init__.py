"""The bundled scenarios, as the package data of ``jetocp.scenarios``.

pyproject.toml maps this package onto the repository's ``scenarios/`` folder, so a clone keeps
``scenarios/NAME.toml`` while an installed wheel carries the same files inside the package;
:func:`jetocp.scenario.bundled_dir` finds them through importlib.resources either way. This file
makes the folder a regular package (an editable install's import hook needs one).
"""
