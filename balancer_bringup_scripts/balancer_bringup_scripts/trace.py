"""The recorded time series of one run: what metrics, plots and bags are made from.

An offline simulation fills a :class:`Trace` directly; a bag is read back into one, so every
metric and plot works the same on both. One row per control period, at the sample instants t_k:
the state there, and the command held over [t_k, t_k + Ts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

SERIES: tuple[tuple[str, str, str], ...] = (
    ('t', 's', 'sample time'),
    ('q1', 'rad', 'true passive-joint angle (from the horizontal)'),
    ('q2', 'rad', 'true hip angle'),
    ('q1_dot', 'rad/s', 'true passive-joint velocity'),
    ('q2_dot', 'rad/s', 'true hip velocity'),
    ('q1_measured', 'rad', 'passive-joint angle as the encoder reports it (bias included)'),
    ('q2_measured', 'rad', 'hip angle as the encoder reports it'),
    ('q1_dot_estimated', 'rad/s', 'passive-joint velocity the controller used'),
    ('q2_dot_estimated', 'rad/s', 'hip velocity the controller used'),
    ('q2_ref', 'rad', 'commanded hip angle q2d'),
    ('q2_ref_dot', 'rad/s', 'commanded hip velocity'),
    ('q1_ref', 'rad', 'balanced q1 of q2_ref for the true robot (the q1 target)'),
    ('torque', 'N m', 'hip torque the control law asked for'),
    ('hip_torque', 'N m', 'hip torque applied to the joint (equals torque for an ideal source)'),
    ('voltage', 'V', 'motor voltage (zero without a motor model)'),
    ('current', 'A', 'motor current (zero without a motor model)'),
    ('saturated', '1', '1 where the servo voltage was at its limit'),
    ('late_commands', '1', 'commands so far that reached the plant after their step (real time)'),
    ('missing_commands', '1', 'steps so far integrated without their own command (real time)'),
    ('safe_state', '1', '1 where the command watchdog had put the actuator in its safe state'),
)
"""Name, unit and meaning of every column of a trace."""

MAX_STEPS = 1_000_000
"""Most control periods one run may have (duration / control_period): a trace is held in memory,
8 bytes per column per step, so 1e6 steps is 160 MB (and the offline simulator's buffers as much
again); 1000 s at the paper's 1 ms period. A longer experiment is several runs."""


def allocate_block(samples: int, *, zeros: bool = True) -> npt.NDArray[np.float64]:
    """Every column of a ``samples``-row trace, one row per column of :data:`SERIES`: one
    allocation, and what the offline simulator's compiled loop writes into directly.

    ``zeros=False`` leaves the values unset (``np.empty``), for a writer that fills every row it
    keeps: the offline simulator writes each sample's whole row and cuts the trace at the first
    row it did not write (zeroing 10 s of samples, 1.6 MB, took 40 us: a few % of a fallen run)."""
    shape = (len(SERIES), samples)
    return np.zeros(shape) if zeros else np.empty(shape)


@dataclass
class StepWindow:
    """A setpoint step to analyse: ``start`` to ``end`` (s), q2 from ``initial`` to ``target``."""

    start: float
    end: float
    initial: float
    target: float


@dataclass
class Trace:
    """Columns of :data:`SERIES` as float arrays of equal length, plus what the run was."""

    t: FloatArray
    q1: FloatArray
    q2: FloatArray
    q1_dot: FloatArray
    q2_dot: FloatArray
    q1_measured: FloatArray
    q2_measured: FloatArray
    q1_dot_estimated: FloatArray
    q2_dot_estimated: FloatArray
    q2_ref: FloatArray
    q2_ref_dot: FloatArray
    q1_ref: FloatArray
    torque: FloatArray
    hip_torque: FloatArray
    voltage: FloatArray
    current: FloatArray
    saturated: FloatArray
    late_commands: FloatArray
    missing_commands: FloatArray
    safe_state: FloatArray
    scenario: str = ''
    controller: str = ''
    fall_time: float | None = None
    """Time (s) at which the robot fell, or None."""
    fall_reason: str = ''
    step: StepWindow | None = None
    """The setpoint step the step metrics describe, if the command has one."""
    tracking_window: tuple[float, float] | None = None
    """Time window (s) of the tracking metrics; None means the whole run."""
    link_lengths: tuple[float, float] = (0.4, 0.6)
    """l1, l2 of the true robot (m), for stick diagrams."""
    extra: dict[str, str] = field(default_factory=dict)
    """Free-form description (imperfections, parameters), kept in bags as metadata."""

    def __post_init__(self) -> None:
        lengths = {len(getattr(self, name)) for name, _, _ in SERIES}
        if len(lengths) != 1:
            raise ValueError(f'trace columns differ in length: {sorted(lengths)}')

    def __len__(self) -> int:
        return len(self.t)

    @property
    def fell(self) -> bool:
        """Whether the robot fell during the run."""
        return self.fall_time is not None

    @classmethod
    def allocate(cls, samples: int, **meta: object) -> Trace:
        """A trace of ``samples`` rows of zeros, to be filled in place and cut by :meth:`head`;
        its columns are the rows of one block (:func:`allocate_block`)."""
        return cls.from_block(allocate_block(samples), **meta)

    @classmethod
    def from_block(cls, block: npt.NDArray[np.float64], **meta: object) -> Trace:
        """A trace whose columns are the rows of ``block`` (:data:`SERIES` order), no copy."""
        if block.ndim != 2 or len(block) != len(SERIES):
            raise ValueError(f'a trace block has {len(SERIES)} rows, got shape {block.shape}')
        columns = {name: row for (name, _, _), row in zip(SERIES, block, strict=True)}
        return cls(**columns, **meta)  # type: ignore[arg-type]

    def head(self, samples: int) -> Trace:
        """The first ``samples`` rows (e.g. up to a fall), sharing the metadata."""
        values = {item.name: getattr(self, item.name) for item in fields(self)}
        for name, _, _ in SERIES:
            values[name] = values[name][:samples]
        return Trace(**values)

    def window(self, start: float, end: float = math.inf) -> npt.NDArray[np.bool_]:
        """Boolean mask of the rows with start <= t <= end."""
        return (self.t >= start) & (self.t <= end)
