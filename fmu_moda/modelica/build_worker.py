"""A child process that exports a batch of models for :func:`library.build`.

Exports run in child processes, not threads, because they are CPU-bound
Python (sympy) and redirect the process's output while CMake and gcc run;
one child per core, each exporting its share one after the other, so that
each pays the exporter's imports once.

Protocol: the parent writes a JSON list of ``[index, source, model, fmu,
fmi_version]`` to stdin. The child answers one JSON line per model on the
file descriptor it was given as its only argument: ``{"index": i,
"seconds": s}``, or ``{"index": i, "error": "..."}`` after which it stops;
before each model, ``{"index": i, "started": true}``.
Anything the build prints goes to the child's stderr.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
import traceback


def _stop(*_) -> None:
    """Remove this child's temporaries and end it, without a traceback."""
    from .. import atomic

    atomic.remove_registered()
    os._exit(1)


def _stop_with_parent(parent: int) -> None:
    # A parent that ends (Ctrl-C, a kill) does not wait for its children:
    # each stops within a fraction of a second of it.
    while os.getppid() == parent:
        time.sleep(0.2)
    _stop()


def main(argv: list[str]) -> int:
    # Ctrl-C reaches the whole process group and the parent's clean-up
    # sends SIGTERM: either way stop quietly, temporaries removed.
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, _stop)
    threading.Thread(target=_stop_with_parent, args=(os.getppid(),), daemon=True).start()
    answers = os.fdopen(int(argv[0]), "w", buffering=1)
    jobs = json.load(sys.stdin)
    from .. import atomic
    from ..errors import UserError
    from .export import export_fmu

    try:
        for index, source, model, fmu, fmi_version in jobs:
            # The parent moves it into place; if the parent is gone first,
            # _stop removes it with the rest.
            atomic.register(fmu)
            answers.write(json.dumps({"index": index, "started": True}) + "\n")
            started = time.perf_counter()
            try:
                export_fmu(source, model, fmu, fmi_version)
            except UserError as problem:
                answers.write(json.dumps({"index": index, "error": str(problem)}) + "\n")
                return 1
            answers.write(json.dumps({"index": index, "seconds": time.perf_counter() - started}) + "\n")
    except BrokenPipeError:  # the parent is gone
        _stop()
    except BaseException:  # a bug: the parent shows the end of this log
        traceback.print_exc()
        _stop()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
