"""The benchmark: sweep every study, bisect every boundary in rounds, score the results.

Each round is one set of independent runs sent to the executor at once: first every sweep level
of every (scenario, controller, study), then one bisection midpoint per unfinished boundary per
round. What a round asks depends only on the rows before it, so the results do not depend on the
number of workers.

Score (docs/robustness.md): per controller and study, the success fraction of its sweep levels
(balanced runs / valid runs, both scenarios together); overall, the mean over the scored studies
that apply to the controller.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from balancer_bringup_scripts.robustness.axes import AXES, STUDIES, Axis, Study
from balancer_bringup_scripts.robustness.execution import (
    Executor,
    ProgressBar,
    RunCache,
    batches_of,
)
from balancer_bringup_scripts.robustness.runs import Row, RunDescription, cached_scenario
from balancer_bringup_scripts.robustness.search import Bracket, SweepSide, sweep_side
from balancer_control.registry import CONTROLLERS, controller_class
from balancer_plant.errors import ParameterError

DEFAULT_SCENARIOS = ('straighten', 'crouch')
QUICK_SCENARIOS = ('straighten',)
QUICK_CONTROLLERS = ('angular_momentum', 'lqr')
QUICK_RESOLUTION_FACTOR = 10.0
"""--quick refines boundaries to 10 times each axis's resolution."""
QUICK_DURATION = 3.0
"""--quick runs 3 s of each scenario (straighten settles in about 1.2 s)."""


@dataclass(frozen=True)
class Config:
    """What to run: scenarios x controllers x studies, full or quick, with one seed."""

    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    controllers: tuple[str, ...] = tuple(CONTROLLERS)
    studies: tuple[str, ...] = tuple(STUDIES)
    quick: bool = False
    seed: int = 0

    @property
    def duration(self) -> float | None:
        """The runs' duration override: QUICK_DURATION for --quick, else the scenario's."""
        return QUICK_DURATION if self.quick else None

    def __post_init__(self) -> None:
        for name in self.controllers:
            try:
                controller_class(name)
            except ParameterError as error:
                raise ParameterError(f'--controllers: {error}') from None
        unknown = [name for name in self.studies if name not in STUDIES]
        if unknown:
            raise ParameterError(f'--axes: unknown {", ".join(unknown)}; known: '
                                 f'{", ".join(STUDIES)}')
        for name in self.scenarios:
            cached_scenario(name)

    def levels(self, axis: Axis) -> tuple[float, ...]:
        """The sweep levels of an axis."""
        return axis.quick_levels if self.quick else axis.levels

    def resolution(self, axis: Axis) -> float:
        """How narrow a boundary's bracket gets."""
        return axis.resolution * (QUICK_RESOLUTION_FACTOR if self.quick else 1.0)


@dataclass
class Cell:
    """One (scenario, controller, study): its sweep, its boundaries, its bisection runs."""

    scenario: str
    controller: str
    study: Study
    nominal: tuple[float, ...]
    sweep: dict[tuple[float, ...], RunDescription] = field(default_factory=dict)
    sides: dict[str, SweepSide] = field(default_factory=dict)
    brackets: dict[str, Bracket] = field(default_factory=dict)
    bisection_runs: int = 0


@dataclass(frozen=True)
class ScenarioResult:
    """A study's result on one scenario."""

    scenario: str
    success_fraction: float | None
    sweep_runs: int
    balanced_runs: int
    invalid_runs: int
    bisection_runs: int
    boundary: float | None
    boundary_low: float | None
    censored: tuple[str, ...]
    """The sides ('high', 'low') whose boundary is the edge of the range swept (every level out
    to it balanced, or the next one makes no robot): the true boundary is at least that far."""
    grid: tuple[tuple[float, ...], tuple[float, ...], tuple[tuple[float, ...], ...]] | None
    """For a grid study: its two level lists and success (1, 0, nan invalid) [i][j]."""


@dataclass(frozen=True)
class StudyResult:
    """A study's result for one controller, over every scenario."""

    controller: str
    study: Study
    scenarios: tuple[ScenarioResult, ...]

    @property
    def axis(self) -> Axis:
        """The study's (first) axis."""
        return AXES[self.study.axes[0]]

    @property
    def success_fraction(self) -> float | None:
        """Balanced / valid sweep runs over every scenario; None without a valid run."""
        runs = sum(s.sweep_runs for s in self.scenarios)
        return sum(s.balanced_runs for s in self.scenarios) / runs if runs else None

    @property
    def boundary(self) -> float | None:
        """The largest value tolerated in every scenario (upper side)."""
        values = [s.boundary for s in self.scenarios]
        if self.study.grid or None in values:
            return None
        return min(v for v in values if v is not None)

    @property
    def boundary_low(self) -> float | None:
        """The smallest value tolerated in every scenario (two-sided axes)."""
        if self.study.grid or not self.axis.two_sided:
            return None
        values = [s.boundary_low for s in self.scenarios]
        return None if None in values else max(v for v in values if v is not None)

    def as_dict(self) -> dict[str, object]:
        """The JSON object of this (controller, axis)."""
        return {
            'controller': self.controller, 'axis': self.study.name,
            'axes': list(self.study.axes), 'unit': None if self.study.grid else self.axis.unit,
            'boundary': self.boundary, 'boundary_low': self.boundary_low,
            'success_fraction': self.success_fraction,
            'runs': sum(s.sweep_runs + s.invalid_runs + s.bisection_runs for s in self.scenarios),
            'sweep_runs': sum(s.sweep_runs for s in self.scenarios),
            'balanced_runs': sum(s.balanced_runs for s in self.scenarios),
            'scenarios': {s.scenario: {
                'success_fraction': s.success_fraction, 'boundary': s.boundary,
                'boundary_low': s.boundary_low, 'censored': list(s.censored),
                'sweep_runs': s.sweep_runs, 'invalid_runs': s.invalid_runs,
                'bisection_runs': s.bisection_runs} for s in self.scenarios},
        }


@dataclass(frozen=True)
class Counts:
    """How many runs the benchmark needed, computed now and taken from the cache."""

    computed: int
    cached: int


class Benchmark:
    """Plans the runs of a Config, sends them through an executor with a cache, keeps the rows."""

    def __init__(self, config: Config, executor: Executor, cache: RunCache,
                 progress: ProgressBar) -> None:
        self.config, self.executor, self.cache, self.progress = config, executor, cache, progress
        self.rows: dict[str, Row] = {}
        self.computed = self.cached = 0
        self.cells = [self._cell(s, c, STUDIES[name]) for s in config.scenarios
                      for c in config.controllers for name in config.studies
                      if STUDIES[name].applies_to(c)]

    def _cell(self, scenario_name: str, controller: str, study: Study) -> Cell:
        scenario = cached_scenario(scenario_name).with_overrides(controller=controller)
        axes = [AXES[name] for name in study.axes]
        cell = Cell(scenario_name, controller, study, tuple(a.nominal(scenario) for a in axes))
        grids = [sorted({*self.config.levels(axis), nominal} if not study.grid
                        else self.config.levels(axis))
                 for axis, nominal in zip(axes, cell.nominal, strict=True)]
        for point in itertools.product(*grids):
            cell.sweep[point] = self.description(cell, point)
        return cell

    def description(self, cell: Cell, point: Sequence[float]) -> RunDescription:
        """The run of a cell at a point; values at the nominal are left out (one nominal run)."""
        values = tuple((name, float(v)) for name, v, nominal
                       in zip(cell.study.axes, point, cell.nominal, strict=True) if v != nominal)
        return RunDescription(cell.scenario, cell.controller, values, self.config.seed,
                              self.config.duration)

    def compute(self, label: str, descriptions: Sequence[RunDescription]) -> None:
        """Rows for every description: from the cache, or computed through the executor."""
        unique = {d.key(): d for d in descriptions}
        missing = [d for key, d in sorted(unique.items()) if key not in self.cache.rows]
        self.cached += len(unique) - len(missing)
        self.progress.phase(label, len(missing))
        for rows in self.executor.run(batches_of(missing, self.executor.workers)):
            self.cache.add(rows)
            self.computed += len(rows)
            self.progress.advance(len(rows))
        for key in unique:
            self.rows[key] = self.cache.rows[key]

    def balanced(self, description: RunDescription) -> bool | None:
        """The run's success; None if it was invalid (no such robot)."""
        row = self.rows[description.key()]
        return None if row['outcome'] == 'invalid' else bool(row['balanced'])

    def run(self) -> list[StudyResult]:
        """Sweep, bisect in rounds, and return one result per (controller, study)."""
        self.compute('sweep', [d for cell in self.cells for d in cell.sweep.values()])
        for cell in self.cells:
            if cell.study.grid:
                continue
            axis = AXES[cell.study.axes[0]]
            outcomes = [(point[0], self.balanced(d)) for point, d in cell.sweep.items()]
            for side in ('high', 'low') if axis.two_sided else ('high',):
                found = sweep_side(outcomes, cell.nominal[0], side == 'high',
                                   self.config.resolution(axis), axis.integer)
                cell.sides[side] = found
                if found.bracket is not None and not found.bracket.done:
                    cell.brackets[side] = found.bracket
        for round_number in itertools.count(1):
            pending = [(cell, side, bracket) for cell in self.cells
                       for side, bracket in cell.brackets.items() if not bracket.done]
            if not pending:
                break
            asked = [(cell, side, bracket, self.description(cell, (bracket.midpoint(),)))
                     for cell, side, bracket in pending]
            self.compute(f'bisection {round_number}', [d for *_, d in asked])
            for cell, side, bracket, description in asked:
                ok = self.balanced(description)
                cell.bisection_runs += 1
                cell.brackets[side] = bracket.update(bracket.midpoint(), ok is True)
        return self.results()

    def results(self) -> list[StudyResult]:
        """Every (controller, study) over the scenarios, in the config's order."""
        by_key: dict[tuple[str, str], list[ScenarioResult]] = {}
        for cell in self.cells:
            by_key.setdefault((cell.controller, cell.study.name), []).append(self._result(cell))
        return [StudyResult(c, STUDIES[s], tuple(by_key[c, s]))
                for c in self.config.controllers for s in self.config.studies
                if (c, s) in by_key]

    def _result(self, cell: Cell) -> ScenarioResult:
        outcomes = {point: self.balanced(d) for point, d in cell.sweep.items()}
        valid = [ok for ok in outcomes.values() if ok is not None]
        grid = None
        if cell.study.grid:
            first = sorted({p[0] for p in outcomes})
            second = sorted({p[1] for p in outcomes})
            grid = (tuple(first), tuple(second), tuple(
                tuple(math.nan if outcomes[a, b] is None else float(bool(outcomes[a, b]))
                      for b in second) for a in first))

        def boundary(side: str) -> float | None:
            found = cell.sides.get(side)
            if found is None:
                return None
            bracket = cell.brackets.get(side)
            return bracket.good if bracket is not None else found.boundary

        return ScenarioResult(
            scenario=cell.scenario,
            success_fraction=sum(valid) / len(valid) if valid else None,
            sweep_runs=len(valid), balanced_runs=sum(valid),
            invalid_runs=len(outcomes) - len(valid), bisection_runs=cell.bisection_runs,
            boundary=boundary('high'), boundary_low=boundary('low'),
            censored=tuple(side for side, found in cell.sides.items() if found.censored),
            grid=grid)


def overall_scores(results: Sequence[StudyResult]) -> dict[str, float | None]:
    """Per controller: the mean success fraction over its scored studies (module docstring)."""
    scores: dict[str, list[float]] = {}
    for result in results:
        fraction = result.success_fraction
        scores.setdefault(result.controller, [])
        if result.study.scored and fraction is not None:
            scores[result.controller].append(fraction)
    return {c: sum(v) / len(v) if v else None for c, v in scores.items()}

