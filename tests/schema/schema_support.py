"""Shared helpers of the schema tests (a plain module: the test directories have no
``__init__.py``, so a second ``conftest`` could not be imported by name)."""

from __future__ import annotations

import json
from pathlib import Path

from jsonschema import Draft202012Validator

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_DIR = ROOT / "docs" / "schema"
SCHEMA_FILES = {name: SCHEMA_DIR / f"{name}.schema.json" for name in ("spec", "certificate", "simulation")}
CART = ROOT / "examples" / "cart_pendulum.toml"
SMALL_GAIN = ROOT / "examples" / "failing" / "small_gain.toml"  # not certified; certifies in ~0.1 s
SHORT = dict(horizon=0.5, max_ics=2, workers=1)  # a simulation of a few seconds


def load_schema(name: str) -> dict:
    return json.loads(SCHEMA_FILES[name].read_text(encoding="utf-8"))


def strict_json(doc: dict) -> dict:
    """``doc`` as the CLI writes it (spikecert.cli._common.write_json) and a reader parses it."""
    return json.loads(json.dumps(doc, allow_nan=False))


def errors(validator: Draft202012Validator, doc) -> list[str]:
    """Every validation error, one line each with its place in the document."""
    return [f"{'/'.join(map(str, e.absolute_path)) or '(top)'}: {e.message[:200]}"
            for e in sorted(validator.iter_errors(doc), key=lambda e: list(map(str, e.absolute_path)))]
