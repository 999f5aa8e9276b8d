"""Entry point of a warm batch child started as ``python -m meshfix.batch._warm``.

Reads ``(sys.path, max_memory)`` from stdin, then one ``(worker, job,
settings)`` message per job, and answers each with its outcome on the
original stdout (see :mod:`meshfix.batch.warm`). Anything the libraries print
goes to stderr instead, so it cannot corrupt the answers. It exits at the end
of stdin, and when the batch process that reads its answers has gone.
"""

import contextlib
import os
import sys


def main() -> None:
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    stdin = sys.stdin.buffer
    from meshfix.batch.warm import read_message, send_message

    first = read_message(stdin)
    if first is None:
        return
    sys.path[:], max_memory = first
    from meshfix.batch.jobs import prepare_child, run_worker

    prepare_child(max_memory, answers.fileno())
    with contextlib.suppress(Exception):  # a broken import is reported by the job that needs it
        import meshfix.batch._preload  # noqa: F401 - the imports every job needs, once
    while True:
        msg = read_message(stdin)
        if msg is None:
            return
        worker, job, settings = msg
        send_message(answers, run_worker(worker, job, settings, max_memory, per_job=True))


if __name__ == "__main__":
    main()
