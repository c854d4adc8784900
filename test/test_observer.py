"""The Harnefors-Nee velocity observer, eqs (25)-(26) with the velocity estimate in eq (26)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import dimpulse, dlti

from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.imperfections import parse_imperfections
from balancer_control.observer import HarneforsNeeObserver
from balancer_plant.encoders import PASSIVE_JOINT_ENCODER
from balancer_plant.errors import ParameterError

TS = 0.001


def error_matrix(rho: float) -> np.ndarray:
    """The observer's error update for a constant-velocity angle, measured column by column."""
    columns = []
    for angle_error, velocity_error in ((1.0, 0.0), (0.0, 1.0)):
        observer = HarneforsNeeObserver(rho, TS)
        velocity = 0.7
        observer.reset(-angle_error, velocity - velocity_error)  # true angle 0 at n = 0
        observer.update(0.0)
        assert observer.angle is not None
        columns.append((velocity * TS - observer.angle, velocity - observer.velocity))
    return np.array(columns).T


@pytest.mark.parametrize('rho', [200.0, 500.0, 1000.0, 1500.0])
def test_error_dynamics_have_a_double_pole_at_one_minus_rho_ts(rho: float) -> None:
    """Derived: A = [[1 - 2 rho Ts, Ts], [-rho^2 Ts, 1]], (z - 1 + rho Ts)^2 = 0."""
    matrix = error_matrix(rho)
    assert matrix == pytest.approx(np.array([[1 - 2 * rho * TS, TS], [-rho ** 2 * TS, 1.0]]))
    poles = np.linalg.eigvals(matrix)
    assert poles == pytest.approx([1 - rho * TS] * 2, abs=2e-6)
    assert np.all(np.abs(poles) < 1)


def velocity_response(rho: float, omega: float) -> complex:
    """Derived transfer function angle -> velocity: rho^2 Ts (z - 1) / (z - 1 + rho Ts)^2."""
    z = complex(math.cos(omega * TS), math.sin(omega * TS))
    return rho ** 2 * TS * (z - 1) / (z - 1 + rho * TS) ** 2


def test_tracks_a_ramp_exactly_after_a_critically_damped_transient() -> None:
    observer = HarneforsNeeObserver(200.0, TS)
    slope = 2.0
    estimates = [observer.update(0.1 + slope * n * TS) for n in range(200)]
    errors = np.abs(slope - np.array(estimates))
    assert errors[-1] < 1e-9
    assert errors[101] / errors[100] == pytest.approx(0.8, rel=0.02)  # the double pole at 0.8


def test_tracks_a_sine_as_its_transfer_function_says() -> None:
    """Steady state of a 1 Hz sine: gain and phase of H(z); it lags by about 2 / rho = 10 ms."""
    rho, omega, amplitude = 200.0, 2 * math.pi, 0.5
    observer = HarneforsNeeObserver(rho, TS)
    response = velocity_response(rho, omega)
    errors, true_errors = [], []
    for n in range(3000):
        t = n * TS
        estimate = observer.update(1.5 + amplitude * math.sin(omega * t))
        # the estimate after sample n is w(n+1): the response at t_{n+1}
        predicted = amplitude * abs(response) * math.sin(omega * (t + TS) + np.angle(response))
        errors.append(estimate - predicted)
        true_errors.append(estimate - amplitude * omega * math.cos(omega * (t + TS)))
    assert np.max(np.abs(errors[200:])) < 1e-9
    lag = 2.0 / rho - TS / 2  # phase of H(z) at low frequency, divided by omega
    assert np.max(np.abs(true_errors[200:])) == pytest.approx(lag * omega * amplitude * omega,
                                                              rel=0.05)


def test_quantisation_noise_is_bounded_by_the_impulse_response() -> None:
    """Angles read by the 8192-count encoder: the extra error is at most half a count times
    the l1 norm of the observer's impulse response (computed from H(z) by scipy)."""
    rho, omega, amplitude = 200.0, 2 * math.pi, 0.5
    p = 1 - rho * TS
    _, (impulse,) = dimpulse(dlti([rho ** 2 * TS, -rho ** 2 * TS], [1.0, -2 * p, p * p],
                                  dt=TS), n=400)
    bound = 0.5 * (2 * math.pi / 8192) * float(np.sum(np.abs(impulse)))
    exact, quantised = HarneforsNeeObserver(rho, TS), HarneforsNeeObserver(rho, TS)
    noise = []
    for n in range(3000):
        angle = 1.5 + amplitude * math.sin(omega * n * TS)
        noise.append(quantised.update(PASSIVE_JOINT_ENCODER.read(angle)) - exact.update(angle))
    assert 0.2 * bound < np.max(np.abs(noise)) <= bound


@pytest.mark.parametrize('rho', [2000.0, 2500.0, -1.0, 0.0])
def test_an_unstable_gain_is_refused(rho: float) -> None:
    with pytest.raises(ParameterError, match='rho'):
        HarneforsNeeObserver(rho, TS)


def test_the_stability_bound_is_real() -> None:
    """Just inside rho Ts < 2 the errors decay; the formula says just outside they grow."""
    assert np.max(np.abs(np.linalg.eigvals(error_matrix(1999.0)))) < 1
    rho = 2001.0
    matrix = np.array([[1 - 2 * rho * TS, TS], [-rho ** 2 * TS, 1.0]])
    assert np.max(np.abs(np.linalg.eigvals(matrix))) > 1


def test_the_scenario_refuses_an_unstable_observer_with_the_field_name() -> None:
    with pytest.raises(ScenarioError, match=r'imperfections\.observer\.rho .*rho Ts = 2\.5'):
        parse_imperfections({'observer': {'rho': 500}}, 0.005)
    assert parse_imperfections({'observer': True}, 0.001).observer_rho == 200.0
