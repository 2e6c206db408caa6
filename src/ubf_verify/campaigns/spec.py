"""Campaign files: format, validation and the built-in campaigns.

A campaign asks one question of one case and some controllers over an uncertainty
set: *how often* does the constraint break (``montecarlo``), or *how close to a bound*
can the set push the vessel (``falsify``). Campaign files are TOML; every key is
checked before any work, and every error names the file, the dotted key, the reason
and what is allowed.

File format (the built-in campaigns are documented examples, ``ubf-verify campaign
show NAME``)::

    name = "falsify-quadratic"
    title = "..."                      # optional
    description = "..."                # optional
    mode = "falsify"                   # "falsify" or "montecarlo"
    case = "paper"                     # built-in case, or a case file relative to this file
    methods = ["quadratic-noobs"]      # method ids (`ubf-verify methods`) or method files
    seed = 2024                        # every random draw derives from it
    t_final = 300.0                    # optional horizon [s]; default the case's
    dt = 0.05                          # optional output spacing [s]

    [uncertainty]
    initial = "nominal"                # or "inside": |E_i(0)| < initial_margin, drawn
    initial_margin = 0.9               # optional, in (0, 1)

    [uncertainty.disturbance]          # optional; without it the case's d(t)
    family = "scale"                   # d(t) = s d_case(t), s in scale = [lo, hi]
    scale = [0.0, 3.0]
    # family = "sinusoids"             # |d_i| <= U_i and |d_dot_i| <= U_dot_i by construction
    # U = [3.0, 3.0, 3.0]              # [N, N, N m]
    # U_dot = [0.3, 0.3, 0.3]          # [N/s, N/s, N m/s]
    # components = 2

    [uncertainty.gains]                # optional factors on the case's gains, [lo, hi]
    H1 = [0.8, 1.2]                    # also H2, kappa1

    [uncertainty.plant]                # optional: the simulated vessel differs from the
    relative = 0.2                     # controller's: every nonzero coefficient c of the
                                       # case's vessel becomes c (1 + e), e in [-0.2, 0.2];
    # relative = { m = 0.1, X_u = 0.3 }  # or a range per named coefficient

    [uncertainty.noise]                # optional measurement noise (case key [noise])
    eta = [0.05, 0.05, 0.005]          # RMS at level 1 [m, m, rad]
    nu = [0.01, 0.01, 0.001]           # RMS at level 1 [m/s, m/s, rad/s]
    level = [0.0, 2.0]                 # optional RMS factor drawn per member
                                       # (each member draws its own realisation too)
    bandwidth = 1.0                    # optional [rad/s]
    components = 16                    # optional, sinusoids per channel

    [uncertainty.actuator]             # optional saturation (case key [actuator])
    tau_max = [5.0, 5.0, 2.0]          # [N, N, N m] at scale 1; "inf" = no limit
    scale = [0.5, 1.5]                 # optional factor drawn per member

    [falsify]                          # mode = "falsify"
    budget = 200                       # simulations per method (and as many for the baseline)
    optimizer = "differential_evolution"
    popsize = 10                       # population = max(5, popsize * dimensions)

    [montecarlo]                       # mode = "montecarlo": samples = N ...
    samples = 100
    [certificate]                      # ... or N derived from epsilon, delta
    epsilon = 0.05
    delta = 1e-3

    [execution]                        # optional
    task_size = 8                      # members per task (one batched run)
"""

from __future__ import annotations

import hashlib
import importlib.resources
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..case import BUILTIN_CASES, Case, load_case
from ..case.fields import DISTURBANCE_AXES
from ..case.uncertainty import (
    MAX_NOISE_COMPONENTS,
    actuator_limits,
    noise_bandwidth,
    noise_rms,
)
from ..errors import InputFileError, UserInputError, suggest
from ..files import InputKind, builtin_descriptions, parse_toml, read_text
from ..tables import Converter, Derived, Key, Reader, Table, choice, kind, shown
from .backend import builtin_method_ids, resolve_method
from .statistics import sample_size

__all__ = [
    "BUILTIN_CAMPAIGNS",
    "CAMPAIGN_FILE",
    "MODES",
    "OPTIMIZERS",
    "CampaignError",
    "Dimension",
    "Uncertainty",
    "Campaign",
    "load_campaign",
    "campaign_from_toml",
    "campaign_text",
    "list_campaigns",
    "min_budget",
    "population_size",
    "SIZING_OPTIONS",
]

#: Names of the built-in campaigns, in presentation order.
BUILTIN_CAMPAIGNS: tuple[str, ...] = ("falsify-quadratic", "falsify-pbf", "montecarlo-mismatch")
#: Campaign modes.
MODES: tuple[str, ...] = ("falsify", "montecarlo")
#: Optimisers of the falsify mode.
OPTIMIZERS: tuple[str, ...] = ("differential_evolution",)
#: Disturbance families.
FAMILIES: tuple[str, ...] = ("scale", "sinusoids")
#: Largest number of simulations a campaign may ask for (a bound on time and memory).
MAX_RUNS = 1_000_000
#: Number of distinct noise realisations a campaign draws from (seeds ``0 .. NOISE_SEEDS-1``).
NOISE_SEEDS = 2**52
#: Smallest population of :func:`scipy.optimize.differential_evolution`.
DE_MIN_POPULATION = 5

_GAIN_KEYS = ("H1", "H2", "kappa1")

#: Sizing a campaign from the command line: argument of :func:`load_campaign` -> (option of
#: ``campaign run``, the file key it replaces).
SIZING_OPTIONS: dict[str, tuple[str, str]] = {
    "budget": ("--budget", "falsify.budget"),
    "samples": ("--samples", "montecarlo.samples"),
    "t_final": ("--t-final", "t_final"),
    "epsilon": ("--epsilon", "certificate.epsilon"),
    "delta": ("--delta", "certificate.delta"),
}


class CampaignError(InputFileError):
    """A campaign file is invalid: ``source: key: reason``."""

    what = "campaign"


#: A campaign file, as the bounded reader reads it.
CAMPAIGN_FILE = InputKind("campaign file", error=CampaignError)


@dataclass(frozen=True)
class Dimension:
    """One coordinate of the uncertainty set: ``value = lo + u (hi - lo)``, ``u`` in [0, 1].

    Attributes
    ----------
    name : str
        ``disturbance_scale``, ``E0_x``, ``gain_H1``, ``d_u_amp1``, ...
    lo, hi : float
        Range of the value (units of the quantity it sets).
    """

    name: str
    lo: float
    hi: float

    def value(self, u: float) -> float:
        """The value at the unit coordinate ``u`` (exact at both ends)."""
        u = float(u)
        if u <= 0.0:
            return self.lo
        if u >= 1.0:
            return self.hi
        return self.lo + u * (self.hi - self.lo)


@dataclass(frozen=True)
class Uncertainty:
    """The uncertainty set of a campaign (see the module docstring for the file keys).

    Attributes
    ----------
    initial : str
        ``"nominal"`` (the case's ``eta0``) or ``"inside"``.
    initial_margin : float
        Largest ``|E_i(0)|`` drawn when ``initial == "inside"``, in (0, 1).
    family : str or None
        ``None`` (the case's disturbance), ``"scale"`` or ``"sinusoids"``.
    scale : tuple of float or None
        ``[lo, hi]`` of the disturbance scale ``s`` (family ``"scale"``).
    U, U_dot : tuple of float or None
        Bounds of Assumption 1 per axis [N, N, N m] and [N/s, N/s, N m/s] (``"sinusoids"``).
    components : int
        Sinusoids per axis (``"sinusoids"``).
    gains : dict
        ``{name: (lo, hi)}`` factors on ``H1``, ``H2``, ``kappa1``.
    plant : dict
        ``{coefficient: (lo, hi)}`` relative errors of the plant's coefficients against
        the controller's model (empty: no mismatch).
    noise_eta, noise_nu : tuple of float or None
        RMS of the measurement noise at level 1 (``None``: no noise). With noise, the
        dimension ``noise_seed`` picks the realisation of each point.
    noise_level : tuple of float or None
        ``[lo, hi]`` of the RMS factor (``None``: level 1).
    noise_bandwidth : float
        [rad/s].
    noise_components : int
        Sinusoids per channel.
    tau_max : tuple of float or None
        Actuator limits at scale 1 [N, N, N m] (``None``: unlimited).
    tau_max_scale : tuple of float or None
        ``[lo, hi]`` of the factor on ``tau_max`` (``None``: scale 1).
    """

    initial: str = "nominal"
    initial_margin: float = 0.9
    family: str | None = None
    scale: tuple[float, float] | None = None
    U: tuple[float, float, float] | None = None
    U_dot: tuple[float, float, float] | None = None
    components: int = 2
    gains: dict[str, tuple[float, float]] = field(default_factory=dict)
    plant: dict[str, tuple[float, float]] = field(default_factory=dict)
    noise_eta: tuple[float, float, float] | None = None
    noise_nu: tuple[float, float, float] | None = None
    noise_level: tuple[float, float] | None = None
    noise_bandwidth: float = 1.0
    noise_components: int = 16
    tau_max: tuple[float, float, float] | None = None
    tau_max_scale: tuple[float, float] | None = None

    def dimensions(self) -> tuple[Dimension, ...]:
        """The coordinates of the set, in the order of a parameter vector."""
        dims: list[Dimension] = []
        if self.family == "scale":
            dims.append(Dimension("disturbance_scale", *self.scale))
        elif self.family == "sinusoids":
            for axis in DISTURBANCE_AXES:  # d_u, d_v, d_r: the body frame
                dims.append(Dimension(f"d_{axis}_offset", -1.0, 1.0))
                for j in range(1, self.components + 1):
                    dims.append(Dimension(f"d_{axis}_amp{j}", 0.0, 1.0))
                    dims.append(Dimension(f"d_{axis}_freq{j}", 0.0, 1.0))
                    dims.append(Dimension(f"d_{axis}_phase{j}", 0.0, 2.0 * math.pi))
        if self.initial == "inside":
            m = self.initial_margin
            dims += [Dimension(f"E0_{axis}", -m, m) for axis in ("x", "y", "psi")]
        for name in _GAIN_KEYS:
            if name in self.gains:
                dims.append(Dimension(f"gain_{name}", *self.gains[name]))
        dims += [Dimension(f"plant_{name}", *r) for name, r in self.plant.items()]
        if self.noise_eta is not None:
            # the realisation is a coordinate too: seed = floor(value), one per point
            dims.append(Dimension("noise_seed", 0.0, float(NOISE_SEEDS)))
        if self.noise_level is not None:
            dims.append(Dimension("noise_level", *self.noise_level))
        if self.tau_max_scale is not None:
            dims.append(Dimension("tau_max_scale", *self.tau_max_scale))
        return tuple(dims)


@dataclass(frozen=True)
class Campaign:
    """A validated campaign.

    Attributes
    ----------
    name, title, description : str
        Identification.
    mode : str
        ``"falsify"`` or ``"montecarlo"``.
    case : Case
        The nominal case (horizon overridden by ``t_final`` if given).
    case_toml : str
        That case as TOML (what the workers rebuild the members from).
    methods : tuple of str
        Method ids.
    seed : int
        Campaign seed (>= 0).
    dt : float
        Output sample spacing [s].
    uncertainty : Uncertainty
        The set.
    budget : int
        Simulations per method (falsify).
    optimizer : str
        Optimiser (falsify).
    popsize : int
        Population multiplier of differential evolution (falsify).
    samples : int
        Members (montecarlo; derived from epsilon and delta if those are given).
    epsilon, delta : float or None
        Certificate parameters (montecarlo).
    task_size : int
        Members per task.
    source : str
        Where the campaign came from.
    text : str
        The file text.
    sizing : dict
        Sizes given on the command line in place of the file's (``{"--budget": 50}``);
        empty when the file's own sizes hold.
    """

    name: str
    title: str
    description: str
    mode: str
    case: Case
    case_toml: str
    methods: tuple[str, ...]
    seed: int
    dt: float
    uncertainty: Uncertainty
    budget: int = 0
    optimizer: str = "differential_evolution"
    popsize: int = 10
    samples: int = 0
    epsilon: float | None = None
    delta: float | None = None
    task_size: int = 8
    source: str = "<campaign>"
    text: str = ""
    sizing: dict[str, Any] = field(default_factory=dict)

    @property
    def dimensions(self) -> tuple[Dimension, ...]:
        return self.uncertainty.dimensions()

    def fingerprint(self) -> str:
        """Hash of everything that decides the results (a resume must match it)."""
        h = hashlib.sha256()
        for part in (
            self.mode, self.case_toml, repr(self.methods), repr(self.seed), repr(self.dt),
            repr(self.uncertainty), repr(self.budget), self.optimizer, repr(self.popsize),
            repr(self.samples), repr(self.task_size),
        ):  # fmt: skip
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()


def population_size(popsize: int, n_dims: int) -> int:
    """Population of :func:`scipy.optimize.differential_evolution`: ``max(5, popsize n)``."""
    return max(DE_MIN_POPULATION, int(popsize) * int(n_dims))


def min_budget(popsize: int, n_dims: int) -> int:
    """Fewest simulations a falsification needs: the initial population and one generation."""
    return 2 * population_size(popsize, n_dims)


# --------------------------------------------------------------------------------------
# reading: every table through the one schema mechanism (ubf_verify.tables)


def _integer(lo: int, hi: int) -> Converter:
    return lambda r, value, key: r.integer(value, key, lo, hi)


def _range(lo_min: float | None = None) -> Converter:
    return lambda r, value, key: r.range(value, key, lo_min=lo_min)


def _factor_range(r: Reader, value: Any, key: str) -> tuple[float, float]:
    """A range of positive factors (gains, actuator scale)."""
    lo, hi = r.range(value, key)
    if lo <= 0:
        raise r.error(key, f"factors must be positive (lo > 0), got {lo:g}")
    return lo, hi


def _gain_range(r: Reader, value: Any, key: str) -> tuple[float, float]:
    lo, hi = r.range(value, key, lo_min=0.0)
    if lo <= 0.0:
        raise r.error(key, "factors must be positive (lo > 0)")
    return lo, hi


def _limits(r: Reader, value: Any, key: str) -> tuple[float, float, float]:
    """Three actuator limits as a case file's (positive or ``"inf"``), not all ``"inf"``."""
    values = tuple(float(v) for v in actuator_limits(r, value, key))
    if all(math.isinf(v) for v in values):
        raise r.error(key, 'every limit is "inf"; leave [uncertainty.actuator] out')
    return values  # type: ignore[return-value]


#: The top level of a campaign file (the order lists the required keys first).
_TOP = Table((
    Key("name", Reader.string, required=True),
    Key("mode", choice(MODES), required=True),
    Key("case", Reader.string, required=True),
    Key("methods", required=True),
    Key("seed", _integer(0, 2**63 - 1), required=True),
    Key("title", Reader.string, default=Derived(lambda values: values["name"])),
    Key("description", Reader.string, default=""),
    Key("t_final", Reader.positive),
    Key("dt", Reader.real, default=0.05),
    *(Key(name) for name in ("uncertainty", "falsify", "montecarlo", "certificate", "execution")),
))  # fmt: skip
_UNCERTAINTY = Table((
    Key("initial", choice(("nominal", "inside")), default="nominal"),
    Key("initial_margin", Reader.unit),
    *(Key(name) for name in ("disturbance", "gains", "plant", "noise", "actuator")),
))  # fmt: skip
#: ``[uncertainty.disturbance]`` by its family.
_DISTURBANCE = {
    "scale": Table((Key("scale", _range(0.0), required=True), Key("family"))),
    "sinusoids": Table((
        Key("family", required=True),
        Key("U", lambda r, v, k: r.vector(v, k, axes=DISTURBANCE_AXES), required=True),
        Key("U_dot", lambda r, v, k: r.vector(v, k, axes=DISTURBANCE_AXES), required=True),
        Key("components", _integer(1, 8), default=2),
    )),
}  # fmt: skip
_GAINS = Table(tuple(Key(name, _gain_range) for name in _GAIN_KEYS))
_PLANT = Table((Key("relative", required=True),))
_NOISE = Table((
    Key("eta", lambda r, v, k: tuple(float(x) for x in noise_rms(r, v, k)), required=True),
    Key("nu", lambda r, v, k: tuple(float(x) for x in noise_rms(r, v, k)), required=True),
    Key("level", _range(0.0)),
    Key("bandwidth", noise_bandwidth, default=1.0),
    Key("components", _integer(1, MAX_NOISE_COMPONENTS), default=16),
))  # fmt: skip
_ACTUATOR = Table((Key("tau_max", _limits, required=True), Key("scale", _factor_range)))
_EXECUTION = Table((Key("task_size", _integer(1, 256), default=8),))
#: The sizing of each mode: ``[falsify]``; ``[montecarlo]`` or ``[certificate]``.
_FALSIFY = Table((
    Key("budget", _integer(1, MAX_RUNS), required=True),
    Key("optimizer", choice(OPTIMIZERS), default="differential_evolution"),
    Key("popsize", _integer(1, 1000), default=10),
))  # fmt: skip
_MONTECARLO = Table((Key("samples", _integer(1, MAX_RUNS)),))
_CERTIFICATE = Table((Key("epsilon", Reader.unit, required=True),
                      Key("delta", Reader.unit, required=True)))  # fmt: skip


def _plant_ranges(r: Reader, plant: Mapping, case: Case) -> dict[str, tuple[float, float]]:
    """``[uncertainty.plant] relative``: one number for every nonzero coefficient, or a table."""
    key = "uncertainty.plant.relative"
    r.check(plant, _PLANT, "uncertainty.plant.")
    values = case.vessel.as_dict()
    relative = plant["relative"]
    if not isinstance(relative, Mapping):
        e = r.unit(relative, key)
        return {name: (-e, e) for name, v in values.items() if v != 0.0}
    if not relative:
        raise r.error(key, "empty table; give a range per coefficient, e.g. { m = [-0.1, 0.1] }")
    out = {}
    for name, rng in relative.items():
        if name not in values:
            raise r.error(
                f"{key}.{name}", f"unknown vessel coefficient {name!r}{suggest(name, values)}; "
                f"coefficients: {', '.join(values)}",
            )  # fmt: skip
        if values[name] == 0.0:
            raise r.error(
                f"{key}.{name}", "is 0 in the case's vessel, so a relative error leaves it 0; "
                "give the plant that coefficient in a case file's [plant] table instead",
            )  # fmt: skip
        lo, hi = r.range(rng, f"{key}.{name}")
        if lo <= -1.0:
            raise r.error(f"{key}.{name}", f"relative errors must be > -1, got {lo:g}")
        out[name] = (lo, hi)
    return out


def _noise(r: Reader, noise: Mapping) -> dict[str, Any]:
    p = "uncertainty.noise."
    values = r.read(noise, _NOISE, p)
    if not any(values["eta"]) and not any(values["nu"]):
        raise r.error(p + "eta", "every RMS value is 0; leave [uncertainty.noise] out instead")
    return {f"noise_{key}": value for key, value in values.items()}


def _actuator(r: Reader, actuator: Mapping) -> dict[str, Any]:
    values = r.read(actuator, _ACTUATOR, "uncertainty.actuator.")
    out: dict[str, Any] = {"tau_max": values["tau_max"]}
    if "scale" in values:
        out["tau_max_scale"] = values["scale"]
    return out


def _uncertainty(r: Reader, data: Mapping, case: Case) -> Uncertainty:
    p = "uncertainty."
    table = r.table(data, "uncertainty")
    values = r.read(table, _UNCERTAINTY, p)
    if "initial_margin" in values and values["initial"] != "inside":
        raise r.error(p + "initial_margin", 'only with initial = "inside"')
    kwargs: dict[str, Any] = {
        "initial": values["initial"],
        "initial_margin": values.get("initial_margin", 0.9),
    }
    if "plant" in table:
        kwargs["plant"] = _plant_ranges(r, r.table(table, "plant", p), case)
    if "noise" in table:
        kwargs.update(_noise(r, r.table(table, "noise", p)))
    if "actuator" in table:
        kwargs.update(_actuator(r, r.table(table, "actuator", p)))
    if "disturbance" in table:
        dist = r.table(table, "disturbance", p)
        q = p + "disturbance."
        family = r.string(dist.get("family", "scale"), q + "family", FAMILIES)
        kwargs.update(r.read(dist, _DISTURBANCE[family], q), family=family)
    if "gains" in table:
        gains = r.table(table, "gains", p)
        ranges = r.read(gains, _GAINS, p + "gains.")
        kwargs["gains"] = {name: ranges[name] for name in gains}  # as written
    return Uncertainty(**kwargs)


def _resolve_case(r: Reader, name: str, base: Path | None, t_final: float | None) -> Case:
    if name in BUILTIN_CASES:
        return load_case(name, t_final=t_final)
    path = Path(name)
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise r.error(
            "case",
            f"no built-in case or case file {name!r}{suggest(name, BUILTIN_CASES)}; "
            f"built-in cases: {', '.join(BUILTIN_CASES)}",
        )
    return load_case(path, t_final=t_final)


def _apply_sizing(data: Mapping, source: str, sizing: Mapping[str, Any]) -> tuple[dict, dict]:
    """The campaign table with the command line's sizing in place of the file's values.

    Returns the new table and ``{file key: option}`` for the keys replaced. Values are
    checked by the same reader as the file's (so the limits are the same), and a size that
    does not fit the campaign's mode is refused here, naming the option.
    """
    sizing = {k: v for k, v in sizing.items() if v is not None}
    unknown = set(sizing) - set(SIZING_OPTIONS)
    if unknown:
        raise TypeError(f"unknown sizing argument(s): {', '.join(sorted(unknown))}")
    data = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    options: dict[str, str] = {}
    mode = data.get("mode")

    named = Reader(source, CampaignError, {key: option for option, key in SIZING_OPTIONS.values()})

    def refuse(name: str, reason: str) -> InputFileError:
        return named.error(SIZING_OPTIONS[name][1], reason)

    if mode == "falsify":
        for name in ("samples", "epsilon", "delta"):
            if name in sizing:
                raise refuse(name, "only for a montecarlo campaign; this one is a falsify "
                             "campaign, sized with --budget")  # fmt: skip
    elif mode == "montecarlo":
        if "budget" in sizing:
            raise refuse("budget", "only for a falsify campaign; this one is a montecarlo "
                         "campaign, sized with --samples or --epsilon and --delta")  # fmt: skip
        if "samples" in sizing and ("epsilon" in sizing or "delta" in sizing):
            raise refuse("samples", "give --samples or --epsilon and --delta, not both")
        cert = data.get("certificate") if isinstance(data.get("certificate"), Mapping) else {}
        if ("epsilon" in sizing or "delta" in sizing) and not cert:
            for name, other in (("epsilon", "delta"), ("delta", "epsilon")):
                if name in sizing and other not in sizing:
                    raise refuse(name, f"needs --{other} too: the campaign file has no "
                                 "[certificate] to take it from")  # fmt: skip
    for name, value in sizing.items():
        option, key = SIZING_OPTIONS[name]
        options[key] = option
        if "." not in key:
            data[key] = value
            continue
        table, leaf = key.split(".")
        section = dict(data.get(table) or {}) if isinstance(data.get(table), Mapping) else {}
        section[leaf] = value
        data[table] = section
        if name == "samples":  # the command line's N replaces a certificate's
            data.pop("certificate", None)
        if name in ("epsilon", "delta"):
            mc = data.get("montecarlo")
            if isinstance(mc, Mapping):
                data["montecarlo"] = {k: v for k, v in mc.items() if k != "samples"}
    return data, options


def _methods(r: Reader, value: Any, base: Path | None) -> tuple[str, ...]:
    """``methods``: method ids or method files (relative to ``base``), each resolvable, once."""
    if not isinstance(value, list) or not value:
        raise r.error("methods", f"expected a non-empty list of method ids, got {kind(value)} "
                      f"{shown(value)}")  # fmt: skip
    methods: list[str] = []
    for i, m in enumerate(value):
        mid = r.string(m, f"methods[{i}]")
        if mid.endswith(".toml") and base is not None and not Path(mid).is_absolute():
            mid = str((base / mid).resolve())
        try:
            resolve_method(mid)
        except UserInputError as exc:
            ids = builtin_method_ids()
            raise r.error(
                f"methods[{i}]", f"{exc}{suggest(mid, ids) if mid not in ids else ''}"
            ) from None
        if mid in methods:
            raise r.error(f"methods[{i}]", f"method {mid!r} is listed twice")
        methods.append(mid)
    return tuple(methods)


def _falsify_sizing(r: Reader, data: Mapping, n_dims: int) -> dict[str, Any]:
    """``[falsify]``: the budget (at least :func:`min_budget`), optimiser and population."""
    for other in ("montecarlo", "certificate"):
        if other in data:
            raise r.error(other, 'only with mode = "montecarlo"')
    values = r.read(r.table(data, "falsify"), _FALSIFY, "falsify.")
    budget, popsize = values["budget"], values["popsize"]
    need = min_budget(popsize, n_dims)
    if budget < need:
        raise r.error(
            "falsify.budget",
            f"budget {budget} is below the optimiser's minimum {need} (initial population "
            f"of {population_size(popsize, n_dims)} for {n_dims} dimension(s) "
            "and one generation); raise the budget or lower falsify.popsize",
        )
    return values


def _montecarlo_sizing(r: Reader, data: Mapping) -> dict[str, Any]:
    """``[montecarlo] samples`` or ``[certificate] epsilon, delta`` (the samples derived)."""
    if "falsify" in data:
        raise r.error("falsify", 'only with mode = "falsify"')
    mc = r.check(r.table(data, "montecarlo"), _MONTECARLO, "montecarlo.")
    cert = r.table(data, "certificate")
    if cert:
        r.check(cert, _CERTIFICATE, "certificate.")
    if cert and "samples" in mc:
        raise r.error("montecarlo.samples", "give samples or [certificate], not both")
    if cert:
        values = r.read(cert, _CERTIFICATE, "certificate.")
        samples = sample_size(values["epsilon"], values["delta"])
        if samples > MAX_RUNS:
            raise r.error("certificate", f"needs {samples} runs, more than {MAX_RUNS}")
        return {"samples": samples, **values}
    if "samples" in mc:
        return r.read(mc, _MONTECARLO, "montecarlo.")
    raise r.error("montecarlo", "give montecarlo.samples or [certificate] epsilon, delta")


def _campaign_from_dict(
    data: Mapping, source: str, text: str, base: Path | None,
    sizing: Mapping[str, Any] | None = None,
) -> Campaign:
    options: dict[str, str] = {}
    if sizing:
        data, options = _apply_sizing(data, source, sizing)
    r = Reader(source, CampaignError, options)
    values = r.read(data, _TOP)
    methods = _methods(r, data["methods"], base)
    dt = values["dt"]
    case = _resolve_case(r, values["case"], base, values.get("t_final"))
    if not 0 < dt <= case.t_final:
        raise r.error("dt", f"must lie in (0, t_final = {case.t_final:g}] s, got {dt:g}")
    uncertainty = _uncertainty(r, data, case)
    n_dims = len(uncertainty.dimensions())
    if n_dims == 0:
        raise r.error("uncertainty", "the uncertainty set is a single point; give at least one "
                      "range (disturbance, initial = \"inside\", gains, plant, noise level, "
                      "actuator scale)")  # fmt: skip
    execution = r.read(r.table(data, "execution"), _EXECUTION, "execution.")
    if values["mode"] == "falsify":
        kwargs = _falsify_sizing(r, data, n_dims)
    else:
        kwargs = _montecarlo_sizing(r, data)
    return Campaign(
        name=values["name"],
        title=values["title"],
        description=values["description"],
        mode=values["mode"],
        case=case,
        case_toml=case.to_toml(),
        methods=methods,
        seed=values["seed"],
        dt=dt,
        uncertainty=uncertainty,
        source=source,
        text=text,
        sizing={o: v for o, v in ((SIZING_OPTIONS[k][0], v) for k, v in (sizing or {}).items()
                                  if v is not None)},
        task_size=execution["task_size"],
        **kwargs,
    )


def campaign_from_toml(
    text: str, *, source: str = "<string>", base: Path | None = None,
    sizing: Mapping[str, Any] | None = None,
) -> Campaign:
    """Build and validate a campaign from TOML text.

    Parameters
    ----------
    text : str
        The file contents.
    source : str
        Origin label for messages.
    base : Path, optional
        Folder that relative case paths are resolved against.
    sizing : mapping, optional
        ``budget``, ``samples``, ``t_final`` [s], ``epsilon``, ``delta`` in place of the
        file's values (``None`` entries are ignored); see :func:`load_campaign`.

    Raises
    ------
    CampaignError, CaseError
        If the text is not a valid campaign (or its case is invalid).
    """
    data = parse_toml(text, source=source, error=CampaignError)
    return _campaign_from_dict(data, source, text, base, sizing)


def campaign_text(name: str) -> str:
    """Raw TOML text of a built-in campaign."""
    if name not in BUILTIN_CAMPAIGNS:
        raise CampaignError(
            "",
            "",
            f"no built-in campaign named {name!r}{suggest(name, BUILTIN_CAMPAIGNS)}; "
            f"built-in campaigns: {', '.join(BUILTIN_CAMPAIGNS)}",
        )
    resource = importlib.resources.files("ubf_verify.campaigns.builtin").joinpath(f"{name}.toml")
    return resource.read_text(encoding="utf-8")


def list_campaigns() -> list[tuple[str, str]]:
    """Built-in campaigns as ``(name, description)`` pairs."""
    return builtin_descriptions(BUILTIN_CAMPAIGNS, campaign_text)


def load_campaign(
    campaign: str | os.PathLike[str] | Campaign,
    *,
    budget: int | None = None,
    samples: int | None = None,
    t_final: float | None = None,
    epsilon: float | None = None,
    delta: float | None = None,
) -> Campaign:
    """Load and validate a campaign: a :class:`Campaign`, a built-in name or a TOML file.

    Parameters
    ----------
    campaign : str, path or Campaign
        Built-in name, campaign file, or a campaign already loaded (returned as it is when
        no size is given).
    budget : int, optional
        Simulations per method of a falsify campaign (replaces ``falsify.budget``).
    samples : int, optional
        Members of a montecarlo campaign (replaces ``montecarlo.samples`` and any
        ``[certificate]``).
    t_final : float, optional
        Horizon [s] (replaces ``t_final``).
    epsilon, delta : float, optional
        Certificate of a montecarlo campaign (replace ``[certificate]`` and any
        ``montecarlo.samples``; the one not given comes from the file's certificate).

    The sizes replacing the file's are recorded in :attr:`Campaign.sizing` (and by
    ``run_campaign`` in the manifest, the summary and the report); they are checked like
    the file's keys, and an error names the option (``--budget: ...``).
    """
    sizing = {"budget": budget, "samples": samples, "t_final": t_final, "epsilon": epsilon,
              "delta": delta}  # fmt: skip
    sizing = {k: v for k, v in sizing.items() if v is not None}
    if isinstance(campaign, Campaign):
        if not sizing:
            return campaign
        return campaign_from_toml(campaign.text, source=campaign.source, sizing=sizing)
    if isinstance(campaign, str) and campaign in BUILTIN_CAMPAIGNS:
        return campaign_from_toml(campaign_text(campaign), source=f"built-in:{campaign}",
                                  sizing=sizing)  # fmt: skip
    path = Path(campaign)
    source = os.fspath(campaign)
    if not os.path.lexists(path):
        raise CampaignError(
            source,
            "",
            f"no such campaign file{suggest(source, BUILTIN_CAMPAIGNS)}; built-in campaigns: "
            f"{', '.join(BUILTIN_CAMPAIGNS)}",
        )
    # a regular file of bounded size only: a FIFO, device or folder is refused before it is
    # opened, and the TOML's nesting and numbers are checked before the parser runs
    text = read_text(path, CAMPAIGN_FILE, source=source)
    return campaign_from_toml(text, source=source, base=path.parent, sizing=sizing)
