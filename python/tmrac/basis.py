r"""Basis functions :math:`\phi(x)` of matched nonlinear uncertainty (SPEC §11).

The controller's regressor becomes :math:`\omega = [x; \phi(x); r]`; the ideal gains then hold
:math:`-W^*` for the plant's :math:`B\Lambda (u + W^{*T}\phi(x))`. The basis is evaluated
inside the compiled step.
"""

from __future__ import annotations

import numpy as np

from . import _arrays, _core
from ._errors import InvalidParameterError

#: The largest exponent of a monomial (C++ ``tmrac::max_basis_exponent``).
MAX_EXPONENT = 64


def _exponents(name, value):
    arr = np.asarray(value)
    if arr.ndim != 1 or arr.size == 0:
        raise InvalidParameterError(name, f"expected one exponent per state, got {value!r}")
    if arr.dtype.kind == "b" or arr.dtype.kind not in "iuf":
        raise _arrays.InvalidParameterTypeError(name, f"expected integers, got {value!r}")
    if not np.all(np.isfinite(arr.astype(float))) or np.any(arr != np.round(arr)):
        raise InvalidParameterError(name, f"exponents must be integers, got {value!r}")
    if np.any(arr < 0):
        raise InvalidParameterError(name, f"exponents must be >= 0, got {value!r}")
    if np.any(arr > MAX_EXPONENT):
        raise InvalidParameterError(
            name, f"exponents above {MAX_EXPONENT} are not supported, got {value!r}"
        )
    return arr.astype(np.int32)


class Basis:
    r"""A basis :math:`\phi(x)`, its entries in this order: the constant 1, the monomials
    :math:`\prod_i x_i^{a_i} |x_i|^{b_i}`, the Gaussian RBFs
    :math:`\exp(-\|x - c_j\|^2 / (2\sigma_j^2))`.

    Parameters
    ----------
    constant : bool
        Include the constant 1 (first).
    monomials : sequence of (powers, abs_powers)
        One term per entry: ``powers`` :math:`a` and ``abs_powers`` :math:`b`, ``n``
        non-negative integers each (e.g. ``([1, 0], [0, 0])`` is :math:`x_1`,
        ``([0, 1], [1, 0])`` is :math:`|x_1| x_2`).
    rbf : (centers, sigmas), optional
        ``centers`` (p, n) and widths ``sigmas`` (p,), > 0.

    Raises
    ------
    InvalidParameterError
        Naming ``basis.monomials`` or ``basis.rbf``: negative or non-integer exponents, terms
        of different widths, centres of the wrong width, ``sigma <= 0``, no terms at all.
    """

    def __init__(self, constant=False, monomials=(), rbf=None):
        if not isinstance(constant, (bool, np.bool_)):
            raise _arrays.InvalidParameterTypeError(
                "basis.constant", f"must be True or False, got {constant!r}"
            )
        terms = []
        for k, term in enumerate(monomials):
            try:
                a, b = term
            except (TypeError, ValueError) as exc:
                raise InvalidParameterError(
                    "basis.monomials", f"term {k}: expected (powers, abs_powers)"
                ) from exc
            a = _exponents(f"basis.monomials[{k}] powers", a)
            b = _exponents(f"basis.monomials[{k}] abs_powers", b)
            terms.append((a, b))
        widths = {t.size for pair in terms for t in pair}
        if len(widths) > 1:
            raise InvalidParameterError(
                "basis.monomials", f"every term needs the same number of exponents, got {widths}"
            )
        spec = _core.BasisSpec()
        spec.constant = bool(constant)
        if terms:
            spec.powers = np.array([a for a, _ in terms], dtype=np.int32)
            spec.abs_powers = np.array([b for _, b in terms], dtype=np.int32)
        if rbf is not None:
            try:
                centers, sigmas = rbf
            except (TypeError, ValueError) as exc:
                raise InvalidParameterError("basis.rbf", "expected (centers, sigmas)") from exc
            centers = _arrays.matrix("basis.rbf centers", centers)
            sigmas = _arrays.vector("basis.rbf sigmas", sigmas)
            spec.centers, spec.sigmas = centers, sigmas
        n = widths.pop() if widths else (spec.centers.shape[1] if rbf is not None else None)
        self._spec, self._n = spec, n
        if self.size == 0:
            raise InvalidParameterError("basis", "has no terms (give constant, monomials or rbf)")
        if n is not None or spec.constant:
            _core.evaluate_basis(spec, np.zeros((1, n if n is not None else 1)))  # the C++ checks

    @property
    def size(self) -> int:
        """``p``, the number of entries."""
        return int(self._spec.constant) + self._spec.powers.shape[0] + self._spec.centers.shape[0]

    @property
    def states(self):
        """``n`` the terms are written for (``None`` for the constant alone)."""
        return self._n

    def evaluate(self, x):
        """:math:`\\phi(x)` for a state (n,) or each row of (N, n), as the compiled step does."""
        arr = _arrays._float_array("x", x)
        rows = np.atleast_2d(arr)
        out = _core.evaluate_basis(self._spec, np.ascontiguousarray(rows))
        return out[0] if arr.ndim == 1 else out

    def _for(self, n, name="basis"):
        """The C++ spec, checked for states of n entries."""
        if self._n is not None and self._n != n:
            raise InvalidParameterError(name, f"written for {self._n} states, the model has {n}")
        _core.evaluate_basis(self._spec, np.zeros((1, n)))
        return self._spec

    def __reduce__(self):
        # Rebuilt from its terms (the C++ spec does not pickle): controllers and plants that
        # hold a basis pickle and deep-copy with it.
        s = self._spec
        monomials = tuple(zip(s.powers.tolist(), s.abs_powers.tolist()))
        rbf = (s.centers.copy(), s.sigmas.copy()) if s.centers.shape[0] else None
        return (Basis, (bool(s.constant), monomials, rbf))

    def __repr__(self):
        s = self._spec
        return (
            f"Basis(constant={s.constant}, monomials={s.powers.shape[0]}, "
            f"rbf={s.centers.shape[0]}, size={self.size})"
        )
