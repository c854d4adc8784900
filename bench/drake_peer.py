"""The peer of section 4: the same balance task in Drake, run with bench/.venv-drake's Python 3.12.

Drake's AcrobotPlant with Table 1's parameters (no joint damping), the LQR of Sect. 8 (Q = I,
R = 100) about the upright from Drake's LinearQuadraticRegulator, a 1 kHz ZeroOrderHold between
the controller and the plant, and the plant state logged at 1 kHz.

Angles: Drake's theta1 is link 1 from the DOWNWARD vertical (hanging: 0, upright: pi), its
theta2 the relative elbow angle; the kinematics put the elbow at (l1 sin theta1, -l1 cos theta1).
Ours put the hip at (l1 cos q1, l1 sin q1), q1 from the horizontal ground, counter-clockwise.
So theta1 = q1 + pi/2 and theta2 = q2, and the velocities are the same; the upright
(q1, q2) = (pi/2, 0) is theta = (pi, 0). The two models' dynamics are checked against each other
by the runner (the Drake side reports its accelerations at the states it is given).

Usage: python drake_peer.py REQUEST.json OUT.npz; prints one JSON object (timings, LQR gain,
dynamics check), writes the logged trajectories (in OUR angles) to OUT.npz. Imports only pydrake
and numpy, never the balancer packages.
"""

from __future__ import annotations

import importlib.metadata
import json
import math
import sys
import time
from typing import Any

import numpy as np
from pydrake.examples import AcrobotPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, ZeroOrderHold

UPRIGHT = np.array([math.pi, 0.0, 0.0, 0.0])
"""Drake's upright state (theta1, theta2, theta1', theta2')."""


def to_drake(state: list[float]) -> np.ndarray:
    """Our (q1, q2, q1', q2') as Drake's (theta1, theta2, theta1', theta2')."""
    return np.array([state[0] + 0.5 * math.pi, state[1], state[2], state[3]])


def from_drake(states: np.ndarray) -> np.ndarray:
    """Drake's states (4, n) as ours, (n, 4)."""
    ours = states.T.copy()
    ours[:, 0] -= 0.5 * math.pi
    return ours


def set_parameters(plant: AcrobotPlant, context: Any, robot: dict[str, float]) -> None:
    """Table 1 into the acrobot's parameters (inertias about the CoMs), no damping."""
    params = plant.get_mutable_parameters(context)
    params.set_m1(robot['m1'])
    params.set_m2(robot['m2'])
    params.set_l1(robot['l1'])
    params.set_lc1(robot['lc1'])
    params.set_lc2(robot['lc2'])
    params.set_Ic1(robot['I1'])
    params.set_Ic2(robot['I2'])
    params.set_b1(0.0)
    params.set_b2(0.0)
    params.set_gravity(robot['g'])


def dynamics_check(robot: dict[str, float], samples: list[list[float]]) -> list[list[float]]:
    """Drake's joint accelerations at our states (q1, q2, q1', q2', tau), for the cross-check."""
    plant = AcrobotPlant()
    context = plant.CreateDefaultContext()
    set_parameters(plant, context, robot)
    out = []
    for *state, torque in samples:
        context.SetContinuousState(to_drake(state))
        plant.get_input_port(0).FixValue(context, [torque])
        derivative = plant.EvalTimeDerivatives(context).CopyToVector()
        out.append([float(derivative[2]), float(derivative[3])])
    return out


def build(robot: dict[str, float], period: float, q_weight: float, r_weight: float
          ) -> tuple[Any, Any, Any, Any, np.ndarray]:
    """The diagram: acrobot -> LQR -> ZOH -> acrobot, state and torque logged every period."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(AcrobotPlant())
    design = plant.CreateDefaultContext()
    set_parameters(plant, design, robot)
    design.SetContinuousState(UPRIGHT)
    plant.get_input_port(0).FixValue(design, [0.0])
    controller = builder.AddSystem(LinearQuadraticRegulator(
        plant, design, q_weight * np.eye(4), r_weight * np.eye(1)))
    hold = builder.AddSystem(ZeroOrderHold(period, 1))
    builder.Connect(plant.get_output_port(0), controller.get_input_port(0))
    builder.Connect(controller.get_output_port(0), hold.get_input_port(0))
    builder.Connect(hold.get_output_port(0), plant.get_input_port(0))
    state_log = LogVectorOutput(plant.get_output_port(0), builder, period)
    torque_log = LogVectorOutput(hold.get_output_port(0), builder, period)
    diagram = builder.Build()
    gain = -np.asarray(controller.D()).ravel()
    return diagram, plant, hold, (state_log, torque_log), gain


def simulate(request: dict[str, Any], integrator: dict[str, Any]
             ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """One timed run: AdvanceTo(duration) only; returns wall s, times, our states, torques."""
    robot, period = request['robot'], request['period']
    diagram, plant, hold, (state_log, torque_log), gain = build(
        robot, period, request['q_weight'], request['r_weight'])
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    set_parameters(plant, plant_context, robot)
    x0 = to_drake(request['initial_state'])
    plant_context.SetContinuousState(x0)
    # Preset the hold with the controller's torque at t = 0. Drake samples the hold at t = 0 as
    # well (a hold fed by a constant outputs it from the first step); the preset only makes the
    # logged torque at t = 0 the applied one instead of the hold's initial zero.
    hold.GetMyMutableContextFromRoot(root).SetDiscreteState(
        [float(-gain @ (x0 - UPRIGHT))])
    chosen = simulator.get_mutable_integrator()
    if integrator.get('accuracy') is not None:
        chosen.set_target_accuracy(integrator['accuracy'])
    if integrator.get('max_step') is not None:
        chosen.set_maximum_step_size(integrator['max_step'])
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(request['duration'])
    wall = time.perf_counter() - start
    states = state_log.FindLog(root)
    torques = torque_log.FindLog(root)
    return wall, states.sample_times(), from_drake(states.data()), torques.data().ravel()


def main() -> int:
    """Read the request, run every integrator setting ``repeat`` times, report."""
    with open(sys.argv[1], encoding='utf-8') as handle:
        request = json.load(handle)
    robot = request['robot']
    start = time.perf_counter()
    _, _, _, _, gain = build(robot, request['period'], request['q_weight'], request['r_weight'])
    build_wall = time.perf_counter() - start
    report: dict[str, Any] = {
        'drake': importlib.metadata.version('drake'), 'python': sys.version.split()[0],
        'numpy': np.__version__, 'lqr_gain': gain.tolist(), 'build_wall_s': build_wall,
        'dynamics': dynamics_check(robot, request['dynamics_samples']), 'integrators': {}}
    arrays: dict[str, np.ndarray] = {}
    for name, integrator in request['integrators'].items():
        walls = []
        for _ in range(request['repeat']):
            wall, times, states, torques = simulate(request, integrator)
            walls.append(wall)
        walls.sort()
        report['integrators'][name] = {
            'settings': integrator, 'samples': len(times), 'wall_best_s': walls[0],
            'wall_median_s': walls[len(walls) // 2], 'runs': walls}
        arrays[f'{name}_t'] = times
        arrays[f'{name}_states'] = states
        arrays[f'{name}_torque'] = torques
    np.savez(sys.argv[2], **arrays)  # type: ignore[arg-type]  # numpy's stub: allow_pickle
    print(json.dumps(report))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
