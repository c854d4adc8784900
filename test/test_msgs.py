"""balancer_msgs: the generated classes, a pub/sub round trip, and the bag typestore's CDR.

Starts rclpy, so it runs only inside the loopback-only network namespace of ``make test``.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import rclpy
from builtin_interfaces.msg import Time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

from balancer_bringup_scripts.bag.typestore import balancer_typestore
from balancer_msgs.msg import BalanceSetpoint, ControllerState, HipCommand, PlantStatus

pytestmark = pytest.mark.ros

HEADER = 'std_msgs/Header'
FIELDS: dict[type[Any], dict[str, str]] = {
    HipCommand: {'header': HEADER, 'mode': 'uint8', 'value': 'double', 'step': 'uint64',
                 'q2_reference': 'double'},
    BalanceSetpoint: {'header': HEADER, 'q2': 'double'},
    ControllerState: {
        'header': HEADER, 'controller': 'string', 'angular_momentum': 'double',
        'angular_momentum_ref': 'double', 'com_x': 'double', 'com_x_rate': 'double',
        'q1_target': 'double', 'q2_target': 'double', 'q2_target_rate': 'double',
        'torque': 'double',
        'gains': 'sequence<double>', 'gain_names': 'sequence<string>', 'step': 'uint64'},
    PlantStatus: {
        'header': HEADER, 'sim_time': 'double', 'step': 'uint64', 'motor_voltage': 'double',
        'motor_current': 'double', 'servo_saturated': 'boolean', 'fallen': 'boolean',
        'fall_reason': 'string', 'hip_torque': 'double', 'q1_reference': 'double',
        'late_commands': 'uint64', 'missing_commands': 'uint64', 'fault': 'string',
        'safe_state': 'boolean', 'safe_state_reason': 'string',
        'command_latencies': 'sequence<double>', 'late_histogram': 'sequence<uint32>'},
}
"""The fields of each message as the issue specifies them, in order, with rosidl's type names."""


def samples() -> list[Any]:
    """One message of each type with every field away from its default."""
    header = Header(stamp=Time(sec=3, nanosec=250_000_000), frame_id='base')
    return [
        HipCommand(header=header, mode=HipCommand.MODE_VELOCITY, value=-1.25, step=2**40 + 3),
        BalanceSetpoint(header=header, q2=-1.5707963267948966),
        ControllerState(header=header, controller='angular_momentum', angular_momentum=0.01,
                        angular_momentum_ref=-0.02, com_x=0.003, com_x_rate=-0.4,
                        q1_target=1.92, q2_target=-1.57, torque=0.75, gains=[1.0, -2.5, 49.0],
                        gain_names=['k_dd', 'k_d', 'k_l'], step=12),
        PlantStatus(header=header, sim_time=3.25, step=3250, motor_voltage=11.5,
                    motor_current=-0.8, servo_saturated=True, fallen=True,
                    fall_reason='the hip touched the ground', hip_torque=0.4, q1_reference=1.9,
                    late_commands=2, missing_commands=5, fault='no /hip_command',
                    safe_state=True, safe_state_reason='command watchdog',
                    command_latencies=[0.00042, 0.0011], late_histogram=[1990, 9, 0, 1]),
    ]


@pytest.fixture
def node() -> Iterator[tuple[Node, SingleThreadedExecutor]]:
    """A node on its own context, so other tests' rclpy use cannot interfere."""
    context = Context()
    rclpy.init(context=context)
    node = Node('test_msgs_round_trip', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()  # type: ignore[no-untyped-call]
        context.try_shutdown()


def test_generated_classes_have_the_specified_fields_and_constants() -> None:
    for cls, fields in FIELDS.items():
        assert cls.get_fields_and_field_types() == fields, cls.__name__
    assert (HipCommand.MODE_TORQUE, HipCommand.MODE_VELOCITY) == (0, 1)


def test_each_message_round_trips_through_a_publisher_and_a_subscriber(
        node: tuple[Node, SingleThreadedExecutor]) -> None:
    ros_node, executor = node
    for message in samples():
        received: list[Any] = []
        topic = f'round_trip_{type(message).__name__.lower()}'
        subscription = ros_node.create_subscription(type(message), topic, received.append, 10)
        publisher = ros_node.create_publisher(type(message), topic, 10)
        for _ in range(200):  # bounded: discovery of the subscriber takes a few spins
            publisher.publish(message)
            executor.spin_once(timeout_sec=0.05)
            if received:
                break
        assert received, f'{topic}: nothing received'
        assert received[0] == message
        ros_node.destroy_publisher(publisher)
        ros_node.destroy_subscription(subscription)


def test_the_bag_typestore_reads_and_writes_the_same_cdr_as_rclpy() -> None:
    store = balancer_typestore()
    for message in samples():
        msgtype = f'balancer_msgs/msg/{type(message).__name__}'
        data = serialize_message(message)
        decoded: Any = store.deserialize_cdr(data, msgtype)
        for name, kind in FIELDS[type(message)].items():
            if name == 'header':
                continue
            got, want = getattr(decoded, name), getattr(message, name)
            if kind.startswith('sequence'):
                got, want = list(got), list(want)
            assert got == want, f'{msgtype}.{name}'
        assert decoded.header.stamp.nanosec == message.header.stamp.nanosec
        assert decoded.header.frame_id == message.header.frame_id
        # Fast CDR leaves its alignment padding uninitialised: compare messages, not bytes.
        assert deserialize_message(bytes(store.serialize_cdr(decoded, msgtype)),
                                   type(message)) == message
