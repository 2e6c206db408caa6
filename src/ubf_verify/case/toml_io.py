"""Case files in TOML: reading, against the one schema the writer follows.

:data:`~ubf_verify.case.schema.TABLES` describes each table of a case file in the one
schema mechanism of the input files (:mod:`ubf_verify.tables`): its keys in the order they
are written, with their converters and defaults. :func:`case_from_toml` reads a file against
it (every error names the file, the dotted key and the reason) and
:meth:`Case.to_toml <ubf_verify.case.model.Case.to_toml>` writes a case back in the same
layout, so that reading the text gives an equal case.

File format (all keys documented in the built-in ``paper`` case)::

    name = "paper"
    title = "..."
    description = "..."            # optional
    t_final = 300.0                # [s]
    tail_start = 100.0             # [s], optional
    [reference]                    # eta_d(t) [m, m, rad]
    x = "1.2 + 60*sin(0.02*t)"
    ...
    [constraints]                  # -lower_i(t) < z1_i < upper_i(t); "inf" = no bound
    lower = ["0.85 + 0.6*sin(0.05*t)", 3, "inf"]
    upper = [...]
    [initial]
    eta = [2.0, 3.0, 0.0]          # [m, m, rad]
    nu = [0.0, 0.0, 0.0]           # [m/s, m/s, rad/s], optional
    [gains]
    H1 = [4.0, 4.0, 4.0]
    H2 = [2.0, 2.0, 2.0]
    kappa1 = 40.0
    beta = 0.0                     # optional
    [disturbance]                  # d(t) [N, N, N m], body frame (surge, sway, yaw)
    u = "1.3 + 2*sin(0.02*t)"      # d_u; also v (d_v), r (d_r); older files: x, y, psi
    ...
    [vessel]                       # the controller's model
    preset = "cybership2"          # or every coefficient of VesselParams
    [plant]                        # optional: the simulated vessel, if it differs
    relative = { m = 0.1, X_u = -0.2 }   # or preset, or every coefficient
    [actuator]                     # optional: saturation
    tau_max = [2.0, 2.0, "inf"]    # [N, N, N m]; "inf" = no limit
    [noise]                        # optional: measurement noise (module ..uncertainty)
    eta = [0.05, 0.05, 0.005]      # RMS [m, m, rad]
    nu = [0.01, 0.01, 0.001]       # RMS [m/s, m/s, rad/s]
    bandwidth = 1.0                # [rad/s]
    components = 16                # sinusoids per channel
    seed = 0
    [solver]                       # optional
    method = "LSODA"
    rtol = 1e-8
    atol = 1e-10
    max_step = 0.5                 # [s]

Limits: a file of at most :data:`MAX_FILE_BYTES`, values nested at most
:data:`MAX_NESTING` levels deep; a UTF-8 byte-order mark at the start is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..files import InputKind, parse_toml
from ..signals import AXES, VectorSignal
from ..tables import Reader, kind, shown
from ..vessel import VESSEL_PRESETS, VesselParams
from .fields import DISTURBANCE_AXES, CaseError, suggest
from .model import Case, Gains, SolverOptions, default_tail_start
from .schema import SCHEMA, TABLES
from .uncertainty import Actuator, MeasurementNoise, relative_vessel

__all__ = [
    "SCHEMA",
    "CASE_FILE",
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "OVERRIDABLE",
    "case_from_toml",
    "check_overrides",
    "is_default_tail",
]

#: Largest accepted case file [bytes].
MAX_FILE_BYTES = 1_000_000
#: A case file, as the bounded reader reads it.
CASE_FILE = InputKind("case file", MAX_FILE_BYTES, CaseError)
#: Deepest accepted nesting of tables and arrays (a case file needs 3).
MAX_NESTING = 8
#: Top-level keys a caller may override when loading.
OVERRIDABLE = ("t_final", "tail_start")

_BOM = "\ufeff"


def _vessel(r: Reader, data: Mapping[str, Any], section: str = "vessel") -> VesselParams:
    """The vessel of ``[vessel]`` (or of ``[plant]``): a preset or every coefficient."""
    table = r.table(data, section)
    fields = VesselParams.field_names()
    presets = ", ".join(VESSEL_PRESETS)
    if "preset" in table:
        others = [k for k in table if k != "preset"]
        if others:
            raise r.error(f"{section}.{others[0]}",
                          "give either preset or every coefficient, not both")  # fmt: skip
        name = r.string(table["preset"], f"{section}.preset")
        if name not in VESSEL_PRESETS:
            raise r.error(
                f"{section}.preset",
                f"unknown preset {name!r}{suggest(name, VESSEL_PRESETS)}; presets: {presets}",
            )
        return VESSEL_PRESETS[name]
    for key in table:
        if key not in fields:
            raise r.error(
                f"{section}.{key}",
                f"unknown key {key!r}{suggest(key, (*fields, 'preset'))}; give preset "
                f"({presets}) or every coefficient: {', '.join(fields)}",
            )
    missing = [k for k in fields if k not in table]
    if missing:
        raise r.error(
            f"{section}.{missing[0]}",
            f"missing vessel coefficient(s) {', '.join(missing)}; give preset ({presets}) "
            "or every coefficient",
        )
    values = r.read(table, TABLES[section], f"{section}.")
    try:
        return VesselParams(**values)
    except ValueError as exc:
        raise r.error(section, str(exc)) from None


def _plant(r: Reader, data: Mapping[str, Any], vessel: VesselParams) -> VesselParams | None:
    """``[plant]``: a preset, every coefficient, or ``relative`` errors of ``[vessel]``'s."""
    if "plant" not in data:
        return None
    table = r.table(data, "plant")
    if "relative" not in table:
        return _vessel(r, data, "plant")
    others = [k for k in table if k != "relative"]
    if others:
        raise r.error(f"plant.{others[0]}", "give relative errors, a preset or every "
                      "coefficient, not several")  # fmt: skip
    errors = table["relative"]
    if not isinstance(errors, Mapping) or not errors:
        raise r.error(
            "plant.relative", "expected a table of relative errors per coefficient, "
            f"e.g. {{ m = 0.1, X_u = -0.2 }}, got {kind(errors)} {shown(errors)}",
        )  # fmt: skip
    return relative_vessel(vessel, errors, r.source, "plant.relative")


def _case_from_dict(data: Mapping[str, Any], source: str) -> Case:
    r = Reader(source, CaseError)
    # every table but [vessel] and [plant] (preset or coefficients) is read by its schema
    values = r.read(data, TABLES[""])
    t_final = values["t_final"]
    vessel = _vessel(r, data)
    plant = _plant(r, data, vessel)
    disturbance = values["disturbance"]
    actuator = noise = None
    with r.nested():
        gains = Gains(**values["gains"])
        if "actuator" in values:
            actuator = Actuator(**values["actuator"], source=source)
        if "noise" in values:
            table = values["noise"]
            noise = MeasurementNoise(
                eta_std=table.pop("eta"), nu_std=table.pop("nu"), **table, source=source
            )
        solver = SolverOptions(**values.get("solver", {}))
    return Case(
        name=values["name"],
        title=values["title"],
        description=values["description"],
        t_final=t_final,
        tail_start=values.get("tail_start", default_tail_start(t_final)),
        reference=VectorSignal([values["reference"][axis] for axis in AXES]),
        lower=values["constraints"]["lower"],
        upper=values["constraints"]["upper"],
        disturbance=VectorSignal([disturbance[axis] for axis in DISTURBANCE_AXES]),
        eta0=values["initial"]["eta"],
        nu0=values["initial"]["nu"],
        gains=gains,
        vessel=vessel,
        solver=solver,
        plant=plant,
        actuator=actuator,
        noise=noise,
        disturbance_scale=disturbance["scale"],
        source=source,
    )


def check_overrides(overrides: Mapping[str, Any], source: str) -> dict[str, float]:
    """Validated override values, ``None`` entries dropped."""
    checked: dict[str, float] = {}
    for key, value in overrides.items():
        if key not in OVERRIDABLE:
            raise CaseError(
                source,
                key,
                f"cannot be overridden{suggest(key, OVERRIDABLE)}; "
                f"overridable: {', '.join(OVERRIDABLE)}",
            )
        if value is not None:
            checked[key] = Reader(source, CaseError).real(value, key)
    return checked


def case_from_toml(text: str, *, source: str = "<string>", **overrides: Any) -> Case:
    """Build and validate a case from TOML text.

    Parameters
    ----------
    text : str
        The case file contents.
    source : str, optional
        Origin label used in error messages.
    **overrides
        ``t_final`` [s] and/or ``tail_start`` [s] replacing the file's values (``None``
        leaves a value as it is). A ``tail_start`` that is absent or equal to the default
        (:func:`default_tail_start`) follows an overridden ``t_final``.

    Returns
    -------
    Case
        The validated case.

    Raises
    ------
    CaseError
        If the text is not valid TOML or not a valid case.
    """
    data = _parse(text, source)
    # the file's own horizon is validated even when an override replaces it
    r = Reader(source, CaseError)
    for key in OVERRIDABLE:
        if key in data:
            (r.positive if key == "t_final" else r.real)(data[key], key)
    changes = check_overrides(overrides, source)
    if "t_final" in changes and "tail_start" not in changes and "tail_start" in data:
        # a tail start equal to the default keeps following t_final
        t_final = data.get("t_final")
        if is_default_tail(data["tail_start"], t_final):
            del data["tail_start"]
    data.update(changes)
    return _case_from_dict(data, source)


def _parse(text: str, source: str) -> dict[str, Any]:
    """TOML text as data, every failure a :class:`CaseError`."""
    if len(text) > MAX_FILE_BYTES:
        raise CaseError(source, "", f"file larger than {MAX_FILE_BYTES} bytes")
    if text.startswith(_BOM):
        text = text[1:]  # a UTF-8 byte-order mark, as some editors write it
    # the one TOML reader: nesting (32 levels) and number length checked before tomllib runs;
    # the case's own, tighter limit below names the deepest key
    data = parse_toml(text, source=source, error=CaseError)
    depth, where = _depth(data)
    if depth > MAX_NESTING:
        raise CaseError(
            source, where, f"nested {depth} levels deep; at most {MAX_NESTING} are accepted"
        )
    return data


def _depth(value: Any, key: str = "") -> tuple[int, str]:
    """Nesting depth of parsed TOML data and the dotted key of its deepest entry."""
    if isinstance(value, Mapping):
        items = [(f"{key}.{k}" if key else str(k), v) for k, v in value.items()]
    elif isinstance(value, list):
        items = [(f"{key}[{i}]", v) for i, v in enumerate(value)]
    else:
        return 0, key
    best = (1, key)
    for k, v in items:
        d, w = _depth(v, k)
        if d + 1 > best[0]:
            best = (d + 1, w)
        if best[0] > MAX_NESTING:
            break
    return best


def is_default_tail(tail_start: Any, t_final: Any) -> bool:
    numbers = (int, float)
    if isinstance(tail_start, bool) or isinstance(t_final, bool):
        return False
    if not isinstance(tail_start, numbers) or not isinstance(t_final, numbers):
        return False
    return bool(math.isfinite(t_final) and tail_start == default_tail_start(t_final))
