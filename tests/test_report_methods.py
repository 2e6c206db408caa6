"""A comparison report for methods other than the paper's five, from the command line.

``compare --methods pbf,tangent,mine.toml`` must run (a method file where ids are taken),
and every section of its report must be about exactly those three methods: pairs from
their controllers and observer settings, sections that do not apply left out with a line
saying why, no empty figure, no matplotlib warning.
"""

from __future__ import annotations

import json
import re
import warnings

import pytest
from typer.testing import CliRunner

from ubf_verify.cli import app
from ubf_verify.compare import pairings, resolve_methods

MINE = """\
name = "mine"
label = "my barrier"
[barrier]
name = "mine"
V = "k**2*E**2/(2*(1-E**2))"
[law]
n = "derived"
hbar1 = true
observer = true
"""

#: Ids of the default matrix that must not appear in a report that does not compare them.
OTHERS = ("pbf-noobs", "tbf", "tbf-obs", "quadratic")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("methods")
    (root / "mine.toml").write_text(MINE)
    out = root / "R"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a matplotlib warning is a defect of the report
        res = CliRunner().invoke(app, [
            "compare", "--cases", "paper,symmetric-tv", "--methods",
            f"pbf,tangent,{root / 'mine.toml'}", "--out", str(out), "--t-final", "6",
            "--no-checks",
        ])  # fmt: skip
    assert res.exit_code == 0, res.output
    return out


def test_a_method_file_is_taken_by_the_command(report):
    runs = json.loads((report / "metrics.json").read_text())
    assert {m["method_id"] for m in runs} == {"pbf", "tangent", "mine"}


def test_every_section_is_about_the_methods_compared(report):
    md = (report / "report.md").read_text()
    title = md.splitlines()[0]
    assert title.startswith("# ") and all(m in title for m in ("pbf", "tangent", "mine"))
    assert "Universal against traditional" not in md
    for mid in OTHERS:
        assert f"`{mid}`" not in md, mid
    assert "Method(" not in md  # no Python repr in the methods table
    assert "| `mine` | mine | mine | `k**2*E**2/(2*(1-E**2))` | yes |" in md
    # the paper's claims need its PBF and TBF: left out, with one line saying why
    assert "does not hold both, so they are left out" in md
    assert "**Observer effect**: not measured" in md
    # --no-checks: the report says nothing about which claims hold
    assert "was found false" not in md and "were not run" in md
    glance = md[md.index("## At a glance"):md.index("## Details")]
    assert "`pbf` / `tangent` =" in glance and "`pbf` / `mine` =" in glance


def test_figures_are_for_the_methods_compared(report):
    figs = report / "figures"
    assert (figs / "summary_effects.png").is_file()  # three barrier pairs: bars, no "n/a"
    for case in ("paper", "symmetric-tv"):
        assert len(list((figs / case).glob("*.png"))) == 5
    html = (report / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 10


def test_pairs_follow_controllers_and_observer_settings():
    specs = resolve_methods(["pbf", "tangent", "pbf-noobs", "tbf"])
    got = {(a, b, kind) for a, b, kind, _ in pairings(specs)}
    assert got == {
        ("pbf", "tbf", "paper"),
        ("pbf", "tangent", "barrier"),
        ("pbf-noobs", "tbf", "barrier"),
        ("pbf", "pbf-noobs", "observer"),
    }
    assert pairings(resolve_methods(["pbf"])) == []


def test_no_pair_writes_no_effects_figure_and_says_why(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = CliRunner().invoke(app, ["compare", "--cases", "paper", "--methods", "pbf",
                                       "--out", str(tmp_path), "--t-final", "4", "--no-checks"])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "figures" / "summary_effects.png").exists()
    md = (tmp_path / "report.md").read_text()
    assert "No effects figure: no two of these methods differ" in md
    assert re.search(r"\*\*Barrier effect\*\*: not measured", md)
