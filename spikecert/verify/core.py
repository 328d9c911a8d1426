"""``spikecert.verify``: re-check a stored certificate from its witnesses, without a solver.

The loop is rebuilt from the spec (its sha256 must be the certificate's), every check the
loop has must be in the certificate, and every claim (each check, each bound of each
case) is re-checked by its checker of :mod:`.claims`, or reported as having none yet.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SpecError
from .claims import CHECKERS, ClaimCheck, unchecked

__all__ = ["Verification", "verify", "certificate_document", "VERIFICATION_FORMAT", "VERIFICATION_VERSION"]

#: The document ``spikecert verify --json`` writes.
VERIFICATION_FORMAT = "spikecert.verification"
VERIFICATION_VERSION = 1

#: The bound entries' fields that are claims, in the order they are reported.
BOUND_CLAIMS = ("ultimate_bound_xp", "envelope", "min_interspike_time", "max_spike_rate", "dwell_time_from_t0")


@dataclass(frozen=True)
class Verification:
    """The outcome of :func:`verify`: one :class:`~spikecert.verify.ClaimCheck`
    per claim; ``passed`` only when every claim was verified."""

    name: str
    spec_sha256: str | None
    claims: tuple[ClaimCheck, ...]
    wall_time_s: float

    @property
    def passed(self) -> bool:
        return bool(self.claims) and all(c.status == "verified" for c in self.claims)

    def counts(self) -> dict[str, int]:
        out = {"verified": 0, "failed": 0, "unchecked": 0}
        for c in self.claims:
            out[c.status] += 1
        return out

    def not_verified(self) -> list[str]:
        """The claims that failed or have no checker yet, in order."""
        return [c.claim for c in self.claims if c.status != "verified"]

    def summary_line(self) -> str:
        """``rigorously verified: k of n claims`` (what ``certify --verify`` prints)."""
        return f"rigorously verified: {self.counts()['verified']} of {len(self.claims)} claims"

    def verdict_text(self) -> str:
        """``rigorously verified`` when every claim was, else ``k of n claims rigorously
        verified; not verified: a, b`` (the report's line): never the words for a claim
        that was not proven."""
        if self.passed:
            return "rigorously verified"
        return (f"{self.counts()['verified']} of {len(self.claims)} claims rigorously verified; "
                f"not verified: {', '.join(self.not_verified())}")

    def to_dict(self) -> dict[str, Any]:
        from ..certify.result import jsonable

        return jsonable(dict(format=VERIFICATION_FORMAT, version=VERIFICATION_VERSION, name=self.name,
                             spec_sha256=self.spec_sha256, passed=self.passed, counts=self.counts(),
                             claims=[c.to_dict() for c in self.claims], wall_time_s=self.wall_time_s))


def certificate_document(certificate: Any, name: str) -> dict:
    """The certificate as its JSON document (a path, a parsed document or a Certificate)."""
    from ..certify.result import Certificate

    if isinstance(certificate, Certificate):
        return certificate.to_dict()
    if isinstance(certificate, dict):
        return certificate
    try:
        data = json.loads(Path(certificate).read_text(encoding="utf-8"))
    except OSError as exc:
        raise SpecError(f"cannot be read: {exc.strerror}", file=name) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"is not JSON ({exc})", file=name) from None
    if not isinstance(data, dict):
        raise SpecError("top level is not an object", file=name, expected="the certificate JSON object")
    return data


def verify(spec: Any, certificate: Any, *, name: str | None = None) -> Verification:
    """Re-check every claim of ``certificate`` (a path, its parsed JSON or a
    :class:`~spikecert.certify.result.Certificate`) for the spec at ``spec`` (a path, or
    the :class:`~spikecert.model.study.Study` already loaded from it); ``name``
    is how errors name the certificate (default: its path).

    Raises
    ------
    SpecError
        Bad input: a spec that does not load, a certificate of another spec, of another
        format or version (version 2 has no witnesses), without the loop's checks, or with
        a missing or malformed witness.
    """
    from ..certify.registry import CHECKS, checks_for
    from ..certify.result import CERTIFICATE_FORMAT, CERTIFICATE_VERSION, Certificate
    from ..model.study import Study
    from ..spec import load_spec

    t0 = time.perf_counter()
    if name is None:
        name = os.fspath(certificate) if isinstance(certificate, (str, os.PathLike)) else "certificate"
    data = certificate_document(certificate, name)
    fmt, ver = data.get("format"), data.get("version")
    if fmt != CERTIFICATE_FORMAT or ver != CERTIFICATE_VERSION:
        hint = " (it has no witnesses: certify again)" if fmt == CERTIFICATE_FORMAT and ver == 2 else ""
        raise SpecError(f"is a {fmt!r} document version {ver!r}{hint}", file=name, path="version",
                        expected=f"a {CERTIFICATE_FORMAT!r} document version {CERTIFICATE_VERSION}")
    try:
        cert = Certificate.from_dict(data)
    except (KeyError, TypeError, ValueError) as exc:
        raise SpecError(f"is not a certificate document ({exc})", file=name) from None
    study = spec if isinstance(spec, Study) else load_spec(os.fspath(spec))
    if cert.spec_sha256 != study.sha256:
        raise SpecError(f"was written for another spec (sha256 {str(cert.spec_sha256)[:12]}, this spec "
                        f"{str(study.sha256)[:12]})", file=name, path="spec_sha256",
                        expected=f"a certificate of {study.source}")
    low = study.loops[0].lower()
    want = [c.id for c in checks_for(low, CHECKS)]
    have = [c.id for c in cert.checks]
    if have != want:
        missing = [c for c in want if c not in have]
        extra = [c for c in have if c not in want]
        raise SpecError(f"does not have the loop's checks (missing {missing}, not the loop's {extra})", file=name,
                        path="checks", expected=f"the checks {want}, in that order")
    claims: list[ClaimCheck] = []
    try:
        for res in cert.checks:
            link, _, base = res.id.rpartition(".")
            checker = CHECKERS.get(base)
            claims.append(unchecked(res.id) if checker is None
                          else checker(low, res, cert.tolerances, link or "sensor"))
    except SpecError as exc:
        raise exc.with_context(file=name) from None
    for entry in cert.bounds:
        for key in BOUND_CLAIMS:
            if getattr(entry, key) is not None:
                claims.append(unchecked(f"bounds[{entry.label}].{key}"))
    return Verification(name=cert.name, spec_sha256=cert.spec_sha256, claims=tuple(claims),
                        wall_time_s=time.perf_counter() - t0)
