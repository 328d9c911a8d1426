"""Write parsed spec data back as TOML (``spikecert design``'s output).

Spec data holds tables, arrays, strings, numbers and booleans only (what :mod:`tomllib`
and :mod:`json` produce for a spec), so the writer is small: scalars and arrays are
written inline (a matrix stays one line per spec line), tables as ``[a.b]`` headers,
floats with their shortest round-trip digits (``repr``), so ``tomllib.loads(dumps(d))
== d`` exactly; tests/spec/test_spec_writer.py checks it on every bundled example.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

__all__ = ["dumps"]

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _string(text: str) -> str:
    """A TOML basic string: JSON's escapes are TOML's, and TOML also wants DEL escaped."""
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _string(key)  # (match: "$" also matches before a final "\n")


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{_key(str(k))} = {_value(v)}" for k, v in value.items()) + " }" if value else "{}"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as TOML")


def _table(table: Mapping[str, Any], prefix: str, lines: list[str]) -> None:
    subtables = [(k, v) for k, v in table.items() if isinstance(v, Mapping)]
    for key, value in table.items():
        if not isinstance(value, Mapping):
            lines.append(f"{_key(str(key))} = {_value(value)}")
    for key, value in subtables:
        name = f"{prefix}.{_key(str(key))}" if prefix else _key(str(key))
        lines.extend(["", f"[{name}]"])
        _table(value, name, lines)


def dumps(data: Mapping[str, Any]) -> str:
    """``data`` as TOML text (module docstring)."""
    lines: list[str] = []
    _table(data, "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"
