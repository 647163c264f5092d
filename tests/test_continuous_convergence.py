"""tmrac.simulate converges to the continuous-time closed loop of SPEC §2 as dt -> 0.

The continuous loop (state x, x_r, theta_I, theta_c; u algebraic) is integrated with
solve_ivp. The projection of theta_c is handled exactly by switching between a free
phase and a sliding phase (theta_c frozen on s(1+theta_c) = eps) with terminal events.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import tmrac

# Example 1 (SPEC §6)
EX1 = dict(
    a=1.0,
    b=0.5,
    ar=-5.0,
    br=2.0,
    Q=5.0,
    Gi=9.0,
    Gp=0.6,
    gc=1.0,
    eps=0.5,
    lo=-1.0,
    hi=1.0,
    r=3.0,
    s=1,
)
T = 3.0
DTS = (1e-2, 1e-3, 1e-4)


class Loop:
    def __init__(self, p):
        self.p = p
        self.Pb = p["Q"] / (-2.0 * p["ar"]) * p["br"]  # scalar Lyapunov: 2 a_r P + Q = 0

    def signals(self, z):
        p = self.p
        x, xr, thI, thc = z[0], z[1], z[2:4], z[4]
        S = (x - xr) * self.Pb
        om = np.array([x, p["r"]])
        eta = S * om
        th = thI - p["Gp"] * eta
        v = th @ om
        uc = min(max(-v / (1.0 + thc), p["lo"]), p["hi"])
        u = v + (1.0 + thc) * uc
        return S, eta, th, uc, u

    def raw_thc_rate(self, z):
        S, _, _, uc, _ = self.signals(z)
        return -self.p["s"] * self.p["gc"] * S * uc

    def rhs(self, t, z, sliding):
        p = self.p
        S, eta, th, uc, u = self.signals(z)
        dthc = 0.0 if sliding else -p["s"] * p["gc"] * S * uc
        return np.r_[
            p["a"] * z[0] + p["b"] * u,
            p["ar"] * z[1] + p["br"] * (p["r"] + uc),
            -p["s"] * p["Gi"] * eta,
            dthc,
        ]

    def solve(self, t_end, method, max_step=1e-3):
        p = self.p
        s, eps = p["s"], p["eps"]
        boundary = eps - 1.0 if s > 0 else -1.0 - eps

        def hit(t, z, sliding):  # s(1+theta_c) - eps reaches 0 from above
            return s * (1.0 + z[4]) - eps

        hit.terminal, hit.direction = True, -1

        def leave(t, z, sliding):  # raw rate turns inward
            return s * self.raw_thc_rate(z)

        leave.terminal, leave.direction = True, 1

        t0, z0, sliding = 0.0, np.zeros(5), False
        segments, n_slides = [], 0
        while t0 < t_end:
            sol = solve_ivp(
                self.rhs,
                (t0, t_end),
                z0,
                method=method,
                rtol=1e-10,
                atol=1e-12,
                max_step=max_step,
                dense_output=True,
                args=(sliding,),
                events=[leave] if sliding else [hit],
            )
            assert sol.status >= 0, sol.message
            segments.append((t0, sol.t[-1], sol.sol))
            t0, z0 = sol.t[-1], sol.y[:, -1].copy()
            if sol.status == 1:  # an event ended the segment
                sliding = not sliding
                if sliding:
                    z0[4] = boundary
                    n_slides += 1
            assert len(segments) < 1000
        self.n_slides = n_slides
        return segments

    @staticmethod
    def evaluate(segments, t):
        out = np.empty((5, len(t)))
        for i, (a, b, f) in enumerate(segments):
            last = i == len(segments) - 1
            m = (t >= a) & ((t <= b) if last else (t < b))
            out[:, m] = f(t[m])
        return out


def discrete_run(p, dt):
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=[[p["ar"]]], b=[p["br"]]),
        dt=dt,
        tube=(p["lo"], p["hi"]),
        gamma_i=p["Gi"],
        gamma_p=p["Gp"],
        gamma_c=p["gc"],
        eps=p["eps"],
        Q=[[p["Q"]]],
        sign=p["s"],
    )
    return tmrac.simulate(tmrac.LinearPlant(A=[[p["a"]]], b=[p["b"]]), ctrl, r=p["r"], t_final=T)


# The second case drives theta_c onto the projection boundary (Example 1 with gamma_c = 20).
CASES = {"example1": EX1, "example1_projection": dict(EX1, gc=20.0)}


@pytest.fixture(scope="module", params=list(CASES))
def errors(request):
    p = CASES[request.param]
    loop = Loop(p)
    segs = loop.solve(T, "LSODA")
    # cross-check the reference itself with a second integrator
    check_t = np.linspace(0.0, T - 1e-2, 301)
    other = Loop.evaluate(Loop(p).solve(T, "DOP853"), check_t)
    assert np.max(np.abs(Loop.evaluate(segs, check_t) - other)) < 1e-7
    errs = {}
    for dt in DTS:
        res = discrete_run(p, dt)
        Z = Loop.evaluate(segs, res.t)
        sig = [loop.signals(Z[:, k]) for k in range(Z.shape[1])]
        u = np.array([q[4] for q in sig])
        th = np.array([q[2] for q in sig])
        errs[dt] = dict(
            x=np.max(np.abs(res.x[:, 0] - Z[0])),
            xr=np.max(np.abs(res.xr[:, 0] - Z[1])),
            u=np.max(np.abs(res.u - u)),
            theta=np.max(np.abs(res.theta - th)),
            theta_c=np.max(np.abs(res.theta_c - Z[4])),
        )
    return request.param, loop, errs


# Observed err(1e-4): x ~3.5e-4, xr ~2e-4, u ~4.6e-3, theta ~1e-3, theta_c ~8e-4.
BOUNDS_1E4 = dict(x=1e-3, xr=1e-3, u=1e-2, theta=3e-3, theta_c=2e-3)


@pytest.mark.parametrize("key", list(BOUNDS_1E4))
def test_first_order_convergence(errors, key):
    name, loop, errs = errors
    e2, e3, e4 = (errs[dt][key] for dt in DTS)
    assert e2 / e3 >= 5.0, (name, key, e2, e3)
    assert e3 / e4 >= 5.0, (name, key, e3, e4)
    assert e4 <= BOUNDS_1E4[key], (name, key, e4)


def test_projection_case_slides(errors):
    name, loop, errs = errors
    if name == "example1_projection":
        assert loop.n_slides >= 1, "theta_c never reached the boundary"
    else:
        assert loop.n_slides == 0
