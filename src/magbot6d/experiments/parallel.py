"""Running a sweep's independent trials on local worker processes or a Ray cluster, one executor for every sweep.

A sweep hands :func:`run_tasks` a function and its task list; each task carries everything its result depends on
(its own seed included), so the results are the same whatever the number or kind of workers, and they come
back in task order. ``workers=1`` runs the tasks in this process; ``workers=N`` in N local processes
(``concurrent.futures``); ``ray="local"`` starts a Ray head on this machine, ``ray="ADDRESS"`` joins a running
cluster (``ray://host:10001`` or ``host:6379``; docs/scaling.md). One progress bar on stderr counts the tasks
done over all workers.

A task whose worker died (killed, out of memory, a crash inside MuJoCo) or that raised is run again, up to
``retries`` times, and reported in :attr:`TaskResults.retried`; a task that still fails is never dropped:
:func:`run_tasks` raises :class:`TrialsFailed` naming every failed task and its last error, after the others
finished.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from magbot6d.errors import ConfigError, Magbot6dError

__all__ = ["Execution", "TaskResults", "TrialsFailed", "default_workers", "run_tasks"]

T = TypeVar("T")
R = TypeVar("R")

RAY_MISSING = "--ray needs the optional Ray extra: pip install 'magbot6d[ray]'"


class TrialsFailed(Magbot6dError, RuntimeError):
    """Tasks still failed after their retries; ``failed`` maps each task index to its last error."""

    def __init__(self, failed: dict[int, str], total: int) -> None:
        lines = "; ".join(f"task {k}: {msg}" for k, msg in sorted(failed.items())[:5])
        more = f" (and {len(failed) - 5} more)" if len(failed) > 5 else ""
        super().__init__(
            f"{len(failed)} of {total} trials failed after their retries: {lines}{more}; rerun with --workers 1 "
            "to see the first failure in this process"
        )
        self.failed = failed


def default_workers() -> int:
    """The cores this process may use (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Execution:
    """Where a sweep's trials run.

    Attributes:
        workers: local processes (None: :func:`default_workers`); with ``ray``, the CPUs a local Ray head gets.
        ray: None (local processes), ``"local"`` (a Ray head started here) or a cluster address.
        retries: how often a failed task runs again.
    """

    workers: int | None = None
    ray: str | None = None
    retries: int = 2

    def __post_init__(self) -> None:
        if self.workers is not None and (isinstance(self.workers, bool) or self.workers < 1):
            raise ConfigError(f"--workers must be at least 1, got {self.workers!r}")
        if self.retries < 0:
            raise ConfigError(f"retries must be >= 0, got {self.retries!r}")
        if self.ray is not None and not self.ray.strip():
            raise ConfigError("--ray takes 'local' or a cluster address such as ray://head:10001")

    @property
    def worker_count(self) -> int:
        return default_workers() if self.workers is None else int(self.workers)

    def describe(self) -> str:
        """For reports: how the trials ran."""
        if self.ray is not None:
            return f"ray {self.ray}"
        return f"{self.worker_count} local worker(s)"


@dataclass
class TaskResults(Generic[R]):
    """Results in task order, and which tasks needed a retry (index: attempts beyond the first)."""

    results: list[R]
    retried: dict[int, int] = field(default_factory=dict)
    wall: float = 0.0
    """Seconds from the first submission to the last result."""


Progress = Callable[[int, int], None]
"""Called with (tasks done, tasks in all) whenever a task finishes."""


def run_tasks(
    fn: Callable[[T], R],
    tasks: Sequence[T],
    execution: Execution | None = None,
    *,
    progress: Progress | None = None,
    label: str = "trials",
) -> TaskResults[R]:
    """``[fn(task) for task in tasks]`` on the workers ``execution`` names (module docstring).

    ``fn`` and the tasks must pickle (a module-level function, plain data) for local processes and Ray.
    ``progress``: called after each finished task; None: one rich bar on stderr labelled ``label`` when stderr
    is a terminal, nothing otherwise.
    """
    execution = Execution() if execution is None else execution
    total = len(tasks)
    with _Bar(label, total, progress) as bar:
        started = time.perf_counter()
        if total == 0:
            return TaskResults([], {}, 0.0)
        if execution.ray is not None:
            results, retried, failed = _run_ray(fn, tasks, execution, bar.update)
        elif execution.worker_count == 1 or total == 1:
            results, retried, failed = _run_here(fn, tasks, execution.retries, bar.update)
        else:
            results, retried, failed = _run_pool(fn, tasks, execution, bar.update)
        wall = time.perf_counter() - started
    if failed:
        raise TrialsFailed(failed, total)
    return TaskResults([results[k] for k in range(total)], retried, wall)


# ---------------------------------------------------------------------- the three kinds of workers
_Outcome = tuple[dict[int, Any], dict[int, int], dict[int, str]]


def _run_here(fn: Callable[[T], R], tasks: Sequence[T], retries: int, update: Progress) -> _Outcome:
    results: dict[int, Any] = {}
    retried: dict[int, int] = {}
    failed: dict[int, str] = {}
    for k, task in enumerate(tasks):
        last = ""
        for attempt in range(retries + 1):
            try:
                results[k] = fn(task)
                break
            except Exception as exc:  # a trial's own error: retried, then reported (never swallowed)
                last = f"{type(exc).__name__}: {exc}"
            finally:
                if attempt:
                    retried[k] = attempt
        if k not in results:
            failed[k] = last
        update(len(results) + len(failed), len(tasks))
    return results, retried, failed


class _Tally:
    """Per task: the extra runs it got and the failures that count against it (its own, not a neighbour's)."""

    def __init__(self, retries: int) -> None:
        self.retries = retries
        self.runs: dict[int, int] = {}
        self.strikes: dict[int, int] = {}
        self.failed: dict[int, str] = {}

    def rerun(self, k: int) -> None:
        self.runs[k] = self.runs.get(k, 0) + 1

    def strike(self, k: int, message: str) -> bool:
        """Count a failure of task ``k``; True when it may run again."""
        self.strikes[k] = self.strikes.get(k, 0) + 1
        if self.strikes[k] > self.retries:
            self.failed[k] = message
            return False
        self.rerun(k)
        return True


def _run_pool(fn: Callable[[T], R], tasks: Sequence[T], execution: Execution, update: Progress) -> _Outcome:
    """At most ``workers`` tasks in flight, so when a worker dies (the pool breaks and every task in flight fails
    with it) the suspects are few: each runs again alone in a fresh process, where a death is its own."""
    results: dict[int, Any] = {}
    tally = _Tally(execution.retries)
    queue = deque(range(len(tasks)))
    suspects: list[int] = []
    # fork where the platform has it: workers start in milliseconds and inherit the imports; spawn elsewhere.
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(method)
    workers = min(execution.worker_count, len(tasks))

    def tick() -> None:
        update(len(results) + len(tally.failed), len(tasks))

    while queue or suspects:
        for k in suspects:
            tally.rerun(k)
            while k not in results and k not in tally.failed:
                with ProcessPoolExecutor(max_workers=1, mp_context=context) as alone:
                    try:
                        results[k] = alone.submit(fn, tasks[k]).result()
                    except BrokenProcessPool as exc:
                        tally.strike(k, f"its worker process died ({exc})")
                    except Exception as exc:
                        tally.strike(k, f"{type(exc).__name__}: {exc}")
            tick()
        suspects = []
        if not queue:
            break
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
        running: dict[Future[Any], int] = {}
        try:
            while queue or running:
                while queue and len(running) < workers:
                    k = queue.popleft()
                    running[pool.submit(fn, tasks[k])] = k
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                broken = False
                for future in done:
                    k = running.pop(future)
                    try:
                        results[k] = future.result()
                    except BrokenProcessPool:
                        broken = True
                        suspects.append(k)
                        continue
                    except Exception as exc:
                        if tally.strike(k, f"{type(exc).__name__}: {exc}"):
                            queue.append(k)
                    tick()
                if broken:
                    suspects.extend(running.values())
                    break
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        suspects.sort()
    return results, dict(tally.runs), tally.failed


def _run_ray(fn: Callable[[T], R], tasks: Sequence[T], execution: Execution, update: Progress) -> _Outcome:
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_MISSING) from None
    if not ray.is_initialized():
        if execution.ray == "local":
            ray.init(
                num_cpus=execution.worker_count,
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
                _node_ip_address="127.0.0.1",
            )
        else:
            try:
                ray.init(address=execution.ray, log_to_driver=False, configure_logging=False)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise ConfigError(
                    f"cannot reach the Ray cluster at {execution.ray!r} ({exc}); start one (ray start --head, "
                    "docs/scaling.md) or use --ray local"
                ) from None
    results: dict[int, Any] = {}
    tally = _Tally(execution.retries)
    # The connection stays for the next call of this process (a fit evaluates many times and a head takes seconds
    # to start); Ray shuts it down when the process exits.
    remote = ray.remote(max_retries=0, num_cpus=1)(fn)
    todo = list(range(len(tasks)))
    while todo:
        running = {remote.remote(tasks[k]): k for k in todo}
        todo = []
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                k = running.pop(ref)
                try:
                    results[k] = ray.get(ref)
                except Exception as exc:  # RayTaskError (the task raised) or a dead worker/node
                    if tally.strike(k, f"{type(exc).__name__}: {exc}"):
                        todo.append(k)
                update(len(results) + len(tally.failed), len(tasks))
    return results, dict(tally.runs), tally.failed


# ---------------------------------------------------------------------- progress
class _Bar:
    """One rich progress bar on stderr over all workers (or the caller's callback)."""

    def __init__(self, label: str, total: int, callback: Progress | None) -> None:
        self._callback = callback
        self._progress: Any = None
        self._task: Any = None
        if callback is None:
            import sys

            if sys.stderr.isatty():
                from rich.console import Console
                from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

                self._progress = Progress(
                    TextColumn(f"{label:<24}"),
                    BarColumn(),
                    MofNCompleteColumn(),
                    TimeElapsedColumn(),
                    console=Console(stderr=True),
                )
                self._task = self._progress.add_task(label, total=total)

    def update(self, done: int, total: int) -> None:
        if self._callback is not None:
            self._callback(done, total)
        elif self._progress is not None:
            self._progress.update(self._task, completed=done, total=total)

    def __enter__(self) -> _Bar:
        if self._progress is not None:
            self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()
