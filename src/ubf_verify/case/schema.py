"""The case file's one schema, and the writer that lays a case out in it.

:data:`TABLES` describes each table of a case file (:mod:`ubf_verify.tables`): its keys in
the order they are written, with their converters, and :data:`SCHEMA` is the same as
``(key, required)`` pairs. :func:`ubf_verify.case.toml_io.case_from_toml` reads a file against
it and :func:`case_to_toml` writes a :class:`~ubf_verify.case.model.Case` back in the same
layout, so that reading the text gives an equal case. The model's ``Case.to_toml`` calls the
writer, so the writer sits below the model (it names the model's ``Case`` for annotations
only).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import tomli_w
from numpy.typing import ArrayLike

from ..expressions import ExpressionError
from ..signals import AXES, ScalarSignal, VectorSignal
from ..tables import Derived, Key, Reader, Table, kind, shown, subtable
from ..vessel import VESSEL_PRESETS, VesselParams
from .fields import DISTURBANCE_AXES, OLD_DISTURBANCE_AXES, read_only_vector

if TYPE_CHECKING:  # annotations only: the model imports this module to write itself
    from .model import Case

__all__ = ["SCHEMA", "TABLES", "case_data", "case_to_toml"]


def _expression_text(r: Reader, value: Any, key: str, allow_inf: bool) -> str:
    """The text of an expression entry: a string, or a number written as text."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        expected = "a number or an expression string" + (' or "inf"' if allow_inf else "")
        raise r.error(key, f"expected {expected}, got {kind(value)} {shown(value)}")
    if isinstance(value, float) and math.isinf(value) and value > 0 and allow_inf:
        return "inf"
    if isinstance(value, float) and not math.isfinite(value):
        raise r.error(key, f"must be finite, got {shown(value)}")
    return repr(value)


def _signal(r: Reader, value: Any, key: str, allow_inf: bool = False) -> ScalarSignal:
    """One time function ``f(t)`` of an expression entry."""
    text = _expression_text(r, value, key, allow_inf)
    try:
        return ScalarSignal.from_text(text, where=f"{r.source}: {key}", allow_inf=allow_inf)
    except ExpressionError as exc:
        raise r.error(key, exc.detail) from None


def _bounds(r: Reader, value: Any, key: str) -> VectorSignal:
    """A list of 3 bound expressions (x, y, psi), ``"inf"`` for none."""
    if not isinstance(value, list):
        raise r.error(key, f"expected a list of 3 entries, got {kind(value)} {shown(value)}")
    if len(value) != 3:
        raise r.error(key, f"expected exactly 3 entries (x, y, psi), got {len(value)}")
    return VectorSignal([_signal(r, v, f"{key}[{i}]", True) for i, v in enumerate(value)])


def _coefficients() -> tuple[Key, ...]:
    return tuple(Key(name, Reader.real) for name in VesselParams.field_names())


#: Each table of a case file ("" is the top level): its keys in the order
#: :func:`case_to_toml` writes them, each with its converter, whether it is required and its
#: default (defaults of the model's own classes are theirs: :class:`Gains`, the solver,
#: the noise). ``[vessel]`` and ``[plant]`` hold ``preset`` or every coefficient of
#: :class:`~ubf_verify.vessel.VesselParams` (the reader checks which); ``[disturbance]``
#: still reads the older keys ``x, y, psi`` (:attr:`Table.aliases`).
TABLES: dict[str, Table] = {
    "reference": Table(tuple(Key(axis, _signal, required=True) for axis in AXES)),
    "constraints": Table((Key("lower", _bounds, required=True),
                          Key("upper", _bounds, required=True))),
    "initial": Table((Key("eta", read_only_vector, required=True),
                      Key("nu", read_only_vector, default=(0.0, 0.0, 0.0)))),
    "gains": Table((Key("H1", read_only_vector, required=True),
                    Key("H2", read_only_vector, required=True),
                    Key("kappa1", Reader.real, required=True), Key("beta", Reader.real))),
    # d acts in the body frame: surge u, sway v, yaw r, as d_u, d_v, d_r everywhere else
    "disturbance": Table(
        (*(Key(axis, _signal, required=True) for axis in DISTURBANCE_AXES),
         Key("scale", Reader.real, default=1.0)),
        aliases=(OLD_DISTURBANCE_AXES, "name the components u, v, r (surge, sway, yaw: the "
                 "body frame d acts in; x, y, psi is the older spelling)"),
    ),
    "vessel": Table((Key("preset", Reader.string), *_coefficients())),
    "plant": Table((Key("preset", Reader.string), Key("relative"), *_coefficients())),
    "actuator": Table((Key("tau_max", required=True),)),
    "noise": Table((Key("eta", required=True), Key("nu", required=True), Key("bandwidth"),
                    Key("components"), Key("seed"))),
    "solver": Table((Key("method", Reader.string), Key("rtol", Reader.real),
                     Key("atol", Reader.real), Key("max_step", Reader.real))),
}  # fmt: skip
TABLES = {
    "": Table((
        Key("name", Reader.string, required=True),
        Key("title", Reader.string, default=Derived(lambda values: values["name"])),
        Key("description", Reader.string, default=""),
        Key("t_final", Reader.positive, required=True),
        Key("tail_start", Reader.real),
        *(Key(section, subtable(TABLES[section]), required=True)
          for section in ("reference", "constraints", "initial", "gains", "disturbance")),
        Key("vessel", required=True),
        Key("plant"),
        *(Key(section, subtable(TABLES[section])) for section in ("actuator", "noise", "solver")),
    )),
    **TABLES,
}  # fmt: skip

#: :data:`TABLES` as the writer reads it: each table's keys in order, with whether each is
#: required.
SCHEMA: dict[str, tuple[tuple[str, bool], ...]] = {
    section: tuple((key.name, key.required) for key in table.keys)
    for section, table in TABLES.items()
}


def _floats(values: ArrayLike) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float)]


def _axes(signal: VectorSignal, axes: tuple[str, ...] = AXES) -> dict[str, str]:
    return dict(zip(axes, signal.texts, strict=True))


def _vessel(vessel: VesselParams) -> dict[str, Any]:
    preset = next((k for k, v in VESSEL_PRESETS.items() if v == vessel), None)
    if preset is not None:
        return {"preset": preset}
    return {k: float(v) for k, v in vessel.as_dict().items()}


#: Tables left out of the file when the case has none.
_OPTIONAL_TABLES = ("plant", "actuator", "noise")

#: The comment lines above each table ("" is the top of the file): units and purpose.
_TABLE_COMMENTS: dict[str, tuple[str, ...]] = {
    "": ("t_final, tail_start [s]",),
    "reference": ("eta_d(t) [m, m, rad]",),
    "constraints": ('-lower_i(t) < z1_i < upper_i(t) [m, m, rad]; "inf" = no bound',),
    "initial": ("eta [m, m, rad], nu [m/s, m/s, rad/s]",),
    "disturbance": ("d(t) [N, N, N m]",),
    "vessel": ("the controller's model",),
    "plant": ("the simulated vessel; law and observer keep [vessel]",),
    "actuator": ('saturation of each channel: tau_max [N, N, N m]; "inf" = no limit',),
    "noise": ("measurement noise seen by controller and observer:",
              "RMS eta [m, m, rad], nu [m/s, m/s, rad/s]; bandwidth [rad/s]"),
    "solver": ("max_step [s]",),
}  # fmt: skip


def case_data(case: Case) -> dict[str, Any]:
    """The case as the data of its file: what :func:`tomllib.loads` gives for its text.

    Top-level keys, then one table per section, in the order of :data:`SCHEMA`; optional
    tables the case does not have are left out. Values are plain Python: expression texts,
    floats, ``"inf"`` for an absent actuator limit.
    """
    noise, actuator = case.noise, case.actuator
    tables: dict[str, dict[str, Any]] = {
        "": {
            "name": case.name,
            "title": case.title,
            "description": case.description,
            "t_final": float(case.t_final),
            "tail_start": float(case.tail_start),
        },
        "reference": _axes(case.reference),
        "constraints": {"lower": list(case.lower.texts), "upper": list(case.upper.texts)},
        "initial": {"eta": _floats(case.eta0), "nu": _floats(case.nu0)},
        "gains": {
            "H1": _floats(case.gains.H1),
            "H2": _floats(case.gains.H2),
            "kappa1": float(case.gains.kappa1),
            "beta": float(case.gains.beta),
        },
        "disturbance": {
            **_axes(case.disturbance, DISTURBANCE_AXES),
            **({} if case.disturbance_scale == 1.0 else {"scale": float(case.disturbance_scale)}),
        },
        "vessel": _vessel(case.vessel),
        "plant": {} if case.plant is None else _vessel(case.plant),
        "actuator": {} if actuator is None else {
            "tau_max": ["inf" if math.isinf(v) else float(v) for v in actuator.tau_max],
        },
        "noise": {} if noise is None else {
            "eta": _floats(noise.eta_std),
            "nu": _floats(noise.nu_std),
            "bandwidth": float(noise.bandwidth),
            "components": int(noise.components),
            "seed": int(noise.seed),
        },
        "solver": {
            "method": case.solver.method,
            "rtol": float(case.solver.rtol),
            "atol": float(case.solver.atol),
            "max_step": float(case.solver.max_step),
        },
    }  # fmt: skip
    data: dict[str, Any] = {}
    for section, keys in SCHEMA.items():
        table = {key: tables[section][key] for key, _ in keys if key in tables[section]}
        if section in _OPTIONAL_TABLES and not table:
            continue
        if section:
            data[section] = table
        else:
            data.update(table)
    return data


def case_to_toml(case: Case) -> str:
    """The case as TOML text in the layout of :data:`SCHEMA`, with the expression texts.

    The text is :func:`case_data` written by ``tomli_w``, each table under comment lines
    giving its units (:data:`_TABLE_COMMENTS`). Reading it with
    :func:`~ubf_verify.case.toml_io.case_from_toml` gives an equal case (equality ignores
    ``source``).
    """
    data = case_data(case)
    top = {key: value for key, value in data.items() if not isinstance(value, dict)}
    chunks = [("", top)] + [
        (section, {section: value}) for section, value in data.items() if isinstance(value, dict)
    ]
    out = []
    for section, chunk in chunks:
        comments = _TABLE_COMMENTS.get(section, ())
        if section == "disturbance" and "scale" in data["disturbance"]:
            comments = (*comments, "the vessel gets scale * d")
        out.append("".join(f"# {line}\n" for line in comments) + tomli_w.dumps(chunk))
    return "\n".join(out)
