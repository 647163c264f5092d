"""Argument coercion shared by the Python API: numpy in, errors that name the argument."""

from __future__ import annotations

import numbers

import numpy as np

from ._core import InvalidParameterError
from ._errors import InvalidParameterTypeError


def _is_real(x):
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _leaves(value):
    """The entries of nested lists and tuples."""
    for x in value:
        if isinstance(x, (list, tuple)):
            yield from _leaves(x)
        else:
            yield x


def _float_array(name, value):
    """value as a float array; only real numbers (int or float, not bool, str, complex or
    None) are taken: nothing is parsed or silently dropped."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"{name}: expected numbers, got {value!r}") from exc
    kind = raw.dtype.kind
    if kind == "O":
        bad = [x for x in raw.flat if not _is_real(x)][:1]
        ok = not bad
        bad = bad[0] if bad else None
    else:
        ok = kind in "iuf"
        bad = value if raw.ndim == 0 else (raw.flat[0] if raw.size else value)
        if ok and isinstance(value, (list, tuple)):  # numpy reads [True, 1.0] as [1.0, 1.0]
            flags = [x for x in _leaves(value) if isinstance(x, (bool, np.bool_))][:1]
            ok, bad = not flags, (flags[0] if flags else bad)
    if not ok:
        what = "a number" if raw.ndim == 0 else "real numbers"
        raise InvalidParameterTypeError(name, f"expected {what}, got {bad!r}")
    try:
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidParameterError(f"{name}: expected numbers, got {value!r}") from exc
    return arr


def matrix(name, value, n=None):
    """A 2-D float array; checks it is n x n when n is given."""
    arr = _float_array(name, value)
    if arr.ndim != 2:
        raise InvalidParameterError(f"{name}: expected a 2-D matrix, got shape {arr.shape}")
    if n is not None and arr.shape != (n, n):
        raise InvalidParameterError(f"{name}: expected shape ({n}, {n}), got {arr.shape}")
    return arr


def vector(name, value, n=None):
    """A 1-D float array; an (n, 1) column is accepted as a vector."""
    arr = _float_array(name, value)
    if arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr[:, 0]
    if arr.ndim != 1:
        raise InvalidParameterError(f"{name}: expected a vector, got shape {arr.shape}")
    if n is not None and arr.shape != (n,):
        entries = "entry" if n == 1 else "entries"
        raise InvalidParameterError(f"{name}: expected {n} {entries}, got {arr.shape[0]}")
    return arr


def gain(name, value, n):
    """A scalar means that multiple of the n x n identity; else an n x n matrix."""
    arr = _float_array(name, value)
    if arr.ndim == 0:
        return float(arr) * np.eye(n)
    return matrix(name, arr, n)


def scalar(name, value):
    arr = _float_array(name, value)
    if arr.ndim != 0:
        raise InvalidParameterError(f"{name}: expected a scalar, got shape {arr.shape}")
    return float(arr)


class Grid:
    """The time grid t_k = k dt of n steps, made only when asked for (``.t``)."""

    __slots__ = ("n", "dt", "_t")

    def __init__(self, n, dt):
        self.n, self.dt, self._t = n, dt, None

    @property
    def t(self):
        if self._t is None:
            self._t = np.arange(self.n) * self.dt
        return self._t


def signal(name, value, t, first=0):
    """A per-step signal on the grid t (an array, or a :class:`Grid`): a number, an array of
    len(t), or a callable of t. ``first``: the step of t[0], for messages."""
    n = t.n if isinstance(t, Grid) else t.shape[0]
    if callable(value):
        grid = t.t if isinstance(t, Grid) else t
        raw = [value(tk) for tk in grid]
        try:
            out = np.array(_float_array(name, raw))  # real numbers only: no '3', True or None
        except InvalidParameterError as exc:
            raise type(exc)(
                name, f"the callable must map t to a real number: {exc.reason}"
            ) from None
        if out.shape != grid.shape:
            raise InvalidParameterError(f"{name}: the callable must return one float per t")
    else:
        arr = _float_array(name, value)
        if arr.ndim == 0:
            v = float(arr)
            if not np.isfinite(v):
                raise InvalidParameterError(f"{name}: non-finite value at step 0")
            return np.full(n, v)
        elif arr.ndim == 1:
            if arr.shape[0] != n:
                raise InvalidParameterError(
                    f"{name}: expected {n} samples (one per step), got {arr.shape[0]}"
                )
            out = np.array(arr, dtype=float)  # a copy: the caller may change theirs later
        else:
            raise InvalidParameterError(f"{name}: expected a number, a 1-D array or a callable")
    if not np.all(np.isfinite(out)):
        bad = int(np.flatnonzero(~np.isfinite(out))[0])
        raise InvalidParameterError(f"{name}: non-finite value at step {first + bad}")
    return out


def constant(value):
    """value as a float if it is a plain real number (not an array of samples, a callable, a
    string or a bool: those go through :func:`signal`, which takes or names them)."""
    if callable(value) or isinstance(value, (str, bytes, bool, np.bool_)) or np.ndim(value) != 0:
        return None
    if np.asarray(value).dtype.kind not in "iuf":
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None
