"""Certificates reused instead of recomputed: a cache keyed by everything a certificate
depends on.

``spikecert certify`` stores the certificate it computed; ``simulate`` and ``report``
find it there instead of certifying the spec again.  The key is the sha256 of: the spec
file's bytes (or a loop's fingerprint), the cases (thresholds), the simulation settings
certify reads (initial conditions, figure run, x_f0, x_c0, window, horizon), the
tolerances, and the versions of spikecert and of every numerical package certify uses.
A change to any of them is another key, so a stale certificate is never found.  What is
read back is checked again (format, spec sha256, the same cases, the same versions); a
file that does not pass is ignored and the spec is certified again.

The directory is ``$SPIKECERT_CACHE_DIR``, else ``$XDG_CACHE_HOME/spikecert/certificates``,
else ``~/.cache/spikecert/certificates``.  ``spikecert check`` (the CI gate) never reads
it.  Files are written atomically; a directory that cannot be written disables the
cache for that run (said on stderr by the CLI).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .result import Certificate

if TYPE_CHECKING:  # pragma: no cover
    from ..model import Study

__all__ = ["CACHE_ENV", "cache_dir", "cache_key", "cache_path", "load_cached", "store"]

#: The environment variable that moves the cache (e.g. to a CI cache volume).
CACHE_ENV = "SPIKECERT_CACHE_DIR"


def cache_dir() -> Path:
    """Where certificates are kept (see the module docstring)."""
    given = os.environ.get(CACHE_ENV)
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "spikecert" / "certificates"


def _versions() -> dict:
    from .core import _versions as versions

    return versions()


def cache_key(study: Study, tol: Tolerances = DEFAULT_TOLERANCES) -> str | None:
    """The sha256 naming ``study``'s certificate, or None when the study has no sha256
    (nothing identifies what was certified)."""
    if study.sha256 is None:
        return None
    h = hashlib.sha256()
    sim = study.simulation
    settings: dict = {}
    if sim is not None:
        settings = dict(horizon=float(sim.horizon), window=[float(v) for v in sim.window])
        for name in ("initial_conditions", "x_f0", "x_c0", "figure_initial_condition"):
            value = getattr(sim, name)
            arr = None if value is None else np.ascontiguousarray(value, dtype=float)
            settings[name] = None if arr is None else [list(arr.shape), hashlib.sha256(arr.tobytes()).hexdigest()]
    h.update(json.dumps(dict(spec=study.sha256, cases=[c.label for c in study.cases],
                             thresholds=[None if c.threshold is None else c.threshold.to_json() for c in study.cases],
                             simulation=settings, tolerances=tol.as_dict(), versions=_versions()),
                        sort_keys=True, default=str).encode())
    return h.hexdigest()


def cache_path(study: Study, tol: Tolerances = DEFAULT_TOLERANCES) -> Path | None:
    key = cache_key(study, tol)
    return None if key is None else cache_dir() / f"{key}.json"


def load_cached(study: Study, tol: Tolerances = DEFAULT_TOLERANCES) -> Certificate | None:
    """The cached certificate of ``study``, or None (none stored, or one that does not
    read back as this study's certificate)."""
    path = cache_path(study, tol)
    if path is None or not path.is_file():
        return None
    try:
        cert = Certificate.from_dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    same_cases = [b.label for b in cert.bounds] == [c.label for c in study.cases]
    if cert.spec_sha256 != study.sha256 or not same_cases or cert.versions != _versions():
        return None
    return cert


def store(study: Study, cert: Certificate, tol: Tolerances = DEFAULT_TOLERANCES) -> Path | None:
    """Keep ``cert`` as ``study``'s certificate; the path written, or None when the study
    has no sha256.

    Raises
    ------
    OSError
        When the cache directory cannot be made or written.
    """
    from ..export import write_atomic

    path = cache_path(study, tol)
    if path is None:
        return None
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(cert.to_dict(), indent=1, allow_nan=False) + "\n")
    return path
