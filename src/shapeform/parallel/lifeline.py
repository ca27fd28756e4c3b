"""A worker process's tie to the process that started its pool.

``bind_to_parent(pid)`` runs in every worker of a ``ProcessExecutor`` (its pool's
initializer). From then on the worker

- ignores SIGINT: Ctrl-C reaches the whole process group, and it is the parent's to
  handle (it stops the pool and prints one line); a worker would print a traceback;
- dies when the pool's parent dies, however it dies (SIGKILL included): on Linux
  ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` ties it to the process that forked it (the
  forkserver), and a daemon thread waits on the parent's ``pidfd`` (Linux 5.3+; else it
  polls the parent every 0.5 s) and ends the worker at once when the parent is gone, so no
  worker outlives its run as an orphan.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import select
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1


def _pdeathsig() -> None:
    """Ask Linux to SIGKILL this process when the process that forked it exits."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie (dead, not yet reaped) counts as dead
        with open(f"/proc/{pid}/stat", "rb") as handle:
            return handle.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except (OSError, IndexError):
        return True


def _watch(pid: int) -> None:
    """Return when process ``pid`` has exited."""
    pidfd_open = getattr(os, "pidfd_open", None)
    if pidfd_open is not None:
        try:
            fd = pidfd_open(pid)
        except OSError:  # already gone, or no pidfd in this kernel
            fd = None
            if not _alive(pid):
                return
        if fd is not None:
            select.select([fd], [], [])
            return
    while _alive(pid):
        time.sleep(0.5)


def _exit_with(pid: int) -> None:
    _watch(pid)
    os._exit(1)


def bind_to_parent(pid: int) -> None:
    """Make this worker ignore SIGINT and exit when process ``pid`` exits."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _pdeathsig()
    threading.Thread(target=_exit_with, args=(pid,), name="shapeform-lifeline",
                     daemon=True).start()
