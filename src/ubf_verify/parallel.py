"""Independent pieces of one command in forked processes.

:func:`fork_map` runs ``task(0), ..., task(n - 1)`` in up to ``processes`` children forked
from the current process, so each child starts with everything the parent has imported
and built (cases, compiled kernels, trajectories) and nothing needs pickling on the way
in; the results come back pickled. Forking is used on Linux only (macOS and Windows
default to ``spawn`` because system libraries there are not fork-safe); elsewhere, or
when one process is asked for, the tasks run here, in order, with the same results.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["fork_map", "default_processes"]

_TASK: Callable[[int], Any] | None = None


def _run(i: int) -> Any:
    assert _TASK is not None  # set by fork_map before the children are forked
    return _TASK(i)


def default_processes() -> int:
    """Processes for :func:`fork_map`: the cores this process may use, at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        return max(1, os.cpu_count() or 1)


def fork_map(task: Callable[[int], Any], n: int, processes: int | None = None) -> list[Any]:
    """``[task(i) for i in range(n)]``, the calls spread over forked processes.

    Parameters
    ----------
    task : callable
        Called with the index; its result must pickle. Exceptions propagate to the caller.
    n : int
        Number of calls.
    processes : int, optional
        Most processes at once; default :func:`default_processes`. With 1, or off Linux,
        the calls run in this process.
    """
    global _TASK
    processes = default_processes() if processes is None else processes
    if processes < 2 or n < 2 or not sys.platform.startswith("linux"):
        return [task(i) for i in range(n)]
    _TASK = task
    try:
        with multiprocessing.get_context("fork").Pool(min(processes, n)) as pool:
            return pool.map(_run, range(n), chunksize=1)
    finally:
        _TASK = None
