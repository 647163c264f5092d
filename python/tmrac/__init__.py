"""tmrac — Tube Model Reference Adaptive Control (Mirkin & Gutman, Automatica 49, 2013).

The controllers and the simulation loop are C++ (``tmrac._core``); this package is
a thin numpy layer over them.
"""

from . import interop
from ._core import InvalidParameterError, SimulationError, StepStatus
from ._errors import InvalidParameterTypeError
from ._version import __version__
from .basis import Basis
from .controllers import (
    BadSampleError,
    MimoStateFeedbackTMRAC,
    OutputFeedbackTMRAC,
    StateFeedbackTMRAC,
)
from .discretization import solve_lyapunov, zoh
from .distributed import sweep
from .models import LinearPlant, NonlinearPlant, ReferenceModel
from .objective import Objective, box_qp
from .simulation import (
    BatchResult,
    MimoSimulationResult,
    OutputFeedbackResult,
    SimulationResult,
    simulate,
    simulate_many,
)

_LAZY = (
    "examples",
    "plot",
    "config",
    "cli",
    "sweeps",
    "fmu",
    "distributed",
)  # plot needs matplotlib: import on first use


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'tmrac' has no attribute {name!r}")


__all__ = [
    "BadSampleError",
    "Basis",
    "BatchResult",
    "InvalidParameterError",
    "InvalidParameterTypeError",
    "LinearPlant",
    "MimoSimulationResult",
    "MimoStateFeedbackTMRAC",
    "NonlinearPlant",
    "Objective",
    "OutputFeedbackResult",
    "OutputFeedbackTMRAC",
    "ReferenceModel",
    "SimulationError",
    "SimulationResult",
    "StateFeedbackTMRAC",
    "StepStatus",
    "__version__",
    "box_qp",
    "interop",
    "simulate",
    "simulate_many",
    "solve_lyapunov",
    "sweep",
    "zoh",
]
