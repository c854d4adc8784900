"""Optional compilation of the scalar maths with numba, keeping every function single-source.

The hot scalar functions (the model's equations, RK4, the control laws) are plain Python
functions over floats. :func:`jitable` marks one as usable inside compiled code: Python callers
keep calling the very same function object, unchanged and without numba. :func:`maybe_njit`
compiles a whole loop (e.g. the offline simulator's fast path) with ``numba.njit``; numba then
compiles every jitable function that loop calls from the same source. Without numba,
:func:`maybe_njit` returns the function itself and nothing here imports numba.

numba's on-disk cache (``cache=True``) checks only the compiled function's own file, not the
files of the functions it calls, so a cached loop would keep an old copy of an edited equation.
The cache here is keyed on a digest of every source file involved (the loop's and each jitable
function's), so editing any of them recompiles.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar('F', bound=Callable[..., Any])

JITABLE: list[Callable[..., Any]] = []
"""Every function marked with :func:`jitable`, in the order they were marked."""


def jitable(fn: F) -> F:
    """Mark a scalar function as callable from compiled loops; returns ``fn`` itself."""
    JITABLE.append(fn)
    return fn


@functools.cache
def numba_available() -> bool:
    """Whether numba can be imported (it is optional; found without importing it)."""
    return importlib.util.find_spec('numba') is not None


def source_digest(fn: Callable[..., Any]) -> str:
    """SHA-256 over the source files of ``fn`` and of every jitable function (the cache key)."""
    files = sorted({Path(inspect.getfile(f)).resolve() for f in (*JITABLE, fn)})
    hasher = hashlib.sha256()
    for path in files:
        hasher.update(str(path).encode())
        hasher.update(path.read_bytes())
    return hasher.hexdigest()


def maybe_njit(fn: F) -> F:
    """``fn`` compiled by ``numba.njit`` (cached on disk, keyed on the sources) or, without
    numba, ``fn`` itself."""
    if not numba_available():
        return fn
    from numba import njit  # noqa: PLC0415 - optional, heavy: only when compiling
    from numba.core.caching import FunctionCache  # noqa: PLC0415
    from numba.extending import register_jitable  # noqa: PLC0415

    for helper in JITABLE:
        _register(helper, register_jitable)
    digest = source_digest(fn)

    class SourceKeyedCache(FunctionCache):
        """numba's function cache with the sources' digest added to every index key."""

        def _index_key(self, sig: Any, codegen: Any) -> Any:
            return (*super()._index_key(sig, codegen), digest)  # type: ignore[no-untyped-call]

    dispatcher = njit(fn)
    dispatcher._cache = SourceKeyedCache(fn)  # type: ignore[no-untyped-call]  # as cache=True
    return dispatcher  # type: ignore[no-any-return]


_REGISTERED: set[int] = set()


def _register(helper: Callable[..., Any], register: Callable[[Any], Any]) -> None:
    """Register a jitable function with numba once per process."""
    if id(helper) not in _REGISTERED:
        register(helper)
        _REGISTERED.add(id(helper))
