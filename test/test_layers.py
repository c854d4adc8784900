"""The line between the pure libraries and the ROS layer: only ``ros`` subpackages import ROS.

Everything outside a package's ``ros`` subpackage is pure Python (numpy, scipy, yaml, rosbags and
mcap for bags): the offline simulator, the maths and the bag tools work without rclpy, and a
reader can tell from the path alone which code talks to the ROS graph.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('balancer_plant', 'balancer_control', 'balancer_bringup_scripts')
ROS_MODULES = ('rclpy', 'rosidl_runtime_py', 'std_srvs', 'builtin_interfaces', 'rcl_interfaces',
               'rosgraph_msgs', 'ament_index_python')
"""Top-level modules that belong to a ROS install (besides every ``*_msgs`` package)."""


def imported_modules(path: Path) -> set[str]:
    """Top-level names of every module a file imports (also inside functions)."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split('.')[0])
    return names


def is_ros(module: str) -> bool:
    """Whether a top-level module is part of ROS (rclpy, a message or service package, ...)."""
    return module in ROS_MODULES or module.endswith('_msgs')


def python_files(pure: bool) -> list[Path]:
    """The packages' modules outside (pure) or inside their ``ros`` subpackages."""
    files = [path for package in PACKAGES for path in (ROOT / package / package).rglob('*.py')]
    return [path for path in files if ('ros' in path.relative_to(ROOT).parts[2:-1]) != pure]


@pytest.mark.parametrize('path', python_files(pure=True),
                         ids=lambda path: str(path.relative_to(ROOT)))
def test_pure_modules_import_no_ros(path: Path) -> None:
    ros = sorted(module for module in imported_modules(path) if is_ros(module))
    assert not ros, f'{path.relative_to(ROOT)} imports {ros}: ROS code belongs in a ros/ package'


def test_every_node_lives_in_a_ros_package() -> None:
    nodes = [path for path in python_files(pure=True) if path.name.endswith('_node.py')]
    assert not nodes
    assert len([path for path in python_files(pure=False) if path.name.endswith('_node.py')]) >= 5
