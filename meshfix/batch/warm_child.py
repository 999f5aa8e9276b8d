"""Entry point of a warm batch child started as ``python -m meshfix.batch.warm_child``.

Reads ``(sys.path, max_memory, warm_settings)`` from stdin and starts up:
imports, and with ``warm_settings`` the warm-up that loads (on a first run
after install, compiles) the numba kernels (:func:`meshfix.batch.jobs.warm_up`).
Then it sets the memory limit and answers ``{"status": "ready", "compiled": N, ...}``
(N kernels compiled in the start-up), or a ``memory`` failure when
its address space is already over the limit, and exits. After that it reads
one ``(worker, job, settings)`` message per job and answers each with its
outcome on the original stdout (see :mod:`meshfix.batch.warm`). Anything the
libraries print goes to stderr instead, so it cannot corrupt the answers. It
exits at the end of stdin, and when the batch process that reads its answers
has gone.
"""

import contextlib
import os
import sys
import time


def main() -> None:
    t0 = time.perf_counter()
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    stdin = sys.stdin.buffer
    from meshfix.batch.warm import read_message, send_message

    first = read_message(stdin)
    if first is None:
        return
    sys.path[:], max_memory, warm_settings = first
    from meshfix.batch.jobs import prepare_child, run_worker, warm_up
    from meshfix.batch.memory import address_space

    compiled = [0]

    def startup() -> None:
        with contextlib.suppress(Exception):  # a broken import is reported by the job that needs it
            import meshfix.batch._preload  # noqa: F401 - the imports every job needs, once

            if warm_settings is not None:
                compiled[0] = warm_up(warm_settings)

    failure = prepare_child(max_memory, answers.fileno(), startup=startup)
    send_message(answers, failure or {"status": "ready", "seconds": time.perf_counter() - t0,
                                      "address_space": address_space(), "compiled": compiled[0]})
    if failure:
        return
    while True:
        msg = read_message(stdin)
        if msg is None:
            return
        worker, job, settings = msg
        send_message(answers, run_worker(worker, job, settings, max_memory, per_job=True))


if __name__ == "__main__":
    main()
