"""One repetition of an exercise with a virtual patient: the existing controllers and loops,
the common series columns (:mod:`rehabctl.sessions.measures`) and the measures.

* fixture exercises: :class:`~rehabctl.control.GuidingFixture` in the virtual loop
  :class:`~rehabctl.sim.fixture_virtual.FixtureVirtualLoop` (ideal impedance, one compiled
  rollout), or with ``robot=True`` the Franka Panda in MuJoCo under the Cartesian impedance
  (:class:`~rehabctl.sim.panda.PandaFixtureLoop`, the paper 002 reproduction's loop);
* VCAC exercises: :class:`~rehabctl.control.VirtualConstraintController` in the compiled
  virtual loop :class:`~rehabctl.sim.virtual.VirtualLoop` (perfect tracking).

A repetition is one lap: the patient's intent starts at rest at s = 0, goes once round the
path at the patient's own pace and stops (:meth:`rehabctl.sim.patient.PatientModel.plan` with
``travel = L``), then 2 s more are recorded for the hand to settle. The loops run at 1 kHz;
the series keep every 10th sample (100 Hz: the motion and every modelled force have their
power below 10 Hz, the band SPARC looks at). Measures are computed from that recorded series,
exactly as they would be from a stored one.
"""

from __future__ import annotations

from .device import (
    VCAC_TRACKING_DAMPING,
    VCAC_TRACKING_STIFFNESS,
    DeviceFaulted,
    DeviceRuntime,
    PatientWrench,
    patient_source,
)
from .runtimes import (
    DT,
    ORIENTATION,
    RECORD_HZ,
    SETTLE_S,
    ExerciseRuntime,
    FixtureRuntime,
    RepetitionResult,
    VcacRuntime,
    practice,
)

__all__ = [
    "DT",
    "ORIENTATION",
    "RECORD_HZ",
    "SETTLE_S",
    "VCAC_TRACKING_DAMPING",
    "VCAC_TRACKING_STIFFNESS",
    "DeviceFaulted",
    "DeviceRuntime",
    "ExerciseRuntime",
    "FixtureRuntime",
    "PatientWrench",
    "RepetitionResult",
    "VcacRuntime",
    "patient_source",
    "practice",
]
