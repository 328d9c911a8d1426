"""Sphinx configuration of the spikecert API reference (built by ``make docs``).

Offline on purpose: no intersphinx, the built-in alabaster theme, no extra packages
beyond the ``docs`` extra (sphinx, numpydoc).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

# Import the package of this checkout (not another installed copy).
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import spikecert  # noqa: E402

project = "spikecert"
author = "spikecert developers"
copyright = "spikecert developers"
release = version = spikecert.__version__

extensions = ["sphinx.ext.autodoc", "numpydoc"]

html_theme = "alabaster"
html_static_path: list[str] = []
exclude_patterns = ["_build"]
default_role = "py:obj"

# Documented members come from the explicit ``:members:`` lists in the pages; numpydoc's
# own member tables would repeat them (and document every dataclass field twice).
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
# The docstrings' type fields are prose ("array_like, shape (n, m)"), not cross-references.
numpydoc_xref_param_type = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
# Defaults as written (``tol=DEFAULT_TOLERANCES``), not the repr of the object.
autodoc_preserve_defaults = True

# Without intersphinx, types of other packages in signatures cannot be linked; they are
# named, not resolved.  Everything of spikecert's own must resolve, except the internal
# modules below, which docstrings point to for the implementation but which are not part
# of this reference (the API they serve is).
nitpick_ignore_regex = [
    ("py:.*", r"(numpy|np|control|scipy|collections\.abc|typing|pathlib|os|concurrent\.futures|contextlib)\..*"),
    ("py:.*", r"dataclasses\..*"),
    ("py:class", r"(ArrayLike|NDArray|Any|Callable|Mapping|Sequence|Iterable|Literal|Path)"),
    # internal: numeric kernels, linear algebra, the check registry and bound routes,
    # the safe-expression AST, the simulator's assembly and Zeno guard, the falsifier,
    # the lowered (numeric) loop
    ("py:.*", r"spikecert\.(linalg|expr|falsify|certify\.(kernels|limsup|registry|routes))(\..*)?"),
    ("py:.*", r"spikecert\.simulate\.(_assemble|cases)\..*"),
    ("py:.*", r"\.?(registry|routes)\..*"),
    ("py:.*", r"(spikecert\.model\.(\w+\.)?)?(LoweredLoop|_PlantOptions|absorbed_gain)(\..*)?"),
]


class ExportsDirective(SphinxDirective):
    """``.. spikecert-exports::``: the table of ``import spikecert`` names, from ``_EXPORTS``.

    Generated so that the overview cannot fall behind ``spikecert/__init__.py``; every
    name must be documented on some page (checked in :func:`_check_exports`).
    """

    has_content = False

    def run(self) -> list[nodes.Node]:
        rows = [".. list-table::", "   :header-rows: 1", "", "   * - name", "     - defined in"]
        for name, module in spikecert._EXPORTS.items():
            rows += [f"   * - :py:obj:`spikecert.{name} <{module}.{name}>`", f"     - ``{module}``"]
        container = nodes.container()
        self.state.nested_parse(StringList(rows, source="spikecert._EXPORTS"), self.content_offset, container)
        return container.children


def _check_exports(app, env) -> None:
    objects = env.get_domain("py").objects
    log = logging.getLogger("spikecert.docs")
    for name, module in spikecert._EXPORTS.items():
        if f"{module}.{name}" not in objects:
            log.warning("spikecert.%s (%s.%s) is exported but documented on no page", name, module, name)


# The docstrings write mathematics as plain text, norms included: |x_p(t)|, ||B K||.  In
# reST, |x_p(t)| is a substitution reference (an error); docstrings never use
# substitutions, so every bar outside ``inline literals`` and literal blocks is escaped.
_INLINE_LITERAL = re.compile(r"(``.+?``)")


def _escape_bars(app, what, name, obj, options, lines: list[str]) -> None:
    block_indent: int | None = None  # indent of the paragraph that opened a literal block
    for k, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if block_indent is not None:
            if not line.strip() or indent > block_indent:
                continue
            block_indent = None
        if "|" in line:
            parts = _INLINE_LITERAL.split(line)
            lines[k] = "".join(p if i % 2 else p.replace("|", "\\|") for i, p in enumerate(parts))
        if line.rstrip().endswith("::"):
            block_indent = indent


def _dataclass_factories(app, what, name, obj, options, signature, return_annotation):
    """A dataclass field with a ``default_factory`` shows as ``= <factory>``, which is not
    Python: Sphinx would print the whole signature as plain text.  Show ``= ...``."""
    if signature and "<factory>" in signature:
        return signature.replace("<factory>", "..."), return_annotation
    return None


def _resolve_by_suffix(app, env, node, contnode):
    """Resolve ``:class:`Study``` in a docstring of another module, as ``:class:`.Study```.

    The docstrings name objects as their own module imports them; the pages document
    each object once, under its public module.  An unresolved Python reference is
    looked up by its last components (Sphinx's own rule for a leading dot); several
    matches are reported by Sphinx as an ambiguity, none as a missing target.
    """
    if node.get("refdomain") != "py" or node.get("refspecific"):
        return None
    if node["reftype"] in ("meth", "attr") and "." not in node["reftarget"]:
        return None  # a bare member name means the current class's; never another class's
    node["refspecific"] = True
    found = env.get_domain("py").resolve_xref(env, node["refdoc"], app.builder, node["reftype"], node["reftarget"],
                                              node, contnode)
    if found is None:
        del node["refspecific"]
    return found


def setup(app):
    app.add_directive("spikecert-exports", ExportsDirective)
    app.connect("env-check-consistency", _check_exports)
    app.connect("autodoc-process-docstring", _escape_bars, priority=600)  # after numpydoc (500)
    app.connect("missing-reference", _resolve_by_suffix)
    app.connect("autodoc-process-signature", _dataclass_factories)
    return {"parallel_read_safe": True}
