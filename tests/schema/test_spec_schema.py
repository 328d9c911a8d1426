"""docs/schema/spec.schema.json against the spec loader (spikecert/spec).

The schema is sound (it refuses no spec the loader accepts, except ``name`` and
``description``, which it types as strings) and complete where JSON Schema can be: every
structural refusal of the loader (an unknown key, a missing key, a wrong type, a value
outside its set) is a refusal of the schema too. Its tables and keys are those of
:data:`spikecert.spec.schema.KEYS`, in both directions.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import keyword
import math
import random
import sys
import tomllib
import warnings
from pathlib import Path

import pytest
from schema_support import ROOT, errors, load_schema
from specfiles import single_loop

from spikecert.errors import SpecError
from spikecert.spec import load_spec
from spikecert.spec.loader import RESERVED, load_spec_data
from spikecert.spec.schema import FREE_TABLES, KEYS

EXAMPLES = ROOT / "examples"
REFERENCE = EXAMPLES / "single_link_manipulator.toml"
LTI = EXAMPLES / "failing" / "small_gain.toml"  # an lti controller with A, B, C, D
BOTH_LINKS = EXAMPLES / "cart_pendulum_both.toml"  # version 2, both links spiking

# Every spec file the suite reads: the examples users copy, the failing examples (valid
# format, failing certification) and the specs of the tests' own data directories.
# The network specs (THEORY 10) are a document of their own, without a JSON Schema yet.
SPEC_FILES = single_loop(
    set(EXAMPLES.glob("*.toml")) | set(EXAMPLES.glob("failing/*.toml"))
    | set((ROOT / "tests").glob("**/specs/*.toml")) | set((ROOT / "tests").glob("**/data/*.toml"))
    | set((ROOT / "tests").glob("fuzz/corpus/*.toml"))
)
BROKEN_SPECS = sorted(EXAMPLES.glob("broken/*.toml"))

# Broken examples that the loader refuses for a reason no JSON Schema can see: the
# schema must accept them (the test says so when it starts to refuse one: then move it
# out of here). A broken example not listed must be refused by the schema.
BROKEN_NOT_EXPRESSIBLE = {
    "repeated_decoder_eigenvalue": "the observer design refuses the spec because the decoder's repeated "
                                   "eigenvalue -5 makes a mode of (A_cont, B_cont) uncontrollable: a property of "
                                   "the matrices' values (PBH rank test), not of the file's structure",
}

# Loader messages that are about structure (keys, types, allowed values) and never about
# values, shapes or expressions: the schema must refuse every spec the loader refuses so.
STRUCTURAL = (
    "is not a known key", "is missing", "is not true/false", "is not a table", "is not a number or an expression",
    "an expression must be a string or a number", "is not a non-empty list", "no threshold given",
    "is not a whole number in", "is not a valid parameter name", "is a reserved name",
    "is not a supported spec version", "is not a row", "is not a matrix", "is not a list of names",
    "is not a known controller type", "does not apply to", "both given", "is a flat list",
    "expression is longer than", "is too long",
)

# Where the schema is stricter than the loader, on purpose: ``name`` is read with str()
# and ``description`` not at all, but both are documented as text and typed as strings,
# so an editor flags ``name = 3``.
STRICTER_THAN_LOADER = frozenset({("name",), ("description",)})


def _read(path: Path) -> dict:
    return tomllib.loads(path.read_text(encoding="utf-8"))


def _loader_refusal(data) -> str | None:
    """The loader's message for ``data``, or None when it loads."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load_spec_data(data)
    except SpecError as exc:
        return str(exc)
    return None


@pytest.fixture(scope="module")
def spec_validator(validators):
    return validators["spec"]


def test_the_spec_files_are_found():
    names = {p.name for p in SPEC_FILES}
    assert {"single_link_manipulator.toml", "cart_pendulum.toml", "small_gain.toml"} <= names
    assert len(SPEC_FILES) >= 25 and BROKEN_SPECS


@pytest.mark.parametrize("path", SPEC_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_valid_spec_validates(path, spec_validator):
    load_spec(path)  # valid format (a failing example fails certification, not loading)
    assert errors(spec_validator, _read(path)) == []


@pytest.mark.parametrize("path", BROKEN_SPECS, ids=lambda p: p.stem)
def test_broken_examples_are_refused_where_the_schema_can_see_why(path, spec_validator):
    with pytest.raises(SpecError):
        load_spec(path)
    found = errors(spec_validator, _read(path))
    if path.stem in BROKEN_NOT_EXPRESSIBLE:
        assert found == [], f"the schema now refuses {path.name}: move it out of BROKEN_NOT_EXPRESSIBLE"
    else:
        assert found, (f"{path.name} is refused by the loader but valid for the schema: refuse it in the schema, "
                       "or list it in BROKEN_NOT_EXPRESSIBLE with the reason")


# --------------------------------------------------------------------------- structural refusals

DELETE = object()


def _at(data, path: str):
    """The container and key that ``path`` ("plant.nonlinearity.phi", "simulation.grid.0.num") names."""
    *parents, last = path.split(".")
    node = data
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node[p]
    return node, int(last) if isinstance(node, list) else last


def _edit(base: Path, *edits):
    data = _read(base)
    for edit in edits:
        if edit[0] == "rename":
            node, key = _at(data, edit[1])
            node[edit[2]] = node.pop(key)
        else:
            node, key = _at(data, edit[0])
            if edit[1] is DELETE:
                del node[key]
            else:
                node[key] = copy.deepcopy(edit[1])
    return data


# (id, base spec, edits): each is refused by the loader and must be refused by the schema.
BROKEN_EDITS = [
    # unknown keys, in every kind of table
    ("top-level typo", REFERENCE, [("simulations", {"horizon": 1})]),
    ("plant key", REFERENCE, [("plant.a", [[1]])]),
    ("nonlinearity typo", REFERENCE, [("rename", "plant.nonlinearity.lipschitz", "lipshitz")]),
    ("encoder plural", REFERENCE, [("encoder.thresholds", [0.1])]),
    ("decoder D", REFERENCE, [("decoder.D", [[0]])]),
    ("controller key", REFERENCE, [("controller.K", [[1, 2, 3, 4]])]),
    ("noise typo", REFERENCE, [("rename", "noise.signals", "signal")]),
    ("disturbance key", REFERENCE, [("disturbance", {"bound": [1]})]),
    ("analysis singular", REFERENCE, [("rename", "analysis.thresholds", "threshold")]),
    ("simulation typo", REFERENCE, [("rename", "simulation.horizon", "horizont")]),
    ("grid range key", REFERENCE, [("simulation.grid.0.steps", 3)]),
    # missing keys
    ("no version", REFERENCE, [("version", DELETE)]),
    ("no plant", REFERENCE, [("plant", DELETE)]),
    ("no plant.A", REFERENCE, [("plant.A", DELETE)]),
    ("no phi", REFERENCE, [("plant.nonlinearity.phi", DELETE)]),
    ("no decoder.B", REFERENCE, [("decoder.B", DELETE)]),
    ("no controller type", REFERENCE, [("controller.type", DELETE)]),
    ("no observer poles", REFERENCE, [("controller.observer_poles", DELETE)]),
    ("no threshold at all", REFERENCE, [("analysis", DELETE)]),
    ("no grid start", REFERENCE, [("simulation.grid.0.start", DELETE)]),
    ("lti without D", LTI, [("controller.D", DELETE)]),
    ("lti A without B", LTI, [("controller.B", DELETE)]),
    # wrong types and values outside their set
    ("version 2", REFERENCE, [("version", 2)]),
    ("version text", REFERENCE, [("version", "1")]),
    ("version bool", REFERENCE, [("version", True)]),
    ("plant not a table", REFERENCE, [("plant", 3)]),
    ("matrix bool", REFERENCE, [("plant.A", True)]),
    ("matrix flat list", REFERENCE, [("plant.B", [0, 0, 0, 1])]),
    ("matrix entry list", REFERENCE, [("plant.A", [[0, 1, 0, [0]], ["-b", 0, "b", 0], [0, 0, 0, 1], [0, 0, 0, 0]])]),
    ("matrix entry bool", REFERENCE, [("decoder.C", [[True]])]),
    ("states not a list", REFERENCE, [("plant.states", "x1")]),
    ("states numbers", REFERENCE, [("plant.states", [1, 2, 3, 4])]),
    ("phi empty", REFERENCE, [("plant.nonlinearity.phi", [])]),
    ("phi not a list", REFERENCE, [("plant.nonlinearity.phi", "-a*sin(z + x1s)")]),
    ("phi blank", REFERENCE, [("plant.nonlinearity.phi", ["  "])]),
    ("expression too long", REFERENCE, [("plant.y0", ["x1s + " + "0 + " * 600 + "0", 0, "x3s", 0])]),
    ("region not pairs", REFERENCE, [("plant.nonlinearity.region", [[-1, 0, 1]])]),
    ("unknown controller type", REFERENCE, [("controller.type", "pid")]),
    ("copy_nonlinearity text", REFERENCE, [("controller.copy_nonlinearity", "yes")]),
    ("observer with D", REFERENCE, [("controller.D", [[0, 0, 0, 0]])]),
    ("lti with poles", LTI, [("controller.state_poles", [-1])]),
    ("poles nested", REFERENCE, [("controller.state_poles", [[-1, -2, -3, -4]])]),
    ("ratio zero", REFERENCE, [("encoder.amplitude_ratio", 0)]),
    ("potential above 1", REFERENCE, [("encoder.initial_potential", 2)]),
    ("threshold rows of 3", LTI, [("encoder.threshold", [[0.01, 0.01, 0.01]])]),
    ("thresholds empty", REFERENCE, [("analysis.thresholds", [])]),
    ("thresholds scalar", REFERENCE, [("analysis.thresholds", 0.1)]),
    ("threshold negative", REFERENCE, [("analysis.thresholds", [0.01, -0.1])]),
    ("noise bound negative", REFERENCE, [("noise.bounds", [0, 0, -1, "none"])]),
    ("noise bound bool", REFERENCE, [("noise.bounds", [True, 0, 0, 0])]),
    ("noise not a table", REFERENCE, [("noise", ["0.1*sin(t)"])]),
    ("horizon zero", REFERENCE, [("simulation.horizon", 0), ("simulation.window", DELETE)]),
    ("window scalar", REFERENCE, [("simulation.window", 9)]),
    ("grid num zero", REFERENCE, [("simulation.grid.0.num", 0)]),
    ("grid num fraction", REFERENCE, [("simulation.grid.0.num", 2.5)]),
    ("grid endpoint text", REFERENCE, [("simulation.grid.0.endpoint", "no")]),
    ("grid and initial conditions", REFERENCE, [("simulation.initial_conditions", [[0, 0, 0, 0]])]),
    ("threshold in both places", REFERENCE, [("encoder.threshold", 0.5)]),
    ("link threshold and analysis", BOTH_LINKS, [("links.actuator.encoder.threshold", 0.2)]),
    ("sensor threshold and analysis", BOTH_LINKS, [("links.sensor.encoder.threshold", 1e-3)]),
    ("x_f0 table", REFERENCE, [("simulation.x_f0", {"start": 0})]),
    ("parameters not a table", LTI, [("parameters", [1, 2])]),
    ("parameter reserved", REFERENCE, [("parameters.t", 1)]),
    ("parameter function name", REFERENCE, [("parameters.sin", 1)]),
    ("parameter keyword", REFERENCE, [("parameters.lambda", 1)]),
    ("parameter underscore", REFERENCE, [("parameters._a", 1)]),
    ("parameter not a name", REFERENCE, [("parameters.2a", 1)]),
    ("parameter bool", REFERENCE, [("parameters.a", True)]),
]


@pytest.mark.parametrize("base, edits", [pytest.param(b, e, id=i) for i, b, e in BROKEN_EDITS])
def test_structural_errors_are_refused_by_loader_and_schema(base, edits, spec_validator):
    data = _edit(base, *edits)
    refusal = _loader_refusal(data)
    assert refusal is not None, "the loader accepts this edit: it is not a broken spec"
    assert errors(spec_validator, data), f"the schema accepts what the loader refuses: {refusal}"


def test_the_edited_bases_are_valid(spec_validator):
    """The refusals above come from the edits, not from the bases."""
    for base in (REFERENCE, LTI, BOTH_LINKS):
        assert _loader_refusal(_read(base)) is None and errors(spec_validator, _read(base)) == []


# --------------------------------------------------------------------------- one declaration of the keys


def _closed_tables(schema: dict) -> dict[str, set[str]]:
    """Every table of the schema that refuses unknown keys, named as in KEYS ("" the top
    level, "a.b" a nested table, "a.b[]" the tables of an array), with its keys."""
    found: dict[str, set[str]] = {}

    def resolve(ref: str) -> dict:
        node = schema
        for part in ref.removeprefix("#/").split("/"):
            node = node[part]
        return node

    def walk(node, path: str, depth: int = 0) -> None:
        if not isinstance(node, dict) or depth > 20:
            return
        if "$ref" in node:
            walk(resolve(node["$ref"]), path, depth + 1)
        for branch in ("allOf", "anyOf", "oneOf"):
            for sub in node.get(branch, []):
                walk(sub, path, depth + 1)
        if "properties" in node and node.get("additionalProperties") is False:
            found.setdefault(path, set()).update(node["properties"])
        for key, sub in node.get("properties", {}).items():
            walk(sub, f"{path}.{key}" if path else key, depth + 1)
        if "items" in node:
            walk(node["items"], f"{path}[]", depth + 1)

    walk(schema, "")
    return found


def test_schema_tables_and_keys_are_those_of_KEYS():
    tables = _closed_tables(load_schema("spec"))
    assert tables == {section: set(keys) for section, keys in KEYS.items()}


def test_free_tables_take_names_of_your_own():
    schema = load_schema("spec")
    for table in FREE_TABLES:
        node = schema["properties"][table]
        assert "properties" not in node and isinstance(node["additionalProperties"], dict)
        assert "propertyNames" in node


def test_parameter_names_follow_the_loader():
    names = load_schema("spec")["properties"]["parameters"]["propertyNames"]
    assert set(names["not"]["enum"]) == set(RESERVED) | set(keyword.kwlist)
    from jsonschema import Draft202012Validator

    check = Draft202012Validator(names)
    for name in ("a", "x1s", "M", "f_2", "α"):
        assert name.isidentifier() and check.is_valid(name), name
    for name in ("_a", "2a", "a.b", "a-b", "", "t", "pi", "eye", "lambda"):
        assert not check.is_valid(name), name


def test_expression_length_is_the_parsers():
    from spikecert.expr import MAX_LENGTH

    assert load_schema("spec")["$defs"]["expression"]["maxLength"] == MAX_LENGTH


# --------------------------------------------------------------------------- fuzzed specs


def _specfuzz():
    """tests/fuzz/specfuzz.py (a plain module of the fuzz tests), imported once."""
    if "specfuzz" not in sys.modules:
        spec = importlib.util.spec_from_file_location("specfuzz", ROOT / "tests" / "fuzz" / "specfuzz.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["specfuzz"] = module
        spec.loader.exec_module(module)
    return sys.modules["specfuzz"]


def _has_null(node) -> bool:
    if isinstance(node, dict):
        return any(_has_null(v) for v in node.values())
    if isinstance(node, list):
        return any(_has_null(v) for v in node)
    return node is None


def _has_non_finite(node) -> bool:
    if isinstance(node, dict):
        return any(_has_non_finite(v) for v in node.values())
    if isinstance(node, list):
        return any(_has_non_finite(v) for v in node)
    return isinstance(node, float) and not math.isfinite(node)


FUZZ_INPUTS = 400


def test_fuzzed_specs_schema_and_loader_agree_on_structure(spec_validator):
    """The fuzz engine's random edits of every seed spec (keys, values, shapes): where the
    schema refuses, the loader refuses too (but for STRICTER_THAN_LOADER), and where the
    loader refuses for a STRUCTURAL reason, the schema refuses too. Skipped inputs: text
    that is no longer TOML/JSON, JSON null (TOML has none; the loader reads it as absent in
    places) and non-finite floats (JSON has none)."""
    fuzz = _specfuzz()
    seeds = fuzz.corpus()
    disagreements, compared = [], 0
    for k in range(FUZZ_INPUTS):
        rnd = random.Random(k)
        seed = rnd.choice(seeds)
        suffix, text = fuzz.mutate(rnd, seed)
        try:
            data = json.loads(text) if suffix == ".json" else tomllib.loads(text)
        except (ValueError, RecursionError):
            continue
        if not isinstance(data, dict) or _has_null(data) or _has_non_finite(data):
            continue
        try:
            schema_errors = list(spec_validator.iter_errors(data))
        except RecursionError:  # deeply nested input: the loader refuses it as too deep
            continue
        compared += 1
        refusal = _loader_refusal(data)
        strict = [e for e in schema_errors if tuple(e.absolute_path)[:1] not in STRICTER_THAN_LOADER]
        if refusal is None and strict:
            disagreements.append(f"#{k} ({seed.name}): loads, but the schema refuses: {strict[0].message[:150]} "
                                 f"at {list(strict[0].absolute_path)}")
        if refusal is not None and not schema_errors and any(s in refusal for s in STRUCTURAL):
            disagreements.append(f"#{k} ({seed.name}): the loader refuses ({refusal}), the schema accepts")
    assert compared > FUZZ_INPUTS // 2
    assert disagreements == []
