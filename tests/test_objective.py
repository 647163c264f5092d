"""SPEC §10's objectives, checked without the oracle: brute force, the amplitude bound, the
defaults bit for bit, bad objectives, persistence of u_prev, the setter, SPEC's numbers.

* Brute force: at random steps of closed loops (state feedback, also with sign -1, a moving
  band and parametrization 2; output feedback; two inputs) the controller's v, g (G), band,
  u_prev (its u of the step before), r and u_pref are read after the step, and J is evaluated
  on a fine grid of the admissible u_c (the band, intersected with the amplitude bound's set
  when that is not empty; the grid includes that set's ends): no grid point has a lower J than
  the controller's u_c, up to rounding (1e-9 (1 + |J|); a grid minimum is never below the true
  one). Where the bound's set is empty, u_c must be the band point of least |u|.
* The amplitude bound along whole runs: wherever its feasible set is non-empty (by more than
  1e-12 (1 + |u_c|) in u_c), |u| <= u_bound (1 + 1e-12); where it is empty, u_c is the paper's
  clamp(-v/g) (to 1e-15) and |u| > u_bound.
* Objective() (and the other forms of the defaults) is no objective, bit for bit, for state
  feedback, output feedback and several inputs.
* Bad objectives raise InvalidParameterError naming the field.
* pickle and get_state/set_state continue bit for bit with R_rate > 0: u_prev (the state's
  "u") is saved, and it matters; it is 0 after reset, and a refused sample leaves it.
* ctrl.objective = ... changes the later steps only; a bad one is refused and the old kept.
* simulate(u_pref=signal) is set_u_pref(signal[k]) before each step, bit for bit; a later run
  without u_pref uses the objective's own u_pref again.
* SPEC §10's measured numbers, on tmrac.
"""

import math
import pickle
import zlib

import numpy as np
import pytest
from mimo_reference import zoh as zoh_matrix

import tmrac
from tmrac import InvalidParameterError

H = 1e-3
EX1_REF = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
EX1_GAINS = dict(dt=H, gamma_i=9.0, gamma_p=0.6, Q=5.0)
EX2_REF = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
EX2_GAINS = dict(order=2, lam=[1.0, 2.0], dt=H, gamma_i=5.0, gamma_p=0.5)
EX3_A = np.array(
    [[0.0, 1.0, 0.0, 0.0], [1.0, -0.2, 0.5, 0.0], [0.0, 0.0, 0.0, 1.0], [0.5, 0.0, -2.0, -0.1]]
)
EX3_B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
EX3_AR = np.array(
    [[0.0, 1.0, 0.0, 0.0], [-4.0, -3.2, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -4.0, -3.2]]
)
EX3_PLANT_B = EX3_B @ np.diag([0.6, 0.8])
EX3_GAINS = dict(dt=H, gamma_i=10.0, gamma_p=1.0, Q=1.0, B=EX3_B)


def ex1_ctrl(objective=None, tube=(-1.0, 1.0), **kw):
    return tmrac.StateFeedbackTMRAC(EX1_REF, tube=tube, objective=objective, **EX1_GAINS, **kw)


def ex2_ctrl(objective=None, **kw):
    return tmrac.OutputFeedbackTMRAC(
        EX2_REF, tube=(-1.0, 1.0), objective=objective, **EX2_GAINS, **kw
    )


def ex3_ctrl(objective=None, **kw):
    return tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=EX3_AR, B=4.0 * EX3_B),
        tube=(-0.5, 0.5),
        objective=objective,
        **EX3_GAINS,
        **kw,
    )


def ex3_r(k):
    return np.array([1.0, -1.0]) if k < 1500 else np.array([-1.0, 0.5])


class Plant:
    """x_{k+1} = Φ x_k + Γ u_k (exact ZOH by SciPy); output c x for output feedback."""

    def __init__(self, A, B, c=None):
        self.Phi, self.Gam = zoh_matrix(A, B, H)
        self.x = np.zeros(self.Phi.shape[0])
        self.c = None if c is None else np.asarray(c, float)

    def measure(self):
        return self.x.copy() if self.c is None else float(self.c @ self.x)

    def advance(self, u):
        self.x = self.Phi @ self.x + self.Gam @ np.atleast_1d(u)


def ex1_plant(b=0.5):
    return Plant([[1.0]], [b])


def ex2_plant():
    p = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])
    return Plant(p.A, p.b, p.c)


def ex3_plant():
    return Plant(EX3_A, EX3_PLANT_B)


def weights(obj, m):
    def sq(w):
        w = np.asarray(w, float)
        return w * np.eye(m) if w.ndim == 0 else w

    return sq(obj.R), sq(obj.R_rate), sq(obj.W)


def preferred(obj, r, lo, hi, u_pref_k):
    if obj.nearest_zero:
        return np.clip(-np.asarray(r, float), lo, hi)
    if u_pref_k is not None:
        return np.asarray(u_pref_k, float)
    return np.asarray(obj.u_pref, float)


# ---- brute force ---------------------------------------------------------------------------


def brute_force_scalar(obj, v, g, u_prev, pref, lo, hi, uc, n=20001):
    """Asserts that no admissible u_c on a fine grid beats uc; returns the kind of step."""
    R, Rd, W = (float(w[0, 0]) for w in weights(obj, 1))
    assert lo <= uc <= hi, (uc, lo, hi)
    grid = np.linspace(lo, hi, n)
    b = obj.u_bound
    if math.isfinite(b):
        ends = sorted(((-b - v) / g, (b - v) / g))
        grid = np.concatenate([grid, np.clip(ends, lo, hi)])
        feasible = np.abs(v + g * grid) <= b
    else:
        feasible = np.ones(grid.shape, bool)
    u_grid = v + g * grid
    u = v + g * uc
    if not feasible.any():  # the band point of least |u|
        assert abs(u) <= np.abs(u_grid).min() + 1e-12 * (1 + abs(v))
        return "infeasible"
    assert abs(u) <= b * (1 + 1e-12)
    Jg = R * u_grid**2 + Rd * (u_grid - u_prev) ** 2 + W * (grid - pref) ** 2
    Jz = R * u**2 + Rd * (u - u_prev) ** 2 + W * (uc - pref) ** 2
    assert Jz <= Jg[feasible].min() + 1e-9 * (1 + abs(Jz)), (Jz, Jg[feasible].min())
    if math.isfinite(b) and abs(abs(u) - b) <= 1e-9 * b:
        return "on the bound"
    return "interior" if lo < uc < hi else "band edge"


SCALAR_RUNS = {
    "state feedback, everything, moving band": dict(
        kind="sf",
        objective=dict(R=2.0, R_rate=100.0, W=5.0, u_pref="nearest_zero", u_bound=2.5),
    ),
    "state feedback, sign -1": dict(
        kind="sf",
        b=-0.5,
        kw=dict(sign=-1),
        objective=dict(R_rate=30.0, W=10.0, u_pref=-0.4, u_bound=3.0),
    ),
    "state feedback, parametrization 2": dict(
        kind="sf",
        kw=dict(parametrization=2),
        objective=dict(R=0.5, R_rate=50.0, W=3.0, u_pref=0.2, u_bound=2.0),
    ),
    "state feedback, per-step u_pref": dict(kind="sf", objective=dict(W=10.0), u_pref=True),
    "output feedback, W = 30, nearest zero, bound": dict(
        kind="of", objective=dict(W=30.0, u_pref="nearest_zero", u_bound=3.0)
    ),
    "output feedback, everything": dict(
        kind="of", objective=dict(R=0.5, R_rate=20.0, W=8.0, u_pref=0.25, u_bound=6.0)
    ),
}


def ex1_band(k):
    t = k * H
    return -1.0 - 0.5 * math.sin(1.3 * t), 0.5 + 0.8 * math.cos(0.7 * t)


@pytest.mark.parametrize("name", list(SCALAR_RUNS))
def test_brute_force_single_input(name):
    case = SCALAR_RUNS[name]
    obj = tmrac.Objective(**case["objective"])
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    sf = case["kind"] == "sf"
    N = 5000
    check = set(rng.choice(N, 300, replace=False).tolist())
    if sf:
        ctrl = ex1_ctrl(obj, **case.get("kw", {}))
        plant = ex1_plant(case.get("b", 0.5))
    else:
        ctrl, plant = ex2_ctrl(obj), ex2_plant()
    moving = name.endswith("moving band")
    kinds = {}
    for k in range(N):
        t = k * H
        r = 3.0 * np.sign(math.sin(0.8 * t)) + 0.5 * math.sin(3.0 * t) if sf else -2.0
        lo, hi = ex1_band(k) if moving else (-1.0, 1.0)
        if moving:
            ctrl.tube = (lo, hi)
        pref_k = None
        if case.get("u_pref"):
            pref_k = 0.9 * math.sin(2.0 * t)
            ctrl.set_u_pref(pref_k)  # raises if refused
        u_prev = ctrl.u
        u = ctrl.step(plant.measure(), r)
        assert ctrl.ok
        if k in check:
            g = 1.0 + ctrl.theta_c if ctrl.parametrization == 1 else 1.0
            pref = float(preferred(obj, r, lo, hi, pref_k))
            kind = brute_force_scalar(obj, ctrl.v, g, u_prev, pref, lo, hi, ctrl.uc)
            kinds[kind] = kinds.get(kind, 0) + 1
        plant.advance(u)
    # the checked steps cover the cases of the minimiser
    assert kinds.get("interior", 0) >= 10, kinds
    if math.isfinite(obj.u_bound):
        assert kinds.get("on the bound", 0) >= 3 and kinds.get("infeasible", 0) >= 3, kinds


def test_brute_force_two_inputs():
    R = np.array([[2.0, 0.3], [0.3, 1.0]])
    obj = tmrac.Objective(
        R=R,
        R_rate=np.array([[50.0, 10.0], [10.0, 30.0]]),
        W=np.array([[5.0, 1.0], [1.0, 2.0]]),
        u_pref="nearest_zero",
    )
    ctrl, plant = ex3_ctrl(obj), ex3_plant()
    Rr, Rd, W = weights(obj, 2)
    gx = np.linspace(-0.5, 0.5, 401)
    Z = np.stack(np.meshgrid(gx, gx, indexing="ij"), -1).reshape(-1, 2)
    rng = np.random.default_rng(3)
    check = set(rng.choice(3000, 40, replace=False).tolist())
    interior = 0
    for k in range(3000):
        r = ex3_r(k)
        u_prev = np.array(ctrl.u)
        u = ctrl.step(plant.measure(), r)
        assert ctrl.ok
        if k in check:
            uc, v = np.asarray(ctrl.uc), np.asarray(ctrl.v)
            G = (np.eye(2) + np.asarray(ctrl.theta_c)).T
            pref = np.clip(-r, -0.5, 0.5)
            assert np.all(np.abs(uc) <= 0.5)

            def J(Zs):
                U = v + Zs @ G.T
                return (
                    np.einsum("ki,ij,kj->k", U, Rr, U)
                    + np.einsum("ki,ij,kj->k", U - u_prev, Rd, U - u_prev)
                    + np.einsum("ki,ij,kj->k", Zs - pref, W, Zs - pref)
                )

            Jz = J(uc[None])[0]
            assert Jz <= J(Z).min() + 1e-9 * (1 + abs(Jz))
            interior += int(np.any(np.abs(uc) < 0.5))
        plant.advance(u)
    assert interior >= 10


# ---- the amplitude bound along runs --------------------------------------------------------

BOUND_RUNS = {
    "Example 1, W = 10, nearest zero, bound 3": ("sf", dict(W=10.0, u_pref="nearest_zero"), {}),
    "Example 1, R_rate, W, bound 3, parametrization 2": (
        "sf",
        dict(R_rate=50.0, W=5.0, u_pref=0.5),
        dict(parametrization=2),
    ),
    "Example 2, W = 30, nearest zero, bound 3": ("of", dict(W=30.0, u_pref="nearest_zero"), {}),
}


@pytest.mark.parametrize("name", list(BOUND_RUNS))
def test_amplitude_bound_holds_whenever_feasible(name):
    kind, spec, kw = BOUND_RUNS[name]
    b = 3.0
    obj = tmrac.Objective(u_bound=b, **spec)
    ctrl, plant = (
        (ex1_ctrl(obj, **kw), ex1_plant()) if kind == "sf" else (ex2_ctrl(obj), ex2_plant())
    )
    held = infeasible = ambiguous = on_bound = 0
    for k in range(10000):
        r = 3.0 if kind == "sf" else -2.0
        u = ctrl.step(plant.measure(), r)
        assert ctrl.ok
        v, uc = ctrl.v, ctrl.uc
        g = 1.0 + ctrl.theta_c if ctrl.parametrization == 1 else 1.0
        a, c = sorted(((-b - v) / g, (b - v) / g))
        a, c = max(a, -1.0), min(c, 1.0)
        margin = 1e-12 * (1.0 + abs(uc))
        if a <= c - margin:
            assert abs(u) <= b * (1 + 1e-12), (k, u)
            held += 1
            on_bound += abs(abs(u) - b) <= 1e-9
        elif a > c + margin:
            clamp = min(max(-v * (1.0 / g), -1.0), 1.0)
            assert abs(uc - clamp) <= 1e-15 and abs(u) > b, (k, uc, clamp, u)
            infeasible += 1
        else:
            ambiguous += 1
        plant.advance(u)
    assert held > 1000 and on_bound > 20 and infeasible > 20, (held, on_bound, infeasible)
    assert ambiguous <= 2


# ---- the defaults are no objective, bit for bit ---------------------------------------------


def bits(a):
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    return a.view(np.uint64)


def assert_bitwise_equal_results(a, b, what):
    names = [n for n in dir(a) if not n.startswith("_")]
    compared = 0
    for name in names:
        x, y = getattr(a, name, None), getattr(b, name, None)
        if isinstance(x, np.ndarray) and x.dtype.kind == "f":
            assert x.shape == np.shape(y), f"{what}: {name}"
            assert np.array_equal(bits(x), bits(y)), f"{what}: {name} differs"
            compared += 1
    assert compared >= 8, f"{what}: only {compared} signals compared"


def assert_same_state(s, t, what):
    assert s.keys() == t.keys()
    for key in s:
        if isinstance(s[key], str) or isinstance(s[key], int) or s[key] is None:
            assert s[key] == t[key], f"{what}: {key}"
        else:
            assert np.array_equal(bits(s[key]), bits(t[key])), f"{what}: state {key}"


DEFAULT_FORMS = [
    tmrac.Objective(),
    tmrac.Objective(R=1.0, R_rate=0.0, W=0.0, u_pref=0.0, u_bound=np.inf),
]
SISO_DEFAULT_FORMS = DEFAULT_FORMS + [
    tmrac.Objective(R=3.0),  # one input, R_rate = W = 0: R drops out of the clamp
    tmrac.Objective(u_pref=0.7),  # W = 0: u_pref unused
    tmrac.Objective(R=np.array([[1.0]]), W=np.zeros((1, 1))),
]


@pytest.mark.parametrize(
    "config",
    [
        dict(),
        dict(parametrization=2),
        dict(u_max=4.0),
        dict(u_max=4.0, hedge=False, sigma=0.1, dead_zone=1e-3),
        dict(moving=True),
    ],
    ids=["plain", "parametrization 2", "u_max hedged", "u_max, robust", "moving band, d"],
)
def test_objective_default_is_no_objective_bitwise_state_feedback(config):
    config = dict(config)
    moving = config.pop("moving", False)
    t = np.arange(6000) * H
    sim = dict(r=3.0 * np.sign(np.sin(0.8 * t)) + 0.5 * np.sin(3.0 * t), t_final=6.0)
    if moving:
        sim.update(tube=(-1.0 - 0.5 * np.sin(1.3 * t), 0.5 + 0.8 * np.cos(0.7 * t)))
        sim.update(d=0.3 * np.sin(5.0 * t))
    plant = tmrac.LinearPlant(A=[[1.0]], b=[0.5])
    base_ctrl = ex1_ctrl(**config)
    base = tmrac.simulate(plant, base_ctrl, **sim)
    for obj in SISO_DEFAULT_FORMS:
        ctrl = ex1_ctrl(obj, **config)
        assert_bitwise_equal_results(tmrac.simulate(plant, ctrl, **sim), base, repr(obj))
        assert_same_state(ctrl.get_state(), base_ctrl.get_state(), repr(obj))
    # set after construction, too
    ctrl = ex1_ctrl(tmrac.Objective(W=10.0, u_pref="nearest_zero"), **config)
    ctrl.objective = tmrac.Objective()
    assert_bitwise_equal_results(tmrac.simulate(plant, ctrl, **sim), base, "set to Objective()")


@pytest.mark.parametrize("config", [dict(), dict(parametrization=2), dict(u_max=9.0)])
def test_objective_default_is_no_objective_bitwise_output_feedback(config):
    plant = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])
    base = tmrac.simulate(plant, ex2_ctrl(**config), r=-2.0, t_final=6.0)
    for obj in SISO_DEFAULT_FORMS:
        res = tmrac.simulate(plant, ex2_ctrl(obj, **config), r=-2.0, t_final=6.0)
        assert_bitwise_equal_results(res, base, repr(obj))


MIMO_DEFAULT_FORMS = DEFAULT_FORMS + [
    tmrac.Objective(R=np.eye(2)),
    tmrac.Objective(R_rate=np.zeros((2, 2)), W=np.zeros((2, 2)), u_pref=[0.3, -0.2]),
]


@pytest.mark.parametrize("config", [dict(), dict(parametrization=2), dict(u_max=[3.0, 2.0])])
def test_objective_default_is_no_objective_bitwise_two_inputs(config):
    plant = tmrac.LinearPlant(A=EX3_A, B=EX3_PLANT_B)
    t = np.arange(3000) * H
    r = np.where((t < 1.5)[:, None], [1.0, -1.0], [-1.0, 0.5])
    base = tmrac.simulate(plant, ex3_ctrl(**config), r=r, t_final=3.0)
    for obj in MIMO_DEFAULT_FORMS:
        res = tmrac.simulate(plant, ex3_ctrl(obj, **config), r=r, t_final=3.0)
        assert_bitwise_equal_results(res, base, repr(obj))


def test_objective_default_is_no_objective_bitwise_one_input_mimo_form():
    """B other than b_r makes the MIMO controller with m = 1 (SPEC §10's scalar form)."""
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    plant = tmrac.LinearPlant(A=[[1.0]], b=[0.5])
    kw = dict(tube=(-1.0, 1.0), B=[[1.0]], **EX1_GAINS)
    base_ctrl = tmrac.StateFeedbackTMRAC(ref, **kw)
    assert isinstance(base_ctrl, tmrac.MimoStateFeedbackTMRAC)
    base = tmrac.simulate(plant, base_ctrl, r=3.0, t_final=4.0)
    for obj in DEFAULT_FORMS + [tmrac.Objective(R=3.0)]:
        res = tmrac.simulate(
            plant, tmrac.StateFeedbackTMRAC(ref, objective=obj, **kw), r=3.0, t_final=4.0
        )
        assert_bitwise_equal_results(res, base, repr(obj))


# ---- bad objectives: errors that name the field --------------------------------------------

BAD = [
    (dict(R=0.0), "objective.R"),
    (dict(R=-1.0), "objective.R"),
    (dict(R=np.nan), "objective.R"),
    (dict(R=[[1.0, 0.2], [0.1, 1.0]]), "objective.R"),  # not symmetric
    (dict(R=[[1.0, 0.0], [0.0, -1.0]]), "objective.R"),
    (dict(R=[1.0, 2.0]), "objective.R"),  # not square
    (dict(R_rate=-0.1), "objective.R_rate"),
    (dict(R_rate=np.inf), "objective.R_rate"),
    (dict(R_rate=[[0.0, 1.0], [1.0, 0.0]]), "objective.R_rate"),  # indefinite
    (dict(R_rate=[[1.0, 0.5], [0.0, 1.0]]), "objective.R_rate"),  # not symmetric
    (dict(W=-1.0), "objective.W"),
    (dict(W=[[1.0, 0.0], [0.0, -1e-3]]), "objective.W"),
    (dict(W=[[1.0, 0.3], [-0.3, 1.0]]), "objective.W"),  # not symmetric
    (dict(W="large"), "objective.W"),
    (dict(u_bound=0.0), "objective.u_bound"),
    (dict(u_bound=-2.0), "objective.u_bound"),
    (dict(u_bound=np.nan), "objective.u_bound"),
    (dict(u_pref="nearest"), "objective.u_pref"),  # an unknown rule
    (dict(u_pref="NEAREST_ZERO"), "objective.u_pref"),
    (dict(u_pref=np.nan), "objective.u_pref"),
    (dict(u_pref=[[0.1]]), "objective.u_pref"),
]


@pytest.mark.parametrize("kwargs,field", BAD, ids=[f"{f}={k}" for k, f in BAD])
def test_bad_objective_names_the_field(kwargs, field):
    with pytest.raises(InvalidParameterError) as info:
        tmrac.Objective(**kwargs)
    assert info.value.parameter == field, str(info.value)
    assert str(info.value).startswith(field)


def test_bad_objective_for_a_controller_names_the_field():
    def field(fn):
        with pytest.raises(InvalidParameterError) as info:
            fn()
        return info.value.parameter

    outside = tmrac.Objective(W=1.0, u_pref=1.5)
    assert field(lambda: ex1_ctrl(outside)) == "objective.u_pref"
    assert field(lambda: ex1_ctrl(tmrac.Objective(W=1.0, u_pref=0.0), tube=(0.2, 1.0))) == (
        "objective.u_pref"
    )
    assert field(lambda: ex2_ctrl(outside)) == "objective.u_pref"
    assert field(lambda: ex3_ctrl(tmrac.Objective(W=1.0, u_pref=[0.1, 0.6]))) == "objective.u_pref"
    assert field(lambda: ex3_ctrl(tmrac.Objective(W=np.eye(2), u_pref=[0.1, 0.2, 0.3]))) == (
        "objective"
    )
    assert field(lambda: ex3_ctrl(tmrac.Objective(W=1.0, u_pref=[0.1, 0.2, 0.3]))) == (
        "objective.u_pref"
    )
    assert field(lambda: ex3_ctrl(tmrac.Objective(W=np.eye(3)))) == "objective.W"
    assert field(lambda: ex3_ctrl(tmrac.Objective(R_rate=np.eye(3)))) == "objective.R_rate"
    assert field(lambda: ex3_ctrl(tmrac.Objective(R=np.eye(3)))) == "objective.R"
    assert field(lambda: ex3_ctrl(tmrac.Objective(u_bound=2.0))) == "objective.u_bound"
    assert field(lambda: ex1_ctrl(tmrac.Objective(R=np.eye(2)))) == "objective.R"
    assert field(lambda: ex1_ctrl(tmrac.Objective(W=np.eye(2)))) == "objective.W"
    assert field(lambda: ex2_ctrl(tmrac.Objective(u_pref=[0.1, 0.2], W=1.0))) == (
        "objective.u_pref"
    )
    assert field(lambda: ex1_ctrl("W=10")) == "objective"
    with pytest.raises(TypeError):
        ex1_ctrl({"W": 10.0})
    # W = 0: u_pref does not matter, so it is not checked against the band
    ex1_ctrl(tmrac.Objective(u_pref=5.0))
    # nearest zero: no fixed point to check
    ex1_ctrl(tmrac.Objective(W=1.0, u_pref="nearest_zero"), tube=(0.2, 1.0))


def test_bad_per_step_u_pref_names_it():
    ctrl = ex1_ctrl(tmrac.Objective(W=1.0))
    plant = tmrac.LinearPlant(A=[[1.0]], b=[0.5])
    for bad in (2.0, np.r_[np.zeros(5), -1.5, np.zeros(4)], np.nan):
        with pytest.raises(InvalidParameterError) as info:
            tmrac.simulate(plant, ctrl, r=3.0, t_final=0.01, u_pref=bad)
        assert info.value.parameter == "u_pref"
    # set_u_pref refuses, by name, a point outside the band or of another type, and one that
    # would not act (W = 0, classical), as simulate does; the old point stays
    a, b = ex1_ctrl(tmrac.Objective(W=10.0)), ex1_ctrl(tmrac.Objective(W=10.0))
    a.set_u_pref(0.5), b.set_u_pref(0.5)
    for bad, why in (
        (1.5, r"1.5 lies outside the band \[-1, 1\]"),
        (np.nan, "nan lies outside the band"),
        (True, "expected a real number, got bool"),
        ("0.5", "expected a real number, got str"),
    ):
        with pytest.raises(InvalidParameterError, match=rf"^u_pref: {why}"):
            a.set_u_pref(bad)
    for inert in (ex1_ctrl(tmrac.Objective()), ex1_ctrl(None, tube=None)):
        with pytest.raises(
            InvalidParameterError,
            match=r"^u_pref: (the controller's objective has W = 0|a classical)",
        ):
            inert.set_u_pref(0.5)
    x = np.array([0.1])
    assert a.step(x, 3.0) == b.step(x, 3.0) and a.uc == b.uc
    fresh = ex1_ctrl(tmrac.Objective(W=10.0))
    fresh.step(x, 3.0)
    assert a.uc != fresh.uc


# ---- persistence: u_prev is part of the saved state ------------------------------------------


def run_steps(ctrl, plant, k0, k1, r):
    out = []
    for k in range(k0, k1):
        u = ctrl.step(plant.measure(), r(k))
        assert ctrl.ok
        out.append(np.copy(u))
        plant.advance(u)
    return np.array(out)


def copy_plant(p):
    q = Plant.__new__(Plant)
    q.__dict__.update(p.__dict__)
    q.x = p.x.copy()
    return q


PERSISTENCE = {
    "state feedback": (
        lambda: ex1_ctrl(tmrac.Objective(R_rate=100.0, W=10.0, u_pref="nearest_zero")),
        ex1_plant,
        lambda k: 3.0 * np.sign(math.sin(0.8 * k * H)),
    ),
    "output feedback": (
        lambda: ex2_ctrl(tmrac.Objective(R_rate=100.0, W=30.0, u_pref=0.3, u_bound=5.0)),
        ex2_plant,
        lambda k: -2.0,
    ),
    "two inputs": (
        lambda: ex3_ctrl(
            tmrac.Objective(
                R_rate=np.array([[50.0, 10.0], [10.0, 30.0]]),
                W=np.diag([5.0, 2.0]),
                u_pref=[0.2, -0.1],
            )
        ),
        ex3_plant,
        ex3_r,
    ),
}


@pytest.mark.parametrize("name", list(PERSISTENCE))
def test_pickle_and_state_continue_bitwise_with_rate_weight(name):
    make, make_plant, r = PERSISTENCE[name]
    k0, k1 = 1200, 2500
    whole, plant = make(), make_plant()
    ref = run_steps(whole, plant, 0, k1, r)

    ctrl, plant = make(), make_plant()
    run_steps(ctrl, plant, 0, k0, r)
    state = ctrl.get_state()
    assert np.array_equal(bits(state["u"]), bits(ref[k0 - 1])), "the saved u is the last u"
    clone = pickle.loads(pickle.dumps(ctrl))
    restored = make()
    restored.set_state(state)
    p1, p2, p3 = copy_plant(plant), copy_plant(plant), copy_plant(plant)
    for c, p in ((ctrl, p1), (clone, p2), (restored, p3)):
        rest = run_steps(c, p, k0, k1, r)
        assert np.array_equal(bits(rest), bits(ref[k0:])), name
    # u_prev matters: the same state with u = 0 continues differently
    forgetful = make()
    forgetful.set_state(dict(state, u=np.zeros_like(state["u"]) if np.ndim(state["u"]) else 0.0))
    other = run_steps(forgetful, copy_plant(plant), k0, k0 + 1, r)
    assert np.abs(other[0] - ref[k0]).max() > 1e-6


@pytest.mark.parametrize("name", list(PERSISTENCE))
def test_u_prev_is_zero_after_reset_and_kept_over_a_refused_sample(name):
    make, make_plant, r = PERSISTENCE[name]
    used, plant = make(), make_plant()
    run_steps(used, plant, 0, 700, r)
    used.reset()
    assert not np.any(np.asarray(used.get_state()["u"]))
    fresh, p1, p2 = make(), make_plant(), make_plant()
    a = run_steps(used, p1, 0, 300, r)
    assert np.array_equal(bits(a), bits(run_steps(fresh, p2, 0, 300, r)))
    # a refused sample (non-finite measurement) leaves u_prev, and everything else, as it was
    bad = np.full_like(np.atleast_1d(p1.measure()), np.nan)
    used.step(bad if np.ndim(p1.measure()) else float("nan"), r(300))
    assert not used.ok
    twin = fresh
    a, b = run_steps(used, p1, 300, 900, r), run_steps(twin, p2, 300, 900, r)
    assert np.array_equal(bits(a), bits(b))


# ---- ctrl.objective: settable between steps -------------------------------------------------

SETTER = {
    "state feedback": (ex1_ctrl, ex1_plant, lambda k: 3.0, tmrac.Objective(W=10.0, u_pref=-0.5)),
    "output feedback": (
        ex2_ctrl,
        ex2_plant,
        lambda k: -2.0,
        tmrac.Objective(R_rate=50.0, W=30.0, u_pref="nearest_zero"),
    ),
    "two inputs": (
        ex3_ctrl,
        ex3_plant,
        ex3_r,
        tmrac.Objective(R_rate=20.0, W=np.diag([5.0, 2.0]), u_pref=[0.2, -0.1]),
    ),
}


@pytest.mark.parametrize("name", list(SETTER))
def test_objective_setter_changes_later_steps(name):
    make, make_plant, r, new = SETTER[name]
    k0, k1 = 1000, 2000
    default = run_steps(make(), make_plant(), 0, k1, r)
    ctrl, plant = make(), make_plant()
    before = run_steps(ctrl, plant, 0, k0, r)
    assert np.array_equal(bits(before), bits(default[:k0]))
    state, plant_then = ctrl.get_state(), copy_plant(plant)
    ctrl.objective = new
    assert ctrl.objective is new
    after = run_steps(ctrl, plant, k0, k1, r)
    assert np.abs(after - default[k0:]).max() > 1e-3, "the new objective changed nothing"
    # exactly a controller built with the new objective, continuing from the same state
    built = make(new)
    built.set_state(state)
    assert np.array_equal(bits(run_steps(built, plant_then, k0, k1, r)), bits(after))


BAD_SETTINGS = {
    "state feedback": (ex1_ctrl, [(tmrac.Objective(W=1.0, u_pref=2.0), "objective.u_pref")]),
    "output feedback": (ex2_ctrl, [(tmrac.Objective(W=1.0, u_pref=-1.5), "objective.u_pref")]),
    "two inputs": (
        ex3_ctrl,
        [
            (tmrac.Objective(W=1.0, u_pref=[0.0, 0.7]), "objective.u_pref"),
            (tmrac.Objective(R=2.0), "objective.R"),  # R is fixed at construction here
            (tmrac.Objective(u_bound=1.0), "objective.u_bound"),
            (tmrac.Objective(W=np.eye(3)), "objective.W"),
        ],
    ),
}


@pytest.mark.parametrize("name", list(BAD_SETTINGS))
def test_objective_setter_refuses_a_bad_one_and_keeps_the_old(name):
    make, bad = BAD_SETTINGS[name]
    _, make_plant, r, _ = SETTER[name]
    old = SETTER[name][3]
    ctrl, twin = make(old), make(old)
    p1, p2 = make_plant(), make_plant()
    a = run_steps(ctrl, p1, 0, 500, r)
    b = run_steps(twin, p2, 0, 500, r)
    for value, field in bad + [("W=1", "objective")]:
        with pytest.raises(InvalidParameterError) as info:
            ctrl.objective = value
        assert info.value.parameter == field, str(info.value)
        assert ctrl.objective is old
    a = run_steps(ctrl, p1, 500, 1500, r)
    b = run_steps(twin, p2, 500, 1500, r)
    assert np.array_equal(bits(a), bits(b))


def test_setter_checks_u_pref_against_the_current_band():
    ctrl = ex1_ctrl(tmrac.Objective())
    ctrl.tube = (0.2, 0.8)
    with pytest.raises(InvalidParameterError) as info:
        ctrl.objective = tmrac.Objective(W=1.0, u_pref=0.0)
    assert info.value.parameter == "objective.u_pref"
    ctrl.objective = tmrac.Objective(W=1.0, u_pref=0.5)


def test_per_step_u_pref_of_simulate_is_set_u_pref_before_each_step():
    """simulate(u_pref=signal) is ctrl.set_u_pref(signal[k]) before step k, bit for bit (the
    controller replayed on the recorded states)."""
    t = np.arange(4000) * H
    pref = 0.8 * np.sin(2.0 * t)
    for make, plant, r in (
        (
            lambda: ex1_ctrl(tmrac.Objective(W=10.0, R_rate=5.0)),
            tmrac.LinearPlant(A=[[1.0]], b=[0.5]),
            3.0,
        ),
        (
            lambda: ex2_ctrl(tmrac.Objective(W=30.0)),
            tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0]),
            -2.0,
        ),
    ):
        res = tmrac.simulate(plant, make(), r=r, t_final=4.0, u_pref=pref)
        ctrl = make()
        meas = np.asarray(res.x)[:, 0] if isinstance(ctrl, tmrac.StateFeedbackTMRAC) else res.y
        for k in range(len(t)):
            ctrl.set_u_pref(pref[k])
            x = np.array([meas[k]]) if isinstance(ctrl, tmrac.StateFeedbackTMRAC) else meas[k]
            u = ctrl.step(x, r)
            assert np.array_equal(bits(u), bits(res.u[k])), k
    # two inputs
    pref2 = np.stack([0.3 * np.sin(2.0 * t[:3000]), 0.4 * np.cos(3.0 * t[:3000])], 1)
    r2 = np.array([ex3_r(k) for k in range(3000)])
    obj = tmrac.Objective(W=np.diag([5.0, 2.0]))
    plant = tmrac.LinearPlant(A=EX3_A, B=EX3_PLANT_B)
    res = tmrac.simulate(plant, ex3_ctrl(obj), r=r2, t_final=3.0, u_pref=pref2)
    ctrl = ex3_ctrl(obj)
    for k in range(3000):
        ctrl.set_u_pref(pref2[k])
        u = ctrl.step(np.asarray(res.x)[k], r2[k])
        assert np.array_equal(bits(u), bits(np.asarray(res.u)[k])), k


LEAK = {
    "state feedback": (
        lambda: ex1_ctrl(tmrac.Objective(W=10.0, u_pref=0.0)),
        tmrac.LinearPlant(A=[[1.0]], b=[0.5]),
        3.0,
        0.5,
    ),
    "output feedback": (
        lambda: ex2_ctrl(tmrac.Objective(W=30.0, u_pref=0.0)),
        tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0]),
        -2.0,
        0.5,
    ),
    "two inputs": (
        lambda: ex3_ctrl(tmrac.Objective(W=np.diag([5.0, 2.0]), u_pref=[0.0, 0.0])),
        tmrac.LinearPlant(A=EX3_A, B=EX3_PLANT_B),
        [1.0, -1.0],
        [0.3, 0.3],
    ),
}


@pytest.mark.parametrize("name", list(LEAK))
def test_a_run_with_per_step_u_pref_leaves_the_objective_u_pref_for_later_runs(name):
    """simulate's u_pref is for that run ("default: the objective's own u_pref"): a later
    run without one uses the objective's u_pref again, as simulate restores the band."""
    make, plant, r, pref = LEAK[name]
    ctrl = make()
    first = tmrac.simulate(plant, ctrl, r=r, t_final=1.0)
    tmrac.simulate(plant, ctrl, r=r, t_final=1.0, u_pref=pref)
    again = tmrac.simulate(plant, ctrl, r=r, t_final=1.0)
    assert np.array_equal(bits(again.u), bits(first.u))


# ---- SPEC §10's measured numbers -------------------------------------------------------------


def test_spec_numbers_example1():
    """Example 1, r = 3, 10 s: W = 10 with the nearest-zero rule gives peak |u| 5.58 and
    ∫u² 39.6, against the paper's objective 5.51 and 99.5."""
    plant = tmrac.LinearPlant(A=[[1.0]], b=[0.5])
    obj = tmrac.Objective(W=10.0, u_pref="nearest_zero")
    res = tmrac.simulate(plant, ex1_ctrl(obj), r=3.0, t_final=10.0)
    paper = tmrac.simulate(plant, ex1_ctrl(), r=3.0, t_final=10.0)
    u, up = np.asarray(res.u), np.asarray(paper.u)
    assert round(float(np.abs(u).max()), 2) == 5.58
    assert round(float(np.sum(u**2) * H), 1) == 39.6
    assert round(res.effort(), 1) == 39.6
    assert round(float(np.abs(up).max()), 2) == 5.51
    assert round(float(np.sum(up**2) * H), 1) == 99.5


def test_spec_numbers_example2():
    """Example 2, 10 s: W = 30 (nearest zero) gives peak 3.78 and ∫u² 115, against 10.0 and
    736."""
    plant = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])
    obj = tmrac.Objective(W=30.0, u_pref="nearest_zero")
    res = tmrac.simulate(plant, ex2_ctrl(obj), r=-2.0, t_final=10.0)
    paper = tmrac.simulate(plant, ex2_ctrl(), r=-2.0, t_final=10.0)
    u, up = np.asarray(res.u), np.asarray(paper.u)
    assert round(float(np.abs(u).max()), 2) == 3.78
    assert round(float(np.sum(u**2) * H)) == 115
    assert round(float(np.abs(up).max()), 1) == 10.0
    assert round(float(np.sum(up**2) * H)) == 736


def test_options_that_could_not_act_are_refused():
    """An objective on a classical controller, or a u_pref for an objective without W,
    would be ignored without a word: both are named errors instead."""
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    gains = dict(dt=1e-3, gamma_i=9.0, gamma_p=0.6, Q=5.0)
    with pytest.raises(tmrac.InvalidParameterError, match="^objective: a classical controller"):
        tmrac.StateFeedbackTMRAC(ref, tube=None, objective=tmrac.Objective(W=30.0), **gains)
    classical = tmrac.StateFeedbackTMRAC(ref, tube=None, objective=tmrac.Objective(), **gains)
    with pytest.raises(tmrac.InvalidParameterError, match="^objective: a classical controller"):
        classical.objective = tmrac.Objective(R_rate=10.0)
    assert classical.objective == tmrac.Objective()
    plant = tmrac.LinearPlant(A=[[1.0]], b=[0.5])
    tube = tmrac.StateFeedbackTMRAC(ref, tube=(-1.0, 1.0), **gains)
    with pytest.raises(
        tmrac.InvalidParameterError, match="^u_pref: the controller's objective has W = 0"
    ):
        tmrac.simulate(plant, tube, 3.0, 0.1, u_pref=-0.5)
