"""Fixtures of the schema tests: the three JSON Schemas of docs/schema/ and real outputs.

The outputs are made by the producers of today (``Certificate.to_dict``,
``StudyRun.to_dict``) on small runs, and serialised exactly as the CLI writes them
(strict JSON, ``allow_nan=False``), so the schemas are checked against live documents,
never against a copy that could go stale.
"""

from __future__ import annotations

import json
import tomllib

import pytest
from jsonschema import Draft202012Validator
from schema_support import CART, SCHEMA_FILES, SHORT, SMALL_GAIN, load_schema, strict_json


@pytest.fixture(scope="session")
def validators() -> dict[str, Draft202012Validator]:
    return {name: Draft202012Validator(load_schema(name)) for name in SCHEMA_FILES}


@pytest.fixture(scope="session")
def cart_run():
    """examples/cart_pendulum.toml certified (verdict certified) and simulated briefly."""
    from spikecert.certify import certify
    from spikecert.simulate import run_study
    from spikecert.spec import load_spec

    study = load_spec(CART)
    cert = certify(study)
    assert cert.verdict == "certified", cert.verdict
    run = run_study(study, cert, **SHORT)
    return strict_json(cert.to_dict()), strict_json(run.to_dict())


@pytest.fixture(scope="session")
def no_bounds_run():
    """The cart-pendulum at a per-neuron threshold and at Delta = 1e300: stable, but the
    bound of 1e300 overflows (verdict stable_no_bounds, "inf" in the output, the case
    unvalidated in simulation)."""
    from spikecert.certify import certify
    from spikecert.simulate import run_study
    from spikecert.spec import load_spec_data

    data = tomllib.loads(CART.read_text(encoding="utf-8"))
    data["analysis"]["thresholds"] = [[[1e-3, 1e-3], [2e-3, 2e-3]], 1e300]
    study = load_spec_data(data, name_hint="cart_no_bounds")
    cert = certify(study)
    assert cert.verdict == "stable_no_bounds", cert.verdict
    run = run_study(study, cert, **SHORT)
    assert run.status == "unvalidated", run.status
    return strict_json(cert.to_dict()), strict_json(run.to_dict())


@pytest.fixture(scope="session")
def not_certified_run(tmp_path_factory):
    """examples/failing/small_gain.toml through the CLI: ``certify --json`` on the file, and
    ``simulate --json`` on a JSON copy with a [simulation] table (the failing examples have
    none). Both exit 1 (not certified)."""
    from spikecert.cli import main

    out = tmp_path_factory.mktemp("not_certified")
    spec = out / "small_gain.json"
    data = tomllib.loads(SMALL_GAIN.read_text(encoding="utf-8"))
    data["simulation"] = {"horizon": SHORT["horizon"], "initial_conditions": [[0.1], [-0.1]]}
    spec.write_text(json.dumps(data), encoding="utf-8")
    assert main(["certify", str(SMALL_GAIN), "--json", str(out / "cert.json"), "--quiet"]) == 1
    assert main(["simulate", str(spec), "--json", str(out / "sim.json"), "--quiet", "--workers", "1"]) == 1
    cert = json.loads((out / "cert.json").read_text(encoding="utf-8"))
    sim = json.loads((out / "sim.json").read_text(encoding="utf-8"))
    assert cert["verdict"] == "not_certified"
    return cert, sim
