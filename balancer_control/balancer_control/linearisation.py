"""The plant linearised about a balanced configuration: x~' = A x~ + B (tau - tau_eq).

Used by the linear comparison controllers of Sect. 8 (Spong's LQR, Berkemeier & Fearing). The state
is x~ = (q1 - q1d, q2 - q2d, q1', q2'); at zero velocity the velocity products of eqs (1)-(2) drop
out, so A = [[0, I], [-H^-1 G, 0]] and B = H^-1 (0, 1), with H = H(q2d) and G the Jacobian of the
gravity terms. See docs/comparison.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from balancer_control.gains import BalanceCoefficients, balance_coefficients
from balancer_plant.errors import TargetError
from balancer_plant.model import RobotModel

FloatArray = npt.NDArray[np.float64]

CONDITION_LIMIT = 1e12
"""Controllability matrices worse conditioned than this are treated as uncontrollable."""


@dataclass(frozen=True)
class Linearisation:
    """A and B of the plant about the balanced configuration (q1d, q2d), with its hip torque."""

    coefficients: BalanceCoefficients
    """Eq (14) at the target (q1d, q2d, controllability coefficient K, gamma2)."""
    tau_eq: float
    """Hip torque that holds the configuration, tau_g of eq (9) at the target (N m)."""
    A: FloatArray
    """4x4 state matrix."""
    B: FloatArray
    """Input vector, shape (4,)."""

    @property
    def controllability_matrix(self) -> FloatArray:
        """[B, AB, A^2 B, A^3 B] (4x4)."""
        columns = [self.B]
        for _ in range(3):
            columns.append(self.A @ columns[-1])
        return np.column_stack(columns)

    def check_controllable(self) -> Linearisation:
        """Return self, or raise TargetError if [B AB A^2B A^3B] is (close to) singular."""
        condition = float(np.linalg.cond(self.controllability_matrix))
        if not condition < CONDITION_LIMIT:
            raise TargetError(f'q2d = {self.coefficients.q2d:.6g} rad: the linearisation is '
                              '(close to) uncontrollable: condition number of [B AB A^2B A^3B] '
                              f'is {condition:.3g}')
        return self


def linearise(model: RobotModel, q2d: float) -> Linearisation:
    """Linearise eqs (1)-(2) about the balanced configuration of ``q2d`` (q1d from eq 10).

    Raises TargetError (from balance_coefficients, eq 14) at a neutral balance or where the
    linearisation is (close to) uncontrollable, K = 0 of eq (14) (Appendix II).
    """
    coeffs = balance_coefficients(model, q2d)
    k = model.k
    q1d = coeffs.q1d
    g12 = -k.g * k.c5 * math.sin(q1d + q2d)
    gravity = np.array([[coeffs.gamma2, g12], [g12, g12]])
    h11, h12, h22 = model.mass_matrix(q2d)
    inertia = np.array([[h11, h12], [h12, h22]])
    a_matrix = np.zeros((4, 4))
    a_matrix[0:2, 2:4] = np.eye(2)
    a_matrix[2:4, 0:2] = -np.linalg.solve(inertia, gravity)
    b_vector = np.zeros(4)
    b_vector[2:4] = np.linalg.solve(inertia, np.array([0.0, 1.0]))
    return Linearisation(coefficients=coeffs, tau_eq=model.gravity_torque_hip(q1d, q2d),
                         A=a_matrix, B=b_vector)
