"""Metrics of one run, computed from its :class:`Trace` alone (offline or read back from a bag).

Angles are reported in degrees, times in s; everything comes from the plant's TRUE state unless
its name ends in ``_measured``. The definitions below are the project's choices, made to put
numbers on what Sect. 7.1 describes (about 1.2 s to straighten; first a move the wrong way).

* Step metrics look at ``trace.step`` and at the samples with step.start <= t <= step.end only;
  all are None when the trace has no step. A row holds the command over [t_k, t_k + Ts), so when
  the run goes on past a window's end, the row at t = end belongs to the next command and is left
  out (this holds for the tracking window too).
* ``settling_time_q2_s``: from step.start until q2 enters, and stays in up to step.end, a band of
  ``SETTLING_BAND`` (2 %) of |target - initial| around target; the entry instant is interpolated
  linearly between samples. None (not settled) if the last sample of the window is outside the
  band, or if the robot fell before step.end.
* ``settling_time_s``: the later of the q2 and q1 settling times. q1's own step goes from the
  q1 target before the step (q1_ref at the last sample before step.start; if the step starts
  with the trace, the true q1 at its first sample, where the robot is balanced) to q1_ref at the
  last sample of the window, with a 2 % band of that q1 step (of the q2 step if the q1 step is
  zero). None if either has not settled.
* ``overshoot_q2_deg``: max over the window of sign(target - initial) (q2 - target), clipped at 0.
* ``wrong_way_q2_deg``: the initial motion against the command (Sect. 7.1): max over the window of
  -sign(target - initial) (q2 - initial), clipped at 0.
* ``steady_state_error_q1_deg`` / ``_q2_deg``: signed mean of q1 - q1_ref and q2 - q2_ref over the
  tail of the step window (of the whole run without a step): its last min(0.5 s, 10 % of its
  length). None if the robot fell before the window's end or the tail holds no sample.
  The ``*_measured`` variants use q1_measured, q2_measured against the same references: what a
  biased encoder reports.
* ``tracking_rms_q2_deg`` / ``tracking_max_q2_deg``: RMS and max of |q2 - q2_ref| over
  ``trace.tracking_window`` (the whole run when None); None without a sample there.
* ``peak_torque_nm``: max |hip_torque|; ``peak_voltage_v``: max |voltage|; ``saturated_fraction``:
  mean of the saturated column (0..1); all over the whole trace, None if it is empty.
* ``fell``: ``trace.fell``; ``fall_time_s``: ``trace.fall_time`` (None if it did not fall).
* ``late_commands`` / ``missing_commands``: the plant's counts at the last row (real-time mode,
  or offline behind a faulty link; 0 otherwise): commands that arrived after their step was
  integrated, steps integrated without their own command. None if the trace is empty.
* ``safe_state_time_s``: the first t at which the command watchdog had the actuator in its safe
  state; None if it never tripped.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from balancer_bringup_scripts.trace import FloatArray, StepWindow, Trace
from balancer_plant.errors import BalancerError

SETTLING_BAND = 0.02
"""Half-width of the settling band, as a fraction of the step size."""
STEADY_TAIL_S = 0.5
"""Longest tail (s) of the window that the steady-state errors average over."""
STEADY_TAIL_FRACTION = 0.1
"""Largest fraction of the window that the steady-state errors average over."""

BoolArray = npt.NDArray[np.bool_]

CHECKED_COLUMNS = ('t', 'q1', 'q2', 'q1_measured', 'q2_measured', 'q1_ref', 'q2_ref',
                   'hip_torque', 'voltage', 'saturated')
"""The trace columns the metrics read; each must be finite."""


class MetricsError(BalancerError, ValueError):
    """A trace cannot be measured: a non-finite column, or a malformed step or tracking window."""


@dataclass(frozen=True)
class RunMetrics:
    """The metrics of one run; the field names are the JSON keys (see the module docstring)."""

    settling_time_q2_s: float | None
    settling_time_s: float | None
    overshoot_q2_deg: float | None
    wrong_way_q2_deg: float | None
    peak_torque_nm: float | None
    steady_state_error_q1_deg: float | None
    steady_state_error_q2_deg: float | None
    tracking_rms_q2_deg: float | None
    tracking_max_q2_deg: float | None
    fell: bool
    steady_state_error_q1_measured_deg: float | None
    steady_state_error_q2_measured_deg: float | None
    peak_voltage_v: float | None
    saturated_fraction: float | None
    fall_time_s: float | None
    late_commands: int | None = None
    missing_commands: int | None = None
    safe_state_time_s: float | None = None

    def as_dict(self) -> dict[str, float | bool | None]:
        """The metrics as a JSON-ready mapping (None stays None)."""
        return asdict(self)


ROWS: tuple[tuple[str, str, str, str], ...] = (
    ('settling_time_q2_s', 'settling time, q2 (2 %)', 's', 'not settled'),
    ('settling_time_s', 'settling time, q1 and q2', 's', 'not settled'),
    ('overshoot_q2_deg', 'overshoot, q2', 'deg', '—'),
    ('wrong_way_q2_deg', 'wrong-way motion, q2', 'deg', '—'),
    ('peak_torque_nm', 'peak hip torque', 'N m', '—'),
    ('steady_state_error_q1_deg', 'steady-state error, q1', 'deg', '—'),
    ('steady_state_error_q2_deg', 'steady-state error, q2', 'deg', '—'),
    ('steady_state_error_q1_measured_deg', 'steady-state error, q1 measured', 'deg', '—'),
    ('steady_state_error_q2_measured_deg', 'steady-state error, q2 measured', 'deg', '—'),
    ('tracking_rms_q2_deg', 'tracking error RMS, q2', 'deg', '—'),
    ('tracking_max_q2_deg', 'tracking error max, q2', 'deg', '—'),
    ('peak_voltage_v', 'peak motor voltage', 'V', '—'),
    ('saturated_fraction', 'time at voltage limit', 'fraction', '—'),
    ('fell', 'fell', '', '—'),
    ('fall_time_s', 'fall time', 's', '—'),
    ('late_commands', 'late commands', '', '—'),
    ('missing_commands', 'missing commands', '', '—'),
    ('safe_state_time_s', 'safe state (watchdog) from', 's', '—'),
)
"""Table rows: metric key, label, unit, and what to print for None."""


def compute_metrics(trace: Trace) -> RunMetrics:
    """The metrics of a run (definitions in the module docstring), from its columns and metadata."""
    _check_trace(trace)
    step = trace.step
    if step is not None:
        _check_step(step)
    settling_q2, settling, overshoot, wrong_way = _step_metrics(trace)
    tail = _steady_tail(trace)
    tracking = _tracking_error(trace)
    return RunMetrics(
        settling_time_q2_s=settling_q2,
        settling_time_s=settling,
        overshoot_q2_deg=overshoot,
        wrong_way_q2_deg=wrong_way,
        peak_torque_nm=_peak(trace.hip_torque),
        steady_state_error_q1_deg=_mean_deg(trace.q1 - trace.q1_ref, tail),
        steady_state_error_q2_deg=_mean_deg(trace.q2 - trace.q2_ref, tail),
        tracking_rms_q2_deg=None if tracking is None else _deg(np.sqrt(np.mean(tracking**2))),
        tracking_max_q2_deg=None if tracking is None else _deg(np.max(tracking)),
        fell=trace.fell,
        steady_state_error_q1_measured_deg=_mean_deg(trace.q1_measured - trace.q1_ref, tail),
        steady_state_error_q2_measured_deg=_mean_deg(trace.q2_measured - trace.q2_ref, tail),
        peak_voltage_v=_peak(trace.voltage),
        saturated_fraction=float(np.mean(trace.saturated)) if len(trace) else None,
        fall_time_s=trace.fall_time,
        late_commands=int(trace.late_commands[-1]) if len(trace) else None,
        missing_commands=int(trace.missing_commands[-1]) if len(trace) else None,
        safe_state_time_s=_first_time(trace, trace.safe_state > 0.5),
    )


def format_table(rows: list[tuple[str, RunMetrics]]) -> str:
    """A plain-text table: one column per run label, one row per metric with its unit."""
    lines = []
    for key, label, unit, none_text in ROWS:
        cells = [f'{label} ({unit})' if unit else label]
        cells += [_format_value(getattr(metrics, key), none_text) for _, metrics in rows]
        lines.append(cells)
    return text_table(['metric', *(label for label, _ in rows)], lines)


def text_table(header: list[str], lines: list[list[str]]) -> str:
    """A plain-text table: the first column left-aligned, the others right-aligned."""
    lines = [header, *lines]
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    text = [' | '.join(cell.ljust(w) if i == 0 else cell.rjust(w)
                       for i, (cell, w) in enumerate(zip(line, widths, strict=True))).rstrip()
            for line in lines]
    text.insert(1, '-+-'.join('-' * w for w in widths))
    return '\n'.join(text)


def _format_value(value: float | bool | None, none_text: str) -> str:
    """One table cell: 3 decimals, yes/no, or ``none_text`` for None."""
    if value is None:
        return none_text
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, int):
        return str(value)
    return f'{round(value, 3) + 0.0:.3f}'  # + 0.0: no '-0.000'


def _check_trace(trace: Trace) -> None:
    """Refuse what would give NaNs or nonsense: non-finite columns, unordered t, bad windows."""
    for name in CHECKED_COLUMNS:
        column: FloatArray = getattr(trace, name)
        bad = np.flatnonzero(~np.isfinite(column))
        if bad.size:
            where = f'at t = {trace.t[bad[0]]:.4g} s' if np.isfinite(trace.t[bad[0]]) else ''
            raise MetricsError(f'trace column {name!r} has a non-finite value '
                               f'({column[bad[0]]}) in row {bad[0]} {where}'.rstrip())
    if np.any(np.diff(trace.t) < 0):
        raise MetricsError('trace column \'t\' is not in increasing time order')
    window = trace.tracking_window
    if window is not None and not (math.isfinite(window[0]) and window[0] <= window[1]):
        raise MetricsError(f'tracking_window must be [start, end] with start <= end, got {window}')


def _check_step(step: StepWindow) -> None:
    """A step window must be finite, ordered in time and of nonzero size."""
    values = (step.start, step.end, step.initial, step.target)
    if not all(math.isfinite(v) for v in values):
        raise MetricsError(f'step: every field must be finite, got {step}')
    if step.end < step.start:
        raise MetricsError(f'step.end ({step.end} s) is before step.start ({step.start} s)')
    if step.target == step.initial:
        raise MetricsError(f'step.target equals step.initial ({step.initial} rad): '
                           'a step of zero size has no settling band')


def _step_metrics(trace: Trace) -> tuple[float | None, float | None, float | None, float | None]:
    """Settling times (q2; q1 and q2), overshoot and wrong-way motion of the step (Sect. 7.1)."""
    step = trace.step
    if step is None:
        return None, None, None, None
    mask = _span(trace, step.start, step.end)
    if not np.any(mask):
        return None, None, None, None
    t, q2 = trace.t[mask], trace.q2[mask]
    size = step.target - step.initial
    direction = math.copysign(1.0, size)
    overshoot = _deg(max(float(np.max(direction * (q2 - step.target))), 0.0))
    wrong_way = _deg(max(float(np.max(-direction * (q2 - step.initial))), 0.0))
    if trace.fall_time is not None and trace.fall_time <= step.end:
        return None, None, overshoot, wrong_way
    band_q2 = SETTLING_BAND * abs(size)
    settling_q2 = _settling_time(t, q2 - step.target, band_q2, step.start)
    before = np.flatnonzero(trace.t < step.start)
    q1_initial = trace.q1_ref[before[-1]] if before.size else trace.q1[mask][0]
    q1_target = trace.q1_ref[mask][-1]
    band_q1 = SETTLING_BAND * abs(q1_target - q1_initial) or band_q2
    settling_q1 = _settling_time(t, trace.q1[mask] - q1_target, band_q1, step.start)
    settling = None if settling_q2 is None or settling_q1 is None else max(settling_q1, settling_q2)
    return settling_q2, settling, overshoot, wrong_way


def _span(trace: Trace, start: float, end: float) -> BoolArray:
    """Rows of the window [start, end], without the row at ``end`` if the run goes on past it."""
    mask = trace.window(start, end)
    if len(trace) and trace.t[-1] > end:
        mask &= trace.t < end
    return mask


def _settling_time(t: FloatArray, error: FloatArray, band: float, start: float) -> float | None:
    """Time from ``start`` until |error| enters the band for good, interpolated; None if never."""
    outside = np.flatnonzero(np.abs(error) > band)
    if not outside.size:
        return float(t[0] - start)
    last = int(outside[-1])
    if last == len(t) - 1:
        return None
    e_out, e_in = abs(float(error[last])), abs(float(error[last + 1]))
    fraction = (e_out - band) / (e_out - e_in)
    return float(t[last] + fraction * (t[last + 1] - t[last]) - start)


def _steady_tail(trace: Trace) -> BoolArray | None:
    """Rows of the steady-state tail: the last min(0.5 s, 10 %) of the step window or the run."""
    if not len(trace):
        return None
    step = trace.step
    start, end = (step.start, step.end) if step is not None else (trace.t[0], trace.t[-1])
    if trace.fall_time is not None and trace.fall_time <= end:
        return None
    length = min(STEADY_TAIL_S, STEADY_TAIL_FRACTION * (end - start))
    mask = _span(trace, end - length, end)
    return mask if np.any(mask) else None


def _tracking_error(trace: Trace) -> FloatArray | None:
    """|q2 - q2_ref| over the tracking window (whole run when None); None without a sample."""
    window = trace.tracking_window
    mask = _span(trace, *window) if window is not None else np.ones(len(trace), dtype=bool)
    if not np.any(mask):
        return None
    return np.abs(trace.q2[mask] - trace.q2_ref[mask])


def _mean_deg(error: FloatArray, mask: BoolArray | None) -> float | None:
    return None if mask is None else _deg(np.mean(error[mask]))


def _first_time(trace: Trace, mask: BoolArray) -> float | None:
    """The time of the first row where ``mask`` holds, or None."""
    rows = np.flatnonzero(mask)
    return float(trace.t[rows[0]]) if rows.size else None


def _peak(column: FloatArray) -> float | None:
    return float(np.max(np.abs(column))) if len(column) else None


def _deg(value: float | np.floating[Any]) -> float:
    return math.degrees(float(value))
