"""The Python API of MIMO state feedback (SPEC §9, the MIMO contract of issue #13).

Shapes of the result and of step, out=, broadcasting of the band / sign / u_max, the forms
of r, d and the band, validation (InvalidParameterError naming the parameter), persistence
bit for bit, bad samples, simulate_many, and the tube setter. The numbers themselves are
checked against an independent reference in test_mimo_reference.py.
"""

import copy
import math
import pickle

import numpy as np
import pytest
from mimo_reference import zoh

import tmrac
from tmrac import InvalidParameterError

pytestmark = pytest.mark.skipif(
    not hasattr(tmrac, "MimoStateFeedbackTMRAC"), reason="tmrac has no MimoStateFeedbackTMRAC yet"
)

# SPEC §9 Example 3
A = np.array(
    [[0.0, 1.0, 0.0, 0.0], [1.0, -0.2, 0.5, 0.0], [0.0, 0.0, 0.0, 1.0], [0.5, 0.0, -2.0, -0.1]]
)
B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
LAM = np.diag([0.6, 0.8])
AR = np.array(
    [[0.0, 1.0, 0.0, 0.0], [-4.0, -3.2, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -4.0, -3.2]]
)
BR = 4.0 * B
N_, M_ = 4, 2
DT = 1e-3
X0 = np.array([0.1, 0.0, -0.1, 0.05])


def ref():
    return tmrac.ReferenceModel(A=AR, B=BR)


def make(reference=None, **kw):
    args = dict(
        dt=DT,
        tube=(-0.5, 0.5),
        gamma_i=10.0,
        gamma_p=1.0,
        gamma_c=1.0,
        eps=0.5,
        Q=np.eye(N_),
        B=B,
    )
    args.update(kw)
    return tmrac.StateFeedbackTMRAC(ref() if reference is None else reference, **args)


def plant(lam=LAM, x0=X0):
    return tmrac.LinearPlant(A=A, B=B @ lam, x0=x0)


def r_of(t):
    return np.array([1.0 + 0.5 * math.sin(2.0 * t), -1.0 + 0.3 * math.cos(t)])


def drive(ctrl, x, k0, k1, moves=None, lam=LAM):
    """Steps k0..k1-1 of a hand loop (exact ZOH plant); the band moves at the steps in moves."""
    Phi, Gam = zoh(A, B @ lam, ctrl.dt)
    out = []
    for k in range(k0, k1):
        if moves and k in moves:
            ctrl.tube = moves[k]
        u = np.array(ctrl.step(x, r_of(k * ctrl.dt)), dtype=float)
        out.append(np.concatenate([u, ctrl.theta.ravel(), ctrl.theta_c.ravel(), ctrl.xr]))
        x = Phi @ x + Gam @ u
    return np.array(out), x


def assert_same_run(a, b, keys=("x", "u", "uc", "theta", "theta_c", "xr")):
    for key in keys:
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)


# --------------------------------------------------------------------------------------
# classes and shapes
# --------------------------------------------------------------------------------------


def test_which_class_and_reference_model_shapes():
    r2 = ref()
    assert r2.B.shape == (N_, M_) and r2.inputs == M_ and r2.b is None
    r1 = tmrac.ReferenceModel(AR[:2, :2], [0.0, 4.0])
    assert r1.inputs == 1 and r1.b.shape == (2,) and r1.B.shape == (2, 1)
    ctrl = make()
    assert isinstance(ctrl, tmrac.MimoStateFeedbackTMRAC)
    assert ctrl.inputs == M_ and ctrl.order == N_
    assert ctrl.B.shape == (N_, M_) and ctrl.P.shape == (N_, N_)
    np.testing.assert_array_equal(ctrl.B, B)
    assert isinstance(make(B=None), tmrac.MimoStateFeedbackTMRAC)  # m = 2, B = B_r
    np.testing.assert_array_equal(make(B=None).B, BR)
    assert plant().inputs == M_
    # m = 1: the SISO class unless B differs from b_r
    kw = dict(dt=DT, tube=(-1.0, 1.0), gamma_i=5.0)
    siso = tmrac.StateFeedbackTMRAC(r1, **kw)
    assert not isinstance(siso, tmrac.MimoStateFeedbackTMRAC)
    same = tmrac.StateFeedbackTMRAC(r1, B=[[0.0], [4.0]], **kw)
    assert not isinstance(same, tmrac.MimoStateFeedbackTMRAC)
    mimo1 = tmrac.StateFeedbackTMRAC(r1, B=[[0.0], [2.0]], **kw)
    assert isinstance(mimo1, tmrac.MimoStateFeedbackTMRAC) and mimo1.inputs == 1
    u = mimo1.step([0.1, -0.2], 1.0)
    assert type(u) is float  # the contract: a float for m == 1


def test_result_shapes_and_summary():
    T, n, m = 1.5, N_, M_
    N = int(round(T / DT))
    res = tmrac.simulate(plant(), make(), r=r_of, t_final=T, d=[0.05, -0.02])
    assert res.n_steps == N and res.t.shape == (N,)
    for key in ("x", "xr", "e", "xr_lower", "xr_upper"):
        assert np.shape(getattr(res, key)) == (N, n), key
    for key in ("u", "ua", "uc", "s", "r", "d", "uc_lower", "uc_upper"):
        assert np.shape(getattr(res, key)) == (N, m), key
    assert res.omega.shape == (N, n + m)
    assert res.theta.shape == (N, n + m, m) and res.theta_c.shape == (N, m, m)
    np.testing.assert_array_equal(res.e, res.x - res.xr)
    np.testing.assert_array_equal(res.omega, np.hstack([res.x, res.r]))
    np.testing.assert_array_equal(res.uc_lower, np.full((N, m), -0.5))
    np.testing.assert_array_equal(res.d, np.broadcast_to([0.05, -0.02], (N, m)))
    np.testing.assert_allclose(res.u, res.ua + res.uc, rtol=0, atol=1e-12)
    s = res.summary()
    assert set(s) == {"peak_abs_u", "effort_1s", "effort_total", "final_abs_e"}
    assert s["peak_abs_u"] == np.max(np.abs(res.u))
    u2 = np.sum(res.u**2, axis=1)
    assert s["effort_total"] == pytest.approx(np.sum(u2) * DT, rel=1e-12)
    assert s["effort_1s"] == pytest.approx(np.sum(u2[:1000]) * DT, rel=1e-12)
    assert res.effort(0.5) == pytest.approx(np.sum(u2[:500]) * DT, rel=1e-12)
    assert s["final_abs_e"] == pytest.approx(np.linalg.norm(res.e[-1]), rel=1e-12)


def test_step_returns_an_array_and_sets_the_attributes():
    ctrl = make()
    n, m = N_, M_
    u = ctrl.step(X0, [1.0, -1.0])
    assert isinstance(u, np.ndarray) and u.dtype == np.float64 and u.shape == (m,)
    assert ctrl.status == tmrac.StepStatus.ok and ctrl.ok
    np.testing.assert_array_equal(u, ctrl.u)
    for key, shape in dict(
        e=(n,),
        xr=(n,),
        s=(m,),
        omega=(n + m,),
        theta=(n + m, m),
        theta_c=(m, m),
        v=(m,),
        ua=(m,),
        uc=(m,),
        u=(m,),
        xr_state=(n,),
        theta_i_state=(n + m, m),
        theta_c_state=(m, m),
    ).items():
        assert np.shape(getattr(ctrl, key)) == shape, key
    np.testing.assert_allclose(ctrl.s, B.T @ ctrl.P @ ctrl.e, rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(ctrl.omega, np.r_[X0, 1.0, -1.0])
    np.testing.assert_allclose(ctrl.u, ctrl.ua + ctrl.uc, rtol=0, atol=1e-14)
    lo, hi = ctrl.tube
    assert np.all(ctrl.uc >= lo) and np.all(ctrl.uc <= hi)
    # the step of simulate and the hand loop are the same numbers
    res = tmrac.simulate(plant(), make(), r=r_of, t_final=0.5)
    rows, _ = drive(make(), X0.copy(), 0, 500)
    np.testing.assert_allclose(rows[:, :m], res.u, rtol=1e-13, atol=1e-13)


def test_step_with_scalar_r_equals_vector_r():
    a, b = make(), make()
    for k in range(50):
        x = X0 * (1.0 + 0.01 * k)
        np.testing.assert_array_equal(a.step(x, 0.7), b.step(x, np.array([0.7, 0.7])))


def test_step_out_is_written_in_place_and_returned():
    a, b = make(), make()
    buf = np.full(M_, np.nan)
    for k in range(20):
        x = X0 * (1.0 - 0.02 * k)
        got = a.step(x, [1.0, -1.0], out=buf)
        assert got is buf
        np.testing.assert_array_equal(buf, b.step(x, [1.0, -1.0]))
        np.testing.assert_array_equal(buf, a.u)


def read_only(a):
    a.flags.writeable = False
    return a


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros(3),
        np.zeros(1),
        np.zeros((2, 1)),
        np.zeros(2, dtype=np.float32),
        np.zeros(2, dtype=np.int64),
        [0.0, 0.0],
        read_only(np.zeros(2)),
    ],
    ids=["size3", "size1", "2x1", "float32", "int64", "list", "read_only"],
)
def test_step_refuses_a_bad_out_and_leaves_the_state(bad):
    a, b = make(), make()
    a.step(X0, [1.0, -1.0])
    b.step(X0, [1.0, -1.0])
    with pytest.raises((TypeError, ValueError)):
        a.step(X0 * 0.5, [1.0, -1.0], out=bad)
    np.testing.assert_array_equal(a.theta_i_state, b.theta_i_state)
    np.testing.assert_array_equal(a.xr_state, b.xr_state)
    np.testing.assert_array_equal(a.step(X0 * 0.5, [1.0, -1.0]), b.step(X0 * 0.5, [1.0, -1.0]))


# --------------------------------------------------------------------------------------
# broadcasting and the forms of r, d and the band
# --------------------------------------------------------------------------------------


def test_scalar_tube_sign_and_u_max_broadcast():
    T = 0.5
    a = tmrac.simulate(plant(), make(tube=(-0.5, 0.5)), r=r_of, t_final=T)
    b = tmrac.simulate(plant(), make(tube=([-0.5, -0.5], [0.5, 0.5])), r=r_of, t_final=T)
    assert_same_run(a, b)
    lo, hi = make(tube=(-0.5, 0.25)).tube
    assert lo.shape == hi.shape == (M_,)
    np.testing.assert_array_equal(lo, [-0.5, -0.5])
    np.testing.assert_array_equal(hi, [0.25, 0.25])
    assert make(tube=None).tube is None
    for sign in (1, -1):
        p = plant(lam=sign * LAM)
        a = tmrac.simulate(p, make(sign=sign), r=r_of, t_final=T)
        b = tmrac.simulate(p, make(sign=[sign, sign]), r=r_of, t_final=T)
        assert_same_run(a, b)
        np.testing.assert_array_equal(np.broadcast_to(make(sign=sign).sign, (M_,)), [sign] * 2)
    a = tmrac.simulate(plant(), make(u_max=0.8), r=r_of, t_final=T)
    b = tmrac.simulate(plant(), make(u_max=[0.8, 0.8]), r=r_of, t_final=T)
    assert_same_run(a, b)
    assert np.max(np.abs(a.u)) == 0.8  # the limit acted


def test_r_as_number_vector_array_or_callable():
    T, N = 0.5, 500
    t = np.arange(N) * DT
    runs = [
        tmrac.simulate(plant(), make(), r=r, t_final=T)
        for r in (0.7, [0.7, 0.7], np.full((N, M_), 0.7), lambda t: np.array([0.7, 0.7]))
    ]
    for other in runs[1:]:
        assert_same_run(runs[0], other)
        np.testing.assert_array_equal(other.r, np.full((N, M_), 0.7))
    # a time-varying callable equals the array of its samples at t_k = k dt
    R = np.array([r_of(k * DT) for k in range(N)])
    a = tmrac.simulate(plant(), make(), r=r_of, t_final=T)
    b = tmrac.simulate(plant(), make(), r=R, t_final=T)
    assert_same_run(a, b)
    np.testing.assert_array_equal(a.r, R)
    np.testing.assert_array_equal(a.t, t)
    # a callable vectorised over the grid returns (N, m)
    c = tmrac.simulate(
        plant(),
        make(),
        r=lambda t: np.stack([1.0 + 0.5 * np.sin(2.0 * t), -1.0 + 0.3 * np.cos(t)], -1),
        t_final=T,
    )
    np.testing.assert_allclose(c.u, a.u, rtol=1e-12, atol=1e-12)


def test_d_forms_and_band_forms():
    T, N = 0.5, 500
    runs = [
        tmrac.simulate(plant(), make(), r=r_of, t_final=T, d=d)
        for d in ([0.1, 0.1], 0.1, np.full((N, M_), 0.1), lambda t: np.array([0.1, 0.1]))
    ]
    for other in runs[1:]:
        assert_same_run(runs[0], other)
    lo, hi = np.array([-0.3, -0.6]), np.array([0.4, 0.2])
    base = tmrac.simulate(plant(), make(tube=(lo, hi)), r=r_of, t_final=T)
    for band in ((lo, hi), (np.tile(lo, (N, 1)), np.tile(hi, (N, 1)))):
        other = tmrac.simulate(plant(), make(), r=r_of, t_final=T, tube=band)
        assert_same_run(base, other)
        np.testing.assert_array_equal(other.uc_lower, np.tile(lo, (N, 1)))
    same = tmrac.simulate(plant(), make(tube=(-0.4, 0.4)), r=r_of, t_final=T, tube=(-0.4, 0.4))
    assert_same_run(same, tmrac.simulate(plant(), make(tube=(-0.4, 0.4)), r=r_of, t_final=T))
    # a moving band is recorded and obeyed per step
    k = np.arange(N)
    LO = np.stack([-0.2 - 0.1 * np.sin(k * 0.01), np.full(N, -0.5)], 1)
    HI = np.stack([0.3 + 0.1 * np.cos(k * 0.02), np.full(N, 0.1)], 1)
    mv = tmrac.simulate(plant(), make(), r=r_of, t_final=T, tube=(LO, HI))
    np.testing.assert_array_equal(mv.uc_lower, LO)
    np.testing.assert_array_equal(mv.uc_upper, HI)
    assert np.all(mv.uc >= LO) and np.all(mv.uc <= HI)


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change,name",
    [
        (dict(B=[[0.0, 0.0], [1.0, 2.0], [0.0, 0.0], [0.0, 0.0]]), "B"),  # rank 1
        (dict(B=np.zeros((N_, M_))), "B"),
        (dict(B=np.eye(N_)[:, :3]), "B"),  # (4, 3) for m = 2
        (dict(B=np.eye(3)[:, :2]), "B"),  # (3, 2) for n = 4
        (dict(B=[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, math.nan]]), "B"),
        (dict(tube=([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0])), "tube"),
        (dict(tube=(-1.0, [1.0, 1.0, 1.0])), "tube"),
        (dict(tube=([-1.0], [1.0])), "tube"),
        (dict(tube=([-1.0, 2.0], [1.0, 1.0])), "tube"),  # lower > upper on one axis
        (dict(tube=([-1.0, math.nan], [1.0, 1.0])), "tube"),
        (dict(gamma_i=np.eye(N_ + 1)), "gamma_i"),  # the SISO size n + 1
        (dict(gamma_i=np.ones((N_ + M_, N_ + M_ - 1))), "gamma_i"),
        (dict(gamma_i=-np.eye(N_ + M_)), "gamma_i"),
        (dict(gamma_p=np.eye(N_ + M_ + 1)), "gamma_p"),
        (dict(gamma_p=-1.0), "gamma_p"),
        (dict(Q=np.eye(3)), "Q"),
        (dict(sign=0), "sign"),
        (dict(sign=2), "sign"),
        (dict(sign=[1, 0]), "sign"),
        (dict(sign=[1, -2]), "sign"),
        (dict(sign=[1, 1, 1]), "sign"),
        (dict(sign=[0.5, 1.0]), "sign"),
        (dict(theta0=np.zeros(N_ + M_)), "theta0"),
        (dict(theta0=np.zeros((N_ + M_, M_ + 1))), "theta0"),
        (dict(theta0=np.zeros((N_ + 1, M_))), "theta0"),
        (dict(theta0=np.full((N_ + M_, M_), math.nan)), "theta0"),
        (dict(xr0=np.zeros(3)), "xr0"),
        (dict(u_max=[1.0, 1.0, 1.0]), "u_max"),
        (dict(theta_box=(np.zeros((N_ + M_, M_ + 1)), np.ones((N_ + M_, M_ + 1)))), "theta_box"),
        (dict(gamma_c=0.0), "gamma_c"),
        (dict(eps=0.0), "eps"),
    ],
)
def test_bad_parameter_is_named(change, name):
    with pytest.raises(InvalidParameterError, match=rf"^{name}\b"):
        make(**change)


@pytest.mark.parametrize(
    "R",
    [np.eye(3), [[1.0, 2.0], [2.0, 1.0]], [[1.0, 0.5], [0.0, 1.0]], 0.0, -np.eye(2)],
    ids=["3x3", "indefinite", "asymmetric", "zero", "negative"],
)
def test_bad_effort_weight_is_named(R):
    # R is given as objective=tmrac.Objective(R=...) (SPEC §10), not as a keyword R=
    with pytest.raises(InvalidParameterError, match=r"^objective\.R\b"):
        make(objective=tmrac.Objective(R=R))


def test_b_r_outside_the_range_of_b_is_refused():
    # range(B) = span(e2, e4); this B_r has an e1 component
    Br = np.array([[1.0, 0.0], [4.0, 0.0], [0.0, 0.0], [0.0, 4.0]])
    with pytest.raises(InvalidParameterError, match=r"^(B|B_r)\b"):
        make(reference=tmrac.ReferenceModel(A=AR, B=Br))


def test_bad_plant_and_simulate_arguments_are_named():
    with pytest.raises(InvalidParameterError, match=r"^B\b"):
        tmrac.LinearPlant(A=A, B=np.zeros((3, 2)))
    wide = tmrac.LinearPlant(A=A, B=np.eye(N_)[:, :3])  # 3 inputs for a 2-input controller
    with pytest.raises(InvalidParameterError, match=r"^plant\b"):
        tmrac.simulate(wide, make(), r=0.0, t_final=0.1)
    small = tmrac.LinearPlant(A=A[:3, :3], B=np.eye(3)[:, :2])
    with pytest.raises(InvalidParameterError, match=r"^plant\b"):
        tmrac.simulate(small, make(), r=0.0, t_final=0.1)
    N = 100
    for kw, name in (
        (dict(r=np.zeros((N, 3))), "r"),
        (dict(r=np.zeros(3)), "r"),
        (dict(r=np.zeros((N + 1, M_))), "r"),
        (dict(d=np.zeros((N, 3))), "d"),
        (dict(tube=(np.zeros((N, 3)), np.ones((N, 3)))), "tube"),
        (dict(tube=(np.ones((N, M_)), np.zeros((N, M_)))), "tube"),
    ):
        args = dict(r=0.0, t_final=N * DT)
        args.update(kw)
        with pytest.raises(InvalidParameterError, match=rf"^{name}\b"):
            tmrac.simulate(plant(), make(), **args)


def test_step_rejects_wrong_sizes_and_the_band_setter_validates():
    ctrl = make()
    with pytest.raises(InvalidParameterError, match=r"^x\b"):
        ctrl.step(np.zeros(3), [1.0, 1.0])
    with pytest.raises(InvalidParameterError, match=r"^r\b"):
        ctrl.step(X0, [1.0, 1.0, 1.0])
    for bad in (([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]), ([0.0, 2.0], [1.0, 1.0]), None):
        with pytest.raises(InvalidParameterError, match=r"^tube\b"):
            ctrl.tube = bad
        np.testing.assert_array_equal(ctrl.tube[0], [-0.5, -0.5])  # the old band stays
        np.testing.assert_array_equal(ctrl.tube[1], [0.5, 0.5])
    with pytest.raises(InvalidParameterError, match=r"^tube\b"):
        make(tube=None).tube = (-1.0, 1.0)


def test_a_bad_band_names_its_input():
    """The band's entries are judged input by input (by C++, at construction and in the
    setter alike): the error says which one."""
    crossed = r"^tube: lower bound 2 exceeds upper bound 1 at input 1$"
    with pytest.raises(InvalidParameterError, match=crossed):
        make(tube=([-0.5, 2.0], [0.5, 1.0]))
    with pytest.raises(InvalidParameterError, match=r"^tube: bounds must be finite at input 0$"):
        make(tube=([-math.inf, -0.5], [0.5, 0.5]))
    ctrl = make()
    with pytest.raises(InvalidParameterError, match=crossed):
        ctrl.tube = ([-0.5, 2.0], [0.5, 1.0])
    siso = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel([[-5.0]], [2.0]), dt=DT, tube=(-0.5, 0.5), gamma_i=9.0
    )
    with pytest.raises(InvalidParameterError, match=r"^tube: lower bound 2 exceeds upper bound 1$"):
        siso.tube = (2.0, 1.0)  # the setter's words are construction's


# --------------------------------------------------------------------------------------
# the band setter, persistence, bad samples
# --------------------------------------------------------------------------------------


def test_tube_setter_takes_arrays_and_acts_from_the_next_step():
    lo, hi = np.array([-0.2, -0.4]), np.array([0.3, 0.6])
    ctrl = make()
    ctrl.tube = (lo, hi)
    got = ctrl.tube
    np.testing.assert_array_equal(got[0], lo)
    np.testing.assert_array_equal(got[1], hi)
    lo[0] = 99.0  # the controller holds a copy
    assert ctrl.tube[0][0] == -0.2
    lo[0] = -0.2
    ctrl.tube = (-0.1, 0.2)  # scalars broadcast
    np.testing.assert_array_equal(ctrl.tube[0], [-0.1, -0.1])
    # a controller built with a band == one built with another and set before the first step
    a, b = make(tube=(lo, hi)), make()
    b.tube = (lo, hi)
    np.testing.assert_array_equal(drive(a, X0.copy(), 0, 300)[0], drive(b, X0.copy(), 0, 300)[0])
    # a band moved mid-run == simulate with that band per step
    N, k1 = 600, 250
    LO = np.where((np.arange(N) < k1)[:, None], [-0.5, -0.5], lo)
    HI = np.where((np.arange(N) < k1)[:, None], [0.5, 0.5], hi)
    res = tmrac.simulate(plant(), make(), r=r_of, t_final=N * DT, tube=(LO, HI))
    rows, _ = drive(make(), X0.copy(), 0, N, moves={k1: (lo, hi)})
    np.testing.assert_allclose(rows[:, :M_], res.u, rtol=1e-13, atol=1e-13)


STEPS = 1200
SPLIT = 517


def restore(how, ctrl, kw):
    if how == "set_state":
        fresh = make(**kw)
        fresh.set_state(ctrl.get_state())
        return fresh
    if how == "pickle":
        return pickle.loads(pickle.dumps(ctrl))
    if how == "deepcopy":
        return copy.deepcopy(ctrl)
    raise AssertionError(how)


@pytest.mark.parametrize("how", ["set_state", "pickle", "deepcopy"])
@pytest.mark.parametrize("tube", [(-0.5, 0.5), None], ids=["tube", "classical"])
def test_restored_controller_continues_bit_for_bit(how, tube):
    moves = {200: ([-0.3, -0.6], [0.4, 0.2]), 900: (-0.2, 0.7)} if tube else {}
    kw = dict(
        tube=tube,
        sign=[1, 1],
        objective=tmrac.Objective(R=[[1.0, 0.2], [0.2, 0.5]]),
        theta0=np.full((6, 2), 0.01),
    )
    full, x_full = drive(make(**kw), X0.copy(), 0, STEPS, moves)
    ctrl = make(**kw)
    head, x = drive(ctrl, X0.copy(), 0, SPLIT, moves)
    resumed = restore(how, ctrl, kw)
    assert resumed is not ctrl and type(resumed) is type(ctrl)
    if tube:
        np.testing.assert_array_equal(resumed.tube[0], ctrl.tube[0])  # the moved band travels
        np.testing.assert_array_equal(resumed.tube[1], ctrl.tube[1])
    np.testing.assert_array_equal(resumed.theta_i_state, ctrl.theta_i_state)
    np.testing.assert_array_equal(resumed.theta_c_state, ctrl.theta_c_state)
    np.testing.assert_array_equal(resumed.xr_state, ctrl.xr_state)
    tail, x_end = drive(resumed, x, SPLIT, STEPS, moves)
    np.testing.assert_array_equal(np.vstack([head, tail]), full)
    np.testing.assert_array_equal(x_end, x_full)
    tail2, _ = drive(ctrl, x, SPLIT, STEPS, moves)  # the original is unaffected by the copy
    np.testing.assert_array_equal(tail2, tail)


def test_get_state_is_a_copy_and_a_bad_state_is_refused():
    a, b = make(), make()
    _, x = drive(a, X0.copy(), 0, 300)
    drive(b, X0.copy(), 0, 300)
    s = a.get_state()
    for value in s.values():
        if isinstance(value, np.ndarray):
            value[...] = 99.0  # must not write through into the controller
    np.testing.assert_array_equal(a.theta_i_state, b.theta_i_state)
    a.set_state(a.get_state())
    np.testing.assert_array_equal(drive(a, x, 300, 500)[0], drive(b, x, 300, 500)[0])
    siso = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel([[-5.0]], [2.0]), dt=DT, tube=(-0.5, 0.5), gamma_i=9.0
    )
    with pytest.raises(InvalidParameterError, match=r"^state\b"):
        a.set_state(siso.get_state())
    np.testing.assert_array_equal(drive(a, x, 500, 600)[0], drive(b, x, 500, 600)[0])


@pytest.mark.parametrize(
    "bad",
    [("x", math.nan), ("x", math.inf), ("r", math.nan), ("r", -math.inf)],
    ids=["x_nan", "x_inf", "r_nan", "r_inf"],
)
def test_bad_sample_leaves_the_state_untouched(bad):
    a, twin = make(), make()
    x = X0.copy()
    for _ in range(30):
        a.step(x, [1.0, -1.0])
        good_u = twin.step(x, [1.0, -1.0]).copy()
        x = x * 0.99
    before = (a.theta_i_state.copy(), a.theta_c_state.copy(), a.xr_state.copy())
    xb, rb = x.copy(), np.array([1.0, -1.0])
    if bad[0] == "x":
        xb[2] = bad[1]
    else:
        rb[1] = bad[1]
    u = np.array(a.step(xb, rb))
    assert a.status == tmrac.StepStatus.invalid_input and not a.ok
    np.testing.assert_array_equal(a.theta_i_state, before[0])
    np.testing.assert_array_equal(a.theta_c_state, before[1])
    np.testing.assert_array_equal(a.xr_state, before[2])
    # and it continues as if the bad sample had never come
    for _ in range(20):
        np.testing.assert_array_equal(a.step(x, [1.0, -1.0]), twin.step(x, [1.0, -1.0]))
        assert a.ok
        x = x * 0.99
    np.testing.assert_array_equal(u, good_u)  # it returned the last good u, as SISO does


# --------------------------------------------------------------------------------------
# simulate_many
# --------------------------------------------------------------------------------------


WEIGHT = tmrac.Objective(R=[[1.0, 0.1], [0.1, 2.0]])


@pytest.mark.parametrize("n_threads", [1, 2])
def test_simulate_many_equals_simulate_one_by_one(n_threads):
    N = 800
    R = np.array([r_of(k * DT) for k in range(N)])
    lams = [LAM, np.diag([0.9, 0.5]), np.diag([0.4, 1.2])]
    plants = [plant(lam=lam) for lam in lams]
    gains = (5.0, 10.0, 15.0)
    ctrls = [make(gamma_i=g, objective=WEIGHT) for g in gains]
    batch = tmrac.simulate_many(
        plants,
        ctrls,
        r=R,
        t_final=N * DT,
        d=0.05,
        n_threads=n_threads,
        signals=("u", "e", "theta", "uc", "theta_c"),
    )
    assert batch.u.shape == (3, N, M_) and batch.theta.shape == (3, N, N_ + M_, M_)
    assert batch.theta_c.shape == (3, N, M_, M_)
    for k, (p, g) in enumerate(zip(plants, gains)):
        one = tmrac.simulate(p, make(gamma_i=g, objective=WEIGHT), r=R, t_final=N * DT, d=0.05)
        for key in ("u", "e", "theta", "uc", "theta_c"):
            np.testing.assert_array_equal(getattr(batch, key)[k], getattr(one, key), err_msg=key)
        assert batch.effort[k] == pytest.approx(one.effort(), rel=1e-12)
        assert batch.peak_abs_u[k] == np.max(np.abs(one.u))
        assert batch.final_abs_e[k] == pytest.approx(np.linalg.norm(one.e[-1]), rel=1e-12)
    np.testing.assert_array_equal(ctrls[2].u, batch.u[2, -1])  # left in its final state


def test_simulate_many_clones_one_mimo_controller():
    N = 400
    plants = [plant(lam=np.diag([a, b])) for a, b in ((0.6, 0.8), (1.0, 0.7))]
    c = make(tube=([-0.3, -0.6], [0.4, 0.2]))
    batch = tmrac.simulate_many(plants, c, r=r_of, t_final=N * DT, signals=("u",))
    for k, p in enumerate(plants):
        one = tmrac.simulate(p, make(tube=([-0.3, -0.6], [0.4, 0.2])), r=r_of, t_final=N * DT)
        np.testing.assert_array_equal(batch.u[k], one.u)


def test_repr_shows_the_band_as_the_single_input_repr_does():
    ctrl = make()
    assert repr(ctrl).startswith(f"MimoStateFeedbackTMRAC(order={N_}, inputs={M_}, dt={DT},")
    assert "tube=(-0.5, 0.5)," in repr(ctrl)
    ctrl.tube = ([-0.2, -0.5], [0.5, 0.5])
    assert "tube=([-0.2, -0.5], 0.5)," in repr(ctrl)
    assert "tube=None," in repr(make(tube=None))
