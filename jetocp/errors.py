"""Error types. Every user mistake raises :class:`InputError` (CLI exit 2);
every solver/integrator failure raises :class:`SolverError` (CLI exit 3)."""

from __future__ import annotations

from . import interrupts

__all__ = ["JetocpError", "InputError", "ParameterError", "SolverError"]


class JetocpError(Exception):
    """Base class of jetocp's own errors."""

    exit_code = 1


class InputError(JetocpError, ValueError):
    """Bad input from the user: a one-line message naming what, the value and what is allowed."""

    exit_code = 2


class ParameterError(InputError):
    """A parameter value outside its definition (type, range, finiteness, cross-field rule)."""


class SolverError(JetocpError, RuntimeError):
    """A solver or integrator that failed or hit a limit. ``result`` keeps what it got, for diagnosis."""

    exit_code = 3

    def __init__(self, message: str, result: object | None = None):
        # a failure that a signal caused (CasADi swallowed the KeyboardInterrupt) is that signal
        interrupts.check()
        super().__init__(message)
        self.result = result
