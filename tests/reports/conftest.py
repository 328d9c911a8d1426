"""Fixtures of the report tests: certificates and simulation results.

The report reads the typed documents ``Certificate.from_dict(cert.to_dict())`` and
``SimulationDocument.from_dict(run.to_dict())``.  :func:`synthetic_study_run` builds a
real ``StudyRun`` around made-up trajectories (fast, with numbers the tests can assert,
and an envelope violation on demand), so the synthetic runs go through the same
producer and reader as real ones.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest
from memo import certified
from report_support import PAPER, ROOT, synthetic_study_run  # noqa: F401

from spikecert.certify import certify
from spikecert.spec import load_spec


@pytest.fixture(scope="session")
def paper_study():
    return load_spec(PAPER)


@pytest.fixture(scope="session")
def paper_cert(paper_study):
    return certified(paper_study)


FAILING_SPEC = """\
# A_f = +0.5 is not Hurwitz: decoder_hurwitz fails (the loop itself is stable, so it simulates).
version = 1
name = "failing: decoder not Hurwitz"

[plant]
A = [[-1]]
B = [[1]]
C = [[1]]

[encoder]
threshold = 0.05

[decoder]
A = [[0.5]]
B = [[1]]
C = [[1]]

[controller]
type = "lti"
D = [[-2]]

[simulation]
horizon = 2
window = [1.5, 2]
grid = [{ start = -1, stop = 1, num = 3, endpoint = true }]
figure_x0 = [1]
"""


TINY_SPEC = """\
# A first-order loop that certifies and simulates in about a second.
version = 1
name = "tiny first-order loop"

[plant]
A = [[-1]]
B = [[1]]
C = [[1]]

[encoder]
amplitude_ratio = 1
initial_potential = 0

[decoder]
A = [[-5]]
B = [[5]]
C = [[1]]

[controller]
type = "lti"
D = [[-1]]

[noise]
signals = ["0.01*sin(2*pi*3*t)"]

[analysis]
thresholds = [0.02, 0.2]

[simulation]
horizon = 3
window = [2, 3]
grid = [{ start = -1, stop = 1, num = 5, endpoint = true }]
figure_x0 = [1]
"""


@pytest.fixture(scope="session")
def tiny_spec(tmp_path_factory) -> Path:
    """A certified one-state loop with a [simulation] table (5 initial conditions, T = 3)."""
    path = tmp_path_factory.mktemp("tiny") / "tiny.toml"
    path.write_text(TINY_SPEC, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def failing_spec(tmp_path_factory) -> Path:
    """A one-state loop whose decoder is not Hurwitz (certify fails decoder_hurwitz)."""
    path = tmp_path_factory.mktemp("failing") / "decoder_not_hurwitz.toml"
    path.write_text(FAILING_SPEC, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def failing_cert(failing_spec):
    return certify(load_spec(failing_spec))


@pytest.fixture(scope="session")
def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("Chromium not found on PATH (.ci/run installs Debian's chromium with apt; "
                "install it with `apt-get install -y chromium` to run the browser test)")


@pytest.fixture(scope="session")
def paper_report(tmp_path_factory):
    """``spikecert report`` of the paper example on 4 of its 100 initial conditions:
    ``(path, exit code, seconds)``."""
    from spikecert.cli import main

    path = tmp_path_factory.mktemp("paper") / "paper_report.html"
    t0 = time.perf_counter()
    code = main(["report", str(PAPER), "-o", str(path), "--max-ics", "4", "--quiet"])
    return path, code, time.perf_counter() - t0
