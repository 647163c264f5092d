"""Run descriptions in TOML: plant, reference model, controller, reference signal, horizon.

A file looks like this (every table is described in :func:`parse_config`)::

    [plant]              # A, b (c, x0) in state space, or num, den (x0) as a transfer function
    A = [[1.0]]
    b = [0.5]
    [reference]          # A, b (c), or num, den
    A = [[-5.0]]
    b = [2.0]
    [controller]
    kind = "state"       # or "output" (then lam, and optionally order)
    dt = 1e-3
    tube = [-1.0, 1.0]   # omit, or tube = false, for classical MRAC
    gamma_i = 9.0
    [run]
    t_final = 10.0
    r = 3.0              # or {kind = "square", amplitude = 2.0, period = 4.0}
    [objective]          # optional (SPEC §10): what u_c minimises; default the paper's u²
    W = 30.0
    u_pref = "nearest_zero"
    [basis]              # optional (SPEC §11, state feedback): omega = [x; phi(x); r]
    constant = true
    monomials = [[[0, 1], [1, 0]]]   # [powers, abs_powers] per term: here |x1| x2

A plant with ``m`` inputs (SPEC §9, state feedback) gives ``B`` (n x m) in place of ``b``:
``[plant] B`` is the true ``B Λ``, ``[reference] B`` is ``B_r``, ``[controller]
B`` the known ``B`` (default ``B_r``); the tube edges, ``sign`` and ``u_max`` may then
be one number per input, and ``r``, ``d`` a number (every input), an array of ``m`` numbers,
or a signal table whose ``value``, ``offset``, ``amplitude``, ``phase`` are such arrays.

Every problem is raised as :class:`ConfigError`, whose message names the key and, where it
can be found in the text, its line: ``controller.gama_i: unknown key (line 12); did you mean
gamma_i?``.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field

import numpy as np

from . import _params
from ._errors import InvalidParameterError
from .controllers import OutputFeedbackTMRAC, StateFeedbackTMRAC
from .models import LinearPlant, ReferenceModel
from .simulation import simulate

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11: the same parser as the tomli package
    try:
        import tomli as tomllib
    except ModuleNotFoundError:
        tomllib = None

__all__ = ["Config", "ConfigError", "Signal", "Sweep", "load_config", "parse_config"]


class ConfigError(ValueError):
    """A config file that cannot be used; the message names the key and its line.

    Attributes
    ----------
    key : str or None
        Dotted key, e.g. ``"controller.gamma_i"``; ``None`` for an unparsable file.
    line : int or None
        1-based line of the key (or of its table) when it could be found.
    """

    def __init__(self, message, key=None, line=None):
        super().__init__(message)
        self.key, self.line = key, line


# --- line numbers -----------------------------------------------------------------------------

_BARE = r"[A-Za-z0-9_-]+"
_PART = rf"(?:{_BARE}|\"[^\"]*\"|'[^']*')"
_DOTTED = rf"{_PART}(?:\s*\.\s*{_PART})*"
_HEADER = re.compile(rf"^\[\[?\s*({_DOTTED})\s*\]\]?\s*(?:#.*)?$")
_KEY = re.compile(rf"^({_DOTTED})\s*=")
_INLINE_KEY = re.compile(rf"[{{,]\s*({_BARE})\s*=")


def _split_dotted(s):
    return tuple(p.strip().strip("\"'") for p in re.findall(_PART, s))


def _bracket_depth(s, depth):
    """``depth`` after the brackets of ``s``, skipping strings and a trailing comment."""
    quote = None
    i = 0
    while i < len(s):
        ch = s[i]
        if quote:
            if ch == "\\" and quote == '"':
                i += 1
            elif ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            break
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        i += 1
    return depth


class _Lines:
    """1-based line of every table header and key in a TOML text, found by scanning it.

    ``tomllib`` keeps no positions, so this reads the raw lines: a ``[table]`` header sets
    the current table, ``key =`` (also dotted) at bracket depth 0 records
    ``table + key``, and the keys of a one-line inline table (``r = {kind = "sine"}``)
    are recorded on that line. Limits: a multi-line basic/literal string whose lines look
    like ``key = ...`` or ``[table]`` is not recognised as a string, and keys nested two
    inline tables deep, or inside arrays of tables, are not recorded; :meth:`line` then
    falls back to the nearest enclosing key or table that was found.
    """

    def __init__(self, text):
        self._where = {}
        table, depth, in_string = (), 0, None
        for no, raw in enumerate(text.splitlines(), 1):
            line = raw.strip()
            if in_string:  # inside a multi-line string: only look for its end
                if in_string in line:
                    in_string = None
                continue
            if depth > 0:  # continuation of a multi-line array
                depth = max(_bracket_depth(line, depth), 0)
                continue
            if not line or line.startswith("#"):
                continue
            m = _HEADER.match(line)
            if m:
                table = _split_dotted(m.group(1))
                self._where.setdefault(table, no)
                continue
            m = _KEY.match(line)
            if not m:
                continue
            path = table + _split_dotted(m.group(1))
            self._where.setdefault(path, no)
            rest = line[m.end() :]
            if rest.lstrip().startswith("{"):
                for km in _INLINE_KEY.finditer(rest):
                    self._where.setdefault(path + (km.group(1),), no)
            for delim in ('"""', "'''"):
                if rest.count(delim) == 1:
                    in_string = delim
            if not in_string:
                depth = max(_bracket_depth(rest, 0), 0)

    def line(self, path):
        """Line of ``path`` (a tuple of keys), else of its nearest recorded parent, else None."""
        path = tuple(path)
        while path:
            if path in self._where:
                return self._where[path]
            path = path[:-1]
        return None


# --- reading values -----------------------------------------------------------------------------


def _type_name(value):
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return f"a {type(value).__name__}"  # dates and times


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_numeric(value, depth):
    """A number, or arrays of numbers nested at most ``depth`` deep."""
    if _is_number(value):
        return True
    return depth > 0 and isinstance(value, list) and all(_is_numeric(v, depth - 1) for v in value)


class _Reader:
    """Turns keys into values or ConfigErrors that name the key and its line."""

    def __init__(self, lines):
        self.lines = lines

    def error(self, path, message, suggest=None):
        path = tuple(path)
        key = ".".join(path) if path else None
        line = self.lines.line(path)
        text = f"{key}: {message}" if key else message
        if line is not None:
            text += f" (line {line})"
        if suggest:
            text += f"; did you mean {suggest}?"
        return ConfigError(text, key=key, line=line)

    def check_keys(self, path, table, allowed, what="key"):
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, sorted(allowed), n=1)
                raise self.error(path + (key,), f"unknown {what}", close[0] if close else None)

    def table(self, data, path, required=True):
        if path[-1] not in data:
            if required:
                raise self.error(path, f"missing required table [{'.'.join(path)}]")
            return None
        value = data[path[-1]]
        if not isinstance(value, dict):
            raise self.error(path, f"expected a table, got {_type_name(value)}")
        return value

    def require(self, table, path, key, why=""):
        if key not in table:
            where = self.lines.line(path)
            at = f"table [{'.'.join(path)}]" + (f" at line {where}" if where else "")
            why = f"; {why}" if why else ""
            raise ConfigError(
                f"{'.'.join(path + (key,))}: missing required field (in {at}){why}",
                key=".".join(path + (key,)),
                line=where,
            )
        return table[key]

    def number(self, path, value):
        if not _is_number(value):
            raise self.error(path, f"expected a number, got {_type_name(value)}")
        return float(value)

    def integer(self, path, value):
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(path, f"expected an integer, got {_type_name(value)}")
        return value

    def boolean(self, path, value):
        if not isinstance(value, bool):
            raise self.error(path, f"expected true or false, got {_type_name(value)}")
        return value

    def string(self, path, value, choices):
        if not isinstance(value, str):
            raise self.error(path, f"expected a string, got {_type_name(value)}")
        if value not in choices:
            close = difflib.get_close_matches(value, choices, n=1)
            raise self.error(
                path,
                f"must be one of {', '.join(map(repr, choices))}, got {value!r}",
                repr(close[0]) if close else None,
            )
        return value

    def vector(self, path, value):
        """An array of numbers; a lone number is a one-entry vector."""
        if _is_number(value):
            return [float(value)]
        if not _is_numeric(value, 2):  # shapes (n, 1) and (n, m) are tmrac's to judge
            raise self.error(path, f"expected an array of numbers, got {value!r}")
        return value

    def matrix(self, path, value):
        """An array of arrays of numbers; a lone number is a 1 x 1 matrix."""
        if _is_number(value):
            return [[float(value)]]
        if not _is_numeric(value, 2):
            raise self.error(path, f"expected an array of arrays of numbers, got {value!r}")
        return value

    def gain(self, path, value):
        """A number (that multiple of the identity) or a matrix."""
        if _is_number(value):
            return float(value)
        if not _is_numeric(value, 2):
            raise self.error(
                path, f"expected a number or an array of arrays of numbers, got {value!r}"
            )
        return value

    def tube(self, path, value):
        """``[lower, upper]``, each edge a number or (several inputs) an array of numbers, one
        per input: a ``(lower, upper)`` tuple of floats or of tuples of floats."""
        if value is False:
            return None

        def edge(v):
            return _is_number(v) or (isinstance(v, list) and v and all(map(_is_number, v)))

        if not (isinstance(value, list) and len(value) == 2 and all(map(edge, value))):
            raise self.error(
                path,
                "expected [lower, upper] or false (each edge a number, or an array of "
                f"numbers: one per input), got {value!r}",
            )
        return tuple(float(v) if _is_number(v) else tuple(map(float, v)) for v in value)


# tmrac's InvalidParameterError names the parameter (exc.parameter); these map those names
# back to config keys.
_TMRAC_NAMES = {
    "A_r": ("reference", "A"),
    "b_r": ("reference", "b"),
    "B_r": ("reference", "B"),
    "c_r": ("reference", "c"),
    "reference": ("reference",),
    "plant": ("plant",),
    **{k: ("controller", k) for kind in ("state", "output") for k in _params.config_keys(kind)},
    **{
        k: ("run", k)
        for k in ("t_final", "r", "d", "record_every", "max_abs", "allow_nonminimum_phase")
    },
    "signals": ("sweep", "signals"),
    "n_threads": ("sweep", "n_threads"),
    "objective": ("objective",),
    **{p.name: tuple(p.name.split(".")) for p in _params.OBJECTIVE_PARAMS},
}


def _invalid(reader, exc, section=None, names=()):
    """A ConfigError for tmrac's InvalidParameterError ``exc``, prefixed by the key and line.

    ``section``/``names``: the table being built and the parameter names that are its own
    keys (so ``A`` means ``plant.A`` while building the plant).
    """
    name, reason = exc.parameter, exc.reason
    if section is not None and name in names:
        return reader.error((section, name), reason)
    if section is not None and name == "num/den":
        return reader.error((section, "num"), reason)
    if name in _TMRAC_NAMES:
        path = _TMRAC_NAMES[name]
        # "plant: plant: ..." says nothing twice; "reference.A: ..." for A_r loses nothing.
        return reader.error(path, reason if len(path) == 2 or name == path[0] else str(exc))
    return reader.error((section,) if section else (), str(exc))


# --- signals ------------------------------------------------------------------------------------

_SIGNALS = {
    # kind: (required keys, optional keys with defaults)
    "constant": (("value",), {}),
    "step": (("amplitude",), {"time": 0.0, "offset": 0.0}),
    "square": (("amplitude", "period"), {"offset": 0.0}),
    "sine": (("amplitude", "frequency"), {"offset": 0.0, "phase": 0.0}),
}


@dataclass(frozen=True)
class Signal:
    """A reference input or disturbance, sampled on the controller's grid ``t_k = k dt``.

    Kinds (``params`` holds the keys, all numbers):

    - ``constant``: ``value`` (a bare number in the file means this kind);
    - ``step``: ``offset + amplitude`` for ``t >= time``, ``offset`` before
      (``time`` default 0, ``offset`` default 0);
    - ``square``: ``offset + amplitude`` on the first half of each ``period`` and
      ``offset - amplitude`` on the second, starting high at ``t = 0``;
    - ``sine``: ``offset + amplitude sin(2 pi frequency t + phase)`` (frequency in Hz, phase
      in rad).

    Edges of ``step`` and ``square`` are decided by floating-point comparisons of ``k dt``,
    so a sample that falls exactly on an edge may land on either side of it.

    For a plant with ``m`` inputs, ``value``, ``offset``, ``amplitude`` and ``phase`` may be
    tuples of ``m`` numbers (one per input; a number is the same for every input): the
    signal then has one column per input (:attr:`inputs` is ``m``).
    """

    kind: str
    params: dict = field(default_factory=dict)

    @property
    def is_constant(self) -> bool:
        return self.kind == "constant"

    @property
    def inputs(self):
        """``m`` for a signal with one entry per input, ``None`` for a scalar signal."""
        sizes = [len(v) for v in self.params.values() if isinstance(v, (tuple, list, np.ndarray))]
        return max(sizes) if sizes else None

    @property
    def value(self):
        """The value of a constant signal: a float, or an (m,) array for one per input."""
        if not self.is_constant:
            raise ValueError(f"a {self.kind} signal has no single value")
        v = self.params["value"]
        return np.array(v, dtype=float) if self.inputs is not None else v

    def samples(self, t) -> np.ndarray:
        """The signal on the time grid ``t`` (array of seconds): ``(N,)``, or ``(N, m)`` for a
        signal with one entry per input."""
        t = np.asarray(t, dtype=float)
        p = self.params
        if self.inputs is not None:
            m = self.inputs
            p = {k: np.broadcast_to(np.asarray(v, dtype=float), (m,)) for k, v in p.items()}
            if self.kind == "constant":
                return np.array(np.broadcast_to(p["value"], t.shape + (m,)))
            t = t[..., None]
            p = dict(p, **{k: p[k][0] for k in ("time", "period", "frequency") if k in p})
            out = self._formula(t, p)
            return np.array(np.broadcast_to(out, t.shape[:-1] + (m,)))
        if self.kind == "constant":
            return np.full(t.shape, p["value"])
        return self._formula(t, p)

    def _formula(self, t, p):
        if self.kind == "step":
            return p["offset"] + p["amplitude"] * (t >= p["time"])
        if self.kind == "square":
            high = np.mod(t, p["period"]) < 0.5 * p["period"]
            return p["offset"] + p["amplitude"] * np.where(high, 1.0, -1.0)
        return p["offset"] + p["amplitude"] * np.sin(2.0 * np.pi * p["frequency"] * t + p["phase"])

    def for_simulate(self, t):
        """What to pass to :func:`tmrac.simulate`: the number for a constant, else samples."""
        return self.value if self.is_constant else self.samples(t)


#: Signal keys that may hold one number per input (the others are times and frequencies).
_PER_INPUT_SIGNAL_KEYS = ("value", "offset", "amplitude", "phase")


def _signal(reader, path, value):
    if _is_number(value) or isinstance(value, list):
        value = {"kind": "constant", "value": value}  # r = 3.0, or r = [1.0, -1.0]
        from_table = False
    elif isinstance(value, dict):
        from_table = True
    else:
        raise reader.error(
            path,
            "expected a number, an array of numbers (one per input) or a table with a kind, "
            f"got {_type_name(value)}",
        )
    kind = reader.string(path + ("kind",), reader.require(value, path, "kind"), list(_SIGNALS))
    required, optional = _SIGNALS[kind]
    reader.check_keys(path, value, {"kind", *required, *optional}, f"key for kind {kind!r}")
    params = dict(optional)

    def read(key, v):
        where = path + (key,) if from_table else path
        if isinstance(v, list) and key in _PER_INPUT_SIGNAL_KEYS:
            if not v or not all(map(_is_number, v)):
                raise reader.error(
                    where, f"expected a number or a non-empty array of numbers, got {v!r}"
                )
            return tuple(map(float, v))
        return reader.number(where, v)

    for key in required:
        params[key] = read(key, reader.require(value, path, key))
    for key in optional:
        if key in value:
            params[key] = read(key, value[key])
    first = None  # (key, size) of the first key with one entry per input
    for key, v in params.items():
        where = path + (key,) if from_table else path
        if not all(map(math.isfinite, v if isinstance(v, tuple) else (v,))):
            raise reader.error(where, f"must be finite, got {v}")
        if isinstance(v, tuple):
            if first is None:
                first = (key, len(v))
            elif len(v) != first[1]:
                raise reader.error(
                    where, f"has {len(v)} entries but {first[0]} has {first[1]}: one per input"
                )
    if kind == "square" and not params["period"] > 0:
        raise reader.error(path + ("period",), f"must be > 0, got {params['period']}")
    return Signal(kind, params)


# --- the config ---------------------------------------------------------------------------------

_PLANT_KEYS = ("A", "b", "B", "c", "x0", "num", "den", "W")
_BASIS_KEYS = ("constant", "monomials", "rbf")
_REFERENCE_KEYS = ("A", "b", "B", "c", "num", "den")
_RUN_KEYS = ("t_final", "r", "d", "record_every", "max_abs", "allow_nonminimum_phase")
_SWEEP_KEYS = ("parameter", "values", "n_threads", "chunk", "signals")
_TABLES = ("plant", "reference", "controller", "run", "objective", "basis", "sweep")


def _controller_keys(kind):
    return ("kind",) + _params.config_keys(kind)


@dataclass(frozen=True)
class Sweep:
    """A ``[sweep]`` table: one controller parameter over a list of values.

    Attributes
    ----------
    parameter : str
        A ``[controller]`` key (not ``kind``, ``dt`` or ``order``), or a key of the
        objective as ``"objective.W"`` (the config's ``[objective]`` with that field
        replaced).
    values : list
        The values, each as it would be written for that key.
    n_threads : int
        Worker threads for :func:`tmrac.simulate_many` (0: all hardware threads).
    chunk : int
        Cases per :func:`tmrac.simulate_many` call (progress is reported per chunk).
    signals : tuple of str
        Signals kept per case.
    """

    parameter: str
    values: list
    n_threads: int = 0
    chunk: int = 1
    signals: tuple = ("u", "e")


_FROM_CONFIG = object()  # "use the config's tube" (None already means classical)


@dataclass(frozen=True)
class Config:
    """A parsed run description; build controllers and run it with its methods.

    Attributes
    ----------
    source : str
        File name (or ``"<string>"``), for messages.
    plant : LinearPlant
    reference : ReferenceModel
    kind : {"state", "output"}
    params : dict
        Keyword arguments of the controller other than ``reference`` and ``tube``.
    tube : (lower, upper) or None
        The band, ``None`` for classical MRAC; each edge a float, or (several inputs) a
        tuple of floats, one per input.
    r, d : Signal
        Reference input and input disturbance.
    t_final : float
    record_every : int
    max_abs : float
    allow_nonminimum_phase : bool
    sweep : Sweep or None
    """

    source: str
    plant: LinearPlant
    reference: ReferenceModel
    kind: str
    params: dict
    tube: tuple | None
    r: Signal
    d: Signal
    t_final: float
    record_every: int = 1
    max_abs: float = math.inf
    allow_nonminimum_phase: bool = False
    sweep: Sweep | None = None
    _reader: _Reader | None = field(default=None, repr=False, compare=False)

    @property
    def dt(self) -> float:
        return float(self.params["dt"])

    @property
    def n_steps(self) -> int:
        """``round(t_final / dt)``, as :func:`tmrac.simulate` counts them."""
        return int(round(self.t_final / self.dt))

    def time(self) -> np.ndarray:
        """The grid ``t_k = k dt``, ``k = 0..n_steps-1``."""
        return np.arange(self.n_steps) * self.dt

    def controller(self, tube=_FROM_CONFIG, **overrides):
        """A new controller; ``tube`` (default the config's; ``None``: classical) and
        ``overrides`` replace config values."""
        kw = dict(self.params, **overrides)
        kw["tube"] = self.tube if tube is _FROM_CONFIG else tube
        cls = StateFeedbackTMRAC if self.kind == "state" else OutputFeedbackTMRAC
        return cls(self.reference, **kw)

    def simulate(self, ctrl=None, r=None, progress=None):
        """:func:`tmrac.simulate` of this config (``ctrl``/``r`` replace the config's;
        ``progress`` is passed on).

        Raises
        ------
        ConfigError
            For tmrac's InvalidParameterError (e.g. a non-minimum-phase plant for output
            feedback, or ``sign`` not matching it), with the key it names.
        SimulationError
            If the loop diverges or leaves ``max_abs``.
        """
        t = self.time()
        ctrl = self.controller() if ctrl is None else ctrl
        r = self.r.for_simulate(t) if r is None else r
        try:
            return simulate(
                self.plant,
                ctrl,
                r=r,
                t_final=self.t_final,
                d=self.d.for_simulate(t),
                record_every=self.record_every,
                max_abs=self.max_abs,
                allow_nonminimum_phase=self.allow_nonminimum_phase,
                progress=progress,
            )
        except InvalidParameterError as exc:
            raise self.invalid(exc) from exc

    def sweep_controllers(self):
        """One controller per ``sweep.values`` entry (the swept key replaced)."""
        if self.sweep is None:
            raise ValueError("this config has no [sweep] table")
        name, out = self.sweep.parameter, []
        for i, value in enumerate(self.sweep.values):
            try:
                if name == "tube":
                    out.append(self.controller(tube=value))
                elif name in _params.OBJECTIVE_BY_NAME:
                    objective = _params.objective_with(self.params.get("objective"), name, value)
                    out.append(self.controller(objective=objective))
                else:
                    out.append(self.controller(**{name: value}))
            except InvalidParameterError as exc:
                raise self._reader.error(("sweep", "values"), f"[{i}] = {value!r}: {exc}") from exc
        return out

    def error(self, key, message) -> ConfigError:
        """A ConfigError for the dotted ``key`` of this config, with its line when known."""
        path = tuple(key.split(".")) if key else ()
        return (
            self._reader.error(path, message)
            if self._reader
            else ConfigError(f"{key}: {message}" if key else message, key=key or None)
        )

    def invalid(self, exc):
        """The ConfigError for a tmrac InvalidParameterError raised while running this config."""
        return _invalid(self._reader, exc) if self._reader else ConfigError(str(exc))


def load_config(path) -> Config:
    """Read and check a TOML run description (see :func:`parse_config`).

    Raises
    ------
    ConfigError
        If the file cannot be read, is not TOML, or does not describe a run.
    """
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    return parse_config(text, source=str(path))


def parse_config(text, source="<string>") -> Config:
    """Parse a TOML run description.

    Parameters
    ----------
    text : str
        The TOML text.
    source : str
        Where it came from (kept as ``Config.source``).

    Returns
    -------
    Config

    Notes
    -----
    The tables and their keys:

    ``[plant]``
        ``A`` (matrix), ``b`` (vector), optional ``c`` (needed for output feedback) and
        ``x0``; or ``num``, ``den`` (transfer function, strictly proper, realised in
        controllable canonical form) and optional ``x0``. A lone number for ``A`` means a
        1 x 1 matrix, for a vector a one-entry vector. A plant with ``m`` inputs (SPEC §9,
        state feedback only) gives ``B`` (n x m, the true ``B Λ``) in place of ``b``.
    ``[reference]``
        ``A``, ``b`` and (for output feedback) ``c``; or ``num``, ``den``; with ``m``
        inputs ``A`` and ``B`` (n x m, ``B_r``).
    ``[controller]``
        ``kind`` ("state" or "output"), ``dt``, ``gamma_i`` (required); ``tube``
        (``[lower, upper]``; omitted or ``false``: classical MRAC), ``gamma_p``, ``gamma_c``,
        ``eps``, ``theta0``, ``theta_c0``, ``sign``, ``xr0``; ``Q`` and ``B`` (the known
        input matrix, default the reference's) for state feedback;
        ``lam`` (required for order > 1) and ``order`` (default the plant's) for output
        feedback. Gains are a number (that multiple of I) or a matrix. Defaults are those of
        :class:`tmrac.StateFeedbackTMRAC` / :class:`tmrac.OutputFeedbackTMRAC`. With ``m``
        inputs each tube edge, ``sign`` and ``u_max`` is a number or ``m`` numbers, and
        ``theta0`` an (n+m) x m matrix.
    ``[run]``
        ``t_final``, ``r`` (required); ``d`` (default 0); ``r`` and ``d`` are a number, an
        array of numbers (one per input, several inputs only) or a table
        ``{kind = "constant"|"step"|"square"|"sine", ...}`` (see :class:`Signal`);
        ``record_every`` (default 1), ``max_abs`` (default no limit),
        ``allow_nonminimum_phase`` (default false).
    ``[objective]`` (optional; SPEC §10)
        What ``u_c`` minimises, the fields of :class:`tmrac.Objective`: ``R``, ``R_rate``,
        ``W`` (a number, that multiple of I, or an m x m matrix), ``u_pref`` (a number, an
        array of ``m`` numbers, or ``"nearest_zero"``: the rule ``clamp(-r, band)``),
        ``u_bound`` (a number, ``inf`` for none). Omitted: ``Objective()``, the paper's
        ``u²``. The classical run of ``tmrac compare`` gets it too (it has no ``u_c``).
    ``[basis]`` (optional; SPEC §11, state feedback)
        The controller's basis ``phi(x)`` (:class:`tmrac.Basis`): ``constant``
        (bool), ``monomials`` (an array of ``[powers, abs_powers]`` pairs, ``n`` integers
        each), ``rbf`` (a table ``{centers = [[...], ...], sigmas = [...]}``). With it,
        ``[plant] W`` (``p`` numbers for one input, else a p x m matrix) makes the plant
        :class:`tmrac.NonlinearPlant` ``x' = A x + B (u + W^T phi(x))`` of the same basis.
    ``[sweep]`` (optional)
        ``parameter`` (a controller key, or an objective key as ``"objective.W"``),
        ``values`` (an array of values for it);
        ``n_threads`` (default 0: all), ``chunk`` (cases per batch, default about a tenth of
        them), ``signals`` (default ``["u", "e"]``).

    Raises
    ------
    ConfigError
        Naming the key and line: unknown keys (with the closest known key), missing fields,
        wrong types, and tmrac's own InvalidParameterError (wrong shapes, non-Hurwitz
        reference, ...).
    """
    if tomllib is None:
        raise ModuleNotFoundError(
            "reading TOML on Python < 3.11 needs the tomli package (pip install tomli)"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}") from exc
    rd = _Reader(_Lines(text))
    rd.check_keys((), data, _TABLES, "table")

    plant_t = rd.table(data, ("plant",))
    reference_t = rd.table(data, ("reference",))
    ctrl_t = rd.table(data, ("controller",))
    run_t = rd.table(data, ("run",))
    sweep_t = rd.table(data, ("sweep",), required=False)
    objective_t = rd.table(data, ("objective",), required=False)
    basis_t = rd.table(data, ("basis",), required=False)

    # The kind decides which controller keys exist, so it comes before the key check.
    kind = rd.string(
        ("controller", "kind"), rd.require(ctrl_t, ("controller",), "kind"), ["state", "output"]
    )
    other = "output" if kind == "state" else "state"
    for key in set(_controller_keys(other)) - set(_controller_keys(kind)):
        if key in ctrl_t:
            raise rd.error(("controller", key), f"only for kind = {other!r}, this is {kind!r}")
    rd.check_keys(("controller",), ctrl_t, _controller_keys(kind))
    rd.check_keys(("plant",), plant_t, _PLANT_KEYS)
    rd.check_keys(("reference",), reference_t, _REFERENCE_KEYS)
    rd.check_keys(("run",), run_t, _RUN_KEYS)
    if objective_t is not None:
        rd.check_keys(("objective",), objective_t, _params.objective_keys())
    if sweep_t is not None:
        rd.check_keys(("sweep",), sweep_t, _SWEEP_KEYS)
    basis = None
    if basis_t is not None:
        if kind != "state":
            raise rd.error(("basis",), f"only for kind = 'state', this is {kind!r}")
        rd.check_keys(("basis",), basis_t, _BASIS_KEYS)
        basis = _basis(rd, basis_t)

    plant = _model(rd, "plant", plant_t, kind, basis)
    reference = _model(rd, "reference", reference_t, kind)
    params, tube = _controller(rd, ctrl_t, kind, plant, reference)
    if basis is not None:
        params["basis"] = basis
    if objective_t is not None:
        params["objective"] = _objective(rd, objective_t)
    run = _run(rd, run_t, params["dt"])
    for key in ("r", "d"):
        width = run[key].inputs
        if width is not None and width != plant.inputs:
            raise rd.error(
                ("run", key),
                f"has {width} entries per step but the plant has {plant.inputs} input(s)"
                + (": give a number" if plant.inputs == 1 else ""),
            )
    sweep = _sweep(rd, sweep_t, kind) if sweep_t is not None else None
    if sweep is not None and "record_every" in run:
        # simulate_many keeps every step; silently ignoring the key would mislead.
        raise rd.error(
            ("run", "record_every"), "not used by a [sweep] (simulate_many keeps every step)"
        )
    cfg = Config(
        source=source,
        plant=plant,
        reference=reference,
        kind=kind,
        params=params,
        tube=tube,
        sweep=sweep,
        _reader=rd,
        **run,
    )
    # Build the controller(s) once now, so bad gains are reported before anything runs.
    try:
        cfg.controller()
    except InvalidParameterError as exc:
        raise _invalid(rd, exc, "controller", _controller_keys(kind)) from exc
    if sweep is not None:
        cfg.sweep_controllers()
    return cfg


def _basis(rd, t):
    """The ``[basis]`` table as a :class:`tmrac.Basis` (SPEC §11)."""
    from .basis import Basis

    constant = rd.boolean(("basis", "constant"), t["constant"]) if "constant" in t else False
    monomials = []
    for k, term in enumerate(t.get("monomials", [])):
        if not (isinstance(term, list) and len(term) == 2):
            raise rd.error(
                ("basis", "monomials"), f"[{k}]: expected [powers, abs_powers], got {term!r}"
            )
        monomials.append(term)
    rbf = None
    if "rbf" in t:
        table = rd.table(t, ("basis", "rbf"))
        rd.check_keys(("basis", "rbf"), table, ("centers", "sigmas"))
        rbf = (
            rd.matrix(("basis", "rbf", "centers"), rd.require(table, ("basis", "rbf"), "centers")),
            rd.vector(("basis", "rbf", "sigmas"), rd.require(table, ("basis", "rbf"), "sigmas")),
        )
    try:
        return Basis(constant=constant, monomials=monomials, rbf=rbf)
    except InvalidParameterError as exc:  # "basis.monomials[0] powers" -> basis.monomials
        key = exc.parameter.split(".")[1].split("[")[0].split()[0] if "." in exc.parameter else ""
        if key in _BASIS_KEYS:
            detail = exc.parameter[len(f"basis.{key}") :].strip()
            reason = f"{detail}: {exc.reason}" if detail else exc.reason
            raise rd.error(("basis", key), reason) from exc
        raise rd.error(("basis",), str(exc)) from exc


def _model(rd, section, table, kind, basis=None):
    """The plant or the reference model, from state space or a transfer function; a plant
    with ``W`` is nonlinear, ``W^T phi(x)`` of the config's basis (SPEC §11)."""
    path = (section,)
    if section == "plant" and "W" in table:
        if basis is None:
            raise rd.error(path + ("W",), "a nonlinear plant W^T phi(x) needs a [basis] table")
        if "num" in table or "den" in table or "c" in table:
            key = next(k for k in ("num", "den", "c") if k in table)
            raise rd.error(path + (key,), "not used by a nonlinear plant (A, b or B, W, x0)")
    tf, ss = "num" in table or "den" in table, any(k in table for k in ("A", "b", "B"))
    if tf and ss:
        key = "num" if "num" in table else "den"
        raise rd.error(
            path + (key,),
            "give either A, b (state space) or num, den (transfer function), not both",
        )
    if not tf and not ss:  # report A as missing, with the alternative
        rd.require(table, path, "A", "give A, b (state space) or num, den (transfer function)")
    names = _PLANT_KEYS if section == "plant" else _REFERENCE_KEYS
    try:
        if tf:
            if "c" in table:
                raise rd.error(
                    path + ("c",), "not used with num, den (the transfer function gives the output)"
                )
            num = rd.vector(path + ("num",), rd.require(table, path, "num"))
            den = rd.vector(path + ("den",), rd.require(table, path, "den"))
            if section == "plant":
                x0 = rd.vector(path + ("x0",), table["x0"]) if "x0" in table else None
                return LinearPlant.from_transfer_function(num, den, x0=x0)
            return ReferenceModel.from_transfer_function(num, den)
        A = rd.matrix(path + ("A",), rd.require(table, path, "A"))
        b = B = None
        if "B" in table:  # m inputs (SPEC §9)
            if "b" in table:
                raise rd.error(path + ("B",), "give b (one input) or B (several inputs), not both")
            B = rd.matrix(path + ("B",), table["B"])
        else:
            b = rd.vector(
                path + ("b",),
                rd.require(table, path, "b", "give b (one input) or B (several inputs)"),
            )
        if kind == "output":
            rd.require(
                table, path, "c", f"output feedback needs the {section} output c (or give num, den)"
            )
        c = rd.vector(path + ("c",), table["c"]) if "c" in table else None
        if section == "plant":
            x0 = rd.vector(path + ("x0",), table["x0"]) if "x0" in table else None
            if "W" in table:
                from .models import NonlinearPlant

                W = (
                    rd.matrix(path + ("W",), table["W"])
                    if isinstance(table["W"], list) and any(isinstance(v, list) for v in table["W"])
                    else rd.vector(path + ("W",), table["W"])
                )
                return NonlinearPlant(A=A, B=B if B is not None else b, basis=basis, W=W, x0=x0)
            return LinearPlant(A, b, x0=x0, c=c, B=B)
        return ReferenceModel(A, b, c, B=B)
    except InvalidParameterError as exc:
        # tmrac names the reference model's A, b, c as A_r, b_r, c_r; those map back too.
        raise _invalid(rd, exc, section, names) from exc


def _value(rd, path, p, value):
    """A [controller] or [sweep] value of parameter ``p``, read as its kind says."""
    read = {
        "float": rd.number,
        "gain": rd.gain,
        "vector": rd.vector,
        "matrix": rd.matrix,
        "tube": rd.tube,
        "int": rd.integer,
        "bool": rd.boolean,
        "pref": lambda path, v: _pref(rd, path, v),
    }[p.kind]
    if p.per_input and isinstance(value, list):  # one per input (SPEC §9)
        if not value:
            raise rd.error(path, "expected a number or a non-empty array (one per input)")
        return [read(path, v) for v in value]
    return read(path, value)


def _pref(rd, path, value):
    """``u_pref``: a number, an array of numbers (one per input) or the rule
    ``"nearest_zero"``."""
    from .objective import NEAREST_ZERO

    if isinstance(value, str):
        return rd.string(path, value, [NEAREST_ZERO])
    if _is_number(value):
        return float(value)
    if isinstance(value, list) and value and all(map(_is_number, value)):
        return [float(v) for v in value]
    raise rd.error(
        path,
        f'expected a number, an array of numbers or "{NEAREST_ZERO}", got {_type_name(value)}',
    )


def _objective(rd, t):
    """The ``[objective]`` table as a :class:`tmrac.Objective` (SPEC §10)."""
    from .objective import Objective

    kw = {}
    for key in _params.objective_keys():
        if key in t:
            p = _params.OBJECTIVE_BY_NAME[f"objective.{key}"]
            kw[key] = _value(rd, ("objective", key), p, t[key])
    try:
        return Objective(**kw)
    except InvalidParameterError as exc:
        raise _invalid(rd, exc) from exc


def _controller(rd, t, kind, plant, reference):
    path = ("controller",)
    p = {}
    for param in _params.params(kind):
        key = param.name
        if not param.in_config or key in ("tube", "order", "lam"):
            continue
        if param.default is _params.REQUIRED:
            p[key] = _value(rd, path + (key,), param, rd.require(t, path, key))
        elif key in t:
            p[key] = _value(rd, path + (key,), param, t[key])
    tube = rd.tube(path + ("tube",), t["tube"]) if "tube" in t else None
    if kind == "state":
        if reference.order != plant.order:
            raise rd.error(
                ("reference",),
                f"has order {reference.order}, the plant "
                f"{plant.order}: state feedback needs them equal",
            )
        if reference.inputs != plant.inputs:
            raise rd.error(
                ("plant", "B" if plant.inputs > 1 else "b"),
                f"has {plant.inputs} input(s), the reference model {reference.inputs}: "
                "they need the same number",
            )
    else:
        order = plant.order
        if "order" in t:
            order = rd.integer(path + ("order",), t["order"])
            if order != plant.order:
                raise rd.error(
                    path + ("order",), f"is {order} but the plant has order {plant.order}"
                )
        p["order"] = order
        if "lam" in t:
            p["lam"] = rd.vector(path + ("lam",), t["lam"])
        elif order > 1:
            rd.require(t, path, "lam", f"the filter polynomial of degree {order - 1}")
        else:
            p["lam"] = None
    return p, tube


def _run(rd, t, dt):
    path = ("run",)
    t_final = rd.number(path + ("t_final",), rd.require(t, path, "t_final"))
    if not (math.isfinite(t_final) and t_final > 0):
        raise rd.error(path + ("t_final",), f"must be finite and > 0, got {t_final}")
    if math.isfinite(dt) and dt > 0 and round(t_final / dt) < 1:
        raise rd.error(path + ("t_final",), f"{t_final} is shorter than one step dt = {dt}")
    out = {
        "t_final": t_final,
        "r": _signal(rd, path + ("r",), rd.require(t, path, "r")),
        "d": _signal(rd, path + ("d",), t["d"]) if "d" in t else Signal("constant", {"value": 0.0}),
    }
    if "record_every" in t:
        out["record_every"] = rd.integer(path + ("record_every",), t["record_every"])
        if out["record_every"] < 1:
            raise rd.error(path + ("record_every",), f"must be >= 1, got {out['record_every']}")
    if "max_abs" in t:
        out["max_abs"] = rd.number(path + ("max_abs",), t["max_abs"])
        if not out["max_abs"] > 0:
            raise rd.error(
                path + ("max_abs",), f"must be > 0 (inf for no limit), got {out['max_abs']}"
            )
    if "allow_nonminimum_phase" in t:
        out["allow_nonminimum_phase"] = rd.boolean(
            path + ("allow_nonminimum_phase",), t["allow_nonminimum_phase"]
        )
    return out


def _sweep(rd, t, kind):
    path = ("sweep",)
    name = rd.require(t, path, "parameter")
    if not isinstance(name, str):
        raise rd.error(path + ("parameter",), f"expected a string, got {_type_name(name)}")
    name = name.removeprefix("controller.")
    keys = _params.sweep_keys(kind)
    if name not in keys:
        close = difflib.get_close_matches(name, keys, n=1)
        raise rd.error(
            path + ("parameter",),
            f"{name!r} is not a sweepable key (one of {', '.join(keys)})",
            repr(close[0]) if close else None,
        )
    values = rd.require(t, path, "values")
    if not isinstance(values, list) or not values:
        raise rd.error(path + ("values",), f"expected a non-empty array, got {values!r}")
    values = [_value(rd, path + ("values",), _params.sweep_param(name), v) for v in values]
    n_threads = rd.integer(path + ("n_threads",), t.get("n_threads", 0))
    if n_threads < 0:
        raise rd.error(path + ("n_threads",), f"must be >= 0, got {n_threads}")
    chunk = rd.integer(path + ("chunk",), t.get("chunk", max(1, math.ceil(len(values) / 10))))
    if chunk < 1:
        raise rd.error(path + ("chunk",), f"must be >= 1, got {chunk}")
    signals = t.get("signals", ["u", "e"])
    if not (isinstance(signals, list) and all(isinstance(s, str) for s in signals)):
        raise rd.error(path + ("signals",), f"expected an array of signal names, got {signals!r}")
    return Sweep(
        parameter=name, values=values, n_threads=n_threads, chunk=chunk, signals=tuple(signals)
    )
