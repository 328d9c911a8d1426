"""``spikecert certify``: exit codes, the certificate JSON, the bundled examples and the
specs that must fail (one per check that can fail)."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path

import pytest
from specfiles import single_loop

from spikecert import __version__
from spikecert.certify import CHECK_IDS
from spikecert.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
REFERENCE_SPEC = EXAMPLES / "single_link_manipulator.toml"
CART_SPEC = EXAMPLES / "cart_pendulum.toml"
FAILING_SPECS = single_loop((EXAMPLES / "failing").glob("*.toml"))
BROKEN_SPECS = sorted((EXAMPLES / "broken").glob("*.toml"))

_FAILS = re.compile(r"^#\s*fails:\s*([\w.]+)\s*$")
_ALSO = re.compile(r"^#\s*also fails:\s*([\w., ]+?)\s*$")


def spec_failure_ids(path: Path) -> tuple[str, frozenset[str]]:
    """The intended failing check of a failing spec (its ``# fails: <check_id>`` line) and the
    full set of checks it must fail (plus the consequences listed in ``# also fails: a, b``)."""
    intended, also = None, set()
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        if m := _FAILS.match(line):
            intended = m.group(1)
        elif m := _ALSO.match(line):
            also |= {s.strip() for s in m.group(1).split(",") if s.strip()}
    if intended is None:
        raise AssertionError(f"{path} has no '# fails: <check_id>' line at the top")
    return intended, frozenset({intended} | also)

REQUIRED_IDS = (
    "equilibrium", "decoder_hurwitz", "amplitude_threshold", "decoder_input_rank", "decoder_zeros",
    "plant_stabilizable", "plant_detectable", "augmented_stabilizable", "augmented_detectable",
    "iss_lmi", "small_gain", "zeno_dwell_time",
)


def _run_json(spec: Path, out: Path, *extra: str) -> tuple[int, dict, str]:
    """Run certify writing the JSON to ``out``; returns (exit code, certificate, stdout)."""
    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = main(["certify", str(spec), "--json", str(out), *extra])
    return code, json.loads(out.read_text()), buf.getvalue()


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "certificate.json"
    return _run_json(REFERENCE_SPEC, out)


@pytest.fixture(scope="module")
def cart_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cart") / "certificate.json"
    return _run_json(CART_SPEC, out)


def _checks(cert: dict) -> dict:
    return {c["id"]: c for c in cert["checks"]}


# --------------------------------------------------------------------------- the examples


@pytest.mark.slow
def test_reference_example_certifies(reference_run):
    code, cert, stdout = reference_run
    assert code == 0
    assert cert["certified"] is True
    assert "CERTIFIED" in stdout and "NOT CERTIFIED" not in stdout
    assert "spikecert certificate: single-link manipulator" in stdout
    checks = _checks(cert)
    assert not [c for c in checks.values() if c["status"] == "fail"]
    assert checks["nonlinearity_lipschitz"]["status"] == "pass"
    assert checks["decoder_hurwitz"]["margin"] == pytest.approx(1.0, rel=1e-12)
    assert checks["decoder_input_rank"]["margin"] == pytest.approx(1.0 - 4e-8, rel=1e-9)
    assert checks["iss_lmi"]["margin"] > 0


@pytest.mark.slow
def test_cart_pendulum_certifies(cart_run):
    code, cert, stdout = cart_run
    assert code == 0, [c["id"] for c in cert["checks"] if c["status"] == "fail"]
    assert cert["certified"] is True
    checks = _checks(cert)
    assert checks["nonlinearity_lipschitz"]["status"] == "skip"  # LTI plant
    assert checks["decoder_hurwitz"]["margin"] == pytest.approx(10.0, rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("run", ["reference_run", "cart_run"])
def test_certificate_json_fields(run, request):
    code, cert, _ = request.getfixturevalue(run)
    for key in ("certified", "checks", "bounds", "tolerances", "solver", "versions", "spec_sha256"):
        assert key in cert, key
    assert isinstance(cert["certified"], bool)
    assert len(cert["spec_sha256"]) == 64
    ids = [c["id"] for c in cert["checks"]]
    assert set(REQUIRED_IDS) <= set(ids)
    assert ids == list(CHECK_IDS)  # stable order
    for c in cert["checks"]:
        assert set(c) >= {"id", "title", "status", "margin", "detail", "condition"}
        assert c["status"] in ("pass", "fail", "warn", "skip")
        assert c["condition"].startswith("THEORY")
        assert c["detail"]
        assert c["margin"] is None or isinstance(c["margin"], (int, float))
    assert set(cert["tolerances"]) >= {"eig_real", "rank_rel", "lmi_margin", "lmi_verify"}
    assert "Clarabel" in cert["solver"]["sdp"]
    assert set(cert["versions"]) >= {"spikecert", "numpy", "scipy", "cvxpy", "clarabel"}
    assert cert["bounds"][0]["delta"] is None  # the continuous baseline first
    for b in cert["bounds"]:
        assert set(b) >= {"delta", "ultimate_bound_xp", "envelope", "min_interspike_time"}
        assert set(b["envelope"]) in ({"c", "sigma", "b"}, {"c", "sigma", "b", "terms"})
        for term in [b["envelope"]] + b["envelope"].get("terms", []):
            assert term["c"] > 0 and term["sigma"] > 0 and term["b"] >= 0
            assert b["ultimate_bound_xp"] <= term["b"] * (1 + 1e-12)  # limsup <= sup
        if b["delta"] is not None:
            isi = b["min_interspike_time"]
            # a neuron that can never fire has an infinite dwell time ("inf" in JSON)
            assert all(v == "inf" or v > 0 for row in isi for v in row)
            assert any(v != "inf" for row in isi for v in row)


@pytest.mark.slow
@pytest.mark.parametrize("run", ["reference_run", "cart_run"])
def test_bounds_grow_with_delta(run, request):
    _, cert, _ = request.getfixturevalue(run)
    base, *rows = cert["bounds"]
    ult = [b["ultimate_bound_xp"] for b in rows]
    assert all(u > base["ultimate_bound_xp"] for u in ult)
    assert ult == sorted(ult)
    # the spike part is linear in Delta; what is left over is the Delta-independent noise part
    deltas = [b["delta"] for b in rows]
    assert [d / deltas[0] for d in deltas] == pytest.approx([1, 10, 100])
    isi = [min(v for r in b["min_interspike_time"] for v in r if v != "inf") for b in rows]
    assert isi == sorted(isi)  # larger threshold: longer dwell


@pytest.mark.slow
def test_reference_bounds_against_closed_forms(reference_run):
    """|y_hat_e| <= 2 l_i Delta per channel (l = 1..4), so its norm is 2 Delta sqrt(30);
    the seed constants are those of THEORY section 2 for A_f = B_f = -diag(1..4)."""
    _, cert, _ = reference_run
    by_delta = {b["delta"]: b for b in cert["bounds"]}
    for delta in (0.01, 0.1, 1.0):
        b = by_delta[delta]
        assert b["tight"]["y_hat_e_norm"] == pytest.approx(2 * delta * math.sqrt(30), rel=1e-8)
        seed = b["seed"]
        # gamma_z = ||B_f|| + int max_i l_i^2 e^{-l_i s} ds: the max switches from 16 e^{-4s} to
        # 9 e^{-3s} at ln(16/9), to 4 e^{-2s} at ln(9/4), to e^{-s} at ln 4.
        integral = (4 * (1 - (9 / 16) ** 4) + 3 * ((9 / 16) ** 3 - (4 / 9) ** 3)
                    + 2 * ((4 / 9) ** 2 - 1 / 16) + 1 / 4)
        assert 4 + integral <= seed["gamma_z"] <= (4 + integral) * (1 + 1e-3)
        assert seed["c_z"] == pytest.approx(8.0, rel=1e-9)  # ||B_f|| (1 + kappa), kappa = 1
        assert seed["alpha_norm"] == pytest.approx(delta * math.sqrt(8), rel=1e-12)
        assert seed["y_hat_e_bound"] > b["tight"]["y_hat_e_norm"]


@pytest.mark.slow
def test_json_to_stdout_is_pure_json(cli):
    res = cli("certify", CART_SPEC, "--json", "-")
    assert res.code == 0
    cert = json.loads(res.out)  # the whole of stdout parses: no table mixed in
    assert cert["certified"] is True
    assert res.out.lstrip().startswith("{") and res.out.rstrip().endswith("}")


@pytest.mark.slow
def test_delta_flag_overrides_the_spec(cli, tmp_path):
    out = tmp_path / "c.json"
    res = cli("certify", CART_SPEC, "--delta", "0.002", "--delta", "0.02", "--json", out, "--quiet")
    assert res.code == 0 and res.out == ""
    cert = json.loads(out.read_text())
    assert [b["delta"] for b in cert["bounds"]] == [None, 0.002, 0.02]


# --------------------------------------------------------------------------- failing specs


def test_there_is_a_failing_spec_per_failable_check():
    assert FAILING_SPECS and BROKEN_SPECS
    intended = {spec_failure_ids(p)[0] for p in FAILING_SPECS}
    assert intended >= {"equilibrium", "decoder_hurwitz", "amplitude_threshold", "decoder_input_rank",
                        "decoder_zeros", "plant_stabilizable", "plant_detectable", "augmented_detectable",
                        "nonlinearity_lipschitz", "iss_lmi", "small_gain"}
    assert len(intended) == len(FAILING_SPECS)  # one spec per check


@pytest.mark.parametrize("spec", FAILING_SPECS, ids=[p.stem for p in FAILING_SPECS])
def test_failing_spec_fails_exactly_the_intended_checks(spec, tmp_path):
    intended, expected = spec_failure_ids(spec)
    code, cert, stdout = _run_json(spec, tmp_path / "c.json")
    failed = {c["id"] for c in cert["checks"] if c["status"] == "fail"}
    assert code == 1
    assert cert["certified"] is False
    assert intended in failed
    assert failed == expected, f"{spec.name}: failed {sorted(failed)}, declared {sorted(expected)}"
    assert "NOT CERTIFIED" in stdout and intended in stdout


def test_lipschitz_failure_shows_a_counterexample(tmp_path):
    spec = next(p for p in FAILING_SPECS if p.stem == "nonlinearity_lipschitz")
    _, cert, _ = _run_json(spec, tmp_path / "c.json")
    check = _checks(cert)["nonlinearity_lipschitz"]
    assert "refuted" in check["detail"] and "|phi'(" in check["detail"]
    (verdict,) = check["data"]["verdicts"]
    z = verdict["counterexample"]
    assert abs(math.cos(2 * z)) > 0.5  # phi'(z) = cos(2 z) really exceeds the declared 0.5 there
    assert check["margin"] < 0


def test_decoder_zero_failure_reports_the_zero(tmp_path):
    spec = next(p for p in FAILING_SPECS if p.stem == "decoder_zeros")
    _, cert, _ = _run_json(spec, tmp_path / "c.json")
    check = _checks(cert)["decoder_zeros"]
    assert check["status"] == "fail" and check["margin"] == pytest.approx(-1.0, rel=1e-9)
    assert "{1}" in check["detail"]


def test_equilibrium_failure_reports_the_residual(tmp_path):
    spec = next(p for p in FAILING_SPECS if p.stem == "equilibrium")
    _, cert, _ = _run_json(spec, tmp_path / "c.json")
    check = _checks(cert)["equilibrium"]
    assert check["data"]["residuals"]["plant"] == pytest.approx(0.5, rel=1e-12)


# --------------------------------------------------------------------------- exit code 2


@pytest.mark.parametrize("spec", BROKEN_SPECS, ids=[p.stem for p in BROKEN_SPECS])
def test_broken_spec_exits_2_without_traceback_or_json(cli, spec, tmp_path):
    out = tmp_path / "c.json"
    res = cli("certify", spec, "--json", out)
    assert res.code == 2
    assert res.out == ""
    lines = res.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spikecert certify: error: ")
    assert str(spec) in lines[0] and "controller" in lines[0] and "uncontrollable" in lines[0]
    assert "Traceback" not in res.err
    assert not out.exists() and not list(tmp_path.iterdir())  # nothing (half-)written


def test_missing_file_exits_2(cli, tmp_path):
    res = cli("certify", tmp_path / "nope.toml")
    assert res.code == 2
    assert "cannot be read" in res.err and "Traceback" not in res.err


def test_bad_spec_exits_2_and_writes_no_json(cli, tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text("version = 1\n[plant]\nA = [[1]\n")
    out = tmp_path / "c.json"
    res = cli("certify", spec, "--json", out)
    assert res.code == 2
    assert "is not valid TOML" in res.err and str(spec) in res.err
    assert not out.exists()


def test_invalid_spec_content_exits_2(cli, tmp_path):
    spec = tmp_path / "bad.json"
    spec.write_text(json.dumps({"version": 7}))
    res = cli("certify", spec)
    assert res.code == 2
    assert "version: is not a supported spec version" in res.err


@pytest.mark.parametrize("args, needle", [
    (["certify", "--bogus", "x.toml"], "unrecognized arguments"),
    (["certify"], "the following arguments are required"),
    (["certify", str(REFERENCE_SPEC), "--delta", "abc"], "invalid float value"),
    (["certify", str(REFERENCE_SPEC), "--delta", "-1"], "--delta: must be finite and positive"),
    (["frobnicate"], "invalid choice"),
    ([], ""),
])
def test_usage_errors_exit_2(cli, args, needle):
    res = cli(*args)
    assert res.code == 2
    assert needle in res.err
    assert "Traceback" not in res.err


def test_json_into_a_missing_directory_exits_2(cli, tmp_path):
    spec = next(p for p in FAILING_SPECS if p.stem == "iss_lmi")
    res = cli("certify", spec, "--json", tmp_path / "no" / "c.json")
    assert res.code == 2 and "directory that does not exist" in res.err


def test_the_first_line_names_the_version_the_command_and_the_spec(cli):
    spec = next(p for p in FAILING_SPECS if p.stem == "iss_lmi")
    res = cli("certify", spec)
    assert res.code == 1
    assert res.out.splitlines()[0] == f"spikecert {__version__} certify {spec}"
    assert "spikecert certificate: " in res.out.splitlines()[1]  # then the tables


def test_quiet_prints_nothing(cli, tmp_path):
    spec = next(p for p in FAILING_SPECS if p.stem == "iss_lmi")
    res = cli("certify", spec, "--quiet")
    assert res.code == 1 and res.out == ""


@pytest.mark.parametrize("command, option", [
    ("certify", "--json"), ("simulate", "--json"), ("check", "--junit"), ("report", "-o"),
])
def test_output_path_that_is_a_directory_exits_2_before_work(cli, tmp_path, command, option):
    spec = next(p for p in FAILING_SPECS if p.stem == "iss_lmi")
    res = cli(command, spec, option, tmp_path)
    assert res.code == 2
    assert "is a directory" in res.err and "Traceback" not in res.err


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "0"])
def test_non_finite_or_non_positive_delta_exits_2(cli, value):
    spec = next(p for p in FAILING_SPECS if p.stem == "iss_lmi")
    res = cli("certify", spec, f"--delta={value}")
    assert res.code == 2 and "--delta" in res.err and "finite and positive" in res.err


def test_internal_error_is_one_line_and_exit_4(cli, cart_spec, monkeypatch):
    """A bug (an exception that is not a SpikecertError) never shows a traceback."""
    import spikecert.certify as certify_package  # the command imports certify from it when it runs

    def boom(*args, **kwargs):
        raise ArithmeticError("synthetic failure")

    monkeypatch.setattr(certify_package, "certify", boom)
    monkeypatch.delenv("SPIKECERT_TRACEBACK", raising=False)
    res = cli("certify", cart_spec)
    assert res.code == 4
    lines = res.err.strip().splitlines()
    assert len(lines) == 1 and "internal error (ArithmeticError: synthetic failure)" in lines[0]
    assert "bug in spikecert" in lines[0] and str(cart_spec) in lines[0] and "Traceback" not in res.err


# --------------------------------------------------------------------------- advice once, with its cases


def _flat(text: str) -> str:
    """The terminal text without the table's borders and line breaks (a sentence may wrap)."""
    return " ".join(re.sub(r"[│┃|]", " ", text).split())


def test_a_reason_shared_by_every_case_is_printed_once_and_beside_the_verdict(cli, small_pendulum,
                                                                              failing_bound_lmi):
    """Every bound LMI fails the same way for the baseline and the three thresholds: the
    solver's paragraph was printed 8 times (once per case in the bounds check, and again
    per case under the verdict); now once in the check, naming the four cases, and once
    beside the verdict with the route that refused, although iss_lmi passes."""
    res = cli("certify", small_pendulum(), "--no-cache")
    assert res.code == 1
    text = _flat(res.out)
    assert text.count("Try another solver") == 2, text
    assert text.count("What to try") == 1
    assert ("continuous baseline, Delta = 0.001, Delta = 0.01, Delta = 0.1: no envelope (ISS-LMI route: the bound "
            "LMI has no verified solution (Clarabel failed:") in text
    verdict = text[text.index("STABLE, NO QUANTITATIVE BOUND"):]
    assert verdict.startswith("STABLE, NO QUANTITATIVE BOUND failed: bounds")
    assert "why: every assumption holds (iss_lmi passes: the loop is ISS, a qualitative result), but a " \
           "quantitative bound is missing: continuous baseline, Delta = 0.001, Delta = 0.01, Delta = 0.1: no " \
           "envelope (ISS-LMI route:" in verdict


def test_advice_shared_by_several_cases_is_given_once_naming_them(cli, small_pendulum):
    """A Lipschitz constant proven on [-1, 1] only, and thresholds whose ultimate sets leave
    that region: each case's finding (its own level) is kept, the advice they share is
    given once for both (it was repeated after each case)."""
    spec = small_pendulum(thresholds="[0.1, 1]", region="region = [[-1, 1]]", phi="z - sin(z)", lipschitz=0.46)
    res = cli("certify", spec, "--no-cache")
    assert res.code == 1
    text = _flat(res.out)
    assert text.lower().count("declare a larger region (with its constant) or reduce the thresholds and noise") == 1
    assert ("What to try for Delta = 0.1, Delta = 1: declare a larger region (with its constant) or reduce the "
            "thresholds and noise") in text
    assert text.count("the ultimate set of the Lyapunov function") == 2  # one finding per case, each its level
