"""How timely the commands of a recorded run were: latencies and late/missing counts.

Read from a bag's /plant_status (``command_latencies``, ``late_commands``, ``missing_commands``):
a latency is the plant's wall time from publishing a step's /joint_states to receiving the
/hip_command that answers it, for every command that arrived (late ones included), so the
figures describe the graph as the plant saw it, in lockstep and in real-time mode alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from balancer_bringup_scripts.bag import BagError, open_bag
from balancer_plant.stepping import late_summary
from balancer_plant.topics import PLANT_STATUS


@dataclass(frozen=True)
class CommandTiming:
    """Command latencies (s), the integrated steps, and the plant's final late/missing counts."""

    latency: npt.NDArray[np.float64]
    """One entry per command received, in the order they arrived."""
    steps: int
    """Integrated steps (statuses other than the final fall or fault report)."""
    late: int
    """Commands that arrived after their step was integrated (real-time mode)."""
    missing: int
    """Steps no command answered at all (real-time mode: lost or never sent)."""
    late_histogram: tuple[int, ...] = ()
    """Commands by periods late: index i counts those i periods late (real-time mode)."""

    @property
    def late_or_missing_fraction(self) -> float:
        """Share of the steps integrated without their own command in time (late or none)."""
        return (self.late + self.missing) / self.steps if self.steps else math.nan

    def percentile_ms(self, q: float) -> float:
        """The q-th percentile (0-100) of the latencies (ms); NaN if no command arrived."""
        return float(np.percentile(self.latency, q) * 1e3) if len(self.latency) else math.nan

    def summary(self) -> dict[str, Any]:
        """The figures as a JSON-ready mapping."""
        return {'steps': self.steps, 'commands': len(self.latency), 'late': self.late,
                'missing': self.missing, 'late_histogram': list(self.late_histogram),
                'late_or_missing_fraction': self.late_or_missing_fraction,
                'latency_p50_ms': self.percentile_ms(50), 'latency_p99_ms': self.percentile_ms(99),
                'latency_max_ms': self.percentile_ms(100)}


    def describe(self) -> str:
        """One line for a person ('' for a run without latencies, such as an offline bag)."""
        if not len(self.latency):
            return ''
        return (f'latency p50 {self.percentile_ms(50):.3f} ms, p99 {self.percentile_ms(99):.3f} '
                f'ms, max {self.percentile_ms(100):.3f} ms over {len(self.latency)} commands; '
                f'{self.late + self.missing} of {self.steps} steps without their own command in '
                f'time ({100 * self.late_or_missing_fraction:.2f} %): {self.late} late, '
                f'{self.missing} never came{self.lateness()}')

    def lateness(self) -> str:
        """'; lateness: 1990 in time, ...' from the histogram ('' without one)."""
        if not self.late_histogram:
            return ''
        return f'; lateness: {late_summary(list(self.late_histogram))}'


def read_command_timing(folder: Path) -> CommandTiming:
    """The command timing of a recorded run (bags written offline have no latencies)."""
    latency: list[float] = []
    steps = 0
    last: Any = None
    with open_bag(folder) as reader:
        wanted = [c for c in reader.connections if c.topic == PLANT_STATUS]
        if not wanted:
            raise BagError(f'{folder}: no {PLANT_STATUS} to read the command timing from')
        for connection, _, raw in reader.messages(connections=wanted):
            status: Any = reader.deserialize(raw, connection.msgtype)
            last = status
            latency.extend(float(v) for v in getattr(status, 'command_latencies', ()))
            steps += not (status.fallen or status.fault)
    return CommandTiming(np.asarray(latency, dtype=np.float64), steps,
                         0 if last is None else int(last.late_commands),
                         0 if last is None else int(last.missing_commands),
                         tuple(int(v) for v in getattr(last, 'late_histogram', ())))
