"""spikecert.export: MATLAB .mat files of certificates and simulations (read back with
scipy.io.loadmat), MATLAB names, the conversion rules, output files (atomic for regular
files; FIFOs, devices and symbolic links' targets written in place; unwritable paths
refused early)."""

from __future__ import annotations

import math
import os
import socket
import stat
from pathlib import Path

import numpy as np
import pytest
from memo import certified
from scipy.io import loadmat

from spikecert.errors import SpecError
from spikecert.export import (
    MAT_NAME_MAX,
    certificate_to_mat,
    check_output,
    check_output_directory,
    mat_name,
    save_mat,
    simulation_to_mat,
    to_mat,
    write_atomic,
    write_output,
)
from spikecert.simulate import run_study
from spikecert.simulate.arc import hybrid_arc
from spikecert.spec import load_spec

CART = Path(__file__).resolve().parent.parent / "examples" / "cart_pendulum.toml"


def _load(path: Path) -> dict:
    return loadmat(path, simplify_cells=True)


def _empty(value) -> bool:
    return isinstance(value, np.ndarray) and value.size == 0


@pytest.fixture(scope="module")
def cart():
    study = load_spec(CART)
    cert = certified(study)
    return study, cert, run_study(study, cert, max_ics=3, horizon=0.5, workers=1, record_arcs=True)


# --------------------------------------------------------------------------- names and conversion


@pytest.mark.parametrize("key, name", [
    ("iss_lmi", "iss_lmi"), ("zeno.dwell_time", "zeno_dwell_time"), ("2nd", "x2nd"), ("_private", "x_private"),
    ("a b-c", "a_b_c"), ("", "x"),
])
def test_names_are_valid_matlab_identifiers(key, name):
    assert mat_name(key) == name


def test_long_and_colliding_names_stay_distinct_and_short():
    taken: set[str] = set()
    names = [mat_name(k, taken) for k in ("a.b", "a_b", "a-b", "y" * 80, "y" * 81)]
    assert names[:3] == ["a_b", "a_b_2", "a_b_3"]
    assert len(set(names)) == 5 and all(len(n) <= MAT_NAME_MAX for n in names)


def test_conversion_rules():
    assert _empty(to_mat(None))
    assert to_mat("inf") == math.inf and to_mat("-inf") == -math.inf and math.isnan(to_mat("nan"))
    assert to_mat("pass") == "pass" and to_mat(3) == 3.0 and to_mat(True) is np.True_
    assert to_mat({"re": 1.0, "im": -2.0}) == complex(1.0, -2.0)
    np.testing.assert_array_equal(to_mat([[1, "inf"], [2, 3]]), [[1.0, math.inf], [2.0, 3.0]])
    ragged = to_mat([[1.0], [1.0, 2.0]])
    assert ragged.dtype == object and ragged.shape == (2,)
    structs = to_mat([{"id": "a", "margin": 1.0}, {"id": "b", "x.y": None}])
    assert structs.shape == (1, 2) and structs.dtype.names == ("id", "margin", "x_y")
    assert _empty(structs[0, 1]["margin"]) and _empty(structs[0, 0]["x_y"])
    with pytest.raises(TypeError, match="cannot write a object"):
        to_mat(object())


# --------------------------------------------------------------------------- certificate


def test_certificate_round_trip(cart, tmp_path):
    _study, cert, _run = cart
    path = tmp_path / "cert.mat"
    certificate_to_mat(cert, path)
    c = _load(path)["certificate"]
    assert c["format"] == "spikecert.certificate" and c["name"] == cert.name
    assert c["verdict"] == cert.verdict and bool(c["certified"]) is cert.certified
    checks = c["checks"]
    assert [k["id"] for k in checks] == [k.id for k in cert.checks]
    assert [k["status"] for k in checks] == [k.status for k in cert.checks]
    for mat, check in zip(checks, cert.checks):
        assert mat["detail"] == check.detail
        if check.margin is None:
            assert _empty(mat["margin"])
        else:
            assert mat["margin"] == check.margin  # inf stays inf
    assert len(c["bounds"]) == len(cert.bounds)
    for mat, bound in zip(c["bounds"], cert.bounds):
        assert mat["case"] == bound.label
        assert mat["ultimate_bound_xp"] == bound.ultimate_bound_xp
        assert (mat["envelope"]["c"], mat["envelope"]["sigma"], mat["envelope"]["b"]) == bound.envelope.as_tuple()
        if bound.dwell_time_from_t0 is not None:
            np.testing.assert_array_equal(mat["dwell_time_from_t0"], bound.dwell_time_from_t0)
    assert _empty(c["bounds"][0]["min_interspike_time"])  # the baseline's None


def test_an_infinite_margin_is_an_infinite_double(cart, tmp_path):
    _study, cert, _run = cart
    checks = list(cert.checks)
    checks[0] = type(checks[0])(**{**checks[0].__dict__, "margin": math.inf})
    certificate_to_mat(type(cert)(**{**cert.__dict__, "checks": tuple(checks)}), tmp_path / "c.mat")
    margin = loadmat(tmp_path / "c.mat")["certificate"]["checks"][0, 0]["margin"][0, 0]
    assert margin.dtype == np.float64 and margin[0, 0] == math.inf


# --------------------------------------------------------------------------- simulation


def test_simulation_round_trip(cart, tmp_path):
    _study, cert, run = cart
    path = tmp_path / "sim.mat"
    simulation_to_mat(run, path)
    data = _load(path)
    s = data["simulation"]
    assert s["format"] == "spikecert.simulation" and s["validation"]["status"] == run.status
    assert data["certificate"]["verdict"] == cert.verdict
    assert len(s["runs"]) == len(run.runs)
    for mat, summary in zip(s["runs"], run.runs):
        b = summary.batch
        per_ic = mat["per_ic"]
        assert mat["case"] == summary.label
        np.testing.assert_array_equal(per_ic["x_p0"], b.x_p0)
        np.testing.assert_array_equal(per_ic["spike_counts"], b.spike_counts)
        np.testing.assert_array_equal(per_ic["window_max_norms"], b.window_max_norms)
        np.testing.assert_array_equal(per_ic["min_interspike"], b.min_interspike)
        np.testing.assert_array_equal(per_ic["final_states"], b.final_states)
        np.testing.assert_array_equal(per_ic["envelope_margins"], b.envelope_margins)
        assert mat["mean_window_max_norm"] == b.mean_window_max_norm


def test_a_run_without_arcs_is_refused(cart, tmp_path):
    study, cert, _run = cart
    run = run_study(study, cert, max_ics=1, horizon=0.1, workers=1, continuous=False)
    with pytest.raises(SpecError, match="record_arcs=True"):
        simulation_to_mat(run, tmp_path / "s.mat")
    assert not list(tmp_path.iterdir())


def test_figure_runs_are_hybrid_arcs(cart, tmp_path):
    _study, _cert, run = cart
    path = tmp_path / "sim.mat"
    simulation_to_mat(run, path)
    raw = loadmat(path)["simulation"]["figure"][0, 0]
    figures = _load(path)["simulation"]["figure"]
    assert len(figures) == len(run.figure)
    jumps = 0
    for k, (mat, (case, tr)) in enumerate(zip(figures, run.figure)):
        arc = hybrid_arc(tr)
        assert mat["case"] == case.label
        t, j = raw[0, k]["arc"][0, 0]["t"], raw[0, k]["arc"][0, 0]["j"]
        assert t.shape == j.shape == (arc.t.size, 1)  # columns, as HyEQ's t and j
        np.testing.assert_array_equal(mat["arc"]["t"], arc.t)
        np.testing.assert_array_equal(mat["arc"]["j"], arc.j)
        np.testing.assert_array_equal(mat["arc"]["x"], arc.x)
        assert list(mat["arc"]["names"]) == list(arc.names)
        np.testing.assert_array_equal(mat["arc"]["x"][:, mat["arc"]["blocks"]["x_p"].astype(int) - 1], arc.block("x_p"))
        jumps += arc.n_jumps
    assert jumps > 0  # the spiking figure runs jump: the arcs are not vacuous


# --------------------------------------------------------------------------- output


def test_write_atomic_writes_bytes_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "out.bin"
    write_atomic(path, b"\x00\x01binary")
    write_atomic(tmp_path / "out.txt", "text")
    assert path.read_bytes() == b"\x00\x01binary" and (tmp_path / "out.txt").read_text() == "text"
    assert sorted(os.listdir(tmp_path)) == ["out.bin", "out.txt"]


def test_a_failed_export_leaves_the_old_file(tmp_path):
    path = tmp_path / "x.mat"
    save_mat(path, {"a": [1.0, 2.0]})
    before = path.read_bytes()
    with pytest.raises(TypeError):
        save_mat(path, {"a": object()})
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["x.mat"]
    with pytest.raises(SpecError, match="does not exist"):
        save_mat(tmp_path / "missing" / "x.mat", {"a": 1.0})


def test_dash_writes_the_bytes_to_stdout(capsysbinary):
    write_output("-", b"MATLAB 5.0")
    assert capsysbinary.readouterr().out == b"MATLAB 5.0"


# --------------------------------------------------------------------------- special files (issue 24.1)


def test_a_fifo_is_written_in_place_and_stays_a_fifo(tmp_path, fifo_reader):
    reader = fifo_reader(tmp_path / "out.fifo")
    check_output(reader.path, "--json")  # looks, never opens it (that would block, or be read as the document)
    write_atomic(reader.path, "document\n")
    assert reader.result() == b"document\n"
    assert stat.S_ISFIFO(os.lstat(reader.path).st_mode)
    assert os.listdir(tmp_path) == ["out.fifo"]


def test_a_character_device_is_written_in_place(char_device):
    null = char_device("null")
    before = os.lstat(null)
    check_output(null, "--json")
    write_atomic(null, b"discarded")
    after = os.lstat(null)
    assert stat.S_ISCHR(after.st_mode) and (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)


def test_a_device_that_refuses_the_write_is_a_spec_error_naming_it(char_device):
    full = char_device("full")
    with pytest.raises(SpecError, match=rf"^{full}: cannot be written: No space left on device$"):
        write_atomic(full, "x" * 100_000)
    assert stat.S_ISCHR(os.lstat(full).st_mode)


@pytest.mark.parametrize("name", ["/dev/fd/{fd}", "/proc/self/fd/{fd}"])
def test_a_path_naming_a_file_descriptor_is_written_through_it(name):
    if not Path(name.format(fd=0)).exists():
        pytest.skip(f"no {name.format(fd='N')} here")
    read, write = os.pipe()
    try:
        check_output(name.format(fd=write), "--json")
        write_atomic(name.format(fd=write), "through the descriptor")
        assert os.read(read, 100) == b"through the descriptor"
    finally:
        os.close(read)
        os.close(write)
    with pytest.raises(SpecError, match=r"^--json: cannot be written: Bad file descriptor"):
        check_output(name.format(fd=write), "--json")


def test_a_symbolic_link_stays_a_link_and_its_target_is_written(tmp_path):
    target = tmp_path / "real" / "cert.json"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_atomic(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new" and os.listdir(target.parent) == ["cert.json"]


def test_a_dangling_link_makes_its_target_only_in_an_existing_directory(short_tmp_path):
    link = short_tmp_path / "link.json"
    link.symlink_to("made.json")
    write_atomic(link, "x")
    assert link.is_symlink() and (short_tmp_path / "made.json").read_text() == "x"
    bad = short_tmp_path / "bad.json"
    bad.symlink_to(short_tmp_path / "missing" / "t.json")
    message = r"is a symbolic link to .*missing/t\.json, in a directory that does not exist"
    with pytest.raises(SpecError, match=rf"^--json: {message} \(found '{bad}'\)"):
        check_output(bad, "--json")
    with pytest.raises(SpecError, match=rf"^{bad}: {message}"):
        write_atomic(bad, "x")
    assert bad.is_symlink() and not (short_tmp_path / "missing").exists()


def test_a_replaced_file_keeps_its_mode_and_a_new_one_gets_the_umask(tmp_path):
    path = tmp_path / "c.json"
    path.write_text("old")
    path.chmod(0o640)
    write_atomic(path, "new")
    assert path.read_text() == "new" and stat.S_IMODE(path.stat().st_mode) == 0o640
    umask = os.umask(0o077)
    try:
        write_atomic(tmp_path / "fresh.json", "x")
    finally:
        os.umask(umask)
    assert stat.S_IMODE((tmp_path / "fresh.json").stat().st_mode) == 0o600


@pytest.mark.skipif(os.geteuid() != 0, reason="only root may give a new file to another owner")
def test_root_replacing_another_users_file_keeps_its_owner_and_mode(tmp_path):
    path = tmp_path / "theirs.json"
    path.write_text("old")
    os.chown(path, 65534, 65534)
    path.chmod(0o664)
    write_atomic(path, "new")
    st = path.stat()
    assert path.read_text() == "new" and (st.st_uid, st.st_gid, stat.S_IMODE(st.st_mode)) == (65534, 65534, 0o664)


def test_a_socket_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a short path: a socket's name is at most ~100 bytes
    with socket.socket(socket.AF_UNIX) as server:
        server.bind("s.sock")
        with pytest.raises(SpecError, match=r"^--json: is a socket \(found 's\.sock'\)"):
            check_output("s.sock", "--json")
        with pytest.raises(SpecError, match=r"^s\.sock: is a socket"):
            write_atomic("s.sock", "x")
        assert stat.S_ISSOCK(os.lstat("s.sock").st_mode)


# --------------------------------------------------------------------------- unwritable paths (issue 24.2)


@pytest.mark.parametrize("target, message", [
    ("/proc/version", r"cannot be written: no file can be made in /proc \(No such file or directory\)"),
    ("/proc/new.json", r"cannot be written: no file can be made in /proc"),
    ("{tmp}/file.txt/x.json", r"cannot be written: Not a directory"),
    ("{tmp}", r"is a directory"),
    ("{tmp}/missing/x.json", r"is in a directory that does not exist"),
])
def test_an_unwritable_output_is_refused_naming_the_option_and_the_reason(short_tmp_path, target, message):
    if target.startswith("/proc") and not Path("/proc/version").is_file():
        pytest.skip("no /proc (not Linux)")
    (short_tmp_path / "file.txt").write_text("a file, not a directory")
    target = target.replace("{tmp}", str(short_tmp_path))
    with pytest.raises(SpecError, match=rf"^--json: {message}.* \(found '{target}'\)"):
        check_output(target, "--json")
    with pytest.raises(SpecError, match=rf"^{target}: "):
        write_atomic(target, "x")
    assert sorted(os.listdir(short_tmp_path)) == ["file.txt"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a 0500 directory and a 0400 file (the /proc cases "
                                              "stand for an unwritable place)")
def test_a_read_only_directory_or_file_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "old.json").write_text("kept")
    (ro / "old.json").chmod(0o400)
    ro.chmod(0o500)
    try:
        with pytest.raises(SpecError, match=r"^--json: is in a directory that is not writable"):
            check_output(ro / "new.json", "--json")
        with pytest.raises(SpecError, match=r"^--json: cannot be written: Permission denied"):
            check_output(ro / "old.json", "--json")
        with pytest.raises(SpecError, match=r"^--write-baseline: cannot be written: no file can be made in"):
            check_output_directory(ro / "baseline", "--write-baseline")
    finally:
        ro.chmod(0o700)
    assert (ro / "old.json").read_text() == "kept"


def test_check_output_creates_and_changes_nothing(tmp_path):
    old = tmp_path / "old.json"
    old.write_text("kept")
    before = old.stat()
    for target in (tmp_path / "new.json", old, tmp_path / "sub" / "dir"):
        (check_output_directory if target.name == "dir" else check_output)(target, "--json")
    assert sorted(os.listdir(tmp_path)) == ["old.json"] and old.read_text() == "kept"
    assert old.stat().st_mtime_ns == before.st_mtime_ns


@pytest.mark.parametrize("target, message", [
    ("{tmp}/file.txt", r"exists and is not a directory"),
    ("{tmp}/file.txt/sub", r"is below .*file\.txt, which is not a directory"),
    ("/proc/baseline", r"cannot be written: no file can be made in /proc"),
])
def test_an_output_directory_that_cannot_be_made_is_refused(tmp_path, target, message):
    if target.startswith("/proc") and not Path("/proc/version").is_file():
        pytest.skip("no /proc (not Linux)")
    (tmp_path / "file.txt").write_text("a file")
    with pytest.raises(SpecError, match=rf"^--write-baseline: {message}"):
        check_output_directory(target.replace("{tmp}", str(tmp_path)), "--write-baseline")
