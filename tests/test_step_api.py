"""The real-time call ctrl.step: same numbers as simulate, reset, bad samples."""

import math

import numpy as np
import pytest
from scipy_reference import zoh as zoh_plant

import tmrac


def example1_controller(**kw):
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    args = dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, gamma_c=1.0, eps=0.5, Q=5.0)
    args.update(kw)
    return tmrac.StateFeedbackTMRAC(ref, **args)


def manual_loop(ctrl, A, b, r, steps):
    Phi, Gam = zoh_plant(A, b, ctrl.dt)
    x = np.zeros(A.shape[0])
    rec = {k: [] for k in ("u", "uc", "ua", "S", "theta_c", "theta", "e", "xr", "omega")}
    for k in range(steps):
        u = ctrl.step(x, r[k])
        assert ctrl.status == tmrac.StepStatus.ok and u == ctrl.u
        for name in rec:
            rec[name].append(np.copy(getattr(ctrl, name)))
        x = Phi @ x + Gam * u
    return {k: np.array(v) for k, v in rec.items()}


@pytest.mark.parametrize("tube", [(-1.0, 1.0), None])
def test_step_by_step_equals_simulate(tube):
    steps = 3000
    r = 3.0 * np.sign(np.sin(np.arange(steps) * 1e-3 * 2 * np.pi / 1.5) + 1e-9)
    ctrl = example1_controller(tube=tube)
    res = tmrac.simulate(tmrac.LinearPlant([[1.0]], [0.5]), ctrl, r=r, t_final=3.0)
    ctrl.reset()
    man = manual_loop(ctrl, np.array([[1.0]]), np.array([0.5]), r, steps)
    for name in ("u", "uc", "ua", "S", "theta_c"):
        np.testing.assert_allclose(man[name], getattr(res, name), rtol=1e-13, atol=1e-13)
    for name in ("theta", "e", "xr", "omega"):
        np.testing.assert_allclose(man[name], getattr(res, name), rtol=1e-13, atol=1e-13)


def test_reset_restarts_identically():
    ctrl = example1_controller(theta0=[0.3, -0.2], theta_c0=0.1, xr0=[0.5])
    plant = tmrac.LinearPlant([[1.0]], [0.5], x0=[0.2])
    a = tmrac.simulate(plant, ctrl, r=2.0, t_final=1.0)
    assert not np.allclose(ctrl.theta_i_state, [0.3, -0.2])  # it adapted
    b = tmrac.simulate(plant, ctrl, r=2.0, t_final=1.0)  # simulate resets first
    np.testing.assert_array_equal(a.u, b.u)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.theta_i_state, [0.3, -0.2])
    assert ctrl.theta_c_state == 0.1
    np.testing.assert_array_equal(ctrl.xr_state, [0.5])
    assert a.xr[0, 0] == 0.5 and a.x[0, 0] == 0.2


def test_infeasible_theta_c0_is_clipped_per_spec():
    # SPEC §5: theta_c,0 is clipped into s(1 + theta_c) >= eps.
    assert example1_controller(theta_c0=-0.9, eps=0.5).theta_c_state == pytest.approx(-0.5)
    assert example1_controller(sign=-1, eps=0.5).theta_c_state == pytest.approx(-1.5)


@pytest.mark.parametrize("bad", [(math.nan, 1.0), (0.1, math.nan), (math.inf, 1.0)])
def test_bad_sample_leaves_state_untouched(bad):
    ctrl = example1_controller()
    good_u = [ctrl.step([0.1 * k], 3.0) for k in range(5)][-1]
    before = (ctrl.theta_i_state, ctrl.theta_c_state, ctrl.xr_state)
    u = ctrl.step([bad[0]], bad[1])
    assert ctrl.status == tmrac.StepStatus.invalid_input and not ctrl.ok
    assert u == good_u
    np.testing.assert_array_equal(ctrl.theta_i_state, before[0])
    assert ctrl.theta_c_state == before[1]
    np.testing.assert_array_equal(ctrl.xr_state, before[2])
    ctrl.step([0.5], 3.0)
    assert ctrl.ok


def test_bad_sample_before_any_step_returns_zero():
    ctrl = example1_controller()
    assert ctrl.step([math.nan], 1.0) == 0.0


def test_diverging_loop_raises_with_step():
    # A huge initial state overflows u within a few steps.
    ctrl = example1_controller(gamma_i=1e6)
    plant = tmrac.LinearPlant([[1.0]], [0.5], x0=[1e150])
    with pytest.raises(tmrac.SimulationError, match=r"^step \d+"):
        tmrac.simulate(plant, ctrl, r=1.0, t_final=1.0)


def _loops():
    """(plant, controller, r) of each loop kind simulate runs: state and output feedback,
    several inputs, and a plant advanced in Python (NonlinearPlant by f)."""
    from tmrac import examples

    sf = (tmrac.LinearPlant([[1.0]], [0.5]), example1_controller(), 3.0)
    of_ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    of = (
        tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0]),
        tmrac.OutputFeedbackTMRAC(
            of_ref, order=2, lam=[1.0, 2.0], dt=1e-3, tube=(-1, 1), gamma_i=5.0, gamma_p=0.5
        ),
        -2.0,
    )
    mimo = (*examples._example3_loop(1e-3), [1.0, -1.0])
    python_f = (
        tmrac.NonlinearPlant(f=lambda t, x, u: x + 0.5 * u, x0=[0.0]),
        example1_controller(),
        3.0,
    )
    return {"sf": sf, "of": of, "mimo": mimo, "python_f": python_f}


@pytest.mark.parametrize("kind", ["sf", "of", "mimo", "python_f"])
def test_summary_of_a_decimated_run_is_over_every_step(kind):
    """record_every > 1 keeps some rows, but the loop sums the metrics over every step: the
    summary is the full run's (peak exact; the sums in another order: 1e-12), also when only
    step 0 was recorded; effort() gives the whole run's."""
    plant, ctrl, r = _loops()[kind]
    full_run = tmrac.simulate(plant, ctrl, r, 1.7)
    full = full_run.summary()
    assert set(full) == {"peak_abs_u", "effort_1s", "effort_total", "final_abs_e"}
    for every in (7, 100, 1700, 5000):
        thin_run = tmrac.simulate(plant, ctrl, r, 1.7, record_every=every)
        thin = thin_run.summary()
        assert set(thin) == set(full), every
        assert thin["peak_abs_u"] == full["peak_abs_u"], every
        for key in ("effort_1s", "effort_total", "final_abs_e"):
            assert thin[key] == pytest.approx(full[key], rel=1e-12, abs=0), (every, key)
        assert thin_run.effort() == pytest.approx(full_run.effort(), rel=1e-12)
        with pytest.raises(tmrac.InvalidParameterError, match="^record_every: effort needs"):
            thin_run.effort(1.0)


def test_submodules_load_on_first_use():
    import importlib

    assert tmrac.examples is importlib.import_module("tmrac.examples")
    assert callable(tmrac.examples.example1)
    with pytest.raises(AttributeError):
        tmrac.no_such_module


def test_zero_b_r_rejected():
    with pytest.raises(tmrac.InvalidParameterError, match=r"^b_r\b"):
        tmrac.ReferenceModel([[-1.0]], [0.0])


@pytest.mark.parametrize("bad", ["2", None, True, 1 + 2j, np.complex128(1.0), [1.0]])
def test_step_scalar_inputs_must_be_real_numbers(bad):
    """y and r of a step: a named error, not pybind11's list of overloads nor a silent cast;
    the controller is untouched."""
    from tmrac import examples

    _, of = examples._example2_loop(1e-3)
    sf = example1_controller()
    calls = [(of, "y", lambda: of.step(bad, 0.0)), (of, "r", lambda: of.step(0.0, bad))]
    calls.append((sf, "r", lambda: sf.step(np.zeros(1), bad)))
    for ctrl, name, call in calls:
        before = ctrl.get_state()
        with pytest.raises(tmrac.InvalidParameterError, match=rf"^{name}: expected a real number"):
            call()
        after = ctrl.get_state()
        assert before.keys() == after.keys()
        for key in before:
            np.testing.assert_array_equal(np.asarray(after[key]), np.asarray(before[key]))


@pytest.mark.parametrize("good", [2, np.float32(2.0), np.int64(2), np.float64(2.0)])
def test_step_takes_any_real_number(good):
    from tmrac import examples

    _, a = examples._example2_loop(1e-3)
    _, b = examples._example2_loop(1e-3)
    assert a.step(0.5, good) == b.step(0.5, 2.0)
    assert example1_controller().step(np.zeros(1), good) == example1_controller().step(
        np.zeros(1), 2.0
    )


def _same_state(a, b):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)


def test_a_huge_finite_update_is_projected_onto_the_ball_not_zeroed():
    """x = 1e80 gives a finite update of about 1e157, whose sum of squares overflows: the ball
    projection (theta_max) must put theta_I on the sphere in the update's direction. It used
    to divide the radius by an infinite norm and set theta_I to 0."""
    from tmrac import examples

    p = examples.EXAMPLE1
    ref = tmrac.ReferenceModel(A=[[p["a_r"]]], b=[p["b_r"]])
    ctrl = tmrac.StateFeedbackTMRAC(
        ref, dt=1e-3, tube=p["tube"], gamma_i=p["gamma_i"], gamma_p=p["gamma_p"], Q=p["Q"],
        gamma_c=p["gamma_c"], eps=p["eps"], theta_max=10.0,
    )  # fmt: skip
    ctrl.step(np.array([1e80]), 3.0)
    assert ctrl.status == tmrac.StepStatus.ok
    theta_i = np.asarray(ctrl.get_state()["theta_i"])
    big = np.max(np.abs(theta_i))
    assert big * np.linalg.norm(theta_i / big) == pytest.approx(10.0, rel=1e-14)
    # the update is -h s gamma_i S omega with omega = [x, r], S = e P b_r > 0 for x > 0: its
    # direction is (-1, -3e-80), so theta_I is (-10, -3e-79) up to rounding
    assert theta_i[0] == pytest.approx(-10.0, rel=1e-14)
    assert theta_i[1] / theta_i[0] == pytest.approx(3.0 / 1e80, rel=1e-12)


@pytest.mark.parametrize("kind", ["state", "output", "mimo"])
def test_a_finite_sample_whose_update_overflows_is_refused(kind):
    """A huge but finite sample (1e160) gives a finite u, but the adaptive update S omega
    overflows to inf: the step is refused (invalid_output, the last good u, no state
    changed), as a non-finite u is, and the controller goes on as if it had not happened."""
    from tmrac import examples

    if kind == "state":
        make = lambda: examples._example1_loop(1e-3)[1]  # noqa: E731
        good, huge = (np.array([1.0]), 3.0), (np.array([1e160]), 3.0)
    elif kind == "output":
        make = lambda: examples._example2_loop(1e-3)[1]  # noqa: E731
        good, huge = (1.0, -2.0), (1e160, -2.0)
    else:
        make = lambda: examples._example3_loop(1e-3)[1]  # noqa: E731
        good = (np.array([0.1, 0.0, -0.1, 0.0]), np.array([1.0, -1.0]))
        huge = (np.array([1e160, 0.0, 0.0, 0.0]), good[1])
    ctrl, twin = make(), make()
    u_last = np.copy(ctrl.step(*good))
    twin.step(*good)
    before = ctrl.get_state()
    u = ctrl.step(*huge)
    assert ctrl.status == tmrac.StepStatus.invalid_output
    np.testing.assert_array_equal(u, u_last)
    _same_state(ctrl.get_state(), before)
    for _ in range(5):  # then exactly as the controller that never saw the sample
        np.testing.assert_array_equal(ctrl.step(*good), twin.step(*good))
        assert ctrl.status == tmrac.StepStatus.ok
    _same_state(ctrl.get_state(), twin.get_state())
    if kind == "state":
        strict = example1_controller(strict=True)
        strict.step(*good)
        with pytest.raises(tmrac.BadSampleError):
            strict.step(*huge)
