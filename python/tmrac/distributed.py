"""Studies past one machine (issue #17): :func:`tmrac.simulate_many` in chunks on a Dask
cluster or any ``concurrent.futures.Executor``, lazy sweeps over grids and seeded random
draws (:func:`sweep`, :func:`iter_sweep`, :class:`Cases`), results as xarray / pandas.

Every chunk is one call of the compiled :func:`tmrac.simulate_many` on a worker; the cases
of a chunk do not depend on the other chunks, so the result is the local run's bit for bit
whatever the chunk size, the executor or the number of workers, and a chunk Dask recomputes
after losing a worker gives the same numbers again.

Dask and xarray are optional (``pip install "tmrac[dask]"``): this module imports them only
when a Dask client or an xarray/pandas conversion is used.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import copy
import dataclasses
import inspect
import math
import os
import pickle
import re
import sys
import threading
import uuid

import numpy as np

from . import _core
from ._core import InvalidParameterError, SimulationError
from .controllers import CONTROLLER_KINDS
from .models import is_one_plant

__all__ = ["Cases", "connect", "iter_sweep", "simulate_many", "sweep", "sweep_config"]

#: The per-case numbers every chunk returns.
METRICS = ("effort", "peak_abs_u", "final_abs_e", "rms_e")

#: Cases per chunk at most when chunk_size is not given (a chunk's cases are built, run and
#: sent back together: this bounds a worker's memory and the work a lost worker redoes).
MAX_CHUNK = 2000

#: Draws per block: case draws come in blocks of this many, each block from its own seed
#: ``SeedSequence(seed, spawn_key=(block,))``, so that a case's values depend on its index
#: and the seed only (not on the chunks).
DRAW_BLOCK = 1024

#: Copies of one controller, at most, that a sweep chunk runs side by side when many of its
#: cases share that controller (a copy costs a construction, about a millisecond; a reused
#: copy is reset by simulate_many, bit for bit a new one).
_POOL = 64


def _simulation():
    """The module ``tmrac.simulation`` (simulate_many, BatchResult, the sampling helpers).

    Looked up, not imported: simulation's executor hook calls this module, and the package
    keeps its modules free of import circles (tests/test_import_layers.py). ``import tmrac``
    imports simulation before this module, on the client and on every worker alike.
    """
    return sys.modules[__package__ + ".simulation"]


# --- executors --------------------------------------------------------------------------------


def _is_dask(executor):
    return type(executor).__module__.split(".")[0] == "distributed" and hasattr(
        executor, "nthreads"
    )


class _Pool:
    """What a run needs of an executor: submit, wait for the first done, cancel, its size."""

    def __init__(self, executor):
        if not callable(getattr(executor, "submit", None)):
            raise InvalidParameterError(
                "executor",
                "expected a dask.distributed.Client or a concurrent.futures.Executor, got "
                f"{type(executor).__name__}",
            )
        self.executor, self.dask = executor, _is_dask(executor)
        self.tag = uuid.uuid4().hex[:12]

    def workers(self):
        if self.dask:
            return max(1, sum(self.executor.nthreads().values()))
        return max(1, getattr(self.executor, "_max_workers", None) or os.cpu_count() or 1)

    def submit(self, fn, job, index):
        if self.dask:  # a key per chunk: Dask's progress groups them as "tmrac-chunk"
            return self.executor.submit(fn, job, key=f"tmrac-chunk-{self.tag}-{index}", pure=False)
        return self.executor.submit(fn, job)

    def wait(self, futures):
        if self.dask:
            import distributed

            return distributed.wait(futures, return_when="FIRST_COMPLETED")
        return concurrent.futures.wait(futures, return_when=concurrent.futures.FIRST_COMPLETED)

    def cancel(self, futures):
        if not futures:
            return
        if self.dask:
            with contextlib.suppress(Exception):
                self.executor.cancel(list(futures))
        else:
            for f in futures:
                f.cancel()


def _stream(pool, jobs, fn, total, window, progress, on_submit=None):
    """Runs ``fn(job)`` for each ``(lo, hi, job)`` of ``jobs`` on ``pool`` (``None``: here,
    in turn), at most ``window`` chunks in flight (``None``: all); yields ``(lo, hi, result)``
    in case order. A chunk's exception is raised in its turn, after the others are
    cancelled. ``progress(cases_done, total)`` follows the chunks as they finish."""
    if progress is not None and not callable(progress):
        raise InvalidParameterError("progress", "expected a callable (done, total)")
    done_cases = 0
    if pool is None:
        for lo, hi, job in jobs:
            out = fn(job)
            done_cases += hi - lo
            if progress is not None:
                progress(done_cases, total)
            yield lo, hi, out
        return
    jobs = iter(jobs)
    pending = {}  # future -> chunk number
    spans, ready = [], {}  # chunk number -> (lo, hi); chunk number -> finished future
    upcoming, exhausted = 0, False

    def fill():
        nonlocal exhausted
        while not exhausted and (window is None or len(pending) < window):
            try:
                lo, hi, job = next(jobs)
            except StopIteration:
                exhausted = True
                return
            pending[pool.submit(fn, job, len(spans))] = len(spans)
            spans.append((lo, hi))

    try:
        fill()
        if on_submit is not None:
            on_submit(list(pending))
        while upcoming < len(spans):
            if upcoming in ready:
                future = ready.pop(upcoming)
                lo, hi = spans[upcoming]
                out = future.result()  # raises the chunk's error, naming its case
                upcoming += 1
                yield lo, hi, out
                continue
            finished, _ = pool.wait(list(pending))
            for future in finished:
                k = pending.pop(future)
                ready[k] = future
                if future.exception() is None:
                    done_cases += spans[k][1] - spans[k][0]
                    if progress is not None:
                        progress(done_cases, total)
            fill()
    finally:  # an error, Ctrl-C or a consumer that stopped early: stop the rest
        pool.cancel(list(pending))


# --- errors -----------------------------------------------------------------------------------

_CASE_RE = re.compile(r"\b(case |(?:plants|controllers|r|d|tube lower|tube upper)\[)(\d+)")
_CASES_RE = re.compile(r"\bcases (\d+) and (\d+)")


def _shift_cases(text, where):
    """``text`` with every case number k (``case k``, ``cases k and l``, ``plants[k]``, ...)
    replaced by ``where(k)``."""
    text = _CASES_RE.sub(
        lambda m: f"cases {where(int(m.group(1)))} and {where(int(m.group(2)))}", text
    )
    return _CASE_RE.sub(lambda m: f"{m.group(1)}{where(int(m.group(2)))}", text)


def _same_kind(exc, message):
    """An exception of exc's type with another message (RuntimeError if it takes no message)."""
    try:
        out = type(exc)(message)
        if str(out) == message:
            return out
    except Exception:  # noqa: BLE001 - an exception type with another constructor
        pass
    return RuntimeError(f"{type(exc).__name__}: {message}")


def _renumbered(exc, where, suffix=""):
    return _same_kind(exc, _shift_cases(str(exc), where) + suffix)


# --- inputs shared or per case ----------------------------------------------------------------


class _Rows:
    """An input given per case (rows of an array, or a list for several inputs)."""

    def __init__(self, value, mimo):
        self.value, self.mimo = value, mimo

    def take(self, lo, hi):
        if not self.mimo:
            return self.value[lo:hi]
        part = list(self.value[lo:hi])
        if len(part) == 1:  # a chunk of one case: its value (simulate_many reads it shared)
            return part[0]
        if all(np.isscalar(v) for v in part):  # else read as one vector shared by the chunk
            return [np.asarray(v, dtype=float) for v in part]
        return part


def _split_input(name, value, cases, mimo):
    """``value`` as simulate_many reads it: a :class:`_Rows` if per case, else shared."""
    if callable(value):
        return value
    if mimo:
        if _simulation()._per_case_list(value, cases):
            return _Rows(list(value), True)
        if isinstance(value, (list, tuple)):  # shared: never to be read per case in a chunk
            with contextlib.suppress(ValueError, TypeError):
                return np.asarray(value, dtype=float)
        return value
    arr = None
    if isinstance(value, (np.ndarray, list, tuple)):
        with contextlib.suppress(ValueError, TypeError):
            arr = np.asarray(value, dtype=float)
    if arr is None or arr.ndim != 2:
        return value
    if arr.shape[0] != cases:  # a chunk would take the rows it finds
        raise InvalidParameterError(
            name, f"per-case samples need {cases} rows (one per case), got shape {arr.shape}"
        )
    return _Rows(arr, False)


def _take(value, lo, hi):
    return value.take(lo, hi) if isinstance(value, _Rows) else value


def _presample(name, value, dt, t_final):
    """A shared callable input sampled once on the grid, as simulate_many would (the same
    function, so bit for bit), or the value as given when it cannot be."""
    if not callable(value) or dt is None:
        return value
    sim = _simulation()
    try:
        t = np.arange(sim._steps(t_final, dt)) * dt
        return sim._sampled(name, value, t)
    except Exception:  # noqa: BLE001 - the chunk's simulate_many reports it, by name
        return value


# --- simulate_many on an executor -------------------------------------------------------------


class _Chunk:
    """One chunk of an explicit simulate_many: its cases and everything they share."""

    def __init__(self, lo, plants, controllers, inputs, options):
        self.lo, self.plants, self.controllers = lo, plants, controllers
        self.inputs, self.options = inputs, options


def _run_chunk(job):
    """On a worker: the compiled simulate_many of one chunk; errors name the whole run's case."""
    r, t_final, d, tube = job.inputs
    try:
        return _simulation().simulate_many(
            job.plants, job.controllers, r, t_final, d, tube, **job.options
        )
    except (InvalidParameterError, SimulationError) as exc:
        raise _renumbered(exc, lambda k: k + job.lo) from exc


def _first_shared(controllers):
    seen = {}
    for i, c in enumerate(controllers):
        if id(c) in seen:
            return seen[id(c)], i
        seen[id(c)] = i
    return None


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
    *,
    executor,
    chunk_size=None,
    progress=None,
):
    """:func:`tmrac.simulate_many` in chunks of ``chunk_size`` cases on ``executor``.

    Called by ``tmrac.simulate_many(..., executor=...)``; the arguments are those of
    :func:`tmrac.simulate_many` (``n_threads``: threads per chunk on its worker), plus
    ``progress(cases_done, total)``, called as chunks finish. Each chunk's controllers and
    plants are pickled once, with it; a single controller (cloned for every plant) travels
    once per chunk and is cloned on the worker. A single controller always runs as copies, and
    a list of them on a process or cluster executor: the caller's are left as they were.

    Returns the :class:`tmrac.BatchResult` of the whole run, in case order, equal bit for bit
    to the local run; an error names its case in the whole run.
    """
    pool = _Pool(executor)
    single = isinstance(controllers, CONTROLLER_KINDS)
    if single:
        plants = [plants] if is_one_plant(plants) else list(plants)
        cases, ctrl0 = len(plants), controllers
    else:
        controllers = list(controllers)
        if not controllers:
            raise InvalidParameterError("controllers: need at least one")
        cases, ctrl0 = len(controllers), controllers[0]
        shared = _first_shared(controllers)
        if shared is not None:  # as the local run says: chunks would copy them apart
            raise InvalidParameterError(
                f"controllers: cases {shared[0]} and {shared[1]} share one controller"
            )
        if not is_one_plant(plants):
            plants = list(plants)
            if len(plants) != cases:
                raise InvalidParameterError(
                    f"plants: got {len(plants)} plants for {cases} controllers"
                )
    if cases == 0:
        raise InvalidParameterError("plants: need at least one")
    mimo = isinstance(ctrl0, _core.MimoStateFeedbackTMRAC)
    dt = getattr(ctrl0, "dt", None)
    shared_in = {}
    for name, value in (("r", r), ("d", d)):
        if not mimo and dt is not None and _simulation()._per_case_list(value, cases):
            # one entry per case (callables among them): sampled here, as the local run does
            sim = _simulation()
            value = sim._per_case(name, value, np.arange(sim._steps(t_final, dt)) * dt, cases)
        value = _split_input(name, value, cases, mimo)
        shared_in[name] = value if mimo else _presample(name, value, dt, t_final)
    if tube is not None and isinstance(tube, (tuple, list)) and len(tube) == 2:
        edges = []
        for name, value in zip(("tube lower", "tube upper"), tube):
            value = _split_input(name, value, cases, mimo)
            edges.append(value if mimo else _presample(name, value, dt, t_final))
        tube = tuple(edges)
    options = dict(
        n_threads=n_threads,
        signals=signals,
        allow_nonminimum_phase=allow_nonminimum_phase,
        max_abs=max_abs,
    )
    size = _chunk_size(chunk_size, cases, pool.workers())

    def jobs():
        for lo in range(0, cases, size):
            hi = min(lo + size, cases)
            part_plants = plants if not isinstance(plants, list) else plants[lo:hi]
            # A single controller is cloned per chunk here too: on a thread executor the
            # chunks would otherwise step the one object at once.
            part_ctrls = copy.deepcopy(controllers) if single else controllers[lo:hi]
            inputs = (
                _take(shared_in["r"], lo, hi),
                t_final,
                _take(shared_in["d"], lo, hi),
                None if tube is None else tuple(_take(v, lo, hi) for v in tube),
            )
            yield lo, hi, _Chunk(lo, part_plants, part_ctrls, inputs, options)

    parts = _stream(pool, jobs(), _run_chunk, cases, 2 * pool.workers() + 1, progress)
    return _assemble(parts, cases)


def _chunk_size(chunk_size, cases, workers):
    if chunk_size is None:
        return max(1, min(MAX_CHUNK, math.ceil(cases / (4 * workers))))
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)):
        raise InvalidParameterError(f"chunk_size: expected an integer >= 1, got {chunk_size!r}")
    if chunk_size < 1:
        raise InvalidParameterError(f"chunk_size: must be >= 1, got {chunk_size}")
    return int(chunk_size)


def _assemble(parts, cases, params=None):
    """One BatchResult from the chunks ``(lo, hi, BatchResult)``, filled in place: the whole
    run's arrays are made once, when the first chunk tells their shapes."""
    out = None
    for lo, hi, part in parts:
        if out is None:
            per_case = sum(v[:1].nbytes for v in part.signals.values()) + 8 * len(METRICS)
            need, limit = per_case * cases, _simulation().memory_limit()
            if need > limit:
                raise InvalidParameterError(
                    "signals",
                    f"{cases} cases keep {need / 2**30:.3g} GiB, more than the limit of "
                    f"{limit / 2**30:.3g} GiB (tmrac.simulation.memory_limit()); keep fewer "
                    "signals (signals=() keeps the metrics only) or stream the chunks "
                    "(tmrac.distributed.iter_sweep)",
                )
            cls, t, dt = type(part), part.t, part.dt
            metrics = {k: np.empty(cases) for k in METRICS}
            signals = {
                k: np.empty((cases,) + v.shape[1:], dtype=v.dtype) for k, v in part.signals.items()
            }
            out = True
        for k in METRICS:
            metrics[k][lo:hi] = getattr(part, k)
        for k, v in part.signals.items():
            signals[k][lo:hi] = v
    extra = {} if params is None else {"params": params}
    return cls(t=t, signals=signals, dt=dt, **metrics, **extra)


# --- lazy cases -------------------------------------------------------------------------------

_DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("mean", "sigma"),
}


def _draw(rng, spec, size):
    if callable(spec):
        return np.asarray(spec(rng, size))
    kind, a, b = spec
    if kind == "uniform":
        return rng.uniform(a, b, size=(size,) + np.shape(a))
    if kind == "loguniform":
        return np.exp(rng.uniform(np.log(a), np.log(b), size=(size,) + np.shape(a)))
    if kind == "normal":
        return rng.normal(a, b, size=(size,) + np.shape(a))
    return rng.lognormal(a, b, size=(size,) + np.shape(a))


def _check_draw(name, spec):
    where = f"draws[{name!r}]"
    if callable(spec):
        return spec
    kinds = ", ".join(f"({k!r}, {', '.join(v)})" for k, v in _DISTRIBUTIONS.items())
    if not (isinstance(spec, (tuple, list)) and len(spec) == 3 and spec[0] in _DISTRIBUTIONS):
        raise InvalidParameterError(
            where, f"expected one of {kinds}, or a callable (rng, size) -> array; got {spec!r}"
        )
    kind = spec[0]
    try:
        a, b = (np.asarray(v, dtype=float) for v in spec[1:])
        a, b = np.broadcast_arrays(a, b)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(where, f"{kind}: expected numbers, got {spec[1:]!r}") from exc
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise InvalidParameterError(where, f"{kind}: non-finite parameters {spec[1:]!r}")
    if kind in ("uniform", "loguniform") and np.any(a > b):
        raise InvalidParameterError(where, f"{kind}: low > high in {spec[1:]!r}")
    if kind == "loguniform" and np.any(a <= 0):
        raise InvalidParameterError(where, f"loguniform: low must be > 0, got {spec[1]!r}")
    if kind in ("normal", "lognormal") and np.any(b < 0):
        raise InvalidParameterError(where, f"{kind}: {_DISTRIBUTIONS[kind][1]} must be >= 0")
    a, b = (float(v) if v.ndim == 0 else v for v in (a, b))
    return (kind, a, b)


class Cases:
    """The cases of a study, each made from its index when it is needed: the product of a
    grid of parameter lists, times ``n_draws`` seeded random draws of other parameters.

    Case ``i`` is grid point ``i // n_draws`` (the grid in ``itertools.product`` order: the
    last name varies fastest) with draw ``i % n_draws``; every grid point sees the same
    draws. A draw's values depend on the seed and the draw's number only, so the cases are
    the same whatever the chunks they are made in.

    Parameters
    ----------
    grid : dict of name -> sequence, optional
        The values of each parameter.
    draws : dict of name -> distribution, optional
        ``("uniform", low, high)``, ``("loguniform", low, high)``, ``("normal", mean, std)``,
        ``("lognormal", mean, sigma)`` (low, high, ... numbers or arrays of one shape: an
        array value per case), or a callable ``(rng, size) -> array`` of ``size`` rows drawn
        with the numpy Generator ``rng``.
    n_draws : int
        Draws per grid point (required with ``draws``).
    seed : int
        Seed of the draws (>= 0).
    """

    def __init__(self, grid=None, draws=None, n_draws=None, seed=0):
        grid, draws = dict(grid or {}), dict(draws or {})
        for name, values in grid.items():
            if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
                raise InvalidParameterError(
                    f"grid[{name!r}]", f"expected a sequence of values, got {values!r}"
                )
            if len(values) == 0:
                raise InvalidParameterError(f"grid[{name!r}]", "is empty")
        both = sorted(set(grid) & set(draws))
        if both:
            raise InvalidParameterError("draws", f"{both} are also in the grid")
        if draws:
            if (
                isinstance(n_draws, bool)
                or not isinstance(n_draws, (int, np.integer))
                or n_draws < 1
            ):
                raise InvalidParameterError(
                    "n_draws", f"expected an integer >= 1 with draws, got {n_draws!r}"
                )
        elif n_draws is not None:
            raise InvalidParameterError("n_draws", "given without draws")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InvalidParameterError("seed", f"expected an integer >= 0, got {seed!r}")
        self.grid = {k: list(v) for k, v in grid.items()}
        self.draws = {k: _check_draw(k, v) for k, v in draws.items()}
        self.n_draws = int(n_draws) if draws else 1
        self.seed = int(seed)
        self._sizes = [len(v) for v in self.grid.values()]
        self._n_grid = math.prod(self._sizes)
        if self.draws:  # a bad callable fails here, at the call, not on a worker
            block = self._block(0)
            for k, v in block.items():
                if v.shape[:1] != (DRAW_BLOCK,):
                    raise InvalidParameterError(
                        f"draws[{k!r}]", f"returned shape {v.shape} for size {DRAW_BLOCK}"
                    )

    @property
    def names(self):
        """The parameter names: the grid's, then the draws'."""
        return list(self.grid) + list(self.draws)

    def __len__(self):
        return self._n_grid * self.n_draws

    def __repr__(self):
        grid = " x ".join(f"{k}[{len(v)}]" for k, v in self.grid.items())
        draws = f"{self.n_draws} draws of {list(self.draws)} (seed {self.seed})"
        return (
            f"Cases({len(self)}: {' x '.join(p for p in (grid, draws if self.draws else '') if p)})"
        )

    def _block(self, b):
        rng = np.random.Generator(
            np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(int(b),)))
        )
        return {k: _draw(rng, spec, DRAW_BLOCK) for k, spec in self.draws.items()}

    def _draws(self, j):
        """name -> the draws numbered ``j`` (an integer array), one row each."""
        blocks = np.unique(j // DRAW_BLOCK)
        made = [self._block(b) for b in blocks]
        at = np.searchsorted(blocks, j // DRAW_BLOCK) * DRAW_BLOCK + j % DRAW_BLOCK
        return {k: np.concatenate([m[k] for m in made])[at] for k in self.draws}

    def _indices(self, lo, hi):
        if not 0 <= lo <= hi <= len(self):
            raise IndexError(f"cases {lo}..{hi} of {len(self)}")
        idx = np.arange(lo, hi, dtype=np.int64)
        g, j = idx // self.n_draws, idx % self.n_draws
        picks, stride = {}, self._n_grid
        for name, size in zip(self.grid, self._sizes):
            stride //= size
            picks[name] = (g // stride) % size
        return picks, j

    def values(self, lo, hi):
        """name -> the values of cases ``lo .. hi-1``: a list of the grid's values, an
        array of the draws (one row per case)."""
        picks, j = self._indices(lo, hi)
        out = {name: [self.grid[name][k] for k in pick] for name, pick in picks.items()}
        if self.draws:
            out.update(self._draws(j))
        return out

    def columns(self, lo, hi):
        """name -> the values of cases ``lo .. hi-1`` as an array: numbers where they
        stack (``None``, as ``tube = false``: NaN), else their ``str``."""
        picks, j = self._indices(lo, hi)
        out = {name: _column(self.grid[name])[pick] for name, pick in picks.items()}
        if self.draws:
            out.update(self._draws(j))
        return out

    def case(self, i):
        """name -> value of case ``i``."""
        return {k: v[0] for k, v in self.values(i, i + 1).items()}


def _column(values):
    """The values of one parameter as an array: numbers where they stack (``None``: NaN, of
    the others' shape), else their ``str``."""
    with contextlib.suppress(TypeError, ValueError):
        arr = np.asarray(values)
        if arr.dtype.kind in "biufU":
            return arr
    shapes = {np.shape(v) for v in values if v is not None}
    if len(shapes) == 1:
        (shape,) = shapes
        with contextlib.suppress(TypeError, ValueError):
            return np.array(
                [np.full(shape, np.nan) if v is None else np.asarray(v, float) for v in values]
            )
    return np.array(["none" if v is None else str(v) for v in values])


# --- sweeps -----------------------------------------------------------------------------------


def _takes(fn, names, what):
    """The parameters among ``names`` that ``fn`` takes (all of them for ``**kwargs``)."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return list(names)
    params = sig.parameters.values()
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return list(names)
    taken = [n for n in names if n in sig.parameters]
    missing = [
        p.name
        for p in params
        if p.default is p.empty
        and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        and p.name not in names
    ]
    if missing:
        raise InvalidParameterError(
            what, f"needs {missing}, which the study does not give (its parameters: {names})"
        )
    return taken


class _Study:
    """What every chunk of a sweep shares: the cases, how to build them, the run's inputs."""

    def __init__(self, cases, plant, controller, inputs, options):
        names = cases.names
        for name in names:
            if name in ("case", "time", *METRICS):
                raise InvalidParameterError("grid", f"{name!r} is a reserved name")
        self.cases, self.inputs, self.options = cases, inputs, options
        self.plant, self.controller = plant, controller
        if not (is_one_plant(plant) or callable(plant)):
            raise InvalidParameterError(
                "plant",
                f"expected a plant or a callable of the parameters, got {type(plant).__name__}",
            )
        self.plant_takes = None if is_one_plant(plant) else _takes(plant, names, "plant")
        if isinstance(controller, CONTROLLER_KINDS):
            self.controller_takes = None
        elif callable(controller):
            self.controller_takes = _takes(controller, names, "controller")
        else:
            raise InvalidParameterError(
                "controller",
                f"expected a tmrac controller or a callable of the parameters, got "
                f"{type(controller).__name__}",
            )
        used = set(self.plant_takes or ()) | set(self.controller_takes or ())
        unused = [n for n in names if n not in used]
        if unused:
            raise InvalidParameterError(
                "grid" if unused[0] in cases.grid else "draws",
                f"{unused} are taken by neither the plant nor the controller",
            )


def _key_of(v):
    """A dict key equal for equal values of one type (a float by its bits: 0.0 and -0.0
    differ); None for a value that cannot be one (its case then builds its own)."""
    if isinstance(v, (float, np.floating)):
        return (float, float(v).hex())
    if v is None or isinstance(v, (bool, int, str, np.integer)):
        return (type(v), v)
    try:
        return (type(v), pickle.dumps(v, protocol=4))
    except Exception:  # noqa: BLE001 - not picklable: never shared
        return None


def _built(what, fn, takes, cols, n, lo, cases):
    """``fn`` called for each of the n cases with its parameters (those in ``takes``, from
    the columns ``cols``), equal parameters built once."""
    out, made = [], {}
    for j in range(n):
        args = [c[j] for c in cols]
        key = tuple(_key_of(v) for v in args)
        if None in key or key not in made:
            try:
                obj = fn(**dict(zip(takes, args)))
            except Exception as exc:
                shown = ", ".join(f"{k}={_show(v)}" for k, v in cases.case(lo + j).items())
                raise _same_kind(
                    exc, f"case {lo + j} ({shown}): building the {what}: {exc}"
                ) from exc
            if None in key:
                out.append(obj)
                continue
            made[key] = obj
        out.append(made[key])
    return out


def _show(v):
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.6g}"
    if isinstance(v, np.ndarray):
        return np.array2string(v, precision=6, separator=",")
    return repr(v)


class _SweepChunk:
    def __init__(self, lo, hi, study):
        self.lo, self.hi, self.study = lo, hi, study


def _copies(count):
    """Copies of a controller that ``count`` cases share, run side by side: a copy costs a
    construction (~1 ms), a round a simulate_many call (~0.25 ms): sqrt(count / 4)."""
    return max(1, min(count, _POOL, round(math.sqrt(count / 4))))


def _run_sweep_chunk(job):
    """On a worker: build the chunk's cases from their indices and run them (a controller
    that several cases share runs as a few copies, in rounds of distinct objects)."""
    study, lo, hi = job.study, job.lo, job.hi
    sim = _simulation()
    n = hi - lo
    values = study.cases.values(lo, hi)
    cols = {
        k: v.tolist() if isinstance(v, np.ndarray) and v.ndim == 1 else v for k, v in values.items()
    }
    if study.plant_takes is None:
        plants = [study.plant] * n
    else:
        takes = study.plant_takes
        plants = _built("plant", study.plant, takes, [cols[k] for k in takes], n, lo, study.cases)
    if study.controller_takes is None:  # every case a copy of the one given (left as it is)
        ctrls = [copy.deepcopy(study.controller)] * n
    else:
        takes = study.controller_takes
        ctrls = _built(
            "controller", study.controller, takes, [cols[k] for k in takes], n, lo, study.cases
        )
    counts = {}
    for c in ctrls:
        counts[id(c)] = counts.get(id(c), 0) + 1
    pools = {}
    for c in ctrls:
        if id(c) not in pools:
            pools[id(c)] = [c] + [copy.deepcopy(c) for _ in range(_copies(counts[id(c)]) - 1)]
    rounds, seen = {}, {}
    for j, c in enumerate(ctrls):
        occ = seen.get(id(c), 0)
        seen[id(c)] = occ + 1
        pool = pools[id(c)]
        rounds.setdefault(occ // len(pool), []).append((j, pool[occ % len(pool)]))
    r, t_final, d, tube = study.inputs
    if not isinstance(ctrls[0], _core.MimoStateFeedbackTMRAC):  # callables sampled once
        dt = ctrls[0].dt
        r, d = _presample("r", r, dt, t_final), _presample("d", d, dt, t_final)
        if tube is not None:
            tube = tuple(
                _presample(nm, v, dt, t_final) for nm, v in zip(("tube lower", "tube upper"), tube)
            )
    out = None
    for q in sorted(rounds):
        rows = [j for j, _ in rounds[q]]
        try:
            res = sim.simulate_many(
                [plants[j] for j in rows],
                [c for _, c in rounds[q]],
                r,
                t_final,
                d,
                tube,
                **study.options,
            )
        except (InvalidParameterError, SimulationError) as exc:
            where = lambda k: lo + rows[k] if k < len(rows) else k  # noqa: E731
            failed = [where(int(k)) for k in re.findall(r"\bcase (\d+)", str(exc))]
            shown = ""
            if failed:
                params = study.cases.case(failed[0])
                shown = f" ({', '.join(f'{k}={_show(v)}' for k, v in params.items())})"
            raise _renumbered(exc, where, shown) from exc
        if out is None:
            cls, t, dt_ = type(res), res.t, res.dt
            metrics = {k: np.empty(n) for k in METRICS}
            signals = {
                k: np.empty((n,) + v.shape[1:], dtype=v.dtype) for k, v in res.signals.items()
            }
            out = True
        for k in METRICS:
            metrics[k][rows] = getattr(res, k)
        for k, v in res.signals.items():
            signals[k][rows] = v
    return cls(t=t, signals=signals, dt=dt_, **metrics)


def _parts(cases, plant, controller, inputs, options, executor, chunk_size, progress, params):
    """(lo, hi, BatchResult) of every chunk of a sweep, in case order."""
    study = _Study(cases, plant, controller, inputs, options)
    total = len(cases)
    pool = None if executor is None else _Pool(executor)
    if chunk_size is None and pool is None:
        size = max(1, min(MAX_CHUNK, total))
    else:
        size = _chunk_size(chunk_size, total, 1 if pool is None else pool.workers())
    on_submit = None
    if isinstance(progress, str) and progress == "dask":
        progress, on_submit = None, (_dask_bar if pool is not None and pool.dask else None)
    jobs = (
        (lo, min(lo + size, total), _SweepChunk(lo, min(lo + size, total), study))
        for lo in range(0, total, size)
    )
    for lo, hi, part in _stream(pool, jobs, _run_sweep_chunk, total, None, progress, on_submit):
        yield lo, hi, (dataclasses.replace(part, params=cases.columns(lo, hi)) if params else part)


def iter_sweep(
    plant,
    controller,
    r,
    t_final,
    d=0.0,
    tube=None,
    *,
    grid=None,
    draws=None,
    n_draws=None,
    seed=0,
    signals=(),
    n_threads=1,
    allow_nonminimum_phase=False,
    max_abs=np.inf,
    executor=None,
    chunk_size=None,
    progress=None,
):
    """:func:`sweep` one chunk at a time: yields a :class:`tmrac.BatchResult` per chunk, in
    case order, its ``params`` the chunk's parameter values, so that a study of any size
    streams to disk (e.g. a Parquet row group per chunk: ``res.to_dataframe()``). The
    arguments are :func:`sweep`'s. Without an executor a chunk is built and run when the
    stream reaches it; with one, every chunk is submitted at once (a few hundred bytes each)
    and the results are taken as they finish."""
    cases = Cases(grid, draws, n_draws, seed)
    options = dict(
        n_threads=n_threads,
        signals=signals,
        allow_nonminimum_phase=allow_nonminimum_phase,
        max_abs=max_abs,
    )
    for _, _, part in _parts(
        cases,
        plant,
        controller,
        (r, t_final, d, tube),
        options,
        executor,
        chunk_size,
        progress,
        True,
    ):
        yield part


def sweep(
    plant,
    controller,
    r,
    t_final,
    d=0.0,
    tube=None,
    *,
    grid=None,
    draws=None,
    n_draws=None,
    seed=0,
    signals=(),
    n_threads=1,
    allow_nonminimum_phase=False,
    max_abs=np.inf,
    executor=None,
    chunk_size=None,
    progress=None,
):
    """Run a study whose cases are made lazily, chunk by chunk, from a grid and/or seeded
    random draws of parameters: the plant and the controller of each case are built from its
    parameters where the chunk runs (a worker, or here), so that a million cases never live
    in memory at once; only the metrics (and any ``signals`` kept) come back.

    Parameters
    ----------
    plant : plant, or callable of parameters -> plant
        A :class:`tmrac.LinearPlant` (or any plant :func:`tmrac.simulate_many` takes) shared
        by every case, or a function called with the parameters it names (all of them if it
        takes ``**kwargs``), e.g. ``lambda a: LinearPlant([[a]], [0.5])`` (Dask pickles a
        lambda; a ``ProcessPoolExecutor`` needs a module-level function).
    controller : controller, or callable of parameters -> controller
        A controller (every case runs a copy of it: the one given is left as it is), or a
        function of the parameters it names. Cases with the same controller parameters share
        one construction (a few copies run side by side, each reset by simulate_many: bit for
        bit new ones).
    r, t_final, d, tube
        As for :func:`tmrac.simulate_many`, shared by every case.
    grid, draws, n_draws, seed
        The cases, as :class:`tmrac.distributed.Cases`: ``grid={"gamma_i": [1, 3, 9]}``
        (the product of the lists), ``draws={"a": ("uniform", 0.5, 1.5)}, n_draws=1000,
        seed=0``, or both (each grid point with the same draws). Every parameter must be
        taken by the plant or the controller.
    signals : sequence of str
        Signals kept per case (default none: the metrics only).
    n_threads : int
        Threads per chunk (in this process without an executor; on its worker with one).
    allow_nonminimum_phase, max_abs
        As for :func:`tmrac.simulate_many`.
    executor : dask.distributed.Client or concurrent.futures.Executor, optional
        Where the chunks run (default: here, one after the other).
    chunk_size : int, optional
        Cases per chunk (default: a quarter of the cases per worker, at most
        :data:`tmrac.distributed.MAX_CHUNK`).
    progress : callable or "dask", optional
        ``progress(cases_done, total)`` as chunks finish; ``"dask"``: Dask's progress bar on
        stderr (with a Dask client).

    Returns
    -------
    BatchResult
        In case order, ``params`` holding each parameter's value per case (the coordinates
        of :meth:`tmrac.BatchResult.to_xarray`). The same bit for bit whatever the executor,
        the workers and ``chunk_size``.

    Raises
    ------
    InvalidParameterError, SimulationError
        The message names the case in the whole study and its parameter values.
    """
    cases = Cases(grid, draws, n_draws, seed)
    options = dict(
        n_threads=n_threads,
        signals=signals,
        allow_nonminimum_phase=allow_nonminimum_phase,
        max_abs=max_abs,
    )
    parts = _parts(
        cases,
        plant,
        controller,
        (r, t_final, d, tube),
        options,
        executor,
        chunk_size,
        progress,
        False,
    )
    return _assemble(parts, len(cases), params=cases.columns(0, len(cases)))


# --- the config-driven sweep ------------------------------------------------------------------


class _ConfigController:
    """Case controller of a config's [sweep]: the config with one value of its parameter."""

    def __init__(self, config):
        self.config = config

    def __call__(self, **params):
        ((name, value),) = params.items()
        one = dataclasses.replace(
            self.config, sweep=dataclasses.replace(self.config.sweep, values=[value])
        )
        return one.sweep_controllers()[0]


def sweep_config(config, executor=None, chunk_size=None, signals=None, progress=None):
    """The ``[sweep]`` of a :class:`tmrac.config.Config` as a lazy :func:`sweep`: the swept
    parameter is the grid, each case's controller built where its chunk runs.

    ``chunk_size`` defaults to the config's ``sweep.chunk`` without an executor; ``signals``
    to ``sweep.signals``; threads per chunk: ``sweep.n_threads`` without an executor, else 1.
    """
    sw = config.sweep
    if sw is None:
        raise config.error("sweep", "this config has no [sweep] table")
    t = config.time()
    try:
        return sweep(
            config.plant,
            _ConfigController(config),
            config.r.for_simulate(t),
            config.t_final,
            config.d.for_simulate(t),
            grid={sw.parameter: list(sw.values)},
            signals=sw.signals if signals is None else tuple(signals),
            n_threads=sw.n_threads if executor is None else 1,
            allow_nonminimum_phase=config.allow_nonminimum_phase,
            max_abs=config.max_abs,
            executor=executor,
            chunk_size=sw.chunk if chunk_size is None and executor is None else chunk_size,
            progress=progress,
        )
    except InvalidParameterError as exc:
        if exc.parameter in ("grid", "draws"):
            raise
        raise config.invalid(exc) from exc


@contextlib.contextmanager
def connect(scheduler="local", workers=None):
    """A Dask client for ``scheduler``: ``"local"`` starts a LocalCluster of ``workers``
    processes (default: the CPUs) with one thread each; an address (``tcp://host:8786``)
    connects to a running scheduler (and waits for ``workers`` workers if given);
    ``"threads"`` gives ``None`` (run here, on compiled threads). Closes what it started."""
    if scheduler == "threads":
        yield None
        return
    try:
        import distributed
    except ImportError as exc:
        raise InvalidParameterError(
            "scheduler",
            f"{scheduler!r} needs Dask: pip install 'tmrac[dask]' (or --scheduler threads)",
        ) from exc
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise InvalidParameterError("workers", f"must be >= 1, got {workers}")
    if scheduler == "local":
        cluster = distributed.LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        try:
            with distributed.Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    try:
        client = distributed.Client(scheduler)
    except (OSError, ValueError, TypeError) as exc:  # a bad address, or none listening there
        raise InvalidParameterError(
            "scheduler", f"cannot connect to {scheduler!r} ({type(exc).__name__}: {exc})"
        ) from exc
    with client:
        if workers:
            client.wait_for_workers(workers)
        yield client


def _dask_bar(futures):
    """Dask's text progress bar over ``futures``, drawn on stderr from a thread."""
    from distributed.diagnostics.progressbar import TextProgressBar

    class _Bar(TextProgressBar):
        def _draw_bar(self, remaining, all, **kwargs):
            frac = (1 - remaining / all) if all else 1.0
            print(
                f"\r[{'#' * int(self.width * frac):<{self.width}}] | {int(100 * frac)}% "
                f"Completed | {self.elapsed:.1f} s",
                end="",
                file=sys.stderr,
                flush=True,
            )

        def _draw_stop(self, **kwargs):
            print(file=sys.stderr, flush=True)

    if not futures:
        return
    client = futures[0].client
    threading.Thread(
        target=lambda: _Bar(futures, scheduler=client.scheduler.address),
        name="tmrac-dask-progress",
        daemon=True,
    ).start()


# --- results as xarray / pandas ---------------------------------------------------------------


def _extra_dims(name, shape):
    return tuple(f"{name}_dim{k}" for k in range(len(shape)))


def to_xarray(res):
    """:meth:`tmrac.BatchResult.to_xarray`: an ``xarray.Dataset``."""
    import xarray as xr

    cases = res.n_cases
    coords = {"case": np.arange(cases), "time": np.asarray(res.t)}
    for name, v in getattr(res, "params", {}).items():
        v = np.asarray(v)
        coords[name] = (("case",) + _extra_dims(name, v.shape[1:]), v)
    data = {k: (("case",), np.asarray(getattr(res, k))) for k in METRICS}
    for name, v in res.signals.items():
        data[name] = (("case", "time") + _extra_dims(name, v.shape[2:]), np.asarray(v))
    ds = xr.Dataset(data, coords=coords, attrs={"dt": float(res.dt), "source": "tmrac"})
    ds["effort"].attrs["long_name"] = "integral of u^2 dt over the run"
    ds["peak_abs_u"].attrs["long_name"] = "max |u|"
    ds["final_abs_e"].attrs["long_name"] = "|e| at the last step"
    ds["rms_e"].attrs["long_name"] = "root mean square of |e|"
    ds["time"].attrs["units"] = "s"
    return ds


def to_dataframe(res):
    """:meth:`tmrac.BatchResult.to_dataframe`: a ``pandas.DataFrame``, one row per case."""
    import pandas as pd

    cols = {}
    for name, v in getattr(res, "params", {}).items():
        v = np.asarray(v)
        if v.ndim == 1:
            cols[name] = v
        else:
            flat = v.reshape(v.shape[0], -1)
            for j in range(flat.shape[1]):
                cols[f"{name}_{j}"] = flat[:, j]
    for k in METRICS:
        cols[k] = np.asarray(getattr(res, k))
    return pd.DataFrame(cols, index=pd.RangeIndex(res.n_cases, name="case"))


_NETCDF = (".nc", ".nc4", ".netcdf", ".cdf", ".h5")
_PARQUET = (".parquet", ".pq")


def save(res, path, format=None):
    """:meth:`tmrac.BatchResult.save`."""
    ext = os.path.splitext(str(path))[1].lower()
    fmt = format or ("netcdf" if ext in _NETCDF else "parquet" if ext in _PARQUET else None)
    if fmt == "netcdf":
        to_xarray(res).to_netcdf(path)
    elif fmt == "parquet":
        if res.signals:
            raise InvalidParameterError(
                "path",
                f"Parquet holds the per-case table (parameters and metrics); this result "
                f"keeps signals {sorted(res.signals)}: save it as netCDF (.nc), or write "
                "res.to_dataframe().to_parquet(path) for the table alone",
            )
        to_dataframe(res).to_parquet(path)
    else:
        raise InvalidParameterError(
            "format",
            f"expected 'netcdf' or 'parquet' (or a path ending in {', '.join(_NETCDF + _PARQUET)})"
            f", got {format if format else path!r}",
        )
    return path
