"""Continuous-time models: the reference model and the simulated plant."""

from __future__ import annotations

import numpy as np

from . import _arrays, _core
from ._from_control import is_control_model, siso_state_space


def _tf(num, den):
    num = np.atleast_1d(_arrays.vector("num", num))
    den = np.atleast_1d(_arrays.vector("den", den))
    return num, den


def coerce_reference(obj, name="reference", need_output=True):
    """A ReferenceModel, or one made from a python-control StateSpace/TransferFunction."""
    if isinstance(obj, ReferenceModel):
        return obj
    if is_control_model(obj):
        return ReferenceModel(*siso_state_space(obj, name, need_output))
    raise _core.InvalidParameterError(
        f"{name}: expected a tmrac.ReferenceModel or a control.StateSpace/TransferFunction, "
        f"got {type(obj).__name__}"
    )


def is_one_plant(obj):
    """Whether obj is one plant (tmrac, or a python-control model), not a sequence of them."""
    return (
        isinstance(obj, LinearPlant)
        or type(obj).__name__ == "NonlinearPlant"
        or hasattr(obj, "ninputs")
    )


def coerce_plant(obj, name="plant", need_output=True):
    """A LinearPlant, or one made from a python-control StateSpace/TransferFunction (x0 = 0)."""
    if isinstance(obj, LinearPlant):
        return obj
    if is_control_model(obj):
        A, b, c = siso_state_space(obj, name, need_output)
        return LinearPlant(A, b, c=c)
    raise _core.InvalidParameterError(
        f"{name}: expected a tmrac.LinearPlant or a control.StateSpace/TransferFunction, "
        f"got {type(obj).__name__}"
    )


def _input_matrix(name, b, B, n, b_name):
    """(B as an (n, m) matrix, b: its one column for m = 1 else None) from ``b=`` or ``B=``."""
    if (b is None) == (B is None):
        raise _core.InvalidParameterError(
            f"{b_name}: give either {b_name} (one input) or {name} (n x m), not "
            + ("both" if b is not None else "neither")
        )
    if b is not None:
        b = _arrays.vector(b_name, b, n)
        return b[:, None], b
    B = _arrays._float_array(name, B)
    if B.ndim == 1:
        B = B[:, None]
    if B.ndim != 2 or B.shape[0] != n or not 1 <= B.shape[1] <= n:
        raise _core.InvalidParameterError(
            f"{name}: expected shape ({n}, m) with 1 <= m <= {n}, got {B.shape}"
        )
    if not np.all(np.isfinite(B)):
        raise _core.InvalidParameterError(f"{name}: has non-finite entries")
    return B, (np.ascontiguousarray(B[:, 0]) if B.shape[1] == 1 else None)


class ReferenceModel:
    r"""Reference model :math:`\dot x_r = A_r x_r + B_r u_r`, :math:`y_r = c_r^T x_r`,
    :math:`A_r` Hurwitz.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix :math:`A_r`; must be Hurwitz.
    b : array_like, shape (n,)
        Input vector :math:`b_r` of a single-input model.
    c : array_like, shape (n,), optional
        Output vector :math:`c_r`, needed for output feedback (21); state feedback uses
        the whole state.
    B : array_like, shape (n, m), keyword only
        Input matrix :math:`B_r` of a model with ``m`` inputs (SPEC §9), instead of ``b``;
        each column non-zero.

    Attributes
    ----------
    B : (n, m) array; ``b`` its column for ``m = 1`` (else ``None``); ``inputs`` is ``m``.
    """

    def __init__(self, A, b=None, c=None, *, B=None):
        A = _arrays.matrix("A_r", A)
        n = A.shape[0] if A.ndim == 2 else 0
        B, b = _input_matrix("B_r", b, B, n, "b_r")
        c = np.zeros(0) if c is None else _arrays.vector("c_r", c)
        if B.shape[1] > 1 and c.size:
            raise _core.InvalidParameterError(
                "c_r: a reference model with several inputs is for state feedback (no output)"
            )
        for j in range(B.shape[1]):  # Hurwitz, finite, non-zero column; bounds the order
            _core.check_reference_model(A, np.ascontiguousarray(B[:, j]), c)
        self.A, self.B, self.b = A, B, b
        self.c = c if c.size else None
        for arr in (self.A, self.B, self.b, self.c):
            if arr is not None:
                arr.flags.writeable = False

    @property
    def inputs(self) -> int:
        """``m``, the number of inputs."""
        return self.B.shape[1]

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
        return cls(*siso_state_space(sys, "sys"))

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
        if self.b is None:
            return f"ReferenceModel(A={self.A.tolist()}, B={self.B.tolist()})"
        return f"ReferenceModel(A={self.A.tolist()}, b={self.b.tolist()}{c})"


def _with_input_dynamics(A, b, x0, c, unmodelled):
    """(A, b, x0, c) of the plant driven through 1 + Delta_m: modelled states first."""
    try:
        num_d, den_d = unmodelled
    except (TypeError, ValueError) as exc:
        raise _core.InvalidParameterError("unmodelled: expected (num, den)") from exc
    num_d, den_d = _tf(num_d, den_d)
    den_d = np.trim_zeros(den_d, "f")
    num_d = np.trim_zeros(num_d, "f")
    if den_d.size == 0 or num_d.size > den_d.size or not np.all(np.isfinite(np.r_[num_d, den_d])):
        raise _core.InvalidParameterError("unmodelled: Delta_m = num/den must be proper and finite")
    if den_d.size > 1 and np.any(np.roots(den_d).real >= 0):
        raise _core.InvalidParameterError("unmodelled: Delta_m must be stable")
    # 1 + Delta_m = D + N(s)/den_d, N strictly proper.
    total = np.polyadd(den_d, num_d) / den_d[0]
    den_d = den_d / den_d[0]
    D = total[0] if total.size == den_d.size else 0.0
    N = np.polysub(total, D * den_d)
    n, m = A.shape[0], den_d.size - 1
    if m == 0:
        return A, b * D, x0, c
    # Companion realisation of N/den_d: A and b depend on den_d only.
    Ad, bd, cd = _core.realize(np.ones(1), den_d)
    cd = _core.realize(N, den_d)[2] if np.any(N) else np.zeros(m)
    A_full = np.block([[A, np.outer(b, cd)], [np.zeros((m, n)), Ad]])
    b_full = np.r_[b * D, bd]
    x0_full = np.r_[x0, np.zeros(m)]
    c_full = None if c is None else np.r_[c, np.zeros(m)]
    return A_full, b_full, x0_full, c_full


class LinearPlant:
    r"""Simulated plant :math:`\dot x = A x + b (u + d)`, :math:`y = c^T x`, advanced by exact ZOH.

    Parameters
    ----------
    A : array_like, shape (n, n)
    b : array_like, shape (n,)
        Input vector of a single-input plant.
    x0 : array_like, shape (n,), optional
        Initial state; zero by default.
    c : array_like, shape (n,), optional
        Output vector, needed for output feedback.
    unmodelled : (num_d, den_d), optional
        Multiplicative unmodelled dynamics at the input (31): the plant is driven by
        :math:`(1 + \Delta_m(s))(u + d)`, :math:`\Delta_m = num_d/den_d` proper and stable.
        Its states are appended after the modelled ones (starting at zero); the controller
        still measures the modelled state ``x`` (state feedback) or ``y`` (output feedback),
        and the checks and the controller's order refer to the modelled part,
        ``plant.modelled``.
    B : array_like, shape (n, m), keyword only
        The input matrix of a plant with ``m`` inputs (SPEC §9: the true :math:`B\Lambda`),
        instead of ``b``: :math:`\dot x = A x + B (u + d)`, ``u, d`` of ``m`` entries.
    """

    def __init__(self, A, b=None, x0=None, c=None, unmodelled=None, *, B=None):
        A = _arrays.matrix("A", A)
        n = A.shape[0] if A.ndim == 2 else 0
        if A.shape != (n, n) or n == 0:
            raise _core.InvalidParameterError(f"A: expected a square matrix, got {A.shape}")
        B, b = _input_matrix("B", b, B, n, "b")
        if b is None and (c is not None or unmodelled is not None):
            raise _core.InvalidParameterError(
                "B: a plant with several inputs takes no output c and no unmodelled dynamics"
            )
        self.B = B
        if b is None:
            x0 = np.zeros(n) if x0 is None else _arrays.vector("x0", x0, n)
            for name, arr in (("A", A), ("x0", x0)):
                if not np.all(np.isfinite(arr)):
                    raise _core.InvalidParameterError(f"{name}: has non-finite entries")
            self.modelled, self.A, self.b, self.x0, self.c = None, A, None, x0, None
            return
        x0 = np.zeros(n) if x0 is None else _arrays.vector("x0", x0, n)
        c = None if c is None else _arrays.vector("c", c, n)
        for name, arr in (("A", A), ("b", b), ("x0", x0), ("c", c)):
            if arr is not None and not np.all(np.isfinite(arr)):
                raise _core.InvalidParameterError(f"{name}: has non-finite entries")
        #: The modelled part when this plant carries unmodelled dynamics, else None.
        self.modelled = None
        if unmodelled is not None:
            self.modelled = LinearPlant(A, b, x0=x0, c=c)
            A, b, x0, c = _with_input_dynamics(A, b, x0, c, unmodelled)
        self.A, self.b, self.x0, self.c = A, b, x0, c
        self.B = self.b[:, None]

    @classmethod
    def from_transfer_function(cls, num, den, x0=None, unmodelled=None):
        r"""Plant :math:`y = num(s)/den(s)\,(u + d)`, strictly proper, realised in controllable
        canonical form (state ``x0``, default zero).

        ``unmodelled=(num_d, den_d)`` adds multiplicative unmodelled dynamics (31):
        :math:`y = W_o(s)(1 + \Delta_m(s))(u + d)` with :math:`\Delta_m = num_d/den_d` proper
        and stable. The simulated plant is then the product (order ``deg den + deg den_d``);
        the output-feedback checks and the controller's order refer to the modelled part
        ``num/den``, kept as ``plant.modelled`` (see :class:`LinearPlant`).
        """
        A, b, c = _core.realize(*_tf(num, den))
        return cls(A, b, x0=x0, c=c, unmodelled=unmodelled)

    @classmethod
    def from_control(cls, sys, x0=None):
        """From a continuous-time SISO ``control.StateSpace`` (its A, B, C; D must be 0) or
        ``control.TransferFunction`` (realised as :meth:`from_transfer_function` does)."""
        A, b, c = siso_state_space(sys, "sys")
        return cls(A, b, x0=x0, c=c)

    def transfer_function(self):
        """``(num, den)`` of :math:`c^T (sI - A)^{-1} b`, den monic."""
        if self.c is None:
            raise _core.InvalidParameterError("c: this plant has no output")
        return _core.transfer_function(self.A, self.b, self.c)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def inputs(self) -> int:
        """``m``, the number of inputs."""
        return self.B.shape[1]

    def __repr__(self):
        c = "" if self.c is None else f", c={self.c.tolist()}"
        if self.b is None:
            return f"LinearPlant(A={self.A.tolist()}, B={self.B.tolist()}, x0={self.x0.tolist()})"
        return f"LinearPlant(A={self.A.tolist()}, b={self.b.tolist()}, x0={self.x0.tolist()}{c})"


def _control_rhs(sys):
    """f(t, x, u) of a python-control NonlinearIOSystem (its update function and params)."""
    params = getattr(sys, "params", {}) or {}
    return lambda t, x, u: np.asarray(sys.updfcn(t, x, u, params), dtype=float)


class NonlinearPlant:
    r"""A simulated plant with matched nonlinear uncertainty (SPEC §11),
    :math:`\dot x = A x + B (u + W^T\phi(x) + d)`, advanced over each controller step by
    classical RK4 with ``substeps`` equal substeps (``u + d`` held) — in C++, so
    :func:`simulate` stays a compiled loop. Or any plant :math:`\dot x = f(t, x, u)` written
    in Python (``f=``, also a python-control ``NonlinearIOSystem``), advanced the same way
    with the loop in Python (measured on the wing rock with 10 substeps: 0.27–0.34 ms per
    step, against about 2 µs for the compiled loop).

    Parameters
    ----------
    A : array_like (n, n)
    B : array_like (n, m) or (n,)
        The true :math:`B\Lambda`.
    basis : Basis
        :math:`\phi`, ``p`` entries.
    W : array_like (p, m) or (p,)
        The true :math:`W^*`.
    x0 : array_like (n,), optional
        Initial state; zero by default (required with ``f``).
    substeps : int
        RK4 substeps per controller step, >= 1; default 10.
    f : callable ``(t, x, u) -> dx/dt`` or control.NonlinearIOSystem, keyword only
        Instead of ``A, B, basis, W``; ``u`` is a float for one input, else an (m,) array
        (``u + d``).
    """

    def __init__(self, A=None, B=None, basis=None, W=None, x0=None, substeps=10, *, f=None):
        from ._params import integer
        from .basis import Basis

        self.substeps = integer("substeps", substeps, "must be an integer >= 1", floats=False)
        if not 1 <= self.substeps <= 100_000:  # tmrac::max_substeps
            raise _core.InvalidParameterError(
                "substeps", f"must be in 1..100000, got {self.substeps}"
            )
        if f is not None:
            if any(v is not None for v in (A, B, basis, W)):
                raise _core.InvalidParameterError("f", "give either f or A, B, basis and W")
            if type(f).__name__ == "NonlinearIOSystem":
                n = f.nstates
                f = _control_rhs(f)
            elif not callable(f):
                raise _arrays.InvalidParameterTypeError("f", "expected a callable (t, x, u)")
            else:
                n = None
            if x0 is None and n is None:
                raise _core.InvalidParameterError("x0", "a plant given by f needs x0 (its order)")
            self.x0 = np.zeros(n) if x0 is None else _arrays.vector("x0", x0, n)
            self.f, self.A, self.B, self.basis, self.W = f, None, None, None, None
            return
        if A is None or B is None or basis is None or W is None:
            raise _core.InvalidParameterError("A", "give A, B, basis and W (or f)")
        A = _arrays.matrix("A", A)
        n = A.shape[0]
        B, _ = _input_matrix("B", None, B, n, "b")
        if not isinstance(basis, Basis):
            raise _arrays.InvalidParameterTypeError(
                "basis", f"expected a tmrac.Basis, got {type(basis).__name__}"
            )
        basis._for(n)
        W = _arrays._float_array("W", W)
        W = W[:, None] if W.ndim == 1 else W
        if W.shape != (basis.size, B.shape[1]):
            raise _core.InvalidParameterError(
                "W", f"expected shape ({basis.size}, {B.shape[1]}), got {W.shape}"
            )
        x0 = np.zeros(n) if x0 is None else _arrays.vector("x0", x0, n)
        for name, arr in (("A", A), ("W", W), ("x0", x0)):
            if not np.all(np.isfinite(arr)):
                raise _core.InvalidParameterError(name, "has non-finite entries")
        self.f, self.A, self.B, self.basis, self.W, self.x0 = None, A, B, basis, W, x0

    @property
    def order(self) -> int:
        return self.x0.shape[0]

    @property
    def inputs(self):
        """``m`` (``None`` for a plant given by ``f``: it takes what the controller gives)."""
        return None if self.B is None else self.B.shape[1]

    def __repr__(self):
        if self.f is not None:
            return f"NonlinearPlant(f={self.f!r}, x0={self.x0.tolist()}, substeps={self.substeps})"
        return (
            f"NonlinearPlant(A={self.A.tolist()}, B={self.B.tolist()}, basis={self.basis!r}, "
            f"W={self.W.tolist()}, x0={self.x0.tolist()}, substeps={self.substeps})"
        )
