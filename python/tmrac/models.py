"""Continuous-time models: the reference model and the simulated plant."""

from __future__ import annotations

import numpy as np

from . import _arrays, _core


class ReferenceModel:
    r"""Reference model :math:`\dot x_r = A_r x_r + b_r u_r` with :math:`A_r` Hurwitz (2).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix :math:`A_r`; must be Hurwitz.
    b : array_like, shape (n,)
        Input vector :math:`b_r`.
    """

    def __init__(self, A, b):
        A = _arrays.matrix("A_r", A)
        b = _arrays.vector("b_r", b)
        _core.check_reference_model(A, b)
        self.A = A
        self.b = b
        self.A.flags.writeable = False
        self.b.flags.writeable = False

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def __repr__(self):
        return f"ReferenceModel(A={self.A.tolist()}, b={self.b.tolist()})"


class LinearPlant:
    r"""Simulated plant :math:`\dot x = A x + b (u + d)`, advanced by exact ZOH.

    Parameters
    ----------
    A : array_like, shape (n, n)
    b : array_like, shape (n,)
    x0 : array_like, shape (n,), optional
        Initial state; zero by default.
    """

    def __init__(self, A, b, x0=None):
        A = _arrays.matrix("A", A)
        n = A.shape[0]
        if A.shape != (n, n) or n == 0:
            raise _core.InvalidParameterError(f"A: expected a square matrix, got {A.shape}")
        b = _arrays.vector("b", b, n)
        x0 = np.zeros(n) if x0 is None else _arrays.vector("x0", x0, n)
        for name, arr in (("A", A), ("b", b), ("x0", x0)):
            if not np.all(np.isfinite(arr)):
                raise _core.InvalidParameterError(f"{name}: has non-finite entries")
        self.A, self.b, self.x0 = A, b, x0

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def __repr__(self):
        return f"LinearPlant(A={self.A.tolist()}, b={self.b.tolist()}, x0={self.x0.tolist()})"
