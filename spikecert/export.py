"""Exports: certificates and simulations as MATLAB ``.mat`` files, and atomic file output.

A ``.mat`` export mirrors the JSON document of the same object (one producer per
document: :meth:`Certificate.to_dict <spikecert.certify.Certificate.to_dict>`,
:meth:`StudyRun.to_dict <spikecert.simulate.StudyRun.to_dict>`), converted for MATLAB
(:func:`to_mat`): a dict is a struct, a list of dicts a struct array (the union of
their fields; a missing one is ``[]``), a list of numbers a double array (nested lists
an N-d array), any other list a cell array, None ``[]``, a string a char array, a
boolean a logical, and the non-finite numbers JSON writes as text (``"inf"``) are
doubles again.  1-d arrays are columns, as the MATLAB Hybrid Equations Toolbox wants
``t`` and ``j``.  Field names are made valid MATLAB identifiers (:func:`mat_name`).

:func:`simulation_to_mat` adds what JSON does not carry: the per-initial-condition
arrays of every case (``runs(k).per_ic``) and every figure run as a hybrid arc
(``figure(k).arc.t``, ``.j``, ``.x``; :func:`~spikecert.simulate.arc.hybrid_arc`).

Every file is written through a temporary file renamed into place
(:func:`write_atomic`): a reader never sees half a file.  This module imports only the
standard library at import time (the CLI imports it to build its parser); numpy and
scipy are imported by the functions that need them.
"""

from __future__ import annotations

import io
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import SpecError

if TYPE_CHECKING:  # pragma: no cover
    from .certify import Certificate
    from .simulate import StudyRun
    from .simulate.arc import HybridArc

__all__ = ["MAT_NAME_MAX", "certificate_to_mat", "simulation_document", "check_output", "mat_bytes", "mat_name",
           "save_mat", "simulation_to_mat", "to_mat", "write_atomic", "write_output"]

#: MATLAB's ``namelengthmax``: the longest variable or field name.
MAT_NAME_MAX = 63

_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_NOT_IDENTIFIER_CHAR = re.compile(r"[^A-Za-z0-9_]")


# --------------------------------------------------------------------------- atomic output


def check_output(target: str | Path | None, option: str) -> None:
    """Fail early (before any computation) when ``target`` cannot be written as a file.

    ``None`` and ``'-'`` (stdout) are always fine.
    """
    if target is None or str(target) == "-":
        return
    path = Path(target)
    directory = path.parent if str(path.parent) else Path(".")
    if path.is_dir() or path.name in ("", ".", ".."):
        raise SpecError("is a directory", path=option, found=str(target), expected="a file path to write")
    if not directory.is_dir():
        raise SpecError("is in a directory that does not exist", path=option, found=str(target),
                        expected="a file in an existing directory")
    if not os.access(directory, os.W_OK):
        raise SpecError("is in a directory that is not writable", path=option, found=str(target),
                        expected="a file in a writable directory")


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` via a temporary file and
    rename: never half-written.

    Raises
    ------
    SpecError
        When the file cannot be written (naming it and why); nothing is left behind.
    """
    check_output(path, str(path))
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        if isinstance(data, bytes):
            with os.fdopen(fd, "wb") as fb:
                fb.write(data)
        else:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise SpecError(f"cannot be written: {exc.strerror}", path=str(path)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_output(target: str | Path, data: str | bytes) -> None:
    """:func:`write_atomic`, or to stdout for ``'-'`` (bytes to its binary buffer)."""
    if str(target) != "-":
        write_atomic(target, data)
    elif isinstance(data, bytes):
        sys.stdout.flush()
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
    else:
        sys.stdout.write(data)


# --------------------------------------------------------------------------- conversion


def mat_name(key: object, taken: set[str] | None = None) -> str:
    """``key`` as a valid MATLAB identifier: a letter first, then letters, digits and
    ``_`` (any other character becomes ``_``; ``x`` is put in front of a name that does
    not start with a letter), at most :data:`MAT_NAME_MAX` characters, and not in
    ``taken`` (a suffix ``_2``, ``_3``, ... when it would be).  ``taken`` is updated."""
    name = _NOT_IDENTIFIER_CHAR.sub("_", str(key))
    if not _IDENTIFIER.match(name):
        name = "x" + name
    name = name[:MAT_NAME_MAX]
    if taken is not None:
        base, k = name, 2
        while name in taken:
            suffix = f"_{k}"
            name = base[: MAT_NAME_MAX - len(suffix)] + suffix
            k += 1
        taken.add(name)
    return name


def _empty():
    import numpy as np

    return np.zeros((0, 0))


def _struct(mapping: dict) -> dict:
    taken: set[str] = set()
    return {mat_name(k, taken): to_mat(v) for k, v in mapping.items()}


def _struct_array(items: list[dict]):
    """A 1 x K struct array with the union of the items' fields ([] where one lacks it)."""
    import numpy as np

    keys: list[object] = []
    for item in items:
        keys.extend(k for k in item if k not in keys)
    taken: set[str] = set()
    names = [mat_name(k, taken) for k in keys]
    arr = np.empty((1, len(items)), dtype=[(name, object) for name in names])
    for i, item in enumerate(items):
        arr[0, i] = tuple(to_mat(item[k]) if k in item else _empty() for k in keys)
    return arr


def _cell(values: list):
    import numpy as np

    arr = np.empty(len(values), dtype=object)
    for i, v in enumerate(values):
        arr[i] = v
    return arr


def _is_number(v: object) -> bool:
    import numpy as np

    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _sequence(values: list):
    import numpy as np

    if not values:
        return _empty()
    if all(isinstance(v, dict) for v in values) and not any(set(v) == {"re", "im"} for v in values):
        return _struct_array(values)
    converted = [to_mat(v) for v in values]
    if all(isinstance(v, (bool, np.bool_)) for v in converted):
        return np.array(converted, dtype=bool)
    if all(_is_number(v) or isinstance(v, complex) for v in converted):
        return np.array(converted, dtype=complex if any(isinstance(v, complex) for v in converted) else float)
    if all(isinstance(v, np.ndarray) and v.dtype.kind in "fc" and v.size for v in converted) and \
            len({v.shape for v in converted}) == 1:
        return np.stack(converted)  # a nested list of numbers: an N-d array
    return _cell(converted)


def to_mat(value: Any) -> Any:
    """A document value (as ``spikecert.certify.result.jsonable`` gives, or with
    numpy arrays in it) in the form :func:`scipy.io.savemat` writes as MATLAB data: see
    the module docstring for the rules."""
    import numpy as np

    from .certify.result import NON_FINITE_TEXT

    if value is None:
        return _empty()
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    if isinstance(value, str):
        return float(value) if value in NON_FINITE_TEXT else value
    if _is_number(value):
        return float(value)
    if isinstance(value, (complex, np.complexfloating)):
        return complex(value)
    if isinstance(value, dict):
        if set(value) == {"re", "im"} and all(_is_number(to_mat(v)) for v in value.values()):
            return complex(to_mat(value["re"]), to_mat(value["im"]))  # jsonable's complex number
        return _struct(value)
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "b":
            return np.array(value, dtype=bool)
        if value.dtype.kind in "iuf":
            return np.array(value, dtype=float)
        if value.dtype.kind == "c":
            return np.array(value, dtype=complex)
        return _sequence(value.tolist())
    if isinstance(value, (list, tuple)):
        return _sequence(list(value))
    raise TypeError(f"cannot write a {type(value).__name__} to a .mat file: {value!r}")


def mat_bytes(variables: dict[str, Any]) -> bytes:
    """A MATLAB 5 ``.mat`` file holding ``variables`` (name -> document value, converted
    by :func:`to_mat`), as bytes."""
    from scipy.io import savemat

    taken: set[str] = set()
    data = {mat_name(k, taken): to_mat(v) for k, v in variables.items()}
    buf = io.BytesIO()
    savemat(buf, data, oned_as="column", long_field_names=True, do_compression=True)
    return buf.getvalue()


def save_mat(path: str | Path, variables: dict[str, Any]) -> None:
    """Write ``variables`` to the ``.mat`` file ``path`` (atomically; ``'-'`` = stdout)."""
    write_output(path, mat_bytes(variables))


# --------------------------------------------------------------------------- documents


def certificate_to_mat(cert: Certificate, path: str | Path) -> None:
    """Write the certificate to ``path`` as the MATLAB struct ``certificate``: its JSON
    document (:meth:`~spikecert.certify.Certificate.to_dict`) with ``checks`` and
    ``bounds`` as struct arrays (``certificate.checks(k).id``, ``.status``, ``.margin``,
    ``.detail``, ...) and inf margins and bounds as doubles."""
    save_mat(path, {"certificate": cert.to_dict()})


def _arc_struct(arc: HybridArc) -> dict:
    import numpy as np

    return dict(t=arc.t, j=arc.j.astype(float), x=arc.x, names=list(arc.names),
                blocks={name: np.arange(sl.start + 1, sl.stop + 1, dtype=float) for name, sl in arc.blocks.items()})


def simulation_document(run: StudyRun) -> dict:
    """The simulation's JSON document (:meth:`~spikecert.simulate.StudyRun.to_dict`)
    with, per case, ``per_ic`` (the per-initial-condition arrays of its batch) and, per
    figure run, ``arc`` (its hybrid arc: ``t`` and ``j`` N x 1, ``x`` N x n, ``names``
    of the columns of ``x``, ``blocks`` the 1-based columns of x_p, x_g, x_f, x_c)."""
    from .simulate.arc import hybrid_arc

    if any(tr.states is None for _case, tr in run.figure):
        raise SpecError("has figure runs without their hybrid arcs", path="run.figure",
                        expected="a study run with run_study(..., record_arcs=True)")
    doc = run.to_dict()
    for entry, summary in zip(doc["runs"], run.runs):
        b = summary.batch
        entry["per_ic"] = dict(
            x_p0=b.x_p0, spike_counts=b.spike_counts, spike_rates=b.spike_rates, window_max_norms=b.window_max_norms,
            min_interspike=b.min_interspike, final_states=b.final_states, t_end=b.t_end, completed=b.completed,
            x0_norms=b.x0_norms, envelope_margins=b.envelope_margins, envelope_t_worst=b.envelope_t_worst,
            envelope_violated=b.envelope_violated)
    for entry, (_case, trajectory) in zip(doc["figure"], run.figure):
        entry["arc"] = _arc_struct(hybrid_arc(trajectory))
    return doc


def simulation_to_mat(run: StudyRun, path: str | Path) -> None:
    """Write the simulation to ``path``: the struct ``simulation``
    (:func:`simulation_document`) and the struct ``certificate`` it was validated
    against (:func:`certificate_to_mat`).  In MATLAB, with the Hybrid Equations
    Toolbox: ``a = simulation.figure(2).arc; plotHarc(a.t, a.j, a.x(:, a.blocks.x_p))``."""
    save_mat(path, {"simulation": simulation_document(run), "certificate": run.certificate.to_dict()})
