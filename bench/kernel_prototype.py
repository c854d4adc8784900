"""A prototype, not the library: the perfect straightening as one loop, to size a compiled kernel.

The loop of sim.py for the perfect case (Sect. 7.1) with the angular-momentum controller (eq 12)
written out in scalars: RK4 with the torque held over each 1 ms period, the controller sampled
every period, the state stored every period. Gains come from the library
(:func:`balancer_control.gains.pole_placement_gains`), and the result is checked against the
library's own objects (TorquePlant + AngularMomentumController) run the same way.

Run: ``python -P bench/kernel_prototype.py`` (pure Python), and in a venv that has numba the same
function is also compiled with ``numba.njit`` and timed. Needs only numpy, balancer_plant and
balancer_control on the path. See docs/performance.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from balancer_control.controllers.angular_momentum import AngularMomentumController
from balancer_control.controllers.base import Reference
from balancer_control.gains import balance_coefficients, pole_placement_gains
from balancer_plant.model import TABLE1_SIMULATOR, JointState, RobotModel
from balancer_plant.plant import TorquePlant

DURATION = 10.0
PERIOD = 0.001
Q2_START = -0.5 * math.pi


def kernel(k: np.ndarray, gains: np.ndarray, x0: np.ndarray, periods: int, dt: float,
           out: np.ndarray) -> None:
    """Scalar loop: eq (12) torque at each sample, one RK4 step with it held, store the state."""
    c, c1, c2, c3, c4, c5, g, hip = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]
    kp, kd, kdd, ks, q2d = gains[0], gains[1], gains[2], gains[3], gains[4]
    q1, q2, w1, w2 = x0[0], x0[1], x0[2], x0[3]
    cg = c * g
    h22 = c2 + hip
    for n in range(periods + 1):
        out[n, 0], out[n, 1], out[n, 2], out[n, 3] = q1, q2, w1, w2
        cos2 = math.cos(q2)
        s1, s12 = math.sin(q1), math.sin(q1 + q2)
        cos1, cos12 = math.cos(q1), math.cos(q1 + q2)
        big_l = (c1 + c2 + 2.0 * c3 * cos2) * w1 + (c2 + c3 * cos2) * w2
        x = (c4 * cos1 + c5 * cos12) / c
        x_dot = -(c4 * s1 * w1 + c5 * s12 * (w1 + w2)) / c
        tau = (kdd * (-cg * x_dot) + kd * (-cg * x) + kp * big_l + ks * (q2d - q2)
               + c5 * g * cos12)
        if n == periods:
            break
        # RK4 over [t_n, t_n + dt) with tau held; f = (w1, w2, a1, a2).
        y = (q1, q2, w1, w2)
        acc = [0.0, 0.0, 0.0, 0.0]
        state = y
        for stage in range(4):
            p1, p2, v1, v2 = state
            cc2, ss2 = math.cos(p2), math.sin(p2)
            h11 = c1 + c2 + 2.0 * c3 * cc2
            h12 = c2 + c3 * cc2
            g12 = c5 * g * math.cos(p1 + p2)
            r1 = c3 * ss2 * (2.0 * v1 * v2 + v2 * v2) - c4 * g * math.cos(p1) - g12
            r2 = tau - c3 * ss2 * v1 * v1 - g12
            det = h11 * h22 - h12 * h12
            a1 = (h22 * r1 - h12 * r2) / det
            a2 = (h11 * r2 - h12 * r1) / det
            weight = 1.0 if stage in (0, 3) else 2.0
            acc[0] += weight * v1
            acc[1] += weight * v2
            acc[2] += weight * a1
            acc[3] += weight * a2
            h = 0.5 * dt if stage < 2 else dt
            state = (y[0] + h * v1, y[1] + h * v2, y[2] + h * a1, y[3] + h * a2)
        q1 += dt / 6.0 * acc[0]
        q2 += dt / 6.0 * acc[1]
        w1 += dt / 6.0 * acc[2]
        w2 += dt / 6.0 * acc[3]


def library_run(model: RobotModel, x0: JointState, periods: int) -> np.ndarray:
    """The same run with the library's plant and controller objects (sim.py's perfect loop)."""
    controller = AngularMomentumController(model)
    controller.set_reference(Reference(0.0))
    plant = TorquePlant(model, x0)
    out = np.empty((periods + 1, 4))
    for n in range(periods + 1):
        out[n] = plant.state
        tau = controller.torque(plant.state)
        if n < periods:
            plant.advance(tau, PERIOD)
    return out


def best_of(work: Callable[[], Any], repeat: int = 5) -> float:
    """Best wall seconds of ``repeat`` runs."""
    runs = []
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        runs.append(time.perf_counter() - start)
    return min(runs)


def main() -> int:
    """Time the library loop, the scalar loop, and (if numba is there) the compiled loop."""
    model = RobotModel(TABLE1_SIMULATOR)
    k = model.k
    constants = np.array([k.c, k.c1, k.c2, k.c3, k.c4, k.c5, k.g, k.hip_inertia])
    q2d = 0.0
    gain = pole_placement_gains(balance_coefficients(model, q2d), 7.0)
    gains = np.array([gain.kp, gain.kd, gain.kdd, gain.ks, q2d])
    x0 = JointState(model.balanced_q1(Q2_START), Q2_START, 0.0, 0.0)
    periods = round(DURATION / PERIOD)
    out = np.empty((periods + 1, 4))
    reference = library_run(model, x0, periods)
    rows = [('library objects (as sim.py)', best_of(lambda: library_run(model, x0, periods)))]
    rows.append(('scalar loop, CPython', best_of(
        lambda: kernel(constants, gains, np.array(x0), periods, PERIOD, out))))
    difference = float(np.max(np.abs(out - reference)))
    try:
        import numba  # noqa: PLC0415 - optional: only in a venv that has it
    except ImportError:
        numba = None
    if numba is not None:
        compiled = numba.njit(cache=False)(kernel)
        start = time.perf_counter()
        compiled(constants, gains, np.array(x0), periods, PERIOD, out)
        compile_s = time.perf_counter() - start
        print(f'numba {numba.__version__}: first call (compile) {compile_s:.2f} s')
        rows.append(('scalar loop, numba.njit', best_of(
            lambda: compiled(constants, gains, np.array(x0), periods, PERIOD, out))))
        difference = max(difference, float(np.max(np.abs(out - reference))))
    for name, wall in rows:
        print(f'{name:30s} {wall * 1e3:9.3f} ms  {DURATION / wall:9.0f}x real time  '
              f'{wall / periods * 1e6:7.3f} us/period')
    print(f'max |state difference| to the library loop: {difference:.2e}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
