"""Shared fixtures: example paths, the loaded reference study, a CLI runner, and a
builder for small closed loops from the Python API; and the suite's machinery: its tiers
(tests/tiers.py), the hypothesis profiles, the certificate memo (tests/memo.py) and the
kernels compiled before pytest-xdist starts its workers (CONTRIBUTING.md, "Test tiers")."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings
from memo import MEMO_ENV
from specfiles import single_loop
from tiers import TIERS, WARM_AT_START, everything, examples, skip_outside_the_tier

# --------------------------------------------------------------------------- the suite's machinery

# The fast tier's hypothesis profile runs fewer examples than hypothesis's default (100);
# tests with their own ``@settings(max_examples=N)`` ask :func:`tiers.examples` for N.
settings.register_profile("all")
settings.register_profile("fast", max_examples=examples(100))
settings.load_profile("all" if everything() else "fast")

_MEMO = pytest.StashKey[str]()
_WARMUP = pytest.StashKey[str]()


def _is_worker(config: pytest.Config) -> bool:
    return hasattr(config, "workerinput")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--audit", action="store_true",
                     help="print what the run covered: checks passing and failing, bound methods, link "
                          "configurations, exit codes, outputs (tests/audit.py)")


def pytest_configure(config: pytest.Config) -> None:
    if config.getoption("audit"):
        import audit

        config.pluginmanager.register(audit, "spikecert-audit")
    for name, text in TIERS.items():
        config.addinivalue_line("markers", f"{name}: {text} (outside the fast tier; see tests/tiers.py)")
    if not config.pluginmanager.has_plugin("pytester"):  # tests/test_tiers.py, tests/ci (see its conftest)
        config.pluginmanager.import_plugin("pytester")
    if _is_worker(config):
        from spikecert._jit import is_warm

        config.stash[WARM_AT_START] = is_warm()
        return
    # The controller (or the only process): the session's certificate memo, inherited by
    # the xdist workers it starts after this hook.
    config.stash[_MEMO] = os.environ[MEMO_ENV] = tempfile.mkdtemp(prefix="spikecert-test-memo-")
    if getattr(config.option, "numprocesses", None) and not config.option.collectonly:
        # Compile the numba kernels once, here, before the workers start: they load them
        # from the on-disk cache instead of compiling them twice at once on 2 cores.
        t0 = time.perf_counter()
        _compile_kernels()
        config.stash[_WARMUP] = f"; kernels ready in {time.perf_counter() - t0:.1f} s before the workers started"


def _compile_kernels() -> None:
    """:func:`spikecert.simulate.warmup`, and beside it, in a second process on the other
    core, the kernel variant it leaves out (:func:`_compile_interpreter_variant`): the two
    are independent specializations, compiled at once instead of one after the other (each
    about 30 s cold on the idle 2-core machine).  The second process writes the numba cache
    the workers load; when it fails, the variant is compiled here."""
    import subprocess
    import sys

    from spikecert.simulate import warmup

    here = str(Path(__file__).resolve().parent)
    other = subprocess.Popen([sys.executable, "-c", "import conftest; conftest._compile_interpreter_variant()"],
                             cwd=here, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                                 [here, *filter(None, [os.environ.get("PYTHONPATH")])])},
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        warmup()
    finally:
        _, err = other.communicate()
    if other.returncode != 0:
        sys.stderr.write(f"spikecert tests: the second compile process failed ({err.decode()[-500:]}); "
                         "compiling its kernel variant here\n")
        _compile_interpreter_variant()


def _compile_interpreter_variant() -> None:
    """The kernel variant :func:`spikecert.simulate.warmup` leaves out: the encoder's
    expression interpreter, for a noise formula that is no sum of sinusoids (the falsify
    witnesses drive loops with such signals).  It is the longest to compile (132 s on the
    loaded 2-core machine, cold; in a worker, under a fixture, before this)."""
    from spikecert.expr import parse_expr
    from spikecert.model import ClosedLoop, Decoder, Encoder, LTIController, Plant, Signal
    from spikecert.simulate import simulate_one

    loop = ClosedLoop(
        plant=Plant(A=[[-1.0]], B=[[1.0]], C=[[1.0]], y0=[1.0]), encoder=Encoder(thresholds=[[0.5, 0.5]]),
        decoder=Decoder(A=[[-1.0]], B=[[1.0]], C=[[1.0]]),
        controller=LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)), D=[[-0.1]]),
        noise=Signal(expressions=(parse_expr("0.1*t/(1 + t)"),), bounds=(None,)), disturbance=Signal.zero(0))
    simulate_one(loop, [0.0], horizon=0.5, window=(0.0, 0.5), n_record=2)


def pytest_unconfigure(config: pytest.Config) -> None:
    memo = config.stash.get(_MEMO, None)
    if memo is not None:
        shutil.rmtree(memo, ignore_errors=True)
        os.environ.pop(MEMO_ENV, None)


def pytest_terminal_summary(terminalreporter, config: pytest.Config) -> None:
    if _is_worker(config):
        return
    tier = "the whole suite" if everything() else "the fast tier (SPIKECERT_TEST_ALL=1 runs everything)"
    terminalreporter.write_line(f"spikecert: {tier}, hypothesis profile {settings.get_current_profile_name()!r}"
                                + config.stash.get(_WARMUP, ""))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    skip_outside_the_tier(items)


# Each test's CPU seconds, in the JUnit XML (--junitxml) as its property cpu_s: on the shared
# machine the wall durations (--durations) measure the load as much as the test.
_CPU_AT_SETUP = pytest.StashKey[float]()


def _cpu_seconds() -> float:
    """CPU time of this process and of its children that ended (a pool's, a subprocess's)."""
    import resource

    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    item.stash[_CPU_AT_SETUP] = _cpu_seconds()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    if call.when == "teardown" and _CPU_AT_SETUP in item.stash:  # before the report reads the properties
        item.user_properties.append(("cpu_s", round(_cpu_seconds() - item.stash[_CPU_AT_SETUP], 3)))
    yield


# --------------------------------------------------------------------------- shared fixtures

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
REFERENCE_SPEC = EXAMPLES / "single_link_manipulator.toml"
CART_SPEC = EXAMPLES / "cart_pendulum.toml"
FAILING_SPECS = single_loop((EXAMPLES / "failing").glob("*.toml"))
BROKEN_SPECS = sorted((EXAMPLES / "broken").glob("*.toml"))


@pytest.fixture(scope="session")
def examples_dir() -> Path:
    return EXAMPLES


@pytest.fixture(scope="session")
def reference_spec() -> Path:
    return REFERENCE_SPEC


@pytest.fixture(scope="session")
def cart_spec() -> Path:
    return CART_SPEC


@pytest.fixture(scope="session")
def failing_specs() -> list[Path]:
    return FAILING_SPECS


@pytest.fixture(scope="session")
def broken_specs() -> list[Path]:
    return BROKEN_SPECS


@pytest.fixture(scope="session")
def reference_study():
    """The paper example (THEORY section 6), loaded once."""
    from spikecert.spec import load_spec

    return load_spec(REFERENCE_SPEC)


@dataclass
class CLIResult:
    code: int
    out: str
    err: str


@pytest.fixture
def cli(capsys):
    """Run ``spikecert.cli.main([...])``; returns exit code, stdout and stderr."""
    from spikecert.cli import main

    def run(*args: str) -> CLIResult:
        capsys.readouterr()  # drop anything printed before
        code = main([str(a) for a in args])
        captured = capsys.readouterr()
        return CLIResult(code=code, out=captured.out, err=captured.err)

    return run


#: A damped pendulum, phi = (z - sin z) / 2 with Lipschitz constant 1 on the whole line
#: (certified in about a second); ``{region}`` may make the constant local.
SMALL_PENDULUM = """
version = 1
name = "damped pendulum, phi = (z - sin z) / 2"

[plant]
A = [[0, 1], [-1, -1]]
B = [[0], [1]]
C = "eye(2)"

[plant.nonlinearity]
G = [[0], [1]]
H = [[1, 0]]
phi = ["{phi}"]
lipschitz = [{lipschitz}]
{region}

[encoder]
amplitude_ratio = 1

[decoder]
A = "-10*eye(2)"
B = "10*eye(2)"
C = "eye(2)"

[controller]
type = "lti"
D = [[-1, -1]]

[analysis]
thresholds = {thresholds}

[simulation]
horizon = 10
window = [9, 10]
initial_conditions = {ics}
x_f0 = 0
x_c0 = 0
"""


@pytest.fixture(scope="session")
def small_pendulum_spec(tmp_path_factory) -> Path:
    """:data:`SMALL_PENDULUM` with the one threshold 0.01, written once per session (a
    nonlinear loop whose ISS LMI certifies in about a second)."""
    path = tmp_path_factory.mktemp("pendulum") / "pendulum.toml"
    path.write_text(SMALL_PENDULUM.format(thresholds="[0.01]", region="", phi="0.5*(z - sin(z))", lipschitz=1,
                                          ics="[[0.3, 0], [-0.2, 0.1]]"), encoding="utf-8")
    return path


@pytest.fixture
def small_pendulum(tmp_path):
    """Writes :data:`SMALL_PENDULUM` with the given parts to a spec file and returns its path."""
    def write(*, thresholds="[0.001, 0.01, 0.1]", region="", phi="0.5*(z - sin(z))", lipschitz=1,
              ics="[[0.3, 0], [-0.2, 0.1]]") -> Path:
        path = tmp_path / "pendulum.toml"
        path.write_text(SMALL_PENDULUM.format(thresholds=thresholds, region=region, phi=phi, lipschitz=lipschitz,
                                              ics=ics), encoding="utf-8")
        return path

    return write


@pytest.fixture
def failing_bound_lmi(monkeypatch):
    """Every bound LMI search fails as Clarabel's 'Solver failed' did, while the ISS LMI
    (searched without weights) still solves: certify's verdict is then "stable, no
    quantitative bound" for a nonlinear loop (for one with a local Lipschitz region:
    not certified, its invariance unproven).  The solver's message is ``SOLVER_FAILED``."""
    import spikecert.certify.routes as routes
    from spikecert.certify.lmi import LMISearch, LMISolution

    real = routes.search_decay_rate

    def search(problem, lam_max, *, weights=None, **kw):
        if weights is None:
            return real(problem, lam_max, **kw)
        sol = LMISolution(lam=0.1, verified=False, solver_status="solver_error", solver="Clarabel",
                          message=f"Clarabel failed: {SOLVER_FAILED}")
        return LMISearch(best=None, tried=(sol,))

    monkeypatch.setattr(routes, "search_decay_rate", search)


@pytest.fixture
def memo_certify(request, monkeypatch):
    """``spikecert.certify.certify``, as the commands and the CI runner call it, through
    :func:`memo.certified` for the test: for tests of what a command does around a
    certificate (options, outputs, exit codes, caches), which certify the same spec as
    others in the session.  The first call of a key certifies for real; the others get a
    copy of its certificate.  Not with :func:`failing_bound_lmi` (it patches what certify
    calls, which the memo's key does not know): then certify is left alone.  A test that
    patches certify itself afterwards (``monkeypatch.setattr``) replaces this one."""
    from memo import certified

    import spikecert.certify as package
    import spikecert.ci.runner as runner
    from spikecert.tolerances import DEFAULT_TOLERANCES

    if "failing_bound_lmi" in request.fixturenames:
        return
    real = package.certify

    def certify(spec, *, deltas=None, tol=DEFAULT_TOLERANCES, progress=None, **simulation):
        # progress: the commands' rich progress bar, shown only on a terminal (never here)
        return certified(spec, deltas=deltas, tol=tol, certify=real, **simulation)

    monkeypatch.setattr(package, "certify", certify)
    monkeypatch.setattr(runner, "certify", certify)


#: The message of :func:`failing_bound_lmi`'s solver (cvxpy's, for Clarabel).
SOLVER_FAILED = "Solver 'CLARABEL' failed. Try another solver"


@pytest.fixture
def make_loop():
    """Build a :class:`ClosedLoop` from small matrices (LTI controller by default).

    ``make_loop(A_p, B_p, C_p, A_f, B_f, C_f, D_c=..., threshold=0.01, ...)``.
    """
    from spikecert.model import ClosedLoop, Decoder, Encoder, LTIController, Plant, Signal

    def build(A_p, B_p, C_p, A_f, B_f, C_f, *, D_c=None, A_c=None, B_c=None, C_c=None, u0=None,
              threshold=0.01, amplitudes=None, y0=None, nonlinearity=None, noise=None):
        plant = Plant(A=np.atleast_2d(A_p), B=np.atleast_2d(B_p), C=np.atleast_2d(C_p), y0=y0,
                      nonlinearity=nonlinearity)
        decoder = Decoder(A=np.atleast_2d(A_f), B=np.atleast_2d(B_f), C=np.atleast_2d(C_f))
        n_y, n_u, n_yhat = plant.n_y, plant.n_u, decoder.C.shape[0]
        th = np.full((n_y, 2), float(threshold))
        enc = Encoder(thresholds=th, amplitudes=None if amplitudes is None else np.asarray(amplitudes, float))
        D = np.zeros((n_u, n_yhat)) if D_c is None else np.atleast_2d(D_c)
        if A_c is None:
            ctrl = LTIController(A=np.zeros((0, 0)), B=np.zeros((0, n_yhat)), C=np.zeros((n_u, 0)), D=D, u0=u0)
        else:
            ctrl = LTIController(A=np.atleast_2d(A_c), B=np.atleast_2d(B_c), C=np.atleast_2d(C_c), D=D, u0=u0)
        return ClosedLoop(plant=plant, encoder=enc, decoder=decoder, controller=ctrl,
                          noise=noise if noise is not None else Signal.zero(n_y),
                          disturbance=Signal.zero(plant.n_d), name="test loop")

    return build


class Timeout(Exception):
    """Raised by :func:`time_limit` when the guarded block runs too long."""


@pytest.fixture
def short_tmp_path(tmp_path_factory) -> Path:
    """A scratch directory of a short path (the session's base directory and a letter).

    An error message cuts a found value after 80 characters (spikecert.errors), so a test
    that compares one with a path of its tmp_path depends on that path's length: named
    after the test, and one directory longer under pytest-xdist (popen-gwN)."""
    return tmp_path_factory.mktemp("t")


@pytest.fixture
def time_limit():
    """``with time_limit(seconds): ...`` raises :class:`Timeout` instead of hanging
    (SIGALRM; main thread only).  Used where a known bug makes a computation hang.
    pytest-timeout's own alarm is re-armed afterwards, with the time it had left."""
    import contextlib
    import signal

    @contextlib.contextmanager
    def limit(seconds: float):
        def handler(signum, frame):
            raise Timeout(f"still running after {seconds:g} s")

        old = signal.signal(signal.SIGALRM, handler)
        outer, _ = signal.setitimer(signal.ITIMER_REAL, seconds)
        t0 = time.monotonic()
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
            if outer:
                signal.setitimer(signal.ITIMER_REAL, max(outer - (time.monotonic() - t0), 1e-3))

    return limit


# --------------------------------------------------------------------------- a loop from python-control

#: Initial conditions of the python-control pendulum below (x_p(0): angle, rate).
PENDULUM_ICS = [[0.1, 0.0], [0.0, 0.1], [-0.1, 0.05]]


def pendulum_loop(thresholds=0.01):
    """An unstable pendulum (poles 1, -2) with a first-order synaptic filter and a lead
    controller, from three python-control systems (the tutorial's loop)."""
    import control

    from spikecert import ClosedLoop

    plant = control.ss([[0.0, 1.0], [2.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0, states=["angle", "rate"],
                       inputs=["torque"], outputs=["angle_meas"], name="pendulum")
    decoder = control.ss([[-50.0]], [[50.0]], [[1.0]], 0)
    controller = control.ss([[-20.0]], [[1.0]], [[-10.0]], [[-30.0]])
    return ClosedLoop.from_control(plant, decoder, controller, thresholds=thresholds)


@pytest.fixture(scope="session")
def pendulum():
    """The builder of the python-control pendulum loop (a threshold -> ClosedLoop) and its
    initial conditions."""
    return pendulum_loop, PENDULUM_ICS


@pytest.fixture(scope="session")
def pendulum_results():
    """(loop, certificate, StudyRun) of the pendulum at thresholds 0.01 and 0.03, horizon 5,
    through the Python API."""
    from memo import certified

    import spikecert

    loop = pendulum_loop()  # certified once per session (tests/memo.py): two test files share it
    cert = certified(loop, deltas=[0.01, 0.03], initial_conditions=PENDULUM_ICS, horizon=5.0)
    run = spikecert.simulate(loop, cert, deltas=[0.01, 0.03], initial_conditions=PENDULUM_ICS, horizon=5.0)
    return loop, cert, run


@pytest.fixture(autouse=True)
def _own_certificate_cache(tmp_path_factory, monkeypatch):
    """Every test its own empty certificate cache (spikecert/certify/cache.py): a
    certificate one test stored (perhaps tampered with) is never found by another."""
    monkeypatch.setenv("SPIKECERT_CACHE_DIR", str(tmp_path_factory.mktemp("certificate-cache")))


# --------------------------------------------------------------------------- special output files (issue 24)


class FifoReader:
    """A FIFO and a thread reading it to the end (a write to a FIFO blocks until a
    reader opens it).  :meth:`result` is what was read, None when nothing could be (the
    FIFO was never written, or was replaced by a regular file)."""

    def __init__(self, path: Path) -> None:
        import os
        import threading

        os.mkfifo(path)
        self.path = path
        self._data: bytes | None = None
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        with open(self.path, "rb") as fh:
            self._data = fh.read()

    def result(self) -> bytes | None:
        import os

        self._thread.join(5)
        if self._thread.is_alive():  # still waiting for a writer: give it an empty one
            try:
                os.close(os.open(self.path, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:
                pass
            self._thread.join(5)
        return self._data


@pytest.fixture
def fifo_reader():
    """``fifo_reader(path)``: make a FIFO at ``path`` with a reader (:class:`FifoReader`)."""
    return FifoReader


@pytest.fixture
def char_device(tmp_path, monkeypatch):
    """``char_device("null")`` / ``char_device("full")``: a character device that discards
    what is written (full: refuses it, ENOSPC).  A private one (mknod) in ``tmp_path``
    where this process may make one, else ``/dev/null`` or ``/dev/full``.  Root may replace
    /dev/null: then os.replace and os.rename refuse to replace anything but a regular file,
    so a regression fails the test instead of destroying the machine's /dev/null."""
    import os
    import stat

    minors = {"null": 3, "full": 7}

    def guarded(original):
        def replace(src, dst, *args, **kwargs):
            if os.path.lexists(dst) and not stat.S_ISREG(os.lstat(dst).st_mode):
                raise AssertionError(f"{dst} is not a regular file and would have been replaced")
            return original(src, dst, *args, **kwargs)

        return replace

    def make(name: str) -> Path:
        path = tmp_path / f"dev-{name}"
        try:
            os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minors[name]))
            os.close(os.open(path, os.O_WRONLY))  # a nodev file system refuses to open it
            return path
        except (OSError, AttributeError):
            if os.path.lexists(path):
                path.unlink()
        if os.geteuid() == 0:
            monkeypatch.setattr(os, "replace", guarded(os.replace))
            monkeypatch.setattr(os, "rename", guarded(os.rename))
        return Path("/dev") / name

    return make
