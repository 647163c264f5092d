"""The controllers: thin subclasses of the C++ core that coerce and check arguments."""

from __future__ import annotations

import re
import textwrap

import numpy as np

from . import _arrays, _core, _params
from ._core import StepStatus
from ._errors import InvalidParameterError
from .models import ReferenceModel, coerce_reference

# The statuses of a step that refused its sample (control_lost: the sample was used).
_REJECTED = (StepStatus.invalid_input, StepStatus.invalid_output)

STATE_FORMAT = "tmrac.controller_state"
STATE_VERSION = 1
_STATE_KEYS = {
    "format",
    "version",
    "controller",
    "order",
    "xr",
    "theta_i",
    "theta_c",
    "x1",
    "x2",
    "u",
    "tube",
}


def _is(value, expected):
    """``value == expected`` for a str or int field of a saved state, False for anything
    else (an array there would make ``==`` elementwise)."""
    if isinstance(expected, str):
        return isinstance(value, str) and value == expected
    return (
        isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value == expected
    )


def _article(word):
    return "an" if str(word)[:1].lower() in "aeiou" else "a"


class BadSampleError(ValueError):
    """Raised by ``step`` of a ``strict=True`` controller for a sample it could not use."""


def _rebuild(cls, config, state):
    ctrl = cls(**config)
    ctrl.set_state(state)
    return ctrl


class _Controller:
    """Band, status, strict mode, state persistence and pickling, shared by the controllers."""

    def _refuse_second_init(self):
        # The C++ core was built by the first __init__; a second would leave it and this
        # object's configuration (pickle, strict) disagreeing.
        if getattr(self, "_config", None) is not None:
            raise TypeError(f"{type(self).__name__} is already initialised; build a new one")

    def _finish_init(self, reference, config):
        self.reference = reference
        strict = _params.flag("strict", config["strict"])
        self._config = dict(config, reference=reference, strict=strict)
        if strict:
            # An instance attribute, so non-strict controllers keep the direct C++ call.
            core_step = super().step

            def step(*args, **kwargs):
                u = core_step(*args, **kwargs)
                if self.status in _REJECTED:
                    raise BadSampleError(
                        f"step: sample rejected ({self.status.name}); state left untouched"
                    )
                return u

            step.__doc__ = core_step.__doc__
            self.step = step

    @property
    def strict(self) -> bool:
        """Whether ``step`` raises :class:`BadSampleError` instead of only setting ``status``."""
        return self._config["strict"]

    def get_state(self) -> dict:
        """The adapted state as a plain dict of numpy arrays and floats (versioned).

        ``set_state`` of a controller built with the same parameters continues bit for
        bit from it; so does ``pickle``.
        """
        xr, theta_i, theta_c, x1, x2, u, lower, upper = self._get_state()
        return {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "controller": type(self).__name__,
            "order": int(self.order),
            "xr": xr,
            "theta_i": theta_i,
            "theta_c": float(theta_c),
            "x1": x1,
            "x2": x2,
            "u": float(u),
            "tube": (float(lower), float(upper)) if self.tube_enabled else None,
        }

    def set_state(self, state) -> None:
        """Continue from a state of :meth:`get_state`.

        Raises
        ------
        InvalidParameterError
            If the state does not fit this controller (format, version, controller kind,
            order, shapes, non-finite values, θ_c outside the projection set, bad band); the
            controller is then left unchanged.
        """
        if not isinstance(state, dict):
            raise InvalidParameterError(
                f"state: expected a dict from get_state(), got {type(state).__name__}"
            )
        missing, unknown = _STATE_KEYS - state.keys(), state.keys() - _STATE_KEYS
        if missing or unknown:
            raise InvalidParameterError(
                f"state: missing keys {sorted(missing)}, unknown keys {sorted(unknown)}"
            )
        if not (_is(state["format"], STATE_FORMAT) and _is(state["version"], STATE_VERSION)):
            raise InvalidParameterError(
                f"state: format/version {state['format']!r}/{state['version']!r} not supported "
                f"(expected {STATE_FORMAT!r}/{STATE_VERSION})"
            )
        if not (_is(state["controller"], type(self).__name__) and _is(state["order"], self.order)):
            raise InvalidParameterError(
                f"state: saved from {_article(state['controller'])} {state['controller']} "
                f"of order {state['order']}, "
                f"this is a {type(self).__name__} of order {self.order}"
            )
        tube = state["tube"]
        if (tube is None) == self.tube_enabled:
            raise InvalidParameterError("state.tube: tube and classical controllers do not mix")
        lower, upper = _params.tube(tube, "state.tube") if tube is not None else (0.0, 0.0)
        self._set_state(
            xr=_arrays.vector("state.xr", state["xr"]),
            theta_i=_arrays.vector("state.theta_i", state["theta_i"]),
            theta_c=_arrays.scalar("state.theta_c", state["theta_c"]),
            x1=_arrays.vector("state.x1", state["x1"]),
            x2=_arrays.vector("state.x2", state["x2"]),
            u=_arrays.scalar("state.u", state["u"]),
            lower=lower,
            upper=upper,
        )

    def __reduce__(self):
        return (_rebuild, (type(self), self._config, self.get_state()))

    @property
    def tube(self):
        """The band ``(lower, upper)``, or ``None`` for classical MRAC. Settable between steps."""
        return self._band if self.tube_enabled else None

    @tube.setter
    def tube(self, band):
        if not self.tube_enabled:
            raise InvalidParameterError(
                "tube: this controller is classical MRAC (built with tube=None)"
            )
        if band is None:
            raise InvalidParameterError(
                "tube: a tube controller cannot be made classical; build one with tube=None"
            )
        lower, upper = _params.tube(band)
        self._set_band(lower, upper)  # C++ judges the values

    @property
    def objective(self):
        """The :class:`Objective` ``u_c`` minimises (SPEC §10); settable between steps
        (for several inputs ``R`` stays the one built with). ``set_u_pref`` moves the
        preferred point for the next steps without changing this."""
        from .objective import Objective

        return self._config.get("objective") or Objective()

    @objective.setter
    def objective(self, value):
        value = _params._objective(value)
        if not self.tube_enabled:
            _params.check_classical_objective(value)
        if isinstance(self, MimoStateFeedbackTMRAC):
            R, core = value._mimo(self.inputs)
            if not np.array_equal(R, self.R):
                raise InvalidParameterError(
                    "objective.R", "is fixed at construction for several inputs"
                )
            self._set_objective(core)
        else:
            self._set_objective(value._scalar())
        self._config["objective"] = value

    @property
    def ok(self) -> bool:
        """Whether the last step used its sample."""
        return self.status not in _REJECTED


def _wants_mimo(args, kwargs):
    """Whether StateFeedbackTMRAC(*args, **kwargs) needs the controller for several inputs:
    a reference with m > 1 inputs, or a B other than b_r."""
    try:
        config = _params.bind("state", args, kwargs)
    except TypeError:
        return False  # __init__ raises it
    ref, B = config["reference"], config["B"]
    inputs = getattr(ref, "inputs", 1)
    if inputs > 1 or config["basis"] is not None:
        return True
    if B is None or not isinstance(ref, ReferenceModel):
        return False
    B = np.asarray(B, dtype=float)
    return not (B.size == ref.b.size and np.array_equal(B.reshape(-1), ref.b))


class StateFeedbackTMRAC(_Controller, _core.StateFeedbackTMRAC):
    r"""State-feedback Tube MRAC (Section 3, Theorem 1), stepped at a fixed ``dt``.

        Per step (SPEC §5): :math:`e = x - x_r`, :math:`S = e^T P b_r`,
        :math:`\omega = [x; r]`, :math:`\eta = S\omega`,
        :math:`\theta = \theta_I - s\Gamma_p \eta`, :math:`v = \theta^T\omega`,
        :math:`u_c = \mathrm{clamp}(-v/(1+\theta_c), u_c^-, u_c^+)`,
        :math:`u_a = v + \theta_c u_c`, :math:`u = u_a + u_c`; then
        :math:`x_r` advances by exact ZOH with input :math:`r + u_c`,
        :math:`\theta_I \leftarrow \theta_I - h s \Gamma_I \eta` and
        :math:`\theta_c \leftarrow \Pi(\theta_c - h s \gamma_c S u_c)`.

        Parameters
        ----------
        reference : ReferenceModel, control.StateSpace or control.TransferFunction
            :math:`(A_r, b_r)`.
    {parameters}

        Raises
        ------
        InvalidParameterError
            (a ``ValueError``) naming the parameter: non-Hurwitz :math:`A_r`, non-SPD
            ``Q`` or ``gamma_i``, ``gamma_p`` not PSD, wrong shapes, ``lower > upper``,
            ``eps <= 0``, ``gamma_c <= 0``, ``dt <= 0``, non-finite entries, ``sign`` not ±1.

        Notes
        -----
        After :meth:`step`, the attributes ``e, xr, S, omega, eta, theta, theta_c, v,
        ua, uc, u`` hold that step's values (all at :math:`t_k`); ``xr_state``,
        ``theta_i_state`` and ``theta_c_state`` hold the state carried to the next step.
        ``status`` tells whether the sample was used: a non-finite ``x`` or ``r``
        returns the last good ``u`` and leaves every state untouched;
        ``StepStatus.control_lost`` (hedging only) means it was used (``u`` limited, state
        advanced) but the command exceeded ``u_max`` by more than 50 ``u_max``: the plant is
        past what the limited actuator can hold (``simulate`` raises ``SimulationError``).
    """

    def __new__(cls, *args, **kwargs):
        if cls is StateFeedbackTMRAC and _wants_mimo(args, kwargs):
            ctrl = _core.MimoStateFeedbackTMRAC.__new__(MimoStateFeedbackTMRAC)
            ctrl.__init__(*args, **kwargs)
            return ctrl
        return super().__new__(cls)

    __new__.__signature__ = _params.signature("state")

    def __init__(self, *args, **kwargs):
        self._refuse_second_init()
        config = _params.bind("state", args, kwargs)
        reference = config["reference"]
        if type(reference).__name__ == "TransferFunction":
            raise InvalidParameterError(
                "reference",
                "state feedback compares states, and a transfer function fixes no "
                "state coordinates; give a control.StateSpace or a tmrac.ReferenceModel",
            )
        reference = coerce_reference(reference, need_output=False)
        n = reference.order
        super().__init__(
            reference.A, reference.b, _params.core_parameters("state", config, n=n, m=n + 1, nr=n)
        )
        self._finish_init(reference, config)

    __init__.__signature__ = _params.signature("state")

    def __repr__(self):
        return (
            f"StateFeedbackTMRAC(order={self.order}, dt={self.dt}, tube={self.tube}, "
            f"sign={self.sign}, eps={self.eps})"
        )


class OutputFeedbackTMRAC(_Controller, _core.OutputFeedbackTMRAC):
    r"""Output-feedback Tube MRAC (Section 4, Theorem 2) for plants
        :math:`y = k_p N(s)/D(s)\,u`, ``D`` of degree ``order``, relative degree one, minimum phase.

        Filters :math:`x_1 = H_f(s)[u]`, :math:`x_2 = H_f(s)[y]`,
        :math:`H_f = [s^{n-2}, \dots, 1]^T/\lambda(s)`; regressor
        :math:`\omega = [y, x_1, x_2, r] \in R^{2n}`; :math:`e = y - y_r`, :math:`\eta = e\omega`;
        then the same PI law, projection and tube argmin as :class:`StateFeedbackTMRAC`, with ``e``
        in place of ``S``. Per step (SPEC §5) the reference model and the filters (inputs ``u_k``
        and ``y_k``) advance by exact ZOH.

        Parameters
        ----------
        reference : ReferenceModel
            :math:`W_r(s) = c_r^T(sI - A_r)^{-1}b_r`, must be strictly positive real of relative
            degree one (e.g. ``ReferenceModel.from_transfer_function([1], [1, 1])``).
    {parameters}

        Notes
        -----
        After :meth:`step`, ``e, yr, omega, eta, theta, theta_c, v, ua, uc, u`` hold that step's
        values; ``xr_state, x1_state, x2_state, theta_i_state, theta_c_state`` the state
        carried to the next step.
    """

    def __init__(self, *args, **kwargs):
        self._refuse_second_init()
        config = _params.bind("output", args, kwargs)
        reference = coerce_reference(config["reference"])
        if reference.c is None:
            raise InvalidParameterError(
                "reference",
                "output feedback needs a reference model with an output c "
                "(see ReferenceModel.from_transfer_function)",
            )
        n = _params.integer("order", config["order"], _params.BY_NAME["order"].expect, floats=False)
        if not 1 <= n <= _core.MAX_ORDER:  # the shapes below need it; the core says so too
            raise InvalidParameterError("order", f"must be in 1..{_core.MAX_ORDER}, got {n}")
        super().__init__(
            reference.A,
            reference.b,
            reference.c,
            n,
            _params.core_parameters("output", config, n=n, m=2 * n, nr=reference.order),
        )
        self._finish_init(reference, config)

    __init__.__signature__ = _params.signature("output")

    def __repr__(self):
        return (
            f"OutputFeedbackTMRAC(order={self.order}, dt={self.dt}, tube={self.tube}, "
            f"lam={self.lam.tolist()}, sign={self.sign}, eps={self.eps})"
        )


MIMO_STATE_VERSION = 1
_MIMO_STATE_KEYS = {
    "format",
    "version",
    "controller",
    "order",
    "inputs",
    "xr",
    "theta_i",
    "theta_c",
    "u",
    "tube",
}


class MimoStateFeedbackTMRAC(_Controller, _core.MimoStateFeedbackTMRAC):
    r"""State-feedback Tube MRAC for ``m`` inputs (SPEC §9) and basis functions (§11); what
    ``StateFeedbackTMRAC(reference, ...)`` returns for a reference model with ``m > 1``
    inputs (``ReferenceModel(A=A_r, B=B_r)``), a ``B`` other than :math:`b_r`, or a
    ``basis`` (then :math:`\omega = [x; \phi(x); r]`, ``phi`` the last step's
    :math:`\phi(x)`).

    Per step: :math:`e = x - x_r`, :math:`s = B^T P e`, :math:`\omega = [x; r]`,
    :math:`\Theta = \Theta_I - \Gamma_p \omega s^T S_\Lambda`, :math:`v = \Theta^T\omega`,
    :math:`G = (I + \Theta_c)^T`, :math:`u_c` the exact minimiser of
    :math:`(v + G u_c)^T R (v + G u_c)` over the box :math:`u_c^- \le u_c \le u_c^+`,
    :math:`u = v + G u_c`; then :math:`x_r` advances by exact ZOH with input
    :math:`r + u_c`, :math:`\Theta_I \leftarrow \Theta_I - h\Gamma_I \omega s^T S_\Lambda`
    and :math:`\Theta_c \leftarrow \Pi(\Theta_c - h\gamma_c u_c s^T S_\Lambda)`, the
    projection clipping each diagonal entry to :math:`S_{\Lambda,ii}(1 + \Theta_{c,ii}) \ge
    \epsilon`.

    Column ``j`` of :math:`\Theta_I` is input ``j``'s law: the single-input law with
    :math:`S = s_j` and sign :math:`S_{\Lambda,jj}`, so the robust terms act per input
    (``nu |s_j|``, the dead zone on each ``s_j``, ``theta_max`` a ball per column,
    ``theta_box`` an ``(n+m, m)`` box); ``u_max`` is one limit or one per input, and hedging
    divides input ``j``'s deficit by :math:`1 + \Theta_{c,jj}` (the diagonal estimate of
    :math:`K_r^*`). ``theta_c0`` must be 0.

    Parameters are those of :class:`StateFeedbackTMRAC`, with the sizes of ``m`` inputs:
    gains ``(n+m, n+m)``, ``theta0`` ``(n+m, m)``, ``tube`` edges and ``sign`` one or ``m``
    entries.

    Notes
    -----
    ``step(x, r, out=None)`` returns a float for ``m = 1``, else an ``(m,)`` array (written
    into ``out`` when given: a float64 ``(m,)`` array, returned). After a step ``e, xr, s,
    omega, eta, theta, theta_c, v, ua, uc, u`` hold its values; ``qp_candidates`` the active
    sets the ``u_c`` QP tried. MIMO output feedback is not provided.
    """

    def __init__(self, *args, **kwargs):
        self._refuse_second_init()
        config = _params.bind("state", args, kwargs)
        reference = config["reference"]
        if not isinstance(reference, ReferenceModel):
            reference = coerce_reference(reference, need_output=False)
        n, m = reference.order, reference.inputs
        basis = config["basis"]
        if basis is None:
            spec, p = _core.BasisSpec(), 0
        else:
            from .basis import Basis

            if not isinstance(basis, Basis):
                raise _arrays.InvalidParameterTypeError(
                    "basis", f"expected a tmrac.Basis, got {type(basis).__name__}"
                )
            spec, p = basis._for(n), basis.size
        super().__init__(reference.A, reference.B, _params.mimo_parameters(config, n, m, p), spec)
        self._finish_init(reference, config)

    __init__.__signature__ = _params.signature("state")

    @property
    def tube(self):
        """The band ``(lower, upper)`` of ``(m,)`` arrays, or ``None`` for classical MRAC.
        Settable between steps (each edge a number or ``m`` numbers)."""
        if not self.tube_enabled:
            return None
        lower, upper = self._band
        return lower, upper

    @tube.setter
    def tube(self, band):
        if not self.tube_enabled:
            raise InvalidParameterError(
                "tube: this controller is classical MRAC (built with tube=None)"
            )
        if band is None:
            raise InvalidParameterError(
                "tube: a tube controller cannot be made classical; build one with tube=None"
            )
        try:
            lower, upper = band
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError("tube", f"expected (lower, upper), got {band!r}") from exc
        lower = _params._per_input("tube", lower, self.inputs)
        upper = _params._per_input("tube", upper, self.inputs)
        self._set_band(lower, upper)  # C++ judges the values

    def get_state(self) -> dict:
        """The adapted state as a plain dict of numpy arrays (versioned); ``set_state`` of a
        controller built with the same parameters continues bit for bit, as ``pickle``."""
        xr, theta_i, theta_c, u, lower, upper = self._get_state()
        return {
            "format": STATE_FORMAT,
            "version": MIMO_STATE_VERSION,
            "controller": type(self).__name__,
            "order": int(self.order),
            "inputs": int(self.inputs),
            "xr": xr,
            "theta_i": theta_i,
            "theta_c": theta_c,
            "u": u,
            "tube": (lower, upper) if self.tube_enabled else None,
        }

    def set_state(self, state) -> None:
        """Continue from a state of :meth:`get_state`; raises :class:`InvalidParameterError`
        naming the field that does not fit (the controller is then unchanged)."""
        if not isinstance(state, dict):
            raise InvalidParameterError(
                f"state: expected a dict from get_state(), got {type(state).__name__}"
            )
        missing, unknown = _MIMO_STATE_KEYS - state.keys(), state.keys() - _MIMO_STATE_KEYS
        if missing or unknown:
            raise InvalidParameterError(
                f"state: missing keys {sorted(missing)}, unknown keys {sorted(unknown)}"
            )
        if not (_is(state["format"], STATE_FORMAT) and _is(state["version"], MIMO_STATE_VERSION)):
            raise InvalidParameterError(
                f"state: format/version {state['format']!r}/{state['version']!r} not supported"
            )
        if not (
            _is(state["controller"], type(self).__name__)
            and _is(state["order"], self.order)
            and _is(state["inputs"], self.inputs)
        ):
            raise InvalidParameterError(
                f"state: saved from {_article(state['controller'])} {state['controller']} "
                f"of order {state['order']} with "
                f"{state['inputs']} inputs, this is a {type(self).__name__} of order "
                f"{self.order} with {self.inputs}"
            )
        tube = state["tube"]
        if (tube is None) == self.tube_enabled:
            raise InvalidParameterError("state.tube: tube and classical controllers do not mix")
        m = self.inputs
        if tube is None:
            lower = upper = np.zeros(m)
        else:
            try:
                lower, upper = tube
            except (TypeError, ValueError) as exc:
                raise InvalidParameterError("state.tube", "expected (lower, upper)") from exc
            lower = _arrays.vector("state.tube", lower, m)
            upper = _arrays.vector("state.tube", upper, m)
        self._set_state(
            xr=_arrays.vector("state.xr", state["xr"]),
            theta_i=_arrays.matrix("state.theta_i", state["theta_i"]),
            theta_c=_arrays.matrix("state.theta_c", state["theta_c"]),
            u=_arrays.vector("state.u", state["u"]),
            lower=lower,
            upper=upper,
        )

    def _tube_text(self):
        """The band as the SISO repr shows it: one number per edge when every input has the
        same, else one per input; None for classical MRAC."""
        if self.tube is None:
            return None
        return tuple(float(e[0]) if np.all(e == e[0]) else e.tolist() for e in self.tube)

    def __repr__(self):
        return (
            f"MimoStateFeedbackTMRAC(order={self.order}, inputs={self.inputs}, dt={self.dt}, "
            f"tube={self._tube_text()}, sign={self.sign.tolist()}, eps={self.eps})"
        )


_COMMON = [
    p.name
    for p in _params.params("output")
    if p.name not in ("order", "lam", "sign") and not p.keyword_only
]


def _with_parameters(doc, block):
    """doc with its ``{parameters}`` line replaced by block (numpydoc entries, names at four
    spaces), indented as doc's ``Parameters`` heading (Python 3.13 strips docstrings)."""
    indent = re.search(r"^( *)Parameters$", doc, re.M).group(1)
    lines = textwrap.dedent(block).splitlines()
    text = "\n".join(indent + ln if ln else ln for ln in lines)
    return re.sub(r"^ *\{parameters\}$", lambda _: text, doc, count=1, flags=re.M)


StateFeedbackTMRAC.__doc__ = _with_parameters(
    StateFeedbackTMRAC.__doc__, _params.docs(p.name for p in _params.params("state"))
)
OutputFeedbackTMRAC.__doc__ = _with_parameters(
    OutputFeedbackTMRAC.__doc__,
    "\n".join(
        [
            _params.docs(["order", "lam"]),
            f"    {', '.join(_COMMON)}",
            "        As for :class:`StateFeedbackTMRAC`, with matrices of size ``2n``.",
            f"    {', '.join(p.name for p in _params.params('output') if p.keyword_only)}",
            "        Robust terms, as for :class:`StateFeedbackTMRAC`"
            " (``|e|`` in place of ``|S|``).",
            _params.docs(["sign"]),
        ]
    ),
)


#: Every controller kind (the compiled MIMO class: what the one-input constructors may return).
CONTROLLER_KINDS = (StateFeedbackTMRAC, OutputFeedbackTMRAC, _core.MimoStateFeedbackTMRAC)
