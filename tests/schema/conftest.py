"""Fixtures of the schema tests: the JSON Schemas of docs/schema/ and real outputs.

The outputs are made by the producers of today (``Certificate.to_dict``,
``StudyRun.to_dict``, ``Falsification.to_dict``, ``simulate --replay``) on small runs, and
serialised exactly as the CLI writes them (strict JSON, ``allow_nan=False``), so the
schemas are checked against live documents, never against a copy that could go stale.
"""

from __future__ import annotations

import json
import tomllib

import pytest
from jsonschema import Draft202012Validator
from schema_support import BOUNDED_NOISE, CART, FALSIFY_QUICK, SCHEMA_FILES, SHORT, SMALL_GAIN, load_schema, strict_json


@pytest.fixture(scope="session")
def validators() -> dict[str, Draft202012Validator]:
    return {name: Draft202012Validator(load_schema(name)) for name in SCHEMA_FILES}


@pytest.fixture(scope="session")
def cart_run():
    """examples/cart_pendulum.toml certified (verdict certified) and simulated briefly."""
    from memo import certified

    from spikecert.simulate import run_study
    from spikecert.spec import load_spec

    study = load_spec(CART)
    cert = certified(study)
    assert cert.verdict == "certified", cert.verdict
    run = run_study(study, cert, **SHORT)
    return strict_json(cert.to_dict()), strict_json(run.to_dict())


@pytest.fixture(scope="session")
def both_links_run():
    """examples/cart_pendulum_both.toml (sensor and actuator links spiking, THEORY
    section 7) certified and simulated briefly: per-link cases, links, n_g."""
    from memo import certified

    from spikecert.simulate import run_study
    from spikecert.spec import load_spec

    study = load_spec(CART.parent / "cart_pendulum_both.toml")
    cert = certified(study)
    assert cert.verdict == "certified", cert.verdict
    run = run_study(study, cert, **SHORT)
    return strict_json(cert.to_dict()), strict_json(run.to_dict())


@pytest.fixture(scope="session")
def no_bounds_run():
    """The cart-pendulum at a per-neuron threshold and at Delta = 1e308: stable, but the
    bound overflows (verdict stable_no_bounds, "inf" in the output, the case unvalidated
    in simulation).  (At 1e300 the bound is a finite 1e302 since fix24.4: only the norm's
    squares overflowed.)"""
    from spikecert.certify import certify
    from spikecert.simulate import run_study
    from spikecert.spec import load_spec_data

    data = tomllib.loads(CART.read_text(encoding="utf-8"))
    data["analysis"]["thresholds"] = [[[1e-3, 1e-3], [2e-3, 2e-3]], 1e308]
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


@pytest.fixture(scope="session")
def falsified():
    """examples/cart_pendulum.toml at Delta = 0.01 falsified briefly by the library, and its
    certificate with the attained values attached: (falsification, certificate)."""
    from memo import certified

    from spikecert.falsify import attach, falsify
    from spikecert.spec import load_spec

    study = load_spec(CART).with_thresholds([0.01])
    cert = certified(study)
    doc = falsify(study, cert, **FALSIFY_QUICK)
    return strict_json(doc.to_dict()), strict_json(attach(cert, doc, "f.json").to_dict())


@pytest.fixture(scope="session")
def falsified_bounded():
    """tests/falsify/data/bounded_noise.toml at a per-neuron threshold, falsified briefly:
    witnesses with bang-bang and kernel-sign signals on the bounded channels."""
    from spikecert.certify import certify
    from spikecert.falsify import falsify
    from spikecert.spec import load_spec_data

    data = tomllib.loads(BOUNDED_NOISE.read_text(encoding="utf-8"))
    data["analysis"]["thresholds"] = [[[0.01, 0.02]]]
    study = load_spec_data(data, name_hint="bounded_noise_per_neuron")
    cert = certify(study)
    assert cert.verdict == "certified", cert.verdict
    return strict_json(falsify(study, cert, **FALSIFY_QUICK).to_dict())


@pytest.fixture(scope="session")
def falsified_cli(tmp_path_factory):
    """The cart-pendulum through the CLI: ``falsify --json``, then ``simulate --replay
    --json`` and ``certify --attained --json`` on that document (each exits 0):
    (falsification, replay, certificate)."""
    from spikecert.cli import main

    out = tmp_path_factory.mktemp("falsified_cli")
    doc, replay, cert = out / "falsify.json", out / "replay.json", out / "cert.json"
    quick = ["--budget", str(FALSIFY_QUICK["budget"]), "--horizon", str(FALSIFY_QUICK["horizon"]),
             "--workers", str(FALSIFY_QUICK["workers"])]
    assert main(["falsify", str(CART), "--delta", "0.01", *quick, "--json", str(doc), "--quiet"]) == 0
    assert main(["simulate", str(CART), "--replay", str(doc), "--json", str(replay), "--quiet"]) == 0
    assert main(["certify", str(CART), "--delta", "0.01", "--attained", str(doc), "--json", str(cert),
                 "--quiet"]) == 0
    return tuple(json.loads(p.read_text(encoding="utf-8")) for p in (doc, replay, cert))
