"""Campaigns and compiled runs under careless or hostile use (issue 22, items 4 and 5).

Every case (the unconstrained one too), corrupt part files, derived sizes beyond their
caps, addresses that are not Dask schedulers, an outsider connecting to the embedded
cluster, interrupted runs, two runs on one folder, and the compiled backends' run
limits. Dask starts only where the cluster is the subject; elsewhere ``--workers 0``.
"""

from __future__ import annotations

import http.server
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from ubf_verify.campaigns import campaign_from_toml, run_campaign
from ubf_verify.campaigns.backend import builtin_method_ids
from ubf_verify.campaigns.execution import Executor, max_workers, probe_scheduler
from ubf_verify.campaigns.folder import folder_lock, lock_path, staging_path
from ubf_verify.case import case_text
from ubf_verify.cli import app
from ubf_verify.errors import UserInputError
from ubf_verify.simulation import (
    SolverStepLimit,
    WallClockLimit,
    ensemble_metrics,
    simulate,
    time_limit,
)

UNCONSTRAINED = """
name = "unc"
mode = "montecarlo"
case = "unconstrained"
methods = {methods}
seed = 1
t_final = 2.0
[uncertainty.disturbance]
scale = [0.0, 2.0]
[montecarlo]
samples = 2
[execution]
task_size = 2
"""

SMALL = """
name = "small"
mode = "montecarlo"
case = "paper"
methods = ["pbf"]
seed = 5
t_final = 2.0
[uncertainty]
initial = "inside"
[uncertainty.disturbance]
scale = [0.0, 2.0]
[montecarlo]
samples = 6
[execution]
task_size = 2
"""


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _cli(*args: str):
    started = time.perf_counter()
    result = CliRunner().invoke(app, list(args))
    return result, time.perf_counter() - started


def _one_line_error(result, code: int = 2) -> str:
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    lines = [ln for ln in result.stderr.strip().splitlines() if not ln.startswith("warning:")]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


def _rows(folder: Path) -> list[dict]:
    return pq.read_table(folder / "results.parquet").to_pylist()


# --------------------------------------------------------------------------- every case


def test_unconstrained_case_runs_for_every_builtin_method(tmp_path):
    methods = builtin_method_ids()
    c = campaign_from_toml(UNCONSTRAINED.format(methods=json.dumps(methods)))
    summary = run_campaign(c, tmp_path / "o", workers=0, report=False)
    assert [s["method"] for s in summary] == methods
    for s in summary:
        # no bound: E = z / inf = 0 on every axis, so the margin 1 - |E| is 1 throughout
        assert s["runs"] == 2 and s["violations"] == 0 and s["solver_failures"] == 0
        assert s["worst_rho"] == 1.0 and s["worst_time"] == 0.0 and s["worst_axis"] == "x"
        assert (tmp_path / "o" / s["worst_case_file"]).is_file()
    assert len(_rows(tmp_path / "o")) == 2 * len(methods)


# --------------------------------------------------------------------------- sizes


def test_a_derived_sample_size_beyond_the_cap_is_refused_before_any_work(tmp_path):
    certificate = "[certificate]\nepsilon = 1e-12\ndelta = 1e-3"
    text = SMALL.replace("[montecarlo]\nsamples = 6", certificate)
    out = tmp_path / "o"
    result, seconds = _cli("campaign", "run", str(_write(tmp_path, text)), "--out", str(out),
                           "--workers", "0")  # fmt: skip
    line = _one_line_error(result)
    assert "certificate" in line and "runs, more than 1000000" in line
    assert seconds < 30 and not out.exists() and not staging_path(out).exists()


def test_a_worker_count_beyond_the_cap_is_refused_before_any_process_starts(tmp_path):
    out = tmp_path / "o"
    result, seconds = _cli("campaign", "run", str(_write(tmp_path, SMALL)), "--out", str(out),
                           "--workers", "10000")  # fmt: skip
    line = _one_line_error(result)
    assert f"at most {max_workers()} worker processes" in line
    assert seconds < 30 and not out.exists() and not staging_path(out).exists()


# --------------------------------------------------------------------------- --scheduler


@pytest.fixture
def http_server():
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # keep the test output clean
        pass


def test_an_http_server_as_scheduler_answers_within_10_s_with_one_line(tmp_path, http_server):
    out = tmp_path / "o"
    result, seconds = _cli("campaign", "run", str(_write(tmp_path, SMALL)), "--out", str(out),
                           "--scheduler", http_server)  # fmt: skip
    line = _one_line_error(result)
    assert http_server in line and "Dask scheduler" in line
    assert seconds < 10 + 5  # the 5 s connect timeout, plus loading the campaign
    assert not out.exists() and not staging_path(out).exists()


@pytest.mark.parametrize(
    "address, message",
    [
        ("file:///etc/passwd", "scheme file:// is not a Dask scheduler address"),
        ("inproc://x", "scheme inproc:// is not a Dask scheduler address"),
        ("http://127.0.0.1:80", "scheme http:// is not a Dask scheduler address"),
        ("tcp://127.0.0.1", "expected an address like tcp://"),
        ("tcp://127.0.0.1:70000", "port 70000 is not in 1..65535"),
        ("127.0.0.1:8786", "expected an address like tcp://"),
        ("tls://127.0.0.1:8786", "no TLS credentials"),
    ],
)
def test_addresses_that_are_not_schedulers_are_refused_at_once(tmp_path, address, message):
    result, seconds = _cli("campaign", "run", str(_write(tmp_path, SMALL)), "--out",
                           str(tmp_path / "o"), "--scheduler", address)  # fmt: skip
    assert message in _one_line_error(result)
    assert seconds < 10


def test_tls_files_need_a_tls_scheduler(tmp_path):
    pem = _write(tmp_path, "x", "ca.pem")
    result, _ = _cli("campaign", "run", str(_write(tmp_path, SMALL)), "--out",
                     str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:8786",
                     "--tls-ca-file", str(pem), "--tls-cert", str(pem))  # fmt: skip
    assert "are for a tls:// scheduler address" in _one_line_error(result)


def test_a_listener_that_never_answers_is_bounded_by_the_timeout():
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)
    try:
        from distributed.security import Security

        started = time.perf_counter()
        with pytest.raises(UserInputError, match="no Dask scheduler answered within 1 s"):
            probe_scheduler(f"tcp://127.0.0.1:{silent.getsockname()[1]}", Security(), 1.0)
        assert time.perf_counter() - started < 5
    finally:
        silent.close()


def test_the_embedded_cluster_refuses_a_client_without_its_credentials():
    from distributed.security import Security

    with Executor(workers=1) as executor:
        address = executor.address
        assert address.startswith("tls://127.0.0.1:")
        # its own credentials get an answer (the control)
        probe_scheduler(address, executor.cluster_security, 5.0)
        # a local process without them does not: plain TCP, TLS without a certificate,
        # TLS with a certificate of its own
        outsiders = [
            (address.replace("tls://", "tcp://"), Security()),
            (address, Security.temporary()),
        ]
        for where, security in outsiders:
            with pytest.raises(UserInputError, match="--scheduler"):
                probe_scheduler(where, security, 2.0)
        with pytest.raises(Exception, match="TLS|ssl"):
            import distributed

            distributed.Client(address, timeout=2, set_as_default=False)
        assert executor.client.submit(sum, [1, 2]).result() == 3


# --------------------------------------------------------------------------- the folder


def test_an_interrupted_run_leaves_the_folder_as_before_and_resume_completes(tmp_path):
    c = campaign_from_toml(SMALL)
    full = run_campaign(c, tmp_path / "full", workers=0, report=False)
    out = tmp_path / "o"
    out.mkdir()  # an empty folder given by the user stays exactly that

    def interrupt(state):
        if state.done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(c, out, workers=0, report=False, progress=interrupt)
    assert out.is_dir() and not any(out.iterdir())
    stage = staging_path(out)
    kept = sorted(p.name for p in (stage / "parts").glob("*.parquet"))
    assert kept == ["montecarlo-pbf-0000000.parquet"] and not lock_path(out).exists()
    # a second run without --resume is told about the interrupted one
    with pytest.raises(UserInputError, match=r"interrupted run .* pass --resume"):
        run_campaign(c, out, workers=0, report=False)
    resumed = run_campaign(c, out, workers=0, resume=True, report=False)
    assert resumed == full and _rows(out) == _rows(tmp_path / "full")
    assert not stage.exists() and not lock_path(out).exists()


def test_corrupt_part_files_are_named_discarded_and_run_again(tmp_path):
    c = campaign_from_toml(SMALL)
    full = run_campaign(c, tmp_path / "full", workers=0, report=False)
    out = tmp_path / "o"

    def interrupt(state):
        if state.done >= 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(c, out, workers=0, report=False, progress=interrupt)
    parts = sorted((staging_path(out) / "parts").glob("*.parquet"))
    assert len(parts) == 3
    truncated, garbage, shifted = parts
    truncated.write_bytes(truncated.read_bytes()[:100])  # a part cut short
    garbage.write_bytes(os.urandom(4000))  # noise under a part's name
    # a readable part whose rows do not fit its name (members 0, 1 stored as 4, 5)
    rows = pq.read_table(tmp_path / "full" / "parts" / "montecarlo-pbf-0000000.parquet")
    pq.write_table(rows, shifted)
    notes: list[str] = []
    resumed = run_campaign(c, out, workers=0, resume=True, report=False, warn=notes.append)
    for part in parts:
        assert any(str(part) in n and "discarded" in n for n in notes), notes
    assert any("not a readable Parquet file" in n for n in notes)
    assert any("does not fit its name" in n for n in notes)
    assert resumed == full and _rows(out) == _rows(tmp_path / "full")


def test_time_limit_stops_a_campaign_keeping_its_members_for_resume(tmp_path):
    path = _write(tmp_path, SMALL)
    out = tmp_path / "o"
    result, _ = _cli("campaign", "run", str(path), "--out", str(out), "--workers", "0",
                     "--time-limit", "0.001")  # fmt: skip
    line = _one_line_error(result)
    assert "campaign small stopped" in line and "wall-clock limit of 0.001 s" in line
    assert "--resume" in line and str(staging_path(out)) in line
    assert not out.exists() and staging_path(out).is_dir()
    result, _ = _cli("campaign", "run", str(path), "--out", str(out), "--workers", "0",
                     "--resume")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert len(_rows(out)) == 6 and not staging_path(out).exists()


_HOLDER = """
import fcntl, json, os, socket, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT, 0o600)
fcntl.flock(fd, fcntl.LOCK_EX)
os.write(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname()}).encode())
print("holding", flush=True)
time.sleep(120)
"""


def test_a_second_campaign_on_the_same_folder_is_refused_and_a_stale_lock_taken_over(tmp_path):
    path = _write(tmp_path, SMALL.replace("samples = 6", "samples = 2"))
    out = tmp_path / "o"
    # another process writing the folder (it holds the lock as a campaign run does)
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(lock_path(out))],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "holding"
        result, _ = _cli("campaign", "run", str(path), "--out", str(out), "--workers", "0")
        line = _one_line_error(result)
        assert f"is being written by process {holder.pid}" in line and "lock" in line
        assert not out.exists() and not staging_path(out).exists()
    finally:
        holder.kill()
        holder.wait()
    # its lock file is left behind, but no process holds it: stale, taken over
    assert lock_path(out).exists()
    result, _ = _cli("campaign", "run", str(path), "--out", str(out), "--workers", "0")
    assert result.exit_code == 0, result.output
    assert "took over the stale lock" in result.stderr
    assert not lock_path(out).exists() and len(_rows(out)) == 2


def test_the_lock_is_exclusive_within_one_process_too(tmp_path):
    target = tmp_path / "o"
    with folder_lock(target):
        with pytest.raises(UserInputError, match=f"process {os.getpid()}"):
            with folder_lock(target):
                pass
    with folder_lock(target) as stale:
        assert not stale


# --------------------------------------------------------------------------- compiled runs

CREEP_TOML = case_text("paper").replace("nu = [0.0, 0.0, 0.0]", "nu = [1000.0, 0.0, 0.0]")


@pytest.mark.parametrize("backend", ["fused", "batch"])
def test_a_stuck_compiled_run_ends_with_the_run_limit_line_and_exit_2(tmp_path, backend):
    case = _write(tmp_path, CREEP_TOML, "creep.toml")
    result, seconds = _cli("simulate", "--case", str(case), "--backend", backend,
                           "--t-final", "1")  # fmt: skip
    line = _one_line_error(result)
    assert "run limit: the step size" in line and "of 1 s" in line
    assert seconds < 60


def test_the_compiled_runs_keep_the_wall_clock_limit():
    result, _ = _cli("simulate", "--case", "paper", "--backend", "fused", "--time-limit", "0.001")
    assert "raise it with --time-limit" in _one_line_error(result)
    # a 3000 s horizon: two members of 1 s finish in about a millisecond once compiled,
    # which races the 1 ms timer; 3000 s takes about 0.1 s, far beyond the limit
    with time_limit(0.001), pytest.raises(WallClockLimit, match=r"member 0 \(paper\) of 2"):
        ensemble_metrics(["paper", "paper"], "pbf", t_final=3000.0)


def test_a_stuck_member_of_a_streamed_ensemble_is_counted_and_named(tmp_path):
    creep = _write(tmp_path, CREEP_TOML.replace('name = "paper"', 'name = "creep"'), "creep.toml")
    metrics = ensemble_metrics(["paper", str(creep)], "pbf", t_final=1.0)
    assert metrics[0]["solver_success"] and np.isfinite(metrics[0]["energy"])
    stuck = metrics[1]
    assert not stuck["solver_success"] and stuck["case"] == "creep"
    assert stuck["solver_message"].startswith("run limit: the step size")
    # the same with trajectories kept: the member is named, the others are unaffected
    from ubf_verify.simulation import simulate_ensemble

    res = simulate_ensemble(["paper", str(creep)], "pbf", t_final=1.0)
    assert res.solver_message.startswith("member 1 (creep) of 2: run limit: the step size")
    assert res.trajectory(0).solver_success and res.trajectory(0).t[-1] == 1.0
    assert not res.trajectory(1).solver_success
    with pytest.raises(SolverStepLimit, match="run limit: the step size"):  # a single run
        simulate(str(creep), "pbf", backend="batch", t_final=1.0)


def test_a_campaign_counts_and_names_members_stopped_at_a_run_limit(tmp_path):
    _write(tmp_path, CREEP_TOML.replace('name = "paper"', 'name = "creep"'), "creep.toml")
    text = SMALL.replace('case = "paper"', 'case = "creep.toml"').replace("samples = 6",
                                                                          "samples = 2")
    path = _write(tmp_path, text.replace("t_final = 2.0", "t_final = 1.0"))
    result, _ = _cli("campaign", "run", str(path), "--out", str(tmp_path / "o"), "--workers", "0",
                     "--json")  # fmt: skip
    assert result.exit_code == 0, result.output
    (s,) = json.loads(result.stdout)
    assert s["solver_failures"] == 2 and s.get("certificate") is None
    named = s["solver_failed_members"]
    assert [(m["phase"], m["member"]) for m in named] == [("montecarlo", 0), ("montecarlo", 1)]
    assert all(m["message"].startswith("run limit: the step size") for m in named)


def _decay(t, y, p, out):
    out[0] = -p[0] * y[0]


@pytest.mark.parametrize("method", ["Adams", "RK45"])
def test_the_compiled_integrators_stop_at_the_deadline_while_running(method):
    from ubf_verify import ode

    rhs = ode.compile_rhs(_decay)
    args = dict(rtol=1e-6, atol=1e-9, max_step=1e-3, max_steps=10**9, method=method)
    past = ode.solve(rhs, (0.0, 1e6), [1.0], [1.0], deadline=time.monotonic() - 1.0, **args)
    assert past.status == -6 and past.n_accepted == 0 and not past.success
    started = time.perf_counter()  # a billion steps ahead: only the timer can stop it
    r = ode.solve(rhs, (0.0, 1e6), [1.0], [1.0], deadline=time.monotonic() + 0.3, **args)
    assert r.status == -6 and 0 < r.n_accepted and 0.0 < r.t_reached < 1e6
    assert time.perf_counter() - started < 5.0
    e = ode.solve_ensemble(rhs, (0.0, 1e6), [1.0], [[1.0], [2.0]],
                           deadline=time.monotonic() + 0.3, **args)  # fmt: skip
    assert list(e.status) == [-6, -6]
