"""rosbag2 (MCAP) bags of a run: a Trace written as the ROS graph's topics, and read back.

A bag written here (:mod:`~balancer_bringup_scripts.bag.write`) has the topics of
:mod:`balancer_plant.topics`, one message per trace row on each, header stamps and log times at
the row's sim time, and the run's description as JSON (``custom_data`` of metadata.yaml and one
/run_info message; :mod:`~balancer_bringup_scripts.bag.layout`). A bag recorded from the running
nodes has the same topics, so :func:`read_trace_bag` (:mod:`~balancer_bringup_scripts.bag.read`)
turns either into a Trace for metrics and plots; :mod:`~balancer_bringup_scripts.bag.inspect`
reads the inputs the nodes refused, what ``ros2 bag info`` shows and exports CSV;
:mod:`~balancer_bringup_scripts.bag.repair` salvages a bag whose recorder was killed.
Pure Python (rosbags, mcap), no rclpy. This module exports the public names.
"""

from balancer_bringup_scripts.bag.inspect import (
    Rejection,
    bag_info,
    export_csv,
    format_stamp,
    read_rejections,
)
from balancer_bringup_scripts.bag.layout import (
    LATCHED,
    REQUIRED_TOPICS,
    RUN_INFO_KEY,
    BagError,
    parse_run_info,
    run_info_json,
)
from balancer_bringup_scripts.bag.read import open_bag, read_metadata, read_trace_bag
from balancer_bringup_scripts.bag.write import write_trace_bag

__all__ = [
    'LATCHED',
    'REQUIRED_TOPICS',
    'RUN_INFO_KEY',
    'BagError',
    'Rejection',
    'bag_info',
    'export_csv',
    'format_stamp',
    'open_bag',
    'parse_run_info',
    'read_metadata',
    'read_rejections',
    'read_trace_bag',
    'run_info_json',
    'write_trace_bag',
]
