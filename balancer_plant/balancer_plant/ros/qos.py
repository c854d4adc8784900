"""The QoS profiles of the balancer's topics, as rclpy QoSProfiles."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Per-step topics: reliable, keep last 1000 (lockstep sends one message per step and waits).

A reliable keep-last writer never blocks: a reader that falls more than ``depth`` messages behind
(the recorder, on a loaded machine, in real-time mode) silently loses the oldest. 1000 is one
second at 1 kHz of slack for every reader, for a few hundred kB per topic.

Transient local: a reader whose match with a writer completes after the writer's first samples
(discovery is per pair of endpoints and can lag the graph-level counts the bringup checks) still
receives them, so the first lockstep step cannot be lost to a discovery race under load."""
SCHEDULE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Setpoints and trajectories: published ahead of time, kept for subscribers that join later."""
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/diagnostics: reliable, and kept (the last 100) for a reader that matches late, such as a
recorder whose discovery of a node completes after the node refused its first input."""
