"""The robot driven through the actuator of Sect. 7.2 v: PI velocity servo, DC motor, gearbox.

State: the joints (q, q'), the motor current i and the servo's integrator z. The motor's
electrical time constant L/R (56 us) is far below any mechanical one, so each substep of
length h = Ts / substeps is split: the servo voltage V and the motor speed are taken linear in
time (rates from the hip acceleration predicted at the substep's start), the current is
advanced EXACTLY for them (eq 27), and the joints take one RK4 step with the mean gearbox
torque held; z integrates the velocity error exactly over the substep's joint motion. See
docs/imperfections.md for the agreement with finer steps and the energy balance.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

from balancer_plant.dynamics import Constants, accelerations, rk4_step_from, state_terms
from balancer_plant.errors import ParameterError
from balancer_plant.jit import jitable
from balancer_plant.model import JointState, RobotModel, RobotParameters
from balancer_plant.motor import (
    ActuatorParameters,
    PiVelocityServo,
    current_step_decayed,
    decay_terms,
    gearbox_joint_torque,
    pi_servo_output,
)
from balancer_plant.plant_stage import PeriodRecord

ServoPeriod = tuple[float, float, float, float, float, float, float, float, bool,
                    float, float, float, float, float]
"""What :func:`servo_period` returns: q1, q2, q1', q2', current, z, mean hip torque, mean
voltage, saturated, and the five energies of :class:`EnergyLedger` (electrical, copper,
back_emf, motor_shaft, joint) accumulated."""


@jitable
def servo_period(k: Constants, motor: tuple[float, float, float, float],
                 gearbox: tuple[float, float, float], gains: tuple[float, float, float],
                 enabled: bool, q1: float, q2: float, w1: float, w2: float, current: float,
                 integral: float, velocity_command: float, period: float, substeps: int,
                 electrical: float, copper: float, back_emf: float, motor_shaft: float,
                 joint: float) -> ServoPeriod:
    """One control period of the servo plant with the velocity command held (module docstring).

    ``motor`` is :meth:`MotorParameters.as_tuple`, ``gearbox`` and ``gains`` the gearbox's and
    servo's ``as_tuple``; the energies are the ledger's so far.
    """
    r, ke, tau, kt = motor
    ratio, efficiency, creep = gearbox
    kp, ki, limit = gains
    h = period / substeps
    decay = decay_terms(h / tau)  # the same every substep
    torque_sum = voltage_sum = 0.0
    saturated = False
    for _ in range(substeps):
        error = velocity_command - w2
        voltage, clipped, integrating = pi_servo_output(enabled, kp, ki, limit, integral, error)
        saturated = saturated or clipped
        speed = ratio * w2
        # Predicted hip acceleration: V and phi' vary linearly over the substep. The state's
        # terms serve the RK4 step's first stage too (the same numbers, evaluated once).
        terms = state_terms(k, q1, q2, w1, w2)
        _, alpha = accelerations(
            terms, gearbox_joint_torque(ratio, efficiency, creep, kt * current, speed))
        rate = 0.0
        if not clipped and enabled:
            end = voltage + h * (ki * error - kp * alpha)
            end = max(-limit, min(limit, end))
            rate = (end - voltage) / h
        end_current, mean, supply, heat, emf = current_step_decayed(
            decay, r, ke, tau, current, voltage, speed, h, rate, ratio * alpha)
        motor_torque = kt * mean
        joint_torque = gearbox_joint_torque(ratio, efficiency, creep, motor_torque,
                                            speed + 0.5 * h * ratio * alpha)
        a1, b1 = accelerations(terms, joint_torque)
        n1, n2, v1, v2 = rk4_step_from(k, q1, q2, w1, w2, joint_torque, h, a1, b1)
        travel = n2 - q2
        if integrating:
            integral += velocity_command * h - travel
        electrical += supply
        copper += heat
        back_emf += emf
        motor_shaft += motor_torque * ratio * travel
        joint += joint_torque * travel
        torque_sum += joint_torque
        voltage_sum += voltage + 0.5 * h * rate
        current = end_current
        q1, q2, w1, w2 = n1, n2, v1, v2
    return (q1, q2, w1, w2, current, integral, torque_sum / substeps, voltage_sum / substeps,
            saturated, electrical, copper, back_emf, motor_shaft, joint)


@functools.lru_cache(maxsize=256)
def with_rotor_inertia(parameters: RobotParameters, actuator: ActuatorParameters
                       ) -> RobotParameters:
    """The robot with the rotor inertia times ratio^2 added at the hip (Sect. 7.2 v).

    Memoised (both arguments are frozen, the result too): checking the new parameters took
    20 us of a fallen compiled run's 0.3-0.5 ms fixed cost, and a sweep builds the same plant
    every run."""
    return replace(parameters, hip_inertia=parameters.hip_inertia + actuator.reflected_inertia)


@dataclass
class EnergyLedger:
    """Energies (J) accumulated since the plant was built, term by term, for a power balance."""

    inductance: float
    """L of the motor (H)."""
    initial_current: float
    """Motor current when the ledger was opened (A)."""
    current: float
    """Motor current now (A)."""
    electrical: float = 0.0
    """Integral of V i: energy delivered by the supply."""
    copper: float = 0.0
    """Integral of R i^2."""
    back_emf: float = 0.0
    """Integral of K_e phi' i: electrical power turned into mechanical."""
    motor_shaft: float = 0.0
    """Work of the motor torque K_t i on the rotor."""
    joint: float = 0.0
    """Work of the gearbox torque on the hip joint."""

    @property
    def magnetic(self) -> float:
        """Change of the energy stored in the inductance, L (i^2 - i0^2) / 2."""
        return 0.5 * self.inductance * (self.current ** 2 - self.initial_current ** 2)

    @property
    def gearbox_loss(self) -> float:
        """Motor-shaft work that did not reach the joint (never negative)."""
        return self.motor_shaft - self.joint


class ServoPlant:
    """The plant of Fig. 7 with the actuator: a hip velocity command in, the joints out."""

    def __init__(self, parameters: RobotParameters, actuator: ActuatorParameters,
                 state: JointState) -> None:
        self.actuator = actuator
        self.model = RobotModel(with_rotor_inertia(parameters, actuator))
        self.state = state
        self.servo = PiVelocityServo(actuator.servo)
        self.current = 0.0
        self._hold(state)
        self.ledger = EnergyLedger(inductance=actuator.motor.inductance,
                                   initial_current=self.current, current=self.current)

    def _hold(self, state: JointState) -> None:
        """Preset current and integrator so the servo holds the hip still at t = 0 (q2'' = 0)."""
        motor, gearbox = self.actuator.motor, self.actuator.gearbox
        speed = gearbox.ratio * state.q2_dot
        joint_torque = self.model.hip_torque_for_acceleration(state, 0.0)
        motor_torque = gearbox.motor_torque(joint_torque, speed)
        self.current = motor_torque / motor.torque_constant
        self.servo.preset(motor.resistance * self.current + motor.back_emf_constant * speed)

    def hold_command(self) -> float:
        """The velocity command that keeps the hip as it is: its present velocity."""
        return self.state.q2_dot

    def advance(self, velocity_command: float, period: float) -> PeriodRecord:
        """Integrate over one period (s) with the hip velocity command (rad/s) held."""
        if not period > 0.0:
            raise ParameterError(f'plant time step must be positive, got {period} s')
        actuator, servo, ledger = self.actuator, self.servo, self.ledger
        start_current = self.current
        (q1, q2, w1, w2, self.current, servo.integral, hip_torque, voltage, saturated,
         ledger.electrical, ledger.copper, ledger.back_emf, ledger.motor_shaft,
         ledger.joint) = servo_period(
            self.model.constants, actuator.motor.as_tuple(), actuator.gearbox.as_tuple(),
            actuator.servo.as_tuple(), servo.enabled, *self.state, self.current,
            servo.integral, velocity_command, period, actuator.substeps, ledger.electrical,
            ledger.copper, ledger.back_emf, ledger.motor_shaft, ledger.joint)
        self.state = JointState(q1, q2, w1, w2)
        ledger.current = self.current
        return PeriodRecord(hip_torque=hip_torque, voltage=voltage, current=start_current,
                            saturated=saturated, safe_state=not servo.enabled)

    def switch_off(self) -> None:
        """Safe state behind the servo: servo off, 0 V on the motor (not zero torque: the
        shorted motor brakes the hip through the gearbox, about -0.4 to -0.58 N m s/rad times
        q2' at the joint, and holds nothing against gravity)."""
        self.servo.switch_off()
