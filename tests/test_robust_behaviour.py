"""Behaviour of the robust terms that could fail: bounded where the plain law is not.

(a) Rohrs' example (Rohrs et al. 1985; Ioannou & Sun 1996, §8.4): the plant
    2/(s+1) * 229/(s^2+30s+229) = W_o (1 + Delta_m), W_o = 2/(s+1),
    Delta_m = -s(s+30)/(s^2+30s+229), with r = 0.3 + 1.85 sin(16.1 t). The plain
    integral law diverges; sigma-modification and the theta-projection keep every signal
    bounded over 10^6 steps, with no slow drift.
(b) Example 1 (SPEC §6) with a constant input disturbance d = 0.5: sigma-modification
    leaves a residual error (Remark 7), whose size is stated; parametrization (ii) tracks
    without theta_c.
(c) Example 1 with the actuator limit u_max = 3.5 (below the unconstrained peak |u| = 5.5):
    |u| <= u_max, bounded parameters, hedging vs no hedging.
"""

import re

import numpy as np
import pytest

import tmrac

# --------------------------------------------------------------------------------------
# (a) Rohrs' example
# --------------------------------------------------------------------------------------

ROHRS_TUBE = {"classical": None, "tube": (-0.5, 0.5)}


def rohrs_plant():
    return tmrac.LinearPlant.from_transfer_function(
        [2.0], [1.0, 1.0], unmodelled=([-1.0, -30.0, 0.0], [1.0, 30.0, 229.0])
    )


def rohrs_controller(tube, **robust):
    ref = tmrac.ReferenceModel.from_transfer_function([3.0], [1.0, 3.0])
    return tmrac.OutputFeedbackTMRAC(
        ref, order=1, lam=None, dt=1e-3, gamma_i=1.0, gamma_p=0.0, tube=ROHRS_TUBE[tube], **robust
    )


def rohrs_r(t):
    return 0.3 + 1.85 * np.sin(16.1 * t)


def test_rohrs_plant_is_the_product():
    plant = rohrs_plant()
    num, den = plant.transfer_function()
    # 2/(s+1) * 229/(s^2+30s+229) = 458 / (s^3 + 31 s^2 + 259 s + 229)
    np.testing.assert_allclose(num, [458.0], rtol=1e-12)
    np.testing.assert_allclose(den, [1.0, 31.0, 259.0, 229.0], rtol=1e-12)
    assert plant.order == 3 and plant.modelled.order == 1


@pytest.mark.parametrize("tube", list(ROHRS_TUBE))
def test_rohrs_diverges_without_robust_terms(tube):
    """The plain law: |u| leaves 1e6 after a long, slow build-up (measured: step 31626
    classical, 38462 tube, i.e. 31.6 s / 38.5 s at dt = 1e-3)."""
    with pytest.raises(tmrac.SimulationError) as info:
        tmrac.simulate(
            rohrs_plant(), rohrs_controller(tube), rohrs_r, 100.0, max_abs=1e6, signals=("u",)
        )
    step = int(re.match(r"step (\d+):", str(info.value)).group(1))
    # not an immediate blow-up: the instability needs tens of seconds to develop
    assert 20_000 <= step <= 60_000, step


# Bounds checked over the whole 1000 s (10^6 steps; every 100th step recorded), on
# max_i |theta_i| (sigma) or the norm |theta| (projection), |u| and |e|.
# Measured (classical / tube):
#   sigma = 0.2:     max|theta_i| 0.553 / 0.418,  |u| 1.123 / 0.554,  |e| 0.641 / 0.620
#   theta_max = 1.0: |theta| 1.000 / 1.000 (on the ball), |u| 2.005 / 1.705, |e| 0.641 / 0.620
# Over the last 100 s the maxima are no larger (|e| there: 0.36 / 0.30 and 0.44 / 0.32).
ROHRS_BOUNDS = {
    "sigma": (dict(sigma=0.2), dict(theta=0.7, u=1.5, e=1.0)),
    # gamma_p = 0, so theta = theta_I and |theta_I| <= 1 bounds every entry of theta
    "projection": (dict(theta_max=1.0), dict(theta=1.0 + 1e-12, u=2.5, e=1.0)),
}


@pytest.mark.parametrize("tube", list(ROHRS_TUBE))
@pytest.mark.parametrize("term", list(ROHRS_BOUNDS))
def test_rohrs_bounded_with_robust_term(term, tube):
    robust, bound = ROHRS_BOUNDS[term]
    res = tmrac.simulate(
        rohrs_plant(),
        rohrs_controller(tube, **robust),
        rohrs_r,
        1000.0,
        max_abs=1e6,
        record_every=100,
        signals=("theta", "u", "e"),
    )
    assert res.n_steps == 10_000  # 10^6 steps, every 100th kept
    signals = {
        "theta": np.linalg.norm(res.theta, axis=1)
        if term == "projection"
        else np.abs(res.theta).max(axis=1),
        "u": np.abs(res.u),
        "e": np.abs(res.e),
    }
    split = int(0.9 * res.n_steps)
    for name, s in signals.items():
        assert np.all(np.isfinite(s)), name
        assert s.max() <= bound[name], f"{term}/{tube}: max {name} = {s.max()}"
        # no slow drift: the last 100 s reach no higher than the first 900 s did (within
        # 0.1 %, for the sampling of a periodic steady state by every 100th step)
        assert s[split:].max() <= 1.001 * s[:split].max(), (
            f"{term}/{tube}: {name} drifts: {s[split:].max()} > {s[:split].max()}"
        )
    # non-trivial: r at 16.1 rad/s excites Delta_m, the tracking error is not small
    assert np.abs(res.e).max() > 0.3


# --------------------------------------------------------------------------------------
# (b) a constant input disturbance, Example 1
# --------------------------------------------------------------------------------------


def example1_controller(**kw):
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    args = dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, gamma_c=1.0, eps=0.5, Q=5.0)
    args.update(kw)
    return tmrac.StateFeedbackTMRAC(ref, **args)


def example1_plant():
    return tmrac.LinearPlant(A=[[1.0]], b=[0.5])


D0 = 0.5


def residual(res, t_from):
    return np.abs(res.e[res.t >= t_from, 0]).max()


@pytest.mark.parametrize("r", [3.0, -3.0])
def test_disturbance_sigma_residual_set(r):
    """sigma = 0.1, d = 0.5: |e| <= 0.05 for all t >= 3 s (measured: 0.035 for r = 3, 0.027
    for r = -3, entered before 2 s). The residual is a real bias, not zero (Remark 7), and
    it grows with sigma while staying below 0.4 sigma (measured 0.33-0.36 sigma)."""
    res = tmrac.simulate(example1_plant(), example1_controller(sigma=0.1), r, 20.0, d=D0)
    assert residual(res, 3.0) <= 0.05
    assert np.abs(res.e[:, 0]).max() > 0.2  # the transient itself left the set
    final = {}
    for sigma in (0.05, 0.1, 0.2):
        res = tmrac.simulate(example1_plant(), example1_controller(sigma=sigma), r, 20.0, d=D0)
        final[sigma] = residual(res, 15.0)
        assert 0.01 * sigma < final[sigma] <= 0.4 * sigma, (sigma, final[sigma])
    assert final[0.05] < final[0.1] < final[0.2]
    # without leakage the constant d is absorbed by the r-gain (r is constant): e -> 0
    plain = tmrac.simulate(example1_plant(), example1_controller(), r, 20.0, d=D0)
    assert residual(plain, 15.0) < 1e-4


@pytest.mark.parametrize("r", [3.0, -3.0])
def test_disturbance_parametrization_2(r):
    """Parametrization (ii) with sigma = 0.1, d = 0.5: theta_c stays at its initial value,
    u_c = clamp(-u_a) in the band, and |e| <= 0.05 for t >= 3 s (measured 0.039 / 0.030)."""
    ctrl = example1_controller(sigma=0.1, parametrization=2, theta_c0=0.2)
    res = tmrac.simulate(example1_plant(), ctrl, r, 20.0, d=D0)
    assert ctrl.parametrization == 2
    assert np.all(res.theta_c == 0.2) and ctrl.theta_c_state == 0.2
    np.testing.assert_array_equal(res.uc, np.clip(-res.ua, -1.0, 1.0))
    assert residual(res, 3.0) <= 0.05
    assert residual(res, 15.0) > 1e-3  # a residual set, not zero
    assert np.abs(res.theta).max() < 5.0


# --------------------------------------------------------------------------------------
# (c) actuator limit, Example 1
# --------------------------------------------------------------------------------------

U_MAX = 3.5
T_SAT = 10.0


@pytest.fixture(scope="module")
def saturated():
    out = {}
    for r in (3.0, -3.0):
        free = tmrac.simulate(example1_plant(), example1_controller(), r, T_SAT)
        runs = {}
        for hedge in (True, False):
            ctrl = example1_controller(u_max=U_MAX, hedge=hedge)
            runs[hedge] = (ctrl, tmrac.simulate(example1_plant(), ctrl, r, T_SAT, max_abs=1e3))
        out[r] = (free, runs)
    return out


@pytest.mark.parametrize("r", [3.0, -3.0])
@pytest.mark.parametrize("hedge", [True, False])
def test_saturation_limit_holds_and_parameters_stay_bounded(saturated, r, hedge):
    free, runs = saturated[r]
    ctrl, res = runs[hedge]
    assert ctrl.u_max == U_MAX
    # the limit is active: the unconstrained run peaks at |u| = 5.51
    assert np.abs(free.u).max() > U_MAX + 1.0
    u_cmd = res.ua + res.uc
    saturated_steps = np.abs(u_cmd) > U_MAX
    assert saturated_steps.sum() > 100  # measured 480 (hedge) / 577 (no hedge) steps
    assert np.abs(res.u).max() <= U_MAX
    np.testing.assert_array_equal(res.u, np.clip(u_cmd, -U_MAX, U_MAX))
    # bounded parameters (measured max|theta| 1.84 hedge, 2.61 no hedge) and theta_c
    assert np.abs(res.theta).max() < 3.5
    assert np.all(res.theta_c >= ctrl.eps - 1.0) and np.abs(res.theta_c).max() < 0.5
    # y stays in the region |y| < u_max b / a = 1.75 from which this unstable plant can
    # still be brought back with |u| <= u_max, and tracking converges
    assert np.abs(res.x[:, 0]).max() < 1.75
    assert abs(res.e[-1, 0]) < 1e-4
    # the steady state needs |u| = 3.2 < u_max: saturation is over well before T
    assert not saturated_steps[res.t > 3.0].any()


@pytest.mark.parametrize("r", [3.0, -3.0])
def test_saturation_hedge_versus_no_hedge(saturated, r):
    """What hedging changes here (tube, Example 1, u_max = 3.5). Measured, hedge / no hedge:
    peak |u_command| 4.60 / 7.02, peak |theta| 1.84 / 2.61, saturated steps 480 / 577,
    max |e| 0.33 / 0.43 (e against the hedged resp. unhedged x_r), peak |y| 1.648 / 1.625.

    Asserted, with wide margins: hedging keeps the adaptation from winding up while the
    actuator is saturated — smaller peak |theta| and peak |u_command|, fewer saturated
    steps. Not asserted: a smaller overshoot of y — with hedging y overshoots its final
    value 1.6 slightly *more* (1.648 vs 1.625), since hedging slows the reference instead
    of the gains, and e is measured against different references in the two runs.
    """
    free, runs = saturated[r]
    (_, hedged), (_, plain) = runs[True], runs[False]
    peak = {k: np.abs(v.theta).max() for k, v in (("hedge", hedged), ("plain", plain))}
    assert peak["hedge"] < 0.85 * peak["plain"], peak
    cmd = {k: np.abs(v.ua + v.uc).max() for k, v in (("hedge", hedged), ("plain", plain))}
    assert cmd["hedge"] < 0.8 * cmd["plain"], cmd
    n_sat = {
        k: int(np.sum(np.abs(v.ua + v.uc) > U_MAX))
        for k, v in (("hedge", hedged), ("plain", plain))
    }
    assert n_sat["hedge"] < n_sat["plain"], n_sat
    # hedging moved the reference model: x_r departs from the unhedged one of the plain run
    assert np.abs(hedged.xr - plain.xr).max() > 1e-2
    # both reach the same steady state as the unconstrained run (u_c on the same edge)
    for res in (hedged, plain):
        np.testing.assert_allclose(res.x[-1], free.x[-1], atol=1e-4)
        assert res.uc[-1] == free.uc[-1] == np.sign(r)


def test_saturation_classical_mrac_winds_up_without_hedge():
    """Classical MRAC, r = 3, u_max = 3.5 (steady state |u| = 2.4): without hedging the
    gains wind up during saturation, y leaves |y| < 1.75 and the unstable plant is lost
    (measured: y = 1844 at 10 s); with hedging the loop converges."""
    free = tmrac.simulate(example1_plant(), example1_controller(tube=None), 3.0, T_SAT)
    assert np.abs(free.u).max() > U_MAX + 1.0  # 7.84 unconstrained
    with pytest.raises(tmrac.SimulationError):
        tmrac.simulate(
            example1_plant(),
            example1_controller(tube=None, u_max=U_MAX, hedge=False),
            3.0,
            T_SAT,
            max_abs=1e2,
        )
    res = tmrac.simulate(
        example1_plant(), example1_controller(tube=None, u_max=U_MAX), 3.0, T_SAT, max_abs=1e2
    )
    assert np.abs(res.u).max() <= U_MAX
    assert np.sum(np.abs(res.ua) > U_MAX) > 100
    assert np.abs(res.x[:, 0]).max() < 1.75
    assert abs(res.e[-1, 0]) < 1e-4 and abs(res.x[-1, 0] - 1.2) < 1e-4
