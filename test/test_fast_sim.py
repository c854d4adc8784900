"""The compiled fast path of the offline simulator gives the Python loop's trace, bit for bit."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from balancer_bringup_scripts import fast_sim
from balancer_bringup_scripts.scenario import Scenario, load_scenario
from balancer_bringup_scripts.sim import SimulationRun, simulate
from balancer_bringup_scripts.trace import SERIES, Trace
from balancer_plant import jit
from balancer_plant.errors import ParameterError

needs_numba = pytest.mark.skipif(not jit.numba_available(), reason='numba is not installed')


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


@needs_numba
@pytest.mark.parametrize(('name', 'controller'), [
    ('straighten', 'angular_momentum'),
    ('crouch', 'angular_momentum'),
    ('straighten', 'lqr'),
    ('straighten', 'angular_momentum_2012'),
    ('straighten', 'berkemeier_fearing'),
])
def test_compiled_equals_python(name: str, controller: str) -> None:
    run = scenario(name, controller, duration=3.0)
    assert_same_trace(simulate(run, engine='python'), simulate(run, engine='compiled'))


@needs_numba
def test_a_fall_stops_both_at_the_same_sample() -> None:
    """The LQR, designed about the crouch, loses the robot when crouching from upright."""
    run = scenario('crouch', 'lqr')
    python = simulate(run, engine='python')
    assert python.fell
    assert_same_trace(python, simulate(run, engine='compiled'))


@needs_numba
def test_ramps_and_sines_run_in_python_between_compiled_steps() -> None:
    """Fig. 5's command: steps (compiled spans), a ramp and a sine (Python spans)."""
    run = scenario('track', duration=25.0)
    spans = fast_sim.plan_spans(run.command, run.control_period,
                                round(run.duration / run.control_period) + 1)
    assert any(s.constant for s in spans)
    assert any(not s.constant for s in spans)
    assert_same_trace(simulate(run, engine='python'), simulate(run, engine='compiled'))


@needs_numba
def test_the_controller_reports_its_last_step_after_a_compiled_run() -> None:
    reports = {}
    for engine in ('python', 'compiled'):
        run = SimulationRun(scenario('straighten', duration=1.0), None)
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


def test_the_span_plan_cuts_at_each_segment() -> None:
    """crouch: one step at 0.5 s -> spans [0, 500) and [500, end), both constant."""
    run = load_scenario('straighten')
    samples = round(run.duration / run.control_period) + 1
    spans = fast_sim.plan_spans(run.command, run.control_period, samples)
    assert spans[0].start == 0
    assert spans[-1].stop == samples
    assert all(a.stop == b.start for a, b in itertools.pairwise(spans))
    for span in spans:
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


def test_engine_choice() -> None:
    perfect = load_scenario('straighten')
    imperfect = perfect.with_imperfections(imperfect=True)
    assert fast_sim.choose_engine(perfect, 'python') == 'python'
    assert fast_sim.choose_engine(imperfect, 'auto') == 'python'
    assert fast_sim.choose_engine(scenario('straighten', 'grizzle'), 'auto') == 'python'
    assert fast_sim.choose_engine(scenario('straighten', 'angular_momentum_integral'),
                                  'auto') == 'python'
    with pytest.raises(ParameterError, match='imperfections'):
        fast_sim.choose_engine(imperfect, 'compiled')
    with pytest.raises(ParameterError, match='no compiled law'):
        fast_sim.choose_engine(scenario('straighten', 'grizzle'), 'compiled')
    with pytest.raises(ParameterError, match='engine must be one of'):
        fast_sim.choose_engine(perfect, 'fast')
    if jit.numba_available():
        long_run = perfect.with_overrides(duration=fast_sim.AUTO_MIN_PERIODS * 0.001)
        assert fast_sim.choose_engine(long_run, 'auto') == 'compiled'


@needs_numba
def test_model_error_runs_in_python_where_the_law_keeps_its_own_model() -> None:
    # The compiled loop gives the law the plant's constants: with model error (Sect. 7.2 ii)
    # it would hide the error; 'auto' runs such a scenario in Python, 'compiled' refuses it.
    wrong_model = scenario('crouch_model_error', 'angular_momentum')
    assert wrong_model.controller_model != wrong_model.robot
    simulate(scenario('straighten', duration=0.01), engine='compiled')  # 'auto' would compile
    assert fast_sim.choose_engine(scenario('crouch'), 'auto') == 'compiled'
    assert fast_sim.choose_engine(wrong_model, 'auto') == 'python'
    with pytest.raises(ParameterError, match='model error'):
        fast_sim.choose_engine(wrong_model, 'compiled')


def test_the_kernel_in_python_is_the_same_function() -> None:
    """run_span is plain Python too: run uncompiled, it reproduces the Python loop's rows."""
    run = scenario('straighten', duration=0.2)
    python = simulate(run, engine='python')
    loop = SimulationRun(run, None)
    loop.retarget(0.0)
    law = loop.control.controller.compiled_law()
    assert law is not None
    trace = loop.trace
    reached, *_ = fast_sim.run_span(loop.model.constants, run.robot.l1, run.robot.l2, law.law,
                                    law.params, *run.initial_state, 0, loop.samples,
                                    run.control_period, run.substeps, trace.q1, trace.q2,
                                    trace.q1_dot, trace.q2_dot, trace.torque)
    assert reached == loop.samples
    np.testing.assert_array_equal(trace.q1, python.q1)
    np.testing.assert_array_equal(trace.torque, python.torque)


def test_without_numba_maybe_njit_returns_the_function(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(jit, 'numba_available', lambda: False)

    def double(x: float) -> float:
        return 2.0 * x

    assert jit.maybe_njit(double) is double


def test_the_cache_key_covers_the_maths_files() -> None:
    """Editing an equation must recompile: the digest hashes every jitable function's file."""
    files = {fn.__module__ for fn in jit.JITABLE}
    assert {'balancer_plant.dynamics', 'balancer_control.controllers.angular_momentum',
            'balancer_control.controllers.linear_feedback',
            'balancer_control.controllers.laws'} <= files
    assert len(jit.source_digest(fast_sim.run_span)) == 64
