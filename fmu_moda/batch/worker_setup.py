"""What a local cluster's worker process does as it starts (Dask's preload
``dask_setup``): it begins :func:`~fmu_moda.batch.tasks.warm_up` (its FMU
host, the imports of a case) in a thread of its own, while the worker goes
on to register with the scheduler and the client sends the tasks; the first
task waits for what is left of it. The imports took 0.65 s of a worker's
first task.

This module imports nothing of fmu-moda at its own import, so that the
worker's start waits for none of it.
"""

from __future__ import annotations

import threading


def dask_setup(worker) -> None:
    """Dask's preload hook, called as the worker starts."""
    threading.Thread(target=_warm_up, name="fmu-moda warm-up", daemon=True).start()


def _warm_up() -> None:
    from .tasks import warm_up

    warm_up()
