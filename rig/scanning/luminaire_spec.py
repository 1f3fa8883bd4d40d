"""The simulated luminaire's SPEC string (``rig scan --sim --luminaire SPEC``, ``[sim] luminaire``).

``spot:flux=1000,s=8``, ``lambert:flux=500``, ``iso:flux=1000``, ``disk:flux=800,radius=0.05``,
``file:PATH.ies`` (or .ldt); each may add ``tilt=DEG`` (and ``tilt_azimuth=DEG``),
``offset=X/Y/Z`` (metres), and a colour: ``cct=K`` on the axis, ``cct_edge=K`` at γ = 90° and
``duv=D`` (default 4000 K everywhere, Δuv 0). Parsed into a :class:`goniorig.sim.luminaires.Luminaire`
(its physics only: validating a config imports no emulator, no driver and no pymodbus).
"""

from __future__ import annotations

import math

import numpy as np

from goniorig.errors import UsageError
from goniorig.sim.luminaires import Disk, Isotropic, Lambertian, Luminaire, Tabulated, WarnSpot

_KINDS = {
    "spot": (WarnSpot, {"flux", "s"}),
    "lambert": (Lambertian, {"flux"}),
    "iso": (Isotropic, {"flux"}),
    "disk": (Disk, {"flux", "radius"}),
}
_COMMON = {"tilt", "tilt_azimuth", "offset", "cct", "cct_edge", "duv"}


def parse_luminaire(spec: str) -> Luminaire:
    """A simulated luminaire from a SPEC string; UsageError names what is wrong and what would work."""
    kind, _, rest = spec.strip().partition(":")
    kind = kind.lower()
    if kind == "file":
        return _from_file(rest)
    if kind not in _KINDS:
        raise UsageError(f"unknown luminaire '{kind}' in '{spec}'; use one of spot, lambert, iso, disk, file")
    cls, keys = _KINDS[kind]
    args = _spec_args(spec, rest)
    unknown = set(args) - keys - _COMMON
    if unknown:
        raise UsageError(
            f"luminaire '{spec}': unknown key(s) {', '.join(sorted(unknown))}; "
            f"{kind} takes {', '.join(sorted(keys | _COMMON))}"
        )
    kw = _common(spec, args)
    try:
        kw["flux_lm"] = _number("flux", args.get("flux", "1000"), 0.0, 1e7, "lm")
        if "s" in args:
            kw["s"] = _number("s", args["s"], 0.0, 1e4, "", low_ok=True)
        if "radius" in args:
            kw["radius_m"] = _number("radius", args["radius"], 0.0, 1.0, "m")
    except ValueError as exc:
        raise UsageError(f"luminaire '{spec}': {exc}") from None
    try:
        return cls(**kw)
    except ValueError as exc:
        raise UsageError(f"luminaire '{spec}': {exc}") from None


def _spec_args(spec: str, text: str) -> dict[str, str]:
    """The KEY=VALUE parts of a SPEC (keys lower-cased); a part without ``=`` or a key given twice is
    refused (the last would silently win)."""
    args: dict[str, str] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, eq, value = part.partition("=")
        if not eq:
            raise UsageError(f"luminaire '{spec}': '{part}' is not KEY=VALUE")
        key = key.strip().lower()
        if key in args:
            raise UsageError(f"luminaire '{spec}': '{key}' is given twice")
        args[key] = value.strip()
    return args


def _number(key: str, text: str, lo: float, hi: float, unit: str, low_ok: bool = False) -> float:
    """A SPEC value: a finite number in (lo, hi] (or [lo, hi] with ``low_ok``), else ValueError naming it."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{key}={text} is not a number") from None
    unit = f" {unit}" if unit else ""
    if not math.isfinite(value) or value > hi or value < lo or (value == lo and not low_ok):
        low = "≥" if low_ok else ">"
        raise ValueError(f"{key}={text}: must be a finite number {low} {lo:g} and ≤ {hi:g}{unit}")
    return value


def _common(spec: str, args: dict[str, str]) -> dict:
    kw: dict = {}
    try:
        if "tilt" in args:
            kw["tilt_deg"] = _number("tilt", args["tilt"], -180.0, 180.0, "°", low_ok=True)
        if "tilt_azimuth" in args:
            kw["tilt_azimuth_deg"] = _number("tilt_azimuth", args["tilt_azimuth"], -360.0, 360.0, "°", low_ok=True)
        if "offset" in args:
            texts = args["offset"].split("/")
            if len(texts) != 3:
                raise ValueError("offset takes X/Y/Z in metres")
            kw["offset_m"] = tuple(_number("offset", x, -1.0, 1.0, "m", low_ok=True) for x in texts)
        for key, name in (("cct", "cct_k"), ("cct_edge", "cct_edge_k"), ("duv", "duv")):
            if key in args:
                kw[name] = _number(key, args[key], -1e9, 1e9, "", low_ok=True)
        for name in ("cct_k", "cct_edge_k"):
            if name in kw and not 1000.0 <= kw[name] <= 25000.0:
                raise ValueError(f"{name.removesuffix('_k').replace('_', '-')} must be 1000–25000 K")
        if "duv" in kw and not abs(kw["duv"]) <= 0.05:
            raise ValueError("duv must be within ±0.05")
    except ValueError as exc:
        raise UsageError(f"luminaire '{spec}': {exc}") from None
    return kw


def _from_file(rest: str) -> Luminaire:
    from goniorig.outputs.formats import read_distribution  # deferred: would load scipy

    path, _, opts = rest.partition(",")
    args = _spec_args(f"file:{rest}", opts)
    if unknown := set(args) - _COMMON:
        raise UsageError(
            f"luminaire 'file:{rest}': unknown option(s) {', '.join(sorted(unknown))}; "
            f"a file takes {', '.join(sorted(_COMMON))}"
        )
    dist = read_distribution(path)
    from goniorig.photometry.quantities import coverage_gap  # deferred: would load scipy

    gap = coverage_gap(dist)
    if gap is not None:
        raise UsageError(f"luminaire 'file:{path}': {gap}; the simulator needs the whole distribution")
    c, cd = dist.expanded()
    if not np.any(cd > 0):
        raise UsageError(
            f"luminaire 'file:{path}': every intensity is zero; the simulator needs a luminaire that emits"
        )
    return Tabulated(c_deg=c, gamma_deg=dist.gamma_deg, cd=cd, **_common(rest, args))
