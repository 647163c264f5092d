"""Example 1 with an actuator limit: hedging on vs off (tests/test_robust_behaviour.py (c)).

Plant y' = y + 0.5 u (unstable), reference y_r' = -5 y_r + 2 u_r, tube [-1, 1], the gains of
SPEC §6, r = 3, and |u| <= u_max = 3.5 (the unconstrained run peaks at |u| = 5.5). Three
runs: no limit; the limit with hedging (the protection: the reference model is moved by what
the actuator could not deliver, so the adaptation does not wind up); the limit without it.
The figure has one column per limited run (the unconstrained run drawn faintly in both):
y and y_r; u and u_command; theta.

Usage: python examples/robust_saturation.py [--outdir DIR] [--u-max U] [--r R] [--t-final T]
"""

import argparse
import os
import sys

import numpy as np

import tmrac


def controller(**kw):
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    args = dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, gamma_c=1.0, eps=0.5, Q=5.0)
    args.update(kw)
    return tmrac.StateFeedbackTMRAC(ref, **args)


def run(r, t_final, u_max):
    plant = tmrac.LinearPlant(A=[[1.0]], b=[0.5])
    free = tmrac.simulate(plant, controller(), r, t_final)
    limited = {
        hedge: tmrac.simulate(plant, controller(u_max=u_max, hedge=hedge), r, t_final, max_abs=1e3)
        for hedge in (True, False)
    }
    return free, limited


def table(free, limited, u_max):
    rows = [("no limit", free)] + [
        (f"|u|<={u_max:g}, hedge={h}", limited[h]) for h in (True, False)
    ]
    head = (
        f"{'run':<24}{'peak|u|':>9}{'peak|u_cmd|':>13}{'sat. steps':>12}{'peak|theta|':>13}"
        f"{'peak y':>9}{'max|e|':>9}{'|e(T)|':>10}"
    )
    lines = [head, "-" * len(head)]
    for name, res in rows:
        u_cmd = res.ua + res.uc
        y = res.x[:, 0]
        lines.append(
            f"{name:<24}{np.abs(res.u).max():>9.3f}{np.abs(u_cmd).max():>13.3f}"
            f"{int(np.sum(np.abs(u_cmd) > np.abs(res.u))):>12d}"
            f"{np.abs(res.theta).max():>13.3f}{np.abs(y).max():>9.3f}"
            f"{np.abs(res.e[:, 0]).max():>9.3f}{abs(res.e[-1, 0]):>10.1e}"
        )
    return "\n".join(lines)


def figure(free, limited, u_max, r):
    import matplotlib.pyplot as plt

    from tmrac import plot  # noqa: F401  (selects a non-interactive backend when headless)

    fig, axes = plt.subplots(3, 2, sharex=True, sharey="row", figsize=(11, 8))
    t = free.t
    for col, hedge in enumerate((True, False)):
        res = limited[hedge]
        ax_y, ax_u, ax_th = axes[:, col]
        ax_y.plot(t, free.x[:, 0], color="0.7", lw=1.0, label="$y$, no limit")
        ax_y.plot(t, res.xr[:, 0], "r--", lw=1.2, label="$y_r$ (hedged)" if hedge else "$y_r$")
        ax_y.plot(t, res.x[:, 0], "b", lw=1.2, label="$y$")
        ax_y.set_title(
            f"$|u| \\leq {u_max:g}$, " + ("with hedging" if hedge else "without hedging")
        )
        u_cmd = res.ua + res.uc
        ax_u.plot(t, free.u, color="0.7", lw=1.0, label="$u$, no limit")
        ax_u.plot(t, u_cmd, color="tab:orange", lw=1.2, label="$u_{command}$")
        ax_u.plot(t, res.u, "b", lw=1.2, label="$u$ (applied)")
        for s in (-1, 1):
            ax_u.axhline(s * u_max, color="k", lw=0.8, ls=":")
        for i, name in enumerate(("\\theta_x", "\\theta_r")):
            ax_th.plot(
                t, free.theta[:, i], color="0.7", lw=1.0, label="no limit" if i == 0 else None
            )
            ax_th.plot(t, res.theta[:, i], lw=1.2, label=f"${name}$")
        ax_th.plot(t, res.theta_c, lw=1.0, ls="--", label="$\\theta_c$")
        ax_th.set_xlabel("t [s]")
        for ax in (ax_y, ax_u, ax_th):
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize=8)
    axes[0, 0].set_ylabel("output")
    axes[1, 0].set_ylabel("control")
    axes[2, 0].set_ylabel("gains")
    fig.suptitle(f"Example 1 (tube [-1, 1], r = {r:+g}) with an actuator limit")
    fig.tight_layout()
    return fig


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--outdir", default="out", help="where to write the PNG (default: out/)")
    p.add_argument("--u-max", type=float, default=3.5)
    p.add_argument("--r", type=float, default=3.0)
    p.add_argument("--t-final", type=float, default=5.0)
    args = p.parse_args(argv)
    free, limited = run(args.r, args.t_final, args.u_max)
    print(table(free, limited, args.u_max))
    os.makedirs(args.outdir, exist_ok=True)
    fig = figure(free, limited, args.u_max, args.r)
    path = os.path.join(args.outdir, "robust_saturation.png")
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
