"""Entry point of a batch child started as ``python -m meshfix.batch._child``.

Reads two pickles from stdin (the parent's ``sys.path``, then
``(worker, job, settings, max_memory)``), does the imports every job needs and
(with the default worker) loads or compiles the kernels, sets the memory limit
(or answers with a ``memory`` failure when the limit is below what the child
already uses), writes ``READY_BYTE`` to the original stdout (the job's timeout
starts there), and then the pickled outcome, after its length (8 bytes, little-endian). Anything the libraries print goes to stderr instead, so it
cannot corrupt the outcome.
"""

import contextlib
import os
import pickle
import sys


def _startup() -> None:
    with contextlib.suppress(Exception):  # a broken import is reported by the job itself
        import meshfix.batch._preload  # noqa: F401


def main() -> None:
    result = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    stdin = sys.stdin.buffer
    sys.path[:] = pickle.load(stdin)
    from meshfix.batch.jobs import READY_BYTE, prepare_child, run_worker, warm_start

    worker, job, settings, max_memory = pickle.load(stdin)
    ready = {"compiled": 0}
    warm = warm_start(worker, settings)

    def startup() -> None:
        _startup()
        if warm is not None:
            warm(ready)

    failure = prepare_child(max_memory, result.fileno(), startup=startup)
    if failure is None:
        result.write(READY_BYTE)
        result.flush()
    outcome = failure or run_worker(worker, job, settings, max_memory)
    if ready["compiled"]:
        outcome["kernels_compiled"] = ready["compiled"]
    data = pickle.dumps(outcome)
    result.write(len(data).to_bytes(8, "little") + data)  # meshfix.batch.jobs._SIZE
    result.flush()


if __name__ == "__main__":
    main()
