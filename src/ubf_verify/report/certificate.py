"""The certificate section of the comparison report: Theorem 2 certified beside the runs.

For every case of the matrix, :func:`certificate_sections` takes the certificate that the
claim checks ``thm2-certified``, ``ultimate-bound`` and ``saturation-region`` made for the
universal barrier's controller (``pbf``; :func:`ubf_verify.certify` with the case's own
``[actuator]`` limits when it has them, once per process), and draws the two figures of
:mod:`.certificate_figures` from the same run the report shows. :func:`section_blocks`
words the three claims (``thm2-certified``, ``ultimate-bound``, ``saturation-region``) with
their numbers beside the paper's (33)-(35) and the simulated tail maximum. Where the
checks did not run (``--no-checks``) or the certificate cannot handle the method (an
expression outside the interval arithmetic, a method the symbolic loop cannot take), the
section is one line saying why. :func:`ubf_verify.report.document.write_report` places
the section, collapsed, before the report's settings.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .document import (
    Block,
    Heading,
    Image,
    Para,
    Table,
)

__all__ = [
    "CertificateSection",
    "certificate_sections",
    "section_blocks",
]

_AXES = ("x [m]", "y [m]", "psi [rad]")


@dataclass
class CertificateSection:
    """The certificate of one case in the report.

    Attributes
    ----------
    case : str
        Case name.
    method : str or None
        Method id certified (``None`` when skipped before choosing one).
    skipped : str
        Why there is no certificate (empty when there is one).
    result : dict or None
        :meth:`ubf_verify.certify.CertifyResult.as_dict`.
    figures : list of Path
        The bound figure and the region figure.
    t_final, tail_start : float
        Horizon and start of the tail window of the case's run [s].
    """

    case: str
    method: str | None
    skipped: str = ""
    result: dict[str, Any] | None = None
    figures: list[Path] = field(default_factory=list)
    t_final: float = math.nan
    tail_start: float = math.nan


def certificate_sections(
    cases: Sequence[Any],
    trajectories: dict[str, dict[str, Any]],
    runs: Sequence[dict[str, Any]],
    check_reports: dict[str, Any],
    figure_dir: str | Path,
    *,
    barrier: str = "universal",
) -> list[CertificateSection]:
    """The certificate of each case, taken from its claim checks, and its two figures.

    Parameters
    ----------
    cases : sequence of Case
        The matrix's cases.
    trajectories : dict
        ``{case name: {method id: Trajectory}}`` of the matrix.
    runs : sequence of dict
        The matrix's metrics (``max_abs_z1_tail`` gives the simulated tail maximum).
    check_reports : dict
        ``{case name: CheckReport}`` of the matrix.
    figure_dir : path
        Folder of the report's figures (the files go to ``<case>/certificate_*.png``).
    barrier : str
        The checks' subject whose certificate is shown (``"universal"``: ``pbf``).

    Returns
    -------
    list of CertificateSection
    """
    from ..checks._subject import resolve_subject
    from ..checks._thm2_certificate import certificate
    from ..errors import UserInputError
    from ..interval import UnsupportedExpression
    from .certificate_figures import fig_certified_bound, fig_certified_region
    from .figures import save_figure

    sub = resolve_subject(barrier)
    method = sub.method_id
    out: list[CertificateSection] = []
    for case in cases:
        report = check_reports.get(case.name)
        if report is None or report.status != "run":
            why = (report.note if report is not None and report.note else "the claim checks "
                   "did not run")  # fmt: skip
            out.append(CertificateSection(case.name, method, f"{why}, so Theorem 2 was not "
                                          "certified"))  # fmt: skip
            continue
        if not any(r["id"] == "thm2-certified" and r["barrier"] == sub.name
                   for r in report.results):  # fmt: skip
            out.append(CertificateSection(case.name, method, "the claim checks gave no "
                                          f"`thm2-certified` verdict for {method}"))
            continue
        try:
            # the checks' own certificate (made once per process): nothing is certified twice
            result = certificate(case, sub).as_dict()
        except (UnsupportedExpression, UserInputError, NotImplementedError) as exc:
            out.append(CertificateSection(case.name, method, f"the certificate cannot handle "
                                          f"{method!r} on this case: {exc}"))  # fmt: skip
            continue
        traj = trajectories.get(case.name, {}).get(method)
        if traj is None:
            out.append(CertificateSection(case.name, method, f"{method}, the certified "
                                          "controller, is not a column of this matrix"))
            continue
        run = next(m for m in runs if m["case"] == case.name and m["method_id"] == method)
        result["tail_max_abs_z1"] = run["max_abs_z1_tail"]  # the run shown beside it
        where = Path(figure_dir) / case.name
        files = [save_figure(fig_certified_bound(traj, result), where / "certificate_bound.png"),
                 save_figure(fig_certified_region(traj, result),
                             where / "certificate_region.png")]  # fmt: skip
        out.append(CertificateSection(case.name, method, result=result, figures=files,
                                      t_final=case.t_final, tail_start=case.tail_start))
    return out


def _g(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{float(v):.{digits}g}"


def _vec(values: Sequence[Any] | None) -> str:
    if values is None:
        return "-"
    return "[" + ", ".join(_g(v) for v in values) + "]"


def _verdict(r: dict[str, Any], claim: str) -> str:
    v = r["verdicts"].get(claim)
    if v is None:
        return "not run"
    return f"**{v['verdict']}**" + (f": {v['reason']}" if v["reason"] else "")


def section_blocks(sections: Sequence[CertificateSection], base: Path) -> list[Block]:
    """The report's blocks: a heading, then per case the claims, the bounds and the figures.

    Parameters
    ----------
    sections : sequence of CertificateSection
    base : Path
        The report's folder (figure paths are relative to it).
    """
    head = Heading(2, "Theorem 2 certified (`ubf-verify certify`)")
    skipped = [s for s in sections if s.skipped]
    if sections and len(skipped) == len(sections) and len({s.skipped for s in skipped}) == 1:
        return [head, Para(f"Not certified: {skipped[0].skipped}.")]
    blocks: list[Block] = [head, Para(
        "For the universal barrier's controller, (32) `V2_dot <= -beta1 V2 + beta2` is proven "
        "for the loop the simulator integrates over the whole constraint set, every `z2`, "
        "`d_tilde` and every `d_dot` in the box of Assumption 1, with `beta1`, `beta2` and the "
        "weight `P` optimised for the smallest ultimate level `c = beta2/beta1`; the barrier "
        "inverted on `{V2 <= c}` gives a certified ultimate bound on each `|z1_i|`, replaced by "
        "the per-axis cascade bound (z2 ultimately bounded first, then each `z1_i`) where that "
        "is smaller. With the case's actuator limits, `c*` is the largest level on "
        "which the law never saturates, or a box with a level per axis proven invariant. "
        "The paper's (33)-(34) and the simulated tail maximum are beside them.")]
    for s in sections:
        blocks.append(Heading(3, f"{s.case} / {s.method}" if s.method else s.case))
        if s.skipped:
            blocks.append(Para(f"Not certified: {s.skipped}."))
            continue
        r = s.result or {}
        paper = r.get("paper") or {}
        sat_numbers = "no actuator limits in the case (`[actuator]`; or run `ubf-verify " \
                      "certify --tau-max A,B,C`)"
        if "c_star" in r:
            fals = r.get("falsified") or {}
            sat_numbers = (f"tau_max {_vec(r.get('tau_max'))}; c* {_g(r.get('c_star'))}; "
                           f"V2(0) {_g(r.get('V2_initial'))}, initial state inside: "
                           f"{r.get('initial_inside')}; smallest tau_max for it "
                           f"{_vec(r.get('tau_max_min_for_initial'))}; falsifier outside: "
                           f"closest approach {_g(fals.get('closest_approach'))} "
                           f"(1 - max |E|), {fals.get('crossed_runs', '-')} of "
                           f"{len(fals.get('outside_level') or [])} runs crossed")  # fmt: skip
            boxr = (r.get("saturation") or {}).get("box_region") or {}
            if boxr.get("region"):
                reg = boxr["region"]
                sat_numbers += (f"; region with a level per axis: V_i <= {_vec(reg['a'])}, "
                                f"|tau| enclosure {_vec(reg['tau_sup'])}, largest at drawn "
                                f"states {_vec(reg.get('tau_sampled_max'))}")  # fmt: skip
            elif r.get("tau_max_min_for_region"):
                sat_numbers += (f"; a region with a level per axis is certified from tau_max "
                                f"{_vec(r['tau_max_min_for_region'])}")  # fmt: skip
        rows = [
            ["thm2-certified", _verdict(r, "thm2-certified"),
             f"beta1 {_g(r.get('beta1'))} 1/s, beta2 {_g(r.get('beta2'))}, c {_g(r.get('c'))}; "
             f"paper (33)-(34): beta1 {_g(paper.get('beta1'))} 1/s, beta2 "
             f"{_g(paper.get('beta2'))}, c {_g(paper.get('c'))}"],
            ["ultimate-bound", _verdict(r, "ultimate-bound"),
             f"limsup |z1| <= {_vec(r.get('ultimate_bound_z1'))} [m, m, rad]; paper radius "
             f"sqrt(2 beta2/beta1) = {_g(paper.get('paper_radius'))}; simulated tail max "
             f"{_vec(r.get('tail_max_abs_z1'))}"],
            ["saturation-region", _verdict(r, "saturation-region"), sat_numbers],
        ]  # fmt: skip
        blocks.append(Table(["claim", "verdict", "numbers"], rows))
        bound = r.get("ultimate_bound_z1") or [None] * 3
        tail = r.get("tail_max_abs_z1") or [None] * 3
        radius = paper.get("paper_radius")
        axis_rows = []
        for i, axis in enumerate(_AXES):
            b, tm = bound[i], tail[i]
            ok = b is not None and tm is not None and math.isfinite(b) and tm > 0
            axis_rows.append([axis, _g(b), _g(radius), _g(tm), _g(b / tm, 3) if ok else "-",
                              _g(radius / b, 3) if ok and radius else "-"])  # fmt: skip
        blocks.append(Table(["axis", "certified bound", "paper radius", "simulated tail max",
                             "certified / simulated", "paper / certified"], axis_rows))
        above = [_AXES[i].split()[0] for i in range(3) if bound[i] is not None
                 and tail[i] is not None and tail[i] > bound[i]]  # fmt: skip
        if above:
            blocks.append(Para(
                f"On {', '.join(above)} the simulated tail maximum is above the certified "
                f"bound: the bound is a `limsup`, and over this horizon ({s.t_final:g} s, tail "
                f"from {s.tail_start:g} s) the run has not yet reached the ultimate set; the "
                f"certificate's transient bound is `V2(t) <= V2(0) exp(-beta1 t) + c` with "
                f"V2(0) = {_g(r.get('V2_initial'))}."
                if r.get("V2_initial") is not None else
                f"On {', '.join(above)} the simulated tail maximum is above the certified "
                f"bound: the bound is a `limsup`, and over this horizon ({s.t_final:g} s, tail "
                f"from {s.tail_start:g} s) the run has not yet reached the ultimate set "
                f"(`V2(t) <= V2(0) exp(-beta1 t) + c`)."))  # fmt: skip
        for path, caption in zip(s.figures, (
                f"{s.case}: the certified ultimate band against the constraint band and the "
                f"run of {s.method} (bottom row: log scale)",
                f"{s.case}: the certified sets at t = 0 in the plane of (z1_x, z1_y), the run "
                f"and the falsifier's initial states"), strict=False):  # fmt: skip
            blocks.append(Image(str(Path(path).relative_to(base)), caption))
    return blocks
