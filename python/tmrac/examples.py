"""The paper's examples, set up exactly as SPEC §6 and §7 fix them, tmrac's Example 3
(SPEC §9: two inputs), and the effort study of the objectives (SPEC §10, issue #14:
:func:`effort_study`)."""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass

import numpy as np

from .controllers import OutputFeedbackTMRAC, StateFeedbackTMRAC
from .models import LinearPlant, ReferenceModel
from .simulation import MimoSimulationResult, SimulationResult, simulate

#: SPEC §6: plant, reference model, gains and run settings of Example 1.
EXAMPLE1 = dict(
    a=1.0,
    b=0.5,
    a_r=-5.0,
    b_r=2.0,
    tube=(-1.0, 1.0),
    gamma_i=9.0,
    gamma_p=0.6,
    gamma_c=1.0,
    eps=0.5,
    Q=5.0,
    y0=0.0,
    dt=1e-3,
    t_final=10.0,
)


#: SPEC §7: plant (29), reference model, filter, gains and run settings of Example 2.
EXAMPLE2 = dict(
    b0=3.0,
    a1=3.0,
    a0=-10.0,
    kp=1.0,
    ref_num=[1.0],
    ref_den=[1.0, 1.0],
    lam=[1.0, 2.0],
    gamma_i=5.0,
    gamma_p=0.5,
    tube=(-1.0, 1.0),
    r=-2.0,
    gamma_c=1.0,
    eps=0.5,
    dt=1e-3,
    t_final=10.0,
)


#: SPEC §9: Example 3, two coupled axes x = [q1, q1', q2, q2'] (the first unstable) with 40 %
#: and 20 % loss of effectiveness; the reference is two decoupled second-order axes
#: (omega_n = 2, zeta = 0.8) with B_r = 4 B. The plant's input matrix is B diag(lam).
EXAMPLE3 = dict(
    A=((0.0, 1.0, 0.0, 0.0), (1.0, -0.2, 0.5, 0.0), (0.0, 0.0, 0.0, 1.0), (0.5, 0.0, -2.0, -0.1)),
    B=((0.0, 0.0), (1.0, 0.0), (0.0, 0.0), (0.0, 1.0)),
    lam=(0.6, 0.8),
    A_r=(
        (0.0, 1.0, 0.0, 0.0),
        (-4.0, -3.2, 0.0, 0.0),
        (0.0, 0.0, 0.0, 1.0),
        (0.0, 0.0, -4.0, -3.2),
    ),
    B_r_scale=4.0,  # B_r = 4 B
    Q=1.0,  # Q = I
    gamma_i=10.0,
    gamma_p=1.0,
    gamma_c=1.0,
    eps=0.5,
    tube=(-0.5, 0.5),  # on both inputs
    dt=1e-3,
    t_final=20.0,
    r_before=(1.0, -1.0),  # r for t < t_switch
    r_after=(-1.0, 0.5),  # then
    t_switch=10.0,
)


@dataclass(frozen=True)
class ComparisonResult:
    """A tube run and the classical MRAC run it is compared with."""

    tube: SimulationResult
    classical: SimulationResult
    r: float  #: reference of the tube run
    r_adjusted: float  #: r + u_c(T): the classical run's reference (the paper's "adjusted r")

    def table(self) -> str:
        """Peak ``|u|``, ∫u²dt over the first 1 s and the whole run, final ``|e|``."""
        return effort_table({"tube": self.tube, "classical": self.classical})


def effort_table(results) -> str:
    """A plain-text table of :meth:`tmrac.SimulationResult.summary` for named runs (for runs
    with several inputs, every step recorded: :func:`mimo_effort_table`; decimated, their
    summaries: peak ``|u|`` over every input)."""
    every_step = all(res.record_every == 1 for res in results.values())
    if every_step and any(np.ndim(res.u) == 2 for res in results.values()):
        return mimo_effort_table(results)
    head = f"{'run':<12}{'peak |u|':>12}{'∫u² 0-1 s':>14}{'∫u² total':>14}{'final |e|':>12}"
    lines = [head, "-" * len(head)]
    for name, res in results.items():
        s = res.summary()
        lines.append(
            f"{name:<12}{s['peak_abs_u']:>12.4f}{s['effort_1s']:>14.4f}"
            f"{s['effort_total']:>14.4f}{s['final_abs_e']:>12.2e}"
        )
    return "\n".join(lines)


def mimo_effort_table(results) -> str:
    """The effort table of runs with ``m`` inputs: peak ``|u_i|`` per input, ``∫‖u‖² dt``
    over the first second and over the run, final ``‖e‖``
    (:meth:`tmrac.MimoSimulationResult.summary`; the peaks from ``u`` itself)."""
    m = max(np.shape(res.u)[1] for res in results.values())
    head = (
        f"{'run':<12}"
        + "".join(f"{f'peak |u_{i + 1}|':>13}" for i in range(m))
        + f"{'∫‖u‖² 0-1 s':>14}{'∫‖u‖² total':>14}{'final ‖e‖':>12}"
    )
    lines = [head, "-" * len(head)]
    for name, res in results.items():
        s = res.summary()
        peaks = np.max(np.abs(res.u), axis=0)
        lines.append(
            f"{name:<12}"
            + "".join(f"{p:>13.4f}" for p in peaks)
            + f"{s['effort_1s']:>14.4f}{s['effort_total']:>14.4f}{s['final_abs_e']:>12.2e}"
        )
    return "\n".join(lines)


@dataclass(frozen=True)
class MimoComparisonResult:
    """Example 3's tube run and the classical MRAC run it is compared with.

    ``r`` is the tube run's reference (N, m); ``r_adjusted`` the classical run's: ``r`` plus
    the tube run's ``u_c`` at the last step of each piece where ``r`` is constant
    (``uc_switch`` at ``t = t_switch⁻``, ``uc_final`` at ``T``), so that both runs end each
    piece on the same reference trajectory (the paper's "adjusted r", piecewise).
    """

    tube: MimoSimulationResult
    classical: MimoSimulationResult
    r: np.ndarray  #: (N, m) reference of the tube run
    r_adjusted: np.ndarray  #: (N, m) reference of the classical run
    t_switch: float  #: where r steps
    uc_switch: np.ndarray  #: (m,) u_c of the tube run at the last step before t_switch
    uc_final: np.ndarray  #: (m,) u_c of the tube run at the last step

    def table(self) -> str:
        """Peak ``|u_i|``, ∫‖u‖²dt over the first 1 s and the whole run, final ``‖e‖``."""
        return effort_table({"tube": self.tube, "classical": self.classical})


def adjusted_reference(r, uc, k_switch):
    """The classical run's reference: ``r`` (N,) or (N, m) samples, constant on
    ``[0, k_switch)`` and on ``[k_switch, N)``, plus the tube run's ``u_c`` (its recorded
    rows, every step) at the last step of each piece: ``r + u_c(k_switch - 1)`` before,
    ``r + u_c(N - 1)`` from ``k_switch`` on. ``k_switch`` of 0 or N means one piece."""
    r = np.asarray(r, dtype=float)
    uc = np.asarray(uc, dtype=float)
    n = r.shape[0]
    out = np.array(r, dtype=float)
    if 0 < k_switch < n:
        out[:k_switch] += uc[k_switch - 1]
        out[k_switch:] += uc[n - 1]
    else:
        out += uc[n - 1]
    return out


def _example3_loop(dt, tube=True, objective=None):
    """(plant, controller) of Example 3: the tube controller (with ``objective`` if given)
    or, for ``tube=False``, classical MRAC."""
    p = EXAMPLE3
    B = np.array(p["B"])
    ref = ReferenceModel(A=p["A_r"], B=p["B_r_scale"] * B)
    plant = LinearPlant(A=p["A"], B=B @ np.diag(p["lam"]))
    gains = dict(dt=dt, gamma_i=p["gamma_i"], gamma_p=p["gamma_p"], Q=p["Q"], B=B)
    if not tube:
        return plant, StateFeedbackTMRAC(ref, tube=None, **gains)
    extra = {} if objective is None else {"objective": objective}
    ctrl = StateFeedbackTMRAC(
        ref, tube=p["tube"], gamma_c=p["gamma_c"], eps=p["eps"], **gains, **extra
    )
    return plant, ctrl


def _example3_reference(t_final, dt):
    """Example 3's r sampled on the grid simulate steps on: ``(r (N, 2), k_switch)``."""
    p = EXAMPLE3
    n_steps = int(round(t_final / dt))
    t = np.arange(n_steps) * dt  # the grid simulate steps on (and a config samples r on)
    before = t < p["t_switch"]
    r = np.where(before[:, None], p["r_before"], p["r_after"])
    return r, int(np.count_nonzero(before))


def example3(t_final=None, dt=None) -> MimoComparisonResult:
    """Example 3 (SPEC §9): two coupled axes, two inputs, tube run and classical run.

    ``x = [q1, q1', q2, q2']``, ``A`` as in :data:`EXAMPLE3` (axis 1 unstable, the axes
    coupled), ``B = [e2, e4]``, true input matrix ``B diag(0.6, 0.8)`` (40 % and 20 % loss
    of effectiveness); reference two decoupled axes ``ω_n = 2, ζ = 0.8``, ``B_r = 4 B``.
    ``Q = I, Γ_I = 10 I, Γ_p = I, γ_c = 1, ε = 0.5, R = I``, box ``±0.5`` on both inputs,
    ``dt = 1e-3``, ``T = 20 s``, ``r = [1, −1]`` for ``t < 10 s``, then ``[−1, 0.5]``.
    The classical run uses the adjusted reference (:func:`adjusted_reference`):
    ``r + u_c(10⁻)`` before 10 s and ``r + u_c(T)`` after.
    """
    p = EXAMPLE3
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final
    plant, tube_ctrl = _example3_loop(dt)
    r, k_switch = _example3_reference(t_final, dt)
    tube = simulate(plant, tube_ctrl, r=r, t_final=t_final)
    r_adjusted = adjusted_reference(r, tube.uc, k_switch)
    classical = simulate(plant, _example3_loop(dt, tube=False)[1], r=r_adjusted, t_final=t_final)
    return MimoComparisonResult(
        tube=tube,
        classical=classical,
        r=r,
        r_adjusted=r_adjusted,
        t_switch=float(p["t_switch"]),
        uc_switch=np.array(tube.uc[k_switch - 1]) if 0 < k_switch else np.array(tube.uc[-1]),
        uc_final=np.array(tube.uc[-1]),
    )


def _example1_loop(dt, tube=True, objective=None):
    """(plant, controller) of Example 1: the tube controller (with ``objective`` if given)
    or, for ``tube=False``, classical MRAC."""
    p = EXAMPLE1
    ref = ReferenceModel(A=[[p["a_r"]]], b=[p["b_r"]])
    plant = LinearPlant(A=[[p["a"]]], b=[p["b"]], x0=[p["y0"]])
    gains = dict(gamma_i=p["gamma_i"], gamma_p=p["gamma_p"], Q=p["Q"])
    if not tube:
        return plant, StateFeedbackTMRAC(ref, dt=dt, tube=None, **gains)
    extra = {} if objective is None else {"objective": objective}
    ctrl = StateFeedbackTMRAC(
        ref, dt=dt, tube=p["tube"], gamma_c=p["gamma_c"], eps=p["eps"], **gains, **extra
    )
    return plant, ctrl


def example1(r=3.0, t_final=None, dt=None) -> ComparisonResult:
    """Example 1 (Section 3.4): scalar unstable plant, tube run and classical run.

    Plant ``y' = y + 0.5 u``, reference ``y_r' = -5 y_r + 2 u_r``, tube ``[-1, 1]``,
    ``Γ_I = 9, Γ_p = 0.6, γ_c = 1, ε = 0.5, Q = 5`` (so ``S = e``), ``y(0) = 0``,
    ``dt = 1e-3``, ``T = 10 s``. The classical run uses ``r + u_c(T)`` of the tube run.
    """
    p = EXAMPLE1
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final
    plant, tube_ctrl = _example1_loop(dt)
    tube = simulate(plant, tube_ctrl, r=r, t_final=t_final)
    r_adjusted = float(r + tube.uc[-1])
    classical = simulate(plant, _example1_loop(dt, tube=False)[1], r=r_adjusted, t_final=t_final)
    return ComparisonResult(tube=tube, classical=classical, r=float(r), r_adjusted=r_adjusted)


def _example2_loop(dt, tube=True, objective=None):
    """(plant, controller) of Example 2: the tube controller (with ``objective`` if given)
    or, for ``tube=False``, classical MRAC."""
    p = EXAMPLE2
    ref = ReferenceModel.from_transfer_function(p["ref_num"], p["ref_den"])
    plant = LinearPlant.from_transfer_function(
        [p["kp"], p["kp"] * p["b0"]], [1.0, p["a1"], p["a0"]]
    )
    common = dict(order=2, lam=p["lam"], dt=dt, gamma_i=p["gamma_i"], gamma_p=p["gamma_p"])
    if not tube:
        return plant, OutputFeedbackTMRAC(ref, tube=None, **common)
    extra = {} if objective is None else {"objective": objective}
    ctrl = OutputFeedbackTMRAC(
        ref, tube=p["tube"], gamma_c=p["gamma_c"], eps=p["eps"], **common, **extra
    )
    return plant, ctrl


def example2(r=None, t_final=None, dt=None) -> ComparisonResult:
    """Example 2 (Section 4.7): output feedback of ``y = (s + 3)/(s² + 3s − 10) u``.

    Reference ``y_r = 1/(s + 1) u_r``, ``λ(s) = s + 2``, ``Γ_I = 5, Γ_p = 0.5``, tube ``[-1, 1]``,
    ``r = -2``, ``γ_c = 1, ε = 0.5``, zero initial states, ``dt = 1e-3``, ``T = 10 s``. As in
    Example 1 the classical run uses the adjusted reference ``r + u_c(T)``.
    """
    p = EXAMPLE2
    r = p["r"] if r is None else r
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final
    plant, tube_ctrl = _example2_loop(dt)
    tube = simulate(plant, tube_ctrl, r=r, t_final=t_final)
    r_adjusted = float(r + tube.uc[-1])
    classical = simulate(plant, _example2_loop(dt, tube=False)[1], r=r_adjusted, t_final=t_final)
    return ComparisonResult(tube=tube, classical=classical, r=float(r), r_adjusted=r_adjusted)


# --- the effort study (issue #14) ---------------------------------------------------------------

#: The preference objective's weight: ``Objective(W=PREFERENCE_W, u_pref="nearest_zero")``
#: (``W I`` for several inputs). The smallest W of :data:`PREFERENCE_SCAN` that reaches
#: :data:`EFFORT_GOALS` on both Examples 1 and 2 (:func:`preference_scan` checks it).
PREFERENCE_W = 30.0
#: The rate weight ``R_rate`` of the rate-weighted objectives: of ``RATE_SCAN``, the one
#: with the least peak ``|Δu|/dt`` of the preference + rate objective on Examples 1 and 2
#: among those that keep :data:`EFFORT_GOALS` (:func:`rate_scan`).
RATE_WEIGHT = 1000.0
#: The weights scanned to choose :data:`PREFERENCE_W` and :data:`RATE_WEIGHT`.
PREFERENCE_SCAN = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)
RATE_SCAN = (1.0, 10.0, 100.0, 1000.0, 10000.0)
#: Issue #14's goals for the preference objective: ``(peak |u|, ∫u² dt over the run)`` at most.
EFFORT_GOALS = {"example1": (5.8, 45.0), "example2": (4.0, 130.0)}
#: Settling band: the output within this fraction of its move (see :func:`settling_time`).
SETTLING_BAND = 0.02

#: The runs of a study, in table order: key -> row label.
STUDY_RUNS = {
    "classical": "(a) classical MRAC, r",
    "classical_adjusted": "(b) classical, adjusted r",
    "paper": "(c) paper's objective u²",
    "preference": "(d) preference",
    "rate": "(e) rate-weighted",
    "preference_rate": "(f) preference + rate",
    "classical_adjusted_d": "(g) classical, adjusted r of (d)",
}


def study_objectives(W=PREFERENCE_W, R_rate=RATE_WEIGHT) -> dict:
    """The objectives of the tube runs (c)-(f) of :func:`effort_study`, by run key:
    ``paper`` ``Objective()`` (SPEC §2's ``u²``), ``preference`` ``Objective(W=W,
    u_pref="nearest_zero")``, ``rate`` ``Objective(R_rate=R_rate)``, ``preference_rate``
    both terms."""
    from .objective import Objective

    return {
        "paper": Objective(),
        "preference": Objective(W=W, u_pref="nearest_zero"),
        "rate": Objective(R_rate=R_rate),
        "preference_rate": Objective(W=W, R_rate=R_rate, u_pref="nearest_zero"),
    }


def study_output(res) -> np.ndarray:
    """The output a study's settling time follows: ``y`` of an output-feedback run, else the
    state ``x_1`` (Example 1) or, with ``m`` inputs, the first state of each input's axis
    (``x[:, i n/m]``; Example 3: ``[q_1, q_2]``, shape (N, 2))."""
    if hasattr(res, "y"):
        return np.asarray(res.y)
    m = int(getattr(res, "inputs", 1))
    x = np.asarray(res.x)
    if m == 1:
        return x[:, 0]
    return x[:, [i * (x.shape[1] // m) for i in range(m)]]


def settling_time(y, dt, start=0, stop=None, band=SETTLING_BAND) -> float:
    """Settling time of the output ``y`` (N,) or (N, k) over the steps ``[start, stop)`` (a
    piece of constant r): the time from step ``start`` to the first step after which

    ``‖y_k − y_end‖ ≤ band · ‖y_end − y_start‖``  for every later step of the piece,

    ``y_end`` the output at the piece's last step (``stop − 1``), ``y_start`` at ``start``,
    ``‖·‖`` the Euclidean norm over the outputs. That is ``(k* + 1 − start) dt`` for the last
    step ``k*`` outside the band, 0 if none is. With ``band = 0.02`` it is the usual 2 %
    settling time of a step response, measured against the value the run ends the piece
    on (so an output still creeping at the end of the piece counts as not settled until it
    is within 2 % of where it ends)."""
    y = np.asarray(y, dtype=float)
    y = y.reshape(y.shape[0], -1)[start:stop]
    dev = np.linalg.norm(y - y[-1], axis=1)
    outside = np.flatnonzero(dev > band * np.linalg.norm(y[-1] - y[0]))
    return 0.0 if outside.size == 0 else float((outside[-1] + 1) * dt)


def effort_metrics(res, pieces=(0,)) -> dict:
    """The study's numbers of one run (every step recorded).

    ``peak_abs_u``: ``max |u_i,k|`` over steps and inputs; ``effort_1s``, ``effort_2s``,
    ``effort_total``: ``Σ ‖u_k‖² dt`` over the steps with ``k dt < 1 s``, ``< 2 s`` and all
    (``u`` is held on each step, so the sum is the integral); ``peak_rate``: ``max |u_i,k −
    u_i,k−1| / dt`` with ``u_−1 = 0`` (the ``u_prev`` of a controller after reset, SPEC §10);
    ``settling``: a tuple, :func:`settling_time` of :func:`study_output` over each piece of
    constant r, the pieces starting at the steps ``pieces``."""
    u = np.asarray(res.u, dtype=float)
    u = u.reshape(u.shape[0], -1)
    dt = float(res.dt)
    sq = np.sum(u * u, axis=1)
    n = u.shape[0]
    du = np.diff(u, axis=0, prepend=np.zeros((1, u.shape[1])))
    y = study_output(res)
    ends = list(pieces[1:]) + [n]
    return {
        "peak_abs_u": float(np.max(np.abs(u))),
        "effort_1s": float(np.sum(sq[: min(n, int(round(1.0 / dt)))]) * dt),
        "effort_2s": float(np.sum(sq[: min(n, int(round(2.0 / dt)))]) * dt),
        "effort_total": float(np.sum(sq) * dt),
        "peak_rate": float(np.max(np.abs(du)) / dt),
        "settling": tuple(settling_time(y, dt, a, b) for a, b in zip(pieces, ends)),
    }


@dataclass(frozen=True)
class EffortStudy:
    """One example's runs (a)-(g) of :func:`effort_study` and their numbers.

    Attributes
    ----------
    name : str
        ``"example1"``, ``"example2"`` or ``"example3"``.
    title : str
    runs : dict
        Run key (:data:`STUDY_RUNS`) -> result.
    labels : dict
        Run key -> row label.
    objectives : dict
        Run key -> the :class:`tmrac.Objective` of a tube run, ``None`` for the classical runs.
    references : dict
        Run key -> the ``r`` given to :func:`tmrac.simulate` (a number, or (N, m) samples).
    pieces : tuple of int
        Steps where the pieces of constant r start (``(0,)``; Example 3 ``(0, 10000)``).
    metrics : dict
        Run key -> :func:`effort_metrics`.
    goal : (float, float) or None
        ``(peak |u|, ∫u² total)`` the preference run must not exceed (:data:`EFFORT_GOALS`).
    """

    name: str
    title: str
    runs: dict
    labels: dict
    objectives: dict
    references: dict
    pieces: tuple
    metrics: dict
    goal: tuple | None = None

    @property
    def dt(self) -> float:
        return float(next(iter(self.runs.values())).dt)

    def output(self, key) -> np.ndarray:
        """The output the settling time follows (:func:`study_output`) of run ``key``."""
        return study_output(self.runs[key])

    def goal_met(self) -> bool | None:
        """Whether run (d) reaches ``goal`` (None without a goal)."""
        if self.goal is None:
            return None
        m = self.metrics["preference"]
        return m["peak_abs_u"] <= self.goal[0] and m["effort_total"] <= self.goal[1]

    def table(self) -> str:
        """The study table: one row per run; ∫‖u‖² for several inputs; one settling time
        per piece of r."""
        mimo = any(np.ndim(res.u) == 2 for res in self.runs.values())
        sq = "‖u‖²" if mimo else "u²"
        starts = [k * self.dt for k in self.pieces]
        ts = [f"t_s {s:g} s" if len(starts) > 1 else "t_s [s]" for s in starts]
        head = (
            f"{'run':<36}{'peak |u|':>10}{f'∫{sq} 0-1 s':>13}{f'∫{sq} 0-2 s':>13}"
            f"{f'∫{sq} total':>13}{'peak |Δu|/dt':>14}" + "".join(f"{h:>12}" for h in ts)
        )
        lines = [head, "-" * len(head)]
        for key, label in self.labels.items():
            m = self.metrics[key]
            lines.append(
                f"{label:<36}{m['peak_abs_u']:>10.3f}{m['effort_1s']:>13.2f}"
                f"{m['effort_2s']:>13.2f}{m['effort_total']:>13.2f}{m['peak_rate']:>14.1f}"
                + "".join(f"{t:>12.3f}" for t in m["settling"])
            )
        if self.goal is not None:
            m = self.metrics["preference"]
            lines.append(
                f"goal of (d): peak |u| ≤ {self.goal[0]:g} and ∫{sq} ≤ {self.goal[1]:g}: "
                f"{'met' if self.goal_met() else 'NOT met'} ({m['peak_abs_u']:.3f}, "
                f"{m['effort_total']:.2f})"
            )
        return "\n".join(lines)

    def markdown(self) -> str:
        """:meth:`table` as a Markdown table (for the README)."""
        sq = "‖u‖²" if any(np.ndim(res.u) == 2 for res in self.runs.values()) else "u²"
        starts = [k * self.dt for k in self.pieces]
        ts = [f"t_s from {s:g} s" if len(starts) > 1 else "t_s [s]" for s in starts]
        cols = ["run", "peak \\|u\\|", f"∫{sq} 0–1 s", f"∫{sq} 0–2 s", f"∫{sq} total"]
        cols += ["peak \\|Δu\\|/dt", *ts]
        lines = ["| " + " | ".join(cols) + " |", "|" + "---|" + "---:|" * (len(cols) - 1)]
        for key, label in self.labels.items():
            m = self.metrics[key]
            cells = [label, f"{m['peak_abs_u']:.3f}", f"{m['effort_1s']:.2f}"]
            cells += [f"{m['effort_2s']:.2f}", f"{m['effort_total']:.2f}", f"{m['peak_rate']:.1f}"]
            cells += [f"{t:.3f}" for t in m["settling"]]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def rows(self) -> list:
        """One dict per run: ``example``, ``run``, ``label`` and the metrics (``settling_k``
        per piece), for a CSV."""
        out = []
        for key, label in self.labels.items():
            m = dict(self.metrics[key])
            settling = m.pop("settling")
            row = {"example": self.name, "run": key, "label": label, **m}
            row.update({f"settling_{i}": t for i, t in enumerate(settling)})
            out.append(row)
        return out


def _fmt_r(r):
    return _vec(r) if np.ndim(r) else f"{float(r):+g}"


def _study_example1(objectives, r, t_final, dt):
    p = EXAMPLE1
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final

    def run(tube, r_run, objective=None):
        plant, ctrl = _example1_loop(dt, tube=tube, objective=objective)
        return simulate(plant, ctrl, r=r_run, t_final=t_final)

    return _study(
        "example1",
        f"Example 1, r = {r:+g}, {t_final:g} s",
        run,
        float(r),
        objectives,
        lambda paper: float(r + paper.uc[-1]),
        (0,),
    )


def _study_example2(objectives, r, t_final, dt):
    p = EXAMPLE2
    r = p["r"] if r is None else r
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final

    def run(tube, r_run, objective=None):
        plant, ctrl = _example2_loop(dt, tube=tube, objective=objective)
        return simulate(plant, ctrl, r=r_run, t_final=t_final)

    return _study(
        "example2",
        f"Example 2, r = {r:+g}, {t_final:g} s",
        run,
        float(r),
        objectives,
        lambda paper: float(r + paper.uc[-1]),
        (0,),
    )


def _study_example3(objectives, t_final, dt):
    p = EXAMPLE3
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final
    r, k_switch = _example3_reference(t_final, dt)

    def run(tube, r_run, objective=None):
        plant, ctrl = _example3_loop(dt, tube=tube, objective=objective)
        return simulate(plant, ctrl, r=r_run, t_final=t_final)

    pieces = (0, k_switch) if 0 < k_switch < r.shape[0] else (0,)
    return _study(
        "example3",
        f"Example 3 (two inputs), r = {_vec(p['r_before'])} then {_vec(p['r_after'])} at "
        f"{p['t_switch']:g} s, {t_final:g} s",
        run,
        r,
        objectives,
        lambda paper: adjusted_reference(r, paper.uc, k_switch),
        pieces,
    )


def _study(name, title, run, r, objectives, adjust, pieces):
    """The runs (a)-(g): ``run(tube, r, objective)`` simulates one; ``adjust(tube run)`` is
    the adjusted r of a classical run that ends where that tube run ends ((b): the paper's
    comparison, from the run with ``u²``; (g): from the preference run)."""
    runs, refs, objs = {}, {}, {}
    runs["classical"], refs["classical"], objs["classical"] = run(False, r), r, None
    for key in ("paper", "preference", "rate", "preference_rate"):
        runs[key], refs[key], objs[key] = run(True, r, objectives[key]), r, objectives[key]
    r_adj = adjust(runs["paper"])
    runs["classical_adjusted"] = run(False, r_adj)
    refs["classical_adjusted"], objs["classical_adjusted"] = r_adj, None
    r_adj_d = adjust(runs["preference"])
    runs["classical_adjusted_d"] = run(False, r_adj_d)
    refs["classical_adjusted_d"], objs["classical_adjusted_d"] = r_adj_d, None
    order = list(STUDY_RUNS)
    runs = {k: runs[k] for k in order}
    o = objectives
    labels = dict(STUDY_RUNS)
    if np.ndim(r) == 0:
        labels["classical"] = f"(a) classical MRAC, r = {r:+g}"
        labels["classical_adjusted"] = f"(b) classical, adjusted r = {r_adj:+.4g}"
        labels["classical_adjusted_d"] = f"(g) classical, r of (d) = {r_adj_d:+.4g}"
    else:
        labels["classical_adjusted"] = "(b) classical, adjusted r (2 pieces)"
        labels["classical_adjusted_d"] = "(g) classical, r of (d) (2 pieces)"
    labels["preference"] = f"(d) preference W = {_g(o['preference'].W)}, nearest-zero"
    labels["rate"] = f"(e) rate R_Δ = {_g(o['rate'].R_rate)}"
    labels["preference_rate"] = "(f) preference + rate (d + e)"
    return EffortStudy(
        name=name,
        title=title,
        runs=runs,
        labels=labels,
        objectives={k: objs[k] for k in order},
        references={k: refs[k] for k in order},
        pieces=tuple(int(k) for k in pieces),
        metrics={k: effort_metrics(runs[k], pieces) for k in order},
        goal=EFFORT_GOALS.get(name),
    )


def _g(w):
    """A weight as written in a label: a number, or a matrix's diagonal if it is diagonal."""
    w = np.asarray(w, dtype=float)
    if w.ndim == 0:
        return f"{float(w):g}"
    if np.array_equal(w, np.diag(np.diag(w))) and np.all(np.diag(w) == w[0, 0]):
        return f"{w[0, 0]:g} I"
    return "matrix"


def effort_study(
    examples=("example1", "example2", "example3"),
    W=PREFERENCE_W,
    R_rate=RATE_WEIGHT,
    objectives=None,
    r1=3.0,
    t_final=None,
    dt=None,
) -> dict:
    """The effort study the paper did not make (issue #14): per example, seven runs.

    (a) classical MRAC at r; (b) classical MRAC at the adjusted r of the paper's comparison
    (``r + u_c(T)`` of run (c); Example 3: per piece of r, :func:`adjusted_reference`);
    (c) the paper's objective ``u²`` (``Objective()``; the tube run of
    :func:`example1`/:func:`example2`/:func:`example3`, bit for bit, and (b) their classical
    run); (d) the preference objective ``Objective(W=W, u_pref="nearest_zero")``: ``u_c``
    pulled toward ``clamp(−r, band)``, the admissible reference input nearest zero;
    (e) the rate-weighted objective ``Objective(R_rate=R_rate)``; (f) both terms;
    (g) classical MRAC at the adjusted r of run (d) (so it ends on the same, lower,
    reference as the preference objective: what (d) saves beyond choosing a lower
    reference). Example 3 runs the MIMO controller, the weights times I.

    Every run is numbered by :func:`effort_metrics`: peak ``|u|``, ``∫u² dt`` over the first
    second, the first two seconds and the run, peak ``|Δu|/dt``, and the settling time
    (:func:`settling_time`: the output stays within 2 % of its move over a piece of constant
    r, measured against where the piece ends).

    Parameters
    ----------
    examples : sequence of str
        Any of ``"example1"``, ``"example2"``, ``"example3"``.
    W, R_rate : float
        The weights of (d)-(f); defaults :data:`PREFERENCE_W`, :data:`RATE_WEIGHT`.
    objectives : dict, optional
        Replaces :func:`study_objectives` (keys ``paper``, ``preference``, ``rate``,
        ``preference_rate``).
    r1 : float
        Example 1's reference (the goals are for r = 3).
    t_final, dt : float, optional
        Override each example's horizon and step.

    Returns
    -------
    dict
        Example name -> :class:`EffortStudy`.
    """
    objectives = study_objectives(W, R_rate) if objectives is None else objectives
    builders = {
        "example1": lambda: _study_example1(objectives, r1, t_final, dt),
        "example2": lambda: _study_example2(objectives, None, t_final, dt),
        "example3": lambda: _study_example3(objectives, t_final, dt),
    }
    unknown = [e for e in examples if e not in builders]
    if unknown:
        raise ValueError(f"unknown example(s) {unknown}; choose from {list(builders)}")
    return {name: builders[name]() for name in examples}


def _goal_runs(objective):
    """Example 1 (r = 3) and Example 2 with ``objective``: name -> effort_metrics."""
    out = {}
    plant, ctrl = _example1_loop(EXAMPLE1["dt"], objective=objective)
    out["example1"] = effort_metrics(simulate(plant, ctrl, r=3.0, t_final=EXAMPLE1["t_final"]))
    plant, ctrl = _example2_loop(EXAMPLE2["dt"], objective=objective)
    res = simulate(plant, ctrl, r=EXAMPLE2["r"], t_final=EXAMPLE2["t_final"])
    out["example2"] = effort_metrics(res)
    return out


def _meets(metrics):
    return all(
        metrics[name]["peak_abs_u"] <= peak and metrics[name]["effort_total"] <= effort
        for name, (peak, effort) in EFFORT_GOALS.items()
    )


def preference_scan(values=PREFERENCE_SCAN):
    """How :data:`PREFERENCE_W` is chosen: Examples 1 (r = 3) and 2 with
    ``Objective(W=w, u_pref="nearest_zero")`` for each ``w`` of ``values``.

    Returns
    -------
    (rows, chosen)
        ``rows``: a list of ``(w, {example: effort_metrics}, meets the goals)``; ``chosen``:
        the smallest ``w`` that reaches :data:`EFFORT_GOALS` on both, or None.
    """
    from .objective import Objective

    rows = []
    for w in values:
        m = _goal_runs(Objective(W=w, u_pref="nearest_zero"))
        rows.append((float(w), m, _meets(m)))
    chosen = min((w for w, _, ok in rows if ok), default=None)
    return rows, chosen


def rate_scan(values=RATE_SCAN, W=PREFERENCE_W):
    """How :data:`RATE_WEIGHT` is chosen: Examples 1 (r = 3) and 2 with the preference +
    rate objective ``Objective(W=W, R_rate=ρ, u_pref="nearest_zero")`` for each ``ρ``.

    Returns
    -------
    (rows, chosen)
        ``rows``: a list of ``(ρ, {example: effort_metrics}, meets the goals)``; ``chosen``:
        among the ``ρ`` that keep :data:`EFFORT_GOALS`, the one with the least peak
        ``|Δu|/dt`` (the larger of the two examples'), or None.
    """
    from .objective import Objective

    rows = []
    for rho in values:
        m = _goal_runs(Objective(W=W, R_rate=rho, u_pref="nearest_zero"))
        rows.append((float(rho), m, _meets(m)))
    ok = [(max(v["peak_rate"] for v in m.values()), rho) for rho, m, good in rows if good]
    chosen = min(ok)[1] if ok else None
    return rows, chosen


def scan_table(rows, name, chosen) -> str:
    """A plain-text table of :func:`preference_scan` or :func:`rate_scan` rows."""
    head = (
        f"{name:>8}{'Ex1 peak':>10}{'Ex1 ∫u²':>10}{'Ex1 |Δu|/dt':>13}"
        f"{'Ex2 peak':>10}{'Ex2 ∫u²':>10}{'Ex2 |Δu|/dt':>13}{'goals':>7}"
    )
    lines = [head, "-" * len(head)]
    for w, m, ok in rows:
        e1, e2 = m["example1"], m["example2"]
        lines.append(
            f"{w:>8g}{e1['peak_abs_u']:>10.3f}{e1['effort_total']:>10.2f}{e1['peak_rate']:>13.1f}"
            f"{e2['peak_abs_u']:>10.3f}{e2['effort_total']:>10.2f}{e2['peak_rate']:>13.1f}"
            f"{'met' if ok else '-':>7}" + ("   <- chosen" if w == chosen else "")
        )
    return "\n".join(lines)


def write_study_csv(studies, path):
    """Every run's numbers of :func:`effort_study`, one CSV row per run (columns: example,
    run, label, the metrics, ``settling_0`` (and ``settling_1`` for two pieces of r))."""
    import csv

    rows = [row for study in studies.values() for row in study.rows()]
    fields = []
    for row in rows:
        fields += [k for k in row if k not in fields]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return path


def write_study_npz(study, path):
    """One example's study as an NPZ: ``t``, ``dt``, ``pieces``, and per run key ``K``:
    ``K_u``, ``K_uc``, ``K_r`` (what the run recorded), ``K_output`` (:func:`study_output`)
    and ``K_metrics`` (peak ``|u|``, ∫u² 0-1 s, 0-2 s, total, peak ``|Δu|/dt``, then the
    settling times)."""
    first = next(iter(study.runs.values()))
    arrays = {"t": first.t, "dt": study.dt, "pieces": np.array(study.pieces)}
    for key, res in study.runs.items():
        m = study.metrics[key]
        arrays[f"{key}_u"], arrays[f"{key}_uc"], arrays[f"{key}_r"] = res.u, res.uc, res.r
        arrays[f"{key}_output"] = study.output(key)
        arrays[f"{key}_metrics"] = np.array(
            [m[k] for k in ("peak_abs_u", "effort_1s", "effort_2s", "effort_total", "peak_rate")]
            + list(m["settling"])
        )
    np.savez(path, **arrays)
    return path


def run_effort_study(outdir="out", plot=True, examples=("example1", "example2", "example3")):
    """The effort study: print the weight scans and each example's table, write
    ``effort_study.csv`` (every run's numbers), ``effort_study.txt`` (what was printed),
    ``effort_study_EXAMPLE.npz`` (:func:`write_study_npz`) and, with ``plot``, one figure
    per example (PNG). Returns ``(studies, written)``."""
    rows, chosen = preference_scan()
    rrows, rchosen = rate_scan()
    notes = [
        "How the weights were chosen (Example 1 at r = 3 and Example 2, 10 s each; goals "
        + ", ".join(
            f"{name}: peak |u| ≤ {p:g} and ∫u² ≤ {e:g}" for name, (p, e) in EFFORT_GOALS.items()
        )
        + "):",
        "W of Objective(W, u_pref='nearest_zero'): the smallest that meets both goals",
        scan_table(rows, "W", chosen),
        "",
        f"R_rate of Objective(W={PREFERENCE_W:g}, R_rate, u_pref='nearest_zero'): the least "
        "peak |Δu|/dt (u_-1 = 0) among those that keep both goals",
        scan_table(rrows, "R_rate", rchosen),
        "",
    ]
    if chosen != PREFERENCE_W or rchosen != RATE_WEIGHT:  # the defaults are the scans' picks
        notes.append(
            f"(note: the scans pick W = {chosen}, R_rate = {rchosen}; the defaults are "
            f"W = {PREFERENCE_W:g}, R_rate = {RATE_WEIGHT:g})"
        )
    studies = effort_study(examples)
    text = "\n".join(notes) + "\n"
    for study in studies.values():
        text += (
            f"\n{study.title} (t_s: the output within {100 * SETTLING_BAND:g} % of its move "
            "over a piece of r)\n" + study.table() + "\n"
        )
    print(text)
    os.makedirs(outdir, exist_ok=True)
    written = [write_study_csv(studies, os.path.join(outdir, "effort_study.csv"))]
    path = os.path.join(outdir, "effort_study.txt")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    written.append(path)
    for name, study in studies.items():
        written.append(write_study_npz(study, os.path.join(outdir, f"effort_study_{name}.npz")))
    if plot:
        from . import plot as tplot

        for name, study in studies.items():
            fig = tplot.effort_study(study)
            _save(fig, outdir, f"effort_study_{name}.png", written)
            tplot.plt.close(fig)
    return studies, written


def _save(fig, outdir, name, written):
    path = os.path.join(outdir, name)
    fig.savefig(path, dpi=120)
    written.append(path)


def run_example1(outdir="out", plot=True):
    """Example 1 for r = +3 and r = -3: print the effort tables, write Figs. 2-4 (PNG)."""
    runs = {3.0: example1(r=3.0), -3.0: example1(r=-3.0)}
    for r, cmp in runs.items():
        print(f"Example 1, r = {r:+g} (classical run with adjusted r = {cmp.r_adjusted:+g})")
        print(cmp.table())
        print()
    written = []
    if plot:
        from . import plot as tplot  # matplotlib is optional

        os.makedirs(outdir, exist_ok=True)
        for fig_no, r in ((2, 3.0), (3, -3.0)):
            fig = tplot.tube_comparison(
                runs[r].tube, runs[r].classical, title=f"Example 1, r = {r:+g}"
            )
            _save(fig, outdir, f"fig{fig_no}_example1_r{r:+g}.png", written)
        fig = tplot.regressor_and_gains(
            runs[3.0].tube, title="Fig. 4, Example 1 (tube run, r = +3)"
        )
        _save(fig, outdir, "fig4_example1_regressor_gains.png", written)
    return runs, written


def run_example2(outdir="out", plot=True):
    """Example 2: print the effort table (∫u² over the first 2 s too), write Fig. 5 (PNG)."""
    cmp = example2()
    print(f"Example 2, r = {cmp.r:+g} (classical run with adjusted r = {cmp.r_adjusted:+g})")
    print(cmp.table())
    print(
        f"∫u² over 0-2 s: tube {cmp.tube.effort(2.0):.4f}, "
        f"classical {cmp.classical.effort(2.0):.4f}"
    )
    print()
    written = []
    if plot:
        from . import plot as tplot

        os.makedirs(outdir, exist_ok=True)
        fig = tplot.tube_comparison(cmp.tube, cmp.classical, title="Example 2, r = -2")
        _save(fig, outdir, "fig5_example2.png", written)
        fig = tplot.regressor_and_gains(cmp.tube, title="Example 2 (tube run, r = -2)")
        _save(fig, outdir, "example2_regressor_gains.png", written)
    return cmp, written


def _vec(v):
    return "[" + ", ".join(f"{x:+.4g}" for x in np.atleast_1d(v)) + "]"


def run_example3(outdir="out", plot=True):
    """Example 3 (SPEC §9, two inputs): print the effort table (and ∫‖u‖² over the second
    after the step of r), write one figure per axis and the gains figure (PNG)."""
    cmp = example3()
    p = EXAMPLE3
    ts = cmp.t_switch
    print(
        f"Example 3, r = {_vec(p['r_before'])} for t < {ts:g} s, then {_vec(p['r_after'])} "
        f"(two inputs, box [{p['tube'][0]:g}, {p['tube'][1]:g}] on each)"
    )
    print(
        f"classical run with adjusted r = r + u_c: {_vec(cmp.r_adjusted[0])} before "
        f"{ts:g} s (u_c({ts:g}⁻) = {_vec(cmp.uc_switch)}), {_vec(cmp.r_adjusted[-1])} after "
        f"(u_c(T) = {_vec(cmp.uc_final)})"
    )
    print(cmp.table())
    after = {
        name: res.effort(ts + 1.0) - res.effort(ts)
        for name, res in (("tube", cmp.tube), ("classical", cmp.classical))
    }
    print(
        f"∫‖u‖² over {ts:g}-{ts + 1:g} s (after the step of r): tube {after['tube']:.4f}, "
        f"classical {after['classical']:.4f}"
    )
    print()
    written = []
    if plot:
        from . import plot as tplot

        os.makedirs(outdir, exist_ok=True)
        for i in range(cmp.tube.inputs):
            fig = tplot.mimo_comparison(
                cmp.tube,
                cmp.classical,
                inputs=[i],
                names=("q_1", "q_2"),
                title=f"Example 3, axis {i + 1}: tube vs classical MRAC (adjusted r)",
            )
            _save(fig, outdir, f"example3_axis{i + 1}.png", written)
        fig = tplot.regressor_and_gains(cmp.tube, title="Example 3 (tube run)")
        _save(fig, outdir, "example3_regressor_gains.png", written)
    return cmp, written


# --- Example 4: wing rock (SPEC §11, issue #15) -------------------------------------------------

#: SPEC §11, Example 4: roll angle and rate ``x = [φ, p]`` of a slender delta wing,
#: ``ẋ = A x + B L_δ (u + W*ᵀ ϕ(x))`` with ``W* = W_scaled / L_δ`` (the weights of Simulink's
#: wing-rock example, divided by ``L_δ``); the reference, gains and run of SPEC §11.
EXAMPLE4 = dict(
    A=((0.0, 1.0), (0.0, 0.0)),
    B=((0.0,), (1.0,)),
    L_delta=3.0,
    W_scaled=(0.8, 0.2314, 0.6918, -0.6245, 0.0095, 0.0214),
    A_r=((0.0, 1.0), (-4.0, -2.0)),
    B_r=((0.0,), (4.0,)),
    x0=(0.5, 0.0),
    Q=1.0,  # Q = I
    gamma_i=10.0,  # Γ_I = 10 I
    gamma_p=0.5,  # Γ_p = 0.5 I
    gamma_c=1.0,
    eps=0.5,
    tube=(-0.3, 0.3),
    dt=1e-3,
    t_final=30.0,
    r_pieces=((0.0, 0.0), (5.0, 1.0), (15.0, -1.0), (25.0, 0.0)),  # (from t [s], r)
    rms_from=5.0,  # the tracking error is measured from here (after the first transient)
    substeps=10,  # RK4 substeps per controller step
)

#: The basis ``ϕ(x) = [1, φ, p, |φ| p, |p| p, φ³]`` of SPEC §11 after its constant: each
#: term's ``(powers, abs_powers)`` of ``x = [φ, p]`` (:class:`tmrac.Basis`).
WING_ROCK_MONOMIALS = (
    ((1, 0), (0, 0)),  # φ
    ((0, 1), (0, 0)),  # p
    ((0, 1), (1, 0)),  # |φ| p
    ((0, 1), (0, 1)),  # |p| p
    ((3, 0), (0, 0)),  # φ³
)
#: The names of the basis terms, in the basis's order (TeX without $).
WING_ROCK_TERMS = ("1", r"\phi", "p", r"|\phi|\,p", "|p|\\,p", r"\phi^3")
#: The runs of :func:`example4`, in table order: key -> label.
WING_ROCK_RUNS = {
    "tube": "tube ±0.3, basis",
    "tube_linear": "tube ±0.3, no basis",
    "classical": "classical, basis",
    "classical_linear": "classical, no basis",
}
#: The open loop (u = 0) is followed until ‖x‖ leaves this bound (or until T).
OPEN_LOOP_BOUND = 1e3


def wing_rock_basis():
    """The basis of Example 4, :math:`\\phi(x) = [1, φ, p, |φ| p, |p| p, φ^3]` (p = 6)."""
    from .basis import Basis

    return Basis(constant=True, monomials=[(a, b) for a, b in WING_ROCK_MONOMIALS])


def wing_rock_weights() -> np.ndarray:
    """``W*`` (6,) of Example 4: ``W_scaled / L_δ``."""
    p = EXAMPLE4
    return np.asarray(p["W_scaled"], dtype=float) / p["L_delta"]


def wing_rock_ideal_gains() -> np.ndarray:
    """An ideal ``Θ*`` (9,) of Example 4's regressor ``ω = [x; ϕ(x); r]``:
    ``[K_x*; −W*; K_r*]`` with ``A + B L_δ K_x*ᵀ = A_r`` (``K_x* = [−4/3, −2/3]``) and
    ``B L_δ K_r* = B_r`` (``K_r* = 4/3``).

    Not the only one: ``φ`` and ``p`` are both states and basis terms, so only the sums
    ``Θ_x,i + Θ_ϕ,i`` of their two rows are fixed (``K_x,i* − W*_i``).
    """
    p = EXAMPLE4
    A, A_r = np.asarray(p["A"], dtype=float), np.asarray(p["A_r"], dtype=float)
    B, B_r = np.asarray(p["B"], dtype=float), np.asarray(p["B_r"], dtype=float)
    BL = B * p["L_delta"]
    K_x = np.linalg.lstsq(BL, A_r - A, rcond=None)[0][0]
    K_r = np.linalg.lstsq(BL, B_r, rcond=None)[0][0]
    return np.concatenate([K_x, -wing_rock_weights(), K_r])


def wing_rock_plant(substeps=None):
    """Example 4's plant, :class:`tmrac.NonlinearPlant` (RK4 in C++, ``substeps`` per step)."""
    from .models import NonlinearPlant

    p = EXAMPLE4
    return NonlinearPlant(
        A=p["A"],
        B=np.asarray(p["B"], dtype=float) * p["L_delta"],
        basis=wing_rock_basis(),
        W=wing_rock_weights(),
        x0=p["x0"],
        substeps=p["substeps"] if substeps is None else substeps,
    )


def _example4_controller(dt, tube=True, basis=True):
    """Example 4's controller: the tube (or, ``tube=False``, classical MRAC), with the basis
    or (``basis=False``) with the linear regressor ``ω = [x; r]``."""
    p = EXAMPLE4
    ref = ReferenceModel(A=p["A_r"], B=p["B_r"])
    gains = dict(dt=dt, Q=p["Q"], gamma_i=p["gamma_i"], gamma_p=p["gamma_p"], B=p["B"])
    if basis:
        gains["basis"] = wing_rock_basis()
    if not tube:
        return StateFeedbackTMRAC(ref, tube=None, **gains)
    return StateFeedbackTMRAC(ref, tube=p["tube"], gamma_c=p["gamma_c"], eps=p["eps"], **gains)


def example4_reference(t_final=None, dt=None):
    """Example 4's r on the grid simulate steps on: ``(r (N,), starts)``, ``starts`` the
    first step of each piece of constant r (0 until 5 s, 1 until 15 s, −1 until 25 s, then 0)."""
    p = EXAMPLE4
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final
    n_steps = int(round(t_final / dt))
    t = np.arange(n_steps) * dt
    r = np.zeros(n_steps)
    starts = []
    for t0, value in p["r_pieces"]:
        k0 = int(np.count_nonzero(t < t0))
        if k0 < n_steps:
            r[k0:] = value
            if not starts or k0 > starts[-1]:
                starts.append(k0)
    return r, tuple(starts)


def piecewise_adjusted_reference(r, uc, starts):
    """The classical run's reference for an r constant on pieces beginning at ``starts``:
    each piece plus the tube run's ``u_c`` at the piece's last step (the paper's "adjusted
    r", per piece; two pieces are :func:`adjusted_reference`)."""
    r = np.asarray(r, dtype=float)
    uc = np.asarray(uc, dtype=float)
    out = np.array(r, dtype=float)
    edges = list(starts) + [r.shape[0]]
    for k0, k1 in zip(edges[:-1], edges[1:]):
        if k1 > k0:
            out[k0:k1] += uc[k1 - 1]
    return out


@dataclass(frozen=True)
class WingRockOpenLoop:
    """Example 4 with ``u = 0``: ``x`` (N, 2) at ``t`` (N,), classical RK4 (the controller's
    step, :data:`EXAMPLE4`'s substeps) until ``‖x‖`` leaves ``bound`` or T.
    ``t_escape`` is the first ``t`` with ``‖x‖ > bound`` (None if it stays inside)."""

    t: np.ndarray
    x: np.ndarray
    t_escape: float | None
    bound: float


def wing_rock_open_loop(t_final=None, dt=None, bound=OPEN_LOOP_BOUND) -> WingRockOpenLoop:
    """Example 4's plant without control (``u = 0``) from ``x(0) = [0.5, 0]``: it diverges
    (the constant term ``0.8`` and ``φ³`` drive it to a finite escape, ‖x‖ > 10³ at about
    8.2 s). The same RK4 as :class:`tmrac.NonlinearPlant` (:data:`EXAMPLE4`'s ``substeps``
    per ``dt``), written out in Python floats for this plant (no controller runs)."""
    p = EXAMPLE4
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final
    n_steps = int(round(t_final / dt))
    w = wing_rock_weights() * p["L_delta"]  # B L_δ W*ᵀ ϕ(x): the second row only
    w0, w1, w2, w3, w4, w5 = (float(v) for v in w)

    def f(x1, x2):
        return x2, w0 + w1 * x1 + w2 * x2 + w3 * abs(x1) * x2 + w4 * abs(x2) * x2 + w5 * x1**3

    sub = int(p["substeps"])
    h = dt / sub
    x1, x2 = (float(v) for v in p["x0"])
    xs = [(x1, x2)]
    t_escape = None
    for k in range(n_steps):
        for _ in range(sub):
            a1, a2 = f(x1, x2)
            b1, b2 = f(x1 + 0.5 * h * a1, x2 + 0.5 * h * a2)
            c1, c2 = f(x1 + 0.5 * h * b1, x2 + 0.5 * h * b2)
            d1, d2 = f(x1 + h * c1, x2 + h * c2)
            x1 += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            x2 += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        xs.append((x1, x2))
        if not (x1 * x1 + x2 * x2 <= bound * bound):
            t_escape = (k + 1) * dt
            break
    x = np.array(xs)
    return WingRockOpenLoop(t=np.arange(x.shape[0]) * dt, x=x, t_escape=t_escape, bound=bound)


def wing_rock_metrics(res, rms_from=None) -> dict:
    """Example 4's numbers of one run: ``rms_e`` (RMS of ‖e‖ over ``t ≥ rms_from``, default
    5 s), ``max_e`` (the largest ‖e‖ there), ``effort`` (∫u² dt over the run), ``peak_abs_u``
    and ``final_e`` (‖e(T)‖)."""
    rms_from = EXAMPLE4["rms_from"] if rms_from is None else rms_from
    e = np.linalg.norm(np.asarray(res.e).reshape(res.e.shape[0], -1), axis=1)
    after = np.asarray(res.t) >= rms_from - 1e-12
    return {
        "rms_e": float(np.sqrt(np.mean(e[after] ** 2))),
        "max_e": float(np.max(e[after])),
        "effort": res.effort(),
        "peak_abs_u": float(np.max(np.abs(res.u))),
        "final_e": float(e[-1]),
    }


@dataclass(frozen=True)
class WingRockResult:
    """Example 4's runs (:func:`example4`).

    ``runs``: key of :data:`WING_ROCK_RUNS` -> :class:`MimoSimulationResult` (one input: ``u``
    (N,), ``theta`` (N, 9) with the basis, (N, 3) without, ``phi`` (N, 6) or None).
    ``r`` the tube runs' reference; ``r_adjusted[key]`` each classical run's (the adjusted r
    of its tube run, per piece); ``starts`` the first step of each piece of r.
    """

    runs: dict
    r: np.ndarray
    r_adjusted: dict
    starts: tuple
    open_loop: WingRockOpenLoop
    W_star: np.ndarray  #: (6,) the plant's W*
    theta_star: np.ndarray  #: (9,) an ideal Θ* (:func:`wing_rock_ideal_gains`)
    rms_from: float

    @property
    def tube(self):
        """The tube run with the basis (the example's main run)."""
        return self.runs["tube"]

    @property
    def classical(self):
        """Classical MRAC with the basis, at the adjusted r."""
        return self.runs["classical"]

    def metrics(self) -> dict:
        """Run key -> :func:`wing_rock_metrics`."""
        return {key: wing_rock_metrics(res, self.rms_from) for key, res in self.runs.items()}

    def table(self) -> str:
        """RMS and largest ‖e‖ after ``rms_from``, ∫u², peak ``|u|``, final ‖e‖ of each run."""
        a = self.rms_from
        head = (
            f"{'run':<22}{f'RMS ‖e‖ t≥{a:g}s':>16}{f'max ‖e‖ t≥{a:g}s':>16}{'∫u² dt':>10}"
            f"{'peak |u|':>10}{'final ‖e‖':>11}"
        )
        lines = [head, "-" * len(head)]
        for key, m in self.metrics().items():
            lines.append(
                f"{WING_ROCK_RUNS.get(key, key):<22}{m['rms_e']:>16.4f}{m['max_e']:>16.4f}"
                f"{m['effort']:>10.3f}{m['peak_abs_u']:>10.3f}{m['final_e']:>11.2e}"
            )
        return "\n".join(lines)


def example4(t_final=None, dt=None, substeps=None) -> WingRockResult:
    """Example 4 (SPEC §11): wing rock, with and without the basis, tube and classical.

    Plant ``x = [φ, p]``, ``ẋ = A x + B L_δ (u + W*ᵀ ϕ(x))``, ``A = [[0, 1], [0, 0]]``,
    ``B = [0; 1]``, ``L_δ = 3``, ``ϕ(x) = [1, φ, p, |φ| p, |p| p, φ³]``,
    ``W* = [0.8, 0.2314, 0.6918, −0.6245, 0.0095, 0.0214] / 3``, ``x(0) = [0.5, 0]``,
    simulated by RK4 (10 substeps per step, in C++). Reference ``A_r = [[0, 1], [−4, −2]]``,
    ``B_r = [0; 4]``; ``Q = I, Γ_I = 10 I, Γ_p = 0.5 I, γ_c = 1, ε = 0.5``, band ``±0.3``,
    ``dt = 1e-3``, ``T = 30 s``, ``r = 0`` until 5 s, then 1 until 15 s, −1 until 25 s, then 0.

    Four runs: the tube controller with the basis (``ω = [x; ϕ(x); r]``) and without it
    (``ω = [x; r]``), and classical MRAC of each at the adjusted r of its tube run
    (:func:`piecewise_adjusted_reference`: each piece of r plus ``u_c`` at its last step).
    Also the open loop (:func:`wing_rock_open_loop`).
    """
    p = EXAMPLE4
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final
    plant = wing_rock_plant(substeps)
    r, starts = example4_reference(t_final, dt)
    runs, adjusted = {}, {}
    for key, basis in (("", True), ("_linear", False)):
        tube = simulate(plant, _example4_controller(dt, True, basis), r=r, t_final=t_final)
        r_adj = piecewise_adjusted_reference(r, tube.uc, starts)
        ctrl = _example4_controller(dt, False, basis)
        runs["tube" + key] = tube
        runs["classical" + key] = simulate(plant, ctrl, r=r_adj, t_final=t_final)
        adjusted["classical" + key] = r_adj
    runs = {k: runs[k] for k in WING_ROCK_RUNS}
    return WingRockResult(
        runs=runs,
        r=r,
        r_adjusted=adjusted,
        starts=starts,
        open_loop=wing_rock_open_loop(t_final, dt),
        W_star=wing_rock_weights(),
        theta_star=wing_rock_ideal_gains(),
        rms_from=float(p["rms_from"]),
    )


def run_example4(outdir="out", plot=True):
    """Example 4 (SPEC §11, wing rock): print the table of the four runs, what the basis
    buys and the open loop; write ``example4_wing_rock.png`` (roll angle and rate against the
    reference and the tube edges, ``|u|`` tube vs classical), ``example4_basis.png`` (with and
    without the basis), ``example4_weights.png`` (the learned weights against −W*) and
    ``example4_open_loop.png``. Returns ``(result, written)``."""
    res = example4()
    p = EXAMPLE4
    m = res.metrics()
    lo, hi = p["tube"]
    print(
        "Example 4, wing rock (SPEC §11): x = [φ, p], x(0) = [0.5, 0], r = "
        + ", ".join(f"{v:g} from {t0:g} s" for t0, v in p["r_pieces"])
        + f"; band [{lo:g}, {hi:g}]; classical runs at the adjusted r of their tube run"
    )
    print(res.table())
    with_b, without = m["tube"], m["tube_linear"]
    print(
        f"what the basis buys (tube runs): RMS ‖e‖ after {res.rms_from:g} s "
        f"{with_b['rms_e']:.4f} vs {without['rms_e']:.4f} without "
        f"({100 * (1 - with_b['rms_e'] / without['rms_e']):.0f} % less), ∫u² "
        f"{with_b['effort']:.3f} vs {without['effort']:.3f}"
    )
    ol = res.open_loop
    if ol.t_escape is not None:
        print(f"open loop (u = 0): ‖x‖ > {ol.bound:g} at t = {ol.t_escape:.3f} s")
    else:
        print(f"open loop (u = 0): ‖x(T)‖ = {np.linalg.norm(ol.x[-1]):.3g}")
    print()
    written = []
    if plot:
        from . import plot as tplot

        os.makedirs(outdir, exist_ok=True)
        figures = (
            (
                "example4_wing_rock.png",
                tplot.wing_rock(
                    res.tube,
                    res.classical,
                    title="Example 4, wing rock: tube (basis) vs classical MRAC (adjusted r)",
                ),
            ),
            (
                "example4_basis.png",
                tplot.wing_rock_basis(
                    res.runs,
                    labels=WING_ROCK_RUNS,
                    rms_from=res.rms_from,
                    title="Example 4: with and without the basis",
                ),
            ),
            (
                "example4_weights.png",
                tplot.wing_rock_weights(
                    res.tube,
                    res.theta_star,
                    terms=WING_ROCK_TERMS,
                    title="Example 4 (tube run): learned weights against −W*",
                ),
            ),
            (
                "example4_open_loop.png",
                tplot.wing_rock_open_loop(
                    ol.t, ol.x, res.tube, title="Example 4: open loop (u = 0) against the tube run"
                ),
            ),
        )
        for name, fig in figures:
            _save(fig, outdir, name, written)
            tplot.plt.close(fig)
    return res, written


def main(argv=None) -> int:
    """``python -m tmrac.examples {example1,example2,example3,all,effort_study} [--outdir DIR]
    [--no-plot]`` (``all``: the three examples; ``effort_study``: :func:`run_effort_study`)."""
    parser = argparse.ArgumentParser(
        prog="python -m tmrac.examples",
        description="tmrac: the paper's examples (Example 1: Figs. 2-4, Example 2: Fig. 5) "
        "and Example 3 (two inputs, SPEC §9)",
    )
    parser.add_argument(
        "example",
        choices=["example1", "example2", "example3", "example4", "all", "effort_study"],
        nargs="?",
        default="all",
        help="which example to run (default: all three; example4: wing rock, SPEC §11; "
        "effort_study: the objectives compared on all three, issue #14)",
    )
    parser.add_argument("--outdir", default="out", help="where the PNG figures go (default: out)")
    parser.add_argument("--no-plot", action="store_true", help="print the tables only")
    args = parser.parse_args(argv)
    written = []
    if args.example == "effort_study":
        written += run_effort_study(args.outdir, not args.no_plot)[1]
    if args.example in ("example1", "all"):
        written += run_example1(args.outdir, not args.no_plot)[1]
    if args.example in ("example2", "all"):
        written += run_example2(args.outdir, not args.no_plot)[1]
    if args.example in ("example3", "all"):
        written += run_example3(args.outdir, not args.no_plot)[1]
    if args.example == "example4":
        written += run_example4(args.outdir, not args.no_plot)[1]
    for path in written:
        print("wrote", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
