"""Waiting for a planning job without blocking the event loop: an asyncio event fed by the job's listener."""

from __future__ import annotations

import asyncio
import contextlib

from ..service import FINAL, Job, JobView

__all__ = ["wait_final"]


async def wait_final(job: Job, timeout: float) -> bool:
    """True once ``job`` is final, False if ``timeout`` seconds pass first."""
    loop = asyncio.get_running_loop()
    done = asyncio.Event()

    def on_event(view: JobView) -> None:  # called in the service's supervisor thread
        if view.state in FINAL:
            with contextlib.suppress(RuntimeError):  # the loop may be gone at shutdown
                loop.call_soon_threadsafe(done.set)

    job.add_listener(on_event)
    try:
        if job.final:
            return True
        try:
            await asyncio.wait_for(done.wait(), timeout)
        except TimeoutError:
            pass
        return job.final
    finally:
        job.remove_listener(on_event)
