"""The compiled engine's one-off costs, in a process of its own (section 1, 'compiled').

Run by path, ``python -P bench/jit_child.py CONTROLLER DURATION``, with NUMBA_CACHE_DIR set by the
caller (an empty folder: a cold cache; the same folder again: a warm one). Prints one JSON object:
seconds to import the balancer packages, to import numba, the first compiled ``simulate()`` of
the straightening (numba compiles the loop, or loads it from the cache, then runs it), a second
one (the steady cost), and a Python-engine run for comparison. Imports no ``bench``.
"""

from __future__ import annotations

import json
import sys
import time

start = time.perf_counter()
from balancer_bringup_scripts.scenario import load_scenario  # noqa: E402
from balancer_bringup_scripts.sim import simulate  # noqa: E402

IMPORT_S = time.perf_counter() - start


def timed(work: object) -> float:
    """Wall seconds of one call."""
    begin = time.perf_counter()
    work()  # type: ignore[operator]
    return time.perf_counter() - begin


def main() -> int:
    """Time the first and second compiled runs and a Python run; print the JSON."""
    controller, duration = sys.argv[1], float(sys.argv[2])
    scenario = load_scenario('straighten').with_overrides(controller=controller,
                                                          duration=duration)
    begin = time.perf_counter()
    import numba  # noqa: PLC0415 - timed on purpose

    numba_import = time.perf_counter() - begin
    first = timed(lambda: simulate(scenario, engine='compiled'))
    second = timed(lambda: simulate(scenario, engine='compiled'))
    python = timed(lambda: simulate(scenario, engine='python'))
    print(json.dumps({'controller': controller, 'duration_s': duration,
                      'numba': numba.__version__, 'import_packages_s': IMPORT_S,
                      'import_numba_s': numba_import, 'first_compiled_s': first,
                      'second_compiled_s': second, 'python_s': python}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
