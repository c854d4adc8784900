"""Timers and machine facts for the benchmarks: best and median of N, peak memory, the machine.

The machine is noisy (2 shared cores): every timing is repeated and reported as the best (the
least disturbed run, the figure the tables and targets use) and the median of the repeats.
"""

from __future__ import annotations

import os
import platform
import resource
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy
import scipy


@dataclass(frozen=True)
class Timing:
    """Wall-clock seconds of ``repeat`` runs of the same work: best, median, all."""

    best: float
    median: float
    runs: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {**asdict(self), 'runs': list(self.runs)}


def time_repeated(work: Callable[[], object], repeat: int) -> tuple[Timing, object]:
    """Run ``work`` ``repeat`` times; its timings and the result of the last run."""
    runs = []
    result: object = None
    for _ in range(max(repeat, 1)):
        start = time.perf_counter()
        result = work()
        runs.append(time.perf_counter() - start)
    return Timing(min(runs), statistics.median(runs), tuple(runs)), result


def peak_rss_mib() -> float:
    """This process's peak resident set size so far (MiB; Linux reports ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo ('unknown' elsewhere)."""
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as handle:
            for line in handle:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return 'unknown'


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    return {
        'nproc': os.cpu_count(),
        'cpu': cpu_model(),
        'python': platform.python_version(),
        'numpy': numpy.__version__,
        'scipy': scipy.__version__,
        'platform': platform.platform(),
        'openblas_coretype': os.environ.get('OPENBLAS_CORETYPE', ''),
        'date': time.strftime('%Y-%m-%d %H:%M:%S'),
    }
