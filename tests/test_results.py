"""Result records: what the two result types share, and copies as fixed as the original."""

import copy
import pickle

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
    clone = {"pickle": lambda r: pickle.loads(pickle.dumps(r)), "deepcopy": copy.deepcopy,
             "copy": copy.copy}[how](res)
    assert type(clone) is type(run)
    for name, value in vars(clone).items():
        assert not isinstance(value, simulation._Once), name
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable, name
            np.testing.assert_array_equal(value, getattr(run, name), err_msg=name)


def _parts(res):
    """(common, signals) as simulate hands them to _of_run, every value pending."""
    values = {k: getattr(res, k) for k in vars(res) if k != "meta"}
    values.update({k: simulation._Once(lambda v=values[k]: np.array(v))
                   for k in type(res)._PENDING})
    common = {k: values.pop(k) for k in ("t", "r", "d", "uc_lower", "uc_upper", "dt", "tube",
                                         "record_every")}
    return common, values


def test_one_base_for_both_results():
    for cls in (tmrac.SimulationResult, tmrac.OutputFeedbackResult):
        assert issubclass(cls, simulation._Result)
        for name in ("effort", "summary", "plot", "n_steps", "__repr__", "__getstate__"):
            assert name not in vars(cls), (cls, name)  # inherited, not copied


def test_only_declared_fields_may_be_pending(run):
    common, signals = _parts(run)
    signals["u"] = simulation._Once(lambda: run.u)
    with pytest.raises(TypeError, match="u cannot be computed on first read"):
        type(run)._of_run(common, signals)


def test_unread_fields_show_as_pending(run):
    res = type(run)._of_run(*_parts(run))
    assert repr(vars(res)["t"]) == "<computed on first read>"
    np.testing.assert_array_equal(res.t, run.t)
    assert isinstance(vars(res)["t"], np.ndarray)  # stored once read
