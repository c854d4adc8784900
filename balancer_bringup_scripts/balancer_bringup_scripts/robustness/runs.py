"""One robustness run: a frozen description in, its outcome and metrics out, as a pure function.

The description names everything the run depends on (scenario, controller, axis values, seed,
duration), so the same description gives the same row on any worker of any cluster, and it is
the cache's key. :func:`execute_batch` runs many in one Dask task (per-task overhead matters at
thousands of runs of a few ms each with the compiled engine).
"""

from __future__ import annotations

import functools
import json
import os
import socket
import time
from dataclasses import asdict, dataclass, replace
from typing import Any

from balancer_bringup_scripts.imperfections import Imperfections
from balancer_bringup_scripts.metrics import compute_metrics
from balancer_bringup_scripts.robustness.axes import AXES, is_balanced
from balancer_bringup_scripts.scenario import Scenario, load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_control.balance_range import check_target
from balancer_control.registry import make_controller
from balancer_plant.errors import BalancerError, TargetError
from balancer_plant.jit import numba_available
from balancer_plant.model import RobotModel

DESCRIPTION_VERSION = 1
"""Part of every cache key: bump it when a change of the code changes what a description gives."""

Row = dict[str, Any]

OUTCOMES = ('balanced', 'off_target', 'fell', 'refused', 'controller_error', 'invalid')
"""What a run can end as; only 'balanced' is a success, 'invalid' (no such robot) is not counted."""

RUN_ONLY_COLUMNS = ('worker', 'run_seconds')
"""Row columns that say where and how fast a run went, not what it gave (not compared)."""


@dataclass(frozen=True)
class RunDescription:
    """Everything one run depends on; its :meth:`key` is the cache key."""

    scenario: str
    """A shipped scenario name or a scenario file path (read on the worker)."""
    controller: str
    values: tuple[tuple[str, float], ...]
    """(axis name, value) pairs, applied in this order to the scenario."""
    seed: int = 0
    """Seed of every random draw of the run (the command loss): per run, never per worker."""
    duration: float | None = None
    """Override of the scenario's duration (s), None: the file's."""

    def key(self) -> str:
        """The description as canonical JSON: equal descriptions, equal keys."""
        data = asdict(self)
        data['values'] = [[name, value] for name, value in self.values]
        data['version'] = DESCRIPTION_VERSION
        return json.dumps(data, sort_keys=True, separators=(',', ':'))

    def value(self, axis: str) -> float:
        """The value of ``axis`` in this run (KeyError if it has none)."""
        return dict(self.values)[axis]


@functools.lru_cache(maxsize=64)
def cached_scenario(name: str) -> Scenario:
    """A scenario loaded once per worker process."""
    return load_scenario(name)


@functools.cache
def warm_up() -> None:
    """Load the compiled kernel once per process, so engine='auto' picks it for short runs."""
    if numba_available():
        simulate(load_scenario('straighten').with_overrides(duration=0.01), engine='compiled')


def seeded(imperfections: Imperfections, seed: int) -> Imperfections:
    """The imperfections with every noise drawn from the run's ``seed`` (measurement noise with
    it, torque noise with the next one, so the two are not the same numbers)."""
    noise, torque = imperfections.noise, imperfections.torque_noise
    return replace(imperfections,
                   noise=None if noise is None else replace(noise, seed=seed),
                   torque_noise=None if torque is None else replace(torque, seed=seed + 1))


def variant(description: RunDescription) -> Scenario:
    """The scenario variant the description means (ParameterError if it makes no robot)."""
    scenario = cached_scenario(description.scenario).with_overrides(
        controller=description.controller, duration=description.duration)
    for name, value in description.values:
        scenario = AXES[name].apply(scenario, value)
    link = scenario.imperfections.link
    if link is not None and link.seed != description.seed:
        scenario = scenario.with_imperfections(link=replace(link, seed=description.seed))
    scenario = replace(scenario, imperfections=seeded(scenario.imperfections, description.seed))
    RobotModel(scenario.robot).balanced_q1(scenario.initial_state.q2)  # a robot that can stand
    return scenario


def execute_run(description: RunDescription) -> Row:
    """Run one description: its outcome ('balanced', ...; OUTCOMES), metrics and a reason."""
    started = time.perf_counter()
    row: Row = {'key': description.key(), 'scenario': description.scenario,
                'controller': description.controller, 'seed': description.seed,
                'duration': description.duration,
                'values': ';'.join(f'{name}={value:g}' for name, value in description.values),
                **dict(description.values)}
    try:
        scenario = variant(description)
    except BalancerError as error:
        return _finish(row, 'invalid', str(error), None, started)
    try:
        check_target(make_controller(scenario.controller, RobotModel(scenario.controller_model),
                                     scenario.controller_params),
                     scenario.command(scenario.duration).q2)
        trace = simulate(scenario, engine='auto')
    except TargetError as error:
        return _finish(row, 'refused', str(error), None, started)
    except BalancerError as error:  # e.g. a law at its singularity (Grizzle's decoupling term)
        return _finish(row, 'controller_error', str(error), None, started)
    metrics = compute_metrics(trace)
    outcome = ('balanced' if is_balanced(metrics) else 'fell' if metrics.fell
               else 'off_target')
    return _finish(row, outcome, trace.fall_reason or '', metrics.as_dict(), started)


def _finish(row: Row, outcome: str, reason: str, metrics: dict[str, Any] | None,
            started: float) -> Row:
    row.update(outcome=outcome, balanced=outcome == 'balanced', reason=reason, **(metrics or {}))
    row['worker'] = f'{socket.gethostname()}:{os.getpid()}'
    row['run_seconds'] = round(time.perf_counter() - started, 6)
    return row


def execute_batch(descriptions: list[RunDescription]) -> list[Row]:
    """Run many descriptions in one task (the unit of work sent to a Dask worker)."""
    warm_up()
    return [execute_run(description) for description in descriptions]
