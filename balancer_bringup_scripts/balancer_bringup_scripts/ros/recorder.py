"""The bringup's recorder: raw subscriptions to every graph topic, CDR bytes into an MCAP bag.

Lives in the bringup process (a separate recorder process costs throughput on 2 cores). A
per-step message's log time is its own stamp (the sim time it belongs to), read from the CDR
bytes without deserialising; markers, setpoints, trajectories and /diagnostics (whose stamps
are not the step's) take the latest step's. Only
the last /plant_status is deserialised, when the bringup asks for it: nothing per message but a
copy into the bag.
"""

from __future__ import annotations

import importlib
import struct
from collections import Counter
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from std_msgs.msg import UInt64

from balancer_bringup_scripts.bag import LATCHED, RUN_INFO_KEY, BagError
from balancer_bringup_scripts.bag.typestore import balancer_typestore
from balancer_bringup_scripts.disk_guard import DiskGuard
from balancer_plant.ros.qos import LATEST_QOS, subscribe_schedule
from balancer_plant.run_token import TOKEN_TOPICS, carries
from balancer_plant.timebase import join_ns
from balancer_plant.topics import (
    BALANCE_SETPOINT,
    DIAGNOSTICS,
    GRAPH_TOPIC_TYPES,
    HIP_TRAJECTORY,
    PLANT_STATUS,
    RECORDER_PROGRESS,
    RECORDER_PROGRESS_EVERY,
    ROBOT_MARKERS,
    RUN_INFO,
    STEP_TOPICS,
)

RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20_000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Per-step topics: a deep reader queue, so a recorder that falls behind loses nothing."""


LOGGED_AT_ARRIVAL = frozenset({ROBOT_MARKERS, BALANCE_SETPOINT, HIP_TRAJECTORY, DIAGNOSTICS})
"""Topics logged at the latest step's time: no stamp (markers), one that names when the reference
takes effect rather than when it was sent, or one on the node's wall clock (diagnostics)."""
MARKER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
"""/robot_markers: the plant's publisher is volatile, which a transient-local reader refuses."""
_STAMP = {0: struct.Struct('>iI'), 1: struct.Struct('<iI')}
"""sec, nanosec after the 4-byte CDR encapsulation header, by its endianness byte."""


def cdr_stamp_ns(raw: bytes) -> int:
    """The stamp (ns) of a CDR message that begins with a Header or a Time, such as /clock."""
    sec, nanosec = _STAMP[raw[1] & 1].unpack_from(raw, 4)
    return join_ns(sec, nanosec)


def message_class(msgtype: str) -> Any:
    """The rclpy message class of a rosbag2 type name such as 'sensor_msgs/msg/JointState'."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


class Recorder(Node):
    """Writes every message of the graph's topics into an open rosbags Writer.

    Without a folder it records nothing and follows /plant_status alone (the bringup's
    ``--no-bag``: the end of the run is still known, the cost of recording is not paid).
    """

    def __init__(self, folder: Path | None, name: str = 'recorder', run_token: str = '',
                 **kwargs: object) -> None:
        super().__init__(name, **kwargs)  # type: ignore[arg-type]
        self.folder = folder
        self.run_token = run_token.encode()
        """With a token, per-step messages without it (a stranger's) are neither recorded nor
        followed, only counted in ``counts['foreign ' + topic]``."""
        self.store = balancer_typestore()
        self.writer: Writer | None = None
        self.guard: DiskGuard | None = None
        """Stops the recording before the disk is full (see :attr:`stopped`)."""
        if folder is not None:
            if folder.exists():
                raise BagError(f'bag folder {folder} exists already; choose a new one')
            folder.parent.mkdir(parents=True, exist_ok=True)
            try:
                self.guard = DiskGuard(folder)
            except OSError as error:
                raise BagError(f'--bag: {error.strerror}') from None
            self.writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
        self.counts: Counter[str] = Counter()
        self.sim_ns = 0
        """The latest per-step stamp recorded (ns): the log time of LOGGED_AT_ARRIVAL topics."""
        self.connections = {}
        self._status_type = message_class(GRAPH_TOPIC_TYPES[PLANT_STATUS])
        self._status_raw: bytes | None = None
        self._status: Any = None
        if self.writer is None:
            self.create_subscription(self._status_type, PLANT_STATUS, self._follow_status,
                                     RECORD_QOS, raw=True)
            return
        self.progress_pub = self.create_publisher(UInt64, RECORDER_PROGRESS, LATEST_QOS)
        for topic, msgtype in GRAPH_TOPIC_TYPES.items():
            if topic == RUN_INFO:
                continue
            latched = topic in (BALANCE_SETPOINT, HIP_TRAJECTORY)
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.store,
                offered_qos_profiles=[LATCHED] if latched else [])
            if latched:  # publishers of either durability (balancer-cmd, ros2 topic pub)
                subscribe_schedule(self, message_class(msgtype), topic, self._writer_for(topic),
                                   raw=True)
                continue
            qos = MARKER_QOS if topic == ROBOT_MARKERS else RECORD_QOS
            self.create_subscription(message_class(msgtype), topic, self._writer_for(topic), qos,
                                     raw=True)

    def _follow_status(self, raw: bytes) -> None:
        """Keep the latest /plant_status (raw: deserialised only when asked) and count it."""
        if self.run_token and not carries(raw, self.run_token):
            self.counts[f'foreign {PLANT_STATUS}'] += 1
            return
        self._status_raw = raw
        self.counts[PLANT_STATUS] += 1

    @property
    def last_status(self) -> Any:
        """The latest /plant_status message (deserialised on demand), or None before the first."""
        raw = self._status_raw
        if raw is not None and (self._status is None or self._status[0] is not raw):
            self._status = (raw, deserialize_message(raw, self._status_type))
        return None if self._status is None else self._status[1]

    @property
    def fall(self) -> Any:
        """The /plant_status that reported the fall, or None: the plant's last one, if fallen."""
        status = self.last_status
        return status if status is not None and status.fallen else None

    @property
    def steps(self) -> int:
        """Steps the plant integrated, by its last /plant_status: a fall or fault report names
        the step that was not integrated, any other status the step that was."""
        status = self.last_status
        if status is None:
            return 0
        return int(status.step) + (0 if status.fallen or status.fault else 1)

    @property
    def stopped(self) -> str:
        """Why the recording stopped before the run's end ('' if it did not): a full disk."""
        return '' if self.guard is None else self.guard.full

    def _writer_for(self, topic: str) -> Any:
        connection = self.connections[topic]
        assert self.writer is not None
        assert self.guard is not None
        write_bag = self.writer.write
        guard = self.guard
        counts = self.counts

        def write(connection: Any, ns: int, raw: bytes) -> None:
            if guard.room():
                try:
                    write_bag(connection, ns, raw)
                except OSError as error:  # the guard's margin was not enough: say so, stop
                    guard.full = f'cannot write the bag: {error.strerror or error}'

        if topic in LOGGED_AT_ARRIVAL:
            def record(raw: bytes) -> None:
                write(connection, self.sim_ns, raw)
                counts[topic] += 1
        elif topic == PLANT_STATUS:
            def record(raw: bytes) -> None:
                self.sim_ns = cdr_stamp_ns(raw)
                write(connection, self.sim_ns, raw)
                self._follow_status(raw)
                if counts[PLANT_STATUS] % RECORDER_PROGRESS_EVERY == 0:
                    self.publish_progress()
        else:
            last = [b'']

            def record(raw: bytes) -> None:
                if raw == last[0]:  # sent again (the plant's resend_after, and its answers)
                    counts[f'repeated {topic}'] += 1
                    return
                last[0] = raw
                self.sim_ns = cdr_stamp_ns(raw)
                write(connection, self.sim_ns, raw)
                counts[topic] += 1
        token = self.run_token
        if not token or topic not in TOKEN_TOPICS:
            return record
        foreign = f'foreign {topic}'

        def record_own(raw: bytes) -> None:
            if carries(raw, token):
                record(raw)
            else:
                counts[foreign] += 1
        return record_own

    def publish_progress(self) -> None:
        """Tell a lockstep plant how many steps the bag holds of every per-step topic."""
        self.progress_pub.publish(UInt64(data=min(self.counts[t] for t in STEP_TOPICS)))

    def close(self, run_info: str) -> Path | None:
        """Write the run's /run_info message and metadata, and close the bag (if recording)."""
        if self.writer is None:
            return None
        assert self.guard is not None
        self.guard.release()
        try:
            self._close_bag(run_info)
        except OSError as error:
            raise BagError(f'{self.folder}: the bag could not be closed ({error.strerror}); '
                           f'balancer-bag repair {self.folder} recovers what it holds') from None
        return self.folder

    def _close_bag(self, run_info: str) -> None:
        """Write /run_info, the summary and metadata.yaml."""
        assert self.writer is not None
        connection = self.writer.add_connection(RUN_INFO, GRAPH_TOPIC_TYPES[RUN_INFO],
                                                typestore=self.store,
                                                offered_qos_profiles=[LATCHED])
        message = self.store.types[GRAPH_TOPIC_TYPES[RUN_INFO]](data=run_info)
        self.writer.write(connection, 0, self.store.serialize_cdr(message,
                                                                  GRAPH_TOPIC_TYPES[RUN_INFO]))
        self.writer.set_custom_data(RUN_INFO_KEY, run_info)
        self.writer.close()
