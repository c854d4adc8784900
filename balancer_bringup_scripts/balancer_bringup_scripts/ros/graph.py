"""One run of the balancer graph: the nodes (processes or objects in this one), the recorder, the
handshake that starts the plant once the loop is connected, the wait for the run's end, the
drain of the bag, and the run's result. The bringup's CLI (:mod:`.bringup`) drives it.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import tempfile
import time
from collections.abc import Callable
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

from balancer_bringup_scripts.bag import read_trace_bag, run_info_json
from balancer_bringup_scripts.graph_params import (
    CONTROLLER,
    LINK,
    NODES,
    PLANT,
    REFERENCE,
    GraphParams,
    params_yaml,
)
from balancer_bringup_scripts.reference_plan import profile_entries
from balancer_bringup_scripts.ros.recorder import Recorder
from balancer_bringup_scripts.ros.supervisor import Children
from balancer_bringup_scripts.scenario import Scenario
from balancer_bringup_scripts.sim import step_window
from balancer_bringup_scripts.trace import Trace
from balancer_control.reference_schedule import Setpoint
from balancer_msgs.srv import ControllerStatus, LinkStatus
from balancer_plant.errors import BalancerError
from balancer_plant.ros.conversions import message_fields
from balancer_plant.ros.link_node import LINK_INPUT
from balancer_plant.ros.spin import STOP_SIGNALS, freeze_start_up_heap
from balancer_plant.run_token import new_token
from balancer_plant.topics import (
    BALANCE_SETPOINT,
    CONTROLLER_STATE,
    DIAGNOSTICS,
    HIP_COMMAND,
    HIP_TRAJECTORY,
    JOINT_STATES,
    JOINT_STATES_ESTIMATED,
    PLANT_STATUS,
    PLANT_TOPICS,
    STEP_TOPICS,
)

LINK_REMAP = ['-r', f'{HIP_COMMAND}:={LINK_INPUT}']
"""The controller's remapping when the link relay sits between it and the plant."""


CONNECT_TIMEOUT = 60.0
"""Bound (s) on discovery, on the reference reaching the controller, and on draining the bag."""


DRAIN_TIMEOUT = 30.0
"""s the bringup waits at the end for the recorder to catch up before it reports the gaps."""


RECORDER_WINDOW = 500
"""Steps a lockstep plant may run ahead of the bringup's recorder (its writers keep 1000)."""


ANSWER_TIMEOUT = 2.0
"""How long (s) a status request may go unanswered before it is asked again."""


DISCOVERY_WAIT = 2.0
"""How long (s) the bringup looks for another graph on its ROS domain before starting its nodes
(DDS discovery on loopback takes tens of ms when idle; 0.5 s missed a running graph on a loaded
machine); a graph found later is caught at connect."""
NAMING_WAIT = 10.0
"""How much longer (s) the look for another graph goes on while a /plant_status or /joint_states
publisher's node is unnamed (its node list not yet received); a raw DDS writer stays unnamed."""

UNNAMED_NODE = '_NODE_NAME_UNKNOWN_'
"""The node name rmw gives an endpoint whose participant's node list has not arrived yet."""

CONNECT_SETTLE = 0.5
"""How long (s) the bringup goes on counting plants once its graph has connected."""

REFUSAL_SETTLE = 2.0
"""How long (s) after the controller's first refused reference (counted from when the reference
node is seen publishing) the bringup waits for the whole scenario's reference before it stops
the run: the refusal may be a stranger's (setpoints take no run token, issue 14) that came before
the scenario's own entries."""


class GraphError(BalancerError):
    """The graph did not come up, or failed during the run (exit code 3)."""


class NodeInputError(BalancerError):
    """A node refused its parameters at start-up (exit code 2, as for any bad input)."""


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
    gaps: dict[str, int] | None = None
    """Per-step topics the bag lacks steps of: topic -> steps not recorded (none: {})."""

    def real_time_factor(self, period: float) -> float:
        """Simulated seconds per wall second of the stepping (0 if nothing was stepped)."""
        if self.stepping_s <= 0 or not self.steps:
            return 0.0
        return (self.steps - 1) * period / self.stepping_s


class Graph:
    """One run of the graph: the rclpy context, the executor thread, the nodes, the recorder."""

    def __init__(self, scenario: Scenario, params: GraphParams, bag: Path | None, *,
                 single_process: bool, work: Path) -> None:
        self.scenario = scenario
        if bag is not None and params[PLANT]['mode'] == 'lockstep':  # the plant waits for it
            params = {**params, PLANT: {**params[PLANT], 'recorder_window': RECORDER_WINDOW}}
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
        services: dict[str, Any] = {f'/{PLANT}/start': Trigger,
                                    f'/{CONTROLLER}/reference_status': ControllerStatus}
        if self.linked:
            services[f'/{LINK}/status'] = LinkStatus
        self.service_types = services
        self.clients = {service: self.client_node.create_client(kind, service)
                        for service, kind in services.items()}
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
        refused = [name for name, process in self.children.processes.items()
                   if process.poll() == 2]  # the node printed its `error: ...` itself
        if problem and refused:
            raise NodeInputError(f'the {refused[0]} node refused its parameters (above)')
        if problem:
            raise GraphError(problem[0])

    def plant_count(self) -> tuple[int, bool]:
        """How many plants this process sees on the domain, and whether that count is still
        undecided (an endpoint of /plant_status or /joint_states whose node is not yet named).

        A plant is a server of /plant/start, or a node named ``plant`` publishing /plant_status
        or /joint_states: a graph is recognised by its plant node, not by the topics alone. A
        stranger that only publishes on our topics is no graph, and its messages are refused by
        the run token (docs/security.md); refusing to run because of it would let any publisher
        of /joint_states stop every bringup on the domain. The service count needs no node names
        (DDS endpoints alone): rmw names an endpoint only once its participant's node list has
        arrived, which a busy graph may take seconds to send (a CI run missed a running graph).
        """
        node = self.client_node
        count = node.count_services(f'/{PLANT}/start')
        undecided = False
        for topic in (PLANT_STATUS, JOINT_STATES):
            names = [info.node_name for info in node.get_publishers_info_by_topic(topic)]
            count = max(count, names.count(PLANT))
            undecided = undecided or UNNAMED_NODE in names
        return count, undecided

    def foreign_graph(self, own: int, count: int) -> str:
        """Why another balancer graph seems to share this ROS domain ('' if none): more than
        ``own`` plants among the ``count`` seen."""
        if count <= own:
            return ''
        domain = os.environ.get('ROS_DOMAIN_ID', '0')
        return (f'another balancer graph is running on ROS domain {domain} ({count} plant nodes '
                f'on it): stop it, or run this one with another ROS_DOMAIN_ID (0-101)')

    def check_domain(self, own: int = 0, wait: float = DISCOVERY_WAIT) -> None:
        """Refuse to run where another graph runs: GraphError once more than ``own`` plants are
        seen within ``wait`` s of discovery (0 before this graph's nodes start, 1 after), or
        within :data:`NAMING_WAIT` s more while an endpoint's node is still unnamed."""
        found: list[str] = []
        start = time.monotonic()

        def seen_or_waited() -> bool:
            count, undecided = self.plant_count()
            found.append(self.foreign_graph(own, count))
            waited = time.monotonic() - start
            return bool(found[-1]) or (waited > wait and not undecided) or \
                waited > wait + NAMING_WAIT
        self.wait_for(seen_or_waited, wait + NAMING_WAIT + CONNECT_TIMEOUT, 'discovery')
        if found and found[-1]:
            raise GraphError(found[-1])

    def start_nodes(self) -> None:
        """Start the four nodes (processes, or node objects in this executor) once no other
        graph is seen on the domain; node processes import their modules meanwhile."""
        if self.single_process:
            self.check_domain()
            self.create_nodes()
            return
        self.children.start((*NODES, LINK) if self.linked else NODES,
                            {CONTROLLER: LINK_REMAP} if self.linked else None)
        self.check_domain()
        self.children.open_gate()

    def create_nodes(self) -> None:
        """The nodes as objects in this process's executor (``--single-process``)."""
        from balancer_bringup_scripts.ros.reference_node import ReferenceNode  # noqa: PLC0415
        from balancer_control.ros.controller_node import ControllerNode  # noqa: PLC0415
        from balancer_control.ros.sensor_node import SensorNode  # noqa: PLC0415
        from balancer_plant.ros.link_node import LinkNode  # noqa: PLC0415
        from balancer_plant.ros.plant_node import PlantNode  # noqa: PLC0415
        args = ['--ros-args', '--params-file', str(self.params_file)]
        classes: list[Any] = [PlantNode, SensorNode, ControllerNode, ReferenceNode]
        for cls in classes + ([LinkNode] if self.linked else []):
            remap = LINK_REMAP if self.linked and cls is ControllerNode else []
            try:
                node = cls(context=self.context, cli_args=args + remap)
            except BalancerError as error:
                raise NodeInputError(str(error)) from None
            self.nodes.append(node)
            self.executor.add_node(node)

    def call(self, service: str, timeout: float, *, interruptible: bool = True) -> Any:
        """Call a service without request fields (``~/start``, a status) once it is available.

        Not ``interruptible``: a stop signal is held until the answer is in (the run then stops
        cleanly at once), so that a call that takes effect is never abandoned half-way.
        """
        client = self.clients[service]
        self.wait_for(client.service_is_ready, timeout, f'service {service}',
                      interruptible=interruptible)
        future = client.call_async(self.service_types[service].Request())
        self.wait_for(future.done, timeout, f'an answer from {service}',
                      interruptible=interruptible)
        return future.result()

    def connect(self) -> None:
        """Wait until every topic is matched and the controller holds the whole reference."""
        node = self.client_node
        # Subscribers among the nodes; the recorder adds one (only to /plant_status without a bag).
        readers = {JOINT_STATES: 1, JOINT_STATES_ESTIMATED: 1, HIP_COMMAND: 1,
                   CONTROLLER_STATE: 0, PLANT_STATUS: 0}
        recording = self.recorder.writer is not None
        needed = {topic: count + (1 if recording or topic == PLANT_STATUS else 0)
                  for topic, count in readers.items()}
        if self.linked:
            needed[LINK_INPUT] = 1

        def matched() -> bool:
            return all(node.count_subscribers(topic) >= count and node.count_publishers(topic)
                       for topic, count in needed.items())
        self.wait_for(matched, CONNECT_TIMEOUT, 'the graph to connect')
        # Another graph started meanwhile (or missed by check_domain): refuse before the first
        # step. matched() may hold on the other graph's endpoints before this graph's plant is
        # discovered, so count for CONNECT_SETTLE more.
        self.check_domain(own=1, wait=CONNECT_SETTLE)
        entries = profile_entries(self.scenario.command,
                                  float(self.params[REFERENCE]['sine_spacing']))
        setpoints = sum(isinstance(e, Setpoint) for e in entries)
        expected = {'setpoints': setpoints, 'trajectories': len(entries) - setpoints}
        refused_since: list[float] = []

        def reference_out() -> bool:
            """Whether DDS shows this graph's reference node publishing its entries."""
            return any(info.node_name == REFERENCE for topic in (BALANCE_SETPOINT, HIP_TRAJECTORY)
                       for info in node.get_publishers_info_by_topic(topic))

        def refused_for_good(status: dict[str, Any]) -> bool:
            """Refusals, and still not the whole reference REFUSAL_SETTLE s after the first
            once the reference node publishes (a stranger's flood of setpoints can reach the
            controller seconds before the scenario's, seen in separate processes)."""
            if status['rejected'] and not refused_since and reference_out():
                refused_since.append(time.monotonic())
            return bool(refused_since) and time.monotonic() - refused_since[0] > REFUSAL_SETTLE
        status = self.poll_status(f'/{CONTROLLER}/reference_status', expected,
                                  f'the controller to hold the reference ({expected})',
                                  stop=refused_for_good)
        held = all(status[key] >= value for key, value in expected.items())
        # Refusals with the whole reference held were of someone else's setpoints (a stranger's,
        # before the start: they take no run token); they are listed after the run.
        if not held:  # the run would not be the scenario's: stop, once it is recorded
            if self.recorder.writer is not None:
                # The first refusal of each streak is reported at once; the rest are thinned
                # (streaks, a rate limit), so their number is no count of reports to wait for.
                self.wait_for(lambda: self.recorder.counts[DIAGNOSTICS] >= 1,
                              CONNECT_TIMEOUT, 'the recorder to receive the refusals')
            raise GraphError(f'the controller refused {status["rejected"]} of the '
                             f'setpoint(s) and trajectory(ies) of the scenario\'s command '
                             f'(the reasons are listed above, and on /diagnostics)')
        if self.linked:  # the graph's counts can run ahead of the relay's own endpoint matches
            self.poll_status(f'/{LINK}/status', {'inputs': 1, 'outputs': 2},
                             'the link relay to match the controller and the plant')

    def poll_status(self, service: str, expected: dict[str, int], what: str,
                    stop: Callable[[dict[str, Any]], bool] | None = None) -> dict[str, Any]:
        """Ask a status service (balancer_msgs ControllerStatus, LinkStatus) until each
        ``expected`` field of its reply is at least its value (or ``stop`` holds for the reply);
        the last reply's fields.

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
                request = self.service_types[service].Request()
                pending.append((client.call_async(request), time.monotonic()))
                return False
            status.update(message_fields(pending.pop()[0].result()))
            return bool(stop and stop(status)) or all(status[key] >= value
                                                      for key, value in expected.items())
        status: dict[str, Any] = {}
        self.wait_for(answered, CONNECT_TIMEOUT, what)
        return status

    def start(self) -> None:
        """Tell the plant to start stepping."""
        answer = self.call(f'/{PLANT}/start', CONNECT_TIMEOUT, interruptible=False)
        if answer.message in ('already running', 'already done'):
            # This graph's plant is waiting for this one request: another graph's plant answered
            # (every server of /plant/start gets the request; the first answer is taken).
            count = max(self.plant_count()[0], 2)
            raise GraphError(self.foreign_graph(1, count))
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
            self.halt_plant()
            return ''
        except GraphError as error:
            return str(error)
        return outcome[0] if outcome else ''

    def halt_plant(self) -> None:
        """Stop the plant alone (a run stopped by hand): it integrates no step after the drain
        has counted the steps, while the other nodes stay up to deliver their answers to the
        steps it did integrate (a plant stepping on until the end lost the last command)."""
        if self.single_process:
            self.executor.remove_node(next(node for node in self.nodes
                                           if node.get_name() == PLANT))
        else:
            self.children.stop(names=(PLANT,))

    def drain(self) -> dict[str, int]:
        """Wait (bounded) until the recorder holds every step's message on every per-step topic;
        the gaps that remain, by topic (steps the plant integrated that the bag lacks).

        In real time only the plant's own topics: the other nodes may skip steps (late or lost
        commands, a stalled controller), and that is what such a run is about.
        """
        if self.recorder.writer is None:
            return {}
        counts = self.recorder.counts
        topics = STEP_TOPICS if self.params[PLANT]['mode'] == 'lockstep' else PLANT_TOPICS

        def complete() -> bool:  # the steps as the statuses still arriving count them
            return all(counts[topic] >= self.recorder.steps for topic in topics)
        with contextlib.suppress(GraphError):
            self.wait_for(complete, DRAIN_TIMEOUT, 'the recorder to receive every step',
                          check_children=False)
        rows = self.recorder.steps
        return {topic: rows - counts[topic] for topic in topics if counts[topic] < rows}

    def safe_state(self) -> str:
        """The plant's report if its command watchdog tripped (it latches), else ''."""
        status = self.recorder.last_status
        return str(status.safe_state_reason) if status is not None and status.safe_state else ''

    def link_counts(self) -> dict[str, int] | None:
        """The link relay's counts (None without one), asked before the nodes are stopped."""
        if not self.linked:
            return None
        answer = self.call(f'/{LINK}/status', CONNECT_TIMEOUT, interruptible=False)
        return {name: int(value) for name, value in message_fields(answer).items()}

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
                    link: dict[str, int] | None = None,
                    gaps: dict[str, int] | None = None) -> Trace:
    """The run's description as a trace without rows: scenario, controller, windows, the fall,
    the link's counts and the recording's gaps (per topic, steps the bag lacks)."""
    fall = recorder.fall
    counts: dict[str, Any] = {} if link is None else {'link': link_summary(link)}
    if gaps:
        counts['recording_gaps'] = dict(gaps)
    return Trace.allocate(0, scenario=scenario.name, controller=controller,
                          step=step_window(scenario), tracking_window=scenario.tracking_window,
                          link_lengths=(scenario.robot.l1, scenario.robot.l2),
                          fall_time=None if fall is None else float(fall.sim_time),
                          fall_reason='' if fall is None else str(fall.fall_reason),
                          extra={'imperfections': scenario.imperfections.describe(),
                                 'source': 'balancer-bringup', **counts})


def describe(scenario: Scenario, recorder: Recorder, controller: str,
             link: dict[str, int] | None = None, gaps: dict[str, int] | None = None) -> str:
    """The /run_info JSON of the run, as bag.run_info_json writes it for offline traces."""
    return run_info_json(run_description(scenario, recorder, controller, link, gaps))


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
        gaps: dict[str, int] = {}
        try:
            graph.start_nodes()
            graph.connect()
            freeze_start_up_heap()  # this process's nodes (one process) and the recorder too
            graph.start()
            started = time.perf_counter()
            fault = graph.run(progress)
            stepping = time.perf_counter() - started
            if not fault:  # a failed graph's recording is incomplete anyway: no wait
                gaps = graph.drain()
            fault = fault or graph.safe_state()
            link = graph.link_counts()
        except KeyboardInterrupt:
            fault = 'interrupted before the run started'
        except GraphError as error:
            fault = fault or str(error)
        finally:
            graph.close(describe(scenario, graph.recorder, str(params[CONTROLLER]['controller']),
                                 link, gaps))
            signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
    steps = graph.recorder.steps
    if bag is None:
        description = run_description(scenario, graph.recorder,
                                      str(params[CONTROLLER]['controller']), link)
        return RunResult(None, description, fault, steps, stepping, link)
    return RunResult(bag, read_trace_bag(bag), fault, steps, stepping, link, gaps)
