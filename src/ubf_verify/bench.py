"""Performance measurements of the simulators, against a hand-fused SciPy baseline.

The baseline (:class:`BaselineLoop`) is the closed loop of the paper written
straight from its formulas with plain numpy on 3-vectors (Eqs. (1), (2), (4)-(8),
(17), (24), (25), (28), (39)-(40), Remark 3), calling none of the package's
kernels, and integrated by :func:`scipy.integrate.solve_ivp` with the case's
method and tolerances. Every timing is the integration wall time, the median of
alternating repeats in one process.

Rows of :func:`run_bench`:

``interconnect``  :func:`ubf_verify.simulate` with ``backend="reference"`` / baseline
``fast``          :func:`ubf_verify.simulate` with ``backend="fused"`` (compiled) / baseline
``call``          one whole call ``simulate(CASE, "pbf", backend="fused")`` by case name, from
                  the name to the finished trajectory (case loading, settings, integration,
                  samples), repeated in one process after a warm-up / baseline
``ensemble_*``    streamed :func:`~ubf_verify.simulation.ensemble_metrics` of N members, on one
                  worker and on all / N serial baseline runs (throughput)
``memory``        peak memory of an ensemble of N members, metrics streamed (child process)
``cold_start``    first compiled run with empty compile caches / with warm ones (children)
``reproduce``     ``ubf-verify reproduce`` wall time / the 10 s target (child process)
``compare``       ``ubf-verify compare`` on the built-in matrix, split by stage
``campaign``      a Monte Carlo campaign in process (members built, simulated, stored) /
                  the same member groups given to :func:`ubf_verify.simulation.ensemble_metrics`
``certify``       ``ubf-verify certify --case CASE --method pbf`` (child process) / the 60 s
                  target, with a hand-fused baseline run after each to record the machine's speed
``certify_tau``   the same with ``tau_max = (60, 60, 8)`` / the 120 s target
"""

from __future__ import annotations

import json
import math
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.integrate
import tomli_w

from .case import Case, load_case

__all__ = ["ROW_GROUPS", "BenchOptions", "BaselineLoop", "run_baseline", "run_bench",
           "state_difference"]

Progress = Callable[[str], None]


@dataclass(frozen=True)
class BenchOptions:
    """What :func:`run_bench` measures.

    Attributes
    ----------
    case : str
        Case name or file.
    repeats : int
        Alternating repeats per timing (medians are reported).
    t_final : float
        Horizon [s].
    n_batch : int
        Members of the timed batch.
    n_serial : int
        Members of that batch also run serially (the serial time is scaled to ``n_batch``).
    n_memory : int
        Members of the batch whose peak memory is measured.
    compare_t_final : float or None
        Horizon of the compare run [s] (``None``: the cases' own).
    compare_checks : bool
        Run the claim checks within the compare run.
    seed : int
        Seed of the initial states.
    quick : bool
        A smoke run (``bench --quick``): the rows say where their targets, set for a full
        run, cannot be met.
    """

    case: str = "paper"
    repeats: int = 5
    t_final: float = 300.0
    n_batch: int = 1024
    n_serial: int = 16
    n_memory: int = 4096
    compare_t_final: float | None = None
    compare_checks: bool = True
    seed: int = 0
    quick: bool = False


# --------------------------------------------------------------------------------------
# Baseline: the paper's formulas, plain numpy, no package kernels


class BaselineLoop:
    """Hand-fused closed loop from the formulas of the paper (plain numpy, 3-vectors).

    Parameters
    ----------
    case : Case
        Signals, gains and vessel coefficients.
    method : {"pbf", "tbf", "quadratic"}
        Universal barrier with ``n`` and ``Hbar1`` (Eq. (17), (28)), traditional
        barrier with ``Hbar1`` (Eqs. (39)-(40)) or plain backstepping.
    observer : bool
        Observer of Eq. (24) in the loop (state ``x2_hat``).
    """

    def __init__(self, case: Case, method: str, observer: bool) -> None:
        v = case.vessel
        self.case = case
        self.method = method
        self.observer = observer
        self.v = v
        self.M = np.array(
            [
                [v.m - v.X_udot, 0.0, 0.0],
                [0.0, v.m - v.Y_vdot, v.m * v.xg - v.Y_rdot],
                [0.0, v.m * v.xg - v.N_vdot, v.Iz - v.N_rdot],
            ]
        )
        self.M_inv = np.linalg.inv(self.M)
        g = case.gains
        self.H1, self.H2 = np.asarray(g.H1, float), np.asarray(g.H2, float)
        self.kappa1, self.beta = float(g.kappa1), float(g.beta)
        self.nfev = 0

    def _cd(self, nu: np.ndarray) -> np.ndarray:
        """``(C(nu) + D(nu)) nu``, section 1."""
        v, M = self.v, self.M
        u, w, r = nu
        c13 = -M[1, 1] * w - M[1, 2] * r
        c23 = M[0, 0] * u
        C = np.array([[0.0, 0.0, c13], [0.0, 0.0, c23], [-c13, -c23, 0.0]])
        D = np.array(
            [
                [-v.X_u - v.X_uu * abs(u) - v.X_uuu * u * u, 0.0, 0.0],
                [0.0, -v.Y_v - v.Y_vv * abs(w) - v.Y_rv * abs(r),
                 -v.Y_r - v.Y_vr * abs(w) - v.Y_rr * abs(r)],
                [0.0, -v.N_v - v.N_vv * abs(w) - v.N_rv * abs(r),
                 -v.N_r - v.N_vr * abs(w) - v.N_rr * abs(r)],
            ]
        )  # fmt: skip
        return (C + D) @ nu

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        """``d[eta, nu, x2_hat]/dt`` at ``t`` [s]."""
        self.nfev += 1
        c = self.case
        ref, lo, up = c.reference.jet(t), c.lower.jet(t), c.upper.jet(t)
        dist = c.disturbance_value(t)
        eta, nu = x[0:3], x[3:6]
        cs, sn, r = math.cos(eta[2]), math.sin(eta[2]), nu[2]
        R = np.array([[cs, -sn, 0.0], [sn, cs, 0.0], [0.0, 0.0, 1.0]])
        Rd = r * np.array([[-sn, -cs, 0.0], [cs, -sn, 0.0], [0.0, 0.0, 0.0]])
        z1 = eta - ref[0]
        z1d = R @ nu - ref[1]
        P = z1 > 0
        k, kd, kdd = (np.where(P, up[j], lo[j]) for j in range(3))
        with np.errstate(divide="ignore", invalid="ignore"):
            E = np.where(np.isfinite(k), z1 / k, 0.0)
            if self.method == "quadratic":
                Hb = Hbd = np.zeros(3)
            else:
                a, b = lo[1] / lo[0], up[1] / up[0]
                ad, bd = lo[2] / lo[0] - a * a, up[2] / up[0] - b * b
                Hb = np.sqrt(a * a + b * b + self.beta)
                Hbd = np.where(Hb > 0, (a * ad + b * bd) / Hb, 0.0)
            w = E * E
            n = nd = np.zeros(3)
            if self.method == "pbf":
                L = -np.log1p(-w)
                small = np.abs(E) < 0.1
                g = np.where(
                    small,
                    -(E**3 / 2 + E**5 / 6 + E**7 / 12 + E**9 / 20 + E**11 / 30),
                    (1 - w) * L / E - E,
                )
                gp = np.where(
                    small,
                    -(3 * w / 2 + 5 * w**2 / 6 + 7 * w**3 / 12 + 9 * w**4 / 20 + 11 * w**5 / 30),
                    1 - (1 + w) * L / w,
                )
                Ed = np.where(np.isfinite(k), (z1d - E * kd) / k, 0.0)
                n = kd * g
                nd = kd * gp * Ed + kdd * g
                Ups = z1 / (1 - w)
            elif self.method == "tbf":
                Ups = np.where(np.isfinite(k), E / (k * (1 - w)), 0.0)
            else:
                Ups = z1
        wv = ref[1] - (self.H1 + Hb) * z1 - n
        wvd = ref[2] - (self.H1 + Hb) * z1d - Hbd * z1 - nd
        alpha = R.T @ wv
        alpha_dot = Rd.T @ wv + R.T @ wvd
        cd = self._cd(nu)
        d_hat = self.kappa1 * (nu - x[6:9]) if self.observer else np.zeros(3)
        tau = self.M @ alpha_dot + cd - d_hat - self.H2 * (nu - alpha) - R.T @ Ups
        parts = [R @ nu, self.M_inv @ (tau + dist - cd)]
        if self.observer:
            parts.append(self.M_inv @ (tau + d_hat - cd))
        return np.concatenate(parts)


def run_baseline(
    case: Case, method: str, observer: bool, t_final: float, dt: float = 0.05
) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Integrate :class:`BaselineLoop` with the case's solver settings.

    Returns
    -------
    t : ndarray, shape (T,)
        Sample times [s].
    x : ndarray, shape (T, 9 or 6)
        States ``[eta, nu, x2_hat]``.
    nfev : int
        Right-hand-side evaluations.
    wall : float
        Integration wall time [s].
    """
    loop = BaselineLoop(case, method, observer)
    n_out = int(round(t_final / dt))
    T = np.linspace(0.0, t_final, n_out + 1)
    x0 = np.concatenate([case.eta0, case.nu0] + ([np.zeros(3)] if observer else []))
    s = case.solver
    started = time.perf_counter()
    sol = scipy.integrate.solve_ivp(
        loop.rhs, (0.0, t_final), x0, method=s.method, t_eval=T,
        rtol=s.rtol, atol=s.atol, max_step=s.max_step,
    )  # fmt: skip
    wall = time.perf_counter() - started
    return sol.t, sol.y.T, loop.nfev, wall


def state_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference of two state histories, relative per component.

    ``max_j max_t |a_j - b_j| / max_t |b_j|`` over the samples both share.
    """
    n = min(len(a), len(b))
    a, b = np.asarray(a)[:n], np.asarray(b)[:n]
    scale = np.maximum(np.max(np.abs(b), axis=0), 1e-300)
    return float(np.max(np.max(np.abs(a - b), axis=0) / scale))


def _states(traj) -> np.ndarray:
    parts = [traj.eta, traj.nu] + ([traj.x2_hat] if traj.x2_hat is not None else [])
    return np.hstack(parts)


def metric_difference(a: dict[str, Any], b: dict[str, Any]) -> float:
    """Largest relative difference ``|a - b| / max(|a|, |b|)`` of the numeric metrics.

    Wall times and solver descriptions are skipped; ``None`` must match ``None``.
    """
    worst = 0.0
    for key, va in a.items():
        if key in ("wall_time_s", "solver", "solver_message"):
            continue
        vb = b[key]
        pairs = zip(va, vb, strict=True) if isinstance(va, list) else [(va, vb)]
        for x, y in pairs:
            if x is None or y is None or isinstance(x, (bool, str)):
                if x != y:
                    return math.inf
                continue
            scale = max(abs(x), abs(y))
            if scale > 0:
                worst = max(worst, abs(x - y) / scale)
    return worst


# --------------------------------------------------------------------------------------
# Rows


@dataclass
class BenchRow:
    """One line of the table: a ratio, its parts and a note."""

    name: str
    numerator: str
    denominator: str
    ratio: float | None
    times: dict[str, float]
    difference: float | None = None
    difference_label: str = ""
    note: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "measurement": self.numerator, "against": self.denominator,
            "numerator": self.numerator, "denominator": self.denominator,
            "ratio": self.ratio, "times_s": self.times, "difference": self.difference,
            "difference_label": self.difference_label, "note": self.note, **self.extra,
        }  # fmt: skip


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


def _single_rows(case: Case, opts: BenchOptions, tick: Progress) -> list[BenchRow]:
    from .simulation import simulate

    walls: dict[str, list[float]] = {"baseline": [], "interconnect": [], "fast": [], "call": []}
    around: list[float] = []
    nfev: dict[str, int] = {}
    diffs = {"interconnect": 0.0, "fast": 0.0}
    order = ["baseline", "interconnect", "fast", "call"]
    simulate(opts.case, "pbf", backend="fused", t_final=opts.t_final)  # compiles, loads caches
    for rep in range(opts.repeats):
        for name in order[rep % 4 :] + order[: rep % 4]:
            if name == "call":
                started = time.perf_counter()
                tr = simulate(opts.case, "pbf", backend="fused", t_final=opts.t_final)
                wall = time.perf_counter() - started
                around.append(wall - tr.wall_time_s)
            elif name == "baseline":
                _, xb, nfev["baseline"], wall = run_baseline(case, "pbf", True, opts.t_final)
                base = xb
            elif name == "interconnect":
                tr = simulate(case, "pbf", backend="reference", t_final=opts.t_final)
                wall, ref_states = tr.wall_time_s, _states(tr)
            else:
                tr = simulate(case, "pbf", backend="fused", t_final=opts.t_final)
                wall, fast_states = tr.wall_time_s, _states(tr)
                nfev["fast"] = int(tr.extra["nfev"])
                integrator = tr.settings.solver.method
            walls[name].append(wall)
            tick(f"{name} run {rep + 1}/{opts.repeats}")
        diffs["interconnect"] = max(diffs["interconnect"], state_difference(ref_states, base))
        diffs["fast"] = max(diffs["fast"], state_difference(fast_states, base))
    med = {k: _median(v) for k, v in walls.items()}
    rows = []
    labels = (
        ("interconnect", "python-control model (reference backend)"),
        ("fast", "compiled single run (fused backend)"),
    )
    for name, label in labels:
        rows.append(
            BenchRow(
                name=name, numerator=label, denominator="hand-fused solve_ivp baseline",
                ratio=med[name] / med["baseline"],
                times={name: med[name], "baseline": med["baseline"]},
                difference=diffs[name], difference_label="largest state difference (relative)",
                note=f"RHS evaluations: baseline {nfev['baseline']} ({case.solver.method})"
                + (f", fast {nfev['fast']} (compiled {integrator})" if name == "fast" else ""),
                extra={"nfev": dict(nfev)}
                | ({"integrator": integrator} if name == "fast" else {}),
            )
        )  # fmt: skip
    rows.append(
        BenchRow(
            name="call", numerator=f"one simulate({opts.case!r}, 'pbf', backend='fused') call",
            denominator="hand-fused solve_ivp baseline", ratio=med["call"] / med["baseline"],
            times={"call": med["call"], "baseline": med["baseline"]},
            note=f"end to end {med['call'] * 1e3:.1f} ms, of which "
            f"{_median(around) * 1e3:.1f} ms around the integration (case by name, settings, "
            "samples)",
            extra={"around_s": _median(around)},
        )
    )  # fmt: skip
    return rows


def _ensemble_rows(case: Case, opts: BenchOptions, tick: Progress) -> list[BenchRow]:
    """Ensemble throughput (streamed metrics), one worker and all, against serial baseline runs."""
    import numba

    from .simulation import ensemble_metrics, initial_states_inside, simulate

    n = opts.n_batch
    eta0, nu0 = initial_states_inside(case, n, opts.seed)
    n_serial = max(1, min(opts.n_serial, n))
    members = [case.replace(eta0=eta0[i], nu0=nu0[i]) for i in range(n_serial)]
    ensemble_metrics(case, "pbf", eta0=eta0[:2], nu0=nu0[:2], t_final=min(opts.t_final, 1.0))
    cores = numba.config.NUMBA_NUM_THREADS
    walls: dict[str, list[float]] = {"one": [], "all": [], "serial": []}
    streamed: list[dict] = []
    order = ["serial", "one", "all"]
    for rep in range(opts.repeats):
        for job in order[rep % 3 :] + order[: rep % 3]:
            if job == "serial":
                total = 0.0
                for m in members:
                    total += run_baseline(m, "pbf", True, opts.t_final)[3]
                walls["serial"].append(total / n_serial)
            else:
                started = time.perf_counter()
                streamed = ensemble_metrics(
                    case, "pbf", eta0=eta0, nu0=nu0, t_final=opts.t_final,
                    workers=1 if job == "one" else None,
                )  # fmt: skip
                walls[job].append(time.perf_counter() - started)
            tick(f"ensemble {job} run {rep + 1}/{opts.repeats}")
    worst = 0.0
    nfev = []
    for i, m in enumerate(members):
        tr = simulate(m, "pbf", backend="fused", t_final=opts.t_final)
        nfev.append(int(tr.extra["nfev"]))
        worst = max(worst, metric_difference(streamed[i], tr.metrics()))
    integrator = streamed[0]["solver"]["method"]
    serial = _median(walls["serial"]) * n
    rows = []
    for job, workers in (("one", 1), ("all", cores)):
        t = _median(walls[job])
        rows.append(
            BenchRow(
                name=f"ensemble_{job}", numerator=f"ensemble N = {n}, {workers} worker(s)",
                denominator=f"{n} serial hand-fused baseline runs", ratio=serial / t,
                times={"ensemble": t, "serial_scaled": serial},
                difference=worst,
                difference_label="largest metric difference, streamed vs stored (relative)",
                note=(
                    f"throughput ratio; each member integrated with its own steps (compiled "
                    f"{integrator}, {np.mean(nfev):.0f} RHS evaluations per member), metrics "
                    f"streamed; serial baseline ({case.solver.method}) measured on "
                    f"{n_serial} members and scaled to {n}"
                ),
                extra={"integrator": integrator, "nfev_per_member": float(np.mean(nfev))},
            )
        )  # fmt: skip
    return rows


def memory_probe(case: str, n: int, t_final: float, seed: int) -> dict[str, float]:
    """Peak memory of one ensemble of ``n`` members, metrics streamed (run in a fresh process).

    Returns
    -------
    dict
        ``tracemalloc_peak_mb`` (peak of traced allocations, numpy's included),
        ``maxrss_delta_mb`` (growth of the process's peak resident set), ``maxrss_mb``
        (the process's peak resident set) and ``wall_s``.
    """
    import tracemalloc

    from .simulation import ensemble_metrics, initial_states_inside

    c = load_case(case)
    eta0, nu0 = initial_states_inside(c, n, seed)
    ensemble_metrics(c, "pbf", eta0=eta0[:2], nu0=nu0[:2], t_final=min(1.0, t_final))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    started = time.perf_counter()
    ensemble_metrics(c, "pbf", eta0=eta0, nu0=nu0, t_final=t_final)
    wall = time.perf_counter() - started
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "tracemalloc_peak_mb": peak / 2**20,
        "maxrss_delta_mb": (rss1 - rss0) / 1024.0,  # ru_maxrss is in KiB on Linux
        "maxrss_mb": rss1 / 1024.0,
        "wall_s": wall,
    }


def cold_start_probe(case: str, t_final: float) -> dict[str, float]:
    """Seconds to import and run the first compiled single run in this process.

    Run it in a fresh process; with an empty ``NUMBA_CACHE_DIR`` and ``UBF_VERIFY_CACHE``
    (the kernel and derivation caches) it includes compiling the integrator and the case's
    loop.
    """
    started = time.perf_counter()
    from .simulation import simulate

    imported = time.perf_counter()
    tr = simulate(case, "pbf", backend="fused", t_final=t_final)
    first = time.perf_counter()
    simulate(case, "pbf", backend="fused", t_final=t_final)
    second = time.perf_counter()
    return {
        "import_s": imported - started,
        "first_run_s": first - imported,
        "integration_s": float(tr.wall_time_s),
        "second_run_s": second - first,
    }


def _child(code: str, env: dict[str, str] | None = None) -> tuple[dict | None, str]:
    import os

    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False,
        env={**os.environ, **(env or {})},
    )  # fmt: skip
    if proc.returncode != 0:
        return None, proc.stderr.strip()[-300:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), ""


def _cold_start_row(opts: BenchOptions, tick: Progress) -> BenchRow:
    code = (
        "import json; from ubf_verify.bench import cold_start_probe; "
        f"print(json.dumps(cold_start_probe({opts.case!r}, {opts.t_final})))"
    )
    with tempfile.TemporaryDirectory(prefix="ubf-cold-") as tmp:
        env = {"NUMBA_CACHE_DIR": f"{tmp}/numba", "UBF_VERIFY_CACHE": f"{tmp}/cache"}
        cold, err = _child(code, env)
        tick("cold start")
        warm, err2 = _child(code, env) if cold else (None, err)
        tick("warm start")
    if cold is None or warm is None:
        return BenchRow("cold_start", "cold start", "-", None, {}, note=f"failed: {err or err2}")
    compile_s = cold["first_run_s"] - warm["first_run_s"]
    return BenchRow(
        name="cold_start", numerator="cold start: first compiled run, empty compile caches",
        denominator="first compiled run, warm caches (next process)",
        ratio=cold["first_run_s"] / warm["first_run_s"],
        times={"cold_first_run": cold["first_run_s"], "warm_first_run": warm["first_run_s"],
               "compile": compile_s, "steady_run": warm["second_run_s"]},
        note=(
            f"compilation (integrator + the case's loop) {compile_s:.1f} s, paid once per "
            f"machine and case/barrier; later processes load it in {warm['first_run_s']:.2f} s"
        ),
        extra={"cold": cold, "warm": warm},
    )  # fmt: skip


def _reproduce_once(t_final: float) -> tuple[float, subprocess.CompletedProcess]:
    """Wall seconds of one ``ubf-verify reproduce`` in a child process, and the process."""
    with tempfile.TemporaryDirectory(prefix="ubf-repro-") as tmp:
        started = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "ubf_verify", "reproduce", "--out", f"{tmp}/out",
             "--t-final", repr(t_final)],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        return time.perf_counter() - started, proc


def _reproduce_row(opts: BenchOptions, tick: Progress) -> BenchRow:
    """``ubf-verify reproduce``: one run to warm the caches, then ``repeats`` runs, each
    followed by a hand-fused baseline run in this process, so that the row also records how
    fast the machine was while it was measured."""
    case = load_case(opts.case)
    walls: list[float] = []
    baseline: list[float] = []
    for rep in range(opts.repeats + 1):
        wall, proc = _reproduce_once(opts.t_final)
        tick("reproduce" if rep == 0 else f"reproduce run {rep}/{opts.repeats}")
        if proc.returncode != 0:
            return BenchRow("reproduce", "reproduce", "-", None, {},
                            note=f"reproduce failed: {proc.stderr.strip()[-200:]}")  # fmt: skip
        if rep == 0:
            continue  # warm-up: compile caches, page cache
        walls.append(wall)
        baseline.append(run_baseline(case, "pbf", True, opts.t_final)[3])
    med, base = _median(walls), _median(baseline)
    return BenchRow(
        name="reproduce", numerator="ubf-verify reproduce (python-control model, figures)",
        denominator="10 s target", ratio=med / 10.0,
        times={"reproduce": med, "reproduce_min": min(walls), "reproduce_max": max(walls),
               "baseline": base},  # fmt: skip
        note=(
            f"median of {len(walls)} runs after a warm-up, child processes, compile caches "
            f"warm; range {min(walls):.2f}-{max(walls):.2f} s; the hand-fused baseline run "
            f"between them took {base:.3f} s (median), {med / base:.1f}x of it"
        ),
        extra={"walls_s": walls, "baseline_s": baseline, "per_baseline": med / base},
    )  # fmt: skip


def _memory_row(opts: BenchOptions, tick: Progress) -> BenchRow:
    code = (
        "import json, sys; from ubf_verify.bench import memory_probe; "
        f"print(json.dumps(memory_probe({opts.case!r}, {opts.n_memory}, {opts.t_final}, "
        f"{opts.seed})))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    tick("memory probe")
    if proc.returncode != 0:
        return BenchRow("memory", f"batch N = {opts.n_memory}", "-", None, {},
                        note=f"memory probe failed: {proc.stderr.strip()[-200:]}")  # fmt: skip
    probe = json.loads(proc.stdout.strip().splitlines()[-1])
    return BenchRow(
        name="memory", numerator=f"peak memory, ensemble N = {opts.n_memory}, metrics streamed",
        denominator="1 GB", ratio=probe["maxrss_mb"] / 1024.0,
        times={"batch": probe["wall_s"]},
        note=(
            f"peak resident set {probe['maxrss_mb']:.0f} MB of the whole process (ratio), "
            f"tracemalloc peak {probe['tracemalloc_peak_mb']:.0f} MB, growth during the run "
            f"{probe['maxrss_delta_mb']:.0f} MB, in a child process"
        ),
        extra={"memory": probe},
    )  # fmt: skip


def _compare_row(opts: BenchOptions, tick: Progress) -> BenchRow:
    try:
        from .compare import run_compare
    except ImportError:
        return BenchRow("compare", "compare", "-", None, {}, note="compare: not available")
    with tempfile.TemporaryDirectory(prefix="ubf-bench-") as out:
        started = time.perf_counter()
        try:
            res = run_compare(
                ("all",), out_dir=out, t_final=opts.compare_t_final,
                checks=opts.compare_checks, progress=tick,
            )  # fmt: skip
        except Exception as exc:  # the row reports the failure instead of ending the bench
            return BenchRow("compare", "compare", "-", None, {},
                            note=f"compare: failed ({type(exc).__name__}: {exc})")  # fmt: skip
        total = time.perf_counter() - started
    timings = {k: float(v) for k, v in res.timings.items() if k != "total"}
    split = ", ".join(f"{k} {v:.1f} s" for k, v in timings.items())
    return BenchRow(
        name="compare", numerator="ubf-verify compare (built-in matrix)",
        denominator="-", ratio=None, times={**timings, "total": total},
        note=f"{split}; total {total:.1f} s; simulator {res.simulator}"
        + ("" if opts.compare_checks else "; checks switched off"),
    )  # fmt: skip


#: ``ubf-verify certify`` rows: name, actuator limits [N, N, N m], target wall time [s].
CERTIFY_ROWS = (("certify", None, 60.0), ("certify_tau", (60.0, 60.0, 8.0), 120.0))


def _certify_once(case: str, tau_max: tuple[float, ...] | None) -> tuple[float, float, Any]:
    """Wall and CPU seconds [s] of one ``ubf-verify certify ... --json`` in a child process,
    and the child's JSON (``None`` when it failed; then the third item is its stderr)."""
    cmd = [sys.executable, "-m", "ubf_verify", "certify", "--case", case, "--method", "pbf",
           "--json"]  # fmt: skip
    if tau_max is not None:
        cmd += ["--tau-max", ",".join(f"{v:g}" for v in tau_max)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        return wall, cpu, proc.stderr.strip()[-300:]
    return wall, cpu, json.loads(proc.stdout)


def _certify_rows(opts: BenchOptions, tick: Progress) -> list[BenchRow]:
    """``ubf-verify certify --case CASE --method pbf`` without and with ``--tau-max 60,60,8``,
    each a whole command in a child process (imports, symbolic loop, certificate, the run for
    the tail maximum, the falsifier): a warm-up of each (compile and derivation caches on
    disk), then ``min(repeats, 3)`` runs of each, alternating, each round followed by a
    hand-fused baseline run in this process that records how fast the machine was meanwhile
    (the machine is shared: the load average is recorded too)."""
    import os

    case = load_case(opts.case)
    n = max(1, min(opts.repeats, 3))
    walls: dict[str, list[float]] = {name: [] for name, _, _ in CERTIFY_ROWS}
    cpus: dict[str, list[float]] = {name: [] for name, _, _ in CERTIFY_ROWS}
    baseline: list[float] = []
    verdicts: dict[str, dict[str, Any]] = {}
    load = [os.getloadavg()[0]]
    for rep in range(n + 1):
        rows = CERTIFY_ROWS if rep % 2 == 0 else CERTIFY_ROWS[::-1]
        for name, tau_max, _target in rows:
            wall, cpu, data = _certify_once(opts.case, tau_max)
            tick(f"{name} warm-up" if rep == 0 else f"{name} run {rep}/{n}")
            if not isinstance(data, dict):
                return [BenchRow(name, "certify", "-", None, {},
                                 note=f"certify failed: {data}")]  # fmt: skip
            verdicts[name] = {k: data.get(k) for k in
                              ("thm2-certified", "ultimate-bound", "saturation-region")
                              if k in data}  # fmt: skip
            if rep > 0:
                walls[name].append(wall)
                cpus[name].append(cpu)
        if rep > 0:
            baseline.append(run_baseline(case, "pbf", True, opts.t_final)[3])
        load.append(os.getloadavg()[0])
    base = _median(baseline)
    out = []
    for name, tau_max, target in CERTIFY_ROWS:
        med, cpu = _median(walls[name]), _median(cpus[name])
        flag = "" if tau_max is None else " --tau-max " + ",".join(f"{v:g}" for v in tau_max)
        out.append(BenchRow(
            name=name, numerator=f"ubf-verify certify --case {opts.case} --method pbf{flag}",
            denominator=f"{target:g} s target", ratio=med / target,
            times={name: med, "cpu": cpu, "min": min(walls[name]), "max": max(walls[name]),
                   "baseline": base},
            note=(f"median of {n} child-process runs after a warm-up, {cpu:.1f} s CPU; range "
                  f"{min(walls[name]):.1f}-{max(walls[name]):.1f} s; the hand-fused baseline "
                  f"run between them took {base:.3f} s (median), {med / base:.0f}x of it; load "
                  f"average {min(load):.1f}-{max(load):.1f} on {os.cpu_count()} cores; "
                  + ", ".join(f"{k} {v}" for k, v in verdicts[name].items())),
            extra={"walls_s": walls[name], "cpu_s": cpus[name], "baseline_s": baseline,
                   "per_baseline": med / base, "load_average": load, "tau_max": tau_max,
                   "verdicts": verdicts[name]},
        ))  # fmt: skip
    return out


def _campaign_row(opts: BenchOptions, tick: Progress) -> BenchRow:
    """Campaign throughput against the batched backend called directly on the same groups."""
    from .campaigns import campaign_from_toml, run_campaign
    from .campaigns.execution import Task, build_member, tasks_for
    from .campaigns.sampling import random_points
    from .simulation import ensemble_metrics

    n = max(4, 2 * opts.n_serial)
    text = tomli_w.dumps({
        "name": "bench", "mode": "montecarlo", "case": opts.case, "methods": ["pbf"],
        "seed": opts.seed, "t_final": opts.t_final,
        "uncertainty": {"initial": "inside", "disturbance": {"scale": [0.5, 1.5]}},
        "montecarlo": {"samples": n}, "execution": {"task_size": 8},
    })  # fmt: skip
    c = campaign_from_toml(text, source="bench")
    points = random_points(c.seed, "montecarlo", range(n), len(c.dimensions))

    def make(idx, pts):
        return Task(c.name, c.case_toml, c.uncertainty, "pbf", "montecarlo", idx, pts, c.dt)

    tasks = tasks_for(make, range(n), points, c.task_size)
    groups = [[build_member(t, k) for k in range(len(t.members))] for t in tasks]
    walls: dict[str, list[float]] = {"direct": [], "campaign": []}
    for _ in range(opts.repeats):
        started = time.perf_counter()
        for cases in groups:
            ensemble_metrics(cases, "pbf", True, t_final=c.case.t_final, dt=c.dt)
        walls["direct"].append(time.perf_counter() - started)
        tick("campaign: direct batches")
        with tempfile.TemporaryDirectory(prefix="ubf-bench-") as out:
            started = time.perf_counter()
            run_campaign(c, out + "/c", workers=0, report=False)
            walls["campaign"].append(time.perf_counter() - started)
        tick("campaign: in process")
    direct, campaign = _median(walls["direct"]), _median(walls["campaign"])
    ratio = campaign / direct
    return BenchRow(
        name="campaign", numerator=f"campaign, {n} members in process",
        denominator="ensemble_metrics on the same groups", ratio=ratio,
        times={"campaign": campaign, "direct": direct},
        note=(f"overhead {100 * (ratio - 1):.1f} % (target < 15 %"
              + (f" for a full run; a quick run of {n} members of {opts.t_final:g} s cannot meet "
                 "it: the fixed costs, files and validation, are then most of the time)"
                 if opts.quick else ")")
              + ": member cases built and validated, metrics, Parquet; throughput "
              f"{n / campaign:.2f} vs {n / direct:.2f} members/s"),
    )  # fmt: skip


#: The groups of rows of :func:`run_bench`, in order.
ROW_GROUPS = ("single", "batch", "memory", "cold", "reproduce", "compare", "campaign", "certify")


def run_bench(
    opts: BenchOptions, progress: Progress | None = None, rows: tuple[str, ...] | None = None
) -> list[BenchRow]:
    """Run the measurements and return the rows of the table.

    Parameters
    ----------
    opts : BenchOptions
        What to measure.
    progress : callable, optional
        Called with a short message after each run.
    rows : tuple of str, optional
        Subset of ``("single", "batch", "memory", "cold", "reproduce", "compare", "campaign",
        "certify")``.
    """
    tick = progress or (lambda message: None)
    rows = rows or ROW_GROUPS
    case = load_case(opts.case)
    out: list[BenchRow] = []
    if "single" in rows:
        out += _single_rows(case, opts, tick)
    if "batch" in rows:
        out += _ensemble_rows(case, opts, tick)
    if "memory" in rows:
        out.append(_memory_row(opts, tick))
    if "cold" in rows:
        out.append(_cold_start_row(opts, tick))
    if "reproduce" in rows:
        out.append(_reproduce_row(opts, tick))
    if "compare" in rows:
        out.append(_compare_row(opts, tick))
    if "campaign" in rows:
        out.append(_campaign_row(opts, tick))
    if "certify" in rows:
        out += _certify_rows(opts, tick)
    return out


def count_ticks(opts: BenchOptions) -> int:
    """Progress calls of :func:`run_bench` without the compare row's own steps."""
    reproduce = opts.repeats + 1  # a warm-up, then the counted runs
    certify = len(CERTIFY_ROWS) * (max(1, min(opts.repeats, 3)) + 1)
    return (4 * opts.repeats + 3 * opts.repeats + 1 + 2 + reproduce + 2 * min(opts.repeats, 3)
            + certify)
