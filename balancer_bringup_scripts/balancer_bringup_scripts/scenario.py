"""Scenario files: a run described as data (YAML). The format is documented in docs/scenarios.md.

A scenario names the robot (Table 1 by default), the controller with its own model and gains,
the initial state, the command profile q2d(t), the duration and control period, and what the
metrics should look at. The paper's experiments ship as files in ``scenarios/``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from balancer_bringup_scripts.fields import ScenarioError, Section, number_value, read_yaml_file
from balancer_bringup_scripts.imperfections import Imperfections, parse_imperfections
from balancer_bringup_scripts.profile import KINDS, CommandProfile, Segment
from balancer_bringup_scripts.trace import MAX_STEPS
from balancer_control.registry import controller_class
from balancer_plant.errors import BalancerError
from balancer_plant.link_faults import MAX_DELAY, LinkParameters
from balancer_plant.model import (
    PARAMETER_SETS,
    RATE_LIMITS,
    TABLE1_CONTROLLER,
    JointState,
    RobotModel,
    RobotParameters,
)


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs, validated."""

    name: str
    description: str
    duration: float
    """Simulated time (s)."""
    control_period: float
    """Controller sample period Ts (s)."""
    robot: RobotParameters
    """The true robot (the simulator's 'exact' model)."""
    controller: str
    """Registry name of the controller."""
    controller_model: RobotParameters
    """The controller's own model ('estimated' model when it differs from ``robot``)."""
    controller_params: dict[str, float]
    initial_state: JointState
    command: CommandProfile
    step_segment: int | None
    """Index of the command segment that the step metrics describe (a step), or None."""
    tracking_window: tuple[float, float] | None
    substeps: int = 1
    """Integrator steps per control period."""
    sweep: tuple[str, tuple[float, ...]] | None = None
    """A controller parameter and the values to run the scenario with, one run each (Fig. 6)."""
    source: str = ''
    extra: dict[str, Any] = field(default_factory=dict)
    imperfections: Imperfections = field(default_factory=Imperfections)
    """Sects. 7.2 i, iii-v and 7.3 (model error, 7.2 ii, is ``controller_model``)."""

    def with_overrides(self, *, controller: str | None = None, pole: float | None = None,
                       duration: float | None = None) -> Scenario:
        """A copy with command-line overrides applied and checked."""
        changed = self
        if controller is not None and controller != self.controller:
            # The file's gains belong to the file's controller: another one starts from its own
            # defaults (a pole of 7 is not a good Berkemeier-Fearing pole).
            changed = replace(changed, controller=controller,
                              controller_params=controller_class(controller).resolve_parameters({}))
        if pole is not None:
            params = dict(changed.controller_params, pole=pole)
            cls = controller_class(changed.controller)
            changed = replace(changed, controller_params=cls.resolve_parameters(params))
        if duration is not None:
            if not math.isfinite(duration) or duration <= 0:
                raise ScenarioError(f'--duration must be a positive number of seconds, '
                                    f'got {duration}')
            check_run_length(duration, self.control_period, '--duration')
            changed = replace(changed, duration=duration)
        return changed

    def sweep_variants(self) -> list[tuple[dict[str, float], Scenario]]:
        """One (label, scenario) per value of ``sweep``; just this scenario when it has none."""
        if self.sweep is None:
            return [({}, self)]
        parameter, values = self.sweep
        variants = []
        for value in values:
            if parameter == SWEEP_BIAS:
                variant = self.with_imperfections(passive_bias=math.radians(value))
            elif parameter in SWEEP_LINK:
                link = SWEEP_LINK[parameter](self.imperfections.link or LinkParameters(), value)
                variant = self.with_imperfections(link=link)
            else:
                variant = replace(self, controller_params=dict(self.controller_params,
                                                               **{parameter: value}))
            variants.append(({parameter: value}, replace(variant, sweep=None)))
        return variants

    def with_imperfections(self, *, imperfect: bool = False,
                           passive_bias: float | None = None,
                           link: LinkParameters | None = None,
                           watchdog: float | None = None) -> Scenario:
        """A copy with --imperfect (all of Sect. 7.2), --bias-deg (Sect. 7.3), --link-*,
        --watchdog applied.

        ``imperfect`` also gives the controller Table 1's estimated model unless the scenario
        already gives it a model of its own; ``passive_bias`` (rad) biases the q1 encoder;
        ``link`` replaces the link between controller and plant, ``watchdog`` (s) the plant's
        command watchdog.
        """
        changed = self
        if imperfect:
            model = self.controller_model
            changed = replace(changed, imperfections=Imperfections.sect_7_2(),
                              controller_model=TABLE1_CONTROLLER if model == self.robot
                              else model)
        if passive_bias is not None:
            changed = replace(changed, imperfections=changed.imperfections.with_passive_bias(
                passive_bias))
        if link is not None:
            changed = replace(changed, imperfections=replace(changed.imperfections, link=link))
        if watchdog is not None:
            changed = replace(changed, imperfections=replace(changed.imperfections,
                                                             watchdog=watchdog))
        return changed


UNSAFE_NAME = re.compile(r'^\.|[/\\\x00-\x1f]')
"""What a scenario name must not have: it becomes a file and folder name (out/NAME/NAME.png), so
no path separator, no control character, no leading dot ('..', hidden files)."""


def check_run_length(duration: float, period: float, where: str) -> None:
    """Refuse a run shorter than one control period or longer than MAX_STEPS periods."""
    if period > duration:
        raise ScenarioError(f'{where}: the duration ({duration:g} s) is shorter than one control '
                            f'period ({period:g} s): the run would have no step')
    steps = duration / period
    if steps > MAX_STEPS:
        raise ScenarioError(f'{where}: {duration:g} s at a control period of {period:g} s is '
                            f'{steps:.3g} steps, more than {MAX_STEPS:,}: the trace is held in '
                            f'memory (160 bytes a step); run a shorter experiment')


def shipped_scenarios() -> dict[str, Path]:
    """Name -> file of the scenarios that ship with the package."""
    folder = resources.files('balancer_bringup_scripts') / 'scenarios'
    return {Path(str(item)).stem: Path(str(item)) for item in folder.iterdir()
            if str(item).endswith('.yaml')}


def load_scenario(name_or_path: str) -> Scenario:
    """Load a shipped scenario by name, or a scenario file by path."""
    shipped = shipped_scenarios()
    path = Path(name_or_path)
    if name_or_path in shipped:
        path = shipped[name_or_path]
    elif not path.is_file():
        raise ScenarioError(f'no scenario {name_or_path!r}: not a shipped name '
                            f'({", ".join(sorted(shipped))}) and no such file')
    data = read_yaml_file(path, str(path))
    try:
        return parse_scenario(data, default_name=path.stem, source=str(path))
    except ScenarioError as error:
        raise ScenarioError(f'{path}: {error}') from None


def robot_parameters(value: Any, where: str, *, same_as: RobotParameters | None = None
                     ) -> RobotParameters:
    """A parameter set: a PARAMETER_SETS name, 'same', or a mapping over Table 1 (simulator)."""
    if value == 'same' and same_as is not None:
        return same_as
    if isinstance(value, str):
        if value in PARAMETER_SETS:
            return PARAMETER_SETS[value]
        names = ', '.join(sorted(PARAMETER_SETS) + (['same'] if same_as else []))
        raise ScenarioError(f'{where}: unknown parameter set {value!r}; known: {names}')
    if isinstance(value, dict):
        base_name = value.get('base', 'table1_simulator')
        base = robot_parameters(base_name, f'{where}.base', same_as=same_as)
        values = {k: v for k, v in value.items() if k != 'base'}
        try:
            return RobotParameters.from_mapping(values, base=base, where=where)
        except BalancerError as error:
            raise ScenarioError(str(error)) from None
    raise ScenarioError(f'{where}: expected a parameter set name or a mapping, got {value!r}')


def parse_segment(section: Section) -> Segment:
    """One command segment; exactly one of step, ramp, sine, points says its kind."""
    kinds = [kind for kind in KINDS if section.has(kind)]
    if len(kinds) != 1:
        raise ScenarioError(f'{section.where}: needs exactly one of {", ".join(KINDS)}, '
                            f'got {", ".join(kinds) or "none"}')
    kind = kinds[0]
    at = section.number('at', minimum=0.0, unit='s')
    if kind == 'step':
        segment = Segment('step', at, value=section.angle('step'))
    elif kind == 'ramp':
        segment = Segment('ramp', at, value=section.angle('ramp'),
                          duration=section.number('duration', minimum=0.0, unit='s',
                                                  exclusive_minimum=True))
    elif kind == 'sine':
        segment = Segment('sine', at, amplitude=section.angle('sine'),
                          frequency=section.number('frequency', minimum=0.0, unit='Hz',
                                                   exclusive_minimum=True),
                          duration=section.number('duration', minimum=0.0, unit='s',
                                                  exclusive_minimum=True))
    else:
        raw = section.raw('points', required=True)
        if not isinstance(raw, list) or not raw:
            raise ScenarioError(f'{section.path("points")}: expected a list of [t, angle] pairs')
        points = []
        previous = 0.0
        for i, pair in enumerate(raw):
            where = f'{section.path("points")}[{i}]'
            if not isinstance(pair, list) or len(pair) != 2:
                raise ScenarioError(f'{where}: expected [t, angle], got {pair!r}')
            t = Section({'t': pair[0]}, where).number('t', minimum=previous,
                                                      exclusive_minimum=True, unit='s')
            points.append((t, Section({'v': pair[1]}, where).angle('v')))
            previous = t
        segment = Segment('points', at, duration=points[-1][0], points=tuple(points))
    section.finish()
    return segment


def parse_command(data: Any, initial: float) -> CommandProfile:
    """The command profile: a list of segments in time order, not overlapping."""
    if data is None:
        data = []
    if not isinstance(data, list):
        raise ScenarioError(f'command: expected a list of segments, got {data!r}')
    segments: list[Segment] = []
    for i, item in enumerate(data):
        segment = parse_segment(Section(item, f'command[{i}]'))
        if segments and segment.at < segments[-1].end:
            raise ScenarioError(f'command[{i}].at: {segment.at:g} s starts before the previous '
                                f'segment ends ({segments[-1].end:g} s)')
        segments.append(segment)
    return CommandProfile(initial, segments)


def parse_scenario(data: Any, *, default_name: str = 'scenario', source: str = '') -> Scenario:
    """Validate a parsed scenario mapping; every error names its field."""
    top = Section(data, '')
    name = top.text('name', default_name)
    if not name or len(name) > 100 or UNSAFE_NAME.search(name):
        raise ScenarioError(f'name: {name!r} is not a plain file name (no / or \\, no leading '
                            f'dot, at most 100 characters): it names the output files')
    description = top.text('description', '')
    duration = top.number('duration', minimum=0.0, exclusive_minimum=True, unit='s')
    period = top.number('control_period', 0.001, minimum=0.0, exclusive_minimum=True,
                        maximum=0.1, unit='s')
    check_run_length(duration, period, 'duration')
    substeps_value = top.number('substeps', 1, minimum=1, maximum=1000)
    if substeps_value != int(substeps_value):
        raise ScenarioError(f'substeps: must be a whole number, got {substeps_value:g}')
    robot = robot_parameters(top.raw('robot', 'table1_simulator'), 'robot')

    ctrl = top.section('controller')
    controller = ctrl.text('name', 'angular_momentum')
    try:
        cls = controller_class(controller)
    except BalancerError as error:
        raise ScenarioError(f'{ctrl.path("name")}: {error}') from None
    try:
        params = cls.resolve_parameters(Section(ctrl.raw('params', {}), ctrl.path('params')).data)
    except ScenarioError:
        raise
    except BalancerError as error:
        raise ScenarioError(f'{ctrl.path("params")}: {error}') from None
    controller_model = robot_parameters(ctrl.raw('model', 'same'), ctrl.path('model'),
                                        same_as=robot)
    ctrl.finish()

    init = top.section('initial_state')
    q2 = init.angle('q2', 0.0)
    q1_raw = init.raw('q1', 'balanced')
    if q1_raw == 'balanced':
        try:
            q1 = RobotModel(robot).balanced_q1(q2)
        except BalancerError as error:
            raise ScenarioError(f'initial_state.q1: {error}') from None
    else:
        q1 = Section({'q1': q1_raw}, 'initial_state').angle('q1')
    rates = {'minimum': RATE_LIMITS.minimum, 'maximum': RATE_LIMITS.maximum,
             'unit': RATE_LIMITS.unit, 'reason': RATE_LIMITS.reason}
    state = JointState(q1, q2, init.number('q1_dot', 0.0, **rates),
                       init.number('q2_dot', 0.0, **rates))
    init.finish()

    command = parse_command(top.raw('command', []), q2)
    for i, segment in enumerate(command.segments):
        if segment.at >= duration:
            raise ScenarioError(f'command[{i}].at: {segment.at:g} s is not before the end of '
                                f'the run (duration {duration:g} s)')

    metrics = top.section('metrics')
    steps = [i for i, s in enumerate(command.segments)
             if s.kind == 'step' and s.value != command.start_value(i)]  # a real change
    step_index: int | None = steps[0] if steps else None
    if metrics.has('step'):
        raw_index = metrics.number('step', minimum=0, maximum=max(len(command.segments) - 1, 0))
        if raw_index != int(raw_index) or int(raw_index) not in steps:
            raise ScenarioError(f'metrics.step: {raw_index:g} is not the index of a step '
                                f'segment that changes the command (those are {steps})')
        step_index = int(raw_index)
    window = metrics.raw('tracking_window')
    tracking: tuple[float, float] | None = None
    if window is not None:
        if not isinstance(window, list) or len(window) != 2:
            raise ScenarioError(f'metrics.tracking_window: expected [start, end] in s, got '
                                f'{window!r}')
        start = Section({'start': window[0]}, 'metrics.tracking_window').number('start',
                                                                                 minimum=0.0)
        end = Section({'end': window[1]}, 'metrics.tracking_window').number(
            'end', minimum=start, exclusive_minimum=True)
        tracking = (start, end)
    metrics.finish()
    sweep = parse_sweep(top.section('sweep'), controller, params) if top.has('sweep') else None
    imperfections = parse_imperfections(top.raw('imperfections', {}), period)
    top.finish()
    return Scenario(name=name, description=description, duration=duration,
                    control_period=period, robot=robot, controller=controller,
                    controller_model=controller_model, controller_params=params,
                    initial_state=state, command=command, step_segment=step_index,
                    tracking_window=tracking, substeps=int(substeps_value), sweep=sweep,
                    source=source, imperfections=imperfections)


SWEEP_BIAS = 'q1_bias_deg'
"""A sweepable imperfection: the passive-encoder bias in degrees (Sect. 7.3)."""
SWEEP_LINK: dict[str, Callable[[LinkParameters, float], LinkParameters]] = {
    'link_delay_ms': lambda link, value: replace(link, delay=value * 1e-3),
    'link_loss': lambda link, value: replace(link, loss=value)}
"""Sweepable link faults: sweep name -> the link with the swept value."""
SWEEP_LIMITS = {SWEEP_BIAS: ('deg', -45.0, 45.0), 'link_delay_ms': ('ms', 0.0, 1e3 * MAX_DELAY),
                'link_loss': ('', 0.0, 1.0)}
"""Unit and range of each sweepable imperfection's values."""


def parse_sweep(section: Section, controller: str, params: dict[str, float]
                ) -> tuple[str, tuple[float, ...]]:
    """The ``sweep`` field: a controller parameter (or q1_bias_deg, link_delay_ms, link_loss)
    and a list of values."""
    cls = controller_class(controller)
    names = (*(spec.name for spec in cls.parameters), *SWEEP_LIMITS)
    parameter = section.text('parameter', choices=names)
    raw = section.raw('values', required=True)
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f'{section.path("values")}: expected a non-empty list of numbers')
    values = []
    for i, value in enumerate(raw):
        where = f'{section.path("values")}[{i}]'
        try:
            if parameter in SWEEP_LIMITS:
                unit, low, high = SWEEP_LIMITS[parameter]
                values.append(number_value(value, where, unit=unit, minimum=low, maximum=high))
                continue
            cls.resolve_parameters(dict(params, **{parameter: value}))
        except BalancerError as error:
            raise ScenarioError(f'{where}: {error}') from None
        values.append(float(value))
    section.finish()
    return parameter, tuple(values)
