"""Fault injection: NaN/Inf bursts in the samples, strict mode, bad bands, diverging loops.

A bad sample must be invisible to the adaptation: the controller holds the last good u,
reports ``invalid_input`` and changes no state, so after the burst it continues exactly
as a twin controller that never saw the burst.
"""

import math
import re

import numpy as np
import pytest
from scipy_reference import zoh

import tmrac
from tmrac import BadSampleError, InvalidParameterError, SimulationError, StepStatus

DT = 1e-3
NAN, INF = math.nan, math.inf


# Example 1 (SPEC §6) and a matched 2nd-order plant (A = A_r - b θx*ᵀ, b = b_r/θr*, θr* = -2).
AR2, BR2 = np.array([[0.0, 1.0], [-4.0, -3.0]]), np.array([0.0, 2.0])
SF_PROBLEMS = {
    "example1": dict(
        Ar=[[-5.0]],
        br=[2.0],
        A=np.array([[1.0]]),
        b=np.array([0.5]),
        kw=dict(gamma_i=9.0, gamma_p=0.6, Q=5.0, sign=1),
    ),
    "order2_negative": dict(
        Ar=AR2,
        br=BR2,
        A=AR2 - np.outer(BR2 / -2.0, [1.5, -0.5]),
        b=BR2 / -2.0,
        kw=dict(gamma_i=20.0, gamma_p=1.0, Q=np.eye(2), sign=-1),
    ),
}


def make_sf(name, **kw):
    p = SF_PROBLEMS[name]
    args = dict(dt=DT, tube=(-1.0, 1.0), gamma_c=1.0, eps=0.5, **p["kw"])
    args.update(kw)
    return tmrac.StateFeedbackTMRAC(tmrac.ReferenceModel(A=p["Ar"], b=p["br"]), **args)


EX2_REF = ([1.0], [1.0, 1.0])
EX2_PLANT = ([1.0, 3.0], [1.0, 3.0, -10.0])


def make_of(**kw):
    args = dict(order=2, lam=[1.0, 2.0], dt=DT, tube=(-1.0, 1.0), gamma_i=5.0, gamma_p=0.5)
    args.update(kw)
    return tmrac.OutputFeedbackTMRAC(tmrac.ReferenceModel.from_transfer_function(*EX2_REF), **args)


def internal_state(c):
    s = [np.copy(c.theta_i_state), np.array(c.theta_c_state), np.copy(c.xr_state), np.array(c.u)]
    if isinstance(c, tmrac.OutputFeedbackTMRAC):
        s += [np.copy(c.x1_state), np.copy(c.x2_state)]
    return s


def assert_same_state(a, b):
    assert len(a) == len(b)
    for u, v in zip(a, b):
        np.testing.assert_array_equal(u, v)


def corrupt(kind, k, x, r):
    """The bad sample of kind `kind` at step k (x a vector or, for output feedback, y)."""
    x = np.array(x, dtype=float)
    pick = {
        "x_nan": (NAN, None),
        "x_inf": (INF, None),
        "x_neginf": (-INF, None),
        "r_nan": (None, NAN),
        "r_inf": (None, -INF),
        "both": (NAN, INF),
    }
    if kind == "mixed":  # a different fault at every step of the burst
        kind = list(pick)[k % len(pick)]
    bad_x, bad_r = pick[kind]
    if bad_x is not None:
        x.flat[k % x.size] = bad_x  # one corrupted entry is enough
    return (x if x.ndim else float(x)), (r if bad_r is None else bad_r)


KINDS = ["x_nan", "x_inf", "x_neginf", "r_nan", "r_inf", "both", "mixed"]


def run_with_bursts(ctrl, twin, Phi, Gam, observe, r, steps, bursts, kind):
    """Drive the plant with ctrl, r[k] at step k; inject `kind` faults at the steps in `bursts`.

    twin gets the same good samples and skips the bad ones, so it shows what ctrl would
    have done had it never seen them.
    """
    x = np.zeros(Phi.shape[0])
    snapshot = None
    errs = np.full(steps, np.nan)  # |e| at the good steps
    for k in range(steps):
        sample = observe(x)
        if k in bursts:
            if snapshot is None:
                snapshot, u_good = internal_state(ctrl), ctrl.u
            xb, rb = corrupt(kind, k, sample, r[k])
            u = ctrl.step(xb, rb)
            assert ctrl.status == StepStatus.invalid_input and not ctrl.ok
            assert u == u_good and ctrl.u == u_good  # the last good u, bit for bit
        else:
            if snapshot is not None:  # first step after a burst: nothing moved
                assert_same_state(internal_state(ctrl), snapshot)
                snapshot = None
            u = ctrl.step(sample, r[k])
            assert ctrl.ok and u == twin.step(sample, r[k])
            errs[k] = np.linalg.norm(np.atleast_1d(ctrl.e))
        x = Phi @ x + Gam * u
    assert_same_state(internal_state(ctrl), internal_state(twin))
    return errs


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", list(SF_PROBLEMS))
def test_state_feedback_burst_leaves_state_untouched(name, kind):
    p = SF_PROBLEMS[name]
    Phi, Gam = zoh(p["A"], p["b"], DT)
    ctrl, twin = make_sf(name), make_sf(name)
    steps = 15_000
    # One long burst while adapting, a few isolated spikes, one late burst.
    bursts = set(range(3000, 3300)) | {4000, 4001, 5000, 5603} | set(range(7000, 7040))
    r = np.where(np.arange(steps) < 3150, 2.0, -1.0)  # r steps while the samples are bad
    errs = run_with_bursts(ctrl, twin, Phi, Gam, lambda x: x, r, steps, bursts, kind)
    # Tracking resumes: the error after the long burst (the loop catching up with the new
    # r after 0.3 s open loop) dies out again.
    peak_after = np.nanmax(errs[3300:4000])
    assert peak_after > 0.03
    assert errs[-1] < 1e-2 * peak_after


@pytest.mark.parametrize("kind", ["x_nan", "r_inf", "both", "mixed"])
def test_output_feedback_burst_leaves_state_untouched(kind):
    plant = tmrac.LinearPlant.from_transfer_function(*EX2_PLANT)
    Phi, Gam = zoh(plant.A, plant.b, DT)
    ctrl, twin = make_of(), make_of()
    steps = 15_000
    bursts = set(range(2000, 2150)) | {3000, 3001, 5000} | set(range(8000, 8030))
    r = np.where(np.arange(steps) < 2075, -2.0, 1.0)
    errs = run_with_bursts(
        ctrl, twin, Phi, Gam, lambda x: float(plant.c @ x), r, steps, bursts, kind
    )
    peak_after = np.nanmax(errs[2150:3000])
    assert peak_after > 0.03
    assert errs[-1] < 1e-2 * peak_after


@pytest.mark.parametrize("family", ["state", "output"])
def test_bad_first_sample_returns_zero_and_keeps_initial_state(family):
    if family == "state":
        make = lambda: make_sf("example1", theta0=[0.3, -0.2], theta_c0=0.2, xr0=[0.5])
        good, bad = (
            np.zeros(1),
            [(np.array([NAN]), 1.0), (np.array([-INF]), 1.0), (np.zeros(1), NAN)],
        )
    else:
        make = lambda: make_of(theta0=[0.1, 0.2, 0.3, 0.4], xr0=[0.7])
        good, bad = 0.0, [(NAN, 1.0), (INF, 1.0), (0.0, -INF)]
    ctrl, fresh = make(), make()
    for x, r in bad:
        assert ctrl.step(x, r) == 0.0  # no good u yet
        assert ctrl.status == StepStatus.invalid_input
    assert_same_state(internal_state(ctrl), internal_state(fresh))
    # ... and the first good step is the one a fresh controller takes.
    assert ctrl.step(good, 1.0) == fresh.step(good, 1.0) and ctrl.ok


@pytest.mark.parametrize("kind", ["x_nan", "x_inf", "r_nan", "both"])
@pytest.mark.parametrize("family", ["state", "output"])
def test_strict_mode_raises_and_leaves_state_untouched(family, kind):
    if family == "state":
        make, plant = (lambda **kw: make_sf("example1", **kw)), tmrac.LinearPlant([[1.0]], [0.5])
        observe = lambda x: x
    else:
        make, plant = make_of, tmrac.LinearPlant.from_transfer_function(*EX2_PLANT)
        observe = lambda x: float(plant.c @ x)
    Phi, Gam = zoh(plant.A, plant.b, DT)
    ctrl, twin = make(strict=True), make()
    assert ctrl.strict and not twin.strict and issubclass(BadSampleError, ValueError)
    x = np.zeros(plant.order)
    for k in range(3000):
        sample = observe(x)
        if k % 500 == 250:
            before, state_before = internal_state(ctrl), ctrl.get_state()
            xb, rb = corrupt(kind, k, sample, 2.0)
            with pytest.raises(BadSampleError, match=r"^step: sample rejected \(invalid_input\)"):
                ctrl.step(xb, rb)
            assert ctrl.status == StepStatus.invalid_input
            assert_same_state(internal_state(ctrl), before)
            after = ctrl.get_state()
            for key in state_before:
                np.testing.assert_array_equal(after[key], state_before[key], err_msg=key)
            u = ctrl.u  # the plant keeps the held u
        else:
            u = ctrl.step(sample, 2.0)
            assert u == twin.step(sample, 2.0)
        x = Phi @ x + Gam * u


BAD_BANDS = [
    (2.0, 1.0),
    (NAN, 1.0),
    (0.0, NAN),
    (-INF, 0.0),
    (0.0, INF),
    (INF, INF),
    (1.0,),
    (1.0, 2.0, 3.0),
    "ab",
    5.0,
    ("low", 1.0),
]


@pytest.mark.parametrize("family", ["state", "output"])
def test_bad_band_is_refused_without_changing_anything(family):
    make = (lambda: make_sf("example1")) if family == "state" else make_of
    ctrl, twin = make(), make()
    sample = np.array([0.3]) if family == "state" else 0.3
    for _k in range(200):  # adapt a little first
        assert ctrl.step(sample, 2.0) == twin.step(sample, 2.0)
    ctrl.tube = twin.tube = (-0.5, 0.25)  # a valid move is taken
    assert ctrl.tube == (-0.5, 0.25)
    for band in BAD_BANDS:
        before, state = internal_state(ctrl), ctrl.get_state()
        with pytest.raises(InvalidParameterError, match=r"^tube"):
            ctrl.tube = band
        assert ctrl.tube == (-0.5, 0.25), band
        assert_same_state(internal_state(ctrl), before)
        assert ctrl.get_state()["tube"] == state["tube"]
        assert ctrl.step(sample, 2.0) == twin.step(sample, 2.0)
        assert ctrl.uc == twin.uc and -0.5 <= ctrl.uc <= 0.25


def test_band_on_a_classical_controller_is_refused():
    ctrl = make_sf("example1", tube=None)
    before = internal_state(ctrl)
    with pytest.raises(InvalidParameterError, match=r"^tube"):
        ctrl.tube = (-1.0, 1.0)
    assert ctrl.tube is None
    assert_same_state(internal_state(ctrl), before)


def test_band_none_on_a_tube_controller_is_an_invalid_parameter():
    ctrl = make_sf("example1")
    before = ctrl.tube
    with pytest.raises(InvalidParameterError, match=r"^tube"):
        ctrl.tube = None
    assert ctrl.tube == before


# ---------------------------------------------------------------- simulate


def failing_step(fn):
    with pytest.raises(SimulationError) as info:
        fn()
    m = re.match(r"^step (\d+): ", str(info.value))
    assert m, str(info.value)
    return int(m.group(1)), str(info.value)


def first_exceeding(res, max_abs, output=False):
    """First step k where the loop leaves max_abs: the plant state (or y) is checked
    before the controller's step, then u."""
    plant_part = np.abs(res.x).max(axis=1)
    if output:
        plant_part = np.maximum(plant_part, np.abs(res.y))
    over = (plant_part > max_abs) | (np.abs(res.u) > max_abs)
    return int(np.flatnonzero(over)[0]) if over.any() else None


@pytest.mark.parametrize("tube", [(-1.0, 1.0), None])
def test_simulate_reports_the_step_where_a_wrong_sign_loop_diverges(tube):
    plant = tmrac.LinearPlant([[1.0]], [0.5])  # θr* = 4 > 0; sign = -1 adapts the wrong way
    ctrl = make_sf("example1", tube=tube, sign=-1)
    K, msg = failing_step(lambda: tmrac.simulate(plant, ctrl, r=3.0, t_final=100.0))
    assert "non-finite" in msg
    assert 10 < K < 100_000
    # K is the first bad step: the same run stopped just before it is finite throughout ...
    res = tmrac.simulate(plant, ctrl, r=3.0, t_final=K * DT)
    assert res.n_steps == K and np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.x))
    assert np.abs(res.u[-1]) > 1e100  # ... and already blowing up.
    # With a limit the run stops earlier, at the first step past the limit.
    for max_abs in (1e3, 1e10):
        K_lim, msg = failing_step(
            lambda: tmrac.simulate(plant, ctrl, r=3.0, t_final=100.0, max_abs=max_abs)
        )
        assert "max_abs" in msg and K_lim < K
        assert K_lim == first_exceeding(res, max_abs)


@pytest.mark.parametrize("max_abs_fraction", [0.5, 0.9])
def test_simulate_max_abs_on_a_converging_loop(max_abs_fraction):
    plant = tmrac.LinearPlant([[1.0]], [0.5])
    ctrl = make_sf("example1")
    full = tmrac.simulate(plant, ctrl, r=3.0, t_final=10.0)  # no limit: fine
    max_abs = max_abs_fraction * max(np.abs(full.u).max(), np.abs(full.x).max())
    K, msg = failing_step(lambda: tmrac.simulate(plant, ctrl, r=3.0, t_final=10.0, max_abs=max_abs))
    assert K == first_exceeding(full, max_abs) and "max_abs" in msg
    # The controller is left usable: a new run without the limit gives the same numbers.
    again = tmrac.simulate(plant, ctrl, r=3.0, t_final=10.0)
    np.testing.assert_array_equal(again.u, full.u)


def test_simulate_max_abs_output_feedback():
    plant = tmrac.LinearPlant.from_transfer_function(*EX2_PLANT)
    ctrl = make_of()
    full = tmrac.simulate(plant, ctrl, r=-2.0, t_final=10.0)
    max_abs = 0.7 * np.abs(full.u).max()
    K, _ = failing_step(lambda: tmrac.simulate(plant, ctrl, r=-2.0, t_final=10.0, max_abs=max_abs))
    assert K == first_exceeding(full, max_abs, output=True)


def test_failed_simulate_keeps_the_band():
    plant = tmrac.LinearPlant([[1.0]], [0.5])
    ctrl = make_sf("example1", sign=-1)
    ctrl.tube = (-0.3, 0.7)
    n = 100_000
    failing_step(
        lambda: tmrac.simulate(
            plant, ctrl, r=3.0, t_final=n * DT, tube=(np.full(n, -2.0), np.full(n, 2.0))
        )
    )
    assert ctrl.tube == (-0.3, 0.7)
