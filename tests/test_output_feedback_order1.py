"""For a first-order plant, output feedback (order=1, no filters) is state feedback.

Plant y' = a y + b u (a = 1, b = 0.5), W_r = 2/(s+5). Output feedback realises W_r as
x_r' = -5 x_r + u_r, y_r = 2 x_r; state feedback gets A_r = -5, b_r = 2, so its x_r is y_r.
With Q = 5, P = Q / 10 = 1/2 and P b_r = 1, so S = e: both laws (SPEC §2 and §3) then
coincide, with omega = [y, r] = [x, r]. Only rounding (different realisations) separates them.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import tmrac

A, B = 1.0, 0.5
AR, KR = -5.0, 2.0
TOL = 1e-12
H, T = 1e-3, 10.0

rng = np.random.default_rng(99)
M = rng.normal(size=(2, 2))
GI = 4.0 * (M @ M.T / 2 + 0.5 * np.eye(2))  # SPD, non-diagonal
v = rng.normal(size=2)
GP = 0.4 * np.outer(v, v) / (v @ v)  # PSD, rank one
THETA0 = np.array([-0.3, 0.4])

SIGNALS = {
    "plus3": lambda t: 3.0 + 0 * t,
    "minus3": lambda t: -3.0 + 0 * t,
    "sine": lambda t: 1.0 + 2.5 * np.sin(1.5 * t),
}


def run_pair(tube, rname, sign):
    b = sign * B  # b < 0 flips sign(k_p / k_r) and sign(theta_r*) together
    y0, yr0 = 0.4, -0.2
    t = np.arange(int(round(T / H))) * H
    r = SIGNALS[rname](t)
    band = (-1.0, 1.0) if tube else None
    common = dict(
        dt=H,
        tube=band,
        gamma_i=GI,
        gamma_p=GP,
        gamma_c=3.0,
        eps=0.5,
        theta0=sign * THETA0,
        theta_c0=0.3 if sign > 0 else -1.8,
        sign=sign,
    )

    ref_of = tmrac.ReferenceModel.from_transfer_function([KR], [1.0, -AR])
    plant_of = tmrac.LinearPlant.from_transfer_function([b], [1.0, -A])
    plant_of = tmrac.LinearPlant(plant_of.A, plant_of.b, x0=[y0 / plant_of.c[0]], c=plant_of.c)
    of = tmrac.OutputFeedbackTMRAC(ref_of, order=1, lam=None, xr0=[yr0 / ref_of.c[0]], **common)
    res_of = tmrac.simulate(plant_of, of, r=r, t_final=T)

    ref_sf = tmrac.ReferenceModel(A=[[AR]], b=[KR])
    sf = tmrac.StateFeedbackTMRAC(ref_sf, Q=5.0, xr0=[yr0], **common)
    res_sf = tmrac.simulate(tmrac.LinearPlant(A=[[A]], b=[b], x0=[y0]), sf, r=r, t_final=T)
    return of, res_of, sf, res_sf


PARAMS = [(tube, rname, sign) for tube in (True, False) for rname in SIGNALS for sign in (1, -1)]


@pytest.fixture(
    scope="module",
    params=PARAMS,
    ids=lambda p: f"{'tube' if p[0] else 'classical'}-{p[1]}-s{'+' if p[2] > 0 else '-'}",
)
def pair(request):
    return request.param, run_pair(*request.param)


def test_realisations_are_as_assumed(pair):
    (tube, rname, sign), (of, res_of, sf, res_sf) = pair
    # W_r from the transfer function: b_r = 1, c_r = 2 (so x_r^SF = 2 x_r^OF = y_r)
    assert_allclose(of.reference.b * of.reference.c, [KR], rtol=1e-15)
    assert_allclose(sf.P @ sf.b_r, [1.0], rtol=1e-14)  # S = e P b_r = e
    assert of.sign == sf.sign == sign
    assert of.omega.shape == sf.omega.shape == (2,)


def test_same_trajectories(pair):
    (tube, rname, sign), (of, res_of, sf, res_sf) = pair
    assert res_of.n_steps == res_sf.n_steps
    assert_allclose(res_sf.S, res_sf.e[:, 0], rtol=1e-13, atol=1e-15)
    pairs = {
        "y/x": (res_of.y, res_sf.x[:, 0]),
        "yr/xr": (res_of.yr, res_sf.xr[:, 0]),
        "e": (res_of.e, res_sf.e[:, 0]),
        "e/S": (res_of.e, res_sf.S),
        "yr_lower": (res_of.yr_lower, res_sf.xr_lower[:, 0]),
        "yr_upper": (res_of.yr_upper, res_sf.xr_upper[:, 0]),
    }
    for key in ("u", "ua", "uc", "theta", "theta_c", "omega"):
        pairs[key] = (getattr(res_of, key), getattr(res_sf, key))
    for key, (got, want) in pairs.items():
        assert got.shape == want.shape, key
        assert_allclose(got, want, rtol=TOL, atol=TOL, err_msg=key)
    # omega is [y, r] and [x, r]
    assert_allclose(res_of.omega[:, 0], res_of.y, rtol=0, atol=0)
    assert_allclose(res_of.omega[:, 1], res_of.r, rtol=0, atol=0)
    assert_allclose(res_sf.omega[:, 0], res_sf.x[:, 0], rtol=0, atol=0)
    # and the carried states agree
    assert_allclose(of.theta_i_state, sf.theta_i_state, rtol=TOL, atol=TOL)
    assert_allclose(of.theta_c_state, sf.theta_c_state, rtol=TOL, atol=TOL)
    assert_allclose(of.c_r @ of.xr_state, sf.xr_state, rtol=TOL, atol=TOL)


def test_runs_are_not_trivial(pair):
    (tube, rname, sign), (of, res_of, sf, res_sf) = pair
    assert np.ptp(res_of.theta, axis=0).min() > 1e-2
    assert np.abs(res_of.e).max() > 1e-2
    if tube:
        inside = (res_of.uc > -1.0) & (res_of.uc < 1.0)
        assert inside.sum() > 10 and (~inside).sum() > 10, "need interior and clamped u_c"
        assert np.ptp(res_of.theta_c) > 1e-3
    else:
        assert np.all(res_of.uc == 0.0)
