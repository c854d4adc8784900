"""Repairing a bag whose recorder died: keep every complete message, rebuild a rosbag2 folder.

A recorder killed hard (SIGKILL, power loss) leaves an MCAP file with no summary or footer and
usually no metadata.yaml. The messages it had flushed are intact records in the file, so a
streaming read recovers them up to the first incomplete record; ``repair_bag`` writes them into a
fresh, complete MCAP with its metadata.yaml (schemas, topics, counts, the run description), and
keeps the damaged file beside it as ``*.mcap.damaged``.
"""

from __future__ import annotations

import contextlib
import re
import shutil
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from balancer_bringup_scripts.bag.layout import RUN_INFO_KEY, BagError
from balancer_bringup_scripts.bag.typestore import balancer_typestore
from balancer_plant.topics import RUN_INFO, TOPIC_TYPES


@dataclass
class Salvage:
    """What a streaming read recovered from a damaged MCAP file."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    stopped: str = ''
    """Why the read stopped before the end of a complete file ('' if it reached the end)."""


def salvage_mcap(path: Path) -> Salvage:
    """Every complete schema, channel and message record of ``path``, in file order."""
    found = Salvage()
    with path.open('rb') as stream:
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Schema):
                    found.schemas[record.id] = record
                elif isinstance(record, Channel):
                    found.channels[record.id] = record
                elif isinstance(record, Message):
                    found.messages.append(record)
        except (McapError, EOFError, ValueError, struct.error) as error:  # a cut record
            found.stopped = f'{type(error).__name__} {error}'.strip()
    return found


def find_mcap(folder: Path) -> Path:
    """The bag's MCAP file (exactly one), or a BagError saying what is there instead."""
    if not folder.is_dir():
        raise BagError(f'{folder}: no such bag folder')
    files = sorted(folder.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'{folder}: expected one .mcap file, found {len(files)}')
    return files[0]


def repair_bag(folder: Path) -> str:
    """Rebuild ``folder`` as a complete rosbag2 MCAP bag from what its MCAP file still holds.

    Returns a one-paragraph report: messages kept per topic and where the read stopped.
    """
    source = find_mcap(folder)
    found = salvage_mcap(source)
    if not found.channels:
        raise BagError(f'{source}: no complete channel record: nothing to recover '
                       f'({found.stopped or "empty file"})')
    skipped: dict[str, str] = {}
    with tempfile.TemporaryDirectory(dir=folder.parent) as scratch:
        rebuilt = Path(scratch) / folder.name
        counts = write_salvage(found, rebuilt, skipped)
        damaged = keep_aside(source)
        metadata = folder / 'metadata.yaml'
        if metadata.exists():
            keep_aside(metadata)
        for item in rebuilt.iterdir():
            shutil.move(str(item), folder / item.name)
    lines = [f'repaired {folder}: kept {sum(counts.values())} messages '
             f'({found.stopped or "the file was complete"}); damaged file kept as {damaged.name}']
    lines += [f'  {topic:28s} {count:8d} msgs' for topic, count in sorted(counts.items())]
    lines += [f'  {topic:28s} skipped: {why}' for topic, why in sorted(skipped.items())]
    return '\n'.join(lines)


def keep_aside(path: Path) -> Path:
    """Rename ``path`` to ``<name>.damaged`` (``.damaged.2``, ... if taken): never over a file
    an earlier repair kept."""
    target = path.with_name(path.name + '.damaged')
    number = 1
    while target.exists() or target.is_symlink():
        number += 1
        target = path.with_name(f'{path.name}.damaged.{number}')
    path.rename(target)
    return target


def write_salvage(found: Salvage, folder: Path, skipped: dict[str, str] | None = None
                  ) -> dict[str, int]:
    """Write the salvaged records as a new rosbag2 bag; return the message count per topic.

    A channel whose schema cannot be read (not UTF-8, not a message definition) is left out and
    named in ``skipped`` with the reason; a /run_info message that does not parse is kept but
    not made the bag's run description.
    """
    skipped = {} if skipped is None else skipped
    writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
    store = balancer_typestore()
    counts: dict[str, int] = {}
    try:
        with writer:
            connections = {}
            for channel in found.channels.values():
                schema = found.schemas.get(channel.schema_id)
                if schema is None:
                    skipped[channel.topic] = f'its schema (id {channel.schema_id}) was not saved'
                    continue
                try:
                    typestore = typestore_with(store, schema)
                except (UnicodeDecodeError, ValueError, KeyError, TypeError) as error:
                    skipped[channel.topic] = f'unreadable schema {schema.name!r} ({error})'
                    continue
                connections[channel.id] = writer.add_connection(
                    channel.topic, schema.name, typestore=typestore,
                    serialization_format=channel.message_encoding)
                counts[channel.topic] = 0
            for message in found.messages:
                connection = connections.get(message.channel_id)
                if connection is None:
                    continue
                if connection.topic == RUN_INFO:
                    with contextlib.suppress(ValueError, KeyError, IndexError, struct.error):
                        writer.set_custom_data(RUN_INFO_KEY, run_info_text(message.data))
                writer.write(connection, message.log_time, message.data)
                counts[connection.topic] += 1
    except (WriterError, OSError) as error:
        raise BagError(f'cannot write the repaired bag {folder}: {error}') from None
    return counts


def typestore_with(store: Typestore, schema: Schema) -> Typestore:
    """``store``, with the schema's types registered from its embedded definition if unknown."""
    if schema.name not in store.types:
        sections = re.split(r'^=+\nMSG: (\S+)\n', schema.data.decode(), flags=re.MULTILINE)
        types: dict[str, Any] = dict(get_types_from_msg(sections[0], schema.name))
        for name, text in zip(sections[1::2], sections[2::2], strict=True):
            types.update(get_types_from_msg(text, name))
        store.register(types)
    return store


def run_info_text(cdr: bytes) -> str:
    """The text of the /run_info std_msgs/String message."""
    message = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(cdr, TOPIC_TYPES[RUN_INFO])
    return str(getattr(message, 'data', ''))
