"""The witnesses of certificate version 3 (issue 29): iss_lmi carries its verified LMI
solution, written to the document's ``witnesses`` block (not to the check's entry, whose
content the goldens pin) and read back exactly; version 2 documents are still read."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spikecert.certify import certify
from spikecert.certify.result import CERTIFICATE_VERSION, Certificate


@pytest.fixture(scope="module")
def pendulum_cert(small_pendulum_spec):
    return certify(small_pendulum_spec)


def test_iss_lmi_carries_its_solution_in_the_witnesses_block(pendulum_cert):
    res = pendulum_cert.check("iss_lmi")
    assert res.status == "pass"
    w = res.witness
    assert w["decay_rate"] == res.data["decay_rate"] == res.margin
    n = pendulum_cert.info["dims"]["n_p"] + pendulum_cert.info["dims"]["n_f"] + pendulum_cert.info["dims"]["n_c"]
    assert np.shape(w["P"]) == (n, n) and np.array_equal(w["P"], np.transpose(w["P"]))
    assert w["groups"] == list(res.data["gains"])
    doc = pendulum_cert.to_dict()
    assert doc["version"] == CERTIFICATE_VERSION == 3
    assert set(doc["witnesses"]) == {"iss_lmi"}
    assert all("witness" not in c for c in doc["checks"])  # the checks' entries are as in version 2
    back = Certificate.from_dict(json.loads(json.dumps(doc)))
    wb = back.check("iss_lmi").witness
    assert np.array_equal(np.array(wb["P"]), w["P"]) and wb["decay_rate"] == w["decay_rate"]  # exact round trip
    assert back.to_dict() == doc | {"wall_time_s": back.wall_time_s}


def test_a_version_2_document_is_read_without_witnesses(pendulum_cert):
    doc = pendulum_cert.to_dict()
    old = {k: v for k, v in doc.items() if k != "witnesses"} | {"version": 2}
    back = Certificate.from_dict(old)
    assert back.check("iss_lmi").witness == {} and back.check("iss_lmi").data == pendulum_cert.check("iss_lmi").data
    with pytest.raises(ValueError, match="version 1"):
        Certificate.from_dict(doc | {"version": 1})
