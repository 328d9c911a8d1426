"""The soundness tests' record of the worst measured / certified ratio of each kind of
bound, printed at the end of the module that keeps it (1 = tight, > 1 = violation)."""

from __future__ import annotations

import math
from collections import defaultdict


class WorstRatios:
    """kind -> (worst measured / bound, case label), and how many were checked."""

    def __init__(self, title: str) -> None:
        self.title = title
        self.worst: dict[str, tuple[float, str]] = {}
        self.counts: dict[str, int] = defaultdict(int)

    def note(self, kind: str, ratio: float, label: str) -> None:
        self.counts[kind] += 1
        if math.isfinite(ratio) and (kind not in self.worst or ratio > self.worst[kind][0]):
            self.worst[kind] = (float(ratio), label)

    def print_to(self, request) -> None:
        """Write the table to pytest's terminal (from a module fixture's teardown)."""
        tr = request.config.pluginmanager.get_plugin("terminalreporter")
        capture = request.config.pluginmanager.get_plugin("capturemanager")
        if tr is None or capture is None or not self.worst:
            return
        with capture.global_and_fixture_disabled():
            tr.write_line("")
            tr.write_line(self.title)
            for kind in sorted(self.worst):
                ratio, label = self.worst[kind]
                tr.write_line(f"  {kind:<38} checks {self.counts[kind]:>5}  worst {ratio:.6f}  ({label})")
