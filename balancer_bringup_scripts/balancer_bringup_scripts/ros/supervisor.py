"""The bringup's node processes: started with ``sys.executable -m``, watched, stopped with bounded
signals, and never left behind (each gets a parent-death signal: docs/failure.md).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from balancer_bringup_scripts.graph_params import (
    CONTROLLER,
    LINK,
    PLANT,
    REFERENCE,
    SENSORS,
)
from balancer_plant.lifetime import PARENT_ENV, START_GATE_ENV, START_LINE

MODULES = {PLANT: 'balancer_plant.ros.plant_node', SENSORS: 'balancer_control.ros.sensor_node',
           CONTROLLER: 'balancer_control.ros.controller_node',
           REFERENCE: 'balancer_bringup_scripts.ros.reference_node',
           LINK: 'balancer_plant.ros.link_node'}
"""The module each node runs from (``python -m``), by node name."""


class Children:
    """The node processes: started with sys.executable -m, stopped with bounded signals."""

    def __init__(self, params_file: Path, env: dict[str, str]) -> None:
        self.params_file = params_file
        self.env = env
        self.processes: dict[str, subprocess.Popen[bytes]] = {}
        self.halted: set[str] = set()
        """Nodes stopped on purpose before the others (:meth:`stop` with names): not dead."""

    def start(self, names: Sequence[str], extra: dict[str, list[str]] | None = None) -> None:
        """One process per node; ``extra`` ROS arguments (remappings) by node name. Each imports
        its modules and then waits at its start gate until :meth:`open_gate`."""
        for name in names:
            command = [sys.executable, '-m', MODULES[name], '--ros-args', '--params-file',
                       str(self.params_file), '-r', f'__node:={name}',
                       *(extra or {}).get(name, [])]
            env = {**self.env, PARENT_ENV: str(os.getpid()),  # the node dies with us
                   START_GATE_ENV: '1'}
            self.processes[name] = subprocess.Popen(command, env=env, stdin=subprocess.PIPE,
                                                    start_new_session=True)

    def open_gate(self) -> None:
        """Let every started node on the ROS domain (rclpy starts in each)."""
        for process in self.processes.values():
            if process.stdin is not None and not process.stdin.closed:
                with contextlib.suppress(OSError):  # a node that died: dead() reports it
                    process.stdin.write(f'{START_LINE}\n'.encode())
                    process.stdin.close()

    def dead(self) -> str:
        """'' while every node runs, else which one exited and how."""
        for name, process in self.processes.items():
            code = process.poll()
            if code is not None and name not in self.halted:
                return f'the {name} node exited with code {code}'
        return ''

    def stop(self, grace: float = 10.0, names: Sequence[str] = ()) -> None:
        """SIGTERM, wait; then SIGKILL: no process outlives the bringup. Only the nodes
        ``names``, if given (they then no longer count as dead).

        A running node stops on SIGTERM as on Ctrl-C (spin.STOP_SIGNALS); a node still importing
        its modules ends quietly on it, where SIGINT would print a KeyboardInterrupt traceback.
        """
        self.halted.update(names)
        for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 3.0)):
            alive = [process for name, process in self.processes.items()
                     if process.poll() is None and (name in names or not names)]
            if not alive:
                return
            for process in alive:
                process.send_signal(sig)
            deadline = time.monotonic() + wait
            for process in alive:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    process.wait(max(deadline - time.monotonic(), 0.01))
