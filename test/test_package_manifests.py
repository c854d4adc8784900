"""Each package declares exactly what it imports: package.xml for rosdep and colcon, setup.py's
install_requires for pip. A real Jazzy install resolves the dependencies from these files alone."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('balancer_plant', 'balancer_control', 'balancer_bringup_scripts')
FIRST_PARTY = (*PACKAGES, 'balancer_msgs')

ROS_PACKAGES = frozenset({'rclpy', 'std_srvs', 'builtin_interfaces', 'rcl_interfaces'})
"""ROS packages imported under their own names (and every ``*_msgs`` package): a rosdep key of
the same name; not on pip (the ros-jazzy-* wheels provide them in this project's venv)."""
PYTHON_PACKAGES: dict[str, tuple[str, str]] = {
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'yaml': ('python3-yaml', 'PyYAML'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'rosbags': ('python3-rosbags-pip', 'rosbags'),
    'mcap': ('python3-mcap-pip', 'mcap'),
    'dask': ('python3-dask', 'dask'),
    'distributed': ('python3-distributed', 'distributed'),
}
"""Third-party import -> (rosdep key, pip distribution). rosbags and mcap have no apt package:
their keys are rosdep's pip keys (docs/development.md, 'Dependencies')."""
OPTIONAL = frozenset({'numba', 'pyarrow'})
"""Imported only where installed (the compiled engine, Parquet output): declared nowhere, the
code and its tests run without them."""


def imports(package: str) -> set[str]:
    """Top-level modules the package's code imports, standard library and itself left out."""
    names: set[str] = set()
    for path in (ROOT / package / package).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split('.')[0])
    return {name for name in names if name not in sys.stdlib_module_names
            and name not in ('__future__', package)}


def is_ros(name: str) -> bool:
    """Whether an imported top-level module is a ROS package."""
    return name in ROS_PACKAGES or name.endswith('_msgs')


def expected(package: str) -> tuple[set[str], set[str]]:
    """(package.xml run dependencies, install_requires) that the package's imports call for."""
    keys: set[str] = set()
    pip: set[str] = set()
    for name in imports(package) - OPTIONAL:
        if name in FIRST_PARTY:
            keys.add(name)
            pip.update({name} if name != 'balancer_msgs' else set())
        elif is_ros(name):
            keys.add(name)
        else:
            assert name in PYTHON_PACKAGES, f'{package} imports {name}: add it to this table'
            key, dist = PYTHON_PACKAGES[name]
            keys.add(key)
            pip.add(dist)
    return keys, pip


def declared_run_dependencies(package: str) -> set[str]:
    """The package.xml (format 3) dependencies needed at run time: depend and exec_depend."""
    root = ET.parse(ROOT / package / 'package.xml').getroot()
    assert root.get('format') == '3'
    return {str(element.text).strip() for tag in ('depend', 'exec_depend')
            for element in root.iter(tag)}


def install_requires(package: str) -> set[str]:
    """The ``install_requires`` list of the package's setup.py."""
    tree = ast.parse((ROOT / package / 'setup.py').read_text(encoding='utf-8'))
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'install_requires':
            return {str(ast.literal_eval(item)) for item in node.value.elts}  # type: ignore[attr-defined]
    return set()


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_declares_what_the_package_imports(package: str) -> None:
    keys, _ = expected(package)
    declared = declared_run_dependencies(package)
    assert keys - declared == set(), f'{package}/package.xml lacks these'
    assert declared - keys == set(), f'{package}/package.xml declares what nothing imports'


@pytest.mark.parametrize('package', PACKAGES)
def test_install_requires_lists_the_python_dependencies(package: str) -> None:
    _, pip = expected(package)
    assert install_requires(package) == pip


def test_optional_packages_are_imported_only_where_guarded() -> None:
    """numba and pyarrow are optional: no module imports them at its top level."""
    for package in PACKAGES:
        for path in (ROOT / package / package).rglob('*.py'):
            tree = ast.parse(path.read_text(encoding='utf-8'))
            top = [node for node in tree.body if isinstance(node, (ast.Import, ast.ImportFrom))]
            names = {alias.name.split('.')[0] for node in top if isinstance(node, ast.Import)
                     for alias in node.names}
            names |= {node.module.split('.')[0] for node in top
                      if isinstance(node, ast.ImportFrom) and node.module}
            assert not names & OPTIONAL, path
