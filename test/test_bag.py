"""Bags of a run: round trip through rosbags and mcap readers, metadata, CSV export, the CLI."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from balancer_bringup_scripts.bag import (
    RUN_INFO_KEY,
    BagError,
    bag_info,
    export_csv,
    read_trace_bag,
    write_trace_bag,
)
from balancer_bringup_scripts.bag.typestore import (
    MessageDefinitionError,
    balancer_typestore,
    msg_folder,
    msg_folder_candidates,
)
from balancer_bringup_scripts.bag.write import row_messages
from balancer_bringup_scripts.metrics import compute_metrics
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import SERIES, StepWindow, Trace
from balancer_plant.topics import (
    CONTROLLER_STATE,
    HIP_COMMAND,
    JOINT_NAMES,
    JOINT_STATES,
    PLANT_STATUS,
    RUN_INFO,
    TOPIC_TYPES,
)

CLI = Path(sys.executable).parent / 'balancer-bag'
ROW_TOPICS = [topic for topic in TOPIC_TYPES if topic != RUN_INFO]


@pytest.fixture(scope='module')
def trace() -> Trace:
    """A real closed-loop run, shortened: 301 rows of Fig. 3's straightening."""
    return simulate(load_scenario('straighten').with_overrides(duration=0.3))


@pytest.fixture(scope='module')
def bag(trace: Trace, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The trace written as a bag."""
    return write_trace_bag(trace, tmp_path_factory.mktemp('bags') / 'straighten')


def assert_same_trace(actual: Trace, expected: Trace) -> None:
    """Every column and every metadata field equal."""
    assert len(actual) == len(expected)
    for item in fields(Trace):
        got, want = getattr(actual, item.name), getattr(expected, item.name)
        if isinstance(want, np.ndarray):
            np.testing.assert_array_equal(got, want, err_msg=item.name)
        else:
            assert got == want, item.name


def test_read_trace_bag_rebuilds_the_trace(bag: Path, trace: Trace) -> None:
    assert_same_trace(read_trace_bag(bag), trace)


def test_metrics_of_the_bag_equal_those_of_the_run(bag: Path, trace: Trace) -> None:
    assert compute_metrics(read_trace_bag(bag)) == compute_metrics(trace)


def test_round_trip_keeps_a_fall_and_every_metadata_field(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    original = Trace.allocate(6, scenario='custom', controller='lqr', fall_time=0.006,
                              fall_reason='the hip touched the ground', link_lengths=(0.5, 0.7),
                              step=StepWindow(start=0.001, end=0.005, initial=-1.0, target=0.25),
                              tracking_window=(0.002, 0.004), extra={'encoder': '4096 cpr'})
    for name, _, _ in SERIES:
        getattr(original, name)[:] = rng.normal(size=6)
    original.t[:] = np.arange(6) * 0.001
    original.saturated[:] = [0, 1, 1, 0, 0, 1]
    original.late_commands[:] = [0, 0, 1, 1, 2, 2]  # counts, as the plant reports them
    original.missing_commands[:] = [1, 2, 2, 3, 4, 4]
    original.safe_state[:] = [0, 0, 0, 1, 1, 1]
    assert_same_trace(read_trace_bag(write_trace_bag(original, tmp_path / 'b')), original)


def test_anyreader_sees_every_topic_type_and_count(bag: Path, trace: Trace) -> None:
    with AnyReader([bag]) as reader:
        topics = reader.topics
        assert {topic: info.msgtype for topic, info in topics.items()} == TOPIC_TYPES
        assert {topic: info.msgcount for topic, info in topics.items()} == {
            **{topic: len(trace) for topic in ROW_TOPICS}, RUN_INFO: 1}
        connections = [c for c in reader.connections if c.topic == JOINT_STATES]
        stamps = []
        for connection, timestamp, raw in reader.messages(connections=connections):
            message: Any = reader.deserialize(raw, connection.msgtype)
            stamp = message.header.stamp.sec * 10**9 + message.header.stamp.nanosec
            assert stamp == timestamp
            assert list(message.name) == list(JOINT_NAMES)
            stamps.append(stamp)
    np.testing.assert_array_equal(stamps, np.round(trace.t * 1e9).astype(np.int64))


def test_mcap_reader_decodes_custom_types_from_the_embedded_schemas(bag: Path,
                                                                     trace: Trace) -> None:
    (mcap_file,) = bag.glob('*.mcap')
    values: dict[str, list[Any]] = {topic: [] for topic in TOPIC_TYPES}
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        for schema, channel, _, message in reader.iter_decoded_messages():
            assert schema is not None
            assert schema.encoding == 'ros2msg'
            assert channel.message_encoding == 'cdr'
            assert schema.name == TOPIC_TYPES[channel.topic]
            values[channel.topic].append(message)
    np.testing.assert_array_equal([m.value for m in values[HIP_COMMAND]], trace.torque)
    assert [m.mode for m in values[HIP_COMMAND]] == [0] * len(trace)
    assert [m.step for m in values[HIP_COMMAND]] == list(range(len(trace)))
    np.testing.assert_array_equal([m.q1_target for m in values[CONTROLLER_STATE]], trace.q1_ref)
    np.testing.assert_array_equal([m.sim_time for m in values[PLANT_STATUS]], trace.t)
    np.testing.assert_array_equal([m.position[1] for m in values[JOINT_STATES]], trace.q2)
    np.testing.assert_array_equal([m.effort[1] for m in values[JOINT_STATES]],
                                  [0.0, *trace.hip_torque[:-1]])  # applied up to the stamp
    np.testing.assert_array_equal([m.hip_torque for m in values[PLANT_STATUS]], trace.hip_torque)
    np.testing.assert_array_equal([m.q1_reference for m in values[PLANT_STATUS]], trace.q1_ref)
    assert json.loads(values[RUN_INFO][0].data)['scenario'] == trace.scenario


def test_metadata_yaml_is_rosbag2_version_9_with_the_run_info(bag: Path, trace: Trace) -> None:
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert [(bag / path).is_file() for path in info['relative_file_paths']] == [True]
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {**{topic: len(trace) for topic in ROW_TOPICS}, RUN_INFO: 1}
    assert info['message_count'] == sum(counts.values())
    assert info['duration']['nanoseconds'] == round(trace.t[-1] * 1e9)
    run = json.loads(info['custom_data'][RUN_INFO_KEY])
    assert (run['scenario'], run['controller'], run['link_lengths']) == (
        'straighten', trace.controller, list(trace.link_lengths))
    for topic in info['topics_with_message_count']:
        assert topic['topic_metadata']['type_description_hash'].startswith('RIHS01_')


def test_type_hashes_match_the_rosidl_generated_ones(bag: Path) -> None:
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    hashes = {t['topic_metadata']['type']: t['topic_metadata']['type_description_hash']
              for t in info['topics_with_message_count']}
    folder = msg_folder()
    custom = sorted(msgtype for msgtype in hashes if msgtype.startswith('balancer_msgs/'))
    assert len(custom) == 4
    for msgtype in custom:
        generated = json.loads((folder / f'{msgtype.rsplit("/", 1)[1]}.json').read_text())
        assert generated['type_hashes'][0] == {'type_name': msgtype,
                                               'hash_string': hashes[msgtype]}


def write_partial_bag(folder: Path, trace: Trace, *, skip: set[str],
                      thin: str = '', fall_at: int | None = None) -> None:
    """A bag as a recorder might leave it: some topics absent, one at half rate, a fall."""
    store = balancer_typestore()
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=store)
                       for topic, msgtype in TOPIC_TYPES.items() if topic not in skip}
        for topic, ns, message in row_messages(trace, store):
            if topic in skip:
                continue
            row: Any = message
            if topic == thin and row.step % 2:
                continue
            if topic == PLANT_STATUS and fall_at is not None and row.step >= fall_at:
                row.fallen, row.fall_reason = True, 'the tip of link 2 touched the ground'
            writer.write(connections[topic], ns, store.serialize_cdr(row, TOPIC_TYPES[topic]))


def test_a_recorded_bag_without_run_info_holds_samples_and_finds_the_fall(
        tmp_path: Path, trace: Trace) -> None:
    write_partial_bag(tmp_path / 'rec', trace, skip={RUN_INFO}, thin=CONTROLLER_STATE,
                      fall_at=200)
    rebuilt = read_trace_bag(tmp_path / 'rec')
    even = np.arange(len(trace)) // 2 * 2
    np.testing.assert_array_equal(rebuilt.torque, trace.torque[even])
    np.testing.assert_array_equal(rebuilt.q2, trace.q2)
    assert rebuilt.fall_time == trace.t[200]
    assert rebuilt.fall_reason == 'the tip of link 2 touched the ground'
    assert rebuilt.scenario == ''


def test_a_bag_without_the_expected_topics_is_refused(tmp_path: Path, trace: Trace) -> None:
    write_partial_bag(tmp_path / 'few', trace, skip={CONTROLLER_STATE, PLANT_STATUS})
    with pytest.raises(BagError, match=r'lacks topic\(s\) /controller_state, /plant_status'):
        read_trace_bag(tmp_path / 'few')


def test_not_a_bag_is_refused(tmp_path: Path) -> None:
    with pytest.raises(BagError, match='no such bag'):
        read_trace_bag(tmp_path / 'missing')
    with pytest.raises(BagError, match='not a rosbag2 bag'):
        bag_info(tmp_path)
    (tmp_path / 'metadata.yaml').write_text('just: text\n')
    with pytest.raises(BagError, match='rosbag2_bagfile_information'):
        export_csv(tmp_path, tmp_path / 'csv')


def test_writing_over_an_existing_folder_is_refused(bag: Path, trace: Trace) -> None:
    with pytest.raises(BagError, match='exists already'):
        write_trace_bag(trace, bag)


def test_export_csv_writes_one_flat_table_per_topic(bag: Path, trace: Trace,
                                                    tmp_path: Path) -> None:
    paths = export_csv(bag, tmp_path / 'csv')
    assert sorted(p.name for p in paths) == sorted(
        f'{topic.strip("/").replace("/", ".")}.csv' for topic in TOPIC_TYPES)
    with (tmp_path / 'csv' / 'joint_states.csv').open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == len(trace)
    assert list(rows[0])[:4] == ['timestamp_ns', 'header.stamp.sec', 'header.stamp.nanosec',
                                 'header.frame_id']
    assert (rows[0]['name[0]'], rows[0]['name[1]']) == JOINT_NAMES
    np.testing.assert_array_equal([float(r['position[0]']) for r in rows], trace.q1)
    with (tmp_path / 'csv' / 'hip_command.csv').open() as stream:
        header = next(csv.reader(stream))
    assert header == ['timestamp_ns', 'header.stamp.sec', 'header.stamp.nanosec',
                      'header.frame_id', 'mode', 'value', 'step', 'q2_reference']


def test_bag_info_lists_topics_counts_and_the_run(bag: Path, trace: Trace) -> None:
    text = bag_info(bag)
    assert 'storage:   mcap' in text
    assert f'duration:  {trace.t[-1]:.9f} s' in text
    assert f"scenario 'straighten', controller '{trace.controller}'" in text
    for topic, msgtype in TOPIC_TYPES.items():
        count = 1 if topic == RUN_INFO else len(trace)
        line = next(line for line in text.splitlines() if line.split()[:1] == [topic])
        assert line.split() == [topic, msgtype, str(count), 'msgs']


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    """Run the installed balancer-bag console script."""
    return subprocess.run([str(CLI), *args], capture_output=True, text=True, check=False)


def test_cli_info_and_export(bag: Path, tmp_path: Path) -> None:
    info = run_cli('info', str(bag))
    assert info.returncode == 0, info.stderr
    assert '/hip_command' in info.stdout
    export = run_cli('export', str(bag), '--csv', str(tmp_path / 'csv'))
    assert export.returncode == 0, export.stderr
    assert len(export.stdout.split()) == len(TOPIC_TYPES)
    assert all(Path(line).is_file() for line in export.stdout.split())


def test_cli_metrics_json_equals_the_metrics_of_the_run(bag: Path, trace: Trace,
                                                        tmp_path: Path) -> None:
    result = run_cli('metrics', str(bag), '--json', str(tmp_path / 'm.json'))
    assert result.returncode == 0, result.stderr
    assert 'settling time' in result.stdout
    assert json.loads((tmp_path / 'm.json').read_text()) == compute_metrics(trace).as_dict()


def test_cli_plot_writes_a_png(bag: Path, tmp_path: Path) -> None:
    result = run_cli('plot', str(bag), '--out', str(tmp_path))
    assert result.returncode == 0, result.stderr
    png = tmp_path / f'{bag.name}.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


@pytest.mark.parametrize(('args', 'message'), [
    (('info', 'NO_SUCH_BAG'), 'no such bag'),
    (('metrics', '.'), 'not a rosbag2 bag'),
    (('export', 'NO_SUCH_BAG', '--csv', 'x'), 'no such bag'),
])
def test_cli_bad_input_prints_an_error_and_exits_2(args: tuple[str, ...], message: str,
                                                  tmp_path: Path) -> None:
    result = subprocess.run([str(CLI), *args], capture_output=True, text=True, check=False,
                            cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith('error: ')
    assert message in result.stderr
    assert 'Traceback' not in result.stderr


def test_cli_metrics_of_a_bag_without_the_topics_exits_2(tmp_path: Path, trace: Trace) -> None:
    write_partial_bag(tmp_path / 'few', trace, skip={JOINT_STATES})
    result = run_cli('metrics', str(tmp_path / 'few'))
    assert result.returncode == 2
    assert result.stderr.startswith('error: ')
    assert '/joint_states' in result.stderr


def test_cli_write_simulates_into_a_new_bag_and_refuses_an_existing_one(tmp_path: Path) -> None:
    result = run_cli('write', 'straighten', str(tmp_path / 'w'), '--duration', '0.05')
    assert result.returncode == 0, result.stderr
    written = read_trace_bag(tmp_path / 'w')
    assert (len(written), written.scenario) == (51, 'straighten')
    again = run_cli('write', 'straighten', str(tmp_path / 'w'), '--duration', '0.05')
    assert again.returncode == 2
    assert 'exists already' in again.stderr


def test_a_run_that_fell_at_once_makes_an_empty_but_valid_bag(tmp_path: Path) -> None:
    original = Trace.allocate(0, scenario='drop', fall_time=0.0, fall_reason='the state is no '
                              'longer finite')
    assert_same_trace(read_trace_bag(write_trace_bag(original, tmp_path / 'empty')), original)


def test_msg_files_are_found_on_the_ament_prefix_path_first(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / 'share' / 'balancer_msgs' / 'msg'
    folder.mkdir(parents=True)
    (folder / 'HipCommand.msg').write_text('float64 value\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    assert msg_folder() == folder
    assert msg_folder_candidates()[-1] == Path(__file__).parents[1] / 'balancer_msgs' / 'msg'


def test_no_msg_files_anywhere_names_the_places_searched(monkeypatch: pytest.MonkeyPatch,
                                                         tmp_path: Path) -> None:
    monkeypatch.setattr('balancer_bringup_scripts.bag.typestore.msg_folder_candidates',
                        lambda: [tmp_path / 'nowhere'])
    with pytest.raises(MessageDefinitionError, match='nowhere'):
        msg_folder()


def write_spoofed_bag(folder: Path, trace: Trace) -> None:
    """The trace's bag as a recorder on a domain with a stranger: after each real step 100, a
    JointState of 200 000 names at a stamp between steps, one without the joints, a second
    /joint_states and /plant_status for step 100 with wrong values."""
    store = balancer_typestore()
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=store)
                       for topic, msgtype in TOPIC_TYPES.items()}

        def write(topic: str, ns: int, message: Any) -> None:
            writer.write(connections[topic], ns, store.serialize_cdr(message, TOPIC_TYPES[topic]))
        for topic, ns, message in row_messages(trace, store):
            write(topic, ns, message)
            row: Any = message
            if topic == PLANT_STATUS and row.step == 100:
                joints: Any = store.types[TOPIC_TYPES[JOINT_STATES]]
                header = row.header
                wide = joints(header=header, name=[f'j{i}' for i in range(200_000)],
                              position=np.zeros(200_000), velocity=np.zeros(0),
                              effort=np.zeros(0))
                write(JOINT_STATES, ns + 500_000, wide)  # between two steps
                write(JOINT_STATES, ns, joints(header=header, name=['x'], position=np.zeros(1),
                                               velocity=np.zeros(1), effort=np.zeros(1)))
                write(JOINT_STATES, ns, joints(header=header, name=['foot', 'hip'],
                                               position=np.array([9.0, 9.0]),
                                               velocity=np.zeros(2), effort=np.zeros(2)))
                row.hip_torque = 1e6
                write(PLANT_STATUS, ns, row)


def test_strangers_messages_change_neither_metrics_nor_export(tmp_path: Path, trace: Trace,
                                                             bag: Path) -> None:
    write_spoofed_bag(tmp_path / 'spoofed', trace)
    rebuilt = read_trace_bag(tmp_path / 'spoofed')
    assert len(rebuilt) == len(trace)  # one row per step of the plant, nothing added
    np.testing.assert_array_equal(rebuilt.q1, trace.q1)
    np.testing.assert_array_equal(rebuilt.hip_torque, trace.hip_torque)
    clean = read_trace_bag(bag)
    clean.extra.clear()
    assert compute_metrics(rebuilt) == compute_metrics(replace(clean, scenario='', controller='',
                                                              step=None))
    ignored = rebuilt.extra['ignored_messages']
    assert '2 on /joint_states (malformed)' in ignored  # no joints; 200 000 names, no rates
    assert '1 on /joint_states (a second message for one step)' in ignored
    assert '1 on /plant_status (a second message for one step)' in ignored
    paths = export_csv(tmp_path / 'spoofed', tmp_path / 'csv')
    with (tmp_path / 'csv' / 'joint_states.csv').open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == len(trace) + 2  # the foreign same-width rows are kept as recorded...
    assert len(rows[0]) < 20  # ... but the 200 000-name one is left out, and said so
    assert sum(path.stat().st_size for path in paths) < 10 * 2**20
    assert '/joint_states: 1 message(s) too wide' in (tmp_path / 'csv' / 'skipped.txt').read_text()
