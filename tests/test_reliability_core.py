"""Issue #18, items 6, 7 and 8: set_state inside the projection set, parameters of the wrong
type, overflowing checks, zoh beyond its accuracy, and hedging on a plant past its reach."""

import re

import numpy as np
import pytest

import tmrac
from tmrac._arrays import InvalidParameterTypeError
from tmrac.examples import EXAMPLE1 as EX1


def reference():
    return tmrac.ReferenceModel(A=[[EX1["a_r"]]], b=[EX1["b_r"]])


def controller(**kw):
    args = dict(
        dt=EX1["dt"],
        tube=EX1["tube"],
        gamma_c=EX1["gamma_c"],
        eps=EX1["eps"],
        gamma_i=EX1["gamma_i"],
        gamma_p=EX1["gamma_p"],
        Q=EX1["Q"],
    )
    args.update(kw)
    return tmrac.StateFeedbackTMRAC(reference(), **args)


def plant():
    return tmrac.LinearPlant(A=[[EX1["a"]]], b=[EX1["b"]], x0=[EX1["y0"]])


# ---- item 6: set_state keeps theta_I in the projection set ----------------------------------


@pytest.mark.parametrize(
    "robust, theta_i",
    [
        (dict(theta_max=1.0), [3.0, 3.0]),
        (dict(theta_box=([-1.0, -1.0], [1.0, 1.0])), [0.0, 5.0]),
        (dict(theta_box=(-1.0, 1.0)), [-1.5, 0.0]),
    ],
)
def test_set_state_refuses_theta_i_outside_the_projection_set(robust, theta_i):
    ctrl = controller(**robust)
    ctrl.step(np.array([0.2]), 1.0)
    before = ctrl.get_state()
    bad = dict(before, theta_i=np.array(theta_i))
    with pytest.raises(tmrac.InvalidParameterError, match="theta_i") as info:
        ctrl.set_state(bad)
    assert info.value.parameter == "state.theta_i"
    after = ctrl.get_state()
    for key in ("xr", "theta_i", "theta_c", "u"):
        np.testing.assert_array_equal(after[key], before[key])


@pytest.mark.parametrize("kind", ["state", "output"])
def test_set_state_round_trips_a_projected_state(kind):
    """A state the projection put on the ball's surface (norm a few ulps over it) restores."""
    if kind == "state":
        ctrl = controller(theta_max=0.3)
        plant_ = plant()
    else:
        ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0], c=[1.0])
        ctrl = tmrac.OutputFeedbackTMRAC(
            ref, order=1, lam=None, dt=1e-3, tube=(-1, 1), gamma_i=9.0, theta_max=0.3
        )
        plant_ = tmrac.LinearPlant(A=[[1.0]], b=[0.5], c=[1.0])
    tmrac.simulate(plant_, ctrl, r=3.0, t_final=0.5)
    state = ctrl.get_state()
    assert np.linalg.norm(state["theta_i"]) == pytest.approx(0.3, rel=1e-12)  # on the surface
    fresh = controller(theta_max=0.3) if kind == "state" else ctrl
    fresh.set_state(state)
    np.testing.assert_array_equal(fresh.get_state()["theta_i"], state["theta_i"])


# ---- item 7: wrong types, overflowing checks --------------------------------------------


@pytest.mark.parametrize(
    "name, value",
    [
        ("dt", "0.001"),
        ("dt", True),
        ("dt", np.bool_(True)),
        ("dt", None),
        ("dt", 1e-3 + 0j),
        ("gamma_c", np.complex128(1.0 + 2.0j)),
        ("gamma_i", np.array([[9.0 + 1.0j, 0], [0, 9.0]])),
        ("gamma_i", "9"),
        ("gamma_p", [[0.6, "0"], [0, 0.6]]),
        ("theta0", [True, False]),
        ("tube", "12"),
        ("tube", ("-1", 1.0)),
        ("eps", [0.5]),
    ],
)
def test_non_numbers_are_a_type_error_naming_the_parameter(name, value):
    if name == "eps":  # a shape error stays a plain InvalidParameterError, not a type error
        with pytest.raises(tmrac.InvalidParameterError, match="^eps:") as info:
            controller(eps=value)
        assert not isinstance(info.value, TypeError)
        return
    with pytest.raises(TypeError, match=f"^{name}:") as info:
        controller(**{name: value})
    assert isinstance(info.value, InvalidParameterTypeError)
    assert isinstance(info.value, tmrac.InvalidParameterError)  # and a ValueError
    assert info.value.parameter == name


def test_none_says_a_number_was_expected():
    with pytest.raises(TypeError, match="dt: expected a number, got None"):
        controller(dt=None)


def test_real_numbers_of_every_kind_still_work():
    a = controller(dt=np.float32(1e-3), gamma_i=np.int64(9), eps=np.float64(0.5), gamma_c=1)
    b = controller()
    assert a.dt == pytest.approx(b.dt)
    np.testing.assert_array_equal(a.get_state()["theta_i"], b.get_state()["theta_i"])


@pytest.mark.parametrize(
    "box, match",
    [
        (([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]), "theta_box lower: expected 2 entries, got 3"),
        (([-1.0, -1.0], [1.0, 1.0, 1.0]), "theta_box upper: expected 2 entries, got 3"),
        (([[-1.0, -1.0]], [1.0, 1.0]), "theta_box lower: expected a vector"),
    ],
)
def test_wrong_size_theta_box_is_named(box, match):
    with pytest.raises(tmrac.InvalidParameterError, match=match):
        controller(theta_box=box)


@pytest.mark.parametrize("name", ["gamma_i", "Q"])
def test_huge_gain_says_the_entries_are_too_large(name):
    with pytest.raises(tmrac.InvalidParameterError, match=f"^{name}: has entries too large"):
        controller(**{name: 1e308})


def test_zoh_refuses_non_finite_input():
    with pytest.raises(tmrac.InvalidParameterError, match="^A: has non-finite"):
        tmrac.zoh(np.array([[np.nan]]), np.array([1.0]), 1e-3)
    with pytest.raises(tmrac.InvalidParameterError, match="^b: has non-finite"):
        tmrac.zoh(np.array([[-1.0]]), np.array([np.inf]), 1e-3)


@pytest.mark.parametrize("h", [1e7, 1e20, 1e300])
def test_zoh_refuses_a_step_beyond_its_accuracy(h):
    with pytest.raises(tmrac.InvalidParameterError, match="^dt: .*exceeds 1e\\+06"):
        tmrac.zoh(np.array([[-1.0]]), np.array([1.0]), h)


def test_zoh_accurate_up_to_its_bound():
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    b = np.array([0.0, 1.0])
    h = 1e6 / np.abs(A).sum(axis=0).max()  # at the bound
    _, gamma = tmrac.zoh(A, b, h)
    np.testing.assert_allclose(gamma, -np.linalg.solve(A, b), rtol=0, atol=1e-10)


def test_zoh_refuses_an_overflowing_exponential():
    with pytest.raises(tmrac.InvalidParameterError, match="^A: e\\^\\{A dt\\} overflows"):
        tmrac.zoh(np.array([[1.0]]), np.array([1.0]), 1000.0)


def test_controller_refuses_a_huge_dt():
    with pytest.raises(tmrac.InvalidParameterError, match="^dt:"):
        controller(dt=1e300)


# ---- item 8: hedging on a plant past its reach --------------------------------------------


def test_hedged_runaway_is_reported_as_control_lost():
    ctrl = controller(u_max=2.0, hedge=True)
    with pytest.raises(tmrac.SimulationError, match="control_lost") as info:
        tmrac.simulate(plant(), ctrl, r=3.0, t_final=10.0)
    step = int(re.search(r"step (\d+)", str(info.value)).group(1))
    # the command passes 51 u_max at 5.57 s, before the unbounded hedge blew up (~6 s)
    assert 4.0 < step * EX1["dt"] < 5.9


@pytest.mark.parametrize("hedge", [True, False])
def test_hedged_reference_model_stays_bounded_when_the_plant_runs_away(hedge):
    """Stepped by hand past the loss: the plant runs off, the controller's own state does not
    (before: x_r = 1e190 at 6 s with the hedge, then a non-finite u)."""
    ctrl = controller(u_max=2.0, hedge=hedge)
    phi, gamma = tmrac.zoh(np.array([[EX1["a"]]]), np.array([EX1["b"]]), EX1["dt"])
    x = np.zeros(1)
    lost_at, peak_xr = None, 0.0
    for k in range(8000):  # 8 s: past the loss at 5.6 s
        u = ctrl.step(x, 3.0)
        assert ctrl.ok and abs(u) <= 2.0
        if lost_at is None and ctrl.status != tmrac.StepStatus.ok:
            lost_at = k
        peak_xr = max(peak_xr, abs(ctrl.xr[0]))
        x = phi @ x + gamma * u
    control_lost = tmrac.StepStatus.control_lost
    if hedge:
        assert lost_at is not None and ctrl.status == control_lost
    else:  # without a hedge a command beyond the limit is wind-up, not reported (as before)
        assert lost_at is None
    assert x[0] > 100.0  # the plant is lost either way (measured 420-530 at 8 s)
    if hedge:
        # |x_r| <= |b_r/a_r| (|r| + |u_c| + 50 u_max / eps) = 0.4 (3 + 1 + 200) = 81.6
        assert peak_xr < 0.4 * 204
    assert np.isfinite(ctrl.get_state()["theta_i"]).all()
