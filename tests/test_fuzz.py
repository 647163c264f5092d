"""Fuzz tests (hypothesis): hostile constructor arguments and set_state dictionaries.

Whatever a caller passes, a controller's constructor either builds a controller or raises
one of the library's named errors (``InvalidParameterError``, a ``ValueError``, or a
``TypeError`` for a wrong kind of argument) — never another exception, never a crash. A
``set_state`` that is refused leaves the controller exactly as it was, and one that is
accepted gives a controller whose next step is finite.

TMRAC_HYPOTHESIS_EXAMPLES sets the examples per test (default 80, as in test_properties).
"""

import contextlib
import math
import os
import resource

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tmrac

PROFILE = settings(
    max_examples=int(os.environ.get("TMRAC_HYPOTHESIS_EXAMPLES", "80")),
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
NAMED_ERRORS = (tmrac.InvalidParameterError, TypeError)
MEMORY_CAP = 8 << 30  # bytes of address space: an input that would exhaust memory fails fast


@contextlib.contextmanager
def memory_cap():
    """A hostile size must be refused by name; under the cap, an attempt to allocate for it
    fails as MemoryError (a test failure) instead of waking the kernel's OOM killer."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = MEMORY_CAP if hard == resource.RLIM_INFINITY else min(MEMORY_CAP, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


# Values a hostile caller might pass for anything: numbers of every kind, non-finite ones,
# strings, None, booleans, complex numbers, sequences and arrays of the wrong sizes.
ODD_SCALARS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**20), 10**20),
    st.sampled_from([None, True, False, "1", "0.001", "", 1 + 2j, np.complex128(1.0), object()]),
)
ODD_VALUES = st.one_of(
    ODD_SCALARS,
    st.lists(ODD_SCALARS, max_size=4),
    st.lists(st.lists(st.floats(-10, 10), min_size=0, max_size=3), max_size=3),
    st.builds(lambda n: np.full(n, np.nan), st.integers(0, 3)),
)


def good_state_feedback_kwargs():
    return dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, Q=5.0)


STATE_KEYS = sorted(
    good_state_feedback_kwargs()
    | dict(
        gamma_c=1.0,
        eps=0.5,
        sign=1,
        theta0=None,
        theta_c0=0.0,
        xr0=None,
        sigma=0.0,
        theta_max=math.inf,
        theta_box=None,
        u_max=math.inf,
        dead_zone=0.0,
        parametrization=1,
    )
)


@PROFILE
@given(overrides=st.dictionaries(st.sampled_from(STATE_KEYS), ODD_VALUES, min_size=1, max_size=3))
def test_state_feedback_constructor_never_crashes(overrides):
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    kwargs = good_state_feedback_kwargs() | overrides
    try:
        with memory_cap():
            ctrl = tmrac.StateFeedbackTMRAC(ref, **kwargs)
    except NAMED_ERRORS as exc:
        assert str(exc), "an error must say what was wrong"
        return
    u = ctrl.step(np.array([0.1]), 1.0)  # a controller that was built steps
    assert isinstance(u, float)


@PROFILE
@given(
    overrides=st.dictionaries(
        st.sampled_from(["dt", "tube", "gamma_i", "gamma_p", "gamma_c", "eps", "lam", "order"]),
        ODD_VALUES,
        min_size=1,
        max_size=3,
    )
)
def test_output_feedback_constructor_never_crashes(overrides):
    ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    kwargs = dict(order=2, lam=[1.0, 2.0], dt=1e-3, tube=(-1.0, 1.0), gamma_i=5.0, gamma_p=0.5)
    kwargs |= overrides
    try:
        with memory_cap():
            ctrl = tmrac.OutputFeedbackTMRAC(ref, **kwargs)
    except NAMED_ERRORS as exc:
        assert str(exc)
        return
    assert isinstance(ctrl.step(0.1, 1.0), float)


def _state_feedback(**kw):
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    return tmrac.StateFeedbackTMRAC(ref, **(good_state_feedback_kwargs() | kw))


def _stepped(ctrl):
    for k in range(5):
        ctrl.step(np.array([0.2 * k]), 3.0)
    return ctrl


def _same(a, b):
    assert a.keys() == b.keys()
    for key in a:
        va, vb = a[key], b[key]
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb)
        else:
            assert va == vb, key


STATE_FIELDS = [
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
]


@PROFILE
@pytest.mark.parametrize("robust", [{}, {"theta_max": 2.0}, {"theta_box": (-1.0, 1.0)}])
@given(
    mutation=st.dictionaries(st.sampled_from(STATE_FIELDS), ODD_VALUES, min_size=1, max_size=3),
    drop=st.lists(st.sampled_from(STATE_FIELDS), max_size=2),
)
def test_set_state_refused_leaves_the_controller_unchanged(robust, mutation, drop):
    ctrl = _stepped(_state_feedback(**robust))
    before = ctrl.get_state()
    state = dict(before) | mutation
    for key in drop:
        state.pop(key, None)
    try:
        with memory_cap():
            ctrl.set_state(state)
    except NAMED_ERRORS:
        _same(ctrl.get_state(), before)
        return
    # Accepted: the controller steps to a finite u from it.
    assert np.isfinite(ctrl.step(np.array([0.1]), 1.0))


def test_a_refused_set_state_is_possible_and_named():
    """The fuzz tests above can fail: a bad state is in fact refused, by name."""
    ctrl = _stepped(_state_feedback())
    state = ctrl.get_state() | {"theta_i": np.array([np.nan, 0.0])}
    with pytest.raises(tmrac.InvalidParameterError, match="theta_i"):
        ctrl.set_state(state)


@pytest.mark.parametrize("order", [1001, 5000, 20000, 10**9, 10**20])
def test_an_order_past_the_supported_range_is_refused_by_name(order):
    """Without the bound, order 20000 asks for 12 GB of gains and the kernel kills the
    process; a huge order makes numpy raise an unnamed error."""
    ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    with memory_cap(), pytest.raises(tmrac.InvalidParameterError, match="^order: .*1000"):
        tmrac.OutputFeedbackTMRAC(
            ref, order=order, lam=[1.0, 2.0], dt=1e-3, tube=(-1.0, 1.0), gamma_i=5.0
        )
