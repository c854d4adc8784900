"""The offline simulator's compiled engine: the whole loop of sim.py in one numba function.

:func:`run_loop` is the loop of :class:`balancer_bringup_scripts.sim.SimulationRun`'s Python
engine, period by period, with every stage and imperfection: the fall check, the encoders
(counts and bias), the measurement noise, the Harnefors-Nee observers, the control law (every
registered controller, with its internal state), the actuator path of Fig. 7, the link (delay,
seeded loss) and its command watchdog, the one-period delay, the torque response and noise, and
the plant (ideal torque source, or the DC motor + gearbox + PI servo). Compiled by numba it runs
a period in well under a microsecond for the perfect case and a few for every imperfection.

Single source: the loop calls only the scalar functions the stages' Python classes call
(:func:`~balancer_plant.dynamics.fall_code`, :func:`~balancer_plant.encoders.encoder_reading`,
:func:`~balancer_control.observer.observer_step`,
:func:`~balancer_control.controllers.laws.law_torque`,
:func:`~balancer_control.actuator_path.actuator_path_step`,
:func:`~balancer_plant.link_faults.link_transfer`, :func:`~balancer_plant.plant_stage.torque_lag`,
:func:`~balancer_plant.dynamics.integrate_period`,
:func:`~balancer_plant.actuated_plant.servo_period`); the random numbers (link loss, noise) are
drawn up front in Python in the order the stages draw them. The controller's gain design stays in
Python: sim.py retargets the controller at every change of the reference (once per step, every
sample of a ramp or sine) and hands the loop one row of law parameters per distinct reference
(:meth:`Controller.compiled_law`). The traces equal the Python engine's bit for bit (tested in
test/test_fast_sim.py); the choice of engine is :func:`choose_engine`.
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
from balancer_bringup_scripts.trace import SERIES
from balancer_control.actuator_path import actuator_path_step
from balancer_control.controllers.laws import law_torque
from balancer_control.observer import observer_step
from balancer_control.registry import controller_class
from balancer_plant.actuated_plant import servo_period
from balancer_plant.dynamics import FALL_NONE, Constants, fall_code, integrate_period
from balancer_plant.encoders import encoder_reading
from balancer_plant.errors import ParameterError
from balancer_plant.jit import maybe_njit, numba_available
from balancer_plant.link_faults import LINK_LATE, LINK_MISSING, LINK_TRIPPED_AT, link_transfer
from balancer_plant.plant_stage import torque_lag

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

ENGINES = ('auto', 'python', 'compiled')
"""simulate()'s engine choices: see :func:`choose_engine`."""

# Slots of the loop's configuration and state arrays (filled by sim.py's CompiledRun).
F_PERIOD, F_L1, F_L2, F_BIAS1, F_RES1, F_BIAS2, F_RES2, F_RHO, F_LOSS, F_RESPONSE = range(10)
CONFIG_FLOATS = 10
(I_LAW, I_SERVO, I_SUBSTEPS, I_DELAY, I_ENCODERS, I_OBSERVER, I_PATH, I_LINK, I_DELAY_NS,
 I_PERIOD_NS, I_WATCHDOG, I_NOISE, I_TORQUE_NOISE, I_RESPONSE) = range(14)
CONFIG_INTS = 14
(S_Q1, S_Q2, S_W1, S_W2, S_ANGLE1, S_VELOCITY1, S_ANGLE2, S_VELOCITY2, S_PATH, S_PENDING,
 S_APPLIED, S_HELD, S_CURRENT, S_INTEGRAL, S_ELECTRICAL, S_COPPER, S_BACK_EMF, S_SHAFT,
 S_JOINT) = range(19)
STATE_FLOATS = 19
B_OBSERVER_STARTED, B_PATH_STARTED, B_SWITCHED_OFF, B_SERVO_ENABLED = range(4)
STATE_INTS = 4
COLUMNS = len(SERIES)
"""Trace columns the loop writes: ``out`` is the trace's block (:func:`trace.allocate_block`),
one row per column of SERIES in its order."""
SINGULAR = -1
""":func:`run_loop`'s code for a law that refused the state (Grizzle's singularity)."""


def run_loop(cfg: FloatArray, icfg: IntArray, k_plant: Constants, k_law: Constants,
             motor: tuple[float, float, float, float], gearbox: tuple[float, float, float],
             gains: tuple[float, float, float], law_rows: FloatArray, ref_rows: FloatArray,
             row_of: IntArray, law_state: FloatArray, law_before: FloatArray,
             state: FloatArray, flags: IntArray, link_ints: IntArray, link_steps: IntArray,
             link_values: FloatArray, draws: FloatArray, noise: FloatArray,
             torque_noise: FloatArray, start: int, stop: int, out: FloatArray
             ) -> tuple[int, int]:
    """Periods start..stop-1 of sim.py's loop; returns (where it stopped, code).

    The code is FALL_NONE when it ran to ``stop``, a FALL_* code when the robot had fallen at
    the returned sample (its row not stored), or :data:`SINGULAR` when the law refused the
    sample's state (the row's estimate stored). ``state``/``flags``/``law_state`` and the
    link's arrays carry everything between calls; ``law_before`` is the law's state before the
    last step (sim.py replays that step in Python for the controller's report).
    """
    period = cfg[F_PERIOD]
    law = icfg[I_LAW]
    for n in range(start, stop):
        q1, q2, w1, w2 = state[S_Q1], state[S_Q2], state[S_W1], state[S_W2]
        code = fall_code(cfg[F_L1], cfg[F_L2], q1, q2, w1, w2)
        if code != FALL_NONE:
            return n, code
        # (b) the sensor stage
        m1, m2 = q1, q2
        if icfg[I_ENCODERS]:
            m1 = encoder_reading(q1, cfg[F_BIAS1], cfg[F_RES1])
            m2 = encoder_reading(q2, cfg[F_BIAS2], cfg[F_RES2])
        if icfg[I_NOISE]:
            m1, m2 = m1 + noise[n, 0], m2 + noise[n, 1]
        e1, e2 = w1, w2
        if icfg[I_OBSERVER]:
            if not flags[B_OBSERVER_STARTED]:
                state[S_ANGLE1], state[S_VELOCITY1] = m1, 0.0
                state[S_ANGLE2], state[S_VELOCITY2] = m2, 0.0
                flags[B_OBSERVER_STARTED] = 1
            state[S_ANGLE1], state[S_VELOCITY1] = observer_step(
                state[S_ANGLE1], state[S_VELOCITY1], m1, cfg[F_RHO], period)
            state[S_ANGLE2], state[S_VELOCITY2] = observer_step(
                state[S_ANGLE2], state[S_VELOCITY2], m2, cfg[F_RHO], period)
            e1, e2 = state[S_VELOCITY1], state[S_VELOCITY2]
        if icfg[I_NOISE]:
            e1, e2 = e1 + noise[n, 2], e2 + noise[n, 3]
        out[5, n], out[6, n], out[7, n], out[8, n] = m1, m2, e1, e2
        # (c) the control stage
        row = row_of[n]
        law_before[:] = law_state
        torque, ok = law_torque(law, law_rows[row], k_law, period, law_state, m1, m2, e1, e2)
        if not ok:
            return n, SINGULAR
        command = torque
        if icfg[I_PATH]:
            previous = state[S_PATH] if flags[B_PATH_STARTED] else e2
            state[S_PATH], _ = actuator_path_step(k_law, previous, period, m1, m2, e1, e2,
                                                  torque)
            flags[B_PATH_STARTED] = 1
            command = state[S_PATH]
        # (a) the plant stage
        if icfg[I_LINK]:
            command = link_transfer(link_ints, link_steps, link_values, state[S_HELD], command,
                                    draws[n], cfg[F_LOSS], icfg[I_DELAY_NS],
                                    icfg[I_PERIOD_NS], icfg[I_WATCHDOG])
            state[S_HELD] = command
            if link_ints[LINK_TRIPPED_AT] >= 0 and not flags[B_SWITCHED_OFF]:
                flags[B_SWITCHED_OFF] = 1
                flags[B_SERVO_ENABLED] = 0
        if icfg[I_DELAY]:
            command, state[S_PENDING] = state[S_PENDING], command
        if icfg[I_RESPONSE]:
            command = torque_lag(state[S_APPLIED], command, cfg[F_RESPONSE])
            state[S_APPLIED] = command
        if icfg[I_TORQUE_NOISE]:
            command = command + torque_noise[n]
        voltage = current = saturated = 0.0
        if icfg[I_SERVO]:
            current = state[S_CURRENT]
            (n1, n2, v1, v2, state[S_CURRENT], state[S_INTEGRAL], hip, voltage, clipped,
             state[S_ELECTRICAL], state[S_COPPER], state[S_BACK_EMF], state[S_SHAFT],
             state[S_JOINT]) = servo_period(
                k_plant, motor, gearbox, gains, flags[B_SERVO_ENABLED] != 0, q1, q2, w1, w2,
                state[S_CURRENT], state[S_INTEGRAL], command, period, icfg[I_SUBSTEPS],
                state[S_ELECTRICAL], state[S_COPPER], state[S_BACK_EMF], state[S_SHAFT],
                state[S_JOINT])
            saturated = 1.0 if clipped else 0.0
            safe = 0.0 if flags[B_SERVO_ENABLED] else 1.0
        else:
            hip = 0.0 if flags[B_SWITCHED_OFF] else command
            safe = 1.0 if flags[B_SWITCHED_OFF] else 0.0
            n1, n2, v1, v2 = integrate_period(k_plant, q1, q2, w1, w2, hip, period,
                                              icfg[I_SUBSTEPS])
        state[S_Q1], state[S_Q2], state[S_W1], state[S_W2] = n1, n2, v1, v2
        out[0, n] = n * period
        out[1, n], out[2, n], out[3, n], out[4, n] = q1, q2, w1, w2
        out[9, n], out[10, n], out[11, n] = ref_rows[row, 0], ref_rows[row, 1], ref_rows[row, 2]
        out[12, n], out[13, n], out[14, n], out[15, n] = torque, hip, voltage, current
        out[16, n] = saturated
        out[17, n] = float(link_ints[LINK_LATE]) if icfg[I_LINK] else 0.0
        out[18, n] = float(link_ints[LINK_MISSING]) if icfg[I_LINK] else 0.0
        out[19, n] = safe
    return stop, FALL_NONE


@functools.cache
def compiled_loop() -> Callable[..., tuple[int, int]]:
    """:func:`run_loop` compiled by numba (compiled, or loaded from the cache, at first call)."""
    if not numba_available():
        raise ParameterError("engine 'compiled' needs numba (pip install numba; see "
                             'requirements.txt)')
    return maybe_njit(run_loop)


def kernel_loaded() -> bool:
    """Whether this process already has the compiled loop (then it costs nothing to use)."""
    if compiled_loop.cache_info().currsize == 0:
        return False
    return bool(getattr(compiled_loop(), 'signatures', ()))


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
    if not controller_class(scenario.controller).has_compiled_law():
        return (f'controller {scenario.controller} has no compiled law (a plain-Python '
                'controller runs in the Python engine)')
    return ''


def choose_engine(scenario: Scenario, engine: str) -> str:
    """'python' or 'compiled' for a run; raises ParameterError for a bad or impossible choice.

    'auto' is 'compiled' whenever numba is installed and the controller has a compiled law
    (every registered controller has), else 'python'.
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
    return 'python' if reason or not numba_available() else 'compiled'


def numba_version() -> str:
    """numba's version if it is imported, for reports."""
    module: Any = sys.modules.get('numba')
    return str(getattr(module, '__version__', '')) if module is not None else ''
