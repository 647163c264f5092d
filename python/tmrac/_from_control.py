"""python-control models in: ``StateSpace`` / ``TransferFunction`` to tmrac's arrays.

Imports nothing of the controllers, so that :mod:`tmrac.models` can use it at import time
(:mod:`tmrac.interop`, the outbound half, needs the controllers). python-control itself is
never imported here: a model is recognised by its type's module and name.
"""

from __future__ import annotations

import numpy as np

from ._core import InvalidParameterError, realize

__all__ = ["is_control_model", "is_transfer_function", "siso_state_space"]


def _is_control(obj, kind):
    mod = type(obj).__module__ or ""
    return mod.split(".")[0] == "control" and type(obj).__name__ == kind


def is_control_model(obj) -> bool:
    """Whether obj is a python-control ``StateSpace`` or ``TransferFunction``."""
    return _is_control(obj, "StateSpace") or _is_control(obj, "TransferFunction")


def is_transfer_function(obj) -> bool:
    """Whether obj is a python-control ``TransferFunction``."""
    return _is_control(obj, "TransferFunction")


def _continuous(sys, name):
    if sys.dt not in (0, None):
        raise InvalidParameterError(f"{name}: must be continuous-time (dt = 0), has dt = {sys.dt}")


def siso_state_space(sys, name, need_output=True):
    """(A, b, c) of a continuous-time, strictly proper SISO python-control model.

    With ``need_output=False`` (state feedback: only A and b matter) any output count is
    accepted and c is None unless there is exactly one output.
    """
    if not is_control_model(sys):
        raise InvalidParameterError(
            f"{name}: expected a control.StateSpace or "
            f"control.TransferFunction, got {type(sys).__name__}"
        )
    if not need_output and _is_control(sys, "StateSpace") and sys.ninputs == 1:
        _continuous(sys, name)
        A, B, C = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C))
        return A, B[:, 0], (C[0, :] if C.shape[0] == 1 and not np.any(sys.D) else None)
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise InvalidParameterError(
            f"{name}: must be SISO, has {sys.ninputs} inputs and {sys.noutputs} outputs"
        )
    _continuous(sys, name)
    if is_transfer_function(sys):
        num = np.atleast_1d(np.asarray(sys.num[0][0], dtype=float))
        den = np.atleast_1d(np.asarray(sys.den[0][0], dtype=float))
        return realize(num, den)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    if np.any(D != 0):
        raise InvalidParameterError(f"{name}: must be strictly proper (D = 0), has D = {D.ravel()}")
    return A, B[:, 0], C[0, :]
