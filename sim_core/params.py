"""Aircraft parameters: frozen dataclasses loaded from TOML, validated at load, saved back exactly.

The aircraft file has one table per subsystem (``[mass]``, ``[aero]``, ``[engine]``,
``[controls]``, ``[ground]``, ``[structure]`` with ``[structure.points]``) and one table per
strut, ``[gear.<name>]`` (docs/formats.md, "Aircraft file"). ``[aero]`` and
``[engine]`` are optional (a free rigid body has neither), and so are the struts.
All values are SI; angles given in degrees carry ``_deg`` and are converted when packed.
"""
from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .assets import aircraft_names, aircraft_path, asset_dir
from .config import ConfigError, cached_build, from_dict, param, read_toml, to_dict
from .physics.layout import MAX_PIN_POINTS, P_ATM_PA

OLEO_MODELS = ("linear", "oleo_pneumatic")

ASSETS = asset_dir()   # the packaged assets, in a checkout and in a wheel alike (assets.py)
AIRCRAFT_DIR = ASSETS / "aircraft"


@dataclass(frozen=True, kw_only=True)
class MassParams:
    mass_kg: float = param(unit="kg", lo=0.0, lo_open=True, help="total mass, wheels included", hi=1e+06)
    Ixx_kg_m2: float = param(unit="kg m^2", lo=0.0, lo_open=True, help="roll inertia", hi=1e+09)
    Iyy_kg_m2: float = param(unit="kg m^2", lo=0.0, lo_open=True, help="pitch inertia", hi=1e+09)
    Izz_kg_m2: float = param(unit="kg m^2", lo=0.0, lo_open=True, help="yaw inertia", hi=1e+09)
    Ixz_kg_m2: float = param(0.0, unit="kg m^2", help="product of inertia (positive as in Roskam)", lo=-1e+09, hi=1e+09)
    gravity_mps2: float = param(9.80665, unit="m/s^2", lo=0.0, help="gravitational acceleration", hi=30)

    def _validate(self, file: Any, prefix: str) -> None:
        if self.Ixz_kg_m2 ** 2 >= self.Ixx_kg_m2 * self.Izz_kg_m2:
            raise ConfigError(file, f"{prefix}.Ixz_kg_m2", self.Ixz_kg_m2,
                              "makes the inertia tensor non-positive (Ixz^2 >= Ixx Izz)")
        # No triangle-inequality check: Roskam's Learjet 24 set itself has Izz 0.4 % above
        # Ixx + Iyy; the dynamics only need a positive-definite tensor.


@dataclass(frozen=True, kw_only=True)
class AeroParams:
    wing_area_m2: float = param(unit="m^2", lo=0.0, lo_open=True, hi=1000)
    span_m: float = param(unit="m", lo=0.0, lo_open=True, hi=100)
    chord_m: float = param(unit="m", lo=0.0, lo_open=True, help="mean aerodynamic chord", hi=30)
    CL0: float = param(unit="-", lo=-5, hi=5)
    CL_alpha: float = param(unit="1/rad", lo=0.0, hi=20)
    CL_q: float = param(0.0, unit="1/rad", lo=-50, hi=50)
    CL_de: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    CD0: float = param(unit="-", lo=0.0, hi=2)
    CD_k: float = param(unit="-", lo=0.0, help="induced drag factor K in CD0 + K CL^2", hi=1)
    Cm0: float = param(0.0, unit="-", lo=-5, hi=5)
    Cm_alpha: float = param(unit="1/rad", lo=-20, hi=20)
    Cm_q: float = param(0.0, unit="1/rad", lo=-100, hi=100)
    Cm_de: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    CY_beta: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    CY_dr: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cl_beta: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cl_p: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cl_r: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cl_da: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cl_dr: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cn_beta: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cn_p: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cn_r: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cn_da: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    Cn_dr: float = param(0.0, unit="1/rad", lo=-10, hi=10)
    dCL_landing_flap: float = param(0.0, unit="-", help="lift increment at landing flap", lo=-5, hi=5)
    dCD_landing_flap: float = param(0.0, unit="-", lo=0.0, hi=1)
    dCm_landing_flap: float = param(0.0, unit="-", lo=-5, hi=5)
    takeoff_flap_fraction: float = param(0.5, unit="-", lo=0.0, hi=1.0,
                                         help="take-off flap as a fraction of landing flap")
    dCD_gear: float = param(0.0, unit="-", lo=0.0, help="drag increment, gear down", hi=1)
    alpha_stall_deg: float = param(unit="deg", lo=0.0, lo_open=True, hi=45.0)
    stall_blend_deg: float = param(2.0, unit="deg", lo=0.1, hi=20.0)


@dataclass(frozen=True, kw_only=True)
class EngineParams:
    max_thrust_N: float = param(unit="N", lo=0.0, hi=1e+06)
    position_b_m: tuple[float, float, float] = param(unit="m", lo=-100.0, hi=100.0, help="thrust point, body axes")
    spool_time_constant_s: float = param(1.0, unit="s", lo=0.0, lo_open=True, hi=60)


@dataclass(frozen=True, kw_only=True)
class ControlParams:
    elevator_max_deg: float = param(20.0, unit="deg", lo=0.0, hi=60.0)
    aileron_max_deg: float = param(20.0, unit="deg", lo=0.0, hi=60.0)
    rudder_max_deg: float = param(25.0, unit="deg", lo=0.0, hi=60.0)
    gear_transit_s: float = param(6.0, unit="s", lo=0.0, lo_open=True, hi=120)
    flap_transit_s: float = param(8.0, unit="s", lo=0.0, lo_open=True, hi=120)


@dataclass(frozen=True, kw_only=True)
class GroundParams:
    """The friction model of the wheels (see ``physics/gear.py``)."""
    bristle_stiffness_per_m: float = param(100.0, hi=100000, unit="1/m", lo=0.0, lo_open=True,
                                           help="friction stiffness per newton of normal force")
    bristle_damping_s: float = param(0.03, unit="s", lo=0.0, hi=10)
    bristle_relax_s: float = param(0.05, unit="s", lo=0.0, lo_open=True, hi=10)
    cornering_stiffness_per_rad: float = param(8.6, hi=100, unit="1/rad", lo=0.0, lo_open=True,
                                               help="side force per newton of load per radian of slip")


@dataclass(frozen=True, kw_only=True)
class StructureParams:
    k_N_per_m: float = param(1.0e7, unit="N/m", lo=0.0, lo_open=True, hi=1e+10)
    c_N_s_per_m: float = param(3.0e5, unit="N s/m", lo=0.0, hi=1e+09)
    mu_kinetic: float = param(0.4, unit="-", lo=0.0, hi=2.0)
    v_eps_mps: float = param(0.05, unit="m/s", lo=0.0, lo_open=True, hi=10)
    points: tuple[tuple[str, tuple[float, float, float]], ...] = ()


@dataclass(frozen=True, kw_only=True)
class StrutParams:
    name: str = param(help="strut name")
    attach_b_m: tuple[float, float, float] = param(unit="m", lo=-100.0, hi=100.0, help="attachment point Za, body axes")
    sdl_angles_deg: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), unit="deg", help="strut frame angles (phi_s, theta_s, psi_s) from the body")
    hub_unloaded_m: float = param(unit="m", lo=0.0, lo_open=True, help="|ZaZw| fully extended", hi=10)
    hub_min_m: float = param(unit="m", lo=0.0, lo_open=True, help="|ZaZw| fully compressed", hi=10)
    k_oleo_N_per_m: float = param(unit="N/m", lo=0.0, lo_open=True, hi=1e+09)
    c_oleo_N_s_per_m: float = param(unit="N s/m", lo=0.0, hi=1e+08)
    oleo_threshold_N: float = param(unit="N", lo=0.0, help="breakout force (preload at full extension)", hi=1e+07)
    k_tire_N_per_m: float = param(unit="N/m", lo=0.0, lo_open=True, hi=1e+09)
    tire_radius_m: float = param(unit="m", lo=0.0, lo_open=True, hi=3)
    rim_radius_m: float = param(unit="m", lo=0.0, lo_open=True, hi=3)
    wheel_mass_kg: float = param(unit="kg", lo=0.0, lo_open=True, hi=2000)
    mu_rolling: float = param(unit="-", lo=0.0, hi=1.0)
    mu_kinetic: float = param(unit="-", lo=0.0, lo_open=True, hi=1.5)
    steerable: bool = param(False)
    brake: str = param("none", choices=("none", "left", "right"))
    k_rim_N_per_m: float = param(1.0e7, unit="N/m", lo=0.0, lo_open=True)
    mu_rim_rolling: float = param(0.25, unit="-", lo=0.0, hi=1.5)
    mu_rim_kinetic: float = param(0.4, unit="-", lo=0.0, lo_open=True, hi=1.5)
    mu_brake_max: float = param(0.0, unit="-", lo=0.0, hi=1.5, help="brake coefficient at full pedal")
    steer_max_deg: float = param(0.0, unit="deg", lo=0.0, hi=90.0)
    steer_fade_start_mps: float = param(10.0, unit="m/s", lo=0.0)
    steer_fade_end_mps: float = param(40.0, unit="m/s", lo=0.0)
    blowout_side_impulse_N_s: float = param(0.0, unit="N s", lo=0.0,
                                            help="side-force impulse of a blowout on this wheel")
    # docs/runway.md: the wet-runway friction (14 CFR 25.109(c)) and the hydroplaning speed
    # (9 sqrt(p) kt) depend on it; default 115 psi, a Learjet 24/25-class main tire (approximate)
    tire_pressure_Pa: float = param(793e3, unit="Pa", lo=1e5, hi=3e6,
                                    help="tire inflation pressure (wet-runway friction, hydroplaning speed)")
    # the oleo model (docs/model.md, "The oleo-pneumatic strut"); k_oleo_N_per_m, c_oleo_N_s_per_m
    # and oleo_threshold_N are the linear model's, the fields below the oleo-pneumatic one's
    oleo_model: str = param("linear", choices=OLEO_MODELS,
                            help="linear spring-damper (the thesis) or oleo_pneumatic")
    gas_pressure_Pa: float = param(0.0, unit="Pa", lo=0.0, hi=1e8,
                                   help="oleo_pneumatic: absolute gas pressure at full extension (inflation)")
    piston_area_m2: float = param(0.0, unit="m^2", lo=0.0, hi=1.0,
                                  help="oleo_pneumatic: area the gas pressure acts on (pneumatic area)")
    gas_volume_m3: float = param(0.0, unit="m^3", lo=0.0, hi=10.0,
                                 help="oleo_pneumatic: gas volume at full extension")
    polytropic_n: float = param(1.1, unit="-", lo=1.0, hi=1.67,
                                help="oleo_pneumatic: polytropic exponent (1 isothermal, 1.4 adiabatic)")
    oil_density_kg_per_m3: float = param(850.0, unit="kg/m^3", lo=0.0, lo_open=True, hi=2000.0,
                                         help="oleo_pneumatic: hydraulic oil density")
    hydraulic_area_m2: float = param(0.0, unit="m^2", lo=0.0, hi=1.0,
                                     help="oleo_pneumatic: area pushing oil through the orifice; 0 = piston_area_m2")
    orifice_area_m2: float = param(0.0, unit="m^2", lo=0.0, hi=1.0,
                                   help="oleo_pneumatic: net orifice area in compression (without a metering pin)")
    orifice_area_rebound_m2: float = param(0.0, unit="m^2", lo=0.0, hi=1.0,
                                           help="oleo_pneumatic: net orifice area in extension; 0 = as in compression")
    discharge_coeff: float = param(0.8, unit="-", lo=0.0, lo_open=True, hi=1.0,
                                   help="oleo_pneumatic: orifice discharge coefficient")
    metering_pin_stroke_m: tuple[float, ...] | None = param(
        None, unit="m", lo=0.0, hi=10.0, help="oleo_pneumatic: strokes of the metering-pin table, increasing")
    metering_pin_area_m2: tuple[float, ...] | None = param(
        None, unit="m^2", lo=0.0, lo_open=True, hi=1.0, help="oleo_pneumatic: net orifice area at those strokes")
    seal_friction_N: float = param(0.0, unit="N", lo=0.0, hi=1e7,
                                   help="oleo_pneumatic: seal (Coulomb) friction force")
    seal_friction_v_eps_mps: float = param(0.01, unit="m/s", lo=0.0, lo_open=True, hi=1.0,
                                           help="oleo_pneumatic: stroke rate below which seal friction is regularised")

    def _validate(self, file: Any, prefix: str) -> None:
        if self.hub_min_m >= self.hub_unloaded_m:
            raise ConfigError(file, f"{prefix}.hub_min_m", self.hub_min_m,
                              f"must be less than hub_unloaded_m = {self.hub_unloaded_m:g} m")
        if self.rim_radius_m >= self.tire_radius_m:
            raise ConfigError(file, f"{prefix}.rim_radius_m", self.rim_radius_m,
                              f"must be less than tire_radius_m = {self.tire_radius_m:g} m")
        if self.mu_rolling > self.mu_kinetic:
            raise ConfigError(file, f"{prefix}.mu_rolling", self.mu_rolling,
                              f"must not exceed mu_kinetic = {self.mu_kinetic:g}")
        if self.steer_fade_end_mps <= self.steer_fade_start_mps:
            raise ConfigError(file, f"{prefix}.steer_fade_end_mps", self.steer_fade_end_mps,
                              f"must exceed steer_fade_start_mps = {self.steer_fade_start_mps:g} m/s")
        if self.brake != "none" and self.mu_brake_max <= 0.0:
            raise ConfigError(file, f"{prefix}.mu_brake_max", self.mu_brake_max,
                              "must be positive on a braked wheel")
        if self.sdl_down_b()[2] <= 0.05:
            raise ConfigError(file, f"{prefix}.sdl_angles_deg", self.sdl_angles_deg,
                              "make the strut point sideways or up; it could never touch the runway")
        self._validate_oleo(file, prefix)

    @property
    def stroke_m(self) -> float:
        """The available stroke, hub_unloaded_m - hub_min_m."""
        return self.hub_unloaded_m - self.hub_min_m

    @property
    def hydraulic_area_eff_m2(self) -> float:
        return self.hydraulic_area_m2 if self.hydraulic_area_m2 > 0.0 else self.piston_area_m2

    def _validate_oleo(self, file: Any, prefix: str) -> None:
        pin_s, pin_a = self.metering_pin_stroke_m, self.metering_pin_area_m2
        if (pin_s is None) != (pin_a is None):
            name = "metering_pin_area_m2" if pin_a is None else "metering_pin_stroke_m"
            raise ConfigError(file, f"{prefix}.{name}", None,
                              "is missing: a metering pin needs both metering_pin_stroke_m and metering_pin_area_m2")
        if pin_s is not None:
            if not 2 <= len(pin_s) <= MAX_PIN_POINTS:
                raise ConfigError(file, f"{prefix}.metering_pin_stroke_m", pin_s,
                                  f"must have 2 to {MAX_PIN_POINTS} points")
            if len(pin_a) != len(pin_s):
                raise ConfigError(file, f"{prefix}.metering_pin_area_m2", pin_a,
                                  f"must have as many points as metering_pin_stroke_m ({len(pin_s)})")
            for j in range(1, len(pin_s)):
                if pin_s[j] <= pin_s[j - 1]:
                    raise ConfigError(file, f"{prefix}.metering_pin_stroke_m", pin_s, "must be strictly increasing")
        if self.oleo_model != "oleo_pneumatic":
            return
        if self.gas_pressure_Pa <= P_ATM_PA:
            raise ConfigError(file, f"{prefix}.gas_pressure_Pa", self.gas_pressure_Pa,
                              f"must exceed the atmospheric pressure {P_ATM_PA:g} Pa (an absolute pressure; "
                              "the strut would not extend)")
        if self.piston_area_m2 <= 0.0:
            raise ConfigError(file, f"{prefix}.piston_area_m2", self.piston_area_m2,
                              "must be > 0 m^2 for an oleo_pneumatic strut")
        swept = self.piston_area_m2 * self.stroke_m
        if self.gas_volume_m3 <= swept:
            raise ConfigError(file, f"{prefix}.gas_volume_m3", self.gas_volume_m3,
                              f"must exceed the swept volume piston_area_m2 x stroke = {swept:.6g} m^3 "
                              "(the gas would be compressed to nothing)")
        ah = self.hydraulic_area_eff_m2
        if pin_s is None and self.orifice_area_m2 <= 0.0:
            raise ConfigError(file, f"{prefix}.orifice_area_m2", self.orifice_area_m2,
                              "must be > 0 m^2 for an oleo_pneumatic strut without a metering pin")
        for name in ("orifice_area_m2", "orifice_area_rebound_m2"):
            a = getattr(self, name)
            if a >= ah:
                raise ConfigError(file, f"{prefix}.{name}", a,
                                  f"must be less than the hydraulic area {ah:g} m^2")
        if pin_a is not None and max(pin_a) >= ah:
            raise ConfigError(file, f"{prefix}.metering_pin_area_m2", pin_a,
                              f"must be less than the hydraulic area {ah:g} m^2")

    def strut_axes_b(self):
        """(x_S, y_S, z_S) unit vectors of the strut frame in body axes [2.10-2.11, 2.22], as new
        arrays."""
        lbs = _strut_frame(tuple(float(a).hex() for a in self.sdl_angles_deg)).copy()
        return lbs[:, 0], lbs[:, 1], lbs[:, 2]

    def sdl_down_b(self):
        return self.strut_axes_b()[2]


@functools.lru_cache(maxsize=256)
def _strut_frame(sdl_angles_hex: tuple[str, str, str]) -> np.ndarray:
    """The strut frame's rotation L_BS from its angles (given by their exact bits,
    ``float.hex``, so that -0.0 is not taken for 0.0), once per angles (a sweep and each
    Simulation ask for it many times); read-only, callers copy it."""
    from .physics.rotations import dcm_from_euler
    phi, theta, psi = (math.radians(float.fromhex(a)) for a in sdl_angles_hex)
    lbs = dcm_from_euler(phi, theta, psi)
    lbs.setflags(write=False)
    return lbs


@dataclass(frozen=True, kw_only=True)
class AircraftParams:
    name: str
    mass: MassParams
    gear: tuple[StrutParams, ...] = ()
    aero: AeroParams | None = None
    engine: EngineParams | None = None
    controls: ControlParams = ControlParams()
    ground: GroundParams = GroundParams()
    structure: StructureParams = StructureParams()
    description: str = ""
    source: str = ""

    @property
    def strut_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.gear)

    def strut(self, name: str) -> StrutParams:
        for s in self.gear:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def body_mass_kg(self) -> float:
        return self.mass.mass_kg - sum(s.wheel_mass_kg for s in self.gear)


_SECTIONS = {"mass": MassParams, "aero": AeroParams, "engine": EngineParams,
             "controls": ControlParams, "ground": GroundParams}
NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,31}$")   # strut and point names: CSV- and file-safe
_TOP_KEYS = {"name", "description", "mass", "aero", "engine", "controls", "ground", "structure", "gear"}


def aircraft_from_dict(data: dict, file: Any = None) -> AircraftParams:
    """Validate a parsed aircraft table and build the frozen ``AircraftParams``."""
    if not isinstance(data, dict):
        raise ConfigError(file, "", data, "an aircraft file must be a table")
    extra = sorted(set(data) - _TOP_KEYS)
    if extra:
        raise ConfigError(file, extra[0], data[extra[0]],
                          "unknown key (known: " + ", ".join(sorted(_TOP_KEYS)) + ")")
    name = data.get("name", Path(str(file)).stem if file else "aircraft")
    if not isinstance(name, str):
        raise ConfigError(file, "name", name, "must be a string")
    if "mass" not in data:
        raise ConfigError(file, "mass", None, "is missing (a [mass] table is required)")
    kw: dict[str, Any] = {}
    for key, cls in _SECTIONS.items():
        if key in data:
            kw[key] = from_dict(cls, data[key], file, key)
    kw["structure"] = _structure_from_dict(data.get("structure", {}), file)
    gear_tab = data.get("gear", {})
    if not isinstance(gear_tab, dict):
        raise ConfigError(file, "gear", gear_tab, "must be a table of [gear.<name>] tables")
    struts = []
    for sname, stab in gear_tab.items():
        if not isinstance(stab, dict):
            raise ConfigError(file, f"gear.{sname}", stab, "must be a table")
        if not NAME_RE.match(sname):
            raise ConfigError(file, f"gear.{sname}", sname, "a strut name is letters, digits and _ (at most 32), "
                              "starting with a letter: it names telemetry columns")
        struts.append(from_dict(StrutParams, {"name": sname, **stab}, file, f"gear.{sname}"))
    kw["gear"] = tuple(struts)
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ConfigError(file, "description", desc, "must be a string")
    ac = AircraftParams(name=name, description=desc, source=str(file or ""), **kw)
    if ac.gear and ac.body_mass_kg <= 0.0:
        raise ConfigError(file, "mass.mass_kg", ac.mass.mass_kg,
                          "must exceed the sum of the wheel masses")
    return ac


def _structure_from_dict(tab: Any, file: Any) -> StructureParams:
    if not isinstance(tab, dict):
        raise ConfigError(file, "structure", tab, "must be a table")
    return cached_build(_structure_from_dict, tab, lambda: _structure_checked(tab, file))


def _structure_checked(tab: dict, file: Any) -> StructureParams:
    pts = tab.get("points", {})
    if not isinstance(pts, dict):
        raise ConfigError(file, "structure.points", pts, "must be a table of name = [x, y, z]")
    rest = {k: v for k, v in tab.items() if k != "points"}
    base = from_dict(StructureParams, rest, file, "structure")
    points = []
    for pname, xyz in pts.items():
        if not NAME_RE.match(str(pname)):
            raise ConfigError(file, f"structure.points.{pname}", pname,
                              "a point name is letters, digits and _ (at most 32), starting with a letter")
        if (not isinstance(xyz, list) or len(xyz) != 3
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in xyz)):
            raise ConfigError(file, f"structure.points.{pname}", xyz, "must be [x, y, z] in metres, body axes")
        points.append((pname, tuple(float(c) for c in xyz)))
    return replace(base, points=tuple(points))


def aircraft_to_dict(ac: AircraftParams) -> dict:
    """The TOML table of an aircraft; ``aircraft_from_dict`` of it gives ``ac`` back exactly."""
    out: dict[str, Any] = {"name": ac.name}
    if ac.description:
        out["description"] = ac.description
    out["mass"] = to_dict(ac.mass)
    for key in ("aero", "engine"):
        obj = getattr(ac, key)
        if obj is not None:
            out[key] = to_dict(obj)
    out["controls"] = to_dict(ac.controls)
    out["ground"] = to_dict(ac.ground)
    st = to_dict(ac.structure)
    st.pop("points", None)
    st["points"] = {n: list(xyz) for n, xyz in ac.structure.points}
    out["structure"] = st
    gear = {}
    for s in ac.gear:
        d = to_dict(s)
        d.pop("name")
        gear[s.name] = d
    out["gear"] = gear
    return out


def resolve_aircraft_path(ref: str, base_dir: Path | None = None) -> Path:
    """A packaged aircraft's name (``assets/aircraft/<name>.toml``) or a path (relative to
    ``base_dir`` if given)."""
    cand = Path(ref)
    if cand.suffix == ".toml" or "/" in ref or "\\" in ref:
        if not cand.is_absolute() and base_dir is not None and (base_dir / cand).exists():
            return base_dir / cand
        return cand
    return aircraft_path(ref)


def load_aircraft_dict(ref: str, base_dir: Path | None = None) -> tuple[dict, Path]:
    path = resolve_aircraft_path(ref, base_dir)
    if not path.exists():
        known = aircraft_names()
        raise ConfigError(path, "aircraft", ref, "no such aircraft (known names: " + ", ".join(known) + ")")
    return read_toml(path), path


def load_aircraft(ref: str | Path, base_dir: Path | None = None) -> AircraftParams:
    data, path = load_aircraft_dict(str(ref), base_dir)
    return aircraft_from_dict(data, path)


def save_aircraft(ac: AircraftParams, path: str | Path, header: str = "") -> None:
    text = tomli_w.dumps(aircraft_to_dict(ac))
    if header:
        text = "".join(f"# {line}\n" for line in header.splitlines()) + text
    Path(path).write_text(text)


def field_specs(cls: type) -> list[tuple[str, Any]]:
    """(name, Spec) of each field of a parameter dataclass, for forms and documentation."""
    return [(f.name, f.metadata.get("spec")) for f in fields(cls) if f.init]
