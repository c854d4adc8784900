"""Sects. 7.2-7.3 in the simulator: each imperfection on its own, Figs. 8-12, format, CLI."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from balancer_bringup_scripts.cli_sim import main
from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.imperfections import Imperfections, parse_imperfections
from balancer_bringup_scripts.metrics import RunMetrics, compute_metrics
from balancer_bringup_scripts.scenario import Scenario, load_scenario, parse_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import Trace
from balancer_control.controllers.base import Reference
from balancer_control.observer import HarneforsNeeObserver
from balancer_control.registry import make_controller
from balancer_plant.model import TABLE1_CONTROLLER, TABLE1_SIMULATOR, RobotModel
from balancer_plant.motor import ActuatorParameters, ServoParameters
from balancer_plant.noise import MeasurementNoise, TorqueNoise
from balancer_plant.plant import TorquePlant

STRAIGHTEN = {'duration': 1.5, 'initial_state': {'q2': '-90 deg'},
              'command': [{'at': 0.0, 'step': 0.0}, {'at': 1.0, 'ramp': -0.3, 'duration': 0.4}]}


def scenario_with(**imperfections: object) -> Scenario:
    """The short straightening above with some imperfections switched on."""
    return parse_scenario(dict(STRAIGHTEN, imperfections=imperfections))


def legacy_simulate(scenario: Scenario) -> tuple[list[float], list[float], list[float]]:
    """The simulator loop as it was before the imperfections (Sect. 7.1): q1, q2, torque."""
    model = RobotModel(scenario.robot)
    controller = make_controller(scenario.controller, RobotModel(scenario.controller_model),
                                 scenario.controller_params)
    plant = TorquePlant(model, scenario.initial_state, scenario.substeps)
    reference: Reference | None = None
    q1, q2, torques = [], [], []
    for k in range(round(scenario.duration / scenario.control_period) + 1):
        sample = scenario.command(k * scenario.control_period)
        if sample != reference:
            controller.set_reference(sample)
            reference = sample
        torque = controller.torque(plant.state)
        q1.append(plant.state.q1)
        q2.append(plant.state.q2)
        torques.append(torque)
        plant.advance(torque, scenario.control_period)
    return q1, q2, torques


def metrics_of(name: str) -> tuple[Trace, RunMetrics]:
    trace = simulate(load_scenario(name))
    return trace, compute_metrics(trace)


def test_the_perfect_case_is_bit_for_bit_the_old_simulator() -> None:
    scenario = scenario_with()
    trace = simulate(scenario)
    q1, q2, torque = legacy_simulate(scenario)
    assert trace.q1.tolist() == q1
    assert trace.q2.tolist() == q2
    assert trace.torque.tolist() == torque
    assert trace.hip_torque.tolist() == torque
    assert trace.q1_measured.tolist() == q1
    assert not np.any(trace.voltage)
    assert not np.any(trace.saturated)


def test_delay_applies_each_command_one_period_later() -> None:
    """Sect. 7.2 i: the torque computed at t_k drives [t_{k+1}, t_{k+2}); at t_0 the hold torque."""
    scenario = scenario_with(delay=True)
    trace = simulate(scenario)
    assert np.array_equal(trace.hip_torque[1:], trace.torque[:-1])
    hold = RobotModel(scenario.robot).hip_torque_for_acceleration(scenario.initial_state, 0.0)
    assert trace.hip_torque[0] == pytest.approx(hold)
    assert trace.hip_torque[0] != trace.torque[0]


def test_encoders_report_whole_counts_and_the_bias() -> None:
    """Sect. 7.2 iii / 7.3: the trace's measured angles are counts of 2 pi/8192 and 2 pi/33792."""
    trace = simulate(scenario_with(encoders={'q1': {'bias': '1 deg'}}))
    for measured, per_rev in ((trace.q1_measured, 8192), (trace.q2_measured, 66 * 512)):
        counts = measured / (2 * math.pi / per_rev)
        assert counts == pytest.approx(np.round(counts), abs=1e-6)
    half = math.pi / 8192
    assert np.all(np.abs(trace.q1_measured - trace.q1 - math.radians(1.0)) <= half + 1e-12)
    assert np.all(np.abs(trace.q2_measured - trace.q2) <= math.pi / (66 * 512) + 1e-12)
    assert np.array_equal(trace.q1_dot_estimated, trace.q1_dot)  # no observer: true velocities


def test_the_observer_runs_eqs_25_26_on_the_encoder_readings() -> None:
    """Sect. 7.2 iv: re-running eqs (25)-(26) here on q1_measured gives the trace's estimates."""
    trace = simulate(scenario_with(encoders=True, observer={'rho': 200}))
    ts, rho = 0.001, 200.0
    angle, velocity = trace.q1_measured[0], 0.0
    expected = []
    for theta in trace.q1_measured:
        angle, velocity = angle + ts * (velocity + 2 * rho * (theta - angle)), \
            velocity + ts * rho ** 2 * (theta - angle)
        expected.append(velocity)
    assert trace.q1_dot_estimated == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert not np.array_equal(trace.q1_dot_estimated, trace.q1_dot)
    error = np.sqrt(np.mean((trace.q1_dot_estimated - trace.q1_dot) ** 2))
    assert error < 0.2 * np.sqrt(np.mean(trace.q1_dot ** 2))  # mostly its 2/rho = 10 ms lag


def test_the_actuator_drives_through_the_servo_within_its_voltage_limit() -> None:
    """Sect. 7.2 v: voltage and current columns filled, the joint torque is the gearbox's."""
    limited = ActuatorParameters(servo=ServoParameters(voltage_limit=12.0))
    base = scenario_with(actuator=True)
    trace = simulate(base)
    assert 10.0 < np.max(np.abs(trace.voltage)) <= 48.0
    assert np.max(np.abs(trace.current)) > 0.2
    assert not np.allclose(trace.hip_torque, trace.torque, atol=1e-3)
    assert np.corrcoef(trace.hip_torque, trace.torque)[0, 1] > 0.9
    clipped = simulate(replace(base, imperfections=replace(base.imperfections,
                                                           actuator=limited)))
    assert np.max(np.abs(clipped.voltage)) <= 12.0
    assert np.any(clipped.saturated)
    assert not np.any(trace.saturated)


def test_model_error_is_the_controllers_model() -> None:
    """Sect. 7.2 ii: --imperfect gives the controller Table 1's right column, a file can too."""
    imperfect = load_scenario('straighten').with_imperfections(imperfect=True)
    assert imperfect.controller_model == TABLE1_CONTROLLER
    assert imperfect.robot == TABLE1_SIMULATOR
    assert imperfect.imperfections == Imperfections.sect_7_2()
    assert load_scenario('crouch_imperfect').controller_model == TABLE1_CONTROLLER


def test_table1_does_not_keep_the_c4_c5_ratio_and_that_explains_fig9() -> None:
    """The printed estimated model has c4/c5 0.77 % off: q1d moves by 0.145 deg when crouched.
    With the Fig. 7 actuator path that ratio alone decides the crouched steady-state error."""
    exact, estimated = RobotModel(TABLE1_SIMULATOR).k, RobotModel(TABLE1_CONTROLLER).k
    ratio_error = (estimated.c4 / estimated.c5) / (exact.c4 / exact.c5) - 1
    assert ratio_error == pytest.approx(-0.0077, abs=0.0002)
    shift = (RobotModel(TABLE1_CONTROLLER).balanced_q1(-math.pi / 2)
             - RobotModel(TABLE1_SIMULATOR).balanced_q1(-math.pi / 2))
    assert math.degrees(shift) == pytest.approx(0.145, abs=0.002)
    scenario = load_scenario('crouch_imperfect').with_overrides(duration=4.0)
    c5 = TABLE1_CONTROLLER.m2 * TABLE1_CONTROLLER.lc2
    kept = replace(TABLE1_CONTROLLER, lc1=(exact.c4 / exact.c5 * c5 - TABLE1_CONTROLLER.m2
                                           * TABLE1_CONTROLLER.l1) / TABLE1_CONTROLLER.m1)
    printed = compute_metrics(simulate(scenario))
    ratio_kept = compute_metrics(simulate(replace(scenario, controller_model=kept)))
    assert printed.steady_state_error_q2_deg is not None
    assert ratio_kept.steady_state_error_q2_deg is not None
    assert 1.0 < printed.steady_state_error_q2_deg < 3.0
    assert abs(ratio_kept.steady_state_error_q2_deg) < 0.2


def test_fig8_straightening_overshoots_more_and_ends_upright() -> None:
    _, perfect = metrics_of('straighten')
    trace, imperfect = metrics_of('straighten_imperfect')
    assert not trace.fell
    assert (imperfect.overshoot_q2_deg or 0.0) > (perfect.overshoot_q2_deg or 0.0) + 1.0
    assert abs(imperfect.steady_state_error_q2_deg or 1.0) < 0.1
    assert abs(imperfect.steady_state_error_q1_deg or 1.0) < 0.05


def test_fig9_crouching_ends_with_a_small_steady_state_error() -> None:
    trace, metrics = metrics_of('crouch_imperfect')
    assert not trace.fell
    assert 1.0 < (metrics.steady_state_error_q2_deg or 0.0) < 3.0
    assert abs(metrics.steady_state_error_q1_deg or 1.0) < 0.5


@pytest.mark.parametrize(('name', 'q1_error', 'q2_error'), [
    ('straighten_bias', 6.0, -18.0), ('crouch_bias', 2.0, -10.6)])
def test_figs_11_12_one_degree_bias_errors(name: str, q1_error: float, q2_error: float) -> None:
    """Sect. 7.3: about 6 and 18 deg straightening, 2 and 10.6 deg crouching (q1 as measured)."""
    trace, metrics = metrics_of(name)
    assert not trace.fell
    assert metrics.steady_state_error_q1_measured_deg == pytest.approx(q1_error, abs=0.3)
    assert metrics.steady_state_error_q2_deg == pytest.approx(q2_error, abs=0.7)
    # the true q1 is one degree less off than the encoder says
    assert metrics.steady_state_error_q1_deg == pytest.approx(
        (metrics.steady_state_error_q1_measured_deg or 0.0) - 1.0, abs=0.01)


def test_bias_alone_keeps_everything_else_perfect() -> None:
    """Fig. 14: ideal torque source, true velocities, no delay; only q1 reads 1 deg high."""
    scenario = load_scenario('straighten').with_imperfections(passive_bias=math.radians(1.0))
    assert scenario.controller_model == scenario.robot
    imperfections = scenario.imperfections
    assert imperfections.actuator is None
    assert imperfections.observer_rho is None
    assert not imperfections.delay
    assert imperfections.encoders is not None
    assert not imperfections.encoders[0].quantised
    trace = simulate(scenario.with_overrides(duration=2.0))
    assert trace.q1_measured == pytest.approx(trace.q1 + math.radians(1.0), abs=1e-12)
    assert np.array_equal(trace.q1_dot_estimated, trace.q1_dot)
    both = load_scenario('straighten').with_imperfections(imperfect=True,
                                                          passive_bias=math.radians(1.0))
    assert both.imperfections == load_scenario('straighten_bias').imperfections


@pytest.mark.parametrize(('section', 'message'), [
    ({'delays': True}, r'imperfections: unknown field\(s\) delays'),
    ({'actuator': {'servo': {'voltage_limit': -48}}}, r'servo\.voltage_limit'),
    ({'actuator': {'servo': {'kd': 1}}}, r'imperfections\.actuator\.servo: unknown .*kd'),
    ({'actuator': {'substeps': 0}}, r'imperfections\.actuator\.substeps'),
    ({'observer': {'rho': 2500}}, r'imperfections\.observer\.rho .*unstable'),
    ({'encoders': {'q1': {'counts_per_rev': 0}}}, r'encoders\.q1\.counts_per_rev'),
    ({'delay': 'yes'}, r'imperfections\.delay: expected true or false'),
    ({'noise': {'q1': -1e-3}}, r'imperfections\.noise\.q1'),
    ({'noise': {'q3': 1e-3}}, r'imperfections\.noise: unknown .*q3'),
    ({'noise': {'seed': 1.5}}, r'imperfections\.noise\.seed: must be a whole number'),
    ({'torque_noise': {'sigma': -0.1}}, r'imperfections\.torque_noise\.sigma'),
    ({'torque_response': 0.0}, r'imperfections\.torque_response'),
    ({'torque_response': 1.5}, r'imperfections\.torque_response'),
    ({'actuator': True, 'torque_response': 0.5}, r'imperfections\.torque_response: .*servo'),
    ({'actuator': True, 'torque_noise': {'sigma': 0.1}}, r'imperfections\.torque_noise: .*servo'),
])
def test_bad_imperfections_are_refused_naming_the_field(section: dict[str, object],
                                                        message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        parse_imperfections(section, 0.001)


def test_true_means_the_papers_values_and_false_means_perfect() -> None:
    paper = parse_imperfections({'delay': True, 'encoders': True, 'observer': True,
                                 'actuator': True}, 0.001)
    assert paper == Imperfections.sect_7_2()
    assert parse_imperfections({'encoders': False, 'actuator': None}, 0.001).perfect


def test_cli_imperfect_and_bias_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'metrics.json'
    code = main(['run', 'straighten', '--imperfect', '--bias-deg', '1', '--duration', '3',
                 '--out', str(tmp_path), '--json', str(out), '--quiet'])
    assert code == 0
    metrics = json.loads(out.read_text(encoding='utf-8'))
    assert metrics['steady_state_error_q1_measured_deg'] == pytest.approx(6.0, abs=0.5)
    assert metrics['peak_voltage_v'] > 10.0
    capsys.readouterr()
    code = main(['compare', 'straighten', '--controllers', 'angular_momentum', '--bias-deg',
                 '400', '--out', str(tmp_path), '--quiet'])
    assert code == 2
    assert '--bias-deg' in capsys.readouterr().err


NOISE = {'q1': 1e-3, 'q2': 2e-3, 'q1_dot': 0.05, 'q2_dot': 0.1, 'seed': 4}


def test_noise_and_torque_imperfections_parse_describe_and_are_not_perfect() -> None:
    parsed = parse_imperfections({'noise': NOISE, 'torque_noise': {'sigma': 0.02, 'seed': 5},
                                  'torque_response': 0.25}, 0.001)
    assert parsed.noise == MeasurementNoise(q1=1e-3, q2=2e-3, q1_dot=0.05, q2_dot=0.1, seed=4)
    assert parsed.torque_noise == TorqueNoise(sigma=0.02, seed=5)
    assert parsed.torque_response == 0.25
    assert not parsed.perfect
    for word in ('measurement noise', 'torque noise', 'torque response'):
        assert word in parsed.describe()
    for one in ({'noise': NOISE}, {'torque_noise': {'sigma': 0.0}}, {'torque_response': 1.0}):
        assert not parse_imperfections(one, 0.001).perfect
    assert parse_imperfections({'noise': False, 'torque_response': None}, 0.001).perfect


def test_measurement_noise_is_added_after_the_encoders_and_to_the_rates() -> None:
    """Without observers the rate noise is on the true rates; the angle noise on the readings."""
    quiet = simulate(scenario_with(encoders=True), engine='python')
    noisy = simulate(scenario_with(encoders=True, noise=NOISE), engine='python')
    draws = np.random.default_rng(4).standard_normal((len(noisy.t), 4))
    samples = min(len(quiet.t), len(noisy.t))
    assert np.array_equal(noisy.q1_measured[:1], quiet.q1_measured[:1] + draws[:1, 0] * 1e-3)
    assert np.array_equal(noisy.q1_dot_estimated, noisy.q1_dot + draws[:, 2] * 0.05)
    assert np.array_equal(noisy.q2_dot_estimated, noisy.q2_dot + draws[:, 3] * 0.1)
    encoder = load_scenario('straighten_imperfect').imperfections.encoders
    assert encoder is not None
    q2_counts = np.array([encoder[1].read(q) for q in noisy.q2])
    assert np.array_equal(noisy.q2_measured, q2_counts + draws[:, 1] * 2e-3)
    assert samples > 1000


def test_the_observer_differentiates_the_noisy_angles() -> None:
    """The observer's estimate is eqs (25)-(26) run on the noisy readings, plus the rate noise."""
    trace = simulate(scenario_with(observer=True, noise={'q2': 1e-3, 'q2_dot': 0.01, 'seed': 1}),
                     engine='python')
    draws = np.random.default_rng(1).standard_normal((len(trace.t), 4))
    assert np.array_equal(trace.q2_measured, trace.q2 + draws[:, 1] * 1e-3)
    observer = HarneforsNeeObserver(200.0, 0.001)
    estimates = [observer.update(float(q)) for q in trace.q2_measured]
    assert np.array_equal(trace.q2_dot_estimated, np.array(estimates) + draws[:, 3] * 0.01)


def test_torque_response_lags_the_command_and_torque_noise_is_added_after_it() -> None:
    lagged = simulate(scenario_with(torque_response=0.2), engine='python')
    expected = [lagged.hip_torque[0]]
    for torque in lagged.torque[1:]:
        expected.append(expected[-1] + 0.2 * (torque - expected[-1]))
    assert np.array_equal(lagged.hip_torque, expected)
    noisy = simulate(scenario_with(torque_response=0.2, torque_noise={'sigma': 0.05, 'seed': 3}),
                     engine='python')
    draws = np.random.default_rng(3).standard_normal(len(noisy.t)) * 0.05
    applied = [noisy.hip_torque[0] - draws[0]]
    for torque in noisy.torque[1:]:
        applied.append(applied[-1] + 0.2 * (torque - applied[-1]))
    np.testing.assert_allclose(noisy.hip_torque, np.array(applied) + draws, rtol=0, atol=1e-12)
