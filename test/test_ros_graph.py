"""The ROS graph: lockstep runs equal the offline simulator, swaps, parameters, faults, shutdown.

Starts rclpy, so it runs only inside the loopback-only network namespace of ``make test``.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.parameter import Parameter

from balancer_bringup_scripts.bag import read_trace_bag
from balancer_bringup_scripts.command_timing import read_command_timing
from balancer_bringup_scripts.graph_params import PLANT, graph_params, params_yaml
from balancer_bringup_scripts.metrics import compute_metrics
from balancer_bringup_scripts.ros.graph import RECORDER_WINDOW, Graph, describe, run_graph
from balancer_bringup_scripts.scenario import Scenario, load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import SERIES, Trace
from balancer_control.ros.controller_node import ControllerNode, node_params
from balancer_msgs.srv import ControllerStatus
from balancer_plant.noise import MeasurementNoise, TorqueNoise
from balancer_plant.ros.plant_node import PlantNode
from balancer_plant.topics import STEP_TOPICS

pytestmark = pytest.mark.ros
TOLERANCE = 1e-9


def shm_files() -> set[str]:
    """Fast DDS shared-memory files now present (tools/loopback-run gives the run a /dev/shm of
    its own, so no other DDS job's files are counted)."""
    return {p.name for p in Path('/dev/shm').glob('fastrtps_*')}


def assert_equal_traces(ros: Trace, offline: Trace) -> None:
    assert len(ros) == len(offline)
    for name, _, _ in SERIES:
        np.testing.assert_allclose(getattr(ros, name), getattr(offline, name), rtol=0,
                                   atol=TOLERANCE, err_msg=name)
    assert compute_metrics(ros) == pytest.approx(compute_metrics(offline), abs=1e-6)
    assert ros.fell == offline.fell


def short(name: str, duration: float, **imperfect: Any) -> Scenario:
    return load_scenario(name).with_overrides(duration=duration).with_imperfections(**imperfect)


def test_separate_processes_lockstep_equals_offline_and_leaves_nothing(tmp_path: Path) -> None:
    before = shm_files()
    scenario = short('straighten', 2.0)
    result = run_graph(scenario, graph_params(scenario), tmp_path / 'bag', single_process=False)
    assert result.fault == ''
    assert_equal_traces(result.trace, simulate(scenario))
    (mcap_file,) = (tmp_path / 'bag').glob('*.mcap')  # the second reader: mcap + ros2 decoder
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        steps = [m.step for _, c, _, m in reader.iter_decoded_messages(topics=['/hip_command'])]
    assert steps == list(range(len(result.trace)))
    timing = read_command_timing(tmp_path / 'bag')  # lockstep: every step answered, once
    assert timing.steps == len(timing.latency) == len(result.trace)
    assert timing.missing == timing.late == 0
    assert np.all(timing.latency > 0)
    assert shm_files() <= before  # every node removed its shared-memory files
    children = subprocess.run(['pgrep', '-P', str(os.getpid())], capture_output=True,
                              text=True, check=False)
    assert children.stdout.strip() == ''


def test_single_process_imperfect_lockstep_equals_offline(tmp_path: Path) -> None:
    scenario = short('straighten', 1.5, imperfect=True, passive_bias=math.radians(1.0))
    result = run_graph(scenario, graph_params(scenario), tmp_path / 'bag', single_process=True)
    assert result.fault == ''
    assert result.trace.voltage.max() > 0.0  # the servo really ran
    assert_equal_traces(result.trace, simulate(scenario))


def test_noise_and_a_slow_torque_response_on_the_graph_equal_offline(tmp_path: Path) -> None:
    """The imperfections beyond the paper reach the nodes through the same stage descriptions:
    the seeded noise draws are the same numbers, sample by sample, on the graph and offline."""
    base = short('straighten', 1.0)
    scenario = replace(base, imperfections=replace(
        base.imperfections, noise=MeasurementNoise(q1=2e-4, q2=2e-4, q1_dot=0.01, q2_dot=0.01,
                                                   seed=11),
        torque_noise=TorqueNoise(sigma=0.05, seed=12), torque_response=0.7))
    result = run_graph(scenario, graph_params(scenario), tmp_path / 'bag', single_process=True)
    assert result.fault == ''
    offline = simulate(scenario)
    assert not np.array_equal(offline.torque, simulate(base).torque)  # the noise is there
    assert_equal_traces(result.trace, offline)


def graph_in_process(tmp_path: Path, scenario: Scenario, **plant: Any) -> Graph:
    params = graph_params(scenario)
    params[PLANT].update(plant)
    graph = Graph(scenario, params, tmp_path / 'bag', single_process=True, work=tmp_path)
    graph.start_nodes()
    graph.connect()
    return graph


def node_of(graph: Graph, cls: type[Any]) -> Any:
    return next(node for node in graph.nodes if isinstance(node, cls))


def test_swapping_the_controller_mid_run(tmp_path: Path) -> None:
    scenario = short('straighten', 3.0)
    graph = graph_in_process(tmp_path, scenario)
    try:
        graph.start()
        graph.wait_for(lambda: graph.recorder.counts['/plant_status'] >= 1000, 60, 'step 1000')
        controller = node_of(graph, ControllerNode)
        (result,) = controller.set_parameters([Parameter('controller', value='lqr')])
        assert result.successful, result.reason
        assert graph.run(None) == ''
        graph.drain()
    finally:
        graph.close(describe(scenario, graph.recorder, 'angular_momentum'))
    trace = read_trace_bag(tmp_path / 'bag')
    assert not trace.fell
    assert len(trace) == 3001
    assert abs(trace.q2[-1] - trace.q2_ref[-1]) < math.radians(2.0)  # lqr holds the target
    (mcap_file,) = (tmp_path / 'bag').glob('*.mcap')
    with mcap_file.open('rb') as stream:
        names = [m.controller for _, _, _, m in make_reader(
            stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=['/controller_state'])]
    assert names[0] == 'angular_momentum'
    assert names[-1] == 'lqr'


@pytest.mark.parametrize(('name', 'value', 'reason'), [
    ('angular_momentum.pole', -1.0, 'out of range'),  # the descriptor's range
    ('angular_momentum.pole', 0.0, 'outside (0'),     # the spec's exclusive minimum
    ('angular_momentum.pole', math.nan, 'value: nan'),
    ('controller', 'nope', 'not one of'),
    ('lqr.r_weight', 0.0, 'outside (0'),
    ('control_period', 0.002, 'read-only'),
])
def test_controller_parameters_refuse_bad_values_with_a_reason(
        nodes: Callable[..., Any], name: str, value: Any, reason: str) -> None:
    controller = nodes(ControllerNode)
    before = controller.get_parameter(name).value
    (result,) = controller.set_parameters([Parameter(name, value=value)])
    assert not result.successful
    assert reason in result.reason
    assert controller.get_parameter(name).value == before  # kept the previous value


def test_plant_parameters_refuse_bad_values_and_bad_files(nodes: Callable[..., Any],
                                                          tmp_path: Path) -> None:
    plant = nodes(PlantNode)
    (result,) = plant.set_parameters([Parameter('command_timeout', value=-1.0)])
    assert not result.successful
    assert 'out of range' in result.reason
    params = graph_params(load_scenario('straighten'))
    params[PLANT]['robot.m1'] = -0.5
    path = tmp_path / 'bad.yaml'
    path.write_text(params_yaml(params))
    with pytest.raises(Exception, match='m1 must be positive'):
        nodes(PlantNode, cli_args=['--ros-args', '--params-file', str(path)])


def test_a_dead_controller_is_reported_by_the_plant(tmp_path: Path) -> None:
    scenario = short('straighten', 5.0)
    graph = graph_in_process(tmp_path, scenario, command_timeout=1.0)
    try:
        graph.start()
        graph.wait_for(lambda: graph.recorder.counts['/plant_status'] >= 200, 60, 'step 200')
        graph.executor.remove_node(node_of(graph, ControllerNode))
        started = time.monotonic()
        fault = graph.run(None)
        waited = time.monotonic() - started
    finally:
        graph.close(describe(scenario, graph.recorder, 'angular_momentum'))
    assert 'no /hip_command for step' in fault
    assert waited < 30.0  # bounded: the plant did not hang
    recorded = read_trace_bag(tmp_path / 'bag')  # the bag is intact up to the last step run
    assert len(recorded) >= 200


def recorded_bytes(bag: Path) -> int:
    """Bytes in the bag's MCAP file(s) so far (the writer flushes a chunk per MiB)."""
    return sum(f.stat().st_size for f in bag.glob('*.mcap')) if bag.exists() else 0


def open_ended_bringup(bag: Path) -> tuple[subprocess.Popen[str], list[str]]:
    """balancer-bringup straighten --duration 0 (separate processes) recording into ``bag``,
    once the recorder has flushed its first 1 MiB chunk of steps; the process and its four
    children (plant, sensors, controller, reference)."""
    bringup = subprocess.Popen(
        [sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.bringup', 'straighten',
         '--duration', '0', '--bag', str(bag), '--quiet'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=bag.parent)
    deadline = time.monotonic() + 60.0
    while recorded_bytes(bag) < 2**20 and time.monotonic() < deadline:
        time.sleep(0.05)
    children = subprocess.run(['pgrep', '-P', str(bringup.pid)], capture_output=True,
                              text=True, check=False).stdout.split()
    if len(children) != 4:
        bringup.kill()
        pytest.fail(f'expected 4 node processes, found {children}')
    return bringup, children


def thread_priorities(pid: str) -> set[tuple[int, int, int]]:
    """(nice, policy, real-time priority) of every thread of process ``pid`` (fields 19, 41 and
    40 of /proc/PID/task/TID/stat)."""
    values = set()
    for stat in Path(f'/proc/{pid}/task').glob('*/stat'):
        fields = stat.read_text().rsplit(')', 1)[1].split()
        values.add((int(fields[16]), int(fields[38]), int(fields[37])))
    return values


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO and a lower nice need CAP_SYS_NICE')
def test_a_real_time_graph_runs_every_node_thread_at_the_raised_priority(tmp_path: Path) -> None:
    """Real time asks for SCHED_FIFO priority 10 and nice -10 (balancer_bringup_scripts.priority)
    before rclpy starts, so the bringup's threads and every thread of every node process run
    ahead of other busy processes."""
    bringup = subprocess.Popen(
        [sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.bringup', 'straighten',
         '--mode', 'realtime', '--duration', '0', '--no-bag', '--quiet'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
    try:
        deadline, children = time.monotonic() + 60.0, list[str]()
        while len(children) < 4 and time.monotonic() < deadline and bringup.poll() is None:
            time.sleep(0.1)
            children = subprocess.run(['pgrep', '-P', str(bringup.pid)], capture_output=True,
                                      text=True, check=False).stdout.split()
        assert len(children) == 4, children
        time.sleep(1.0)  # the children's DDS threads exist once their nodes do
        for pid in [str(bringup.pid), *children]:
            assert thread_priorities(pid) == {(-10, os.SCHED_FIFO, 10)}, pid
    finally:
        bringup.send_signal(signal.SIGINT)
        output, _ = bringup.communicate(timeout=60)
    assert 'cannot raise the priority' not in output


@pytest.mark.os_level
def test_a_killed_sensor_process_ends_the_run_with_exit_3_and_an_intact_bag(
        tmp_path: Path) -> None:
    """SIGKILL of the sensor node mid-run (separate processes): the bringup names it, exits 3,
    closes the bag (readable, every recorded step) and leaves no process behind."""
    bag = tmp_path / 'bag'
    bringup, children = open_ended_bringup(bag)
    try:
        sensors = [pid for pid in children
                   if 'sensor_node' in Path(f'/proc/{pid}/cmdline').read_text(errors='replace')]
        assert len(sensors) == 1
        os.kill(int(sensors[0]), signal.SIGKILL)
        output, _ = bringup.communicate(timeout=120)
    finally:
        if bringup.poll() is None:
            bringup.kill()
    assert bringup.returncode == 3, output
    assert 'sensors node exited' in output or 'no /hip_command for step' in output
    for pid in children:
        assert not Path(f'/proc/{pid}').exists(), f'child {pid} outlived the bringup'
    assert len(read_trace_bag(bag)) > 0


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.cli_cmd',
                           *args], capture_output=True, text=True, timeout=60, check=False)


@pytest.mark.parametrize(('args', 'message'), [
    (('controller', 'nope'), "unknown controller 'nope'"),
    (('setpoint', 'nan'), 'must be finite'),
    (('trajectory', '--ramp', '0.5'), '--duration is required'),
])
def test_cli_refuses_bad_input(args: tuple[str, ...], message: str) -> None:
    done = run_cli(*args)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr
    assert 'Traceback' not in done.stderr


@pytest.mark.parametrize(('body', 'message'), [
    ('joint_names: [foot]\npoints: [{time_from_start: 1.0, positions: [0.1]}]\n',
     "joint_names must be ['hip']"),
    ('joint_names: [hip]\npoints: [{time_from_start: 1.0, positions: [0.1]},\n'
     '  {time_from_start: 0.5, positions: [0.2]}]\n', 'times must increase'),
])
def test_cli_refuses_bad_trajectory_files(tmp_path: Path, body: str, message: str) -> None:
    path = tmp_path / 'trajectory.yaml'
    path.write_text(body)
    done = run_cli('trajectory', '--file', str(path))
    assert done.returncode == 2, done.stderr
    assert message in done.stderr




@pytest.mark.os_level
@pytest.mark.parametrize('stop', [signal.SIGTERM, signal.SIGINT])
def test_a_stopped_bringup_stops_its_children_and_closes_the_bag(tmp_path: Path,
                                                                 stop: signal.Signals) -> None:
    """SIGTERM or Ctrl-C during an open-ended run: clean exit, no child left, no shared-memory
    file left, a readable bag."""
    before = shm_files()
    bag = tmp_path / 'bag'
    bringup, children = open_ended_bringup(bag)
    try:
        bringup.send_signal(stop)
        output, _ = bringup.communicate(timeout=60)
    finally:
        if bringup.poll() is None:
            bringup.kill()
    assert bringup.returncode == 0, output
    for pid in children:
        assert not Path(f'/proc/{pid}').exists(), f'child {pid} outlived the bringup'
    assert shm_files() <= before  # every process removed its Fast DDS files
    trace = read_trace_bag(bag)
    assert len(trace) > 0
    assert not trace.fell


@pytest.mark.os_level
def test_a_bringup_killed_with_sigkill_takes_its_children_with_it(tmp_path: Path) -> None:
    """kill -9 of the bringup (it can run no handler): the kernel's parent-death signal ends
    every node process (issue 14, item 5); the bag is left for balancer-bag repair."""
    bag = tmp_path / 'bag'
    bringup, children = open_ended_bringup(bag)
    bringup.kill()
    bringup.communicate(timeout=30)
    deadline = time.monotonic() + 10.0
    while any(Path(f'/proc/{pid}').exists() for pid in children) and \
            time.monotonic() < deadline:
        time.sleep(0.05)
    left = [pid for pid in children if Path(f'/proc/{pid}').exists()
            and Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z']
    assert not left, f'children {left} outlived a killed bringup'


@pytest.mark.os_level
def test_a_second_graph_on_the_same_domain_is_refused_and_the_first_bag_stays_whole(
        tmp_path: Path) -> None:
    """Two bringups on one ROS domain (issue 14, item 5): the second refuses before any of its
    nodes starts, with exit 3 and the reason; the first run goes on, and its bag has one row
    per step the plant integrated."""
    bag = tmp_path / 'bag'
    first, _ = open_ended_bringup(bag)
    try:
        second = subprocess.run(
            [sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.bringup', 'straighten',
             '--duration', '0.5', '--no-bag', '--quiet'],
            capture_output=True, text=True, cwd=tmp_path, timeout=120, check=False)
        first.send_signal(signal.SIGINT)
        output, _ = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
    assert second.returncode == 3, second.stderr
    assert 'another balancer graph is running on ROS domain' in second.stderr
    assert 'Traceback' not in second.stderr  # its nodes, stopped while starting, end quietly
    assert first.returncode == 0, output
    trace = read_trace_bag(bag)
    assert len(trace) > 0
    assert np.all(np.diff(trace.t) > 0)  # one row per step: no second plant's rows


FALLING = ('duration: 3\ninitial_state: {q1: 60 deg, q2: 0}\ncontroller: {params: {pole: 2}}\n'
           'command: [{at: 0, step: 0.1}]\n')


def test_a_fall_on_the_graph_is_reported_with_its_time_and_exit_code_1(
        tmp_path: Path, run_bringup: Callable[..., subprocess.CompletedProcess[str]]) -> None:
    scenario_file = tmp_path / 'fall.yaml'
    scenario_file.write_text(FALLING, encoding='utf-8')
    result = run_bringup(str(scenario_file), '--bag', str(tmp_path / 'bag'), cwd=tmp_path)
    assert result.returncode == 1, result.stderr
    offline = simulate(load_scenario(str(scenario_file)))
    assert offline.fall_time is not None
    assert f'FELL at t = {offline.fall_time:.3f} s' in result.stderr
    recorded = read_trace_bag(tmp_path / 'bag')
    assert recorded.fell
    assert recorded.fall_time == pytest.approx(offline.fall_time)
    assert compute_metrics(recorded).fell


def test_realtime_mode_runs_on_the_wall_clock_and_counts_late_commands(
        tmp_path: Path, run_bringup: Callable[..., subprocess.CompletedProcess[str]]) -> None:
    bag = tmp_path / 'bag'
    started = time.monotonic()
    result = run_bringup('straighten', '--mode', 'realtime', '--duration', '2',
                         '--single-process', '--bag', str(bag), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert time.monotonic() - started >= 2.0  # paced by the wall clock, not as fast as possible
    assert 'late commands' in result.stderr
    trace = read_trace_bag(bag)
    assert not trace.fell
    assert trace.t[-1] == pytest.approx(2.0)
    assert 'command latency p50 ' in result.stdout  # the bringup tells, and so does the bag
    info = subprocess.run([sys.executable, '-P', '-m', 'balancer_bringup_scripts.cli_bag',
                           'info', str(bag)], capture_output=True, text=True, check=False)
    assert 'commands:  latency p50 ' in info.stdout, info.stderr
    timing = read_command_timing(bag)
    assert timing.steps == len(trace)
    # every on-time command and every late one was timed (a lost one cannot be: none here)
    assert len(timing.latency) >= timing.steps - timing.missing
    assert np.all(timing.latency > 0)


BUSY_LOOP = 'while True: pass'
"""A CPU-bound neighbour (the normal policy, nice 0)."""


@pytest.mark.os_level
@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs CAP_SYS_NICE')
def test_real_time_in_separate_processes_balances_beside_a_cpu_bound_process(
        tmp_path: Path, run_bringup: Callable[..., subprocess.CompletedProcess[str]]) -> None:
    """The README's real-time example (separate processes, 1 kHz, recording) with a busy loop
    on one of the 2 cores: under SCHED_FIFO the graph runs first, no watchdog trips, and the
    robot straightens with the offline settling time (at nice -10 it fell in 5 of 5 runs)."""
    neighbour = subprocess.Popen([sys.executable, '-c', BUSY_LOOP])
    try:
        result = run_bringup('straighten', '--mode', 'realtime', '--duration', '2', '--bag',
                             str(tmp_path / 'bag'), cwd=tmp_path)
    finally:
        neighbour.kill()
        neighbour.wait()
    assert result.returncode == 0, result.stderr
    assert 'warning' not in result.stderr
    trace = read_trace_bag(tmp_path / 'bag')
    assert not trace.fell
    assert not np.any(trace.safe_state)
    offline = compute_metrics(simulate(load_scenario('straighten').with_overrides(duration=2.0)))
    settling = compute_metrics(trace).settling_time_s
    assert settling is not None
    assert offline.settling_time_s is not None
    assert abs(settling - offline.settling_time_s) <= 0.05


def test_no_bag_runs_the_graph_and_records_nothing(
        tmp_path: Path, run_bringup: Callable[..., subprocess.CompletedProcess[str]]) -> None:
    """--no-bag: every step runs, nothing is written; a fall still exits 1 with its time."""
    result = run_bringup('straighten', '--no-bag', '--duration', '0.5', '--single-process',
                         cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert 'no bag (--no-bag): 501 steps' in result.stdout
    assert list(tmp_path.iterdir()) == []
    scenario_file = tmp_path / 'fall.yaml'
    scenario_file.write_text(FALLING, encoding='utf-8')
    fell = run_bringup(str(scenario_file), '--no-bag', '--single-process', cwd=tmp_path)
    offline = simulate(load_scenario(str(scenario_file)))
    assert fell.returncode == 1, fell.stderr
    assert f'FELL at t = {offline.fall_time:.3f} s' in fell.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['fall.yaml']


@pytest.mark.parametrize('layout', [pytest.param(['--single-process'], id='one-process'),
                                    pytest.param([], id='processes')])
def test_a_params_file_of_the_wrong_type_is_bad_input_and_an_integer_a_double(
        run_bringup: Callable[..., subprocess.CompletedProcess[str]], tmp_path: Path,
        layout: list[str]) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('controller:\n  ros__parameters:\n    angular_momentum:\n      pole: fast\n',
                   encoding='utf-8')
    refused = run_bringup('straighten', '--duration', '0.05', '--no-bag', '--params', str(bad),
                          *layout, cwd=tmp_path)
    assert refused.returncode == 2, refused.stderr
    # refused before any node starts (the bringup checks --params against the nodes' tables)
    assert "controller: angular_momentum.pole must be a number (1/s), got 'fast'" in refused.stderr
    assert 'Traceback' not in refused.stderr
    if layout:  # one run is enough for the accepted integer
        good = tmp_path / 'good.yaml'
        good.write_text('controller:\n  ros__parameters:\n    angular_momentum:\n      pole: 4\n',
                        encoding='utf-8')
        run = run_bringup('straighten', '--duration', '0.05', '--no-bag', '--params', str(good),
                          *layout, cwd=tmp_path)
        assert run.returncode == 0, run.stderr
        assert 'Traceback' not in run.stderr


def test_a_stalled_recorder_holds_the_lockstep_plant_and_the_bag_is_complete(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The recorder stops reporting its progress (as a stalled one does): the plant runs at most
    recorder_window steps ahead of what the recorder last reported, then waits; once the
    recorder reports again, the run ends with every per-step message of every step in the bag."""
    scenario = short('straighten', 2.0)
    graph = graph_in_process(tmp_path, scenario)
    plant = node_of(graph, PlantNode)
    recorder = graph.recorder
    try:
        graph.start()
        graph.wait_for(lambda: recorder.counts['/plant_status'] >= 200, 60, 'step 200')
        monkeypatch.setattr(recorder, 'publish_progress', lambda: None)
        # the most it ever reported (a report already in flight may reach the plant later)
        reported = min(recorder.counts[topic] for topic in STEP_TOPICS)
        window = int(plant.table['recorder_window'])
        assert window == RECORDER_WINDOW

        def limit() -> int:  # the first step the plant may not integrate
            return int(plant.recorded) + window + 1
        graph.wait_for(lambda: plant.k >= limit(), 60, 'the window to fill')
        deadline = time.monotonic() + 1.0
        graph.wait_for(lambda: time.monotonic() > deadline, 5, 'a second of stall')
        assert plant.recorded <= reported
        assert plant.k == limit()  # held there: not one step further
        monkeypatch.undo()
        recorder.publish_progress()
        assert graph.run(None) == ''
        gaps = graph.drain()
    finally:
        graph.close(describe(scenario, recorder, 'angular_momentum'))
    assert gaps == {}
    assert len(read_trace_bag(tmp_path / 'bag')) == 2001


@pytest.mark.os_level
def test_a_sigstopped_recorder_process_loses_nothing(tmp_path: Path) -> None:
    """Separate processes, open-ended (--duration 0): the bringup process (where the recorder
    lives) is stopped for 1 s and continued; after Ctrl-C the bag holds every step of every
    per-step topic and the bringup reports no gap."""
    bag = tmp_path / 'bag'
    bringup, _ = open_ended_bringup(bag)
    try:
        bringup.send_signal(signal.SIGSTOP)
        time.sleep(1.0)  # the stall itself (the scenario), not a wait for a result
        bringup.send_signal(signal.SIGCONT)
        size = recorded_bytes(bag)
        deadline = time.monotonic() + 60.0
        while recorded_bytes(bag) < size + 2**20 and time.monotonic() < deadline:
            time.sleep(0.05)  # recording again after the stall
        bringup.send_signal(signal.SIGINT)
        output, _ = bringup.communicate(timeout=120)
    finally:
        if bringup.poll() is None:
            bringup.kill()
    assert bringup.returncode == 0, output
    assert 'the bag lacks' not in output
    (mcap_file,) = bag.glob('*.mcap')
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        steps: dict[str, list[int]] = {}
        for _, channel, _, message in reader.iter_decoded_messages(
                topics=['/hip_command', '/controller_state', '/plant_status']):
            steps.setdefault(channel.topic, []).append(int(message.step))
    integrated = len(steps['/plant_status'])
    assert integrated > 1000
    for topic in ('/hip_command', '/controller_state', '/plant_status'):
        assert steps[topic][:integrated] == list(range(integrated)), topic
    assert len(read_trace_bag(bag)) == integrated


def test_balancer_cmds_setpoint_is_in_the_bag(tmp_path: Path) -> None:
    """An open-ended run in this process, a setpoint from balancer-cmd: applied and recorded."""
    scenario = load_scenario('straighten')
    params = graph_params(scenario, run_forever=True)
    graph = Graph(scenario, params, tmp_path / 'bag', single_process=True, work=tmp_path)
    try:
        graph.start_nodes()
        graph.connect()
        graph.start()
        graph.wait_for(lambda: graph.recorder.counts['/plant_status'] >= 100, 60, 'step 100')
        cmd = subprocess.Popen([sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.cli_cmd',
                                'setpoint', '-20deg'], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
        graph.wait_for(lambda: cmd.poll() is not None, 60, 'balancer-cmd to finish')
        output = cmd.communicate()[0]
        assert cmd.returncode == 0, output
        assert 'accepted by the controller' in output
        graph.wait_for(lambda: graph.recorder.counts['/balance_setpoint'] >= 2, 5,
                       'the recorder to hold both setpoints')
        graph.interrupted = True  # as Ctrl-C: the run stops where it is
        graph.run(None)
        graph.drain()
    finally:
        graph.close(describe(scenario, graph.recorder, 'angular_momentum'))
    (mcap_file,) = (tmp_path / 'bag').glob('*.mcap')
    with mcap_file.open('rb') as stream:
        targets = [m.q2 for _, _, _, m in make_reader(
            stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=['/balance_setpoint'])]
    assert targets[-1] == pytest.approx(math.radians(-20.0))
    assert len(targets) == 2  # the scenario's and balancer-cmd's, each once


NODE_MODULES = {'plant': ('balancer_plant.ros.plant_node', 'PARAMS'),
                'sensors': ('balancer_control.ros.sensor_node', 'PARAMS'),
                'reference': ('balancer_bringup_scripts.ros.reference_node', 'PARAMS'),
                'link': ('balancer_plant.ros.link_node', 'PARAMS')}


@pytest.mark.parametrize('name', [*NODE_MODULES, 'controller'])
def test_every_nodes_help_lists_its_parameters_with_units_and_defaults(name: str) -> None:
    if name == 'controller':
        module = 'balancer_control.ros.controller_node'
        params = node_params('angular_momentum')
    else:
        module, table = NODE_MODULES[name]
        params = getattr(__import__(module, fromlist=[table]), table)
    result = subprocess.run([sys.executable, '-P', '-m', module, '--help'], capture_output=True,
                            text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    for param in params:
        assert f'{param.name} (default {param.default!r}): ' in result.stdout, param.name
    if name == 'plant':
        assert ' control_period (default 0.001): control period Ts = the plant step (s) [> 0; ' \
               '<= 0.1]' in result.stdout
        assert ' *command_timeout (default 5.0)' in result.stdout  # run-time tunable


def test_nodes_run_by_hand_start_and_stop_quietly_on_ctrl_c_and_sigterm(
        tmp_path: Path, nodes: Callable[..., Any]) -> None:
    """The four nodes as ros2 run starts them (one params file), the plant started through
    ~/start; Ctrl-C (SIGINT) to two of them and SIGTERM to the others: every one exits 0 with
    no FATAL line and no traceback."""
    from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
    from rclpy.node import Node  # noqa: PLC0415
    from std_srvs.srv import Trigger  # noqa: PLC0415

    from balancer_msgs.msg import PlantStatus  # noqa: PLC0415
    from balancer_plant.ros.qos import STREAM_QOS  # noqa: PLC0415

    params = tmp_path / 'params.yaml'
    params.write_text(params_yaml(graph_params(load_scenario('straighten'), run_forever=True)),
                      encoding='utf-8')
    modules = {name: module for name, (module, _) in NODE_MODULES.items() if name != 'link'}
    modules['controller'] = 'balancer_control.ros.controller_node'
    processes = {name: subprocess.Popen(
        [sys.executable, '-P', '-m', module, '--ros-args', '--params-file', str(params), '-r',
         f'__node:={name}'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for name, module in modules.items()}
    probe = nodes(Node, node_name='by_hand')
    statuses: list[Any] = []
    probe.create_subscription(PlantStatus, '/plant_status', statuses.append, STREAM_QOS)
    executor = SingleThreadedExecutor(context=probe.context)
    executor.add_node(probe)

    def spin_until(condition: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + 60.0
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f'no {what} within 60 s')
            executor.spin_once(timeout_sec=0.05)
    try:
        def call(service: str, kind: Any) -> Any:
            client = probe.create_client(kind, service)
            spin_until(client.service_is_ready, service)
            future = client.call_async(kind.Request())
            spin_until(future.done, f'an answer from {service}')
            return future.result()

        def holds_a_reference() -> bool:
            status = call('/controller/reference_status', ControllerStatus)
            return bool(status.setpoints + status.trajectories)
        # as docs/ros_graph.md says: the controller holds a reference before the plant starts
        spin_until(holds_a_reference, 'a reference')
        started = call('/plant/start', Trigger)
        assert started.success, started.message
        spin_until(lambda: len(statuses) >= 200 or any(s.fault for s in statuses), '200 steps')
        assert not any(s.fault for s in statuses), statuses[-1].fault
        for index, process in enumerate(processes.values()):
            process.send_signal(signal.SIGINT if index % 2 == 0 else signal.SIGTERM)
        outputs = {name: process.communicate(timeout=30) for name, process in processes.items()}
    finally:
        executor.shutdown()
        for process in processes.values():
            if process.poll() is None:
                process.kill()
    for name, process in processes.items():
        stdout, stderr = outputs[name]
        assert process.returncode == 0, (name, stderr)
        assert 'FATAL' not in stderr + stdout, (name, stderr)
        assert 'Traceback' not in stderr, (name, stderr)
