"""Real-time failures on the ROS graph: a stalled controller trips the plant's command watchdog;
commands lost by the link relay are counted by the plant, and the robot still balances.

Starts rclpy, so it runs only inside the loopback-only network namespace of ``make test``. One
process (EventsExecutor): real time with separate processes does not keep up on 2 loaded cores.
No assertion depends on how many periods happen to be late: the watchdog counts plant steps from
the step at which the last command arrived, and the loss draws are seeded.
"""

from __future__ import annotations

import math
import random
import re
from pathlib import Path
from typing import Any

import pytest
from rosbags.highlevel import AnyReader

from balancer_bringup_scripts.bag import read_trace_bag, write_trace_bag
from balancer_bringup_scripts.command_timing import read_command_timing
from balancer_bringup_scripts.graph_params import PLANT, graph_params
from balancer_bringup_scripts.ros.bringup import main, report
from balancer_bringup_scripts.ros.graph import Graph, RunResult, describe, run_graph
from balancer_bringup_scripts.scenario import Scenario, load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import Trace
from balancer_control.ros.controller_node import ControllerNode
from balancer_plant.link_faults import LinkParameters
from balancer_plant.watchdog import COMMAND_WATCHDOG, watchdog_steps

pytestmark = pytest.mark.ros


def messages(bag: Path, topic: str) -> list[Any]:
    """Every message of one topic of a bag, in order."""
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype)
                for c, _, raw in reader.messages(connections=connections)]


def test_a_stalled_controller_trips_the_watchdog_into_zero_torque_and_the_robot_falls(
        tmp_path: Path) -> None:
    scenario = load_scenario('straighten').with_overrides(duration=5.0)
    graph = Graph(scenario, graph_params(scenario, mode='realtime'), tmp_path / 'bag',
                  single_process=True, work=tmp_path)
    try:
        graph.start_nodes()
        graph.connect()
        graph.start()
        graph.wait_for(lambda: graph.recorder.counts['/plant_status'] >= 300, 60, 'step 300')
        controller = next(node for node in graph.nodes if isinstance(node, ControllerNode))
        graph.executor.remove_node(controller)  # the controller stalls mid-straightening
        assert graph.run(None) == ''  # the run ends by the fall, not by a missing input
        graph.drain()
        reported = graph.safe_state()
    finally:
        graph.close(describe(scenario, graph.recorder, 'angular_momentum'))
    bag = tmp_path / 'bag'
    statuses = messages(bag, '/plant_status')
    last_command = max(int(m.step) for m in messages(bag, '/hip_command'))
    match = re.search(r'last fresh one answered step (\d+) and arrived at step (\d+)', reported)
    assert match is not None, reported
    answered, arrived = int(match[1]), int(match[2])
    assert answered == last_command  # the plant names the controller's last command
    tripped = next(i for i, status in enumerate(statuses) if status.safe_state)
    step = int(statuses[tripped].step)
    limit = watchdog_steps(COMMAND_WATCHDOG, scenario.control_period)
    assert step == arrived + limit + 1  # bounded: 51 periods of sim time after the last command
    assert statuses[tripped - 1].hip_torque != 0.0  # what the plant held without the watchdog
    after = statuses[tripped:]
    assert all(s.safe_state and s.safe_state_reason == reported for s in after)
    assert all(s.hip_torque == 0.0 for s in after if not s.fallen)
    efforts = [m.effort[1] for m in messages(bag, '/joint_states')]
    assert set(efforts[step + 1:]) == {0.0}  # /joint_states effort: the torque applied
    assert statuses[-1].fallen  # zero torque: the robot falls, and that ends the run


def test_lost_commands_are_counted_by_the_plant_and_the_robot_still_balances(
        tmp_path: Path) -> None:
    link = LinkParameters(loss=0.2, seed=3)
    scenario = load_scenario('straighten').with_overrides(duration=2.0).with_imperfections(
        link=link)
    result = run_graph(scenario, graph_params(scenario, mode='realtime'), tmp_path / 'bag',
                       single_process=True)
    assert result.fault == ''
    assert result.link is not None
    sent, dropped = result.link['sent'], result.link['dropped']
    draws = random.Random(link.seed)  # the relay lost exactly the seeded draws' commands
    assert dropped == sum(draws.random() < link.loss for _ in range(sent)) > 0
    trace = result.trace
    assert trace.missing_commands[-1] >= dropped  # each lost command left its step without one
    assert not trace.fell
    assert trace.t[-1] == pytest.approx(2.0)
    assert abs(math.degrees(trace.q2[-1])) < 2.0  # straightened: it still balances
    assert f'{dropped} dropped' in read_trace_bag(tmp_path / 'bag').extra['link']


def test_link_faults_are_refused_in_lockstep(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['straighten', '--mode', 'lockstep', '--link-loss', '0.1']) == 2
    assert 'need --mode realtime' in capsys.readouterr().err


def offline(scenario: Scenario) -> Trace:
    return simulate(scenario.with_overrides(duration=0.2))


def test_the_bringup_reports_a_safe_state_and_a_fall_and_exits_3(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = load_scenario('straighten')
    trace = offline(scenario)
    trace.fall_time, trace.fall_reason = 0.2, 'the tip of link 2 touched the ground'
    fault = 'command watchdog: no fresh command for more than 0.05 s'
    write_trace_bag(trace, tmp_path / 'bag')  # report() reads the refusals from the bag
    result = RunResult(tmp_path / 'bag', trace, fault, steps=len(trace),
                       link={'sent': 200, 'dropped': 7, 'delivered': 193, 'pending': 0})
    linked = scenario.with_imperfections(link=LinkParameters(loss=0.05))
    assert report(result, linked, 'angular_momentum', tmp_path / 'metrics.json') == 3
    out, err = capsys.readouterr()
    assert f'error: {fault}' in err
    assert 'FELL at t = 0.200 s' in err
    assert 'commands: 0 late, 0 missing of 201 steps' in out
    assert 'link: delay 0 ms, loss 5 % (seed 0): 200 sent, 7 dropped (3.5 %)' in out
    assert '"missing_commands": 0' in (tmp_path / 'metrics.json').read_text()
    assert graph_params(linked, mode='realtime')[PLANT]['command_watchdog'] == COMMAND_WATCHDOG
    assert 'hint:' not in err  # the link lost commands, as asked: no overload to hint at


def test_a_run_without_a_first_command_reports_the_watchdog_and_the_fall(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = load_scenario('straighten')
    trace = offline(scenario)
    trace.q2_ref[:] = math.nan  # in real time, no command ever reached the plant
    trace.fall_time, trace.fall_reason = 0.2, 'the tip of link 2 touched the ground'
    fault = 'command watchdog: no fresh command for more than 0.05 s'
    write_trace_bag(offline(scenario), tmp_path / 'bag')
    result = RunResult(tmp_path / 'bag', trace, fault, steps=len(trace))
    assert report(result, scenario, 'angular_momentum') == 3
    out, err = capsys.readouterr()
    assert f'error: {fault}' in err
    assert 'FELL at t = 0.200 s' in err
    assert "no metrics: trace column 'q2_ref'" in err  # said, but not instead of the fault
    assert 'settling time' not in out
    # No link fault was asked for: the graph did not keep up; the user is told what to try.
    assert 'hint: no link fault was asked for: the graph itself did not answer in time at ' \
        '1000 Hz' in err
    assert '--single-process' in err
    assert 'SCHED_FIFO' not in err  # it was granted (or not asked for)
    assert report(result, scenario, 'angular_momentum', fifo_refused=True) == 3
    assert 'try allowing SCHED_FIFO (as root, or with a limits.conf rtprio entry for your user), ' \
        '--single-process' in capsys.readouterr().err
def test_real_time_in_separate_processes_starts_its_clock_on_step_0s_own_command(
        tmp_path: Path) -> None:
    """The loop is closed before the clock runs: step 0 is integrated with the controller's
    command for step 0, however long the processes take to answer the first time. (The watchdog
    is widened: this is about the start, not about the load of the machine.)"""
    scenario = load_scenario('straighten').with_overrides(duration=0.3)
    params = graph_params(scenario, mode='realtime')
    params[PLANT]['command_watchdog'] = 100.0
    result = run_graph(scenario, params, tmp_path / 'bag', single_process=False)
    assert result.fault == ''
    statuses = messages(tmp_path / 'bag', '/plant_status')
    assert int(statuses[0].step) == 0
    assert list(statuses[0].late_histogram) == [1]  # step 0's own command, in time
    commands = messages(tmp_path / 'bag', '/hip_command')
    assert int(commands[0].step) == 0
    assert statuses[0].hip_torque == pytest.approx(commands[0].value)  # and it was applied
    timing = read_command_timing(tmp_path / 'bag')
    assert sum(timing.late_histogram) == len(timing.latency)  # every arrival counted once
    assert timing.steps == len(result.trace)  # every step the plant integrated is a row
    # All 301 steps, unless late commands on a loaded machine let the robot fall (the start,
    # not the load, is what this test is about; a fall ends the run early but cleanly).
    assert len(result.trace) == 301 or result.trace.fell
