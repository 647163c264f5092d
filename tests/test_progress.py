"""simulate(progress=...) reports from the calling thread while the loop runs; res.plot()."""

import numpy as np

import tmrac
from tmrac.examples import example1, example2


def test_progress_callback_counts_up_to_the_total_and_changes_nothing(monkeypatch):
    # Reports every 1 ms instead of 0.2 s, so that the run (1e7 steps, >= 0.05 s on any
    # machine this runs on) reports while running however fast the loop is.
    monkeypatch.setattr(tmrac.simulation, "_PROGRESS_INTERVAL_S", 1e-3)
    ref = tmrac.ReferenceModel([[-5.0]], [2.0])
    plant = tmrac.LinearPlant([[1.0]], [0.5])
    mk = lambda: tmrac.StateFeedbackTMRAC(ref, dt=1e-4, tube=(-1, 1), gamma_i=9.0, Q=5.0)
    calls = []
    kw = dict(r=3.0, t_final=1000.0, signals=["u"], record_every=1000)  # 1e7 steps
    res = tmrac.simulate(
        plant, mk(), progress=lambda done, total: calls.append((done, total)), **kw
    )
    quiet = tmrac.simulate(plant, mk(), **kw)
    np.testing.assert_array_equal(res.u, quiet.u)
    totals = {total for _, total in calls}
    assert totals == {10_000_000}
    done = [d for d, _ in calls]
    assert done[-1] == 10_000_000 and done == sorted(done)
    assert len(calls) >= 2  # at least one report while running
    assert 0 <= done[0] < 10_000_000


def test_result_plot_and_plot_compare_draw_the_runs():
    import matplotlib

    matplotlib.use("Agg")
    from tmrac import plot

    cmp = example1(t_final=2.0)
    fig = cmp.tube.plot(cmp.classical)
    lines = {ln.get_label(): ln for ax in fig.axes for ln in ax.get_lines()}
    np.testing.assert_array_equal(
        lines["$|u|$ classical MRAC"].get_ydata(), np.abs(cmp.classical.u)
    )
    assert plot.compare is plot.tube_comparison
    fig2 = example2(t_final=1.0).tube.plot()
    lines2 = {ln.get_label(): ln for ax in fig2.axes for ln in ax.get_lines()}
    assert "$|u|$ classical MRAC" not in lines2
