"""Shared helpers of the schema tests (a plain module: the test directories have no
``__init__.py``, so a second ``conftest`` could not be imported by name)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

from jsonschema import Draft202012Validator

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_DIR = ROOT / "docs" / "schema"
SCHEMA_FILES = {name: SCHEMA_DIR / f"{name}.schema.json"
                for name in ("spec", "certificate", "simulation", "falsification", "replay", "design",
                             "network-certificate", "network-simulation")}
OUTPUT_SCHEMAS = ("certificate", "simulation", "falsification", "replay", "design", "network-certificate",
                  "network-simulation")
CART = ROOT / "examples" / "cart_pendulum.toml"
SMALL_GAIN = ROOT / "examples" / "failing" / "small_gain.toml"  # not certified; certifies in ~0.1 s
SHORT = dict(horizon=0.5, max_ics=2, workers=1)  # a simulation of a few seconds
# Two states and bounded noise and disturbance: witnesses with signals (tests/falsify/data).
BOUNDED_NOISE = ROOT / "tests" / "falsify" / "data" / "bounded_noise.toml"
# A falsification of about a second per case (5: the smallest population the search runs
# as differential evolution).
FALSIFY_QUICK = dict(budget=5, horizon=1.0, workers=1)


# Top-level fields an output document may omit: the version of spikecert that wrote it,
# added in 0.3.0 to documents whose format version did not change (old documents have none;
# a reader needs nothing from it).  The certificate's is versions.spikecert, required.
OPTIONAL_TOP = frozenset({"spikecert"})


def optional_deletion(what: str) -> bool:
    """Whether the mutation ``what`` (of :func:`mutants`) deletes a field of OPTIONAL_TOP."""
    return what in {f"delete {key}" for key in OPTIONAL_TOP}


def load_schema(name: str) -> dict:
    return json.loads(SCHEMA_FILES[name].read_text(encoding="utf-8"))


def validator_for(name: str) -> Draft202012Validator:
    """The validator of schema ``name``, its references to the other schema files
    (``"$ref": "certificate.schema.json"``) resolved to them."""
    from referencing import Registry, Resource

    registry = Registry().with_resources(
        (path.name, Resource.from_contents(json.loads(path.read_text(encoding="utf-8"))))
        for path in SCHEMA_FILES.values())
    return Draft202012Validator(load_schema(name), registry=registry)


def strict_json(doc: dict) -> dict:
    """``doc`` as the CLI writes it (spikecert.cli._common.write_json) and a reader parses it."""
    return json.loads(json.dumps(doc, allow_nan=False))


def errors(validator: Draft202012Validator, doc) -> list[str]:
    """Every validation error, one line each with its place in the document."""
    return [f"{'/'.join(map(str, e.absolute_path)) or '(top)'}: {e.message[:200]}"
            for e in sorted(validator.iter_errors(doc), key=lambda e: list(map(str, e.absolute_path)))]


# --------------------------------------------------------------------------- mutations


def shrunk(node):
    """``node`` with every list of numbers (time series, per-IC arrays) cut to 3 entries:
    the same shape for the schema, a fraction of the validation time."""
    if isinstance(node, dict):
        return {k: shrunk(v) for k, v in node.items()}
    if isinstance(node, list):
        if any(isinstance(v, dict) for v in node):
            return [shrunk(v) for v in node]
        return [shrunk(v) for v in node[:3]]
    return node


def fields(node, free_form: frozenset[str], path=()):
    """(path, key) of every field outside the ``free_form`` dicts, once per place in the
    schema (list indices collapsed: the first element of a list stands for all)."""
    seen = set()

    def walk(node, path, general):
        if isinstance(node, dict):
            for key, value in node.items():
                g = general + (key,)
                if g not in seen:
                    seen.add(g)
                    yield path, key
                if key not in free_form:
                    yield from walk(value, path + (key,), g)
        elif isinstance(node, list):
            for i, value in enumerate(node):
                yield from walk(value, path + (i,), general + ("[]",))

    yield from walk(node, path, ())


def mutants(doc, free_form: frozenset[str], hows=("delete", "rename")):
    """(what, mutant) of ``doc`` for every field outside the ``free_form`` dicts (see
    :func:`fields`) and each of ``hows``: ``delete`` the field, ``rename`` it, or ``add``
    an unknown field beside it."""
    for path, key in fields(doc, free_form):
        for how in hows:
            mutant = copy.deepcopy(doc)
            node = mutant
            for p in path:
                node = node[p]
            if how == "add":
                node[f"{key}_unknown"] = node[key]
            else:
                value = node.pop(key)
                if how == "rename":
                    node[f"{key}_renamed"] = value
            yield f"{how} {'/'.join(map(str, path + (key,)))}", mutant
