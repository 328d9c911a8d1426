"""Notebook displays (spikecert/reports/notebook.py, issue 14): the ``_repr_html_`` of a
certificate and of a simulation shows the verdict, the checks and the bounds, one SVG plot,
and keeps its CSS and SVG ids to itself (nothing leaks into the notebook)."""

from __future__ import annotations

import re
from html.parser import HTMLParser

from spikecert.certify import certify
from spikecert.spec import load_spec


class _Collect(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[str] = []
        self.ids: list[str] = []
        self.style = ""
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.ids += [v for k, v in attrs if k == "id" and v]
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        self._in_style = False if tag == "style" else self._in_style

    def handle_data(self, data):
        if self._in_style:
            self.style += data


def _parsed(html: str) -> _Collect:
    p = _Collect()
    p.feed(html)
    return p


def _scoped(html: str) -> str:
    """The display's own id; every CSS rule and every SVG id must be under it."""
    p = _parsed(html)
    assert p.tags[0] == "div" and not {"html", "body", "head", "script"} & set(p.tags)
    root = p.ids[0]
    selectors = [sel.strip() for block in re.findall(r"([^{}]+)\{", p.style) for sel in block.split(",")]
    assert selectors and all(sel.startswith(f"#{root}") for sel in selectors), selectors
    assert all(i.startswith(root) for i in p.ids), [i for i in p.ids if not i.startswith(root)][:5]
    urls = re.findall(r"url\(#([^)]+)\)", html)
    assert urls and all(u.startswith(root) for u in urls)
    return root


def test_the_certificate_display_shows_verdict_checks_bounds_and_a_plot(pendulum_results):
    _loop, cert, _run = pendulum_results
    html = cert._repr_html_()
    root = _scoped(html)
    assert "<svg" in html and cert.verdict_text in html and cert.name in html
    for c in cert.checks:
        assert f">{c.id}<" in html
    for b in cert.bounds:
        assert f">{b.label}<" in html
    assert f"{cert.bounds[1].ultimate_bound_xp:.4g}" in html
    # two displays of the same object never share ids (two cells of one notebook)
    assert _scoped(cert._repr_html_()) != root


def test_the_simulation_display_shows_status_cases_and_the_figure_runs(pendulum_results):
    _loop, _cert, run = pendulum_results
    html = run._repr_html_()
    _scoped(html)
    assert f">{run.status}<" in html and "<svg" in html
    for r in run.runs:
        assert f">{r.label}<" in html and f"{r.batch.mean_window_max_norm:.4g}" in html


def test_a_failing_certificate_opens_its_checks_and_escapes_text(examples_dir):
    cert = certify(load_spec(examples_dir / "failing" / "decoder_hurwitz.toml"))
    html = cert._repr_html_()
    _parsed(html)
    assert cert.verdict == "not_certified" and cert.verdict_text in html
    assert "<details open>" in html  # a failed check is not folded away
    assert ">fail<" in html
    assert "<script" not in html


def _tables_outside_a_scroll_wrapper(html: str) -> tuple[int, int]:
    """(tables, tables not inside a <div class="sc-scroll">) of a display."""
    class Walk(HTMLParser):
        def __init__(self) -> None:
            super().__init__()
            self.stack: list[str] = []
            self.tables = self.bare = 0

        def handle_starttag(self, tag, attrs):
            if tag == "table":
                self.tables += 1
                self.bare += "sc-scroll" not in self.stack
            self.stack.append(dict(attrs).get("class") or tag)

        def handle_endtag(self, tag):
            if self.stack:
                self.stack.pop()

    walk = Walk()
    walk.feed(html)
    return walk.tables, walk.bare


def test_wide_tables_of_the_displays_scroll_in_their_own_wrapper(pendulum_results):
    """A notebook's output area clips what is wider than it: every table sits in a
    wrapper that scrolls sideways (the checks' details and the simulation's 11 columns)."""
    _loop, cert, run = pendulum_results
    for html in (cert._repr_html_(), run._repr_html_()):
        tables, bare = _tables_outside_a_scroll_wrapper(html)
        assert tables >= 1 and bare == 0
        assert re.search(r"#spikecert-\w+ \.sc-scroll \{ overflow-x: auto; max-width: 100%; \}", html)


def test_a_certificate_without_bounds_says_why_under_its_verdict(small_pendulum, failing_bound_lmi):
    html = certify(load_spec(small_pendulum()))._repr_html_()
    head = html[html.index('class="sc-head"'):html.index("<table")]
    assert "STABLE, NO QUANTITATIVE BOUND" in head
    assert "why: every assumption holds (iss_lmi passes" in head and "ISS-LMI route" in head
