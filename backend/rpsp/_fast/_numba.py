"""numba or its absence, and the two decorators every function of :mod:`rpsp._fast` is compiled with.

``kernel`` compiles with numba's on-disk cache and NumPy's error model (x/0 gives inf or NaN, never an
exception); ``inline`` is ``kernel`` for small helpers that numba inlines into their callers. numba checks a
cached function against its own source file only (a documented limitation of its cache), and the kernels
here inline helpers from the package's other modules; so the cache key of every function also holds a
digest of all the package's sources: editing any module of the package recompiles every kernel.

Without numba (not installed, or its import fails, e.g. against a NumPy it does not support yet)
``HAVE_NUMBA`` is False, the decorators return the functions unchanged, and every caller takes its numpy
path (tests/rpsp/test_fast.py runs them with numba hidden).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

try:  # pragma: no cover - the branch taken depends on the environment
    import numba
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

#: sha256 of every module of the package, part of each function's cache key.
SOURCES_DIGEST = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(Path(__file__).parent.glob("*.py")))
                                ).hexdigest()

if HAVE_NUMBA:  # pragma: no branch
    from numba.core.caching import FunctionCache

    class _PackageCache(FunctionCache):
        """numba's function cache, keyed also on :data:`SOURCES_DIGEST`."""

        def _index_key(self, sig, codegen):
            return super()._index_key(sig, codegen) + (SOURCES_DIGEST,)


def _compile(f, **options):
    if not HAVE_NUMBA:  # pragma: no cover
        return f
    d = numba.njit(cache=True, error_model="numpy", **options)(f)
    if hasattr(FunctionCache, "_index_key"):  # numba's private API; without it, numba's plain cache
        d._cache = _PackageCache(d.py_func)
    return d


def kernel(f):
    """A compiled (cached) function of the package."""
    return _compile(f)


def inline(f):
    """A compiled helper that numba inlines into its callers."""
    return _compile(f, inline="always")
