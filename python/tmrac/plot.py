"""Figures in the style of the paper's Figs. 2-5 (matplotlib, optional dependency)."""

from __future__ import annotations

import re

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


def _drawn(res, names, figure, arg):
    """res, checked to be a run that recorded the signals ``figure`` draws (else the error
    names the argument and the signals to record)."""
    from ._errors import InvalidParameterError, InvalidParameterTypeError

    if not (hasattr(res, "t") and hasattr(res, "record_every")):
        raise InvalidParameterTypeError(
            arg, f"expected a result of tmrac.simulate, got {type(res).__name__}"
        )
    missing = [k for k in names if getattr(res, k, None) is None]
    if missing:
        raise InvalidParameterError(
            arg,
            f"{figure} draws {', '.join(missing)}, which this run did not record "
            "(simulate(..., signals=[...]) with them, or signals=None)",
        )
    return res


def _output_signals(res):
    return (
        ("y", "yr", "yr_lower", "yr_upper")
        if hasattr(res, "yr")
        else ("x", "xr", "xr_lower", "xr_upper")
    )


def _outputs(res, component):
    """(y, y_r, y_r^-, y_r^+) of a state-feedback (one state component) or output-feedback run."""
    values = [getattr(res, k) for k in _output_signals(res)]
    return tuple(values) if hasattr(res, "yr") else tuple(v[:, component] for v in values)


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
        A run with several inputs (:class:`tmrac.MimoSimulationResult`, ``m > 1``) is drawn
        by :func:`mimo_comparison`, one column per input, and ``component`` is not used.
    title : str, optional
        The figure's title.
    """
    _drawn(tube, ("u",) + _output_signals(tube), "tube_comparison", "tube")
    if classical is not None:
        _drawn(classical, ("u",), "tube_comparison", "classical")
    if _inputs(tube) > 1:
        return mimo_comparison(tube, classical, title=title)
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


def _inputs(res):
    """m of a run: 1 for the single-input results (and an m = 1 MimoSimulationResult)."""
    return int(getattr(res, "inputs", 1))


def _column(a, i):
    """Input i's column of an (N, m) signal; an (N,) signal is input 0's."""
    return a if a.ndim == 1 else a[:, i]


def mimo_comparison(tube, classical=None, inputs=None, components=None, names=None, title=None):
    """Per input (one column each), in the style of :func:`tube_comparison`. Upper: the state
    that input drives, its reference and the tube edges; lower: ``|u_i|`` tube vs classical.

    Parameters
    ----------
    tube : MimoSimulationResult
        The run with the tube on (``m`` inputs).
    classical : MimoSimulationResult, optional
        The classical MRAC run to compare ``|u_i|`` with.
    inputs : sequence of int, optional
        Which inputs to draw (0-based), default all.
    components : sequence of int, optional
        The state component drawn for each input (indexed by input), default
        ``i * (n // m)``: axes of ``n/m`` states each, position first
        (Example 3: ``q_1 = x_1`` and ``q_2 = x_3``).
    names : sequence of str, optional
        A name for each input's state (TeX without $, e.g. ``"q_1"``), default ``x_k``.
    title : str, optional

    Notes
    -----
    The tube edges are the run's ``xr_lower`` and ``xr_upper``: the reference model driven
    from the same start by ``r + u_c⁻`` and ``r + u_c⁺`` on every input at once. For a
    reference of decoupled axes (Example 3) each axis's edge is that axis's band alone.
    """
    _drawn(tube, ("u", "x", "xr", "xr_lower", "xr_upper"), "mimo_comparison", "tube")
    if classical is not None:
        _drawn(classical, ("u", "x"), "mimo_comparison", "classical")
    m = _inputs(tube)
    n = tube.x.shape[1]
    inputs = list(range(m)) if inputs is None else [int(i) for i in inputs]
    if not inputs or any(not 0 <= i < m for i in inputs):
        raise ValueError(f"inputs: expected indices in 0..{m - 1}, got {inputs}")
    components = [i * (n // m) for i in range(m)] if components is None else list(components)
    if len(components) != m or any(not 0 <= c < n for c in components):
        raise ValueError(f"components: expected {m} state indices in 0..{n - 1}")
    names = [f"x_{{{c + 1}}}" for c in components] if names is None else list(names)
    cols = len(inputs)
    fig, axes = plt.subplots(
        2, cols, sharex=True, squeeze=False, figsize=(7 if cols == 1 else 5.5 * cols, 6)
    )
    t = tube.t
    for col, i in enumerate(inputs):
        top, bottom = axes[0, col], axes[1, col]
        c, q = components[i], names[i]
        qr = _reference_name(q)
        y, yr = tube.x[:, c], tube.xr[:, c]
        lo, hi = tube.xr_lower[:, c], tube.xr_upper[:, c]
        top.fill_between(
            t,
            np.minimum(lo, hi),
            np.maximum(lo, hi),
            color="0.85",
            label=f"tube $[{qr}^-, {qr}^+]$",
        )
        top.plot(t, lo, label=f"${qr}^-$", **LOWER_EDGE)
        top.plot(t, hi, label=f"${qr}^+$", **UPPER_EDGE)
        top.plot(t, yr, "r--", lw=1.2, label=f"${qr}$")
        top.plot(t, y, "b", lw=1.2, label=f"${q}$")
        top.set_title(f"input $u_{{{i + 1}}}$: state ${q}$ (x[{c}])", fontsize=10)
        top.set_ylabel(f"${q}$, reference ${qr}$")
        top.legend(loc="best", fontsize=8)
        top.grid(True, alpha=0.3)
        bottom.plot(
            t, np.abs(_column(tube.u, i)), "b", lw=1.2, label=f"$|u_{{{i + 1}}}|$ with tube"
        )
        if classical is not None:
            bottom.plot(
                classical.t,
                np.abs(_column(classical.u, i)),
                "g",
                lw=1.2,
                label=f"$|u_{{{i + 1}}}|$ classical MRAC",
            )
        bottom.set_xlabel("t [s]")
        bottom.set_ylabel(f"$|u_{{{i + 1}}}|$")
        bottom.legend(loc="best", fontsize=8)
        bottom.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def _reference_name(q):
    """The reference's TeX name for a state's: ``q_1`` -> ``q_{r,1}``, ``x_{3}`` ->
    ``x_{r,3}``, ``y`` -> ``y_r``."""
    m = re.fullmatch(r"(.+?)_(?:\{(.+)\}|(.))", q)
    if m:
        return f"{m.group(1)}_{{r,{m.group(2) or m.group(3)}}}"
    return f"{{{q}}}_r"


def _mimo_regressor_and_gains(res, title):
    m = _inputs(res)
    n = res.x.shape[1] if res.x is not None else res.omega.shape[1] - m
    names = [f"x_{i + 1}" for i in range(n)] + [f"r_{j + 1}" for j in range(m)]
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 7))
    for i, name in enumerate(names):
        top.plot(res.t, res.omega[:, i], lw=1.2, label=f"$\\omega_{{{name}}}$")
    styles = ("-", "--", ":", "-.")
    for j in range(m):
        for i, name in enumerate(names):
            bottom.plot(
                res.t,
                res.theta[:, i, j],
                lw=1.0,
                ls=styles[j % len(styles)],
                color=f"C{i % 10}",
                label=f"$\\Theta_{{{name},{j + 1}}}$",
            )
    if res.tube:
        for j in range(m):
            bottom.plot(
                res.t,
                res.theta_c[:, j, j],
                lw=1.6,
                color="k",
                ls=styles[j % len(styles)],
                label=f"$\\Theta_{{c,{j + 1}{j + 1}}}$",
            )
    top.set_ylabel("regressor $\\omega$")
    bottom.set_ylabel("gains $\\Theta$ (column $j$: input $j$)")
    bottom.set_xlabel("t [s]")
    top.legend(loc="best", fontsize=7, ncol=2)
    bottom.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=7, ncol=1 + (m > 1))
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    shows = (
        "regressor $\\omega(t)$, gains $\\Theta(t)$ and the diagonal of $\\Theta_c(t)$"
        if res.tube
        else "regressor $\\omega(t)$ and gains $\\Theta(t)$"
    )
    fig.suptitle(f"{title}: {shows}" if title else shows[0].upper() + shows[1:])
    fig.tight_layout()
    return fig


def regressor_and_gains(res, title=None):
    """Fig. 4: the regressor ``ω(t)`` and the gains ``θ(t)`` (and ``θ_c``).

    The figure's title is ``title`` followed by what it shows (the title says so even when
    ``title`` is None). A run with several inputs shows every column of ``Θ`` (one line
    style per input) and the diagonal of ``Θ_c``."""
    _drawn(res, ("omega", "theta"), "regressor_and_gains", "res")
    if res.tube:
        _drawn(res, ("theta_c",), "regressor_and_gains", "res")
    if _inputs(res) > 1:
        return _mimo_regressor_and_gains(res, title)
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


def effort_study(study, title=None):
    """The effort study of one example (:func:`tmrac.examples.effort_study`): every run
    (a)-(g) drawn in one colour. Upper: the output its settling time follows (Example 3:
    ``q_1`` solid, ``q_2`` dashed); middle: ``|u|`` (several inputs: ``max_i |u_i|``, the
    peak of the table); lower: the running effort ``∫_0^t ‖u‖² dt``, whose values at the
    dotted lines (1 s, 2 s) and at the end are the table's three efforts.

    Parameters
    ----------
    study : tmrac.examples.EffortStudy
    title : str, optional
        Default the study's title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (top, mid, bottom) = plt.subplots(3, 1, sharex=True, figsize=(8, 9))
    styles = ("-", "--", ":", "-.")
    mimo = False
    for i, (key, res) in enumerate(study.runs.items()):
        color = f"C{i % 10}"
        label = study.labels[key]
        y = np.asarray(study.output(key))
        y = y.reshape(y.shape[0], -1)
        for j in range(y.shape[1]):
            top.plot(
                res.t,
                y[:, j],
                color=color,
                ls=styles[j % len(styles)],
                lw=1.1,
                label=label if j == 0 else None,
            )
        u = np.asarray(res.u, dtype=float)
        u = u.reshape(u.shape[0], -1)
        mimo = mimo or u.shape[1] > 1
        mid.plot(res.t, np.max(np.abs(u), axis=1), color=color, lw=1.1, label=label)
        running = np.cumsum(np.sum(u * u, axis=1)) * res.dt  # ∫ over steps 0..k inclusive
        bottom.plot(res.t + res.dt, running, color=color, lw=1.3, label=label)
    for t in (1.0, 2.0):
        bottom.axvline(t, color="0.5", ls=":", lw=1.0)
    several = y.shape[1] > 1
    top.set_ylabel("outputs $q_1$ (—), $q_2$ (- -)" if several else "output $y$")
    mid.set_ylabel("$\\max_i |u_i|$" if mimo else "$|u|$")
    bottom.set_ylabel("$\\int_0^t \\|u\\|^2 dt$" if mimo else "$\\int_0^t u^2 dt$")
    bottom.set_xlabel("t [s]")
    top.legend(loc="best", fontsize=7)
    for ax in (top, mid, bottom):
        ax.grid(True, alpha=0.3)
    fig.suptitle(title if title is not None else f"{study.title}: objectives compared")
    fig.tight_layout()
    return fig


# --- Example 4, wing rock (SPEC §11, issue #15) ------------------------------------------------

#: Example 4's state names (TeX without $): roll angle and roll rate.
WING_ROCK_STATES = (r"\phi", "p")


def wing_rock(tube, classical=None, title=None):
    """Example 4's main figure: roll angle ``φ`` (upper) and roll rate ``p`` (middle) against
    the reference and the tube edges (the reference model driven by ``r + u_c^-`` and
    ``r + u_c^+``), and ``|u|`` with the tube against classical MRAC (lower).

    Parameters
    ----------
    tube : MimoSimulationResult
        The tube run (one input, two states).
    classical : MimoSimulationResult, optional
        The classical MRAC run whose ``|u|`` is drawn too.
    title : str, optional
    """
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(10, 8))
    t = tube.t
    for c, (ax, q) in enumerate(zip(axes[:2], WING_ROCK_STATES)):
        qr = f"{q}_r"
        lo, hi = tube.xr_lower[:, c], tube.xr_upper[:, c]
        ax.fill_between(
            t,
            np.minimum(lo, hi),
            np.maximum(lo, hi),
            color="0.85",
            label=f"tube $[{qr}^-, {qr}^+]$",
        )
        ax.plot(t, lo, label=f"${qr}^-$", **LOWER_EDGE)
        ax.plot(t, hi, label=f"${qr}^+$", **UPPER_EDGE)
        ax.plot(t, tube.xr[:, c], "r--", lw=1.2, label=f"${qr}$")
        ax.plot(t, tube.x[:, c], "b", lw=1.2, label=f"${q}$ (tube run)")
        if classical is not None:
            ax.plot(
                classical.t, classical.x[:, c], "g", lw=0.9, alpha=0.8, label=f"${q}$ classical"
            )
        if c == 0:
            r = np.asarray(tube.r).reshape(t.shape[0], -1)[:, 0]
            ax.plot(t, r, "k:", lw=0.9, label="$r$")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    axes[0].set_ylabel("roll angle $\\phi$ [rad]")
    axes[1].set_ylabel("roll rate $p$ [rad/s]")
    bottom = axes[2]
    bottom.plot(t, np.abs(np.ravel(tube.u)), "b", lw=1.1, label="$|u|$ with tube")
    if classical is not None:
        bottom.plot(
            classical.t, np.abs(np.ravel(classical.u)), "g", lw=1.1, label="$|u|$ classical MRAC"
        )
    bottom.set_ylabel("$|u|$ (aileron)")
    bottom.set_xlabel("t [s]")
    bottom.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    bottom.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def wing_rock_basis(runs, labels=None, rms_from=5.0, title=None):
    """What the basis buys (Example 4): the tracking error ``‖e(t)‖`` (upper, log scale) and
    the running effort ``∫_0^t u² dt`` (lower) of each run, with the RMS of ``‖e‖`` after
    ``rms_from`` (dotted line) and ∫u² over the run in the legend.

    Parameters
    ----------
    runs : dict
        Name -> MimoSimulationResult (e.g. the ``runs`` of :func:`tmrac.examples.example4`).
    labels : dict, optional
        Name -> legend label.
    rms_from : float
    title : str, optional
    """
    labels = labels or {}
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 7))
    styles = {"tube": ("b", "-"), "tube_linear": ("tab:orange", "-")}
    styles.update({"classical": ("g", "--"), "classical_linear": ("tab:red", "--")})
    for i, (key, res) in enumerate(runs.items()):
        color, ls = styles.get(key, (f"C{i % 10}", "-"))
        e = np.linalg.norm(np.asarray(res.e).reshape(res.t.shape[0], -1), axis=1)
        after = res.t >= rms_from - 1e-12
        rms = float(np.sqrt(np.mean(e[after] ** 2)))
        u = np.ravel(res.u)
        running = np.cumsum(u * u) * res.dt
        label = labels.get(key, key)
        top.semilogy(
            res.t,
            np.maximum(e, 1e-12),
            color=color,
            ls=ls,
            lw=1.0,
            label=f"{label}: RMS {rms:.3f}",
        )
        bottom.plot(
            res.t + res.dt,
            running,
            color=color,
            ls=ls,
            lw=1.2,
            label=f"{label}: {running[-1]:.2f}",
        )
    for ax in (top, bottom):
        ax.axvline(rms_from, color="0.5", ls=":", lw=1.0)
        ax.grid(True, alpha=0.3)
    top.set_ylabel("$\\|e\\| = \\|x - x_r\\|$")
    top.legend(
        loc="lower left", fontsize=7, title=f"RMS of ‖e‖ for t ≥ {rms_from:g} s", title_fontsize=7
    )
    bottom.set_ylabel("$\\int_0^t u^2\\,dt$")
    bottom.set_xlabel("t [s]")
    bottom.legend(loc="upper left", fontsize=7, title="∫u² dt over the run", title_fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def wing_rock_weights(res, theta_star, terms=None, title=None):
    """The learned weights of the basis terms against the ideal ``−W*`` (Example 4): one
    panel per term ``ϕ_j``, its gain ``Θ_{ϕ_j}(t)`` (solid) and ``−W*_j`` (dashed).

    Where a basis term is also a state (``φ``, ``p``), the regressor holds it twice and only
    the sum of its two gains is fixed by the matching conditions: those panels also show
    ``Θ_{x_i} + Θ_{ϕ_j}`` against ``K_{x,i}* − W*_j``.

    Parameters
    ----------
    res : MimoSimulationResult
        A run with a basis (``theta`` (N, n+p+1) for one input, ``phi`` (N, p)).
    theta_star : array_like (n+p+1,)
        An ideal ``Θ* = [K_x*; −W*; K_r*]``.
    terms : sequence of str, optional
        The terms' names (TeX without $), default ``ϕ_1 .. ϕ_p``.
    title : str, optional
    """
    theta = np.asarray(res.theta)
    theta = theta.reshape(theta.shape[0], -1)
    n = np.asarray(res.x).shape[1]
    p = np.asarray(res.phi).shape[1]
    star = np.asarray(theta_star, dtype=float).ravel()
    terms = [f"\\phi_{{{j + 1}}}" for j in range(p)] if terms is None else list(terms)
    cols = 3
    rows = -(-p // cols)
    fig, axes = plt.subplots(rows, cols, sharex=True, squeeze=False, figsize=(11, 3.0 * rows))
    t = res.t
    phi = np.asarray(res.phi)
    x = np.asarray(res.x)
    for j in range(p):
        ax = axes[j // cols, j % cols]
        ax.plot(t, theta[:, n + j], "b", lw=1.2, label=f"$\\Theta_{{{terms[j]}}}$")
        ax.axhline(star[n + j], color="b", ls="--", lw=1.0, label=f"$-W^*$ = {star[n + j]:+.4f}")
        # A basis term equal to a state over the run: show the sum of the two gains.
        for i in range(n):
            if np.array_equal(phi[:, j], x[:, i]):
                ax.plot(
                    t,
                    theta[:, i] + theta[:, n + j],
                    "m",
                    lw=1.0,
                    label=f"$\\Theta_{{x_{i + 1}}} + \\Theta_{{{terms[j]}}}$",
                )
                ax.axhline(
                    star[i] + star[n + j],
                    color="m",
                    ls="--",
                    lw=1.0,
                    label=f"$K^*_{{x,{i + 1}}} - W^*$ = {star[i] + star[n + j]:+.3f}",
                )
        ax.set_title(f"term ${terms[j]}$", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    for j in range(p, rows * cols):
        axes[j // cols, j % cols].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title if title is not None else "Learned weights against $-W^*$")
    fig.tight_layout()
    return fig


def wing_rock_open_loop(t, x, closed=None, title=None):
    """The open loop (``u = 0``) of Example 4: ``|φ|`` and ``|p|`` on a log scale until it
    escapes, against the closed loop's roll angle ``|φ|`` (``closed``, a run, optional)."""
    fig, ax = plt.subplots(1, 1, figsize=(8, 4.5))
    x = np.asarray(x)
    for c, (q, color) in enumerate(zip(WING_ROCK_STATES, ("b", "tab:orange"))):
        ax.semilogy(
            t, np.maximum(np.abs(x[:, c]), 1e-6), color=color, lw=1.4, label=f"$|{q}|$ open loop"
        )
    if closed is not None:
        ax.semilogy(
            closed.t,
            np.maximum(np.abs(closed.x[:, 0]), 1e-6),
            color="b",
            ls=":",
            lw=1.2,
            label="$|\\phi|$ closed loop (tube, basis)",
        )
        ax.set_xlim(0.0, min(float(closed.t[-1]), 2.0 * float(t[-1])))
    ax.set_ylim(bottom=1e-2)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("$|\\phi|$ [rad], $|p|$ [rad/s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title if title is not None else "Open loop (u = 0)")
    fig.tight_layout()
    return fig
