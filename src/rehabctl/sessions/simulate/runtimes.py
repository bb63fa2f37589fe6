"""The repetition's runtimes on the virtual loops and the Panda in MuJoCo (the package doc):
:class:`ExerciseRuntime` and its kinds, :class:`RepetitionResult`, :func:`practice`."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ...errors import ParameterError
from ...sim.patient import PatientPlan, PlanOperator, VirtualPatient
from .. import measures as _measures
from ..exercises import Exercise

DT = 1e-3  # s, the loops' step (1 kHz)
RECORD_HZ = 100.0
SETTLE_S = 2.0
#: handle pointing down, flange axes parallel to the base (the paper 002 reproduction's)
ORIENTATION = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))


@dataclass
class RepetitionResult:
    """What a repetition produced: the recorded series, the parameters used, the measures
    (from the series) and events (safety flags)."""

    series: dict[str, NDArray]
    params: dict
    measures: dict
    events: list[dict] = field(default_factory=list)
    wall_s: float = 0.0


def _vec(name: str, arr: NDArray) -> dict[str, NDArray]:
    return {f"{name}_{i + 1}": np.ascontiguousarray(arr[:, i]) for i in range(3)}


def _safety_events(t: NDArray, flags: dict[str, NDArray]) -> list[dict]:
    """One event per kind of flag that was raised: first time and the number of steps."""
    out = []
    for kind, f in flags.items():
        on = np.asarray(f) > 0.5
        if np.any(on):
            k = int(np.argmax(on))
            out.append(
                {
                    "kind": "safety",
                    "message": f"{kind}: {int(on.sum())} control steps, first at t = {t[k]:.3f} s",
                    "t": float(t[k]),
                    "data": {"flag": kind, "steps": int(on.sum())},
                }
            )
    return out


def fixture_assistance(fixture, exercise: Exercise, assistance: dict[str, float]) -> None:
    """Set a guiding fixture's adaptable parameters (χ, f_assist) for a repetition; a name the
    assistance lacks keeps the exercise's value.

    Args:
        fixture: the :class:`~rehabctl.control.GuidingFixture`.
        exercise: the exercise (its controller's values).
        assistance: the repetition's values by name.
    """
    fixture.chi = assistance.get("chi", exercise.controller["chi"])
    fixture.f_assist = assistance.get("f_assist", exercise.controller["f_assist"])


def vcac_assistance(controller, exercise: Exercise, assistance: dict[str, float]) -> float:
    """Set VCAC's constraint strength γ for a repetition (the exercise's when the assistance
    lacks it).

    Args:
        controller: the :class:`~rehabctl.control.VirtualConstraintController`.
        exercise: the exercise (its controller's γ).
        assistance: the repetition's values by name.

    Returns:
        γ.

    Raises:
        ParameterError: γ outside [0, 1].
    """
    gamma = float(assistance.get("gamma", exercise.controller["gamma"]))
    if not 0.0 <= gamma <= 1.0:
        raise ParameterError(f"'gamma' must lie in [0, 1], got {gamma}")
    controller.strength = gamma
    return gamma


class ExerciseRuntime:
    """The loop objects of one exercise, built once per process (compiled kernels reused)."""

    def __init__(self, exercise: Exercise, robot: bool = False) -> None:
        if not isinstance(exercise, Exercise):
            raise ParameterError(f"'exercise' must be an Exercise, got {exercise!r}")
        self.exercise = exercise
        self.robot = bool(robot)
        self.path = exercise.arc_path
        self.every = round(1.0 / (DT * RECORD_HZ))

    @staticmethod
    def create(exercise: Exercise, robot: bool = False) -> ExerciseRuntime:
        """The runtime for ``exercise``'s kind (fixture or VCAC).

        Args:
            exercise: the exercise.
            robot: run a fixture exercise with the Franka Panda in MuJoCo (``--robot``).

        Returns:
            A :class:`FixtureRuntime` or a :class:`VcacRuntime`.
        """
        if exercise.kind == "fixture":
            return FixtureRuntime(exercise, robot)
        if robot:
            raise ParameterError(
                "'--robot' (the Panda in the loop) is available for fixture exercises; "
                f"{exercise.name!r} is a VCAC exercise (virtual dynamics only)"
            )
        return VcacRuntime(exercise)

    def plan(self, patient: VirtualPatient) -> tuple[PatientPlan, object]:
        """The patient's intent for one lap (module doc), sampled at :data:`DT`.

        Args:
            patient: the virtual patient (its current model, seed and bias).

        Returns:
            The plan (one lap plus :data:`SETTLE_S` [s]) and the patient model it came from.
        """
        model = patient.model()
        L = self.path.length
        duration = L / model.speed + model.ramp_time + SETTLE_S
        plan = model.plan(
            self.path,
            0.0,
            round(duration / DT) * DT,
            DT,
            patient.repetition_seed(),
            travel=L,
            bias=patient.bias(),
        )
        return plan, model

    def run(self, patient: VirtualPatient, assistance: dict[str, float]) -> RepetitionResult:
        """One repetition with the assistance given (the exercise's adaptable parameters).

        Args:
            patient: the virtual patient (not changed: :func:`practice` lets it learn).
            assistance: a value per name of the exercise's ``bounds``.

        Returns:
            The recorded series, the parameters used, the measures and the safety events.
        """
        for name in self.exercise.bounds:
            if name not in assistance:
                raise ParameterError(f"'assistance' lacks {name!r}")
        t0 = time.perf_counter()
        state_before = patient.state()
        plan, model = self.plan(patient)
        series, controller, events = self._simulate(plan, model, assistance)
        ex = self.exercise
        meas = _measures.compute(series, ex.reference, channel=ex.channel, travel=ex.travel)
        params = {
            "mode": "robot" if self.robot else "virtual",
            "controller": controller,
            "assistance": dict(assistance),
            "patient": {
                "seed": patient.seed,
                "repetition_seed": plan.seed,
                "state_before": state_before,
                "model": model.describe(),
                "bias_m": patient.bias().tolist(),
            },
            "dt_s": DT,
            "record_hz": RECORD_HZ,
        }
        return RepetitionResult(series, params, meas, events, time.perf_counter() - t0)


class FixtureRuntime(ExerciseRuntime):
    """Guiding fixture on the exercise's path: virtual loop, or the Panda (``robot``)."""

    def __init__(self, exercise: Exercise, robot: bool = False) -> None:
        super().__init__(exercise, robot)
        from ...control.fixture import GuidingFixture

        c = exercise.controller
        self.fixture = GuidingFixture(
            self.path,
            c["mass"],
            c["damping"],
            c["chi"],
            c["delta"],
            c["kappa"],
            c["f_assist"],
            c["max_force"],
        )
        if robot:
            from ...control.impedance import CartesianImpedance, FixtureImpedanceController
            from ...devices.mujoco_device import MujocoDevice
            from ...robots import panda
            from ...sim.panda import PandaFixtureLoop, inverse_kinematics
            from ...sim.patient import PatientModel

            self.robot_model = panda()
            R_d = np.array(ORIENTATION)
            imp = CartesianImpedance.from_robot(self.robot_model, R_d)
            self.controller = FixtureImpedanceController(self.fixture, imp)
            self.loop = PandaFixtureLoop(
                MujocoDevice(self.robot_model), self.controller, PatientModel()
            )
            self.q0 = inverse_kinematics(self.robot_model, self.path.position(0.0), R_d)
        else:
            from ...sim.fixture_virtual import FixtureVirtualLoop

            self.loop = FixtureVirtualLoop(self.fixture, DT)

    def _simulate(self, plan, model, assistance):
        fx = self.fixture
        fixture_assistance(fx, self.exercise, assistance)
        L = self.path.length
        sl = slice(0, None, self.every)
        if self.robot:
            self.loop.set_patient(model)
            log = self.loop.run(self.q0, plan, s0=0.0)
            s = np.r_[0.0, np.cumsum(log.arc_increments())] + log.s[0]
            cols = {
                "t": log.t,
                **_vec("x", log.x),
                **_vec("v", log.x_dot),
                "s": s,
                "s_dot": log.s_dot,
                **_vec("f_h", log.f_true),
                **_vec("f_robot", -log.f_el),
                "f_patient_path": log.f_tan,
                "f_robot_path": np.zeros(log.steps),
                "f_assist_path": np.full(log.steps, fx.f_assist),
                **_vec("x_d", log.x_d),
                **_vec("intent", log.intent),
                "normal_deviation": log.normal_deviation,
            }
            flags = {
                "barrier_saturated": log.barrier_saturated,
                "breached": log.breached,
                "force_clipped": log.force_clipped,
                "torque_saturated": log.torque_saturated,
            }
            loop_info = {"loop": "Franka Panda in MuJoCo, Cartesian impedance (paper 002)"}
        else:
            tr = self.loop.run(plan, model, s0=0.0)
            laps = np.r_[0.0, np.cumsum(tr.info["laps"][:-1])]
            cols = {
                "t": tr.t,
                **_vec("x", tr.x),
                **_vec("v", tr.x_dot),
                "s": tr.s + L * laps,
                "s_dot": tr.s_dot,
                **_vec("f_h", tr.force),
                **_vec("f_robot", -tr.elastic_force),
                "f_patient_path": np.sum(tr.tangent * tr.force, axis=1),
                "f_robot_path": np.zeros(tr.steps),
                "f_assist_path": np.full(tr.steps, fx.f_assist),
                **_vec("x_d", tr.x_d),
                **_vec("intent", plan.intent),
                "normal_deviation": tr.info["normal_deviation"],
            }
            flags = {k: tr.info[k] for k in ("barrier_saturated", "breached", "force_clipped")}
            loop_info = self.loop.describe()
        cols["safety_event"] = np.maximum.reduce([np.asarray(f) for f in flags.values()])
        series = {k: np.ascontiguousarray(np.asarray(v)[sl]) for k, v in cols.items()}
        events = _safety_events(np.asarray(cols["t"]), flags)
        controller = {"kind": "fixture", **fx.params, **loop_info}
        return series, controller, events


class VcacRuntime(ExerciseRuntime):
    """VCAC on the exercise's ellipse in the compiled virtual loop (perfect tracking)."""

    def __init__(self, exercise: Exercise) -> None:
        super().__init__(exercise, False)
        from ... import constraints
        from ...control import LinearTransversal, VirtualConstraintController
        from ...dynamics import MassDamper
        from ...sim.virtual import VirtualLoop

        c = exercise.controller
        e = exercise.path["ellipse"]
        self.ellipse = constraints.Ellipse(
            tuple(e["center"]), tuple(e["semi_axes"]), plane_height=e.get("height", 0.0)
        )
        gains = LinearTransversal.from_natural_frequency(c["omega_n"], c["zeta"], 2).gains
        self.controller = VirtualConstraintController(
            MassDamper([c["mass"]] * 3, [c["damping"]] * 3),
            self.ellipse,
            gains,
            strength=c["gamma"],
            max_correction=c["max_correction"],
        )
        self.loop = VirtualLoop(self.controller, PlanOperator(), DT)
        ref = exercise.reference
        self._ref_s = np.arange(len(ref.points)) * (self.path.length / len(ref.points))

    def _progress(self, x: NDArray) -> NDArray:
        """Unwrapped arc length of the nearest reference vertex (uniform in arc length)."""
        L = self.path.length
        s = self._ref_s[self.exercise.reference.nearest(x)]
        jumps = np.diff(s)
        s = s + L * np.r_[0.0, np.cumsum(np.round(-jumps / L))]
        return s - s[0] + 0.0

    def _simulate(self, plan, model, assistance):
        gamma = vcac_assistance(self.controller, self.exercise, assistance)
        w = PlanOperator.inputs(plan, model)
        theta0 = self.path.position(0.0)
        tr = self.loop.run(theta0, plan.steps * DT, gamma, seed=plan.seed, noise=w)
        sl = slice(0, None, self.every)
        x, v = tr.theta[sl], tr.dtheta[sl]
        tau, u = tr.tau[sl], tr.u[sl]
        s = self._progress(x)
        tangent = self.path.tangent(self.path.wrap(s))
        f_rob = u - tau
        series = {
            "t": np.ascontiguousarray(tr.t[sl]),
            **_vec("x", x),
            **_vec("v", v),
            "s": s,
            "s_dot": np.sum(tangent * v, axis=1),
            **_vec("f_h", tau),
            **_vec("f_robot", f_rob),
            "f_patient_path": np.sum(tangent * tau, axis=1),
            "f_robot_path": np.sum(tangent * f_rob, axis=1),
            "f_assist_path": np.zeros(len(s)),
            **_vec("intent", plan.intent[sl]),
            "h_1": np.ascontiguousarray(tr.h[sl, 0]),
            "h_2": np.ascontiguousarray(tr.h[sl, 1]),
            "gamma": np.ascontiguousarray(tr.gamma[sl]),
            "safety_event": np.ascontiguousarray(tr.saturated[sl]),
        }
        events = _safety_events(tr.t, {"correction_saturated": tr.saturated})
        c = self.exercise.controller
        controller = {
            "kind": "vcac",
            **{k: c[k] for k in ("mass", "damping", "omega_n", "zeta", "max_correction")},
            "gamma": gamma,
            "inverse": self.controller.inverse,
            "integrator": self.controller.integrator,
            "loop": "virtual dynamics, perfect tracking (paper 000's analysis)",
        }
        return series, controller, events


def practice(patient: VirtualPatient, result: RepetitionResult) -> None:
    """Let the virtual patient learn from the repetition (its RMS deviation and
    participation; a repetition in which nobody did work along the path counts as none).

    Args:
        patient: the virtual patient that did the repetition.
        result: the repetition's result (its ``params["patient"]`` gains ``state_after``).
    """
    m = result.measures
    p = m.get("participation")
    part = 0.0 if p is None or not math.isfinite(p) else float(p)
    patient.practice(float(m["rms_deviation_m"]), min(1.0, max(0.0, part)))
    result.params["patient"]["state_after"] = patient.state()
