"""Ctrl-C during a long simulate (issue #18 item 4): the C++ loop checks for signals every
65536 steps, so the run stops within a fraction of a second and raises KeyboardInterrupt,
with and without a progress callback; the controller is left as after its last whole step
and is usable at once."""

import _thread
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import tmrac

# 2e7 steps of a 12th-order loop (dynamic size): several seconds uninterrupted (its per-step
# inputs, which simulate still materialises, take 480 MB).
LONG = 2e4
STOP_WITHIN_S = 0.5
SETUP = (
    "import numpy as np, tmrac\n"
    "n = 12\n"
    "A_r = -2.0 * np.eye(n) + np.diag(np.ones(n - 1), 1)\n"
    "ref = tmrac.ReferenceModel(A=A_r, b=np.ones(n))\n"
    "plant = tmrac.LinearPlant(A_r + 0.1 * np.eye(n), 0.8 * np.ones(n))\n"
    "ctrl = tmrac.StateFeedbackTMRAC(ref, dt=1e-3, tube=(-1, 1), gamma_i=2.0, gamma_p=0.1)\n"
)


def _loop():
    scope = {}
    exec(SETUP, scope)  # the same loop the subprocess test runs
    return scope["plant"], scope["ctrl"]


@pytest.fixture(autouse=True)
def _sigint_handled():
    """Python's own SIGINT handler for each test: a shell running the tests in the
    background ignores SIGINT, which this process (and its children) would inherit."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _child_sigint_default():
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # in the child, before exec


def _interrupt_after(seconds):
    def fire():
        time.sleep(seconds)
        fired.append(time.perf_counter())
        _thread.interrupt_main()  # as a SIGINT: the main thread's handler raises

    fired = []
    threading.Thread(target=fire, daemon=True).start()
    return fired


@pytest.mark.parametrize("with_progress", [False, True])
def test_ctrl_c_stops_a_long_simulate_promptly(with_progress, monkeypatch):
    monkeypatch.setattr(tmrac.simulation, "_PROGRESS_INTERVAL_S", 0.01)
    plant, ctrl = _loop()
    fired = _interrupt_after(0.5)
    progress = (lambda done, total: None) if with_progress else None
    with pytest.raises(KeyboardInterrupt):
        tmrac.simulate(plant, ctrl, r=1.0, t_final=LONG, record_every=10**6, progress=progress)
    stopped = time.perf_counter()
    assert fired, "the run ended before the interrupt"
    assert stopped - fired[0] < STOP_WITHIN_S, stopped - fired[0]
    # The controller is free and consistent: a new run gives what a fresh controller gives.
    again = tmrac.simulate(plant, ctrl, r=1.0, t_final=1.0)
    fresh = tmrac.simulate(plant, _loop()[1], r=1.0, t_final=1.0)
    np.testing.assert_array_equal(again.u, fresh.u)


def test_sigint_to_a_process_in_simulate():
    """A real SIGINT to a process whose main thread is inside the C++ loop."""
    code = (
        SETUP + "print('running', flush=True)\n"
        "try:\n"
        f"    tmrac.simulate(plant, ctrl, r=1.0, t_final={LONG}, record_every=10**6)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=_child_sigint_default,
    )
    assert proc.stdout.readline().strip() == "running"
    time.sleep(0.6)  # inside the loop by now (its inputs take about 0.2 s to make)
    sent = time.perf_counter()
    os.kill(proc.pid, signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=30)
    finally:
        proc.kill()  # a run that ignored the signal must not outlive the test
    took = time.perf_counter() - sent
    assert out.strip() == "interrupted"
    assert proc.returncode == 0
    assert took < 2.0, took  # the process's own exit included


@pytest.mark.parametrize("n_threads", [1, 2])
def test_ctrl_c_stops_simulate_many_on_threads_promptly(n_threads):
    # Python delivers signals to its main thread only: the workers must learn of Ctrl-C from
    # it. 8 cases of 2e6 steps each: several seconds uninterrupted.
    scope = {}
    exec(SETUP, scope)
    plant, ctrl = scope["plant"], scope["ctrl"]
    ctrls = [ctrl] + [tmrac.StateFeedbackTMRAC(ctrl.reference, **_kw(ctrl)) for _ in range(7)]
    fired = _interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        tmrac.simulate_many(plant, ctrls, r=1.0, t_final=2e3, n_threads=n_threads, signals=())
    stopped = time.perf_counter()
    assert fired, "the run ended before the interrupt"
    assert stopped - fired[0] < STOP_WITHIN_S, stopped - fired[0]


def _kw(ctrl):
    return dict(dt=ctrl.dt, tube=ctrl.tube, gamma_i=2.0, gamma_p=0.1)
