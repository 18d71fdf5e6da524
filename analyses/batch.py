"""Many sessions at once: independent tasks (one per session, or per session and method) run serially, on
`--workers N` local processes, or on a Ray cluster (`--ray ADDRESS`, `--ray auto` for a local one). Ray is
the engine once the sessions outgrow one machine; this module only hands it the tasks and collects them.

Every task is a module-level function and its keyword arguments, so it pickles to any worker; each task
seeds itself and runs with the same number of torch threads wherever it lands, so a batch gives the
results of a serial run (timings aside). A task that fails is reported by name with its error, and the
others still finish."""

from __future__ import annotations

import importlib
import traceback
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any, Callable

from recorders.errors import UserInputError
from recorders.progress import progress


@dataclass(frozen=True)
class Task:
    name: str  # what the table calls it when it fails: the session (and method)
    function: str  # "module:function", imported where the task runs
    kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Outcome:
    name: str
    value: Any = None
    error: str | None = None  # one line; None when the task finished

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True)
class BatchConfig:
    workers: int = 1  # local processes; 1 runs the tasks in this process, one after another
    ray: str | None = None  # a Ray cluster's address, or "auto" for a local Ray
    threads: int | None = None  # torch threads per task; None: the machine's CPUs shared among the workers
    progress: bool = False  # a bar over the finished tasks (the command line asks unless --json)

    def threads_per_task(self) -> int:
        import os

        if self.threads is not None:
            return max(1, self.threads)
        return max(1, (os.cpu_count() or 1) // max(1, self.workers))


def run_task(task: Task, threads: int) -> Outcome:
    """Run one task where it lands; a user's mistake or a crash becomes its error line, not the batch's."""
    import torch

    torch.set_num_threads(threads)
    module, name = task.function.split(":")
    fn: Callable[..., Any] = getattr(importlib.import_module(module), name)
    try:
        return Outcome(task.name, fn(**task.kwargs))
    except UserInputError as exc:
        return Outcome(task.name, error=str(exc))
    except Exception as exc:  # noqa: BLE001 - a failed session must not take the others down
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return Outcome(task.name, error=f"{type(exc).__name__}: {exc} (at {where.filename}:{where.lineno})")


def run_tasks(tasks: list[Task], config: BatchConfig = BatchConfig()) -> list[Outcome]:
    """The tasks' outcomes in the order of `tasks`, however they were scheduled."""
    if config.workers < 1:
        raise UserInputError(None, "--workers must be at least 1")
    threads = config.threads_per_task()
    if config.ray is not None:
        return _on_ray(tasks, config.ray, threads, config.progress)
    if config.workers == 1 or len(tasks) <= 1:
        return [run_task(t, threads) for t in tasks]
    # spawn, not fork: torch's thread pools and open MCAP readers do not survive a fork
    with ProcessPoolExecutor(max_workers=config.workers, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(run_task, t, threads) for t in tasks]
        return [_collect(t, f.result) for t, f in progress(list(zip(tasks, futures)), len(tasks), "tasks",
                                                            config.progress)]


def _collect(task: Task, result: Callable[[], Outcome]) -> Outcome:
    """A worker that died (killed for memory, a crash in native code) fails its task, not the batch."""
    try:
        return result()
    except Exception as exc:  # noqa: BLE001 - BrokenProcessPool, Ray's WorkerCrashedError, ...
        return Outcome(task.name, error=f"its worker died ({type(exc).__name__}: {exc})")


def _on_ray(tasks: list[Task], address: str, threads: int, show: bool = False) -> list[Outcome]:
    try:
        import ray
    except ImportError:
        raise UserInputError(None, "--ray needs Ray: pip install 'ray>=2.9'") from None
    started_here = not ray.is_initialized()
    if started_here:
        try:  # "auto": a Ray of this machine's CPUs, started here; anything else: that cluster's address
            if address == "auto":  # this machine only, on the loopback address
                ray.init(include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
            else:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise UserInputError(None, f"--ray {address}: cannot reach a Ray cluster ({exc})") from None
    try:
        # one CPU reserved per task (a node smaller than this machine still takes tasks); torch uses `threads`
        remote = ray.remote(num_cpus=1)(run_task)
        refs = [remote.remote(t, threads) for t in tasks]
        return [_collect(t, lambda r=r: ray.get(r)) for t, r in progress(list(zip(tasks, refs)), len(tasks), "tasks", show)]
    finally:
        if started_here:
            ray.shutdown()
