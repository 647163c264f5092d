"""Persistence: get_state/set_state and pickle continue a run bit for bit; bad states are refused.

A run stopped at a random step, saved, restored into a fresh controller and continued must
give exactly (assert_array_equal) the numbers of the uninterrupted run, for state and
output feedback, tube and classical, also when the band was moved before or after the stop.
A state that does not fit must be refused with an error naming the field, leaving the
controller exactly as it was.
"""

import copy
import json
import math
import pickle

import numpy as np
import pytest
from scipy_reference import zoh

import tmrac
from tmrac import InvalidParameterError

DT = 1e-3
STEPS = 4000
RNG = np.random.default_rng(20130412)
SPLITS = sorted(int(k) for k in RNG.integers(1, STEPS - 1, size=3))  # seeded random stops

AR, BR = np.array([[0.0, 1.0], [-6.0, -5.0]]), np.array([0.0, 3.0])
THR, THX = 1.5, np.array([-2.0, 1.0])  # matched plant: A = A_r - b θx*ᵀ, b = b_r/θr*
SF_PLANT = (AR - np.outer(BR / THR, THX), BR / THR)


def make_sf(tube=(-1.0, 1.0), **kw):
    args = dict(
        dt=DT,
        tube=tube,
        gamma_i=[[8.0, 1.0, 0.0], [1.0, 6.0, 0.5], [0.0, 0.5, 4.0]],
        gamma_p=0.3,
        gamma_c=2.0,
        eps=0.4,
        Q=np.diag([2.0, 1.0]),
        theta0=[0.1, 0.0, 0.5],
        theta_c0=0.3,
        sign=1,
        xr0=[0.2, -0.1],
    )
    args.update(kw)
    return tmrac.StateFeedbackTMRAC(tmrac.ReferenceModel(A=AR, b=BR), **args)


def make_sf1(**kw):
    return tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=[[-5.0]], b=[2.0]),
        dt=DT,
        tube=(-1.0, 1.0),
        gamma_i=9.0,
        gamma_p=0.6,
        Q=5.0,
        **kw,
    )


OF_PLANT = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])


def make_of(tube=(-1.0, 1.0), **kw):
    args = dict(
        order=2,
        lam=[1.0, 2.0],
        dt=DT,
        tube=tube,
        gamma_i=5.0,
        gamma_p=0.5,
        gamma_c=1.5,
        eps=0.5,
        theta_c0=-0.2,
    )
    args.update(kw)
    return tmrac.OutputFeedbackTMRAC(
        tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0]), **args
    )


FAMILIES = {
    "state": (make_sf, zoh(*SF_PLANT, DT), lambda x: x),
    "output": (make_of, zoh(OF_PLANT.A, OF_PLANT.b, DT), lambda x: float(OF_PLANT.c @ x)),
}


def r_of(k):
    return 2.0 if (k // 1500) % 2 == 0 else -1.0  # a square wave: both band edges get used


def drive(ctrl, family, x, k0, k1, band_moves):
    """Steps k0..k1-1 of the closed loop; band_moves maps a step to the band set before it."""
    _, (Phi, Gam), observe = FAMILIES[family]
    rec = []
    for k in range(k0, k1):
        if k in band_moves and ctrl.tube_enabled:
            ctrl.tube = band_moves[k]
        u = ctrl.step(observe(x), r_of(k))
        assert ctrl.ok
        rec.append([u, ctrl.uc, ctrl.ua, ctrl.theta_c, *ctrl.theta])
        x = Phi @ x + Gam * u
    return np.array(rec).reshape(-1, 4 + ctrl.theta.size), x


def internal(c):
    out = [c.theta_i_state, np.array(c.theta_c_state), c.xr_state, np.array(c.u)]
    if isinstance(c, tmrac.OutputFeedbackTMRAC):
        out += [c.x1_state, c.x2_state]
    return out


def assert_states_equal(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], np.ndarray):
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        else:
            assert a[key] == b[key], key


def restore(how, ctrl, make, tube):
    if how == "set_state":
        fresh = make(tube=tube)
        fresh.set_state(ctrl.get_state())
        return fresh
    if how == "pickle":
        return pickle.loads(pickle.dumps(ctrl))
    if how == "deepcopy":
        return copy.deepcopy(ctrl)
    if how == "json":  # the state as plain JSON (exact: repr of a float round-trips)
        text = json.dumps(
            {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in ctrl.get_state().items()}
        )
        fresh = make(tube=tube)
        fresh.set_state(json.loads(text))
        return fresh
    raise AssertionError(how)


@pytest.mark.parametrize("split", SPLITS)
@pytest.mark.parametrize("how", ["set_state", "pickle", "deepcopy", "json"])
@pytest.mark.parametrize("tube", [(-1.0, 1.0), None], ids=["tube", "classical"])
@pytest.mark.parametrize("family", list(FAMILIES))
def test_restored_controller_continues_bit_for_bit(family, tube, how, split):
    make = FAMILIES[family][0]
    # The band moves once before the stop (it must travel with the state, since the fresh
    # controller is built with the original band) and once after it.
    moves = {split // 2: (-0.4, 1.5), (split + STEPS) // 2: (0.2, 0.6)}
    x0 = np.zeros(2)
    full, x_full = drive(make(tube=tube), family, x0, 0, STEPS, moves)

    ctrl = make(tube=tube)
    head, x = drive(ctrl, family, x0, 0, split, moves)
    resumed = restore(how, ctrl, make, tube)
    assert resumed is not ctrl and resumed.tube == ctrl.tube
    assert_states_equal(resumed.get_state(), ctrl.get_state())
    tail, x_end = drive(resumed, family, x, split, STEPS, moves)
    np.testing.assert_array_equal(np.vstack([head, tail]), full)
    np.testing.assert_array_equal(x_end, x_full)
    # The original keeps going on its own too, unaffected by the copy.
    tail2, _ = drive(ctrl, family, x, split, STEPS, moves)
    np.testing.assert_array_equal(tail2, tail)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_pickle_keeps_strict_mode_and_configuration(family):
    make = FAMILIES[family][0]
    ctrl = make(strict=True)
    drive(ctrl, family, np.zeros(2), 0, 500, {})
    clone = pickle.loads(pickle.dumps(ctrl))
    assert clone.strict and type(clone) is type(ctrl)
    assert (clone.order, clone.dt, clone.sign, clone.eps, clone.tube) == (
        ctrl.order,
        ctrl.dt,
        ctrl.sign,
        ctrl.eps,
        ctrl.tube,
    )
    with pytest.raises(tmrac.BadSampleError):
        clone.step(np.full(2, math.nan) if family == "state" else math.nan, 1.0)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_get_state_is_a_copy_and_set_state_of_own_state_is_a_no_op(family):
    make = FAMILIES[family][0]
    a, b = make(), make()
    _, x = drive(a, family, np.zeros(2), 0, 700, {})
    drive(b, family, np.zeros(2), 0, 700, {})
    s = a.get_state()
    for key in ("xr", "theta_i", "x1", "x2"):
        s[key][...] = 99.0  # must not write through into the controller
    assert_states_equal(a.get_state(), b.get_state())
    a.set_state(a.get_state())
    np.testing.assert_array_equal(
        drive(a, family, x, 700, 1200, {})[0], drive(b, family, x, 700, 1200, {})[0]
    )


# ---------------------------------------------------------------- rejections


def adapted(family, tube=(-1.0, 1.0), steps=600, **kw):
    c = FAMILIES[family][0](tube=tube, **kw)
    drive(c, family, np.zeros(2), 0, steps, {})
    return c


def other_state(family, tube=(-1.0, 1.0)):
    """A valid state from elsewhere in the run, so a partly applied bad state would show."""
    return adapted(family, tube, steps=1700).get_state()


def mutated(state, **changes):
    s = dict(state)
    for key, value in changes.items():
        if value is DELETE:
            del s[key]
        else:
            s[key] = value
    return s


DELETE = object()


def rejections(family):
    s = other_state(family)
    n, m = 2, (3 if family == "state" else 4)
    nf = 0 if family == "state" else 1
    cases = [
        ("not a dict", list(s.items()), r"^state: expected a dict"),
        ("none", None, r"^state: expected a dict"),
        ("missing key", mutated(s, xr=DELETE), r"^state: missing keys \['xr'\]"),
        ("unknown key", mutated(s, extra=1.0), r"^state: .*unknown keys \['extra'\]"),
        ("wrong format", mutated(s, format="other.state"), r"^state: format/version"),
        ("wrong version", mutated(s, version=2), r"^state: format/version"),
        ("old version", mutated(s, version=0), r"^state: format/version"),
        ("wrong order field", mutated(s, order=3), r"^state: saved from .* of order 3"),
        ("xr too long", mutated(s, xr=np.zeros(n + 1)), r"^state\.xr"),
        ("xr as a row", mutated(s, xr=np.zeros((1, n))), r"^state\.xr"),
        ("xr 3-D", mutated(s, xr=np.zeros((n, 1, 1))), r"^state\.xr"),
        ("xr text", mutated(s, xr="abc"), r"^state\.xr"),
        ("theta_i too short", mutated(s, theta_i=np.zeros(m - 1)), r"^state\.theta_i"),
        ("x1 wrong size", mutated(s, x1=np.zeros(nf + 1)), r"^state\.x1"),
        ("x2 wrong size", mutated(s, x2=np.zeros(nf + 2)), r"^state\.x2"),
        ("xr NaN", mutated(s, xr=np.array([0.0, math.nan])), r"^state\.xr"),
        ("theta_i Inf", mutated(s, theta_i=np.r_[np.zeros(m - 1), math.inf]), r"^state\.theta_i"),
        ("theta_c NaN", mutated(s, theta_c=math.nan), r"^state\.theta_c"),
        ("theta_c array", mutated(s, theta_c=np.zeros(2)), r"^state\.theta_c"),
        ("u Inf", mutated(s, u=-math.inf), r"^state\.u"),
        ("u text", mutated(s, u="x"), r"^state\.u"),
        ("band NaN", mutated(s, tube=(math.nan, 1.0)), r"^state\.band"),
        ("band reversed", mutated(s, tube=(1.0, -1.0)), r"^state\.band"),
        ("band Inf", mutated(s, tube=(-1.0, math.inf)), r"^state\.band"),
        ("classical state", mutated(s, tube=None), r"^state\.tube"),
        # θ_c outside s (1 + θ_c) >= ε (s = +1, ε = 0.5 or 0.4): well outside, and one ulp
        # past the edge the controller itself uses.
        ("theta_c outside", mutated(s, theta_c=-0.9), r"^state\.theta_c.*projection"),
        (
            "theta_c one ulp out",
            mutated(s, theta_c=np.nextafter(edge(family), -math.inf)),
            r"^state\.theta_c.*projection",
        ),
    ]
    if family == "state":
        cases.append(("x1 given", mutated(s, x1=np.zeros(1)), r"^state\.x1"))
        cases.append(
            (
                "output-feedback state",
                other_state("output"),
                r"^state: saved from an OutputFeedbackTMRAC",
            )
        )
        cases.append(("order-1 state", _order1_state(), r"^state: saved from .* of order 1"))
    else:
        cases.append(("x1 NaN", mutated(s, x1=np.array([math.nan])), r"^state\.x1"))
        cases.append(("x2 Inf", mutated(s, x2=np.array([math.inf])), r"^state\.x2"))
        cases.append(
            (
                "state-feedback state",
                other_state("state"),
                r"^state: saved from a StateFeedbackTMRAC",
            )
        )
    return cases


def _order1_state():
    c = make_sf1()
    c.step([0.1], 1.0)
    return c.get_state()


def edge(family):
    """The controller's own edge of the projection set: θ_c0 far outside is clipped onto it."""
    return FAMILIES[family][0](theta_c0=-10.0).theta_c_state


def assert_refused(ctrl, twin, family, bad, match):
    before = ctrl.get_state()
    with pytest.raises(InvalidParameterError, match=match):
        ctrl.set_state(bad)
    assert_states_equal(ctrl.get_state(), before)
    for u, v in zip(internal(ctrl), internal(twin)):
        np.testing.assert_array_equal(u, v)
    assert ctrl.tube == twin.tube


@pytest.mark.parametrize("family", list(FAMILIES))
def test_bad_states_are_refused_and_change_nothing(family):
    ctrl, twin = adapted(family), adapted(family)
    assert issubclass(InvalidParameterError, ValueError)
    for _name, bad, match in rejections(family):
        assert_refused(ctrl, twin, family, bad, match)
    # Still the same controller: it steps on exactly as its untouched twin.
    _, x = drive(adapted(family), family, np.zeros(2), 0, 600, {})
    np.testing.assert_array_equal(
        drive(ctrl, family, x, 600, 900, {})[0], drive(twin, family, x, 600, 900, {})[0]
    )


@pytest.mark.parametrize("family", list(FAMILIES))
def test_projection_edge_itself_is_accepted(family):
    ctrl = adapted(family)
    e = edge(family)
    assert 1.0 + e >= ctrl.eps  # s = +1 here
    ctrl.set_state(mutated(ctrl.get_state(), theta_c=e))
    assert ctrl.theta_c_state == e


def test_projection_edge_negative_sign():
    # s = -1: the set is 1 + θ_c <= -ε, so the edge is approached from above.
    c = make_sf1(sign=-1, eps=0.5, theta_c0=10.0)
    e = c.theta_c_state
    assert -(1.0 + e) >= 0.5
    c.step([0.2], 1.0)
    twin = make_sf1(sign=-1, eps=0.5, theta_c0=10.0)
    twin.step([0.2], 1.0)
    for bad in (-1.4, np.nextafter(e, math.inf)):
        before = c.get_state()
        with pytest.raises(InvalidParameterError, match=r"^state\.theta_c"):
            c.set_state(mutated(before, theta_c=bad))
        assert_states_equal(c.get_state(), before)
    c.set_state(mutated(c.get_state(), theta_c=e))
    assert c.theta_c_state == e


@pytest.mark.parametrize("family", list(FAMILIES))
def test_tube_and_classical_states_do_not_mix(family):
    tube_ctrl, tube_twin = adapted(family), adapted(family)
    classical, classical_twin = adapted(family, tube=None), adapted(family, tube=None)
    assert_refused(classical, classical_twin, family, other_state(family), r"^state\.tube")
    assert_refused(tube_ctrl, tube_twin, family, other_state(family, tube=None), r"^state\.tube")
    # A classical state with a band in it is refused too.
    assert_refused(
        classical,
        classical_twin,
        family,
        mutated(other_state(family, tube=None), tube=(-1.0, 1.0)),
        r"^state\.tube",
    )


@pytest.mark.parametrize("bad", [(1.0,), ("low", 1.0), 3.0])
def test_malformed_band_in_state_names_the_state_field(bad):
    ctrl = adapted("state")
    with pytest.raises(InvalidParameterError, match=r"^state\.tube"):
        ctrl.set_state(mutated(ctrl.get_state(), tube=bad))
