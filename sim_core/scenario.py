"""Scenario files (docs/formats.md, "Scenario file"): load, override, validate.

``load_scenario(path, sets)`` reads the scenario TOML and the aircraft it names, applies the
scenario's own ``[set]`` table and then the command line's ``--set KEY=VALUE`` overrides (dotted
keys; ``aircraft.*`` keys go to the aircraft file's tables), and validates everything into a
frozen ``Scenario``. Errors are ``ConfigError``: one line naming the file, the field and the value.
A bare file name that is not a file in the working folder (``rest.toml`` or ``rest``) names a
packaged scenario (``sim_core.assets``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .assets import scenario_path
from .config import ConfigError, copy_tree, from_dict, param, parse_value, read_toml, set_dotted
from .failures import FailureSpec, Thresholds, parse_failures
from .params import AircraftParams, aircraft_from_dict, load_aircraft_dict
from .runway import DRY, RunwayCondition, parse_runway

CONDITIONS = ("runway", "short_approach", "long_approach")


@dataclass(frozen=True, kw_only=True)
class Environment:
    wind_speed_mps: float = param(0.0, unit="m/s", lo=0.0, hi=60.0)
    wind_from_deg: float = param(0.0, unit="deg", lo=-360.0, hi=360.0,
                                 help="where the wind blows from; the runway heading is 0 (north)")
    runway_elevation_m: float = param(380.0, unit="m", lo=-500.0, hi=5000.0)
    # the steady wind relative to the runway, instead of wind_speed_mps / wind_from_deg
    crosswind_mps: float | None = param(None, unit="m/s", lo=-60.0, hi=60.0,
                                        help="steady wind across the runway, positive from the right (east)")
    headwind_mps: float | None = param(None, unit="m/s", lo=-60.0, hi=60.0,
                                       help="steady wind along the runway, positive against the landing direction")
    # turbulence (Dryden, MIL-HDBK-1797 low-altitude forms; docs/runway.md, "Wind")
    turbulence_wind_6m_mps: float = param(0.0, unit="m/s", lo=0.0, hi=40.0,
                                          help="wind speed at 6 m (20 ft) setting the turbulence intensity, 0 = off")
    turbulence_sigma_mps: float = param(0.0, unit="m/s", lo=0.0, hi=10.0,
                                        help="vertical turbulence intensity sigma_w, instead of turbulence_wind_6m_mps")
    turbulence_seed: int = param(0, lo=0, hi=2 ** 63 - 1, help="the turbulence's random seed (replay is exact)")
    # a discrete (1 - cos) gust
    gust_mps: float = param(0.0, unit="m/s", lo=0.0, hi=40.0, help="peak of a (1 - cos) gust, 0 = none")
    gust_start_s: float = param(0.0, unit="s", lo=0.0, hi=86400.0)
    gust_duration_s: float = param(3.0, unit="s", lo=0.1, hi=600.0, help="rise and fall of the gust")
    gust_from_deg: float | None = param(None, unit="deg", lo=-360.0, hi=360.0,
                                        help="where the gust blows from; None: the steady wind's direction")

    def _validate(self, file: Any, prefix: str) -> None:
        p = f"{prefix}." if prefix else ""
        if self.crosswind_mps is not None or self.headwind_mps is not None:
            key = "crosswind_mps" if self.crosswind_mps is not None else "headwind_mps"
            if self.wind_speed_mps != 0.0 or self.wind_from_deg != 0.0:
                raise ConfigError(file, f"{p}{key}", getattr(self, key),
                                  "give either crosswind_mps / headwind_mps or wind_speed_mps / wind_from_deg, not both")
            cross, head = self.crosswind_mps or 0.0, self.headwind_mps or 0.0
            speed = math.hypot(cross, head)
            if speed > 60.0:
                raise ConfigError(file, f"{p}{key}", getattr(self, key), "the steady wind must be <= 60 m/s")
            # the same wind as speed and direction (what the trim and the kernel use)
            object.__setattr__(self, "wind_speed_mps", speed)
            object.__setattr__(self, "wind_from_deg", math.degrees(math.atan2(cross, head)) if speed > 0.0 else 0.0)
        if self.turbulence_wind_6m_mps > 0.0 and self.turbulence_sigma_mps > 0.0:
            raise ConfigError(file, f"{p}turbulence_sigma_mps", self.turbulence_sigma_mps,
                              "give either turbulence_wind_6m_mps or turbulence_sigma_mps, not both")

    @property
    def turbulent(self) -> bool:
        return self.turbulence_wind_6m_mps > 0.0 or self.turbulence_sigma_mps > 0.0

    @property
    def gusty(self) -> bool:
        return self.gust_mps > 0.0

    @property
    def unsteady(self) -> bool:
        """Turbulence or a gust: the wind changes during the run (sim_core/wind.py)."""
        return self.turbulent or self.gusty


@dataclass(frozen=True, kw_only=True)
class InitialCondition:
    wheel_height_m: float | None = param(None, unit="m", lo=0.0,
                                         help="lowest tire above the runway; 0 = just touching")
    euler_deg: tuple[float, float, float] | None = param(None, unit="deg", help="roll, pitch, heading")
    forward_speed_mps: float | None = param(None, unit="m/s", lo=-100.0, hi=400.0)
    sink_rate_mps: float | None = param(None, unit="m/s", lo=-50.0, hi=50.0)
    body_rates_degps: tuple[float, float, float] | None = param(None, unit="deg/s", lo=-1000.0, hi=1000.0)
    altitude_m: float | None = param(None, unit="m", lo=0.0, hi=30000.0,
                                     help="CG height above the runway, instead of wheel_height_m")
    x_m: float | None = param(None, unit="m", help="CG position along the runway from the threshold")
    y_m: float | None = param(None, unit="m", help="CG offset east of the centerline")

    def _validate(self, file: Any, prefix: str) -> None:
        if self.altitude_m is not None and self.wheel_height_m is not None:
            raise ConfigError(file, f"{prefix}.altitude_m", self.altitude_m,
                              "give either altitude_m or wheel_height_m, not both")
        if self.euler_deg is not None and not -90.0 < self.euler_deg[1] < 90.0:
            raise ConfigError(file, f"{prefix}.euler_deg[1]", self.euler_deg[1], "pitch must be within +-90 deg")


@dataclass(frozen=True, kw_only=True)
class Controls:
    throttle: float = param(0.0, lo=0.0, hi=1.0)
    brake_left: float = param(0.0, lo=0.0, hi=1.0)
    brake_right: float = param(0.0, lo=0.0, hi=1.0)
    steering: float = param(0.0, lo=-1.0, hi=1.0)
    elevator: float = param(0.0, lo=-1.0, hi=1.0)
    aileron: float = param(0.0, lo=-1.0, hi=1.0)
    rudder: float = param(0.0, lo=-1.0, hi=1.0)
    gear_down: bool = param(True)
    flaps: str = param("landing", choices=("up", "takeoff", "landing"))
    autopilot: bool = param(False)


CONTROL_NAMES = tuple(f.name for f in fields(Controls))


@dataclass(frozen=True, kw_only=True)
class AutopilotSettings:
    touchdown_sink_mps: float = param(0.6, unit="m/s", lo=0.05, hi=5.0)
    autobrake: bool = param(True)
    handover_height_m: float | None = param(None, unit="m", lo=1.0, hi=3000.0,
                                            help="the autopilot flies down to this wheel height, then the trainee")


@dataclass(frozen=True, kw_only=True)
class GradingCriteria:
    """The ``[grading]`` table: the lesson's limits for the graded landing report (sim_core/report.py;
    the defaults and their sources: docs/debrief.md). ``None``: derived from the run (see there)."""
    sink_rate_max_mps: float = param(1.83, unit="m/s", lo=0.05, hi=10.0,
                                     help="touchdown sink rate limit (6 ft/s, 14 CFR 25.473 at take-off weight)")
    touchdown_zone_before_aim_m: float = param((1020.0 + 75.0) * 0.3048, unit="m", lo=0.0, hi=5000.0,
                                               help="touchdown zone starts this far before the aiming point")
    touchdown_zone_after_aim_m: float = param(3000.0 * 0.3048 - (1020.0 + 75.0) * 0.3048, unit="m", lo=0.0,
                                              hi=5000.0, help="and ends this far past it (3000 ft from the threshold)")
    centerline_touchdown_max_m: float = param(27.0 * 0.3048, unit="m", lo=0.0, hi=500.0)
    centerline_rollout_max_m: float | None = param(None, unit="m", lo=0.0, hi=500.0,
                                                   help="None: half the runway width - 4.5 m - half the main-gear track")
    strut_load_max_N: float | None = param(None, unit="N", lo=0.0, lo_open=True,
                                           help="None: the scenario's strut_sever_N, else 39.5 kN")
    tire_load_max_N: float | None = param(None, unit="N", lo=0.0, lo_open=True,
                                          help="None: the scenario's tire_burst_N, else 60 kN")
    min_remaining_runway_m: float = param(0.0, unit="m", lo=0.0, hi=100000.0)
    max_stopping_distance_m: float | None = param(None, unit="m", lo=0.0, lo_open=True)
    stopped_speed_mps: float = param(0.5, unit="m/s", lo=0.0, lo_open=True, hi=10.0)
    reaction_max_s: float = param(2.0, unit="s", lo=0.0, lo_open=True, hi=600.0)
    idle_throttle: float = param(0.05, lo=0.0, hi=1.0, help="a throttle at or below this is idle")
    settle_s: float = param(1.0, unit="s", lo=0.0, hi=60.0,
                            help="a run that starts on the runway: loads while it settles onto the gear are not graded")


@dataclass(frozen=True)
class ScheduleEntry:
    t_s: float
    changes: tuple[tuple[str, Any], ...]


@dataclass(frozen=True, kw_only=True)
class Scenario:
    aircraft: AircraftParams
    aircraft_ref: str = "bizjet"
    condition: str = "runway"
    duration_s: float = 15.0
    dt_s: float = 0.001
    record_hz: float = 100.0
    environment: Environment = Environment()
    initial: InitialCondition | None = None
    controls: Controls = Controls()
    schedule: tuple[ScheduleEntry, ...] = ()
    autopilot: AutopilotSettings = AutopilotSettings()
    failures: tuple[FailureSpec, ...] = ()
    thresholds: Thresholds = Thresholds()
    grading: GradingCriteria = GradingCriteria()
    runway: RunwayCondition = DRY
    source: str = ""
    raw: dict = field(default_factory=dict, compare=False, repr=False)
    aircraft_raw: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def steps(self) -> int:
        return int(round(self.duration_s / self.dt_s))

    @property
    def record_every(self) -> int:
        return max(1, int(round(1.0 / (self.record_hz * self.dt_s))))


_TOP = {"aircraft", "condition", "duration_s", "dt_s", "record_hz", "environment", "initial",
        "controls", "autopilot", "failures", "thresholds", "set", "description", "grading", "runway"}
_SCALARS = {"duration_s": param(unit="s", lo=0.0, lo_open=True, hi=86400.0),
            "dt_s": param(unit="s", lo=1e-5, hi=0.02),
            "record_hz": param(unit="Hz", lo=0.0, lo_open=True, hi=10000.0)}


def apply_sets(scen_raw: dict, sets: list[tuple[str, Any]], file: Any) -> tuple[dict, list[tuple[str, Any]]]:
    """Apply ``(dotted key, value)`` overrides to the scenario dict; return the ones for the
    aircraft (``aircraft.X`` keys, with the prefix stripped)."""
    aircraft_sets = []
    for key, value in sets:
        if key.startswith("aircraft."):
            aircraft_sets.append((key[len("aircraft."):], value))
        else:
            top = key.split(".")[0]
            if top not in _TOP:
                raise ConfigError(file, key, value, "unknown scenario key (known: " + ", ".join(sorted(_TOP)) + ")")
            set_dotted(scen_raw, key, value, file)
    return scen_raw, aircraft_sets


def parse_set_args(items: list[str]) -> list[tuple[str, Any]]:
    out = []
    for item in items or []:
        if "=" not in item:
            raise ConfigError("--set", item, item, "must be KEY=VALUE")
        key, text = item.split("=", 1)
        out.append((key.strip(), parse_value(text.strip())))
    return out


def resolve_scenario_path(path: str | Path) -> Path:
    """``path`` itself, or, for a bare name that is no file here, the packaged scenario of that
    name (``rest.toml`` or ``rest``) if there is one."""
    p = Path(path)
    if not p.exists() and len(p.parts) == 1 and "\\" not in p.name and p.name not in (".", ".."):
        packaged = scenario_path(p.name)
        if packaged.is_file():
            return packaged
    return p


def load_scenario(path: str | Path, sets: list[tuple[str, Any]] | None = None) -> Scenario:
    p = resolve_scenario_path(path)
    raw = read_toml(p)
    return scenario_from_dict(raw, p, sets or [])


def scenario_from_dict(raw: dict, file: Any = None, sets: list[tuple[str, Any]] | None = None,
                       aircraft_dict: dict | None = None, aircraft_files: dict | None = None) -> Scenario:
    """A scenario from its table. ``aircraft_dict``: the aircraft's own table, in memory (the
    designer's form, or a running scenario's resolved aircraft), instead of the file that
    ``raw["aircraft"]`` names; ``aircraft.*`` overrides still apply to it. ``aircraft_files``: a
    dict that calls loading many scenarios from one file share (a sweep's variants), in which
    each aircraft file is read once and its table kept; every call gets a copy."""
    raw = copy_tree(raw)
    file_sets = raw.pop("set", {})
    if not isinstance(file_sets, dict):
        raise ConfigError(file, "set", file_sets, "must be a table of \"dotted.key\" = value")
    all_sets = list(file_sets.items()) + list(sets or [])
    raw, aircraft_sets = apply_sets(raw, all_sets, file)
    extra = sorted(set(raw) - _TOP)
    if extra:
        raise ConfigError(file, extra[0], raw[extra[0]], "unknown key (known: " + ", ".join(sorted(_TOP)) + ")")

    ref = raw.get("aircraft", "bizjet")
    if not isinstance(ref, str):
        raise ConfigError(file, "aircraft", ref, "must be an aircraft name or a file path")
    base_dir = Path(str(file)).parent if file else None
    if aircraft_dict is not None:
        ac_raw, ac_path = copy_tree(aircraft_dict), ref
    elif aircraft_files is not None:
        key = (ref, base_dir)
        if key not in aircraft_files:
            aircraft_files[key] = load_aircraft_dict(ref, base_dir)
        table, ac_path = aircraft_files[key]
        ac_raw = copy_tree(table)
    else:
        ac_raw, ac_path = load_aircraft_dict(ref, base_dir)
    for key, value in aircraft_sets:
        set_dotted(ac_raw, key, value, ac_path)
    aircraft = aircraft_from_dict(ac_raw, ac_path)

    condition = raw.get("condition", "runway")
    if condition not in CONDITIONS:
        raise ConfigError(file, "condition", condition, "must be one of " + " | ".join(CONDITIONS))
    kw: dict[str, Any] = {}
    from .config import convert, spec_of
    for name, fdef in _SCALARS.items():
        if name in raw:
            kw[name] = convert(raw[name], float, name, spec_of(fdef), file)
    kw["environment"] = from_dict(Environment, raw.get("environment", {}), file, "environment")
    if "initial" in raw:
        kw["initial"] = from_dict(InitialCondition, raw["initial"], file, "initial")
    ctl = raw.get("controls", {})
    if not isinstance(ctl, dict):
        raise ConfigError(file, "controls", ctl, "must be a table")
    ctl = dict(ctl)
    schedule_raw = ctl.pop("schedule", [])
    kw["controls"] = from_dict(Controls, ctl, file, "controls")
    kw["schedule"] = _parse_schedule(schedule_raw, file)
    kw["autopilot"] = from_dict(AutopilotSettings, raw.get("autopilot", {}), file, "autopilot")
    kw["failures"] = parse_failures(raw.get("failures"), aircraft, file)
    kw["thresholds"] = from_dict(Thresholds, raw.get("thresholds", {}), file, "thresholds")
    kw["grading"] = from_dict(GradingCriteria, raw.get("grading", {}), file, "grading")
    kw["runway"] = parse_runway(raw.get("runway"), file)
    scen = Scenario(aircraft=aircraft, aircraft_ref=ref, condition=condition, source=str(file or ""),
                    raw=raw, aircraft_raw=ac_raw, **kw)
    _check_numerics(scen, file)
    return scen


def _parse_schedule(items: Any, file: Any) -> tuple[ScheduleEntry, ...]:
    if not isinstance(items, list):
        raise ConfigError(file, "controls.schedule", items, "must be an array of [[controls.schedule]] tables")
    out = []
    for i, item in enumerate(items):
        where = f"controls.schedule[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(file, where, item, "must be a table")
        if "t_s" not in item:
            raise ConfigError(file, f"{where}.t_s", None, "is missing")
        t = item["t_s"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
            raise ConfigError(file, f"{where}.t_s", t, "must be a time >= 0 s")
        changes = {k: v for k, v in item.items() if k != "t_s"}
        if not changes:
            raise ConfigError(file, where, item, "changes nothing (give at least one control)")
        for k in changes:
            if k not in CONTROL_NAMES:
                raise ConfigError(file, f"{where}.{k}", changes[k],
                                  "unknown control (known: " + ", ".join(CONTROL_NAMES) + ")")
        checked = from_dict(Controls, changes, file, where)
        out.append(ScheduleEntry(float(t), tuple((k, getattr(checked, k)) for k in changes)))
    return tuple(sorted(out, key=lambda e: e.t_s))


# RK4's real-axis stability limit is |lambda dt| < 2.785; keep a margin.
_RK4_LIMIT = 2.6
_DEGRADE_MAX = 3.0


def _check_numerics(scen: Scenario, file: Any) -> None:
    """Refuse a time step at which a wheel's own modes would make RK4 unstable, counting the
    3x degradations a failure may apply (docs/model.md, "Integration")."""
    dt = scen.dt_s
    if scen.record_hz * dt > 1.0 + 1e-9:
        raise ConfigError(file, "record_hz", scen.record_hz,
                          f"cannot exceed the physics rate 1/dt_s = {1.0 / dt:g} Hz")
    if scen.record_hz * scen.duration_s < 1.0 and scen.record_hz < 1.0:
        raise ConfigError(file, "record_hz", scen.record_hz, "records less than one row in the whole run")
    for sp in scen.aircraft.gear:
        m2 = sp.wheel_mass_kg
        damp = _DEGRADE_MAX * sp.c_oleo_N_s_per_m / m2 * dt
        stiff = math.sqrt((_DEGRADE_MAX * sp.k_oleo_N_per_m + sp.k_tire_N_per_m + sp.k_rim_N_per_m) / m2) * dt
        if damp > _RK4_LIMIT or stiff > _RK4_LIMIT:
            worst = max(damp, stiff)
            raise ConfigError(file, "dt_s", dt,
                              f"too large for strut {sp.name!r}: its wheel modes need dt_s <= "
                              f"{dt * _RK4_LIMIT / worst:.2e} s for RK4 (heavier wheel or softer oleo/tire needed otherwise)")
