"""Verdicts of the first screen from synthetic metrics: ties within the stated tolerance,
"partly" where some axes qualify, every number next to its own method."""

from __future__ import annotations

from ubf_verify.analysis import contrasts, findings
from ubf_verify.report.document import _verdict_cell, _winner_cell, counterexample_table
from ubf_verify.results import CaseAnalysis, CompareResult, CompareSettings, PairComparison


def _run(mid, rms, energy=1.0):
    return {"case": "c", "method_id": mid, "rms_tail": rms, "energy": energy, "violated": False,
            "min_normalized_margin_tail": [0.5, 0.5, 0.5], "axis_violation": None,
            "t_violation": None, "max_abs_E": [0.1, 0.1, 0.1]}  # fmt: skip


def _pair(a, b, kind, after=(0.05, 0.05, 0.05), initial=(0.5, 0.5, 0.5)):
    return PairComparison(a=a, b=b, isolates=kind, rel_rms_tau_initial=list(initial),
                          rel_rms_tau_after=list(after), max_abs_tau_diff=[0.0] * 3,
                          max_abs_eta_diff=[0.0] * 3, rms_z1_initial=[None, None],
                          t_common=1.0, kind=kind)  # fmt: skip


def _analysis(pairs):
    return CaseAnalysis(case="c", bounded=True, initial_window=1.0, terms={}, pairs=pairs,
                        bounds="asymmetric, time-varying")  # fmt: skip


def test_a_difference_within_the_tie_is_a_tie_and_beyond_it_a_winner():
    s = CompareSettings()
    runs = {"a": _run("a", [1.0, 1.0, 1.0]), "b": _run("b", [1.01, 0.995, 1.0]),
            "c": _run("c", [1.5, 1.4, 1.3]), "d": _run("d", [0.5, 2.0, 1.0])}  # fmt: skip
    pairs = [_pair("a", "b", "barrier"), _pair("a", "c", "barrier"), _pair("a", "d", "barrier")]
    got = {(c.a, c.b): c.better for c in contrasts(runs, _analysis(pairs), s)}
    assert got == {("a", "b"): "tie", ("a", "c"): "a", ("a", "d"): "mixed"}
    f = findings(list(runs.values()), {"c": _analysis(pairs)}, s)["c"]
    assert set(f.winners["rms_tail_x"].methods) == {"d"}
    assert set(f.winners["rms_tail_psi"].methods) == {"a", "b", "d"}  # equal within 2 %


def test_the_winner_cell_puts_each_value_next_to_its_method():
    runs = [_run("tbf-obs", [0.00606, 1.0, 1.0]), _run("pbf", [0.00612, 1.0, 1.0])]
    f = findings(runs, {"c": _analysis([])})["c"]
    result = CompareResult(runs=runs, analyses={}, findings={"c": f}, checks={}, cases=[],
                           methods=[], out_dir=None, simulator="")  # fmt: skip
    cell = _winner_cell(result, "c", "rms_tail_x", f.winners["rms_tail_x"])
    assert cell == "`tbf-obs` 0.00606 = `pbf` 0.00612 (tie)"


def test_inputs_equal_on_two_of_three_axes_partly_reproduce():
    runs = [_run("pbf", [1.0, 1.0, 1.0]), _run("tbf", [2.0, 2.0, 2.0])]
    pair = _pair("pbf", "tbf", "paper", after=(0.05, 0.08, 0.3))
    f = findings(runs, {"c": _analysis([pair])})["c"]
    assert f.claims["inputs_almost_equal"].verdict == "partly reproduces"
    assert f.claims["pbf_more_precise"].verdict == "reproduces"
    # without the paper's pair there is no Section 4.2 verdict at all
    assert findings(runs, {"c": _analysis([])})["c"].claims == {}


def test_counterexample_table_rounds_and_flattens():
    t = counterexample_table({"lower": {"E": 0.5, "k": 10.0, "slack": "-12.3562"},
                              "note": "x"})  # fmt: skip
    assert t.rows == [["—", "note = x"], ["lower", "E = 0.5, k = 10, slack = -12.3562"]]


def test_a_failure_of_a_barrier_the_paper_says_nothing_about_is_marked():
    assert _verdict_cell({"verdict": "failed", "claimed_by_paper": False}) == (
        "**failed** (no claim of the paper)")
    assert _verdict_cell({"verdict": "failed", "expected": True}) == "**failed** (expected)"
    assert _verdict_cell({"verdict": "failed", "claimed_by_paper": True}) == "**failed**"
    long = counterexample_table({"v": {f"k{i}": float(i) for i in range(12)}})
    assert long.rows[0][1].endswith(", and 4 more (`findings.json`)")
