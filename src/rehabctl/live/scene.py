"""The 3-D scene of the live app (viser): the robot from its MuJoCo model, the constraint or
path with its channel, the hand, and the force arrows.

The robot's meshes are the ones the simulation uses — the example-robot-data descriptions
compiled by :mod:`rehabctl.robots` (MuJoCo keeps each mesh's vertices and faces in the model);
each body with geometry is a scene frame whose pose is the simulated body's pose from the
loop's snapshot.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..paths import Path

ROBOT_COLOR = (120, 130, 150)
HANDLE_COLOR = (230, 150, 50)
#: no shadow maps: every shadow-casting light renders the scene once more per frame, which
#: in a browser without a GPU (software WebGL) halved the frame rate and doubled the
#: drag-to-display latency (measured: docs/live.md, Timing); the scene has no floor to
#: show them on anyway
NO_SHADOW = {"cast_shadow": False, "receive_shadow": False}


def configure_rendering(server) -> None:
    """Cheap rendering for any browser, measured in a browser without a GPU (docs/live.md,
    Timing): the default lights without shadow maps; no environment map (image-based
    lighting costs a texture look-up chain per pixel) but an ambient and a sky/ground light
    instead, which light the robot evenly at almost no cost; the control panel docked beside
    the 3-D view, so that no pixels are rendered under it.

    Args:
        server: the viser server.
    """
    sc = server.scene
    sc.configure_default_lights(True, cast_shadow=False)
    sc.configure_environment_map(None)
    sc.add_light_ambient("/lights/ambient", intensity=0.6)
    sc.add_light_hemisphere(
        "/lights/sky",
        sky_color=(255, 255, 255),
        ground_color=(90, 90, 100),
        intensity=1.2,
        position=(0.0, 0.0, 1.0),  # the sky is up (+z)
    )
    server.gui.main_panel.dock_right()


def _geom_mesh(model: mujoco.MjModel, g: int) -> tuple[NDArray, NDArray] | None:
    """(vertices, faces) of geom g in its own frame (meshes; boxes, spheres, cylinders)."""
    t = int(model.geom_type[g])
    size = model.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        fa, fn = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        return model.mesh_vert[va : va + vn].copy(), model.mesh_face[fa : fa + fn].copy()
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        sx, sy, sz = size
        v = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
        f = np.array(
            [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
        )  # fmt: skip
        return v, f
    if t in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        r, h = size[0], size[1]
        a = np.linspace(0, 2 * np.pi, 25)[:-1]
        ring = np.column_stack([r * np.cos(a), r * np.sin(a)])
        v = np.vstack(
            [
                np.column_stack([ring, np.full(24, -h)]),
                np.column_stack([ring, np.full(24, h)]),
                [[0, 0, -h], [0, 0, h]],
            ]
        )
        f = []
        for i in range(24):
            j = (i + 1) % 24
            f += [[i, j, 24 + j], [i, 24 + j, 24 + i], [48, j, i], [49, 24 + i, 24 + j]]
        return v, np.array(f)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return None  # drawn as an icosphere by the caller
    return None


def _transform(v: NDArray, pos: NDArray, quat: NDArray) -> NDArray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    return v @ R.reshape(3, 3).T + pos


def add_robot(scene, model: mujoco.MjModel, bodies: NDArray, handle_body: int) -> list:
    """One frame per displayed body with its geoms as meshes.

    Args:
        scene: the viser scene.
        model: the robot's MuJoCo model.
        bodies: the ids of the displayed bodies.
        handle_body: the id of the handle's body (drawn in the handle's colour).

    Returns:
        The frame handles, one per displayed body.
    """
    frames = []
    for i, b in enumerate(bodies):
        fr = scene.add_frame(f"/robot/b{i}", show_axes=False)
        frames.append(fr)
        color = HANDLE_COLOR if int(b) == handle_body else ROBOT_COLOR
        for g in np.flatnonzero(model.geom_bodyid == b):
            if model.geom_rgba[g][3] == 0:
                continue
            if int(model.geom_type[g]) == mujoco.mjtGeom.mjGEOM_SPHERE:
                scene.add_icosphere(
                    f"/robot/b{i}/g{g}",
                    radius=float(model.geom_size[g][0]),
                    color=color,
                    position=model.geom_pos[g],
                    subdivisions=2,  # 320 triangles: a smooth outline at this size
                    **NO_SHADOW,
                )
                continue
            mesh = _geom_mesh(model, int(g))
            if mesh is None:
                continue
            v, f = mesh
            v = _transform(v, model.geom_pos[g], model.geom_quat[g])
            scene.add_mesh_simple(f"/robot/b{i}/g{g}", v, f, color=color, **NO_SHADOW)
    return frames


def body_points(model: mujoco.MjModel, bodies: NDArray, per_body: int = 400) -> list[NDArray]:
    """Points of each displayed body's geometry in the body's frame (at most ``per_body``
    vertices each, evenly picked): what :func:`frame_view` keeps in view.

    Args:
        model: the robot's MuJoCo model.
        bodies: the ids of the displayed bodies.
        per_body: the most points per body.

    Returns:
        Per body, its points [m] in the body's frame, shape (n, 3).
    """
    out = []
    for b in bodies:
        pts = [np.zeros((1, 3))]  # the body's origin
        for g in np.flatnonzero(model.geom_bodyid == b):
            if model.geom_rgba[g][3] == 0:
                continue
            if int(model.geom_type[g]) == mujoco.mjtGeom.mjGEOM_SPHERE:
                r = float(model.geom_size[g][0])
                pts.append(model.geom_pos[g] + r * np.vstack([np.eye(3), -np.eye(3)]))
                continue
            mesh = _geom_mesh(model, int(g))
            if mesh is not None:
                pts.append(_transform(mesh[0], model.geom_pos[g], model.geom_quat[g]))
        v = np.vstack(pts)
        out.append(v[:: max(1, len(v) // per_body)])
    return out


def world_points(points: list[NDArray], poses: NDArray) -> NDArray:
    """``points`` (per body, body frame) in the world at ``poses`` (per body: x, y, z, qw, qx,
    qy, qz).

    Args:
        points: per body, its points [m] in the body's frame (:func:`body_points`).
        poses: the bodies' poses, 7 numbers each [m, unit quaternion].

    Returns:
        All the points in the world frame [m], shape (n, 3).
    """
    return np.vstack(
        [_transform(v, p[:3], p[3:]) for v, p in zip(points, poses.reshape(-1, 7), strict=True)]
    )


def frame_view(
    points: NDArray,
    direction: NDArray,
    fov: float,
    aspect: float,
    margin: float = 1.15,
) -> tuple[NDArray, NDArray]:
    """The camera (position, look-at point) that looks along ``-direction`` at the centre of
    ``points``' bounding box from the least distance at which every point is in view, with
    ``margin`` (1.15: the view spans 15 % more than the points) on both axes.

    The view's half-angles are ``fov / 2`` (vertical) and ``atan(aspect · tan(fov / 2))``
    (horizontal): a point at (u, v) across the view and depth z in front of the camera is in
    view when ``|u| ≤ z · tan(half-angle)`` on each axis, which bounds the distance from below
    point by point; the largest bound is taken. So a tall window (aspect < 1) moves the camera
    back until the robot's width fits, a wide one until its height fits.

    Args:
        points: (N, 3) world points to keep in view [m].
        direction: from the look-at point towards the camera (any length, not vertical).
        fov: vertical field of view [rad], in (0, π).
        aspect: view width / height, > 0.
        margin: factor > 1 on the spans kept in view.

    Returns:
        (camera position, look-at point) [m].
    """
    if not 0.0 < fov < np.pi:
        raise ValueError(f"'fov' must be in (0, pi) rad, got {fov!r}")
    if not aspect > 0.0:
        raise ValueError(f"'aspect' must be > 0, got {aspect!r}")
    if not margin >= 1.0:
        raise ValueError(f"'margin' must be >= 1, got {margin!r}")
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    right = np.cross(-d, [0.0, 0.0, 1.0])  # the scene's up is +z
    right /= np.linalg.norm(right)
    up = np.cross(right, -d)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    r = pts - centre
    tan_v = np.tan(fov / 2.0) / margin
    tan_h = aspect * np.tan(fov / 2.0) / margin
    # depth of a point at camera distance D: D − r·d; in view when |r·right| ≤ depth · tan_h
    # and |r·up| ≤ depth · tan_v
    dist = np.max(np.maximum(np.abs(r @ right) / tan_h, np.abs(r @ up) / tan_v) + r @ d)
    return centre + dist * d, centre


def polyline(points: NDArray, closed: bool = False) -> NDArray:
    """Segments (N, 2, 3) joining consecutive points.

    Args:
        points: the points, shape (n, 3).
        closed: also join the last point to the first.

    Returns:
        The segments, shape (N, 2, 3).
    """
    p = np.vstack([points, points[:1]]) if closed else points
    return np.stack([p[:-1], p[1:]], axis=1)


def tube(points: NDArray, tangents: NDArray, radius: float, sides: int = 14):
    """(vertices, faces) of a tube of ``radius`` around a polyline (the fixture's channel).

    Args:
        points: the polyline's points [m], shape (n, 3).
        tangents: the tangents at the points (any length), shape (n, 3).
        radius: the tube's radius [m].
        sides: the vertices round each point.

    Returns:
        The vertices (n·sides, 3) and triangle faces (int64 indices).
    """
    n = len(points)
    t = tangents / np.linalg.norm(tangents, axis=1, keepdims=True)
    ref = np.where(np.abs(t[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(t, ref)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(t, u)
    a = np.linspace(0, 2 * np.pi, sides + 1)[:-1]
    v = points[:, None, :] + radius * (
        np.cos(a)[None, :, None] * u[:, None, :] + np.sin(a)[None, :, None] * w[:, None, :]
    )
    v = v.reshape(-1, 3)
    f = []
    for i in range(n - 1):
        for j in range(sides):
            k = (j + 1) % sides
            p0, p1, p2, p3 = i * sides + j, i * sides + k, (i + 1) * sides + k, (i + 1) * sides + j
            f += [[p0, p1, p2], [p0, p2, p3]]
    return v, np.array(f, dtype=np.int64)


def constraint_geometry(name: str, center: NDArray, axes: tuple[float, float], radius: float):
    """Points of the constraint's curve for drawing (closed polyline), or None for surfaces.

    Args:
        name: the constraint's name.
        center: the constraints' centre [m].
        axes: the ellipse's semi-axes [m].
        radius: the circle's radius [m].

    Returns:
        120 points [m], shape (120, 3), for ``ellipse`` and ``circle``; None otherwise.
    """
    a = np.linspace(0, 2 * np.pi, 121)[:-1]
    if name == "ellipse":
        return np.column_stack(
            [
                center[0] + axes[0] * np.cos(a),
                center[1] + axes[1] * np.sin(a),
                np.full_like(a, center[2]),
            ]
        )
    if name == "circle":
        return np.column_stack(
            [
                center[0] + radius * np.cos(a),
                center[1] + radius * np.sin(a),
                np.full_like(a, center[2]),
            ]
        )
    return None


def path_points(path: Path, n: int = 400) -> tuple[NDArray, NDArray]:
    """(points, tangents) along a path, evenly in arc length.

    Args:
        path: the path.
        n: the number of points.

    Returns:
        The points [m] and the tangents dφ/ds, each shape (n, 3).
    """
    s = np.linspace(0.0, path.length, n)
    phi, d1, _ = path.evaluate(s)
    return phi, d1
