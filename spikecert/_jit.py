"""numba's on-disk cache of spikecert's compiled kernels: where it lives, and whether it is warm.

Where.  numba chooses the cache directory of a ``cache=True`` function once, when the
function is decorated (``numba.core.caching``: the locator is picked in
``FunctionCache.__init__``), from ``numba.config.CACHE_DIR``; numba reads that from the
``NUMBA_CACHE_DIR`` variable when it is imported (and again before a compilation if a
``NUMBA_*`` variable changed).  Left alone, numba writes next to the source file and, in
a read-only install, falls back to a directory of its own.  :func:`njit` decorates
spikecert's kernels with ``numba.config.CACHE_DIR`` pointed at :func:`cache_dir` for the
time of the decoration only, so

- the kernels cache in a user cache directory whatever the install (a wheel in a
  read-only site-packages, a CI image), next to the warm markers below;
- the user's own numba functions, and child processes, are left where numba puts them
  (setting the variable process-wide would move them too);
- a ``NUMBA_CACHE_DIR`` set by the user (or a numba config file) wins: the kernels cache
  there, and so do the markers.

If the directory cannot be created or written, numba falls back to its own locations
(the kernels then still run; the markers are not written, so every run says it compiles).

Warm or cold.  numba does not say whether a call will compile or load.  After a
successful :func:`spikecert.simulate.warmup`, a marker file is written in the cache
directory whose name is a hash of the kernel sources (content and path: numba keys its
cache by both), the numba version and the Python version; it records how long the
compilation took, which is the estimate announced the next time the kernels are cold
(a new spikecert or numba, an emptied cache).  The marker is a hint: wrong, it only
costs a missing or a needless announcement.
"""

from __future__ import annotations

import glob
import hashlib
import importlib
import importlib.metadata
import json
import os
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["DEFAULT_COMPILE_SECONDS", "KERNEL_SOURCES", "cache_dir", "compile_estimate", "is_warm",
           "kernels_key", "marker_path", "njit", "record_warm"]

#: The announced compile time when none was ever measured here: the cold warmup of the
#: reference machine (benchmarks/RESULTS.md: 18.9 s on 2 cores), rounded up.
DEFAULT_COMPILE_SECONDS = 20.0
#: The sources of the kernels that :func:`spikecert.simulate.warmup` compiles.
KERNEL_SOURCES = ("simulate/_kernels.py", "expr/interpreter.py")
_PACKAGE = Path(__file__).resolve().parent
_MARKER_PREFIX = "spikecert-kernels-"

_F = TypeVar("_F", bound=Callable[..., Any])
# Decorations may run in two threads at once (a caller's threads importing the kernels, or
# certify decorating its own lazily): one at a time, or one could restore numba's setting
# while the other decorates.
_DECORATING = threading.RLock()


def _numba_config() -> Any:
    """``numba.core.config`` (its settings are module globals that numba's stubs do not declare)."""
    return importlib.import_module("numba.core.config")


def _user_choice() -> str:
    """The cache directory the user gave numba (``NUMBA_CACHE_DIR`` or numba's config), or ''."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    if "numba" in sys.modules:  # a config file (.numba_config.yaml) may have set it
        return str(_numba_config().CACHE_DIR or "")
    return ""


def cache_dir() -> Path:
    """Where the kernels cache: the user's ``NUMBA_CACHE_DIR`` if set, else
    ``$XDG_CACHE_HOME/spikecert/numba``, else ``~/.cache/spikecert/numba``."""
    chosen = _user_choice()
    if chosen:
        return Path(chosen)
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"  # XDG: a relative path is ignored
    return base / "spikecert" / "numba"


@contextmanager
def _cache_dir_set() -> Iterator[None]:
    """``numba.config.CACHE_DIR`` pointed at :func:`cache_dir` inside the block (the user's
    choice when there is one: also a ``NUMBA_CACHE_DIR`` set after numba was imported)."""
    config = _numba_config()
    with _DECORATING:
        saved = config.CACHE_DIR
        config.CACHE_DIR = str(cache_dir())
        try:
            yield
        finally:
            config.CACHE_DIR = saved


def njit(**options: Any) -> Callable[[_F], Any]:
    """``numba.njit(**options)`` whose on-disk cache (``cache=True`` in ``options``) is in
    :func:`cache_dir`: a decorator."""
    import numba

    def decorate(fn: _F) -> Any:
        with _cache_dir_set():
            return numba.njit(**options)(fn)

    return decorate


def _numba_version() -> str:
    """numba's version, without importing numba when its metadata is installed."""
    try:
        return importlib.metadata.version("numba")
    except importlib.metadata.PackageNotFoundError:  # e.g. a vendored numba
        return str(importlib.import_module("numba").__version__)


def kernels_key() -> str:
    """Hash of the kernel sources (content and path), the numba version and the Python version."""
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        path = _PACKAGE / name
        digest.update(str(path).encode())
        digest.update(path.read_bytes())
    digest.update(_numba_version().encode())
    digest.update(sys.version.encode())
    return digest.hexdigest()[:16]


def marker_path() -> Path:
    """The warm marker of the current kernels (see the module docstring)."""
    return cache_dir() / f"{_MARKER_PREFIX}{kernels_key()}.json"


def is_warm() -> bool:
    """Whether the kernels were compiled into the cache before (a marker exists)."""
    return marker_path().is_file()


def compile_estimate() -> tuple[float, bool]:
    """``(seconds, measured)``: the compile time recorded by the newest marker of the cache
    directory (any kernel version), or :data:`DEFAULT_COMPILE_SECONDS` and ``False``."""
    markers = sorted(glob.glob(str(cache_dir() / f"{_MARKER_PREFIX}*.json")), key=os.path.getmtime, reverse=True)
    for name in markers:
        try:
            seconds = json.loads(Path(name).read_text())["compile_seconds"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if isinstance(seconds, (int, float)) and seconds > 0:
            return float(seconds), True
    return DEFAULT_COMPILE_SECONDS, False


def record_warm(seconds: float, *, compiled: bool) -> None:
    """Write the marker of the current kernels after a successful warmup that took
    ``seconds``; ``compiled``: it was a compilation (else a load, whose time is not an
    estimate of a compilation: the previous estimate is kept).  Never raises."""
    estimate = seconds if compiled else compile_estimate()[0]
    payload = {"compile_seconds": round(estimate, 3), "numba": _numba_version(),
               "python": sys.version.split()[0], "sources": list(KERNEL_SOURCES)}
    target = marker_path()
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(payload) + "\n")
        os.replace(tmp, target)
    except OSError:
        pass
