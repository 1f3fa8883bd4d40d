"""The rig's configuration: one TOML file (``rig.toml``), validated into typed sections.

Every key is optional (the defaults are the default simulated rig), unknown keys are errors, and a
bad value is reported as ``KEY.PATH: what is wrong`` naming the allowed values. ``rig config
example`` prints a commented template with every key; ``rig config check FILE`` validates one.

Size (over 600 lines): the schema of every section of rig.toml with its validators: a section's
class is the one place its keys are defined.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import stat
import statistics
import tomllib
from datetime import date
from pathlib import Path
from typing import Annotated, ClassVar, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializeAsAny,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from goniorig.drivers.dxl_units import acceleration_units, reach_deg, velocity_units
from goniorig.errors import UsageError
from goniorig.records import RunRow, Sample
from goniorig.registry import PHOTOMETER, STRATEGIES, drivers_for, section_class, strategy_names
from goniorig.tomlpos import line_of

_GRID = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*[xX×]\s*(\d+(?:\.\d+)?)\s*$")


class _Section(BaseModel):
    """Every section: unknown keys are errors, and every number is finite (no key here means infinity)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_numbers(cls, data):
        """``true`` is not a number: pydantic would take it as 1 for a number key."""
        if isinstance(data, dict):
            for name, value in data.items():
                f = cls.model_fields.get(name)
                if isinstance(value, bool) and f is not None and f.annotation is not bool:
                    raise _FieldError(name, f"must be a number, not {str(value).lower()}")
                for x in value if isinstance(value, list | tuple) else (value,):
                    if isinstance(x, float) and x != 0 and abs(x) < SMALLEST_NUMBER:
                        raise _FieldError(
                            name, f"{x:g} is below {SMALLEST_NUMBER:g}: a subnormal number, not a measurable value"
                        )
        return data


#: the smallest magnitude a non-zero number of the config may have (subnormal floats are refused)
SMALLEST_NUMBER = 1e-300


#: the photometric distance's physical bounds (m): a meter nearer than 5 cm is inside most luminaires
DISTANCE_BOUNDS_M = (0.05, 100.0)


class ArmConfig(_Section):
    distance_m: Annotated[float, Field(ge=DISTANCE_BOUNDS_M[0], le=DISTANCE_BOUNDS_M[1])] = 1.0
    c0_reference: str = "C0 along the luminaire's length, towards its mains lead"
    centre_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # far field: the distance must be at least this multiple of the largest luminous dimension
    # (EN 13032-1: 5; narrow beams may need 10 or more)
    min_distance_ratio: Annotated[float, Field(ge=1, le=1000, allow_inf_nan=False)] = 5.0

    @model_validator(mode="after")
    def _centre(self) -> ArmConfig:
        """The photometric centre stays well inside the sphere the meter sweeps: an offset of half the
        distance or more would put the meter's path through (or behind) the luminaire, and the
        intensity conversion I = E d² / cos θᵢ would lose its meaning."""
        off = math.hypot(*self.centre_offset_m)
        if off >= 0.5 * self.distance_m:
            raise _KeyError(
                "arm.centre_offset_m",
                f"offset {off:g} m from the rig centre must be below half the distance ({0.5 * self.distance_m:g} m)",
            )
        return self


def _sdk_baud(v: int) -> int:
    """A Dynamixel bus baud rate the SDK can set (ValueError, reported against the key, otherwise)."""
    from goniorig.drivers.dynamixel import SDK_BAUDS  # deferred: would load dynamixel_sdk, serial

    if v not in SDK_BAUDS:
        raise ValueError(f"baud must be one of {', '.join(map(str, SDK_BAUDS))}")
    return v


class AxisSection(_Section):
    driver: Literal["dynamixel"] = "dynamixel"
    port: str = "/dev/ttyUSB0"
    baud: int = 1_000_000
    id: Annotated[int, Field(ge=0, le=252)] = 1
    gear_ratio: Annotated[float, Field(ge=0.01, le=1000)] = 1.0
    zero_offset_deg: Annotated[float, Field(ge=-3600, le=3600)] = 0.0
    direction: Literal[1, -1] = 1
    mode: Literal[3, 4] = 3
    limits_deg: tuple[float, float] = (0.0, 180.0)
    # each at least one unit of its register (0.229 rpm, 214.577 rev/min²): a value below would be
    # written as 0, which the servo takes as no limit (drivers.dxl_units.profile_units)
    velocity_rpm: Annotated[float, Field(gt=0, le=100)] = 30.0
    acceleration_rpm2: Annotated[float, Field(ge=0, le=7_000_000)] = 30_000.0  # ≤ 32767 × 214.577 rev/min²
    tolerance_deg: Annotated[float, Field(ge=0.05, le=5)] = 0.2  # a tick is 0.088°: finer cannot settle
    dwell_s: Annotated[float, Field(ge=0, le=60)] = 0.05
    timeout_s: Annotated[float, Field(ge=0.1, le=3600)] = 15.0
    home_deg: float = 0.0  # within limits_deg (checked with the axes)
    retries: Annotated[int, Field(ge=0, le=20)] = 3

    @field_validator("baud")
    @classmethod
    def _baud(cls, v: int) -> int:
        return _sdk_baud(v)

    @field_validator("velocity_rpm", "acceleration_rpm2")
    @classmethod
    def _profile(cls, v: float, info: ValidationInfo) -> float:
        """A profile value the servo's register holds (ProfileError is a ValueError, reported against
        the key). A stored run's config is read as it was (older runs could hold 0 = "as fast as it
        can"); the driver refuses such a value before it moves anything on a resume."""

        if not (info.context or {}).get("stored"):
            (velocity_units if info.field_name == "velocity_rpm" else acceleration_units)(v)
        return v


def _azimuth() -> AxisSection:
    return AxisSection(id=1, mode=4, zero_offset_deg=0.0, limits_deg=(0.0, 360.0))


def _elevation() -> AxisSection:
    return AxisSection(id=2, mode=3, zero_offset_deg=90.0, limits_deg=(0.0, 180.0))


_AXIS_DEFAULTS = {
    "azimuth": {"id": 1, "mode": 4, "zero_offset_deg": 0.0, "limits_deg": (0.0, 360.0)},
    "elevation": {"id": 2, "mode": 3, "zero_offset_deg": 90.0, "limits_deg": (0.0, 180.0)},
}


class AxesConfig(_Section):
    azimuth: AxisSection = Field(default_factory=_azimuth)
    elevation: AxisSection = Field(default_factory=_elevation)

    @model_validator(mode="before")
    @classmethod
    def _axis_defaults(cls, data):
        """A partly given axis keeps that axis's own defaults for the keys it leaves out."""
        if isinstance(data, dict):
            data = dict(data)
            for name, defaults in _AXIS_DEFAULTS.items():
                given = data.get(name)
                if isinstance(given, dict):
                    data[name] = {**defaults, **given}
        return data

    @model_validator(mode="after")
    def _reach(self) -> AxesConfig:
        span = {"azimuth": (0.0, 360.0, "C runs 0 to 360"), "elevation": (0.0, 180.0, "γ runs 0 to 180")}
        for name in ("azimuth", "elevation"):
            ax: AxisSection = getattr(self, name)
            lo, hi = ax.limits_deg
            top_lo, top_hi, why = span[name]
            path = f"axes.{name}.limits_deg"
            if not lo < hi:
                raise _KeyError(path, f"lower limit {lo:g} must be below the upper {hi:g}")
            if hi > top_hi:
                raise _KeyError(path, f"upper limit {hi:g} exceeds {top_hi:g} ({why})")
            if lo < top_lo:
                raise _KeyError(path, f"lower limit {lo:g} is below {top_lo:g} ({why})")
            reach = _servo_reach(ax)
            for edge, label in ((lo, "lower"), (hi, "upper")):
                if not reach[0] - 1e-9 <= edge <= reach[1] + 1e-9:
                    raise _KeyError(
                        path,
                        f"{label} limit {edge:g} is beyond the servo's reach "
                        f"{reach[0]:g}° to {reach[1]:g}° (mode {ax.mode}, zero offset "
                        f"{ax.zero_offset_deg:g}°, gear {ax.gear_ratio:g})",
                    )
            if not lo - 1e-9 <= ax.home_deg <= hi + 1e-9:
                raise _KeyError(
                    f"axes.{name}.home_deg", f"{ax.home_deg:g}° is outside the soft limits {lo:g}° to {hi:g}°"
                )
        a, e = self.azimuth, self.elevation
        if (a.port, a.baud) != (e.port, e.baud):
            raise _KeyError("axes.elevation.port", "both axes must share one Dynamixel bus (same port and baud)")
        if a.id == e.id:
            raise _KeyError("axes.elevation.id", f"both axes use servo ID {a.id}; give them different IDs")
        return self


class BusConfig(_Section):
    """``[bus]``: the one serial line both axes' servos share (Dynamixel daisy-chain). Given here,
    the port and baud are not written in the axis sections (which take them from here)."""

    port: str = "/dev/ttyUSB0"
    baud: int = 1_000_000

    @field_validator("baud")
    @classmethod
    def _baud(cls, v: int) -> int:
        return _sdk_baud(v)


def _servo_reach(ax: AxisSection) -> tuple[float, float]:
    """The axis angles (deg) the servo's tick range covers."""

    return reach_deg(ax.mode, ax.zero_offset_deg, ax.direction, ax.gear_ratio)


class CalibrationConfig(_Section):
    """``[photometer.calibration]``: the photometer's calibration, as its certificate states it.

    Readings are multiplied by ``factor`` (the certificate's correction factor: true illuminance
    over the meter's reading, for the calibration source) and by ``smcf``, the spectral mismatch
    correction factor for the luminaire's spectrum where the lab has one (CIE S 023; 1 without).
    The stored readings stay as the meter gave them, so a new calibration can be applied to an old
    run (``rig integrate RUN --calibration FILE``). ``u_rel`` is the factor's relative standard
    uncertainty (k = 1); ``f1_prime`` the meter's spectral mismatch index f1′ (a fraction), which
    without a correction factor's own ``smcf_u_rel`` enters the budget as a rectangular bound
    ±f1′ (u = f1′/√3). ``due``: the date the calibration expires (a later run warns
    ``calibration_expired``).
    """

    factor: Annotated[float, Field(gt=0.5, lt=2.0)] = 1.0
    u_rel: Annotated[float, Field(ge=0, le=0.5)] = 0.0
    certificate: str = ""
    calibrated_on: date | None = None
    due: date | None = None
    serial: str = ""
    f1_prime: Annotated[float, Field(ge=0, le=0.5)] = 0.0
    smcf: Annotated[float, Field(gt=0.5, lt=2.0)] = 1.0
    smcf_u_rel: Annotated[float, Field(ge=0, le=0.5)] | None = None
    #: the meter's temperature coefficient (relative change of its reading per kelvin, e.g. 0.001)
    #: and the temperature it was calibrated at: with the run's ambient_temperature_c entered, the
    #: budget gains a temperature term, |coefficient · (T − T_cal)| as a rectangular bound
    temperature_coefficient_per_k: Annotated[float, Field(ge=0, le=0.1)] | None = None
    temperature_c: Annotated[float, Field(ge=-50, le=100)] = 25.0

    #: a correction per meter range (the range label as the meter reports it, "1" to "5" for a
    #: T-10A): a reading in that range is multiplied by it as well, where the certificate gives one
    range_factors: dict[str, Annotated[float, Field(gt=0.5, lt=2.0)]] = Field(default_factory=dict)

    def reading_factor(self) -> float:
        """What every reading is multiplied by: factor · smcf."""
        return self.factor * self.smcf

    def point_factor(self, ranges: str | None) -> float:
        """factor · smcf times the correction of the range(s) a point was read in (``ranges``: the
        stored labels, comma-separated; the mean of their factors; 1 for a range the table lacks)."""
        labels = [r.strip() for r in (ranges or "").split(",") if r.strip()]
        if not self.range_factors or not labels:
            return self.reading_factor()
        return self.reading_factor() * sum(self.range_factors.get(r, 1.0) for r in labels) / len(labels)

    def missing_ranges(self, seen: set[str]) -> list[str]:
        """The ranges read that a range table does not hold (none without a table)."""
        return sorted(r for r in seen if self.range_factors and r not in self.range_factors)

    def spectral_u_rel(self) -> float:
        """The spectral mismatch's relative standard uncertainty: the correction's own where given,
        else the bound f1′ as a rectangular distribution."""
        return self.smcf_u_rel if self.smcf_u_rel is not None else self.f1_prime / math.sqrt(3.0)


def colour_se(samples: list[Sample]) -> float:
    """The larger standard error (of the mean) of u′ and v′ over the good samples with a colour: 0
    without colour, infinite with one or two (too few to judge the scatter by)."""
    uv = [(s.extra["u_prime"], s.extra["v_prime"]) for s in samples if s.ok and s.extra and "u_prime" in s.extra]
    if not uv:
        return 0.0
    if len(uv) < 3:
        return math.inf
    return max(statistics.stdev(c) for c in zip(*uv, strict=True)) / math.sqrt(len(uv))


class PhotometerSection(_Section):
    """``[photometer]``: what every photometer section has. The ``driver`` key picks the section's
    class from the device registry (:mod:`rig.devices`): one class per driver, each with its own keys."""

    driver: str = "t10a"
    port: str = "/dev/ttyUSB1"
    samples: Annotated[int, Field(ge=1, le=100)] = 3
    settle_s: Annotated[float, Field(ge=0, le=60)] = 0.1
    sample_interval_s: Annotated[float, Field(ge=0, le=60)] = 0.5
    range_policy: Literal["flag", "error"] = "flag"
    meter_class: Literal["L", "A", "B", "C"] = "B"
    timeout_s: Annotated[float, Field(ge=0.01, le=30)] = 1.0
    retries: Annotated[int, Field(ge=0, le=20)] = 3
    calibration: CalibrationConfig | None = None

    def resolution_lx(self) -> float:
        """The smallest step the meter reports at the lowest illuminance (lx): below it an offset
        such as stray light cannot be seen in the readings."""
        return 0.01

    @property
    def fixed_count(self) -> bool:
        """Whether a point always takes ``samples`` readings (no more on the meter's request)."""
        return True

    def more_readings(self, samples: list[Sample]) -> bool:
        """Whether a point's readings go on after ``samples`` (its ``samples`` are taken in any case):
        never, unless a meter's section says otherwise (:class:`CL200ASection`)."""
        return False

    #: keys that runs stored before sections were split carried for every driver, at these defaults
    legacy: ClassVar[dict[str, object]] = {}

    @model_validator(mode="before")
    @classmethod
    def _drop_legacy(cls, data):
        """A stored run's section kept the other drivers' keys at their defaults: drop those, refuse others."""
        if isinstance(data, dict):
            data = dict(data)
            for key, default in cls.legacy.items():
                if key in data and data[key] == default:
                    data.pop(key)
        return data


class T10ASection(PhotometerSection):
    """Konica Minolta T-10A (``drivers.t10a``)."""

    driver: Literal["t10a"] = "t10a"
    head: Annotated[int, Field(ge=0, le=29)] = 0
    range: Literal["auto", 1, 2, 3, 4, 5] = "auto"
    low_battery: Literal["flag", "error"] = "flag"
    legacy: ClassVar[dict[str, object]] = {"baud": None, "parity": None, "unit": None, "map": "s-light-01"}


class ModbusLuxSection(PhotometerSection):
    """An RS-485 Modbus lux transmitter (``drivers.modbus_lux``), RTU or TCP (port ``HOST:PORT``)."""

    driver: Literal["modbus-lux"] = "modbus-lux"
    baud: int | None = None
    parity: Literal["N", "E", "O"] | None = None
    unit: Annotated[int, Field(ge=0, le=247)] | None = None
    map: Literal["s-light-01", "sen0644", "rs-gz-n01"] = "s-light-01"
    legacy: ClassVar[dict[str, object]] = {"head": 0, "range": "auto", "low_battery": "flag"}

    def resolution_lx(self) -> float:
        """One count of the register map's scale (drivers.modbus_lux.PRESETS): 1 lx for the S-Light-01."""
        from goniorig.drivers.modbus_lux import PRESETS  # deferred: would load pymodbus

        return PRESETS[self.map].scale


class CL200ASection(PhotometerSection):
    """Konica Minolta CL-200A chroma meter (``goniorig.drivers.cl200a``): illuminance and colour per reading."""

    driver: Literal["cl200a"] = "cl200a"
    head: Annotated[int, Field(ge=0, le=29)] = 0
    low_battery: Literal["flag", "error"] = "flag"
    #: more readings where the colour is noisy: until the SE of mean u′ and v′ is ≤ colour_se (≤ max_samples)
    colour_se: Annotated[float, Field(gt=0, le=0.01)] = 0.0001
    max_samples: Annotated[int, Field(ge=1, le=100)] = 12

    @property
    def fixed_count(self) -> bool:
        return self.max_samples <= self.samples

    def more_readings(self, samples: list[Sample]) -> bool:
        """The colour's stopping rule: while the standard error of the mean u′ or v′ of the good
        readings exceeds ``colour_se`` (at least three judge the scatter), up to ``max_samples``."""
        return len(samples) < self.max_samples and colour_se(samples) > self.colour_se


class PowerConfig(_Section):
    driver: Literal["sdm120", "sdm230"] = "sdm120"
    port: str = "/dev/ttyUSB2"
    baud: int | None = None
    parity: Literal["N", "E", "O"] | None = None
    unit: Annotated[int, Field(ge=0, le=247)] = 1
    every_points: Annotated[int, Field(ge=1, le=1_000_000)] = 1
    timeout_s: Annotated[float, Field(ge=0.01, le=30)] = 1.0
    retries: Annotated[int, Field(ge=0, le=20)] = 2


class RelayConfig(_Section):
    """``[relay]``: a Modbus RTU relay that switches the luminaire for dark readings
    (``drivers.modbus_relay``); with it the rig switches the light itself (``scan.light_switch``)."""

    driver: Literal["modbus-relay"] = "modbus-relay"
    port: str = "/dev/ttyUSB3"
    baud: int | None = None
    parity: Literal["N", "E", "O"] | None = None
    unit: Annotated[int, Field(ge=1, le=247)] = 1
    coil: Annotated[int, Field(ge=0, le=65535)] = 0
    closed_is_on: bool = True  # closing the contact switches the luminaire on
    timeout_s: Annotated[float, Field(ge=0.01, le=30)] = 1.0
    retries: Annotated[int, Field(ge=0, le=20)] = 2


class StabilisationConfig(_Section):
    """The warm-up gate (see :mod:`rig.stability`): on by default, as IES LM-79 and CIE S 025 require."""

    enabled: bool = True
    readings: Annotated[int, Field(ge=3, le=100)] = 3  # at least this many readings span the window
    spacing_s: Annotated[float, Field(ge=0.01, le=86_400)] = 900.0
    window_s: Annotated[float, Field(ge=0.01, le=86_400)] = 1800.0
    max_spread_pct: Annotated[float, Field(gt=0, le=100)] = 0.5  # the limit on the change over the window
    se_fraction: Annotated[float, Field(gt=0, le=1)] = 0.1  # each gate reading's SE ≤ this × the limit
    max_average: Annotated[int, Field(ge=3, le=10_000)] = 200  # meter readings per gate reading, at most
    timeout_s: Annotated[float, Field(ge=0.01, le=604_800)] = 7200.0
    on_timeout: Literal["fail", "continue"] = "fail"

    @model_validator(mode="after")
    def _window(self) -> StabilisationConfig:
        if self.spacing_s * (self.readings - 1) > self.window_s + 1e-9:
            raise _KeyError(
                "scan.stabilisation.spacing_s",
                f"{self.readings} readings {self.spacing_s:g} s apart do not fit in the window of "
                f"{self.window_s:g} s; lower spacing_s or readings, or widen window_s",
            )
        return self


class AdaptiveConfig(_Section):
    """Adaptive refinement (:mod:`rig.scanning.adaptive`): ``scan.grid`` is the first pass; rounds add
    points where the distribution is least known until its discretisation is as well known as the
    reference grid's, or a budget is spent. Off by default."""

    enabled: bool = False
    reference_grid: str = "2.5x2.5"  # the uniform grid whose discretisation is the default target
    flux_target_rel: Annotated[float, Field(gt=0, le=0.5)] | None = None  # or E ≤ this × Φ
    edge_step_deg: Annotated[float, Field(gt=0, le=45)] | None = None  # beam/field edges: None = Δγ_ref / 2
    min_step_deg: Annotated[float, Field(gt=0, le=45)] = 0.25  # no cell is split below this (deg of arc)
    max_points: Annotated[int, Field(ge=1, le=100_000)] | None = None  # measurement directions, at most
    max_rig_time_s: Annotated[float, Field(gt=0)] | None = None
    round_points: Annotated[int, Field(ge=0, le=100_000)] = 0  # new points a round, at most (0: auto)

    @field_validator("reference_grid")
    @classmethod
    def _grid(cls, v: str) -> str:
        parse_grid(v)
        return v


class ScanConfig(_Section):
    grid: str = "15x5"
    coverage: Literal["hemisphere", "sphere"] = "hemisphere"
    gamma_range_deg: tuple[float, float] | None = None
    order: Literal["serpentine", "raster"] = "serpentine"
    # dark readings before the warm-up and after the scan: a count, or "auto": one each where the rig
    # can switch the luminaire itself (the simulated rig, a [relay]), none where the operator would
    # have to (the run then warns stray_light_uncorrected)
    dark_points: Annotated[int, Field(ge=0, le=100)] | Literal["auto"] = "auto"
    shadow_points: Annotated[int, Field(ge=0, le=100)] = 0
    # who switches the luminaire off for a dark point and places the baffle for a shadowed one:
    # "auto" (a [relay] where the config has one, else the simulator's switch in a simulated run,
    # the operator on real hardware), "relay" (the [relay]; the baffle is still the operator's),
    # "operator" (a prompt at the terminal, answered with Enter; on the simulator the answer also
    # switches its luminaire, standing in for the operator's hand) or "simulator"
    light_switch: Literal["auto", "operator", "simulator", "relay"] = "auto"
    reference_every: Annotated[int, Field(ge=0, le=1_000_000)] = 25
    reference_deg: tuple[float, float] = (0.0, 0.0)
    park_deg: tuple[float, float] = (0.0, 0.0)
    point_retries: Annotated[int, Field(ge=0, le=10)] = 2
    reconnect_attempts: Annotated[int, Field(ge=0, le=20)] = 4
    reconnect_backoff_s: Annotated[float, Field(ge=0, le=600)] = 1.0
    stabilisation: StabilisationConfig = Field(default_factory=StabilisationConfig)
    adaptive: AdaptiveConfig = Field(default_factory=AdaptiveConfig)
    mode: str = "step"  # the point strategy (rig.strategies): how a point is measured

    def dark_count(self, sim: bool, relay: bool = False) -> int:
        """The dark points before and after the scan: ``dark_points``, with "auto" resolved (1 where
        the rig can switch the luminaire itself, in a simulated run or with a relay; else 0)."""
        if self.dark_points == "auto":
            return 1 if (sim or relay) else 0
        return self.dark_points

    @field_validator("mode")
    @classmethod
    def _mode(cls, v: str) -> str:

        if v not in STRATEGIES:
            raise ValueError(f"must be one of {', '.join(strategy_names())}, got '{v}'")
        return v

    @field_validator("grid")
    @classmethod
    def _grid(cls, v: str) -> str:
        dc, dg = parse_grid(v)
        return f"{dc:g}x{dg:g}"

    @model_validator(mode="after")
    def _grid_fits(self) -> ScanConfig:
        dc, dg = parse_grid(self.grid)
        lo, hi = self.gamma_span()
        n = round(360.0 / dc) * (round((hi - lo) / dg) + 1)
        if n > MAX_PLAN_POINTS:
            raise _KeyError(
                "scan.grid",
                f"{self.grid} gives about {n:,} points; a plan holds at most {MAX_PLAN_POINTS:,} (1° × 1° over the "
                "sphere is 65,160)",
            )
        if abs(360.0 / dc - round(360.0 / dc)) > 1e-9:
            raise _KeyError("scan.grid", f"ΔC = {dc:g}° must divide 360° (e.g. 5, 7.5, 10, 15, 22.5, 30, 45, 90)")
        lo, hi = self.gamma_span()
        if self.gamma_range_deg is not None and not 0.0 <= lo < hi <= 180.0:
            raise _KeyError("scan.gamma_range_deg", f"must be [lo, hi] with 0 ≤ lo < hi ≤ 180, got [{lo:g}, {hi:g}]")
        if hi - lo < dg * (1 - 1e-9):
            raise _KeyError(
                "scan.gamma_range_deg", f"[{lo:g}, {hi:g}] spans less than one γ step of the grid (Δγ = {dg:g}°)"
            )
        for edge in (lo, hi):
            if abs(edge / dg - round(edge / dg)) > 1e-9:
                what = (
                    f"the γ range {lo:g}–{hi:g}°"
                    if self.gamma_range_deg is not None
                    else f"{hi:g}° (the {self.coverage})"
                )
                raise _KeyError("scan.grid", f"Δγ = {dg:g}° must divide {what}")
        first = round(360.0 / dc) * sum(1 for k in range(round((hi - lo) / dg) + 1) if 0 < lo + k * dg < 180)
        first += (lo == 0) + (hi >= 180)  # the poles, one direction each
        if self.adaptive.enabled and self.adaptive.max_points is not None and self.adaptive.max_points < first:
            raise _KeyError(
                "scan.adaptive.max_points",
                f"{self.adaptive.max_points} is fewer than the first pass's {first} directions ({self.grid})",
            )
        if self.adaptive.enabled and self.mode != "step":
            raise _KeyError(
                "scan.adaptive.enabled",
                f'adaptive refinement measures stop-and-go; set scan.mode = "step" (not {self.mode})',
            )
        return self

    def steps(self) -> tuple[float, float]:
        return parse_grid(self.grid)

    def gamma_span(self) -> tuple[float, float]:
        """(lowest, highest) γ scanned: ``gamma_range_deg``, or the hemisphere / sphere."""
        if self.gamma_range_deg is not None:
            return float(self.gamma_range_deg[0]), float(self.gamma_range_deg[1])
        return 0.0, 90.0 if self.coverage == "hemisphere" else 180.0


#: the most points a plan may hold (a 1° × 1° grid over the whole sphere has 65,160)
MAX_PLAN_POINTS = 100_000


def parse_grid(text: str) -> tuple[float, float]:
    """(ΔC, Δγ) in degrees from "CxG", e.g. "15x5"."""
    m = _GRID.match(str(text))
    if not m:
        raise ValueError(f"grid '{text}' must read CxG, e.g. 15x5 (ΔC × Δγ in degrees)")
    dc, dg = float(m.group(1)), float(m.group(2))
    if not (0 < dc <= 180 and 0 < dg <= 90):
        raise ValueError(f"grid '{text}': ΔC must be in (0, 180] and Δγ in (0, 90] degrees")
    return dc, dg


class SimFaultsConfig(_Section):
    dynamixel: Annotated[float, Field(ge=0, le=0.5)] = 0.0
    t10a: Annotated[float, Field(ge=0, le=0.5)] = 0.0
    modbus: Annotated[float, Field(ge=0, le=0.5)] = 0.0


class SimConfig(_Section):
    luminaire: str = "spot:flux=1000,s=8"
    speedup: Annotated[float, Field(ge=0.01, le=10_000)] = 100.0
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] = 0  # numpy seeds are non-negative
    noise_rel: Annotated[float, Field(ge=0, le=0.5)] = 0.005
    noise_abs_lx: Annotated[float, Field(ge=0, le=10_000)] = 0.01
    ambient_lx: Annotated[float, Field(ge=0, le=200_000)] = 0.05  # full sunlight is about 100 klx
    # the luminaire's own light the room reflects to the meter, the same in every direction: this
    # fraction of Φ / (4π d²) (a matt-black room ≈ 0.001–0.01); a dark reading does not see it, a
    # shadowed one does
    stray_fraction: Annotated[float, Field(ge=0, le=1)] = 0.0
    # the simulated T-10A's error per range (range label "1" to "5": a fraction, e.g. 0.02 reads 2 %
    # high there), for a calibration's range_factors to correct
    meter_range_errors_rel: dict[Literal["1", "2", "3", "4", "5"], Annotated[float, Field(ge=-0.3, le=0.3)]] = Field(
        default_factory=dict
    )
    warmup_flux_rel: Annotated[float, Field(ge=-0.5, le=0.5)] = 0.03
    warmup_tau_s: Annotated[float, Field(ge=0.001, le=1e6)] = 600.0
    power_w: Annotated[float, Field(ge=0.01, le=100_000)] = 12.0
    backlash_deg: Annotated[float, Field(ge=0, le=5)] = 0.0
    encoder_noise_ticks: Annotated[float, Field(ge=0, le=10)] = 0.3  # each servo's read-back noise (SD, ticks)
    # how the drivers reach the emulators in an in-process simulated run: "virtual" (the same bytes on
    # an in-process line, on the rig's own discrete-event clock: deterministic, as fast as the
    # computation; ``speedup`` is then not used) or "pty" (pseudo-terminals and 127.0.0.1 served by
    # threads, on a clock at ``speedup``). ``rig sim serve`` always uses ptys.
    transport: Literal["virtual", "pty"] = "virtual"
    latency_s: Annotated[float, Field(ge=0, le=1)] = 0.001  # the host's turnaround per exchange (virtual)
    # the simulated meter's own errors, known to the simulator: a calibration error (it reads
    # 1 + this times the truth) and the spectral mismatch for this luminaire's spectrum (likewise)
    meter_calibration_error_rel: Annotated[float, Field(ge=-0.3, le=0.3)] = 0.0
    meter_spectral_error_rel: Annotated[float, Field(ge=-0.3, le=0.3)] = 0.0
    faults: SimFaultsConfig = Field(default_factory=SimFaultsConfig)

    @field_validator("luminaire")
    @classmethod
    def _luminaire(cls, v: str) -> str:
        """A model SPEC is checked here (its values too); a ``file:`` SPEC when the scan reads the file."""
        if not v.strip().lower().startswith("file:"):
            from goniorig.scanning.luminaire_spec import parse_luminaire  # deferred: would load colour, numpy, …

            try:
                parse_luminaire(v)
            except UsageError as exc:
                raise ValueError(str(exc)) from None
        return v


class LuminaireConfig(_Section):
    """The luminaire under test: identification for the exports and its luminous dimensions (m, 0 = unknown).

    The largest luminous dimension D is the diameter of a round opening, the diagonal of a
    rectangular one (length × width), or the luminous height, whichever is largest.
    """

    manufacturer: str = ""
    catalogue_number: str = ""
    luminous_length_m: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 0.0
    luminous_width_m: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 0.0
    luminous_height_m: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 0.0
    luminous_diameter_m: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 0.0

    def largest_dimension_m(self) -> float:
        return max(
            self.luminous_diameter_m,
            (self.luminous_length_m**2 + self.luminous_width_m**2) ** 0.5,
            self.luminous_height_m,
        )


class RunMetaConfig(_Section):
    operator: str = ""
    luminaire: str = ""
    test_lab: str = ""  # IES [TESTLAB]; empty: "unknown" (or the simulated rig's name for --sim)
    #: the test report's number, IES [TEST] and the EULUMDAT report number (empty: the run id)
    test: Annotated[str, Field(max_length=70)] = ""
    #: the file's issue date, IES [ISSUEDATE], YYYY-MM-DD (empty: the run's date)
    issue_date: Annotated[str, Field(pattern=r"^(\d{4}-\d{2}-\d{2})?$")] = ""
    notes: str = ""
    #: the ambient temperature during the test (°C), for the report's test conditions (IES LM-79)
    ambient_temperature_c: Annotated[float | None, Field(ge=-50, le=100, allow_inf_nan=False)] = None


class RigConfig(_Section):
    arm: ArmConfig = Field(default_factory=ArmConfig)
    #: sugar for the axes' shared port and baud: applied to them, and not stored or hashed itself
    #: (a config with [bus] is the same config as one that writes the port in both axes)
    bus: BusConfig | None = Field(default=None, exclude=True)
    axes: AxesConfig = Field(default_factory=AxesConfig)
    photometer: SerializeAsAny[PhotometerSection] = Field(default_factory=T10ASection)
    power: PowerConfig | None = None
    relay: RelayConfig | None = None
    scan: ScanConfig = Field(default_factory=ScanConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    run: RunMetaConfig = Field(default_factory=RunMetaConfig)
    luminaire: LuminaireConfig = Field(default_factory=LuminaireConfig)

    @model_validator(mode="before")
    @classmethod
    def _shared_bus(cls, data):
        """``[bus]`` sets both axes' port and baud; an axis that also writes one is refused, so the
        port is written once and cannot disagree with itself."""
        if not (isinstance(data, dict) and isinstance(data.get("bus"), dict)):
            return data
        try:
            bus = BusConfig.model_validate(data["bus"])
        except ValidationError as exc:
            raise _KeyError(*_prefixed(exc, "bus")) from None
        axes = dict(data.get("axes") or {})
        for name in ("azimuth", "elevation"):
            given = dict(axes.get(name) or {})
            for key in ("port", "baud"):
                if key in given and given[key] != getattr(bus, key):
                    raise _KeyError(
                        f"axes.{name}.{key}", f"the servo bus's {key} is [bus] {key}; leave it out of the axis"
                    )
            axes[name] = {**given, "port": bus.port, "baud": bus.baud}
        return {**data, "bus": bus, "axes": axes}

    @model_validator(mode="before")
    @classmethod
    def _photometer_section(cls, data):
        """The ``[photometer]`` section is validated by its driver's class (the device registry's)."""
        if isinstance(data, dict) and isinstance(data.get("photometer"), dict):
            raw = data["photometer"]
            driver = raw.get("driver", "t10a")
            klass = section_class(PHOTOMETER, driver) if isinstance(driver, str) else None
            if klass is None:
                raise _KeyError(
                    "photometer.driver", f"must be one of {', '.join(drivers_for(PHOTOMETER))}, got {driver!r}"
                )
            try:
                data = {**data, "photometer": klass.model_validate(raw)}
            except ValidationError as exc:
                raise _KeyError(*_prefixed(exc, "photometer")) from None
        return data

    @model_validator(mode="after")
    def _sim_luminaire_inside(self) -> RigConfig:
        """The simulated luminaire's photometric centre (its SPEC's ``offset``) stays well inside the
        sphere the meter sweeps, as the configured centre offset must (a 0.999 m offset at 1 m put
        the source at the meter's path)."""
        spec = self.sim.luminaire
        if not spec.strip().lower().startswith("file:"):
            from goniorig.scanning.luminaire_spec import parse_luminaire  # deferred: would load colour, numpy, …

            off = math.hypot(*parse_luminaire(spec).offset_m)
            if off >= 0.5 * self.arm.distance_m:
                raise _KeyError(
                    "sim.luminaire",
                    f"offset {off:g} m of the simulated luminaire must be below half the distance "
                    f"({0.5 * self.arm.distance_m:g} m)",
                )
        return self

    @model_validator(mode="after")
    def _stops_within_limits(self) -> RigConfig:
        """Where the arm parks and where it takes references lie within both axes' soft limits."""
        for key in ("park_deg", "reference_deg"):
            c, g = getattr(self.scan, key)
            for value, ax, name in ((c, self.axes.azimuth, "C"), (g, self.axes.elevation, "γ")):
                lo, hi = ax.limits_deg
                if not lo - 1e-9 <= value <= hi + 1e-9:
                    raise _KeyError(
                        f"scan.{key}", f"{name} = {value:g}° is outside that axis's soft limits {lo:g}° to {hi:g}°"
                    )
        return self

    def as_dict(self) -> dict:
        """The effective config as JSON data (``[bus]`` is in the axes' ports, not a key of its own)."""
        return self.model_dump(mode="json")

    def hash(self) -> str:
        """SHA-256 of the canonical JSON of the whole effective configuration (first 16 hex digits)."""
        return dict_hash(self.as_dict())

    def hash_matches(self, stored_hash: str, stored: dict | None = None) -> bool:
        """Whether this config is the one a run stored with ``stored_hash``.

        A run stored by an older goniorig hashed its config in the older shape (keys added since,
        sections split since): then the stored config must be intact (its own hash) and mean the
        same as this one once both are read by today's schema.
        """
        if self.hash() == stored_hash:
            return True
        if stored is None or dict_hash(stored) != stored_hash:
            return False
        try:
            return RigConfig.model_validate(stored).as_dict() == self.as_dict()
        except (ValidationError, ValueError):
            return False


def dict_hash(data: dict) -> str:
    """SHA-256 of the canonical JSON of a config mapping (first 16 hex digits)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _prefixed(exc: ValidationError, prefix: str) -> tuple[str, str]:
    """(key path, message) of a section's first validation error, its path under ``prefix``."""
    first = exc.errors()[0]
    loc = ".".join([prefix, *(str(p) for p in first["loc"])])
    if first["type"] == "extra_forbidden":
        return loc, "unknown key for this driver"
    msg = first["msg"].removeprefix("Value error, ").replace("Input should be", "must be")
    if first["type"] == "literal_error":
        msg = f"{msg}, got {first['input']!r}"
    return loc, msg


class _KeyError(ValueError):
    """A cross-field error that names its own key path."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = path
        self.message = message


class _FieldError(ValueError):
    """A section-level error about one of its keys, named relative to the section."""

    def __init__(self, name: str, message: str):
        super().__init__(message)
        self.name = name
        self.message = message


def _error_path(exc: ValidationError) -> str:
    """The dotted key path of a validation error's first problem."""
    first = exc.errors()[0]
    ctx_err = first.get("ctx", {}).get("error")
    if isinstance(ctx_err, _KeyError):
        return ctx_err.path
    if isinstance(ctx_err, _FieldError):
        return ".".join([*(str(p) for p in first["loc"]), ctx_err.name])
    return ".".join(str(p) for p in first["loc"] if not isinstance(p, int))


def _format(exc: ValidationError, source: str) -> str:
    errors = exc.errors()
    first = errors[0]
    loc = ".".join(str(p) for p in first["loc"])
    msg = first["msg"]
    ctx_err = first.get("ctx", {}).get("error")
    if isinstance(ctx_err, _KeyError):
        text = str(ctx_err)
    elif isinstance(ctx_err, _FieldError):
        text = f"{_error_path(exc)}: {ctx_err.message}"
    elif first["type"] == "extra_forbidden":
        text = f"{loc}: unknown key"
    elif first["type"] == "literal_error":
        text = f"{loc}: {msg.replace('Input should be', 'must be')}, got {excerpt(repr(first['input']), 80)}"
    else:
        msg = msg.removeprefix("Value error, ").replace("Input should be", "must be")
        text = f"{loc}: {msg}" if loc else msg
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{source}: {excerpt(text)}{more}"


#: the longest config error message shown: a value quoted in it is cut to fit
MAX_MESSAGE_CHARS = 400


def excerpt(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` cut in the middle to at most about ``limit`` characters, saying how much was left out
    (an 8 MB value in a config is not echoed back whole)."""
    if len(text) <= limit:
        return text
    keep = limit // 2
    return f"{text[:keep]}… ({len(text) - 2 * keep:,} characters left out) …{text[-keep:]}"


def from_dict(data: dict, source: str = "config", text: str | None = None, stored: bool = False) -> RigConfig:
    """Validate a mapping; UsageError with ``SOURCE: KEY.PATH: message`` on the first problem, or
    ``SOURCE:LINE: KEY.PATH: message`` when the TOML ``text`` it came from is given. ``stored``: the
    config of a stored run, read as it was measured (checks that guard motion are the driver's then)."""
    try:
        return RigConfig.model_validate(data, context={"stored": stored})
    except ValidationError as exc:
        line = line_of(text, _error_path(exc)) if text is not None else None
        raise UsageError(_format(exc, f"{source}:{line}" if line else source)) from None


#: config files larger than this are refused before they are read
MAX_CONFIG_BYTES = 16 * 1024 * 1024


def load_calibration(path: str | Path) -> dict:
    """A photometer calibration from a TOML file: its ``[photometer.calibration]`` table, or the file's
    own keys (``factor``, ``u_rel``, ``certificate``, ``due`` …, :class:`CalibrationConfig`), checked;
    returned as the mapping a run's config holds (dates as ISO text)."""
    p = Path(path)
    _, data = _toml(p)
    table = data.get("photometer", {}).get("calibration") if isinstance(data.get("photometer"), dict) else None
    try:
        cal = CalibrationConfig.model_validate(table if table is not None else data)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(x) for x in err.get("loc", ())) or "calibration"
        raise UsageError(f"{p}: calibration {where}: {err.get('msg', 'invalid')}") from None
    return cal.model_dump(mode="json")


def _toml(p: Path) -> tuple[str, dict]:
    """A TOML file's text and mapping, read as a config is (size, encoding, key depth, syntax errors
    named)."""
    text = _read_config(p)
    _check_key_depth(text, p)
    try:
        return text, tomllib.loads(text)
    except RecursionError:
        raise UsageError(f"{p}: nested too deeply (arrays or tables within each other); a rig config is flat") from None
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column \d+\)", str(exc))
        where = f"{p}:{m.group(1)}" if m else str(p)
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc)) if m else str(exc)
        raise UsageError(f"{where}: TOML syntax error: {msg}") from None


def load(path: str | Path) -> tuple[RigConfig, dict]:
    """Read and validate a TOML file; returns (config, the raw mapping)."""
    p = Path(path)
    text, data = _toml(p)
    return from_dict(data, str(p), text), data


#: the most parts a dotted key or table name of a config may have (the rig's deepest is 3:
#: ``scan.stabilisation.window_s``); tomllib takes time quadratic in a key's parts
MAX_KEY_PARTS = 16
_KEY = re.compile(r"^\s*\[{0,2}\s*([A-Za-z0-9_-]+(?:\s*\.\s*[A-Za-z0-9_-]+)+)\s*(?:\]|=)")


def _check_key_depth(text: str, p: Path) -> None:
    """Refuse a key or table header of more than :data:`MAX_KEY_PARTS` dotted parts before parsing
    (a 40 KB key of 20,000 parts took tomllib 12 s and 1.6 GB)."""
    for n, line in enumerate(text.splitlines(), 1):
        m = _KEY.match(line)
        if m and m.group(1).count(".") >= MAX_KEY_PARTS:
            raise UsageError(f"{p}:{n}: a key of more than {MAX_KEY_PARTS} dotted parts; a rig config is flat")


def _read_config(p: Path) -> str:
    """A config file's text: a regular file of at most 16 MiB (at most that much is read, so a device
    or FIFO cannot hang it), UTF-8 with or without a byte-order mark."""

    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise UsageError(f"{p}: config file not found") from None
    except OSError as exc:
        raise UsageError(f"{p}: cannot read the config: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise UsageError(f"{p}: {kind}, not a config file")
    if st.st_size > MAX_CONFIG_BYTES:
        raise UsageError(f"{p}: config is {st.st_size} bytes; files over 16 MiB are refused")
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise UsageError(f"{p}: cannot read the config: {exc.strerror or exc}") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise UsageError(f"{p}: config is over 16 MiB; refused")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise UsageError(f"{p}: not UTF-8 text (byte {exc.start}): not a config file") from None


def _iso(value):
    if hasattr(value, "isoformat"):
        return value.isoformat()
    raise TypeError(f"{type(value).__name__} is not a config value")


def merge(data: dict, overrides: dict) -> dict:
    """A deep copy of ``data`` with ``overrides`` (dotted keys → values) applied (TOML dates and
    times as their ISO text, which the schema reads back)."""
    out = json.loads(json.dumps(data, default=_iso))
    for dotted, value in overrides.items():
        node = out
        keys = dotted.split(".")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    return out


EXAMPLE = """# goniorig rig configuration (rig.toml). Every key is optional; these are the defaults,
# which describe the default simulated rig. Unknown keys are errors.

[arm]
distance_m = 1.0                    # photometric distance: rig centre to the meter's diffuser (m)
c0_reference = "C0 along the luminaire's length, towards its mains lead"
centre_offset_m = [0.0, 0.0, 0.0]   # photometric centre relative to the rig centre (x, y, z; m, z up)
min_distance_ratio = 5.0            # warn below this multiple of the largest luminous dimension

[bus]                               # the Dynamixel bus both axes share (the axes then leave port and baud out)
port = "/dev/ttyUSB0"
baud = 1000000

[axes.azimuth]                      # C axis
driver = "dynamixel"
id = 1
gear_ratio = 1.0                    # servo revolutions per axis revolution
zero_offset_deg = 0.0               # axis angle at servo tick 2048
direction = 1                       # 1 or -1
mode = 4                            # 3 position (one turn), 4 extended position
limits_deg = [0.0, 360.0]           # soft limits, checked before any byte is sent
velocity_rpm = 30.0                 # profile velocity of the servo shaft (at least 0.229: one register unit)
acceleration_rpm2 = 30000.0         # profile acceleration (at least 214.577: one register unit)
tolerance_deg = 0.2                 # settled when within this of the target …
dwell_s = 0.05                      # … for this long
timeout_s = 15.0
home_deg = 0.0
retries = 3                         # per bus exchange

[axes.elevation]                    # γ axis: 0 nadir, 180 zenith
driver = "dynamixel"
id = 2
gear_ratio = 1.0
zero_offset_deg = 90.0
direction = 1
mode = 3
limits_deg = [0.0, 180.0]
velocity_rpm = 30.0
acceleration_rpm2 = 30000.0
tolerance_deg = 0.2
dwell_s = 0.05
timeout_s = 15.0
home_deg = 0.0
retries = 3

[photometer]                        # each driver has its own keys (below: t10a)
driver = "t10a"                     # t10a, modbus-lux or cl200a (a chroma meter: colour over angle)
port = "/dev/ttyUSB1"               # a Modbus lux transmitter may also be HOST:PORT (Modbus TCP)
head = 0                            # t10a, cl200a: receptor head
range = "auto"                      # t10a: auto, or 1 to 5
low_battery = "flag"                # t10a: flag the readings, or stop with an error
# baud = 9600                       # modbus-lux: default, the map's
# parity = "N"                      # modbus-lux
# unit = 1                          # modbus-lux: default, the map's
# map = "s-light-01"                # modbus-lux register map: s-light-01, sen0644, rs-gz-n01
samples = 3                         # readings averaged per point
settle_s = 0.1                      # wait after the arm has settled (meter response)
sample_interval_s = 0.5             # the meter's measurement interval
range_policy = "flag"               # over range: flag the reading, or stop with an error
meter_class = "B"                   # DIN 5032-7 class, for the uncertainty budget: L, A, B, C
timeout_s = 1.0
retries = 3

# [photometer.calibration]          # the meter's calibration certificate; without it runs are "uncalibrated"
# factor = 1.0                      # readings are multiplied by it (true / read, for the calibration source)
# u_rel = 0.005                     # its relative standard uncertainty (k = 1)
# certificate = "CAL-2026-117"
# calibrated_on = 2026-06-01
# due = 2027-06-01                  # a run after this date warns calibration_expired
# serial = "T10A-0042"
# f1_prime = 0.03                   # spectral mismatch index f1' (CIE S 023), a fraction
# smcf = 1.0                        # spectral mismatch correction factor for the luminaire's spectrum
# smcf_u_rel = 0.002                # its u; without it f1'/sqrt(3) enters the budget
# temperature_coefficient_per_k = 0.001  # the meter's reading change per K; with run.ambient_temperature_c
# temperature_c = 25.0              # … and the calibration's temperature: a temperature term in the budget
# range_factors = { "1" = 1.002, "2" = 0.999 }  # a correction per meter range, where the certificate has them

# [relay]                           # optional: a Modbus RTU relay switching the luminaire for dark readings
# port = "/dev/ttyUSB3"             # 9600 8N1 unless baud/parity say otherwise
# unit = 1
# coil = 0                          # the channel the luminaire's supply runs through
# closed_is_on = true               # closing the contact switches the luminaire on

# [power]                           # optional: input power for efficacy
# driver = "sdm120"                 # sdm120 or sdm230
# port = "/dev/ttyUSB2"
# unit = 1
# every_points = 1

[scan]
grid = "15x5"                       # ΔC x Δγ in degrees
coverage = "hemisphere"             # hemisphere (γ 0–90) or sphere (γ 0–180)
# gamma_range_deg = [90.0, 180.0]   # instead of coverage: any γ range on the grid (e.g. an uplight)
order = "serpentine"                # serpentine (least travel) or raster
dark_points = "auto"                # readings with the luminaire off, before the warm-up and after the scan
                                    # ("auto": 1 where the rig switches it itself: --sim or a [relay])
shadow_points = 0                   # readings with a baffle shadowing the head (luminaire on): stray light
light_switch = "auto"               # auto (the simulator's, else the operator at a prompt), operator, simulator
reference_every = 25                # re-measure the reference direction every N points (0 = never)
reference_deg = [0.0, 0.0]          # (C, γ) of the reference direction
park_deg = [0.0, 0.0]               # where the arm goes when a scan stops
point_retries = 2                   # re-measure a point whose reading or position failed
reconnect_attempts = 4              # on a lost device: pause and reconnect, with back-off
reconnect_backoff_s = 1.0
mode = "step"                       # how points are measured: step (stop-and-go)

[scan.stabilisation]                # wait for the luminaire to stabilise (IES LM-79, CIE S 025)
enabled = true                      # off: the run is marked unstabilised and its budget says so
readings = 3                        # at least this many readings span the window …
spacing_s = 900.0                   # … this far apart (s)
window_s = 1800.0                   # stable: light (and power) change < the limit over this window
max_spread_pct = 0.5                # the limit (%): max − min, and |change| + 2 u(change), below it
se_fraction = 0.1                   # each gate reading averages enough meter readings for SE ≤ 0.1 × limit
max_average = 200                   # … but at most this many
timeout_s = 7200.0
on_timeout = "fail"                 # fail, or continue (the run is then marked unstabilised)

[scan.adaptive]                     # adaptive refinement: scan.grid is the first pass, then rounds
enabled = false                     # add points where the light changes (stop-and-go only)
reference_grid = "2.5x2.5"          # stop once the discretisation is as well known as this grid's …
# flux_target_rel = 0.001           # … or once its estimate E ≤ this × the flux
# edge_step_deg = 1.25              # beam and field edges resolved to this γ step (default Δγ_ref / 2)
min_step_deg = 0.25                 # no cell finer than this (deg of arc)
# max_points = 2000                 # budgets: measurement directions, rig seconds
# max_rig_time_s = 7200
round_points = 0                    # new points a round, at most (0: a third of those so far, ≥ 40)

[sim]                               # used by rig scan --sim
luminaire = "spot:flux=1000,s=8"
speedup = 100.0                     # rig seconds per wall second (transport = "pty")
seed = 0
noise_rel = 0.005
noise_abs_lx = 0.01
ambient_lx = 0.05
warmup_flux_rel = 0.03
warmup_tau_s = 600.0
power_w = 12.0
backlash_deg = 0.0
encoder_noise_ticks = 0.3           # the servos' read-back noise (SD, ticks)
transport = "virtual"               # virtual: in-process, on the rig's own clock (deterministic); pty: ptys at speedup
latency_s = 0.001                   # virtual: the host's turnaround per exchange (s)

[sim.faults]                        # probability per exchange
dynamixel = 0.0
t10a = 0.0
modbus = 0.0

[luminaire]                         # the luminaire under test (exports, report, near-field check)
manufacturer = ""                   # IES [MANUFAC], LDT company
catalogue_number = ""               # IES [LUMCAT], LDT luminaire number
luminous_length_m = 0.0             # luminous opening (m); 0 = unknown
luminous_width_m = 0.0
luminous_height_m = 0.0
luminous_diameter_m = 0.0           # a round opening, instead of length × width

[run]                               # metadata stored with every run
operator = ""
luminaire = ""
test_lab = ""                       # IES [TESTLAB]
test = ""                           # the test report's number, IES [TEST] (empty: the run id)
issue_date = ""                     # IES [ISSUEDATE], YYYY-MM-DD (empty: the run's date)
notes = ""
# ambient_temperature_c = 25.0      # during the test (°C), for the report; unset = not recorded
"""


def _stored(config: dict, where: str) -> RigConfig:
    return from_dict(config, where, stored=True)


def run_config(run: RunRow) -> RigConfig:
    """A stored run's config, validated by today's schema (``stored=True``: an older run's keys read
    as they were meant) once per row (:meth:`goniorig.records.RunRow.config_as`)."""
    return run.config_as(_stored)
