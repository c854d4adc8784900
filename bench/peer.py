"""Section 4: the same balance task in Drake, side by side, timed in the same benchmark run.

Task: the LQR straightening (Sect. 8: Q = I, R = 100 about the upright) from the balanced crouch
(q2 = -90 deg), 1 kHz zero-order hold on the controller, state logged at 1 kHz, ``duration``
simulated seconds. Ours is :func:`simulate` on ``straighten`` with ``controller='lqr'``; Drake's
is bench/drake_peer.py in bench/.venv-drake (Python 3.12, `pip install drake`), a subprocess.

Timings are wall seconds of the simulation alone (Drake: ``Simulator.AdvanceTo``; ours: the
``simulate`` call, which also builds the stages and designs the gain; with the Python engine and,
if numba is there, the compiled one, its kernel loaded before the timing), best of N; ours is timed
before and after the Drake process and the best of both batches is used, so machine noise hits
both sides alike. Agreement: both against our RK4 with ``reference_substeps`` substeps per period,
and against each other (final state, max |q| difference along the run, the LQR gains, and the
two models' accelerations at random states).
"""

from __future__ import annotations

import json
import math
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from balancer_bringup_scripts import fast_sim
from balancer_bringup_scripts.sim import build_stages, simulate
from balancer_bringup_scripts.trace import Trace
from balancer_control.controllers.base import Reference
from balancer_control.controllers.linear_feedback import LinearFeedbackController
from balancer_plant.jit import numba_available
from balancer_plant.model import JointState, RobotModel
from bench.cases import max_angle_difference_deg, straighten, trace_angles, with_plant_substeps
from bench.config import Config
from bench.timing import Timing, time_repeated

DRAKE_PYTHON = Path(__file__).with_name('.venv-drake') / 'bin' / 'python'
DRAKE_SCRIPT = Path(__file__).with_name('drake_peer.py')
SETUP_HINT = ('create it: /root/.pyenv/versions/3.12.1/bin/python3.12 -m venv bench/.venv-drake '
              '&& bench/.venv-drake/bin/pip install drake')

INTEGRATORS: dict[str, dict[str, float]] = {
    'default': {},
    'accuracy_1e-8': {'accuracy': 1e-8},
}
"""Drake's integrator settings: its default (RK3, error-controlled) and a tight accuracy."""


def dynamics_samples(model: RobotModel, count: int = 20) -> tuple[list[list[float]], np.ndarray]:
    """Random (q1, q2, q1', q2', tau) and our accelerations there, for the model cross-check."""
    rng = np.random.default_rng(2015)
    samples = np.column_stack([rng.uniform(-math.pi, math.pi, (count, 2)),
                               rng.uniform(-5.0, 5.0, (count, 2)),
                               rng.uniform(-2.0, 2.0, count)])
    ours = np.array([model.forward_dynamics(JointState(*row[:4]), row[4]) for row in samples])
    return samples.tolist(), ours


def request(config: Config, samples: list[list[float]], repeat: int) -> dict[str, Any]:
    """What drake_peer.py is asked to run."""
    scenario = straighten(controller='lqr', duration=config.duration)
    robot = scenario.robot
    return {'robot': {'m1': robot.m1, 'l1': robot.l1, 'lc1': robot.lc1, 'I1': robot.I1,
                      'm2': robot.m2, 'lc2': robot.lc2, 'I2': robot.I2, 'g': robot.g},
            'period': scenario.control_period, 'duration': scenario.duration,
            'q_weight': scenario.controller_params['q_weight'],
            'r_weight': scenario.controller_params['r_weight'],
            'initial_state': list(scenario.initial_state), 'repeat': repeat,
            'dynamics_samples': samples, 'integrators': INTEGRATORS}


def our_gain(config: Config) -> np.ndarray:
    """Our LQR gain for the upright (balancer_control's lqr)."""
    _, _, control = build_stages(straighten(controller='lqr', duration=config.duration))
    controller = control.controller
    controller.set_reference(Reference(0.0))
    assert isinstance(controller, LinearFeedbackController)
    return np.asarray(controller.gain)


def run_drake(payload: dict[str, Any], timeout: float) -> tuple[dict[str, Any], Any]:
    """Run drake_peer.py; its report and its arrays, or a report saying why it did not run."""
    if not DRAKE_PYTHON.exists():
        return {'status': 'skipped', 'reason': f'no {DRAKE_PYTHON} ({SETUP_HINT})'}, None
    with tempfile.TemporaryDirectory(prefix='bench-drake-') as folder:
        request_file, arrays_file = Path(folder, 'request.json'), Path(folder, 'out.npz')
        request_file.write_text(json.dumps(payload), encoding='utf-8')
        try:
            done = subprocess.run([str(DRAKE_PYTHON), '-P', str(DRAKE_SCRIPT), str(request_file),
                                   str(arrays_file)], capture_output=True, text=True,
                                  timeout=timeout, check=False)
        except subprocess.TimeoutExpired:
            return {'status': 'skipped', 'reason': f'drake_peer.py timed out ({timeout:g} s)'}, None
        if done.returncode != 0:
            tail = ' | '.join(done.stderr.strip().splitlines()[-3:])
            return {'status': 'skipped', 'reason': f'drake_peer.py failed: {tail}'}, None
        with np.load(arrays_file) as data:
            arrays = {name: data[name] for name in data.files}
    report: dict[str, Any] = json.loads(done.stdout)
    report['status'] = 'ok'
    return report, arrays


def compare(name: str, report: dict[str, Any], arrays: dict[str, np.ndarray], ours: Trace,
            reference: np.ndarray, our_wall: float) -> dict[str, Any]:
    """One Drake integrator setting against ours and the reference."""
    states = arrays[f'{name}_states']
    entry = dict(report['integrators'][name])
    ours_q = trace_angles(ours)
    entry['rtf_best'] = ours.t[-1] / entry['wall_best_s']
    entry['speed_vs_ours'] = our_wall / entry['wall_best_s']
    entry['max_difference_vs_ours_deg'] = max_angle_difference_deg(states[:, :2], ours_q)
    entry['max_error_deg'] = max_angle_difference_deg(states[:, :2], reference)
    entry['final_state'] = states[-1].tolist()
    final = np.array([ours.q1[-1], ours.q2[-1], ours.q1_dot[-1], ours.q2_dot[-1]])
    entry['final_difference_vs_ours'] = float(np.max(np.abs(states[-1] - final)))
    return entry


def run(config: Config) -> dict[str, Any]:
    """Section 4."""
    scenario = straighten(controller='lqr', duration=config.duration)
    model = RobotModel(scenario.robot)
    samples, our_accelerations = dynamics_samples(model)
    compiled = numba_available() and not fast_sim.compile_reason(scenario)
    if compiled:
        simulate(scenario, engine='compiled')  # compile (or load) the kernel, untimed

    def ours_timed() -> tuple[Timing, Timing | None, object]:
        python, trace = time_repeated(lambda: simulate(scenario, engine='python'),
                                      config.repeat)
        fast = (time_repeated(lambda: simulate(scenario, engine='compiled'), config.repeat)[0]
                if compiled else None)
        return python, fast, trace

    first, first_fast, trace = ours_timed()
    report, arrays = run_drake(request(config, samples, config.repeat), config.peer_timeout)
    second, second_fast, _ = ours_timed()
    assert isinstance(trace, Trace)
    wall = min(first.best, second.best)
    reference = trace_angles(simulate(with_plant_substeps(scenario, config.reference_substeps),
                                      engine='python'))
    out: dict[str, Any] = {
        'task': f'lqr (Q = I, R = 100) straightening from q2 = -90 deg, {config.duration:g} s, '
                '1 kHz ZOH, state logged at 1 kHz',
        'ours': {'wall_best_s': wall, 'wall_median_s': min(first.median, second.median),
                 'rtf_best': config.duration / wall, 'fell': trace.fell,
                 'final_state': [float(trace.q1[-1]), float(trace.q2[-1]),
                                 float(trace.q1_dot[-1]), float(trace.q2_dot[-1])],
                 'max_error_deg': max_angle_difference_deg(trace_angles(trace), reference)},
        'drake': report,
    }
    if first_fast is not None and second_fast is not None:
        fast_trace = simulate(scenario, engine='compiled')
        fast_wall = min(first_fast.best, second_fast.best)
        out['ours_compiled'] = {
            'wall_best_s': fast_wall, 'wall_median_s': min(first_fast.median, second_fast.median),
            'rtf_best': config.duration / fast_wall, 'speed_vs_python': wall / fast_wall,
            'max_difference_vs_python_deg': max_angle_difference_deg(trace_angles(fast_trace),
                                                                     trace_angles(trace))}
    if arrays is None:
        return out
    drake_accelerations = np.array(report.pop('dynamics'))
    out['checks'] = {
        'lqr_gain_ours': our_gain(config).tolist(),
        'lqr_gain_max_difference': float(np.max(np.abs(
            np.array(report['lqr_gain']) - our_gain(config)))),
        'dynamics_max_difference': float(np.max(np.abs(drake_accelerations
                                                       - our_accelerations)))}
    report['integrators'] = {name: compare(name, report, arrays, trace, reference, wall)
                             for name in report['integrators']}
    if 'ours_compiled' in out:
        fast_wall = out['ours_compiled']['wall_best_s']
        out['ours_compiled']['speed_vs_drake'] = {
            name: entry['wall_best_s'] / fast_wall
            for name, entry in report['integrators'].items()}
    return out
