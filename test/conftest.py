"""Test-wide settings: every rclpy participant of the tests uses the bringup's DDS transport."""

from __future__ import annotations

from balancer_bringup_scripts.bringup import use_loopback_transport

use_loopback_transport()
