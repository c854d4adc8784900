"""The bringup's recorder: raw subscriptions to every graph topic, CDR bytes into an MCAP bag.

Lives in the bringup process (a separate recorder process costs throughput on 2 cores). Log times
are the sim time of the latest /clock; read_trace_bag uses the header stamps, as for any bag.
"""

from __future__ import annotations

import importlib
from collections import Counter
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import StoragePlugin, Writer

from balancer_bringup_scripts.bag import LATCHED, RUN_INFO_KEY, BagError
from balancer_bringup_scripts.bag_types import balancer_typestore
from balancer_bringup_scripts.topics import (
    BALANCE_SETPOINT,
    CLOCK,
    GRAPH_TOPIC_TYPES,
    HIP_TRAJECTORY,
    PLANT_STATUS,
    RUN_INFO,
)
from balancer_plant.node_support import SCHEDULE_QOS, stamp_to_ns

RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20_000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Per-step topics: a deep reader queue, so a recorder that falls behind loses nothing."""


def message_class(msgtype: str) -> Any:
    """The rclpy message class of a rosbag2 type name such as 'sensor_msgs/msg/JointState'."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


class Recorder(Node):
    """Writes every message of the graph's topics into an open rosbags Writer."""

    def __init__(self, folder: Path, name: str = 'recorder', **kwargs: object) -> None:
        super().__init__(name, **kwargs)  # type: ignore[arg-type]
        if folder.exists():
            raise BagError(f'bag folder {folder} exists already; choose a new one')
        folder.parent.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        self.store = balancer_typestore()
        self.writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.counts: Counter[str] = Counter()
        self.sim_ns = 0
        self.last_status: Any = None
        self.fall: Any = None
        self.connections = {}
        self._status_type = message_class(GRAPH_TOPIC_TYPES[PLANT_STATUS])
        self._clock_type = message_class(GRAPH_TOPIC_TYPES[CLOCK])
        for topic, msgtype in GRAPH_TOPIC_TYPES.items():
            if topic == RUN_INFO:
                continue
            latched = topic in (BALANCE_SETPOINT, HIP_TRAJECTORY)
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.store,
                offered_qos_profiles=[LATCHED] if latched else [])
            self.create_subscription(message_class(msgtype), topic, self._writer_for(topic),
                                     SCHEDULE_QOS if latched else RECORD_QOS, raw=True)

    def _writer_for(self, topic: str) -> Any:
        connection = self.connections[topic]

        def record(raw: bytes) -> None:
            if topic == CLOCK:
                self.sim_ns = stamp_to_ns(deserialize_message(raw, self._clock_type).clock)
            elif topic == PLANT_STATUS:
                status = deserialize_message(raw, self._status_type)
                self.last_status = status
                if status.fallen and self.fall is None:
                    self.fall = status
            self.writer.write(connection, self.sim_ns, bytes(raw))
            self.counts[topic] += 1
        return record

    def close(self, run_info: str) -> Path:
        """Write the run's /run_info message and metadata, and close the bag."""
        connection = self.writer.add_connection(RUN_INFO, GRAPH_TOPIC_TYPES[RUN_INFO],
                                                typestore=self.store,
                                                offered_qos_profiles=[LATCHED])
        message = self.store.types[GRAPH_TOPIC_TYPES[RUN_INFO]](data=run_info)
        self.writer.write(connection, 0, self.store.serialize_cdr(message,
                                                                  GRAPH_TOPIC_TYPES[RUN_INFO]))
        self.writer.set_custom_data(RUN_INFO_KEY, run_info)
        self.writer.close()
        return self.folder
