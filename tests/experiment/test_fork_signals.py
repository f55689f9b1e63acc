"""Forked workers under a submitit job: the trainer there has Python handlers for SIGTERM (ignored,
"bypassed") and SIGUSR2 (requeue). The validation pool's workers and evaluate.py's background
writers must not inherit them: a worker that ignores SIGTERM outlives ``Pool.terminate`` and the
pool's join waits for ever (CI once hung that way in the submitit sweep test).

The parent's handlers are installed in a child Python (``_PARENT``) so that pytest's own stay as
they are; it is killed (SIGKILL, which no handler can bypass) if it hangs."""

from __future__ import annotations

import subprocess
import sys

import pytest

_PARENT = r"""
import json, signal, sys
from types import SimpleNamespace

import shepherd.experiment.evaluation as ev
from shepherd.experiment.background import Background

def bypass(signum, frame):  # submitit's SIGTERM handler: log and carry on
    pass

signal.signal(signal.SIGTERM, bypass)
signal.signal(signal.SIGUSR2, bypass)

def handlers():
    name = lambda h: {signal.SIG_DFL: "default", signal.SIG_IGN: "ignore"}.get(h, "python")
    return name(signal.getsignal(signal.SIGTERM)), name(signal.getsignal(signal.SIGUSR2))

class Job:  # what _run_forked asks of a batch job
    n_batches, name, progress, counter = 4, "signals", False, None
    scenario = SimpleNamespace(horizon_steps=1)
    def __call__(self, i):
        return handlers()

pool = set()
for _ in range(int(sys.argv[1])):
    pool.update(ev._run_forked(Job(), 2))
bg = Background(enabled=True)
bg.submit(handlers)
print(json.dumps({"pool": sorted(pool), "background": bg.join()[0], "parent": handlers()}))
"""


@pytest.mark.slow  # forked workers sent signals
def test_forked_workers_take_default_sigterm_and_ignore_usr2_and_the_pool_always_ends() -> None:
    # 40 pools: before the workers reset their handlers, this hung within the first few dozen
    out = subprocess.run([sys.executable, "-c", _PARENT, "40"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    import json

    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["pool"] == [["default", "ignore"]], got
    assert got["background"] == ["default", "ignore"], got
    assert got["parent"] == ["python", "python"], "the parent keeps its handlers"
