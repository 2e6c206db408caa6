"""The ``certify`` rows of ``ubf-verify bench`` (wiring only: no timing is asserted)."""

from __future__ import annotations

from typer.testing import CliRunner

from ubf_verify import bench
from ubf_verify.cli import app


def test_a_failed_certify_run_is_a_row_saying_so(monkeypatch):
    monkeypatch.setattr(bench, "_certify_once", lambda case, tau_max: (1.0, 1.0, "boom"))
    rows = bench.run_bench(bench.BenchOptions(repeats=1), rows=("certify",))
    assert len(rows) == 1 and rows[0].ratio is None and "certify failed: boom" in rows[0].note


def test_certify_rows_time_both_calls_against_their_targets(monkeypatch):
    calls = []

    def fake_certify(case, tau_max):
        calls.append((case, "pbf", tau_max))
        data = {"thm2-certified": "certified"}
        if tau_max is not None:
            data["saturation-region"] = "inconclusive"
        return 2.0 + len(calls), 1.0, data

    baselines = []

    def fake_baseline(case, method, observer, t_final, dt=0.05):
        baselines.append((method, observer, t_final))
        return None, None, 0, 0.5

    monkeypatch.setattr(bench, "_certify_once", fake_certify)
    monkeypatch.setattr(bench, "run_baseline", fake_baseline)
    ticks = []
    opts = bench.BenchOptions(repeats=2)
    rows = bench.run_bench(opts, ticks.append, rows=("certify",))
    assert [r.name for r in rows] == ["certify", "certify_tau"]
    # walls 3 + k for the k-th call: the counted ones are calls 3-6, the warm-ups 1-2 left out
    assert rows[0].extra["walls_s"] == [6.0, 7.0] and rows[1].extra["walls_s"] == [5.0, 8.0]
    # a warm-up and two counted runs of each, alternating; a baseline run after each round
    assert len(calls) == 6 and calls[0] == ("paper", "pbf", None)
    assert calls[1] == ("paper", "pbf", (60.0, 60.0, 8.0))
    assert calls[2][2] == (60.0, 60.0, 8.0)  # the second round starts with the other
    assert baselines == [("pbf", True, 300.0)] * 2
    assert len(ticks) == 6 == len(bench.CERTIFY_ROWS) * (opts.repeats + 1)
    plain, tau = rows
    assert plain.denominator == "60 s target" and tau.denominator == "120 s target"
    assert "--tau-max 60,60,8" in tau.numerator and "--tau-max" not in plain.numerator
    for r, target in ((plain, 60.0), (tau, 120.0)):
        assert len(r.extra["walls_s"]) == 2
        assert r.ratio == r.times[r.name] / target
        assert r.times["cpu"] == 1.0
        assert r.times["baseline"] == 0.5
        assert "load average" in r.note and len(r.extra["load_average"]) == 4
    assert tau.extra["verdicts"] == {"thm2-certified": "certified",
                                     "saturation-region": "inconclusive"}


def test_bench_rows_option_refuses_an_unknown_group():
    res = CliRunner().invoke(app, ["bench", "--rows", "certify,nope"])
    assert res.exit_code == 2
    assert "--rows: unknown group 'nope'; allowed: single, batch" in res.output
    assert "Traceback" not in res.output
