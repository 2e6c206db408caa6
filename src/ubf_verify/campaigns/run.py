"""Running a campaign end to end: tasks, streaming storage, resume, summary and report."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write, write_json
from .backend import method_label, resolve_method
from .execution import (
    DEFAULT_CONNECT_TIMEOUT,
    Executor,
    SchedulerSecurity,
    Task,
    _base_case,
    choose_workers,
    tasks_for,
)
from .falsification import (
    add_common_target,
    differential_evolution_search,
    search_comment,
    search_summary,
)
from .folder import folder_lock, staging_path, swap_in, target_path
from .robustness import TAU_CHANNELS
from .sampling import member_case, random_points
from .spec import Campaign, load_campaign, population_size
from .statistics import certificate_statement, clopper_pearson
from .storage import (
    check_stage,
    discard_part,
    part_path,
    prepare_stage,
    read_parts,
    write_part,
    write_results,
)

__all__ = ["ProgressState", "run_campaign", "summarize", "total_members"]


@dataclass
class ProgressState:
    """What a progress display shows: members done of total, violations, worst ``rho``."""

    total: int
    done: int = 0
    violations: int = 0
    worst_rho: float | None = None
    phase: str = ""

    def add(self, rows: Sequence[dict[str, Any]]) -> None:
        self.done += len(rows)
        for r in rows:
            self.violations += bool(r["violated"])
            if self.worst_rho is None or r["rho"] < self.worst_rho:
                self.worst_rho = float(r["rho"])


ProgressCallback = Callable[[ProgressState], None]


def total_members(c: Campaign) -> int:
    """Simulations a campaign runs: samples, or twice the budget (optimiser and baseline),
    per method."""
    per_method = c.samples if c.mode == "montecarlo" else 2 * c.budget
    return per_method * len(c.methods)


class _Runner:
    def __init__(self, campaign: Campaign, out: Path, executor: Executor,
                 on_disk: dict, progress: ProgressCallback | None,
                 warn: Callable[[str], None],
                 limits: tuple[float, float] | None) -> None:  # fmt: skip
        self.c = campaign
        self.out = out
        self.executor = executor
        self.on_disk = on_disk
        self.rows: dict[tuple[str, str, int], dict[str, Any]] = {}
        self.progress = progress
        self.warn = warn
        self.limits = limits  # (time.monotonic() deadline, seconds) of the whole run
        self.state = ProgressState(total=total_members(campaign))

    def _tick(self) -> None:
        if self.progress is not None:
            self.progress(self.state)

    def phase(self, method: str, phase: str, members: Sequence[int], points: np.ndarray):
        """Rows of ``members`` (simulated now, or read from disk), in member order."""
        c = self.c

        def make(idx: tuple[int, ...], pts: np.ndarray) -> Task:
            return Task(c.name, c.case_toml, c.uncertainty, method, phase, idx, pts, c.dt)

        epoch_deadline = None
        if self.limits is not None:  # the workers' clock: seconds since the epoch
            epoch_deadline = time.time() + (self.limits[0] - time.monotonic())

        self.state.phase = f"{phase} {method}"
        todo = []
        for task in tasks_for(make, members, points, c.task_size):
            keys = [(phase, method, m) for m in task.members]
            if all(k in self.on_disk for k in keys):
                stored = [self.on_disk[k] for k in keys]
                names = [f"u_{d.name}" for d in c.dimensions]
                got = np.array([[r[n] for n in names] for r in stored])
                if got.shape != task.points.shape or not np.array_equal(got, task.points):
                    path = discard_part(self.out, phase, method_label(method), task.first)
                    self.warn(f"discarded part {path} (its members were drawn at other points "
                              "than this campaign draws); its members run again")  # fmt: skip
                    todo.append(task)
                    continue
                for k, r in zip(keys, stored, strict=True):
                    self.rows[k] = r
                self.state.add(stored)
            else:
                todo.append(task)
        self._tick()
        seconds = 0.0 if self.limits is None else self.limits[1]
        todo = [replace(t, deadline=epoch_deadline, time_limit=seconds) for t in todo]
        for task, rows in self.executor.run(todo, deadline=self.limits):
            write_part(part_path(self.out, phase, method_label(method), task.first), rows)
            for r in rows:
                self.rows[(phase, method, r["member"])] = r
            self.state.add(rows)
            self._tick()
        return [self.rows[(phase, method, int(m))] for m in members]


def run_campaign(
    campaign: str | Path | Campaign,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    progress: ProgressCallback | None = None,
    connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
    report: bool = True,
    time_limit: float | None = None,
    security: SchedulerSecurity | None = None,
    warn: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run a campaign and write its folder (see :mod:`.storage` and :mod:`.folder`).

    The folder is written as ``<out>.staging`` and renamed to ``out`` once complete, under
    the lock ``<out>.lock``: a run that stops early leaves ``out`` as it was.

    Parameters
    ----------
    campaign : str, path or Campaign
        Built-in name, campaign file or a loaded campaign.
    out : path
        Campaign folder.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://`` or ``tls://``); default an
        embedded LocalCluster, authenticated with TLS credentials of this run.
    workers : int, optional
        Worker processes of the embedded cluster (at most :func:`~.execution.max_workers`;
        0: in this process, without Dask). Default: in process for a campaign smaller than
        :data:`~.execution.CLUSTER_PAYS_FROM` simulated seconds, else one per core
        (:func:`~.execution.choose_workers`; the report says which and why).
    resume : bool
        Continue the campaign: the interrupted run in ``<out>.staging``, or the finished
        one in ``out``, simulating only the members not on disk.
    progress : callable, optional
        Called with a :class:`ProgressState` whenever members finish.
    connect_timeout : float
        Seconds to wait for ``scheduler``.
    report : bool
        Write ``report.md``, ``report.html`` and the figures.
    time_limit : float, optional
        Wall-clock limit of the run [s]; default the enclosing
        :func:`~ubf_verify.simulation.time_limit`, if any. Past it the run ends with
        :class:`~ubf_verify.simulation.WallClockLimit`, its finished members kept in the
        staging folder for ``resume``.
    security : SchedulerSecurity, optional
        TLS credentials for ``scheduler``.
    warn : callable, optional
        Called with one line per notice (a discarded part file, a stale lock taken over).

    Returns
    -------
    list of dict
        The summary (also ``summary.json``): one object per method.
    """
    from ..simulation.events import deadline as enclosing_deadline
    from ..simulation.events import time_limit as limit_runs
    from ..simulation.settings import WallClockLimit

    c = load_campaign(campaign)
    target = target_path(out)
    stage = staging_path(target)
    note = warn if warn is not None else (lambda message: None)
    manifest = {"name": c.name, "mode": c.mode, "fingerprint": c.fingerprint(),
                "methods": list(c.methods), "seed": c.seed}  # fmt: skip
    if c.sizing:
        manifest["sizing"] = dict(c.sizing)
    workers, why = choose_workers(total_members(c), c.case.t_final, scheduler, workers)
    executor = Executor(scheduler, workers, connect_timeout, security)  # checks, starts nothing
    with folder_lock(target) as stale, limit_runs(time_limit):
        if stale:
            note(f"took over the stale lock of a campaign run that ended without releasing it "
                 f"({target.name}.lock)")  # fmt: skip
        how = check_stage(target, stage, manifest, resume)
        limits = enclosing_deadline()
        runner = None
        try:
            with executor:
                prepare_stage(target, stage, manifest, c.text, how)
                methods = {m: method_label(m) for m in c.methods}
                on_disk = read_parts(stage, methods, note) if how != "new" else {}
                runner = _Runner(c, stage, executor, on_disk, progress, note, limits)
                traces = _run_methods(c, runner)
                executor_note = executor.description + (f"; {why}" if why else "")
            write_results(stage, runner.rows.values())
            summary = summarize(c, traces)
            for entry in summary:  # (how it ran is in the report: results do not depend on it)
                entry["sizing"] = dict(c.sizing)
            for method in c.methods:
                every = [r for v in traces[method].values() for r in v]
                _write_worst_case(c, stage, method, _worst(every))
            write_json(stage / "summary.json", summary)
            if report:
                from .report import write_report

                write_report(c, stage, summary, traces, executor_note)
            swap_in(stage, target)
        except WallClockLimit as exc:
            done = "" if runner is None else (
                f" with {runner.state.done} of {runner.state.total} members done")
            raise WallClockLimit(
                f"campaign {c.name} stopped{done}: {exc}; the finished members are kept in "
                f"{stage}: continue with --resume"
            ) from None
    return summary


def _run_methods(c: Campaign, runner: _Runner) -> dict[str, dict[str, list[dict]]]:
    """Every phase of every method of the campaign; the rows by method and phase."""
    n_dims = len(c.dimensions)
    traces: dict[str, dict[str, list[dict]]] = {}
    for method in c.methods:
        if c.mode == "montecarlo":
            members = range(c.samples)
            rows = runner.phase(
                method, "montecarlo", members,
                random_points(c.seed, "montecarlo", members, n_dims),
            )  # fmt: skip
            traces[method] = {"montecarlo": rows}
            continue
        members = range(c.budget)
        baseline = runner.phase(method, "random", members,
                                random_points(c.seed, "random", members, n_dims))  # fmt: skip
        found: list[dict] = []

        def evaluate(first: int, pts: np.ndarray, method=method, found=found) -> np.ndarray:
            rows = runner.phase(method, "optimizer", range(first, first + len(pts)), pts)
            found.extend(rows)
            return np.array([r["rho"] for r in rows])

        differential_evolution_search(c, method, evaluate)
        traces[method] = {"random": baseline, "optimizer": found}
    return traces


def _worst(rows: list[dict]) -> dict:
    return min(rows, key=lambda r: (r["rho"], r["phase"], r["member"]))


def saturation_summary(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Actuator saturation over ``rows`` (``None`` for a case without actuator limits).

    ``runs_saturated``: runs with the command beyond a limit at one output sample or more;
    ``max_fraction``: per channel ``tau_u, tau_v, tau_r``, the largest share of samples.
    Saturation shorter than the sample spacing ``dt`` does not show (see the README).
    """
    keys = [f"saturated_fraction_{ch}" for ch in TAU_CHANNELS]
    rows = [r for r in rows if r.get(keys[0]) is not None]
    if not rows:
        return None
    return {
        "runs": len(rows),
        "runs_saturated": sum(any(r[k] > 0.0 for k in keys) for r in rows),
        "max_fraction": [max(r[k] for r in rows) for k in keys],
    }


#: Failed members named in the summary (all are counted in ``solver_failures``).
NAMED_FAILURES = 20


def failed_members(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The members whose run stopped early (a run limit, a solver failure), at most
    :data:`NAMED_FAILURES` of them: ``phase``, ``member`` and the one-line reason."""
    failed = sorted((r for r in rows if not r["solver_success"]),
                    key=lambda r: (r["phase"], r["member"]))  # fmt: skip
    return [{"phase": r["phase"], "member": int(r["member"]), "message": r.get("solver_message")}
            for r in failed[:NAMED_FAILURES]]  # fmt: skip


def worst_at_start(t_worst: float, dt: float) -> bool:
    """Whether the worst sample is the first one (``t = 0``): the initial state decided it."""
    return float(t_worst) < 0.5 * float(dt)


def _notes(entry: dict[str, Any]) -> list[str]:
    """Plain-language cautions on a summary entry (printed and in the report)."""
    notes = []
    if entry["worst_at_start"]:
        notes.append(
            "the worst rho sits at t = 0: it is the margin of the initial state, which no "
            "disturbance or gain in the set can change, so this campaign does not test the "
            "closed loop; draw the initial states inside the set (initial = \"inside\") or "
            "start from a state with more margin"
        )
    if entry.get("search_comment"):
        notes.append(entry["search_comment"])
    return notes


def summarize(c: Campaign, traces: dict[str, dict[str, list[dict]]]) -> list[dict[str, Any]]:
    """The summary objects, one per method (the content of ``summary.json``)."""
    out = []
    names = [d.name for d in c.dimensions]
    for method in c.methods:
        phases = traces[method]
        stats_rows = phases["montecarlo"] if c.mode == "montecarlo" else phases["random"]
        every = [r for rows in phases.values() for r in rows]
        worst = _worst(every)
        runs = len(stats_rows)
        violations = sum(bool(r["violated"]) for r in stats_rows)
        failures = sum(not r["solver_success"] for r in stats_rows)
        lo, hi = clopper_pearson(violations, runs)
        choice = resolve_method(method)
        label = method_label(method)
        entry: dict[str, Any] = {
            "method": method,
            "controller": choice.method.name,
            "observer": choice.observer,
            "mode": c.mode,
            "campaign": c.name,
            "case": c.case.name,
            "seed": c.seed,
            "t_final": c.case.t_final,
            "dt": c.dt,
            "runs": runs,
            "violations": violations,
            "violation_rate": violations / runs,
            "interval": [lo, hi],
            "confidence": 0.95,
            "solver_failures": failures,
            "worst_rho": worst["rho"],
            "worst_time": worst["worst_time"],
            "worst_axis": worst["worst_axis"],
            "worst_violated": worst["violated"],
            "worst_phase": worst["phase"],
            "worst_member": worst["member"],
            "worst_point": {n: worst[n] for n in names},
            "worst_case_file": f"worst-{label}.toml",
            "reproduce": (
                f"ubf-verify simulate --case worst-{label}.toml --method {method} "
                f"--dt {c.dt!r} --json"
            ),
        }
        entry["solver_failed_members"] = failed_members(every)
        entry["saturation"] = saturation_summary(stats_rows)
        if c.mode == "montecarlo":
            entry["statistics_of"] = "independent uniform draws of the uncertainty set"
            if c.epsilon is not None:
                entry["epsilon"], entry["delta"] = c.epsilon, c.delta
                if violations == 0 and failures == 0:
                    entry["certificate"] = certificate_statement(runs, c.epsilon, c.delta)
                else:
                    entry["certificate"] = None
        else:
            entry["statistics_of"] = (
                "the random-sampling baseline (independent uniform draws); the optimiser's "
                "points are not independent"
            )
            opt, base = phases["optimizer"], phases["random"]
            entry["optimizer"] = {"name": c.optimizer, "popsize": c.popsize,
                                  **search_summary([r["rho"] for r in opt],
                                                   [r["violated"] for r in opt])}  # fmt: skip
            entry["baseline"] = search_summary(
                [r["rho"] for r in base], [r["violated"] for r in base]
            )
            add_common_target(entry["optimizer"], entry["baseline"],
                              [r["rho"] for r in opt], [r["rho"] for r in base])  # fmt: skip
            entry["budget"] = c.budget
            entry["search_comment"] = search_comment(
                entry["optimizer"], entry["baseline"], population_size(c.popsize, len(names)),
                [r["rho"] for r in opt], [r["rho"] for r in base],
            )
        entry["worst_at_start"] = worst_at_start(worst["worst_time"], c.dt)
        entry["notes"] = _notes(entry)
        out.append(entry)
    return out


def _write_worst_case(c: Campaign, out: Path, method: str, row: dict[str, Any]) -> Path:
    """``worst-<method>.toml``: the case of the worst member, ready for ``simulate``."""
    u = np.array([row[f"u_{d.name}"] for d in c.dimensions])
    label = method_label(method)
    name = f"{c.name}-worst-{label}"
    case = member_case(_base_case(c.case_toml), c.uncertainty, u, name)
    case = case.replace(
        title=f"Worst case of campaign {c.name} for {method}",
        description=(
            f"{row['phase']} member {row['member']}: rho = {row['rho']!r} at t = "
            f"{row['worst_time']:.6g} s on axis {row['worst_axis']}"
        ),
    )
    text = case.to_toml()
    return atomic_write(out / f"worst-{label}.toml", lambda fh: fh.write(text))
