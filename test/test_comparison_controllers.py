"""The comparison controllers of Sect. 8: poles, Grizzle's output, straightening, failures."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad

from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_control.analysis import closed_loop_jacobian
from balancer_control.controllers import linear_feedback
from balancer_control.controllers.angular_momentum import (
    AngularMomentum2012Controller,
    AngularMomentumController,
)
from balancer_control.controllers.base import Reference
from balancer_control.controllers.berkemeier_fearing import BerkemeierFearingController
from balancer_control.controllers.grizzle import (
    ControllerSingularityError,
    GrizzleController,
    gamma_offset,
)
from balancer_control.controllers.linear_feedback import LinearFeedbackController
from balancer_control.controllers.lqr import LqrController
from balancer_control.linearisation import FloatArray, Linearisation, linearise
from balancer_control.registry import CONTROLLERS
from balancer_plant.errors import ParameterError, TargetError
from balancer_plant.model import TABLE1_SIMULATOR, JointState, RobotModel
from balancer_plant.plant import rk4_step

MODEL = RobotModel(TABLE1_SIMULATOR)
TARGETS = (0.0, -math.pi / 2, -1.0, 0.6)


def assert_same_polynomial(matrix: FloatArray, roots: list[float], rtol: float) -> None:
    """Characteristic polynomial of ``matrix`` against the monic polynomial with ``roots``."""
    actual = np.poly(matrix).real
    expected = np.poly(roots)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * np.abs(expected).max())


def test_registered_under_their_names() -> None:
    assert CONTROLLERS['lqr'] is LqrController
    assert CONTROLLERS['berkemeier_fearing'] is BerkemeierFearingController
    assert CONTROLLERS['grizzle'] is GrizzleController


@pytest.mark.parametrize('q2d', TARGETS)
def test_lqr_poles_are_the_stable_hamiltonian_eigenvalues(q2d: float) -> None:
    controller = LqrController(MODEL)
    controller.set_reference(Reference(q2d))
    lin = linearise(MODEL, q2d)
    closed = lin.A - np.outer(lin.B, controller.gain)
    r = controller.params['r_weight']
    # Independent of the Riccati solver: the stable half of the Hamiltonian's spectrum.
    hamiltonian = np.block([[lin.A, -np.outer(lin.B, lin.B) / r],
                            [-np.eye(4), -lin.A.T]])
    stable = sorted((z for z in np.linalg.eigvals(hamiltonian) if z.real < 0),
                    key=lambda z: (z.real, z.imag))
    poles = sorted(np.linalg.eigvals(closed), key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose(poles, stable, rtol=1e-6)
    assert max(z.real for z in poles) < 0
    # The full nonlinear closed loop linearises to the same matrix.
    jacobian = closed_loop_jacobian(MODEL, LqrController(MODEL), Reference(q2d))
    np.testing.assert_allclose(jacobian, closed, atol=1e-5 * np.abs(closed).max())


@pytest.mark.parametrize('pole', [2.0, 5.0])
@pytest.mark.parametrize('q2d', TARGETS)
def test_berkemeier_fearing_poles_all_at_minus_pole(q2d: float, pole: float) -> None:
    controller = BerkemeierFearingController(MODEL, {'pole': pole})
    controller.set_reference(Reference(q2d))
    lin = linearise(MODEL, q2d)
    assert_same_polynomial(lin.A - np.outer(lin.B, controller.gain), [-pole] * 4, 1e-7)
    jacobian = closed_loop_jacobian(MODEL, BerkemeierFearingController(MODEL, {'pole': pole}),
                                    Reference(q2d))
    assert_same_polynomial(jacobian, [-pole] * 4, 1e-5)


@pytest.mark.parametrize(('pole', 'k_gain'), [(7.0, 0.8), (4.0, 0.3)])
@pytest.mark.parametrize('q2d', TARGETS)
def test_grizzle_nonlinear_closed_loop_eigenvalues(q2d: float, pole: float, k_gain: float) -> None:
    controller = GrizzleController(MODEL, {'pole': pole, 'k_gain': k_gain})
    jacobian = closed_loop_jacobian(MODEL, controller, Reference(q2d))
    h11 = MODEL.mass_matrix(q2d)[0]
    assert_same_polynomial(jacobian, [-pole] * 3 + [-k_gain / h11], 1e-5)


@pytest.mark.parametrize('q2', [0.3, -1.5, 2.5, -3.0, 4.0])
def test_gamma_offset_is_the_integral_of_h12_over_h11(q2: float) -> None:
    def ratio(s: float) -> float:
        h11, h12, _ = MODEL.mass_matrix(s)
        return h12 / h11

    assert gamma_offset(MODEL, q2) == pytest.approx(quad(ratio, 0.0, q2, limit=200)[0], rel=1e-9)


STATES = [JointState(1.7, -0.4, 0.6, -1.1), JointState(2.1, -1.4, -0.8, 2.0),
          JointState(1.4, 0.5, 0.3, 0.9)]


@pytest.mark.parametrize('state', STATES)
def test_grizzle_output_has_relative_degree_three(state: JointState) -> None:
    controller = GrizzleController(MODEL)
    controller.set_reference(Reference(-0.5))
    _, y1, y2, a3, b = controller.output(state)
    h = 1e-5
    for tau in (-1.0, 0.0, 2.0):
        after, before = rk4_step(MODEL, state, tau, h), rk4_step(MODEL, state, tau, -h)
        ya, yb = controller.output(after), controller.output(before)
        # y' and y'' do not depend on the torque; y''' = A3 + b tau does.
        assert (ya[0] - yb[0]) / (2 * h) == pytest.approx(y1, rel=1e-6, abs=1e-8)
        assert (ya[1] - yb[1]) / (2 * h) == pytest.approx(y2, rel=1e-6, abs=1e-8)
        assert (ya[2] - yb[2]) / (2 * h) == pytest.approx(a3 + b * tau, rel=1e-6, abs=1e-6)
    # The decoupling term in the closed form of the notes, with eq (14)'s K at the state.
    k = MODEL.k
    q1, q2 = state.q1, state.q2
    h11, h12, h22 = MODEL.mass_matrix(q2)
    k_az = (k.c4 * math.sin(q1) * (k.c2 + k.c3 * math.cos(q2))
            - k.c5 * math.sin(q1 + q2) * (k.c1 + k.c3 * math.cos(q2)))
    big_l = MODEL.angular_momentum(state)
    expected = (-k.g * k_az + 2 * 0.8 * k.c3 * math.sin(q2) * big_l / h11) / (h11 * h22 - h12**2)
    assert b == pytest.approx(expected, rel=1e-9)


def error_equation(y: tuple[float, float, float], p: float, t: float) -> float:
    """Solution of (d/dt + p)^3 y = 0 from y, y', y'' at t = 0."""
    c0, c1, c2 = y[0], y[1] + p * y[0], 0.5 * (y[2] + 2 * p * y[1] + p * p * y[0])
    return (c0 + c1 * t + c2 * t * t) * math.exp(-p * t)


@pytest.mark.parametrize('moving', [False, True])
def test_grizzle_output_follows_its_error_equation(moving: bool) -> None:
    controller = GrizzleController(MODEL)
    w = 2 * math.pi * 0.2
    a = 0.3

    def reference(t: float) -> Reference:
        if not moving:
            return Reference(-0.5)
        return Reference(-0.5 + a * math.sin(w * t), a * w * math.cos(w * t),
                         -a * w * w * math.sin(w * t), -a * w**3 * math.cos(w * t))

    state = JointState(MODEL.balanced_q1(-0.5) + 0.05, -0.6, 0.1, 0.0)
    controller.set_reference(reference(0.0))
    y_start = controller.output(state)[:3]
    dt = 1e-4  # the torque is held over dt: the error equation holds up to O(dt)
    worst = largest = 0.0
    for k in range(5000):
        controller.set_reference(reference(k * dt))
        tau = controller.torque(state)
        expected = error_equation(y_start, 7.0, k * dt)
        worst = max(worst, abs(controller.report()['y'] - expected))
        largest = max(largest, abs(expected))
        state = rk4_step(MODEL, state, tau, dt)
    assert worst < 1e-3 * largest


@pytest.mark.parametrize('name', ['angular_momentum', 'lqr', 'berkemeier_fearing', 'grizzle'])
def test_straightens_from_crouched(name: str) -> None:
    scenario = load_scenario('straighten').with_overrides(controller=name)
    assert scenario.controller_params == CONTROLLERS[name].resolve_parameters({})
    trace = simulate(scenario)
    assert not trace.fell
    assert trace.q2[0] == pytest.approx(-math.pi / 2)
    tail = trace.t > scenario.duration - 0.5
    assert np.max(np.abs(trace.q2[tail])) < 0.02 * math.pi / 2
    assert np.max(np.abs(trace.q1[tail] - math.pi / 2)) < 0.02 * math.pi / 2


@pytest.mark.parametrize(('name', 'pole'), [('lqr', None), ('berkemeier_fearing', 5.0)])
def test_linear_controllers_lose_balance_on_the_crouching_step(name: str,
                                                               pole: float | None) -> None:
    trace = simulate(load_scenario('crouch').with_overrides(controller=name, pole=pole))
    assert trace.fell
    assert 'ground' in trace.fall_reason


def test_berkemeier_fearing_beyond_minus_five_is_unstable() -> None:
    trace = simulate(load_scenario('straighten').with_overrides(
        controller='berkemeier_fearing', pole=6.0))
    assert trace.fell


def test_grizzle_default_gain_crouches_and_a_large_gain_hits_the_singularity() -> None:
    crouch = load_scenario('crouch').with_overrides(controller='grizzle')
    trace = simulate(crouch)
    assert not trace.fell
    assert abs(trace.q2[-1] + math.pi / 2) < 0.02 * math.pi / 2
    too_high = replace(crouch, controller_params=GrizzleController.resolve_parameters(
        {'k_gain': 1.5}))
    with pytest.raises(ControllerSingularityError, match='lower k_gain'):
        simulate(too_high)


def test_linear_controllers_ignore_reference_derivatives() -> None:
    controller = LqrController(MODEL)
    controller.set_reference(Reference(-0.5))
    setpoint_gain = controller.gain.copy()
    controller.set_reference(Reference(-0.5, q2_dot=0.4, q2_ddot=1.0))
    np.testing.assert_array_equal(controller.gain, setpoint_gain)
    report = controller.report()
    assert report['q2d'] == -0.5
    assert report['slowest_pole'] < 0
    assert {'k_q1', 'k_q2', 'k_q1_dot', 'k_q2_dot', 'tau_eq'} <= set(report)


class ZeroGain(LinearFeedbackController):
    """A design that does not stabilise anything, to exercise the refusal."""

    name = 'zero_gain'
    summary = 'test only'

    def design_gain(self, lin: Linearisation) -> FloatArray:
        return np.zeros(4)


def test_destabilising_design_is_refused_and_old_target_kept() -> None:
    controller = ZeroGain(MODEL)
    with pytest.raises(TargetError, match='does not stabilise'):
        controller.set_reference(Reference(0.0))
    assert controller.reference is None


@pytest.mark.parametrize(('cls', 'params', 'field'), [
    (GrizzleController, {'k_gain': 0.0}, 'k_gain'),
    (GrizzleController, {'pole': -7.0}, 'pole'),
    (LqrController, {'r_weight': 0.0}, 'r_weight'),
    (LqrController, {'q_weight': math.inf}, 'q_weight'),
    (BerkemeierFearingController, {'pole': 0.0}, 'pole'),
])
def test_bad_parameters_are_refused(cls: type[GrizzleController | LqrController |
                                               BerkemeierFearingController],
                                    params: dict[str, float], field: str) -> None:
    with pytest.raises(ParameterError, match=field):
        cls(MODEL, params)


def test_fig14_bias_error_same_for_spong_and_bf_a_third_smaller_for_ours_and_grizzle() -> None:
    """Sect. 8 with a 1 deg passive-encoder bias and everything else perfect."""
    errors = {}
    for name in ('angular_momentum', 'lqr', 'berkemeier_fearing', 'grizzle'):
        scenario = load_scenario('straighten').with_overrides(controller=name)
        trace = simulate(scenario.with_imperfections(passive_bias=math.radians(1.0)))
        assert not trace.fell
        errors[name] = abs(trace.q2[-1])
    assert errors['berkemeier_fearing'] == pytest.approx(errors['lqr'], rel=0.05)
    for ours in ('angular_momentum', 'grizzle'):
        assert 0.5 < errors[ours] / errors['lqr'] < 0.75  # "roughly one third smaller"


@pytest.mark.parametrize('cls', [LqrController, BerkemeierFearingController])
def test_a_memoised_design_is_the_fresh_design_and_its_inputs_tell_designs_apart(
        cls: type[LqrController | BerkemeierFearingController]) -> None:
    """The design memo (linear_feedback.DESIGN_MEMO_SIZE) gives what designing again gives,
    bit for bit, and a different model, parameter or target is designed anew."""
    linear_feedback.forget_designs()
    first = cls(MODEL)
    first.set_reference(Reference(-0.5))
    assert len(linear_feedback._DESIGNS) == 1
    second = cls(RobotModel(TABLE1_SIMULATOR))  # equal parameters, another object: memoised
    second.set_reference(Reference(-0.5))
    assert len(linear_feedback._DESIGNS) == 1
    linear_feedback.forget_designs()
    fresh = cls(MODEL)
    fresh.set_reference(Reference(-0.5))
    for controller in (first, second):
        np.testing.assert_array_equal(controller.gain, fresh.gain)
        assert controller.report() == fresh.report()
    name = cls.parameters[0].name
    others = [cls(MODEL, {name: 2.0 * float(cls.parameters[0].default)}),
              cls(RobotModel(replace(TABLE1_SIMULATOR, m2=1.1 * TABLE1_SIMULATOR.m2))),
              cls(MODEL)]
    for controller, target in zip(others, (-0.5, -0.5, -0.4), strict=True):
        controller.set_reference(Reference(target))
        assert not np.array_equal(controller.gain, fresh.gain)
    assert len(linear_feedback._DESIGNS) == 4


def test_a_refused_design_is_not_memoised() -> None:
    linear_feedback.forget_designs()
    with pytest.raises(TargetError):
        ZeroGain(MODEL).set_reference(Reference(0.0))
    assert not linear_feedback._DESIGNS


def test_a_subclass_that_changes_the_law_has_no_compiled_law() -> None:
    """The compiled law belongs to the class that defines it and to subclasses that keep the
    methods it reproduces (Controller.LAW_METHODS): overriding one of them runs in Python."""
    class Louder(AngularMomentumController):
        def torque(self, state: JointState) -> float:
            return 2.0 * super().torque(state)

    assert AngularMomentumController.has_compiled_law()
    assert AngularMomentum2012Controller.has_compiled_law()  # its own law
    assert LqrController.has_compiled_law()  # a design of K alone keeps the linear law
    assert not Louder.has_compiled_law()
    louder = Louder(RobotModel(TABLE1_SIMULATOR))
    louder.set_reference(Reference(q2=0.0))
    assert louder.compiled_law() is None
