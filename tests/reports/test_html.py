"""Structure of the HTML report: sections, self-containment, plots, verdicts."""

from __future__ import annotations

import dataclasses
import html as html_lib
import json
import re
from html.parser import HTMLParser

import pytest
from report_support import PAPER, synthetic_study_run

import spikecert
from spikecert.cases import Threshold
from spikecert.certify import BoundEntry, Certificate, CheckResult
from spikecert.reports import PLAIN_REASONS, ReportData, render_report

SECTIONS = ("verdict", "certificate", "bounds", "plots", "validation", "reproducibility")
PLOTS = ("norms", "raster", "tradeoff", "distribution")


class _Tree(HTMLParser):
    """Collects what the tests look at: ids, attributes, open tags, svg contents."""

    VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: list[str] = []
        self.attrs: list[tuple[str, str, str]] = []  # (tag, name, value)
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.svg_children: dict[str, int] = {}  # figure id -> number of drawing elements in its svg
        self._figure: str | None = None
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            self.attrs.append((tag, name, value or ""))
            if name == "id":
                self.ids.append(value)
        if tag == "figure":
            self._figure = dict(attrs).get("id")
        if self._figure and tag in ("path", "use", "text", "line", "rect", "polyline") and "svg" in self.stack:
            self.svg_children[self._figure] = self.svg_children.get(self._figure, 0) + 1
        if self._figure and tag == "svg":
            self.svg_children.setdefault(self._figure, 0)
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in self.VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if tag in self.VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
            if tag in self.stack:
                while self.stack and self.stack.pop() != tag:
                    pass
            return
        self.stack.pop()
        if tag == "figure":
            self._figure = None

    def handle_data(self, data):
        self.text.append(data)


def parse(html: str) -> _Tree:
    tree = _Tree()
    tree.feed(html)
    tree.close()
    return tree


@pytest.fixture(scope="module")
def paper_html(paper_cert, paper_study):
    run = synthetic_study_run(paper_cert)
    data = ReportData.from_results(paper_cert, run, study=paper_study, command="spikecert report spec -o r.html")
    return render_report(data)


def test_report_parses_and_holds_every_section(paper_html):
    tree = parse(paper_html)
    assert tree.errors == []
    assert tree.stack == []
    for section in SECTIONS:
        assert section in tree.ids
    for plot in PLOTS:
        assert f"plot-{plot}" in tree.ids
    assert len(tree.ids) == len(set(tree.ids)), "duplicate ids (inline SVGs must not collide)"


def test_report_references_no_external_url(paper_html):
    tree = parse(paper_html)
    for tag, name, value in tree.attrs:
        if name in ("src", "href", "xlink:href", "action", "data", "poster"):
            assert not re.match(r"\s*(https?:)?//", value), (tag, name, value)
    # nothing else may point outside either: only the SVG namespace declarations name a URL
    urls = {m.group(0) for m in re.finditer(r"https?://[^\s\"'<>)]+", paper_html)}
    assert urls <= {"http://www.w3.org/2000/svg", "http://www.w3.org/1999/xlink"}, urls
    assert "<link" not in paper_html and "@import" not in paper_html


def test_each_plot_is_a_non_empty_svg(paper_html):
    tree = parse(paper_html)
    for plot in PLOTS:
        assert tree.svg_children.get(f"plot-{plot}", 0) > 20, plot


def test_banner_of_a_certified_sound_study(paper_html, paper_cert):
    banner = paper_html[paper_html.index('id="verdict"'):paper_html.index("</header>")]
    assert "CERTIFIED" in banner and "NOT CERTIFIED" not in banner
    assert paper_cert.spec_sha256 in banner
    assert "single-link manipulator" in banner
    assert spikecert.__version__ in banner
    assert re.search(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", banner)


def test_certificate_table_lists_every_check(paper_html, paper_cert):
    table = paper_html[paper_html.index('id="checks-table"'):paper_html.index('id="bounds"')]
    for check in paper_cert.checks:
        assert f"<code>{check.id}</code>" in table
    assert table.count('<tr class="') == len(paper_cert.checks)


def test_bounds_table_has_seed_and_tight_per_threshold(paper_html, paper_cert):
    part = paper_html[paper_html.index('id="bounds"'):paper_html.index('id="plots"')]
    assert "|ŷ_e| seed" in part and "|ŷ_e| tight" in part
    labels = re.findall(r'<td class="label">(?:<span class="swatch"[^>]*></span>)?([^<]*)</td>', part)
    assert labels == [b.label for b in paper_cert.bounds] == ["continuous", "Delta = 0.01", "Delta = 0.1", "Delta = 1"]
    tight = paper_cert.bounds[1].tight.spike_norm("y_hat_e")
    seed = paper_cert.bounds[1].seed["y_hat_e_bound"]
    assert f"{tight:.4g}" in part and f"{seed:.4g}" in part


def test_validation_section_reports_counts(paper_html):
    part = paper_html[paper_html.index('id="validation"'):paper_html.index('id="reproducibility"')]
    assert "every one of the 48 trajectories" in part  # 4 runs x 12 synthetic ICs
    assert "conservatism" in part


def test_reproducibility_has_resolved_parameters_command_and_spec(paper_html, paper_study):
    part = paper_html[paper_html.index('id="reproducibility"'):]
    assert "spikecert report spec -o r.html" in part
    assert "x3s" in part and "4.61238898" in part  # x3* = x1* + (a/b) sin(x1*), resolved
    assert "figure_x0_norm" in part
    assert "Clarabel" in part and "eig_real" in part
    assert "[plant.nonlinearity]" in part  # the spec file itself


def test_long_tables_are_collapsible(paper_html):
    tree = parse(paper_html)
    assert sum(1 for tag, name, _ in tree.attrs if tag == "details" and name == "id") >= 1
    assert paper_html.count("<details") >= 5
    assert "Window norm per initial condition (12 rows)" in paper_html


def test_report_stays_small(paper_html):
    assert len(paper_html.encode()) < 1_500_000


def test_failing_certificate_banner_and_failed_first(failing_cert, failing_spec):
    from spikecert.spec import load_spec

    assert not failing_cert.certified
    html = render_report(ReportData.from_results(failing_cert, None, study=load_spec(failing_spec)))
    assert parse(html).errors == []
    banner = html[html.index('id="verdict"'):html.index("</header>")]
    assert "NOT CERTIFIED" in banner
    assert "decoder_hurwitz" in banner
    assert "not stable" in banner  # the plain-words reason
    rows = re.findall(r'<tr class="(pass|fail|warn|skip)">', html)
    n_fail = sum(r == "fail" for r in rows)
    assert n_fail == len(failing_cert.failed()) >= 1
    assert rows[:n_fail] == ["fail"] * n_fail
    assert "No plot: not simulated" in html


def test_failing_hand_made_certificate_orders_fail_then_warn():
    checks = (CheckResult(id="equilibrium", title="Target is an equilibrium", status="pass", margin=1.0, detail="ok",
                          condition="THEORY 3.0"),
              CheckResult(id="small_gain", title="Small-gain test", status="warn", margin=None, detail="meh",
                          condition="THEORY 3.8"),
              CheckResult(id="iss_lmi", title="Sigma_cont is ISS", status="fail", margin=None,
                          detail="no verified certificate", condition="THEORY 3.7"))
    cert = Certificate(name="hand made", certified=False, checks=checks,
                       bounds=(BoundEntry(None, None, None), BoundEntry(Threshold.of(0.5, 1), None, None)),
                       tolerances={}, solver={}, versions={}, spec_sha256="ab" * 32, spec_path=None, wall_time_s=0.0)
    html = render_report(ReportData.from_results(cert, None))
    order = re.findall(r"<code>(equilibrium|small_gain|iss_lmi)</code>", html)
    assert order[:4] == ["iss_lmi", "iss_lmi", "small_gain", "equilibrium"]  # banner list, then the table
    assert "NOT CERTIFIED" in html and PLAIN_REASONS["iss_lmi"] in html and "Lyapunov" in html


def test_unsound_simulation_is_flagged(paper_cert, paper_study):
    run = synthetic_study_run(paper_cert, violate=0.1)
    assert not run.sound
    data = ReportData.from_results(paper_cert, run, study=paper_study)
    assert not data.ok
    html = render_report(data)
    banner = html[html.index('id="verdict"'):html.index("</header>")]
    assert "SIMULATION VIOLATES" in banner
    assert "Envelope violations" in html
    assert "Unsound:" in html


def test_from_json_equals_from_objects(paper_cert, paper_study):
    run = synthetic_study_run(paper_cert)
    a = ReportData.from_results(paper_cert, run, study=paper_study, command="c")
    cert_json = json.loads(json.dumps(paper_cert.to_dict()))
    sim_json = json.loads(json.dumps(run.to_dict()))
    b = ReportData.from_json(cert_json, sim_json, study=paper_study, command="c")
    ha, hb = render_report(a), render_report(b)
    strip = lambda h: re.sub(r"\d{4}-\d\d-\d\dT[\d:]+Z|plots</td><td class=\"num\">[^<]*", "", h)  # noqa: E731
    strip2 = lambda h: re.sub(r"Data: .*?</p>", "", strip(h), flags=re.S)  # noqa: E731
    assert strip2(ha) == strip2(hb)


def test_a_simulation_without_figure_runs_or_window_norms_degrades_to_notes(paper_cert):
    sim = json.loads(json.dumps(synthetic_study_run(paper_cert, n_ic=3).to_dict()))
    sim["figure"] = []
    for run in sim["runs"]:
        run["window_max_norms"] = []
    html = render_report(ReportData.from_json(paper_cert.to_dict(), sim))
    assert parse(html).errors == []
    assert html.count("the simulation data needed for this plot is not in the input") == 3  # all but trade-off
    assert html.count("<svg ") == 1 and 'id="plot-tradeoff"' in html
    assert "Window norm per initial condition" not in html


def test_a_hand_made_or_older_simulation_dict_is_refused(paper_cert):
    sim = dict(runs=[dict(delta=0.1, n_initial_conditions=3, mean_window_max_norm=1.0)],
               validation=dict(sound=True, worst_margin=0.5))
    with pytest.raises(ValueError, match="is a None document version None, not 'spikecert.simulation'"):
        ReportData.from_json(paper_cert.to_dict(), sim)


def test_text_from_the_spec_is_escaped(paper_cert):
    cert = paper_cert.to_dict()
    cert["name"] = "<script>alert(1)</script>"
    cert["checks"][0]["detail"] = "<img src=x onerror=alert(1)>"
    html = render_report(ReportData.from_json(cert, None))
    assert "<script>alert" not in html and "<img src=x" not in html
    assert "&lt;script&gt;" in html


def test_spec_file_and_loaded_matrices_are_shown(paper_cert, paper_study):
    from markupsafe import escape

    html = render_report(ReportData.from_results(paper_cert, None, study=paper_study))
    assert str(escape(PAPER.read_text(encoding="utf-8"))) in html
    part = html[html.index("The loop as loaded"):]
    assert "<code>A_f</code>" in part and "<code>A_c</code>" in part and "psi(x)" in part


# --------------------------------------------------------------------------- a newcomer's first hour (issue 24)


class _Ancestry(HTMLParser):
    """For every <table>: the (tag, class, id, open) of each element it sits in."""

    VOID = _Tree.VOID

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[tuple[str, str, str, bool]] = []
        self.tables: list[tuple[tuple[str, str, str, bool], ...]] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append(tuple(self.stack))
        if tag not in self.VOID:
            self.stack.append((tag, a.get("class") or "", a.get("id") or "", "open" in a))

    def handle_endtag(self, tag):
        if tag in self.VOID:
            return
        while self.stack and self.stack.pop()[0] != tag:
            pass


def _tables(html: str) -> list[tuple[tuple[str, str, str, bool], ...]]:
    tree = _Ancestry()
    tree.feed(html)
    return tree.tables


def test_every_table_scrolls_sideways_in_its_own_wrapper(paper_html):
    """A wide table (the per-IC listing has a column per case, the checks' details are long)
    scrolls in a wrapper instead of being clipped; grid items may shrink so that it can."""
    tables = _tables(paper_html)
    assert len(tables) >= 15
    unwrapped = [k for k, up in enumerate(tables)
                 if not any(tag == "div" and "scroll" in cls.split() for tag, cls, _id, _open in up)]
    assert unwrapped == []
    assert ".scroll { overflow-x: auto; }" in paper_html and ".grid2 > *, .pair > * { min-width: 0; }" in paper_html


def test_the_tolerance_table_is_folded(paper_html, paper_cert):
    part = paper_html[paper_html.index('<details id="tolerances">'):]
    part = part[:part.index("</details>")]
    assert all(f"<code>{k}</code>" in part for k in paper_cert.tolerances)
    folded = [up for up in _tables(paper_html) if ("details", "", "tolerances", False) in up]
    assert len(folded) == 1  # in a <details> that is not open


def test_the_banner_names_an_attached_falsification_and_links_to_it(paper_cert, paper_study):
    from spikecert.certify.result import Attained

    bounds = tuple(dataclasses.replace(b, attained=Attained(
        ultimate_bound=0.5 * b.ultimate_bound_xp, envelope_ratio=0.25, dwell_time=None, dwell_certified=None,
        source="falsify.json")) for b in paper_cert.bounds)
    cert = dataclasses.replace(paper_cert, bounds=bounds)
    html = render_report(ReportData.from_results(cert, None, study=paper_study, command="test"))
    banner = html[html.index('id="verdict"'):html.index("</header>")]
    assert '<dt>falsification</dt><dd><a href="#falsification">two-sided certificate</a>: what ' \
           '<code>falsify.json</code> attained, 4 case(s); no certified bound beaten</dd>' in banner
    assert '<h3 id="falsification">' in html and '<a href="#falsification">Falsification</a>' in banner
    plain = render_report(ReportData.from_results(paper_cert, None, study=paper_study, command="test"))
    assert "falsification" not in plain[plain.index('id="verdict"'):plain.index("</header>")].lower()


def test_the_banner_of_a_certificate_without_bounds_says_why(small_pendulum, failing_bound_lmi):
    from spikecert.certify import certify
    from spikecert.spec import load_spec

    study = load_spec(small_pendulum())
    cert = certify(study)
    assert cert.verdict == "stable_no_bounds"
    html = render_report(ReportData.from_results(cert, None, study=study, command="test"))
    banner = " ".join(html[html.index('id="verdict"'):html.index("</header>")].split())
    assert "STABLE, NO QUANTITATIVE BOUND" in banner
    assert ("Why: every assumption holds (iss_lmi passes: the loop is ISS, a qualitative result), but a quantitative "
            "bound is missing: continuous baseline, Delta = 0.001, Delta = 0.01, Delta = 0.1: no envelope (ISS-LMI "
            "route: the bound LMI has no verified solution") in banner


def test_a_huge_conservatism_gets_the_note_a_small_one_gets(paper_cert, paper_study):
    run = synthetic_study_run(paper_cert, n_ic=3)
    runs = list(run.runs)
    runs[1] = dataclasses.replace(runs[1], conservatism=4.7e8)
    html = render_report(ReportData.from_results(paper_cert, dataclasses.replace(run, runs=tuple(runs)),
                                                 study=paper_study, command="test"))
    part = html[html.index('id="validation"'):html.index('id="reproducibility"')]
    assert "4.7×10<sup>8</sup> ⚠" in part
    assert f"Above 1000 (⚠, here {runs[1].label}) the certified bound is that many times what the runs measured" \
        in " ".join(part.split())


def test_the_box_plot_caption_says_what_the_window_is_certified_against(paper_html, paper_cert):
    figure = paper_html[paper_html.index('id="plot-distribution"'):]
    caption = html_lib.unescape(" ".join(figure[figure.index("<figcaption>"):figure.index("</figcaption>")].split()))
    r0 = float(paper_cert.info["initial_deviation_max"])
    assert ("Dashed: what each of them is certified against, the envelope's largest value over the window for the "
            f"largest initial deviation the certificate covers (|X0| ≤ {r0:.4g})") in caption
    assert "which bounds only limsup |x_p| (t → ∞), so a point above it is no violation" in caption
    assert "a window max of 0, a trajectory that never left the target, is a hollow triangle on the axis" in caption
