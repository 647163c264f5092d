"""Bridge to python-control: its models in, tmrac controllers out as discrete-time I/O systems.

python-control is optional; this module imports it only when used. The inbound half
(``is_control_model``, ``siso_state_space``) lives in ``tmrac._from_control``, which the
models use without importing the controllers; it is re-exported here.
"""

from __future__ import annotations

import copy

import numpy as np

from ._core import InvalidParameterError, zoh
from ._from_control import is_control_model, siso_state_space
from .controllers import OutputFeedbackTMRAC, StateFeedbackTMRAC

__all__ = ["is_control_model", "plant_to_control", "siso_state_space", "to_control"]


def to_control(ctrl, name="tmrac"):
    """``(sys, x0)``: the controller as a discrete-time ``control.NonlinearIOSystem`` with
    ``dt = ctrl.dt``, and the initial value of its states.

    Inputs: the measured state ``x[0..n-1]`` (state feedback) or ``y`` (output feedback),
    then ``r``. Output: ``u``. States: the controller's adapted state
    ``[xr, theta_i, theta_c, x1, x2, u_last]``; ``x0`` is the controller's *current*
    state (call ``ctrl.reset()`` first to start from the initial one). The
    system steps a private copy of ``ctrl``, which is left untouched; interconnected with a
    plant discretised by ZOH at the same ``dt``, python-control's ``input_output_response``
    reproduces :func:`tmrac.simulate`.
    """
    import control

    if type(ctrl).__name__ == "MimoStateFeedbackTMRAC":
        raise InvalidParameterError(
            "ctrl: to_control takes a single-input controller; a MimoStateFeedbackTMRAC "
            "(several inputs, or a basis) has no python-control model here"
        )
    if not isinstance(ctrl, (StateFeedbackTMRAC, OutputFeedbackTMRAC)):
        raise InvalidParameterError(f"ctrl: expected a tmrac controller, got {type(ctrl).__name__}")
    work = copy.deepcopy(ctrl)
    xr, theta_i, theta_c, x1, x2, u, lower, upper = ctrl._get_state()
    sizes = [xr.size, theta_i.size, 1, x1.size, x2.size, 1]
    cuts = np.cumsum(sizes)[:-1]
    x_init = np.concatenate([xr, theta_i, [theta_c], x1, x2, [u]])
    output = isinstance(ctrl, OutputFeedbackTMRAC)
    n = ctrl.order

    def load(state):
        a, b, c, d, e, f = np.split(np.asarray(state, dtype=float), cuts)
        work._set_state(
            xr=a,
            theta_i=b,
            theta_c=float(c[0]),
            x1=d,
            x2=e,
            u=float(f[0]),
            lower=lower,
            upper=upper,
        )

    def apply(inputs):
        inputs = np.asarray(inputs, dtype=float)
        meas, r = (inputs[0], inputs[1]) if output else (inputs[:n], inputs[n])
        return work.step(meas, float(r))

    def updfcn(t, state, inputs, params):
        load(state)
        apply(inputs)
        a, b, c, d, e, f, *_ = work._get_state()
        return np.concatenate([a, b, [c], d, e, [f]])

    def outfcn(t, state, inputs, params):
        load(state)
        return np.array([apply(inputs)])

    measured = ["y"] if output else [f"x[{i}]" for i in range(n)]
    return control.nlsys(
        updfcn,
        outfcn,
        inputs=measured + ["r"],
        outputs=["u"],
        states=x_init.size,
        dt=ctrl.dt,
        name=name,
        params={},
    ), x_init


def plant_to_control(plant, dt, name="plant"):
    """A :class:`tmrac.LinearPlant` as python-control's discrete ``StateSpace`` (exact ZOH at dt).

    Inputs ``u``; outputs the state (state feedback) or ``y = c^T x`` when the plant has ``c``.
    """
    import control

    Phi, Gamma = zoh(plant.A, plant.b, dt)
    n = plant.order
    C = np.eye(n) if plant.c is None else plant.c[None, :]
    outputs = [f"x[{i}]" for i in range(n)] if plant.c is None else ["y"]
    return control.ss(
        Phi,
        Gamma[:, None],
        C,
        np.zeros((C.shape[0], 1)),
        dt=dt,
        name=name,
        inputs=["u"],
        outputs=outputs,
    )
