"""balancer-sim's entry point: one BLAS thread, set before numpy loads, the same gains' bits."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from balancer_bringup_scripts import entry

GAINS = textwrap.dedent('''
    import math
    from balancer_control.controllers.base import Reference
    from balancer_control.registry import make_controller
    from balancer_plant.model import TABLE1_CONTROLLER, RobotModel
    for name in ('lqr', 'berkemeier_fearing'):
        controller = make_controller(name, RobotModel(TABLE1_CONTROLLER))
        for q2d in (-math.pi / 2, -0.3, 0.0, 1.2, 2.9):
            controller.set_reference(Reference(q2d))
            print(name, *(float(v).hex() for v in (*controller.gain, controller.tau_eq,
                                                   controller.slowest_pole)))
''')


def python(code: str, **env: str) -> str:
    """stdout of ``code`` in a fresh interpreter with OPENBLAS_NUM_THREADS as given."""
    environ = {key: value for key, value in os.environ.items() if key != entry.BLAS_THREADS[0]}
    done = subprocess.run([sys.executable, '-P', '-c', code], env={**environ, **env},
                          capture_output=True, text=True, timeout=120, check=True)
    return done.stdout


def test_the_entry_module_loads_no_numpy_and_sets_one_blas_thread() -> None:
    out = python('import sys\n'
                 'from balancer_bringup_scripts import entry\n'
                 'entry.single_threaded_blas()\n'
                 'import os\n'
                 "print('numpy' in sys.modules, os.environ['OPENBLAS_NUM_THREADS'])")
    assert out.split() == ['False', '1']


def test_a_thread_count_the_user_chose_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv('OPENBLAS_NUM_THREADS', '2')
    entry.single_threaded_blas()
    assert os.environ['OPENBLAS_NUM_THREADS'] == '2'


def test_the_linear_gains_are_the_same_bits_with_one_blas_thread_or_more() -> None:
    one = python(GAINS, OPENBLAS_NUM_THREADS='1')
    assert len(one.splitlines()) == 10
    assert python(GAINS, OPENBLAS_NUM_THREADS='2') == one
    assert python(GAINS) == one
