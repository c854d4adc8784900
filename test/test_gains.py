"""Pole placement (eqs 13-23) against the numerical Jacobian of the full nonlinear closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from balancer_control.analysis import closed_loop_jacobian
from balancer_control.controllers.angular_momentum import AngularMomentumController
from balancer_control.controllers.base import Reference
from balancer_control.gains import (
    AngularMomentumGains,
    balance_coefficients,
    characteristic_polynomial,
    gains_2012,
    pole_placement_gains,
)
from balancer_control.registry import make_controller
from balancer_plant.errors import ParameterError, TargetError
from balancer_plant.model import TABLE1_CONTROLLER, TABLE1_SIMULATOR, RobotModel, RobotParameters

MODEL = RobotModel(TABLE1_SIMULATOR)
TARGETS = [0.0, -math.pi / 2, -1.0, 0.7, 2.5, -2.8]

# A robot whose K of eq (14) crosses zero near q2 = +-1.7155 rad (found by a random search).
UNCONTROLLABLE_ROBOT = RobotModel(RobotParameters(m1=0.195, l1=0.4, lc1=0.081, I1=0.015,
                                                  m2=1.351, l2=0.6, lc2=0.481, I2=0.006))


def monic_target(poles: list[float]) -> np.ndarray:
    """Coefficients of prod (lambda + p), highest power first."""
    return np.poly([-p for p in poles])


@pytest.mark.parametrize('q2d', TARGETS)
@pytest.mark.parametrize('pole', [3.0, 7.0, 12.0])
def test_closed_loop_of_eq12_has_all_poles_at_minus_p(q2d: float, pole: float) -> None:
    """The characteristic polynomial of the nonlinear loop's Jacobian is (lambda + p)^4."""
    controller = make_controller('angular_momentum', MODEL, {'pole': pole})
    jac = closed_loop_jacobian(MODEL, controller, Reference(q2d))
    np.testing.assert_allclose(np.poly(jac), monic_target([pole] * 4), rtol=1e-5)
    assert np.all(np.linalg.eigvals(jac).real < 0)


@pytest.mark.parametrize('q2d', TARGETS)
def test_eq13_is_the_characteristic_polynomial_for_any_gains(q2d: float) -> None:
    """Eq (13) with arbitrary (not pole-placed) gains equals det(lambda I - A) of the real loop."""
    controller = AngularMomentumController(MODEL)
    controller.set_reference(Reference(q2d))  # gains are kept until q2d changes
    controller.kp, controller.kd, controller.kdd, controller.ks = 3.0, -1.0, 0.4, -2.0
    jac = closed_loop_jacobian(MODEL, controller, Reference(q2d))
    coeffs = balance_coefficients(MODEL, q2d)
    gains = AngularMomentumGains(ks=-2.0, kp=3.0, kd=-1.0, kdd=0.4)
    np.testing.assert_allclose(np.poly(jac), characteristic_polynomial(coeffs, gains),
                               rtol=1e-5, atol=1e-6)


def test_gains_are_recomputed_when_the_target_changes() -> None:
    controller = make_controller('angular_momentum', MODEL)
    controller.set_reference(Reference(0.0))
    upright = controller.report()['ks']
    controller.set_reference(Reference(-math.pi / 2))
    crouched = controller.report()['ks']
    assert upright != crouched
    expected = pole_placement_gains(balance_coefficients(MODEL, -math.pi / 2), 7.0)
    assert crouched == pytest.approx(expected.ks)


@pytest.mark.parametrize('q2d', [0.0, -math.pi / 2, -1.0, 1.2])
def test_2012_design_three_poles_at_p_and_the_fourth_fixed_by_the_mechanism(q2d: float) -> None:
    controller = make_controller('angular_momentum_2012', MODEL, {'pole': 7.0})
    jac = closed_loop_jacobian(MODEL, controller, Reference(q2d))
    coeffs = balance_coefficients(MODEL, q2d)
    k = MODEL.k
    product = (k.g ** 2 * k.c4 * k.c5 * math.sin(coeffs.q1d) * math.sin(coeffs.q1d + q2d)
               / coeffs.a)
    fourth = product / 7.0 ** 3
    np.testing.assert_allclose(np.poly(jac), monic_target([7.0, 7.0, 7.0, fourth]), rtol=1e-5)
    design = gains_2012(coeffs, k.c4, k.c5, 7.0)
    assert design.fourth_pole == pytest.approx(fourth)
    assert design.mechanism_pole == pytest.approx(product ** 0.25)


def test_2012_mechanism_pole_matches_the_research_notes() -> None:
    """About 5.8 upright and 3.8 crouched for Table 1 (shared/docs/comparison-controllers.md)."""
    k = MODEL.k
    upright = gains_2012(balance_coefficients(MODEL, 0.0), k.c4, k.c5, 7.0)
    crouched = gains_2012(balance_coefficients(MODEL, -math.pi / 2), k.c4, k.c5, 7.0)
    assert upright.mechanism_pole == pytest.approx(5.8, abs=0.05)
    assert crouched.mechanism_pole == pytest.approx(3.8, abs=0.05)


def test_2012_refuses_a_link_pointing_down_where_2015_balances() -> None:
    """Limitation 1 of Sect. 3.1: eq (11) needs sin q1d > 0 and sin(q1d + q2d) > 0."""
    q2d = 2.5
    coeffs = balance_coefficients(MODEL, q2d)
    assert math.sin(coeffs.q1d + q2d) < 0
    with pytest.raises(TargetError, match='pointing upward'):
        make_controller('angular_momentum_2012', MODEL).set_reference(Reference(q2d))
    make_controller('angular_momentum', MODEL).set_reference(Reference(q2d))


def test_appendix2_k_equals_minus_r_h11_velocity_gain() -> None:
    """Eqs (37)-(40): r K and the velocity gain G_V agree with eq (14)'s K."""
    k = MODEL.k
    for q2d in np.linspace(-2.8, 2.8, 12):
        cos2 = math.cos(q2d)
        r = math.sqrt(k.c4 ** 2 + k.c5 ** 2 + 2 * k.c4 * k.c5 * cos2)
        r_k = (k.c2 * k.c4 ** 2 - k.c1 * k.c5 ** 2
               + (k.c3 * (k.c4 ** 2 - k.c5 ** 2) + (k.c2 - k.c1) * k.c4 * k.c5) * cos2)
        h11 = k.c1 + k.c2 + 2 * k.c3 * cos2
        g_v = ((k.c5 ** 2 + k.c4 * k.c5 * cos2) / r ** 2 - (k.c2 + k.c3 * cos2) / h11)
        big_k = balance_coefficients(MODEL, q2d).K
        assert big_k * r == pytest.approx(r_k, rel=1e-9)
        assert big_k == pytest.approx(-r * h11 * g_v, rel=1e-9)


def test_uncontrollable_target_is_refused_and_its_neighbourhood_is_not() -> None:
    k = UNCONTROLLABLE_ROBOT.k

    def r_k(q2d: float) -> float:
        return (k.c2 * k.c4 ** 2 - k.c1 * k.c5 ** 2
                + (k.c3 * (k.c4 ** 2 - k.c5 ** 2) + (k.c2 - k.c1) * k.c4 * k.c5) * math.cos(q2d))

    root = brentq(r_k, 1.0, 2.5)
    with pytest.raises(TargetError, match='uncontrollable'):
        make_controller('angular_momentum', UNCONTROLLABLE_ROBOT).set_reference(Reference(root))
    for q2d in (root - 0.2, root + 0.2):
        make_controller('angular_momentum', UNCONTROLLABLE_ROBOT).set_reference(Reference(q2d))


def test_neutral_target_is_refused() -> None:
    neutral = RobotModel(RobotParameters(m1=0.1, l1=0.4, lc1=0.1, I1=1e-3, m2=1.0, l2=0.6,
                                         lc2=0.41, I2=1e-3))
    controller = make_controller('angular_momentum', neutral)
    with pytest.raises(TargetError, match='neutral'):
        controller.set_reference(Reference(math.pi))
    with pytest.raises(TargetError, match='neutral'):  # close to it: gamma2 tiny, gains absurd
        controller.set_reference(Reference(math.pi - 1e-4))


@pytest.mark.parametrize('pole', [-7.0, 0.0, math.nan, math.inf])
def test_bad_pole_is_refused(pole: float) -> None:
    with pytest.raises(ParameterError, match='pole'):
        make_controller('angular_momentum', MODEL, {'pole': pole})


def test_non_finite_target_is_refused_and_previous_target_kept() -> None:
    controller = make_controller('angular_momentum', MODEL)
    controller.set_reference(Reference(-0.5))
    for bad in (Reference(math.nan), Reference(0.0, q2_dot=math.inf)):
        with pytest.raises(TargetError, match='finite'):
            controller.set_reference(bad)
    assert controller.reference == Reference(-0.5)
    assert controller.report()['q2d'] == -0.5


def test_estimated_model_gives_different_gains() -> None:
    """The controller's model (Table 1 right column) is really used for its gains."""
    exact = pole_placement_gains(balance_coefficients(MODEL, -1.0), 7.0)
    estimated = pole_placement_gains(
        balance_coefficients(RobotModel(TABLE1_CONTROLLER), -1.0), 7.0)
    assert estimated.kp != pytest.approx(exact.kp, rel=1e-3)
