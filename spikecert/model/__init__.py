"""The closed loop as data: plant, links (encoder, channel, decoder), controller, signals.

All objects are immutable.  They can be built from a spec file
(:func:`spikecert.spec.load_spec`) or directly from Python; an LTI plant may be
given as a :class:`control.StateSpace` via :meth:`Plant.from_statespace`.

The one place where the parts are put together is :meth:`ClosedLoop.lower`,
which returns the numeric form (:class:`LoweredLoop`) that both ``certify`` and
``simulate`` work from (THEORY section 1):

    x_p' = A_p x_p + B_p u + F_p d + psi(x_p)        y = C_p x_p + y_0 + w
    x_f' = A_f x_f + B_f y_s                          y_hat = C_f x_f
    x_c' = A_c x_c + B_c y_hat + c_0 + G_c (phi(H_c x_c) - phi(0))
    u    = C_c x_c + D_c y_hat + u_0

with psi(x) = psi_0 + G (phi(H x) - phi(0)), phi acting componentwise.

One module per concept: ``parts`` (plant, nonlinearity, decoder, controllers),
``signals``, ``encoders`` (the encoder contract and :data:`ENCODERS`), ``channels``
(:data:`CHANNELS`), ``links``, ``loop`` (:class:`ClosedLoop`), ``lowering``
(:class:`LoweredLoop`), ``study`` (:class:`Study`, the window rule) and
``fingerprint``; every public name is importable from ``spikecert.model``.
"""

from .channels import CHANNELS as CHANNELS
from .channels import IdealChannel as IdealChannel
from .encoders import ENCODERS as ENCODERS
from .encoders import AbstractEncoder as AbstractEncoder
from .encoders import IntegrateAndFire as IntegrateAndFire
from .fingerprint import loop_fingerprint as loop_fingerprint
from .links import ACTUATOR as ACTUATOR
from .links import LINKS as LINKS
from .links import ROLES as ROLES
from .links import SENSOR as SENSOR
from .links import ActuatorLink as ActuatorLink
from .links import Encoder as Encoder
from .links import Link as Link
from .links import Role as Role
from .links import absorbed_gain as absorbed_gain
from .links import stacked_encoder as stacked_encoder
from .loop import ClosedLoop as ClosedLoop
from .lowering import LoweredLink as LoweredLink
from .lowering import LoweredLoop as LoweredLoop
from .lowering import SpikingLink as SpikingLink
from .parts import REALIZATION_ATOL as REALIZATION_ATOL
from .parts import REALIZATION_RTOL as REALIZATION_RTOL
from .parts import Decoder as Decoder
from .parts import LTIController as LTIController
from .parts import Nonlinearity as Nonlinearity
from .parts import ObserverController as ObserverController
from .parts import Plant as Plant
from .signals import NO_SIGNAL as NO_SIGNAL
from .signals import Signal as Signal
from .study import DEFAULT_HORIZON as DEFAULT_HORIZON
from .study import DEFAULT_WINDOW_START as DEFAULT_WINDOW_START
from .study import SimulationSettings as SimulationSettings
from .study import Study as Study
from .study import metric_window as metric_window
from .study import window_for as window_for

__all__ = [
    "Nonlinearity",
    "Plant",
    "Encoder",
    "Decoder",
    "LTIController",
    "ObserverController",
    "Signal",
    "ActuatorLink",
    "Link",
    "AbstractEncoder",
    "IntegrateAndFire",
    "ENCODERS",
    "IdealChannel",
    "CHANNELS",
    "Role",
    "ROLES",
    "ClosedLoop",
    "LoweredLink",
    "SpikingLink",
    "LoweredLoop",
    "SimulationSettings",
    "Study",
    "loop_fingerprint",
    "window_for",
    "metric_window",
]
