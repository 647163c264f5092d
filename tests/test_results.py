"""Result records: what the two result types share, and copies as fixed as the original."""

import copy
import pickle
import threading

import numpy as np
import pytest

import tmrac
from tmrac import simulation
from tmrac.examples import example1, example2


@pytest.fixture(scope="module", params=["state", "output"])
def run(request):
    cmp = example1(t_final=0.3) if request.param == "state" else example2(t_final=0.3)
    return cmp.tube


@pytest.mark.parametrize("how", ["pickle", "deepcopy", "copy"])
def test_copies_are_read_only_and_equal(run, how):
    res = type(run)._of_run(*_parts(run))  # a fresh record, nothing read yet
    clone = {
        "pickle": lambda r: pickle.loads(pickle.dumps(r)),
        "deepcopy": copy.deepcopy,
        "copy": copy.copy,
    }[how](res)
    assert type(clone) is type(run)
    for name, value in vars(clone).items():
        assert not isinstance(value, simulation._Once), name
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable, name
            np.testing.assert_array_equal(value, getattr(run, name), err_msg=name)


def _parts(res):
    """(common, signals) as simulate hands them to _of_run, every value pending."""
    values = {k: getattr(res, k) for k in vars(res) if k != "meta"}
    lock = threading.RLock()
    values.update(
        {k: simulation._Once(lambda v=values[k]: np.array(v), lock) for k in type(res)._PENDING}
    )
    common = {
        k: values.pop(k)
        for k in ("t", "r", "d", "uc_lower", "uc_upper", "dt", "tube", "record_every")
    }
    return common, values


def test_one_base_for_both_results():
    for cls in (tmrac.SimulationResult, tmrac.OutputFeedbackResult):
        assert issubclass(cls, simulation._Result)
        for name in ("effort", "summary", "plot", "n_steps", "__repr__", "__getstate__"):
            assert name not in vars(cls), (cls, name)  # inherited, not copied


def state_feedback(**kw):
    ref = tmrac.ReferenceModel([[0.0, 1.0], [-4.0, -3.0]], [0.0, 2.0])
    ctrl = tmrac.StateFeedbackTMRAC(ref, dt=1e-3, gamma_i=5.0, **kw)
    return tmrac.LinearPlant([[0.0, 1.0], [2.0, -1.0]], [0.0, 1.5], x0=[0.1, 0.0]), ctrl


RUNS = {
    "tube": lambda: tmrac.simulate(*state_feedback(tube=(-1.0, 1.0)), r=1.0, t_final=0.1),
    "classical": lambda: tmrac.simulate(*state_feedback(tube=None), r=1.0, t_final=0.1),
    "band and d": lambda: tmrac.simulate(
        *state_feedback(tube=(-1.0, 1.0)),
        r=1.0,
        d=0.2,
        t_final=0.1,
        tube=(-0.5, 0.5),
        record_every=3,
    ),
    "signals": lambda: tmrac.simulate(
        *state_feedback(tube=(-1.0, 1.0)), r=1.0, t_final=0.1, signals=("e", "xr_upper")
    ),
    "output": lambda: example2(t_final=0.1).tube,
}


@pytest.mark.parametrize("make", RUNS.values(), ids=RUNS.keys())
def test_simulate_leaves_pending_only_the_declared_fields(make):
    res = make()
    pending = {k for k, v in vars(res).items() if isinstance(v, simulation._Once)}
    assert pending and pending <= type(res)._PENDING, pending
    for name in pending:
        value = getattr(res, name)
        assert isinstance(value, np.ndarray) and not value.flags.writeable, name
        assert vars(res)[name] is value


def test_unread_fields_show_as_pending(run):
    res = type(run)._of_run(*_parts(run))
    assert repr(vars(res)["t"]) == "<computed on first read>"
    np.testing.assert_array_equal(res.t, run.t)
    assert isinstance(vars(res)["t"], np.ndarray)  # stored once read
