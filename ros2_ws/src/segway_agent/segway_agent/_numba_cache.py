"""numba's disk cache, made to notice edits to the files a compiled function depends on.

numba keys a cached function's machine code on its own source file's modification time and
size only; its documentation says that changes to other files (the functions it calls, which
numba compiles into it) are not tracked. The kernel compiles :mod:`hazard_sim.core`'s
functions and inlines its own into the episode loops, and the baseline episodes compile the
kernel's and the planner's, so after an edit to ``core.py`` the kernel would go on running
the old machine code from the cache and differ from the engine without a word.

:func:`install` puts a cache locator in front of numba's own ones: for a function in one of
:data:`SOURCES` it is numba's usual locator (same cache folder, same file names) with a stamp
that also holds a digest of all of :data:`SOURCES`, so an edit to any of them recompiles every
function in them. Other files keep numba's locators. It uses numba's ``CacheImpl`` locator list
(numba 0.60-0.68); where that is missing it does nothing and says so in :data:`STATUS`.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from hazard_sim import core as _core

_HERE = Path(__file__).resolve().parent
#: The files whose compiled functions call one another's (each stamp holds a digest of all).
SOURCES = tuple(str(p) for p in (Path(_core.__file__).resolve(), _HERE / "kernel.py",
                                 _HERE / "baseline_episodes.py", _HERE / "planner.py"))
STATUS = "not installed"


def digest(paths=SOURCES) -> str:
    """SHA-256 (hex, 16 digits) of the files' bytes, in order."""
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def install() -> str:
    """Put the dependency-stamping locator first in numba's list (once); returns the status."""
    global STATUS
    if STATUS.startswith("installed"):
        return STATUS
    try:
        from numba.core import caching
        impl: Any = caching.CacheImpl
        numba_locators = list(impl._locator_classes)
        base: Any = caching._CacheLocator
    except (ImportError, AttributeError) as exc:  # pragma: no cover - another numba
        STATUS = f"not installed: this numba has no CacheImpl locator list ({exc})"
        return STATUS
    files = {os.path.normcase(p) for p in SOURCES}
    stamp_digest = digest()

    class DependencyStampedLocator(base):  # type: ignore[misc,valid-type]
        """numba's locator for the function, with the sources' digest in its stamp."""

        def __init__(self, inner):
            self._inner = inner

        def ensure_cache_path(self):
            return self._inner.ensure_cache_path()

        def get_cache_path(self):
            return self._inner.get_cache_path()

        def get_source_stamp(self):
            return (self._inner.get_source_stamp(), stamp_digest)

        def get_disambiguator(self):
            return self._inner.get_disambiguator()

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.normcase(os.path.realpath(py_file)) not in files:
                return None
            for loc in numba_locators:
                inner = loc.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner)
            return None

    impl._locator_classes.insert(0, DependencyStampedLocator)
    STATUS = f"installed: digest {stamp_digest} of {len(SOURCES)} files"
    return STATUS
