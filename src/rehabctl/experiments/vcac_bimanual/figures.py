"""The vcac-bimanual figures: paper 000's Fig. 6 (arm keyframes), Fig. 7 (relative pose) and Fig. 8 (joints)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ...robots.models import Robot
from ...sim.virtual import Trace
from .config import WRIST_FLEXION, BimanualConfig

LABELS = ("x [mm]", "y [mm]", "z [mm]", "α₁ [deg]", "α₂ [deg]", "α₃ [deg]")


SCALE = np.array([1e3, 1e3, 1e3, *([np.degrees(1.0)] * 3)])


def relative_coordinates(con, snapshot, theta: np.ndarray) -> np.ndarray:
    """h of eq. (22) w.r.t. the snapshot at every row of θ (also while γ = 0).

    Args:
        con: The relative-pose constraint.
        snapshot: Its parameters at the snapshot (``con.snapshot(θ_on)``).
        theta: Joint positions θ [rad], shape (steps, 14).

    Returns:
        h per row, shape (steps, 6): position [m], then the chart's angles [rad].
    """
    import casadi as ca

    th = ca.SX.sym("theta", con.n)
    f = ca.Function("h", [th], [con.expression(th, ca.DM(snapshot))]).map(theta.shape[0])
    return np.array(f(theta.T)).T


def shade(ax, cfg: BimanualConfig, t_end: float, contacts_s=()):
    """Shade the free phases (γ = 0, grey) and the limit contacts (red) of an axes.

    Args:
        ax: The matplotlib axes (time on x [s]).
        cfg: The configuration (t_on, t_off [s]).
        t_end: The trial's end [s].
        contacts_s: (start, stop) [s] of each limit contact.
    """
    ax.axvspan(0, cfg.t_on, color="0.88", zorder=0)
    ax.axvspan(cfg.t_off, t_end, color="0.88", zorder=0)
    for a, b in contacts_s:
        ax.axvspan(a, b, color="#f4b6b6", zorder=0)


def figure7(cfg, tr: Trace, rel: np.ndarray, metrics: dict):
    """The relative pose of the hands w.r.t. the snapshot, with the transversal operator force
    (paper 000 Fig. 7).

    Args:
        cfg: The configuration (t_on, t_off [s]).
        tr: The trial's trace.
        rel: h of eq. (22) per step (:func:`relative_coordinates`): position [m], angles [rad].
        metrics: The trial's metrics (:func:`~.measures.analyse`; ``limit_contacts_s`` shades the
            limit contacts).

    Returns:
        The matplotlib figure.
    """
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for i, ax in enumerate(axes.T.ravel()):
        shade(ax, cfg, tr.t[-1], metrics["limit_contacts_s"])
        ax.plot(tr.t, rel[:, i] * SCALE[i], color="C0", lw=1.0, label="virtual state")
        ax.axhline(0.0, color="red", ls="--", lw=0.8, label="constraint (snapshot)")
        ax.set_ylabel(LABELS[i])
        tw = ax.twinx()
        tw.plot(tr.t, tr.transversal_force[:, i], color="orange", lw=0.5, alpha=0.7)
        tw.set_ylabel("N(x)τ [N·m]" if i >= 3 else "N(x)τ [N]", color="orange", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    handles, _ = axes[0, 0].get_legend_handles_labels()
    handles += [
        Line2D([], [], color="orange", lw=1, label="transversal operator force N(x)τ [N or N·m]"),
        Patch(color="0.88", label="γ = 0 (hands free)"),
        Patch(color="#f4b6b6", label="a virtual joint at its limit"),
    ]
    fig.suptitle("Relative pose of the hands w.r.t. the snapshot (cf. paper 000 Fig. 7)")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8)
    return fig


def figure8(cfg, robot: Robot, tr: Trace, rel: np.ndarray, metrics: dict):
    """Z and α₂ of the relative pose with every joint that reaches a limit while held, each
    contact band labelled with its joints (the title names the joints of all contacts).

    Args:
        cfg, tr, rel, metrics: As in :func:`figure7`.
        robot: The two arms (joint names and ranges).

    Returns:
        The matplotlib figure.
    """
    names = metrics.get("joints_at_limit") or [WRIST_FLEXION]
    fig, axes = plt.subplots(2 + len(names), 1, figsize=(9, 4.4 + 1.9 * len(names)), sharex=True)
    for ax in axes:
        shade(ax, cfg, tr.t[-1], metrics["limit_contacts_s"])
        ax.grid(alpha=0.3)
    axes[0].plot(tr.t, rel[:, 2] * 1e3, color="C0")
    axes[0].set_ylabel("z [mm]")
    axes[1].plot(tr.t, np.degrees(rel[:, 4]), color="C0")
    axes[1].set_ylabel("α₂ [deg]")
    lo_y, hi_y = axes[0].get_ylim()
    for k, ((a, b), js) in enumerate(
        zip(metrics["limit_contacts_s"], metrics.get("limit_contact_joints", []), strict=False)
    ):
        y = hi_y - (0.08 + 0.14 * (k % 3)) * (hi_y - lo_y)  # staggered: contacts can be close
        axes[0].annotate(
            " / ".join(_short(j) for j in js),
            (0.5 * (a + b), y),
            ha="center",
            va="center",
            fontsize=6,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "#d88", "alpha": 0.9},
        )
    lo, hi = robot.joint_ranges[:, 0], robot.joint_ranges[:, 1]
    for ax, name in zip(axes[2:], names, strict=True):
        j = robot.joint_names.index(name)
        ax.plot(tr.t, np.degrees(tr.theta[:, j]), color="green", label=name)
        ax.axhline(np.degrees(lo[j]), color="k", ls="--", lw=0.8, label="joint limits")
        ax.axhline(np.degrees(hi[j]), color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"{_short(name)} [deg]")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    handles = [
        Patch(color="0.88", label="γ = 0"),
        Patch(color="#f4b6b6", label="a joint at its limit (labelled above)"),
    ]
    fig.suptitle(
        f"Deviations occur while a joint sits at its limit ({', '.join(names)}) "
        "(cf. paper 000 Fig. 8)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8)
    return fig


def _short(joint: str) -> str:
    """'right_wrist_Z' → 'right wrist Z'."""
    return joint.replace("_", " ")


def arm_points(robot: Robot, theta: np.ndarray) -> dict[str, np.ndarray]:
    """Shoulder, elbow, wrist and ≈ fingertip positions of each arm at one configuration.

    Args:
        robot: The two arms.
        theta: Joint positions θ [rad], shape (14,).

    Returns:
        ``"right"``/``"left"`` → points [m], shape (4, 3) (the upper arm, lower arm and hand
        bodies' origins, and the hand's COM offset doubled).
    """
    d = mujoco.MjData(robot.model)
    d.qpos[:] = robot.qpos(theta)
    mujoco.mj_kinematics(robot.model, d)
    out = {}
    for side in ("right", "left"):
        pts = [d.body(f"{side}_{b}").xpos.copy() for b in ("upperarm", "lowerarm", "hand")]
        com = d.body(f"{side}_hand").xipos
        pts.append(pts[-1] + 2.0 * (com - pts[-1]))  # ≈ fingertips: twice the hand's COM offset
        out[side] = np.array(pts)
    return out


def keyframe_times(cfg) -> list[float]:
    """The times of Fig. 6's four keyframes: hands free, holding the object (twice), released.

    Args:
        cfg: The configuration (t_on, t_off [s]).

    Returns:
        The times [s].
    """
    return [cfg.t_on - 0.5, cfg.t_on + 8.0, cfg.t_on + 17.0, cfg.t_off + 4.0]


def figure6(cfg, robot: Robot, tr: Trace):
    """Four keyframes of the arms in 3-D (paper 000 Fig. 6): hands free, holding the virtual
    object (twice), released.

    Args:
        cfg: The configuration (t_on, t_off [s]).
        robot: The two arms.
        tr: The trial's trace.

    Returns:
        The matplotlib figure.
    """
    times = keyframe_times(cfg)
    fig = plt.figure(figsize=(13, 3.8))
    for k, t in enumerate(times):
        i = min(int(np.searchsorted(tr.t, t)), len(tr.t) - 1)
        ax = fig.add_subplot(1, 4, k + 1, projection="3d")
        pts = arm_points(robot, tr.theta[i])
        for side, col in (("right", "C3"), ("left", "C0")):
            p = pts[side]
            ax.plot(p[:, 0], p[:, 1], p[:, 2], "-o", color=col, ms=3, lw=2)
        held = cfg.t_on <= tr.t[i] < cfg.t_off
        a, b = pts["right"][2], pts["left"][2]
        if held:
            ax.plot(*np.stack([a, b]).T, color="goldenrod", lw=6, alpha=0.6)
        shoulders = np.stack([pts["right"][0], pts["left"][0]])
        ax.plot(*shoulders.T, color="0.3", lw=3)
        ax.set_title(f"({k + 1}) t = {tr.t[i]:.1f} s, γ = {tr.gamma[i]:g}", fontsize=9)
        ax.set_xlim(-0.1, 0.7)
        ax.set_ylim(-0.45, 0.45)
        ax.set_zlim(0.8, 1.5)
        ax.view_init(elev=18, azim=-65)
        ax.set_box_aspect((0.8, 0.9, 0.7))
        ax.tick_params(labelsize=6)
        ax.set_xlabel("x [m]", fontsize=7)
        ax.set_ylabel("y [m]", fontsize=7)
        ax.set_zlabel("z [m]", fontsize=7)
    fig.suptitle(
        "Keyframes (cf. paper 000 Fig. 6): hands free (1), holding the virtual object "
        "(2–3, gold), released (4); red: right arm, blue: left arm"
    )
    return fig


def _add_object(scene, a: np.ndarray, b: np.ndarray, radius: float = 0.025) -> None:
    """A gold capsule from hand a to hand b, added to a MuJoCo scene (the virtual object is a
    constraint, not a body of the model, so it is drawn as a decoration)."""
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    rgba = np.array([0.85, 0.65, 0.13, 0.9], dtype=np.float32)
    mujoco.mjv_initGeom(
        g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
    )
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, np.asarray(a), np.asarray(b))
    scene.ngeom += 1


def render_keyframes(cfg, robot_visual: Robot, tr: Trace) -> tuple[object | None, str]:
    """MuJoCo offscreen renders of the keyframes, or (None, reason) where no GL is available.

    Args:
        cfg, tr: As in :func:`figure6`.
        robot_visual: The two arms with their visual meshes.

    Returns:
        (the matplotlib figure, "") or (None, why rendering is unavailable).
    """
    times = keyframe_times(cfg)
    try:
        renderer = mujoco.Renderer(robot_visual.model, 360, 320)
    except Exception as exc:  # no OpenGL context (headless without EGL/OSMesa)
        return (
            None,
            f"MuJoCo offscreen rendering unavailable ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl",
        )
    d = mujoco.MjData(robot_visual.model)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.3, 0.0, 1.15)
    cam.distance, cam.azimuth, cam.elevation = 1.5, 150.0, -20.0
    robot_visual.model.vis.headlight.ambient[:] = 0.45
    robot_visual.model.vis.headlight.diffuse[:] = 0.6
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.6))
    for ax, t in zip(axes, times, strict=True):
        i = min(int(np.searchsorted(tr.t, t)), len(tr.t) - 1)
        d.qpos[:] = robot_visual.qpos(tr.theta[i])
        mujoco.mj_forward(robot_visual.model, d)
        renderer.update_scene(d, camera=cam)
        if tr.gamma[i] > 0:  # held: draw the virtual object between the hands
            _add_object(renderer.scene, d.body("right_hand").xpos, d.body("left_hand").xpos)
        ax.imshow(renderer.render())
        ax.set_title(f"t = {tr.t[i]:.1f} s, γ = {tr.gamma[i]:g}", fontsize=9)
        ax.axis("off")
    renderer.close()
    fig.suptitle("MuJoCo renders of the keyframes; gold: the held virtual object")
    fig.tight_layout()
    return fig, ""
