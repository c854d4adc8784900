"""A node process that dies with the bringup that started it, even when the bringup is killed.

The bringup names itself in :data:`PARENT_ENV`; a node started with it asks the kernel for a
parent-death signal (Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``), then checks that the parent is
still the one named (it may have died before the request). Without the variable, or off Linux,
nothing happens: a node started by hand lives on its own.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys

PARENT_ENV = 'BALANCER_PARENT_PID'
"""Environment variable holding the pid of the process a node must not outlive."""
PR_SET_PDEATHSIG = 1
"""prctl option: the signal this process gets when its parent thread exits (linux/prctl.h)."""


def die_with_parent(environ: dict[str, str] | None = None) -> bool:
    """Arrange to be killed when the parent named in :data:`PARENT_ENV` exits; exit at once if
    it has already gone. True when the parent-death signal was set."""
    value = (os.environ if environ is None else environ).get(PARENT_ENV, '')
    if not value.isdigit() or not sys.platform.startswith('linux'):
        return False
    libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
        return False
    if os.getppid() != int(value):  # the parent died before the request: follow it now
        os._exit(3)
    return True
