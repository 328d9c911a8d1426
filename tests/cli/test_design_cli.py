"""``spikecert design``: the written spec certifies and simulates on its own, the front
and the saving are printed and written, bad input and out-of-reach targets exit 2 with
nothing written, and a design whose own certificate fails is never called designed."""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

import spikecert.synthesis.core as design_core
from spikecert import __version__

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "tests" / "synthesis" / "specs" / "first_order_design.toml"
EXAMPLES = ROOT / "examples"


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    """One design run of the small spec with every output, through main()."""
    import contextlib
    import io

    from spikecert.cli import main

    tmp = tmp_path_factory.mktemp("design")
    paths = dict(out=tmp / "designed.toml", json=tmp / "design.json", report=tmp / "design.html")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["design", str(SMALL), "--out", str(paths["out"]), "--json", str(paths["json"]),
                     "--report", str(paths["report"]), "--simulate", "--workers", "2"])
    return code, out.getvalue(), err.getvalue(), paths


def test_design_prints_the_chosen_design_the_front_and_the_saving(designed):
    code, out, err, _paths = designed
    assert code == 0, err
    assert "Pareto front" in out and "chosen: thresholds" in out
    assert "reference (the spec's design at Delta = 0.01)" in out and "x certified" in out
    assert "measured" in out and "0 envelope violations" in out
    assert "DESIGNED" in out and "NOT DESIGNED" not in out


def test_the_written_spec_certifies_and_simulates_on_its_own(designed, cli):
    _code, _out, _err, paths = designed
    spec = paths["out"]
    text = spec.read_text(encoding="utf-8")
    assert text.startswith("# Designed by spikecert design from ")
    data = tomllib.loads(text)
    assert "design" not in data and len(data["analysis"]["thresholds"]) == 1
    res = cli("certify", spec, "--json", spec.with_suffix(".cert.json"))
    assert res.code == 0, res.err
    cert = json.loads(spec.with_suffix(".cert.json").read_text())
    assert cert["bounds"][1]["ultimate_bound_xp"] <= 0.05
    res = cli("simulate", spec, "--json", spec.with_suffix(".sim.json"))
    assert res.code == 0, res.err
    sim = json.loads(spec.with_suffix(".sim.json").read_text())
    assert sim["validation"]["status"] == "sound" and sim["validation"]["envelope_violations"] == 0


def test_the_design_json_has_the_front_the_saving_and_real_measurements(designed):
    _code, _out, _err, paths = designed
    doc = json.loads(paths["json"].read_text())
    assert doc["format"] == "spikecert.design" and doc["ok"] is True
    assert doc["chosen"]["meets_target"] and doc["chosen"]["ultimate_bound"] <= 0.05
    assert doc["certificate"]["certified"] and doc["certificate"]["ultimate_bound"] <= 0.05
    assert doc["chosen"]["measured"]["envelope_violations"] == 0
    assert doc["chosen"]["measured"]["initial_conditions"] == 3
    assert doc["reference"]["label"] == "Delta = 0.01"
    assert doc["saving"]["certified"] == pytest.approx(doc["reference"]["certified_rate"]
                                                       / doc["chosen"]["certified_rate"])
    assert doc["saving"]["certified"] >= 1  # the reference is a candidate of the allocation
    assert {f["structure"] for f in doc["front"]} <= {"spec", "designed"}
    reachable = [f for f in doc["front"] if f["reachable"]]
    assert reachable and all(f["ultimate_bound"] <= f["target"] for f in reachable)
    assert all(f["measured"] is not None for f in reachable)
    assert doc["search"]["scored"] == 6


def test_the_tradeoff_is_printed_and_written_from_certify_and_the_simulation(designed):
    """The spec's design (the reference) against the designed loop: each number is the one
    the document has elsewhere (bounds, rates, measurements) or certify's envelope of the
    written spec, with which is better, in the terminal, the JSON and the page."""
    from spikecert.certify import certify
    from spikecert.spec import load_spec

    _code, out, _err, paths = designed
    doc = json.loads(paths["json"].read_text())
    trade = doc["tradeoff"]
    assert trade["against"] == "reference" and trade["label"] == "the spec's design at Delta = 0.01"
    rows = {r["quantity"]: r for r in trade["rows"]}
    assert list(rows) == [key for key, _name, _higher in design_core.TRADEOFF_QUANTITIES]
    ref, chosen = doc["reference"], doc["chosen"]
    assert (rows["ultimate_bound"]["spec"], rows["ultimate_bound"]["designed"]) == (ref["ultimate_bound"],
                                                                                    chosen["ultimate_bound"])
    assert (rows["certified_rate"]["spec"], rows["certified_rate"]["designed"]) == (ref["certified_rate"],
                                                                                    chosen["certified_rate"])
    assert (rows["measured_rate"]["spec"], rows["measured_rate"]["designed"]) == (ref["measured"]["rate"],
                                                                                  chosen["measured"]["rate"])
    assert (rows["window_max"]["spec"], rows["window_max"]["designed"]) == (ref["measured"]["window_max"],
                                                                            chosen["measured"]["window_max"])
    env = certify(load_spec(paths["out"])).bounds[1].envelope  # the written spec, certified on its own
    assert rows["envelope_c"]["designed"] == pytest.approx(env.c, rel=1e-9)
    assert rows["envelope_sigma"]["designed"] == pytest.approx(env.sigma, rel=1e-9)
    for key, r in rows.items():
        higher = key == "envelope_sigma"
        a, b = r["spec"], r["designed"]
        assert r["better"] == ("equal" if a == b else "designed" if (b > a) == higher else "spec"), key
    text = " ".join(out.split())
    assert "trade-off: the spec's design at Delta = 0.01 against the designed loop" in text
    assert "the designed loop is better on: " in text and "worse on: " in text
    table = out[out.index("trade-off:"):]
    line = next(ln for ln in table.splitlines() if "certified limsup |x_p|" in ln)
    assert f"{ref['ultimate_bound']:.4g}" in line and f"{chosen['ultimate_bound']:.4g}" in line
    page = paths["report"].read_text(encoding="utf-8")
    assert page.count("<tr", page.index('id="tradeoff-table"'), page.index("</table>", page.index(
        'id="tradeoff-table"'))) == 1 + len(rows)


def test_decoder_poles_are_printed_with_their_signs(designed):
    """The chosen decoder's poles are the eigenvalues of its A (negative: it is Hurwitz);
    they were printed as positive magnitudes."""
    import numpy as np

    from spikecert.spec import load_spec
    from spikecert.synthesis.problem import sensor_decoder

    _code, out, _err, paths = designed
    doc = json.loads(paths["json"].read_text())
    poles = np.linalg.eigvals(sensor_decoder(load_spec(paths["out"]).loops[0]).A)
    assert doc["chosen"]["structure"]["decoder_poles"] == pytest.approx(sorted(poles.real))
    assert all(p < 0 for p in doc["chosen"]["structure"]["decoder_poles"])
    assert "decoder poles [" + ", ".join(f"{p:.4g}" for p in sorted(poles.real)) + "]" in out


def test_the_report_page_is_written(designed):
    _code, _out, _err, paths = designed
    html = paths["report"].read_text(encoding="utf-8")
    assert "<svg" in html and "first-order loop" in html


def test_out_dash_writes_the_spec_to_stdout(cli, tmp_path):
    res = cli("design", SMALL, "--out", "-", "--budget", "1", "--quiet")
    assert res.code == 0, res.err
    data = tomllib.loads(res.out)
    assert data["name"].endswith("[designed]")


def test_an_out_of_reach_target_exits_2_with_the_floor_and_writes_nothing(cli, tmp_path):
    text = SMALL.read_text(encoding="utf-8").replace("ultimate_bound = 0.05", "ultimate_bound = 1e-9")
    spec = tmp_path / "hard.toml"
    spec.write_text(text, encoding="utf-8")
    out = tmp_path / "never.toml"
    res = cli("design", spec, "--out", out, "--json", tmp_path / "never.json", "--budget", "2", "--quiet")
    assert res.code == 2
    assert "out of reach of this loop" in res.err and "noise and disturbance alone" in res.err
    assert not out.exists() and not (tmp_path / "never.json").exists()


@pytest.mark.parametrize("argv, words", [
    (["--budget", "0"], "--budget: must be >= 1"),
    (["--workers", "0"], "--workers: must be >= 1"),
    (["--seed", "-1"], "--seed: must be >= 0"),
    (["--json", "-"], "both --out and --json"),
])
def test_bad_options_exit_2(cli, tmp_path, argv, words):
    res = cli("design", SMALL, "--out", "-" if "-" in argv else tmp_path / "x.toml", *argv)
    assert res.code == 2 and words in res.err


def test_a_spec_without_a_design_table_exits_2_naming_it(cli, tmp_path):
    res = cli("design", EXAMPLES / "cart_pendulum.toml", "--out", tmp_path / "x.toml")
    assert res.code == 2 and "design: is missing" in res.err and "cart_pendulum.toml" in res.err


def test_a_design_whose_own_certificate_fails_is_not_designed(cli, tmp_path, monkeypatch):
    """The verdict rests on certify's certificate of the written spec: make it fail."""
    real = design_core.certify

    def failing(study, **kw):
        return replace(real(study, **kw), certified=False)

    monkeypatch.setattr(design_core, "certify", failing)
    res = cli("design", SMALL, "--out", tmp_path / "x.toml", "--budget", "1")
    assert res.code == 1
    assert "NOT DESIGNED" in res.out
    assert res.out.splitlines()[0] == f"spikecert {__version__} design {SMALL}"


def test_a_design_whose_certificate_misses_the_target_is_a_bug_not_a_design(cli, tmp_path, monkeypatch):
    real = design_core.certify

    def looser(study, **kw):
        cert = real(study, **kw)
        b = cert.bounds[1]
        return replace(cert, bounds=(cert.bounds[0], replace(b, ultimate_bound_xp=b.ultimate_bound_xp * 1.01)))

    monkeypatch.setattr(design_core, "certify", looser)
    res = cli("design", SMALL, "--out", tmp_path / "x.toml", "--budget", "1")
    assert res.code == 4 and "internal error" in res.err
    assert not (tmp_path / "x.toml").exists()


@pytest.mark.e2e
@pytest.mark.timeout(900)  # the manipulator's design took 124 s of a loaded machine (pytest-timeout: 300)
@pytest.mark.parametrize("name, budget", [("cart_pendulum_design.toml", "4"),
                                          ("single_link_manipulator_design.toml", "1")])
def test_the_bundled_design_examples_end_to_end(cli, tmp_path, name, budget):
    """The issue's 'done when': design prints the chosen design, the front and the saving;
    the written spec certifies and simulates with 0 envelope violations."""
    out = tmp_path / "designed.toml"
    res = cli("design", EXAMPLES / name, "--out", out, "--json", tmp_path / "d.json", "--budget", budget,
              "--simulate")
    assert res.code == 0, res.err
    assert "Pareto front" in res.out and "chosen: thresholds" in res.out and "saving" in res.out
    doc = json.loads((tmp_path / "d.json").read_text())
    assert doc["chosen"]["measured"]["envelope_violations"] == 0
    assert doc["saving"]["measured"] is not None and doc["saving"]["certified"] >= 1
    assert cli("certify", out, "--quiet").code == 0
    res = cli("simulate", out, "--json", tmp_path / "s.json", "--quiet")
    assert res.code == 0, res.err
    assert json.loads((tmp_path / "s.json").read_text())["validation"]["status"] == "sound"


def test_a_loop_that_has_not_settled_by_the_window_is_said_to_be(tmp_path):
    """The window max above the certified limsup is no violation (the envelope allows it),
    but the table says the design has not settled instead of leaving it to be noticed."""
    import io

    from spikecert.cli.design import render
    from spikecert.synthesis import design

    result = design(SMALL, budget=1, simulate=True, workers=2)
    m = result.measured["chosen"]
    out = io.StringIO()
    render(result, file=out)
    assert "has not settled" not in out.getvalue()
    assert result.chosen.ultimate is not None
    slow = replace(result, measured={**result.measured, "chosen": replace(m, window_max=result.chosen.ultimate * 2)})
    out = io.StringIO()
    render(slow, file=out)
    assert "has not settled by the metric window" in " ".join(out.getvalue().split())


def test_the_spec_and_every_output_are_kept_apart(cli, tmp_path):
    spec = tmp_path / "fo.toml"
    spec.write_text(SMALL.read_text(encoding="utf-8"), encoding="utf-8")
    before = spec.read_text(encoding="utf-8")
    res = cli("design", spec, "--out", spec)
    assert res.code == 2 and "--out: is the spec" in res.err
    res = cli("design", spec, "--out", tmp_path / "same", "--json", tmp_path / "same")
    assert res.code == 2 and "--json: is the file of --out" in res.err
    assert spec.read_text(encoding="utf-8") == before and not (tmp_path / "same").exists()


def test_an_out_file_named_json_gets_a_json_spec(cli, tmp_path):
    out = tmp_path / "designed.json"
    res = cli("design", SMALL, "--out", out, "--budget", "1", "--quiet")
    assert res.code == 0, res.err
    data = json.loads(out.read_text(encoding="utf-8"))
    assert "design" not in data
    assert cli("certify", out, "--quiet").code == 0


def test_a_design_spec_need_not_give_thresholds(cli, tmp_path):
    """Choosing them is the point: without any, there is just no reference to compare to."""
    text = SMALL.read_text(encoding="utf-8").replace("thresholds = [0.003, 0.01, 0.03]\n", "")
    spec = tmp_path / "nothr.toml"
    spec.write_text(text, encoding="utf-8")
    out = tmp_path / "d.toml"
    res = cli("design", spec, "--out", out, "--json", tmp_path / "d.json", "--budget", "1")
    assert res.code == 0, res.err
    doc = json.loads((tmp_path / "d.json").read_text())
    assert doc["spec_points"] == [] and doc["reference"] is None and doc["saving"]["certified"] is None
    assert "no reference design" in res.out
    assert cli("certify", out, "--quiet").code == 0


def test_an_unstable_loop_is_called_unstable(cli, tmp_path):
    text = SMALL.read_text(encoding="utf-8").replace('type = "observer"\nstate_poles = [-2]\nobserver_poles = [-3, -4]',
                                                      'type = "lti"\nD = [[-0.1]]')
    text = text[:text.index("[design.controller]")]
    spec = tmp_path / "unstable.toml"
    spec.write_text(text, encoding="utf-8")
    res = cli("design", spec, "--out", tmp_path / "x.toml", "--budget", "2")
    assert res.code == 2
    assert "iss_lmi (" in res.err and "not Hurwitz" in res.err
