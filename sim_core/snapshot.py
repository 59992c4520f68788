"""``Snapshot``: what the scene, the instruments and the plots need of one instant of a run.

Plain frozen data, made by ``Simulation.snapshot()`` in the sim thread and read by the viewer
threads; no references into the live state. Frames: positions in the earth frame NED (x north
along the runway, y east, z down, runway surface z = 0), body vectors in body FRD axes; the scene
converts to its own axes in one place.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any


def wheel_locked(mu_x: float, mu_y: float) -> bool:
    """Whether a wheel on the runway is locked by its brake and skids instead of rolling: its
    friction limit along x_T, ``min(mu_rolling + mu_brake, mu_kinetic)`` (docs/model.md), has
    reached the kinetic coefficient in effect, which is also its limit along y_T. ``mu_x`` and
    ``mu_y`` are the kernel's limits (the telemetry's ``<strut>_mu_x``, ``_mu_y``): both 0
    without contact, so an airborne wheel is never locked."""
    return mu_y > 0.0 and mu_x >= mu_y


def hydroplaning(mu_y: float, mu_kinetic: float, flooded: bool, hydroplaning_ratio: float) -> bool:
    """Whether a wheel on the runway hydroplanes: the third it is on has standing water or slush
    deeper than 3 mm (``flooded``; ``RunwayCondition.flooded_at``) and the wheel's friction limit
    ``mu_y`` (the telemetry's ``<strut>_mu_y``) is down to the hydroplaning ratio of its dry
    ``mu_kinetic`` (docs/runway.md). Only on a flooded third: wet ice's ratio is the same 0.05.
    ``mu_y`` is 0 without contact, so an airborne wheel never hydroplanes."""
    return flooded and 0.0 < mu_y <= hydroplaning_ratio * mu_kinetic * (1.0 + 1e-9)


def wheel_x_m(x_n_m: float, dcm_be, attach_b_m, sdl_b, hub_dist_m: float) -> float:
    """A wheel hub's distance along the runway [m]: the CG's ``x_n_m`` plus the earth x of the
    hub's body position ``attach + hub_dist sdl`` (``dcm_be``: body to earth)."""
    return float(x_n_m + sum(dcm_be[0][j] * (attach_b_m[j] + hub_dist_m * sdl_b[j]) for j in range(3)))


@dataclass(frozen=True)
class StrutView:
    name: str
    attach_b_m: tuple[float, float, float]    # Za, body axes
    sdl_b: tuple[float, float, float]         # strut deflection line (unit, pointing down the strut)
    x_s_b: tuple[float, float, float]         # strut x axis (wheel rolling direction at psi_T = 0)
    hub_dist_m: float                         # |ZaZw|
    hub_unloaded_m: float
    hub_min_m: float
    turn_angle_rad: float                     # psi_T
    tire_radius_m: float
    rim_radius_m: float
    tire_deflection_m: float                  # >= 0: how far the tire (or rim) is squashed
    wow: bool
    deployed: bool                            # gear down and strut present
    tire_present: bool
    severed: bool
    failed: bool                              # any failure active (instructor's eyes only)
    failure_kinds: tuple[str, ...]            # active failure kinds (instructor's eyes only)
    tire_force_N: float
    oleo_force_N: float
    normal_force_N: float
    roll_force_N: float
    side_force_N: float
    limit_N: float                            # the strut's sever threshold if set, else a design load
    grip_ratio: float = 1.0                   # runway friction left now: mu_y / dry mu_kinetic (docs/runway.md)
    hydroplaning: bool = False                # on standing water / slush above its hydroplaning speed
    wheel_locked: bool = False                # braked to the kinetic limit: skids, does not turn (``wheel_locked``)


@dataclass(frozen=True)
class Snapshot:
    t_s: float
    step: int
    pos_ned_m: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]   # body to NED
    euler_deg: tuple[float, float, float]          # roll, pitch, heading
    vel_body_mps: tuple[float, float, float]
    rates_degps: tuple[float, float, float]
    gs_mps: float
    tas_mps: float
    vs_mps: float                                  # vertical speed, up positive
    h_cg_m: float
    alt_m: float
    alpha_deg: float
    gear_pos: float                                # 0 retracted .. 1 down and locked
    gear_down_cmd: bool
    flap_pos: float
    throttle: float
    thrust_N: float
    brake_left: float
    brake_right: float
    steering: float
    elevator: float
    aileron: float
    rudder: float
    autopilot: bool
    structure_contacts: int
    struts: tuple[StrutView, ...]
    stopped: str | None = None
    runway: Any = None                        # the runway condition now (sim_core.runway.RunwayCondition)
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)   # the wind now (the air's velocity, NED)
    radio_height_m: float = 0.0                    # lowest wheel (or the CG, gear up) above the runway
