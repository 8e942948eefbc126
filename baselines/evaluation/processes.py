"""Worker processes that never outlive their runner (bottom of :mod:`baselines.evaluation`):
the multiprocessing contexts of the pools, the reaper every worker starts with (``kill -9`` of
the runner included: Linux ``PR_SET_PDEATHSIG`` and a thread watching the runner's PID), the
published worker PIDs the runner kills on an error or Ctrl-C.

Imports: the standard library only.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Iterable
from typing import Any

__all__ = [
    "ORPHAN_POLL_S",
    "die_with_runner",
    "kill_pids",
    "mp_context",
    "publish_pid",
    "single_worker_context",
]

#: How often a worker checks that its runner is alive, s.
ORPHAN_POLL_S = 0.5

def die_with_runner(runner_pid: int) -> None:
    """Make this worker process end when its runner does (``kill -9`` included): SIGKILL from
    the kernel when the parent (the runner, or the forkserver) dies (Linux), and a daemon
    thread that exits the process once ``runner_pid`` is gone (every platform). SIGINT is the
    runner's to handle: a terminal's Ctrl-C reaches the whole process group."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    with contextlib.suppress(ValueError):
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(ORPHAN_POLL_S)
            try:
                os.kill(runner_pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except OSError:
                pass
            if os.getppid() == 1:  # re-parented to init: whoever started us is gone
                os._exit(1)

    threading.Thread(target=watch, name="orphan-watch", daemon=True).start()


def publish_pid(slots: Any, slot_next: Any) -> int:
    """Take the next slot of ``slots`` (4 numbers per worker) and write this process's pid."""
    with slot_next.get_lock():
        i = int(slot_next.value)
        slot_next.value += 1
    slots[4 * i] = os.getpid()
    return i


def mp_context() -> Any:
    methods = mp.get_all_start_methods()
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["baselines.evaluation.workers", "tractor_gym.envs.tractor_avoid"])
        return ctx
    return mp.get_context("spawn")


def kill_pids(pids: Iterable[float]) -> None:
    """SIGKILL the worker processes ``pids`` (as they published them; 0: none)."""
    for pid in pids:
        if int(pid) > 0:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(int(pid), signal.SIGKILL)


def single_worker_context() -> Any:
    """The context of the one worker of a ``jobs == 1`` run: ``fork`` on Linux (the worker is
    this process as it is, e.g. with a test's monkeypatches, as an in-process run would be;
    nothing of torch's thread pools has started here yet), else :func:`mp_context`."""
    if sys.platform.startswith("linux"):
        return mp.get_context("fork")
    return mp_context()
