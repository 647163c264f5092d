"""tmrac.simulate (output feedback) converges to the continuous-time loop of SPEC §3 as dt -> 0.

The continuous Example 2 loop (plant x, reference x_r, filters x1, x2, theta_I, theta_c;
u algebraic, u_c = clamp(...)) is integrated with solve_ivp at tight tolerances. The plant
is realised here with tf2ss (not tmrac's realisation). The projection of theta_c is exact:
free and sliding phases (theta_c frozen on s(1+theta_c) = eps) switched by terminal events.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import tf2ss

import tmrac

# Example 2 (SPEC §7): y = (s+3)/(s^2+3s-10) u, y_r = 1/(s+1) u_r, lambda = s+2
EX2 = dict(
    num=[1.0, 3.0],
    den=[1.0, 3.0, -10.0],
    ar=-1.0,
    br=1.0,
    cr=1.0,
    lam0=2.0,
    Gi=5.0,
    Gp=0.5,
    gc=1.0,
    eps=0.5,
    lo=-1.0,
    hi=1.0,
    r=-2.0,
    s=1,
)
T = 3.0
DTS = (1e-2, 1e-3, 1e-4)


class Loop:
    """z = [x (2), x_r, x1, x2, theta_I (4), theta_c]."""

    def __init__(self, p):
        self.p = p
        A, B, C, _ = tf2ss(p["num"], p["den"])
        self.A, self.b, self.c = A, B[:, 0], C[0]

    def signals(self, z):
        p = self.p
        x, xr, x1, x2, thI, thc = z[0:2], z[2], z[3], z[4], z[5:9], z[9]
        y = self.c @ x
        e = y - p["cr"] * xr
        om = np.array([y, x1, x2, p["r"]])
        eta = e * om
        th = thI - p["s"] * p["Gp"] * eta
        v = th @ om
        uc = min(max(-v / (1.0 + thc), p["lo"]), p["hi"])
        u = v + (1.0 + thc) * uc
        return y, e, eta, th, uc, u

    def raw_thc_rate(self, z):
        _, e, _, _, uc, _ = self.signals(z)
        return -self.p["s"] * self.p["gc"] * e * uc

    def rhs(self, t, z, sliding):
        p = self.p
        y, e, eta, th, uc, u = self.signals(z)
        return np.r_[
            self.A @ z[0:2] + self.b * u,
            p["ar"] * z[2] + p["br"] * (p["r"] + uc),
            -p["lam0"] * z[3] + u,
            -p["lam0"] * z[4] + y,
            -p["s"] * p["Gi"] * eta,
            0.0 if sliding else self.raw_thc_rate(z),
        ]

    def solve(self, t_end, method):
        s, eps = self.p["s"], self.p["eps"]
        edge = eps - 1.0 if s > 0 else -1.0 - eps

        def hit(t, z, sliding):  # s(1+theta_c) - eps reaches 0 from above
            return s * (1.0 + z[9]) - eps

        hit.terminal, hit.direction = True, -1

        def leave(t, z, sliding):  # the raw rate turns inward
            return s * self.raw_thc_rate(z)

        leave.terminal, leave.direction = True, 1

        t0, z0, sliding = 0.0, np.zeros(10), False
        segments, self.n_slides = [], 0
        while t0 < t_end:
            sol = solve_ivp(
                self.rhs,
                (t0, t_end),
                z0,
                method=method,
                rtol=1e-10,
                atol=1e-12,
                max_step=1e-3,
                dense_output=True,
                args=(sliding,),
                events=[leave] if sliding else [hit],
            )
            assert sol.status >= 0, sol.message
            segments.append((t0, sol.t[-1], sol.sol))
            t0, z0 = sol.t[-1], sol.y[:, -1].copy()
            if sol.status == 1:
                sliding = not sliding
                if sliding:
                    z0[9] = edge
                    self.n_slides += 1
            assert len(segments) < 1000
        return segments

    @staticmethod
    def evaluate(segments, t):
        out = np.empty((10, len(t)))
        for i, (a, b, f) in enumerate(segments):
            last = i == len(segments) - 1
            m = (t >= a) & ((t <= b) if last else (t < b))
            out[:, m] = f(t[m])
        return out


def discrete_run(p, dt):
    ctrl = tmrac.OutputFeedbackTMRAC(
        tmrac.ReferenceModel.from_transfer_function([p["cr"] * p["br"]], [1.0, -p["ar"]]),
        order=2,
        lam=[1.0, p["lam0"]],
        dt=dt,
        tube=(p["lo"], p["hi"]),
        gamma_i=p["Gi"],
        gamma_p=p["Gp"],
        gamma_c=p["gc"],
        eps=p["eps"],
        sign=p["s"],
    )
    return tmrac.simulate(
        tmrac.LinearPlant.from_transfer_function(p["num"], p["den"]), ctrl, r=p["r"], t_final=T
    )


# The second case drives theta_c onto the projection edge (Example 2 with gamma_c = 20).
CASES = {"example2": EX2, "example2_projection": dict(EX2, gc=20.0)}


@pytest.fixture(scope="module", params=list(CASES))
def errors(request):
    p = CASES[request.param]
    loop = Loop(p)
    segs = loop.solve(T, "LSODA")
    # cross-check the reference with a second integrator
    check_t = np.linspace(0.0, T - 1e-2, 301)
    other = Loop.evaluate(Loop(p).solve(T, "DOP853"), check_t)
    assert np.max(np.abs(Loop.evaluate(segs, check_t) - other)) < 1e-7
    errs, uc = {}, None
    for dt in DTS:
        res = discrete_run(p, dt)
        Z = Loop.evaluate(segs, res.t)
        sig = [loop.signals(Z[:, k]) for k in range(Z.shape[1])]
        y = np.array([q[0] for q in sig])
        th = np.array([q[3] for q in sig])
        u = np.array([q[5] for q in sig])
        uc = np.array([q[4] for q in sig])
        errs[dt] = dict(
            y=np.max(np.abs(res.y - y)),
            u=np.max(np.abs(res.u - u)),
            theta=np.max(np.abs(res.theta - th)),
            theta_c=np.max(np.abs(res.theta_c - Z[9])),
            yr=np.max(np.abs(res.yr - p["cr"] * Z[2])),
        )
    return request.param, loop, errs, uc


# Observed err(1e-4), both cases: y ~2.7e-4, u ~2.1e-3, theta ~5.8e-4, theta_c ~4e-4,
# yr ~7e-5 (ratios ~10 per decade: first order, from holding u over each step).
BOUNDS_1E4 = dict(y=8e-4, u=6e-3, theta=2e-3, theta_c=1.2e-3, yr=2e-4)


@pytest.mark.parametrize("key", list(BOUNDS_1E4))
def test_first_order_convergence(errors, key):
    name, loop, errs, _ = errors
    e2, e3, e4 = (errs[dt][key] for dt in DTS)
    assert e2 / e3 >= 5.0, (name, key, e2, e3)
    assert e3 / e4 >= 5.0, (name, key, e3, e4)
    assert e4 <= BOUNDS_1E4[key], (name, key, e4)


def test_cases_exercise_tube_and_projection(errors):
    name, loop, errs, uc = errors
    p = CASES[name]
    inside = (uc > p["lo"]) & (uc < p["hi"])
    assert inside.any() and (~inside).any(), "need interior and clamped u_c"
    if name == "example2_projection":
        assert loop.n_slides >= 1, "theta_c never reached the edge"
    else:
        assert loop.n_slides == 0
