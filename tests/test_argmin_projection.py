"""u_c is the exact minimiser of u^2 over the band, and the projection keeps s(1+theta_c) >= eps."""

import numpy as np
import pytest

import tmrac

DT = 1e-3
EX1_REF = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
GRID = np.linspace(0.0, 1.0, 20001)


def example1(r, T=10.0, tube=None, plant_b=0.5, **kw):
    opts = dict(dt=DT, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, gamma_c=1.0, eps=0.5, Q=[[5.0]])
    opts.update(kw)
    ctrl = tmrac.StateFeedbackTMRAC(EX1_REF, **opts)
    return tmrac.simulate(tmrac.LinearPlant([[1.0]], [plant_b]), ctrl, r=r, t_final=T, tube=tube)


def three_state():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [2.0, -1.0, 0.5]])
    b = np.array([0.0, 0.0, 1.5])
    Ar = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]])
    br = np.array([0.0, 0.0, 6.0])
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=Ar, b=br),
        dt=DT,
        tube=(-0.5, 1.0),
        gamma_i=3.0,
        gamma_p=0.2,
        gamma_c=2.0,
        eps=0.5,
        Q=np.eye(3),
    )
    plant = tmrac.LinearPlant(A, b, x0=[0.5, -0.2, 0.1])
    return tmrac.simulate(plant, ctrl, r=lambda t: 1.0 + 2.0 * np.sin(1.5 * t), t_final=8.0)


def moving_band():
    t = np.arange(int(round(10.0 / DT))) * DT
    lo = -1.0 - 0.5 * np.sin(1.3 * t)
    hi = 0.2 + 0.8 * np.cos(0.7 * t) ** 2
    return example1(lambda tk: 3.0 * np.sin(0.8 * tk), tube=(lo, hi))


RUNS = {
    "example1_r+3": lambda: example1(3.0),
    "example1_r-3": lambda: example1(-3.0),
    "three_state": three_state,
    "moving_band": moving_band,
}


@pytest.fixture(scope="module")
def runs():
    return {name: make() for name, make in RUNS.items()}


@pytest.mark.parametrize("name", list(RUNS))
def test_uc_is_brute_force_argmin(runs, name):
    res = runs[name]
    lo, hi, uc, thc = res.uc_lower, res.uc_upper, res.uc, res.theta_c
    assert np.all(lo <= uc) and np.all(uc <= hi)
    v = res.ua - thc * uc  # u_a = v + theta_c u_c (8)
    g = 1.0 + thc
    assert np.allclose(v + g * uc, res.u, rtol=1e-12, atol=1e-12)
    J_uc = (v + g * uc) ** 2
    for k0 in range(0, res.n_steps, 100):
        sl = slice(k0, k0 + 100)
        grid = lo[sl, None] + (hi[sl] - lo[sl])[:, None] * GRID  # endpoints exact
        J = g[sl, None] * grid
        J += v[sl, None]
        J *= J
        i = np.argmin(J, axis=1)
        Jmin = J[np.arange(len(i)), i]
        tol = 1e-12 * (1.0 + v[sl] ** 2 + (g[sl] * np.maximum(abs(lo[sl]), abs(hi[sl]))) ** 2)
        assert np.all(J_uc[sl] <= Jmin + tol), k0
        spacing = (hi[sl] - lo[sl]) / (len(GRID) - 1)
        assert np.all(np.abs(uc[sl] - grid[np.arange(len(i)), i]) <= spacing * (1 + 1e-9)), k0


def test_interior_and_clamped_cases_occur(runs):
    n_inside = n_clamped = 0
    for name, res in runs.items():
        inside = (res.uc > res.uc_lower) & (res.uc < res.uc_upper)
        n_inside += inside.sum()
        n_clamped += (~inside).sum()
        if inside.any():  # interior minimiser: u is driven to zero
            assert np.max(np.abs(res.u[inside])) < 1e-9, name
    assert n_inside > 100 and n_clamped > 100
    for name in ("three_state", "moving_band"):
        inside = (runs[name].uc > runs[name].uc_lower) & (runs[name].uc < runs[name].uc_upper)
        assert 0.05 < inside.mean() < 0.95, name


# (b) projection: large gamma_c and a big initial tracking error (x_r(0) = 5, x(0) = 0)
# drive theta_c onto s(1 + theta_c) = eps, with s = +1 and s = -1 (plant gain b < 0).
PROJ = [
    (s, eps, xr0, r) for s in (1, -1) for eps in (0.5, 0.2) for xr0, r in ((5.0, 3.0), (-5.0, 3.0))
]


@pytest.mark.parametrize("s,eps,xr0,r", PROJ)
def test_projection_keeps_theta_c_feasible(s, eps, xr0, r):
    res = example1(r, gamma_c=200.0, eps=eps, sign=s, xr0=[xr0], plant_b=0.5 * s)
    thc = res.theta_c
    boundary = eps - 1.0 if s > 0 else -1.0 - eps
    assert np.all(s * (1.0 + thc) >= eps)  # exactly, in floating point
    # The clip value sits within a few ulps of the exact boundary, and is reached.
    at_bound = np.abs(thc - boundary) <= 4 * np.spacing(abs(boundary))
    assert np.sum(at_bound) > 50, "the bound was never reached"
    assert np.all(s * thc >= s * boundary - 4 * np.spacing(abs(boundary)))
    # the loop still tracks with theta_c pinned at times
    assert np.abs(res.e[0, 0]) == 5.0 and np.max(np.abs(res.e[-1000:])) < 1e-3
