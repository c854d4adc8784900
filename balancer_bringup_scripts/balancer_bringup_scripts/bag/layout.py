"""How a run lives in a bag: the topics a trace is written as and rebuilt from, and the run's
description (/run_info). Shared by the writer and the reader.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from typing import Any

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from balancer_bringup_scripts.trace import StepWindow, Trace
from balancer_plant.errors import BalancerError
from balancer_plant.topics import (
    CONTROLLER_STATE,
    JOINT_NAMES,
    JOINT_STATES,
    JOINT_STATES_ESTIMATED,
    PLANT_STATUS,
)

RUN_INFO_KEY = 'balancer_run_info'
"""Key of the run's JSON description in metadata.yaml's custom_data."""


RUN_INFO_VERSION = 1


NOT_IN_TRACE = math.nan
"""ControllerState fields a trace does not hold (L, L_d, X, X rate) are written as NaN."""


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
}
"""The JointState topics. The effort of
/joint_states (the hip torque applied over the period that ended at the stamp) is written but not
read back: the torque over [t_k, t_k+1) is known only after the step, from /plant_status."""


SCALAR_TOPICS: dict[str, tuple[tuple[str, str], ...]] = {
    CONTROLLER_STATE: (('torque', 'torque'), ('q2_target', 'q2_ref'),
                       ('q2_target_rate', 'q2_ref_dot')),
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
