"""The offline simulator reproduces Sect. 7.1 (Figs. 3-6) with perfect modelling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from balancer_bringup_scripts.metrics import RunMetrics, compute_metrics
from balancer_bringup_scripts.scenario import Scenario, load_scenario, parse_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import SERIES, Trace
from balancer_plant import jit
from balancer_plant.errors import TargetError
from balancer_plant.model import TABLE1_SIMULATOR, RobotModel, RobotParameters


def run(name: str, **overrides: object) -> RunMetrics:
    """Metrics of a shipped scenario with overrides."""
    scenario = load_scenario(name).with_overrides(**overrides)  # type: ignore[arg-type]
    return compute_metrics(simulate(scenario))


def balance_coefficients_k(model: RobotModel, q2d: float) -> float:
    """r K of Appendix II, eq (37), which changes sign where K of eq (14) does."""
    k = model.k
    return (k.c2 * k.c4 ** 2 - k.c1 * k.c5 ** 2
            + (k.c3 * (k.c4 ** 2 - k.c5 ** 2) + (k.c2 - k.c1) * k.c4 * k.c5) * math.cos(q2d))


def settled(metrics: RunMetrics) -> float:
    """The whole-configuration settling time, which must exist."""
    assert metrics.settling_time_s is not None
    return metrics.settling_time_s


def test_straightening_takes_about_1_2_s_with_wrong_way_motion() -> None:
    """Fig. 3: 'about 1.2 s to complete the straightening motion'; it first moves the wrong way."""
    metrics = run('straighten')
    assert settled(metrics) == pytest.approx(1.2, abs=0.15)
    assert metrics.wrong_way_q2_deg is not None
    assert metrics.wrong_way_q2_deg > 5.0
    assert not metrics.fell
    assert abs(metrics.steady_state_error_q2_deg or 0.0) < 0.01


def test_crouching_takes_about_1_5_s() -> None:
    """Fig. 4: 'about 1.5 s to complete the crouching motion'."""
    metrics = run('crouch')
    assert settled(metrics) == pytest.approx(1.5, abs=0.3)
    assert (metrics.wrong_way_q2_deg or 0.0) > 5.0


def test_2012_controller_is_slower_1_8_s_and_over_4_s() -> None:
    """Sect. 7.1: the old controller takes 1.8 s to straighten and > 4 s to crouch."""
    straighten = run('straighten', controller='angular_momentum_2012')
    crouch = run('crouch', controller='angular_momentum_2012')
    assert settled(straighten) == pytest.approx(1.8, abs=0.2)
    assert settled(crouch) > 4.0
    assert settled(straighten) > settled(run('straighten'))


def test_faster_poles_are_faster_with_more_overshoot_and_wrong_way_motion() -> None:
    """Fig. 6's trend over the shipped sweep."""
    scenario = load_scenario('poles')
    assert scenario.sweep is not None
    results = [run('poles', pole=pole) for pole in scenario.sweep[1]]
    times = [settled(m) for m in results]
    wrong_way = [m.wrong_way_q2_deg or 0.0 for m in results]
    overshoot = [m.overshoot_q2_deg or 0.0 for m in results]
    assert times == sorted(times, reverse=True)
    assert wrong_way == sorted(wrong_way)
    assert overshoot == sorted(overshoot)
    assert overshoot[-1] > overshoot[0] + 1.0


def test_tracking_the_fig5_command() -> None:
    """Fig. 5: the ramp and the sine are tracked closely after the transient, with a slight
    overshoot on the sine; the 2012 controller lags far more."""
    trace = simulate(load_scenario('track'))
    metrics = compute_metrics(trace)
    old = compute_metrics(simulate(load_scenario('track').with_overrides(
        controller='angular_momentum_2012')))
    assert not metrics.fell
    assert not old.fell
    assert metrics.tracking_rms_q2_deg is not None
    assert old.tracking_rms_q2_deg is not None
    assert metrics.tracking_rms_q2_deg < 2.0
    assert old.tracking_rms_q2_deg > 3 * metrics.tracking_rms_q2_deg
    sine = trace.window(25.0, 40.0)
    assert np.max(trace.q2[sine]) > np.max(trace.q2_ref[sine])  # slight overshoot on the sine
    assert np.max(trace.q2[sine]) - np.max(trace.q2_ref[sine]) < math.radians(5.0)


def test_trajectory_following_uses_l_d_of_eq24() -> None:
    """Replacing L by L - L_d (Sect. 6) is what makes the ramp trackable without lag."""
    scenario = load_scenario('track')
    trace = simulate(scenario)
    ramp = trace.window(15.0, 20.0)
    lag = np.mean(trace.q2_ref[ramp] - trace.q2[ramp])
    assert abs(lag) < math.radians(1.0)


def test_a_robot_that_cannot_be_caught_falls_and_the_run_stops() -> None:
    scenario = parse_scenario({
        'duration': 3.0,
        'initial_state': {'q2': 0.0, 'q1': '60 deg'},
        'controller': {'params': {'pole': 2.0}},
        'command': [{'at': 0.0, 'step': 0.1}],
    })
    trace = simulate(scenario)
    assert trace.fell
    assert trace.fall_time is not None
    assert 0.0 < trace.fall_time < 3.0
    assert 'ground' in trace.fall_reason
    assert len(trace) < round(3.0 / scenario.control_period)
    assert compute_metrics(trace).fell


def test_a_command_to_an_uncontrollable_target_stops_with_the_time() -> None:
    robot = RobotModel(RobotParameters(m1=0.195, l1=0.4, lc1=0.081, I1=0.015, m2=1.351, l2=0.6,
                                       lc2=0.481, I2=0.006))
    root = brentq(lambda q2: balance_coefficients_k(robot, q2), 1.0, 2.5)
    scenario: Scenario = parse_scenario({
        'duration': 1.0,
        'robot': {'m1': 0.195, 'lc1': 0.081, 'I1': 0.015, 'm2': 1.351, 'lc2': 0.481,
                  'I2': 0.006},
        'initial_state': {'q2': 1.0},
        'command': [{'at': 0.5, 'step': root}],
    })
    with pytest.raises(TargetError, match=r't = 0.500 s: .*uncontrollable'):
        simulate(scenario)


def test_finer_control_period_changes_little() -> None:
    """1 kHz sampling stands in for the paper's continuous controller (Sect. 7.1)."""
    base = load_scenario('straighten')
    coarse = compute_metrics(simulate(base))
    fine_scenario = parse_scenario({
        'duration': 5.0, 'control_period': 0.0002,
        'initial_state': {'q2': '-90 deg'}, 'command': [{'at': 0.0, 'step': 0.0}]})
    fine = compute_metrics(simulate(fine_scenario))
    assert settled(fine) == pytest.approx(settled(coarse), abs=0.01)
    assert fine.wrong_way_q2_deg == pytest.approx(coarse.wrong_way_q2_deg, abs=0.1)


def test_the_robot_ends_balanced_at_the_true_target() -> None:
    trace = simulate(load_scenario('crouch'))
    model = RobotModel(TABLE1_SIMULATOR)
    assert trace.q2[-1] == pytest.approx(-math.pi / 2, abs=1e-4)
    assert trace.q1[-1] == pytest.approx(model.balanced_q1(-math.pi / 2), abs=1e-4)
    assert model.com_x(trace.q1[-1], trace.q2[-1]) == pytest.approx(0.0, abs=1e-5)


@pytest.mark.parametrize('engine', [
    'python', pytest.param('compiled', marks=pytest.mark.skipif(
        not jit.numba_available(), reason='numba is not installed'))])
def test_a_trace_is_the_rows_of_one_block(engine: str) -> None:
    """Both engines fill one (columns x samples) block in place (the compiled loop writes it
    directly, no copy); a cut trace keeps sharing it."""
    trace = simulate(load_scenario('straighten').with_overrides(duration=0.05), engine=engine)
    block = trace.t.base
    assert isinstance(block, np.ndarray)
    assert block.shape == (len(SERIES), len(trace))
    for index, (name, _, _) in enumerate(SERIES):
        np.testing.assert_array_equal(getattr(trace, name), block[index])
        assert getattr(trace, name).base is block
    assert trace.head(3).q1.base is block


def test_a_block_of_the_wrong_shape_is_refused() -> None:
    with pytest.raises(ValueError, match='rows'):
        Trace.from_block(np.zeros((len(SERIES) - 1, 4)))
