"""Section 2: microseconds per control step of every registered controller.

Three cases, each timed over ``control_steps`` calls on states taken from a real straightening
run (so the controller sees realistic states), best of N:

* ``steady``: one setpoint, set once; each step is ``torque(state)``.
* ``new_setpoint``: a different setpoint every step (``set_reference`` recomputes the gains),
  then ``torque(state)``; this is what a moving command costs a setpoint controller.
* ``trajectory``: a new Reference with its derivatives every step, along a 30 deg, 0.1 Hz sine
  about q2d = 0 (Fig. 5), then ``torque(state)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from balancer_bringup_scripts.sim import simulate
from balancer_control.controllers.base import Controller, Reference
from balancer_control.registry import CONTROLLERS, make_controller
from balancer_plant.model import JointState, RobotModel
from bench.cases import straighten
from bench.config import Config

SINE_AMPLITUDE = math.radians(30.0)
SINE_FREQUENCY = 0.1


def sample_states(count: int) -> list[JointState]:
    """States along the perfect straightening (its first ``count`` ms, cycled if shorter)."""
    trace = simulate(straighten(duration=min(count, 10_000) * 0.001))
    states = [JointState(float(a), float(b), float(c), float(d))
              for a, b, c, d in zip(trace.q1, trace.q2, trace.q1_dot, trace.q2_dot, strict=True)]
    return [states[i % len(states)] for i in range(count)]


def sine_reference(t: float) -> Reference:
    """The Fig. 5 sine sample at time t (s)."""
    w = 2.0 * math.pi * SINE_FREQUENCY
    a = SINE_AMPLITUDE
    return Reference(a * math.sin(w * t), a * w * math.cos(w * t),
                     -a * w * w * math.sin(w * t), -a * w ** 3 * math.cos(w * t))


def references(case: str, count: int) -> list[Reference] | None:
    """The reference of each step for a case (None: one setpoint set once)."""
    if case == 'steady':
        return None
    if case == 'new_setpoint':
        # Small distinct setpoints near upright, all balanceable by every controller.
        return [Reference(math.radians(-5.0 + 10.0 * i / count)) for i in range(count)]
    return [sine_reference(0.001 * i) for i in range(count)]


CASES = ('steady', 'new_setpoint', 'trajectory')
PROBE_STEPS = 100
BUDGET_S = 0.1
"""Wall seconds one repeat of a case aims at (at most ``control_steps`` steps)."""


def loop(controller: Controller, states: list[JointState],
         refs: list[Reference] | None) -> Callable[[], None]:
    """The timed loop of one case."""
    torque = controller.torque
    if refs is None:
        def steady() -> None:
            for state in states:
                torque(state)
        return steady
    retarget = controller.set_reference

    def moving() -> None:
        for state, ref in zip(states, refs, strict=True):
            retarget(ref)
            torque(state)
    return moving


def timed_runs(name: str, model: RobotModel, states: list[JointState], case: str,
               repeat: int) -> list[float]:
    """Wall seconds of ``repeat`` runs of one case over ``states``, each on a new controller."""
    refs = references(case, len(states))
    runs = []
    for _ in range(max(repeat, 1)):
        controller = make_controller(name, model)
        controller.set_reference(Reference(0.0) if refs is None else refs[0])
        work = loop(controller, states, refs)
        start = time.perf_counter()
        work()
        runs.append(time.perf_counter() - start)
    return sorted(runs)


def time_case(name: str, model: RobotModel, states: list[JointState], case: str,
              repeat: int) -> dict[str, Any]:
    """Microseconds per step (best and median of ``repeat``), or why the case failed.

    A probe of PROBE_STEPS sizes the run so that one repeat takes about BUDGET_S: a case that
    solves a Riccati equation per step is timed over fewer steps than a plain torque call.
    """
    try:
        probe = timed_runs(name, model, states[:PROBE_STEPS], case, 1)[0] / PROBE_STEPS
        count = int(min(max(BUDGET_S / max(probe, 1e-9), PROBE_STEPS), len(states)))
        runs = timed_runs(name, model, states[:count], case, repeat)
    except Exception as error:
        return {'status': 'failed', 'error': f'{type(error).__name__}: {error}'[:300]}
    per = 1e6 / count
    return {'status': 'ok', 'steps': count, 'us_best': runs[0] * per,
            'us_median': runs[len(runs) // 2] * per}


def run(config: Config) -> dict[str, Any]:
    """Section 2: every controller, every case."""
    states = sample_states(config.control_steps)
    model = RobotModel(straighten().robot)
    return {'max_steps': len(states),
            'controllers': {name: {case: time_case(name, model, states, case, config.repeat)
                                   for case in CASES} for name in CONTROLLERS}}
