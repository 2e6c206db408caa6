"""The certificate section of the comparison report: Theorem 2 certified beside the runs.

For every case of the matrix, :func:`certificate_sections` takes the certificate that the
claim checks ``thm2-certified``, ``ultimate-bound`` and ``saturation-region`` made for the
universal barrier's controller (``pbf``; :func:`ubf_verify.certify` with the case's own
``[actuator]`` limits when it has them, once per process), and draws the two figures of
:mod:`.certificate_figures` from the same run the report shows. :func:`section_blocks`
words the three claims (``thm2-certified``, ``ultimate-bound``, ``saturation-region``) with
their numbers beside the paper's (33)-(35) and the simulated tail maximum (the wording is in
``templates/certificate.j2``). Where the checks did not run (``--no-checks``) or the
certificate cannot handle the method (an expression outside the interval arithmetic, a method
the symbolic loop cannot take), the section is one line saying why.
:func:`ubf_verify.report.document.write_report` places the section, collapsed, before the
report's settings.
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
from .render import labels, prose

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
            note = report.note if report is not None else ""
            out.append(CertificateSection(case.name, method, _text("checks_not_run", note=note)))
            continue
        if not any(r["id"] == "thm2-certified" and r["barrier"] == sub.name
                   for r in report.results):  # fmt: skip
            out.append(CertificateSection(case.name, method, _text("no_verdict", method=method)))
            continue
        try:
            # the checks' own certificate (made once per process): nothing is certified twice
            result = certificate(case, sub).as_dict()
        except (UnsupportedExpression, UserInputError, NotImplementedError) as exc:
            out.append(CertificateSection(case.name, method, _text("cannot_handle",
                                          method=repr(method), error=str(exc))))  # fmt: skip
            continue
        traj = trajectories.get(case.name, {}).get(method)
        if traj is None:
            out.append(CertificateSection(case.name, method, _text("not_a_column",
                                                                   method=method)))  # fmt: skip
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


def _text(macro: str, /, **values: Any) -> str:
    """A piece of the section's wording (``templates/certificate.j2``)."""
    return prose("certificate", macro, **values)


def section_blocks(sections: Sequence[CertificateSection], base: Path) -> list[Block]:
    """The report's blocks: a heading, then per case the claims, the bounds and the figures.

    Parameters
    ----------
    sections : sequence of CertificateSection
    base : Path
        The report's folder (figure paths are relative to it).
    """
    head = Heading(2, _text("heading"))
    skipped = [s for s in sections if s.skipped]
    if sections and len(skipped) == len(sections) and len({s.skipped for s in skipped}) == 1:
        return [head, Para(_text("not_certified", why=skipped[0].skipped))]
    blocks: list[Block] = [head, Para(_text("intro"))]
    for s in sections:
        blocks.append(Heading(3, f"{s.case} / {s.method}" if s.method else s.case))
        if s.skipped:
            blocks.append(Para(_text("not_certified", why=s.skipped)))
            continue
        r = s.result or {}
        paper = r.get("paper") or {}
        sat_numbers = _text("no_limits")
        if "c_star" in r:
            fals = r.get("falsified") or {}
            sat_numbers = _text("saturation", tau_max=_vec(r.get("tau_max")),
                                c_star=_g(r.get("c_star")), V2_initial=_g(r.get("V2_initial")),
                                inside=r.get("initial_inside"),
                                tau_min=_vec(r.get("tau_max_min_for_initial")),
                                closest=_g(fals.get("closest_approach")),
                                crossed=fals.get("crossed_runs", "-"),
                                runs=len(fals.get("outside_level") or []))  # fmt: skip
            boxr = (r.get("saturation") or {}).get("box_region") or {}
            if boxr.get("region"):
                reg = boxr["region"]
                sat_numbers += _text("box_region", levels=_vec(reg["a"]),
                                     enclosure=_vec(reg["tau_sup"]),
                                     drawn=_vec(reg.get("tau_sampled_max")))  # fmt: skip
            elif r.get("tau_max_min_for_region"):
                sat_numbers += _text("box_needs", tau_min=_vec(r["tau_max_min_for_region"]))
        rows = [
            ["thm2-certified", _verdict(r, "thm2-certified"),
             _text("levels", beta1=_g(r.get("beta1")), beta2=_g(r.get("beta2")), c=_g(r.get("c")),
                   paper_beta1=_g(paper.get("beta1")), paper_beta2=_g(paper.get("beta2")),
                   paper_c=_g(paper.get("c")))],
            ["ultimate-bound", _verdict(r, "ultimate-bound"),
             _text("bound", bound=_vec(r.get("ultimate_bound_z1")),
                   radius=_g(paper.get("paper_radius")), tail=_vec(r.get("tail_max_abs_z1")))],
            ["saturation-region", _verdict(r, "saturation-region"), sat_numbers],
        ]  # fmt: skip
        blocks.append(Table(list(labels("certificate", "columns")["claims"]), rows))
        bound = r.get("ultimate_bound_z1") or [None] * 3
        tail = r.get("tail_max_abs_z1") or [None] * 3
        radius = paper.get("paper_radius")
        axis_rows = []
        for i, axis in enumerate(_AXES):
            b, tm = bound[i], tail[i]
            ok = b is not None and tm is not None and math.isfinite(b) and tm > 0
            axis_rows.append([axis, _g(b), _g(radius), _g(tm), _g(b / tm, 3) if ok else "-",
                              _g(radius / b, 3) if ok and radius else "-"])  # fmt: skip
        blocks.append(Table(list(labels("certificate", "columns")["axes"]), axis_rows))
        above = [_AXES[i].split()[0] for i in range(3) if bound[i] is not None
                 and tail[i] is not None and tail[i] > bound[i]]  # fmt: skip
        if above:
            v2 = r.get("V2_initial")
            blocks.append(Para(_text("above", axes=", ".join(above), t_final=f"{s.t_final:g}",
                                     tail_start=f"{s.tail_start:g}",
                                     V2_initial=None if v2 is None else _g(v2))))  # fmt: skip
        captions = (_text("bound_caption", case=s.case, method=s.method),
                    _text("region_caption", case=s.case))  # fmt: skip
        for path, caption in zip(s.figures, captions, strict=False):
            blocks.append(Image(str(Path(path).relative_to(base)), caption))
    return blocks
