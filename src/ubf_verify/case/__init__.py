"""Simulation cases: the model, its validation, the TOML form and the built-in cases.

- :mod:`.model`: :class:`Case`, :class:`Gains`, :class:`SolverOptions`;
- :mod:`.validate`: certified finiteness and positivity on the horizon, the initial
  state, warnings where Theorem 2's assumptions fail;
- :mod:`.schema`: the one schema of case files, and the writer that follows it;
- :mod:`.toml_io`: reading case files against that schema;
- :mod:`.uncertainty`: what a case may add to the nominal loop (plant, actuator, noise);
- :mod:`.builtin`: the built-in cases and :func:`load_case`.

Every error is a :class:`CaseError` naming the file, the dotted key and the reason.
"""

from __future__ import annotations

from .builtin import BUILTIN_CASES, case_text, list_cases, load_case
from .fields import CaseError
from .model import (
    COMPILED_SOLVER_METHODS,
    DEFAULT_TAIL_START,
    MIN_MAX_STEP,
    MIN_RTOL,
    SOLVER_METHODS,
    Case,
    Gains,
    SolverOptions,
    default_tail_start,
)
from .toml_io import MAX_FILE_BYTES, MAX_NESTING, case_from_toml
from .uncertainty import Actuator, MeasurementNoise, relative_vessel
from .validate import BOUND_FLOOR, MAX_MAGNITUDE

__all__ = [
    "BUILTIN_CASES",
    "COMPILED_SOLVER_METHODS",
    "SOLVER_METHODS",
    "DEFAULT_TAIL_START",
    "MIN_RTOL",
    "MIN_MAX_STEP",
    "BOUND_FLOOR",
    "MAX_MAGNITUDE",
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "CaseError",
    "Actuator",
    "MeasurementNoise",
    "relative_vessel",
    "Gains",
    "SolverOptions",
    "Case",
    "load_case",
    "case_from_toml",
    "list_cases",
    "case_text",
    "default_tail_start",
]
