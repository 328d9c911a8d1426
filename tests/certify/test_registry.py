"""The check registry: one declaration per check, and everything derived from it."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
from memo import certified

import spikecert.certify.core as core
from spikecert.certify import CHECK_IDS, certify
from spikecert.certify.registry import (
    ALL_CHECK_IDS,
    CHECKS,
    ENCODER_CHECKS,
    LINK_CHECKS,
    QUANTITATIVE_CHECKS,
    CheckDef,
    definition,
    markdown_table,
    sync_docs,
)
from spikecert.reports.html import PLAIN_REASONS
from spikecert.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]


def test_ids_are_unique_and_derived_from_the_declarations():
    assert CHECK_IDS == tuple(c.id for c in CHECKS)
    assert len(set(CHECK_IDS)) == len(CHECK_IDS)
    assert QUANTITATIVE_CHECKS == {"bounds"}
    assert PLAIN_REASONS == {c.id: c.plain for c in CHECKS + LINK_CHECKS + ENCODER_CHECKS}
    assert set(ALL_CHECK_IDS) == set(CHECK_IDS) | {c.id for c in LINK_CHECKS + ENCODER_CHECKS}
    assert len(set(ALL_CHECK_IDS)) == len(ALL_CHECK_IDS)
    assert all(c.id.startswith("actuator.") for c in LINK_CHECKS)
    # the encoder conditions: one per link, the sensor's unprefixed, judged on the bounds
    assert [c.id for c in ENCODER_CHECKS] == ["refractory_never_binds", "leak_silence", "refractory_clamp_closes",
                                              "actuator.refractory_never_binds", "actuator.leak_silence",
                                              "actuator.refractory_clamp_closes"]
    assert all(c.after_bounds and c.gates_bounds == "not_fail" and not c.quantitative for c in ENCODER_CHECKS)


def test_every_declaration_is_complete_and_cites_a_theory_section():
    theory = (ROOT / "docs" / "THEORY.md").read_text(encoding="utf-8")
    for c in CHECKS + LINK_CHECKS + ENCODER_CHECKS:
        assert c.title and c.condition and c.summary and len(c.plain) > 40, c.id
        assert re.fullmatch(r"THEORY \d(\.\d)?( / \d(\.\d)?)?", c.theory), c.theory
        for ref in re.findall(r"\d(?:\.\d)?", c.theory.removeprefix("THEORY ")):
            section, _, item = ref.partition(".")
            assert f"## {section}." in theory, (c.id, ref)
            if item:  # the items of section 3 are numbered "0." .. "9."
                assert re.search(rf"^{item}\. ", theory, re.M), (c.id, ref)


def test_the_docs_table_and_the_schema_ids_are_the_registry():
    reference = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert markdown_table() in reference
    assert sync_docs(ROOT) == []  # `make sync-docs` regenerates both from the registry


def test_sync_docs_finds_and_fixes_a_stale_table(tmp_path):
    (tmp_path / "docs" / "schema").mkdir(parents=True)
    reference = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    (tmp_path / "docs" / "cli.md").write_text(reference.replace("| `bounds` |", "| `bounds_old` |"), encoding="utf-8")
    schema = (ROOT / "docs" / "schema" / "certificate.schema.json").read_text(encoding="utf-8")
    (tmp_path / "docs" / "schema" / "certificate.schema.json").write_text(schema.replace('"small_gain"', '"x"'),
                                                                          encoding="utf-8")
    design = (ROOT / "docs" / "schema" / "design.schema.json").read_text(encoding="utf-8")
    (tmp_path / "docs" / "schema" / "design.schema.json").write_text(design.replace('"small_gain"', '"x"'),
                                                                     encoding="utf-8")
    assert len(sync_docs(tmp_path)) == 3
    assert len(sync_docs(tmp_path, write=True)) == 3 and sync_docs(tmp_path) == []
    assert (tmp_path / "docs" / "cli.md").read_text(encoding="utf-8") == reference
    assert (tmp_path / "docs" / "schema" / "design.schema.json").read_text(encoding="utf-8") == design


def test_a_certificate_names_and_states_each_check_as_declared(cart_spec):
    cert = certified(load_spec(cart_spec))  # the session's memo (tests/memo.py)
    assert tuple(c.id for c in cert.checks) == CHECK_IDS
    for c in cert.checks:
        d = definition(c.id)
        assert (c.title, c.condition) == (d.title, f"{d.theory}: {d.condition}")


def test_a_function_wired_to_the_wrong_declaration_is_an_error(cart_spec):
    wrong = dataclasses.replace(definition("decoder_hurwitz"), id="decoder_zeros")
    with pytest.raises(RuntimeError, match="returned a result for 'decoder_hurwitz'"):
        certify_with(load_spec(cart_spec), CHECKS + (wrong,))


def certify_with(study, checks):
    mp = pytest.MonkeyPatch()
    try:
        mp.setattr(core, "CHECKS", checks)
        return certify(study)
    finally:
        mp.undo()


def test_adding_a_check_is_one_declaration(cart_spec):
    """A new declaration is run, reported in order and decides the verdict, with no other
    change: here a check that fails when the decoder is faster than 5 rad/s."""
    def slow_decoder(ctx):
        fast = float(max(abs(ctx.low.link("sensor").filter[0].diagonal())))
        d = definition_of_new
        return d.result("fail" if fast > 5 else "pass", f"fastest decoder pole {fast:g} rad/s", margin=5 - fast)

    definition_of_new = CheckDef("decoder_slow", "Decoder slower than 5 rad/s", "THEORY 3.1",
                                 "every eigenvalue of A_f has |Re| <= 5", "a made-up example check",
                                 "The decoder is faster than this made-up example allows, so it fails.",
                                 slow_decoder)
    cert = certify_with(load_spec(cart_spec), CHECKS + (definition_of_new,))
    assert cert.checks[-1].id == "decoder_slow" and cert.checks[-1].status == "fail"
    assert cert.checks[-1].condition == "THEORY 3.1: every eigenvalue of A_f has |Re| <= 5"
    assert cert.verdict == "not_certified"  # an assumption that fails is not a quantitative check


def test_the_per_link_checks_come_from_one_template():
    """The sensor's decoder checks (ids of version 1) and the actuator's (``actuator.*``) are
    one template instantiated per link; a link of another role gets ``<name>.*`` ids and its
    role's matrix names, with nothing else to write (issue 25)."""
    from spikecert.certify.registry import link_checks
    from spikecert.model import Role

    def texts(defs):
        return [(c.id, c.title, c.theory, c.condition, c.summary, c.plain) for c in defs]

    ids = ("decoder_hurwitz", "amplitude_threshold", "decoder_input_rank", "decoder_zeros")
    assert texts(link_checks("sensor")) == texts(definition(i) for i in ids)
    assert texts(link_checks("actuator")) == texts(definition(f"actuator.{i}") for i in ids)
    relay = link_checks("relay", Role("relay", source="y", destination="yhat", symbol="r", error="r_hat_e",
                                      superscript="^r"))
    assert [c.id for c in relay] == [f"relay.{i}" for i in ids]
    assert [c.title for c in relay] == ["Relay filter A_r is Hurwitz", "Relay spike amplitude equals threshold",
                                        "B_r has full column rank", "Relay filter has no zeros in the closed RHP"]
    assert relay[1].condition == "alpha^r = Delta^r per neuron, or alpha^r/Delta^r equal for both neurons of a channel"
    assert relay[0].theory == "THEORY 7 / 3.1" and "relay link" in relay[0].plain


def test_what_the_bounds_rest_on_is_declared_by_each_check():
    """CheckContext.can_bound reads each check's ``gates_bounds`` instead of ids written in it."""
    from spikecert.certify.registry import bounds_allowed
    from spikecert.certify.result import CheckResult

    assert {c.id: c.gates_bounds for c in CHECKS if c.gates_bounds != "not_fail"} == {"iss_lmi": "pass",
                                                                                        "small_gain": "none"}

    def results(**status):
        return {i: CheckResult(id=i, title=i, status=s, margin=None, detail="", condition="")
                for i, s in status.items()}

    assert bounds_allowed(results(equilibrium="pass", iss_lmi="pass", small_gain="fail"))
    assert not bounds_allowed(results(equilibrium="pass", iss_lmi="skip"))  # iss_lmi must pass
    assert not bounds_allowed(results(equilibrium="fail", iss_lmi="pass"))
    assert not bounds_allowed(results(**{"actuator.decoder_zeros": "fail", "iss_lmi": "pass"}))
    assert not bounds_allowed(results(**{"relay.decoder_zeros": "fail", "iss_lmi": "pass"}))  # a new link's too
    assert bounds_allowed(results(iss_lmi="pass", bound_quality="warn"))
