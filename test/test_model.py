"""The rigid-body model against independent computations: geometry, Lagrange, eqs (5) and (28)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from balancer_plant.errors import ParameterError, TargetError
from balancer_plant.model import (
    TABLE1_CONTROLLER,
    TABLE1_SIMULATOR,
    JointState,
    RobotModel,
    RobotParameters,
)
from balancer_plant.plant import TorquePlant

MODEL = RobotModel(TABLE1_SIMULATOR)
ROTOR_MODEL = RobotModel(RobotParameters(**{**TABLE1_SIMULATOR.as_dict(), 'hip_inertia': 2e-3}))


def random_states(count: int, seed: int = 3) -> list[tuple[JointState, float]]:
    """Arbitrary states and torques, far from balance too."""
    rng = random.Random(seed)
    return [(JointState(rng.uniform(0.2, 2.9), rng.uniform(-2.5, 2.5), rng.uniform(-3, 3),
                        rng.uniform(-5, 5)), rng.uniform(-2, 2)) for _ in range(count)]


def link_points(p: RobotParameters, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CoM positions of both links straight from Fig. 1's geometry (no c1..c5)."""
    q1, q2 = q
    com1 = p.lc1 * np.array([math.cos(q1), math.sin(q1)])
    hip = p.l1 * np.array([math.cos(q1), math.sin(q1)])
    com2 = hip + p.lc2 * np.array([math.cos(q1 + q2), math.sin(q1 + q2)])
    return com1, com2


def geometric_mass_matrix(p: RobotParameters, q: np.ndarray) -> np.ndarray:
    """M = sum m J^T J + I Jw^T Jw with the CoM Jacobians by central differences."""
    h = 1e-6
    jac1 = np.zeros((2, 2))
    jac2 = np.zeros((2, 2))
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        plus, minus = link_points(p, q + e), link_points(p, q - e)
        jac1[:, i] = (plus[0] - minus[0]) / (2 * h)
        jac2[:, i] = (plus[1] - minus[1]) / (2 * h)
    w1 = np.array([[1.0, 0.0]])
    w2 = np.array([[1.0, 1.0]])
    mass = (p.m1 * jac1.T @ jac1 + p.m2 * jac2.T @ jac2 + p.I1 * w1.T @ w1 + p.I2 * w2.T @ w2)
    mass[1, 1] += p.hip_inertia
    return np.asarray(mass, dtype=float)


def potential(p: RobotParameters, q: np.ndarray) -> float:
    """Gravitational potential from the CoM heights."""
    com1, com2 = link_points(p, q)
    return float(p.g * (p.m1 * com1[1] + p.m2 * com2[1]))


@pytest.mark.parametrize('model', [MODEL, ROTOR_MODEL, RobotModel(TABLE1_CONTROLLER)])
def test_mass_matrix_matches_the_link_geometry(model: RobotModel) -> None:
    for state, _ in random_states(20):
        q = np.array(state[:2])
        h11, h12, h22 = model.mass_matrix(state.q2)
        np.testing.assert_allclose([[h11, h12], [h12, h22]],
                                   geometric_mass_matrix(model.parameters, q), rtol=1e-7)


@pytest.mark.parametrize('model', [MODEL, ROTOR_MODEL])
def test_forward_dynamics_satisfy_lagranges_equations(model: RobotModel) -> None:
    """M q'' + M' q' - d/dq (q'^T M q' / 2) + dV/dq = (0, tau), all by numerical derivatives."""
    p = model.parameters
    h = 1e-5
    for state, tau in random_states(20):
        q = np.array(state[:2])
        qd = np.array(state[2:])
        qdd = np.array(model.forward_dynamics(state, tau))
        mass = geometric_mass_matrix(p, q)
        mass_dot = np.zeros((2, 2))
        dkinetic = np.zeros(2)
        dpot = np.zeros(2)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            dm = (geometric_mass_matrix(p, q + e) - geometric_mass_matrix(p, q - e)) / (2 * h)
            mass_dot += dm * qd[i]
            dkinetic[i] = 0.5 * qd @ dm @ qd
            dpot[i] = (potential(p, q + e) - potential(p, q - e)) / (2 * h)
        residual = mass @ qdd + mass_dot @ qd - dkinetic + dpot - np.array([0.0, tau])
        assert np.abs(residual).max() < 1e-5


def test_angular_momentum_rate_is_gravity_moment_eq5() -> None:
    """dL/dt = -c g X (eq 5) for arbitrary states and torques: the hip torque is internal."""
    for model in (MODEL, ROTOR_MODEL):
        k = model.k
        for state, tau in random_states(30):
            a1, a2 = model.forward_dynamics(state, tau)
            s2 = math.sin(state.q2)
            h11, h12, _ = model.mass_matrix(state.q2)
            l_dot = (h11 * a1 + h12 * a2 - 2 * k.c3 * s2 * state.q2_dot * state.q1_dot
                     - k.c3 * s2 * state.q2_dot ** 2)
            assert l_dot == pytest.approx(-k.c * k.g * model.com_x(state.q1, state.q2),
                                          rel=1e-9, abs=1e-12)


def test_forward_dynamics_match_eq28() -> None:
    k = MODEL.k
    for (q1, q2, w1, w2), tau in random_states(30):
        d = k.c1 * k.c2 - k.c3 ** 2 * math.cos(q2) ** 2
        eq28 = (k.c2 * k.c3 * math.sin(q2) * (w1 + w2) ** 2
                + k.c3 ** 2 * math.sin(q2) * math.cos(q2) * w1 ** 2
                - k.c2 * k.c4 * k.g * math.cos(q1)
                + k.c3 * k.c5 * k.g * math.cos(q2) * math.cos(q1 + q2)
                - tau * (k.c2 + k.c3 * math.cos(q2))) / d
        assert MODEL.forward_dynamics(JointState(q1, q2, w1, w2), tau)[0] == pytest.approx(
            eq28, rel=1e-9, abs=1e-9)


def test_unforced_robot_conserves_energy() -> None:
    state = JointState(1.3, -0.7, 0.5, -1.0)
    plant = TorquePlant(MODEL, state)
    start = MODEL.energy(state)
    for _ in range(2000):
        plant.advance(0.0, 5e-4)
    assert MODEL.energy(plant.state) == pytest.approx(start, rel=1e-8)
    assert plant.state != state


def test_torque_power_equals_energy_rate() -> None:
    """dE/dt = tau q2' for the forced robot (finite difference of one short RK4 step)."""
    for state, tau in random_states(10):
        dt = 1e-5
        after = TorquePlant(ROTOR_MODEL, state).advance(tau, dt)
        rate = (ROTOR_MODEL.energy(after) - ROTOR_MODEL.energy(state)) / dt
        assert rate == pytest.approx(tau * 0.5 * (state.q2_dot + after.q2_dot), rel=1e-4,
                                     abs=1e-6)


def test_com_rate_and_hip_inverse_are_consistent() -> None:
    for state, tau in random_states(10):
        h = 1e-7
        moved = JointState(state.q1 + h * state.q1_dot, state.q2 + h * state.q2_dot, 0, 0)
        fd = (MODEL.com_x(moved.q1, moved.q2) - MODEL.com_x(state.q1, state.q2)) / h
        assert MODEL.com_x_rate(state) == pytest.approx(fd, rel=1e-5, abs=1e-8)
        _, q2_ddot = MODEL.forward_dynamics(state, tau)
        assert MODEL.hip_torque_for_acceleration(state, q2_ddot) == pytest.approx(tau, abs=1e-9)


@pytest.mark.parametrize('q2', np.linspace(-2.9, 2.9, 15))
def test_balanced_configuration_eq10_is_the_unstable_one(q2: float) -> None:
    q1 = MODEL.balanced_q1(q2)
    assert MODEL.com_x(q1, q2) == pytest.approx(0.0, abs=1e-12)
    assert MODEL.com_y(q1, q2) > 0.0  # CoM above the foot: the inverted (unstable) solution
    h = 1e-6
    slope = (MODEL.balanced_q1(q2 + h) - MODEL.balanced_q1(q2 - h)) / (2 * h)
    assert MODEL.balanced_q1_slope(q2) == pytest.approx(slope, rel=1e-6)


def test_balanced_angular_momentum_eq24_is_l_along_the_balanced_path() -> None:
    q2, q2_dot = -0.8, 0.6
    q1_dot = MODEL.balanced_q1_slope(q2) * q2_dot
    state = JointState(MODEL.balanced_q1(q2), q2, q1_dot, q2_dot)
    assert MODEL.balanced_angular_momentum(q2, q2_dot) == pytest.approx(
        MODEL.angular_momentum(state))
    assert MODEL.com_x_rate(state) == pytest.approx(0.0, abs=1e-12)  # X stays 0 (Sect. 6)


def test_upright_is_balanced_at_q1_pi_over_2() -> None:
    assert MODEL.balanced_q1(0.0) == pytest.approx(math.pi / 2)


def test_neutral_balance_has_no_balanced_q1() -> None:
    # c4 = m1 lc1 + m2 l1 = 0.41 = m2 lc2 = c5: folded at q2 = pi the CoM sits on the foot.
    neutral = RobotModel(RobotParameters(m1=0.1, l1=0.4, lc1=0.1, I1=1e-3, m2=1.0, l2=0.6,
                                         lc2=0.41, I2=1e-3))
    assert neutral.k.c4 == pytest.approx(neutral.k.c5)
    with pytest.raises(TargetError, match='neutral'):
        neutral.balanced_q1(math.pi)


@pytest.mark.parametrize(('field', 'value', 'message'), [
    ('m1', -0.1, 'positive'),
    ('I2', 0.0, 'positive'),
    ('l1', math.nan, 'finite'),
    ('lc1', 0.5, 'must not exceed l1'),
    ('m2', 'heavy', 'number'),
])
def test_bad_parameters_are_refused(field: str, value: object, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        RobotParameters(**{**TABLE1_SIMULATOR.as_dict(), field: value})  # type: ignore[arg-type]


def test_parameters_from_mapping_name_unknown_and_missing_fields() -> None:
    with pytest.raises(ParameterError, match=r'unknown parameter.*mass'):
        RobotParameters.from_mapping({'mass': 1.0}, base=TABLE1_SIMULATOR)
    with pytest.raises(ParameterError, match=r'missing parameter.*I1'):
        RobotParameters.from_mapping({'m1': 1.0, 'l1': 1.0, 'lc1': 0.5, 'm2': 1.0, 'l2': 1.0,
                                      'lc2': 0.5, 'I2': 0.1})
    changed = RobotParameters.from_mapping({'m2': 0.2}, base=TABLE1_SIMULATOR)
    assert changed.m2 == 0.2
    assert changed.m1 == TABLE1_SIMULATOR.m1
