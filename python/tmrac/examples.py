"""The paper's examples, set up exactly as SPEC §6 fixes them."""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass

from .controllers import OutputFeedbackTMRAC, StateFeedbackTMRAC
from .models import LinearPlant, ReferenceModel
from .simulation import SimulationResult, simulate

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
    """A plain-text table of :meth:`tmrac.SimulationResult.summary` for named runs."""
    head = f"{'run':<12}{'peak |u|':>12}{'∫u² 0-1 s':>14}{'∫u² total':>14}{'final |e|':>12}"
    lines = [head, "-" * len(head)]
    for name, res in results.items():
        s = res.summary()
        lines.append(
            f"{name:<12}{s['peak_abs_u']:>12.4f}{s['effort_1s']:>14.4f}"
            f"{s['effort_total']:>14.4f}{s['final_abs_e']:>12.2e}"
        )
    return "\n".join(lines)


def example1(r=3.0, t_final=None, dt=None) -> ComparisonResult:
    """Example 1 (Section 3.4): scalar unstable plant, tube run and classical run.

    Plant ``y' = y + 0.5 u``, reference ``y_r' = -5 y_r + 2 u_r``, tube ``[-1, 1]``,
    ``Γ_I = 9, Γ_p = 0.6, γ_c = 1, ε = 0.5, Q = 5`` (so ``S = e``), ``y(0) = 0``,
    ``dt = 1e-3``, ``T = 10 s``. The classical run uses ``r + u_c(T)`` of the tube run.
    """
    p = EXAMPLE1
    dt = p["dt"] if dt is None else dt
    t_final = p["t_final"] if t_final is None else t_final
    ref = ReferenceModel(A=[[p["a_r"]]], b=[p["b_r"]])
    plant = LinearPlant(A=[[p["a"]]], b=[p["b"]], x0=[p["y0"]])
    gains = dict(gamma_i=p["gamma_i"], gamma_p=p["gamma_p"], Q=p["Q"])
    tube_ctrl = StateFeedbackTMRAC(
        ref, dt=dt, tube=p["tube"], gamma_c=p["gamma_c"], eps=p["eps"], **gains
    )
    tube = simulate(plant, tube_ctrl, r=r, t_final=t_final)
    r_adjusted = float(r + tube.uc[-1])
    classical_ctrl = StateFeedbackTMRAC(ref, dt=dt, tube=None, **gains)
    classical = simulate(plant, classical_ctrl, r=r_adjusted, t_final=t_final)
    return ComparisonResult(tube=tube, classical=classical, r=float(r), r_adjusted=r_adjusted)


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
    ref = ReferenceModel.from_transfer_function(p["ref_num"], p["ref_den"])
    plant = LinearPlant.from_transfer_function(
        [p["kp"], p["kp"] * p["b0"]], [1.0, p["a1"], p["a0"]]
    )
    common = dict(order=2, lam=p["lam"], dt=dt, gamma_i=p["gamma_i"], gamma_p=p["gamma_p"])
    tube_ctrl = OutputFeedbackTMRAC(
        ref, tube=p["tube"], gamma_c=p["gamma_c"], eps=p["eps"], **common
    )
    tube = simulate(plant, tube_ctrl, r=r, t_final=t_final)
    r_adjusted = float(r + tube.uc[-1])
    classical = simulate(
        plant, OutputFeedbackTMRAC(ref, tube=None, **common), r=r_adjusted, t_final=t_final
    )
    return ComparisonResult(tube=tube, classical=classical, r=float(r), r_adjusted=r_adjusted)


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


def main(argv=None) -> int:
    """``python -m tmrac.examples {example1,example2,all} [--outdir DIR] [--no-plot]``."""
    parser = argparse.ArgumentParser(
        prog="python -m tmrac.examples",
        description="tmrac: the paper's examples (Example 1: Figs. 2-4, Example 2: Fig. 5)",
    )
    parser.add_argument(
        "example",
        choices=["example1", "example2", "all"],
        nargs="?",
        default="all",
        help="which example to run (default: all)",
    )
    parser.add_argument("--outdir", default="out", help="where the PNG figures go (default: out)")
    parser.add_argument("--no-plot", action="store_true", help="print the tables only")
    args = parser.parse_args(argv)
    written = []
    if args.example in ("example1", "all"):
        written += run_example1(args.outdir, not args.no_plot)[1]
    if args.example in ("example2", "all"):
        written += run_example2(args.outdir, not args.no_plot)[1]
    for path in written:
        print("wrote", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
