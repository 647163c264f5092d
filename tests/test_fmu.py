"""The FMU export (tmrac.fmu, the generic binary cpp/fmu/tmrac_fmu.cpp) through fmpy.

fmpy's model-description validation passes; a closed loop stepped through fmpy's FMU2Slave
with the plant in Python reproduces tmrac.simulate to 1e-12 on Examples 1, 2, 3 and 4 (the
wing rock, a basis phi(x), the plant by RK4 in Python) and with robust options, objectives and
bases of two inputs; fmpy.simulate_fmu runs an FMU open loop from an input table;
communication steps of K h, the refusal of any other step, the output before the first step,
fmi2Reset, FMU states (get/set, serialised), parameters, the band inputs, refused samples, the
logged reasons; the `tmrac export-fmu` command; the FMU compiles against the standard's own
FMI 2.0 headers.

The binary is tmrac/_fmu/tmrac_fmu.so of the package (TMRAC_FMU_BINARY overrides it, for a
build tree).
"""

import ctypes
import math
import os
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from cli_runner import cli

import tmrac
import tmrac.fmu as tfmu
from tmrac import examples
from tmrac.examples import EXAMPLE1, EXAMPLE2, EXAMPLE3, EXAMPLE4

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.validation import validate_fmu  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CONFIGS = os.path.join(ROOT, "examples", "configs")
BINARY = tfmu.binary_path()  # TMRAC_FMU_BINARY overrides the installed one
TOL = 1e-12
X, R, LOWER, UPPER, U, UC, STATUS = 10000, 20000, 30000, 40000, 50000, 60000, 1


@pytest.fixture(scope="module", autouse=True)
def _binary():
    if not os.path.isfile(BINARY):
        pytest.fail(
            f"no FMU binary at {BINARY}: install tmrac (pip install .) or set TMRAC_FMU_BINARY "
            "to a build's tmrac_fmu.so"
        )


def export(ctrl, path, **kw):
    return tfmu.export(ctrl, str(path), binary=BINARY, **kw)


# --- the examples' setups, as tmrac.examples builds them ------------------------------------


def example1_setup(r=3.0, **kw):
    p = EXAMPLE1
    ref = tmrac.ReferenceModel(A=[[p["a_r"]]], b=[p["b_r"]])
    plant = tmrac.LinearPlant(A=[[p["a"]]], b=[p["b"]], x0=[p["y0"]])
    opts = dict(
        dt=p["dt"],
        tube=p["tube"],
        gamma_c=p["gamma_c"],
        eps=p["eps"],
        gamma_i=p["gamma_i"],
        gamma_p=p["gamma_p"],
        Q=p["Q"],
    )
    opts.update(kw)
    return plant, tmrac.StateFeedbackTMRAC(ref, **opts), r


def example2_setup(**kw):
    p = EXAMPLE2
    ref = tmrac.ReferenceModel.from_transfer_function(p["ref_num"], p["ref_den"])
    plant = tmrac.LinearPlant.from_transfer_function(
        [p["kp"], p["kp"] * p["b0"]], [1.0, p["a1"], p["a0"]]
    )
    opts = dict(
        order=2,
        lam=p["lam"],
        dt=p["dt"],
        gamma_i=p["gamma_i"],
        gamma_p=p["gamma_p"],
        tube=p["tube"],
        gamma_c=p["gamma_c"],
        eps=p["eps"],
    )
    opts.update(kw)
    return plant, tmrac.OutputFeedbackTMRAC(ref, **opts), p["r"]


def example3_setup(**kw):
    p = EXAMPLE3
    B = np.array(p["B"])
    ref = tmrac.ReferenceModel(A=p["A_r"], B=p["B_r_scale"] * B)
    plant = tmrac.LinearPlant(A=p["A"], B=B @ np.diag(p["lam"]))
    opts = dict(
        dt=p["dt"],
        tube=p["tube"],
        gamma_c=p["gamma_c"],
        eps=p["eps"],
        gamma_i=p["gamma_i"],
        gamma_p=p["gamma_p"],
        Q=p["Q"],
        B=B,
    )
    opts.update(kw)
    n = int(round(p["t_final"] / p["dt"]))
    t = np.arange(n) * p["dt"]
    r = np.where((t < p["t_switch"])[:, None], p["r_before"], p["r_after"])
    return plant, tmrac.StateFeedbackTMRAC(ref, **opts), r


def example4_setup(tube=True, **kw):
    """Example 4 (SPEC §11), the controller with the basis as tmrac.examples builds it."""
    p = EXAMPLE4
    ref = tmrac.ReferenceModel(A=p["A_r"], B=p["B_r"])
    opts = dict(
        dt=p["dt"],
        Q=p["Q"],
        gamma_i=p["gamma_i"],
        gamma_p=p["gamma_p"],
        B=p["B"],
        basis=examples.wing_rock_basis(),
    )
    if tube:
        opts.update(tube=p["tube"], gamma_c=p["gamma_c"], eps=p["eps"])
    else:
        opts.update(tube=None)
    opts.update(kw)
    r, _ = examples.example4_reference()
    return examples.wing_rock_plant(), tmrac.StateFeedbackTMRAC(ref, **opts), r


# A basis of every kind of term for two states, and a plant of two inputs with its uncertainty.
MIXED_BASIS = dict(
    constant=True,
    monomials=[([1, 0], [0, 1]), ([2, 1], [0, 0])],
    rbf=([[0.5, -0.2], [-0.4, 0.3]], [0.7, 1.1]),
)


def mixed_setup(**kw):
    basis = tmrac.Basis(**MIXED_BASIS)
    W = 0.3 * np.cos(np.arange(2 * basis.size, dtype=float)).reshape(basis.size, 2)
    plant = tmrac.NonlinearPlant(
        A=[[0.0, 1.0], [-1.0, -0.5]],
        B=[[1.2, 0.0], [0.3, 0.8]],
        basis=basis,
        W=W,
        x0=[0.4, -0.2],
    )
    ref = tmrac.ReferenceModel(A=[[-2.0, 0.5], [0.0, -3.0]], B=[[2.0, 0.0], [0.0, 3.0]])
    opts = dict(
        dt=1e-3,
        tube=([-0.4, -0.3], [0.4, 0.5]),
        gamma_i=5.0,
        gamma_p=0.2,
        basis=basis,
        B=[[1.0, 0.0], [0.0, 1.0]],
    )
    opts.update(kw)
    n_steps = 3000
    t = np.arange(n_steps) * 1e-3
    r = np.stack([np.sin(2.0 * t), np.where(t < 1.5, 1.0, -0.5)], axis=1)
    return plant, tmrac.StateFeedbackTMRAC(ref, **opts), r


# --- driving an FMU ------------------------------------------------------------------------


class Slave:
    """An FMU instance through fmpy.fmi2.FMU2Slave; the FMU's log messages in ``messages``."""

    def __init__(self, path, start=True):
        self.dir_path = path
        md = read_model_description(path)
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.dir = extract(path)
        self.messages = []

        def log(env, name, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self._cb = cb  # kept alive with the instance
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="ctrl",
        )
        self.fmu.instantiate(callbacks=cb)
        if start:
            self.start()

    def start(self, **params):
        self.fmu.setupExperiment(startTime=0.0)
        self.set(**params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def set(self, **values):
        """Set variables by name (``**{"gamma_i[1,1]": 12.0}`` for indexed names)."""
        for name, value in values.items():
            v = next(v for v in self.md.modelVariables if v.name == name)
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.fmu.setInteger([v.valueReference], [int(value)])
            else:
                self.fmu.setBoolean([v.valueReference], [bool(value)])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


class Plant:
    """x_{k+1} = Phi x_k + Gamma u_k with the very (Phi, Gamma) of tmrac.simulate's plant: the
    exponential of [[A h, B h], [0, 0]] by tmrac.zoh (for m inputs, of A' = [[A, B_1..m-1],
    [0, 0]] and b' = [B_m; 0], whose augmented matrix is that same one)."""

    def __init__(self, plant, dt):
        A = np.asarray(plant.A, dtype=float)
        B = np.asarray(plant.B if plant.inputs > 1 else plant.b, dtype=float).reshape(len(A), -1)
        n, m = B.shape
        A1 = np.zeros((n + m - 1, n + m - 1))
        A1[:n, :n], A1[:n, n:] = A, B[:, : m - 1]
        b1 = np.zeros(n + m - 1)
        b1[:n] = B[:, m - 1]
        Phi, g = tmrac.zoh(A1, b1, dt)
        Phi = np.asarray(Phi)
        self.Phi = Phi[:n, :n]
        self.G = np.hstack([Phi[:n, n:], np.asarray(g)[:n, None]])
        self.x = np.array(plant.x0, dtype=float)
        self.c = None if plant.c is None else np.asarray(plant.c, dtype=float)

    def output(self):
        return self.x if self.c is None else np.array([self.c @ self.x])

    def advance(self, u):
        self.x = self.Phi @ self.x + self.G @ np.atleast_1d(u)


class RK4Plant:
    """x' = A x + B (u + W^T phi(x)) by classical RK4, ``substeps`` per step, in Python floats
    in the operations' order of tmrac.NonlinearPlant (cpp/include/tmrac/nonlinear_plant.hpp,
    phi as tmrac::StandardBasis evaluates it: x^a by a products, |x - c|^2 / (2 sigma^2) as
    |x - c|^2 times 1 / (2 sigma sigma))."""

    def __init__(self, plant):
        self.A = np.asarray(plant.A, dtype=float).tolist()
        self.B = np.asarray(plant.B, dtype=float).reshape(len(self.A), -1).tolist()
        self.Wt = np.asarray(plant.W, dtype=float).reshape(-1, len(self.B[0])).T.tolist()
        spec = plant.basis._spec
        self.constant = bool(spec.constant)
        self.terms = [
            (list(map(int, a)), list(map(int, b)))
            for a, b in zip(np.asarray(spec.powers), np.asarray(spec.abs_powers))
        ]
        sig = np.asarray(spec.sigmas, dtype=float)
        self.rbf = [
            (list(map(float, c)), 1.0 / (2.0 * (s * s)))
            for c, s in zip(np.asarray(spec.centers), sig)
        ]
        self.sub = int(plant.substeps)
        self.x = [float(v) for v in plant.x0]

    @staticmethod
    def _power(v, e):
        out = 1.0
        for _ in range(e):
            out *= v
        return out

    def phi(self, x):
        out = [1.0] if self.constant else []
        for a, b in self.terms:
            prod = 1.0
            for xi, ai, bi in zip(x, a, b):
                if ai:
                    prod *= self._power(xi, ai)
                if bi:
                    prod *= self._power(abs(xi), bi)
            out.append(prod)
        for c, inv in self.rbf:
            sq = 0.0
            for xi, ci in zip(x, c):
                sq += (xi - ci) * (xi - ci)
            out.append(math.exp(-sq * inv))
        return out

    def f(self, x, w):
        ph = self.phi(x)
        drive = []
        for wj, row in zip(w, self.Wt):
            for wij, pi in zip(row, ph):
                wj += wij * pi
            drive.append(wj)
        out = []
        for Ai, Bi in zip(self.A, self.B):
            v = 0.0
            for aik, xk in zip(Ai, x):
                v += aik * xk
            for bij, dj in zip(Bi, drive):
                v += bij * dj
            out.append(v)
        return out

    def output(self):
        return self.x

    def advance(self, u):
        w = [float(v) for v in np.atleast_1d(u)]
        h = self.dt / self.sub
        x = self.x
        for _ in range(self.sub):
            k1 = self.f(x, w)
            k2 = self.f([xi + (0.5 * h) * ki for xi, ki in zip(x, k1)], w)
            k3 = self.f([xi + (0.5 * h) * ki for xi, ki in zip(x, k2)], w)
            k4 = self.f([xi + h * ki for xi, ki in zip(x, k3)], w)
            x = [
                xi + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d)
                for xi, a, b, c, d in zip(x, k1, k2, k3, k4)
            ]
        self.x = x


def stepper(plant, dt):
    """The plant stepped in Python: exact ZOH for a linear one, RK4 for a nonlinear one."""
    if isinstance(plant, tmrac.NonlinearPlant):
        pl = RK4Plant(plant)
        pl.dt = dt
        return pl
    return Plant(plant, dt)


def closed_loop(path, plant, r, n_steps, dt, H=None):
    """The loop of SPEC §5 with the FMU as the controller: at t_k set x_k (or y_k) and r_k,
    doStep(t_k, h), read u_k, advance the plant. Returns u and u_c, (N, m)."""
    s = Slave(path)
    pl = stepper(plant, dt)
    m = np.shape(r)[-1] if np.ndim(r) == 2 else 1
    xs = [s.vr[n] for n in s.vr if n == "y" or n.startswith("x_")]
    rs = [R + j for j in range(m)]
    us, ucs = [U + j for j in range(m)], [UC + j for j in range(m)]
    u = np.empty((n_steps, m))
    uc = np.empty((n_steps, m))
    for k in range(n_steps):
        s.fmu.setReal(xs, list(pl.output()))
        s.fmu.setReal(rs, list(np.atleast_1d(r[k] if np.ndim(r) == 2 else r)))
        s.fmu.doStep(k * dt, dt)
        u[k] = s.fmu.getReal(us)
        uc[k] = s.fmu.getReal(ucs)
        assert s.fmu.getInteger([STATUS]) == [0]
        pl.advance(u[k])
    s.close()
    return u, uc


def check_against_simulate(tmp_path, plant, ctrl, r, t_final, name):
    path = export(ctrl, tmp_path / f"{name}.fmu")
    assert validate_fmu(path) == []
    res = tmrac.simulate(plant, ctrl, r=r, t_final=t_final)
    n_steps = res.u.shape[0]
    u, uc = closed_loop(path, plant, r, n_steps, ctrl.dt)
    ref_u = np.reshape(res.u, (n_steps, -1))
    ref_uc = np.reshape(res.uc, (n_steps, -1))
    err = max(np.max(np.abs(u - ref_u)), np.max(np.abs(uc - ref_uc)))
    assert err <= TOL, f"{name}: max |u_fmu - u_simulate| = {err:.3g}"
    assert np.max(np.abs(ref_u)) > 0.1  # a run that does something
    return err


# --- closed loops against tmrac.simulate -------------------------------------------------------


@pytest.mark.parametrize("r", [3.0, -3.0])
def test_example1_closed_loop_reproduces_simulate(tmp_path, r):
    plant, ctrl, r = example1_setup(r=r)
    check_against_simulate(tmp_path, plant, ctrl, r, EXAMPLE1["t_final"], "example1")


def test_example2_closed_loop_reproduces_simulate(tmp_path):
    plant, ctrl, r = example2_setup()
    check_against_simulate(tmp_path, plant, ctrl, r, EXAMPLE2["t_final"], "example2")


def test_example3_closed_loop_reproduces_simulate(tmp_path):
    plant, ctrl, r = example3_setup()
    assert isinstance(ctrl, tmrac.MimoStateFeedbackTMRAC)
    check_against_simulate(tmp_path, plant, ctrl, r, EXAMPLE3["t_final"], "example3")


@pytest.mark.parametrize(
    "options",
    [
        dict(tube=None),  # classical MRAC
        dict(sigma=0.05, nu=0.1, dead_zone=0.01, theta_max=20.0),
        dict(sigma0=0.2, M0=5.0, u_max=4.0, hedge=True),
        dict(u_max=4.0, hedge=False, theta_box=([-30.0, -30.0], [30.0, 30.0])),
        dict(parametrization=2, theta0=[-2.0, 1.0], xr0=[0.3], theta_c0=0.2),
        dict(objective=tmrac.Objective(W=10.0, u_pref="nearest_zero")),
        dict(objective=tmrac.Objective(R=2.0, R_rate=0.5, W=1.0, u_pref=0.25, u_bound=5.0)),
        dict(sign=1, eps=0.3, gamma_c=2.0),
    ],
    ids=[
        "classical",
        "robust",
        "switching-limit",
        "box-nohedge",
        "param2",
        "nearest",
        "obj",
        "gains",
    ],
)
def test_options_reproduce_simulate(tmp_path, options):
    plant, ctrl, r = example1_setup(**options)
    check_against_simulate(tmp_path, plant, ctrl, r, 3.0, "options")


@pytest.mark.parametrize(
    "options",
    [
        dict(tube=None),
        dict(sigma=0.05, dead_zone=0.001, u_max=[3.0, 2.5]),
        dict(
            objective=tmrac.Objective(
                R=[[2.0, 0.1], [0.1, 1.0]], R_rate=0.2, W=1.0, u_pref="nearest_zero"
            ),
            tube=([-0.5, -0.3], [0.5, 0.4]),
        ),
    ],
    ids=["classical", "robust", "objective"],
)
def test_mimo_options_reproduce_simulate(tmp_path, options):
    plant, ctrl, r = example3_setup(**options)
    r = r[:3000]
    check_against_simulate(tmp_path, plant, ctrl, r, 3.0, "mimo")


def test_output_feedback_options_reproduce_simulate(tmp_path):
    plant, ctrl, r = example2_setup(sigma=0.01, u_max=8.0, tube=(-0.5, 0.8))
    check_against_simulate(tmp_path, plant, ctrl, r, 3.0, "output")


@pytest.mark.parametrize("tube", [True, False], ids=["tube", "classical"])
def test_example4_closed_loop_reproduces_simulate(tmp_path, tube):
    plant, ctrl, r = example4_setup(tube=tube)
    assert isinstance(ctrl, tmrac.MimoStateFeedbackTMRAC) and ctrl.inputs == 1
    t_final = EXAMPLE4["t_final"] if tube else 7.0
    r = r[: int(round(t_final / ctrl.dt)), None]  # (N, 1): one column per input
    check_against_simulate(tmp_path, plant, ctrl, r, t_final, "example4")


@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(tube=None, sigma=0.05, theta_max=30.0),
        dict(
            nu=0.1,
            dead_zone=0.001,
            u_max=[4.0, 3.0],
            objective=tmrac.Objective(R=[[2.0, 0.1], [0.1, 1.0]], R_rate=0.2, W=0.5),
        ),
    ],
    ids=["tube", "classical-robust", "limits-objective"],
)
def test_basis_of_two_inputs_reproduces_simulate(tmp_path, options):
    plant, ctrl, r = mixed_setup(**options)
    assert ctrl.inputs == 2 and ctrl.basis_size == 5
    check_against_simulate(tmp_path, plant, ctrl, r, 3.0, "mixed")


# --- fmpy.simulate_fmu, open loop ----------------------------------------------------------


def test_simulate_fmu_open_loop_from_input_table(tmp_path):
    plant, ctrl, _ = example1_setup()
    path = export(ctrl, tmp_path / "open.fmu")
    dt, n = ctrl.dt, 2000
    t = np.arange(n + 1) * dt
    table = np.zeros(n + 1, dtype=[("time", float), ("x_1", float), ("r", float)])
    table["time"], table["x_1"], table["r"] = t, 0.5 * np.sin(3 * t), 2.0 + np.cos(t)
    res = fmpy.simulate_fmu(
        path,
        stop_time=n * dt,
        output_interval=dt,
        input=table,
        output=["x_1", "r", "u", "u_c", "status"],
    )
    assert res.shape[0] == n + 1
    # Row k + 1 holds, after doStep(t_k, h), the inputs set at t_k and u_k.
    assert res["u"][0] == 0.0 and res["status"][0] == 0  # before the first step
    ctrl.reset()
    u = np.array([ctrl.step([x], r) for x, r in zip(res["x_1"][1:], res["r"][1:])])
    np.testing.assert_array_equal(res["u"][1:], u)
    np.testing.assert_allclose(res["x_1"][1:], table["x_1"][:-1], rtol=0, atol=1e-12)
    assert np.all(res["status"] == 0) and np.max(np.abs(u)) > 0.1


# --- model description, export ------------------------------------------------------------


def test_model_description_variables(tmp_path):
    _, ctrl, _ = example3_setup()
    path = export(ctrl, tmp_path / "mimo.fmu")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == "tmrac_fmu"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.defaultExperiment.stepSize == "0.001" or float(md.defaultExperiment.stepSize) == 1e-3
    by = {v.name: v for v in md.modelVariables}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    assert inputs == [
        "x_1",
        "x_2",
        "x_3",
        "x_4",
        "r_1",
        "r_2",
        "tube_lower_1",
        "tube_lower_2",
        "tube_upper_1",
        "tube_upper_2",
    ]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outputs == ["u_1", "u_2", "u_c_1", "u_c_2", "status"]
    assert float(by["tube_lower_1"].start) == -0.5 and float(by["tube_upper_2"].start) == 0.5
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert float(params["gamma_c"].start) == 1.0 and float(params["eps"].start) == 0.5
    assert float(params["gamma_i[1,1]"].start) == 10.0 and float(params["gamma_i[1,2]"].start) == 0
    assert float(params["gamma_p[6,6]"].start) == 1.0
    assert params["hedge"].type == "Boolean" and params["parametrization"].type == "Integer"
    assert all(v.variability == "fixed" for v in params.values())
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        assert names == {
            "modelDescription.xml",
            "binaries/linux64/tmrac_fmu.so",
            "resources/tmrac_fmu.txt",
        }
        assert zf.read("binaries/linux64/tmrac_fmu.so") == open(BINARY, "rb").read()


def test_basis_model_description(tmp_path):
    _, ctrl, _ = example4_setup()
    path = export(ctrl, tmp_path / "wing_rock.fmu")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    io = [(v.name, v.causality) for v in md.modelVariables if v.causality in ("input", "output")]
    assert io == [
        ("x_1", "input"),
        ("x_2", "input"),
        ("r", "input"),
        ("tube_lower", "input"),
        ("tube_upper", "input"),
        ("u", "output"),
        ("u_c", "output"),
        ("status", "output"),
    ]
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    # Gains of n + p + m = 2 + 6 + 1 rows; the basis itself is fixed (resources only).
    assert float(params["gamma_i[9,9]"].start) == 10.0 and "gamma_i[10,10]" not in params
    assert float(params["gamma_p[9,9]"].start) == 0.5
    assert not any("basis" in name for name in params)
    assert "basis of 6 functions" in md.description
    with zipfile.ZipFile(path) as zf:
        config = zf.read("resources/tmrac_fmu.txt").decode()
    arrays = {
        line.split()[1]: line.split()[3:] for line in config.splitlines() if line[:6] == "array "
    }
    assert arrays["basis"] == ["1.0", "5.0", "0.0"]
    powers = np.array(arrays["basis_powers"], dtype=float).reshape(5, 2)
    abs_powers = np.array(arrays["basis_abs_powers"], dtype=float).reshape(5, 2)
    assert [(list(a), list(b)) for a, b in zip(powers, abs_powers)] == [
        (list(a), list(b)) for a, b in examples.WING_ROCK_MONOMIALS
    ]
    assert "basis_centers" not in arrays


def test_single_input_names_and_classical_has_no_band_inputs(tmp_path):
    _, ctrl, _ = example2_setup(tube=None)
    md = read_model_description(export(ctrl, tmp_path / "c.fmu"))
    names = [v.name for v in md.modelVariables if v.causality in ("input", "output")]
    assert names == ["y", "r", "u", "u_c", "status"]


def test_export_is_deterministic(tmp_path):
    _, ctrl, _ = example1_setup()
    a = open(export(ctrl, tmp_path / "a.fmu"), "rb").read()
    b = open(export(ctrl, tmp_path / "b.fmu"), "rb").read()
    assert a == b
    _, other, _ = example1_setup(gamma_c=2.0)
    assert (
        read_model_description(export(other, tmp_path / "c.fmu")).guid
        != read_model_description(str(tmp_path / "a.fmu")).guid
    )


def test_export_refusals(tmp_path):
    with pytest.raises(tmrac.InvalidParameterError, match="ctrl"):
        tfmu.export(object(), str(tmp_path / "x.fmu"), binary=BINARY)
    _, ctrl, _ = example1_setup()
    with pytest.raises(tmrac.InvalidParameterError, match="no FMU binary"):
        tfmu.export(ctrl, str(tmp_path / "x.fmu"), binary=str(tmp_path / "missing.so"))


def test_export_starts_from_the_initial_state(tmp_path):
    plant, ctrl, r = example1_setup()
    tmrac.simulate(plant, ctrl, r=r, t_final=1.0)  # ctrl has adapted
    fresh = example1_setup()[1]
    a, b = export(ctrl, tmp_path / "a.fmu"), export(fresh, tmp_path / "b.fmu")
    assert open(a, "rb").read() == open(b, "rb").read()


# --- stepping semantics ----------------------------------------------------------------------


def test_outputs_before_the_first_step(tmp_path):
    _, ctrl, _ = example1_setup()
    s = Slave(export(ctrl, tmp_path / "a.fmu"))
    assert s.fmu.getReal([U, UC]) == [0.0, 0.0] and s.fmu.getInteger([STATUS]) == [0]
    s.close()


def test_step_of_k_h_holds_the_inputs(tmp_path):
    _, ctrl, _ = example1_setup()
    path = export(ctrl, tmp_path / "a.fmu")
    a, b = Slave(path), Slave(path)
    h = ctrl.dt
    for k, x in enumerate([0.0, 0.2, -0.1, 0.4]):
        for s in (a, b):
            s.fmu.setReal([X, R], [x, 3.0])
        a.fmu.doStep(3 * k * h, 3 * h)
        for j in range(3):
            b.fmu.doStep((3 * k + j) * h, h)
        assert a.fmu.getReal([U, UC]) == b.fmu.getReal([U, UC])
    for s in (a, b):
        s.close()


@pytest.mark.parametrize("H, t, why", [(1.5e-3, 0.0, "multiple"), (1e-3, 5e-3, "skipped")])
def test_other_steps_are_errors_with_a_reason(tmp_path, H, t, why):
    _, ctrl, _ = example1_setup()
    s = Slave(export(ctrl, tmp_path / "a.fmu"))
    s.fmu.setReal([X, R], [0.1, 3.0])
    with pytest.raises(FMICallException) as exc:
        s.fmu.doStep(t, H)
    assert exc.value.status == 3  # fmi2Error
    assert any(st == 3 and why in msg for st, _, msg in s.messages), s.messages
    # The refused step changed nothing: the next one is a fresh instance's first.
    fresh = Slave(s.dir_path)
    for x in (s, fresh):
        x.fmu.setReal([X, R], [0.1, 3.0])
        x.fmu.doStep(0.0, 1e-3)
        x.fmu.setReal([X], [0.3])
        x.fmu.doStep(1e-3, 1e-3)
    assert s.fmu.getReal([U, UC]) == fresh.fmu.getReal([U, UC]) != [0.0, 0.0]
    s.close()
    fresh.close()


def test_refused_sample_holds_u_and_warns(tmp_path):
    _, ctrl, _ = example1_setup()
    s = Slave(export(ctrl, tmp_path / "a.fmu"))
    s.fmu.setReal([X, R], [0.5, 3.0])
    s.fmu.doStep(0.0, 1e-3)
    s.fmu.doStep(1e-3, 1e-3)
    held = s.fmu.getReal([U])
    s.fmu.setReal([X], [float("nan")])
    s.fmu.doStep(2e-3, 1e-3)  # fmi2Warning (fmpy raises from fmi2Error on)
    assert s.fmu.getReal([U]) == held and s.fmu.getInteger([STATUS]) == [1]
    assert any(st == 1 and "refused" in msg for st, _, msg in s.messages), s.messages
    s.close()


def test_band_inputs_move_the_band(tmp_path):
    plant, ctrl, r = example1_setup()
    s = Slave(export(ctrl, tmp_path / "a.fmu"))
    pl = Plant(plant, ctrl.dt)
    ctrl.reset()
    for k in range(2000):
        band = (-1.0, 1.0) if k < 700 else (-0.2 - k * 1e-4, 0.3)
        ctrl.tube = band
        s.fmu.setReal([X, R, LOWER, UPPER], [pl.x[0], r, *band])
        s.fmu.doStep(k * ctrl.dt, ctrl.dt)
        u = ctrl.step(pl.x, r)
        assert s.fmu.getReal([U, UC]) == [u, ctrl.uc]
        pl.advance(u)
    # An invalid band is refused with a warning and the previous one kept.
    s.fmu.setReal([LOWER, UPPER], [1.0, 0.0])
    s.fmu.doStep(2000 * ctrl.dt, ctrl.dt)
    assert any(st == 1 and "band refused" in msg for st, _, msg in s.messages), s.messages
    s.close()


# --- reset, FMU state ----------------------------------------------------------------------


def drive(s, k0, n, dt=1e-3):
    out = []
    for k in range(k0, k0 + n):
        s.fmu.setReal([X, R], [0.4 * np.sin(0.01 * k), 3.0])
        s.fmu.doStep(k * dt, dt)
        out.append(s.fmu.getReal([U, UC]))
    return out


def state_round_trip(path, drive_fn, k):
    """Steps 0..k-1, saves the FMU state, steps k more; restoring and serialising the
    state into a second instance repeat those k steps bit for bit. Returns (first slave,
    second slave, the serialised state, the first k steps' outputs, the next k's)."""
    s = Slave(path)
    first = drive_fn(s, 0, k)
    state = s.fmu.getFMUstate()
    later = drive_fn(s, k, k)
    s.fmu.setFMUstate(state)
    assert drive_fn(s, k, k) == later  # bit for bit
    data = s.fmu.serializeFMUstate(state)
    s.fmu.freeFMUstate(state)
    other = Slave(path)  # another instance of the same FMU, through the serialised bytes
    restored = other.fmu.deSerializeFMUstate(data)
    other.fmu.setFMUstate(restored)
    assert drive_fn(other, k, k) == later
    other.fmu.freeFMUstate(restored)
    return s, other, data, first, later


def test_fmu_state_get_set_and_serialised(tmp_path):
    _, ctrl, _ = example1_setup()
    path = export(ctrl, tmp_path / "a.fmu")
    s, other, data, _, first = state_round_trip(path, drive, 500)
    # A state of another FMU (other sizes) is refused, by name.
    _, ctrl2, _ = example2_setup()
    third = Slave(export(ctrl2, tmp_path / "b.fmu"))
    with pytest.raises(FMICallException):
        third.fmu.setFMUstate(third.fmu.deSerializeFMUstate(data))
    assert any("another kind or size" in msg for _, _, msg in third.messages)
    for x in (s, other, third):
        x.close()


def test_reset_starts_over(tmp_path):
    _, ctrl, _ = example1_setup()
    s = Slave(export(ctrl, tmp_path / "a.fmu"))
    first = drive(s, 0, 300)
    s.fmu.reset()
    s.start()
    assert s.fmu.getReal([U]) == [0.0]
    assert drive(s, 0, 300) == first
    s.close()


def test_mimo_fmu_state(tmp_path):
    _, ctrl, _ = example3_setup()
    s = Slave(export(ctrl, tmp_path / "a.fmu"))
    xs, rs, us = [X + i for i in range(4)], [R, R + 1], [U, U + 1]

    def run(k0, n):
        out = []
        for k in range(k0, k0 + n):
            s.fmu.setReal(xs, [0.1 * np.sin(0.01 * k + i) for i in range(4)])
            s.fmu.setReal(rs, [1.0, -1.0])
            s.fmu.doStep(k * 1e-3, 1e-3)
            out.append(s.fmu.getReal(us))
        return out

    run(0, 200)
    state = s.fmu.getFMUstate()
    first = run(200, 200)
    s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(s.fmu.serializeFMUstate(state)))
    assert run(200, 200) == first
    s.close()


def drive_wing_rock(s, k0, n, dt=1e-3):
    out = []
    for k in range(k0, k0 + n):
        s.fmu.setReal([X, X + 1], [0.5 * np.cos(0.01 * k), -0.3 * np.sin(0.013 * k)])
        s.fmu.setReal([R], [1.0 if k > 100 else 0.0])
        s.fmu.doStep(k * dt, dt)
        out.append(s.fmu.getReal([U, UC]))
    return out


def test_basis_fmu_state_and_reset(tmp_path):
    _, ctrl, _ = example4_setup()
    path = export(ctrl, tmp_path / "a.fmu")
    s, other, data, first, _ = state_round_trip(path, drive_wing_rock, 300)
    # The same controller stepped in Python: the FMU's u from the same inputs.
    ctrl.reset()
    for k, (u, uc) in enumerate(first):
        x = [0.5 * np.cos(0.01 * k), -0.3 * np.sin(0.013 * k)]
        assert ctrl.step(x, 1.0 if k > 100 else 0.0) == u and ctrl.uc[0] == uc
    # A state of the controller without the basis (fewer gain rows) is refused.
    _, linear, _ = example4_setup(basis=None)
    third = Slave(export(linear, tmp_path / "b.fmu"))
    with pytest.raises(FMICallException):
        third.fmu.setFMUstate(third.fmu.deSerializeFMUstate(data))
    assert any("another kind or size" in msg for _, _, msg in third.messages)
    # fmi2Reset: from the start again, the same steps.
    s.fmu.reset()
    s.start()
    assert s.fmu.getReal([U]) == [0.0]
    assert drive_wing_rock(s, 0, 300) == first
    for x in (s, other, third):
        x.close()


def _with_config(tmp_path, path, edit):
    """A copy of the FMU at path with its resources/tmrac_fmu.txt passed through edit."""
    out = tmp_path / ("edited_" + os.path.basename(path))
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "resources/tmrac_fmu.txt":
                data = edit(data.decode()).encode()
            dst.writestr(info, data)
    return str(out)


def _set_array(name, values):
    def edit(text):
        lines = [line for line in text.splitlines() if not line.startswith(f"array {name} ")]
        lines.append(f"array {name} {len(values)} " + " ".join(map(repr, values)))
        return "\n".join(lines) + "\n"

    return edit


@pytest.mark.parametrize(
    "name, values, why",
    [
        ("basis_powers", [1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, -3.0, 0.0], "basis.monomials"),
        ("basis_abs_powers", [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.5, 0.0], "integers"),
        ("basis_powers", [1.0, 0.0], "basis_powers has 2 entries, expected 10"),
        ("basis", [1.0, 5.0], "expected 3"),
        ("basis_sigmas", [-1.0], "basis_sigmas has 1 entries, expected 0"),
    ],
)
def test_bad_basis_fields_are_named(tmp_path, name, values, why):
    _, ctrl, _ = example4_setup()
    path = _with_config(tmp_path, export(ctrl, tmp_path / "a.fmu"), _set_array(name, values))
    s = Slave(path, start=False)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert any(st == 3 and why in msg for st, _, msg in s.messages), s.messages
    s.close()


def test_bad_rbf_width_is_named(tmp_path):
    _, ctrl, _ = mixed_setup()
    edit = _set_array("basis_sigmas", [0.7, 0.0])
    s = Slave(_with_config(tmp_path, export(ctrl, tmp_path / "m.fmu"), edit), start=False)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert any(st == 3 and "basis.rbf" in msg for st, _, msg in s.messages), s.messages
    s.close()


# --- parameters --------------------------------------------------------------------------------


def test_parameters_before_initialisation(tmp_path):
    plant, _, r = example1_setup()
    _, ctrl, _ = example1_setup()
    path = export(ctrl, tmp_path / "a.fmu")
    changed = dict(gamma_c=2.5, eps=0.3, **{"gamma_i[1,1]": 12.0, "gamma_p[2,2]": 0.2})
    s = Slave(path, start=False)
    s.start(**changed)
    _, want, _ = example1_setup(
        gamma_c=2.5, eps=0.3, gamma_i=np.diag([12.0, 9.0]), gamma_p=np.diag([0.6, 0.2])
    )
    res = tmrac.simulate(plant, want, r=r, t_final=1.0)
    pl = Plant(plant, want.dt)
    for k in range(res.u.shape[0]):
        s.fmu.setReal([X, R], [pl.x[0], r])
        s.fmu.doStep(k * want.dt, want.dt)
        u = s.fmu.getReal([U])[0]
        assert abs(u - res.u[k]) <= TOL
        pl.advance(u)
    # Fixed: refused once initialised.
    with pytest.raises(FMICallException):
        s.set(gamma_c=1.0)
    assert any("fixed" in msg for _, _, msg in s.messages)
    s.close()


def test_bad_parameter_is_named_at_initialisation(tmp_path):
    _, ctrl, _ = example1_setup()
    s = Slave(export(ctrl, tmp_path / "a.fmu"), start=False)
    s.fmu.setupExperiment(startTime=0.0)
    s.set(eps=-1.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert any(st == 3 and "eps" in msg for st, _, msg in s.messages), s.messages
    s.close()


def test_guid_and_resources_are_checked(tmp_path):
    _, ctrl, _ = example1_setup()
    path = export(ctrl, tmp_path / "a.fmu")
    md = read_model_description(path)
    d = extract(path)
    try:
        lib = ctypes.CDLL(os.path.join(d, "binaries", "linux64", "tmrac_fmu.so"))
        lib.fmi2Instantiate.restype = ctypes.c_void_p
        lib.fmi2Instantiate.argtypes = [
            ctypes.c_char_p,
            ctypes.c_int,
            ctypes.c_char_p,
            ctypes.c_char_p,
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.c_int,
        ]
        uri = ("file://" + os.path.join(d, "resources")).encode()
        assert lib.fmi2Instantiate(b"a", 1, b"{wrong}", uri, None, 0, 0) is None
        assert (
            lib.fmi2Instantiate(b"a", 1, md.guid.encode(), b"file:///nowhere", None, 0, 0) is None
        )
        c = lib.fmi2Instantiate(b"a", 1, md.guid.encode(), uri, None, 0, 0)
        assert c is not None
        lib.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
        lib.fmi2FreeInstance(c)
        assert lib.fmi2Instantiate(b"a", 0, md.guid.encode(), uri, None, 0, 0) is None  # ME
    finally:
        shutil.rmtree(d, ignore_errors=True)


# --- the command ------------------------------------------------------------------------------


def test_cli_export_fmu(tmp_path, monkeypatch):
    out = tmp_path / "ex1.fmu"
    monkeypatch.setenv("TMRAC_FMU_BINARY", BINARY)
    proc = cli("export-fmu", os.path.join(CONFIGS, "example1.toml"), "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out}" in proc.stdout
    assert validate_fmu(str(out)) == []
    # The same controller as the config's: the same FMU as exporting it from Python.
    cfg = tmrac.config.load_config(os.path.join(CONFIGS, "example1.toml"))
    assert open(out, "rb").read() == open(export(cfg.controller(), tmp_path / "b.fmu"), "rb").read()
    proc = cli("export-fmu", os.path.join(CONFIGS, "example3.toml"), "-o", tmp_path / "e3.fmu")
    assert proc.returncode == 0, proc.stderr
    # A controller with a basis ([basis] table): the FMU of the config's controller.
    wing = os.path.join(CONFIGS, "wing_rock.toml")
    proc = cli("export-fmu", wing, "-o", tmp_path / "wr.fmu")
    assert proc.returncode == 0, proc.stderr
    assert validate_fmu(str(tmp_path / "wr.fmu")) == []
    ctrl = tmrac.config.load_config(wing).controller()
    assert ctrl.basis_size == 6
    exported = open(export(ctrl, tmp_path / "wr2.fmu"), "rb").read()
    assert open(tmp_path / "wr.fmu", "rb").read() == exported
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nA = [[1.0]]\n")
    proc = cli("export-fmu", bad, "-o", tmp_path / "bad.fmu")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "error" in proc.stderr


# --- the standard's own headers ---------------------------------------------------------------


def test_fmu_source_compiles_against_the_fmi2_headers():
    src = os.path.join(ROOT, "cpp", "fmu", "tmrac_fmu.cpp")
    headers = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
    cxx = shutil.which(os.environ.get("CXX", "c++"))
    if not (os.path.isfile(src) and os.path.isfile(os.path.join(headers, "fmi2Functions.h"))):
        pytest.skip("needs the source tree and fmpy's FMI 2.0 headers")
    if cxx is None:
        pytest.skip("no C++ compiler")
    proc = subprocess.run(
        [
            cxx,
            "-std=c++17",
            "-fsyntax-only",
            "-Wall",
            "-Werror",
            "-DTMRAC_FMI2_HEADERS",
            "-I",
            headers,
            "-I",
            os.path.join(ROOT, "cpp", "include"),
            src,
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
