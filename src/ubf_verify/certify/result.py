"""The typed result of :func:`ubf_verify.certify`: constants, bounds, verdicts and evidence."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["CertifyResult", "PartVerdict"]


@dataclass
class PartVerdict:
    """One claim's verdict with what it covers.

    Attributes
    ----------
    verdict : {"certified", "failed", "inconclusive"}
    covers : str
        The set, law and horizon the verdict is about.
    reason : str
        What could not be closed (``inconclusive``) or what fails (``failed``).
    witness : dict or None
        State, time and ``d_dot`` of a violation (``failed``).
    """

    verdict: str
    covers: str
    reason: str = ""
    witness: dict[str, Any] | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"verdict": self.verdict, "covers": self.covers, "reason": self.reason,
                "witness": self.witness}  # fmt: skip


@dataclass
class CertifyResult:
    """Theorem 2 certified for one case and one controller (see :mod:`ubf_verify.certify`).

    Attributes
    ----------
    case, method : str
        Case name and controller x observer id.
    observer : bool
    beta1 : float
        Certified decay rate of (32) [1/s].
    beta2 : float
        Certified offset of (32) [-].
    P : list of list of float
        The weight of ``d_tilde`` in ``V2`` (zeros without the observer).
    c : float
        Ultimate level ``beta2 / beta1``.
    ultimate_bound_z1 : list of float
        ``limsup |z1_i|`` certified from ``{V2 <= c}`` by inverting the barrier [m, m, rad].
    ultimate_bound_z1_sqrt2c : float or None
        ``sqrt(2 c)``, the paper's route (Theorem 1's ``V >= z^2/2`` instead of the exact
        inverse), given for barriers ``V = k^2 f(E)`` only (for others, such as the
        traditional barrier, ``V >= z^2/2`` is false); for information, not a claim.
    ultimate_bound_z2, ultimate_bound_d_tilde : list of float
        Per-component bounds on ``{V2 <= c}``.
    paper : dict
        ``beta1`` (33), ``beta2`` (34), ``c`` and ``paper_radius = sqrt(2 beta2/beta1)``.
    tail_max_abs_z1 : list of float or None
        Simulated tail maximum of ``|z1_i|`` of the case (the runs).
    verdicts : dict of str to PartVerdict
        ``thm2-certified``, ``ultimate-bound`` and (with limits) ``saturation-region``.
    saturation : dict or None
        ``c_star``, ``V2_initial``, ``initial_inside``, ``tau_max``,
        ``tau_max_min_for_initial``, ``region_kind`` (``"V2"``: a sublevel set of ``V2``,
        ``"box"``: a level per axis, :mod:`.box_region`), ``tau_max_min_for_region`` (the
        smallest limits along the ray of ``tau_max`` for which a box is certified, when the
        given ones certify none) and ``falsified`` (with limits).
    evidence : dict
        Everything else: the symbolic split, per-axis barrier certificates, the box, the
        horizon, the SDP trace and settings, timings.
    """

    case: str
    method: str
    observer: bool
    beta1: float
    beta2: float
    P: list[list[float]]
    c: float
    ultimate_bound_z1: list[float]
    ultimate_bound_z1_sqrt2c: float | None
    ultimate_bound_z2: list[float]
    ultimate_bound_d_tilde: list[float]
    paper: dict[str, Any]
    tail_max_abs_z1: list[float] | None
    verdicts: dict[str, PartVerdict]
    saturation: dict[str, Any] | None = None
    evidence: dict[str, Any] = field(default_factory=dict)

    @property
    def certified(self) -> bool:
        """Whether (32) is certified with these constants."""
        return self.verdicts["thm2-certified"].verdict == "certified"

    def as_dict(self) -> dict[str, Any]:
        """JSON-safe plain data (non-finite floats become ``None``)."""
        from ..files import to_jsonable

        out: dict[str, Any] = {
            "case": self.case, "method": self.method, "observer": self.observer,
            "beta1": self.beta1, "beta2": self.beta2, "P": self.P, "c": self.c,
            "ultimate_bound_z1": self.ultimate_bound_z1,
            "ultimate_bound_z1_sqrt2c": self.ultimate_bound_z1_sqrt2c,
            "ultimate_bound_z2": self.ultimate_bound_z2,
            "ultimate_bound_d_tilde": self.ultimate_bound_d_tilde,
            "paper_radius": self.paper.get("paper_radius"), "paper": self.paper,
            "tail_max_abs_z1": self.tail_max_abs_z1,
            "verdicts": {k: v.as_dict() for k, v in self.verdicts.items()},
            **{k: v.verdict for k, v in self.verdicts.items()},
        }  # fmt: skip
        if self.saturation is not None:
            out.update({k: self.saturation.get(k) for k in (
                "c_star", "V2_initial", "initial_inside", "tau_max", "tau_max_min_for_initial",
                "region_kind", "tau_max_min_for_region", "falsified")})  # fmt: skip
            out["saturation"] = self.saturation
        out["evidence"] = self.evidence
        return to_jsonable(out)
