"""The ROS-graph benchmark hook: bench/ros_lockstep.py, when present, run in a private netns.

The script (written separately) is called as
``python -P bench/ros_lockstep.py --json OUT [--smoke]`` inside
``unshare -n sh -c 'ip link set lo up; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ...'`` (no DDS
packet leaves the machine) and is expected to write one JSON object to OUT; a ``table`` entry
(a list of text lines) in it is printed as the section's table. Absent script, a missing
``unshare`` or a failure make the section 'skipped' with the reason; the runner goes on.
"""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from bench.config import Config

SCRIPT = Path(__file__).with_name('ros_lockstep.py')
TIMEOUT_S = 900.0


def run(config: Config) -> dict[str, Any]:
    """Run the ROS lockstep benchmark if it exists; its JSON, or why not."""
    if not SCRIPT.exists():
        return {'status': 'skipped', 'reason': f'no {SCRIPT.name} (not written yet)'}
    if shutil.which('unshare') is None:
        return {'status': 'skipped', 'reason': 'no unshare: cannot make the loopback namespace'}
    with tempfile.TemporaryDirectory(prefix='bench-ros-') as folder:
        out = Path(folder, 'ros.json')
        inner = [sys.executable, '-P', str(SCRIPT), '--json', str(out)]
        if config.name == 'smoke':
            inner.append('--smoke')
        shell = ('ip link set lo up; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST '
                 + ' '.join(shlex.quote(part) for part in inner))
        try:
            done = subprocess.run(['unshare', '-n', 'sh', '-c', shell], capture_output=True,
                                  text=True, timeout=TIMEOUT_S, check=False)
        except subprocess.TimeoutExpired:
            return {'status': 'skipped', 'reason': f'timed out after {TIMEOUT_S:g} s'}
        if done.returncode != 0 or not out.exists():
            tail = ' | '.join(done.stderr.strip().splitlines()[-3:])
            return {'status': 'skipped', 'reason': f'exit {done.returncode}: {tail}'}
        result: dict[str, Any] = json.loads(out.read_text(encoding='utf-8'))
    result.setdefault('status', 'ok')
    return result
