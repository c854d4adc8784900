"""The model's equations as plain scalar functions: the one copy of the maths of Sect. 2.

Every function takes the lumped constants ``k = (c, c1, c2, c3, c4, c5, g, hip_inertia)`` of
eqs (1)-(2) (:meth:`balancer_plant.model.DynamicsConstants.as_tuple`) and floats, and returns
floats or tuples of floats. :class:`~balancer_plant.model.RobotModel`,
:class:`~balancer_plant.plant.TorquePlant` and :func:`~balancer_plant.fall.fall_reason` call
them, and the offline simulator's compiled loop calls the same functions compiled by numba
(:mod:`balancer_plant.jit`), so both paths compute the same numbers from one source.
"""

from __future__ import annotations

import math

from balancer_plant.jit import jitable

Constants = tuple[float, float, float, float, float, float, float, float]
"""(c, c1, c2, c3, c4, c5, g, hip_inertia): the constants below eq (2), gravity, hip inertia."""

State = tuple[float, float, float, float]
"""(q1, q2, q1', q2') in rad and rad/s."""

FALL_NONE = 0
FALL_NOT_FINITE = 1
FALL_HIP = 2
FALL_TIP = 3
"""Codes of :func:`fall_code`: not fallen, state not finite, hip or tip of link 2 on the ground."""


@jitable
def mass_matrix(k: Constants, q2: float) -> tuple[float, float, float]:
    """Joint-space inertia matrix (H11, H12, H22) of eqs (1)-(2); H22 includes hip_inertia."""
    c = k[3] * math.cos(q2)
    return k[1] + k[2] + 2.0 * c, k[2] + c, k[2] + k[7]


@jitable
def bias_forces(k: Constants, q1: float, q2: float, w1: float, w2: float
                ) -> tuple[float, float]:
    """Velocity-product plus gravity terms (C + G) of eqs (1) and (2), in N m."""
    _, _, _, c3, c4, c5, g, _ = k
    s2 = math.sin(q2)
    g12 = c5 * g * math.cos(q1 + q2)
    return (-c3 * s2 * (2.0 * w1 * w2 + w2 * w2) + c4 * g * math.cos(q1) + g12,
            c3 * s2 * w1 * w1 + g12)


Terms = tuple[float, float, float, float, float]
"""(H11, H12, H22, b1, b2) at one state: :func:`state_terms`, what :func:`accelerations` solves."""


@jitable
def state_terms(k: Constants, q1: float, q2: float, w1: float, w2: float) -> Terms:
    """The mass matrix and the bias forces of eqs (1)-(2) at a state (all its trigonometry), so
    that several torques at the same state cost one evaluation (:func:`accelerations`)."""
    h11, h12, h22 = mass_matrix(k, q2)
    b1, b2 = bias_forces(k, q1, q2, w1, w2)
    return h11, h12, h22, b1, b2


@jitable
def accelerations(terms: Terms, torque: float) -> tuple[float, float]:
    """Joint accelerations (q1'', q2'') for a hip torque at the state of ``terms`` (eqs (1)-(2))."""
    h11, h12, h22, b1, b2 = terms
    r1 = -b1
    r2 = torque - b2
    det = h11 * h22 - h12 * h12
    return (h22 * r1 - h12 * r2) / det, (h11 * r2 - h12 * r1) / det


@jitable
def forward_dynamics(k: Constants, q1: float, q2: float, w1: float, w2: float,
                     torque: float) -> tuple[float, float]:
    """Joint accelerations (q1'', q2'') for a hip torque, solving eqs (1)-(2): H q'' = tau - b."""
    return accelerations(state_terms(k, q1, q2, w1, w2), torque)


@jitable
def rk4_step(k: Constants, q1: float, q2: float, w1: float, w2: float, torque: float,
             dt: float) -> State:
    """One classical Runge-Kutta step of length dt (s) of eqs (1)-(2) with the torque held."""
    a1, b1 = forward_dynamics(k, q1, q2, w1, w2, torque)
    return rk4_step_from(k, q1, q2, w1, w2, torque, dt, a1, b1)


@jitable
def rk4_step_from(k: Constants, q1: float, q2: float, w1: float, w2: float, torque: float,
                  dt: float, a1: float, b1: float) -> State:
    """:func:`rk4_step` given its first stage, the accelerations (a1, b1) at the start state
    (a caller that already has :func:`state_terms` there saves one evaluation)."""
    h = 0.5 * dt
    v1, v2 = w1 + h * a1, w2 + h * b1
    a2, b2 = forward_dynamics(k, q1 + h * w1, q2 + h * w2, v1, v2, torque)
    u1, u2 = w1 + h * a2, w2 + h * b2
    a3, b3 = forward_dynamics(k, q1 + h * v1, q2 + h * v2, u1, u2, torque)
    s1, s2 = w1 + dt * a3, w2 + dt * b3
    a4, b4 = forward_dynamics(k, q1 + dt * u1, q2 + dt * u2, s1, s2, torque)
    m = dt / 6.0
    return (q1 + m * (w1 + 2.0 * v1 + 2.0 * u1 + s1),
            q2 + m * (w2 + 2.0 * v2 + 2.0 * u2 + s2),
            w1 + m * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            w2 + m * (b1 + 2.0 * b2 + 2.0 * b3 + b4))


@jitable
def integrate_period(k: Constants, q1: float, q2: float, w1: float, w2: float, torque: float,
                     period: float, substeps: int) -> State:
    """``substeps`` RK4 steps over one period (s) with the hip torque held (Sect. 7.1)."""
    dt = period / substeps
    for _ in range(substeps):
        q1, q2, w1, w2 = rk4_step(k, q1, q2, w1, w2, torque, dt)
    return q1, q2, w1, w2


@jitable
def com_x(k: Constants, q1: float, q2: float) -> float:
    """Horizontal CoM position relative to the foot, X of eq (3), in m."""
    return (k[4] * math.cos(q1) + k[5] * math.cos(q1 + q2)) / k[0]


@jitable
def com_x_rate(k: Constants, q1: float, q2: float, w1: float, w2: float) -> float:
    """Time derivative of X, in m/s."""
    return -(k[4] * math.sin(q1) * w1 + k[5] * math.sin(q1 + q2) * (w1 + w2)) / k[0]


@jitable
def angular_momentum(k: Constants, q2: float, w1: float, w2: float) -> float:
    """Angular momentum about the foot, L of eq (4), in kg m^2/s."""
    h11, h12, _ = mass_matrix(k, q2)
    return h11 * w1 + h12 * w2


@jitable
def gravity_torque_hip(k: Constants, q1: float, q2: float) -> float:
    """Gravity term of the hip equation, tau_g of eq (9), in N m."""
    return k[5] * k[6] * math.cos(q1 + q2)


@jitable
def joint_positions(l1: float, l2: float, q1: float, q2: float
                    ) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """Foot, hip and tip positions (x, y) in m, for drawing and ground contact."""
    hip = (l1 * math.cos(q1), l1 * math.sin(q1))
    tip = (hip[0] + l2 * math.cos(q1 + q2), hip[1] + l2 * math.sin(q1 + q2))
    return (0.0, 0.0), hip, tip


@jitable
def fall_code(l1: float, l2: float, q1: float, q2: float, w1: float, w2: float) -> int:
    """Whether the robot has fallen: a FALL_* code (FALL_NONE if not); see fall_reason."""
    if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(w1)
            and math.isfinite(w2)):
        return FALL_NOT_FINITE
    _, hip, tip = joint_positions(l1, l2, q1, q2)
    if hip[1] <= 0.0:
        return FALL_HIP
    if tip[1] <= 0.0:
        return FALL_TIP
    return FALL_NONE
