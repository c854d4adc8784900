"""The compiled engine of the offline simulator gives the Python loop's trace, bit for bit.

Every shipped scenario (with the paper's controller and one other, each in turn), every
registered controller (through the track's ramp, and perfect and with every imperfection:
--imperfect, --bias-deg, the link faults, the noise and torque imperfections), and falls at the
same sample. The quantised encoders make any rounding difference visible, so equal means equal.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from balancer_bringup_scripts import fast_sim
from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.imperfections import Imperfections
from balancer_bringup_scripts.profile import CommandProfile, Segment
from balancer_bringup_scripts.scenario import Scenario, load_scenario, shipped_scenarios
from balancer_bringup_scripts.sim import SimulationRun, simulate
from balancer_bringup_scripts.trace import SERIES, Trace
from balancer_control.controllers.base import Controller, Reference
from balancer_control.controllers.grizzle import ControllerSingularityError
from balancer_control.registry import CONTROLLERS
from balancer_plant import jit
from balancer_plant.errors import BalancerError, ParameterError, TargetError
from balancer_plant.link_faults import LinkParameters
from balancer_plant.model import JointState
from balancer_plant.noise import MeasurementNoise, TorqueNoise

needs_numba = pytest.mark.skipif(not jit.numba_available(), reason='numba is not installed')

SCENARIOS = sorted(shipped_scenarios())
PERFECT_SECONDS = 4.0
"""Perfect runs are cut to this (the compiled engine is fast, the Python one sets the pace)."""
IMPERFECT_SECONDS = 1.5
"""Imperfect runs are cut to this: past the first steps, the same loop again."""


def scenario(name: str, controller: str = 'angular_momentum', duration: float | None = None
             ) -> Scenario:
    """A shipped scenario with another controller (its defaults) and duration."""
    return load_scenario(name).with_overrides(controller=controller, duration=duration)


def assert_same_trace(python: Trace, compiled: Trace) -> None:
    """Every column equal bit for bit, and the same fall."""
    for name, _, _ in SERIES:
        np.testing.assert_array_equal(getattr(compiled, name), getattr(python, name),
                                      err_msg=name)
    assert (compiled.fall_time, compiled.fall_reason) == (python.fall_time, python.fall_reason)


def assert_engines_agree(run: Scenario) -> Trace:
    """Both engines on ``run``; the same trace, or the same error."""
    outcomes: list[Trace | str] = []
    for engine in ('python', 'compiled'):
        try:
            outcomes.append(simulate(run, engine=engine))
        except BalancerError as error:  # the compiled engine must raise the same
            outcomes.append(f'{type(error).__name__}: {error}')
    python, compiled = outcomes
    if isinstance(python, str) or isinstance(compiled, str):
        assert compiled == python
        return Trace.allocate(0)
    assert_same_trace(python, compiled)
    return python


def with_sweep(run: Scenario) -> Scenario:
    """A sweep scenario's middle variant (the sweeps run each variant through simulate)."""
    variants = run.sweep_variants()
    return variants[len(variants) // 2][1] if variants else run


def scenario_controller_pairs() -> list[tuple[str, str]]:
    """Every shipped scenario with the paper's controller and with one other (the others in
    turn, so each meets several scenarios), and the track (its ramp retargets every sample)
    with every controller. Each controller's compiled law is the same code in every scenario;
    test_imperfect_and_biased and the link, noise and torque tests below run every controller
    with every imperfection, so the full cross product would add run time, not coverage."""
    others = [c for c in sorted(CONTROLLERS) if c != 'angular_momentum']
    pairs = []
    for index, name in enumerate(SCENARIOS):
        extra = sorted(CONTROLLERS) if name == 'track' else [others[index % len(others)]]
        pairs += [(name, c) for c in dict.fromkeys(['angular_momentum', *extra])]
    return pairs


@needs_numba
@pytest.mark.parametrize(('name', 'controller'), scenario_controller_pairs())
def test_every_scenario_and_controller(name: str, controller: str) -> None:
    """The shipped scenario as it is (perfect or imperfect), cut short, with the controller."""
    run = scenario(name, controller)
    seconds = PERFECT_SECONDS if run.imperfections.perfect else IMPERFECT_SECONDS
    if name.startswith('track'):
        seconds = 10.3  # into the ramp (retargeted every sample)
    assert_engines_agree(with_sweep(run.with_overrides(duration=min(seconds, run.duration))))


@needs_numba
@pytest.mark.parametrize('controller', sorted(CONTROLLERS))
@pytest.mark.parametrize(('imperfect', 'bias_deg'), [(True, None), (False, 1.0), (True, -2.0)])
def test_imperfect_and_biased(controller: str, imperfect: bool, bias_deg: float | None) -> None:
    """--imperfect and --bias-deg on the straightening and the crouch."""
    for name in ('straighten', 'crouch'):
        run = scenario(name, controller, duration=IMPERFECT_SECONDS).with_imperfections(
            imperfect=imperfect,
            passive_bias=None if bias_deg is None else math.radians(bias_deg))
        assert_engines_agree(run)


@needs_numba
def test_the_track_scenario_whole_with_imperfections() -> None:
    """Steps, the ramp and the sine (retargeted every sample), every imperfection of 7.2."""
    assert_engines_agree(scenario('track_imperfect', 'angular_momentum_integral'))


@needs_numba
@pytest.mark.parametrize('controller', sorted(CONTROLLERS))
def test_link_faults_and_the_watchdog(controller: str) -> None:
    """Delay, seeded loss and the watchdog's safe state, behind the torque source and the
    servo; at 90 % loss the watchdog trips."""
    base = scenario('straighten', controller, duration=2.0)
    for link, imperfect in ((LinkParameters(delay=0.012, loss=0.3, seed=4), False),
                            (LinkParameters(delay=0.0, loss=0.9, seed=1), False),
                            (LinkParameters(delay=0.003, loss=0.5, seed=2), True)):
        run = base.with_imperfections(imperfect=imperfect, link=link)
        trace = assert_engines_agree(run)
        if link.loss == 0.9 and len(trace.t):
            assert trace.safe_state.max() == 1.0


def noisy(run: Scenario, **changes: Any) -> Scenario:
    """The scenario with its imperfections changed."""
    return replace(run, imperfections=replace(run.imperfections, **changes))


@needs_numba
@pytest.mark.parametrize('controller', sorted(CONTROLLERS))
def test_noise_torque_response_and_torque_noise(controller: str) -> None:
    base = scenario('straighten', controller, duration=2.0)
    noise = MeasurementNoise(q1=2e-4, q2=1e-4, q1_dot=0.01, q2_dot=0.02, seed=3)
    for run in (noisy(base, noise=noise, torque_noise=TorqueNoise(0.05, seed=9),
                      torque_response=0.3, delay=True),
                noisy(base.with_imperfections(imperfect=True), noise=noise)):
        assert_engines_agree(run)


@needs_numba
def test_a_model_error_in_every_parameter_runs_compiled() -> None:
    """The robustness benchmark's hook: the true robot differs, the controller keeps its model."""
    base = scenario('straighten', 'angular_momentum_integral', duration=3.0)
    robot = replace(base.robot, m1=base.robot.m1 * 1.02, lc2=base.robot.lc2 * 0.99,
                    I2=base.robot.I2 * 1.05, g=base.robot.g * 1.01)
    run = replace(base, robot=robot)
    assert run.controller_model == base.robot
    trace = assert_engines_agree(run)
    assert not trace.fell


@needs_numba
def test_a_fall_stops_both_at_the_same_sample() -> None:
    """The LQR, designed about the crouch, loses the robot when crouching from upright."""
    run = scenario('crouch', 'lqr')
    python = simulate(run, engine='python')
    assert python.fell
    assert_same_trace(python, simulate(run, engine='compiled'))


@needs_numba
def test_a_singular_grizzle_law_raises_the_same_error() -> None:
    run = scenario('crouch', 'grizzle', duration=3.0).with_overrides(pole=7.0)
    run = replace(run, controller_params={**run.controller_params, 'k_gain': 60.0})
    with pytest.raises(ControllerSingularityError) as python:
        simulate(run, engine='python')
    with pytest.raises(ControllerSingularityError) as compiled:
        simulate(run, engine='compiled')
    assert str(compiled.value) == str(python.value)


@needs_numba
def test_a_target_refused_at_the_start_raises_the_same_error() -> None:
    """The 2012 law refuses q2d = 2.5 (a link pointing down) at t = 0: before the compiled loop
    has a law row, both engines raise the retargeting's error, not a missing reference."""
    run = scenario('straighten', 'angular_momentum_2012', duration=0.5)
    run = replace(run, command=CommandProfile(2.5, [Segment('step', 0.0, 2.5)]),
                  step_segment=None)
    with pytest.raises(TargetError) as python:
        simulate(run, engine='python')
    with pytest.raises(TargetError) as compiled:
        simulate(run, engine='compiled')
    assert str(compiled.value) == str(python.value)
    assert str(python.value).startswith('t = 0.000 s:')


@needs_numba
@pytest.mark.parametrize('controller', ['angular_momentum', 'angular_momentum_integral'])
def test_the_controller_reports_its_last_step_after_a_compiled_run(controller: str) -> None:
    reports = {}
    for engine in ('python', 'compiled'):
        run = SimulationRun(scenario('straighten', controller, duration=1.0)
                            .with_imperfections(imperfect=True), None)
        run.run(engine)
        reports[engine] = run.control.controller.report()
    assert reports['compiled'] == reports['python']
    assert set(reports['compiled']) >= {'L', 'X', 'torque', 'kp'}


@needs_numba
def test_progress_is_reported_up_to_one() -> None:
    calls: list[float] = []
    simulate(scenario('straighten', duration=2.0), engine='compiled', progress=calls.append)
    assert calls == sorted(calls)
    assert len(calls) >= 10
    assert calls[-1] == 1.0


def test_the_loop_in_python_is_the_same_function(monkeypatch: pytest.MonkeyPatch) -> None:
    """run_loop is plain Python too: run uncompiled (no numba needed), it gives the Python
    engine's trace, every imperfection on."""
    run = noisy(scenario('straighten', 'angular_momentum_integral', duration=0.15)
                .with_imperfections(imperfect=True, passive_bias=0.01,
                                    link=LinkParameters(delay=0.002, loss=0.2, seed=1)),
                noise=MeasurementNoise(q1=1e-4, q2_dot=0.01, seed=2))
    python = simulate(run, engine='python')
    monkeypatch.setattr(fast_sim, 'compiled_loop', lambda: fast_sim.run_loop)
    assert_same_trace(python, SimulationRun(run, None).run('compiled'))


def test_the_span_plan_cuts_at_each_segment() -> None:
    run = load_scenario('track')
    samples = round(run.duration / run.control_period) + 1
    spans = fast_sim.plan_spans(run.command, run.control_period, samples)
    assert spans[0].start == 0
    assert spans[-1].stop == samples
    assert all(a.stop == b.start for a, b in itertools.pairwise(spans))
    assert any(not s.constant for s in spans)
    for span in (s for s in spans if s.constant):
        t = span.start * run.control_period
        assert run.command(t) == run.command((span.stop - 1) * run.control_period)
        if span.start > 0:
            assert run.command((span.start - 1) * run.control_period) != run.command(t)


def test_first_sample_at_matches_the_loops_sample_times() -> None:
    for t in (0.0, 0.0005, 0.001, 0.3, 1.7, 2.9999999):
        k = fast_sim.first_sample_at(t, 0.001)
        assert k * 0.001 >= t
        assert k == 0 or (k - 1) * 0.001 < t
    assert fast_sim.first_sample_at(0.3, 0.001) == math.ceil(0.3 / 0.001 - 1e-9)


class HipPd(Controller):
    """A plain-Python controller (as in the README): it has no compiled law."""

    name = 'hip_pd_test'
    summary = 'test'

    def _retarget(self, reference: Reference) -> None:
        pass

    def torque(self, state: JointState) -> float:
        return 0.0

    def report(self) -> dict[str, float]:
        return {}


def test_engine_choice(monkeypatch: pytest.MonkeyPatch) -> None:
    perfect = load_scenario('straighten')
    imperfect = perfect.with_imperfections(imperfect=True)
    assert fast_sim.choose_engine(perfect, 'python') == 'python'
    expected = 'compiled' if jit.numba_available() else 'python'
    for controller in CONTROLLERS:
        for run in (perfect, imperfect):
            assert fast_sim.choose_engine(run.with_overrides(controller=controller),
                                          'auto') == expected
    monkeypatch.setitem(CONTROLLERS, HipPd.name, HipPd)
    plain = perfect.with_overrides(controller=HipPd.name)
    assert fast_sim.choose_engine(plain, 'auto') == 'python'
    with pytest.raises(ParameterError, match='no compiled law'):
        fast_sim.choose_engine(plain, 'compiled')
    with pytest.raises(ParameterError, match='engine must be one of'):
        fast_sim.choose_engine(perfect, 'fast')


def test_without_numba_the_python_engine_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(jit, 'numba_available', lambda: False)
    monkeypatch.setattr(fast_sim, 'numba_available', lambda: False)
    run = scenario('straighten', duration=0.1)
    assert fast_sim.choose_engine(run, 'auto') == 'python'
    with pytest.raises(ParameterError, match='needs numba'):
        fast_sim.choose_engine(run, 'compiled')
    assert len(simulate(run).t) == 101


def test_without_numba_maybe_njit_returns_the_function(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(jit, 'numba_available', lambda: False)

    def double(x: float) -> float:
        return 2.0 * x

    assert jit.maybe_njit(double) is double


def test_the_cache_key_covers_the_maths_files() -> None:
    """Editing an equation must recompile: the digest hashes every jitable function's file,
    and the generated wrapper's folder carries the digest."""
    files = {fn.__module__ for fn in jit.JITABLE}
    assert {'balancer_plant.dynamics', 'balancer_control.controllers.angular_momentum',
            'balancer_control.controllers.grizzle', 'balancer_control.observer',
            'balancer_plant.encoders', 'balancer_plant.motor', 'balancer_plant.actuated_plant',
            'balancer_plant.link_faults', 'balancer_plant.watchdog',
            'balancer_control.actuator_path', 'balancer_plant.plant_stage',
            'balancer_control.controllers.laws'} <= files
    digest = jit.source_digest(fast_sim.run_loop)
    assert len(digest) == 64
    assert digest[:24] in str(jit.wrapper_path(fast_sim.run_loop, digest))


EDITABLE = '''
from balancer_plant.jit import jitable, maybe_njit


@jitable
def value() -> float:
    return {value}


def loop(n: int) -> float:
    total = 0.0
    for _ in range(n):
        total += value()
    return total


print(maybe_njit(loop)(2))
'''


@needs_numba
def test_an_edited_source_is_not_served_from_a_stale_cache(tmp_path: Path) -> None:
    """Two fresh processes share a cache folder; between them a jitable function's file (not
    the loop's own) changes: the second must compile the new equation."""
    env = {**os.environ, jit.CACHE_ENV: str(tmp_path / 'cache'),
           'PYTHONPATH': str(tmp_path)}
    outputs = []
    for value in ('1.0', '2.5', '2.5'):
        (tmp_path / 'editable_maths.py').write_text(textwrap.dedent(EDITABLE).format(
            value=value))
        result = subprocess.run([sys.executable, '-c', 'import editable_maths'], env=env,
                                capture_output=True, text=True, timeout=120, check=False)
        assert result.returncode == 0, result.stderr
        outputs.append(result.stdout.strip())
    assert outputs == ['2.0', '5.0', '5.0']
    assert len(list((tmp_path / 'cache').glob('loop-*/__pycache__/*.nbi'))) == 2


def test_noise_draws_are_the_stages_draws() -> None:
    """Drawing a run's noise at once gives the numbers the stages draw one period at a time."""
    noise = MeasurementNoise(q1=0.1, q2=0.2, q1_dot=0.3, q2_dot=0.4, seed=7)
    rng = noise.generator()
    rows = np.array([rng.standard_normal(4) * noise.sigmas for _ in range(50)])
    np.testing.assert_array_equal(noise.draws(50), rows)
    torque = TorqueNoise(sigma=0.5, seed=7)
    rng = torque.generator()
    np.testing.assert_array_equal(torque.draws(50),
                                  [rng.standard_normal() * 0.5 for _ in range(50)])


def test_torque_imperfections_refuse_the_servo() -> None:
    with pytest.raises(ScenarioError, match='torque_response'):
        Imperfections.sect_7_2().__class__(actuator=Imperfections.sect_7_2().actuator,
                                           torque_response=0.5)
    with pytest.raises(ScenarioError, match='torque_noise'):
        replace(Imperfections.sect_7_2(), torque_noise=TorqueNoise(0.1))
