"""Reading a bag back: its metadata, an open reader, and the Trace rebuilt from the plant's own
messages (one row per step the plant reported; strangers' and malformed messages counted).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml
from rosbags.highlevel import AnyReader, AnyReaderError

from balancer_bringup_scripts.bag.layout import (
    COLUMN_SOURCES,
    JOINT_TOPICS,
    NEWER_FIELDS,
    REQUIRED_TOPICS,
    SCALAR_TOPICS,
    BagError,
    JointColumns,
    parse_run_info,
)
from balancer_bringup_scripts.bag.typestore import balancer_typestore
from balancer_bringup_scripts.trace import FloatArray, Trace
from balancer_plant.timebase import join_ns
from balancer_plant.topics import (
    JOINT_STATES,
    PLANT_STATUS,
    RUN_INFO,
)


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

    seen: set[int] = field(default_factory=set)

    def add(self, stamp: int, values: dict[str, float]) -> bool:
        """Append one message's values; False (and nothing kept) for a second message with the
        same stamp: one step has one message per topic, the first recorded."""
        if stamp in self.seen:
            return False
        self.seen.add(stamp)
        self.stamps.append(stamp)
        for name, value in values.items():
            self.columns.setdefault(name, []).append(value)
        return True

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
        ignored: Counter[str] = Counter()
        wanted = [c for c in reader.connections if c.topic in REQUIRED_TOPICS]
        for connection, _, raw in reader.messages(connections=wanted):
            topic = connection.topic
            try:
                message: Any = reader.deserialize(raw, connection.msgtype)
                stamp = join_ns(message.header.stamp.sec, message.header.stamp.nanosec)
                if topic in JOINT_TOPICS:
                    carried = joint_values(message, JOINT_TOPICS[topic], topic)
                else:
                    carried = {column: float(getattr(message, name, 0.0) if name in NEWER_FIELDS
                                            else getattr(message, name))
                              for name, column in SCALAR_TOPICS[topic]}
            except (BagError, ValueError, TypeError, AttributeError, IndexError):
                ignored[f'{topic} (malformed)'] += 1  # a stranger's or a refused message
                continue
            if not samples[topic].add(stamp, carried):
                ignored[f'{topic} (a second message for one step)'] += 1
                continue
            if topic == PLANT_STATUS and message.fallen and fall is None:
                fall = (float(message.sim_time), str(message.fall_reason))
    meta = parse_run_info(info_text, str(folder)) if info_text is not None else {}
    if not meta and fall is not None:
        meta = {'fall_time': fall[0], 'fall_reason': fall[1]}
    rows = np.asarray(samples[JOINT_STATES].stamps, dtype=np.int64)
    # A row is a step the plant integrated: its joint states and its status (same stamp). A bag
    # cut short (a stop, a kill) can end between the two; a stranger's message at a stamp that
    # is no step of the plant's is not a row.
    statuses = np.asarray(samples[PLANT_STATUS].stamps, dtype=np.int64)
    on_steps = np.isin(rows, statuses)
    last = statuses.max() if len(statuses) else -1
    stray = int(np.count_nonzero(~on_steps & (rows < last)))
    if stray:
        ignored[f'{JOINT_STATES} (not at a step of the plant)'] += stray
    rows = np.sort(rows[on_steps])
    values: dict[str, Any] = {name: samples[topic].held(name, rows)
                              for name, topic in COLUMN_SOURCES.items()}
    trace = Trace(**values, **meta)
    if ignored:
        trace.extra['ignored_messages'] = ', '.join(f'{count} on {what}'
                                                    for what, count in sorted(ignored.items()))
    return trace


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
