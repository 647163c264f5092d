"""P and the ZOH matrices against SciPy."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov
from scipy.signal import cont2discrete

import tmrac


def random_hurwitz(rng, n):
    A = rng.standard_normal((n, n))
    return A - (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.1, 2.0)) * np.eye(n)


def random_spd(rng, n):
    M = rng.standard_normal((n, n))
    return M @ M.T + 0.1 * np.eye(n)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_lyapunov_matches_scipy(n):
    rng = np.random.default_rng(n)
    A, Q = random_hurwitz(rng, n), random_spd(rng, n)
    P = tmrac.solve_lyapunov(A, Q)
    # SciPy solves A X + X A^H = Q; ours is A^T P + P A + Q = 0.
    P_ref = solve_continuous_lyapunov(A.T, -Q)
    np.testing.assert_allclose(P, P_ref, rtol=1e-9, atol=1e-11 * np.abs(P_ref).max())
    np.testing.assert_allclose(P, P.T, rtol=0, atol=0)


def test_controller_P_is_the_lyapunov_solution():
    rng = np.random.default_rng(7)
    A, Q = random_hurwitz(rng, 3), random_spd(rng, 3)
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A, [0.0, 0.0, 1.0]), dt=1e-3, tube=(-1, 1), gamma_i=1.0, Q=Q
    )
    np.testing.assert_allclose(ctrl.P, solve_continuous_lyapunov(A.T, -Q), rtol=1e-9, atol=1e-12)


def test_example1_Q_gives_S_equal_e():
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel([[-5.0]], [2.0]), dt=1e-3, tube=(-1, 1), gamma_i=9.0, Q=5.0
    )
    assert ctrl.P[0, 0] * 2.0 == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("n,dt", [(1, 1e-3), (2, 0.05), (4, 1e-2), (6, 0.3)])
def test_zoh_matches_scipy(n, dt):
    rng = np.random.default_rng(100 + n)
    A = rng.standard_normal((n, n))  # need not be stable
    b = rng.standard_normal(n)
    Phi, Gamma = tmrac.zoh(A, b, dt)
    Ad, Bd, *_ = cont2discrete((A, b[:, None], np.eye(n), np.zeros((n, 1))), dt, method="zoh")
    np.testing.assert_allclose(Phi, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Gamma, Bd[:, 0], rtol=1e-11, atol=1e-14)


def test_controller_reference_discretisation_matches_scipy():
    A, b, dt = np.array([[0.0, 1.0], [-4.0, -2.0]]), np.array([0.0, 3.0]), 2e-3
    ctrl = tmrac.StateFeedbackTMRAC(tmrac.ReferenceModel(A, b), dt=dt, tube=(-1, 1), gamma_i=1.0)
    Ad, Bd, *_ = cont2discrete((A, b[:, None], np.eye(2), np.zeros((2, 1))), dt, method="zoh")
    np.testing.assert_allclose(ctrl.Phi_r, Ad, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ctrl.Gamma_r, Bd[:, 0], rtol=1e-12, atol=1e-15)


def test_bad_arguments_are_named():
    """tmrac.zoh and tmrac.solve_lyapunov convert and name their arguments as the
    controllers do: InvalidParameterError (a ValueError), not pybind11's overload list."""
    cases = [
        (lambda: tmrac.zoh([[-1.0]], [1.0], "0.1"), r"^dt: expected a number, got '0.1'$"),
        (lambda: tmrac.zoh([[-1.0]], [1.0, 2.0], 0.1), r"^b: expected 1 entry, got 2$"),
        (lambda: tmrac.zoh([[-1.0]], [1.0], -1.0), r"^dt: must be > 0"),
        (lambda: tmrac.zoh([[-1.0]], [True], 0.1), r"^b: expected real numbers"),
        (lambda: tmrac.solve_lyapunov([[1.0]], [[1.0]]), r"^A: must be Hurwitz"),
        (lambda: tmrac.solve_lyapunov([[-1.0, 0.0]], [[1.0]]), r"^A: must be a non-empty square"),
        (lambda: tmrac.solve_lyapunov([[-1.0]], [[-1.0]]), r"^Q\b"),
        (lambda: tmrac.solve_lyapunov([[-1.0]], "1"), r"^Q: expected"),
    ]
    for call, match in cases:
        with pytest.raises(tmrac.InvalidParameterError, match=match):
            call()
    Phi, Gamma = tmrac.zoh([[-1.0]], [[1.0]], 0.1)  # a column b is a vector
    np.testing.assert_allclose([Phi[0, 0], Gamma[0]], [np.exp(-0.1), 1 - np.exp(-0.1)], rtol=1e-15)
