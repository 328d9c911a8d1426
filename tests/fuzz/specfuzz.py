"""Spec fuzzing: a seeded corpus, random edits of keys, values, expressions and shapes,
and a judge that runs one input through ``load_spec`` and ``spikecert certify``.

A plain module (not a conftest) so that the suite (tests/fuzz/test_fuzz_spec.py) and the
offline driver (benchmarks/fuzz_spec.py) share one engine.  Every random choice comes
from the ``rnd`` argument (a :class:`random.Random`, or hypothesis' ``st.randoms()``, which
shrinks), so an input is reproducible from its seed.

The contract judged (issue 8, "Also"): every input gives exit 0, 1 or 2; exit 2 with one
line on stderr naming the problem; never a traceback, never exit 4 (internal error); and
exit 0 only with a certificate whose bounds are finite numbers.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import re
import signal
import time
import tomllib
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from specfiles import single_loop

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
CORPUS_DIR = Path(__file__).resolve().parent / "corpus"

# Seeds cheap enough to certify many times (1-2 states; no slow bound route).
SMALL = frozenset({
    "lti_static", "lti_two_state", "nonlinear_one_state", "observer_double_integrator",
    "amplitude_threshold", "augmented_detectable", "decoder_hurwitz", "decoder_input_rank",
    "decoder_zeros", "equilibrium", "iss_lmi", "plant_detectable", "plant_stabilizable", "small_gain",
    "issue8_defect9_constant_force",
})


# Open defects that belong to other parts of spikecert (certify/*): a certify outcome whose
# signature() starts with one of these is counted, not failed, by the suite's certify fuzz,
# and each has a minimal spec in tests/fuzz/corpus/ marked "# fuzz-xfail: <defect>".
# Remove an entry when its defect is fixed.
KNOWN_OPEN: dict[str, str] = {}  # every defect that was listed here is fixed (issue 8)


@dataclass(frozen=True)
class Seed:
    name: str
    text: str  # the TOML source
    data: dict  # parsed
    xfail: str | None = None  # "# fuzz-xfail: <open defect>" in the file
    delta: float | None = None  # "# fuzz-delta: D": certify it at this threshold

    @property
    def small(self) -> bool:
        return self.name in SMALL and self.xfail is None


def corpus() -> list[Seed]:
    """The bundled examples (examples/, failing/, broken/) and tests/fuzz/corpus/."""
    # the network specs (certify only, spikecert/spec/network.py) are fuzzed by tests/spec/test_spec_network.py
    files = single_loop(EXAMPLES.glob("*.toml")) + single_loop(EXAMPLES.glob("*/*.toml")) \
        + sorted(CORPUS_DIR.glob("*.toml"))
    seeds = []
    for f in files:
        text = f.read_text(encoding="utf-8")
        xfail = re.search(r"^# fuzz-xfail: (.*)$", text, re.MULTILINE)
        delta = re.search(r"^# fuzz-delta: (.*)$", text, re.MULTILINE)
        seeds.append(Seed(name=f.stem, text=text, data=tomllib.loads(text),
                          xfail=xfail.group(1) if xfail else None, delta=float(delta.group(1)) if delta else None))
    return seeds


# --------------------------------------------------------------------------- edits

KNOWN_KEYS = ("version", "name", "plant", "A", "B", "C", "D", "F", "y0", "states", "nonlinearity", "offset",
              "G", "H", "phi", "lipschitz", "region", "threshold", "thresholds", "amplitude_ratio",
              "initial_potential", "type", "u0", "state_poles", "observer_poles", "copy_nonlinearity",
              "signals", "bounds", "horizon", "window", "grid", "initial_conditions", "x_f0", "x_c0",
              "figure_x0", "start", "stop", "num", "endpoint", "parameters", "encoder", "decoder",
              "controller", "noise", "disturbance", "analysis", "simulation")

HOSTILE_VALUES: tuple[Any, ...] = (
    math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 1e-300, 0, 0.0, -0.0, -1, -1.5, 1e16,
    2**63, 2**64 + 1, 10**400, -(10**400), True, False, None, {}, [], [[]], [[[1]]], [1, [2]], "",
    " ", "none", "x" * 3000, {"a": 1}, {"start": 0}, [None], [math.nan], ["1", 2], [[1, 2], [3]],
    [[math.inf]], -100000, 100000, 10**6, 1.5, "1e999", "-1e999",
)

HOSTILE_EXPRESSIONS: tuple[str, ...] = (
    "__import__('os')", "__import__('os').system('true')", "().__class__", "(1).real", "x.y", "a.b.c",
    "lambda: 1", "lambda z: z", "10**10**10", "9**9**9**9", "2**1024", "(-8)**(1/3)", "1/0", "0/0",
    "1%0", "1//0", "0**-1", "(" * 200 + "1" + ")" * 200, "-" * 500 + "1", "+".join(["1"] * 2000),
    "sin(" * 100 + "1" + ")" * 100, "exp(1000)", "exp(exp(10))", "log(0)", "log(-1)", "sqrt(-1)",
    "tan(pi/2)", "atan(1e308)", "sinh(1e3)", "cosh(-1e3)", "abs(-1e308)*10", "1e308*10", "1e-320",
    "unknown", "t", "z", "pi", "e", "inf", "nan", "None", "True", "...", "'a'", "b'a'", "f'{1}'",
    "0x10", "1_000", "1j", "1 if 1 else 2", "1 < 2", "not 1", "~1", "1 @ 2", "1 & 2", "[1, 2]",
    "{}", "(1, 2)", "sin(1, 2)", "sin()", "sin(x=1)", "sin", "eye", "eye(2)", "eye(-1)", "eye(1.5)",
    "eye(1e10)", "eye(10000)", "zeros(3000, 3000)", "ones(2, 3)", "diag()", "diag([])", "diag([1, [2]])",
    "eye(2)*eye(3)", "eye(2) + ones(2, 3)", "diag([1, 2]) * diag([1, 2, 3])", "2*eye(2) - zeros(2)",
    "-diag(1, 2, 3, 4)", "eye(2)**2", "eye(2)/eye(2)", "diag(nan)", "zeros(2, 2, 2)", "ones(0, 0)",
    "eye(0)", "diag(1e308, -1e308)", "exp(t)", "0.01/(t - 1)**2", "sqrt(sin(t))", "1/(t-t)",
    "sin(2*pi*1e9*t)", "0.1*t", "z**3", "abs(z)", "k*", "*", "", "   ", "#", "1 #", "\n1", "1\n+1",
    "a = 1", "import os", "globals()", "getattr(1, 'real')", "open('/etc/passwd')", "print(1)",
    "(lambda: 1)()", "[x for x in ()]", "x if y else w", "1;2", "yield", "await x",
)


def _all_paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(_all_paths(v, prefix + (k,)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.extend(_all_paths(v, prefix + (i,)))
    return out


def _get(data: Any, path: tuple) -> Any:
    for p in path:
        data = data[p]
    return data


def _set(data: Any, path: tuple, value: Any) -> None:
    _get(data, path[:-1])[path[-1]] = value


def typo(rnd, word: str) -> str:
    """One random character edit (insert, delete, replace, swap, case) that changes ``word``."""
    for _ in range(10):
        out = _edit_chars(rnd, word)
        if out != word:
            return out
    return word + "_"


def _edit_chars(rnd, word: str) -> str:
    letters = "abcdefghijklmnopqrstuvwxyz_0123456789ABCXYZ."
    if not word:
        return rnd.choice(letters)
    i = rnd.randrange(len(word))
    kind = rnd.randrange(5)
    if kind == 0:
        return word[:i] + rnd.choice(letters) + word[i:]
    if kind == 1 and len(word) > 1:
        return word[:i] + word[i + 1:]
    if kind == 2:
        return word[:i] + rnd.choice(letters) + word[i + 1:]
    if kind == 3 and len(word) > 1:
        j = min(i + 1, len(word) - 1)
        chars = list(word)
        chars[i], chars[j] = chars[j], chars[i]
        return "".join(chars)
    return word.swapcase() if word.swapcase() != word else word + "s"


def edit_key(rnd, data: dict) -> None:
    tables = [p for p in _all_paths(data) if isinstance(_get(data, p), dict)]
    path = rnd.choice(tables)
    table = _get(data, path)
    kind = rnd.randrange(5)
    if not table or kind == 0:  # add a key (known elsewhere, or random)
        key = rnd.choice(KNOWN_KEYS) if rnd.random() < 0.7 else typo(rnd, rnd.choice(KNOWN_KEYS))
        table[key] = copy.deepcopy(rnd.choice(HOSTILE_VALUES[:30]) if rnd.random() < 0.5 else 1)
        return
    key = rnd.choice(list(table))
    if kind == 1:  # delete
        del table[key]
    elif kind == 2:  # misspell
        table[typo(rnd, key)] = table.pop(key)
    elif kind == 3:  # duplicate under another name (a misspelt or another known key)
        other = typo(rnd, key) if rnd.random() < 0.5 else rnd.choice(KNOWN_KEYS)
        table[other] = copy.deepcopy(table[key])
    else:  # move the key to another table
        dest = _get(data, rnd.choice(tables))
        if isinstance(dest, dict) and dest is not table:
            dest[key] = table.pop(key)


def edit_value(rnd, data: dict) -> None:
    paths = [p for p in _all_paths(data) if p]
    path = rnd.choice(paths)
    old = _get(data, path)
    kind = rnd.randrange(6)
    if kind == 0:
        new = copy.deepcopy(rnd.choice(HOSTILE_VALUES))
    elif kind == 1 and isinstance(old, (int, float)) and not isinstance(old, bool):
        new = rnd.choice([str(old), -old, old * 1e300, old * 1e-300, [old], [[old]],
                          int(old) if math.isfinite(old) else 0])
    elif kind == 2 and isinstance(old, str):
        new = rnd.choice([old + "*" + old, f"({old})**1000", f"-({old})", old[: len(old) // 2], old + "+"])
    elif kind == 3:  # nest
        new = old
        for _ in range(rnd.choice([1, 2, 5, 50])):
            new = [new]
    elif kind == 4:  # wrong container
        new = {"value": old} if not isinstance(old, dict) else list(old.values())
    else:
        new = rnd.choice([0, 1, -1, "0", [0], True])
    _set(data, path, new)


def edit_expression(rnd, data: dict) -> None:
    leaves = [p for p in _all_paths(data) if p and isinstance(_get(data, p), (int, float, str))
              and not isinstance(_get(data, p), bool)]
    if not leaves:
        return
    path = rnd.choice(leaves)
    old = _get(data, path)
    hostile = rnd.choice(HOSTILE_EXPRESSIONS)
    kind = rnd.randrange(3)
    if kind == 0 or not isinstance(old, (str, int, float)):
        new = hostile
    elif kind == 1:
        op = rnd.choice(["+", "-", "*", "/", "**"])
        new = f"({old}) {op} ({hostile})"
    else:
        new = f"{rnd.choice(['sin', 'exp', 'log', 'sqrt', 'abs', 'eye', 'diag', 'zeros'])}({old})"
    _set(data, path, new)


def edit_shape(rnd, data: dict) -> None:
    lists = [p for p in _all_paths(data) if p and isinstance(_get(data, p), list)]
    if not lists:
        return edit_value(rnd, data)
    path = rnd.choice(lists)
    lst = _get(data, path)
    rows = lst and all(isinstance(r, list) for r in lst)
    kind = rnd.randrange(8)
    if kind == 0 and lst:
        del lst[rnd.randrange(len(lst))]
    elif kind == 1 and lst:
        lst.insert(rnd.randrange(len(lst) + 1), copy.deepcopy(rnd.choice(lst)))
    elif kind == 2 and rows:  # drop a column
        col = rnd.randrange(max(len(r) for r in lst) or 1)
        for r in lst:
            if len(r) > col:
                del r[col]
    elif kind == 3 and rows:  # add a column (to every row, or one)
        targets = lst if rnd.random() < 0.7 else [rnd.choice(lst)]
        for r in targets:
            r.append(rnd.choice([0, 1, "1", math.nan]))
    elif kind == 4 and rows:  # transpose (ragged: zip cuts)
        _set(data, path, [list(c) for c in zip(*lst)])
    elif kind == 5 and rows:  # flatten
        _set(data, path, [v for r in lst for v in r])
    elif kind == 6:
        _set(data, path, [] if rnd.random() < 0.5 else [[]])
    else:
        _set(data, path, [copy.deepcopy(lst)] * rnd.choice([1, 2, 3]))
    return None


def edit_number(rnd, data: dict) -> None:
    """A mild edit that often keeps the spec valid: scale, negate or zero one number."""
    leaves = [p for p in _all_paths(data) if p and isinstance(_get(data, p), (int, float))
              and not isinstance(_get(data, p), bool)]
    if not leaves:
        return
    path = rnd.choice(leaves)
    factor = rnd.choice([-1, 0, 0.5, 2, 10, 1e-3, 1e3, 1e6, 1e-6, 1e-12, 1e12])
    old = _get(data, path)
    if isinstance(old, int) and abs(old) > 2**53:  # a huge int from an earlier edit: float(old) overflows
        _set(data, path, -old if factor < 0 else old)
        return
    new = old * factor if math.isfinite(old) else old
    _set(data, path, int(new) if isinstance(old, int) and abs(new) < 2**53 and new == int(new) else new)


# Mild number edits are weighted up so that a good share of inputs still loads and reaches certify.
EDITS = (edit_key, edit_value, edit_expression, edit_shape, edit_number, edit_number, edit_number)


def edit_text(rnd, text: str) -> str:
    """Text-level edits of the TOML source: duplicate/delete a line, cut the file, deep nesting."""
    lines = text.splitlines()
    kind = rnd.randrange(5)
    if kind == 0 and lines:  # a duplicated key or table
        i = rnd.randrange(len(lines))
        lines.insert(i, lines[i])
    elif kind == 1 and lines:
        del lines[rnd.randrange(len(lines))]
    elif kind == 2:
        return text[: rnd.randrange(len(text) + 1)]
    elif kind == 3:
        depth = rnd.choice([10, 1000, 100_000])
        lines.append("[analysis]" if "[analysis]" not in text else "")
        lines.append("thresholds = " + "[" * depth + "0.1" + "]" * depth)
    else:
        i = rnd.randrange(len(text) + 1)
        return text[:i] + rnd.choice(['"', "'", "[", "]", "=", "\x00", "\ufeff", "\\", "{", "\n"]) + text[i:]
    return "\n".join(lines) + "\n"


def mutate(rnd, seed: Seed) -> tuple[str, str]:
    """One fuzz input from ``seed``: (file suffix, file text)."""
    if rnd.random() < 0.08:
        return ".toml", edit_text(rnd, seed.text)
    data = copy.deepcopy(seed.data)
    for _ in range(rnd.choice([1, 1, 1, 2, 2, 3])):
        rnd.choice(EDITS)(rnd, data)
    if rnd.random() < 0.03:  # deeply nested JSON
        depth = rnd.choice([100, 10_000, 200_000])
        return ".json", json.dumps(data)[:-1] + ', "extra": ' + "[" * depth + "]" * depth + "}"
    return ".json", json.dumps(data)


# --------------------------------------------------------------------------- the judge


class Timeout(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: float | None):
    if not seconds:
        yield
        return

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
        if outer:  # pytest-timeout's alarm, re-armed with the time it had left
            signal.setitimer(signal.ITIMER_REAL, max(outer - (time.monotonic() - t0), 1e-3))


@dataclass
class Outcome:
    stage: str  # "load" or "certify"
    code: int | None  # CLI exit code (None: the loader raised something other than SpecError)
    stderr: str = ""
    problem: str | None = None  # None: the contract holds
    detail: str = ""  # traceback or explanation
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.problem is None


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _acceptance_problem(cert: dict) -> str | None:
    """Exit 0 must mean: certified, no failed check, and finite bounds for every threshold."""
    if cert.get("certified") is not True:
        return "exit 0 but the certificate says certified = false"
    failed = [c["id"] for c in cert.get("checks", []) if c.get("status") == "fail"]
    if failed:
        return f"exit 0 with failed checks {failed}"
    for b in cert.get("bounds", []):
        if b.get("delta") is None:
            continue
        if not _finite(b.get("ultimate_bound_xp")):
            return f"exit 0 with ultimate bound {b.get('ultimate_bound_xp')!r} at delta {b.get('delta')!r}"
        env = b.get("envelope") or {}
        for where, term in [("", env)] + [(f"terms[{i}].", t) for i, t in enumerate(env.get("terms", []))]:
            for k, v in term.items():
                if k != "terms" and not _finite(v):
                    return f"exit 0 with envelope {where}{k} = {v!r} at delta {b.get('delta')!r}"
    return None


def judge(path: Path, *, certify: bool, delta: float | None = None, timeout: float | None = 60.0) -> Outcome:
    """Run ``path`` through load_spec, then (if asked, or if the loader refused it) through
    ``spikecert certify PATH --quiet`` in-process, and judge the contract."""
    from spikecert.cli import main
    from spikecert.errors import SpecError
    from spikecert.spec import load_spec

    try:
        with time_limit(timeout):
            load_spec(path)
        loaded = True
    except SpecError as exc:
        loaded = False
        if "\n" in str(exc):
            return Outcome("load", None, problem="multi-line SpecError", detail=str(exc))
    except Timeout as exc:
        return Outcome("load", None, problem="timeout", detail=str(exc))
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt):
            raise
        return Outcome("load", None, problem=f"load_spec raised {type(exc).__name__}",
                       detail="".join(traceback.format_exception(exc)))
    if loaded and not certify:
        return Outcome("load", 0)
    out_json = path.with_suffix(".cert.json")
    argv = ["certify", str(path), "--quiet", "--json", str(out_json)]
    if delta is not None:
        argv += ["--delta", repr(delta)]
    err, out = io.StringIO(), io.StringIO()
    old_env = os.environ.get("SPIKECERT_TRACEBACK")
    os.environ["SPIKECERT_TRACEBACK"] = "1"  # the CLI's last-resort handler re-raises: we keep the traceback
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), time_limit(timeout):
            code = main(argv)
    except Timeout as exc:
        return Outcome("certify", None, err.getvalue(), problem="timeout", detail=str(exc))
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt):
            raise
        return Outcome("certify", 4, err.getvalue(), problem=f"exit 4: {type(exc).__name__}",
                       detail="".join(traceback.format_exception(exc)))
    finally:
        if old_env is None:
            os.environ.pop("SPIKECERT_TRACEBACK", None)
        else:
            os.environ["SPIKECERT_TRACEBACK"] = old_env
    stderr = err.getvalue()
    o = Outcome("certify", code, stderr)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if code not in (0, 1, 2):
        o.problem, o.detail = f"exit {code}", stderr
    elif "Traceback" in stderr:
        o.problem, o.detail = "traceback on stderr", stderr
    elif code == 2 and (len(lines) != 1 or not lines[0].startswith("spikecert certify: error: ")):
        o.problem, o.detail = "exit 2 without a one-line message", stderr
    elif code == 2 and loaded:
        o.extra["refused_after_load"] = lines[0]
    elif code == 0:
        try:
            cert = json.loads(out_json.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            o.problem, o.detail = "exit 0 without a readable certificate JSON", str(exc)
        else:
            o.problem = _acceptance_problem(cert)
    if o.ok and code in (0, 1) and lines:
        o.extra["stderr_noise"] = lines[0][:200]  # e.g. a numpy RuntimeWarning: reported, not fatal
    if not loaded and code != 2:
        o.problem = o.problem or f"load_spec refused it but certify exited {code}"
    out_json.unlink(missing_ok=True)
    return o


def known_open(o: Outcome) -> str | None:
    """The open defect (KNOWN_OPEN) an outcome belongs to, if any."""
    sig = signature(o)
    return next((defect for prefix, defect in KNOWN_OPEN.items() if sig.startswith(prefix)), None)


def signature(o: Outcome) -> str:
    """A short key grouping outcomes by cause (the innermost spikecert frame and the error)."""
    frames = re.findall(r'File ".*?(spikecert/[\w/]+\.py)", line (\d+), in (\w+)', o.detail)
    where = f"{frames[-1][0]}:{frames[-1][2]}" if frames else o.stage
    return f"{o.problem} @ {where}"
