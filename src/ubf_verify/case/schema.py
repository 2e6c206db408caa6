"""The case file's one schema, and the writer that lays a case out in it.

:data:`TABLES` describes each table of a case file (:mod:`ubf_verify.tables`): its keys in
the order they are written, with their converters, and :data:`SCHEMA` is the same as
``(key, required)`` pairs. :func:`ubf_verify.case.toml_io.case_from_toml` reads a file against
it; :func:`file_data` and :func:`toml_text` lay a case's tables out in the same order, so that
``Case.to_toml`` writes a text that reads back to an equal case. The case gives its own
tables (:meth:`~ubf_verify.case.model.Case.file_data`); this module knows nothing of the
model, which imports it.
"""

from __future__ import annotations

import math
from typing import Any

import tomli_w

from ..expressions import ExpressionError
from ..signals import AXES, ScalarSignal, VectorSignal
from ..tables import Derived, Key, Reader, Table, kind, shown, subtable
from ..vessel import VesselParams
from .fields import DISTURBANCE_AXES, OLD_DISTURBANCE_AXES, read_only_vector

__all__ = ["SCHEMA", "TABLES", "file_data", "toml_text"]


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
#: ``Case.to_toml`` writes them, each with its converter, whether it is required and its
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


def file_data(tables: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A case's tables (``""`` = the top-level keys) as the data of its file.

    What :func:`tomllib.loads` gives for the file's text: top-level keys, then one table per
    section, in the order of :data:`SCHEMA`; optional tables that are empty are left out.
    """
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


def toml_text(data: dict[str, Any]) -> str:
    """File data (:func:`file_data`) as TOML text, each table under comment lines giving its
    units (:data:`_TABLE_COMMENTS`), written by ``tomli_w``."""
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
