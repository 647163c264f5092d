"""The controllers: thin subclasses of the C++ core that coerce and check arguments."""

from __future__ import annotations

import numpy as np

from . import _arrays, _core
from ._core import InvalidParameterError, StepStatus
from .models import ReferenceModel, coerce_reference


def _tube(tube, name="tube"):
    if tube is None:
        return None
    try:
        lower, upper = tube
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"{name}: expected (lower, upper) or None, got {tube!r}") from exc
    return (_arrays.scalar(name, lower), _arrays.scalar(name, upper))


def _sign(sign):
    if isinstance(sign, bool) or not isinstance(sign, (int, float, np.integer, np.floating)) \
            or sign not in (1, -1):
        raise InvalidParameterError(f"sign: must be +1 or -1, got {sign!r}")
    return int(sign)


STATE_FORMAT = "tmrac.controller_state"
STATE_VERSION = 1
_STATE_KEYS = {"format", "version", "controller", "order", "xr", "theta_i", "theta_c", "x1",
               "x2", "u", "tube"}


class BadSampleError(ValueError):
    """Raised by ``step`` of a ``strict=True`` controller for a sample it could not use."""


def _rebuild(cls, config, state):
    ctrl = cls(**config)
    ctrl.set_state(state)
    return ctrl


_ROBUST_DEFAULTS = dict(parametrization=1, sigma=0.0, sigma0=0.0, M0=0.0, nu=0.0, dead_zone=0.0,
                       theta_max=np.inf, theta_box=None, u_max=np.inf, hedge=True)

_ROBUST_DOC = r"""
    parametrization : {1, 2}
        1 (default): :math:`u_c` in the regressor through :math:`\theta_c` (Theorems 1, 2).
        2: :math:`u_c` treated as a bounded disturbance (Section 4.8 (ii)): no
        :math:`\theta_c`, no projection, :math:`u_a = \theta^T\omega`,
        :math:`u_c = \mathrm{clamp}(-u_a, u_c^-, u_c^+)`.
    sigma : float
        Fixed :math:`\sigma`-modification: :math:`-\sigma\Gamma_I\theta_I` in
        :math:`\dot\theta_I`; default 0 (off).
    sigma0, M0 : float
        Switching :math:`\sigma`: leakage 0 while :math:`|\theta_I| \le M_0`, rising linearly to
        :math:`\sigma_0` at :math:`2M_0`, :math:`\sigma_0` beyond; ``sigma0 = 0`` is off.
    nu : float
        e-modification: leakage :math:`\nu|S|` (``|e|`` for output feedback); default 0.
    dead_zone : float
        :math:`g_0 \ge 0`: the adaptation (both :math:`\theta_I` and :math:`\theta_c`) sees
        :math:`S \mp g_0` outside :math:`|S| \le g_0` and 0 inside; default 0.
    theta_max : float
        Projection of :math:`\theta_I` onto the ball :math:`|\theta_I| \le M` after each
        update; default ``inf`` (off). ``theta0`` must lie inside.
    theta_box : (lower, upper), optional
        Projection of :math:`\theta_I` onto a box (component-wise clip), arrays of size m.
    u_max : float
        Actuator limit: the returned ``u`` is clipped to :math:`|u| \le u_{max}`; default inf.
        ``u_command`` holds the value before the limit.
    hedge : bool
        With a finite ``u_max``: add :math:`(u - u_{command})/\hat\theta_r` to the reference
        model's input, so the tracking error the adaptation sees excludes what the actuator
        could not deliver (pseudo-control hedging). :math:`\hat\theta_r = 1 + \theta_c` when
        :math:`\theta_c` is adapted, else the r-gain clipped to :math:`s\hat\theta_r \ge
        \epsilon`. Default true.
"""


def _options(m, parametrization, sigma, sigma0, M0, nu, dead_zone, theta_max, theta_box, u_max,
             hedge):
    if isinstance(parametrization, bool) or parametrization not in (1, 2):
        raise InvalidParameterError(f"parametrization: must be 1 or 2, got {parametrization!r}")
    opts = dict(parametrization=int(parametrization))
    for name, value in (("sigma", sigma), ("sigma0", sigma0), ("M0", M0), ("nu", nu),
                        ("dead_zone", dead_zone), ("theta_max", theta_max), ("u_max", u_max)):
        opts[name] = _arrays.scalar(name, value)
    if theta_box is not None:
        try:
            lower, upper = theta_box
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError("theta_box: expected (lower, upper)") from exc
        opts["box_lower"] = _arrays.vector("theta_box lower", np.broadcast_to(lower, (m,)), m)
        opts["box_upper"] = _arrays.vector("theta_box upper", np.broadcast_to(upper, (m,)), m)
    if not isinstance(hedge, (bool, np.bool_)):
        raise InvalidParameterError(f"hedge: must be True or False, got {hedge!r}")
    opts["hedge"] = bool(hedge)
    return opts


class _Controller:
    """Band property, status, strict mode, state persistence and pickling, shared by the controllers."""

    def _finish_init(self, config, strict):
        self._config = dict(config, strict=bool(strict))
        if strict:
            # An instance attribute, so non-strict controllers keep the direct C++ call.
            core_step = super().step

            def step(*args, **kwargs):
                u = core_step(*args, **kwargs)
                if self.status != StepStatus.ok:
                    raise BadSampleError(
                        f"step: sample rejected ({self.status.name}); state left untouched")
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
            "format": STATE_FORMAT, "version": STATE_VERSION,
            "controller": type(self).__name__, "order": int(self.order),
            "xr": xr, "theta_i": theta_i, "theta_c": float(theta_c), "x1": x1, "x2": x2,
            "u": float(u), "tube": (float(lower), float(upper)) if self.tube_enabled else None,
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
            raise InvalidParameterError(f"state: expected a dict from get_state(), got "
                                        f"{type(state).__name__}")
        missing, unknown = _STATE_KEYS - state.keys(), state.keys() - _STATE_KEYS
        if missing or unknown:
            raise InvalidParameterError(
                f"state: missing keys {sorted(missing)}, unknown keys {sorted(unknown)}")
        if state["format"] != STATE_FORMAT or state["version"] != STATE_VERSION:
            raise InvalidParameterError(
                f"state: format/version {state['format']!r}/{state['version']!r} not supported "
                f"(expected {STATE_FORMAT!r}/{STATE_VERSION})")
        if state["controller"] != type(self).__name__ or state["order"] != self.order:
            raise InvalidParameterError(
                f"state: saved from a {state['controller']} of order {state['order']}, "
                f"this is a {type(self).__name__} of order {self.order}")
        tube = state["tube"]
        if (tube is None) == self.tube_enabled:
            raise InvalidParameterError("state.tube: tube and classical controllers do not mix")
        lower, upper = _tube(tube, "state.tube") if tube is not None else (0.0, 0.0)
        self._set_state(
            xr=_arrays.vector("state.xr", state["xr"]),
            theta_i=_arrays.vector("state.theta_i", state["theta_i"]),
            theta_c=_arrays.scalar("state.theta_c", state["theta_c"]),
            x1=_arrays.vector("state.x1", state["x1"]),
            x2=_arrays.vector("state.x2", state["x2"]),
            u=_arrays.scalar("state.u", state["u"]),
            lower=lower, upper=upper,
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
            raise InvalidParameterError("tube: this controller is classical MRAC (built with tube=None)")
        if band is None:
            raise InvalidParameterError("tube: a tube controller cannot be made classical; "
                                        "build one with tube=None")
        lower, upper = _tube(band)
        if not self._set_band(lower, upper):
            raise InvalidParameterError(f"tube: need finite lower <= upper, got ({lower}, {upper})")

    @property
    def ok(self) -> bool:
        """Whether the last step used its sample."""
        return self.status == StepStatus.ok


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
    dt : float
        Controller step :math:`h` [s], > 0.
    tube : (float, float) or None
        Band :math:`[u_c^-, u_c^+]`. ``None`` gives classical MRAC
        (:math:`u_c \equiv 0`, :math:`\theta_c` unused).
    gamma_i : float or array_like, shape (n+1, n+1)
        Integral gain :math:`\Gamma_I = \Gamma_I^T > 0`; a scalar means a multiple of I.
    gamma_p : float or array_like, shape (n+1, n+1)
        Proportional gain :math:`\Gamma_p = \Gamma_p^T \ge 0`; default 0.
    gamma_c : float
        :math:`\theta_c` adaptation gain, > 0; default 1.
    eps : float
        Lower bound :math:`\epsilon` on :math:`|\theta_r^*|`, > 0; default 0.5.
    Q : float or array_like, shape (n, n)
        Lyapunov weight :math:`Q = Q^T > 0` in :math:`A_r^T P + P A_r + Q = 0`; default I.
    theta0 : array_like, shape (n+1,), optional
        Initial integral state :math:`\theta_I(0)`; default 0.
    theta_c0 : float
        Initial :math:`\theta_c`, default 0, clipped into :math:`s(1+\theta_c) \ge \epsilon`
        (SPEC §5); the value used is ``theta_c_state`` after construction.
    sign : {+1, -1}
        :math:`s = \mathrm{sign}(\theta_r^*)`; default +1.
    xr0 : array_like, shape (n,), optional
        Initial reference state; default 0.
    strict : bool
        If true, :meth:`step` raises :class:`BadSampleError` for a sample it rejects
        (non-finite input or output) instead of only setting ``status``; the state is
        untouched either way. Default false: the real-time call never raises.
    {robust}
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
    returns the last good ``u`` and leaves every state untouched.
    """

    def __init__(self, reference, dt, tube, gamma_i, gamma_p=0.0, gamma_c=1.0, eps=0.5, Q=None,
                 theta0=None, theta_c0=0.0, sign=1, xr0=None, strict=False, *,
                 parametrization=1, sigma=0.0, sigma0=0.0, M0=0.0, nu=0.0, dead_zone=0.0,
                 theta_max=np.inf, theta_box=None, u_max=np.inf, hedge=True):
        robust = dict(parametrization=parametrization, sigma=sigma, sigma0=sigma0, M0=M0, nu=nu,
                      dead_zone=dead_zone, theta_max=theta_max, theta_box=theta_box,
                      u_max=u_max, hedge=hedge)
        if type(reference).__name__ == "TransferFunction":
            raise InvalidParameterError(
                "reference: state feedback compares states, and a transfer function fixes no "
                "state coordinates; give a control.StateSpace or a tmrac.ReferenceModel")
        reference = coerce_reference(reference, need_output=False)
        n = reference.order
        empty = np.zeros(0)
        super().__init__(
            A_r=reference.A,
            b_r=reference.b,
            dt=_arrays.scalar("dt", dt),
            tube=_tube(tube),
            Q=np.eye(n) if Q is None else _arrays.gain("Q", Q, n),
            gamma_i=_arrays.gain("gamma_i", gamma_i, n + 1),
            gamma_p=_arrays.gain("gamma_p", gamma_p, n + 1),
            gamma_c=_arrays.scalar("gamma_c", gamma_c),
            eps=_arrays.scalar("eps", eps),
            sign=_sign(sign),
            theta0=empty if theta0 is None else _arrays.vector("theta0", theta0, n + 1),
            theta_c0=_arrays.scalar("theta_c0", theta_c0),
            xr0=empty if xr0 is None else _arrays.vector("xr0", xr0, n),
            options=_options(n + 1, **robust),
        )
        self.reference = reference
        self._finish_init(dict(reference=reference, dt=dt, tube=tube, gamma_i=gamma_i,
                               gamma_p=gamma_p, gamma_c=gamma_c, eps=eps, Q=Q, theta0=theta0,
                               theta_c0=theta_c0, sign=sign, xr0=xr0, **robust), strict)

    def __repr__(self):
        return (f"StateFeedbackTMRAC(order={self.order}, dt={self.dt}, tube={self.tube}, "
                f"sign={self.sign}, eps={self.eps})")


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
    order : int
        ``n``, the degree of the plant's denominator.
    lam : array_like, shape (n,)
        :math:`\lambda(s)`, monic Hurwitz of degree ``n - 1`` (highest power first);
        ``None`` or ``[1]`` for ``n = 1`` (no filters).
    dt, tube, gamma_i, gamma_p, gamma_c, eps, theta0, theta_c0, xr0, strict
        As for :class:`StateFeedbackTMRAC`, with matrices of size ``2n``.
    parametrization, sigma, sigma0, M0, nu, dead_zone, theta_max, theta_box, u_max, hedge
        Robust terms, as for :class:`StateFeedbackTMRAC` (``|e|`` in place of ``|S|``).
    sign : {+1, -1}
        :math:`s = \mathrm{sign}(k_p / k_r)`.

    Notes
    -----
    After :meth:`step`, ``e, yr, omega, eta, theta, theta_c, v, ua, uc, u`` hold that step's
    values; ``xr_state, x1_state, x2_state, theta_i_state, theta_c_state`` the state
    carried to the next step.
    """

    def __init__(self, reference, order, lam, dt, tube, gamma_i, gamma_p=0.0, gamma_c=1.0,
                 eps=0.5, theta0=None, theta_c0=0.0, sign=1, xr0=None, strict=False, *,
                 parametrization=1, sigma=0.0, sigma0=0.0, M0=0.0, nu=0.0, dead_zone=0.0,
                 theta_max=np.inf, theta_box=None, u_max=np.inf, hedge=True):
        robust = dict(parametrization=parametrization, sigma=sigma, sigma0=sigma0, M0=M0, nu=nu,
                      dead_zone=dead_zone, theta_max=theta_max, theta_box=theta_box,
                      u_max=u_max, hedge=hedge)
        reference = coerce_reference(reference)
        if reference.c is None:
            raise InvalidParameterError("reference: output feedback needs a reference model "
                                        "with an output c (see ReferenceModel.from_transfer_function)")
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
            raise InvalidParameterError(f"order: must be an integer >= 1, got {order!r}")
        n = int(order)
        lam = np.zeros(0) if lam is None else np.atleast_1d(_arrays.vector("lam", lam))
        m = 2 * n
        empty = np.zeros(0)
        super().__init__(
            A_r=reference.A, b_r=reference.b, c_r=reference.c, order=n, lam=lam,
            dt=_arrays.scalar("dt", dt),
            tube=_tube(tube),
            gamma_i=_arrays.gain("gamma_i", gamma_i, m),
            gamma_p=_arrays.gain("gamma_p", gamma_p, m),
            gamma_c=_arrays.scalar("gamma_c", gamma_c),
            eps=_arrays.scalar("eps", eps),
            sign=_sign(sign),
            theta0=empty if theta0 is None else _arrays.vector("theta0", theta0, m),
            theta_c0=_arrays.scalar("theta_c0", theta_c0),
            xr0=empty if xr0 is None else _arrays.vector("xr0", xr0, reference.order),
            options=_options(m, **robust),
        )
        self.reference = reference
        self._finish_init(dict(reference=reference, order=order, lam=lam, dt=dt, tube=tube,
                               gamma_i=gamma_i, gamma_p=gamma_p, gamma_c=gamma_c, eps=eps,
                               theta0=theta0, theta_c0=theta_c0, sign=sign, xr0=xr0, **robust),
                          strict)

    def __repr__(self):
        return (f"OutputFeedbackTMRAC(order={self.order}, dt={self.dt}, tube={self.tube}, "
                f"lam={self.lam.tolist()}, sign={self.sign}, eps={self.eps})")


StateFeedbackTMRAC.__doc__ = StateFeedbackTMRAC.__doc__.replace("    {robust}\n", _ROBUST_DOC.lstrip("\n"))
