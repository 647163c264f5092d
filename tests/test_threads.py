"""Threads: independent controllers in parallel give exactly the results of one-by-one runs.

simulate releases the GIL for its C++ loop, so runs on different controllers really do
overlap; nothing may be shared between them (no static buffers, no shared state in
the shared ReferenceModel / LinearPlant objects).
"""

import math
import re
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from scipy_reference import zoh

import tmrac

DT = 1e-3
REF1 = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
PLANT1 = tmrac.LinearPlant([[1.0]], [0.5])
AR2, BR2 = np.array([[0.0, 1.0], [-4.0, -3.0]]), np.array([0.0, 2.0])
REF2 = tmrac.ReferenceModel(A=AR2, b=BR2)
PLANT2 = tmrac.LinearPlant(AR2 - np.outer(BR2 / 0.8, [1.0, -2.0]), BR2 / 0.8, x0=[0.3, -0.2])
REF_OF = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
PLANT_OF = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])

STEPS = 300_000


def square(a, period):
    t = np.arange(STEPS) * DT
    return a * np.where(np.sin(2 * np.pi * t / period) >= 0.0, 1.0, -1.0)


def moving_band():
    lo = np.where(np.arange(STEPS) < STEPS // 2, -1.0, -0.3)
    return lo, lo + 1.5


# Jobs differ in family, order, tube/classical, gains, band schedule and input, and share
# the (read-only) model objects above.
JOBS = [
    dict(
        family="state",
        ref=REF1,
        plant=PLANT1,
        r=3.0,
        kw=dict(tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, Q=5.0),
    ),
    dict(
        family="state",
        ref=REF1,
        plant=PLANT1,
        r=square(3.0, 7.0),
        band=moving_band(),
        kw=dict(tube=(-1.0, 1.0), gamma_i=4.0, gamma_p=0.2, Q=5.0),
    ),
    dict(family="state", ref=REF1, plant=PLANT1, r=-2.0, kw=dict(tube=None, gamma_i=9.0, Q=5.0)),
    dict(
        family="state",
        ref=REF2,
        plant=PLANT2,
        r=square(1.5, 5.0),
        band=moving_band(),
        kw=dict(tube=(0.2, 1.0), gamma_i=np.diag([10.0, 5.0, 8.0]), gamma_p=0.5, eps=0.3),
    ),
    dict(
        family="state",
        ref=REF2,
        plant=PLANT2,
        r=1.0,
        d=0.1,
        kw=dict(tube=None, gamma_i=6.0, gamma_p=np.diag([0.1, 0.2, 0.3])),
    ),
    dict(
        family="output",
        ref=REF_OF,
        plant=PLANT_OF,
        r=-2.0,
        kw=dict(order=2, lam=[1.0, 2.0], tube=(-1.0, 1.0), gamma_i=5.0, gamma_p=0.5),
    ),
    dict(
        family="output",
        ref=REF_OF,
        plant=PLANT_OF,
        r=square(2.0, 9.0),
        band=moving_band(),
        kw=dict(order=2, lam=[1.0, 2.0], tube=(-1.0, 1.0), gamma_i=3.0, gamma_c=2.0),
    ),
    dict(
        family="output",
        ref=REF_OF,
        plant=PLANT_OF,
        r=1.0,
        kw=dict(order=2, lam=[1.0, 3.0], tube=None, gamma_i=5.0, gamma_p=0.5),
    ),
]


def build(job):
    cls = tmrac.StateFeedbackTMRAC if job["family"] == "state" else tmrac.OutputFeedbackTMRAC
    return cls(job["ref"], dt=DT, **job["kw"])


def run(job, ctrl=None):
    ctrl = build(job) if ctrl is None else ctrl
    res = tmrac.simulate(
        job["plant"],
        ctrl,
        r=job["r"],
        t_final=STEPS * DT,
        d=job.get("d", 0.0),
        tube=job.get("band"),
        record_every=7,
    )
    return res, ctrl.get_state()


def fields(res):
    return {k: v for k, v in vars(res).items() if isinstance(v, np.ndarray)}


def assert_identical(a, b):
    (ra, sa), (rb, sb) = a, b
    fa, fb = fields(ra), fields(rb)
    assert fa.keys() == fb.keys()
    for key in fa:
        np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
    for key in sa:
        if isinstance(sa[key], np.ndarray):
            np.testing.assert_array_equal(sa[key], sb[key], err_msg=key)
        else:
            assert sa[key] == sb[key], key


@pytest.fixture(scope="module")
def sequential():
    return [run(job) for job in JOBS]


def test_jobs_are_different(sequential):
    # Otherwise a mix-up of results between threads could go unnoticed.
    finals = {round(float(res.u[-1]), 9) for res, _ in sequential}
    assert len(finals) == len(JOBS)


@pytest.mark.parametrize("workers", [2, 4])
def test_parallel_simulate_equals_sequential(sequential, workers):
    with ThreadPoolExecutor(max_workers=workers) as ex:
        # Each job twice, interleaved, so the same configuration also runs concurrently with
        # itself on two different controllers.
        futures = [ex.submit(run, job) for job in JOBS + JOBS]
        results = [f.result() for f in futures]
    for i, got in enumerate(results):
        assert_identical(got, sequential[i % len(JOBS)])


def test_controllers_built_in_main_thread_run_in_workers(sequential):
    ctrls = [build(job) for job in JOBS]
    with ThreadPoolExecutor(max_workers=3) as ex:
        results = list(ex.map(run, JOBS, ctrls))
    for got, want in zip(results, sequential):
        assert_identical(got, want)


def test_a_diverging_run_fails_alone(sequential):
    bad = dict(
        family="state",
        ref=REF1,
        plant=PLANT1,
        r=3.0,
        kw=dict(tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, Q=5.0, sign=-1),
    )

    def attempt(job):
        try:
            return run(job)
        except tmrac.SimulationError as exc:
            return str(exc)

    alone = attempt(bad)
    assert isinstance(alone, str) and re.match(r"^step \d+: ", alone)
    with ThreadPoolExecutor(max_workers=4) as ex:
        results = list(ex.map(attempt, [bad] + JOBS + [bad]))
    assert results[0] == alone and results[-1] == alone  # same step, same message
    for got, want in zip(results[1:-1], sequential):
        assert_identical(got, want)


# ---------------------------------------------------------------- hand-driven loops


def hand_loop(job, steps=8000, faults=True):
    """ctrl.step in a Python loop, with a moved band, a NaN sample and a save/restore."""
    ctrl = build(job)
    plant = job["plant"]
    Phi, Gam = zoh(plant.A, plant.b, DT)
    x = plant.x0.copy()
    r = np.broadcast_to(job["r"], (STEPS,))
    out = []
    for k in range(steps):
        if k == steps // 3 and ctrl.tube_enabled:
            ctrl.tube = (-0.5, 0.8)
        if k == steps // 2:
            fresh = build(job)
            fresh.set_state(ctrl.get_state())
            ctrl = fresh
        sample = x if job["family"] == "state" else float(plant.c @ x)
        if faults and k % 1000 == 999:
            bad = np.full_like(x, math.nan) if job["family"] == "state" else math.nan
            out.append(ctrl.step(bad, r[k]))
            assert ctrl.status == tmrac.StepStatus.invalid_input
        u = ctrl.step(sample, r[k])
        out.append(u)
        x = Phi @ x + Gam * u
        # Yield the GIL now and then, so that the threads interleave at fine grain.
        if k % 97 == 0:
            time.sleep(0)
    return np.array(out), ctrl.get_state()


@pytest.mark.parametrize("workers", [2, 4])
def test_parallel_hand_driven_loops_equal_sequential(workers):
    jobs = JOBS[::2] + JOBS[1::2]
    want = [hand_loop(job) for job in jobs]
    with ThreadPoolExecutor(max_workers=workers) as ex:
        got = list(ex.map(hand_loop, jobs))
    for (u_got, s_got), (u_want, s_want) in zip(got, want):
        np.testing.assert_array_equal(u_got, u_want)
        for key in s_want:
            np.testing.assert_array_equal(
                np.asarray(s_got[key], dtype=object),
                np.asarray(s_want[key], dtype=object),
                err_msg=key,
            )


def test_simulate_releases_the_gil():
    """While simulate runs in a worker, the main thread keeps running Python code."""
    job = dict(JOBS[3], r=1.0)
    job.pop("band")
    ctrl = build(job)
    span = {}

    def work():
        span["start"] = time.perf_counter()
        tmrac.simulate(job["plant"], ctrl, r=1.0, t_final=20000.0, record_every=1000)  # ~0.4 s
        span["end"] = time.perf_counter()

    worker = threading.Thread(target=work)
    worker.start()
    last = time.perf_counter()
    max_gap = 0.0
    while worker.is_alive():
        now = time.perf_counter()
        max_gap, last = max(max_gap, now - last), now
    worker.join()
    duration = span["end"] - span["start"]
    assert duration > 0.05, "the run is too short to tell"
    # With the GIL held for the whole C++ loop the main thread would stall for ~duration.
    assert max_gap < 0.5 * duration, (max_gap, duration)


def _long_run_in_a_thread(ctrl, plant):
    """Starts a simulate of ctrl in a thread; returns (thread, outcome, an Event set once its
    C++ loop is running: a progress report with 0 < done < total comes from inside it)."""
    out, running = {}, threading.Event()

    def report(done, total):
        if 0 < done < total:
            running.set()

    def work():
        try:
            out["result"] = tmrac.simulate(
                plant, ctrl, r=1.0, t_final=20000.0, record_every=1000, progress=report
            )
        except Exception as exc:  # noqa: BLE001 - the test looks at what was raised
            out["error"] = exc

    worker = threading.Thread(target=work)
    worker.start()
    return worker, out, running


@pytest.mark.parametrize("second", ["step", "simulate", "reset"])
def test_one_controller_used_from_two_threads_is_refused(second, monkeypatch):
    """Issue #18 item 3: a second changing call on a controller whose simulate is running in
    another thread is refused with a clear error; the running one finishes and equals the
    same run done alone (no interleaving)."""
    monkeypatch.setattr(tmrac.simulation, "_PROGRESS_INTERVAL_S", 0.002)
    job = dict(JOBS[3], r=1.0)
    job.pop("band")
    alone = tmrac.simulate(job["plant"], build(job), r=1.0, t_final=20000.0, record_every=1000)
    ctrl = build(job)
    worker, out, running = _long_run_in_a_thread(ctrl, job["plant"])
    assert running.wait(10.0), "the run never reported from inside its loop"
    with pytest.raises(RuntimeError, match="in use by another thread"):
        if second == "step":
            ctrl.step(np.zeros(ctrl.order), 1.0)
        elif second == "simulate":
            tmrac.simulate(job["plant"], ctrl, r=1.0, t_final=0.01)
        else:
            ctrl.reset()
    worker.join()
    assert "error" not in out
    np.testing.assert_array_equal(out["result"].u, alone.u)
    np.testing.assert_array_equal(out["result"].x, alone.x)
    # Once the run is over the controller is free again.
    assert np.isfinite(ctrl.step(np.zeros(ctrl.order), 1.0))
