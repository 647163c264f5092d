"""The one parameter schema (tmrac._params) and the error it and the core raise."""

import inspect
import pickle

import numpy as np
import pytest

import tmrac
from tmrac import InvalidParameterError, _core, _params
from tmrac.config import parse_config

REF = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
OF_REF = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])


def test_core_error_carries_parameter_and_reason():
    with pytest.raises(InvalidParameterError) as info:
        tmrac.StateFeedbackTMRAC(REF, dt=1e-3, tube=(-1.0, 1.0), gamma_i=-9.0)
    err = info.value
    assert (err.parameter, err.reason) == ("gamma_i", err.reason)
    assert err.reason.startswith("must be positive definite")
    assert str(err) == f"gamma_i: {err.reason}"
    assert isinstance(err, ValueError) and _core.InvalidParameterError is InvalidParameterError


def test_python_error_carries_parameter_and_reason_and_pickles():
    with pytest.raises(InvalidParameterError) as info:
        tmrac.StateFeedbackTMRAC(REF, dt=1e-3, tube=(-1.0, 1.0), gamma_i=np.eye(3))
    err = info.value
    assert err.parameter == "gamma_i" and err.reason == "expected shape (2, 2), got (3, 3)"
    again = pickle.loads(pickle.dumps(err))
    assert (again.parameter, again.reason, str(again)) == (err.parameter, err.reason, str(err))
    legacy = InvalidParameterError("x: expected 1 floats")  # one message, as older code raises
    assert (legacy.parameter, legacy.reason) == ("x", "expected 1 floats")
    assert InvalidParameterError("no name here").parameter is None


def test_config_maps_the_error_by_its_parameter():
    text = """[plant]\nA = [[1.0]]\nb = [0.5]\n[reference]\nA = [[-5.0]]\nb = [2.0]
[controller]\nkind = "state"\ndt = 1e-3\ngamma_i = 9.0\nsigma = -1.0
[run]\nt_final = 1.0\nr = 3.0\n"""
    with pytest.raises(tmrac.config.ConfigError) as info:
        parse_config(text)
    assert info.value.key == "controller.sigma" and "must be >= 0" in str(info.value)


@pytest.mark.parametrize(
    "kind,cls", [("state", tmrac.StateFeedbackTMRAC), ("output", tmrac.OutputFeedbackTMRAC)]
)
def test_signature_keys_and_docs_come_from_the_schema(kind, cls):
    sig = inspect.signature(cls)
    names = [p.name for p in _params.params(kind)]
    assert list(sig.parameters) == ["reference"] + names
    for p in _params.params(kind):
        param = sig.parameters[p.name]
        assert param.default is p.default or param.default == p.default
        assert (param.kind is inspect.Parameter.KEYWORD_ONLY) == p.keyword_only
        assert p.name in cls.__doc__
    assert "{parameters}" not in cls.__doc__
    assert set(_params.sweepable(kind)) <= set(_params.config_keys(kind)) <= set(names)


def test_every_converted_parameter_reaches_the_core_struct():
    """A schema entry whose field the C++ struct lacks fails here (pybind11 refuses new
    attributes), and each value is set: non-default values are read back from the struct."""
    for kind, sizes in (("state", dict(n=1, m=2, nr=1)), ("output", dict(n=2, m=4, nr=1))):
        values = {p.name: p.default for p in _params.params(kind)}
        values.update(
            dt=2e-3,
            tube=(-2.0, 3.0),
            gamma_i=4.0,
            sigma=0.25,
            theta_max=7.0,
            theta_box=(-5.0, 5.0),
            u_max=9.0,
            hedge=False,
            order=2,
            lam=[1.0, 2.0],
        )
        core = _params.core_parameters(kind, values, **sizes)
        assert core.dt == 2e-3 and core.tube == (-2.0, 3.0) and not core.hedge
        assert core.robust.sigma == 0.25 and core.robust.ball_radius == 7.0
        assert np.array_equal(core.robust.box_upper, np.full(sizes["m"], 5.0))
        assert np.array_equal(core.gamma_i, 4.0 * np.eye(sizes["m"]))


def test_unknown_keyword_is_a_type_error():
    with pytest.raises(TypeError, match="gama_i"):
        tmrac.StateFeedbackTMRAC(REF, dt=1e-3, tube=None, gamma_i=9.0, gama_i=9.0)


def test_signal_tables_are_the_cores_records():
    ctrl = tmrac.StateFeedbackTMRAC(REF, dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0)
    plant = tmrac.LinearPlant([[1.0]], [0.5])
    empty = np.zeros(0)
    out = _core.simulate_state_feedback(
        ctrl,
        plant.A,
        plant.b,
        plant.x0,
        np.full(10, 3.0),
        empty,
        empty,
        empty,
        1,
        np.inf,
        list(_core.STATE_FEEDBACK_SIGNALS),
        None,
    )
    assert tuple(out) == _core.STATE_FEEDBACK_SIGNALS
    assert all(not a.flags.writeable for a in out.values())
    assert len(set(_core.OUTPUT_FEEDBACK_SIGNALS)) == 12 and "y" in _core.OUTPUT_FEEDBACK_SIGNALS


HALF_MADE = [
    ("get_state", lambda c: c.get_state()),
    ("theta", lambda c: c.theta),
    ("P", lambda c: c.P),
    ("step", lambda c: c.step(np.zeros(1), 1.0)),
    ("order", lambda c: c.order),
    ("reset", lambda c: c.reset()),
    (
        "simulate",
        lambda c: tmrac.simulate(tmrac.LinearPlant([[1.0]], [0.5]), c, r=1.0, t_final=0.01),
    ),
]


@pytest.mark.parametrize("what,use", HALF_MADE, ids=[h[0] for h in HALF_MADE])
def test_use_before_init_is_a_type_error(what, use):
    """Issue 18 item 2: a controller made by __new__ alone crashed the process."""
    ctrl = tmrac.StateFeedbackTMRAC.__new__(tmrac.StateFeedbackTMRAC)
    with pytest.raises(TypeError, match="never initialised"):
        use(ctrl)


def test_output_feedback_use_before_init_is_a_type_error():
    ctrl = tmrac.OutputFeedbackTMRAC.__new__(tmrac.OutputFeedbackTMRAC)
    for use in (lambda c: c.step(1.0, 1.0), lambda c: c.theta, lambda c: c.lam):
        with pytest.raises(TypeError, match="never initialised"):
            use(ctrl)


def test_second_init_is_refused_and_the_controller_unchanged():
    ctrl = tmrac.StateFeedbackTMRAC(REF, dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0)
    ctrl.step([0.1], 3.0)
    before = ctrl.get_state()
    with pytest.raises(TypeError, match="already initialised"):
        ctrl.__init__(REF, dt=2e-3, tube=None, gamma_i=1.0)
    assert ctrl.dt == 1e-3 and ctrl.tube == (-1.0, 1.0)
    again = pickle.loads(pickle.dumps(ctrl))
    assert again.dt == 1e-3 and np.array_equal(again.get_state()["theta_i"], before["theta_i"])


@pytest.mark.parametrize(
    "make",
    [
        lambda **kw: tmrac.StateFeedbackTMRAC(
            tmrac.ReferenceModel(A=[[-5.0]], b=[2.0]), dt=1e-3, tube=(-1, 1), **kw
        ),
        lambda **kw: tmrac.OutputFeedbackTMRAC(
            tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0]),
            order=1,
            lam=[],
            dt=1e-3,
            tube=(-1, 1),
            **kw,
        ),
    ],
)
def test_a_misspelt_keyword_is_named_first_with_the_nearest_parameter(make):
    # Named even though gamma_i (required) is missing too: the typo is the likelier cause.
    with pytest.raises(
        TypeError, match=r"unexpected keyword argument 'gama_i'; did you mean 'gamma_i'\?"
    ):
        make(gama_i=9.0)
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'zzz'$"):
        make(gamma_i=9.0, zzz=1.0)
