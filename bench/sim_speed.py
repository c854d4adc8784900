"""Section 1: offline simulation speed (real-time factor) and accuracy.

Ours: :func:`balancer_bringup_scripts.sim.simulate` for every registered controller, perfect model
and all of Sect. 7.2, real-time factor = simulated seconds / wall seconds (best of N), with the
Python engine and the compiled engine side by side (bench/jit_child.py measures the compiled
engine's first-call cost in fresh processes, cold and warm numba cache).

Beside it, the perfect straightening integrated "the obvious way": scipy's solve_ivp (RK45) over the
same RobotModel with the same controller, sampled at 1 kHz with a zero-order hold, one solve_ivp
call per 1 ms period with the held torque (the same problem as ours, so the same reference fits
both), rtol 1e-6, atol 1e-9. Accuracy: max |q1|, |q2| difference (deg) against our RK4 with
``reference_substeps`` substeps per period; the reference's own error is estimated by halving its
substeps. The imperfect run is compared with its servo plant integrated 10 times finer.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from balancer_bringup_scripts import fast_sim
from balancer_bringup_scripts.scenario import Scenario
from balancer_bringup_scripts.sim import build_stages, simulate
from balancer_bringup_scripts.trace import Trace
from balancer_control.controllers.base import Reference
from balancer_control.controllers.linear_feedback import forget_designs
from balancer_control.registry import CONTROLLERS
from balancer_plant.jit import CACHE_ENV, numba_available
from balancer_plant.model import JointState
from bench.cases import (
    max_angle_difference_deg,
    straighten,
    trace_angles,
    with_exact_encoders,
    with_plant_substeps,
)
from bench.config import Config
from bench.timing import time_repeated

RK45_RTOL = 1e-6
RK45_ATOL = 1e-9
"""The accuracy accepted of solve_ivp: tight enough to match RK4 at 1 ms (measured below)."""


def simulated_seconds(trace: Trace, scenario: Scenario) -> float:
    """Simulated time covered by a trace: the scenario's, or up to the fall."""
    return max(len(trace) - 1, 0) * scenario.control_period


def time_simulate(scenario: Scenario, repeat: int, engine: str = 'python') -> dict[str, Any]:
    """Real-time factor of one scenario with an engine, or the error it failed with."""
    try:
        timing, result = time_repeated(lambda: simulate(scenario, engine=engine), repeat)
    except Exception as error:
        return {'status': 'failed', 'error': f'{type(error).__name__}: {error}',
                'where': traceback.format_exc(limit=2).splitlines()[-1]}
    assert isinstance(result, Trace)
    seconds = simulated_seconds(result, scenario)
    return {'status': 'fell' if result.fell else 'ok', 'simulated_s': seconds,
            'wall_best_s': timing.best, 'wall_median_s': timing.median,
            'rtf_best': seconds / timing.best, 'rtf_median': seconds / timing.median,
            'us_per_period': 1e6 * timing.best / max(len(result), 1)}


def time_compiled(scenario: Scenario, repeat: int) -> dict[str, Any]:
    """The compiled engine's real-time factor, or why it cannot run.

    After one untimed call (it compiles or loads the kernel), best of ``repeat``: repeated runs
    (``rtf_best``, on wall time, and ``rtf_cpu_best`` on process CPU time), as a sweep or the
    robustness benchmark makes them, the linear controllers' gain designs memoised; and first
    runs (``rtf_first_best``: the design memo emptied before each, as in a fresh
    ``balancer-sim run`` once the kernel is loaded).
    """
    reason = fast_sim.compile_reason(scenario)
    if reason or not numba_available():
        return {'status': 'skipped', 'reason': reason or 'numba is not installed'}
    simulate(scenario, engine='compiled')
    result = time_simulate(scenario, repeat, engine='compiled')
    if 'simulated_s' in result:  # CPU time too: on a loaded machine wall time is not ours alone
        cpu = first = math.inf
        for _ in range(repeat):
            begin = time.process_time()
            simulate(scenario, engine='compiled')
            cpu = min(cpu, time.process_time() - begin)
            forget_designs()
            begin = time.perf_counter()
            simulate(scenario, engine='compiled')
            first = min(first, time.perf_counter() - begin)
        seconds = result['simulated_s']
        result.update(cpu_best_s=cpu, rtf_cpu_best=seconds / cpu if cpu > 0.0 else math.inf,
                      first_best_s=first, rtf_first_best=seconds / first)
    return result


def controllers_rtf(config: Config) -> dict[str, Any]:
    """simulate() for every registered controller, perfect and with all imperfections, each
    with the Python and the compiled engine."""
    out: dict[str, Any] = {}
    for name in CONTROLLERS:
        perfect = straighten(controller=name, duration=config.duration)
        imperfect = straighten(controller=name, imperfect=True, duration=config.duration)
        out[name] = {
            'perfect': time_simulate(perfect, config.repeat),
            'compiled': time_compiled(perfect, config.compiled_repeat),
            'imperfect': time_simulate(imperfect, config.repeat),
            'imperfect_compiled': time_compiled(imperfect, config.compiled_repeat)}
    return out


JIT_CHILD = Path(__file__).with_name('jit_child.py')


def jit_costs(config: Config) -> dict[str, Any]:
    """First-call costs of the compiled engine, each in a fresh process: cold cache (an empty
    BALANCER_JIT_CACHE and NUMBA_CACHE_DIR, so it compiles), then warm (the same: it loads)."""
    if not numba_available():
        return {'status': 'skipped', 'reason': 'numba is not installed'}
    out: dict[str, Any] = {'status': 'ok'}
    with tempfile.TemporaryDirectory(prefix='bench-numba-') as folder:
        env = {**os.environ, 'NUMBA_CACHE_DIR': folder, CACHE_ENV: folder}
        for label in ('cold', 'warm'):
            done = subprocess.run([sys.executable, '-P', str(JIT_CHILD), 'angular_momentum',
                                   str(config.duration)], capture_output=True, text=True,
                                  env=env, timeout=600, check=False)
            if done.returncode != 0:
                return {'status': 'failed', 'error': done.stderr.strip()[-500:]}
            out[label] = json.loads(done.stdout)
    return out


def solve_ivp_zoh(scenario: Scenario) -> np.ndarray:
    """The perfect run by solve_ivp RK45, one call per period with the torque held: (n, 4)."""
    plant, _, control = build_stages(scenario)
    model = plant.model
    period = scenario.control_period
    samples = round(scenario.duration / period) + 1
    states = np.empty((samples, 4))
    y = np.array(scenario.initial_state, dtype=float)
    reference: Reference | None = None

    def rhs(_t: float, x: np.ndarray, torque: float) -> list[float]:
        a1, a2 = model.forward_dynamics(JointState(*x), torque)
        return [x[2], x[3], a1, a2]

    for k in range(samples):
        t = k * period
        states[k] = y
        sample = scenario.command(t)
        if sample != reference:
            control.set_reference(sample)
            reference = sample
        torque = control.step(JointState(*y)).torque
        if k + 1 < samples:
            solution = solve_ivp(rhs, (t, t + period), y, method='RK45', rtol=RK45_RTOL,
                                 atol=RK45_ATOL, args=(torque,))
            y = solution.y[:, -1]
    return states


def perfect_vs_solve_ivp(config: Config) -> dict[str, Any]:
    """Ours and solve_ivp on the perfect straightening (angular_momentum), timed and checked."""
    scenario = straighten(duration=config.duration)
    ours = time_simulate(scenario, config.repeat)
    trace = simulate(scenario, engine='python')
    timing, states = time_repeated(lambda: solve_ivp_zoh(scenario), config.slow_repeat)
    assert isinstance(states, np.ndarray)
    substeps = config.reference_substeps
    reference = trace_angles(simulate(with_plant_substeps(scenario, substeps), engine='python'))
    half = trace_angles(simulate(with_plant_substeps(scenario, max(substeps // 2, 1)),
                                 engine='python'))
    seconds = config.duration
    return {
        'scenario': f'straighten, angular_momentum, perfect, {seconds:g} s, 1 kHz ZOH',
        'ours': {**ours, 'method': 'RK4, 1 step per 1 ms period (scenario default)',
                 'max_error_deg': max_angle_difference_deg(trace_angles(trace), reference)},
        'solve_ivp': {
            'method': f'scipy solve_ivp RK45 per 1 ms period, torque held, rtol {RK45_RTOL:g}, '
                      f'atol {RK45_ATOL:g}',
            'wall_best_s': timing.best, 'wall_median_s': timing.median,
            'rtf_best': seconds / timing.best, 'rtf_median': seconds / timing.median,
            'max_error_deg': max_angle_difference_deg(states[:, :2], reference)},
        'reference': {'method': f'RK4, {substeps} substeps per period',
                      'self_error_deg': max_angle_difference_deg(half, reference)},
        'speedup_vs_solve_ivp': timing.best / ours['wall_best_s'] if 'wall_best_s' in ours
        else math.nan,
    }


def imperfect_accuracy(config: Config) -> dict[str, Any]:
    """The Sect. 7.2 run against its servo plant integrated 10x finer, quantised and exact."""
    out: dict[str, Any] = {}
    for label, exact in (('paper_encoders', False), ('exact_encoders', True)):
        scenario = straighten(imperfect=True, duration=config.duration)
        if exact:
            scenario = with_exact_encoders(scenario)
        actuator = scenario.imperfections.actuator
        assert actuator is not None
        coarse = simulate(scenario)
        fine = simulate(with_plant_substeps(scenario, 10))
        out[label] = {'substeps': actuator.substeps, 'finer_substeps': actuator.substeps * 10,
                      'fell': coarse.fell or fine.fell,
                      'max_difference_deg': max_angle_difference_deg(trace_angles(coarse),
                                                                      trace_angles(fine))}
    return out


def run(config: Config) -> dict[str, Any]:
    """Section 1."""
    return {'controllers': controllers_rtf(config), 'jit': jit_costs(config),
            'perfect_vs_solve_ivp': perfect_vs_solve_ivp(config),
            'imperfect_accuracy': imperfect_accuracy(config)}
