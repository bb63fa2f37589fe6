"""The live page's 3-D task geometry (a part of :class:`rehabctl.live.app.LiveApp`): the scene
at start-up (ground, robot, gizmo, markers, force arrows) and the constraint or the path with
its channel."""

from __future__ import annotations

import numpy as np

from .scene import (
    NO_SHADOW,
    add_robot,
    body_points,
    configure_rendering,
    constraint_geometry,
    path_points,
    polyline,
    tube,
)


class SceneMixin:
    """Scene set-up and task geometry (module doc); mixed into ``LiveApp``."""

    # ------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        sc, lp = self.server.scene, self.loop
        c = lp.center
        sc.set_up_direction("+z")
        configure_rendering(self.server)
        self._grid = sc.add_grid(
            "/ground",
            width=2.0,
            height=2.0,
            cell_size=0.1,
            position=(c[0], c[1], 0.0),
            shadow_opacity=0.0,
        )
        m = lp.robot.model
        self.frames = add_robot(sc, m, lp.display_bodies, m.body(lp.robot.handle_body).id)
        self._body_points = body_points(m, lp.display_bodies)
        self.gizmo = sc.add_transform_controls(
            "/hand",
            scale=0.12,
            disable_rotations=True,
            depth_test=False,
            position=tuple(lp.home_grip),
        )
        self._hand_target = np.array(lp.home_grip)
        self.gizmo.on_update(self._on_gizmo)
        sc.add_icosphere("/hand/ball", radius=0.012, color=(220, 60, 60), **NO_SHADOW)
        self.grip_marker = sc.add_icosphere("/grip", radius=0.008, color=(40, 40, 40), **NO_SHADOW)
        self.ref_marker = sc.add_icosphere(
            "/reference", radius=0.007, color=(40, 160, 60), **NO_SHADOW
        )
        x = lp.home_grip
        seg = np.array([[x, x]])
        # force arrows: the hand's force (red) and the controller's estimate from the F/T
        # sensor (orange), 4 mm per newton
        self.arrow_hand = sc.add_line_segments("/force/hand", seg, (220, 40, 40), thickness=0.006)
        self.arrow_sensed = sc.add_line_segments(
            "/force/sensed", seg, (240, 160, 20), thickness=0.004
        )
        self._geometry_key = None

    def _draw_task(self, mode: str, constraint: str) -> None:
        """The constraint (VCAC) or the path and its channel (exercise)."""
        key = (mode, constraint, id(self.exercise_path), self._delta())
        if key == self._geometry_key:
            return
        self._geometry_key = key
        sc, lp, cfg = self.server.scene, self.loop, self.loop.cfg
        for name in ("/task/curve", "/task/surface", "/task/channel"):
            try:
                sc.remove_by_name(name)  # type: ignore[attr-defined]
            except Exception:
                pass
        c = lp.center
        if mode == "exercise":
            pts, tan = path_points(self.exercise_path)
            sc.add_line_segments("/task/curve", polyline(pts), (30, 110, 220), thickness=0.004)
            v, f = tube(pts, tan, self._delta())
            sc.add_mesh_simple(
                "/task/channel",
                v,
                f,
                color=(60, 140, 255),
                opacity=0.18,
                side="double",
                **NO_SHADOW,
            )
        elif mode == "vcac":
            pts = constraint_geometry(constraint, c, cfg.ellipse_axes, cfg.radius)
            if pts is not None:
                sc.add_line_segments(
                    "/task/curve", polyline(pts, True), (220, 50, 50), thickness=0.004
                )
            elif constraint == "sphere":
                sc.add_icosphere(
                    "/task/surface",
                    radius=cfg.radius,
                    color=(220, 80, 80),
                    opacity=0.2,
                    position=tuple(c),
                    **NO_SHADOW,
                )
            else:
                sc.add_box(
                    "/task/surface",
                    color=(220, 80, 80),
                    dimensions=(0.5, 0.5, 0.002),
                    opacity=0.25,
                    position=tuple(c),
                    **NO_SHADOW,
                )
        if self.taught is not None and mode != "exercise":
            pts, _ = path_points(self.taught)
            sc.add_line_segments("/task/curve", polyline(pts), (30, 110, 220), thickness=0.004)

    def _delta(self) -> float:
        return float(self.params["delta"].value) if hasattr(self, "params") else 0.03
