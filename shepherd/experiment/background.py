"""Work that runs in forked processes while the parent goes on: ``evaluate.py`` writes one
controller's plots and GIF while the next controller is evaluated, and the comparison while the
last one is written (they are single-threaded matplotlib work that would otherwise run alone on
one core).

A task is forked from the parent, so it sees the parent's objects as they are (nothing is
pickled on the way in); its return value or exception comes back through a pipe, and
:meth:`Background.join` returns the values in submission order or raises the first exception,
so a :class:`~shepherd.policy_io.WriteError` in a task is reported as if the parent had raised it.
No thread is ever started in the parent, so forking the evaluator's workers stays safe.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from typing import Any, Callable


def child_signals() -> None:
    """Called first in every forked process: give back the signals the parent may have taken over.

    A submitit job (SLURM, ``hydra/launcher=submitit_local``) installs Python handlers in the
    trainer: SIGTERM is ignored ("bypassed") and SIGUSR2 requeues the job. A fork inherits them,
    so a worker that ``Pool.terminate`` sends SIGTERM would not die (and the pool's join would wait
    for ever), and a worker that SLURM's USR2 reaches would requeue the job itself. A child takes
    SIGTERM's default (it dies) and ignores SIGUSR2: preemption is the parent's business."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGUSR2, signal.SIG_IGN)


def _run(fn: Callable[..., Any], args: tuple, conn) -> None:
    import os

    import torch

    child_signals()
    torch.set_num_threads(1)  # the parent's evaluator workers own the other cores
    os.nice(10)  # and come first: a writer fills the cores' idle moments (a batch's tail, the gaps between)
    try:
        outcome = ("ok", fn(*args))
    except BaseException as err:  # noqa: BLE001  (sent to the parent, which raises it)
        outcome = ("error", err)
    try:
        conn.send(outcome)
    except Exception as err:  # an unpicklable value or exception: say what it was
        conn.send(("error", RuntimeError(f"{type(outcome[1]).__name__}: {outcome[1]}; not picklable ({err})")))
    conn.close()


class Background:
    """Run ``fn(*args)`` in forked processes (``enabled``) or right away in this one."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and "fork" in mp.get_all_start_methods()
        self._tasks: list = []

    def submit(self, fn: Callable[..., Any], *args: Any) -> None:
        if not self.enabled:
            self._tasks.append(("done", fn(*args)))
            return
        ctx = mp.get_context("fork")
        receive, send = ctx.Pipe(duplex=False)
        process = ctx.Process(target=_run, args=(fn, args, send), daemon=True)
        process.start()
        send.close()
        self._tasks.append((process, receive))

    def join(self) -> list[Any]:
        """Wait for every task; their return values in submission order (the first error is raised)."""
        values, error = [], None
        for process, receive in self._tasks:
            if process == "done":
                values.append(receive)
                continue
            try:
                kind, value = receive.recv()
            except EOFError:  # the process died without a word (killed, or os._exit)
                process.join()
                kind, value = "error", RuntimeError(f"a background task exited with status {process.exitcode}")
            process.join()
            if kind == "error" and error is None:
                error = value
            values.append(value if kind == "ok" else None)
        self._tasks = []
        if error is not None:
            raise error
        return values
