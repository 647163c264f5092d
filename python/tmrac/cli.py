"""The ``tmrac`` command: the paper's examples and runs described by TOML files.

::

    tmrac example1 [--outdir DIR] [--no-plot]    Example 1 (r = +3 and -3), Figs. 2-4
    tmrac example2 [--outdir DIR] [--no-plot]    Example 2, Fig. 5
    tmrac example3 [--outdir DIR] [--no-plot]    Example 3 (two inputs, SPEC §9), per axis
    tmrac example4 [--outdir DIR] [--no-plot]    Example 4 (wing rock, SPEC §11): basis vs none
    tmrac run CONFIG.toml [--outdir DIR] [--no-plot]
    tmrac compare CONFIG.toml [--outdir DIR] [--no-plot]
    tmrac export-fmu CONFIG.toml [-o FILE.fmu]   the config's controller as an FMI 2.0 FMU
    tmrac sweep CONFIG.toml [--scheduler local|ADDRESS|threads] [--workers N] [--chunk-size K]
          [--format nc|parquet] [--outdir DIR]   the [sweep] on a Dask cluster (tmrac.sweep)
    tmrac compare-objectives [--example NAME ...] [--full] [--outdir DIR] [--no-plot]
                                                 the effort study of the objectives (SPEC §10)

Every command prints its effort table and writes, per run, ``NAME.npz`` (every recorded
array of the result, plus ``dt``, ``tube``, ``record_every``) and ``NAME.csv`` (one row per
recorded step, a header naming the columns; an ``(N, k)`` array ``x`` gives columns
``x_0 .. x_{k-1}``), and PNG figures unless ``--no-plot``. Progress goes to stderr.

Exit status: 0 on success, 2 for a bad command line or config file (one line on stderr
naming the key and line; also a run too large for memory, see
``tmrac.simulation.memory_limit()``), 1 when a simulation fails (diverges or leaves
``max_abs``), 130 on Ctrl-C (one line, ``tmrac: interrupted``).
Also runnable as ``python -m tmrac.cli``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

from . import __version__
from ._core import InvalidParameterError, SimulationError
from .config import ConfigError, load_config

__all__ = ["main", "result_columns", "write_result"]


class _UsageError(Exception):
    pass


def _make_outdir(path):
    """--outdir made before any run, so that a path it cannot be is a usage error (exit 2)."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise _UsageError(f"tmrac: error: --outdir {path}: {exc.strerror or exc}") from exc


def _at_least_one(text):
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (and exit 2) like a config error."""

    def error(self, message):
        raise _UsageError(f"{self.prog}: {message} (see --help)")


def _progress(args, message):
    if not args.quiet:
        print(f"tmrac: {message}", file=sys.stderr, flush=True)


# --- writing results ----------------------------------------------------------------------------


def result_columns(res):
    """``(names, columns)`` of a SimulationResult/OutputFeedbackResult: every per-step array,
    in field order, ``(N, k)`` arrays split into ``name_0 .. name_{k-1}``."""
    names, cols = [], []
    n = res.t.shape[0]
    for f in dataclasses.fields(res):
        value = getattr(res, f.name)
        if not (isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n):
            continue
        if value.ndim == 1:
            names.append(f.name)
            cols.append(value)
        else:
            flat = value.reshape(n, -1)
            for j in range(flat.shape[1]):
                names.append(f"{f.name}_{j}")
                cols.append(flat[:, j])
    return names, cols


def _write_csv(path, names, cols):
    # %.17g round-trips doubles, so the CSV holds the same numbers as the NPZ.
    np.savetxt(
        path, np.column_stack(cols), delimiter=",", header=",".join(names), comments="", fmt="%.17g"
    )


def write_result(res, outdir, name, extra=None):
    """Write ``res`` as ``outdir/name.npz`` and ``outdir/name.csv``; return the two paths.

    Parameters
    ----------
    res : SimulationResult or OutputFeedbackResult
    outdir, name : str
    extra : dict, optional
        More entries for the NPZ (e.g. the config text).
    """
    npz, csv = os.path.join(outdir, name + ".npz"), os.path.join(outdir, name + ".csv")
    arrays = {
        f.name: getattr(res, f.name)
        for f in dataclasses.fields(res)
        if isinstance(getattr(res, f.name), np.ndarray)
    }
    np.savez(
        npz, **arrays, dt=res.dt, tube=res.tube, record_every=res.record_every, **(extra or {})
    )
    _write_csv(csv, *result_columns(res))
    return [npz, csv]


def _summary_table(results):
    """tmrac.examples.effort_table, with a note for decimated runs."""
    from .examples import effort_table

    table = effort_table(results)
    every = max(res.record_every for res in results.values())
    if every == 1:
        return table
    return table + f"\n(record_every = {every}: the metrics are over every step)"


def _pyplot():
    try:
        from . import plot
    except ImportError as exc:
        raise _NeedsMatplotlib() from exc
    return plot


class _NeedsMatplotlib(Exception):
    pass


def _save(fig, outdir, name, written):
    import matplotlib.pyplot as plt

    path = os.path.join(outdir, name)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)


def _report(written):
    for path in written:
        print("wrote", path)


# --- commands -----------------------------------------------------------------------------------


def _cmd_example(args):
    from . import examples

    _make_outdir(args.outdir)
    start = time.perf_counter()
    _progress(args, f"{args.command}: running the tube and classical runs")
    plot = not args.no_plot
    if plot:
        _pyplot()  # fail before running if matplotlib is missing
    if args.command == "example1":
        runs, written = examples.run_example1(args.outdir, plot=plot)
        items = [(f"example1_r{r:+g}", cmp) for r, cmp in runs.items()]
    elif args.command == "example2":
        cmp, written = examples.run_example2(args.outdir, plot=plot)
        items = [("example2", cmp)]
    else:
        cmp, written = examples.run_example3(args.outdir, plot=plot)
        items = [("example3", cmp)]
    for base, cmp in items:
        written += write_result(cmp.tube, args.outdir, base + "_tube")
        written += write_result(cmp.classical, args.outdir, base + "_classical")
    _progress(
        args,
        f"{args.command}: done in {time.perf_counter() - start:.2f} s (runs, figures and data)",
    )
    _report(written)
    return 0


def _cmd_example4(args):
    """Example 4 (SPEC §11, wing rock): tmrac.examples.run_example4, then every run's data
    (``example4_KEY.npz``/``.csv``, KEY of tmrac.examples.WING_ROCK_RUNS) and the open loop
    (``example4_open_loop.npz``: ``t``, ``x``, ``t_escape``, ``bound``)."""
    from . import examples

    _make_outdir(args.outdir)
    start = time.perf_counter()
    _progress(args, "example4: running the four closed loops (basis or not, tube or classical)")
    plot = not args.no_plot
    if plot:
        _pyplot()  # fail before running if matplotlib is missing
    res, written = examples.run_example4(args.outdir, plot=plot)
    for key, run in res.runs.items():
        extra = {"r_adjusted": res.r_adjusted[key]} if key in res.r_adjusted else {}
        written += write_result(run, args.outdir, f"example4_{key}", extra)
    ol = res.open_loop
    path = os.path.join(args.outdir, "example4_open_loop.npz")
    t_escape = np.nan if ol.t_escape is None else ol.t_escape
    np.savez(path, t=ol.t, x=ol.x, t_escape=t_escape, bound=ol.bound)
    written.append(path)
    _progress(
        args, f"example4: done in {time.perf_counter() - start:.2f} s (runs, figures and data)"
    )
    _report(written)
    return 0


def _g(value, fmt="g"):
    """A number as %g (or ``fmt``), one per input as [a, b]."""
    if np.ndim(value) == 0:
        return f"{float(value):{fmt}}"
    return "[" + ", ".join(f"{float(v):{fmt}}" for v in np.ravel(value)) + "]"


def _describe(cfg):
    band = f"tube [{_g(cfg.tube[0])}, {_g(cfg.tube[1])}]" if cfg.tube else "classical MRAC"
    r = (
        _g(cfg.r.value)
        if cfg.r.is_constant
        else cfg.r.kind + "(" + ", ".join(f"{k}={_g(v)}" for k, v in cfg.r.params.items()) + ")"
    )
    inputs = f", {cfg.plant.inputs} inputs" if cfg.plant.inputs > 1 else ""
    return (
        f"{cfg.kind} feedback, order {cfg.plant.order}{inputs}, {band}, dt = {cfg.dt:g}, "
        f"{cfg.n_steps} steps (t_final = {cfg.t_final:g} s), r = {r}"
    )


def _bar(done, total, width=30):
    filled = int(width * done / total) if total else width
    return "[" + "#" * filled + "-" * (width - filled) + f"] {done}/{total}"


def _timed(args, label, fn):
    """Runs fn(progress) with a progress bar on an interactive stderr."""
    _progress(args, f"{label}: running")
    start = time.perf_counter()
    live = not args.quiet and sys.stderr.isatty()

    def progress(done, total):
        if live:
            print(
                f"\rtmrac: {label}: {_bar(done, total)} steps", end="", file=sys.stderr, flush=True
            )

    out = fn(progress if live else None)
    if live:
        print(file=sys.stderr)
    _progress(args, f"{label}: done in {time.perf_counter() - start:.2f} s")
    return out


def _stem(path):
    return os.path.splitext(os.path.basename(path))[0]


def _config_text(path):
    with open(path, encoding="utf-8") as fh:
        return np.array(fh.read())


def _check_size(cfg, ctrl):
    """Refuse a run too large for memory before the config makes its per-step arrays."""
    from .simulation import run_memory

    samples = np.empty(1)  # stands for the config's sampled signals in the count
    m = cfg.plant.inputs  # a sampled signal of a plant with m inputs: m numbers per step
    try:
        run_memory(
            cfg.plant,
            ctrl,
            cfg.t_final,
            r=cfg.r.value if cfg.r.is_constant and m == 1 else samples,
            d=cfg.d.value if cfg.d.is_constant and m == 1 else samples,
            record_every=cfg.record_every,
            extra_inputs=m * (1 + (not cfg.r.is_constant) + (not cfg.d.is_constant)),
        )
    except InvalidParameterError as exc:
        raise cfg.invalid(exc) from exc


def _cmd_run(args):
    cfg = load_config(args.config)
    plot = not args.no_plot
    if plot:
        _pyplot()
    _make_outdir(args.outdir)
    stem = _stem(args.config)
    if cfg.sweep is not None:
        return _run_sweep(cfg, args, stem, plot)
    ctrl = cfg.controller()
    _check_size(cfg, ctrl)
    res = _timed(args, f"{stem}: {cfg.n_steps} steps", lambda p: cfg.simulate(ctrl, progress=p))
    label = "tube" if cfg.tube else "classical"
    print(f"{stem}: {_describe(cfg)}")
    print(_summary_table({label: res}))
    print()
    written = write_result(res, args.outdir, stem, {"config": _config_text(args.config)})
    if plot:
        tplot = _pyplot()
        _save(
            tplot.tube_comparison(res, title=f"{stem}: {label}"),
            args.outdir,
            f"{stem}_tube.png",
            written,
        )
        _save(
            tplot.regressor_and_gains(res, title=f"{stem} ({label} run)"),
            args.outdir,
            f"{stem}_gains.png",
            written,
        )
    _report(written)
    return 0


def _cmd_compare(args):
    cfg = load_config(args.config)
    if cfg.sweep is not None:
        raise cfg.error("sweep", "compare runs a single config; use `tmrac run` for a sweep")
    if cfg.tube is None:
        raise cfg.error("controller.tube", "compare needs a tube (tube = [lower, upper])")
    plot = not args.no_plot
    if plot:
        _pyplot()
    _make_outdir(args.outdir)
    stem = _stem(args.config)
    tube_ctrl = cfg.controller()
    _check_size(cfg, tube_ctrl)
    tube = _timed(
        args, f"{stem} (tube): {cfg.n_steps} steps", lambda p: cfg.simulate(tube_ctrl, progress=p)
    )
    r_classical, r_adjusted, note = _adjusted_r(cfg, tube_ctrl, tube)
    classical = _timed(
        args,
        f"{stem} (classical): {cfg.n_steps} steps",
        lambda p: cfg.simulate(cfg.controller(tube=None), r=r_classical, progress=p),
    )
    table = _summary_table({"tube": tube, "classical": classical})
    print(f"{stem}: {_describe(cfg)}")
    print(f"({note})")
    print(table)
    print()
    written = []
    text = os.path.join(args.outdir, f"{stem}_compare.txt")
    with open(text, "w", encoding="utf-8") as fh:
        fh.write(f"{stem}: {_describe(cfg)}\n({note})\n{table}\n")
    written.append(text)
    config = _config_text(args.config)
    written += write_result(tube, args.outdir, f"{stem}_tube", {"config": config})
    written += write_result(
        classical,
        args.outdir,
        f"{stem}_classical",
        {"config": config, "r_adjusted": r_adjusted},
    )
    if plot:
        tplot = _pyplot()
        _save(
            tplot.tube_comparison(tube, classical, title=f"{stem}: tube vs classical MRAC"),
            args.outdir,
            f"{stem}_compare.png",
            written,
        )
    _report(written)
    return 0


def _cmd_compare_objectives(args):
    """The effort study (issue #14): tmrac.examples.run_effort_study, and every run's data."""
    from . import examples

    plot = not args.no_plot
    if plot:
        _pyplot()
    chosen = tuple(dict.fromkeys(args.example or ("example1", "example2", "example3")))
    start = time.perf_counter()
    _progress(args, f"compare-objectives: {', '.join(chosen)}, seven runs each, and the scans")
    studies, written = examples.run_effort_study(args.outdir, plot=plot, examples=chosen)
    if args.full:  # every recorded array of every run (Example 3's 20 MB per CSV)
        for name, study in studies.items():
            for key, res in study.runs.items():
                written += write_result(res, args.outdir, f"effort_{name}_{key}")
    _progress(args, f"compare-objectives: done in {time.perf_counter() - start:.2f} s")
    _report(written)
    return 0


def _adjusted_r(cfg, tube_ctrl, tube):
    """The classical run's reference for ``compare``: ``(r for simulate or None, the
    adjusted value(s) for the NPZ, a note)``.

    The paper's fair comparison: the classical reference is ``r + u_c(T)``, so both runs
    settle on the same reference trajectory. A step r has two constant pieces, each adjusted
    by the tube run's u_c at its last step (``u_c(time⁻)`` and ``u_c(T)``, as SPEC §9's
    Example 3); the NPZ then holds the two adjusted values, before and after, as rows. Any
    other varying r (or a step whose last step before the edge was not recorded): the same r.
    """
    # tube_ctrl.uc is the last step's u_c, also when the result was decimated by record_every.
    uc_final = np.array(tube_ctrl.uc, dtype=float)
    if uc_final.ndim == 0:
        uc_final = float(uc_final)
    if cfg.r.is_constant:
        value = cfg.r.value + uc_final
        return value, value, f"classical run with adjusted r = r + u_c(T) = {_g(value, '+g')}"
    if cfg.r.kind == "step":
        t = cfg.time()
        samples = cfg.r.samples(t)
        k = int(np.count_nonzero(t < cfg.r.params["time"]))
        every = tube.record_every
        if not 0 < k < t.shape[0]:  # the step falls outside the run: r is one constant
            value = samples[0] + uc_final
            return value, value, f"classical run with adjusted r = r + u_c(T) = {_g(value, '+g')}"
        if (k - 1) % every == 0:
            # As tmrac.examples.adjusted_reference (Example 3): each piece + u_c at its end.
            r = np.array(samples)
            r[:k] += tube.uc[(k - 1) // every]
            r[k:] += uc_final
            edge = cfg.r.params["time"]
            return (
                r,
                np.array([r[0], r[-1]]),
                f"classical run with adjusted r = r + u_c: {_g(r[0], '+g')} before t = {edge:g} s "
                f"(u_c({edge:g}⁻)), {_g(r[-1], '+g')} after (u_c(T))",
            )
        return (
            None,
            np.nan,
            f"classical run with the same step r (its last step before the edge, {k - 1}, "
            f"was not recorded with record_every = {every}: no adjustment)",
        )
    # A time-varying r has no single adjusted value: the same r for both.
    return (
        None,
        np.nan,
        f"classical run with the same {cfg.r.kind} r (no adjustment for a varying r)",
    )


def _run_sweep(cfg, args, stem, plot):
    from .sweeps import plot_sweep, run_sweep

    sw = cfg.sweep
    total = len(sw.values)
    start = time.perf_counter()
    _progress(
        args,
        f"{stem}: sweep of {sw.parameter} over {total} cases, {cfg.n_steps} steps "
        f"each, {sw.chunk} per batch",
    )

    def progress(done, cases):
        _progress(args, f"{stem}: {_bar(done, cases)} cases ({time.perf_counter() - start:.2f} s)")

    res = run_sweep(cfg, progress=progress)
    metrics, values = res.metrics, res.value_array()

    print(f"{stem}: {_describe(cfg)}")
    key = sw.parameter if "." in sw.parameter else f"controller.{sw.parameter}"
    print(f"sweep of {key} over {total} values")
    head = (
        f"{'case':<6}{sw.parameter:>20}{'∫u² total':>14}{'peak |u|':>12}{'final |e|':>12}"
        f"{'rms e':>12}"
    )
    lines = [head, "-" * len(head)]
    for i, v in enumerate(res.values):
        shown = "false" if v is None else (f"{v:g}" if isinstance(v, float) else str(v))
        lines.append(
            f"{i:<6}{shown[:19]:>20}{metrics['effort'][i]:>14.4f}"
            f"{metrics['peak_abs_u'][i]:>12.4f}{metrics['final_abs_e'][i]:>12.2e}"
            f"{metrics['rms_e'][i]:>12.2e}"
        )
    print("\n".join(lines))
    print()

    npz = os.path.join(args.outdir, f"{stem}_sweep.npz")
    extra = {} if values is None else {"values": values}
    np.savez(
        npz,
        t=res.t,
        dt=res.dt,
        parameter=np.array(sw.parameter),
        **metrics,
        **res.signals,
        **extra,
        config=_config_text(args.config),
    )
    names, cols = ["case"], [np.arange(total, dtype=float)]
    if values is not None:
        flat = values.reshape(total, -1)
        if flat.shape[1] == 1:
            names.append(sw.parameter)
        else:
            names += [f"{sw.parameter}_{j}" for j in range(flat.shape[1])]
        cols += list(flat.T)
    for k, v in metrics.items():
        names.append(k)
        cols.append(v)
    csv = os.path.join(args.outdir, f"{stem}_sweep.csv")
    _write_csv(csv, names, cols)
    written = [npz, csv]
    if plot:
        _pyplot()
        _save(
            plot_sweep(res, title=f"{stem}: sweep of {sw.parameter}"),
            args.outdir,
            f"{stem}_sweep.png",
            written,
        )
    _report(written)
    return 0


# --- export-fmu (tmrac.fmu) ---------------------------------------------------------------------


def _cmd_export_fmu(args):
    """The config's controller as an FMI 2.0 co-simulation FMU (tmrac.fmu.export)."""
    from . import fmu

    cfg = load_config(args.config)
    if cfg.sweep is not None:
        raise cfg.error("sweep", "export-fmu exports one controller; remove the [sweep] table")
    path = args.output or _stem(args.config) + ".fmu"
    fmu.export(cfg.controller(), path, name=args.name)
    _progress(args, f"{_stem(args.config)}: {_describe(cfg)}")
    _report([path])
    return 0


def _add_export_fmu(sub):
    what = (
        "write the config's controller as an FMI 2.0 co-simulation FMU (binaries/linux64, "
        "modelDescription.xml, resources/): inputs x (or y), r and the band, outputs u, u_c "
        "and status, stepped at the controller's dt (see tmrac.fmu)"
    )
    p = sub.add_parser("export-fmu", help="the config's controller as an FMU", description=what)
    p.add_argument("config", help="the TOML file ([plant] and [run] are read but not exported)")
    p.add_argument("-o", "--output", help="the .fmu to write (default: CONFIG's name .fmu)")
    p.add_argument("--name", help="the model name (default tmrac_<kind>_feedback)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")


# --- sweep on a cluster (tmrac.distributed) -----------------------------------------------------


def _cmd_sweep(args):
    """The config's [sweep] through tmrac.sweep on Dask (or threads); writes STEM_sweep.nc
    (every metric and kept signal, the swept value as a coordinate) or STEM_sweep.parquet."""
    from . import distributed

    cfg = load_config(args.config)
    if cfg.sweep is None:
        raise cfg.error("sweep", "tmrac sweep needs a [sweep] table (parameter, values)")
    _make_outdir(args.outdir)
    stem, sw = _stem(args.config), cfg.sweep
    total = len(sw.values)
    signals = () if args.format == "parquet" else None  # Parquet holds the per-case table
    where = (
        f"a local Dask cluster ({args.workers or os.cpu_count()} workers)"
        if args.scheduler == "local"
        else f"{args.workers or sw.n_threads or os.cpu_count()} threads"
        if args.scheduler == "threads"
        else f"the Dask scheduler {args.scheduler}"
    )
    _progress(args, f"{stem}: sweep of {sw.parameter}, {total} cases on {where}")
    marks = set()

    def lines(done, cases):  # about one line per tenth
        tenth = 10 * done // cases
        if tenth not in marks:
            marks.add(tenth)
            _progress(args, f"{stem}: {_bar(done, cases)} cases")

    workers = args.workers if args.scheduler != "threads" else None
    with distributed.connect(args.scheduler, workers) as client:
        if client is None and args.workers:
            cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(sw, n_threads=args.workers))
        progress = None if args.quiet else lines
        if client is not None and not args.quiet and sys.stderr.isatty():
            progress = "dask"  # Dask's own progress bar, on stderr
        start = time.perf_counter()
        res = distributed.sweep_config(
            cfg, executor=client, chunk_size=args.chunk_size, signals=signals, progress=progress
        )
        elapsed = time.perf_counter() - start
    print(f"{stem}: {_describe(cfg)}")
    key = sw.parameter if "." in sw.parameter else f"controller.{sw.parameter}"
    print(
        f"sweep of {key} over {total} values on {where}: {elapsed:.2f} s "
        f"({total / elapsed:.1f} cases/s)"
    )
    names = ("effort", "peak_abs_u", "final_abs_e", "rms_e")
    head = "".join(f"{h:>14}" for h in ("∫u² total", "peak |u|", "final |e|", "rms e"))
    if total <= 20:
        lines_out = [f"{'case':<6}{sw.parameter:>20}{head}"]
        for i, v in enumerate(sw.values):
            shown = "false" if v is None else (f"{v:g}" if isinstance(v, float) else str(v))
            row = "".join(f"{getattr(res, k)[i]:>14.4g}" for k in names)
            lines_out.append(f"{i:<6}{shown[:19]:>20}{row}")
    else:
        lines_out = [f"{'':<8}{head}"]
        for label, fn in (("min", np.min), ("median", np.median), ("max", np.max)):
            lines_out.append(
                f"{label:<8}" + "".join(f"{fn(getattr(res, k)):>14.4g}" for k in names)
            )
    print("\n".join([lines_out[0], "-" * len(lines_out[0])] + lines_out[1:]))
    print()
    path = os.path.join(
        args.outdir, f"{stem}_sweep." + ("nc" if args.format == "nc" else "parquet")
    )
    if args.format == "nc":
        ds = res.to_xarray()
        ds.attrs.update(parameter=sw.parameter, config=str(_config_text(args.config)))
        ds.to_netcdf(path)
    else:
        res.save(path)
    _report([path])
    return 0


def _add_sweep(sub):
    what = (
        "run the config's [sweep] lazily in chunks (tmrac.sweep): on a local Dask cluster "
        "(--scheduler local, --workers processes of one thread), on a running Dask scheduler "
        "(--scheduler tcp://HOST:8786; --workers: wait for that many), or here on threads "
        "(--scheduler threads); writes STEM_sweep.nc (xarray: metrics and kept signals on "
        "dimension case, the swept value as a coordinate) or STEM_sweep.parquet (the per-case "
        "table). Needs dask and xarray: pip install 'tmrac[dask]'"
    )
    p = sub.add_parser("sweep", help="the config's [sweep] on a Dask cluster", description=what)
    p.add_argument("config", help="the TOML file, with a [sweep] table")
    p.add_argument(
        "--scheduler",
        default="local",
        help="local (default), a Dask scheduler address, or threads",
    )
    p.add_argument(
        "--workers", type=_at_least_one, help="workers (local: default the CPUs) or threads"
    )
    p.add_argument(
        "--chunk-size", type=_at_least_one, help="cases per chunk (default: chosen per worker)"
    )

    p.add_argument("--format", choices=("nc", "parquet"), default="nc", help="output format")
    p.add_argument("--outdir", default="out", help="where the data goes (default: out)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")


# --- entry point --------------------------------------------------------------------------------


def _parser():
    parser = _Parser(
        prog="tmrac",
        description="Tube Model Reference Adaptive Control: the "
        "paper's examples and runs described by TOML "
        "files.",
    )
    parser.add_argument("--version", action="version", version=f"tmrac {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def common(p):
        p.add_argument("--outdir", default="out", help="where data and figures go (default: out)")
        p.add_argument("--no-plot", action="store_true", help="write the data, no figures")
        p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")

    for name, what in (
        ("example1", "Example 1 (state feedback, r = +3 and -3; Figs. 2-4)"),
        ("example2", "Example 2 (output feedback, r = -2; Fig. 5)"),
        (
            "example3",
            "Example 3 (two inputs, SPEC §9: tube vs classical with the adjusted r; "
            "one figure per axis)",
        ),
        (
            "example4",
            "Example 4 (wing rock, SPEC §11: with and without the basis, tube and classical)",
        ),
    ):
        common(sub.add_parser(name, help=what, description=what))
    p = sub.add_parser(
        "run",
        help="run a TOML config (a [sweep] table runs every value)",
        description="Run the config; with a [sweep] table, run the swept "
        "controllers in batches (simulate_many) with progress.",
    )
    p.add_argument("config", help="the TOML file")
    common(p)
    p = sub.add_parser(
        "compare",
        help="a TOML config with its tube and as classical MRAC",
        description="Run the config with its tube and as classical MRAC. With a constant r "
        "the classical run gets the adjusted reference r + u_c(T) of the tube run "
        "(as the paper does); with a step r each piece is adjusted by u_c at its last "
        "step (r + u_c(time-) before the step, r + u_c(T) after); with any other "
        "time-varying r both runs get the same r.",
    )
    p.add_argument("config", help="the TOML file")
    common(p)
    what = (
        "the effort study of the objectives (SPEC §10): for Examples 1-3, classical MRAC at r "
        "and at the adjusted r, the paper's objective u², the preference objective, the "
        "rate-weighted one, both, and classical MRAC at the adjusted r of the preference "
        "run; a table of peak |u|, ∫u² over 0-1 s, 0-2 s and the run, "
        "peak |Δu|/dt and settling time, the scans that chose the weights, one figure per "
        "example"
    )
    p = sub.add_parser("compare-objectives", help=what.split(":")[0], description=what)
    p.add_argument(
        "--example",
        action="append",
        choices=["example1", "example2", "example3"],
        help="run only this example (repeatable; default all three)",
    )
    p.add_argument(
        "--full",
        action="store_true",
        help="also write every run as NAME.npz and NAME.csv (default: the study's numbers, "
        "and u, u_c, r and the output of each run in one NPZ per example)",
    )
    common(p)
    _add_export_fmu(sub)
    _add_sweep(sub)
    parser.commands = list(sub.choices)  # for the message when none is given
    return parser


def main(argv=None) -> int:
    """Run the ``tmrac`` command line; return the exit status (0, 1 or 2)."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            names = ", ".join(parser.commands)
            raise _UsageError(f"tmrac: a command is required: {names} (see --help)")
    except _UsageError as exc:
        print(f"{exc}", file=sys.stderr)
        return 2
    commands = {
        "example1": _cmd_example,
        "example2": _cmd_example,
        "example3": _cmd_example,
        "example4": _cmd_example4,
        "run": _cmd_run,
        "compare": _cmd_compare,
        "export-fmu": _cmd_export_fmu,
        "sweep": _cmd_sweep,
        "compare-objectives": _cmd_compare_objectives,
    }
    try:
        # Every non-finite value a config can produce is refused by name (config or simulate);
        # numpy's overflow warnings on the way would only add lines to that one-line error.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return commands[args.command](args)
    except _UsageError as exc:  # --outdir, made once the config has loaded
        print(f"{exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tmrac: interrupted", file=sys.stderr)
        return 130
    except ConfigError as exc:
        where = (
            f"{args.config}: "
            if getattr(args, "config", None) and not str(exc).startswith(str(args.config))
            else ""
        )
        print(f"tmrac: error: {where}{exc}", file=sys.stderr)
        return 2
    except InvalidParameterError as exc:  # a bad setting that the config did not catch
        print(f"tmrac: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"tmrac: simulation error: {exc}", file=sys.stderr)
        return 1
    except _NeedsMatplotlib:
        print(
            "tmrac: error: figures need matplotlib (pip install 'tmrac[plot]'), or pass --no-plot",
            file=sys.stderr,
        )
        return 1
    except OSError as exc:
        print(f"tmrac: error: {exc}", file=sys.stderr)
        return 1
    except MemoryError as exc:  # past the up-front size checks: the machine ran short
        print(f"tmrac: error: out of memory ({exc or 'MemoryError'})", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
