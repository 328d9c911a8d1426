"""Encoders behind a contract and a registry (spikecert/model/encoders, issue 25): a new
encoder kind is one class and one line of ENCODERS (plus, for a compiled scan/fire pair of
its own, one line of KERNEL_ENCODERS).  The kinds registered here, from the test, certify
and simulate through the registry like the integrate-and-fire encoder they derive from."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spikecert.certify import certify
from spikecert.errors import SpecError
from spikecert.model import ENCODERS, AbstractEncoder, Encoder, IntegrateAndFire, Link
from spikecert.model.channels import CHANNELS, IDEAL, AbstractChannel
from spikecert.model.encoders import ClampedIntegrateAndFire, LeakyIntegrateAndFire, RefractoryIntegrateAndFire
from spikecert.simulate import simulate_one
from spikecert.simulate.simulator import KERNEL_ENCODERS
from spikecert.spec import load_spec

SMALL = Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml"
BOTH = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum_both.toml"


class CopiedIntegrateAndFire(IntegrateAndFire):
    """A new kind that is the integrate-and-fire encoder under another name, run by its
    compiled pair: what the registry has to carry for a kind."""

    kind = "iaf-copy"


class Uncompiled(IntegrateAndFire):
    """A kind without a compiled scan/fire pair: it certifies, the simulator refuses it."""

    kind = "uncompiled"
    kernel_code = 99


def _spec(tmp_path: Path, kind: str) -> Path:
    text = SMALL.read_text(encoding="utf-8").replace("[encoder]\n", f'[encoder]\nkind = "{kind}"\n', 1)
    path = tmp_path / f"{kind}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_registry_and_the_contract():
    assert ENCODERS == {"iaf": IntegrateAndFire, "iaf-refractory": RefractoryIntegrateAndFire,
                        "lif": LeakyIntegrateAndFire, "iaf-clamp": ClampedIntegrateAndFire}
    assert Encoder is IntegrateAndFire and issubclass(RefractoryIntegrateAndFire, IntegrateAndFire)
    assert issubclass(IntegrateAndFire, AbstractEncoder) and IntegrateAndFire.kind == "iaf"
    assert IntegrateAndFire.kernel_code in KERNEL_ENCODERS
    assert set(IntegrateAndFire.spec_keys) == {"threshold", "amplitude_ratio", "initial_potential"}
    assert CHANNELS == {"ideal": type(IDEAL)} and IDEAL.ideal and Link("sensor").channel is IDEAL
    enc = IntegrateAndFire(thresholds=[[0.1, 0.2]], initial_potential=[[0.05, 0.0]])
    lo, hi = enc.error_box()
    np.testing.assert_allclose([lo[0], hi[0]], [-0.05 - 0.2, 0.05], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(enc.dwell_time(np.array([2.0]), np.array([0.0])), [[0.05, np.inf]])


def test_the_refractory_kind_has_the_ideal_box_and_dwell_time_and_stacks_its_periods():
    """THEORY 9.1.2: where the window never binds the trajectory is the ideal one, so the box
    and the dwell time are integrate-and-fire's; its rows stack with their own periods."""
    kw = dict(thresholds=[[0.1, 0.2]], initial_potential=[[0.05, 0.0]])
    ref, ideal = RefractoryIntegrateAndFire(**kw, refractory=1e-3), IntegrateAndFire(**kw)
    for mine, theirs in zip(ref.error_box(), ideal.error_box()):
        np.testing.assert_array_equal(mine, theirs)
    np.testing.assert_array_equal(ref.dwell_time(np.array([2.0]), np.array([0.0])), [[0.05, np.inf]])
    other = RefractoryIntegrateAndFire(thresholds=[[0.3, 0.3]], refractory=[[0.0, 2e-3]])
    stacked = RefractoryIntegrateAndFire.stack((ref, other))
    np.testing.assert_array_equal(stacked.refractory, [[1e-3, 1e-3], [0.0, 2e-3]])
    np.testing.assert_array_equal(stacked.thresholds, [[0.1, 0.2], [0.3, 0.3]])
    np.testing.assert_array_equal(RefractoryIntegrateAndFire(0.1, refractory=1e-3).for_channels(3).refractory,
                                  np.full((3, 2), 1e-3))
    with pytest.raises(SpecError, match="finite number >= 0"):
        RefractoryIntegrateAndFire(0.1, refractory=-1.0)
    with pytest.raises(SpecError, match="not the semantics of the kind 'iaf-refractory'"):
        RefractoryIntegrateAndFire(0.1, refractory=1e-3, mode="clamp")
    clamp = ClampedIntegrateAndFire(0.1, refractory=1e-3).for_channels(2)
    assert clamp.mode == "clamp" and type(clamp) is ClampedIntegrateAndFire
    np.testing.assert_array_equal(clamp.error_box()[1], IntegrateAndFire(0.1).for_channels(2).error_box()[1])
    np.testing.assert_allclose(clamp.dwell_time(np.array([1.0, 2.0]), np.array([4.0, 0.0])),
                               [[0.101, 0.026], [0.051, np.inf]])
    assert type(ClampedIntegrateAndFire.stack((clamp, clamp))) is ClampedIntegrateAndFire


def test_a_kind_registered_from_a_test_certifies_and_simulates_through_the_registry(tmp_path, monkeypatch):
    monkeypatch.setitem(ENCODERS, "iaf-copy", CopiedIntegrateAndFire)
    study = load_spec(_spec(tmp_path, "iaf-copy"))
    assert type(study.loops[0].encoder) is CopiedIntegrateAndFire
    reference = load_spec(SMALL)
    cert, ref = certify(study), certify(reference)
    assert cert.verdict == ref.verdict == "certified"
    assert [b.ultimate_bound_xp for b in cert.bounds] == [b.ultimate_bound_xp for b in ref.bounds]
    assert [b.min_interspike_time for b in cert.bounds] == [b.min_interspike_time for b in ref.bounds]
    copied = simulate_one(study.loops[0], [0.3, 0.0], horizon=1.0, window=(0.9, 1.0))
    plain = simulate_one(reference.loops[0], [0.3, 0.0], horizon=1.0, window=(0.9, 1.0))
    assert copied.n_spikes == plain.n_spikes > 0
    np.testing.assert_array_equal(copied.x_p, plain.x_p)


def test_a_kind_without_a_compiled_pair_certifies_and_is_refused_by_the_simulator(tmp_path, monkeypatch):
    monkeypatch.setitem(ENCODERS, "uncompiled", Uncompiled)
    study = load_spec(_spec(tmp_path, "uncompiled"))
    assert certify(study).verdict == "certified"
    with pytest.raises(SpecError, match=r"encoder.*'uncompiled'.*no compiled scan/fire pair"):
        simulate_one(study.loops[0], [0.3, 0.0], horizon=1.0, window=(0.9, 1.0))


def test_an_unknown_kind_names_the_place_and_the_kinds(tmp_path):
    with pytest.raises(SpecError, match=r'encoder\.kind.*"iaf"'):
        load_spec(_spec(tmp_path, "leaky"))


def test_a_channel_that_is_not_ideal_is_refused_until_it_is_implemented():
    class Lossy(AbstractChannel):
        kind = "lossy"
        kernel_code = 1

        @property
        def ideal(self) -> bool:
            return False

    with pytest.raises(SpecError, match=r"links\.sensor\.channel.*'lossy'"):
        Link("sensor", channel=Lossy())


def test_the_simulator_hands_the_kernel_the_pair_registered_under_the_encoders_code(monkeypatch):
    """The dispatch is the registry's: whatever pair KERNEL_ENCODERS holds under the loop's
    code is the one the kernel is called with (the continuous baseline: integrate-and-fire's)."""
    import spikecert.simulate.simulator as S

    seen = []

    class Called(Exception):
        pass

    def spy(ode, enc, pair, *rest):
        seen.append(pair)
        raise Called

    monkeypatch.setattr(S.K, "run_kernel", spy)
    monkeypatch.setitem(ENCODERS, "iaf-copy", CopiedIntegrateAndFire)
    mine = S.K.EncoderPair.of(S.K._scan_channel, S.K._fire)
    monkeypatch.setitem(KERNEL_ENCODERS, 0, mine)
    loop = load_spec(SMALL).loops[0]
    for continuous in (False, True):
        with pytest.raises(Called):
            simulate_one(loop, [0.3, 0.0], horizon=1.0, window=(0.9, 1.0), continuous=continuous)
    assert seen[0] is mine and seen[1] is mine


def test_the_spiking_links_of_a_loop_share_one_kind_which_their_stacked_encoder_keeps():
    """One kind per loop (the encoder contract): links of two kinds are refused naming both,
    and the neurons of links of one kind stack into an encoder of that kind (its box and
    dwell time certify, its pair simulates), not into integrate-and-fire."""
    from dataclasses import replace

    loop = load_spec(BOTH).loops[0]
    sensor, actuator = loop.spiking
    copy = {lk.name: replace(lk, encoder=CopiedIntegrateAndFire(thresholds=lk.encoder.thresholds,
                                                                  amplitudes=lk.encoder.amplitudes,
                                                                  initial_potential=lk.encoder.initial_potential))
            for lk in (sensor, actuator)}
    with pytest.raises(SpecError, match=r"links\.actuator\.encoder: has an encoder of kind 'iaf-copy' and the "
                                        r"sensor link one of kind 'iaf'.*one encoder kind"):
        replace(loop, links=(sensor, copy["actuator"]))
    both = replace(loop, links=(copy["sensor"], copy["actuator"]))
    stacked = both.spike_encoder
    assert type(stacked) is CopiedIntegrateAndFire
    np.testing.assert_array_equal(stacked.thresholds, loop.spike_encoder.thresholds)
    np.testing.assert_array_equal(stacked.amplitudes, loop.spike_encoder.amplitudes)
    np.testing.assert_array_equal(stacked.initial_potential, loop.spike_encoder.initial_potential)
