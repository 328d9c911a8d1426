"""Baselines: the compared figures, the regression rules, the files, and the CLI diff."""

from __future__ import annotations

import json
import math
import re

import pytest
from ci_support import write_spec

from spikecert.cases import Envelope, Threshold
from spikecert.certify import BoundEntry, Certificate, CheckResult
from spikecert.ci.baseline import (
    baseline_file,
    baseline_payload,
    compare,
    figures,
    format_comparison,
    read_baseline,
)
from spikecert.errors import SpecError


def _cert(margin=1.0, ult=0.5, b=0.6, isi=0.02, lip=None, status="pass", deltas=(0.01,)) -> Certificate:
    checks = (
        CheckResult("iss_lmi", "ISS", status, margin, "d", "c"),
        CheckResult("nonlinearity_lipschitz", "L", "skip", lip, "d", "c"),
    )
    bounds = [BoundEntry(None, ult / 10, Envelope(2.0, 1.0, b / 10))]
    bounds += [BoundEntry(Threshold.of(d, 2), ult, Envelope(2.0, 1.0, b), [[isi, math.inf], [2 * isi, 3 * isi]])
               for d in deltas]
    return Certificate(name="synthetic", certified=status != "fail", checks=checks, bounds=tuple(bounds),
                       tolerances={}, solver={}, versions={"spikecert": "0"}, spec_sha256="ab" * 32,
                       spec_path=None, wall_time_s=0.0)


def _saved(cert) -> dict:
    # through JSON, as on disk (inf -> "inf")
    return json.loads(json.dumps(baseline_payload(cert, "designs/x.toml"), allow_nan=False))


def _verdicts(comp) -> dict:
    return {c.key: c.verdict for c in comp.changes}


def test_figures_and_their_sense():
    figs = figures(_cert())
    assert {k: (f.value, f.better) for k, f in figs.items()} == {
        "margin:iss_lmi": (1.0, "higher"),
        "margin:nonlinearity_lipschitz": (None, "higher"),
        "ultimate_bound_xp@continuous": (0.05, "lower"),
        "envelope_b@continuous": (pytest.approx(0.06), "lower"),
        "ultimate_bound_xp@0.01": (0.5, "lower"),
        "envelope_b@0.01": (0.6, "lower"),
        "min_interspike_time@0.01": (0.02, "higher"),  # min over neurons, inf ignored
    }


def test_identical_certificate_has_no_change():
    comp = compare(_cert(), _saved(_cert()))
    assert set(_verdicts(comp).values()) == {"unchanged"}
    assert not comp.regressed and not comp.improved and comp.spec_changed is False


def test_worse_bound_beyond_allowance_regresses():
    comp = compare(_cert(ult=0.56), _saved(_cert(ult=0.5)))  # +12 % > 10 %
    assert _verdicts(comp)["ultimate_bound_xp@0.01"] == "regressed"
    assert _verdicts(comp)["ultimate_bound_xp@continuous"] == "regressed"
    assert comp.regressed
    change = next(c for c in comp.changes if c.key == "ultimate_bound_xp@0.01")
    assert change.old == 0.5 and change.new == 0.56 and change.relative == pytest.approx(0.12)


def test_worse_within_allowance_and_custom_allowance():
    saved = _saved(_cert(ult=0.5))
    assert _verdicts(compare(_cert(ult=0.54), saved))["ultimate_bound_xp@0.01"] == "worse"  # +8 %
    assert not compare(_cert(ult=0.54), saved).regressed
    assert compare(_cert(ult=0.54), saved, max_regression=0.05).regressed
    assert not compare(_cert(ult=0.56), saved, max_regression=0.2).regressed


def test_shrinking_margin_and_dwell_time_regress():
    comp = compare(_cert(margin=0.85, isi=0.017), _saved(_cert(margin=1.0, isi=0.02)))  # -15 % each
    v = _verdicts(comp)
    assert v["margin:iss_lmi"] == "regressed" and v["min_interspike_time@0.01"] == "regressed"


def test_improvements_are_reported_and_pass():
    comp = compare(_cert(margin=2.0, ult=0.25, b=0.3, isi=0.04), _saved(_cert()))
    v = _verdicts(comp)
    assert v["margin:iss_lmi"] == "improved" and v["ultimate_bound_xp@0.01"] == "improved"
    assert v["min_interspike_time@0.01"] == "improved"
    assert comp.improved and not comp.regressed
    assert comp.summary().startswith("baseline improved: ")


def test_noise_is_unchanged():
    comp = compare(_cert(ult=0.5 * (1 + 1e-8)), _saved(_cert(ult=0.5)))
    assert _verdicts(comp)["ultimate_bound_xp@0.01"] == "unchanged"


def test_lost_figure_regresses_gained_figure_improves():
    comp = compare(_cert(margin=None), _saved(_cert(margin=1.0)))
    assert _verdicts(comp)["margin:iss_lmi"] == "regressed"
    comp = compare(_cert(lip=0.3), _saved(_cert(lip=None)))
    assert _verdicts(comp)["margin:nonlinearity_lipschitz"] == "improved"


def test_infinite_values_round_trip_and_compare():
    saved = _saved(_cert(isi=math.inf))
    assert saved["figures"]["min_interspike_time@0.01"]["value"] == "inf"
    assert _verdicts(compare(_cert(isi=math.inf), saved))["min_interspike_time@0.01"] == "unchanged"
    assert _verdicts(compare(_cert(isi=0.5), saved))["min_interspike_time@0.01"] == "regressed"


def test_added_and_removed_thresholds_are_notes():
    comp = compare(_cert(deltas=(0.02,)), _saved(_cert(deltas=(0.01,))))
    v = _verdicts(comp)
    assert v["ultimate_bound_xp@0.01"] == "removed" and v["ultimate_bound_xp@0.02"] == "added"
    assert not comp.regressed


def test_status_changes_are_listed():
    comp = compare(_cert(status="fail"), _saved(_cert(status="pass")))
    assert comp.status_changes == (("iss_lmi", "pass", "fail"),)
    assert "  STATUS     iss_lmi: pass -> fail" in format_comparison(comp)


def test_format_comparison_lines():
    lines = format_comparison(compare(_cert(ult=0.75), _saved(_cert(ult=0.5))))
    assert lines[0].startswith("baseline REGRESSED: 2 regressed")
    assert lines[0].endswith("(limit 10%)")
    row = next(ln for ln in lines if "ultimate_bound_xp (Delta = 0.01)" in ln)
    assert re.search(r"REGRESSED\s+ultimate_bound_xp \(Delta = 0\.01\)\s+0\.5 -> 0\.75  \(\+50\.0%\)", row)
    assert row.endswith("[lower is better]")


def test_max_regression_must_be_nonnegative():
    with pytest.raises(SpecError, match="--max-regression: must be a finite number >= 0"):
        compare(_cert(), _saved(_cert()), max_regression=-1)


def test_read_baseline_errors(tmp_path):
    p = tmp_path / "b.json"
    p.write_text("{nope", encoding="utf-8")
    with pytest.raises(SpecError, match="is not valid JSON"):
        read_baseline(p)
    p.write_text('{"format": "other"}', encoding="utf-8")
    with pytest.raises(SpecError, match="is not a spikecert baseline"):
        read_baseline(p)
    p.write_text('{"format": "spikecert-baseline", "version": 99, "figures": {}}', encoding="utf-8")
    with pytest.raises(SpecError, match="not a supported baseline version"):
        read_baseline(p)
    p.write_text('{"format": "spikecert-baseline", "version": 1, "figures": {"a": 1}}', encoding="utf-8")
    with pytest.raises(SpecError, match="figures: is malformed"):
        read_baseline(p)
    with pytest.raises(SpecError, match="cannot be read"):
        read_baseline(tmp_path / "missing.json")


def test_baseline_file_mirrors_the_relative_path(in_tmp):
    assert baseline_file("bl", "designs/arm.spikecert.toml").as_posix() == "bl/designs/arm.spikecert.json"
    assert baseline_file("bl", in_tmp / "x.toml").as_posix() == "bl/x.json"


# -- through the CLI ------------------------------------------------------------------


@pytest.fixture
def designed(in_tmp):
    spec = write_spec(in_tmp / "designs" / "loop.toml")
    return spec


@pytest.mark.slow
def test_cli_write_then_compare_regression_and_improvement(cli, designed, in_tmp):
    r = cli("check", "designs", "--write-baseline", "bl")
    assert r.code == 0 and "baseline: wrote 1 file(s) below bl" in r.out
    saved = json.loads((in_tmp / "bl" / "designs" / "loop.json").read_text())
    assert saved["format"] == "spikecert-baseline" and saved["spec"] == "designs/loop.toml"
    assert saved["figures"]["margin:iss_lmi"]["better"] == "higher"

    same = cli("check", "designs", "--baseline", "bl")
    assert same.code == 0 and "baseline no regression:" in same.out and "REGRESSED" not in same.out

    # A worse design: five times the sensor noise grows every predicted bound.
    write_spec(designed, noise_amp=0.05)
    worse = cli("check", "designs", "--baseline", "bl")
    assert worse.code == 1
    line = next(ln for ln in worse.out.splitlines() if ln.startswith("FAIL"))
    assert "regressed: " in line and "envelope_b@0.01" in line
    assert "baseline REGRESSED" in worse.out
    row = next(ln for ln in worse.out.splitlines() if "REGRESSED  envelope_b (Delta = 0.01)" in ln)
    old, new = (float(x) for x in re.search(r"([\d.e+-]+) -> ([\d.e+-]+)", row).groups())
    assert new > 1.1 * old
    assert re.search(r"\(\+\d+\.\d%\)", row)
    assert "baseline: 1 regressed, 0 improved" in worse.out
    # ... which a generous allowance accepts.
    assert cli("check", "designs", "--baseline", "bl", "--max-regression", "100").code == 0

    # A better design: less noise shrinks the bounds; it passes and says so.
    write_spec(designed, noise_amp=0.002)
    better = cli("check", "designs", "--baseline", "bl")
    assert better.code == 0
    assert "baseline improved:" in better.out
    assert re.search(r"IMPROVED\s+ultimate_bound_xp \(Delta = 0\.01\)", better.out)
    assert "baseline: 0 regressed, 1 improved" in better.out


@pytest.mark.slow
def test_cli_missing_baseline_is_a_note(cli, designed, in_tmp):
    (in_tmp / "bl").mkdir()
    r = cli("check", "designs", "--baseline", "bl")
    assert r.code == 0
    assert "no baseline (bl/designs/loop.json does not exist): nothing compared" in r.out
    assert "1 without baseline" in r.out


def test_cli_malformed_baseline_is_an_error(cli, failing_spec, in_tmp):
    target = baseline_file(in_tmp / "bl", failing_spec)
    target.parent.mkdir(parents=True)
    target.write_text("[]", encoding="utf-8")
    r = cli("check", failing_spec, "--baseline", in_tmp / "bl")
    assert r.code == 2 and "is not a spikecert baseline" in r.out
