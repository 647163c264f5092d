"""Figures in the style of the paper's Figs. 2-5 (matplotlib, optional dependency)."""

from __future__ import annotations

import matplotlib

if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
    import os

    if not os.environ.get("DISPLAY") and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: The tube's two edges: distinct colours and line styles, so neither depends on a grey shade.
LOWER_EDGE = dict(color="tab:purple", ls="--", lw=1.0)
UPPER_EDGE = dict(color="tab:orange", ls="-.", lw=1.0)


def _outputs(res, component):
    """(y, y_r, y_r^-, y_r^+) of a state-feedback (one state component) or output-feedback run."""
    if hasattr(res, "yr"):
        return res.y, res.yr, res.yr_lower, res.yr_upper
    return (
        res.x[:, component],
        res.xr[:, component],
        res.xr_lower[:, component],
        res.xr_upper[:, component],
    )


def _output_label(res, component):
    """What the upper axis shows: the plant output, or which state component stands for it."""
    if hasattr(res, "yr"):
        return "plant output $y$, reference $y_r$"
    return f"state $x_{{{component + 1}}}$ (as $y$), reference $x_{{r,{component + 1}}}$"


def tube_comparison(tube, classical=None, component=0, title=None):
    """Upper: output, reference and the shaded tube; lower: ``|u|`` tube vs classical.

    Parameters
    ----------
    tube : SimulationResult or OutputFeedbackResult
        The run with the tube on.
    classical : SimulationResult or OutputFeedbackResult, optional
        The classical MRAC run to compare ``|u|`` with.
    component : int
        State feedback: which state to draw in the upper plot (the output for Example 1).
    """
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    t = tube.t
    y, yr, lo, hi = _outputs(tube, component)
    top.fill_between(
        t, np.minimum(lo, hi), np.maximum(lo, hi), color="0.85", label="tube $[y_r^-, y_r^+]$"
    )
    top.plot(t, lo, label="$y_r^-$", **LOWER_EDGE)
    top.plot(t, hi, label="$y_r^+$", **UPPER_EDGE)
    top.plot(t, yr, "r--", lw=1.2, label="$y_r$")
    top.plot(t, y, "b", lw=1.2, label="$y$")
    top.set_ylabel(_output_label(tube, component))
    top.legend(loc="best", fontsize=8)
    top.grid(True, alpha=0.3)
    bottom.plot(t, np.abs(tube.u), "b", lw=1.2, label="$|u|$ with tube")
    if classical is not None:
        bottom.plot(classical.t, np.abs(classical.u), "g", lw=1.2, label="$|u|$ classical MRAC")
    bottom.set_xlabel("t [s]")
    bottom.set_ylabel("$|u|$")
    bottom.legend(loc="best", fontsize=8)
    bottom.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def regressor_and_gains(res, title=None):
    """Fig. 4: the regressor ``ω(t)`` and the gains ``θ(t)`` (and ``θ_c``).

    The figure's title is ``title`` followed by what it shows (the title says so even when
    ``title`` is None)."""
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    m = res.omega.shape[1]
    if hasattr(res, "yr"):  # output feedback: [y, x1, x2, r]
        n = m // 2
        names = ["y"] + [f"1,{i + 1}" for i in range(n - 1)] + [f"2,{i + 1}" for i in range(n - 1)]
    else:
        names = [f"x_{i + 1}" for i in range(m - 1)] if m > 2 else ["y"]
    names.append("r")
    for i in range(m):
        top.plot(res.t, res.omega[:, i], lw=1.2, label=f"$\\omega_{{{names[i]}}}$")
        bottom.plot(res.t, res.theta[:, i], lw=1.2, label=f"$\\theta_{{{names[i]}}}$")
    if res.tube:
        bottom.plot(res.t, res.theta_c, lw=1.2, ls="--", label="$\\theta_c$")
    top.set_ylabel("regressor $\\omega$")
    bottom.set_ylabel("gains $\\theta$")
    bottom.set_xlabel("t [s]")
    for ax in (top, bottom):
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    shows = (
        "regressor $\\omega(t)$, adaptive gains $\\theta(t)$ and correction gain $\\theta_c(t)$"
        if res.tube
        else "regressor $\\omega(t)$ and adaptive gains $\\theta(t)$"
    )
    fig.suptitle(f"{title}: {shows}" if title else shows[0].upper() + shows[1:])
    fig.tight_layout()
    return fig


#: The paper's comparison figure: ``compare(tube_run, classical_run)``.
compare = tube_comparison
