"""The live app: a person uses a rehabilitation robot (simulated, or a robot through its
device) in the browser.

* :mod:`.controller` — one 1 kHz cycle over a :class:`rehabctl.devices.Device`: device →
  safety layer → control mode → limiter → Cartesian impedance (:class:`LiveController`);
  :mod:`.modes` — free, VCAC and the guiding fixture, each its own object; :mod:`.config` —
  parameters and their ranges, fixed choices, safety limits;
* :mod:`.environment` — the simulated side: the hand (mouse coupling or simulated patient) on
  a simulated device's hand port, or as a robot's wrench source;
* :mod:`.loop` — the cycle in its own process (:class:`LoopProcess`): :mod:`.scheduler` (the
  loop's deadlines or the robot's clock), :mod:`.cycle` (cycle body, recorder, watchdog,
  faults), :mod:`.layouts` and :mod:`.shm` — the lock-free shared memory between the processes;
* :mod:`.coupling` — the hand as a spring–damper to the gizmo; :mod:`.tracking` — the robot
  follows the command by Cartesian impedance; :mod:`.poses` — the drawn arm from q;
* :mod:`.app` (with :mod:`.app_scene`, :mod:`.app_teach`, :mod:`.app_updates`), :mod:`.scene`
  — the viser UI; :mod:`.secret` — the per-run key of the page and its websocket;
  :mod:`.hooks` — where a study plugs in its questionnaire; :mod:`.recording` — Parquet +
  metrics.json;
* :mod:`.latency` — loop timing and drag-to-display latency with a real browser attached
  (:mod:`.latency_results`: the causes of late periods, the targets met or missed, the summary);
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
