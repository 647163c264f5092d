"""tmrac.plot draws exactly the arrays it is given, headless, and writes valid PNGs.

Each figure is read back through matplotlib's own objects: the Line2D data of every curve
and the polygon of the shaded tube (fill_between), compared bit for bit with the result
arrays of a state-feedback run (Example 1) and an output-feedback run (Example 2).
"""

import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from tmrac import plot as tplot  # noqa: E402
from tmrac.examples import example1, example2  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def sf_run():
    """Example 1 (state feedback, n = 1): the tube run and the classical run."""
    return example1()


@pytest.fixture(scope="module")
def of_run():
    """Example 2 (output feedback, order 2): the tube run and the classical run."""
    return example2()


@pytest.fixture(params=["state_feedback", "output_feedback"])
def run(request, sf_run, of_run):
    return sf_run if request.param == "state_feedback" else of_run


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def signals(res):
    """(y, y_r, y_r^-, y_r^+) as the figure should show them (state 0 for state feedback)."""
    if hasattr(res, "yr"):
        return res.y, res.yr, res.yr_lower, res.yr_upper
    return res.x[:, 0], res.xr[:, 0], res.xr_lower[:, 0], res.xr_upper[:, 0]


def lines_by_label(ax):
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert len(lines) == len(ax.get_lines()), "duplicate line labels"
    return lines


def assert_same(actual, expected):
    """Bit-for-bit equal values and the same shape (no broadcasting)."""
    actual = np.asarray(actual, dtype=float)
    assert actual.shape == np.shape(expected)
    np.testing.assert_array_equal(actual, expected)


def assert_line(line, x, y):
    assert_same(line.get_xdata(), x)
    assert_same(line.get_ydata(), y)


def assert_distinct(*arrays):
    """Guard: the arrays differ pairwise, so a swapped curve cannot pass."""
    for i, a in enumerate(arrays):
        for b in arrays[i + 1 :]:
            assert not np.array_equal(a, b)


# ---- tube_comparison -----------------------------------------------------------


def test_tube_comparison_output_curves(run):
    res = run.tube
    y, yr, lo, hi = signals(res)
    assert_distinct(y, yr, lo, hi)
    fig = tplot.tube_comparison(res, run.classical)
    top, _ = fig.axes
    lines = lines_by_label(top)
    assert set(lines) == {"$y_r^-$", "$y_r^+$", "$y_r$", "$y$"}
    assert_line(lines["$y$"], res.t, y)
    assert_line(lines["$y_r$"], res.t, yr)
    assert_line(lines["$y_r^-$"], res.t, lo)
    assert_line(lines["$y_r^+$"], res.t, hi)


def test_tube_comparison_shaded_tube(run):
    res = run.tube
    _, _, lo, hi = signals(res)
    lower, upper = np.minimum(lo, hi), np.maximum(lo, hi)
    assert np.max(upper - lower) > 0.1  # a real band, not one trajectory
    fig = tplot.tube_comparison(res, run.classical)
    top, bottom = fig.axes
    assert len(top.collections) == 1 and len(bottom.collections) == 0
    paths = top.collections[0].get_paths()
    assert len(paths) == 1  # one region: no gaps
    v = paths[0].vertices
    t, n = res.t, res.t.shape[0]
    # fill_between's polygon: (t0, upper0), (t, lower) forwards, (tN, upperN),
    # (t, upper) backwards, then the closing vertex.
    assert v.shape == (2 * n + 3, 2)
    assert_same(v[1 : n + 1], np.column_stack([t, lower]))
    assert_same(v[n + 2 : 2 * n + 2], np.column_stack([t, upper])[::-1])
    assert_same(v[0], [t[0], upper[0]])
    assert_same(v[n + 1], [t[-1], upper[-1]])


def test_tube_comparison_control_magnitudes(run):
    tube, classical = run.tube, run.classical
    assert_distinct(np.abs(tube.u), np.abs(classical.u))
    fig = tplot.tube_comparison(tube, classical)
    _, bottom = fig.axes
    lines = lines_by_label(bottom)
    assert set(lines) == {"$|u|$ with tube", "$|u|$ classical MRAC"}
    assert_line(lines["$|u|$ with tube"], tube.t, np.abs(tube.u))
    assert_line(lines["$|u|$ classical MRAC"], classical.t, np.abs(classical.u))


def test_tube_comparison_classical_on_its_own_time_axis(run):
    # A classical run of another length: its |u| curve must keep its own t.
    example = example2 if hasattr(run.tube, "yr") else example1
    classical = example(t_final=2.0).classical
    assert classical.t.shape != run.tube.t.shape
    fig = tplot.tube_comparison(run.tube, classical)
    _, bottom = fig.axes
    assert_line(lines_by_label(bottom)["$|u|$ classical MRAC"], classical.t, np.abs(classical.u))


def test_tube_comparison_without_classical(run):
    fig = tplot.tube_comparison(run.tube)
    _, bottom = fig.axes
    (line,) = bottom.get_lines()
    assert_line(line, run.tube.t, np.abs(run.tube.u))


# ---- regressor_and_gains -------------------------------------------------------


def test_regressor_and_gains_curves(run):
    res = run.tube
    m = res.omega.shape[1]
    assert m == (4 if hasattr(res, "yr") else 2)  # [y, x1, x2, r] or [x, r]
    fig = tplot.regressor_and_gains(res)
    top, bottom = fig.axes
    omega_lines, theta_lines = top.get_lines(), bottom.get_lines()
    # One ω curve per regressor column; one θ curve per gain column, then θ_c.
    assert len(omega_lines) == m
    assert len(theta_lines) == m + 1
    for i in range(m):
        assert_line(omega_lines[i], res.t, res.omega[:, i])
        assert_line(theta_lines[i], res.t, res.theta[:, i])
    assert theta_lines[-1].get_label() == "$\\theta_c$"
    assert_line(theta_lines[-1], res.t, res.theta_c)
    assert_distinct(*res.omega.T)
    assert_distinct(*res.theta.T, res.theta_c)


def test_regressor_and_gains_classical_has_no_theta_c(run):
    res = run.classical
    assert not res.tube
    fig = tplot.regressor_and_gains(res)
    _, bottom = fig.axes
    assert [line.get_label() for line in bottom.get_lines()][-1] != "$\\theta_c$"
    assert len(bottom.get_lines()) == res.theta.shape[1]
    for i, line in enumerate(bottom.get_lines()):
        assert_line(line, res.t, res.theta[:, i])


# ---- PNG output ----------------------------------------------------------------


@pytest.mark.parametrize("which", ["tube_comparison", "regressor_and_gains"])
def test_savefig_writes_png(run, which, tmp_path):
    if which == "tube_comparison":
        fig = tplot.tube_comparison(run.tube, run.classical, title="test")
    else:
        fig = tplot.regressor_and_gains(run.tube, title="test")
    path = tmp_path / f"{which}.png"
    fig.savefig(path, dpi=40)
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert data[12:16] == b"IHDR"  # the first chunk, as the PNG spec requires
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (7 * 40, 6 * 40)  # figsize (7, 6) at 40 dpi
    assert data[-8:-4] == b"IEND"  # complete file, not truncated


def test_a_run_without_the_drawn_signals_is_named():
    """A result recorded with signals=[...] lacking what a figure draws, or something that
    is not a result: InvalidParameterError naming the argument and the signals."""
    import tmrac
    from tmrac import examples

    plant, ctrl = examples._example1_loop(1e-3)
    only_u = tmrac.simulate(plant, ctrl, 3.0, 0.5, signals=["u"])
    with pytest.raises(tmrac.InvalidParameterError, match=r"^tube: tube_comparison draws x, xr"):
        only_u.plot()
    with pytest.raises(tmrac.InvalidParameterError, match=r"^res: regressor_and_gains draws omega"):
        tplot.regressor_and_gains(only_u)
    full = tmrac.simulate(plant, ctrl, 3.0, 0.5)
    with pytest.raises(tmrac.InvalidParameterError, match=r"^classical: expected a result"):
        full.plot("x")
    p3, c3 = examples._example3_loop(1e-3)
    mimo_u = tmrac.simulate(p3, c3, [1.0, -1.0], 0.5, signals=["u"])
    with pytest.raises(tmrac.InvalidParameterError, match=r"^tube: mimo_comparison draws x"):
        tplot.mimo_comparison(mimo_u)
