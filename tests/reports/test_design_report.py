"""The page of a ``spikecert design`` document: verdict, savings, front plot, and every
part the document may lack (no simulation, no reference, unreachable points, "inf")."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import pytest

from spikecert.reports.design import (
    NO_REFERENCE,
    NOT_SIMULATED,
    WRAPPER_CLASS,
    design_verdict,
    front_plot,
    render_design_report,
)

SAMPLE = Path(__file__).parent / "data" / "design_sample.json"


@pytest.fixture(scope="module")
def sample() -> dict:
    """A real document of ``spikecert design --simulate`` (cart-pendulum, budget 30)."""
    return json.loads(SAMPLE.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def sample_html(sample) -> str:
    return render_design_report(sample)


def _doc(sample: dict) -> dict:
    return copy.deepcopy(sample)


def _unsimulated(sample: dict) -> dict:
    """The sample as ``spikecert design`` without --simulate and with no spec threshold meeting the target."""
    doc = _doc(sample)
    for key in ("chosen", "start_allocated"):
        doc[key]["measured"] = None
    for p in doc["front"] + doc["spec_points"]:
        p["measured"] = None
        p["meets_target"] = False
    doc["reference"] = None
    doc["saving"] = dict(certified=None, measured=None)
    return doc


def _svg(html: str) -> str:
    m = re.search(r"<svg\b.*?</svg>", html, flags=re.S)
    assert m, "no inline SVG in the page"
    return m.group(0)


def _banner(html: str) -> str:
    m = re.search(r'<div class="banner (ok|bad)".*?<dl', html, flags=re.S)
    assert m
    return m.group(0)


# --------------------------------------------------------------------------- the sample


def test_sample_verdict_says_designed(sample, sample_html):
    assert design_verdict(sample) == (True, "DESIGNED: certified, meets the target", [])
    banner = _banner(sample_html)
    assert banner.startswith('<div class="banner ok"')
    assert "DESIGNED: certified, meets the target" in banner and "NOT DESIGNED" not in sample_html


def test_sample_headline_savings_and_reference(sample_html):
    headline = sample_html[sample_html.index('id="headline"'):sample_html.index('id="front"')]
    assert "2.01× fewer" in headline  # 269.76 / 134.37
    assert "2.89× fewer" in headline  # 46.84 / 16.19
    assert "Delta = 0.001" in headline and "269.8" in headline and "16.19" in headline
    assert NOT_SIMULATED not in sample_html


def test_sample_chosen_thresholds_and_poles(sample_html):
    neurons = sample_html[sample_html.index('id="neurons"'):]
    neurons = neurons[:neurons.index("</table>")]
    assert neurons.count("<tr>") == 3  # header + 2 channels
    assert "0.006345" in neurons and "9.465×10<sup>-4</sup>" in neurons
    structure = sample_html[sample_html.index('id="structure"'):]
    structure = structure[:structure.index("</table>")]
    assert "−29.05" in structure and "−53.81" in structure  # the poles with their signs: diag(A)
    assert "|pole| in [[1, 100], [1, 100]]" in structure
    assert "−0.971" in structure and "−46.69" in structure  # state and observer poles


def test_decoder_poles_are_the_documents_with_their_signs(sample):
    """A document with ``decoder_poles`` (the eigenvalues of the decoder's A) shows them,
    complex ones as re ± im j, never as positive magnitudes."""
    doc = _doc(sample)
    doc["chosen"]["structure"]["decoder_poles"] = [{"re": -12.5, "im": 3.0}, {"re": -12.5, "im": -3.0}]
    page = render_design_report(doc)
    structure = page[page.index('id="structure"'):]
    structure = structure[:structure.index("</table>")]
    assert "−12.5 + 3j" in structure and "−12.5 − 3j" in structure and "29.05" not in structure


def _with_tradeoff(sample: dict, *, simulated: bool = True) -> dict:
    """The sample with a trade-off block as ``spikecert design`` writes it (values of the
    cart-pendulum run of issue 24: the designed loop spikes less, its envelope decays
    more slowly and its window max is larger)."""
    doc = _doc(sample)
    rows = [("envelope_c", "certified envelope constant c", 3660.0, 70420.0, "spec"),
            ("envelope_sigma", "certified decay rate sigma [1/s]", 1.8, 0.9576, "spec"),
            ("ultimate_bound", "certified limsup |x_p|", 0.4681, 0.4679, "designed"),
            ("certified_rate", "certified spike rate [spikes/s]", 269.8, 125.5, "designed"),
            ("measured_rate", "measured spike rate [spikes/s]", 46.84, 12.94, "designed"),
            ("window_max", "measured worst window max |x_p|", 0.06816, 0.09835, "spec")]
    doc["tradeoff"] = dict(against="reference", label="the spec's design at Delta = 0.001", rows=[
        dict(quantity=q, name=n, spec=a if simulated or not q.startswith(("measured", "window")) else None,
             designed=b if simulated or not q.startswith(("measured", "window")) else None,
             better=w if simulated or not q.startswith(("measured", "window")) else None)
        for q, n, a, b, w in rows])
    return doc


def test_the_tradeoff_table_says_what_the_design_gave_up(sample):
    page = render_design_report(_with_tradeoff(sample))
    assert '<a href="#tradeoff">' in page
    assert "Trade-off: the spec&#39;s design at Delta = 0.001 against the designed loop" in page
    table = page[page.index('id="tradeoff-table"'):]
    table = table[:table.index("</table>")]
    rows = re.findall(r"<tr( class=\"worse\")?><td>(.*?)</td><td class=\"num\">(.*?)</td><td class=\"num\">(.*?)</td>"
                      r"<td>(.*?)</td></tr>", table)
    assert [(bool(w), n, a, b, better) for w, n, a, b, better in rows] == [
        (True, "certified envelope constant c", "3660", "7.042×10<sup>4</sup>", "spec&#39;s design"),
        (True, "certified decay rate sigma [1/s]", "1.8", "0.9576", "spec&#39;s design"),
        (False, "certified limsup |x_p|", "0.4681", "0.4679", "designed"),
        (False, "certified spike rate [spikes/s]", "269.8", "125.5", "designed"),
        (False, "measured spike rate [spikes/s]", "46.84", "12.94", "designed"),
        (True, "measured worst window max |x_p|", "0.06816", "0.09835", "spec&#39;s design")]
    assert ("better on: certified limsup |x_p|, certified spike rate [spikes/s], measured spike rate [spikes/s]; "
            "worse on: certified envelope constant c, certified decay rate sigma [1/s], measured worst window max "
            "|x_p|") in page


def test_the_tradeoff_without_simulation_says_not_simulated_and_a_doc_without_one_says_so(sample):
    page = render_design_report(_with_tradeoff(sample, simulated=False))
    table = page[page.index('id="tradeoff-table"'):]
    table = table[:table.index("</table>")]
    assert table.count(NOT_SIMULATED) == 4  # measured rate and window max, both designs
    page = render_design_report(_doc(sample))  # a document of spikecert 0.2: no trade-off written
    assert 'id="tradeoff-table"' not in page and "No trade-off" in page


def test_sample_front_plot_has_its_series_and_labelled_markers(sample, sample_html):
    svg = _svg(sample_html)
    assert svg == front_plot(sample)
    for text in ("spec structure, certified rate", "designed structure, certified rate",
                 "spec structure, measured rate", "designed structure, measured rate",
                 "chosen design, certified rate", "reference (Delta = 0.001), certified rate",
                 "spec&#39;s own thresholds", "target: limsup |x_p| ≤ 0.4681", "spikes/s",
                 "certified ultimate bound"):
        assert text in svg.replace("'", "&#39;"), text
    assert 'id="design-front-' in svg


def test_sample_tables_list_the_front_and_the_spec_points(sample, sample_html):
    front = sample_html[sample_html.index('id="front-table"'):sample_html.index('id="spec-points"')]
    assert front.count("<tr>") == 1 + len(sample["front"])
    assert "295.4" in front  # measured rate of the first front point
    spec = sample_html[sample_html.index('id="spec-points"'):sample_html.index('id="search"')]
    assert all(p["label"] in spec for p in sample["spec_points"])


def test_sample_search_and_timings(sample_html):
    search = sample_html[sample_html.index('id="search"'):]
    assert "structures scored by the model" in search and "exact stage" in search
    assert "Pareto front" in search and "158 s" in search  # a phase and the wall time (157.857 s)
    assert 'style="width: 44.3%"' in search  # the structure search: 69.93 s of 157.86 s


# --------------------------------------------------------------------------- what the document may lack


def test_unsimulated_doc_without_reference_says_not_simulated_and_shows_no_saving(sample):
    doc = _unsimulated(sample)
    html = render_design_report(doc)
    assert NOT_SIMULATED in html
    assert "× fewer" not in html and "× more" not in html
    headline = html[html.index('id="headline"'):html.index('id="front"')]
    assert f"no saving: {NO_REFERENCE}" in headline and f"no saving: {NOT_SIMULATED}" in headline
    assert "16.19" not in html and "46.84" not in html  # no measured number of the sample is left
    svg = _svg(html)
    assert "measured rate" not in svg and "reference" not in svg
    assert "chosen design, certified rate" in svg
    assert "No reference: " + NO_REFERENCE in html
    caption = html[html.index("<figcaption>"):html.index("</figcaption>")]
    assert "hollow" not in caption and "Diamond" not in caption and f"no measured rate: {NOT_SIMULATED}" in caption


def test_reference_without_simulation_keeps_the_certified_saving(sample):
    doc = _doc(sample)
    for key in ("chosen", "reference", "start_allocated"):
        doc[key]["measured"] = None
    doc["saving"]["measured"] = None
    html = render_design_report(doc)
    headline = html[html.index('id="headline"'):html.index('id="front"')]
    assert "2.01× fewer" in headline and f"no saving: {NOT_SIMULATED}" in headline


def test_unreachable_front_point_shows_its_reason(sample):
    doc = _doc(sample)
    reason = "no allocation reaches limsup |x_p| <= 0.04681: the floor is 0.05 <here>"
    doc["front"][0] = dict(structure="spec", target=0.046814, reachable=False, reason=reason, measured=None)
    html = render_design_report(doc)
    assert "unreachable: no allocation reaches limsup |x_p| &lt;= 0.04681: the floor is 0.05 &lt;here&gt;" in html
    assert '<tr class="unreachable">' in html
    assert "1 front point(s) are unreachable" in html


def test_non_finite_strings_render_and_stay_off_the_plot(sample):
    doc = _doc(sample)
    doc["front"][1]["ultimate_bound"] = "inf"
    doc["front"][1]["certified_rate"] = "nan"
    doc["spec_points"][2]["ultimate_bound"] = "inf"
    doc["saving"]["certified"] = "inf"
    html = render_design_report(doc)
    assert "∞" in html and "NaN" in html and "∞× fewer" in html
    assert _svg(html)


def test_front_plot_is_none_without_a_plottable_point(sample):
    doc = _unsimulated(sample)
    doc["chosen"]["certified_rate"] = None
    doc["start_allocated"] = None
    doc["spec_points"] = []
    doc["front"] = [dict(structure="spec", target=1.0, reachable=False, reason="too tight", measured=None)]
    assert front_plot(doc) is None
    html = render_design_report(doc)
    assert "<svg" not in html and "No point of the document" in html


def test_a_minimal_doc_renders(sample):
    html = render_design_report(dict(format="spikecert.design", version=1))
    assert "NOT DESIGNED" in html and "The document has no front." in html


# --------------------------------------------------------------------------- verdict


def test_failed_certificate_says_not_designed_and_lists_the_failed_checks(sample):
    doc = _doc(sample)
    doc["ok"] = False
    doc["certificate"].update(certified=False, failed=["decoder_hurwitz", "controller_stabilizes"])
    designed, line, reasons = design_verdict(doc)
    assert not designed and line == "NOT DESIGNED"
    assert any("decoder_hurwitz, controller_stabilizes" in r for r in reasons)
    html = render_design_report(doc)
    banner = _banner(html)
    assert banner.startswith('<div class="banner bad"')
    assert "NOT DESIGNED" in banner and "<code>decoder_hurwitz</code>" in banner
    assert "DESIGNED: certified" not in html


@pytest.mark.parametrize("change", [
    dict(ok=False), dict(chosen=dict(meets_target=False)), dict(certificate=dict(bounds_certified=False)),
    dict(chosen=dict(measured=dict(envelope_violations=2))),
])
def test_every_condition_of_the_verdict_is_needed(sample, change):
    doc = _doc(sample)
    for key, value in change.items():
        if isinstance(value, dict):
            target = doc[key]
            for k, v in value.items():
                if isinstance(v, dict):
                    target[k].update(v)
                else:
                    target[k] = v
        else:
            doc[key] = value
    designed, line, reasons = design_verdict(doc)
    assert not designed and line == "NOT DESIGNED" and reasons
    assert "NOT DESIGNED" in _banner(render_design_report(doc))


def test_a_document_of_another_format_is_refused(sample):
    with pytest.raises(ValueError, match="spikecert.design"):
        render_design_report(dict(sample, format="spikecert.certificate"))


# --------------------------------------------------------------------------- safety


def test_html_in_the_document_is_escaped(sample):
    doc = _doc(sample)
    doc["name"] = '<script>alert("x")</script> & <b>co</b>'
    doc["target_text"] = "limsup |x_p| <= 0.4681 <i>"
    doc["reference"]["label"] = "<img src=x>"
    html = render_design_report(doc)
    assert "<script>" not in html and "<b>co</b>" not in html and "<img" not in html and "<i>" not in html
    assert "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt; &amp; &lt;b&gt;co&lt;/b&gt;" in html


@pytest.mark.parametrize("variant", ["sample", "unsimulated"])
def test_the_page_references_no_external_resource(sample, variant):
    html = render_design_report(sample if variant == "sample" else _unsimulated(sample))
    for m in re.finditer(r'\b(src|href|xlink:href|action|data)\s*=\s*"([^"]*)"', html):
        assert not re.match(r"\s*(https?:)?//", m.group(2)), m.group(0)
    assert not re.search(r"<link\b|<script\b|<iframe\b|@import|url\((?!#)", html)
    urls = {m.group(0) for m in re.finditer(r"https?://[^\s\"'<>)]+", html)}
    assert urls <= {"http://www.w3.org/2000/svg", "http://www.w3.org/1999/xlink"}, urls


def test_the_css_is_scoped_under_the_wrapper_class(sample_html):
    style = sample_html[sample_html.index("<style>") + 7:sample_html.index("</style>")]
    selectors = [s.strip() for s in re.findall(r"([^{}]+)\{", style) if not s.strip().startswith("@")]
    assert len(selectors) > 20
    for group in selectors:
        for sel in group.split(","):
            assert sel.strip().startswith(f".{WRAPPER_CLASS}"), sel
    assert f'<div class="{WRAPPER_CLASS}">' in sample_html
