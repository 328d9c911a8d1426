"""Certify many specs for a CI gate (or, with ``verify_dir``, re-check their stored
certificates without certifying again): discovery, one outcome per spec, the exit code.

Exit codes (:func:`exit_code`), in order of precedence:

* 4: spikecert itself failed on some spec (an internal error: a bug to report);
* 2: some spec could not be checked (bad input: unreadable or invalid spec, or an
  error while certifying), whatever the other specs did;
* 1: every spec was checked, and some spec is not certified, regressed against its
  baseline, failed ``--validate``, or (``--verify DIR``) has a claim not verified;
* 0: every spec is certified (and, where asked, has no regression and validates).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from .._warnings import quiet_float_warnings
from ..certify import Certificate, certify
from ..errors import SpecError, SpikecertError
from ..spec import load_spec
from ..spec.loader import STDIN, STDIN_NAME
from .baseline import DEFAULT_MAX_REGRESSION, BaselineComparison, baseline_file, baseline_key, compare, read_baseline
from .validation import DEFAULT_VALIDATE_HORIZON, DEFAULT_VALIDATE_INITIAL, Validation, validate

if TYPE_CHECKING:  # pragma: no cover
    from ..model.study import Study
    from ..verify import Verification

__all__ = ["Outcome", "SpecOutcome", "discover_specs", "certificate_file", "check_spec", "check_specs", "exit_code",
           "summarize"]

Outcome = Literal["pass", "fail", "error"]


@dataclass(frozen=True)
class SpecOutcome:
    """What ``spikecert check`` found for one spec file.

    Attributes
    ----------
    path
        The spec file as given or found.
    name
        The spec's ``name`` (the file name when it could not be loaded).
    status
        ``pass``: certified (no regression, validated where asked; with ``verify_dir``:
        every claim of the stored certificate rigorously verified); ``fail``: checked and
        not certified, regressed, not validated or not verified; ``error``: could not be
        checked.
    certificate
        The certificate (computed, or stored with ``verify_dir``), unless ``status`` is
        ``error`` before it was had.
    error, error_type
        For ``error``: the message, and the exception class (``SpecError``, ...;
        an exception that is not a :class:`~spikecert.errors.SpikecertError` is a bug
        in spikecert and says so).
    comparison
        Against the baseline, when one was asked for.
    validation
        The short simulations, with ``--validate``.
    verification
        The checker's outcome for the stored certificate, with ``--verify DIR``.
    wall_time_s
        Time spent on this spec.
    """

    path: Path
    name: str
    status: Outcome
    certificate: Certificate | None = None
    error: str | None = None
    error_type: str | None = None
    comparison: BaselineComparison | None = None
    validation: Validation | None = None
    verification: Verification | None = None
    wall_time_s: float = 0.0
    reasons: tuple[str, ...] = field(default_factory=tuple)
    internal: bool = False  # the error is a bug in spikecert, not in the input (exit 4)
    vacuous: bool = False  # failed because a bound is vacuous (bound_quality warns; no --allow-vacuous)

    @property
    def failed_checks(self) -> list[str]:
        return [c.id for c in self.certificate.failed()] if self.certificate is not None else []

    def to_dict(self) -> dict:
        return {
            "spec": self.path.as_posix(),
            "name": self.name,
            "status": self.status,
            "reasons": list(self.reasons),
            "failed_checks": self.failed_checks,
            "error": None if self.error is None else {"type": self.error_type, "message": self.error},
            "wall_time_s": self.wall_time_s,
            "baseline": None if self.comparison is None else self.comparison.to_dict(),
            "validation": None if self.validation is None else self.validation.to_dict(),
            "verification": None if self.verification is None else self.verification.to_dict(),
            "certificate": None if self.certificate is None else self.certificate.to_dict(),
        }


def _hidden(path: Path, root: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(root).parts[:-1])


def discover_specs(paths: Iterable[str | Path]) -> list[Path]:
    """The spec files named by ``paths``, in order, without duplicates.

    A file is taken as it is (whatever its suffix); a directory contributes every
    ``*.toml`` below it, recursively and sorted, skipping hidden directories
    (``.git``, ``.venv``, ...); ``'-'`` stands for the spec on standard input.

    Raises
    ------
    SpecError
        When a path does not exist, or nothing at all is found.
    """
    found: list[Path] = []
    seen: set[Path] = set()
    for raw in paths:
        path = Path(raw)
        if str(raw) == STDIN:  # the spec on standard input, read by check_spec
            if path not in seen:
                seen.add(path)
                found.append(path)
            continue
        if path.is_dir():
            files = sorted(p for p in path.rglob("*.toml") if p.is_file() and not _hidden(p, path))
        elif path.exists():
            files = [path]
        else:
            raise SpecError("does not exist", file=str(path), expected="a spec file or a directory of *.toml specs")
        for f in files:
            key = f.resolve()
            if key not in seen:
                seen.add(key)
                found.append(f)
    if not found:
        raise SpecError("no *.toml spec found", path=" ".join(str(p) for p in paths) or "SPEC_OR_DIR",
                        expected="spec files, or directories containing *.toml specs")
    return found


def certificate_file(directory: str | Path, spec_path: str | Path) -> Path:
    """The stored certificate of ``spec_path`` inside ``directory`` (``check --verify
    DIR``): the spec's baseline key (:func:`~spikecert.ci.baseline.baseline_key`) with
    ``.cert.json`` for its suffix, ``designs/arm.toml`` -> ``DIR/designs/arm.cert.json``."""
    return Path(directory) / baseline_key(spec_path).with_suffix(".cert.json")


def _stored(study: Study, path: Path, verify_dir: str | Path) -> tuple[Certificate, Verification]:
    """The certificate stored for ``path`` below ``verify_dir`` and the checker's outcome
    for it; a missing file, another spec's or a certificate without witnesses is a
    SpecError naming the file."""
    from ..verify import verify
    from ..verify.core import certificate_document

    target = certificate_file(verify_dir, path)
    if not target.is_file():
        raise SpecError("is missing", file=target.as_posix(),
                        expected=f"the certificate of {path.as_posix()} (spikecert certify {path.as_posix()} "
                                 f"--json {target.as_posix()})")
    data = certificate_document(target, target.as_posix())
    verification = verify(study, data, name=target.as_posix())
    return Certificate.from_dict(data), verification


def _not_verified(verification: Verification) -> str:
    """Why a stored certificate does not pass ``--verify``: its refuted claims, and how
    many have no checker yet."""
    refuted = [c.claim for c in verification.claims if c.status == "failed"]
    n_unchecked = verification.counts()["unchecked"]
    parts = ([f"refuted by the checker: {', '.join(refuted)}"] if refuted else []) + (
        [f"{n_unchecked} claim(s) not verified (no checker yet or nothing claimed)"] if n_unchecked else [])
    return "not verified: " + "; ".join(parts) + f" ({verification.summary_line()})"


def check_spec(
    path: str | Path,
    *,
    verify_dir: str | Path | None = None,
    baseline_dir: str | Path | None = None,
    max_regression: float = DEFAULT_MAX_REGRESSION,
    run_validation: bool = False,
    validate_horizon: float = DEFAULT_VALIDATE_HORIZON,
    validate_initial: int = DEFAULT_VALIDATE_INITIAL,
    allow_vacuous: bool = False,
    validate_max_work: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> SpecOutcome:
    """Load, certify and (optionally) compare and validate one spec; never raises for it.

    Parameters
    ----------
    path
        The spec file.
    verify_dir
        Do not certify: read the spec's stored certificate, :func:`certificate_file`
        below this directory, and re-check it with :func:`spikecert.verify.verify`
        (a missing file, a certificate of another spec or without witnesses is an
        ``error``; a claim not verified fails the spec).
    baseline_dir
        Compare with the baseline saved below this directory
        (:func:`~spikecert.ci.baseline.baseline_file`); a missing file is a note.
    max_regression
        Allowed relative worsening of a baseline figure.
    run_validation
        Also run :func:`~spikecert.ci.validation.validate`.
    validate_horizon, validate_initial, validate_max_work
        Its horizon, number of initial conditions per threshold and work limit (None:
        the default of ``SimulationOptions.max_work``).
    allow_vacuous
        Pass a certificate whose bounds are vacuous (the ``bound_quality`` check warns,
        THEORY 4.4); by default it fails.
    progress
        Called with a short description before each long step.

    Returns
    -------
    SpecOutcome
        Errors of the spec (and bugs) become an ``error`` outcome.
    """
    path = Path(path)
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    name = STDIN_NAME if str(path) == STDIN else path.name
    cert, verification = None, None
    try:
        say(f"{path}: loading")
        study = load_spec(path)
        name = study.name
        if verify_dir is not None:
            say(f"{name}: verifying its stored certificate")
            cert, verification = _stored(study, path, verify_dir)
        else:
            cert = certify(study, progress=lambda msg: say(f"{name}: {msg}"))
        comparison = None
        if baseline_dir is not None:
            target = baseline_file(baseline_dir, path)
            if target.is_file():
                comparison = compare(cert, read_baseline(target), max_regression=max_regression, source=target)
            else:
                comparison = BaselineComparison(baseline=target, max_regression=max_regression, missing=True)
        validation = None
        if run_validation:
            say(f"{name}: validating by simulation")
            validation = validate(study, cert, n_initial=validate_initial, horizon=validate_horizon,
                                  max_work=validate_max_work)
    except SpikecertError as exc:
        return SpecOutcome(path=path, name=name, status="error", certificate=cert, error=str(exc),
                           error_type=type(exc).__name__, wall_time_s=time.perf_counter() - t0,
                           reasons=(str(exc),))
    except Exception as exc:  # a bug: report it for this spec, keep checking the others
        where = traceback.extract_tb(exc.__traceback__)[-1]
        message = (f"internal error {type(exc).__name__}: {exc} (at {Path(where.filename).name}:{where.lineno}; "
                   "this is a bug in spikecert, please report it with the spec)")
        return SpecOutcome(path=path, name=name, status="error", certificate=cert, error=message,
                           error_type=type(exc).__name__, wall_time_s=time.perf_counter() - t0,
                           reasons=(message,), internal=True)
    reasons = []
    if not cert.certified:
        reasons.append("not certified: " + ", ".join(c.id for c in cert.failed()))
    elif not cert.bounds_certified:
        data = cert.check("bounds").data
        groups = [f"{', '.join(g['cases'])}: {g['problem']}" for g in data.get("by_case") or ()] \
            or data.get("problems") or ["see the bounds check"]  # a certificate of 0.2 has no "by_case"
        more = f" and {len(groups) - 1} more" if len(groups) > 1 else ""
        reasons.append(f"stable, but no quantitative bound: {groups[0]}{more}")
    if verification is not None and not verification.passed:
        reasons.append(_not_verified(verification))
    vacuous = False
    if cert.passed and not allow_vacuous:
        quality = next((c for c in cert.checks if c.id == "bound_quality"), None)
        findings = [] if quality is None or not quality.data.get("vacuous") else quality.data.get("findings") or []
        if findings:
            vacuous = True
            more = f" and {len(findings) - 1} more case(s)" if len(findings) > 1 else ""
            reasons.append(f"vacuous bounds: {findings[0]}{more} (bound_quality; --allow-vacuous accepts them)")
    if comparison is not None and comparison.regressed:
        keys = [c.key for c in comparison.by_verdict("regressed")]
        more = f" and {len(keys) - 3} more" if len(keys) > 3 else ""
        reasons.append("regressed: " + ", ".join(keys[:3]) + more)
    if validation is not None and validation.status == "fail":
        reasons.append("validation failed: " + ", ".join(e.delta for e in validation.entries if e.status == "fail"))
    elif validation is not None and validation.status == "skip" and cert.passed:
        reasons.append("not validated: " + ", ".join(f"{e.delta} ({e.detail})" for e in validation.entries
                                                     if e.status == "skip"))
    return SpecOutcome(path=path, name=name, status="fail" if reasons else "pass", certificate=cert,
                       comparison=comparison, validation=validation, verification=verification,
                       wall_time_s=time.perf_counter() - t0,
                       reasons=tuple(reasons), vacuous=vacuous)


def _check_in_worker(path: Path, options: dict) -> SpecOutcome:
    """:func:`check_spec` in a worker process of :func:`check_specs` (which does not
    inherit the parent's warning filters)."""
    with quiet_float_warnings():
        return check_spec(path, **options)


def _worker_failed(path: Path, exc: BaseException) -> SpecOutcome:
    """The outcome of a spec whose worker process died under it, alone (a crash, the
    memory killer), or could not return its result: a bug in spikecert, exit 4."""
    message = (f"internal error: the worker process checking this spec failed ({type(exc).__name__}: {exc}; "
               "this is a bug in spikecert, please report it with the spec)")
    return SpecOutcome(path=path, name=path.name, status="error", error=message, error_type=type(exc).__name__,
                       reasons=(message,), internal=True)


def _check_alone(path: Path, options: dict) -> SpecOutcome:
    """:func:`check_spec` of one spec in a process of its own: after a worker died, this
    tells the spec that kills its process from the specs that were only in the broken
    pool with it."""
    from concurrent.futures import BrokenExecutor

    from .._workers import spawning, worker_pool

    try:
        with worker_pool(1) as pool:
            with spawning():
                future = pool.submit(_check_in_worker, path, options)
            return future.result()
    except BrokenExecutor as exc:
        return _worker_failed(path, exc)


def check_specs(
    paths: Sequence[str | Path],
    *,
    jobs: int = 1,
    progress: Callable[[str], None] | None = None,
    **options,
) -> Iterator[SpecOutcome]:
    """:func:`check_spec` of every path, yielded in the order of ``paths`` whatever
    ``jobs`` is.

    Parameters
    ----------
    paths
        Spec files (``'-'``: the spec on standard input), e.g. from
        :func:`discover_specs`.
    jobs
        Specs checked at the same time, each in its own process (``spawn``; much of
        certify is Python under the GIL, so threads would not help).  ``1`` checks them
        one after the other in this process.  The outcomes are the same for every
        ``jobs`` but for their ``wall_time_s``; a spec on standard input is always
        checked in this process.  Each worker imports numpy, scipy and cvxpy first (a few
        seconds), so many fast specs can take longer with ``jobs > 1``.
    progress
        Called with a short description before each long step (with ``jobs > 1``: only
        which spec is awaited).
    **options
        Passed to :func:`check_spec` (``verify_dir``, ``baseline_dir``, ``max_regression``,
        ``run_validation``, ``validate_horizon``, ``validate_initial``, ``validate_max_work``, ``allow_vacuous``).

    Returns
    -------
    Iterator[SpecOutcome]
        One outcome per path, in order, each as soon as it and every earlier one are
        done.  When a worker process dies, the pool stops: every spec it had not
        finished is checked again in a process of its own, so only a spec that kills
        its process is an internal error (exit 4).

    Raises
    ------
    SpecError
        When ``jobs`` is not a positive integer (at the call, before anything runs).
    """
    if isinstance(jobs, bool) or int(jobs) != jobs or jobs < 1:
        raise SpecError("must be a positive integer", path="--jobs", found=jobs)
    return _check_specs([Path(p) for p in paths], int(jobs), progress, options)


def _check_specs(paths: list[Path], jobs: int, progress: Callable[[str], None] | None,
                 options: dict) -> Iterator[SpecOutcome]:
    here = [str(p) == STDIN for p in paths]  # the parent's standard input: read here
    if jobs == 1 or len(paths) - sum(here) <= 1:
        for path in paths:
            yield check_spec(path, progress=progress, **options)
        return
    from concurrent.futures import BrokenExecutor

    from .._workers import spawning, worker_pool

    say = progress or (lambda _msg: None)
    workers = min(jobs, len(paths) - sum(here))
    with worker_pool(workers) as pool:
        with spawning():
            futures = {k: pool.submit(_check_in_worker, path, options)
                       for k, (path, local) in enumerate(zip(paths, here, strict=True)) if not local}
        for k, path in enumerate(paths):
            if k not in futures:
                yield check_spec(path, progress=progress, **options)
                continue
            say(f"{path}: checking ({len(futures)} specs on {workers} processes)")
            try:
                outcome = futures[k].result()
            except BrokenExecutor:  # some worker died: this spec may only have shared its pool
                say(f"{path}: checking again in a process of its own (a worker process died)")
                outcome = _check_alone(path, options)
            except Exception as exc:  # noqa: BLE001 - e.g. a result that could not be sent back
                outcome = _worker_failed(path, exc)
            yield outcome


def exit_code(outcomes: Sequence[SpecOutcome]) -> int:
    """4 if spikecert itself failed on a spec (a bug), else 2 if any spec errored, else 1
    if any failed, else 0 (see the module notes)."""
    if any(o.internal for o in outcomes):
        return 4
    statuses = {o.status for o in outcomes}
    if "error" in statuses:
        return 2
    if "fail" in statuses:
        return 1
    return 0


def summarize(outcomes: Sequence[SpecOutcome]) -> dict:
    """Counts per status and the exit code."""
    return {
        "specs": len(outcomes),
        "passed": sum(o.status == "pass" for o in outcomes),
        "failed": sum(o.status == "fail" for o in outcomes),
        "errors": sum(o.status == "error" for o in outcomes),
        "exit_code": exit_code(outcomes),
        "wall_time_s": sum(o.wall_time_s for o in outcomes),
    }
