"""The one build step pyproject.toml cannot declare: the example specs in the wheel.

The examples live once, in the repository's ``examples/`` folder, where the docs, the
tests and the benchmarks name them.  A wheel carries a copy as ``spikecert/examples``,
which ``spikecert examples DIR`` copies out (``spikecert/cli/examples.py`` reads either
place).  An editable install reads the checkout's ``examples/`` in place, so nothing is
copied for it.  Everything else about the package is in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

EXAMPLES = Path(__file__).resolve().parent / "examples"


class build_py_with_examples(build_py):
    """``build_py``, then ``examples/**/*.toml`` into the build's ``spikecert/examples``
    (emptied first: an example removed from the repository leaves no stale copy)."""

    def run(self):
        super().run()
        if self.editable_mode:
            return
        target = Path(self.build_lib, "spikecert", "examples")
        shutil.rmtree(target, ignore_errors=True)
        for source in sorted(EXAMPLES.rglob("*.toml")):
            copy = target / source.relative_to(EXAMPLES)
            self.mkpath(str(copy.parent))
            self.copy_file(str(source), str(copy))


setup(cmdclass={"build_py": build_py_with_examples})
