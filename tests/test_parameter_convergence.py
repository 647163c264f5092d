"""With a persistently exciting r, the gains converge to the matching values (5).

A sampled-data loop (ZOH plant, u held, Euler law) converges to the gains that match
the *discretised* plant to the discretised reference; these differ from the continuous
theta* by O(dt). For the scalar plant that discrete match exists exactly and is
computed below, so the scalar tests check it tightly and theta* loosely.
"""

import numpy as np

import tmrac

DT = 1e-3


def square(T, amplitude=2.0, period=4.0):
    t = np.arange(int(round(T / DT))) * DT
    return amplitude * np.where((t % period) < period / 2, 1.0, -1.0)


def matching(A, b, Ar, br):
    """theta* = [theta_x*, theta_r*] from A + b theta_x*^T = A_r, b theta_r* = b_r."""
    B = np.asarray(b, float)[:, None]
    thx, res_x, *_ = np.linalg.lstsq(B, np.asarray(Ar) - np.asarray(A), rcond=None)
    thr, res_r, *_ = np.linalg.lstsq(B, np.asarray(br, float), rcond=None)
    theta = np.r_[thx[0], thr]
    # matching must hold exactly, else theta* is meaningless
    assert np.allclose(A + B @ thx, Ar, atol=1e-12) and np.allclose(B[:, 0] * thr, br, atol=1e-12)
    return theta


# Example 1 plant (SPEC §6)
a, b, ar, br = 1.0, 0.5, -5.0, 2.0
THETA1 = matching([[a]], [b], [[ar]], [br])  # [-12, 4]
# exact discrete match: e^{a h} + G theta_x = e^{a_r h}, G theta_r = G_r (scalar ZOH)
_G, _Gr = b / a * np.expm1(a * DT), br / ar * np.expm1(ar * DT)
THETA1_D = np.array([(np.exp(ar * DT) - np.exp(a * DT)) / _G, _Gr / _G])


def example1(tube, gamma_c=1.0):
    return tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=[[ar]], b=[br]),
        dt=DT,
        tube=tube,
        gamma_i=9.0,
        gamma_p=0.6,
        gamma_c=gamma_c,
        eps=0.5,
        Q=[[5.0]],
    )


def test_scalar_classical_converges_to_theta_star():
    T = 400.0
    res = tmrac.simulate(tmrac.LinearPlant([[a]], [b]), example1(None), r=square(T), t_final=T)
    assert np.linalg.norm(res.theta[0] - THETA1) > 10  # starts far away
    # discrete match to 1e-4; continuous theta* within the O(dt) bias (~0.03 at dt=1e-3)
    assert np.max(np.abs(res.theta[-1] - THETA1_D)) < 1e-4
    assert np.max(np.abs(res.theta[-1] - THETA1)) < 0.05
    assert np.max(np.abs(res.e[-4000:])) < 1e-4


def test_two_state_classical_converges_to_theta_star():
    A = np.array([[0.0, 1.0], [2.0, -1.0]])  # unstable, controllable canonical form
    Ar = np.array([[0.0, 1.0], [-4.0, -3.0]])  # poles -1, -3
    br = np.array([0.0, 4.0])
    k = 0.375
    bp = k * br  # b = k b_r, so matching holds
    theta_star = matching(A, bp, Ar, br)
    assert np.allclose(theta_star, [-6.0 / 1.5, -2.0 / 1.5, 1.0 / k])
    T = 100.0
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=Ar, b=br), dt=DT, tube=None, gamma_i=10.0, gamma_p=0.5, Q=np.eye(2)
    )
    res = tmrac.simulate(tmrac.LinearPlant(A, bp), ctrl, r=square(T), t_final=T)
    # no exact discrete match for n = 2: a residual O(dt) bias (~3e-3 observed) remains
    assert np.max(np.abs(res.theta[-1] - theta_star)) < 1e-2
    assert np.max(np.abs(res.e[-4000:])) < 1e-2


def test_scalar_tube_converges_to_theta_star_and_theta_c_star():
    # u_c is interior about half of the time, so [x, r, u_c] is exciting and theta_c is
    # identifiable: theta_c -> theta_r* - 1 (u = theta_x x + theta_r r + (1 + theta_c) u_c).
    # With Example 1's gamma_c = 1 this takes ~1000 s; gamma_c = 10 is several times faster.
    T = 400.0
    res = tmrac.simulate(
        tmrac.LinearPlant([[a]], [b]), example1((-1.0, 1.0), gamma_c=10.0), r=square(T), t_final=T
    )
    last = slice(-40000, None)
    inside = np.abs(res.uc[last]) < 1.0
    assert 0.2 < inside.mean() < 0.8  # the excitation argument above holds
    assert np.max(np.abs(res.theta[-1] - THETA1_D)) < 2e-3
    assert abs(res.theta_c[-1] - (THETA1_D[1] - 1.0)) < 2e-3
    assert np.max(np.abs(res.theta[-1] - THETA1)) < 0.05
    assert abs(res.theta_c[-1] - (THETA1[1] - 1.0)) < 0.05
    assert np.max(np.abs(res.e[last])) < 1e-2


def test_scalar_tube_example1_gains_converge_slowly():
    # Example 1 gains exactly (gamma_c = 1): still converging, but toward the same values.
    T = 1000.0
    res = tmrac.simulate(
        tmrac.LinearPlant([[a]], [b]), example1((-1.0, 1.0)), r=square(T), t_final=T
    )
    err = np.abs(np.c_[res.theta, res.theta_c] - np.r_[THETA1_D, THETA1_D[1] - 1.0])
    k200 = int(200.0 / DT)
    assert np.all(err[-1] < 0.2 * err[k200])
    assert np.max(err[-1]) < 1e-2
