"""ubf-verify: check, reproduce and compare barrier-Lyapunov controllers for marine vessels.

The top-level names are the entry points a user needs; everything else lives in
its topic module (``vessel``, ``barriers``, ``control_law``, ``simulation``, ...).
They are imported on first use, so that ``import ubf_verify`` (and the command line's
``--help``) does not pay for python-control, SciPy and sympy until they are needed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._lazy import lazy_attributes
from ._version import __version__ as __version__

#: Public name -> module that defines it.
_EXPORTS: dict[str, str] = {
    "Case": ".case",
    "CaseError": ".case",
    "Gains": ".case",
    "SolverOptions": ".case",
    "case_text": ".case",
    "list_cases": ".case",
    "load_case": ".case",
    "UserInputError": ".errors",
    "Trajectory": ".simulation",
    "build_closed_loop": ".simulation",
    "simulate": ".simulation",
    "simulate_ensemble": ".simulation",
    "VesselParams": ".vessel",
    "cybership2": ".vessel",
}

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

if TYPE_CHECKING:  # pragma: no cover
    from .case import Case, CaseError, Gains, SolverOptions, case_text, list_cases, load_case
    from .errors import UserInputError
    from .simulation import Trajectory, build_closed_loop, simulate, simulate_ensemble
    from .vessel import VesselParams, cybership2


__getattr__, __dir__ = lazy_attributes(__name__, _EXPORTS)
