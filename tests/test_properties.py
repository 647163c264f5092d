"""Property tests (hypothesis): the guarantees of Theorems 1 and 2 on random problems.

Each example draws a random problem that satisfies the paper's assumptions, runs
``tmrac.simulate`` and checks a property that must hold for *every* such problem:

* state feedback (Theorem 1): a random Hurwitz ``A_r`` (n = 1..3), ``b_r`` without zero
  entries, a matched plant ``A = A_r - b θx*ᵀ``, ``b = b_r / θr*`` with ``|θr*|`` in
  [0.5, 3] of either sign, ``ε <= |θr*|``, ``s = sign(θr*)``, random SPD gains (scalar
  or full matrices), random bands (possibly not containing 0, possibly moving);
* output feedback (Theorem 2): ``y = k_p N(s)/D(s) u`` of order 1..2 with ``N`` Hurwitz,
  ``D`` random (often unstable), ``W_r = k_r/(s + a_r)``, ``ε <= |k_r/k_p|``.

Properties: the band holds and ``u_c`` is the argmin of ``u²`` over it at every step;
``s(1 + θ_c) >= ε`` holds exactly at every step; all signals stay finite; the Lyapunov
function of Theorem 1 never grows and bounds ``∫eᵀQe`` (checked at dt = 1e-4: the sampled
loop deviates from the continuous one by O(dt), which at dt = 1e-3 reaches tens of percent
on stiff random problems); with a constant ``r`` the tracking error dies out (on a
sub-family with no slow corners, since Theorems 1 and 2 give no rate).

Environment
-----------
TMRAC_HYPOTHESIS_EXAMPLES
    Examples per property (default 80: 400 cases in all, about 10 s).
    Raise it for a deeper search, e.g. ``TMRAC_HYPOTHESIS_EXAMPLES=2000``. The
    examples are derandomized (the same ones on every run) and nothing is written to
    a ``.hypothesis`` database.
"""

import os

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.linalg import solve_continuous_lyapunov

import tmrac

settings.register_profile(
    "tmrac-properties",
    max_examples=int(os.environ.get("TMRAC_HYPOTHESIS_EXAMPLES", "80")),
    derandomize=True,
    deadline=None,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
# Applied per test rather than loaded globally, so other test files keep their settings.
PROFILE = settings.get_profile("tmrac-properties")

DT = 1e-3


def floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def as_matrix(g, m):
    return g * np.eye(m) if np.isscalar(g) else np.asarray(g)


# ---------------------------------------------------------------- strategies


@st.composite
def spd(draw, m, lo, hi):
    """A scalar gain or a full symmetric matrix with eigenvalues in [lo, hi]."""
    if draw(st.booleans()):
        return draw(floats(lo, hi))
    ev = draw(arrays(float, m, elements=floats(lo, hi)))
    R, _ = np.linalg.qr(draw(arrays(float, (m, m), elements=floats(-1.0, 1.0))))
    G = R @ np.diag(ev) @ R.T
    return 0.5 * (G + G.T)  # exactly symmetric


@st.composite
def band_signal(draw, steps, moving):
    """(lo, hi) constant, or per-step arrays piecewise constant; lo <= hi, 0 not always inside."""

    def one():
        lo = draw(floats(-3.0, 3.0))
        return lo, lo + draw(st.sampled_from([0.0, 0.0, 1.0, 1.0, 1.0])) * draw(floats(0.0, 3.0))

    if not moving or draw(st.booleans()):
        return one()
    cuts = sorted(draw(st.lists(st.integers(1, steps - 1), min_size=1, max_size=4)))
    lo, hi = np.empty(steps), np.empty(steps)
    for a, b in zip([0] + cuts, cuts + [steps]):
        lo[a:b], hi[a:b] = one()
    return lo, hi


@st.composite
def exciting_band(draw, r):
    """A band that keeps the reference input r + u_c at least 0.5 away from 0.

    With u_r = 0 the loop is in adaptive regulation, where e dies out at no useful rate.
    """
    lo = draw(floats(0.5 - abs(r), 3.0))
    hi = lo + draw(st.sampled_from([0.0, 1.0])) * draw(floats(0.0, 3.0))
    return (lo, hi) if r > 0 else (-hi, -lo)


@st.composite
def reference_input(draw, steps, constant_only=False, dt=DT):
    if constant_only:
        return draw(floats(1.0, 3.0)) * draw(st.sampled_from([-1.0, 1.0]))
    kind = draw(st.sampled_from(["constant", "square", "sines"]))
    t = np.arange(steps) * dt
    if kind == "constant":
        return draw(floats(-3.0, 3.0))
    if kind == "square":
        a, period = draw(floats(0.5, 3.0)), draw(floats(0.5, 4.0))
        return a * np.where(np.sin(2 * np.pi * t / period) >= 0.0, 1.0, -1.0)
    a = draw(arrays(float, 2, elements=floats(0.0, 1.5)))
    w = draw(arrays(float, 2, elements=floats(0.3, 4.0)))
    return draw(floats(-1.0, 1.0)) + a[0] * np.sin(w[0] * t) + a[1] * np.cos(w[1] * t)


@st.composite
def state_feedback_problem(draw, tube, fast=False, dt=DT):
    """A matched plant and a controller whose assumptions hold (SPEC §2).

    fast: a sub-family for the convergence property, where the tracking error must die out
    within the horizon: a reference model with stable margin >= 1 and moderate
    non-normality, and Γ_I scaled to a minimum adaptation speed (see below).
    """
    n = draw(st.integers(1, 3))
    M = draw(arrays(float, (n, n), elements=floats(-1.0, 1.0) if fast else floats(-2.0, 2.0)))
    margin = draw(floats(1.0, 3.0) if fast else floats(0.5, 3.0))
    Ar = M - (np.max(np.linalg.eigvals(M).real) + margin) * np.eye(n)
    br = draw(arrays(float, n, elements=floats(0.3, 2.0)))
    br = br * np.array(draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=n, max_size=n)))
    thr = draw(floats(0.5, 3.0)) * draw(st.sampled_from([-1.0, 1.0]))
    thx = draw(arrays(float, n, elements=floats(-2.0, 2.0)))
    b = br / thr
    A = Ar - np.outer(b, thx)
    # Q is rescaled so that |P b_r| lies in [0.5, 2]: the adaptation speed, and with it the
    # discretisation error of forward Euler at dt = 1e-3, then stays modest.
    Q = draw(spd(n, 0.5, 2.0))
    P = solve_continuous_lyapunov(Ar.T, -as_matrix(Q, n))
    Q = Q * draw(floats(0.5, 2.0)) / np.linalg.norm(P @ br)
    gamma_i = draw(spd(n + 1, 0.5, 10.0))
    if fast:
        # Γ_I scaled so that the adaptation loop gain λ_min(Γ_I) b_rᵀPb_r/|θr*| (how fast S ω
        # acts back on e through b_r/θr*) lies in [2, 5]: fast enough to finish in time.
        P = solve_continuous_lyapunov(Ar.T, -as_matrix(Q, n))
        loop = np.linalg.eigvalsh(as_matrix(gamma_i, n + 1))[0] * (br @ P @ br) / abs(thr)
        gamma_i = gamma_i * draw(floats(2.0, 5.0)) / loop
    ctrl_args = dict(
        dt=dt,
        tube=tube,
        Q=Q,
        gamma_i=gamma_i,
        gamma_p=draw(spd(n + 1, 0.0, 1.0)),
        gamma_c=draw(floats(1.0 if fast else 0.2, 3.0)),
        eps=abs(thr) * draw(floats(0.05, 1.0)),
        sign=int(np.sign(thr)),
        theta_c0=draw(floats(-3.0, 3.0)),
        theta0=draw(st.none() | arrays(float, n + 1, elements=floats(-2.0, 2.0))),
    )
    return dict(
        n=n,
        Ar=Ar,
        br=br,
        A=A,
        b=b,
        thr=thr,
        thx=thx,
        x0=draw(arrays(float, n, elements=floats(-1.0, 1.0))),
        ctrl=ctrl_args,
    )


def run_state_feedback(p, r, t_final, band=None, **kw):
    ctrl = tmrac.StateFeedbackTMRAC(tmrac.ReferenceModel(A=p["Ar"], b=p["br"]), **p["ctrl"])
    plant = tmrac.LinearPlant(p["A"], p["b"], x0=p["x0"])
    return ctrl, tmrac.simulate(plant, ctrl, r=r, t_final=t_final, tube=band, **kw)


@st.composite
def output_feedback_problem(draw, tube, fast=False):
    """y = k_p N/D u, relative degree one, minimum phase; W_r = k_r/(s + a_r) (SPR).

    fast: reference, zeros and filter no slower than 1/s, and Γ_I, γ_c not small (the
    convergence property).
    """
    slowest = 1.0 if fast else 0.5
    n = draw(st.integers(1, 2))
    kr, ar = draw(floats(0.5, 2.0)), draw(floats(slowest, 3.0))
    kp = draw(floats(0.5, 2.0)) * draw(st.sampled_from([-1.0, 1.0]))
    hurwitz = lambda: np.poly(-np.array([draw(floats(slowest, 4.0)) for _ in range(n - 1)]))
    N, lam = hurwitz(), hurwitz() if n > 1 else None
    D = np.r_[1.0, draw(arrays(float, n, elements=floats(-3.0, 3.0)))]
    thr = kr / kp  # θr* of Theorem 2
    ctrl_args = dict(
        order=n,
        lam=lam,
        dt=DT,
        tube=tube,
        gamma_i=draw(spd(2 * n, 2.0 if fast else 0.5, 10.0)),
        gamma_p=draw(spd(2 * n, 0.0, 1.0)),
        gamma_c=draw(floats(1.0 if fast else 0.2, 3.0)),
        eps=abs(thr) * draw(floats(0.05, 1.0)),
        sign=int(np.sign(kp)),
        theta_c0=draw(floats(-3.0, 3.0)),
    )
    return dict(
        n=n,
        ref=([kr], [1.0, ar]),
        plant=(kp * np.atleast_1d(N), D),
        x0=draw(arrays(float, n, elements=floats(-1.0, 1.0))),
        ctrl=ctrl_args,
    )


def run_output_feedback(p, r, t_final, band=None, **kw):
    ref = tmrac.ReferenceModel.from_transfer_function(*p["ref"])
    ctrl = tmrac.OutputFeedbackTMRAC(ref, **p["ctrl"])
    plant = tmrac.LinearPlant.from_transfer_function(*p["plant"], x0=p["x0"])
    return ctrl, tmrac.simulate(plant, ctrl, r=r, t_final=t_final, tube=band, **kw)


# ---------------------------------------------------------------- checks


def per_step(band, steps):
    lo, hi = band
    return np.broadcast_to(lo, steps).astype(float), np.broadcast_to(hi, steps).astype(float)


def check_band_argmin_projection(ctrl, res, band, eps, sign):
    steps = res.n_steps
    lo, hi = per_step(band, steps)
    for name in ("u", "ua", "uc", "theta_c", "theta", "omega"):
        assert np.all(np.isfinite(getattr(res, name))), name
    # The band, exactly: u_c is a clamp onto it.
    assert np.all(res.uc >= lo) and np.all(res.uc <= hi)
    # The projection, exactly in floating point (the nudged edge), at every step.
    assert np.all(sign * (1.0 + res.theta_c) >= eps)
    assert sign * (1.0 + ctrl.theta_c_state) >= eps
    # u_c minimises u² = (v + (1 + θ_c) u_c)² over the band: zero inside it; at an edge the
    # derivative 2 u (1 + θ_c) must point out of the band.
    g = 1.0 + res.theta_c
    tol = 1e-12 * (1.0 + np.abs(res.ua) + np.abs(res.uc) * (1.0 + np.abs(res.theta_c)))
    inside = (res.uc > lo) & (res.uc < hi)
    assert np.all(np.abs(res.u[inside]) <= tol[inside])
    at_lo, at_hi = (res.uc == lo) & (lo < hi), (res.uc == hi) & (lo < hi)
    assert np.all(res.u[at_lo] * g[at_lo] >= -tol[at_lo])
    assert np.all(res.u[at_hi] * g[at_hi] <= tol[at_hi])
    # u = u_a + u_c, u_a = v + θ_c u_c with v = θᵀω.
    v = np.einsum("ki,ki->k", res.theta, res.omega)
    np.testing.assert_allclose(
        res.ua, v + res.theta_c * res.uc, rtol=1e-9, atol=1e-9 * (1 + np.max(np.abs(v)))
    )


def lyapunov(p, ctrl, res):
    """V_k = eᵀPe + (|θ_I - θ*|²_{Γ_I⁻¹} + (1 + θ_c - θr*)²/γ_c) / |θr*| along the run.

    Theorem 1 (with the PI law): dV/dt = -eᵀQe - 2 S² ωᵀΓ_pω/|θr*| <= 0 for any admissible
    u_c; the projection only lowers V because θ_c* = θr* - 1 lies in the projection set.
    """
    n, c, s = p["n"], p["ctrl"], p["ctrl"]["sign"]
    Gi, Gp = as_matrix(c["gamma_i"], n + 1), as_matrix(c["gamma_p"], n + 1)
    theta_star = np.r_[p["thx"], p["thr"]]
    # The record has θ = θ_I - s Γ_p η; recover θ_I.
    theta_i = res.theta + s * (res.S[:, None] * res.omega) @ Gp.T
    d = theta_i - theta_star
    V = np.einsum("ki,ij,kj->k", res.e, ctrl.P, res.e)
    V += np.einsum("ki,ij,kj->k", d, np.linalg.inv(Gi), d) / abs(p["thr"])
    if c["tube"] is not None:
        V += (1.0 + res.theta_c - p["thr"]) ** 2 / c["gamma_c"] / abs(p["thr"])
    eQe = np.einsum("ki,ij,kj->k", res.e, as_matrix(c["Q"], n), res.e)
    return V, eQe


# ---------------------------------------------------------------- properties

T_SHORT, T_LYAP, T_CONV = 3.0, 4.0, 40.0
DT_FINE = 1e-4


@PROFILE
@given(data=st.data())
def test_state_feedback_band_argmin_projection(data):
    steps = int(round(T_SHORT / DT))
    band = data.draw(band_signal(steps, moving=True), label="band")
    p = data.draw(state_feedback_problem(tube=(-1.0, 1.0)), label="problem")
    r = data.draw(reference_input(steps), label="r")
    ctrl, res = run_state_feedback(p, r, T_SHORT, band=band, max_abs=1e8)
    check_band_argmin_projection(ctrl, res, band, p["ctrl"]["eps"], p["ctrl"]["sign"])


@PROFILE
@given(data=st.data(), tube=st.booleans())
def test_state_feedback_lyapunov_function_never_grows(data, tube):
    steps = int(round(T_LYAP / DT_FINE))
    p = data.draw(
        state_feedback_problem(tube=(-1.0, 1.0) if tube else None, dt=DT_FINE), label="problem"
    )
    band = data.draw(band_signal(steps, moving=True), label="band") if tube else None
    r = data.draw(reference_input(steps, dt=DT_FINE), label="r")
    ctrl, res = run_state_feedback(p, r, T_LYAP, band=band)
    V, eQe = lyapunov(p, ctrl, res)
    assert np.all(np.isfinite(V))
    # Slack for the sampled loop (forward Euler, u held over a step): O(dt). At dt = 1e-4 a
    # search of 3000 examples saw V grow by at most 2e-5 V(0) and the L2 sum exceed
    # V(0) - V(T) by at most 1.4% of V(0).
    v_slack, l2_slack = 1e-3 * V[0] + 1e-12, 5e-2 * V[0] + 1e-12
    assert np.max(V) <= V[0] + v_slack
    # Integral of eᵀQe <= V(0) - V(T): e is in L2.
    assert np.sum(eQe) * DT_FINE <= V[0] - V[-1] + l2_slack
    # Hence bounded: λ_min(P) |e|² <= V <= V(0), and x = e + x_r with x_r driven by a bounded input.
    e_bound = np.sqrt((V[0] + v_slack) / np.linalg.eigvalsh(ctrl.P)[0])
    assert np.max(np.linalg.norm(res.e, axis=1)) <= e_bound
    assert np.max(np.abs(res.x)) <= e_bound + np.max(np.abs(res.xr))


@PROFILE
@given(data=st.data(), tube=st.booleans())
def test_state_feedback_tracking_error_dies_out_for_constant_r(data, tube):
    p = data.draw(
        state_feedback_problem(tube=(-1.0, 1.0) if tube else None, fast=True), label="problem"
    )
    r = data.draw(reference_input(0, constant_only=True), label="r")
    band = data.draw(exciting_band(r), label="band") if tube else None
    _, res = run_state_feedback(p, r, T_CONV, band=band)
    e = np.linalg.norm(res.e, axis=1)
    # e -> 0 (Theorem 1), at no guaranteed rate; in the `fast` family a search of 3000
    # examples saw at most 0.015 of the peak in the last second (median ~1e-13). Outside it
    # (slow reference poles, small Γ_I or γ_c, r + u_c near 0) e was found still at 0.24 of
    # its peak after 40 s (0.69 for output feedback).
    assert np.max(e[-1000:]) <= 0.1 * np.max(e) + 1e-9


@PROFILE
@given(data=st.data())
def test_output_feedback_band_argmin_projection_bounded(data):
    steps = int(round(T_SHORT / DT))
    band = data.draw(band_signal(steps, moving=True), label="band")
    p = data.draw(output_feedback_problem(tube=(-1.0, 1.0)), label="problem")
    r = data.draw(reference_input(steps), label="r")
    # max_abs turns an unbounded loop into a SimulationError, i.e. a failure.
    ctrl, res = run_output_feedback(p, r, T_SHORT, band=band, max_abs=1e6)
    check_band_argmin_projection(ctrl, res, band, p["ctrl"]["eps"], p["ctrl"]["sign"])
    assert np.all(np.isfinite(res.y)) and np.all(np.isfinite(res.x))


@PROFILE
@given(data=st.data(), tube=st.booleans())
def test_output_feedback_tracking_error_dies_out_for_constant_r(data, tube):
    p = data.draw(
        output_feedback_problem(tube=(-1.0, 1.0) if tube else None, fast=True), label="problem"
    )
    r = data.draw(reference_input(0, constant_only=True), label="r")
    band = data.draw(exciting_band(r), label="band") if tube else None
    _, res = run_output_feedback(p, r, T_CONV, band=band, max_abs=1e6)
    e = np.abs(res.e)
    # Theorem 2: e -> 0. A search of 3000 examples saw at most 0.063 of the peak in the
    # last second.
    assert np.max(e[-1000:]) <= 0.25 * np.max(e) + 1e-9
