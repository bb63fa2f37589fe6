"""The cobot-fixture measures: one trial's statistics (deviation, forces, stops, the energy balance) and their means per condition."""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict

import numpy as np

from ... import paths
from ...control.fixture import saturation_radius
from ...sim.panda import TrialLog
from .config import CobotConfig, TrialSpec, condition_name


def residual_bound(bal, dt: float) -> float:
    """(Δt/2)·TV(P) [J], P the net power of the balance (supplied − dissipated, per step).

    The energies are sums of powers sampled once per step (left rectangle rule) and the
    simulator integrates with a first-order step, so the balance closes only to first order in
    Δt; for the rectangle rule the error is bounded by (Δt/2) times the total variation of the
    integrand, which makes this the a-priori tolerance of the balance (the dt-halving check of
    :func:`dt_convergence` confirms the order).

    Args:
        bal: The trial's passivity balance (``supplied`` and ``dissipated`` energies per step
            [J]).
        dt: The step Δt [s].

    Returns:
        The bound [J] (0 for fewer than three samples).
    """
    P = np.diff(bal.supplied - bal.dissipated) / dt
    return float(0.5 * dt * np.sum(np.abs(np.diff(P)))) if len(P) > 1 else 0.0


def _normal_force(log: TrialLog, force: np.ndarray) -> np.ndarray:
    t = log.tangent
    return np.linalg.norm(force - t * np.sum(t * force, axis=1, keepdims=True), axis=1)


def stop_tick(log: TrialLog) -> int | None:
    """The first tick at which the torque safety layer no longer ran the controller (a
    controlled stop, or a controller fault it stopped the arm for), or None.

    Args:
        log: The trial's log (``tau_command`` NaN where the controller did not run).

    Returns:
        The tick index, or None (also without a safety layer).
    """
    if log.tau_command is None:
        return None
    idle = np.isnan(log.tau_command).any(axis=1)
    return int(np.argmax(idle)) if idle.any() else None


def path_distance(path: paths.Path, x: np.ndarray, n: int = 4000) -> np.ndarray:
    """Distance of each row of ``x`` to the path, against ``n`` samples of it (the samples lie
    ≤ L/n apart, so the error is ≤ L/(2n): 0.1 mm for a 0.8 m path).

    Args:
        path: The path.
        x: Points [m], shape (N, 3).
        n: Number of path samples.

    Returns:
        The distances [m], shape (N,).
    """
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

    Args:
        spec: The trial.
        log: The trial's log.
        bal: Its energy balance (:func:`rehabctl.sim.panda.passivity_balance`).
        cfg: The configuration.
        wall: The trial's wall time [s].
        torque_limits: The joint torque limits [N·m].
        path: The path, to measure how far the braked arm went from it after a stop.

    Returns:
        ``spec``, ``label``, ``metrics``, ``samples`` and ``series``.
    """
    win = log.t >= cfg.patient.ramp_time
    nd = log.normal_deviation
    k_stop = stop_tick(log)
    in_loop = log.steps if k_stop is None else max(k_stop, 1)  # ticks the fixture ran
    fn_meas = _normal_force(log, log.f_meas)
    metrics = {
        **_deviation_and_force_metrics(log, win, in_loop, nd, fn_meas),
        **_fixture_and_robot_metrics(log, win, in_loop, torque_limits),
        "passivity": _passivity_metrics(log, bal),
        **_run_metrics(log, cfg, k_stop, wall, path),
    }
    e = cfg.series_every
    sl = slice(0, None, e)
    samples = {
        "normal_deviation": nd[win][::e],
        "normal_force": fn_meas[win][::e],
        "tangential_force": log.f_tan[win][::e],
    }
    series = _trial_series(log, bal, nd, fn_meas, sl)
    return {
        "spec": asdict(spec),
        "label": spec.label,
        "metrics": metrics,
        "samples": samples,
        "series": series,
    }


def _deviation_and_force_metrics(
    log: TrialLog, win: np.ndarray, in_loop: int, nd: np.ndarray, fn_meas: np.ndarray
) -> dict:
    """The path deviations and the handle's forces (after the patient's ramp, ``win``; the
    largest normal deviation over the ticks the fixture ran) and the proxy's mean speed."""
    fn_true = _normal_force(log, log.f_true)
    f_tan_true = np.sum(log.tangent * log.f_true, axis=1)
    fmeas_norm = np.linalg.norm(log.f_meas, axis=1)
    return {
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
    }


def _fixture_and_robot_metrics(log: TrialLog, win: np.ndarray, in_loop: int, torque_limits) -> dict:
    """The fixture's flags while it is in the loop, the robot's torques, manipulability,
    orientation error and the force sensor's error."""
    ratio = np.max(np.abs(log.tau) / np.asarray(torque_limits), axis=1)
    return {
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
    }


def _passivity_metrics(log: TrialLog, bal) -> dict:
    """The energy balance's summary, eq. (20) as printed and the balance's a-priori bound."""
    return {
        **bal.summary(),
        # eq. (20) as printed: S(t) − S(0) ≤ ∫ẋᵀF_h dt (no assist, curvature or sensing)
        "printed_worst_excess_J": float(np.max((bal.stored - bal.human)[1:]))
        if log.steps > 1
        else 0.0,
        "residual_bound_J": residual_bound(bal, log.dt),
    }


def _run_metrics(
    log: TrialLog, cfg: CobotConfig, k_stop: int | None, wall: float, path: paths.Path | None
) -> dict:
    """The safety layer's events, the stop (when, and given the ``path`` how far the braked
    arm went from it after, every ``series_every`` ticks), wall and simulated time."""
    after_stop = None
    if k_stop is not None and path is not None:
        after_stop = float(np.max(path_distance(path, log.x[k_stop :: cfg.series_every])))
    return {
        "safety_layer": log.parameters.get("safety"),  # torque guard/limiter events (counts)
        "stopped_at_s": None if k_stop is None else float(log.t[k_stop]),
        "path_distance_after_stop_max_m": after_stop,
        "wall_s": wall,
        "simulated_s": float(log.steps * log.dt),
    }


def _trial_series(log: TrialLog, bal, nd: np.ndarray, fn_meas: np.ndarray, sl: slice) -> dict:
    """The down-sampled series of one trial (``sl``): time, proxy, grip, forces, intent, the
    energy balance's terms and the fixture's safety events."""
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
    return series


def _mean(xs) -> float:
    return float(np.mean(xs)) if len(xs) else math.nan


def condition_metrics(results: dict[str, dict], specs: list[TrialSpec]) -> dict[str, dict]:
    """Per condition (group, χ, δ, m, b, F_a): means over repetitions and extremes.

    Args:
        results: The trial summaries by label.
        specs: The trials.

    Returns:
        Condition name → its metrics.
    """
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


def barrier_shell(cfg: CobotConfig) -> dict:
    """Per (χ, δ): the saturation radius z_s and the energy F_max(δ − z_s) the saturated barrier
    can absorb between z_s and δ (a moving robot with more normal kinetic energy crosses δ).

    Args:
        cfg: The configuration (χ, δ and F_max).

    Returns:
        ``chi<χ>_delta<δ>`` → {``saturation_radius_m``, ``shell_m``, ``shell_energy_J``}.
    """
    out = {}
    for c, d in itertools.product(cfg.chis, cfg.deltas):
        zs = saturation_radius(c, d, cfg.max_force)
        out[f"chi{c:g}_delta{d:g}"] = {
            "saturation_radius_m": zs,
            "shell_m": d - zs,
            "shell_energy_J": cfg.max_force * (d - zs),
        }
    return out
