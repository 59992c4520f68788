"""Flight conditions [MODEL.md "Flight conditions", thesis V.A-B]: the initial state of a run.

- ``runway``: at rest near the threshold, heading along the runway, pitched so that every wheel
  just touches with its oleo fully extended (the thesis's "released with the wheels just
  touching"); the aircraft then settles onto its gear.
- the ``[initial]`` table (the designer's initial condition) overrides any of: the height of the
  lowest wheel above the runway (or the CG altitude, for free flight), Euler angles, forward
  speed along the heading, sink rate, body rates, and the position.
- ``short_approach`` / ``long_approach``: trimmed (``trim.py``) at the approach speed on a 3 deg
  glide path to the aiming point, gear down and landing flap (as the scenario's controls say),
  aligned with the runway and crabbed into any crosswind so that the ground track follows the
  centerline; the short one 2 km from the aiming point (main wheels about 105 m up, 30 s to
  touchdown), the long one 8 km out (about 420 m, two minutes). ``[initial]`` shifts them:
  ``x_m`` (position along the runway), ``y_m`` (lateral offset), ``euler_deg[2]`` (heading
  offset), ``forward_speed_mps`` (airspeed, retrimmed), ``altitude_m`` (CG height).
"""
from __future__ import annotations

import math

import numpy as np

from .config import ConfigError
from .packing import flap_fraction
from .params import AircraftParams
from .physics import layout as ix
from .physics.rotations import dcm_from_euler, quat_from_euler
from .scenario import Scenario

RUNWAY_START_X_M = 15.0   # CG this far past the threshold at the runway start
GLIDE_SLOPE_DEG = 3.0
# the centre of the aiming-point markings, 1020 ft + 75 ft from the threshold (FAA AC 150/5340-1)
AIM_POINT_X_M = (1020.0 + 75.0) * 0.3048
RUNWAY_LENGTH_M = 2500.0   # the station's runway: threshold at x = 0, far end at x = 2500 m
RUNWAY_WIDTH_M = 45.0      # paved width, centred on the centerline y = 0
APPROACH_SPEED_MPS = 67.0  # aircraft-data: 65-70 m/s, about 1.2-1.3 Vs with landing flap
APPROACH_DISTANCE_M = {"short_approach": 2000.0, "long_approach": 8000.0}


def touching_pitch_rad(ac: AircraftParams) -> float:
    """Pitch at which the front-most and rear-most wheels both just touch, oleos extended."""
    if len(ac.gear) < 2:
        return 0.0
    pts = []
    for sp in ac.gear:
        sdl = sp.sdl_down_b()
        bottom = np.asarray(sp.attach_b_m) + sdl * sp.hub_unloaded_m + np.array([0.0, 0.0, sp.tire_radius_m])
        pts.append(bottom)
    front = max(pts, key=lambda b: b[0])
    rear = min(pts, key=lambda b: b[0])
    if front[0] - rear[0] < 1e-6:
        return 0.0
    # pitch up by theta lifts a point ahead of the CG: z_e = -x sin(theta) + z cos(theta)
    return math.atan2(front[2] - rear[2], front[0] - rear[0])


def lowest_wheel_depth_m(ac: AircraftParams, phi: float, theta: float, psi: float) -> float:
    """Largest earth-z (depth below the CG) of any wheel bottom, oleos fully extended."""
    if not ac.gear:
        return 0.0
    leb = dcm_from_euler(phi, theta, psi)
    depth = -math.inf
    for sp in ac.gear:
        sdl_e = leb @ sp.sdl_down_b()
        za = leb @ np.asarray(sp.attach_b_m)
        if sdl_e[2] <= 0.05:
            continue
        # the tire just touches when |ZaZg| = L0 + R along the SDL
        depth = max(depth, za[2] + (sp.hub_unloaded_m + sp.tire_radius_m) * sdl_e[2])
    return depth if math.isfinite(depth) else 0.0


# how deep an airframe point may start below the runway: its contact spring takes this under a
# fraction of the weight; deeper, the first step would fire the aircraft off the runway
START_PENETRATION_LIMIT_M = 0.02


def _check_airframe_above_runway(scen: Scenario, phi: float, theta: float, psi: float, z_d: float) -> None:
    """A start with part of the airframe (a wing tip of a steep roll, the tail of a high pitch)
    below the runway is refused with the point and its depth, not run."""
    points = scen.aircraft.structure.points
    if not points:
        return
    leb = dcm_from_euler(phi, theta, psi)
    # every point's depth in one product; the loop below only names the first too deep
    depths = z_d + np.array([p for _name, p in points], dtype=float) @ leb[2]
    if not np.any(depths > START_PENETRATION_LIMIT_M):
        return
    for (name, _p), depth in zip(points, depths.tolist()):
        if depth > START_PENETRATION_LIMIT_M:
            ini = scen.initial
            field = ("initial.altitude_m" if ini is not None and ini.altitude_m is not None else "initial.euler_deg")
            value = ini.altitude_m if field == "initial.altitude_m" else (ini.euler_deg if ini is not None else None)
            raise ConfigError(scen.source or None, field, value,
                              f"starts the airframe's {name} {depth:.2f} m below the runway; raise the "
                              f"aircraft or level it")


def initial_state(scen: Scenario) -> tuple[np.ndarray, dict]:
    """The initial state vector, and the control values the condition sets (trim)."""
    if scen.condition in APPROACH_DISTANCE_M:
        return approach_state(scen)
    return runway_state(scen), {}


def _pick(ini, name, default):
    return default if ini is None or getattr(ini, name) is None else getattr(ini, name)


def main_wheel_depth_m(ac: AircraftParams, theta: float) -> float:
    """Depth of the lowest wheel bottom below the CG at pitch theta, oleos extended."""
    return lowest_wheel_depth_m(ac, 0.0, theta, 0.0)


def approach_state(scen: Scenario) -> tuple[np.ndarray, dict]:
    from .packing import wind_vector_ned
    from .trim import trim
    ac = scen.aircraft
    ini = scen.initial
    env = scen.environment
    ctl = scen.controls
    speed = _pick(ini, "forward_speed_mps", APPROACH_SPEED_MPS)
    wind = wind_vector_ned(env.wind_speed_mps, env.wind_from_deg)
    gs_tan = math.tan(math.radians(GLIDE_SLOPE_DEG))
    # crab into the wind so the ground track is the centerline, and steepen or flatten the
    # air-mass path so that the geometric path stays 3 deg
    gamma_a, psi = -math.radians(GLIDE_SLOPE_DEG), 0.0
    for _ in range(6):
        vh = speed * math.cos(gamma_a)
        psi = math.asin(max(-0.9, min(0.9, -wind[1] / vh)))
        ground = vh * math.cos(psi) + wind[0]
        gamma_a = -math.asin(min(0.5, ground * gs_tan / speed))
    x_n = _pick(ini, "x_m", AIM_POINT_X_M - APPROACH_DISTANCE_M[scen.condition])
    tr = trim(ac, speed, math.degrees(gamma_a), altitude_m=max(50.0, (AIM_POINT_X_M - x_n) * gs_tan),
              runway_elevation_m=env.runway_elevation_m, flaps=ctl.flaps, gear_down=ctl.gear_down,
              file=scen.source)
    heading = psi + math.radians(_pick(ini, "euler_deg", (0.0, 0.0, 0.0))[2])
    theta = tr.theta_rad
    if ini is not None and ini.altitude_m is not None:
        z_d = -ini.altitude_m
    else:
        # the main wheels on the glide path to the aiming point
        z_d = -(max(0.0, AIM_POINT_X_M - x_n) * gs_tan + main_wheel_depth_m(ac, theta))
    x = np.zeros(ix.state_size(len(ac.gear)))
    x[ix.X_N], x[ix.X_E], x[ix.X_D] = x_n, _pick(ini, "y_m", 0.0), z_d
    x[ix.Q0:ix.Q3 + 1] = quat_from_euler(0.0, theta, heading)
    leb = dcm_from_euler(0.0, theta, heading)
    v_air_b = np.array([speed * math.cos(tr.alpha_rad), 0.0, speed * math.sin(tr.alpha_rad)])
    x[ix.U:ix.W + 1] = leb.T @ (leb @ v_air_b + wind)
    x[ix.ENG] = tr.throttle
    x[ix.GEAR] = 1.0 if ctl.gear_down else 0.0
    x[ix.FLAP] = flap_fraction(ac, ctl.flaps)
    for i, sp in enumerate(ac.gear):
        x[ix.strut_offset(i) + ix.S_L] = sp.hub_unloaded_m
    return x, {"throttle": tr.throttle, "elevator": tr.elevator}


def runway_state(scen: Scenario) -> np.ndarray:
    ac = scen.aircraft
    ini = scen.initial
    pick = (lambda name, default: _pick(ini, name, default))
    theta_default = math.degrees(touching_pitch_rad(ac))
    phi_d, theta_d, psi_d = pick("euler_deg", (0.0, theta_default, 0.0))
    phi, theta, psi = math.radians(phi_d), math.radians(theta_d), math.radians(psi_d)
    speed = pick("forward_speed_mps", 0.0)
    sink = pick("sink_rate_mps", 0.0)
    rates = np.radians(pick("body_rates_degps", (0.0, 0.0, 0.0)))
    x_n = pick("x_m", RUNWAY_START_X_M)
    y_e = pick("y_m", 0.0)
    if ini is not None and ini.altitude_m is not None:
        z_d = -ini.altitude_m
    else:
        z_d = -lowest_wheel_depth_m(ac, phi, theta, psi) - pick("wheel_height_m", 0.0)
    _check_airframe_above_runway(scen, phi, theta, psi, z_d)

    x = np.zeros(ix.state_size(len(ac.gear)))
    x[ix.X_N], x[ix.X_E], x[ix.X_D] = x_n, y_e, z_d
    x[ix.Q0:ix.Q3 + 1] = quat_from_euler(phi, theta, psi)
    leb = dcm_from_euler(phi, theta, psi)
    v_e = np.array([speed * math.cos(psi), speed * math.sin(psi), sink])
    x[ix.U:ix.W + 1] = leb.T @ v_e
    x[ix.P:ix.R + 1] = rates
    ctl = scen.controls
    x[ix.ENG] = ctl.throttle          # the engine starts spooled to the initial throttle
    x[ix.GEAR] = 1.0 if ctl.gear_down else 0.0
    x[ix.FLAP] = flap_fraction(ac, ctl.flaps)
    for i, sp in enumerate(ac.gear):
        off = ix.strut_offset(i)
        x[off + ix.S_L] = sp.hub_unloaded_m
    return x
