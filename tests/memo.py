"""Certificates computed once per test session (CONTRIBUTING.md, "Test tiers").

Many fixtures certify the same bundled example (the reference manipulator takes seconds),
in several test files and, under pytest-xdist, in several processes.  :func:`certified` is
:func:`spikecert.certify.certify` computed once per session: the first call stores a
pickle of the certificate in the session's memo directory (``SPIKECERT_TEST_MEMO``, made
by the controller in tests/conftest.py and shared by its workers), under the key of the
project's certificate cache (:func:`spikecert.certify.cache.cache_key`: the spec's sha256,
its cases and thresholds, the simulation settings certify reads, the tolerances, the
versions) and the spec file's absolute path (the certificate's ``spec_path`` is then the
path as the caller named it); a lock makes two workers that ask at once certify once.
Every caller gets its own copy (a fresh unpickle: nothing one test changes is seen by
another), equal to what certify returns, numpy arrays included.

Only for pure calls: the key knows nothing of a monkeypatched solver or route, so a test
that patches what certify calls certifies with :func:`spikecert.certify.certify` itself.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

from spikecert.tolerances import DEFAULT_TOLERANCES, Tolerances

#: The environment variable naming the session's memo directory (unset: no memo).
MEMO_ENV = "SPIKECERT_TEST_MEMO"


def certified(spec: Any, *, deltas: list[float] | None = None, tol: Tolerances = DEFAULT_TOLERANCES,
              certify: Callable[..., Any] | None = None, **simulation: Any):
    """``certify(spec, deltas=deltas, tol=tol, **simulation)``, computed once per session.

    ``spec`` is what certify takes (a spec file's path, a Study, a ClosedLoop);
    ``simulation`` the simulation settings certify takes (initial_conditions, horizon,
    window, x_f0, x_c0); ``certify`` the function that certifies (default
    :func:`spikecert.certify.certify`, looked up at the call: the ``memo_certify`` fixture
    of tests/conftest.py replaces that one by this function and hands the real one here).
    Without a memo directory, or for a study without a sha256, it certifies every time."""
    if certify is None:
        from spikecert.certify import certify
    from spikecert.certify.cache import cache_key
    from spikecert.certify.core import as_study

    study = as_study(spec).with_thresholds(deltas).with_simulation(**simulation)
    where = os.environ.get(MEMO_ENV)
    key = cache_key(study, tol) if where else None
    if key is None:
        return certify(study, tol=tol)
    name = hashlib.sha256(f"{key} {_resolved(study.source)}".encode()).hexdigest()
    path = Path(where) / f"{name}.pickle"
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not path.is_file():
            cert = certify(study, tol=tol)
            partial = path.with_suffix(f".{os.getpid()}.part")
            partial.write_bytes(pickle.dumps(cert))
            os.replace(partial, path)
    cert = pickle.loads(path.read_bytes())
    # the one field of a certificate the spec's path reaches: the path as this caller gave it
    return cert if cert.spec_path == study.source else dataclasses.replace(cert, spec_path=study.source)


def _resolved(source: str | None) -> str | None:
    """The spec file's absolute path: one file named relative to the current directory and
    absolute shares its certificate."""
    return None if source is None else str(Path(source).resolve())
