"""Section 5: the performance targets of the project's issue, each judged on this run's results.

A target is a row of :data:`TARGETS`: a name, what it asks, and a function from the results to
(measured value, threshold, met). A target whose input is missing (section not run, peer skipped)
is reported as 'not measured'. Nothing fails on a target: they are printed and stored.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

Judgement = tuple[float, float, bool] | None
"""(measured, threshold, met), or None when the run has no figure for it."""

PEER_FLOOR_RTF = 300.0
"""The issue's Drake figure (about 300x real time); the target is at least this, and Drake."""


@dataclass(frozen=True)
class Target:
    """One target: how to read it off the results."""

    name: str
    wants: str
    judge: Callable[[dict[str, Any]], Judgement]
    unit: str


def _get(results: dict[str, Any], *keys: str) -> Any:
    """results[k1][k2]... or None if any key is missing."""
    value: Any = results
    for key in keys:
        if not isinstance(value, dict) or key not in value:
            return None
        value = value[key]
    return value


def perfect_vs_peer(results: dict[str, Any]) -> Judgement:
    """Ours (lqr task; the compiled engine when it ran, else the Python one) at least as fast as
    Drake's default in the same run, and >= 300x."""
    ours = (_get(results, 'peer', 'ours_compiled', 'rtf_best')
            or _get(results, 'peer', 'ours', 'rtf_best'))
    if ours is None:
        return None
    drake = _get(results, 'peer', 'drake', 'integrators', 'default', 'rtf_best')
    threshold = max(PEER_FLOOR_RTF, drake or 0.0)
    return ours, threshold, ours >= threshold


def imperfect_rtf(results: dict[str, Any]) -> Judgement:
    """angular_momentum with all of Sect. 7.2 at >= 20x real time."""
    value = _get(results, 'sim_speed', 'controllers', 'angular_momentum', 'imperfect',
                 'rtf_best')
    return None if value is None else (value, 20.0, value >= 20.0)


def compiled_min_rtf(case: str, controllers: tuple[str, ...] | None,
                     floor: float) -> Callable[[dict[str, Any]], Judgement]:
    """The slowest of these controllers (None: every one) in a compiled case, >= ``floor``."""
    def judge(results: dict[str, Any]) -> Judgement:
        cases = _get(results, 'sim_speed', 'controllers') or {}
        names = controllers or tuple(cases)
        values = [_get(cases, name, case, 'rtf_best') for name in names]
        if not values or any(value is None for value in values):
            return None
        worst = min(values)
        return worst, floor, worst >= floor
    return judge


def imperfect_accuracy(encoders: str) -> Callable[[dict[str, Any]], Judgement]:
    """Max angle difference (deg) to the 10x finer servo integration, <= 0.05 deg."""
    def judge(results: dict[str, Any]) -> Judgement:
        value = _get(results, 'sim_speed', 'imperfect_accuracy', encoders, 'max_difference_deg')
        return None if value is None else (value, 0.05, value <= 0.05)
    return judge


def step_with_gains(results: dict[str, Any]) -> Judgement:
    """angular_momentum step with the gain update (new setpoint, trajectory) under 20 us."""
    cases = _get(results, 'step_cost', 'controllers', 'angular_momentum')
    if not cases:
        return None
    values = [cases[c]['us_best'] for c in ('new_setpoint', 'trajectory')
              if cases.get(c, {}).get('status') == 'ok']
    if not values:
        return None
    return max(values), 20.0, max(values) < 20.0


def ros_rtf(case: str, floor: float) -> Callable[[dict[str, Any]], Judgement]:
    """A lockstep graph case (bench/ros_lockstep.py) at >= ``floor`` x real time, stepping."""
    def judge(results: dict[str, Any]) -> Judgement:
        value = _get(results, 'ros_lockstep', 'graph', case, 'rtf')
        return None if value is None else (value, floor, value >= floor)
    return judge


def ros_ring_ratio(layout: str) -> Callable[[dict[str, Any]], Judgement]:
    """Bare ring capacity / the recorded graph's rate, <= 2 (the graph's own overhead)."""
    def judge(results: dict[str, Any]) -> Judgement:
        value = _get(results, 'ros_lockstep', 'graph', f'{layout}, recording', 'ring_over_graph')
        return None if value is None else (value, 2.0, value <= 2.0)
    return judge


def realtime_late(results: dict[str, Any]) -> Judgement:
    """Real-time mode at 1 kHz: late or missing commands under 1 % of the periods."""
    value = _get(results, 'ros_lockstep', 'realtime', 'late_or_missing_fraction')
    return None if value is None else (100.0 * value, 1.0, value < 0.01)


TARGETS: tuple[Target, ...] = (
    Target('perfect_faster_than_drake', 'perfect model, 1 kHz controller, state every step: '
           'faster than Drake in the same run and >= 300x', perfect_vs_peer, 'x real time'),
    Target('imperfect_rtf', 'all imperfections (1 kHz, stiff motor): >= 20x real time',
           imperfect_rtf, 'x real time'),
    Target('compiled_imperfect_rtf', 'all imperfections, compiled engine, every controller: '
           '>= 300x real time (the slowest)', compiled_min_rtf('imperfect_compiled', None, 300.0),
           'x real time'),
    Target('compiled_stateful_perfect_rtf', 'perfect model, compiled engine, grizzle and '
           'angular_momentum_integral: >= 1000x real time (the slower)',
           compiled_min_rtf('compiled', ('grizzle', 'angular_momentum_integral'), 1000.0),
           'x real time'),
    Target('imperfect_accuracy', 'all imperfections: within 0.05 deg of 10x finer servo '
           'integration, judged with unquantised encoders (with the paper\'s, one count that '
           'flips makes any two integrations part: docs/performance.md)',
           imperfect_accuracy('exact_encoders'), 'deg'),
    Target('imperfect_accuracy_paper_encoders', 'the same with the paper\'s quantised encoders '
           '(shown, not the judged figure: the count flip, not the integration, sets it)',
           imperfect_accuracy('paper_encoders'), 'deg'),
    Target('am_step_with_gains', 'angular_momentum step incl. gain update: < 20 us',
           step_with_gains, 'us'),
    Target('ros_separate_rtf', 'lockstep graph, separate processes, recording: >= 2x real time',
           ros_rtf('separate processes, recording', 2.0), 'x real time'),
    Target('ros_single_rtf', 'lockstep graph, single process, recording: >= 5x real time',
           ros_rtf('single process, recording', 5.0), 'x real time'),
    Target('ros_separate_vs_ring', 'separate processes: within 2x of the bare ring capacity',
           ros_ring_ratio('separate processes'), 'ring / graph'),
    Target('ros_single_vs_ring', 'single process: within 2x of the bare ring capacity',
           ros_ring_ratio('single process'), 'ring / graph'),
    Target('realtime_late', 'real-time mode at 1 kHz: < 1 % late or missing commands',
           realtime_late, '%'),
)


def evaluate(results: dict[str, Any]) -> dict[str, Any]:
    """Every target's measured value, threshold and verdict."""
    out: dict[str, Any] = {}
    for target in TARGETS:
        judged = target.judge(results)
        if judged is None:
            out[target.name] = {'wants': target.wants, 'status': 'not measured'}
            continue
        value, threshold, met = judged
        out[target.name] = {'wants': target.wants, 'value': value, 'threshold': threshold,
                            'unit': target.unit, 'status': 'met' if met else 'not met'}
    return out
