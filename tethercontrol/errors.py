"""The library's errors, one hierarchy shared by the Python API and the command line.

- :class:`TetherControlError`: the base of every error the library raises on purpose.
- :class:`InputError` (a ``ValueError``): bad input; ``field`` names the argument, the system-file
  key or the environment variable (``bodies[1].mass``, ``duration``, ``TETHERCONTROL_CACHE``) and
  ``str(err)`` is ``"<field>: <reason>"``. The library never names a command-line flag; the CLI maps
  this class to exit status 2 (and its arguments to its flags).
- :class:`UnknownNameError` (an InputError and a ``KeyError``): a name the model does not have.
- :class:`SolverError` (a ``RuntimeError``): a numerical method failed (Newton, an integrator,
  IPOPT, a continuation); subclasses keep what was computed up to there. The CLI exits with 1.
"""

from __future__ import annotations


class TetherControlError(Exception):
    """Base of the library's errors."""


class InputError(TetherControlError, ValueError):
    """Bad input; ``field`` names the argument, key or variable, ``reason`` says what was expected."""

    def __init__(self, field_name: str, message: str):
        self.field = field_name
        self.reason = message
        super().__init__(f"{field_name}: {message}")


class UnknownNameError(InputError, KeyError):
    """A name (input, coordinate, signal) the model does not have; also a ``KeyError``, as a lookup by
    name that fails."""

    def __str__(self) -> str:  # KeyError's would quote the message
        return f"{self.field}: {self.reason}"


class SolverError(TetherControlError, RuntimeError):
    """A numerical method failed; subclasses carry what was computed up to the failure."""
