"""Berkemeier & Fearing's linear controller (1999) as compared in Sect. 8, reconstructed.

For a controllable single-input plant of order four, the linear state feedback with the
characteristic polynomial (s + pole)^4 is unique, so it is given by Ackermann's formula on the
linearisation about the target, whatever output the original design starts from
(docs/comparison.md). The paper places all poles at -5. Setpoints only.
"""

from __future__ import annotations

import numpy as np

from balancer_control.controllers.base import pole_spec
from balancer_control.controllers.linear_feedback import LinearFeedbackController
from balancer_control.gains import validate_pole
from balancer_control.linearisation import FloatArray, Linearisation


def ackermann_gain(lin: Linearisation, pole: float) -> FloatArray:
    """K = e4^T C^-1 (A + pole I)^4: all four poles of A - B K at -pole (Ackermann's formula)."""
    p = validate_pole(pole)
    ctrb = lin.check_controllable().controllability_matrix
    last_row = np.linalg.solve(ctrb.T, np.array([0.0, 0.0, 0.0, 1.0]))
    shifted = lin.A + p * np.eye(4)
    return np.asarray(last_row @ np.linalg.matrix_power(shifted, 4), dtype=np.float64)


class BerkemeierFearingController(LinearFeedbackController):
    """Berkemeier & Fearing's linear controller: all four poles at -pole (Sect. 8: -5)."""

    name = 'berkemeier_fearing'
    summary = ('Berkemeier & Fearing (Sect. 8), reconstructed: linear feedback with all four '
               'poles at -pole by Ackermann')
    parameters = (pole_spec('all four linearised poles at -pole; paper: 5 (slower below, '
                            'unstable above, Sect. 8)', default=5.0),)

    def design_gain(self, lin: Linearisation) -> FloatArray:
        """Ackermann's gain for four poles at -pole."""
        return ackermann_gain(lin, self.params['pole'])
