"""tmrac.simulate (output feedback) against an independent NumPy/SciPy implementation of
SPEC §3 + §5.

Written from SPEC.md only. Plant and W_r are realised here with tf2ss followed by a random
similarity transform, so they differ from tmrac's realisation (only y and y_r must agree).
Each entry of H_f = [s^{n-2}, ..., 1]^T / lambda(s) is realised on its own with tf2ss.
Everything is advanced by exact ZOH from expm of the augmented matrix; theta_I by forward
Euler, theta_c by the clipped Euler step with e in place of S.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import tf2ss
from scipy_reference import zoh

import tmrac

RTOL = ATOL = 1e-9
SIGNALS = ("y", "yr", "e", "yr_lower", "yr_upper", "u", "ua", "uc", "omega", "theta", "theta_c")


def realise(num, den, rng):
    """tf2ss, then a random similarity transform: a realisation unlike tmrac's."""
    A, B, C, D = tf2ss(num, den)
    assert np.all(D == 0)
    n = A.shape[0]
    T = np.eye(n) + 0.4 * rng.normal(size=(n, n))
    Ti = np.linalg.inv(T)
    return Ti @ A @ T, Ti @ B[:, 0], C[0] @ T


def obsv(A, c):
    return np.array([c @ np.linalg.matrix_power(A, i) for i in range(A.shape[0])])


def map_state(A1, c1, x1, A2, c2):
    """The state of realisation 2 with the same output trajectory as x1 in realisation 1."""
    return np.linalg.solve(obsv(A2, c2), obsv(A1, c1) @ x1)


class FilterBank:
    """H_f(s)[input], one tf2ss realisation per entry s^{n-2-i} / lambda(s)."""

    def __init__(self, lam, h):
        m = len(lam) - 1  # n - 1 entries
        self.parts = []
        for i in range(m):
            num = np.r_[1.0, np.zeros(m - 1 - i)]  # s^{m-1-i}
            A, B, C, D = tf2ss(num, lam)
            assert np.all(D == 0)
            Phi, Gam = zoh(A, B[:, 0], h)
            self.parts.append((Phi, Gam, C[0]))
        self.z = [np.zeros(len(p[1])) for p in self.parts]

    def output(self):
        return np.array([c @ z for (_, _, c), z in zip(self.parts, self.z)])

    def advance(self, w):
        self.z = [Phi @ z + Gam * w for (Phi, Gam, _), z in zip(self.parts, self.z)]


def reference_run(c):
    """One closed-loop run of SPEC §3 + §5; band None means classical MRAC."""
    rng = np.random.default_rng(777)
    h, r, d, band, s = c["h"], c["r"], c["d"], c["band"], c["s"]
    N = len(r)
    A, b, cp = realise(c["num"], c["den"], rng)
    Ar, br, cr = realise(c["num_r"], c["den_r"], rng)
    Phi, Gam = zoh(A, b, h)
    Phr, Gar = zoh(Ar, br, h)
    # initial states are given in tmrac's realisation: carry them over through the output
    tp = tmrac.LinearPlant.from_transfer_function(c["num"], c["den"])
    tr = tmrac.ReferenceModel.from_transfer_function(c["num_r"], c["den_r"])
    x = map_state(tp.A, tp.c, c["x0"], A, cp)
    xr = map_state(tr.A, tr.c, c["xr0"], Ar, cr)
    xl, xu = xr.copy(), xr.copy()
    n = len(c["den"]) - 1
    f1 = FilterBank(c["lam"], h) if n > 1 else None
    f2 = FilterBank(c["lam"], h) if n > 1 else None

    def proj(th):
        return max(th, c["eps"] - 1.0) if s > 0 else min(th, -1.0 - c["eps"])

    thI = c["theta0"].copy()
    thc = proj(c["thc0"])
    rec = {k: [] for k in SIGNALS}
    clipped = 0
    for k in range(N):
        y, yr = cp @ x, cr @ xr
        e = y - yr
        x1 = f1.output() if f1 else np.zeros(0)
        x2 = f2.output() if f2 else np.zeros(0)
        om = np.r_[y, x1, x2, r[k]]
        eta = e * om
        th = thI - s * (c["Gp"] @ eta)  # s on the proportional term (the stated deviation)
        v = th @ om
        if band is not None:
            uc = min(max(-v / (1.0 + thc), band[0][k]), band[1][k])
            ua = v + thc * uc
        else:
            uc, ua = 0.0, v
        u = ua + uc
        for name, val in (
            ("y", y),
            ("yr", yr),
            ("e", e),
            ("yr_lower", cr @ xl),
            ("yr_upper", cr @ xu),
            ("u", u),
            ("ua", ua),
            ("uc", uc),
            ("omega", om),
            ("theta", th),
            ("theta_c", thc),
        ):
            rec[name].append(np.copy(val))
        # step 4: reference model, tube edges, filters, gains; then the plant with u + d
        lo_k, hi_k = (band[0][k], band[1][k]) if band is not None else (0.0, 0.0)
        xr = Phr @ xr + Gar * (r[k] + uc)
        xl = Phr @ xl + Gar * (r[k] + lo_k)
        xu = Phr @ xu + Gar * (r[k] + hi_k)
        if f1:
            f1.advance(u)
            f2.advance(y)
        thI = thI - h * s * (c["Gi"] @ eta)
        if band is not None:
            raw = thc - h * s * c["gc"] * e * uc
            thc = proj(raw)
            clipped += thc != raw
        x = Phi @ x + Gam * (u + d[k])
    out = {k: np.array(v) for k, v in rec.items()}
    final = dict(
        theta_i=thI,
        theta_c=thc,
        yr=cr @ xr,
        x1=f1.output() if f1 else np.zeros(0),
        x2=f2.output() if f2 else np.zeros(0),
        clipped=clipped,
    )
    return out, final


def spd(rng, n, scale, rank=None):
    M = rng.normal(size=(n, rank or n))
    G = M @ M.T / (rank or n)
    if rank is None:
        G += 0.5 * np.eye(n)
    return scale * G


# Example 2 (SPEC §7)
EX2 = dict(
    num=[1.0, 3.0],
    den=[1.0, 3.0, -10.0],
    num_r=[1.0],
    den_r=[1.0, 1.0],
    lam=[1.0, 2.0],
    Gi=5.0 * np.eye(4),
    Gp=0.5 * np.eye(4),
    gc=1.0,
    eps=0.5,
    s=1,
    h=1e-3,
    T=10.0,
    r=lambda t: -2.0 + 0 * t,
    d=lambda t: 0 * t,
    lo=-1.0,
    hi=1.0,
    tube=True,
    sim_band=False,
    x0=np.zeros(2),
    xr0=np.zeros(1),
    theta0=np.zeros(4),
    thc0=0.0,
)

# Third order, unstable ((s-1)(s^2+2s+5)), zeros -1, -4, k_p = 2; W_r = 3(s+2)/((s+1)(s+3))
# is SPR; lambda = (s+2)(s+5) contains W_r's zero so matching is possible.
NUM3 = [2.0, 10.0, 8.0]
DEN3 = [1.0, 1.0, 3.0, -5.0]


def third_order(rng):
    Gi = spd(rng, 6, 3.0)
    Gp = spd(rng, 6, 0.2, rank=3)  # PSD, singular, non-diagonal
    assert abs(Gi[0, 1]) > 1e-3 and abs(Gp[0, 1]) > 1e-3
    assert np.linalg.eigvalsh(Gp).min() > -1e-12 and np.linalg.eigvalsh(Gp).min() < 1e-9
    return dict(
        num=NUM3,
        den=DEN3,
        num_r=[3.0, 6.0],
        den_r=[1.0, 4.0, 3.0],
        lam=[1.0, 7.0, 10.0],
        Gi=Gi,
        Gp=Gp,
        gc=1.0,
        eps=0.5,
        s=1,
        h=2e-3,
        T=8.0,
        r=lambda t: 1.0 + 1.5 * np.sin(2.0 * t),
        d=lambda t: 0 * t,
        lo=-1.0,
        hi=1.0,
        tube=True,
        sim_band=False,
        x0=np.array([0.3, -0.2, 0.1]),
        xr0=np.array([0.2, -0.1]),
        theta0=0.1 * rng.normal(size=6),
        thc0=0.2,
    )


def case(name):
    rng = np.random.default_rng(2024)
    if name == "example2":
        c = dict(EX2)
    elif name == "third_order_tube":
        c = third_order(rng)
    elif name == "third_order_classical":
        c = dict(third_order(rng), tube=False)
    elif name == "negative_sign":
        # k_p < 0, k_r > 0: s = -1; Gamma_p positive definite; theta_c0 = 0 must be clipped
        # to -1 - eps; gamma_c large so the s = -1 projection edge is reached.
        c = third_order(rng)
        c.update(
            num=[-v for v in NUM3],
            s=-1,
            Gp=spd(rng, 6, 0.3),
            thc0=0.0,
            gc=30.0,
            theta0=-c["theta0"],
        )
        assert np.linalg.eigvalsh(c["Gp"]).min() > 0.0
    elif name == "moving_band":
        c = dict(
            EX2,
            T=6.0,
            sim_band=True,
            gc=20.0,
            x0=np.array([0.2, -0.1]),
            xr0=np.array([0.3]),
            r=lambda t: -2.0 + np.sin(1.7 * t),
            d=lambda t: 0.3 * np.sin(5.0 * t),
        )
        c["lo"] = lambda t: -1.0 - 0.5 * np.sin(1.3 * t)
        c["hi"] = lambda t: 0.5 + 0.8 * np.cos(0.7 * t)
    else:
        raise ValueError(name)
    N = int(round(c["T"] / c["h"]))
    t = np.arange(N) * c["h"]
    c["t"] = t
    c["r"], c["d"] = c["r"](t), c["d"](t)
    if c["tube"]:
        lo = c["lo"](t) if callable(c["lo"]) else np.full(N, c["lo"])
        hi = c["hi"](t) if callable(c["hi"]) else np.full(N, c["hi"])
        c["band"] = (lo, hi)
    else:
        c["band"] = None
    return c


CASES = ["example2", "third_order_tube", "third_order_classical", "negative_sign", "moving_band"]


def run_both(c):
    n = len(c["den"]) - 1
    ctrl = tmrac.OutputFeedbackTMRAC(
        tmrac.ReferenceModel.from_transfer_function(c["num_r"], c["den_r"]),
        order=n,
        lam=c["lam"],
        dt=c["h"],
        tube=(-1.0, 1.0) if c["tube"] else None,
        gamma_i=c["Gi"],
        gamma_p=c["Gp"],
        gamma_c=c["gc"],
        eps=c["eps"],
        theta0=c["theta0"],
        sign=c["s"],
        xr0=c["xr0"],
        **({} if c["thc0"] == 0.0 else {"theta_c0": c["thc0"]}),
    )
    plant = tmrac.LinearPlant.from_transfer_function(c["num"], c["den"], x0=c["x0"])
    res = tmrac.simulate(
        plant,
        ctrl,
        r=c["r"],
        t_final=len(c["r"]) * c["h"],
        d=c["d"],
        tube=c["band"] if c["sim_band"] else None,
    )
    ref, final = reference_run(c)
    return ctrl, res, ref, final


@pytest.fixture(scope="module", params=CASES)
def runs(request):
    c = case(request.param)
    return request.param, c, run_both(c)


def test_every_signal_matches_reference(runs):
    name, c, (ctrl, res, ref, _) = runs
    N = len(c["r"])
    assert res.n_steps == N == len(ref["u"])
    assert_allclose(res.t, c["t"], rtol=1e-15, atol=0)
    assert_allclose(res.r, c["r"], rtol=0, atol=0)
    assert_allclose(res.d, c["d"], rtol=0, atol=0)
    lo, hi = c["band"] if c["band"] is not None else (np.zeros(N), np.zeros(N))
    assert_allclose(res.uc_lower, lo, rtol=0, atol=0)
    assert_allclose(res.uc_upper, hi, rtol=0, atol=0)
    for key in SIGNALS:
        got = np.asarray(getattr(res, key))
        assert got.shape == ref[key].shape, key
        assert_allclose(got, ref[key], rtol=RTOL, atol=ATOL, err_msg=f"{name}: {key}")
    # y through tmrac's own realisation must also be its recorded y
    assert_allclose(
        res.x @ tmrac.LinearPlant.from_transfer_function(c["num"], c["den"]).c,
        res.y,
        rtol=1e-12,
        atol=1e-12,
    )
    # non-trivial: adaptation moved every gain and tracking error was not negligible
    assert np.ptp(ref["theta"], axis=0).min() > 1e-3
    assert np.abs(ref["e"]).max() > 1e-2


def test_final_internal_state(runs):
    name, c, (ctrl, res, ref, final) = runs
    assert_allclose(ctrl.theta_i_state, final["theta_i"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.theta_c_state, final["theta_c"], rtol=RTOL, atol=ATOL)
    # the filter states are, by definition, H_f applied to u and y
    assert_allclose(ctrl.x1_state, final["x1"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.x2_state, final["x2"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.c_r @ ctrl.xr_state, final["yr"], rtol=RTOL, atol=ATOL)


def test_filter_zoh_is_companion_form(runs):
    """Phi_f, Gamma_f: the ZOH of x' = Lambda x + e_1 w, Lambda the companion matrix of lambda."""
    name, c, (ctrl, *_) = runs
    lam = np.asarray(c["lam"], float)
    m = len(lam) - 1
    L = np.zeros((m, m))
    L[0, :] = -lam[1:]
    L[1:, :-1] += np.eye(m - 1)
    Phi, Gam = zoh(L, np.eye(m)[0], c["h"])
    assert_allclose(ctrl.Phi_f, Phi, rtol=1e-13, atol=1e-15)
    assert_allclose(ctrl.Gamma_f, Gam, rtol=1e-13, atol=1e-15)


def test_case_features(runs):
    """Each case exercises what it is named for, so the comparison cannot pass vacuously."""
    name, c, (ctrl, res, ref, final) = runs
    eps = c["eps"]
    if name == "third_order_classical":
        assert not ctrl.tube_enabled
        assert np.all(ref["uc"] == 0.0) and np.all(res.uc == 0.0)
        assert np.all(res.theta_c == res.theta_c[0])  # theta_c unused
        assert_allclose(res.yr_lower, res.yr, rtol=0, atol=0)
        assert_allclose(res.yr_upper, res.yr, rtol=0, atol=0)
    else:
        inside = (ref["uc"] > c["band"][0]) & (ref["uc"] < c["band"][1])
        assert inside.sum() > 10 and (~inside).sum() > 10, "need interior and clamped u_c"
        assert np.all(c["s"] * (1.0 + res.theta_c) >= eps)  # exact in floating point
    if c["s"] < 0:
        assert ctrl.sign == -1
        assert abs(res.theta_c[0] - (-1.0 - eps)) < 1e-12  # theta_c0 = 0 clipped
        assert final["clipped"] > 10, "the s = -1 projection never acted"
    if name.startswith("third_order"):
        assert ctrl.order == 3 and res.omega.shape[1] == 6
        assert np.ptp(res.r) > 2.0
    if name == "moving_band":
        assert np.ptp(res.uc_lower) > 0.5 and np.ptp(res.uc_upper) > 0.5
        assert np.abs(res.d).max() > 0.1
        assert final["clipped"] > 10, "the s = +1 projection never acted"  # gamma_c = 20
        # u_c was clamped onto the moving band away from the controller's own edges +-1
        clamped = ref["uc"][~inside]
        assert np.sum(np.abs(np.abs(clamped) - 1.0) > 0.05) > 10
    if name == "example2":
        # Example 2 tracks: the error has decayed by the end of the run
        assert abs(res.e[-1]) < 1e-2 * np.abs(res.e).max()
