r"""The controllers' parameters, each declared once.

From :data:`PARAMS` come the controllers' signatures and the keyword checks (``signature``),
the conversion into the C++ parameter structs (``core_parameters``), the TOML reader's keys
and types (``config_keys``, ``Param.kind``), the sweepable keys (``sweepable``) and the
docstrings' parameter sections (``docs``).

Python converts each value and checks its shape, with the parameter's name; the C++ core
judges the values (signs of gains, SPD, Hurwitz, ranges, ``sign`` = ±1, ...).
"""

from __future__ import annotations

import difflib
import inspect
from dataclasses import dataclass

import numpy as np

from . import _arrays, _core
from ._errors import InvalidParameterError

REQUIRED = inspect.Parameter.empty


@dataclass(frozen=True)
class Param:
    """One controller parameter.

    ``kind`` says how a value is converted (and read from TOML): ``float``, ``gain`` (a
    number times I, or a matrix), ``vector``, ``matrix``, ``tube``, ``int``, ``bool``, ``box``.
    ``size`` is the shape a gain or vector must have: ``n`` (the order), ``m`` (the
    regressor size), ``nr`` (the reference model's order) or ``""`` (the core judges it).
    ``field`` is the attribute of ``_core.*Parameters`` it fills (dotted for nested; a
    tuple for one value given as two; ``None`` for none). ``kinds`` the controllers that
    take it. ``doc`` the numpydoc entry: its type, then the description. ``per_input``: with
    ``m`` inputs the value may be one number per input (TOML: an array of numbers).
    """

    name: str
    kind: str
    doc: str
    default: object = REQUIRED
    size: str = ""
    field: object = "="
    kinds: tuple = ("state", "output")
    sweepable: bool = False
    in_config: bool = True
    keyword_only: bool = False
    expect: str = ""  # for int: what the message says is expected
    per_input: bool = False  # a TOML value may also be an array: one entry per input (SPEC §9)

    @property
    def target(self):
        return self.name if self.field == "=" else self.field


def _robust(name, kind, doc, default, **kw):
    return Param(name, kind, doc, default, keyword_only=True, **kw)


PARAMS = (
    Param(
        "order",
        "int",
        r"""int
    ``n``, the degree of the plant's denominator.""",
        field=None,
        kinds=("output",),
        expect="must be an integer >= 1",
    ),
    Param(
        "lam",
        "vector",
        r"""array_like, shape (n,)
    :math:`\lambda(s)`, monic Hurwitz of degree ``n - 1`` (highest power first);
    ``None`` or ``[1]`` for ``n = 1`` (no filters).""",
        kinds=("output",),
        sweepable=True,
    ),
    Param(
        "dt",
        "float",
        r"""float
    Controller step :math:`h` [s], > 0.""",
    ),
    Param(
        "tube",
        "tube",
        r"""(float, float) or None
    Band :math:`[u_c^-, u_c^+]`. ``None`` gives classical MRAC
    (:math:`u_c \equiv 0`, :math:`\theta_c` unused). With ``m`` inputs each edge is a
    number (every input) or ``m`` numbers: one band per input.""",
        sweepable=True,
    ),
    Param(
        "gamma_i",
        "gain",
        r"""float or array_like, shape (n+1, n+1)
    Integral gain :math:`\Gamma_I = \Gamma_I^T > 0`; a scalar means a multiple of I.""",
        size="m",
        sweepable=True,
    ),
    Param(
        "gamma_p",
        "gain",
        r"""float or array_like, shape (n+1, n+1)
    Proportional gain :math:`\Gamma_p = \Gamma_p^T \ge 0`; default 0.""",
        0.0,
        size="m",
        sweepable=True,
    ),
    Param(
        "gamma_c",
        "float",
        r"""float
    :math:`\theta_c` adaptation gain, > 0; default 1.""",
        1.0,
        sweepable=True,
    ),
    Param(
        "eps",
        "float",
        r"""float
    Lower bound :math:`\epsilon` on :math:`|\theta_r^*|`, > 0; default 0.5.""",
        0.5,
        sweepable=True,
    ),
    Param(
        "Q",
        "gain",
        r"""float or array_like, shape (n, n)
    Lyapunov weight :math:`Q = Q^T > 0` in :math:`A_r^T P + P A_r + Q = 0`; default I.""",
        None,
        size="n",
        kinds=("state",),
        sweepable=True,
    ),
    Param(
        "B",
        "matrix",
        r"""array_like, shape (n, m), optional
    The known input matrix :math:`B` of a plant with ``m`` inputs, :math:`\dot x = Ax +
    B\Lambda(u + d)` (SPEC §9), of full column rank with :math:`B_r` in its range; default
    :math:`B_r`. With ``m = 1`` and ``B`` equal to :math:`b_r` (or not given) the controller is
    the paper's.""",
        None,
        field=None,
        kinds=("state",),
    ),
    Param(
        "theta0",
        "vector",
        r"""array_like, shape (n+1,), optional
    Initial integral state :math:`\theta_I(0)`; default 0.""",
        None,
        size="m",
        sweepable=True,
    ),
    Param(
        "theta_c0",
        "float",
        r"""float
    Initial :math:`\theta_c`, default 0, clipped into :math:`s(1+\theta_c) \ge \epsilon`
    (SPEC §5); the value used is ``theta_c_state`` after construction.""",
        0.0,
        sweepable=True,
    ),
    Param(
        "sign",
        "int",
        r"""{+1, -1}
    :math:`s = \mathrm{sign}(\theta_r^*)` (output feedback: :math:`\mathrm{sign}(k_p / k_r)`);
    default +1. With ``m`` inputs: one sign or ``m`` (the diagonal of :math:`S_\Lambda`).""",
        1,
        sweepable=True,
        expect="must be +1 or -1",
        per_input=True,
    ),
    Param(
        "xr0",
        "vector",
        r"""array_like, shape (n,), optional
    Initial reference state; default 0.""",
        None,
        size="nr",
        sweepable=True,
    ),
    Param(
        "strict",
        "bool",
        r"""bool
    If true, :meth:`step` raises :class:`BadSampleError` for a sample it rejects
    (non-finite input or output) instead of only setting ``status``; the state is
    untouched either way. Default false: the real-time call never raises.""",
        False,
        field=None,
        in_config=False,
    ),
    Param(
        "basis",
        "basis",
        r"""Basis, optional
    Basis functions :math:`\phi(x)` of matched nonlinear uncertainty (SPEC §11): the
    regressor becomes :math:`\omega = [x; \phi(x); r]` (gains and ``theta0`` of size
    ``n + p + m``). Default none (the linear controller).""",
        None,
        field=None,
        kinds=("state",),
        in_config=False,
        keyword_only=True,
    ),
    Param(
        "objective",
        "objective",
        r"""Objective, optional
    What :math:`u_c` minimises over the band (SPEC §10): effort, rate and preference
    weights, an amplitude bound; default ``Objective()``, the paper's :math:`u^2`.""",
        None,
        in_config=False,
        keyword_only=True,
    ),
    _robust(
        "parametrization",
        "int",
        r"""{1, 2}
    1 (default): :math:`u_c` in the regressor through :math:`\theta_c` (Theorems 1, 2).
    2: :math:`u_c` treated as a bounded disturbance (Section 4.8 (ii)): no
    :math:`\theta_c`, no projection, :math:`u_a = \theta^T\omega`,
    :math:`u_c = \mathrm{clamp}(-u_a, u_c^-, u_c^+)`.""",
        1,
        expect="must be 1 or 2",
    ),
    _robust(
        "sigma",
        "float",
        r"""float
    Fixed :math:`\sigma`-modification: :math:`-\sigma\Gamma_I\theta_I` in
    :math:`\dot\theta_I`; default 0 (off).""",
        0.0,
        field="robust.sigma",
    ),
    _robust(
        "sigma0",
        "float",
        r"""float
    Switching :math:`\sigma`: leakage 0 while :math:`|\theta_I| \le M_0`, rising linearly to
    :math:`\sigma_0` at :math:`2M_0`, :math:`\sigma_0` beyond; ``sigma0 = 0`` is off.""",
        0.0,
        field="robust.sigma0",
    ),
    _robust(
        "M0",
        "float",
        r"""float
    The threshold :math:`M_0` of switching :math:`\sigma`.""",
        0.0,
        field="robust.M0",
    ),
    _robust(
        "nu",
        "float",
        r"""float
    e-modification: leakage :math:`\nu|S|` (``|e|`` for output feedback); default 0.""",
        0.0,
        field="robust.nu",
    ),
    _robust(
        "dead_zone",
        "float",
        r"""float
    :math:`g_0 \ge 0`: the adaptation (both :math:`\theta_I` and :math:`\theta_c`) sees
    :math:`S \mp g_0` outside :math:`|S| \le g_0` and 0 inside; default 0.""",
        0.0,
        field="robust.dead_zone",
    ),
    _robust(
        "theta_max",
        "float",
        r"""float
    Projection of :math:`\theta_I` onto the ball :math:`|\theta_I| \le M` after each
    update; default ``inf`` (off). ``theta0`` must lie inside.""",
        np.inf,
        field="robust.ball_radius",
    ),
    _robust(
        "theta_box",
        "box",
        r"""(lower, upper), optional
    Projection of :math:`\theta_I` onto a box (component-wise clip), arrays of size m.""",
        None,
        size="m",
        field=("robust.box_lower", "robust.box_upper"),
        in_config=False,
    ),
    _robust(
        "u_max",
        "float",
        r"""float
    Actuator limit: the returned ``u`` is clipped to :math:`|u| \le u_{max}`; default inf.
    ``u_command`` holds the value before the limit. With ``hedge``, a command beyond the
    limit by more than ``50 u_max`` sets ``status`` to ``StepStatus.control_lost``.""",
        np.inf,
        per_input=True,
    ),
    _robust(
        "hedge",
        "bool",
        r"""bool
    With a finite ``u_max``: add :math:`(u - u_{command})/\hat\theta_r` to the reference
    model's input, so the tracking error the adaptation sees excludes what the actuator
    could not deliver (pseudo-control hedging). :math:`\hat\theta_r = 1 + \theta_c` when
    :math:`\theta_c` is adapted, else the r-gain clipped to :math:`s\hat\theta_r \ge
    \epsilon`; the deficit :math:`u - u_{command}` it uses is bounded by ``50 u_max``, so
    the reference model stays bounded when the plant runs away. Default true.""",
        True,
    ),
)
BY_NAME = {p.name: p for p in PARAMS}


def params(kind):
    """The parameters of a ``"state"`` or ``"output"`` controller, in signature order."""
    return [p for p in PARAMS if kind in p.kinds]


def signature(kind):
    """The controller's ``__init__`` signature: ``self, reference``, then :func:`params`."""
    P = inspect.Parameter
    out = [P("self", P.POSITIONAL_OR_KEYWORD), P("reference", P.POSITIONAL_OR_KEYWORD)]
    for p in params(kind):
        out.append(
            P(
                p.name,
                P.KEYWORD_ONLY if p.keyword_only else P.POSITIONAL_OR_KEYWORD,
                default=p.default,
            )
        )
    return inspect.Signature(out)


def bind(kind, args, kwargs):
    """Every parameter's value (defaults filled in) for a call ``__init__(*args, **kwargs)``;
    a TypeError for a missing or unknown argument, as for any Python function (an unknown
    keyword first, with the nearest known one)."""
    sig = signature(kind)
    unknown = [k for k in kwargs if k not in sig.parameters or k == "self"]
    if unknown:
        known = [k for k in sig.parameters if k != "self"]
        close = difflib.get_close_matches(unknown[0], known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise TypeError(f"unexpected keyword argument {unknown[0]!r}{hint}")
    bound = sig.bind(None, *args, **kwargs)
    bound.apply_defaults()
    out = dict(bound.arguments)
    del out["self"]
    if out.get("tube", ()) is None:
        check_classical_objective(out.get("objective"))
    return out


def check_classical_objective(objective):
    """The terms of an objective that choose u_c (R_rate, W, u_pref, u_bound) would be
    ignored without a tube: refuse them (R alone weighs u, harmless)."""
    from .objective import Objective

    default = Objective()
    choosing = ("R_rate", "W", "u_pref", "u_bound")
    if objective is not None and any(
        not np.array_equal(getattr(objective, k), getattr(default, k)) for k in choosing
    ):
        raise InvalidParameterError(
            "objective",
            "a classical controller (tube=None) has no u_c to choose: give a tube, or no objective",
        )


def config_keys(kind):
    """The TOML ``[controller]`` keys of a controller kind (besides ``kind`` itself)."""
    return tuple(p.name for p in params(kind) if p.in_config)


def sweepable(kind):
    """The ``[controller]`` keys a ``[sweep]`` may vary (not dt or order: one per batch)."""
    return tuple(p.name for p in params(kind) if p.sweepable)


# --- conversion ---------------------------------------------------------------------------------


def tube(value, name="tube"):
    """``None``, or ``(lower, upper)`` as floats."""
    if value is None:
        return None
    if isinstance(value, (str, bytes)):
        raise _arrays.InvalidParameterTypeError(
            name, f"expected (lower, upper) or None, got {value!r}"
        )
    try:
        lower, upper = value
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(
            name, f"expected (lower, upper) or None, got {value!r}"
        ) from exc
    return (_arrays.scalar(name, lower), _arrays.scalar(name, upper))


def integer(name, value, expect, floats=True):
    """``value`` as an int if it is an integral number (not a bool; a float only if
    ``floats``)."""
    types = (int, np.integer) + ((float, np.floating) if floats else ())
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, types)
        or not float(value).is_integer()
    ):
        raise InvalidParameterError(name, f"{expect}, got {value!r}")
    return int(value)


def flag(name, value):
    """A True/False argument (not a truthy string or number)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidParameterError(name, f"must be True or False, got {value!r}")
    return bool(value)


def convert(p, value, sizes):
    """``value`` of parameter ``p`` converted for the core; ``sizes`` maps n, m, nr."""
    size = sizes.get(p.size)
    if p.kind == "float":
        return _arrays.scalar(p.name, value)
    if p.kind == "gain":
        return np.zeros((0, 0)) if value is None else _arrays.gain(p.name, value, size)
    if p.kind == "vector":
        return np.zeros(0) if value is None else _arrays.vector(p.name, value, size)
    if p.kind == "tube":
        return tube(value, p.name)
    if p.kind == "int":
        return integer(p.name, value, p.expect)
    if p.kind == "objective":
        return _objective(value)._scalar()
    if p.kind == "bool":
        return flag(p.name, value)
    if value is None:  # box
        return np.zeros(0), np.zeros(0)
    try:
        lower, upper = value
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(p.name, "expected (lower, upper)") from exc
    return (
        _box_corner(f"{p.name} lower", lower, size),
        _box_corner(f"{p.name} upper", upper, size),
    )


def _objective(value):
    from .objective import Objective

    if value is None:
        return Objective()
    if not isinstance(value, Objective):
        raise _arrays.InvalidParameterTypeError(
            "objective", f"expected a tmrac.Objective, got {type(value).__name__}"
        )
    return value


def _box_corner(name, value, size):
    """A box corner: a number (every entry) or ``size`` entries."""
    arr = _arrays._float_array(name, value)
    if arr.ndim == 0:
        return np.full(size, float(arr))
    return _arrays.vector(name, arr, size)


def core_parameters(kind, values, **sizes):
    """The ``_core.StateFeedbackParameters`` / ``OutputFeedbackParameters`` for ``values``
    (by parameter name, as :func:`bind` gives them)."""
    out = (_core.StateFeedbackParameters if kind == "state" else _core.OutputFeedbackParameters)()
    for p in params(kind):
        if p.target is None:
            continue
        value = convert(p, values[p.name], sizes)
        for target, v in zip(
            *((p.target, value) if isinstance(p.target, tuple) else ((p.target,), (value,)))
        ):
            obj, _, attr = target.rpartition(".")
            setattr(getattr(out, obj) if obj else out, attr, v)
    return out


# --- docstrings ---------------------------------------------------------------------------------


def docs(names, indent="    "):
    """The numpydoc entries of the parameters ``names``, indented for a class docstring."""
    lines = []
    for name in names:
        p = BY_NAME[name]
        kind_, _, text = p.doc.partition("\n")
        lines.append(f"{indent}{name} : {kind_}")
        lines += [indent + ln for ln in text.splitlines()]
    return "\n".join(lines)


# --- several inputs (SPEC §9) ---------------------------------------------------------------


def _per_input(name, value, m, kind=float):
    """A number (every input) or ``m`` of them, as an (m,) array."""
    if kind is int:
        arr = np.asarray(value) if not np.isscalar(value) else None
        if arr is None or arr.ndim == 0:
            return np.full(
                m, integer(name, value if arr is None else arr.item(), BY_NAME[name].expect)
            )
        if arr.shape != (m,):
            raise InvalidParameterError(name, f"expected 1 or {m} entries, got shape {arr.shape}")
        return np.array([integer(name, v.item(), BY_NAME[name].expect) for v in arr])
    arr = _arrays._float_array(name, value)
    if arr.ndim == 0:
        return np.full(m, float(arr))
    return _arrays.vector(name, arr, m)


def _gains_matrix(name, value, rows, m):
    """A number (every entry) or a (rows, m) matrix; for m = 1 also a (rows,) vector."""
    arr = _arrays._float_array(name, value)
    if arr.ndim == 0:
        return np.full((rows, m), float(arr))
    if m == 1 and arr.ndim == 1:
        arr = arr[:, None]
    if arr.shape != (rows, m):
        raise InvalidParameterError(name, f"expected shape ({rows}, {m}), got {arr.shape}")
    return np.array(arr, dtype=float, order="F")


def mimo_parameters(values, n, m, p=0):
    """The ``_core.MimoParameters`` for a state-feedback controller with m inputs and p
    basis functions."""
    out = _core.MimoParameters()
    nr = n + p + m
    sizes = {"n": n, "m": nr, "nr": n}
    for name in ("dt", "gamma_i", "gamma_p", "gamma_c", "eps", "Q", "xr0", "parametrization"):
        setattr(out, name, convert(BY_NAME[name], values[name], sizes))
    for name in ("sigma", "sigma0", "M0", "nu", "dead_zone", "theta_max"):
        setattr(
            out.robust,
            BY_NAME[name].field.split(".")[1],
            convert(BY_NAME[name], values[name], sizes),
        )
    band = values["tube"]
    out.tube = band is not None
    if band is not None:
        if isinstance(band, (str, bytes)):
            raise _arrays.InvalidParameterTypeError(
                "tube", f"expected (lower, upper), got {band!r}"
            )
        try:
            lower, upper = band
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError(
                "tube", f"expected (lower, upper) or None, got {band!r}"
            ) from exc
        out.lower = _per_input("tube", lower, m)
        out.upper = _per_input("tube", upper, m)
    out.sign = _per_input("sign", values["sign"], m, int).astype(np.int32)
    if values["theta0"] is not None:
        out.theta0 = _gains_matrix("theta0", values["theta0"], nr, m)
    theta_c0 = _arrays.scalar("theta_c0", values["theta_c0"])
    if theta_c0 != 0.0:
        raise InvalidParameterError(
            "theta_c0", f"several inputs start from Θ_c = 0 (SPEC §9), got {theta_c0}"
        )
    box = values["theta_box"]
    if box is not None:
        try:
            lo, hi = box
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError("theta_box", "expected (lower, upper)") from exc
        out.box_lower = _gains_matrix("theta_box lower", lo, nr, m)
        out.box_upper = _gains_matrix("theta_box upper", hi, nr, m)
    out.u_max = _per_input("u_max", values["u_max"], m)
    out.hedge = convert(BY_NAME["hedge"], values["hedge"], sizes)
    out.R, out.objective = _objective(values["objective"])._mimo(m)
    if values["B"] is not None:
        B = _arrays._float_array("B", values["B"])
        B = B[:, None] if B.ndim == 1 else B
        if B.shape != (n, m):
            raise InvalidParameterError("B", f"expected shape ({n}, {m}), got {B.shape}")
        out.B = B
    return out


# --- the objective (SPEC §10): a config's [objective] table, sweepable as "objective.KEY" -------

OBJECTIVE_PARAMS = (
    Param(
        "objective.R",
        "gain",
        r"""float or array_like, shape (m, m)
    Effort weight :math:`R > 0`; default 1.""",
        1.0,
        field=None,
        sweepable=True,
        in_config=False,
    ),
    Param(
        "objective.R_rate",
        "gain",
        r"""float or array_like, shape (m, m)
    Weight :math:`R_\Delta \ge 0` on :math:`u - u_{prev}`; default 0.""",
        0.0,
        field=None,
        sweepable=True,
        in_config=False,
    ),
    Param(
        "objective.W",
        "gain",
        r"""float or array_like, shape (m, m)
    Weight :math:`W \ge 0` pulling :math:`u_c` toward ``u_pref``; default 0.""",
        0.0,
        field=None,
        sweepable=True,
        in_config=False,
    ),
    Param(
        "objective.u_pref",
        "pref",
        r"""float, array_like (m,) or "nearest_zero"
    The preferred :math:`u_c`, or the rule :math:`\mathrm{clamp}(-r, u_c^-, u_c^+)`;
    default 0.""",
        0.0,
        field=None,
        sweepable=True,
        in_config=False,
    ),
    Param(
        "objective.u_bound",
        "float",
        r"""float
    One input: keep :math:`|u| \le u_{bound}` where the band allows; default inf.""",
        np.inf,
        field=None,
        sweepable=True,
        in_config=False,
    ),
)
OBJECTIVE_BY_NAME = {p.name: p for p in OBJECTIVE_PARAMS}


def objective_keys():
    """The keys of a config's ``[objective]`` table: ``R``, ``R_rate``, ``W``, ``u_pref``,
    ``u_bound`` (the fields of :class:`tmrac.Objective`)."""
    return tuple(p.name.partition(".")[2] for p in OBJECTIVE_PARAMS)


def sweep_keys(kind):
    """What a ``[sweep]`` may vary: the controller's :func:`sweepable` keys, then the
    objective's as ``"objective.W"`` etc."""
    return sweepable(kind) + tuple(p.name for p in OBJECTIVE_PARAMS if p.sweepable)


def sweep_param(name):
    """The :class:`Param` of a :func:`sweep_keys` entry."""
    return OBJECTIVE_BY_NAME[name] if name in OBJECTIVE_BY_NAME else BY_NAME[name]


def objective_with(objective, name, value):
    """``objective`` (a :class:`tmrac.Objective` or None: the default) with the field of the
    sweep key ``name`` (``"objective.W"``, ...) replaced by ``value``."""
    import dataclasses

    base = _objective(objective)
    field = name.partition(".")[2]
    if name not in OBJECTIVE_BY_NAME:
        raise InvalidParameterError(name, "not a field of the objective")
    return dataclasses.replace(base, **{field: value})
