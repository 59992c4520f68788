"""The landing gear in a viser scene: each strut's nodes, built once and updated per frame.

One :class:`StrutNodes` per strut, under ``/aircraft/gear/<node>`` (the subtree described in
:mod:`station.gear_draw`) with its ground-force arrow at ``/forces/<node>``. The scene API is
duck-typed (``add_frame``, ``add_cylinder``, ``add_mesh_simple``, ``add_arrows``); every change
goes through the caller's ``set_attr(handle, attribute, value)`` so that the scene can count what
it pushes, and only what changed is pushed.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

from station.frames3d import all_finite, ned_to_viser, quat_from_axis_angle
from station.gear_draw import (
    FAILED_PISTON_COLOUR,
    FAILED_STRUT_COLOUR,
    FORCE_COLOUR,
    PISTON_COLOUR,
    RIM_COLOUR,
    SPOKE_COLOUR,
    STRUT_COLOUR,
    TIRE_COLOUR,
    StrutGeometry,
    StrutPose,
    force_arrow_segment,
    ground_force_ned,
    load_colour,
    strut_pose,
    wheel_meshes,
)

__all__ = ["StrutNodes", "changed", "node_names", "SPIN_MAX_STEP_RAD"]

#: largest wheel rotation shown per update: the spokes repeat every 60 deg, so faster turning
#: would alias (a wheel at speed seeming to stand still or run backwards at 30 Hz)
SPIN_MAX_STEP_RAD = 0.45

SetAttr = Callable[[Any, str, Any], None]


def changed(cache: dict, key: str, value, tol: float) -> bool:
    """True (and ``cache[key] = value``) unless ``value`` is within ``tol`` of the cached one."""
    old = cache.get(key)
    if old is not None:
        if isinstance(value, tuple):
            if all(abs(a - b) <= tol for a, b in zip(old, value)):
                return False
        elif isinstance(value, bool) or isinstance(value, str):
            if old == value:
                return False
        elif abs(old - value) <= tol:
            return False
    cache[key] = value
    return True


def node_names(names: Iterable[str]) -> dict[str, str]:
    """A scene-tree-safe node name for each strut name (a "/" would nest a node), unique; plain
    names ("nose", "left_main") are kept as they are."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for name in names:
        node = re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "strut"
        base, k = node, 2
        while node in used:
            node, k = f"{base}_{k}", k + 1
        used.add(node)
        out[name] = node
    return out


@dataclass
class StrutNodes:
    geom: StrutGeometry
    frame: Any
    cylinder: Any
    piston: Any
    wheel: Any
    tire: Any
    fork: Any
    spin: Any
    rim: Any
    arrow: Any
    spin_rad: float = 0.0
    spin_rate: float = 0.0
    last: dict = field(default_factory=dict)

    @classmethod
    def build(cls, sc, g: StrutGeometry, node: str) -> "StrutNodes":
        """Add one strut's nodes to the scene API ``sc`` (down and fully extended)."""
        base = f"/aircraft/gear/{node}"
        frame = sc.add_frame(base, show_axes=False, position=g.attach_b, wxyz=g.strut_quat)
        cyl = sc.add_cylinder(f"{base}/cylinder", radius=g.cylinder_radius_m,
                              height=g.cylinder_length_m, color=STRUT_COLOUR,
                              position=(0.0, 0.0, 0.5 * g.cylinder_length_m), radial_segments=20)
        wheel = sc.add_frame(f"{base}/wheel", show_axes=False, position=(0.0, 0.0, g.hub_unloaded_m))
        piston = sc.add_cylinder(f"{base}/wheel/piston", radius=g.piston_radius_m,
                                 height=g.piston_length_m, color=PISTON_COLOUR,
                                 position=(0.0, 0.0, -0.5 * g.piston_length_m), radial_segments=16)
        meshes = wheel_meshes(g)
        fork = sc.add_mesh_simple(f"{base}/wheel/fork", meshes["fork"].vertices, meshes["fork"].faces,
                                  color=STRUT_COLOUR)
        tire = sc.add_mesh_simple(f"{base}/wheel/tire", meshes["tire"].vertices, meshes["tire"].faces,
                                  color=TIRE_COLOUR, position=(0.0, 0.0, -g.tire_radius_m))
        spin = sc.add_frame(f"{base}/wheel/spin", show_axes=False)
        rim = sc.add_mesh_simple(f"{base}/wheel/spin/rim", meshes["rim"].vertices, meshes["rim"].faces,
                                 color=RIM_COLOUR)
        sc.add_mesh_simple(f"{base}/wheel/spin/spokes", meshes["spokes"].vertices,
                           meshes["spokes"].faces, color=SPOKE_COLOUR)
        arrow = sc.add_arrows(f"/forces/{node}",
                              points=np.zeros((1, 2, 3), np.float32) + [[[0, 0, 0], [0, 0, 1]]],
                              colors=FORCE_COLOUR, shaft_radius=0.06, head_radius=0.16,
                              head_length=0.3, visible=False)
        return cls(g, frame, cyl, piston, wheel, tire, fork, spin, rim, arrow)

    def update(self, view, gear_pos, dt: float, vel, p, R, *, show_failures: bool,
               show_forces: bool, set_attr: SetAttr) -> StrutPose | None:
        """Push one frame of this strut from its ``StrutView``; ``vel``: body velocity, ``p``,
        ``R``: CG position and body-to-NED rotation (None when the body pose is not usable).
        Returns the pose drawn, or None when the view was not finite (the last pose stays)."""
        g, c = self.geom, self.last
        if not all_finite(getattr(view, "hub_dist_m", 0.0), getattr(view, "turn_angle_rad", 0.0),
                          getattr(view, "tire_deflection_m", 0.0)) or not all_finite(gear_pos):
            return None                                     # keep the last good pose
        pose = strut_pose(g, view, gear_pos, show_failures)
        if changed(c, "visible", pose.visible, 0):
            set_attr(self.frame, "visible", pose.visible)
        if not pose.visible:
            if changed(c, "arrow_vis", False, 0):
                set_attr(self.arrow, "visible", False)
            return pose
        if changed(c, "fold", round(pose.fold_rad, 4), 1e-4):
            set_attr(self.frame, "wxyz", pose.gear_quat)
        if changed(c, "hub", round(pose.hub_dist_m, 4), 4e-4):
            set_attr(self.wheel, "position", (0.0, 0.0, pose.hub_dist_m))
        if changed(c, "cyl", round(pose.cylinder_visible_m, 4), 1e-4):
            s = pose.cylinder_visible_m / g.cylinder_length_m
            set_attr(self.cylinder, "scale", (1.0, 1.0, s))
            set_attr(self.cylinder, "position", (0.0, 0.0, 0.5 * pose.cylinder_visible_m))
        if changed(c, "piston", round(pose.piston_drawn_m, 4), 1e-4):
            if c.get("piston_scaled") or pose.piston_drawn_m < g.piston_length_m - 1e-4:
                c["piston_scaled"] = True                   # only a strut shorter than hub_min
                set_attr(self.piston, "scale", (1.0, 1.0, pose.piston_drawn_m / g.piston_length_m))
                set_attr(self.piston, "position", (0.0, 0.0, -0.5 * pose.piston_drawn_m))
        if changed(c, "turn", round(pose.turn_rad, 4), 2e-4):
            set_attr(self.wheel, "wxyz", quat_from_axis_angle((0, 0, 1), pose.turn_rad))
        if changed(c, "tire_vis", pose.tire_visible, 0):
            set_attr(self.tire, "visible", pose.tire_visible)
        if pose.tire_visible and changed(c, "squash", round(pose.tire_scale_z, 3), 1e-3):
            set_attr(self.tire, "scale", (1.0, 1.0, pose.tire_scale_z))
        if changed(c, "tint", pose.tinted, 0):
            set_attr(self.cylinder, "color", FAILED_STRUT_COLOUR if pose.tinted else STRUT_COLOUR)
            set_attr(self.piston, "color", FAILED_PISTON_COLOUR if pose.tinted else PISTON_COLOUR)
            set_attr(self.fork, "color", FAILED_STRUT_COLOUR if pose.tinted else STRUT_COLOUR)
        wow = bool(getattr(view, "wow", False))
        self._roll(pose, wow, bool(getattr(view, "wheel_locked", False)), dt, vel, set_attr)
        self._force_arrow(view, pose, wow and show_forces and p is not None, p, R, set_attr)
        return pose

    def _roll(self, pose: StrutPose, wow: bool, locked: bool, dt: float, vel, set_attr: SetAttr) -> None:
        """Rolling: spin = distance / radius, about +y (the top of the wheel goes forward). A wheel
        its brake has locked (``StrutView.wheel_locked``) skids: it stops turning at once."""
        psi = pose.turn_rad
        v_roll = float(vel[0]) * math.cos(psi) + float(vel[1]) * math.sin(psi)
        if wow and locked:
            self.spin_rate = 0.0
        elif wow and pose.r_eff_m > 0.01:
            self.spin_rate = -v_roll / pose.r_eff_m
        else:
            self.spin_rate *= math.exp(-dt / 4.0)           # spins down in the air
        if dt > 0.0 and abs(self.spin_rate) > 1e-3:
            step = max(-SPIN_MAX_STEP_RAD, min(SPIN_MAX_STEP_RAD, self.spin_rate * dt))
            self.spin_rad = (self.spin_rad + step) % (2.0 * math.pi)
            if changed(self.last, "spin", round(self.spin_rad, 3), 2e-3):
                set_attr(self.spin, "wxyz", quat_from_axis_angle((0, 1, 0), self.spin_rad))

    def _force_arrow(self, view, pose: StrutPose, show: bool, p, R, set_attr: SetAttr) -> None:
        """The ground-force arrow beside the contact point, coloured by force / limit."""
        c = self.last
        fvec = ground_force_ned(view, pose, R) if show else None
        show = fvec is not None
        if changed(c, "arrow_vis", show, 0):
            set_attr(self.arrow, "visible", show)
        if not show:
            return
        contact, tip = force_arrow_segment(self.geom, pose, fvec, p, R)
        pts = np.array([[ned_to_viser(contact), ned_to_viser(tip)]], np.float32)
        if changed(c, "arrow", tuple(round(float(v), 2) for v in pts.ravel()), 0.01):
            set_attr(self.arrow, "points", pts)
        limit = float(getattr(view, "limit_N", 0.0) or 0.0)
        ratio = float(np.linalg.norm(fvec)) / limit if limit > 0 and math.isfinite(limit) else 0.0
        colour = load_colour(ratio)
        if changed(c, "arrow_colour", colour, 0):
            set_attr(self.arrow, "colors", np.array(colour, np.uint8))
