"""The contract of an encoder (THEORY sections 1-3 and 7), written as scipy's
``OdeSolver`` writes a solver's: what certify, simulate and the loader ask of one.

An encoder turns one link's source signal (n channels) into spikes.  An encoder kind
must implement:

1. **The set its integrated error lives in**: :meth:`AbstractEncoder.error_box`, the box
   [lo, hi] that E_i(t) = int_0^t (s_i - s_spikes,i) stays in for all t >= 0, in threshold
   units (the E-box of THEORY 2; every bound of certify is a linear functional of it), and
   :meth:`AbstractEncoder.error_functional`, the functional certify bounds a link's part
   of a row with (:class:`ErrorFunctional`: the E-box against the kernel's derivative H
   by default; a leaky encoder's potentials' box against H + a K, THEORY 9.2).
2. **Its dwell time given a bound on its input**: :meth:`AbstractEncoder.dwell_time`,
   the least time between two spikes of each neuron when the input it integrates is
   bounded (THEORY 3.9; the certificate's min_interspike_time and dwell_time_from_t0), and
   its inverse :meth:`AbstractEncoder.input_bound` (the checks that read the bound behind
   a dwell time).
3. **Its conditions, as certificate lines**: :attr:`AbstractEncoder.conditions`, the
   ids of the checks of :func:`spikecert.certify.registry.link_checks` that hold it to
   its box (integrate-and-fire: ``amplitude_threshold``, alpha = Delta; a regional
   condition is one more id there).
4. **The parameters it reads from a spec**: :attr:`AbstractEncoder.spec_keys` (name ->
   what it is, for the spec schema's hints and the loader's unknown-key errors),
   :meth:`AbstractEncoder.read_params` (the kind's own parameters of a table, checked:
   none for integrate-and-fire) and :meth:`AbstractEncoder.from_spec`, the encoder of a
   link at given thresholds.
5. **The compiled scan/fire pair the simulator calls**: :attr:`AbstractEncoder.kernel_code`,
   the key of its pair in :data:`spikecert.simulate.simulator.KERNEL_ENCODERS`
   (``KERNEL_ENCODERS[code] = EncoderPair.of(scan, fire)``: two jitted functions with the
   signatures of ``spikecert.simulate._kernels.EncoderPair``).  The simulator passes
   the loop's pair to its kernel as function arguments, and the kernel is compiled (and
   cached on disk) once per pair: registering the pair is all a kind needs to simulate.
   A kind may reuse integrate-and-fire's scan or fire.  An encoder without a pair of its
   own certifies but does not simulate (the simulator refuses it, naming its link).

and hold, per neuron (n x 2: the positive neuron of each channel, then the negative):
``thresholds``, ``amplitudes``, ``initial_potential``, with ``gain`` (the kappa a decoder
absorbs, :func:`absorbed_gain`), ``ratios`` and ``n_y``; its constructor takes those three
arrays as keywords.  A new kind is one module that subclasses :class:`AbstractEncoder` (or
:class:`~spikecert.model.encoders.iaf.IntegrateAndFire`) and one line of
:data:`spikecert.model.ENCODERS` (tests/model/test_encoder_kind.py registers one from a test).

**One kind per loop.**  The spiking links of a loop share one encoder kind:
:class:`~spikecert.model.ClosedLoop` refuses links of two kinds, naming both links.  Their
neurons are one stacked encoder (:attr:`spikecert.model.ClosedLoop.spike_encoder`, built
with the kind's constructor from the links' rows), whose box and dwell time certify
bounds and whose one pair the kernel runs.  A loop mixing kinds would need a combined
kind (one class whose box, dwell time and pair handle both, e.g. dispatching on a
per-channel code inside the pair); none exists yet.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

__all__ = ["AbstractEncoder", "ErrorFunctional", "absorbed_gain"]


def absorbed_gain(ratios: np.ndarray) -> np.ndarray:
    """kappa_i, the gain of channel i's encoder that the decoder absorbs (B_f diag(kappa),
    THEORY section 1): the mean of the channel's two amplitude/threshold ratios, exact when
    they are equal (check amplitude_threshold).  The one place kappa is computed."""
    return np.asarray(ratios, dtype=float).mean(axis=1)


@dataclass(frozen=True)
class ErrorFunctional:
    """Which kernel functional and which box bound a link's part of a row (THEORY 9.0, 9.2).

    For a row r with kernel K(u) = r exp(A u) B_e (atom K(0), H = K'), the link's part is
    -sum_i R_ri(t).  ``leak`` None: R = K(0) E(t) + int H E(t - u) du with E in the box
    [``lo``, ``hi``] (the ideal E-box, ``spikecert.certify.bounds.box_response``).
    ``leak`` (n_y x 2, a_il per neuron): the box is the potentials' range Xi in
    [-Delta_i2, Delta_i1] = [``lo``, ``hi``], the kernel of neuron l is H + a_il K (atom
    K(0)), and |R| <= max(up, down) (up = Delta_1 pos_1 + Delta_2 neg_2, down =
    Delta_1 neg_1 + Delta_2 pos_2) for all t, plus sup_t |K| ``initial`` in a bound from
    t = 0 (``initial`` = |Xi_i(0)|, 0 in the limsup: K(t) -> 0).
    """

    lo: np.ndarray
    hi: np.ndarray
    leak: np.ndarray | None = None
    initial: np.ndarray | None = None

    @property
    def ideal(self) -> bool:
        """The E-box functional of THEORY 2 (no leak)."""
        return self.leak is None


class AbstractEncoder:
    """The base of every encoder kind: the contract of the module docstring."""

    #: Its name in :data:`~spikecert.model.ENCODERS` and in a spec (``encoder.kind``).
    kind: ClassVar[str]
    #: The kernel's code of its scan/fire pair (item 5).
    kernel_code: ClassVar[int]
    #: The keys of its spec table, each with what it is (item 4).
    spec_keys: ClassVar[dict[str, str]]
    #: The ids of its conditions in a link's checks (item 3).
    conditions: ClassVar[tuple[str, ...]] = ("amplitude_threshold",)

    thresholds: np.ndarray
    amplitudes: np.ndarray
    initial_potential: np.ndarray
    broadcast: bool

    def error_box(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - the contract
        """Item 1: the box [lo, hi] of the integrated error, per channel."""
        raise NotImplementedError

    def error_functional(self) -> ErrorFunctional:
        """Item 1: the functional certify bounds the link's part of a row with: by default
        the E-box of :meth:`error_box` against the kernel's derivative (THEORY 2)."""
        lo, hi = self.error_box()
        return ErrorFunctional(lo, hi)

    def dwell_time(self, pos: np.ndarray, neg: np.ndarray) -> np.ndarray:  # pragma: no cover - the contract
        """Item 2: each neuron's least time between spikes, its input bounded by ``pos``
        (the positive neurons', per channel) and ``neg``."""
        raise NotImplementedError

    def input_bound(self, dwell: np.ndarray) -> np.ndarray:  # pragma: no cover - the contract
        """Item 2's inverse: the input bound per neuron whose dwell time is ``dwell``."""
        raise NotImplementedError

    @classmethod
    def from_spec(cls, thresholds: np.ndarray, ratio: np.ndarray,
                  initial_fraction: np.ndarray, **params: Any) -> "AbstractEncoder":  # pragma: no cover
        """Item 4: the encoder of a spec's table at ``thresholds`` (``params``: :meth:`read_params`)."""
        raise NotImplementedError

    @classmethod
    def read_params(cls, table: Mapping[str, Any], prefix: str) -> dict[str, Any]:
        """Item 4: the keyword arguments of :meth:`from_spec` that a spec's encoder table at
        ``prefix`` gives beyond thresholds, ratios and initial potentials, checked
        (SpecError naming ``prefix.<key>``); none by default."""
        return {}

    @classmethod
    def stack(cls, encoders: "tuple[AbstractEncoder, ...]") -> "AbstractEncoder":
        """One encoder whose rows are those of ``encoders`` (all of this kind), in order
        (``spikecert.model.stacked_encoder``)."""
        return cls(thresholds=np.vstack([e.thresholds for e in encoders]),  # type: ignore[call-arg]
                   amplitudes=np.vstack([e.amplitudes for e in encoders]),
                   initial_potential=np.vstack([e.initial_potential for e in encoders]))

    def with_thresholds(self, thresholds: np.ndarray, *, name: str = "encoder") -> "AbstractEncoder":
        """The same encoder at other thresholds."""  # pragma: no cover - the contract
        raise NotImplementedError

    def for_channels(self, n: int) -> "AbstractEncoder":  # pragma: no cover - the contract
        """A broadcast encoder with one pair of neurons per channel of ``n``."""
        raise NotImplementedError

    @property
    def n_y(self) -> int:
        return self.thresholds.shape[0]

    @property
    def ratios(self) -> np.ndarray:
        """alpha / Delta per neuron."""
        return self.amplitudes / self.thresholds

    @property
    def gain(self) -> np.ndarray:
        """kappa per channel: the gain the decoder absorbs (:func:`absorbed_gain`)."""
        return absorbed_gain(self.ratios)
