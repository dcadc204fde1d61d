"""The error types of the toolkit, importable without the numerics (the command line maps them to
exit codes before it loads any stage).

``CaseError`` (bad input: one line ``"<field path>: got <value>; expected <what>"``, exit code 2)
and ``ConvergenceError`` (a solver that did not converge; its message gives the reason, exit code 1).
"""
from __future__ import annotations

from typing import Any


class Text(str):
    """A value shown verbatim (unquoted) in a :class:`CaseError`, e.g. a derived ``"190 deg"``."""


class CaseError(ValueError):
    """Bad value in a case file: one line ``"<field path>: got <value>; expected <what>"``.

    Parameters
    ----------
    field : str
        Dotted path of the offending key, e.g. ``"string[2].inner_diameter"``; may be empty
        and completed later with :meth:`at`.
    value : Any
        The offending input (``repr`` for a plain ``str``; :class:`Text` verbatim).
    expected : str
        What would have been accepted.
    more : int
        Number of further errors not shown.
    """

    def __init__(self, field: str, value: Any, expected: str, more: int = 0):
        self.field, self.value, self.expected, self.more = field, value, expected, more
        super().__init__(self._line())

    def _line(self) -> str:
        got = repr(str(self.value)) if type(self.value) is str else _fmt(self.value)
        text = f"{self.field or '<case>'}: got {got}; expected {self.expected}"
        if self.more:
            text += f" (and {self.more} more error{'s' if self.more > 1 else ''})"
        return text.replace("\n", " ")

    def at(self, prefix: str, more: int = 0) -> "CaseError":
        """Copy of the error with ``prefix`` put in front of its field path."""
        if prefix and self.field and not self.field.startswith("["):
            field = f"{prefix}.{self.field}"
        else:
            field = f"{prefix}{self.field}"
        return CaseError(field, self.value, self.expected, more)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)) and len(value) > 6:
        return "[" + ", ".join(_fmt(v) for v in value[:6]) + ", ...]"
    return str(value)


class ConvergenceError(RuntimeError):
    """A solver did not converge; the message gives the iteration count and residual, or the
    physical reason the state does not exist.

    ``axial_force`` (n_el,) [N]: element axial forces of the last iterate when raised by the static
    solve (None otherwise), for the buckling diagnosis (``drillstring.model.buckling``)."""

    axial_force = None


class SurveyCheckWarning(UserWarning):
    """Columns of a survey file (TVD, N/S, E/W, DLS) that disagree with its stations; the
    command line prints it as one line ``drillstring: warning: <text>``."""
