"""The case file's one schema, and the writer that lays a case out in it.

:data:`SCHEMA` lists, for each table of a case file, its required and optional keys in the
order they are written. :func:`ubf_verify.case.toml_io.case_from_toml` reads a file against
it and :func:`case_to_toml` writes a :class:`~ubf_verify.case.model.Case` back in the same
layout, so that reading the text gives an equal case. The model's ``Case.to_toml`` calls the
writer, so the writer sits below the model and knows ``Case`` only by its fields.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..signals import AXES, VectorSignal
from ..vessel import VESSEL_PRESETS, VesselParams
from .fields import DISTURBANCE_AXES

if TYPE_CHECKING:
    from .model import Case

__all__ = ["SCHEMA", "case_to_toml"]

#: Each table of a case file ("" is the top level): its keys in the order
#: :func:`case_to_toml` writes them, each with whether it is required. ``[vessel]`` holds
#: ``preset`` or every coefficient of :class:`~ubf_verify.vessel.VesselParams`.
SCHEMA: dict[str, tuple[tuple[str, bool], ...]] = {
    "": (("name", True), ("title", False), ("description", False), ("t_final", True),
         ("tail_start", False), ("reference", True), ("constraints", True), ("initial", True),
         ("gains", True), ("disturbance", True), ("vessel", True), ("plant", False),
         ("actuator", False), ("noise", False), ("solver", False)),
    "reference": tuple((axis, True) for axis in AXES),
    "constraints": (("lower", True), ("upper", True)),
    "initial": (("eta", True), ("nu", False)),
    "gains": (("H1", True), ("H2", True), ("kappa1", True), ("beta", False)),
    # d acts in the body frame: surge u, sway v, yaw r, as d_u, d_v, d_r everywhere else
    "disturbance": (*((axis, True) for axis in DISTURBANCE_AXES), ("scale", False)),
    "vessel": (("preset", False), *((k, False) for k in VesselParams.field_names())),
    "plant": (("preset", False), ("relative", False),
              *((k, False) for k in VesselParams.field_names())),
    "actuator": (("tau_max", True),),
    "noise": (("eta", True), ("nu", True), ("bandwidth", False), ("components", False),
              ("seed", False)),
    "solver": (("method", False), ("rtol", False), ("atol", False), ("max_step", False)),
}  # fmt: skip


def _toml_string(text: str) -> str:
    """A TOML basic string."""
    out = ['"']
    for ch in text:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_float(value: float) -> str:
    return repr(float(value))


def _toml_float_list(values: ArrayLike) -> str:
    return "[" + ", ".join(_toml_float(v) for v in np.asarray(values, dtype=float)) + "]"


def _toml_string_list(texts: tuple[str, ...]) -> str:
    return "[" + ", ".join(_toml_string(t) for t in texts) + "]"


def _toml_axes(signal: VectorSignal, axes: tuple[str, ...] = AXES) -> dict[str, str]:
    return {axis: _toml_string(text) for axis, text in zip(axes, signal.texts, strict=True)}


def case_to_toml(case: Case) -> str:
    """The case as TOML text in the layout of :data:`SCHEMA`, with the expression texts.

    Reading the text with :func:`~ubf_verify.case.toml_io.case_from_toml` gives an equal
    case (equality ignores ``source``).
    """
    values: dict[str, dict[str, str]] = {
        "": {
            "name": _toml_string(case.name),
            "title": _toml_string(case.title),
            "description": _toml_string(case.description),
            "t_final": f"{_toml_float(case.t_final)}  # [s]",
            "tail_start": f"{_toml_float(case.tail_start)}  # [s]",
        },
        "reference": _toml_axes(case.reference),
        "constraints": {
            "lower": _toml_string_list(case.lower.texts),
            "upper": _toml_string_list(case.upper.texts),
        },
        "initial": {
            "eta": f"{_toml_float_list(case.eta0)}  # [m, m, rad]",
            "nu": f"{_toml_float_list(case.nu0)}  # [m/s, m/s, rad/s]",
        },
        "gains": {
            "H1": _toml_float_list(case.gains.H1),
            "H2": _toml_float_list(case.gains.H2),
            "kappa1": _toml_float(case.gains.kappa1),
            "beta": _toml_float(case.gains.beta),
        },
        "disturbance": {
            **_toml_axes(case.disturbance, DISTURBANCE_AXES),
            **({} if case.disturbance_scale == 1.0 else
               {"scale": f"{_toml_float(case.disturbance_scale)}  # the vessel gets scale * d"}),
        },
        "vessel": _toml_vessel(case.vessel),
        "plant": {} if case.plant is None else _toml_vessel(case.plant),
        "actuator": {} if case.actuator is None else {
            "tau_max": "[" + ", ".join(
                '"inf"' if math.isinf(v) else _toml_float(v) for v in case.actuator.tau_max
            ) + "]  # [N, N, N m]",
        },
        "noise": {} if case.noise is None else {
            "eta": f"{_toml_float_list(case.noise.eta_std)}  # RMS [m, m, rad]",
            "nu": f"{_toml_float_list(case.noise.nu_std)}  # RMS [m/s, m/s, rad/s]",
            "bandwidth": f"{_toml_float(case.noise.bandwidth)}  # [rad/s]",
            "components": str(case.noise.components),
            "seed": str(case.noise.seed),
        },
        "solver": {
            "method": _toml_string(case.solver.method),
            "rtol": _toml_float(case.solver.rtol),
            "atol": _toml_float(case.solver.atol),
            "max_step": f"{_toml_float(case.solver.max_step)}  # [s]",
        },
    }
    lines: list[str] = []
    for section, keys in SCHEMA.items():
        table = values[section]
        if section in _OPTIONAL_TABLES and not table:
            continue
        if section:
            comment = _SECTION_COMMENTS.get(section)
            lines += ["", f"[{section}]" + (f"  # {comment}" if comment else "")]
        for key, _ in keys:
            if key in table:
                lines.append(f"{key} = {table[key]}")
    return "\n".join(lines) + "\n"


_OPTIONAL_TABLES = ("plant", "actuator", "noise")

_SECTION_COMMENTS = {
    "vessel": "the controller's model",
    "plant": "the simulated vessel; law and observer keep [vessel]",
    "actuator": "saturation of each channel",
    "noise": "measurement noise seen by controller and observer",
    "reference": "eta_d(t) [m, m, rad]",
    "constraints": '-lower_i(t) < z1_i < upper_i(t) [m, m, rad]; "inf" = no bound',
    "disturbance": "d(t) [N, N, N m]",
}


def _toml_vessel(vessel: VesselParams) -> dict[str, str]:
    preset = next((k for k, v in VESSEL_PRESETS.items() if v == vessel), None)
    if preset is not None:
        return {"preset": _toml_string(preset)}
    return {k: _toml_float(v) for k, v in vessel.as_dict().items()}
