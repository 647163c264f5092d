"""Issue #18, the Python layer: figures that say what they draw, summaries of partial
records, runs too large to record, vectorised callables, one-line CLI errors and Ctrl-C."""

import os

import numpy as np
import pytest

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
