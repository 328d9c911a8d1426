"""Where the compiled kernels cache and whether the cache is warm (spikecert/_jit.py, issue 13)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import pytest
from numba.core import config as numba_config

import spikecert._jit as jit
import spikecert.simulate.simulator as simulator
from spikecert._jit import DEFAULT_COMPILE_SECONDS, cache_dir, compile_estimate, is_warm, njit, record_warm

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def user_cache(tmp_path, monkeypatch):
    """A fresh $XDG_CACHE_HOME, no NUMBA_CACHE_DIR: the kernels' cache is tmp/spikecert/numba."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(numba_config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    return tmp_path / "spikecert" / "numba"


def test_the_cache_is_in_the_user_cache_directory(user_cache, monkeypatch, tmp_path):
    assert cache_dir() == user_cache
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/dir")  # not absolute: ignored, as XDG says
    assert cache_dir() == Path.home() / ".cache" / "spikecert" / "numba"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_dir() == Path.home() / ".cache" / "spikecert" / "numba"


def test_a_numba_cache_dir_set_by_the_user_wins(user_cache, monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setattr(numba_config, "CACHE_DIR", str(tmp_path / "from-config-file"))
    assert cache_dir() == tmp_path / "from-config-file"


def _twice(x):
    return 2 * x


def test_njit_caches_there_and_leaves_numba_config_alone(user_cache):
    """numba picks the cache directory when the function is decorated: the kernels' is
    the user cache directory, and numba's setting is restored afterwards (the user's own
    functions keep numba's default)."""
    disp = njit(cache=True)(_twice)
    assert numba_config.CACHE_DIR == ""
    assert Path(disp._cache._cache_path).is_relative_to(user_cache)  # numba's locator, private
    assert disp(3) == 6
    assert list(user_cache.rglob("*.nbi"))  # the index numba wrote
    plain = numba.njit(cache=True)(_twice)
    assert not Path(plain._cache._cache_path).is_relative_to(user_cache)


def test_the_kernels_are_decorated_through_njit():
    """Every cache=True function of the package goes through spikecert._jit.njit."""
    for path in (ROOT / "spikecert").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        if path.name != "_jit.py" and "cache=True" in text:
            assert "from .._jit import njit" in text or "from ._jit import njit" in text, path
            assert "numba.njit(" not in text and "from numba import njit" not in text, path


def test_the_warm_marker(user_cache, tmp_path):
    assert not is_warm()
    assert compile_estimate() == (DEFAULT_COMPILE_SECONDS, False)
    record_warm(12.5, compiled=True)
    assert is_warm() and compile_estimate() == (12.5, True)
    record_warm(0.2, compiled=False)  # a load from the cache is no compile-time estimate
    assert compile_estimate() == (12.5, True)
    payload = json.loads(jit.marker_path().read_text())
    assert payload["numba"] == numba.__version__


def test_the_marker_is_per_kernel_version(user_cache, monkeypatch):
    record_warm(9.0, compiled=True)
    key = jit.kernels_key()
    monkeypatch.setattr(jit.importlib.metadata, "version", lambda name: "0.0.1")  # another numba
    assert jit.kernels_key() != key and not is_warm()
    assert compile_estimate() == (9.0, True)  # the estimate of the last compile still holds


def test_an_unwritable_cache_directory_is_not_an_error(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker / "below-a-file"))
    record_warm(1.0, compiled=True)
    assert not is_warm()


def test_warmup_writes_the_marker(user_cache, monkeypatch):
    calls = []

    def simulate_one(*args, **kwargs):  # a stand-in that takes measurable time (a 0-s warmup
        calls.append(kwargs)            # records 0, which compile_estimate rightly ignores)
        time.sleep(0.01)

    monkeypatch.setattr(simulator, "simulate_one", simulate_one)
    seconds = simulator.warmup()
    assert len(calls) == 2 and is_warm()
    assert compile_estimate() == (pytest.approx(round(seconds, 3)), True)


@pytest.mark.skipif(sys.platform == "win32", reason="chmod")
def test_the_user_cache_is_used_by_a_fresh_interpreter(tmp_path):
    """The decoration-time setting in a fresh process (numba imported by the kernels'
    module itself): the interpreter's cache is in $XDG_CACHE_HOME/spikecert/numba."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    code = ("from spikecert.expr.interpreter import _execute\n"
            "print(_execute._cache._cache_path)\n")
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert Path(res.stdout.strip()).is_relative_to(tmp_path / "cache" / "spikecert" / "numba")


_FIRST_CLASS = '''
import sys
import numba
from spikecert.simulate._kernels import KernelFunction

@numba.njit(cache=True)
def twice(x):
    return 2.0 * x

@numba.njit(cache=True)
def apply(fn, x):
    return fn(x) + 1.0

arg = KernelFunction(twice) if sys.argv[1] == "wrapped" else twice
assert apply(arg, 3.0) == 7.0
print(sum(apply.stats.cache_hits.values()), sum(apply.stats.cache_misses.values()))
'''


@pytest.mark.slow  # four fresh interpreters importing numba and the kernels: 15-30 s on 2 loaded cores
def test_a_kernel_taking_a_kernel_function_loads_from_the_cache_in_a_second_process(tmp_path):
    """The encoder's pair is a function argument of the kernel (issue 25): wrapped in a
    KernelFunction, the kernel's specialization for it is cached by the first process and
    loaded by the next, not compiled again (a bare dispatcher argument misses every time:
    numba names and compares its type by the function's address)."""
    (tmp_path / "first_class.py").write_text(_FIRST_CLASS, encoding="utf-8")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]))

    def run(kind: str) -> tuple[int, int]:
        res = subprocess.run([sys.executable, str(tmp_path / "first_class.py"), kind], env=env, cwd=tmp_path,
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
        hits, misses = res.stdout.split()
        return int(hits), int(misses)

    assert run("wrapped") == (0, 1)  # compiled, and saved
    assert run("wrapped") == (1, 0)  # loaded
    assert run("bare") == (0, 1)
    assert run("bare") == (0, 1)  # compiled again: what the wrapper avoids


def test_the_kernel_function_type_is_named_by_what_the_function_is():
    from spikecert.simulate import _kernels as K

    a, b = K.KernelFunction(K._fire), K.KernelFunction(K._fire)
    assert a._numba_type_ == b._numba_type_ and hash(a._numba_type_) == hash(b._numba_type_)
    assert "0x" not in a._numba_type_.name and "spikecert.simulate._kernels._fire" in a._numba_type_.name
    assert K.KernelFunction(K._scan_channel)._numba_type_ != a._numba_type_
    assert simulator.KERNEL_ENCODERS[0] is K.IAF_PAIR
