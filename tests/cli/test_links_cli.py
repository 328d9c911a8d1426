"""The three examples of THEORY section 7 (a spiking actuator link, alone and with the
sensor link) through ``certify`` and ``simulate`` from the command line: certified,
every check of the actuator link in the certificate, and 0 envelope violations."""

from __future__ import annotations

import json

import pytest

# The commands' certify computed once per session and key (tests/conftest.py, memo_certify): these
# tests are about what the command does around the certificate.
pytestmark = pytest.mark.usefixtures("memo_certify")

# The manipulator's actuator link certifies through the nonlinear LMI route (about 9 s, the only
# fast-tier test that needed it: its golden is in the slow tier too); the cart-pendulum's two
# prove the same command path in the fast tier.
EXAMPLES_7 = ["cart_pendulum_actuator", "cart_pendulum_both",
              pytest.param("single_link_manipulator_actuator", marks=pytest.mark.slow)]
ACTUATOR_IDS = {"actuator.decoder_hurwitz", "actuator.amplitude_threshold", "actuator.decoder_input_rank",
                "actuator.decoder_zeros"}


@pytest.mark.parametrize("name", EXAMPLES_7)
def test_section_7_example_certifies_and_simulates_soundly(name, examples_dir, cli, tmp_path):
    spec = examples_dir / f"{name}.toml"
    cert_path, sim_path = tmp_path / "cert.json", tmp_path / "sim.json"
    res = cli("certify", spec, "--json", cert_path, "--quiet")
    assert res.code == 0, res.out + res.err
    cert = json.loads(cert_path.read_text())
    assert cert["certified"] and cert["bounds_certified"]
    checks = {c["id"]: c for c in cert["checks"]}
    assert ACTUATOR_IDS <= set(checks) and all(checks[i]["status"] == "pass" for i in ACTUATOR_IDS)
    sensor_spiking = name == "cart_pendulum_both"
    assert (checks["decoder_hurwitz"]["status"] == "pass") == sensor_spiking
    assert [lk["name"] for lk in cert["info"]["links"]] == (["sensor", "actuator"] if sensor_spiking
                                                            else ["actuator"])
    assert cert["info"]["dims"]["n_g"] == 1
    for b in cert["bounds"][1:]:
        assert b["ultimate_bound_xp"] > 0 and b["envelope"]["b"] > 0
        assert all(v > 0 for row in b["dwell_time_from_t0"] for v in row)
        assert "u_hat_e_norm" in b["tight"] and "actuator_gamma_z" in b["seed"]
    max_ics = ["--max-ics", "2"] if name.startswith("single_link") else []
    res = cli("simulate", spec, "--json", sim_path, "--quiet", *max_ics)
    assert res.code == 0, res.out + res.err
    sim = json.loads(sim_path.read_text())
    assert sim["validation"]["status"] == "sound" and sim["validation"]["envelope_violations"] == 0
    spiking = [r for r in sim["runs"] if r["case"] != "continuous"]
    assert len(spiking) == 3 and all(r["mean_spike_rate"] > 0 for r in spiking)


def test_the_case_of_two_links_names_both_thresholds(examples_dir, cli, tmp_path):
    res = cli("certify", examples_dir / "cart_pendulum_both.toml", "--json", tmp_path / "c.json")
    assert res.code == 0
    assert "sensor 0.001, actuator 0.1" in res.out
    cert = json.loads((tmp_path / "c.json").read_text())
    assert [b["case"] for b in cert["bounds"]][:2] == ["continuous", "Delta = sensor 0.0001, actuator 0.01"]
