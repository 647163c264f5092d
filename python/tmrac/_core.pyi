"""Type stub for the private extension module tmrac._core (cpp/bindings/python.cpp).

Hand-written and checked with ``python -m mypy.stubtest tmrac._core``. Every Eigen input
(``Eigen::MatrixXd``, ``Eigen::VectorXd`` and ``Eigen::Ref<const ...>``) converts from any
float64-convertible array-like, so inputs are ``ArrayLike``; outputs are fresh float64 arrays.

The constructors take their parameters as the C++ structs ``StateFeedbackParameters`` /
``OutputFeedbackParameters`` (filled by tmrac._params); ``InvalidParameterError`` is
tmrac._errors' class, raised with the C++ exception's ``parameter`` and ``reason``.
"""

from collections.abc import Callable, Sequence
from typing import ClassVar, SupportsFloat, SupportsIndex, SupportsInt

import numpy
import numpy.typing

from tmrac._errors import InvalidParameterError as InvalidParameterError

_Float = SupportsFloat | SupportsIndex
_Int = SupportsInt | SupportsIndex
_Array = numpy.typing.NDArray[numpy.float64]
_ArrayLike = numpy.typing.ArrayLike

# ---- exceptions ---------------------------------------------------------------

class SimulationError(RuntimeError): ...

#: The signals a run records, in the order of the C++ record's fields (one table in C++).
STATE_FEEDBACK_SIGNALS: tuple[str, ...]
#: The largest plant order a controller is built for (tmrac::max_order).
MAX_ORDER: int
OUTPUT_FEEDBACK_SIGNALS: tuple[str, ...]

# ---- free functions -----------------------------------------------------------

def solve_lyapunov(A: _ArrayLike, Q: _ArrayLike) -> _Array:
    """P solving A^T P + P A + Q = 0."""

def zoh(A: _ArrayLike, b: _ArrayLike, dt: _Float) -> tuple[_Array, _Array]:
    """(Phi, Gamma) of the exact ZOH discretisation."""

def check_reference_model(A: _ArrayLike, b: _ArrayLike, c: _ArrayLike) -> None: ...
def realize(num: _ArrayLike, den: _ArrayLike) -> tuple[_Array, _Array, _Array]:
    """(A, b, c) of the controllable canonical realisation of num/den (highest power first)."""

def transfer_function(A: _ArrayLike, b: _ArrayLike, c: _ArrayLike) -> tuple[_Array, _Array]:
    """(num, den) of c^T (sI - A)^-1 b, den monic."""

def strictly_positive_real(num: _ArrayLike, den: _ArrayLike) -> tuple[bool, str]:
    """(is SPR, reason if not) for num/den."""

def check_output_plant(
    A: _ArrayLike,
    b: _ArrayLike,
    c: _ArrayLike,
    ctrl: OutputFeedbackTMRAC,
    allow_nonminimum_phase: bool = False,
) -> None: ...

# ---- enum ---------------------------------------------------------------------

class StepStatus:
    """pybind11 enum (not an enum.Enum): ok, invalid_input, invalid_output, control_lost."""

    ok: ClassVar[StepStatus]
    invalid_input: ClassVar[StepStatus]
    invalid_output: ClassVar[StepStatus]
    control_lost: ClassVar[StepStatus]
    __members__: ClassVar[dict[str, StepStatus]]
    def __init__(self, value: _Int) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def value(self) -> int: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __ne__(self, other: object, /) -> bool: ...
    def __hash__(self, /) -> int: ...
    def __int__(self, /) -> int: ...
    def __index__(self, /) -> int: ...
    def __getstate__(self, /) -> int: ...
    def __setstate__(self, state: _Int, /) -> None: ...

# ---- parameters ---------------------------------------------------------------

class RobustModification:
    """The C++ robust-modification settings."""

    sigma: float
    sigma0: float
    M0: float
    nu: float
    dead_zone: float
    ball_radius: float
    box_lower: _Array
    box_upper: _Array
    def __init__(self) -> None: ...

class Objective:
    """The C++ objective of u_c (SPEC §10; filled by tmrac.Objective)."""

    R: float
    R_rate: float
    W: float
    nearest_zero: bool
    u_pref: float
    u_bound: float
    def __init__(self) -> None: ...

class MimoObjective:
    """The C++ MIMO objective terms (SPEC §10)."""

    R_rate: _Array
    W: _Array
    nearest_zero: bool
    u_pref: _Array
    u_bound: float
    def __init__(self) -> None: ...

def check_objective(objective: Objective, lower: _Float, upper: _Float, tube: bool) -> None: ...
def check_mimo_objective(
    R: _ArrayLike,
    objective: MimoObjective,
    m: _Int,
    tube: bool,
    lower: _ArrayLike,
    upper: _ArrayLike,
) -> None: ...

class StateFeedbackParameters:
    """The C++ parameter struct (filled by tmrac._params)."""

    dt: float
    tube: tuple[float, float] | None
    gamma_i: _Array
    gamma_p: _Array
    gamma_c: float
    eps: float
    sign: int
    theta0: _Array
    theta_c0: float
    xr0: _Array
    parametrization: int
    robust: RobustModification
    u_max: float
    hedge: bool
    Q: _Array
    objective: Objective
    def __init__(self) -> None: ...

class OutputFeedbackParameters:
    """The C++ parameter struct (filled by tmrac._params)."""

    dt: float
    tube: tuple[float, float] | None
    gamma_i: _Array
    gamma_p: _Array
    gamma_c: float
    eps: float
    sign: int
    theta0: _Array
    theta_c0: float
    xr0: _Array
    parametrization: int
    robust: RobustModification
    u_max: float
    hedge: bool
    lam: _Array
    objective: Objective
    def __init__(self) -> None: ...

# ---- controllers --------------------------------------------------------------

#: (xr, theta_i, theta_c, x1, x2, u, lower, upper), as _get_state returns and _set_state takes.
_State = tuple[_Array, _Array, float, _Array, _Array, float, float, float]

class Progress:
    """Steps done by a running simulate (read from another thread)."""

    def __init__(self) -> None: ...
    @property
    def steps(self) -> int: ...
    def cancel(self) -> None: ...

class StateFeedbackTMRAC:
    def __init__(
        self, A_r: _ArrayLike, b_r: _ArrayLike, params: StateFeedbackParameters
    ) -> None: ...
    def step(self, x: _ArrayLike, r: _Float) -> float: ...
    def _noop(self) -> None: ...
    def reset(self) -> None: ...
    def _set_band(self, lower: _Float, upper: _Float) -> None: ...
    @property
    def _objective(self) -> Objective: ...
    def _set_objective(self, objective: Objective) -> None: ...
    def set_u_pref(self, u_pref: _Float) -> None:
        """The preferred u_c of the next steps (SPEC §10), inside the band;
        InvalidParameterError (nothing changed) outside it, or where it would not act."""
    def _get_state(self) -> _State: ...
    def _set_state(
        self,
        xr: _ArrayLike,
        theta_i: _ArrayLike,
        theta_c: _Float,
        x1: _ArrayLike,
        x2: _ArrayLike,
        u: _Float,
        lower: _Float,
        upper: _Float,
    ) -> None: ...
    @property
    def order(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def tube_enabled(self) -> bool: ...
    @property
    def _band(self) -> tuple[float, float]: ...
    @property
    def sign(self) -> int: ...
    @property
    def eps(self) -> float: ...
    @property
    def P(self) -> _Array: ...
    @property
    def A_r(self) -> _Array: ...
    @property
    def b_r(self) -> _Array: ...
    @property
    def Phi_r(self) -> _Array: ...
    @property
    def Gamma_r(self) -> _Array: ...
    @property
    def status(self) -> StepStatus: ...
    @property
    def parametrization(self) -> int: ...
    @property
    def u_max(self) -> float: ...
    @property
    def u_command(self) -> float:
        """u before the actuator limit (equal to u without one)."""
    @property
    def hedge(self) -> float:
        """What hedging added to the reference model's input this step."""
    @property
    def e(self) -> _Array: ...
    @property
    def xr(self) -> _Array: ...
    @property
    def S(self) -> float: ...
    @property
    def omega(self) -> _Array: ...
    @property
    def eta(self) -> _Array: ...
    @property
    def theta(self) -> _Array: ...
    @property
    def theta_c(self) -> float: ...
    @property
    def v(self) -> float: ...
    @property
    def ua(self) -> float: ...
    @property
    def uc(self) -> float: ...
    @property
    def u(self) -> float: ...
    @property
    def xr_state(self) -> _Array: ...
    @property
    def theta_i_state(self) -> _Array: ...
    @property
    def theta_c_state(self) -> float: ...

class OutputFeedbackTMRAC:
    def __init__(
        self,
        A_r: _ArrayLike,
        b_r: _ArrayLike,
        c_r: _ArrayLike,
        order: _Int,
        params: OutputFeedbackParameters,
    ) -> None: ...
    def step(self, y: _Float, r: _Float) -> float: ...
    def _noop(self) -> None: ...
    def reset(self) -> None: ...
    def _set_band(self, lower: _Float, upper: _Float) -> None: ...
    @property
    def _objective(self) -> Objective: ...
    def _set_objective(self, objective: Objective) -> None: ...
    def set_u_pref(self, u_pref: _Float) -> None:
        """The preferred u_c of the next steps (SPEC §10), inside the band;
        InvalidParameterError (nothing changed) outside it, or where it would not act."""
    def _get_state(self) -> _State: ...
    def _set_state(
        self,
        xr: _ArrayLike,
        theta_i: _ArrayLike,
        theta_c: _Float,
        x1: _ArrayLike,
        x2: _ArrayLike,
        u: _Float,
        lower: _Float,
        upper: _Float,
    ) -> None: ...
    @property
    def order(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def tube_enabled(self) -> bool: ...
    @property
    def _band(self) -> tuple[float, float]: ...
    @property
    def sign(self) -> int: ...
    @property
    def eps(self) -> float: ...
    @property
    def lam(self) -> _Array: ...
    @property
    def A_r(self) -> _Array: ...
    @property
    def b_r(self) -> _Array: ...
    @property
    def c_r(self) -> _Array: ...
    @property
    def Phi_r(self) -> _Array: ...
    @property
    def Gamma_r(self) -> _Array: ...
    @property
    def Phi_f(self) -> _Array: ...
    @property
    def Gamma_f(self) -> _Array: ...
    @property
    def status(self) -> StepStatus: ...
    @property
    def parametrization(self) -> int: ...
    @property
    def u_max(self) -> float: ...
    @property
    def u_command(self) -> float:
        """u before the actuator limit (equal to u without one)."""
    @property
    def hedge(self) -> float:
        """What hedging added to the reference model's input this step."""
    @property
    def e(self) -> float: ...
    @property
    def yr(self) -> float: ...
    @property
    def omega(self) -> _Array: ...
    @property
    def eta(self) -> _Array: ...
    @property
    def theta(self) -> _Array: ...
    @property
    def theta_c(self) -> float: ...
    @property
    def v(self) -> float: ...
    @property
    def ua(self) -> float: ...
    @property
    def uc(self) -> float: ...
    @property
    def u(self) -> float: ...
    @property
    def xr_state(self) -> _Array: ...
    @property
    def x1_state(self) -> _Array: ...
    @property
    def x2_state(self) -> _Array: ...
    @property
    def theta_i_state(self) -> _Array: ...
    @property
    def theta_c_state(self) -> float: ...

# ---- simulation loops ---------------------------------------------------------
# Each returns the recorded signals by name (a subset when `signals` is non-empty);
# the batch loops add the per-case metrics effort, peak_abs_u, final_abs_e and rms_e.

def simulate_state_feedback(
    ctrl: StateFeedbackTMRAC,
    A: _ArrayLike,
    b: _ArrayLike,
    x0: _ArrayLike,
    r: _ArrayLike,
    lower: _ArrayLike,
    upper: _ArrayLike,
    d: _ArrayLike,
    record_every: _Int,
    max_abs: _Float,
    signals: Sequence[str],
    progress: Progress | None = ...,
    u_pref: _ArrayLike = ...,
    steps: _Int = ...,
    refill: Callable[[int, int], object] | None = ...,
    window: _Int = ...,
) -> dict[str, _Array]: ...
def _empty(shape: Sequence[int]) -> _Array: ...
def reference_edges(
    ctrl: StateFeedbackTMRAC,
    r: _ArrayLike,
    lower: _ArrayLike,
    upper: _ArrayLike,
    record_every: _Int,
    steps: _Int = ...,
) -> tuple[_Array, _Array]: ...
def simulate_output_feedback(
    ctrl: OutputFeedbackTMRAC,
    A: _ArrayLike,
    b: _ArrayLike,
    c: _ArrayLike,
    x0: _ArrayLike,
    r: _ArrayLike,
    lower: _ArrayLike,
    upper: _ArrayLike,
    d: _ArrayLike,
    allow_nonminimum_phase: bool,
    record_every: _Int,
    max_abs: _Float,
    signals: Sequence[str],
    A_m: _ArrayLike,
    b_m: _ArrayLike,
    c_m: _ArrayLike,
    progress: Progress | None = ...,
    u_pref: _ArrayLike = ...,
    steps: _Int = ...,
    refill: Callable[[int, int], object] | None = ...,
    window: _Int = ...,
) -> dict[str, _Array]:
    """A_m, b_m, c_m: the modelled plant (empty A_m: the simulated plant is the modelled one)."""

def simulate_many_state_feedback(
    ctrls: Sequence[StateFeedbackTMRAC],
    A: Sequence[_ArrayLike],
    b: Sequence[_ArrayLike],
    c: Sequence[_ArrayLike],
    x0: Sequence[_ArrayLike],
    r: _ArrayLike,
    lower: _ArrayLike,
    upper: _ArrayLike,
    d: _ArrayLike,
    signals: Sequence[str],
    n_threads: _Int,
    allow_nonminimum_phase: bool,
    max_abs: _Float,
) -> dict[str, _Array]: ...
def simulate_many_output_feedback(
    ctrls: Sequence[OutputFeedbackTMRAC],
    A: Sequence[_ArrayLike],
    b: Sequence[_ArrayLike],
    c: Sequence[_ArrayLike],
    x0: Sequence[_ArrayLike],
    r: _ArrayLike,
    lower: _ArrayLike,
    upper: _ArrayLike,
    d: _ArrayLike,
    signals: Sequence[str],
    n_threads: _Int,
    allow_nonminimum_phase: bool,
    max_abs: _Float,
) -> dict[str, _Array]: ...

# ---- several inputs (SPEC §9) -------------------------------------------------

MIMO_SIGNALS: tuple[str, ...]
MAX_INPUTS: int

def box_qp(H: _ArrayLike, f: _ArrayLike, lower: _ArrayLike, upper: _ArrayLike) -> _Array:
    """The minimiser of 0.5 z^T H z + f^T z over lower <= z <= upper (H symmetric PSD)."""

class BasisSpec:
    """The C++ basis description (filled by tmrac.Basis)."""

    constant: bool
    powers: numpy.typing.NDArray[numpy.int32]
    abs_powers: numpy.typing.NDArray[numpy.int32]
    centers: _Array
    sigmas: _Array
    def __init__(self) -> None: ...

def evaluate_basis(spec: BasisSpec, x: _ArrayLike) -> _Array:
    """phi(x) for each row of x (checks the spec against x's width)."""

class MimoParameters:
    """The C++ parameter struct (filled by tmrac._params)."""

    dt: float
    gamma_i: _Array
    gamma_p: _Array
    tube: bool
    lower: _Array
    upper: _Array
    gamma_c: float
    eps: float
    sign: numpy.typing.NDArray[numpy.int32]
    theta0: _Array
    parametrization: int
    robust: RobustModification
    box_lower: _Array
    box_upper: _Array
    u_max: _Array
    hedge: bool
    Q: _Array
    R: _Array
    B: _Array
    xr0: _Array
    objective: MimoObjective
    def __init__(self) -> None: ...

class MimoStateFeedbackTMRAC:
    def __init__(
        self, A_r: _ArrayLike, B_r: _ArrayLike, params: MimoParameters, basis: BasisSpec = ...
    ) -> None: ...
    def step(self, x: object, r: object, out: object = ...) -> object:
        """u for the measured state x and reference r (m entries); advances the controller."""
    def _noop(self) -> None: ...
    def _set_objective(self, objective: MimoObjective) -> None: ...
    def set_u_pref(self, u_pref: _ArrayLike) -> None:
        """The preferred u_c of the next steps (SPEC §10), inside the band;
        InvalidParameterError (nothing changed) outside it, or where it would not act."""
    def reset(self) -> None:
        """Back to the initial adapted state given at construction (x_r, theta, u); the band
        and the objective are settings and stay as last set."""
    def _set_band(self, lower: _ArrayLike, upper: _ArrayLike) -> None: ...
    def _get_state(self) -> tuple[_Array, _Array, _Array, _Array, _Array, _Array]: ...
    def _set_state(
        self,
        xr: _ArrayLike,
        theta_i: _ArrayLike,
        theta_c: _ArrayLike,
        u: _ArrayLike,
        lower: _ArrayLike,
        upper: _ArrayLike,
    ) -> None: ...
    @property
    def order(self) -> int: ...
    @property
    def inputs(self) -> int: ...
    @property
    def basis_size(self) -> int: ...
    @property
    def phi(self) -> _Array: ...
    @property
    def dt(self) -> float: ...
    @property
    def tube_enabled(self) -> bool: ...
    @property
    def sign(self) -> numpy.typing.NDArray[numpy.int32]: ...
    @property
    def eps(self) -> float: ...
    @property
    def parametrization(self) -> int: ...
    @property
    def _band(self) -> tuple[_Array, _Array]: ...
    @property
    def A_r(self) -> _Array: ...
    @property
    def B_r(self) -> _Array: ...
    @property
    def B(self) -> _Array: ...
    @property
    def P(self) -> _Array: ...
    @property
    def R(self) -> _Array: ...
    @property
    def u_max(self) -> _Array: ...
    @property
    def Phi_r(self) -> _Array: ...
    @property
    def Gamma_r(self) -> _Array: ...
    @property
    def status(self) -> StepStatus: ...
    @property
    def qp_candidates(self) -> int: ...
    @property
    def e(self) -> _Array: ...
    @property
    def xr(self) -> _Array: ...
    @property
    def s(self) -> _Array: ...
    @property
    def omega(self) -> _Array: ...
    @property
    def eta(self) -> _Array: ...
    @property
    def theta(self) -> _Array: ...
    @property
    def theta_c(self) -> _Array: ...
    @property
    def v(self) -> _Array: ...
    @property
    def ua(self) -> _Array: ...
    @property
    def uc(self) -> _Array: ...
    @property
    def u(self) -> _Array: ...
    @property
    def u_command(self) -> _Array: ...
    @property
    def hedge(self) -> _Array: ...
    @property
    def xr_state(self) -> _Array: ...
    @property
    def theta_i_state(self) -> _Array: ...
    @property
    def theta_c_state(self) -> _Array: ...

def simulate_mimo(
    ctrl: MimoStateFeedbackTMRAC,
    A: _ArrayLike,
    B: _ArrayLike,
    x0: _ArrayLike,
    steps: _Int,
    r: _ArrayLike,
    lower: _ArrayLike,
    upper: _ArrayLike,
    d: _ArrayLike,
    record_every: _Int,
    max_abs: _Float,
    signals: Sequence[str],
    progress: Progress | None = ...,
    u_pref: _ArrayLike = ...,
    W: _ArrayLike = ...,
    basis: BasisSpec = ...,
    substeps: _Int = ...,
    refill: Callable[[int, int], object] | None = ...,
    window: _Int = ...,
) -> dict[str, _Array]: ...
def simulate_many_mimo(
    ctrls: Sequence[MimoStateFeedbackTMRAC],
    A: Sequence[_ArrayLike],
    B: Sequence[_ArrayLike],
    x0: Sequence[_ArrayLike],
    steps: _Int,
    r: Sequence[_ArrayLike],
    lower: Sequence[_ArrayLike],
    upper: Sequence[_ArrayLike],
    d: Sequence[_ArrayLike],
    signals: Sequence[str],
    n_threads: _Int,
    max_abs: _Float,
    W: Sequence[_ArrayLike] = ...,
    basis: BasisSpec = ...,
    substeps: _Int = ...,
) -> dict[str, _Array]: ...
