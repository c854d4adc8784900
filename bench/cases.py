"""The runs the benchmarks time: the straightening scenario (Fig. 3), perfect or imperfect.

One place builds every variant (controller, imperfections, duration, integration steps) so that
all sections time the same work, and compares two runs by their largest angle difference.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from balancer_bringup_scripts.scenario import Scenario, load_scenario
from balancer_bringup_scripts.trace import Trace

BASE_SCENARIO = 'straighten'
"""Fig. 3: balanced crouched (q2 = -90 deg), commanded upright at t = 0, 1 kHz controller."""


def straighten(*, controller: str = 'angular_momentum', imperfect: bool = False,
               duration: float = 10.0) -> Scenario:
    """The straightening run for a controller (its own default gains), perfect or Sect. 7.2."""
    scenario = load_scenario(BASE_SCENARIO).with_overrides(controller=controller,
                                                           duration=duration)
    return scenario.with_imperfections(imperfect=imperfect)


def with_plant_substeps(scenario: Scenario, factor: int) -> Scenario:
    """The same run integrated ``factor`` times finer (RK4 substeps, or the servo's substeps)."""
    actuator = scenario.imperfections.actuator
    if actuator is None:
        return replace(scenario, substeps=scenario.substeps * factor)
    finer = replace(actuator, substeps=actuator.substeps * factor)
    return replace(scenario, imperfections=replace(scenario.imperfections, actuator=finer))


def with_exact_encoders(scenario: Scenario) -> Scenario:
    """The same run with unquantised encoders (a count flip makes step comparisons chaotic)."""
    encoders = scenario.imperfections.encoders
    if encoders is None:
        return scenario
    exact = tuple(replace(e, counts_per_rev=None) for e in encoders)
    return replace(scenario, imperfections=replace(scenario.imperfections,
                                                   encoders=(exact[0], exact[1])))


def max_angle_difference_deg(q_a: np.ndarray, q_b: np.ndarray) -> float:
    """Largest |difference| (deg) over rows and both joints of two (n, 2) angle arrays."""
    rows = min(len(q_a), len(q_b))
    if rows == 0:
        return math.nan
    return float(np.degrees(np.max(np.abs(q_a[:rows] - q_b[:rows]))))


def trace_angles(trace: Trace) -> np.ndarray:
    """The true q1, q2 of a trace as an (n, 2) array (rad)."""
    return np.column_stack([trace.q1, trace.q2])
