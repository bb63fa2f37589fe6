"""Safety layer: a filter between the measured wrench and the command that stays safe on bad
sensor data, faults and misuse (input guard, output limiter, controlled stop, energy tank,
typed events). See :mod:`rehabctl.safety.filter` for the guarantees and their derivation.

* :class:`SafetyConfig` — validated limits; :attr:`SafetyConfig.stop_cycles` bounds a stop.
* :class:`SafetyFilter` — guard + limiter around any admittance controller (two C calls).
* :class:`SafeController` — a VirtualConstraintController behind the filter, with the
  energy tank, as one compiled kernel (and rollouts in C).
* :class:`TorqueSafetyFilter` — the same for a joint-torque controller (paper 002's fixture +
  Cartesian impedance on the Panda): wrench and reading guard, watchdog, torque rate and torque
  limits (Franka's), controlled stop (:mod:`rehabctl.safety.torque`).
* :class:`SafetyEvent`, :class:`EventKind`, :class:`EventLog` — every intervention, counted.
"""

from . import presets
from .config import LimiterGains, SafetyConfig
from .controller import SafeController, pack_inputs
from .events import EventKind, EventLog, Mode, SafetyEvent, StopReason
from .filter import SafetyFilter, initial_state, param_vector, state_layout
from .torque import TorqueSafetyConfig, TorqueSafetyFilter

__all__ = [
    "EventKind",
    "EventLog",
    "LimiterGains",
    "Mode",
    "SafeController",
    "SafetyConfig",
    "SafetyEvent",
    "SafetyFilter",
    "StopReason",
    "TorqueSafetyConfig",
    "TorqueSafetyFilter",
    "initial_state",
    "pack_inputs",
    "param_vector",
    "presets",
    "state_layout",
]
