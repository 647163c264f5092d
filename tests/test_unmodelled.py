"""Multiplicative unmodelled dynamics (31) for state and output feedback, checked against
an augmented plant built independently with SciPy."""

import numpy as np
import pytest
from scipy.signal import tf2ss
from scipy_reference import zoh

import tmrac
from tmrac import InvalidParameterError

# 1 + Delta_m = 900 / (s^2 + 42 s + 900): a fast, well damped actuator. (One at 10 rad/s
# makes Example 1's loop diverge without robust terms.)
DELTA = ([-1.0, -42.0, 0.0], [1.0, 42.0, 900.0])


def augmented(A, b, actuator_num, actuator_den):
    """Plant driven through the actuator, from SciPy's own realisation of it."""
    Aa, Ba, Ca, Da = tf2ss(actuator_num, actuator_den)
    n, m = A.shape[0], Aa.shape[0]
    A_full = np.block([[A, b[:, None] @ Ca], [np.zeros((m, n)), Aa]])
    b_full = np.r_[b * Da[0, 0], Ba[:, 0]]
    return A_full, b_full


def example1_ctrl(**kw):
    ref = tmrac.ReferenceModel([[-5.0]], [2.0])
    return tmrac.StateFeedbackTMRAC(
        ref, dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, Q=5.0, **kw
    )


def test_state_feedback_measures_the_modelled_state_of_the_augmented_plant():
    A, b = np.array([[1.0]]), np.array([0.5])
    plant = tmrac.LinearPlant(A, b, unmodelled=DELTA)
    assert plant.order == 3 and plant.modelled.order == 1
    ctrl = example1_ctrl()
    steps = 4000
    r = 3.0 * np.sign(np.sin(np.arange(steps) * 1e-3 * 2.0) + 1e-12)
    res = tmrac.simulate(plant, ctrl, r=r, t_final=steps * 1e-3, d=0.2)
    # Independent loop: SciPy's realisation of the actuator, our own ZOH, ctrl.step on x[:1].
    Phi, Gam = zoh(*augmented(A, b, [900.0], DELTA[1]), 1e-3)
    ctrl.reset()
    x = np.zeros(3)
    u = np.empty(steps)
    for k in range(steps):
        u[k] = ctrl.step(x[:1], r[k])
        x = Phi @ x + Gam * (u[k] + 0.2)
    np.testing.assert_allclose(res.u, u, rtol=1e-9, atol=1e-10)
    assert res.x.shape == (steps, 1)
    # The actuator matters: the same loop without it differs.
    bare = tmrac.simulate(
        tmrac.LinearPlant(A, b), example1_ctrl(), r=r, t_final=steps * 1e-3, d=0.2
    )
    assert np.max(np.abs(bare.u - res.u)) > 1e-2


def test_zero_delta_is_the_plain_plant():
    A, b = np.array([[0.0, 1.0], [2.0, -1.0]]), np.array([0.0, 1.0])
    ref = tmrac.ReferenceModel([[0.0, 1.0], [-4.0, -3.0]], [0.0, 4.0])
    ctrl = tmrac.StateFeedbackTMRAC(ref, dt=1e-3, tube=(-1, 1), gamma_i=5.0)
    a = tmrac.simulate(tmrac.LinearPlant(A, b), ctrl, r=1.0, t_final=2.0)
    z = tmrac.simulate(
        tmrac.LinearPlant(A, b, unmodelled=([0.0], [1.0, 50.0])), ctrl, r=1.0, t_final=2.0
    )
    np.testing.assert_allclose(z.x, a.x, rtol=1e-12, atol=1e-14)


def test_output_feedback_transfer_function_with_unmodelled_dynamics():
    # y = (s+3)/(s^2+3s-10) * 900/(s^2+42s+900) u, against SciPy's realisation of the product.
    plant = tmrac.LinearPlant.from_transfer_function(
        [1.0, 3.0], [1.0, 3.0, -10.0], unmodelled=DELTA
    )
    num, den = plant.transfer_function()
    np.testing.assert_allclose(num, np.polymul([1.0, 3.0], [900.0]), rtol=1e-10)
    np.testing.assert_allclose(den, np.polymul([1.0, 3.0, -10.0], DELTA[1]), rtol=1e-10)
    ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    ctrl = tmrac.OutputFeedbackTMRAC(
        ref, order=2, lam=[1.0, 2.0], dt=1e-3, tube=(-1, 1), gamma_i=5.0, gamma_p=0.5, sigma=0.05
    )
    res = tmrac.simulate(plant, ctrl, r=-1.0, t_final=3.0)
    A, B, C, _ = tf2ss(num, den)
    Phi, Gam = zoh(A, B[:, 0], 1e-3)
    ctrl.reset()
    x = np.zeros(A.shape[0])
    y = np.empty(res.n_steps)
    for k in range(res.n_steps):
        y[k] = (C @ x).item()
        x = Phi @ x + Gam * ctrl.step(y[k], -1.0)
    np.testing.assert_allclose(res.y, y, rtol=1e-8, atol=1e-10)


def test_bad_unmodelled_dynamics_rejected():
    with pytest.raises(InvalidParameterError, match=r"^unmodelled\b.*stable"):
        tmrac.LinearPlant([[1.0]], [0.5], unmodelled=([1.0], [1.0, -2.0]))
    with pytest.raises(InvalidParameterError, match=r"^unmodelled\b.*proper"):
        tmrac.LinearPlant([[1.0]], [0.5], unmodelled=([1.0, 0.0, 0.0], [1.0, 2.0]))
    with pytest.raises(InvalidParameterError, match=r"^unmodelled\b"):
        tmrac.LinearPlant([[1.0]], [0.5], unmodelled=[1.0])
