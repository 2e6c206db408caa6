"""The comparison matrix: selection, analysis, files, the command, and drift of reports/.

The drift test regenerates the committed ``reports/metrics.json`` (full 300 s
horizon) and compares every numeric metric with a tolerance of
``DRIFT_RTOL`` relative or ``DRIFT_ATOL`` absolute, whichever is larger.
"""

from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ubf_verify.case import BUILTIN_CASES, case_text
from ubf_verify.cli import app
from ubf_verify.compare import (
    DEFAULT_METHODS,
    CompareSettings,
    effects,
    resolve_cases,
    resolve_methods,
    run_compare,
    simulate_matrix,
)
from ubf_verify.errors import UserInputError
from ubf_verify.files import to_jsonable
from ubf_verify.methods.registry import resolve_method
from ubf_verify.simulation.compiled import COMPILED_METHOD

REPORTS = Path(__file__).resolve().parents[1] / "reports"

#: Drift tolerance of the committed metrics: relative, and absolute in the metric's unit.
DRIFT_RTOL = 1e-3
DRIFT_ATOL = 1e-6
#: Metrics that describe the machine or the solver's bookkeeping, not the result.
_VOLATILE = {"wall_time_s", "solver_message"}

SHORT = 12.0  # [s] horizon of the quick runs


@pytest.fixture(scope="module")
def short_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    return run_compare(("paper", "unconstrained"), None, out, t_final=SHORT, checks=False)


def test_method_ids_map_to_method_and_observer():
    pairs = {s.id: (s.method.name, s.observer) for s in resolve_methods(None)}
    assert pairs == {
        "pbf": ("pbf", True),
        "pbf-noobs": ("pbf", False),
        "tbf": ("tbf", False),
        "tbf-obs": ("tbf", True),
        "quadratic": ("quadratic", True),
    }
    assert [s.id for s in resolve_methods(["tbf", "pbf", "tbf"])] == ["tbf", "pbf"]
    more = {s.id: (s.method.name, s.observer) for s in resolve_methods(
        ["quadratic-noobs", "tangent", "tangent-noobs"])}  # fmt: skip
    assert more == {
        "quadratic-noobs": ("quadratic", False),
        "tangent": ("tangent", True),
        "tangent-noobs": ("tangent", False),
    }


def test_a_method_file_is_a_column(tmp_path):
    from ubf_verify.methods.files import method_file_text

    path = tmp_path / "mine.toml"
    text = method_file_text("tangent")
    path.write_text(text.replace('name = "tangent"\nlabel', 'name = "mine"\nlabel'))
    (choice,) = resolve_methods([str(path)])
    assert (choice.id, choice.observer, choice.barrier) == ("mine", True, "tangent")
    assert choice.style["color"] and choice.legend


def test_unknown_method_names_the_allowed_ids():
    with pytest.raises(UserInputError) as exc:
        resolve_methods(["pbf", "ubf"])
    for mid in DEFAULT_METHODS:
        assert mid in str(exc.value)


def test_all_expands_to_builtin_cases():
    assert [c.name for c in resolve_cases(["all"], t_final=5.0)] == list(BUILTIN_CASES)


def test_effects_factor_exactly():
    def run(mid, rms):
        return {"method_id": mid, "rms_tail": rms}

    by_id = {
        "pbf": run("pbf", [1.0, 2.0, 3.0]),
        "tbf": run("tbf", [4.0, 3.0, 2.0]),
        "tbf-obs": run("tbf-obs", [2.0, 2.5, 2.5]),
        "pbf-noobs": run("pbf-noobs", [3.0, 2.0, 4.0]),
    }
    e = effects(by_id)
    for path in (
        ("observer_traditional", "barrier_with_observer"),
        ("barrier_without_observer", "observer_universal"),
    ):
        prod = e.ratios[path[0]].gmean * e.ratios[path[1]].gmean
        assert prod == pytest.approx(e.ratios["paper"].gmean, rel=1e-12)
    # the two shares are fractions of the same total
    s = e.observer_share
    assert s["observer_first"] == pytest.approx(
        math.log(e.ratios["observer_traditional"].gmean) / math.log(e.ratios["paper"].gmean)
    )


def test_outputs_exist_and_agree(short_result):
    out = short_result.out_dir
    for name in ("metrics.csv", "metrics.json", "findings.json", "report.md", "report.html"):
        assert (out / name).is_file()
    for case in ("paper", "unconstrained"):
        for stem in (
            "fig1_tracking",
            "fig2_errors",
            "fig3_pose",
            "fig4_disturbance",
            "fig5_inputs",
        ):
            assert (out / "figures" / case / f"{stem}.png").is_file()
    for stem in (
        "summary_tail_rms",
        "summary_margin",
        "summary_effort",
        "summary_effects",
        "degenerate_unconstrained",
    ):
        assert (out / "figures" / f"{stem}.png").is_file()
    assert not list(out.rglob("*.tmp"))

    runs = json.loads((out / "metrics.json").read_text())
    assert isinstance(runs, list) and len(runs) == 2 * len(DEFAULT_METHODS)
    with open(out / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * len(runs)  # tidy: one row per case, method and axis
    row = next(r for r in rows if (r["case"], r["method_id"], r["axis"]) == ("paper", "tbf", "y"))
    m = next(m for m in runs if (m["case"], m["method_id"]) == ("paper", "tbf"))
    assert float(row["rms_tail"]) == m["rms_tail"][1]
    # the machine's wall times stay out of the files, so reports/ regenerates unchanged
    assert "wall_time_s" not in m and "wall_time_s" not in rows[0]

    assert set(short_result.timings) >= {"simulation", "checks", "figures", "report", "total"}


def test_html_is_self_contained(short_result):
    page = (short_result.out_dir / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 10
    assert "http://" not in page and "https://" not in page
    assert "<img" in page and 'src="figures/' not in page
    md = (short_result.out_dir / "report.md").read_text()
    # same tables in both renderings: every headline row appears in both
    for m in short_result.runs:
        assert f"`{m['method_id']}`" in md
    assert md.count("\n|") > 20 and page.count("<tr>") > 20


def test_report_states_settings_and_missing_checks(short_result):
    md = (short_result.out_dir / "report.md").read_text()
    assert "rtol" in md and COMPILED_METHOD in md and "numpy" in md
    assert "Checks of `ubf-verify check`: not run" in md


def test_universal_at_infinity_is_quadratic_and_traditional_degenerates(short_result):
    a = short_result.analyses["unconstrained"]
    assert not a.bounded
    pair = a.pair("pbf", "quadratic")
    assert max(pair.max_abs_tau_diff) <= 1e-9
    assert max(pair.max_abs_eta_diff) <= 1e-9
    for mid in ("tbf", "tbf-obs"):
        assert a.terms[mid].max_abs_V1 == 0.0
        assert max(a.terms[mid].max_abs_Upsilon) == 0.0
    # without the cross term the traditional law is not the quadratic one
    trad = a.pair("tbf-obs", "quadratic")
    assert max(trad.max_abs_tau_diff) > 1e-3
    w = short_result.findings["unconstrained"].winners["rms_tail_x"].methods
    assert {"pbf", "quadratic"} <= set(w)


def test_findings_follow_the_metrics(short_result):
    by = {(m["case"], m["method_id"]): m for m in short_result.runs}
    f = short_result.findings["paper"]
    best = min(by[("paper", mid)]["rms_tail"][0] for mid in DEFAULT_METHODS)
    assert f.winners["rms_tail_x"].best == best
    c = f.claims["pbf_more_precise"]
    ratio = [
        p / t
        for p, t in zip(
            by[("paper", "pbf")]["rms_tail"], by[("paper", "tbf")]["rms_tail"], strict=True
        )
    ]
    assert c.evidence["ratio"] == pytest.approx(ratio)
    expected = sum(r < 1 for r in ratio)
    assert c.verdict == {3: "reproduces", 0: "does not reproduce"}.get(
        expected, "partly reproduces"
    )
    eq = f.claims["inputs_almost_equal"]
    assert eq.evidence["threshold"] == CompareSettings().almost_equal
    # findings.json holds exactly the typed results' plain form
    on_disk = json.loads((short_result.out_dir / "findings.json").read_text())
    assert on_disk == json.loads(json.dumps(to_jsonable(short_result.findings_dict())))
    assert on_disk["findings"]["paper"]["claims"]["pbf_more_precise"]["verdict"] == c.verdict


def test_failed_run_writes_nothing(tmp_path):
    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    with pytest.raises(RuntimeError):
        run_compare(["paper"], ["pbf"], tmp_path / "out", t_final=2.0, simulator=broken)
    assert not (tmp_path / "out").exists()


def test_user_case_file_and_cli(tmp_path):
    text = case_text("symmetric-ti").replace('name = "symmetric-ti"', 'name = "my-case"')
    path = tmp_path / "my-case.toml"
    path.write_text(text)
    out = tmp_path / "out"
    res = CliRunner().invoke(
        app,
        [
            "compare",
            "--cases",
            str(path),
            "--methods",
            "pbf,tbf",
            "--out",
            str(out),
            "--t-final",
            "6",
            "--no-checks",
        ],
    )
    assert res.exit_code == 0, res.output
    runs = json.loads((out / "metrics.json").read_text())
    assert {(m["case"], m["method_id"]) for m in runs} == {("my-case", "pbf"), ("my-case", "tbf")}
    assert (out / "figures" / "my-case" / "fig2_errors.png").is_file()
    assert "my-case" in (out / "report.md").read_text()


def test_cli_unknown_method_is_one_line_exit_2(tmp_path):
    res = CliRunner().invoke(app, ["compare", "--methods", "nope", "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert "unknown method 'nope'" in res.output and "pbf-noobs" in res.output
    assert "Traceback" not in res.output


def _close(new, old, where: str, errors: list[str]) -> None:
    if isinstance(old, dict):
        for k, v in old.items():
            if k not in _VOLATILE:
                _close(new.get(k), v, f"{where}.{k}", errors)
    elif isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            errors.append(f"{where}: {new!r} != {old!r}")
            return
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            _close(a, b, f"{where}[{i}]", errors)
    elif isinstance(old, bool) or old is None or isinstance(old, str):
        if new != old:
            errors.append(f"{where}: {new!r} != {old!r}")
    elif isinstance(old, (int, float)):
        if not isinstance(new, (int, float)) or not np.isclose(
            new, old, rtol=DRIFT_RTOL, atol=DRIFT_ATOL
        ):
            errors.append(f"{where}: {new!r} != {old!r}")


def test_committed_metrics_have_not_drifted():
    """Regenerate the committed matrix and compare it with ``reports/metrics.json``.

    The matrix runs on the fused backend, as ``compare`` does by default (the full
    300 s matrix then takes well under a minute).
    """
    committed = json.loads((REPORTS / "metrics.json").read_text())
    cases = list(dict.fromkeys(m["case"] for m in committed))
    started = time.perf_counter()
    specs = [resolve_method(mid) for mid in dict.fromkeys(m["method_id"] for m in committed)]
    runs, _ = simulate_matrix(resolve_cases(cases), specs, backend="fused")
    elapsed = time.perf_counter() - started
    new = {(m["case"], m["method_id"]): m for m in runs}
    errors: list[str] = []
    assert set(new) == {(m["case"], m["method_id"]) for m in committed}
    for old in committed:
        key = (old["case"], old["method_id"])
        assert set(new[key]) - _VOLATILE == set(old) - _VOLATILE, f"{key}: metric keys changed"
        if old["case"] in cases:
            # reports/ was computed on the Python-float fused path (LSODA); the fused
            # backend now integrates the compiled loop with its default compiled integrator
            # (COMPILED_METHOD) at the same tolerances, so the record names that method and
            # every number must still agree within the drift tolerance.
            assert new[key]["solver"]["method"] == COMPILED_METHOD
            expected = {**old, "solver": {**old["solver"], "method": COMPILED_METHOD}}
            _close(new[key], expected, f"{old['case']}/{old['method_id']}", errors)
    assert not errors, "metrics drifted from reports/metrics.json:\n" + "\n".join(errors[:40])
    print(f"drift check of {len(new)} runs took {elapsed:.1f} s")


def test_check_verdicts_are_reported_where_available(tmp_path, monkeypatch):

    import ubf_verify.checks as checks_pkg

    def fake_run_checks(case, barrier="universal", **kwargs):
        r = checks_pkg.CheckResult(
            claim="theorem1-sandwich",
            reference="Theorem 1 (9)",
            barrier=barrier,
            verdict="passed" if barrier == "universal" else "failed",
            evidence={"examples": 1, "case": case.name},
        )
        return [r]

    monkeypatch.setattr(checks_pkg, "run_checks", fake_run_checks, raising=False)
    res = run_compare(["symmetric-ti"], ["pbf", "tbf"], tmp_path, t_final=3.0)
    assert res.checks["symmetric-ti"].status == "run"
    verdicts = {r["barrier"]: r["verdict"] for r in res.checks["symmetric-ti"].results}
    assert verdicts == {"universal": "passed", "traditional": "failed"}
    md = (tmp_path / "report.md").read_text()
    assert "theorem1-sandwich" in md and "**failed**" in md


def test_cli_empty_selection_is_refused(tmp_path):
    for option in ("--cases", "--methods"):
        res = CliRunner().invoke(app, ["compare", option, ",", "--out", str(tmp_path)])
        assert res.exit_code == 2 and "at least one name" in res.output, res.output


def test_report_answers_first_and_collapses_the_details(short_result):
    md = (short_result.out_dir / "report.md").read_text()
    page = (short_result.out_dir / "report.html").read_text()
    glance, details = md.index("## At a glance"), md.index("## Details")
    assert glance < details
    summary = md[glance:details]
    assert "both keep z1 inside the bounds" in summary and "Winning method per metric" in summary
    assert "summary_tail_rms.png" in summary  # the one figure of the summary
    assert md.count("<details>") >= 5 and page.count("<details>") >= 5
    assert "wall time" not in md  # a regenerated report does not change with the machine


def test_expected_failures_are_marked_and_case_independent_rows_appear_once(
    tmp_path, monkeypatch
):
    import ubf_verify.checks as checks_pkg

    def fake_run_checks(case, barrier="universal", **kwargs):
        out = []
        for cid, verdict in (("eq15", "failed"), ("invariance", "passed")):
            r = checks_pkg.CheckResult(
                claim=f"claim {cid}", reference="(15)", barrier=barrier, verdict=verdict,
                evidence={"finding": "x" * 400}, counterexample={"witness": "y" * 300}
                if verdict == "failed" else None, claim_id=cid,
            )  # fmt: skip
            out.append(r)
        return out

    monkeypatch.setattr(checks_pkg, "run_checks", fake_run_checks, raising=False)
    run_compare(["symmetric-ti", "asymmetric-ti"], ["pbf", "tbf"], tmp_path, t_final=3.0)
    md = (tmp_path / "report.md").read_text()
    glance = md[md.index("## At a glance"):md.index("## Details")]
    assert "eq15: claim eq15 | universal | **failed** (expected)" in glance
    assert "y" * 300 in glance and "x" * 400 in md  # whole cells, nothing cut
    # eq15 is case-independent: one table row per barrier, not one per case
    assert md.count("| claim eq15 | (15) |") == 2
    assert md.count("| claim invariance | (15) |") == 4  # per case and barrier
