"""The actuator of Sect. 7.2 v: DC motor (eq 27, Table 2), gearbox, PI servo, servo-driven plant."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_plant.actuated_plant import ServoPlant
from balancer_plant.errors import ParameterError
from balancer_plant.model import TABLE1_SIMULATOR, JointState, RobotModel
from balancer_plant.motor import (
    ActuatorParameters,
    GearboxParameters,
    MotorParameters,
    PiVelocityServo,
    ServoParameters,
    current_step,
)

MOTOR = MotorParameters()
GEARBOX = GearboxParameters()


def crouched() -> JointState:
    """The balanced crouched pose at rest."""
    q2 = -math.pi / 2
    return JointState(RobotModel(TABLE1_SIMULATOR).balanced_q1(q2), q2, 0.0, 0.0)


def test_table2_data_sheet_values_are_consistent_with_eq27() -> None:
    """At 48 V the model gives Table 2's stall torque and no-load speed (independent figures)."""
    assert MOTOR.back_emf_constant == pytest.approx(60.0 / (2 * math.pi * 274.0))
    stall_torque = MOTOR.torque_constant * 48.0 / MOTOR.resistance
    assert stall_torque == pytest.approx(0.127, rel=0.01)
    no_load_rpm = 48.0 / MOTOR.back_emf_constant * 60.0 / (2 * math.pi)
    assert no_load_rpm == pytest.approx(12_900, rel=0.03)  # the data sheet's includes friction
    assert MOTOR.electrical_time_constant == pytest.approx(55.6e-6, rel=0.01)


def test_current_step_solves_eq27_with_linear_voltage_and_speed() -> None:
    """Against scipy's solution of L di/dt = V(t) - K_e phi'(t) - R i, and quadratures."""
    v0, v_rate, w0, w_rate, i0, dt = 20.0, -4.0e4, 300.0, 2.0e4, 0.3, 2.5e-4
    ke, r, inductance = MOTOR.back_emf_constant, MOTOR.resistance, MOTOR.inductance

    def voltage(t: float) -> float:
        return v0 + v_rate * t

    def speed(t: float) -> float:
        return w0 + w_rate * t

    solution = solve_ivp(lambda t, i: [(voltage(t) - ke * speed(t) - r * i[0]) / inductance],
                         (0.0, dt), [i0], method='Radau', rtol=1e-12, atol=1e-14,
                         dense_output=True)

    def current(t: float) -> float:
        return float(solution.sol(t)[0])

    step = current_step(MOTOR, i0, v0, w0, dt, voltage_rate=v_rate, motor_acceleration=w_rate)
    assert step.end == pytest.approx(current(dt), rel=1e-8)
    assert step.mean * dt == pytest.approx(quad(current, 0, dt, limit=200)[0], rel=1e-8)
    assert step.supply_energy == pytest.approx(
        quad(lambda t: voltage(t) * current(t), 0, dt, limit=200)[0], rel=1e-8)
    assert step.copper_energy == pytest.approx(
        quad(lambda t: r * current(t) ** 2, 0, dt, limit=200)[0], rel=1e-8)
    assert step.back_emf_energy == pytest.approx(
        quad(lambda t: ke * speed(t) * current(t), 0, dt, limit=200)[0], rel=1e-8)
    magnetic = 0.5 * inductance * (step.end ** 2 - i0 ** 2)
    assert step.supply_energy == pytest.approx(
        step.copper_energy + step.back_emf_energy + magnetic, rel=1e-10)


def test_gearbox_loses_30_percent_of_the_power_in_either_direction() -> None:
    """Motoring: 0.7 N T at the joint; back-driven: N T / 0.7; the loss is never negative."""
    assert GEARBOX.joint_torque(0.01, 200.0) == pytest.approx(66 * 0.7 * 0.01)
    assert GEARBOX.joint_torque(0.01, -200.0) == pytest.approx(66 * 0.01 / 0.7)
    assert GEARBOX.joint_torque(-0.01, 200.0) == pytest.approx(-66 * 0.01 / 0.7)
    for torque in np.linspace(-0.1, 0.1, 21):
        for speed in np.linspace(-50.0, 50.0, 101):
            joint = GEARBOX.joint_torque(float(torque), float(speed))
            motor_power = torque * speed
            joint_power = joint * speed / GEARBOX.ratio
            assert motor_power - joint_power >= -1e-15
            assert GEARBOX.motor_torque(joint, float(speed)) == pytest.approx(torque, abs=1e-15)
    # continuous through standstill (no stick-slip step for the integrator)
    just_below = GEARBOX.joint_torque(0.01, -1e-9)
    just_above = GEARBOX.joint_torque(0.01, 1e-9)
    assert just_below == pytest.approx(just_above, rel=1e-9)


def test_servo_saturates_and_stops_integrating_only_into_the_limit() -> None:
    servo = PiVelocityServo(ServoParameters(kp=15.0, ki=200.0, voltage_limit=48.0))
    assert servo.output(1.0) == (15.0, False, True)
    assert servo.output(10.0) == (48.0, True, False)
    assert servo.output(-10.0) == (-48.0, True, False)
    servo.integral = 1.0  # 200 V of integral action: saturated even with a small negative error
    voltage, saturated, integrating = servo.output(-0.1)
    assert (voltage, saturated, integrating) == (48.0, True, True)


@pytest.mark.parametrize(('field', 'value', 'message'), [
    ('voltage_limit', -1.0, r'servo\.voltage_limit'),
    ('voltage_limit', 0.0, r'servo\.voltage_limit'),
    ('kp', -1.0, r'servo\.kp'),
])
def test_bad_servo_parameters_are_refused(field: str, value: float, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        ServoParameters(**{field: value})


def test_bad_motor_and_gearbox_parameters_are_refused() -> None:
    with pytest.raises(ParameterError, match=r'motor\.resistance'):
        MotorParameters(resistance=0.0)
    with pytest.raises(ParameterError, match=r'gearbox\.efficiency'):
        GearboxParameters(efficiency=1.5)
    with pytest.raises(ParameterError, match='substeps'):
        ActuatorParameters(substeps=0)


def test_negative_time_step_is_refused() -> None:
    plant = ServoPlant(TABLE1_SIMULATOR, ActuatorParameters(), crouched())
    with pytest.raises(ParameterError, match='time step'):
        plant.advance(0.0, -0.001)


def test_rotor_inertia_times_ratio_squared_is_added_at_the_hip_only() -> None:
    plant = ServoPlant(TABLE1_SIMULATOR, ActuatorParameters(), crouched())
    bare = RobotModel(TABLE1_SIMULATOR)
    extra = np.subtract(plant.model.mass_matrix(0.3), bare.mass_matrix(0.3))
    assert extra == pytest.approx([0.0, 0.0, 4.45e-7 * 66 ** 2], abs=1e-15)


def test_servo_starts_holding_the_load_and_tracks_a_velocity_command() -> None:
    """Preset at t = 0 (no sag); the PI servo then brings the hip velocity to the command."""
    plant = ServoPlant(TABLE1_SIMULATOR, ActuatorParameters(), crouched())
    for _ in range(20):
        plant.advance(0.0, 0.001)
    assert plant.state.q2 == pytest.approx(-math.pi / 2, abs=1e-9)
    assert plant.state.q1 == pytest.approx(crouched().q1, abs=1e-9)
    for _ in range(150):
        record = plant.advance(0.5, 0.001)
    assert plant.state.q2_dot == pytest.approx(0.5, rel=0.03)  # the load changes as it tips
    assert 0.0 < abs(record.voltage) < 48.0


def test_power_balance_over_a_run_closes() -> None:
    """Supply energy = copper + magnetic + K_e/K_t mismatch + gearbox loss + mechanical energy.

    The mechanical energy comes from the model's energy of the end state, independent of the
    ledger; the residual is the splitting error and must shrink with the substep.
    """
    residuals = []
    for substeps in (4, 40):
        plant = ServoPlant(TABLE1_SIMULATOR, ActuatorParameters(substeps=substeps), crouched())
        start = plant.model.energy(plant.state)
        for k in range(500):
            plant.advance(3.0 * math.sin(2 * math.pi * 3.0 * k * 0.001), 0.001)
        ledger = plant.ledger
        mechanical = plant.model.energy(plant.state) - start
        mismatch = ledger.back_emf * (1.0 - MOTOR.torque_constant / MOTOR.back_emf_constant)
        residual = ledger.electrical - (ledger.copper + ledger.magnetic + mismatch
                                        + ledger.gearbox_loss + mechanical)
        assert ledger.gearbox_loss > 0.1 * ledger.electrical  # the gearbox really loses power
        assert abs(mechanical) > 0.05 * ledger.electrical
        assert abs(residual) < 1e-4 * ledger.electrical
        residuals.append(abs(residual))
    assert residuals[1] < residuals[0] / 10


def test_integration_agrees_with_a_ten_times_finer_step() -> None:
    """Closed loop of Fig. 8 with exact encoders: 4 substeps vs 40, within 0.05 deg (Sect. 7.2 v).

    (With quantising encoders any perturbation flips counts, so runs are compared without them.)
    """
    base = load_scenario('straighten_imperfect').with_overrides(duration=2.0)
    traces = []
    for substeps in (4, 40):
        actuator = replace(ActuatorParameters(), substeps=substeps)
        imperfections = replace(base.imperfections, encoders=None, actuator=actuator)
        traces.append(simulate(replace(base, imperfections=imperfections)))
    coarse, fine = traces
    assert np.max(np.abs(coarse.voltage)) > 10.0
    difference = max(np.max(np.abs(coarse.q1 - fine.q1)), np.max(np.abs(coarse.q2 - fine.q2)))
    assert math.degrees(difference) < 0.05


def test_anti_windup_keeps_the_integrator_at_the_limit_while_saturated() -> None:
    """Clamping: 50 ms of an unreachable command winds z up only to what the limit needs."""
    actuator = ActuatorParameters()
    plant = ServoPlant(TABLE1_SIMULATOR, actuator, crouched())
    saturated = []
    for _ in range(50):
        saturated.append(plant.advance(50.0, 0.001).saturated)
    assert all(saturated[1:])
    limit = actuator.servo.voltage_limit / actuator.servo.ki
    assert plant.servo.integral < limit  # without clamping: about 50 rad/s x 0.05 s = 2.5 rad
