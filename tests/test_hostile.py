"""Issue #18, the Python layer: figures that say what they draw, summaries of partial
records, runs too large to record, vectorised callables, one-line CLI errors and Ctrl-C."""

import os
import subprocess
import sys

import numpy as np
import pytest
from cli_runner import cli

import tmrac
from tmrac.examples import example1, example2


@pytest.fixture(scope="module")
def sf_run():
    return example1(t_final=1.0)


@pytest.fixture(scope="module")
def of_run():
    return example2(t_final=1.0)


# ---- item 9: figures ----------------------------------------------------------------------


@pytest.fixture()
def tplot():
    pytest.importorskip("matplotlib")
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib.pyplot as plt

    from tmrac import plot

    yield plot
    plt.close("all")


@pytest.mark.parametrize("which", ["sf", "of"])
def test_tube_edges_are_distinct_and_labelled(tplot, which, sf_run, of_run):
    from matplotlib.colors import to_rgba

    run = sf_run if which == "sf" else of_run
    top, _ = tplot.tube_comparison(run.tube, run.classical).axes
    lines = {line.get_label(): line for line in top.get_lines()}
    lo, hi = lines["$y_r^-$"], lines["$y_r^+$"]
    # Told apart by line style and by colour (not two shades of grey).
    assert lo.get_linestyle() != hi.get_linestyle()
    c_lo, c_hi = np.array(to_rgba(lo.get_color())), np.array(to_rgba(hi.get_color()))
    assert np.max(np.abs(c_lo - c_hi)) > 0.3
    for c in (c_lo, c_hi):
        assert np.ptp(c[:3]) > 0.3  # a hue, not a grey
    # The legend names both edges.
    legend = [t.get_text() for t in top.get_legend().get_texts()]
    assert "$y_r^-$" in legend and "$y_r^+$" in legend


def test_top_axis_says_what_it_shows(tplot, sf_run, of_run):
    top, _ = tplot.tube_comparison(sf_run.tube, sf_run.classical).axes
    assert "$x_{1}$" in top.get_ylabel() and top.get_ylabel() != "output"
    top, _ = tplot.tube_comparison(of_run.tube, of_run.classical).axes
    assert "$y$" in top.get_ylabel() and "output" in top.get_ylabel()


def test_fig4_title_says_what_it_shows(tplot, sf_run):
    fig = tplot.regressor_and_gains(sf_run.tube, title="Example 1")
    text = fig._suptitle.get_text().lower()
    assert text.startswith("example 1") and "regressor" in text and "gains" in text
    fig = tplot.regressor_and_gains(sf_run.classical)
    text = fig._suptitle.get_text().lower()
    assert "regressor" in text and "gains" in text and "theta_c" not in text


def test_example1_fig4_title(tplot, tmp_path, monkeypatch):
    import matplotlib.figure

    titles = []
    real = matplotlib.figure.Figure.savefig

    def savefig(fig, path, *a, **k):
        titles.append((os.path.basename(str(path)), fig._suptitle.get_text()))
        return real(fig, path, *a, dpi=20)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    from tmrac import examples

    monkeypatch.setattr(examples, "example1", lambda r: example1(r=r, t_final=0.5))
    examples.run_example1(str(tmp_path))
    fig4 = dict(titles)["fig4_example1_regressor_gains.png"]
    assert "Fig. 4" in fig4 and "regressor" in fig4 and "gains" in fig4


# ---- item 7: summaries of partial records ---------------------------------------------------


def _sf(**kw):
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    plant = tmrac.LinearPlant(A=[[1.0]], b=[0.5], x0=[0.0])
    ctrl = tmrac.StateFeedbackTMRAC(
        ref, dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, Q=5.0, **kw
    )
    return plant, ctrl


def _of():
    ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    plant = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])
    ctrl = tmrac.OutputFeedbackTMRAC(
        ref, order=2, lam=[1.0, 2.0], dt=1e-3, tube=(-1, 1), gamma_i=5.0, gamma_p=0.5
    )
    return plant, ctrl


@pytest.mark.parametrize("kind", ["sf", "of"])
def test_summary_of_a_partial_record(kind):
    plant, ctrl = _sf() if kind == "sf" else _of()
    r = 3.0 if kind == "sf" else -2.0
    full = tmrac.simulate(plant, ctrl, r, 1.5).summary()
    only_u = tmrac.simulate(plant, ctrl, r, 1.5, signals=["u"]).summary()
    assert only_u == {
        "peak_abs_u": full["peak_abs_u"],
        "effort_1s": full["effort_1s"],
        "effort_total": full["effort_total"],
        "missing": {"final_abs_e": "e"},
    }
    only_e = tmrac.simulate(plant, ctrl, r, 1.5, signals=["e"]).summary()
    assert only_e == {
        "final_abs_e": full["final_abs_e"],
        "missing": {"peak_abs_u": "u", "effort_1s": "u", "effort_total": "u"},
    }
    assert "missing" not in full
    if kind == "sf":  # e = x - xr, bit for bit
        assert tmrac.simulate(plant, ctrl, r, 1.5, signals=["x", "xr"]).summary() == {
            "final_abs_e": full["final_abs_e"],
            "missing": {"peak_abs_u": "u", "effort_1s": "u", "effort_total": "u"},
        }
    with pytest.raises(tmrac.InvalidParameterError, match="signals: effort needs 'u'"):
        tmrac.simulate(plant, ctrl, r, 1.5, signals=["theta"]).effort()


# ---- item 5: runs too large for memory -------------------------------------------------------


@pytest.mark.parametrize("t_final", [1e9, 1e20])
def test_a_run_too_large_is_refused_up_front(t_final):
    plant, ctrl = _sf()
    with pytest.raises(tmrac.InvalidParameterError) as info:
        tmrac.simulate(plant, ctrl, 3.0, t_final)
    msg = str(info.value)
    assert msg.startswith("t_final: ") and "GiB" in msg and "bytes" in msg
    assert "shorten t_final" in msg and "record_every" in msg and "signals" in msg


def test_t_final_overflowing_the_step_count():
    plant, ctrl = _sf()
    with pytest.raises(tmrac.InvalidParameterError, match="t_final: .*overflows"):
        tmrac.simulate(plant, ctrl, 3.0, 1e308)


def test_memory_limit_counts_records_and_inputs(monkeypatch):
    from tmrac import simulation

    plant, ctrl = _sf()
    # 10^5 steps: every signal (n = 1: 14 record columns + t, d and the band's 2) is
    # 18 doubles a row; the inputs (a constant r, the controller's constant band) cost no
    # per-step storage (issue #18 item 5).
    need = 8 * 10**5 * 18
    monkeypatch.setattr(simulation, "MEMORY_LIMIT", need)
    tmrac.simulate(plant, ctrl, 3.0, 100.0)
    monkeypatch.setattr(simulation, "MEMORY_LIMIT", need - 1)
    with pytest.raises(
        tmrac.InvalidParameterError,
        match=f"t_final: 100000 steps need {need} bytes.*record less: record_every",
    ):
        tmrac.simulate(plant, ctrl, 3.0, 100.0)
    # Recording less fits.
    res = tmrac.simulate(plant, ctrl, 3.0, 100.0, record_every=10, signals=["u"])
    assert res.u.shape == (10**4,)
    monkeypatch.setattr(simulation, "MEMORY_LIMIT", None)
    monkeypatch.setenv("TMRAC_MEMORY_LIMIT", str(need - 1))
    assert simulation.memory_limit() == need - 1
    with pytest.raises(tmrac.InvalidParameterError, match="t_final"):
        tmrac.simulate(plant, ctrl, 3.0, 100.0)
    monkeypatch.setenv("TMRAC_MEMORY_LIMIT", "lots")
    with pytest.raises(tmrac.InvalidParameterError, match="TMRAC_MEMORY_LIMIT"):
        tmrac.simulate(plant, ctrl, 3.0, 1.0)
    monkeypatch.delenv("TMRAC_MEMORY_LIMIT")
    import os as _os

    assert simulation.memory_limit() == 0.5 * _os.sysconf("SC_PAGE_SIZE") * _os.sysconf(
        "SC_PHYS_PAGES"
    )


def test_simulate_many_too_large_is_refused():
    plant, ctrl = _sf()
    with pytest.raises(tmrac.InvalidParameterError, match="t_final: .*GiB") as info:
        tmrac.simulate_many(plant, [ctrl], 3.0, 1e9)
    # No advice it cannot take: its constants cost one number per step too.
    assert "give them as constants" not in str(info.value)
    assert "simulate(record_every=" in str(info.value)


def test_simulate_many_counts_the_metrics_records(monkeypatch):
    """signals=() still keeps u and e per case for the metrics: counted."""
    plant, ctrl = _sf()
    n = 2 * 10**6  # 16 MB per number per step
    # t, r, d: 3 numbers per step; u and e (n = 1): 2 more; 4.5 fit only without u and e
    monkeypatch.setattr(tmrac.simulation, "MEMORY_LIMIT", 4.5 * 8 * n)
    with pytest.raises(tmrac.InvalidParameterError, match="t_final"):
        tmrac.simulate_many(plant, [ctrl], 3.0, n * ctrl.dt, signals=())


# ---- item 5: a callable evaluated on the whole grid ------------------------------------------


TP, RP = np.array([0.0, 0.4, 0.8, 1.2, 2.0]), np.array([1.0, -1.0, 2.0, 0.5, -2.0])


def test_a_vectorisable_callable_is_called_on_the_grid():
    plant, ctrl = _sf()
    calls = []

    def r(t):
        calls.append(np.ndim(t))
        return np.interp(t, TP, RP)

    res = tmrac.simulate(plant, ctrl, r, 2.0)
    # Once on the grid, a few per-sample checks: not once per step (2000).
    assert calls[0] == 1 and len(calls) <= 6
    grid = np.arange(2000) * 1e-3
    ref = tmrac.simulate(plant, ctrl, np.interp(grid, TP, RP), 2.0)
    np.testing.assert_array_equal(res.u, ref.u)
    np.testing.assert_array_equal(res.r, ref.r)


@pytest.mark.parametrize(
    "make",
    [
        lambda: lambda t: 1.0 if t < 0.7 else -1.0,  # fails on an array
        lambda: lambda t: 3.0,  # a scalar for an array
        lambda: lambda t: np.zeros_like(t) if np.ndim(t) else np.sin(t),  # lies on arrays
        lambda: lambda t: [np.sin(t)],  # a list
    ],
)
def test_other_callables_are_called_per_sample(make):
    plant, ctrl = _sf()
    fn = make()
    grid = np.arange(2000) * 1e-3
    expected = np.array([float(np.ravel(fn(tk))[0]) for tk in grid])
    ref = tmrac.simulate(plant, ctrl, expected, 2.0)
    if isinstance(fn(0.0), list):
        with pytest.raises(tmrac.InvalidParameterError, match="r: "):
            tmrac.simulate(plant, ctrl, fn, 2.0)
        return
    res = tmrac.simulate(plant, ctrl, fn, 2.0)
    np.testing.assert_array_equal(res.u, ref.u)


def test_vectorised_callables_in_simulate_many_and_disturbance():
    plant, ctrl = _sf()
    calls = []

    def d(t):
        calls.append(1)
        return 0.1 * np.sin(3.0 * t)

    one = tmrac.simulate(plant, ctrl, 3.0, 2.0, d=d)
    assert len(calls) <= 6
    calls.clear()
    batch = tmrac.simulate_many(plant, [ctrl], 3.0, 2.0, d=d, signals=("u",))
    assert len(calls) <= 6
    np.testing.assert_array_equal(batch.u[0], one.u)


# ---- CLI: one line for every failure, 130 on Ctrl-C ------------------------------------------


CONFIG = """
[plant]
A = [[1.0]]
b = [0.5]
[reference]
A = [[-5.0]]
b = [2.0]
[controller]
kind = "state"
dt = 1e-3
tube = [-1.0, 1.0]
gamma_i = 9.0
gamma_p = 0.6
Q = 5.0
[run]
t_final = {t_final}
r = {r}
"""


@pytest.mark.parametrize("command", ["run", "compare"])
@pytest.mark.parametrize("t_final", ["1e9", "1e20"])
def test_cli_run_too_large_is_one_line(tmp_path, command, t_final):
    path = tmp_path / "big.toml"
    path.write_text(CONFIG.format(t_final=t_final, r=3.0))
    proc = cli(command, path, "--no-plot", "--outdir", tmp_path / "out", "-q")
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert "run.t_final" in lines[0] and "GiB" in lines[0] and "(line 16)" in lines[0]


def test_cli_sweep_too_large_is_one_line(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(
        CONFIG.format(t_final="1e9", r=3.0)
        + '[sweep]\nparameter = "gamma_i"\nvalues = [1.0, 2.0]\n'
    )
    proc = cli("run", path, "--no-plot", "--outdir", tmp_path / "out", "-q")
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1 and "run.t_final" in proc.stderr, proc.stderr


@pytest.mark.parametrize(
    "r",
    [
        '{kind = "sine", amplitude = 1e308, frequency = 1e308}',  # inf * 0, sin(inf)
        '{kind = "square", amplitude = 1e308, offset = 1e308, period = 1.0}',  # overflow
    ],
)
def test_cli_numpy_warnings_do_not_leak(tmp_path, r):
    path = tmp_path / "c.toml"
    path.write_text(CONFIG.format(t_final=1.0, r=r))
    proc = cli("run", path, "--no-plot", "--outdir", tmp_path / "out", "-q")
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        f"tmrac: error: {path}: run.r: non-finite value at step 0 (line 17)"
    ], proc.stderr


def test_cli_ctrl_c_exits_130_with_one_line(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    # A sweep of many short batches (the C++ loop does not look at signals yet): SIGINT lands
    # between two batches, within milliseconds. The whole sweep would take minutes.
    values = ", ".join(f"{1.0 + i / 1000:.3f}" for i in range(20000))
    path = tmp_path / "long.toml"
    path.write_text(
        CONFIG.format(t_final=20.0, r=3.0)
        + f'[sweep]\nparameter = "gamma_i"\nvalues = [{values}]\nchunk = 1\n'
        "signals = []\n"
    )
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tmrac.cli",
            "run",
            str(path),
            "--no-plot",
            "--outdir",
            str(tmp_path / "out"),
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A shell running these tests in the background ignores SIGINT, and its children
        # inherit that (Python then installs no handler): the CLI gets the default back.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait for the first batch's progress line
            line = proc.stderr.readline()
            lines.append(line)
            if " cases (" in line or not line:
                break
        assert " cases (" in lines[-1], lines
        start = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
        assert time.monotonic() - start < 5
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130
    rest = [ln for ln in err.splitlines() if " cases (" not in ln]
    assert rest == ["tmrac: interrupted"], err


def test_a_long_run_with_constants_takes_bounded_memory():
    # 10^8 steps with a constant r and d and record_every = 10^5: a per-step copy of either
    # would be 800 MB; the run must stay within a few MB of what it records (1000 rows).
    code = """
import resource, tmrac
ref = tmrac.ReferenceModel([[-5.0]], [2.0])
ctrl = tmrac.StateFeedbackTMRAC(ref, dt=1e-3, tube=(-1, 1), gamma_i=9.0, gamma_p=0.6, Q=[[5.0]])
plant = tmrac.LinearPlant([[1.0]], [0.5])
tmrac.simulate(plant, ctrl, 3.0, 1.0)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
res = tmrac.simulate(plant, ctrl, 3.0, 1e5, d=0.01, record_every=10**5)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(res.u.shape[0], (after - before) / 1024)
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    rows, growth_mb = out.stdout.split()
    assert int(rows) == 1000
    assert float(growth_mb) < 50.0, out.stdout


# ---- strings, bools and complex numbers in simulate's inputs and in step --------------------


def _mimo():
    from tmrac import examples

    return examples._example3_loop(1e-3)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(r="3"), "r"),
        (dict(r=True), "r"),
        (dict(r=1 + 2j), "r"),
        (dict(d="0.1"), "d"),
        (dict(tube=("-1", "1")), "tube lower"),
        (dict(tube=(True, 1.0)), "tube lower"),
        (dict(r=lambda t: "3"), "r"),
        (dict(r=lambda t: True), "r"),
        (dict(r=lambda t: None), "r"),
    ],
)
def test_simulate_takes_real_numbers_only(kwargs, name):
    """A string, a bool or a complex number is named, never read as a number."""
    from tmrac import examples

    plant, ctrl = examples._example1_loop(1e-3)
    kwargs = {"r": 3.0, **kwargs}
    with pytest.raises(tmrac.InvalidParameterError) as info:
        tmrac.simulate(plant, ctrl, t_final=0.01, **kwargs)
    assert info.value.parameter == name, str(info.value)


@pytest.mark.parametrize("r", ["3", True, lambda t: "1", lambda t: [True, 1.0]])
def test_simulate_with_several_inputs_takes_real_numbers_only(r):
    plant, ctrl = _mimo()
    with pytest.raises(tmrac.InvalidParameterError, match="^r: "):
        tmrac.simulate(plant, ctrl, r, 0.01)


@pytest.mark.parametrize("x", [["0.1"], [True], [1 + 1j], [None]])
def test_step_x_takes_real_numbers_only(x):
    from tmrac import examples

    ctrl = examples._example1_loop(1e-3)[1]
    with pytest.raises(tmrac.InvalidParameterError, match="^x: expected real numbers"):
        ctrl.step(x, 3.0)
    assert ctrl.u == 0.0 and np.all(ctrl.theta_i_state == 0.0)
    _, mimo = _mimo()
    with pytest.raises(tmrac.InvalidParameterError, match="^x: expected real numbers"):
        mimo.step(x * 4, [1.0, -1.0])
    with pytest.raises(tmrac.InvalidParameterError, match="^r: expected real numbers"):
        mimo.step([0.0] * 4, x * 2)


def test_a_vectorisable_callable_with_several_inputs_is_called_on_the_grid():
    """t -> (N, m) rows: one call on the grid (plus five checks), not one per step; the
    same run as the same values given as an array."""
    plant, ctrl = _mimo()
    calls = []

    def r(t):
        calls.append(np.ndim(t))
        t = np.asarray(t, dtype=float)
        return np.stack([np.sin(t), np.cos(2.0 * t)], axis=-1)

    res = tmrac.simulate(plant, ctrl, r, 2.0)
    assert calls.count(1) == 1 and calls.count(0) == 5
    t = np.arange(2000) * 1e-3
    arr = tmrac.simulate(plant, ctrl, np.stack([np.sin(t), np.cos(2.0 * t)], axis=-1), 2.0)
    np.testing.assert_array_equal(res.u, arr.u)
