"""``load_spec('-')`` / ``read_spec_data('-')``: the spec from standard input (issue 14),
named ``<stdin>``, hashed over its bytes, TOML unless it begins with ``{``."""

from __future__ import annotations

import hashlib
import io
import json
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.spec.loader import load_spec, read_spec_data

SPEC = Path(__file__).resolve().parents[1] / "ci" / "data" / "first_order.toml"


def pipe(monkeypatch, raw: bytes) -> None:
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(raw), encoding="utf-8"))


def test_a_spec_from_stdin_is_the_spec_of_its_file(monkeypatch):
    raw = SPEC.read_bytes()
    pipe(monkeypatch, raw)
    piped, filed = load_spec("-"), load_spec(SPEC)
    assert piped.source == "<stdin>" and filed.source == str(SPEC)
    assert piped.sha256 == filed.sha256 == hashlib.sha256(raw).hexdigest()
    assert piped.name == filed.name == "first-order loop"
    assert [c.key for c in piped.cases] == [c.key for c in filed.cases]
    np.testing.assert_array_equal(piped.loops[0].lower().A_p, filed.loops[0].lower().A_p)


def test_json_is_told_from_toml_by_its_first_character(monkeypatch):
    data = tomllib.loads(SPEC.read_text(encoding="utf-8"))
    del data["name"]
    raw = ("\n\t " + json.dumps(data)).encode()
    pipe(monkeypatch, raw)
    parsed, got = read_spec_data("-")
    assert parsed == data and got == raw
    pipe(monkeypatch, raw)
    study = load_spec(Path("-"))  # a Path works as well as the string
    assert study.name == "stdin"  # the name of a nameless spec read from stdin
    assert study.sha256 == hashlib.sha256(raw).hexdigest()


@pytest.mark.parametrize("raw, match", [
    (b"", r"^<stdin>: is empty"),
    (b"version = [", r"^<stdin>: is not valid TOML"),
    (b"{version = 1}", r"^<stdin>: is not valid JSON"),
    (b"version = 1\n", r"^<stdin>: "),  # TOML, but no spec: the error is located in <stdin>
])
def test_errors_name_stdin(monkeypatch, raw, match):
    pipe(monkeypatch, raw)
    with pytest.raises(SpecError, match=match) as info:
        load_spec("-")
    assert info.value.file == "<stdin>"


def test_a_terminal_is_not_read(monkeypatch):
    class Terminal(io.TextIOWrapper):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stdin", Terminal(io.BytesIO(SPEC.read_bytes())))
    with pytest.raises(SpecError, match=r"^<stdin>: is a terminal; expected a spec piped or redirected in"):
        load_spec("-")
