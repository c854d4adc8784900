"""A node process that starts when its bringup says so and dies with it, even when it is killed.

The bringup names itself in :data:`PARENT_ENV`; a node started with it asks the kernel for a
parent-death signal (Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``), then checks that the parent is
still the one named (it may have died before the request). With :data:`START_GATE_ENV` set, the
node imports its modules and then waits for the line ``go`` on its stdin before rclpy starts: the
bringup starts its processes first and looks for another graph on the domain while they import
(seconds on a small machine), and only then lets them on the domain. Without the variables, or
off Linux, nothing happens: a node started by hand lives on its own and starts at once.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
from typing import TextIO

PARENT_ENV = 'BALANCER_PARENT_PID'
"""Environment variable holding the pid of the process a node must not outlive."""
START_GATE_ENV = 'BALANCER_START_GATE'
"""Environment variable: set (to 1), the node waits for ``go`` on stdin before rclpy starts."""
START_LINE = 'go'
"""The line that lets a gated node start."""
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


def wait_at_start_gate(environ: dict[str, str] | None = None,
                       stream: TextIO | None = None) -> bool:
    """With :data:`START_GATE_ENV` set, block until the bringup writes ``go`` on stdin (True)
    or closes it without (False: the bringup stops, the node must not start); True at once
    without the variable."""
    if not (os.environ if environ is None else environ).get(START_GATE_ENV):
        return True
    return (sys.stdin if stream is None else stream).readline().strip() == START_LINE
