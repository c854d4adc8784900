"""The console script ``balancer-sim``: process-wide settings made before numpy loads, then the CLI.

Nothing here imports numpy: :func:`single_threaded_blas` must run before the first
``import numpy`` (and scipy) of the process, since OpenBLAS reads its thread count once, when it
loads. The command-line interface itself is :mod:`balancer_bringup_scripts.cli_sim`.
"""

from __future__ import annotations

import os

BLAS_THREADS = ('OPENBLAS_NUM_THREADS', '1')
"""The variable and value :func:`single_threaded_blas` sets by default."""


def single_threaded_blas() -> None:
    """One OpenBLAS thread in this process and its children (the Dask workers of a robustness
    run), unless the user set OPENBLAS_NUM_THREADS: the only BLAS work of a run is the linear
    controllers' gain design on 4x4 and 8x8 matrices (scipy's Riccati solver, eigenvalues),
    where more threads only add wake-ups, and spinning threads on a loaded machine made an LQR
    design 3-8x slower; the gains are the same bits with one thread or more
    (docs/performance.md, section 1). Honoured by the OpenBLAS of numpy's and scipy's wheels
    (numpy 1.26 and 2.x) and by Ubuntu's libopenblas0-pthread; a reference BLAS has one thread
    anyway."""
    name, value = BLAS_THREADS
    os.environ.setdefault(name, value)


def balancer_sim() -> int:
    """``balancer-sim``: :func:`single_threaded_blas`, then :func:`cli_sim.main`."""
    single_threaded_blas()
    from balancer_bringup_scripts.cli_sim import main  # noqa: PLC0415 (numpy loads here, after)

    return main()
