"""Running campaign tasks: in this process, on an embedded Dask cluster, or on a given one.

A task is a fixed group of members (consecutive member indices, at most ``task_size``)
simulated together by one batched run. Which members share a task depends on the
campaign only, never on the number of workers, so results are the same on one
worker, on many, or on an external cluster.

``Executor`` opens:

* ``workers = 0``: no Dask; tasks run one after the other in this process;
* no ``scheduler``: an embedded :class:`distributed.LocalCluster` of ``workers``
  processes (default: the number of cores), one thread each, bound to 127.0.0.1,
  no dashboard (``run_campaign`` without ``workers`` picks ``0`` for a campaign below
  :data:`CLUSTER_PAYS_FROM`, see :func:`choose_workers`);
* ``scheduler = "tcp://host:port"``: a :class:`distributed.Client` of that cluster.
  Its workers must import the same ``ubf_verify``. An address that does not answer
  within ``connect_timeout`` seconds is an error, not a hang.
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..case import Case, case_from_toml
from ..errors import UserInputError
from .backend import run_members
from .robustness import member_row
from .sampling import member_case, point_values
from .spec import Uncertainty

__all__ = [
    "Task", "run_task", "Executor", "DEFAULT_CONNECT_TIMEOUT", "CLUSTER_PAYS_FROM",
    "choose_workers",
]  # fmt: skip

#: Seconds to wait for an external scheduler before giving up.
DEFAULT_CONNECT_TIMEOUT = 5.0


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
    """

    campaign: str
    case_toml: str
    uncertainty: Uncertainty
    method: str
    phase: str
    members: tuple[int, ...]
    points: np.ndarray
    dt: float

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
    base = _base_case(task.case_toml)
    cases = [build_member(task, k) for k in range(len(task.members))]
    metrics, stop_at_crossing = run_members(cases, task.method, t_final=base.t_final, dt=task.dt)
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
        Address of an existing Dask scheduler (``tcp://host:port``).
    workers : int, optional
        Worker processes of the embedded cluster (default: the number of cores);
        ``0`` runs the tasks in this process without Dask.
    connect_timeout : float
        Seconds to wait for ``scheduler``.
    """

    def __init__(
        self,
        scheduler: str | None = None,
        workers: int | None = None,
        connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
    ) -> None:
        if workers is not None and workers < 0:
            raise UserInputError(f"--workers must be >= 0, got {workers}")
        if scheduler is not None and workers is not None:
            raise UserInputError("give --scheduler or --workers, not both")
        self.scheduler = scheduler
        self.workers = workers
        self.connect_timeout = float(connect_timeout)
        self.client = None
        self.cluster = None

    @property
    def description(self) -> str:
        if self.scheduler is not None:
            return f"Dask cluster at {self.scheduler}"
        if self.workers == 0:
            return "in process (no Dask)"
        return f"embedded Dask LocalCluster, {self.n_workers} worker process(es)"

    @property
    def n_workers(self) -> int:
        if self.client is not None:
            return len(self.client.scheduler_info().get("workers", {}))
        return 1 if self.workers == 0 else (self.workers or os.cpu_count() or 1)

    def __enter__(self) -> Executor:
        if self.workers == 0 and self.scheduler is None:
            return self
        import distributed

        logging.getLogger("distributed").setLevel(logging.ERROR)
        if self.scheduler is not None:
            address = self.scheduler
            if "://" not in address:
                raise UserInputError(
                    f"--scheduler {address!r}: expected an address like tcp://127.0.0.1:8786"
                )
            try:
                self.client = distributed.Client(
                    address, timeout=self.connect_timeout, set_as_default=False
                )
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserInputError(
                    f"--scheduler {address}: no Dask scheduler answered within "
                    f"{self.connect_timeout:g} s ({type(exc).__name__}); start one with "
                    "`dask scheduler` or omit --scheduler for an embedded cluster"
                ) from None
        else:
            n = self.workers or os.cpu_count() or 1
            self.cluster = distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                host="127.0.0.1", silence_logs=logging.CRITICAL,
            )  # fmt: skip
            self.client = distributed.Client(self.cluster, set_as_default=False)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[Task, list[dict[str, Any]]]]:
        """Yield ``(task, rows)`` for every task, in the order they finish."""
        if self.client is None:
            for task in tasks:
                yield task, run_task(task)
            return
        import distributed

        futures = {}
        for task in tasks:
            fut = self.client.submit(run_task, task, pure=False)
            futures[fut] = task
        try:
            for fut in distributed.as_completed(futures, loop=self.client.loop):
                yield futures[fut], fut.result()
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
