"""The momentum-observer extension, angular_momentum_integral: no steady-state error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from balancer_bringup_scripts.metrics import RunMetrics, compute_metrics
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_control.analysis import closed_loop_jacobian
from balancer_control.controllers.angular_momentum_integral import (
    AngularMomentumIntegralController,
)
from balancer_control.controllers.base import Controller, Reference
from balancer_control.registry import make_controller
from balancer_plant.model import TABLE1_CONTROLLER, TABLE1_SIMULATOR, JointState, RobotModel
from balancer_plant.plant import TorquePlant

PLANT = RobotModel(TABLE1_SIMULATOR)
PERIOD = 0.001


def run_loop(controller: Controller, q2_start: float, q2_target: float, *, seconds: float,
             q1_bias: float = 0.0, hip_disturbance: float = 0.0) -> np.ndarray:
    """Closed loop on the ideal torque source; the controller sees q1 + q1_bias, and the plant
    receives an extra hip torque the controller does not know about. Rows: t, q1, q2."""
    controller.set_reference(Reference(q2_target))
    plant = TorquePlant(PLANT, JointState(PLANT.balanced_q1(q2_start), q2_start, 0.0, 0.0))
    rows = []
    for k in range(round(seconds / PERIOD)):
        state = plant.state
        seen = JointState(state.q1 + q1_bias, state.q2, state.q1_dot, state.q2_dot)
        torque = controller.torque(seen)
        rows.append((k * PERIOD, state.q1, state.q2))
        plant.advance(torque + hip_disturbance, PERIOD)
    return np.array(rows)


def final_errors_deg(rows: np.ndarray, q2_target: float) -> tuple[float, float]:
    """True q1 and q2 errors at the end of a run, from the true balanced pose."""
    return (math.degrees(rows[-1, 1] - PLANT.balanced_q1(q2_target)),
            math.degrees(rows[-1, 2] - q2_target))


def settling_time(rows: np.ndarray, q2_start: float, q2_target: float) -> float:
    """When q1 or q2 last leaves the 2 % band of its own step (true balanced q1 targets)."""
    q1_start, q1_target = PLANT.balanced_q1(q2_start), PLANT.balanced_q1(q2_target)
    outside = np.nonzero(
        (np.abs(rows[:, 2] - q2_target) > 0.02 * abs(q2_target - q2_start))
        | (np.abs(rows[:, 1] - q1_target) > 0.02 * abs(q1_target - q1_start)))[0]
    return float(rows[outside[-1] + 1, 0]) if len(outside) else 0.0


@pytest.mark.parametrize(('start', 'target'), [(-math.pi / 2, 0.0), (0.0, -math.pi / 2)])
def test_one_degree_bias_leaves_no_steady_state_error(start: float, target: float) -> None:
    bias = math.radians(1.0)
    paper = run_loop(make_controller('angular_momentum', PLANT), start, target, seconds=6.0,
                     q1_bias=bias)
    ours = run_loop(make_controller('angular_momentum_integral', PLANT), start, target,
                    seconds=6.0, q1_bias=bias)
    assert abs(final_errors_deg(paper, target)[1]) > 10.0  # the paper's weakness, Sect. 7.3
    q1_error, q2_error = final_errors_deg(ours, target)
    assert abs(q2_error) < 0.05
    assert abs(q1_error) < 0.05
    perfect = run_loop(make_controller('angular_momentum', PLANT), start, target, seconds=6.0)
    assert settling_time(ours, start, target) < 1.5 * settling_time(perfect, start, target)


def test_model_error_when_crouched_is_removed_too() -> None:
    estimated = RobotModel(TABLE1_CONTROLLER)
    paper = run_loop(make_controller('angular_momentum', estimated), 0.0, -math.pi / 2,
                     seconds=6.0)
    ours = run_loop(make_controller('angular_momentum_integral', estimated), 0.0, -math.pi / 2,
                    seconds=6.0)
    assert abs(final_errors_deg(paper, -math.pi / 2)[1]) > 2.0
    assert abs(final_errors_deg(ours, -math.pi / 2)[1]) < 0.05


def test_observer_estimates_an_unknown_hip_torque_with_first_order_poles() -> None:
    """Exact model: the estimate's error obeys e' = -ko e whatever the motion (block-triangular
    closed loop), so r2 = d (1 - exp(-ko t)) and r1 stays zero."""
    controller = AngularMomentumIntegralController(PLANT, {'pole': 7.0, 'observer_ratio': 0.5})
    disturbance = 0.05
    controller.set_reference(Reference(0.0))
    plant = TorquePlant(PLANT, JointState(PLANT.balanced_q1(-0.5), -0.5, 0.0, 0.0))
    ko = controller.observer_gain
    for k in range(1500):
        torque = controller.torque(plant.state)  # the estimate at step k has seen k periods
        foot, hip = controller.disturbance
        assert hip == pytest.approx(disturbance * (1 - (1 - ko * PERIOD) ** k), rel=5e-3,
                                    abs=2e-5)
        assert abs(foot) < 5e-6  # discretisation only (d = 0.05)
        plant.advance(torque + disturbance, PERIOD)
    assert plant.state.q2 == pytest.approx(0.0, abs=1e-3)  # and the hip still reaches q2d


@pytest.mark.parametrize('q2d', [0.0, -math.pi / 2, 1.0])
def test_with_an_exact_model_its_control_poles_are_eq12s(q2d: float) -> None:
    """A fresh observer estimates zero, so the linearisation is eq (12)'s: four poles at -p."""
    jac = closed_loop_jacobian(PLANT, make_controller('angular_momentum_integral', PLANT),
                               Reference(q2d))
    np.testing.assert_allclose(np.poly(jac), np.poly([-7.0] * 4), rtol=1e-5)


def test_exact_model_runs_like_the_paper_controller() -> None:
    paper = run_loop(make_controller('angular_momentum', PLANT), -math.pi / 2, 0.0, seconds=3.0)
    ours = run_loop(make_controller('angular_momentum_integral', PLANT), -math.pi / 2, 0.0,
                    seconds=3.0)
    assert np.abs(paper[:, 1:] - ours[:, 1:]).max() < math.radians(0.5)


def scenario_metrics(name: str, controller: str, bias_deg: float | None = None) -> RunMetrics:
    """Metrics of a shipped scenario run with a given controller (and optional extra bias)."""
    scenario = load_scenario(name).with_overrides(controller=controller)
    if bias_deg is not None:
        scenario = scenario.with_imperfections(passive_bias=math.radians(bias_deg))
    return compute_metrics(simulate(scenario))


@pytest.mark.parametrize('name', ['straighten_bias', 'crouch_bias'])
def test_all_imperfections_and_a_1_deg_bias_leave_under_half_a_degree(name: str) -> None:
    """Issue 7's target: with Sect. 7.2's imperfections and the 1 deg bias, true errors < 0.5 deg
    where the paper's controller leaves several degrees (Figs. 11-12), and settling no worse than
    1.5x the paper's controller without the bias."""
    ours = scenario_metrics(name, 'angular_momentum_integral')
    paper = scenario_metrics(name, 'angular_momentum')
    assert ours.steady_state_error_q1_deg is not None
    assert ours.steady_state_error_q2_deg is not None
    assert abs(ours.steady_state_error_q1_deg) < 0.5
    assert abs(ours.steady_state_error_q2_deg) < 0.5
    assert abs(paper.steady_state_error_q2_deg or 0.0) > 5.0  # without the extension it is back
    unbiased_paper = scenario_metrics(name.replace('_bias', ''), 'angular_momentum')
    assert ours.settling_time_s is not None
    assert unbiased_paper.settling_time_s is not None
    assert ours.settling_time_s < 1.5 * unbiased_paper.settling_time_s


def test_bias_sweep_is_removed_across_minus_3_to_3_degrees() -> None:
    scenario = load_scenario('bias_sweep')
    for labels, variant in scenario.sweep_variants():
        metrics = compute_metrics(simulate(variant))
        assert not metrics.fell, labels
        assert abs(metrics.steady_state_error_q2_deg or 0.0) < 0.5, labels


def test_tracking_the_fig5_command_with_bias_is_no_worse() -> None:
    ours = scenario_metrics('track_imperfect', 'angular_momentum_integral', bias_deg=1.0)
    paper = scenario_metrics('track_imperfect', 'angular_momentum', bias_deg=1.0)
    assert ours.tracking_rms_q2_deg is not None
    assert paper.tracking_rms_q2_deg is not None
    assert ours.tracking_rms_q2_deg <= paper.tracking_rms_q2_deg
