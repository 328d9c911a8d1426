"""``spikecert design`` (issue 11): from a certified precision target to thresholds,
decoder and controller with the fewest spikes.

- :mod:`.problem`: the spec's [design] table;
- :mod:`.allocation`: the E-box model and the convex threshold allocation;
- :mod:`.evaluate`: certify's exact bounds for many thresholds of one loop;
- :mod:`.search`: the decoder/controller search;
- :mod:`.measure`: measured spike rates and the signal mass that predicts them;
- :mod:`.core`: the whole run, the Pareto front and the written spec.
"""

from .core import Design, design, designed_spec_text

__all__ = ["Design", "design", "designed_spec_text"]
