"""Construction checks of output feedback: each rejects a bad case and accepts a good one."""

import numpy as np
import pytest
from scipy.signal import freqs, tf2ss

import tmrac
from tmrac import InvalidParameterError

REF = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
EX2 = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])


def ctrl(ref=REF, order=2, lam=(1.0, 2.0), **kw):
    args = dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=5.0, gamma_p=0.5)
    args.update(kw)
    return tmrac.OutputFeedbackTMRAC(ref, order=order, lam=lam, **args)


def test_good_configuration_builds_and_runs():
    res = tmrac.simulate(EX2, ctrl(), r=-2.0, t_final=0.5)
    assert res.y.shape == (500,)


@pytest.mark.parametrize(
    "lam,name",
    [
        ((1.0, -2.0), "lam"),
        ((1.0,), "lam"),
        ((1.0, 2.0, 1.0), "lam"),
        ((2.0, 4.0), "lam"),
        ((1.0, np.nan), "lam"),
    ],
)
def test_lambda_rejected(lam, name):
    with pytest.raises(InvalidParameterError, match=rf"^{name}\b"):
        ctrl(lam=lam)


def test_lambda_for_first_order_plant():
    ctrl(order=1, lam=None)
    ctrl(order=1, lam=[1.0])
    with pytest.raises(InvalidParameterError, match=r"^lam\b"):
        ctrl(order=1, lam=[1.0, 2.0])


@pytest.mark.parametrize(
    "num,den,why",
    [
        ([1.0], [1.0, 3.0, 2.0], "relative degree"),  # relative degree two
        ([1.0, -1.0], [1.0, 3.0, 2.0], "positive"),  # non-minimum phase: not SPR
        ([-1.0], [1.0, 1.0], "gain"),  # negative high-frequency gain
        ([1.0, 5.0], [1.0, 0.2, 25.0], "positive"),  # Re W(jw) < 0 above resonance
    ],
)
def test_reference_model_not_spr_rejected(num, den, why):
    ref = tmrac.ReferenceModel.from_transfer_function(num, den)
    with pytest.raises(InvalidParameterError, match=rf"^reference\b.*{why}"):
        ctrl(ref=ref)


def test_reference_needs_output():
    with pytest.raises(InvalidParameterError, match=r"^reference\b"):
        ctrl(ref=tmrac.ReferenceModel([[-1.0]], [1.0]))


@pytest.mark.parametrize("seed", range(40))
def test_spr_agrees_with_a_frequency_sweep(seed):
    # Independent check: Re W(jw) > 0 on a dense grid, and w^2 Re W(jw) > 0 at the top.
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 4))
    den = np.poly(-rng.uniform(0.2, 5.0, m))
    if m >= 2 and rng.random() < 0.5:  # a lightly damped pair
        wn, zeta = rng.uniform(0.5, 5.0), rng.uniform(0.02, 0.5)
        den = np.polymul(
            [1.0, 2 * zeta * wn, wn * wn], np.atleast_1d(np.poly(-rng.uniform(0.2, 5.0, m - 2)))
        )
    num = np.atleast_1d(np.poly(rng.uniform(-6.0, 1.0, m - 1))) * rng.uniform(0.5, 2.0)
    ok, _ = tmrac._core.strictly_positive_real(num, den)
    w = np.logspace(-4, 5, 200_001)
    _, H = freqs(num, den, worN=w)
    sweep = bool(np.all(H.real > 0) and w[-1] ** 2 * H.real[-1] > 1e-6)
    assert ok == sweep, (num, den)


def test_transfer_function_round_trip_matches_scipy():
    num, den = [2.0, 1.0, 3.0], [1.0, 4.0, 2.0, 5.0]
    plant = tmrac.LinearPlant.from_transfer_function(num, den)
    n2, d2 = plant.transfer_function()
    np.testing.assert_allclose(n2, num, rtol=1e-12)
    np.testing.assert_allclose(d2, den, rtol=1e-12)
    A, B, C, _ = tf2ss(num, den)  # another realisation, same transfer function
    n3, d3 = tmrac.LinearPlant(A, B[:, 0], c=C[0]).transfer_function()
    np.testing.assert_allclose(n3, num, rtol=1e-10)
    np.testing.assert_allclose(d3, den, rtol=1e-10)


def test_plant_given_by_coefficients_equals_state_space():
    A, B, C, _ = tf2ss([1.0, 3.0], [1.0, 3.0, -10.0])
    ss_plant = tmrac.LinearPlant(A, B[:, 0], c=C[0])
    a = tmrac.simulate(EX2, ctrl(), r=-2.0, t_final=3.0)
    b = tmrac.simulate(ss_plant, ctrl(), r=-2.0, t_final=3.0)
    np.testing.assert_allclose(a.y, b.y, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(a.u, b.u, rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize(
    "num,den,match",
    [
        ([1.0], [1.0, 3.0, -10.0], "relative degree"),
        ([1.0, -3.0], [1.0, 3.0, -10.0], "minimum phase"),
    ],
)
def test_plant_rejected_by_simulate(num, den, match):
    plant = tmrac.LinearPlant.from_transfer_function(num, den)
    with pytest.raises(InvalidParameterError, match=rf"^plant\b.*{match}"):
        tmrac.simulate(plant, ctrl(), r=-2.0, t_final=0.1)


def test_nonminimum_phase_opt_out_runs():
    plant = tmrac.LinearPlant.from_transfer_function([1.0, -3.0], [1.0, 3.0, 10.0])
    res = tmrac.simulate(plant, ctrl(), r=-2.0, t_final=0.1, allow_nonminimum_phase=True)
    assert res.n_steps == 100


def test_plant_sign_must_match_controller_sign():
    neg = tmrac.LinearPlant.from_transfer_function([-1.0, -3.0], [1.0, 3.0, -10.0])
    with pytest.raises(InvalidParameterError, match=r"^sign\b"):
        tmrac.simulate(neg, ctrl(), r=-2.0, t_final=0.1)
    res = tmrac.simulate(neg, ctrl(sign=-1), r=-2.0, t_final=10.0)
    assert abs(res.e[-1]) < 1e-3


def test_plant_order_and_output_required():
    with pytest.raises(InvalidParameterError, match=r"^plant\b"):
        tmrac.simulate(tmrac.LinearPlant([[1.0]], [1.0], c=[1.0]), ctrl(), r=1.0, t_final=0.1)
    with pytest.raises(InvalidParameterError, match=r"^plant\b"):
        tmrac.simulate(tmrac.LinearPlant(np.eye(2), [1.0, 1.0]), ctrl(), r=1.0, t_final=0.1)


@pytest.mark.parametrize(
    "kw,name",
    [
        (dict(order=0), "order"),
        (dict(order=2.0), "order"),
        (dict(gamma_i=np.eye(3)), "gamma_i"),
        (dict(theta0=[0.0] * 3), "theta0"),
        (dict(xr0=[0.0, 0.0]), "xr0"),
    ],
)
def test_bad_output_feedback_parameters(kw, name):
    with pytest.raises(InvalidParameterError, match=rf"^{name}\b"):
        ctrl(**kw)


def test_bad_transfer_functions():
    with pytest.raises(InvalidParameterError, match="strictly proper"):
        tmrac.LinearPlant.from_transfer_function([1.0, 1.0], [1.0, 2.0])
    with pytest.raises(InvalidParameterError):
        tmrac.ReferenceModel.from_transfer_function([1.0], [0.0])
    with pytest.raises(InvalidParameterError):
        tmrac.ReferenceModel.from_transfer_function([np.nan], [1.0, 1.0])
