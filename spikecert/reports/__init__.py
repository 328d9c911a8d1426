"""Self-contained HTML reports of a certificate and its simulation study.

:class:`ReportData` gathers the JSON forms of ``certify`` and ``simulate`` (built from
live objects or from saved JSON); :func:`render_report` turns it into one HTML page
with inline CSS and inline SVG plots (:mod:`spikecert.reports.plots`).
"""

from .html import PLAIN_REASONS as PLAIN_REASONS
from .html import ReportData as ReportData
from .html import figure_record as figure_record
from .html import render_report as render_report
from .html import spec_summary as spec_summary

__all__ = ["PLAIN_REASONS", "ReportData", "figure_record", "render_report", "spec_summary"]
