"""The offline simulator's compiled fast path: whole spans of control periods in one numba loop.

For perfect modelling (Sect. 7.1: ideal torque source, true state to the controller, no delay)
each period of :func:`balancer_bringup_scripts.sim.simulate` is: fall check, control law, RK4
substeps with the torque held, store the row. Between two changes of a setpoint command the law's
gains do not change, so :func:`run_span` runs all those periods at once; compiled by numba it
costs about 0.2 us per period instead of about 12 us in Python.

Single source: :func:`run_span` calls :func:`balancer_plant.dynamics.fall_code`,
:func:`~balancer_plant.dynamics.integrate_period` and
:func:`balancer_control.controllers.laws.law_torque` (which calls the controllers' own
``eq12_torque`` / ``linear_feedback_torque``), the functions the Python classes call; the gains
come from the controller object itself (:meth:`Controller.compiled_law` after its
``set_reference``). sim.py splits the run into spans (:func:`plan_spans`), retargets the
controller in Python at each span's start, and runs trajectory spans (ramps, sines, points)
period by period in Python. The choice of engine is :func:`choose_engine`; docs/performance.md
has the measurements behind it.
"""

from __future__ import annotations

import functools
import itertools
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from balancer_bringup_scripts.profile import CommandProfile
from balancer_bringup_scripts.scenario import Scenario
from balancer_control.controllers.base import LawParameters
from balancer_control.controllers.laws import law_torque
from balancer_control.registry import controller_class
from balancer_plant.dynamics import FALL_NONE, Constants, fall_code, integrate_period
from balancer_plant.errors import ParameterError
from balancer_plant.jit import maybe_njit, numba_available

FloatArray = npt.NDArray[np.float64]
SpanResult = tuple[int, float, float, float, float]

ENGINES = ('auto', 'python', 'compiled')
"""simulate()'s engine choices: see :func:`choose_engine`."""

AUTO_MIN_PERIODS = 30_000
"""'auto' compiles a run of at least this many periods (30 s at 1 kHz) even in a fresh process,
where loading numba and the cached kernel costs about 0.6 s (docs/performance.md)."""


def run_span(k: Constants, l1: float, l2: float, law: int, p: LawParameters,
             q1: float, q2: float, w1: float, w2: float, start: int, stop: int, period: float,
             substeps: int, q1_out: FloatArray, q2_out: FloatArray, w1_out: FloatArray,
             w2_out: FloatArray, torque_out: FloatArray) -> SpanResult:
    """Periods start..stop-1 with one law: fall check, torque, store the row, RK4 over the period.

    Returns the index it stopped at (``stop``, or the period at which the robot had fallen,
    whose row is not stored) and the state there.
    """
    for n in range(start, stop):
        if fall_code(l1, l2, q1, q2, w1, w2) != FALL_NONE:
            return n, q1, q2, w1, w2
        torque = law_torque(law, p, k, q1, q2, w1, w2)
        q1_out[n] = q1
        q2_out[n] = q2
        w1_out[n] = w1
        w2_out[n] = w2
        torque_out[n] = torque
        q1, q2, w1, w2 = integrate_period(k, q1, q2, w1, w2, torque, period, substeps)
    return stop, q1, q2, w1, w2


@functools.cache
def compiled_run_span() -> Callable[..., SpanResult]:
    """:func:`run_span` compiled by numba (compiled or loaded from numba's cache at first call)."""
    if not numba_available():
        raise ParameterError("engine 'compiled' needs numba (pip install numba; see "
                             'requirements.txt)')
    return maybe_njit(run_span)


def kernel_loaded() -> bool:
    """Whether this process already has the compiled kernel (then it costs nothing to use)."""
    if compiled_run_span.cache_info().currsize == 0:
        return False
    return bool(getattr(compiled_run_span(), 'signatures', ()))


@dataclass(frozen=True)
class Span:
    """Periods ``start`` .. ``stop - 1`` of a run; ``constant``: the reference does not change."""

    start: int
    stop: int
    constant: bool


def first_sample_at(t: float, period: float) -> int:
    """The first sample index k with k * period >= t (as sim.py computes its sample times)."""
    k = max(math.ceil(t / period), 0)
    while k > 0 and (k - 1) * period >= t:
        k -= 1
    while k * period < t:
        k += 1
    return k


def plan_spans(command: CommandProfile, period: float, samples: int) -> list[Span]:
    """Split samples 0..samples-1 at every segment start and end of the command profile.

    Inside a span the command's segment does not change, so it is either constant (a step, a
    finished segment, or before the first) or a moving trajectory (a ramp, sine or points).
    """
    cuts = sorted({0, samples} | {min(first_sample_at(t, period), samples)
                                  for t in command.change_times()})
    return [Span(a, b, not command.is_trajectory_at(a * period))
            for a, b in itertools.pairwise(cuts) if b > a]


def compile_reason(scenario: Scenario) -> str:
    """Why the compiled engine cannot run this scenario, or '' if it can."""
    if not scenario.imperfections.perfect:
        return 'imperfections are switched on (the compiled loop is the perfect case only)'
    if scenario.controller_model != scenario.robot:
        # run_span hands law_torque the plant's constants: the law would see the true model.
        return ("the controller's model differs from the plant (model error): the compiled "
                "loop gives the law the plant's constants")
    if not controller_class(scenario.controller).has_compiled_law():
        return f'controller {scenario.controller} has no compiled law'
    if not any(span.constant for span in plan_spans(scenario.command, scenario.control_period,
                                                    2 + round(scenario.duration
                                                              / scenario.control_period))):
        return 'the command moves all the time (trajectory spans run in Python)'
    return ''


def choose_engine(scenario: Scenario, engine: str) -> str:
    """'python' or 'compiled' for a run; raises ParameterError for a bad or impossible choice.

    'auto' is 'compiled' when the run qualifies (:func:`compile_reason`), numba is installed, and
    either the kernel is already loaded in this process or the run has at least
    :data:`AUTO_MIN_PERIODS` periods (long enough to pay for loading numba); else 'python'.
    """
    if engine not in ENGINES:
        raise ParameterError(f'engine must be one of {", ".join(ENGINES)}, got {engine!r}')
    if engine == 'python':
        return engine
    reason = compile_reason(scenario)
    if engine == 'compiled':
        if reason:
            raise ParameterError(f"engine 'compiled' cannot run {scenario.name}: {reason}")
        if not numba_available():
            raise ParameterError("engine 'compiled' needs numba, which is not installed")
        return engine
    if reason or not numba_available():
        return 'python'
    periods = round(scenario.duration / scenario.control_period)
    if kernel_loaded() or periods >= AUTO_MIN_PERIODS:
        return 'compiled'
    return 'python'


def numba_version() -> str:
    """numba's version if it is imported, for reports."""
    module: Any = sys.modules.get('numba')
    return str(getattr(module, '__version__', '')) if module is not None else ''
