"""Closed-loop simulation: the loop runs in C++; this module shapes inputs and outputs."""

from __future__ import annotations

import os
import threading
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import _arrays, _core, _params
from ._core import InvalidParameterError
from ._from_control import is_transfer_function
from .controllers import CONTROLLER_KINDS, OutputFeedbackTMRAC, StateFeedbackTMRAC
from .models import LinearPlant, coerce_plant, is_one_plant


class _Once:
    """A value computed on first call, then kept. ``lock`` (a run's, re-entrant: one pending
    value may read another) makes that one computation whatever the threads."""

    __slots__ = ("_fn", "_value", "_lock")

    def __init__(self, fn, lock):
        self._fn, self._value, self._lock = fn, None, lock

    def __call__(self):
        if self._fn is not None:
            with self._lock:
                if self._fn is not None:
                    self._value, self._fn = _read_only(self._fn()), None
        return self._value

    def __repr__(self):  # as vars(result) shows a field not read yet
        return "<computed on first read>" if self._fn is not None else repr(self._value)


def _read_only(value):
    if isinstance(value, np.ndarray):
        value.flags.writeable = False
    return value


class _Pending:
    """A result field that simulate may store as a :class:`_Once` (a signal it derives from
    the loop's record, or a constant it did not need): computed on first read and stored.

    A data descriptor, not ``functools.cached_property``: the field stays in the instance
    ``__dict__`` under its own name (``vars(result)`` lists every field, read or not), which
    would hide a non-data descriptor."""

    def __init__(self, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        try:
            value = obj.__dict__[self.name]
        except KeyError:
            raise AttributeError(self.name) from None
        if type(value) is _Once:
            value = obj.__dict__[self.name] = value()
        return value

    def __set__(self, obj, value):
        # Only the dataclass __init__ gets here: the frozen __setattr__ refuses the rest.
        obj.__dict__[self.name] = value


def _pending_fields(*names):
    """Class decorator (above ``@dataclass``): the named fields may be stored pending."""

    def install(cls):
        for name in names:
            setattr(cls, name, _Pending(name))
        cls._PENDING = frozenset(names)
        return cls

    return install


class _Result:
    """What the two result types share: a frozen record of one run, built by :func:`simulate`."""

    _PENDING = frozenset()  # the fields that may be stored pending (_pending_fields)

    @classmethod
    def _of_run(cls, common, signals, totals=None):
        """cls(**common, **signals) without the frozen dataclass's per-field __setattr__ (its
        fields and defaults are the same; simulate calls this once per run). A value may be
        a :class:`_Once` for a field declared pending (tests/test_results.py checks)."""
        res = cls.__new__(cls)
        res.__dict__.update(common, **signals, meta={})
        if totals is not None:  # a decimated run's metrics over every step (summary)
            res.__dict__["_totals"] = tuple(map(float, totals))
        for value in common.values():  # the record of a run: read-only (C++ marks its own)
            _read_only(value)
        return res

    def __getstate__(self):
        # Pending values hold closures over the run: pickle and copy the computed fields.
        return {name: getattr(self, name) for name in list(self.__dict__)}

    def __setstate__(self, state):
        self.__dict__.update(state)
        for value in state.values():  # a copy is as read-only as the record it copies
            _read_only(value)

    @property
    def n_steps(self) -> int:
        """Rows recorded."""
        return self.r.shape[0]

    def __repr__(self):
        kind = "tube" if self.tube else "classical"
        return (
            f"{type(self).__name__}({self.n_steps} rows, dt={self.dt}, {kind}, "
            f"record_every={self.record_every})"
        )

    def effort(self, t_end=None) -> float:
        """:math:`\\int_0^{t_{end}} u^2 dt` with u held on each step (the sum is exact).

        A run recorded with ``record_every > 1`` gives the whole run's (``t_end=None``),
        summed by the loop over every step; other ``t_end`` need every step recorded.
        """
        totals = getattr(self, "_totals", None)
        if self.record_every != 1 and totals is not None and t_end is None:
            return totals[2] * self.dt
        if self.record_every != 1:
            raise InvalidParameterError(
                "record_every: effort needs every step; this run kept every "
                f"{self.record_every}th only"
            )
        if self.u is None:
            raise InvalidParameterError(
                "signals: effort needs 'u', which this run did not record (add it to signals)"
            )
        k = self.n_steps if t_end is None else int(round(t_end / self.dt))
        return float(np.sum(self.u[:k] ** 2) * self.dt)

    def summary(self) -> dict:
        """Peak ``|u|``, ∫u² over the first second and the whole run, final ``|e|``.

        A run recorded with ``record_every > 1`` gives all four over every step (the loop
        sums them as it runs), whatever it recorded. A run recorded with ``signals`` gives
        what its signals allow (``u`` for the first three, ``e`` for the last; or ``x`` and
        ``xr`` in state feedback) and lists the others under ``"missing"``:
        ``{name: signal to record}``.
        """
        totals = getattr(self, "_totals", None)
        if self.record_every != 1 and totals is not None:
            peak, sum_1s, _, final = totals
            return {
                "peak_abs_u": peak,
                "effort_1s": sum_1s * self.dt,
                "effort_total": self.effort(),
                "final_abs_e": final,
            }
        out, missing = {}, {}
        if self.u is None:
            missing.update(peak_abs_u="u", effort_1s="u", effort_total="u")
        else:
            out["peak_abs_u"] = float(np.max(np.abs(self.u)))
            if self.record_every == 1:
                out["effort_1s"] = self.effort(min(1.0, self.t[-1] + self.dt))
                out["effort_total"] = self.effort()
        final = self._final_abs_e()
        if final is None:
            missing["final_abs_e"] = "e"
        else:
            out["final_abs_e"] = final
        if missing:
            out["missing"] = missing
        return out

    def _final_abs_e(self) -> float:
        raise NotImplementedError

    def plot(self, classical=None, **kwargs):
        """:func:`tmrac.plot.tube_comparison` of this run (and a classical one to compare)."""
        from . import plot

        return plot.tube_comparison(self, classical, **kwargs)


@_pending_fields("t", "d", "e", "omega", "xr_lower", "xr_upper", "uc_lower", "uc_upper")
@dataclass(frozen=True, repr=False)
class SimulationResult(_Result):
    """One closed-loop run. Row ``k`` holds the values at ``t[k] = k*dt``, before step k's update.

    Attributes
    ----------
    t : (N,) time [s]
    r : (N,) reference input; ``d`` : (N,) input disturbance
    x, xr, e : (N, n) plant state, reference state, tracking error ``x - xr``
    xr_lower, xr_upper : (N, n) tube edges: the reference model driven from the same
        start by ``r + uc_lower`` and ``r + uc_upper`` (SPEC §8); equal to ``xr`` for
        classical MRAC
    u, ua, uc : (N,) control, adaptive part, goal correction
    S : (N,) ``e^T P b_r``
    omega, theta : (N, n+1) regressor ``[x, r]`` and gains
    theta_c : (N,) correction gain
    uc_lower, uc_upper : (N,) the band used at each step (zeros for classical MRAC)
    record_every : int
        1, or k when only every k-th step was recorded (then N = ceil(steps / k)).
    """

    t: np.ndarray
    r: np.ndarray
    d: np.ndarray
    x: np.ndarray
    xr: np.ndarray
    e: np.ndarray
    xr_lower: np.ndarray
    xr_upper: np.ndarray
    u: np.ndarray
    ua: np.ndarray
    uc: np.ndarray
    S: np.ndarray
    omega: np.ndarray
    theta: np.ndarray
    theta_c: np.ndarray
    uc_lower: np.ndarray
    uc_upper: np.ndarray
    dt: float
    tube: bool
    record_every: int = 1
    meta: dict = field(default_factory=dict)

    def _final_abs_e(self):
        if self.e is not None:
            return float(np.linalg.norm(self.e[-1]))
        if self.x is not None and self.xr is not None:  # e = x - xr, as the loop forms it
            return float(np.linalg.norm(self.x[-1] - self.xr[-1]))
        return None


@_pending_fields("t", "d", "uc_lower", "uc_upper")
@dataclass(frozen=True, repr=False)
class OutputFeedbackResult(_Result):
    """One output-feedback run. Row ``k`` holds the values at ``t[k] = k*dt``, before step k's
    update.

    Attributes
    ----------
    t, r, d : (N,) time [s], reference input, input disturbance
    y, yr, e : (N,) plant output, reference output, tracking error ``y - yr``
    yr_lower, yr_upper : (N,) tube edges: the reference model driven from the same start by
        ``r + uc_lower`` and ``r + uc_upper`` (SPEC §8); equal to ``yr`` for classical MRAC
    u, ua, uc : (N,) control, adaptive part, goal correction
    omega, theta : (N, 2n) regressor ``[y, x1, x2, r]`` and gains
    theta_c : (N,) correction gain
    x : (N, n) plant state (of the simulated realisation)
    uc_lower, uc_upper : (N,) the band used at each step (zeros for classical MRAC)
    record_every : int
        1, or k when only every k-th step was recorded.
    """

    t: np.ndarray
    r: np.ndarray
    d: np.ndarray
    y: np.ndarray
    yr: np.ndarray
    e: np.ndarray
    yr_lower: np.ndarray
    yr_upper: np.ndarray
    u: np.ndarray
    ua: np.ndarray
    uc: np.ndarray
    omega: np.ndarray
    theta: np.ndarray
    theta_c: np.ndarray
    x: np.ndarray
    uc_lower: np.ndarray
    uc_upper: np.ndarray
    dt: float
    tube: bool
    record_every: int = 1
    meta: dict = field(default_factory=dict)

    def _final_abs_e(self):
        return None if self.e is None else float(abs(self.e[-1]))


_PROGRESS_INTERVAL_S = 0.2  # seconds between progress reports


def _run(call, progress, n_steps):
    """call(progress_counter); with a progress callback, in a worker thread while this one
    reports (the C++ loop releases the GIL)."""
    if progress is None:
        return call(None)
    if not callable(progress):
        raise InvalidParameterError("progress: expected a callable (done, total)")
    import concurrent.futures

    counter = _core.Progress()
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        job = pool.submit(call, counter)
        while True:
            try:
                out = job.result(timeout=_PROGRESS_INTERVAL_S)
                break
            except concurrent.futures.TimeoutError:
                progress(counter.steps, n_steps)
            except KeyboardInterrupt:  # Ctrl-C here: stop the loop in the worker, then raise
                counter.cancel()
                concurrent.futures.wait([job])
                raise
    progress(n_steps, n_steps)
    return out


def _reject_transfer_function(obj, name):
    if is_transfer_function(obj):
        raise InvalidParameterError(
            f"{name}: state feedback compares states, and a transfer function fixes no state "
            "coordinates; give a control.StateSpace or a tmrac model"
        )


def _steps(t_final, dt):
    t_final = _arrays.scalar("t_final", t_final)
    if not np.isfinite(t_final) or t_final <= 0:
        raise InvalidParameterError(f"t_final: must be finite and > 0, got {t_final}")
    n = t_final / dt
    if not np.isfinite(n):
        raise InvalidParameterError(f"t_final: {t_final} / dt = {dt} overflows the step count")
    n = int(round(n))
    if n < 1:
        raise InvalidParameterError(f"t_final: {t_final} is shorter than one step dt={dt}")
    return n


#: The signals each C++ loop can record, in result-field order. Once the binding exports its
#: table (issue #12 part 4) this one assignment reads it from ``_core`` instead.
_SF_SIGNALS, _OF_SIGNALS = (
    ("x", "xr", "e", "xr_lower", "xr_upper", "omega", "theta", "u", "ua", "uc", "S", "theta_c"),
    ("x", "omega", "theta", "y", "yr", "e", "yr_lower", "yr_upper", "u", "ua", "uc", "theta_c"),
)

#: State-feedback signals simulate derives from the loop's record on first read, bit for
#: bit what the loop would have recorded (the loop need not record them).
_SF_DERIVED = ("e", "omega", "xr_lower", "xr_upper")


#: Bytes a run may take for its records and per-step inputs; ``None``: the environment
#: variable ``TMRAC_MEMORY_LIMIT`` (bytes) if set, else half the physical memory.
MEMORY_LIMIT = None


def memory_limit() -> float:
    """The byte limit :func:`simulate` checks a run against before allocating it
    (``MEMORY_LIMIT``, else ``TMRAC_MEMORY_LIMIT``, else half the physical memory;
    ``inf`` where the physical memory is unknown)."""
    if MEMORY_LIMIT is not None:
        return float(MEMORY_LIMIT)
    env = os.environ.get("TMRAC_MEMORY_LIMIT")
    if env:
        try:
            return float(env)
        except ValueError:
            raise InvalidParameterError(
                f"TMRAC_MEMORY_LIMIT: expected a number of bytes, got {env!r}"
            ) from None
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return np.inf


def _widths(ctrl, plant_order, names):
    """Columns per row of each recorded signal, at most (the plant's x may be the larger)."""
    n = ctrl.order
    if isinstance(ctrl, OutputFeedbackTMRAC):
        wide = {"x": plant_order, "omega": 2 * n, "theta": 2 * n}
    else:
        wide = {
            "x": max(n, plant_order),
            "xr": n,
            "e": n,
            "xr_lower": n,
            "xr_upper": n,
            "omega": n + 1,
            "theta": n + 1,
        }
    return sum(wide.get(k, 1) for k in names)


def _require_memory(n_steps, rows, width, inputs, cases=1, batch=False):
    """Refuse, before anything is allocated, a run whose records (rows x width doubles, per
    case) and per-step inputs (n_steps x inputs doubles) exceed ``memory_limit()``;
    ``batch``: simulate_many's, which keeps every input and every step."""
    records, per_step = 8 * rows * width * cases, 8 * n_steps * inputs
    need, limit = records + per_step, memory_limit()
    if need <= limit:
        return

    def gib(b):
        return f"{b / 2**30:.3g} GiB"

    record_less = (
        "record less: record_every=k keeps every k-th step, signals=[...] only "
        f"the signals named (the records take {gib(records)})"
    )
    if batch:
        advice = (
            "simulate_many keeps every step of every case (the metrics' u and e included) and "
            "its inputs one number per step, constants too: shorten t_final, run fewer cases "
            "per call, or run a long case with simulate(record_every=...)"
        )
    elif per_step <= limit:
        advice = f"{record_less}; or shorten t_final"
    else:  # recording less would not be enough
        advice = (
            "the per-step inputs (r, d and the band given as arrays or callables, one number "
            f"per step each; a constant costs none) alone take {gib(per_step)}: give them as "
            "constants, shorten t_final or lengthen dt"
            + (f"; and {record_less}" if records > limit else "")
        )
    raise InvalidParameterError(
        f"t_final: {n_steps} steps need {need} bytes ({gib(need)}) for their records and "
        f"per-step inputs, more than the limit of {gib(limit)} (tmrac.simulation."
        f"MEMORY_LIMIT or TMRAC_MEMORY_LIMIT); {advice}"
    )


def run_memory(
    plant, ctrl, t_final, r=0.0, d=0.0, tube=None, record_every=1, signals=None, extra_inputs=0
):
    """Check that :func:`simulate` with these arguments fits in ``memory_limit()``
    (raises :class:`InvalidParameterError` naming ``t_final`` if not); ``extra_inputs``
    counts more per-step arrays the caller makes itself. Allocates nothing per step."""
    n_steps = _steps(t_final, ctrl.dt)
    rows = -(-n_steps // int(record_every))
    of = isinstance(ctrl, OutputFeedbackTMRAC)
    names = (_OF_SIGNALS if of else _SF_SIGNALS) if signals is None else list(signals)
    band = tuple(tube) if isinstance(tube, (tuple, list)) else ()
    sampled = any(callable(v) for v in (r, d, *band))
    windowed = sampled and n_steps > WINDOW
    # A constant is one number, whatever the horizon; a callable also needs the time grid,
    # unless the run takes its inputs window by window (then it costs a window).
    arrays = [v for v in (r, d, *band) if _arrays.constant(v) is None]
    inputs = sum(not (windowed and callable(v)) for v in arrays) + (sampled and not windowed)
    inputs += extra_inputs
    order = np.shape(getattr(plant, "A", np.zeros((ctrl.order, ctrl.order))))[0]
    _require_memory(n_steps, rows, _widths(ctrl, order, names) + 4, inputs)
    return n_steps


def _input(name, value, grid, windows=None):
    """A per-step input for the loop: one number (a constant: no per-step storage), one per
    step (``_sampled``), or with ``windows`` one window of them."""
    v = _arrays.constant(value)
    if v is None:
        if windows is None:
            return _sampled(name, value, grid)
        if callable(value):
            return windows.add(lambda first, count, t: _sampled(name, value, t, first))
        full = _sampled(name, value, grid)
        return windows.add(lambda first, count, t: full[first : first + count])
    if not np.isfinite(v):
        raise InvalidParameterError(f"{name}: non-finite value at step 0")
    return np.array([v])


def _recorded(a, rows, every):
    """The recorded rows of a loop input of 1 or N rows (of any width): a read-only broadcast
    of a constant, else every ``every``-th row."""
    return np.broadcast_to(a, (rows,) + a.shape[1:]) if a.shape[0] == 1 else a[::every]


#: Steps for which a long run's callable inputs are evaluated at a time: with a callable
#: among its inputs, a run of more steps takes each per-step input window by window (the C++
#: loop asks for the next one), so an input costs this many values, not one per step.
WINDOW = 1 << 16


class _Windows:
    """The per-step inputs of a long run, made window by window as the loop reaches them
    (called as ``refill(first, count)`` by the C++ loop); keeps the rows the result records."""

    def __init__(self, n_steps, every, dt):
        self.every, self.dt = every, dt
        self.rows = -(-n_steps // every)
        self._sources = []

    def add(self, make, width=()):
        """A window for one input: ``make(first, count, t)`` gives its values on steps
        first .. first + count - 1 (times t)."""
        buf = np.zeros((WINDOW, *width))
        self._sources.append((make, buf, np.empty((self.rows, *width))))
        return buf

    def recorded(self, a, rows, every):
        """The recorded rows of a loop input (a window, or as :func:`_recorded`)."""
        for _, buf, rec in self._sources:
            if buf is a:
                return rec
        return _recorded(a, rows, every)

    def __call__(self, first, count):
        t = (first + np.arange(count)) * self.dt  # bit for bit the run's grid
        k0 = -(-first // self.every) * self.every  # the window's first recorded step
        for make, buf, rec in self._sources:
            values = make(first, count, t)
            buf[:count] = values
            rec[k0 // self.every : -(-(first + count) // self.every)] = values[
                k0 - first :: self.every
            ]


def _windowed(n_steps, every, dt, *inputs):
    """A :class:`_Windows` if the run is longer than a window and has a callable input."""
    if n_steps > WINDOW and any(callable(v) for v in inputs):
        return _Windows(n_steps, every, dt)
    return None


def _sampled(name, value, grid, first=0):
    """``_arrays.signal`` of value on the grid; a callable that takes the whole grid (and
    agrees with its per-sample calls at a few points) is called once, not once per step."""
    if callable(value):
        t = grid.t if isinstance(grid, _arrays.Grid) else grid
        whole = _on_grid(value, t)
        if whole is not None:
            value = whole
    return _arrays.signal(name, value, grid, first)


#: Per-sample checks of a callable evaluated on the whole grid: these fractions of it.
_CHECK_AT = (0.0, 0.25, 0.5, 0.75, 1.0)


def _on_grid(fn, t):
    """fn(t) for the whole grid t if fn maps arrays elementwise, else None (per sample)."""
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = fn(t)
            if (
                not isinstance(out, np.ndarray)
                or out.shape != t.shape
                or out.dtype.kind not in "fiu"
            ):
                return None
            out = np.array(out, dtype=float)
            idx = sorted({int(round(f * (t.shape[0] - 1))) for f in _CHECK_AT})
            each = np.array([float(fn(t[k])) for k in idx])
    except Exception:  # noqa: BLE001 - any failure on an array means: call it per sample
        return None
    # Array and scalar paths of numpy's ufuncs may differ in the last bits.
    if not np.allclose(out[idx], each, rtol=1e-12, atol=1e-300, equal_nan=True):
        return None
    return out


def _signal_list(signals, known):
    if signals is None:
        return []
    if isinstance(signals, str):
        raise InvalidParameterError("signals: expected a sequence of names, got one string")
    signals = list(signals)
    unknown = [s for s in signals if s not in known]
    if unknown or not signals:
        raise InvalidParameterError(f"signals: unknown {unknown} or empty; known: {list(known)}")
    return signals


def simulate(
    plant,
    ctrl,
    r,
    t_final,
    d=0.0,
    tube=None,
    allow_nonminimum_phase=False,
    record_every=1,
    max_abs=np.inf,
    signals=None,
    progress=None,
    u_pref=None,
):
    """Run plant and controller in closed loop for ``N = round(t_final / dt)`` steps.

    Both start from their initial states (the controller is reset first); the
    controller's ``dt`` is the step, and the plant is advanced by its exact ZOH
    with input ``u_k + d_k``.

    Parameters
    ----------
    plant : LinearPlant, control.StateSpace or control.TransferFunction
        For output feedback it needs an output ``c`` (``LinearPlant.from_transfer_function``),
        relative degree one, a minimum-phase numerator, and ``sign(k_p/k_r)`` equal to the
        controller's ``sign``.
    ctrl : StateFeedbackTMRAC, MimoStateFeedbackTMRAC or OutputFeedbackTMRAC
        With ``m`` inputs (:class:`MimoStateFeedbackTMRAC`, SPEC §9) the plant is a
        ``LinearPlant(A=, B=)`` and ``r``, ``d`` and each band edge are a number, ``m``
        numbers, an ``(N, m)`` array or a callable ``t -> (m,)`` (evaluated as ``r`` below:
        on the whole grid when it maps it to an ``(N, m)`` array); a constant costs no
        per-step storage. The result is a :class:`MimoSimulationResult`.
    r : float, array_like of shape (N,), or callable ``t -> float``
        Reference input sampled at ``t_k = k * dt``. A callable is first called once on the
        whole grid (an array); if it returns an array of that shape that agrees with its
        per-sample calls at five points (to 1e-12 relative: numpy's array and scalar paths
        may differ in the last bits), that array is used, else it is called once per step.
        In a run of more than ``tmrac.simulation.WINDOW`` (65536) steps with a callable
        input, every per-step input is made one window of that many steps at a time, as
        the loop reaches it (the same values, bit for bit): a callable then costs a window
        of memory, whatever the horizon.
    t_final : float
        Horizon [s].
    d : float, array_like (N,), or callable
        Input disturbance; default 0.
    tube : None or (lower, upper) with each a float, array (N,) or callable
        Per-step band; default the controller's own. Only for tube controllers.
    allow_nonminimum_phase : bool
        Output feedback only: run a plant with zeros in the closed right half-plane
        (outside Theorem 2, for experiments).
    record_every : int
        Keep only every k-th step (steps 0, k, 2k, ...) for long runs; the loop still runs
        every step.
    max_abs : float
        Stop with :class:`SimulationError` once ``|u|`` or any plant state (or ``|y|``)
        exceeds it; default ``inf`` (only non-finite values stop the run).
    signals : sequence of str, optional
        Record only these signals (names as in the result); the others are ``None``.
        Default: all.
    progress : callable, optional
        ``progress(steps_done, steps_total)``, called about every 0.2 s from the calling
        thread while the C++ loop runs in another, and once at the end (e.g. to draw a
        progress bar). Default: none, and the loop runs in the calling thread.
    u_pref : float, array_like (N,) or (N, m), or callable, optional
        A per-step preferred ``u_c`` for the controller's :class:`Objective` (its ``W``
        term), inside the band at every step; default: the objective's own ``u_pref``.

    Returns
    -------
    SimulationResult, MimoSimulationResult or OutputFeedbackResult

    Raises
    ------
    InvalidParameterError
        For a bad argument (named in the message); also, before anything is allocated, for
        a run whose records (rows x recorded columns) and per-step inputs (``r``, ``d``, the
        band given as arrays: one number per step each; constants and windowed callables
        cost none) need more than ``tmrac.simulation.memory_limit()`` bytes (the message
        names ``t_final``).
    SimulationError
        If the loop stops producing finite values or leaves ``max_abs``; the message gives
        the step.
    """
    if (
        isinstance(record_every, bool)
        or not isinstance(record_every, (int, np.integer))
        or record_every < 1
    ):
        raise InvalidParameterError(f"record_every: must be an integer >= 1, got {record_every!r}")
    max_abs = _arrays.scalar("max_abs", max_abs)
    if not max_abs > 0:
        raise InvalidParameterError(f"max_abs: must be > 0 (inf for no limit), got {max_abs}")
    allow_nonminimum_phase = _params.flag("allow_nonminimum_phase", allow_nonminimum_phase)
    from .models import NonlinearPlant

    if type(plant).__name__ == "NonlinearIOSystem":
        plant = NonlinearPlant(f=plant)
    if isinstance(plant, NonlinearPlant) and (
        plant.f is not None or not isinstance(ctrl, _core.MimoStateFeedbackTMRAC)
    ):
        if allow_nonminimum_phase:
            raise InvalidParameterError("allow_nonminimum_phase: applies to output feedback only")
        if not isinstance(ctrl, (StateFeedbackTMRAC, _core.MimoStateFeedbackTMRAC)):
            raise InvalidParameterError(
                "plant", "a NonlinearPlant takes a state-feedback controller"
            )
        return _simulate_python_plant(
            plant, ctrl, r, t_final, d, tube, record_every, u_pref, max_abs, signals, progress
        )
    if isinstance(ctrl, _core.MimoStateFeedbackTMRAC):
        if allow_nonminimum_phase:
            raise InvalidParameterError("allow_nonminimum_phase: applies to output feedback only")
        return _simulate_mimo(
            plant, ctrl, r, t_final, d, tube, record_every, max_abs, signals, progress, u_pref
        )
    if isinstance(ctrl, StateFeedbackTMRAC):
        _reject_transfer_function(plant, "plant")
    plant = coerce_plant(plant, need_output=not isinstance(ctrl, StateFeedbackTMRAC))
    if not isinstance(ctrl, (StateFeedbackTMRAC, OutputFeedbackTMRAC)):
        raise InvalidParameterError(
            "ctrl: expected a tmrac.StateFeedbackTMRAC or tmrac.OutputFeedbackTMRAC, "
            f"got {type(ctrl).__name__}"
        )
    modelled = plant.modelled if plant.modelled is not None else plant
    if modelled.order != ctrl.order:
        raise InvalidParameterError(
            f"plant: has order {modelled.order} but the controller has order {ctrl.order}"
        )
    if signals is not None:
        _signal_list(signals, _OF_SIGNALS if isinstance(ctrl, OutputFeedbackTMRAC) else _SF_SIGNALS)
    n_steps = run_memory(plant, ctrl, t_final, r, d, tube, record_every, signals)
    every = int(record_every)
    rows = -(-n_steps // every)
    grid = _arrays.Grid(n_steps, ctrl.dt)  # the time grid is made only for a callable
    band_in = tuple(tube) if isinstance(tube, (tuple, list)) else ()
    windows = _windowed(n_steps, every, ctrl.dt, r, d, u_pref, *band_in)
    r_arr = _input("r", r, grid, windows)
    empty = np.zeros(0)
    pref_arr = empty if u_pref is None else _input("u_pref", u_pref, grid, windows)
    recorded_input = _recorded if windows is None else windows.recorded
    lock = threading.RLock()  # the run's pending values share one lock

    def once(fn):
        return _Once(fn, lock)

    # Constant signals the loop does not need are made for the result on first access.
    if _arrays.constant(d) == 0.0:
        d_arr, d_rec = empty, once(lambda: _filled(rows, 0.0))
    else:
        d_arr = _input("d", d, grid, windows)
        d_rec = recorded_input(d_arr, rows, every)
    if tube is not None:
        if not ctrl.tube_enabled:
            raise InvalidParameterError("tube: a band was given for a classical controller")
        try:
            lo, hi = tube
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError("tube: expected (lower, upper)") from exc
        lo, hi = _input("tube lower", lo, grid, windows), _input("tube upper", hi, grid, windows)
        if windows is None and np.any(lo > hi):  # windows: the loop checks each
            k = int(np.flatnonzero(np.broadcast_to(lo > hi, (max(lo.size, hi.size),)))[0])
            raise InvalidParameterError(f"tube: lower > upper at step {k}")
        band = (lo, hi)
        edge = (lambda: lo, lambda: hi)
        uc_rec = (recorded_input(lo, rows, every), recorded_input(hi, rows, every))
    else:
        band = (empty, empty)
        lo_v, hi_v = ctrl.tube if ctrl.tube_enabled else (0.0, 0.0)
        edge = (lambda: np.array([lo_v]), lambda: np.array([hi_v]))
        uc_rec = (once(lambda: _filled(rows, lo_v)), once(lambda: _filled(rows, hi_v)))
    common = dict(
        t=once(lambda: np.arange(0, n_steps, every) * ctrl.dt),
        r=recorded_input(r_arr, rows, every),
        d=d_rec,
        uc_lower=uc_rec[0],
        uc_upper=uc_rec[1],
        dt=ctrl.dt,
        tube=ctrl.tube_enabled,
        record_every=every,
    )
    if isinstance(ctrl, OutputFeedbackTMRAC):
        if plant.c is None:
            raise InvalidParameterError(
                "plant: output feedback needs a plant with an output c "
                "(see LinearPlant.from_transfer_function)"
            )
        names = _signal_list(signals, _OF_SIGNALS) or list(_OF_SIGNALS)
        modelled = (
            (plant.modelled.A, plant.modelled.b, plant.modelled.c)
            if plant.modelled is not None
            else (np.zeros((0, 0)), np.zeros(0), np.zeros(0))
        )
        out = _run(
            lambda p: _core.simulate_output_feedback(
                ctrl,
                plant.A,
                plant.b,
                plant.c,
                plant.x0,
                r_arr,
                *band,
                d_arr,
                bool(allow_nonminimum_phase),
                every,
                max_abs,
                names,
                *modelled,
                p,
                pref_arr,
                n_steps,
                windows,
                WINDOW,
            ),
            progress,
            n_steps,
        )
        return OutputFeedbackResult._of_run(
            common, {k: out.get(k) for k in _OF_SIGNALS}, out.get("_totals")
        )
    if allow_nonminimum_phase:
        raise InvalidParameterError("allow_nonminimum_phase: applies to output feedback only")
    # Windowed inputs are gone once the loop has run: it records the tube edges itself.
    wanted, recorded = _sf_recorded(signals, derive_edges=windows is None)
    out = _run(
        lambda p: _core.simulate_state_feedback(
            ctrl,
            plant.A,
            plant.b,
            plant.x0,
            r_arr,
            *band,
            d_arr,
            every,
            max_abs,
            recorded,
            p,
            pref_arr,
            n_steps,
            windows,
            WINDOW,
        ),
        progress,
        n_steps,
    )
    values = {k: out.get(k) if k in wanted else None for k in _SF_SIGNALS}
    if "e" in wanted:
        values["e"] = once(
            lambda: np.subtract(out["x"], out["xr"], out=_core._empty(out["x"].shape))
        )
    if "omega" in wanted:
        values["omega"] = once(lambda: _regressor(out["x"], common["r"]))
    if windows is None:
        edges = once(
            lambda: _core.reference_edges(ctrl, r_arr, edge[0](), edge[1](), every, n_steps)
        )
        for j, k in enumerate(("xr_lower", "xr_upper")):
            values[k] = once(lambda j=j: edges()[j]) if k in wanted else None
    return SimulationResult._of_run(
        common, {k: values.get(k) for k in _SF_SIGNALS}, out.get("_totals")
    )


def _sf_recorded(signals, derive_edges=True):
    """(signals wanted, signals the loop must record for them). The loop records what it
    alone knows; e, omega and (if derive_edges) the tube edges are derived from it on first
    access, bit for bit what the loop would have recorded."""
    wanted = _SF_SIGNALS if signals is None else _signal_list(signals, _SF_SIGNALS)
    needs = set(wanted)
    if "e" in needs:
        needs |= {"x", "xr"}
    if "omega" in needs:
        needs.add("x")
    derived = _SF_DERIVED if derive_edges else ("e", "omega")
    return wanted, [k for k in _SF_SIGNALS if k in needs and k not in derived]


def _filled(rows, value):
    out = _core._empty((rows,))
    out.fill(value)
    return out


def _regressor(x, r):
    """omega = [x, r], as the loop holds it."""
    out = _core._empty((x.shape[0], x.shape[1] + 1))
    out[:, :-1] = x
    out[:, -1] = r
    return out


@dataclass(frozen=True)
class BatchResult:
    """Many runs of :func:`simulate_many`, stacked along the first axis (one row per case).

    Attributes
    ----------
    t : (N,) time grid shared by all cases
    signals : dict of name -> (cases, N) or (cases, N, k) arrays, the signals asked for
    effort : (cases,) :math:`\\int u^2 dt` over the run
    peak_abs_u : (cases,) max ``|u|``
    final_abs_e : (cases,) ‖e‖ at the last step
    rms_e : (cases,) root mean square of ‖e‖ over the steps

    params : dict of name -> (cases,) or (cases, ...) array
        The swept parameters of each case (``tmrac.sweep`` fills it; empty otherwise).

    Each signal is also an attribute: ``res.u`` is ``res.signals["u"]``.
    """

    t: np.ndarray
    signals: dict
    effort: np.ndarray
    peak_abs_u: np.ndarray
    final_abs_e: np.ndarray
    rms_e: np.ndarray
    dt: float
    params: dict = field(default_factory=dict)

    @property
    def n_cases(self) -> int:
        return self.effort.shape[0]

    def to_xarray(self):
        """An ``xarray.Dataset`` (needs xarray: ``pip install "tmrac[dask]"``): the metrics
        on dimension ``case``, each kept signal on ``(case, time)`` (an extra axis ``k`` of
        signal ``x`` is dimension ``x_dimk``), the swept parameters as coordinates on
        ``case``, ``dt`` as an attribute."""
        from . import distributed

        return distributed.to_xarray(self)

    def to_dataframe(self):
        """A ``pandas.DataFrame``, one row per case (index ``case``): the swept parameters
        (an array-valued one as columns ``name_0``, ``name_1``, ...) and the metrics."""
        from . import distributed

        return distributed.to_dataframe(self)

    def save(self, path, format=None):
        """Write the result: netCDF (``.nc``; every array, through :meth:`to_xarray`) or
        Parquet (``.parquet``; the per-case table of :meth:`to_dataframe`, for a result
        that keeps no signals); ``format`` ("netcdf" or "parquet") overrides the suffix.
        Returns ``path``. Read back with ``xarray.open_dataset`` / ``pandas.read_parquet``."""
        from . import distributed

        return distributed.save(self, path, format)

    def __getattr__(self, name):
        signals = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name]
        raise AttributeError(
            f"{type(self).__name__} has no attribute or signal {name!r} "
            f"(signals recorded: {sorted(signals)})"
        )


def _per_case_list(value, cases):
    """Whether value is one input per case: a list of ``cases`` entries, not all numbers
    (those are one per-step array shared by the cases)."""
    return (
        isinstance(value, (list, tuple))
        and cases > 1
        and len(value) == cases
        and not all(np.isscalar(v) for v in value)
    )


def _per_case(name, value, t, cases):
    """A signal for every case: shared (number, (N,) array, callable: one row) or per case
    ((cases, N), or a list of one number, (N,) array or callable per case)."""
    if _per_case_list(value, cases):
        rows = [_sampled(f"{name}[{i}]", v, t) for i, v in enumerate(value)]
        return np.ascontiguousarray(np.stack(rows))
    if not callable(value):
        arr = np.asarray(value, dtype=float) if not isinstance(value, np.ndarray) else value
        if arr.ndim == 2:
            if arr.shape != (cases, t.shape[0]):
                raise InvalidParameterError(
                    f"{name}: per-case samples must have shape ({cases}, {t.shape[0]}), "
                    f"got {arr.shape}"
                )
            rows = [_arrays.signal(f"{name}[{i}]", arr[i], t) for i in range(cases)]
            return np.ascontiguousarray(np.stack(rows))
    return _sampled(name, value, t)[None, :]  # one row, shared by every case


def _sequence(name, value, one):
    """value as a list (a generator once), or InvalidParameterTypeError naming it."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise _arrays.InvalidParameterTypeError(
            name, f"expected {one} or a sequence of them, got {type(value).__name__}"
        )
    return list(value)


def simulate_many(
    plants,
    controllers,
    r,
    t_final,
    d=0.0,
    tube=None,
    n_threads=1,
    signals=("u", "e"),
    allow_nonminimum_phase=False,
    max_abs=np.inf,
    executor=None,
    chunk_size=None,
) -> BatchResult:
    """Run many closed loops at once, across threads in C++.

    Parameters
    ----------
    plants : LinearPlant or sequence of LinearPlant
        One plant for all cases, or one per case (e.g. a Monte-Carlo draw of uncertain plants).
    controllers : controller or sequence of controllers
        One per case, distinct objects of one type and order (e.g. a sweep over the tube or
        the gains); a single controller is cloned for every plant. Each is reset first and
        left in its final state, as by :func:`simulate`.
    r, d : float, array (N,), callable, or array (cases, N)
        Shared by all cases, or one row per case (also a list of one number, (N,) array or
        callable per case).
    t_final : float
        Horizon [s]; all controllers must share one ``dt``.
    tube : None or (lower, upper)
        Per-step band, each shared or per case as ``r``.
    n_threads : int
        Worker threads (0: all hardware threads). Results do not depend on it.
    signals : sequence of str or None
        Signals to keep, as named in :class:`SimulationResult` / :class:`OutputFeedbackResult`
        (``()`` keeps only the metrics, for large studies; ``None``: all, as in
        :func:`simulate`).
    allow_nonminimum_phase, max_abs
        As for :func:`simulate`.
    executor : dask.distributed.Client or concurrent.futures.Executor, optional
        Run the cases in chunks there (``tmrac.distributed.simulate_many``), each chunk
        by this function on a worker (``n_threads`` threads each), its controllers and plants
        pickled once; the result is this run's bit for bit, in case order. A single
        controller runs as copies there, and a list of them on a process or cluster executor
        (the caller's are left as they were).
    chunk_size : int, optional
        Cases per chunk with an executor (default: a quarter of the cases per worker, at
        most ``tmrac.distributed.MAX_CHUNK``).

    Returns
    -------
    BatchResult

    Raises
    ------
    InvalidParameterError, SimulationError
        As :func:`simulate`; the message names the case (in the whole run, with chunks).
    """
    import copy

    if executor is None and chunk_size is not None:
        raise InvalidParameterError(
            "chunk_size: applies to a run on an executor only (without one the cases run "
            "across n_threads in one call)"
        )
    if executor is not None:  # issue #17: chunks on a Dask cluster or an Executor
        from . import distributed

        return distributed.simulate_many(
            plants,
            controllers,
            r,
            t_final,
            d,
            tube,
            n_threads,
            signals,
            allow_nonminimum_phase,
            max_abs,
            executor=executor,
            chunk_size=chunk_size,
        )
    one_plant = is_one_plant(plants)
    if not one_plant:
        plants = _sequence("plants", plants, "a tmrac plant")
    if isinstance(controllers, CONTROLLER_KINDS):
        plants, one_plant = ([plants] if one_plant else plants), False
        controllers = [controllers] + [copy.deepcopy(controllers) for _ in range(len(plants) - 1)]
    controllers = _sequence("controllers", controllers, "a tmrac controller")
    if not controllers:
        raise InvalidParameterError("controllers: need at least one")
    bad = next((c for c in controllers if not isinstance(c, CONTROLLER_KINDS)), None)
    if bad is not None:
        raise _arrays.InvalidParameterTypeError(
            "controllers", f"expected tmrac controllers, got {type(bad).__name__}"
        )
    cases = len(controllers)
    if one_plant:
        plants = [plants] * cases
    allow_nonminimum_phase = _params.flag("allow_nonminimum_phase", allow_nonminimum_phase)
    if allow_nonminimum_phase and not isinstance(controllers[0], OutputFeedbackTMRAC):
        raise InvalidParameterError("allow_nonminimum_phase: applies to output feedback only")
    if signals is None:  # as simulate: every signal
        signals = (
            _MIMO_SIGNALS
            if isinstance(controllers[0], _core.MimoStateFeedbackTMRAC)
            else _core.OUTPUT_FEEDBACK_SIGNALS
            if isinstance(controllers[0], OutputFeedbackTMRAC)
            else _core.STATE_FEEDBACK_SIGNALS
        )
    if isinstance(controllers[0], _core.MimoStateFeedbackTMRAC):
        plants = list(plants)
        if len(plants) != cases:
            raise InvalidParameterError(f"plants: got {len(plants)} plants for {cases} controllers")
        if (
            isinstance(n_threads, bool)
            or not isinstance(n_threads, (int, np.integer))
            or n_threads < 0
        ):
            raise InvalidParameterError(f"n_threads: must be an integer >= 0, got {n_threads!r}")
        max_abs = _arrays.scalar("max_abs", max_abs)
        if not max_abs > 0:
            raise InvalidParameterError(f"max_abs: must be > 0 (inf for no limit), got {max_abs}")
        return _simulate_many_mimo(
            plants, controllers, r, t_final, d, tube, n_threads, signals, max_abs
        )
    if isinstance(controllers[0], StateFeedbackTMRAC):
        for i, p in enumerate(plants):
            _reject_transfer_function(p, f"plants[{i}]")
    need_output = not isinstance(controllers[0], StateFeedbackTMRAC)
    plants = [coerce_plant(p, f"plants[{i}]", need_output) for i, p in enumerate(plants)]
    if any(p.modelled is not None for p in plants):
        raise InvalidParameterError(
            "plants: simulate_many does not take plants with unmodelled "
            "dynamics yet; run them with simulate"
        )
    if len(plants) != cases:
        raise InvalidParameterError(f"plants: got {len(plants)} plants for {cases} controllers")
    kind = type(controllers[0])
    if not isinstance(controllers[0], (StateFeedbackTMRAC, OutputFeedbackTMRAC)) or any(
        type(c) is not kind for c in controllers
    ):
        raise InvalidParameterError("controllers: all must be tmrac controllers of one type")
    for i, (p, c) in enumerate(zip(plants, controllers)):
        if p.order != c.order:
            raise InvalidParameterError(
                f"plants: case {i} has order {p.order}, its controller {c.order}"
            )
        if c.dt != controllers[0].dt:
            raise InvalidParameterError("controllers: all must share one dt")
        if tube is not None and not c.tube_enabled:
            raise InvalidParameterError(f"tube: case {i} is a classical controller")
    output = kind is OutputFeedbackTMRAC
    if output and any(p.c is None for p in plants):
        raise InvalidParameterError("plants: output feedback needs plants with an output c")
    if isinstance(n_threads, bool) or not isinstance(n_threads, (int, np.integer)) or n_threads < 0:
        raise InvalidParameterError(f"n_threads: must be an integer >= 0, got {n_threads!r}")
    if isinstance(signals, str):
        raise InvalidParameterError("signals: expected a sequence of names, got one string")
    max_abs = _arrays.scalar("max_abs", max_abs)
    if not max_abs > 0:
        raise InvalidParameterError(f"max_abs: must be > 0 (inf for no limit), got {max_abs}")

    dt = controllers[0].dt
    n_steps = _steps(t_final, dt)
    # Per case: the signals kept and the metrics' u and e; shared: t, r, d and the band, one
    # number per step each.
    order = max(p.order for p in plants)
    _require_memory(
        n_steps,
        n_steps,
        _widths(controllers[0], order, list(signals)) + 1 + order,
        3 + 2 * (tube is not None),
        cases,
        batch=True,
    )
    t = np.arange(n_steps) * dt
    R = _per_case("r", r, t, cases)
    D = _per_case("d", d, t, cases)
    none = np.zeros((0, 0))
    if tube is not None:
        try:
            lo, hi = tube
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError("tube: expected (lower, upper)") from exc
        LO, HI = _per_case("tube lower", lo, t, cases), _per_case("tube upper", hi, t, cases)
        if np.any(LO > HI):
            i, k = np.argwhere(
                np.broadcast_to(LO, (cases, n_steps)) > np.broadcast_to(HI, (cases, n_steps))
            )[0]
            raise InvalidParameterError(f"tube: lower > upper in case {i} at step {k}")
    else:
        LO = HI = none
    call = _core.simulate_many_output_feedback if output else _core.simulate_many_state_feedback
    out = call(
        controllers,
        [p.A for p in plants],
        [p.b for p in plants],
        [p.c if p.c is not None else np.zeros(0) for p in plants],
        [p.x0 for p in plants],
        R,
        LO,
        HI,
        D,
        list(signals),
        int(n_threads),
        bool(allow_nonminimum_phase),
        max_abs,
    )
    metrics = {k: out.pop(k) for k in ("effort", "peak_abs_u", "final_abs_e", "rms_e")}
    return BatchResult(t=t, signals=out, dt=dt, **metrics)


# --- several inputs (SPEC §9) ---------------------------------------------------------------

_MIMO_SIGNALS = tuple(_core.MIMO_SIGNALS)


@dataclass(frozen=True, repr=False)
class MimoSimulationResult(_Result):
    r"""One closed-loop run with ``m`` inputs. Row ``k`` holds the values at ``t[k] = k*dt``,
    before step k's update.

    Attributes
    ----------
    t : (N,) time [s]
    r, d : (N, m) reference input and input disturbance (read-only broadcast views when
        constant)
    x, xr, e : (N, n) plant state, reference state, ``x - xr``
    xr_lower, xr_upper : (N, n) the reference model driven from the same start by
        ``r + uc_lower`` and ``r + uc_upper``
    u, ua, uc : (N, m) control, adaptive part, goal correction
    s : (N, m) ``B^T P e``
    omega : (N, n+p+m) regressor ``[x, phi, r]``
    theta : (N, n+p+m, m) gains; theta_c : (N, m, m)
    uc_lower, uc_upper : (N, m) the band used at each step (zeros for classical MRAC)
    inputs : int
        ``m``.
    phi : (N, p) the basis :math:`\phi(x)` of SPEC §11 (``None`` without a basis, or when
        not recorded); omega is then ``[x, phi, r]`` (N, n+p+m).

    For ``m = 1`` the per-input axes are dropped: ``u`` (N,), ``theta`` (N, n+1),
    ``theta_c`` (N,), as in :class:`SimulationResult`.
    """

    t: np.ndarray
    r: np.ndarray
    d: np.ndarray
    x: np.ndarray
    xr: np.ndarray
    e: np.ndarray
    xr_lower: np.ndarray
    xr_upper: np.ndarray
    u: np.ndarray
    ua: np.ndarray
    uc: np.ndarray
    s: np.ndarray
    omega: np.ndarray
    theta: np.ndarray
    theta_c: np.ndarray
    uc_lower: np.ndarray
    uc_upper: np.ndarray
    dt: float
    tube: bool
    inputs: int
    phi: np.ndarray = None
    record_every: int = 1
    meta: dict = field(default_factory=dict)

    def _final_abs_e(self):
        if self.e is not None:
            return float(np.linalg.norm(self.e[-1]))
        return None


def _input_rows(name, value, n_steps, m, dt, optional=False, first=0):
    """A signal as a C-contiguous (1 or n_steps, m) array: a number or (m,) vector is one
    row; an (N, m) array (or (N,) for m = 1) one row per step; a callable t -> (m,) is
    evaluated on the steps first .. first + n_steps - 1 (their whole grid at once if it
    takes it, else once per step)."""
    if optional and value is None:
        return np.zeros((0, m))
    if callable(value):
        t = (first + np.arange(n_steps)) * dt
        out = _rows_on_grid(value, t, m)
        if out is None:  # per sample
            try:
                out = np.array([np.broadcast_to(_sample(name, value(tk)), (m,)) for tk in t])
            except (InvalidParameterError, ValueError) as exc:
                raise InvalidParameterError(
                    name, f"the callable must map t to a number or {m} numbers"
                ) from exc
    else:
        arr = _arrays._float_array(name, value)
        if arr.ndim == 0:
            out = np.full((1, m), float(arr))
        elif arr.ndim == 1 and arr.shape == (m,) and not (m == 1 and n_steps == 1):
            out = arr[None, :].copy()
        elif arr.ndim == 1 and m == 1 and arr.shape[0] == n_steps:
            out = arr[:, None].copy()
        elif arr.ndim == 2 and arr.shape == (n_steps, m):
            out = np.array(arr, dtype=float)
        else:
            raise InvalidParameterError(
                name,
                f"expected a number, {m} numbers, an ({n_steps}, {m}) array or a callable, "
                f"got shape {arr.shape}",
            )
    out = np.ascontiguousarray(out, dtype=float)
    if not np.all(np.isfinite(out)):
        bad = int(np.argwhere(~np.isfinite(out))[0][0])
        raise InvalidParameterError(name, f"non-finite value at step {first + bad}")
    return out


def _sample(name, value):
    """One sample of a callable: real numbers only (no '3', True or None)."""
    return _arrays._float_array(name, value)


def _rows_on_grid(fn, t, m):
    """fn(t) as (len(t), m) rows if fn maps the whole grid t to an (N, m) array (or (N,)
    for m = 1) that agrees with its per-sample calls at a few points, else None."""
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = fn(t)
            if not isinstance(out, np.ndarray) or out.dtype.kind not in "fiu":
                return None
            if m == 1 and out.shape == t.shape:
                out = out[:, None]
            if out.shape != (t.shape[0], m):
                return None
            out = np.array(out, dtype=float)
            idx = sorted({int(round(f * (t.shape[0] - 1))) for f in _CHECK_AT})
            each = np.array([np.broadcast_to(_sample("r", fn(t[k])), (m,)) for k in idx])
    except Exception:  # noqa: BLE001 - any failure on an array means: call it per sample
        return None
    if not np.allclose(out[idx], each, rtol=1e-12, atol=1e-300, equal_nan=True):
        return None
    return out


def _input_window(name, value, n_steps, m, dt, windows, optional=False, always=False):
    """:func:`_input_rows`, or with ``windows`` a window of it for a callable (and for any
    value if ``always``)."""
    if windows is None or not (callable(value) or always):
        return _input_rows(name, value, n_steps, m, dt, optional)
    if callable(value):
        return windows.add(lambda f, c, t: _input_rows(name, value, c, m, dt, False, f), (m,))
    rows = _input_rows(name, value, n_steps, m, dt, optional)
    if rows.shape[0] == 1:
        return windows.add(lambda f, c, t: np.broadcast_to(rows, (c, m)), (m,))
    return windows.add(lambda f, c, t: rows[f : f + c], (m,))


def _band(tube, ctrl, n_steps, windows=None):
    if tube is None:
        return np.zeros((0, ctrl.inputs)), np.zeros((0, ctrl.inputs))
    if not ctrl.tube_enabled:
        raise InvalidParameterError("tube", "a band was given for a classical controller")
    try:
        lo, hi = tube
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError("tube", "expected (lower, upper)") from exc
    if windows is not None and (callable(lo) or callable(hi)):
        # both edges windowed: the loop takes them of one length (and checks lower <= upper)
        m, dt = ctrl.inputs, ctrl.dt
        return tuple(
            _input_window(name, v, n_steps, m, dt, windows, always=True)
            for name, v in (("tube lower", lo), ("tube upper", hi))
        )
    lo = _input_rows("tube lower", lo, n_steps, ctrl.inputs, ctrl.dt)
    hi = _input_rows("tube upper", hi, n_steps, ctrl.inputs, ctrl.dt)
    if lo.shape[0] != hi.shape[0]:  # one constant, one per step
        lo, hi = (
            np.ascontiguousarray(np.broadcast_to(a, (n_steps, ctrl.inputs))) for a in (lo, hi)
        )
    bad = np.argwhere(lo > hi)
    if bad.size:
        raise InvalidParameterError("tube", f"lower > upper at step {bad[0][0]}, input {bad[0][1]}")
    return lo, hi


def _check_plant(plant, ctrl, name="plant"):
    from .models import NonlinearPlant

    if not isinstance(plant, (LinearPlant, NonlinearPlant)):
        raise InvalidParameterError(
            name,
            "expected a tmrac.LinearPlant(A=, B=) or NonlinearPlant for several inputs, "
            f"got {type(plant).__name__}",
        )
    if getattr(plant, "f", None) is not None:
        raise InvalidParameterError(
            name, "a NonlinearPlant given by f runs in Python: use simulate, not simulate_many"
        )
    if plant.order != ctrl.order or plant.inputs != ctrl.inputs:
        raise InvalidParameterError(
            name,
            f"has {plant.order} states and {plant.inputs} inputs but the controller has "
            f"{ctrl.order} and {ctrl.inputs}",
        )


def _simulate_mimo(
    plant, ctrl, r, t_final, d, tube, record_every, max_abs, signals, progress, u_pref=None
):
    """simulate() for a MimoStateFeedbackTMRAC (arguments checked by the caller)."""
    _check_plant(plant, ctrl)
    n_steps = _steps(t_final, ctrl.dt)
    n, m, every = ctrl.order, ctrl.inputs, int(record_every)
    names = list(_MIMO_SIGNALS) if signals is None else _signal_list(signals, _MIMO_SIGNALS)
    rows = -(-n_steps // every)
    p = ctrl.basis_size
    widths = {"omega": n + p + m, "theta": (n + p + m) * m, "theta_c": m * m, "phi": p}
    width = sum(
        widths.get(k, n if k in ("x", "xr", "e", "xr_lower", "xr_upper") else m) for k in names
    )
    band_in = tuple(tube) if isinstance(tube, (tuple, list)) else ()
    windows = _windowed(n_steps, every, ctrl.dt, r, d, u_pref, *band_in)
    r_arr = _input_window("r", r, n_steps, m, ctrl.dt, windows)
    d_arr = _input_window("d", d, n_steps, m, ctrl.dt, windows)
    lo, hi = _band(tube, ctrl, n_steps, windows)
    pref = _input_window("u_pref", u_pref, n_steps, m, ctrl.dt, windows, optional=True)
    per_step = sum(a.shape[0] == n_steps > 1 for a in (r_arr, d_arr, lo, hi, pref)) * m
    _require_memory(n_steps, rows, width, per_step)
    recorded_input = _recorded if windows is None else windows.recorded
    if d_arr.shape[0] == 1 and not d_arr.any():
        d_arr = np.zeros((0, m))
    nonlinear = getattr(plant, "W", None) is not None
    out = _run(
        lambda prog: _core.simulate_mimo(
            ctrl,
            plant.A,
            plant.B,
            plant.x0,
            n_steps,
            r_arr,
            lo,
            hi,
            d_arr,
            every,
            max_abs,
            names,
            prog,
            pref,
            plant.W if nonlinear else np.zeros((0, 0)),
            plant.basis._for(plant.order, "plant.basis") if nonlinear else _core.BasisSpec(),
            plant.substeps if nonlinear else 10,
            windows,
            WINDOW,
        ),
        progress,
        n_steps,
    )
    if lo.shape[0]:
        band = (lo, hi)
    else:
        edges = ctrl.tube if ctrl.tube_enabled else (np.zeros(m), np.zeros(m))
        band = tuple(np.asarray(e, dtype=float)[None, :] for e in edges)
    common = dict(
        t=np.arange(0, n_steps, every) * ctrl.dt,
        r=recorded_input(r_arr, rows, every),
        d=recorded_input(d_arr if d_arr.shape[0] else np.zeros((1, m)), rows, every),
        uc_lower=recorded_input(band[0], rows, every),
        uc_upper=recorded_input(band[1], rows, every),
        dt=ctrl.dt,
        tube=ctrl.tube_enabled,
        inputs=m,
        record_every=every,
    )
    return MimoSimulationResult._of_run(
        _squeeze(common, m), _shaped(out, names, rows, n, m, p=p), out.get("_totals")
    )


def _shaped(out, names, rows, n, m, lead=(), p=0):
    """The record's flat rows as the result's shapes (per-input axes dropped for m = 1)."""
    shapes = {"theta": (n + p + m, m), "theta_c": (m, m)}
    values = {}
    for k in _MIMO_SIGNALS:
        a = out.get(k) if k in names else None
        if a is not None and k in shapes:
            a = a.reshape(*lead, rows, *shapes[k])
            if m == 1:
                a = a[..., 0] if k == "theta" else a[..., 0, 0]
        elif a is not None and k == "phi" and p == 0:
            a = None
        elif a is not None and m == 1 and k in ("u", "ua", "uc", "s"):
            a = a[..., 0]
        values[k] = a
    return values


def _squeeze(common, m):
    if m == 1:
        for k in ("r", "d", "uc_lower", "uc_upper"):
            common[k] = common[k][:, 0]
    return common


def _simulate_many_mimo(plants, controllers, r, t_final, d, tube, n_threads, signals, max_abs):
    """simulate_many() for MimoStateFeedbackTMRAC controllers (cases already matched)."""
    ctrl0 = controllers[0]
    n, m, dt = ctrl0.order, ctrl0.inputs, ctrl0.dt
    for i, (p, c) in enumerate(zip(plants, controllers)):
        if not isinstance(c, _core.MimoStateFeedbackTMRAC) or c.inputs != m or c.order != n:
            raise InvalidParameterError(
                "controllers", "all must be MimoStateFeedbackTMRAC of one order and inputs"
            )
        _check_plant(p, c, f"plants[{i}]")
        if c.dt != dt:
            raise InvalidParameterError("controllers", "all must share one dt")
    n_steps = _steps(t_final, dt)
    names = _signal_list_many(signals)
    cases = len(controllers)
    pb = ctrl0.basis_size
    widths = {"omega": n + pb + m, "theta": (n + pb + m) * m, "theta_c": m * m, "phi": pb}
    width = sum(
        widths.get(k, n if k in ("x", "xr", "e", "xr_lower", "xr_upper") else m) for k in names
    )
    _require_memory(n_steps, n_steps, width + n + m, 4 * m, cases, batch=True)
    nonlinear = [getattr(p, "W", None) is not None for p in plants]
    if any(nonlinear) and not all(nonlinear):
        raise InvalidParameterError("plants", "all linear or all NonlinearPlant")
    if any(nonlinear):
        spec = plants[0].basis._for(n, "plants[0].basis")
        if any(p.basis is not plants[0].basis or p.substeps != plants[0].substeps for p in plants):
            raise InvalidParameterError(
                "plants", "nonlinear plants must share one basis and substeps"
            )

    def per_case(name, value, optional=False):
        if _per_case_list(value, cases):
            return [
                _input_rows(f"{name}[{i}]", v, n_steps, m, dt, optional)
                for i, v in enumerate(value)
            ]
        return [_input_rows(name, value, n_steps, m, dt, optional)]

    R, D = per_case("r", r), per_case("d", d)
    if tube is None:
        LO = HI = [np.zeros((0, m))]
    else:
        if any(not c.tube_enabled for c in controllers):
            raise InvalidParameterError("tube", "a band was given for a classical controller")
        lo, hi = tube
        LO, HI = per_case("tube lower", lo), per_case("tube upper", hi)
    out = _core.simulate_many_mimo(
        list(controllers),
        [p.A for p in plants],
        [p.B for p in plants],
        [p.x0 for p in plants],
        n_steps,
        R,
        LO,
        HI,
        D,
        names,
        int(n_threads),
        max_abs,
        [p.W for p in plants] if any(nonlinear) else [],
        spec if any(nonlinear) else _core.BasisSpec(),
        plants[0].substeps if any(nonlinear) else 10,
    )
    metrics = {k: out.pop(k) for k in ("effort", "peak_abs_u", "final_abs_e", "rms_e")}
    values = _shaped(out, names, n_steps, n, m, lead=(cases,), p=ctrl0.basis_size)
    kept = {k: v for k, v in values.items() if v is not None}
    return BatchResult(t=np.arange(n_steps) * dt, signals=kept, dt=dt, **metrics)


def _signal_list_many(signals):
    if isinstance(signals, str):
        raise InvalidParameterError("signals", "expected a sequence of names, got one string")
    names = list(signals)
    unknown = [k for k in names if k not in _MIMO_SIGNALS]
    if unknown:
        raise InvalidParameterError("signals", f"unknown {unknown}; known: {list(_MIMO_SIGNALS)}")
    return names


def _simulate_python_plant(
    plant, ctrl, r, t_final, d, tube, record_every, u_pref, max_abs, signals, progress
):
    """simulate() with a plant advanced in Python (NonlinearPlant by f, or any NonlinearPlant
    with a single-input controller): classical RK4, ``plant.substeps`` substeps, u + d held;
    the controller steps through its bound ``step``. The result is the controller's kind
    (the tube edges are not recorded: None)."""
    mimo = isinstance(ctrl, _core.MimoStateFeedbackTMRAC)
    known = _MIMO_SIGNALS if mimo else _SF_SIGNALS
    wanted = set(known if signals is None else _signal_list(signals, known))
    if progress is not None and not callable(progress):
        raise InvalidParameterError("progress: expected a callable (done, total)")
    if u_pref is not None:
        raise InvalidParameterError("u_pref", "not taken with a plant simulated in Python")
    if plant.order != ctrl.order:
        raise InvalidParameterError(
            "plant", f"has order {plant.order} but the controller has order {ctrl.order}"
        )
    m = ctrl.inputs if mimo else 1
    n_steps = _steps(t_final, ctrl.dt)
    every, dt = int(record_every), ctrl.dt
    r_arr = _input_rows("r", r, n_steps, m, dt)
    d_arr = _input_rows("d", d, n_steps, m, dt)
    lo, hi = _band(tube, ctrl, n_steps) if mimo else (None, None)
    if not mimo and tube is not None:
        raise InvalidParameterError("tube", "a per-step band needs a compiled loop here")
    f = plant.f
    if f is None:  # x' = A x + B (u + W^T phi(x)), the same equations as the C++ plant
        A, B, W, basis = plant.A, plant.B, plant.W, plant.basis

        def f(t, x, u):
            return A @ x + B @ (np.atleast_1d(u) + W.T @ basis.evaluate(x))

    x = np.array(plant.x0, dtype=float)
    h = dt / plant.substeps
    ctrl.reset()
    rows = -(-n_steps // every)
    rec = {k: [] for k in ("x", "xr", "e", "u", "ua", "uc", "omega", "theta", "theta_c")}
    rec["s"] = []
    # A decimated run's metrics over every step, as the compiled loop sums them.
    steps_1s = min(n_steps, round(1.0 / dt))
    peak, sum_1s, total = 0.0, 0.0, 0.0
    for k in range(n_steps):
        rk = r_arr[0 if r_arr.shape[0] == 1 else k]
        if mimo and lo.shape[0]:
            ctrl.tube = (lo[0 if lo.shape[0] == 1 else k], hi[0 if hi.shape[0] == 1 else k])
        if progress is not None and k % 1024 == 0:
            progress(k, n_steps)
        if not np.max(np.abs(x)) <= max_abs:
            raise _core.SimulationError(f"step {k}: |x| exceeded max_abs = {max_abs!r}")
        u = ctrl.step(x, rk if mimo else float(rk[0]))
        if ctrl.status != _core.StepStatus.ok:
            raise _core.SimulationError(
                f"step {k}: the controller refused its sample ({ctrl.status.name})"
            )
        if not np.max(np.abs(u)) <= max_abs:
            raise _core.SimulationError(f"step {k}: |u| exceeded max_abs = {max_abs!r}")
        if every > 1:
            u_arr = np.asarray(u, dtype=float)
            peak, u2 = max(peak, float(np.max(np.abs(u_arr)))), float(np.sum(u_arr**2))
            total, sum_1s = total + u2, sum_1s + (u2 if k < steps_1s else 0.0)
        if k % every == 0:
            for key in ("xr", "e", "ua", "uc", "omega", "theta", "theta_c"):
                rec[key].append(np.array(getattr(ctrl, key), dtype=float))
            rec["x"].append(x.copy())
            rec["u"].append(np.array(u, dtype=float))
            rec["s"].append(np.array(ctrl.s if mimo else ctrl.S, dtype=float))
        w = (
            np.asarray(u, dtype=float) + d_arr[0 if d_arr.shape[0] == 1 else k]
            if m > 1
            else (float(u) + float(d_arr[0 if d_arr.shape[0] == 1 else k][0]))
        )
        t = k * dt
        for j in range(plant.substeps):
            tj = t + j * h
            try:
                k1 = np.asarray(f(tj, x, w), dtype=float)
                if k1.shape != x.shape or not np.all(np.isfinite(k1)):
                    raise InvalidParameterError(
                        "f", f"must return {x.shape[0]} finite values, got {k1!r} at t = {tj}"
                    )
                k2 = np.asarray(f(tj + h / 2, x + h / 2 * k1, w), dtype=float)
                k3 = np.asarray(f(tj + h / 2, x + h / 2 * k2, w), dtype=float)
                k4 = np.asarray(f(tj + h, x + h * k3, w), dtype=float)
            except InvalidParameterError:
                raise
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)):
            raise _core.SimulationError(f"step {k}: the closed loop diverged: non-finite x")
    if progress is not None:
        progress(n_steps, n_steps)
    out = {k: np.array(v) for k, v in rec.items()}
    if mimo:
        out["theta_c"] = out["theta_c"].reshape(rows, m, m)
        if m == 1:
            for k in ("u", "ua", "uc", "s"):
                out[k] = out[k].reshape(rows)
            out["theta"] = out["theta"][..., 0]
            out["theta_c"] = out["theta_c"][:, 0, 0]
        p = ctrl.basis_size
        out["phi"] = out["omega"][:, ctrl.order : ctrl.order + p] if p else None
    for v in out.values():
        if v is not None:
            v.flags.writeable = False
    band = ctrl.tube if ctrl.tube_enabled else ((np.zeros(m), np.zeros(m)) if m > 1 else (0.0, 0.0))
    squeeze = (lambda a: a[:, 0]) if m == 1 else (lambda a: a)
    common = dict(
        t=np.arange(0, n_steps, every) * dt,
        r=squeeze(_recorded(r_arr, rows, every)),
        d=squeeze(_recorded(d_arr, rows, every)),
        uc_lower=squeeze(
            _recorded(
                np.atleast_1d(np.asarray(band[0], float))[None, :], -(-n_steps // every), every
            )
        ),
        uc_upper=squeeze(
            _recorded(
                np.atleast_1d(np.asarray(band[1], float))[None, :], -(-n_steps // every), every
            )
        ),
        dt=dt,
        tube=ctrl.tube_enabled,
        inputs=m,
        record_every=every,
    )
    if not mimo:  # a single-input controller's result, as the compiled loop gives it
        out["S"] = out.pop("s")
        del common["inputs"]
    values = {k: out.get(k) if k in wanted else None for k in known}
    values["xr_lower"] = values["xr_upper"] = None
    totals = None
    if every > 1 and n_steps:
        totals = (peak, sum_1s, total, float(np.linalg.norm(np.atleast_1d(ctrl.e))))
    return (MimoSimulationResult if mimo else SimulationResult)._of_run(common, values, totals)
