"""Continuous-time models: the reference model and the simulated plant."""

from __future__ import annotations

import numpy as np

from . import _arrays, _core


def _tf(num, den):
    num = np.atleast_1d(_arrays.vector("num", num))
    den = np.atleast_1d(_arrays.vector("den", den))
    return num, den


def coerce_reference(obj, name="reference", need_output=True):
    """A ReferenceModel, or one made from a python-control StateSpace/TransferFunction."""
    if isinstance(obj, ReferenceModel):
        return obj
    from . import interop

    if interop.is_control_model(obj):
        return ReferenceModel(*interop.siso_state_space(obj, name, need_output))
    raise _core.InvalidParameterError(
        f"{name}: expected a tmrac.ReferenceModel or a control.StateSpace/TransferFunction, "
        f"got {type(obj).__name__}")


def coerce_plant(obj, name="plant", need_output=True):
    """A LinearPlant, or one made from a python-control StateSpace/TransferFunction (x0 = 0)."""
    if isinstance(obj, LinearPlant):
        return obj
    from . import interop

    if interop.is_control_model(obj):
        A, b, c = interop.siso_state_space(obj, name, need_output)
        return LinearPlant(A, b, c=c)
    raise _core.InvalidParameterError(
        f"{name}: expected a tmrac.LinearPlant or a control.StateSpace/TransferFunction, "
        f"got {type(obj).__name__}")


class ReferenceModel:
    r"""Reference model :math:`\dot x_r = A_r x_r + b_r u_r`, :math:`y_r = c_r^T x_r`, :math:`A_r` Hurwitz.

    Parameters
    ----------
    A : array_like, shape (m, m)
        State matrix :math:`A_r`; must be Hurwitz.
    b : array_like, shape (m,)
        Input vector :math:`b_r`.
    c : array_like, shape (m,), optional
        Output vector :math:`c_r`, needed for output feedback (21); state feedback uses
        the whole state.
    """

    def __init__(self, A, b, c=None):
        A = _arrays.matrix("A_r", A)
        b = _arrays.vector("b_r", b)
        c = np.zeros(0) if c is None else _arrays.vector("c_r", c)
        _core.check_reference_model(A, b, c)
        self.A, self.b = A, b
        self.c = c if c.size else None
        for arr in (self.A, self.b, self.c):
            if arr is not None:
                arr.flags.writeable = False

    @classmethod
    def from_transfer_function(cls, num, den):
        """:math:`W_r(s) = num(s)/den(s)` (coefficients, highest power first), strictly proper.

        Realised in controllable canonical form; ``W_r = 1/(s+1)`` is
        ``from_transfer_function([1], [1, 1])``.
        """
        A, b, c = _core.realize(*_tf(num, den))
        return cls(A, b, c)

    @classmethod
    def from_control(cls, sys):
        """From a continuous-time SISO ``control.StateSpace`` or ``control.TransferFunction``."""
        from . import interop

        return cls(*interop.siso_state_space(sys, "sys"))

    def transfer_function(self):
        """``(num, den)`` of :math:`c_r^T (sI - A_r)^{-1} b_r`, den monic."""
        if self.c is None:
            raise _core.InvalidParameterError("c_r: this reference model has no output")
        return _core.transfer_function(self.A, self.b, self.c)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def __repr__(self):
        c = "" if self.c is None else f", c={self.c.tolist()}"
        return f"ReferenceModel(A={self.A.tolist()}, b={self.b.tolist()}{c})"


class LinearPlant:
    r"""Simulated plant :math:`\dot x = A x + b (u + d)`, :math:`y = c^T x`, advanced by exact ZOH.

    Parameters
    ----------
    A : array_like, shape (n, n)
    b : array_like, shape (n,)
    x0 : array_like, shape (n,), optional
        Initial state; zero by default.
    c : array_like, shape (n,), optional
        Output vector, needed for output feedback.
    """

    def __init__(self, A, b, x0=None, c=None):
        A = _arrays.matrix("A", A)
        n = A.shape[0]
        if A.shape != (n, n) or n == 0:
            raise _core.InvalidParameterError(f"A: expected a square matrix, got {A.shape}")
        b = _arrays.vector("b", b, n)
        x0 = np.zeros(n) if x0 is None else _arrays.vector("x0", x0, n)
        c = None if c is None else _arrays.vector("c", c, n)
        for name, arr in (("A", A), ("b", b), ("x0", x0), ("c", c)):
            if arr is not None and not np.all(np.isfinite(arr)):
                raise _core.InvalidParameterError(f"{name}: has non-finite entries")
        self.A, self.b, self.x0, self.c = A, b, x0, c
        #: The modelled part when this plant carries unmodelled dynamics, else None.
        self.modelled = None

    @classmethod
    def from_transfer_function(cls, num, den, x0=None, unmodelled=None):
        """Plant :math:`y = num(s)/den(s)\,(u + d)`, strictly proper, realised in controllable
        canonical form (state ``x0``, default zero).

        ``unmodelled=(num_d, den_d)`` adds multiplicative unmodelled dynamics (31):
        :math:`y = W_o(s)(1 + \Delta_m(s))(u + d)` with :math:`\Delta_m = num_d/den_d` proper
        and stable. The simulated plant is then the product (order ``deg den + deg den_d``);
        the output-feedback checks and the controller's order refer to the modelled part
        ``num/den``, kept as ``plant.modelled``. ``x0`` then sets the whole product's state.
        """
        num, den = _tf(num, den)
        if unmodelled is None:
            A, b, c = _core.realize(num, den)
            return cls(A, b, x0=x0, c=c)
        try:
            num_d, den_d = unmodelled
        except (TypeError, ValueError) as exc:
            raise _core.InvalidParameterError("unmodelled: expected (num, den)") from exc
        num_d, den_d = _tf(num_d, den_d)
        if len(np.trim_zeros(num_d, "f")) > len(np.trim_zeros(den_d, "f")) or den_d[0] == 0:
            raise _core.InvalidParameterError("unmodelled: Delta_m must be proper")
        if np.any(np.roots(den_d).real >= 0):
            raise _core.InvalidParameterError("unmodelled: Delta_m must be stable")
        # W_o (1 + num_d/den_d) = num (den_d + num_d) / (den den_d)
        total_num = np.polymul(num, np.polyadd(den_d, num_d))
        total_den = np.polymul(den, den_d)
        A, b, c = _core.realize(total_num, total_den)
        plant = cls(A, b, x0=x0, c=c)
        plant.modelled = cls.from_transfer_function(num, den)
        return plant

    @classmethod
    def from_control(cls, sys, x0=None):
        """From a continuous-time SISO ``control.StateSpace`` (its A, B, C; D must be 0) or
        ``control.TransferFunction`` (realised as :meth:`from_transfer_function` does)."""
        from . import interop

        A, b, c = interop.siso_state_space(sys, "sys")
        return cls(A, b, x0=x0, c=c)

    def transfer_function(self):
        """``(num, den)`` of :math:`c^T (sI - A)^{-1} b`, den monic."""
        if self.c is None:
            raise _core.InvalidParameterError("c: this plant has no output")
        return _core.transfer_function(self.A, self.b, self.c)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def __repr__(self):
        c = "" if self.c is None else f", c={self.c.tolist()}"
        return f"LinearPlant(A={self.A.tolist()}, b={self.b.tolist()}, x0={self.x0.tolist()}{c})"
