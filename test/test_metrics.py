"""Run metrics on synthetic traces whose values are known in closed form, and on a real run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from balancer_bringup_scripts.metrics import MetricsError, RunMetrics, compute_metrics, format_table
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import FloatArray, StepWindow, Trace
from balancer_plant.errors import BalancerError

DT = 0.001
INITIAL, TARGET = -math.pi / 2, 0.0
Q1_INITIAL, Q1_TARGET = math.radians(110.0), math.pi / 2

KEYS = ['settling_time_q2_s', 'settling_time_s', 'overshoot_q2_deg', 'wrong_way_q2_deg',
        'peak_torque_nm', 'steady_state_error_q1_deg', 'steady_state_error_q2_deg',
        'tracking_rms_q2_deg', 'tracking_max_q2_deg', 'fell',
        'steady_state_error_q1_measured_deg', 'steady_state_error_q2_measured_deg',
        'peak_voltage_v', 'saturated_fraction', 'fall_time_s', 'late_commands',
        'missing_commands', 'safe_state_time_s']


def times(duration: float) -> FloatArray:
    """Sample instants 0, DT, ..., duration."""
    samples: int = round(duration / DT) + 1
    return np.arange(samples, dtype=np.float64) * DT


def make_trace(t: FloatArray, meta: dict[str, object] | None = None,
               **columns: FloatArray | float) -> Trace:
    """A trace on ``t`` with the given columns filled (measured angles copy the true ones)."""
    trace = Trace.allocate(len(t), **(meta or {}))
    trace.t[:] = t
    for name, value in columns.items():
        getattr(trace, name)[:] = value
    for name in ('q1', 'q2'):
        if f'{name}_measured' not in columns:
            getattr(trace, f'{name}_measured')[:] = getattr(trace, name)
    return trace


def exponential_step(a: float, b: float, duration: float = 5.0) -> Trace:
    """q2 and q1 approach their targets as exp(-a t) and exp(-b t), step at t = 0."""
    t = times(duration)
    q2 = TARGET + (INITIAL - TARGET) * np.exp(-a * t)
    q1 = Q1_TARGET + (Q1_INITIAL - Q1_TARGET) * np.exp(-b * t)
    step = StepWindow(start=0.0, end=duration, initial=INITIAL, target=TARGET)
    return make_trace(t, {'step': step}, q1=q1, q2=q2, q2_ref=TARGET, q1_ref=Q1_TARGET)


def shaped_step(direction: float, dip_deg: float, overshoot_deg: float) -> Trace:
    """A dip against the command (peak at 0.1 s), a cosine blend, an overshoot bump (at 1.2 s)."""
    t = times(3.0)
    size = direction * math.pi / 2
    dip, bump = math.radians(dip_deg), math.radians(overshoot_deg)
    u = np.zeros_like(t)
    u[t < 0.2] = -dip / abs(size) * np.sin(math.pi * t[t < 0.2] / 0.2) ** 2
    blend = (t >= 0.3) & (t < 1.0)
    u[blend] = (1 - np.cos(math.pi * (t[blend] - 0.3) / 0.7)) / 2
    u[t >= 1.0] = 1.0
    bumped = (t >= 1.0) & (t < 1.4)
    u[bumped] += bump / abs(size) * np.sin(math.pi * (t[bumped] - 1.0) / 0.4) ** 2
    q2 = size * u
    step = StepWindow(start=0.0, end=3.0, initial=0.0, target=size)
    return make_trace(t, {'step': step}, q2=q2, q2_ref=size, q1=1.0, q1_ref=1.0)


def test_exponential_settling_times_are_ln50_over_rate() -> None:
    metrics = compute_metrics(exponential_step(a=4.0, b=2.5))
    assert metrics.settling_time_q2_s == pytest.approx(math.log(50) / 4.0, abs=1e-5)
    assert metrics.settling_time_s == pytest.approx(math.log(50) / 2.5, abs=1e-5)
    assert metrics.overshoot_q2_deg == 0.0
    assert metrics.wrong_way_q2_deg == 0.0
    slower_q2 = compute_metrics(exponential_step(a=2.0, b=3.0))
    assert slower_q2.settling_time_s == pytest.approx(math.log(50) / 2.0, abs=1e-5)


def test_settling_time_is_measured_from_a_later_step_start() -> None:
    t = times(4.0)
    late = t >= 1.0
    q2 = np.full_like(t, INITIAL)
    q2[late] = TARGET + (INITIAL - TARGET) * np.exp(-3.0 * (t[late] - 1.0))
    q1 = np.full_like(t, Q1_INITIAL)
    q1[late] = Q1_TARGET + (Q1_INITIAL - Q1_TARGET) * np.exp(-2.0 * (t[late] - 1.0))
    q1_ref = np.where(late, Q1_TARGET, Q1_INITIAL)
    step = StepWindow(start=1.0, end=4.0, initial=INITIAL, target=TARGET)
    metrics = compute_metrics(make_trace(t, {'step': step}, q1=q1, q2=q2, q1_ref=q1_ref))
    assert metrics.settling_time_q2_s == pytest.approx(math.log(50) / 3.0, abs=1e-5)
    assert metrics.settling_time_s == pytest.approx(math.log(50) / 2.0, abs=1e-5)


@pytest.mark.parametrize('direction', [1.0, -1.0])
def test_dip_and_overshoot_of_known_size(direction: float) -> None:
    metrics = compute_metrics(shaped_step(direction, dip_deg=7.0, overshoot_deg=5.0))
    assert metrics.wrong_way_q2_deg == pytest.approx(7.0, abs=1e-9)
    assert metrics.overshoot_q2_deg == pytest.approx(5.0, abs=1e-9)
    # The bump 5 sin^2(pi (t - 1) / 0.4) deg leaves the 1.8 deg band (2 % of 90 deg) for good at:
    leave = 1.0 + 0.4 / math.pi * (math.pi - math.asin(math.sqrt(1.8 / 5.0)))
    assert metrics.settling_time_q2_s == pytest.approx(leave, abs=1e-5)


def test_not_settled_is_none() -> None:
    metrics = compute_metrics(exponential_step(a=0.5, b=2.0))  # exp(-2.5) = 8 % > 2 % at the end
    assert metrics.settling_time_q2_s is None
    assert metrics.settling_time_s is None
    q1_slow = compute_metrics(exponential_step(a=4.0, b=0.5))
    assert q1_slow.settling_time_q2_s is not None
    assert q1_slow.settling_time_s is None


def test_no_step_means_no_step_metrics_and_constant_offsets_are_steady_errors() -> None:
    t = times(3.0)
    q2_ref = 0.3 * np.sin(t)
    q1_ref = 1.5 + 0.1 * t
    bias1, bias2 = math.radians(0.5), math.radians(-0.25)
    trace = make_trace(t, q2_ref=q2_ref, q2=q2_ref + math.radians(2.0), q1_ref=q1_ref,
                       q1=q1_ref - math.radians(1.0),
                       q1_measured=q1_ref - math.radians(1.0) + bias1,
                       q2_measured=q2_ref + math.radians(2.0) + bias2)
    metrics = compute_metrics(trace)
    for key in KEYS[:4]:
        assert getattr(metrics, key) is None
    assert metrics.steady_state_error_q1_deg == pytest.approx(-1.0)
    assert metrics.steady_state_error_q2_deg == pytest.approx(2.0)
    assert metrics.steady_state_error_q1_measured_deg == pytest.approx(-0.5)
    assert metrics.steady_state_error_q2_measured_deg == pytest.approx(1.75)
    assert metrics.tracking_rms_q2_deg == pytest.approx(2.0)


@pytest.mark.parametrize(('duration', 'tail'), [(5.0, 0.5), (20.0, 0.5), (2.0, 0.2)])
def test_steady_state_error_averages_over_the_documented_tail(duration: float,
                                                              tail: float) -> None:
    t = times(duration)
    error = np.radians(t)  # 1 deg/s: the mean over [duration - tail, duration] is its midpoint
    step = StepWindow(start=0.0, end=duration, initial=INITIAL, target=TARGET)
    trace = make_trace(t, {'step': step}, q2=TARGET + error, q1=Q1_TARGET, q1_ref=Q1_TARGET)
    expected = duration - tail / 2
    assert compute_metrics(trace).steady_state_error_q2_deg == pytest.approx(expected, abs=1e-6)


def test_sine_tracking_error_has_rms_amplitude_over_root_two_inside_the_window() -> None:
    t = times(30.0)
    q2_ref = math.radians(45.0) * np.sin(2 * math.pi * 0.2 * t)
    inside = (t >= 10.0) & (t <= 20.0)
    amplitude = np.where(inside, math.radians(3.0), math.radians(30.0))
    trace = make_trace(t, {'tracking_window': (10.0, 20.0)}, q2_ref=q2_ref,
                       q2=q2_ref + amplitude * np.sin(2 * math.pi * 1.0 * t))
    metrics = compute_metrics(trace)
    assert metrics.tracking_rms_q2_deg == pytest.approx(3.0 / math.sqrt(2), rel=1e-4)
    assert metrics.tracking_max_q2_deg == pytest.approx(3.0, rel=1e-4)


def test_the_row_at_a_window_end_belongs_to_the_next_command() -> None:
    t = times(10.0)
    q2_ref = np.where(t < 5.0, TARGET, INITIAL)  # a new step at 5 s, held from the 5 s row on
    step = StepWindow(start=0.0, end=5.0, initial=INITIAL, target=TARGET)
    trace = make_trace(t, {'step': step, 'tracking_window': (0.0, 5.0)}, q2=TARGET,
                       q2_ref=q2_ref, q1=Q1_TARGET, q1_ref=Q1_TARGET)
    metrics = compute_metrics(trace)
    assert metrics.steady_state_error_q2_deg == 0.0
    assert metrics.tracking_max_q2_deg == 0.0
    assert metrics.settling_time_q2_s == 0.0


def test_whole_trace_peaks_and_saturated_fraction() -> None:
    t = times(2.0)
    torque = 0.5 * np.sin(2 * math.pi * t)
    torque[700] = -3.25
    saturated = (np.arange(len(t)) % 4 == 0).astype(float)
    trace = make_trace(t, hip_torque=torque, voltage=-12.0 * saturated, saturated=saturated)
    metrics = compute_metrics(trace)
    assert metrics.peak_torque_nm == pytest.approx(3.25)
    assert metrics.peak_voltage_v == pytest.approx(12.0)
    assert metrics.saturated_fraction == pytest.approx(np.count_nonzero(saturated) / len(t))
    assert not metrics.fell
    assert metrics.fall_time_s is None


def test_a_fall_propagates_and_voids_settling_and_steady_state() -> None:
    t = times(0.3)
    q2 = INITIAL - math.radians(40.0) * np.sin(math.pi * t / 0.6)  # dips 40 deg then falls
    step = StepWindow(start=0.0, end=5.0, initial=INITIAL, target=TARGET)
    trace = make_trace(t, {'step': step, 'fall_time': 0.301, 'fall_reason': 'hip'}, q2=q2,
                       q2_ref=TARGET, q1=Q1_TARGET, q1_ref=Q1_TARGET)
    metrics = compute_metrics(trace)
    assert metrics.fell
    assert metrics.fall_time_s == 0.301
    assert metrics.wrong_way_q2_deg == pytest.approx(40.0)
    assert metrics.settling_time_q2_s is None
    assert metrics.settling_time_s is None
    assert metrics.steady_state_error_q2_deg is None


@pytest.mark.parametrize('samples', [0, 1])
def test_empty_and_single_sample_traces(samples: int) -> None:
    step = StepWindow(start=0.0, end=5.0, initial=INITIAL, target=TARGET)
    trace = make_trace(times(0.0)[:samples], {'step': step, 'fall_time': 0.0}, q2=INITIAL)
    metrics = compute_metrics(trace)
    assert metrics.fell
    assert metrics.settling_time_s is None
    assert metrics.steady_state_error_q1_deg is None
    assert (metrics.peak_torque_nm is None) == (samples == 0)
    values = [v for v in metrics.as_dict().values() if isinstance(v, float)]
    assert all(math.isfinite(v) for v in values)
    assert 'not settled' in format_table([('fell', metrics)])


def test_bad_input_raises_an_error_naming_the_field() -> None:
    trace = exponential_step(a=4.0, b=2.5)
    trace.q1_ref[10] = math.nan
    with pytest.raises(MetricsError, match='q1_ref'):
        compute_metrics(trace)
    flat = exponential_step(a=4.0, b=2.5)
    flat.step = StepWindow(start=0.0, end=5.0, initial=0.2, target=0.2)
    with pytest.raises(BalancerError, match=r'step\.target'):
        compute_metrics(flat)
    backwards = exponential_step(a=4.0, b=2.5)
    backwards.step = StepWindow(start=3.0, end=1.0, initial=INITIAL, target=TARGET)
    with pytest.raises(MetricsError, match=r'step\.end'):
        compute_metrics(backwards)


def test_as_dict_is_json_with_exactly_the_documented_keys() -> None:
    metrics = compute_metrics(exponential_step(a=0.5, b=2.0))
    data = json.loads(json.dumps(metrics.as_dict()))
    assert list(data) == KEYS
    assert data['settling_time_s'] is None
    assert data['fell'] is False
    assert RunMetrics(**data) == metrics


def test_command_counts_are_the_last_rows_and_the_safe_state_its_first_time() -> None:
    t = times(1.0)
    steps = np.arange(len(t), dtype=np.float64)
    metrics = compute_metrics(make_trace(t, late_commands=np.minimum(steps, 7.0),
                                         missing_commands=steps // 2,
                                         safe_state=(t >= 0.25).astype(np.float64)))
    assert metrics.late_commands == 7
    assert metrics.missing_commands == (len(t) - 1) // 2
    assert metrics.safe_state_time_s == pytest.approx(0.25)
    quiet = compute_metrics(make_trace(t))
    assert (quiet.late_commands, quiet.missing_commands, quiet.safe_state_time_s) == (0, 0, None)
    assert 'missing commands' in format_table([('run', metrics)])


def test_format_table_has_a_column_per_run_and_a_row_per_metric() -> None:
    settled = compute_metrics(exponential_step(a=4.0, b=2.5))
    unsettled = compute_metrics(exponential_step(a=0.5, b=2.0))
    lines = format_table([('fast', settled), ('slow', unsettled)]).splitlines()
    assert lines[0].split() == ['metric', '|', 'fast', '|', 'slow']
    assert len(lines) == 2 + len(KEYS)
    settling = next(line for line in lines if line.startswith('settling time, q2'))
    assert '(s)' in settling
    assert settling.split('|')[1].strip() == f'{math.log(50) / 4.0:.3f}'
    assert settling.split('|')[2].strip() == 'not settled'
    fall = next(line for line in lines if line.startswith('fall time'))
    assert fall.split('|')[1].strip() == '—'


def test_straightening_matches_section_7_1() -> None:
    metrics = compute_metrics(simulate(load_scenario('straighten')))
    assert not metrics.fell
    assert metrics.settling_time_s is not None
    assert 1.0 < metrics.settling_time_s < 1.5  # 'about 1.2 s to complete the straightening'
    assert metrics.settling_time_q2_s is not None
    assert metrics.settling_time_q2_s <= metrics.settling_time_s
    assert metrics.wrong_way_q2_deg is not None
    assert metrics.wrong_way_q2_deg > 5.0  # it first moves the wrong way (further crouched)
    assert metrics.steady_state_error_q2_deg == pytest.approx(0.0, abs=0.01)
    assert metrics.steady_state_error_q1_deg == pytest.approx(0.0, abs=0.01)
