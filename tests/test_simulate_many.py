"""simulate_many: the same numbers as simulate case by case, whatever the thread count."""

import numpy as np
import pytest

import tmrac
from tmrac import InvalidParameterError, SimulationError

REF = tmrac.ReferenceModel([[-5.0]], [2.0])


def ctrl(**kw):
    args = dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, Q=5.0)
    args.update(kw)
    return tmrac.StateFeedbackTMRAC(REF, **args)


def plants(n=6, seed=0):
    rng = np.random.default_rng(seed)
    return [
        tmrac.LinearPlant([[a]], [b])
        for a, b in zip(rng.uniform(0.5, 1.5, n), rng.uniform(0.3, 0.8, n))
    ]


@pytest.mark.parametrize("n_threads", [1, 2, 0])
def test_cases_equal_simulate_one_by_one(n_threads):
    ps = plants()
    steps = 3000
    t = np.arange(steps) * 1e-3
    R = np.stack([np.full(steps, 3.0 - k) for k in range(len(ps))])  # one row per case
    ctrls = [ctrl(gamma_i=3.0 + k) for k in range(len(ps))]
    batch = tmrac.simulate_many(
        ps, ctrls, r=R, t_final=3.0, n_threads=n_threads, signals=("u", "e", "theta", "uc")
    )
    assert batch.u.shape == (6, steps) and batch.theta.shape == (6, steps, 2)
    np.testing.assert_array_equal(batch.t, t)
    for k, p in enumerate(ps):
        one = tmrac.simulate(p, ctrl(gamma_i=3.0 + k), r=R[k], t_final=3.0)
        np.testing.assert_array_equal(batch.u[k], one.u)
        np.testing.assert_array_equal(batch.theta[k], one.theta)
        np.testing.assert_array_equal(batch.uc[k], one.uc)
        assert batch.effort[k] == pytest.approx(one.effort(), rel=1e-12)
        assert batch.peak_abs_u[k] == np.max(np.abs(one.u))
        assert batch.final_abs_e[k] == pytest.approx(np.linalg.norm(one.e[-1]), rel=1e-12)
        assert batch.rms_e[k] == pytest.approx(np.sqrt(np.mean(np.sum(one.e**2, 1))), rel=1e-12)
    # The controllers are left in their final state, as by simulate.
    np.testing.assert_array_equal(ctrls[0].u, batch.u[0, -1])


def test_one_controller_is_cloned_and_shared_signals_broadcast():
    ps = plants(4, seed=1)
    c = ctrl()
    batch = tmrac.simulate_many(
        ps, c, r=lambda t: 3.0 * np.sign(np.sin(t) + 1e-9), t_final=2.0, d=0.1, signals=()
    )
    assert batch.signals == {} and batch.effort.shape == (4,)
    for k, p in enumerate(ps):
        one = tmrac.simulate(
            p,
            ctrl(),
            r=lambda t: 3.0 * np.sign(np.sin(t) + 1e-9),
            t_final=2.0,
            d=0.1,
            signals=["u"],
        )
        assert batch.effort[k] == pytest.approx(one.effort(), rel=1e-12)
    with pytest.raises(AttributeError, match="signals recorded"):
        batch.u


def test_output_feedback_and_per_case_band():
    ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    plant = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])
    mk = lambda: tmrac.OutputFeedbackTMRAC(
        ref, order=2, lam=[1.0, 2.0], dt=1e-3, tube=(-1, 1), gamma_i=5.0, gamma_p=0.5
    )
    lo = np.stack([np.full(2000, -a) for a in (0.5, 1.0, 2.0)])
    batch = tmrac.simulate_many(
        plant,
        [mk(), mk(), mk()],
        r=-2.0,
        t_final=2.0,
        tube=(lo, 1.0),
        signals=("y", "uc"),
        n_threads=2,
    )
    for k in range(3):
        one = tmrac.simulate(plant, mk(), r=-2.0, t_final=2.0, tube=(lo[k], 1.0))
        np.testing.assert_array_equal(batch.y[k], one.y)
        assert np.all(batch.uc[k] >= lo[k]) and np.all(batch.uc[k] <= 1.0)
    assert not np.array_equal(batch.uc[0], batch.uc[2])  # the bands mattered


def test_errors_name_the_case_and_the_argument():
    ps = plants(3)
    c = ctrl()
    with pytest.raises(InvalidParameterError, match="share one controller"):
        tmrac.simulate_many(ps, [c, c, ctrl()], r=1.0, t_final=0.1)
    with pytest.raises(InvalidParameterError, match=r"^plants\b"):
        tmrac.simulate_many(ps, [ctrl(), ctrl()], r=1.0, t_final=0.1)
    with pytest.raises(InvalidParameterError, match=r"^r\b"):
        tmrac.simulate_many(ps, [ctrl(), ctrl(), ctrl()], r=np.ones((2, 100)), t_final=0.1)
    with pytest.raises(InvalidParameterError, match=r"^signals\b"):
        tmrac.simulate_many(ps, [ctrl(), ctrl(), ctrl()], r=1.0, t_final=0.1, signals=("w",))
    bad = [
        tmrac.LinearPlant([[1.0]], [0.5]),
        tmrac.LinearPlant([[1.0]], [0.5], x0=[1e200]),
        tmrac.LinearPlant([[1.0]], [0.5]),
    ]
    with pytest.raises(SimulationError, match=r"\(case 1\)"):
        tmrac.simulate_many(
            bad, [ctrl(), ctrl(), ctrl()], r=1.0, t_final=0.1, max_abs=1e6, n_threads=2
        )


def test_bad_controllers_plants_and_flags_are_named_as_simulate_names_them():
    ps = plants(2)
    for bad, got in (("c", "str"), ([ctrl(), "c"], "str"), ([ctrl(), 3], "int")):
        with pytest.raises(InvalidParameterError, match=rf"^controllers: expected .*got {got}$"):
            tmrac.simulate_many(ps, bad, r=1.0, t_final=0.1)
    with pytest.raises(InvalidParameterError, match=r"^plants: expected .*got int$"):
        tmrac.simulate_many(3, ctrl(), r=1.0, t_final=0.1)
    for flag in ("no", 1):
        with pytest.raises(InvalidParameterError, match=r"^allow_nonminimum_phase: must be"):
            tmrac.simulate_many(ps, ctrl(), r=1.0, t_final=0.1, allow_nonminimum_phase=flag)
        with pytest.raises(InvalidParameterError, match=r"^allow_nonminimum_phase: must be"):
            tmrac.simulate(ps[0], ctrl(), r=1.0, t_final=0.1, allow_nonminimum_phase=flag)
    with pytest.raises(InvalidParameterError, match=r"^allow_nonminimum_phase: applies to output"):
        tmrac.simulate_many(ps, ctrl(), r=1.0, t_final=0.1, allow_nonminimum_phase=True)
    for chunk in (0, 1, 1.5):  # chunks are an executor's; without one, refused, not ignored
        with pytest.raises(InvalidParameterError, match=r"^chunk_size: applies to a run on an"):
            tmrac.simulate_many(ps, ctrl(), r=1.0, t_final=0.1, chunk_size=chunk)
    python_f = tmrac.NonlinearPlant(f=lambda t, x, u: -x, x0=[0.5, 0.0])
    wing = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=[[0, 1], [-4, -2]], B=[[0], [4]]),
        dt=1e-3,
        tube=(-0.3, 0.3),
        B=[[0], [1]],
        basis=tmrac.Basis(constant=True),
        gamma_i=10.0,
    )
    with pytest.raises(InvalidParameterError, match=r"^plants\[0\]: a NonlinearPlant given by f"):
        tmrac.simulate_many([python_f], wing, r=0.0, t_final=0.1)


def test_signals_none_keeps_every_signal_and_plants_may_be_a_generator():
    ps = plants(2)
    every = tmrac.simulate_many((p for p in ps), ctrl(), r=3.0, t_final=0.2, signals=None)
    assert sorted(every.signals) == sorted(tmrac._core.STATE_FEEDBACK_SIGNALS)
    one = tmrac.simulate(ps[1], ctrl(), r=3.0, t_final=0.2)
    for name in every.signals:
        np.testing.assert_array_equal(every.signals[name][1], getattr(one, name))


def test_per_case_inputs_may_be_a_list_of_callables_or_arrays():
    ps = plants(2)
    batch = tmrac.simulate_many(
        ps, ctrl(), r=[lambda s: 3.0 + 0.0 * s, np.full(300, -1.0)], t_final=0.3, signals=("u",)
    )
    for k, r in enumerate((np.full(300, 3.0), np.full(300, -1.0))):
        one = tmrac.simulate(ps[k], ctrl(), r=r, t_final=0.3)
        np.testing.assert_array_equal(batch.u[k], one.u)
    import concurrent.futures

    with concurrent.futures.ThreadPoolExecutor(2) as pool:  # chunks sample it as this run does
        chunked = tmrac.simulate_many(
            ps,
            ctrl(),
            r=[lambda s: 3.0 + 0.0 * s, np.full(300, -1.0)],
            t_final=0.3,
            signals=("u",),
            executor=pool,
            chunk_size=1,
        )
    np.testing.assert_array_equal(chunked.u, batch.u)
    with pytest.raises(InvalidParameterError, match=r"^r\[1\]: expected 300 samples"):
        tmrac.simulate_many(ps, ctrl(), r=[np.ones(300), np.ones(299)], t_final=0.3)
