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

Every output is written the way coreutils writes one (:func:`write_atomic`): a regular
file through a temporary file renamed into place, so a reader never sees half a file; a
symbolic link's target; a FIFO or a device directly, never replaced.  :func:`check_output`
says before any computation when a path cannot be written.  This module imports only the
standard library at import time (the CLI imports it to build its parser); numpy and
scipy are imported by the functions that need them.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import re
import stat
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import SpecError

if TYPE_CHECKING:  # pragma: no cover
    from .certify import Certificate
    from .simulate import StudyRun
    from .simulate.arc import HybridArc

__all__ = ["MAT_NAME_MAX", "certificate_to_mat", "simulation_document", "check_output", "check_output_directory",
           "make_directories", "mat_bytes", "mat_name", "save_mat", "simulation_to_mat", "to_mat", "write_atomic",
           "write_output"]

#: MATLAB's ``namelengthmax``: the longest variable or field name.
MAT_NAME_MAX = 63

_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_NOT_IDENTIFIER_CHAR = re.compile(r"[^A-Za-z0-9_]")


# --------------------------------------------------------------------------- file output


@dataclass(frozen=True)
class _Output:
    """Where an output path is written, decided once for the check and the write.

    ``path`` is the file written: the output path with every symbolic link resolved (a
    dangling link's target too).  ``in_place``: a FIFO, a device or another non-regular
    file, opened and written directly.  ``existing``: the ``os.stat`` of what is there
    (None: a new file).  ``descriptor``: the file descriptor of this process the path
    names (``/dev/stdout``), written through."""

    path: Path
    in_place: bool
    existing: os.stat_result | None
    descriptor: int | None = None


def _descriptor(path: Path) -> int | None:
    """The file descriptor of this process that ``path`` names (``/dev/stdout``,
    ``/dev/stderr``, ``/dev/fd/N``, ``/proc/self/fd/N``), or None.  Such a path is
    written through the descriptor, as the shell redirection it stands for (its offset,
    its ``O_APPEND``): opening the file it points to afresh, or replacing it, would not."""
    text = os.path.abspath(path)
    named = {"/dev/stdout": 1, "/dev/stderr": 2}
    if text in named:
        return named[text]
    match = re.fullmatch(rf"/(?:dev|proc/(?:self|{os.getpid()}))/fd/(\d+)", text)
    return int(match.group(1)) if match else None


def _refused(message: str, target: object, option: str | None, expected: str | None = None) -> SpecError:
    """The error of an output that cannot be written: named by its option and path
    (``option`` None: by its path alone)."""
    if option is None:
        return SpecError(message, path=str(target), expected=expected)
    return SpecError(message, path=option, found=str(target), expected=expected)


def _reason(exc: OSError) -> str:
    return f"cannot be written: {exc.strerror or type(exc).__name__}"


def _may(path: Path, mode: int) -> bool:
    """``os.access`` for the ids a write would use (the effective ones, where the
    platform can check them)."""
    return os.access(path, mode, effective_ids=os.access in os.supports_effective_ids)


def _output(target: str | Path, option: str | None) -> _Output:
    """How ``target`` is written (see :func:`write_atomic`), or a SpecError naming
    ``option`` when it cannot be: a directory, a socket, a path through a regular file, a
    file that is not writable, a new file in a directory that does not exist."""
    path = Path(target)
    if path.name in ("", ".", ".."):
        raise _refused("is a directory", target, option, "a file path to write")
    descriptor = _descriptor(path)
    if descriptor is not None:
        try:
            return _Output(path, in_place=True, existing=os.fstat(descriptor), descriptor=descriptor)
        except OSError as exc:  # EBADF: not open
            raise _refused(_reason(exc), target, option) from None
    try:
        existing: os.stat_result | None = os.stat(path)  # follows symbolic links
    except FileNotFoundError:
        existing = None
    except OSError as exc:  # e.g. ENOTDIR (file.txt/x), ELOOP, EACCES
        raise _refused(_reason(exc), target, option) from None
    if existing is not None:
        mode = existing.st_mode
        if stat.S_ISDIR(mode):
            raise _refused("is a directory", target, option, "a file path to write")
        if stat.S_ISSOCK(mode):
            raise _refused("is a socket", target, option, "a file, a FIFO or a device to write")
        if not _may(path, os.W_OK):
            raise _refused(f"cannot be written: {os.strerror(errno.EACCES)}", target, option)
        if not stat.S_ISREG(mode):
            return _Output(path, in_place=True, existing=existing)
    real = Path(os.path.realpath(path))
    if not real.parent.is_dir():
        link = f"is a symbolic link to {real}, " if os.path.islink(path) else "is "
        raise _refused(f"{link}in a directory that does not exist", target, option, "a file in an existing directory")
    if not _may(real.parent, os.W_OK | os.X_OK):
        raise _refused("is in a directory that is not writable", target, option, "a file in a writable directory")
    return _Output(real, in_place=False, existing=existing)


def _probe(directory: Path) -> None:
    """Raise the OSError that making a file in ``directory`` would raise, making none
    that anyone sees: an unnamed file (``O_TMPFILE``) where the file system has them,
    else the temporary file of :func:`write_atomic`, removed at once."""
    tmpfile = getattr(os, "O_TMPFILE", 0)
    if tmpfile:
        try:
            os.close(os.open(directory, os.O_WRONLY | tmpfile, 0o600))
            return
        except OSError as exc:
            if exc.errno not in (errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL):
                raise
    fd, name = tempfile.mkstemp(dir=directory, prefix=".spikecert-probe.", suffix=".tmp")
    os.close(fd)
    os.unlink(name)


def check_output(target: str | Path | None, option: str) -> None:
    """Fail early (before any computation) when ``target`` cannot be written: a
    SpecError naming ``option``, the path and the reason.

    ``None`` and ``'-'`` (stdout) are always fine.  Nothing is created or changed: an
    existing file is only looked at (``os.stat``, ``os.access``), and a new or replaced
    regular file's directory is probed for a new file (an unnamed ``O_TMPFILE``, or a
    temporary file removed at once), which catches what permission bits do not say
    (``/proc``, a read-only file system).
    """
    if target is None or str(target) == "-":
        return
    out = _output(target, option)
    if out.in_place:
        return
    try:
        _probe(out.path.parent)
    except OSError as exc:
        raise _refused(f"cannot be written: no file can be made in {out.path.parent} "
                       f"({exc.strerror or type(exc).__name__})", target, option,
                       "a directory that takes new files (the output is written to a temporary file beside it, "
                       "then renamed)") from None


def check_output_directory(target: str | Path | None, option: str) -> None:
    """Fail early when the output directory ``target`` (made, with its parents, when
    missing) cannot take new files: a SpecError naming ``option``.  Nothing is created:
    the directory, or its nearest existing ancestor, is probed as by
    :func:`check_output`."""
    if target is None:
        return
    path = Path(target)
    existing = path
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    try:
        if not existing.is_dir():  # follows a link
            if existing == path:
                raise _refused("exists and is not a directory", target, option)
            raise _refused(f"is below {existing}, which is not a directory", target, option,
                           "a directory (made when missing)")
        _probe(existing)
    except OSError as exc:
        raise _refused(f"cannot be written: no file can be made in {existing} "
                       f"({exc.strerror or type(exc).__name__})", target, option) from None


def make_directories(target: str | Path) -> None:
    """``mkdir -p target``; a SpecError naming it when that fails."""
    try:
        Path(target).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _refused(f"cannot be made: {exc.strerror or type(exc).__name__}", target, None) from None


def _new_mode() -> int:
    """The mode ``open()`` gives a new file: 0666 less the umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` the way coreutils writes an
    output file.

    * A regular file, or a new one, is written through a temporary file in its
      directory renamed into place: a reader never sees half a file, and a failed
      write leaves the old file.  A replaced file keeps its permission bits (and, where
      this process may set them, its owner and group), as ``sed -i`` does; a new file
      gets ``0666`` less the umask.  A hard link to the old file keeps the old content.
    * A symbolic link stays a link: its target is written (a dangling link's target is
      made, when its directory exists).
    * A FIFO, a character or block device (``/dev/null``, ``/dev/tty``) or another
      non-regular file is opened and written directly, never replaced (a FIFO blocks
      until a reader opens it).  A socket or a directory is refused.
    * A path naming a file descriptor of this process (``/dev/stdout``, ``/dev/fd/3``,
      ``/proc/self/fd/3``) is written through that descriptor, whatever it is open on:
      ``--json /dev/stdout >> log`` appends to ``log``.

    Raises
    ------
    SpecError
        When the file cannot be written (naming it and why); nothing is left behind.
    """
    out = _output(path, None)
    payload = data if isinstance(data, bytes) else data.encode("utf-8")
    if out.descriptor is not None:
        try:
            _write_descriptor(out.descriptor, payload)
        except OSError as exc:
            raise _refused(_reason(exc), path, None) from None
        return
    if out.in_place:
        try:
            fd = os.open(out.path, os.O_WRONLY | os.O_NOCTTY)  # no O_CREAT, no O_TRUNC
            with os.fdopen(fd, "wb") as fh:
                fh.write(payload)
        except OSError as exc:
            raise _refused(_reason(exc), path, None) from None
        return
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=out.path.parent, prefix=f".{out.path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            old = out.existing
            os.fchmod(fh.fileno(), _new_mode() if old is None else stat.S_IMODE(old.st_mode) & 0o777)
            if old is not None and (old.st_uid, old.st_gid) != (os.geteuid(), os.getegid()):
                with contextlib.suppress(OSError):  # only root (or the owner, for the group) may
                    os.fchown(fh.fileno(), old.st_uid, old.st_gid)
        os.replace(tmp, out.path)
    except OSError as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise _refused(_reason(exc), path, None) from None
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise


def _write_descriptor(fd: int, payload: bytes) -> None:
    """``payload`` written to the open file descriptor ``fd``, after what Python's
    standard streams on it hold."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError, OSError):  # a replaced or closed stream
            if stream.fileno() == fd:
                stream.flush()
    view = memoryview(payload)
    while view:
        view = view[os.write(fd, view):]


def write_output(target: str | Path, data: str | bytes) -> None:
    """:func:`write_atomic`, or to stdout for ``'-'`` (bytes to its binary buffer),
    flushed: a stdout that cannot take it (``> /dev/full``) is a SpecError too (a closed
    pipe stays a BrokenPipeError, which the CLI answers quietly)."""
    if str(target) != "-":
        write_atomic(target, data)
        return
    try:
        sys.stdout.flush()
        if isinstance(data, bytes):
            sys.stdout.buffer.write(data)
            sys.stdout.buffer.flush()
        else:
            sys.stdout.write(data)
            sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise SpecError(_reason(exc), path="standard output") from None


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
