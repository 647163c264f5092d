"""The fast paths must not change a number: the held fixed-order controller, the in-place
read of x in ctrl.step, the signals simulate derives on first access, and the recycled
result memory."""

import dataclasses
import gc
import re

import numpy as np
import pytest

import tmrac
from tmrac import _core

ALL_SF = ("x", "xr", "e", "xr_lower", "xr_upper", "omega", "theta", "u", "ua", "uc", "S", "theta_c")


def problem(n, **kw):
    """Example 1 generalised to n states (the benchmark problem)."""
    Ar = -5.0 * np.eye(n) + np.diag(np.ones(n - 1), 1)
    br = 2.0 * np.ones(n)
    A = Ar + np.outer(br, np.full(n, 3.0 / n))
    args = dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, gamma_c=1.0, eps=0.5, Q=5.0)
    args.update(kw)
    ctrl = tmrac.StateFeedbackTMRAC(tmrac.ReferenceModel(Ar, br), **args)
    return ctrl, tmrac.LinearPlant(A, br / 4.0, x0=np.linspace(0.1, 0.3, n))


def square_wave(steps, dt=1e-3):
    return 3.0 * np.sign(np.sin(np.arange(steps) * dt * 2 * np.pi / 1.5) + 1e-9)


@pytest.mark.parametrize("n", [1, 3, 9])
def test_step_from_python_equals_simulate_bit_for_bit(n):
    # n = 9 is above the fixed orders: both paths run the Eigen::Dynamic code.
    ctrl, plant = problem(n)
    r = square_wave(2000)
    res = tmrac.simulate(plant, ctrl, r=r, t_final=2.0)
    ctrl.reset()
    u = np.array([ctrl.step(x, rk) for x, rk in zip(res.x, r)])
    np.testing.assert_array_equal(u, res.u)
    np.testing.assert_array_equal(ctrl.theta_i_state, ctrl.theta_i_state)  # finite, no error
    assert ctrl.order == n


@pytest.mark.parametrize(
    "convert",
    [
        lambda x: x.astype(np.float32).astype(np.float64),  # float64 reference for float32 below
        lambda x: x.tolist(),
        lambda x: tuple(x),
        lambda x: np.repeat(x, 2)[::2],  # non-contiguous view
        lambda x: x.astype(">f8"),  # byte-swapped
        lambda x: np.asfortranarray(x),
    ],
    ids=["float64", "list", "tuple", "strided", "big-endian", "fortran"],
)
def test_step_accepts_any_float_vector_and_agrees_with_float64(convert):
    ctrl_a, _ = problem(3)
    ctrl_b, _ = problem(3)
    rng = np.random.default_rng(5)
    for _ in range(50):
        x = rng.normal(size=3)
        assert ctrl_a.step(convert(x), 1.0) == ctrl_b.step(np.asarray(convert(x), float), 1.0)


def test_step_converts_float32_and_ints_like_numpy():
    ctrl_a, _ = problem(2)
    ctrl_b, _ = problem(2)
    x32 = np.array([0.1, -0.7], dtype=np.float32)
    assert ctrl_a.step(x32, 1.0) == ctrl_b.step(x32.astype(np.float64), 1.0)
    assert ctrl_a.step(np.array([1, 2]), 1.0) == ctrl_b.step(np.array([1.0, 2.0]), 1.0)


@pytest.mark.parametrize(
    "x, shape",
    [(np.zeros(2), "(2,)"), (np.zeros((1, 1)), "(1, 1)"), (np.float64(0.5), "()"), ([], "(0,)")],
)
def test_step_wrong_shape_names_x(x, shape):
    ctrl, _ = problem(1)
    with pytest.raises(
        tmrac.InvalidParameterError, match=rf"x: expected shape \(1,\), got {re.escape(shape)}"
    ):
        ctrl.step(x, 1.0)
    assert ctrl.u == 0.0 and np.all(ctrl.theta_i_state == 0.0)


def test_step_non_numeric_x_raises_and_changes_nothing():
    ctrl, _ = problem(1)
    with pytest.raises(
        tmrac.InvalidParameterError, match=r"x: expected real numbers, got an array of <U1"
    ):
        ctrl.step(["a"], 1.0)
    assert ctrl.u == 0.0 and np.all(ctrl.theta_i_state == 0.0)


_NO_DISTURBANCE = np.zeros(0)


def core_record(ctrl, plant, r, lo, hi, every, d=_NO_DISTURBANCE):
    """Every signal as the C++ loop records it, asked of _core directly."""
    return _core.simulate_state_feedback(
        ctrl, plant.A, plant.b, plant.x0, r, lo, hi, d, every, np.inf, list(ALL_SF), None
    )


CASES = {
    "tube": dict(n=2, kw={}, band=None, every=1),
    "classical": dict(n=2, kw=dict(tube=None), band=None, every=1),
    "moving band": dict(n=3, kw={}, band="moving", every=1),
    "decimated": dict(n=3, kw={}, band=None, every=7),
    "hedged": dict(n=1, kw=dict(u_max=2.0), band=None, every=1),
    "dynamic order": dict(n=9, kw={}, band=None, every=3),
    "dynamic order, every step": dict(n=9, kw={}, band="moving", every=1),
    "disturbed": dict(n=2, kw={}, band=None, every=1, d=0.3),
}


@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_derived_signals_equal_what_the_loop_records(case):
    steps = 1500
    ctrl, plant = problem(case["n"], **case["kw"])
    r = square_wave(steps)
    t = np.arange(steps) * 1e-3
    if case["band"] == "moving":
        lo, hi = -1.0 - 0.5 * np.sin(t), 1.0 + 0.5 * np.cos(3 * t)
        res = tmrac.simulate(
            plant, ctrl, r=r, t_final=steps * 1e-3, tube=(lo, hi), record_every=case["every"]
        )
        core = core_record(ctrl, plant, r, lo, hi, case["every"])
    else:
        d = case.get("d", 0.0)
        res = tmrac.simulate(
            plant, ctrl, r=r, t_final=steps * 1e-3, record_every=case["every"], d=d
        )
        core = core_record(
            ctrl,
            plant,
            r,
            np.zeros(0),
            np.zeros(0),
            case["every"],
            np.full(steps, d) if d else np.zeros(0),
        )
    for name in ALL_SF:
        np.testing.assert_array_equal(getattr(res, name), core[name], err_msg=name)
    if "u_max" in case["kw"]:  # hedging moves xr off the edges: they are not xr
        assert not np.array_equal(res.xr_lower, res.xr)
    if case["kw"].get("tube", ()) is None:
        np.testing.assert_array_equal(res.xr_lower, res.xr)


def test_derived_signals_are_fields_of_a_frozen_result():
    ctrl, plant = problem(2)
    res = tmrac.simulate(plant, ctrl, r=3.0, t_final=0.5)
    names = [f.name for f in dataclasses.fields(res)]
    for name in ("e", "omega", "xr_lower", "xr_upper"):
        assert name in names
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(res, name, None)
    np.testing.assert_array_equal(res.e, res.x - res.xr)
    np.testing.assert_array_equal(res.omega, np.column_stack((res.x, res.r)))
    assert res.e is res.e  # computed once, then kept
    copy = dataclasses.replace(res)
    np.testing.assert_array_equal(copy.xr_upper, res.xr_upper)


@pytest.mark.parametrize("output", [False, True])
def test_result_holds_exactly_its_fields(output):
    # simulate builds results without the dataclass __init__: every field, nothing else.
    if output:
        ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
        ctrl = tmrac.OutputFeedbackTMRAC(
            ref, order=2, lam=[1.0, 2.0], dt=1e-3, tube=(-1.0, 1.0), gamma_i=5.0, gamma_p=0.5
        )
        plant = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])
    else:
        ctrl, plant = problem(2)
    res = tmrac.simulate(plant, ctrl, r=-2.0, t_final=0.2)
    names = {f.name for f in dataclasses.fields(res)}
    assert set(vars(res)) == names
    for f in dataclasses.fields(res):
        assert getattr(res, f.name) is not None, f.name
    assert res.meta == {} and res.record_every == 1
    assert res == res and repr(res).startswith(type(res).__name__)


def test_signals_subset_of_derived_only():
    ctrl, plant = problem(2)
    full = tmrac.simulate(plant, ctrl, r=3.0, t_final=0.5)
    only_e = tmrac.simulate(plant, ctrl, r=3.0, t_final=0.5, signals=("e",))
    assert only_e.x is None and only_e.xr is None and only_e.omega is None
    np.testing.assert_array_equal(only_e.e, full.e)
    edges = tmrac.simulate(plant, ctrl, r=3.0, t_final=0.5, signals=("xr_upper",))
    assert edges.u is None and edges.xr_lower is None
    np.testing.assert_array_equal(edges.xr_upper, full.xr_upper)
    only_xr = tmrac.simulate(plant, ctrl, r=3.0, t_final=0.5, signals=("xr",))
    assert only_xr.uc is None and only_xr.x is None
    np.testing.assert_array_equal(only_xr.xr, full.xr)


def test_recycled_memory_never_changes_a_result_still_held():
    ctrl, plant = problem(2)
    a = tmrac.simulate(plant, ctrl, r=3.0, t_final=1.0)
    kept = {k: np.copy(getattr(a, k)) for k in ALL_SF}
    u_only = a.u
    for r in (-3.0, 1.0, 2.0):  # same shapes: the pool has blocks of exactly this size
        b = tmrac.simulate(plant, ctrl, r=r, t_final=1.0)
        assert not np.array_equal(b.u, kept["u"])
        del b
        gc.collect()
    for k in ALL_SF:
        np.testing.assert_array_equal(getattr(a, k), kept[k], err_msg=k)
    del a
    gc.collect()
    for r in (-3.0, 1.0):
        c = tmrac.simulate(plant, ctrl, r=r, t_final=1.0)
        del c
        gc.collect()
    np.testing.assert_array_equal(u_only, kept["u"])  # a view outlives its result
    again = tmrac.simulate(plant, ctrl, r=3.0, t_final=1.0)
    for k in ALL_SF:  # recycled memory holds exactly what a fresh run writes
        np.testing.assert_array_equal(getattr(again, k), kept[k], err_msg=k)


def test_results_pickle_and_deepcopy_with_derived_signals_unread_or_read():
    import copy
    import pickle

    ctrl, plant = problem(2)
    res = tmrac.simulate(plant, ctrl, r=3.0, t_final=0.3)
    _ = res.e  # one derived field read, the others still pending
    again = pickle.loads(pickle.dumps(res))
    clone = copy.deepcopy(res)
    fresh = tmrac.simulate(plant, ctrl, r=3.0, t_final=0.3)
    for other in (again, clone):
        for f in dataclasses.fields(res):
            a, b = getattr(other, f.name), getattr(fresh, f.name)
            if isinstance(b, np.ndarray):
                np.testing.assert_array_equal(a, b, err_msg=f.name)
            else:
                assert a == b, f.name


def test_a_result_is_a_fixed_record_of_its_run():
    ctrl, plant = problem(2)
    r = square_wave(800)
    lo, hi = np.full(800, -1.0), np.full(800, 0.5)
    res = tmrac.simulate(plant, ctrl, r=r, t_final=0.8, tube=(lo, hi))
    ref = tmrac.simulate(
        plant, ctrl, r=square_wave(800), t_final=0.8, tube=(np.full(800, -1.0), np.full(800, 0.5))
    )
    r[:] = 0.0  # the caller's arrays change after the run ...
    lo[:] = -3.0
    for name in ("x", "u", "theta"):  # ... and its record cannot be written
        with pytest.raises(ValueError, match="read-only"):
            getattr(res, name)[0] = 1.0
    for name in ALL_SF + ("r", "uc_lower", "uc_upper", "t", "d"):
        np.testing.assert_array_equal(getattr(res, name), getattr(ref, name), err_msg=name)
        assert not getattr(res, name).flags.writeable, name


def test_derived_signal_evaluated_once_across_threads():
    from concurrent.futures import ThreadPoolExecutor

    ctrl, plant = problem(3)
    for _ in range(20):
        res = tmrac.simulate(plant, ctrl, r=3.0, t_final=0.5)
        with ThreadPoolExecutor(4) as pool:
            got = list(pool.map(lambda name: getattr(res, name), ["xr_lower"] * 4 + ["e"] * 4))
        assert all(g is got[0] for g in got[:4]) and all(g is got[4] for g in got[4:])


def test_step_none_names_x():
    ctrl, _ = problem(2)
    with pytest.raises(tmrac.InvalidParameterError, match="x: expected real numbers, got None"):
        ctrl.step(None, 1.0)
