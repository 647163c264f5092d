"""Callable inputs of a long run are evaluated window by window (issue #18 part 5): the same
run, bit for bit, as with the whole grid at once, in memory that follows the window."""

import tracemalloc

import numpy as np
import pytest

import tmrac
from tmrac import examples, simulation

# Short windows, so that a run of a few thousand steps spans several (with a partial last one).
WINDOW = 1000
T_FINAL = 3.4567  # 3457 steps at dt = 1e-3: three whole windows and a partial one


def _scalar_only(t):
    """Not vectorisable (a branch on t): called per sample, in each window too."""
    return 2.0 if t < 1.7 else -1.0 + 0.1 * t


def _fields(res):
    return {k: v for k, v in vars(res).items() if isinstance(v, np.ndarray) or k in ("t",)}


def _both(monkeypatch, run):
    """run() with whole-grid inputs, then windowed: (whole, windowed, windows were used)."""
    monkeypatch.setattr(simulation, "WINDOW", 10**9)
    whole = run()
    monkeypatch.setattr(simulation, "WINDOW", WINDOW)
    calls = []
    real = simulation._Windows.__call__
    monkeypatch.setattr(
        simulation._Windows, "__call__", lambda self, f, c: (calls.append((f, c)), real(self, f, c))
    )
    windowed = run()
    return whole, windowed, calls


def _assert_same(whole, windowed, names):
    for name in names:
        a, b = getattr(whole, name), getattr(windowed, name)
        assert a is not None and b is not None, name
        np.testing.assert_array_equal(np.asarray(b), np.asarray(a), err_msg=name)


SF_NAMES = ("t", "r", "d", "uc_lower", "uc_upper", "x", "xr", "e", "xr_lower", "xr_upper")
SF_NAMES += ("omega", "theta", "u", "ua", "uc", "S", "theta_c")


@pytest.mark.parametrize("every", [1, 7, 1000, 2000])
@pytest.mark.parametrize("r", [lambda t: 3.0 + np.sin(2.0 * t), _scalar_only])
def test_state_feedback_windowed_equals_whole_grid(monkeypatch, r, every):
    plant, ctrl = examples._example1_loop(1e-3)
    tube = (lambda t: -1.0 + 0.1 * np.cos(t), 1.0)  # a callable edge and a constant one

    def run():
        return tmrac.simulate(
            plant, ctrl, r, T_FINAL, d=lambda t: 0.01 * t, tube=tube, record_every=every
        )

    whole, windowed, calls = _both(monkeypatch, run)
    assert calls == [(0, 1000), (1000, 1000), (2000, 1000), (3000, 457)]
    _assert_same(whole, windowed, SF_NAMES)


def test_state_feedback_u_pref_windowed(monkeypatch):
    plant, ctrl = examples._example1_loop(1e-3, objective=tmrac.Objective(W=30.0))

    def run():
        return tmrac.simulate(plant, ctrl, 3.0, T_FINAL, u_pref=lambda t: 0.5 * np.sin(t))

    whole, windowed, calls = _both(monkeypatch, run)
    assert len(calls) == 4
    _assert_same(whole, windowed, SF_NAMES)


OF_NAMES = ("t", "r", "d", "uc_lower", "uc_upper", "x", "omega", "theta", "y", "yr", "e")
OF_NAMES += ("yr_lower", "yr_upper", "u", "ua", "uc", "theta_c")


@pytest.mark.parametrize("every", [1, 3])
def test_output_feedback_windowed_equals_whole_grid(monkeypatch, every):
    plant, ctrl = examples._example2_loop(1e-3)

    def run():
        return tmrac.simulate(
            plant, ctrl, lambda t: -2.0 + 0.5 * np.sin(t), T_FINAL, record_every=every
        )

    whole, windowed, calls = _both(monkeypatch, run)
    assert len(calls) == 4
    _assert_same(whole, windowed, OF_NAMES)


MIMO_NAMES = ("t", "r", "d", "uc_lower", "uc_upper", "x", "xr", "e", "xr_lower", "xr_upper")
MIMO_NAMES += ("omega", "theta", "u", "ua", "uc", "s", "theta_c")


@pytest.mark.parametrize("every", [1, 6])
def test_mimo_windowed_equals_whole_grid(monkeypatch, every):
    plant, ctrl = examples._example3_loop(1e-3)

    def r(t):
        return [1.0, -1.0] if t < 1.5 else [-1.0, 0.5]

    def run():
        return tmrac.simulate(
            plant,
            ctrl,
            r,
            T_FINAL,
            d=lambda t: [0.01 * t, 0.0],
            tube=(lambda t: [-0.5, -0.4 - 0.01 * t], [0.5, 0.5]),
            record_every=every,
        )

    whole, windowed, calls = _both(monkeypatch, run)
    assert len(calls) == 4
    _assert_same(whole, windowed, MIMO_NAMES)


def test_error_in_a_later_window_names_the_step(monkeypatch):
    monkeypatch.setattr(simulation, "WINDOW", WINDOW)
    plant, ctrl = examples._example1_loop(1e-3)
    with pytest.raises(tmrac.InvalidParameterError, match=r"r: non-finite value at step 2500"):
        tmrac.simulate(plant, ctrl, lambda t: np.where(t >= 2.5, np.nan, 3.0), T_FINAL)
    plant, ctrl = examples._example3_loop(1e-3)
    with pytest.raises(tmrac.InvalidParameterError, match=r"non-finite value at step 1234"):
        tmrac.simulate(plant, ctrl, lambda t: [1.0, np.nan if t >= 1.234 else 0.0], T_FINAL)


def test_exception_raised_by_a_callable_in_a_later_window_propagates(monkeypatch):
    monkeypatch.setattr(simulation, "WINDOW", WINDOW)
    plant, ctrl = examples._example1_loop(1e-3)

    class Boom(RuntimeError):
        pass

    def r(t):
        if np.any(np.asarray(t) >= 2.0):
            raise Boom("from the reference")
        return 3.0 + 0.0 * t

    with pytest.raises(Boom, match="from the reference"):
        tmrac.simulate(plant, ctrl, r, T_FINAL)
    # the controller's band is restored and it runs again as new
    assert ctrl.tube == (-1.0, 1.0)
    np.testing.assert_array_equal(
        tmrac.simulate(plant, ctrl, 3.0, 1.0).u,
        tmrac.simulate(*examples._example1_loop(1e-3), 3.0, 1.0).u,
    )


def test_band_order_is_checked_in_every_window_and_names_the_step(monkeypatch):
    monkeypatch.setattr(simulation, "WINDOW", WINDOW)
    plant, ctrl = examples._example1_loop(1e-3)
    with pytest.raises(
        tmrac.InvalidParameterError,
        match="^tube: lower bound 2 exceeds upper bound 1 at step 2500$",
    ):
        tmrac.simulate(
            plant, ctrl, 3.0, T_FINAL, tube=(lambda t: np.where(t >= 2.5, 2.0, -1.0), 1.0)
        )
    assert ctrl.tube == (-1.0, 1.0)  # the controller's own band is restored
    plant, ctrl = examples._example3_loop(1e-3)
    with pytest.raises(
        tmrac.InvalidParameterError,
        match="^tube: lower bound 0.6 exceeds upper bound 0.5 at step 2500, input 1$",
    ):
        tmrac.simulate(
            plant,
            ctrl,
            [1.0, -1.0],
            T_FINAL,
            tube=(lambda t: [-0.5, 0.6 if t >= 2.5 else -0.5], [0.5, 0.5]),
        )


def test_u_pref_outside_the_band_in_a_later_window_names_the_step(monkeypatch):
    monkeypatch.setattr(simulation, "WINDOW", WINDOW)
    plant, ctrl = examples._example1_loop(1e-3, objective=tmrac.Objective(W=30.0))
    with pytest.raises(
        tmrac.InvalidParameterError, match=r"^u_pref: at step 2500 \(5\) lies outside the band"
    ):
        tmrac.simulate(plant, ctrl, 3.0, T_FINAL, u_pref=lambda t: np.where(t >= 2.5, 5.0, 0.0))


def test_memory_follows_the_window_not_the_horizon():
    """10^6 steps with callable r, d and band, recording every 10^5-th: the inputs' peak
    is a few windows, not the 4 x 8 MB of whole-grid arrays (nor the 8 MB time grid)."""
    plant, ctrl = examples._example1_loop(1e-3)
    tmrac.simulate(plant, ctrl, 3.0, 0.01)  # warm-up: first-call allocations aside
    tracemalloc.start()
    try:
        res = tmrac.simulate(
            plant,
            ctrl,
            lambda t: 3.0 + np.sin(t),
            1000.0,
            d=lambda t: 0.0 * t,
            tube=(lambda t: -1.0 + 0.0 * t, 1.0),
            record_every=10**5,
        )
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert res.u.shape == (10,)
    np.testing.assert_array_equal(res.r, 3.0 + np.sin(np.arange(0, 10**6, 10**5) * 1e-3))
    window_bytes = 8 * simulation.WINDOW
    assert peak < 12 * window_bytes, peak  # whole-grid inputs alone would take 4 x 8e6 bytes


def test_run_memory_counts_a_window_for_callables(monkeypatch):
    """A 10^9-step run with callable inputs fits a 100 MB limit when it records little."""
    monkeypatch.setattr(simulation, "MEMORY_LIMIT", 100e6)
    plant, ctrl = examples._example1_loop(1e-3)
    steps = simulation.run_memory(
        plant, ctrl, 1e6, r=lambda t: t, d=np.sin, tube=(np.cos, 1.0), record_every=10**6
    )
    assert steps == 10**9
    with pytest.raises(tmrac.InvalidParameterError, match="t_final"):  # arrays still count
        simulation.run_memory(plant, ctrl, 1e6, r=np.zeros(3), record_every=10**6)
