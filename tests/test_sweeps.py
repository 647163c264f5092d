"""tmrac.sweeps: a config's [sweep] in batches, case for case what simulate gives."""

import os
import re

import numpy as np
import pytest

import tmrac
from tmrac.config import ConfigError, parse_config
from tmrac.sweeps import plot_sweep, run_sweep

HERE = os.path.dirname(os.path.abspath(__file__))
TEXT = (
    open(os.path.join(HERE, "..", "examples", "configs", "sweep_gamma.toml"))
    .read()
    .replace("t_final = 10.0", "t_final = 2.0")
)


def with_sweep(parameter, values, chunk=2):
    text = TEXT.replace('parameter = "gamma_i"', f'parameter = "{parameter}"')
    text = re.sub(r"values = \[.*\]", f"values = {values}", text)
    return parse_config(text.replace("chunk = 2 ", f"chunk = {chunk} "))


def test_every_case_is_its_single_run_and_progress_follows_the_batches():
    cfg = parse_config(TEXT)
    calls = []
    res = run_sweep(cfg, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(2, 5), (4, 5), (5, 5)]
    assert res.parameter == "gamma_i" and res.n_cases == 5 and res.dt == cfg.dt
    np.testing.assert_array_equal(res.value_array(), [1.0, 3.0, 9.0, 27.0, 81.0])
    assert sorted(res.signals) == ["e", "u", "uc"]
    for i, ctrl in enumerate(cfg.sweep_controllers()):
        one = cfg.simulate(ctrl)
        np.testing.assert_array_equal(res.signals["u"][i], one.u)
        np.testing.assert_array_equal(res.signals["uc"][i], one.uc)
        np.testing.assert_allclose(res.metrics["effort"][i], one.effort(), rtol=1e-12)
    np.testing.assert_array_equal(res.t, one.t)


def test_batches_do_not_change_a_number():
    one = run_sweep(with_sweep("gamma_i", [1.0, 3.0, 9.0], chunk=1))
    all_at_once = run_sweep(with_sweep("gamma_i", [1.0, 3.0, 9.0], chunk=3))
    for k in one.metrics:
        np.testing.assert_array_equal(one.metrics[k], all_at_once.metrics[k], err_msg=k)
    np.testing.assert_array_equal(one.signals["u"], all_at_once.signals["u"])


def test_a_diverging_case_is_named_in_the_whole_sweep():
    with pytest.raises(tmrac.SimulationError, match=r"^sweep of sign: .*\(case 2\)"):
        run_sweep(with_sweep("sign", [1, 1, -1, 1]))


def test_tube_values_and_no_sweep():
    res = run_sweep(with_sweep("tube", "[[-1.0, 1.0], false]", chunk=1))
    values = res.value_array()
    assert values.shape == (2, 2) and np.all(np.isnan(values[1]))
    assert res.values[1] is None
    with pytest.raises(ConfigError, match="sweep"):
        run_sweep(parse_config(TEXT.split("[sweep]")[0]))
    with pytest.raises(tmrac.InvalidParameterError, match="progress"):
        run_sweep(parse_config(TEXT), progress=3)


def test_plot_sweep():
    pytest.importorskip("matplotlib")
    res = run_sweep(with_sweep("gamma_i", [1.0, 3.0], chunk=2))
    fig = plot_sweep(res)
    assert fig._suptitle.get_text() == "sweep of gamma_i"
    top, bottom = fig.axes
    assert len(top.lines) == 2 and bottom.get_xlabel() == "gamma_i"
    np.testing.assert_array_equal(bottom.lines[0].get_xdata(), [1.0, 3.0])
    np.testing.assert_array_equal(bottom.lines[0].get_ydata(), res.metrics["effort"])
    import matplotlib.pyplot as plt

    plt.close(fig)
