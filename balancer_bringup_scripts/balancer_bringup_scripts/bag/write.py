"""Writing a Trace as a rosbag2 (MCAP) bag with the ROS graph's topics, one message per row."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys.store import Typestore

from balancer_bringup_scripts.bag.layout import (
    JOINT_TOPICS,
    LATCHED,
    NOT_IN_TRACE,
    RUN_INFO_KEY,
    BagError,
    run_info_json,
)
from balancer_bringup_scripts.bag.typestore import balancer_typestore
from balancer_bringup_scripts.trace import SERIES, Trace
from balancer_plant.timebase import seconds_to_ns, split_ns
from balancer_plant.topics import (
    BALANCE_SETPOINT,
    CLOCK,
    CONTROLLER_STATE,
    HIP_COMMAND,
    JOINT_STATES,
    PLANT_STATUS,
    RUN_INFO,
    TOPIC_TYPES,
)


def write_trace_bag(trace: Trace, folder: Path) -> Path:
    """Write ``trace`` as a rosbag2 MCAP bag in the new folder ``folder``; return the folder.

    BagError if the folder exists (rosbags' Writer refuses to overwrite) or cannot be written.
    """
    store = balancer_typestore()
    info = run_info_json(trace)
    try:
        writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.set_custom_data(RUN_INFO_KEY, info)
        with writer:
            connections = {
                topic: writer.add_connection(topic, msgtype, typestore=store,
                                             offered_qos_profiles=[LATCHED] if topic == RUN_INFO
                                             else [])
                for topic, msgtype in TOPIC_TYPES.items()}
            start = seconds_to_ns(float(trace.t[0])) if len(trace) else 0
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
        ns = seconds_to_ns(t)
        sec, nanosec = split_ns(ns)
        stamp = time_type(sec=sec, nanosec=nanosec)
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
            header=header, mode=make[HIP_COMMAND].MODE_TORQUE, value=rows['torque'][k], step=k,
            q2_reference=rows['q2_ref'][k])
        yield CONTROLLER_STATE, ns, make[CONTROLLER_STATE](
            header=header, controller=trace.controller, angular_momentum=NOT_IN_TRACE,
            angular_momentum_ref=NOT_IN_TRACE, com_x=NOT_IN_TRACE, com_x_rate=NOT_IN_TRACE,
            q1_target=rows['q1_ref'][k], q2_target=rows['q2_ref'][k],
            q2_target_rate=rows['q2_ref_dot'][k], torque=rows['torque'][k],
            gains=np.zeros(0), gain_names=[], step=k)
        yield PLANT_STATUS, ns, make[PLANT_STATUS](
            header=header, sim_time=t, step=k, motor_voltage=rows['voltage'][k],
            motor_current=rows['current'][k], servo_saturated=rows['saturated'][k] > 0.5,
            fallen=False, fall_reason='', hip_torque=rows['hip_torque'][k],
            q1_reference=rows['q1_ref'][k], late_commands=int(rows['late_commands'][k]),
            missing_commands=int(rows['missing_commands'][k]), fault='',
            safe_state=rows['safe_state'][k] > 0.5, safe_state_reason='',
            command_latencies=np.zeros(0), late_histogram=np.zeros(0, dtype=np.uint32))
