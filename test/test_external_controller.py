"""A controller from another package: installed with an entry point, found everywhere by name.

The test builds a tiny package outside this repository whose only content is a controller class
and its ``balancer_control.controllers`` entry point, installs it into a folder of its own (pip
--target; the folder on PYTHONPATH is the "installed" environment), and runs it offline and on
the ROS graph without any file of this repository knowing its name.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

CONTROLLER = '''
from balancer_control.controllers.angular_momentum import AngularMomentumController


class MyAngularMomentum(AngularMomentumController):
    """The paper's law under another name: a stand-in for a user's own controller."""

    name = 'my_angular_momentum'
    summary = 'eq (12), registered by an external package'
'''
PYPROJECT = '''
[build-system]
requires = ["scikit-build-core"]
build-backend = "scikit_build_core.build"

[project]
name = "my-balancer-laws"
version = "0.0.1"

[project.entry-points."balancer_control.controllers"]
my_angular_momentum = "my_balancer_laws:MyAngularMomentum"

[tool.scikit-build]
wheel.packages = ["my_balancer_laws"]
'''
CMAKE = '''cmake_minimum_required(VERSION 3.15)
project(${SKBUILD_PROJECT_NAME} LANGUAGES NONE)
'''
"""A pure-Python package built by scikit-build-core (the backend balancer_msgs builds with, so
it is already installed; setuptools here cannot build wheels without the wheel package)."""


@pytest.fixture(scope='module')
def site(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """The environment of a process that has the external package installed."""
    source = tmp_path_factory.mktemp('my_balancer_laws')
    (source / 'my_balancer_laws').mkdir()
    (source / 'my_balancer_laws' / '__init__.py').write_text(textwrap.dedent(CONTROLLER),
                                                            encoding='utf-8')
    (source / 'pyproject.toml').write_text(PYPROJECT, encoding='utf-8')
    (source / 'CMakeLists.txt').write_text(CMAKE, encoding='utf-8')
    target = tmp_path_factory.mktemp('site')
    subprocess.run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps',
                    '--no-build-isolation', '--disable-pip-version-check', '--target',
                    str(target), str(source)], check=True, capture_output=True)
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(target), env.get('PYTHONPATH', '')]))
    return env


def run(env: dict[str, str], cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """A project command (``python -P -m MODULE ARGS``) in the environment ``env``."""
    return subprocess.run([sys.executable, '-P', '-m', *args], env=env, cwd=cwd, text=True,
                          capture_output=True, timeout=300, check=False)


def test_an_installed_controller_is_listed_and_runs_offline(site: dict[str, str],
                                                            tmp_path: Path) -> None:
    listed = run(site, tmp_path, 'balancer_bringup_scripts.cli_sim', 'list')
    assert listed.returncode == 0, listed.stderr
    assert 'my_angular_momentum' in listed.stdout
    mine, paper = tmp_path / 'mine.json', tmp_path / 'paper.json'
    for name, path in (('my_angular_momentum', mine), ('angular_momentum', paper)):
        done = run(site, tmp_path, 'balancer_bringup_scripts.cli_sim', 'run', 'straighten',
                   '--controller', name, '--json', str(path), '--out', str(tmp_path / name))
        assert done.returncode == 0, done.stderr
    ours, theirs = json.loads(mine.read_text()), json.loads(paper.read_text())
    assert ours['settling_time_s'] == theirs['settling_time_s']  # the same law, bit for bit
    assert ours['peak_torque_nm'] == theirs['peak_torque_nm']


def test_without_the_package_the_name_is_unknown(tmp_path: Path) -> None:
    done = run(dict(os.environ), tmp_path, 'balancer_bringup_scripts.cli_sim', 'run',
               'straighten', '--controller', 'my_angular_momentum')
    assert done.returncode == 2
    assert "unknown controller 'my_angular_momentum'" in done.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_an_installed_controller_runs_on_the_graph_by_parameter(site: dict[str, str],
                                                                tmp_path: Path) -> None:
    json_path = tmp_path / 'graph.json'
    done = run(site, tmp_path, 'balancer_bringup_scripts.ros.bringup', 'straighten',
               '--controller', 'my_angular_momentum', '--bag', str(tmp_path / 'bag'),
               '--json', str(json_path), '--quiet')
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads(json_path.read_text())
    assert not metrics['fell']
    assert metrics['settling_time_s'] == pytest.approx(1.214, abs=0.01)
