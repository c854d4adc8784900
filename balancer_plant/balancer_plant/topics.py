"""Topic names, message types and joint names of the balancer's ROS graph and of its bags.

One place for both: a bag written from an offline trace (:mod:`balancer_bringup_scripts.bag`) has
the same topics, types and joint names as one recorded from the running nodes. No ROS imports.
"""

from __future__ import annotations

FOOT_JOINT = 'foot'
"""sensor_msgs/JointState name of the passive foot joint q1."""
HIP_JOINT = 'hip'
"""sensor_msgs/JointState and trajectory_msgs/JointTrajectory name of the actuated hip q2."""
JOINT_NAMES = (FOOT_JOINT, HIP_JOINT)
"""Joint names in sensor_msgs/JointState: 'foot' is the passive joint q1, 'hip' the actuated q2."""

JOINT_STATES = '/joint_states'
"""sensor_msgs/JointState: the true state at the stamp; effort = [0, hip torque applied over the
period that ended there] (rad, rad/s, N m)."""
JOINT_STATES_MEASURED = '/joint_states/measured'
"""sensor_msgs/JointState: encoder readings, positions only (rad); the sensor node publishes it
only with publish_measured:=true (the readings are the positions of /joint_states/estimated)."""
JOINT_STATES_ESTIMATED = '/joint_states/estimated'
"""sensor_msgs/JointState: what the controller used: measured positions, estimated velocities."""
JOINT_STATES_REFERENCE = '/joint_states/reference'
"""sensor_msgs/JointState of the hip alone: commanded q2d (rad) and its rate (rad/s), for viewers:
the controller publishes it only while something subscribes (/controller_state carries both)."""
BALANCE_SETPOINT = '/balance_setpoint'
"""balancer_msgs/BalanceSetpoint: the commanded hip angle q2d (rad) from header.stamp on."""
HIP_TRAJECTORY = '/hip_trajectory'
"""trajectory_msgs/JointTrajectory of joint 'hip': a q2d trajectory from header.stamp on."""
ROBOT_MARKERS = '/robot_markers'
"""visualization_msgs/MarkerArray: links, joints, CoM and ground, at a reduced rate."""
HIP_COMMAND = '/hip_command'
"""balancer_msgs/HipCommand: the actuator command of each control period."""
CONTROLLER_STATE = '/controller_state'
"""balancer_msgs/ControllerState: the controller's internal quantities each period."""
PLANT_STATUS = '/plant_status'
"""balancer_msgs/PlantStatus: sim time, motor electrics, saturation, fall."""
CLOCK = '/clock'
"""rosgraph_msgs/Clock: the sim time."""
RUN_INFO = '/run_info'
"""std_msgs/String, one message (transient local): the run's description as JSON."""
DIAGNOSTICS = '/diagnostics'
"""diagnostic_msgs/DiagnosticArray (REP 107): every input a node refused, one status each, level
ERROR, name '<node>/<input>', message the reason (balancer_plant.ros.Rejections)."""

RECORDER_PROGRESS = '/recorder/progress'
"""std_msgs/UInt64 from the bringup's recorder: how many steps it holds of every per-step topic
(every RECORDER_PROGRESS_EVERY statuses). A lockstep plant with ``recorder_window`` > 0 does not
run more than that many steps ahead of it, so a stalled recorder loses nothing. Not recorded."""
RECORDER_PROGRESS_EVERY = 50
"""Steps between two /recorder/progress messages."""

STEP_TOPICS = (JOINT_STATES, JOINT_STATES_ESTIMATED, CONTROLLER_STATE, HIP_COMMAND,
               PLANT_STATUS)
"""One message per step on each in lockstep: what the recorder must hold of every step."""
PLANT_TOPICS = (JOINT_STATES, PLANT_STATUS)
"""One message per step on each in real time too (the other nodes may skip or lose steps)."""

TOPIC_TYPES: dict[str, str] = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    JOINT_STATES_ESTIMATED: 'sensor_msgs/msg/JointState',
    BALANCE_SETPOINT: 'balancer_msgs/msg/BalanceSetpoint',
    HIP_COMMAND: 'balancer_msgs/msg/HipCommand',
    CONTROLLER_STATE: 'balancer_msgs/msg/ControllerState',
    PLANT_STATUS: 'balancer_msgs/msg/PlantStatus',
    RUN_INFO: 'std_msgs/msg/String',
}
"""Every topic of a balancer bag and its message type (rosbag2 spelling)."""

GRAPH_TOPIC_TYPES: dict[str, str] = {
    **TOPIC_TYPES,
    JOINT_STATES_MEASURED: 'sensor_msgs/msg/JointState',
    JOINT_STATES_REFERENCE: 'sensor_msgs/msg/JointState',
    HIP_TRAJECTORY: 'trajectory_msgs/msg/JointTrajectory',
    ROBOT_MARKERS: 'visualization_msgs/msg/MarkerArray',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
"""Every topic of the running graph (what the bringup records): the bag's topics and the optional
ones (/joint_states/measured only with the sensor's publish_measured, trajectories, markers,
/diagnostics)."""
