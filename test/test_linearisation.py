"""The linearisation about a balanced configuration against numerical Jacobians of eqs (1)-(2)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from balancer_control.linearisation import linearise
from balancer_plant.errors import TargetError
from balancer_plant.model import TABLE1_CONTROLLER, TABLE1_SIMULATOR, JointState, RobotModel

MODELS = {
    'simulator': RobotModel(TABLE1_SIMULATOR),
    'controller': RobotModel(TABLE1_CONTROLLER),
    'hip_inertia': RobotModel(replace(TABLE1_SIMULATOR, hip_inertia=0.01)),
}
TARGETS = (0.0, -math.pi / 2, -1.2, 0.7, 1.9)


def numerical_jacobians(model: RobotModel, x0: np.ndarray, tau: float,
                        h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of the state derivative in the state and in the torque."""
    def f(x: np.ndarray, u: float) -> np.ndarray:
        return np.array(model.state_derivative(JointState(*(float(v) for v in x)), u))

    a = np.zeros((4, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        a[:, i] = (f(x0 + e, tau) - f(x0 - e, tau)) / (2.0 * h)
    b = (f(x0, tau + h) - f(x0, tau - h)) / (2.0 * h)
    return a, b


@pytest.mark.parametrize('model_name', sorted(MODELS))
@pytest.mark.parametrize('q2d', TARGETS)
def test_matches_central_difference_jacobian(model_name: str, q2d: float) -> None:
    model = MODELS[model_name]
    lin = linearise(model, q2d)
    x0 = np.array([model.balanced_q1(q2d), q2d, 0.0, 0.0])
    a, b = numerical_jacobians(model, x0, lin.tau_eq)
    np.testing.assert_allclose(lin.A, a, atol=1e-6 * np.abs(a).max())
    np.testing.assert_allclose(lin.B, b, rtol=1e-6, atol=1e-9 * np.abs(b).max())


@pytest.mark.parametrize('q2d', TARGETS)
def test_equilibrium_torque_holds_the_configuration(q2d: float) -> None:
    model = MODELS['simulator']
    lin = linearise(model, q2d)
    state = JointState(lin.coefficients.q1d, q2d, 0.0, 0.0)
    assert np.allclose(model.forward_dynamics(state, lin.tau_eq), 0.0, atol=1e-10)
    assert not np.allclose(model.forward_dynamics(state, lin.tau_eq + 0.01), 0.0, atol=1e-3)


@pytest.mark.parametrize('q2d', TARGETS)
def test_table1_targets_are_controllable(q2d: float) -> None:
    lin = linearise(MODELS['simulator'], q2d).check_controllable()
    assert np.linalg.matrix_rank(lin.controllability_matrix) == 4


def test_uncontrollable_linearisation_is_refused() -> None:
    lin = linearise(MODELS['simulator'], 0.0)
    # An input that reaches only one mode of A: B along an eigenvector of A.
    _, vectors = np.linalg.eig(lin.A)
    stuck = replace(lin, B=np.real(vectors[:, np.argmax(np.linalg.eigvals(lin.A).real)]))
    with pytest.raises(TargetError, match='uncontrollable'):
        stuck.check_controllable()


def test_non_finite_target_is_refused() -> None:
    with pytest.raises(TargetError, match='q2d'):
        linearise(MODELS['simulator'], math.nan)
