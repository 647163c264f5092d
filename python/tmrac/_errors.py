"""The error for bad input, shared by the C++ core (``tmrac._core`` raises it) and Python.

It imports nothing from tmrac: ``_core`` imports it while the package is being imported.
"""

from __future__ import annotations


class InvalidParameterError(ValueError):
    """A parameter or argument that cannot be used; ``str()`` is ``"parameter: reason"``.

    Raised as ``InvalidParameterError(parameter, reason)``; a single message
    ``"parameter: reason"`` is also accepted and split there, once.

    Attributes
    ----------
    parameter : str or None
        The name of the parameter, as the constructor or function calls it
        (``"gamma_i"``, ``"A_r"``, ``"state.theta_c"``, ``"tube upper"``).
    reason : str
        What is wrong with it.
    """

    def __init__(self, parameter, reason=None):
        if reason is None:
            message = str(parameter)
            name, sep, rest = message.partition(": ")
            parameter, reason = (name, rest) if sep else (None, message)
        else:
            message = f"{parameter}: {reason}"
        super().__init__(message)
        self.parameter, self.reason = parameter, reason

    def __reduce__(self):
        return (
            type(self),
            (self.parameter, self.reason) if self.parameter is not None else (self.reason,),
        )


class InvalidParameterTypeError(InvalidParameterError, TypeError):
    """A parameter of the wrong type (a string, a bool, a complex number or ``None`` where a
    real number is expected): both an :class:`InvalidParameterError` (a ``ValueError``, as
    every bad input) and a ``TypeError``."""
