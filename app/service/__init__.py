"""The planning service: planning jobs on a bounded pool of worker processes.

One :class:`PlanningService` serves both the REST API (``app/api``) and the viser scene (``app/viz``), so every
plan, whoever asks for it, goes through the same limits, queue and workers, and planning never runs on the
web server's event loop or in the scene's thread.

A job is queued (a bounded queue: :class:`QueueFull` beyond it), then runs in a worker process that calls
:func:`planner.solve`; it reports progress (hill climbing's callback), can be cancelled (cooperatively, then by
killing the worker), and is stopped at its time limit: planners stop themselves at the limit (returning their
best plan), and the service kills a worker that overruns it by max(10 %, ``stop_grace_s``) and starts a fresh
one; the best plan that worker had reported (``SolveContext.offer``; validated in the worker) is kept. A
worker found dead before a job is sent to it is replaced, a job whose worker died before starting it goes to
another, and a job whose worker died while running it (killed from outside, out of memory) runs once more on
another worker before it fails (its ``retries`` says so). Finished jobs keep a summary and their
:class:`~planner.result.PlanResult` (with diagnostics) for ``GET /api/plans/{id}``, for ``job_ttl_s`` (10 min)
and at most ``job_history`` of them holding at most ``job_history_cells`` map cells and ``job_history_bytes`` of
maps and plans together.

The pool is pluggable (the :class:`Pool` protocol): :class:`ProcessPool` here, ``app.dask_backend.DaskPool`` on
a Dask cluster.

Modules: :mod:`~app.service.jobs` (the job model), :mod:`~app.service.errors`, :mod:`~app.service.worker` (what a
worker process runs), :mod:`~app.service.pool` (the pool protocol and local processes),
:mod:`~app.service.service` (the supervisor).
"""

from .errors import QueueFull, ServiceUnavailable, UnknownJob
from .jobs import FINAL, Job, JobState, JobView
from .pool import Pool, ProcessPool
from .service import CANCEL_GRACE_S, OVERRUN, PlanningService, kill_after_s
from .worker import PROGRESS_EVERY_S

__all__ = [
    "CANCEL_GRACE_S",
    "FINAL",
    "OVERRUN",
    "PROGRESS_EVERY_S",
    "Job",
    "JobState",
    "JobView",
    "PlanningService",
    "Pool",
    "ProcessPool",
    "QueueFull",
    "ServiceUnavailable",
    "UnknownJob",
    "kill_after_s",
]
