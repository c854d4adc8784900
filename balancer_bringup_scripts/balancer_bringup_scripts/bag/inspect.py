"""Looking into a bag: the inputs the nodes refused (/diagnostics), what `ros2 bag info` shows,
and a streamed CSV export.
"""

from __future__ import annotations

import contextlib
import csv
from collections import Counter
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys.store import Typestore

from balancer_bringup_scripts.bag.layout import BagError, parse_run_info
from balancer_bringup_scripts.bag.read import open_bag, read_metadata, run_info_text
from balancer_plant.timebase import ns_to_seconds
from balancer_plant.topics import (
    DIAGNOSTICS,
)

DIAGNOSTIC_ERROR = 2
"""diagnostic_msgs/DiagnosticStatus level ERROR: the level of a refused input."""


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
                rejections.append(Rejection(ns_to_seconds(timestamp), name,
                                            str(status.message), values, count))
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
             f'duration:  {ns_to_seconds(end - start):.9f} s',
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
    date = datetime.fromtimestamp(ns_to_seconds(ns), timezone.utc)
    return f'{ns_to_seconds(ns):.9f} s ({date.isoformat(timespec="milliseconds")})'


MAX_EXPORT_FIELDS = 1024
"""Most fields one message may flatten to in an export (a JointState of the graph has 8, a
/diagnostics array a few dozen): a longer one, such as a stranger's JointState with 200 000
names, is left out and counted, so the CSV stays proportional to the run's steps."""


MAX_EXPORT_COLUMNS = 4096
"""Most columns one topic's CSV may get over all its messages (left-out messages are counted)."""


class _TooWideError(Exception):
    """A message flattens to more than MAX_EXPORT_FIELDS fields."""


def export_csv(folder: Path, out_dir: Path) -> list[Path]:
    """One CSV per topic in ``out_dir``: log time, then every message field flattened.

    Streamed in two passes (the columns of each topic, then the rows), so memory stays bounded
    whatever the bag's size; a message too wide to be the graph's own is left out, and the
    count of those is returned in a ``skipped.txt`` beside the CSVs.
    """
    columns: dict[str, dict[str, None]] = {}
    skipped: Counter[str] = Counter()
    with open_bag(folder) as reader:
        for topic in reader.topics:
            columns[topic] = {'timestamp_ns': None}
        for connection, _, raw in reader.messages():
            keys = _flat_row(reader, connection, raw, 0)
            topic_columns_ = columns[connection.topic]
            if keys is None or len(topic_columns_.keys() | keys.keys()) > MAX_EXPORT_COLUMNS:
                continue
            topic_columns_.update(dict.fromkeys(keys))
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BagError(f'cannot create {out_dir}: {error.strerror}') from None
    paths = {topic: out_dir / f'{topic.strip("/").replace("/", ".") or "root"}.csv'
             for topic in columns}
    try:
        with contextlib.ExitStack() as files:
            writers = {}
            for topic, path in paths.items():
                stream = files.enter_context(path.open('w', newline='', encoding='utf-8'))
                writers[topic] = csv.DictWriter(stream, fieldnames=list(columns[topic]),
                                                restval='')
                writers[topic].writeheader()
            with open_bag(folder) as reader:
                for connection, timestamp, raw in reader.messages():
                    row = _flat_row(reader, connection, raw, timestamp)
                    if row is None or not row.keys() <= columns[connection.topic].keys():
                        skipped[connection.topic] += 1
                        continue
                    writers[connection.topic].writerow(row)
            if skipped:
                note = out_dir / 'skipped.txt'
                note.write_text(''.join(f'{topic}: {count} message(s) too wide or malformed to '
                                        f'be the graph\'s own, left out\n'
                                        for topic, count in sorted(skipped.items())),
                                encoding='utf-8')
                paths['skipped'] = note
    except OSError as error:
        raise BagError(f'cannot write the CSV files in {out_dir}: {error.strerror}') from None
    return [paths[topic] for topic in sorted(paths)]


def _flat_row(reader: AnyReader, connection: Any, raw: bytes, timestamp: int
              ) -> dict[str, object] | None:
    """A message as a flat CSV row, or None if it does not decode or is too wide."""
    row: dict[str, object] = {'timestamp_ns': timestamp}
    try:
        flatten('', reader.deserialize(raw, connection.msgtype), row, reader.typestore)
    except (_TooWideError, ValueError, TypeError, IndexError, KeyError):
        return None
    return row


def flatten(prefix: str, value: object, out: dict[str, object], store: Typestore) -> None:
    """Message fields (constants left out) as dotted names, sequences indexed: position[1]."""
    msgtype = getattr(value, '__msgtype__', None)
    if isinstance(msgtype, str):
        for name, _ in store.fielddefs[msgtype][1]:
            flatten(f'{prefix}.{name}' if prefix else name, getattr(value, name), out, store)
    elif isinstance(value, (list, tuple, np.ndarray)):
        if len(out) + len(value) > MAX_EXPORT_FIELDS:
            raise _TooWideError
        for index, item in enumerate(value.tolist() if isinstance(value, np.ndarray) else value):
            flatten(f'{prefix}[{index}]', item, out, store)
    else:
        if len(out) >= MAX_EXPORT_FIELDS:
            raise _TooWideError
        out[prefix] = value.item() if isinstance(value, np.generic) else value
