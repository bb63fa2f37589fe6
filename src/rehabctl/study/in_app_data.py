"""The live study's parts that need no running app (:mod:`.in_app`): whether the live app can
run a condition (:func:`live_parameters`, :func:`check_live`), where the exercise's path goes in
the live workspace (:func:`place`), and a lap's records as a repetition's series
(:func:`lap_series`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..paths import Path
from ..sessions.exercises import Exercise
from .protocol import SYMBOLS as PARAMETER_SYMBOLS

#: exercise controller parameter → the live app's parameter (rehabctl.live.PARAMETERS)
LIVE_NAMES = {
    "chi": "chi",
    "delta": "delta",
    "mass": "proxy_mass",
    "damping": "proxy_damping",
    "f_assist": "assist",
}
#: live app parameter → its symbol and unit (:data:`~rehabctl.study.protocol.SYMBOLS`)
SYMBOLS = {live: PARAMETER_SYMBOLS[ex] for ex, live in LIVE_NAMES.items()}
MARGIN = 0.02  # m, the path's clearance inside the safety workspace box


# ----------------------------------------------------------------------------- checks
def live_parameters(exercise: Exercise, kappa: float, max_force: float) -> dict[str, float]:
    """The live app's parameter values for one condition's exercise.

    Args:
        exercise: the condition's exercise (a fixture exercise).
        kappa: the live app's fixed κ [N/m].
        max_force: the live app's fixed barrier saturation [N].

    Returns:
        Live app parameter name (:data:`LIVE_NAMES`' values) → value.

    Raises:
        ParameterError: a VCAC exercise, a value outside the live app's range, or a κ /
            barrier saturation other than the live app's fixed ones.
    """
    from ..live.controller import check_parameter

    if exercise.kind != "fixture":
        raise ParameterError(
            f"the live app runs fixture exercises (the guiding virtual fixture); "
            f"{exercise.name!r} is a {exercise.kind} exercise"
        )
    c = exercise.controller
    for name, fixed, unit in (("kappa", kappa, "N/m"), ("max_force", max_force, "N")):
        if not math.isclose(c[name], fixed, rel_tol=1e-12):
            raise ParameterError(
                f"{name!r} = {c[name]:g} {unit} cannot be set in the live app (fixed at "
                f"{fixed:g} {unit}); remove it from the protocol to run it live"
            )
    return {live: check_parameter(live, c[ex]) for ex, live in LIVE_NAMES.items()}


def check_live(
    exercises: dict[str, Exercise], kappa: float = 1000.0, max_force: float = 50.0
) -> dict[str, dict[str, float]]:
    """:func:`live_parameters` of every condition (errors name the condition), and the
    conditions share one path.

    Args:
        exercises: condition id → its exercise (:meth:`Protocol.bind`).
        kappa: the live app's fixed κ [N/m].
        max_force: the live app's fixed barrier saturation [N].

    Returns:
        Condition id → its live app parameter values.

    Raises:
        ParameterError: a condition the live app cannot run, or the conditions' paths
            differ.
    """
    out = {}
    paths = set()
    for cid, ex in exercises.items():
        try:
            out[cid] = live_parameters(ex, kappa, max_force)
        except ParameterError as exc:
            raise ParameterError(f"condition {cid!r}: {exc}") from exc
        paths.add(repr(sorted(ex.path.items())))
    if len(paths) > 1:
        raise ParameterError("the live app runs one path per study; the conditions' paths differ")
    return out


def place(path: Path, start: NDArray, center: NDArray, half: NDArray) -> tuple[Path, NDArray]:
    """``path`` translated so that its bounding box is centred on ``center`` and then moved
    (a few cm) so that it passes through ``start`` — its point nearest to ``start`` put on
    it —, and the translation [m] (module doc). Refused if the moved path does not fit the
    safety box ``center ± half`` with :data:`MARGIN` to spare.

    Args:
        path: the exercise's path.
        start: the point the moved path must pass through (the grip's home) (3,) [m].
        center: the safety box's centre (3,) [m].
        half: the safety box's half sizes (3,) [m].

    Returns:
        The moved path and the translation (3,) [m].

    Raises:
        ParameterError: the moved path does not fit the box.
    """
    n = max(200, math.ceil(path.length / 1e-3))
    _, pts = path.sample(n)
    centred = np.asarray(center, dtype=float) - 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    a = np.asarray(start, dtype=float)
    offset = a - np.ravel(path.position(path.closest_arc_length(a - centred)))
    pts = pts + offset
    c, h = np.asarray(center, dtype=float), np.asarray(half, dtype=float) - MARGIN
    if np.any(pts < c - h) or np.any(pts > c + h):
        size = pts.max(axis=0) - pts.min(axis=0)
        raise ParameterError(
            f"the exercise's path ({size[0]:.3f} × {size[1]:.3f} × {size[2]:.3f} m) does not "
            f"fit the live workspace (the safety box {2 * h[0]:.2f} × {2 * h[1]:.2f} × "
            f"{2 * h[2]:.2f} m around its centre, {MARGIN * 1e3:.0f} mm inside its walls)"
        )
    return path.transformed(translation=offset), offset


# ----------------------------------------------------------------------------- series
#: record field → the sessions' column of its series, where the names differ
_SERIES_NAMES = {
    "x_dot": "v",
    "hand_force": "f_h",
    "force_sensed": "f_sensed",
    "f_el": "f_robot",
    "command": "x_d",
}


def _unwrapped(s_raw: NDArray, path: Path) -> NDArray:
    """The proxy's arc length from its value at the lap's start, unwrapped on a closed path
    (no jump of one path length where it passes s = 0)."""
    L = path.length
    ds = np.diff(s_raw)
    if path.closed:
        ds -= L * np.round(ds / L)
    return s_raw[0] + np.r_[0.0, np.cumsum(ds)]


def lap_series(
    rows: NDArray, path: Path, offset: NDArray, f_assist: float, every: int = 10
) -> dict[str, NDArray]:
    """A lap's records (1 kHz, :data:`rehabctl.live.loop.RECORD`, as cut by
    :class:`~rehabctl.live.laps.LapCutter`) as a repetition's series: every ``every``-th
    row (100 Hz), in the sessions' columns (:mod:`rehabctl.sessions.measures`), positions
    in the exercise's frame (``offset`` subtracted).

    ``x``, ``v``: the grip as the controller senses it; ``f_h``: the hand's force on the
    handle (the coupling's or the simulated patient's); ``f_sensed``: the controller's
    estimate of it from the F/T sensor; ``f_robot`` = −F_el (the band's force on the hand);
    ``s``: the proxy's arc length, unwrapped, from its value at the lap's start;
    ``f_patient_path`` = tangent(s) · f_h; ``x_d``: the command after the safety limiter;
    ``normal_deviation``: the fixture's; ``safety_event``: 1 where the safety filter's event
    count rose; ``hand``: 1 where the simulated patient drove, 0 the mouse.

    Args:
        rows: the lap's record rows (N, ``RECORD.size``) at 1 kHz; N − 1 a multiple of
            ``every``.
        path: the placed path (:func:`place`).
        offset: the translation :func:`place` returned (3,) [m].
        f_assist: the condition's assist force F_a [N] (constant over the lap).
        every: keep every ``every``-th row.

    Returns:
        Column name → values (N − 1)/every + 1 long.

    Raises:
        ParameterError: fewer than two rows, a bad shape, or N − 1 not a multiple of
            ``every``.
    """
    from ..live.loop import RECORD

    R = RECORD.slices
    rows = np.asarray(rows, dtype=np.float64)
    if rows.ndim != 2 or rows.shape[1] != RECORD.size or len(rows) < 2:
        raise ParameterError("'rows' must be at least two record rows")
    if (len(rows) - 1) % every:
        raise ParameterError(f"a lap's rows must span a multiple of {every} periods")
    s_full = _unwrapped(rows[:, R["s"].start], path)
    idx = np.arange(0, len(rows), every)
    r = rows[idx]
    off = np.asarray(offset, dtype=float)

    def vec(name: str, sub: NDArray | None = None, sign: float = 1.0) -> dict[str, NDArray]:
        a = sign * r[:, R[name]] - (0.0 if sub is None else sub)
        col = _SERIES_NAMES.get(name, name)
        return {f"{col}_{i + 1}": np.ascontiguousarray(a[:, i]) for i in range(3)}

    f_h = r[:, R["hand_force"]]
    tangent = path.tangent(path.wrap(r[:, R["s"].start]))
    events = rows[:, R["events"].start]
    ev = events[idx]
    n = len(idx)
    t = r[:, R["t"].start]
    return {
        "t": np.ascontiguousarray(t - t[0]),
        **vec("x", off),
        **vec("x_dot"),
        "s": np.ascontiguousarray(s_full[idx]),
        "s_dot": np.ascontiguousarray(r[:, R["s_dot"].start]),
        **vec("hand_force"),
        **vec("force_sensed"),
        **vec("f_el", sign=-1.0),
        "f_patient_path": np.sum(tangent * f_h, axis=1),
        "f_robot_path": np.zeros(n),
        "f_assist_path": np.full(n, float(f_assist)),
        **vec("command", off),
        "normal_deviation": np.ascontiguousarray(r[:, R["deviation"].start]),
        "safety_event": np.r_[float(ev[0] > events[0]), (np.diff(ev) > 0).astype(float)],
        "hand": np.ascontiguousarray(r[:, R["hand"].start]),
    }
