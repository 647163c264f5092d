"""The robust terms of tmrac against an independent NumPy/SciPy implementation.

The reference loop below extends a plain SPEC §5 loop (exact ZOH from expm of the augmented
matrix, P from solve_continuous_lyapunov, forward Euler on theta_I, clipped Euler on theta_c)
by the robust terms exactly as documented in robust.hpp / adaptive_law.hpp /
tube_adaptation.hpp, per step k, S the scalar error signal (e^T P b_r, or e):

    S~ = dz(S)                        dead zone g0 (0: off)
    eta = S~ omega,  theta = theta_I - s Gamma_p eta,  v = theta^T omega
    param. 1: u_c = clamp(-v/(1+theta_c)), u_a = v + theta_c u_c
    param. 2: u_c = clamp(-v),             u_a = v            (theta_c never updated)
    u_cmd = u_a + u_c,  u = clamp(u_cmd, -u_max, u_max)
    h_k = (u - u_cmd)/theta_r^  if hedging and saturated, else 0
          theta_r^ = 1 + theta_c (param. 1 with tube), else s max(s theta[-1], eps)
    x_r <- Phi_r x_r + Gamma_r (r + u_c + h_k)       (the tube edges are not hedged)
    sigma_k = sigma + nu |S| + sigma_s(|theta_I|)    (|S| raw, not dead-zoned)
    theta_I <- theta_I - h s Gamma_I eta - h sigma_k Gamma_I theta_I
    theta_I <- ball projection, then box clip
    theta_c <- Pi(theta_c - h s gamma_c S~ u_c)       (param. 1 with tube only)

Each case asserts that the term it is named for was active, so no comparison passes
vacuously. All recorded signals must agree to 1e-9.
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import solve_continuous_lyapunov
from scipy.signal import tf2ss
from scipy_reference import zoh

import tmrac

RTOL = ATOL = 1e-9
SF_SIGNALS = (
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
OF_SIGNALS = ("y", "yr", "e", "yr_lower", "yr_upper", "u", "ua", "uc", "omega", "theta", "theta_c")
ROBUST_KEYS = (
    "parametrization",
    "sigma",
    "sigma0",
    "M0",
    "nu",
    "dead_zone",
    "theta_max",
    "theta_box",
    "u_max",
    "hedge",
)


# --------------------------------------------------------------------------------------
# the independent reference
# --------------------------------------------------------------------------------------


def dead_zone(S, g0):
    if g0 <= 0.0:
        return S
    if S > g0:
        return S - g0
    if S < -g0:
        return S + g0
    return 0.0


def switching_sigma(norm, sigma0, M0):
    if sigma0 <= 0.0 or norm <= M0:
        return 0.0
    if norm <= 2.0 * M0:
        return sigma0 * (norm / M0 - 1.0)
    return sigma0


class Adaptation:
    """theta, u_c, u_a, u, the hedge and the updates of theta_I and theta_c (SPEC §5 + robust)."""

    def __init__(
        self,
        m,
        h,
        tube,
        Gi,
        Gp,
        gc,
        eps,
        s,
        theta0,
        thc0,
        parametrization=1,
        sigma=0.0,
        sigma0=0.0,
        M0=0.0,
        nu=0.0,
        dead_zone=0.0,
        theta_max=math.inf,
        theta_box=None,
        u_max=math.inf,
        hedge=True,
    ):
        self.h, self.tube, self.Gi, self.Gp, self.gc, self.eps, self.s = h, tube, Gi, Gp, gc, eps, s
        self.param = parametrization
        self.sigma, self.sigma0, self.M0, self.nu, self.g0 = sigma, sigma0, M0, nu, dead_zone
        self.theta_max, self.u_max, self.hedge_on = theta_max, u_max, hedge
        self.box = (
            None
            if theta_box is None
            else (np.broadcast_to(theta_box[0], (m,)), np.broadcast_to(theta_box[1], (m,)))
        )
        self.thI = np.array(theta0, float)
        self.thc = self.proj(thc0)
        self.stats = dict(
            regime=[0, 0, 0],
            inside=0,
            outside=0,
            ball=0,
            box=0,
            saturated=0,
            hedged=0,
            thc_clipped=0,
            r_gain=0,
            r_gain_clipped=0,
        )

    def proj(self, th):
        return max(th, self.eps - 1.0) if self.s > 0 else min(th, -1.0 - self.eps)

    def compute(self, om, S, lo, hi):
        s = self.s
        Sd = dead_zone(S, self.g0)
        if self.g0 > 0.0:
            self.stats["inside" if abs(S) <= self.g0 else "outside"] += 1
        eta = Sd * om
        th = self.thI - s * (self.Gp @ eta)
        v = th @ om
        thc = self.thc
        if self.tube and self.param == 1:
            uc = min(max(-v / (1.0 + thc), lo), hi)
            ua = v + thc * uc
        elif self.tube:
            uc = min(max(-v, lo), hi)
            ua = v
        else:
            uc, ua = 0.0, v
        ucmd = ua + uc
        u = min(max(ucmd, -self.u_max), self.u_max)
        hk = 0.0
        if u != ucmd:
            self.stats["saturated"] += 1
            if self.hedge_on and math.isfinite(self.u_max):
                if self.tube and self.param == 1:
                    thr = 1.0 + thc
                else:
                    thr = s * max(s * th[-1], self.eps)
                    self.stats["r_gain_clipped" if s * th[-1] < self.eps else "r_gain"] += 1
                hk = (u - ucmd) / thr
                self.stats["hedged"] += 1
        self._last = (S, Sd, eta, uc)
        return dict(
            S=S, eta=eta, theta=th, theta_c=thc, v=v, uc=uc, ua=ua, u_command=ucmd, u=u, hedge=hk
        )

    def advance(self):
        S, Sd, eta, uc = self._last
        h, s, Gi = self.h, self.s, self.Gi
        norm = np.linalg.norm(self.thI)
        if self.sigma0 > 0.0:
            self.stats["regime"][0 if norm <= self.M0 else (1 if norm <= 2 * self.M0 else 2)] += 1
        sig = self.sigma + self.nu * abs(S) + switching_sigma(norm, self.sigma0, self.M0)
        new = self.thI - h * s * (Gi @ eta) - h * sig * (Gi @ self.thI)
        nn = np.linalg.norm(new)
        if nn > self.theta_max:
            new = new * (self.theta_max / nn)
            self.stats["ball"] += 1
        if self.box is not None:
            clipped = np.minimum(np.maximum(new, self.box[0]), self.box[1])
            self.stats["box"] += int(np.any(clipped != new))
            new = clipped
        self.thI = new
        if self.tube and self.param == 1:
            raw = self.thc - h * s * self.gc * Sd * uc
            self.thc = self.proj(raw)
            self.stats["thc_clipped"] += int(self.thc != raw)


def sf_reference(c):
    """State feedback: plant (A, b), reference (Ar, br), P from the Lyapunov equation."""
    h, r, d, N = c["h"], c["r"], c["d"], len(c["r"])
    Phi, Gam = zoh(c["A"], c["b"], h)
    Phr, Gar = zoh(c["Ar"], c["br"], h)
    P = solve_continuous_lyapunov(c["Ar"].T, -c["Q"])
    Pb = P @ c["br"]
    n = len(c["br"])
    ad = Adaptation(
        n + 1,
        h,
        c["tube"] is not None,
        c["Gi"],
        c["Gp"],
        c["gc"],
        c["eps"],
        c["s"],
        c["theta0"],
        c["thc0"],
        **c["robust"],
    )
    lo, hi = c["tube"] if c["tube"] is not None else (0.0, 0.0)
    x, xr, xl, xu = c["x0"].copy(), c["xr0"].copy(), c["xr0"].copy(), c["xr0"].copy()
    rec = {k: [] for k in SF_SIGNALS + ("u_command", "hedge", "theta_i_norm")}
    for k in range(N):
        e = x - xr
        om = np.r_[x, r[k]]
        sig = ad.compute(om, e @ Pb, lo, hi)
        sig.update(
            x=x, xr=xr, e=e, omega=om, xr_lower=xl, xr_upper=xu, theta_i_norm=np.linalg.norm(ad.thI)
        )
        for name in rec:
            rec[name].append(np.copy(sig[name]))
        xr = Phr @ xr + Gar * (r[k] + sig["uc"] + sig["hedge"])
        xl = Phr @ xl + Gar * (r[k] + lo)
        xu = Phr @ xu + Gar * (r[k] + hi)
        ad.advance()
        x = Phi @ x + Gam * (sig["u"] + d[k])
    out = {k: np.array(v) for k, v in rec.items()}
    final = dict(theta_i=ad.thI, theta_c=ad.thc, xr=xr, P=P)
    return out, final, ad.stats


def realise(num, den, rng):
    """tf2ss, then a random similarity transform: a realisation unlike tmrac's."""
    A, B, C, D = tf2ss(num, den)
    assert np.all(D == 0)
    n = A.shape[0]
    T = np.eye(n) + 0.3 * rng.normal(size=(n, n))
    Ti = np.linalg.inv(T)
    return Ti @ A @ T, Ti @ B[:, 0], C[0] @ T


class FilterBank:
    """H_f(s)[w] = [s^{n-2}, ..., 1]^T / lambda(s) [w], one tf2ss realisation per entry."""

    def __init__(self, lam, h):
        m = len(lam) - 1
        self.parts = []
        for i in range(m):
            A, B, C, _ = tf2ss(np.r_[1.0, np.zeros(m - 1 - i)], lam)
            Phi, Gam = zoh(A, B[:, 0], h)
            self.parts.append((Phi, Gam, C[0]))
        self.z = [np.zeros(len(p[1])) for p in self.parts]

    def output(self):
        return np.array([C @ z for (_, _, C), z in zip(self.parts, self.z)])

    def advance(self, w):
        self.z = [Phi @ z + Gam * w for (Phi, Gam, _), z in zip(self.parts, self.z)]


def of_reference(c):
    """Output feedback, zero initial states; the simulated plant is W_o (1 + Delta_m)."""
    rng = np.random.default_rng(99)
    h, r, d, N = c["h"], c["r"], c["d"], len(c["r"])
    num, den = np.asarray(c["num"], float), np.asarray(c["den"], float)
    if c.get("unmodelled") is not None:
        nd, dd = (np.asarray(p, float) for p in c["unmodelled"])
        num, den = np.polymul(num, np.polyadd(dd, nd)), np.polymul(den, dd)
    A, b, cp = realise(num, den, rng)
    Ar, br, cr = realise(c["num_r"], c["den_r"], rng)
    Phi, Gam = zoh(A, b, h)
    Phr, Gar = zoh(Ar, br, h)
    n = len(c["den"]) - 1
    f1 = FilterBank(c["lam"], h) if n > 1 else None
    f2 = FilterBank(c["lam"], h) if n > 1 else None
    ad = Adaptation(
        2 * n,
        h,
        c["tube"] is not None,
        c["Gi"],
        c["Gp"],
        c["gc"],
        c["eps"],
        c["s"],
        np.zeros(2 * n),
        0.0,
        **c["robust"],
    )
    lo, hi = c["tube"] if c["tube"] is not None else (0.0, 0.0)
    x = np.zeros(len(b))
    xr, xl, xu = np.zeros(len(br)), np.zeros(len(br)), np.zeros(len(br))
    rec = {k: [] for k in OF_SIGNALS + ("u_command", "hedge", "theta_i_norm")}
    for k in range(N):
        y, yr = cp @ x, cr @ xr
        e = y - yr
        om = np.r_[y, f1.output() if f1 else [], f2.output() if f2 else [], r[k]]
        sig = ad.compute(om, e, lo, hi)
        sig.update(
            y=y,
            yr=yr,
            e=e,
            omega=om,
            yr_lower=cr @ xl,
            yr_upper=cr @ xu,
            theta_i_norm=np.linalg.norm(ad.thI),
        )
        for name in rec:
            rec[name].append(np.copy(sig[name]))
        xr = Phr @ xr + Gar * (r[k] + sig["uc"] + sig["hedge"])
        xl = Phr @ xl + Gar * (r[k] + lo)
        xu = Phr @ xu + Gar * (r[k] + hi)
        if f1:
            f1.advance(sig["u"])
            f2.advance(y)
        ad.advance()
        x = Phi @ x + Gam * (sig["u"] + d[k])
    out = {k: np.array(v) for k, v in rec.items()}
    final = dict(theta_i=ad.thI, theta_c=ad.thc, yr=cr @ xr)
    return out, final, ad.stats


# --------------------------------------------------------------------------------------
# cases
# --------------------------------------------------------------------------------------


def spd(rng, n, scale, rank=None):
    M = rng.normal(size=(n, rank or n))
    G = M @ M.T / (rank or n)
    if rank is None:
        G += 0.5 * np.eye(n)
    return scale * G


# 2-state plant, unstable (eigenvalues 1, -2), matched by A_r (poles -2, -3):
# theta_x* = ([-6, -5] - [2, -1]) / 1.5, theta_r* = 6 / 1.5 = 4.
A2 = np.array([[0.0, 1.0], [2.0, -1.0]])
B2 = np.array([0.0, 1.5])
AR2 = np.array([[0.0, 1.0], [-6.0, -5.0]])
BR2 = np.array([0.0, 6.0])

# name -> robust options and case settings; what each must show is in check_features
SF_CASES = {
    "sigma": dict(robust=dict(sigma=0.5)),
    "switching_sigma": dict(robust=dict(sigma0=2.0, M0=0.9)),
    "e_modification": dict(robust=dict(nu=2.0)),
    "dead_zone": dict(robust=dict(dead_zone=0.05)),
    "ball": dict(robust=dict(theta_max=1.2)),
    "box": dict(robust=dict(theta_box=([-1.0, -0.5, -0.2], [0.4, 0.5, 0.8]))),
    "parametrization_2": dict(robust=dict(parametrization=2), thc0=0.3),
    "saturation_hedge": dict(robust=dict(u_max=5.0, hedge=True)),
    "saturation_no_hedge": dict(robust=dict(u_max=5.0, hedge=False)),
    # hedging with theta_r^ from the r-gain: parametrization (ii), classical MRAC, and s = -1
    "saturation_hedge_parametrization_2": dict(robust=dict(parametrization=2, u_max=5.0)),
    "saturation_hedge_classical": dict(robust=dict(u_max=5.0), tube=None),
    "saturation_hedge_negative_sign": dict(robust=dict(u_max=5.0), negative=True),
    "saturation_hedge_classical_negative_sign": dict(
        robust=dict(u_max=5.0), tube=None, negative=True
    ),
    "combination": dict(
        robust=dict(
            sigma=0.1,
            sigma0=1.0,
            M0=0.6,
            nu=0.5,
            dead_zone=0.05,
            theta_max=1.5,
            theta_box=(-1.2, 1.2),
            u_max=5.0,
            hedge=True,
        ),
        d=True,
    ),
}


def sf_case(name):
    rng = np.random.default_rng(4321)
    h, N = 2e-3, 3000
    t = np.arange(N) * h
    c = dict(
        A=A2,
        b=B2,
        x0=np.array([0.3, -0.2]),
        Ar=AR2,
        br=BR2,
        h=h,
        N=N,
        r=1.0 + 1.5 * np.sin(2.0 * t) + 0.8 * np.sign(np.sin(0.9 * t)),
        d=np.zeros(N),
        Gi=spd(rng, 3, 3.0),
        Gp=spd(rng, 3, 0.3, rank=2),
        gc=2.0,
        eps=0.5,
        Q=spd(rng, 2, 2.0),
        theta0=np.array([-0.2, 0.1, 0.3]),
        thc0=0.1,
        s=1,
        xr0=np.array([0.1, 0.0]),
        tube=(-1.0, 1.0),
    )
    spec = SF_CASES[name]
    c["robust"] = dict(spec["robust"])
    if "tube" in spec:
        c["tube"] = spec["tube"]
    if "thc0" in spec:
        c["thc0"] = spec["thc0"]
    if spec.get("d"):
        c["d"] = 0.4 + 0.3 * np.sin(5.0 * t)
    if spec.get("negative"):
        c.update(b=-B2, s=-1, theta0=-c["theta0"], thc0=-1.6)
    return c


def sf_run(c):
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=c["Ar"], b=c["br"]),
        dt=c["h"],
        tube=c["tube"],
        gamma_i=c["Gi"],
        gamma_p=c["Gp"],
        gamma_c=c["gc"],
        eps=c["eps"],
        Q=c["Q"],
        theta0=c["theta0"],
        theta_c0=c["thc0"],
        sign=c["s"],
        xr0=c["xr0"],
        **c["robust"],
    )
    plant = tmrac.LinearPlant(A=c["A"], b=c["b"], x0=c["x0"])
    res = tmrac.simulate(plant, ctrl, r=c["r"], t_final=c["N"] * c["h"], d=c["d"])
    return ctrl, res


# Example 2 (SPEC §7), and the Rohrs plant (order 1, unmodelled dynamics) for the product path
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
    N=6000,
    tube=(-1.0, 1.0),
)
OF_CASES = {
    "ex2_sigma_deadzone_saturation_hedge": dict(
        robust=dict(sigma=0.2, dead_zone=0.02, u_max=7.5, hedge=True)
    ),
    "ex2_sigma_deadzone_saturation_no_hedge": dict(
        robust=dict(sigma=0.2, dead_zone=0.02, u_max=7.5, hedge=False)
    ),
    "ex2_switching_emod_ball_box_param2": dict(
        robust=dict(
            parametrization=2,
            sigma0=1.0,
            M0=0.5,
            nu=0.5,
            theta_max=1.2,
            theta_box=(-0.8, 0.8),
            u_max=7.5,
        )
    ),
    "ex2_classical_sigma_saturation_hedge": dict(robust=dict(sigma=0.2, u_max=5.5), tube=None),
    "rohrs_sigma_deadzone_saturation": dict(
        robust=dict(sigma=0.2, u_max=0.4, dead_zone=0.01), rohrs=True, tube=None
    ),
}


def of_case(name):
    spec = OF_CASES[name]
    c = dict(EX2)
    if spec.get("rohrs"):
        c.update(
            num=[2.0],
            den=[1.0, 1.0],
            unmodelled=([-1.0, -30.0, 0.0], [1.0, 30.0, 229.0]),
            num_r=[3.0],
            den_r=[1.0, 3.0],
            lam=None,
            Gi=np.eye(2),
            Gp=np.zeros((2, 2)),
            tube=(-0.5, 0.5),
            N=5000,
        )
    c["robust"] = dict(spec["robust"])
    if "tube" in spec:
        c["tube"] = spec["tube"]
    t = np.arange(c["N"]) * c["h"]
    if spec.get("rohrs"):
        c["r"] = 0.3 + 1.85 * np.sin(16.1 * t)
    else:
        c["r"] = np.where(np.sin(0.8 * t) >= 0.0, 1.0, -1.0)  # one switch at t = 3.93 s
    c["d"] = 0.2 * np.sin(3.0 * t) + 0.1
    return c


def of_run(c):
    n = len(c["den"]) - 1
    ctrl = tmrac.OutputFeedbackTMRAC(
        tmrac.ReferenceModel.from_transfer_function(c["num_r"], c["den_r"]),
        order=n,
        lam=c["lam"],
        dt=c["h"],
        tube=c["tube"],
        gamma_i=c["Gi"],
        gamma_p=c["Gp"],
        gamma_c=c["gc"],
        eps=c["eps"],
        sign=c["s"],
        **c["robust"],
    )
    plant = tmrac.LinearPlant.from_transfer_function(
        c["num"], c["den"], unmodelled=c.get("unmodelled")
    )
    res = tmrac.simulate(plant, ctrl, r=c["r"], t_final=c["N"] * c["h"], d=c["d"])
    return ctrl, res


# --------------------------------------------------------------------------------------
# tests
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module", params=list(SF_CASES))
def sf(request):
    c = sf_case(request.param)
    ctrl, res = sf_run(c)
    ref, final, stats = sf_reference(c)
    return request.param, c, ctrl, res, ref, final, stats


@pytest.fixture(scope="module", params=list(OF_CASES))
def of(request):
    c = of_case(request.param)
    ctrl, res = of_run(c)
    ref, final, stats = of_reference(c)
    return request.param, c, ctrl, res, ref, final, stats


def test_state_feedback_signals_match_reference(sf):
    name, c, ctrl, res, ref, final, _ = sf
    assert res.n_steps == c["N"]
    for key in SF_SIGNALS:
        got = np.asarray(getattr(res, key))
        assert got.shape == ref[key].shape, key
        assert_allclose(got, ref[key], rtol=RTOL, atol=ATOL, err_msg=f"{name}: {key}")
    # u_command = u_a + u_c, and u is its clip
    assert_allclose(res.ua + res.uc, ref["u_command"], rtol=RTOL, atol=ATOL)
    # the state carried past the last step, and the last step's u_command and hedge
    assert_allclose(ctrl.theta_i_state, final["theta_i"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.theta_c_state, final["theta_c"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.xr_state, final["xr"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.u_command, ref["u_command"][-1], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.hedge, ref["hedge"][-1], rtol=RTOL, atol=ATOL)
    # non-trivial: adaptation moved every gain and the error was not negligible
    assert np.ptp(ref["theta"], axis=0).min() > 1e-3
    assert np.abs(ref["e"]).max() > 1e-2


def test_output_feedback_signals_match_reference(of):
    name, c, ctrl, res, ref, final, _ = of
    assert res.n_steps == c["N"]
    for key in OF_SIGNALS:
        got = np.asarray(getattr(res, key))
        assert got.shape == ref[key].shape, key
        assert_allclose(got, ref[key], rtol=RTOL, atol=ATOL, err_msg=f"{name}: {key}")
    assert_allclose(res.ua + res.uc, ref["u_command"], rtol=RTOL, atol=ATOL)
    # x is the state of tmrac's own realisation (of W_o (1 + Delta_m) if given): y = c^T x
    plant = tmrac.LinearPlant.from_transfer_function(
        c["num"], c["den"], unmodelled=c.get("unmodelled")
    )
    assert_allclose(res.x @ plant.c, res.y, rtol=1e-12, atol=1e-12)
    assert_allclose(ctrl.theta_i_state, final["theta_i"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.theta_c_state, final["theta_c"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.c_r @ ctrl.xr_state, final["yr"], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.u_command, ref["u_command"][-1], rtol=RTOL, atol=ATOL)
    assert_allclose(ctrl.hedge, ref["hedge"][-1], rtol=RTOL, atol=ATOL)
    assert np.ptp(ref["theta"], axis=0).min() > 1e-3
    assert np.abs(ref["e"]).max() > 1e-2


def check_features(name, c, ctrl, res, ref, stats):
    """Each case exercises what it is named for (counted in the reference run)."""
    rob = c["robust"]
    N = c["N"]
    u_max = rob.get("u_max", math.inf)
    assert ctrl.parametrization == rob.get("parametrization", 1)
    assert ctrl.u_max == u_max
    if rob.get("sigma0", 0.0) > 0.0:
        low, mid, high = stats["regime"]
        assert low > 10 and mid > 10 and high > 10, (
            f"switching sigma: steps per regime {stats['regime']}"
        )
    if rob.get("dead_zone", 0.0) > 0.0:
        assert stats["inside"] > 10 and stats["outside"] > 10, stats
        inside = np.abs(ref["S" if "S" in ref else "e"]) <= rob["dead_zone"]
        assert inside.sum() == stats["inside"]
    if math.isfinite(rob.get("theta_max", math.inf)):
        assert stats["ball"] > 10, "the ball projection never acted"
        assert ref["theta_i_norm"].max() <= rob["theta_max"] * (1 + 1e-12)
        assert_allclose(ref["theta_i_norm"].max(), rob["theta_max"], rtol=1e-9)
    if rob.get("theta_box") is not None:
        assert stats["box"] > 10, "the box projection never acted"
    if math.isfinite(u_max):
        assert stats["saturated"] > 10, "the actuator limit was never reached"
        assert np.abs(res.u).max() <= u_max
        assert np.abs(ref["u_command"]).max() > u_max + 0.1
        # the library's own record: u is exactly the clip of u_a + u_c
        u_cmd = res.ua + res.uc
        np.testing.assert_array_equal(res.u, np.clip(u_cmd, -u_max, u_max))
        assert np.sum(np.abs(u_cmd) > u_max) > 10
        sat = np.abs(ref["u_command"]) > u_max
        if rob.get("hedge", True):
            assert stats["hedged"] == stats["saturated"]
            assert np.all(ref["hedge"][sat] != 0.0) and np.all(ref["hedge"][~sat] == 0.0)
            r_gain_used = stats["r_gain"] + stats["r_gain_clipped"]
            if c["tube"] is None or rob.get("parametrization", 1) == 2:
                assert r_gain_used == stats["hedged"]  # theta_r^ = s max(s theta_r, eps)
            else:
                assert r_gain_used == 0  # theta_r^ = 1 + theta_c
        else:
            assert stats["hedged"] == 0 and np.all(ref["hedge"] == 0.0)
    if rob.get("parametrization", 1) == 2 or c["tube"] is None:
        # theta_c is never updated: constant at its (projected) initial value
        assert np.all(res.theta_c == res.theta_c[0])
        assert ctrl.theta_c_state == res.theta_c[0]
    else:
        assert np.ptp(res.theta_c) > 1e-3
    if c["tube"] is not None:
        lo, hi = c["tube"]
        inside = (ref["uc"] > lo) & (ref["uc"] < hi)
        assert inside.sum() > 10 and (~inside).sum() > 10, "need interior and clamped u_c"
        if rob.get("parametrization", 1) == 2:
            # (16) literally: u_c = clamp(-u_a)
            np.testing.assert_array_equal(res.uc, np.clip(-res.ua, lo, hi))
    assert N == res.n_steps


def check_changes_the_run(c, res, run):
    """The robust settings of the case matter: the same case without them (and, for a
    saturated case, with hedging toggled) runs measurably differently in the library."""
    rob = c["robust"]
    plain = {k: v for k, v in rob.items() if k == "parametrization"}
    variants = [dict(c, robust=plain if plain != rob else {})]  # param. (ii) alone: vs (i)
    if math.isfinite(rob.get("u_max", math.inf)):
        variants.append(dict(c, robust=dict(rob, hedge=not rob.get("hedge", True))))
    for other in variants:
        _, res2 = run(other)
        assert np.abs(res2.theta - res.theta).max() > 1e-2, other["robust"]


def test_state_feedback_case_features(sf):
    name, c, ctrl, res, ref, final, stats = sf
    check_features(name, c, ctrl, res, ref, stats)
    check_changes_the_run(c, res, sf_run)
    if name == "parametrization_2":
        assert res.theta_c[0] == c["thc0"]
    if name.endswith("negative_sign"):
        assert ctrl.sign == -1
    if name in (
        "saturation_hedge_parametrization_2",
        "saturation_hedge_classical",
        "saturation_hedge_classical_negative_sign",
    ):
        # theta_r^ = s max(s theta_r, eps) took both branches: the clip and the r-gain itself
        assert stats["r_gain"] > 10 and stats["r_gain_clipped"] > 10, stats


def test_output_feedback_case_features(of):
    name, c, ctrl, res, ref, final, stats = of
    check_features(name, c, ctrl, res, ref, stats)
    check_changes_the_run(c, res, of_run)
    if c.get("unmodelled") is not None:
        # the simulated plant is W_o (1 + Delta_m): order 3 for the Rohrs plant, order 1 modelled
        assert res.x.shape[1] == 3 and ctrl.order == 1


def test_tube_edges_are_not_hedged():
    """Classical MRAC, saturated: both tube edges are the reference model driven by r alone.
    With hedging x_r leaves them; without hedging x_r is exactly the edge."""
    c = sf_case("saturation_hedge_classical")
    _, res = sf_run(c)
    assert_allclose(res.xr_lower, res.xr_upper, rtol=0, atol=0)
    assert np.abs(res.xr - res.xr_lower).max() > 1e-2
    c = dict(c, robust=dict(c["robust"], hedge=False))
    _, res = sf_run(c)
    assert_allclose(res.xr, res.xr_lower, rtol=0, atol=0)


def test_step_api_u_command_and_hedge_every_step():
    """ctrl.step on the reference's plant states returns the reference's u, u_command, hedge."""
    c = sf_case("combination")
    ref, _, _ = sf_reference(c)
    ctrl, _ = sf_run(c)
    ctrl.reset()
    got = {k: [] for k in ("u", "u_command", "hedge", "uc", "theta")}
    for k in range(c["N"]):
        u = ctrl.step(ref["x"][k], c["r"][k])
        assert u == ctrl.u
        for name in got:
            got[name].append(np.copy(getattr(ctrl, name)))
    for name, vals in got.items():
        assert_allclose(np.array(vals), ref[name], rtol=RTOL, atol=ATOL, err_msg=name)
    assert np.sum(np.array(got["hedge"]) != 0.0) > 10
