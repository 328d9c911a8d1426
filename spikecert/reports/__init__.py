"""Self-contained HTML reports of a certificate and its simulation study.

:class:`ReportData` holds the typed documents of ``certify`` and ``simulate``
(:class:`~spikecert.certify.Certificate`,
:class:`~spikecert.simulate.document.SimulationDocument`), read back from their JSON
form whether they come from live results or saved files; :func:`render_report` turns
it into one HTML page with inline CSS and inline SVG plots
(:mod:`spikecert.reports.plots`).
"""

from .html import PLAIN_REASONS as PLAIN_REASONS
from .html import ReportData as ReportData
from .html import render_report as render_report
from .html import report as report
from .html import spec_summary as spec_summary

__all__ = ["PLAIN_REASONS", "ReportData", "render_report", "report", "spec_summary"]
