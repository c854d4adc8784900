"""rosbag2 (MCAP) bags of a run: a Trace written as the ROS graph's topics, and read back.

A bag written here has the topics of :mod:`balancer_plant.topics`, one message per trace
row on each, header stamps and log times at the row's sim time, and the run's description as JSON
(``custom_data`` of metadata.yaml and one /run_info message). A bag recorded from the running nodes
has the same topics, so :func:`read_trace_bag` turns either into a Trace for metrics and plots,
and also /diagnostics, the inputs the nodes refused (:func:`read_rejections`).
Pure Python (rosbags), no rclpy.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys.store import Typestore

from balancer_bringup_scripts.bag_types import balancer_typestore
from balancer_bringup_scripts.trace import SERIES, FloatArray, StepWindow, Trace
from balancer_plant.errors import BalancerError
from balancer_plant.topics import (
    BALANCE_SETPOINT,
    CLOCK,
    CONTROLLER_STATE,
    DIAGNOSTICS,
    HIP_COMMAND,
    JOINT_NAMES,
    JOINT_STATES,
    JOINT_STATES_ESTIMATED,
    JOINT_STATES_REFERENCE,
    PLANT_STATUS,
    RUN_INFO,
    TOPIC_TYPES,
)

RUN_INFO_KEY = 'balancer_run_info'
"""Key of the run's JSON description in metadata.yaml's custom_data."""
RUN_INFO_VERSION = 1
NOT_IN_TRACE = math.nan
"""ControllerState fields a trace does not hold (L, L_d, X, X rate) are written as NaN."""

DIAGNOSTIC_ERROR = 2
"""diagnostic_msgs/DiagnosticStatus level ERROR: the level of a refused input."""

LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
              QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)
"""QoS offered for /run_info: one message, kept for late subscribers on playback."""


class BagError(BalancerError):
    """A bag is missing, not a rosbag2 bag, or lacks what a trace is rebuilt from."""


@dataclass(frozen=True)
class JointColumns:
    """How a sensor_msgs/JointState topic maps to trace columns, joint by joint ('' = none)."""

    joints: tuple[str, ...]
    position: tuple[str, ...] = ()
    velocity: tuple[str, ...] = ()
    effort: tuple[str, ...] = ()

    def fields(self) -> tuple[tuple[str, tuple[str, ...]], ...]:
        """(message field, columns) of the JointState arrays."""
        return ('position', self.position), ('velocity', self.velocity), ('effort', self.effort)


JOINT_TOPICS: dict[str, JointColumns] = {
    JOINT_STATES: JointColumns(JOINT_NAMES, ('q1', 'q2'), ('q1_dot', 'q2_dot')),
    JOINT_STATES_ESTIMATED: JointColumns(JOINT_NAMES, ('q1_measured', 'q2_measured'),
                                         ('q1_dot_estimated', 'q2_dot_estimated')),
    JOINT_STATES_REFERENCE: JointColumns(JOINT_NAMES[1:], ('q2_ref',), ('q2_ref_dot',)),
}
"""The JointState topics; the reference carries only the hip: q2d and its rate. The effort of
/joint_states (the hip torque applied over the period that ended at the stamp) is written but not
read back: the torque over [t_k, t_k+1) is known only after the step, from /plant_status."""

SCALAR_TOPICS: dict[str, tuple[tuple[str, str], ...]] = {
    CONTROLLER_STATE: (('torque', 'torque'), ('q2_target', 'q2_ref')),
    PLANT_STATUS: (('sim_time', 't'), ('motor_voltage', 'voltage'), ('motor_current', 'current'),
                   ('servo_saturated', 'saturated'), ('hip_torque', 'hip_torque'),
                   ('q1_reference', 'q1_ref'), ('late_commands', 'late_commands'),
                   ('missing_commands', 'missing_commands'), ('safe_state', 'safe_state')),
}
"""(message field, column) of the balancer_msgs topics a trace is rebuilt from."""
NEWER_FIELDS = frozenset({'safe_state'})
"""Fields that bags recorded before they existed lack: read as 0 there."""

REQUIRED_TOPICS = (*JOINT_TOPICS, *SCALAR_TOPICS)
"""Topics :func:`read_trace_bag` needs; the rows are the /joint_states messages."""


def topic_columns(topic: str) -> tuple[str, ...]:
    """The trace columns a topic of :data:`REQUIRED_TOPICS` carries."""
    if topic in JOINT_TOPICS:
        return tuple(c for _, cols in JOINT_TOPICS[topic].fields() for c in cols if c)
    return tuple(column for _, column in SCALAR_TOPICS[topic])


COLUMN_SOURCES: dict[str, str] = {}
"""Trace column -> the topic it is read from: the first of :data:`REQUIRED_TOPICS` carrying it."""
for _topic in REQUIRED_TOPICS:
    for _column in topic_columns(_topic):
        COLUMN_SOURCES.setdefault(_column, _topic)


def write_trace_bag(trace: Trace, folder: Path) -> Path:
    """Write ``trace`` as a rosbag2 MCAP bag in the new folder ``folder``; return the folder."""
    if folder.exists():
        raise BagError(f'bag folder {folder} exists already; choose a new one')
    store = balancer_typestore()
    writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
    info = run_info_json(trace)
    writer.set_custom_data(RUN_INFO_KEY, info)
    try:
        with writer:
            connections = {
                topic: writer.add_connection(topic, msgtype, typestore=store,
                                             offered_qos_profiles=[LATCHED] if topic == RUN_INFO
                                             else [])
                for topic, msgtype in TOPIC_TYPES.items()}
            start = stamp_ns(float(trace.t[0])) if len(trace) else 0
            run_info = store.types[TOPIC_TYPES[RUN_INFO]](data=info)
            rows = itertools.chain([(RUN_INFO, start, run_info)], row_messages(trace, store))
            for topic, ns, message in rows:  # streamed: memory stays flat with the length
                writer.write(connections[topic], ns,
                             store.serialize_cdr(message, TOPIC_TYPES[topic]))
    except (WriterError, OSError) as error:
        raise BagError(f'cannot write bag {folder}: {error}') from None
    return folder


def row_messages(trace: Trace, store: Typestore) -> Iterator[tuple[str, int, object]]:
    """(topic, stamp in ns, message) of every topic for every row, in time order."""
    time_type, header_type = store.types['builtin_interfaces/msg/Time'], store.types[
        'std_msgs/msg/Header']
    make: dict[str, Any] = {topic: store.types[msgtype] for topic, msgtype in TOPIC_TYPES.items()}
    rows = {name: getattr(trace, name).tolist() for name, _, _ in SERIES}
    applied = [0.0, *rows['hip_torque'][:-1]]
    for k in range(len(trace)):
        t = rows['t'][k]
        ns = stamp_ns(t)
        stamp = time_type(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        header = header_type(stamp=stamp, frame_id='')
        yield CLOCK, ns, make[CLOCK](clock=stamp)
        for topic, columns in JOINT_TOPICS.items():
            arrays = {name: np.array([rows[c][k] if c else 0.0 for c in cols], dtype=np.float64)
                      for name, cols in columns.fields()}
            if topic == JOINT_STATES:
                arrays['effort'] = np.array([0.0, applied[k]], dtype=np.float64)
            yield topic, ns, make[topic](header=header, name=list(columns.joints), **arrays)
        yield BALANCE_SETPOINT, ns, make[BALANCE_SETPOINT](header=header, q2=rows['q2_ref'][k])
        yield HIP_COMMAND, ns, make[HIP_COMMAND](
            header=header, mode=make[HIP_COMMAND].MODE_TORQUE, value=rows['torque'][k], step=k)
        yield CONTROLLER_STATE, ns, make[CONTROLLER_STATE](
            header=header, controller=trace.controller, angular_momentum=NOT_IN_TRACE,
            angular_momentum_ref=NOT_IN_TRACE, com_x=NOT_IN_TRACE, com_x_rate=NOT_IN_TRACE,
            q1_target=rows['q1_ref'][k], q2_target=rows['q2_ref'][k], torque=rows['torque'][k],
            gains=np.zeros(0), gain_names=[], step=k)
        yield PLANT_STATUS, ns, make[PLANT_STATUS](
            header=header, sim_time=t, step=k, motor_voltage=rows['voltage'][k],
            motor_current=rows['current'][k], servo_saturated=rows['saturated'][k] > 0.5,
            fallen=False, fall_reason='', hip_torque=rows['hip_torque'][k],
            q1_reference=rows['q1_ref'][k], late_commands=int(rows['late_commands'][k]),
            missing_commands=int(rows['missing_commands'][k]), fault='',
            safe_state=rows['safe_state'][k] > 0.5, safe_state_reason='',
            command_latencies=np.zeros(0), late_histogram=np.zeros(0, dtype=np.uint32))


def stamp_ns(t: float) -> int:
    """A sim time in s as integer nanoseconds (the bag's time base)."""
    return round(t * 1e9)


def run_info_json(trace: Trace) -> str:
    """The trace's description (everything but its columns) as a JSON object."""
    return json.dumps({
        'version': RUN_INFO_VERSION, 'scenario': trace.scenario, 'controller': trace.controller,
        'fall_time': trace.fall_time, 'fall_reason': trace.fall_reason,
        'step': None if trace.step is None else asdict(trace.step),
        'tracking_window': trace.tracking_window, 'link_lengths': trace.link_lengths,
        'extra': trace.extra}, sort_keys=True)


def parse_run_info(text: str, where: str) -> dict[str, Any]:
    """Trace keyword arguments from :func:`run_info_json`'s output; BagError if malformed."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise BagError(f'{where}: run info is not JSON: {error}') from None
    if not isinstance(data, dict) or data.get('version') != RUN_INFO_VERSION:
        raise BagError(f'{where}: run info must be a JSON object with version '
                       f'{RUN_INFO_VERSION}, got {text[:80]!r}')
    try:
        step, window, fall = data['step'], data['tracking_window'], data['fall_time']
        l1, l2 = data['link_lengths']
        return {'scenario': str(data['scenario']), 'controller': str(data['controller']),
                'fall_time': None if fall is None else float(fall),
                'fall_reason': str(data['fall_reason']),
                'step': None if step is None else StepWindow(**step),
                'tracking_window': None if window is None else (float(window[0]),
                                                                float(window[1])),
                'link_lengths': (float(l1), float(l2)),
                'extra': {str(k): str(v) for k, v in data['extra'].items()}}
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise BagError(f'{where}: malformed run info ({type(error).__name__}: {error})') from None


def read_metadata(folder: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag folder's metadata.yaml."""
    if not folder.exists():
        raise BagError(f'no such bag: {folder}')
    path = folder / 'metadata.yaml'
    if not path.is_file():
        raise BagError(f'{folder} is not a rosbag2 bag (a folder with metadata.yaml)')
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise BagError(f'{path}: cannot read: {error}') from None
    info = data.get('rosbag2_bagfile_information') if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{path}: no rosbag2_bagfile_information mapping: not a rosbag2 bag')
    return info


@contextmanager
def open_bag(folder: Path) -> Iterator[AnyReader]:
    """An open rosbags reader of the bag folder ``folder``; BagError if it is not a bag."""
    read_metadata(folder)
    reader = AnyReader([folder], default_typestore=balancer_typestore())
    try:
        reader.open()
    except (AnyReaderError, OSError) as error:
        raise BagError(f'{folder}: cannot read the bag: {error}') from None
    try:
        yield reader
    finally:
        reader.close()


@dataclass
class TopicSamples:
    """The column values one topic carried, and the header stamps (ns) they were stamped with."""

    stamps: list[int] = field(default_factory=list)
    columns: dict[str, list[float]] = field(default_factory=dict)

    def add(self, stamp: int, values: dict[str, float]) -> None:
        """Append one message's values."""
        self.stamps.append(stamp)
        for name, value in values.items():
            self.columns.setdefault(name, []).append(value)

    def held(self, name: str, at: npt.NDArray[np.int64]) -> FloatArray:
        """Column ``name`` at stamps ``at`` (zero-order hold; NaN before the first message)."""
        if not self.stamps:
            return np.full(len(at), np.nan)
        stamps = np.asarray(self.stamps, dtype=np.int64)
        order = np.argsort(stamps, kind='stable')
        values = np.asarray(self.columns[name], dtype=np.float64)[order]
        index = np.searchsorted(stamps[order], at, side='right') - 1
        return np.where(index >= 0, values[np.clip(index, 0, None)], np.nan)


def read_trace_bag(folder: Path) -> Trace:
    """Rebuild a Trace from a bag of :data:`REQUIRED_TOPICS` (one row per /joint_states message)."""
    with open_bag(folder) as reader:
        missing = [topic for topic in REQUIRED_TOPICS if topic not in reader.topics]
        if missing:
            raise BagError(f'{folder}: the bag lacks topic(s) {", ".join(missing)} '
                           f'(it has {", ".join(sorted(reader.topics)) or "none"})')
        info_text = run_info_text(reader)
        fall: tuple[float, str] | None = None
        samples = {topic: TopicSamples() for topic in REQUIRED_TOPICS}
        wanted = [c for c in reader.connections if c.topic in REQUIRED_TOPICS]
        for connection, _, raw in reader.messages(connections=wanted):
            message: Any = reader.deserialize(raw, connection.msgtype)
            topic = connection.topic
            stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
            if topic in JOINT_TOPICS:
                samples[topic].add(stamp, joint_values(message, JOINT_TOPICS[topic], topic))
            else:
                samples[topic].add(stamp, {
                    column: float(getattr(message, name, 0.0) if name in NEWER_FIELDS
                                  else getattr(message, name))
                    for name, column in SCALAR_TOPICS[topic]})
            if topic == PLANT_STATUS and message.fallen and fall is None:
                fall = (float(message.sim_time), str(message.fall_reason))
    meta = parse_run_info(info_text, str(folder)) if info_text is not None else {}
    if not meta and fall is not None:
        meta = {'fall_time': fall[0], 'fall_reason': fall[1]}
    rows = np.asarray(samples[JOINT_STATES].stamps, dtype=np.int64)
    # A row is complete once the plant's status for it is in: a bag cut short (a stop, a kill)
    # can end between a step's joint states and its status.
    statuses = samples[PLANT_STATUS].stamps
    rows = rows[rows <= max(statuses)] if statuses else rows[:0]
    values: dict[str, Any] = {name: samples[topic].held(name, rows)
                              for name, topic in COLUMN_SOURCES.items()}
    return Trace(**values, **meta)


def joint_values(message: Any, columns: JointColumns, topic: str) -> dict[str, float]:
    """Trace column values of one JointState message, found by joint name."""
    names = list(message.name)
    values: dict[str, float] = {}
    for joint_index, joint in enumerate(columns.joints):
        if joint not in names:
            raise BagError(f'{topic}: joint {joint!r} missing from a message (names {names})')
        index = names.index(joint)
        for field_name, cols in columns.fields():
            column = cols[joint_index] if joint_index < len(cols) else ''
            if not column:
                continue
            array = getattr(message, field_name)
            if index >= len(array):
                raise BagError(f'{topic}: {field_name} has no value for joint {joint!r}')
            values[column] = float(array[index])
    return values


def run_info_text(reader: AnyReader) -> str | None:
    """The JSON of the bag's first /run_info message, or None without one."""
    connections = [c for c in reader.connections if c.topic == RUN_INFO]
    if not connections:  # rosbags reads every topic when given no connections
        return None
    for connection, _, raw in reader.messages(connections=connections):
        message: Any = reader.deserialize(raw, connection.msgtype)
        return str(message.data)
    return None


@dataclass(frozen=True)
class Rejection:
    """An input a node refused, from /diagnostics (a status at level ERROR), or a streak of them.

    The nodes report a streak of identical per-step refusals only now and then, each with its
    ``count`` so far (balancer_plant.ros.Rejections); a streak is one Rejection here.
    """

    time: float
    """Sim time (s) of the first report: the bag's log time (the latest /clock then)."""
    name: str
    """'<node>/<input>', e.g. 'controller/balance_setpoint'."""
    message: str
    """The reason."""
    values: dict[str, str]
    """The status' key/values: what was refused, what was kept, ..."""
    count: int = 1

    def line(self) -> str:
        """One line for a person: where, when, why, what was kept, how many in a row."""
        kept = f' (kept: {self.values["kept"]})' if 'kept' in self.values else ''
        times = f' [{self.count} in a row]' if self.count > 1 else ''
        return f'{self.name} at t = {self.time:.3f} s: {self.message}{kept}{times}'


def read_rejections(folder: Path) -> list[Rejection]:
    """The refused inputs a bag holds on /diagnostics, in time order (none without the topic)."""
    with open_bag(folder) as reader:
        connections = [c for c in reader.connections if c.topic == DIAGNOSTICS]
        if not connections:  # rosbags reads every topic when given no connections
            return []
        rejections: list[Rejection] = []
        streaks: dict[str, int] = {}
        for connection, timestamp, raw in reader.messages(connections=connections):
            message: Any = reader.deserialize(raw, connection.msgtype)
            for status in message.status:
                if int(status.level) != DIAGNOSTIC_ERROR:
                    continue
                values = {str(item.key): str(item.value) for item in status.values}
                count = int(values.get('count', '1'))
                name = str(status.name)
                if count > 1 and name in streaks:  # a later report of the same streak
                    index = streaks[name]
                    rejections[index] = replace(rejections[index], count=count)
                    continue
                streaks[name] = len(rejections)
                rejections.append(Rejection(timestamp / 1e9, name, str(status.message), values,
                                            count))
    return rejections


def bag_info(folder: Path) -> str:
    """What ``ros2 bag info`` shows: files, size, storage, duration, start, end, topics; the run."""
    metadata = read_metadata(folder)
    with open_bag(folder) as reader:
        count = reader.message_count
        start, end = (reader.start_time, reader.end_time - 1) if count else (0, 0)
        info = run_info_text(reader)
        topics = sorted(reader.topics.items())
    size = sum(path.stat().st_size for path in folder.iterdir() if path.is_file())
    lines = [f'bag:       {folder}',
             f'files:     {", ".join(map(str, metadata.get("relative_file_paths", [])))}',
             f'size:      {size / 2**20:.3f} MiB ({size} bytes)',
             f'storage:   {metadata.get("storage_identifier", "?")}',
             f'duration:  {(end - start) / 1e9:.9f} s',
             f'start:     {format_stamp(start)}',
             f'end:       {format_stamp(end)}',
             f'messages:  {count}']
    if info is not None:
        meta = parse_run_info(info, str(folder))
        fell = (f', fell at {meta["fall_time"]:.3f} s: {meta["fall_reason"]}'
                if meta['fall_time'] is not None else '')
        lines.append(f'run:       scenario {meta["scenario"]!r}, controller '
                     f'{meta["controller"]!r}{fell}')
    width = max((len(topic) for topic, _ in topics), default=0)
    type_width = max((len(str(topic_info.msgtype)) for _, topic_info in topics), default=0)
    lines.append(f'topics:    {len(topics)}')
    lines.extend(f'  {topic:<{width}}  {topic_info.msgtype!s:<{type_width}}  '
                 f'{topic_info.msgcount:>8} msgs' for topic, topic_info in topics)
    rejections = read_rejections(folder)
    lines.append(f'rejections: {sum(r.count for r in rejections)} (inputs the nodes refused, '
                 f'from {DIAGNOSTICS})')
    lines.extend(f'  {rejection.line()}' for rejection in rejections)
    return '\n'.join(lines)


def format_stamp(ns: int) -> str:
    """A bag time: seconds (sim time starts at 0) and the UTC date it stands for as wall time."""
    date = datetime.fromtimestamp(ns / 1e9, timezone.utc).isoformat(timespec='milliseconds')
    return f'{ns / 1e9:.9f} s ({date})'


def export_csv(folder: Path, out_dir: Path) -> list[Path]:
    """One CSV per topic in ``out_dir``: log time, then every message field flattened."""
    with open_bag(folder) as reader:
        tables: dict[str, list[dict[str, object]]] = {topic: [] for topic in reader.topics}
        for connection, timestamp, raw in reader.messages():
            row: dict[str, object] = {'timestamp_ns': timestamp}
            flatten('', reader.deserialize(raw, connection.msgtype), row, reader.typestore)
            tables[connection.topic].append(row)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BagError(f'cannot create {out_dir}: {error.strerror}') from None
    paths = []
    for topic, rows in sorted(tables.items()):
        path = out_dir / f'{topic.strip("/").replace("/", ".") or "root"}.csv'
        columns = list(dict.fromkeys(key for row in rows for key in row)) or ['timestamp_ns']
        with path.open('w', newline='', encoding='utf-8') as stream:
            writer = csv.DictWriter(stream, fieldnames=columns, restval='')
            writer.writeheader()
            writer.writerows(rows)
        paths.append(path)
    return paths


def flatten(prefix: str, value: object, out: dict[str, object], store: Typestore) -> None:
    """Message fields (constants left out) as dotted names, sequences indexed: position[1]."""
    msgtype = getattr(value, '__msgtype__', None)
    if isinstance(msgtype, str):
        for name, _ in store.fielddefs[msgtype][1]:
            flatten(f'{prefix}.{name}' if prefix else name, getattr(value, name), out, store)
    elif isinstance(value, (list, tuple, np.ndarray)):
        for index, item in enumerate(value.tolist() if isinstance(value, np.ndarray) else value):
            flatten(f'{prefix}[{index}]', item, out, store)
    else:
        out[prefix] = value.item() if isinstance(value, np.generic) else value
