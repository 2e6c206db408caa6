"""The command line and the Python API as a new user meets them: terminal widths, help pages,
shell completion, printing results, suggestions, and what a run says about itself."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ubf_verify.checks._common import CheckResult
from ubf_verify.cli import app
from ubf_verify.cli.check import terminal_width, verdict_table

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

REASON = (
    "the interval bisection reached its limit of 20000 boxes before covering |E| <= 1 - delta "
    "near E = 0.999, where the bound is tight: |E| in [0.9990, 0.999999] is left open"
)


def _results() -> list[CheckResult]:
    return [
        CheckResult("After division by k^2, (10) holds for every |E| <= 1 - delta.",
                    "Theorem 1 (10) certified", "universal", "inconclusive",
                    evidence={"finding": REASON}, claim_id="thm1-certified"),
        CheckResult("The barrier tends to z^2/2 as k -> inf.", "Remark 2", "universal",
                    "failed", evidence={"examples": 3},
                    counterexample={"E": 0.5, "k": 2.0, "slack": -1e-3}, claim_id="remark2"),
    ]  # fmt: skip


def _column(text: str, index: int) -> str:
    """The text of column ``index`` of a rendered table, its wrapped lines joined."""
    parts = [line.split("│")[index + 1] for line in text.splitlines() if line.startswith("│")]
    return " ".join(" ".join(parts).split())


# --------------------------------------------------------------------------- check table


@pytest.mark.parametrize("width", [100, 80, 160])
def test_check_table_fits_the_width_and_keeps_the_whole_reason(width):
    text = verdict_table(_results(), "ubf-verify check: universal barrier (pbf)", width)
    assert max(len(line) for line in text.splitlines()) <= width
    assert " ".join(REASON.split()) in _column(text, 3)  # wrapped, never cut
    assert "..." not in text and "…" not in text
    assert "Theorem 1 (10)" in text and "inconclusive" in text


def test_an_inconclusive_reason_is_never_shortened_even_when_asked():
    (r, _) = _results()
    assert r.evidence_summary(width=20) == REASON
    passed = CheckResult("c", "Remark 2", "universal", "passed", evidence={"finding": REASON})
    assert passed.evidence_summary(width=20).endswith("...")


def test_terminal_width_reads_columns(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    assert terminal_width() == 100


def test_check_command_at_100_columns():
    env = {**os.environ, "COLUMNS": "100", "PYTHONPATH": str(SRC)}
    done = subprocess.run(
        [sys.executable, "-m", "ubf_verify", "check", "--claims", "upsilon", "--examples", "10"],
        capture_output=True, text=True, env=env, timeout=300, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines and max(len(line) for line in lines) == 100
    assert "upsilon" in done.stdout and "proven" in done.stdout


# --------------------------------------------------------------------------- help and completion


def _help(*args: str, columns: int = 80) -> str:
    result = CliRunner().invoke(app, [*args, "-h"], env={"COLUMNS": str(columns)})
    assert result.exit_code == 0, result.output
    return result.output


def test_simulate_help_at_80_columns_shows_every_option_whole():
    text = _help("simulate")
    assert max(len(line) for line in text.splitlines()) <= 80
    for option in ("--case", "--method", "--observer/--no-observer", "--fail-on-violation",
                   "--max-steps", "--time-limit", "-h, --help"):  # fmt: skip
        assert option in text, option
    assert "<reference|fused|batch>" in text  # the metavar on one line
    assert "…" not in text
    assert "<bool>" not in text  # a flag takes no value
    assert "<float>" in text  # an option that takes one still says what


@pytest.mark.parametrize("command", ["check", "reproduce", "bench", "campaign run"])
def test_other_help_pages_do_not_cut_or_show_bool(command):
    text = _help(*command.split())
    assert "…" not in text and "<bool>" not in text
    assert max(len(line) for line in text.splitlines()) <= 80


def test_shell_completion_is_offered_and_completes_commands_and_choices():
    text = _help()
    assert "--install-completion" in text and "--show-completion" in text
    runner = CliRunner()
    script = runner.invoke(app, ["--show-completion", "bash"], prog_name="ubf-verify").output
    assert "complete -o default -F _ubf_verify_completion ubf-verify" in script
    got = []
    for line, cword in (("ubf-verify sim", 1), ("ubf-verify simulate --backend ", 3)):
        env = {"_UBF_VERIFY_COMPLETE": "complete_bash", "COMP_WORDS": line,
               "COMP_CWORD": str(cword)}  # fmt: skip
        got.append(runner.invoke(app, [], prog_name="ubf-verify", env=env).output.split())
    assert got[0] == ["simulate"]
    assert got[1] == ["reference", "fused", "batch"]


def test_the_installed_command_is_named_ubf_verify_however_started():
    done = subprocess.run(
        [sys.executable, "-m", "ubf_verify", "--show-completion", "bash"],
        capture_output=True, text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(SRC)},
    )  # fmt: skip
    assert "_UBF_VERIFY_COMPLETE=complete_bash" in done.stdout


# --------------------------------------------------------------------------- printing results


def test_trajectory_and_results_print_in_one_line():
    import ubf_verify as uv

    traj = uv.simulate("paper", "pbf", False, t_final=2.0, backend="fused")
    text = repr(traj)
    assert "\n" not in text and len(text) < 200
    assert text.startswith(
        "<Trajectory paper / pbf-noobs (without observer), backend fused: 41 samples")
    assert traj.method_id == "pbf-noobs" and traj.method == "pbf"
    assert "constraints kept" in text and str(traj) == text
    (r, _) = _results()
    assert "\n" not in repr(r) and repr(r).startswith("<CheckResult thm1-certified (Theorem")


def test_compare_result_prints_in_one_line(tmp_path):
    from ubf_verify.case import load_case
    from ubf_verify.results import CheckReport, CompareResult

    result = CompareResult(runs=[{}] * 2, analyses={}, findings={}, checks={},
                           cases=[load_case("paper")], methods=["pbf", "tbf"],
                           out_dir=tmp_path, simulator="fused")  # fmt: skip
    assert repr(result) == (f"<CompareResult 1 case(s) (paper) x 2 method(s) (pbf, tbf): 2 runs, "
                            f"0 files in {tmp_path}>")  # fmt: skip
    report = CheckReport("run", [{"claim": "remark2", "verdict": "proven"}])
    assert repr(report) == "<CheckReport run: remark2: proven>"


def test_printing_the_closed_loop_works():
    import control as ct

    import ubf_verify as uv

    loop = uv.build_closed_loop("paper")
    text = str(loop)
    assert "closed_loop_pbf" in text and "Subsystems (5): vessel, disturbance, controller" in text
    assert isinstance(loop, ct.InterconnectedSystem)
    # the python-control 0.10.2 defect this works around, without this project: if a later
    # python-control prints such a loop, the workaround is no longer needed
    a = ct.nlsys(lambda t, x, u, p: -x + u[0], lambda t, x, u, p: x, inputs=["u"],
                 outputs=["y"], states=1, name="a")  # fmt: skip
    plain = ct.interconnect([a], inplist=["a.u"], outlist=["a.y", "a.u"], inputs=["w"],
                            outputs=["y", "u_seen"])  # fmt: skip
    try:
        str(plain)
    except IndexError:
        pass
    else:  # pragma: no cover - depends on the installed python-control
        pytest.skip("this python-control prints such systems; ClosedLoop.__str__ is moot")


# --------------------------------------------------------------------------- suggestions


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["simulate", "--case", "paper", "--method", "pfb"],
         "unknown method 'pfb' (did you mean 'pbf'?)"),
        (["check", "--barrier", "pfb"], "unknown barrier 'pfb' (did you mean 'pbf'?)"),
        (["simulate", "--case", "paper", "--t-final", "-1"], "error: built-in case paper: t_final"),
        (["campaign", "show", "falsfy-pbf"],
         "error: no built-in campaign named 'falsfy-pbf' (did you mean 'falsify-pbf'?)"),
    ],
)  # fmt: skip
def test_errors_suggest_and_do_not_show_internal_labels(args, expected):
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert expected in result.output, result.output
    assert "built-in:" not in result.output


def test_a_key_in_the_wrong_case_is_suggested(tmp_path):
    shown = CliRunner().invoke(app, ["methods", "show", "pbf"]).output
    path = tmp_path / "mine.toml"
    path.write_text(re.sub(r"^V = ", "v = ", shown, flags=re.M), encoding="utf-8")
    result = CliRunner().invoke(app, ["simulate", "--case", "paper", "--method", str(path)])
    assert result.exit_code == 2
    expected = "barrier.v: unknown key 'v' (did you mean 'V'?); valid keys here: name, V"
    assert expected in result.output, result.output


# --------------------------------------------------------------------------- what a run says


def test_simulate_says_when_t_final_moves_the_tail():
    result = CliRunner().invoke(
        app, ["simulate", "--case", "paper", "--t-final", "30", "--backend", "fused"]
    )
    assert result.exit_code == 0, result.output
    assert "moves the tail" in result.output and "t >= 10 s, from the case's 100 s" in result.output
    same = CliRunner().invoke(
        app, ["simulate", "--case", "paper", "--t-final", "150", "--backend", "fused"]
    )
    assert "moves the tail" not in same.output  # 150 s keeps the tail at 100 s


def test_quick_bench_says_its_campaign_overhead_cannot_meet_the_target():
    from ubf_verify.bench import BenchOptions, _campaign_row

    quick = BenchOptions(repeats=1, t_final=2.0, n_serial=2, quick=True)
    row = _campaign_row(quick, lambda message: None)
    assert "a quick run of 4 members of 2 s cannot meet it" in row.note


def test_screenshot_tool_writes_outside_the_checkout():
    text = (ROOT / "tools" / "screenshot_report.sh").read_text()
    default = re.search(r"^out=\$\{2:-(.*)\}$", text, flags=re.M).group(1)
    assert default.startswith("${TMPDIR:-/tmp}/")


# --------------------------------------------------------------------------- names


def test_disturbance_components_are_named_for_the_body_frame(tmp_path):
    from ubf_verify.case import CaseError, case_text, load_case

    text = case_text("paper")
    assert '\nu = "1.3' in text and "\nx = " not in text.split("[disturbance]")[1].split("[")[0]
    case = load_case("paper")
    assert 'u = "1.3 + 2*sin(0.02*t)' in case.to_toml()
    old = tmp_path / "old.toml"  # a file in the older spelling still reads, to the same case
    old.write_text(text.replace('\nu = "1.3', '\nx = "1.3').replace('\nv = "-0.9', '\ny = "-0.9')
                   .replace('\nr = "-sin', '\npsi = "-sin'), encoding="utf-8")  # fmt: skip
    assert load_case(old) == case
    mixed = tmp_path / "mixed.toml"
    mixed.write_text(text.replace('\nu = "1.3', '\nx = "1.3'), encoding="utf-8")
    with pytest.raises(CaseError, match="disturbance.x: mixes the keys x, v, r"):
        load_case(mixed)


def test_metrics_name_the_method_id():
    import json

    args = ["simulate", "--case", "paper", "--method", "pbf-noobs", "--t-final", "2",
            "--backend", "fused", "--json"]  # fmt: skip
    result = CliRunner().invoke(app, args)
    m = json.loads(result.output)
    assert (m["method"], m["observer"]) == ("pbf-noobs", False)


def test_readme_linearises_at_the_state_s_own_time():
    import control as ct
    import numpy as np

    import ubf_verify as uv

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "ct.linearize(clsys, x0, np.zeros(12), t=traj.t[-1])" in readme
    # why it matters: the loop is time-varying (reference, bounds, disturbance), so the same
    # state linearised at t = 0 and at its own time gives another model
    case = uv.load_case("paper")
    loop = uv.build_closed_loop(case, "pbf", compiled_law=False, monitor=False)
    x0 = [*case.eta0, *case.nu0, 0.0, 0.0, 0.0]
    at_own = ct.linearize(loop, x0, np.zeros(12), t=20.0)
    at_zero = ct.linearize(loop, x0, np.zeros(12), t=0.0)
    assert not np.allclose(at_own.A, at_zero.A, rtol=1e-3, atol=1e-6)
