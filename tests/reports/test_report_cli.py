"""``spikecert report``: exit codes, atomic output, --from-json, --no-simulate."""

from __future__ import annotations

import json
import re

import pytest
from report_support import PAPER

from spikecert.certify.result import CERTIFICATE_VERSION
from spikecert.cli import main
from spikecert.simulate.study import SIMULATION_VERSION

# The commands' certify computed once per session and key (tests/conftest.py, memo_certify): these
# tests are about what the command does around the certificate.
pytestmark = pytest.mark.usefixtures("memo_certify")


def run_cli(capsys, *args) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _validation_rows(html: str) -> list[str]:
    part = html[html.index('id="validation"'):html.index('id="reproducibility"')]
    return re.findall(r"<tr[^>]*>\s*<td>(?:continuous|Delta = [^<]+)</td>.*?</tr>", part, flags=re.S)


def test_report_of_a_certified_sound_spec_exits_0(tmp_path, tiny_spec, capsys):
    out = tmp_path / "r.html"
    code, stdout, err = run_cli(capsys, "report", tiny_spec, "-o", out, "--workers", "1")
    assert code == 0, err
    html = out.read_text(encoding="utf-8")
    assert "✔</span>CERTIFIED" in html
    assert f"wrote {out}" in stdout
    assert len(_validation_rows(html)) == 3  # baseline + 2 thresholds
    assert "every one of the 15 trajectories" in html
    assert f"spikecert report {tiny_spec} -o {out} --workers 1" in html  # the command line


def test_from_json_rebuilds_the_same_tables(tmp_path, tiny_spec, capsys):
    cert, sim = tmp_path / "c.json", tmp_path / "s.json"
    assert run_cli(capsys, "certify", tiny_spec, "--json", cert, "--quiet")[0] == 0
    assert run_cli(capsys, "simulate", tiny_spec, "--json", sim, "--quiet")[0] == 0
    a, b = tmp_path / "a.html", tmp_path / "b.html"
    assert run_cli(capsys, "report", tiny_spec, "-o", a, "--from-json", cert, sim, "--quiet")[0] == 0
    html_a = a.read_text(encoding="utf-8")
    assert "rebuilt from saved JSON (nothing recomputed)" in html_a
    assert str(sim) in html_a
    # the tables show exactly the numbers of the JSON
    sim_d = json.loads(sim.read_text())
    rows = _validation_rows(html_a)
    for row, run in zip(rows, sim_d["runs"]):
        assert f"{run['mean_window_max_norm']:.4g}" in row
    for plot in ("norms", "raster", "tradeoff", "distribution"):
        assert f'id="plot-{plot}"' in html_a
    assert html_a.count("<svg ") == 4
    # certificate-only JSON: no plots, still a report
    assert run_cli(capsys, "report", tiny_spec, "-o", b, "--from-json", cert, "--quiet")[0] == 0
    assert "No plot: not simulated" in b.read_text(encoding="utf-8")


def test_failing_spec_exits_1_with_a_not_certified_report(tmp_path, failing_spec, capsys):
    out = tmp_path / "fail.html"
    code, stdout, _ = run_cli(capsys, "report", failing_spec, "-o", out, "--workers", "1")
    assert code == 1
    assert "NOT certified" in stdout
    html = out.read_text(encoding="utf-8")
    banner = html[:html.index("</header>")]
    assert "✖</span>NOT CERTIFIED" in banner and "decoder_hurwitz" in banner
    first_row = re.search(r'<tr class="(\w+)">\s*<td><strong>[^<]*</strong><br><code>(\w+)</code>', html)
    assert first_row.groups() == ("fail", "decoder_hurwitz")


def test_no_simulate_writes_a_certificate_only_report(tmp_path, failing_spec, capsys):
    out = tmp_path / "cert_only.html"
    code, _, _ = run_cli(capsys, "report", failing_spec, "-o", out, "--no-simulate", "--quiet")
    assert code == 1
    html = out.read_text(encoding="utf-8")
    assert "Not simulated (<code>--no-simulate</code>)" in html
    assert "<svg " not in html


@pytest.mark.parametrize("extra, message", [
    (["--from-json", "missing.json"], "cannot be read"),
    (["--from-json", "BAD", "--delta", "0.1"], "--delta: cannot be combined with --from-json"),
    (["--delta", "-1"], "--delta: must be finite and positive"),
    (["--workers", "0"], "--workers: must be >= 1"),
    (["--from-json", "a", "b", "c"], "--from-json: takes CERT.json"),
    (["--max-work", "0"], "--max-work: must be a positive number"),
    (["--from-json", "BAD", "--max-work", "1e9"], "--max-work: cannot be combined with --from-json"),
    # certified, then refused before any simulation (issue 24.4)
    (["--horizon", "1e12"], "--max-work: the run is too long to start: about 2.2e14 integrator steps and 3.6e13 "
                            "spikes (horizon 1e12 s x 18 trajectories: 5 initial conditions and a figure run, x 3 "
                            "cases;"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, tiny_spec, capsys, extra, message):
    out = tmp_path / "r.html"
    extra = [str(tmp_path / e) if e in ("missing.json", "BAD") else e for e in extra]
    code, _, err = run_cli(capsys, "report", tiny_spec, "-o", out, *extra)
    assert code == 2
    assert message in err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_malformed_and_foreign_json_exit_2(tmp_path, tiny_spec, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    code, _, err = run_cli(capsys, "report", tiny_spec, "-o", tmp_path / "r.html", "--from-json", bad)
    assert code == 2 and "is not valid JSON" in err
    cert = tmp_path / "cert.json"
    assert run_cli(capsys, "certify", tiny_spec, "--json", cert, "--quiet")[0] == 0
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**json.loads(cert.read_text()), "spec_sha256": "0" * 64}))
    code, _, err = run_cli(capsys, "report", tiny_spec, "-o", tmp_path / "r.html", "--from-json", other)
    assert code == 2 and f"{other}: was made from another version of the spec" in err
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"runs": []}))
    code, _, err = run_cli(capsys, "report", tiny_spec, "-o", tmp_path / "r.html", "--from-json", wrong)
    assert code == 2
    assert f"{wrong}: is a None document version None, not 'spikecert.certificate' version {CERTIFICATE_VERSION}" in err
    assert "`spikecert certify --json`" in err and "Traceback" not in err
    assert not (tmp_path / "r.html").exists()


def test_a_simulation_of_another_version_or_with_a_missing_field_exits_2(tmp_path, tiny_spec, capsys):
    cert, sim = tmp_path / "c.json", tmp_path / "s.json"
    assert run_cli(capsys, "certify", tiny_spec, "--json", cert, "--quiet")[0] == 0
    assert run_cli(capsys, "simulate", tiny_spec, "--json", sim, "--max-ics", "2", "--quiet")[0] == 0
    doc = json.loads(sim.read_text())
    older = tmp_path / "older.json"
    older.write_text(json.dumps({**doc, "version": SIMULATION_VERSION - 1}))
    code, _, err = run_cli(capsys, "report", tiny_spec, "-o", tmp_path / "r.html", "--from-json", cert, older)
    assert code == 2
    assert (f"{older}: is a 'spikecert.simulation' document version {SIMULATION_VERSION - 1}, not "
            f"'spikecert.simulation' version {SIMULATION_VERSION}") in err
    assert "`spikecert simulate --json`" in err and "rerun it" in err
    del doc["runs"][1]["window_max_norms"]
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps(doc))
    code, _, err = run_cli(capsys, "report", tiny_spec, "-o", tmp_path / "r.html", "--from-json", cert, partial)
    assert code == 2 and f"{partial}: has no 'runs[1].window_max_norms'" in err
    assert "Traceback" not in err and not (tmp_path / "r.html").exists()


def test_missing_output_directory_and_missing_spec_exit_2(tmp_path, tiny_spec, capsys):
    code, _, err = run_cli(capsys, "report", tiny_spec, "-o", tmp_path / "nope" / "r.html")
    assert code == 2 and "directory that does not exist" in err
    code, _, err = run_cli(capsys, "report", tmp_path / "absent.toml", "-o", tmp_path / "r.html")
    assert code == 2 and "cannot be read" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_paper_example_report_end_to_end(paper_report):
    path, code, seconds = paper_report
    html = path.read_text(encoding="utf-8")
    assert code == 0
    assert "✔</span>CERTIFIED" in html
    assert html.count("<svg ") == 4
    assert "Only 4 of the 100 initial conditions of the spec were simulated" in html
    assert len(html.encode()) < 1_500_000
    assert str(PAPER.name) in html


def test_outputs_name_their_format_and_a_swapped_pair_is_refused(cli, tmp_path, cart_spec):
    """Outputs are versioned documents: the report refuses a certificate given as the simulation."""
    CART_SPEC = cart_spec
    cert = tmp_path / "cert.json"
    assert cli("certify", CART_SPEC, "--delta", "0.01", "--json", cert, "--quiet").code == 0
    doc = json.loads(cert.read_text())
    assert (doc["format"], doc["version"]) == ("spikecert.certificate", CERTIFICATE_VERSION)
    res = cli("report", CART_SPEC, "-o", tmp_path / "r.html", "--from-json", cert, cert, "--quiet")
    assert res.code == 2 and "is a 'spikecert.certificate' document" in res.err
    assert not (tmp_path / "r.html").exists()


def test_two_link_report_from_json_names_each_link(cli, tmp_path, examples_dir):
    """A loop with both links spiking (THEORY 7): certify and simulate JSON read back into a
    report whose raster names the actuator neurons and whose bounds table has the
    actuator link's u_hat_e columns."""
    spec = examples_dir / "cart_pendulum_both.toml"
    cert, sim, out = tmp_path / "c.json", tmp_path / "s.json", tmp_path / "r.html"
    assert cli("certify", spec, "--json", cert, "--quiet").code == 0
    assert cli("simulate", spec, "--json", sim, "--max-ics", "2", "--quiet").code == 0
    res = cli("report", spec, "-o", out, "--from-json", cert, sim, "--quiet")
    assert res.code == 0, res.err
    html = out.read_text(encoding="utf-8")
    assert "Spiking links (THEORY 7): sensor (2 channels, 4 neurons), actuator (1 channel, 2 neurons)" in html
    assert "|û_e| tight" in html and "Delta = sensor 0.001, actuator 0.1" in html
    assert "u1 +" in html and "actuator link" in html  # the raster's rows and blocks


# --------------------------------------------------------------------------- refused combinations (issue 24.5)


@pytest.mark.parametrize(("extra", "message"), [
    (["--no-simulate", "--workers", "1"], "--workers: cannot be combined with --no-simulate"),
    (["--no-simulate", "--horizon", "1"], "--horizon: cannot be combined with --no-simulate"),
    (["--no-simulate", "--max-ics", "1"], "--max-ics: cannot be combined with --no-simulate"),
    (["--from-json", "c.json", "s.json", "--no-simulate"],
     "--no-simulate: cannot be combined with a SIM.json in --from-json"),
    (["--from-json", "c.json", "--no-cache"], "--no-cache: cannot be combined with --from-json"),
    (["--certificate", "c.json", "--no-cache"], "--no-cache: cannot be combined with --certificate"),
    (["--from-sweep", "t.csv", "--certificate", "c.json"], "--certificate: cannot be combined with --from-sweep"),
    (["--from-sweep", "t.csv", "--no-cache"], "--no-cache: cannot be combined with --from-sweep"),
])
def test_an_option_the_combination_would_ignore_is_refused_before_the_work(tmp_path, tiny_spec, capsys,
                                                                           monkeypatch, extra, message):
    def no_work(*_args, **_kwargs):
        raise AssertionError("the work started before the options were checked")

    monkeypatch.setattr("spikecert.spec.load_spec", no_work)
    monkeypatch.setattr("spikecert.reports.sweep.read_sweep_table", no_work)
    code, out, err = run_cli(capsys, "report", tiny_spec, "-o", tmp_path / "r.html", *extra)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith(f"spikecert report: error: {message}")
    assert list(tmp_path.iterdir()) == []
