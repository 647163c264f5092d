"""Bad configuration raises InvalidParameterError (a ValueError) naming the parameter."""

import math

import numpy as np
import pytest

import tmrac
from tmrac import InvalidParameterError

REF = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
GOOD = dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, gamma_c=1.0, eps=0.5, Q=5.0)


def make(**change):
    kw = dict(GOOD)
    ref = change.pop("reference", REF)
    kw.update(change)
    return tmrac.StateFeedbackTMRAC(ref, **kw)


def test_error_is_a_value_error():
    assert issubclass(InvalidParameterError, ValueError)


def test_good_configuration_builds():
    ctrl = make()
    assert ctrl.order == 1 and ctrl.tube == (-1.0, 1.0)
    assert make(tube=None).tube is None


@pytest.mark.parametrize(
    "change,name",
    [
        (dict(Q=-1.0), "Q"),
        (dict(Q=[[1.0, 0.0], [0.0, 1.0]]), "Q"),
        (dict(Q=math.nan), "Q"),
        (dict(gamma_i=0.0), "gamma_i"),
        (dict(gamma_i=[[1.0, 2.0], [2.0, 1.0]]), "gamma_i"),  # symmetric, indefinite
        (dict(gamma_i=[[1.0, 0.5], [0.0, 1.0]]), "gamma_i"),  # not symmetric
        (dict(gamma_i=np.eye(3)), "gamma_i"),
        (dict(gamma_i=[[math.inf, 0.0], [0.0, 1.0]]), "gamma_i"),
        (dict(gamma_p=-0.1), "gamma_p"),
        (dict(gamma_p=[[1.0, 2.0], [2.0, 1.0]]), "gamma_p"),
        (dict(gamma_p=np.zeros((3, 3))), "gamma_p"),
        (dict(tube=(1.0, -1.0)), "tube"),
        (dict(tube=(math.nan, 1.0)), "tube"),
        (dict(tube=(-1.0,)), "tube"),
        (dict(eps=0.0), "eps"),
        (dict(eps=-0.5), "eps"),
        (dict(eps=math.nan), "eps"),
        (dict(gamma_c=0.0), "gamma_c"),
        (dict(gamma_c=-1.0), "gamma_c"),
        (dict(dt=0.0), "dt"),
        (dict(dt=-1e-3), "dt"),
        (dict(dt=math.nan), "dt"),
        (dict(dt=math.inf), "dt"),
        (dict(sign=0), "sign"),
        (dict(sign=2), "sign"),
        (dict(sign=0.5), "sign"),
        (dict(sign=True), "sign"),
        (dict(theta0=[0.0]), "theta0"),
        (dict(theta0=[0.0, math.nan]), "theta0"),
        (dict(theta_c0=math.nan), "theta_c0"),
        (dict(xr0=[0.0, 0.0]), "xr0"),
        (dict(reference="not a model"), "reference"),
        (dict(strict="no"), "strict"),  # a truthy string is not True
        (dict(strict=[0]), "strict"),
        (dict(M0=-1.0), "M0"),  # inert without sigma0, judged all the same
        (dict(M0=math.nan), "M0"),
        (dict(M0=0.0, sigma0=1.0), "M0"),
    ],
)
def test_bad_controller_parameter(change, name):
    with pytest.raises(InvalidParameterError, match=rf"^{name}\b"):
        make(**change)


@pytest.mark.parametrize(
    "A,b,name",
    [
        ([[1.0]], [2.0], "A_r"),  # unstable
        ([[0.0]], [2.0], "A_r"),  # marginal
        ([[0.0, 1.0], [-1.0, 0.0]], [0.0, 1.0], "A_r"),  # oscillator
        ([[-1.0, 0.0]], [1.0], "A_r"),  # not square
        ([[-1.0]], [1.0, 2.0], "b_r"),
        ([[math.nan]], [1.0], "A_r"),
        ([[-1.0]], [math.inf], "b_r"),
    ],
)
def test_bad_reference_model(A, b, name):
    with pytest.raises(InvalidParameterError, match=rf"^{name}\b"):
        tmrac.ReferenceModel(A=A, b=b)


@pytest.mark.parametrize(
    "kw,name",
    [
        (dict(A=[[1.0, 0.0]], b=[1.0]), "A"),
        (dict(A=[[1.0]], b=[1.0, 0.0]), "b"),
        (dict(A=[[1.0]], b=[1.0], x0=[0.0, 1.0]), "x0"),
        (dict(A=[[math.nan]], b=[1.0]), "A"),
        (dict(A=[[1.0]], b=[1.0], x0=[math.inf]), "x0"),
    ],
)
def test_bad_plant(kw, name):
    with pytest.raises(InvalidParameterError, match=rf"^{name}\b"):
        tmrac.LinearPlant(**kw)


PLANT = tmrac.LinearPlant(A=[[1.0]], b=[0.5])


@pytest.mark.parametrize(
    "kw,name",
    [
        (dict(r=np.ones(999)), "r"),
        (dict(r=np.ones(1001)), "r"),
        (dict(r=np.ones((1000, 2))), "r"),
        (dict(r=math.nan), "r"),
        (dict(r=lambda t: "x"), "r"),
        (dict(d=np.ones(3)), "d"),
        (dict(t_final=0.0), "t_final"),
        (dict(t_final=-1.0), "t_final"),
        (dict(t_final=math.inf), "t_final"),
        (dict(tube=(np.ones(1000), np.zeros(1000))), "tube"),
        (dict(tube=(0.0, np.ones(5))), "tube upper"),
    ],
)
def test_bad_simulate_argument(kw, name):
    args = dict(r=3.0, t_final=1.0)
    args.update(kw)
    with pytest.raises(InvalidParameterError, match=rf"^{name}\b"):
        tmrac.simulate(PLANT, make(), **args)


def test_simulate_rejects_mismatched_plant_and_band_on_classical():
    plant2 = tmrac.LinearPlant(A=np.eye(2), b=[1.0, 0.0])
    with pytest.raises(InvalidParameterError, match=r"^plant\b"):
        tmrac.simulate(plant2, make(), r=1.0, t_final=1.0)
    with pytest.raises(InvalidParameterError, match=r"^tube\b"):
        tmrac.simulate(PLANT, make(tube=None), r=1.0, t_final=1.0, tube=(-1.0, 1.0))


def test_step_rejects_wrong_size_and_band_setter_validates():
    ctrl = make()
    with pytest.raises(InvalidParameterError, match=r"^x\b"):
        ctrl.step([0.0, 1.0], 1.0)
    with pytest.raises(InvalidParameterError, match=r"^tube\b"):
        ctrl.tube = (2.0, 1.0)
    assert ctrl.tube == (-1.0, 1.0)  # the refused band left the old one
    ctrl.tube = (-0.5, 2.0)
    assert ctrl.tube == (-0.5, 2.0)
    with pytest.raises(InvalidParameterError, match=r"^tube\b"):
        make(tube=None).tube = (-1.0, 1.0)
