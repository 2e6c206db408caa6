"""ubf-verify: check, reproduce and compare barrier-Lyapunov controllers for marine vessels.

The top-level names are the entry points a user needs; everything else lives in
its topic module (``vessel``, ``barriers``, ``control_law``, ``simulation``, ...).
"""

__version__ = "0.1.0"

from .case import Case, CaseError, Gains, SolverOptions, case_text, list_cases, load_case
from .errors import UserInputError
from .simulation import Trajectory, build_closed_loop, simulate, simulate_ensemble
from .vessel import VesselParams, cybership2

__all__ = [
    "Case",
    "CaseError",
    "Gains",
    "SolverOptions",
    "Trajectory",
    "UserInputError",
    "VesselParams",
    "build_closed_loop",
    "case_text",
    "cybership2",
    "list_cases",
    "load_case",
    "simulate",
    "simulate_ensemble",
]
