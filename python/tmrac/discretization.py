"""The exact ZOH discretisation and the Lyapunov equation (the compiled construction code),
their arguments converted and named as the controllers' are."""

from . import _arrays, _core


def zoh(A, b, dt):
    """``(Phi, Gamma)`` of the exact zero-order-hold discretisation of ``x' = A x + b u`` over
    ``dt``: ``Phi = e^{A dt}``, ``Gamma = ∫_0^dt e^{A s} ds b``.

    Raises
    ------
    InvalidParameterError
        Naming ``A``, ``b`` or ``dt``: not real numbers, the wrong shape, non-finite,
        ``dt <= 0``.
    """
    A = _arrays.matrix("A", A)
    return _core.zoh(A, _arrays.vector("b", b, A.shape[0]), _arrays.scalar("dt", dt))


def solve_lyapunov(A, Q):
    """``P`` solving ``A^T P + P A + Q = 0`` (``A`` Hurwitz, ``Q`` symmetric positive definite).

    Raises
    ------
    InvalidParameterError
        Naming ``A`` or ``Q``: not real numbers, the wrong shape, non-finite, ``A`` not
        Hurwitz, ``Q`` not symmetric positive definite.
    """
    return _core.solve_lyapunov(_arrays.matrix("A", A), _arrays.matrix("Q", Q))
