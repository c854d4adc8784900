"""Where the chosen controller can balance: the check of a setpoint or trajectory on arrival.

A hip target q2d is in a controller's balance range when

1. the controller can be retargeted to it (:meth:`Controller.set_reference` does not raise
   TargetError): its gain design exists there. For every law built on eq (14) that excludes a
   neutral balance (gamma2 = 0) and an uncontrollable one (K = 0, Appendix II); the 2012 law also
   needs both links pointing upward (Sect. 3.1); the linear laws need a controllable
   linearisation whose designed gain stabilises A - B K; and
2. the closed loop of the controller on its own model, linearised at the balanced configuration
   of q2d, is asymptotically stable: every eigenvalue of
   :func:`balancer_control.analysis.closed_loop_jacobian` has a negative real part. A controller
   whose gain design already guarantees this wherever it succeeds says so with
   ``stable_by_design`` (all shipped ones: their poles are placed, docs/comparison.md), and the
   numerical Jacobian is then not computed; a new controller gets the check without writing it.

The range is local: it says nothing of the region of attraction, i.e. whether the motion from
the present state to the target stays balanceable (docs/comparison.md: the linear laws fall on
the crouching step although the crouched target is in their range). Pure Python, no rclpy: the
controller node calls it when a setpoint or trajectory arrives, not at every step.
"""

from __future__ import annotations

import math

import numpy as np

from balancer_control.analysis import closed_loop_poles
from balancer_control.controllers.base import Controller, Reference
from balancer_control.reference_schedule import Entry, Setpoint
from balancer_plant.errors import TargetError

RESOLUTION = 0.01
"""Spacing (rad) of the targets checked across the range of q2d a trajectory sweeps."""


def check_target(controller: Controller, q2d: float) -> None:
    """TargetError naming the reason unless ``controller`` can balance at q2d (module docstring).

    Retargets ``controller``: pass a scratch instance, not the one running.
    """
    reference = Reference(q2d)
    controller.set_reference(reference)
    if controller.stable_by_design:
        return
    poles = closed_loop_poles(controller.model, controller, reference)
    if not np.all(poles.real < 0.0):
        raise TargetError(f'{controller.name}: q2d = {q2d:.6g} rad: its closed loop linearised '
                          f'there is not stable (eigenvalues {np.round(poles, 3)})')


def entry_targets(entry: Entry) -> list[float]:
    """The targets to check for a schedule entry: a setpoint's q2d; for a trajectory, both ends
    of the range of q2d it sweeps and every multiple of RESOLUTION between them."""
    if isinstance(entry, Setpoint):
        return [entry.q2]
    low, high = entry.swept_range()
    inner = np.arange(math.floor(low / RESOLUTION) + 1, math.ceil(high / RESOLUTION)) * RESOLUTION
    return [low, *(float(q) for q in inner), high] if high > low else [low]


def check_entry(controller: Controller, entry: Entry) -> None:
    """TargetError unless ``controller`` can balance every target of ``entry`` (a scratch one)."""
    targets = entry_targets(entry)
    for q2d in targets:
        try:
            check_target(controller, q2d)
        except TargetError as error:
            if isinstance(entry, Setpoint):
                raise TargetError(f'{controller.name} cannot balance at this setpoint: '
                                  f'{error}') from None
            raise TargetError(f'the trajectory sweeps q2d over [{targets[0]:.6g}, '
                              f'{targets[-1]:.6g}] rad, and {controller.name} cannot balance at '
                              f'{q2d:.6g} rad: {error}') from None
