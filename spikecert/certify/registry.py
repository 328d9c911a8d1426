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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from ..model.links import ROLES, SENSOR, LinkWords, Role
from . import checks as structural
from . import conditions, quality
from .result import CheckResult, Status

if TYPE_CHECKING:  # pragma: no cover
    from ..model import LoweredLoop
    from .context import CheckContext

__all__ = ["CheckDef", "CHECKS", "LINK_CHECKS", "ENCODER_CHECKS", "encoder_checks", "CHECK_IDS", "ALL_CHECK_IDS",
           "QUANTITATIVE_CHECKS", "checks_for",
           "bounds_allowed", "definition", "markdown_table", "sync_docs"]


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
    gates_bounds
        What the per-case bounds need of it (:attr:`CheckContext.can_bound`): "not_fail"
        (the default: a failure withholds them), "pass" (they rest on it: ``iss_lmi``) or
        "none" (they do not rest on it: a failed small-gain test is fine, ISS rests on
        iss_lmi).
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
    gates_bounds: Literal["not_fail", "pass", "none"] = "not_fail"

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


def _placed(low: LoweredLoop, role: Role) -> str:
    """The name of the loop's link in the place of ``role`` (the link into its destination:
    a role declared under another name in the sensor's place has the sensor's checks)."""
    return low.link_into(role.destination).name


def _on_link(fn: Callable[..., CheckResult], role: Role) -> Callable[[CheckContext], CheckResult]:
    """A structural check of one link's filter, on the loop's first threshold."""
    return lambda ctx: fn(ctx.low, ctx.tol, link=_placed(ctx.low, role))


def _amplitude_on(role: Role) -> Callable[[CheckContext], CheckResult]:
    """Check 2 of one link for every threshold of the study: the worst case is reported."""
    return lambda ctx: conditions.worst([structural.check_amplitude_threshold(low, ctx.tol, link=_placed(low, role))
                                         for low in ctx.lowered])


def link_checks(link: str, role: Role | None = None) -> tuple[CheckDef, ...]:
    """The checks of a spiking link's encoder and filter (THEORY 3.1-3.4; section 7 for a
    link other than the sensor), one template for every link: decoder Hurwitz, amplitude =
    threshold, input rank, no zeros in the closed RHP.  The ids are ``decoder_hurwitz``, ...
    for a link of an unprefixed role (the sensor's, as in version 1) and
    ``<name>.decoder_hurwitz``, ... for the others; ``role`` (default: the role named
    ``link``) names its filter (A_f, A_g, ...), its neurons (alpha^u) and its words
    (:class:`~spikecert.model.links.LinkWords`), and places it: the checks run on the
    loop's link into the role's destination."""
    role = role or ROLES[link]
    w: LinkWords = role.words

    def say(text: str) -> str:
        return text.format(name=link, Name=link.capitalize(), s=role.symbol, r=role.superscript)

    s, r, i = role.symbol, role.superscript, say(w.prefix)
    theory, tail = f"THEORY {say(w.section)}", say(w.tail)
    return (
        CheckDef(
            i + "decoder_hurwitz", f"{say(w.filter)} A_{s} is Hurwitz", theory + "3.1",
            f"every eigenvalue of A_{s} has Re < 0", f"A_{s} Hurwitz (margin -max Re eig){tail}", say(w.plain[0]),
            _on_link(structural.check_decoder_hurwitz, role)),
        CheckDef(
            i + "amplitude_threshold", f"{say(w.spike)} amplitude equals threshold", theory + "3.2",
            f"alpha{r} = Delta{r} per neuron, or alpha{r}/Delta{r} equal for both neurons of a channel",
            f"alpha{r} = Delta{r}, or equal ratio per channel ({w.gain} absorbed into B_{s}), for every threshold",
            say(w.plain[1]), _amplitude_on(role)),
        CheckDef(
            i + "decoder_input_rank", f"B_{s} has full column rank", theory + "3.3", f"B_{s} full column rank",
            f"B_{s} full column rank (smallest singular value){tail}", say(w.plain[2]),
            _on_link(structural.check_decoder_input_rank, role)),
        CheckDef(
            i + "decoder_zeros", f"{say(w.filter)} has no zeros in the closed RHP", theory + "3.4",
            f"[[A_{s} - lambda I, B_{s}], [C_{s}, 0]] has full column rank for all Re(lambda) >= 0{w.zeros_note}",
            f"no invariant zero of (A_{s}, B_{s}, C_{s}) with Re >= 0 (zeros listed){tail}", say(w.plain[3]),
            _on_link(structural.check_decoder_zeros, role)),
    )


def encoder_checks(link: str, role: Role | None = None) -> tuple[CheckDef, ...]:
    """The regional conditions of a link's encoder kind (THEORY 9), one template for every
    link like :func:`link_checks`: a link has those its encoder lists in
    :attr:`~spikecert.model.encoders.AbstractEncoder.conditions` (:func:`checks_for`).  They
    judge the bounds (``after_bounds``): a failure means not certified.  They are
    ``refractory_never_binds`` (postpone), ``refractory_clamp_closes`` (clamp) and
    ``leak_silence`` (THEORY 9.2), ``<name>.<id>`` for a prefixed role."""
    role = role or ROLES[link]
    w: LinkWords = role.words
    tail = w.tail.format(name=link)
    rid = role.prefix(link) + "refractory_never_binds"
    lid = role.prefix(link) + "leak_silence"
    cid = role.prefix(link) + "refractory_clamp_closes"
    return (
        CheckDef(
            rid, "Refractory window never binds", "THEORY 9.1",
            "9.1.2, postpone semantics: tau_r Y_il <= Delta_il for every neuron and threshold, Y_il the certificate's "
            "all-time bound of the neuron's input (s^+ or s^-, from t = 0 over the spec's initial conditions); the "
            "trajectory is "
            "then the ideal one, so every bound holds unchanged (margin min Delta / (tau_r Y) - 1); skip for tau_r = 0",
            f"refractory encoder (postpone): tau_r Y <= Delta per neuron, Y the all-time input bound (margin "
            f"min Delta / (tau_r Y) - 1, the worst neuron and the largest tau_r that passes){tail}",
            "The refractory period may delay a spike (the neuron's window may bind): the loop is then not the ideal "
            "one the bounds are for, and the route that bounds a binding window is not implemented yet. Shorten the "
            "refractory period (the detail gives the largest that passes), raise the threshold, or shrink the initial "
            "set.",
            lambda ctx: conditions.check_refractory_never_binds(ctx, _placed(ctx.low, role), rid),
            after_bounds=True),
        CheckDef(
            lid, "Leaky neurons transmit", "THEORY 9.2",
            "9.2, silence zone: a neuron never fires while its input is at or below a_il Delta_il; fails when both "
            "neurons of a channel have certified steady input bounds Y_il <= a_il Delta_il (the channel is proven "
            "silent once the transient has decayed; margin min over channels of max_l Y / (a Delta) - 1); skip for "
            "a = 0",
            f"leaky encoder: the silence thresholds a Delta per neuron, and no channel whose certified steady inputs "
            f"are all below them (margin max_l Y / (a Delta) - 1){tail}",
            "The leak swallows the whole certified range of a channel's signal: its neurons never fire once the "
            "transient has decayed, so the link transmits nothing there. Lower the leak or the threshold (a Delta "
            "is the smallest input that is transmitted).",
            lambda ctx: conditions.check_leak_silence(ctx, _placed(ctx.low, role), lid),
            after_bounds=True),
        CheckDef(
            cid, "Clamp's lost charge closes", "THEORY 9.1",
            "9.1.4, clamp semantics: the all-time bound Y of the encoded rows is the fixed point of Lemma 9.0.2, "
            "Y = (ideal reach from the spec's initial set) + (the lost charge's window sums at Y), iterated from the "
            "ideal reach and verified strictly (Phi(Y) < Y); the bounds add the lost charge (margin: the certified "
            "initial radius, the largest |X0| that closes, over the spec's, minus 1)",
            f"refractory encoder (clamp): the lost charge's fixed point closes strictly from the initial set (margin "
            f"certified initial radius / the spec's - 1; the rounds, the all-time and limsup Y){tail}",
            "The clamped refractory period loses the charge that arrives in its windows, and the bound on that loss "
            "grows with the bound on the signal faster than the signal's bound can absorb: the fixed point does not "
            "close, so no bound holds. Shorten the refractory period, raise the threshold, shrink the initial set "
            "(the detail gives the largest that closes), or use the postpone semantics, which loses nothing.",
            lambda ctx: conditions.check_refractory_clamp_closes(ctx, _placed(ctx.low, role), cid),
            after_bounds=True),
    )


CHECKS: tuple[CheckDef, ...] = (
    CheckDef(
        "equilibrium", "Target is an equilibrium", "THEORY 3.0",
        "with x_p = 0, filter and controller at their steady states and u = u_0, every derivative is zero "
        "up to equilibrium_offset_rel of the terms' magnitudes (the rounding of computed set points); every "
        "residual, with its rounding limit, is a constant disturbance that every bound carries",
        "x_p = 0 with filter and controller at rest is an equilibrium up to the rounding of set points computed "
        "in double precision (1e-10 relative); every residual, with its rounding limit, is carried by every bound "
        "as a constant disturbance",
        "The target is not a resting point of the closed loop: with the plant at the target and the filter and "
        "controller at their steady states, something still moves. Check the set-point constants (x*, u*) and "
        "the output offset y0.",
        _structural(structural.check_equilibrium)),
    *link_checks(SENSOR.name, SENSOR),  # decoder_hurwitz, amplitude_threshold, decoder_input_rank, decoder_zeros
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
        conditions.check_iss, gates_bounds="pass"),
    CheckDef(
        "small_gain", "Small-gain test", "THEORY 3.8",
        "for y = C_p x_p + w, n_f = n_y, C_f = I, B_f = -A_f: plant+controller ISS w.r.t. the measurement with "
        "gain gamma_w, filter mismatch y~ = C_p x_p - y_hat_n with gain theta_x from (x_p, x_c); small-gain "
        "2 theta_x gamma_w < 1",
        "seed Prop. 3 / Lemma 2 test 2 theta_x gamma_w < 1 where it applies (skip with the reason otherwise)",
        "The small-gain test fails: the loop gain through the filter mismatch is at least 1.",
        conditions.check_small_gain, gates_bounds="none"),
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
        "with alpha = Delta, a Hurwitz decoder and Sigma_cont ISS (trajectories in the region of a local Lipschitz "
        "constant) no Zeno behaviour; the inter-spike time of neuron (i,l) is at least Delta_il / sup|y_i| (sup "
        "from the predicted ultimate bound)",
        "alpha = Delta with ISS rules out Zeno; minimum inter-spike time Delta / sup y per neuron (fails only when "
        "alpha = Delta or a Hurwitz decoder fails; warns that Zeno-freeness is not established when ISS (iss_lmi) "
        "or, for a Lipschitz constant proven on a region only, region invariance fails, or a refractory window may "
        "bind (refractory_never_binds fails), and, naming the case, when a bound on y was not computed or overflows)",
        "Zeno behaviour (infinitely many spikes in finite time) is not excluded: the spike amplitudes do not match "
        "the thresholds, a decoder filter is not stable, or the loop is not proven ISS (or not proven to stay where "
        "its nonlinearity bound holds), so a solution may escape in finite time.",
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
        "smallest constant, the ultimate bound over the larger of the largest initial deviation and what the noise "
        "alone makes the loop attain, the spike rate and the dwell time from t = 0; a bound beyond them is sound "
        "but vacuous (warn, with the cause and what to try); the detail says what was judged",
        "a sound bound far beyond anything usable (envelope constant > 1e6, ultimate bound > 1e3 times the larger "
        "of the largest initial deviation and the noise's own scale, spike rate > 1e6/s, dwell time < 1e-9 s) is "
        "marked **vacuous** (warn) with its cause; `check` fails it unless `--allow-vacuous`",
        "A certified bound is sound but vacuous: far beyond anything a user could act on (an envelope constant of "
        "millions, a dwell time of nanoseconds). The detail names the cause from the computed numbers (an output "
        "offset, the conditioning of the loop, the thresholds, the noise) and what to try.",
        quality.check_bound_quality, after_bounds=True),
)

#: The checks of each declared role's link (:data:`~spikecert.model.ROLES`) whose ids name
#: it (THEORY section 7; not the sensor's, which are in :data:`CHECKS`), by link name: run
#: after the sensor link's decoder checks when the loop's link spikes.
_DECLARED: dict[str, tuple[CheckDef, ...]] = {name: link_checks(name, role) for name, role in ROLES.items()
                                              if not role.unprefixed}
#: Every check of :data:`_DECLARED`, in the order of the roles.
LINK_CHECKS: tuple[CheckDef, ...] = tuple(c for checks in _DECLARED.values() for c in checks)
#: The encoder conditions of each declared role's link (:func:`encoder_checks`), by link name:
#: a loop has those its links' encoders list.
_ENCODER_DECLARED: dict[str, tuple[CheckDef, ...]] = {name: encoder_checks(name, role) for name, role in ROLES.items()}
#: Every check of :data:`_ENCODER_DECLARED`, in the order of the roles.
ENCODER_CHECKS: tuple[CheckDef, ...] = tuple(c for checks in _ENCODER_DECLARED.values() for c in checks)

CHECK_IDS: tuple[str, ...] = tuple(c.id for c in CHECKS)
#: Every check id a certificate may hold: :data:`CHECK_IDS`, :data:`LINK_CHECKS`' and
#: :data:`ENCODER_CHECKS`'.
ALL_CHECK_IDS: tuple[str, ...] = CHECK_IDS + tuple(c.id for c in LINK_CHECKS + ENCODER_CHECKS)
QUANTITATIVE_CHECKS: frozenset[str] = frozenset(c.id for c in CHECKS if c.quantitative)
_BY_ID = {c.id: c for c in CHECKS + LINK_CHECKS + ENCODER_CHECKS}
#: The checks of links whose role is declared outside :data:`~spikecert.model.ROLES`, by id,
#: as :func:`checks_for` made them from the template (a role is a declaration: its checks
#: need no line here).
_TEMPLATED: dict[str, CheckDef] = {}


def checks_for(low: LoweredLoop, base: tuple[CheckDef, ...] = CHECKS) -> tuple[CheckDef, ...]:
    """The checks of a loop, in order: ``base`` (:data:`CHECKS`, which holds the sensor
    link's), with the checks of every other spiking link (:func:`link_checks`, in the
    loop's order) after the sensor link's decoder checks."""
    others = tuple(c for lk in low.spiking if not lk.role.unprefixed for c in _link_checks(lk.name, lk.role))
    regional = tuple(c for lk in low.spiking for c in _encoder_checks(lk.name, lk.role)
                     if lk.encoder is not None and c.id.removeprefix(lk.role.prefix(lk.name)) in lk.encoder.conditions)
    if regional:  # judged on the bounds, before anything that reads them (zeno_dwell_time, bounds)
        ids = [c.id for c in base]
        at = ids.index("region_invariance") + 1 if "region_invariance" in ids else len(base)
        base = base[:at] + regional + base[at:]
    if not others:
        return base
    ids = [c.id for c in base]
    at = ids.index("decoder_zeros") + 1 if "decoder_zeros" in ids else len(base)
    return base[:at] + others + base[at:]


def _encoder_checks(link: str, role: Role) -> tuple[CheckDef, ...]:
    """The encoder conditions of a link (:data:`ENCODER_CHECKS` for a link named after its
    declared role, in that role), else its template's (:func:`encoder_checks`)."""
    return _declared_or_made(link, role, _ENCODER_DECLARED, encoder_checks)


def _link_checks(link: str, role: Role) -> tuple[CheckDef, ...]:
    """The declared checks of a link (:data:`LINK_CHECKS`: a link named after its declared
    role, in that role), else its template's (:func:`link_checks`)."""
    return _declared_or_made(link, role, _DECLARED, link_checks)


def _declared_or_made(link: str, role: Role, declared: Mapping[str, tuple[CheckDef, ...]],
                      template: Callable[[str, Role], tuple[CheckDef, ...]]) -> tuple[CheckDef, ...]:
    """``declared[link]`` when ``link`` is a declared role's name in that role, else the
    checks ``template`` makes for it, which :func:`definition` then finds (_TEMPLATED)."""
    found = declared.get(link)
    if found is not None and ROLES[link] == role:
        return found
    made = template(link, role)
    _TEMPLATED.update((c.id, c) for c in made if c.id not in _BY_ID)
    return made


def markdown_table() -> str:
    """The table of checks of docs/cli.md (``id``, reference, what is checked), one row per
    declaration; ``tests/certify/test_registry.py`` holds docs/cli.md to it."""
    rows = ["| id | THEORY | condition |", "|---|---|---|"]
    rows += [f"| `{c.id}` | {c.theory.removeprefix('THEORY ')} | {c.summary} |"
             for c in CHECKS + LINK_CHECKS + ENCODER_CHECKS]
    return "\n".join(rows) + "\n"


def bounds_allowed(results: Mapping[str, CheckResult]) -> bool:
    """Whether the per-case bounds mean something after the checks ``results`` (id ->
    result): every check declared ``gates_bounds="pass"`` passed, and no check failed
    that gates them (:attr:`CheckDef.gates_bounds`; a check of a link's template gates them)."""
    if not all(results.get(c.id) is not None and results[c.id].status == "pass" for c in CHECKS
               if c.gates_bounds == "pass"):
        return False
    known = _BY_ID | _TEMPLATED
    return all(r.status != "fail" or (known[i].gates_bounds == "none" if i in known else False)
               for i, r in results.items())


def definition(check_id: str) -> CheckDef:
    """The declaration of a check by id (KeyError for an unknown id): one of
    :data:`CHECKS`, :data:`LINK_CHECKS`, or of a link in a role declared elsewhere that a
    loop's :func:`checks_for` has met."""
    found = _BY_ID.get(check_id) or _TEMPLATED.get(check_id)
    if found is None:
        raise KeyError(check_id)
    return found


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

