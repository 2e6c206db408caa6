"""The certificate section and figures of the comparison report (report.certificate)."""

from __future__ import annotations

import copy
import re
import warnings

import numpy as np
import pytest

from ubf_verify import compare as compare_mod
from ubf_verify.case import load_case
from ubf_verify.certify import run as certify_run
from ubf_verify.checks import _thm2_certificate as thm2_certificate
from ubf_verify.interval import UnsupportedExpression
from ubf_verify.results import CheckReport

T_FINAL = 20.0


@pytest.fixture(scope="module")
def paper_case():
    return load_case("paper", t_final=T_FINAL)


@pytest.fixture(scope="module")
def cert(paper_case):
    """One certificate of the short paper case with the limits of the issue (cached)."""
    return certify_run.certify(paper_case, "pbf", tau_max=[60.0, 60.0, 8.0], falsify_runs=2)


@pytest.fixture(scope="module")
def traj(paper_case):
    from ubf_verify.simulation import simulate

    return simulate(paper_case, "pbf", True, backend="fused", dt=0.05)


def _thm2_row_only(monkeypatch):
    """Claim checks that give only a ``thm2-certified`` verdict (the certificate is the
    test's); the real checks are covered elsewhere and cost most of a compare run."""
    import ubf_verify.checks as checks_pkg

    def fake_run_checks(case, barrier="universal", **kwargs):
        return [checks_pkg.CheckResult(claim="(32) certified", reference="Theorem 2 (32) certified",
                                       barrier=barrier, verdict="certified",
                                       evidence={"case": case.name},
                                       claim_id="thm2-certified")]  # fmt: skip

    monkeypatch.setattr(checks_pkg, "run_checks", fake_run_checks, raising=False)


def _no_claim_checks(monkeypatch):
    # the claim checks are covered elsewhere and cost most of a compare run
    monkeypatch.setattr(compare_mod, "_run_checks",
                        lambda case, options: CheckReport("not run", note="not in this test"))


def _section(md: str) -> str:
    start = md.index("<summary>Theorem 2 certified")
    return md[start: md.index("</details>", start)]


def test_section_has_the_three_claims_numbers(tmp_path, monkeypatch, cert):
    _thm2_row_only(monkeypatch)
    calls = []

    def cached(case, subject, progress=None):
        calls.append((case.name, subject.method_id))
        return cert

    monkeypatch.setattr(thm2_certificate, "certificate", cached)
    out = tmp_path / "rep"
    res = compare_mod.run_compare(["paper"], ["pbf", "tbf"], out, t_final=T_FINAL)
    assert calls == [("paper", "pbf")]  # the checks' certificate, of the universal barrier
    sec = _section((out / "report.md").read_text())
    d = cert.as_dict()
    # the runs beside the bound are the report's own run of pbf
    d["tail_max_abs_z1"] = next(m for m in res.runs if m["method_id"] == "pbf")["max_abs_z1_tail"]
    assert d["thm2-certified"] == "certified"
    row = {m.group(1): m.group(0) for m in re.finditer(r"^\| ([a-z0-9-]+) \|.*$", sec, re.M)}
    assert "**certified**" in row["thm2-certified"]
    for v in (d["beta1"], d["beta2"], d["c"], d["paper"]["beta1"], d["paper"]["c"]):
        assert f"{v:.4g}" in row["thm2-certified"]
    for v in (*d["ultimate_bound_z1"], d["paper_radius"], *d["tail_max_abs_z1"]):
        assert f"{v:.4g}" in row["ultimate-bound"]
    # the paper case has no region for any finite limits: the verdict and its numbers
    assert f"**{d['saturation-region']}**" in row["saturation-region"]
    assert "tau_max [60, 60, 8]" in row["saturation-region"]
    assert f"V2(0) {d['V2_initial']:.4g}" in row["saturation-region"]
    # the certified / simulated ratios are the two numbers' quotient
    for i, axis in enumerate(("x [m]", "y [m]", "psi [rad]")):
        ratio = d["ultimate_bound_z1"][i] / d["tail_max_abs_z1"][i]
        assert re.search(rf"^\| {re.escape(axis)} \|.*\| {ratio:.3g} \|", sec, re.M)
    for name in ("certificate_bound.png", "certificate_region.png"):
        path = out / "figures" / "paper" / name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path in res.files
        assert f"figures/paper/{name}" in sec
    assert "certificate" in res.timings
    assert "Theorem 2 certified" in (out / "report.html").read_text()


def test_skip_line_without_checks(tmp_path):
    out = tmp_path / "rep"
    compare_mod.run_compare(["paper"], ["pbf", "tbf"], out, t_final=2.0, checks=False)
    sec = _section((out / "report.md").read_text())
    assert "Not certified: checks were switched off (--no-checks)" in sec
    assert "| thm2-certified |" not in sec
    assert not list((out / "figures").rglob("certificate_*.png"))


def test_skip_lines_when_there_is_no_certificate(tmp_path, monkeypatch, paper_case, traj):
    from ubf_verify.report.certificate import certificate_sections, section_blocks
    from ubf_verify.report.document import to_markdown

    runs = [{"case": "paper", "method_id": "pbf", "max_abs_z1_tail": [0.1, 0.1, 0.1]}]
    trajs = {"paper": {"pbf": traj}}
    row = {"id": "thm2-certified", "barrier": "universal", "verdict": "certified"}

    def sections(report):
        got = certificate_sections([paper_case], trajs, runs, {"paper": report}, tmp_path)
        return to_markdown(section_blocks(got, tmp_path))

    # the checks ran, but without the claim
    md = sections(CheckReport("run", [{**row, "id": "invariance"}]))
    assert "Not certified: the claim checks gave no `thm2-certified` verdict for pbf." in md

    # the certificate cannot take the case or the method
    def refuse(case, subject, progress=None):
        raise UnsupportedExpression("Abs of a signal with no interval bound")

    monkeypatch.setattr(thm2_certificate, "certificate", refuse)
    md = sections(CheckReport("run", [row]))
    assert "Not certified: the certificate cannot handle 'pbf' on this case: Abs of a signal" in md
    # the claim checks failed as a whole: their note is the reason
    md = sections(CheckReport("failed", [], "run_checks raised ValueError: x"))
    assert "Not certified: run_checks raised ValueError: x, so Theorem 2 was not certified." in md
    assert "| thm2-certified |" not in md and not list(tmp_path.rglob("*.png"))


def test_figures_render_without_warnings(tmp_path, cert, traj):
    from ubf_verify.report.certificate_figures import fig_certified_bound, fig_certified_region
    from ubf_verify.report.figures import save_figure

    d = cert.as_dict()
    # a falsifier that reached the level outside: one kept, one crossed (drawn points)
    with_points = copy.deepcopy(d)
    ref0 = traj.case.reference.jet(0.0)[0]
    with_points["falsified"]["level"] = 0.87
    with_points["falsified"]["outside_level"] = [
        {"eta0": (ref0 + [0.5, -0.5, 0.0]).tolist(), "crossed": False},
        {"eta0": (ref0 + [-0.3, 1.0, 0.0]).tolist(), "crossed": True},
    ]
    with_points["c_star"] = 0.5
    # a design that does not certify: no level, no bound (the JSON's None for inf)
    failed = copy.deepcopy(d)
    failed.update(c=None, ultimate_bound_z1=[None] * 3, falsified=None, c_star=None)
    for name, data in (("plain", d), ("points", with_points), ("failed", failed)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            for stem, build in (("bound", fig_certified_bound), ("region", fig_certified_region)):
                fig = build(traj, data)
                labels = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
                # units on every axis: y in m or rad, x in s (time) or m (the plane)
                assert all(re.search(r"\[(m|rad)\]", ax.get_ylabel()) for ax in fig.axes)
                xlabels = [ax.get_xlabel() for ax in fig.axes if ax.get_xlabel()]
                assert xlabels and all(re.search(r"\[(s|m)\]", x) for x in xlabels)
                if stem == "region" and name == "points":
                    assert any("crossed" in s for s in labels)
                    assert any("c* = 0.5" in s for s in labels)
                path = save_figure(fig, tmp_path / f"{name}_{stem}.png")
                assert path.stat().st_size > 10_000
    # the band is the certificate's own number, not redrawn from anything else
    fig = fig_certified_bound(traj, d)
    lines = [ln for ln in fig.axes[3].get_lines() if ln.get_label() == "certified bound $b$"]
    assert np.allclose(lines[0].get_ydata(), d["ultimate_bound_z1"][0])
    import matplotlib.pyplot as plt

    plt.close(fig)
