"""tmrac.simulate against an independent NumPy/SciPy implementation of SPEC §2 + §5.

The reference below is written from SPEC.md only: exact ZOH from expm of the
augmented matrix, P from solve_continuous_lyapunov, forward Euler on theta_I,
clipped Euler on theta_c, one step in the order of SPEC §5.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import solve_continuous_lyapunov
from scipy_reference import zoh

import tmrac

RTOL = ATOL = 1e-9
SIGNALS = (
    "x",
    "xr",
    "e",
    "u",
    "ua",
    "uc",
    "S",
    "theta",
    "theta_c",
    "omega",
    "xr_lower",
    "xr_upper",
)


def reference_run(A, b, x0, Ar, br, h, r, d, band, Gi, Gp, gc, eps, Q, theta0, thc0, s, xr0):
    """band: None (classical) or (lo, hi) arrays, one entry per step."""
    N = len(r)
    Phi, Gam = zoh(A, b, h)
    Phr, Gar = zoh(Ar, br, h)
    P = solve_continuous_lyapunov(Ar.T, -Q)  # Ar^T P + P Ar = -Q
    Pb = P @ br

    def proj(th):
        return max(th, eps - 1.0) if s > 0 else min(th, -1.0 - eps)

    x, xr, thI = x0.copy(), xr0.copy(), theta0.copy()
    thc = proj(thc0)
    xl, xu = xr0.copy(), xr0.copy()
    rec = {k: [] for k in SIGNALS}
    clipped = 0
    for k in range(N):
        e = x - xr
        S = e @ Pb
        om = np.r_[x, r[k]]
        eta = S * om
        th = thI - s * (Gp @ eta)  # s on the P term: see the note in adaptive_law.hpp
        v = th @ om
        if band is not None:
            uc = min(max(-v / (1.0 + thc), band[0][k]), band[1][k])
            ua = v + thc * uc
        else:
            uc, ua = 0.0, v
        u = ua + uc
        for name, val in (
            ("x", x),
            ("xr", xr),
            ("e", e),
            ("u", u),
            ("ua", ua),
            ("uc", uc),
            ("S", S),
            ("theta", th),
            ("theta_c", thc),
            ("omega", om),
            ("xr_lower", xl),
            ("xr_upper", xu),
        ):
            rec[name].append(np.copy(val))
        # step 4: advance the internal states, then the plant with u + d
        xr = Phr @ xr + Gar * (r[k] + uc)
        lo_k, hi_k = (band[0][k], band[1][k]) if band is not None else (0.0, 0.0)
        xl = Phr @ xl + Gar * (r[k] + lo_k)
        xu = Phr @ xu + Gar * (r[k] + hi_k)
        thI = thI - h * s * (Gi @ eta)
        if band is not None:
            raw = thc - h * s * gc * S * uc
            thc = proj(raw)
            clipped += thc != raw
        x = Phi @ x + Gam * (u + d[k])
    out = {k: np.array(v) for k, v in rec.items()}
    return out, dict(P=P, theta_i=thI, theta_c=thc, xr=xr, clipped=clipped)


def spd(rng, n, scale, rank=None):
    M = rng.normal(size=(n, rank or n))
    G = M @ M.T / (rank or n)
    if rank is None:
        G += 0.5 * np.eye(n)
    return scale * G


# 3-state plant in controllable canonical form (unstable), matched by a Hurwitz reference
A3 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [2.0, -1.0, 0.5]])
B3 = np.array([0.0, 0.0, 1.5])
AR3 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]])  # poles -1, -2, -3
BR3 = np.array([0.0, 0.0, 6.0])


def case(name):
    rng = np.random.default_rng(12345)
    Gi = spd(rng, 4, 3.0)
    Gp = spd(rng, 4, 0.3, rank=2)  # PSD, singular, non-diagonal
    Q = spd(rng, 3, 2.0)
    assert np.min(np.linalg.eigvalsh(Gp)) > -1e-12 and abs(Gp[0, 1]) > 1e-3
    h, N = 2e-3, 3000
    t = np.arange(N) * h
    c = dict(
        A=A3,
        b=B3,
        x0=np.array([0.4, -0.3, 0.2]),
        Ar=AR3,
        br=BR3,
        h=h,
        r=1.0 + 1.5 * np.sin(2.0 * t),
        d=np.zeros(N),
        Gi=Gi,
        Gp=Gp,
        gc=1.0,
        eps=0.5,
        Q=Q,
        theta0=np.array([-0.5, 0.3, 0.2, 1.0]),
        thc0=0.2,
        s=1,
        xr0=np.array([0.1, 0.0, -0.1]),
        band=(np.full(N, -1.0), np.full(N, 1.0)),
        sim_band=False,
    )
    if name == "tube":
        pass
    elif name == "classical":
        c["band"] = None
    elif name == "negative_sign":
        # b -> -b: theta_r* = 6 / -1.5 < 0; default theta_c0 = 0 must be clipped to -1 - eps.
        c.update(b=-B3, s=-1, thc0=0.0, theta0=-c["theta0"])
    elif name == "projection":
        c.update(gc=200.0, thc0=-0.3, xr0=np.array([1.5, -1.0, 0.5]))
    elif name == "projection_negative_sign":
        c.update(
            b=-B3, s=-1, thc0=-1.7, gc=200.0, theta0=-c["theta0"], xr0=np.array([1.5, -1.0, 0.5])
        )
    elif name == "moving_band":
        c.update(
            band=(-1.0 - 0.5 * np.sin(1.3 * t), 0.5 + 0.8 * np.cos(0.7 * t)),
            d=0.3 * np.sin(5.0 * t),
            sim_band=True,
        )
    else:
        raise ValueError(name)
    return c


CASES = [
    "tube",
    "classical",
    "negative_sign",
    "projection",
    "projection_negative_sign",
    "moving_band",
]


def run_both(c):
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=c["Ar"], b=c["br"]),
        dt=c["h"],
        tube=None if c["band"] is None else (-1.0, 1.0),
        gamma_i=c["Gi"],
        gamma_p=c["Gp"],
        gamma_c=c["gc"],
        eps=c["eps"],
        Q=c["Q"],
        theta0=c["theta0"],
        sign=c["s"],
        xr0=c["xr0"],
        **({} if c["thc0"] == 0.0 else {"theta_c0": c["thc0"]}),
    )
    plant = tmrac.LinearPlant(A=c["A"], b=c["b"], x0=c["x0"])
    N = len(c["r"])
    res = tmrac.simulate(
        plant,
        ctrl,
        r=c["r"],
        t_final=N * c["h"],
        d=c["d"],
        tube=c["band"] if c["sim_band"] else None,
    )
    ref, final = reference_run(
        c["A"],
        c["b"],
        c["x0"],
        c["Ar"],
        c["br"],
        c["h"],
        c["r"],
        c["d"],
        c["band"],
        c["Gi"],
        c["Gp"],
        c["gc"],
        c["eps"],
        c["Q"],
        c["theta0"],
        c["thc0"],
        c["s"],
        c["xr0"],
    )
    return ctrl, res, ref, final


@pytest.fixture(scope="module", params=CASES)
def runs(request):
    return request.param, run_both(case(request.param))


def test_every_signal_matches_reference(runs):
    name, (ctrl, res, ref, _) = runs
    assert res.n_steps == len(ref["u"])
    for key in SIGNALS:
        got = np.asarray(getattr(res, key))
        assert got.shape == ref[key].shape, key
        assert_allclose(got, ref[key], rtol=RTOL, atol=ATOL, err_msg=f"{name}: {key}")
    # the run must be non-trivial: adaptation and tracking actually moved
    assert np.ptp(ref["theta"], axis=0).min() > 1e-3
    assert np.abs(ref["e"]).max() > 1e-2


def test_final_internal_state_and_P(runs):
    name, (ctrl, res, ref, final) = runs
    assert_allclose(ctrl.P, final["P"], rtol=1e-12, atol=1e-12)
    assert_allclose(ctrl.theta_i_state, final["theta_i"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.xr_state, final["xr"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.theta_c_state, final["theta_c"], rtol=RTOL, atol=ATOL)


def test_case_features(runs):
    """Each case exercises what it is named for, so a comparison cannot pass vacuously."""
    name, (ctrl, res, ref, final) = runs
    eps = ctrl.eps
    if name == "classical":
        assert np.all(ref["uc"] == 0.0)
        # theta_c is not used: it stays at its initial value
        assert np.all(res.theta_c == res.theta_c[0])
        assert_allclose(res.xr_lower, res.xr, rtol=0, atol=0)
    else:
        lo, hi = res.uc_lower, res.uc_upper
        inside = (ref["uc"] > lo) & (ref["uc"] < hi)
        assert inside.any() and (~inside).any(), "need both interior and clamped u_c"
    if name == "negative_sign":
        assert ctrl.sign == -1
        assert res.theta_c[0] == -1.0 - eps  # theta_c0 = 0 clipped into s(1+theta_c) >= eps
    if name.startswith("projection"):
        assert final["clipped"] > 10, "the projection never acted"
        bound = eps - 1.0 if ctrl.sign > 0 else -1.0 - eps
        assert np.sum(res.theta_c == bound) > 10
    if name == "moving_band":
        assert np.ptp(res.uc_lower) > 0.5 and np.ptp(res.uc_upper) > 0.5
        assert np.abs(res.d).max() > 0.1
