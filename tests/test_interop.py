"""python-control bridge: its models in, tmrac controllers out as discrete-time I/O systems."""

import numpy as np
import pytest

import tmrac
from tmrac import InvalidParameterError, interop
from tmrac.examples import EXAMPLE1, EXAMPLE2

control = pytest.importorskip("control")


def closed_loop(ctrl, plant, n_meas):
    sysc, xc0 = interop.to_control(ctrl, name="ctrl")
    sysp = interop.plant_to_control(plant, ctrl.dt, name="plant")
    meas = ["y"] if n_meas == 0 else [f"x[{i}]" for i in range(n_meas)]
    conns = [[f"ctrl.{m}", f"plant.{m}"] for m in meas] + [["plant.u", "ctrl.u"]]
    cl = control.interconnect(
        [sysc, sysp],
        connections=conns,
        inplist=["ctrl.r"],
        outlist=["ctrl.u"] + [f"plant.{m}" for m in meas],
    )
    return cl, np.concatenate([xc0, plant.x0])


def test_example1_discrete_time_bridge_reproduces_simulate():
    p = EXAMPLE1
    ref = tmrac.ReferenceModel([[p["a_r"]]], [p["b_r"]])
    plant = tmrac.LinearPlant([[p["a"]]], [p["b"]])
    ctrl = tmrac.StateFeedbackTMRAC(
        ref, dt=p["dt"], tube=p["tube"], gamma_i=p["gamma_i"], gamma_p=p["gamma_p"], Q=p["Q"]
    )
    steps = 2000
    t = np.arange(steps) * p["dt"]
    r = 3.0 * np.sign(np.sin(2 * np.pi * t / 0.7) + 1e-12)
    cl, x0 = closed_loop(ctrl, plant, 1)
    resp = control.input_output_response(cl, t, U=r, X0=x0)
    res = tmrac.simulate(plant, ctrl, r=r, t_final=steps * p["dt"])
    np.testing.assert_allclose(resp.outputs[0], res.u, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(resp.outputs[1], res.x[:, 0], rtol=1e-9, atol=1e-9)
    assert np.ptp(res.uc) > 0.5  # the tube was active


def test_example2_discrete_time_bridge_reproduces_simulate():
    p = EXAMPLE2
    ref = tmrac.ReferenceModel.from_control(control.tf(p["ref_num"], p["ref_den"]))
    plant = tmrac.LinearPlant.from_control(control.tf([1.0, 3.0], [1.0, 3.0, -10.0]))
    ctrl = tmrac.OutputFeedbackTMRAC(
        ref,
        order=2,
        lam=p["lam"],
        dt=p["dt"],
        tube=p["tube"],
        gamma_i=p["gamma_i"],
        gamma_p=p["gamma_p"],
    )
    steps = 2000
    t = np.arange(steps) * p["dt"]
    cl, x0 = closed_loop(ctrl, plant, 0)
    resp = control.input_output_response(cl, t, U=np.full(steps, p["r"]), X0=x0)
    res = tmrac.simulate(plant, ctrl, r=p["r"], t_final=steps * p["dt"])
    np.testing.assert_allclose(resp.outputs[0], res.u, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(resp.outputs[1], res.y, rtol=1e-9, atol=1e-9)


def test_to_control_leaves_the_controller_untouched():
    ref = tmrac.ReferenceModel([[-5.0]], [2.0])
    ctrl = tmrac.StateFeedbackTMRAC(ref, dt=1e-3, tube=(-1, 1), gamma_i=9.0)
    before = ctrl.get_state()
    sysc, x0 = interop.to_control(ctrl)
    control.input_output_response(sysc, np.arange(10) * 1e-3, U=np.ones((2, 10)), X0=x0)
    after = ctrl.get_state()
    for k in ("xr", "theta_i"):
        np.testing.assert_array_equal(before[k], after[k])


def test_to_control_of_a_mimo_controller_says_what_it_does_not_take():
    from tmrac import examples

    _, mimo = examples._example3_loop(1e-3)
    with pytest.raises(InvalidParameterError, match=r"^ctrl: to_control takes a single-input"):
        interop.to_control(mimo)
    with pytest.raises(InvalidParameterError, match=r"^ctrl: expected a tmrac controller, got str"):
        interop.to_control("ctrl")


def test_transfer_function_plant_equals_coefficients():
    ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    ctrl = tmrac.OutputFeedbackTMRAC(
        ref, order=2, lam=[1.0, 2.0], dt=1e-3, tube=(-1, 1), gamma_i=5.0, gamma_p=0.5
    )
    a = tmrac.simulate(control.tf([1.0, 3.0], [1.0, 3.0, -10.0]), ctrl, r=-2.0, t_final=2.0)
    b = tmrac.simulate(
        tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0]),
        ctrl,
        r=-2.0,
        t_final=2.0,
    )
    np.testing.assert_array_equal(a.y, b.y)
    # A state-space form of the same plant: same output to rounding.
    c = tmrac.simulate(
        control.ss(control.tf([1.0, 3.0], [1.0, 3.0, -10.0])), ctrl, r=-2.0, t_final=2.0
    )
    np.testing.assert_allclose(c.y, b.y, rtol=1e-8, atol=1e-10)
    # And as a reference model.
    ref2 = tmrac.ReferenceModel.from_control(control.tf([1.0], [1.0, 1.0]))
    np.testing.assert_array_equal(ref2.A, ref.A)


def test_state_space_plant_and_reference_for_state_feedback():
    A, b = np.array([[0.0, 1.0], [2.0, -1.0]]), np.array([0.0, 1.0])
    Ar = np.array([[0.0, 1.0], [-4.0, -3.0]])
    ctrl = tmrac.StateFeedbackTMRAC(
        control.ss(Ar, [[0.0], [4.0]], np.eye(2), np.zeros((2, 1))),
        dt=1e-3,
        tube=(-1, 1),
        gamma_i=5.0,
    )
    a = tmrac.simulate(control.ss(A, b[:, None], [[1.0, 0.0]], [[0.0]]), ctrl, r=1.0, t_final=1.0)
    b_ = tmrac.simulate(tmrac.LinearPlant(A, b), ctrl, r=1.0, t_final=1.0)
    np.testing.assert_array_equal(a.x, b_.x)


def test_bad_control_models_rejected():
    ref = tmrac.ReferenceModel([[-5.0]], [2.0])
    ctrl = tmrac.StateFeedbackTMRAC(ref, dt=1e-3, tube=(-1, 1), gamma_i=9.0)
    with pytest.raises(InvalidParameterError, match=r"^plant\b.*transfer function"):
        tmrac.simulate(control.tf([0.5], [1.0, -1.0]), ctrl, r=1.0, t_final=0.1)
    with pytest.raises(InvalidParameterError, match=r"^reference\b"):
        tmrac.StateFeedbackTMRAC(control.tf([2.0], [1.0, 5.0]), dt=1e-3, tube=None, gamma_i=1.0)
    with pytest.raises(InvalidParameterError, match=r"continuous"):
        tmrac.LinearPlant.from_control(control.tf([1.0], [1.0, 0.5], dt=0.1))
    with pytest.raises(InvalidParameterError, match=r"SISO"):
        tmrac.LinearPlant.from_control(
            control.ss(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))
        )
    with pytest.raises(InvalidParameterError, match=r"strictly proper"):
        tmrac.LinearPlant.from_control(control.ss([[-1.0]], [[1.0]], [[1.0]], [[1.0]]))
