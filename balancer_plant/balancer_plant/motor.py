"""The hip actuator of Sect. 7.2 v: DC motor (eq 27, Table 2), gearbox and PI velocity servo.

Units: SI at the motor shaft for the motor (rad/s, N m, V, A); the servo works in JOINT units
(its gains are V per rad/s and V per rad of hip-joint velocity error), see docs/imperfections.md.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from balancer_plant.checks import check_number
from balancer_plant.errors import ParameterError
from balancer_plant.jit import jitable

RPM_PER_V_TO_RAD_PER_S_PER_V = 2.0 * math.pi / 60.0
"""A speed constant in rpm/V times this is in (rad/s)/V."""


def back_emf_constant(speed_constant_rpm_per_v: float) -> float:
    """K_e of eq (27) in V s/rad from a data sheet's speed constant in rpm/V."""
    speed = check_number('speed_constant_rpm_per_v', speed_constant_rpm_per_v, minimum=0.0,
                         exclusive_minimum=True, unit='rpm/V')
    return 1.0 / (speed * RPM_PER_V_TO_RAD_PER_S_PER_V)


@dataclass(frozen=True)
class MotorParameters:
    """Eq (27) parameters; defaults are Table 2 (Maxon 283860)."""

    resistance: float = 13.1
    """Terminal resistance R (ohm)."""
    inductance: float = 0.729e-3
    """Terminal inductance L (H)."""
    torque_constant: float = 34.8e-3
    """K_t (N m/A)."""
    speed_constant_rpm_per_v: float = 274.0
    """Speed constant (rpm/V), as on the data sheet; K_e = 1 / speed constant."""
    rotor_inertia: float = 4.45e-7
    """Rotor inertia (kg m^2); 4.45 g cm^2."""

    def __post_init__(self) -> None:
        for name in ('resistance', 'inductance', 'torque_constant', 'speed_constant_rpm_per_v'):
            check_number(f'motor.{name}', getattr(self, name), minimum=0.0,
                         exclusive_minimum=True)
        check_number('motor.rotor_inertia', self.rotor_inertia, minimum=0.0)

    @functools.cached_property
    def back_emf_constant(self) -> float:
        """K_e of eq (27) (V s/rad); computed once, it is read several times per substep."""
        return back_emf_constant(self.speed_constant_rpm_per_v)

    @property
    def electrical_time_constant(self) -> float:
        """L / R (s), about 56 us for Table 2."""
        return self.inductance / self.resistance

    def as_tuple(self) -> tuple[float, float, float, float]:
        """(R, K_e, L/R, K_t): what :func:`current_step_terms` and the servo plant use."""
        return (self.resistance, self.back_emf_constant, self.electrical_time_constant,
                self.torque_constant)


@jitable
def gearbox_joint_torque(ratio: float, efficiency: float, creep_speed: float,
                         motor_torque: float, motor_speed: float) -> float:
    """Torque at the joint for a motor torque T; the loss always opposes the power flow.

    Motor driving the load (T phi' > 0): ratio * efficiency * T. Load back-driving the
    motor: ratio * T / efficiency (the joint supplies the loss too). Between, within
    +-creep_speed, the factor blends linearly through 1, so the torque is continuous.
    """
    speed = motor_speed if motor_torque >= 0.0 else -motor_speed
    blend = min(abs(speed) / creep_speed, 1.0)
    if speed >= 0.0:
        factor = 1.0 - (1.0 - efficiency) * blend
    else:
        factor = 1.0 + (1.0 / efficiency - 1.0) * blend
    return ratio * factor * motor_torque


@dataclass(frozen=True)
class GearboxParameters:
    """A zero-backlash, inertia-free reduction (Maxon 166940): ratio and efficiency."""

    ratio: float = 66.0
    """Motor revolutions per joint revolution."""
    efficiency: float = 0.7
    """Fraction of the power that passes through, in whichever direction it flows."""
    creep_speed: float = 10.0
    """Motor speed (rad/s) below which the efficiency blends linearly to 1 at standstill."""

    def __post_init__(self) -> None:
        check_number('gearbox.ratio', self.ratio, minimum=0.0, exclusive_minimum=True)
        check_number('gearbox.efficiency', self.efficiency, minimum=0.0, exclusive_minimum=True,
                     maximum=1.0)
        check_number('gearbox.creep_speed', self.creep_speed, minimum=0.0,
                     exclusive_minimum=True, unit='rad/s')

    def joint_torque(self, motor_torque: float, motor_speed: float) -> float:
        """Torque at the joint for a motor torque T (:func:`gearbox_joint_torque`)."""
        return gearbox_joint_torque(self.ratio, self.efficiency, self.creep_speed, motor_torque,
                                    motor_speed)

    def as_tuple(self) -> tuple[float, float, float]:
        """(ratio, efficiency, creep_speed), for the compiled simulator loop."""
        return self.ratio, self.efficiency, self.creep_speed

    def motor_torque(self, joint_torque: float, motor_speed: float) -> float:
        """The motor torque that gives ``joint_torque`` at this speed (inverse of joint_torque)."""
        sign = 1.0 if joint_torque >= 0.0 else -1.0
        return joint_torque / abs(self.joint_torque(sign, motor_speed))


@dataclass(frozen=True)
class ServoParameters:
    """PI velocity servo of Sect. 7.2 v, in joint units, with its voltage limit."""

    kp: float = 15.0
    """Proportional gain (V per rad/s of hip-joint velocity error)."""
    ki: float = 200.0
    """Integral gain (V per rad of integrated hip-joint velocity error)."""
    voltage_limit: float = 48.0
    """The output saturates at +-voltage_limit (V)."""

    def __post_init__(self) -> None:
        check_number('servo.kp', self.kp, minimum=0.0)
        check_number('servo.ki', self.ki, minimum=0.0)
        check_number('servo.voltage_limit', self.voltage_limit, minimum=0.0,
                     exclusive_minimum=True, unit='V')

    def as_tuple(self) -> tuple[float, float, float]:
        """(kp, ki, voltage_limit), for the compiled simulator loop."""
        return self.kp, self.ki, self.voltage_limit


@dataclass(frozen=True)
class ActuatorParameters:
    """The whole actuator of Sect. 7.2 v and the plant's integration substeps per period."""

    motor: MotorParameters = MotorParameters()
    gearbox: GearboxParameters = GearboxParameters()
    servo: ServoParameters = ServoParameters()
    substeps: int = 4
    """Integration substeps per control period (see actuated_plant.py)."""

    def __post_init__(self) -> None:
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int):
            raise ParameterError(f'actuator.substeps must be a whole number, '
                                 f'got {self.substeps!r}')
        check_number('actuator.substeps', self.substeps, minimum=1, maximum=10_000)

    @property
    def reflected_inertia(self) -> float:
        """Rotor inertia times the square of the gear ratio (kg m^2), seen by the hip joint."""
        return self.motor.rotor_inertia * self.gearbox.ratio ** 2


@dataclass(frozen=True)
class CurrentStep:
    """Result of :func:`current_step`: end and mean current, and the energies of the interval."""

    end: float
    """Current at the end of the interval (A)."""
    mean: float
    """Mean current over the interval (A): the torque-producing current."""
    supply_energy: float
    """Integral of V i (J)."""
    copper_energy: float
    """Integral of R i^2 (J)."""
    back_emf_energy: float
    """Integral of K_e phi' i (J): electrical energy converted to mechanical."""


@jitable
def decay_integrals(x: float) -> tuple[float, float]:
    """(1 - e^-x)/x and (1 - (1 + x) e^-x)/x^2: integrals of e^-t and t e^-t over [0, x] / x^k."""
    if x < 1e-4:
        return 1.0 - 0.5 * x + x * x / 6.0, 0.5 - x / 3.0 + x * x / 8.0
    decay = math.exp(-x)
    return -math.expm1(-x) / x, (-math.expm1(-x) - x * decay) / (x * x)


DecayTerms = tuple[float, float, float, float]
"""(e0, e1, e0 at 2x, e^-x) for x = dt / tau: :func:`decay_terms`."""


@jitable
def decay_terms(x: float) -> DecayTerms:
    """Everything :func:`current_step_terms` needs of the exponential decay over x = dt / tau
    (L/R): :func:`decay_integrals` at x and its first at 2x, and e^-x. A function of dt and the
    motor alone, so a caller stepping many equal dt computes it once."""
    e0, e1 = decay_integrals(x)
    e0_double, _ = decay_integrals(2.0 * x)
    return e0, e1, e0_double, math.exp(-x)


@jitable
def current_step_terms(r: float, ke: float, tau: float, current: float, voltage: float,
                       motor_speed: float, dt: float, voltage_rate: float,
                       motor_acceleration: float) -> tuple[float, float, float, float, float]:
    """Exact solution of eq (27)'s circuit over dt for a voltage and speed linear in time.

    With V = V0 + V' t and phi' = w0 + w' t the steady current i_ss = (V - K_e phi') / R is
    c0 + c1 t, and i(t) = c0 + c1 (t - L/R) + (i0 - c0 + c1 L/R) exp(-t R / L). Returns the
    fields of :class:`CurrentStep` in order (R, K_e, tau = L/R as :meth:`MotorParameters.as_tuple`).
    """
    return current_step_decayed(decay_terms(dt / tau), r, ke, tau, current, voltage,
                                motor_speed, dt, voltage_rate, motor_acceleration)


@jitable
def current_step_decayed(decay_of_dt: DecayTerms, r: float, ke: float, tau: float,
                         current: float, voltage: float, motor_speed: float, dt: float,
                         voltage_rate: float, motor_acceleration: float
                         ) -> tuple[float, float, float, float, float]:
    """:func:`current_step_terms` given :func:`decay_terms` of dt / tau (the same numbers)."""
    e0, e1, e0_double, decay = decay_of_dt
    c0 = (voltage - ke * motor_speed) / r
    c1 = (voltage_rate - ke * motor_acceleration) / r
    a = c0 - c1 * tau
    b = c1
    f = current - a
    dt_cubed = dt * dt * dt  # a product, not **: numba and CPython round powers differently
    j0 = dt * e0
    j1 = dt * dt * e1
    integral = a * dt + 0.5 * b * dt * dt + f * j0
    moment = 0.5 * a * dt * dt + b * dt_cubed / 3.0 + f * j1
    square = (a * a * dt + a * b * dt * dt + b * b * dt_cubed / 3.0
              + 2.0 * f * (a * j0 + b * j1) + f * f * dt * e0_double)
    return (a + b * dt + f * decay, integral / dt,
            voltage * integral + voltage_rate * moment, r * square,
            ke * (motor_speed * integral + motor_acceleration * moment))


def current_step(motor: MotorParameters, current: float, voltage: float, motor_speed: float,
                 dt: float, *, voltage_rate: float = 0.0,
                 motor_acceleration: float = 0.0) -> CurrentStep:
    """:func:`current_step_terms` for a motor, as a :class:`CurrentStep`."""
    r, ke, tau, _ = motor.as_tuple()
    return CurrentStep(*current_step_terms(r, ke, tau, current, voltage, motor_speed, dt,
                                           voltage_rate, motor_acceleration))


@jitable
def pi_servo_output(enabled: bool, kp: float, ki: float, voltage_limit: float,
                    integral: float, error: float) -> tuple[float, bool, bool]:
    """V = sat(kp e + ki z): the voltage, whether it saturated, whether z integrates (clamping
    anti-windup: not while saturated by an error that drives it further); 0 V once off."""
    if not enabled:
        return 0.0, False, False
    demand = kp * error + ki * integral
    if demand > voltage_limit:
        return voltage_limit, True, error < 0.0
    if demand < -voltage_limit:
        return -voltage_limit, True, error > 0.0
    return demand, False, True


class PiVelocityServo:
    """The continuous PI servo of Sect. 7.2 v with clamping anti-windup.

    V = sat(kp e + ki z), e = commanded - actual hip velocity, z' = e; while the output is
    saturated, z stops integrating errors that would drive it further into saturation.
    """

    def __init__(self, parameters: ServoParameters, integral: float = 0.0) -> None:
        self.parameters = parameters
        self.integral = integral
        """z: the integrated velocity error (rad)."""
        self.enabled = True
        """False once switched off: 0 V out, z frozen."""

    def output(self, error: float) -> tuple[float, bool, bool]:
        """Voltage for a velocity error (rad/s); whether it saturated; whether z integrates."""
        p = self.parameters
        return pi_servo_output(self.enabled, p.kp, p.ki, p.voltage_limit, self.integral, error)

    def switch_off(self) -> None:
        """Servo off: the drive puts 0 V on the motor from now on (its windings shorted through
        the bridge, so the back-EMF brakes the motor), and z stops integrating."""
        self.enabled = False

    def preset(self, voltage: float) -> None:
        """Set z so that a zero error outputs ``voltage`` (a servo already holding a load)."""
        p = self.parameters
        self.integral = voltage / p.ki if p.ki > 0.0 else 0.0
