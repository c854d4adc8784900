"""Rigid-body model of the 2D balancer (Azad & Featherstone 2015, Sect. 2).

Angle conventions, used everywhere in the project (REP 103: SI units, radians):

* ``q1`` is the passive foot joint, measured from the horizontal ground to link 1,
  counter-clockwise positive. Upright is ``q1 = pi/2``.
* ``q2`` is the actuated hip joint, the angle of link 2 relative to link 1.
  Straight is ``q2 = 0``; the paper's "crouched" pose is ``q2 = -pi/2``.
* The foot is the origin; x is horizontal, y points up.

The equations themselves are the plain scalar functions of :mod:`balancer_plant.dynamics` (one
copy, also compiled by the offline simulator's fast path); :class:`RobotModel` calls them with its
constants. They run once or more per 1 ms control step in both the offline simulator and the ROS
nodes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, NamedTuple

from balancer_plant import dynamics
from balancer_plant.checks import Limits
from balancer_plant.errors import ParameterError, TargetError

STANDARD_GRAVITY = 9.81
"""Acceleration of gravity in m/s^2 (the paper does not state the value it used)."""


class JointState(NamedTuple):
    """Joint positions (rad) and velocities (rad/s) of the two joints."""

    q1: float
    q2: float
    q1_dot: float
    q2_dot: float


_MASS = Limits(0.0, 1e3, exclusive_minimum=True, unit='kg',
               reason='a tabletop to a human-sized robot; larger is a typo')
_LENGTH = Limits(0.0, 100.0, exclusive_minimum=True, unit='m',
                 reason='a link of up to 100 m; larger is a typo')
_INERTIA = Limits(0.0, 1e4, exclusive_minimum=True, unit='kg m^2',
                  reason='the inertia of a 1000 kg, 10 m link is of this order')
ROBOT_LIMITS: dict[str, Limits] = {
    'm1': _MASS, 'm2': _MASS, 'l1': _LENGTH, 'lc1': _LENGTH, 'l2': _LENGTH, 'lc2': _LENGTH,
    'I1': _INERTIA, 'I2': _INERTIA,
    'g': Limits(0.0, 100.0, exclusive_minimum=True, unit='m/s^2',
                reason='up to about 10 g; a balancer needs gravity > 0'),
    'hip_inertia': Limits(0.0, 1e4, unit='kg m^2',
                          reason='zero for the bare mechanism; a rotor inertia x ratio^2'),
}
"""The range of each robot parameter (docs/scenarios.md): finite, physically meaningful, and far
from where the dynamics (eqs 1-5) overflow a float."""
MAX_RATE = 100.0
"""Largest initial joint rate |q_dot| (rad/s): about 16 turns a second, far beyond any balancing
motion; the dynamics' centripetal terms (q_dot^2) overflow long before 1e300."""
RATE_LIMITS = Limits(-MAX_RATE, MAX_RATE, unit='rad/s',
                     reason='about 16 turns a second, far beyond any balancing motion')
"""The range of an initial joint rate (scenario ``initial_state``, plant ``initial.*_dot``)."""


@dataclass(frozen=True)
class RobotParameters:
    """Physical parameters of Fig. 1 / Table 1 (SI units).

    ``hip_inertia`` is an extra inertia seen by the hip joint alone, e.g. a motor's rotor inertia
    times the square of the gear ratio (Sect. 7.2 v); it adds to the (2,2) element of the mass
    matrix only, and is zero for the bare mechanism of Table 1.
    """

    m1: float
    """Mass of link 1 (kg)."""
    l1: float
    """Length of link 1, foot to hip (m)."""
    lc1: float
    """Distance from the foot to the CoM of link 1 (m)."""
    I1: float
    """Moment of inertia of link 1 about its CoM (kg m^2)."""
    m2: float
    """Mass of link 2 (kg)."""
    l2: float
    """Length of link 2, hip to tip (m). Used only for drawing and ground contact."""
    lc2: float
    """Distance from the hip to the CoM of link 2 (m)."""
    I2: float
    """Moment of inertia of link 2 about its CoM (kg m^2)."""
    g: float = STANDARD_GRAVITY
    """Acceleration of gravity (m/s^2)."""
    hip_inertia: float = 0.0
    """Extra inertia on the hip joint only, e.g. rotor inertia x gear ratio^2 (kg m^2)."""

    def __post_init__(self) -> None:
        for item in fields(self):
            message = ROBOT_LIMITS[item.name].message(f'robot parameter {item.name}',
                                                      getattr(self, item.name))
            if message:
                raise ParameterError(message)
        if self.lc1 > self.l1:
            raise ParameterError(f'lc1 ({self.lc1} m) must not exceed l1 ({self.l1} m)')
        if self.lc2 > self.l2:
            raise ParameterError(f'lc2 ({self.lc2} m) must not exceed l2 ({self.l2} m)')

    @classmethod
    def from_mapping(cls, values: dict[str, Any], *, base: RobotParameters | None = None,
                     where: str = 'robot') -> RobotParameters:
        """Build parameters from a mapping (e.g. a scenario file), starting from ``base``."""
        known = {item.name for item in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(f'{where}: unknown parameter(s) {", ".join(unknown)}; '
                                 f'known: {", ".join(sorted(known))}')
        merged: dict[str, Any] = asdict(base) if base is not None else {}
        merged.update(values)
        missing = sorted(known - set(merged) - {'g', 'hip_inertia'})
        if missing:
            raise ParameterError(f'{where}: missing parameter(s) {", ".join(missing)}')
        try:
            return cls(**merged)
        except ParameterError as error:
            raise ParameterError(f'{where}: {error}') from None

    def as_dict(self) -> dict[str, float]:
        """The parameters as a plain mapping."""
        return asdict(self)


TABLE1_SIMULATOR = RobotParameters(m1=0.49, l1=0.4, lc1=0.1714, I1=0.0036,
                                   m2=0.11, l2=0.6, lc2=0.4364, I2=0.0043)
"""Table 1, middle column: the 'exact' model used by the simulator ("good balancer")."""

TABLE1_CONTROLLER = RobotParameters(m1=0.44, l1=0.4, lc1=0.1543, I1=0.0032,
                                    m2=0.1, l2=0.6, lc2=0.4078, I2=0.0039)
"""Table 1, right column: the 'estimated' model of Sect. 7.2 ii, used by the controller."""

PARAMETER_SETS: dict[str, RobotParameters] = {
    'table1_simulator': TABLE1_SIMULATOR,
    'table1_controller': TABLE1_CONTROLLER,
}
"""Named parameter sets a scenario file can refer to."""


@dataclass(frozen=True)
class DynamicsConstants:
    """The lumped constants c, c1..c5 below eq (2), and gravity."""

    c: float
    c1: float
    c2: float
    c3: float
    c4: float
    c5: float
    g: float
    hip_inertia: float

    @classmethod
    def from_parameters(cls, p: RobotParameters) -> DynamicsConstants:
        """Constants of eqs (1)-(2) from the link parameters."""
        return cls(c=p.m1 + p.m2,
                   c1=p.m1 * p.lc1 ** 2 + p.m2 * p.l1 ** 2 + p.I1,
                   c2=p.m2 * p.lc2 ** 2 + p.I2,
                   c3=p.m2 * p.l1 * p.lc2,
                   c4=p.m1 * p.lc1 + p.m2 * p.l1,
                   c5=p.m2 * p.lc2,
                   g=p.g, hip_inertia=p.hip_inertia)

    def as_tuple(self) -> dynamics.Constants:
        """(c, c1..c5, g, hip_inertia): the argument of :mod:`balancer_plant.dynamics`."""
        return (self.c, self.c1, self.c2, self.c3, self.c4, self.c5, self.g, self.hip_inertia)


class RobotModel:
    """Dynamics and derived quantities of the 2D balancer, eqs (1)-(5), (10), (24), (28)."""

    def __init__(self, parameters: RobotParameters) -> None:
        self.parameters = parameters
        self.k = DynamicsConstants.from_parameters(parameters)
        self.constants = self.k.as_tuple()
        """``k`` as the tuple the functions of :mod:`balancer_plant.dynamics` take."""

    def __repr__(self) -> str:
        return f'RobotModel({self.parameters!r})'

    def mass_matrix(self, q2: float) -> tuple[float, float, float]:
        """Joint-space inertia matrix (H11, H12, H22) of eqs (1)-(2); H22 includes hip_inertia."""
        return dynamics.mass_matrix(self.constants, q2)

    def bias_forces(self, state: JointState) -> tuple[float, float]:
        """Velocity-product plus gravity terms (C + G) of eqs (1) and (2), in N m."""
        q1, q2, w1, w2 = state
        return dynamics.bias_forces(self.constants, q1, q2, w1, w2)

    def forward_dynamics(self, state: JointState, torque: float) -> tuple[float, float]:
        """Joint accelerations (q1'', q2'') for a hip torque, solving eqs (1)-(2)."""
        q1, q2, w1, w2 = state
        return dynamics.forward_dynamics(self.constants, q1, q2, w1, w2, torque)

    def hip_torque_for_acceleration(self, state: JointState, q2_ddot: float) -> float:
        """Hip torque that produces a given hip acceleration (inverse of the actuated row)."""
        h11, h12, h22 = self.mass_matrix(state.q2)
        b1, b2 = self.bias_forces(state)
        q1_ddot = -(h12 * q2_ddot + b1) / h11
        return h12 * q1_ddot + h22 * q2_ddot + b2

    def state_derivative(self, state: JointState, torque: float) -> JointState:
        """Time derivative of the state for a hip torque."""
        a1, a2 = self.forward_dynamics(state, torque)
        return JointState(state.q1_dot, state.q2_dot, a1, a2)

    def com_x(self, q1: float, q2: float) -> float:
        """Horizontal CoM position relative to the foot, X of eq (3), in m."""
        return dynamics.com_x(self.constants, q1, q2)

    def com_y(self, q1: float, q2: float) -> float:
        """CoM height above the foot, in m."""
        k = self.k
        return (k.c4 * math.sin(q1) + k.c5 * math.sin(q1 + q2)) / k.c

    def com_x_rate(self, state: JointState) -> float:
        """Time derivative of X, in m/s."""
        q1, q2, w1, w2 = state
        return dynamics.com_x_rate(self.constants, q1, q2, w1, w2)

    def angular_momentum(self, state: JointState) -> float:
        """Angular momentum about the foot, L of eq (4), in kg m^2/s."""
        return dynamics.angular_momentum(self.constants, state.q2, state.q1_dot, state.q2_dot)

    def gravity_torque_hip(self, q1: float, q2: float) -> float:
        """Gravity term of the hip equation, tau_g of eq (9), in N m."""
        return dynamics.gravity_torque_hip(self.constants, q1, q2)

    def energy(self, state: JointState) -> float:
        """Kinetic plus potential energy (J), zero potential at the foot's height."""
        k = self.k
        h11, h12, h22 = self.mass_matrix(state.q2)
        w1, w2 = state.q1_dot, state.q2_dot
        kinetic = 0.5 * (h11 * w1 * w1 + 2.0 * h12 * w1 * w2 + h22 * w2 * w2)
        potential = k.g * (k.c4 * math.sin(state.q1) + k.c5 * math.sin(state.q1 + state.q2))
        return kinetic + potential

    def balanced_q1(self, q2: float) -> float:
        """The unstable balanced q1 for a hip angle q2, eq (10) via Appendix II: q1 = pi/2 - phi.

        Raises TargetError at a neutral balance (r = 0 of Appendix II: CoM at the foot for any q1).
        """
        k = self.k
        x = k.c4 + k.c5 * math.cos(q2)
        y = k.c5 * math.sin(q2)
        if math.hypot(x, y) <= 1e-9 * (k.c4 + k.c5):
            raise TargetError(f'q2 = {q2:.6g} rad is a neutral balance (CoM on the foot '
                              'for every q1): no unique balanced configuration')
        return 0.5 * math.pi - math.atan2(y, x)

    def balanced_q1_slope(self, q2: float) -> float:
        """d q1_balanced / d q2 = -(c5^2 + c4 c5 cos q2) / r^2 (derivative of Appendix II's phi)."""
        k = self.k
        cos2 = math.cos(q2)
        r2 = k.c4 ** 2 + k.c5 ** 2 + 2.0 * k.c4 * k.c5 * cos2
        return -(k.c5 ** 2 + k.c4 * k.c5 * cos2) / r2

    def balanced_angular_momentum(self, q2: float, q2_dot: float) -> float:
        """L_d of eq (24): angular momentum when moving along the balanced configurations."""
        h11, h12, _ = self.mass_matrix(q2)
        q1_dot = self.balanced_q1_slope(q2) * q2_dot
        return h11 * q1_dot + h12 * q2_dot

    def joint_positions(self, q1: float, q2: float) -> tuple[tuple[float, float], ...]:
        """Foot, hip and tip positions (x, y) in m, for drawing and ground contact."""
        return dynamics.joint_positions(self.parameters.l1, self.parameters.l2, q1, q2)
