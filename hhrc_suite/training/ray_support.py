"""Ray, optional: start or join it, and run jobs on it with retries that are recorded.

Ray is the extra `hhrc-suite[ray]`. Without it `ray_module()` is None and the
callers (hhrc-sweep, hhrc-eval --workers) run the same jobs one after another
and say so. A job whose worker process dies (killed, out of memory, node lost)
is resubmitted up to ``max_retries`` times; every such retry is returned to
the caller so that its summary can say what happened.
"""

from __future__ import annotations

import os
import signal
import sys
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

INSTALL_HINT = "pip install 'hhrc-suite[ray]'"
# Fault injection for the tests: a process reaching point P kills itself with SIGKILL when the file
# $HHRC_RAY_FAULT_DIR/P exists, and removes it (one process wins), so a test arms exactly one kill.
FAULT_DIR_ENV = "HHRC_RAY_FAULT_DIR"


def ray_module():
    """The ``ray`` module, or None when the extra is not installed."""
    try:
        import ray
    except ImportError:
        return None
    return ray


def start_ray(num_cpus: int | None = None, address: str | None = None, quiet: bool = False):
    """Ray for this process: already running (reused), ``address`` (join a cluster), or a local instance
    with ``num_cpus`` CPUs (no cluster to start). Returns the ``ray`` module, or None without the extra."""
    ray = ray_module()
    if ray is None:
        return None
    if ray.is_initialized():
        return ray
    if address:
        ray.init(address=address, log_to_driver=not quiet)
    else:
        # Ray starts its workers at nice +15: on a busy machine they would lose the CPU that the same
        # work run serially in this process gets. Workers here run at the command's own priority.
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=not quiet)
    return ray


def fault_point(name: str) -> None:
    """Kill this process here (SIGKILL, as the OOM killer or a lost node would) if a test armed ``name``."""
    folder = os.environ.get(FAULT_DIR_ENV)
    if not folder:
        return
    try:
        os.unlink(os.path.join(folder, name))
    except FileNotFoundError:
        return
    os.kill(os.getpid(), signal.SIGKILL)


def say_serial(what: str) -> None:
    print(f"ray is not installed ({INSTALL_HINT}): running {what} one after another in this process",
          file=sys.stderr)


def worker_death_errors(ray) -> tuple[type[BaseException], ...]:
    """Exceptions meaning that the process (or node) running a job died, not that the job failed."""
    ex = ray.exceptions
    names = ("WorkerCrashedError", "RayActorError", "ActorUnavailableError", "NodeDiedError", "ObjectLostError",
             "OwnerDiedError", "LocalRayletDiedError")
    return tuple(getattr(ex, n) for n in names if hasattr(ex, n))


@dataclass
class Retry:
    """One lost attempt of a job: which job, which attempt (1 = the first), why, and whether it was retried."""

    job: Any
    attempt: int
    error: str
    retried: bool = True
    worker_died: bool = True  # False: the job returned a result that asked for a retry
    slot: int = 0

    def to_dict(self) -> dict:
        return {"job": self.job, "attempt": self.attempt, "error": self.error, "retried": self.retried,
                "worker_died": self.worker_died}


@dataclass
class JobRun:
    results: dict = field(default_factory=dict)  # job key -> result
    retries: list[Retry] = field(default_factory=list)
    failed: dict = field(default_factory=dict)  # job key -> error, after max_retries retries


def run_jobs(ray, jobs: Iterable[Any], submit: Callable[[Any, int], Any], slots: int, max_retries: int,
             on_result: Callable[[Any, Any], None] | None = None,
             on_retry: Callable[[Retry], None] | None = None,
             retry_reason: Callable[[Any], str | None] | None = None) -> JobRun:
    """Run every job on Ray, at most ``slots`` at once: ``submit(job, slot)`` returns an ObjectRef.

    A job whose worker died, or whose result ``retry_reason(result)`` calls retryable (a reason), is
    resubmitted up to ``max_retries`` times; ``on_retry(retry)`` runs first (where a caller with an
    actor per slot replaces the dead one). An error raised by the job itself is not retried and
    propagates. ``on_result(job, result)`` is called as each job finishes (so that finished work is
    recorded at once), also for a last failed attempt.
    """
    died = worker_death_errors(ray)
    queue, free = deque(jobs), deque(range(slots))
    attempts: dict = {}
    pending: dict = {}  # ObjectRef -> (job, slot)
    out = JobRun()
    while queue or pending:
        while queue and free:
            job, slot = queue.popleft(), free.popleft()
            attempts[job] = attempts.get(job, 0) + 1
            pending[submit(job, slot)] = (job, slot)
        ready, _ = ray.wait(list(pending), num_returns=1)
        job, slot = pending.pop(ready[0])
        free.append(slot)
        try:
            result, reason = ray.get(ready[0]), None
        except died as err:
            result, reason = None, f"{type(err).__name__}: {first_line(err)}"
        died_here = reason is not None
        if reason is None and retry_reason is not None:
            reason = retry_reason(result)
        if reason is not None:
            retry = Retry(job, attempts[job], reason, attempts[job] <= max_retries, died_here, slot)
            out.retries.append(retry)
            if on_retry is not None:
                on_retry(retry)
            if retry.retried:
                queue.appendleft(job)
                continue
            out.failed[job] = reason
            if result is None:
                continue
        out.results[job] = result
        if on_result is not None:
            on_result(job, result)
    return out


def first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0][:300] if text else type(err).__name__
