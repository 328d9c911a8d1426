"""Every check of a certificate, declared once.

A :class:`CheckDef` names a check (``id``, ``title``), states its condition with its
THEORY reference, says what a failure means in plain words (the report shows it) and
gives the function that decides it.  :data:`CHECKS` is the list ``certify`` works
through, in order; :data:`CHECK_IDS`, the table of checks of docs/cli.md, the report's plain
reasons and the JUnit/pytest test ids all come from it.

Adding a check: one :class:`CheckDef` here (its function takes a
:class:`~spikecert.certify.context.CheckContext` and returns ``definition.result(...)``),
a test, and a failing example in ``examples/failing/``; then ``make sync-docs``
regenerates docs/cli.md's table and the certificate schema's list of ids (a test fails
while they are stale).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import checks as structural
from . import conditions, quality
from .result import CheckResult, Status

if TYPE_CHECKING:  # pragma: no cover
    from ..model import LoweredLoop
    from .context import CheckContext

__all__ = ["CheckDef", "CHECKS", "ACTUATOR_CHECKS", "CHECK_IDS", "ALL_CHECK_IDS", "QUANTITATIVE_CHECKS", "checks_for",
           "definition", "markdown_table", "sync_docs"]


@dataclass(frozen=True)
class CheckDef:
    """One check.

    Attributes
    ----------
    id
        Stable identifier (JSON, JUnit test names, baselines, ``-k`` selection).
    title
        Short human-readable name.
    theory
        The section of THEORY.md that states the condition, e.g. ``THEORY 3.1``.
    condition
        The condition implemented, precisely.
    summary
        One line for the table of checks of docs/cli.md.
    plain
        What a failure means, in plain words, for a reader who is not a control theorist.
    run
        Decides the check: CheckContext -> CheckResult.
    after_bounds
        Run after the per-case bounds (it judges them); the others run before.
    quantitative
        A failure leaves the loop certified (stable) but without quantitative bounds
        (verdict ``stable_no_bounds``); any other failing check means not certified.
    """

    id: str
    title: str
    theory: str
    condition: str
    summary: str
    plain: str
    run: Callable[[CheckContext], CheckResult]
    after_bounds: bool = False
    quantitative: bool = False

    @property
    def stated_condition(self) -> str:
        """The condition with its THEORY reference, as the certificate prints it."""
        return f"{self.theory}: {self.condition}"

    def result(self, status: Status, detail: str, margin: float | None = None,
               data: dict[str, Any] | None = None) -> CheckResult:
        """This check's result: id, title and condition from the declaration."""
        return CheckResult(id=self.id, title=self.title, status=status,
                           margin=None if margin is None else float(margin), detail=detail,
                           condition=self.stated_condition, data=dict(data or {}))

    def __call__(self, ctx: CheckContext) -> CheckResult:
        res = self.run(ctx)
        if res.id != self.id:  # a function wired to the wrong declaration is a bug, not a result
            raise RuntimeError(f"check {self.id!r} returned a result for {res.id!r}")
        # The declaration names and states the check, whatever the function wrote.
        return replace(res, title=self.title, condition=self.stated_condition)


def _structural(fn: Callable[..., CheckResult]) -> Callable[[CheckContext], CheckResult]:
    return lambda ctx: fn(ctx.low, ctx.tol)


CHECKS: tuple[CheckDef, ...] = (
    CheckDef(
        "equilibrium", "Target is an equilibrium", "THEORY 3.0",
        "with x_p = 0, filter and controller at their steady states and u = u_0, every derivative is zero "
        "(residuals at rounding level of their computation; up to equilibrium_offset_rel of the terms' magnitudes, "
        "the rounding of computed set points, accepted as a constant disturbance that every bound carries)",
        "x_p = 0 with filter and controller at rest is an equilibrium (residuals at rounding level; those of set "
        "points computed in double precision, up to 1e-10 relative, are carried by every bound as a constant "
        "disturbance)",
        "The target is not a resting point of the closed loop: with the plant at the target and the filter and "
        "controller at their steady states, something still moves. Check the set-point constants (x*, u*) and "
        "the output offset y0.",
        _structural(structural.check_equilibrium)),
    CheckDef(
        "decoder_hurwitz", "Decoder A_f is Hurwitz", "THEORY 3.1", "every eigenvalue of A_f has Re < 0",
        "A_f Hurwitz (margin -max Re eig)",
        "The spike decoder filter is not stable (A_f has an eigenvalue with non-negative real part), so the error "
        "introduced by spiking is not forgotten and can grow without bound.",
        _structural(structural.check_decoder_hurwitz)),
    CheckDef(
        "amplitude_threshold", "Spike amplitude equals threshold", "THEORY 3.2",
        "alpha = Delta per neuron, or alpha/Delta equal for both neurons of a channel",
        "alpha = Delta, or equal ratio per channel (gain kappa absorbed into B_f), for every threshold",
        "The spike amplitudes do not match the thresholds (alpha = Delta, or one common ratio per channel). With "
        "mismatched ratios the encoder is not a gain and the bounds do not apply.",
        conditions.check_amplitude_threshold),
    CheckDef(
        "decoder_input_rank", "B_f has full column rank", "THEORY 3.3", "B_f full column rank",
        "B_f full column rank (smallest singular value)",
        "The decoder input matrix B_f loses rank: some measured channel never reaches the filter state, so the "
        "controller cannot see it.",
        _structural(structural.check_decoder_input_rank)),
    CheckDef(
        "decoder_zeros", "Decoder has no zeros in the closed RHP", "THEORY 3.4",
        "[[A_f - lambda I, B_f], [C_f, 0]] has full column rank for all Re(lambda) >= 0 (no invariant zeros in "
        "the closed right half-plane)",
        "no invariant zero of (A_f, B_f, C_f) with Re >= 0 (zeros listed)",
        "The decoder filter has a zero in the closed right half plane, so some signals are blocked or "
        "inverted-unstably on their way to the controller.",
        _structural(structural.check_decoder_zeros)),
    CheckDef(
        "plant_stabilizable", "(A_p, B_p) stabilizable", "THEORY 3.5",
        "rank [A_p - lambda I, B_p] = n_p for every eigenvalue with Re >= 0",
        "PBH at every eigenvalue of A_p with Re >= 0, singular-value rank test",
        "The plant has an unstable or marginal mode the input cannot influence: no controller can stabilise it.",
        conditions.check_plant_stabilizable),
    CheckDef(
        "plant_detectable", "(A_p, C_p) detectable", "THEORY 3.5",
        "rank [A_p - lambda I; C_p] = n_p for every eigenvalue with Re >= 0",
        "PBH (dual) at every eigenvalue of A_p with Re >= 0, singular-value rank test",
        "The plant has an unstable or marginal mode the outputs do not show: no controller can observe it.",
        conditions.check_plant_detectable),
    CheckDef(
        "augmented_stabilizable", "(A_cont, B_cont) stabilizable", "THEORY 3.6",
        "the augmented pair (A_cont, B_cont) is stabilizable (PBH)",
        "PBH for the plant with the decoder filter (A_cont, B_cont)",
        "The plant together with the decoder filter has a mode the input cannot reach.",
        conditions.check_augmented_stabilizable),
    CheckDef(
        "augmented_detectable", "(A_cont, C_cont) detectable", "THEORY 3.6",
        "the augmented pair (A_cont, C_cont) is detectable (PBH)",
        "PBH (dual) for the plant with the decoder filter (A_cont, C_cont)",
        "The plant together with the decoder filter has a mode the decoded signal does not show.",
        conditions.check_augmented_detectable),
    CheckDef(
        "nonlinearity_lipschitz", "Declared nonlinearity bound holds", "THEORY 4",
        "the declared Lipschitz constant L_j of phi_j holds (sup |phi_j'| <= L_j proven by interval arithmetic "
        "on the symbolic derivative; samples can only refute)",
        "the declared Lipschitz constant of phi, proven by interval arithmetic on the symbolic derivative; a "
        "refuting sample is a counterexample",
        "The declared bound (Lipschitz constant) of the plant nonlinearity is not proven: the certificate would "
        "rest on an unverified assumption.",
        conditions.check_lipschitz),
    CheckDef(
        "signal_bounds", "Noise and disturbance bounds", "THEORY 4",
        "sup-norm bounds of known signals are proven by interval arithmetic; declared bounds are used only where "
        "proven",
        "sup-norm bounds of noise/disturbance, proven by interval arithmetic (sinusoid sums recognised); fails "
        "when a signal has no finite proven bound",
        "A bound on the noise or disturbance could not be established.",
        conditions.check_signals),
    CheckDef(
        "iss_lmi", "Sigma_cont is ISS", "THEORY 3.7 / 4",
        "Sigma_cont = (x_p, x_fn, x_c) is ISS w.r.t. (d, w, y_hat_e): V = x'Px with V' <= -lambda V + sum mu_g "
        "|v_g|^2 (S-procedure LMI, cvxpy + Clarabel, re-verified); LTI case: the closed-loop matrix is Hurwitz, "
        "gains computed",
        "Sigma_cont ISS: S-procedure LMI (cvxpy + Clarabel), decay-rate search, re-verified eigenvalues; LTI: "
        "Hurwitz + exact peak-to-peak gains",
        "No proof was found that the continuous part of the loop is input-to-state stable: the Lyapunov "
        "inequality (LMI) has no verified solution, so no bound on x_p holds.",
        conditions.check_iss),
    CheckDef(
        "small_gain", "Small-gain test", "THEORY 3.8",
        "for y = C_p x_p + w, n_f = n_y, C_f = I, B_f = -A_f: plant+controller ISS w.r.t. the measurement with "
        "gain gamma_w, filter mismatch y~ = C_p x_p - y_hat_n with gain theta_x from (x_p, x_c); small-gain "
        "2 theta_x gamma_w < 1",
        "seed Prop. 3 / Lemma 2 test 2 theta_x gamma_w < 1 where it applies (skip with the reason otherwise)",
        "The small-gain test fails: the loop gain through the filter mismatch is at least 1.",
        conditions.check_small_gain),
    CheckDef(
        "region_invariance", "Trajectories stay where the nonlinearity bound holds", "THEORY 4",
        "a Lipschitz constant proven on a region only is used only for trajectories proven to stay in it: a "
        "sublevel set of the ISS Lyapunov function inside the region contains the ultimate set and the initial "
        "conditions",
        "a Lipschitz constant proven on a region only: a sublevel set of the ISS Lyapunov function inside the "
        "region holds the ultimate set and every initial condition of the spec (the certified initial set is "
        "stated), or the check fails",
        "The nonlinearity's bound is proven only on a region, and it could not be shown that the trajectories "
        "stay in it (from the spec's initial conditions, or in steady state): outside the region the bound, and "
        "every number built on it, may be false.",
        conditions.check_region_invariance, after_bounds=True),
    CheckDef(
        "zeno_dwell_time", "Zeno-free with a dwell time", "THEORY 3.9",
        "with alpha = Delta no Zeno behaviour; the inter-spike time of neuron (i,l) is at least Delta_il / "
        "sup|y_i| (sup from the predicted ultimate bound)",
        "alpha = Delta rules out Zeno; minimum inter-spike time Delta / sup y per neuron (fails only when alpha = "
        "Delta or a Hurwitz decoder fails; warns, naming the case, when a bound on y was not computed or overflows)",
        "Zeno behaviour (infinitely many spikes in finite time) is not excluded: the spike amplitudes do not match "
        "the thresholds, or a decoder filter is not stable.",
        conditions.check_zeno, after_bounds=True),
    CheckDef(
        "bounds", "Quantitative bounds", "THEORY 4",
        "for every threshold and the continuous baseline, a finite predicted ultimate bound on |x_p|, a finite "
        "envelope c exp(-sigma t)|X0| + b valid for all t and, per neuron, a positive minimum inter-spike time",
        "every case (threshold, continuous baseline) has a finite ultimate bound, envelope and dwell time; when "
        "only this fails the verdict is **STABLE, NO QUANTITATIVE BOUND** (`certified` true, `bounds_certified` "
        "false, exit 1), with the reason and what to try",
        "The loop is stable, but no quantitative bound could be certified for some case (no envelope, or a bound "
        "that is not finite): there is nothing to size thresholds with or to check a simulation against.",
        conditions.check_bounds, after_bounds=True, quantitative=True),
    CheckDef(
        "bound_quality", "Bounds are not vacuous", "THEORY 4.4",
        "every computed bound is within the vacuity criteria (tolerances vacuous_*): the envelope family's "
        "smallest constant, the ultimate bound over the largest initial deviation, the spike rate and the dwell "
        "time from t = 0; a bound beyond them is sound but vacuous (warn, with the cause and what to try)",
        "a sound bound far beyond anything usable (envelope constant > 1e6, ultimate bound > 1e3 times the largest "
        "initial deviation, spike rate > 1e6/s, dwell time < 1e-9 s) is marked **vacuous** (warn) with its cause; "
        "`check` fails it unless `--allow-vacuous`",
        "A certified bound is sound but vacuous: far beyond anything a user could act on (an envelope constant of "
        "millions, a dwell time of nanoseconds). The detail names the cause (often the conditioning of the "
        "loop) and what to try.",
        quality.check_bound_quality, after_bounds=True),
)

def _actuator(fn: Callable[..., CheckResult]) -> Callable[[CheckContext], CheckResult]:
    return lambda ctx: fn(ctx.low, ctx.tol, link="actuator")


def _actuator_amplitude(ctx: CheckContext) -> CheckResult:
    return conditions.worst([structural.check_amplitude_threshold(low, ctx.tol, link="actuator")
                             for low in ctx.lowered])


#: The checks of a spiking actuator link (THEORY section 7), run after the sensor
#: link's decoder checks when the loop has one; ids name the link.
ACTUATOR_CHECKS: tuple[CheckDef, ...] = (
    CheckDef(
        "actuator.decoder_hurwitz", "Actuator filter A_g is Hurwitz", "THEORY 7 / 3.1",
        "every eigenvalue of A_g has Re < 0", "A_g Hurwitz (margin -max Re eig), spiking actuator link",
        "The actuator's spike decoder filter is not stable (A_g has an eigenvalue with non-negative real part), so "
        "the error introduced by spiking the control signal is not forgotten and can grow without bound.",
        _actuator(structural.check_decoder_hurwitz)),
    CheckDef(
        "actuator.amplitude_threshold", "Actuator spike amplitude equals threshold", "THEORY 7 / 3.2",
        "alpha^u = Delta^u per neuron, or alpha^u/Delta^u equal for both neurons of a channel",
        "alpha^u = Delta^u, or equal ratio per channel (gain absorbed into B_g), for every threshold",
        "The actuator link's spike amplitudes do not match its thresholds (alpha = Delta, or one common ratio per "
        "channel). With mismatched ratios the encoder is not a gain and the bounds do not apply.",
        _actuator_amplitude),
    CheckDef(
        "actuator.decoder_input_rank", "B_g has full column rank", "THEORY 7 / 3.3", "B_g full column rank",
        "B_g full column rank (smallest singular value), spiking actuator link",
        "The actuator filter's input matrix B_g loses rank: some control channel never reaches the actuator.",
        _actuator(structural.check_decoder_input_rank)),
    CheckDef(
        "actuator.decoder_zeros", "Actuator filter has no zeros in the closed RHP", "THEORY 7 / 3.4",
        "[[A_g - lambda I, B_g], [C_g, 0]] has full column rank for all Re(lambda) >= 0",
        "no invariant zero of (A_g, B_g, C_g) with Re >= 0 (zeros listed), spiking actuator link",
        "The actuator filter has a zero in the closed right half plane, so some control signals are blocked or "
        "inverted-unstably on their way to the plant.",
        _actuator(structural.check_decoder_zeros)),
)

CHECK_IDS: tuple[str, ...] = tuple(c.id for c in CHECKS)
#: Every check id a certificate may hold: :data:`CHECK_IDS` and the actuator link's.
ALL_CHECK_IDS: tuple[str, ...] = CHECK_IDS + tuple(c.id for c in ACTUATOR_CHECKS)
QUANTITATIVE_CHECKS: frozenset[str] = frozenset(c.id for c in CHECKS if c.quantitative)
_BY_ID = {c.id: c for c in CHECKS + ACTUATOR_CHECKS}


def checks_for(low: LoweredLoop, base: tuple[CheckDef, ...] = CHECKS) -> tuple[CheckDef, ...]:
    """The checks of a loop, in order: ``base`` (:data:`CHECKS`), with
    :data:`ACTUATOR_CHECKS` after the sensor link's decoder checks when the actuator
    link spikes."""
    if not low.link("actuator").spiking:
        return base
    ids = [c.id for c in base]
    at = ids.index("decoder_zeros") + 1 if "decoder_zeros" in ids else len(base)
    return base[:at] + ACTUATOR_CHECKS + base[at:]


def markdown_table() -> str:
    """The table of checks of docs/cli.md (``id``, reference, what is checked), one row per
    declaration; ``tests/certify/test_registry.py`` holds docs/cli.md to it."""
    rows = ["| id | THEORY | condition |", "|---|---|---|"]
    rows += [f"| `{c.id}` | {c.theory.removeprefix('THEORY ')} | {c.summary} |" for c in CHECKS + ACTUATOR_CHECKS]
    return "\n".join(rows) + "\n"


def definition(check_id: str) -> CheckDef:
    """The declaration of a check by id (KeyError for an unknown id)."""
    return _BY_ID[check_id]


def sync_docs(root: Path, *, write: bool = False) -> list[str]:
    """The documents derived from :data:`CHECKS`: the table of checks of docs/cli.md and the
    certificate and design schemas' lists of check ids.  Returns the files that are out of date;
    with ``write``, rewrites them first (``make sync-docs`` after adding a check)."""
    stale = []
    readme = root / "docs" / "cli.md"
    text = readme.read_text(encoding="utf-8")
    start = text.index("| id | THEORY | condition |")
    end = text.index("\n\n", start) + 1
    new_text = text[:start] + markdown_table() + text[end:]
    if new_text != text:
        stale.append(str(readme))
        if write:
            readme.write_text(new_text, encoding="utf-8")
    schema_path = root / "docs" / "schema" / "certificate.schema.json"
    schema = json.loads(schema_path.read_text(encoding="utf-8"))
    checks = schema["properties"]["checks"]
    want_enum = list(ALL_CHECK_IDS)
    want_all = [{"contains": {"properties": {"id": {"const": c}}}, "minContains": 1, "maxContains": 1}
                for c in CHECK_IDS]
    if schema["$defs"]["check"]["properties"]["id"]["enum"] != want_enum or checks.get("allOf") != want_all:
        stale.append(str(schema_path))
        if write:
            schema["$defs"]["check"]["properties"]["id"]["enum"] = want_enum
            checks["allOf"] = want_all
            schema_path.write_text(json.dumps(schema, indent=2) + "\n", encoding="utf-8")
    design_path = root / "docs" / "schema" / "design.schema.json"
    design = json.loads(design_path.read_text(encoding="utf-8"))
    failed = design["properties"]["certificate"]["properties"]["failed"]["items"]
    if failed.get("enum") != want_enum:
        stale.append(str(design_path))
        if write:
            failed["enum"] = want_enum
            design_path.write_text(json.dumps(design, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    return stale

