r"""Export a configured controller as an FMI 2.0 co-simulation FMU.

``export(ctrl, "ctrl.fmu")`` writes a zip with ``modelDescription.xml``,
``binaries/linux64/tmrac_fmu.so`` (one generic binary built with the package: no compiler is
needed) and ``resources/tmrac_fmu.txt``, the controller's configuration, which the binary reads
at ``fmi2Instantiate``.

Semantics (SPEC §5). The master sets the inputs at :math:`t_k` and calls
``fmi2DoStep(t_k, H)``; the outputs then hold :math:`u_k`, the control the controller
computed from those inputs, to be applied on :math:`[t_k, t_k + h)`. This is a Gauss-Seidel
loop with the controller first: at each communication point, read the plant, step the FMU,
apply its ``u`` to the plant over the step. A communication step :math:`H = K h` (``K`` a
positive integer) steps the controller ``K`` times with the inputs held, the outputs being the
last step's; any other ``H``, or a ``t_k`` that skips or repeats a step, is ``fmi2Error`` with
the reason logged. Before the first ``fmi2DoStep`` (after initialisation) the outputs are
``u = 0``, ``u_c = 0``, ``status = 0``: no sample has been taken, and ``0`` is the controller's
``u`` after a reset (SPEC §10's ``u_prev``). A master that instead applies the outputs from
the next communication point on (Jacobi) gets a loop with one step of delay, that ``u = 0``
acting on the first step.

Variables (value references in parentheses, ``i``, ``j`` from 0):

- inputs ``x_1 … x_n`` (10000 + i; output feedback: ``y``, 10000), ``r`` or ``r_1 … r_m``
  (20000 + j), and for a tube ``tube_lower``, ``tube_upper`` (or ``_1 … _m``; 30000 + j,
  40000 + j) with the configured band as start values; the band is applied at every step;
- outputs ``u`` or ``u_1 … u_m`` (50000 + j), ``u_c`` or ``u_c_1 … u_c_m`` (60000 + j) and the
  Integer ``status`` (value reference 1): the step's :class:`tmrac.StepStatus`, for a
  communication step of several controller steps the first one that was not ``ok``;
- parameters (fixed: settable until ``fmi2ExitInitializationMode``, where the controller is
  built and validated; a bad value is ``fmi2Error`` naming it): ``gamma_c``, ``eps``,
  ``gamma_i[i,j]``, ``gamma_p[i,j]``, the robust terms ``sigma``, ``sigma0``, ``M0``, ``nu``,
  ``dead_zone``, ``theta_max`` and ``u_max`` (when finite), ``hedge``, ``parametrization``;
  the single-input classes (not the MIMO one, which a basis uses) also ``theta_c0`` and the
  objective's ``R_rate``, ``W``, ``u_bound`` (when
  finite). Everything else (reference model, ``Q``, ``B``, ``dt``, signs, initial states, a
  basis :math:`\phi(x)`) is fixed by the export.

Any controller exports: state feedback (one input or ``m``), output feedback, with any tube,
robust options and objective, and a state-feedback controller with a basis (SPEC §11,
:class:`tmrac.Basis`: the regressor :math:`[x; \phi(x); r]`, gains of ``n + p + m`` rows),
whose variables are those of state feedback (``x_1 … x_n``, ``r`` or ``r_1 … r_m``, the band;
``u``, ``u_c``, ``status``).

``fmi2Reset``, ``fmi2GetFMUstate`` / ``fmi2SetFMUstate`` and their serialisation (from
``fmi2ExitInitializationMode`` on: the controller's adapted state, the inputs, outputs and
time) are supported. The FMU starts from the controller's initial state (as after
``ctrl.reset()``), not from the state a stepped controller has reached.

The configuration ``resources/tmrac_fmu.txt`` is plain text, one entry per line (``#``
starts a comment): ``tmrac-fmu 2`` (the format's version; 2 added the basis), ``guid``,
``kind`` (``state``, ``output`` or ``mimo``), ``sizes n m nr``, then ``array NAME COUNT
VALUES…`` (numbers as Python's ``repr`` writes them, matrices row-major: the fields of the C
API's ``tmrac_parameters``, ``cpp/include/tmrac/tmrac.h``, plus the start values
``start_x``, ``start_r``; a basis as ``basis`` = (constant, monomials, rbfs),
``basis_powers`` and ``basis_abs_powers`` (monomials × n integers), ``basis_centers``
(rbfs × n), ``basis_sigmas``) and ``param TYPE VR ARRAY INDEX`` (the parameter with value
reference ``VR`` is entry ``INDEX`` of ``ARRAY``).
"""

from __future__ import annotations

import os
import uuid
import zipfile
from xml.sax.saxutils import quoteattr

import numpy as np

from . import _params
from ._errors import InvalidParameterError
from ._version import __version__

__all__ = ["export", "binary_path", "FORMAT_VERSION"]

#: The version of resources/tmrac_fmu.txt (the binary reads this one and earlier ones).
FORMAT_VERSION = 2
MODEL_IDENTIFIER = "tmrac_fmu"
CONFIG_NAME = "tmrac_fmu.txt"

# Value references (cpp/fmu/tmrac_fmu.cpp).
VR_STATUS = 1
VR_X, VR_R, VR_LOWER, VR_UPPER, VR_U, VR_UC = 10000, 20000, 30000, 40000, 50000, 60000
VR_PARAM = 100000

# A fixed namespace: the same controller gives the same GUID (and the same FMU bytes).
_GUID_NAMESPACE = uuid.UUID("5b0f3c1e-7a52-4d8e-9a41-0d6f3f1c2b71")


def binary_path() -> str:
    """The generic FMU binary: the environment variable ``TMRAC_FMU_BINARY`` if set (a build
    tree's ``tmrac_fmu.so``), else the one installed with the package,
    ``tmrac/_fmu/tmrac_fmu.so``."""
    override = os.environ.get("TMRAC_FMU_BINARY")
    if override:
        return override
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.join(here, "_fmu", MODEL_IDENTIFIER + ".so")


def _num(v) -> str:
    """A float written so that it reads back exactly (the binary parses it with from_chars)."""
    return repr(float(v))


def _kind(ctrl):
    from .controllers import MimoStateFeedbackTMRAC, OutputFeedbackTMRAC, StateFeedbackTMRAC

    if isinstance(ctrl, MimoStateFeedbackTMRAC):
        return "mimo"
    if isinstance(ctrl, OutputFeedbackTMRAC):
        return "output"
    if isinstance(ctrl, StateFeedbackTMRAC):
        return "state"
    raise InvalidParameterError(
        "ctrl",
        f"expected a tmrac StateFeedbackTMRAC, OutputFeedbackTMRAC or MimoStateFeedbackTMRAC, "
        f"got {type(ctrl).__name__}",
    )


class _Writer:
    """The configuration's arrays and the parameters that expose their entries."""

    def __init__(self):
        self.arrays = {}
        self.params = []  # (fmi type, name, array, index, description)

    def array(self, name, value):
        arr = np.asarray(value, dtype=float)
        self.arrays[name] = np.ascontiguousarray(arr).reshape(-1)  # row-major

    def param(self, fmi_type, name, array, index=0, description=""):
        self.params.append((fmi_type, name, array, index, description))

    def text(self, head):
        lines = list(head)
        for name, arr in self.arrays.items():
            lines.append(f"array {name} {arr.size} " + " ".join(_num(v) for v in arr))
        for k, (fmi_type, _, array, index, _) in enumerate(self.params):
            lines.append(f"param {fmi_type.lower()} {VR_PARAM + k} {array} {index}")
        return "\n".join(lines) + "\n"


def _matrix_params(w, name, arr, what):
    rows, cols = arr.shape
    for i in range(rows):
        for j in range(cols):
            w.param("Real", f"{name}[{i + 1},{j + 1}]", name, i * cols + j, what)


def _collect(ctrl):
    """(kind, n, m, nr, tube, writer) for the controller, from the parameter structs the
    controller itself was built from (tmrac._params)."""
    kind = _kind(ctrl)
    config = ctrl._config
    basis = config.get("basis")
    q = 0 if basis is None else int(basis.size)  # only the MIMO class takes a basis
    ref = ctrl.reference
    A_r = np.asarray(ref.A, dtype=float)
    nr = A_r.shape[0]
    w = _Writer()
    w.array("A_r", A_r)
    if kind == "mimo":
        n, m = int(ctrl.order), int(ctrl.inputs)
        p = _params.mimo_parameters(config, n, m, q)
        B_r = np.asarray(ref.B, dtype=float).reshape(nr, m)
    else:
        n, m = int(ctrl.order), 1
        sizes = dict(n=n, m=n + 1, nr=n) if kind == "state" else dict(n=n, m=2 * n, nr=nr)
        p = _params.core_parameters(kind, config, **sizes)
        B_r = np.asarray(ref.b, dtype=float).reshape(nr, 1)
    np_ = n + q + m if kind == "mimo" else (n + 1 if kind == "state" else 2 * n)
    w.array("B_r", B_r)
    if kind == "output":
        w.array("c_r", np.asarray(ref.c, dtype=float))
        lam = np.asarray(p.lam, dtype=float)
        if lam.size:
            w.array("lambda", lam)
    w.array("dt", [p.dt])
    gamma_p = np.asarray(p.gamma_p, dtype=float)
    w.array("gamma_i", p.gamma_i)
    w.array("gamma_p", gamma_p if gamma_p.size else np.zeros((np_, np_)))
    if kind == "mimo":
        tube = bool(p.tube)
        lower, upper = np.asarray(p.lower, dtype=float), np.asarray(p.upper, dtype=float)
        sign = np.asarray(p.sign, dtype=float)
        theta0 = np.asarray(p.theta0, dtype=float)
        box = (np.asarray(p.box_lower, dtype=float), np.asarray(p.box_upper, dtype=float))
        u_max = np.asarray(p.u_max, dtype=float)
        R = np.asarray(p.R, dtype=float)
        obj = p.objective
        R_rate, W = np.asarray(obj.R_rate, dtype=float), np.asarray(obj.W, dtype=float)
        u_pref = np.asarray(obj.u_pref, dtype=float)
    else:
        tube = p.tube is not None
        lower, upper = (np.array([p.tube[0]]), np.array([p.tube[1]])) if tube else (None, None)
        sign = np.array([float(p.sign)])
        theta0 = np.asarray(p.theta0, dtype=float)
        box = (np.asarray(p.robust.box_lower), np.asarray(p.robust.box_upper))
        u_max = np.array([p.u_max])
        obj = p.objective
        R, R_rate, W = np.array([obj.R]), np.array([obj.R_rate]), np.array([obj.W])
        u_pref = np.array([obj.u_pref])
    w.array("tube", [1.0 if tube else 0.0])
    if tube:
        w.array("tube_lower", lower)
        w.array("tube_upper", upper)
    w.array("gamma_c", [p.gamma_c])
    w.array("eps", [p.eps])
    w.array("sign", sign)
    if theta0.size:
        w.array("theta0", theta0.reshape(np_, m))
    if kind != "mimo":
        w.array("theta_c0", [p.theta_c0])
    w.array("parametrization", [p.parametrization])
    rb = p.robust
    for name, value in (
        ("sigma", rb.sigma),
        ("sigma0", rb.sigma0),
        ("M0", rb.M0),
        ("nu", rb.nu),
        ("dead_zone", rb.dead_zone),
        ("theta_max", rb.ball_radius),
    ):
        w.array(name, [value])
    if box[0].size:
        w.array("theta_box_lower", box[0].reshape(np_, m))
        w.array("theta_box_upper", box[1].reshape(np_, m))
    if u_max.size and np.isfinite(u_max).any():
        w.array("u_max", u_max)
    w.array("hedge", [1.0 if p.hedge else 0.0])
    Q = np.zeros(0) if kind == "output" else np.asarray(p.Q, dtype=float)
    if Q.size:
        w.array("Q", Q)
    if kind == "mimo" and np.asarray(p.B).size:
        w.array("B", p.B)
    xr0 = np.asarray(p.xr0, dtype=float)
    if xr0.size:
        w.array("xr0", xr0)
    if R.size:
        w.array("R", R.reshape(m, m))
    if R_rate.size:
        w.array("R_rate", R_rate.reshape(m, m))
    if W.size:
        w.array("W", W.reshape(m, m))
    w.array("u_pref_nearest_zero", [1.0 if obj.nearest_zero else 0.0])
    if u_pref.size:
        w.array("u_pref", u_pref)
    w.array("u_bound", [obj.u_bound])
    if basis is not None:
        # Fixed by the export (not FMI parameters): the basis sets what the rows of Θ mean.
        spec = basis._for(n)
        powers = np.asarray(spec.powers, dtype=float).reshape(-1, n)
        abs_powers = np.asarray(spec.abs_powers, dtype=float).reshape(-1, n)
        centers = np.asarray(spec.centers, dtype=float).reshape(-1, n)
        w.array("basis", [float(spec.constant), powers.shape[0], centers.shape[0]])
        if powers.size:
            w.array("basis_powers", powers)
            w.array("basis_abs_powers", abs_powers)
        if centers.size:
            w.array("basis_centers", centers)
            w.array("basis_sigmas", np.asarray(spec.sigmas, dtype=float))
    nx = 1 if kind == "output" else n
    w.array("start_x", np.zeros(nx))
    w.array("start_r", np.zeros(m))

    # The parameters, in this order (value references from VR_PARAM).
    w.param("Real", "gamma_c", "gamma_c", 0, "theta_c adaptation gain, > 0")
    w.param("Real", "eps", "eps", 0, "lower bound on |theta_r*|, > 0")
    if kind != "mimo":
        w.param("Real", "theta_c0", "theta_c0", 0, "initial theta_c (clipped into the set)")
    _matrix_params(w, "gamma_i", w.arrays["gamma_i"].reshape(np_, np_), "Gamma_I, SPD")
    _matrix_params(w, "gamma_p", w.arrays["gamma_p"].reshape(np_, np_), "Gamma_p, PSD")
    for name, what in (
        ("sigma", "fixed sigma-modification"),
        ("sigma0", "switching sigma: ceiling"),
        ("M0", "switching sigma: threshold"),
        ("nu", "e-modification"),
        ("dead_zone", "dead zone on the adaptation's error"),
    ):
        w.param("Real", name, name, 0, what)
    if np.isfinite(rb.ball_radius):
        w.param("Real", "theta_max", "theta_max", 0, "projection |theta_I| <= theta_max")
    if "u_max" in w.arrays:
        for j in range(m):
            name = "u_max" if m == 1 else f"u_max[{j + 1}]"
            w.param("Real", name, "u_max", j, "actuator limit |u| <= u_max")
    w.param("Boolean", "hedge", "hedge", 0, "hedge the reference model at the actuator limit")
    w.param("Integer", "parametrization", "parametrization", 0, "1 or 2 (Section 4.8 (ii))")
    if kind != "mimo":
        w.param("Real", "R_rate", "R_rate", 0, "objective: weight on (u - u_prev)^2")
        w.param("Real", "W", "W", 0, "objective: weight on (u_c - u_pref)^2")
        if np.isfinite(obj.u_bound):
            w.param("Real", "u_bound", "u_bound", 0, "objective: |u| <= u_bound where possible")
    return kind, n, m, nr, tube, w, q


def _names(base, count):
    return [base] if count == 1 else [f"{base}_{j + 1}" for j in range(count)]


def _model_description(name, guid, description, kind, n, m, tube, w, dt):
    rows = []  # (xml of a ScalarVariable, is output)

    def real(var, vr, causality, variability, start, what, initial=None):
        attrs = f'name={quoteattr(var)} valueReference="{vr}" causality="{causality}" '
        attrs += f'variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        attrs += f" description={quoteattr(what)}"
        rows.append(
            (
                f"    <ScalarVariable {attrs}>\n      <Real start={quoteattr(_num(start))}/>\n"
                "    </ScalarVariable>",
                causality == "output",
            )
        )

    xs = ["y"] if kind == "output" else [f"x_{i + 1}" for i in range(n)]
    for i, var in enumerate(xs):
        what = "plant output y_k" if kind == "output" else f"plant state x_{i + 1}, k"
        real(var, VR_X + i, "input", "continuous", w.arrays["start_x"][i], what)
    for j, var in enumerate(_names("r", m)):
        real(var, VR_R + j, "input", "continuous", 0.0, "reference input r_k")
    if tube:
        for j, var in enumerate(_names("tube_lower", m)):
            real(
                var,
                VR_LOWER + j,
                "input",
                "continuous",
                w.arrays["tube_lower"][j],
                "lower edge u_c^- of the band",
            )
        for j, var in enumerate(_names("tube_upper", m)):
            real(
                var,
                VR_UPPER + j,
                "input",
                "continuous",
                w.arrays["tube_upper"][j],
                "upper edge u_c^+ of the band",
            )
    for j, var in enumerate(_names("u", m)):
        real(
            var,
            VR_U + j,
            "output",
            "discrete",
            0.0,
            "u_k, from the inputs at t_k; apply on [t_k, t_k + h)",
            "exact",
        )
    for j, var in enumerate(_names("u_c", m)):
        real(var, VR_UC + j, "output", "discrete", 0.0, "u_c,k, the tube's correction", "exact")
    rows.append(
        (
            f'    <ScalarVariable name="status" valueReference="{VR_STATUS}" causality="output" '
            'variability="discrete" initial="exact" description="StepStatus of the '
            'communication step: 0 ok, 1 invalid input, 2 invalid output, 3 control lost">\n'
            '      <Integer start="0"/>\n    </ScalarVariable>',
            True,
        )
    )
    for k, (fmi_type, pname, array, index, what) in enumerate(w.params):
        value = w.arrays[array][index]
        if fmi_type == "Real":
            start = _num(value)
        elif fmi_type == "Integer":
            start = str(int(value))
        else:
            start = "true" if value != 0.0 else "false"
        rows.append(
            (
                f'    <ScalarVariable name={quoteattr(pname)} valueReference="{VR_PARAM + k}" '
                f'causality="parameter" variability="fixed" initial="exact" '
                f"description={quoteattr(what)}>\n"
                f'      <{fmi_type} start="{start}"/>\n    </ScalarVariable>',
                False,
            )
        )
    outputs = "\n".join(
        f'      <Unknown index="{i + 1}"/>' for i, (_, out) in enumerate(rows) if out
    )
    variables = "\n".join(xml for xml, _ in rows)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(name)} guid="{guid}"
  description={quoteattr(description)} generationTool="tmrac {__version__}"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>
  <LogCategories>
    <Category name="logStatusWarning" description="a refused sample, band or lost control"/>
    <Category name="logStatusError" description="a call that failed, and why"/>
    <Category name="logAll" description="everything else"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stepSize={quoteattr(_num(dt))}/>
  <ModelVariables>
{variables}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outputs}
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def export(ctrl, path, *, name=None, description=None, binary=None) -> str:
    """Write ``ctrl`` as an FMI 2.0 co-simulation FMU to ``path``; return ``path``.

    Parameters
    ----------
    ctrl : StateFeedbackTMRAC, OutputFeedbackTMRAC or MimoStateFeedbackTMRAC
        The configured controller (any tube, robust options, objective and basis); the FMU
        starts from its initial state.
    path : str or os.PathLike
        The ``.fmu`` file to write.
    name : str, optional
        The model name (default ``tmrac_<kind>_feedback``).
    description : str, optional
        The model's description (default: what the controller is).
    binary : str, optional
        The FMU binary to pack; default :func:`binary_path` (installed with the package).

    Raises
    ------
    InvalidParameterError
        If ``ctrl`` is not a tmrac controller, or the binary is missing.
    """
    kind, n, m, nr, tube, w, q = _collect(ctrl)
    binary = binary_path() if binary is None else os.fspath(binary)
    if not os.path.isfile(binary):
        raise InvalidParameterError(
            "binary",
            f"no FMU binary at {binary}: this tmrac was built without it (TMRAC_BUILD_FMU)",
        )
    kinds = {"state": "state feedback", "output": "output feedback", "mimo": "state feedback"}
    name = name or f"tmrac_{kind}_feedback"
    description = description or (
        f"Tube MRAC, {kinds[kind]}, order {n}"
        + (f", {m} inputs" if kind == "mimo" else "")
        + (f", basis of {q} functions" if q else "")
        + (", tube" if tube else ", classical MRAC")
        + f", h = {_num(w.arrays['dt'][0])} s (tmrac {__version__})"
    )
    body = _Writer.text(w, [])
    guid = "{" + str(uuid.uuid5(_GUID_NAMESPACE, f"{kind} {n} {m} {nr}\n{body}")) + "}"
    head = [
        f"# tmrac FMU configuration, written by tmrac {__version__} (tmrac.fmu.export)",
        "# array <name> <count> <values, row-major>; param <type> <value reference> <array> "
        "<index>",
        f"tmrac-fmu {FORMAT_VERSION}",
        f"guid {guid}",
        f"kind {kind}",
        f"sizes {n} {m} {nr}",
    ]
    config = w.text(head)
    xml = _model_description(name, guid, description, kind, n, m, tube, w, w.arrays["dt"][0])
    with open(binary, "rb") as fh:
        so = fh.read()
    stamp = (1980, 1, 1, 0, 0, 0)  # fixed: the same controller gives the same file
    with zipfile.ZipFile(os.fspath(path), "w", zipfile.ZIP_DEFLATED) as zf:
        for arcname, data, mode in (
            ("modelDescription.xml", xml.encode("utf-8"), 0o644),
            (f"binaries/linux64/{MODEL_IDENTIFIER}.so", so, 0o755),
            (f"resources/{CONFIG_NAME}", config.encode("utf-8"), 0o644),
        ):
            info = zipfile.ZipInfo(arcname, date_time=stamp)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = mode << 16
            zf.writestr(info, data)
    return os.fspath(path)
