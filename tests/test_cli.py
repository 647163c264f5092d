"""The ``tmrac`` command end to end, in a subprocess (``python -m tmrac.cli``).

Each command must write the files it says it wrote: NPZ arrays equal to a direct
tmrac.simulate of the same setup (to 1e-12), CSVs with the right header and one row per step,
valid PNGs; bad configs must exit 2 with one line on stderr naming the key and its line, a
diverging run must exit 1.
"""

import os
import struct
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from cli_runner import cli

import tmrac
from tmrac.examples import EXAMPLE1, example1, example2

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIGS = os.path.join(HERE, "..", "examples", "configs")


def close(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def assert_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width > 100 and height > 100
    assert data.rstrip(b"\0")[-8:-4] == b"IEND"


def wrote(proc):
    """Paths of the 'wrote PATH' lines; each must exist and be non-empty."""
    paths = [ln.split(" ", 1)[1] for ln in proc.stdout.splitlines() if ln.startswith("wrote ")]
    for p in paths:
        assert os.path.getsize(p) > 0, p
    return paths


def state_header(n):
    def cols(name, k):
        return [f"{name}_{j}" for j in range(k)]

    return [
        "t",
        "r",
        "d",
        *cols("x", n),
        *cols("xr", n),
        *cols("e", n),
        *cols("xr_lower", n),
        *cols("xr_upper", n),
        "u",
        "ua",
        "uc",
        "S",
        *cols("omega", n + 1),
        *cols("theta", n + 1),
        "theta_c",
        "uc_lower",
        "uc_upper",
    ]


def output_header(n):
    def cols(name, k):
        return [f"{name}_{j}" for j in range(k)]

    return [
        "t",
        "r",
        "d",
        "y",
        "yr",
        "e",
        "yr_lower",
        "yr_upper",
        "u",
        "ua",
        "uc",
        *cols("omega", 2 * n),
        *cols("theta", 2 * n),
        "theta_c",
        *cols("x", n),
        "uc_lower",
        "uc_upper",
    ]


def check_data(base, direct, header):
    """base.npz and base.csv against the result ``direct`` of tmrac.simulate."""
    with np.load(base + ".npz") as npz:
        for name in header[:3] + ["u", "ua", "uc", "theta", "theta_c", "omega", "x"]:
            close(npz[name], getattr(direct, name))
        assert float(npz["dt"]) == direct.dt and bool(npz["tube"]) == direct.tube
    with open(base + ".csv") as fh:
        assert fh.readline().strip().split(",") == header
    table = np.loadtxt(base + ".csv", delimiter=",", skiprows=1)
    assert table.shape == (direct.n_steps, len(header))
    close(table[:, 0], direct.t)
    close(table[:, header.index("u")], direct.u)  # %.17g: the CSV holds the same numbers
    close(table[:, header.index("theta_c")], direct.theta_c)


def example1_direct(r):
    """Example 1 built here from its SPEC §6 numbers, not through tmrac.examples."""
    p = EXAMPLE1
    ref = tmrac.ReferenceModel([[p["a_r"]]], [p["b_r"]])
    plant = tmrac.LinearPlant([[p["a"]]], [p["b"]], x0=[p["y0"]])
    gains = dict(gamma_i=p["gamma_i"], gamma_p=p["gamma_p"], Q=p["Q"])
    tube = tmrac.simulate(
        plant,
        tmrac.StateFeedbackTMRAC(
            ref, dt=p["dt"], tube=p["tube"], gamma_c=p["gamma_c"], eps=p["eps"], **gains
        ),
        r=r,
        t_final=p["t_final"],
    )
    classical = tmrac.simulate(
        plant,
        tmrac.StateFeedbackTMRAC(ref, dt=p["dt"], tube=None, **gains),
        r=r + tube.uc[-1],
        t_final=p["t_final"],
    )
    return tube, classical


def test_example1(tmp_path):
    proc = cli("example1", "--outdir", tmp_path)
    assert proc.returncode == 0, proc.stderr
    for r in (3.0, -3.0):
        assert example1(r=r).table() in proc.stdout
    paths = wrote(proc)
    names = sorted(os.path.basename(p) for p in paths)
    assert names == sorted(
        ["fig2_example1_r+3.png", "fig3_example1_r-3.png", "fig4_example1_regressor_gains.png"]
        + [
            f"example1_r{r}_{run}.{ext}"
            for r in ("+3", "-3")
            for run in ("tube", "classical")
            for ext in ("npz", "csv")
        ]
    )
    for p in paths:
        if p.endswith(".png"):
            assert_png(p)
    tube, classical = example1_direct(3.0)
    check_data(str(tmp_path / "example1_r+3_tube"), tube, state_header(1))
    check_data(str(tmp_path / "example1_r+3_classical"), classical, state_header(1))
    tube, classical = example1_direct(-3.0)
    check_data(str(tmp_path / "example1_r-3_classical"), classical, state_header(1))


def test_example2(tmp_path):
    proc = cli("example2", "--outdir", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    cmp = example2()
    assert cmp.table() in proc.stdout
    names = sorted(os.path.basename(p) for p in wrote(proc))
    assert names == sorted(
        [
            "fig5_example2.png",
            "example2_regressor_gains.png",
            "example2_tube.npz",
            "example2_tube.csv",
            "example2_classical.npz",
            "example2_classical.csv",
        ]
    )
    assert_png(tmp_path / "out" / "fig5_example2.png")
    ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    plant = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])
    ctrl = tmrac.OutputFeedbackTMRAC(
        ref,
        order=2,
        lam=[1.0, 2.0],
        dt=1e-3,
        tube=(-1.0, 1.0),
        gamma_i=5.0,
        gamma_p=0.5,
        gamma_c=1.0,
        eps=0.5,
    )
    direct = tmrac.simulate(plant, ctrl, r=-2.0, t_final=10.0)
    check_data(str(tmp_path / "out" / "example2_tube"), direct, output_header(2))


SECOND_ORDER = textwrap.dedent("""\
    [plant]
    A = [[0.0, 1.0],
         [2.0, -1.0]]
    b = [0.0, 1.0]
    x0 = [0.5, 0.0]

    [reference]
    A = [[0.0, 1.0], [-6.0, -5.0]]
    b = [0.0, 3.0]

    [controller]
    kind = "state"
    dt = 2e-3
    tube = [-0.5, 0.5]
    gamma_i = [[4.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 2.0]]
    gamma_p = 0.2
    Q = [[2.0, 0.0], [0.0, 1.0]]

    [run]
    t_final = 3.0
    r = {kind = "square", amplitude = 1.0, period = 2.0}
    d = {kind = "sine", amplitude = 0.2, frequency = 1.5}
    """)


def test_run_config(tmp_path):
    path = tmp_path / "second.toml"
    path.write_text(SECOND_ORDER)
    proc = cli("run", path, "--outdir", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    assert "running" in proc.stderr and "done in" in proc.stderr
    names = sorted(os.path.basename(p) for p in wrote(proc))
    assert names == ["second.csv", "second.npz", "second_gains.png", "second_tube.png"]
    assert_png(tmp_path / "out" / "second_tube.png")
    t = np.arange(1500) * 2e-3
    ref = tmrac.ReferenceModel([[0.0, 1.0], [-6.0, -5.0]], [0.0, 3.0])
    ctrl = tmrac.StateFeedbackTMRAC(
        ref,
        dt=2e-3,
        tube=(-0.5, 0.5),
        gamma_p=0.2,
        gamma_i=np.diag([4.0, 4.0, 2.0]),
        Q=np.diag([2.0, 1.0]),
    )
    direct = tmrac.simulate(
        tmrac.LinearPlant([[0.0, 1.0], [2.0, -1.0]], [0.0, 1.0], x0=[0.5, 0.0]),
        ctrl,
        r=lambda tk: 1.0 if tk % 2.0 < 1.0 else -1.0,
        d=lambda tk: 0.2 * np.sin(2 * np.pi * 1.5 * tk),
        t_final=3.0,
    )
    close(direct.t, t)
    check_data(str(tmp_path / "out" / "second"), direct, state_header(2))
    summary = direct.summary()
    assert f"{summary['effort_total']:.4f}" in proc.stdout
    with np.load(tmp_path / "out" / "second.npz") as npz:
        assert str(npz["config"]) == SECOND_ORDER


def test_run_decimated_prints_the_metrics_of_every_step(tmp_path):
    """record_every = 50 keeps every 50th row; the table's metrics are still the full run's."""
    path = tmp_path / "thin.toml"
    path.write_text(SECOND_ORDER.replace("t_final = 3.0", "t_final = 3.0\nrecord_every = 50"))
    proc = cli("run", path, "--outdir", tmp_path / "out", "--no-plot")
    assert proc.returncode == 0, proc.stderr
    full = tmrac.simulate(
        tmrac.LinearPlant([[0.0, 1.0], [2.0, -1.0]], [0.0, 1.0], x0=[0.5, 0.0]),
        tmrac.StateFeedbackTMRAC(
            tmrac.ReferenceModel([[0.0, 1.0], [-6.0, -5.0]], [0.0, 3.0]),
            dt=2e-3,
            tube=(-0.5, 0.5),
            gamma_p=0.2,
            gamma_i=np.diag([4.0, 4.0, 2.0]),
            Q=np.diag([2.0, 1.0]),
        ),
        r=lambda tk: 1.0 if tk % 2.0 < 1.0 else -1.0,
        d=lambda tk: 0.2 * np.sin(2 * np.pi * 1.5 * tk),
        t_final=3.0,
    ).summary()
    row = next(ln for ln in proc.stdout.splitlines() if ln.startswith("tube "))
    assert row.split()[1:] == [
        f"{full['peak_abs_u']:.4f}",
        f"{full['effort_1s']:.4f}",
        f"{full['effort_total']:.4f}",
        f"{full['final_abs_e']:.2e}",
    ]
    assert "(record_every = 50: the metrics are over every step)" in proc.stdout


def test_compare_example1_config(tmp_path):
    proc = cli("compare", os.path.join(CONFIGS, "example1.toml"), "--outdir", tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = example1(r=3.0).table()  # the same numbers as `tmrac example1`
    assert table in proc.stdout
    assert "adjusted r = r + u_c(T) = +4" in proc.stdout
    names = sorted(os.path.basename(p) for p in wrote(proc))
    assert names == sorted(
        [
            "example1_compare.png",
            "example1_compare.txt",
            "example1_tube.npz",
            "example1_tube.csv",
            "example1_classical.npz",
            "example1_classical.csv",
        ]
    )
    assert_png(tmp_path / "example1_compare.png")
    assert table in (tmp_path / "example1_compare.txt").read_text()
    tube, classical = example1_direct(3.0)
    check_data(str(tmp_path / "example1_classical"), classical, state_header(1))


def test_compare_with_varying_r_uses_the_same_r(tmp_path):
    path = tmp_path / "sq.toml"
    path.write_text(SECOND_ORDER)
    proc = cli("compare", path, "--outdir", tmp_path, "--no-plot")
    assert proc.returncode == 0, proc.stderr
    assert "same square r" in proc.stdout
    with np.load(tmp_path / "sq_tube.npz") as tube, np.load(tmp_path / "sq_classical.npz") as cl:
        close(tube["r"], cl["r"])
        assert bool(tube["tube"]) and not bool(cl["tube"])
        assert np.all(cl["uc"] == 0.0)
    assert not (tmp_path / "sq_compare.png").exists()


def test_sweep_reports_progress_and_matches_single_runs(tmp_path):
    proc = cli("run", os.path.join(CONFIGS, "sweep_gamma.toml"), "--outdir", tmp_path, "--no-plot")
    assert proc.returncode == 0, proc.stderr
    for k in ("2/5 cases", "4/5 cases", "5/5 cases"):
        assert k in proc.stderr
    header = open(tmp_path / "sweep_gamma_sweep.csv").readline().strip().split(",")
    assert header == ["case", "gamma_i", "effort", "peak_abs_u", "final_abs_e", "rms_e"]
    table = np.loadtxt(tmp_path / "sweep_gamma_sweep.csv", delimiter=",", skiprows=1)
    assert table.shape == (5, 6)
    close(table[:, 1], [1.0, 3.0, 9.0, 27.0, 81.0])
    ref = tmrac.ReferenceModel([[-5.0]], [2.0])
    plant = tmrac.LinearPlant([[1.0]], [0.5])
    with np.load(tmp_path / "sweep_gamma_sweep.npz") as npz:
        for i, g in enumerate((1.0, 3.0, 9.0, 27.0, 81.0)):
            ctrl = tmrac.StateFeedbackTMRAC(
                ref, dt=1e-3, tube=(-1.0, 1.0), gamma_i=g, gamma_p=0.6, Q=5.0
            )
            res = tmrac.simulate(
                plant, ctrl, t_final=10.0, r=lambda tk: 3.0 if tk % 5.0 < 2.5 else -3.0
            )
            close(npz["u"][i], res.u)
            close(npz["uc"][i], res.uc)
            np.testing.assert_allclose(npz["effort"][i], res.effort(), rtol=1e-12)
            np.testing.assert_allclose(table[i, 2], res.effort(), rtol=1e-12)


def test_sweep_figure(tmp_path):
    text = (
        open(os.path.join(CONFIGS, "sweep_gamma.toml"))
        .read()
        .replace("t_final = 10.0", "t_final = 1.0")
    )
    path = tmp_path / "short.toml"
    path.write_text(text)
    proc = cli("run", path, "--outdir", tmp_path, "-q")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # --quiet
    assert_png(tmp_path / "short_sweep.png")


# --- failures -------------------------------------------------------------------------------------

BASE = open(os.path.join(CONFIGS, "example1.toml")).read()


def line_of(text, needle):
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.strip().startswith(needle))


@pytest.mark.parametrize(
    "old, new, expected",
    [
        (
            "gamma_i = 9.0",
            "gama_i = 9.0",
            "controller.gama_i: unknown key (line {n}); did you mean gamma_i?",
        ),
        (
            "gamma_i = 9.0",
            "gamma_i = [[9.0, 0.0], [0.0, 9.0], [1.0, 1.0]]",
            "controller.gamma_i: expected shape (2, 2), got (3, 2) (line {n})",
        ),
        ("t_final = 10.0", "", "run.t_final: missing required field (in table [run] at line {n})"),
        ("eps = 0.5", 'eps = "half"', "controller.eps: expected a number, got a string (line {n})"),
        ("eps = 0.5", "eps = = 0.5", "invalid TOML: "),
    ],
)
def test_bad_config_exits_2_with_key_and_line(tmp_path, old, new, expected):
    text = BASE.replace(old, new)
    assert text != BASE
    path = tmp_path / "bad.toml"
    path.write_text(text)
    proc = cli("run", path, "--outdir", tmp_path / "out", "--no-plot")
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    n = line_of(text, "[run]") if "missing" in expected else line_of(text, new.split(" ")[0])
    assert lines[0].startswith(f"tmrac: error: {path}: ")
    assert expected.format(n=n) in lines[0]
    if expected.startswith("invalid TOML"):
        assert f"line {n}" in lines[0]
    assert not (tmp_path / "out").exists()  # nothing ran


def test_compare_needs_a_tube(tmp_path):
    path = tmp_path / "classical.toml"
    path.write_text(BASE.replace("tube = [-1.0, 1.0]", "tube = false"))
    proc = cli("compare", path, "--no-plot", "--outdir", tmp_path)
    assert proc.returncode == 2
    assert (
        f"controller.tube: compare needs a tube (tube = [lower, upper]) (line "
        f"{line_of(BASE, 'tube')})" in proc.stderr
    )


def test_error_found_while_running_exits_2(tmp_path):
    path = tmp_path / "nmp.toml"
    path.write_text(
        open(os.path.join(CONFIGS, "example2.toml"))
        .read()
        .replace("num = [1.0, 3.0]", "num = [1.0, -3.0]")
    )
    proc = cli("run", path, "--no-plot", "--outdir", tmp_path)
    assert proc.returncode == 2
    # the progress line, then the error in one line
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("tmrac: error:")]
    assert len(errors) == 1 and errors[0] == proc.stderr.splitlines()[-1]
    assert "nmp.toml: plant: is not minimum phase" in errors[0]
    assert errors[0].endswith(f"(line {line_of(path.read_text(), '[plant]')})")


def test_simulation_error_exits_1(tmp_path):
    path = tmp_path / "diverge.toml"
    path.write_text(BASE.replace("r = 3.0", "r = 3.0\nmax_abs = 1e-3"))
    proc = cli("run", path, "--no-plot", "--outdir", tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.splitlines()[-1].startswith("tmrac: simulation error: step ")
    assert not (tmp_path / "diverge.npz").exists()


SWEEP = os.path.join(CONFIGS, "sweep_gamma.toml")


@pytest.mark.parametrize(
    "args",
    [
        [],
        ["frobnicate"],
        ["run"],
        ["run", "x.toml", "--bogus"],
        ["sweep", SWEEP, "--scheduler", "threads", "--workers", "0"],
        ["sweep", SWEEP, "--chunk-size", "-1"],
    ],
)
def test_usage_errors_exit_2(args):
    proc = cli(*args)
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1 and "tmrac" in proc.stderr


def test_an_outdir_that_cannot_be_made_exits_2_before_running(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    proc = cli("run", os.path.join(CONFIGS, "example1.toml"), "--outdir", blocker / "out")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.splitlines() == [
        f"tmrac: error: --outdir {blocker / 'out'}: Not a directory"
    ]


def test_python_dash_m_tmrac_is_the_command():
    proc = subprocess.run(
        [sys.executable, "-m", "tmrac", "--help"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0 and "example4" in proc.stdout and "sweep" in proc.stdout


def test_missing_config_file_exits_2(tmp_path):
    proc = cli("run", tmp_path / "nope.toml")
    assert proc.returncode == 2
    assert "nope.toml: cannot read" in proc.stderr and len(proc.stderr.splitlines()) == 1


def test_no_command_lists_every_command():
    proc = cli()
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    help_text = cli("--help").stdout
    for name in ("example1", "example4", "run", "compare-objectives", "export-fmu", "sweep"):
        assert name in proc.stderr and name in help_text
