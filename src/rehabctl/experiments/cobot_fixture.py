"""Paper 002 §IV: a guiding virtual fixture on a Franka Panda in MuJoCo, simulated patient.

The therapist's demonstration is a figure-eight (lemniscate of Gerono, 0.30 m × 0.15 m in the
horizontal plane at (0.5, 0, 0.3) m in the Panda's base frame, one 8 s loop sampled at 1 kHz
with 0.5 mm noise, :func:`rehabctl.paths.figure_eight_demonstration`), fitted by the smoothing
spline of eq. (28)–(29) (2 Hz cut-off) and reparameterised by arc length (closed path,
L ≈ 0.91 m). The Panda (MuJoCo, URDF torque limits 87/87/87/87/12/12/12 N·m, F/T sensor under
a 0.2 kg handle) runs the controller at 1 kHz: the proxy of eq. (7)–(8) driven by the measured
force, the band-type elastic force of eq. (24)–(27) (κ = 1000 N/m tangentially, saturated at
50 N), the Cartesian impedance of eq. (9)–(15) with the sign fixes, orientation held (handle
pointing down, flange axes parallel to the base axes), and the null-space joint-range objective
of eq. (30)–(32) with the square. M(q) and b(q, q̇) come from the controller's own model; it
sees only q, q̇ and the F/T wrench.

The patient (:mod:`rehabctl.sim.patient`) is an impedance towards an intent point that runs
along the path at 0.1 m/s and drifts off it (15 mm per axis below 0.5 Hz), with force noise
and saturation. A trial is the 1 s start ramp plus one lap of the intent (10.1 s); statistics
use t ≥ 1 s. Conditions: χ ∈ {100, 500, 2500} N/m × δ ∈ {0.01, 0.02, 0.03} m with m = 5 kg,
b = 15 N·s/m (the sweep, Fig. 8–11); m = 1 kg, b = 3 N·s/m at χ = 500 N/m, δ = 0.03 m
(Fig. 12); F_a = ±1 N at the same χ, δ with m = 5, b = 15 (Fig. 13). Ten repetitions each;
repetition r uses patient seed 1000·seed + r in every condition (common random numbers), so
conditions are compared on the same patients. Trials are tasks of :mod:`rehabctl.engine`
(local processes or Ray; the seed is part of each trial, so the engine does not change them).
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .. import paths
from ..control.fixture import GuidingFixture, saturation_radius
from ..control.impedance import CartesianImpedance, FixtureImpedanceController, ImpedanceGains
from ..engine import Executor, LocalExecutor, Task, per_worker
from ..paths.demo import DemoConfig, build_path
from ..robots import panda
from ..safety import TorqueSafetyFilter, presets
from ..sim.panda import PandaFixtureLoop, TrialLog, inverse_kinematics, passivity_balance
from ..sim.patient import PatientModel
from .results import (
    Claim,
    ClaimOverSeeds,
    ClaimSpec,
    ExperimentResult,
    Source,
    over_seeds,
    settle,
)

NAME = "cobot-fixture"

#: handle pointing down: flange x along base x, flange z along −base z (axes parallel to the base)
ORIENTATION = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))
GROUPS = ("sweep", "light", "assist")


@dataclass(frozen=True)
class CobotConfig:
    chis: tuple[float, ...] = (100.0, 500.0, 2500.0)  # N/m
    deltas: tuple[float, ...] = (0.01, 0.02, 0.03)  # m
    repetitions: int = 10
    mass: float = 5.0  # kg, proxy (sweep)
    damping: float = 15.0  # N s/m
    light_mass: float = 1.0  # kg (Fig. 12)
    light_damping: float = 3.0  # N s/m
    condition_chi: float = 500.0  # N/m: χ of the m, b and assist comparisons (not printed)
    condition_delta: float = 0.03  # m (Fig. 12: δ = 0.03 m)
    assist: tuple[float, ...] = (1.0, -1.0)  # N (Fig. 13)
    kappa: float = 1000.0  # N/m, tangential spring (eq. 25; not printed)
    max_force: float = 50.0  # N, saturation of the barrier (docs: Math, barrier saturation)
    laps: float = 1.0  # intent laps per trial after the ramp
    s0: float = 0.0  # m, start on the path
    dt: float = 1e-3  # s (1 kHz)
    seed: int = 0
    workers: int = 2
    passivity_tolerance: float = 0.0  # J: the margin of the accounted inequality (none)
    assist_tolerance: float = 0.15  # N: 15 % of F_a, the shift must be recognisably the printed one
    series_every: int = 10  # Parquet and box-plot samples every 10 ms
    convergence_check: bool = True  # re-run one trial at dt/2 (passivity residual ∝ dt)
    safety: bool = True  # the loop behind the torque safety layer (presets.panda_torque)
    demo: DemoConfig = field(default_factory=DemoConfig)
    patient: PatientModel = field(default_factory=PatientModel)
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)


def default_config(seed: int | None = None, robot: bool = True) -> CobotConfig:
    """The paper's conditions. The robot is always in the loop (``robot`` is accepted for the
    ``reproduce`` interface and ignored)."""
    cfg = CobotConfig()
    return replace(cfg, seed=cfg.seed if seed is None else int(seed))


def condition_name(group: str, chi, delta, mass, damping, f_assist=0.0) -> str:
    """The key of a condition: ``{group}_chi{χ}_delta{δ}_m{m}_b{b}`` (+ ``_fa{±F_a}``)."""
    extra = f"_fa{f_assist:+g}" if f_assist else ""
    return f"{group}_chi{chi:g}_delta{delta:g}_m{mass:g}_b{damping:g}{extra}"


def n_workers(cfg: CobotConfig, n_specs: int) -> int:
    """Processes for ``n_specs`` trials: ``cfg.workers``, at most the CPUs and the trials."""
    return max(1, min(int(cfg.workers), os.cpu_count() or 1, n_specs))


@dataclass(frozen=True)
class TrialSpec:
    group: str  # "sweep", "light" or "assist"
    chi: float
    delta: float
    mass: float
    damping: float
    f_assist: float
    rep: int
    seed: int

    @property
    def label(self) -> str:
        name = condition_name(
            self.group, self.chi, self.delta, self.mass, self.damping, self.f_assist
        )
        return f"{name}_r{self.rep}"


def trial_specs(cfg: CobotConfig) -> list[TrialSpec]:
    """Every trial: the χ × δ sweep, then the light-proxy and the assist/resist trials."""
    seeds = [1000 * cfg.seed + r for r in range(cfg.repetitions)]
    out = [
        TrialSpec("sweep", c, d, cfg.mass, cfg.damping, 0.0, r, s)
        for c, d in itertools.product(cfg.chis, cfg.deltas)
        for r, s in enumerate(seeds)
    ]
    c, d = cfg.condition_chi, cfg.condition_delta
    out += [
        TrialSpec("light", c, d, cfg.light_mass, cfg.light_damping, 0.0, r, s)
        for r, s in enumerate(seeds)
    ]
    out += [
        TrialSpec("assist", c, d, cfg.mass, cfg.damping, fa, r, s)
        for fa in cfg.assist
        for r, s in enumerate(seeds)
    ]
    return out


def n_trials(cfg: CobotConfig) -> int:
    """Progress ticks of :func:`run`: every trial, plus the time-step convergence check."""
    return len(trial_specs(cfg)) + (1 if cfg.convergence_check else 0)


def trial_duration(cfg: CobotConfig, path_length: float) -> float:
    """T_r + laps·L/v, rounded to whole steps [s]."""
    p = cfg.patient
    T = p.ramp_time + cfg.laps * path_length / p.speed
    return round(T / cfg.dt) * cfg.dt


class TrialRunner:
    """Everything one process needs to run trials: path, robot, kernels, loop, start pose."""

    def __init__(self, cfg: CobotConfig) -> None:
        self.cfg = cfg
        self.path = build_path(cfg.demo)
        self.robot = panda()
        R_d = np.array(ORIENTATION)
        imp = CartesianImpedance.from_robot(self.robot, R_d, cfg.gains)
        fx = GuidingFixture(
            self.path,
            cfg.mass,
            cfg.damping,
            cfg.chis[0],
            cfg.deltas[0],
            cfg.kappa,
            max_force=cfg.max_force,
        )
        self.controller = FixtureImpedanceController(fx, imp)
        lo, hi = np.asarray(self.robot.joint_ranges).T
        safe = TorqueSafetyFilter(presets.panda_torque(lo, hi)) if cfg.safety else None
        self.loop = PandaFixtureLoop(self.robot, self.controller, cfg.patient, safety=safe)
        self.q0 = inverse_kinematics(self.robot, self.path.position(cfg.s0), R_d)
        self.duration = trial_duration(cfg, self.path.length)
        self.K_D = imp.damping_matrix

    def run(self, spec: TrialSpec) -> dict:
        cfg = self.cfg
        fx = self.controller.fixture
        fx.mass, fx.damping = spec.mass, spec.damping
        fx.chi, fx.delta = spec.chi, spec.delta
        fx.f_assist = spec.f_assist
        plan = cfg.patient.plan(self.path, cfg.s0, self.duration, cfg.dt, spec.seed)
        t0 = time.perf_counter()
        log = self.loop.run(self.q0, plan, s0=cfg.s0)
        wall = time.perf_counter() - t0
        bal = passivity_balance(log, spec.damping, self.K_D, spec.f_assist, cfg.passivity_tolerance)
        return summarize(spec, log, bal, cfg, wall, self.robot.torque_limits, self.path)


def residual_bound(bal, dt: float) -> float:
    """(Δt/2)·TV(P) [J], P the net power of the balance (supplied − dissipated, per step).

    The energies are sums of powers sampled once per step (left rectangle rule) and the
    simulator integrates with a first-order step, so the balance closes only to first order in
    Δt; for the rectangle rule the error is bounded by (Δt/2) times the total variation of the
    integrand, which makes this the a-priori tolerance of the balance (the dt-halving check of
    :func:`dt_convergence` confirms the order)."""
    P = np.diff(bal.supplied - bal.dissipated) / dt
    return float(0.5 * dt * np.sum(np.abs(np.diff(P)))) if len(P) > 1 else 0.0


def _normal_force(log: TrialLog, force: np.ndarray) -> np.ndarray:
    t = log.tangent
    return np.linalg.norm(force - t * np.sum(t * force, axis=1, keepdims=True), axis=1)


def stop_tick(log: TrialLog) -> int | None:
    """The first tick at which the torque safety layer no longer ran the controller (a
    controlled stop, or a controller fault it stopped the arm for), or None."""
    if log.tau_command is None:
        return None
    idle = np.isnan(log.tau_command).any(axis=1)
    return int(np.argmax(idle)) if idle.any() else None


def path_distance(path: paths.Path, x: np.ndarray, n: int = 4000) -> np.ndarray:
    """Distance [m] of each row of ``x`` to the path, against ``n`` samples of it (the
    samples lie ≤ L/n apart, so the error is ≤ L/(2n): 0.1 mm for a 0.8 m path)."""
    _, p = path.sample(n)
    out = np.empty(len(x))
    for i in range(0, len(x), 128):  # blocks of (128 × n × 3) doubles
        blk = x[i : i + 128]
        out[i : i + 128] = np.sqrt(
            np.min(np.sum((blk[:, None, :] - p[None, :, :]) ** 2, axis=2), axis=1)
        )
    return out


def summarize(
    spec: TrialSpec,
    log: TrialLog,
    bal,
    cfg: CobotConfig,
    wall: float,
    torque_limits,
    path: paths.Path | None = None,
) -> dict:
    """Scalar metrics, box-plot samples and the down-sampled series of one trial.

    A trial the torque safety layer stopped (:func:`stop_tick`) is measured as the fixture
    saw it up to the stop (its output freezes there); ``stopped_at_s`` says when, and, given
    the ``path``, ``path_distance_after_stop_max_m`` how far the braked arm went from the path
    afterwards (every 10 ms).
    """
    win = log.t >= cfg.patient.ramp_time
    nd = log.normal_deviation
    k_stop = stop_tick(log)
    in_loop = log.steps if k_stop is None else max(k_stop, 1)  # ticks the fixture ran
    after_stop = None
    if k_stop is not None and path is not None:
        after_stop = float(np.max(path_distance(path, log.x[k_stop :: cfg.series_every])))
    fn_meas = _normal_force(log, log.f_meas)
    fn_true = _normal_force(log, log.f_true)
    f_tan_true = np.sum(log.tangent * log.f_true, axis=1)
    fmeas_norm = np.linalg.norm(log.f_meas, axis=1)
    ratio = np.max(np.abs(log.tau) / np.asarray(torque_limits), axis=1)
    metrics = {
        "normal_deviation_mean_m": float(np.mean(nd[win])),
        "normal_deviation_max_m": float(np.max(nd[:in_loop])),
        "normal_deviation_p95_m": float(np.percentile(nd[win], 95)),
        "tangential_deviation_mean_abs_m": float(np.mean(np.abs(log.tangential_deviation[win]))),
        "normal_force_mean_N": float(np.mean(fn_meas[win])),
        "normal_force_peak_N": float(np.max(fn_meas[win])),
        "normal_force_true_mean_N": float(np.mean(fn_true[win])),
        "normal_force_true_peak_N": float(np.max(fn_true[win])),
        "force_peak_N": float(np.max(fmeas_norm[win])),
        "tangential_force_mean_N": float(np.mean(log.f_tan[win])),
        "tangential_force_mean_abs_N": float(np.mean(np.abs(log.f_tan[win]))),
        "tangential_force_true_mean_N": float(np.mean(f_tan_true[win])),
        "proxy_speed_mean_m_per_s": float(np.mean(log.s_dot[win])),
        # the fixture's flags while it is in the loop (after a stop its output is frozen)
        "barrier_saturated_steps": int(np.sum(log.barrier_saturated[:in_loop])),
        "breached_steps": int(np.sum(log.breached[:in_loop])),
        "force_clipped_steps": int(np.sum(log.force_clipped[:in_loop])),
        "fixture_ticks": int(in_loop),
        "torque_saturated_steps": int(np.sum(log.torque_saturated)),
        "max_torque_ratio": float(np.max(ratio)),
        "w_start": float(log.w[0]),
        "w_max": float(np.max(log.w)),
        "orientation_error_max_rad": float(np.max(log.orientation_error)),
        "force_measurement_error_rms_N": float(
            np.sqrt(np.mean(np.sum((log.f_meas - log.f_true)[win] ** 2, axis=1)))
        ),
        "passivity": {
            **bal.summary(),
            # eq. (20) as printed: S(t) − S(0) ≤ ∫ẋᵀF_h dt (no assist, curvature or sensing)
            "printed_worst_excess_J": float(np.max((bal.stored - bal.human)[1:]))
            if log.steps > 1
            else 0.0,
            "residual_bound_J": residual_bound(bal, log.dt),
        },
        "safety_layer": log.parameters.get("safety"),  # torque guard/limiter events (counts)
        "stopped_at_s": None if k_stop is None else float(log.t[k_stop]),
        "path_distance_after_stop_max_m": after_stop,
        "wall_s": wall,
        "simulated_s": float(log.steps * log.dt),
    }
    e = cfg.series_every
    sl = slice(0, None, e)
    samples = {
        "normal_deviation": nd[win][::e],
        "normal_force": fn_meas[win][::e],
        "tangential_force": log.f_tan[win][::e],
    }
    series = {"t": log.t[sl], "s": log.s[sl], "s_dot": log.s_dot[sl]}
    for name, arr in (("x", log.x), ("x_d", log.x_d), ("f_meas", log.f_meas)):
        for i in range(3):
            series[f"{name}_{i + 1}"] = arr[sl, i]
    for i in range(3):
        series[f"f_true_{i + 1}"] = log.f_true[sl, i]
        series[f"intent_{i + 1}"] = log.intent[sl, i]
    series.update(
        {
            "normal_deviation": nd[sl],
            "tangential_force": log.f_tan[sl],
            "normal_force": fn_meas[sl],
            "storage": log.storage[sl, 0],
            "stored_minus_initial": bal.stored[sl],
            "human_work": bal.human[sl],
            "supplied": bal.supplied[sl],
            "dissipated": bal.dissipated[sl],
            "passivity_margin": bal.margin[sl],
            "balance_residual": bal.residual[sl],
            "w": log.w[sl],
            "safety_event": np.maximum(
                np.maximum(log.barrier_saturated, log.breached), log.force_clipped
            )[sl],
        }
    )
    return {
        "spec": asdict(spec),
        "label": spec.label,
        "metrics": metrics,
        "samples": samples,
        "series": series,
    }


# ----------------------------------------------------------------------------- parallel runs
def run_trial(cfg: CobotConfig, spec: TrialSpec) -> dict:
    """One trial on this worker's :class:`TrialRunner` (built once per process)."""
    return per_worker(TrialRunner, cfg).run(spec)


def run_trials(
    cfg: CobotConfig,
    specs: list[TrialSpec],
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
    runner: TrialRunner | None = None,
) -> tuple[dict[str, dict], dict[str, float]]:
    """Run ``specs`` group by group on ``executor`` (default: :func:`n_workers` local
    processes; in this process for 1 worker); returns the summaries by label, in the order of
    ``specs``, and the wall time of each group [s]. A trial's seed is in its spec, so results
    do not depend on the engine or on which worker ran which trial.

    ``runner`` (a test's modified controller) runs every trial on that object, one after the
    other in this process (it cannot travel to workers by reference); no executor then."""
    results: dict[str, dict] = {}
    walls: dict[str, float] = {}
    phases = [[s for s in specs if s.group == g] for g in GROUPS]
    phases = [p for p in phases if p]
    if runner is not None:
        for phase in phases:
            t0 = time.perf_counter()
            for s in phase:
                res = runner.run(s)
                results[res["label"]] = res
                if progress:
                    progress(res["label"])
            walls[phase[0].group] = time.perf_counter() - t0
        return results, walls
    ex = executor or LocalExecutor(n_workers(cfg, len(specs)))
    try:
        for phase in phases:
            t0 = time.perf_counter()
            tasks = [Task(s.label, run_trial, (cfg, s)) for s in phase]
            for res in ex.map(tasks, progress=progress, checkpoint=checkpoint):
                results[res["label"]] = res
            walls[phase[0].group] = time.perf_counter() - t0
    finally:
        if executor is None:
            ex.close()
    return results, walls


# ----------------------------------------------------------------------------- aggregation
def _mean(xs) -> float:
    return float(np.mean(xs)) if len(xs) else math.nan


def condition_metrics(results: dict[str, dict], specs: list[TrialSpec]) -> dict[str, dict]:
    """Per condition (group, χ, δ, m, b, F_a): means over repetitions and extremes."""
    keyf = lambda s: (s.group, s.chi, s.delta, s.mass, s.damping, s.f_assist)  # noqa: E731
    out: dict[str, dict] = {}
    for key, grp in itertools.groupby(sorted(specs, key=keyf), key=keyf):
        ms = [results[s.label]["metrics"] for s in grp]
        g, c, d, m, b, fa = key
        name = condition_name(*key)
        pas = [x["passivity"] for x in ms]
        out[name] = {
            "group": g,
            "chi": c,
            "delta": d,
            "mass": m,
            "damping": b,
            "f_assist": fa,
            "repetitions": len(ms),
            "normal_deviation_mean_m": _mean([x["normal_deviation_mean_m"] for x in ms]),
            "normal_deviation_max_m": float(max(x["normal_deviation_max_m"] for x in ms)),
            "normal_force_mean_N": _mean([x["normal_force_mean_N"] for x in ms]),
            "normal_force_peak_mean_N": _mean([x["normal_force_peak_N"] for x in ms]),
            "normal_force_peak_median_N": float(np.median([x["normal_force_peak_N"] for x in ms])),
            "normal_force_peak_max_N": float(max(x["normal_force_peak_N"] for x in ms)),
            "tangential_force_mean_N": _mean([x["tangential_force_mean_N"] for x in ms]),
            "tangential_force_mean_abs_N": _mean([x["tangential_force_mean_abs_N"] for x in ms]),
            "proxy_speed_mean_m_per_s": _mean([x["proxy_speed_mean_m_per_s"] for x in ms]),
            "breached_steps": int(sum(x["breached_steps"] for x in ms)),
            "barrier_saturated_steps": int(sum(x["barrier_saturated_steps"] for x in ms)),
            "torque_saturated_steps": int(sum(x["torque_saturated_steps"] for x in ms)),
            "max_torque_ratio": float(max(x["max_torque_ratio"] for x in ms)),
            "w_max": float(max(x["w_max"] for x in ms)),
            "orientation_error_max_rad": float(max(x["orientation_error_max_rad"] for x in ms)),
            "passivity_min_margin_J": float(min(p["min_margin_J"] for p in pas)),
            "passivity_max_abs_residual_J": float(max(p["max_abs_residual_J"] for p in pas)),
            "passivity_all_hold": bool(all(p["holds"] for p in pas)),
        }
    return out


def _cond(per: dict, group: str, chi, delta, m, b, fa=0.0) -> dict:
    return per[condition_name(group, chi, delta, m, b, fa)]


#: the experiment's claims, declared up front: every report lists each of them, evaluated or
#: "not evaluated (why)" (e.g. the m, b and assist comparisons when χ, δ of those conditions
#: are not in the sweep)
CLAIMS = (
    ClaimSpec(
        "channel_never_left",
        Source.paper("002", "§IV-C, Fig. 8 (the band barrier of eq. 24–27)"),
        "‖x̃⊥‖ < δ always (every tick of every trial while the fixture is in the loop)",
        "m",
        "max (‖x̃⊥‖ − δ) < 0",
    ),
    ClaimSpec(
        "deviation_decreases_with_chi",
        Source.paper("002", "§IV-C, Fig. 9"),
        "the mean deviation ‖x̃⊥‖ decreases as χ grows, for each δ",
        "",
        "largest ratio of successive means < 1",
    ),
    ClaimSpec(
        "peak_force_largest_at_smallest_chi",
        Source.paper("002", "§IV-C, Fig. 11"),
        "peak normal forces are largest for the smallest χ, for each δ",
        "N",
        "min over δ of [peak(χ_min) − max peak(other χ)] > 0",
    ),
    ClaimSpec(
        "light_proxy_lowers_force",
        Source.paper("002", "§IV-C, Fig. 12"),
        "a lighter, less damped proxy lowers the tangential user force",
        "",
        "< 1",
    ),
    ClaimSpec(
        "assist_shifts_force",
        Source.paper("002", "§IV-C, Fig. 13"),
        "±1 N assist/resist shifts the mean tangential user force by ∓1 N",
        "N",
    ),
    ClaimSpec(
        "passive_eq20",
        Source.paper("002", "§III-A, eq. (17)–(20)"),
        "the fixture is passive w.r.t. ⟨ẋ, F_h⟩ (eq. 20 as printed)",
        "J",
        "≤ 0 J",
    ),
    ClaimSpec(
        "energy_balance_first_order",
        Source.own("the energy balance behind eq. (19)–(20), all terms accounted"),
        "the energy balance with the terms eq. (20) omits closes to the first-order error bound",
        "",
        "≤ 1",
    ),
)


def _stop_text(stopped: dict[str, dict]) -> str:
    """ "label (stopped at t s, then up to d mm from the path)" of each stopped trial."""
    parts = []
    for k, r in stopped.items():
        m = r["metrics"]
        t, d = m.get("stopped_at_s"), m.get("path_distance_after_stop_max_m")
        parts.append(
            k
            + (f" (stopped at {t:.2f} s" if t is not None else " (stopped")
            + (f", then braked up to {d * 1e3:.1f} mm from the path)" if d is not None else ")")
        )
    return ", ".join(parts)


def claims(
    cfg: CobotConfig, per: dict, results: dict[str, dict], convergence: dict | None = None
) -> list[Claim]:
    """The claims of paper 002 (§III-A, §IV-C, Fig. 8–13) and our own checks, from the trial
    summaries (``results``, label → :func:`summarize`) and their condition means (``per``,
    :func:`condition_metrics`) — callable on any set of trials (one repetition, a test's
    short trials of a broken controller, …). One claim per entry of :data:`CLAIMS`, "not
    evaluated (why)" where the trials it compares are missing."""
    out: list[Claim] = []
    spec = {s.key: s for s in CLAIMS}
    src = "§IV-C"
    # a trial the torque safety layer stopped (braking/hold law instead of the controller):
    # its ticks count while the fixture was in the loop, i.e. up to the stop
    stopped = {k: r for k, r in results.items() if _stopped_by_safety(r)}
    # 1. the channel is never left
    worst = {}
    for r in results.values():
        d = r["spec"]["delta"]
        worst[d] = max(worst.get(d, 0.0), r["metrics"]["normal_deviation_max_m"])
    breaches = sum(r["metrics"]["breached_steps"] for r in results.values())
    saturated = sum(r["metrics"]["barrier_saturated_steps"] for r in results.values())
    if not results:
        out.append(spec["channel_never_left"].not_evaluated("no trial"))
    else:
        crossing = max(v - d for d, v in worst.items())
        ticks = sum(
            r["metrics"].get("fixture_ticks", round(r["metrics"]["simulated_s"] / cfg.dt))
            for r in results.values()
        )
        out.append(
            Claim(
                "channel_never_left",
                "‖x̃⊥‖ < δ always (every tick of every trial while the fixture is in the loop: "
                "a trial the torque safety layer stopped counts up to its stop)",
                crossing < 0 and breaches == 0,
                "; ".join(
                    f"δ = {d * 1e3:g} mm: max {v * 1e3:.2f} mm" for d, v in sorted(worst.items())
                )
                + f"; ticks with ‖x̃⊥‖ ≥ δ: {breaches}, with the barrier saturated: {saturated} "
                f"(of {ticks} ticks with the fixture in the loop)"
                + (
                    f"; {len(stopped)} trial(s) stopped by the torque safety layer, counted up to "
                    f"the stop: {_stop_text(stopped)}"
                    if stopped
                    else ""
                ),
                Source.paper("002", f"{src}, Fig. 8 (the band barrier of eq. 24–27)"),
                crossing,
                "m",
                "max (‖x̃⊥‖ − δ) < 0",
            )
        )
    m, b = cfg.mass, cfg.damping
    few_chi = f"{len(cfg.chis)} χ in the sweep: an order needs two or more"
    # 2. mean deviation decreases with χ
    ev, ratios = [], []
    for d in cfg.deltas:
        v = [_cond(per, "sweep", c, d, m, b)["normal_deviation_mean_m"] for c in cfg.chis]
        ratios += [y / x if x > 0 else math.inf for x, y in itertools.pairwise(v)]
        ev.append(f"δ = {d * 1e3:g} mm: " + " > ".join(f"{x * 1e3:.2f}" for x in v) + " mm")
    out.append(
        Claim(
            "deviation_decreases_with_chi",
            "the mean deviation ‖x̃⊥‖ decreases as χ grows, for each δ (mean over the "
            f"repetitions of the per-trial mean; χ = {', '.join(f'{c:g}' for c in cfg.chis)} N/m)",
            bool(ratios) and max(ratios) < 1.0,
            "; ".join(ev),
            Source.paper("002", f"{src}, Fig. 9"),
            max(ratios) if ratios else None,
            "",
            "largest ratio of successive means < 1",
            "" if len(cfg.chis) >= 2 and cfg.deltas else few_chi,
        )
    )
    # 3. peak forces are largest for the smallest χ
    ev, gaps = [], []
    c0 = min(cfg.chis)
    for d in cfg.deltas:
        v = {c: _cond(per, "sweep", c, d, m, b)["normal_force_peak_mean_N"] for c in cfg.chis}
        others = [v[c] for c in cfg.chis if c != c0]
        if others:
            gaps.append(v[c0] - max(others))
        ev.append(f"δ = {d * 1e3:g} mm: " + ", ".join(f"χ={c:g}: {x:.2f} N" for c, x in v.items()))
    out.append(
        Claim(
            "peak_force_largest_at_smallest_chi",
            f"peak normal forces are largest for the smallest χ ({c0:g} N/m), for each δ (mean "
            "over the repetitions of the per-trial peak of ‖F̂⊥‖)",
            bool(gaps) and min(gaps) > 0.0,
            "; ".join(ev),
            Source.paper("002", f"{src}, Fig. 11"),
            min(gaps) if gaps else None,
            "N",
            "min over δ of [peak(χ_min) − max peak(other χ)] > 0",
            "" if gaps else few_chi,
        )
    )
    c, d = cfg.condition_chi, cfg.condition_delta
    std = _cond(per, "sweep", c, d, m, b) if c in cfg.chis and d in cfg.deltas else None
    no_std = (
        "no repetitions of the m, b and assist conditions"
        if not cfg.repetitions
        else f"their reference condition (χ = {c:g} N/m, δ = {d:g} m) is not in the sweep"
    )
    # 4. light proxy
    if std is None or not cfg.repetitions:
        out.append(spec["light_proxy_lowers_force"].not_evaluated(no_std))
        out.append(spec["assist_shifts_force"].not_evaluated(no_std))
    else:
        lt = _cond(per, "light", c, d, cfg.light_mass, cfg.light_damping)
        ratio = lt["tangential_force_mean_abs_N"] / max(std["tangential_force_mean_abs_N"], 1e-300)
        out.append(
            Claim(
                "light_proxy_lowers_force",
                f"m = {cfg.light_mass:g} kg, b = {cfg.light_damping:g} N·s/m lowers the "
                f"tangential user force vs m = {m:g} kg, b = {b:g} N·s/m (mean |F∥|, χ = {c:g} "
                f"N/m, δ = {d:g} m)",
                ratio < 1.0,
                f"mean |F∥| {lt['tangential_force_mean_abs_N']:.3f} N vs "
                f"{std['tangential_force_mean_abs_N']:.3f} N; mean F∥ "
                f"{lt['tangential_force_mean_N']:.3f} N vs {std['tangential_force_mean_N']:.3f} N",
                Source.paper("002", f"{src}, Fig. 12"),
                ratio,
                "",
                "< 1",
            )
        )
        # 5. assist / resist
        ev, errs = [], []
        for fa in cfg.assist:
            a = _cond(per, "assist", c, d, m, b, fa)
            shift = a["tangential_force_mean_N"] - std["tangential_force_mean_N"]
            errs.append(abs(shift + fa))
            ev.append(f"F_a = {fa:+g} N: shift {shift:+.4f} N (expected {-fa:+g} N)")
        out.append(
            Claim(
                "assist_shifts_force",
                "±1 N assist/resist shifts the mean tangential user force by ∓1 N "
                f"(± {cfg.assist_tolerance:g} N, i.e. {cfg.assist_tolerance:.0%} of F_a)",
                bool(errs) and max(errs) <= cfg.assist_tolerance,
                "; ".join(ev),
                Source.paper("002", f"{src}, Fig. 13"),
                max(errs) if errs else None,
                "N",
                f"max |shift + F_a| ≤ {cfg.assist_tolerance:g} N",
                "" if errs else "no assist force in the configuration",
            )
        )
    # 6. passivity — of the fixture + impedance while it is in the loop: a trial the torque
    # safety layer stopped (braking/hold law instead of the controller) is left out and named
    kept = {k: r for k, r in results.items() if k not in stopped}
    left_out = (
        f"; {len(stopped)} trial(s) stopped by the torque safety layer left out "
        f"({', '.join(stopped)})"
        if stopped
        else ""
    )
    # as printed: eq. (20), on the trials it speaks of (no assist force)
    plain = [r["metrics"]["passivity"] for r in kept.values() if r["spec"]["f_assist"] == 0]
    if not plain:
        out.append(
            spec["passive_eq20"].not_evaluated(
                "no trial without an assist force ran to its end" + left_out
            )
        )
    else:
        excess = max(p["printed_worst_excess_J"] for p in plain)
        n_ok = sum(p["printed_worst_excess_J"] <= 0.0 for p in plain)
        out.append(
            Claim(
                "passive_eq20",
                "the fixture is passive w.r.t. ⟨ẋ, F_h⟩: S(t) − S(0) ≤ ∫ẋᵀF_h dt at every tick "
                "(eq. 20 as printed, no tolerance; the trials without an assist force, which "
                "the proof leaves out)",
                n_ok == len(plain),
                f"{n_ok}/{len(plain)} trials; max over trials and ticks t > 0 of S(t) − S(0) − "
                f"∫ẋᵀF_h dt: {excess:+.2e} J (S is the storage of eq. 17 from the controller's "
                f"state, F_h the true patient force, ẋ the simulated handle){left_out}",
                Source.paper("002", "§III-A, eq. (17)–(20)"),
                excess,
                "J",
                "≤ 0 J",
            )
        )
    # own: the energy balance with the terms eq. (20) omits closes at first order in dt. It is
    # the balance of the controller's command: where the torque layer changed the command
    # (Franka's rate or torque limit), the most work that change can have done on the arm,
    # Σ|Δτᵀ Δq|, joins the error bound (0 where the layer passes the command unchanged)
    pas = [r["metrics"]["passivity"] for r in kept.values()]
    if not pas:
        out.append(
            spec["energy_balance_first_order"].not_evaluated("no trial ran to its end" + left_out)
        )
        return settle(CLAIMS, out)
    lim = lambda p: p.get("limiter_work_abs_J", 0.0)  # noqa: E731
    share = max(p["max_abs_residual_J"] / max(p["residual_bound_J"] + lim(p), 1e-300) for p in pas)
    n_lim = sum(lim(p) > 0.0 for p in pas)
    if n_lim:
        left_out += (
            f"; in {n_lim} trial(s) the torque safety layer changed the command (rate- or "
            f"torque-limited): its work, up to {max(lim(p) for p in pas) * 1e3:.2f} mJ, is in "
            "their bound"
        )
    if convergence:
        first_order = 1.8 <= convergence["ratio"] <= 2.2
        criterion = "≤ 1 and dt-halving ratio 1.8–2.2"
        conv = (
            f"; on {convergence['trial']}, without the URDF's joint damping (unmodelled by the "
            f"controller), halving dt divides the residual by {convergence['ratio']:.2f} (first "
            "order ⇒ 2; required 1.8–2.2); the joint damping adds "
            f"{convergence['joint_damping_share_J'] * 1e3:+.2f} mJ"
        )
    else:  # the dt-halving check runs once, on the main run: not part of a per-seed criterion
        first_order = None
        criterion = "≤ 1 (the dt-halving check not run here)"
        conv = "; the dt-halving check was not run on these trials"
    out.append(
        Claim(
            "energy_balance_first_order",
            "with the terms eq. (20) omits (assist ∫F_a ṡ dt, curvature, sensing) the energy "
            "balance S(t) − S(0) = supplied − dissipated closes to the first-order error bound "
            "of the 1 ms step: |residual| ≤ (Δt/2)·TV(net power) in every trial (plus, where "
            "the torque safety layer changed the command, the most work that change can do)",
            share <= 1.0 and first_order is not False,
            f"largest |residual| / bound over {len(pas)} trials: {share:.3f} (residual ≤ "
            f"{max(p['max_abs_residual_J'] for p in pas) * 1e3:.2f} mJ, bounds ≥ "
            f"{min(p['residual_bound_J'] for p in pas) * 1e3:.1f} mJ){conv}{left_out}",
            Source.own("the energy balance behind eq. (19)–(20), all terms accounted"),
            share,
            "",
            criterion,
        )
    )
    return settle(CLAIMS, out)


def _stopped_by_safety(result: dict) -> bool:
    """Whether the torque safety layer stopped the trial (a controlled stop began)."""
    kinds = (result["metrics"].get("safety_layer") or {}).get("by_kind", {})
    return "STOP_TRIGGERED" in kinds


def _limited_by_safety(result: dict) -> bool:
    """Whether the torque safety layer changed the controller's command in some cycle."""
    kinds = (result["metrics"].get("safety_layer") or {}).get("by_kind", {})
    return "TORQUE_RATE_LIMITED" in kinds or "TORQUE_LIMITED" in kinds


def evaluate(
    cfg: CobotConfig, results: dict[str, dict], convergence: dict | None = None
) -> tuple[dict, list[Claim]]:
    """(condition metrics, claims) of given trial summaries (label → :func:`summarize`)."""
    specs = [TrialSpec(**r["spec"]) for r in results.values()]
    per = condition_metrics(results, specs)
    return per, claims(cfg, per, results, convergence)


def seed_study(
    cfg: CobotConfig, specs: list[TrialSpec], results: dict[str, dict], main: list[Claim]
) -> tuple[dict[str, ClaimOverSeeds], str]:
    """Every claim on each patient seed alone: repetition r of every condition uses the same
    patient seed 1000·seed + r, so one repetition of the whole sweep is one seed of the patient
    noise. The paper's statistics (means over the repetitions) stay the main claims; the
    time-step check is not repeated per seed."""
    per_seed = {}
    for r in range(cfg.repetitions):
        sub = {s.label: results[s.label] for s in specs if s.rep == r and s.label in results}
        if sub:
            per_seed[1000 * cfg.seed + r] = evaluate(replace(cfg, repetitions=1), sub)[1]
    keys = [c.key for c in main]
    note = (
        f"every claim on {len(per_seed)} patient seeds ({min(per_seed)}–{max(per_seed)}): the "
        f"{cfg.repetitions} repetitions of the sweep are {cfg.repetitions} seeds of the patient "
        "model (repetition r of every condition uses seed 1000·seed + r), so each seed is "
        "evaluated on its own trial of every condition (the 'holds' column is the paper's "
        f"statistic over all {cfg.repetitions}); the time-step check runs once."
        if per_seed
        else ""
    )
    return over_seeds(per_seed, "1 repetition", keys), note


# ----------------------------------------------------------------------------- figures
def _channel(path: paths.Path, delta: float, n: int = 1500):
    s, p = path.sample(n)
    t = path.tangent(s)
    nrm = np.cross([0.0, 0.0, 1.0], t)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return p, p + delta * nrm, p - delta * nrm


def figure8(cfg: CobotConfig, path: paths.Path, results: dict[str, dict]):
    """Executed grip paths per χ, δ. A trial the torque safety layer stopped is drawn solid up
    to the stop, marked there (black ×, named in the panel and the legend) and dotted
    afterwards: after the stop the arm is braked and held, no longer guided by the fixture."""
    nr, nc = len(cfg.deltas), len(cfg.chis)
    fig, axes = plt.subplots(nr, nc, figsize=(4.2 * nc, 2.6 * nr), squeeze=False)
    stops = []
    for i, d in enumerate(cfg.deltas):
        p, lo, hi = _channel(path, d)
        for j, c in enumerate(cfg.chis):
            ax = axes[i, j]
            ax.fill(np.r_[lo[:, 0], hi[::-1, 0]], np.r_[lo[:, 1], hi[::-1, 1]], color="0.92", lw=0)
            ax.plot(lo[:, 0], lo[:, 1], color="0.6", lw=0.5)
            ax.plot(hi[:, 0], hi[:, 1], color="0.6", lw=0.5)
            here = []
            for r in range(cfg.repetitions):
                key = TrialSpec("sweep", c, d, cfg.mass, cfg.damping, 0.0, r, 0).label
                if key not in results:
                    continue
                sr = results[key]["series"]
                colour = "C0" if r else "C3"
                t_stop = results[key]["metrics"].get("stopped_at_s")
                k = len(sr["t"]) if t_stop is None else int(np.searchsorted(sr["t"], t_stop))
                ax.plot(sr["x_1"][: k + 1], sr["x_2"][: k + 1], lw=0.5, color=colour, alpha=0.6)
                if t_stop is not None:
                    ax.plot(sr["x_1"][k:], sr["x_2"][k:], lw=0.7, ls=":", color=colour)
                    kk = min(k, len(sr["t"]) - 1)
                    ax.plot(sr["x_1"][kk], sr["x_2"][kk], "x", color="k", ms=7, mew=1.5, zorder=5)
                    here.append(f"rep. {r} stopped at {t_stop:.2f} s")
                    stops.append(f"χ = {c:g} N/m, δ = {d * 100:g} cm, rep. {r} at {t_stop:.2f} s")
            ax.plot(p[:, 0], p[:, 1], color="k", lw=0.8, ls="--")
            ax.set_aspect("equal")
            ax.set_title(f"χ = {c:g} N/m, δ = {d * 100:g} cm", fontsize=9)
            if here:
                ax.text(
                    0.02,
                    0.02,
                    "× " + "; ".join(here) + " by the safety layer",
                    transform=ax.transAxes,
                    fontsize=6.5,
                    va="bottom",
                    bbox={"fc": "white", "ec": "0.5", "lw": 0.5, "alpha": 0.85},
                )
            ax.tick_params(labelsize=7)
            ax.set_xlabel("x [m]", fontsize=7)
            ax.set_ylabel("y [m]", fontsize=7)
    handles = [
        Line2D([], [], color="C0", lw=0.8, label="executed grip path (repetitions 1–9)"),
        Line2D([], [], color="C3", lw=0.8, label="repetition 0"),
        Line2D([], [], color="k", lw=0.8, ls="--", label="reference path φ(s)"),
        Patch(fc="0.92", ec="0.6", lw=0.5, label="channel ‖x̃⊥‖ < δ (in the plane)"),
    ]
    if stops:
        handles += [
            Line2D(
                [],
                [],
                color="k",
                marker="x",
                ls="none",
                ms=7,
                mew=1.5,
                label="stopped by the safety layer: " + "; ".join(stops),
            ),
            Line2D(
                [], [], color="0.3", lw=0.8, ls=":", label="after the stop (braked, not guided)"
            ),
        ]
    fig.suptitle("Executed grip paths in the horizontal plane (cf. paper 002 Fig. 8)")
    fig.tight_layout(rect=(0, 0.07 if stops else 0.04, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=4 if not stops else 3, fontsize=8)
    return fig


def _box_by_chi(ax, cfg, data: dict, ylabel: str, scale: float = 1.0, deltas_line=False):
    width = 0.8 / len(cfg.deltas)
    handles = []
    for k, d in enumerate(cfg.deltas):
        pos = [j + (k - (len(cfg.deltas) - 1) / 2) * width for j in range(len(cfg.chis))]
        vals = [np.asarray(data[(c, d)]) * scale for c in cfg.chis]
        bp = ax.boxplot(
            vals,
            positions=pos,
            widths=width * 0.85,
            patch_artist=True,
            showfliers=False,
            medianprops={"color": "k"},
        )
        for patch in bp["boxes"]:
            patch.set_facecolor(f"C{k}")
            patch.set_alpha(0.7)
        handles.append(bp["boxes"][0])
        if deltas_line:
            ax.axhline(d * scale, color=f"C{k}", ls=":", lw=1)
    ax.set_xticks(range(len(cfg.chis)), [f"χ = {c:g} N/m" for c in cfg.chis])
    ax.set_ylabel(ylabel)
    ax.set_xlabel("barrier stiffness χ (boxes: quartiles, whiskers 1.5 IQR, outliers hidden)")
    ax.grid(alpha=0.3, axis="y")
    labels = [f"δ = {d * 100:g} cm" for d in cfg.deltas]
    if deltas_line:
        handles = [*handles, Line2D([], [], color="0.3", ls=":", lw=1)]
        labels = [*labels, "δ (dotted, per colour)"]
    ax.legend(handles, labels, fontsize=8)


def _gather(cfg, results, key: str, per_trial: str | None = None) -> dict:
    out: dict = {}
    for r in results.values():
        s = r["spec"]
        if s["group"] != "sweep":
            continue
        v = [r["metrics"][per_trial]] if per_trial else list(r["samples"][key])
        out.setdefault((s["chi"], s["delta"]), []).extend(v)
    return out


def figure_box(cfg, results, which: str):
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    if which == "deviation":
        _box_by_chi(ax, cfg, _gather(cfg, results, "normal_deviation"), "‖x̃⊥‖ [mm]", 1e3, True)
        ax.set_title("Deviation from the path in the normal direction (cf. paper 002 Fig. 9)")
    elif which == "normal_force":
        _box_by_chi(ax, cfg, _gather(cfg, results, "normal_force"), "‖F̂⊥‖ [N]")
        ax.set_title("Normal force exchanged, all samples (cf. paper 002 Fig. 10)")
    else:
        _box_by_chi(ax, cfg, _gather(cfg, results, "", "normal_force_peak_N"), "peak ‖F̂⊥‖ [N]")
        ax.set_title("Peak normal force per trial (cf. paper 002 Fig. 11)")
    fig.tight_layout()
    return fig


def _samples(results, group: str, m: float, b: float, fa: float, chi: float, delta: float):
    vals = []
    for r in results.values():
        s = r["spec"]
        if (s["group"], s["mass"], s["damping"], s["f_assist"], s["chi"], s["delta"]) == (
            group,
            m,
            b,
            fa,
            chi,
            delta,
        ):
            vals.extend(r["samples"]["tangential_force"])
    return np.asarray(vals)


def figure12(cfg, results):
    c, d = cfg.condition_chi, cfg.condition_delta
    std = _samples(results, "sweep", cfg.mass, cfg.damping, 0.0, c, d)
    lt = _samples(results, "light", cfg.light_mass, cfg.light_damping, 0.0, c, d)
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.boxplot([std, lt], showfliers=False, patch_artist=True, medianprops={"color": "k"})
    ax.set_xticks(
        [1, 2],
        [
            f"m = {cfg.mass:g} kg, b = {cfg.damping:g} N·s/m",
            f"m = {cfg.light_mass:g} kg, b = {cfg.light_damping:g} N·s/m",
        ],
    )
    ax.set_ylabel("F∥ = φ′ᵀF̂_h [N]")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(
        f"Tangential user force (χ = {c:g} N/m, δ = {d:g} m; cf. paper 002 Fig. 12)", fontsize=10
    )
    fig.tight_layout()
    return fig


def figure13(cfg, results):
    c, d = cfg.condition_chi, cfg.condition_delta
    groups = [("standard", _samples(results, "sweep", cfg.mass, cfg.damping, 0.0, c, d))]
    for fa in cfg.assist:
        name = f"{'assist' if fa > 0 else 'resist'} {fa:+g} N"
        groups.append((name, _samples(results, "assist", cfg.mass, cfg.damping, fa, c, d)))
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.boxplot(
        [g[1] for g in groups], showfliers=False, patch_artist=True, medianprops={"color": "k"}
    )
    ax.set_xticks(range(1, len(groups) + 1), [g[0] for g in groups])
    for k, (_, v) in enumerate(groups):
        ax.plot(k + 1, np.mean(v), "D", color="C3", ms=5)
    ax.set_ylabel("F∥ [N]  (◆ mean)")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(
        "Tangential user force with a virtual assist/resist force (cf. paper 002 Fig. 13)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def figure_passivity(cfg, results):
    """Left: the energy balance of one assisted trial. Middle: per trial, eq. (20) as printed
    (max over t of S(t) − S(0) − ∫ẋᵀF_h dt, ≤ 0 holds). Right: per trial, the balance residual
    with every term accounted and its first-order bound (Δt/2)·TV(P)."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    label = next(
        (
            k
            for k, r in results.items()
            if r["spec"]["group"] == "assist" and r["spec"]["f_assist"] > 0
        ),
        next(iter(results)),
    )
    sr = results[label]["series"]
    ax = axes[0]
    ax.plot(sr["t"], sr["stored_minus_initial"], label="S(t) − S(0)")
    ax.plot(sr["t"], sr["human_work"], label="∫ẋᵀF_h dt")
    ax.plot(sr["t"], sr["supplied"], label="+ assist, curvature, sensing", ls="--")
    ax.plot(sr["t"], sr["dissipated"], label="dissipated ∫(bṡ² + x̃̇ᵀK_Dx̃̇) dt", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("energy [J]")
    ax.set_title(f"Energy balance of {label}", fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    labels = list(results)
    pas = [results[k]["metrics"]["passivity"] for k in labels]
    # trials the torque safety layer stopped (left out of both claims) or limited (the
    # balance is of the controller's command: counted apart), marked as such
    stopped = {i for i, k in enumerate(labels) if _stopped_by_safety(results[k])}
    limited = {i for i, k in enumerate(labels) if _limited_by_safety(results[k])} - stopped
    plain_all = [i for i, k in enumerate(labels) if results[k]["spec"]["f_assist"] == 0]
    plain = [i for i in plain_all if i not in stopped]
    ax = axes[1]
    ex = np.array([p["printed_worst_excess_J"] for p in pas])
    ax.plot(plain, ex[plain] * 1e6, ".", ms=4, label="trials without assist force (the claim)")
    off = [i for i in plain_all if i in stopped]
    if off:  # outside the claim's y-range: named in the legend
        ax.plot([], [], " ", label=f"{len(off)} trial(s) stopped by the torque layer not shown")
    ax.axhline(0.0, color="k", lw=0.8, ls=":", label="bound (≤ 0)")
    rest = [i for i in range(len(labels)) if i not in set(plain_all)]
    if rest:  # the assist trials inject energy by design; the claim does not cover them
        ax.plot([], [], " ", label=f"{len(rest)} assist/resist trials not shown (not claimed)")
    if plain:
        lo, hi = float(np.min(ex[plain])) * 1e6, max(float(np.max(ex[plain])) * 1e6, 0.0)
        pad = 0.1 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlabel("trial")
    ax.set_ylabel("max_t [S(t) − S(0) − ∫ẋᵀF_h dt]  [µJ]")
    ax.set_title("Eq. (20) as printed, per trial (≤ 0 holds)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[2]
    res = np.array([max(p["max_abs_residual_J"], 1e-12) for p in pas])
    kept = [i for i in range(len(labels)) if i not in stopped | limited]
    ax.semilogy(kept, res[kept], ".", ms=4, label="|residual|")
    if limited:
        idx = sorted(limited)
        ax.semilogy(idx, res[idx], "^", ms=4, color="C1", label="|residual|, torque-limited trial")
    if stopped:
        idx = sorted(stopped)
        ax.semilogy(idx, res[idx], "x", ms=5, color="0.5", label="|residual|, stopped trial")
    ax.semilogy(
        [max(p["residual_bound_J"] + p.get("limiter_work_abs_J", 0.0), 1e-12) for p in pas],
        "_",
        ms=6,
        color="C3",
        label="bound (Δt/2)·TV(P) (+ the torque limiter's work)",
    )
    ax.set_xlabel("trial")
    ax.set_ylabel("energy [J]")
    ax.set_title("Balance with every term accounted: residual vs first-order bound", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def dt_convergence(runner: TrialRunner, spec: TrialSpec) -> dict:
    """Where the energy-balance residual comes from, on one trial with the same
    continuous-time patient: (A) the trial as run (dt, the URDF's joint damping, which the
    controller's rigid-body model does not contain); (B) dt without joint damping (the
    controller's model is then exact); (C) as B at dt/2. ratio = max|r_B| / max|r_C| ≈ 2 shows
    that B's residual is first-order discretisation; r_A − r_B at the end is the share of the
    unmodelled joint damping."""
    cfg = runner.cfg
    plan = cfg.patient.plan(runner.path, cfg.s0, runner.duration, cfg.dt, spec.seed)
    runs = {}
    for name, h, damped in (("A", cfg.dt, True), ("B", cfg.dt, False), ("C", cfg.dt / 2, False)):
        robot = panda()
        robot.model.opt.timestep = h
        if not damped:
            robot.model.dof_damping[:] = 0.0
        imp = CartesianImpedance.from_robot(robot, np.array(ORIENTATION), cfg.gains)
        fx = GuidingFixture(
            runner.path,
            spec.mass,
            spec.damping,
            spec.chi,
            spec.delta,
            cfg.kappa,
            spec.f_assist,
            cfg.max_force,
        )
        loop = PandaFixtureLoop(robot, FixtureImpedanceController(fx, imp), cfg.patient)
        log = loop.run(runner.q0, plan if h == cfg.dt else plan.resampled(h), s0=cfg.s0)
        r = passivity_balance(log, spec.damping, imp.damping_matrix, spec.f_assist, 0.0).residual
        runs[name] = {
            "dt_s": h,
            "joint_damping": damped,
            "max_abs_residual_J": float(np.max(np.abs(r))),
            "final_residual_J": float(r[-1]),
        }
    b, c = runs["B"]["max_abs_residual_J"], runs["C"]["max_abs_residual_J"]
    return {
        "trial": spec.label,
        "runs": runs,
        "ratio": b / c if c > 0 else math.inf,
        "joint_damping_share_J": runs["A"]["final_residual_J"] - runs["B"]["final_residual_J"],
        "joint_damping_Nms_per_rad": float(np.max(runner.robot.model.dof_damping)),
    }


def barrier_shell(cfg: CobotConfig) -> dict:
    """Per (χ, δ): the saturation radius z_s and the energy F_max(δ − z_s) the saturated barrier
    can absorb between z_s and δ (a moving robot with more normal kinetic energy crosses δ)."""
    out = {}
    for c, d in itertools.product(cfg.chis, cfg.deltas):
        zs = saturation_radius(c, d, cfg.max_force)
        out[f"chi{c:g}_delta{d:g}"] = {
            "saturation_radius_m": zs,
            "shell_m": d - zs,
            "shell_energy_J": cfg.max_force * (d - zs),
        }
    return out


# ----------------------------------------------------------------------------- entry point
def run(
    cfg: CobotConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """The experiment; trials on ``executor`` (default: ``cfg.workers`` local processes),
    finished trials stored in (and resumed from) the folder ``checkpoint`` if given."""
    cfg = cfg or CobotConfig()
    t_all = time.perf_counter()
    # compiles every kernel once (disk cache) before the workers; reused by in-process trials
    runner = per_worker(TrialRunner, cfg)
    specs = trial_specs(cfg)
    results, walls = run_trials(cfg, specs, progress, executor, checkpoint)
    per = condition_metrics(results, specs)
    worst = max(
        (s for s in specs if s.group == "sweep"), key=lambda s: (-s.chi, -s.delta, -s.rep)
    )  # smallest χ and δ, repetition 0: the harshest barrier
    convergence = dt_convergence(runner, worst) if cfg.convergence_check else None
    if progress and convergence:
        progress("time-step convergence check")
    out_claims = claims(cfg, per, results, convergence)
    study, seed_note = seed_study(cfg, specs, results, out_claims)
    total_wall = time.perf_counter() - t_all
    sim_s = sum(r["metrics"]["simulated_s"] for r in results.values())
    trial_wall = sum(r["metrics"]["wall_s"] for r in results.values())
    workers = executor.workers if executor is not None else n_workers(cfg, len(specs))
    metrics = {
        "conditions": per,
        "trials": {k: r["metrics"] for k, r in results.items()},
        "timing": {
            "workers": workers,
            "wall_s_by_group": walls,
            "wall_s_total": total_wall,
            "trial_duration_s": runner.duration,
            "simulated_s_total": sim_s,
            "mean_trial_wall_s": trial_wall / max(len(results), 1),
            "mean_step_us": 1e6 * trial_wall / max(sim_s / cfg.dt, 1),
        },
        "path": {
            "length_m": runner.path.length,
            "segments": runner.path.n_segments,
            **{k: v for k, v in runner.path.metadata.items() if isinstance(v, int | float)},
        },
        "start_configuration_rad": runner.q0.tolist(),
        "passivity_dt_convergence": convergence,
        "barrier_saturation_shell": barrier_shell(cfg),
    }
    figures = {
        "fig8_paths": figure8(cfg, runner.path, results),
        "fig9_deviation": figure_box(cfg, results, "deviation"),
        "fig10_normal_force": figure_box(cfg, results, "normal_force"),
        "fig11_peak_force": figure_box(cfg, results, "peak"),
    }
    if cfg.condition_chi in cfg.chis and cfg.condition_delta in cfg.deltas and cfg.repetitions:
        figures["fig12_tangential_mb"] = figure12(cfg, results)
        figures["fig13_assist"] = figure13(cfg, results)
    figures["passivity"] = figure_passivity(cfg, results)
    p = cfg.patient
    g = cfg.gains
    shell = barrier_shell(cfg)
    c0, d0 = min(cfg.chis), min(cfg.deltas)
    sh0 = shell[f"chi{c0:g}_delta{d0:g}"]
    c1 = max(cfg.chis)
    sh1 = shell[f"chi{c1:g}_delta{d0:g}"]
    return ExperimentResult(
        name=NAME,
        title="Guiding virtual fixture on a Franka Panda, simulated patient (paper 002, Fig. 8–13)",
        summary=(
            f"A figure-eight demonstrated once (simulated therapist, {cfg.demo.noise * 1e3:g} mm "
            f"noise), fitted by a smoothing spline and parameterised by arc length "
            f"(L = {runner.path.length:.3f} m), is the path of the admittance guiding fixture on "
            "a Franka Panda in MuJoCo at 1 kHz (Cartesian impedance eq. 9–15 sign-corrected, "
            "orientation held, null-space joint-range objective eq. 30–32, M and b from the "
            "controller's own model, F/T sensing with handle compensation). A simulated patient "
            f"(impedance {p.stiffness:g} N/m, {p.damping:g} N·s/m towards an intent moving at "
            f"{p.speed:g} m/s along the path and drifting off it by {p.deviation_std * 1e3:g} mm "
            f"per axis) does one lap per trial ({runner.duration:.2f} s). χ × δ = "
            f"{list(cfg.chis)} N/m × {list(cfg.deltas)} m with m = {cfg.mass:g} kg, b = "
            f"{cfg.damping:g} N·s/m; m = {cfg.light_mass:g}, b = {cfg.light_damping:g}; "
            f"F_a = {list(cfg.assist)} N; {cfg.repetitions} repetitions each "
            f"({len(specs)} trials on {workers} worker processes, "
            f"{total_wall:.0f} s wall)."
        ),
        parameters={
            "config": asdict(cfg),
            "patient_model": p.describe(),
            "orientation_R_d": [list(r) for r in ORIENTATION],
            "impedance": {
                "K_D_N_s_per_m": np.asarray(runner.K_D).tolist(),
                "orientation_frequency_rad_per_s": g.orientation_frequency,
                "orientation_zeta": g.orientation_zeta,
                "nullspace_gain_Nm": g.nullspace_gain,
                "nullspace_damping_Nms_per_rad": g.nullspace_damping,
                "cartesian_coriolis": "C_A = 1/2 dM_A/dt (backward difference)"
                if g.cartesian_coriolis
                else "C_A = 0",
            },
            "fixture": {
                "kappa_N_per_m": cfg.kappa,
                "max_force_N": cfg.max_force,
                "integrator": "zoh",
            },
            "robot": runner.robot.summary(),
            "trial_duration_s": runner.duration,
            "statistics_window": f"t >= {p.ramp_time:g} s (after the patient's start ramp)",
        },
        metrics=metrics,
        claims=out_claims,
        figures=figures,
        captions={
            "fig8_paths": "Executed grip paths in the horizontal plane for every χ, δ "
            f"({cfg.repetitions} repetitions), reference path and channel ±δ (cf. paper Fig. 8). "
            "A trial the torque safety layer stopped is marked × where it stopped and dotted "
            "after it: from there the arm is braked and held, not guided by the fixture, and "
            "the barrier claim counts that trial up to the stop.",
            "fig9_deviation": "‖x̃⊥‖ (samples every 10 ms, t ≥ 1 s, 10 repetitions) per χ, δ "
            "(cf. Fig. 9). Whiskers 1.5 IQR, outliers hidden.",
            "fig10_normal_force": "Normal component of the measured user force ‖F̂⊥‖ (cf. Fig. 10).",
            "fig11_peak_force": "Peak ‖F̂⊥‖ of each trial, 10 per box (cf. Fig. 11).",
            "fig12_tangential_mb": "Tangential user force F∥ = φ′ᵀF̂_h for the two proxy "
            "dynamics (cf. Fig. 12).",
            "fig13_assist": "Tangential user force with F_a = 0, +1 N (assist), −1 N (resist) "
            "(cf. Fig. 13).",
            "passivity": "Left: energy balance of one assisted trial. Right: per trial, the "
            "largest energy-balance residual and the smallest passivity margin.",
        },
        series={k: r["series"] for k, r in results.items()},
        seed_study=study,
        seed_note=seed_note,
        declared=CLAIMS,
        notes=[
            "The patient is a model, not a person: an impedance towards an intent that moves at "
            "its own pace and drifts off the path; its parameters were fixed before running "
            "and are listed in metrics.json. Claims that depend on human behaviour (peak "
            "forces, 'bouncing between the walls') test this model, not the paper's subject.",
            "Not printed in the paper and chosen here: κ = 1000 N/m, K_D = 40 N·s/m · I, "
            "orientation loop ωₒ = 40 rad/s, k₀ = 1000 N·m, null-space damping 2 N·m·s/rad, "
            "barrier saturation 50 N, the figure-eight's size and position, and χ = 500 N/m "
            "for the m, b and assist comparisons.",
            "Eq. (10) is implemented with the minus signs (as printed it is unstable), with the "
            "dynamically consistent J† of the 6-D task instead of J⁻¹, and C_A = ½Ṁ_A (a valid "
            "choice satisfying the skew-symmetry condition, not implied by it); eq. (32) with "
            "the square; eq. (30) is the torque projector I − JᵀJ†ᵀ added to eq. (9).",
            "Passivity is checked twice. As printed (eq. 20, the paper's claim): S(t) − S(0) ≤ "
            "∫ẋᵀF_h dt, without tolerance, on the trials without an assist force. And, as an own "
            "check, the energy balance with the terms eq. (20) omits accounted: the assist "
            "force's energy ∫F_a ṡ dt, the curvature term ∫(f∥x̃⊥ − x̃∥F⊥)ᵀφ″ṡ dt "
            "(Storage.curvature_power) and ∫ṡ φ′ᵀ(F̂_h − F_h) dt (the proxy is driven by the "
            "sensor: handle inertia, one sample of delay). What remains of that balance, the "
            "residual, is the first-order discretisation error (1 ms ZOH of the torques, the "
            "semi-implicit integrator, the backward difference of M_A) plus the effect of the "
            "URDF's joint damping, which the controller's rigid-body model leaves out; its "
            "tolerance is the rectangle rule's error bound (Δt/2)·TV(P) of each trial, and "
            "halving Δt on one trial confirms the order (docs: Reproductions, cobot fixture).",
            "The loop runs behind the torque safety layer (rehabctl.safety.TorqueSafetyFilter, "
            "presets.panda_torque): wrench and joint-reading guard, watchdog, and Franka's "
            "torque-rate (1000 N·m/s, as libfranka's limitRate) and torque limits. Where no "
            "limit binds a trial is bit for bit the one without it; per trial its events are "
            "in metrics.json (safety_layer). The controller exceeds the torque rate in the "
            "narrowest, softest band (χ = 100 N/m, δ = 10 mm: the barrier's stiffness grows "
            "without bound towards δ) and in a few single ticks elsewhere; there the command "
            "is rate-limited as on the robot, which changes those trials, and in one of them "
            "the rate-limited loop oscillated until a joint passed Franka's velocity limit and "
            "the safety layer stopped the arm (left out of both passivity claims, named in "
            "their evidence).",
            "Normal force and peak force use the measured force F̂_h (as the paper's sensor); "
            "the true patient force statistics are in metrics.json as well.",
            f"The barrier is saturated at {cfg.max_force:g} N (docs: Math, barrier saturation), "
            "so the channel "
            "wall is finite: between the saturation radius z_s and δ it can absorb only "
            f"F_max(δ − z_s) = {sh0['shell_energy_J'] * 1e3:.1f} mJ at χ = {c0:g} N/m, "
            f"δ = {d0 * 1e3:g} mm (z_s = {sh0['saturation_radius_m'] * 1e3:.3f} mm), against "
            f"{sh1['shell_energy_J'] * 1e3:.0f} mJ at χ = {c1:g} N/m. A robot reaching z_s with "
            "more normal kinetic energy ½ v⊥ᵀM_A v⊥ than that crosses δ; such ticks are "
            "flagged as safety events and counted in the first claim.",
            "Peak forces: for this patient the normal force is, quasi-statically, the hand's "
            "spring K_h(d − z) towards an intent deviating by d, balanced by the barrier at a "
            "deviation z: a stiffer barrier keeps z smaller and the hand's spring more "
            "stretched, so peaks grow with χ. The paper's opposite finding (small χ: the user "
            "drifts freely, hits the wall and bounces) needs a user who reacts to the wall, "
            "which this passive impedance model does not do; the model was not changed to "
            "reproduce it.",
            "Time-law: the patient's intent moves at its own pace, so the proxy speed, and with "
            "it the mean tangential force (b·v ≈ 1.5 N for b = 15 N·s/m), is nearly the same in "
            "every condition; the assist/resist shift is then −F_a almost exactly.",
        ],
    )
