"""tmrac.Basis and tmrac.NonlinearPlant (SPEC §11): every basis term against its formula, the
RK4 plant's fourth order, and bad input refused by name.

* every term of ``Basis.evaluate`` (the C++ evaluation the step uses) against a direct
  evaluation of ``Π x_i^a_i |x_i|^b_i`` and ``exp(−‖x − c‖²/(2σ²))``: negative ``x`` with odd
  and even powers, ``x_i = 0`` with ``b_i > 0`` (and ``a_i = b_i = 0``: ``0⁰ = 1``), the order
  constant, monomials, RBFs; the controller's ``ω = [x; ϕ(x); r]`` holds exactly ``evaluate``;
* the plant's RK4 (``NonlinearPlant``, in C++; and the Python loop of ``f=``) converges with
  order four on ODEs with known solutions (``u ≡ 0``: a classical controller whose dead zone
  on ``s`` covers every error, so ``Θ`` stays 0);
* bad input: negative or non-integer exponents, terms of different widths, centres of the
  wrong width, ``σ ≤ 0``, ``W`` of the wrong shape, ``substeps`` < 1, ``f`` returning the wrong
  shape or NaN: each an ``InvalidParameterError`` naming the argument, nothing crashes.
"""

import math

import numpy as np
import pytest
import wing_rock_reference as ref

import tmrac
from tmrac import InvalidParameterError

#: (powers, abs_powers) of three states, chosen so that every combination occurs: odd and
#: even powers, |x| powers, both on one state, a state absent (0⁰), the constant-like term.
TERMS = [
    ([1, 0, 0], [0, 0, 0]),  # x1
    ([2, 0, 0], [0, 0, 0]),  # x1² (even)
    ([3, 0, 0], [0, 0, 0]),  # x1³ (odd)
    ([0, 0, 0], [1, 0, 0]),  # |x1|
    ([0, 1, 0], [1, 0, 0]),  # |x1| x2
    ([0, 1, 0], [0, 1, 0]),  # |x2| x2
    ([1, 0, 0], [2, 0, 0]),  # x1 |x1|² = x1³
    ([2, 3, 1], [1, 0, 2]),  # x1² |x1| x2³ x3 |x3|²
    ([0, 0, 0], [0, 0, 0]),  # 1 (every power 0)
    ([0, 0, 5], [0, 0, 0]),  # x3⁵
    ([0, 0, 4], [0, 0, 3]),  # x3⁴ |x3|³
]
CENTERS = np.array([[0.0, 0.0, 0.0], [1.0, -1.0, 0.5], [-2.0, 0.3, 1.0]])
SIGMAS = np.array([0.5, 1.0, 2.5])

#: Points with zeros, negatives and mixed signs (every term's sign cases).
POINTS = np.array(
    [
        [0.0, 0.0, 0.0],
        [0.0, 1.5, -2.0],
        [-1.3, 0.0, 0.7],
        [-1.3, -0.4, -0.7],
        [2.0, -3.0, 0.0],
        [-0.5, 2.5, -1.25],
        [1e-3, -1e3, 3.0],
        [-7.0, 0.1, -0.2],
    ]
)


def direct(x, a, b):
    """Π x_i^a_i |x_i|^b_i, with Python's own powers (0⁰ = 1)."""
    out = 1.0
    for xi, ai, bi in zip(x, a, b):
        out *= float(xi) ** ai * abs(float(xi)) ** bi
    return out


def gaussian(x, c, s):
    return math.exp(-sum((xi - ci) ** 2 for xi, ci in zip(x, c)) / (2.0 * s * s))


# --- every term against its formula -----------------------------------------------------------


@pytest.mark.parametrize("k", range(len(TERMS)))
def test_each_monomial_against_direct_evaluation(k):
    a, b = TERMS[k]
    basis = tmrac.Basis(monomials=[(a, b)])
    rng = np.random.default_rng(k)
    points = np.vstack([POINTS, rng.normal(scale=2.0, size=(50, 3))])
    got = basis.evaluate(points)[:, 0]
    for x, g in zip(points, got):
        want = direct(x, a, b)
        assert g == pytest.approx(want, rel=1e-14, abs=0), (a, b, x)
        assert np.sign(g) == np.sign(want)


def test_zero_state_with_abs_power_and_signs():
    basis = tmrac.Basis(
        monomials=[
            ([0, 1], [1, 0]),  # |x1| x2
            ([0, 0], [2, 0]),  # |x1|²
            ([3, 0], [0, 0]),  # x1³
            ([2, 0], [0, 0]),  # x1²
            ([1, 0], [1, 0]),  # x1 |x1|
            ([0, 0], [0, 0]),  # 1
        ]
    )
    # x1 = 0 with b1 > 0: the term is 0 (also -0.0 as x1), the constant-like term stays 1.
    np.testing.assert_array_equal(basis.evaluate([0.0, 5.0]), [0, 0, 0, 0, 0, 1])
    np.testing.assert_array_equal(basis.evaluate([-0.0, -5.0]), [0, 0, 0, 0, 0, 1])
    # Negative x: odd powers keep the sign, even and |x| powers do not.
    np.testing.assert_array_equal(basis.evaluate([-2.0, 3.0]), [6, 4, -8, 4, -4, 1])
    np.testing.assert_array_equal(basis.evaluate([-2.0, -3.0]), [-6, 4, -8, 4, -4, 1])
    np.testing.assert_array_equal(basis.evaluate([2.0, -3.0]), [-6, 4, 8, 4, 4, 1])


@pytest.mark.parametrize("j", range(len(SIGMAS)))
def test_each_rbf_against_direct_evaluation(j):
    basis = tmrac.Basis(rbf=(CENTERS[j : j + 1], SIGMAS[j : j + 1]))
    for x in np.vstack([POINTS, CENTERS]):
        got = basis.evaluate(x)[0]
        assert got == pytest.approx(gaussian(x, CENTERS[j], SIGMAS[j]), rel=1e-14)
    assert basis.evaluate(CENTERS[j])[0] == 1.0  # at its centre


def test_order_and_size_constant_monomials_rbf():
    basis = tmrac.Basis(constant=True, monomials=TERMS, rbf=(CENTERS, SIGMAS))
    assert basis.size == 1 + len(TERMS) + len(SIGMAS) and basis.states == 3
    r = ref.Basis(constant=True, monomials=TERMS, rbf=(CENTERS, SIGMAS))
    got = basis.evaluate(POINTS)
    assert got.shape == (len(POINTS), basis.size)
    for row, x in zip(got, POINTS):
        assert row[0] == 1.0
        want = [r.term(x, k) for k in range(basis.size)]
        np.testing.assert_allclose(row, want, rtol=1e-14, atol=0)
        np.testing.assert_array_equal(basis.evaluate(x), row)  # one state = one row


def test_constant_alone_fits_any_order():
    basis = tmrac.Basis(constant=True)
    assert basis.size == 1 and basis.states is None
    np.testing.assert_array_equal(basis.evaluate([3.0]), [1.0])
    np.testing.assert_array_equal(basis.evaluate(np.zeros((4, 5))), np.ones((4, 1)))


def test_integral_float_exponents_are_the_integers():
    a = tmrac.Basis(monomials=[([2.0, 1.0], [0.0, 1.0])])
    b = tmrac.Basis(monomials=[([2, 1], [0, 1])])
    x = np.array([[-1.5, 2.0], [0.5, -3.0]])
    np.testing.assert_array_equal(a.evaluate(x), b.evaluate(x))


def test_the_step_uses_exactly_evaluate():
    """ω = [x; ϕ(x); r] of every recorded step holds Basis.evaluate(x) bit for bit."""
    basis = tmrac.Basis(
        constant=True,
        monomials=[([1, 0], [0, 0]), ([0, 1], [1, 0]), ([3, 0], [0, 0])],
        rbf=([[0.0, 0.0], [0.5, -0.5]], [0.7, 1.2]),
    )
    W = np.array([0.4, -0.2, 0.5, 0.1, -0.3, 0.2])
    plant = tmrac.NonlinearPlant(A=[[0, 1], [-1, 0]], B=[[0], [2]], basis=basis, W=W, x0=[1, 0])
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=[[0, 1], [-4, -2]], B=[[0], [4]]),
        dt=1e-3,
        B=[[0], [1]],
        basis=basis,
        gamma_i=10.0,
        tube=(-0.3, 0.3),
    )
    res = tmrac.simulate(plant, ctrl, r=lambda t: np.sin(t), t_final=2.0)
    np.testing.assert_array_equal(res.phi, basis.evaluate(res.x))
    np.testing.assert_array_equal(res.omega[:, 2:8], res.phi)
    np.testing.assert_array_equal(ctrl.phi, basis.evaluate(ctrl.omega[:2]))


# --- RK4: fourth order on ODEs with known solutions ---------------------------------------------


def _zero_controller(A_r, B_r, basis, dt):
    """Classical MRAC whose dead zone on s covers every error: η = 0, Θ = 0, u ≡ 0."""
    return tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=A_r, B=B_r),
        dt=dt,
        gamma_i=1.0,
        tube=None,
        basis=basis,
        dead_zone=1e300,
    )


def cubic_decay(t, x0):
    """ẋ = −x − x³: x(t) = x0 e^{−t} / sqrt(1 + x0² (1 − e^{−2t}))."""
    return x0 * np.exp(-t) / np.sqrt(1.0 + x0**2 * (1.0 - np.exp(-2.0 * t)))


def forced_oscillator(t, x0):
    """ẍ = −x + 1 (ϕ = [1], W = 1): x1(t) = 1 + (x1(0) − 1) cos t + x2(0) sin t."""
    c, s = np.cos(t), np.sin(t)
    return np.column_stack([1 + (x0[0] - 1) * c + x0[1] * s, -(x0[0] - 1) * s + x0[1] * c])


CASES = {
    # ẋ = −x + 1·(u + W ϕ), ϕ = [x³], W = −1
    "cubic": dict(
        A=[[-1.0]],
        B=[[1.0]],
        basis=lambda: tmrac.Basis(monomials=[([3], [0])]),
        W=[-1.0],
        x0=[0.8],
        exact=lambda t: cubic_decay(t, 0.8)[:, None],
    ),
    # ẋ1 = x2, ẋ2 = −x1 + (u + 1·1)
    "oscillator": dict(
        A=[[0.0, 1.0], [-1.0, 0.0]],
        B=[[0.0], [1.0]],
        basis=lambda: tmrac.Basis(constant=True),
        W=[1.0],
        x0=[0.3, -0.5],
        exact=lambda t: forced_oscillator(t, [0.3, -0.5]),
    ),
}


def _order(errors, substeps):
    slope = np.polyfit(np.log(1.0 / np.asarray(substeps)), np.log(errors), 1)[0]
    return slope


@pytest.mark.parametrize("name", sorted(CASES))
def test_rk4_plant_converges_with_order_four(name):
    c = CASES[name]
    dt, T = 0.5, 4.0
    A_r = -2.0 * np.eye(len(c["x0"]))
    B_r = np.asarray(c["B"])
    errors, subs = [], (16, 32, 64, 128)
    for sub in subs:
        basis = c["basis"]()
        plant = tmrac.NonlinearPlant(
            A=c["A"], B=c["B"], basis=basis, W=c["W"], x0=c["x0"], substeps=sub
        )
        res = tmrac.simulate(plant, _zero_controller(A_r, B_r, basis, dt), r=0.0, t_final=T)
        assert np.all(res.u == 0.0)
        errors.append(np.max(np.abs(res.x - c["exact"](res.t))))
    order = _order(errors, subs)
    assert 3.85 < order < 4.15, (errors, order)
    assert errors[-1] < 1e-11
    # Each halving of the substep: about 16 times less error.
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 12) & (ratios < 20)), ratios


def test_rk4_python_plant_converges_with_order_four():
    """NonlinearPlant(f=...) is advanced by the same RK4 (in Python)."""
    dt, T = 0.5, 4.0
    errors, subs = [], (16, 32, 64)
    for sub in subs:
        plant = tmrac.NonlinearPlant(f=lambda t, x, u: -x - x**3 + u, x0=[0.8], substeps=sub)
        ctrl = _zero_controller([[-2.0]], [[1.0]], None, dt)
        res = tmrac.simulate(plant, ctrl, r=0.0, t_final=T)
        errors.append(np.max(np.abs(res.x[:, 0] - cubic_decay(res.t, 0.8))))
    assert 3.8 < _order(errors, subs) < 4.2, errors


def test_rk4_plant_against_the_reference_rk4_bit_for_bit_in_kind():
    """The compiled plant's steps are classical RK4: the reference's RK4 gives the same x to
    rounding at a step so coarse that any other scheme would differ at 1e-3."""
    c = CASES["cubic"]
    basis = c["basis"]()
    plant = tmrac.NonlinearPlant(A=c["A"], B=c["B"], basis=basis, W=c["W"], x0=c["x0"], substeps=1)
    res = tmrac.simulate(plant, _zero_controller([[-2.0]], [[1.0]], basis, 0.5), 0.0, 4.0)
    f = ref.plant_rhs(c["A"], c["B"], c["W"], ref.Basis(monomials=[([3], [0])]))
    x = list(c["x0"])
    for k in range(res.n_steps):
        assert res.x[k, 0] == pytest.approx(x[0], rel=1e-14)
        x = ref.rk4(f, x, [0.0], 0.5, 1)
    assert abs(res.x[1, 0] - cubic_decay(np.array([0.5]), 0.8)[0]) > 1e-4  # coarse indeed


# --- bad input: named errors ------------------------------------------------------------------


@pytest.mark.parametrize(
    "monomials, name",
    [
        ([([-1, 0], [0, 0])], "basis.monomials[0] powers"),
        ([([1, 0], [0, -2])], "basis.monomials[0] abs_powers"),
        ([([1.5, 0], [0, 0])], "basis.monomials[0] powers"),
        ([([1, 0], [0, 0.25])], "basis.monomials[0] abs_powers"),
        ([([np.nan, 0], [0, 0])], "basis.monomials[0] powers"),
        ([([np.inf, 0], [0, 0])], "basis.monomials[0] powers"),
        ([([1, 0], [0, 0]), ([1], [0])], "basis.monomials"),
        ([([1, 0], [0])], "basis.monomials"),
        ([(1, 0)], "basis.monomials[0] powers"),
        ([([], [])], "basis.monomials[0] powers"),
        ([([1, 0],)], "basis.monomials"),
        ([3], "basis.monomials"),
    ],
)
def test_bad_exponents_are_named(monomials, name):
    with pytest.raises(InvalidParameterError) as err:
        tmrac.Basis(monomials=monomials)
    assert str(err.value).startswith(name)


@pytest.mark.parametrize("value", [["a", 0], [1 + 2j, 0]])
def test_non_numeric_exponents_are_named(value):
    with pytest.raises(InvalidParameterError, match=r"basis\.monomials\[0\] powers"):
        tmrac.Basis(monomials=[(value, [0, 0])])


@pytest.mark.parametrize(
    "rbf, name",
    [
        (([[0.0, 0.0]], [0.0]), "basis.rbf"),
        (([[0.0, 0.0]], [-1.0]), "basis.rbf"),
        (([[0.0, 0.0]], [np.nan]), "basis.rbf"),
        (([[0.0, 0.0]], [np.inf]), "basis.rbf"),
        (([[0.0, 0.0], [1.0, 1.0]], [1.0]), "basis.rbf"),
        (([[0.0, np.nan]], [1.0]), "basis.rbf centers"),
        (([0.0, 0.0], [1.0]), "basis.rbf centers"),
        (([[0.0, 0.0]], 1.0), "basis.rbf sigmas"),
        ([1.0], "basis.rbf"),
    ],
)
def test_bad_rbf_is_named(rbf, name):
    with pytest.raises(InvalidParameterError) as err:
        tmrac.Basis(rbf=rbf)
    assert str(err.value).startswith(name)


def test_centres_of_the_wrong_width_are_named():
    # against the monomials' width
    with pytest.raises(InvalidParameterError, match=r"^basis\.rbf"):
        tmrac.Basis(monomials=[([1, 0], [0, 0])], rbf=([[0.0, 0.0, 0.0]], [1.0]))
    # against the model's order: controller and plant
    wide = tmrac.Basis(rbf=(np.zeros((2, 3)), [1.0, 1.0]))
    ref_model = tmrac.ReferenceModel(A=[[0, 1], [-4, -2]], B=[[0], [4]])
    with pytest.raises(InvalidParameterError, match=r"^basis: written for 3 states"):
        tmrac.StateFeedbackTMRAC(
            ref_model, dt=1e-3, gamma_i=1.0, tube=None, B=[[0], [1]], basis=wide
        )
    with pytest.raises(InvalidParameterError, match=r"^basis: written for 3 states"):
        tmrac.NonlinearPlant(A=np.zeros((2, 2)), B=[[0], [1]], basis=wide, W=[1.0, 1.0])
    # and when evaluated on states of another width
    with pytest.raises(InvalidParameterError, match=r"^basis\.rbf"):
        wide.evaluate([1.0, 2.0])


def test_a_basis_without_terms_is_refused():
    # As the docstring says: at construction, before it can reach a controller.
    with pytest.raises(InvalidParameterError, match=r"^basis: has no terms"):
        tmrac.Basis()
    with pytest.raises(InvalidParameterError, match=r"^basis: has no terms"):
        tmrac.Basis(constant=False, monomials=[], rbf=None)


def test_basis_type_checks():
    with pytest.raises(InvalidParameterError, match=r"^basis\.constant"):
        tmrac.Basis(constant=1)
    ref_model = tmrac.ReferenceModel(A=[[0, 1], [-4, -2]], B=[[0], [4]])
    with pytest.raises(InvalidParameterError, match=r"^basis"):
        tmrac.StateFeedbackTMRAC(
            ref_model, dt=1e-3, gamma_i=1.0, tube=None, B=[[0], [1]], basis="phi"
        )
    with pytest.raises(InvalidParameterError, match=r"^basis"):
        tmrac.NonlinearPlant(A=np.zeros((2, 2)), B=[[0], [1]], basis=[1, 2], W=[1.0])


def _plant_args(**kw):
    basis = tmrac.Basis(constant=True, monomials=[([1, 0], [0, 0])])
    args = dict(A=[[0, 1], [0, 0]], B=[[0], [3]], basis=basis, W=[0.1, 0.2], x0=[0.5, 0])
    args.update(kw)
    return args


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(W=[1.0, 2.0, 3.0]), "W"),
        (dict(W=[[1.0, 2.0]]), "W"),
        (dict(W=np.zeros((2, 2))), "W"),
        (dict(W=np.zeros((2, 1, 1))), "W"),
        (dict(W=[1.0, np.nan]), "W"),
        (dict(W=[1.0, np.inf]), "W"),
        (dict(W="ab"), "W"),
        (dict(x0=[1.0, 2.0, 3.0]), "x0"),
        (dict(x0=[np.nan, 0.0]), "x0"),
        (dict(A=[[0, np.inf], [0, 0]]), "A"),
        (dict(B=[[0], [3], [1]]), "B"),
        (dict(substeps=0), "substeps"),
        (dict(substeps=-3), "substeps"),
        (dict(substeps=1.5), "substeps"),
        (dict(substeps=True), "substeps"),
        (dict(W=None), "A"),
    ],
)
def test_bad_nonlinear_plant_is_named(kw, name):
    with pytest.raises(InvalidParameterError) as err:
        tmrac.NonlinearPlant(**_plant_args(**kw))
    assert str(err.value).startswith(name), str(err.value)


def test_bad_f_plant_construction_is_named():
    with pytest.raises(InvalidParameterError, match=r"^f"):
        tmrac.NonlinearPlant(f=3, x0=[0.0])
    with pytest.raises(InvalidParameterError, match=r"^x0"):
        tmrac.NonlinearPlant(f=lambda t, x, u: x)
    with pytest.raises(InvalidParameterError, match=r"^f"):
        tmrac.NonlinearPlant(A=[[0.0]], f=lambda t, x, u: x, x0=[0.0])


def _wing_rock_ctrl():
    basis = tmrac.Basis(constant=True, monomials=[([1, 0], [0, 0])])
    return tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=[[0, 1], [-4, -2]], B=[[0], [4]]),
        dt=1e-3,
        gamma_i=10.0,
        B=[[0], [1]],
        basis=basis,
        tube=(-0.3, 0.3),
    )


@pytest.mark.parametrize(
    "f",
    [
        lambda t, x, u: np.zeros(3),  # wrong length
        lambda t, x, u: np.zeros((2, 1)),  # wrong shape
        lambda t, x, u: 1.0,  # a number
        lambda t, x, u: None,
        lambda t, x, u: np.array([np.nan, 0.0]),  # NaN
        lambda t, x, u: np.array([0.0, np.inf]),  # inf
        lambda t, x, u: np.array([x[1], np.nan if t > 0.0105 else -x[0]]),  # NaN later
    ],
    ids=["length", "shape", "number", "None", "nan", "inf", "nan-later"],
)
def test_f_returning_the_wrong_shape_or_nan_is_named(f):
    plant = tmrac.NonlinearPlant(f=f, x0=[0.5, 0.0])
    with pytest.raises(InvalidParameterError, match=r"^f: must return 2 finite values"):
        tmrac.simulate(plant, _wing_rock_ctrl(), r=0.0, t_final=0.05)


def test_f_raising_propagates_its_own_error():
    def f(t, x, u):
        raise RuntimeError("model broke")

    with pytest.raises(RuntimeError, match="model broke"):
        tmrac.simulate(tmrac.NonlinearPlant(f=f, x0=[0.5, 0.0]), _wing_rock_ctrl(), 0.0, 0.01)


def test_f_as_a_list_is_fine():
    plant = tmrac.NonlinearPlant(f=lambda t, x, u: [x[1], -x[0] + 3 * u], x0=[0.5, 0.0])
    res = tmrac.simulate(plant, _wing_rock_ctrl(), r=0.0, t_final=0.05)
    assert np.all(np.isfinite(res.x))


def test_a_basis_that_overflows_stops_the_run_by_name():
    basis = tmrac.Basis(monomials=[([9, 0], [0, 0])])
    plant = tmrac.NonlinearPlant(A=[[0, 1], [0, 0]], B=[[0], [3]], basis=basis, W=[1e3], x0=[9, 0])
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=[[0, 1], [-4, -2]], B=[[0], [4]]),
        dt=1e-3,
        gamma_i=10.0,
        B=[[0], [1]],
        basis=basis,
        tube=(-0.3, 0.3),
    )
    with pytest.raises(tmrac.SimulationError, match=r"step \d+"):
        tmrac.simulate(plant, ctrl, r=0.0, t_final=1.0)
    # the plant's own step sees a non-finite phi: refused, the last good u returned
    u0 = ctrl.step([1.0, 0.0], 0.0)
    assert ctrl.status == tmrac.StepStatus.ok
    u = ctrl.step([1e40, 0.0], 0.0)
    assert ctrl.status != tmrac.StepStatus.ok and u == u0


def test_evaluate_refuses_bad_states_by_name():
    basis = tmrac.Basis(monomials=[([1, 0], [0, 0])])
    with pytest.raises(InvalidParameterError, match=r"^basis\.monomials"):
        basis.evaluate([1.0, 2.0, 3.0])
    with pytest.raises(InvalidParameterError, match=r"^x"):
        basis.evaluate("ab")


@pytest.mark.parametrize("exponent", [65, 2**31 + 1, 2**62])
def test_exponents_past_the_supported_range_are_refused(exponent):
    # Past int32 they would wrap; past 64 each evaluation costs that many products.
    with pytest.raises(InvalidParameterError, match=r"^basis\.monomials\[0\] powers"):
        tmrac.Basis(monomials=[([exponent, 0], [0, 0])])


def test_substeps_past_the_supported_range_are_refused():
    basis = tmrac.Basis(constant=True)
    with pytest.raises(InvalidParameterError, match=r"^substeps"):
        tmrac.NonlinearPlant(A=[[0.0]], B=[1.0], basis=basis, W=[0.1], substeps=2**40)


def test_a_python_control_nonlinear_system_is_a_plant():
    # issue #15: python-control NonlinearIOSystem plants are accepted as NonlinearPlant(f=...)
    # (the loop then runs in Python); the same closed loop as the compiled RK4 plant.
    ct = pytest.importorskip("control")
    A, B3 = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [3.0]])
    basis = tmrac.Basis(constant=True, monomials=[([1, 0], [0, 0]), ([0, 1], [1, 0])])
    W = np.array([0.3, -0.2, 0.1])

    def updfcn(t, x, u, params):
        return A @ x + B3 @ (np.atleast_1d(u) + W @ basis.evaluate(x))

    sys = ct.NonlinearIOSystem(updfcn, None, inputs=1, outputs=2, states=2)
    ref = tmrac.ReferenceModel(A=[[0, 1], [-4, -2]], B=[[0], [4]])

    def run(plant):
        ctrl = tmrac.StateFeedbackTMRAC(
            ref, dt=1e-3, tube=(-0.3, 0.3), gamma_i=10.0, gamma_p=0.5, B=[[0], [1]], basis=basis
        )
        return tmrac.simulate(plant, ctrl, r=1.0, t_final=0.5)

    by_control = run(sys)
    by_f = run(tmrac.NonlinearPlant(f=lambda t, x, u: updfcn(t, x, u, {}), x0=[0.0, 0.0]))
    compiled = run(tmrac.NonlinearPlant(A=A, B=B3, basis=basis, W=W))
    assert np.array_equal(by_control.u, by_f.u)
    assert np.max(np.abs(by_control.u - compiled.u)) < 1e-12 * np.max(np.abs(compiled.u))
    assert np.max(np.abs(compiled.u)) > 0.1  # the loop moved


def test_a_basis_and_what_holds_it_pickle_and_copy():
    """Controllers and plants with a basis pickle (Dask, processes) and deep-copy (one
    controller cloned per plant by simulate_many): the copy's basis is the same function."""
    import copy
    import pickle

    from tmrac.examples import WING_ROCK_MONOMIALS

    for basis in (
        tmrac.Basis(constant=True, monomials=WING_ROCK_MONOMIALS),
        tmrac.Basis(rbf=(CENTERS, [0.5, 1.0, 2.0])),
        tmrac.Basis(constant=True),
    ):
        for twin in (pickle.loads(pickle.dumps(basis)), copy.deepcopy(basis)):
            assert (twin.size, twin.states) == (basis.size, basis.states)
            x = np.linspace(-1.5, 1.5, 3 * (basis.states or 1)).reshape(3, -1)
            np.testing.assert_array_equal(twin.evaluate(x), basis.evaluate(x))
    basis = tmrac.Basis(constant=True, monomials=WING_ROCK_MONOMIALS)
    W = np.array([0.8, 0.2314, 0.6918, -0.6245, 0.0095, 0.0214]) / 3
    plant = tmrac.NonlinearPlant(A=[[0, 1], [0, 0]], B=[[0], [3]], basis=basis, W=W, x0=[0.5, 0])
    ref_model = tmrac.ReferenceModel(A=[[0, 1], [-4, -2]], B=[[0], [4]])
    ctrl = tmrac.StateFeedbackTMRAC(
        ref_model, dt=1e-3, tube=(-0.3, 0.3), B=[[0], [1]], basis=basis, gamma_i=10.0
    )
    run = tmrac.simulate(plant, ctrl, 1.0, 0.5)
    twin = pickle.loads(pickle.dumps((plant, ctrl)))
    np.testing.assert_array_equal(tmrac.simulate(*twin, 1.0, 0.5).u, run.u)
    batch = tmrac.simulate_many([plant, plant], ctrl, 1.0, 0.5)  # clones ctrl by deepcopy
    np.testing.assert_array_equal(batch.u[1], run.u)
