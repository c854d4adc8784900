"""``balancer-bringup``: run a scenario on the ROS graph, record it, print the metrics, plot it.

Starts the plant, sensor, controller and reference nodes (each its own process, or all in this
one with ``--single-process``), records every topic into a rosbag2 MCAP bag from the moment the
graph is connected, starts the plant once the controller holds the whole reference, waits for
the run to end (or Ctrl-C with ``--duration 0``), stops everything, and reports from the bag,
with one line per input a node refused (from /diagnostics). With ``--link-delay``/``--link-loss``
(real-time mode) a relay node between the controller and the plant delays and drops commands.
Exit code 0, 1 if the robot fell, 2 on bad input, 3 if the graph failed (a node died, an input
went missing, the plant's command watchdog tripped, the controller refused part of the
scenario's reference).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor  # type: ignore[attr-defined]
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from std_srvs.srv import Trigger

from balancer_bringup_scripts.bag import read_rejections, read_trace_bag, run_info_json
from balancer_bringup_scripts.cli_common import (
    Progress,
    add_link_arguments,
    check_output_file,
    check_output_folder,
    link_parameters,
    watchdog,
)
from balancer_bringup_scripts.cli_sim import write_json
from balancer_bringup_scripts.command_timing import read_command_timing
from balancer_bringup_scripts.fields import ScenarioError, angle_value, read_text_file
from balancer_bringup_scripts.graph_params import (
    CONTROLLER,
    LINK,
    MODES,
    NODES,
    PLANT,
    REFERENCE,
    SENSORS,
    GraphParams,
    graph_params,
    merged,
    params_yaml,
    read_params_yaml,
)
from balancer_bringup_scripts.metrics import RunMetrics, compute_metrics, format_table
from balancer_bringup_scripts.plots import plot_run
from balancer_bringup_scripts.reference_plan import profile_entries
from balancer_bringup_scripts.ros.recorder import Recorder
from balancer_bringup_scripts.scenario import Scenario, load_scenario
from balancer_bringup_scripts.sim import step_window
from balancer_bringup_scripts.trace import Trace
from balancer_control.reference_schedule import Setpoint
from balancer_plant.errors import BalancerError
from balancer_plant.lifetime import PARENT_ENV
from balancer_plant.ros.link_node import LINK_INPUT
from balancer_plant.run_token import new_token
from balancer_plant.topics import (
    CONTROLLER_STATE,
    DIAGNOSTICS,
    HIP_COMMAND,
    JOINT_STATES,
    JOINT_STATES_ESTIMATED,
    JOINT_STATES_REFERENCE,
    PLANT_STATUS,
)

MODULES = {PLANT: 'balancer_plant.ros.plant_node', SENSORS: 'balancer_control.ros.sensor_node',
           CONTROLLER: 'balancer_control.ros.controller_node',
           REFERENCE: 'balancer_bringup_scripts.ros.reference_node',
           LINK: 'balancer_plant.ros.link_node'}
"""The module each node runs from (``python -m``), by node name."""
STEP_TOPICS = (JOINT_STATES, JOINT_STATES_ESTIMATED, JOINT_STATES_REFERENCE, CONTROLLER_STATE,
               HIP_COMMAND, PLANT_STATUS)
"""One message per step on each in lockstep: what the recorder must have before closing the bag."""
PLANT_TOPICS = (JOINT_STATES, PLANT_STATUS)
"""One message per step on each in real time too (the other nodes may skip or lose steps)."""
LINK_REMAP = ['-r', f'{HIP_COMMAND}:={LINK_INPUT}']
"""The controller's remapping when the link relay sits between it and the plant."""
CONNECT_TIMEOUT = 60.0
"""Bound (s) on discovery, on the reference reaching the controller, and on draining the bag."""
ANSWER_TIMEOUT = 2.0
"""How long (s) a status request may go unanswered before it is asked again."""


DISCOVERY_WAIT = 0.5
"""How long (s) the bringup looks for another graph on its ROS domain before starting its nodes
(DDS discovery on loopback takes tens of ms); a graph found later is caught at connect."""


class GraphError(BalancerError):
    """The graph did not come up, or failed during the run (exit code 3)."""


@dataclass
class RunResult:
    """How a run ended: the bag, its trace, a fault if the graph failed."""

    bag: Path | None
    """None for a run without a bag (``--no-bag``)."""
    trace: Trace
    """Read back from the bag; without one, no rows (only the fall, if any)."""
    fault: str = ''
    steps: int = 0
    """Steps the plant reported (/plant_status)."""
    stepping_s: float = 0.0
    """Wall time (s) from the plant's start to the end of the run (start-up excluded)."""
    link: dict[str, int] | None = None
    """The relay's counts (sent, dropped, delivered, pending) when a link was in the graph."""

    def real_time_factor(self, period: float) -> float:
        """Simulated seconds per wall second of the stepping (0 if nothing was stepped)."""
        if self.stepping_s <= 0 or not self.steps:
            return 0.0
        return (self.steps - 1) * period / self.stepping_s


class Children:
    """The node processes: started with sys.executable -m, stopped with bounded signals."""

    def __init__(self, params_file: Path, env: dict[str, str]) -> None:
        self.params_file = params_file
        self.env = env
        self.processes: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, names: Sequence[str], extra: dict[str, list[str]] | None = None) -> None:
        """One process per node; ``extra`` ROS arguments (remappings) by node name."""
        for name in names:
            command = [sys.executable, '-m', MODULES[name], '--ros-args', '--params-file',
                       str(self.params_file), '-r', f'__node:={name}',
                       *(extra or {}).get(name, [])]
            env = {**self.env, PARENT_ENV: str(os.getpid())}  # the node dies with us
            self.processes[name] = subprocess.Popen(command, env=env, start_new_session=True)

    def dead(self) -> str:
        """'' while every node runs, else which one exited and how."""
        for name, process in self.processes.items():
            code = process.poll()
            if code is not None:
                return f'the {name} node exited with code {code}'
        return ''

    def stop(self, grace: float = 10.0) -> None:
        """SIGINT, wait; then SIGTERM, wait; then SIGKILL: no process outlives the bringup."""
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            alive = [p for p in self.processes.values() if p.poll() is None]
            if not alive:
                return
            for process in alive:
                process.send_signal(sig)
            deadline = time.monotonic() + wait
            for process in alive:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    process.wait(max(deadline - time.monotonic(), 0.01))


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""Signals that end a run cleanly (children stopped, bag closed, metrics printed)."""

class Graph:
    """One run of the graph: the rclpy context, the executor thread, the nodes, the recorder."""

    def __init__(self, scenario: Scenario, params: GraphParams, bag: Path | None, *,
                 single_process: bool, work: Path) -> None:
        self.scenario = scenario
        self.params = params
        self.params_file = work / 'graph_params.yaml'
        self.run_token = new_token()  # every node of this run, and only they, carry it
        self.params_file.write_text(params_yaml({node: {**values, 'run_token': self.run_token}
                                                 for node, values in params.items()}),
                                    encoding='utf-8')
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.executor = EventsExecutor(context=self.context)
        self.recorder = Recorder(bag, context=self.context, run_token=self.run_token)
        self.client_node = Node('bringup', context=self.context)
        # Clients are made before the executor spins: creating or destroying them from this
        # thread while the EventsExecutor spins in another deadlocks.
        self.linked = LINK in params
        services = [f'/{PLANT}/start', f'/{CONTROLLER}/reference_status']
        services += [f'/{LINK}/status'] if self.linked else []
        self.clients = {service: self.client_node.create_client(Trigger, service)
                        for service in services}
        # One timer for every wait: timers made after the first spin never fire here.
        self._poll: Callable[[], None] | None = None
        self.client_node.create_timer(0.02, lambda: self._poll() if self._poll else None)
        self.executor.add_node(self.recorder)
        self.executor.add_node(self.client_node)
        self.nodes: list[Node] = []
        self.children = Children(self.params_file, dict(os.environ))
        self.single_process = single_process
        self.interrupted = False
        # Ctrl-C (and SIGTERM, e.g. from a service manager or `kill`) sets a flag the polling
        # timer sees: a KeyboardInterrupt raised inside the executor's callbacks would not reach
        # this code. Either way the run stops, the children are stopped and the bag is closed.
        for stop_signal in STOP_SIGNALS:
            signal.signal(stop_signal, lambda *_: setattr(self, 'interrupted', True))

    def wait_for(self, condition: Callable[[], bool], timeout: float, what: str,
                 check_children: bool = True, interruptible: bool = True) -> None:
        """Spin until ``condition`` holds (checked every 20 ms); GraphError after ``timeout``.

        Everything rclpy runs in this one thread: the EventsExecutor is not safe to use from
        another thread while it spins.
        """
        deadline = time.monotonic() + timeout
        done: Future = Future()
        problem: list[str] = []

        def check() -> None:
            if self.interrupted and interruptible:
                done.set_result(False)
            elif condition():
                done.set_result(True)
            elif check_children and (dead := self.children.dead()):
                problem.append(f'while waiting for {what}: {dead}')
                done.set_result(False)
            elif time.monotonic() > deadline:
                problem.append(f'timed out after {timeout:g} s waiting for {what}')
                done.set_result(False)
        self._poll = check
        try:
            while not done.done():  # with no timeout, this executor's wait never ends here
                self.executor.spin_until_future_complete(done, timeout_sec=0.5)
        finally:
            self._poll = None
        if self.interrupted and interruptible:
            raise KeyboardInterrupt
        if problem:
            raise GraphError(problem[0])

    def foreign_graph(self, own: int) -> str:
        """Why another balancer graph seems to share this ROS domain ('' if none): more than
        ``own`` publishers of /joint_states or /plant_status, which only a plant publishes."""
        for topic in (JOINT_STATES, PLANT_STATUS):
            count = self.client_node.count_publishers(topic)
            if count > own:
                domain = os.environ.get('ROS_DOMAIN_ID', '0')
                return (f'another balancer graph is running on ROS domain {domain} '
                        f'({count} publishers of {topic}): stop it, or run this one with '
                        f'another ROS_DOMAIN_ID (0-101)')
        return ''

    def check_domain(self, wait: float = DISCOVERY_WAIT) -> None:
        """Refuse to start where another graph already runs: wait ``wait`` s for discovery."""
        found: list[str] = []

        def seen_or_waited(until: float = time.monotonic() + wait) -> bool:
            found.append(self.foreign_graph(0))
            return bool(found[-1]) or time.monotonic() > until
        self.wait_for(seen_or_waited, wait + CONNECT_TIMEOUT, 'discovery')
        if found and found[-1]:
            raise GraphError(found[-1])

    def start_nodes(self) -> None:
        """Start the four nodes (processes, or node objects in this executor)."""
        self.check_domain()
        if self.single_process:
            from balancer_bringup_scripts.ros.reference_node import ReferenceNode  # noqa: PLC0415
            from balancer_control.ros.controller_node import ControllerNode  # noqa: PLC0415
            from balancer_control.ros.sensor_node import SensorNode  # noqa: PLC0415
            from balancer_plant.ros.link_node import LinkNode  # noqa: PLC0415
            from balancer_plant.ros.plant_node import PlantNode  # noqa: PLC0415
            args = ['--ros-args', '--params-file', str(self.params_file)]
            classes: list[Any] = [PlantNode, SensorNode, ControllerNode, ReferenceNode]
            for cls in classes + ([LinkNode] if self.linked else []):
                remap = LINK_REMAP if self.linked and cls is ControllerNode else []
                node = cls(context=self.context, cli_args=args + remap)
                self.nodes.append(node)
                self.executor.add_node(node)
        elif self.linked:
            self.children.start((*NODES, LINK), {CONTROLLER: LINK_REMAP})
        else:
            self.children.start(NODES)

    def call(self, service: str, timeout: float, *, interruptible: bool = True
             ) -> Trigger.Response:
        """Call a std_srvs/Trigger service once it is available.

        Not ``interruptible``: a stop signal is held until the answer is in (the run then stops
        cleanly at once), so that a call that takes effect is never abandoned half-way.
        """
        client = self.clients[service]
        self.wait_for(client.service_is_ready, timeout, f'service {service}',
                      interruptible=interruptible)
        future = client.call_async(Trigger.Request())
        self.wait_for(future.done, timeout, f'an answer from {service}',
                      interruptible=interruptible)
        result: Trigger.Response = future.result()
        return result

    def connect(self) -> None:
        """Wait until every topic is matched and the controller holds the whole reference."""
        node = self.client_node
        # Subscribers among the nodes; the recorder adds one (only to /plant_status without a bag).
        readers = {JOINT_STATES: 1, JOINT_STATES_ESTIMATED: 1, HIP_COMMAND: 1,
                   JOINT_STATES_REFERENCE: 1, CONTROLLER_STATE: 0, PLANT_STATUS: 0}
        recording = self.recorder.writer is not None
        needed = {topic: count + (1 if recording or topic == PLANT_STATUS else 0)
                  for topic, count in readers.items()}
        if self.linked:
            needed[LINK_INPUT] = 1

        def matched() -> bool:
            return all(node.count_subscribers(topic) >= count and node.count_publishers(topic)
                       for topic, count in needed.items())
        self.wait_for(matched, CONNECT_TIMEOUT, 'the graph to connect')
        foreign = self.foreign_graph(1)  # one started meanwhile: refuse before the first step
        if foreign:
            raise GraphError(foreign)
        entries = profile_entries(self.scenario.command,
                                  float(self.params[REFERENCE]['sine_spacing']))
        setpoints = sum(isinstance(e, Setpoint) for e in entries)
        expected = {'setpoints': setpoints, 'trajectories': len(entries) - setpoints}
        status = self.poll_status(f'/{CONTROLLER}/reference_status', expected,
                                  f'the controller to hold the reference ({expected})',
                                  stop=lambda status: status['rejected'] > 0)
        if status['rejected']:  # the run would not be the scenario's: stop, once it is recorded
            if self.recorder.writer is not None:
                self.wait_for(lambda: self.recorder.counts[DIAGNOSTICS] >= status['rejected'],
                              CONNECT_TIMEOUT, 'the recorder to receive the refusals')
            raise GraphError(f'the controller refused {status["rejected"]} of the '
                             f'setpoint(s) and trajectory(ies) of the scenario\'s command '
                             f'(the reasons are listed above, and on /diagnostics)')
        if self.linked:  # the graph's counts can run ahead of the relay's own endpoint matches
            self.poll_status(f'/{LINK}/status', {'inputs': 1, 'outputs': 2},
                             'the link relay to match the controller and the plant')

    def poll_status(self, service: str, expected: dict[str, int], what: str,
                    stop: Callable[[dict[str, Any]], bool] | None = None) -> dict[str, Any]:
        """Ask a Trigger service whose answer is JSON until each ``expected`` key is at least
        its value (or ``stop`` holds for the answer); the last answer.

        A request unanswered after :data:`ANSWER_TIMEOUT` is given up and asked again: a server
        that answers before its reply reaches a matched reader loses the answer ("failed to send
        response (timeout)"), and a single request would then wait out the whole bound.
        """
        client = self.clients[service]
        self.wait_for(client.service_is_ready, CONNECT_TIMEOUT, f'service {service}')
        pending: list[tuple[Future, float]] = []

        def answered() -> bool:  # polled from a timer: it must not block
            if pending and not pending[0][0].done():
                if time.monotonic() - pending[0][1] < ANSWER_TIMEOUT:
                    return False
                client.remove_pending_request(pending.pop()[0])
            if not pending:
                pending.append((client.call_async(Trigger.Request()), time.monotonic()))
                return False
            status.update(json.loads(pending.pop()[0].result().message))
            return bool(stop and stop(status)) or all(status[key] >= value
                                                      for key, value in expected.items())
        status: dict[str, Any] = {}
        self.wait_for(answered, CONNECT_TIMEOUT, what)
        return status

    def start(self) -> None:
        """Tell the plant to start stepping."""
        answer = self.call(f'/{PLANT}/start', CONNECT_TIMEOUT, interruptible=False)
        if not answer.success:
            raise GraphError(f'the plant refused to start: {answer.message}')

    def run(self, progress: Callable[[float], None] | None) -> str:
        """Wait for the run's end (last step, fall or fault); return the fault, or ''."""
        samples = round(self.scenario.duration / self.scenario.control_period) + 1
        forever = float(self.params[PLANT]['duration']) == 0.0
        outcome: list[str] = []

        def over() -> bool:
            status = self.recorder.last_status
            if status is None:
                return False
            if status.fault:
                outcome.append(str(status.fault))
                return True
            if self.recorder.stopped:  # the disk is full: end with the bag complete so far
                outcome.append(self.recorder.stopped)
                return True
            if progress is not None and not forever:
                progress((status.step + 1) / samples)
            return bool(status.fallen) or (not forever and status.step >= samples - 1)
        try:
            self.wait_for(over, math.inf, 'the run to end')
        except KeyboardInterrupt:
            self.interrupted = False  # stopped by hand: drain and report what ran
            return ''
        except GraphError as error:
            return str(error)
        return outcome[0] if outcome else ''

    def drain(self) -> None:
        """Wait until the recorder holds every step's message on every per-step topic.

        In real time only the plant's own topics: the other nodes may skip steps (late or lost
        commands, a stalled controller), and that is what such a run is about.
        """
        if self.recorder.writer is None:
            return
        counts = self.recorder.counts
        rows = self.recorder.steps
        topics = STEP_TOPICS if self.params[PLANT]['mode'] == 'lockstep' else PLANT_TOPICS

        def complete() -> bool:
            return all(counts[topic] >= rows for topic in topics)
        self.wait_for(complete, CONNECT_TIMEOUT, f'the recorder to receive all {rows} steps',
                      check_children=False)

    def safe_state(self) -> str:
        """The plant's report if its command watchdog tripped (it latches), else ''."""
        status = self.recorder.last_status
        return str(status.safe_state_reason) if status is not None and status.safe_state else ''

    def link_counts(self) -> dict[str, int] | None:
        """The link relay's counts (None without one), asked before the nodes are stopped."""
        if not self.linked:
            return None
        answer = self.call(f'/{LINK}/status', CONNECT_TIMEOUT, interruptible=False)
        counts: dict[str, int] = json.loads(answer.message)
        return counts

    def close(self, run_info: str) -> Path | None:
        """Stop the nodes and the executor, close the bag, shut rclpy down."""
        self.children.stop()
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()
        folder = self.recorder.close(run_info)
        self.recorder.destroy_node()
        self.client_node.destroy_node()
        self.context.try_shutdown()
        return folder


def run_description(scenario: Scenario, recorder: Recorder, controller: str,
                    link: dict[str, int] | None = None) -> Trace:
    """The run's description as a trace without rows: scenario, controller, windows, the fall."""
    fall = recorder.fall
    counts = {} if link is None else {'link': link_summary(link)}
    return Trace.allocate(0, scenario=scenario.name, controller=controller,
                          step=step_window(scenario), tracking_window=scenario.tracking_window,
                          link_lengths=(scenario.robot.l1, scenario.robot.l2),
                          fall_time=None if fall is None else float(fall.sim_time),
                          fall_reason='' if fall is None else str(fall.fall_reason),
                          extra={'imperfections': scenario.imperfections.describe(),
                                 'source': 'balancer-bringup', **counts})


def describe(scenario: Scenario, recorder: Recorder, controller: str,
             link: dict[str, int] | None = None) -> str:
    """The /run_info JSON of the run, as bag.run_info_json writes it for offline traces."""
    return run_info_json(run_description(scenario, recorder, controller, link))


def link_summary(counts: dict[str, int]) -> str:
    """'2001 sent, 412 dropped (20.6 %), 1589 delivered, 0 pending': the relay's counts."""
    sent = counts.get('sent', 0)
    share = f' ({100.0 * counts.get("dropped", 0) / sent:.1f} %)' if sent else ''
    return (f'{sent} sent, {counts.get("dropped", 0)} dropped{share}, '
            f'{counts.get("delivered", 0)} delivered, {counts.get("pending", 0)} pending')


def run_graph(scenario: Scenario, params: GraphParams, bag: Path | None, *,
              single_process: bool, progress: Callable[[float], None] | None = None
              ) -> RunResult:
    """Run the scenario on the graph, recording into ``bag``; the trace read back from it.

    ``bag`` None records nothing (the trace then has no rows, only the fall if there was one).
    """
    with tempfile.TemporaryDirectory(prefix='balancer-bringup-') as work:
        graph = Graph(scenario, params, bag, single_process=single_process, work=Path(work))
        fault = ''
        stepping = 0.0
        link = None
        try:
            graph.start_nodes()
            graph.connect()
            graph.start()
            started = time.perf_counter()
            fault = graph.run(progress)
            stepping = time.perf_counter() - started
            if not fault:
                graph.drain()
            fault = fault or graph.safe_state()
            link = graph.link_counts()
        except KeyboardInterrupt:
            fault = 'interrupted before the run started'
        except GraphError as error:
            fault = fault or str(error)
        finally:
            graph.close(describe(scenario, graph.recorder, str(params[CONTROLLER]['controller']),
                                 link))
            signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
    steps = graph.recorder.steps
    if bag is None:
        description = run_description(scenario, graph.recorder,
                                      str(params[CONTROLLER]['controller']), link)
        return RunResult(None, description, fault, steps, stepping, link)
    return RunResult(bag, read_trace_bag(bag), fault, steps, stepping, link)


BRINGUP_EPILOG = """\
examples (run ROS processes through tools/loopback-run, which keeps DDS on loopback):
  balancer-bringup straighten                         # Fig. 3 on the graph, bag + plot + metrics
  balancer-bringup crouch --imperfect --bias-deg 1    # Fig. 12
  balancer-bringup straighten --single-process        # the same nodes in one process, faster
  balancer-bringup straighten --mode realtime         # on the wall clock at 1 kHz
  balancer-bringup straighten --duration 0            # until Ctrl-C; drive it with balancer-cmd
  balancer-bringup straighten --single-process --link-delay 0.01 --link-loss 0.2   # real time

Exit code 0, 1 if the robot fell, 2 on bad input, 3 if the graph failed (a node died, an input
went missing, the plant's command watchdog put the actuator in its safe state). Topics,
parameters and the protocol: docs/ros_graph.md; failure behaviour: docs/failure.md.
"""


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    parser = argparse.ArgumentParser(
        prog='balancer-bringup', description=__doc__.split('\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=BRINGUP_EPILOG)
    parser.add_argument('scenario', help='shipped scenario name or scenario file')
    parser.add_argument('--controller', help='registry name of the control law')
    parser.add_argument('--mode', choices=MODES,
                        help='lockstep (default): the plant steps when the command arrives, '
                             'deterministic, equal to balancer-sim; realtime: on the wall clock '
                             '(the default with --link-delay or --link-loss)')
    parser.add_argument('--imperfect', action='store_true', help='all imperfections of Sect. 7.2')
    parser.add_argument('--bias-deg', type=float, help='q1 encoder bias (deg), Sect. 7.3')
    parser.add_argument('--bag', help='bag folder to record (default out/NAME/bag-TIME)')
    parser.add_argument('--no-bag', action='store_true',
                        help='record nothing (no metrics, no plot): the graph alone, faster')
    parser.add_argument('--params', help='ROS params file laid over the scenario\'s parameters')
    parser.add_argument('--duration', type=float, help='simulated time (s); 0 runs until Ctrl-C')
    parser.add_argument('--single-process', action='store_true',
                        help='all nodes in this process, one EventsExecutor')
    parser.add_argument('--json', metavar='FILE', help='also write the metrics as JSON')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    add_link_arguments(parser)
    return parser


def prepare(args: argparse.Namespace) -> tuple[Scenario, GraphParams, Path | None]:
    """The scenario, the graph's parameters and the bag folder from the command line."""
    forever = args.duration is not None and args.duration == 0
    scenario = load_scenario(args.scenario).with_overrides(
        controller=args.controller, duration=None if forever else args.duration)
    if scenario.sweep is not None:
        raise ScenarioError(f'{scenario.name} sweeps {scenario.sweep[0]} over '
                            f'{len(scenario.sweep[1])} values: a sweep is an offline experiment '
                            f'(balancer-sim run {args.scenario}); the graph runs one scenario')
    bias = None if args.bias_deg is None else angle_value(f'{args.bias_deg} deg', '--bias-deg')
    scenario = scenario.with_imperfections(imperfect=args.imperfect, passive_bias=bias,
                                           link=link_parameters(args), watchdog=watchdog(args))
    mode = args.mode or ('realtime' if scenario.imperfections.link is not None else 'lockstep')
    params = graph_params(scenario, mode=mode, run_forever=forever)
    if args.params:
        path = Path(args.params)
        text = read_text_file(path, '--params')
        overrides = read_params_yaml(text, f'--params {path}')
        check_overrides(overrides, str(params[CONTROLLER]['controller']), f'--params {path}')
        params = merged(params, overrides)
    if not math.isfinite(float(params[PLANT]['duration'])):
        raise ScenarioError('--duration must be finite')
    if args.no_bag and args.bag:
        raise ScenarioError('--bag and --no-bag exclude each other')
    stamp = time.strftime('%Y%m%d-%H%M%S')
    bag = Path(args.bag) if args.bag else Path('out') / scenario.name / f'bag-{stamp}'
    if args.json:
        check_output_file(Path(args.json), '--json')
    if args.no_bag:
        return scenario, params, None
    check_output_folder(bag, '--bag', new=True)
    return scenario, params, bag


def check_overrides(overrides: GraphParams, controller: str, where: str) -> None:
    """Refuse a --params entry a node does not declare, or a value its range refuses, before any
    node starts (a node would refuse it at start, and the run would end with exit 3)."""
    from balancer_bringup_scripts.ros import reference_node  # noqa: PLC0415
    from balancer_control.ros import sensor_node  # noqa: PLC0415
    from balancer_control.stage_specs import control_params  # noqa: PLC0415
    from balancer_plant.ros import link_node, plant_node  # noqa: PLC0415

    tables = {PLANT: plant_node.PARAMS, SENSORS: sensor_node.PARAMS,
              CONTROLLER: control_params(controller),
              REFERENCE: reference_node.PARAMS, LINK: link_node.PARAMS}
    for node, values in overrides.items():
        declared = {param.name: param for param in tables[node]}
        for name, value in values.items():
            if name == 'use_sim_time':
                continue
            if name not in declared:
                raise ScenarioError(f'{where}: node {node} has no parameter {name!r} '
                                    f'(see balancer-{node} --help or docs/ros_graph.md)')
            reason = declared[name].problem(value)
            if reason:
                raise ScenarioError(f'{where}: {node}: {reason}')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``balancer-bringup``."""
    args = build_parser().parse_args(argv)
    try:
        scenario, params, bag = prepare(args)
    except BalancerError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    long_run = scenario.duration / scenario.control_period > 2000 and not args.quiet
    label = f'{scenario.name} [{params[CONTROLLER]["controller"]}, {params[PLANT]["mode"]}]'
    try:
        result = run_graph(scenario, params, bag, single_process=args.single_process,
                           progress=Progress(label) if long_run else None)
    except BalancerError as error:
        print(f'error: {error}', file=sys.stderr)
        return 3
    try:
        return report(result, scenario, str(params[CONTROLLER]['controller']),
                      Path(args.json) if args.json else None)
    except BalancerError as error:
        print(f'error: {error}', file=sys.stderr)
        return 3
    except OSError as error:  # the plot or the JSON after the run: e.g. the disk filled up
        print(f'error: cannot write the results: {error.strerror or error} '
              f'({error.filename or "?"})', file=sys.stderr)
        return 3


def report(result: RunResult, scenario: Scenario, controller: str,
           json_path: Path | None = None) -> int:
    """Metrics table, command counts and plot from the bag (and JSON); the exit code."""
    trace = result.trace
    for rejection in ([] if result.bag is None else read_rejections(result.bag)):
        print(f'rejected: {rejection.line()}', file=sys.stderr)
    if result.bag is None:
        print(f'no bag (--no-bag): {result.steps} steps')
    else:
        print(f'bag: {result.bag} ({len(trace)} steps)')
    if 'ignored_messages' in trace.extra:  # not the plant's steps: foreign or refused
        print(f'ignored (not the plant\'s own): {trace.extra["ignored_messages"]}',
              file=sys.stderr)
    if result.stepping_s > 0 and result.steps:
        print(f'stepped in {result.stepping_s:.2f} s wall '
              f'({result.real_time_factor(scenario.control_period):.2f}x real time)')
    metrics: RunMetrics | None = None
    if len(trace) and result.bag is not None:
        try:
            metrics = compute_metrics(trace)
        except BalancerError as error:
            # e.g. a real-time run whose first command never came: report the fault and the
            # fall below, not a metric's complaint about the missing command.
            print(f'no metrics: {error}', file=sys.stderr)
    if metrics is not None and result.bag is not None:
        print(format_table([(controller, metrics)]))
        print(command_summary(metrics, len(trace), result.link, scenario))
        timing = read_command_timing(result.bag).describe()
        if timing:
            print(f'command {timing}')
        png = plot_run(trace, result.bag.parent / f'{result.bag.name}.png',
                       title=f'{scenario.name}: {controller} (ROS graph)')
        print(f'plot: {png}')
        if json_path is not None:
            write_json(json_path, [(controller, metrics)], [{}])
            print(f'metrics: {json_path}')
    if result.fault:
        print(f'error: {result.fault}', file=sys.stderr)
    if trace.fell:
        print(f'FELL at t = {trace.fall_time:.3f} s: {trace.fall_reason}', file=sys.stderr)
    return 3 if result.fault else 1 if trace.fell else 0


def command_summary(metrics: RunMetrics, steps: int, link: dict[str, int] | None,
                    scenario: Scenario) -> str:
    """The plant's late and missing counts, and with a link relay its own counts."""
    text = (f'commands: {metrics.late_commands} late, {metrics.missing_commands} missing of '
            f'{steps} steps (the plant\'s counts)')
    if link is not None and scenario.imperfections.link is not None:
        text += f'\nlink: {scenario.imperfections.link.describe()}: {link_summary(link)}'
    return text


if __name__ == '__main__':
    raise SystemExit(main())
