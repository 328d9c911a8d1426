"""``certify``: every check of :mod:`.registry` and the bounds per case."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

from numpy.typing import ArrayLike

from .. import __version__
from ..errors import SpecError
from ..model import ClosedLoop, Study
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .context import CheckContext
from .kernels import reuse
from .lmi import search_description
from .registry import CHECK_IDS, CHECKS, QUANTITATIVE_CHECKS, checks_for
from .result import Certificate
from .routes import bound_cases
from .signals import analyse_signal

__all__ = ["certify", "as_study", "assumption_checks", "check_context", "CHECK_IDS", "QUANTITATIVE_CHECKS"]


def certify(
    study: Study | ClosedLoop | str | os.PathLike,
    *,
    deltas: list[float] | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
    progress: Callable[[str], None] | None = None,
    initial_conditions: ArrayLike | None = None,
    horizon: float | None = None,
    window: tuple[float, float] | None = None,
    x_f0: ArrayLike | None = None,
    x_c0: ArrayLike | None = None,
) -> Certificate:
    """Certify a closed loop for every case of ``study``.

    Parameters
    ----------
    study
        A spec file's path, a loaded spec (:func:`spikecert.spec.load_spec`), or a single
        :class:`ClosedLoop` (its encoder's thresholds), e.g. from
        :meth:`ClosedLoop.from_control`.
    deltas
        Restrict/override the thresholds (all neurons equal) to analyse
        (:meth:`Study.with_thresholds`).
    tol
        Named tolerances, used by every computation and printed in the certificate.
    progress
        Called with a short description before each long step.
    initial_conditions, horizon, window, x_f0, x_c0
        The simulation settings the certificate is for, in place of the spec's
        (:meth:`Study.with_simulation`): the initial conditions bound the dwell time
        valid from t = 0 (and a nonlinear loop's region invariance), the window is where
        the envelopes are made tight.  A loop built in Python has none unless given here:
        give the ones :func:`spikecert.simulate` will run.

    Returns
    -------
    Certificate
        One bound entry per case of ``study.cases`` (the continuous baseline first),
        keyed by the case; ``certified`` is true only when no assumption fails.

    Notes
    -----
    The checks are those of :func:`.registry.checks_for`, in order (THEORY section 3); the
    bounds (sections 2 and 4) come from :func:`.routes.bound_cases`: loops without a
    plant nonlinearity are bounded exactly by the integrated-error (E-box) route, others
    by the better of the E-box route with small-gain closure and the ISS Lyapunov LMI.
    """
    t0 = time.perf_counter()
    say = progress or (lambda _msg: None)
    study = as_study(study).with_thresholds(deltas).with_simulation(
        initial_conditions=initial_conditions, horizon=horizon, window=window, x_f0=x_f0, x_c0=x_c0)
    ctx = check_context(study, tol)
    low = ctx.low
    declared = checks_for(low, CHECKS)
    with reuse():  # the checks and the routes ask for some of the same kernel bounds
        for check in declared:
            if check.after_bounds and ctx.bounds is None:
                say("bounds per case")
                ctx = ctx.with_bounds(bound_cases(ctx, study.cases))
            say(check.title)
            ctx = ctx.with_result(check(ctx))
    checks = tuple(ctx.results[c.id] for c in declared)
    bounds = ctx.bounds or ()
    quantitative = {c.id for c in declared if c.quantitative}
    certified = all(c.status != "fail" for c in checks if c.id not in quantitative)
    bounds_certified = certified and all(c.status != "fail" for c in checks if c.id in quantitative)
    return Certificate(
        name=study.name, certified=certified, bounds_certified=bounds_certified, checks=checks,
        bounds=bounds, tolerances=tol.as_dict(),
        solver=search_description(tol),
        versions=_versions(), spec_sha256=study.sha256, spec_path=study.source,
        wall_time_s=time.perf_counter() - t0,
        info=_info(ctx),
    )


def _info(ctx: CheckContext) -> dict:
    """The certificate's ``info``: dimensions, route, the target (x_f_eq, x_c_eq, u_eq and
    each other filter's x_eq), the controller's design, the spiking links (a loop not of
    the seed's structure, THEORY 7) and the plant's names."""
    low = ctx.low
    targets = {f"x_{lk.role.symbol}_eq": lk.x_eq for lk in low.links if lk.role.listed_empty}
    others = {f"x_{lk.role.symbol}_eq": lk.x_eq for lk in low.state_order() if not lk.role.listed_empty and lk.n_x}
    links = {} if low.seed_structure else dict(links=[dict(name=n, channels=k) for n, k in low.loop.link_sizes])
    return dict(dims=low.dims, route="LTI (E-box)" if low.nonlinearity is None else "ISS LMI (S-procedure)",
                initial_deviation_max=_r0(ctx), **targets, x_c_eq=low.x_c_eq, u_eq=low.u_eq,
                controller_design=getattr(low.loop.controller, "design", {}), **links) | others | (
        dict(names=low.loop.plant.names()) if low.loop.plant.named else {})


def as_study(source: Study | ClosedLoop | str | os.PathLike) -> Study:
    """The study of a spec file's path, a loaded spec, or one loop built in Python.

    Raises
    ------
    SpecError
        For anything else, and for a spec file that does not load.
    """
    if isinstance(source, Study):
        return source
    if isinstance(source, ClosedLoop):
        return Study.from_loop(source)
    if isinstance(source, (str, os.PathLike)):
        from ..spec import load_spec

        return load_spec(Path(source))
    raise SpecError(f"is of type {type(source).__name__}", path="spec",
                    expected="a spec file's path, a Study (spikecert.load_spec) or a ClosedLoop "
                             "(ClosedLoop.from_control)")


def check_context(study: Study, tol: Tolerances = DEFAULT_TOLERANCES) -> CheckContext:
    """The inputs of every check of ``study``, before any check has run."""
    low = study.loops[0].lower()
    return CheckContext(study=study, low=low, lowered=tuple(c.loop.lower() for c in study.spiking_cases), tol=tol,
                        noise=tuple(analyse_signal(low.loop.noise, "noise", tol=tol)),
                        dist=tuple(analyse_signal(low.loop.disturbance, "disturbance", tol=tol)))


def assumption_checks(study: Study, tol: Tolerances = DEFAULT_TOLERANCES,
                      progress: Callable[[str], None] | None = None) -> CheckContext:
    """The context after every check that comes before the bounds (THEORY section 3):
    what :func:`.routes.analyse` and :func:`.routes.bound_case` need, for callers that
    bound many thresholds of one loop (``spikecert design``).  ``ctx.can_bound`` says
    whether bounds mean anything."""
    say = progress or (lambda _msg: None)
    ctx = check_context(study, tol)
    for check in checks_for(ctx.low, CHECKS):
        if check.after_bounds:
            continue
        say(check.title)
        ctx = ctx.with_result(check(ctx))
    return ctx


def _r0(ctx: CheckContext) -> float | None:
    return ctx.study.initial_deviation_max()


def _versions() -> dict:
    out: dict[str, str | None] = {"spikecert": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "cvxpy", "clarabel", "control"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = None
    return out
