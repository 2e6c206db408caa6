"""The report's first screen in a real browser: headless Chromium at 1280 x 900.

The page is rendered as a reader sees it (Debian's ``chromium``; the test is skipped, with a
message, where it is not installed). A copy of ``report.html`` gets a measuring script that
writes the layout into the DOM, which ``--dump-dom`` returns: the tail-error figure must lie
within the first 900 px, the page must not scroll sideways at 1280 px, and the headline
(barrier and observer effects with their ratios, the paper's verdict) must be on it.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess

import pytest

from ubf_verify.compare import run_compare

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--window-size=1280,900", "--hide-scrollbars",
)  # fmt: skip

MEASURE = """<script>
window.addEventListener('load', () => {
  const img = document.querySelector('.side figure img');
  const box = img ? img.getBoundingClientRect() : null;
  const root = document.documentElement;
  document.body.setAttribute('data-measure', JSON.stringify({
    figure_top: box ? box.top + window.scrollY : null,
    figure_bottom: box ? box.bottom + window.scrollY : null,
    figure_height: box ? box.height : null,
    scroll_width: root.scrollWidth, client_width: root.clientWidth,
    page_height: root.scrollHeight, inner_width: window.innerWidth,
    headline: (document.querySelector('.side .text') || {innerText: ''}).innerText,
  }));
});
</script>"""


def _fake_checks(monkeypatch):
    """Claim checks without their cost: one failure with a nested counterexample."""
    import ubf_verify.checks as checks_pkg

    def fake_run_checks(case, barrier="universal", **kwargs):
        failed = barrier == "universal"
        return [checks_pkg.CheckResult(
            claim="The printed (15) equals the total time derivative of V1.", reference="(15)",
            barrier=barrier, verdict="failed" if failed else "passed",
            evidence={"finding": "not an identity"}, claim_id="eq15",
            counterexample={"z1 > 0 (k = k_u)": {"residual": "k_u*k_u_dot*z**2", "witness": {
                "k_u": 0.8823814699152238, "z": 0.6396441775227302}}} if failed else None,
        )]  # fmt: skip

    monkeypatch.setattr(checks_pkg, "run_checks", fake_run_checks, raising=False)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    out = tmp_path_factory.mktemp("first-screen")
    mp = pytest.MonkeyPatch()
    try:
        _fake_checks(mp)
        run_compare(("paper",), None, out, t_final=6.0)
    finally:
        mp.undo()
    return out


def _measure(report, tmp_path) -> dict:
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium); the "
                    "first-screen browser test needs it")  # fmt: skip
    text = (report / "report.html").read_text()
    probe = tmp_path / "probe.html"
    probe.write_text(text.replace("</body>", MEASURE + "\n</body>"))
    profile = tmp_path / "profile"
    res = subprocess.run(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=10000",
         "--dump-dom", probe.as_uri()],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    m = re.search(r'data-measure="([^"]*)"', res.stdout)
    assert m, f"no measurement in the DOM (exit {res.returncode}): {res.stderr[-500:]}"
    return json.loads(html.unescape(m.group(1)))


def test_first_screen_shows_the_answer_and_the_figure(page, tmp_path):
    m = _measure(page, tmp_path)
    assert m["inner_width"] == 1280
    assert m["figure_height"] and m["figure_height"] > 250  # a figure one can read
    assert m["figure_bottom"] <= 900, m  # the tail-error figure is on the first screen
    assert m["scroll_width"] <= m["client_width"], m  # no horizontal scroll at 1280 px
    head = m["headline"]
    assert re.search(r"Barrier effect .*pbf / tbf-obs = \d", head, re.S), head
    assert re.search(r"Observer effect .*pbf / pbf-noobs = \d", head, re.S), head
    assert "Was the paper right?" in head and "pbf / tbf = " in head


def test_counterexamples_are_tables_not_json(page):
    md = (page / "report.md").read_text()
    glance = md[md.index("## At a glance"):md.index("## Details")]
    assert "Counterexample of `eq15` (universal):" in glance
    row = "| z1 > 0 (k = k_u) | residual = `k_u*k_u_dot*z**2`, k_u = 0.8824, z = 0.6396 |"
    assert row in glance
    assert '{"' not in glance  # no raw JSON on the first screen
