"""Example 4 (SPEC §11): wing rock, the basis, the RK4 plant in C++.

Checked here: the example is SPEC §11's setup; the compiled loop (basis in the step, RK4 plant
in C++) equals an independent NumPy re-implementation (tests/wing_rock_reference.py) to 1e-9
on Example 4 itself (its first 6 s: the initial transient and the step of r at 5 s; tube with
the basis, classical without) and on RBF cases (one input; two inputs, the box QP); the plant
given by ``f`` (the Python loop) equals the compiled one; the numbers the README quotes (RMS
‖e‖ after 5 s, ∫u², with and without the basis); the ideal gains satisfy the matching
conditions; the open loop escapes and the closed loop does not; ``tmrac example4``,
examples/wing_rock.py and the four figures.
"""

import os
import struct
import subprocess
import sys

import numpy as np
import pytest
import wing_rock_reference as ref
from cli_runner import cli

import tmrac
from tmrac import examples
from tmrac.examples import EXAMPLE4, WING_ROCK_MONOMIALS, WING_ROCK_RUNS

HERE = os.path.dirname(os.path.abspath(__file__))
SIGNALS = ("x", "xr", "e", "xr_lower", "xr_upper", "u", "ua", "uc", "s", "omega", "theta")
SIGNALS += ("theta_c", "phi")
N = 30_000


@pytest.fixture(scope="module")
def run():
    return examples.example4()


def ref_basis():
    return ref.Basis(constant=True, monomials=WING_ROCK_MONOMIALS)


def assert_close(res, rec, tol=1e-9, names=SIGNALS, m=1):
    """Every signal of a tmrac result against the reference's: max |diff| <= tol times
    max(1, the signal's peak)."""
    rec = ref.squeeze(rec, m)
    for name in names:
        got, want = getattr(res, name), rec[name]
        if want.size == 0:
            assert got is None, name
            continue
        got = np.asarray(got)
        assert got.shape == want.shape, (name, got.shape, want.shape)
        scale = max(1.0, float(np.max(np.abs(want))))
        err = float(np.max(np.abs(got - want)))
        assert err <= tol * scale, f"{name}: max |tmrac - reference| = {err:.3g}"


def assert_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    width, height = struct.unpack(">II", data[16:24])
    assert width > 100 and height > 100


# --- the setup ------------------------------------------------------------------------------


def test_settings_are_spec_section_11(run):
    p = EXAMPLE4
    assert p["A"] == ((0.0, 1.0), (0.0, 0.0)) and p["B"] == ((0.0,), (1.0,))
    assert p["L_delta"] == 3.0 and p["x0"] == (0.5, 0.0)
    assert p["A_r"] == ((0.0, 1.0), (-4.0, -2.0)) and p["B_r"] == ((0.0,), (4.0,))
    np.testing.assert_allclose(
        examples.wing_rock_weights(), np.array([0.8, 0.2314, 0.6918, -0.6245, 0.0095, 0.0214]) / 3
    )
    assert (p["Q"], p["gamma_i"], p["gamma_p"], p["gamma_c"], p["eps"]) == (1, 10, 0.5, 1, 0.5)
    assert p["tube"] == (-0.3, 0.3) and p["dt"] == 1e-3 and p["t_final"] == 30.0
    assert p["substeps"] == 10
    res = run.tube
    assert isinstance(res, tmrac.MimoSimulationResult) and res.inputs == 1
    assert res.n_steps == N and res.dt == 1e-3
    assert res.theta.shape == (N, 9) and res.phi.shape == (N, 6) and res.omega.shape == (N, 9)
    assert run.runs["tube_linear"].theta.shape == (N, 3)
    assert run.runs["tube_linear"].phi is None
    assert list(run.runs) == list(WING_ROCK_RUNS)
    assert run.tube.tube and not run.classical.tube
    np.testing.assert_array_equal(res.x[0], [0.5, 0.0])
    t = res.t
    expected = np.select([t < 5, t < 15, t < 25], [0.0, 1.0, -1.0], 0.0)
    np.testing.assert_array_equal(run.r, expected)
    np.testing.assert_array_equal(res.r, expected)
    assert run.starts == (0, 5000, 15000, 25000)


def test_the_basis_is_phi_of_spec_section_11(run):
    """ϕ(x) = [1, φ, p, |φ| p, |p| p, φ³], recorded each step from the plant's state."""
    x = run.tube.x
    phi1, p = x[:, 0], x[:, 1]
    want = np.column_stack([np.ones(N), phi1, p, np.abs(phi1) * p, np.abs(p) * p, phi1**3])
    np.testing.assert_allclose(run.tube.phi, want, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(run.tube.omega[:, 2:8], run.tube.phi)
    np.testing.assert_array_equal(run.tube.phi, examples.wing_rock_basis().evaluate(x))


def test_ideal_gains_satisfy_the_matching_conditions():
    p = EXAMPLE4
    star = examples.wing_rock_ideal_gains()
    BL = np.asarray(p["B"]) * p["L_delta"]
    K_x, W, K_r = star[:2], -star[2:8], star[8:]
    np.testing.assert_allclose(np.asarray(p["A"]) + BL @ K_x[None, :], p["A_r"], atol=1e-15)
    np.testing.assert_allclose(BL @ K_r, np.asarray(p["B_r"])[:, 0], atol=1e-15)
    np.testing.assert_array_equal(W, examples.wing_rock_weights())
    # With Θ*, u cancels the wing rock and leaves the reference model: B L (Θ*ᵀω + W*ᵀϕ)
    # = (A_r - A) x + B_r r for any x, r.
    rng = np.random.default_rng(4)
    basis = examples.wing_rock_basis()
    for _ in range(20):
        x, r = rng.normal(size=2), rng.normal()
        om = np.concatenate([x, basis.evaluate(x), [r]])
        lhs = BL[:, 0] * (star @ om + examples.wing_rock_weights() @ basis.evaluate(x))
        rhs = (np.asarray(p["A_r"]) - np.asarray(p["A"])) @ x + np.asarray(p["B_r"])[:, 0] * r
        np.testing.assert_allclose(lhs, rhs, atol=1e-13)


# --- against the NumPy re-implementation ----------------------------------------------------


def _reference_run(T, tube=True, basis=True, substeps=10):
    p = EXAMPLE4
    r, _ = examples.example4_reference(T)
    n_steps = r.shape[0]
    return ref.run(
        p["A"],
        np.asarray(p["B"]) * p["L_delta"],
        examples.wing_rock_weights(),
        ref_basis(),
        p["x0"],
        p["A_r"],
        p["B_r"],
        p["dt"],
        r,
        n_steps,
        B=p["B"],
        ctrl_basis="same" if basis else None,
        band=p["tube"] if tube else None,
        substeps=substeps,
        gamma_i=p["gamma_i"],
        gamma_p=p["gamma_p"],
        gamma_c=p["gamma_c"],
        eps=p["eps"],
        Q=p["Q"],
    )


def test_example4_tube_with_the_basis_matches_the_numpy_reference(run):
    """The first 6 s of the example's own tube run (initial transient, the step at 5 s)."""
    rec = _reference_run(6.0)
    k = rec["x"].shape[0]
    assert k == 6000

    class Head:  # the first k rows of the example's result
        def __getattr__(self, name):
            return getattr(run.tube, name)[:k]

    assert_close(Head(), rec)


def test_example4_classical_without_the_basis_matches_the_numpy_reference():
    T = 3.0
    rec = _reference_run(T, tube=False, basis=False)
    r, _ = examples.example4_reference(T)
    ctrl = examples._example4_controller(1e-3, tube=False, basis=False)
    res = tmrac.simulate(examples.wing_rock_plant(), ctrl, r=r, t_final=T)
    assert_close(res, rec)


def _rbf_case(m):
    """A 2-state plant with an RBF-parametrised uncertainty: 5 x 5 Gaussians on [-1.5, 1.5]²
    (σ = 0.6) and the constant; one input (B = [0; 1]) or two (B = I, the box QP)."""
    g = np.linspace(-1.5, 1.5, 5)
    centers = np.array([(a, b) for a in g for b in g])
    sigmas = np.full(25, 0.6)
    rng = np.random.default_rng(11 + m)
    W = rng.normal(scale=0.5, size=(26, m))
    A = np.array([[0.0, 1.0], [-1.0, 0.2]])
    if m == 1:
        B, Br, A_r, band, r = [[0.0], [1.0]], [[0.0], [2.0]], [[0, 1], [-2, -2.5]], (-0.4, 0.4), 0.7
    else:
        B, Br, A_r = np.eye(2), 2.0 * np.eye(2), [[-2.0, 0.5], [0.0, -3.0]]
        band, r = ([-0.3, -0.2], [0.3, 0.5]), [0.6, -0.4]
    return dict(
        A=A,
        B=np.asarray(B) * 1.5,
        W=W,
        centers=centers,
        sigmas=sigmas,
        x0=[0.8, -0.3],
        A_r=A_r,
        Br=Br,
        band=band,
        r=r,
        Bc=B,
    )


@pytest.mark.parametrize("m", [1, 2])
def test_rbf_case_matches_the_numpy_reference(m):
    c = _rbf_case(m)
    T, h, substeps = 2.0, 1e-3, 4
    N_ = int(T / h)
    basis = tmrac.Basis(constant=True, rbf=(c["centers"], c["sigmas"]))
    rbasis = ref.Basis(constant=True, rbf=(c["centers"], c["sigmas"]))
    plant = tmrac.NonlinearPlant(
        A=c["A"], B=c["B"], basis=basis, W=c["W"], x0=c["x0"], substeps=substeps
    )
    ctrl = tmrac.StateFeedbackTMRAC(
        tmrac.ReferenceModel(A=c["A_r"], B=c["Br"]),
        dt=h,
        B=c["Bc"],
        basis=basis,
        tube=c["band"],
        gamma_i=5.0,
        gamma_p=0.3,
        gamma_c=1.0,
        eps=0.5,
    )
    res = tmrac.simulate(plant, ctrl, r=c["r"], t_final=T)
    rec = ref.run(
        c["A"],
        c["B"],
        c["W"],
        rbasis,
        c["x0"],
        c["A_r"],
        c["Br"],
        h,
        c["r"],
        N_,
        B=c["Bc"],
        band=c["band"],
        substeps=substeps,
        gamma_i=5.0,
        gamma_p=0.3,
    )
    assert_close(res, rec, m=m)
    assert res.phi.shape == (N_, 26)
    # u_c both on an edge of the band and inside it (the clamp or the QP's active sets)
    uc = np.asarray(res.uc).reshape(N_, m)
    lo, hi = (np.broadcast_to(np.asarray(e, dtype=float), (N_, m)) for e in c["band"])
    assert np.any((uc == lo) | (uc == hi)) and np.any((uc > lo) & (uc < hi))
    assert np.all(res.phi[:, 1:] > 0) and np.all(res.phi[:, 1:] <= 1)


def test_the_python_plant_loop_matches_the_compiled_plant():
    """NonlinearPlant(f=...) (RK4 in Python, the controller stepped through its binding)
    and the compiled loop: the same closed loop, to rounding."""
    p = EXAMPLE4
    T = 0.5
    r, _ = examples.example4_reference(T)
    W = examples.wing_rock_weights() * p["L_delta"]
    basis = examples.wing_rock_basis()

    def f(t, x, u):
        return np.array([x[1], 3.0 * u + W @ basis.evaluate(x)])

    compiled = tmrac.simulate(
        examples.wing_rock_plant(), examples._example4_controller(1e-3), r=r, t_final=T
    )
    python = tmrac.simulate(
        tmrac.NonlinearPlant(f=f, x0=p["x0"]), examples._example4_controller(1e-3), r=r, t_final=T
    )
    for name in ("x", "u", "uc", "theta", "omega", "phi"):
        np.testing.assert_allclose(
            getattr(python, name), getattr(compiled, name), rtol=0, atol=1e-12, err_msg=name
        )


# --- the numbers ----------------------------------------------------------------------------


def test_what_the_basis_buys(run):
    """The numbers the README quotes (tube ±0.3; RMS ‖e‖ over t ≥ 5 s; ∫u² over 30 s)."""
    m = run.metrics()
    tube, linear = m["tube"], m["tube_linear"]
    assert tube["rms_e"] == pytest.approx(0.0857, abs=5e-4)
    assert linear["rms_e"] == pytest.approx(0.1517, abs=5e-4)
    assert tube["effort"] == pytest.approx(5.814, abs=5e-3)
    assert linear["effort"] == pytest.approx(6.095, abs=5e-3)
    assert m["classical"]["effort"] == pytest.approx(6.785, abs=5e-3)
    assert m["classical_linear"]["rms_e"] == pytest.approx(0.1951, abs=5e-4)
    # The basis: 40 % less RMS error, less effort; the tube: less effort than classical.
    assert tube["rms_e"] < 0.6 * linear["rms_e"] and tube["effort"] < linear["effort"]
    assert tube["effort"] < 0.9 * m["classical"]["effort"]
    assert m["tube_linear"]["effort"] < m["classical_linear"]["effort"]
    # Recomputed from the arrays.
    res = run.tube
    e = np.linalg.norm(res.e, axis=1)[5000:]
    assert tube["rms_e"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    assert tube["effort"] == pytest.approx(np.sum(res.u**2) * 1e-3, rel=1e-12)
    table = run.table()
    for key, label in WING_ROCK_RUNS.items():
        assert label in table and f"{m[key]['rms_e']:.4f}" in table


def test_classical_runs_use_the_adjusted_r_per_piece(run):
    for key in ("classical", "classical_linear"):
        tube = run.runs[key.replace("classical", "tube")]
        r_adj = run.r_adjusted[key]
        np.testing.assert_array_equal(run.runs[key].r, r_adj)
        for k0, k1 in zip((0, 5000, 15000, 25000), (5000, 15000, 25000, N)):
            np.testing.assert_array_equal(r_adj[k0:k1], run.r[k0:k1] + tube.uc[k1 - 1])
    np.testing.assert_array_equal(
        examples.piecewise_adjusted_reference([1.0, 1.0, 2.0], [0.1, 0.2, 0.3], (0, 2)),
        [1.2, 1.2, 2.3],
    )


def test_open_loop_diverges_closed_loop_stays_bounded(run):
    ol = run.open_loop
    assert ol.t_escape is not None and 7.5 < ol.t_escape < 8.5
    assert np.linalg.norm(ol.x[-1]) > ol.bound and np.all(np.isfinite(ol.x))
    assert ol.x.shape == (ol.t.shape[0], 2)
    np.testing.assert_array_equal(ol.x[0], EXAMPLE4["x0"])
    # The open loop is the plant with u = 0: the reference RK4 gives the same trajectory.
    f = ref.plant_rhs(
        EXAMPLE4["A"],
        np.asarray(EXAMPLE4["B"]) * 3,
        examples.wing_rock_weights(),
        ref_basis(),
    )
    x = list(EXAMPLE4["x0"])
    for k in range(1, 2001):
        x = ref.rk4(f, x, [0.0], 1e-3, 10)
        if k % 500 == 0:
            np.testing.assert_allclose(ol.x[k], x, rtol=1e-12)
    for res in run.runs.values():
        assert np.max(np.abs(res.x)) < 3.0 and np.max(np.abs(res.u)) < 4.0


# --- command line, script, figures ----------------------------------------------------------


def test_cli_example4(tmp_path):
    proc = cli("example4", "--outdir", tmp_path, "--no-plot", "-q")
    assert proc.returncode == 0, proc.stderr
    assert "what the basis buys" in proc.stdout and "tube ±0.3, basis" in proc.stdout
    assert proc.stderr == ""
    for key in WING_ROCK_RUNS:
        data = np.load(tmp_path / f"example4_{key}.npz")
        assert data["theta"].shape[0] == N and data["dt"] == 1e-3
        assert ("r_adjusted" in data) == key.startswith("classical")
        assert (tmp_path / f"example4_{key}.csv").exists()
    ol = np.load(tmp_path / "example4_open_loop.npz")
    assert 7.5 < float(ol["t_escape"]) < 8.5
    assert not list(tmp_path.glob("*.png"))


def test_script_and_figures(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    script = os.path.join(HERE, "..", "examples", "wing_rock.py")
    proc = subprocess.run(
        [sys.executable, script, "--outdir", str(tmp_path)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    names = ("wing_rock", "basis", "weights", "open_loop")
    for name in names:
        assert_png(tmp_path / f"example4_{name}.png")
        assert f"example4_{name}.png" in proc.stdout


def test_figures_draw_the_results_arrays():
    pytest.importorskip("matplotlib")
    from tmrac import plot

    res = examples.example4(t_final=6.0)
    fig = plot.wing_rock(res.tube, res.classical)
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    np.testing.assert_array_equal(lines["$\\phi$ (tube run)"].get_ydata(), res.tube.x[:, 0])
    np.testing.assert_array_equal(lines["$\\phi_r^+$"].get_ydata(), res.tube.xr_upper[:, 0])
    bottom = {ln.get_label(): ln for ln in fig.axes[2].get_lines()}
    np.testing.assert_array_equal(
        bottom["$|u|$ classical MRAC"].get_ydata(), np.abs(res.classical.u)
    )
    fig = plot.wing_rock_weights(res.tube, res.theta_star, examples.WING_ROCK_TERMS)
    assert len([a for a in fig.axes if a.get_visible()]) == 6
    first = fig.axes[0].get_lines()
    np.testing.assert_array_equal(first[0].get_ydata(), res.tube.theta[:, 2])
    assert first[1].get_ydata()[0] == pytest.approx(-examples.wing_rock_weights()[0])
    # the φ and p panels also show the sums of the two gains of a state that is a term
    assert len(fig.axes[1].get_lines()) == 4 and len(fig.axes[3].get_lines()) == 2
    fig = plot.wing_rock_basis(res.runs, WING_ROCK_RUNS, rms_from=5.0)
    assert len(fig.axes[0].get_lines()) == 4 + 1
    fig = plot.wing_rock_open_loop(res.open_loop.t, res.open_loop.x, res.tube)
    assert len(fig.axes[0].get_lines()) == 3
    plot.plt.close("all")


def test_a_python_plant_honours_max_abs_signals_and_progress():
    """The Python-plant loop takes simulate's options as the compiled loop does, and a
    single-input controller gets its own kind of result."""
    ref = tmrac.ReferenceModel(A=[[-5.0]], b=[2.0])
    ctrl = tmrac.StateFeedbackTMRAC(ref, dt=1e-3, tube=(-1, 1), gamma_i=9.0, gamma_p=0.6, Q=5.0)
    plant = tmrac.NonlinearPlant(f=lambda t, x, u: np.array([x[0] + 0.5 * u]), x0=[0.0])
    res = tmrac.simulate(plant, ctrl, 3.0, 1.0)
    linear = tmrac.simulate(tmrac.LinearPlant(A=[[1.0]], b=[0.5]), ctrl, 3.0, 1.0)
    assert type(res) is type(linear)
    for name in ("x", "u", "uc", "S", "theta", "theta_c", "e"):
        assert getattr(res, name).shape == getattr(linear, name).shape, name
        np.testing.assert_allclose(getattr(res, name), getattr(linear, name), atol=1e-10)
    with pytest.raises(tmrac.SimulationError, match=r"^step \d+: \|u\| exceeded max_abs = 1.0"):
        tmrac.simulate(plant, ctrl, 3.0, 1.0, max_abs=1.0)
    only = tmrac.simulate(plant, ctrl, 3.0, 0.1, signals=["u"])
    assert only.x is None and only.u.shape == (100,)
    calls = []
    tmrac.simulate(plant, ctrl, 3.0, 3.0, progress=lambda done, total: calls.append((done, total)))
    assert calls[0] == (0, 3000) and calls[-1] == (3000, 3000) and len(calls) == 4
    with pytest.raises(tmrac.InvalidParameterError, match="^allow_nonminimum_phase"):
        tmrac.simulate(plant, ctrl, 3.0, 0.1, allow_nonminimum_phase=True)
