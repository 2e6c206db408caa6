"""Running campaign tasks: in this process, on an embedded Dask cluster, or on a given one.

A task is a fixed group of members (consecutive member indices, at most ``task_size``)
simulated together by one batched run. Which members share a task depends on the
campaign only, never on the number of workers, so results are the same on one
worker, on many, or on an external cluster.

``Executor`` opens:

* ``workers = 0``: no Dask; tasks run one after the other in this process;
* no ``scheduler``: an embedded :class:`distributed.LocalCluster` of ``workers``
  processes (default: the number of cores, at most :func:`max_workers`; ``run_campaign``
  without ``workers`` picks ``0`` for a campaign below :data:`CLUSTER_PAYS_FROM`, see
  :func:`choose_workers`), one thread
  each, bound to 127.0.0.1, no dashboard, and authenticated: scheduler, workers and
  client talk TLS with mutual certificates made for this run only
  (:meth:`distributed.security.Security.temporary`, kept in memory), so another process
  on the machine cannot connect to the cluster and submit work (Dask's protocol
  unpickles what it receives, so an open port would run anyone's code);
* ``scheduler = "tcp://host:port"`` or ``"tls://host:port"``: a
  :class:`distributed.Client` of that cluster, with the TLS credentials of
  :class:`SchedulerSecurity` (files given, or Dask's configuration
  ``distributed.comm.tls.*``). The cluster runs whatever its clients send, so it must
  be one you trust, and its workers must import the same ``ubf_verify``. The address is
  checked first (scheme, host, port) and probed with Dask's own handshake: anything
  that is not a Dask scheduler answering within ``connect_timeout`` seconds (a web
  server, a closed port, a TLS mismatch) is a one-line error, not a hang.
"""

from __future__ import annotations

import functools
import logging
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..case import Case, case_from_toml
from ..errors import UserInputError
from ..parallel import default_processes
from .backend import run_members
from .cluster import (
    DEFAULT_CONNECT_TIMEOUT,
    WORKERS_PER_CORE,
    SchedulerSecurity,
    check_execution,
    max_workers,
    probe_scheduler,
)
from .robustness import member_row
from .sampling import member_case, point_values
from .spec import Uncertainty

__all__ = [
    "CLUSTER_PAYS_FROM",
    "DEFAULT_CONNECT_TIMEOUT",
    "Executor",
    "SchedulerSecurity",
    "Task",
    "WORKERS_PER_CORE",
    "choose_workers",
    "max_workers",
    "probe_scheduler",
    "run_task",
]


@dataclass(frozen=True)
class Task:
    """A group of members simulated together with one method.

    Attributes
    ----------
    campaign : str
        Campaign name (for member case names).
    case_toml : str
        The nominal case.
    uncertainty : Uncertainty
        The set.
    method : str
        Method id.
    phase : str
        ``"montecarlo"``, ``"random"`` or ``"optimizer"``.
    members : tuple of int
        Member indices.
    points : ndarray, shape (n, n_dims)
        Unit-cube points of the members.
    dt : float
        Output spacing [s].
    deadline : float, optional
        Wall-clock time (``time.time()``, seconds since the epoch) after which the
        members' runs end with :class:`~ubf_verify.simulation.WallClockLimit`: the
        campaign's ``--time-limit``, carried to the workers.
    time_limit : float
        That limit in seconds (for the message).
    """

    campaign: str
    case_toml: str
    uncertainty: Uncertainty
    method: str
    phase: str
    members: tuple[int, ...]
    points: np.ndarray
    dt: float
    deadline: float | None = None
    time_limit: float = 0.0

    @property
    def first(self) -> int:
        return self.members[0]


@functools.lru_cache(maxsize=8)
def _base_case(case_toml: str) -> Case:
    return case_from_toml(case_toml, source="campaign case")


def member_name(campaign: str, phase: str, member: int) -> str:
    """Case name of a member."""
    return f"{campaign}-{phase}-{member}"


def build_member(task: Task, k: int) -> Case:
    """The case of the ``k``-th member of ``task``."""
    base = _base_case(task.case_toml)
    name = member_name(task.campaign, task.phase, task.members[k])
    return member_case(base, task.uncertainty, task.points[k], name)


def run_task(task: Task) -> list[dict[str, Any]]:
    """Simulate the members of a task; one row per member (see :mod:`.storage`)."""
    import contextlib

    from ..simulation.events import deadline, deadline_at

    base = _base_case(task.case_toml)
    cases = [build_member(task, k) for k in range(len(task.members))]
    limit = contextlib.nullcontext()
    if task.deadline is not None and deadline() is None:  # on a worker: carry the limit over
        limit = deadline_at(time.monotonic() + (task.deadline - time.time()), task.time_limit)
    with limit:
        metrics, stop_at_crossing = run_members(
            cases, task.method, t_final=base.t_final, dt=task.dt
        )
    dims = task.uncertainty.dimensions()
    rows = []
    for k, member in enumerate(task.members):
        row: dict[str, Any] = {"phase": task.phase, "method": task.method, "member": int(member)}
        u = task.points[k]
        for d, x in zip(dims, u, strict=True):
            row[f"u_{d.name}"] = float(x)
        row.update(point_values(dims, u))
        row.update(member_row(metrics[k], stop_at_crossing))
        rows.append(row)
    return rows


def tasks_for(
    make: Callable[[tuple[int, ...], np.ndarray], Task],
    members: Sequence[int],
    points: np.ndarray,
    task_size: int,
) -> list[Task]:
    """Split consecutive ``members`` into tasks of at most ``task_size``, aligned to it."""
    tasks = []
    start = 0
    members = list(members)
    while start < len(members):
        first = members[start]
        stop = start + 1
        # a task never spans a multiple of task_size, so grouping is independent of batching
        while (
            stop < len(members)
            and members[stop] == members[stop - 1] + 1
            and members[stop] // task_size == first // task_size
        ):
            stop += 1
        tasks.append(make(tuple(members[start:stop]), points[start:stop]))
        start = stop
    return tasks


class Executor:
    """Runs tasks and yields their rows as they finish (context manager).

    Parameters
    ----------
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port`` or ``tls://host:port``).
    workers : int, optional
        Worker processes of the embedded cluster (default: the number of cores, at most
        :func:`max_workers`); ``0`` runs the tasks in this process without Dask.
    connect_timeout : float
        Seconds to wait for ``scheduler``.
    security : SchedulerSecurity, optional
        TLS credentials for ``scheduler``.

    Every argument is checked here, before any process starts.
    """

    def __init__(
        self,
        scheduler: str | None = None,
        workers: int | None = None,
        connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
        security: SchedulerSecurity | None = None,
    ) -> None:
        self.client_security = check_execution(scheduler, workers, security)
        if not (connect_timeout > 0 and np.isfinite(connect_timeout)):
            raise UserInputError(f"connect timeout must be positive, got {connect_timeout}")
        self.scheduler = scheduler
        self.workers = workers
        self.connect_timeout = float(connect_timeout)
        self.client = None
        self.cluster = None
        self.cluster_security = None  # the embedded cluster's credentials, once it runs

    @property
    def description(self) -> str:
        if self.scheduler is not None:
            return f"Dask cluster at {self.scheduler}"
        if self.workers == 0:
            return "in process (no Dask)"
        return (f"embedded Dask LocalCluster, {self.n_workers} worker process(es), TLS with "
                "credentials of this run")  # fmt: skip

    @property
    def n_workers(self) -> int:
        if self.client is not None:
            return len(self.client.scheduler_info().get("workers", {}))
        return 1 if self.workers == 0 else (self.workers or default_processes())

    def probe(self) -> None:
        """Ask an external scheduler who it is (:func:`probe_scheduler`); starts nothing."""
        if self.scheduler is not None:
            probe_scheduler(self.scheduler, self.client_security, self.connect_timeout)

    @property
    def address(self) -> str | None:
        """The scheduler's address (``tls://127.0.0.1:...`` for the embedded cluster)."""
        if self.cluster is not None:
            return self.cluster.scheduler_address
        return self.scheduler

    def __enter__(self) -> Executor:
        if self.workers == 0 and self.scheduler is None:
            return self
        import distributed

        logging.getLogger("distributed").setLevel(logging.ERROR)
        if self.scheduler is not None:
            self.probe()
            try:
                self.client = distributed.Client(
                    self.scheduler, timeout=self.connect_timeout, set_as_default=False,
                    security=self.client_security,
                )  # fmt: skip
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserInputError(
                    f"--scheduler {self.scheduler}: no Dask scheduler answered within "
                    f"{self.connect_timeout:g} s ({type(exc).__name__}); start one with "
                    "`dask scheduler` or omit --scheduler for an embedded cluster"
                ) from None
        else:
            from distributed.security import Security

            security = self.cluster_security = Security.temporary()
            n = self.workers or default_processes()
            try:
                with warnings.catch_warnings():
                    # the scheduler's HTTP routes (health, metrics; no dashboard) listen on
                    # 127.0.0.1 too, and say so when their default port is taken
                    warnings.filterwarnings("ignore", message="Port .* is already in use")
                    self.cluster = distributed.LocalCluster(
                        n_workers=n, threads_per_worker=1, processes=True,
                        dashboard_address=None, host="127.0.0.1", protocol="tls://",
                        security=security, silence_logs=logging.CRITICAL,
                    )  # fmt: skip
                self.client = distributed.Client(
                    self.cluster, set_as_default=False, security=security
                )
            except BaseException:
                self.__exit__()
                raise
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def run(
        self, tasks: Sequence[Task], deadline: tuple[float, float] | None = None
    ) -> Iterator[tuple[Task, list[dict[str, Any]]]]:
        """Yield ``(task, rows)`` for every task, in the order they finish.

        ``deadline``, ``(time.monotonic() deadline, seconds of the limit)``, bounds the wait
        for the workers: past it the outstanding tasks are cancelled and
        :class:`~ubf_verify.simulation.WallClockLimit` is raised (the tasks' own runs carry
        the limit too, :attr:`Task.deadline`).
        """
        if self.client is None:
            for task in tasks:
                yield task, run_task(task)
            return
        import distributed

        from ..simulation.settings import WallClockLimit

        futures = {}
        for task in tasks:
            fut = self.client.submit(run_task, task, pure=False)
            futures[fut] = task
        timeout = None
        if deadline is not None:
            timeout = max(deadline[0] - time.monotonic(), 1e-3)
        try:
            for fut in distributed.as_completed(futures, loop=self.client.loop, timeout=timeout):
                yield futures[fut], fut.result()
        except (TimeoutError, distributed.TimeoutError):
            raise WallClockLimit(
                f"run limit: the wall-clock limit of {deadline[1]:g} s was reached while "
                "members were still running on the cluster; raise it with --time-limit"
            ) from None
        finally:
            for fut in futures:
                fut.cancel()


#: Size of a campaign (members times horizon [s]: simulated seconds) from which the embedded
#: cluster is used when ``--workers`` is not given; below it the campaign runs in process.
#: Measured on the reference machine (2 cores, shared; README, "Robustness campaigns"): the
#: cluster of 2 worker processes costs about 38 s around its work (start 26-28 s, first
#: task 6-8 s of warm-up, close 4.4 s), a run of the paper case at 300 s about 0.094 s in
#: process; two workers can at best halve that, so they cannot pay below about 800 such runs
#: (and on the shared machine they lost at every size measured, 16 to 800 runs).
CLUSTER_PAYS_FROM = 800 * 300.0


def choose_workers(
    members: int, t_final: float, scheduler: str | None, workers: int | None
) -> tuple[int | None, str]:
    """Worker count to use and why: in process below :data:`CLUSTER_PAYS_FROM`.

    Parameters
    ----------
    members : int
        Simulations the campaign runs (all methods and phases).
    t_final : float
        Horizon of each [s].
    scheduler, workers : optional
        As given by the user; a scheduler or an explicit worker count is kept.

    Returns
    -------
    workers : int or None
        ``0`` for in process; otherwise ``workers`` unchanged.
    reason : str
        Empty when the user chose; otherwise one sentence for the output.
    """
    if scheduler is not None or workers is not None:
        return workers, ""
    size = members * float(t_final)
    if size < CLUSTER_PAYS_FROM:
        return 0, (f"{members} runs of {t_final:g} s are below the size where the "
                   f"embedded Dask cluster pays ({CLUSTER_PAYS_FROM:g} simulated seconds; "
                   "--workers N to use it anyway)")
    return None, (f"{members} runs of {t_final:g} s are above "
                  f"the size where it pays ({CLUSTER_PAYS_FROM:g} simulated seconds; "
                  "--workers 0 to run in process)")
