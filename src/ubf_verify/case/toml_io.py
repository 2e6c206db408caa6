"""Case files in TOML: reading, against the one schema the writer follows.

:data:`~ubf_verify.case.schema.SCHEMA` lists, for each table of a case file, its required
and optional keys in the order they are written. :func:`case_from_toml` reads a file against
it (every error names the file, the dotted key and the reason) and
:func:`~ubf_verify.case.schema.case_to_toml` writes a :class:`~ubf_verify.case.model.Case`
back in the same layout, so that reading the text gives an equal case.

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

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ..expressions import ExpressionError
from ..files import parse_toml
from ..signals import AXES, ScalarSignal, VectorSignal
from ..vessel import VESSEL_PRESETS, VesselParams
from .fields import (
    DISTURBANCE_AXES,
    OLD_DISTURBANCE_AXES,
    CaseError,
    kind,
    real,
    shown,
    source_context,
    suggest,
    vector,
)
from .model import Case, Gains, SolverOptions, default_tail_start
from .schema import SCHEMA, case_to_toml
from .uncertainty import Actuator, MeasurementNoise, relative_vessel

__all__ = [
    "SCHEMA",
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "OVERRIDABLE",
    "case_from_toml",
    "case_to_toml",
    "check_overrides",
    "is_default_tail",
]

#: Largest accepted case file [bytes].
MAX_FILE_BYTES = 1_000_000
#: Deepest accepted nesting of tables and arrays (a case file needs 3).
MAX_NESTING = 8
#: Top-level keys a caller may override when loading.
OVERRIDABLE = ("t_final", "tail_start")

_BOM = "\ufeff"


def _check_keys(table: Mapping[str, Any], section: str, source: str) -> None:
    prefix = f"{section}." if section else ""
    valid = [key for key, _ in SCHEMA[section]]
    for key in table:
        if key not in valid:
            raise CaseError(
                source,
                prefix + key,
                f"unknown key {shown(key)}{suggest(key, valid)}; valid keys here: "
                f"{', '.join(valid)}",
            )
    for key, required in SCHEMA[section]:
        if required and key not in table:
            raise CaseError(source, prefix + key, "missing required key")


def _table(data: Mapping[str, Any], key: str, source: str) -> Mapping[str, Any]:
    value = data[key]
    if not isinstance(value, Mapping):
        raise CaseError(source, key, f"expected a table [{key}], got {kind(value)} {shown(value)}")
    return value


def _string(value: Any, source: str, key: str) -> str:
    if not isinstance(value, str):
        raise CaseError(source, key, f"expected a string, got {kind(value)} {shown(value)}")
    return value


def _expression_text(value: Any, source: str, key: str, allow_inf: bool) -> str:
    """The text of an expression entry: a string, or a number written as text."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        expected = "a number or an expression string" + (' or "inf"' if allow_inf else "")
        raise CaseError(source, key, f"expected {expected}, got {kind(value)} {shown(value)}")
    if isinstance(value, float) and math.isinf(value) and value > 0 and allow_inf:
        return "inf"
    if isinstance(value, float) and not math.isfinite(value):
        raise CaseError(source, key, f"must be finite, got {shown(value)}")
    return repr(value)


def _signal(text: str, source: str, key: str, allow_inf: bool) -> ScalarSignal:
    try:
        return ScalarSignal.from_text(text, where=f"{source}: {key}", allow_inf=allow_inf)
    except ExpressionError as exc:
        raise CaseError(source, key, exc.detail) from None


def _axes_signal(data: Mapping[str, Any], section: str, source: str) -> VectorSignal:
    table = _table(data, section, source)
    axes = AXES
    if section == "disturbance":
        table, axes = _disturbance_keys(table, source), DISTURBANCE_AXES
    _check_keys(table, section, source)
    return VectorSignal(
        [
            _signal(
                _expression_text(table[axis], source, f"{section}.{axis}", False),
                source,
                f"{section}.{axis}",
                False,
            )
            for axis in axes
        ]
    )


def _disturbance_keys(table: Mapping[str, Any], source: str) -> Mapping[str, Any]:
    """``[disturbance]`` with the older pose-axis keys ``x, y, psi`` read as ``u, v, r``.

    Files written before the keys were named for the body frame keep working; a table that
    mixes both spellings is refused (which one was meant is not known).
    """
    old = [key for key in OLD_DISTURBANCE_AXES if key in table]
    if not old:
        return table
    new = [key for key in DISTURBANCE_AXES if key in table]
    if new:
        raise CaseError(
            source, f"disturbance.{old[0]}",
            f"mixes the keys {', '.join(old + new)}; name the components u, v, r (surge, "
            "sway, yaw: the body frame d acts in; x, y, psi is the older spelling)",
        )  # fmt: skip
    rename = dict(zip(OLD_DISTURBANCE_AXES, DISTURBANCE_AXES, strict=True))
    return {rename.get(key, key): value for key, value in table.items()}


def _bound_signal(table: Mapping[str, Any], name: str, source: str) -> VectorSignal:
    key = f"constraints.{name}"
    value = table[name]
    if not isinstance(value, list):
        raise CaseError(
            source, key, f"expected a list of 3 entries, got {kind(value)} {shown(value)}"
        )
    if len(value) != 3:
        raise CaseError(source, key, f"expected exactly 3 entries (x, y, psi), got {len(value)}")
    return VectorSignal(
        [
            _signal(_expression_text(v, source, f"{key}[{i}]", True), source, f"{key}[{i}]", True)
            for i, v in enumerate(value)
        ]
    )


def _vessel(data: Mapping[str, Any], source: str, section: str = "vessel") -> VesselParams:
    """The vessel of ``[vessel]`` (or of ``[plant]``): a preset or every coefficient."""
    table = _table(data, section, source)
    fields = VesselParams.field_names()
    presets = ", ".join(VESSEL_PRESETS)
    if "preset" in table:
        others = [k for k in table if k != "preset"]
        if others:
            raise CaseError(
                source,
                f"{section}.{others[0]}",
                "give either preset or every coefficient, not both",
            )
        name = _string(table["preset"], source, f"{section}.preset")
        if name not in VESSEL_PRESETS:
            raise CaseError(
                source,
                f"{section}.preset",
                f"unknown preset {name!r}{suggest(name, VESSEL_PRESETS)}; presets: {presets}",
            )
        return VESSEL_PRESETS[name]
    for key in table:
        if key not in fields:
            raise CaseError(
                source,
                f"{section}.{key}",
                f"unknown key {key!r}{suggest(key, (*fields, 'preset'))}; give preset "
                f"({presets}) or every coefficient: {', '.join(fields)}",
            )
    missing = [k for k in fields if k not in table]
    if missing:
        raise CaseError(
            source,
            f"{section}.{missing[0]}",
            f"missing vessel coefficient(s) {', '.join(missing)}; give preset ({presets}) "
            "or every coefficient",
        )
    values = {k: real(table[k], source, f"{section}.{k}") for k in fields}
    try:
        return VesselParams(**values)
    except ValueError as exc:
        raise CaseError(source, section, str(exc)) from None


def _plant(data: Mapping[str, Any], vessel: VesselParams, source: str) -> VesselParams | None:
    """``[plant]``: a preset, every coefficient, or ``relative`` errors of ``[vessel]``'s."""
    if "plant" not in data:
        return None
    table = _table(data, "plant", source)
    if "relative" not in table:
        return _vessel(data, source, "plant")
    others = [k for k in table if k != "relative"]
    if others:
        raise CaseError(
            source, f"plant.{others[0]}", "give relative errors, a preset or every coefficient, "
            "not several",
        )  # fmt: skip
    errors = table["relative"]
    if not isinstance(errors, Mapping) or not errors:
        raise CaseError(
            source, "plant.relative", "expected a table of relative errors per coefficient, "
            f"e.g. {{ m = 0.1, X_u = -0.2 }}, got {kind(errors)} {shown(errors)}",
        )  # fmt: skip
    return relative_vessel(vessel, errors, source, "plant.relative")


def _actuator(data: Mapping[str, Any], source: str) -> Actuator | None:
    if "actuator" not in data:
        return None
    table = _table(data, "actuator", source)
    _check_keys(table, "actuator", source)
    return Actuator(tau_max=table["tau_max"], source=source)


def _noise(data: Mapping[str, Any], source: str) -> MeasurementNoise | None:
    if "noise" not in data:
        return None
    table = _table(data, "noise", source)
    _check_keys(table, "noise", source)
    defaults = {f.name: f.default for f in dataclasses.fields(MeasurementNoise)}
    return MeasurementNoise(
        eta_std=table["eta"], nu_std=table["nu"],
        bandwidth=table.get("bandwidth", defaults["bandwidth"]),
        components=table.get("components", defaults["components"]),
        seed=table.get("seed", defaults["seed"]), source=source,
    )  # fmt: skip


def _case_from_dict(data: Mapping[str, Any], source: str) -> Case:
    _check_keys(data, "", source)
    name = _string(data["name"], source, "name")
    title = _string(data.get("title", name), source, "title")
    description = _string(data.get("description", ""), source, "description")
    t_final = real(data["t_final"], source, "t_final")
    if t_final <= 0:
        raise CaseError(source, "t_final", f"must be positive, got {t_final!r}")
    if "tail_start" in data:
        tail_start = real(data["tail_start"], source, "tail_start")
    else:
        tail_start = default_tail_start(t_final)

    reference = _axes_signal(data, "reference", source)
    constraints = _table(data, "constraints", source)
    _check_keys(constraints, "constraints", source)
    lower = _bound_signal(constraints, "lower", source)
    upper = _bound_signal(constraints, "upper", source)

    initial = _table(data, "initial", source)
    _check_keys(initial, "initial", source)
    eta0 = vector(initial["eta"], source, "initial.eta")
    nu0 = vector(initial.get("nu", [0.0, 0.0, 0.0]), source, "initial.nu")

    gains_table = _table(data, "gains", source)
    _check_keys(gains_table, "gains", source)
    with source_context(source):
        gains = Gains(
            H1=vector(gains_table["H1"], source, "gains.H1"),
            H2=vector(gains_table["H2"], source, "gains.H2"),
            kappa1=real(gains_table["kappa1"], source, "gains.kappa1"),
            beta=real(gains_table.get("beta", 0.0), source, "gains.beta"),
        )

    disturbance = _axes_signal(data, "disturbance", source)
    d_table = _table(data, "disturbance", source)
    disturbance_scale = real(d_table.get("scale", 1.0), source, "disturbance.scale")
    vessel = _vessel(data, source)
    plant = _plant(data, vessel, source)
    actuator = _actuator(data, source)
    noise = _noise(data, source)

    solver_table = _table(data, "solver", source) if "solver" in data else {}
    _check_keys(solver_table, "solver", source)
    defaults = SolverOptions()
    with source_context(source):
        solver = SolverOptions(
            method=_string(solver_table.get("method", defaults.method), source, "solver.method"),
            rtol=real(solver_table.get("rtol", defaults.rtol), source, "solver.rtol"),
            atol=real(solver_table.get("atol", defaults.atol), source, "solver.atol"),
            max_step=real(
                solver_table.get("max_step", defaults.max_step), source, "solver.max_step"
            ),
        )

    return Case(
        name=name,
        title=title,
        description=description,
        t_final=t_final,
        tail_start=tail_start,
        reference=reference,
        lower=lower,
        upper=upper,
        disturbance=disturbance,
        eta0=eta0,
        nu0=nu0,
        gains=gains,
        vessel=vessel,
        solver=solver,
        plant=plant,
        actuator=actuator,
        noise=noise,
        disturbance_scale=disturbance_scale,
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
            checked[key] = real(value, source, key)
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
    for key in OVERRIDABLE:
        if key in data:
            value = real(data[key], source, key)
            if key == "t_final" and value <= 0:
                raise CaseError(source, key, f"must be positive, got {value!r}")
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
