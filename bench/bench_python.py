"""Python-side benchmarks of tmrac against peers measured in the same run.

1. ``tmrac.simulate`` (10^4 steps) on Example 1 (SPEC §6) and on a 4-state plant, against
   (a) a plain-Python loop of SPEC §5 (floats and lists only),
   (b) a NumPy per-step loop of SPEC §5,
   (c) python-control: the controller as a discrete-time ``control.nlsys`` (dt = h) connected
       to the ZOH plant with ``control.interconnect``, and the closed loop as one ``nlsys``,
       both run by ``control.input_output_response`` on the same grid,
   (d) ``scipy.integrate.solve_ivp`` of the continuous-time closed loop (SPEC §2).
   Every peer's u(t) is compared with tmrac's, to show it is the same problem.
2. ``ctrl.step`` called from Python per sample against the cheapest bound call available.
3. ``tmrac.simulate_many`` throughput with 1 and 2 threads (64 cases of Example 1).
4. MIMO (SPEC §9): ``tmrac.simulate`` of Example 3 (n = 4, m = 2, 2·10^4 steps) against
   (a) a plain-Python loop of the same step, its u_c QP by the same active sets in lists,
   (b1) a NumPy per-step loop, u_c from ``scipy.optimize.lsq_linear`` (method ``bvls``, an
   exact bounded least squares: min |v + G u_c|² over the box, which is the QP for R = I),
   (b2) the same NumPy loop, u_c from a small NumPy active-set solver (the library's order:
   all free, primal-dual updates, then every active set; ``np.linalg.solve`` per candidate).

Times are timeit-style: ``number`` calls per repeat, ``repeat`` repeats; best and median of
the per-call time. Ratios are peer time / tmrac time ("x faster"). Nothing asserts on timing.
Run it directly or through ``python bench/run.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import os
import platform
import statistics
import sys
import time
import warnings

# OpenBLAS helper threads spin-wait after a BLAS call; on a 2-core machine they would take the
# second core from the code being timed (simulate_many's second thread above all). The peers'
# matrices are tiny, so one BLAS thread costs them nothing.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import tmrac  # noqa: E402
from tmrac.examples import EXAMPLE1  # noqa: E402

H = 1e-3
STEPS = 10_000
R = 3.0


# ---- the problems -----------------------------------------------------------------------


class Problem:
    """Example 1 generalised to n states (n = 1 is Example 1 exactly; see bench_common.hpp):
    A_r = -5 I + superdiag(1), b_r = 2·1, plant A = A_r + b_r (3/n) 1ᵀ, b = b_r / 4,
    Q = 5 I, Γ_I = 9 I, Γ_p = 0.6 I, band [-1, 1], γ_c = 1, ε = 0.5, h = 1e-3, r = 3."""

    def __init__(self, n):
        self.n, self.m = n, n + 1
        if n == 1:
            p = EXAMPLE1
            self.Ar, self.br = np.array([[p["a_r"]]]), np.array([p["b_r"]])
            self.A, self.b = np.array([[p["a"]]]), np.array([p["b"]])
            self.Q, self.gi, self.gp = p["Q"], p["gamma_i"], p["gamma_p"]
            self.band, self.gc, self.eps = p["tube"], p["gamma_c"], p["eps"]
            assert p["dt"] == H
        else:
            self.Ar = -5.0 * np.eye(n) + np.diag(np.ones(n - 1), 1)
            self.br = 2.0 * np.ones(n)
            self.A = self.Ar + np.outer(self.br, np.full(n, 3.0 / n))
            self.b = self.br / 4.0
            self.Q, self.gi, self.gp = 5.0, 9.0, 0.6
            self.band, self.gc, self.eps = (-1.0, 1.0), 1.0, 0.5
        self.name = "Example 1 (n=1)" if n == 1 else f"{n}-state plant"
        # Setup shared by the peers (not timed): the same P, ZOH pairs and gains tmrac uses.
        self.P = tmrac.solve_lyapunov(self.Ar, self.Q * np.eye(n))
        self.Pb = self.P @ self.br
        self.Phr, self.Gr = tmrac.zoh(self.Ar, self.br, H)
        self.Ph, self.G = tmrac.zoh(self.A, self.b, H)
        self.GI = self.gi * np.eye(self.m)
        self.GP = self.gp * np.eye(self.m)
        self.edge = self.eps - 1.0  # s = +1: theta_c >= eps - 1

    def controller(self):
        ref = tmrac.ReferenceModel(self.Ar, self.br)
        return tmrac.StateFeedbackTMRAC(
            ref,
            dt=H,
            tube=self.band,
            gamma_i=self.gi,
            gamma_p=self.gp,
            gamma_c=self.gc,
            eps=self.eps,
            Q=self.Q,
        )

    def plant(self):
        return tmrac.LinearPlant(self.A, self.b)


# ---- the peers ----------------------------------------------------------------------------


def plain_python(pr, steps=STEPS):
    """SPEC §5 with Python floats and lists; returns (u, x) lists."""
    n, m = pr.n, pr.m
    Pb = pr.Pb.tolist()
    Phr, Gr = pr.Phr.tolist(), pr.Gr.tolist()
    Ph, G = pr.Ph.tolist(), pr.G.tolist()
    GIh = (H * pr.GI).tolist()
    GP = pr.GP.tolist()
    lo, hi = pr.band
    hgc, edge, r = H * pr.gc, pr.edge, R
    x, xr, thI, thc = [0.0] * n, [0.0] * n, [0.0] * m, 0.0
    us, xs = [0.0] * steps, [None] * steps
    rng_n, rng_m = range(n), range(m)
    for k in range(steps):
        xs[k] = x
        S = 0.0
        for i in rng_n:
            S += (x[i] - xr[i]) * Pb[i]
        w = x + [r]
        eta = [S * wi for wi in w]
        v = 0.0
        for i in rng_m:
            row = GP[i]
            th = thI[i]
            for j in rng_m:
                th -= row[j] * eta[j]
            v += th * w[i]
        uc = min(max(-v / (1.0 + thc), lo), hi)
        u = v + thc * uc + uc
        us[k] = u
        ur = r + uc
        xr = [sum([a * b for a, b in zip(Phr[i], xr)]) + Gr[i] * ur for i in rng_n]
        thI = [thI[i] - sum([a * b for a, b in zip(GIh[i], eta)]) for i in rng_m]
        thc = max(thc - hgc * S * uc, edge)
        x = [sum([a * b for a, b in zip(Ph[i], x)]) + G[i] * u for i in rng_n]
    return us, xs


def numpy_loop(pr, steps=STEPS):
    """SPEC §5 with one NumPy operation per vector quantity per step; returns (u, x) arrays."""
    n = pr.n
    Pb, Phr, Gr, Ph, G, GP = pr.Pb, pr.Phr, pr.Gr, pr.Ph, pr.G, pr.GP
    GIh = H * pr.GI
    lo, hi = pr.band
    hgc, edge, r = H * pr.gc, pr.edge, R
    x, xr, thI, thc = np.zeros(n), np.zeros(n), np.zeros(pr.m), 0.0
    w = np.empty(pr.m)
    U, X = np.empty(steps), np.empty((steps, n))
    for k in range(steps):
        X[k] = x
        S = float((x - xr) @ Pb)
        w[:n] = x
        w[n] = r
        eta = S * w
        theta = thI - GP @ eta
        v = float(theta @ w)
        uc = min(max(-v / (1.0 + thc), lo), hi)
        u = v + thc * uc + uc
        U[k] = u
        xr = Phr @ xr + Gr * (r + uc)
        thI = thI - GIh @ eta
        thc = max(thc - hgc * S * uc, edge)
        x = Ph @ x + G * u
    return U, X


def _control_controller_fns(pr):
    n, Pb, GP, GIh, Phr, Gr = pr.n, pr.Pb, pr.GP, H * pr.GI, pr.Phr, pr.Gr
    lo, hi = pr.band
    hgc, edge, m = H * pr.gc, pr.edge, pr.m

    def signals(z, inp):
        x, r = inp[:n], inp[n]
        xr, thI, thc = z[:n], z[n : n + m], z[n + m]
        S = float((x - xr) @ Pb)
        eta = S * inp  # omega = [x; r] is the controller's input vector itself
        v = float((thI - GP @ eta) @ inp)
        uc = min(max(-v / (1.0 + thc), lo), hi)
        return xr, thI, thc, r, S, eta, v, uc

    def output(t, z, inp, params):
        _, _, thc, _, _, _, v, uc = signals(z, inp)
        return np.array([v + thc * uc + uc])

    def update(t, z, inp, params):
        xr, thI, thc, r, S, eta, v, uc = signals(z, inp)
        return np.concatenate(
            [Phr @ xr + Gr * (r + uc), thI - GIh @ eta, [max(thc - hgc * S * uc, edge)]]
        )

    return update, output


def control_interconnect(pr, steps=STEPS):
    """Controller nlsys (dt = h) + ZOH plant ss, interconnected; returns (u, x)."""
    import control as ct

    n = pr.n
    update, output = _control_controller_fns(pr)
    xn = [f"x[{i}]" for i in range(n)]
    ctrl = ct.nlsys(
        update, output, inputs=xn + ["r"], outputs=["u"], states=2 * n + 2, dt=H, name="ctrl"
    )
    plant = ct.ss(
        pr.Ph,
        pr.G.reshape(-1, 1),
        np.eye(n),
        np.zeros((n, 1)),
        dt=H,
        inputs=["u"],
        outputs=xn,
        name="plant",
    )
    loop = ct.interconnect([ctrl, plant], inplist=["r"], outlist=["u"] + xn)
    T = np.arange(steps) * H
    resp = ct.input_output_response(loop, T, np.full(steps, R), X0=0.0)
    return resp.outputs[0], resp.outputs[1:].T


def control_closed_loop(pr, steps=STEPS):
    """The whole closed loop (plant x, x_r, θ_I, θ_c) as one discrete nlsys; returns (u, x)."""
    import control as ct

    n, m = pr.n, pr.m
    update_c, output_c = _control_controller_fns(pr)
    Ph, G = pr.Ph, pr.G

    def update(t, z, r, params):
        x, zc = z[:n], z[n:]
        inp = np.append(x, r)
        u = output_c(t, zc, inp, params)[0]
        return np.concatenate([Ph @ x + G * u, update_c(t, zc, inp, params)])

    def output(t, z, r, params):
        x = z[:n]
        return np.concatenate([output_c(t, z[n:], np.append(x, r), params), x])

    sys_ = ct.nlsys(
        update,
        output,
        inputs=["r"],
        outputs=["u"] + [f"x[{i}]" for i in range(n)],
        states=3 * n + 2,
        dt=H,
        name="closed_loop",
    )
    T = np.arange(steps) * H
    resp = ct.input_output_response(sys_, T, np.full(steps, R), X0=np.zeros(3 * n + 2))
    del m
    return resp.outputs[0], resp.outputs[1:].T


def scipy_continuous(pr, steps=STEPS, rtol=1e-6, atol=1e-9):
    """solve_ivp (RK45) of the continuous loop of SPEC §2; returns (u, x) on the grid."""
    from scipy.integrate import solve_ivp

    n, m = pr.n, pr.m
    A, b, Ar, br, Pb, GP, GI = pr.A, pr.b, pr.Ar, pr.br, pr.Pb, pr.GP, pr.GI
    lo, hi = pr.band
    gc, edge = pr.gc, pr.edge

    def sig(z):
        x, xr, thI, thc = z[:n], z[n : 2 * n], z[2 * n : 2 * n + m], z[2 * n + m]
        S = float((x - xr) @ Pb)
        w = np.append(x, R)
        eta = S * w
        v = float((thI - GP @ eta) @ w)
        uc = min(max(-v / (1.0 + thc), lo), hi)
        return x, xr, thc, S, eta, v, uc

    def rhs(t, z):
        x, xr, thc, S, eta, v, uc = sig(z)
        u = v + (1.0 + thc) * uc
        dthc = -gc * S * uc
        if thc <= edge and dthc < 0.0:  # projection (11)
            dthc = 0.0
        return np.concatenate([A @ x + b * u, Ar @ xr + br * (R + uc), -GI @ eta, [dthc]])

    T = np.arange(steps) * H
    sol = solve_ivp(
        rhs, (0.0, T[-1]), np.zeros(3 * n + 2), method="RK45", t_eval=T, rtol=rtol, atol=atol
    )
    Z = sol.y.T
    U = np.empty(steps)
    for k in range(steps):
        _, _, thc, _, _, v, uc = sig(Z[k])
        U[k] = v + (1.0 + thc) * uc
    return U, Z[:, :n], sol.nfev


# ---- timing -------------------------------------------------------------------------------


def timed(fn, number, repeat):
    """Per-call seconds of fn: (best, median) over `repeat` repeats of `number` calls."""
    times = []
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeat):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            times.append((time.perf_counter() - t0) / number)
    finally:
        if gc_was:
            gc.enable()
    return min(times), statistics.median(times)


def fmt_t(s):
    if s < 1e-6:
        return f"{s * 1e9:8.1f} ns"
    if s < 1e-3:
        return f"{s * 1e6:8.2f} us"
    if s < 1.0:
        return f"{s * 1e3:8.2f} ms"
    return f"{s:8.3f} s "


def header():
    model = "(unknown)"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import scipy

    try:
        import control

        ctv = control.__version__
    except ImportError:
        ctv = "(missing)"
    print(
        f"bench_python: CPU {model}, {os.cpu_count()} CPUs, load average "
        f"{'/'.join(f'{x:.1f}' for x in os.getloadavg())}; Python "
        f"{platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"control {ctv}, tmrac {tmrac.__version__} ({os.path.dirname(tmrac.__file__)}); "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}"
    )


# ---- 1. simulate against the peers -----------------------------------------------------


def _has_signals_arg():
    import inspect

    return "signals" in inspect.signature(tmrac.simulate).parameters


def bench_simulate(pr, quick):
    ctrl, plant = pr.controller(), pr.plant()
    res = tmrac.simulate(plant, ctrl, r=R, t_final=STEPS * H)
    u_ref, x_ref = res.u, res.x
    sim = lambda: tmrac.simulate(plant, ctrl, r=R, t_final=STEPS * H)  # noqa: E731
    t_tm = timed(sim, 20, 15)

    # Where simulate's time goes: the _core call (C++ loop, output allocation, first touch of
    # the output pages) against the Python wrapper around it.
    core_fn = tmrac._core.simulate_state_feedback
    spent = [0.0]

    def wrapped(*a, **k):
        t0 = time.perf_counter()
        try:
            return core_fn(*a, **k)
        finally:
            spent[0] += time.perf_counter() - t0

    tmrac._core.simulate_state_feedback = wrapped
    t_call = t_free = 0.0
    try:
        for _ in range(50):
            t0 = time.perf_counter()
            res_k = sim()
            t1 = time.perf_counter()
            del res_k  # frees the 12 output arrays
            t_free += time.perf_counter() - t1
            t_call += t1 - t0
    finally:
        tmrac._core.simulate_state_feedback = core_fn
    total = t_call + t_free
    shares = (spent[0] / total, (t_call - spent[0]) / total, t_free / total)

    rows = [("tmrac.simulate (all 12 signals)", t_tm)]
    if _has_signals_arg():
        sim_ux = lambda: tmrac.simulate(
            plant,
            ctrl,
            r=R,
            t_final=STEPS * H,  # noqa: E731
            signals=("u", "x"),
        )
        rows.append(("tmrac.simulate(signals=('u','x'))", timed(sim_ux, 20, 15)))
    t_ux = rows[1][1] if len(rows) == 2 else None
    rows.append(
        (
            "tmrac.simulate(record_every=100)",
            timed(
                lambda: tmrac.simulate(plant, ctrl, r=R, t_final=STEPS * H, record_every=100),
                20,
                15,
            ),
        )
    )

    def sim_touch_all():  # the default, then every field read once (derived ones computed)
        res_k = sim()
        for f in dataclasses.fields(res_k):
            getattr(res_k, f.name)

    rows.append(("... and every field read", timed(sim_touch_all, 20, 15)))

    peers = [
        ("(a) plain Python loop", lambda: plain_python(pr), 1, 3 if quick else 5),
        ("(b) NumPy per-step loop", lambda: numpy_loop(pr), 1, 3 if quick else 5),
        (
            "(c1) python-control interconnect",
            lambda: control_interconnect(pr),
            1,
            2 if quick else 3,
        ),
        ("(c2) python-control 1 nlsys", lambda: control_closed_loop(pr), 1, 2 if quick else 3),
        ("(d) scipy solve_ivp RK45", lambda: scipy_continuous(pr), 1, 3 if quick else 5),
    ]
    print(f"\n{pr.name}: {STEPS} steps, h = {H}, r = {R}")
    print(f"  {'tmrac':<36}{'best':>12}{'median':>12}{'ns/step':>10}")
    for name, t in rows:
        print(f"  {name:<36}{fmt_t(t[0]):>12}{fmt_t(t[1]):>12}{t[0] / STEPS * 1e9:>10.0f}")
    print(
        "  (all 12 signals: the loop records x, xr, theta, u, ua, uc, S, theta_c; e, omega, the "
        "tube edges, t, d and the band are derived on first access, which the last row includes)"
    )
    print(
        f"  (20 calls x 15 repeats, each call's result dropped at once. Of a call and the freeing "
        f"of its result: {100 * shares[0]:.0f}% inside the C++ call "
        f"_core.simulate_state_feedback (loop, output allocation, first touch), "
        f"{100 * shares[1]:.0f}% Python wrapper, {100 * shares[2]:.0f}% freeing the arrays)"
    )
    print(
        f"  {'peer (u and x kept)':<36}{'best':>12}{'median':>12}{'peer / simulate':>18}"
        f"{'peer / simulate':>17}{'max|u - u_tmrac|':>18}{'max|x - x_tmrac|':>18}"
    )
    print(f"  {'':<36}{'':>12}{'':>12}{'best    median':>18}{'(u,x) best':>17}")
    out = {}
    for name, fn, number, repeat in peers:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = fn()
            t = timed(fn, number, repeat)
        u, x = np.asarray(got[0], dtype=float), np.asarray(got[1], dtype=float).reshape(STEPS, -1)
        du, dx = np.max(np.abs(u - u_ref)), np.max(np.abs(x - x_ref))
        extra = f"  ({got[2]} RHS calls)" if len(got) > 2 else ""
        ux = f"{t[0] / t_ux[0]:>16.0f}x" if t_ux else f"{'-':>17}"
        print(
            f"  {name:<36}{fmt_t(t[0]):>12}{fmt_t(t[1]):>12}"
            f"{t[0] / t_tm[0]:>9.0f}x {t[1] / t_tm[1]:>6.0f}x{ux}{du:>18.2e}{dx:>18.2e}{extra}"
        )
        out[name] = (t[0] / t_tm[0], t[1] / t_tm[1], t[0] / t_ux[0] if t_ux else None)
    c1, c2 = out["(c1) python-control interconnect"], out["(c2) python-control 1 nlsys"]
    npl = out["(b) NumPy per-step loop"]
    pc = min(c1[0], c2[0])

    def verdict(x, target):
        return f"{x:.0f}x -> {'MET' if x >= target else 'NOT MET'}"

    print(
        f"  targets, default simulate (all signals), best/best: >= 1000x python-control (the "
        f"faster variant, c2): {verdict(pc, 1000)}; >= 100x NumPy loop: "
        f"{verdict(npl[0], 100)}"
    )
    if t_ux:
        print(
            f"  same targets against simulate(signals=('u','x')), which keeps what the peers "
            f"keep: python-control {verdict(min(c1[2], c2[2]), 1000)}; NumPy loop "
            f"{verdict(npl[2], 100)}"
        )
    return t_tm


# ---- 2. ctrl.step from Python against the binding floor --------------------------------


def bench_binding(quick):
    pr = Problem(1)
    ctrl, plant = pr.controller(), pr.plant()
    xs = list(tmrac.simulate(plant, ctrl, r=R, t_final=STEPS * H).x)  # (1,) float64 rows
    core = tmrac._core.StateFeedbackTMRAC
    get_u, get_order = core.u.fget, core.order.fget
    step, reset, set_band = ctrl.step, ctrl.reset, ctrl._set_band
    noop = getattr(ctrl, "_noop", None)  # a bound method that does nothing (newer builds)

    def loop_empty():
        for _x in xs:
            pass

    def loop_step():
        reset()
        for x in xs:
            step(x, R)

    def loop_u():
        for _x in xs:
            get_u(ctrl)

    def loop_order():
        for _x in xs:
            get_order(ctrl)

    def loop_reset():
        for _x in xs:
            reset()

    def loop_band():
        for _x in xs:
            set_band(-1.0, 1.0)

    def loop_noop():
        for _x in xs:
            noop()

    repeat = 5 if quick else 9
    rows = [
        ("empty Python loop (for x in xs: pass)", loop_empty),
        ("ctrl.step(x, r)", loop_step),
        ("ctrl.u  (property getter, returns float)", loop_u),
        ("ctrl.order  (property getter, returns int)", loop_order),
        ("ctrl.reset()  (method, no args)", loop_reset),
        ("ctrl._set_band(-1.0, 1.0)  (2 float args)", loop_band),
    ]
    if noop is not None:
        rows.append(("ctrl._noop()  (method that does nothing)", loop_noop))
    t = {name: timed(fn, 3, repeat) for name, fn in rows}
    empty = t[rows[0][0]][0] / STEPS
    floor_name = min((r[0] for r in rows[2:]), key=lambda k: t[k][0])
    floor = t[floor_name][0] / STEPS
    stp = t["ctrl.step(x, r)"][0] / STEPS
    print(
        f"\nctrl.step from Python, per call (Example 1; x: the (1,) float64 rows of a run; "
        f"{STEPS} calls x 3 x {repeat} repeats; times include the loop)"
    )
    print(f"  {'call':<46}{'best':>12}{'median':>12}{'minus loop':>12}")
    for name, _ in rows:
        b, m = t[name][0] / STEPS, t[name][1] / STEPS
        print(f"  {name:<46}{fmt_t(b):>12}{fmt_t(m):>12}{fmt_t(max(b - empty, 0.0)):>12}")
    ratio = stp / floor
    ratio_net = (stp - empty) / max(floor - empty, 1e-12)
    print(
        f"  binding floor = cheapest bound call: {floor_name.split('  ')[0]}. The bound object "
        f"holds StateFeedbackTMRAC<1>: its C++ step alone is step_bench's 'fixed' n=1 row"
    )
    print(
        f"  ctrl.step / floor = {ratio:.2f}x (loop included), {ratio_net:.2f}x (loop "
        f"subtracted); target <= 3x -> {'MET' if ratio <= 3 else 'NOT MET'}"
        f"{'' if ratio_net <= 3 else ' (NOT MET with the loop subtracted)'}"
    )


# ---- 3. simulate_many ---------------------------------------------------------------------


def bench_many(quick):
    pr = Problem(1)
    cases = 64
    ctrls = [pr.controller() for _ in range(cases)]
    plant = pr.plant()
    steps_total = cases * STEPS

    def run(nt):
        return tmrac.simulate_many(plant, ctrls, r=R, t_final=STEPS * H, n_threads=nt, signals=())

    r1, r2 = run(1), run(2)
    same = np.array_equal(r1.effort, r2.effort)
    repeat = 5 if quick else 9

    # Reference peer: an embarrassingly parallel job (hashlib.sha256 releases the GIL) on 1 and
    # 2 threads, interleaved with the simulate_many runs: what 2 threads could gain meanwhile.
    import hashlib
    import threading

    blob = b"x" * (8 << 20)

    def ref(nt):
        th = [threading.Thread(target=lambda: hashlib.sha256(blob).digest()) for _ in range(nt)]
        for x in th:
            x.start()
        for x in th:
            x.join()

    t_many, ref_t, cpu, wall = {1: [], 2: []}, {1: [], 2: []}, {1: 0.0, 2: 0.0}, {1: 0.0, 2: 0.0}
    gc.disable()
    try:
        for _ in range(repeat):
            for nt in (1, 2):
                c0, t0 = time.process_time(), time.perf_counter()
                run(nt)
                dt = time.perf_counter() - t0
                t_many[nt].append(dt)
                cpu[nt] += time.process_time() - c0
                wall[nt] += dt
                t0 = time.perf_counter()
                ref(nt)
                ref_t[nt].append((time.perf_counter() - t0) / nt)  # per unit of work
    finally:
        gc.enable()
    t1 = (min(t_many[1]), statistics.median(t_many[1]))
    t2 = (min(t_many[2]), statistics.median(t_many[2]))
    util = {nt: cpu[nt] / wall[nt] for nt in (1, 2)}
    ts = timed(lambda: tmrac.simulate(plant, ctrls[0], r=R, t_final=STEPS * H), 20, 5)
    print(
        f"\ntmrac.simulate_many: {cases} cases of Example 1 x {STEPS} steps, signals=(), "
        f"best/median of {repeat}, 1- and 2-thread runs interleaved"
    )
    print(
        f"  {'threads':<10}{'best':>12}{'median':>12}{'steps/s (best)':>18}{'CPU time / wall':>18}"
    )
    for nt, t in ((1, t1), (2, t2)):
        print(
            f"  {nt:<10}{fmt_t(t[0]):>12}{fmt_t(t[1]):>12}{steps_total / t[0]:>18.3e}"
            f"{util[nt]:>18.2f}"
        )
    print(f"  (tmrac.simulate, one case with all signals: {STEPS / ts[0]:.3e} steps/s best)")
    sp, spm = t1[0] / t2[0], t1[1] / t2[1]
    rsp = min(ref_t[1]) / min(ref_t[2])
    rspm = statistics.median(ref_t[1]) / statistics.median(ref_t[2])
    print(
        f"  2 threads / 1 thread speed-up: {sp:.2f}x best, {spm:.2f}x median; target >= 1.7x "
        f"-> {'MET' if sp >= 1.7 else 'NOT MET'}; results identical across thread counts: "
        f"{same}"
    )
    print(
        f"  reference, sha256 of 8 MB per thread (GIL released), same run: {rsp:.2f}x best, "
        f"{rspm:.2f}x median: what the machine gave 2 threads meanwhile"
    )


# ---- 4. MIMO: Example 3 -------------------------------------------------------------------


class Mimo3:
    """Example 3 (SPEC §9) and the setup its peers share (untimed): P, Bᵀ P, the ZOH pairs."""

    def __init__(self):
        from tmrac.examples import EXAMPLE3

        p = EXAMPLE3
        self.p = p
        self.A = np.array(p["A"], dtype=float)
        self.B = np.array(p["B"], dtype=float)
        self.Bt = self.B @ np.diag(p["lam"])
        self.Ar = np.array(p["A_r"], dtype=float)
        self.Br = p["B_r_scale"] * self.B
        self.n, self.m = self.B.shape
        self.dt = p["dt"]
        self.steps = int(round(p["t_final"] / self.dt))
        t = np.arange(self.steps) * self.dt
        self.r = np.where((t < p["t_switch"])[:, None], p["r_before"], p["r_after"])
        self.lo, self.hi = (np.full(self.m, v) for v in p["tube"])
        self.gi, self.gp, self.gc, self.eps = p["gamma_i"], p["gamma_p"], p["gamma_c"], p["eps"]
        self.P = tmrac.solve_lyapunov(self.Ar, p["Q"] * np.eye(self.n))
        self.PB = self.P @ self.B

        def zoh(A, B):  # column by column (tmrac.zoh takes one input); Φ is the same for each
            cols = [tmrac.zoh(A, B[:, j], self.dt) for j in range(B.shape[1])]
            return cols[0][0], np.column_stack([np.ravel(c[1]) for c in cols])

        self.Phr, self.Gr = zoh(self.Ar, self.Br)
        self.Ph, self.G = zoh(self.A, self.Bt)
        self.edge = self.eps - 1.0  # S_Λ = I: Θ_c,jj >= ε - 1

    def loop(self):
        plant = tmrac.LinearPlant(A=self.A, B=self.Bt)
        ctrl = tmrac.StateFeedbackTMRAC(
            tmrac.ReferenceModel(A=self.Ar, B=self.Br),
            dt=self.dt,
            tube=tuple(self.p["tube"]),
            gamma_i=self.gi,
            gamma_p=self.gp,
            gamma_c=self.gc,
            eps=self.eps,
            Q=self.p["Q"],
            B=self.B,
        )
        return plant, ctrl


QP_TOL = 1e-10  # as tmrac's box_qp_tolerance


def _qp_patterns(m):
    """Every active set (0 free, 1 lower, 2 upper) in the library's order: entry 0 fastest."""
    import itertools

    return [tuple(reversed(c)) for c in itertools.product((0, 1, 2), repeat=m)]


def box_qp_numpy(H, f, lo, hi, patterns):
    """Exact minimiser of ½ zᵀHz + fᵀz over lo <= z <= hi (H > 0, finite bounds), by the
    library's order of active sets; one np.linalg.solve per candidate."""
    m = f.size
    h_scale, f_scale = np.abs(H).max(), np.abs(f).max()

    def candidate(p):
        p = np.asarray(p)
        z = np.where(p == 1, lo, np.where(p == 2, hi, 0.0))
        free = p == 0
        if free.any():
            fixed = ~free
            rhs = -(f[free] + H[np.ix_(free, fixed)] @ z[fixed])
            z[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        raw = z.copy()
        zc = np.minimum(np.maximum(z, lo), hi)
        g = H @ zc + f
        x_tol = QP_TOL * max(np.abs(raw).max(), np.abs(lo).max(), np.abs(hi).max())
        g_tol = QP_TOL * (h_scale * np.abs(zc).max() + f_scale) + 1e-300
        bad = np.where(p == 0, np.abs(g), np.where(p == 1, -g, g))
        ok = (np.maximum(lo - raw, raw - hi).max() <= x_tol) and (bad.max() <= g_tol)
        return ok, zc, raw, g

    z = np.linalg.solve(H, -f)  # all free: inside the box it is the minimiser (H > 0)
    if (z >= lo).all() and (z <= hi).all():
        return z
    p = np.zeros(m, dtype=int)
    ok, z, raw, g = candidate(p)
    for _ in range(m + 1):
        if ok:
            return z
        q = p.copy()
        q[raw < lo], q[raw > hi] = 1, 2
        inside = (raw >= lo) & (raw <= hi)
        q[inside & (((p == 1) & (g < 0.0)) | ((p == 2) & (g > 0.0)))] = 0
        if np.array_equal(q, p):
            break
        p = q
        ok, z, raw, g = candidate(p)
    for c in patterns:
        if ok:
            return z
        ok, z, raw, g = candidate(c)
    return z  # (not reached for H > 0)


def _solve_py(A, b):
    """A x = b for a small list-of-lists A by Gaussian elimination with partial pivoting."""
    k = len(b)
    M = [row[:] + [b[i]] for i, row in enumerate(A)]
    for c in range(k):
        piv = max(range(c, k), key=lambda i: abs(M[i][c]))
        M[c], M[piv] = M[piv], M[c]
        for i in range(c + 1, k):
            fct = M[i][c] / M[c][c]
            if fct != 0.0:
                Mi, Mc = M[i], M[c]
                for j in range(c, k + 1):
                    Mi[j] -= fct * Mc[j]
    x = [0.0] * k
    for i in range(k - 1, -1, -1):
        acc = M[i][k]
        for j in range(i + 1, k):
            acc -= M[i][j] * x[j]
        x[i] = acc / M[i][i]
    return x


def box_qp_python(H, f, lo, hi, patterns):
    """box_qp_numpy with floats and lists."""
    m = len(f)
    rng = range(m)
    h_scale = max(abs(v) for row in H for v in row)
    f_scale = max(abs(v) for v in f)
    b_scale = max(max(abs(v) for v in lo), max(abs(v) for v in hi))

    def candidate(p):
        z = [lo[i] if p[i] == 1 else (hi[i] if p[i] == 2 else 0.0) for i in rng]
        free = [i for i in rng if p[i] == 0]
        if free:
            A = [[H[i][j] for j in free] for i in free]
            b = [-(f[i] + sum(H[i][j] * z[j] for j in rng if p[j] != 0)) for i in free]
            for i, v in zip(free, _solve_py(A, b)):
                z[i] = v
        raw = z
        zc = [min(max(z[i], lo[i]), hi[i]) for i in rng]
        g = [sum(H[i][j] * zc[j] for j in rng) + f[i] for i in rng]
        x_tol = QP_TOL * max(max(abs(v) for v in raw), b_scale)
        g_tol = QP_TOL * (h_scale * max(abs(v) for v in zc) + f_scale) + 1e-300
        ok = all(max(lo[i] - raw[i], raw[i] - hi[i]) <= x_tol for i in rng)
        for i in rng:
            bad = abs(g[i]) if p[i] == 0 else (-g[i] if p[i] == 1 else g[i])
            ok = ok and bad <= g_tol
        return ok, zc, raw, g

    p = [0] * m
    ok, z, raw, g = candidate(p)
    for _ in range(m + 1):
        if ok:
            return z
        q = list(p)
        for i in rng:
            if raw[i] < lo[i]:
                q[i] = 1
            elif raw[i] > hi[i]:
                q[i] = 2
            elif (p[i] == 1 and g[i] < 0.0) or (p[i] == 2 and g[i] > 0.0):
                q[i] = 0
        if q == p:
            break
        p = q
        ok, z, raw, g = candidate(p)
    for c in patterns:
        if ok:
            return z
        ok, z, raw, g = candidate(c)
    return z


def mimo_numpy_loop(ex, qp="lsq_linear"):
    """SPEC §9's step with one NumPy operation per quantity; u_c by lsq_linear (bvls) or by
    box_qp_numpy. Returns (u (N, m), x (N, n))."""
    from scipy.optimize import lsq_linear

    n, m, h = ex.n, ex.m, ex.dt
    PB, Phr, Gr, Ph, G = ex.PB, ex.Phr, ex.Gr, ex.Ph, ex.G
    gp, hgi, hgc, edge = ex.gp, h * ex.gi, h * ex.gc, ex.edge
    lo, hi, Rr = ex.lo, ex.hi, ex.r
    eye = np.eye(m)
    diag = np.arange(m)
    patterns = _qp_patterns(m)
    x, xr = np.zeros(n), np.zeros(n)
    thI, thc = np.zeros((n + m, m)), np.zeros((m, m))
    w = np.empty(n + m)
    U, X = np.empty((ex.steps, m)), np.empty((ex.steps, n))
    for k in range(ex.steps):
        X[k] = x
        r = Rr[k]
        s = PB.T @ (x - xr)
        w[:n] = x
        w[n:] = r
        eta = np.outer(w, s)
        theta = thI - gp * eta  # Γ_p = γ_p I
        v = theta.T @ w
        Gm = eye + thc.T
        if qp == "lsq_linear":
            uc = lsq_linear(Gm, -v, bounds=(lo, hi), method="bvls").x
        else:
            uc = box_qp_numpy(Gm.T @ Gm, Gm.T @ v, lo, hi, patterns)
        u = v + thc.T @ uc + uc
        U[k] = u
        xr = Phr @ xr + Gr @ (r + uc)
        thI = thI - hgi * eta
        thc = thc - hgc * np.outer(uc, s)
        thc[diag, diag] = np.maximum(thc[diag, diag], edge)
        x = Ph @ x + G @ u
    return U, X


def mimo_plain_python(ex):
    """The same step with floats and lists (u_c by box_qp_python). Returns (u, x) lists."""
    n, m, h = ex.n, ex.m, ex.dt
    nm_ = n + m
    PB = ex.PB.tolist()
    Phr, Gr, Ph, G = ex.Phr.tolist(), ex.Gr.tolist(), ex.Ph.tolist(), ex.G.tolist()
    gp, hgi, hgc, edge = ex.gp, h * ex.gi, h * ex.gc, ex.edge
    lo, hi = ex.lo.tolist(), ex.hi.tolist()
    Rr = ex.r.tolist()
    patterns = _qp_patterns(m)
    rn, rm, rr = range(n), range(m), range(nm_)
    x, xr = [0.0] * n, [0.0] * n
    thI = [[0.0] * m for _ in rr]
    thc = [[0.0] * m for _ in rm]
    us, xs = [None] * ex.steps, [None] * ex.steps
    for k in range(ex.steps):
        xs[k] = x
        r = Rr[k]
        e = [x[i] - xr[i] for i in rn]
        s = [sum(e[i] * PB[i][j] for i in rn) for j in rm]
        w = x + r
        eta = [[w[i] * s[j] for j in rm] for i in rr]
        v = [sum((thI[i][j] - gp * eta[i][j]) * w[i] for i in rr) for j in rm]
        Gm = [[(1.0 if i == j else 0.0) + thc[j][i] for j in rm] for i in rm]
        H = [[sum(Gm[k2][i] * Gm[k2][j] for k2 in rm) for j in rm] for i in rm]
        f = [sum(Gm[k2][i] * v[k2] for k2 in rm) for i in rm]
        uc = box_qp_python(H, f, lo, hi, patterns)
        u = [v[i] + sum(thc[j][i] * uc[j] for j in rm) + uc[i] for i in rm]
        us[k] = u
        ur = [r[j] + uc[j] for j in rm]
        xr = [sum(Phr[i][j] * xr[j] for j in rn) + sum(Gr[i][j] * ur[j] for j in rm) for i in rn]
        thI = [[thI[i][j] - hgi * eta[i][j] for j in rm] for i in rr]
        thc = [[thc[i][j] - hgc * uc[i] * s[j] for j in rm] for i in rm]
        for j in rm:
            thc[j][j] = max(thc[j][j], edge)
        x = [sum(Ph[i][j] * x[j] for j in rn) + sum(G[i][j] * u[j] for j in rm) for i in rn]
    return us, xs


def bench_mimo(quick):
    ex = Mimo3()
    plant, ctrl = ex.loop()
    T = ex.steps * ex.dt
    res = tmrac.simulate(plant, ctrl, r=ex.r, t_final=T)
    u_ref, x_ref = np.asarray(res.u), np.asarray(res.x)
    sim = lambda: tmrac.simulate(plant, ctrl, r=ex.r, t_final=T)  # noqa: E731
    sim_ux = lambda: tmrac.simulate(plant, ctrl, r=ex.r, t_final=T, signals=("u", "x"))  # noqa: E731
    number, repeat = (5, 5) if quick else (10, 9)
    t_tm, t_ux = timed(sim, number, repeat), timed(sim_ux, number, repeat)
    print(
        f"\nMIMO, Example 3 (SPEC §9): n = {ex.n}, m = {ex.m}, {ex.steps} steps, h = {ex.dt}, "
        f"r = {list(ex.p['r_before'])} then {list(ex.p['r_after'])}, box ±0.5; "
        f"{type(ctrl).__name__}; its C++ step alone is step_bench's MIMO rows"
    )
    print(f"  {'tmrac':<36}{'best':>12}{'median':>12}{'ns/step':>10}")
    for name, t in (("tmrac.simulate (all signals)", t_tm), ("... signals=('u','x')", t_ux)):
        print(f"  {name:<36}{fmt_t(t[0]):>12}{fmt_t(t[1]):>12}{t[0] / ex.steps * 1e9:>10.0f}")
    rep = 1 if quick else 2
    peers = [
        ("(a) plain Python loop", lambda: mimo_plain_python(ex), rep + 1),
        ("(b1) NumPy loop, lsq_linear (bvls)", lambda: mimo_numpy_loop(ex, "lsq_linear"), rep),
        ("(b2) NumPy loop, NumPy active set", lambda: mimo_numpy_loop(ex, "active"), rep),
    ]
    print(
        f"  {'peer (u and x kept)':<36}{'best':>12}{'median':>12}{'peer / simulate':>18}"
        f"{'peer / simulate':>17}{'max|u - u_tmrac|':>18}{'max|x - x_tmrac|':>18}"
    )
    print(f"  {'':<36}{'':>12}{'':>12}{'best    median':>18}{'(u,x) best':>17}")
    ratios = {}
    for name, fn, rep in peers:
        got = fn()
        t = timed(fn, 1, rep)
        u, x = np.asarray(got[0], dtype=float), np.asarray(got[1], dtype=float)
        du, dx = np.max(np.abs(u - u_ref)), np.max(np.abs(x - x_ref))
        print(
            f"  {name:<36}{fmt_t(t[0]):>12}{fmt_t(t[1]):>12}{t[0] / t_tm[0]:>9.0f}x "
            f"{t[1] / t_tm[1]:>6.0f}x{t[0] / t_ux[0]:>16.0f}x{du:>18.2e}{dx:>18.2e}"
        )
        ratios[name] = t[0] / t_tm[0]
    b1 = ratios["(b1) NumPy loop, lsq_linear (bvls)"]
    b2 = ratios["(b2) NumPy loop, NumPy active set"]

    def verdict(x):
        return f"{x:.0f}x -> {'MET' if x >= 300 else 'NOT MET'}"

    print(
        f"  target >= 300x the NumPy loop, default simulate (all signals), best/best: "
        f"lsq_linear loop {verdict(b1)}, NumPy active-set loop {verdict(b2)}; against the "
        f"faster NumPy loop: {verdict(min(b1, b2))}"
    )
    print(
        "  (peers: one run each repeat, setup untimed; Γ_p = γ_p I and Γ_I = γ_I I as scalars, "
        "R = I; (b1)'s bvls is an exact active-set bounded least squares)"
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--mimo", action="store_true", help="only the MIMO Example 3 part")
    args = ap.parse_args(argv)
    header()
    t0 = time.perf_counter()
    if not args.mimo:
        for n in (1, 4):
            bench_simulate(Problem(n), args.quick)
        bench_binding(args.quick)
        bench_many(args.quick)
    bench_mimo(args.quick)
    print(
        f"\nbench_python: {time.perf_counter() - t0:.0f} s, load average now "
        f"{'/'.join(f'{x:.1f}' for x in os.getloadavg())}"
    )


if __name__ == "__main__":
    sys.exit(main())
