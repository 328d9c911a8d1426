"""The bound routes' table (spikecert.certify.routes): what ``bound_case`` computes once."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from memo import certified

from spikecert.certify import certify, routes

ROOT = Path(__file__).resolve().parents[2]


def _document(cert) -> str:
    return json.dumps({k: v for k, v in cert.to_dict().items() if k != "wall_time_s"})


@pytest.mark.parametrize("spec, per_case", [
    ("tests/fuzz/corpus/nonlinear_one_state.toml", 1),  # both routes: the LMI route's bound is reused
    ("tests/ci/data/first_order.toml", 1),  # an LTI loop: only bound_case bounds it
])
def test_each_spike_error_is_bounded_once_per_case_and_the_certificate_is_the_same(spec, per_case, monkeypatch):
    path = str(ROOT / spec)
    want = certified(path)  # without the counter
    calls: list[str | None] = []

    def counting(real):
        def counted(*args, **kwargs):
            calls.append(kwargs.get("link"))
            return real(*args, **kwargs)
        return counted

    # bound_case's (all-time) and the LMI route's (limsup and all-time, THEORY 9.2) together
    monkeypatch.setattr(routes, "spike_error_bound", counting(routes.spike_error_bound))
    monkeypatch.setattr(routes, "spike_error_bounds", counting(routes.spike_error_bounds))
    got = certify(path)
    thresholds = sum(1 for b in got.bounds if not b.continuous)
    assert thresholds >= 1 and len(calls) == per_case * thresholds
    assert _document(got) == _document(want)  # the same numbers, byte for byte
