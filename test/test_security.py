"""What DDS Security the ROS wheels allow (docs/security.md): the Fast DDS they ship was built
without it, so SROS2's enforce mode cannot start a node. If a new wheel changes that, this test
fails and docs/security.md (and a --secure bringup) are due."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

NODE = '''
import rclpy
rclpy.init(args=['probe', '--ros-args', '--enclave', '/probe'])
try:
    rclpy.create_node('probe')
    print('created')
except Exception as error:
    print(f'refused: {error}')
rclpy.try_shutdown()
'''


def test_the_wheels_fast_dds_has_no_dds_security(tmp_path: Path) -> None:
    enclave = tmp_path / 'keystore' / 'enclaves' / 'probe'
    enclave.mkdir(parents=True)
    for name in ('identity_ca.cert.pem', 'cert.pem', 'key.pem', 'permissions_ca.cert.pem',
                 'governance.p7s', 'permissions.p7s'):
        (enclave / name).write_text('not a certificate\n', encoding='utf-8')
    env = {**os.environ, 'ROS_SECURITY_KEYSTORE': str(tmp_path / 'keystore'),
           'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce'}
    result = subprocess.run([sys.executable, '-c', NODE], capture_output=True, text=True,
                            env=env, cwd=tmp_path, timeout=120, check=False)
    assert "This Fast DDS version doesn't have the security libraries" in result.stdout, (
        result.stdout + result.stderr)
