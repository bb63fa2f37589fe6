"""The live app: a person uses a simulated rehabilitation robot in the browser.

* :mod:`.controller` — one 1 kHz cycle: hand → device → safety layer → VCAC or guiding fixture
  → limiter → Cartesian impedance (:class:`LiveController`), parameters and their ranges;
* :mod:`.loop` — the cycle in its own process at 1 kHz (:class:`LoopProcess`), timing,
  watchdog; :mod:`.shm` — the lock-free shared memory between the processes;
* :mod:`.coupling` — the hand as a spring–damper to the gizmo; :mod:`.tracking` — the robot
  follows the command by Cartesian impedance;
* :mod:`.app`, :mod:`.scene` — the viser UI; :mod:`.recording` — Parquet + metrics.json;
* :mod:`.latency` — loop timing and drag-to-display latency with a real browser attached;
* ``rehabctl live`` (:mod:`.cli`). How to use it: docs/live.md.

Importing this package imports neither viser (only :mod:`.app` does) nor the simulation: the
names below load on first use, so that the small helper processes (:mod:`.floor`) and
modules (:mod:`.shm`, :mod:`.rt`, :mod:`.probe`) start in a fraction of a second.
"""

from importlib import import_module

_LAZY = {
    "CONSTRAINTS": ".controller",
    "PARAMETERS": ".controller",
    "LiveConfig": ".controller",
    "LiveController": ".controller",
    "LiveMode": ".controller",
    "VirtualCoupling": ".coupling",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CONSTRAINTS",
    "PARAMETERS",
    "LiveConfig",
    "LiveController",
    "LiveMode",
    "VirtualCoupling",
]
