"""The cobot-fixture report: the metrics' layout, the figures, the summary, parameters,
captions and notes of the experiment's result."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from .config import ORIENTATION, CobotConfig, TrialSpec
from .figures import figure8, figure12, figure13, figure_box, figure_passivity
from .measures import barrier_shell
from .trials import TrialRunner


def metrics(
    cfg: CobotConfig,
    runner: TrialRunner,
    results: dict[str, dict],
    per: dict,
    convergence: dict | None,
    timing: dict,
) -> dict:
    """The experiment's metrics.

    Args:
        cfg: The configuration.
        runner: The trial runner (its path, start pose and trial duration).
        results: The trial summaries, label → :func:`~.measures.summarize`.
        per: The condition means (:func:`~.measures.condition_metrics`).
        convergence: The dt-halving check, if it ran.
        timing: The run's timing (workers, wall times, simulated time).

    Returns:
        ``conditions``, ``trials``, ``timing``, ``path``, ``start_configuration_rad``,
        ``passivity_dt_convergence`` and ``barrier_saturation_shell``.
    """
    return {
        "conditions": per,
        "trials": {k: r["metrics"] for k, r in results.items()},
        "timing": timing,
        "path": {
            "length_m": runner.path.length,
            "segments": runner.path.n_segments,
            **{k: v for k, v in runner.path.metadata.items() if isinstance(v, int | float)},
        },
        "start_configuration_rad": runner.q0.tolist(),
        "passivity_dt_convergence": convergence,
        "barrier_saturation_shell": barrier_shell(cfg),
    }


def figures(cfg: CobotConfig, runner: TrialRunner, results: dict[str, dict]) -> dict:
    """The experiment's figures (Fig. 12 and 13 where their conditions ran).

    Args:
        cfg: The configuration.
        runner: The trial runner (its path).
        results: The trial summaries.

    Returns:
        Figure name → figure.
    """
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
    return figures


def summary(
    cfg: CobotConfig, runner: TrialRunner, specs: list[TrialSpec], workers: int, total_wall: float
) -> str:
    """The result's summary paragraph.

    Args:
        cfg: The configuration.
        runner: The trial runner (path length, trial duration).
        specs: The trials.
        workers: The worker processes the trials ran on.
        total_wall: The run's wall time [s].

    Returns:
        The summary.
    """
    p = cfg.patient
    return (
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
    )


def parameters(cfg: CobotConfig, runner: TrialRunner) -> dict:
    """The result's parameters: configuration, patient, orientation, impedance, fixture, robot.

    Args:
        cfg: The configuration.
        runner: The trial runner (damping matrix, robot, trial duration).

    Returns:
        The parameters.
    """
    p = cfg.patient
    g = cfg.gains
    return {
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
    }


def captions(cfg: CobotConfig) -> dict[str, str]:
    """The figures' captions.

    Args:
        cfg: The configuration (the repetitions).

    Returns:
        Figure name → caption.
    """
    return {
        "fig8_paths": "Executed grip paths in the horizontal plane for every χ, δ "
        f"({cfg.repetitions} repetitions), reference path and channel ±δ (cf. paper Fig. 8). "
        "A trial the torque safety layer stopped is marked × where it stopped and dotted "
        "after it: from there the arm is braked and held, not guided by the fixture, and "
        "the barrier claim counts that trial up to the stop.",
        "fig9_deviation": f"‖x̃⊥‖ (samples every 10 ms, t ≥ 1 s, {cfg.repetitions} repetitions) "
        "per χ, δ (cf. Fig. 9). Whiskers 1.5 IQR, outliers hidden.",
        "fig10_normal_force": "Normal component of the measured user force ‖F̂⊥‖ (cf. Fig. 10).",
        "fig11_peak_force": f"Peak ‖F̂⊥‖ of each trial, {cfg.repetitions} per box (cf. Fig. 11).",
        "fig12_tangential_mb": "Tangential user force F∥ = φ′ᵀF̂_h for the two proxy "
        "dynamics (cf. Fig. 12).",
        "fig13_assist": "Tangential user force with F_a = 0, +1 N (assist), −1 N (resist) "
        "(cf. Fig. 13).",
        "passivity": "Left: energy balance of one assisted trial. Right: per trial, the "
        "largest energy-balance residual and the smallest passivity margin.",
    }


def notes(cfg: CobotConfig) -> list[str]:
    """The report's notes (the model, the choices, the checks, the barrier's shell).

    Args:
        cfg: The configuration.

    Returns:
        The notes.
    """
    shell = barrier_shell(cfg)
    c0, d0 = min(cfg.chis), min(cfg.deltas)
    sh0 = shell[f"chi{c0:g}_delta{d0:g}"]
    c1 = max(cfg.chis)
    sh1 = shell[f"chi{c1:g}_delta{d0:g}"]
    return [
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
    ]
