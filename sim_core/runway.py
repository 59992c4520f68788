"""Runway surface condition: per runway third, a runway condition code or a contaminant, and the
tire-runway friction it gives (docs/runway.md, which cites the values).

The scenario's ``[runway]`` table (``parse_runway``) gives, for the three thirds of the runway in
the landing direction (touchdown, midpoint, rollout), one of

- ``condition_codes = [6, 6, 6]``: the runway condition codes pilots are given (6 dry, 5 good,
  4 good to medium, 3 medium, 2 medium to poor, 1 poor, 0 nil), whole numbers;
- ``code = 6``: one code for the whole runway, a number in [0, 6] (a fractional code interpolates
  the friction between its two neighbours, so that a sweep can scale it);
- ``contaminant = "wet"`` (or a list of three): dry | wet | water | slush | compacted_snow | ice |
  wet_ice, with ``depth_mm`` (a number or a list of three) for water and slush.

Each third becomes a ``Surface``: a friction ratio (the fraction of a tire's dry ``mu_kinetic``
left, braking and cornering alike), or the wet-runway curve of 14 CFR 25.109(c) scaled by a
multiplier (speed and tire pressure dependent), and whether it is flooded (standing water or
slush deeper than 3 mm: hydroplaning above the tire's hydroplaning speed). ``pack_runway``
writes them into the kernel's body row, ``pack_tire`` a strut's wet-runway cubic and its
hydroplaning speed into its strut row. A plain dry runway sets ``B_RWY_ON`` to 0: the kernel
then reads nothing else and its arithmetic is unchanged.
"""
from __future__ import annotations

import math
from functools import cached_property
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .config import ConfigError
from .physics import layout as ix

# --- the friction values (docs/runway.md, "Friction values": sources there) ---------------------
CODE_NAMES = {6: "dry", 5: "good", 4: "good to medium", 3: "medium", 2: "medium to poor", 1: "poor", 0: "nil"}
# airplane braking coefficient by runway condition code (FAA AC 25-32, approximate); 6 (dry): the
# aircraft's own dry friction
CODE_MU_B = {5: 0.20, 4: 0.16, 3: 0.12, 2: 0.10, 1: 0.08, 0: 0.04}
# the dry airplane braking coefficient the values above are ratios of (approximate)
MU_B_DRY_REF = 0.40
ANTISKID_EFFICIENCY = 0.80      # 14 CFR 25.109(c)(2), fully modulating anti-skid
FLOOD_DEPTH_MM = 3.0            # standing water / slush deeper than this: hydroplaning possible
HYDROPLANING_RATIO = 0.05       # friction left while hydroplaning (braking coefficient ~0.02)
CONTAM_WET_MULT = 0.5           # water and slush: half the wet-runway braking coefficient
HYD_DYNAMIC_KT_PER_SQRT_PSI = 9.0   # Horne, NASA TN D-2056: V_p = 9 sqrt(p) kt, p in psi
HYD_SPINUP_KT_PER_SQRT_PSI = 7.7    # a tire that does not spin up at touchdown: 7.7 sqrt(p) kt
KT_MPS = 1852.0 / 3600.0
PSI_PA = 6894.757293168
# 14 CFR 25.109(c)(1): maximum tire-to-ground wet-runway braking coefficient, a cubic in
# x = V / 100 kt, per tire pressure [psi]: (c0, c1, c2, c3) for c0 + c1 x + c2 x^2 + c3 x^3
WET_CURVES = {50.0: (0.883, -0.851, 0.306, -0.0350),
              100.0: (0.804, -0.805, 0.320, -0.0437),
              200.0: (0.692, -0.658, 0.252, -0.0331),
              300.0: (0.614, -0.611, 0.263, -0.0401)}
CONTAMINANTS = ("dry", "wet", "water", "slush", "compacted_snow", "ice", "wet_ice")
# contaminant: (the runway condition code it is reported as (FAA RCAM), constant friction ratio
# or None for the wet-runway curve)
_CONTAMINANT = {"dry": (6, 1.0), "wet": (5, None), "water": (2, None), "slush": (2, None),
                "compacted_snow": (3, 0.20 / MU_B_DRY_REF), "ice": (1, 0.05 / MU_B_DRY_REF),
                "wet_ice": (0, 0.02 / MU_B_DRY_REF)}
THIRDS = ("touchdown", "midpoint", "rollout")
MAX_DEPTH_MM = 100.0


def code_ratio(code: float) -> float:
    """The friction ratio of a runway condition code (fractional codes interpolate)."""
    lo = int(math.floor(code))
    hi = min(6, lo + 1)

    def r(c: int) -> float:
        return 1.0 if c == 6 else CODE_MU_B[c] / MU_B_DRY_REF
    if lo >= 6:
        return 1.0
    w = code - lo
    return (1.0 - w) * r(lo) + w * r(hi)


def wet_curve(p_Pa: float) -> tuple[float, float, float, float]:
    """14 CFR 25.109(c)(1)'s cubic at tire pressure ``p_Pa`` (linear between the listed
    pressures, the end curves beyond)."""
    psi = p_Pa / PSI_PA
    ps = sorted(WET_CURVES)
    if psi <= ps[0]:
        return WET_CURVES[ps[0]]
    if psi >= ps[-1]:
        return WET_CURVES[ps[-1]]
    for a, b in zip(ps, ps[1:]):
        if psi <= b:
            w = (psi - a) / (b - a)
            return tuple((1.0 - w) * ca + w * cb for ca, cb in zip(WET_CURVES[a], WET_CURVES[b]))  # type: ignore
    raise AssertionError


def wet_mu_b(p_Pa: float, speed_mps: float) -> float:
    """The wet-runway airplane braking coefficient: the maximum tire-to-ground coefficient times
    the anti-skid efficiency (14 CFR 25.109(c))."""
    c0, c1, c2, c3 = wet_curve(p_Pa)
    x = min(max(speed_mps, 0.0) / (100.0 * KT_MPS), 2.0)
    return ANTISKID_EFFICIENCY * (c0 + x * (c1 + x * (c2 + x * c3)))


def hydroplaning_speed_mps(p_Pa: float, spin_up: bool = False) -> float:
    """Horne's hydroplaning speed: 9 sqrt(p) kt for a rolling tire, 7.7 sqrt(p) kt for one that
    is not rotating at touchdown (p in psi)."""
    k = HYD_SPINUP_KT_PER_SQRT_PSI if spin_up else HYD_DYNAMIC_KT_PER_SQRT_PSI
    return k * math.sqrt(p_Pa / PSI_PA) * KT_MPS


@dataclass(frozen=True)
class Surface:
    """One runway third: what it is reported as and the friction it gives."""
    code: float                       # runway condition code (RCAM), 0..6
    contaminant: str | None = None    # None: given as a code
    depth_mm: float = 0.0
    ratio: float = 1.0                # constant friction ratio (when wet_mult is 0)
    wet_mult: float = 0.0             # > 0: the wet-runway curve times this
    flooded: bool = False             # hydroplaning possible

    @property
    def label(self) -> str:
        if self.contaminant is None:
            c = self.code
            name = CODE_NAMES.get(int(c)) if float(c).is_integer() else None
            return name or f"code {c:g}"
        if self.contaminant in ("water", "slush"):
            return f"{self.contaminant} {self.depth_mm:g} mm"
        return self.contaminant.replace("_", " ")

    def friction_ratio(self, speed_mps: float, p_Pa: float, v_hyd_mps: float | None = None) -> float:
        """The same ratio as the kernel's ``runway_ratio`` (for reports and tests)."""
        if self.flooded and speed_mps > (hydroplaning_speed_mps(p_Pa) if v_hyd_mps is None else v_hyd_mps):
            return HYDROPLANING_RATIO
        if self.wet_mult > 0.0:
            return min(1.0, max(HYDROPLANING_RATIO, self.wet_mult * wet_mu_b(p_Pa, speed_mps) / MU_B_DRY_REF))
        return self.ratio

    def to_view(self) -> dict:
        d: dict[str, Any] = {"code": self.code, "label": self.label}
        if self.contaminant is not None:
            d["contaminant"] = self.contaminant
        if self.depth_mm:
            d["depth_mm"] = self.depth_mm
        d["friction_ratio"] = self.ratio if self.wet_mult == 0.0 else None
        d["flooded"] = self.flooded
        return d


def _surface_of_code(code: float) -> Surface:
    return Surface(code=float(code), ratio=code_ratio(code))


def _surface_of_contaminant(name: str, depth_mm: float) -> Surface:
    code, ratio = _CONTAMINANT[name]
    if name == "water" and depth_mm <= FLOOD_DEPTH_MM:
        code = 5   # a thin film: a wet runway
    if ratio is None:
        mult = CONTAM_WET_MULT if name == "slush" or (name == "water" and depth_mm > FLOOD_DEPTH_MM) else 1.0
        return Surface(code=float(code), contaminant=name, depth_mm=depth_mm, ratio=0.0, wet_mult=mult,
                       flooded=name in ("water", "slush") and depth_mm > FLOOD_DEPTH_MM)
    return Surface(code=float(code), contaminant=name, depth_mm=depth_mm, ratio=ratio)


@dataclass(frozen=True)
class RunwayCondition:
    """The ``[runway]`` table, validated: exactly one of the three forms (or none: dry)."""
    condition_codes: tuple[int, int, int] | None = None
    code: float | None = None
    contaminant: tuple[str, str, str] | None = None
    depth_mm: tuple[float, float, float] | None = None

    @cached_property   # the fields are frozen; a third is asked for at every contact event
    def thirds(self) -> tuple[Surface, Surface, Surface]:
        if self.condition_codes is not None:
            return tuple(_surface_of_code(c) for c in self.condition_codes)  # type: ignore
        if self.code is not None:
            return (_surface_of_code(self.code),) * 3  # type: ignore
        if self.contaminant is not None:
            d = self.depth_mm or (0.0, 0.0, 0.0)
            return tuple(_surface_of_contaminant(c, x) for c, x in zip(self.contaminant, d))  # type: ignore
        return (Surface(code=6.0),) * 3  # type: ignore

    @property
    def is_dry(self) -> bool:
        return all(s.ratio == 1.0 and s.wet_mult == 0.0 and not s.flooded for s in self.thirds)

    @property
    def flooded(self) -> bool:
        return any(s.flooded for s in self.thirds)

    def flooded_at(self, x_m: float) -> bool:
        """Whether the third at ``x_m`` along the runway (from the threshold, as the kernel's
        ``runway_ratio`` picks it) has standing water or slush deeper than 3 mm."""
        x1, x2 = runway_thirds_m()
        return self.thirds[0 if x_m < x1 else (1 if x_m < x2 else 2)].flooded

    @property
    def codes(self) -> tuple[float, float, float]:
        return tuple(s.code for s in self.thirds)  # type: ignore

    def describe(self) -> str:
        """One line: "6/6/6 (dry)", "5/3/3 (wet / medium / medium)"..."""
        th = self.thirds
        codes = "/".join(f"{s.code:g}" for s in th)
        labels = [s.label for s in th]
        if len(set(labels)) == 1:
            return f"{codes} ({labels[0]})"
        return f"{codes} (" + " / ".join(labels) + ")"

    def to_dict(self) -> dict:
        """The ``[runway]`` table (a scenario's, or a ``SetRunway`` command's fields)."""
        if self.condition_codes is not None:
            return {"condition_codes": list(self.condition_codes)}
        if self.code is not None:
            return {"code": self.code}
        if self.contaminant is not None:
            c = self.contaminant
            d: dict[str, Any] = {"contaminant": c[0] if len(set(c)) == 1 else list(c)}
            if self.depth_mm is not None and any(self.depth_mm):
                dm = self.depth_mm
                d["depth_mm"] = dm[0] if len(set(dm)) == 1 else list(dm)
            return d
        return {}

    def to_view(self) -> dict:
        """What a view shows: the line, and per third its code, label and friction."""
        return {"text": self.describe(), "thirds": [dict(third=n, **s.to_view()) for n, s in zip(THIRDS, self.thirds)]}


DRY = RunwayCondition()
RUNWAY_KEYS = ("condition_codes", "code", "contaminant", "depth_mm")


def _three(value: Any, name: str, file: Any) -> list:
    if isinstance(value, (list, tuple)):
        if len(value) != 3:
            raise ConfigError(file, name, value, "must be one value or a list of 3 (touchdown, midpoint, rollout)")
        return list(value)
    return [value] * 3


def parse_runway(table: Any, file: Any = None, prefix: str = "runway") -> RunwayCondition:
    """The ``[runway]`` table as a ``RunwayCondition`` (``ConfigError``: one line naming the field
    and the value)."""
    if table is None:
        return DRY
    if not isinstance(table, Mapping):
        raise ConfigError(file, prefix, table, "must be a table")
    extra = sorted(set(table) - set(RUNWAY_KEYS))
    if extra:
        raise ConfigError(file, f"{prefix}.{extra[0]}", table[extra[0]],
                          "unknown key (known: " + ", ".join(RUNWAY_KEYS) + ")")
    given = [k for k in ("condition_codes", "code", "contaminant") if k in table]
    if len(given) > 1:
        raise ConfigError(file, f"{prefix}.{given[1]}", table[given[1]],
                          f"give one of condition_codes, code or contaminant, not {given[0]} and {given[1]}")
    if "depth_mm" in table and "contaminant" not in table:
        raise ConfigError(file, f"{prefix}.depth_mm", table["depth_mm"], "goes with a contaminant (water or slush)")
    if "condition_codes" in table:
        v = table["condition_codes"]
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            raise ConfigError(file, f"{prefix}.condition_codes", v,
                              "must be a list of 3 runway condition codes (touchdown, midpoint, rollout)")
        for i, c in enumerate(v):
            if isinstance(c, float) and c.is_integer():
                c = int(c)
            if isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= 6:
                raise ConfigError(file, f"{prefix}.condition_codes[{i}]", v[i],
                                  "must be a runway condition code 0..6 (6 dry, 5 good, 4 good to medium, "
                                  "3 medium, 2 medium to poor, 1 poor, 0 nil)")
        return RunwayCondition(condition_codes=tuple(int(c) for c in v))  # type: ignore
    if "code" in table:
        c = table["code"]
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) or not 0.0 <= c <= 6.0:
            raise ConfigError(file, f"{prefix}.code", c, "must be a runway condition code in [0, 6]")
        return RunwayCondition(code=float(c))
    if "contaminant" in table:
        names = _three(table["contaminant"], f"{prefix}.contaminant", file)
        for i, n in enumerate(names):
            if not isinstance(n, str) or n not in CONTAMINANTS:
                where = f"{prefix}.contaminant" + (f"[{i}]" if isinstance(table["contaminant"], list) else "")
                raise ConfigError(file, where, n, "must be one of " + " | ".join(CONTAMINANTS))
        depths_raw = _three(table.get("depth_mm", 0.0), f"{prefix}.depth_mm", file)
        depths = []
        for i, (n, d) in enumerate(zip(names, depths_raw)):
            where = f"{prefix}.depth_mm" + (f"[{i}]" if isinstance(table.get("depth_mm"), list) else "")
            if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d):
                raise ConfigError(file, where, d, "must be a number [mm]")
            if d < 0.0 or d > MAX_DEPTH_MM:
                raise ConfigError(file, where, d, f"must be in [0, {MAX_DEPTH_MM:g}] mm")
            if n in ("water", "slush") and d <= 0.0:
                raise ConfigError(file, where, d, f"{n} needs its depth, > 0 mm")
            if n not in ("water", "slush") and d != 0.0:
                raise ConfigError(file, where, d, f"a depth goes with water or slush, not {n}")
            depths.append(float(d))
        return RunwayCondition(contaminant=tuple(names), depth_mm=tuple(depths) if any(depths) else None)  # type: ignore
    return DRY


def runway_thirds_m() -> tuple[float, float]:
    from .conditions import RUNWAY_LENGTH_M
    return RUNWAY_LENGTH_M / 3.0, 2.0 * RUNWAY_LENGTH_M / 3.0


def pack_runway(B: np.ndarray, cond: RunwayCondition) -> None:
    """The runway condition's entries of a body row (``B_RWY_*``), in place."""
    x1, x2 = runway_thirds_m()
    B[ix.B_RWY_X1] = x1
    B[ix.B_RWY_X2] = x2
    B[ix.B_RWY_HYD_RATIO] = HYDROPLANING_RATIO
    for j, s in enumerate(cond.thirds):
        B[ix.B_RWY_RATIO + j] = s.ratio
        B[ix.B_RWY_WET + j] = s.wet_mult
        B[ix.B_RWY_FLOOD + j] = 1.0 if s.flooded else 0.0
    B[ix.B_RWY_ON] = 0.0 if cond.is_dry else 1.0


def pack_tire(row: np.ndarray, tire_pressure_Pa: float) -> None:
    """A strut row's wet-runway cubic (as a friction ratio: anti-skid efficiency and the dry
    reference folded in) and its (rolling tire's) hydroplaning speed, in place."""
    c = wet_curve(tire_pressure_Pa)
    scale = ANTISKID_EFFICIENCY / MU_B_DRY_REF
    row[ix.SP_WET_C0:ix.SP_WET_C3 + 1] = [scale * v for v in c]
    row[ix.SP_V_HYD] = hydroplaning_speed_mps(tire_pressure_Pa)
